"""Scenario files: a crossing described in TOML, for ``vbi-cosim run SCENARIO.toml``.

``load_scenario(path)`` returns ``(Scenario, options)``: the crossing and the solver
options the Scenario does not carry (``solver``, ``scheme``, ``acceleration``,
``coupling_tol``).  Every value is checked; a bad one raises ParameterError naming its key
path (``bridge.spans[1]``, ``vehicles[2].M1``, ``roughness.class``; list indices from 0)
and the value.  Unknown keys are errors, so a misspelt key never goes unnoticed.

Schema (units SI; [..] optional unless marked required)::

    name = "three-span highway bridge"    # default: the file name without .toml
    g = 9.81                              # gravity (m/s2)

    [bridge]                              # required
    spans = [30.0, 40.0, 30.0]            # required: span lengths (m), a number or a list
    EI = 8e10                             # required: N m2, one value or one per span
    rhoA = 1.2e4                          # required: kg/m, one value or one per span
    ends = ["pinned", "pinned"]           # pinned | clamped | free: one for both ends or
                                          #   [left, right]; or keys left = .., right = ..
    modes = 20                            # modes kept (default 8)
    damping = 0.02                        # modal damping ratio (default 0)
    monitors = [15.0, 50.0]               # output points (m), default every mid-span

    [roughness]                           # default kind = "none"
    kind = "iso8608"                      # none | harmonic | paper | iso8608 | profile
    #   harmonic: depth (m, signed: < 0 dips), wavelength (m)
    #   paper:    r_d, r_l (eq. 74, docs/readings.md Roughness); span, EI default spans[0], EI[0],
    #             weight (N) defaults to the first vehicle's (M1+M2) g
    #   iso8608:  class (A..H), seed, n_min, n_max (cycles/m), n_waves, Gd0 (m3)
    #   profile:  path (CSV x, r; relative to this file), smoothing (m3, default GCV)

    [[vehicles]]                          # one table per vehicle, or [convoy] below
    M1 = 4000.0                           # physical: M1, M2 (kg), k (N/m), c (N s/m, default 0)
    M2 = 26000.0
    k = 4.1e6
    c = 6.5e4
    offset = 0.0                          # distance behind the front of the group (m)
    # or ratios: mass (kg) or kappa (= mass / bridge mass), kappa0 = M1/M2,
    #   omega_v (rad/s) or f_v (Hz) or Omega (= omega_1 / omega_v), zeta_v (default 0)
    # or a multi-axle vehicle (docs/vehicles.md), one of:
    #   preset = "half-car"                 # paper-quarter-car | half-car | three-axle-truck | ice3-car
    #   bodies = [{ mass = 16000.0, x = 3.3, inertia = 9.0e4 }]     # kg, m behind the front axle, kg m2
    #   axles = [{ mass = 700.0, x = 0.0, k = 4e5, c = 1e4, body = 0 }, ...]   # kg, m, N/m, N s/m
    #   connections = [{ upper = 0, lower = 1, x = 2.0, k = 7e5, c = 4e4 }]    # body on body
    #   M, C, K = [[..], ..]; axle_dofs = [2, 3]; axle_x = [0.0, 5.5]; translation, labels

    [convoy]                              # instead of [[vehicles]]: n identical vehicles
    n = 3
    spacing = 25.0                        # m between consecutive vehicles
    offset = 0.0                          # of the first vehicle (m)
    [convoy.vehicle]                      # the vehicle, keys as in [[vehicles]] (no offset)

    [speed]                               # required: one of v0 (m/s), v0_kmh (km/h),
    v0_kmh = 90.0                         #   alpha (= v0 pi / (omega_1 l), l the longest span)
    a = 0.0                               # constant acceleration (m/s2)

    [contact]
    model = "rigid"                       # rigid (the paper) | compliant (needs a tyre)
    tyre = { law = "linear", stiffness = 2e7, damping = 0.0, exponent = 1.5 }

    [solver]
    solver = "cosim"                      # cosim (the FMUs, default) | monolithic
    steps = 200                           # time steps over the crossing, or macro_step (s)
    integrator = "wilson"                 # wilson | newmark
    theta = 1.4
    recontact = "impact"                  # ignore | no-impact | impact | plastic, or one each
    scheme = "implicit"                   # implicit | gauss-seidel | jacobi (cosim)
    acceleration = "newton"               # newton (the FMUs' interface matrices) | iqn-ils | aitken (cosim, implicit)
    coupling_tol = 1e-10
    vehicle_fmus = "fleet"                # fleet (one FMU for equal vehicles) | each (one per vehicle) (cosim)
    free_time = 0.0                       # free vibration after the last exit (s)

    [impact]                              # master.impact.ImpactSettings fields
    eps1 = 0.05                           # eps1..eps6, zeta1..zeta4, beta, shape, dt_max,
                                          # dt_min, substeps, maxiter

omega_1 is the bridge's fundamental circular frequency (the closed form
pi^2 sqrt(EI / rhoA l^4) for one pinned-pinned span, as ``paper_scenario``; otherwise the
dynamic stiffness method), so ``examples/paper_*.toml`` build exactly the presets.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from master.coupling import ACCELERATIONS, DEFAULT_ACCELERATION
from master.fmu_system import DEFAULT_VEHICLE_FMUS, SCHEMES, VEHICLE_FMUS, solve_cosim
from master.impact import ImpactSettings
from master.scenario import (CONTACT_MODELS, RECONTACT, Scenario, fundamental_frequency, speed_from_alpha,
                             steps_for_macro_step)
from master.solver import SOLVERS, solve
from vbi_kernels.bridge.beam import END_CONDITIONS, Beam
from vbi_kernels.bridge.roughness import ROUGHNESS_KINDS, make_roughness
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear import Axle, Body, Connection, LinearVehicle
from vbi_kernels.vehicle.model import GRAVITY, Vehicle
from vbi_kernels.vehicle.presets import PRESETS as VEHICLE_PRESETS
from vbi_kernels.vehicle.tyre import TYRE_LAWS, Tyre

if sys.version_info >= (3, 11):
    import tomllib
else:   # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["load_scenario", "loads_scenario", "SOLVER_DEFAULTS", "SOLVERS", "solve_scenario"]

INTEGRATORS = ("wilson", "newmark")
#: Solver options that are not part of a Scenario, with their defaults.
SOLVER_DEFAULTS = dict(solver="cosim", scheme="implicit", acceleration=DEFAULT_ACCELERATION, coupling_tol=1e-10,
                       vehicle_fmus=DEFAULT_VEHICLE_FMUS)

_TOP = ("name", "g", "bridge", "roughness", "vehicles", "convoy", "speed", "contact", "solver", "impact")
_BRIDGE = ("spans", "EI", "rhoA", "ends", "left", "right", "modes", "damping", "monitors")
_PHYSICAL = ("M1", "M2", "k", "c")
_RATIOS = ("mass", "kappa", "kappa0", "omega_v", "f_v", "Omega", "zeta_v")
#: a multi-axle vehicle: a preset, or bodies and axles, or its matrices (vbi_kernels.vehicle.linear)
_PRESET = ("preset",)
_ASSEMBLED = ("bodies", "axles", "connections")
_MATRICES = ("M", "C", "K", "axle_dofs", "axle_x", "translation", "labels")
_LINEAR = _PRESET + _ASSEMBLED + _MATRICES
_BODY = ("mass", "x", "inertia")
_AXLE = ("mass", "x", "k", "c", "body")
_CONNECTION = ("upper", "lower", "x", "k", "c")
#: [roughness] keys besides 'kind', per kind (declared in vbi_kernels.bridge.roughness)
_ROUGHNESS = {name: tuple(p.key for p in kind.parameters if p.key) for name, kind in ROUGHNESS_KINDS.items()}
_SPEED = ("v0", "v0_kmh", "alpha", "a")
_CONTACT = ("model", "tyre")
_TYRE = ("law", "stiffness", "damping", "exponent")
_SOLVER = ("solver", "steps", "macro_step", "integrator", "theta", "recontact", "scheme", "acceleration",
           "coupling_tol", "vehicle_fmus", "free_time")
_IMPACT = tuple(ImpactSettings.__dataclass_fields__)
_MISSING = object()
MAX_VEHICLES = 1000


def _toml_type(value) -> str:
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean", int: "an integer",
            float: "a number"}.get(type(value), type(value).__name__)


class _Table:
    """One TOML table with its key path; typed getters raise ParameterError on the path."""

    def __init__(self, data, path: str, allowed):
        if not isinstance(data, dict):
            raise ParameterError(path, data, f"must be a table, got {_toml_type(data)}")
        self.data, self.path = data, path
        for key, value in data.items():
            if key not in allowed:
                raise ParameterError(self.key(key), value,
                                     f"unknown key; expected one of {', '.join(allowed)}")

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name, default=_MISSING):
        if name in self.data:
            return self.data[name]
        if default is _MISSING:
            raise ParameterError(self.key(name), None, "required key is missing")
        return default

    def number(self, name, default=_MISSING, *, low=None, strict=False, path=None):
        """A number (int or float, finite; >= low, or > low if strict); ``default`` if absent."""
        value = self.raw(name, default)
        if name not in self.data:
            return value
        return _number(path or self.key(name), value, low=low, strict=strict)

    def integer(self, name, default=_MISSING, *, low=1):
        value = self.raw(name, default)
        if name not in self.data:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(self.key(name), value, f"must be a whole number, got {_toml_type(value)}")
        if low is not None and value < low:
            raise ParameterError(self.key(name), value, f"must be >= {low}")
        return value

    def string(self, name, default=_MISSING, choices=None):
        value = self.raw(name, default)
        if name not in self.data:
            return value
        return _choice(self.key(name), value, choices)

    def numbers(self, name, default=_MISSING, *, low=None, strict=False):
        """A number or an array of numbers, as a list."""
        value = self.raw(name, default)
        if name not in self.data:
            return value
        if isinstance(value, list):
            if not value:
                raise ParameterError(self.key(name), value, "must not be empty")
            return [_number(f"{self.key(name)}[{i}]", v, low=low, strict=strict) for i, v in enumerate(value)]
        return [_number(self.key(name), value, low=low, strict=strict)]

    def table(self, name, allowed, required=False):
        if name not in self.data:
            if required:
                raise ParameterError(self.key(name), None, "required table is missing")
            return None
        return _Table(self.data[name], self.key(name), allowed)


def _number(path, value, *, low=None, strict=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(path, value, f"must be a number, got {_toml_type(value)}")
    try:
        value = float(value)
    except OverflowError:   # a TOML integer beyond the float range
        raise ParameterError(path, value, "must be finite (beyond the float range)") from None
    if not math.isfinite(value):
        raise ParameterError(path, value, "must be finite")
    if low is not None and (value <= low if strict else value < low):
        raise ParameterError(path, value, f"must be {'>' if strict else '>='} {low:g}")
    return value


def _choice(path, value, choices):
    if not isinstance(value, str):
        raise ParameterError(path, value, f"must be a string, got {_toml_type(value)}")
    if choices is not None and value not in choices:
        raise ParameterError(path, value, f"must be one of {', '.join(choices)}")
    return value


def _renamed(path_of, fn, *args, **kw):
    """Call a constructor; re-raise its ParameterError under the file's key path."""
    try:
        return fn(*args, **kw)
    except ParameterError as exc:
        raise ParameterError(path_of(exc.field), exc.value, exc.reason) from None


