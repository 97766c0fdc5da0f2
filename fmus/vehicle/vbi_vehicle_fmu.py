"""VbiVehicle: the 2-DOF vehicle of Cheng et al. (1999) as an FMI 2.0 co-simulation slave.

A declarative variable table, the parameter checks and calls into ``vbi_kernels.vehicle.phases``
(the phase steps, the substeps, the linear input ramp, the impulse, the force sensitivity); no
numerics here.  Inputs are the values at the start of the step, extrapolated with their rates
(or, with ``input_timing = end``, at its end; the impulse J: at its start); with ``contact = rigid``
the master sets ``mode`` (1 contact, 2 flight, 3 impact), with ``compliant`` the tyre decides.
See fmus/vehicle/README.md.

``fmus/build.py`` fixes ``choices`` (Enumerations or Integers, CHOICE_TYPES) through pythonfmu's
``newargs``, rewriting the default of ``__init__`` in the shipped copy: so no ``from __future__``
import here (with ``newargs`` pythonfmu prepends an import, which would make it a syntax error).
"""
import functools
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment

from vbi_kernels.common.errors import check_finite, check_nonnegative, check_positive, check_whole
from vbi_kernels.common.steppers import INTEGRATORS, MAX_THETA, make_stepper
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.model import Fleet, Vehicle
from vbi_kernels.vehicle.phases import (COMPLIANT, CONTACT, CONTACT_MODELS, FIELDS, FLIGHT, IMPACT, Inputs, WheelState,
                                        communication_step, force_sensitivity, impulse, initial_state, wheel_outputs)
from vbi_kernels.vehicle.tyre import TYRE_LAWS, Tyre
from fmus.support import (ERROR_ROW, MAX_SUBSTEPS, PLAUSIBLE_FORCE, TIMING_ROW, Choices, SlaveSupport,
                          check_choice_type, finite_inputs, finite_outputs, problem)

PARAM, INPUT, OUTPUT = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
CALCULATED = Fmi2Initial.calculated
FIXED, CONT, DISC = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Variability.discrete

INPUTS = ("u", "ud", "udd", "P")
CHECKS = ((check_positive, ("M1", "M2", "k", "g", "v0")), (check_nonnegative, ("c", "offset")),
          (check_finite, ("a0", "x0")))

# the choices, Enumerations of the model description (the kernels own the names)
CONTACTS = Choices.of("vbi.Contact", "contact model", CONTACT_MODELS, (
    "the wheel follows the deck; the master switches the mode (separation, impact)",
    "a tyre spring between wheel and deck decides contact itself"))
TYRE_LAWS_ = Choices.of("vbi.TyreLaw", "tyre force law", TYRE_LAWS, (
    "p = tyre_k * compression", "p = tyre_k * compression^tyre_exponent"))
INTEGRATORS_ = Choices.of("vbi.Integrator", "time stepper", INTEGRATORS,
                          ("Wilson's theta method", "Newmark's average acceleration"))
MODES = Choices.of("vbi.Mode", "rigid contact's phase, set by the master", ("contact", "flight", "impact"), (
    "the wheel on the deck", "the wheel in the air", "the wheel under the impact force P"))
assert MODES.value("contact") == CONTACT and MODES.value("flight") == FLIGHT and MODES.value("impact") == IMPACT

