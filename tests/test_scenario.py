"""Scenario checking: every rule reports key path, value and rule; all problems at once."""
from __future__ import annotations

import pytest

from cosim.errors import ScenarioError
from cosim.scenario import check_scenario, load_scenario, schema_markdown

BAD = [  # (tables, expected fragment of the problem)
    ({"simulation": {"dtt": 1e-4}}, "simulation.dtt: unknown key"),
    ({"simulaton": {}}, "simulaton: unknown section"),
    ({"simulation": {"dt": "small"}}, "simulation.dt = 'small': must be a number"),
    ({"simulation": {"dt": -1e-4}}, "simulation.dt = -0.0001: must be > 0"),
    ({"simulation": {"dt": 5e-3}}, "simulation.dt = 0.005: must be <= 1e-3 s"),
    ({"simulation": {"scheme": "jacobi"}}, "simulation.scheme = 'jacobi': must be one of lagged"),
    ({"simulation": {"end_time": 1.0, "distance": 10.0}}, "give one of them, not both"),
    ({"simulation": {"max_iterations": 0}}, "simulation.max_iterations = 0: must be an integer >= 1"),
    ({"train": {"speed": -10.0}}, "train.speed = -10.0: must be >= 0"),
    ({"train": {"cars": 1.5}}, "train.cars = 1.5: must be an integer"),
    ({"train": {"vehicle": "ICE"}}, "train.vehicle = 'ICE': must be one of CRH3, CRH2"),
    ({"train": {"fmu": "missing.fmu"}}, "train.fmu = 'missing.fmu': file not found"),
    ({"track": {"preset": "concrete"}}, "track.preset = 'concrete': must be one of slab"),
    ({"track": {"length": 0.0}}, "track.length = 0.0: must be > 0"),
    ({"track": {"monitors": [10.0, 500.0]}}, "track.monitors[1] = 500.0: must lie on the track"),
    ({"output": {"plots": "yes"}}, "output.plots = 'yes': must be true or false"),
    ({"simulation": {"model": "3d"}, "track": {"length": 2000.0, "window": {"length": 125.0}}},
     "track.window: the moving track window is 2D only"),
]


@pytest.mark.parametrize("tables,fragment", BAD, ids=[b[1][:40] for b in BAD])
def test_each_rule_is_reported(tables, fragment):
    with pytest.raises(ScenarioError) as e:
        check_scenario(tables)
    assert any(fragment in p for p in e.value.problems), e.value.problems


def test_all_problems_reported_at_once():
    tables = {"simulation": {"dt": -1.0, "scheme": "x"}, "train": {"speed": -1.0, "cars": 0},
              "track": {"bogus": 1}}
    with pytest.raises(ScenarioError) as e:
        check_scenario(tables)
    # five independent mistakes -> five problems, none hidden behind the first
    assert len(e.value.problems) == 5, e.value.problems


def test_defaults_fill_in():
    sc = check_scenario({})
    assert sc["simulation"]["dt"] == 1e-4
    assert sc["simulation"]["scheme"] == "exact"
    assert sc["track"]["preset"] == "slab"


def test_bad_toml_and_missing_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[simulation\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.toml")


def test_default_scenario_loads():
    sc = load_scenario(None)
    assert sc["train"]["vehicle"] == "CRH3"
    assert abs(sc["train"]["speed"] - 350 / 3.6) < 1e-6


def test_docs_list_every_key():
    """docs/scenario.md embeds the generated key tables: regenerate the tables (command in the doc) if this fails."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    assert schema_markdown() in doc


def test_2d_only_keys_in_3d_are_warned():
    """output.checkpoint_every does nothing in a 3D run: said, not refused (every 2D scenario
    runs in 3D); [contact] sets the 3D normal stiffness (the 3D plan's note, tests/
    test_2d_study_in_3d.py), so the scenario check says nothing of it."""
    sc = check_scenario({"simulation": {"model": "3d"}, "contact": {"G": 4e-8},
                         "output": {"checkpoint_every": 0.1}})
    assert not any(w.startswith("contact") for w in sc.warnings), sc.warnings
    assert any(w.startswith("output.checkpoint_every = 0.1: no checkpoint") for w in sc.warnings)
    quiet = check_scenario({"simulation": {"model": "3d"}, "contact": {"law": "hertz"}})
    assert not any("3D" in w for w in quiet.warnings), quiet.warnings
