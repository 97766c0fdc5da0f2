"""COMPLIANT axles of a LinearVehicle (vbi_kernels.vehicle.linear_phases): each axle on its own
tyre, against the quarter car's tyre step (phases.compliant_step / tyre.step_compliant_ends),
two quarter cars, the rigid CONTACT step as the tyre stiffens, solve_ivp with the unilateral
tyre through a lift-off, and momentum."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vbi_kernels.common.steppers import make_stepper
from vbi_kernels.vehicle import phases as ph
from vbi_kernels.vehicle.linear import LinearVehicle
from vbi_kernels.vehicle.linear_phases import (LinearState, _tyre_end_forces, communication_step, force_sensitivity,
                                               initial_state, phase_step)
from vbi_kernels.vehicle.model import Fleet, Vehicle
from vbi_kernels.vehicle.phases import COMPLIANT, CONTACT, FLIGHT, IMPACT, Inputs
from vbi_kernels.vehicle.presets import half_car, ice3_car
from vbi_kernels.vehicle.tyre import Tyre, tyre_force

from test_linear_phases import decoupled_half_car

G = 9.81
VEH = Vehicle(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0)
STEPPERS = {"wilson": make_stepper("wilson", 1.4), "newmark": make_stepper("newmark")}
BOTH = pytest.mark.parametrize("stepper", list(STEPPERS.values()), ids=list(STEPPERS))
TYRES = {"linear": Tyre("linear", 1.0e8, 2.0e5), "hertz": Tyre("hertz", 1.0e8 / 0.0123**0.5, 2.0e5, 1.5)}
BOTH_TYRES = pytest.mark.parametrize("tyre", list(TYRES.values()), ids=list(TYRES))


def close(mine, theirs, rtol=1e-12):
    for name in theirs:
        a, b = np.asarray(mine[name]), np.asarray(theirs[name])
        assert np.max(np.abs(a - b)) <= rtol * np.max(np.abs(b)), (name, np.max(np.abs(a - b)), np.max(np.abs(b)))


def rough_road(t, shift=0.0):
    """u, u' of a road rough enough to throw a wheel off its tyre (u'' up to ~75 m/s^2)."""
    w = 2 * np.pi * 8.0
    return 0.03 * np.sin(w * (t - shift)), 0.03 * w * np.cos(w * (t - shift))


def wheel_to_linear(wheel: ph.WheelState) -> LinearState:
    """A quarter car's WheelState as the LinearState of LinearVehicle.from_vehicle: q = (y2, y1)."""
    return LinearState(*(np.array([getattr(wheel, b)[0], getattr(wheel, a)[0]])
                         for a, b in (("y1", "y2"), ("y1d", "y2d"), ("y1dd", "y2dd"))), wheel.p_c.copy())


# -- the quarter car is tyre.step_compliant_ends, step for step ----------------------------
@BOTH
@BOTH_TYRES
def test_quarter_car_on_its_tyre_is_the_2dof_compliant_step(stepper, tyre):
    """THE KEY TEST: on a road that throws the wheel off its tyre and lands it again (and
    now and then an instant, h = 0), every field to 1e-12 of its largest value."""
    lv, fleet = LinearVehicle.from_vehicle(VEH), Fleet.of([VEH])
    wheel = ph.initial_state(stepper, fleet, COMPLIANT, Inputs(np.zeros(1), np.zeros(1), np.zeros(1)), tyre, G)
    mine = wheel_to_linear(wheel)
    rng = np.random.default_rng(2)
    runs, theirs, t = {f: [] for f in ph.FIELDS}, {f: [] for f in ph.FIELDS}, 0.0
    for _ in range(400):
        h = 0.0 if rng.random() < 0.03 else 0.0025
        t += h
        u, ud = rough_road(t)
        wheel = ph.compliant_step(stepper, h, fleet, tyre, wheel, np.array([u]), np.array([ud]), G)
        mine = phase_step(stepper, h, lv, COMPLIANT, mine, Inputs(u, ud, 0.0), g=G, tyre=tyre)
        for f, (arr, i) in zip(ph.FIELDS, ((mine.q, 1), (mine.qd, 1), (mine.qdd, 1), (mine.q, 0), (mine.qd, 0),
                                           (mine.qdd, 0), (mine.p, 0))):
            runs[f].append(arr[i])
            theirs[f].append(getattr(wheel, f)[0])
    force = np.array(theirs["p_c"])
    slack = force == 0.0
    assert slack.any() and (~slack).any() and np.count_nonzero(np.diff(slack.astype(int)) == -1) >= 2  # landings
    np.testing.assert_array_equal(np.array(runs["p_c"]) == 0.0, slack)
    close(runs, theirs)


