"""Solving the interface of a macro step: Newton on the FMUs' interface matrices, or
fixed-point acceleration (IQN-ILS, Aitken) for FMUs that provide none.

The co-simulation master solves F = H(F) at every macro step, H being one pass through
the FMUs (bridge with the wheel forces F, then the vehicles with the deck motion; H returns
the vehicles' forces).

* Newton: the Jacobian of the residual H(F) - F from the interface matrices the FMUs
  output after a pass (docs/interface.md); with rigid contact or a linear tyre the step is
  affine in F, so one Newton step solves it and a second pass confirms (two passes a
  macro step); otherwise Newton iterations on the same matrices (a chord method).

* Aitken: dynamic under-relaxation (Kuettler & Wall 2008), vector form.
* IQN-ILS: interface quasi-Newton with an inverse Jacobian from least squares on the
  differences of residuals and outputs (Degroote et al. 2009), reusing the last ``reuse``
  time windows; for a linear H with n unknowns it converges in at most n + 1 passes, and
  with reuse usually in one or two.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from vbi_kernels.common.errors import ParameterError

__all__ = ["Newton", "Aitken", "IQNILS", "ACCELERATIONS", "DEFAULT_ACCELERATION", "make_accelerator"]


class Newton:
    """x_{k+1} = x_k - J^-1 (H(x_k) - x_k), J = dH/dx - I given for the window (``use``)."""

    name = "newton"
    needs_jacobian = True      # the system gives ``use`` the residual's Jacobian after the first pass

    def __init__(self):
        self.jacobian = None

    def reset(self):
        self.jacobian = None

    def new_window(self):
        self.jacobian = None

    def use(self, jacobian):
        """The Jacobian of the residual H(x) - x for this window, (n, n)."""
        self.jacobian = np.asarray(jacobian, dtype=float)

    def next(self, x, hx):
        return x - np.linalg.solve(self.jacobian, hx - x)


class Aitken:
    """x_{k+1} = x_k + omega_k r_k with omega from the last two residuals."""

    name = "aitken"
    needs_jacobian = False

    def __init__(self, omega0: float = 0.5, omega_max: float = 1.0):
        self.omega0, self.omega_max = omega0, omega_max
        self._prev_r = None
        self._omega = omega0

    def new_window(self):
        self._prev_r = None
        self._omega = self.omega0

    def reset(self):
        self.new_window()

    def next(self, x, hx):
        r = hx - x
        if self._prev_r is not None:
            dr = r - self._prev_r
            denom = float(dr @ dr)
            if denom > 0:
                self._omega = float(np.clip(-self._omega * (self._prev_r @ dr) / denom, -self.omega_max,
                                            self.omega_max))
        self._prev_r = r
        return x + self._omega * r


class IQNILS:
    """Interface quasi-Newton, inverse least-squares (IQN-ILS) with reuse of past windows."""

    name = "iqn-ils"
    needs_jacobian = False

    def __init__(self, omega0: float = 0.5, reuse: int = 4, filter: float = 1e-3):
        self.omega0, self.filter = omega0, filter
        self._windows = deque(maxlen=max(reuse, 0) + 1)
        self._prev = None

    def reset(self):
        """Forget past windows (the interface's unknowns changed)."""
        self._windows.clear()
        self._prev = None

    def new_window(self):
        if self._windows and not self._windows[-1][0]:
            self._windows.pop()
        self._windows.append(([], []))   # (V columns: residual differences, W columns: output differences)
        self._prev = None

    def next(self, x, hx):
        if not self._windows:
            self.new_window()
        r = hx - x
        V, W = self._windows[-1]
        if self._prev is not None:
            r_prev, hx_prev = self._prev
            V.append(r - r_prev)
            W.append(hx - hx_prev)
        self._prev = (r, hx)
        # newest first; a column (nearly) dependent on newer ones is filtered out, and at
        # most len(r) are kept, so old windows only fill directions the current one lacks
        kept_v, kept_w, basis = [], [], []
        for win in reversed(self._windows):
            for v, w in zip(reversed(win[0]), reversed(win[1])):
                resid = v.copy()
                for b in basis:
                    resid -= (b @ resid) * b
                norm = np.linalg.norm(resid)
                if norm > self.filter * np.linalg.norm(v):
                    basis.append(resid / norm)
                    kept_v.append(v)
                    kept_w.append(w)
                if len(kept_v) == len(r):
                    break
            if len(kept_v) == len(r):
                break
        if not kept_v:
            return x + self.omega0 * r
        Vm, Wm = np.array(kept_v).T, np.array(kept_w).T
        alpha = np.linalg.lstsq(Vm, -r, rcond=None)[0]
        return hx + Wm @ alpha


#: how the implicit coupling solves each macro step's interface, the default first
ACCELERATIONS = {"newton": Newton, "iqn-ils": IQNILS, "aitken": Aitken}
DEFAULT_ACCELERATION = next(iter(ACCELERATIONS))
#: what Newton falls back to when the FMUs provide no interface matrices
FALLBACK_ACCELERATION = "iqn-ils"


def make_accelerator(name: str):
    """A fresh accelerator by name, one of ACCELERATIONS."""
    if name not in ACCELERATIONS:
        raise ParameterError("acceleration", name, f"must be one of {', '.join(ACCELERATIONS)}")
    return ACCELERATIONS[name]()
