"""Exact beam frequencies and mode shapes against closed forms, tables and a fine FE model."""
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad
from scipy.optimize import brentq

from vbi_kernels.bridge.beam import (Beam, clamped_member_count, count_below, dynamic_stiffness,
                             natural_frequencies)
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.modes import mass_matrix, modal_basis, stiffness_matrix

L1, EI1, RHOA1 = 25.0, 3.2e9, 7.5e3  # one span, deliberately not unit values
N_SINGLE = 6


def lam_of(beam, omega, span=0):
    """lambda = l (omega^2 rhoA / EI)^(1/4) of one span."""
    return beam.spans[span] * (np.asarray(omega) ** 2 * beam.rhoA[span] / beam.EI[span]) ** 0.25


def omega_of(lam, l=L1, EI=EI1, rhoA=RHOA1):
    return lam ** 2 * np.sqrt(EI / (rhoA * l ** 4))


# --- closed forms of one span (characteristic equations in overflow-free form) -----------
CHARACTERISTIC = {  # f(lam), approximate root i (i = 1, 2, ...)
    ("clamped", "clamped"): (lambda x: np.cos(x) - 1 / np.cosh(x), lambda i: (i + 0.5) * np.pi),
    ("clamped", "pinned"): (lambda x: np.sin(x) - np.cos(x) * np.tanh(x), lambda i: (i + 0.25) * np.pi),
    ("clamped", "free"): (lambda x: np.cos(x) + 1 / np.cosh(x), lambda i: (i - 0.5) * np.pi),
}


def closed_lambdas(ends, n):
    if ends == ("pinned", "pinned"):
        return np.pi * np.arange(1, n + 1)
    f, guess = CHARACTERISTIC[ends]
    return np.array([brentq(f, guess(i) - 0.5, guess(i) + 0.5, xtol=1e-15, rtol=1e-15)
                     for i in range(1, n + 1)])


def closed_shape(ends, lam, xi, k):
    """k-th xi-derivative of the classical clamped-left shape, not normalised.

    Phi = cosh - cos - sigma (sinh - sin); cosh - sigma sinh is rewritten with exponentials
    so that nothing cancels at large lam.
    """
    if ends == ("pinned", "pinned"):
        return lam ** k * np.sin(lam * xi + k * np.pi / 2)
    e, s, c = np.exp(-lam), np.sin(lam), np.cos(lam)
    if ends == ("clamped", "free"):   # sigma = (cosh + cos)/(sinh + sin)
        den = 1 - e * e + 2 * e * s
        sigma, one_minus = (1 + e * e + 2 * e * c) / den, (-e + s - c)
    else:                             # sigma = (cosh - cos)/(sinh - sin)
        den = 1 - e * e - 2 * e * s
        sigma, one_minus = (1 + e * e - 2 * e * c) / den, (-e - s + c)
    grow = one_minus * 2 * np.exp(-lam * (1 - xi)) / den          # (1 - sigma) e^{lam xi}
    hyper = 0.5 * (grow + (-1) ** k * (1 + sigma) * np.exp(-lam * xi))
    return lam ** k * (hyper - np.cos(lam * xi + k * np.pi / 2) + sigma * np.sin(lam * xi + k * np.pi / 2))


@pytest.mark.parametrize("ends", [("pinned", "pinned"), ("clamped", "clamped"),
                                  ("clamped", "pinned"), ("clamped", "free")], ids="-".join)
