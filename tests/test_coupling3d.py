"""The 3D coupling scheme (src/cosim/coupling3d.py) on in-process fake slaves (tests/fakes3d.py)."""
import numpy as np
import pytest

from cosim.contact import HertzContact
from cosim.contact3d import ContactRangeError, WheelRailContact
from cosim.coupling import Exact, Interaction
from cosim.coupling3d import Interaction3D, make_scheme3d
from cosim.execution import run_loop
from cosim.execution3d import check_state3d, initialize3d
from cosim.wheelrail.geometry import WheelRailPair, contact_table
from cosim.wheelrail.profiles import arc_rail, conical_wheel
from fakes3d import Fake2D, FakeSystem3D, FakeTrack3D, FakeVehicle3D

V = 50.0


@pytest.fixture(scope="module")
def table():
    pair = WheelRailPair(conical_wheel(0.025), arc_rail(0.3), r0=0.46, flange_back_spacing=1.36,
                         gauge=1.5, gauge_depth=None, cant=0.0)
    return contact_table(pair, y_max=0.006, step=1e-4)


def harmonic(a_left, a_right, lateral, L=4.0, L_lat=6.0):
    """(1 − cos) waves from the start (value and slope 0 there): vertical per rail, lateral both."""
    def irr(x, s):
        s = np.asarray(s)[:, None] * np.ones(2)
        w = 0.5 * (1 - np.cos(2 * np.pi * s / L))
        eta = w * np.array([a_left, a_right])
        lat = lateral * 0.5 * (1 - np.cos(2 * np.pi * s / L_lat))
        return eta, lat
    return irr


class Collect:
    """Records Q, Y per wheel and the wheelsets' lateral motions at every point."""

    def __init__(self):
        self.t, self.Q, self.Y, self.lateral = [], [], [], []

    def observe(self, n, t, ex, iterations=1):
        self.t.append(t)
        self.Q.append(ex.forces.Q.copy())
        self.Y.append(ex.forces.Y.copy())
        self.lateral.append(np.abs([ex.ws.y, ex.ws.roll, ex.ws.yaw]).max())


def run3d(table, dt, T, irr, scheme="exact", track=None, mu=0.3, **opts):
    track = track or FakeTrack3D(2)
    system = FakeSystem3D(FakeVehicle3D(2, V=V), track, dt)
    law = WheelRailContact(table, V, mu)
    io = Interaction3D(system, law, irr, V, np.zeros(2))
    now = initialize3d(io, static=True)
    rec = Collect()
    run_loop(io, make_scheme3d(scheme, **opts), now, dt, int(round(T / dt)), [rec],
             _limits(), check=check_state3d)
    return rec


def _limits():
    from cosim.execution import Limits

    return Limits(2e6, 0.05)


@pytest.mark.slow
def test_wheel_forces_converge_at_second_order_under_dt_halving(table):
    irr = harmonic(0.4e-3, 0.2e-3, 1.0e-3)
    T = 0.04
    dts = (1e-4, 5e-5, 2.5e-5, 1.25e-5)
    runs = [run3d(table, dt, T, irr) for dt in dts]
    sample = [np.s_[:: int(round(dts[0] / dt))] for dt in dts]  # the coarsest run's times
    rates = {}
    for name in ("Q", "Y"):
        u = [np.asarray(getattr(r, name))[k] for r, k in zip(runs, sample)]
        diffs = [np.abs(u[i] - u[i + 1]).max() for i in range(3)]
        rates[name] = [np.log2(diffs[i] / diffs[i + 1]) for i in range(2)]
    # differences of successive halvings shrink by 4 at order 2 (vehicle: Zhai, track:
    # Newmark, contact solved at t_n+1); the finer pair is in the asymptotic range
    for name, (coarse, fine) in rates.items():
        assert 1.8 < fine < 2.3, rates
        assert coarse > 1.5, rates
    ref = runs[-1]
    # the forces are dynamic (the irregularity loads the wheels by kN, laterally too)
    Q = np.asarray(ref.Q)
    assert np.ptp(Q) > 3e3 and np.ptp(np.asarray(ref.Y)) > 500


