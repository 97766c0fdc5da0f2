"""Exact static influence lines against closed forms, the three-moment equation, reciprocity and
the modal static limit."""
import numpy as np
import pytest

from vbi_kernels.bridge.beam import Beam
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.static import influence_lines, static_response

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
