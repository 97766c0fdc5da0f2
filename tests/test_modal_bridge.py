"""ModalBridge's step with moving wheels (advance), its state at rest and the outputs under the
wheels, against ModalBridge.step and surface written out by hand."""
import numpy as np
import pytest

from vbi_kernels.bridge.beam import Beam
from vbi_kernels.bridge.modal import END_SLACK, ModalBridge, travel
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import Harmonic
from vbi_kernels.common.steppers import make_stepper

SPANS, EI, RHOA = (20.0, 30.0), 5e10, 1e4
L = sum(SPANS)


@pytest.fixture(scope="module", params=["wilson", "newmark"])
def bridge(request):
    beam = Beam.uniform(SPANS, EI, RHOA)
    return ModalBridge(modal_basis(beam, 6), make_stepper(request.param, 1.4), Harmonic(-4e-4, 2.5), 0.02,
                       tuple(beam.midspans))


def moving_state(bridge, seed=0):
    rng = np.random.default_rng(seed)
    n = bridge.n
    return rng.normal(0, 1e-4, n), rng.normal(0, 1e-3, n), rng.normal(0, 1e-2, n)


# wheels well on the deck: positions, speeds, accelerations, forces at both ends
X0, V0, A0 = np.array([5.0, 22.0, 41.0]), np.array([20.0, 25.0, 18.0]), np.array([1.5, -2.0, 0.0])
F0, F1 = np.array([1.0e5, 2.0e5, 1.5e5]), np.array([1.4e5, 1.7e5, 1.9e5])


def test_one_substep_is_one_step_at_the_collocation_time(bridge):
    q, qd, qdd = moving_state(bridge)
    h, theta = 2e-3, bridge.stepper.theta
    got = bridge.advance(h, q, qd, qdd, X0, V0, A0, F0, F1)
    want = bridge.step(h, q, qd, qdd, X0 + V0 * theta * h + 0.5 * A0 * (theta * h) ** 2, F0 + theta * (F1 - F0))
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14 * np.abs(b).max())


def test_substeps_are_steps_with_the_ramped_force_and_the_moving_wheels(bridge):
    q, qd, qdd = moving_state(bridge, 1)
    h, n, theta = 8e-3, 4, bridge.stepper.theta
    got = bridge.advance(h, q, qd, qdd, X0, V0, A0, F0, F1, substeps=n)
    hs = h / n
    for j in range(n):
        Fa, Fb = F0 + (F1 - F0) * j / n, F0 + (F1 - F0) * (j + 1) / n
        q, qd, qdd = bridge.step(hs, q, qd, qdd, travel(X0, V0, A0, (j + theta) * hs), Fa + theta * (Fb - Fa))
    for a, b in zip(got, (q, qd, qdd)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    # and not the same as one step of h: the sub-steps matter
    one = bridge.advance(h, *moving_state(bridge, 1), X0, V0, A0, F0, F1)
    assert np.abs(one[0] - q).max() > 1e-6 * np.abs(q).max()


def test_batch_columns_are_independent_forces(bridge):
    q, qd, qdd = moving_state(bridge, 2)
    F1s = np.stack([F1, 2 * F1, -F1, np.zeros(3)], axis=1)
    batch = bridge.advance(3e-3, q[:, None], qd[:, None], qdd[:, None], X0, V0, A0, F0[:, None], F1s, substeps=3)
    for k in range(F1s.shape[1]):
        one = bridge.advance(3e-3, q, qd, qdd, X0, V0, A0, F0, F1s[:, k], substeps=3)
        for a, b in zip(batch, one):
            np.testing.assert_allclose(a[:, k], b, rtol=1e-13, atol=1e-13 * np.abs(b).max())


def test_a_wheel_loads_the_deck_by_its_position_at_the_middle_of_the_substep(bridge):
    """A wheel that is still before x = 0 at the middle of a (sub-)step loads nothing, though
    it is on the deck at the collocation time and at the end; once on at the middle, it loads."""
    q, qd, qdd = moving_state(bridge, 3)
    h, v = 2e-3, 20.0
    nothing = bridge.advance(h, q, qd, qdd, [5.0], [0.0], [0.0], [0.0], [0.0])
    before = -0.7 * v * h       # middle at -0.2 v h, end at +0.3 v h
    assert travel(before, v, 0.0, 0.5 * h) < 0 < travel(before, v, 0.0, h)
    off = bridge.advance(h, q, qd, qdd, [before], [v], [0.0], [1e5], [1e5])
    for a, b in zip(off, nothing):
        np.testing.assert_array_equal(a, b)
    on = bridge.advance(h, q, qd, qdd, [-0.3 * v * h], [v], [0.0], [1e5], [1e5])   # middle at +0.2 v h
    assert np.abs(on[2] - nothing[2]).max() > 1e-6 * np.abs(nothing[2]).max()
    # the same at the far end, per sub-step: leaving in the second of two sub-steps
    x0 = L - 0.6 * v * h        # sub-step middles at L - 0.35 v h (on) and L + 0.15 v h (off)
    got = bridge.advance(h, q, qd, qdd, [x0], [v], [0.0], [1e5], [1e5], substeps=2)
    first = bridge.advance(h / 2, q, qd, qdd, [x0], [v], [0.0], [1e5], [1e5])
    want = bridge.step(h / 2, *first, np.zeros(0), np.zeros(0))
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.abs(b).max())


