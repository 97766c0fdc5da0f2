"""The compliant (tyre) contact kernel against rigid contact, free flight and closed forms."""
import numpy as np
import pytest

from vbi_kernels.common.errors import ParameterError
from vbi_kernels.common.steppers import Stepper
from vbi_kernels.vehicle.tyre import TYRE_LAWS, Tyre, step_compliant_ends, tyre_force
from vbi_kernels.vehicle.model import Fleet, Vehicle, free_flight_exact, step_contact, step_free

G = 9.81
VEH = Vehicle(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0)
FLEET = Fleet.of([VEH])
W = float(FLEET.weight(G)[0])
STEPPERS = [Stepper.wilson(1.4), Stepper.newmark()]
IDS = ["wilson", "newmark"]


# -- the law -----------------------------------------------------------------------------
@pytest.mark.parametrize("law", TYRE_LAWS)
def test_force_is_the_axle_load_exactly_at_the_static_state(law):
    tyre = Tyre(law, 3.7e9, 1.3e5)
    weights = np.array([1.0, 1.226e6, 3.3e3 * 9.81])
    F, dF_de, dF_ded = tyre_force(tyre, weights, np.zeros(3), np.zeros(3))
    assert np.array_equal(F, weights)
    assert np.all(dF_de > 0) and np.all(dF_ded == 1.3e5)


def test_linear_law_closed_form_and_no_tension():
    tyre = Tyre("linear", 2.0e9, 4.0e4)
    ds = tyre.static_deflection(W)
    assert ds == pytest.approx(W / 2.0e9, rel=1e-15)
    e = np.array([1e-4, -0.5 * ds, -ds - 1e-6, 2e-4, -0.5 * ds])
    ed = np.array([0.1, 0.0, 0.0, -1e3, -1e3])      # last two: damping pulls below 0
    F, dF_de, dF_ded = tyre_force(tyre, W, e, ed)
    raw = 2.0e9 * (ds + e) + 4.0e4 * ed
    assert F[:2] == pytest.approx(raw[:2], rel=1e-12)
    assert np.array_equal(F[2:], np.zeros(3))          # unilateral: never tension
    assert np.array_equal(dF_de, [2.0e9, 2.0e9, 0, 0, 0]) and np.array_equal(dF_ded, [4e4, 4e4, 0, 0, 0])


def test_hertz_law_closed_form():
    k, n, c = 4.0e10, 1.5, 2.0e4
    tyre = Tyre("hertz", k, c, n)
    ds = tyre.static_deflection(W)
    assert ds == pytest.approx((W / k) ** (1 / n), rel=1e-14)
    assert k * ds**n == pytest.approx(W, rel=1e-14)
    e = np.linspace(-0.9 * ds, 2.0 * ds, 7)
    ed = np.linspace(-0.05, 0.05, 7)
    F, dF_de, dF_ded = tyre_force(tyre, W, e, ed)
    delta = ds + e
    assert F == pytest.approx(k * delta**n + c * ed, rel=1e-12)
    assert dF_de == pytest.approx(n * k * delta ** (n - 1), rel=1e-12)
    # separated (delta <= 0): no force at all, not even damping pushing
    F, dF_de, dF_ded = tyre_force(tyre, W, np.array([-ds, -2 * ds]), np.array([10.0, 10.0]))
    assert np.array_equal(F, [0.0, 0.0]) and np.array_equal(dF_de, [0.0, 0.0]) and np.array_equal(dF_ded, [0, 0])
    # the slope is the derivative
    e0, de = 0.3 * ds, 1e-7 * ds
    fd = (tyre_force(tyre, W, e0 + de, 0.0)[0] - tyre_force(tyre, W, e0 - de, 0.0)[0]) / (2 * de)
    assert tyre_force(tyre, W, e0, 0.0)[1] == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("kwargs, field", [
    (dict(law="bouncy", stiffness=1e9), "tyre_law"),
    (dict(law="linear", stiffness=0.0), "tyre_k"),
    (dict(law="linear", stiffness=-1e9), "tyre_k"),
    (dict(law="linear", stiffness=float("nan")), "tyre_k"),
    (dict(law="linear", stiffness=1e9, damping=-1.0), "tyre_c"),
    (dict(law="hertz", stiffness=1e9, exponent=0.5), "tyre_exponent"),
])
def test_bad_tyre_parameters_are_named(kwargs, field):
    with pytest.raises(ParameterError) as info:
        Tyre(**kwargs)
    assert info.value.field == field


