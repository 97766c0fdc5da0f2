"""What both FMU slaves share: full-state rollback, the step and error contract.

``SlaveSupport`` is a mixin for a pythonfmu 0.7.0 ``Fmi2Slave``: it saves and restores
every instance attribute (getFMUstate/setFMUstate, pickled for serialisation), checks each
doStep (step size, communication point, initialised), and never lets an exception reach
pythonfmu's wrapper: a failure is logged at error level naming the parameter or value, the
``error`` output carries it and every later step is refused, which the FMI front
(``fmus/guard``) turns into fmi2Error.  Each FMU bundles this file in its own build-unique
package (``fmus/build.py``).  Why each of these is needed: docs/pitfalls.md.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import re
import traceback
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

__all__ = ["SlaveSupport", "parse_floats", "finite_inputs", "finite_outputs", "problem", "TIME_RTOL", "MAX_SUBSTEPS",
           "ERROR_ROW", "PLAUSIBLE_FORCE", "PLAUSIBLE_DEFLECTION", "INPUT_TIMINGS", "RATE_SUFFIX", "TIMING_ROW", "Choices", "unit_exponents",
           "CHOICE_TYPES", "check_choice_type"]

# attributes of pythonfmu's Fmi2Slave that must not be replaced on restore (the C side
# holds the log list; ``vars`` holds getters closed over ``self``)
INFRA_ATTRS = frozenset({"vars", "log_queue", "instance_name", "resources", "visible", "guid", "author",
                         "license", "version", "copyright", "modelName", "description",
                         "default_experiment", "_annotations", "choice_type", "_buffered", "_lazy_sets",
                         "_plain_inputs"})
# attributes outside the FMU state: messages held for the step just taken (a setFMUstate
# drops them: that step was a trial) and the kinds already logged (once per instance)
TRANSIENT_ATTRS = frozenset({"_held", "_warned"})
_NOT_STATE = INFRA_ATTRS | TRANSIENT_ATTRS
_IMMUTABLE = (int, float, complex, str, bytes, bool, type(None), frozenset, tuple)
_IMMUTABLE_TYPES = frozenset(_IMMUTABLE)
TIME_RTOL = 1e-9  # a step must start where the last one ended, to this fraction of the step (or 4 ulps)
MAX_SUBSTEPS = 10_000   # internal steps per communication step: more would hang the host
# physical bounds of the exchanged quantities: beyond them the slaves flag and warn (a plain
# master's diverging exchange otherwise runs on silently)
PLAUSIBLE_FORCE = 100.0       # |contact force| in axle loads, in contact (the paper's rough cases: up to 5)
PLAUSIBLE_DEFLECTION = 0.1    # |deck deflection| as a fraction of the longest span
#: what an input set before doStep(t, h) means (docs/interface.md, Timing): ``start``, the FMI
#: standard, its value at t, extrapolated over the step with the rate a master sets by
#: fmi2SetRealInputDerivatives (0 unless set: held); ``end``, its value at t + h, the inputs
#: ramped linearly from the last step's (an iterating master's: a rigid wheel meets the deck
#: at t + h)
INPUT_TIMINGS = ("start", "end")
RATE_SUFFIX = "_rate"   # the local variable that holds an input's derivative (fmus/guard sets it)
#: the ``error`` output every slave has (a row of ``SlaveSupport.register_table``)
ERROR_ROW = ("error", Fmi2Causality.output, Fmi2Variability.discrete, String, "", None,
             "'' or the message that stopped the FMU")


@dataclass(frozen=True)
class Choices:
    """An FMI Enumeration type: ``items`` are (name, description), of values 1, 2, ... in
    order.  A variable of this type is set and read as an Integer (its item's value); the
    slave reads it by ``SlaveSupport.chosen``, which also takes the item's name (Python use)."""

    name: str            # the type's name in TypeDefinitions
    description: str
    items: tuple

    @classmethod
    def of(cls, name, description, names, descriptions=None):
        return cls(name, description, tuple(zip(names, descriptions or [""] * len(names))))

    @property
    def names(self) -> tuple:
        return tuple(item for item, _ in self.items)

    def value(self, item: str) -> int:
        return self.names.index(item) + 1

    def listing(self) -> str:
        return ", ".join(f"{k} ({item})" for k, item in enumerate(self.names, start=1))

    def item(self, field: str, value) -> str:
        """The item ``value`` (its value, or its name) stands for; ValueError naming ``field``."""
        if isinstance(value, str):
            named = {item.lower(): item for item in self.names}.get(value.strip().lower())
            if named is not None:
                return named
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and 1 <= value <= len(self.items):
            return self.names[int(value) - 1]
        raise ValueError(f"parameter '{field}' = {value!r}: must be one of {self.listing()}")


#: how a build declares its choices (fmus/build.py --choices): FMI Enumerations, the standard's
#: (fmpy sets them), or Integers 1 .. n, for hosts that ignore Enumeration variables (measured:
#: libcosim 0.0.6 and ecos 0.7.2 skip them, so their defaults would always apply)
CHOICE_TYPES = ("enumeration", "integer")


def check_choice_type(value) -> str:
    if value not in CHOICE_TYPES:
        raise ValueError(f"choices = {value!r}: must be one of {', '.join(CHOICE_TYPES)}")
    return value


#: an input's timing (INPUT_TIMINGS) as the ``input_timing`` parameter every slave has
TIMINGS = Choices.of("vbi.InputTiming", "what an input set before doStep(t, h) means", INPUT_TIMINGS, (
    "FMI standard: the value at t, extrapolated over the step with the rate set by fmi2SetRealInputDerivatives",
    "the value at t + h, ramped from the last step's (an iterating master's choice)"))
TIMING_ROW = ("input_timing", Fmi2Causality.parameter, Fmi2Variability.fixed, TIMINGS, "start", None,
              "input timing: 1 start (FMI standard: inputs are values at the step start, extrapolated with the "
              "rates set by fmi2SetRealInputDerivatives) | 2 end (values at the step end, ramped from the last "
              "step's: an iterating master's choice)")

# -- units: a unit is written as symbols joined by '.', each with an integer power, and '/'
# before each factor of the denominator ("N.s2/m", "m/s2/N"); "1" is dimensionless
_SI = {"m": {"m": 1}, "kg": {"kg": 1}, "s": {"s": 1}, "N": {"kg": 1, "m": 1, "s": -2},
       "J": {"kg": 1, "m": 2, "s": -2}}
_FACTOR = re.compile(r"([A-Za-z]+)(-?\d*)$")


def unit_exponents(unit: str) -> dict:
    """SI base-unit exponents of ``unit``: unit_exponents("N.s/m") == {"kg": 1, "s": -1}."""
    total = {}
    for k, part in enumerate(unit.split("/")):
        for factor in part.split("."):
            if factor == "1":
                continue
            match = _FACTOR.match(factor)
            if match is None or match.group(1) not in _SI:
                raise ValueError(f"unit {unit!r}: {factor!r} is not one of {', '.join(_SI)} with a power")
            power = int(match.group(2) or 1) * (-1 if k else 1)
            for base, e in _SI[match.group(1)].items():
                total[base] = total.get(base, 0) + e * power
    return {base: e for base, e in total.items() if e}


def _per_second(unit: str) -> str:
    """The unit of a rate of ``unit``: "m" -> "m/s", "m/s" -> "m/s2", "m/s2" -> "m/s3"."""
    match = re.search(r"/s(\d*)$", unit)
    return f"{unit[:match.start()]}/s{int(match.group(1) or 1) + 1}" if match else f"{unit}/s"


def _number(value) -> str:
    return f"{value:.16g}" if isinstance(value, float) else str(value)


def _copy(value):
    kind = type(value)
    if kind in _IMMUTABLE_TYPES or isinstance(value, _IMMUTABLE):
        return value
    if kind is np.ndarray:
        return value.copy()
    if dataclasses.is_dataclass(value) and kind.__dataclass_params__.frozen:
        return value      # the kernels' states: frozen, their arrays replaced by every step, never written
    return copy.deepcopy(value)


def parse_floats(field: str, text) -> tuple:
    """'25, 30 25' -> (25.0, 30.0, 25.0); raises ValueError naming ``field``."""
    parts = str(text).replace(",", " ").split()
    if not parts:
        raise ValueError(f"parameter '{field}' is empty")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"parameter '{field}' = {text!r}: not a list of numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"parameter '{field}' = {text!r}: every entry must be finite")
    return values


def finite_inputs(slave, names) -> tuple:
    """The inputs ``names`` of ``slave`` as floats; ValueError naming the first that is not finite."""
    values = tuple(map(float, map(slave.__dict__.__getitem__, names)))
    if not all(map(math.isfinite, values)):
        name, value = next((n, v) for n, v in zip(names, values) if not math.isfinite(v))
        raise ValueError(f"input '{name}' = {value!r}: must be finite")
    return values


def finite_outputs(slave, names) -> None:
    """FloatingPointError naming the first of the outputs ``names`` that is not finite."""
    for name in names:
        value = getattr(slave, name)
        if not math.isfinite(value):
            raise FloatingPointError(f"output {name} = {value!r} is not finite")


def problem(problems: list, fn, *args):
    """``fn(*args)``, or None with a kernel ParameterError (field, value, reason) appended to
    ``problems`` as "parameter 'field' = value: reason": every bad parameter is named at once."""
    try:
        return fn(*args)
    except ValueError as exc:
        if not hasattr(exc, "field"):
            raise
        problems.append(f"parameter '{exc.field}' = {exc.value!r}: {exc.reason}")
        return None


class SlaveSupport:
    """Mixin for a pythonfmu Fmi2Slave: subclasses implement ``setup()`` (derive everything
    from the parameters, raise on a bad one) and ``advance(t, h)`` (one communication step).

    ``self.error`` (register it as a String output) is '' or the message that stopped it.
    """

    # objects built in setup() that never change afterwards: shared, not copied, by rollback
    SHARED_STATE = frozenset()
    choice_type = "enumeration"    # CHOICE_TYPES: set by the slave's __init__ from its build

    def register_table(self, rows):
        """Declare scalar variables from rows (name, causality, variability, type, start,
        unit, description[, (min, max)]): the attribute starts at ``start``, parameters are
        fixed once initialised (``register_parameter``), outputs have initial = calculated.
        ``type`` is Real, Integer, String or a ``Choices`` (an Enumeration; ``start`` is an
        item's name).  The unit and the bounds go into the model description (``to_xml``)."""
        for name, causality, variability, kind, start, unit, text, *bounds in rows:
            choices = kind if isinstance(kind, Choices) else None
            setattr(self, name, choices.value(start) if choices else start)
            extra = {"initial": Fmi2Initial.calculated} if causality == Fmi2Causality.output else {}
            var = (Integer if choices else kind)(name, causality=causality, variability=variability,
                                                 description=text, **extra)
            self.annotate(name, unit, *(bounds[0] if bounds else ()), choices=choices)
            (self.register_parameter if causality == Fmi2Causality.parameter else self.register_variable)(var)
            if causality in (Fmi2Causality.input, Fmi2Causality.local) and (kind in (Real, Integer) or choices):
                # plain attributes: set_real/set_integer store a whole call's values at once
                plain = self.__dict__.setdefault("_plain_inputs", {Real: {}, Integer: {}})
                plain[Integer if choices else kind][var.value_reference] = name

    def register_outputs_in(self, entries):
        """Real outputs kept in ``self._out``, a flat float array the slave writes: entries
        (name, index into it, group, unit, description).  ``group`` None, or a lazy group:
        the slave's ``compute_group(group)`` fills its entries when one is first read while
        ``self._due`` (a frozenset the slave sets after each step) names it.  An
        fmi2GetReal of such outputs alone is one fancy index into the array."""
        buffered = self.__dict__.setdefault("_buffered", {})
        lazy = self.__dict__.setdefault("_lazy_sets", {})
        for name, i, group, unit, text in entries:
            getter = (lambda i=i: float(self._out[i])) if group is None else (lambda i=i, g=group: self._read_lazy(i, g))
            var = Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                       initial=Fmi2Initial.calculated, description=text, getter=getter)
            self.register_variable(var)
            self.annotate(name, unit)
            buffered[var.value_reference] = i
            if group is not None:
                lazy.setdefault(group, set()).add(i)

    def _read_lazy(self, i, group):
        if group in self._due:
            self._compute_due(group)
        return float(self._out[i])

    def _compute_due(self, group):
        self._due = self._due - {group}
        try:   # a getter must not raise (pythonfmu: fmi2Fatal): a failure stops the FMU instead
            self.compute_group(group)
        except Exception as exc:   # noqa: BLE001
            self._out[sorted(self._lazy_sets.get(group, ()))] = np.nan
            self._fail(f"outputs after the step ({group}): {type(exc).__name__}: {exc}")

    def annotate(self, name, unit=None, low=None, high=None, choices=None):
        """What pythonfmu 0.7.0 does not write of variable ``name``: its unit, its min and
        max, its Enumeration type (``to_xml``)."""
        self.__dict__.setdefault("_annotations", {})[name] = (unit, low, high, choices)

    def chosen(self, name) -> str:
        """The item name of Enumeration parameter ``name``; ValueError naming it if its value is none."""
        return self._annotations[name][3].item(name, getattr(self, name))

    def chosen_or_noted(self, problems: list, name):
        """``chosen(name)``, or None with its problem appended to ``problems`` (every bad
        parameter is named at once)."""
        try:
            return self.chosen(name)
        except ValueError as exc:
            problems.append(str(exc))
            return None

    def choice_inputs(self, names) -> list:
        """``choice_input`` of each of ``names`` (one Enumeration), checked at once."""
        values = list(map(self.__dict__.__getitem__, names))
        top = len(self._annotations[names[0]][3].names) if names else 0
        if all(type(v) is int and 1 <= v <= top for v in values):
            return values
        return [self.choice_input(name) for name in names]     # names the first bad one

    def choice_input(self, name) -> int:
        """The value of Enumeration input ``name`` (an Integer 1 .. n); ValueError naming it
        and its items otherwise, e.g. "input 'mode' = 4: must be 1 (contact), 2 (flight) or 3
        (impact)"."""
        value, items = getattr(self, name), self._annotations[name][3].names
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= len(items):
            named = [f"{k} ({item})" for k, item in enumerate(items, start=1)]
            raise ValueError(f"input '{name}' = {value!r}: must be {', '.join(named[:-1])} or {named[-1]}")
        return int(value)

    def to_xml(self, model_options=dict()):   # noqa: B006 - pythonfmu's signature
        """pythonfmu's model description plus the units (UnitDefinitions), the Enumeration
        types (TypeDefinitions), and each variable's unit, min, max and declared type (a
        choice of an ``integer`` build: an Integer of min 1, max n)."""
        root = super().to_xml(model_options)
        notes, units, types = self.__dict__.get("_annotations", {}), {}, {}
        for sv in root.find("ModelVariables"):
            unit, low, high, choices = notes.get(sv.get("name"), (None, None, None, None))
            typed = sv[0]
            if choices is not None and self.choice_type == "enumeration":
                typed.tag = "Enumeration"
                typed.set("declaredType", choices.name)
                types[choices.name] = choices
            elif choices is not None:     # an Integer 1 .. n: the items are in the description
                low, high = 1, len(choices.items)
            if unit is not None and unit != "1":
                typed.set("unit", unit)
                units[unit] = unit_exponents(unit)
            for key, value in (("min", low), ("max", high)):
                if value is not None:
                    typed.set(key, _number(value))
        at = list(root).index(root.find("CoSimulation")) + 1
        if types:
            definitions = Element("TypeDefinitions")
            for choices in types.values():
                simple = SubElement(definitions, "SimpleType", name=choices.name, description=choices.description)
                enumeration = SubElement(simple, "Enumeration")
                for value, (item, text) in enumerate(choices.items, start=1):
                    SubElement(enumeration, "Item", name=item, value=str(value), **({"description": text} if text else {}))
            root.insert(at, definitions)
        if units:
            definitions = Element("UnitDefinitions")
            for unit in sorted(units):
                SubElement(SubElement(definitions, "Unit", name=unit), "BaseUnit",
                           {base: str(e) for base, e in units[unit].items()})
            root.insert(at, definitions)
        return root

    def log(self, msg, status=None, category=None, debug=None):
        """pythonfmu 0.7.0 hands the message to the host's logger as its printf format
        (fmpy's logger proxy, like most C hosts, formats it): a '%' from a parameter value
        would read garbage arguments, so every '%' is sent as '%%'."""
        if self.__dict__.get("_previewing"):    # said again when initialisation ends
            return
        super().log(str(msg).replace("%", "%%"), Fmi2Status.ok if status is None else status, category, debug)

    # -- input timing --------------------------------------------------------------------
    def register_rates(self, names, units):
        """A local Real ``<name>_rate`` per continuous input (of unit ``units[k]``): its time
        derivative for the next steps (start timing), set through fmi2SetRealInputDerivatives
        (order 1)."""
        self.register_table((f"{name}{RATE_SUFFIX}", Fmi2Causality.local, Fmi2Variability.continuous, Real, 0.0,
                             _per_second(unit), f"d({name})/dt for the steps from now on, set by "
                                          f"fmi2SetRealInputDerivatives (order 1); input_timing = start only")
                            for name, unit in zip(names, units))

    def checked_timing(self) -> str:
        return self.chosen("input_timing")

    def input_ends(self, names, previous, h) -> tuple:
        """(start, end): the values of the continuous inputs ``names`` at the start and the
        end of a step of h (s), by ``input_timing``: start, the inputs and the inputs plus h
        times their rates; end, ``previous`` (the last step's end values) and the inputs.
        ValueError naming a non-finite input or rate."""
        now = np.array(finite_inputs(self, names))
        if self._timing == "end":
            return np.asarray(previous, dtype=float), now
        return now, now + h * np.array(finite_inputs(self, [f"{n}{RATE_SUFFIX}" for n in names]))

    # -- warnings about a step, once a step starts from it ------------------------------
    def hold_warning(self, kind: str, message: str, still=None):
        """Log ``message`` at warning level when the next step starts from the step just
        taken, unless a setFMUstate comes first (a master's trial step is never reported) or
        ``still()`` is then false (e.g. the master has switched the mode); each ``kind``
        once per instance (its output flag marks every step)."""
        if kind not in self.__dict__.setdefault("_warned", set()):
            self.__dict__.setdefault("_held", []).append((kind, message, still))

    def _release_held(self):
        held, self._held = self.__dict__.get("_held", []), []
        warned = self.__dict__.setdefault("_warned", set())
        for kind, message, still in held:
            if kind not in warned and (still is None or still()):
                warned.add(kind)
                self.log(message, Fmi2Status.warning)

    # -- rollback ------------------------------------------------------------------------
    # The state is the instance's __dict__ but the infrastructure: plain values are shared
    # (immutable), arrays and other mutable values copied, SHARED_STATE shared.  Variables
    # are plain attributes (no properties), so a dict update restores them.
    def _get_fmu_state(self):
        state = {k: v for k, v in self.__dict__.items() if k not in _NOT_STATE}
        shared = self.SHARED_STATE
        for k, v in state.items():
            if type(v) not in _IMMUTABLE_TYPES and k not in shared:
                state[k] = _copy(v)
        return state

    def _set_fmu_state(self, state):
        d = self.__dict__
        for k in [k for k in d if k not in _NOT_STATE and k not in state]:
            del d[k]
        d.update(state)
        shared = self.SHARED_STATE
        for k, v in state.items():
            if type(v) not in _IMMUTABLE_TYPES and k not in shared:
                d[k] = _copy(v)
        self._held = []

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        return pickle.loads(data)

    # -- outputs in initialisation mode ------------------------------------------------
    # Outputs are initial = calculated: a host may read them in initialisation mode, after
    # setting parameters and inputs, before exitInitializationMode (libcosim copies them to
    # the connected inputs then).  So a read in initialisation mode runs ``setup`` first
    # when anything was set since the last one: the outputs are those of the values set so
    # far.  A failure there is silent (the values may be incomplete yet): exiting
    # initialisation names it.
    def enter_initialization_mode(self):
        self._preview_due = True      # a read before any set shows the defaults' outputs

    def _preview(self):
        if self.__dict__.get("_preview_due") and not getattr(self, "_initialized", False):
            self._preview_due, self._previewing = False, True
            if not hasattr(self, "_t"):
                self._t = 0.0
            try:
                self.setup()
            except Exception:   # noqa: BLE001 - reported when initialisation ends
                pass
            finally:
                self._previewing = False

    def _changed(self):
        if "_preview_due" in self.__dict__:
            self._preview_due = True

    def get_real(self, vrs):
        self._preview()
        buffered = self.__dict__.get("_buffered")
        if buffered:
            try:
                at = [buffered[vr] for vr in vrs]
            except KeyError:        # other variables among them: pythonfmu's, one by one
                pass
            else:
                due = self.__dict__.get("_due")
                if due:
                    for group in tuple(due):
                        if not self._lazy_sets.get(group, frozenset()).isdisjoint(at):
                            self._compute_due(group)
                return self._out[at].tolist()
        return super().get_real(vrs)

    def get_integer(self, vrs):
        self._preview()
        return super().get_integer(vrs)

    def get_string(self, vrs):
        self._preview()
        return super().get_string(vrs)

    def set_real(self, vrs, values):
        self._changed()
        if not self._set_plain(Real, vrs, values):
            super().set_real(vrs, values)

    def set_integer(self, vrs, values):
        self._changed()
        if not self._set_plain(Integer, vrs, values):
            super().set_integer(vrs, values)

    def _set_plain(self, kind, vrs, values) -> bool:
        """Store the values of plain input attributes (register_table) at once; False, and
        nothing stored, if any of ``vrs`` is another variable (pythonfmu then sets them)."""
        plain = self.__dict__.get("_plain_inputs")
        if not plain:
            return False
        try:
            names = [plain[kind][vr] for vr in vrs]
        except KeyError:
            return False
        self.__dict__.update(zip(names, values))
        return True

    def set_string(self, vrs, values):
        self._changed()
        return super().set_string(vrs, values)

    # -- lifecycle -----------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time or 0.0)

    def exit_initialization_mode(self):
        self.__dict__.pop("_preview_due", None)
        if not hasattr(self, "_t"):  # a host that skipped setupExperiment starts at 0
            self._t = 0.0
        try:
            self.setup()
            self._initialized = True
        except Exception as exc:  # never let it reach the C wrapper (fmi2Fatal)
            self._fail(f"initialisation rejected: {exc}")

    def terminate(self):
        if getattr(self, "_initialized", False):
            self._release_held()     # the last step: no step follows it
        self._initialized = False

    def do_step(self, current_time, step_size):
        try:
            return self._checked_step(current_time, step_size)
        except Exception as exc:  # last resort: an exception here would be fmi2Fatal
            self._fail(f"doStep at t = {current_time!r} failed: {type(exc).__name__}: {exc}")
            return False

    def _checked_step(self, current_time, step_size):
        if self.error:
            self._fail(f"refusing to step: {self.error}", keep=True)
            return False
        if not getattr(self, "_initialized", False):
            self.log(f"doStep rejected at t = {current_time!r}: before initialisation ended (or after terminate)",
                     self._error_status())
            return False
        t, h = float(current_time), float(step_size)
        if not (h > 0.0 and math.isfinite(h)):
            self.log(f"doStep rejected: step size {step_size!r} must be > 0 and finite "
                     f"(communication point {current_time!r}, current time {self._t!r})", self._error_status())
            return False
        # a fraction of the step, but never below a few ulps of the clock: a host computing
        # t0 + k h and this FMU's t + h may differ by rounding (an ulp is 1.8e-12 s at 1e4 s)
        tol = max(TIME_RTOL * h, 4.0 * math.ulp(max(abs(self._t), abs(t) if math.isfinite(t) else 0.0)))
        if not math.isclose(t, self._t, rel_tol=0.0, abs_tol=tol):
            self.log(f"doStep rejected: communication point {t!r} is not the current time {self._t!r}",
                     self._error_status())
            return False
        try:
            self._release_held()
            self.advance(self._t, h)
        except Exception as exc:
            self._fail(f"doStep at t = {t!r} failed: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}")
            return False
        self._t = t + h
        return True

    # -- parameters ----------------------------------------------------------------------
    def register_parameter(self, var):
        """Register ``var`` (a parameter whose attribute is already set) so that setting
        it once initialisation has ended is refused with a warning and leaves the value (and
        the running simulation) unchanged: everything is derived from the parameters when
        initialisation ends, so a later change could never take effect anyway.
        pythonfmu itself enforces no FMI state machine and would just store the value; the
        guard (fmus/guard) refuses such a call with fmi2Error before it gets here, so this
        serves the unguarded binaries (win64) and Python-level use.
        """
        name = var.name

        def setter(value):
            if getattr(self, "_initialized", False):
                self.log(f"parameter '{name}' is fixed: setting it to {value!r} after initialisation "
                         f"is ignored (it stays {getattr(self, name)!r})", Fmi2Status.warning)
            else:
                setattr(self, name, value)

        var.setter = setter
        self.register_variable(var)
        return var

    def _fail(self, message, keep=False):
        if not keep:
            self.error = message.splitlines()[0]
        self.log(message, self._error_status())

    @staticmethod
    def _error_status():
        return Fmi2Status.error
