"""Steppers alone, against exact single-degree-of-freedom solutions."""
import numpy as np
import pytest

from vbi_kernels.common.steppers import Stepper, make_stepper
from vbi_kernels.common.errors import ParameterError  # noqa: F401  (errors module importable)

OMEGA, ZETA = 2.0 * np.pi, 0.05


def exact_sdof(t, x0, v0, f0):
    """Damped SDOF under a constant load f0 (unit mass), from (x0, v0)."""
    wd = OMEGA * np.sqrt(1 - ZETA**2)
    xs = f0 / OMEGA**2
    a0, b0 = x0 - xs, (v0 + ZETA * OMEGA * (x0 - xs)) / wd
    return xs + np.exp(-ZETA * OMEGA * t) * (a0 * np.cos(wd * t) + b0 * np.sin(wd * t))


def integrate(stepper, h, t_end, x0=1.0, v0=0.5, f0=3.0):
    """Displacement history at t = 0, h, ..., t_end."""
    m, c, k = np.array([1.0]), np.array([2 * ZETA * OMEGA]), np.array([OMEGA**2])
    x, v = np.array([x0]), np.array([v0])
    a = (f0 - c * v - k * x) / m
    out = [x[0]]
    for _ in range(round(t_end / h)):
        x, v, a = stepper.step(h, m, c, k, x, v, a, np.array([f0]))
        out.append(x[0])
    return np.array(out)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_sdof_matches_exact_and_order_two(stepper):
    t_end = 2.0
    counts = np.array([50, 100, 200, 400, 800])
    t_coarse = np.linspace(0, t_end, counts[0] + 1)
    exact = exact_sdof(t_coarse, 1.0, 0.5, 3.0)
    err = np.array([np.max(np.abs(integrate(stepper, t_end / n, t_end)[:: n // counts[0]] - exact))
                    for n in counts])
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.9 < order < 2.1, (order, err)
    assert err[-1] < 1e-3 * np.max(np.abs(exact))


def test_dense_and_stacked_equal_diagonal():
    """The dense path and a stack of 1x1 systems give the diagonal path's numbers."""
    st = Stepper.wilson(1.4)
    m, c, k = np.array([1.0, 2.0]), np.array([0.1, 0.3]), np.array([4.0, 9.0])
    x, v, a, f = np.array([0.1, -0.2]), np.array([0.3, 0.0]), np.array([0.0, 1.0]), np.array([1.0, 2.0])
    diag = st.step(0.01, m, c, k, x, v, a, f)
    dense = st.step(0.01, np.diag(m), np.diag(c), np.diag(k), x, v, a, f)
    stack = st.step(0.01, m[:, None, None], c[:, None, None], k[:, None, None], x[:, None], v[:, None], a[:, None], f[:, None])
    for d, e, s in zip(diag, dense, stack):
        np.testing.assert_allclose(e, d, rtol=1e-14)
        np.testing.assert_allclose(s[:, 0], d, rtol=1e-14)


def test_batch_columns_superpose():
    """A step is affine in its load: batch columns give the exact sensitivity."""
    st = Stepper.wilson(1.4)
    m, c, k = np.array([1.0, 2.0]), np.array([0.1, 0.3]), np.array([4.0, 9.0])
    x, v, a = np.array([0.1, -0.2]), np.array([0.3, 0.0]), np.array([0.0, 1.0])
    f0, df = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    base = st.step(0.02, m, c, k, x, v, a, f0)
    pert = st.step(0.02, m, c, k, x, v, a, f0 + df)
    cols = st.step(0.02, m, c, k, np.stack([x, 0 * x], 1), np.stack([v, 0 * v], 1),
                   np.stack([a, 0 * a], 1), np.stack([f0, df], 1))
    for b, p, col in zip(base, pert, cols):
        np.testing.assert_allclose(col[:, 0], b, rtol=1e-14)
        np.testing.assert_allclose(col[:, 0] + col[:, 1], p, rtol=1e-13)


def test_consistent_zero_step_gives_equilibrium_acceleration():
    st = Stepper.wilson(1.4)
    _, _, a = st.consistent.step(0.0, np.array([2.0]), np.array([1.0]), np.array([8.0]),
                                 np.array([0.5]), np.array([1.0]), np.array([99.0]), np.array([10.0]))
    assert a[0] == pytest.approx((10.0 - 1.0 - 4.0) / 2.0, rel=1e-15)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()])
def test_zero_step_is_the_limit_of_vanishing_steps(stepper):
    """An instant (h = 0) is what a master gets from a very short step: x, v kept and
    a + (a_eq - a)/theta, a_eq the equilibrium acceleration (a_eq itself for Newmark)."""
    m, c, k = np.array([2.0]), np.array([1.0]), np.array([8.0])
    x, v, a, f = np.array([0.5]), np.array([1.0]), np.array([99.0]), np.array([10.0])
    a_eq = (10.0 - 1.0 - 4.0) / 2.0
    x0, v0, a0 = stepper.step(0.0, m, c, k, x, v, a, f)
    assert (x0[0], v0[0]) == (0.5, 1.0)
    assert a0[0] == pytest.approx(99.0 + (a_eq - 99.0) / stepper.theta, rel=1e-15)
    for h in (1e-6, 1e-8):
        xh, vh, ah = stepper.step(h, m, c, k, x, v, a, f)
        assert abs(ah[0] - a0[0]) < 1e3 * h * abs(a0[0]) and abs(vh[0] - v0[0]) < 1e3 * h


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_the_equation_of_motion_holds_at_the_collocation_time(stepper):
    """The defining property of one step, written out here: with tau = theta h, the
    acceleration a_tau = a + theta (a1 - a) and the Newmark expansions of x and v to t + tau
    from (x, v, a) satisfy M a_tau + C v_tau + K x_tau = f_tau (for Newmark, tau = h and it is
    the equation at the step's end), dense 2-DOF matrices and all."""
    m = np.array([[2.0, 0.3], [0.3, 1.0]])
    c = np.array([[0.4, -0.1], [-0.1, 0.2]])
    k = np.array([[50.0, -20.0], [-20.0, 30.0]])
    x, v, a, f = np.array([0.1, -0.2]), np.array([0.3, 0.5]), np.array([1.0, -2.0]), np.array([4.0, -1.0])
    h = 0.05
    x1, v1, a1 = stepper.step(h, m, c, k, x, v, a, f)
    th, b, g = stepper.theta, stepper.beta, stepper.gamma
    tau = th * h
    a_tau = a + th * (a1 - a)
    x_tau = x + tau * v + tau**2 * ((0.5 - b) * a + b * a_tau)
    v_tau = v + tau * ((1.0 - g) * a + g * a_tau)
    np.testing.assert_allclose(m @ a_tau + c @ v_tau + k @ x_tau, f, rtol=1e-13, atol=1e-13)
    # and the end state is the Newmark expansion over h with a1
    np.testing.assert_allclose(x1, x + h * v + h**2 * ((0.5 - b) * a + b * a1), rtol=1e-14)
    np.testing.assert_allclose(v1, v + h * ((1.0 - g) * a + g * a1), rtol=1e-14)


def test_bad_parameters_named():
    with pytest.raises(ValueError, match="theta"):
        Stepper.wilson(0.5)
    with pytest.raises(ValueError, match="integrator"):
        make_stepper("euler")
