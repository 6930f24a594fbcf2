"""Monitor layers (`monitors = [{x, layer}]`): each layer's z, v, a and the force in the springs
below it, against static hand calculations (load sharing through the layers, a rigid slab on its
foundation), the kinds' layer lists, the plain-number form bit for bit as before, the scenario's
check of a layer the track does not have.

Forces: rail.F and girder.F per support [N] (nearest fastener, nearest bearing), slab.F, base.F
and subgrade.F per metre of track [N/m]; the integrals over x below use Simpson's rule on panels
between the layers' nodes, exact for the cubic (Hermite) displacement fields of the beam kinds.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tti_track as fe
from tti_track.layout import GRAVITY
from tti_track.substructures import KINDS
from tti_track.substructures.continuum import DEFAULT_LAYERS

DATA = Path(__file__).parent / "data"
P = 7.0e4  # static wheel load [N]


def model(kind, x1, gravity=False, **params):
    lay = {"sections": [{"kind": kind, "x": [0.0, x1], **params}], "gravity": gravity,
           "z_from": "weightless"}  # total displacements: the closed forms include the weight
    return fe.TrackModel(fe.parse_layout(lay))


def integral(m, nodes, key):
    """Simpson's rule of monitor quantity `key` [N/m] over panels between `nodes` [m] (each
    panel inside one element of the layers: exact for their cubic fields)."""
    a, b = nodes[:-1], nodes[1:]
    eps = 1e-9  # just inside the panel: a node where two slabs meet belongs to both
    v = m.monitor(np.concatenate([a + eps, 0.5 * (a + b), b - eps]))[key]
    n = a.size
    return float(np.sum((b - a) / 6.0 * (v[:n] + 4.0 * v[n:2 * n] + v[2 * n:])))


def slab_nodes(m, length, pitch):
    """Node positions of the slab kind's slab and base: ends, fasteners, slab joints (mid-bay)."""
    s = m.layout.sections[0].fastener.spacing
    joints = (np.arange(1, 100) * round(pitch / s) - 0.5) * s
    return np.unique(np.round(np.concatenate([[0.0, length], m.x_fasteners,
                                              joints[joints < length]]), 9))


# ----------------------------------------------------------------------------- layer lists
def test_every_kind_lists_its_layers_as_the_master_does():
    """The FMU's substructures and the master's table (cosim.layout) name the same layers."""
    from cosim.layout import KIND_LAYERS, LAYERS, continuum_layers, kind_layers

    assert set(KINDS) == set(KIND_LAYERS)
    for kind, cls in KINDS.items():
        got = ("rail",) + tuple(cls.monitor_layers(cls.Params()))
        assert got == KIND_LAYERS[kind], kind
        assert all(layer in LAYERS for layer in got)
    assert KIND_LAYERS["bridge"] == ("rail", "slab", "girder")
    assert KIND_LAYERS["rigid"] == ("rail",)
    # a continuum's stack decides: both sides read it the same way
    stacks = [DEFAULT_LAYERS, DEFAULT_LAYERS[:1], DEFAULT_LAYERS[:2],
              [DEFAULT_LAYERS[0], dict(DEFAULT_LAYERS[2])],         # the surface right below
              [DEFAULT_LAYERS[0], DEFAULT_LAYERS[1], DEFAULT_LAYERS[3], DEFAULT_LAYERS[2]]]
    for stack in stacks:
        params = KINDS["continuum"].Params(layers=stack)
        fmu = ("rail",) + KINDS["continuum"].monitor_layers(params)
        assert fmu == continuum_layers(stack) == kind_layers("continuum", {"layers": stack})
    assert continuum_layers(DEFAULT_LAYERS[:1]) == ("rail", "slab")
    assert continuum_layers([DEFAULT_LAYERS[0], dict(DEFAULT_LAYERS[2])]) == ("rail", "slab",
                                                                              "subgrade")