def test_at_rest_balances_the_wheels_on_the_deck_only(bridge):
    x, F = np.array([-3.0, 12.0, 35.0, L + 1.0]), np.array([9e9, 1e5, 2e5, 9e9])
    q, qd, qdd = bridge.at_rest(x, F)
    assert not q.any() and not qd.any()
    np.testing.assert_allclose(qdd, bridge.equilibrium_acceleration(q, qd, x[1:3], F[1:3]), rtol=1e-15)
    phi = bridge.modes.shapes(x[1:3], (0,))[0]
    np.testing.assert_allclose(bridge.modes.mass * qdd, -(phi @ F[1:3]), rtol=1e-12)


def test_under_wheels_is_the_surface_on_the_deck_and_zero_off_it(bridge):
    q, qd, qdd = moving_state(bridge, 4)
    x = np.array([-1e-3, 0.0, 17.0, L * (1 + 0.5 * END_SLACK), L * (1 + 2 * END_SLACK)])
    v, a = np.full(5, 20.0), np.full(5, 1.5)
    out = bridge.under_wheels(q, qd, qdd, x, v, a)
    assert out.shape == (4, 5)
    on = np.array([False, True, True, True, False])
    np.testing.assert_array_equal(out[:, ~on], 0.0)
    u, ud, udd = bridge.surface(q, qd, qdd, x[on], v[on], a[on])
    np.testing.assert_array_equal(out[:3, on], np.stack([u, ud, udd]))
    np.testing.assert_array_equal(out[3, on], bridge.mobility(x[on]))
    # a batch state gives a batch of outputs, column by column
    batch = bridge.under_wheels(np.stack([q, 2 * q], 1), np.stack([qd, 2 * qd], 1), np.stack([qdd, 2 * qdd], 1), x, v, a)
    assert batch.shape == (4, 5, 2)
    np.testing.assert_allclose(batch[..., 0], out, rtol=1e-15, atol=0)
    np.testing.assert_allclose(batch[3, :, 1], out[3], rtol=1e-15, atol=0)


