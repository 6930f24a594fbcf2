"""The two-rail track (tti_track.model3d, lateral.py) against closed forms, the 2D track, and its FMU.

Closed forms for the lateral model: Hetenyi's beam on a Winkler foundation, a bar on a torsional
foundation, the coupled lateral-roll beam on a smeared foundation (Fourier integral), the
pinned-pinned frequency of a rail span; Newmark's second order in dt. The FMU: contract names,
exact-coupling outputs against finite differences of do_steps, rollback, the in-process model.
"""
from ctypes import byref

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Discard, free)
from fmpy.logging import addLoggerProxy
from scipy.integrate import quad

from tti_errors import ParameterError
from tti_track import TrackModel, preset
from tti_track.lateral_params import LateralParams, lateral_from_flat
from tti_track.model3d import TrackModel3D

EI_Z = 2.059e11 * 5.24e-6  # default rail: E (2D rail) * lateral I [N.m2]
K_Y = 4.5e7                # smeared lateral foundation [N/m2]
K_T = 1.7e5                # smeared roll foundation [N.m/m]
DT = 1e-4


def rigid_track(spacing, length=40.0, foot_depth=0.0, epb=2, kind="rigid", **lateral):
    """Two rails on a `kind` section whose fasteners, per rail seat, smear to K_Y and K_T."""
    lat = LateralParams()
    lat.rail.foot_depth = foot_depth
    lat.fastener.stiffness = K_Y * spacing
    lat.fastener.roll_stiffness = K_T * spacing
    for key, value in lateral.items():
        group, attr = key.split("__")
        setattr(getattr(lat, group), attr, value)
    layout = {"sections": [{"kind": kind, "x": [0, length], "fastener": {"spacing": spacing},
                            "elements_per_bay": epb}]}
    return TrackModel3D(layout, lat), lat


def one_load(x, e=0.0, F=0.0, Fy=0.0):
    """(x, e, F, Fy) arrays (2, 1): the load on the left rail, nothing on the right."""
    return (np.array([[x], [x]]), np.array([[e], [0.0]]), np.array([[F], [0.0]]),
            np.array([[Fy], [0.0]]))


def static_head(m, x, **load):
    xs, e, F, Fy = one_load(x, **load)
    m.static_solve(xs, e, F, Fy)
    r = m.response(xs, e)
    return r["y"][0, 0], r["roll"][0, 0], r


# ---------------------------------------------------------------------------- closed forms
def test_static_lateral_deflection_is_hetenyis_beam_on_winkler_foundation():
    """Fasteners every s with k = K_Y s, roll decoupled (foot_depth 0): the shear centre's
    deflection under a lateral point load P, y0 = P beta / (2 K_Y), beta = (K_Y/(4 EI_z))^(1/4).
    Hermite elements are exact for point loads on a beam; what remains is discrete vs smeared
    support, (beta s)^4-small: 7e-6 at s = 0.1 m (beta s = 0.18), 16x less per halving."""
    P = 10e3
    beta = (K_Y / (4 * EI_Z)) ** 0.25
    y0 = P * beta / (2 * K_Y)
    errors = []
    for s in (0.2, 0.1):
        m, lat = rigid_track(s)
        y, roll, _ = static_head(m, m.length / 2, Fy=P)
        y_sc = y - lat.rail.head_height * roll  # the head's y minus the roll's share
        errors.append(abs(y_sc / y0 - 1))
    assert errors[1] < 2e-5
    assert 12 < errors[0] / errors[1] < 20  # fourth order in s


def test_static_torsion_is_a_bar_on_a_torsional_foundation():
    """A pure moment T = F e (vertical force off the centreline, no Fy) on the bar GJ with roll
    springs smeared to K_T: phi0 = T / (2 sqrt(GJ K_T)) (characteristic length sqrt(GJ/K_T) =
    1.07 m). Linear torsion elements are exact between the springs; discrete vs smeared support
    gives (s/l)^2/12-size errors: 2.7e-4 at s = 0.05 m, 4x less per halving."""
    F, e = 70e3, 0.02
    errors = []
    for s in (0.1, 0.05):
        m, lat = rigid_track(s)
        GJ = lat.rail.G * lat.rail.J
        phi0 = F * e / (2 * np.sqrt(GJ * K_T))
        _, roll, r = static_head(m, m.length / 2, e=e, F=F)
        errors.append(abs(roll / phi0 - 1))
        assert r["y"][0, 0] == pytest.approx(lat.rail.head_height * roll, rel=1e-12)  # y_S = 0
    assert errors[1] < 4e-4
    assert 3.5 < errors[0] / errors[1] < 4.5  # second order in s


