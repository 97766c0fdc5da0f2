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

from ..common.errors import ParameterError

__all__ = ["END_CONDITIONS", "Beam", "dynamic_stiffness", "clamped_member_count",
           "count_below", "natural_frequencies", "free_dofs", "MAX_FREQUENCIES"]

END_CONDITIONS = ("pinned", "clamped", "free")
MAX_FREQUENCIES = 100_000   # natural_frequencies(beam, n): n at most this (~20 s)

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
    """F_1..F_6 of eqs. (11)-(16), the sign of 1 - cosh(lam) cos(lam), distance to a pole.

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
    distance : ndarray, shape lam.shape
        |cos lam - sech lam| (1 where lam < 2): how far the member is from a
        clamped-clamped pole, where the F_i blow up.
    """
    lam = np.asarray(lam, dtype=float)
    F = np.empty(lam.shape + (6,))
    sign, distance = np.ones(lam.shape), np.ones(lam.shape)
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
        distance[big] = np.abs(den)
    return F, sign, distance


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
        n_s = np.size(spans)
        EI, rhoA = (v if np.ndim(v) else (v,) * n_s for v in (EI, rhoA))
        return cls(spans if np.ndim(spans) else (spans,), EI, rhoA, left, right)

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

    @property
    def midspans(self) -> np.ndarray:
        """Mid-span abscissae (m), shape (n_s,): the default monitor points."""
        nodes = self.nodes
        return 0.5 * (nodes[:-1] + nodes[1:])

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


def free_dofs(beam):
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


def _elements(beam, F, fraction=1.0):
    """Member matrices d of eq. (20) in SI units, F (K, n_s, 6) -> (K, n_s, 4, 4).

    Members are spans (``fraction`` 1) or half spans (0.5).
    """
    l, EI = fraction * np.asarray(beam.spans), np.asarray(beam.EI)
    F1, F2, F3, F4, F5, F6 = np.moveaxis(F, -1, 0)
    l2 = l * l
    return np.stack([np.stack([F6, -F4 * l, F5, F3 * l], -1),
                     np.stack([-F4 * l, F2 * l2, -F3 * l, F1 * l2], -1),
                     np.stack([F5, -F3 * l, F6, F4 * l], -1),
                     np.stack([F3 * l, F1 * l2, F4 * l, F2 * l2], -1)], -2) * (EI / l ** 3)[:, None, None]


def _assemble(beam, omega):
    """Global D of eq. (21) for omega of shape (K,) -> (K, m, m)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    F, _, _ = _frequency_functions(_lambdas(beam, omega))  # (K, n_s, 6)
    d = _elements(beam, F)
    keep = free_dofs(beam)
    full = np.zeros((omega.size, keep.size, keep.size))
    for j in range(beam.n_spans):
        full[:, 2 * j:2 * j + 4, 2 * j:2 * j + 4] += d[:, j]
    keep = np.flatnonzero(keep)
    return full[:, keep[:, None], keep[None, :]]


def _member_j0(lam, sign):
    """Clamped-clamped member frequencies below lam (Williams & Wittrick 1970), int array."""
    i = np.floor(lam / np.pi)
    return np.rint(i - 0.5 * (1.0 - (1.0 - 2.0 * (i % 2)) * sign)).astype(int)


def _count(beam, omega):
    """Wittrick-Williams J = J0 + s{D} for omega of shape (K,) -> int array (K,).

    Near a member's clamped-clamped pole D is dominated by a huge rank-one term and the
    signs of its other eigenvalues drown in round-off.  Any exact subdivision gives the
    same J, so each span is used either whole or as two halves joined at a free mid node,
    whichever is farther from its poles (|cos lam - sech lam|): the poles of the whole,
    lam ~ (j + 1/2) pi, and of the halves, lam ~ (2j + 1) pi, are pi/2 apart.  A span used
    whole gets a decoupled unit block on its unused mid-node DOFs (no negative eigenvalue).
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    K, n_s = omega.size, beam.n_spans
    lam = _lambdas(beam, omega)
    F1, s1, c1 = _frequency_functions(lam)
    F2, s2, c2 = _frequency_functions(0.5 * lam)
    split = c2 > c1  # (K, n_s)
    whole, half = _elements(beam, F1), _elements(beam, F2, 0.5)
    # extended nodes 0..2 n_s: even = supports/joints, odd = mid-span nodes (always free)
    keep = np.ones(2 * (2 * n_s + 1), dtype=bool)
    free = free_dofs(beam)
    keep[0::4], keep[1::4] = free[0::2], free[1::2]  # original node j is extended node 2j
    D = np.zeros((K, keep.size, keep.size))
    eye = np.eye(2)
    for r in range(n_s):
        a = 4 * r
        ends = np.array([a, a + 1, a + 4, a + 5])
        sp = split[:, r, None, None]
        D[:, ends[:, None], ends[None, :]] += np.where(sp, 0.0, whole[:, r])
        D[:, a:a + 4, a:a + 4] += np.where(sp, half[:, r], 0.0)
        D[:, a + 2:a + 6, a + 2:a + 6] += np.where(sp, half[:, r], 0.0)
    # Congruence with the wave scales of each node, EI beta^3 for w and EI beta for theta
    # (beta = max(lam, 1)/l of the adjacent members), brings every entry to O(1): the sign
    # of the eigenvalue that crosses zero is then resolved to a few ulps of omega.
    l, EI = np.asarray(beam.spans), np.asarray(beam.EI)
    beta = np.maximum(lam, 1.0) / l  # (K, n_s)
    beta_half = np.maximum(0.5 * lam, 1.0) / (0.5 * l)
    kw, kt = EI * beta ** 3, EI * beta
    node_w = np.maximum(np.concatenate([kw[:, :1], kw], 1), np.concatenate([kw, kw[:, -1:]], 1))
    node_t = np.maximum(np.concatenate([kt[:, :1], kt], 1), np.concatenate([kt, kt[:, -1:]], 1))
    scale = np.empty((K, keep.size))
    scale[:, 0::4], scale[:, 1::4] = node_w, node_t
    scale[:, 2::4], scale[:, 3::4] = EI * beta_half ** 3, EI * beta_half
    scale = 1.0 / np.sqrt(scale)
    D *= scale[:, :, None] * scale[:, None, :]
    for r in range(n_s):  # a span used whole: unit block on its idle mid node
        a = 4 * r
        D[:, a + 2:a + 4, a + 2:a + 4] += np.where(split[:, r, None, None], 0.0, eye)
    idx = np.flatnonzero(keep)
    D = D[:, idx[:, None], idx[None, :]]
    neg = (np.linalg.eigvalsh(D) < 0).sum(-1) if D.shape[-1] else np.zeros(K, int)
    j0 = np.where(split, 2 * _member_j0(0.5 * lam, s2), _member_j0(lam, s1)).sum(-1)
    return j0 + neg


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
    D = _assemble(beam, omega)
    return D[0] if np.ndim(omega) == 0 else D


