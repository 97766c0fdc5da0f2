"""What evolves in a coupled simulation: the vehicles' contact modes and the State that
both systems (monolithic.CoupledSystem, fmu_system.CosimSystem) advance."""
from __future__ import annotations

from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np

__all__ = ["Mode", "AHEAD", "CONTACT", "FLIGHT", "IMPACT", "GONE", "TYRE", "State"]


class Mode(IntEnum):
    """What a vehicle is doing (``State.mode``, the Result's ``mode`` histories)."""

    AHEAD = 0     # not yet on the bridge (on the flat approach)
    CONTACT = 1   # rigid contact: the wheel rides the deck (p_c is an unknown)
    FLIGHT = 2    # separated: free flight under gravity
    IMPACT = 3    # re-contact: the matched impact pulse acts
    GONE = 4      # past the far end (on the flat road beyond)
    TYRE = 5      # compliant contact: the wheel on its tyre (separates by itself)


# plain ints for the hot paths: comparing an array with an IntEnum member looks up numpy's
# hooks on the enum class at every comparison (measured: 3 % of a monolithic run)
AHEAD, CONTACT, FLIGHT, IMPACT, GONE, TYRE = (int(m) for m in Mode)


@dataclass(frozen=True)
class State:
    """Everything that evolves, at time ``t`` (s).

    Arrays over the axles (N,) number every vehicle's axles in turn (a 2-DOF vehicle has
    one: its wheel); the body arrays (B,) every vehicle's body DOFs in turn (the 2-DOF
    vehicle's one is y2; LinearVehicle.body_dofs).

    q, qd, qdd : (n,) modal co-ordinates and rates.
    y1, y1d, y1dd : (N,) axle motion (m, m/s, m/s^2), upward from static equilibrium; an
        axle in contact has y1 = u.
    y2, y2d, y2dd : (B,) body motion (m or rad, and rates), likewise.
    u, ud : (N,) deck surface under each axle on the bridge and its total rate.
    F : (N,) upward force on each axle (N): of the deck, p_c in contact, the pulse in
        impact, 0 in flight; of the flat road for an axle off the bridge of a vehicle
        partly on it; 0 for a vehicle wholly off the bridge.
    mode : (N,) int, a Mode.
    pulses : (N,) impact pulse of each axle in the impact phase, else None.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    y1: np.ndarray
    y1d: np.ndarray
    y1dd: np.ndarray
    y2: np.ndarray
    y2d: np.ndarray
    y2dd: np.ndarray
    u: np.ndarray
    ud: np.ndarray
    F: np.ndarray
    mode: np.ndarray
    pulses: tuple

    def with_axle(self, s, **values) -> "State":
        """A copy with entries ``s`` of the named per-axle arrays replaced."""
        changes = {}
        for name, value in values.items():
            if name == "pulse":
                pulses = list(self.pulses)
                pulses[s] = value
                changes["pulses"] = tuple(pulses)
            else:
                arr = getattr(self, name).copy()
                arr[s] = value
                changes[name] = arr
        return replace(self, **changes)

    def wheel_energy(self, M1) -> float:
        """Kinetic energy (J) of the axles (unsprung masses M1, kg) on or over the bridge; the
        bodies' velocities never jump (with a diagonal mass matrix), so they are left out."""
        on = (self.mode != AHEAD) & (self.mode != GONE)
        return 0.5 * np.sum(M1[on] * self.y1d[on]**2)

    @property
    def gap(self) -> np.ndarray:
        """Wheel height above the deck, y1 - u (m); 0 for wheels in rigid contact or off the
        bridge (negative on a compressed tyre)."""
        airborne = (self.mode == FLIGHT) | (self.mode == IMPACT) | (self.mode == TYRE)
        return np.where(airborne, self.y1 - self.u, 0.0)