# name, causality, variability, type, start, unit, description[, (min, max)].  The starts: a
# paper-like heavy vehicle (kappa0 = 0.25, zeta_v = 0.125) in static equilibrium on a still deck
VARIABLES = (
    ("M1", PARAM, FIXED, Real, 2.5e4, "kg", "unsprung (wheel) mass, > 0", (0.0, None)),
    ("M2", PARAM, FIXED, Real, 1.0e5, "kg", "sprung (body) mass, > 0", (0.0, None)),
    ("k", PARAM, FIXED, Real, 1.44e7, "N/m", "suspension stiffness, > 0", (0.0, None)),
    ("c", PARAM, FIXED, Real, 3.0e5, "N.s/m", "suspension damping, >= 0", (0.0, None)),
    ("g", PARAM, FIXED, Real, 9.81, "m/s2", "gravity, > 0", (0.0, None)),
    ("offset", PARAM, FIXED, Real, 0.0, "m", "distance behind the front of the vehicle group, >= 0", (0.0, None)),
    ("v0", PARAM, FIXED, Real, 20.0, "m/s", "speed of the group at t = 0, > 0", (0.0, None)),
    ("a0", PARAM, FIXED, Real, 0.0, "m/s2", "constant acceleration of the group (negative brakes)"),
    ("x0", PARAM, FIXED, Real, 0.0, "m", "position of the group's front at t = 0"),
    # compliant by default: the model any FMI master can run (rigid needs an iterating master
    # that switches the mode; libcosim cannot even choose it: it ignores Enumerations)
    ("contact", PARAM, FIXED, CONTACTS, "compliant", None, "contact model: 1 rigid (the master sets the mode) | "
                                                            "2 compliant (default: the tyre decides)"),
    ("tyre_law", PARAM, FIXED, TYRE_LAWS_, "linear", None, "compliant contact: tyre law 1 linear | 2 hertz"),
    # no unit: N/m for the linear law, N/m^n for Hertz's
    ("tyre_k", PARAM, FIXED, Real, 1.0e9, None, "compliant contact: tyre stiffness, > 0 (N/m linear, N/m^n hertz)",
     (0.0, None)),
    ("tyre_c", PARAM, FIXED, Real, 0.0, "N.s/m", "compliant contact: tyre damping, >= 0", (0.0, None)),
    ("tyre_exponent", PARAM, FIXED, Real, 1.5, "1", "compliant contact: Hertz exponent n, >= 1", (1.0, None)),
    ("integrator", PARAM, FIXED, INTEGRATORS_, "wilson", None, "time stepper: 1 wilson | 2 newmark"),
    ("theta", PARAM, FIXED, Real, 1.4, "1", "Wilson's theta, >= 1 (>= 1.37 unconditionally stable)",
     (1.0, MAX_THETA)),
    ("substeps", PARAM, FIXED, Integer, 1, None, f"internal steps per communication step, 1 .. {MAX_SUBSTEPS}",
     (1, MAX_SUBSTEPS)),
    ("u", INPUT, CONT, Real, 0.0, "m", "deck surface under the wheel (up), at the step start (input_timing = "
                                       "start) or end"),
    ("ud", INPUT, CONT, Real, 0.0, "m/s", "total rate of u (eq. 3)"),
    ("udd", INPUT, CONT, Real, 0.0, "m/s2", "total acceleration of u (eq. 4)"),
    ("mode", INPUT, DISC, MODES, "contact", None, "rigid contact: 1 contact, 2 flight, 3 impact (set by the master)"),
    ("P", INPUT, CONT, Real, 0.0, "N", "impact force, upward on the wheel, in mode 3"),
    ("p_c", OUTPUT, CONT, Real, 1226250.0, "N", "upward force of the deck on the wheel"),
    ("y1", OUTPUT, CONT, Real, 0.0, "m", "wheel displacement, up from static equilibrium"),
    ("y1d", OUTPUT, CONT, Real, 0.0, "m/s", "wheel velocity"),
    ("y1dd", OUTPUT, CONT, Real, 0.0, "m/s2", "wheel acceleration"),
    ("y2", OUTPUT, CONT, Real, 0.0, "m", "body displacement, up from static equilibrium"),
    ("y2d", OUTPUT, CONT, Real, 0.0, "m/s", "body velocity"),
    ("y2dd", OUTPUT, CONT, Real, 0.0, "m/s2", "body acceleration"),
    ("x", OUTPUT, CONT, Real, 0.0, "m", "position of the vehicle along the bridge"),
    ("v", OUTPUT, CONT, Real, 20.0, "m/s", "horizontal speed"),
    ("a", OUTPUT, CONT, Real, 0.0, "m/s2", "horizontal acceleration"),
    ("gap", OUTPUT, CONT, Real, 0.0, "m", "y1 - u (negative: tyre compressed beyond static)"),
    ("in_contact", OUTPUT, DISC, Integer, 1, None, "1 if the deck carries the wheel at the end of the step"),
    ("J", INPUT, DISC, Real, 0.0, "N.s",
     "impulse on the wheel, upward, at the start of every step while nonzero: y1d += J/M1 (set it back to 0)"),
    ("tension", OUTPUT, DISC, Integer, 0, None,
     "1 if rigid contact (mode 1) ended the step with p_c < 0: the wheel should be in flight"),
    ("implausible", OUTPUT, DISC, Integer, 0, None,
     f"1 if in contact (rigid or tyre) |p_c| exceeded {PLAUSIBLE_FORCE:g} axle loads (M1 + M2) g at the end of "
     "the step: the coupling has probably diverged"),
)
# the contact force's sensitivity to the end-of-step inputs over the last step (0 before
# the first): computed when first read after a step
SENSITIVITIES = (("dp_c_du", "N/m", "u"), ("dp_c_dud", "N.s/m", "ud"), ("dp_c_dudd", "N.s2/m", "udd"),
                 ("dp_c_dP", "1", "P"))


