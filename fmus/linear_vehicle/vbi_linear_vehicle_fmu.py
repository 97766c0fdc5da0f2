"""VbiLinearVehicle: a multi-axle linear vehicle (``LinearVehicle``) as an FMI 2.0 co-simulation slave.

One vehicle, its number of axles and DOFs fixed when the FMU is built (``vehicle``, below);
its matrices, axle attachment and positions are parameters.  A declarative variable table
(``variables``), the parameter checks and calls into ``vbi_kernels.vehicle.linear_phases``
(the step with each axle in its phase, the substeps, the linear input ramp, the force
sensitivities) and ``linear_impact`` (the impulses); no numerics here.  Inputs per axle as
the 2-DOF FMU's (fmus/vehicle): values at the start of the step, extrapolated with their
rates (``input_timing = start``), or at its end; with ``contact = rigid`` the master sets
each axle's ``mode_a``, with ``compliant`` the tyres decide.  See fmus/linear_vehicle/README.md.

``fmus/build.py`` fixes ``choices`` and ``vehicle`` through pythonfmu's ``newargs``, rewriting
the defaults of ``__init__`` in the shipped copy (so no ``from __future__`` import here).
``vehicle`` is a preset name (``presets.PRESETS``: the shape and the start values) or
``"A axles, N dofs"`` (a master's build: ``presets.of_shape``'s start values).
"""
import functools
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment

from vbi_kernels.common.errors import ParameterError, check_finite, check_nonnegative, check_positive, check_whole
from vbi_kernels.common.steppers import INTEGRATORS, MAX_THETA, make_stepper
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear import LinearVehicle
from vbi_kernels.vehicle.linear_impact import apply_impulses
from vbi_kernels.vehicle.linear_phases import communication_step, force_sensitivity, initial_state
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
CHECKS = ((check_positive, ("g", "v0")), (check_nonnegative, ("offset",)), (check_finite, ("a0", "x0")))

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


