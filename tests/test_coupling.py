"""The fixed-point accelerators alone, on problems with known solutions."""
import numpy as np
import pytest

from master.coupling import IQNILS, Aitken


def solve(acc, H, x0, tol=1e-12, maxit=100):
    x = x0
    for k in range(1, maxit + 1):
        hx = H(x)
        if np.max(np.abs(hx - x)) < tol:
            return x, k
        x = acc.next(x, hx)
    raise AssertionError("no convergence")


def linear_map(n, gain, seed=0):
    """H(x) = A x + b with spectral radius ``gain`` (> 1: plain iteration diverges)."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = Q @ np.diag(np.linspace(-gain, 0.5 * gain, n)) @ Q.T
    b = rng.normal(size=n)
    return (lambda x: A @ x + b), np.linalg.solve(np.eye(n) - A, b)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_iqn_ils_solves_linear_problem_in_n_plus_two_passes(n):
    H, exact = linear_map(n, gain=3.0)
    acc = IQNILS(reuse=0)
    acc.new_window()
    x, passes = solve(acc, H, np.zeros(n))
    # n + 1 secant pairs span the space: the exact solution, up to round-off (measured 2.2e-15)
    np.testing.assert_allclose(x, exact, rtol=0, atol=5e-14)
    assert passes <= n + 2


def test_iqn_ils_reuse_makes_next_windows_fast():
    """A slowly changing linear map (like consecutive time steps), each window started from
    the last solution: reusing past windows converges in a few passes, without reuse in n + 2."""
    acc, plain = IQNILS(reuse=4), IQNILS(reuse=0)
    passes, plain_passes, x = [], [], np.zeros(6)
    for step in range(10):
        H, exact = linear_map(6, gain=2.5 + 0.001 * step, seed=0)
        acc.new_window()
        plain.new_window()
        plain_passes.append(solve(plain, H, x, tol=1e-10)[1])
        x, k = solve(acc, H, x, tol=1e-10)
        # |x - x*| <= |(I - A)^-1| |H(x) - x| <= 4 sqrt(6) 1e-10 (eigenvalues of A: -2.5 .. 1.25)
        np.testing.assert_allclose(x, exact, rtol=0, atol=1e-9)
        passes.append(k)
    assert max(passes[3:]) <= 6 and np.mean(passes[3:]) < 0.7 * np.mean(plain_passes[3:]), (passes, plain_passes)


def test_aitken_converges_where_plain_iteration_diverges():
    H, exact = linear_map(1, gain=4.0)
    x = np.zeros(1)
    for _ in range(5):   # plain fixed point blows up
        x = H(x)
    assert abs(x[0]) > 100 * abs(exact[0])
    acc = Aitken()
    acc.new_window()
    x, passes = solve(acc, H, np.zeros(1))
    # one dimension, linear: the second pass's secant step is exact, the third confirms it
    np.testing.assert_allclose(x, exact, rtol=1e-14)
    assert passes == 3


def test_accelerators_on_a_nonlinear_map():
    H = lambda x: np.array([np.cos(x[0]) * 2.0 - x[1], 0.5 * np.sin(x[1]) + 1.0])  # noqa: E731
    # the fixed point by Newton's method on H(x) - x = 0, with the Jacobian by hand
    ref = np.zeros(2)
    for _ in range(50):
        J = np.array([[-2.0 * np.sin(ref[0]) - 1.0, -1.0], [0.0, 0.5 * np.cos(ref[1]) - 1.0]])
        ref = ref - np.linalg.solve(J, H(ref) - ref)
    assert np.abs(H(ref) - ref).max() < 1e-15
    class Plain:          # x <- H(x): 47 passes here
        def next(self, x, hx):
            return hx
    _, plain = solve(Plain(), H, np.zeros(2), tol=1e-11, maxit=200)
    for acc, most in ((IQNILS(reuse=0), 12), (Aitken(), 20)):     # measured 10 and 17 passes
        acc.new_window()
        x, passes = solve(acc, H, np.zeros(2), tol=1e-11)
        assert passes <= most < plain / 2
        # |x - x*| <= |(I - J)^-1| |H(x) - x| (max norms; |(I - J)^-1| = 1.19 at x*; measured 8.6e-12, 2.7e-15)
        np.testing.assert_allclose(x, ref, rtol=0, atol=1.5 * np.abs(H(x) - x).max() + 1e-15)
