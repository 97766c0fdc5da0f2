"""A scenario's bridge and vehicle FMUs as an SSP 1.0 package (``.ssp``) for other FMI masters.

The package holds the FMUs (the bridge; VbiVehicle for the paper's 2-DOF vehicles, else a
VbiLinearVehicle per number of axles and DOFs; one component per vehicle), the connections
of docs/interface.md and the parameter values of the same physics as our master's
(``fmu_parameters``), with the FMI standard's input timing: any fixed-step master (libcosim,
ecos, fmpy's SSP reader) runs it.  Such a master exchanges once per step, so only compliant
contact is meaningful (rigid contact needs the iterating master with the event logic), and
the result carries the first-order coupling error of docs/other-tools.md.

Values are given twice, in the forms hosts read: every component binds a parameter set
``initialValues`` (ecos: ``--parameterSet initialValues``), and ``resources/initialValues.ssv``
holds the same values named ``<component>.<variable>`` (fmpy: ``simulate_ssp(...,
parameter_set=read_ssv(path, resource="resources/initialValues.ssv"))``).  Enumerations are
written as Integer values, and the FMUs are built with their choices as Integers (``--choices
integer``): libcosim 0.0.6 and ecos 0.7.2 ignore Enumeration variables, fmpy's reader sets both
with setInteger.  The file is valid against the SSP 1.0 schemas (those fmpy ships).
"""
from __future__ import annotations

import math
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmpy import read_model_description

from fmus.build import build, ensure_fmus, ensure_vehicle_fmu
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.tyre import Tyre

from .fmi import fmi_value
from .fmu_parameters import bridge_parameters, bridge_slots, linear_vehicle_parameters, vehicle_parameters
from .scenario import preset

__all__ = ["connections", "component_values", "write_ssp", "package", "paper_ssp_scenario", "start_time",
           "tyre_step", "PAPER_TYRE_DEFLECTION", "PARAMETER_SET", "RECORDED_BRIDGE", "RECORDED_VEHICLE",
           "MAX_TYRE_STEP", "PAPER_CASES", "write_paper_ssps"]

PARAMETER_SET = "initialValues"
#: outputs offered as (unconnected) connectors, for a host to record: per monitor, per vehicle
RECORDED_BRIDGE = ("w", "M")
RECORDED_VEHICLE = ("y1", "y2")
#: the paper's cases for plain masters: a linear tyre compressed this much (m) under the axle
#: load, k_t = (M1 + M2) g / 0.5 mm: omega_t = sqrt(k_t / M1) = 313 rad/s on the paper's
#: vehicle, so omega_t h = 0.28 at 200 steps a crossing (docs/other-tools.md: <= 0.3)
PAPER_TYRE_DEFLECTION = 0.5e-3
_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
       "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
       "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
_XMLNS = " ".join(f'xmlns:{k}="{v}"' for k, v in _NS.items())


#: the SSPs ``build_fmus.py --ssp`` writes: (preset, steps a crossing); the rough deck separates,
#: where a plain master's error is first order only from ~1600 steps (docs/other-tools.md)
PAPER_CASES = (("paper-smooth", 200), ("paper-rough", 3200))


def paper_ssp_scenario(name: str, alpha: float = 0.5, steps: int = 200):
    """The preset ``name`` (paper-smooth, paper-rough) with compliant contact on the linear
    tyre of PAPER_TYRE_DEFLECTION: the paper's case as a plain master can run it."""
    sc = preset(name, alpha=alpha, steps=steps)
    v = sc.vehicles[0]
    return sc.with_(contact="compliant", tyre=Tyre("linear", (v.M1 + v.M2) * sc.g / PAPER_TYRE_DEFLECTION))


#: the largest omega_t h at which a plain master resolves the wheel on its tyre (docs/other-tools.md)
MAX_TYRE_STEP = 0.3


