"""A 2D study runs in 3D unchanged (issue 17, item 2): the 2D vertical parameter names, every 2D
parameter set, [contact] G as the 3D normal stiffness, and the keys one model has and the other
has not. The run comparison through the FMUs is in tests/test_run3d.py
(test_2d_study_with_crh2_and_contact_G_gives_the_2d_wheel_forces_in_3d)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cosim import contact3d_kernel
from cosim.contact3d import WheelRailContact
from cosim.errors import ParameterError, ScenarioError
from cosim.master3d import NAMES_2D_TO_3D, vehicle_key_hint, vehicle_parameters3d
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.profiles import arc_rail, conical_wheel, s1002, uic60
from test_contact3d_kernel import _assert_same, _cases
from tti_vehicle3d_params import (CAR_PARAMETERS_3D, PARAMETER_SETS_3D, REFERENCES, SOURCES_3D,
                                  VERTICAL_FIELDS)
from tti_vehicle_params import PARAMETER_SETS

V, MU = 97.0, 0.3


# --- every 2D set exists for the 3D car -----------------------------------------------------
@pytest.mark.parametrize("name", sorted(PARAMETER_SETS))
def test_every_2d_set_exists_in_3d_with_the_same_vertical_values(name):
    p3 = PARAMETER_SETS_3D[name]
    p2 = PARAMETER_SETS[name]
    for three, two in VERTICAL_FIELDS.items():  # equal, not close: the same published numbers
        assert getattr(p3, three) == getattr(p2, two), three
    # every value of the set has its source, a reference or "not published"
    for field, text in SOURCES_3D[name].items():
        assert text.startswith(("not published", "primary forces")) or \
            any(r in text for r in REFERENCES), (field, text)
    # the lateral plane is there: a lateral suspension and the spans the spatial car needs
    assert p3.primary_stiffness_y > 0 and p3.secondary_stiffness_y > 0
    assert p3.contact_half_span > 0 and p3.carbody_cg_height > p3.wheel_radius


def test_every_2d_set_is_a_3d_set_and_the_3d_fmu_lists_it():
    assert set(PARAMETER_SETS) <= set(PARAMETER_SETS_3D)


# --- the 2D vertical names in 3D ------------------------------------------------------------
def _fmu(names, computed=("wheel_radius",)):
    """What `vehicle_parameters3d` reads of an FMU: its variable names and causalities (the
    3D car computes its wheel_radius)."""
    variables = [SimpleNamespace(name=n, causality="parameter") for n in names] + \
        [SimpleNamespace(name=n, causality="calculatedParameter") for n in computed]
    return SimpleNamespace(model_description=SimpleNamespace(modelVariables=variables))


FMU_3D = _fmu([n for n, *_ in CAR_PARAMETERS_3D])


def test_the_2d_vertical_names_set_the_3d_values():
    problems = []
    given = {"primary.stiffness": 1.2e6, "primary.damping": 2e4, "secondary.stiffness": 3e5,
             "secondary.damping": 1e4, "wheel_radius": 0.44, "carbody.mass": 4e4}
    out = vehicle_parameters3d(given, FMU_3D, problems)
    assert problems == []
    assert out == {"primary.stiffness_z": 1.2e6, "primary.damping_z": 2e4,
                   "secondary.stiffness_z": 3e5, "secondary.damping_z": 1e4,
                   "wheelset.radius": 0.44, "carbody.mass": 4e4}
    assert set(NAMES_2D_TO_3D.values()) <= {n for n, *_ in CAR_PARAMETERS_3D}


def test_both_names_with_one_value_are_accepted_and_with_two_refused_naming_both():
    problems = []
    out = vehicle_parameters3d({"primary.stiffness": 1e6, "primary.stiffness_z": 1e6}, FMU_3D,
                               problems)
    assert problems == [] and out == {"primary.stiffness_z": 1e6}
    out = vehicle_parameters3d({"primary.stiffness": 1e6, "primary.stiffness_z": 2e6,
                                "secondary.damping": 1e4, "secondary.damping_z": 3e4}, FMU_3D,
                               problems)
    assert len(problems) == 2  # every conflict at once
    assert problems[0].startswith("train.parameters.primary.stiffness = 1000000.0 and "
                                  "train.parameters.primary.stiffness_z = 2000000.0: ")
    assert "secondary.damping" in problems[1] and "secondary.damping_z" in problems[1]


def test_an_fmu_that_has_the_2d_name_gets_it_as_given():
    """A third-party vehicle3d FMU with a `primary.stiffness` of its own: not renamed."""
    fmu = _fmu(["primary.stiffness", "primary.stiffness_z"])
    problems = []
    assert vehicle_parameters3d({"primary.stiffness": 1e6}, fmu, problems) == \
        {"primary.stiffness": 1e6}
    assert problems == []


def test_a_name_of_the_other_model_says_which_model_has_it():
    msg = "train.parameters.{}: the FMU has no variable of that name"
    assert vehicle_key_hint(msg.format("primary.stiffness_y"), "2d") == \
        msg.format("primary.stiffness_y") + ' (it is a parameter of the 3D car, ' \
        'simulation.model = "3d")'
    assert vehicle_key_hint(msg.format("primary.stiffness_z"), "2d").endswith(
        "the 2D car's is 'primary.stiffness')")
    assert vehicle_key_hint(msg.format("bogus"), "2d") == msg.format("bogus")
    assert vehicle_key_hint("train.parameters.carbody.mass = -1: must be > 0", "2d") == \
        "train.parameters.carbody.mass = -1: must be > 0"


# --- [contact] G as the 3D normal stiffness ---------------------------------------------------
@pytest.fixture(scope="module")
def table():
    return contact_table(WheelRailPair(s1002(), uic60()), y_max=0.008, step=1e-4)


def test_given_G_is_the_hertz_constant_of_every_point(table):
    """N = (δ_n/G)^{3/2} with the given G at every loaded point (closed form, to round-off:
    1e-12), where the profiles' G differ point by point."""
    G = 5e-8
    law = WheelRailContact(table, V, MU, G=G, compiled=False)
    free = WheelRailContact(table, V, MU, compiled=False)
    rng = np.random.default_rng(3)
    for case, (ws, rails, irr) in _cases("S1002/UIC60", table, law, rng):
        f = law.evaluate_numpy(ws, rails, irr)
        loaded = f.N > 0
        if case != "separated":
            assert loaded.any()
        np.testing.assert_allclose(f.N[loaded], (f.penetration[loaded] / G) ** 1.5, rtol=1e-12)
        g = free.evaluate_numpy(ws, rails, irr)
        assert np.array_equal(g.penetration, f.penetration)  # the geometry is the profiles'
        if loaded.any():
            assert not np.allclose(g.N[loaded], f.N[loaded], rtol=1e-3)  # G did change