# ----------------------------------------------------------------------------- slab kind
@pytest.mark.parametrize("gravity", [False, True])
def test_slab_layers_share_the_load_and_a_rigid_slab_sinks_by_load_over_stiffness(gravity):
    """A 13 m slab section whose slab and base are 1e6 times stiffer in bending (beta L = 0.16:
    rigid) under a static wheel load at its middle.

    Load sharing: the springs below each layer carry what reaches it plus its weight:
    int slab.F = sum of fastener forces + g m_slab L, int base.F = int slab.F + g m_base L
    (= int subgrade.F), and that is the model's own ground force. The rail's pinned ends take
    what the rail does not pass on, so the fastener sum (not P) is the structure's load; the
    rail ends and fasteners together carry P + the rail's weight exactly.
    Rigid slab: base.z = (load on the base) / (k_subgrade L), base.F = (load on the base) / L.
    """
    L = 13.0
    m = model("slab", L, gravity, length=L, E=3.6e16, base_E=3.0e16)
    sl = m.layout.sections[0].params
    m.static_solve(np.array([L / 2]), np.array([P]))
    nodes = slab_nodes(m, L, sl.length)
    fasteners = float(m.fastener_forces().sum())
    on_slab = integral(m, nodes, "slab.F")
    on_base = integral(m, nodes, "base.F")
    g = GRAVITY if gravity else 0.0
    # Simpson exact for the cubic fields: only round-off of the ~1e5 N sums (1e-9 relative)
    assert on_slab == pytest.approx(fasteners + g * sl.mass * L, rel=1e-9)
    assert on_base == pytest.approx(on_slab + g * sl.base_mass * L, rel=1e-9)
    assert integral(m, nodes, "subgrade.F") == on_base
    assert on_base == pytest.approx(m.ground_force(), rel=1e-9)
    rail_weight = g * m.layout.rail.mass * L
    assert m.ground_force(rail_ends=True) == pytest.approx(P + rail_weight + (on_base - fasteners),
                                                           rel=1e-9)
    # the monitors at the fasteners: rail.F is each fastener's force (as fastener.F)
    at_fasteners = m.monitor(m.x_fasteners)
    np.testing.assert_array_equal(at_fasteners["rail.F"], at_fasteners["fastener.F"])
    assert float(at_fasteners["rail.F"].sum()) == pytest.approx(fasteners, rel=1e-12)

    mid = m.monitor(np.array([L / 2, 1.0, 12.0]))
    # rigid: residual bending ~ (beta L)^4 = 7e-4 of the mean, measured 7e-5 -> 2e-4
    assert mid["base.z"] == pytest.approx(on_base / (sl.subgrade_stiffness * L), rel=2e-4)
    assert mid["subgrade.z"] == pytest.approx(mid["base.z"], rel=0, abs=0)
    assert mid["base.F"] == pytest.approx(on_base / L, rel=2e-4)
    # the mortar is 600 times stiffer than the subgrade: the slab is not rigid against it (beta L
    # = 2.6), so its force is checked against its definition, k_mortar (slab.z - base.z)
    np.testing.assert_allclose(mid["slab.F"], sl.mortar_stiffness * (mid["slab.z"] - mid["base.z"]),
                               rtol=1e-9)
    for q in ("slab.v", "slab.a", "base.v", "base.a"):  # static: at rest
        assert not np.any(mid[q])


def test_slab_layers_of_a_long_track_carry_the_wheel_load():
    """Default slab track, 65 m, load at the middle, no gravity: the deflection bowl dies out
    long before the rail's ends, so every layer's springs carry P (the pinned rail ends' share:
    below 1e-6 of P, measured 3e-9)."""
    L = 65.0
    m = model("slab", L)
    m.static_solve(np.array([32.5]), np.array([P]))
    nodes = slab_nodes(m, L, m.layout.sections[0].params.length)
    assert float(m.fastener_forces().sum()) == pytest.approx(P, rel=1e-6)
    for key in ("slab.F", "base.F", "subgrade.F"):
        assert integral(m, nodes, key) == pytest.approx(P, rel=1e-6), key
    out = m.monitor(np.array([32.5]))
    # attenuation through the layers under the load: force per metre spreads out downwards
    assert out["slab.F"][0] > out["base.F"][0] > 0
    assert out["rail.z"][0] > out["slab.z"][0] > out["base.z"][0] > 0