@BOTH
def test_batch_columns_are_separate_steps(stepper):
    vehicle, tyre = half_car(), TYRES["hertz"]
    W = vehicle.static_loads(G)
    state = initial_state(vehicle, [True, True], np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), g=G)
    singles = [initial_state(vehicle, [True, True], np.zeros(2), np.zeros(2), np.zeros(2), g=G)] * 3
    rng = np.random.default_rng(4)
    for _ in range(40):
        end = Inputs(1e-2 * rng.normal(size=(2, 3)), 0.3 * rng.normal(size=(2, 3)), np.zeros((2, 3)), np.repeat(W[:, None], 3, 1))
        phase = [COMPLIANT, rng.choice([COMPLIANT, IMPACT, CONTACT])]
        state = phase_step(stepper, 0.005, vehicle, phase, state, end, g=G, tyre=tyre)
        singles = [phase_step(stepper, 0.005, vehicle, phase, s, Inputs(*(x[:, k] for x in end)), g=G, tyre=tyre)
                   for k, s in enumerate(singles)]
        for f in ("q", "qd", "qdd", "p"):
            np.testing.assert_allclose(getattr(state, f), np.stack([getattr(s, f) for s in singles], -1),
                                       rtol=1e-12, atol=1e-12 * np.max(np.abs(getattr(state, f))))


# -- a decoupled half car on tyres is two quarter cars on tyres ----------------------------
@BOTH
@BOTH_TYRES
def test_decoupled_half_car_on_tyres_is_two_quarter_cars(stepper, tyre):
    """J = m a b: no cross term between the suspension points w_f = z + a theta, w_r = z - b
    theta; each axle on the tyre (its own W), on its own stretch of rough road."""
    vehicle, quarters, a, b = decoupled_half_car()
    zero = np.zeros(1)
    wheels = [ph.initial_state(stepper, q, COMPLIANT, Inputs(zero, zero, zero), tyre, G) for q in quarters]
    state = initial_state(vehicle, [True, True], np.zeros(2), np.zeros(2), np.zeros(2), g=G)
    mine, theirs = {}, {}
    for i in range(1, 301):
        u, ud = rough_road(0.0025 * i, np.array([0.0, 0.031]))
        state = phase_step(stepper, 0.0025, vehicle, COMPLIANT, state, Inputs(u, ud, 0.0), g=G, tyre=tyre)
        for j, q in enumerate(quarters):
            wheels[j] = ph.compliant_step(stepper, 0.0025, q, tyre, wheels[j], u[[j]], ud[[j]], G)
            for name in ph.FIELDS:
                theirs.setdefault((j, name), []).append(getattr(wheels[j], name)[0])
        for suffix, arr in (("", state.q), ("d", state.qd), ("dd", state.qdd)):
            for j, w in enumerate((arr[0] + a * arr[1], arr[0] - b * arr[1])):
                mine.setdefault((j, "y2" + suffix), []).append(w)
                mine.setdefault((j, "y1" + suffix), []).append(arr[2 + j])
        for j in range(2):
            mine.setdefault((j, "p_c"), []).append(state.p[j])
    assert all(np.any(np.array(theirs[(j, "p_c")]) == 0.0) for j in range(2))      # both lift off
    close(mine, theirs)


