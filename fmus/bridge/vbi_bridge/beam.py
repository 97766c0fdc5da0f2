"""Continuous Bernoulli-Euler beam on point supports and its exact natural frequencies.

The dynamic stiffness method of Cheng et al. (1999), section 2.1: each span is one exact
element, eq. (20) with the frequency functions F_1..F_6 of eqs. (11)-(17); the global
matrix D(omega^2) of eq. (21) is assembled over the nodal rotations and the deflections
of free outer ends.  Roots are not sought from det D = 0 (which has poles at the
clamped-clamped member frequencies) but by the Wittrick-Williams count
J(omega) = J0 + s{D(omega)}, bisected to adjacent floating-point numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = ["END_CONDITIONS", "Beam", "dynamic_stiffness", "clamped_member_count",
           "count_below", "natural_frequencies"]

END_CONDITIONS = ("pinned", "clamped", "free")

# Below this lambda the F_i come from power series in u = lambda^4: the closed forms
# lose about eps/lambda^4 in the denominator cosh(l)cos(l) - 1 ~ -lambda^4/6.
_SERIES_LAMBDA = 2.0
_N_TERMS = 10  # enough for lambda < 2: the last term is < 1e-20 of the first


def _series_coefficients():
    """Taylor coefficients (in u = lambda^4) of the normalised numerators and denominator.

    With delta = lambda^4 d(u) the F_i become ratios of entire functions of u:
    F1 = -2 A/d, F2 = -4 B/d, F3 = -2 C/d, F4 = 2 E/d, F5 = 2 G/d, F6 = -2 H/d
    (from the series of sinh -+ sin, cosh - cos, sinh sin, cosh sin -+ sinh cos).
    """
    k = np.arange(_N_TERMS)
    fact = np.array([float(math.factorial(int(j))) for j in range(4 * _N_TERMS + 4)])
    alt = (-4.0) ** k
    d = (-4.0) ** (k + 1) / fact[4 * k + 4]
    a, b = 1.0 / fact[4 * k + 3], alt / fact[4 * k + 3]
    c, e = 1.0 / fact[4 * k + 2], alt / fact[4 * k + 2]
    g, h = 1.0 / fact[4 * k + 1], alt / fact[4 * k + 1]
    # rows: numerators of F1..F6 (with their factors), then the denominator d
    return np.array([-2 * a, -4 * b, -2 * c, 2 * e, 2 * g, -2 * h, d])


_SERIES = _series_coefficients()


def _frequency_functions(lam):
    """F_1..F_6 of eqs. (11)-(16) and the sign of 1 - cosh(lam) cos(lam).

    Parameters
    ----------
    lam : ndarray, any shape
        Dimensionless frequency parameter lambda >= 0 (lambda^4 = omega^2 rhoA l^4 / EI).

    Returns
    -------
    F : ndarray, shape lam.shape + (6,)
        Frequency functions (dimensionless), overflow-free for lambda up to ~1e5.
    sign : ndarray, shape lam.shape
        sgn(1 - cosh lam cos lam), needed by the member count J0.
    """
    lam = np.asarray(lam, dtype=float)
    F = np.empty(lam.shape + (6,))
    sign = np.ones(lam.shape)
    small = lam < _SERIES_LAMBDA
    if small.any():
        u = lam[small] ** 4
        vals = _SERIES[:, -1:] * np.ones_like(u)
        for j in range(_N_TERMS - 2, -1, -1):  # Horner in u
            vals = vals * u + _SERIES[:, j:j + 1]
        F[small] = (vals[:6] / vals[6]).T
        # d(u) < 0 for lambda < 4.73, so 1 - cosh cos > 0 here: sign stays +1
    big = ~small
    if big.any():
        x = lam[big]
        # everything divided by cosh(x): tanh, sech = 2e/(1+e^2) with e = exp(-x) never overflow
        e = np.exp(-x)
        t, h = np.tanh(x), 2.0 * e / (1.0 + e * e)
        c, s = np.cos(x), np.sin(x)
        den = c - h  # delta / cosh
        den = np.where(den == 0.0, 1e-280, den)  # exactly on a pole: keep finite, sign arbitrary
        x2 = x * x
        F[big] = np.stack([-x * (t - s * h), -x * (s - t * c), -x2 * (1.0 - c * h),
                           x2 * t * s, x2 * x * (t + s * h), -x2 * x * (s + t * c)], -1) / den[:, None]
        sign[big] = -np.sign(den)
    return F, sign


@dataclass(frozen=True)
class Beam:
    """Continuous Bernoulli-Euler beam over ``n_s`` spans on point supports.

    Attributes
    ----------
    spans : tuple of float, length n_s
        Span lengths (m), > 0.
    EI : tuple of float, length n_s
        Flexural stiffness per span (N m^2), > 0.
    rhoA : tuple of float, length n_s
        Mass per unit length per span (kg/m), > 0.
    left, right : str
        Outer end conditions, one of ``END_CONDITIONS``.  Inner supports are pinned; a
        ``"free"`` outer end has no support (an overhang).

    Raises
    ------
    ParameterError
        Field ``spans``, ``EI``, ``rhoA``, ``left`` or ``right`` for a bad value, ``ends``
        for a mechanism (fewer than two supports and no clamp).
    """

    spans: tuple[float, ...]
    EI: tuple[float, ...]
    rhoA: tuple[float, ...]
    left: str = "pinned"
    right: str = "pinned"

    def __post_init__(self):
        n_s = None
        for name in ("spans", "EI", "rhoA"):
            raw = getattr(self, name)
            try:
                values = tuple(float(v) for v in np.atleast_1d(np.asarray(raw, dtype=float)).ravel())
            except (TypeError, ValueError):
                raise ParameterError(name, raw, "must be a sequence of numbers") from None
            if not values:
                raise ParameterError(name, raw, "must not be empty")
            bad = [v for v in values if not (math.isfinite(v) and v > 0)]
            if bad:
                raise ParameterError(name, raw, f"every entry must be finite and > 0 (got {bad[0]!r})")
            if n_s is None:
                n_s = len(values)
            elif len(values) != n_s:
                raise ParameterError(name, raw, f"needs one value per span ({n_s}), got {len(values)}")
            object.__setattr__(self, name, values)
        for name in ("left", "right"):
            value = getattr(self, name)
            if value not in END_CONDITIONS:
                raise ParameterError(name, value, f"must be one of {END_CONDITIONS}")
        # Rigid-body motion a + b x survives unless there is a clamp or two support points.
        supports = (n_s - 1) + (self.left != "free") + (self.right != "free")
        if "clamped" not in (self.left, self.right) and supports < 2:
            raise ParameterError("ends", (self.left, self.right),
                                 f"a mechanism: {supports} support(s) over {n_s} span(s) and no clamp")

    @classmethod
    def uniform(cls, spans, EI, rhoA, left="pinned", right="pinned") -> "Beam":
        """Beam with one section on every span (scalar ``EI``, ``rhoA`` broadcast)."""
        spans = np.atleast_1d(np.asarray(spans, dtype=float))
        n_s = spans.size
        return cls(tuple(spans), _broadcast(EI, n_s, "EI"), _broadcast(rhoA, n_s, "rhoA"), left, right)

    @property
    def n_spans(self) -> int:
        """Number of spans n_s."""
        return len(self.spans)

    @property
    def length(self) -> float:
        """Total length L (m)."""
        return float(sum(self.spans))

    @property
    def nodes(self) -> np.ndarray:
        """Support/joint abscissae (m) from the left end, shape (n_s + 1,)."""
        return np.concatenate([[0.0], np.cumsum(self.spans)])

    def locate(self, x):
        """Span and local coordinate of global abscissae.

        Parameters
        ----------
        x : array_like
            Abscissae (m) from the left end.  Points outside [0, L] map to the end span
            (analytic continuation); an inner node belongs to the span on its right.

        Returns
        -------
        span : ndarray of int, shape of x
            Span index 0..n_s-1.
        local : ndarray, shape of x
            Coordinate (m) from the left end of that span.
        """
        x = np.asarray(x, dtype=float)
        nodes = self.nodes
        span = np.searchsorted(nodes[1:-1], x, side="right")
        return span, x - nodes[span]


def _broadcast(value, n_s, name):
    arr = np.atleast_1d(np.asarray(value, dtype=float)) if np.ndim(value) else np.full(n_s, value, float)
    if arr.size == 1:
        arr = np.full(n_s, arr[0])
    return tuple(arr)


def _free_dofs(beam):
    """Mask over the 2(n_s+1) nodal DOFs (w_0, theta_0, w_1, ...) that are not constrained."""
    keep = np.ones(2 * (beam.n_spans + 1), dtype=bool)
    keep[2:-2:2] = False  # inner supports: w = 0
    for end, node in ((beam.left, 0), (beam.right, beam.n_spans)):
        if end != "free":
            keep[2 * node] = False
        if end == "clamped":
            keep[2 * node + 1] = False
    return keep


def _lambdas(beam, omega):
    """lambda_r = l_r (omega^2 rhoA_r / EI_r)^(1/4), shape omega.shape + (n_s,)."""
    l, EI, rhoA = (np.asarray(v) for v in (beam.spans, beam.EI, beam.rhoA))
    return np.sqrt(np.abs(np.asarray(omega, dtype=float)))[..., None] * (l * (rhoA / EI) ** 0.25)


def _assemble(beam, omega, scaled):
    """Global D for omega of shape (K,) -> (K, m, m); ``scaled``: congruent dimensionless form."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    l, EI = np.asarray(beam.spans), np.asarray(beam.EI)
    F, _ = _frequency_functions(_lambdas(beam, omega))  # (K, n_s, 6)
    F1, F2, F3, F4, F5, F6 = np.moveaxis(F, -1, 0)
    if scaled:  # rotations times l_ref, forces over EI_ref/l_ref^3: same inertia, O(1) entries
        l_ref, EI_ref = l.mean(), EI.mean()
        f, r = EI / EI_ref * (l_ref / l) ** 3, l / l_ref
    else:
        f, r = EI / l ** 3, l
    r2 = r * r
    d = np.stack([np.stack([F6, -F4 * r, F5, F3 * r], -1),
                  np.stack([-F4 * r, F2 * r2, -F3 * r, F1 * r2], -1),
                  np.stack([F5, -F3 * r, F6, F4 * r], -1),
                  np.stack([F3 * r, F1 * r2, F4 * r, F2 * r2], -1)], -2) * f[:, None, None]
    n_dof = 2 * (beam.n_spans + 1)
    full = np.zeros((omega.size, n_dof, n_dof))
    for j in range(beam.n_spans):
        full[:, 2 * j:2 * j + 4, 2 * j:2 * j + 4] += d[:, j]
    keep = np.flatnonzero(_free_dofs(beam))
    return full[:, keep[:, None], keep[None, :]]