def _smeared_coupled(P, h, d, GJ):
    """Running-surface y and roll under a lateral force P at the head of a rail on a smeared
    foundation whose lateral springs act d below the shear centre: the Fourier transform of
    EI y'''' + K_Y (y - d phi) = P delta, -GJ phi'' + K_T phi - K_Y d (y - d phi) = P h delta,
    inverted by quadrature (an independent calculation: no finite elements, no fasteners)."""
    def part(xi, which):
        A = np.array([[EI_Z * xi**4 + K_Y, -K_Y * d], [-K_Y * d, GJ * xi**2 + K_T + K_Y * d * d]])
        Y, Phi = np.linalg.solve(A, [P, P * h])
        return Y + h * Phi if which == "y" else Phi
    return [quad(part, 0.0, np.inf, args=(w,), limit=200, epsabs=0)[0] / np.pi for w in "yp"]


def test_lateral_and_roll_couple_through_the_fastener_height():
    """With the fastener's lateral force d = 40 mm below the shear centre, y and phi couple;
    the FE rail against the smeared Fourier solution: discrete vs smeared support, O(s^2):
    1e-4 (y) and 2e-4 (roll) at s = 0.05 m. Without the coupling the answer is 5 % off, so the
    test sees the coupling's size and sign."""
    P = 10e3
    m, lat = rigid_track(0.05, foot_depth=0.04)
    y, roll, _ = static_head(m, m.length / 2, Fy=P)
    GJ = lat.rail.G * lat.rail.J
    y_ref, roll_ref = _smeared_coupled(P, lat.rail.head_height, 0.04, GJ)
    assert y == pytest.approx(y_ref, rel=3e-4)
    assert roll == pytest.approx(roll_ref, rel=5e-4)
    assert roll > 0  # a force to the right at the head rolls the rail right side down
    y_unc, roll_unc = _smeared_coupled(P, lat.rail.head_height, 0.0, GJ)
    assert abs(y_unc / y_ref - 1) > 0.03 and abs(roll_unc / roll_ref - 1) > 0.03


def test_lateral_pinned_pinned_frequency_of_the_rail_span():
    """Rigid fasteners (k = 1e12 N/m laterally and in roll): the lowest lateral mode of the rail
    is the pinned-pinned mode of one bay, f = (pi/s)^2 sqrt(EI_z/m) / (2 pi) = 496 Hz at s = 0.65 m.
    Hermite elements with the consistent mass: O(h^4), 2.6e-4 at 4 and 1.6e-5 at 8 per bay."""
    s, mass = 0.65, 60.64
    f_pp = (np.pi / s) ** 2 * np.sqrt(EI_Z / mass) / (2 * np.pi)
    err = []
    for epb in (4, 8):
        lat = LateralParams()
        lat.rail.foot_depth = 0.0
        lat.fastener.stiffness = lat.fastener.roll_stiffness = 1e12
        m = TrackModel3D({"sections": [{"kind": "rigid", "x": [0, 13.0], "elements_per_bay": epb}]},
                         lat)
        lr = m.rails[0].lateral
        w2 = spla.eigsh(lr.K.tocsc(), k=1, M=lr.M.tocsc(), sigma=0, which="LM")[0]
        err.append(abs(np.sqrt(w2[0]) / (2 * np.pi) / f_pp - 1))
    assert err[1] < 5e-5
    assert 10 < err[0] / err[1] < 22  # fourth order in h


def test_ballast_sleeper_is_a_lateral_spring_in_series():
    """On the `ballast` kind each rail seat has a half sleeper on the ballast's lateral spring:
    statically the fastener and ballast springs act in series, so Hetenyi's formula holds with
    k = k_f k_b / (k_f + k_b) per seat (same tolerance reason as the rigid case)."""
    s, P = 0.1, 10e3
    m, lat = rigid_track(s, kind="ballast", ballast__stiffness=K_Y * s)
    assert m.rails[0].lateral.sleepers > 0
    y, roll, _ = static_head(m, m.length / 2, Fy=P)
    k = 0.5 * K_Y  # two equal springs in series
    beta = (k / (4 * EI_Z)) ** 0.25
    assert y - lat.rail.head_height * roll == pytest.approx(P * beta / (2 * k), rel=2e-5)