# -- a stiff tyre is rigid contact -------------------------------------------------------
def smooth_road(vehicle, t):
    """u, u', u'' under each axle: a wave arriving from a flat road, C^3 at t = 0 (so the
    still start is consistent with both models)."""
    s = np.clip(t - np.asarray(vehicle.axle_x) / 20.0, 0.0, None)
    w = 2 * np.pi * 2.0
    c, sn = np.cos(w * s), np.sin(w * s)
    A = 0.01
    return A * (1 - c) ** 2, 2 * A * w * (1 - c) * sn, 2 * A * w * w * (sn * sn + (1 - c) * c)


def run(stepper, vehicle, phase, n, duration, tyre=None):
    state = initial_state(vehicle, [True] * vehicle.n_axles, *smooth_road(vehicle, 0.0), g=G)
    out = [np.concatenate([state.q[:2], state.p])]
    for i in range(1, n + 1):
        state = phase_step(stepper, duration / n, vehicle, phase, state,
                           Inputs(*smooth_road(vehicle, i * duration / n)), g=G, tyre=tyre)
        out.append(np.concatenate([state.q[:2], state.p]))
    return np.array(out)


@BOTH
def test_a_stiff_linear_tyre_is_the_rigid_contact_step(stepper):
    """The half car's bounce, pitch and deck forces tend to CONTACT's as 1/k_t (same h)."""
    vehicle = half_car()
    rigid = run(stepper, vehicle, CONTACT, 1000, 1.0)
    scale = np.max(np.abs(rigid - rigid[0]), axis=0)
    errors = []
    for k in (1e7, 1e8, 1e9):          # omega_t h <= 1.2: see docs on Wilson with stiffer tyres
        soft = run(stepper, vehicle, COMPLIANT, 1000, 1.0, Tyre("linear", k, 0.0))
        errors.append(np.max(np.abs(soft - rigid), axis=0) / scale)
    errors = np.array(errors)
    orders = np.log10(errors[:-1] / errors[1:])
    assert np.all((orders > 0.9) & (orders < 1.1)), (errors, orders)
    assert np.all(errors[-1] < 3e-3), errors


# -- a lift-off against solve_ivp ---------------------------------------------------------
def bump(t):
    """A sharp bump (5 cm, 60 ms, C^3) under the front axle from t = 0.05 s; the rear's road flat."""
    T, A = 0.06, 0.05
    s = np.clip((t - 0.05) / T, 0.0, 1.0)
    sn, c = np.sin(np.pi * s), np.cos(np.pi * s)
    return np.array([A * sn**4, 0.0]), np.array([4 * A * np.pi / T * sn**3 * c, 0.0])


LIFT_TYRE = Tyre("linear", 2.0e7, 2.0e3)
DURATION = 0.4


def lift_reference(vehicle, times):
    """solve_ivp (DOP853, rtol 1e-12, steps <= 1 ms) with the unilateral tyre on every axle;
    its events locate where a tyre's unclipped force crosses 0 (lift-off, landing)."""
    M, C, K, W = vehicle.M, vehicle.C, vehicle.K, vehicle.static_loads(G)
    axles, n = list(vehicle.axle_dofs), vehicle.n_dofs

    def raw(t, y):
        u, ud = bump(t)
        return W + LIFT_TYRE.stiffness * (u - y[axles]) + LIFT_TYRE.damping * (ud - y[n:][axles])

    def rhs(t, y):
        f = np.zeros(n)
        f[axles] = np.maximum(raw(t, y), 0.0) - W
        return np.concatenate([y[n:], np.linalg.solve(M, f - C @ y[n:] - K @ y[:n])])

    events = [lambda t, y, i=i: raw(t, y)[i] for i in range(len(axles))]
    sol = solve_ivp(rhs, (0.0, DURATION), np.zeros(2 * n), method="DOP853", rtol=1e-12, atol=1e-15,
                    events=events, t_eval=times, max_step=1e-3)
    assert sol.success
    q, hits = sol.y[:n].T, np.concatenate(sol.t_events)
    return q, np.array(hits)