def test_mobility_matrix_is_symmetric_with_the_mobility_on_its_diagonal(bridge):
    x = np.array([-1e-3, 0.0, 7.0, 20.0, 33.3, L * (1 + 0.5 * END_SLACK), L * (1 + 2 * END_SLACK), 12.0])
    A = bridge.mobility_matrix(x)
    assert A.shape == (8, 8)
    np.testing.assert_array_equal(A, A.T)                                # to the bit
    on = bridge.on_deck(x, END_SLACK * L)
    assert on.tolist() == [False, True, True, True, True, True, False, True]
    np.testing.assert_array_equal(np.diag(A)[on], bridge.mobility(x[on]))
    np.testing.assert_array_equal(A[~on], 0.0)
    np.testing.assert_array_equal(A[:, ~on], 0.0)
    phi = bridge.modes.shapes(x[on], (0,))[0]
    want = np.einsum("ji,jl,j->il", phi, phi, 1.0 / bridge.modes.mass)
    np.testing.assert_allclose(A[np.ix_(on, on)], want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
    # the diagonal is what under_wheels gives as the mobility; positive definite on distinct points
    np.testing.assert_array_equal(np.diag(A), bridge.under_wheels(*moving_state(bridge), x, 20.0, 0.0)[3])
    inner = [2, 3, 4, 7]
    assert np.linalg.eigvalsh(A[np.ix_(inner, inner)]).min() > 0
    assert bridge.mobility_matrix([]).shape == (0, 0) and not bridge.mobility_matrix([-5.0, L + 5.0]).any()


def test_kinetic_energy_and_the_deck_velocity_at_the_points(bridge):
    _, qd, _ = moving_state(bridge, 5)
    assert bridge.kinetic_energy(qd) == pytest.approx(0.5 * np.sum(bridge.modes.mass * qd ** 2), rel=1e-15)
    np.testing.assert_allclose(bridge.kinetic_energy(np.stack([qd, 3 * qd], 1)),
                               [bridge.kinetic_energy(qd), 9 * bridge.kinetic_energy(qd)], rtol=1e-15)
    # the shapes are mass-orthogonal: the energy of the velocity field integrated over the deck
    x = np.linspace(0.0, L, 20001)
    field = bridge.velocity_field(qd, x)
    dx = x[1] - x[0]
    integral = 0.5 * RHOA * dx * (np.sum(field ** 2) - 0.5 * (field[0] ** 2 + field[-1] ** 2))
    assert integral == pytest.approx(bridge.kinetic_energy(qd), rel=1e-6)
    points = ModalBridge(bridge.modes, bridge.stepper, points=np.linspace(0.0, L, 11))
    assert points.points == tuple(np.linspace(0.0, L, 11))
    np.testing.assert_array_equal(points.point_velocity(qd), bridge.velocity_field(qd, np.linspace(0.0, L, 11)))
    assert bridge.point_velocity(qd).shape == (0,)              # no points: nothing
    with pytest.raises(ValueError, match="points"):
        ModalBridge(bridge.modes, bridge.stepper, points=(L + 1.0,))


def test_impulse_jumps_the_modal_velocities_by_minus_phi_J_over_m(bridge):
    """A point impulse J (up on the wheel, down on the deck) at x: m_j dqd_j = -Phi_j(x) J,
    q and q'' untouched (not arguments); positions off the deck (by more than END_SLACK L)
    apply nothing; no nonzero impulse on the deck leaves qd bit for bit."""
    q, qd, qdd = moving_state(bridge, 6)
    x = np.array([-1e-3, 5.0, 22.0, L * (1 + 0.5 * END_SLACK), L * (1 + 2 * END_SLACK), 41.0])
    J = np.array([7e3, 3e3, -2e3, 1.5e3, 9e3, 4e2])
    on = bridge.on_deck(x, END_SLACK * L)
    assert on.tolist() == [False, True, True, True, False, True]
    got = bridge.impulse(qd, x, J)
    phi = bridge.modes.shapes(x[on], (0,))[0]
    want = qd - np.einsum("ji,i->j", phi, J[on]) / bridge.modes.mass
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14 * np.abs(want - qd).max())
    assert np.abs(got - qd).max() > 1e-3 * np.abs(qd).max()             # it did jump
    # the off-deck axles change nothing, to the bit
    np.testing.assert_array_equal(got, bridge.impulse(qd, x[on], J[on]))
    J_off = np.where(on, 0.0, J)
    for zero in (np.zeros(6), J_off, -0.0 * J):
        kept = bridge.impulse(qd, x, zero)
        assert kept.tobytes() == qd.tobytes() and kept is not qd
    # the deck velocity jump under axle i is -sum_l A_il J_l (A: mobility_matrix), and from
    # rest the kinetic energy is J^T A J / 2
    A = bridge.mobility_matrix(x)
    np.testing.assert_allclose(bridge.velocity_field(got - qd, x[on]), -(A @ J)[on], rtol=1e-12, atol=0)
    rest = bridge.impulse(np.zeros(bridge.n), x, J)
    assert bridge.kinetic_energy(rest) == pytest.approx(0.5 * J @ A @ J, rel=1e-12)
    # batch columns: one J per column, or one J for all columns
    Js = np.stack([J, 2 * J, np.zeros(6)], axis=1)
    batch = bridge.impulse(np.stack([qd] * 3, 1), x, Js)
    for k in range(3):
        np.testing.assert_allclose(batch[:, k], bridge.impulse(qd, x, Js[:, k]), rtol=1e-14, atol=0)
    np.testing.assert_array_equal(bridge.impulse(np.stack([qd, qd], 1), x, J), np.stack([got, got], 1))