# -- sections ------------------------------------------------------------------------------
def _beam(t: _Table):
    spans = t.numbers("spans", low=0.0, strict=True)
    n_s = len(spans)
    per_span = {}
    for name in ("EI", "rhoA"):
        values = t.numbers(name, low=0.0, strict=True)
        if len(values) not in (1, n_s):
            raise ParameterError(t.key(name), t.raw(name), f"give one value or one per span ({n_s}), got {len(values)}")
        per_span[name] = tuple(values * n_s if len(values) == 1 else values)
    if t.has("ends") and (t.has("left") or t.has("right")):
        raise ParameterError(t.key("ends"), t.raw("ends"), "give ends or left/right, not both")
    if t.has("ends"):
        ends = t.raw("ends")
        if isinstance(ends, str):
            ends = [ends]
        if not isinstance(ends, list) or len(ends) not in (1, 2):
            raise ParameterError(t.key("ends"), t.raw("ends"), "must be one end condition or [left, right]")
        ends = [_choice(f"{t.key('ends')}[{i}]", e, END_CONDITIONS) for i, e in enumerate(ends)]
        left, right = (ends * 2)[:2]
    else:
        left = t.string("left", "pinned", END_CONDITIONS)
        right = t.string("right", "pinned", END_CONDITIONS)
    beam = _renamed(lambda f: t.key("ends" if f in ("left", "right") else f), Beam,
                    tuple(spans), per_span["EI"], per_span["rhoA"], left, right)
    monitors = None
    if t.has("monitors"):
        monitors = t.numbers("monitors")
        for i, m in enumerate(monitors):
            if not 0.0 <= m <= beam.length:
                raise ParameterError(f"{t.key('monitors')}[{i}]", m, f"must lie on the bridge, 0 .. {beam.length:g} m")
        monitors = tuple(monitors)
    return beam, t.integer("modes", 8), t.number("damping", 0.0, low=0.0), monitors


