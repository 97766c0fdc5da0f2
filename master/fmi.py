"""One FMU instance through fmpy's low-level FMI 2.0 API: variables by name, snapshots
(fmi2Get/Set/FreeFMUstate) freed with their last reference, the FMU's messages filed per
instance.  The co-simulation system (fmu_system.py) drives its FMUs only through this."""
from __future__ import annotations

import ctypes

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                        fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2Integer, fmi2Real, fmi2ValueReference)

from .fmu_parameters import CHOICES, choice_value

__all__ = ["Instance", "Snapshot", "StepRefused", "WARNING", "fmi_value"]

WARNING = 1   # fmi2Warning: the status of an FMU's warning message


class StepRefused(RuntimeError):
    """An FMU refused a doStep (its last message in the text)."""


class Snapshot:
    """An FMU state handle, freed when the last reference goes."""

    __slots__ = ("owner", "handle")

    def __init__(self, owner, handle):
        self.owner, self.handle = owner, handle

    def __del__(self):
        owner = self.owner
        if owner is not None and owner.alive:
            try:
                owner.fmu.freeFMUstate(self.handle)
            except Exception:   # noqa: BLE001 - a finaliser must not raise
                pass


class _Log:
    """The master's FMU logger: created once, never freed (the FMUs keep its pointer), files
    each message under its instance name; not fmpy's logger proxy, whose one process-wide
    callback loses other hosts' messages (docs/pitfalls.md).  The slaves send '%' as '%%'."""

    _instance = None

    def __init__(self):
        self.messages = {}
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        libc = ctypes.CDLL(None)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)

    def _log(self, component, instance, status, category, message):
        name = instance.decode(errors="replace") if instance else ""
        text = message.decode(errors="replace").replace("%%", "%") if message else ""
        self.messages.setdefault(name, []).append((status, text))

    @classmethod
    def get(cls):
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance


_NAMES = iter(range(1, 1 << 62))
_DOUBLE_P = ctypes.POINTER(fmi2Real)


def fmi_value(variable, value):
    """``value`` as an FMI setter takes it for ``variable`` (fmpy's ModelVariable): a choice
    by its item's name (any case) becomes its value, an Enumeration's as declared, an
    Integer's (an ``integer`` build, fmus/build.py --choices) by fmu_parameters.CHOICES;
    other values pass."""
    if variable.type == "Integer" and isinstance(value, str) and variable.name in CHOICES:
        return choice_value(variable.name, value)
    if variable.type == "Enumeration" and isinstance(value, str):
        items = {item.name.lower(): int(item.value) for item in variable.declaredType.items}
        if value.strip().lower() not in items:
            raise ValueError(f"{variable.name} = {value!r}: not an item of {variable.declaredType.name} "
                             f"({', '.join(item.name for item in variable.declaredType.items)})")
        return items[value.strip().lower()]
    return value


class Instance:
    """One FMU instance through fmpy's low-level API, variables addressed by name."""

    def __init__(self, path, unzipdir, name):
        md = read_model_description(path)
        self.variables = {v.name: v for v in md.modelVariables}
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.name = f"{name}#{next(_NAMES)}"        # unique: messages are filed by it
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self.name)
        log = _Log.get()
        self.messages = log.messages.setdefault(self.name, [])
        self.fmu.instantiate(callbacks=log.callbacks, loggingOn=True)
        self.alive, self.initialised = True, False
        self.current = None
        self._refs = {}        # names -> their value references as a C array (the hot paths)

    def set(self, values: dict):
        by_type = {}
        for name, value in values.items():
            by_type.setdefault(self.types[name], ([], []))
            by_type[self.types[name]][0].append(self.vr[name])
            by_type[self.types[name]][1].append(fmi_value(self.variables[name], value))
        for kind, (vrs, vals) in by_type.items():
            if kind == "Real":
                self.fmu.setReal(vrs, [float(v) for v in vals])
            elif kind in ("Integer", "Enumeration"):
                self.fmu.setInteger(vrs, [int(v) for v in vals])
            elif kind == "Boolean":
                self.fmu.setBoolean(vrs, [bool(v) for v in vals])
            else:
                self.fmu.setString(vrs, [str(v) for v in vals])

    def get(self, names) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def _c_refs(self, names: tuple):
        refs = self._refs.get(names)
        if refs is None:
            refs = self._refs[names] = (fmi2ValueReference * len(names))(*(self.vr[n] for n in names))
        return refs

    def set_reals(self, names: tuple, values) -> None:
        """Set Real variables ``names`` (a tuple, reused: its value references are looked up
        once) to ``values``, in one fmi2SetReal."""
        n = len(names)
        self.fmu.fmi2SetReal(self.fmu.component, self._c_refs(names), n, (fmi2Real * n)(*values))

    def set_integers(self, names: tuple, values) -> None:
        n = len(names)
        self.fmu.fmi2SetInteger(self.fmu.component, self._c_refs(names), n, (fmi2Integer * n)(*values))

    def get_reals(self, names: tuple) -> np.ndarray:
        """Real variables ``names`` (a tuple, reused) in one fmi2GetReal, into a new array."""
        out = np.empty(len(names))
        self.fmu.fmi2GetReal(self.fmu.component, self._c_refs(names), len(names), out.ctypes.data_as(_DOUBLE_P))
        return out

    def get_integer(self, name) -> int:
        return int(self.fmu.getInteger([self.vr[name]])[0])

    def count(self, prefix) -> int:
        """How many variables ``prefix1``, ``prefix2``, ... the FMU has (a group's slots)."""
        n = 0
        while f"{prefix}{n + 1}" in self.vr:
            n += 1
        return n

    def error(self) -> str:
        return self.fmu.getString([self.vr["error"]])[0].decode()

    def snapshot(self) -> Snapshot:
        snap = Snapshot(self, self.fmu.getFMUstate())
        self.current = snap
        return snap

    def restore(self, snap: Snapshot):
        """Roll back to ``snap`` unless the FMU is still exactly there."""
        if self.current is not snap:
            self.fmu.setFMUstate(snap.handle)
            self.current = snap

    def step(self, t, h):
        self.current = None   # no snapshot describes the FMU any more
        try:
            self.fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)
        except FMICallException as exc:
            raise StepRefused(f"{self.name.split('#')[0]} refused the step from t = {t:.9g} s "
                                f"(h = {h:.3g} s): {self.said(exc)}") from None

    def said(self, exc) -> str:
        """The FMU's last message about the call that failed with ``exc``."""
        return f"status {exc.status}: {self.messages[-1][1] if self.messages else 'no message'}"

    def close(self):
        if self.alive:
            self.alive = False
            self.current = None
            try:
                if self.initialised:      # FMI (and fmus/guard): terminate only once initialised
                    self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
                _Log.get().messages.pop(self.name, None)