def test_slab_line_loads_under_a_wheel_against_continuous_layered_beams():
    """Default slab track, 65 m, 70 kN at a fastener in the middle, no gravity. Independent
    estimate: the rail, slab and base as three infinite Euler-Bernoulli beams, the fasteners
    smeared to k_f/s per metre, the mortar and the subgrade as Winkler layers, solved in the
    wavenumber domain, w_i(0) = (1/pi) int_0^inf W_i(xi) dxi. Closed-form bound: with a rigid
    mortar the slab and base are one beam on the subgrade, line load P beta/2 under a point load
    (Hetenyi), beta = (k_sg/(4 (EI_slab + EI_base)))^(1/4) = 0.861 1/m: 30.1 kN/m; the rail spreads
    the load, so the subgrade line load is lower (26.64 kN/m by the layered beams).

    Tolerance 1 %: the discrete fasteners (beta_rail s = 0.8) change the subgrade's share by
    much less than the rail's deflection (measured: subgrade.F +0.17 %, rail.z -0.5 %); the
    mortar's line load right under a fastener is a local peak the smeared model cannot have
    (64 kN/m vs 42.6 kN/m smeared), so only its bounds are checked."""
    from scipy.integrate import quad

    L = 65.0
    m = model("slab", L)
    sec = m.layout.sections[0]
    sl, f, rail = sec.params, sec.fastener, m.layout.rail
    EI = (rail.E * rail.I, sl.E * sl.I, sl.base_E * sl.base_I)
    kf, km, ks = f.stiffness / f.spacing, sl.mortar_stiffness, sl.subgrade_stiffness

    def W(xi):
        A = np.array([[EI[0] * xi ** 4 + kf, -kf, 0.0],
                      [-kf, EI[1] * xi ** 4 + kf + km, -km],
                      [0.0, -km, EI[2] * xi ** 4 + km + ks]])
        return np.linalg.solve(A, [P, 0.0, 0.0])

    w = [quad(lambda xi: W(xi)[i], 0.0, 60.0, limit=400)[0] / np.pi for i in range(3)]
    beta = (ks / (4 * (EI[1] + EI[2]))) ** 0.25
    m.static_solve(np.array([32.5]), np.array([P]))
    out = m.monitor(np.array([32.5]))
    assert out["subgrade.F"][0] == pytest.approx(ks * w[2], rel=0.01)
    assert out["base.F"][0] == out["subgrade.F"][0] < P * beta / 2
    assert out["base.z"][0] == pytest.approx(w[2], rel=0.01)
    assert out["rail.z"][0] == pytest.approx(w[0], rel=0.01)
    assert km * (w[1] - w[2]) < out["slab.F"][0] < P / f.spacing  # spread, but < P per bay