@BOTH
def test_front_axle_lifting_off_converges_at_order_2_to_solve_ivp(stepper):
    """The front tyre goes slack over the bump and lands again, the rear stays loaded; q at
    times away from the events at order ~2."""
    vehicle = half_car()
    coarse = 200
    times = np.linspace(0.0, DURATION, coarse + 1)
    q_ref, hits = lift_reference(vehicle, times)
    assert len(hits) >= 2
    away = np.all(np.abs(times[:, None] - hits[None, :]) > 5 * DURATION / coarse, axis=1)
    errors = []
    for n in (coarse, 2 * coarse, 4 * coarse, 8 * coarse):
        state = initial_state(vehicle, [True, True], np.zeros(2), np.zeros(2), np.zeros(2), g=G)
        qs, slack, rear = [state.q], [], []
        for i in range(1, n + 1):
            state = phase_step(stepper, DURATION / n, vehicle, COMPLIANT, state,
                               Inputs(*bump(i * DURATION / n), 0.0), g=G, tyre=LIFT_TYRE)
            qs.append(state.q)
            slack.append(state.p[0] == 0.0)
            rear.append(state.p[1])
        assert np.any(slack) and min(rear) > 0.0
        q = np.array(qs)[:: n // coarse]
        errors.append([np.max(np.abs(q[away, d] - q_ref[away, d])) / np.max(np.abs(q_ref[:, d]))
                       for d in range(vehicle.n_dofs)])
    errors = np.array(errors)
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders[-2:] > 1.7), (errors, orders)
    assert np.all(errors[-1] < 1e-2), errors


# -- momentum, the fallback ----------------------------------------------------------------
@BOTH
@BOTH_TYRES
def test_deck_forces_balance_the_momentum_with_tyres(stepper, tyre):
    """sum p = sum W + r^T M q'' at every step's end, tyres mixed with the rigid phases."""
    vehicle = ice3_car()
    W, r = vehicle.static_loads(G), vehicle.translation
    state = initial_state(vehicle, [True] * 4, np.zeros(4), np.zeros(4), np.zeros(4), g=G)
    rng = np.random.default_rng(9)
    phase = np.full(4, COMPLIANT)
    for _ in range(300):
        change = rng.random(4) < 0.1
        phase = np.where(change, rng.choice([COMPLIANT] * 3 + [CONTACT, FLIGHT, IMPACT], 4), phase)
        end = Inputs(5e-3 * rng.normal(size=4), 0.2 * rng.normal(size=4), rng.normal(size=4), W * rng.random(4))
        state = phase_step(stepper, 0.004, vehicle, phase, state, end, g=G, tyre=tyre)
        assert np.all(state.p[phase == COMPLIANT] >= 0.0)          # a tyre never pulls
        assert abs(np.sum(state.p) - np.sum(W) - r @ vehicle.M @ state.qdd) <= 1e-11 * np.sum(W)


def test_the_fallback_finds_newton_s_forces():
    """Gauss-Seidel (no Newton step at all) reaches the same end forces, slack tyres included.
    Linear law only: the damped Hertz law jumps from c e' to 0 at delta = 0, so arbitrary
    data there can have no root at all."""
    tyre = TYRES["linear"]
    rng = np.random.default_rng(1)
    B = rng.normal(size=(4, 4))
    A = 1e-8 * (B @ B.T + 4 * np.eye(4))
    W = np.array([6e4, 7e4, 8e4, 9e4])[:, None]
    e0, ed0 = 1e-2 * rng.normal(size=(4, 5)), 1e-3 * rng.normal(size=(4, 5))   # c e' small: Hertz F jumps at delta = 0
    newton = _tyre_end_forces(tyre, W, e0, ed0, 0.25 * A, 0.5e2 * A)
    fallback = _tyre_end_forces(tyre, W, e0, ed0, 0.25 * A, 0.5e2 * A, newton_iter=0)
    assert np.any(newton == 0.0) and np.any(newton > 0.0)
    np.testing.assert_allclose(fallback, newton, rtol=0, atol=1e-11 * W.max())
    F = tyre_force(tyre, W, e0 - 0.25 * A @ (newton - W), ed0 - 0.5e2 * A @ (newton - W))[0]
    np.testing.assert_allclose(F, newton, rtol=0, atol=1e-11 * W.max())


