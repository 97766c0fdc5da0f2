"""When each vehicle is where: the group's speed law over a bridge of known length.

Both systems use it: the monolithic one with the length of its own beam, the co-simulation
with the bridge FMU's ``length`` output (docs/interface.md): kinematics is the master's
own business, not a model of the bridge.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vbi_kernels.vehicle.kinematics import SpeedLaw

from .state import AHEAD, GONE, State

__all__ = ["Crossing", "moving", "on_road"]


@dataclass(frozen=True)
class Crossing:
    """Vehicles ``offsets`` (m) behind the front of a group moving by ``speed`` over a
    bridge of ``length`` (m); ``t_enter``, ``t_leave`` (s) when each reaches x = 0 and L."""

    speed: SpeedLaw
    offsets: np.ndarray
    length: float
    t_enter: np.ndarray = field(init=False)
    t_leave: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "offsets", np.asarray(self.offsets, dtype=float))
        object.__setattr__(self, "t_enter", np.array([self.speed.time_at(0.0, o) for o in self.offsets]))
        object.__setattr__(self, "t_leave", np.array([self.speed.time_at(self.length, o) for o in self.offsets]))

    def positions(self, t) -> np.ndarray:
        """Positions (m) of the vehicles at time t."""
        return self.speed.position(t, self.offsets)

    def kinematic_times(self) -> np.ndarray:
        """Sorted entry and exit times of all vehicles (s)."""
        return np.unique(np.concatenate([self.t_enter, self.t_leave]))

    def arrivals(self, state: State, tol: float):
        """Indices of the vehicles reaching the bridge, and of those reaching its far end, at
        ``state.t`` (within ``tol`` s)."""
        t = state.t
        entering = np.flatnonzero((state.mode == AHEAD) & (self.t_enter <= t + tol))
        leaving = np.flatnonzero((state.mode != GONE) & (state.mode != AHEAD) & (self.t_leave <= t + tol))
        return entering, leaving


def moving(axles, mode) -> np.ndarray:
    """The vehicles that are stepped (``axles``: each vehicle's slice of the axle arrays):
    not wholly ahead of the bridge nor wholly past it."""
    starts = [ax.start for ax in axles]
    off = (np.logical_and.reduceat(mode == AHEAD, starts) | np.logical_and.reduceat(mode == GONE, starts))
    return np.flatnonzero(~off)


def on_road(axles, mode) -> np.ndarray:
    """(n_axles,) bool: the axles off the bridge of the vehicles partly on it, which ride the
    flat road (docs/vehicles.md, In a crossing)."""
    road = np.zeros(len(mode), bool)
    for j in moving(axles, mode):
        road[axles[j]] = True
    return road & ((mode == AHEAD) | (mode == GONE))
