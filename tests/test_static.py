"""Exact static influence lines against closed forms, the three-moment equation, reciprocity and
the modal static limit; the static reference of the magnification factors (StaticReference)
against them, the closed form and a brute-force search of the monitor crossings."""
import numpy as np
import pytest

from vbi_kernels.bridge.beam import Beam
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.modal import travel
from vbi_kernels.bridge.static import StaticReference, influence_lines, static_response

from reference_beams import three_moment

L, EI = 24.0, 3.0e9
A = np.linspace(0.0, L, 49)  # load positions, including the supports
# Closed forms are met to round-off (measured <= 5e-15 of the largest value): tolerance 2e-14.
TOL = 2e-14


def test_simply_supported_midspan_deflection_and_moment():
    beam = Beam.uniform(L, EI, 8e3)
    w, M = influence_lines(beam, [L / 2], A)
    a = np.minimum(A, L - A)  # symmetric about mid-span
    np.testing.assert_allclose(w[0], -a * (3 * L ** 2 - 4 * a ** 2) / (48 * EI), rtol=TOL, atol=1e-30)
    np.testing.assert_allclose(M[0], a / 2, rtol=TOL, atol=1e-30)
    assert w.shape == M.shape == (1, A.size)


def test_simply_supported_response_everywhere():
    beam = Beam.uniform(L, EI, 8e3)
    x = np.linspace(0.0, L, 31)
    w, M = influence_lines(beam, x, A)
    X, a = x[:, None], A[None, :]
    b = L - a
    left = X <= a  # section left of the load
    w_ex = np.where(left, -b * X * (L ** 2 - b ** 2 - X ** 2), -a * (L - X) * (L ** 2 - a ** 2 - (L - X) ** 2)) / (6 * EI * L)
    M_ex = np.where(left, b * X, a * (L - X)) / L
    np.testing.assert_allclose(w, w_ex, rtol=0, atol=TOL * np.abs(w_ex).max())
    np.testing.assert_allclose(M, M_ex, rtol=0, atol=TOL * np.abs(M_ex).max())


def test_propped_cantilever():
    """Clamped at x = 0, pinned at x = L: R_B = a^2 (3L - a)/(2 L^3) per unit load."""
    beam = Beam.uniform(L, EI, 8e3, "clamped", "pinned")
    x = np.array([0.0, 5.0, 13.0, L])
    w, M = influence_lines(beam, x, A)
    X, a = x[:, None], A[None, :]
    R_B = a ** 2 * (3 * L - a) / (2 * L ** 3)
    M_ex = R_B * (L - X) - np.maximum(a - X, 0.0)
    cant = np.where(X <= a, X ** 2 * (3 * a - X), a ** 2 * (3 * X - a)) / (6 * EI)  # tip-free cantilever
    w_ex = -(cant - R_B * X ** 2 * (3 * L - X) / (6 * EI))
    np.testing.assert_allclose(M, M_ex, rtol=0, atol=TOL * L)
    np.testing.assert_allclose(M[0], -A * (L - A) * (2 * L - A) / (2 * L ** 2), rtol=0, atol=TOL * L)
    np.testing.assert_allclose(w, w_ex, rtol=0, atol=TOL * np.abs(w_ex).max())


def test_two_unequal_spans_support_moment_three_moment_equation():
    l1, l2, EI1, EI2 = 20.0, 32.0, 2e9, 5e9
    beam = Beam((l1, l2), (EI1, EI2), (8e3, 9e3))
    a = np.linspace(0.0, l1, 21)
    _, M = influence_lines(beam, [l1], a)
    # 2 M_B (l1/EI1 + l2/EI2) = -a (l1^2 - a^2)/(l1 EI1) per unit load in span 1
    M_B = -a * (l1 ** 2 - a ** 2) / (2 * l1 * EI1 * (l1 / EI1 + l2 / EI2))
    np.testing.assert_allclose(M[0], M_B, rtol=0, atol=TOL * l1)
    _, M_mid = influence_lines(beam, [l1 / 2], [l1 / 2])  # load at mid-span 1
    np.testing.assert_allclose(M_mid[0, 0], l1 / 4 + M_B[10] / 2, rtol=TOL)


def test_overhang_tip():
    """Overhang c on a simply supported span l: tip deflection c^2 (c + l)/(3 EI)."""
    c, l = 6.0, 20.0
    beam = Beam.uniform((c, l), EI, 8e3, "free", "pinned")
    w, M = influence_lines(beam, [0.0, c, c + l / 2], [0.0])
    np.testing.assert_allclose(w[0, 0], -c ** 2 * (c + l) / (3 * EI), rtol=TOL)
    np.testing.assert_allclose(M[:, 0], [0.0, -c, -c / 2], rtol=TOL, atol=TOL * c)
    assert w[1, 0] == pytest.approx(0.0, abs=1e-20)  # the support does not move