def _fundamental(beam) -> float:
    """omega_1 (rad/s), ParameterError under the file's key path."""
    return _renamed(lambda f: f"bridge.{f}", fundamental_frequency, beam)


def _vehicle(t: _Table, offset, beam, omega_1):
    """A Vehicle and its nominal mass (kg), from physical values or ratios; or a
    LinearVehicle and its mass, from a preset, bodies and axles, or matrices."""
    linear = [k for k in _LINEAR if t.has(k)]
    if linear:
        other = [k for k in _PHYSICAL + _RATIOS if t.has(k)]
        if other:
            raise ParameterError(t.key(other[0]), t.raw(other[0]), f"mixes the 2-DOF vehicle's keys with "
                                 f"{', '.join(linear)}: give one kind of vehicle")
        vehicle = _linear_vehicle(t, offset)
        return vehicle, vehicle.mass
    physical = [k for k in _PHYSICAL if t.has(k)]
    ratios = [k for k in _RATIOS if t.has(k)]
    if physical and ratios:
        raise ParameterError(t.key(ratios[0]), t.raw(ratios[0]),
                             f"mixes physical keys ({', '.join(physical)}) with ratio keys; give M1, M2, k, c "
                             "or mass|kappa, kappa0, omega_v|f_v|Omega, zeta_v")
    if not physical and not ratios:
        raise ParameterError(t.key("M1"), None, "required key is missing: give M1, M2, k (and c), or "
                             "mass|kappa, kappa0, omega_v|f_v|Omega (and zeta_v)")
    if physical:
        M1, M2 = t.number("M1", low=0.0, strict=True), t.number("M2", low=0.0, strict=True)
        k, c = t.number("k", low=0.0, strict=True), t.number("c", 0.0, low=0.0)
        return Vehicle(M1, M2, k, c, offset), M1 + M2

    def one_of(names):
        given = [n for n in names if t.has(n)]
        if len(given) != 1:
            raise ParameterError(t.key(given[1] if given else names[0]), t.raw(given[1]) if given else None,
                                 f"give exactly one of {', '.join(names)}")
        return given[0]

    if one_of(("mass", "kappa")) == "mass":
        mass = t.number("mass", low=0.0, strict=True)
    else:
        mass = t.number("kappa", low=0.0, strict=True) * sum(r * l for r, l in zip(beam.rhoA, beam.spans))
    kappa0 = t.number("kappa0", low=0.0, strict=True)
    which = one_of(("omega_v", "f_v", "Omega"))
    value = t.number(which, low=0.0, strict=True)
    if which == "omega_v":
        omega_v = value
    elif which == "f_v":
        omega_v = 2.0 * math.pi * value
    else:
        omega_v = omega_1 / value
    zeta_v = t.number("zeta_v", 0.0, low=0.0)
    return Vehicle.from_ratios(mass, kappa0, omega_v, zeta_v, offset), mass


