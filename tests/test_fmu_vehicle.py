"""The VbiVehicle FMU through fmpy's low-level API: validation, equivalence with the
monolithic solver's vehicle part, free flight, rollback, the error contract, instances."""
import ctypes
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:   # build_fmus.py lives at the top of the repository
    sys.path.insert(0, str(ROOT))
import build_fmus  # noqa: E402
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.validation import validate_fmu
from master.fmi import fmi_value
from master.monolithic import CoupledSystem
from master.state import CONTACT
from master.solver import solve
from master.scenario import paper_scenario
from vbi_kernels.common.steppers import Stepper
from vbi_kernels.vehicle.tyre import Tyre, step_compliant_ends
from vbi_kernels.vehicle.model import Fleet, Vehicle, free_flight_exact
from vbi_kernels.common.steppers import make_stepper
from vbi_kernels.vehicle.phases import (COMPLIANT, CONTACT as RIGID, FIELDS, FLIGHT, Inputs, WheelState,
                                        communication_step, impulse)

OUTPUTS = ("p_c", "y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "x", "v", "a", "gap")
PARAMS = dict(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0, g=9.81)
LIBC = ctypes.CDLL(None)


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory):
    return build_fmus.build_one("VbiVehicle", tmp_path_factory.mktemp("fmus"), {})


@pytest.fixture(scope="module")
def unpacked(fmu_path, tmp_path_factory):
    md = read_model_description(str(fmu_path))
    return md, extract(str(fmu_path), str(tmp_path_factory.mktemp("unzipped")))


def unformat(message: bytes) -> str:
    """The slave sends its message as a printf format with no arguments ('%' as '%%')."""
    return message.decode().replace("%%", "%") if message else ""


