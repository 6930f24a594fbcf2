"""The `transition` substructure: ties to a continuum neighbour, the wedge zone and material,
graded layers, the abutment wall, bad input."""

import numpy as np
import pytest

from test_structures_continuum import (LAYERED, LOOSE, S, column, continuum, field, layer, model,
                                       top_force)
from tti_errors import ParameterError
from tti_track.layout import GRAVITY, parse_layout
from tti_track.params import RailParams


def transition(x0, x1, layers, **kw):
    return {"kind": "transition", "x": [x0, x1], "layers": layers, "element_length": S / 2, **kw}


NO_WEDGE = {"top_length": 0.0}


def test_continuum_then_transition_is_one_continuum():
    """A continuum followed by a transition without wedge or grading (smooth abutment wall =
    rollers, like the continuum's track end) is the same body as one continuum over both: the
    shared end nodes tie them. Rail, top surface and stresses agree to 1e-9 (rounding of two
    numberings; measured 9e-13), with gravity and two wheel loads, one right at the boundary."""
    L = 20 * S
    x, P = np.array([L - 1.0, L]), np.array([70e3, 50e3])
    one = model([continuum(0.0, 2 * L, LAYERED)], gravity=True)
    two = model([continuum(0.0, L, LAYERED), transition(L, 2 * L, LAYERED, wedge=NO_WEDGE)],
                gravity=True)
    assert two.n_dof == one.n_dof  # the boundary column counted once
    pts = np.array([1.0, L - 0.2, L, L + 0.2, 2 * L - 1.0])
    depth = np.array([0.1, 0.5, 1.0, 2.0, 3.2])
    for m in (one, two):
        m.static_solve(x, P)
    a, b = one.monitor(pts, depth), two.monitor(pts, depth)
    for key in ("rail.z", "slab.z", "stress.xx", "stress.zz", "stress.xz", "fastener.F"):
        scale = np.abs(a[key]).max()
        assert np.abs(a[key] - b[key]).max() < 1e-9 * scale, key
    assert two.ground_force() == pytest.approx(one.ground_force(), rel=1e-12)


def test_shared_nodes_are_continuous_across_the_boundary():
    """With the wedge (a stiffer transition) the boundary column is one set of nodes: u_x and u_z
    of section[0]'s right end and section[1]'s left end are equal to the bit."""
    L = 20 * S
    m = model([continuum(0.0, L, LAYERED),
               transition(L, 2 * L, LAYERED, wedge={"top_length": 8.0, "height": 2.0, "slope": 2.0,
                                                   "top_depth": 0.7})], gravity=True)
    m.static_solve([L - 0.5], [70e3])
    f0, f1 = field(m, 0), field(m, 1)
    end0 = np.flatnonzero(np.isclose(f0["x"], L))
    end1 = np.flatnonzero(np.isclose(f1["x"], L))
    o0 = np.lexsort((np.arange(end0.size), f0["depth"][end0]))
    o1 = np.lexsort((np.arange(end1.size), f1["depth"][end1]))
    np.testing.assert_array_equal(f0["depth"][end0][o0], f1["depth"][end1][o1])
    np.testing.assert_array_equal(f0["uz"][end0][o0], f1["uz"][end1][o1])
    np.testing.assert_array_equal(f0["ux"][end0][o0], f1["ux"][end1][o1])
    assert np.abs(f0["uz"][end0]).max() > 1e-4  # a real deflection