@pytest.mark.slow
def test_moving_lateral_load_converges_at_second_order_in_dt():
    """A lateral force and an off-centre wheel load at 80 m/s for 0.02 s from the moving static
    field (no start transient), y under the load at the end, against dt/64: Newmark's average
    acceleration with the loads held over the step is second order. The rates approach 2 from
    above (2.7, 2.3, 2.2 from dt = 1e-4 down: the rail's lateral modes up to ~5 kHz, excited as
    the load passes the fasteners, are resolved only at the smaller steps)."""
    def run(dt):
        m, _ = rigid_track(0.65, length=30.0, foot_depth=0.04)
        x = lambda t: 8.0 + 80.0 * t
        xs, e, F, Fy = one_load(x(0.0), Fy=20e3, e=0.01, F=70e3)
        m.static_solve(xs, e, F, Fy, 80.0)
        for i in range(int(round(0.02 / dt))):
            xs = one_load(x((i + 1) * dt))[0]
            m.step(xs, e, F, Fy, dt)
        return m.response(xs, e)["y"][0, 0]
    ref = run(DT / 64)
    errs = np.array([abs(run(dt) - ref) for dt in (DT / 2, DT / 4, DT / 8)])
    rates = np.log2(errs[:-1] / errs[1:])
    assert ((rates > 1.9) & (rates < 2.4)).all(), rates
    assert errs[-1] < 1e-5 * abs(ref)


# ---------------------------------------------------------------------------- reduction, coupling
@pytest.mark.parametrize("name", ["slab", "ballast"])
def test_without_lateral_input_each_rail_is_the_2d_track(name):
    """e = 0 and Fy = 0: the lateral model is never loaded, each rail's vertical outputs are the
    2D TrackModel's bit for bit and every lateral output stays exactly 0."""
    spec = preset(name, length=60.0)
    m2, m3 = TrackModel(spec), TrackModel3D(spec)
    x = np.array([20.0, 22.5, 37.5, 40.0])
    F = np.array([70e3, 71e3, 69e3, 70.5e3])
    zero = np.zeros((2, 4))
    m2.static_solve(x, F, 80.0)
    m3.static_solve(np.stack([x, x]), zero, np.stack([F, F * 0.9]), zero, 80.0)
    for n in range(30):
        x = x + 80.0 * DT
        m2.step(x, F, DT)
        m3.step(np.stack([x, x]), zero, np.stack([F, F * 0.9]), zero, DT)
    z2, v2 = m2.rail_response(x)
    r = m3.response(np.stack([x, x]), zero)
    assert np.array_equal(r["z"][0], z2) and np.array_equal(r["v"][0], v2)
    assert not np.array_equal(r["z"][1], z2)  # the right rail carries 0.9 F
    for q in ("y", "vy", "roll", "vroll"):
        assert not r[q].any()


def test_roll_moves_the_contact_point_vertically():
    """z at (x, e) is the vertical rail's z plus e * roll (z down, roll right side down)."""
    m, _ = rigid_track(0.65, length=30.0, kind="slab")
    xs, e, F, Fy = one_load(15.0, e=0.015, F=70e3, Fy=-10e3)
    m.static_solve(xs, e, F, Fy)
    r = m.response(xs, e)
    zv = m.rails[0].vertical.rail_response(xs[0])[0]
    assert r["z"][0] == pytest.approx(zv + 0.015 * r["roll"][0], rel=1e-14)
    assert abs(0.015 * r["roll"][0, 0]) > 0.01 * zv[0]  # the roll's share is not negligible


def _loaded_run(m, n=10):
    x = np.array([[20.0, 22.5, 37.5, 40.0], [20.0, 22.5, 37.5, 40.0]])
    e = np.array([[0.01, -0.005, 0.0, 0.02], [-0.01, 0.0, 0.004, 0.0]])
    F = np.full((2, 4), 70e3)
    Fy = np.array([[5e3, -2e3, 0.0, 1e3], [-4e3, 0.0, 0.0, 3e3]])
    m.static_solve(x, e, F, Fy, 80.0)
    for _ in range(n):
        x = x + 80.0 * DT
        m.step(x, e, F, Fy, DT)
    return x, e, F, Fy


