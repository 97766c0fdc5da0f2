"""Prescribed horizontal motion of the vehicle group: constant speed or constant acceleration."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common.errors import ParameterError, check_finite, check_positive

__all__ = ["SpeedLaw"]


@dataclass(frozen=True)
class SpeedLaw:
    """Front of the group at X(t) = x0 + v0 t + a t^2 / 2.

    Attributes
    ----------
    v0 : float  speed at t = 0 (m/s), > 0
    a : float   constant acceleration (m/s^2); negative brakes
    x0 : float  front position at t = 0 (m)
    """

    v0: float
    a: float = 0.0
    x0: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "v0", check_positive("v0", self.v0))
        object.__setattr__(self, "a", check_finite("a", self.a))
        object.__setattr__(self, "x0", check_finite("x0", self.x0))

    def position(self, t, offset=0.0):
        """x(t) of a vehicle ``offset`` metres behind the front (m)."""
        if self.a == 0:   # no 0 * inf where t^2 overflows
            return self.x0 - offset + self.v0 * np.asarray(t, dtype=float)
        return self.x0 - offset + self.v0 * t + 0.5 * self.a * np.square(t)

    def speed(self, t):
        """v(t) (m/s)."""
        return self.v0 + self.a * np.asarray(t, dtype=float)

    def acceleration(self, t):
        """a(t) (m/s^2)."""
        return np.full(np.shape(t), self.a) if np.ndim(t) else self.a

    def time_at(self, x, offset=0.0) -> float:
        """First time >= 0 at which a vehicle ``offset`` behind the front reaches ``x`` (s).

        Raises ParameterError('a', ...) if the group stops before it gets there.
        """
        distance = x + offset - self.x0
        if distance <= 0:
            return 0.0
        if self.a == 0:
            return distance / self.v0
        disc = self.v0**2 + 2.0 * self.a * distance
        if disc < 0:
            raise ParameterError("a", self.a, f"the group stops after {self.v0**2 / (-2 * self.a):.6g} m, "
                                              f"before reaching x = {x:.6g} m")
        # the smaller positive root, written to avoid cancellation
        return 2.0 * distance / (self.v0 + np.sqrt(disc))
