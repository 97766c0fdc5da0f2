"""Vehicle kernels against closed forms."""
import numpy as np
import pytest

from vbi_kernels.common.errors import ParameterError
from vbi_kernels.common.steppers import Stepper
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.model import Fleet, Vehicle, contact_force, free_flight_exact, step_contact, step_free

VEH = Vehicle(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0)
G = 9.81


def fly(stepper, n, t_end, y0):
    fleet = Fleet.of([VEH])
    Y, Yd = np.array([[y0[0], y0[2]]]), np.array([[y0[1], y0[3]]])
    Ydd = step_free(stepper.consistent, 0.0, fleet, Y, Yd, np.zeros_like(Y), np.zeros(1), G)[2]
    out = [Y[0].copy()]
    for _ in range(n):
        Y, Yd, Ydd = step_free(stepper, t_end / n, fleet, Y, Yd, Ydd, np.zeros(1), G)
        out.append(Y[0].copy())
    return np.array(out)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_free_flight_matches_analytic_solution_under_gravity(stepper):
    y0 = (0.001, 0.2, -0.002, 0.05)          # y1, y1', y2, y2' at separation
    t_end, counts = 0.3, np.array([100, 200, 400, 800])
    t = np.linspace(0, t_end, counts[0] + 1)
    y1, y2 = free_flight_exact(VEH, t, *y0, g=G)
    exact = np.stack([y1, y2], -1)
    err = [np.max(np.abs(fly(stepper, n, t_end, y0)[:: n // counts[0]] - exact)) for n in counts]
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.9 < order < 2.1
    assert err[-1] < 1e-4 * np.max(np.abs(exact))


def test_analytic_free_flight_is_consistent():
    """The closed form itself: centre of mass falls at g, equations of motion hold."""
    t = np.linspace(0, 0.5, 2001)
    y1, y2 = free_flight_exact(VEH, t, 0.0, 0.1, 0.0, 0.0, g=G)
    dt = t[1] - t[0]
    acc = lambda y: (y[2:] - 2 * y[1:-1] + y[:-2]) / dt**2      # noqa: E731
    vel = lambda y: (y[2:] - y[:-2]) / (2 * dt)                 # noqa: E731
    ycm = (VEH.M1 * y1 + VEH.M2 * y2) / (VEH.M1 + VEH.M2)
    np.testing.assert_allclose(acc(ycm), -G, rtol=1e-4)
    body = VEH.M2 * acc(y2) + VEH.c * (vel(y2) - vel(y1)) + VEH.k * (y2 - y1)[1:-1]
    assert np.max(np.abs(body)) < 1e-3 * VEH.M2 * G
    # at separation (p_c = 0 in contact with the wheel at rest on a still deck) nothing jumps:
    # free-flight accelerations from equilibrium are zero for the body and -(M1+M2) g / M1 + ... = 0 only with preload
    a1 = (VEH.k * (0.0 - 0.0) - (VEH.M1 + VEH.M2) * G) / VEH.M1
    assert contact_force(VEH.M1, VEH.M2, a1, 0.0, G) == pytest.approx(0.0, abs=1e-9)


# --- the body over a wheel riding a prescribed surface (eq. 34 with y1 = u), and eq. (1) ---

SURFACE = ((0.01, 9.0, 0.0), (0.004, 23.0, 0.3))   # u = sum a sin(w t + p): amplitude, rad/s, phase


def surface(t):
    """Prescribed deck surface under the wheel: u, u', u''."""
    t = np.asarray(t, dtype=float)
    u = sum(a * np.sin(w * t + p) for a, w, p in SURFACE)
    ud = sum(a * w * np.cos(w * t + p) for a, w, p in SURFACE)
    udd = sum(-a * w * w * np.sin(w * t + p) for a, w, p in SURFACE)
    return u, ud, udd


RIDE_T, RIDE_Y0 = 1.0, (0.002, -0.01)   # s; y2, y2' at t = 0


@pytest.fixture(scope="module")
def ride_reference():
    """solve_ivp on M2 y2'' + c (y2' - u') + k (y2 - u) = 0 written here, at t = 0, 0.01, ..., 1,
    with y2'' from the same equation."""
    from scipy.integrate import solve_ivp

    def rhs(t, z):
        u, ud, _ = surface(t)
        return [z[1], -(VEH.c * (z[1] - ud) + VEH.k * (z[0] - u)) / VEH.M2]

    t = np.linspace(0.0, RIDE_T, 101)
    sol = solve_ivp(rhs, (0.0, RIDE_T), RIDE_Y0, t_eval=t, rtol=1e-12, atol=1e-15, method="DOP853")
    u, ud, _ = surface(t)
    y2dd = -(VEH.c * (sol.y[1] - ud) + VEH.k * (sol.y[0] - u)) / VEH.M2
    return t, np.stack([sol.y[0], sol.y[1], y2dd], -1)


def ride(stepper, n):
    """y2, y2', y2'' at t = 0, h, ..., RIDE_T from step_contact with n steps; the surface at the
    collocation time extrapolated from the step's ends as the coupled solver does."""
    fleet, h = Fleet.of([VEH]), RIDE_T / n
    y, yd = np.array([RIDE_Y0[0]]), np.array([RIDE_Y0[1]])
    u, ud, _ = surface(0.0)
    ydd = step_contact(stepper.consistent, 0.0, fleet, y, yd, np.zeros(1), np.array([u]), np.array([ud]))[2]
    out = [(y[0], yd[0], ydd[0])]
    for i in range(n):
        (u0, ud0, _), (u1, ud1, _) = surface(i * h), surface((i + 1) * h)
        y, yd, ydd = step_contact(stepper, h, fleet, y, yd, ydd, np.array([stepper.at_collocation(u0, u1)]),
                                  np.array([stepper.at_collocation(ud0, ud1)]))
        out.append((y[0], yd[0], ydd[0]))
    return np.array(out)


RIDE_TOL = {"wilson": 3e-4, "newmark": 1.5e-4}


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_step_contact_matches_solve_ivp_at_order_two(stepper, ride_reference):
    """step_contact over a two-harmonic surface (9 and 23 rad/s; body 12 rad/s, zeta 0.125)
    against solve_ivp: y2, y2' and y2'' converge at order 2 (fitted 1.99-2.00 over 100-800
    steps).  At 800 steps the errors are, of each quantity's peak, 1.2e-4, 1.5e-4, 1.4e-4
    (Wilson) and 5.1e-5, 6.5e-5, 6.3e-5 (Newmark); tolerances 3e-4 and 1.5e-4."""
    t, exact = ride_reference
    counts = np.array([100, 200, 400, 800])
    scale = np.max(np.abs(exact), axis=0)
    err = np.array([np.max(np.abs(ride(stepper, n)[:: n // 100] - exact), axis=0) / scale for n in counts])
    for j in range(3):
        order = np.polyfit(np.log(1.0 / counts), np.log(err[:, j]), 1)[0]
        assert 1.95 < order < 2.05, (j, order, err[:, j])
    assert np.all(err[-1] < RIDE_TOL[stepper.name]), err[-1]


def test_contact_force_is_the_wheel_force_balance(ride_reference):
    """Eq. (1) against the wheel's own balance written here: the deck pushes the wheel up
    with p_c = M1 u'' + (M1+M2) g - [c (y2' - u') + k (y2 - u)] (gravity on both masses in
    equilibrium co-ordinates, minus the suspension's pull), on the solve_ivp ride:
    round-off (achieved 2e-16 of p_c, tolerance 1e-12); and p_c from the Newmark steps
    (800) converge to it: 6.3e-5 of its dynamic part, which is 23 % of the weight
    (tolerance 1.5e-4)."""
    t, exact = ride_reference
    y2, y2d, y2dd = exact.T
    u, ud, udd = surface(t)
    balance = VEH.M1 * udd + (VEH.M1 + VEH.M2) * G - (VEH.c * (y2d - ud) + VEH.k * (y2 - u))
    pc = contact_force(VEH.M1, VEH.M2, udd, y2dd, G)
    np.testing.assert_allclose(pc, balance, rtol=1e-12)
    dynamic = np.max(np.abs(balance - (VEH.M1 + VEH.M2) * G))
    assert dynamic > 0.05 * (VEH.M1 + VEH.M2) * G     # the inertia terms matter here
    stepped = contact_force(VEH.M1, VEH.M2, udd, ride(Stepper.newmark(), 800)[::8, 2], G)
    assert np.max(np.abs(stepped - balance)) < 1.5e-4 * dynamic


WEIGHT = (VEH.M1 + VEH.M2) * G   # N


def wheel_force(t):
    """A prescribed upward deck force on the wheel (an impact-phase pulse, N): 0.3 to 1.1 of
    the axle load, so the wheel and body move even from rest."""
    return WEIGHT * (0.7 + 0.4 * np.sin(17.0 * np.asarray(t, dtype=float) + 0.2))


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_step_free_under_a_wheel_force_matches_solve_ivp(stepper):
    """step_free with a wheel force P(t) (the impact phase, eq. 59) against solve_ivp on
    M1 y1'' - c (y2' - y1') - k (y2 - y1) = -(M1+M2) g + P,  M2 y2'' + c (y2' - y1') + k (y2 - y1) = 0
    written here; P at the collocation time extrapolated from the step's ends as the solver
    does.  Order 2 (fitted 2.00-2.01 over 100-800 steps); at 800 steps the errors of y1, y2
    are 1.5e-5, 6.8e-6 (Wilson) and 7.5e-6, 4.8e-6 (Newmark) of their peaks; tolerance
    4e-5 and 2e-5."""
    from scipy.integrate import solve_ivp

    y0, t_end = (0.001, 0.2, -0.002, 0.05), 0.5

    def rhs(t, z):
        y1, y1d, y2, y2d = z
        pull = VEH.c * (y2d - y1d) + VEH.k * (y2 - y1)
        return [y1d, (pull - WEIGHT + wheel_force(t)) / VEH.M1, y2d, -pull / VEH.M2]

    t = np.linspace(0.0, t_end, 101)
    sol = solve_ivp(rhs, (0.0, t_end), y0, t_eval=t, rtol=1e-12, atol=1e-15, method="DOP853")
    exact = np.stack([sol.y[0], sol.y[2]], -1)
    fleet = Fleet.of([VEH])

    def fly_forced(n):
        h = t_end / n
        Y, Yd = np.array([[y0[0], y0[2]]]), np.array([[y0[1], y0[3]]])
        Ydd = step_free(stepper.consistent, 0.0, fleet, Y, Yd, np.zeros_like(Y), wheel_force([0.0]), G)[2]
        out = [Y[0].copy()]
        for i in range(n):
            P_tau = stepper.at_collocation(wheel_force([i * h]), wheel_force([(i + 1) * h]))
            Y, Yd, Ydd = step_free(stepper, h, fleet, Y, Yd, Ydd, P_tau, G)
            out.append(Y[0].copy())
        return np.array(out)

    counts = np.array([100, 200, 400, 800])
    scale = np.max(np.abs(exact), axis=0)
    err = np.array([np.max(np.abs(fly_forced(n)[:: n // 100] - exact), axis=0) / scale for n in counts])
    for j in range(2):
        order = np.polyfit(np.log(1.0 / counts), np.log(err[:, j]), 1)[0]
        assert 1.95 < order < 2.05, (j, order, err[:, j])
    assert np.all(err[-1] < {"wilson": 4e-5, "newmark": 2e-5}[stepper.name]), err[-1]


def test_contact_force_static_and_dynamic():
    assert contact_force(2.0, 3.0, 0.0, 0.0, 10.0) == 50.0
    assert contact_force(2.0, 3.0, 1.0, -2.0, 10.0) == 50.0 + 2.0 - 6.0


def test_from_ratios_gives_the_paper_parameters():
    v = Vehicle.from_ratios(1.25e5, 0.25, 12.0, 0.125)
    assert v.M1 / v.M2 == pytest.approx(0.25)
    assert v.M1 + v.M2 == pytest.approx(1.25e5)
    assert np.sqrt(v.k / v.M2) == pytest.approx(12.0)
    assert v.c / (2 * v.M2 * 12.0) == pytest.approx(0.125)


@pytest.mark.parametrize("field, kwargs", [("M1", dict(M1=-1.0)), ("M2", dict(M2=0.0)), ("k", dict(k=float("nan"))),
                                           ("c", dict(c=-1.0)), ("offset", dict(offset=-2.0))])
def test_bad_vehicle_named(field, kwargs):
    args = dict(M1=1.0, M2=1.0, k=1.0, c=0.0, offset=0.0) | kwargs
    with pytest.raises(ParameterError) as exc:
        Vehicle(**args)
    assert exc.value.field == field


def test_speed_law():
    law = SpeedLaw(10.0, a=2.0)
    t = law.time_at(25.0, offset=5.0)
    assert law.position(t, 5.0) == pytest.approx(25.0)
    assert law.speed(t) == pytest.approx(10.0 + 2.0 * t)
    with pytest.raises(ParameterError) as exc:
        SpeedLaw(10.0, a=-1.0).time_at(60.0)
    assert exc.value.field == "a"
    with pytest.raises(ParameterError):
        SpeedLaw(0.0)