def tyre_step(scenario) -> float:
    """omega_t h of the stiffest axle on its tyre: omega_t = sqrt(k / m_a), m_a the axle's
    unsprung mass (the 2-DOF vehicle's M1), k the tyre's stiffness at its static deflection
    under the axle's static load W_a (Hertz: n W_a / delta_s), h the scenario's step."""
    tyre, h, worst = scenario.tyre, scenario.crossing_time / scenario.steps, 0.0
    fleet = scenario.linear_fleet()
    for weight, mass in zip(fleet.weight(scenario.g), fleet.axle_masses()):
        k = tyre.stiffness if tyre.law == "linear" else tyre.exponent * weight / tyre.static_deflection(weight)
        worst = max(worst, math.sqrt(k / mass) * h)
    return worst


def write_paper_ssps(out, fmu_dir=None) -> list:
    """The paper's cases (PAPER_CASES, alpha = 0.5) as ``<preset>.ssp`` in ``out``; their paths."""
    return [write_ssp(Path(out) / f"{name}.ssp", paper_ssp_scenario(name, 0.5, steps), fmu_dir=fmu_dir)
            for name, steps in PAPER_CASES]


def connections(n, axles=None) -> list:
    """(from component, output, to component, input) for vehicles ``vehicle1`` .. ``vehicleN``
    on a bridge (docs/interface.md): each axle's contact force and kinematics to the bridge's
    axle slot, the deck surface under it back.  ``axles``: each vehicle's number of axles
    (VbiLinearVehicle, its variables ``_a``, the slots every vehicle's axles in turn); None:
    2-DOF vehicles (VbiVehicle), one slot each."""
    links, i = [], 0
    for j, count in enumerate([None] * n if axles is None else axles, start=1):
        v = f"vehicle{j}"
        for a in range(1, (count or 1) + 1):
            i += 1
            own = "" if count is None else f"_{a}"
            links += [(v, f"p_c{own}", "bridge", f"F_{i}"), (v, f"x{own}", "bridge", f"x_{i}"),
                      (v, "v", "bridge", f"v_{i}"), (v, "a", "bridge", f"a_{i}"), ("bridge", f"u_{i}", v, f"u{own}"),
                      ("bridge", f"ud_{i}", v, f"ud{own}"), ("bridge", f"udd_{i}", v, f"udd{own}")]
    return links


def component_values(scenario) -> dict:
    """{component: {variable: value}}: the parameters (standard input timing), and the
    bridge's inputs at the start, consistent with the vehicles' initial outputs (each axle's
    position, speed and acceleration, its static load as the force)."""
    if scenario.contact != "compliant":
        raise ParameterError("contact", scenario.contact, "an SSP is for masters that exchange once a step, "
                             "which cannot run rigid contact (separation and impact need the iterating master: "
                             "vbi-cosim run); give the scenario a tyre (contact = compliant)")
    t0 = start_time(scenario)
    speed, fleet = scenario.speed, scenario.linear_fleet()
    x, weight = speed.position(t0, fleet.offset), fleet.weight(scenario.g)
    bridge = bridge_parameters(scenario, timing="start")
    for i in range(fleet.n_axles):
        bridge.update({f"x_{i + 1}": float(x[i]), f"v_{i + 1}": float(speed.speed(t0)),
                       f"a_{i + 1}": float(speed.acceleration(t0)), f"F_{i + 1}": float(weight[i])})
    values = {"bridge": bridge}
    for j, vehicle in enumerate(scenario.vehicles):
        values[f"vehicle{j + 1}"] = (vehicle_parameters(scenario, vehicle, timing="start") if scenario.two_dof else
                                     linear_vehicle_parameters(scenario, fleet.vehicles[j], timing="start"))
    return values


def start_time(scenario) -> float:
    """When the first axle reaches the deck (s)."""
    return min(scenario.speed.time_at(0.0, o) for o in scenario.linear_fleet().offset)


def _profile(scenario):
    """The file of a measured roughness profile, else None."""
    describe = getattr(scenario.roughness, "describe", None)
    d = describe() if describe else {}
    return d.get("path") if d.get("kind") == "profile" else None