THREE = Beam((18.0, 30.0, 24.0), (9e9, 1.8e10, 1.2e10), (9e3, 1.3e4, 1.1e4), "pinned", "clamped")


def test_maxwell_reciprocity_and_static_response_is_the_sum():
    x = np.array([3.0, 18.0, 25.0, 48.0, 60.0, 72.0])
    w, M = influence_lines(THREE, x, x)
    np.testing.assert_allclose(w, w.T, rtol=0, atol=TOL * np.abs(w).max())
    rng = np.random.default_rng(3)
    xl, P = rng.uniform(0, THREE.length, 7), rng.uniform(1e4, 1e5, 7)
    ws, Ms = static_response(THREE, xl, P, x)
    wi, Mi = influence_lines(THREE, x, xl)
    np.testing.assert_allclose(ws, wi @ P, rtol=1e-14)
    np.testing.assert_allclose(Ms, Mi @ P, rtol=1e-14)
    assert ws.shape == Ms.shape == (6,)
    wt, Mt = three_moment(THREE.spans, THREE.EI, ("pinned", "clamped"), x, xl)
    np.testing.assert_allclose(ws, wt @ P, rtol=0, atol=TOL * np.abs(wt @ P).max())
    np.testing.assert_allclose(Ms, Mt @ P, rtol=0, atol=TOL * np.abs(Mt @ P).max())


@pytest.mark.parametrize("ends", [("pinned", "clamped"), ("clamped", "clamped"), ("pinned", "pinned")])
def test_three_spans_everywhere_against_the_three_moment_equation(ends):
    """Unequal spans and EI: w and M at 40 points for 145 load positions (measured 2.5e-15)."""
    beam = Beam(THREE.spans, THREE.EI, THREE.rhoA, *ends)
    x_e = np.unique(np.r_[np.linspace(0.0, beam.length, 37), 3.0, 25.0, 60.0])
    x_l = np.linspace(0.0, beam.length, 145)
    w, M = influence_lines(beam, x_e, x_l)
    wt, Mt = three_moment(beam.spans, beam.EI, ends, x_e, x_l)
    np.testing.assert_allclose(w, wt, rtol=0, atol=TOL * np.abs(wt).max())
    np.testing.assert_allclose(M, Mt, rtol=0, atol=TOL * np.abs(Mt).max())


def test_modal_static_limit_converges_to_the_influence_line():
    x_e = np.array([9.0, 33.0, 55.0])
    x_l = np.linspace(0.0, THREE.length, 145)
    w, M = influence_lines(THREE, x_e, x_l)
    EI_e = np.array([9e9, 1.8e10, 1.2e10])
    errors = []
    for n in (20, 80, 160):
        modes = modal_basis(THREE, n)
        phi_e, dd_e = modes.shapes(x_e, derivs=(0, 2))
        phi_l, = modes.shapes(x_l, derivs=(0,))
        # unit downward load: q_i = -Phi_i(x_l)/k_i
        w_n = -(phi_e / modes.stiffness[:, None]).T @ phi_l
        M_n = -(EI_e * dd_e / modes.stiffness[:, None]).T @ phi_l
        errors.append((np.abs(w_n - w).max() / np.abs(w).max(), np.abs(M_n - M).max() / np.abs(M).max()))
    errors = np.array(errors)
    assert errors[-1, 0] < 5e-6 and errors[-1, 1] < 2e-2
    # to this limit and at the expected rates: deflection ~ n^-3, moment ~ n^-1
    assert errors[1, 0] / errors[2, 0] > 5 and errors[1, 1] / errors[2, 1] > 1.7


def test_loads_off_the_bridge_and_vectorisation():
    x_l = np.linspace(-5.0, THREE.length + 5.0, 100001)
    w, M = influence_lines(THREE, [20.0, 50.0], x_l)
    assert w.shape == M.shape == (2, x_l.size)
    off = (x_l < 0) | (x_l > THREE.length)
    assert np.all(w[:, off] == 0) and np.all(M[:, off] == 0)
    assert np.all(np.isfinite(w)) and np.all(np.isfinite(M))
    on = np.flatnonzero(~off)[::1000]
    wt, Mt = three_moment(THREE.spans, THREE.EI, ("pinned", "clamped"), [20.0, 50.0], x_l[on])
    np.testing.assert_allclose(w[:, on], wt, rtol=0, atol=TOL * np.abs(wt).max())
    np.testing.assert_allclose(M[:, on], Mt, rtol=0, atol=TOL * np.abs(Mt).max())