class VbiVehicle(SlaveSupport, Fmi2Slave):
    author = "vbi-cosim"
    description = ("2-DOF vehicle (unsprung M1, sprung M2, k, c) of Cheng et al. 1999 on a moving deck "
                   "surface: rigid contact with master-set modes (contact, flight, impact) or a compliant tyre")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    # built in setup(), never changed afterwards: shared by reference in rollback states
    SHARED_STATE = frozenset({"_vehicle", "_fleet", "_stepper", "_tyre", "_speed"})

    def __init__(self, choices="enumeration", **kwargs):
        super().__init__(**kwargs)
        self.choice_type = check_choice_type(choices)   # fixed by the build (fmus/build.py --choices)
        self._t = 0.0
        self.register_table(VARIABLES)
        self._last_step, self._sensitivity = None, np.zeros(len(SENSITIVITIES))
        for k, (name, unit, wrt) in enumerate(SENSITIVITIES):
            self.register_variable(Real(name, causality=OUTPUT, variability=CONT, initial=CALCULATED,
                                        getter=lambda k=k: self._read_sensitivity(k),
                                        description=f"dp_c/d{wrt}: the end-of-step contact force per unit "
                                                    f"end-of-step {wrt} over the last step; 0 before the first "
                                                    f"(exact in modes 1-3; central differences on the tyre)"))
            self.annotate(name, unit)
        self.register_table([TIMING_ROW])
        self.register_rates(INPUTS, (self._annotations[name][0] for name in INPUTS))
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
        if not problems and not math.isfinite((self.M1 + self.M2) * self.g):
            largest = max(("M1", "M2", "g"), key=lambda n: abs(getattr(self, n)))
            problems.append(f"parameter '{largest}' = {getattr(self, largest)!r}: the weight (M1 + M2) g "
                            "is beyond floating-point range")
        self._timing = self.chosen_or_noted(problems, "input_timing")
        if problems:
            raise ValueError("; ".join(problems))

        self._vehicle = Vehicle(self.M1, self.M2, self.k, self.c, self.offset)
        self._fleet = Fleet.of([self._vehicle])
        self._speed = SpeedLaw(self.v0, self.a0, self.x0)
        self._inputs = Inputs(*finite_inputs(self, INPUTS))
        finite_inputs(self, ("J",))                       # checked here, applied from the first step on
        self._phase = COMPLIANT if contact == "compliant" else self.choice_input("mode")
        self._publish(initial_state(self._stepper, self._fleet, self._phase, self._inputs, self._tyre, self.g),
                      self._t, self._inputs.u)

    # -- one communication step -------------------------------------------------------------
    def advance(self, t, h):
        start, end = (Inputs(*values) for values in self.input_ends(INPUTS, self._inputs, h))
        J, = finite_inputs(self, ("J",))
        if self._phase != COMPLIANT:
            # a mode set by the master changes the equations from here on, not the state
            self._phase = self.choice_input("mode")
        state = impulse(WheelState.one(*(getattr(self, name) for name in FIELDS)), self._fleet, J)
        self._publish(communication_step(self._stepper, h, self._fleet, self._phase, state, start, end,
                                         self.substeps, self._tyre, self.g), t + h, end.u)
        self._last_step = (self._phase, state, start, end, h)
        self._inputs = end
        self._check_plausible(t + h)

    # -- pieces ------------------------------------------------------------------------------
    def _read_sensitivity(self, k):
        if self._last_step is not None:
            phase, state, start, end, h = self._last_step
            self._last_step = None
            try:   # a getter must not raise (pythonfmu: fmi2Fatal): a failure stops the FMU instead
                self._sensitivity = force_sensitivity(self._stepper, h, self._fleet, phase, state, start, end,
                                                      self.substeps, self._tyre, self.g)[0]
            except Exception as exc:   # noqa: BLE001
                self._sensitivity = np.full(len(SENSITIVITIES), np.nan)
                self._fail(f"the contact force's sensitivity: {type(exc).__name__}: {exc}")
        return float(self._sensitivity[k])

    def _check_plausible(self, t):
        """Flag (and warn of, once the next step starts from this one) rigid contact in
        tension and a contact force of the vehicle's own (contact or tyre) beyond
        PLAUSIBLE_FORCE axle loads."""
        weight = float(self._fleet.weight(self.g)[0])
        self.tension = int(self._phase == CONTACT and self.p_c < 0.0)
        # in flight and impact p_c is the master's P (a hard impact pulse may reach 1000 axle loads)
        self.implausible = int(self._phase in (CONTACT, COMPLIANT) and abs(self.p_c) > PLAUSIBLE_FORCE * weight)
        if self.tension:
            self.hold_warning("tension", f"t = {t:.9g} s: rigid contact carries tension, p_c = {self.p_c:.6g} N < 0 "
                              "at the end of the step, and the next step is still in contact (mode 1): the wheel "
                              "should have been switched to flight (mode 2) where p_c crossed 0; the output "
                              "'tension' flags every such step (this is logged once)",
                              still=lambda: self.mode == CONTACT)
        if self.implausible:
            self.hold_warning("p_c", f"t = {t:.9g} s: |p_c| = {abs(self.p_c):.6g} N is {abs(self.p_c) / weight:.3g} "
                              f"axle loads (M1 + M2) g = {weight:.7g} N, beyond {PLAUSIBLE_FORCE:g}: the coupling "
                              "has probably diverged (rigid contact under an explicit exchange is unstable: "
                              "iterate the step or use compliant contact); the output 'implausible' flags every "
                              "such step (this is logged once)")

    def _publish(self, state, t, u):
        """The outputs at time t from the wheel state and the surface u at t."""
        for name, value in wheel_outputs(self._phase, state, u).items():
            setattr(self, name, value)
        self.x, self.v, self.a = float(self._speed.position(t, self.offset)), float(self._speed.speed(t)), float(self.a0)
        finite_outputs(self, FIELDS + ("gap", "x", "v"))
