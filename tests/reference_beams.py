"""Reference beam solutions written independently of vbi_bridge, shared by the tests."""
import numpy as np


def three_moment(spans, EI, ends, x_eval, x_load):
    """Influence lines (w up, M sagging, per unit downward load) of a continuous beam on rigid
    supports, each outer end pinned or clamped, by Clapeyron's three-moment equation for the
    support moments (a clamped end: an extra span of zero length), then each span a simple
    span under its load and its two end moments (EI w'' = M, w = 0 at both ends)."""
    spans = np.asarray(spans, float)
    n = spans.size
    EI = np.broadcast_to(np.asarray(EI, float), spans.shape)
    f = spans / EI
    nodes = np.concatenate([[0.0], np.cumsum(spans)])
    unknown = [i for i in range(n + 1) if 0 < i < n or (i == 0 and ends[0] == "clamped")
               or (i == n and ends[1] == "clamped")]
    A = np.zeros((len(unknown), n + 1))
    for r, i in enumerate(unknown):
        if i >= 1:
            A[r, i - 1] += f[i - 1]
            A[r, i] += 2 * f[i - 1]
        if i <= n - 1:
            A[r, i] += 2 * f[i]
            A[r, i + 1] += f[i]
    A = A[:, unknown]
    span_of = lambda x: min(int(np.searchsorted(nodes, x, side="right")) - 1, n - 1)   # noqa: E731
    x_eval, x_load = np.atleast_1d(np.asarray(x_eval, float)), np.atleast_1d(np.asarray(x_load, float))
    W, M = np.zeros((x_eval.size, x_load.size)), np.zeros((x_eval.size, x_load.size))
    for j, xl in enumerate(x_load):
        s = span_of(xl)
        l, E, a = spans[s], EI[s], xl - nodes[s]
        b = l - a
        rhs = np.zeros(n + 1)
        rhs[s] -= b * (l**2 - b**2) / (l * E)        # support s, the left end of span s
        rhs[s + 1] -= a * (l**2 - a**2) / (l * E)    # support s + 1, its right end
        m = np.zeros(n + 1)
        if unknown:
            m[unknown] = np.linalg.solve(A, rhs[unknown])
        for i, xe in enumerate(x_eval):
            k = span_of(xe)
            lk, Ek, x = spans[k], EI[k], xe - nodes[k]
            MA, MB = m[k], m[k + 1]
            M[i, j] = MA * (1 - x / lk) + MB * x / lk
            W[i, j] = (MA * (x**2 / 2 - x**3 / (6 * lk) - lk * x / 3) + MB * (x**3 / (6 * lk) - lk * x / 6)) / Ek
            if k == s:          # the load's own span
                if x <= a:
                    M[i, j] += b * x / lk
                    W[i, j] -= b * x * (lk**2 - b**2 - x**2) / (6 * Ek * lk)
                else:
                    M[i, j] += a * (lk - x) / lk
                    W[i, j] -= a * (lk - x) * (lk**2 - a**2 - (lk - x)**2) / (6 * Ek * lk)
    return W, M