@pytest.mark.parametrize("call, field", [
    (lambda: influence_lines(THREE, [-1.0], [1.0]), "x_eval"),
    (lambda: influence_lines(THREE, [THREE.length + 1.0], [1.0]), "x_eval"),
    (lambda: influence_lines(THREE, [1.0], [np.nan]), "x_load"),
    (lambda: static_response(THREE, [1.0, 2.0], [1.0], [3.0]), "loads"),
    (lambda: static_response(THREE, [1.0], [np.inf], [3.0]), "loads"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ParameterError) as err:
        call()
    assert err.value.field == field


# -- StaticReference: the static reference at fixed monitors ------------------------------
MONITORS = (9.0, 33.0, 48.0, 55.0)   # a mid-span, an inner support, others


def test_static_reference_response_is_the_sum_of_influence_lines():
    ref = StaticReference(THREE, MONITORS)
    x = np.array([-4.0, 3.0, 18.0, 47.0, 71.9, THREE.length + 0.5])
    P = np.array([7e4, 1e5, 2e5, 1.5e5, 9e4, 3e5])
    w, M = ref.response(x, P)
    wi, Mi = influence_lines(THREE, MONITORS, x)
    np.testing.assert_allclose(w, wi @ P, rtol=1e-14)
    np.testing.assert_allclose(M, Mi @ P, rtol=1e-14)
    assert w.shape == M.shape == (4,)
    # the axles off the deck carry nothing
    w_on, M_on = ref.response(x[1:-1], P[1:-1])
    np.testing.assert_allclose(w, w_on, rtol=1e-15)
    np.testing.assert_allclose(M, M_on, rtol=1e-15)
    assert ref.monitors == MONITORS
    # no monitors: empty responses
    empty = StaticReference(THREE, ())
    assert empty.response(x, P)[0].shape == (0,) and empty.step_extremes(x, P, P, 1.0, P)[1].shape == (0,)


def test_step_extremes_of_one_axle_crossing_mid_span_is_the_closed_form():
    """One axle crossing the mid-span of a simple span inside the step: W l^3/48EI and W l/4
    (to rounding), though neither step end is at the mid-span."""
    beam, W = Beam.uniform(L, EI, 8e3), 1.7e5
    ref = StaticReference(beam, (L / 2,))
    for x0, v0, a0, h in ((11.0, 20.0, 0.0, 0.1), (10.0, 30.0, -40.0, 0.2), (12.9, -8.0, 0.0, 0.2),
                          (8.0, 0.0, 100.0, 0.5)):
        w_min, M_max = ref.step_extremes([x0], [v0], [a0], h, [W])
        np.testing.assert_allclose(w_min, -W * L ** 3 / (48 * EI), rtol=1e-14)
        np.testing.assert_allclose(M_max, W * L / 4, rtol=1e-14)
        w_end, M_end = ref.response([travel(x0, v0, a0, h)], [W])
        assert w_end[0] > w_min[0] * (1 - 1e-3) and M_end[0] < M_max[0] * (1 - 1e-3)
        w, M, w_lo, M_hi = ref.step_response([x0], [v0], [a0], h, [W])
        assert (w, M) == (w_end, M_end) and (w_lo, M_hi) == (w_min, M_max)
        # a fine sampling of the step comes close to them, never beyond
        s = np.linspace(0.0, h, 20001)
        wg, Mg = influence_lines(beam, [L / 2], travel(x0, v0, a0, s))
        assert w_min[0] <= W * wg.min() <= w_min[0] * (1 - 1e-6)
        assert M_max[0] * (1 - 1e-3) <= W * Mg.max() <= M_max[0]
    # a step that does not reach the mid-span: just the end
    w_min, M_max = ref.step_extremes([2.0], [20.0], [0.0], 0.1, [W])
    w_end, M_end = ref.response([4.0], [W])
    np.testing.assert_array_equal(w_min, np.minimum(w_end, ref.response([4.0], [W])[0]))
    np.testing.assert_array_equal(M_max, M_end)
    # h = 0: the response at x0
    np.testing.assert_array_equal(ref.step_extremes([L / 2 - 1.0], [20.0], [3.0], 0.0, [W])[1],
                                  ref.response([L / 2 - 1.0], [W])[1])


def _crossings_by_bisection(x0, v0, a0, h, monitors, n=4001):
    """Every s in (0, h] at which an axle passes a monitor: sign changes of x(s) - xm on a
    fine grid, refined by bisection (no quadratic formula)."""
    s = np.linspace(0.0, h, n)
    found = []
    for i in range(len(x0)):
        for xm in monitors:
            f = travel(x0[i], v0[i], a0[i], s) - xm
            for j in np.flatnonzero((f[:-1] < 0) != (f[1:] < 0)):
                lo, hi = s[j], s[j + 1]
                for _ in range(200):
                    mid = 0.5 * (lo + hi)
                    if mid in (lo, hi):
                        break
                    if (travel(x0[i], v0[i], a0[i], mid) - xm < 0) == (f[j] < 0):
                        lo = mid
                    else:
                        hi = mid
                found.append(hi)
    return np.array(found)


@pytest.mark.parametrize("seed", range(6))
def test_step_extremes_against_brute_force(seed):
    """Random steps of three axles (braking ones turn back inside the step and cross a
    monitor twice; some enter or leave the deck): the extremes over the end and the
    crossings found by bisection on a fine grid, with the influence lines directly."""
    rng = np.random.default_rng(seed)
    ref = StaticReference(THREE, MONITORS)
    crossings = 0
    W = rng.uniform(5e4, 2e5, 3)
    steps, lowest, largest = [], np.inf, -np.inf
    for _ in range(30):
        x0 = rng.uniform(-3.0, THREE.length + 3.0, 3)
        v0 = rng.uniform(-30.0, 60.0, 3)
        a0 = rng.choice([0.0, 1.0, -1.0], 3) * rng.uniform(0.0, 400.0, 3)
        h = rng.uniform(0.01, 0.3)
        steps.append((x0, v0, a0, h))
        w_min, M_max = ref.step_extremes(x0, v0, a0, h, W)
        s = np.concatenate([[h], _crossings_by_bisection(x0, v0, a0, h, MONITORS)])
        X = travel(x0[None, :], v0[None, :], a0[None, :], s[:, None])
        wi, Mi = influence_lines(THREE, MONITORS, X.ravel())
        w_bf = (wi.reshape(4, *X.shape) * W).sum(-1).min(axis=1)
        M_bf = (Mi.reshape(4, *X.shape) * W).sum(-1).max(axis=1)
        scale_w, scale_M = np.abs(w_bf).max() + 1e-30, np.abs(M_bf).max() + 1e-30
        np.testing.assert_allclose(w_min, w_bf, rtol=0, atol=1e-12 * scale_w)
        np.testing.assert_allclose(M_max, M_bf, rtol=0, atol=1e-12 * scale_M)
        assert ref.instants(x0, v0, a0, h).shape[0] == s.size
        crossings += s.size - 1
        lowest, largest = np.minimum(lowest, w_bf), np.maximum(largest, M_bf)
    assert crossings >= 5
    # all the steps at once (a solver asking at the end of a run), a few rows per chunk
    x0, v0, a0, h = (np.array(column) for column in zip(*steps))
    w_all, M_all = ref.extremes_over(x0, v0, a0, h, W, chunk=7)
    np.testing.assert_allclose(w_all, lowest, rtol=0, atol=1e-12 * np.abs(lowest).max())
    np.testing.assert_allclose(M_all, largest, rtol=0, atol=1e-12 * np.abs(largest).max())


def test_instants_take_both_roots_of_a_braking_axle():
    ref = StaticReference(THREE, (19.5,))
    # from 19 m at 10 m/s braking at 50 m/s^2: over 19.5 at s = 0.2 -+ 0.1414, back at 19 at s = 0.4
    X = ref.instants([19.0], [10.0], [-50.0], 0.4)
    assert X.shape == (3, 1) and X[0, 0] == pytest.approx(19.0, abs=1e-12)
    np.testing.assert_array_equal(X[1:, 0], [19.5, 19.5])   # the crossing axle on the point itself
    assert ref.instants([19.0], [10.0], [-50.0], 0.1).shape == (2, 1)     # only the first inside
    assert ref.instants([19.0], [1.0], [-50.0], 0.4).shape == (1, 1)      # turns back before it
    assert ref.instants([19.5], [10.0], [0.0], 0.4).shape == (1, 1)       # on it at s = 0: not inside
    assert ref.instants([19.0], [0.0], [0.0], 0.4).shape == (1, 1)        # standing still
    assert ref.instants([19.0], [5.0], [0.0], 0.1).shape == (2, 1)        # reaching it at s = h
    assert ref.instants([20.0], [-5.0], [0.0], 0.1).shape == (2, 1)       # backwards
    assert ref.instants([19.0], [0.0], [100.0], 0.1).shape == (2, 1)      # from standstill


def test_static_reference_bad_input_names_the_field():
    for call, field in ((lambda: StaticReference(THREE, (-1.0,)), "monitors"),
                        (lambda: StaticReference(THREE, (np.nan,)), "monitors"),
                        (lambda: StaticReference(THREE, (5.0,)).response([1.0, 2.0], [1.0]), "loads"),
                        (lambda: StaticReference(THREE, (5.0,)).response([1.0], [np.inf]), "loads"),
                        (lambda: StaticReference(THREE, (5.0,)).response([np.nan], [1.0]), "x_load")):
        with pytest.raises(ParameterError) as err:
            call()
        assert err.value.field == field