def test_prediction_is_exact_and_reciprocal():
    """(z, y) = free + C (F, Fy) and v = v_free + gamma/(beta dt) C (F, Fy) over the next step
    (linear track: round-off, 1e-12 of the response); C is symmetric in the pairs (z, F), (y, Fy)
    (Maxwell-Betti: czy[k, j] = cyz[j, k])."""
    m = TrackModel3D(preset("slab", length=60.0))
    x, e, F, Fy = _loaded_run(m)
    p = m.predict(x, e, DT)
    m.step(x, e, F, Fy, DT)
    r = m.response(x, e)
    fac = m.velocity_factor(DT)
    assert fac == 0.5 / (0.25 * DT)
    for s in range(2):
        dz = p["czz"][s] @ F[s] + p["czy"][s] @ Fy[s]
        dy = p["cyz"][s] @ F[s] + p["cyy"][s] @ Fy[s]
        for out, pred in (("z", p["z_free"][s] + dz), ("y", p["y_free"][s] + dy),
                          ("v", p["v_free"][s] + fac * dz), ("vy", p["vy_free"][s] + fac * dy)):
            assert np.abs(pred - r[out][s]).max() <= 1e-10 * np.abs(r[out][s]).max(), out
        assert np.allclose(p["czy"][s], p["cyz"][s].T, rtol=1e-12, atol=1e-22)
        assert np.allclose(p["czz"][s], p["czz"][s].T, rtol=1e-10, atol=1e-20)


def test_bad_lateral_parameters_are_listed_with_key_value_and_rule():
    with pytest.raises(ParameterError) as info:
        lateral_from_flat({"lateral.rail.I": -1.0, "fastener.stiffness": "stiff", "rail.colour": 1})
    text = str(info.value)
    assert "lateral.rail.I = -1.0: must be a finite number > 0" in text
    assert "lateral.fastener.stiffness = 'stiff': must be a finite number > 0" in text
    assert "lateral.rail.colour: unknown key" in text
    m = TrackModel3D(preset("rigid", length=20.0))
    xs, e, F, Fy = one_load(10.0, Fy=1e3)
    m.static_solve(xs, e, F, Fy)
    with pytest.raises(ParameterError, match=r"contact\[1\]\.left\.x = 25\.0"):
        m.step(xs + 15.0, e, F, Fy, DT)
    bad_F = F.copy()
    bad_F[1, 0] = np.inf  # the right rail's input is checked before the left rail steps
    before = m.get_state()
    with pytest.raises(ParameterError, match=r"contact\[1\]\.right"):
        m.step(xs, e, bad_F, Fy, DT)
    after = m.get_state()
    assert all(np.array_equal(before[s][p][q], after[s][p][q]) for s in before
               for p in before[s] for q in ("u", "v", "a"))


# ---------------------------------------------------------------------------- the FMU
LOG: list[str] = []


def _logger(_env, _instance, status, _category, message):
    LOG.append(f"[{['OK', 'WARNING', 'DISCARD', 'ERROR', 'FATAL', 'PENDING'][status]}] "
               f"{message.decode('utf-8', 'replace')}")


# fmpy's logger proxy keeps one process-wide pointer: these callbacks live as long as the process
_CALLBACKS = fmi2CallbackFunctions()
_CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
_CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
_CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


@pytest.fixture(scope="module")
def fmu3d():
    from cosim.build import build_fmu

    return build_fmu("track3d")  # into the session's test cache (conftest), built once


@pytest.fixture(scope="module")
def md(fmu3d):
    return read_model_description(str(fmu3d))


@pytest.fixture(scope="module")
def unzipped(fmu3d, tmp_path_factory):
    return extract(str(fmu3d), unzipdir=str(tmp_path_factory.mktemp("track3d_fmu")))


class Slave:
    def __init__(self, md, unzipdir, name="track3d"):
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        addLoggerProxy(byref(_CALLBACKS))
        self.fmu.instantiate(callbacks=_CALLBACKS, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, values: dict):
        for name, value in values.items():
            if isinstance(value, str):
                self.fmu.setString([self.vr[name]], [value])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


SIDES = ("left", "right")
X0 = np.array([20.0, 22.5, 37.5, 40.0])
E = np.array([[0.01, -0.005, 0.0, 0.02], [-0.01, 0.0, 0.004, 0.0]])
FY = np.array([[5e3, -2e3, 0.0, 1e3], [-4e3, 0.0, 0.0, 3e3]])
FZ = np.array([[70e3, 71e3, 69e3, 70.5e3], [70e3, 69e3, 71e3, 70e3]])
OUTS = [f"contact[{k}].{s}.{q}" for s in SIDES for k in range(1, 5)
        for q in ("z", "v", "y", "vy", "roll", "vroll")] + ["monitor[1].left.rail.y",
                                                            "monitor[1].right.rail.roll"]


