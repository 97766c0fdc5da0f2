"""Locating an event inside a step: one routine for the monolithic solver and the master.

The caller passes ``value_at(s)``: advance the system by ``s`` from a checkpoint (directly,
or through the FMUs after a rollback) and return the event function there.  The event is
where it first reaches zero; Brent's method on the step length finds it.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

__all__ = ["locate", "EVENT_START", "SAMPLES"]

EVENT_START = 1e-9  # the bracket starts this fraction of the step after its beginning
SAMPLES = 4         # equal parts of the step searched in turn for the first sign change


def locate(value_at, h: float, *, xtol: float) -> float:
    """Step length in (0, h] at which ``value_at`` first crosses from > 0 to <= 0.

    ``value_at(h)`` must be <= 0.  If the value is already <= 0 just after the start
    (a graze shorter than the bracket's start) that start is returned.  Brent's method
    finds *a* root of its bracket, so the step is first searched part by part for the
    first sign change: a contact force that dips below zero and back within the step is
    not passed over for a later crossing (unless it dips within one part).
    """
    lo = EVENT_START * h
    if value_at(lo) <= 0.0:
        return lo
    for hi in lo + (h - lo) * np.arange(1, SAMPLES + 1) / SAMPLES:
        if hi == h or value_at(hi) <= 0.0:
            break
        lo = hi
    return brentq(value_at, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
