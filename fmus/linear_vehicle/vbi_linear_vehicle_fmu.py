"""VbiLinearVehicle: a multi-axle linear vehicle (``LinearVehicle``) as an FMI 2.0 co-simulation slave.

One vehicle, or a fleet of identical ones (a convoy, a train of equal cars: ``fleet``
copies, one instance for all), its number of axles and DOFs fixed when the FMU is built
(``vehicle`` and ``fleet``, below); its matrices, axle attachment and positions are
parameters, and in a fleet each copy's ``offset_k``.  A declarative variable table
(``variables``), the parameter checks and calls into ``vbi_kernels.vehicle.linear_phases``
(the step with each axle in its phase, the substeps, the linear input ramp, the force
sensitivities) and ``linear_impact`` (the impulses); no numerics here.  Inputs per axle as
the 2-DOF FMU's (fmus/vehicle): values at the start of the step, extrapolated with their
rates (``input_timing = start``), or at its end; with ``contact = rigid`` the master sets
each axle's ``mode_a``, with ``compliant`` the tyres decide.  See fmus/linear_vehicle/README.md.

``fmus/build.py`` fixes ``choices`` and ``vehicle`` through pythonfmu's ``newargs``, rewriting
the defaults of ``__init__`` in the shipped copy (so no ``from __future__`` import here).
``vehicle`` is a preset name (``presets.PRESETS``: the shape and the start values) or
``"A axles, N dofs"`` (a master's build: ``presets.of_shape``'s start values).  In a fleet
build the copies are one ``linear.convoy`` (block-diagonal matrices): axle a = (k - 1) A + b
is copy k's axle b, DOF i = (k - 1) N + j its DOF j, and dp_c_*_a_b exists only for two
axles of one copy (the others are exactly 0).
"""
import functools
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment

from vbi_kernels.common.errors import ParameterError, check_finite, check_positive, check_whole
from vbi_kernels.common.steppers import INTEGRATORS, MAX_THETA, make_stepper
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear import LinearVehicle, convoy
from vbi_kernels.vehicle.linear_impact import apply_impulses
from vbi_kernels.vehicle.linear_phases import LinearState, communication_step, force_sensitivity, initial_state
from vbi_kernels.vehicle.phases import COMPLIANT, CONTACT, CONTACT_MODELS, FLIGHT, IMPACT, Inputs
from vbi_kernels.vehicle.presets import from_spec
from vbi_kernels.vehicle.tyre import TYRE_LAWS, Tyre
from fmus.support import (ERROR_ROW, MAX_SUBSTEPS, PLAUSIBLE_FORCE, TIMING_ROW, Choices, SlaveSupport,
                          check_choice_type, finite_inputs, problem)

PARAM, INPUT, OUTPUT, LOCAL = (Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output,
                               Fmi2Causality.local)
CALCULATED = Fmi2Initial.calculated
FIXED, CONT, DISC = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Variability.discrete

CONTINUOUS_INPUTS = (("u", "m", "deck surface under the axle (up), at the step start (input_timing = start) or end"),
                     ("ud", "m/s", "total rate of u_a (eq. 3)"), ("udd", "m/s2", "total acceleration of u_a (eq. 4)"),
                     ("P", "N", "impact force, upward on the axle, in mode 3"))
# offset (offset_k in a fleet) is checked with the vehicle it places (_built)
CHECKS = ((check_positive, ("g", "v0")), (check_finite, ("a0", "x0")))

CONTACTS = Choices.of("vbi.Contact", "contact model", CONTACT_MODELS, (
    "the axles follow the deck; the master switches each axle's mode (separation, impact)",
    "a tyre spring between each axle and the deck decides contact itself"))
TYRE_LAWS_ = Choices.of("vbi.TyreLaw", "tyre force law", TYRE_LAWS, (
    "p = tyre_k * compression", "p = tyre_k * compression^tyre_exponent"))
INTEGRATORS_ = Choices.of("vbi.Integrator", "time stepper", INTEGRATORS,
                          ("Wilson's theta method", "Newmark's average acceleration"))
MODES = Choices.of("vbi.Mode", "rigid contact's phase of an axle, set by the master", ("contact", "flight", "impact"),
                   ("the axle on the deck", "the axle in the air", "the axle under the impact force P_a"))
