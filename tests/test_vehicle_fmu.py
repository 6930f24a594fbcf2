"""The built vehicle FMU under fmpy: contract, timing, static start, two instances, rollback,
equality with the physics module, and every bad-input rule reaching the FMI log."""
from __future__ import annotations

import dataclasses

import fmpy
import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from tti_vehicle_params import PARAMETER_SETS
from tti_vehicle_zhai import CarModel, ZhaiIntegrator, conservative_contact_stiffness

WHEEL = range(1, 5)
STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL = 2, 3, 4
OUTPUTS = ([f"wheel[{i}].{q}" for q in ("x", "z", "v") for i in WHEEL]
           + ["carbody.z", "carbody.theta", "carbody.a", "carbody.a_front", "carbody.a_rear"]
           + [f"bogie[{j}].{q}" for j in (1, 2) for q in ("z", "theta")])


@pytest.fixture(scope="module")
def unpacked(vehicle_fmu):
    return read_model_description(str(vehicle_fmu)), extract(str(vehicle_fmu))


_CALLBACKS = []   # ctypes callbacks must outlive every FMU instance that may call them


class Car:
    """One instance of the vehicle FMU (fmpy FMU2Slave) with its FMI log captured."""

    def __init__(self, unpacked, name="car", start_time=0.0, **values):
        md, unzipdir = unpacked
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self._cb = fmi2CallbackFunctions()   # kept on self: ctypes callbacks must stay alive
        self._cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.log.append((status, msg.decode())))
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _CALLBACKS.append(self._cb)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=self._cb)
        self.fmu.setupExperiment(startTime=start_time)
        self.set(values)

    def set(self, values: dict):
        for k, v in values.items():
            if isinstance(v, str):
                self.fmu.setString([self.vr[k]], [v])
            else:
                self.fmu.setReal([self.vr[k]], [float(v)])

    def get(self, *names) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def init(self, z_init=None):
        self.fmu.enterInitializationMode()
        if z_init is not None:
            self.set({f"wheel[{i}].z_init": z for i, z in zip(WHEEL, z_init)})
        self.fmu.exitInitializationMode()

    def step(self, t, dt, F):
        self.fmu.setReal([self.vr[f"wheel[{i}].F"] for i in WHEEL], list(map(float, F)))
        self.fmu.doStep(t, dt)

    def errors(self) -> list[str]:
        return [m for s, m in self.log if s == STATUS_ERROR]

    def close(self):
        self.fmu.freeInstance()


def instances(unpacked, cls=Car, prefix="car"):
    """The body of a `cars` fixture: yields a factory of `cls` instances named prefix1,
    prefix2, ...; afterwards checks each one's log and frees it."""
    made = []

    def make(**kw):
        made.append(cls(unpacked, name=f"{prefix}{len(made) + 1}", **kw))
        return made[-1]

    yield make
    for c in made:
        # the facade never raises, so pythonfmu never reports fmi2Fatal
        assert not [m for st, m in c.log if st == STATUS_FATAL], c.log
        c.close()


@pytest.fixture
def cars(unpacked):
    yield from instances(unpacked)


def test_model_description_has_the_contract_variables(unpacked):
    md, _ = unpacked
    var = {v.name: v for v in md.modelVariables}
    expected = {"speed": "parameter", "x_start": "parameter", "zhai.psi": "parameter",
                "zhai.phi": "parameter", "gravity": "parameter", "parameter_set": "parameter",
                "contact_stiffness": "parameter", "zhai.max_stable_step": "calculatedParameter"}
    for name in ("carbody.mass", "carbody.pitch_inertia", "bogie.mass", "bogie.pitch_inertia",
                 "wheelset.mass", "primary.stiffness", "primary.damping", "secondary.stiffness",
                 "secondary.damping", "bogie_half_spacing", "axle_half_spacing", "wheel_radius"):
        expected[name] = "parameter"
    for i in WHEEL:
        expected.update({f"wheel[{i}].F": "input", f"wheel[{i}].z_init": "input",
                         f"wheel[{i}].F_static": "calculatedParameter"})
    expected.update({name: "output" for name in OUTPUTS})
    for name, causality in expected.items():
        assert var[name].causality == causality, name
        assert var[name].description.endswith("]"), name   # unit in brackets (COMMON.md)
    from cosim.interface import VEHICLE
    for v in VEHICLE:   # the master's contract table
        for name in v.expand(4):
            assert var[name].causality == v.causality, name
            assert var[name].description.endswith(f"[{v.unit}]"), name