def _linear_vehicle(t: _Table, offset) -> LinearVehicle:
    """A LinearVehicle from exactly one of: ``preset``; ``bodies`` and ``axles`` (and
    ``connections``), arrays of tables; the matrices ``M``, ``C``, ``K`` with ``axle_dofs``
    and ``axle_x`` (and ``translation``, ``labels``)."""
    kinds = [keys for keys in (_PRESET, _ASSEMBLED, _MATRICES) if any(t.has(k) for k in keys)]
    if len(kinds) > 1:
        first, second = (next(k for k in keys if t.has(k)) for keys in kinds[:2])
        raise ParameterError(t.key(second), t.raw(second), f"give a preset, or bodies and axles, or the "
                             f"matrices, not {first} and {second} together")
    kind = kinds[0]
    if kind is _PRESET:
        name = t.string("preset", choices=tuple(VEHICLE_PRESETS))
        return VEHICLE_PRESETS[name](offset=offset)
    if kind is _ASSEMBLED:
        def tables(name, allowed, required=True):
            items = t.raw(name, None if not required else _MISSING)
            if items is None:
                return []
            if not isinstance(items, list) or not items:
                raise ParameterError(t.key(name), items, "must be an array of tables, at least one")
            return [_Table(item, f"{t.key(name)}[{i}]", allowed) for i, item in enumerate(items)]

        bodies = [_renamed(lambda f, b=b: b.key(f.removeprefix("body_")), Body, b.number("mass"), b.number("x", 0.0),
                           b.number("inertia", None)) for b in tables("bodies", _BODY)]
        axles = [_renamed(lambda f, a=a: a.key(f.removeprefix("axle_")), Axle, a.number("mass"), a.number("x"),
                          a.number("k"), a.number("c", 0.0), a.integer("body", 0, low=0))
                 for a in tables("axles", _AXLE)]
        connections = [_renamed(lambda f, c=c: c.key(f.removeprefix("connection_")), Connection,
                                c.integer("upper", low=0), c.integer("lower", low=0), c.number("x"),
                                c.number("k"), c.number("c", 0.0)) for c in tables("connections", _CONNECTION, False)]
        return _renamed(lambda f: t.key(f.replace("axle_", "axles.").replace("connection_", "connections.")),
                        LinearVehicle.assemble, bodies, axles, connections, offset)
    for name in ("M", "C", "K", "axle_dofs", "axle_x"):
        t.raw(name)                                  # required: a clear error if missing
    return _renamed(t.key, LinearVehicle, t.raw("M"), t.raw("C"), t.raw("K"), t.raw("axle_dofs"), t.raw("axle_x"),
                    t.raw("translation", None), offset, t.raw("labels", None))


