"""The 3D wheel–rail force law (src/cosim/contact3d.py) against hand calculations."""
import numpy as np
import pytest

from cosim.contact3d import (ContactRangeError, RailIrregularity, Rails, WheelRailContact,
                             Wheelsets)
from cosim.errors import ParameterError
from cosim.wheelrail.creep import she_ratio
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.hertz import contact_modulus, hertz_contact
from cosim.wheelrail.kalker import creep_coefficients
from cosim.wheelrail.profiles import arc_rail, conical_wheel, s1002, uic60

LAMBDA, R_RAIL, R0, V, MU = 0.025, 0.3, 0.46, 80.0, 0.3
E, NU = 2.1e11, 0.28


@pytest.fixture(scope="module")
def cone():
    """1:40 cones on R300 arc rails, no cant: one contact point per wheel at δ = atan(λ)."""
    pair = WheelRailPair(conical_wheel(LAMBDA), arc_rail(R_RAIL), r0=R0, flange_back_spacing=1.36,
                         gauge=1.5, gauge_depth=None, cant=0.0)
    table = contact_table(pair, y_max=0.006, step=1e-4)
    return table, WheelRailContact(table, V, MU, E, NU)


def _hand_point(table, y, side):
    """Hertz constants and Kalker coefficients per N of the active point at shift y, from the
    table's curvatures (independent of contact3d's per-row precomputation)."""
    j = table.active[np.argmin(abs(table.y - y)), side]
    r, delta, A2, kw, kr = (float(np.interp(y, table.y, getattr(table, k)[:, side, j]))
                            for k in ("r", "delta", "curv_x_wheel", "kappa_wheel", "kappa_rail"))
    h = hertz_contact(A2 / 2, (kw + kr) / 2, contact_modulus(E, NU))
    return r, delta, h


def _rigid(table, y):
    centre = len(table.y) // 2
    return float(np.interp(y, table.y, table.z) - table.z[centre]), float(np.interp(y, table.y, table.roll))


def test_centred_wheelset_carries_the_static_load_and_no_net_lateral_force(cone):
    table, law = cone
    Q0 = 76e3
    dz = law.compression(np.full((2, 2), Q0))
    f = law.evaluate(Wheelsets.at_rest(2, z=dz[:, 0]), Rails.rigid(2), RailIrregularity.none(2))
    # hand: one point at δ = atan(λ) (the cone's slope), penetration cos δ Δz
    r, delta, h = _hand_point(table, 0.0, 1)
    assert delta == pytest.approx(np.arctan(LAMBDA), rel=1e-9)
    N = (np.cos(delta) * dz[0, 0] / h.G) ** 1.5
    assert f.N[0, 1].max() == pytest.approx(N, rel=1e-9)
    assert N * np.cos(delta) == pytest.approx(Q0, rel=1e-12)  # the bisection's target
    # creep at rest (spin V/r0, contact radius r): ξx = 1 − r/r0, ξy = 0, spin −σ sin δ / r0
    a, b = h.semi_axes(N)
    k = creep_coefficients(a, b, E / (2 * (1 + NU)), NU)
    Fx_lin, Fy_lin = -k.f11 * (1 - r / R0), -k.f23 * (-np.sin(delta) / R0)
    eps = she_ratio(np.hypot(Fx_lin, Fy_lin) / (MU * N))
    Fx, Fy, _ = f.creep
    assert Fx[0, 1].max() == pytest.approx(eps * Fx_lin, rel=1e-9)
    assert Fy[0, 1].max() == pytest.approx(eps * Fy_lin, rel=1e-9)
    # Q = N cos δ + σ sin δ Fy (the lateral creep force's vertical part: ~1e-4 of Q0)
    Q_hand = N * np.cos(delta) + np.sin(delta) * eps * Fy_lin
    assert f.Q == pytest.approx(np.full((2, 2), Q_hand), rel=1e-9)
    assert abs(f.Q[0, 0] / Q0 - 1) < 1e-3
    # the wheels push their rails outward (N sin δ) and cancel: H = 0 to round-off
    Y_right = N * np.sin(delta) - eps * Fy_lin * np.cos(delta)
    assert f.Y[:, 1] == pytest.approx([Y_right] * 2, rel=1e-9)
    assert f.Y[:, 0] == pytest.approx([-Y_right] * 2, rel=1e-9)
    assert np.abs(f.H).max() < 1e-9 * Q0
    assert np.abs(f.wrench[:, [0, 2, 4]]).max() < 1e-8 * Q0  # no lateral, roll or yaw load