def test_outputs_at_start_time_and_during_initialization(cars):
    car = cars(start_time=0.5, speed=80.0, x_start=12.0)
    model = CarModel(PARAMETER_SETS["CRH3"])
    x_expected = 12.0 + 80.0 * 0.5 + model.wheel_offsets
    car.fmu.enterInitializationMode()
    xs = car.get(*[f"wheel[{i}].x" for i in WHEEL])
    # same expression as the FMU: exact up to rounding of one multiply-add
    np.testing.assert_allclose(xs, x_expected, rtol=1e-15)
    F_static = car.get(*[f"wheel[{i}].F_static" for i in WHEEL])
    np.testing.assert_array_equal(F_static, model.static_wheel_loads())   # same code path: exact
    z_init = np.array([1e-3, 1.2e-3, 0.9e-3, 1.1e-3])
    car.set({f"wheel[{i}].z_init": z for i, z in zip(WHEEL, z_init)})
    car.fmu.exitInitializationMode()
    np.testing.assert_allclose(car.get(*[f"wheel[{i}].x" for i in WHEEL]), x_expected, rtol=1e-15)
    X0 = model.static_state(z_init)
    np.testing.assert_array_equal(car.get(*[f"wheel[{i}].z" for i in WHEEL]), z_init)
    np.testing.assert_array_equal(car.get("carbody.z", "carbody.theta", "bogie[1].z", "bogie[1].theta",
                                          "bogie[2].z", "bogie[2].theta"), X0[:6])
    # at rest in static equilibrium: accelerations are rounding (weight/mass * 1e-15)
    assert np.abs(car.get("carbody.a", "carbody.a_front", "carbody.a_rear")).max() < 1e-9
    assert car.get("zhai.max_stable_step")[0] == model.max_stable_dt(conservative_contact_stiffness(model))


def test_static_start_stays_at_rest(cars):
    car = cars(speed=83.0)
    car.fmu.enterInitializationMode()
    F = car.get(*[f"wheel[{i}].F_static" for i in WHEEL])
    z_init = F / 1.0e8 + 4.57e-8 * 0.46 ** -0.149 * F ** (2 / 3)   # rail deflection + Hertz
    car.set({f"wheel[{i}].z_init": z for i, z in zip(WHEEL, z_init)})
    car.fmu.exitInitializationMode()
    z0 = car.get("carbody.z", *[f"wheel[{i}].z" for i in WHEEL])
    a_max = 0.0
    for n in range(10000):   # 1 s at 0.1 ms, the static loads held
        car.step(n * 1e-4, 1e-4, F)
        a_max = max(a_max, np.abs(car.get("carbody.a", "carbody.a_front", "carbody.a_rear")).max())
    assert a_max < 1e-9   # the criterion; rounding gives ~1e-14 m/s2
    z1 = car.get("carbody.z", *[f"wheel[{i}].z" for i in WHEEL])
    assert np.abs(z1 - z0).max() < 1e-12   # no drift beyond rounding
    np.testing.assert_allclose(car.get("wheel[1].x"), 83.0 * 1.0, rtol=1e-12)


def physics_run(params, x_start, speed, forces, dt, z_init=None, t0=0.0):
    """The same run done with the physics module directly; returns outputs per step."""
    model = CarModel(params)
    integ = ZhaiIntegrator(model, dt, X0=model.static_state(z_init),
                           contact_stiffness=conservative_contact_stiffness(model))
    lc = params.bogie_half_spacing
    rows = []
    for n, F in enumerate(forces):
        integ.step(F)
        t = t0 + n * dt + dt
        a = integ.body_accelerations()
        rows.append(np.r_[x_start + speed * t + model.wheel_offsets, integ.X[6:], integ.V[6:],
                          integ.X[0], integ.X[1], a[0], a[0] - lc * a[1], a[0] + lc * a[1],
                          integ.X[2], integ.X[3], integ.X[4], integ.X[5]])
    return np.array(rows)