assert MODES.value("contact") == CONTACT and MODES.value("flight") == FLIGHT and MODES.value("impact") == IMPACT
#: the sensitivities dp_c_a / d(input)_b, in the kernel's column order (4 b + k)
SENSITIVITIES = (("du", "N/m", "u"), ("dud", "N.s/m", "ud"), ("dudd", "N.s2/m", "udd"), ("dP", "1", "P"))


def start_offsets(vehicle: LinearVehicle, fleet: int) -> tuple:
    """The start values of a fleet's offset_k: the copies 10 m apart, bumper to bumper."""
    return tuple(k * (max(vehicle.axle_x) + 10.0) for k in range(fleet))


def axle_name(a: int, per_copy: int, fleet: int) -> str:
    """How a description names axle a (from 1): in a fleet, also its copy and its own index."""
    return f"axle {a}" if fleet == 1 else f"axle {a} (vehicle {(a - 1) // per_copy + 1}'s axle {(a - 1) % per_copy + 1})"


def variables(vehicle: LinearVehicle, fleet: int = 1) -> tuple:
    """The variable table of a build for ``fleet`` copies of ``vehicle``'s shape, its values
    the start values: (name, causality, variability, type, start, unit, description[, (min, max)])."""
    whole = convoy(vehicle, start_offsets(vehicle, fleet))
    dofs, axles = range(1, vehicle.n_dofs + 1), range(1, vehicle.n_axles + 1)
    n, na = whole.n_dofs, whole.n_axles
    W = whole.static_loads()
    rows = []
    for name, what in (("M", "mass"), ("C", "damping"), ("K", "stiffness")):
        A = getattr(vehicle, name)
        rows += [(f"{name}_{i}_{j}", PARAM, FIXED, Real, float(A[i - 1, j - 1]), None,
                  f"{what} matrix entry [{i}, {j}] (SI, by the units of DOFs {i} and {j}: m or rad); symmetric")
                 for i in dofs for j in dofs]
    rows += [(f"translation_{i}", PARAM, FIXED, Real, float(vehicle.translation[i - 1]), "1",
              f"motion of DOF {i} under a rigid unit lift: 1 for a displacement, 0 for a rotation") for i in dofs]
    rows += [(f"axle_dof_{a}", PARAM, FIXED, Integer, vehicle.axle_dofs[a - 1] + 1, None,
              f"the DOF (1 .. {n}) of axle {a}'s displacement", (1, n)) for a in axles]
    rows += [(f"axle_x_{a}", PARAM, FIXED, Real, float(vehicle.axle_x[a - 1]), "m",
              f"axle {a}'s position behind the front axle (the first is 0), >= 0", (0.0, None)) for a in axles]
    if fleet == 1:
        rows += [("offset", PARAM, FIXED, Real, 0.0, "m", "distance of the front axle behind the front of the group, "
                  ">= 0", (0.0, None))]
    else:
        rows += [(f"offset_{k}", PARAM, FIXED, Real, float(o), "m", f"distance of vehicle {k}'s front axle behind "
                  "the front of the group, >= 0", (0.0, None)) for k, o in enumerate(start_offsets(vehicle, fleet), 1)]
    dofs, axles, per_copy = range(1, n + 1), range(1, na + 1), vehicle.n_axles
    rows += [
        ("g", PARAM, FIXED, Real, 9.81, "m/s2", "gravity, > 0", (0.0, None)),
        ("v0", PARAM, FIXED, Real, 20.0, "m/s", "speed of the group at t = 0, > 0", (0.0, None)),
        ("a0", PARAM, FIXED, Real, 0.0, "m/s2", "constant acceleration of the group (negative brakes)"),
        ("x0", PARAM, FIXED, Real, 0.0, "m", "position of the group's front at t = 0"),
        ("contact", PARAM, FIXED, CONTACTS, "compliant", None, "contact model: 1 rigid (the master sets the modes) | "
                                                                "2 compliant (default: the tyres decide)"),
        ("tyre_law", PARAM, FIXED, TYRE_LAWS_, "linear", None, "compliant contact: tyre law 1 linear | 2 hertz"),
        ("tyre_k", PARAM, FIXED, Real, 1.0e9, None, "compliant contact: tyre stiffness of every axle, > 0 "
                                                    "(N/m linear, N/m^n hertz)", (0.0, None)),
        ("tyre_c", PARAM, FIXED, Real, 0.0, "N.s/m", "compliant contact: tyre damping, >= 0", (0.0, None)),
        ("tyre_exponent", PARAM, FIXED, Real, 1.5, "1", "compliant contact: Hertz exponent n, >= 1", (1.0, None)),
        ("integrator", PARAM, FIXED, INTEGRATORS_, "wilson", None, "time stepper: 1 wilson | 2 newmark"),
        ("theta", PARAM, FIXED, Real, 1.4, "1", "Wilson's theta, >= 1 (>= 1.37 unconditionally stable)",
         (1.0, MAX_THETA)),
        ("substeps", PARAM, FIXED, Integer, 1, None, f"internal steps per communication step, 1 .. {MAX_SUBSTEPS}",
         (1, MAX_SUBSTEPS)),
    ]
    for a in axles:
        axle = axle_name(a, per_copy, fleet)
        rows += [(f"{name}_{a}", INPUT, CONT, Real, 0.0, unit, f"{axle}: {text}")
                 for name, unit, text in CONTINUOUS_INPUTS]
        rows += [(f"mode_{a}", INPUT, DISC, MODES, "contact", None,
                  f"{axle}, rigid contact: 1 contact, 2 flight, 3 impact (set by the master)"),
                 (f"J_{a}", INPUT, DISC, Real, 0.0, "N.s", f"impulse on {axle}, upward, at the start of every step "
                                                           "while nonzero: qd += M^-1 E J (set it back to 0)")]
    rows += [(f"{name}_{i}", OUTPUT, CONT, Real, 0.0, None,
              f"DOF {i} ({whole.labels[i - 1]}): {text} (m or rad by the DOF, per s^k)")
             for i in dofs for name, text in (("q", "displacement from static equilibrium, up"),
                                              ("qd", "velocity"), ("qdd", "acceleration"))]
    for a in axles:
        axle = axle_name(a, per_copy, fleet)
        rows += [(f"p_c_{a}", OUTPUT, CONT, Real, float(W[a - 1]), "N", f"upward force of the deck on {axle}"),
                 (f"W_{a}", OUTPUT, CONT, Real, float(W[a - 1]), "N",
                  f"static load of {axle} on a rigid flat road (the vehicle's static equilibrium)"),
                 (f"x_{a}", OUTPUT, CONT, Real, 0.0, "m", f"position of {axle} along the bridge"),
                 (f"gap_{a}", OUTPUT, CONT, Real, 0.0, "m", f"{axle}'s displacement minus u_a"),
                 (f"in_contact_{a}", OUTPUT, DISC, Integer, 1, None,
                  f"1 if the deck carries {axle} at the end of the step")]
    rows += [("v", OUTPUT, CONT, Real, 20.0, "m/s", "horizontal speed"),
             ("a", OUTPUT, CONT, Real, 0.0, "m/s2", "horizontal acceleration"),
             ("tension", OUTPUT, DISC, Integer, 0, None,
              "1 if an axle in rigid contact (mode 1) ended the step with p_c_a < 0: it should be in flight"),
             ("implausible", OUTPUT, DISC, Integer, 0, None,
              f"1 if an axle in contact (rigid or tyre) had |p_c_a| beyond {PLAUSIBLE_FORCE:g} times its static "
              "load W_a at the end of the step: the coupling has probably diverged")]
    return tuple(rows)