@pytest.mark.parametrize("substeps", [1, 4])
def test_compliance_is_the_response_of_the_step_to_its_end_forces(bridge, substeps):
    """ModalBridge.compliance against differences of the full step (advance, then
    under_wheels with roughness): the step is affine in the end forces F1, so a unit change
    of F1_l moves u_i, u'_i, u''_i by column l, to rounding, whatever the state, the start
    forces and the step.  A wheel that enters during the step loads only its later
    sub-steps; one beyond the far end at the step's end has a zero row; one ahead of the
    deck all along a zero column."""
    q, qd, qdd = moving_state(bridge, seed=3)
    h = 4e-3
    x0, v0, a0 = np.array([5.0, L - 0.03, -0.03, -9.0]), np.array([20.0, 25.0, 20.0, 20.0]), np.zeros(4)
    F0, F1 = np.array([1.0e5, 2.0e5, 1.5e5, 1.2e5]), np.array([1.4e5, 1.7e5, 1.9e5, 1.2e5])
    C = bridge.compliance(h, x0, v0, a0, substeps)
    assert C.shape == (3, 4, 4)
    x1, v1 = travel(x0, v0, a0, h), v0 + a0 * h

    def ends(F):
        return bridge.under_wheels(*bridge.advance(h, q, qd, qdd, x0, v0, a0, F0, F, substeps), x1, v1, a0)[:3]

    base, dF = ends(F1), 1.0e4
    for l in range(4):
        shifted = ends(F1 + dF * np.eye(4)[l])
        for k in range(3):
            scale = np.abs(C[k]).max()
            np.testing.assert_allclose((shifted[k] - base[k]) / dF, C[k][:, l], rtol=0,
                                       atol=1e-6 * scale + 1e-12 * np.abs(base[k]).max() / dF)
    # the leaving wheel: a zero row (off at the end); its column nonzero only if a sub-step's
    # middle found it on the deck (4 sub-steps: the first one), the one ahead: zero column and row
    assert not C[:, 1, :].any() and C[:, :, 1].any() == (substeps > 1)
    assert not C[:, :, 3].any() and not C[:, 3, :].any()
    assert (C[0][[0, 0, 2], [0, 2, 2]] != 0).all()   # on the deck, and the entering wheel loaded it


def test_surface_rates_are_the_time_derivatives_of_the_surface_under_a_moving_wheel(bridge):
    """Eqs. (3)-(4) against differences in time: with the modal state moving as
    q + qd t + qdd t^2/2 and the wheel as x0 + v t + a t^2/2, u' and u'' of ``surface`` are
    the first and second time derivatives of u(t) = w(x(t), t) + r(x(t)) (central
    differences, 1e-6 of their scale: the convective terms v w', 2 v w'_t, v^2 w'' + a w'
    and the roughness's v r', v^2 r'' + a r' all count)."""
    q, qd, qdd = moving_state(bridge, seed=5)
    x0, v, a = np.array([7.3, 31.0]), np.array([24.0, 30.0]), np.array([1.5, -2.0])
    u0, ud0, udd0 = bridge.surface(q, qd, qdd, x0, v, a)

    def u_at(t):
        return bridge.surface(q + qd * t + 0.5 * qdd * t * t, qd + qdd * t, qdd, travel(x0, v, a, t),
                              v + a * t, a)[0]

    dt = 1e-5
    ud = (u_at(dt) - u_at(-dt)) / (2 * dt)
    udd = (u_at(dt) - 2 * u_at(0.0) + u_at(-dt)) / dt**2
    np.testing.assert_allclose(u_at(0.0), u0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ud, ud0, rtol=0, atol=1e-6 * np.abs(ud0).max())
    np.testing.assert_allclose(udd, udd0, rtol=0, atol=1e-5 * np.abs(udd0).max())