def test_single_span_frequencies_and_shapes_match_closed_forms(ends):
    beam = Beam.uniform(L1, EI1, RHOA1, *ends)
    lam = closed_lambdas(ends, N_SINGLE)
    modes = modal_basis(beam, N_SINGLE)
    np.testing.assert_allclose(modes.omega, omega_of(lam), rtol=1e-9, atol=0)
    if ends == ("pinned", "pinned"):  # the bisection reaches full precision
        np.testing.assert_allclose(modes.omega, omega_of(lam), rtol=1e-14, atol=0)
    x = np.linspace(0.0, L1, 301)
    got = modes.shapes(x, derivs=(0, 1, 2, 3))
    for i in range(N_SINGLE):
        # normalise the closed form to int Phi^2 dx = l/2 (half the mass of a uniform span)
        norm2 = quad(lambda t: closed_shape(ends, lam[i], t, 0) ** 2, 0, 1, limit=200,
                     epsabs=0, epsrel=1e-13)[0]
        scale = np.sqrt(0.5 / norm2)
        for k in range(4):
            want = scale * closed_shape(ends, lam[i], x / L1, k) / L1 ** k
            err = np.max(np.abs(got[k][i] - want)) / np.max(np.abs(want))
            assert err <= 1e-9, (ends, i, k, err)
    if ends == ("pinned", "pinned"):  # exactly sin(i pi x / l)
        np.testing.assert_allclose(got[0], np.sin(np.outer(np.arange(1, N_SINGLE + 1), np.pi * x / L1)),
                                   rtol=0, atol=1e-12)


TABLES = {  # lambda_i * l_span, closed forms of equal-span beams (docs/readings.md, Reference values)
    (2, "pinned"): [3.1416, 3.9266, 6.2832, 7.0686, 9.4248, 10.2102],
    (3, "pinned"): [3.1416, 3.5564, 4.2975, 6.2832, 6.7076, 7.4295],
    (4, "pinned"): [3.1416, 3.3932, 3.9266, 4.4633, 6.2832, 6.5454],
    (2, "clamped"): [3.9266, 4.7300, 7.0686, 7.8532],
}


@pytest.mark.parametrize("n_spans, ends", list(TABLES), ids=lambda v: str(v))
def test_equal_span_beams_match_tables(n_spans, ends):
    beam = Beam.uniform((30.0,) * n_spans, 2.5e10, 1.2e4, ends, ends)
    table = np.array(TABLES[(n_spans, ends)])
    omega = natural_frequencies(beam, len(table))
    np.testing.assert_allclose(lam_of(beam, omega), table, rtol=0, atol=1e-4)