def force_history(model, n, seed):
    rng = np.random.default_rng(seed)
    F0 = model.static_wheel_loads()
    t = np.arange(n)[:, None] * 1e-4
    return F0 * (1 + 0.3 * np.sin(2 * np.pi * 60 * t + rng.uniform(0, 6, 4)))


def test_two_instances_in_one_process_are_independent(cars):
    pA, pB = PARAMETER_SETS["CRH3"], PARAMETER_SETS["CRH2"]
    a = cars(speed=80.0, x_start=0.0)
    b = cars(speed=80.0, x_start=-30.0, parameter_set="CRH2")
    a.init()
    b.init(z_init=[1e-3, 1e-3, 2e-3, 2e-3])
    FA, FB = force_history(CarModel(pA), 300, 1), force_history(CarModel(pB), 300, 2)
    outA, outB = [], []
    for n in range(300):   # interleaved, as a master drives a train
        a.step(n * 1e-4, 1e-4, FA[n])
        b.step(n * 1e-4, 1e-4, FB[n])
        outA.append(a.get(*OUTPUTS))
        outB.append(b.get(*OUTPUTS))
    refA = physics_run(pA, 0.0, 80.0, FA, 1e-4)
    refB = physics_run(pB, -30.0, 80.0, FB, 1e-4, z_init=[1e-3, 1e-3, 2e-3, 2e-3])
    # exact: each instance runs the physics module's own operations on the same inputs; any
    # shared state between instances would break the equality
    np.testing.assert_array_equal(np.array(outA), refA)
    np.testing.assert_array_equal(np.array(outB), refB)
    assert not np.array_equal(np.array(outA)[:, :4], np.array(outB)[:, :4])


def test_simulate_fmu_with_prescribed_forces_equals_physics(vehicle_fmu):
    model = CarModel(PARAMETER_SETS["CRH3"])
    n, dt = 200, 1e-4
    F = force_history(model, n + 1, 7)
    signals = np.zeros(n + 1, dtype=[("time", float)] + [(f"wheel[{i}].F", float) for i in WHEEL])
    signals["time"] = np.arange(n + 1) * dt
    for i in WHEEL:
        signals[f"wheel[{i}].F"] = F[:, i - 1]
    res = fmpy.simulate_fmu(str(vehicle_fmu), start_time=0.0, stop_time=n * dt, step_size=dt,
                            output_interval=dt, input=signals, output=OUTPUTS,
                            start_values={"speed": 83.0, "x_start": 5.0})
    assert len(res) == n + 1
    ref = physics_run(PARAMETER_SETS["CRH3"], 5.0, 83.0, F[:n], dt)
    got = np.column_stack([res[name] for name in OUTPUTS])[1:]
    # fmpy computes the communication points as start + k * interval and interpolates the
    # input table at them, so times and forces agree with the reference to rounding
    # (~1e-16 relative); 1e-9 of each channel's range is far above that
    scale = np.abs(ref).max(axis=0) + 1e-30
    assert np.all(np.abs(got - ref) <= 1e-9 * scale)


def test_rollback_and_serialized_state_continue_bit_identically(cars):
    model = CarModel(PARAMETER_SETS["CRH3"])
    F = force_history(model, 120, 4)
    car = cars(speed=70.0, x_start=3.0)
    car.init(z_init=[2e-3, 2e-3, 1e-3, 1e-3])
    for n in range(40):
        car.step(n * 1e-4, 1e-4, F[n])
    state = car.fmu.getFMUstate()
    blob = car.fmu.serializeFMUstate(state)
    first = []
    for n in range(40, 120):
        car.step(n * 1e-4, 1e-4, F[n])
        first.append(car.get(*OUTPUTS))
    car.fmu.setFMUstate(state)          # roll back mid-run
    again = []
    for n in range(40, 120):
        car.step(n * 1e-4, 1e-4, F[n])
        again.append(car.get(*OUTPUTS))
    np.testing.assert_array_equal(np.array(again), np.array(first))   # bit-identical
    car.fmu.freeFMUstate(state)
    # the serialized state restored into a fresh instance set up differently continues the
    # same way: parameters, inputs, counters and arrays all travel with the state
    other = cars(speed=10.0, x_start=-100.0, parameter_set="CRH2")
    other.init()
    other.fmu.setFMUstate(other.fmu.deSerializeFMUstate(blob))
    third = []
    for n in range(40, 120):
        other.step(n * 1e-4, 1e-4, F[n])
        third.append(other.get(*OUTPUTS))
    np.testing.assert_array_equal(np.array(third), np.array(first))