def test_lateral_creep_force_is_minus_f22_xi_on_a_shifted_cone(cone):
    table, law = cone
    y = 2e-3
    z_rig, roll_rig = _rigid(table, y)
    r, delta, h = _hand_point(table, y, 1)
    dz = 8e-5
    spin = V / r  # the wheelset spins freely on the shifted wheel's radius: no ξx

    def forces(vy):
        ws = Wheelsets.at_rest(1, y=y, z=z_rig + dz, roll=roll_rig, vy=vy, vpitch=V / R0 - spin)
        return law.evaluate(ws, Rails.rigid(1), RailIrregularity.none(1))

    f0, f1 = forces(0.0), forces(0.002)
    N = f1.N[0, 1].max()
    assert f0.N[0, 1].max() == pytest.approx(N, rel=1e-12)  # a lateral velocity does not load
    a, b = h.semi_axes(N)
    k = creep_coefficients(a, b, E / (2 * (1 + NU)), NU)
    d_xi = 0.002 * np.cos(delta) / V  # ξy = ẏ cos δ / V (centred contact frame, no yaw)
    j = f1.N[0, 1].argmax()
    dFy = f1.creep[1][0, 1, j] - f0.creep[1][0, 1, j]
    # both forces are lateral (no ξx), so the SHE slope dF'/dF = 1 − 2u/3 + u²/9 at the
    # midpoint turns −f22 Δξ into the force change (secant vs midpoint tangent: O(Δu²) ~ 1e-6)
    # spin creepage (ω·n)/V with ω_z = −Ωφ from the rigid roll φ
    phi = (-spin * np.sin(delta) - spin * roll_rig * np.cos(delta)) / V
    u = abs(-k.f22 * d_xi / 2 - k.f23 * phi) / (MU * N)
    assert dFy == pytest.approx(-k.f22 * d_xi * (1 - 2 * u / 3 + u**2 / 9), rel=1e-4)
    # exactly: the linear forces scaled by the SHE ratio
    Fx, Fy, _ = (c[0, 1, j] for c in f1.creep)
    xi_x = 1 - spin * r / V  # = 0 (to first order in roll: ζ − φη = r)
    Fx_lin, Fy_lin = -k.f11 * xi_x, -k.f22 * d_xi - k.f23 * phi
    eps = she_ratio(np.hypot(Fx_lin, Fy_lin) / (MU * N))
    # ξx vanishes to first order in roll; its second-order rest (φ² r/2 ~ 1e-9) is below 1 N
    assert abs(Fx - eps * Fx_lin) < 1.0
    assert Fy == pytest.approx(eps * Fy_lin, rel=2e-3)


def test_saturation_follows_shen_hedrick_elkins(cone):
    table, law = cone
    for vy, u_min in ((0.5, 0.3), (3.0, 3.0)):
        ws = Wheelsets.at_rest(1, z=8e-5, vy=vy)
        f = law.evaluate(ws, Rails.rigid(1), RailIrregularity.none(1))
        j = f.N[0, 1].argmax()
        N = f.N[0, 1, j]
        Fx, Fy = f.creep[0][0, 1, j], f.creep[1][0, 1, j]
        F = np.hypot(Fx, Fy)
        # the unsaturated force from the same point and creepages: f = G ab C ξ
        r, delta, h = _hand_point(table, 0.0, 1)
        a, b = h.semi_axes(N)
        k = creep_coefficients(a, b, E / (2 * (1 + NU)), NU)
        xi_y = vy * np.cos(delta) / V
        spin = -np.sin(delta) / R0
        F_lin = np.hypot(-k.f11 * (1 - r / R0), -k.f22 * xi_y - k.f23 * spin)
        u = F_lin / (MU * N)
        assert u > u_min
        expected = MU * N * (u - u**2 / 3 + u**3 / 27) if u < 3 else MU * N
        assert F == pytest.approx(expected, rel=1e-9)
        assert F <= MU * N * (1 + 1e-12)


def test_wrench_is_the_virtual_work_of_the_point_forces(cone):
    table, law = cone
    rng = np.random.default_rng(3)
    n = 3
    ws = Wheelsets(y=rng.uniform(-3e-3, 3e-3, n), z=rng.uniform(5e-5, 1e-4, n),
                   roll=rng.uniform(-1e-3, 1e-3, n), yaw=rng.uniform(-1e-3, 1e-3, n),
                   vy=rng.uniform(-0.1, 0.1, n), vz=rng.uniform(-0.1, 0.1, n),
                   vroll=rng.uniform(-0.1, 0.1, n), vyaw=rng.uniform(-0.1, 0.1, n),
                   vpitch=rng.uniform(-0.5, 0.5, n))
    f = law.evaluate(ws, Rails.rigid(n), RailIrregularity.none(n))
    r = np.concatenate([np.zeros(f.offset.shape[:-1] + (1,)), f.offset], -1)  # (0, b, h)
    M = np.cross(r, f.force) + f.moment
    expected = np.stack([f.force[..., 1].sum((1, 2)), f.force[..., 2].sum((1, 2)),
                         M[..., 0].sum((1, 2)), M[..., 1].sum((1, 2)), M[..., 2].sum((1, 2))], -1)
    assert f.wrench == pytest.approx(expected, rel=1e-12, abs=1e-9)
    # the rail loads are the wheels' forces reversed
    assert f.rail_load[0] == pytest.approx(-f.force[..., 2].sum(-1), rel=1e-14)
    assert f.rail_load[1] == pytest.approx(-f.force[..., 1].sum(-1), rel=1e-14)