class Vehicle_FMU:
    """One instance, variables by name, its own log records.

    fmpy's ``addLoggerProxy`` keeps ONE process-wide logger (the last one registered): with
    one per instance, every FMU's messages would go to the newest instance, and to freed
    memory once it is gone.  So this logger is called directly, without the proxy, and
    formats the message itself (``unformat``).
    """

    def __init__(self, unpacked, name="vehicle"):
        md, unzipdir = unpacked
        self.var = {v.name: v for v in md.modelVariables}
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.type = {v.name: v.type for v in md.modelVariables}
        self.records, self.raw = [], []

        def log(comp, inst, status, cat, msg):
            self.records.append((status, unformat(msg)))
            self.raw.append(msg)

        self._logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(LIBC.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(LIBC.free)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.t = 0.0

    def set(self, **values):
        for name, value in values.items():
            kind, vr = self.type[name], [self.vr[name]]
            if kind == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif kind in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(fmi_value(self.var[name], value))])
            else:
                self.fmu.setString(vr, [str(value)])

    def init(self, params=None, **inputs):
        """Initialise; the inputs are end-of-step values (input_timing = end) as the project's
        master sets them, and contact rigid (the FMU's default is compliant), unless
        ``params`` say otherwise."""
        self.fmu.setupExperiment(startTime=self.t)
        self.set(**{"input_timing": "end", "contact": "rigid", **(params or {})})
        self.fmu.enterInitializationMode()
        self.set(**inputs)
        self.fmu.exitInitializationMode()
        return self

    def get(self, *names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def outputs(self):
        return (tuple(self.get(*OUTPUTS)), self.fmu.getInteger([self.vr["in_contact"]])[0], self.error())

    def error(self):
        return self.fmu.getString([self.vr["error"]])[0].decode()

    def step(self, h, **inputs):
        self.set(**inputs)
        self.fmu.doStep(self.t, h, noSetFMUStatePriorToCurrentPoint=False)
        self.t += h

    def errors(self):
        return [m for s, m in self.records if s >= 3]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def make(unpacked):
    made = []

    def factory(params=None, name="vehicle", **inputs):
        inst = Vehicle_FMU(unpacked, name)
        made.append(inst)
        return inst.init(params, **inputs)

    yield factory
    for inst in made:
        inst.close()


# -- the model description ------------------------------------------------------------------
def test_fmpy_validation_and_capabilities(fmu_path):
    assert validate_fmu(str(fmu_path)) == []
    md = read_model_description(str(fmu_path))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    variables = {v.name: v for v in md.modelVariables}
    for name in OUTPUTS + ("in_contact", "error"):
        assert variables[name].causality == "output" and variables[name].initial == "calculated"
    for name in ("u", "ud", "udd", "mode", "P", "J"):
        assert variables[name].causality == "input"
    assert {v.name for v in md.modelVariables if v.causality == "input"} == {"u", "ud", "udd", "mode", "P", "J"}
    assert variables["mode"].type == "Enumeration" and variables["mode"].variability == "discrete"
    assert [(i.name, int(i.value)) for i in variables["mode"].declaredType.items] == [
        ("contact", 1), ("flight", 2), ("impact", 3)]
    J = variables["J"]
    assert J.type == "Real" and J.variability == "discrete" and float(J.start) == 0.0 and J.unit == "N.s"
    by_vr = [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    rates = ["u_rate", "ud_rate", "udd_rate", "P_rate"]
    assert by_vr[-14:] == ["in_contact", "J", "tension", "implausible", "dp_c_du", "dp_c_dud", "dp_c_dudd", "dp_c_dP",
                           "input_timing", *rates, "error"]        # appended: the others keep theirs
    assert all(variables[n].causality == "local" for n in rates) and md.coSimulation.canInterpolateInputs
    assert all(variables[n].type == "Integer" and variables[n].causality == "output"
               for n in ("tension", "implausible"))
    assert {v.name for v in md.modelVariables if v.causality == "parameter"} == {
        "M1", "M2", "k", "c", "g", "offset", "v0", "a0", "x0", "contact", "tyre_law", "tyre_k", "tyre_c",
        "tyre_exponent", "integrator", "theta", "substeps", "input_timing"}
    # units, ranges and choices (other FMI tools show and check them)
    units = {u.name for u in md.unitDefinitions}
    expected = {"M1": "kg", "k": "N/m", "c": "N.s/m", "g": "m/s2", "v0": "m/s", "u": "m", "ud": "m/s", "udd": "m/s2",
                "P": "N", "p_c": "N", "y1dd": "m/s2", "dp_c_du": "N/m", "dp_c_dudd": "N.s2/m", "u_rate": "m/s",
                "ud_rate": "m/s2", "udd_rate": "m/s3", "P_rate": "N/s", "J": "N.s", "tyre_c": "N.s/m"}
    assert {n: variables[n].unit for n in expected} == expected and set(expected.values()) <= units
    assert variables["tyre_k"].unit is None            # N/m or N/m^n: by the law
    assert (variables["theta"].min, variables["theta"].max) == ("1", "10") and variables["M1"].min == "0"
    for name, items in (("contact", ("rigid", "compliant")), ("tyre_law", ("linear", "hertz")),
                        ("integrator", ("wilson", "newmark")), ("input_timing", ("start", "end"))):
        assert variables[name].type == "Enumeration"
        assert tuple(i.name for i in variables[name].declaredType.items) == items
    assert {v.name for v in md.modelVariables if v.type == "String"} == {"error"}


# -- rigid contact: the monolithic solver's vehicle part, step by step ------------------------
@pytest.fixture(scope="module", params=["wilson", "newmark"])
def monolithic_history(request):
    """The coupled system stepped as master.solver does, keeping u, u', u'' and y2, p_c."""
    sc = paper_scenario(0.5, rough=True, recontact="no-impact", integrator=request.param)
    system = CoupledSystem(sc.bridge(), sc.linear_fleet(), sc.speed, sc.g)
    h = sc.crossing_time / sc.steps
    state = system.enter_and_leave(replace(system.initial_state(), t=0.0), 1e-9 * h)
    hist = [state]
    for _ in range(sc.steps):
        hist.append(system.advance(hist[-1], h))
    assert all(s.mode[0] == CONTACT for s in hist) and min(s.F[0] for s in hist) > 0   # no separation
    reference = solve(sc)                       # ... and it is the solver's own history
    _, first = np.unique(reference.t, return_index=True)
    assert np.max(np.abs(reference.y1[0][first] - [s.y1[0] for s in hist])) < 1e-14
    return sc, h, hist


def test_rigid_contact_reproduces_the_monolithic_vehicle(make, monolithic_history):
    sc, h, hist = monolithic_history
    veh = sc.vehicles[0]
    params = dict(M1=veh.M1, M2=veh.M2, k=veh.k, c=veh.c, g=sc.g, offset=veh.offset, v0=sc.speed.v0,
                  a0=sc.speed.a, x0=sc.speed.x0, integrator=sc.integrator, theta=sc.theta)
    s0 = hist[0]
    fmu = make(params, u=s0.y1[0], ud=s0.y1d[0], udd=s0.y1dd[0], mode=1)
    out = {n: [v] for n, v in zip(("y2", "p_c"), fmu.get("y2", "p_c"))}
    for prev, s in zip(hist, hist[1:]):
        fmu.t = prev.t                          # the same communication points
        fmu.step(h, u=s.y1[0], ud=s.y1d[0], udd=s.y1dd[0], mode=1)
        y2, p_c, y1, gap, x = fmu.get("y2", "p_c", "y1", "gap", "x")
        out["y2"].append(y2)
        out["p_c"].append(p_c)
        assert y1 == s.y1[0] and gap == 0.0
        assert x == pytest.approx(s.t * sc.speed.v0, rel=1e-14)
    y2_ref, pc_ref = np.array([s.y2[0] for s in hist]), np.array([s.F[0] for s in hist])
    assert np.max(np.abs(np.array(out["y2"]) - y2_ref)) <= 1e-10 * np.max(np.abs(y2_ref))
    assert np.max(np.abs(np.array(out["p_c"]) - pc_ref) / np.abs(pc_ref)) <= 1e-10
    assert fmu.errors() == []


# -- free flight ------------------------------------------------------------------------------
def fly(make, n, T, integrator):
    """Mode 2 from rest in static equilibrium on a still surface that then falls far away."""
    fmu = make(dict(PARAMS, integrator=integrator), u=0.0, ud=0.0, udd=0.0, mode=2)
    assert fmu.get("p_c")[0] == 0.0
    for _ in range(n):
        fmu.step(T / n, u=-100.0, mode=2)
    return fmu.get("y1", "y2", "p_c", "gap")


@pytest.mark.parametrize("integrator", ["wilson", "newmark"])
def test_free_flight_matches_closed_form_at_order_two(make, integrator):
    T = 0.25
    exact = np.array(free_flight_exact(Vehicle(**{k: PARAMS[k] for k in ("M1", "M2", "k", "c")}),
                                       T, 0.0, 0.0, 0.0, 0.0, PARAMS["g"]))
    errors = []
    for n in (50, 100, 200):
        y1, y2, p_c, gap = fly(make, n, T, integrator)
        assert p_c == 0.0 and gap == pytest.approx(y1 + 100.0)
        errors.append(np.max(np.abs([y1, y2] - exact)))
    order = np.polyfit(np.log([50, 100, 200]), np.log(errors), 1)[0]
    assert -2.2 < order < -1.8
    assert errors[-1] < 1e-3 * np.max(np.abs(exact))


# -- rollback ----------------------------------------------------------------------------------
def surface(t):
    return 1e-3 * math.sin(40 * t), 4e-2 * math.cos(40 * t), -1.6 * math.sin(40 * t)


def run(fmu, t0, n, h, mode=1):
    out = []
    for i in range(n):
        u, ud, udd = surface(t0 + (i + 1) * h)
        fmu.step(h, u=u, ud=ud, udd=udd, mode=mode, P=0.0)
        out.append(fmu.outputs())
    return out


@pytest.mark.parametrize("contact", ["rigid", "compliant"])
def test_rollback_is_bit_identical(make, contact):
    h = 1e-3
    fmu = make(dict(PARAMS, contact=contact), u=0.0, ud=4e-2, udd=0.0)
    run(fmu, 0.0, 10, h)
    state, t_saved = fmu.fmu.getFMUstate(), fmu.t
    first = run(fmu, t_saved, 15, h)
    fmu.fmu.setFMUstate(state)
    fmu.t = t_saved
    assert run(fmu, t_saved, 15, h) == first
    # restore the same handle again after different inputs
    fmu.fmu.setFMUstate(state)
    fmu.t = t_saved
    fmu.step(h, u=0.5, ud=3.0, udd=-7.0, mode=2, P=9.0)
    fmu.fmu.setFMUstate(state)
    fmu.t = t_saved
    assert run(fmu, t_saved, 15, h) == first
    # serialise, diverge, deserialise, restore
    blob = fmu.fmu.serializeFMUstate(state)
    fmu.fmu.freeFMUstate(state)
    run(fmu, fmu.t, 5, h)
    state2 = fmu.fmu.deSerializeFMUstate(blob)
    fmu.fmu.setFMUstate(state2)
    fmu.fmu.freeFMUstate(state2)
    fmu.t = t_saved
    assert run(fmu, t_saved, 15, h) == first
    assert fmu.errors() == []


def test_rollback_across_a_mode_switch(make):
    h = 1e-3
    fmu = make(PARAMS, u=0.0, ud=4e-2, udd=0.0, mode=1)
    run(fmu, 0.0, 5, h, mode=1)
    state, t_saved = fmu.fmu.getFMUstate(), fmu.t
    flight = run(fmu, t_saved, 10, h, mode=2)
    assert [o[1] for o in flight] == [0] * 10 and all(o[0][0] == 0.0 for o in flight)
    back = run(fmu, fmu.t, 5, h, mode=1)             # re-attached: y1 = u, p_c from eq. 1
    assert all(o[1] == 1 and o[0][10] == 0.0 for o in back)
    fmu.fmu.setFMUstate(state)
    fmu.t = t_saved
    contact = run(fmu, t_saved, 10, h, mode=1)      # the other branch from the same instant
    assert contact != flight and all(o[1] == 1 for o in contact)
    fmu.fmu.setFMUstate(state)
    fmu.t = t_saved
    assert run(fmu, t_saved, 10, h, mode=2) == flight
    assert run(fmu, fmu.t, 5, h, mode=1) == back
    fmu.fmu.freeFMUstate(state)


# -- mode switches as the monolithic solver makes them ----------------------------------------------
def test_separation_keeps_accelerations_continuous_at_zero_force(make):
    """Leaving contact re-equilibrates with the free equations: where p_c = 0 the accelerations
    do not jump (docs/readings.md, Equilibrium co-ordinates); the wheel keeps its position and
    velocity."""
    W = (PARAMS["M1"] + PARAMS["M2"]) * PARAMS["g"]
    fmu = make(PARAMS, u=0.0, ud=0.0, udd=0.0, mode=1)
    # the surface accelerates downwards until eq. 1 gives p_c = 0 at rest: u'' = -W/M1
    fmu.step(1e-3, u=0.0, ud=0.0, udd=-W / PARAMS["M1"], mode=1)
    p_c, y1dd, y2dd = fmu.get("p_c", "y1dd", "y2dd")
    before = fmu.get("y1", "y1d", "y2", "y2d")
    assert abs(p_c) < 1e-9 * W
    state = fmu.fmu.getFMUstate()
    fmu.step(1e-9, u=0.0, ud=0.0, udd=0.0, mode=2)        # a (near) instant of flight
    assert fmu.get("y1dd", "y2dd") == pytest.approx([y1dd, y2dd], rel=1e-6, abs=1e-6)
    expect = before + 1e-9 * np.array([0.0, y1dd, 0.0, y2dd])
    assert fmu.get("y1", "y1d", "y2", "y2d") == pytest.approx(expect, rel=1e-6, abs=1e-15)
    assert fmu.get("p_c")[0] == 0.0 and fmu.fmu.getInteger([fmu.vr["in_contact"]])[0] == 0
    fmu.fmu.setFMUstate(state)
    fmu.fmu.freeFMUstate(state)


def test_leaving_contact_under_load_re_equilibrates(make):
    """At rest on the deck p_c = W; switched to flight the force on the wheel falls linearly
    from W to 0 over the step (as the bridge sees it fall), so at its end the wheel's
    acceleration is the free value -W/M1 (the preload of eq. 51) and its velocity
    -W h / 2 M1, the ramp's exact integral, while its position has not moved."""
    W = (PARAMS["M1"] + PARAMS["M2"]) * PARAMS["g"]
    fmu = make(PARAMS, u=0.0, ud=0.0, udd=0.0, mode=1)
    assert fmu.get("p_c", "y1dd", "y2dd") == pytest.approx([W, 0.0, 0.0])
    fmu.step(1e-9, mode=2)
    y1, y1d, y1dd, y2dd = fmu.get("y1", "y1d", "y1dd", "y2dd")
    assert y1dd == pytest.approx(-W / PARAMS["M1"], rel=1e-6) and abs(y2dd) < 1e-3
    assert abs(y1) < 1e-15 and y1d == pytest.approx(-W / PARAMS["M1"] * 1e-9 / 2, rel=1e-9)


def test_flight_to_impact_with_no_force_continues_the_flight_exactly(make):
    """Flight -> impact keeps the accelerations, as master.solver does (the pulse starts
    at 0): with P = 0 the motion is the flight's, bit for bit."""
    a = make(PARAMS, u=0.0, ud=4e-2, mode=1, name="a")
    b = make(PARAMS, u=0.0, ud=4e-2, mode=1, name="b")
    for fmu in (a, b):
        run(fmu, 0.0, 3, 1e-3, mode=1)
        run(fmu, fmu.t, 4, 1e-3, mode=2)
    assert run(a, a.t, 6, 1e-3, mode=2) == [(o[0], 0, "") for o in run(b, b.t, 6, 1e-3, mode=3)]


def test_re_attach_takes_the_surface_motion(make):
    """Flight -> contact: y1, y1', y1'' become the surface's at the switch, p_c follows eq. 1."""
    fmu = make(PARAMS, u=0.0, ud=4e-2, mode=1)
    run(fmu, 0.0, 5, 1e-3, mode=2)
    y1_before, y1d_before, y2_before, y2d_before, y2dd_before = fmu.get("y1", "y1d", "y2", "y2d", "y2dd")
    u0, ud0, udd0 = surface(fmu.t)
    state = fmu.fmu.getFMUstate()
    fmu.step(1e-12, u=u0, ud=ud0, udd=udd0, mode=1)          # an instant of contact
    y1, y1d, y1dd, y2, y2dd, p_c = fmu.get("y1", "y1d", "y1dd", "y2", "y2dd", "p_c")
    assert (y1, y1d, y1dd) == (u0, ud0, udd0) and y2 == pytest.approx(y2_before, abs=1e-12)
    assert p_c == pytest.approx((PARAMS["M1"] + PARAMS["M2"]) * PARAMS["g"] + PARAMS["M1"] * udd0
                                + PARAMS["M2"] * y2dd, rel=1e-12)
    # the body acceleration is eq. 34's at that instant
    # the body: the limit of a vanishing Wilson step (theta 1.4) with the wheel's motion
    # taken from its flight state to the surface's over the step
    theta = 1.4
    y1_tau, y1d_tau = y1_before + theta * (u0 - y1_before), y1d_before + theta * (ud0 - y1d_before)
    y2dd_tau = (PARAMS["c"] * (y1d_tau - y2d_before) + PARAMS["k"] * (y1_tau - y2_before)) / PARAMS["M2"]
    assert y2dd == pytest.approx(y2dd_before + (y2dd_tau - y2dd_before) / theta, rel=1e-6)
    fmu.fmu.setFMUstate(state)
    fmu.fmu.freeFMUstate(state)


def test_impact_force_acts_on_the_wheel(make):
    """Mode 3: the prescribed force P (linear over the step) pushes the wheel up; p_c = P."""
    a = make(PARAMS, u=0.0, mode=2)
    b = make(PARAMS, u=0.0, mode=2, name="other")
    for fmu, P in ((a, 0.0), (b, 5e5)):
        fmu.step(1e-3, u=-1.0, mode=3, P=P)
        fmu.step(1e-3, u=-1.0, mode=3, P=P)
    assert a.get("p_c")[0] == 0.0 and b.get("p_c")[0] == 5e5
    assert b.get("y1dd")[0] - a.get("y1dd")[0] == pytest.approx(5e5 / PARAMS["M1"], rel=0.05)


def test_compliant_contact_matches_the_kernel(make):
    """Compliant: the FMU is tyre.step_compliant_ends with the end-of-step surface and the
    tyre force linear over the step from its previous value."""
    tyre = Tyre("hertz", 3e10, 1e5, 1.5)
    fleet, st, h = Fleet.of([Vehicle(PARAMS["M1"], PARAMS["M2"], PARAMS["k"], PARAMS["c"])]), Stepper.wilson(1.4), 1e-3
    fmu = make(dict(PARAMS, contact="compliant", tyre_law="hertz", tyre_k=3e10, tyre_c=1e5, tyre_exponent=1.5),
               u=0.0, ud=4e-2, udd=0.0, mode=2)
    Y, Yd = np.zeros((1, 2)), np.array([[4e-2, 0.0]])
    Y, Yd, Ydd, F = step_compliant_ends(st.consistent, 0.0, fleet, tyre, Y, Yd, Yd * 0, [0.0], [0.0], [4e-2],
                                        PARAMS["g"])
    assert fmu.get("p_c")[0] == F[0] == (PARAMS["M1"] + PARAMS["M2"]) * PARAMS["g"]
    for i in range(30):
        cur = surface((i + 1) * h)
        fmu.step(h, u=cur[0], ud=cur[1], udd=cur[2], mode=2)    # mode is ignored
        Y, Yd, Ydd, F = step_compliant_ends(st, h, fleet, tyre, Y, Yd, Ydd, F, [cur[0]], [cur[1]], PARAMS["g"])
        assert fmu.get("y1", "y2", "y1d", "y2d", "p_c") == pytest.approx([*Y[0], *Yd[0], F[0]], rel=1e-12)
        assert fmu.fmu.getInteger([fmu.vr["in_contact"]])[0] == 1
    # the deck drops away: the tyre unloads, in_contact goes to 0 and p_c to exactly 0
    fmu.step(h, u=-0.5, ud=-20.0, udd=0.0)
    fmu.step(h, u=-0.6, ud=-20.0, udd=0.0)
    assert fmu.get("p_c")[0] == 0.0 and fmu.fmu.getInteger([fmu.vr["in_contact"]])[0] == 0
    assert fmu.get("gap")[0] > 0


@pytest.mark.parametrize("integrator", ["wilson", "newmark"])
def test_compliant_contact_reproduces_the_monolithic_vehicle_through_separation(make, integrator):
    """master.monolithic's compliant (TYRE) step on the rough paper case at alpha = 0.7 with a
    stiff tyre, where the wheel leaves the deck and lands again by itself: driven with that
    run's surface history, the FMU gives its y1, y2 and tyre force at every step."""
    sc = paper_scenario(0.7, rough=True, contact="compliant", tyre=Tyre("linear", 1e10, 0.0),
                        integrator=integrator)
    system, h = sc.system(), sc.crossing_time / sc.steps
    hist = [system.enter_and_leave(replace(system.initial_state(), t=0.0), 1e-9 * h)]
    for _ in range(sc.steps):
        hist.append(system.advance(hist[-1], h))
    F_ref = np.array([s.F[0] for s in hist])
    landings = np.count_nonzero(np.diff((F_ref > 0).astype(int)) == 1)
    assert np.count_nonzero(F_ref == 0.0) > 20 and landings >= 5     # it separates and lands again
    veh = sc.vehicles[0]
    # at rest on the approach at the deck's entry level, then on the deck in an instant (a
    # very short step), as the co-simulation master puts it there
    approach = float(sc.roughness(np.array([0.0]))[0][0])
    fmu = make(dict(M1=veh.M1, M2=veh.M2, k=veh.k, c=veh.c, g=sc.g, v0=sc.speed.v0, integrator=integrator,
                    contact="compliant", tyre_law="linear", tyre_k=1e10, tyre_c=0.0), u=approach, ud=0.0)
    fmu.step(1e-12 * h, u=hist[0].u[0], ud=hist[0].ud[0])
    got = [fmu.get("y1", "y2", "p_c")]
    contact = [fmu.fmu.getInteger([fmu.vr["in_contact"]])[0]]
    for prev, s in zip(hist, hist[1:]):
        fmu.step(s.t - fmu.t, u=s.u[0], ud=s.ud[0])
        got.append(fmu.get("y1", "y2", "p_c"))
        contact.append(fmu.fmu.getInteger([fmu.vr["in_contact"]])[0])
    got = np.array(got)
    for col, name in enumerate(("y1", "y2")):
        ref = np.array([getattr(s, name)[0] for s in hist])
        assert np.max(np.abs(got[:, col] - ref)) <= 1e-10 * np.max(np.abs(ref))
    assert np.max(np.abs(got[:, 2] - F_ref)) <= 1e-10 * system.weight[0]
    assert np.array_equal(np.array(contact) == 1, F_ref > 0)
    assert fmu.errors() == []


@pytest.mark.parametrize("contact, mode", [("rigid", 1), ("rigid", 3), ("compliant", 1)])
def test_substeps_equal_smaller_communication_steps(make, contact, mode):
    """substeps = 4 over a step of 4 h is, to rounding, 4 steps of h fed with the inputs
    interpolated linearly between the step's start and end values (the FMU's documented
    input timing): in contact, in an impact phase (P ramped) and on a tyre."""
    h, n = 1e-3, 4
    params = dict(PARAMS, contact=contact)
    whole = make(dict(params, substeps=n), u=0.0, ud=4e-2, udd=0.0, mode=mode, name="whole")
    parts = make(params, u=0.0, ud=4e-2, udd=0.0, mode=mode, name="parts")

    def inputs(t):
        u, ud, udd = surface(t)
        return dict(u=u, ud=ud, udd=udd, mode=mode, P=(3e5 + 2e8 * t if mode == 3 else 0.0))

    start = inputs(0.0)
    start.update(u=0.0, ud=4e-2, udd=0.0, P=0.0)   # the values set in initialisation
    for k in range(1, 6):
        end = inputs(k * n * h)
        whole.step(n * h, **end)
        for i in range(1, n + 1):
            s = i / n
            parts.step(h, **{key: (end[key] if key == "mode" else start[key] + s * (end[key] - start[key]))
                             for key in end})
        got, want = np.array(whole.get(*OUTPUTS)), np.array(parts.get(*OUTPUTS))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        start = end


# -- the error contract --------------------------------------------------------------------------
@pytest.mark.parametrize("params, field", [
    (dict(M1=-1.0), "M1"),
    (dict(k=0.0), "k"),
    (dict(contact=3), "contact"),             # an Enumeration value that is no item
    (dict(contact="compliant", tyre_k=0.0), "tyre_k"),
    (dict(contact="compliant", tyre_k=-5.0), "tyre_k"),
    (dict(theta=0.9), "theta"),
    (dict(substeps=0), "substeps"),
    (dict(integrator=0), "integrator"),
    (dict(input_timing=7), "input_timing"),
    (dict(contact="compliant", tyre_law=3), "tyre_law"),
    (dict(v0=0.0), "v0"),
])
def test_bad_parameters_fail_initialisation_with_fmi2error(unpacked, params, field):
    fmu = Vehicle_FMU(unpacked, "bad")
    try:
        with pytest.raises(FMICallException) as info:
            fmu.init(params, u=0.0)
        assert info.value.status == 3                   # fmi2Error (fmus/guard), not Fatal
        errors = fmu.errors()
        assert len(errors) == 1 and f"parameter '{field}' = " in errors[0]
        assert f"parameter '{field}' = " in fmu.error()
        with pytest.raises(FMICallException) as info:
            fmu.step(1e-3)
        assert info.value.status == 3
        assert "refusing to step" in fmu.errors()[-1]
        assert fmu.fmu.getReal([fmu.vr["M2"]])[0] == 1.0e5     # the instance is alive
    finally:
        fmu.close()


def test_rigid_params_ignore_the_tyre(make):
    fmu = make(dict(tyre_k=-1.0, tyre_law=5), u=0.0)
    assert fmu.error() == "" and fmu.errors() == []
    fmu.step(1e-3)


@pytest.mark.parametrize("h, t, words", [
    (0.0, 0.0, ["step size 0.0"]),
    (-1e-3, 0.0, ["step size -0.001"]),
    (1e-3, 0.5, ["0.5", "0.001"]),            # wrong communication point: both times named
])
def test_bad_steps_are_errors_with_both_values(make, h, t, words):
    fmu = make(PARAMS, u=0.0)
    fmu.step(1e-3)
    with pytest.raises(FMICallException) as info:
        fmu.fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=False)
    assert info.value.status == 3
    assert all(w in fmu.errors()[-1] for w in words)
    assert fmu.error() == ""                       # not sticky: the right step still works
    fmu.step(1e-3)
    assert fmu.errors()[1:] == []


def test_bad_mode_input_is_an_error_not_a_crash(make):
    fmu = make(PARAMS, u=0.0)
    with pytest.raises(FMICallException) as info:
        fmu.step(1e-3, mode=7)
    assert info.value.status == 3 and "'mode' = 7" in fmu.error()


def test_parameter_change_after_initialisation_is_an_error(make):
    fmu = make(PARAMS, u=0.0)
    with pytest.raises(FMICallException) as info:
        fmu.set(M1=1.0)
    assert info.value.status == 3
    assert fmu.get("M1")[0] == PARAMS["M1"]
    assert fmu.errors() == ["fmi2SetReal: variable 'M1' cannot be set once initialisation has ended (to 1): "
                            "it is a fixed parameter"]
    fmu.step(1e-3)                                  # still stepping


# -- instances --------------------------------------------------------------------------------------
def test_two_instances_are_independent(make):
    light, heavy = dict(PARAMS, M2=2e4, k=2e4 * 144.0), PARAMS

    def history(fmu):
        return [o[0] for o in run(fmu, 0.0, 20, 1e-3)]

    alone_light = history(make(light, u=0.0, ud=4e-2, name="a"))
    alone_heavy = history(make(heavy, u=0.0, ud=4e-2, name="b"))
    a, b = make(light, u=0.0, ud=4e-2, name="c"), make(heavy, u=0.0, ud=4e-2, name="d")
    out_a, out_b = [], []
    for i in range(20):
        u, ud, udd = surface((i + 1) * 1e-3)
        a.step(1e-3, u=u, ud=ud, udd=udd, mode=1)
        b.step(1e-3, u=u, ud=ud, udd=udd, mode=1)
        out_a.append(tuple(a.get(*OUTPUTS)))
        out_b.append(tuple(b.get(*OUTPUTS)))
    assert out_a == alone_light and out_b == alone_heavy and out_a != out_b


def test_many_instantiate_free_cycles(unpacked):
    values = set()
    for i in range(200):
        fmu = Vehicle_FMU(unpacked, f"cycle{i}")
        fmu.init(dict(M2=1e5 + (i % 2)), u=0.0, ud=4e-2)
        fmu.step(1e-3, u=1e-4, ud=4e-2)
        values.add(float(fmu.get("y2")[0]))
        fmu.close()
    assert len(values) == 2


# -- the impulse input J (a perfectly plastic impact through the FMU) ------------------------------
def test_an_impulse_in_flight_jumps_the_wheel_velocity(make):
    """In flight an instant with J set gives y1' + J/M1 (to the instant's order), positions
    and the body's velocity unchanged; the accelerations move only by the damper's new force
    c J/M1 (1/theta of the way with Wilson, as any instant), against a twin without J.  A
    step of h with J is the kernel's impulse followed by its step (to 1e-12); J left set
    applies again, set back to 0 it does nothing."""
    M1, M2, c, J, theta = PARAMS["M1"], PARAMS["M2"], PARAMS["c"], 2.0e3, 1.4
    fmu, twin = (make(PARAMS, u=0.0, ud=0.0, udd=0.0, mode=2, name=n) for n in ("kicked", "twin"))
    for _ in range(5):
        fmu.step(1e-3, u=-1.0, mode=2)
        twin.step(1e-3, u=-1.0, mode=2)
    y1, y1d, y1dd, y2, y2d, y2dd = fmu.get("y1", "y1d", "y1dd", "y2", "y2d", "y2dd")
    tiny = 1e-9
    fmu.step(tiny, u=-1.0, mode=2, J=J)
    twin.step(tiny, u=-1.0, mode=2)
    got = dict(zip(FIELDS, fmu.get(*FIELDS)))
    ref = dict(zip(FIELDS, twin.get(*FIELDS)))
    assert got["y1d"] == pytest.approx(y1d + J / M1, rel=0, abs=1e-12 * J / M1 + 2 * abs(y1dd) * tiny)
    assert got["y1"] == pytest.approx(y1, rel=0, abs=2 * (abs(y1d) + J / M1) * tiny)
    assert (got["y2"], got["y2d"]) == pytest.approx((y2, y2d), rel=0, abs=2 * (abs(y2d) + abs(y2dd)) * tiny)
    pull = c * J / M1                                       # the damper's extra force
    assert got["y1dd"] - ref["y1dd"] == pytest.approx(-pull / (theta * M1), rel=1e-6)
    assert got["y2dd"] - ref["y2dd"] == pytest.approx(pull / (theta * M2), rel=1e-6)
    assert got["p_c"] == 0.0
    # a whole step of h with J: the kernel's impulse, then the kernel's flight step
    fleet, st, h = Fleet.of([Vehicle(PARAMS["M1"], PARAMS["M2"], PARAMS["k"], PARAMS["c"])]), Stepper.wilson(1.4), 1e-3
    state = WheelState.one(*fmu.get(*FIELDS))
    fmu.step(h, u=-1.0, mode=2, J=J)                        # still set: applied again
    want = communication_step(st, h, fleet, FLIGHT, impulse(state, fleet, J), Inputs(-1.0, 0.0, 0.0),
                              Inputs(-1.0, 0.0, 0.0), 1, None, PARAMS["g"]).floats()
    assert fmu.get(*FIELDS) == pytest.approx([want[n] for n in FIELDS], rel=1e-12, abs=1e-300)
    state = WheelState.one(*fmu.get(*FIELDS))
    fmu.step(h, u=-1.0, mode=2, J=0.0)                      # set back to 0: a plain step
    want = communication_step(st, h, fleet, FLIGHT, state, Inputs(-1.0, 0.0, 0.0), Inputs(-1.0, 0.0, 0.0), 1, None,
                              PARAMS["g"]).floats()
    assert fmu.get(*FIELDS) == pytest.approx([want[n] for n in FIELDS], rel=1e-12, abs=1e-300)
    assert fmu.errors() == []


def test_an_impulse_in_contact_still_ends_on_the_surface(make):
    """In contact the jumped wheel is carried to the surface by the step (y1, y1', y1'' = u,
    u', u''); the body feels the collocated jump.  J = 0 set explicitly changes nothing."""
    a = make(PARAMS, u=0.0, ud=4e-2, mode=1, name="a")
    b = make(PARAMS, u=0.0, ud=4e-2, mode=1, name="b")
    c = make(PARAMS, u=0.0, ud=4e-2, mode=1, name="c")
    run(a, 0.0, 3, 1e-3)
    run(b, 0.0, 3, 1e-3)
    run(c, 0.0, 3, 1e-3)
    u, ud, udd = surface(4e-3)
    a.step(1e-3, u=u, ud=ud, udd=udd, mode=1, J=5e3)
    b.step(1e-3, u=u, ud=ud, udd=udd, mode=1, J=0.0)
    c.step(1e-3, u=u, ud=ud, udd=udd, mode=1)
    assert tuple(a.get("y1", "y1d", "y1dd")) == (u, ud, udd) and a.get("gap")[0] == 0.0
    assert a.get("y2")[0] != b.get("y2")[0]
    assert b.outputs() == c.outputs()


def test_rollback_restores_the_impulse_input(make):
    h = 1e-3
    fmu = make(PARAMS, u=0.0, ud=0.0, udd=0.0, mode=2)
    run(fmu, 0.0, 2, h, mode=2)
    t_saved = fmu.t
    clean = fmu.fmu.getFMUstate()                           # J = 0
    fmu.set(J=3e3)
    kicked_state = fmu.fmu.getFMUstate()                    # J = 3e3
    kicked = run(fmu, t_saved, 3, h, mode=2)
    fmu.fmu.setFMUstate(clean)
    fmu.t = t_saved
    assert fmu.get("J")[0] == 0.0
    plain = run(fmu, t_saved, 3, h, mode=2)
    assert plain != kicked
    blob = fmu.fmu.serializeFMUstate(kicked_state)
    for state in (kicked_state, fmu.fmu.deSerializeFMUstate(blob)):
        fmu.fmu.setFMUstate(state)
        fmu.t = t_saved
        assert fmu.get("J")[0] == 3e3
        assert run(fmu, t_saved, 3, h, mode=2) == kicked
        fmu.fmu.freeFMUstate(state)
    fmu.fmu.freeFMUstate(clean)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_non_finite_impulse_is_refused_naming_the_input(make, unpacked, value):
    fmu = make(PARAMS, u=0.0, ud=4e-2, mode=1)
    run(fmu, 0.0, 2, 1e-3)
    before = fmu.outputs()
    with pytest.raises(FMICallException) as info:
        fmu.step(1e-3, J=value)
    assert info.value.status == 3
    assert f"input 'J' = {value!r}: must be finite" in fmu.error()
    assert fmu.outputs()[0] == before[0]                    # nothing moved
    with pytest.raises(FMICallException):
        fmu.step(1e-3, J=0.0)                               # stopped, like any bad input
    assert "refusing to step" in fmu.errors()[-1]
    init = Vehicle_FMU(unpacked, "bad_J")                   # set in initialisation: refused there
    try:
        with pytest.raises(FMICallException) as info:
            init.init(PARAMS, u=0.0, J=value)
        assert info.value.status == 3 and f"input 'J' = {value!r}" in init.error()
    finally:
        init.close()


SENSITIVITY = ("dp_c_du", "dp_c_dud", "dp_c_dudd", "dp_c_dP")


@pytest.mark.parametrize("contact, mode, tol", [("rigid", 1, 1e-9), ("rigid", 2, 0), ("rigid", 3, 1e-9),
                                                ("compliant", 1, 1e-7), ("hertz", 1, 1e-6)])
@pytest.mark.parametrize("substeps", [1, 3])
def test_force_sensitivity_equals_differences_of_the_fmu_with_rollback(make, contact, mode, tol, substeps):
    """dp_c/d(u, ud, udd, P) over the last step against the FMU itself: step, read them,
    roll back (setFMUstate), step again with one end input changed, difference.  Rigid
    contact, flight and impact are affine in the inputs (exact: 1e-9 relative to the
    largest entry, the difference's rounding), the linear tyre too where loaded (its
    central differences: 1e-7); Hertz is not affine (central differences of another step:
    1e-6).  0 before the first step."""
    params = dict(PARAMS, substeps=substeps, contact="rigid" if contact == "rigid" else "compliant")
    if contact != "rigid":
        params.update(tyre_law="linear" if contact == "compliant" else "hertz", tyre_k=2.45e9, tyre_c=2e4)
        if contact == "hertz":
            params["tyre_k"] = 1.2e6 / (5e-4) ** 1.5
    fmu = make(params, u=0.0, ud=4e-2, udd=0.0)
    assert list(fmu.get(*SENSITIVITY)) == [0.0] * 4
    h = 1e-3
    run(fmu, 0.0, 5, h, mode=mode)
    state, t0 = fmu.fmu.getFMUstate(), fmu.t
    end = dict(zip(("u", "ud", "udd"), surface(t0 + h)), P=2.0e5, mode=mode)
    fmu.step(h, **end)
    S = fmu.get(*SENSITIVITY)
    deltas = dict(u=1e-7, ud=1e-4, udd=1e-2, P=10.0)
    for k, name in enumerate(("u", "ud", "udd", "P")):
        forces = []
        for sign in (1, -1):
            fmu.fmu.setFMUstate(state)
            fmu.t = t0
            fmu.step(h, **{**end, name: end[name] + sign * deltas[name]})
            forces.append(fmu.get("p_c")[0])
        slope = (forces[0] - forces[1]) / (2 * deltas[name])
        assert slope == pytest.approx(S[k], rel=0, abs=tol * np.abs(S).max() + 1e-9)
    assert (S != 0).any() == (mode != 2)
    if mode == 1:
        assert S[0] > 0 and S[1] > 0      # a deck moving up presses on the wheel
    fmu.fmu.freeFMUstate(state)
    assert fmu.errors() == []


def _warnings(fmu):
    return [m for s, m in fmu.records if s == 1]


def test_tension_in_rigid_contact_is_flagged_and_warned_once_a_step_starts_from_it(make):
    """p_c < 0 in mode 1: the output 'tension' is 1 at once; the warning (naming p_c, the
    time and what to do) is logged only when the next step starts from that step still in
    contact: not after a rollback (a trial step), not once the master has switched to
    flight; once per instance."""
    h = 1e-3
    fmu = make(PARAMS, u=0.0, ud=0.0, udd=0.0)
    state = fmu.fmu.getFMUstate()
    fmu.step(h, u=-1e-4, ud=-0.1, udd=-100.0, mode=1)          # the deck drops away under the wheel
    assert fmu.get("p_c")[0] < 0 and fmu.fmu.getInteger([fmu.vr["tension"]]) == [1]
    fmu.fmu.setFMUstate(state)                                  # a trial: rolled back
    fmu.t = 0.0
    fmu.step(h, u=-1e-4, ud=-0.1, udd=-100.0, mode=1)
    fmu.step(h, u=-1e-4, ud=0.0, udd=0.0, mode=2)               # switched to flight: no word
    assert _warnings(fmu) == [] and fmu.fmu.getInteger([fmu.vr["tension"]]) == [0]
    fmu.fmu.setFMUstate(state)
    fmu.t = 0.0
    for _ in range(3):                                          # kept in contact: warned, once
        fmu.step(h, u=-1e-4, ud=-0.1, udd=-100.0, mode=1)
    warned = _warnings(fmu)
    assert len(warned) == 1 and "t = 0.001 s: rigid contact carries tension, p_c = -" in warned[0]
    assert "mode 2" in warned[0] and "'tension'" in warned[0]
    fmu.fmu.freeFMUstate(state)


def test_a_contact_force_beyond_a_hundred_axle_loads_is_flagged_and_warned(make):
    """In contact (rigid here) only: in impact p_c is the master's pulse P, which may reach
    1000 axle loads (measured at alpha = 0.85, rough, with impact matching)."""
    h = 1e-3
    fmu = make(PARAMS, u=0.0, ud=0.0, udd=0.0)
    fmu.step(h, u=0.0, ud=0.0, udd=0.0, mode=3, P=1e3 * 1226250.0)     # a hard impact pulse: plausible
    fmu.step(h, u=0.0, ud=0.0, udd=2e3, mode=1)                 # p_c ~ M1 udd = 40 axle loads: plausible
    assert fmu.fmu.getInteger([fmu.vr["implausible"]]) == [0]
    fmu.step(h, u=0.0, ud=0.0, udd=2e4, mode=1)                 # ~400: not
    assert fmu.fmu.getInteger([fmu.vr["implausible"]]) == [1] and _warnings(fmu) == []
    fmu.close()                                                 # the last step: logged at terminate
    fmu.close = lambda: None
    warned = _warnings(fmu)
    assert len(warned) == 1 and "|p_c| = " in warned[0] and "axle loads (M1 + M2) g = 1226250 N, beyond 100" in warned[0]


@pytest.mark.parametrize("contact", ["rigid", "compliant"])
def test_standard_input_timing_extrapolates_the_inputs_with_their_derivatives(make, contact):
    """input_timing = start (the default, the FMI standard): u, ud, udd, P set before
    doStep(t, h) are the values at t; over the step they go linearly to value + h rate, the
    rates set through fmi2SetRealInputDerivatives (0, held, unless set): the kernels'
    communication step from those start to those end values, to 1e-12."""
    params = dict(PARAMS, contact=contact, input_timing="start")
    if contact == "compliant":
        params.update(tyre_k=2.45e9, tyre_c=2e4)
    fmu = make(params, u=0.0, ud=4e-2, udd=0.0)
    fleet = Fleet.of([Vehicle(PARAMS["M1"], PARAMS["M2"], PARAMS["k"], PARAMS["c"])])
    stepper = make_stepper("wilson", 1.4)
    tyre = Tyre("linear", 2.45e9, 2e4) if contact == "compliant" else None
    phase = COMPLIANT if contact == "compliant" else RIGID
    state = WheelState.one(*fmu.get(*FIELDS))
    vr = [fmu.vr[n] for n in ("u", "ud", "udd", "P")]
    h, rate = 1e-3, np.zeros(4)
    for k in range(6):
        now = np.array([*surface(k * h), 0.0])
        if k in (2, 4):
            rate = np.array([0.05, -1.2, 30.0, 0.0]) * (k - 1)
            fmu.fmu.setRealInputDerivatives(vr, [1] * 4, list(rate))
        fmu.step(h, u=now[0], ud=now[1], udd=now[2], mode=1, P=0.0)
        state = communication_step(stepper, h, fleet, phase, state, Inputs(*now), Inputs(*(now + h * rate)),
                                   1, tyre, PARAMS["g"])
        got = fmu.get(*FIELDS)
        want = np.array([float(np.ravel(getattr(state, n))[0]) for n in FIELDS])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert fmu.errors() == []


def test_outputs_read_in_initialisation_mode_follow_the_parameters_set(unpacked):
    """Outputs are initial = calculated and listed as initial unknowns: read in
    initialisation mode (as libcosim does, to copy them to connected inputs) they are those
    of the parameters and inputs set so far, not the start values of the defaults (which
    once gave libcosim p_c = 1,226,250 N for a 50 t wheel instead of 1,471,500 N)."""
    fmu = Vehicle_FMU(unpacked, "init-mode")
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    assert fmu.get("p_c")[0] == pytest.approx((2.5e4 + 1e5) * 9.81, rel=1e-15)     # the defaults
    fmu.set(M1=5.0e4, x0=12.5, input_timing="end", contact="rigid")
    assert fmu.get("p_c", "x")[0] == pytest.approx(1471500.0, rel=1e-15)
    assert fmu.get("x")[0] == 12.5
    fmu.set(u=-2e-3, ud=0.01)                                   # the inputs too
    assert list(fmu.get("y1", "y1d")) == [-2e-3, 0.01]
    p_c = fmu.get("p_c")[0]                                     # + c ud: the body still, the wheel moving
    assert p_c == pytest.approx(1471500.0 + 3e5 * 0.01, rel=1e-15)
    fmu.set(M1=-1.0)                                            # a bad value: silent here ...
    assert fmu.get("p_c")[0] == p_c
    with pytest.raises(FMICallException):                       # ... named when it ends
        fmu.fmu.exitInitializationMode()
    assert "parameter 'M1' = -1.0" in fmu.error()
    fmu.fmu.freeInstance()