def _vehicles(doc: _Table, beam, omega_1):
    if doc.has("vehicles") == doc.has("convoy"):
        raise ParameterError("vehicles", None, "give the vehicles as [[vehicles]] tables or one [convoy] table"
                             + (", not both" if doc.has("vehicles") else ""))
    allowed = _PHYSICAL + _RATIOS + _LINEAR
    if doc.has("vehicles"):
        items = doc.raw("vehicles")
        if not isinstance(items, list) or not items:
            raise ParameterError("vehicles", items, "must be an array of tables ([[vehicles]]), at least one")
        out = []
        for i, item in enumerate(items):
            t = _Table(item, f"vehicles[{i}]", allowed + ("offset",))
            out.append(_vehicle(t, t.number("offset", 0.0, low=0.0), beam, omega_1))
        return out
    convoy = doc.table("convoy", ("n", "spacing", "offset", "vehicle"))
    n = convoy.integer("n")
    if n > MAX_VEHICLES:
        raise ParameterError(convoy.key("n"), n, f"must be at most {MAX_VEHICLES}")
    spacing = convoy.number("spacing", low=0.0, strict=n > 1)
    first = convoy.number("offset", 0.0, low=0.0)
    t = convoy.table("vehicle", allowed, required=True)
    return [_vehicle(t, first + s * spacing, beam, omega_1) for s in range(n)]


