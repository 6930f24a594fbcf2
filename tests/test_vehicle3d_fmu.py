"""The built 35-DOF vehicle FMU (contract v2) under fmpy: the contract, equality with the
physics module, the static start, a free oscillation against the eigen-analysis, the
reduction to the 2D vehicle FMU, rollback, and every bad input named."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from test_vehicle_fmu import STATUS_DISCARD, STATUS_FATAL, Car, instances
from tti_vehicle3d import LEFT, PITCH, ROLL, WHEELSETS, Y, YAW, Z, Vehicle3D, dof
from tti_vehicle3d_params import CAR_PARAMETERS_3D, PARAMETER_SETS_3D
from tti_vehicle_zhai import ZhaiIntegrator, conservative_contact_stiffness

P = PARAMETER_SETS_3D["CRH3"]
WS = range(1, 5)
SIDES = ("left", "right")
WRENCH = ("Fy", "Fz", "Mx", "My", "Mz")
# wrench column of each DOF row of a wheelset (y, z, roll, yaw, pitch)
W_OF_DOF = [0, 1, 2, 4, 3]
OUTPUTS = ([f"wheelset[{i}].x" for i in WS]
           + [f"wheelset[{i}].{q}" for q in ("y", "z", "roll", "yaw", "vy", "vz", "vroll", "vyaw",
                                             "vpitch") for i in WS]
           + [f"carbody.{q}{w}" for q in ("a", "ay") for w in ("", "_front", "_rear")]
           + [f"{b}.{v}{d}" for v in ("", "v") for b in ("carbody", "bogie[1]", "bogie[2]")
              for d in ("y", "z", "roll", "yaw", "pitch")])
BODY_OUTPUTS, BODY_RATES = OUTPUTS[-30:-15], OUTPUTS[-15:]
WS_POSE = [f"wheelset[{i}].{q}" for i in WS for q in ("y", "z", "roll", "yaw")]
WS_RATES = [f"wheelset[{i}].{q}" for i in WS for q in ("vy", "vz", "vroll", "vyaw")]
WS_POSE_ROWS = [dof(w, j) for w in WHEELSETS for j in (Y, Z, ROLL, YAW)]


@pytest.fixture(scope="module")
def unpacked(vehicle3d_fmu):
    return read_model_description(str(vehicle3d_fmu)), extract(str(vehicle3d_fmu))


class Car3D(Car):
    """One instance of the 3D vehicle FMU."""

    def init(self, z_init=None, v_init=None):
        self.fmu.enterInitializationMode()
        for name, arr in (("z_init", z_init), ("v_init", v_init)):
            if arr is not None:
                self.set({f"wheel[{i}].{s}.{name}": arr[i - 1][k]
                          for i in WS for k, s in enumerate(SIDES)})
        self.fmu.exitInitializationMode()

    def step(self, t, dt, W):
        """W (4, 5): per wheelset Fy, Fz, Mx, My, Mz."""
        self.fmu.setReal([self.vr[f"wheelset[{i}].{q}"] for i in WS for q in WRENCH],
                         list(map(float, np.ravel(W))))
        self.fmu.doStep(t, dt)

    def state(self) -> np.ndarray:
        """The 35 DOFs from the outputs (a wheelset's spin angle is not an output: 0 here)."""
        X = np.zeros(35)
        X[:15] = self.get(*BODY_OUTPUTS)
        X[WS_POSE_ROWS] = self.get(*WS_POSE)
        return X

    def rates(self) -> np.ndarray:
        """The 35 DOF rates from the outputs (a wheelset's spin rate left at 0)."""
        V = np.zeros(35)
        V[:15] = self.get(*BODY_RATES)
        V[WS_POSE_ROWS] = self.get(*WS_RATES)
        return V


@pytest.fixture
def cars(unpacked):
    yield from instances(unpacked, Car3D, "car3d")


def wrench(Q) -> np.ndarray:
    """The FMU's wrench inputs (4, 5) of generalised forces Q (35,) on the wheelset rows."""
    return np.asarray(Q)[15:].reshape(4, 5)[:, W_OF_DOF]


def physics_outputs(car, integ, x_start, speed, t):
    """The FMU's outputs computed from the physics module directly, in OUTPUTS order."""
    X, V = integ.X, integ.V
    ws = lambda j, arr: [arr[dof(w, j)] for w in WHEELSETS]   # noqa: E731
    a = car.carbody_accelerations(integ.free_accelerations())
    return np.r_[x_start + speed * t + car.wheel_offsets,
                 *[ws(j, X) for j in (Y, Z, ROLL, YAW)], *[ws(j, V) for j in range(5)],
                 [a[f"{q}_{w}"] for q in ("vertical", "lateral") for w in ("centre", "front", "rear")],
                 X[:15], V[:15]]


def wrench_history(car, X0, n, seed):
    """Static reactions plus 20 % vertical, lateral, roll, yaw and spin perturbations."""
    rng = np.random.default_rng(seed)
    Q0 = car.contact_generalised_forces(car.static_contact_forces(X0))
    W0 = wrench(Q0)
    t = np.arange(n)[:, None, None] * 1e-4
    scale = np.array([2e4, 0.2 * W0[0, 1], 1e4, 50.0, 5e3])   # Fy, Fz, Mx, My, Mz
    return W0 + scale * np.sin(2 * np.pi * rng.uniform(5, 60, (4, 5)) * t + rng.uniform(0, 6, (4, 5)))


# ---------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_contract_variables_validate_and_check(vehicle3d_fmu, unpacked):
    from cosim.check import check_fmu
    from cosim.interface import VEHICLE_3D

    md, _ = unpacked
    var = {v.name: v for v in md.modelVariables}
    for v in VEHICLE_3D:   # every contract v2 name, optional ones included
        for name in v.expand(4):
            assert var[name].causality == v.causality, name
            assert var[name].description.endswith(f"[{v.unit}]"), name
    for name, _, unit, _ in CAR_PARAMETERS_3D:
        assert var[name].causality == "parameter" and var[name].description.endswith(f"[{unit}]")
    assert validate_fmu(str(vehicle3d_fmu)) == []
    verified = []
    assert check_fmu(vehicle3d_fmu, "vehicle3d", verified=verified) == []
    assert any(v.startswith("stepped once: wheelset 1 at x_start") for v in verified), verified


def test_initialization_outputs_static_loads_and_radius(cars):
    car = cars(start_time=0.5, speed=80.0, x_start=12.0, **{"wheelset.radius": 0.45})
    model = Vehicle3D(P.with_changes(wheel_radius=0.45), speed=80.0)
    car.fmu.enterInitializationMode()
    assert car.get("wheel_radius")[0] == 0.45
    F = car.get(*[f"wheel[{i}].{s}.F_static" for i in WS for s in SIDES]).reshape(4, 2)
    np.testing.assert_array_equal(F, model.static_wheel_loads())   # same code path: exact
    zs = 1e-3 * np.array([[1.0, 1.2], [0.9, 1.1], [1.0, 1.0], [0.7, 0.8]])
    vs = 1e-2 * np.array([[1.0, -1.0], [0.5, 0.5], [0.0, 0.2], [-0.3, 0.1]])
    car.set({f"wheel[{i}].{s}.z_init": zs[i - 1, k] for i in WS for k, s in enumerate(SIDES)})
    car.set({f"wheel[{i}].{s}.v_init": vs[i - 1, k] for i in WS for k, s in enumerate(SIDES)})
    car.fmu.exitInitializationMode()
    X0, V0 = model.static_state(zs), model.quasi_static_velocity(vs)
    np.testing.assert_allclose(car.get(*[f"wheelset[{i}].x" for i in WS]),
                               12.0 + 80.0 * 0.5 + model.wheel_offsets, rtol=1e-15)
    # every DOF and rate as the physics module's static start (a wheelset's spin angle and
    # rate are 0 there: the outputs carry the rate, the helpers fill the angle with 0)
    np.testing.assert_array_equal(car.state(), X0)
    np.testing.assert_array_equal(car.rates(), V0)
    assert np.abs(V0[:15]).max() > 1e-4                 # the bodies do follow the supports
    # the wheelsets sit on their supports: z the mean, roll (right - left) / (2 e0)
    np.testing.assert_allclose(car.get(*[f"wheelset[{i}].z" for i in WS]), zs.mean(1), rtol=1e-15)
    np.testing.assert_allclose(car.get(*[f"wheelset[{i}].vroll" for i in WS]),
                               (vs[:, 1] - vs[:, 0]) / (2 * P.contact_half_span), rtol=1e-14)
    assert car.get("zhai.max_stable_step")[0] == model.max_stable_dt(conservative_contact_stiffness(model))


def test_equals_the_physics_module_under_a_wrench_history(cars):
    """The FMU is a thin facade: under a wrench history every output equals Vehicle3D +
    ZhaiIntegrator.step_generalised run in-process (same operations on the same inputs)."""
    speed, x_start, dt, n = 83.0, 5.0, 1e-4, 300
    zs = 1e-3 * np.array([[0.5, 0.6], [0.4, 0.3], [0.8, 0.5], [0.2, 0.6]])
    car = cars(speed=speed, x_start=x_start)
    car.init(z_init=zs)
    model = Vehicle3D(P, speed=speed)
    X0 = model.static_state(zs)
    integ = ZhaiIntegrator(model, dt, X0=X0, V0=model.quasi_static_velocity(),
                           contact_stiffness=conservative_contact_stiffness(model))
    W = wrench_history(model, X0, n, 3)
    Q = np.zeros(35)
    got, ref = [], []
    for k in range(n):
        car.step(k * dt, dt, W[k])
        Q[15:] = W[k][:, [0, 1, 2, 4, 3]].ravel()   # back to the rows y, z, roll, yaw, pitch
        integ.step_generalised(Q)
        got.append(car.get(*OUTPUTS))
        ref.append(physics_outputs(model, integ, x_start, speed, (k + 1) * dt))
    got, ref = np.array(got), np.array(ref)
    assert np.abs(ref[:, 4:8]).max() > 1e-4         # the lateral wrench really moved the wheelsets
    # identical arithmetic: equal to the last bit except the positions (x_start + V t computed
    # once per step with t accumulated by the FMU: one rounding of ~1e-16 relative) and the
    # carbody accelerations (one 6 x 70 mat-vec, carbody_acceleration_map, instead of the
    # 35-row accelerations and the lever arms: round-off of K X against the weight, ~1e-16 of
    # g m_c / m_c, i.e. ~1e-15 m/s2; 1e-12 m/s2 is the margin)
    np.testing.assert_allclose(got[:, :4], ref[:, :4], rtol=1e-14)
    acc = slice(40, 46)
    assert np.abs(got[:, acc] - ref[:, acc]).max() < 1e-12
    assert np.abs(ref[:, acc]).max() > 1e-3          # the accelerations are not trivially 0
    rest = np.r_[4:40, 46:got.shape[1]]
    np.testing.assert_array_equal(got[:, rest], ref[:, rest])


def test_static_start_stays_at_rest_for_one_second(cars):
    """Twisted supports (rail deflection + Hertz compression as the master gives them), the
    static reactions held: every body acceleration at round-off, no drift over 1 s."""
    car = cars(speed=83.0)
    car.fmu.enterInitializationMode()
    F = car.get(*[f"wheel[{i}].{s}.F_static" for i in WS for s in SIDES]).reshape(4, 2)
    zs = F / 1.0e8 + 4.57e-8 * 0.46 ** -0.149 * F ** (2 / 3)
    zs[0, LEFT] += 0.5e-3                         # a twist: the car is indeterminate in roll
    car.set({f"wheel[{i}].{s}.z_init": zs[i - 1, k] for i in WS for k, s in enumerate(SIDES)})
    car.fmu.exitInitializationMode()
    model = Vehicle3D(P, speed=83.0)
    X0 = model.static_state(zs)
    W = wrench(model.contact_generalised_forces(model.static_contact_forces(X0)))
    s0 = car.state()
    a_max = 0.0
    for k in range(10000):   # 1 s at 0.1 ms
        car.step(k * 1e-4, 1e-4, W)
        a_max = max(a_max, np.abs(car.get(*[f"carbody.{q}{w}" for q in ("a", "ay")
                                            for w in ("", "_front", "_rear")])).max())
    # the 2D criterion (1e-9 m/s2); rounding of K X0 against the weight gives ~1e-13
    assert a_max < 1e-9
    assert np.abs(car.state() - s0).max() < 1e-12
    assert np.abs(car.get(*[f"wheelset[{i}].{q}" for q in ("vy", "vz", "vroll", "vyaw") for i in WS])).max() < 1e-10


def lateral_modes(car, kv, kl):
    """Undamped modes of the car on vertical and lateral contact springs (wheelset spins, which
    no spring reaches, left out): frequencies [Hz] and M-orthonormal shapes (35, n)."""
    Kc, _ = car.contact_matrices(kv, kl)
    keep = [i for i in range(35) if i not in [dof(w, PITCH) for w in WHEELSETS]]
    K, M = (car.K + Kc)[np.ix_(keep, keep)], car.M[np.ix_(keep, keep)]
    w2, phi = scipy.linalg.eigh(K, M)
    shapes = np.zeros((35, len(keep)))
    shapes[keep] = phi
    return np.sqrt(w2) / (2 * np.pi), shapes


def run_on_springs(car, model, kv, kl, shape, dt, steps, project):
    """The master's role for a car on linear contact springs (kv vertical, kl lateral per
    wheel): static start on them, then each step the springs' forces from the outputs as the
    wrench, plus 40 steps of a pulse shaped as `shape` on the wheelset rows. Returns
    project(X - X_static, V) at every step."""
    car.fmu.enterInitializationMode()
    F = car.get(*[f"wheel[{i}].{s}.F_static" for i in WS for s in SIDES]).reshape(4, 2)
    car.set({f"wheel[{i}].{s}.z_init": F[i - 1, j] / kv for i in WS for j, s in enumerate(SIDES)})
    car.fmu.exitInitializationMode()
    X_s = car.state()
    G = model.contact_load_matrix()
    w_k = np.tile([0.0, kl, kv], 8)
    pulse = np.zeros(35)
    pulse[15:] = 2e4 * shape[15:] / np.abs(shape[15:]).max()
    out = []
    for j in range(steps):
        X = car.state()
        out.append(project(X - X_s, car.rates()))
        Fc = -(w_k * (G.T @ X)).reshape(4, 2, 3)     # forces on the wheels by the springs
        Q = model.contact_generalised_forces(Fc) + (pulse if j < 40 else 0.0)
        car.step(j * dt, dt, wrench(Q))
    return np.array(out)


@pytest.mark.parametrize("mode", ["carbody lower sway", "carbody yaw"])
@pytest.mark.slow
def test_free_oscillation_of_a_lateral_mode_against_the_eigen_analysis(cars, mode):
    """The undamped car (dampers 0, at rest) on linear contact springs, the springs' forces
    computed from the FMU's outputs each step and sent back as the wrench (the master's role):
    a pulse shaped as the mode's wheelset forces, then the free oscillation. Projected on the
    mode (M-orthonormal), it oscillates at the eigen-analysis' frequency; the P-delta roll
    terms are in both."""
    kv, kl, dt = 1.0e9, 2.0e7, 5e-4
    zero_damping = {name: 0.0 for name, field, _, _ in CAR_PARAMETERS_3D if "damping" in field}
    car = cars(speed=0.0, contact_stiffness=kv, lateral_contact_stiffness=kl, **zero_damping)
    model = Vehicle3D(P.with_changes(**{f: 0.0 for _, f, _, _ in CAR_PARAMETERS_3D if "damping" in f}))
    f, shapes = lateral_modes(model, kv, kl)
    share = lambda k, rows: np.sum(shapes[rows, k] ** 2 * model.m[rows]) / np.sum(shapes[:, k] ** 2 * model.m)  # noqa: E731
    if mode == "carbody lower sway":
        k = int(np.argmin([f_ if share(j, [dof(0, Y), dof(0, ROLL)]) > 0.5 else np.inf
                           for j, f_ in enumerate(f)]))
    else:
        k = int(np.argmax([share(j, [dof(0, YAW)]) for j in range(len(f))]))
    assert 0.3 < f[k] < 1.5                        # a carbody mode on the secondary suspension
    n = int(round(3.2 / f[k] / dt))                  # 3 periods and a bit
    q = run_on_springs(car, model, kv, kl, shapes[:, k], dt, n,
                       lambda dX, V: shapes[:, k] @ (model.m * dX))
    assert np.abs(q).max() > 1e-3                      # excited (kg^0.5 m)
    t = dt * np.arange(n)
    s = np.flatnonzero((np.sign(q[:-1]) * np.sign(q[1:]) < 0) & (t[:-1] > 0.05))
    tc = t[s] - q[s] * dt / (q[s + 1] - q[s])
    measured = (len(tc) - 1) / (2 * (tc[-1] - tc[0]))
    # Zhai's method keeps the modes of an undamped linear system decoupled, so q is one mode:
    # its period error is ~(omega dt)^2 / 12 ~ 1e-6 here, the zero-crossing interpolation
    # ~1e-6; 1e-4 is a margin that any wrong sign, lever arm or mass would break
    assert len(tc) >= 5
    assert measured == pytest.approx(f[k], rel=1e-4)


def test_vertical_loading_reproduces_the_2d_vehicle_fmu(cars, vehicle_fmu):
    """Both FMUs on linear contact springs to the same moving support (a 2 mm dip rolling
    along, the same under both wheels of a wheelset), forces at t_n as the master sends them:
    the 3D wheelsets move as the 2D wheels, the carbody accelerations agree, and every lateral
    output stays exactly 0."""
    speed, k_c, dt, n = 300 / 3.6, 1.5e9, 1e-4, 2500
    md2 = read_model_description(str(vehicle_fmu))
    car2 = Car((md2, extract(str(vehicle_fmu))), name="car2d", speed=speed, x_start=3.0)
    car3 = cars(speed=speed, x_start=3.0, contact_stiffness=k_c)
    try:
        car2.fmu.enterInitializationMode()
        car3.fmu.enterInitializationMode()
        F2 = car2.get(*[f"wheel[{i}].F_static" for i in WS])
        F3 = car3.get(*[f"wheel[{i}].{s}.F_static" for i in WS for s in SIDES]).reshape(4, 2)
        np.testing.assert_allclose(F3, np.repeat(F2[:, None], 2, 1), rtol=1e-12)  # per wheel the 2D load
        x0 = car2.get(*[f"wheel[{i}].x" for i in WS])
        np.testing.assert_allclose(car3.get(*[f"wheelset[{i}].x" for i in WS]), x0, rtol=1e-15)

        def support(t):
            return 2e-3 * np.exp(-((x0 + speed * t - 8.0) / 1.5) ** 2)

        z_init = support(0.0) + F2 / k_c
        car2.set({f"wheel[{i}].z_init": z_init[i - 1] for i in WS})
        car3.set({f"wheel[{i}].{s}.z_init": z_init[i - 1] for i in WS for s in SIDES})
        car2.fmu.exitInitializationMode()
        car3.fmu.exitInitializationMode()
        lateral = [f"wheelset[{i}].{q}" for q in ("y", "roll", "yaw", "vy", "vroll", "vyaw", "vpitch")
                   for i in WS] + ["carbody.ay", "carbody.ay_front", "carbody.ay_rear"]
        worst, worst_a, lat = 0.0, 0.0, 0.0
        for j in range(n):
            zr = support(j * dt)
            z2 = car2.get(*[f"wheel[{i}].z" for i in WS])
            z3 = car3.get(*[f"wheelset[{i}].z" for i in WS])
            car2.step(j * dt, dt, k_c * (z2 - zr))
            W = np.zeros((4, 5))
            W[:, 1] = -2 * k_c * (z3 - zr)          # both wheels: Fz on the wheelset, up = -
            car3.step(j * dt, dt, W)
            worst = max(worst, np.abs(car3.get(*[f"wheelset[{i}].z" for i in WS])
                                      - car2.get(*[f"wheel[{i}].z" for i in WS])).max())
            worst_a = max(worst_a, np.abs(car3.get("carbody.a", "carbody.a_front", "carbody.a_rear")
                                          - car2.get("carbody.a", "carbody.a_front", "carbody.a_rear")).max())
            lat = max(lat, np.abs(car3.get(*lateral)).max())
        moved = np.abs(car2.get(*[f"wheel[{i}].z" for i in WS]) - z_init).max()
        assert moved > 1e-4                                 # the dip really moved the car
        # round-off: the 35- and 10-DOF mat-vecs sum in other orders (~1e-16 relative per step)
        assert worst < 1e-12 * moved
        assert worst_a < 1e-9                               # m/s2, of accelerations ~0.1
        assert lat == 0.0                                   # left and right cancel exactly
    finally:
        assert not [m for st, m in car2.log if st == STATUS_FATAL], car2.log
        car2.close()


def test_rollback_and_serialized_state_continue_bit_identically(cars):
    model = Vehicle3D(P, speed=70.0)
    zs = 1e-3 * np.array([[2.0, 2.1], [2.0, 1.9], [1.0, 1.2], [1.0, 0.9]])
    W = wrench_history(model, model.static_state(zs), 120, 4)
    car = cars(speed=70.0, x_start=3.0)
    car.init(z_init=zs)
    for k in range(40):
        car.step(k * 1e-4, 1e-4, W[k])
    state = car.fmu.getFMUstate()
    blob = car.fmu.serializeFMUstate(state)
    first = []
    for k in range(40, 120):
        car.step(k * 1e-4, 1e-4, W[k])
        first.append(car.get(*OUTPUTS))
    car.fmu.setFMUstate(state)
    again = []
    for k in range(40, 120):
        car.step(k * 1e-4, 1e-4, W[k])
        again.append(car.get(*OUTPUTS))
    np.testing.assert_array_equal(np.array(again), np.array(first))
    car.fmu.freeFMUstate(state)
    # into a fresh instance set up otherwise: parameters, inputs, counters, arrays all travel
    other = cars(speed=10.0, x_start=-100.0, **{"carbody.mass": 30000.0})
    other.init()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    third = []
    for k in range(40, 120):
        other.step(k * 1e-4, 1e-4, W[k])
        third.append(other.get(*OUTPUTS))
    np.testing.assert_array_equal(np.array(third), np.array(first))


def test_every_bad_parameter_and_start_input_named_at_once(cars):
    car = cars(speed=-1.0, **{"carbody.mass": -1.0, "primary.stiffness_y": float("nan"),
                              "zhai.psi": 0.0, "contact_stiffness": -1.0, "creep_damping": -2.0})
    car.fmu.enterInitializationMode()
    car.set({"wheel[2].left.z_init": float("nan")})
    car.fmu.exitInitializationMode()
    expected = ["carbody.mass = -1.0: must be > 0", "primary.stiffness_y = nan: must be a finite number",
                "speed = -1.0: must be finite and >= 0", "zhai.psi = 0.0: Zhai's parameter must be in (0, 1]",
                "contact_stiffness = -1.0: must be finite and >= 0", "creep_damping = -2.0: must be finite and >= 0",
                "wheel[2].left.z_init = nan: must be finite [m]"]
    errors = car.errors()
    for msg in expected:   # each on its own line ...
        assert any(m.startswith(msg) for m in errors), (msg, errors)
    with pytest.raises(FMICallException) as e:
        car.step(0.0, 1e-4, np.zeros((4, 5)))
    assert e.value.status == STATUS_DISCARD
    refusal = [m for m in car.errors() if m.startswith("refusing to step: 7 problems: ")]
    assert refusal and all(msg in refusal[0] for msg in expected), car.errors()


def test_unknown_set_late_parameter_and_non_finite_wrench(cars):
    car = cars(parameter_set="TGV")
    assert any("parameter_set = 'TGV': unknown parameter set; known: CRH3" in m for m in car.errors())
    ok = cars()
    ok.init()
    W = np.zeros((4, 5))
    W[2, 4] = np.inf
    with pytest.raises(FMICallException):
        ok.step(0.0, 1e-4, W)
    assert any(m.startswith("wheelset[3].Mz = inf: wrench input must be finite") for m in ok.errors())
    ok.step(0.0, 1e-4, np.zeros((4, 5)))   # refused before anything changed: the run goes on
    ok.set({"carbody.mass": 1.0})
    assert any(m.startswith("carbody.mass") and "before exitInitializationMode" in m for m in ok.errors())
    with pytest.raises(FMICallException):
        ok.step(1e-4, 1e-4, np.zeros((4, 5)))


def test_unstable_step_refused_naming_the_limit_and_the_stiffnesses(cars):
    car = cars(speed=80.0)
    car.init()
    dt_max = float(car.get("zhai.max_stable_step")[0])
    model = Vehicle3D(P, speed=80.0)
    k = conservative_contact_stiffness(model)
    assert dt_max == model.max_stable_dt(k)
    assert 1.0e-3 < dt_max < 1.2e-3                # README-3d.md: 1.0747 ms for CRH3 at 80 m/s
    with pytest.raises(FMICallException) as e:
        car.step(0.0, 1.01 * dt_max, np.zeros((4, 5)))
    assert e.value.status == STATUS_DISCARD
    assert any(m.startswith(f"step size dt = {1.01 * dt_max!r}: exceeds the explicit stability limit")
               and f"largest stable step is {dt_max:.6g} s" in m and f"{k:.4g} N/m vertical" in m
               for m in car.errors()), car.log
    car.step(0.0, 0.99 * dt_max, np.zeros((4, 5)))   # state untouched: a stable step runs
    # a declared lateral contact stiffness lowers the limit
    stiff = cars(speed=80.0, lateral_contact_stiffness=5e9)
    stiff.init()
    assert stiff.get("zhai.max_stable_step")[0] < 0.9 * dt_max


@pytest.mark.parametrize("mode", ["carbody lower sway", "carbody yaw"])
@pytest.mark.slow
def test_free_decay_of_a_lateral_mode_against_the_eigen_analysis(cars, mode):
    """The car as published (its dampers) at 50 m/s (the wheelsets' gyroscopic coupling on) on
    linear contact springs, the springs' forces sent back as the wrench each step: after a pulse
    the state (X, V) projected on the mode's left eigenvector of the first-order system decays
    as e^(lambda t) with the eigen-analysis' lambda = sigma + i omega_d: both measured within
    1e-3 of |lambda|."""
    kv, kl, dt, speed = 1.0e9, 2.0e7, 5e-4, 50.0
    car = cars(speed=speed, contact_stiffness=kv, lateral_contact_stiffness=kl)
    model = Vehicle3D(P, speed=speed)
    Kc, _ = model.contact_matrices(kv, kl)
    keep = [i for i in range(35) if i not in [dof(w, PITCH) for w in WHEELSETS]]
    n = len(keep)
    K, C, m = (model.K + Kc)[np.ix_(keep, keep)], model.C[np.ix_(keep, keep)], model.m[keep]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K / m[:, None], -C / m[:, None]]])
    lam, left, right = scipy.linalg.eig(A, left=True, right=True)
    up = lam.imag > 0

    def share(j, rows):   # kinetic-energy share of the DOFs `rows` in mode j
        e = m * np.abs(right[:n, j]) ** 2
        return e[[keep.index(r) for r in rows]].sum() / e.sum()

    if mode == "carbody lower sway":
        cand = [j for j in np.flatnonzero(up) if share(j, [dof(0, Y), dof(0, ROLL)]) > 0.5]
        k = min(cand, key=lambda j: lam[j].imag)
    else:
        k = max(np.flatnonzero(up), key=lambda j: share(j, [dof(0, YAW)]))
    f_d, zeta = lam[k].imag / (2 * np.pi), -lam[k].real / abs(lam[k])
    # carbody modes on the secondary suspension: lower sway lightly damped (lateral dampers),
    # yaw nearly critically (the yaw dampers)
    assert 0.3 < f_d < 1.5 and 0.05 < zeta < 0.99
    w = left[:, k].conj() / (left[:, k].conj() @ right[:, k])   # q = w . z: dq/dt = lambda q
    shape = np.zeros(35)
    shape[keep] = right[:n, k].real
    steps = int(round(min(2.5 / f_d, 0.05 + 8 / -lam[k].real) / dt))   # 2.5 periods or e^-8
    q = run_on_springs(car, model, kv, kl, shape, dt, steps, lambda dX, V: w @ np.r_[dX[keep], V[keep]])
    t = dt * np.arange(steps)
    free = t > 0.05
    free &= np.abs(q) > 1e-2 * np.abs(q[free]).max()   # until it has decayed 100-fold
    sigma = np.polyfit(t[free], np.log(np.abs(q[free])), 1)[0]
    omega = np.polyfit(t[free], np.unwrap(np.angle(q[free])), 1)[0]
    # measured: lower sway 3e-6 (sigma) and 8e-6 (omega) of |lambda|, yaw 6e-5 and 1e-4 (it
    # decays 100-fold within 0.9 s, so the other modes' leakage weighs more: the discrete map's
    # modes are Zhai's, not exactly A's, and Zhai's own errors are ~(|lambda| dt)^2 ~ 1e-5);
    # 1e-3 is the margin, far below what a wrong damper, lever arm or gyroscopic sign gives
    assert abs(sigma - lam[k].real) < 1e-3 * abs(lam[k])
    assert abs(omega - lam[k].imag) < 1e-3 * abs(lam[k])
