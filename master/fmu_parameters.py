"""What the co-simulation sets on the FMUs for a Scenario: the parameter values of the
bridge and vehicle FMUs (their variables are documented in fmus/bridge/README.md and
fmus/vehicle/README.md), the same physics as the monolithic solver.  The master iterates each
macro step to its end-of-step interface, so both FMUs take their inputs as end-of-step values
(``input_timing = end``: docs/interface.md, Timing)."""
from __future__ import annotations

import numpy as np

from vbi_kernels.bridge.roughness import fmu_values

__all__ = ["bridge_parameters", "vehicle_parameters"]


def bridge_parameters(scenario) -> dict:
    """The bridge FMU's parameters for a Scenario (the same physics as the monolithic solver);
    the axle loads W_i = (M1 + M2) g of the static reference in the order of scenario.vehicles
    (the FMU's axle i is vehicle i)."""
    beam = scenario.beam
    join = lambda values: " ".join(repr(float(v)) for v in values)  # noqa: E731
    p = dict(spans=join(beam.spans), EI=join(beam.EI), rhoA=join(beam.rhoA), left_end=beam.left,
             right_end=beam.right, n_modes=scenario.n_modes, damping=float(scenario.damping),
             integrator=scenario.integrator, theta=float(scenario.theta), substeps=1, input_timing="end")
    mids = beam.midspans                    # the bridge FMU's own first monitors
    extra = [m for m in scenario.monitors if not np.any(np.isclose(m, mids, rtol=0, atol=1e-12))]
    if extra:
        p["monitor_positions"] = join(extra)
    p.update(fmu_values(scenario.roughness))   # ParameterError for a roughness the FMU cannot take
    p.update({f"W_{i}": float((v.M1 + v.M2) * scenario.g) for i, v in enumerate(scenario.vehicles, start=1)})
    return p


def vehicle_parameters(scenario, vehicle) -> dict:
    p = dict(M1=vehicle.M1, M2=vehicle.M2, k=vehicle.k, c=vehicle.c, g=scenario.g, offset=vehicle.offset,
             v0=scenario.speed.v0, a0=scenario.speed.a, x0=scenario.speed.x0, contact=scenario.contact,
             integrator=scenario.integrator, theta=float(scenario.theta), substeps=1, input_timing="end")
    if scenario.contact == "compliant":
        tyre = scenario.tyre
        p.update(tyre_law=tyre.law, tyre_k=tyre.stiffness, tyre_c=tyre.damping, tyre_exponent=tyre.exponent)
    return p