# -- the step ------------------------------------------------------------------------------
def advance(stepper, h, fleet, tyre, Y, Yd, Ydd, F0, end):
    """One step; ``end`` = (u, u') at t + h (the tyre force linear from F0 to its end value)."""
    return step_compliant_ends(stepper, h, fleet, tyre, Y, Yd, Ydd, F0, *map(np.atleast_1d, end), G)


def at_rest_on(u, ud, stepper, tyre, fleet=FLEET):
    """Static equilibrium on the surface (y1 = y2 = u, y1' = u'), consistent accelerations."""
    n = fleet.n
    Y = np.column_stack([np.broadcast_to(u, n), np.broadcast_to(u, n)]).astype(float)
    Yd = np.column_stack([np.broadcast_to(ud, n), np.zeros(n)]).astype(float)
    surf = (np.broadcast_to(u, n), np.broadcast_to(ud, n))
    return advance(stepper.consistent, 0.0, fleet, tyre, Y, Yd, np.zeros_like(Y), np.zeros(n), surf)


@pytest.mark.parametrize("law", TYRE_LAWS)
@pytest.mark.parametrize("stepper", STEPPERS, ids=IDS)
def test_static_equilibrium_is_kept(stepper, law):
    tyre = Tyre(law, 1e9, 5e4)
    Y, Yd, Ydd, F = at_rest_on(0.0, 0.0, stepper, tyre)
    assert np.array_equal(Ydd, np.zeros((1, 2))) and F[0] == W
    still = (np.zeros(1), np.zeros(1))
    for _ in range(200):
        Y, Yd, Ydd, F = advance(stepper, 1e-3, FLEET, tyre, Y, Yd, Ydd, F, still)
        assert F[0] == W
    assert np.array_equal(Y, np.zeros((1, 2))) and np.array_equal(Yd, np.zeros((1, 2)))


def surface(t, A=0.002, w=30.0):
    """A smooth deck motion under the wheel (no separation): u, u', u''."""
    return A * np.sin(w * t), A * w * np.cos(w * t), -A * w * w * np.sin(w * t)


def compliant_vs_rigid(stepper, tyre, h=1e-3, n=400):
    """Max |y2 - y2_rigid| / max |y2_rigid| with the same surface history."""
    u0, ud0, _ = surface(0.0)
    Y, Yd, Ydd, F = at_rest_on(u0, ud0, stepper, tyre)
    y2, y2d = np.array([u0]), np.zeros(1)
    y2dd = step_contact(stepper.consistent, 0.0, FLEET, y2, y2d, np.zeros(1), np.array([u0]), np.array([ud0]))[2]
    err = ref = 0.0
    for i in range(n):
        (a, ad, _), (b, bd, _) = surface(i * h), surface((i + 1) * h)
        Y, Yd, Ydd, F = advance(stepper, h, FLEET, tyre, Y, Yd, Ydd, F, (b, bd))
        u_tau, ud_tau = np.array([stepper.at_collocation(a, b)]), np.array([stepper.at_collocation(ad, bd)])
        y2, y2d, y2dd = step_contact(stepper, h, FLEET, y2, y2d, y2dd, u_tau, ud_tau)
        assert F[0] > 0
        err, ref = max(err, abs(Y[0, 1] - y2[0])), max(ref, abs(y2[0]))
    return err / ref


