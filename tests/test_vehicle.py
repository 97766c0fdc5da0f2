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


# --- the phase steps (vbi_kernels.vehicle.phases): what the vehicle FMU and master.monolithic step ---

from vbi_kernels.vehicle.phases import (COMPLIANT, CONTACT, FLIGHT, IMPACT, Inputs, WheelState,  # noqa: E402
                                        communication_step, contact_step, impulse, initial_state, phase_step,
                                        wheel_outputs)
from vbi_kernels.vehicle.tyre import Tyre  # noqa: E402

FLEET1 = Fleet.of([VEH])
TYRE = Tyre("hertz", 3e10, 1e5, 1.5)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_flight_in_substeps_matches_the_closed_form_at_order_two(stepper):
    """FLIGHT over one communication step of 0.3 s in n substeps, from the equilibrium state a
    flight starts in (initial_state), against free_flight_exact: order 2 (fitted over
    n = 50 .. 400), p_c exactly 0, the gap y1 - u."""
    y1d0, T = 0.2, 0.3
    start = Inputs(0.0, y1d0, 0.0)
    s0 = initial_state(stepper, FLEET1, FLIGHT, start, g=G)
    pull = -VEH.c * y1d0                       # the damper, stretched at y1' = 0.2 m/s
    assert s0.floats() == pytest.approx(dict(y1=0.0, y1d=y1d0, y1dd=(pull - WEIGHT) / VEH.M1, y2=0.0, y2d=0.0,
                                             y2dd=-pull / VEH.M2, p_c=0.0), rel=1e-12, abs=1e-12)
    exact = np.array(free_flight_exact(VEH, T, 0.0, y1d0, 0.0, 0.0, g=G))
    counts, err = np.array([50, 100, 200, 400]), []
    for n in counts:
        end = communication_step(stepper, T, FLEET1, FLIGHT, s0, start, Inputs(-1.0, 0.0, 0.0), n, g=G)
        out = wheel_outputs(FLIGHT, end, -1.0)
        assert out["p_c"] == 0.0 and out["in_contact"] == 0 and out["gap"] == out["y1"] + 1.0
        err.append(np.max(np.abs([out["y1"], out["y2"]] - exact)))
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.9 < order < 2.1, err
    assert err[-1] < 1e-4 * np.max(np.abs(exact))


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_impact_force_ramps_linearly_over_the_step(stepper):
    """IMPACT over one communication step of T = 0.05 .. 0.2 s in n substeps, P ramped from
    0.3 W to 1.1 W and starting from p_c = 0.3 W, against solve_ivp on eqs. 51/59 with that
    P(t) written here: order 2 (fitted 2.02 Wilson, 2.00 Newmark over n = 25 .. 200; at 200
    the largest error is 6.1e-5, 2.7e-5 of the motion).  With Wilson, a force held at its end
    value over each substep would be order 1 (4.9e-3 at 200)."""
    from scipy.integrate import solve_ivp

    P0, P1 = 0.3 * WEIGHT, 1.1 * WEIGHT
    s0 = initial_state(stepper, FLEET1, IMPACT, Inputs(0.0, 0.0, 0.0, P0), g=G)
    assert s0.floats()["p_c"] == P0
    assert s0.floats()["y1dd"] == pytest.approx((P0 - WEIGHT) / VEH.M1, rel=1e-12)
    exact = {}
    for T in (0.05, 0.1, 0.15, 0.2):
        def rhs(t, z, T=T):
            y1, y1d, y2, y2d = z
            pull = VEH.c * (y2d - y1d) + VEH.k * (y2 - y1)
            return [y1d, (pull - WEIGHT + P0 + (P1 - P0) * t / T) / VEH.M1, y2d, -pull / VEH.M2]

        sol = solve_ivp(rhs, (0.0, T), [0.0, 0.0, 0.0, 0.0], rtol=1e-12, atol=1e-15, method="DOP853")
        exact[T] = sol.y[[0, 2], -1]
    counts, err = np.array([25, 50, 100, 200]), []
    for n in counts:
        worst = 0.0
        for T, ref in exact.items():
            end = communication_step(stepper, T, FLEET1, IMPACT, s0, Inputs(0.0, 0.0, 0.0, P0),
                                     Inputs(0.0, 0.0, 0.0, P1), n, g=G).floats()
            assert end["p_c"] == P1
            worst = max(worst, np.max(np.abs([end["y1"], end["y2"]] - ref)) / np.max(np.abs(ref)))
        err.append(worst)
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.9 < order < 2.1, err
    assert err[-1] < 1e-4, err