def inputs(n, F=FZ, Fy=FY):
    x = X0 + 80.0 * n * DT
    out = {}
    for s, side in enumerate(SIDES):
        for k in range(4):
            c = f"contact[{k + 1}].{side}"
            out.update({f"{c}.x": x[k], f"{c}.e": E[s, k], f"{c}.F": F[s, k], f"{c}.Fy": Fy[s, k]})
    return out


def started(md, unzipped, name="track3d", track=None):
    """An instance after the static start; `track`: the track's parameters (default 60 m)."""
    s = Slave(md, unzipped, name)
    s.set({"monitor[1].x": 25.0, "static_start.speed": 80.0, **(track or {"length": 60.0})})
    s.set(inputs(0))
    s.fmu.exitInitializationMode()
    return s


def run(s, n0, n1):
    out = []
    for n in range(n0, n1):
        s.set(inputs(n + 1))
        s.fmu.doStep(n * DT, DT)
        out.append(s.get(OUTS))
    return np.array(out)


@pytest.mark.slow
def test_model_description_has_the_contract_variables(md, fmu3d):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu3d)) == []
    v = {x.name: x for x in md.modelVariables}
    for s in SIDES:
        for k in (1, 16):
            c = f"contact[{k}].{s}"
            for q, unit in (("x", "m"), ("e", "m"), ("F", "N"), ("Fy", "N")):
                assert v[f"{c}.{q}"].causality == "input" and v[f"{c}.{q}"].unit == unit
            for q, unit in (("z", "m"), ("v", "m/s"), ("y", "m"), ("vy", "m/s"), ("roll", "rad"),
                            ("vroll", "rad/s"), ("z_free", "m"), ("y_free", "m"),
                            ("v_free", "m/s"), ("vy_free", "m/s"), ("czz[16]", "m/N"),
                            ("czy[1]", "m/N"), ("cyz[3]", "m/N"), ("cyy[16]", "m/N")):
                assert v[f"{c}.{q}"].causality == "output" and v[f"{c}.{q}"].unit == unit, q
    assert v["coupling.velocity_factor"].unit == "1/s" and v["coupling.step_size"].causality == "parameter"
    assert v["monitor[8].right.rail.roll"].unit == "rad"
    assert float(v["lateral.fastener.stiffness"].start) == LateralParams().fastener.stiffness
    for name in ("fastener.stiffness", "slab.mortar_stiffness", "ballast.sleeper_mass", "layout",
                 "preset", "elements_per_bay", "rail.shear"):  # every 2D track parameter
        assert v[name].causality == "parameter", name
    # direct feedthrough of the prediction from x and e of its own rail only, nothing else
    deps = {u.variable.name: [d.name for d in (u.dependencies or [])] for u in md.outputs}
    own = {f"contact[{j}].left.{q}" for j in range(1, 17) for q in ("x", "e")}
    assert set(deps["contact[3].left.czy[5]"]) == own == set(deps["contact[1].left.vy_free"])
    assert deps["contact[3].left.z"] == [] and deps["coupling.exact"] == []


def test_fmu_equals_the_in_process_model_and_restores_bit_exactly(md, unzipped):
    """A lateral parameter set through the FMU, moving loads with e and Fy on both rails."""
    s = started(md, unzipped, track={"length": 60.0, "lateral.fastener.stiffness": 3.5e7})
    first = run(s, 0, 20)
    m = TrackModel3D(preset("slab", length=60.0), lateral_from_flat({"fastener.stiffness": 3.5e7}))
    i = inputs(0)
    col = lambda q, n: np.array([[inputs(n)[f"contact[{k + 1}].{side}.{q}"] for k in range(4)]
                                 for side in SIDES])
    m.static_solve(col("x", 0), col("e", 0), col("F", 0), col("Fy", 0), 80.0)
    for n in range(20):
        m.step(col("x", n + 1), col("e", n + 1), col("F", n + 1), col("Fy", n + 1), DT)
    r = m.response(col("x", 20), col("e", 20))
    mine = np.concatenate([np.stack([r[q][sd] for q in ("z", "v", "y", "vy", "roll", "vroll")], 1).ravel()
                           for sd in range(2)])
    # the same code in the same interpreter: equal to round-off (in fact bit for bit)
    np.testing.assert_allclose(first[-1][:-2], mine, rtol=1e-12, atol=1e-18)
    assert i and np.abs(first[-1][:-2]).max() > 0

    state = s.fmu.getFMUstate()
    ahead = run(s, 20, 40)
    s.fmu.setFMUstate(state)
    assert np.array_equal(run(s, 20, 40), ahead)  # every internal array restored
    blob = s.fmu.serializeFMUstate(state)
    s.fmu.freeFMUstate(state)
    other = started(md, unzipped, "other")
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    assert np.array_equal(run(other, 20, 40), ahead)
    s.close()
    other.close()