def test_moving_rails_and_wheelset_together_changes_nothing(cone):
    _, law = cone
    ws = Wheelsets.at_rest(2, y=np.array([1e-3, -2e-3]), z=np.array([9e-5, 7e-5]),
                           vy=np.array([0.01, -0.02]), vz=np.array([0.03, 0.0]))
    f0 = law.evaluate(ws, Rails.rigid(2), RailIrregularity.none(2))
    w, lat = 1.3e-3, 0.7e-3  # both rails down and to the right, wheelsets with them
    moved = Wheelsets(**{**ws.__dict__, "y": ws.y + lat, "z": ws.z + w, "vy": ws.vy + 0.05,
                         "vz": ws.vz + 0.2})
    rails = Rails(np.full((2, 2), w), np.full((2, 2), 0.2), np.full((2, 2), lat), np.full((2, 2), 0.05))
    f1 = law.evaluate(moved, rails, RailIrregularity.none(2))
    assert f1.Q == pytest.approx(f0.Q, rel=1e-9)
    assert f1.Y == pytest.approx(f0.Y, rel=1e-9, abs=1e-6)
    # an irregularity is the same as a rail displacement
    irr = RailIrregularity(np.full((2, 2), w), np.full((2, 2), lat), np.full((2, 2), 0.2),
                           np.full((2, 2), 0.05))
    f2 = law.evaluate(moved, Rails.rigid(2), irr)
    assert f2.Q == pytest.approx(f1.Q, rel=1e-12)
    assert f2.Y == pytest.approx(f1.Y, rel=1e-12)


def test_equivalent_2d_constant_of_a_single_point(cone):
    table, law = cone
    _, delta, h = _hand_point(table, 0.0, 1)
    # Q = cos δ (cos δ Δz / G)^{3/2}  =>  Δz = G Q^{2/3} / cos^{5/3} δ
    assert law.equivalent_G(76e3) == pytest.approx(h.G / np.cos(delta) ** (5 / 3), rel=1e-9)


@pytest.mark.slow
def test_two_point_contact_of_the_real_profiles_shares_the_load():
    pair = WheelRailPair(s1002(), uic60())
    table = contact_table(pair, y_max=0.008, step=1e-4)
    law = WheelRailContact(table, V, MU)
    dz = law.compression(np.full((1, 2), 76e3))
    f = law.evaluate(Wheelsets.at_rest(1, z=dz[:, 0]), Rails.rigid(1), RailIrregularity.none(1))
    # centred S1002 on UIC60 1:40: two tread points within 10 µm of each other both carry load
    assert (f.N[0] > 1e3).all()
    assert f.Q == pytest.approx(np.full((1, 2), 76e3), rel=2e-3)  # creep's vertical part
    # flange contact: the right wheel shifted 6.5 mm pushes its rail outward with Y/Q > 0.5
    z_rig, roll_rig = _rigid(table, 6.5e-3)
    ws = Wheelsets.at_rest(1, y=6.5e-3, z=z_rig + 6e-5, roll=roll_rig)
    f = law.evaluate(ws, Rails.rigid(1), RailIrregularity.none(1))
    assert f.derailment[0, 1] > 0.5
    assert f.e[0, 1] < -0.02  # the flange point is on the gauge side of the right rail head


def test_clear_errors(cone):
    table, law = cone
    with pytest.raises(ParameterError, match="mu"):
        WheelRailContact(table, V, 0.0)
    with pytest.raises(ParameterError, match="speed"):
        WheelRailContact(table, 0.0, MU)
    ws = Wheelsets.at_rest(2, y=np.array([0.0, 0.0071]), z=np.array([8e-5, 8e-5]))
    with pytest.raises(ContactRangeError, match=r"wheelset\[2\], left wheel.*7\.1 mm.*flange climb"):
        law.evaluate(ws, Rails.rigid(2), RailIrregularity.none(2))