def _fmus(scenario, fmu_dir, profile, scratch):
    """The bridge FMU and each vehicle's FMU for the scenario, their choices as Integers
    (libcosim and ecos ignore Enumerations): VbiVehicle for 2-DOF vehicles, else a
    VbiLinearVehicle per number of axles and DOFs.  A measured ``profile`` is shipped in
    the bridge FMU's resources (rough_profile then names its file), built in ``fmu_dir``
    or else ``scratch``.  Returns (bridge, [vehicle FMU of each vehicle])."""
    fleet, slots = scenario.linear_fleet(), bridge_slots(scenario)
    lean = dict(modal=scenario.n_modes, points=0, choices="integer", **slots)   # the outputs a host records
    if profile is None:
        fmus = ensure_fmus(fleet.n_axles, fmu_dir, **lean)
    else:
        fmus = build(Path(fmu_dir or scratch), axles=fleet.n_axles, resources=[profile], **lean)
    if scenario.two_dof:
        return fmus["VbiBridge"], [fmus["VbiVehicle"]] * fleet.n
    shapes = {(v.n_axles, v.n_dofs) for v in fleet.vehicles}
    built = {shape: ensure_vehicle_fmu(*shape, fmu_dir, choices="integer") for shape in shapes}
    return fmus["VbiBridge"], [built[(v.n_axles, v.n_dofs)] for v in fleet.vehicles]


def write_ssp(path, scenario, *, fmu_dir=None) -> Path:
    """Write ``scenario`` (compliant contact) as the SSP ``path``; returns it.  ``fmu_dir``:
    where its FMUs are built (default: the checkout's build folder; a scenario's own profile
    FMU: a temporary one, removed once packed)."""
    values = component_values(scenario)
    profile = _profile(scenario)
    with tempfile.TemporaryDirectory(prefix="vbi-ssp-fmus-") as scratch:
        bridge, vehicles = _fmus(scenario, fmu_dir, profile, scratch)
        if profile is not None:
            values["bridge"]["rough_profile"] = Path(profile).name
        components = {name: (bridge if name == "bridge" else vehicles[int(name[len("vehicle"):]) - 1], vals)
                      for name, vals in values.items()}
        return _pack_scenario(path, scenario, values, components)


def _pack_scenario(path, scenario, values, components) -> Path:
    """``package`` for a scenario: its connections, recorded outputs and crossing."""
    n_monitors = len(scenario.beam.spans) + values["bridge"]["n_monitor_positions"]
    fleet = scenario.linear_fleet()
    axles = None if scenario.two_dof else [v.n_axles for v in fleet.vehicles]
    own = {f"vehicle{j + 1}": list(RECORDED_VEHICLE) if axles is None else [f"q_{i}" for i in range(1, v.n_dofs + 1)]
           for j, v in enumerate(fleet.vehicles)}
    recorded = {name: ([f"{q}_{k}" for k in range(1, n_monitors + 1) for q in RECORDED_BRIDGE] if name == "bridge"
                       else own[name]) for name in values}
    t0 = start_time(scenario)
    h = scenario.crossing_time / scenario.steps
    text = (f"vbi-cosim: {len(scenario.vehicles)} vehicle(s) crossing a {len(scenario.beam.spans)}-span bridge, "
            f"compliant contact; the scenario's step: {h:.6g} s")
    return package(path, components, connections(len(scenario.vehicles), axles), recorded,
                   (t0, t0 + scenario.crossing_time), name=getattr(scenario, "name", None) or "vbi", description=text)