def test_parameter_set_with_explicit_override(cars):
    car = cars(parameter_set="CRH2", **{"carbody.mass": 40000.0})
    crh2 = PARAMETER_SETS["CRH2"]
    assert car.get("carbody.mass")[0] == 40000.0
    assert car.get("bogie.mass", "wheel_radius").tolist() == [crh2.bogie_mass, crh2.wheel_radius]
    expected = CarModel(dataclasses.replace(crh2, carbody_mass=40000.0)).static_wheel_loads()
    np.testing.assert_array_equal(car.get(*[f"wheel[{i}].F_static" for i in WHEEL]), expected)


@pytest.mark.parametrize("name, value, message", [
    ("carbody.mass", -1.0, "carbody.mass = -1.0: must be > 0"),
    ("bogie.pitch_inertia", 0.0, "bogie.pitch_inertia = 0.0: must be > 0"),
    ("primary.stiffness", 0.0, "primary.stiffness = 0.0: must be > 0"),
    ("secondary.damping", -5.0, "secondary.damping = -5.0: must be >= 0"),
    ("axle_half_spacing", 10.0, "axle_half_spacing = 10.0: must be < bogie_half_spacing"),
    ("speed", -1.0, "speed = -1.0: must be finite and >= 0"),
    ("zhai.psi", 0.0, "zhai.psi = 0.0: Zhai's parameter must be in (0, 1]"),
    ("contact_stiffness", -1.0, "contact_stiffness = -1.0: must be >= 0"),
    ("gravity", float("nan"), "gravity = nan: must be finite"),
])
def test_bad_parameter_reaches_the_log(cars, name, value, message):
    car = cars(**{name: value})
    car.fmu.enterInitializationMode()
    car.fmu.exitInitializationMode()   # pythonfmu cannot fail here without crashing later
    assert any(message in m for m in car.errors()), car.log
    with pytest.raises(FMICallException) as e:   # ...so the instance refuses to run
        car.step(0.0, 1e-4, np.full(4, 7e4))
    assert e.value.status == STATUS_DISCARD
    assert any(m.startswith("refusing to step: ") and message in m for m in car.errors()), car.log


def test_parameter_dependent_getters_return_nan_for_bad_parameters(cars):
    car = cars(**{"carbody.mass": -1.0})
    car.fmu.enterInitializationMode()
    assert np.isnan(car.get("wheel[1].F_static", "zhai.max_stable_step", "wheel[1].x")).all()
    # logged once, however often the getters are called
    assert car.errors() == ["carbody.mass = -1.0: must be > 0"]
    car.set({"carbody.mass": 40000.0})   # corrected before the end of initialization
    assert np.isfinite(car.get("wheel[1].F_static"))
    car.fmu.exitInitializationMode()
    car.step(0.0, 1e-4, car.get(*[f"wheel[{i}].F_static" for i in WHEEL]))   # runs


def test_unknown_parameter_set_refused(cars):
    car = cars(parameter_set="TGV")
    assert any("parameter_set = 'TGV': unknown parameter set; known: CRH3, CRH2" in m
               for m in car.errors()), car.log
    car.init()
    with pytest.raises(FMICallException):
        car.step(0.0, 1e-4, np.full(4, 7e4))


def test_unstable_step_refused_with_the_largest_stable_step(cars):
    car = cars(speed=80.0)
    car.init()
    dt_max = car.get("zhai.max_stable_step")[0]
    F = car.get(*[f"wheel[{i}].F_static" for i in WHEEL])
    with pytest.raises(FMICallException) as e:
        car.step(0.0, 0.01, F)
    assert e.value.status == STATUS_DISCARD   # pythonfmu's code for a refused step
    assert any(m.startswith("step size dt = 0.01: exceeds the explicit stability limit")
               and f"largest stable step is {dt_max:.6g} s" in m for m in car.errors()), car.log
    # the state is untouched: a stable step still works and the run goes on
    car.step(0.0, 1e-4, F)
    assert np.abs(car.get("carbody.a")).max() < 1e-9


