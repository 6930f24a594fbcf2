"""The exact scheme: the track predicts z = z_free + C F at the new wheel positions (its outputs
contact[k].z_free and contact[k].compliance[j]), the master solves the contact with it, the track
steps once. It must reproduce the monolithic reference (which solves the same equations in one
process) to round-off, with one track solve per macro step."""
import numpy as np

from cosim.master import prepare, run_scenario
from cosim.reference import Monolithic
import pytest

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def _forces(out):
    _, rows = out.recorder.table()
    names = out.recorder.names
    return rows[:, [names.index(f"car1.wheel[{i}].F") for i in range(1, 5)]]


def test_exact_scheme_is_the_monolithic_reference():
    """Default scenario (German low-interference irregularity, slab track, 350 km/h), 4 m."""
    plan = prepare(None, {"simulation": {"distance": 4.0, "scheme": "exact"}})
    assert plan.scheme == "exact"
    out = run_scenario(plan, write=False)
    ref = Monolithic.from_plan(plan)
    ref.initialize()
    F_ref = [ref.F.copy()]
    ref.run(plan.n_steps, record=lambda m: F_ref.append(m.F.copy()))
    # same equations, the contact solved by Newton to 1e-9 of the static load on both sides:
    # the difference is round-off of the two linear-algebra paths (observed ~1e-8 N of 76 kN)
    assert np.max(np.abs(_forces(out) - np.array(F_ref))) < 1e-5
    s = out.summary["scheme"]
    assert s["scheme"] == "exact" and s["iterations_max"] == 1  # one track step per macro step


def test_tensionless_track_falls_back_to_iterative(tmp_path):
    """A track with tensionless supports predicts only for its current open set: the plan runs
    the iterative scheme instead, and says so."""
    p = tmp_path / "s.toml"
    p.write_text('[simulation]\ndistance = 2.0\nscheme = "exact"\n[track]\ngravity = true\n'
                 '[[track.section]]\nkind = "double_block"\nx = [0.0, 65.0]\n'
                 'subgrade = "tensionless"\n')
    plan = prepare(p)
    assert plan.scheme == "iterative"
    assert any("running the iterative scheme" in w for w in plan.warnings)


@pytest.mark.slow
def test_both_schemes_agree_on_a_rough_ballast_track():
    """The exact and the iterative scheme give the same forces to the iterative tolerance
    (1e-5 of the static load, ~0.6 N on the CRH2 car)."""
    runs = {}
    for s in ("exact", "iterative"):
        plan = prepare(EXAMPLES / "ballast_dip.toml", {"simulation": {"distance": 4.0, "scheme": s},
                                                    "train": {"x_start": 52.0}})
        runs[s] = _forces(run_scenario(plan, write=False))
    assert np.max(np.abs(runs["exact"] - runs["iterative"])) < 2.0
