"""VbiVehicle: the 2-DOF vehicle of Cheng et al. (1999) as an FMI 2.0 co-simulation slave.

A thin adapter over the kernels of the bundled package ``vbi_vehicle`` (vehicle.py,
tyre.py, kinematics.py, steppers.py); no physics here.  See fmus/vehicle/README.md for the
equations, every variable, the input timing and the mode semantics.

Inputs are the values at the END of the communication step; within the step they vary
linearly from the previous step's end values.  With ``contact = rigid`` the master sets
``mode`` (1 contact, 2 flight, 3 impact); with ``compliant`` the tyre decides.

(No ``from __future__`` import here: with ``newargs`` pythonfmu prepends an import to the
shipped copy of the script, which would make it a syntax error.)
"""
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment

from vbi_kernels.common.errors import ParameterError, check_finite, check_nonnegative, check_positive
from fmus.support import MAX_SUBSTEPS, SlaveSupport, finite_inputs
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.common.steppers import make_stepper
from vbi_kernels.vehicle.tyre import Tyre, step_compliant_ends
from vbi_kernels.vehicle.model import Fleet, Vehicle, contact_force, step_contact, step_free

PARAM, INPUT, OUTPUT = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
FIXED, CONT, DISC, EXACT = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Variability.discrete, Fmi2Initial.exact

CONTACT, FLIGHT, IMPACT = 1, 2, 3
CONTACT_MODELS = ("rigid", "compliant")

# name, causality, variability, type, unit, description
VARIABLES = (
    ("M1", PARAM, FIXED, Real, "kg", "unsprung (wheel) mass, > 0"),
    ("M2", PARAM, FIXED, Real, "kg", "sprung (body) mass, > 0"),
    ("k", PARAM, FIXED, Real, "N/m", "suspension stiffness, > 0"),
    ("c", PARAM, FIXED, Real, "N.s/m", "suspension damping, >= 0"),
    ("g", PARAM, FIXED, Real, "m/s2", "gravity, > 0"),
    ("offset", PARAM, FIXED, Real, "m", "distance behind the front of the vehicle group, >= 0"),
    ("v0", PARAM, FIXED, Real, "m/s", "speed of the group at t = 0, > 0"),
    ("a0", PARAM, FIXED, Real, "m/s2", "constant acceleration of the group (negative brakes)"),
    ("x0", PARAM, FIXED, Real, "m", "position of the group's front at t = 0"),
    ("contact", PARAM, FIXED, String, None, "contact model: rigid | compliant"),
    ("tyre_law", PARAM, FIXED, String, None, "compliant contact: tyre law linear | hertz"),
    ("tyre_k", PARAM, FIXED, Real, None, "compliant contact: tyre stiffness, > 0 (N/m linear, N/m^n hertz)"),
    ("tyre_c", PARAM, FIXED, Real, "N.s/m", "compliant contact: tyre damping, >= 0"),
    ("tyre_exponent", PARAM, FIXED, Real, "1", "compliant contact: Hertz exponent n, >= 1"),
    ("integrator", PARAM, FIXED, String, None, "time stepper: wilson | newmark"),
    ("theta", PARAM, FIXED, Real, "1", "Wilson's theta, >= 1 (>= 1.37 unconditionally stable)"),
    ("substeps", PARAM, FIXED, Integer, None, "internal steps per communication step, 1 .. 10000"),
    ("u", INPUT, CONT, Real, "m", "deck surface under the wheel at the end of the step (up)"),
    ("ud", INPUT, CONT, Real, "m/s", "total rate of u (eq. 3) at the end of the step"),
    ("udd", INPUT, CONT, Real, "m/s2", "total acceleration of u (eq. 4) at the end of the step"),
    ("mode", INPUT, DISC, Integer, None, "rigid contact: 1 contact, 2 flight, 3 impact (set by the master)"),
    ("P", INPUT, CONT, Real, "N", "impact force, upward on the wheel, in mode 3, at the end of the step"),
    ("p_c", OUTPUT, CONT, Real, "N", "upward force of the deck on the wheel"),
    ("y1", OUTPUT, CONT, Real, "m", "wheel displacement, up from static equilibrium"),
    ("y1d", OUTPUT, CONT, Real, "m/s", "wheel velocity"),
    ("y1dd", OUTPUT, CONT, Real, "m/s2", "wheel acceleration"),
    ("y2", OUTPUT, CONT, Real, "m", "body displacement, up from static equilibrium"),
    ("y2d", OUTPUT, CONT, Real, "m/s", "body velocity"),
    ("y2dd", OUTPUT, CONT, Real, "m/s2", "body acceleration"),
    ("x", OUTPUT, CONT, Real, "m", "position of the vehicle along the bridge"),
    ("v", OUTPUT, CONT, Real, "m/s", "horizontal speed"),
    ("a", OUTPUT, CONT, Real, "m/s2", "horizontal acceleration"),
    ("gap", OUTPUT, CONT, Real, "m", "y1 - u (negative: tyre compressed beyond static)"),
    ("in_contact", OUTPUT, DISC, Integer, None, "1 if the deck carries the wheel at the end of the step"),
    ("error", OUTPUT, DISC, String, None, "'' or the message that stopped the FMU"),
)