def test_given_G_sets_the_static_compression_of_a_one_point_wheel():
    """A 1:40 cone on an R300 arc rail (one point per wheel at δ = atan(1/40), gap 0 centred):
    Q = N cos δ with N = (cos δ Δz / G)^{3/2}, so Δz = G (Q / cos δ)^{2/3} / cos δ (closed
    form; the bisection's 1e-3 / 2^80 m and round-off: 1e-9)."""
    cone = contact_table(WheelRailPair(conical_wheel(0.025), arc_rail(0.3), r0=0.43,
                                       flange_back_spacing=1.36, gauge=1.5, gauge_depth=None,
                                       cant=0.0), y_max=0.006, step=1e-4)
    G, Q = 5e-8, 7e4
    law = WheelRailContact(cone, V, MU, G=G, compiled=False)
    c = np.cos(np.arctan(0.025))
    dz = law.compression(np.array([[Q, Q]]))
    np.testing.assert_allclose(dz, G * (Q / c) ** (2 / 3) / c, rtol=1e-9)
    # and the 2D law's G of that wheel is the given one within cos δ^{-5/3} - 1 = 5.2e-4
    assert law.equivalent_G(Q) == pytest.approx(G, rel=6e-4)
    assert law.equivalent_G(Q) != pytest.approx(G, rel=4e-4)


