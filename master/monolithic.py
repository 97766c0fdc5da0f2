"""The discrete coupled equations that both solvers satisfy.

One step couples the modal bridge (``vbi_kernels.bridge.modal``) and the vehicles
(``vbi_kernels.vehicle.model``), each advanced by the same Stepper, through the wheel forces F_s:

* the bridge sees F_s varying linearly over the step (so at Wilson's collocation time
  F_tau = F_0 + theta (F_1 - F_0));
* a wheel in contact rides the surface, u_tau = u_0 + theta (u_1 - u_0) likewise, and
  returns p_c = (M1+M2) g + M1 u'' + M2 y2'' at the end of the step (eq. 1);
* the step is consistent when F_1 = p_c for every wheel in contact.

Each step is affine in F_1, so the monolithic solver evaluates it once with batch columns
(F_1 = 0 and one column per wheel) and solves the interface exactly; the co-simulation
master solves the same equations by iteration through the FMUs.  Wheels in flight carry no
force; a wheel in the impact phase carries the prescribed pulse.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from fmus.build import DECK_POINTS
from vbi_kernels.bridge.modal import ModalBridge
from vbi_kernels.bridge.static import StaticReference
from vbi_kernels.vehicle.phases import WheelState, contact_step, free_step
from vbi_kernels.vehicle.tyre import tyre_force

from .crossing import Crossing
from .impact import plastic_impulses
from .state import AHEAD, CONTACT, FLIGHT, GONE, IMPACT, TYRE, State

__all__ = ["CoupledSystem"]


MAX_NEWTON, NEWTON_TOL = 50, 1e-12
MOTION = ("y1", "y1d", "y1dd", "y2", "y2d", "y2dd")   # State's wheel and body motion


class CoupledSystem:
    """Bridge, fleet and speed law with the step of the coupled equations: the monolithic
    implementation of the System protocol (system.py)."""

    def __init__(self, bridge: ModalBridge, fleet, speed, g: float, tyre=None):
        """``tyre``: a vbi_kernels.vehicle.tyre.Tyre for compliant contact, None for rigid contact."""
        self.bridge, self.fleet, self.speed, self.g, self.tyre = bridge, fleet, speed, g, tyre
        self.stepper = bridge.stepper
        self.weight = fleet.weight(g)
        self.crossing = Crossing(speed, fleet.offset, bridge.modes.beam.length)
        self.t_enter, self.t_leave = self.crossing.t_enter, self.crossing.t_leave
        self.static = StaticReference(bridge.modes.beam, bridge.monitors)
        self.deck_points = np.linspace(0.0, self.length, DECK_POINTS)

    # -- what the solver loop and the recorder read (the co-simulation system has the same) --
    @property
    def beam(self):
        return self.bridge.modes.beam

    @property
    def length(self) -> float:
        return self.bridge.modes.beam.length

    @property
    def monitors(self):
        return self.bridge.monitors

    def monitor(self, state: State):
        """Deflection (m) and sagging moment (N m) at the monitor points."""
        return self.bridge.monitor(state.q)

    def velocity_profile(self, state: State):
        """Deck velocity dw/dt (m/s) along the span: (positions (m), velocities), at the
        points of the bridge FMU's default build."""
        return self.deck_points, self.bridge.velocity_field(state.qd, self.deck_points)

    def static_peaks(self, before, after: State):
        """The lowest static deflection and largest static moment at the monitors under the
        axle loads, over the step from ``before`` to ``after`` (None: at ``after``'s instant)."""
        if before is None:
            w, M = self.static.response(self.positions(after.t), self.weight)
            return w, M
        t0 = before.t
        return self.static.step_extremes(self.positions(t0), self.speed.speed(t0), self.speed.acceleration(t0),
                                         after.t - t0, self.weight)

    def kinetic_energy(self, state: State) -> float:
        """Bridge plus the wheels on or over it (J)."""
        return self.bridge.kinetic_energy(state.qd) + state.wheel_energy(self.fleet.M1)

    def plastic(self, state: State, s: int) -> State:
        """The state just after a perfectly plastic impact of wheel s, the wheel back on the
        deck: the velocity jumps, then the re-attach instant."""
        J, wheels, dqd = self.plastic_impulses(state, s)
        y1d = state.y1d.copy()
        y1d[wheels] += J / self.fleet.M1[wheels]
        kicked = replace(state, qd=state.qd + dqd, y1d=y1d)
        return self.instant(kicked.with_vehicle(s, mode=CONTACT, pulse=None))

    def plastic_impulse(self, state: State, s: int) -> float:
        """The impulse (N s) of a perfectly plastic impact of wheel s."""
        return float(self.plastic_impulses(state, s)[0][0])

    # -- kinematics -------------------------------------------------------------------
    def positions(self, t) -> np.ndarray:
        return self.crossing.positions(t)

    def initial_state(self) -> State:
        n, N = self.bridge.n, self.fleet.n
        zn, zN = np.zeros(n), np.zeros(N)
        return State(0.0, zn, zn, zn, *(zN,) * 9, np.full(N, AHEAD), (None,) * N)

    def kinematic_times(self) -> np.ndarray:
        """Sorted entry and exit times of all vehicles (s)."""
        return self.crossing.kinematic_times()

    def enter_and_leave(self, state: State, tol: float) -> State:
        """Vehicles reaching the bridge at ``state.t`` come on in static equilibrium, wheel on
        the deck; those reaching its far end leave it.  An instant (see ``instant``) if anything changed."""
        t = state.t
        entering, leaving = self.crossing.arrivals(state, tol)
        if not (len(entering) or len(leaving)):
            return state
        mode, F = state.mode.copy(), state.F.copy()
        y1, y2, y2d = state.y1.copy(), state.y2.copy(), state.y2d.copy()
        if len(entering):
            u = self.bridge.surface(state.q, state.qd, state.qdd, self.positions(t)[entering],
                                    self.speed.speed(t), self.speed.acceleration(t))[0]
            # the wheel force starts from the axle load it carried on the approach (an FMU
            # master passes it on to the bridge, which ignores forces off the deck)
            mode[entering], F[entering] = (CONTACT if self.tyre is None else TYRE), self.weight[entering]
            y1[entering], y2[entering], y2d[entering] = u, u, 0.0
        mode[leaving], F[leaving] = GONE, 0.0
        return self.instant(replace(state, mode=mode, F=F, y1=y1, y2=y2, y2d=y2d))

    def instant(self, state: State) -> State:
        """The state at the instant ``state.t`` after a switch: the limit of a vanishing step
        (``Stepper.step`` with h = 0), which is what the FMUs take as a very short step."""
        return self.advance(state, 0.0)

    # -- the step ------------------------------------------------------------------------
    def advance(self, state: State, h: float) -> State:
        """Advance by ``h`` (s) with the vehicles' modes fixed; ``h = 0`` is an instant."""
        st, theta = self.stepper, self.stepper.theta
        t0, t1 = state.t, state.t + h
        mode = state.mode
        C = np.flatnonzero(mode == CONTACT)          # rigid contact: y1 = u
        T = np.flatnonzero(mode == TYRE)             # compliant contact: wheel on its tyre
        A = np.flatnonzero((mode == FLIGHT) | (mode == IMPACT))   # off the deck: P = 0 or the pulse
        X = np.concatenate([C, T])                   # wheels whose force is an unknown
        # a wheel's force goes linearly from its value at the start to the end's, also a
        # wheel leaving the deck (from the p_c it had there to 0, as the FMUs see it)
        loaded = np.concatenate([X, A])
        nC, nX = len(C), len(X)

        # Batch columns: F_1 = 0, then each unknown wheel force in turn set to its axle load;
        # the step is affine in F_1, so the columns give it exactly.
        scale = self.weight[X]
        F1 = np.zeros((len(loaded), 1 + nX))
        F1[:nX, 1:] = np.diag(scale)
        P1 = np.array([state.pulses[s](t1) if mode[s] == IMPACT else 0.0 for s in A])
        F1[nX:, :] = P1[:, None]
        # ModalBridge.advance with one sub-step, the loaded wheels' positions from the speed
        # law itself (advance's x0 + v0 s + a0 s^2/2 rounds differently: located events move)
        x_tau = self.positions(t0 + theta * h)[loaded]
        F_tau = st.at_collocation(state.F[loaded][:, None], F1)
        q, qd, qdd = self.bridge.step(h, state.q[:, None], state.qd[:, None], state.qdd[:, None], x_tau, F_tau)

        x1, v1, a1 = self.positions(t1), self.speed.speed(t1), self.speed.acceleration(t1)
        u, ud, udd = self.bridge.surface(q, qd, qdd, x1[X], v1, a1)
        # the wheels in contact ride the surface from their start state (phases.contact_step),
        # the tyre wheels carry their force linear to the unknown F_1 (phases.free_step)
        wc = contact_step(st, h, self.fleet.take(C), self._wheels(state, C, True), u[:nC], ud[:nC], udd[:nC], self.g)
        cols = dict(q=q, qd=qd, qdd=qdd, u=u, ud=ud, udd=udd, y2=wc.y2, y2d=wc.y2d, y2dd=wc.y2dd, pc=wc.p_c)
        if len(T):
            wt = free_step(st, h, self.fleet.take(T), self._wheels(state, T, True), F1[nC:nX], self.g)
            cols.update({"T" + name: getattr(wt, name) for name in MOTION})
        F_x = self._interface(cols, C, T, scale)
        if nX:
            weights = F_x / scale

            def combine(arr):  # a zero step returns the unchanged state as one column
                if arr.shape[-1] == 1:
                    return arr[..., 0]
                return arr[..., 0] + (arr[..., 1:] - arr[..., :1]) @ weights
        else:
            def combine(arr):
                return arr[..., 0]

        out = {k: combine(v) for k, v in cols.items()}
        new = {name: getattr(state, name).copy() for name in MOTION + ("u", "ud", "F")}
        new["u"][X], new["ud"][X] = out["u"], out["ud"]
        new["y1"][C], new["y1d"][C], new["y1dd"][C] = out["u"][:nC], out["ud"][:nC], out["udd"][:nC]
        new["y2"][C], new["y2d"][C], new["y2dd"][C] = out["y2"], out["y2d"], out["y2dd"]
        for name in MOTION if len(T) else ():
            new[name][T] = out["T" + name]
        new["F"][X] = F_x

        if len(A):  # wheels off the deck: flight (P = 0) or the impact pulse
            wa = free_step(st, h, self.fleet.take(A), self._wheels(state, A), P1, self.g)
            for name in MOTION:
                new[name][A] = getattr(wa, name)
            new["u"][A], new["ud"][A], _ = self.bridge.surface(out["q"], out["qd"], out["qdd"], x1[A], v1, a1)
            new["F"][A] = wa.p_c
        return replace(state, t=t1, q=out["q"], qd=out["qd"], qdd=out["qdd"], **new)

    def _interface(self, cols, C, T, scale):
        """Solve F_1 = p_c(F_1) (rigid, eq. 1) and F_1 = tyre force (compliant) from the
        batch columns: directly when all wheels are rigid, else by Newton's method."""
        nC, nX = len(C), len(C) + len(T)
        if nX == 0:
            return np.zeros(0)
        pc = cols["pc"]                       # eq. 1 of each column (phases.contact_step)

        def affine(arr):                      # value at F = 0 and d(value)/dF
            arr = np.broadcast_to(arr, arr.shape[:-1] + (1 + nX,))
            return arr[..., 0], (arr[..., 1:] - arr[..., :1]) / scale

        pc0, dpc = affine(pc)
        if not len(T):
            return np.linalg.solve(np.eye(nC) - dpc, pc0)

        e0, de = affine(cols["u"][nC:] - cols["Ty1"])
        ed0, ded = affine(cols["ud"][nC:] - cols["Ty1d"])
        weight_t = self.weight[T]
        F = np.concatenate([pc0, weight_t])
        for _ in range(MAX_NEWTON):
            e, ed = e0 + de @ F, ed0 + ded @ F
            Ft, dFe, dFed = tyre_force(self.tyre, weight_t, e, ed)
            residual = np.concatenate([pc0 + dpc @ F - F[:nC], Ft - F[nC:]])
            if np.max(np.abs(residual)) <= NEWTON_TOL * self.weight.max():
                return F
            jac = np.vstack([dpc, dFe[:, None] * de + dFed[:, None] * ded]) - np.eye(nX)
            F = F - np.linalg.solve(jac, residual)
        raise RuntimeError(f"tyre contact forces did not converge in {MAX_NEWTON} Newton iterations "
                           f"(residual {np.max(np.abs(residual)):.3g} N)")

    @staticmethod
    def _wheels(state: State, idx, column=False) -> WheelState:
        """The wheels ``idx`` of ``state`` (their force F as p_c), with one batch column if ``column``."""
        return WheelState(*(getattr(state, name)[idx][:, None] if column else getattr(state, name)[idx]
                            for name in MOTION + ("F",)))

    # -- impacts -----------------------------------------------------------------------
    def plastic_impulses(self, state: State, s: int):
        """Perfectly plastic impact of wheel ``s`` on the deck (docs/readings.md, Impact).

        Impulse J_s (up on the wheel, down on the deck) closes the approach velocity; wheels
        already in contact take reaction impulses that keep them on the deck.  Returns
        (impulses (1 + nC,), wheel indices, modal velocity change (n,)).
        """
        wheels = np.concatenate([[s], np.flatnonzero(state.mode == CONTACT)])
        phi = self.bridge.modes.shapes(self.positions(state.t)[wheels], (0,))[0]
        J = plastic_impulses(phi.T @ (phi / self.bridge.modes.mass[:, None]), self.fleet.M1[wheels],
                             state.ud[s] - state.y1d[s])
        return J, wheels, -(phi @ J) / self.bridge.modes.mass
