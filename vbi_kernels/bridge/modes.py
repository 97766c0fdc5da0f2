"""Exact mode shapes of a continuous beam, modal mass and stiffness (eqs. 23-25, 29, 32).

On span r (length l, lam = lam_r, xi = x_local/l) a mode is

    Phi(x) = a cos(lam xi) + b sin(lam xi) + c exp(-lam xi) + d exp(-lam (1 - xi)),

a basis bounded by 1 on the span at any lam (cosh/sinh would cancel catastrophically).
The 4 n_s coefficients span the null space of the end and continuity conditions at
omega_i, found by SVD; that system stays regular at the poles of det D.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.special import roots_legendre

from .beam import Beam, natural_frequencies
from ..common.errors import ParameterError

__all__ = ["Modes", "modal_basis", "mass_matrix", "stiffness_matrix"]

# k-th xi-derivatives over lam^k of the basis: cos^(k) = cc cos + sc sin and
# sin^(k) = cs cos + ss sin with row k = (cc, cs, sc, ss); the exponentials get the signs _EXP[k].
_TRIG = np.array([[1, 0, 0, 1], [0, 1, -1, 0], [-1, 0, 0, -1], [0, -1, 1, 0]], float)
_EXP = np.array([[1, 1], [-1, 1], [1, 1], [-1, 1]], float)


def _basis_rows(lam, xi, k):
    """Row of the 4 basis functions' k-th xi-derivative over lam^k at xi in {0, 1}.

    Parameters: lam (...,); xi scalar 0 or 1; k in 0..3.  Returns (..., 4).
    """
    c, s = (np.ones_like(lam), np.zeros_like(lam)) if xi == 0 else (np.cos(lam), np.sin(lam))
    e = np.exp(-lam)
    e1, e2 = (np.ones_like(lam), e) if xi == 0 else (e, np.ones_like(lam))
    cc, cs, sc, ss = _TRIG[k]
    return np.stack([cc * c + sc * s, cs * c + ss * s, _EXP[k, 0] * e1, _EXP[k, 1] * e2], -1)


_END_ROWS = {"pinned": (0, 2), "clamped": (0, 1), "free": (2, 3)}


def _conditions(beam, lam):
    """End and continuity conditions, shape (K, 4 n_s, 4 n_s), for lam of shape (K, n_s)."""
    n_s = beam.n_spans
    l, EI = np.asarray(beam.spans), np.asarray(beam.EI)
    K = lam.shape[0]
    A = np.zeros((K, 4 * n_s, 4 * n_s))
    for row, k in enumerate(_END_ROWS[beam.left]):
        A[:, row, 0:4] = _basis_rows(lam[:, 0], 0, k)
    for row, k in enumerate(_END_ROWS[beam.right]):
        A[:, 2 + row, 4 * n_s - 4:] = _basis_rows(lam[:, -1], 1, k)
    beta = lam / l  # wavenumber (1/m)
    for r in range(n_s - 1):
        L, R, i = slice(4 * r, 4 * r + 4), slice(4 * r + 4, 4 * r + 8), 4 + 4 * r
        A[:, i, L] = _basis_rows(lam[:, r], 1, 0)          # W = 0 left of support
        A[:, i + 1, R] = _basis_rows(lam[:, r + 1], 0, 0)  # W = 0 right of support
        # W' and EI W'' continuous; rows scaled to O(1) so the SVD sees balanced equations
        sl, sr = beta[:, r], beta[:, r + 1]
        scale = np.maximum(sl, sr)[:, None]
        A[:, i + 2, L] = _basis_rows(lam[:, r], 1, 1) * (sl[:, None] / scale)
        A[:, i + 2, R] = -_basis_rows(lam[:, r + 1], 0, 1) * (sr[:, None] / scale)
        ml, mr = EI[r] * sl ** 2, EI[r + 1] * sr ** 2
        scale = np.maximum(ml, mr)[:, None]
        A[:, i + 3, L] = _basis_rows(lam[:, r], 1, 2) * (ml[:, None] / scale)
        A[:, i + 3, R] = -_basis_rows(lam[:, r + 1], 0, 2) * (mr[:, None] / scale)
    return A


def _span_values(coef, lam, l, xi, k):
    """k-th x-derivative on one span: coef (4, n), lam (n,), xi (q,) -> (n, q), SI units."""
    th = lam[:, None] * xi[None, :]
    co, si = np.cos(th), np.sin(th)
    e1, e2 = np.exp(-th), np.exp(th - lam[:, None])
    cc, cs, sc, ss = _TRIG[k]
    a, b, c, d = (coef[j][:, None] for j in range(4))
    val = a * (cc * co + sc * si) + b * (cs * co + ss * si) + _EXP[k, 0] * c * e1 + _EXP[k, 1] * d * e2
    return val * (lam / l)[:, None] ** k


def _quadrature(lam_max, quad_points):
    """Gauss-Legendre nodes on [0, 1] and weights; enough points for oscillation at 2 lam."""
    q = int(quad_points) if quad_points is not None else int(np.ceil(lam_max)) + 32
    if q < 1:
        raise ParameterError("quad_points", quad_points, "must be an integer >= 1")
    return _gauss_legendre(q)


@lru_cache(maxsize=64)
def _gauss_legendre(q):
    t, w = roots_legendre(q)
    return 0.5 * (t + 1.0), 0.5 * w


def _gram(beam, coef, lam, k, quad_points=None):
    """Sum over spans of prop_r * int Phi_i^(k) Phi_j^(k) dx, shape (n, n).

    ``k = 0`` weighs with rhoA (mass), ``k = 2`` with EI (stiffness).
    coef (n_s, 4, n), lam (n_s, n).
    """
    prop = beam.rhoA if k == 0 else beam.EI
    n = coef.shape[-1]
    G = np.zeros((n, n))
    for r, l in enumerate(beam.spans):
        xi, w = _quadrature(lam[r].max(), quad_points)
        V = _span_values(coef[r], lam[r], l, xi, k)
        G += prop[r] * l * (V * w) @ V.T
    return G


RECENT_SHAPES = 8      # abscissa sets whose shapes a Modes keeps


@dataclass(frozen=True, eq=False)
class Modes:
    """First ``n`` modes of a Beam.

    Attributes
    ----------
    beam : Beam
    omega : ndarray, shape (n,)
        Natural frequencies (rad/s), ascending.
    mass : ndarray, shape (n,)
        Modal masses m_i = int rhoA Phi_i^2 dx (kg); every one is half the bridge mass.
    stiffness : ndarray, shape (n,)
        Modal stiffnesses k_i = int EI Phi_i''^2 dx (N/m), = omega_i^2 m_i.
    """

    beam: Beam
    omega: np.ndarray
    mass: np.ndarray
    stiffness: np.ndarray
    _coef: np.ndarray = field(repr=False)   # (n_s, 4, n): a, b, c, d per span and mode
    _lam: np.ndarray = field(repr=False)    # (n_s, n): lam_r of each mode
    _table: np.ndarray = field(repr=False)  # (17, n, n_s): packed for shapes(), see modal_basis
    _inner: np.ndarray = field(repr=False)  # (n_s - 1,) inner node abscissae (m)
    # the last few abscissae's shapes: a co-simulation step asks for the same wheel
    # positions several times (the step, the deck under the wheels, the interface matrices)
    _recent: dict = field(default_factory=dict, init=False, repr=False)

    @property
    def n(self) -> int:
        """Number of modes."""
        return self.omega.size

    def shapes(self, x, derivs=(0, 1, 2)):
        """Mode shapes and their x-derivatives at global abscissae.

        Parameters
        ----------
        x : array_like, shape (m,)
            Abscissae (m) from the left end; outside [0, L] the end spans are continued.
        derivs : sequence of int in 0..3
            Derivative orders wanted.

        Returns
        -------
        tuple of ndarray, each shape (n, m)
            d^k Phi_i / dx^k at x (units m^-k), in the order of ``derivs``.
        """
        if not set(derivs) <= {0, 1, 2, 3}:
            raise ParameterError("derivs", derivs, "derivative orders must be 0, 1, 2 or 3")
        x = np.asarray(x, dtype=float).reshape(-1)
        key = x.tobytes()
        known = self._recent.get(key)
        if known is None:
            if len(self._recent) >= RECENT_SHAPES:
                del self._recent[next(iter(self._recent))]      # the oldest
            known = self._recent[key] = {}
        missing = tuple(k for k in dict.fromkeys(derivs) if k not in known)
        if missing:
            for k, values in zip(missing, self._evaluate(x, missing)):
                values.setflags(write=False)                    # shared by every caller
                known[k] = values
        return tuple(known[k] for k in derivs)

    def _evaluate(self, x, derivs):
        """``shapes`` at x (m,), computed."""
        # Hot path: few large numpy operations on stacked rows, no per-mode work.
        if self._inner.size:
            T = self._table.take(self._inner.searchsorted(x, side="right"), axis=2)
        else:
            T = self._table  # one span: (17, n, 1) broadcasts against x
        B = T[0:4] * x
        B += T[4:8]                 # beta x_loc, beta x_loc - pi/2, -beta x_loc, beta x_loc - lam
        trig, ex = B[:2], B[2:]
        np.cos(trig, out=trig)      # cos, sin
        np.exp(ex, out=ex)          # e^{-beta x_loc}, e^{-beta (l - x_loc)}
        PB = T[8:12] * B            # a cos, b sin, c e1, d e2
        if 0 in derivs or 2 in derivs:
            R, S = PB[0] + PB[1], PB[2] + PB[3]
        if 1 in derivs or 3 in derivs:
            X = T[12:14] * trig     # -b cos, a sin
            I, D = X[0] + X[1], PB[3] - PB[2]
        out = []
        for k in derivs:
            if k == 0:
                out.append(R + S)
            elif k == 1:
                out.append(T[14] * (D - I))
            elif k == 2:
                out.append(T[15] * (S - R))
            else:
                out.append(T[16] * (I + D))
        return tuple(out)


def modal_basis(beam: Beam, n: int) -> Modes:
    """First ``n`` exact modes of ``beam``.

    Each mode has int rhoA Phi^2 dx = (1/2) int rhoA dx, so one simply supported uniform
    span gives Phi_i = sin(i pi x / l).  Sign: the first of Phi(0), Phi'(0) l/lam,
    Phi''(0) (l/lam)^2, Phi'''(0) (l/lam)^3 (first span) exceeding 1e-6 in size is > 0.
    A k-fold root gets a mass-orthonormalised k-dimensional null space.

    Parameters
    ----------
    beam : Beam
    n : int
        Number of modes, >= 1.

    Returns
    -------
    Modes
    """
    omega = natural_frequencies(beam, n)
    l = np.asarray(beam.spans)
    kappa = l * (np.asarray(beam.rhoA) / np.asarray(beam.EI)) ** 0.25
    lam = np.sqrt(omega)[:, None] * kappa  # (n, n_s)
    _, _, Vh = np.linalg.svd(_conditions(beam, lam))
    # groups of (numerically) equal roots share the null space at their first member
    start = np.concatenate([[0], np.flatnonzero(np.diff(omega) > 1e-12 * omega[1:]) + 1])
    size = np.diff(np.concatenate([start, [n]]))
    first = np.repeat(start, size)
    rank = np.arange(n) - first  # 0..k-1 within a group
    null = Vh[first, 4 * beam.n_spans - 1 - rank]  # (n, 4 n_s): smallest singular values
    coef = np.ascontiguousarray(null.T.reshape(beam.n_spans, 4, n))
    lam_s = np.ascontiguousarray(lam.T)  # (n_s, n)
    M = _gram(beam, coef, lam_s, 0)
    T = np.diag(1.0 / np.sqrt(np.diag(M)))
    for i, k in zip(start[size > 1], size[size > 1]):  # mass-orthonormalise a k-fold root
        T[i:i + k, i:i + k] = np.linalg.inv(np.linalg.cholesky(M[i:i + k, i:i + k])).T
    half_mass = 0.5 * float(np.dot(beam.rhoA, beam.spans))
    coef = coef @ T * np.sqrt(half_mass)
    # sign convention from the scaled derivatives at x = 0
    rows = np.stack([_basis_rows(lam_s[0], 0, k) for k in range(4)], 0)  # (4, n, 4)
    vals = np.einsum("kna,an->kn", rows, coef[0])
    first = np.argmax(np.abs(vals) > 1e-6, axis=0)
    coef *= np.sign(vals[first, np.arange(n)])
    mass = np.diag(_gram(beam, coef, lam_s, 0)).copy()
    stiffness = np.diag(_gram(beam, coef, lam_s, 2)).copy()
    nodes = beam.nodes
    beta = lam_s / l[:, None]
    off = -beta * nodes[:-1, None]  # phase beta (x - x_start) = beta x + off
    a, b, c, d = (coef[:, j] for j in range(4))
    # rows for shapes(): slopes and offsets of the 4 arguments, coefficients, beta^k
    table = np.stack([beta, beta, -beta, beta, off, off - np.pi / 2, -off, off - lam_s,
                      a, b, c, d, -b, a, beta, beta ** 2, beta ** 3], 0)  # (17, n_s, n)
    table = np.ascontiguousarray(np.transpose(table, (0, 2, 1)))
    return Modes(beam, omega, mass, stiffness, coef, lam_s, table, nodes[1:-1].copy())


def mass_matrix(modes: Modes, quad_points=None) -> np.ndarray:
    """Full modal mass matrix int rhoA Phi_i Phi_j dx (kg), shape (n, n).

    ``quad_points``: Gauss-Legendre points per span (default grows with lam).
    """
    return _gram(modes.beam, modes._coef, modes._lam, 0, quad_points)


def stiffness_matrix(modes: Modes, quad_points=None) -> np.ndarray:
    """Full modal stiffness matrix int EI Phi_i'' Phi_j'' dx (N/m), shape (n, n)."""
    return _gram(modes.beam, modes._coef, modes._lam, 2, quad_points)