@pytest.mark.skipif(contact3d_kernel.library() is None, reason="no C compiler")
def test_compiled_and_numpy_law_agree_with_a_given_G(table):
    """The C kernel reads G from the same rows: equal to round-off (1e-9, as
    tests/test_contact3d_kernel.py)."""
    law = WheelRailContact(table, V, MU, G=4.2e-8)
    assert law.kernel is not None
    rng = np.random.default_rng(9)
    for _, (ws, rails, irr) in _cases("S1002/UIC60", table, law, rng):
        _assert_same(law.evaluate(ws, rails, irr), law.evaluate_numpy(ws, rails, irr))


@pytest.mark.parametrize("G", [0.0, -1e-8, float("nan"), "5e-8"])
def test_a_bad_G_is_refused(table, G):
    with pytest.raises(ParameterError, match="G = .*must be a Hertz constant > 0"):
        WheelRailContact(table, V, MU, G=G)


def test_linear_hertz_in_3d_is_refused_naming_the_key():
    from cosim.master3d import normal_G
    from cosim.scenario import check_scenario

    sc = check_scenario({"simulation": {"model": "3d"}, "contact": {"law": "linear-hertz"}})
    problems, notes = [], []
    assert normal_G(sc, 0.43, problems, notes) is None
    assert problems == ["contact.law = 'linear-hertz': the linearised law is 2D only (the 3D "
                        "model's normal law is Hertz, F = (δ/G)^1.5); give law = 'hertz' or "
                        "set simulation.model = \"2d\""]
    # tread alone: the 2D G, Zhai's fit at the wheel radius, and its note
    from cosim.contact import hertz_G

    sc = check_scenario({"simulation": {"model": "3d"}, "contact": {"tread": "worn"}})
    assert normal_G(sc, 0.43, problems, notes) == hertz_G(0.43, "worn")
    assert len(notes) == 1 and notes[0].startswith("contact.tread = 'worn' (Zhai's fit at "
                                                   "r0 = 0.43 m): G = 4.253e-08")
    # law = "hertz" alone (the default scenario's [contact]) and no [contact]: the profiles
    # give G per point, no note
    for contact in ({"law": "hertz"}, None):
        sc = check_scenario({"simulation": {"model": "3d"},
                             **({"contact": contact} if contact else {})})
        assert normal_G(sc, 0.43, problems, notes) is None
    assert len(notes) == 1 and len(problems) == 1


@pytest.mark.slow
def test_a_3d_name_in_a_2d_run_names_the_3d_model():
    """Through the 2D plan (the built-in 2D vehicle FMU): the message names the 3D car."""
    from cosim.master import prepare

    with pytest.raises(ScenarioError) as err:
        prepare(None, {"simulation": {"distance": 1.0},
                       "train": {"parameters": {"primary.stiffness_y": 1e6}}})
    assert 'train.parameters.primary.stiffness_y: the FMU has no variable of that name (it is ' \
        'a parameter of the 3D car, simulation.model = "3d")' in str(err.value)


def test_2d_only_simulation_keys_in_3d_are_warned_and_force_scale_refused(tmp_path):
    """The 2D detectors and the 2D Newton factor: the 3D run is the same without them (a
    warning naming key and value); train.force_scale would silently not scale a third-party
    vehicle3d FMU's forces (a problem). At their defaults: nothing."""
    from cosim.master3d import two_d_only
    from cosim.scenario import check_scenario

    problems, warnings = [], []
    two_d_only(check_scenario({"simulation": {"model": "3d"}}), problems, warnings)
    assert problems == [] and warnings == []
    fmu = tmp_path / "car.fmu"
    fmu.write_bytes(b"x")  # (the scenario check wants the file; two_d_only does not open it)
    sc = check_scenario({"simulation": {"model": "3d", "max_ringing": 0.5, "relaxation": 0.7,
                                        "max_contact_losses": 0},
                         "train": {"fmu": str(fmu), "force_scale": 2.0}})
    two_d_only(sc, problems, warnings)
    assert [w.split(":")[0] for w in warnings] == ["simulation.relaxation = 0.7",
                                                   "simulation.max_ringing = 0.5",
                                                   "simulation.max_contact_losses = 0"]
    assert all("not used by the 3D run" in w and "2D only" in w for w in warnings)
    assert problems == ["train.force_scale = 2.0: 2D only (a 2D vehicle FMU's force per wheel); "
                        "a vehicle3d FMU takes the wheelset wrench of contract v2 unscaled: "
                        "leave it out"]