class VbiVehicle(SlaveSupport, Fmi2Slave):
    author = "vbi-cosim"
    description = ("2-DOF vehicle (unsprung M1, sprung M2, k, c) of Cheng et al. 1999 on a moving deck "
                   "surface: rigid contact with master-set modes (contact, flight, impact) or a compliant tyre")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

    # built in setup(), never changed afterwards: shared by reference in rollback states
    SHARED_STATE = frozenset({"_vehicle", "_fleet", "_stepper", "_tyre", "_speed"})

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # parameters (defaults: a paper-like heavy vehicle, kappa0 = 0.25, zeta_v = 0.125)
        self.M1, self.M2, self.k, self.c, self.g = 2.5e4, 1.0e5, 1.44e7, 3.0e5, 9.81
        self.offset, self.v0, self.a0, self.x0 = 0.0, 20.0, 0.0, 0.0
        self.contact, self.tyre_law = "rigid", "linear"
        self.tyre_k, self.tyre_c, self.tyre_exponent = 1.0e9, 0.0, 1.5
        self.integrator, self.theta, self.substeps = "wilson", 1.4, 1
        # inputs
        self.u = self.ud = self.udd = self.P = 0.0
        self.mode = CONTACT
        # outputs (start values: static equilibrium of the defaults)
        self.p_c = (self.M1 + self.M2) * self.g
        self.y1 = self.y1d = self.y1dd = self.y2 = self.y2d = self.y2dd = 0.0
        self.x, self.v, self.a, self.gap = self.x0, self.v0, self.a0, 0.0
        self.in_contact, self.error = 1, ""
        self._t = 0.0
        # pythonfmu 0.7.0 writes no unit attribute: the unit goes into the description
        for name, causality, variability, kind, unit, text in VARIABLES:
            extra = {"initial": EXACT} if causality is OUTPUT else {}
            var = kind(name, causality=causality, variability=variability,
                       description=f"{text} [{unit}]" if unit else text, **extra)
            # parameters: a change after initialisation is refused with a warning
            (self.register_parameter if causality is PARAM else self.register_variable)(var)

    # -- initialisation: derive everything, static equilibrium on the surface -------------
    def setup(self):
        problems = []

        def check(fn, *args):
            try:
                return fn(*args)
            except ParameterError as exc:
                problems.append(f"parameter '{exc.field}' = {exc.value!r}: {exc.reason}")
                return None

        for name in ("M1", "M2", "k", "g", "v0"):
            check(check_positive, name, getattr(self, name))
        for name in ("c", "offset"):
            check(check_nonnegative, name, getattr(self, name))
        for name in ("a0", "x0"):
            check(check_finite, name, getattr(self, name))
        if self.contact not in CONTACT_MODELS:
            problems.append(f"parameter 'contact' = {self.contact!r}: must be one of {', '.join(CONTACT_MODELS)}")
        self._tyre = check(Tyre, self.tyre_law, self.tyre_k, self.tyre_c, self.tyre_exponent) \
            if self.contact == "compliant" else None
        self._stepper = check(make_stepper, self.integrator, self.theta)
        substeps = self.substeps
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= MAX_SUBSTEPS:
            problems.append(f"parameter 'substeps' = {substeps!r}: must be a whole number 1 .. {MAX_SUBSTEPS}")
        if not problems and not math.isfinite((self.M1 + self.M2) * self.g):
            largest = max(("M1", "M2", "g"), key=lambda n: abs(getattr(self, n)))
            problems.append(f"parameter '{largest}' = {getattr(self, largest)!r}: the weight (M1 + M2) g "
                            "is beyond floating-point range")
        if problems:
            raise ValueError("; ".join(problems))

        self._vehicle = Vehicle(self.M1, self.M2, self.k, self.c, self.offset)
        self._fleet = Fleet.of([self._vehicle])
        self._speed = SpeedLaw(self.v0, self.a0, self.x0)
        self._compliant = self.contact == "compliant"
        u, ud, udd, _ = finite_inputs(self, ("u", "ud", "udd", "P"))
        self.y1, self.y1d, self.y2, self.y2d = u, ud, u, 0.0
        self._mode = CONTACT if self._compliant else self._checked_mode()
        initial = self._stepper.consistent     # its zero step gives consistent accelerations
        if self._compliant:
            self._step_compliant(0.0, u, ud, initial)
        elif self._mode == CONTACT:
            self.y1dd = udd
            y2dd = step_contact(initial, 0.0, self._fleet, *self._arr(self.y2, self.y2d, self.y2dd),
                                *self._arr(u, ud))[2]
            self.y2dd = float(y2dd[0])
            self.p_c = float(contact_force(self.M1, self.M2, udd, self.y2dd, self.g))
        else:
            self.p_c = float(self.P) if self._mode == IMPACT else 0.0
            self._step_free(0.0, self.p_c, initial)
        self._finish_outputs(self._t, u, ud)
        self._u0, self._ud0, self._udd0, self._P0 = u, ud, udd, float(self.P)

    # -- one communication step -------------------------------------------------------------
    def advance(self, t, h):
        u1, ud1, udd1, P1 = finite_inputs(self, ("u", "ud", "udd", "P"))
        u0, ud0, udd0, P0 = self._u0, self._ud0, self._udd0, self._P0
        if not self._compliant:
            # a mode set by the master changes the equations from here on, not the state:
            # the step (a very short one at a switch) carries the state into the new mode
            self._mode = self._checked_mode()
        n, st = int(self.substeps), self._stepper
        dt = h / n
        for i in range(1, n + 1):
            if i == n:
                ub, udb, uddb, Pb = u1, ud1, udd1, P1
            else:
                s = i / n
                ub, udb, uddb, Pb = (x0 + s * (x1 - x0) for x0, x1 in
                                     ((u0, u1), (ud0, ud1), (udd0, udd1), (P0, P1)))
            if self._compliant:
                # the tyre force varies linearly from p_c (its value at the sub-step start)
                # to its value at the end state, as the bridge sees the wheel force
                self._step_compliant(dt, ub, udb)
            elif self._mode == CONTACT:
                # the wheel rides the surface from its state at the sub-step start (after a
                # re-attach: its flight state), as master.monolithic steps it
                y2 = step_contact(st, dt, self._fleet, *self._arr(self.y2, self.y2d, self.y2dd),
                                  *self._arr(st.at_collocation(self.y1, ub), st.at_collocation(self.y1d, udb)))
                self.y2, self.y2d, self.y2dd = (float(x[0]) for x in y2)
                self.y1, self.y1d, self.y1dd = ub, udb, uddb
                self.p_c = float(contact_force(self.M1, self.M2, uddb, self.y2dd, self.g))
            else:
                P = 0.0 if self._mode == FLIGHT else Pb
                self._step_free(dt, st.at_collocation(self.p_c, P))   # p_c: the force at the start
                self.p_c = P
        self._finish_outputs(t + h, u1, ud1)
        self._u0, self._ud0, self._udd0, self._P0 = u1, ud1, udd1, P1

    # -- pieces ------------------------------------------------------------------------------
    def _checked_mode(self) -> int:
        mode = self.mode
        if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or mode not in (CONTACT, FLIGHT, IMPACT):
            raise ValueError(f"input 'mode' = {mode!r}: must be 1 (contact), 2 (flight) or 3 (impact)")
        return int(mode)

    def _step_free(self, dt, P_tau, stepper=None):
        Y, Yd, Ydd = self._pairs()
        Y, Yd, Ydd = step_free(stepper or self._stepper, dt, self._fleet, Y, Yd, Ydd, np.array([P_tau]), self.g)
        self._set_pairs(Y, Yd, Ydd)

    def _step_compliant(self, dt, u1, ud1, stepper=None):
        """Tyre contact to the (sub-)step end, where the surface is (u1, ud1); dt = 0 is an
        instant (Stepper.step), with ``stepper.consistent`` the consistent initial state."""
        Y, Yd, Ydd = self._pairs()
        Y, Yd, Ydd, F1 = step_compliant_ends(stepper or self._stepper, dt, self._fleet, self._tyre, Y, Yd, Ydd,
                                             np.array([self.p_c]), np.array([u1]), np.array([ud1]), self.g)
        self._set_pairs(Y, Yd, Ydd)
        self.p_c = float(F1[0])

    def _finish_outputs(self, t, u, ud):
        """Outputs at time t that follow from the state and the inputs u, u' at t."""
        if self._compliant:
            self.in_contact = int(self.p_c > 0.0)      # p_c: the tyre force of the end state
        else:
            self.in_contact = int(self._mode == CONTACT)
        self.gap = self.y1 - u
        self.x = float(self._speed.position(t, self.offset))
        self.v = float(self._speed.speed(t))
        self.a = float(self.a0)
        for name in ("p_c", "y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "gap", "x", "v"):
            if not math.isfinite(getattr(self, name)):
                raise FloatingPointError(f"output {name} = {getattr(self, name)!r} is not finite")

    @staticmethod
    def _arr(*values):
        return tuple(np.array([float(v)]) for v in values)

    def _pairs(self):
        return (np.array([[self.y1, self.y2]]), np.array([[self.y1d, self.y2d]]),
                np.array([[self.y1dd, self.y2dd]]))

    def _set_pairs(self, Y, Yd, Ydd):
        self.y1, self.y2 = float(Y[0, 0]), float(Y[0, 1])
        self.y1d, self.y2d = float(Yd[0, 0]), float(Yd[0, 1])
        self.y1dd, self.y2dd = float(Ydd[0, 0]), float(Ydd[0, 1])
