"""The bridge in modal co-ordinates under moving point forces (eqs. 26-33).

    m_i q_i'' + c_i q_i' + k_i q_i = - sum_s Phi_i(x_s) F_s            (i = 1..n)

with F_s the upward force of the deck on wheel s (the contact force p_c of eq. 1 while in
contact, the impact force during impact, 0 in flight).  Substituting eq. (1) for F_s
gives back eq. (27)-(33); keeping F_s as the interface variable is what lets the
monolithic solver and the co-simulation master solve the same discrete equations.
The surface under a wheel and its total rates follow eqs. (2)-(4).  A perfectly plastic
impact is a jump of the modal velocities under point impulses (``ModalBridge.impulse``).

A step with moving wheels (``ModalBridge.advance``): within a step of length h a wheel
moves as x(s) = x0 + v0 s + a0 s^2/2 and its force varies linearly from F0 to F1; it
loads the deck during a (sub-)step if x at the middle of that (sub-)step lies on [0, L].
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..common.errors import ParameterError, check_nonnegative
from .modes import Modes
from .roughness import Smooth
from ..common.steppers import Stepper

__all__ = ["ModalBridge", "travel", "END_SLACK"]

#: Relative slack (of the length L) within which a wheel at an end still sees the deck:
#: a step ending at the far end puts x at L to rounding (the same slack as a Profile's).
END_SLACK = 1e-9


def travel(x0, v0, a0, s):
    """Position (m) after a time s (s) from x0 at speed v0 and constant acceleration a0."""
    return x0 + v0 * s + 0.5 * a0 * s * s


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
    points : array (P,)
        Positions (m) on [0, L] where ``point_velocity`` gives the deck velocity.
    """

    modes: Modes
    stepper: Stepper
    roughness: object = field(default_factory=Smooth)
    damping: object = 0.0
    monitors: tuple = ()
    points: tuple = ()
    _c: np.ndarray = field(init=False, repr=False)
    _monitor_shapes: tuple = field(init=False, repr=False)
    _point_shapes: np.ndarray = field(init=False, repr=False)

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
        points = tuple(float(x) for x in self.points)
        for x in points:
            if not 0.0 <= x <= length:
                raise ParameterError("points", x, f"must lie on the bridge, 0 <= x <= {length:g} m")
        object.__setattr__(self, "points", points)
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
        object.__setattr__(self, "_point_shapes", self.modes.shapes(np.asarray(points, dtype=float), (0,))[0])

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
        r, r1, r2 = self.roughness(x)
        v, a = np.broadcast_to(v, x.shape), np.broadcast_to(a, x.shape)
        w, wd, wdd = self._deck_motion(q, qd, qdd, x, v, a)
        if np.ndim(q) > 1:
            r, r1, r2, v, a = (arr[:, None] for arr in (r, r1, r2, v, a))
        return w + r, wd + v * r1, wdd + v * v * r2 + a * r1

    def _deck_motion(self, q, qd, qdd, x, v, a):
        """The deflection's part of eqs. (2)-(4) under wheels at x moving at v, a (N,): w,
        its total rate and acceleration, linear in the modal state."""
        phi, phi1, phi2 = self.modes.shapes(x, (0, 1, 2))
        if np.ndim(q) > 1:
            v, a = v[:, None], a[:, None]
        return (phi.T @ q, phi.T @ qd + v * (phi1.T @ q),
                phi.T @ qdd + 2.0 * v * (phi1.T @ qd) + v * v * (phi2.T @ q) + a * (phi1.T @ q))

    def compliance(self, h, x0, v0, a0, substeps=1):
        """The end-of-step interface matrices of ``advance`` (same h, x0, v0, a0, substeps):
        (3, N, N) with [0][i, l] = du_i/dF_l (m/N), [1] du'_i/dF_l (m/(s N)), [2] du''_i/dF_l
        (m/(s^2 N)), u_i the surface under wheel i at the step end and F_l the end-of-step
        force on wheel l.  The step is affine in those forces, so these are exact: the step
        of a deck at rest under unit end forces, one column per wheel.  Rows of wheels off
        the deck at the end (as ``under_wheels``) and columns of wheels that loaded no
        (sub-)step are 0."""
        x0, v0, a0 = (np.atleast_1d(np.asarray(arr, dtype=float)) for arr in (x0, v0, a0))
        N = x0.size
        rest = np.zeros((self.n, N))
        q, qd, qdd = self.advance(h, rest, rest, rest, x0, v0, a0, np.zeros((N, N)), np.eye(N), substeps)
        x, v = travel(x0, v0, a0, h), v0 + a0 * h
        out = np.zeros((3, N, N))
        on = self.on_deck(x, END_SLACK * self.modes.beam.length)
        if on.any():
            for k, block in enumerate(self._deck_motion(q, qd, qdd, x[on], np.broadcast_to(v, x.shape)[on],
                                                        np.broadcast_to(a0, x.shape)[on])):
                out[k][on] = block
        return out

    def equilibrium_acceleration(self, q, qd, x, F):
        """q'' that satisfies the modal equations at an instant, for wheel forces F (N,) at x (N,)."""
        return self.step(0.0, q, qd, np.zeros_like(q), x, F, self.stepper.consistent)[2]

    def on_deck(self, x, slack=0.0):
        """Whether positions x (m) lie on the bridge, [-slack, L + slack]."""
        x = np.asarray(x, dtype=float)
        return (x >= -slack) & (x <= self.modes.beam.length + slack)

    def at_rest(self, x, F):
        """(q, q', q'') of the bridge at rest under wheel forces F (N,) at x (N,): q = q' = 0
        and q'' in equilibrium with the forces of the wheels on the deck (x in [0, L])."""
        q = np.zeros(self.n)
        on = self.on_deck(x)
        return q, q.copy(), self.equilibrium_acceleration(q, q.copy(), np.asarray(x, dtype=float)[on],
                                                          np.asarray(F, dtype=float)[on])

    def advance(self, h, q, qd, qdd, x0, v0, a0, F0, F1, substeps=1):
        """One step of length h (s) with moving wheels, in ``substeps`` equal steps.

        Wheel s moves as x0 + v0 t + a0 t^2/2 (0 <= t <= h) and its force goes linearly
        from F0 (at the start) to F1 (at the end).  In each sub-step [t0, t0 + hs] the wheels
        whose position at t0 + hs/2 lies on [0, L] load the deck (the others not at all), with
        Phi at x(t0 + theta hs) and F extrapolated to it (``step``).  With substeps = 1 this
        is ``step`` with the wheels loaded at the collocation time.

        q, qd, qdd : (n,) or (n, K)   modal state at the start
        x0, v0, a0 : (N,)            wheel positions (m), speeds (m/s), accelerations (m/s^2) at the start
        F0, F1 : (N,) or (N, K)      wheel forces (N, upward on the wheel) at the start and the end
        Returns q, qd, qdd at the end.
        """
        theta, n = self.stepper.theta, int(substeps)
        x0, v0, a0 = (np.asarray(arr, dtype=float) for arr in (x0, v0, a0))
        F0, F1 = np.asarray(F0, dtype=float), np.asarray(F1, dtype=float)
        hs = h / n
        for j in range(n):
            s0 = j * hs
            Fa = F0 + (F1 - F0) * (j / n)                      # F linear over the step
            Fb = F1 if j == n - 1 else F0 + (F1 - F0) * ((j + 1) / n)
            on = self.on_deck(travel(x0, v0, a0, s0 + 0.5 * hs))
            s_tau = s0 + theta * hs                            # the collocation time
            q, qd, qdd = self.step(hs, q, qd, qdd, travel(x0, v0, a0, s_tau)[on],
                                   self.stepper.at_collocation(Fa, Fb)[on])
        return q, qd, qdd

    def under_wheels(self, q, qd, qdd, x, v, a):
        """u, u', u'' (eqs. 2-4) and the mobility under wheels at x (N,) with speeds v and
        accelerations a, stacked as (4, N) (or (4, N, K) for a batch state); 0 for a wheel
        off the deck, beyond [0, L] by more than END_SLACK L: the approach road is rigid and level."""
        x = np.asarray(x, dtype=float)
        out = np.zeros((4,) + x.shape + np.shape(q)[1:])
        on = self.on_deck(x, END_SLACK * self.modes.beam.length)
        if on.any():
            v, a = (np.broadcast_to(np.asarray(arr, dtype=float), x.shape)[on] for arr in (v, a))
            out[0][on], out[1][on], out[2][on] = self.surface(q, qd, qdd, x[on], v, a)
            mobility = self.mobility(x[on])
            out[3][on] = mobility.reshape(mobility.shape + (1,) * (np.ndim(q) - 1))
        return out

    def monitor(self, q):
        """Deflection w (m, upward) and sagging moment EI w'' (N m) at the monitor points."""
        phi, ei_phi2 = self._monitor_shapes
        return phi.T @ q, ei_phi2.T @ q

    def mobility(self, x):
        """Point mobility sum_j Phi_j(x)^2 / m_j (1/kg) of the bare deck at positions x: the
        inverse of its effective mass for a point impulse (docs/readings.md, Impact)."""
        phi = self.modes.shapes(np.asarray(x, dtype=float), (0,))[0]
        return (phi * phi / self.modes.mass[:, None]).sum(axis=0)

    def mobility_matrix(self, x):
        """Impulse mobility matrix (1/kg), (N, N), of the bare deck between the points x (N,):
        sum_j Phi_j(x_i) Phi_j(x_l) / m_j, the velocity change at x_i per unit impulse at x_l.
        Symmetric (exactly) with ``mobility`` on its diagonal; the rows and columns of
        positions off the deck (beyond [0, L] by more than END_SLACK L, as ``under_wheels``) are 0."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.zeros((x.size, x.size))
        on = np.flatnonzero(self.on_deck(x, END_SLACK * self.modes.beam.length))
        if on.size:
            phi = self.modes.shapes(x[on], (0,))[0]
            A = phi.T @ (phi / self.modes.mass[:, None])
            A = 0.5 * (A + A.T)                        # a + b == b + a: symmetric to the bit
            A[np.diag_indices(on.size)] = self.mobility(x[on])
            out[np.ix_(on, on)] = A
        return out

    def impulse(self, qd, x, J):
        """Modal velocities just after point impulses J (N s, upward on the wheels at x (N,),
        so downward on the deck): qd - sum_i Phi(x_i) J_i / m, the displacements and
        accelerations unchanged (a perfectly plastic impact: docs/readings.md, Impact).
        A position off the deck (beyond [0, L] by more than END_SLACK L, as
        ``mobility_matrix``) applies nothing.  qd (n,) or (n, K); J (N,) or (N, K).  With no
        nonzero impulse on the deck, a copy of qd, bit for bit."""
        qd = np.array(qd, dtype=float)
        x, J = np.atleast_1d(np.asarray(x, dtype=float)), np.asarray(J, dtype=float)
        on = self.on_deck(x, END_SLACK * self.modes.beam.length)
        if not np.any(J[on]):
            return qd
        phi = self.modes.shapes(x[on], (0,))[0]
        dqd = (phi @ J[on]) / self.modes.mass.reshape((-1,) + (1,) * (J.ndim - 1))
        return qd - dqd.reshape(dqd.shape + (1,) * (qd.ndim - dqd.ndim))

    def kinetic_energy(self, qd):
        """Kinetic energy (J) of the bridge, 1/2 sum_j m_j qd_j^2 (the shapes are orthogonal
        in the mass), for modal velocities qd (n,) (or (n, K): one per column)."""
        qd = np.asarray(qd, dtype=float)
        m = self.modes.mass.reshape((-1,) + (1,) * (qd.ndim - 1))
        return 0.5 * (m * qd * qd).sum(axis=0)

    def velocity_field(self, qd, x):
        """Deck velocity dw/dt (m/s) at positions x."""
        return self.modes.shapes(np.asarray(x, dtype=float), (0,))[0].T @ qd

    def point_velocity(self, qd):
        """``velocity_field`` at the bridge's ``points`` (shapes evaluated once, at construction)."""
        return self._point_shapes.T @ qd