def test_layer_velocity_and_acceleration_follow_newmark():
    """z, v, a of a layer are the same linear functional of u, v, a: over a step they obey the
    average-acceleration rule v1 = v0 + dt (a0 + a1) / 2, z1 = z0 + dt v0 + dt^2 (a0 + a1) / 4
    (to round-off of the 1e-5 m displacements)."""
    m = model("slab", 39.0)
    dt, V = 1e-4, 80.0
    m.static_solve(np.array([10.0]), np.array([P]), speed=V)
    pts = np.array([10.2, 10.5, 12.0])
    m.step(np.array([10.0 + V * dt]), np.array([1.3 * P]), dt)
    before = m.monitor(pts)
    m.step(np.array([10.0 + 2 * V * dt]), np.array([0.8 * P]), dt)
    after = m.monitor(pts)
    for layer in ("slab", "base", "subgrade"):
        z0, v0, a0 = (before[f"{layer}.{q}"] for q in "zva")
        z1, v1, a1 = (after[f"{layer}.{q}"] for q in "zva")
        assert np.any(a1)
        np.testing.assert_allclose(v1, v0 + dt * (a0 + a1) / 2, rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(z1, z0 + dt * v0 + dt ** 2 * (a0 + a1) / 4, rtol=1e-8,
                                   atol=1e-16)


# ----------------------------------------------------------------------------- other kinds
@pytest.mark.parametrize("gravity", [False, True])
def test_ballast_forces_per_support(gravity):
    """Ballast: slab = sleeper, base = ballast mass, forces per metre = the rail seat's spring
    force over the sleeper spacing. Summed over the sleepers (times the spacing): the ballast
    springs carry the fasteners' forces plus the sleepers' weight, the subgrade springs that plus
    the ballast masses' weight (the shear springs between ballast masses are internal); exact
    to round-off."""
    m = model("ballast", 30.0, gravity)
    b, s = m.layout.sections[0].params, m.layout.sections[0].fastener.spacing
    m.static_solve(np.array([15.0]), np.array([P]))
    out = m.monitor(m.x_fasteners)
    g = GRAVITY if gravity else 0.0
    n = m.x_fasteners.size
    fasteners = float(m.fastener_forces().sum())
    on_ballast = float(out["slab.F"].sum()) * s
    on_subgrade = float(out["base.F"].sum()) * s
    assert on_ballast == pytest.approx(fasteners + g * b.sleeper_mass * n, rel=1e-9)
    assert on_subgrade == pytest.approx(on_ballast + g * b.ballast_mass * n, rel=1e-9)
    np.testing.assert_array_equal(out["subgrade.F"], out["base.F"])
    # each sleeper's springs in series: F_ballast = k_b (z_sleeper - z_ballast), per metre
    np.testing.assert_allclose(out["slab.F"] * s, b.ballast_stiffness * (out["slab.z"] - out["base.z"]),
                               rtol=1e-9, atol=1e-9 * P)
    np.testing.assert_allclose(out["base.F"] * s, b.subgrade_stiffness * out["base.z"], rtol=1e-9,
                               atol=1e-9 * P)


def bed_nodes(m, length, epb=2):
    s = m.layout.sections[0].fastener.spacing
    return np.unique(np.round(np.concatenate([[0.0, length], m.x_fasteners,
                                              m.x_fasteners[:-1] + s / epb]), 9))


@pytest.mark.parametrize("contact", ["bonded", "tensionless"])
def test_double_block_layers_share_the_load(contact):
    """Double-block track, 39 m, load at the middle. Bonded: the bed/base interface and the
    subgrade carry the fasteners' forces (Simpson exact). Tensionless (bed on base and base on
    subgrade): the forces are the nodes' springs over their tributary lengths, 0 where a spring
    is open (the bowl's ends lift off without gravity); summed with those lengths they carry
    the same load, and none pulls."""
    L = 39.0
    m = model("double_block", L, interface=contact, subgrade=contact)
    m.static_solve(np.array([L / 2]), np.array([P]))
    fasteners = float(m.fastener_forces().sum())
    nodes = bed_nodes(m, L)
    if contact == "bonded":
        for key in ("slab.F", "base.F", "subgrade.F"):
            assert integral(m, nodes, key) == pytest.approx(fasteners, rel=1e-9), key
        return
    trib = np.diff(np.concatenate([[0.0], 0.5 * (nodes[1:] + nodes[:-1]), [L]]))
    out = m.monitor(nodes)
    assert m.open_supports.any()  # the test covers open springs
    for key in ("slab.F", "base.F"):
        assert float(out[key] @ trib) == pytest.approx(fasteners, rel=1e-9), key
        assert np.all(out[key] >= 0)
        assert np.any(out[key] == 0)
    p = m.layout.sections[0].params
    closed = out["base.F"] > 0  # a closed subgrade spring: k (z_base - 0)
    np.testing.assert_allclose(out["base.F"][closed], p.subgrade_stiffness * out["base.z"][closed],
                               rtol=1e-9)


def test_bridge_girder_bearings_carry_the_load():
    """One simply supported girder (32.7 m cell), load at its middle, no gravity: the bed/girder
    interface carries the fasteners' forces, the two bearings share them by the lever rule
    (girder.F is the bearing nearest to x, per rail, N)."""
    m = fe.TrackModel(fe.parse_layout({"sections": [{"kind": "bridge", "x": [0.0, 32.7]}]}))
    p = m.layout.sections[0].params
    m.static_solve(np.array([16.35]), np.array([P]))
    fasteners = float(m.fastener_forces().sum())
    x0 = 0.5 * p.gap
    nodes = np.unique(np.round(np.concatenate([[x0, 32.7 - x0], np.clip(m.x_fasteners, x0, 32.7 - x0),
                                               x0 + p.girder.overhang + np.array([0.0, p.span])]), 9))
    nodes = np.unique(np.concatenate([nodes, 0.5 * (nodes[1:] + nodes[:-1])]))  # elements_per_bay 2
    assert integral(m, nodes, "slab.F") == pytest.approx(fasteners, rel=1e-6)
    bearings = m.monitor(np.array([1.0, 31.7]))["girder.F"]
    # statics of bed + girder (the rail's pinned ends are on the abutments): the bearings carry
    # the fasteners' forces, shared by the lever rule about the bearings at xb (to round-off;
    # the 0.65 m fastener grid is not symmetric about the span's middle: 0.15 % from half each)
    xb = x0 + p.girder.overhang + np.array([0.0, p.span])
    F = m.fastener_forces()
    xf = np.clip(m.x_fasteners, x0, 32.7 - x0)  # a fastener in a half gap sits on the bed's end
    lever = np.array([F @ (xb[1] - xf), F @ (xf - xb[0])]) / p.span
    assert float(bearings.sum()) == pytest.approx(fasteners, rel=1e-7)
    # 1e-7: a bearing force is 1.25e9 N/m times a difference of displacements, the solve's
    # round-off scaled up (measured 1.6e-9)
    np.testing.assert_allclose(bearings, lever, rtol=1e-7)
    np.testing.assert_allclose(bearings, fasteners / 2, rtol=3e-3)
    mid = m.monitor(np.array([16.35]))
    assert mid["girder.z"][0] == mid["bridge.z"][0] > 0


@pytest.mark.slow
def test_continuum_layers_are_top_surfaces_and_their_tractions():
    """Default continuum stack: slab = the top of the track bed, base = the top of the support
    layer, subgrade = the top of the surface layer (the subgrade surface); F = -sigma_zz x width
    just below the layer. Integrated along x the tractions on each horizontal cut carry the
    fasteners' load (measured to 4e-13 on the default mesh: the QM6 edge stresses integrate to
    the element's resultant; 1e-9 leaves room for round-off only)."""
    L = 39.0
    m = model("continuum", L)
    m.static_solve(np.array([L / 2]), np.array([P]))
    fasteners = float(m.fastener_forces().sum())
    grid = np.unique(np.concatenate([[0.0, L], m.x_fasteners]))
    grid = np.unique(np.concatenate([grid, 0.5 * (grid[1:] + grid[:-1])]))
    for key in ("slab.F", "base.F", "subgrade.F"):
        assert integral(m, grid, key) == pytest.approx(fasteners, rel=1e-9), key
    out = m.monitor(np.array([L / 2]), np.array([0.0]))
    assert out["rail.z"][0] > out["slab.z"][0] > 0
    assert out["subgrade.F"][0] == out["base.F"][0] > 0
    # the surface layer's top: the stress probe there gives the same traction
    depth = DEFAULT_LAYERS[0]["thickness"] + DEFAULT_LAYERS[1]["thickness"]
    at = m.monitor(np.array([L / 2]), np.array([depth]))
    assert out["subgrade.F"][0] == pytest.approx(-at["stress.zz"][0] * DEFAULT_LAYERS[2]["width"],
                                                 rel=1e-12)


# ----------------------------------------------------------------------------- plain form
def test_plain_form_is_unchanged_from_before():
    """The twelve quantities of the plain-number form, on the cases of tests/data/
    monitor_plain.npz (written by the code before the monitor layers, commit 8830b1e): the same
    numbers (the layer rows are new rows of the probe matrix; the old rows are untouched). The
    same bits where OpenBLAS runs the kernel the file was written with (OPENBLAS_CORETYPE=Haswell);
    another kernel sums in another order: 1e-13 of the scale on the slab, 1.6e-10 on the bridge's
    displacements under gravity (its preload cancels) and 5e-8 on its accelerations (Newmark's
    4/dt² amplifies the displacements' round-off: 3e-7 m/s² on the girder's 0.04 m/s²), with
    OPENBLAS_CORETYPE=Sandybridge. The bound, 1e-6 of each quantity's scale (accelerations: plus
    1e-5 m/s²), is far below any change of the model and above that."""
    ref = np.load(DATA / "monitor_plain.npz")
    cases = {
        "slab": (fe.preset("slab", length=40.0), [12.3, 14.0, 15.1], None),
        "ballast": (fe.preset("ballast", length=30.0), [12.3, 14.0, 15.1], None),
        "rigid": (fe.preset("rigid", length=30.0), [12.3, 14.0], None),
        "double_block_gravity": (fe.parse_layout({"sections": [
            {"kind": "double_block", "x": [0.0, 39.0]}], "gravity": True}), [12.3, 14.0], None),
        "bridge": (fe.parse_layout({"sections": [
            {"kind": "slab", "x": [0.0, 13.0]}, {"kind": "bridge", "x": [13.0, 45.7]},
            {"kind": "slab", "x": [45.7, 58.7]}], "gravity": True}), [12.3, 20.0, 29.0], None),
        "continuum": (fe.parse_layout({"sections": [
            {"kind": "continuum", "x": [0.0, 26.0]}], "gravity": True}), [12.3, 13.0], [0.0, 1.2]),
    }
    old = ("rail.z", "rail.v", "rail.a", "slab.z", "slab.a", "fastener.F", "stress.xx",
           "stress.zz", "stress.xz", "stress.mises", "bridge.z", "bridge.a")
    for name, (spec, xm, depth) in cases.items():
        m = fe.TrackModel(spec)
        dt, V = 1e-4, 83.0
        x0, F = np.array([12.0, 9.5]), np.array([7e4, 6.5e4])
        m.static_solve(x0, F, speed=V)
        for n in range(1, 31):
            m.step(x0 + V * dt * n, F * (1 + 0.2 * np.sin(n / 7.0)), dt)
        mon = m.monitor(np.array(xm), None if depth is None else np.array(depth))
        for q in old:
            want = ref[f"{name}.{q}"]
            scale = float(np.max(np.abs(want))) if want.size else 0.0
            # accelerations: Newmark's 4/dt² (4e8 1/s²) times the displacements' round-off
            floor = 1e-5 if q.endswith(".a") else 1e-300  # m/s²
            np.testing.assert_allclose(mon[q], want, rtol=0, atol=1e-6 * scale + floor,
                                       err_msg=f"{name} {q}")


# ----------------------------------------------------------------------------- the scenario
def test_a_layer_the_track_does_not_have_is_a_scenario_error():
    from cosim.errors import ScenarioError
    from cosim.scenario import check_scenario

    with pytest.raises(ScenarioError) as e:
        check_scenario({"track": {"monitors": [{"x": 10.0, "layer": "base"},
                                               {"x": 60.0, "layer": "base"},
                                               {"x": 70.0, "layer": "girder"},
                                               {"x": 20.0, "layer": "girder"}],
                                  "section": [{"kind": "slab", "x": [0.0, 52.0]},
                                              {"kind": "bridge", "x": [52.0, 84.7]}]}})
    problems = e.value.problems
    assert len(problems) == 2, problems  # all at once; the two good entries pass
    assert any(p.startswith("track.monitors[1].layer = 'base': at x = 60 m the track is "
                            "section[1] (bridge), which has the layers rail, slab, girder; 'base' "
                            "is a layer of slab, ballast, double_block, continuum, transition")
               for p in problems), problems
    assert any(p.startswith("track.monitors[3].layer = 'girder'") and "is a layer of bridge" in p
               for p in problems), problems
    with pytest.raises(ScenarioError, match=r"track.monitors\[0\].layer = 'slab': at x = 10 m the "
                                            r"track is preset 'rigid', which has the layers rail;"):
        check_scenario({"track": {"preset": "rigid", "monitors": [{"x": 10.0, "layer": "slab"}]}})


def test_layer_channels_and_units():
    """The channels of a layer monitor are its z, v, a, F; the recorder's units per layer."""
    from cosim.layout import monitor_quantities
    from cosim.observer import Recorder
    from cosim.scenario import check_scenario

    sc = check_scenario({"track": {"monitors": [12.0, {"x": 10.0, "layer": "base"},
                                                {"x": 14.0, "layer": "rail"}]}})
    mons = sc["track"]["monitors"]
    assert monitor_quantities(sc, mons[0]) == ("rail.z", "rail.v", "rail.a", "slab.z", "slab.a",
                                               "fastener.F")
    assert monitor_quantities(sc, mons[1]) == ("base.z", "base.v", "base.a", "base.F")
    assert monitor_quantities(sc, mons[2]) == ("rail.z", "rail.v", "rail.a", "rail.F")
    unit = Recorder._monitor_unit
    assert [unit(f"monitor[2].base.{q}") for q in "zvaF"] == ["m", "m/s", "m/s2", "N/m"]
    assert unit("monitor[3].rail.F") == unit("monitor[1].fastener.F") == "N"
    assert unit("monitor[1].girder.F") == "N"
    from cosim.system3d import Recorder3D  # two rails: monitor[k].left|right.<quantity>

    unit3d = Recorder3D._monitor_unit
    assert [unit3d(f"monitor[2].left.{q}") for q in ("rail.z", "rail.y", "rail.roll", "base.z",
                                                      "base.v", "base.a", "base.F", "girder.F")] \
        == ["m", "m", "rad", "m", "m/s", "m/s2", "N/m", "N"]


def test_layer_monitors_through_the_fmu(tmp_path):
    """Through the master and the built track FMU: a layer monitor records exactly its four
    channels with their units, the FMU's variables carry the units in their descriptions, and
    at the end of a short run the channels equal the model's own monitor at the same state
    (the FMU reads the same plan: same numbers, to the recorder's float64)."""
    from fmpy import read_model_description

    from cosim.master import prepare, run_scenario

    path = tmp_path / "s.toml"
    path.write_text("[simulation]\nend_time = 0.002\n[train]\nx_start = 97.0\n[track]\n"
                    "monitors = [100.0, {x = 100.0, layer = \"slab\"}, {x = 100.0, layer = \"base\"},"
                    " {x = 100.0, layer = \"subgrade\"}, {x = 100.0, layer = \"rail\"}]\n")
    plan = prepare(path)
    out = run_scenario(plan, tmp_path / "out", write=False)
    rec = out.recorder
    names = [n for n in rec.names if n.startswith("monitor[")]
    assert names == ["monitor[1].rail.z", "monitor[1].rail.v", "monitor[1].rail.a",
                     "monitor[1].slab.z", "monitor[1].slab.a", "monitor[1].fastener.F"] + [
        f"monitor[{k}].{layer}.{q}" for k, layer in ((2, "slab"), (3, "base"), (4, "subgrade"),
                                                     (5, "rail")) for q in "zvaF"]
    units = dict(zip(rec.names, rec.units))
    assert units["monitor[3].base.F"] == "N/m" and units["monitor[5].rail.F"] == "N"
    assert units["monitor[2].slab.a"] == "m/s2"
    # the same point: the slab layer's z is the plain form's slab.z, rail.F its fastener.F
    np.testing.assert_array_equal(rec.channel("monitor[2].slab.z"), rec.channel("monitor[1].slab.z"))
    np.testing.assert_array_equal(rec.channel("monitor[5].rail.F"), rec.channel("monitor[1].fastener.F"))
    # 3 m ahead of the first wheel the stiff base lifts (its bowl turns negative beyond
    # 3 pi / (4 beta) = 2.6 m, beta = (k / 4 EI)^(1/4) = 0.91 /m): a pull on the bonded subgrade
    assert np.all(rec.channel("monitor[3].base.F") < 0) and np.all(rec.channel("monitor[3].base.z") < 0)
    md = read_model_description(str(plan.track_fmu))
    var = {v.name: v for v in md.modelVariables}
    assert var["monitor[1].base.F"].unit == "N/m"
    assert var["monitor[1].girder.F"].unit == "N"
    assert var["monitor[1].subgrade.a"].unit == "m/s2"