def package(path, components: dict, links=(), recorded=None, experiment=None, *, name="vbi", description="") -> Path:
    """Write an SSP of FMUs: ``components`` {name: (fmu file, {variable: value})}, the
    values bound as parameter set PARAMETER_SET (and in resources/PARAMETER_SET.ssv);
    ``links`` (from, output, to, input); ``recorded`` {name: [output]}: unconnected output
    connectors for a host to record; ``experiment`` (start, stop) s.  Enumerations may be
    given by item name.  Returns ``path``."""
    variables, typed, sources = {}, {}, {}
    files = _resource_names([fmu for fmu, _ in components.values()])
    for comp, (fmu, vals) in components.items():
        variables[comp] = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
        typed[comp] = {var: _typed(variables[comp][var], value) for var, value in vals.items()}
        sources[comp] = f"resources/{files[Path(fmu).resolve()]}"
    ends = {comp: [] for comp in components}
    for a, out, b, inp in links:
        ends[a].append((out, "output"))
        ends[b].append((inp, "input"))
    for comp, outputs in (recorded or {}).items():
        ends[comp] += [(out, "output") for out in outputs]
    ends = {comp: list(dict.fromkeys(pairs)) for comp, pairs in ends.items()}   # an output may feed many inputs
    ssd = _ssd(typed, variables, sources, ends, links, experiment, name, description)
    ssv = _ssv({f"{comp}.{var}": tv for comp, vals in typed.items() for var, tv in vals.items()})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.writestr(f"resources/{PARAMETER_SET}.ssv", ssv)
        for source, fmu in {sources[c]: components[c][0] for c in components}.items():
            z.write(fmu, source)
    return path


def _resource_names(fmus) -> dict:
    """{FMU path: its file name in resources/}: its own name, or, where two builds share it
    (VbiLinearVehicle for two shapes), prefixed with its build folder's name."""
    paths = list(dict.fromkeys(Path(f).resolve() for f in fmus))
    names = [p.name for p in paths]
    return {p: (p.name if names.count(p.name) == 1 else f"{p.parent.name}-{p.name}") for p in paths}


def _typed(variable, value):
    """(SSP type, text) of a value for ``variable``: a choice as its Integer value."""
    value = fmi_value(variable, value)
    if variable.type == "Real":
        if not math.isfinite(float(value)):
            raise ParameterError(variable.name, value, "must be finite in an SSP")
        return "Real", repr(float(value))
    if variable.type in ("Integer", "Enumeration"):
        return "Integer", str(int(value))
    return variable.type, str(value)


def _parameters(typed: dict) -> str:
    return "".join(f'<ssv:Parameter name={quoteattr(n)}><ssv:{t} value={quoteattr(v)}/></ssv:Parameter>'
                   for n, (t, v) in typed.items())


def _ssv(typed: dict) -> str:
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {_XMLNS} version="1.0" '
            f'name="{PARAMETER_SET}"><ssv:Parameters>{_parameters(typed)}</ssv:Parameters></ssv:ParameterSet>\n')


def _ssd(typed, variables, sources, ends, links, experiment, name, description) -> str:
    elements = []
    for comp, vals in typed.items():
        connectors = "".join(f'<ssd:Connector name="{c}" kind="{k}"><ssc:{_connector_type(variables[comp][c])}/>'
                             f'</ssd:Connector>' for c, k in ends[comp])
        elements.append(
            f'<ssd:Component name="{comp}" type="application/x-fmu-sharedlibrary" source="{sources[comp]}">'
            f'<ssd:Connectors>{connectors}</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding>'
            f'<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="{PARAMETER_SET}"><ssv:Parameters>'
            f'{_parameters(vals)}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            f'</ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>')
    wires = "".join(f'<ssd:Connection startElement="{a}" startConnector="{o}" endElement="{b}" endConnector="{i}"/>'
                    for a, o, b, i in links)
    default = (f'<ssd:DefaultExperiment startTime="{experiment[0]!r}" stopTime="{experiment[1]!r}"/>'
               if experiment else "")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {_XMLNS} version="1.0" '
            f'name={quoteattr(name)} description={quoteattr(description)} generationTool="vbi-cosim (master/ssp.py)">'
            f'<ssd:System name={quoteattr(name)}><ssd:Elements>{"".join(elements)}</ssd:Elements>'
            f'<ssd:Connections>{wires}</ssd:Connections></ssd:System>{default}</ssd:SystemStructureDescription>\n')


def _connector_type(variable) -> str:
    return {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}.get(
        variable.type, "String")