def dynamic_stiffness(beam: Beam, omega) -> np.ndarray:
    """Global dynamic stiffness matrix D(omega^2) of eq. (21), boundary conditions applied.

    Parameters
    ----------
    beam : Beam
    omega : float or array_like, shape (K,)
        Circular frequency (rad/s), >= 0.

    Returns
    -------
    D : ndarray, shape (m, m) or (K, m, m)
        Symmetric, in SI units (N/m, N, N m); DOFs node by node, ``w_j`` (m) of a free
        outer end then ``theta_j`` (rad) of every node that is not clamped.
    """
    D = _assemble(beam, omega, scaled=False)
    return D[0] if np.ndim(omega) == 0 else D


def clamped_member_count(beam: Beam, omega):
    """J0: clamped-clamped member natural frequencies below ``omega``, summed over spans.

    J0 = i - [1 - (-1)^i sgn(1 - cosh lam cos lam)]/2 with i = floor(lam/pi) per span
    (Williams & Wittrick 1970).  Returns int for scalar ``omega``, else an int array.
    """
    lam = _lambdas(beam, omega)
    _, sign = _frequency_functions(lam)
    i = np.floor(lam / np.pi)
    j0 = (i - 0.5 * (1.0 - (1.0 - 2.0 * (i % 2)) * sign)).sum(-1)
    j0 = np.rint(j0).astype(int)
    return int(j0) if np.ndim(omega) == 0 else j0