def _roughness(t: _Table | None, beam, weight, base: Path):
    """The roughness of a [roughness] table: its keys are the kind's declared parameters
    (vbi_kernels.bridge.roughness.ROUGHNESS_KINDS), type-checked here, their ranges by the
    kernel (its errors renamed to the keys)."""
    if t is None:
        return make_roughness("none")
    kind = t.string("kind")
    if kind not in _ROUGHNESS:
        raise ParameterError(t.key("kind"), kind, f"must be one of {', '.join(_ROUGHNESS)}")
    t = _Table(t.data, t.path, ("kind",) + _ROUGHNESS[kind])   # kind-specific keys only
    spec = ROUGHNESS_KINDS[kind]
    # the paper's form: span and EI of the first span, the first vehicle's weight, unless given
    implied = dict(span=beam.spans[0], EI=beam.EI[0], weight=weight) if kind == "paper" else {}
    params = {}
    for p in spec.parameters:
        if p.key is None:
            continue
        if t.has(p.key):
            params[p.name] = _rough_path(t, p.key, base) if p.type is Path else _READ[p.type](t, p.key)
        elif p.name in implied:
            params[p.name] = implied[p.name]
        elif p.required or p.needs:
            t.raw(p.key)              # raises: required key is missing

    def key_of(field):
        declared = spec.parameter(field)
        return t.key(declared.key if declared is not None and declared.key else field.removeprefix("roughness."))

    return _renamed(key_of, make_roughness, kind, **params)


_READ = {float: lambda t, key: t.number(key), int: lambda t, key: t.integer(key, low=None),
         str: lambda t, key: t.string(key)}


def _rough_path(t: _Table, key, base: Path) -> str:
    """A file named relative to the scenario file, as an absolute path; it must exist."""
    raw = t.string(key)
    try:
        path = (base / raw).resolve()
        found = path.is_file()
    except (OSError, ValueError):   # e.g. an embedded NUL
        path, found = base / raw, False
    if not found:
        raise ParameterError(t.key(key), raw, f"no such file: {path}")
    return str(path)


def _speed(t: _Table, beam):
    given = [k for k in ("v0", "v0_kmh", "alpha") if t.has(k)]
    if len(given) != 1:
        raise ParameterError(t.key(given[1] if given else "v0"), t.raw(given[1]) if given else None,
                             "give exactly one of v0 (m/s), v0_kmh (km/h), alpha")
    value = t.number(given[0], low=0.0, strict=True)
    if given[0] == "v0":
        v0 = value
    elif given[0] == "v0_kmh":
        v0 = value / 3.6
    else:
        v0 = _renamed(lambda f: t.key(given[0]), speed_from_alpha, value, beam)
    law = _renamed(lambda f: t.key(given[0] if f == "v0" else f), SpeedLaw, v0, t.number("a", 0.0))
    return law, (value if given[0] == "alpha" else None)


def _contact(t: _Table | None):
    if t is None:
        return "rigid", None
    model = t.string("model", "rigid", CONTACT_MODELS)
    tyre = t.table("tyre", _TYRE)
    if model == "rigid":
        if tyre is not None:
            raise ParameterError(t.key("tyre"), t.raw("tyre"), "a tyre needs model = 'compliant'")
        return model, None
    if tyre is None:
        raise ParameterError(t.key("tyre"), None, "required key is missing: compliant contact needs a tyre")
    return model, Tyre(tyre.string("law", "linear", TYRE_LAWS), tyre.number("stiffness", low=0.0, strict=True),
                       tyre.number("damping", 0.0, low=0.0), tyre.number("exponent", 1.5, low=1.0))


def _solver(t: _Table | None, n_vehicles):
    options, scenario_kw, macro_step = dict(SOLVER_DEFAULTS), {}, None
    if t is None:
        return options, scenario_kw, macro_step
    for name, choices in (("solver", SOLVERS), ("scheme", SCHEMES), ("acceleration", tuple(ACCELERATIONS)),
                          ("vehicle_fmus", VEHICLE_FMUS)):
        options[name] = t.string(name, options[name], choices)
    options["coupling_tol"] = t.number("coupling_tol", options["coupling_tol"], low=0.0, strict=True)
    if t.has("steps") and t.has("macro_step"):
        raise ParameterError(t.key("macro_step"), t.raw("macro_step"), "give steps or macro_step, not both")
    if t.has("steps"):
        scenario_kw["steps"] = t.integer("steps")
    macro_step = t.number("macro_step", None, low=0.0, strict=True)
    if t.has("integrator"):
        scenario_kw["integrator"] = t.string("integrator", choices=INTEGRATORS)
    if t.has("theta"):
        scenario_kw["theta"] = t.number("theta", low=0.0, strict=True)
    if t.has("free_time"):
        scenario_kw["free_time"] = t.number("free_time", low=0.0)
    if t.has("recontact"):
        value = t.raw("recontact")
        if isinstance(value, list):
            if len(value) not in (1, n_vehicles):
                raise ParameterError(t.key("recontact"), value,
                                     f"give one treatment or one per vehicle ({n_vehicles}), got {len(value)}")
            value = tuple(_choice(f"{t.key('recontact')}[{i}]", v, RECONTACT) for i, v in enumerate(value))
            value = value[0] if len(value) == 1 else value
        else:
            value = _choice(t.key("recontact"), value, RECONTACT)
        scenario_kw["recontact"] = value
    return options, scenario_kw, macro_step


