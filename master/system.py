"""The System protocol: what the event loop (``solver.solve``) needs from a coupled system.

Two systems implement it: ``monolithic.CoupledSystem`` solves the coupled step directly,
``fmu_system.CosimSystem`` solves the same discrete equations by iterating through the
FMUs.  The loop never looks inside either: event detection, location (``events.locate``),
mode switches and the impact matching are written once, over ``advance``.

Units: SI throughout (s, m, N); arrays are over the axles (N,) unless said otherwise
(State: every vehicle's axles in turn).
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .state import State

__all__ = ["System"]


@runtime_checkable
class System(Protocol):
    """A bridge, a fleet of vehicles and a speed law, advanced one step at a time."""

    # -- what it is made of (read by the loop and the recorder) -------------------------
    length: float           # total length of the bridge (m)
    weight: np.ndarray      # static axle loads (N): (M1 + M2) g for the 2-DOF vehicle
    t_enter: np.ndarray     # time each axle reaches x = 0 (s)
    t_leave: np.ndarray     # time each axle reaches the far end (s)
    monitors: tuple         # monitor positions (m)
    vehicle_of: np.ndarray  # the vehicle of each axle (int)
    axle_of: np.ndarray     # its index among that vehicle's axles (int)
    bodies_of: tuple        # each axle's vehicle's body DOFs (indices into State.y2)
    body_labels: tuple      # (vehicle, label) of each body DOF
    crossing: object        # the speed law over the bridge (crossing.Crossing; offsets per axle)

    def positions(self, t) -> np.ndarray:
        """Axle positions along the bridge at time t (m)."""

    def kinematic_times(self) -> np.ndarray:
        """Sorted entry and exit times of all axles (s): the loop steps to each."""

    def initial_state(self) -> State:
        """Everything at rest, every axle AHEAD."""

    # -- the step and its instants ------------------------------------------------------
    def advance(self, state: State, h: float) -> State:
        """The state after a step of h (s) with the axles' modes fixed; h = 0 is an
        instant (the limit of a vanishing step)."""

    def instant(self, state: State) -> State:
        """The state at ``state.t`` after a switch of modes (``advance(state, 0)``)."""

    def enter_and_leave(self, state: State, tol: float) -> State:
        """Axles reaching the bridge (within ``tol`` s) come onto the deck (a vehicle at rest
        in static equilibrium), those reaching the far end leave; ``state`` itself if
        nothing changed."""

    # -- impacts --------------------------------------------------------------------------
    def plastic_impulse(self, state: State, s: int) -> float:
        """The impulse (N s) of a perfectly plastic impact of axle s at ``state.t``: the
        impact matching's starting point."""

    def plastic(self, state: State, s: int) -> State:
        """The state just after a perfectly plastic impact of axle s, back on the deck (the
        velocities jump, then the re-attach instant)."""

    # -- outputs ----------------------------------------------------------------------------
    def monitor(self, state: State):
        """Deflection (m) and sagging moment (N m) at the monitor points."""

    def velocity_profile(self, state: State):
        """Deck velocity dw/dt along the span: (positions (m), velocities (m/s))."""

    def static_accumulator(self):
        """The static reference of D_d and D_m for one run: an object whose ``add(before,
        after)`` takes each recorded step (``before`` None: ``after``'s instant alone) and
        whose ``extremes()`` then gives the lowest static deflection (m, up) and the largest
        static sagging moment (N m) at each monitor under the axle loads, over the steps'
        ends and every instant inside one at which an axle stands on a monitor point."""

    def kinetic_energy(self, state: State) -> float:
        """Bridge plus the unsprung masses on or over it (J)."""