@pytest.mark.parametrize("stepper", STEPPERS, ids=IDS)
def test_stiff_linear_tyre_converges_to_rigid_contact(stepper):
    errors = [compliant_vs_rigid(stepper, Tyre("linear", kt, 0.0)) for kt in (1e9, 1e10, 1e11)]
    assert errors[0] > 1e-3                              # the tyre does matter when soft
    assert errors[1] < errors[0] / 5 and errors[2] < errors[1] / 5   # ~ 1/k_t
    assert errors[2] < 1e-3


def test_stiff_hertz_tyre_converges_to_rigid_contact():
    errors = [compliant_vs_rigid(Stepper.wilson(1.4), Tyre("hertz", kt, 0.0)) for kt in (1e10, 1e12)]
    assert errors[1] < errors[0] / 5 and errors[1] < 5e-3


@pytest.mark.parametrize("law", TYRE_LAWS)
@pytest.mark.parametrize("stepper", STEPPERS, ids=IDS)
def test_lift_off_gives_exactly_zero_force_and_free_flight(stepper, law):
    """The deck falls away at 10 g from under a wheel whose tyre is just unloaded."""
    tyre = Tyre(law, 1e9, 2e5)
    ds = float(tyre.static_deflection(W))
    drop = 10 * G

    def deck(t):
        return -ds - 1e-4 - 0.5 * drop * t * t, -drop * t

    Y, Yd = np.zeros((1, 2)), np.zeros((1, 2))
    Y, Yd, Ydd, F = advance(stepper, 0.0, FLEET, tyre, Y, Yd, Yd, np.zeros(1), deck(0.0))
    assert F[0] == 0.0
    Yf, Ydf, Yddf = Y, Yd, step_free(stepper, 0.0, FLEET, Y, Yd, Yd, np.zeros(1), G)[2]
    assert np.array_equal(Ydd, Yddf)
    h, n = 1e-3, 300
    for i in range(n):
        Y, Yd, Ydd, F = advance(stepper, h, FLEET, tyre, Y, Yd, Ydd, F, deck((i + 1) * h))
        Yf, Ydf, Yddf = step_free(stepper, h, FLEET, Yf, Ydf, Yddf, np.zeros(1), G)
        assert F[0] == 0.0
        assert np.array_equal(Y, Yf) and np.array_equal(Yd, Ydf) and np.array_equal(Ydd, Yddf)
        assert Y[0, 0] - deck((i + 1) * h)[0] > ds          # really off the deck
    y1, y2 = free_flight_exact(VEH, n * h, 0.0, 0.0, 0.0, 0.0, G)
    assert Y[0] == pytest.approx([y1, y2], rel=2e-3)


def bounce_energy_error(tyre, n, T=0.3, H=0.05):
    """Drop from H on a rigid still deck, undamped vehicle and tyre, Newmark; the largest
    departure of the total energy from its initial value (relative) and the lift-offs."""
    veh = Vehicle(M1=VEH.M1, M2=VEH.M2, k=VEH.k, c=0.0)
    fleet, st, h = Fleet.of([veh]), Stepper.newmark(), T / n
    ds = float(tyre.static_deflection(W))

    def energy(Y, Yd):
        y1, y2 = Y[0]
        e = -y1                                             # compression on a still deck at 0
        if tyre.law == "linear":
            tyre_pot = W * e + 0.5 * tyre.stiffness * e * e if e > -ds else -0.5 * W * ds
        else:
            m = tyre.exponent + 1.0
            tyre_pot = tyre.stiffness * (max(ds + e, 0.0) ** m - ds**m) / m
        return 0.5 * veh.M1 * Yd[0, 0] ** 2 + 0.5 * veh.M2 * Yd[0, 1] ** 2 + W * y1 \
            + 0.5 * veh.k * (y2 - y1) ** 2 + tyre_pot

    Y, Yd, still = np.full((1, 2), H), np.zeros((1, 2)), (np.zeros(1), np.zeros(1))
    Y, Yd, Ydd, F = advance(st.consistent, 0.0, fleet, tyre, Y, Yd, Yd, np.zeros(1), still)
    E0, worst, loaded = energy(Y, Yd), 0.0, []
    for _ in range(n):
        Y, Yd, Ydd, F = advance(st, h, fleet, tyre, Y, Yd, Ydd, F, still)
        worst = max(worst, abs(energy(Y, Yd) - E0))
        loaded.append(F[0] > 0)
    lift_offs = np.count_nonzero(np.diff(np.array(loaded, dtype=int)) == -1)
    return worst / abs(E0), lift_offs