def test_declared_contact_stiffness_sets_the_limit(cars):
    soft = cars(contact_stiffness=1e8)
    stiff = cars(contact_stiffness=1e11)   # omega ~ 1e4 rad/s on the wheelset: limit ~ 0.2 ms
    for car in (soft, stiff):
        car.init()
    F = soft.get(*[f"wheel[{i}].F_static" for i in WHEEL])
    soft.step(0.0, 5e-4, F)
    with pytest.raises(FMICallException):
        stiff.step(0.0, 5e-4, F)
    assert stiff.get("zhai.max_stable_step")[0] < 5e-4 < soft.get("zhai.max_stable_step")[0]


def test_step_size_change_is_rechecked(cars):
    model = CarModel(PARAMETER_SETS["CRH3"])
    F = force_history(model, 60, 5)
    ref, car = cars(), cars()
    ref.init()
    car.init()
    for n in range(60):
        if n == 30:
            with pytest.raises(FMICallException):
                car.step(n * 1e-4, 0.01, F[n])   # refused, state untouched
        car.step(n * 1e-4, 1e-4, F[n])
        ref.step(n * 1e-4, 1e-4, F[n])
    np.testing.assert_array_equal(car.get(*OUTPUTS), ref.get(*OUTPUTS))   # as if never asked


def test_non_finite_state_names_the_dof_and_time(cars):
    # A stable linear car stays bounded for finite inputs (and infinite inputs are refused
    # before they reach the state), so overflow needs an absurd but rule-abiding car: a 10 g
    # wheelset on an undamped 1 N/m axle box pushed with 1e308 N accelerates beyond the
    # double range.
    car = cars(**{"wheelset.mass": 1e-2, "primary.stiffness": 1.0, "primary.damping": 0.0,
                  "contact_stiffness": 1.0})
    car.init()
    with pytest.raises(FMICallException):
        car.step(0.0, 1e-3, [1e308, 0.0, 0.0, 0.0])
    msgs = car.errors()
    assert any("non-finite" in m and "of z_w" in m and "at t = " in m for m in msgs), car.log
    with pytest.raises(FMICallException):   # a diverged instance stays refused
        car.step(1e-3, 1e-3, np.zeros(4))


def test_non_finite_input_force_refused(cars):
    car = cars()
    car.init()
    F = car.get(*[f"wheel[{i}].F_static" for i in WHEEL])
    F[1] = np.nan
    with pytest.raises(FMICallException):
        car.step(0.0, 1e-4, F)
    assert any(m.startswith("wheel[2].F = nan: contact force input must be finite") for m in car.errors())


def test_fixed_parameter_cannot_change_after_initialization(cars):
    car = cars()
    car.init()
    car.set({"carbody.mass": 30000.0})
    assert car.get("carbody.mass")[0] == PARAMETER_SETS["CRH3"].carbody_mass   # not applied
    assert any(m.startswith("carbody.mass") and "before exitInitializationMode" in m
               for m in car.errors()), car.log
    with pytest.raises(FMICallException):   # the master believes it changed the car: stop it
        car.step(0.0, 1e-4, np.full(4, 7e4))


def test_vehicle_batched_reads_equal_the_getters(vehicle_fmu, tmp_path):
    """The vehicle FMU's fmi2GetReal of outputs (one list lookup per value) and fmi2SetReal of
    the forces give what pythonfmu's per-variable getters and setters give."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(vehicle_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(vehicle_fmu), str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="car")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    names = ["wheel[3].z", "carbody.a", "wheel[1].x", "bogie[2].theta", "wheel[4].v"]
    forces = [vr[f"wheel[{i}].F"] for i in range(1, 5)]
    for n in range(20):
        fmu.setReal(forces, [7e4 + 100.0 * n, 7e4, 7.1e4, 6.9e4])
        fmu.doStep(n * 1e-4, 1e-4)
        batched = fmu.getReal([vr[k] for k in names])
        one_by_one = fmu.getReal([vr[k] for k in names] + [vr["zhai.max_stable_step"]])[:-1]
        assert batched == one_by_one
    assert fmu.getReal([vr["wheel[1].F"]]) == [7e4 + 1900.0]
    fmu.terminate()
    fmu.freeInstance()