def test_fmu_compliances_equal_finite_differences_of_two_steps(md, unzipped):
    """After 10 steps: the prediction outputs read at the next positions, then one do_step with
    the forces, one (restored) with slot 2's F or Fy changed by dF: the difference of the outputs
    over dF is the compliance column (linear: 1e-8 of its size covers the round-off of
    differencing outputs of 1e-4 m); a step with every force 0 gives the free response."""
    s = started(md, unzipped)
    run(s, 0, 10)
    s.set(inputs(11))
    names = [f"contact[{k}].{side}.{q}" for side in SIDES for k in range(1, 5)
             for q in ("z_free", "y_free", "v_free", "vy_free")]
    comp = {(side, q): s.get([f"contact[{k}].{side}.{q}[{j}]" for k in range(1, 5)
                              for j in range(1, 5)]).reshape(4, 4)
            for side in SIDES for q in ("czz", "czy", "cyz", "cyy")}
    free = s.get(names).reshape(2, 4, 4)
    fac = s.get(["coupling.velocity_factor"])[0]
    assert s.get(["coupling.exact"])[0] == 1.0
    state = s.fmu.getFMUstate()
    outs = [f"contact[{k}].{side}.{q}" for side in SIDES for k in range(1, 5) for q in ("z", "y", "v", "vy")]

    def step(F=FZ, Fy=FY):
        s.fmu.setFMUstate(state)
        s.set(inputs(11, F, Fy))
        s.fmu.doStep(10 * DT, DT)
        return s.get(outs).reshape(2, 4, 4)

    base = step()
    zero = step(np.zeros_like(FZ), np.zeros_like(FY))
    assert np.allclose(zero, free, rtol=0, atol=1e-12 * np.abs(base).max())
    dF = 1e3
    for which in ("F", "Fy"):
        for sd, side, j in ((0, "left", 1), (1, "right", 2)):
            F, Fy = FZ.copy(), FY.copy()
            (F if which == "F" else Fy)[sd, j] += dF
            diff = (step(F, Fy) - base) / dF
            cz = comp[(side, "czz" if which == "F" else "czy")][:, j]
            cy = comp[(side, "cyz" if which == "F" else "cyy")][:, j]
            for col, c in ((0, cz), (1, cy), (2, fac * cz), (3, fac * cy)):
                assert np.allclose(diff[sd, :, col], c, rtol=0, atol=1e-8 * np.abs(c).max()), \
                    (which, side, col)
            # the other rail does not see it (rails independent; round-off of the vertical
            # model's re-step by superposition from the previous trial's loads)
            assert np.abs(diff[1 - sd]).max() < 1e-12 * np.abs(diff[sd]).max()
    s.fmu.freeFMUstate(state)
    s.close()


def test_fmu_bad_lateral_parameter_is_logged_and_steps_refused(md, unzipped):
    s = Slave(md, unzipped)
    LOG.clear()
    s.set({"lateral.rail.head_height": -0.1})
    s.fmu.exitInitializationMode()
    assert "lateral.rail.head_height = -0.1: must be a finite number > 0" in "\n".join(LOG)
    with pytest.raises(FMICallException) as info:
        s.fmu.doStep(0.0, DT)
    assert info.value.status == fmi2Discard
    s.fmu.freeInstance()


