"""Exact static response of the continuous beam, for dynamic magnification factors.

Each span is one Hermite cubic element, exact for a uniform Bernoulli-Euler span without
load inside it.  A unit force (or a unit kink) inside a span is handled exactly by its
consistent nodal load plus the clamped-clamped particular solution g = p - H(p), where p
is the free-space solution and H(p) its Hermite interpolant; no extra mesh nodes, hence
no tiny elements near the evaluation points.

``StaticReference`` is the static reference of the magnification factors at fixed monitor
points: the response to axle loads at given positions and its extremes over a step of
moving axles (the bridge FMU's static outputs, the monolithic solver's static maxima).

Influence lines come from reciprocity: the deflection at x_e due to a unit load at x is the
deflection at x due to a unit load at x_e (Maxwell), and the sagging moment at x_e due to a
unit downward load at x is minus the deflection at x caused by a unit kink
[w'](x_e) = +1 (Mueller-Breslau).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .beam import Beam, free_dofs
from .modal import travel
from ..common.errors import ParameterError

__all__ = ["influence_lines", "static_response", "StaticReference"]

CHUNK = 4096    # axle-position rows evaluated together by StaticReference.extremes_over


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
    U[:, :, keep] = np.linalg.solve(K, F[:, :, keep].reshape(-1, keep.sum()).T).T.reshape(2, m, keep.sum())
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
    _check_positions(beam, "x_eval", x_e, loads=False)
    return _lines(beam, _unit_cases(beam, x_e), x_load)


def _check_positions(beam, name, arr, loads):
    """ParameterError ``name`` for a position that is not finite or (not ``loads``) off [0, L]."""
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, arr[~np.isfinite(arr)][0], "must be finite")
    outside = (arr < 0) | (arr > beam.length)
    if not loads and outside.any():
        raise ParameterError(name, arr[outside][0], f"must lie on the bridge, in [0, {beam.length}] m")


def _lines(beam, cases, x_load):
    """Influence lines (w, M), each (m, K), of the unit cases ``cases`` (``_unit_cases`` of
    the m response points) for unit downward loads at x_load (K,); 0 for a load off [0, L]."""
    x_l = np.atleast_1d(np.asarray(x_load, dtype=float)).ravel()
    _check_positions(beam, "x_load", x_l, loads=True)
    U, e_span, e_a, e_EI = cases
    L = beam.length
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


@dataclass(frozen=True)
class StaticReference:
    """Static deflection and moment at fixed monitor points under axle loads (exact
    influence lines; the unit cases of the monitors are solved once, here).

    Attributes
    ----------
    beam : Beam
    monitors : tuple of float
        Response points (m), within [0, L].
    """

    beam: Beam
    monitors: tuple = ()
    _cases: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        x_e = np.atleast_1d(np.asarray(self.monitors, dtype=float)).ravel()
        _check_positions(self.beam, "monitors", x_e, loads=False)
        object.__setattr__(self, "monitors", tuple(map(float, x_e)))
        object.__setattr__(self, "_cases", _unit_cases(self.beam, x_e))

    def response(self, x, loads):
        """Static (w, M) at the monitors, each (m,), for downward loads (N,) (N) at
        positions x (N,) (m); an axle off [0, L] carries nothing.  w is upward (negative
        under a downward load), M the sagging moment, as ``influence_lines``."""
        w, M = self._responses(np.atleast_1d(np.asarray(x, dtype=float))[None, :], loads)
        return w[:, 0], M[:, 0]

    def step_extremes(self, x0, v0, a0, h, loads):
        """(w_min, M_max), each (m,): the lowest static deflection and the largest static
        moment at each monitor over a step [0, h] in which axle i moves as
        ``travel(x0_i, v0_i, a0_i, s)``: taken at the step end s = h and at every s in
        (0, h] at which an axle stands on a monitor point (both roots of the quadratic;
        the axle then at the monitor position itself).  h = 0: the response at x0."""
        return self.step_response(x0, v0, a0, h, loads)[2:]

    def step_response(self, x0, v0, a0, h, loads):
        """(w, M, w_min, M_max), each (m,): ``response`` at the step end and ``step_extremes``
        of the same step, in one evaluation."""
        w, M = self._responses(self.instants(x0, v0, a0, h), loads)
        return w[:, 0], M[:, 0], w.min(axis=1), M.max(axis=1)

    def instants(self, x0, v0, a0, h):
        """Axle positions (K, N) at the instants ``step_extremes`` takes: the step end first,
        then one row per crossing of an axle over a monitor point inside (0, h]."""
        x0, v0, a0 = np.broadcast_arrays(*(np.atleast_1d(np.asarray(arr, dtype=float)) for arr in (x0, v0, a0)))
        ends, crossings = self._instants(x0[None], v0[None], a0[None], np.array([float(h)]))
        return np.concatenate([ends, crossings])

    def extremes_over(self, x0, v0, a0, h, loads, chunk=CHUNK):
        """``step_extremes`` over S steps at once, reduced: (w_min, M_max), each (m,), the
        lowest static deflection and the largest moment at each monitor over all of them;
        x0, v0, a0 (S, N) the axles at each step's start, h (S,) its length (0: the
        response at x0).  The same numbers as the steps one by one (a solver recording
        every step, then asking once)."""
        x0, v0, a0 = np.broadcast_arrays(*(np.atleast_2d(np.asarray(arr, dtype=float)) for arr in (x0, v0, a0)))
        ends, crossings = self._instants(x0, v0, a0, np.asarray(h, dtype=float).reshape(-1))
        X = np.concatenate([ends, crossings])
        m = len(self.monitors)
        w_min, M_max = np.full(m, np.inf), np.full(m, -np.inf)
        for k in range(0, len(X), chunk):
            w, M = self._responses(X[k:k + chunk], loads)
            w_min, M_max = np.minimum(w_min, w.min(axis=1, initial=np.inf)), np.maximum(M_max, M.max(axis=1, initial=-np.inf))
        return w_min, M_max

    def _instants(self, x0, v0, a0, h):
        """(ends (S, N), crossings (C, N)): the axle positions at the end of each of S steps
        (x0, v0, a0 (S, N) at its start, h (S,)) and at every instant inside one (0, h] at
        which an axle stands on a monitor point (the axle then at the point itself)."""
        ends = travel(x0, v0, a0, h[:, None])
        xm = np.asarray(self.monitors)
        if xm.size == 0 or not np.any(h > 0.0):
            return ends, np.zeros((0, x0.shape[1]))
        # roots of a0/2 s^2 + v0 s - d = 0, d = xm - x0, without cancellation (as SpeedLaw.time_at)
        d = xm - x0[..., None]                            # (S, N, m)
        v, a = v0[..., None], a0[..., None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            sq = np.sqrt(v * v + 2.0 * a * d)             # nan: the axle turns back before xm
            b = v + np.where(v < 0.0, -sq, sq)
            roots = np.stack([2.0 * d / b,                                    # the one of time_at
                              np.where(a != 0.0, -b / a, np.nan)])            # the other (a0 != 0)
            inside = np.isfinite(roots) & (roots > 0.0) & (roots <= h[:, None, None])
        which, step, axle, monitor = np.nonzero(inside)
        s = roots[which, step, axle, monitor]
        X = travel(x0[step], v0[step], a0[step], s[:, None])
        X[np.arange(s.size), axle] = xm[monitor]          # the crossing axle on the point
        return ends, X

    def _responses(self, X, loads):
        """Static (w, M), each (m, K), at the monitors for axle positions X (K, N)."""
        X = np.asarray(X, dtype=float)
        P = np.atleast_1d(np.asarray(loads, dtype=float)).ravel()
        if P.shape != X.shape[1:]:
            raise ParameterError("loads", loads, f"needs one load per position ({X.shape[1]}), got {P.size}")
        if not np.all(np.isfinite(P)):
            raise ParameterError("loads", loads, "must be finite")
        il_w, il_M = _lines(self.beam, self._cases, X.ravel())
        shape = (len(self.monitors),) + X.shape
        return (il_w.reshape(shape) * P).sum(-1), (il_M.reshape(shape) * P).sum(-1)
