"""The 3D summary's filtered wheel-load indices: per wheel as in 2D, and over the train."""
from pathlib import Path

import numpy as np
from test_run3d import DT, V, _system3d, irr, law  # noqa: F401  (law: the module's fixture)

from cosim.coupling3d import Interaction3D, make_scheme3d
from cosim.execution import Limits, run_loop
from cosim.execution3d import check_state3d, initialize3d
from cosim.master3d import Plan3D
from cosim.scenario import check_scenario
from cosim.summary3d import summarize3d
from cosim.system3d import Recorder3D
import pytest


@pytest.mark.slow
def test_filtered_wheel_loads_are_summarized_over_the_train(law, tmp_path):  # noqa: F811
    system, n = _system3d(), 300
    rec = Recorder3D(system, n + 1)
    io = Interaction3D(system, law, irr, V, np.zeros(4))
    run_loop(io, make_scheme3d("exact"), initialize3d(io, static=True), DT, n, [rec], Limits(),
             check=check_state3d)
    sc = check_scenario({"simulation": {"model": "3d"}})
    fmu = Path(tmp_path / "fake.fmu")
    fmu.write_bytes(b"x")
    plan = Plan3D(sc, fmu, fmu, 4, 20.0, n, n * DT, law, irr, 0.46)
    static = {f"car1.wheel[{i}].{s}": 70e3 for i in range(1, 5) for s in ("left", "right")}
    s = summarize3d(plan, rec, make_scheme3d("exact"), static, 1.0, True, None)
    per_wheel = [w["filtered"] for w in s["wheels"].values()]
    assert len(per_wheel) == 8
    # the train's filtered indices are the extremes of the wheels' (exact: the same floats)
    assert s["filtered"]["cutoff_Hz"] == sc["output"]["filter_cutoff"]
    assert s["filtered"]["max_force_N"] == max(w["max_force_N"] for w in per_wheel)
    assert s["filtered"]["min_force_N"] == min(w["min_force_N"] for w in per_wheel)
    assert s["filtered"]["max_load_reduction_rate"] == max(w["max_load_reduction_rate"]
                                                           for w in per_wheel)
    # filtering removes peaks: the filtered range lies within the raw one
    assert s["min_force_N"] <= s["filtered"]["min_force_N"] <= s["filtered"]["max_force_N"] \
        <= s["max_force_N"]
