"""The co-simulation system: the discrete coupled equations of monolithic.py, solved
through the FMUs (a System, system.py).

``solver.solve`` runs its event loop over this system as over the monolithic one, so event
location and impact matching are the same routines.  Each macro step is named steps:

    checkpoint (restore the FMUs' snapshots) -> pass (bridge with the wheel forces F, then
    the vehicles with the deck motion it returns) -> residual p_c - F -> accelerate
    (IQN-ILS or Aitken) -> checkpoint and pass again ... -> accept (new snapshots).

The FMUs take inputs as their values at the end of the macro step (forces and deck motion
vary linearly over it), so the converged iteration satisfies the monolithic solver's
equations: the two agree to the coupling tolerance.
"""
from __future__ import annotations

import math
import shutil
import sys
from dataclasses import dataclass, field, replace

import numpy as np
from fmpy import extract
from fmpy.fmi1 import FMICallException

from fmus.build import MODAL_SLOTS, ensure_fmus, ensure_vehicle_fmu
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.linear_impact import fleet_mobility

from .state import AHEAD, CONTACT, FLIGHT, GONE, IMPACT, TYRE, State
from .coupling import DEFAULT_ACCELERATION, FALLBACK_ACCELERATION, make_accelerator
from .fmi import WARNING, Instance
from .crossing import Crossing, moving, on_road
from .fmu_parameters import bridge_parameters, bridge_slots, linear_vehicle_parameters
from .impact import plastic_on_deck
from .solver import SolverError, solve

__all__ = ["CosimSystem", "CosimState", "CouplingError", "CouplingStats", "SCHEMES", "VEHICLE_FMUS",
           "DEFAULT_VEHICLE_FMUS", "VehicleUnit", "modal_slots", "solve_cosim", "check_cosim_scenario", "scenario_fmus", "vehicle_units"]

SCHEMES = ("implicit", "gauss-seidel", "jacobi")
#: How the vehicles map to FMU instances: "fleet", one VbiLinearVehicle for the vehicles
#: with equal matrices (a convoy, a train of equal cars: a fleet build of that count, at
#: most FLEET_DOFS DOFs an instance), or "each", one per vehicle.  The numbers are the
#: same (the copies share no spring).
VEHICLE_FMUS = ("fleet", "each")
DEFAULT_VEHICLE_FMUS = "fleet"
# A fleet FMU steps its vehicles as one LinearVehicle of dense block-diagonal matrices:
# beyond this many DOFs the dense algebra costs more than the instances it saves
# (measured: a step of 40 quarter cars, 80 DOFs, as fast as one of one; 320 DOFs 8x slower).
FLEET_DOFS = 64
EPS_STEP = 1e-9          # an instant is a macro step of this fraction: its O(EPS_STEP) difference
                         # from the monolithic solver's limit of a vanishing step stays below 1e-10
BLOW_UP = 1e3            # contact forces beyond this many axle loads: the coupling diverged
# A step whose residual has not fallen below 0.9 x its best for STALL iterations, and is
# within FLOOR x the tolerance, has reached its rounding floor: accepted, and counted.
# (Measured: a trial step of the impact matching at 20 axle loads, alpha = 0.85 rough on
# 30 steps, alternates between residuals 1.1e-10 and 1.8e-10 for ever.)
STALL, FLOOR = 4, 10.0
FMU_MODE = {AHEAD: 1, CONTACT: 1, GONE: 1, TYRE: 1, FLIGHT: 2, IMPACT: 3}


class CouplingError(RuntimeError):
    """The interface iteration did not converge (time and residual in the message)."""


@dataclass(frozen=True)
class CosimState(State):
    """A State plus the FMU snapshots it was read from and the monitor outputs."""

    snapshots: tuple = ()
    w: np.ndarray = None
    M: np.ndarray = None
    F_rate: np.ndarray = None   # dF/dt over the last step (N/s): the predictor of the next
    clocks: tuple = ()          # time of each vehicle FMU: one with no vehicle on the bridge is not stepped
    udd: np.ndarray = None      # deck acceleration under each axle (eq. 4), m/s^2


@dataclass
class CouplingStats:
    scheme: str
    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    rollbacks: int = 0
    at_rounding_floor: int = 0   # steps accepted at their rounding floor (STALL, FLOOR)

    def summary(self) -> dict:
        it = np.array(self.iterations or [0])
        return dict(scheme=self.scheme, iterations_mean=float(it.mean()), iterations_max=int(it.max()),
                    residual_max=float(max(self.residuals or [0.0])), rollbacks=self.rollbacks,
                    at_rounding_floor=self.at_rounding_floor,
                    macro_steps=len(self.iterations))


def modal_slots(n_modes: int) -> int:
    """Modal output slots of the bridge FMU a co-simulation with ``n_modes`` modes uses: one
    build serves every mode count up to MODAL_SLOTS (sweeps reuse it)."""
    return max(MODAL_SLOTS, n_modes)


