"""The bridge in modal co-ordinates under moving point forces (eqs. 26-33).

    m_i q_i'' + c_i q_i' + k_i q_i = - sum_s Phi_i(x_s) F_s            (i = 1..n)

with F_s the upward force of the deck on wheel s (the contact force p_c of eq. 1 while in
contact, the impact force during impact, 0 in flight).  Substituting eq. (1) for F_s
gives back eq. (27)-(33); keeping F_s as the interface variable is what lets the
monolithic solver and the co-simulation master solve the same discrete equations.
The surface under a wheel and its total rates follow eqs. (2)-(4).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..common.errors import ParameterError, check_nonnegative
from .modes import Modes
from .roughness import Smooth
from ..common.steppers import Stepper

__all__ = ["ModalBridge"]


@dataclass(frozen=True)
class ModalBridge:
    """Modal model of a Beam with roughness, stepped by a Stepper.

    Attributes
    ----------
    modes : Modes
        Frequencies, generalised masses and shapes (from ``modal_basis``).
    stepper : Stepper
    roughness : callable
        ``r, r', r'' = roughness(x)`` (m, -, 1/m).
    damping : float or array (n,)
        Modal damping ratios (-), 0 by default as in the paper.
    monitors : array (n_mon,)
        Positions (m) where deflection and bending moment are reported.
    """

    modes: Modes
    stepper: Stepper
    roughness: object = field(default_factory=Smooth)
    damping: object = 0.0
    monitors: tuple = ()
    _c: np.ndarray = field(init=False, repr=False)
    _monitor_shapes: tuple = field(init=False, repr=False)

    def __post_init__(self):
        zeta = np.broadcast_to(np.asarray(self.damping, dtype=float), (self.modes.n,))
        for i, z in enumerate(zeta):
            check_nonnegative(f"damping[{i}]" if np.ndim(self.damping) else "damping", z)
        length = self.modes.beam.length
        monitors = tuple(float(x) for x in self.monitors)
        for x in monitors:
            if not 0.0 <= x <= length:
                raise ParameterError("monitors", x, f"must lie on the bridge, 0 <= x <= {length:g} m")
        object.__setattr__(self, "monitors", monitors)
        with np.errstate(over="ignore"):
            c = 2.0 * zeta * self.modes.omega * self.modes.mass
        if not np.isfinite(c).all():   # a ratio like 1e300: finite, but its modal dashpot is not
            i = int(np.flatnonzero(~np.isfinite(c))[0])
            raise ParameterError(f"damping[{i}]" if np.ndim(self.damping) else "damping", float(zeta[i]),
                                 f"gives a modal damping coefficient {c[i]!r} N s/m: must be finite")
        object.__setattr__(self, "_c", c)
        phi, _, phi2 = self.modes.shapes(np.asarray(monitors), (0, 1, 2))
        EI = np.asarray(self.modes.beam.EI)[self.modes.beam.locate(np.asarray(monitors))[0]]
        object.__setattr__(self, "_monitor_shapes", (phi, phi2 * EI))

    @property
    def n(self) -> int:
        return self.modes.n

    def step(self, h, q, qd, qdd, x_tau, F_tau, stepper=None):
        """One step of the modal equations (with ``stepper``, default the bridge's).

        q, qd, qdd : (n,) or (n, K)   modal state at the start
        x_tau : (N,)                 wheel positions at the collocation time (m)
        F_tau : (N,) or (N, K)       wheel forces there (N, upward on the wheel)
        """
        phi = self.modes.shapes(np.asarray(x_tau, dtype=float), (0,))[0]
        load = -(phi @ F_tau)
        return (stepper or self.stepper).step(h, self.modes.mass, self._c, self.modes.stiffness, q, qd, qdd, load)

    def surface(self, q, qd, qdd, x, v, a):
        """Deck surface under the wheels at x (N,), eqs. (2)-(4).

        Returns u = w + r (m), its total rate u' (m/s) and acceleration u'' (m/s^2), each
        (N,) or (N, K) like the modal state.  v, a: horizontal speed and acceleration.
        """
        x = np.asarray(x, dtype=float)
        phi, phi1, phi2 = self.modes.shapes(x, (0, 1, 2))
        r, r1, r2 = self.roughness(x)
        v, a = np.broadcast_to(v, x.shape), np.broadcast_to(a, x.shape)
        if np.ndim(q) > 1:
            r, r1, r2, v, a = (arr[:, None] for arr in (r, r1, r2, v, a))
        u = phi.T @ q + r
        ud = phi.T @ qd + v * (phi1.T @ q) + v * r1
        udd = (phi.T @ qdd + 2.0 * v * (phi1.T @ qd) + v * v * (phi2.T @ q) + a * (phi1.T @ q)
               + v * v * r2 + a * r1)
        return u, ud, udd

    def equilibrium_acceleration(self, q, qd, x, F):
        """q'' that satisfies the modal equations at an instant, for wheel forces F (N,) at x (N,)."""
        return self.step(0.0, q, qd, np.zeros_like(q), x, F, self.stepper.consistent)[2]

    def monitor(self, q):
        """Deflection w (m, upward) and sagging moment EI w'' (N m) at the monitor points."""
        phi, ei_phi2 = self._monitor_shapes
        return phi.T @ q, ei_phi2.T @ q

    def mobility(self, x):
        """Point mobility sum_j Phi_j(x)^2 / m_j (1/kg) of the bare deck at positions x: the
        inverse of its effective mass for a point impulse (docs/readings.md, Impact)."""
        phi = self.modes.shapes(np.asarray(x, dtype=float), (0,))[0]
        return (phi * phi / self.modes.mass[:, None]).sum(axis=0)

    def velocity_field(self, qd, x):
        """Deck velocity dw/dt (m/s) at positions x."""
        return self.modes.shapes(np.asarray(x, dtype=float), (0,))[0].T @ qd
