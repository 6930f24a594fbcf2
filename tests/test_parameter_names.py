"""Scenario parameters the FMU cannot take are named, not passed on (a calculatedParameter has no
setter: pythonfmu would end the instance fatally), and a 2D vehicle name in a 3D run sets its
3D name (tests/test_2d_study_in_3d.py: the conflicts)."""
from __future__ import annotations

import pytest

from cosim.errors import ScenarioError
from cosim.master import prepare

SHORT = {"distance": 2.0}


def _problems(overrides: dict) -> list[str]:
    with pytest.raises(ScenarioError) as e:
        prepare(None, overrides)
    return e.value.problems


def test_a_calculated_parameter_is_refused_by_name():
    problems = _problems({"simulation": SHORT, "train": {"parameters": {"zhai.max_stable_step": 1.0}}})
    assert any('train.parameters."zhai.max_stable_step" = 1.0: cannot be set: the FMU computes it'
               in p for p in problems), problems


@pytest.mark.slow
def test_3d_run_takes_the_2d_vehicle_names_as_the_3d_ones():
    plan = prepare(None, {"simulation": {**SHORT, "model": "3d"},
                          "train": {"parameters": {"primary.stiffness": 1.2e6, "wheel_radius": 0.45}}})
    assert plan.vehicle_parameters == {"primary.stiffness_z": 1.2e6, "wheelset.radius": 0.45}
    assert plan.wheel_radius == 0.45  # the FMU took it: the contact table's r0