# -- the force sensitivity with tyres -------------------------------------------------------
@BOTH
@BOTH_TYRES
def test_quarter_car_tyre_sensitivity_is_the_2dof_one(stepper, tyre):
    """dp/d(u, u', u'', P) of a loaded tyre: the LinearVehicle's (its central differences in
    one batch) against phases.force_sensitivity of the 2-DOF compliant step (u, u' only;
    u'' and P move nothing on a tyre); relative to the tyre's own rates."""
    lv, fleet = LinearVehicle.from_vehicle(VEH), Fleet.of([VEH])
    wheel = ph.initial_state(stepper, fleet, COMPLIANT, Inputs(np.zeros(1), np.zeros(1), np.zeros(1)), tyre, G)
    start, end = Inputs(*np.zeros((4, 1))), Inputs(np.array([1e-4]), np.array([0.01]), np.zeros(1), np.zeros(1))
    mine = force_sensitivity(stepper, 0.004, lv, COMPLIANT, 2, wheel_to_linear(wheel), start, end, G, tyre)
    theirs = ph.force_sensitivity(stepper, 0.004, fleet, COMPLIANT, wheel, start, end, 2, tyre, G)
    np.testing.assert_allclose(mine[0, :2], theirs[0, :2], rtol=1e-6)
    assert abs(mine[0, 2]) < 1e-9 * abs(theirs[0, 0]) * 0.004**2 and abs(mine[0, 3]) < 1e-9


@BOTH
def test_half_car_sensitivity_with_a_tyre_predicts_the_step(stepper):
    """One axle on its tyre, the other held on the deck (a 4 x 8 block through pitch): the
    end forces after shifting every end input at once are the unshifted ones plus S times
    the shift, to rounding for a linear tyre that stays loaded."""
    vehicle, tyre = half_car(), TYRES["linear"]
    phases = (COMPLIANT, CONTACT)
    rest = Inputs(*np.zeros((4, 2)))
    state = initial_state(vehicle, [False, True], *rest[:3], P=vehicle.static_loads(G)[0], g=G)
    start, end = rest, Inputs(np.array([2e-4, 1e-4]), np.array([0.02, -0.01]), np.array([0.5, 0.3]), np.zeros(2))
    h = 0.005
    S = force_sensitivity(stepper, h, vehicle, phases, 1, state, start, end, G, tyre)
    assert S.shape == (2, 8) and abs(S[0, 4]) > 0 and abs(S[1, 0]) > 0        # coupled through pitch
    shift = np.random.default_rng(4).normal(size=8) * np.tile([1e-6, 1e-4, 1e-2, 1.0], 2)
    shifted = Inputs(*(end[k] + shift[k::4] for k in range(4)))
    p0 = communication_step(stepper, h, vehicle, phases, state, start, end, 1, G, tyre).p
    p1 = communication_step(stepper, h, vehicle, phases, state, start, shifted, 1, G, tyre).p
    np.testing.assert_allclose(p1 - p0, S @ shift, rtol=1e-6, atol=1e-9 * vehicle.weight())
    with pytest.raises(ValueError, match="needs the step's state"):
        force_sensitivity(stepper, h, vehicle, phases, 1, tyre=tyre)
