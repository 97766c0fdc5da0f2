"""What the co-simulation sets on the FMUs for a Scenario: the parameter values of the
bridge and vehicle FMUs (their variables are documented in fmus/bridge/README.md and
fmus/vehicle/README.md), the same physics as the monolithic solver.  The master iterates each
macro step to its end-of-step interface, so both FMUs take their inputs as end-of-step values
(``input_timing = end``: docs/interface.md, Timing)."""
from __future__ import annotations

import numpy as np

from fmus.build import INPUT_TIMINGS, MONITOR_SLOTS, SPAN_SLOTS
from vbi_kernels.bridge.beam import END_CONDITIONS
from vbi_kernels.bridge.roughness import FMU_KINDS, ISO8608_GD0, fmu_values
from vbi_kernels.common.steppers import INTEGRATORS
from vbi_kernels.vehicle.phases import CONTACT_MODELS
from vbi_kernels.vehicle.tyre import TYRE_LAWS

__all__ = ["bridge_parameters", "vehicle_parameters", "linear_vehicle_parameters", "bridge_slots", "CHOICES", "choice_value"]

#: The FMUs' choices, their items in order of their values 1, 2, ... (fmus/*/README.md).  An
#: Enumeration build declares them (fmi.fmi_value reads them there); an ``integer`` build
#: (for hosts that ignore Enumerations) has plain Integers, set from the item's name by this.
CHOICES = {"left_end": END_CONDITIONS, "right_end": END_CONDITIONS, "integrator": INTEGRATORS,
           "roughness": FMU_KINDS, "rough_class": tuple(ISO8608_GD0), "input_timing": INPUT_TIMINGS,
           "contact": CONTACT_MODELS, "tyre_law": TYRE_LAWS, "mode": ("contact", "flight", "impact")}


def choice_value(name: str, item: str) -> int:
    """The Integer value of choice ``name``'s item ``item``; ValueError naming both if none."""
    items = CHOICES[name]
    lowered = [i.lower() for i in items]
    if str(item).strip().lower() not in lowered:
        raise ValueError(f"{name} = {item!r}: must be one of {', '.join(items)}")
    return lowered.index(str(item).strip().lower()) + 1


def _extra_monitors(scenario) -> list:
    """The scenario's monitors other than the mid-spans (the bridge FMU's own first monitors)."""
    mids = scenario.beam.midspans
    return [float(m) for m in scenario.monitors if not np.any(np.isclose(m, mids, rtol=0, atol=1e-12))]


def bridge_slots(scenario) -> dict:
    """The bridge FMU's build-time span and monitor slots a scenario needs (``ensure_fmus``):
    the defaults unless it has more spans or monitors."""
    n_monitors = len(scenario.beam.spans) + len(_extra_monitors(scenario))
    return dict(spans=max(SPAN_SLOTS, len(scenario.beam.spans)), monitors=max(MONITOR_SLOTS, n_monitors))


def bridge_parameters(scenario, timing: str = "end") -> dict:
    """The bridge FMU's parameters for a Scenario (the same physics as the monolithic solver);
    the static axle loads W_i of the static reference, every vehicle's axles in turn (the
    FMU's axle i is the fleet's axle i: LinearFleet).  Enumerations by item name; ``timing``: input_timing
    (``start`` for a plain master)."""
    beam = scenario.beam
    p = dict(left_end=beam.left, right_end=beam.right, n_modes=scenario.n_modes, damping=float(scenario.damping),
             integrator=scenario.integrator, theta=float(scenario.theta), substeps=1, input_timing=timing,
             n_spans=len(beam.spans))
    for s, values in enumerate(zip(beam.spans, beam.EI, beam.rhoA), start=1):
        p.update({f"{name}_{s}": float(value) for name, value in zip(("span", "EI", "rhoA"), values)})
    extra = _extra_monitors(scenario)
    p["n_monitor_positions"] = len(extra)
    p.update({f"monitor_position_{k}": x for k, x in enumerate(extra, start=1)})
    p.update(fmu_values(scenario.roughness))   # ParameterError for a roughness the FMU cannot take
    p.update({f"W_{i}": float(w) for i, w in enumerate(scenario.linear_fleet().weight(scenario.g), start=1)})
    return p


def vehicle_parameters(scenario, vehicle, timing: str = "end") -> dict:
    """The 2-DOF vehicle FMU's (VbiVehicle) parameters for one of a Scenario's vehicles (a
    model.Vehicle); Enumerations by item name."""
    p = dict(M1=vehicle.M1, M2=vehicle.M2, k=vehicle.k, c=vehicle.c, offset=vehicle.offset)
    return {**p, **_common(scenario, timing)}


def linear_vehicle_parameters(scenario, vehicles, timing: str = "end") -> dict:
    """The VbiLinearVehicle FMU's parameters for a LinearVehicle of a Scenario (a build for
    its number of axles and DOFs, ``fmus.build.ensure_vehicle_fmu``), or for a sequence of
    identical ones (a fleet build of that count: each one's ``offset_k``): the matrices, the
    translation, the axles' DOFs (counted from 1) and positions; Enumerations by item name."""
    fleet = (vehicles,) if not isinstance(vehicles, (tuple, list)) else tuple(vehicles)
    vehicle = fleet[0]
    n = vehicle.n_dofs
    p = {f"{name}_{i + 1}_{j + 1}": float(getattr(vehicle, name)[i, j]) for name in "MCK"
         for i in range(n) for j in range(n)}
    p.update({f"translation_{i + 1}": float(r) for i, r in enumerate(vehicle.translation)})
    p.update({f"axle_dof_{a + 1}": int(d) + 1 for a, d in enumerate(vehicle.axle_dofs)})
    p.update({f"axle_x_{a + 1}": float(x) for a, x in enumerate(vehicle.axle_x)})
    if len(fleet) == 1:
        p["offset"] = float(vehicle.offset)
    else:
        p.update({f"offset_{k}": float(v.offset) for k, v in enumerate(fleet, start=1)})
    return {**p, **_common(scenario, timing)}


def _common(scenario, timing) -> dict:
    """What every vehicle FMU takes of the scenario: gravity, speed law, contact, stepper."""
    p = dict(g=scenario.g, v0=scenario.speed.v0, a0=scenario.speed.a, x0=scenario.speed.x0, contact=scenario.contact,
             integrator=scenario.integrator, theta=float(scenario.theta), substeps=1, input_timing=timing)
    if scenario.contact == "compliant":
        tyre = scenario.tyre
        p.update(tyre_law=tyre.law, tyre_k=tyre.stiffness, tyre_c=tyre.damping, tyre_exponent=tyre.exponent)
    return p