def variables(vehicle: LinearVehicle) -> tuple:
    """The variable table of a build for ``vehicle``'s shape, its values the start values:
    (name, causality, variability, type, start, unit, description[, (min, max)])."""
    n, na = vehicle.n_dofs, vehicle.n_axles
    dofs, axles = range(1, n + 1), range(1, na + 1)
    W = vehicle.static_loads()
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
    rows += [
        ("g", PARAM, FIXED, Real, 9.81, "m/s2", "gravity, > 0", (0.0, None)),
        ("offset", PARAM, FIXED, Real, 0.0, "m", "distance of the front axle behind the front of the group, >= 0",
         (0.0, None)),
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
        rows += [(f"{name}_{a}", INPUT, CONT, Real, 0.0, unit, f"axle {a}: {text}")
                 for name, unit, text in CONTINUOUS_INPUTS]
        rows += [(f"mode_{a}", INPUT, DISC, MODES, "contact", None,
                  f"axle {a}, rigid contact: 1 contact, 2 flight, 3 impact (set by the master)"),
                 (f"J_{a}", INPUT, DISC, Real, 0.0, "N.s", f"impulse on axle {a}, upward, at the start of every step "
                                                           "while nonzero: qd += M^-1 E J (set it back to 0)")]
    rows += [(f"{name}_{i}", OUTPUT, CONT, Real, 0.0, None,
              f"DOF {i} ({vehicle.labels[i - 1]}): {text} (m or rad by the DOF, per s^k)")
             for i in dofs for name, text in (("q", "displacement from static equilibrium, up"),
                                              ("qd", "velocity"), ("qdd", "acceleration"))]
    for a in axles:
        rows += [(f"p_c_{a}", OUTPUT, CONT, Real, float(W[a - 1]), "N", f"upward force of the deck on axle {a}"),
                 (f"W_{a}", OUTPUT, CONT, Real, float(W[a - 1]), "N",
                  f"static load of axle {a} on a rigid flat road (the vehicle's static equilibrium)"),
                 (f"x_{a}", OUTPUT, CONT, Real, 0.0, "m", f"position of axle {a} along the bridge"),
                 (f"gap_{a}", OUTPUT, CONT, Real, 0.0, "m", f"axle {a}'s displacement minus u_a"),
                 (f"in_contact_{a}", OUTPUT, DISC, Integer, 1, None,
                  f"1 if the deck carries axle {a} at the end of the step")]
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
    SHARED_STATE = frozenset({"_vehicle", "_stepper", "_tyre", "_speed", "_names", "_rigid_sensitivities"})

    def __init__(self, choices="enumeration", vehicle="half-car", **kwargs):
        super().__init__(**kwargs)
        self.choice_type = check_choice_type(choices)   # fixed by the build (fmus/build.py)
        start = from_spec(vehicle)
        n, na = start.n_dofs, start.n_axles
        self._t = 0.0
        self.register_table(variables(start))
        axles = range(1, na + 1)
        self._names = dict(
            inputs=tuple(f"{name}_{a}" for name, _, _ in CONTINUOUS_INPUTS for a in axles),   # u_1.., ud_1.., ..
            modes=tuple(f"mode_{a}" for a in axles), J=tuple(f"J_{a}" for a in axles),
            q=tuple(f"{name}_{i}" for name in ("q", "qd", "qdd") for i in range(1, n + 1)),
            n=n, na=na)
        self._last_step, self._sensitivity = None, np.zeros((na, 4 * na))
        # rigid phases: the sensitivity depends on the phases and h alone (linear_phases.
        # force_sensitivity), so it is kept by them; a cache of pure values, shared by rollback
        self._rigid_sensitivities = {}
        for a in axles:
            for b in axles:
                for k, (name, unit, wrt) in enumerate(SENSITIVITIES):
                    var = f"dp_c_{name}_{a}_{b}"
                    self.register_variable(Real(var, causality=OUTPUT, variability=CONT, initial=CALCULATED,
                                                getter=lambda a=a, c=4 * (b - 1) + k: self._read_sensitivity(a - 1, c),
                                                description=f"dp_c_{a}/d{wrt}_{b}: the end-of-step force on axle {a} "
                                                            f"per unit end-of-step {wrt}_{b} over the last step; 0 "
                                                            "before the first (exact in modes 1-3; central "
                                                            "differences on tyres)"))
                    self.annotate(var, unit)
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
        self._vehicle = self._built(problems)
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
        """The LinearVehicle of the parameters, or None with its problem noted (matrices by
        their entries' names, DOF indices counted from 1)."""
        n, na = self._names["n"], self._names["na"]
        matrix = {name: np.array([[getattr(self, f"{name}_{i}_{j}") for j in range(1, n + 1)]
                                  for i in range(1, n + 1)], dtype=float) for name in "MCK"}
        fields = dict(translation=[getattr(self, f"translation_{i}") for i in range(1, n + 1)],
                      axle_dofs=[getattr(self, f"axle_dof_{a}") for a in range(1, na + 1)],
                      axle_x=[getattr(self, f"axle_x_{a}") for a in range(1, na + 1)])
        try:
            dofs = tuple(check_whole(f"axle_dof_{a}", d, 1, n) - 1 for a, d in enumerate(fields["axle_dofs"], 1))
            return LinearVehicle(matrix["M"], matrix["C"], matrix["K"], dofs, tuple(fields["axle_x"]),
                                 np.array(fields["translation"], dtype=float), self.offset)
        except ParameterError as exc:
            if exc.field in matrix:
                what = f"parameters '{exc.field}_i_j' (the {n} x {n} matrix {exc.field})"
            elif exc.field in ("axle_dofs", "axle_x", "translation"):
                what = f"parameters '{exc.field.replace('_dofs', '_dof')}_*' = {fields[exc.field]!r}"
            else:
                what = f"parameter '{exc.field}' = {exc.value!r}"
            problems.append(f"{what}: {exc.reason} (DOF and entry indices in the reason count from 0)"
                            if exc.field in matrix else f"{what}: {exc.reason}")
            return None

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
        self._inputs = end
        self._publish(t + h, end.u)
        self._check_plausible(t + h)

    # -- pieces ------------------------------------------------------------------------------
    def _read_inputs(self) -> Inputs:
        values = np.array(finite_inputs(self, self._names["inputs"]))
        return Inputs(*values.reshape(4, self._names["na"]))

    def _checked_modes(self) -> np.ndarray:
        return np.array([self.choice_input(name) for name in self._names["modes"]])

    def _read_sensitivity(self, a, column):
        if self._last_step is not None:
            phases, state, start, end, h = self._last_step
            self._last_step = None
            try:   # a getter must not raise (pythonfmu: fmi2Fatal): a failure stops the FMU instead
                key = (tuple(int(c) for c in phases), h) if not np.any(phases == COMPLIANT) else None
                cached = self._rigid_sensitivities.get(key)
                if cached is None:
                    cached = force_sensitivity(self._stepper, h, self._vehicle, phases, self.substeps, state, start,
                                               end, self.g, self._tyre)
                    if key is not None and len(self._rigid_sensitivities) < 64:
                        self._rigid_sensitivities[key] = cached
                self._sensitivity = cached
            except Exception as exc:   # noqa: BLE001
                self._sensitivity = np.full_like(self._sensitivity, np.nan)
                self._fail(f"the contact forces' sensitivity: {type(exc).__name__}: {exc}")
        return float(self._sensitivity[a, column])

    def _publish(self, t, u):
        """The outputs at time t from the state and the surface u (per axle) at t."""
        state, vehicle = self._state, self._vehicle
        values = np.concatenate([state.q, state.qd, state.qdd])
        if not np.all(np.isfinite(values)) or not np.all(np.isfinite(state.p)):
            raise FloatingPointError("the vehicle's state is not finite")
        for name, value in zip(self._names["q"], values):
            setattr(self, name, float(value))
        y = state.q[list(vehicle.axle_dofs)]
        x = self._speed.position(t, vehicle.positions)
        compliant = self._phases == COMPLIANT
        for a in range(vehicle.n_axles):
            i = a + 1
            setattr(self, f"p_c_{i}", float(state.p[a]))
            setattr(self, f"W_{i}", float(self._W[a]))
            setattr(self, f"x_{i}", float(x[a]))
            setattr(self, f"gap_{i}", float(y[a] - u[a]))
            setattr(self, f"in_contact_{i}", int(state.p[a] > 0.0) if compliant[a] else int(self._phases[a] == CONTACT))
        self.v, self.a = float(self._speed.speed(t)), float(self.a0)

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