@pytest.mark.parametrize("tyre", [Tyre("linear", 1e9), Tyre("hertz", 1e10)], ids=TYRE_LAWS)
def test_undamped_bounce_conserves_energy(tyre):
    coarse, lifts = bounce_energy_error(tyre, 1000)
    fine, lifts_fine = bounce_energy_error(tyre, 2000)
    assert lifts >= 1 and lifts_fine >= 1                   # it does rebound
    assert fine < coarse / 3                                # integrator accuracy, ~h^2
    assert fine < 5e-4


@pytest.mark.parametrize("law", TYRE_LAWS)
def test_vectorised_over_wheels(law):
    vehicles = [VEH, Vehicle(3e3, 2e4, 8e5, 1e4), Vehicle(1e4, 4e4, 2e6, 0.0), Vehicle(1e4, 4e4, 2e6, 0.0)]
    fleet = Fleet.of(vehicles)
    tyre = Tyre(law, 2e9, 3e4)
    st = Stepper.wilson(1.4)
    rng = np.random.default_rng(7)
    Y, Yd, Ydd = rng.normal(0, 1e-4, (4, 2)), rng.normal(0, 1e-3, (4, 2)), rng.normal(0, 0.1, (4, 2))
    start = (Y[:, 0] + rng.normal(0, 1e-5, 4), Yd[:, 0] + rng.normal(0, 1e-4, 4))
    end = (start[0] + rng.normal(0, 1e-5, 4), start[1] + rng.normal(0, 1e-4, 4))
    end[0][3] = Y[3, 0] - 0.05                              # this one is off the deck
    F0 = fleet.weight(G) * np.array([1.0, 0.9, 1.1, 0.0])
    out = advance(st, 2e-3, fleet, tyre, Y, Yd, Ydd, F0, end)
    assert out[3][3] == 0.0 and np.all(out[3][:3] > 0)
    for s in range(4):
        one = advance(st, 2e-3, fleet.take([s]), tyre, Y[[s]], Yd[[s]], Ydd[[s]], F0[[s]], (end[0][[s]], end[1][[s]]))
        for a, b in zip(out, one):
            assert a[s] == pytest.approx(b[0], rel=1e-12, abs=1e-300)


@pytest.mark.parametrize("law", TYRE_LAWS)
@pytest.mark.parametrize("stepper", STEPPERS, ids=IDS)
def test_ends_form_takes_the_force_of_the_end_state_linear_in_between(stepper, law):
    h, tyre = 2e-3, Tyre(law, 5e9, 1e5)
    Y, Yd, Ydd = np.array([[1e-3, -2e-3]]), np.array([[0.02, -0.01]]), np.array([[1.5, -0.3]])
    F0, u1, ud1 = np.array([1.1e6]), np.array([1.3e-3]), np.array([0.015])
    Y1, Yd1, Ydd1, F1 = step_compliant_ends(stepper, h, FLEET, tyre, Y, Yd, Ydd, F0, u1, ud1, G)
    assert F1 == pytest.approx(tyre_force(tyre, W, u1 - Y1[:, 0], ud1 - Yd1[:, 0])[0], rel=1e-12)
    assert F1[0] > 0.5 * W
    same = step_free(stepper, h, FLEET, Y, Yd, Ydd, stepper.at_collocation(F0, F1), G)
    assert all(np.array_equal(a, b) for a, b in zip((Y1, Yd1, Ydd1), same))