def _impact(t: _Table | None):
    if t is None:
        return ImpactSettings()
    return _renamed(lambda f: f if f.startswith("impact.") else f"impact.{f}", ImpactSettings, **t.data)


# -- entry points ----------------------------------------------------------------------------
def loads_scenario(text: str, *, base_dir=".", source="<string>"):
    """Parse scenario TOML text; profile paths are relative to ``base_dir``.  See load_scenario."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("scenario", source, f"not valid TOML: {exc}") from None
    return _build(data, Path(base_dir), source)


def load_scenario(path):
    """Read a scenario file; returns ``(Scenario, options)``.

    ``options`` holds the solver settings a Scenario does not carry: ``solver`` ('cosim' or
    'monolithic'), ``scheme``, ``acceleration``, ``coupling_tol``, ``vehicle_fmus`` (defaults SOLVER_DEFAULTS).
    Raises ParameterError naming the key path and the value for any bad, missing or
    unknown key, and ParameterError('scenario', path, ...) for an unreadable file or bad
    TOML syntax (with its line and column).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError("scenario", str(path), f"cannot read the file: {exc.strerror or exc}") from None
    return loads_scenario(text, base_dir=path.resolve().parent, source=str(path))


def _build(data: dict, base: Path, source: str):
    doc = _Table(data, "", _TOP)
    name = doc.string("name", Path(source).stem if source != "<string>" else "custom")
    g = doc.number("g", GRAVITY, low=0.0, strict=True)
    beam, n_modes, damping, monitors = _beam(doc.table("bridge", _BRIDGE, required=True))
    omega_1 = _fundamental(beam)
    vehicles = _vehicles(doc, beam, omega_1)
    roughness = _roughness(doc.table("roughness", ("kind",) + tuple(dict.fromkeys(sum(_ROUGHNESS.values(), ())))),
                           beam, vehicles[0][1] * g, base)
    speed, alpha = _speed(doc.table("speed", _SPEED, required=True), beam)
    contact, tyre = _contact(doc.table("contact", _CONTACT))
    options, solver_kw, macro_step = _solver(doc.table("solver", _SOLVER), len(vehicles))
    impact = _impact(doc.table("impact", _IMPACT))
    meta = {"source": source}
    if alpha is not None:
        meta["alpha"] = alpha
    scenario = _renamed(_scenario_key, Scenario, beam, tuple(v for v, _ in vehicles), speed, roughness,
                        n_modes=n_modes, damping=damping, g=g, monitors=monitors, contact=contact, tyre=tyre,
                        impact=impact, name=name, meta=meta, **solver_kw)
    if macro_step is not None:
        scenario = scenario.with_(steps=steps_for_macro_step(scenario.crossing_time, macro_step, "solver.macro_step"))
    return scenario, options


def _scenario_key(field):
    """Scenario's own field names as the file's key paths."""
    return {"n_modes": "bridge.modes", "damping": "bridge.damping", "steps": "solver.steps",
            "theta": "solver.theta", "integrator": "solver.integrator", "recontact": "solver.recontact",
            "free_time": "solver.free_time", "a": "speed.a", "profile": "roughness.path",
            "tyre": "contact.tyre"}.get(field, field)


def solve_scenario(scenario, options, **kw):
    """Simulate with the solver the options name (master.fmu_system.solve_cosim or master.solver.solve)."""
    if options.get("solver", "cosim") == "cosim":
        return solve_cosim(scenario, scheme=options.get("scheme", "implicit"),
                           acceleration=options.get("acceleration", DEFAULT_ACCELERATION),
                           tol=options.get("coupling_tol", 1e-10),
                           vehicle_fmus=options.get("vehicle_fmus", DEFAULT_VEHICLE_FMUS), **kw)
    return solve(scenario, **kw)