def test_contact_step_force_is_eq_1_and_the_body_balance():
    """CONTACT (Newmark: eq. 34 holds at the step's end): re-attached from a flight state, the
    wheel ends on the surface, p_c is eq. 1 written here and equals the wheel's balance
    M1 u'' + (M1+M2) g - [c (y2' - u') + k (y2 - u)]; in batch columns (N, K) as one column
    each."""
    st = Stepper.newmark()
    flying = WheelState.one(2e-3, -0.1, -WEIGHT / VEH.M1, 1e-3, 0.05, 0.4, 0.0)
    u1, ud1, udd1 = 1.5e-3, 0.03, -2.0
    end = contact_step(st, 2e-3, FLEET1, flying, u1, ud1, udd1, G).floats()
    assert (end["y1"], end["y1d"], end["y1dd"]) == (u1, ud1, udd1)
    assert end["p_c"] == pytest.approx(WEIGHT + VEH.M1 * udd1 + VEH.M2 * end["y2dd"], rel=1e-14)
    balance = VEH.M1 * udd1 + WEIGHT - (VEH.c * (end["y2d"] - ud1) + VEH.k * (end["y2"] - u1))
    assert end["p_c"] == pytest.approx(balance, rel=1e-12)
    assert abs(end["p_c"] - WEIGHT) > 0.01 * WEIGHT          # the dynamics matter here
    # batch columns: three surfaces at once, each as its own one-column step
    us = np.array([[u1, 0.0, -1e-3]])
    cols = WheelState(*(np.array([[v]]) for v in (2e-3, -0.1, -WEIGHT / VEH.M1, 1e-3, 0.05, 0.4, 0.0)))
    many = contact_step(st, 2e-3, FLEET1, cols, us, 10 * us, 1e3 * us, G)
    for j in range(3):
        one = contact_step(st, 2e-3, FLEET1, flying, us[0, j], 10 * us[0, j], 1e3 * us[0, j], G).floats()
        assert [getattr(many, n)[0, j] for n in one] == pytest.approx(list(one.values()), rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("phase", [CONTACT, FLIGHT, IMPACT, COMPLIANT])
@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_substeps_are_single_steps_with_the_inputs_ramped(stepper, phase):
    """communication_step with substeps = 5 is 5 phase steps of h/5 with the inputs at
    i/5 of the way from the step's start values to its end values (the last exactly the end)."""
    n, h = 5, 4e-3
    start, end = Inputs(1e-3, 0.04, 0.5, 2e5), Inputs(-2e-3, -0.03, 3.0, 9e5)
    s0 = initial_state(stepper, FLEET1, phase, start, TYRE, G)
    whole = communication_step(stepper, h, FLEET1, phase, s0, start, end, n, TYRE, G).floats()
    s = s0
    for i in range(1, n + 1):
        at = Inputs(*(a + i / n * (b - a) for a, b in zip(start, end))) if i < n else end
        s = phase_step(stepper, h / n, FLEET1, phase, s, at, TYRE, G)
    assert whole == s.floats()
    one = communication_step(stepper, h, FLEET1, phase, s0, start, end, 1, TYRE, G).floats()
    assert one == phase_step(stepper, h, FLEET1, phase, s0, end, TYRE, G).floats()
    assert one != whole                                       # the substeps do something
    if phase == CONTACT:
        assert (whole["y1"], whole["y1d"], whole["y1dd"]) == end[:3]
    if phase in (FLIGHT, IMPACT):
        assert whole["p_c"] == (end.P if phase == IMPACT else 0.0)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_initial_states_are_static_equilibrium(stepper):
    """At rest on a still deck: in contact and on the tyre p_c = W and nothing accelerates;
    in an impact phase with P = W likewise; in flight the wheel falls at W/M1."""
    rest = Inputs(0.0, 0.0, 0.0, WEIGHT)
    for phase in (CONTACT, IMPACT, COMPLIANT):
        s = initial_state(stepper, FLEET1, phase, rest, TYRE, G).floats()
        assert s == pytest.approx(dict(y1=0.0, y1d=0.0, y1dd=0.0, y2=0.0, y2d=0.0, y2dd=0.0, p_c=WEIGHT),
                                  abs=1e-9), phase
        assert wheel_outputs(phase, initial_state(stepper, FLEET1, phase, rest, TYRE, G), 0.0)["in_contact"] == \
            (0 if phase == IMPACT else 1)
    # on a moving deck the body's acceleration is eq. 34's, the wheel's the surface's
    s = initial_state(stepper, FLEET1, CONTACT, Inputs(2e-3, 0.05, -1.0), g=G).floats()
    assert (s["y1"], s["y1d"], s["y1dd"], s["y2"], s["y2d"]) == (2e-3, 0.05, -1.0, 2e-3, 0.0)
    assert s["y2dd"] == pytest.approx(VEH.c * 0.05 / VEH.M2, rel=1e-12)
    assert s["p_c"] == pytest.approx(WEIGHT - VEH.M1 + VEH.M2 * s["y2dd"], rel=1e-12)
    s = initial_state(stepper, FLEET1, FLIGHT, rest, g=G).floats()
    assert s["y1dd"] == pytest.approx(-WEIGHT / VEH.M1, rel=1e-12) and s["p_c"] == 0.0
    with pytest.raises(ValueError, match="phase 4"):
        phase_step(stepper, 1e-3, FLEET1, 4, WheelState.one(*[0.0] * 7), rest)


@pytest.mark.parametrize("phase", [CONTACT, FLIGHT, IMPACT, COMPLIANT])
def test_impulse_changes_the_wheel_velocity_alone(phase):
    """impulse: y1' + J/M1 and nothing else (positions, accelerations, p_c bit for bit); J = 0
    gives the state itself; in CONTACT the next step still ends on the surface; several wheels
    and batch columns take one J each."""
    st = Stepper.wilson(1.4)
    start = Inputs(1e-3, 0.04, 0.5, 2e5)
    s0 = initial_state(st, FLEET1, phase, start, TYRE, G)
    J = 3.7e3
    s1 = impulse(s0, FLEET1, J)
    before, after = s0.floats(), s1.floats()
    assert after.pop("y1d") == before.pop("y1d") + J / VEH.M1 and after == before
    for zero in (0.0, -0.0, np.zeros(1)):
        assert impulse(s0, FLEET1, zero) is s0
    end = Inputs(-2e-3, -0.03, 3.0, 9e5)
    stepped = phase_step(st, 1e-3, FLEET1, phase, s1, end, TYRE, G).floats()
    plain = phase_step(st, 1e-3, FLEET1, phase, s0, end, TYRE, G).floats()
    if phase == CONTACT:
        assert (stepped["y1"], stepped["y1d"], stepped["y1dd"]) == end[:3]
    assert stepped["y2"] != plain["y2"]                          # the body feels the wheel's jump
    # two wheels (two vehicles), one impulse each; batch columns (N, K)
    other = Vehicle(M1=4e3, M2=3e4, k=1e6, c=1e4)
    fleet = Fleet.of([VEH, other])
    two = WheelState(*(np.array([v, 2 * v]) for v in s0.floats().values()))
    jumped = impulse(two, fleet, np.array([J, -2 * J]))
    np.testing.assert_array_equal(jumped.y1d, two.y1d + np.array([J / VEH.M1, -2 * J / other.M1]))
    cols = WheelState(*(np.stack([getattr(two, n)] * 3, 1) for n in ("y1", "y1d", "y1dd", "y2", "y2d", "y2dd",
                                                                       "p_c")))
    Js = np.array([[J, 0.0, -J], [0.0, 2 * J, 5.0]])
    batch = impulse(cols, fleet, Js)
    np.testing.assert_array_equal(batch.y1d, cols.y1d + Js / fleet.M1[:, None])
    per_wheel = impulse(cols, fleet, np.array([J, -2 * J]))                 # one J per wheel, every column
    np.testing.assert_array_equal(per_wheel.y1d, cols.y1d + (np.array([J, -2 * J]) / fleet.M1)[:, None])
    np.testing.assert_array_equal(impulse(two, fleet, Js).y1d, two.y1d[:, None] + Js / fleet.M1[:, None])
    assert batch.y1 is cols.y1 and batch.p_c is cols.p_c