def test_reduction_to_2d_with_the_same_vertical_irregularity_on_both_rails(table):
    dt, T = 1e-4, 0.06
    irr = harmonic(0.5e-3, 0.5e-3, 0.0)
    # no vertical–lateral coupling in the track: its vertical part is then the 2D rail
    r3 = run3d(table, dt, T, irr, track=FakeTrack3D(2, k_zy=0.0))
    # the 2D model: the same vertical dynamics per wheel, Hertz with the 3D point's constant
    law = WheelRailContact(table, V, 0.3)
    vehicle, track = FakeVehicle3D(2, V=V), FakeTrack3D(2, k_zy=0.0)
    sys2 = Fake2D(vehicle, track, dt)
    P = vehicle.P
    contact = HertzContact(law.equivalent_G(P))
    io = Interaction(sys2, contact, lambda x, s: irr(x, s)[0][:, 0], np.zeros(2))
    io.x0 = vehicle.x(0.0)
    F0 = np.full(2, P)
    sys2.set_rail_loads(io.x0, F0)
    track.static()
    z_r, v_r = sys2.rail()
    sys2.z = z_r + contact.compression(F0)
    sys2.zref = sys2.z.copy()
    x, z_w, v_w = sys2.wheels()
    now = io.exchange(x, z_w, v_w, z_r, v_r)
    scheme = Exact(tolerance=1e-12, force_scale=P)
    F2 = [now.F]
    for n in range(int(round(T / dt))):
        now = scheme.advance(io, n, n * dt, dt, now)
        F2.append(now.F)
    F2 = np.asarray(F2)
    Q3 = np.asarray(r3.Q)
    assert np.ptp(F2) > 0.05 * P  # a real dynamic load
    # every wheel force within 0.5 % (the contact angle's cos^{5/2}, the spin creep force's
    # vertical part and the rails' symmetric spreading under N sin δ make the difference)
    for side in range(2):
        rel = np.abs(Q3[:, :, side] / F2 - 1)
        assert rel.max() < 5e-3, (rel.max(), rel.argmax(), Q3[::50, 0, side], F2[::50, 0])
    # left and right equal, no lateral motion of the wheelsets beyond round-off
    assert np.abs(Q3[:, :, 0] - Q3[:, :, 1]).max() < 1e-9 * P
    assert max(r3.lateral) < 1e-12


def test_iterative_fallback_matches_the_exact_scheme(table):
    irr = harmonic(0.4e-3, 0.2e-3, 1.0e-3)
    dt, T = 1e-4, 0.02
    exact = run3d(table, dt, T, irr)
    it = run3d(table, dt, T, irr, scheme="iterative", track=FakeTrack3D(2, exact=False),
               tolerance=1e-7, force_scale=7e4)
    # converged to 1e-7 x the static load (7 mN) per step; the difference stays below 1 N
    assert np.abs(np.asarray(it.Q) - np.asarray(exact.Q)).max() < 1.0
    assert np.abs(np.asarray(it.Y) - np.asarray(exact.Y)).max() < 1.0


def test_flange_climb_beyond_the_table_stops_with_time_wheel_and_quantity(table):
    irr = harmonic(0.0, 0.0, 0.05, L_lat=3.0)  # a 50 mm lateral kink: the wheels run off
    with pytest.raises(ContactRangeError, match=r"wheelset\[\d\], (left|right) wheel: lateral "
                       r"shift on the rail = .* mm is outside the contact table.*t = "):
        run3d(table, 1e-4, 0.1, irr)


def test_exact_scheme_needs_the_prediction_outputs(table):
    with pytest.raises(Exception, match="prediction outputs"):
        run3d(table, 1e-4, 1e-3, harmonic(0, 0, 0), track=FakeTrack3D(2, exact=False))
