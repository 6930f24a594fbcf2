"""The track package against the results of the single-preset module it replaced.

tests/data/track_regression.npz was written by the previous track module (`tti_track_fe.py`,
commit 082d7c0) on the cases below, e2e_regression.npz by the same module's FMU driven by the
current master and vehicle FMU (whose static start now also sets the wheels' velocities on a
rough track, which changes the first metres by design): a preset over its whole length must give
the previous module's results to 1e-9 relative (the issue's rule; round-off differences of the
new assembly order and the non-uniform mesh search are ~1e-11).
"""
from pathlib import Path

import numpy as np
import pytest

import tti_track as fe

DATA = Path(__file__).parent / "data"
CASES = {
    "rigid": lambda: fe.preset("rigid", length=30.0),
    "slab": lambda: fe.preset("slab", length=40.0),
    "ballast": lambda: fe.preset("ballast", length=30.0, elements_per_bay=4),
    "slab_timoshenko": lambda: fe.preset("slab", length=40.0, **{
        "rail.shear": 2.385e8, "slab.joint_shear": 0.0, "slab.joint_bending": 0.0}),
}


def _close(got, want, what):
    err = np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300)
    assert err < 1e-9, f"{what}: relative difference {err:.2e}"


@pytest.mark.parametrize("name", CASES)
def test_preset_reproduces_the_previous_module(name):
    ref = np.load(DATA / "track_regression.npz")
    m = fe.TrackModel(CASES[name]())
    dt, V = 1e-4, 83.0
    x0, F = np.array([12.0, 9.5, 0.0, 0.0]), np.array([7e4, 6.5e4, 0.0, 0.0])
    m.static_solve(x0, F, speed=V)  # the moving static start
    zs = []
    for n in range(1, 201):  # loads moving at 83 m/s with a varying amplitude
        x = x0 + V * dt * n
        Fn = F * (1 + 0.2 * np.sin(n / 7.0))
        Fn[2:] = 0
        m.step(x, Fn, dt)
        zs.append(np.concatenate(m.rail_response(x)))
    _close(np.array(zs), ref[f"{name}.z"], "rail z, v under the loads")
    _close(m.x_nodes, ref[f"{name}.x_nodes"], "rail nodes")
    rail_u = np.array([m.u[d] if d >= 0 else 0.0 for d in m.rail_dofs[:, 0]])
    _close(rail_u, ref[f"{name}.rail_u"], "rail displacement at the nodes")
    _close(m.fastener_forces(), ref[f"{name}.fastener"], "fastener forces")
    _close(np.array([m.ground_force(), m.energy()]), ref[f"{name}.ground"], "ground force, energy")
    _close(m.influence(np.array([12.5, 10.0]), dt), ref[f"{name}.influence"], "influence matrix")
    mon = m.monitor(np.array([12.3, 14.0, 15.1]))
    for q in ("rail.z", "rail.v", "rail.a", "slab.z", "slab.a", "fastener.F"):
        if np.any(ref[f"{name}.mon.{q}"]):
            _close(mon[q], ref[f"{name}.mon.{q}"], f"monitor {q}")
        else:
            assert not np.any(mon[q])


@pytest.mark.parametrize("name, path, overrides", [
    ("default", None, {"distance": 6.0}),
    ("ballast_dip", "examples/ballast_dip.toml", {"distance": 6.0}),
    ("three_car", "examples/three_car_train.toml", {"distance": 3.0}),
    ("lagged", None, {"distance": 2.0, "scheme": "lagged", "dt": 2e-5}),
])
@pytest.mark.slow
def test_scenarios_reproduce_the_previous_module(name, path, overrides):
    """Through the FMUs and the master: wheel forces and the rail under wheel 1. The iterative
    scheme runs with a tight tolerance (1e-11 of the static load) so that the comparison
    measures the track, not where the Newton iteration happened to stop."""
    from cosim.master import prepare, run_scenario

    root = Path(__file__).resolve().parents[1]
    sim = {"tolerance": 1e-11, "max_iterations": 60, **overrides} if "scheme" not in overrides \
        else dict(overrides)
    plan = prepare(str(root / path) if path else None, {"simulation": sim})
    out = run_scenario(plan, write=False)
    _, rows = out.recorder.table()
    names = out.recorder.names
    cols = [i for i, n in enumerate(names)
            if (n.endswith(".F") and "wheel" in n) or n.endswith("rail[1].z")]
    _close(rows[:, cols], np.load(DATA / "e2e_regression.npz")[name], name)


@pytest.mark.parametrize("name, bandwidth", [("rigid", 3), ("ballast", 6), ("slab", 11)])
def test_band_order_is_the_previous_one(name, bandwidth):
    """DOFs ordered by x with the layer as tie-break: the half bandwidths of the previous module
    (the banded solve's cost grows with it; a round-off in a node position once raised slab's
    to 13 by flipping the order of rail and slab DOFs at one x)."""
    assert fe.TrackModel(fe.preset(name, length=200.0)).bandwidth == bandwidth