def test_fmu_takes_a_layout_per_rail(md, unzipped):
    """The `layout` JSON of the 2D track means the same per rail (here ballast, then slab): with
    e = 0 (z without the roll's share) each rail's z is the 2D TrackModel's on that layout, bit
    for bit, whatever the lateral model does."""
    from tti_track import parse_layout

    layout = '{"sections": [{"kind": "ballast", "x": [0, 30]}, {"kind": "slab", "x": [30, 61.75]}]}'
    s = started(md, unzipped, "layout", {"layout": layout})
    for q in ("e", "Fy"):
        s.set({f"contact[{k}].{side}.{q}": 0.0 for k in range(1, 5) for side in SIDES})
    s.fmu.doStep(0.0, DT)
    m = TrackModel(parse_layout(layout))
    m.static_solve(X0, FZ[0], 80.0)
    x1 = X0.copy()
    m.step(x1, FZ[0], DT)
    assert np.array_equal(s.get([f"contact[{k}].left.z" for k in range(1, 5)]),
                          m.rail_response(x1)[0])
    # the static start had e and Fy: the lateral model moves, and the vertical rail ignores it
    assert np.abs(s.get([f"contact[{k}].right.y" for k in range(1, 5)])).max() > 1e-5
    s.close()


def test_compiled_kernels_equal_the_numpy_path():
    """lateral_kernels.py (and the vertical kernels) against compiled=False: the same
    prediction and steps to round-off (1e-12 of each quantity's scale: sums in another order)."""
    spec = preset("ballast", length=60.0)
    fast, slow = TrackModel3D(spec), TrackModel3D(spec, compiled=False)
    assert fast.rails[0].lateral._lib is not None  # (the machine has a C compiler)
    for m in (fast, slow):
        x, e, F, Fy = _loaded_run(m, n=5)
    pf, ps = fast.predict(x, e, DT), slow.predict(x, e, DT)
    for key in pf:
        assert np.allclose(pf[key], ps[key], rtol=0, atol=1e-12 * np.abs(ps[key]).max()), key
    for m in (fast, slow):
        m.step(x, e, F, Fy, DT)
    rf, rs = fast.response(x, e), slow.response(x, e)
    # velocities: the round-off of u1 times the Newmark factor gamma/(beta dt) = 2e4 1/s
    scale = {"z": 1.0, "y": 1.0, "roll": 1.0, "v": 2e4, "vy": 2e4, "vroll": 2e4}
    for key in rf:
        disp = {"v": "z", "vy": "y", "vroll": "roll"}.get(key, key)
        tol = 1e-12 * scale[key] * np.abs(rs[disp]).max()
        assert np.allclose(rf[key], rs[key], rtol=0, atol=tol), key


@pytest.mark.parametrize("name, one_solve", [("slab", True), ("ballast", True), ("slab", False)])
def test_both_rails_in_one_kernel_call_equal_the_per_rail_path_bit_for_bit(name, one_solve):
    """rail_pair.py (both rails' prediction, step and response in one call each, the free
    solutions of both rails in one two-lane solve) against model3d's per-rail path: the same C
    functions in the same order, so the same bits (the brief allows 1e-12; none is needed).
    Different loads per rail, moving over several elements (new K_eff^-1 columns on the way);
    one_solve False: each rail's free solution solved on its own. Then a bad load (the per-rail
    path names it, nothing changes) and a restored, repeated step (the per-rail path's
    re-step by superposition) on both models."""
    spec = preset(name, length=60.0)
    pair, per_rail = TrackModel3D(spec), TrackModel3D(spec)
    assert pair._pair is not None  # (the machine has a C compiler)
    per_rail._pair = None
    if not one_solve:
        pair._pair.shared = [False, False]
    x = np.array([[20.0, 22.5, 37.5, 40.0], [20.1, 22.6, 37.4, 40.2]])
    e = np.array([[0.01, -0.005, 0.0, 0.02], [-0.01, 0.0, 0.004, 0.0]])
    F = np.array([[70e3, 65e3, 72e3, 0.0], [60e3, 66e3, 71e3, 69e3]])
    Fy = np.array([[5e3, -2e3, 0.0, 1e3], [-4e3, 0.0, 0.0, 3e3]])
    for m in (pair, per_rail):
        m.static_solve(x, e, F, Fy, 80.0)
    for n in range(40):  # 40 steps of 8 mm: every load crosses an element boundary
        x = x + 80.0 * DT
        Fn, Fyn = F * (1.0 + 0.02 * np.sin(n)), Fy * np.cos(0.3 * n)
        p, q = pair.predict(x, e, DT), per_rail.predict(x, e, DT)
        assert all(np.array_equal(p[k], q[k]) for k in q)
        dt = DT * (1.0 + 1e-12 * (n % 2))  # (a master's t_n+1 - t_n: dt jitters in the last bits)
        assert pair._pair.step(x, e, Fn, Fyn, dt)  # (the pair's step, not the fallback)
        per_rail.step(x, e, Fn, Fyn, dt)
        r, s = pair.response(x, e), per_rail.response(x, e)
        assert all(np.array_equal(r[k], s[k]) for k in s)
    assert np.abs(r["y"]).max() > 0 and not np.array_equal(r["z"][0], r["z"][1])
    # a bad load on the right rail: named by the per-rail path, neither rail changed
    before = pair.get_state()
    bad = Fn.copy()
    bad[1, 2] = np.nan
    pair.predict(x, e, DT)
    with pytest.raises(ParameterError, match=r"contact\[3\]\.right\.F"):
        pair.step(x, e, bad, Fyn, DT)
    after = pair.get_state()
    assert all(np.array_equal(before[a][b][c], after[a][b][c]) for a in before
               for b in before[a] for c in ("u", "v", "a"))
    # predict, step, restore, step again with other loads (the per-rail re-step)
    for m in (pair, per_rail):
        m.predict(x, e, DT)
        saved = m.get_state()
        m.step(x, e, Fn, Fyn, DT)
        m.set_state(saved)
        m.step(x, e, 1.01 * Fn, Fyn, DT)
    r, s = pair.response(x, e), per_rail.response(x, e)
    assert all(np.array_equal(r[k], s[k]) for k in s)


