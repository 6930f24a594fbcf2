"""The [irregularity] scenario table: every kind builds, every rule is reported with its key."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.irregularity import (CosineDip, Harmonic, IrregularitySet, MeasuredProfile, OutOfRound,
                                PSDProfile, RailJoint, WeldedJoint, WheelFlat, irregularity_from_spec)

TRACK = (0.0, 200.0)
R = 0.43
N = 8  # wheels of a two-car train


def build(spec, **kw):
    problems: list[str] = []
    args = dict(track_range=TRACK, wheel_radius=R, n_wheels=N)
    args.update(kw)
    return irregularity_from_spec(spec, problems, **args), problems


def test_empty_table_is_a_smooth_track():
    for spec in (None, {}):
        s, p = build(spec)
        assert p == [] and isinstance(s, IrregularitySet) and s.is_smooth


def test_every_kind_builds_with_defaults(tmp_path):
    (tmp_path / "rec.csv").write_text("0,0\n1,-0.5\n2,0\n")
    spec = {
        "random": [{"spectrum": "german-low", "seed": 4}],
        "harmonic": [{"wavelength": 20.0, "amplitude": 1e-3}],
        "dip": [{"position": 50.0, "length": 2.0, "depth": 1e-3}],
        "welded_joint": [{"position": 100.0, "depth": 0.3e-3}],
        "joint": [{"position": 150.0, "depth": 1e-3, "angle": 0.01}],
        "measured": [{"file": "rec.csv", "scale": 1e-3}],
        "wheel_flat": [{"wheel": 3, "length": 0.05}],
        "out_of_round": [{"wheel": "all", "order": 20, "amplitude": 2e-5}],
    }
    s, p = build(spec, base_dir=tmp_path)
    assert p == []
    kinds = [type(r) for r in s.rail_terms]
    assert kinds == [PSDProfile, Harmonic, CosineDip, WeldedJoint, RailJoint, MeasuredProfile]
    psd = s.rail_terms[0]
    # defaults: the spectrum's band, the whole track, λ_min/32 grid, IFFT
    assert (psd.wavelength_min, psd.wavelength_max) == (1.0, 80.0)
    assert (psd.x_min, psd.x_max, psd.method) == (0.0, 200.0, "ifft")
    assert s.rail_terms[3].length == 1.0  # welded joint default length [m]
    assert s.rail_terms[5].eta.tolist() == [0.0, 0.5e-3, 0.0]  # elevation -> deficit, mm -> m
    # wheel defects on the right wheels; "all" = 1..N; one object shared by all wheels
    assert sorted(s.wheel_terms) == list(range(1, N + 1))
    assert [type(d) for d in s.wheel_terms[3]] == [WheelFlat, OutOfRound]
    assert s.wheel_terms[3][0].phase == pytest.approx(np.pi)  # default: flat on top at t = 0
    assert all(s.wheel_terms[w][-1] is s.wheel_terms[1][-1] for w in range(1, N + 1))


def test_single_table_and_wheel_lists_are_accepted():
    s, p = build({"dip": {"position": 5.0, "length": 1.0, "depth": 1e-3},
                  "wheel_flat": [{"wheel": [1, 5], "length": 0.04, "shape": "rounded", "depth": 0.3e-3}]})
    assert p == []
    assert isinstance(s.rail_terms[0], CosineDip)
    assert sorted(s.wheel_terms) == [1, 5] and s.wheel_terms[1][0].shape == "rounded"


@pytest.mark.parametrize("spec, problem", [
    # table shape
    ([1, 2], "irregularity = [1, 2]: must be a table"),
    ({"bumps": []}, "irregularity.bumps: unknown key (known: random, harmonic, dip, welded_joint, joint, measured, measured3d, wheel_flat, out_of_round, roughness, wheel_roughness)"),
    ({"dip": 3}, "irregularity.dip = 3: must be an array of tables ([[irregularity.dip]])"),
    ({"dip": [7]}, "irregularity.dip[0] = 7: must be a table"),
    ({"dip": [{"position": 1, "length": 1, "depth": 1e-3, "width": 2}]},
     "irregularity.dip[0].width: unknown key (known: position, length, depth)"),
    # random
    ({"random": [{"spectrum": "x"}]},
     "irregularity.random[0].spectrum = 'x': must be one of german-low, german-high, fra-1..fra-6, chinese-ballastless"),
    ({"random": [{}]}, "irregularity.random[0].spectrum: missing (required)"),
    ({"random": [{"spectrum": "german-low", "seed": 1.5}]}, "irregularity.random[0].seed = 1.5: must be an integer >= 0"),
    ({"random": [{"spectrum": "german-low", "seed": True}]}, "irregularity.random[0].seed = True: must be an integer >= 0"),
    ({"random": [{"spectrum": "german-low", "wavelength": [80, 1]}]},
     "irregularity.random[0].wavelength = [80, 1]: must be [min, max] with min < max and min > 0 [m]"),
    ({"random": [{"spectrum": "german-low", "wavelength": [0, 1]}]}, "irregularity.random[0].wavelength = [0, 1]: must be [min, max] with min < max and min > 0 [m]"),
    ({"random": [{"spectrum": "german-low", "wavelength": 80}]}, "irregularity.random[0].wavelength = 80: must be [min, max] with min < max and min > 0 [m]"),
    ({"random": [{"spectrum": "chinese-ballastless", "wavelength": [1, 80]}]},
     "irregularity.random[0].wavelength = [1.0, 80.0]: must lie within [2, 200] m, where chinese-ballastless is defined"),
    ({"random": [{"spectrum": "german-low", "x_range": [-10, 100]}]},
     "irregularity.random[0].x_range = [-10.0, 100.0]: must lie within the track [0, 200] m"),
    ({"random": [{"spectrum": "german-low", "dx": 0.5}]},
     "irregularity.random[0].dx = 0.5: must be <= wavelength min / 8 = 0.125 m to resolve the shortest wave"),
    ({"random": [{"spectrum": "german-low", "dx": -1}]}, "irregularity.random[0].dx = -1: must be > 0 [m]"),
    ({"random": [{"spectrum": "german-low", "method": "fft"}]},
     "irregularity.random[0].method = 'fft': must be one of ifft, trig"),
    ({"random": [{"spectrum": "german-low", "scale": "2"}]}, "irregularity.random[0].scale = '2': must be a number"),
    ({"random": [{"spectrum": "german-low", "taper": -1}]}, "irregularity.random[0].taper = -1: must be >= 0 [m]"),
    ({"random": [{"spectrum": "german-low", "taper": 150}]}, "irregularity.random[0].taper = 150.0: must be between 0 and (x_max - x_min)/2 = 100 [m]"),
    # harmonic
    ({"harmonic": [{"amplitude": 1e-3}]}, "irregularity.harmonic[0].wavelength: missing (required)"),
    ({"harmonic": [{"wavelength": -2, "amplitude": 1e-3}]}, "irregularity.harmonic[0].wavelength = -2: must be > 0 [m]"),
    ({"harmonic": [{"wavelength": 2, "amplitude": 1e-3, "phase": "pi"}]},
     "irregularity.harmonic[0].phase = 'pi': must be a number [rad]"),
    ({"harmonic": [{"wavelength": 2, "amplitude": 1e-3, "x_range": [300, 400]}]},
     "irregularity.harmonic[0].x_range = [300.0, 400.0]: must overlap the track [0, 200] m"),
    # dip, welded joint, joint
    ({"dip": [{"position": 10, "length": 0, "depth": 1e-3}]}, "irregularity.dip[0].length = 0: must be > 0 [m]"),
    ({"dip": [{"position": 500, "length": 1, "depth": 1e-3}]}, "irregularity.dip[0].position = 500.0: must lie on the track [0, 200] m"),
    ({"dip": [{"position": 10, "length": 1}]}, "irregularity.dip[0].depth: missing (required)"),
    ({"welded_joint": [{"position": 10, "depth": 3e-4, "short_length": 2.0}]},
     "irregularity.welded_joint[0].short_length = 2.0: must be <= length = 1 [m]"),
    ({"welded_joint": [{"position": 10, "depth": 3e-4, "short_depth": 1e-4}]},
     "irregularity.welded_joint[0].short_depth = 0.0001: needs short_length (the short wave's length) [m]"),
    ({"joint": [{"position": 10, "depth": 1e-3, "angle": 1.0}]}, "irregularity.joint[0].angle = 1.0: must be in (0, 0.7854) [rad]"),
    ({"joint": [{"position": 10, "depth": -1e-3, "angle": 0.01}]}, "irregularity.joint[0].depth = -0.001: must be >= 0 [m]"),
    ({"joint": [{"position": 10, "depth": 1e-3, "angle": 0.01, "step": -2e-3}]},
     "irregularity.joint[0].step = -0.002: depth + step must be >= 0 (depth = 0.001 m)"),
    # measured
    ({"measured": [{}]}, "irregularity.measured[0].file: missing (required)"),
    ({"measured": [{"file": "nope.csv"}]}, "irregularity.measured[0].file = 'nope.csv': does not exist"),
    ({"measured": [{"file": "x.csv", "convention": "up"}]},
     "irregularity.measured[0].convention = 'up': must be one of elevation, deficit"),
    ({"measured": [{"file": "x.csv", "elevation_column": -1}]},
     "irregularity.measured[0].elevation_column = -1: must be an integer >= 0"),
    # wheel defects
    ({"wheel_flat": [{"length": 0.05}]}, "irregularity.wheel_flat[0].wheel: missing (required)"),
    ({"wheel_flat": [{"wheel": 9, "length": 0.05}]}, "irregularity.wheel_flat[0].wheel = 9: must be a wheel of this train (wheels 1..8)"),
    ({"wheel_flat": [{"wheel": 0, "length": 0.05}]}, 'irregularity.wheel_flat[0].wheel = 0: must be a wheel number >= 1, a list of them, or "all"'),
    ({"wheel_flat": [{"wheel": "front", "length": 0.05}]}, "irregularity.wheel_flat[0].wheel = 'front': must be a wheel number >= 1, a list of them, or \"all\""),
    ({"wheel_flat": [{"wheel": 1}]}, "irregularity.wheel_flat[0].length = None: a fresh flat needs exactly one of length and depth (the other follows from the wheel radius)"),
    ({"wheel_flat": [{"wheel": 1, "length": 0.05, "shape": "square"}]},
     "irregularity.wheel_flat[0].shape = 'square': must be one of fresh, rounded"),
    ({"wheel_flat": [{"wheel": 1, "length": 2.0}]}, "irregularity.wheel_flat[0].length = 2.0: must be < the wheel diameter 0.86 [m]"),
    ({"out_of_round": [{"wheel": 1, "order": 0, "amplitude": 1e-5}]},
     "irregularity.out_of_round[0].order = 0: must be an integer >= 1"),
    ({"out_of_round": [{"wheel": 1, "order": 3}]}, "irregularity.out_of_round[0].amplitude: missing (required)"),
])
def test_every_rule_is_reported_with_its_key(spec, problem):
    s, p = build(spec)
    assert s is None  # any problem -> nothing built
    assert any(m.startswith(problem) for m in p), p


@pytest.mark.parametrize("kw, spec, problem", [
    ({"wheel_radius": None}, {"wheel_flat": [{"wheel": 1, "length": 0.05}]},
     "irregularity.wheel_flat[0] = None: a wheel defect needs the wheel radius > 0 [m]"),
    ({"n_wheels": None}, {"out_of_round": [{"wheel": "all", "order": 3, "amplitude": 1e-5}]},
     'irregularity.out_of_round[0].wheel: "all" needs the number of wheels of the train'),
    ({"track_range": None}, {"random": [{"spectrum": "german-low"}]},
     "irregularity.random[0].x_range: missing (required when the track range is not known)"),
])
def test_rules_that_need_the_train_or_the_track(kw, spec, problem):
    s, p = build(spec, **kw)
    assert s is None and any(m.startswith(problem) for m in p), p


def test_all_problems_at_once_and_custom_key():
    spec = {"random": [{"spectrum": "x", "seed": -1}, {"spectrum": "german-low", "method": "z"}],
            "dip": [{"position": 1e4, "length": -1, "depth": 1e-3}],
            "wheel_flat": [{"wheel": 99, "length": 0.05}]}
    p = ["earlier"]
    assert irregularity_from_spec(spec, p, key="line.irr", track_range=TRACK, wheel_radius=R, n_wheels=N) is None
    assert p[0] == "earlier"  # appends only
    got = p[1:]
    # two problems in random[0], one in random[1], two in the dip (its own rule and the
    # track rule on the key that did pass), one wheel: six, all prefixed with the key
    assert len(got) == 6, got
    assert all(m.startswith("line.irr.") for m in got)
    assert any(m.startswith("line.irr.random[1].method") for m in got)
    assert any(m.startswith("line.irr.dip[0].position = 10000.0: must lie on the track") for m in got)
