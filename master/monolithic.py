"""The discrete coupled equations that both solvers satisfy.

One step couples the modal bridge (``vbi_kernels.bridge.modal``) and the vehicles
(``vbi_kernels.vehicle.linear_phases``, one ``LinearVehicle`` each: the paper's 2-DOF
vehicle is one with a body and an axle), each advanced by the same Stepper, through the
axle forces F_a:

* the bridge sees F_a varying linearly over the step (so at Wilson's collocation time
  F_tau = F_0 + theta (F_1 - F_0));
* an axle in contact rides the surface, u_tau = u_0 + theta (u_1 - u_0) likewise, and the
  vehicle's step returns its contact force p at the end (eq. 1 for the quarter car);
* the step is consistent when F_1 = p for every axle in contact.

Each step is affine in F_1, so the monolithic solver evaluates it once with batch columns
(F_1 = 0 and one column per axle force) and solves the interface exactly; the co-simulation
master solves the same equations by iteration through the FMUs.  Axles in flight carry no
force; an axle in the impact phase carries the prescribed pulse.  An axle of a vehicle
that is partly on the bridge rides the rigid flat road before and after it, at the deck's
level at its entry r(0) (held there, or on its tyre with compliant contact; its road
force kept in F); a vehicle wholly off the bridge is not stepped (docs/vehicles.md,
Entry and exit).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from fmus.build import DECK_POINTS
from vbi_kernels.bridge.modal import ModalBridge
from vbi_kernels.bridge.static import StaticReference
from vbi_kernels.vehicle.linear import LinearFleet
from vbi_kernels.vehicle.linear_impact import apply_impulses, fleet_mobility
from vbi_kernels.vehicle.linear_phases import LinearState, phase_step
from vbi_kernels.vehicle.phases import CONTACT as HELD, IMPACT as DRIVEN, Inputs
from vbi_kernels.vehicle.tyre import tyre_force

from .crossing import Crossing, moving as moving_vehicles, on_road
from .impact import plastic_on_deck
from .state import AHEAD, CONTACT, FLIGHT, GONE, IMPACT, TYRE, State

__all__ = ["CoupledSystem"]


MAX_NEWTON, NEWTON_TOL = 50, 1e-12
AXLE_MOTION, BODY_MOTION = ("y1", "y1d", "y1dd"), ("y2", "y2d", "y2dd")


class CoupledSystem:
    """Bridge, fleet and speed law with the step of the coupled equations: the monolithic
    implementation of the System protocol (system.py)."""

    def __init__(self, bridge: ModalBridge, fleet: LinearFleet, speed, g: float, tyre=None):
        """``fleet``: a LinearFleet (or the vehicles to make one); ``tyre``: a
        vbi_kernels.vehicle.tyre.Tyre for compliant contact, None for rigid contact."""
        fleet = fleet if isinstance(fleet, LinearFleet) else LinearFleet(tuple(fleet))
        self.bridge, self.fleet, self.speed, self.g, self.tyre = bridge, fleet, speed, g, tyre
        self.stepper = bridge.stepper
        self.weight = fleet.weight(g)
        self.vehicle_of, self.axle_of = fleet.vehicle_of, fleet.local
        self.bodies_of = tuple(np.arange(fleet.n_bodies)[fleet.bodies[j]] for j in fleet.vehicle_of)
        self.body_labels = tuple((j, v.labels[d]) for j, v in enumerate(fleet.vehicles) for d in v.body_dofs)
        self.crossing = Crossing(speed, fleet.offset, bridge.modes.beam.length)
        self.t_enter, self.t_leave = self.crossing.t_enter, self.crossing.t_leave
        self.static = StaticReference(bridge.modes.beam, bridge.monitors)
        self.deck_points = np.linspace(0.0, self.length, DECK_POINTS)
        self._axle_mass = fleet.axle_masses()
        # E^T M^-1 E of every vehicle, block-diagonal over the fleet's axles (1/kg)
        self._own_mobility = fleet_mobility(fleet)
        # the flat road before and after the bridge, at the deck's level at its entry
        self.road_level = float(bridge.roughness(np.zeros(1))[0][0])
        # the vehicles in groups of equal matrices, stepped together in one batch
        self._kinds = [np.flatnonzero(np.array(fleet.kind) == k) for k in sorted(set(fleet.kind))]
        # per kind, each vehicle's DOF vector as indices into the fleet's axle motion followed
        # by its body motion, and its axles (``_vehicle_columns``): (vehicles, n), (vehicles, n_axles)
        self._kind_dofs = [np.stack([_dof_index(fleet, j) for j in kind]) for kind in self._kinds]
        self._kind_axles = [np.stack([np.arange(fleet.axles[j].start, fleet.axles[j].stop) for j in kind])
                            for kind in self._kinds]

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

    def static_accumulator(self) -> "_StaticOfSteps":
        """The static reference of a run (system.System): the steps' times are kept and
        their extremes computed at once when asked for (StaticReference.extremes_over); the
        kinematics is all they need."""
        return _StaticOfSteps(self)

    def kinetic_energy(self, state: State) -> float:
        """Bridge plus the unsprung masses on or over it (J)."""
        return self.bridge.kinetic_energy(state.qd) + state.wheel_energy(self._axle_mass)

    # -- kinematics -------------------------------------------------------------------
    def positions(self, t) -> np.ndarray:
        """Axle positions along the bridge at time t (m)."""
        return self.crossing.positions(t)

    def initial_state(self) -> State:
        n, N, B = self.bridge.n, self.fleet.n_axles, self.fleet.n_bodies
        zn, zN, zB = np.zeros(n), np.zeros(N), np.zeros(B)
        return State(0.0, zn, zn, zn, zN, zN, zN, zB, zB, zB, zN, zN, zN, np.full(N, AHEAD), (None,) * N)

    def kinematic_times(self) -> np.ndarray:
        """Sorted entry and exit times of all axles (s)."""
        return self.crossing.kinematic_times()

    def enter_and_leave(self, state: State, tol: float) -> State:
        """Axles reaching the bridge at ``state.t`` come onto the deck, those reaching its
        far end onto the flat road beyond; an instant (see ``instant``) if anything changed.

        A vehicle's first axle finds it at rest: it comes on in static equilibrium relative
        to the deck (the axle at u, the bodies where they rest on it, every axle with its
        static load).  An axle of a vehicle already moving keeps its road force and, in
        rigid contact, is put at u; the instant then gives it the deck's velocity u' (for an
        assembled vehicle over a support that is the perfectly plastic impact of the axle:
        docs/vehicles.md, Entry and exit).  A vehicle whose last axle leaves is no longer
        stepped, its forces 0."""
        t = state.t
        entering, leaving = self.crossing.arrivals(state, tol)
        if not (len(entering) or len(leaving)):
            return state
        fleet = self.fleet
        mode, F = state.mode.copy(), state.F.copy()
        y1, y2, y2d = state.y1.copy(), state.y2.copy(), state.y2d.copy()
        if len(entering):
            u = self.bridge.surface(state.q, state.qd, state.qdd, self.positions(t)[entering],
                                    self.speed.speed(t), self.speed.acceleration(t))[0]
            for j in np.unique(self.vehicle_of[entering]):
                ax, body = fleet.axles[j], fleet.bodies[j]
                mine = self.vehicle_of[entering] == j
                if np.all(mode[ax] == AHEAD):      # at rest on the approach: its static loads
                    F[ax] = self.weight[ax]
                    y = np.full(fleet.vehicles[j].n_axles, self.road_level)
                    y[self.axle_of[entering[mine]]] = u[mine]
                    y1[ax], y2[body], y2d[body] = y, self._rest_on(j, y), 0.0
                if self.tyre is None:              # rigid contact: at u; a tyre keeps its axle's height
                    y1[entering[mine]] = u[mine]
            mode[entering] = CONTACT if self.tyre is None else TYRE
        mode[leaving] = GONE
        for j in np.unique(self.vehicle_of[leaving]):
            if np.all(mode[fleet.axles[j]] == GONE):
                F[fleet.axles[j]] = 0.0
        return self.instant(replace(state, mode=mode, F=F, y1=y1, y2=y2, y2d=y2d))

    def _rest_on(self, j, y):
        """The body DOFs of vehicle j resting unstretched on its axles at y (K_bb q_b = -K_ba y)."""
        v = self.fleet.vehicles[j]
        bodies, axles = list(v.body_dofs), list(v.axle_dofs)
        return -np.linalg.solve(v.K[np.ix_(bodies, bodies)], v.K[np.ix_(bodies, axles)] @ y)

    def instant(self, state: State) -> State:
        """The state at the instant ``state.t`` after a switch: the limit of a vanishing step
        (``Stepper.step`` with h = 0), which is what the FMUs take as a very short step."""
        return self.advance(state, 0.0)

    # -- the step ------------------------------------------------------------------------
    def advance(self, state: State, h: float) -> State:
        """Advance by ``h`` (s) with the axles' modes fixed; ``h = 0`` is an instant."""
        st = self.stepper
        t0, t1 = state.t, state.t + h
        mode = state.mode
        road = on_road(self.fleet.axles, mode)       # on the flat road at the deck's entry level
        C = np.flatnonzero(mode == CONTACT)          # rigid contact: y = u
        T = np.flatnonzero(mode == TYRE)             # compliant contact: the axle on its tyre
        R = np.flatnonzero(road) if self.tyre is not None else np.zeros(0, int)   # on its tyre on the road
        A = np.flatnonzero((mode == FLIGHT) | (mode == IMPACT))   # off the deck: P = 0 or the pulse
        X = np.concatenate([C, T, R])                # axles whose force is an unknown
        # an axle's force goes linearly from its value at the start to the end's, also one
        # leaving the deck (from the p it had there to 0, as the FMUs see it)
        loaded = np.concatenate([C, T, A])           # the axles on the deck
        nC, nD, nX = len(C), len(C) + len(T), len(X)

        # Batch columns: F_1 = 0, then each unknown axle force in turn set to its static load;
        # the step is affine in F_1, so the columns give it exactly.
        scale = self.weight[X]
        G = np.zeros((nX, 1 + nX))
        G[:, 1:] = np.diag(scale)
        P1 = np.array([state.pulses[s](t1) if mode[s] == IMPACT else 0.0 for s in A])
        F1 = np.vstack([G[:nD], np.repeat(P1[:, None], 1 + nX, axis=1)])
        # ModalBridge.advance with one sub-step, the loaded axles' positions from the speed
        # law itself (advance's x0 + v0 s + a0 s^2/2 rounds differently: located events move)
        x_tau = self.positions(t0 + st.theta * h)[loaded]
        F_tau = st.at_collocation(state.F[loaded][:, None], F1)
        q, qd, qdd = self.bridge.step(h, state.q[:, None], state.qd[:, None], state.qdd[:, None], x_tau, F_tau)
        x1, v1, a1 = self.positions(t1), self.speed.speed(t1), self.speed.acceleration(t1)
        u, ud, udd = self.bridge.surface(q, qd, qdd, x1[loaded], v1, a1)

        # the vehicles: axles in contact ride the surface, those on the road the road, the
        # others carry their force (the tyres' as unknown columns)
        width = F1.shape[1]
        n_axles = self.fleet.n_axles
        ends = np.zeros((4, n_axles, width))
        ends[0][road] = self.road_level
        for k, arr in enumerate((u, ud, udd)):
            ends[k][C] = arr[:nC]
        ends[3][T], ends[3][R], ends[3][A] = G[nC:nD], G[nD:], F1[nD:]
        phases = np.full(n_axles, HELD)
        phases[T], phases[R], phases[A] = DRIVEN, DRIVEN, DRIVEN
        vehicles = self._vehicle_columns(state, h, phases, ends, width)
        cols = dict(q=q, qd=qd, qdd=qdd, u=u, ud=ud, **vehicles)
        F_x = self._interface(cols, C, np.concatenate([T, R]), scale, nD)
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
        new = dict(u=state.u.copy(), ud=state.ud.copy(), F=out["F"])
        new["u"][loaded], new["ud"][loaded] = out["u"], out["ud"]
        new["F"][X] = F_x
        for name in AXLE_MOTION + BODY_MOTION:
            new[name] = out[name]
        return replace(state, t=t1, q=out["q"], qd=out["qd"], qdd=out["qdd"], **new)

    def _vehicle_columns(self, state, h, phases, ends, width):
        """Every moving vehicle's step in each batch column (``phases``, ``ends``: each
        axle's phase and end inputs u, u', u'', P); the vehicles of one kind and the same
        phases in one call.  The others keep their state.  Returns the fleet's arrays
        (axle motion y1.., body motion y2.., forces F), each (rows, width)."""
        N = self.fleet.n_axles
        # the fleet's motion as one array per order, axles then body DOFs: a vehicle's DOF
        # vector is a gather from it (_kind_dofs), its step's result a scatter back
        motion = [np.concatenate([getattr(state, a), getattr(state, b)]) for a, b in zip(AXLE_MOTION, BODY_MOTION)]
        out_motion = [np.repeat(m[:, None], width, axis=1) for m in motion]
        F = np.repeat(state.F[:, None], width, axis=1)
        is_moving = np.zeros(self.fleet.n, bool)
        is_moving[moving_vehicles(self.fleet.axles, state.mode)] = True
        for kind, all_dofs, all_axles in zip(self._kinds, self._kind_dofs, self._kind_axles):
            on = np.flatnonzero(is_moving[kind])
            if not on.size:
                continue
            kind_phases = phases[all_axles[on]]
            if np.all(kind_phases == kind_phases[0]):       # mostly: one group (np.unique's cost spared)
                codes, group = kind_phases[:1], np.zeros(on.size, int)
            else:
                codes, group = np.unique(kind_phases, axis=0, return_inverse=True)
            for g, code in enumerate(codes):
                rows = on[group.ravel() == g]
                dofs, axles = all_dofs[rows].T, all_axles[rows].T          # (n, m), (n_axles, m)
                if len(rows) == 1:      # one vehicle: states (n, 1) against inputs (n_axles, width)
                    dofs, axles = dofs[:, 0], axles[:, 0]
                    start = LinearState(*(m[dofs][:, None] for m in motion), state.F[axles][:, None])
                else:
                    # the group's vehicles on a batch axis before the columns: states (n, m, 1)
                    # broadcast against inputs (n_axles, m, width)
                    start = LinearState(*(m[dofs][..., None] for m in motion), state.F[axles][..., None])
                inputs = Inputs(*(e[axles] for e in ends))
                end = phase_step(self.stepper, h, self.fleet.vehicles[kind[rows[0]]], code, start, inputs, self.g)
                for arr, result in zip(out_motion, (end.q, end.qd, end.qdd)):
                    arr[dofs] = result
                F[axles] = end.p
        out = {name: arr[:N] for name, arr in zip(AXLE_MOTION, out_motion)}
        out.update({name: arr[N:] for name, arr in zip(BODY_MOTION, out_motion)})
        out["F"] = F
        return out

    def _interface(self, cols, C, T, scale, nD):
        """Solve F_1 = p(F_1) (rigid, eq. 1) and F_1 = tyre force (compliant) from the
        batch columns: directly when all axles are rigid, else by Newton's method.  ``T``:
        the axles on tyres, on the deck (the surface's columns: cols u, ud rows nC .. nD)
        and then on the road (at ``road_level``, still)."""
        nC, nX = len(C), len(C) + len(T)
        if nX == 0:
            return np.zeros(0)
        pc = cols["F"][C]                     # each column's contact force (linear_phases)

        def affine(arr):                      # value at F = 0 and d(value)/dF
            arr = np.broadcast_to(arr, arr.shape[:-1] + (1 + nX,))
            return arr[..., 0], (arr[..., 1:] - arr[..., :1]) / scale

        pc0, dpc = affine(pc)
        if not len(T):
            return np.linalg.solve(np.eye(nC) - dpc, pc0)

        width = cols["y1"].shape[-1]
        still = np.zeros((nX - nD, width))
        surface = {k: np.concatenate([np.broadcast_to(cols[k][nC:nD], (nD - nC, width)), still + level], axis=0)
                   for k, level in (("u", self.road_level), ("ud", 0.0))}
        e0, de = affine(surface["u"] - cols["y1"][T])
        ed0, ded = affine(surface["ud"] - cols["y1d"][T])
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

    # -- impacts -----------------------------------------------------------------------
    def plastic_impulses(self, state: State, s: int):
        """Perfectly plastic impact of axle ``s`` on the deck (docs/vehicles-impact.md).

        Impulse J_s (up on the axle, down on the deck) closes its approach velocity; the
        axles in contact take reaction impulses that keep them on the deck, and those of
        moving vehicles on the flat road (a rigid road: no deck mobility) on the road.  The
        axles couple through the deck's mobility and, within a vehicle, through its own
        (E^T M^-1 E: none for a diagonal M).  Returns (impulses, axle indices, modal
        velocity change (n,))."""
        phi = None

        def deck_mobility(deck):
            nonlocal phi
            phi = self.bridge.modes.shapes(self.positions(state.t)[deck], (0,))[0]
            return phi.T @ (phi / self.bridge.modes.mass[:, None])

        J, axles, n_deck = plastic_on_deck(s, state.mode, on_road(self.fleet.axles, state.mode), deck_mobility,
                                           self._own_mobility, state.ud[s] - state.y1d[s])
        return J, axles, -(phi @ J[:n_deck]) / self.bridge.modes.mass

    def plastic_impulse(self, state: State, s: int) -> float:
        """The impulse (N s) of a perfectly plastic impact of axle s."""
        return float(self.plastic_impulses(state, s)[0][0])

    def plastic(self, state: State, s: int) -> State:
        """The state just after a perfectly plastic impact of axle s, back on the deck: the
        velocities jump, then the re-attach instant."""
        J, axles, dqd = self.plastic_impulses(state, s)
        fleet = self.fleet
        y1d, y2d = state.y1d.copy(), state.y2d.copy()
        for j in np.unique(self.vehicle_of[axles]):
            impulses = np.zeros(fleet.vehicles[j].n_axles)
            mine = self.vehicle_of[axles] == j
            impulses[self.axle_of[axles[mine]]] = J[mine]
            zero = np.zeros(fleet.vehicles[j].n_dofs)
            kicked = apply_impulses(fleet.vehicles[j], LinearState(zero, fleet.dofs(j, y1d, y2d), zero, 0.0),
                                    impulses)
            y1d[fleet.axles[j]], y2d[fleet.bodies[j]] = fleet.split(j, kicked.qd)
        kicked = replace(state, qd=state.qd + dqd, y1d=y1d, y2d=y2d)
        return self.instant(kicked.with_axle(s, mode=CONTACT, pulse=None))


def _dof_index(fleet, j) -> np.ndarray:
    """Vehicle j's DOF vector as indices into the fleet's [axle motion, body motion]."""
    v = fleet.vehicles[j]
    index = np.empty(v.n_dofs, dtype=int)
    index[list(v.axle_dofs)] = np.arange(fleet.axles[j].start, fleet.axles[j].stop)
    index[list(v.body_dofs)] = fleet.n_axles + np.arange(fleet.bodies[j].start, fleet.bodies[j].stop)
    return index



class _StaticOfSteps:
    """CoupledSystem.static_accumulator: each recorded step's start and length, then the
    static extremes over all of them in one evaluation."""

    def __init__(self, system: CoupledSystem):
        self.system, self.steps = system, []

    def add(self, before, after):
        self.steps.append((after.t, 0.0) if before is None else (before.t, after.t - before.t))

    def extremes(self):
        t0, h = (np.array(column) for column in zip(*self.steps))
        system = self.system
        return system.static.extremes_over(system.positions(t0[:, None]), system.speed.speed(t0)[:, None],
                                           system.speed.acceleration(t0)[:, None], h, system.weight)
