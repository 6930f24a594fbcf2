"""The 3D run's summary: per wheel and side the 2D wheel indices of the vertical load Q plus
the lateral force and derailment coefficient; per wheelset H and lateral displacement; the
carbody (vertical comfort as in 2D, lateral peak), the rails at the wheels.

`wheels["car1.wheel[i].left"]` / `["...right"]` carry the 2D fields (static_load_N,
max_force_N, min_force_N, max_load_reduction_rate = ΔQ/Q̄, time_of_max_s, percentiles_N,
filtered) plus `max_lateral_force_N` (largest |Y|) and `max_derailment_coefficient` (largest
σY/Q: outward positive, the flange-climb side; docs/3d.md).
"""
from __future__ import annotations

import numpy as np

from .indices import START_SETTLING_TIME, evaluation_window, summarize


def _peak(names, col, sel, suffix):
    cols = [col[n] for n in names if n.endswith(suffix)]
    return float(np.max(np.abs(sel[:, cols]))) if cols and len(sel) else None


def summarize3d(plan, rec, scheme, static_loads: dict, wall: float, static: bool, error) -> dict:
    from .master import run_facts

    sc = plan.scenario
    sim, out_cfg = sc["simulation"], sc["output"]
    time, rows = rec.table()
    names = rec.names
    col = {n: i for i, n in enumerate(names)}
    settle = START_SETTLING_TIME * sc["train"]["speed"] if static else sim["run_in"]
    mask, window, notes = evaluation_window(rows[:, col["car1.wheelset[1].x"]], plan.x_start,
                                            settle, out_cfg["evaluate"])
    # the wheel loads Q as the 2D wheel forces F (indices raw and filtered), and the carbody,
    # monitors
    s = summarize(names, time, rows, static_loads, mask, out_cfg["filter_cutoff"],
                  forces=[n for n in names if ".wheel[" in n and n.endswith(".Q")],
                  bands=out_cfg["bands"], quantile=out_cfg["quantile"])
    sel = rows[mask]
    wheels, wheelsets = s["wheels"], {}
    for key, w in wheels.items():
        w.update({"max_lateral_force_N": float(np.max(np.abs(sel[:, col[key + ".Y"]]))),
                  "max_derailment_coefficient": float(np.max(sel[:, col[key + ".YQ"]]))})
    for name in names:
        if name.endswith(".H") and len(sel):
            key = name[:-2]
            wheelsets[key] = {"max_lateral_force_H_N": float(np.max(np.abs(sel[:, col[name]]))),
                              "max_lateral_displacement_m": float(np.max(np.abs(sel[:, col[key + ".y"]]))),
                              "max_gauge_widening_m": float(np.max(sel[:, col[key + ".gauge_widening"]]))}
    s["wheels"] = wheels
    s["wheelsets"] = wheelsets
    values = list(wheels.values())
    s.update({
        "model": "3d",
        "max_lateral_force_N": max((w["max_lateral_force_N"] for w in values), default=None),
        "max_derailment_coefficient": max((w["max_derailment_coefficient"] for w in values), default=None),
        "max_wheelset_lateral_force_N": max((w["max_lateral_force_H_N"] for w in wheelsets.values()),
                                            default=None),
        "max_carbody_lateral_acceleration_m_s2": _peak(names, col, sel, ".carbody.ay"),
        "max_rail_displacement_m": _peak(names, col, sel, ".rail.z"),
        "max_rail_lateral_displacement_m": _peak(names, col, sel, ".rail.y"),
        "max_rail_roll_rad": _peak(names, col, sel, ".rail.roll"),
        "max_gauge_widening_m": max((w["max_gauge_widening_m"] for w in wheelsets.values()), default=None),
    })
    s["evaluation"] = window
    s["warnings"] = notes + s["warnings"]
    s["notes"] = list(getattr(plan, "notes", []))  # how the plan read the scenario (master3d)
    s.update(run_facts(plan, rec, scheme, wall, static, error))
    return s