def fe_frequencies(spans, EI, rhoA, per_m, n):
    """Hermite-cubic, consistent-mass FE of the pinned multi-span beam: first n omega."""
    n_el = [int(round(l * per_m)) for l in spans]
    n_dof = 2 * (sum(n_el) + 1)
    K, M = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    e, supports = 0, [0]
    for l, E, m, ne in zip(spans, EI, rhoA, n_el):
        h = l / ne
        k = E / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                   [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        mm = m * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                     [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
        for j in range(ne):
            s = slice(2 * (e + j), 2 * (e + j) + 4)
            K[s, s] += k
            M[s, s] += mm
        e += ne
        supports.append(e)
    keep = np.setdiff1d(np.arange(n_dof), 2 * np.array(supports))
    w2 = scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True,
                           subset_by_index=[0, n - 1])
    return np.sqrt(w2)


def test_unequal_spans_and_sections_match_fine_finite_elements():
    spans, EI, rhoA = (20.0, 30.0, 25.0), (8e9, 1.6e10, 1.1e10), (9e3, 1.3e4, 1.05e4)
    exact = natural_frequencies(Beam(spans, EI, rhoA), 6)
    coarse, fine = (fe_frequencies(spans, EI, rhoA, per_m, 6) for per_m in (1, 2))
    np.testing.assert_allclose(exact, fine, rtol=1e-6)
    # FE converges as h^4: Richardson extrapolation tightens the check by ~1000
    np.testing.assert_allclose(exact, fine + (fine - coarse) / 15, rtol=2e-8)


ORTHO_CASES = {
    "unequal-pinned-clamped": Beam((18.0, 31.0, 24.0, 27.0), (9e9, 2.1e10, 1.4e10, 1.2e10),
                                   (8e3, 1.4e4, 1.1e4, 1.0e4), "pinned", "clamped"),
    "overhangs": Beam((6.0, 28.0, 9.0), (1.0e10, 1.6e10, 1.2e10), (9e3, 1.2e4, 1.0e4), "free", "free"),
    "overhang-clamped": Beam((7.0, 22.0), (1.0e10, 1.3e10), (9e3, 1.1e4), "free", "clamped"),
}


@pytest.mark.parametrize("name", list(ORTHO_CASES))
def test_modes_are_orthogonal_and_normalised(name):
    beam = ORTHO_CASES[name]
    modes = modal_basis(beam, 30)
    for G in (mass_matrix(modes), stiffness_matrix(modes)):
        d = np.sqrt(np.diag(G))
        off = G / np.outer(d, d) - np.eye(modes.n)
        assert np.max(np.abs(off)) <= 1e-10, name
    half_mass = 0.5 * np.dot(beam.rhoA, beam.spans)
    np.testing.assert_allclose(modes.mass, half_mass, rtol=1e-12)
    np.testing.assert_allclose(np.diag(mass_matrix(modes, quad_points=400)), half_mass, rtol=1e-12)
    np.testing.assert_allclose(modes.stiffness, modes.omega ** 2 * modes.mass, rtol=1e-10)


COUNT_CASES = {**ORTHO_CASES,
               "two-clamped (det-D poles)": Beam.uniform((30.0, 30.0), 2.5e10, 1.2e4, "clamped", "clamped"),
               "three-pinned": Beam.uniform((30.0, 30.0, 30.0), 2.5e10, 1.2e4),
               "cantilever": Beam.uniform(12.0, 1e9, 5e3, "clamped", "free"),
               # roots within ~e^-lam of member clamped-clamped poles (free ends act like clamps)
               "unit cantilever": Beam.uniform(1.0, 1.0, 1.0, "free", "clamped"),
               "equal spans clamped-free": Beam.uniform((25.0, 25.0), 1e10, 1e4, "clamped", "free"),
               "equal spans free-free": Beam.uniform((25.0,) * 4, 1e10, 1e4, "free", "free")}


@pytest.mark.parametrize("name", list(COUNT_CASES))
def test_count_neither_misses_nor_doubles_roots(name):
    beam = COUNT_CASES[name]
    n = 60
    omega = natural_frequencies(beam, n)
    assert np.all(np.diff(omega) > 0)
    i = np.arange(1, n + 1)
    np.testing.assert_array_equal(count_below(beam, omega * (1 - 1e-9)), i - 1)
    np.testing.assert_array_equal(count_below(beam, omega * (1 + 1e-9)), i)
    assert count_below(beam, 0.0) == 0
    assert isinstance(count_below(beam, float(omega[3])), int)


def test_cantilever_roots_next_to_member_poles_to_full_precision():
    """Clamped-free roots tend to the clamped-clamped poles: (i - 1/2) pi both."""
    beam = COUNT_CASES["unit cantilever"]
    lam = np.sqrt(natural_frequencies(beam, 60))
    np.testing.assert_allclose(lam, closed_lambdas(("clamped", "free"), 60), rtol=5e-15)


def test_two_clamped_spans_catch_the_det_poles():
    """lam l = 4.7300 and 7.8532 are member clamped-clamped roots, where det D has a pole."""
    beam = COUNT_CASES["two-clamped (det-D poles)"]
    omega = natural_frequencies(beam, 4)
    cc = closed_lambdas(("clamped", "clamped"), 2)
    np.testing.assert_allclose(lam_of(beam, omega[[1, 3]]), cc, rtol=1e-12)
    assert clamped_member_count(beam, omega[1] * (1 + 1e-9)) == 2  # both spans at once
    assert clamped_member_count(beam, omega[1] * (1 - 1e-9)) == 0


def test_static_limit_of_dynamic_stiffness_is_the_stiffness_matrix():
    beam = Beam((20.0, 30.0), (8e9, 1.6e10), (9e3, 1.3e4), "free", "pinned")
    # free DOFs: w0, theta0, theta1, theta2
    K = np.zeros((6, 6))
    for j, (l, E) in enumerate(zip(beam.spans, beam.EI)):
        K[2 * j:2 * j + 4, 2 * j:2 * j + 4] += E / l ** 3 * np.array(
            [[12, 6 * l, -12, 6 * l], [6 * l, 4 * l * l, -6 * l, 2 * l * l],
             [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l * l, -6 * l, 4 * l * l]])
    keep = [0, 1, 3, 5]
    np.testing.assert_allclose(dynamic_stiffness(beam, 0.0), K[np.ix_(keep, keep)], rtol=1e-13, atol=1e-3)
    D = dynamic_stiffness(beam, np.array([3.0, 40.0, 900.0]))
    assert D.shape == (3, 4, 4)
    np.testing.assert_allclose(D, np.swapaxes(D, 1, 2), rtol=1e-14)
    # small omega: D = K - omega^2 M_consistent + O(omega^4); check the omega^2 term
    for l, E, m in zip(beam.spans, beam.EI, beam.rhoA):
        single = Beam.uniform(l, E, m, "pinned", "pinned")
        w = (0.05 / l) ** 2 * np.sqrt(E / m)  # lambda = 0.05: the series branch
        slope = (dynamic_stiffness(single, w) - dynamic_stiffness(single, 0.0)) / w ** 2
        want = -m * l / 420 * np.array([[4 * l * l, -3 * l * l], [-3 * l * l, 4 * l * l]])
        np.testing.assert_allclose(slope, want, rtol=1e-5)


def test_frequency_functions_survive_large_lambda():
    beam = Beam.uniform(10.0, 1.0, 1.0)  # lam = pi i exactly at the roots
    for i in (500, 2000, 4000):
        w_mid = omega_of((i + 0.5) * np.pi, 10.0, 1.0, 1.0)
        assert count_below(beam, w_mid) == i
        D = dynamic_stiffness(beam, w_mid)
        assert np.all(np.isfinite(D))
    three = Beam.uniform((10.0, 10.0, 10.0), 1.0, 1.0)  # three roots per pi of lam
    assert count_below(three, omega_of(1000.5 * np.pi, 10.0, 1.0, 1.0)) == 3000


def test_fifty_modes_of_three_spans_are_finite_and_continuous():
    beam = Beam((20.0, 30.0, 25.0), (8e9, 1.6e10, 1.1e10), (9e3, 1.3e4, 1.05e4))
    modes = modal_basis(beam, 50)
    x = np.linspace(0, beam.length, 2001)
    vals = modes.shapes(x, derivs=(0, 1, 2, 3))
    assert all(np.all(np.isfinite(v)) for v in vals)
    assert np.all(np.isfinite(modes.omega)) and np.all(np.diff(modes.omega) > 0)
    np.testing.assert_allclose(modes.stiffness, modes.omega ** 2 * modes.mass, rtol=1e-10)
    # supports: W = 0; across inner supports W, W' and EI W'' are continuous
    nodes = beam.nodes
    phi0, = modes.shapes(nodes, derivs=(0,))
    assert np.max(np.abs(phi0)) <= 1e-10
    eps = 1e-9
    beta_max = modes.omega[-1] ** 0.5 * max((m / e) ** 0.25 for m, e in zip(beam.rhoA, beam.EI))
    for j in (1, 2):
        left = modes.shapes([nodes[j] - eps], derivs=(0, 1, 2))
        right = modes.shapes([nodes[j] + eps], derivs=(0, 1, 2))
        for k, (a, b, EIa, EIb) in enumerate(zip(left, right, (1, 1, beam.EI[j - 1]), (1, 1, beam.EI[j]))):
            scale = beta_max ** k * max(EIa, EIb) * np.max(np.abs(vals[0]))
            # a jump of order 1 would be ~1e9 times this bound; the offset 2 eps allows 2 eps Phi^(k+1)
            assert np.max(np.abs(EIa * a - EIb * b)) <= 10 * eps * beta_max * scale, (j, k)
        assert np.max(np.abs(left[2] - right[2])) > 1e-3 * np.max(np.abs(left[2]))  # EI jumps here
    # full orthogonality still holds at 50 modes
    G = mass_matrix(modes)
    d = np.sqrt(np.diag(G))
    assert np.max(np.abs(G / np.outer(d, d) - np.eye(50))) <= 1e-10


def test_shapes_interface():
    modes = modal_basis(Beam.uniform((20.0, 30.0), 1e10, 1e4), 5)
    out = modes.shapes(12.0)
    assert len(out) == 3 and all(v.shape == (5, 1) for v in out)
    phi, phi3 = modes.shapes([1.0, 2.0, 40.0], derivs=(0, 3))
    assert phi.shape == phi3.shape == (5, 3)
    assert modes.n == 5
    with pytest.raises(ParameterError) as err:
        modes.shapes([1.0], derivs=(4,))
    assert err.value.field == "derivs"


@pytest.mark.parametrize("kwargs, field", [
    (dict(spans=(20.0, -3.0), EI=(1e9, 1e9), rhoA=(1e3, 1e3)), "spans"),
    (dict(spans=(), EI=(), rhoA=()), "spans"),
    (dict(spans=(20.0, 30.0), EI=(1e9,), rhoA=(1e3, 1e3)), "EI"),
    (dict(spans=(20.0, 30.0), EI=(1e9, 1e9), rhoA=(1e3, 1e3, 1e3)), "rhoA"),
    (dict(spans=(20.0,), EI=(float("nan"),), rhoA=(1e3,)), "EI"),
    (dict(spans=(20.0,), EI=(1e9,), rhoA=(0.0,)), "rhoA"),
    (dict(spans=(20.0,), EI=(1e9,), rhoA=(1e3,), left="hinged"), "left"),
    (dict(spans=(20.0,), EI=(1e9,), rhoA=(1e3,), right=None), "right"),
    (dict(spans=(20.0,), EI=(1e9,), rhoA=(1e3,), left="free", right="free"), "ends"),
    (dict(spans=(20.0,), EI=(1e9,), rhoA=(1e3,), left="pinned", right="free"), "ends"),
    (dict(spans=(20.0, 30.0), EI=(1e9, 1e9), rhoA=(1e3, 1e3), left="free", right="free"), "ends"),
])
def test_bad_beams_raise_parameter_error_naming_the_field(kwargs, field):
    with pytest.raises(ParameterError) as err:
        Beam(**kwargs)
    assert err.value.field == field


def test_valid_unusual_beams_and_uniform():
    Beam.uniform(20.0, 1e9, 1e3, "clamped", "free")          # cantilever
    Beam.uniform((5.0, 20.0, 5.0), 1e9, 1e3, "free", "free")  # two overhangs
    beam = Beam.uniform([20.0, 30.0], 2e9, 3e3)
    assert beam.EI == (2e9, 2e9) and beam.rhoA == (3e3, 3e3) and beam.length == 50.0
    np.testing.assert_array_equal(beam.nodes, [0.0, 20.0, 50.0])
    span, local = beam.locate([-1.0, 0.0, 20.0, 49.0, 51.0])
    np.testing.assert_array_equal(span, [0, 0, 1, 1, 1])
    np.testing.assert_allclose(local, [-1.0, 0.0, 0.0, 29.0, 31.0])
    with pytest.raises(ParameterError) as err:
        natural_frequencies(beam, 0)
    assert err.value.field == "n"


# --- free ends and overhangs against a consistent-mass FE beam written here ---------------

def fe_beam(beam, n_elements, n):
    """Hermite-cubic, consistent-mass FE of any Beam (free, pinned or clamped ends, inner
    supports pinned), with about ``n_elements`` equal elements per unit length overall.

    Solved as eigh(M, K) for the largest 1/omega^2: the lowest modes then keep full
    precision (eigh(K, M) loses ~eps lam_max/lam_1, 1e-7 at 200 elements).  Returns the
    first n omega (rad/s), the node abscissae and the nodal deflections of each mode,
    (n_nodes, n), normalised like modal_basis: int rhoA Phi^2 dx = half the beam's mass.
    """
    n_el = [max(2, round(n_elements * l / beam.length)) for l in beam.spans]
    nodes, props = [0.0], []
    for l, E, m, ne in zip(beam.spans, beam.EI, beam.rhoA, n_el):
        nodes += list(nodes[-1] + l * np.arange(1, ne + 1) / ne)
        props += [(E, m)] * ne
    nodes = np.array(nodes)
    n_dof = 2 * nodes.size
    K, M = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    for e, (E, m) in enumerate(props):
        h = nodes[e + 1] - nodes[e]
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += E / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                          [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        M[s, s] += m * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                           [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    support = np.concatenate([[0], np.cumsum(n_el)])
    fixed = [2 * j for j in support[1:-1]]
    for end, j in ((beam.left, 0), (beam.right, support[-1])):
        if end != "free":
            fixed.append(2 * j)
        if end == "clamped":
            fixed.append(2 * j + 1)
    keep = np.setdiff1d(np.arange(n_dof), fixed)
    mu, V = scipy.linalg.eigh(M[np.ix_(keep, keep)], K[np.ix_(keep, keep)],
                              subset_by_index=[keep.size - n, keep.size - 1])
    mu, V = mu[::-1], V[:, ::-1]
    U = np.zeros((n_dof, n))
    U[keep] = V / np.sqrt(mu)                   # V^T K V = 1, so U^T M U = 1
    return 1.0 / np.sqrt(mu), nodes, U[0::2] * np.sqrt(0.5 * np.dot(beam.rhoA, beam.spans))


CANTILEVER = Beam.uniform(12.0, 1e9, 5e3, "clamped", "free")
CANTILEVER_LAMBDAS = [1.87510406871, 4.69409113297, 7.85475743824, 10.99554073488]  # cos cosh = -1


def test_fe_reference_converges_at_h4_to_the_cantilever_closed_form():
    """The FE of fe_beam on a cantilever: successive differences over 12, 24, 48, 96
    elements shrink 16-fold (h^4: fitted orders 3.95-4.00 for modes 2-4; mode 1 reaches its
    round-off floor, 3e-9, first), and 192 elements give the tabulated lambda l
    (1.8751041, 4.6940911, 7.8547574, 10.9955407) to 3.7e-9 relative (tolerance 1e-8).
    The FE used below is checked here."""
    w = np.array([fe_beam(CANTILEVER, n, 4)[0] for n in (12, 24, 48, 96)])
    order = np.log2((w[:-2] - w[1:-1]) / (w[1:-1] - w[2:]))[:, 1:]
    assert np.all((order > 3.9) & (order < 4.1)), order
    w = fe_beam(CANTILEVER, 192, 4)[0]
    lam = CANTILEVER.spans[0] * (w ** 2 * CANTILEVER.rhoA[0] / CANTILEVER.EI[0]) ** 0.25
    np.testing.assert_allclose(lam, CANTILEVER_LAMBDAS, rtol=1e-8, atol=0)


FREE_END_CASES = {
    "cantilever": CANTILEVER,
    "free-clamped": Beam.uniform(12.0, 1e9, 5e3, "free", "clamped"),
    "propped cantilever": Beam.uniform(18.0, 2e9, 6e3, "clamped", "pinned"),
    "two spans, overhang": Beam((25.0, 8.0), (3e10, 2e10), (1.2e4, 9e3), "pinned", "free"),
    "three unequal, free left": Beam((6.0, 28.0, 20.0), (1.0e10, 1.6e10, 1.2e10), (9e3, 1.2e4, 1.0e4),
                                     "free", "pinned"),
    "three unequal, clamped-free": Beam((20.0, 30.0, 9.0), (4e10, 6e10, 3e10), (9e3, 1.1e4, 8e3),
                                        "clamped", "free"),
    "two overhangs": ORTHO_CASES["overhangs"],
}


@pytest.mark.parametrize("name", list(FREE_END_CASES))
def test_free_ends_and_overhangs_match_fe_frequencies_and_shapes(name):
    """First 4 frequencies of modal_basis against the FE at 96 and 192 elements,
    Richardson-extrapolated (h^4): achieved <= 3.9e-9 relative (the FE's round-off floor on
    mode 1), tolerance 1.5e-8.  Mode shapes at the 193 FE nodes, up to sign, against the
    192-element FE: achieved <= 6.4e-8 of each mode's largest value, tolerance 2e-7."""
    beam = FREE_END_CASES[name]
    modes = modal_basis(beam, 4)
    coarse = fe_beam(beam, 96, 4)[0]
    fine, nodes, U = fe_beam(beam, 192, 4)
    np.testing.assert_allclose(modes.omega, fine + (fine - coarse) / 15, rtol=1.5e-8, atol=0)
    phi = modes.shapes(nodes, derivs=(0,))[0].T           # (n_nodes, 4)
    U = U * np.sign(np.sum(U * phi, axis=0))
    err = np.max(np.abs(U - phi), axis=0) / np.max(np.abs(phi), axis=0)
    assert np.all(err < 2e-7), err
