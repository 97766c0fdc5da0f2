"""The vehicle's motion phases as steps of one state: contact, flight, impact, compliant.

What both the vehicle FMU and ``master.monolithic`` step (equations in ``model.py`` and
``tyre.py``; the FMU's input timing in fmus/vehicle/README.md):

* ``CONTACT`` (rigid, eq. 34): the wheel goes from its state at the step's start to the
  surface's over the step (collocated: y1_tau = y1_0 + theta (u_1 - y1_0), likewise y1'),
  ends on it, y1, y1', y1'' = u, u', u''; p_c is eq. (1) with u'' and y2'' at the end;
* ``FLIGHT`` / ``IMPACT`` (eqs. 51/59): the wheel force goes linearly from p_c (its value
  at the start) to P at the end (0 in flight), as the bridge sees it; p_c := P;
* ``COMPLIANT``: the tyre force linear between its end values, the end value the tyre
  force of the end state (``tyre.step_compliant_ends``); p_c := that force.

A mode switch changes the equations, not the state: the step carries the state into the
new phase.  An impulse on the wheel (``impulse``, a perfectly plastic impact) changes y1'
alone, before a step.  Every field of ``WheelState`` is an array over the wheels (N,),
possibly with trailing batch columns (N, K) (master.monolithic's affine columns); a phase
step is affine in its end inputs.  The codes 1, 2, 3 are the vehicle FMU's ``mode`` input; 5 is
master.state's TYRE.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from .model import GRAVITY, contact_force, step_contact, step_free
from .tyre import step_compliant_ends

__all__ = ["CONTACT", "FLIGHT", "IMPACT", "COMPLIANT", "PHASES", "CONTACT_MODELS", "FIELDS", "Inputs", "WheelState",
           "contact_step", "free_step", "compliant_step", "phase_step", "communication_step",
           "initial_state", "impulse", "wheel_outputs", "force_sensitivity", "SENSITIVITY_STEP"]

CONTACT, FLIGHT, IMPACT, COMPLIANT = 1, 2, 3, 5
PHASES = (CONTACT, FLIGHT, IMPACT, COMPLIANT)
#: rigid: the wheel is in CONTACT, FLIGHT or IMPACT as the master says; compliant: always
#: COMPLIANT, the tyre lets go by itself
CONTACT_MODELS = ("rigid", "compliant")
FIELDS = ("y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "p_c")


class Inputs(NamedTuple):
    """What the deck gives a wheel at one time: surface u (m), its total rate u' (m/s) and
    acceleration u'' (m/s^2) under the wheel, and the impact force P (N, up; IMPACT only)."""

    u: float
    ud: float
    udd: float
    P: float = 0.0

    def ramp(self, end: "Inputs", s: float) -> "Inputs":
        """The inputs the fraction ``s`` of the way from these to ``end`` (linear)."""
        return Inputs(*(x0 + s * (x1 - x0) for x0, x1 in zip(self, end)))


@dataclass(frozen=True)
class WheelState:
    """Wheel (y1) and body (y2) motion, up from static equilibrium (m, m/s, m/s^2), and the
    upward force of the deck on the wheel p_c (N); arrays (N,) or (N, K)."""

    y1: np.ndarray
    y1d: np.ndarray
    y1dd: np.ndarray
    y2: np.ndarray
    y2d: np.ndarray
    y2dd: np.ndarray
    p_c: np.ndarray

    @classmethod
    def one(cls, *values) -> "WheelState":
        """One wheel from the floats (y1, y1d, y1dd, y2, y2d, y2dd, p_c)."""
        return cls(*(np.array([float(v)]) for v in values))

    def floats(self) -> dict:
        """The fields of a one-wheel state as floats, by name."""
        return {name: float(np.ravel(getattr(self, name))[0]) for name in FIELDS}

    def pairs(self):
        """(Y, Yd, Ydd): (y1, y2) and their rates stacked on a last axis of 2."""
        return tuple(np.stack([getattr(self, a), getattr(self, b)], -1)
                     for a, b in (("y1", "y2"), ("y1d", "y2d"), ("y1dd", "y2dd")))

    @classmethod
    def from_pairs(cls, Y, Yd, Ydd, p_c) -> "WheelState":
        return cls(Y[..., 0], Yd[..., 0], Ydd[..., 0], Y[..., 1], Yd[..., 1], Ydd[..., 1], p_c)


def contact_step(stepper, h, fleet, state: WheelState, u1, ud1, udd1, g=GRAVITY) -> WheelState:
    """Rigid contact over one step to the surface (u1, ud1, udd1) at its end (eqs. 34, 1)."""
    y2 = step_contact(stepper, h, fleet, state.y2, state.y2d, state.y2dd,
                      stepper.at_collocation(state.y1, u1), stepper.at_collocation(state.y1d, ud1))
    shape = (-1,) + (1,) * (np.ndim(y2[2]) - 1)
    p_c = contact_force(np.reshape(fleet.M1, shape), np.reshape(fleet.M2, shape), udd1, y2[2], g)
    return WheelState(u1, ud1, udd1, *y2, p_c)


def free_step(stepper, h, fleet, state: WheelState, P1, g=GRAVITY) -> WheelState:
    """Off the deck over one step (eqs. 51/59), the wheel force linear from ``state.p_c``
    to ``P1`` (N, up; 0 in flight) at the end; the end state carries p_c = P1."""
    P_tau = stepper.at_collocation(state.p_c, P1)    # p_c: the force at the start
    Y, Yd, Ydd = step_free(stepper, h, fleet, *state.pairs(), P_tau, g)
    return WheelState.from_pairs(Y, Yd, Ydd, np.zeros_like(P_tau) + P1)


def compliant_step(stepper, h, fleet, tyre, state: WheelState, u1, ud1, g=GRAVITY) -> WheelState:
    """On the tyre over one step to the surface (u1, ud1) at its end; (N,) arrays only."""
    Y, Yd, Ydd, F1 = step_compliant_ends(stepper, h, fleet, tyre, *state.pairs(), state.p_c, u1, ud1, g)
    return WheelState.from_pairs(Y, Yd, Ydd, F1)


def phase_step(stepper, h, fleet, phase, state: WheelState, end: Inputs, tyre=None, g=GRAVITY) -> WheelState:
    """One step of ``phase`` (a code of PHASES) with the inputs ``end`` at its end; h = 0 is
    an instant (Stepper.step)."""
    if phase == CONTACT:
        return contact_step(stepper, h, fleet, state, end.u, end.ud, end.udd, g)
    if phase in (FLIGHT, IMPACT):
        return free_step(stepper, h, fleet, state, end.P if phase == IMPACT else 0.0, g)
    if phase == COMPLIANT:
        return compliant_step(stepper, h, fleet, tyre, state, end.u, end.ud, g)
    raise ValueError(f"phase {phase!r}: must be one of {PHASES}")


def communication_step(stepper, h, fleet, phase, state: WheelState, start: Inputs, end: Inputs,
                       substeps=1, tyre=None, g=GRAVITY) -> WheelState:
    """``substeps`` equal steps of ``phase`` over h, the inputs linear from ``start`` (their
    values at the step's start) to ``end``: sub-step i ends with those at i/n of the way
    (the last exactly with ``end``)."""
    n = int(substeps)
    for i in range(1, n + 1):
        s = i / n
        state = phase_step(stepper, h / n, fleet, phase, state, end if i == n else start.ramp(end, s), tyre, g)
    return state


#: the compliant tyre's difference step, as a fraction of its static deflection
SENSITIVITY_STEP = 1e-6


def force_sensitivity(stepper, h, fleet, phase, state: WheelState, start: Inputs, end: Inputs,
                      substeps=1, tyre=None, g=GRAVITY) -> np.ndarray:
    """dp_c/d(u, u', u'', P), (N, 4): how the end-of-step contact force of
    ``communication_step`` (same arguments, h > 0) moves with its end-of-step inputs (N/m,
    N s/m, N s^2/m, -).  CONTACT, FLIGHT and IMPACT are affine in them: exact, the step of a
    vehicle at rest under unit end inputs (no gravity), one column per input.  COMPLIANT
    (the tyre's end force solves a scalar equation, and Hertz is not affine) by central
    differences of the whole step in u and u' (steps SENSITIVITY_STEP of the tyre's static
    deflection, and that over h), exact to rounding for a loaded linear tyre."""
    N = fleet.n
    if phase != COMPLIANT:
        zero = np.zeros((N, 4))
        rest = WheelState(*(zero,) * len(FIELDS))
        unit = Inputs(*(np.broadcast_to(row, (N, 4)) for row in np.eye(4)))
        return communication_step(stepper, h, fleet, phase, rest, Inputs(zero, zero, zero, zero), unit,
                                  substeps, tyre, 0.0).p_c
    out = np.zeros((N, 4))
    du = SENSITIVITY_STEP * np.asarray(tyre.static_deflection(fleet.weight(g)), dtype=float)
    for k, delta in ((0, du), (1, du / h)):
        force = []
        for sign in (1.0, -1.0):
            shifted = end._replace(**{end._fields[k]: np.asarray(end[k], dtype=float) + sign * delta})
            force.append(communication_step(stepper, h, fleet, phase, state, start, shifted, substeps, tyre, g).p_c)
        out[:, k] = (force[0] - force[1]) / (2.0 * delta)
    return out


def impulse(state: WheelState, fleet, J) -> WheelState:
    """The state just after impulses J (N s, upward on the wheels; (N,) or (N, K), or one
    number for all): y1' + J / M1, everything else (positions, accelerations, p_c) unchanged;
    in any phase (in CONTACT the next step carries the wheel to the surface as usual).
    With J = 0 ``state`` itself, bit for bit."""
    J = np.asarray(J, dtype=float)
    if not np.any(J):
        return state
    y1d = np.asarray(state.y1d)
    ndim = max(y1d.ndim, J.ndim)

    def wheels_first(a):                              # (N, ...): trailing batch axes appended
        return a.reshape(a.shape + (1,) * (ndim - a.ndim)) if a.ndim else a

    return replace(state, y1d=wheels_first(y1d) + wheels_first(J) / wheels_first(np.asarray(fleet.M1)))


def initial_state(stepper, fleet, phase, inputs: Inputs, tyre=None, g=GRAVITY) -> WheelState:
    """Static equilibrium on the surface, y1 = y2 = u, y1' = u', y2' = 0, with the
    accelerations and p_c of ``phase`` (the consistent zero step, Stepper.consistent):
    eq. 34 and eq. 1 in contact, the free equations with P (0 in flight), the tyre."""
    start = {COMPLIANT: fleet.weight(g), IMPACT: inputs.P}.get(phase, 0.0)
    n = fleet.n

    def full(x):
        return np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()

    rest = WheelState(full(inputs.u), full(inputs.ud), full(0.0), full(inputs.u), full(0.0), full(0.0), full(start))
    return phase_step(stepper.consistent, 0.0, fleet, phase, rest, inputs, tyre, g)


def wheel_outputs(phase, state: WheelState, u) -> dict:
    """One wheel's outputs as Python scalars: the fields of ``state``, ``gap`` = y1 - u (m)
    and ``in_contact`` (1 in CONTACT, or on a loaded tyre, else 0)."""
    out = state.floats()
    out["gap"] = out["y1"] - float(u)
    out["in_contact"] = int(out["p_c"] > 0.0) if phase == COMPLIANT else int(phase == CONTACT)
    return out
