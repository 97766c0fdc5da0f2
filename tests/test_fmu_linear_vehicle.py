"""The VbiLinearVehicle FMU (a multi-axle LinearVehicle) through fmpy: built for the paper's
quarter car it is VbiVehicle step for step (so VbiVehicle's own tests speak for it); built
for a half car it is the kernel's step (linear_phases) with every axle in its own mode; its
interface matrix predicts a shifted step; rollback, the error contract, other shapes."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import extract
from fmpy.fmi1 import FMICallException

from fmus.build import BuildError, build, ensure_vehicle_fmu
from master.fmi import Instance
from master.fmu_parameters import linear_vehicle_parameters, vehicle_parameters
from master.scenario import paper_scenario
from vbi_kernels.common.steppers import make_stepper
from vbi_kernels.vehicle.linear_impact import apply_impulses
from vbi_kernels.vehicle.linear_phases import communication_step, initial_state
from vbi_kernels.vehicle.phases import CONTACT, FLIGHT, IMPACT, Inputs
from vbi_kernels.vehicle.presets import half_car, ice3_car
from vbi_kernels.vehicle.tyre import Tyre


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """(VbiVehicle, VbiLinearVehicle for the quarter car, for the half car), unpacked once."""
    out = tmp_path_factory.mktemp("fmus")
    two = build(out / "two", names=["VbiVehicle"])["VbiVehicle"]
    quarter = build(out / "quarter", names=["VbiLinearVehicle"], vehicle="paper-quarter-car")["VbiLinearVehicle"]
    half = build(out / "half", names=["VbiLinearVehicle"], vehicle="half-car")["VbiLinearVehicle"]
    fleet = build(out / "fleet", names=["VbiLinearVehicle"], vehicle="half-car", fleet=3)["VbiLinearVehicle"]
    return {name: (str(path), extract(str(path), str(tmp_path_factory.mktemp(name))))
            for name, path in (("two", two), ("quarter", quarter), ("half", half), ("fleet", fleet))}


@pytest.fixture
def make(fmus):
    made = []

    def _make(which, values=None, inputs=None, start=0.0):
        inst = Instance(*fmus[which], which)
        made.append(inst)
        inst.set(values or {})
        inst.fmu.setupExperiment(startTime=start)
        inst.fmu.enterInitializationMode()
        inst.set(inputs or {})
        inst.initialised = True
        inst.fmu.exitInitializationMode()
        return inst

    yield _make
    for inst in made:
        inst.close()


def scenario(contact):
    sc = paper_scenario(0.5, rough=True)
    return sc.with_(contact="compliant", tyre=Tyre("linear", 4e8, 2e4)) if contact == "compliant" else sc


@pytest.mark.parametrize("contact, timing", [("rigid", "end"), ("rigid", "start"), ("compliant", "end"),
                                             ("compliant", "start")])
def test_the_quarter_car_build_is_the_two_dof_fmu_step_for_step(make, contact, timing):
    """The same parameters, a deck that moves, a flight, an impact force, an impulse, input
    rates (start timing), substeps: every output the same to rounding."""
    sc = scenario(contact)
    two = make("two", {**vehicle_parameters(sc, sc.vehicles[0], timing), "substeps": 3})
    lin = make("quarter", {**linear_vehicle_parameters(sc, sc.linear_fleet().vehicles[0], timing), "substeps": 3})
    rng = np.random.default_rng(7)
    t, h = 0.0, 2e-3
    W = 1226250.0
    for k in range(120):
        u, ud, udd = 1e-3 * np.sin(40 * t) + 1e-4 * rng.standard_normal(), 0.04 * np.cos(40 * t), -1.6 * np.sin(40 * t)
        mode = FLIGHT if 40 <= k < 50 else IMPACT if 50 <= k < 53 else CONTACT
        P, J = (0.8 * W if mode == IMPACT else 0.0), (30.0 if k == 60 else 0.0)
        rates = dict(u=0.04, ud=-1.6, udd=0.3, P=1e5)
        two.set({"u": u, "ud": ud, "udd": udd, "mode": mode, "P": P, "J": J})
        lin.set({"u_1": u, "ud_1": ud, "udd_1": udd, "mode_1": mode, "P_1": P, "J_1": J})
        if timing == "start":
            for inst, suffix in ((two, ""), (lin, "_1")):
                inst.fmu.setRealInputDerivatives([inst.vr[n + suffix] for n in rates], [1] * 4, list(rates.values()))
        two.step(t, h)
        lin.step(t, h)
        t += h
        a = two.get(["p_c", "y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "x", "v", "gap"])
        b = lin.get(["p_c_1", "q_2", "qd_2", "qdd_2", "q_1", "qd_1", "qdd_1", "x_1", "v", "gap_1"])
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())
        assert two.get_integer("in_contact") == lin.get_integer("in_contact_1")
    assert abs(two.get(["dp_c_du"])[0] - lin.get(["dp_c_du_1_1"])[0]) <= 1e-6 * abs(two.get(["dp_c_du"])[0])


def test_the_half_car_build_is_the_kernels_step_with_each_axle_in_its_mode(make):
    """The half car, the rear axle in flight then under an impact force, an impulse on the
    front axle: the FMU's states are linear_phases.communication_step's (end timing)."""
    vehicle = half_car()
    lin = make("half", {"contact": "rigid", "input_timing": "end", "g": 9.81})
    stepper = make_stepper("wilson", 1.4)
    u0 = Inputs(*(np.zeros(2),) * 4)
    state = initial_state(vehicle, [True, True], *u0)
    t, h = 0.0, 5e-3
    for k in range(60):
        end = Inputs(np.array([2e-3 * np.sin(30 * t), -1e-3]), np.array([0.06 * np.cos(30 * t), 0.0]), np.zeros(2),
                     np.array([0.0, 5e4 if 30 <= k < 33 else 0.0]))
        modes = [CONTACT, FLIGHT if 20 <= k < 30 else IMPACT if 30 <= k < 33 else CONTACT]
        J = np.array([40.0 if k == 40 else 0.0, 0.0])
        lin.set({**{f"{n}_{a + 1}": getattr(end, n)[a] for n in ("u", "ud", "udd", "P") for a in range(2)},
                 "mode_1": modes[0], "mode_2": modes[1], "J_1": J[0], "J_2": 0.0})
        lin.step(t, h)
        if J.any():
            state = apply_impulses(vehicle, state, J)
        state = communication_step(stepper, h, vehicle, modes, state, u0, end)
        u0, t = end, t + h
        np.testing.assert_allclose(lin.get([f"q_{i}" for i in range(1, 5)]), state.q, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(lin.get(["p_c_1", "p_c_2"]), state.p, rtol=1e-12, atol=1e-6)
    assert lin.get(["W_1", "W_2"]) == pytest.approx(vehicle.static_loads(9.81), rel=1e-12)


def test_the_interface_matrix_predicts_a_shifted_step_through_the_pitch(make):
    """A half car in contact: dp_c_a/d(u_b, u_b', u_b'') after a step predict the forces of
    the same step from its checkpoint with shifted end inputs (affine: exactly); the cross
    terms are not 0 (the body's pitch couples the axles)."""
    lin = make("half", {"contact": "rigid", "input_timing": "end"})
    t, h = 0.0, 4e-3
    for k in range(5):
        lin.set({"u_1": -1e-4 * k, "ud_1": -0.025})
        lin.step(t, h)
        t += h
    snap = lin.snapshot()
    base = {"u_1": -6e-4, "ud_1": -0.02, "udd_1": 1.0, "u_2": 1e-4, "ud_2": 0.01, "udd_2": -0.5}
    lin.set(base)
    lin.step(t, h)
    p0 = lin.get(["p_c_1", "p_c_2"])
    S = np.array([[lin.get([f"dp_c_{q}_{a}_{b}"])[0] for b in (1, 2) for q in ("du", "dud", "dudd")] for a in (1, 2)])
    assert abs(S[0, 3]) > 1e-4 * abs(S[0, 0]) and abs(S[1, 0]) > 1e-4 * abs(S[1, 3])     # coupled through pitch
    shift = np.array([2e-5, -1e-3, 0.3, -1e-5, 4e-3, -0.2])
    lin.restore(snap)
    lin.set({name: value + d for (name, value), d in zip(base.items(), shift[[0, 1, 2, 3, 4, 5]])})
    lin.step(t, h)
    predicted = p0 + S @ shift[[0, 1, 2, 3, 4, 5]]
    np.testing.assert_allclose(lin.get(["p_c_1", "p_c_2"]), predicted, rtol=1e-9)


@pytest.mark.parametrize("contact", ["rigid", "compliant"])
def test_a_fleet_build_steps_each_copy_as_its_own_vehicle_would(make, contact):
    """Three half cars in one instance (fleet = 3): each copy's DOFs, forces, positions and
    interface block are those of a one-vehicle FMU given that copy's inputs and modes (one
    copy with an axle in flight, one under an impact force, an impulse); the entries between
    copies are not variables (0)."""
    common = {"contact": contact, "input_timing": "end", "v0": 20.0, "x0": 3.0, "tyre_k": 2e6, "tyre_c": 1e3}
    offsets = (0.0, 12.5, 31.0)
    fleet = make("fleet", {**common, **{f"offset_{k + 1}": o for k, o in enumerate(offsets)}})
    alone = [make("half", {**common, "offset": o}) for o in offsets]
    assert "dp_c_du_1_2" in fleet.vr and "dp_c_du_2_3" not in fleet.vr and "dp_c_du_6_5" in fleet.vr
    t, h = 0.0, 4e-3
    for k in range(40):
        t_ = t + h
        for c, single in enumerate(alone):
            ins = {}
            for b in (1, 2):
                a = 2 * c + b
                mode = FLIGHT if (c, b) == (1, 2) and 10 <= k < 20 else IMPACT if (c, b) == (2, 1) and 15 <= k < 18 \
                    else CONTACT
                values = {"u": 1e-3 * np.sin(30 * t_ + a), "ud": 0.03 * np.cos(30 * t_ + a), "udd": -0.9 * np.sin(30 * t_),
                          "P": 4e4 if mode == IMPACT else 0.0, "J": 25.0 if (c, b, k) == (0, 2, 25) else 0.0,
                          "mode": mode}
                ins.update({f"{n}_{b}": v for n, v in values.items()})
                fleet.set({f"{n}_{a}": v for n, v in values.items()})
            single.set(ins)
            single.step(t, h)
        fleet.step(t, h)
        t = t_
        for c, single in enumerate(alone):
            mine = [f"{q}_{4 * c + i}" for q in ("q", "qd", "qdd") for i in range(1, 5)]
            own = [f"{q}_{i}" for q in ("q", "qd", "qdd") for i in range(1, 5)]
            np.testing.assert_allclose(fleet.get(mine), single.get(own), rtol=1e-12, atol=1e-15)
            for name in ("p_c", "x", "gap", "W"):
                np.testing.assert_allclose(fleet.get([f"{name}_{2 * c + 1}", f"{name}_{2 * c + 2}"]),
                                           single.get([f"{name}_1", f"{name}_2"]), rtol=1e-12, atol=1e-9)
            block = [f"dp_c_{q}_{2 * c + a}_{2 * c + b}" for q in ("du", "dud", "dudd", "dP") for a in (1, 2)
                     for b in (1, 2)]
            own = [f"dp_c_{q}_{a}_{b}" for q in ("du", "dud", "dudd", "dP") for a in (1, 2) for b in (1, 2)]
            expected = single.get(own)      # on tyres central differences: rounding, on the block's scale
            np.testing.assert_allclose(fleet.get(block), expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    assert fleet.get(["x_3"])[0] == pytest.approx(3.0 + 20.0 * t - 12.5, rel=1e-12)


def test_a_fleet_build_names_a_bad_offset(fmus):
    inst = Instance(*fmus["fleet"], "bad")
    try:
        inst.set({"offset_2": -4.0})
        inst.fmu.enterInitializationMode()
        inst.initialised = True
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        assert "parameters 'offset_*' = [0.0, -4.0, 31.0]: each distance must be >= 0" in inst.error(), inst.error()
    finally:
        inst.close()


def test_rollback_is_bit_identical_across_mode_switches(make):
    lin = make("half", {"contact": "rigid", "input_timing": "end"})
    lin.set({"u_1": -1e-3, "ud_1": -0.1})
    lin.step(0.0, 1e-3)
    snap = lin.snapshot()
    runs = []
    for _ in range(2):
        lin.restore(snap)
        lin.current = None            # restore even though it is there
        lin.restore(snap)
        out = []
        for k, mode in enumerate((FLIGHT, FLIGHT, IMPACT, CONTACT)):
            lin.set({"mode_2": mode, "P_2": 1e5 if mode == IMPACT else 0.0, "u_2": -1e-3 * k})
            lin.step(1e-3 * (k + 1), 1e-3)
            out.append(lin.get(["p_c_1", "p_c_2", "q_1", "q_2", "q_3", "q_4", "qd_4"]))
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("values, words", [
    ({"axle_dof_2": 7}, "parameter 'axle_dof_2' = 7: must be at most 4"),
    ({"K_1_2": 1.0}, "parameters 'K_i_j' (the 4 x 4 matrix K): must be symmetric"),
    ({"M_3_3": -700.0}, "parameters 'M_i_j' (the 4 x 4 matrix M): must be positive definite"),
    ({"axle_x_1": 1.0}, "parameters 'axle_x_*' = [1.0, 5.5]: the front axle is at x = 0"),
    ({"translation_2": 1.0}, "parameters 'translation_*'"),
    ({"g": -1.0, "theta": 0.5}, "parameter 'g' = -1.0: must be > 0"),
])
def test_bad_parameters_are_named_at_initialisation(fmus, values, words):
    inst = Instance(*fmus["half"], "bad")
    try:
        inst.set(values)
        inst.fmu.enterInitializationMode()
        inst.initialised = True
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        assert words in inst.error(), inst.error()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 1e-3)
    finally:
        inst.close()


def test_a_bad_mode_stops_the_fmu_naming_the_axle(make):
    lin = make("half", {"contact": "rigid"})
    lin.set({"mode_2": 4})
    with pytest.raises(Exception):
        lin.step(0.0, 1e-3)
    assert "input 'mode_2' = 4: must be 1 (contact), 2 (flight) or 3 (impact)" in lin.error()


def test_tension_on_an_axle_is_flagged_and_warned_of_once_the_next_step_starts(make):
    lin = make("half", {"contact": "rigid", "input_timing": "end"})
    lin.set({"u_2": -2e-4, "ud_2": -0.4, "udd_2": -400.0})   # the deck drops under the rear axle
    lin.step(0.0, 1e-3)
    assert lin.get_integer("tension") == 1 and lin.get(["p_c_2"])[0] < 0
    lin.step(1e-3, 1e-3)
    warned = [text for status, text in lin.messages if "tension" in text]
    assert len(warned) == 1 and "on axle 2, p_c_2 = -" in warned[0]


def test_a_build_for_a_shape_without_a_preset_and_for_the_railway_car(tmp_path):
    """'3 axles, 7 dofs' (the generic start vehicle) and the ice3 car (4 axles, 10 DOFs):
    each at rest carries its static loads; a bad shape is a BuildError naming it."""
    for spec, n, na in (("3 axles, 7 dofs", 7, 3), ("ice3-car", 10, 4)):
        path = build(tmp_path / spec.replace(" ", "").replace(",", ""), names=["VbiLinearVehicle"],
                     vehicle=spec)["VbiLinearVehicle"]
        inst = Instance(str(path), extract(str(path), str(tmp_path / f"x{n}")), "v")
        try:
            assert inst.count("axle_x_") == na and inst.count("translation_") == n
            inst.fmu.setupExperiment(startTime=0.0)
            inst.fmu.enterInitializationMode()
            inst.initialised = True
            inst.fmu.exitInitializationMode()
            p = inst.get([f"p_c_{a}" for a in range(1, na + 1)])
            np.testing.assert_allclose(p, inst.get([f"W_{a}" for a in range(1, na + 1)]), rtol=1e-12)
            if spec == "ice3-car":
                np.testing.assert_allclose(p, ice3_car().static_loads(), rtol=1e-12)
        finally:
            inst.close()
    with pytest.raises(BuildError, match="vehicle = '2 axles, 2 dofs'"):
        build(tmp_path / "bad", names=["VbiLinearVehicle"], vehicle="2 axles, 2 dofs")
    with pytest.raises(BuildError, match="vehicle = 'bus'"):
        build(tmp_path / "bad", names=["VbiLinearVehicle"], vehicle="bus")


def test_the_masters_build_is_one_per_shape_and_fleet_size():
    assert ensure_vehicle_fmu(2, 4) == ensure_vehicle_fmu(2, 4)
    assert ensure_vehicle_fmu(2, 4).parent.name == "vehicle-2axles-4dofs"
    assert ensure_vehicle_fmu(2, 4, fleet=3).parent.name == "vehicle-2axles-4dofs-x3"
    with pytest.raises(BuildError, match="fleet"):
        build(ensure_vehicle_fmu(2, 4).parent.parent / "never", names=["VbiLinearVehicle"], fleet=0)