@pytest.mark.parametrize("abutment", ["right", "left"])
def test_wedge_zone_is_the_inverted_trapezoid(abutment):
    """Elements whose centre lies in the trapezoid (top 12 m long at 0.7 m depth, back slope 1:2,
    2.6 m high, so 6.8 m at the bottom, against the abutment) are the wedge zone: against the
    closed-form test d0 < z < d0 + H and distance from the abutment < L - n (z - d0), element by
    element. Its area is the trapezoid's, (12 + 6.8)/2 * 2.6 m2, within the staircase of one
    element per element row along the sloped face (measured 0.3 %)."""
    x0, x1 = 0.0, 30 * S
    w = {"top_length": 12.0, "slope": 2.0, "height": 2.6, "top_depth": 0.7}
    m = model([transition(x0, x1, LAYERED, wedge=w, abutment=abutment)], gravity=True)
    f = field(m)
    xz = np.column_stack([f["x"], f["depth"]])[f["elements"]]
    xc, zc = xz.mean(axis=1).T
    dist = (x1 - xc) if abutment == "right" else (xc - x0)
    d0, H, n, L = w["top_depth"], w["height"], w["slope"], w["top_length"]
    inside = (zc > d0) & (zc < d0 + H) & (dist < L - n * (zc - d0))
    wedge = np.asarray(f["zone"]) == list(f["zones"]).index("wedge")
    np.testing.assert_array_equal(wedge, inside)
    dx = np.ptp(xz[:, :, 0], axis=1)
    dz = np.ptp(xz[:, :, 1], axis=1)
    area = (dx * dz)[wedge].sum()
    exact = 0.5 * (L + (L - n * H)) * H
    rows = np.unique(np.round(zc[wedge], 9)).size
    assert abs(area - exact) <= rows * (dx * dz)[wedge].max()
    assert abs(area / exact - 1) < 0.01


def test_wedge_takes_its_material():
    """A wedge filling the base layer over the whole section (slope 0, top length = section) turns
    the base into the wedge's material: the mean top settlement is the uniaxial column of
    [bed, wedge material (base's thickness and width), subgrade], exactly (1e-9, rounding), with
    the wedge's E, nu and rho (its weight included)."""
    L = 30 * S
    wedge = {"top_length": L, "slope": 0.0, "height": 0.4, "top_depth": 0.3,
             "E": 6.0e8, "nu": 0.22, "rho": 2250.0}
    # bonded: with gravity the pinned rail ends pull the end columns up and would open a
    # tensionless interface there (a nonlinearity the column formula does not have)
    bonded = LAYERED[:2] + [dict(LAYERED[2], interface="bonded", surface=False)]
    m = model([transition(0.0, L, bonded, wedge=wedge)], gravity=True)
    P = np.array([70e3, 70e3])
    m.static_solve([5.0, 7.5], P)
    f = field(m)
    assert (np.asarray(f["zone"])[np.asarray(f["zone"]) != 1] != 1).all()
    assert set(np.asarray(f["zones"])[f["zone"]]) == {"bed", "wedge", "subgrade"}
    as_column = [bonded[0], dict(bonded[1], E=6.0e8, nu=0.22, rho=2250.0), bonded[2]]
    w_exact, _ = column(as_column, top_force(m) / L, True)
    top = np.flatnonzero(f["depth"] == 0.0)
    assert np.trapezoid(f["uz"][top], f["x"][top]) / L == pytest.approx(w_exact, rel=1e-9)


def test_graded_layer_settles_like_local_columns():
    """A soil layer graded from E = 50 MPa at x0 to 150 MPa at x1 (E_at_x1), 2 m deep, under its own
    weight (rail decoupled: negligible mass on 1e-6 N/m fasteners), rollers and fixed base: each column settles nearly as a 1D
    column of the local modulus, rho g H^2 / (2 M(x)); the neighbours' shear coupling differs from
    that by O((H / length)^2): < 2e-3 at 39 m (measured 9e-4 at a quarter of the length), and the
    difference falls at the observed rate log2(e(39 m) / e(78 m)) in [1.7, 2.3] (measured 1.9,
    2.0, 2.1 at the quarter points). With E_at_x1 = E the layer is the uniform one, to the bit."""
    errors = []
    for L in (60 * S, 120 * S):
        soil = layer("soil", 2.0, 5.0e7, 0.3, 2000.0, 1.5, 4, E_at_x1=1.5e8)
        m = model([transition(0.0, L, [soil], wedge=NO_WEDGE, fastener=LOOSE)], gravity=True,
                  rail=RailParams(mass=1e-6))
        m.static_solve([], [])
        xs = np.array([0.25, 0.5, 0.75]) * L
        w = m.monitor(xs, np.zeros(3))["slab.z"]
        E = 5.0e7 + 1.0e8 * xs / L
        M = E * 0.7 / (1.3 * 0.4)
        errors.append(np.abs(w / (2000.0 * GRAVITY * 2.0**2 / (2 * M)) - 1))
    assert errors[0].max() < 2e-3
    rates = np.log2(errors[0] / errors[1])
    assert ((rates > 1.7) & (rates < 2.3)).all(), rates
    flat = [layer("soil", 2.0, 5.0e7, 0.3, 2000.0, 1.5, 4, E_at_x1=5.0e7)]
    uni = [layer("soil", 2.0, 5.0e7, 0.3, 2000.0, 1.5, 4)]
    a = model([transition(0.0, 20 * S, flat, wedge=NO_WEDGE)], gravity=True)
    b = model([transition(0.0, 20 * S, uni, wedge=NO_WEDGE)], gravity=True)
    for m in (a, b):
        m.static_solve([4.0], [70e3])
    np.testing.assert_array_equal(a.u, b.u)


