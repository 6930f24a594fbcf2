"""The 35-DOF spatial car: matrices against independent derivations, eigenfrequencies, the
wheel-rail force mapping, static analysis, the reduction to the 2D car, bad input."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from tti_errors import ParameterError
from tti_vehicle3d import (BODIES, LEFT, PITCH, RIGHT, ROLL, WHEELSETS, YAW, Y, Z, Vehicle3D, dof)
from tti_vehicle3d_params import (FIELD_NAMES_3D, PARAMETER_SETS_3D, REFERENCES, SOURCES_3D)
from tti_vehicle_params import PARAMETER_SETS
from tti_vehicle_zhai import CarModel, LinearOscillator, ZhaiIntegrator

P = PARAMETER_SETS_3D["CRH3"]
# an anti-roll bar so that its element is exercised (the set has none published)
P_BAR = P.with_changes(anti_roll_stiffness=2.5e6)


def hz(omega2):
    return np.sqrt(np.asarray(omega2)) / (2 * np.pi)


# ---------------------------------------------------------------------------------------------
# K against an independent derivation: finite rotations and numerical differentiation
# ---------------------------------------------------------------------------------------------

def element_geometry(p):
    """Independently of the model: every spring (direction, upper, lower, upper point, lower
    point, k) with points relative to the bodies' centres of gravity (a, b, h_down), bodies
    numbered as BODIES. Longitudinal springs attach at the CG height (the model's stated
    convention: no pitch lever, since the bodies' x is not modelled)."""
    out = []
    hc = p.carbody_cg_height - p.secondary_height
    ht = p.bogie_cg_height - p.secondary_height
    htp = p.bogie_cg_height - p.primary_height
    hw = p.wheel_radius - p.primary_height
    for j, (bogie, a) in enumerate(((1, p.bogie_half_spacing), (2, -p.bogie_half_spacing))):
        for s in (-1, 1):
            d = s * p.secondary_half_span
            out += [("x", 0, bogie, (a, d, 0.0), (0.0, d, 0.0), p.secondary_stiffness_x),
                    ("y", 0, bogie, (a, d, hc), (0.0, d, ht), p.secondary_stiffness_y),
                    ("z", 0, bogie, (a, d, hc), (0.0, d, ht), p.secondary_stiffness_z)]
        out.append(("roll", 0, bogie, None, None, p.anti_roll_stiffness))
    for i, ws in enumerate(range(3, 7)):
        bogie, a = 1 + i // 2, (p.axle_half_spacing if i % 2 == 0 else -p.axle_half_spacing)
        for s in (-1, 1):
            d = s * p.primary_half_span
            out += [("x", bogie, ws, (a, d, 0.0), (0.0, d, 0.0), p.primary_stiffness_x),
                    ("y", bogie, ws, (a, d, htp), (0.0, d, hw), p.primary_stiffness_y),
                    ("z", bogie, ws, (a, d, htp), (0.0, d, hw), p.primary_stiffness_z)]
    return out


def elongations(X, geometry):
    """Exact elongation of every spring for body motions X: positions c + R(theta) r with the
    rotation vector theta = (roll, pitch, yaw) about (x, y, z) and c = (0, y, z); a wheelset's
    axle box does not spin, so its pitch entry is left out."""
    X = np.asarray(X)
    out = []
    axis = {"x": 0, "y": 1, "z": 2}
    for d, up, lo, ru, rl, _ in geometry:
        if d == "roll":
            out.append(X[5 * lo + 2] - X[5 * up + 2])
            continue
        pos = []
        for body, r in ((up, ru), (lo, rl)):
            y, z, roll, yaw, pitch = X[5 * body: 5 * body + 5]
            if body >= 3:
                pitch = 0.0
            R = Rotation.from_rotvec([roll, pitch, yaw]).as_matrix()
            pos.append(np.array([0.0, y, z]) + R @ np.array(r))
        out.append((pos[1] - pos[0])[axis[d]] - (np.array(rl) - np.array(ru))[axis[d]])
    return np.array(out)


def independent_stiffness(p):
    """K = J^T diag(k) J with J the central-difference derivative of the exact elongations."""
    geo = element_geometry(p)
    k = np.array([g[5] for g in geo])
    h = 1e-6
    J = np.column_stack([(elongations(h * e, geo) - elongations(-h * e, geo)) / (2 * h)
                         for e in np.eye(35)])
    return J.T @ (k[:, None] * J)


def static_tensions(p, geometry, g=9.81):
    """Tension of every spring on level supports by hand statics (compression < 0): an air
    spring carries a quarter of the carbody, an axle box an eighth of the carbody and a
    quarter of its bogie frame; the lateral and longitudinal springs carry nothing."""
    air, box = -g * p.carbody_mass / 4, -g * (p.carbody_mass / 8 + p.bogie_mass / 4)
    return np.array([(air if up == 0 else box) if d == "z" else 0.0 for d, up, *_ in geometry])


def independent_geometric_stiffness(p):
    """sum_e T_e d2 e_e / dX2 of the exact elongations (rotation matrices, central second
    differences) at the static tensions, over the roll and yaw DOFs (the elongations are
    linear in the translations; pitch is left out by the model's convention)."""
    geo = element_geometry(p)
    T = static_tensions(p, geo)
    f = lambda X: T @ elongations(X, geo)   # noqa: E731
    rot = [dof(k, j) for k in range(7) for j in (ROLL, YAW)]
    h, E = 1e-4, np.eye(35)
    Kg = np.zeros((35, 35))
    for a in rot:
        for b in rot:
            Kg[a, b] = (f(h * (E[a] + E[b])) - f(h * (E[a] - E[b])) - f(h * (E[b] - E[a]))
                        + f(-h * (E[a] + E[b]))) / (4 * h * h)
    return Kg


def test_stiffness_matrix_equals_finite_rotation_geometry():
    """K = J^T diag(k) J + sum T_e d2e_e with J the derivative of the exact spring
    elongations (rotation matrices, central differences) and T_e the static tensions by hand:
    an independent check of every lever arm and sign, the P-delta terms included."""
    car = Vehicle3D(P_BAR)
    K = independent_stiffness(P_BAR)
    # central differences of smooth elongations: truncation ~h^2 = 1e-12, rounding ~1e-16/h
    # = 1e-10 relative to the lever arms; 1e-8 of the largest entry leaves margin
    assert np.abs(car.K_suspension - K).max() < 1e-8 * np.abs(K).max()
    Kg = independent_geometric_stiffness(P_BAR)
    # second differences at h = 1e-4 rad: truncation ~h^2 = 1e-8 of the entries (~1e5 N.m),
    # rounding eps |f| / h^2 ~ 1e-16 * 1e4 / 1e-8 = 1e-4 N.m; 1e-6 of the largest entry
    assert np.abs(car.K_geometric - Kg).max() < 1e-6 * np.abs(Kg).max()
    assert np.array_equal(car.K, car.K_suspension + car.K_geometric)
    # the carbody's term is the textbook -m g h of a body on springs below its centre of gravity
    h_cs = P_BAR.carbody_cg_height - P_BAR.secondary_height
    assert car.K_geometric[dof(0, ROLL), dof(0, ROLL)] == pytest.approx(
        -P_BAR.carbody_mass * 9.81 * h_cs, rel=1e-12)


def test_matrices_symmetric_psd_and_zero_modes():
    car = Vehicle3D(P_BAR, speed=0.0)
    assert np.array_equal(car.K, car.K.T) and np.array_equal(car.C, car.C.T)
    # the suspension's elastic part: PSD with the free car's zero modes (the geometric part
    # makes the free car's rigid roll slightly unstable, as it is without rails)
    w = np.linalg.eigvalsh(car.K_suspension / np.sqrt(np.outer(car.m, car.m)))
    # exactly 11 zero modes (round-off ~1e-11 of omega^2 ~ 1e5): whole-car y, z, roll, pitch,
    # yaw; the pitch of each bogie; the spin of each wheelset
    assert np.sum(np.abs(w) < 1e-6) == 11 and w.min() > -1e-6
    Z0 = car.free_body_modes()
    assert np.linalg.matrix_rank(Z0) == 11
    assert np.abs(car.K_suspension @ Z0).max() < 1e-12 * np.abs(car.K).max()
    assert np.abs(car.C_suspension @ Z0).max() < 1e-12 * np.abs(car.C).max()
    # the gyroscopic matrix is skew and scales with the speed: I_wy V / r0 on roll-yaw
    fast = Vehicle3D(P, speed=80.0)
    Gy = fast.gyroscopic
    assert np.array_equal(Gy, -Gy.T)
    ws = WHEELSETS[2]
    assert Gy[dof(ws, ROLL), dof(ws, YAW)] == pytest.approx(P.wheelset_spin_inertia * 80 / P.wheel_radius)
    # no suspension element reaches a wheelset's spin (the axle boxes do not spin)
    assert np.all(car.K[:, [dof(w_, PITCH) for w_ in WHEELSETS]] == 0)
    # the geometric stiffness is roll on roll only (pitch left out: the vertical plane is 2D)
    Kg = car.K_geometric
    assert np.array_equal(Kg, np.diag(np.diag(Kg)))
    assert np.flatnonzero(np.diag(Kg)).tolist() == [dof(k, ROLL) for k in range(3)]


# ---------------------------------------------------------------------------------------------
# Eigenfrequencies against closed forms of decoupled subsystems
# ---------------------------------------------------------------------------------------------

def sway_pair(m, J, ky, kyphi, kphi):
    """The two eigenfrequencies [Hz] of [[ky, kyphi], [kyphi, kphi]] on diag(m, J) (closed form
    of the 2x2 determinant: lower sway, upper sway)."""
    a, b, c = m * J, -(ky * J + kphi * m), ky * kphi - kyphi ** 2
    r = np.sqrt(b * b - 4 * a * c)
    return hz(sorted([(-b - r) / (2 * a), (-b + r) / (2 * a)]))


def test_carbody_frequencies_on_its_secondary_suspension():
    """Bogies (and wheelsets) held: bounce, pitch, yaw and the two sway modes of the carbody
    from hand-written stiffnesses of the air springs, lateral springs and anti-roll bars."""
    p, car = P_BAR, Vehicle3D(P_BAR)
    rows = [dof(0, j) for j in range(5)]
    f = hz(scipy.linalg.eigh(car.K[np.ix_(rows, rows)], car.M[np.ix_(rows, rows)], eigvals_only=True))
    lc, ds, h = p.bogie_half_spacing, p.secondary_half_span, p.carbody_cg_height - p.secondary_height
    kx, ky, kz = p.secondary_stiffness_x, p.secondary_stiffness_y, p.secondary_stiffness_z
    bounce = hz(4 * kz / p.carbody_mass)
    pitch = hz(4 * kz * lc ** 2 / p.carbody_pitch_inertia)
    yaw = hz((4 * kx * ds ** 2 + 4 * ky * lc ** 2) / p.carbody_yaw_inertia)
    # roll: the springs' 4 kz ds^2 + 4 ky h^2 + bars, less the weight's m g h above them
    sway = sway_pair(p.carbody_mass, p.carbody_roll_inertia, 4 * ky, -4 * ky * h,
                     4 * ky * h ** 2 + 4 * kz * ds ** 2 + 2 * p.anti_roll_stiffness
                     - p.carbody_mass * 9.81 * h)
    expected = np.sort([bounce, pitch, yaw, *sway])
    # closed forms of exactly decoupled blocks: agreement to round-off (1e-9)
    np.testing.assert_allclose(f, expected, rtol=1e-9)
    # the bounce and pitch are the 2D car's (half masses on the same springs)
    car2 = CarModel(p.to_2d())
    f2 = hz(scipy.linalg.eigh(car2.K[:2, :2], car2.M[:2, :2], eigvals_only=True))
    np.testing.assert_allclose(sorted([bounce, pitch]), f2, rtol=1e-12)


def test_bogie_frequencies_between_carbody_and_wheelsets():
    """Carbody and wheelsets held: bounce, pitch, yaw and sway of a bogie frame."""
    p, car = P_BAR, Vehicle3D(P_BAR)
    rows = [dof(1, j) for j in range(5)]
    f = hz(scipy.linalg.eigh(car.K[np.ix_(rows, rows)], car.M[np.ix_(rows, rows)], eigvals_only=True))
    lt, dw, ds = p.axle_half_spacing, p.primary_half_span, p.secondary_half_span
    hs = p.bogie_cg_height - p.secondary_height   # < 0: the air springs sit above the CG
    hp = p.bogie_cg_height - p.primary_height
    kpx, kpy, kpz = p.primary_stiffness_x, p.primary_stiffness_y, p.primary_stiffness_z
    ksx, ksy, ksz = p.secondary_stiffness_x, p.secondary_stiffness_y, p.secondary_stiffness_z
    bounce = hz((2 * ksz + 4 * kpz) / p.bogie_mass)
    pitch = hz(4 * kpz * lt ** 2 / p.bogie_pitch_inertia)
    yaw = hz((4 * kpx * dw ** 2 + 4 * kpy * lt ** 2 + 2 * ksx * ds ** 2) / p.bogie_yaw_inertia)
    # P-delta: half the carbody's weight on the air springs -hs above the CG, the frame and
    # that load on the axle boxes hp below it
    g = 9.81
    sway = sway_pair(p.bogie_mass, p.bogie_roll_inertia, 2 * ksy + 4 * kpy, -2 * ksy * hs - 4 * kpy * hp,
                     2 * ksy * hs ** 2 + 4 * kpy * hp ** 2 + 2 * ksz * ds ** 2 + 4 * kpz * dw ** 2
                     + p.anti_roll_stiffness + g * p.carbody_mass / 2 * hs
                     - g * (p.carbody_mass / 2 + p.bogie_mass) * hp)
    np.testing.assert_allclose(f, np.sort([bounce, pitch, yaw, *sway]), rtol=1e-9)


@pytest.mark.slow
def test_car_on_held_wheelsets_frequencies_from_the_independent_stiffness():
    """The coupled 15-DOF body system (wheelsets held): eigenfrequencies of the model's K
    against those of the finite-rotation K of the first test, on the same masses."""
    car = Vehicle3D(P_BAR)
    K_ind = independent_stiffness(P_BAR) + independent_geometric_stiffness(P_BAR)
    b = slice(0, 15)
    f = hz(scipy.linalg.eigh(car.K[b, b], car.M[b, b], eigvals_only=True))
    f_ind = hz(scipy.linalg.eigh(K_ind[b, b], car.M[b, b], eigvals_only=True))
    # differentiation error 1e-8 of K gives ~1e-8 on omega^2
    np.testing.assert_allclose(f, f_ind, rtol=1e-7)
    # the lowest body modes are the carbody's: lower sway, yaw, bounce, upper sway, pitch
    assert 0.3 < f[0] < 1.5 and f[-1] > 10


# ---------------------------------------------------------------------------------------------
# The wheel-rail force mapping
# ---------------------------------------------------------------------------------------------

def test_generalised_forces_by_virtual_work():
    """Q . dX = sum F . du for every virtual motion dX, with du the motion of each contact
    point as a point of the rigid wheelset (du = du_c + dtheta x r, np.cross), and the matrix
    form G @ F equal to the vectorised mapping."""
    car = Vehicle3D(P)
    rng = np.random.default_rng(7)
    F = rng.normal(size=(4, 2, 3)) * 1e4
    off = car.nominal_contact_offsets() + rng.normal(size=(4, 2, 2)) * 0.01
    Mo = rng.normal(size=(4, 2, 3)) * 1e2
    Q = car.contact_generalised_forces(F, off, Mo)
    for _ in range(5):
        dX = rng.normal(size=35) * 1e-3
        work = 0.0
        for i, ws in enumerate(WHEELSETS):
            y, z, roll, yaw, pitch = dX[5 * ws: 5 * ws + 5]
            theta = np.array([roll, pitch, yaw])
            for s in (LEFT, RIGHT):
                r = np.array([0.0, off[i, s, 0], off[i, s, 1]])
                du = np.array([0.0, y, z]) + np.cross(theta, r)
                work += F[i, s] @ du + Mo[i, s] @ theta
        assert Q @ dX == pytest.approx(work, rel=1e-12)
    G = car.contact_load_matrix(off)
    np.testing.assert_allclose(G @ F.ravel(), car.contact_generalised_forces(F, off), rtol=1e-13,
                               atol=1e-9)
    # only wheelset rows receive contact forces
    assert np.all(Q[:15] == 0)


def test_generalised_force_signs():
    """Physical signs: the rail pushing the right wheel up rolls the wheelset right side up;
    a forward force on the right wheel yaws it left; a forward force at the contact (below the
    axle) spins it nose-up (slower than rolling)."""
    car = Vehicle3D(P)
    F = np.zeros((4, 2, 3))
    F[0, RIGHT, 2] = -1e4
    Q = car.contact_generalised_forces(F)
    assert Q[dof(3, Z)] == -1e4 and Q[dof(3, ROLL)] == pytest.approx(-1e4 * P.contact_half_span)
    F[:] = 0
    F[1, RIGHT, 0] = 1e3
    Q = car.contact_generalised_forces(F)
    assert Q[dof(4, YAW)] < 0 and Q[dof(4, PITCH)] == pytest.approx(1e3 * P.wheel_radius)


# ---------------------------------------------------------------------------------------------
# Static analysis
# ---------------------------------------------------------------------------------------------

def static_residual(car, X, F):
    """Equilibrium of every DOF at rest: gravity + contact - K X."""
    return car.gravity_load() + car.contact_generalised_forces(F) - car.K @ X


def test_static_loads_level_supports():
    car = Vehicle3D(P)
    X = car.static_state()
    F = car.static_contact_forces(X)
    Qw = -F[:, :, 2]
    p = P
    each = car.gravity * (p.carbody_mass / 8 + p.bogie_mass / 4 + p.wheelset_mass / 2)
    # the car is symmetric: every wheel carries an eighth of the carbody, a quarter of a bogie
    # and half a wheelset (to round-off)
    np.testing.assert_allclose(Qw, each, rtol=1e-12)
    assert Qw.sum() == pytest.approx(car.weight(), rel=1e-13)
    np.testing.assert_array_equal(Qw[:, LEFT], Qw[:, RIGHT])   # even per side, exactly
    assert np.abs(F[:, :, :2]).max() < 1e-9                    # no lateral or longitudinal reaction
    assert np.abs(static_residual(car, X, F)).max() < 1e-9 * car.weight()
    # and per wheel the 2D car's static load
    np.testing.assert_allclose(Qw[:, LEFT], CarModel(p.to_2d()).static_wheel_loads(), rtol=1e-12)


def test_static_loads_twisted_supports():
    """One wheel 5 mm lower (a twist): the loads still sum to the weight, the car is in
    equilibrium on every DOF, and the diagonal wheels unload/load (indeterminate in roll)."""
    car = Vehicle3D(P_BAR)
    zs = np.zeros((4, 2))
    zs[0, LEFT] = 5e-3
    X = car.static_state(zs)
    F = car.static_contact_forces(X)
    Qw = -F[:, :, 2]
    assert Qw.sum() == pytest.approx(car.weight(), rel=1e-12)
    assert np.abs(static_residual(car, X, F)).max() < 1e-9 * car.weight()
    level = car.static_wheel_loads()
    assert Qw[0, LEFT] < level[0, LEFT] and Qw[0, RIGHT] > level[0, RIGHT]
    # wheelset 1 rests on its supports: z = mean, roll = (right - left) / (2 e0)
    assert X[dof(3, Z)] == pytest.approx(2.5e-3) and X[dof(3, ROLL)] == pytest.approx(-5e-3 / (2 * P.contact_half_span))
    # a uniform vertical shift of all supports moves the car rigidly: same loads
    np.testing.assert_allclose(car.static_wheel_loads(zs + 1e-3), Qw, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# Reduction to the 2D car
# ---------------------------------------------------------------------------------------------

VERTICAL_3D = [dof(0, Z), dof(0, PITCH), dof(1, Z), dof(1, PITCH), dof(2, Z), dof(2, PITCH),
               dof(3, Z), dof(4, Z), dof(5, Z), dof(6, Z)]   # in the 2D DOF order
LATERAL_3D = [dof(k, j) for k in range(7) for j in (Y, ROLL, YAW)] + [dof(w, PITCH) for w in WHEELSETS]


def test_reduction_to_the_2d_car():
    """Symmetric car, the same vertical support motion under both wheels of each wheelset:
    the vertical motion equals the 2D half car's to round-off, the lateral motion is zero.
    Both cars run on linear contact springs to a moving support z_r(t) (a dip rolling along),
    with the contact force of each wheel at t_n, as the master does; the 3D car at 300 km/h so
    that the wheelsets' gyroscopic coupling is active."""
    speed, k_c, dt, n = 300 / 3.6, 1.5e9, 1e-4, 3000
    car2 = CarModel(P.to_2d())
    car3 = Vehicle3D(P, speed=speed)
    x0 = 3.0 + car3.wheel_offsets       # wheel positions at t = 0 [m]

    def support(t):
        x = x0 + speed * t
        return 2e-3 * np.exp(-((x - 8.0) / 1.5) ** 2)   # a 2 mm dip

    X2 = car2.static_state(support(0) + car2.static_wheel_loads() / k_c)
    X3 = car3.static_state(np.repeat((support(0) + car2.static_wheel_loads() / k_c)[:, None], 2, 1))
    np.testing.assert_allclose(X3[VERTICAL_3D], X2, rtol=1e-12, atol=1e-15)
    i2 = ZhaiIntegrator(car2, dt, X0=X2, contact_stiffness=k_c)
    i3 = ZhaiIntegrator(car3, dt, X0=X3, contact_stiffness=k_c)
    G = car3.contact_load_matrix()
    zc = G[:, 2::3]      # the vertical motion of each contact point (wheelset, side) per DOF
    worst_v, worst_l, scale = 0.0, 0.0, np.abs(X2).max()
    for j in range(n):
        zr = support(j * dt)
        F2 = k_c * (i2.X[6:] - zr)                       # compression positive, per wheel
        F3 = np.zeros((4, 2, 3))
        F3[:, :, 2] = -k_c * ((zc.T @ i3.X).reshape(4, 2) - zr[:, None])
        i2.step(F2)
        i3.step_generalised(car3.contact_generalised_forces(F3))
        worst_v = max(worst_v, np.abs(i3.X[VERTICAL_3D] - i2.X).max())
        worst_l = max(worst_l, np.abs(i3.X[LATERAL_3D]).max(), np.abs(i3.V[LATERAL_3D]).max())
    assert np.abs(i2.X - X2).max() > 1e-4          # the dip really moved the car
    # round-off: the 35- and 10-DOF mat-vecs sum in different orders (~1e-16 relative per step)
    assert worst_v < 1e-12 * scale
    # left and right contributions cancel exactly in floating point: lateral motion stays 0
    assert worst_l == 0.0
    # the carbody's vertical accelerations above the pivots are the 2D car's a_c -/+ l_c alpha
    a3 = car3.carbody_accelerations(i3.free_accelerations())
    a2 = i2.body_accelerations()
    lc = P.bogie_half_spacing
    assert a3["vertical_front"] == pytest.approx(a2[0] - lc * a2[1], rel=1e-9, abs=1e-12)
    assert a3["vertical_rear"] == pytest.approx(a2[0] + lc * a2[1], rel=1e-9, abs=1e-12)
    assert a3["lateral_centre"] == 0.0


# ---------------------------------------------------------------------------------------------
# Parameter set and bad input
# ---------------------------------------------------------------------------------------------

def test_parameter_set_sources_and_vertical_plane():
    for name, p in PARAMETER_SETS_3D.items():
        src = SOURCES_3D[name]
        assert set(src) == set(FIELD_NAMES_3D)            # every value has its source line
        for text in src.values():
            assert text.startswith("not published") or any(r in text for r in REFERENCES) \
                or text.startswith("primary forces")
        assert p.to_2d() == PARAMETER_SETS[name]          # the vertical plane is the 2D set


def test_bad_parameters_all_reported():
    bad = P.with_changes(carbody_mass=-1.0, primary_stiffness_y=float("nan"),
                         yaw_damper_damping=-5.0)
    with pytest.raises(ParameterError) as e:
        Vehicle3D(bad, speed=-1.0)
    msg = str(e.value)
    assert msg.startswith("4 problems")
    for key in ("carbody_mass = -1.0", "primary_stiffness_y = nan", "yaw_damper_damping = -5.0",
                "speed = -1.0"):
        assert key in msg
    assert [p[0] for p in e.value.problems] == ["carbody_mass", "primary_stiffness_y",
                                                 "yaw_damper_damping", "speed"]
    with pytest.raises(ParameterError, match="axle_half_spacing = 9.0: must be < bogie_half_spacing"):
        Vehicle3D(P.with_changes(axle_half_spacing=9.0))
    car = Vehicle3D(P)
    with pytest.raises(ParameterError, match=r"forces = \(4, 2\)"):
        car.contact_generalised_forces(np.zeros((4, 2)))
    with pytest.raises(ParameterError, match="z_support"):
        car.static_state(np.zeros(4))
    with pytest.raises(ParameterError, match="Q"):
        ZhaiIntegrator(LinearOscillator(1.0, 1.0), 1e-3).step_generalised(np.zeros(10))


def test_outputs():
    car = Vehicle3D(P)
    rng = np.random.default_rng(1)
    X, V = rng.normal(size=35), rng.normal(size=35)
    out = car.wheelset_motion(X, V)
    for j, name in enumerate(("y", "z", "roll", "yaw", "pitch")):
        assert np.array_equal(out[name], X[[dof(w, j) for w in WHEELSETS]])
    assert np.array_equal(out["pitch_rate"], V[[dof(w, PITCH) for w in WHEELSETS]])
    assert np.array_equal(out["yaw_rate"], V[[dof(w, YAW) for w in WHEELSETS]])
    A = np.zeros(35)
    A[dof(0, YAW)] = 0.1   # pure carbody yaw: the front moves right, the rear left
    a = car.carbody_accelerations(A)
    lc = P.bogie_half_spacing
    assert a["lateral_front"] == pytest.approx(0.1 * lc) and a["lateral_rear"] == pytest.approx(-0.1 * lc)
    assert a["lateral_centre"] == 0 and a["vertical_front"] == 0
    assert len(BODIES) * 5 == 35 and car.dof_names[dof(3, PITCH)] == "wheelset1.pitch"
