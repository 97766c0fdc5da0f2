"""Multi-axle vehicles through the co-simulation: VbiLinearVehicle FMUs (one for the vehicles
with equal matrices, or one per vehicle), their axles mapped to the bridge FMU's axle slots,
every axle in its own mode.  The master solves
the monolithic solver's discrete equations, so the two agree to the coupling tolerance:
on both multi-axle examples, through per-axle separations, matched and plastic impacts, a
vehicle longer than the bridge on the road at both ends (rigid, and on tyres) and a mixed
fleet.  Measured differences are quoted beside each tolerance."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from master.fmu_system import FLEET_DOFS, CosimSystem, solve_cosim, vehicle_units
from master.scenario import Scenario
from master.solver import solve
from vbi_cosim.scenario_file import load_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear import Axle, Body, LinearVehicle
from vbi_kernels.vehicle.model import Vehicle
from vbi_kernels.vehicle.presets import half_car, three_axle_truck
from vbi_kernels.vehicle.tyre import Tyre

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def same_events(mono, co, x_tol):
    """The same separations (vehicle, axle; both ends within x_tol m) and impacts (axle)."""
    assert [(s["vehicle"], s["axle"]) for s in co.separations] == [(s["vehicle"], s["axle"]) for s in mono.separations]
    for a, b in zip(mono.separations, co.separations):
        assert abs(a["x_start"] - b["x_start"]) <= x_tol and abs(a["x_end"] - b["x_end"]) <= x_tol, (a, b)
    assert [(i["vehicle"], i["axle"]) for i in co.impacts] == [(i["vehicle"], i["axle"]) for i in mono.impacts]


def agree(sc, rtol, x_tol, force_tol=None):
    """Both solvers on ``sc``: D_d, D_m within rtol, the events (x_tol, m); with
    ``force_tol`` every axle's force history too, road forces included (relative to its
    static load; the same time rows)."""
    mono, co = solve(sc), solve_cosim(sc)
    assert co.Dd == pytest.approx(mono.Dd, rel=rtol) and co.Dm == pytest.approx(mono.Dm, rel=rtol)
    same_events(mono, co, x_tol)
    if force_tol is not None:
        np.testing.assert_allclose(co.t, mono.t, rtol=0, atol=1e-9 * sc.crossing_time)
        W = sc.linear_fleet().weight(sc.g)[:, None]
        assert np.max(np.abs(co.pc - mono.pc) / W) <= force_tol
    assert co.extra["coupling"]["residual_max"] <= 1e-10 and co.extra["fmu_warnings"] == []
    return mono, co


def test_the_half_car_example_through_the_fmus_equals_the_monolithic_solver():
    """examples/half_car.toml (the rear axle separates 6 times, the front once, matched
    impacts): D_d, D_m 2e-10 and 7e-10 apart, separations 8e-8 m; the pulses are SLSQP's
    on a flat objective (test_cosim.py): impulses 1.6e-5 apart, p_im and dt 8e-4."""
    sc, _ = load_scenario(EXAMPLES / "half_car.toml")
    mono, co = agree(sc, 1e-8, 1e-6)
    assert {s["axle"] for s in mono.separations} == {0, 1} and len(mono.impacts) >= 5
    for a, b in zip(mono.impacts, co.impacts):
        assert b["impulse"] == pytest.approx(a["impulse"], rel=1e-3)
        assert b["p_im"] == pytest.approx(a["p_im"], rel=5e-2) and b["dt"] == pytest.approx(a["dt"], rel=5e-2)


def test_plastic_impacts_of_one_axle_of_a_half_car_through_the_fmus():
    """The same crossing with perfectly plastic impacts: the impulse shared with the other
    axle through the body (the vehicle's own mobility) and the deck's: D_d 3e-12 apart,
    impulses 9e-10, separations 1e-10 m."""
    sc, _ = load_scenario(EXAMPLES / "half_car.toml")
    mono, co = agree(sc.with_(recontact="plastic"), 1e-10, 1e-9)
    assert mono.impacts
    for a, b in zip(mono.impacts, co.impacts):
        assert b["impulse"] == pytest.approx(a["impulse"], rel=1e-8)


def test_the_railway_example_through_the_fmus_equals_the_monolithic_solver():
    """examples/railway_10dof_train.toml: eight 10-DOF cars (32 wheelsets on the bridge's
    axle slots) over 2 x 32 m: D_d and D_m 4e-13 apart."""
    sc, _ = load_scenario(EXAMPLES / "railway_10dof_train.toml")
    agree(sc, 1e-10, 1e-9)


@pytest.mark.parametrize("contact", ["rigid", "compliant"])
def test_a_vehicle_longer_than_the_bridge_rides_the_road_at_both_ends(contact):
    """A 4 m span under a half car 5.5 m long: its front axle leaves before the rear one
    enters, the other on the road all the while, held on it (rigid) or on its tyre: D_d
    6e-11 and 1e-11 apart."""
    kw = dict(contact="compliant", tyre=Tyre("linear", 2e8, 2e4)) if contact == "compliant" else {}
    sc = Scenario(Beam.uniform([4.0], 5e10, 1e4), (half_car(),), SpeedLaw(10.0), steps=400, recontact="no-impact",
                  **kw)
    mono, co = agree(sc, 1e-9, 1e-9, force_tol=1e-8)
    road = ((mono.x < 0) | (mono.x > 4.0)) & (mono.pc > 0)      # on the road, the other axle on the deck
    assert road.sum() > 100 and np.all(np.abs(co.pc[road] - mono.pc[road]) <= 1e-8 * mono.pc[road])


def test_a_mixed_fleet_on_three_spans():
    """A three-axle truck and the paper's 2-DOF vehicle behind it over a three-span bridge:
    four bridge axle slots, two vehicle FMU builds."""
    beam = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
    vehicles = (three_axle_truck(), Vehicle.from_ratios(4.0e4, 0.25, 15.0, 0.1, offset=15.0))
    sc = Scenario(beam, vehicles, SpeedLaw(30.0), n_modes=12, steps=300, recontact="no-impact")
    agree(sc, 1e-9, 1e-9)


def test_a_fleet_fmu_and_one_fmu_per_vehicle_give_the_same_crossing():
    """Three equal half cars and the paper's 2-DOF vehicle over the paper's rough deck,
    separating with plastic impacts: one fleet FMU for the half cars (and one for the other)
    or four FMUs, the same separations, impulses and D_d (4e-15 apart); the railway train
    of eight 10-DOF cars goes in two fleet FMUs (at most FLEET_DOFS DOFs each)."""
    sc, _ = load_scenario(EXAMPLES / "half_car.toml")
    cars = tuple(replace(sc.vehicles[0], offset=o) for o in (0.0, 11.0, 24.0))
    sc = sc.with_(vehicles=cars + (Vehicle.from_ratios(6.0e4, 0.25, 10.0, 0.1, offset=37.0),), recontact="plastic",
                  steps=300)
    with CosimSystem(sc) as system:
        assert [u.vehicles for u in system.units] == [(0, 1, 2), (3,)] and len(system.fmus) == 3
    fleet, each = solve_cosim(sc), solve_cosim(sc, vehicle_fmus="each")
    assert fleet.Dd == pytest.approx(each.Dd, rel=1e-12) and fleet.Dm == pytest.approx(each.Dm, rel=1e-12)
    same_events(each, fleet, 1e-9)
    assert len(each.separations) >= 3 and {s["vehicle"] for s in each.separations} >= {0, 1}
    for a, b in zip(each.impacts, fleet.impacts):
        assert b["impulse"] == pytest.approx(a["impulse"], rel=1e-9)

    def by_time(result):    # an event 1e-14 s from a step's end may add a row in one run: the last per instant
        t = np.round(result.t[::-1] / sc.crossing_time, 9)
        return result.pc[:, ::-1][:, np.unique(t, return_index=True)[1]]

    np.testing.assert_allclose(by_time(fleet), by_time(each), rtol=0, atol=1e-7 * sc.linear_fleet().weight(sc.g).max())
    train, _ = load_scenario(EXAMPLES / "railway_10dof_train.toml")
    assert [len(u.vehicles) for u in vehicle_units(train.linear_fleet())] == [FLEET_DOFS // 10, 8 - FLEET_DOFS // 10]
    with pytest.raises(ParameterError, match="vehicle_fmus = 'some'"):
        solve_cosim(sc, vehicle_fmus="some")


def test_reconfigure_needs_vehicles_of_the_same_shape():
    """A sweep reuses the FMUs: other matrices of the same shape are parameters; another
    number of axles or DOFs is refused naming the vehicle."""
    beam = Beam.uniform([25.0], 5e10, 1e4)
    sc = Scenario(beam, (half_car(),), SpeedLaw(20.0), steps=40)
    heavier = LinearVehicle.assemble([Body(20000.0, 3.3, 1.1e5)], [Axle(700.0, 0.0, 4.0e5, 1.0e4),
                                                                   Axle(1100.0, 5.5, 1.0e6, 1.0e4)])
    heavier = Scenario(beam, (heavier,), SpeedLaw(20.0), steps=40)
    with CosimSystem(sc) as system:
        system.reconfigure(heavier)
        assert system.fleet.vehicles[0].mass > half_car().mass
        with pytest.raises(ParameterError, match=r"vehicles\[0\].*2 axles, 4 DOFs"):
            system.reconfigure(Scenario(beam, (three_axle_truck(),), SpeedLaw(20.0), steps=40))
    pair = Scenario(beam, (half_car(), half_car(offset=12.0)), SpeedLaw(20.0), steps=40)
    with CosimSystem(pair) as system:          # one fleet FMU: its vehicles must stay alike
        system.reconfigure(pair.with_(vehicles=(heavier.vehicles[0], replace(heavier.vehicles[0], offset=9.0))))
        with pytest.raises(ParameterError, match="not alike"):
            system.reconfigure(pair.with_(vehicles=(half_car(), replace(heavier.vehicles[0], offset=9.0))))



def test_the_cosimulation_converges_to_the_ode_reference_at_second_order():
    """The smooth-deck half car of test_multi_axle.py through the FMUs (Newmark): its midspan
    deflection approaches the ODE integration of the assembled equations at second order,
    as the monolithic solver's does (measured 1.1e-3, 3.1e-4 at 400, 800 steps)."""
    from test_multi_axle import half_car_reference, paper_beam_scenario

    vehicle = half_car()
    sc0 = paper_beam_scenario([vehicle], 0.25, n_modes=4, integrator="newmark")
    errors = []
    for steps in (400, 800):
        r = solve_cosim(sc0.with_(steps=steps))
        t, first = np.unique(r.t, return_index=True)
        w_ref, _ = half_car_reference(vehicle, sc0.speed.v0, 4, t)
        errors.append(np.max(np.abs(r.w[0, first] - w_ref)) / np.abs(w_ref).max())
    assert np.log2(errors[0] / errors[1]) > 1.7 and errors[1] < 4e-4, errors
