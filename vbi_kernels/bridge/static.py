"""Exact static response of the continuous beam, for dynamic magnification factors.

Each span is one Hermite cubic element, exact for a uniform Bernoulli-Euler span without
load inside it.  A unit force (or a unit kink) inside a span is handled exactly by its
consistent nodal load plus the clamped-clamped particular solution g = p - H(p), where p
is the free-space solution and H(p) its Hermite interpolant; no extra mesh nodes, hence
no tiny elements near the evaluation points.

Influence lines come from reciprocity: the deflection at x_e due to a unit load at x is the
deflection at x due to a unit load at x_e (Maxwell), and the sagging moment at x_e due to a
unit downward load at x is minus the deflection at x caused by a unit kink
[w'](x_e) = +1 (Mueller-Breslau).
"""
from __future__ import annotations

import numpy as np

from .beam import Beam, free_dofs
from ..common.errors import ParameterError

__all__ = ["influence_lines", "static_response"]


def _hermite(xl, l):
    """Hermite cubic shape functions at local xl (m) on spans of length l: (..., 4)."""
    s = xl / l
    s2, s3 = s * s, s * s * s
    return np.stack([1 - 3 * s2 + 2 * s3, l * (s - 2 * s2 + s3), 3 * s2 - 2 * s3, l * (s3 - s2)], -1)


def _hermite_dd(xl, l):
    """Second x-derivatives of the Hermite shape functions (1/m, 1): (..., 4)."""
    s = xl / l
    return np.stack([(12 * s - 6) / l ** 2, (6 * s - 4) / l, (6 - 12 * s) / l ** 2, (6 * s - 2) / l], -1)


def _stiffness(beam):
    """Reduced static stiffness matrix (free DOFs) and the free-DOF mask."""
    n_dof = 2 * (beam.n_spans + 1)
    K = np.zeros((n_dof, n_dof))
    for j, (l, EI) in enumerate(zip(beam.spans, beam.EI)):
        k = EI / l ** 3 * np.array([[12, 6 * l, -12, 6 * l], [6 * l, 4 * l * l, -6 * l, 2 * l * l],
                                    [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l * l, -6 * l, 4 * l * l]])
        K[2 * j:2 * j + 4, 2 * j:2 * j + 4] += k
    keep = free_dofs(beam)
    return K[np.ix_(keep, keep)], keep


def _unit_cases(beam, x_e):
    """Exact responses to a unit upward force and to a unit kink at each of x_e (m,).

    Returns (U, span, a, EI): U (2, m, n_dof) full nodal solutions (force, kink), and
    for each case its span index, local position a (m) and EI (N m^2).
    """
    span, a = beam.locate(x_e)
    l, EI = np.asarray(beam.spans)[span], np.asarray(beam.EI)[span]
    n_dof, m = 2 * (beam.n_spans + 1), len(x_e)
    F = np.zeros((2, m, n_dof))
    rows = np.arange(m)[:, None]
    dofs = 2 * span[:, None] + np.arange(4)
    F[0, rows, dofs] = _hermite(a, l)                # consistent load of a point force
    F[1, rows, dofs] = EI[:, None] * _hermite_dd(a, l)  # of an imposed curvature delta(x - a)
    K, keep = _stiffness(beam)
    U = np.zeros_like(F)
    U[:, :, keep] = np.linalg.solve(K, F[:, :, keep].reshape(-1, keep.sum()).T).T.reshape(2, m, -1)
    return U, span, a, EI


def _particular(kind, xl, a, l, EI):
    """Clamped-clamped solution g = p - H(p) inside the loaded span (broadcasting).

    kind 0: unit upward force, p = (x - a)_+^3 / (6 EI); kind 1: unit kink, p = (x - a)_+.
    Nodal values of p are taken with the load just inside the span (p(0) = p'(0) = 0).
    """
    b, s = l - a, xl / l
    s2 = s * s
    H3, H4 = s2 * (3 - 2 * s), l * s2 * (s - 1)  # only the right-end shape functions are needed
    d = np.maximum(xl - a, 0.0)
    if kind == 0:
        return (d ** 3 - H3 * b ** 3 - 3 * H4 * b ** 2) / (6 * EI)
    return d - H3 * b - H4


def influence_lines(beam: Beam, x_eval, x_load):
    """Exact static influence lines of deflection and sagging moment.

    Parameters
    ----------
    beam : Beam
    x_eval : array_like, shape (m,)
        Response points (m), within [0, L].
    x_load : array_like, shape (K,)
        Positions (m) of a unit downward load; off the bridge the response is 0.

    Returns
    -------
    w : ndarray, shape (m, K)
        Upward deflection at x_eval per newton of load (m/N); negative under the load.
    M : ndarray, shape (m, K)
        Sagging bending moment EI w'' at x_eval per newton (N m/N).  At an inner support or
        span joint the value is that just right of it (continuous anyway).
    """
    x_e = np.atleast_1d(np.asarray(x_eval, dtype=float)).ravel()
    x_l = np.atleast_1d(np.asarray(x_load, dtype=float)).ravel()
    L = beam.length
    for name, arr, lo_ok in (("x_eval", x_e, False), ("x_load", x_l, True)):
        if not np.all(np.isfinite(arr)):
            raise ParameterError(name, arr[~np.isfinite(arr)][0], "must be finite")
        outside = (arr < 0) | (arr > L)
        if not lo_ok and outside.any():
            bad = arr[outside][0]
            raise ParameterError(name, bad, f"must lie on the bridge, in [0, {L}] m")
    U, e_span, e_a, e_EI = _unit_cases(beam, x_e)
    on = (x_l >= 0) & (x_l <= L)
    span, xl = beam.locate(np.where(on, x_l, 0.0))  # off-bridge loads: any finite dummy
    l = np.asarray(beam.spans)[span]
    # Hermite interpolation as one product with the (n_dof, K) matrix of shape functions
    N = np.zeros((U.shape[-1], x_l.size))
    N[2 * span[:, None] + np.arange(4), np.arange(x_l.size)[:, None]] = _hermite(xl, l) * on[:, None]
    r, c = np.nonzero(span[None, :] == e_span[:, None])  # load inside the span of the unit case
    c_on = on[c]
    r, c = r[c_on], c[c_on]
    out = []
    for kind in (0, 1):
        u = U[kind] @ N
        u[r, c] += _particular(kind, xl[c], e_a[r], l[c], e_EI[r])
        out.append(-u)
    return out[0], out[1]


def static_response(beam: Beam, x_loads, loads, x_eval):
    """Static deflection and moment under point loads, the sum of influence lines.

    Parameters
    ----------
    beam : Beam
    x_loads : array_like, shape (N,)
        Load positions (m).
    loads : array_like, shape (N,)
        Downward loads (N).
    x_eval : array_like, shape (m,)
        Response points (m) in [0, L].

    Returns
    -------
    w : ndarray, shape (m,)
        Upward deflection (m).
    M : ndarray, shape (m,)
        Sagging bending moment (N m).
    """
    x_l = np.atleast_1d(np.asarray(x_loads, dtype=float)).ravel()
    P = np.atleast_1d(np.asarray(loads, dtype=float)).ravel()
    if P.shape != x_l.shape:
        raise ParameterError("loads", loads, f"needs one load per position ({x_l.size}), got {P.size}")
    if not np.all(np.isfinite(P)):
        raise ParameterError("loads", loads, "must be finite")
    w, M = influence_lines(beam, x_eval, x_l)
    return w @ P, M @ P
