"""The moving-force closed form: a constant force crossing a simply supported span.

Without damping (Frýba's series), the deflection under a force P moving at speed v is

    w(x, t) = (2 P l^3 / (pi^4 EI)) sum_j sin(j pi x / l) [sin(j pi v t / l) - (alpha / j) sin(omega_j t)]
                                                                                 / (j^2 (j^2 - alpha^2)),

omega_j = j^2 omega_1 and alpha = v pi / (omega_1 l); the moment EI w'' carries (j pi / l)^2
more.  In the crossing's time tau = v t / l, omega_j t = j^2 pi tau / alpha, so the
mid-span amplifications over the crossing depend on alpha alone: the curve the paper's
moving-mass results are compared with (the vehicle as a force: no inertia, no suspension).
"""
from __future__ import annotations

import numpy as np

from ..common.errors import check_positive, check_whole

__all__ = ["moving_force_amplification"]


def moving_force_amplification(alpha, n_terms: int = 2001, samples: int = 4001):
    """(D_d, D_m): the largest mid-span deflection and moment while a constant force
    crosses a simply supported span at speed ratio ``alpha`` (> 0), over their static values
    P l^3 / (48 EI) and P l / 4.  ``n_terms`` odd terms of the series (the moment's converge
    as 1/n: 2001 give it to about 1e-4) and ``samples`` instants over the crossing (each
    extreme then within about 1e-7).  At alpha = j (resonance) a term's limit is taken as
    alpha -> j."""
    alpha = check_positive("alpha", alpha)
    n_terms, samples = check_whole("n_terms", n_terms, 1), check_whole("samples", samples, 2)
    j = np.arange(1, 2 * n_terms, 2, dtype=float)[:, None]               # odd modes (sin(j pi / 2) != 0)
    a = alpha * (1.0 + 1e-7) if np.any(np.abs(j - alpha) < 1e-9) else alpha   # the limit, to ~1e-7
    tau = np.linspace(0.0, 1.0, samples)[None, :]
    sign = np.where(j % 4 == 1, 1.0, -1.0)                               # sin(j pi / 2)
    shape = np.sin(j * np.pi * tau) - (a / j) * np.sin(j * j * np.pi * tau / a)
    w = (96.0 / np.pi ** 4) * (sign * shape / (j * j * (j * j - a * a))).sum(axis=0)
    M = (8.0 / np.pi ** 2) * (sign * shape / (j * j - a * a)).sum(axis=0)
    return float(w.max()), float(M.max())