class VbiLinearVehicle(SlaveSupport, Fmi2Slave):
    author = "vbi-cosim"
    description = ("multi-axle linear vehicle (M q'' + C q' + K q = f; bodies on springs and dampers, each axle "
                   "meeting the deck) on a moving deck surface: rigid contact with master-set modes per axle "
                   "(contact, flight, impact) or compliant tyres")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    # built in setup(), never changed afterwards: shared by reference in rollback states
    SHARED_STATE = frozenset({"_vehicle", "_one", "_stepper", "_tyre", "_speed", "_names", "_at",
                              "_rigid_sensitivities"})

    def __init__(self, choices="enumeration", vehicle="half-car", fleet=1, **kwargs):
        super().__init__(**kwargs)
        self.choice_type = check_choice_type(choices)   # fixed by the build (fmus/build.py)
        start = from_spec(vehicle)
        fleet = check_whole("fleet", fleet, 1)
        n, na = start.n_dofs * fleet, start.n_axles * fleet
        self._t = 0.0
        # Real outputs live in one array (SlaveSupport.register_outputs_in): the table's in
        # their order, then the sensitivity matrix (n_axles, 4 n_axles), row by row
        rows = variables(start, fleet)
        real_outputs = [row for row in rows if row[1] == OUTPUT and row[3] is Real]
        at = {row[0]: i for i, row in enumerate(real_outputs)}
        self._sensitivity_at = len(real_outputs)
        self._out = np.zeros(len(real_outputs) + na * 4 * na)
        for row in rows:
            if row[0] in at:
                self._out[at[row[0]]] = row[4]
                self.register_outputs_in([(row[0], at[row[0]], None, row[5], row[6])])
            else:
                self.register_table([row])
        axles = range(1, na + 1)
        self._names = dict(
            inputs=tuple(f"{name}_{a}" for name, _, _ in CONTINUOUS_INPUTS for a in axles),   # u_1.., ud_1.., ..
            modes=tuple(f"mode_{a}" for a in axles), J=tuple(f"J_{a}" for a in axles),
            in_contact=tuple(f"in_contact_{a}" for a in axles),
            n=n, na=na, shape=(start.n_axles, start.n_dofs), fleet=fleet)
        self._at = {name: np.array([at[f"{name}_{i}"] for i in range(1, count + 1)])
                    for name, count in (("q", n), ("qd", n), ("qdd", n), ("p_c", na), ("W", na), ("x", na),
                                        ("gap", na))}
        self._at.update(v=at["v"], a=at["a"])
        self._last_step, self._due = None, frozenset()
        self._rigid_sensitivities = {}      # compute_group
        per_copy = start.n_axles
        for a in axles:
            copy = range((a - 1) // per_copy * per_copy + 1, (a - 1) // per_copy * per_copy + per_copy + 1)
            for b in copy:           # copies of a fleet share no spring: other entries are 0
                self.register_outputs_in(
                    (f"dp_c_{name}_{a}_{b}", self._sensitivity_at + (a - 1) * 4 * na + 4 * (b - 1) + k, "sensitivity",
                     unit, f"dp_c_{a}/d{wrt}_{b}: the end-of-step force on axle {a} per unit end-of-step {wrt}_{b} "
                           "over the last step; 0 before the first (exact in modes 1-3; central differences on tyres)")
                    for k, (name, unit, wrt) in enumerate(SENSITIVITIES))
        self.register_table([TIMING_ROW])
        self.register_rates(self._names["inputs"], [unit for _, unit, _ in CONTINUOUS_INPUTS for _ in axles])
        self.register_table([ERROR_ROW])

    # -- initialisation: check the parameters, static equilibrium on the surface ------------
    def setup(self):
        problems = []
        check = functools.partial(problem, problems)
        for fn, names in CHECKS:
            for name in names:
                check(fn, name, getattr(self, name))
        contact, integrator = (self.chosen_or_noted(problems, name) for name in ("contact", "integrator"))
        law = self.chosen_or_noted(problems, "tyre_law") if contact == "compliant" else None   # rigid: no tyre
        self._tyre = check(Tyre, law, self.tyre_k, self.tyre_c, self.tyre_exponent) if law else None
        self._stepper = check(make_stepper, integrator, self.theta) if integrator else None
        check(check_whole, "substeps", self.substeps, 1, MAX_SUBSTEPS)
        self._one, self._vehicle = self._built(problems)
        if self._vehicle is not None and not problems and not math.isfinite(self._vehicle.weight(self.g)):
            problems.append(f"parameter 'g' = {self.g!r}: the weight is beyond floating-point range")
        self._timing = self.chosen_or_noted(problems, "input_timing")
        if problems:
            raise ValueError("; ".join(problems))
        self._speed = SpeedLaw(self.v0, self.a0, self.x0)
        self._W = self._vehicle.static_loads(self.g)
        self._inputs = self._read_inputs()
        finite_inputs(self, self._names["J"])             # checked here, applied from the first step on
        self._phases = np.full(self._names["na"], COMPLIANT) if contact == "compliant" else self._checked_modes()
        held = (self._phases == CONTACT) | (self._phases == COMPLIANT)
        u = self._inputs
        P = np.where(self._phases == IMPACT, u.P, 0.0)
        self._state = initial_state(self._vehicle, held, u.u, u.ud, u.udd, P, self.g)
        self._publish(self._t, u.u)

    def _built(self, problems):
        """(one vehicle, the fleet's convoy of them: ``linear.convoy``; the same for one) of
        the parameters, or (None, None) with the problem noted (matrices by their entries'
        names, DOF indices counted from 1)."""
        na, n = self._names["shape"]
        fleet = self._names["fleet"]
        matrix = {name: np.array([[getattr(self, f"{name}_{i}_{j}") for j in range(1, n + 1)]
                                  for i in range(1, n + 1)], dtype=float) for name in "MCK"}
        fields = dict(translation=[getattr(self, f"translation_{i}") for i in range(1, n + 1)],
                      axle_dofs=[getattr(self, f"axle_dof_{a}") for a in range(1, na + 1)],
                      axle_x=[getattr(self, f"axle_x_{a}") for a in range(1, na + 1)],
                      offsets=[self.offset] if fleet == 1 else [getattr(self, f"offset_{k}")
                                                                for k in range(1, fleet + 1)])
        try:
            dofs = tuple(check_whole(f"axle_dof_{a}", d, 1, n) - 1 for a, d in enumerate(fields["axle_dofs"], 1))
            one = LinearVehicle(matrix["M"], matrix["C"], matrix["K"], dofs, tuple(fields["axle_x"]),
                                np.array(fields["translation"], dtype=float),
                                fields["offsets"][0] if fleet == 1 else 0.0)
            return one, one if fleet == 1 else convoy(one, fields["offsets"])
        except ParameterError as exc:
            if exc.field in matrix:
                what = f"parameters '{exc.field}_i_j' (the {n} x {n} matrix {exc.field})"
            elif exc.field in ("axle_dofs", "axle_x", "translation", "offsets"):
                name = {"axle_dofs": "axle_dof", "offsets": "offset"}.get(exc.field, exc.field)
                what = f"parameters '{name}_*' = {fields[exc.field]!r}"
            else:
                what = f"parameter '{exc.field}' = {exc.value!r}"
            problems.append(f"{what}: {exc.reason} (DOF and entry indices in the reason count from 0)"
                            if exc.field in matrix else f"{what}: {exc.reason}")
            return None, None

    # -- one communication step -------------------------------------------------------------
    def advance(self, t, h):
        values = self.input_ends(self._names["inputs"], np.concatenate(self._inputs), h)
        start, end = (Inputs(*np.asarray(v).reshape(4, self._names["na"])) for v in values)
        J = np.array(finite_inputs(self, self._names["J"]))
        if not np.all(self._phases == COMPLIANT):
            # a mode set by the master changes the equations from here on, not the state
            self._phases = self._checked_modes()
        state = apply_impulses(self._vehicle, self._state, J) if np.any(J) else self._state
        self._state = communication_step(self._stepper, h, self._vehicle, self._phases, state, start, end,
                                         self.substeps, self.g, self._tyre)
        self._last_step = (self._phases, state, start, end, h)
        self._due = frozenset({"sensitivity"})
        self._inputs = end
        self._publish(t + h, end.u)
        self._check_plausible(t + h)

    # -- pieces ------------------------------------------------------------------------------
    def _read_inputs(self) -> Inputs:
        values = np.array(finite_inputs(self, self._names["inputs"]))
        return Inputs(*values.reshape(4, self._names["na"]))

    def _checked_modes(self) -> np.ndarray:
        return np.array(self.choice_inputs(self._names["modes"]))

    def compute_group(self, group):
        """The sensitivity matrix of the last step (the lazy group of dp_c_*: SlaveSupport),
        copy by copy in a fleet (they share no spring: the other blocks are 0), each from
        the one vehicle's kernel.  In rigid phases it depends on the phases and h alone, so
        it is kept by them (a cache of pure values, shared by rollback)."""
        phases, state, start, end, h = self._last_step
        rigid = not np.any(phases == COMPLIANT)
        key = (tuple(int(c) for c in phases), h) if rigid else None
        out = self._rigid_sensitivities.get(key) if rigid else None
        if out is None:
            (per, n), na = self._names["shape"], self._names["na"]
            out = np.zeros((na, 4 * na))
            for k in range(self._names["fleet"]):
                ax, dofs = slice(k * per, (k + 1) * per), slice(k * n, (k + 1) * n)
                copy = (LinearState(state.q[dofs], state.qd[dofs], state.qdd[dofs], state.p[ax]),
                        Inputs(*(x[ax] for x in start)), Inputs(*(x[ax] for x in end))) if not rigid else (None,) * 3
                out[ax, 4 * ax.start:4 * ax.stop] = force_sensitivity(self._stepper, h, self._one, phases[ax],
                                                                      self.substeps, *copy, self.g, self._tyre)
            if rigid:
                if len(self._rigid_sensitivities) >= 64:
                    del self._rigid_sensitivities[next(iter(self._rigid_sensitivities))]
                self._rigid_sensitivities[key] = out
        self._out[self._sensitivity_at:] = out.ravel()

    def _publish(self, t, u):
        """The outputs at time t from the state and the surface u (per axle) at t."""
        state, vehicle = self._state, self._vehicle
        if not all(np.isfinite(a).all() for a in (state.q, state.qd, state.qdd, state.p)):
            raise FloatingPointError("the vehicle's state is not finite")
        out, at = self._out, self._at
        out[at["q"]], out[at["qd"]], out[at["qdd"]] = state.q, state.qd, state.qdd
        out[at["p_c"]], out[at["W"]] = state.p, self._W
        out[at["x"]] = self._speed.position(t, vehicle.positions)
        out[at["gap"]] = state.q[list(vehicle.axle_dofs)] - u
        out[at["v"]], out[at["a"]] = self._speed.speed(t), self.a0
        carried = np.where(self._phases == COMPLIANT, state.p > 0.0, self._phases == CONTACT)
        self.__dict__.update(zip(self._names["in_contact"], carried.astype(int).tolist()))

    def _check_plausible(self, t):
        """Flag (and warn of, once the next step starts from this one) rigid contact in
        tension and a contact force beyond PLAUSIBLE_FORCE static axle loads."""
        p, phases = self._state.p, self._phases
        tension = np.flatnonzero((phases == CONTACT) & (p < 0.0))
        loaded = (phases == CONTACT) | (phases == COMPLIANT)
        wild = np.flatnonzero(loaded & (np.abs(p) > PLAUSIBLE_FORCE * self._W))
        self.tension, self.implausible = int(tension.size > 0), int(wild.size > 0)
        if tension.size:
            a = int(tension[0])
            self.hold_warning("tension", f"t = {t:.9g} s: rigid contact carries tension on axle {a + 1}, p_c_{a + 1} = "
                              f"{p[a]:.6g} N < 0 at the end of the step, and the next step is still in contact "
                              f"(mode_{a + 1} = 1): the axle should have been switched to flight (mode 2) where its "
                              "force crossed 0; the output 'tension' flags every such step (this is logged once)",
                              still=lambda: getattr(self, f"mode_{a + 1}") == CONTACT)
        if wild.size:
            a = int(wild[0])
            self.hold_warning("p_c", f"t = {t:.9g} s: |p_c_{a + 1}| = {abs(p[a]):.6g} N is {abs(p[a]) / self._W[a]:.3g} "
                              f"static loads W_{a + 1} = {self._W[a]:.7g} N, beyond {PLAUSIBLE_FORCE:g}: the coupling "
                              "has probably diverged (rigid contact under an explicit exchange is unstable: iterate "
                              "the step or use compliant contact); the output 'implausible' flags every such step "
                              "(this is logged once)")
