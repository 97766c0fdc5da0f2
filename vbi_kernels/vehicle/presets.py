"""Named linear vehicles (``LinearVehicle``), SI units, each with its source.

x is measured backwards from the front axle (``linear.py``).  The axle models carry no tyre:
the deck meets the unsprung masses directly (rigid contact); where a source gives tyre
values they are listed for use with ``tyre.Tyre``.  Presets without a published source are
marked *illustrative*: plausible round values, nothing more.  docs/vehicles.md tabulates them.
"""
from __future__ import annotations

import math
import re

import numpy as np

from ..common.errors import ParameterError, check_whole
from .linear import Axle, Body, Connection, LinearVehicle
from .model import Vehicle

__all__ = ["paper_quarter_car", "half_car", "three_axle_truck", "ice3_car", "PRESETS", "preset", "of_shape",
           "from_spec"]


def paper_quarter_car(kappa=0.5, kappa0=0.25, Omega=3.0, zeta_v=0.125, span=25.0, EI=5.0e10, rhoA=1.0e4,
                      offset=0.0) -> LinearVehicle:
    """The 2-DOF vehicle of Cheng, Au, Cheung & Zheng (1999), J. Sound Vib., example of
    section 4: kappa = (m1+m2)/(rho A l) = 0.5, kappa0 = m1/m2 = 0.25, Omega = omega_b1 /
    omega_v = 3, zeta_v = 0.125.  The physical span (l = 25 m, EI = 5e10 N m^2, rho A =
    1e4 kg/m) is the project's (docs/readings.md, Definitions), as in master.scenario's
    ``paper_scenario``: m1 + m2 = 125 t, omega_v = 11.77 rad/s.  2 DOF (y2, y1)."""
    omega_b1 = math.pi**2 * math.sqrt(EI / (rhoA * span**4))   # as paper_scenario computes it
    vehicle = Vehicle.from_ratios(kappa * rhoA * span, kappa0, omega_b1 / Omega, zeta_v, offset)
    return LinearVehicle.from_vehicle(vehicle)


def half_car(offset=0.0) -> LinearVehicle:
    """A two-axle truck, bounce and pitch of one body on two axles (4 DOF: z0, theta0,
    y0, y1).  *Illustrative*: round values of the order used for two-axle trucks in
    vehicle-bridge studies; no published table was checked, so none is claimed.

    body 16 000 kg, pitch inertia 9.0e4 kg m^2, centre of mass 3.3 m behind the front
    axle; wheelbase 5.5 m; front axle 700 kg on 4e5 N/m, 1e4 N s/m; rear axle 1 100 kg on
    1e6 N/m, 1e4 N s/m.  Static loads 69.7 kN and 105.0 kN (lever rule, g = 9.81)."""
    return LinearVehicle.assemble(
        [Body(16000.0, 3.3, 9.0e4)],
        [Axle(700.0, 0.0, 4.0e5, 1.0e4), Axle(1100.0, 5.5, 1.0e6, 1.0e4)], offset=offset)


def three_axle_truck(offset=0.0) -> LinearVehicle:
    """A rigid three-axle truck (6x4): one body on a steer axle and a tandem (5 DOF: z0,
    theta0, y0, y1, y2).  Three springs under one rigid body make it statically
    indeterminate: the suspension stiffnesses share the load.  *Illustrative*: round
    values, no published source claimed.

    body 22 000 kg, pitch inertia 1.6e5 kg m^2, centre of mass 3.9 m behind the front
    axle; steer axle at 0 (700 kg, 6e5 N/m, 1.5e4 N s/m); tandem axles at 4.6 m and 5.95 m
    (1 000 kg each, 1.2e6 N/m, 2e4 N s/m).  Static loads about 62, 94 and 86 kN."""
    tandem = dict(mass=1000.0, k=1.2e6, c=2.0e4)
    return LinearVehicle.assemble(
        [Body(22000.0, 3.9, 1.6e5)],
        [Axle(700.0, 0.0, 6.0e5, 1.5e4), Axle(x=4.6, **tandem), Axle(x=5.95, **tandem)], offset=offset)