def _count(beam, omega):
    """Wittrick-Williams J for omega of shape (K,) -> int array (K,)."""
    D = _assemble(beam, omega, scaled=True)
    neg = (np.linalg.eigvalsh(D) < 0).sum(-1) if D.shape[-1] else np.zeros(len(D), int)
    return clamped_member_count(beam, np.asarray(omega)) + neg


def count_below(beam: Beam, omega):
    """Number J of natural frequencies strictly below ``omega`` (rad/s); int or int array."""
    J = _count(beam, np.atleast_1d(np.asarray(omega, dtype=float)))
    return int(J[0]) if np.ndim(omega) == 0 else J.reshape(np.shape(omega))


def natural_frequencies(beam: Beam, n: int) -> np.ndarray:
    """First ``n`` natural frequencies (rad/s), ascending; a k-fold root appears k times.

    Each omega_i is bisected on the count (J(lo) <= i-1 < i <= J(hi)) down to adjacent
    floating-point numbers, all roots at once; returns the lower end, omega_i in [lo, hi).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("n", n, "must be an integer >= 1")
    l, EI, rhoA = (np.asarray(v) for v in (beam.spans, beam.EI, beam.rhoA))
    # J >= J0 >= sum(floor(lam_r/pi) - 1): this omega certainly has n roots below it
    top = (np.pi * (n + 2 * beam.n_spans) / np.sum(l * (rhoA / EI) ** 0.25)) ** 2
    while _count(beam, np.array([top]))[0] < n:
        top *= 2.0
    target = np.arange(1, n + 1)
    lo, hi = np.zeros(n), np.full(n, top)
    for _ in range(3000):
        mid = 0.5 * (lo + hi)
        active = np.flatnonzero((mid > lo) & (mid < hi))
        if active.size == 0:
            break
        # share every count among all roots: each evaluation tightens every bracket
        J = _count(beam, mid[active])
        order = np.argsort(mid[active])
        w_sorted, J_sorted = mid[active][order], J[order]
        # hi_i = smallest omega with J >= i ; lo_i = largest omega with J <= i-1
        J_mono = np.maximum.accumulate(J_sorted)  # J is monotone; guard against round-off
        k_hi = np.searchsorted(J_mono, target, side="left")
        has = k_hi < len(w_sorted)
        hi[has] = np.minimum(hi[has], w_sorted[k_hi[has]])
        J_rev = np.minimum.accumulate(J_sorted[::-1])[::-1]
        k_lo = np.searchsorted(J_rev, target - 1, side="right") - 1
        has = k_lo >= 0
        lo[has] = np.maximum(lo[has], w_sorted[k_lo[has]])
    return lo