def test_fmu_batched_reads_of_a_few_slots_equal_those_of_every_slot_bit_for_bit(md, unzipped):
    """A tuple of contact/monitor variables (with any other Real variable in it) is answered in
    one pass over the slots it reads (tti_track3d_io.py). A few slots must give the values of
    the same variables read with every slot evaluated (as the per-variable getters do), bit for
    bit: every entry of the response, the free response and the compliance depends on its own
    points only."""
    s = started(md, unzipped)
    run(s, 0, 5)
    s.set(inputs(6))
    names = [f"contact[{k}].{side}.{q}" for side in SIDES for k in (1, 3, 4)
             for q in ("z_free", "vy_free", "czz[1]", "czy[4]", "cyz[3]", "cyy[1]", "z", "vroll")]
    names += ["monitor[1].left.rail.y", "monitor[1].right.rail.z", "contact[2].right.cyy[2]",
              "coupling.velocity_factor"]
    every = [f"contact[{k}].{side}.{q}" for side in SIDES for k in range(1, 17)
             for q in ("z_free", "vy_free", "z", "vroll")]
    every += [f"contact[{k}].{side}.{c}[{j}]" for side in SIDES for k in range(1, 17)
              for c in ("czz", "czy", "cyz", "cyy") for j in range(1, 17)]
    every += ["monitor[1].left.rail.y", "monitor[1].right.rail.z", "coupling.exact",
              "coupling.velocity_factor"]
    few = s.get(names)
    full = dict(zip(every, s.get(every)))
    assert np.array_equal(few, [full[n] for n in names]) and np.abs(few).max() > 0
    assert few[-1] == 0.5 / (0.25 * DT)  # the other Real variable: gamma / (beta dt)
    # the 3D prediction at all 16 slots in process (unused slots: x = e = 0): the same values
    m = TrackModel3D(preset("slab", length=60.0))
    col = lambda q, n: np.array([[inputs(n)[f"contact[{k + 1}].{side}.{q}"] for k in range(4)]
                                 for side in SIDES])
    m.static_solve(col("x", 0), col("e", 0), col("F", 0), col("Fy", 0), 80.0)
    for n in range(5):
        m.step(col("x", n + 1), col("e", n + 1), col("F", n + 1), col("Fy", n + 1), DT)
    pad = lambda a: np.pad(a, ((0, 0), (0, 12)))
    p = m.predict(pad(col("x", 6)), pad(col("e", 6)), DT)
    np.testing.assert_allclose(full["contact[3].right.czy[4]"], p["czy"][1, 2, 3], rtol=1e-12)
    np.testing.assert_allclose(full["contact[1].left.z_free"], p["z_free"][0, 0], rtol=1e-12)
    # writes: a tuple of inputs goes to the same arrays as one setter per variable
    s.fmu.setReal([s.vr["contact[2].left.Fy"], s.vr["contact[3].right.e"]], [123.0, 0.0125])
    assert list(s.get(["contact[2].left.Fy", "contact[3].right.e", "coupling.exact"])) == \
        [123.0, 0.0125, 1.0]
    s.close()