def clamped_member_count(beam: Beam, omega):
    """J0: clamped-clamped member natural frequencies below ``omega``, summed over spans.

    J0 = i - [1 - (-1)^i sgn(1 - cosh lam cos lam)]/2 with i = floor(lam/pi) per span
    (Williams & Wittrick 1970).

    Parameters
    ----------
    beam : Beam
    omega : float or array_like, shape (K,)
        Circular frequency (rad/s).

    Returns
    -------
    int or ndarray of int, shape (K,)
    """
    lam = _lambdas(beam, omega)
    _, sign, _ = _frequency_functions(lam)
    j0 = _member_j0(lam, sign).sum(-1)
    return int(j0) if np.ndim(omega) == 0 else j0


def count_below(beam: Beam, omega):
    """Wittrick-Williams count J = J0 + s{D}: natural frequencies strictly below ``omega``.

    Parameters
    ----------
    beam : Beam
    omega : float or array_like
        Circular frequency (rad/s).

    Returns
    -------
    int or ndarray of int, shape of ``omega``
    """
    J = _count(beam, np.atleast_1d(np.asarray(omega, dtype=float)))
    return int(J[0]) if np.ndim(omega) == 0 else J.reshape(np.shape(omega))


def natural_frequencies(beam: Beam, n: int) -> np.ndarray:
    """First ``n`` natural frequencies, ascending; a k-fold root appears k times.

    Each omega_i is bisected on the count (J(lo) <= i-1 < i <= J(hi)) down to adjacent
    floating-point numbers, all roots at once, so no root is missed or doubled (also where
    det D has a pole).

    Parameters
    ----------
    beam : Beam
    n : int
        Number of frequencies, >= 1.

    Returns
    -------
    omega : ndarray, shape (n,)
        Natural circular frequencies (rad/s); the lower end of each final bracket.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError("n", n, "must be an integer >= 1")
    if n > MAX_FREQUENCIES:
        raise ParameterError("n", n, f"must be at most {MAX_FREQUENCIES}")
    # values of spans, EI, rhoA far apart (1e-300 m next to 25 m, EI = 1e308) overflow the
    # dynamic stiffness matrix: that is reported as a bad beam, never as a LinAlgError or NaN
    with np.errstate(all="ignore"):
        try:
            omega = _bisect_frequencies(beam, int(n))
        except np.linalg.LinAlgError:
            omega = None
    if omega is None or not (np.isfinite(omega).all() and (omega > 0).all()):
        raise ParameterError("spans", beam.spans, f"with EI = {beam.EI} and rhoA = {beam.rhoA} the natural "
                             "frequencies are beyond floating-point range")
    return omega


def _bisect_frequencies(beam: Beam, n: int) -> np.ndarray:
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