@pytest.mark.parametrize("wall", ["rollers", "fixed"])
def test_abutment_wall(wall):
    """At the abutment end the soil rests on the wall: u_x = 0 on that column for both walls;
    a rough (fixed) wall also holds u_z at the ground's settlement there (here the base settles
    by 20 mm at the abutment end and 50 mm at the other: the wall column sits at 20 mm), a smooth
    one (rollers) lets the soil slide down it (more than 20 mm at the top under its weight)."""
    L = 20 * S
    settle = {"shape": "linear", "x": [0.0, L], "value": [0.05, 0.02]}
    m = model([transition(0.0, L, LAYERED, wedge=NO_WEDGE, abutment="right", abutment_wall=wall)],
              gravity=True, settlement=settle)
    m.static_solve([], [])
    f = field(m)
    wall_col = np.isclose(f["x"], L)
    assert np.abs(f["ux"][wall_col]).max() == 0.0
    if wall == "fixed":
        np.testing.assert_allclose(f["uz"][wall_col], 0.02, rtol=1e-12)
    else:
        top = wall_col & (f["depth"] == 0.0)
        assert f["uz"][top][0] > 0.02 + 1e-4
    far = np.isclose(f["x"], 0.0)  # the other end: rollers, u_z free; the base follows the ground
    assert np.abs(f["ux"][far]).max() == 0.0
    assert f["uz"][far & (f["depth"] == f["depth"].max())][0] == pytest.approx(0.05, rel=1e-12)


def test_bad_transition_input_is_reported_all_at_once():
    """Wedge too short for its slope, longer than the section, deeper than the continuum; a
    graded modulus <= 0; an unknown abutment side and wall: all in one error. An abutment end that
    meets a continuum is refused (the wall needs the bridge or the track end there)."""
    sec = transition(0.0, 10 * S, LAYERED, abutment="middle", abutment_wall="glued",
                     wedge={"top_length": 8.0, "slope": 2.0, "height": 5.0, "top_depth": 0.5})
    sec["layers"] = [dict(LAYERED[0], E_at_x1=-1.0)] + LAYERED[1:]
    with pytest.raises(ParameterError) as err:
        parse_layout({"sections": [sec]})
    text = str(err.value)
    for key, rule in [("section[0].abutment", "one of"), ("section[0].abutment_wall", "one of"),
                      ("layers[0].E_at_x1", "> 0"),
                      ("wedge.top_length", "at least slope * height = 10"),
                      ("wedge.top_length", "must fit in the section (6.5 m long)"),
                      ("wedge.height", "must lie inside the continuum (3.3 m deep)")]:
        assert any(key in line and rule in line for line in text.splitlines()), (key, text)
    with pytest.raises(ParameterError, match=r"section\[0\]\.abutment.*meets section\[1\] "
                                             r"\(continuum\)"):
        parse_layout({"sections": [transition(0.0, 10 * S, LAYERED, abutment="right"),
                                   continuum(10 * S, 20 * S, LAYERED)]})
    # abutment at the track end or next to a non-continuum section is fine
    parse_layout({"sections": [continuum(0.0, 10 * S, LAYERED),
                               transition(10 * S, 20 * S, LAYERED, abutment="right",
                                          wedge={"top_length": 6.0, "height": 2.0}),
                               {"kind": "slab", "x": [20 * S, 30 * S]}]})