def ice3_car(offset=0.0) -> LinearVehicle:
    """An intermediate coach (cars 2, 3, 6, 7) of the AVE S-103 / ICE3 Velaro E: the car
    body and two bogies in bounce and pitch, four wheelsets (10 DOF: z0, theta0 car body;
    z1, theta1 front bogie; z2, theta2 rear bogie; y0..y3 wheelsets, front to rear).

    Source: J. M. Goicolea (2014), *Simplified mechanical description of AVE S-103 (ICE3
    Velaro E) high speed train*, Universidad Politecnica de Madrid, oa.upm.es/43946; the
    values as tabulated for a planar model (the suspensions of both sides summed) in
    D. Cantero's TTB-2D toolbox (NTNU); the report itself was not consulted here.

    car body 47 800 kg, pitch inertia 1 957 888 kg m^2; bogie pivots 17.375 m apart, the
    car body's centre of mass midway; bogies 3 500 kg, 1 715 kg m^2, wheelbase 2.5 m;
    wheelsets 1 800 kg; primary suspension 2 x 1.2e6 N/m and 2 x 1e4 N s/m per wheelset;
    secondary 2 x 3.5e5 N/m and 2 x 2e4 N s/m per bogie.  The car's front end is 3.7 m
    ahead of the front bogie pivot (2.45 m ahead of the first wheelset).  Static load
    152 kN on every wheelset (15.5 t)."""
    pivot, base = 17.375, 2.5
    front, rear = base / 2, base / 2 + pivot
    primary, secondary = dict(mass=1800.0, k=2 * 1.2e6, c=2 * 1.0e4), dict(k=2 * 3.5e5, c=2 * 2.0e4)
    return LinearVehicle.assemble(
        [Body(47800.0, (front + rear) / 2, 1957888.0), Body(3500.0, front, 1715.0), Body(3500.0, rear, 1715.0)],
        [Axle(x=0.0, body=1, **primary), Axle(x=base, body=1, **primary),
         Axle(x=pivot, body=2, **primary), Axle(x=pivot + base, body=2, **primary)],
        [Connection(0, 1, front, **secondary), Connection(0, 2, rear, **secondary)], offset=offset)


#: the presets by name
PRESETS = {"paper-quarter-car": paper_quarter_car, "half-car": half_car,
           "three-axle-truck": three_axle_truck, "ice3-car": ice3_car}


def preset(name: str, **kw) -> LinearVehicle:
    """A preset by its name in PRESETS; keywords go to its function."""
    if name not in PRESETS:
        raise ParameterError("vehicle_preset", name, f"must be one of {', '.join(PRESETS)}")
    return PRESETS[name](**kw)


def of_shape(n_axles: int, n_dofs: int) -> LinearVehicle:
    """A vehicle with ``n_axles`` axles and ``n_dofs`` DOFs: the first preset of that shape,
    else a generic one (the start values of a vehicle FMU built for a shape, which a
    master then sets).  The generic vehicle is given by its matrices: body DOFs first, all
    bounce (translation 1), the first body (20 t) on every axle (1 t, 1e6 N/m, 1e4 N s/m,
    2 m apart), each further body (2 t) on the one before it (1e6 N/m, 1e4 N s/m)."""
    n_axles = check_whole("n_axles", n_axles, low=1)
    n_dofs = check_whole("n_dofs", n_dofs, low=n_axles + 1)
    for make in PRESETS.values():
        vehicle = make()
        if (vehicle.n_axles, vehicle.n_dofs) == (n_axles, n_dofs):
            return vehicle
    n_bodies = n_dofs - n_axles
    masses = [20000.0] + [2000.0] * (n_bodies - 1) + [1000.0] * n_axles
    links = [(0, n_bodies + a) for a in range(n_axles)] + [(b - 1, b) for b in range(1, n_bodies)]
    stretch = np.zeros((len(links), n_dofs))
    for row, (upper, lower) in enumerate(links):
        stretch[row, upper], stretch[row, lower] = 1.0, -1.0
    K = 1.0e6 * stretch.T @ stretch
    return LinearVehicle(np.diag(masses), 1.0e-2 * K, K, tuple(range(n_bodies, n_dofs)),
                         tuple(2.0 * a for a in range(n_axles)))


_SHAPE = re.compile(r"\s*(\d+)\s+axles?\s*,\s*(\d+)\s+dofs?\s*$", re.I)


def from_spec(spec: str) -> LinearVehicle:
    """A preset by name, or ``"A axles, N dofs"`` (``of_shape``): what a VbiLinearVehicle
    build is made for; ParameterError("vehicle", spec, ...) otherwise."""
    shape = _SHAPE.match(str(spec))
    if shape:
        return of_shape(int(shape.group(1)), int(shape.group(2)))
    if spec not in PRESETS:
        raise ParameterError("vehicle", spec, f"must be one of {', '.join(PRESETS)} or 'A axles, N dofs'")
    return PRESETS[spec]()