@dataclass(frozen=True)
class VehicleUnit:
    """One vehicle FMU instance and the fleet's vehicles it carries, in fleet order (equal
    matrices: one fleet build), with the names of what a pass sets and reads on it."""

    vehicles: tuple         # the fleet's indices of its vehicles
    axles: np.ndarray       # the fleet's axle of each of its axles (its axle a is axles[a - 1])
    shape: tuple            # (axles, DOFs) of one vehicle
    inputs: tuple           # u_a.., ud_a.., udd_a.., P_a.., J_a..
    modes: tuple            # mode_a
    force: tuple            # p_c_a
    q: tuple                # q_i.., qd_i.., qdd_i..

    @property
    def build(self) -> tuple:
        """(axles, DOFs, vehicles): the VbiLinearVehicle build it needs."""
        return (*self.shape, len(self.vehicles))


def vehicle_units(fleet, vehicle_fmus: str = DEFAULT_VEHICLE_FMUS) -> tuple:
    """The vehicle FMU instances of a LinearFleet (VehicleUnit), by ``vehicle_fmus`` (VEHICLE_FMUS)."""
    if vehicle_fmus not in VEHICLE_FMUS:
        raise ParameterError("vehicle_fmus", vehicle_fmus, f"must be one of {', '.join(VEHICLE_FMUS)}")
    groups = {}
    for j, kind in enumerate(fleet.kind):
        groups.setdefault(kind if vehicle_fmus == "fleet" else j, []).append(j)
    chunks = []
    for members in groups.values():
        size = max(1, FLEET_DOFS // fleet.vehicles[members[0]].n_dofs)
        chunks += [members[i:i + size] for i in range(0, len(members), size)]
    units = []
    for members in chunks:
        v = fleet.vehicles[members[0]]
        axles = np.concatenate([np.arange(fleet.n_axles)[fleet.axles[j]] for j in members])
        slots, dofs = range(1, len(axles) + 1), range(1, v.n_dofs * len(members) + 1)
        units.append(VehicleUnit(tuple(members), axles, (v.n_axles, v.n_dofs),
                                 tuple(f"{q}_{a}" for q in ("u", "ud", "udd", "P", "J") for a in slots),
                                 tuple(f"mode_{a}" for a in slots), tuple(f"p_c_{a}" for a in slots),
                                 tuple(f"{q}_{i}" for q in ("q", "qd", "qdd") for i in dofs)))
    return tuple(units)


def scenario_fmus(scenario, fmu_dir=None, vehicle_fmus: str = DEFAULT_VEHICLE_FMUS):
    """The FMUs a co-simulation of ``scenario`` couples, built if needed (into ``fmu_dir``,
    default the checkout's build folder): (the bridge FMU's path, {(axles, DOFs, vehicles):
    the VbiLinearVehicle build for that many vehicles of that shape}); ``vehicle_fmus``: VEHICLE_FMUS."""
    bridge = ensure_fmus(scenario.linear_fleet().n_axles, fmu_dir, modal_slots(scenario.n_modes),
                         **bridge_slots(scenario))["VbiBridge"]
    builds = sorted({unit.build for unit in vehicle_units(scenario.linear_fleet(), vehicle_fmus)})
    return bridge, {(a, n, k): ensure_vehicle_fmu(a, n, fmu_dir, fleet=k) for a, n, k in builds}


def check_cosim_scenario(scenario, scheme, allow_unstable):
    """The constructor's checks of a scenario against the co-simulation (for reconfigure)."""
    if scheme != "implicit" and scenario.contact == "rigid" and not allow_unstable:
        raise ParameterError("scheme", scheme, "an explicit scheme on rigid contact is the added-mass "
                             "instability (docs/readings.md, Coupling): use 'implicit', or compliant contact")


class CosimSystem:
    """The scenario's bridge and vehicles as FMUs, a System (system.py) coupled by the FMUs'
    contract alone (docs/interface.md): no model of the bridge is built in this process."""

    def __init__(self, scenario, *, scheme="implicit", acceleration=DEFAULT_ACCELERATION, tol=1e-10, max_iter=50,
                 allow_unstable=False, fmu_dir=None, vehicle_fmus=DEFAULT_VEHICLE_FMUS):
        if scheme not in SCHEMES:
            raise ParameterError("scheme", scheme, f"must be one of {', '.join(SCHEMES)}")
        if not (tol > 0 and np.isfinite(tol)):
            raise ParameterError("coupling_tol", tol, "must be a positive number")
        check_cosim_scenario(scenario, scheme, allow_unstable)
        self.scenario, self.scheme, self.tol, self.max_iter = scenario, scheme, tol, max_iter
        self.vehicle_fmus = vehicle_fmus
        self.allow_unstable = allow_unstable      # for reconfigure
        self.acceleration = make_accelerator(acceleration)
        self._take(scenario)
        self.stats = CouplingStats(scheme if scheme != "implicit" else f"implicit/{self.acceleration.name}")
        self.n_modal = modal_slots(scenario.n_modes)
        self.slots = bridge_slots(scenario)       # the bridge FMU's span and monitor slots
        bridge, vehicles = scenario_fmus(scenario, fmu_dir, vehicle_fmus)
        self._dirs = [extract(str(bridge))]
        unpacked = {}
        for build, path in vehicles.items():
            unpacked[build] = extract(str(path))
            self._dirs.append(unpacked[build])
        self._fmus = []
        self.fmu_warnings = []      # "instance: message", gathered when the FMUs are freed
        try:
            self._bridge_fmu = Instance(str(bridge), self._dirs[0], "bridge")
            self._fmus.append(self._bridge_fmu)
            self._vehicle_fmus = []
            for u, unit in enumerate(self.units):
                inst = Instance(str(vehicles[unit.build]), unpacked[unit.build],
                                f"vehicle{unit.vehicles[0]}" if len(unit.vehicles) == 1 else f"fleet{u}")
                self._fmus.append(inst)
                self._vehicle_fmus.append(inst)
            self._initialize(scenario)
        except Exception:
            self.close()
            raise
        self._acc_key = None
        self._jacobian_names = {}
        if self.acceleration.needs_jacobian and not self._has_interface_matrices():
            self.acceleration = make_accelerator(FALLBACK_ACCELERATION)   # FMUs without them
            self.stats.scheme = f"implicit/{self.acceleration.name}"

    # -- set-up ------------------------------------------------------------------------
    def _take(self, scenario):
        """What the master itself knows of a scenario: the documented parameters it sets
        (vehicles, speed law, contact model, time grid), no model of the bridge."""
        self.scenario = scenario
        fleet = self.fleet = scenario.linear_fleet()
        self.speed, self.g = scenario.speed, scenario.g
        self.weight = fleet.weight(self.g)
        self.vehicle_of, self.axle_of = fleet.vehicle_of, fleet.local
        self.bodies_of = tuple(np.arange(fleet.n_bodies)[fleet.bodies[j]] for j in fleet.vehicle_of)
        self.body_labels = tuple((j, v.labels[d]) for j, v in enumerate(fleet.vehicles) for d in v.body_dofs)
        self._axle_mass = fleet.axle_masses()
        # the vehicles' own impulse mobility: from the matrices the master sets on their FMUs
        self._own_mobility = fleet_mobility(fleet)
        # what a pass sets and reads, by name tuples built once (Instance.set_reals ...): the
        # bridge's inputs, its deck motion; each vehicle's real inputs, modes, forces, DOFs
        slots = range(1, fleet.n_axles + 1)
        self._bridge_in = tuple(f"{q}_{i}" for q in ("x", "v", "a", "F", "J") for i in slots)
        self._deck_out = tuple(f"{q}_{i}" for q in ("u", "ud", "udd") for i in slots)
        self.units = vehicle_units(fleet, self.vehicle_fmus)
        # vehicle j is copy k of unit u: its FMU axles from k A
        self._unit_of = {j: (u, k) for u, unit in enumerate(self.units) for k, j in enumerate(unit.vehicles)}
        self.tyre = scenario.tyre if scenario.contact == "compliant" else None
        self.h_macro = scenario.crossing_time / scenario.steps

    def _initialize(self, scenario):
        """Parameters, then the bridge's initialisation; what it says of itself (length, entry
        level, monitors, modes, points), then the vehicles' on the approach road."""
        t0 = min(self.speed.time_at(0.0, o) for o in self.fleet.offset)
        N = self.fleet.n_axles
        self._bridge_fmu.set(bridge_parameters(scenario))
        for unit, inst in zip(self.units, self._vehicle_fmus):
            inst.set(linear_vehicle_parameters(scenario, [self.fleet.vehicles[j] for j in unit.vehicles]))
        for inst in self._fmus:
            inst.fmu.setupExperiment(startTime=t0)
        x, v, a = self.speed.position(t0, self.fleet.offset), self.speed.speed(t0), self.speed.acceleration(t0)
        problems = self._exit_initialisation(self._bridge_fmu, {
            **{f"x_{i + 1}": x[i] for i in range(N)}, **{f"v_{i + 1}": v for i in range(N)},
            **{f"a_{i + 1}": a for i in range(N)}, **{f"F_{i + 1}": 0.0 for i in range(N)}})
        if not problems:
            self._read_bridge_layout()
        # vehicles wait on a flat approach at the level of the deck's entry, in static
        # equilibrium, as the monolithic solver puts them on
        for u, inst in enumerate(self._vehicle_fmus):
            problems += self._exit_initialisation(inst, self._road_inputs(u))
        if problems:
            raise ParameterError("fmu parameters", problems, "rejected by the FMUs")

    @staticmethod
    def _exit_initialisation(inst, inputs) -> list:
        inst.fmu.enterInitializationMode()
        inst.set(inputs)
        inst.initialised = True      # from here on FMI wants fmi2Terminate before the free
        try:
            inst.fmu.exitInitializationMode()
        except FMICallException as exc:   # fmi2Error: a rejected parameter, named in `error`
            return [f"{inst.name.split('#')[0]}: {inst.error() or inst.said(exc)}"]
        return []

    def _read_bridge_layout(self):
        """The bridge FMU's own description of itself (docs/interface.md): its length, the
        level of the approach road, the monitors, modes and deck points in use."""
        b, N = self._bridge_fmu, self.fleet.n_axles
        self.length = float(b.get(["length"])[0])
        self.u_approach = float(b.get(["r_entry"])[0])
        self.crossing = Crossing(self.speed, self.fleet.offset, self.length)
        self.t_enter, self.t_leave = self.crossing.t_enter, self.crossing.t_leave
        n_mon, n = b.get_integer("monitor_count"), b.get_integer("mode_count")
        self.monitors = tuple(b.get([f"monitor_x_{k}" for k in range(1, n_mon + 1)]))
        self.deck_points = b.get([f"point_x_{p}" for p in range(1, b.count("point_x_") + 1)])
        monitors, modes = range(1, n_mon + 1), range(1, n + 1)
        groups = {"w": [f"w_{k}" for k in monitors], "M": [f"M_{k}" for k in monitors],
                  "q": [f"q_{j}" for j in modes], "qd": [f"qd_{j}" for j in modes]}
        # read at an accepted state only when asked for (impacts): by its snapshot
        self._on_demand = {"static": [f"w_static_min_{k}" for k in monitors] + [f"M_static_max_{k}" for k in monitors],
                           "wd": [f"wd_{p}" for p in range(1, len(self.deck_points) + 1)],
                           "kinetic": ["kinetic_energy"],
                           "mobility": [f"mobility_{i}_{l}" for i in range(1, N + 1) for l in range(1, N + 1)]}
        self._on_demand = {key: tuple(names) for key, names in self._on_demand.items()}
        self._out_names = tuple(name for names in groups.values() for name in names)
        ends = np.cumsum([0] + [len(names) for names in groups.values()]).tolist()
        self._out_slices = {key: slice(a, b) for key, a, b in zip(groups, ends, ends[1:])}

    def _bridge_outputs(self) -> dict:
        """The bridge FMU's outputs now, by group (see _read_bridge_layout)."""
        values = self._bridge_fmu.get_reals(self._out_names)
        return {key: values[part] for key, part in self._out_slices.items()}

    def _bridge_output_at(self, state, key) -> np.ndarray:
        """An output group of the bridge FMU at ``state``, read from its snapshot (the FMU is
        put back there: the next step restores its own start anyway)."""
        self._bridge_fmu.restore(state.snapshots[0])
        return self._bridge_fmu.get_reals(self._on_demand[key])

    def reconfigure(self, scenario):
        """Simulate ``scenario`` next with the same FMU instances (a parameter sweep).

        Both FMUs get fmi2Reset (the slaves start again from their defaults), then the new
        scenario's parameters and a fresh initialisation; coupling settings (scheme,
        acceleration, tolerance) are kept and the statistics start again.  Unlike a new
        CosimSystem this instantiates nothing, so it leaks nothing (docs/pitfalls.md).
        ``scenario`` must have vehicles of the same numbers of axles and DOFs as this
        system's FMUs were built for (and as many alike in a fleet FMU), and at most ``n_modal`` modes, spans and monitors
        (``slots``)."""
        if not self._fmus:
            raise RuntimeError("reconfigure: this CosimSystem is closed")
        n_old, n_new = self.fleet.n, len(scenario.vehicles)
        if n_new != n_old:
            raise ParameterError("vehicles", n_new, f"reconfigure needs the same number of vehicles as the "
                                 f"system's FMUs ({n_old}); build a new CosimSystem")
        fleet = scenario.linear_fleet()
        for j, (new, old) in enumerate(zip(fleet.vehicles, self.fleet.vehicles)):
            if (new.n_axles, new.n_dofs) != (old.n_axles, old.n_dofs):
                raise ParameterError(f"vehicles[{j}]", f"{new.n_axles} axles, {new.n_dofs} DOFs",
                                     "reconfigure needs vehicles of the numbers of axles and DOFs the system's FMUs "
                                     f"were built for ({old.n_axles} axles, {old.n_dofs} DOFs); build a new CosimSystem")
        if [unit.vehicles for unit in vehicle_units(fleet, self.vehicle_fmus)] != [u.vehicles for u in self.units]:
            raise ParameterError("vehicles", f"{len(set(fleet.kind))} kinds", "reconfigure: the vehicles are not "
                                 "alike as those the system's fleet FMUs carry (equal matrices in one FMU); build a "
                                 "new CosimSystem, or use vehicle_fmus = 'each'")
        if scenario.n_modes > self.n_modal:
            raise ParameterError("n_modes", scenario.n_modes, f"reconfigure: the bridge FMU has {self.n_modal} "
                                 "modal outputs; build a new CosimSystem")
        for what, n in bridge_slots(scenario).items():
            if n > self.slots[what]:
                raise ParameterError(what, n, f"reconfigure: the bridge FMU has {self.slots[what]} {what} slots; "
                                     "build a new CosimSystem")
        check_cosim_scenario(scenario, self.scheme, self.allow_unstable)
        self.end_run()                   # the last run's warnings are kept, not reset away
        for inst in self._fmus:
            inst.current = None          # no snapshot describes the FMU any more
            inst.fmu.reset()
        self._take(scenario)
        self.stats = CouplingStats(self.stats.scheme)
        self.acceleration = make_accelerator(self.acceleration.name)
        self._acc_key = None
        self._initialize(scenario)
        return self

    def end_run(self) -> list:
        """Terminate the FMUs after a run and return its FMU warnings ("instance: message";
        also added to ``fmu_warnings``).  An FMU logs a step's warning once a step starts
        from it, or at terminate: so these are about accepted steps only, never a trial one,
        the last step's included.  ``reconfigure`` (or ``close``) may follow."""
        warnings = []
        for inst in self._fmus:
            if inst.alive and inst.initialised:
                inst.initialised = False
                try:
                    inst.fmu.terminate()
                except FMICallException:   # an FMU stopped by an error: reset or free follows
                    pass
            warnings += [f"{inst.name.split('#')[0]}: {text}" for status, text in inst.messages if status == WARNING]
            inst.messages.clear()
        self.fmu_warnings += warnings
        return warnings

    def close(self):
        """Free the FMU instances and their extracted folders (idempotent)."""
        for inst in self._fmus:
            try:
                inst.close()
            except Exception:   # noqa: BLE001 - closing what can be closed
                pass
            # an FMU logs a step's warning once a step starts from it (or at terminate): so
            # these are about accepted steps only, never a trial one
            self.fmu_warnings += [f"{inst.name.split('#')[0]}: {text}" for status, text in inst.messages
                                  if status == WARNING]
        self._fmus = []
        dirs = [str(d) for d in getattr(self, "_dirs", [])]
        # pythonfmu leaves each instance's resources folder on sys.path (docs/pitfalls.md)
        sys.path[:] = [p for p in sys.path if not any(p.startswith(d) for d in dirs)]
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._dirs = []

    @property
    def fmus(self) -> tuple:
        """The FMU instances (fmpy FMU2Slave), the bridge first, then the vehicle FMUs
        (``units``); empty once closed."""
        return tuple(inst.fmu for inst in self._fmus)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- the system protocol -------------------------------------------------------------
    def positions(self, t):
        return self.crossing.positions(t)

    def kinematic_times(self):
        return self.crossing.kinematic_times()

    def monitor(self, state):
        return state.w, state.M

    def velocity_profile(self, state):
        return self.deck_points, self._bridge_output_at(state, "wd")

    def static_accumulator(self) -> "_StaticOfFMU":
        return _StaticOfFMU(self)

    def kinetic_energy(self, state):
        """The bridge's (its FMU's output) plus the axles' on or over it (J)."""
        return float(self._bridge_output_at(state, "kinetic")[0]) + state.wheel_energy(self._axle_mass)

    def _plastic_impulses(self, state, s):
        """(axles, impulses) of a plastic impact of axle s (impact.plastic_on_deck), from the
        bridge FMU's mobility between the axle points and the vehicles' own."""
        mobility = self._bridge_output_at(state, "mobility").reshape(self.fleet.n_axles, self.fleet.n_axles)
        J, axles, _ = plastic_on_deck(s, state.mode, on_road(self.fleet.axles, state.mode),
                                      lambda deck: mobility[np.ix_(deck, deck)], self._own_mobility,
                                      state.ud[s] - state.y1d[s])
        return axles, J

    def plastic_impulse(self, state, s):
        """The plastic impulse (N s), the impact matching's starting point."""
        return float(self._plastic_impulses(state, s)[1][0])

    def plastic(self, state, s):
        """The state just after a plastic impact of axle s, back on the deck: the re-attach
        instant with the impulses on the FMUs' J inputs (the deck's and the axles'
        velocities jump at its start; the road takes those of axles on it).  One instant, as
        the monolithic jump and instant: with Wilson a separate instant for the jump moves
        the accelerations once more (measured: D_d 5e-5 apart)."""
        axles, J = self._plastic_impulses(state, s)
        impulses = np.zeros(self.fleet.n_axles)
        impulses[axles] = J
        return self.advance(state.with_axle(s, mode=CONTACT, pulse=None), 0.0, impulses)

    def initial_state(self) -> CosimState:
        N, B = self.fleet.n_axles, self.fleet.n_bodies
        t0 = float(self.t_enter.min())
        zN, zB = np.zeros(N), np.zeros(B)
        out = self._bridge_outputs()
        return CosimState(t0, out["q"], out["qd"], np.zeros_like(out["q"]), zN, zN, zN, zB, zB, zB, zN, zN, zN,
                          np.full(N, AHEAD), (None,) * N, snapshots=tuple(inst.snapshot() for inst in self._fmus),
                          clocks=(t0,) * len(self.units), udd=zN, **{k: v for k, v in out.items() if k not in ("q", "qd")})

    def enter_and_leave(self, state, tol):
        """Axles reaching the bridge come onto the deck, those past it onto the road; an
        instant if anything changed (monolithic.CoupledSystem.enter_and_leave: a vehicle at
        rest comes on with its static loads; one wholly past the bridge has no force)."""
        entering, leaving = self.crossing.arrivals(state, tol)
        if not (len(entering) or len(leaving)):
            return state
        mode, F = state.mode.copy(), state.F.copy()
        for j in np.unique(self.vehicle_of[entering]):
            ax = self.fleet.axles[j]
            if np.all(mode[ax] == AHEAD):
                F[ax] = self.weight[ax]
        mode[entering] = CONTACT if self.tyre is None else TYRE
        mode[leaving] = GONE
        for j in np.unique(self.vehicle_of[leaving]):
            if np.all(mode[self.fleet.axles[j]] == GONE):
                F[self.fleet.axles[j]] = 0.0
        return self.instant(replace(state, mode=mode, F=F))

    def _road_inputs(self, u) -> dict:
        """Vehicle FMU u's inputs on the flat road at the deck's entry level, every axle on it."""
        axles = range(1, len(self.units[u].axles) + 1)
        return {f"{name}_{a}": value for a in axles
                for name, value in (("u", getattr(self, "u_approach", 0.0)), ("ud", 0.0), ("udd", 0.0), ("P", 0.0),
                                    ("mode", 1))}

    def _is_step(self, h):
        """A macro step proper, not an instant (nor an event located at the bracket's start)."""
        return h > 1.5 * EPS_STEP * self.h_macro

    def instant(self, state):
        """An instant: a macro step of EPS_STEP of the macro step (FMUs take no zero steps)."""
        return self.advance(state, 0.0)

    # -- the macro step ------------------------------------------------------------------
    def advance(self, state: CosimState, h: float, impulses=None) -> CosimState:
        """One macro step of h (s), or an instant for h = 0: checkpoint -> pass -> residual
        -> accelerate -> pass ... -> accept.  The FMUs take inputs as their values at the end
        of the step, so the converged iteration satisfies the monolithic solver's equations.
        ``impulses`` (N,): impulses of the deck on the wheels (N s, up on the wheel) applied
        at the step's start (the FMUs' J inputs; a plastic impact)."""
        if h == 0.0:
            h = EPS_STEP * self.h_macro
        step = self._plan(state, h, impulses)
        F = self._first_guess(step)
        deck, pc = self._pass(step, F)
        iterations, residual = 1, 0.0
        if self.scheme == "implicit" and len(step.unknown):
            self._new_window(step)
            best, stalled = math.inf, 0
            while (residual := self._residual(step, F, pc)) > self.tol:
                if iterations == 1 and self.acceleration.needs_jacobian:
                    self.acceleration.use(self._interface_jacobian(step))
                best, stalled = (residual, 0) if residual < 0.9 * best else (best, stalled + 1)
                if stalled >= STALL and residual <= FLOOR * self.tol:
                    self.stats.at_rounding_floor += 1
                    break
                if iterations >= self.max_iter:
                    raise CouplingError(f"at t = {step.t0:.9g} s: the interface did not converge in {iterations} "
                                        f"iterations (residual {residual:.3g} of the axle load or the force, tolerance "
                                        f"{self.tol:.3g})")
                F = self._accelerate(step, F, pc)
                deck, pc = self._pass(step, F, rollback=True)
                iterations += 1
        elif len(step.unknown):      # explicit: the vehicles' forces go to the bridge next step
            F = F.copy()
            F[step.unknown] = pc[step.unknown]
        self._check_blow_up(step, pc)
        if self._is_step(h):
            self.stats.iterations.append(iterations)
            self.stats.residuals.append(residual)
        return self._accept(step, F, deck)

    def _plan(self, state, h, impulses=None) -> "_MacroStep":
        """What stays fixed over the step: times, modes, the FMUs that step, the kinematic inputs."""
        t0, mode = state.t, state.mode
        on = (mode != AHEAD) & (mode != GONE)
        x0 = self.positions(t0)
        v0, a0 = float(self.speed.speed(t0)), float(self.speed.acceleration(t0))
        N = self.fleet.n_axles
        kinematics = np.concatenate([x0, np.full(N, v0), np.full(N, a0)])
        # vehicles wholly off the bridge do not act on it: not stepped (one ahead rests on a
        # flat road, so a late catch-up step is exact; one gone is left behind)
        moving_now = moving(self.fleet.axles, mode)
        return _MacroStep(state=state, t0=t0, h=h, on=on, road=on_road(self.fleet.axles, mode),
                          moving=tuple(moving_now),
                          stepped=tuple(sorted({self._unit_of[int(j)][0] for j in moving_now})),
                          unknown=np.flatnonzero((mode == CONTACT) | (mode == TYRE)),
                          kinematics=kinematics, fmu_mode=np.array([FMU_MODE[int(m)] for m in mode]),
                          impulses=np.zeros(self.fleet.n_axles) if impulses is None else np.asarray(impulses,
                                                                                                     dtype=float))

    def _first_guess(self, step) -> np.ndarray:
        """Axle forces to pass first: on the approach the load on the road, in contact the
        last force (extrapolated at its last rate), in impact the pulse."""
        state, h, unknown, mode = step.state, step.h, step.unknown, step.state.mode
        F = np.where(mode == AHEAD, self.weight, 0.0)
        F[unknown] = state.F[unknown]
        if state.F_rate is not None and self._is_step(h):
            F[unknown] += state.F_rate[unknown] * h      # linear extrapolation as the first guess
        for s in np.flatnonzero(mode == IMPACT):
            F[s] = state.pulses[s](step.t1)
        return F

    def _checkpoint(self, step, rollback: bool):
        """Put every FMU that steps back at the step's start (a no-op for one still there)."""
        state, t0 = step.state, step.t0
        if rollback:
            self.stats.rollbacks += 1
        self._bridge_fmu.restore(state.snapshots[0])
        for u in step.stepped:
            self._vehicle_fmus[u].restore(state.snapshots[1 + u])
            clock = state.clocks[u]
            if clock < t0 - 1e-12 * max(1.0, t0):       # catch up on the flat approach
                self._vehicle_fmus[u].set(self._road_inputs(u))
                self._vehicle_fmus[u].step(clock, t0 - clock)

    def _pass(self, step, F, rollback: bool = False):
        """One pass from the checkpoint: the bridge with the forces F, then the vehicles with
        the deck it returns (the road under axles off the bridge); (deck motion (3, N),
        forces on the axles p_c (N,))."""
        self._checkpoint(step, rollback)
        state, on, N = step.state, step.on, self.fleet.n_axles
        J = step.impulses   # set on every pass: a nonzero J acts at the start of every step
        self._bridge_fmu.set_reals(self._bridge_in, np.concatenate([step.kinematics, F, J * on]))
        self._bridge_fmu.step(step.t0, step.h)
        deck = self._bridge_fmu.get_reals(self._deck_out).reshape(3, N)
        deck[:, ~on] = 0.0        # off the bridge: a flat, rigid road at the deck's entry level
        deck[0, ~on] = self.u_approach
        # Jacobi: the vehicles see the deck of the step's start, not this step's
        seen = np.vstack([state.u, state.ud, state.udd]) * on if self.scheme == "jacobi" else deck
        if self.scheme == "jacobi":
            seen[0, ~on] = self.u_approach
        pc = np.zeros(N)
        P = np.where(state.mode == IMPACT, F, 0.0)
        for u in step.stepped:
            vehicle, unit = self._vehicle_fmus[u], self.units[u]
            ax = unit.axles
            vehicle.set_reals(unit.inputs, np.concatenate([seen[0, ax], seen[1, ax], seen[2, ax], P[ax], J[ax]]))
            vehicle.set_integers(unit.modes, step.fmu_mode[ax])
            vehicle.step(step.t0, step.h)
            pc[ax] = vehicle.get_reals(unit.force)
        return deck, pc

    def _residual(self, step, F, pc) -> float:
        """max |p_c - F| over the wheels in contact, relative to the axle load or to the force
        where it is far larger (a wheel pressed into the deck in a trial step): below that,
        rounding is all that is left."""
        unknown, weight = step.unknown, float(self.weight.max())
        scale = max(weight, float(np.max(np.abs(F[unknown]))))
        return float(np.max(np.abs(pc[unknown] - F[unknown]))) / scale

    def _new_window(self, step):
        """A new macro step for the accelerator; other wheels on the deck: old windows do not fit."""
        if self._acc_key != tuple(step.unknown):
            self.acceleration.reset()
            self._acc_key = tuple(step.unknown)
        self.acceleration.new_window()

    def _has_interface_matrices(self) -> bool:
        """Whether the FMUs output the interface matrices (docs/interface.md) Newton needs."""
        bridge = "du_dF_1_1" in self._bridge_fmu.vr
        return bridge and all(f"dp_c_du_{a}_{a}" in inst.vr for inst, unit in zip(self._vehicle_fmus, self.units)
                              for a in range(1, len(unit.axles) + 1))

    def _interface_jacobian(self, step) -> np.ndarray:
        """d(p_c - F)/dF over the unknown axles X after a pass (docs/interface.md, The
        interface matrices): sum_k S_k C_k - I, C_k the bridge's d(u, u', u'')_b / dF_l for
        the axles b on the deck, S_k each vehicle's dp_c_a / d(u, u', u'')_b over its own
        axles on the deck (its bodies couple them; copies in a fleet FMU are not coupled);
        exact where the step is affine in F."""
        X, deck = step.unknown, np.flatnonzero(step.on)
        key = (tuple(X), tuple(deck))
        names = self._jacobian_names.get(key)
        if names is None:
            bridge = tuple(f"{q}_dF_{b + 1}_{l + 1}" for q in ("du", "dud", "dudd") for b in deck for l in X)
            rows = {}
            for j in sorted(set(self.vehicle_of[X])):
                u, k = self._unit_of[int(j)]
                # the FMU's axle of the fleet's axle i: copy k's axles follow k A others
                first = self.fleet.axles[j].start - k * self.units[u].shape[0]
                mine = [i for i in X if self.vehicle_of[i] == j]
                cols = [b for b in deck if self.vehicle_of[b] == j]
                rows[j] = (u, [int(np.flatnonzero(X == i)[0]) for i in mine], [int(np.flatnonzero(deck == b)[0]) for b in cols],
                           tuple(f"dp_c_{q}_{i - first + 1}_{b - first + 1}" for q in ("du", "dud", "dudd")
                                 for i in mine for b in cols))
            names = self._jacobian_names[key] = (bridge, rows)
        bridge, rows = names
        C = self._bridge_fmu.get_reals(bridge).reshape(3, len(deck), len(X))
        jacobian = -np.eye(len(X))
        for u, mine, cols, vehicle in rows.values():
            S = self._vehicle_fmus[u].get_reals(vehicle).reshape(3, len(mine), len(cols))
            jacobian[mine] += np.einsum("kab,kbl->al", S, C[:, cols])
        return jacobian

    def _accelerate(self, step, F, pc) -> np.ndarray:
        """The next forces to pass, from the accelerator (Newton, IQN-ILS or Aitken)."""
        F = F.copy()
        F[step.unknown] = self.acceleration.next(F[step.unknown], pc[step.unknown])
        return F

    def _check_blow_up(self, step, pc):
        """A blow-up (an explicit scheme on rigid contact) stops here, named.  A converged
        implicit step is the monolithic step: a large force there is physical (a trial step of
        event location or impact matching may press a wheel hard into the deck), so only
        explicit schemes are held to the bound."""
        unknown = step.unknown
        worst = float(np.max(np.abs(pc[unknown]))) if len(unknown) else 0.0
        bound = math.inf if self.scheme == "implicit" else BLOW_UP * float(self.weight.max())
        if not np.isfinite(worst) or worst > bound:
            raise CouplingError(f"at t = {step.t0:.9g} s: the contact forces diverged (|p_c| = {worst:.3g} N, "
                                f"{worst / self.weight.max():.3g} x the axle load) with the "
                                f"{self.scheme} scheme")

    def _accept(self, step, F, deck) -> CosimState:
        """The accepted step: new snapshots and the outputs (vehicles not stepped keep theirs)."""
        state, t1, fleet = step.state, step.t1, self.fleet
        snaps = [self._bridge_fmu.snapshot()] + list(state.snapshots[1:])
        clocks = list(state.clocks)
        axle = np.array([state.y1, state.y1d, state.y1dd])
        body = np.array([state.y2, state.y2d, state.y2dd])
        road_force = np.zeros(fleet.n_axles)
        dofs = {}
        for u in step.stepped:
            inst, unit = self._vehicle_fmus[u], self.units[u]
            snaps[1 + u] = inst.snapshot()
            clocks[u] = t1
            dofs[u] = inst.get_reals(unit.q).reshape(3, -1).T             # (n_dofs, 3): q, qd, qdd
            road_force[unit.axles] = inst.get_reals(unit.force)
        # only the moving vehicles' motion: one ahead stays at 0, one gone as it left (as
        # the monolithic solver keeps them), though its fleet FMU rides it on the road
        for j in step.moving:
            u, k = self._unit_of[int(j)]
            n = self.units[u].shape[1]
            axle[:, fleet.axles[j]], body[:, fleet.bodies[j]] = (part.T for part in fleet.split(j, dofs[u][k * n:(k + 1) * n]))
        out = self._bridge_outputs()
        on = step.on
        u, ud, udd = (np.where(on, row, 0.0) for row in deck)
        F_out = np.where(on, F, np.where(step.road, road_force, 0.0))
        rate = (F_out - state.F) / step.h if self._is_step(step.h) else state.F_rate
        return replace(state, t=t1, F_rate=rate, clocks=tuple(clocks), udd=udd, y1=axle[0], y1d=axle[1],
                       y1dd=axle[2], y2=body[0], y2d=body[1], y2dd=body[2], u=u, ud=ud, F=F_out,
                       snapshots=tuple(snaps), **out)


@dataclass(frozen=True)
class _MacroStep:
    """One macro step's fixed data: from ``state`` over ``h`` (s)."""

    state: CosimState
    t0: float
    h: float
    on: np.ndarray          # axles on the bridge
    road: np.ndarray        # axles on the road, of vehicles partly on the bridge
    moving: tuple           # vehicles partly or wholly on the bridge
    stepped: tuple          # vehicle FMUs (units) that step: those carrying a moving vehicle
    unknown: np.ndarray     # indices of the axles whose force is iterated (contact, tyre)
    kinematics: np.ndarray  # the bridge FMU's x_i, v_i, a_i at the step's start, in turn
    fmu_mode: np.ndarray    # the vehicle FMUs' mode input, per axle of the fleet
    impulses: np.ndarray    # the FMUs' J inputs: impulses at the step's start (N s), mostly 0

    @property
    def t1(self) -> float:
        return self.t0 + self.h


class _StaticOfFMU:
    """CosimSystem.static_accumulator: the bridge FMU's w_static_min_k and M_static_max_k
    of each recorded step (documented outputs: the master has no model of the bridge),
    reduced as they come; the FMU is read at the step's state (mostly still there)."""

    def __init__(self, system: CosimSystem):
        self.system, self.w_min, self.M_max = system, None, None

    def add(self, before, after):
        peaks = self.system._bridge_output_at(after, "static")
        m = len(self.system.monitors)
        w, M = peaks[:m], peaks[m:]
        self.w_min = w if self.w_min is None else np.minimum(self.w_min, w)
        self.M_max = M if self.M_max is None else np.maximum(self.M_max, M)

    def extremes(self):
        return self.w_min, self.M_max


def solve_cosim(scenario, *, scheme="implicit", acceleration=DEFAULT_ACCELERATION, tol=1e-10, max_iter=50,
                allow_unstable=False, fmu_dir=None, progress=None, vehicle_fmus=DEFAULT_VEHICLE_FMUS):
    """Simulate ``scenario`` through the FMUs; the Result carries ``coupling`` statistics."""
    with CosimSystem(scenario, scheme=scheme, acceleration=acceleration, tol=tol, max_iter=max_iter,
                     allow_unstable=allow_unstable, fmu_dir=fmu_dir, vehicle_fmus=vehicle_fmus) as system:
        try:
            result = solve(scenario, progress=progress, system=system)
        except SolverError as exc:
            if exc.partial is not None:
                exc.partial.extra["coupling"] = system.stats.summary()
            raise
        result.extra["coupling"] = system.stats.summary()
        result.extra["solver"] = "cosim"
    result.extra["fmu_warnings"] = system.fmu_warnings
    return result
