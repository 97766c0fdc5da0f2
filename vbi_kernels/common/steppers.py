"""Time steppers of the Newmark family with Wilson's collocation.

One class serves both integrators of the project:

* Wilson-theta (linear acceleration, beta = 1/6, gamma = 1/2, collocation at t + theta*h),
  the paper's integrator with theta = 1.4;
* Newmark average acceleration (beta = 1/4, gamma = 1/2, theta = 1).

The step solves ``M a + C v + K x = f`` at the collocation time ``t + theta*h`` for the
acceleration there, then interpolates back to ``t + h``.  Matrices may be 1-D (diagonal,
as for the modal bridge) or 2-D (dense, as for a vehicle); the state may carry trailing
batch columns, which the monolithic solver uses to get the exact affine dependence of a
step on its interface forces in one call.

The one stepper of the project: the monolithic solver and both FMU slaves use it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = ["Stepper", "make_stepper", "INTEGRATORS", "MAX_THETA"]

#: Largest Wilson theta accepted (1.4 is the paper's; beyond ~2 accuracy is poor anyway).
MAX_THETA = 10.0


@dataclass(frozen=True)
class Stepper:
    """Newmark-family stepper with collocation parameter ``theta``.

    Attributes
    ----------
    name : str
        ``"wilson"`` or ``"newmark"``.
    beta, gamma : float
        Newmark parameters (dimensionless).
    theta : float
        Collocation factor (dimensionless, >= 1); the equation of motion is enforced at
        ``t + theta*h`` and loads there are extrapolated linearly from the step's ends.
    """

    name: str
    beta: float
    gamma: float
    theta: float

    def __post_init__(self):
        for field in ("beta", "gamma", "theta"):
            value = getattr(self, field)
            if not np.isfinite(value) or value <= 0:
                raise ParameterError(field, value, "must be a positive finite number")
        if self.theta < 1:
            raise ParameterError("theta", self.theta, "must be >= 1 (>= 1.37 for unconditional stability)")
        if self.theta > MAX_THETA:   # loads extrapolated that far past the step: singular or overflowing
            raise ParameterError("theta", self.theta, f"must be at most {MAX_THETA:g}")

    @classmethod
    def wilson(cls, theta: float = 1.4) -> "Stepper":
        """Wilson-theta; unconditionally stable for theta >= 1.37 (default 1.4, the paper's)."""
        return cls("wilson", 1.0 / 6.0, 0.5, float(theta))

    @classmethod
    def newmark(cls) -> "Stepper":
        """Newmark average acceleration (trapezoidal rule)."""
        return cls("newmark", 0.25, 0.5, 1.0)

    @property
    def consistent(self) -> "Stepper":
        """This stepper collocated at the step's end (theta = 1): its zero step gives the
        acceleration that satisfies the equation of motion, for initial conditions."""
        return Stepper(self.name, self.beta, self.gamma, 1.0)

    def at_collocation(self, f0, f1):
        """A quantity known at both ends of the step, extrapolated to ``t + theta*h``."""
        return f0 + self.theta * (f1 - f0)

    def step(self, h, m, c, k, x, v, a, f_tau):
        """Advance ``(x, v, a)`` by ``h``.

        Parameters
        ----------
        h : float
            Step length (s), >= 0.  ``h == 0`` is the limit of a vanishing step (an
            instant, as a master takes it with a very short step): x and v are kept and
            the acceleration moves 1/theta of the way to the one the equation of motion
            gives at the load (all the way for Newmark).  ``consistent.step(0, ...)``
            gives that acceleration itself (initial conditions).
        m, c, k : ndarray, shape (n,), (n, n) or (..., n, n)
            Mass, damping and stiffness at the collocation time: diagonal if 1-D (then
            the state may be (n,) or broadcast against it), else dense or a stack of
            independent small systems (then the state is (..., n)).
        x, v, a : ndarray
            Displacement, velocity, acceleration at the start of the step.
        f_tau : ndarray, shape like ``x``
            Load at the collocation time ``t + theta*h``.

        Returns
        -------
        x1, v1, a1 : ndarray
            State at ``t + h``.
        """
        tau = self.theta * h
        x_pred = x + tau * v + (0.5 - self.beta) * tau * tau * a
        v_pred = v + (1.0 - self.gamma) * tau * a
        gain_c, gain_k = self.gamma * tau, self.beta * tau * tau
        if np.ndim(m) == 1:  # diagonal: broadcast over trailing batch columns of the state
            m, c, k = (np.reshape(arr, (-1,) + (1,) * (np.ndim(f_tau) - 1)) for arr in (m, c, k))
            a_tau = (f_tau - c * v_pred - k * x_pred) / (m + gain_c * c + gain_k * k)
        else:  # dense (n, n), or a stack (..., n, n) of small systems
            rhs = f_tau - _matvec(c, v_pred) - _matvec(k, x_pred)
            try:
                a_tau = np.linalg.solve(m + gain_c * c + gain_k * k, rhs[..., None])[..., 0]
            except np.linalg.LinAlgError:   # a bare 'singular matrix' would name nothing
                raise FloatingPointError("the step's effective mass matrix is singular in floating point: a "
                                         "parameter too large or too small for finite arithmetic?") from None
        return self._end(h, x, v, a, a_tau)

    def step_columns(self, h, m, c, k, x, v, a, f_tau):
        """``step`` for dense (n, n) matrices and states (n, K): the DOFs first, K
        independent columns (the same numbers as ``step`` on the transposed states)."""
        return tuple(arr.T for arr in self.step(h, m, c, k, x.T, v.T, a.T, f_tau.T))

    def _end(self, h, x, v, a, a_tau):
        """The state at t + h from the start's and the collocated acceleration a_tau."""
        if h == 0:
            return x, v, a + (a_tau - a) / self.theta
        a1 = a + (a_tau - a) / self.theta
        x1 = x + h * v + h * h * ((0.5 - self.beta) * a + self.beta * a1)
        v1 = v + h * ((1.0 - self.gamma) * a + self.gamma * a1)
        return x1, v1, a1


#: the steppers by name (make_stepper)
INTEGRATORS = ("wilson", "newmark")


def make_stepper(name: str = "wilson", theta: float = 1.4) -> Stepper:
    """Stepper by name, one of INTEGRATORS: ``"wilson"`` (with ``theta``) or ``"newmark"``."""
    if name == "wilson":
        return Stepper.wilson(theta)
    if name == "newmark":
        return Stepper.newmark()
    raise ParameterError("integrator", name, f"must be one of {', '.join(map(repr, INTEGRATORS))}")


def _matvec(mat, vec):
    return np.einsum("...ij,...j->...i", mat, vec)
