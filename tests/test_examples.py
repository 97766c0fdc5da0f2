"""The example scenario files (examples/*.toml), each run as ``vbi-cosim run FILE --json --csv``,
against values the code under test does not compute:

* the paper's files against the presets (master.scenario.preset) run directly;
* the multi-span files' static maxima against influence lines from Clapeyron's three-moment
  equation (below), for axle loads, offsets and speed read from the TOML text with tomllib
  (not through vbi_cosim.scenario_file);
* their dynamic response against the other solver (co-simulation against monolithic), and
  against the crawl-speed limit D_d -> 1 (a load crossing at walking pace is static).
"""
import contextlib
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from vbi_cosim.cli import main
from master.fmu_system import solve_cosim
from master.solver import solve
from master.scenario import preset
from vbi_cosim.scenario_file import load_scenario
from vbi_kernels.vehicle.kinematics import SpeedLaw

from reference_beams import three_moment

if sys.version_info >= (3, 11):
    import tomllib
else:   # pragma: no cover - Python 3.10, as vbi_cosim.scenario_file
    import tomli as tomllib

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
MULTI_SPAN = ["highway_3span_iso_c.toml", "railway_10_vehicle_train.toml"]
#: the multi-axle examples (monolithic only until the vehicle FMU carries axles)
MULTI_AXLE = ["half_car.toml", "railway_10dof_train.toml"]
G = 9.81        # the examples give no g: the documented default (vbi_cosim/scenario_file.py)


def ice3_wheelsets():
    """The ice3-car preset's wheelsets (docs/vehicles.md): positions behind the first (m)
    and static loads (kg) by the lever rule: half the car body on each bogie, half of that
    and of the bogie on each of its wheelsets, plus the wheelset."""
    load = (47800.0 / 2 + 3500.0) / 2 + 1800.0
    return np.array([0.0, 2.5, 17.375, 19.875]), np.full(4, load)


def lever_axles(vehicle):
    """One body on two axles ([[vehicles]] with bodies and axles): positions (m) and static
    loads (kg) by moments about each axle."""
    (body,), (front, rear) = vehicle["bodies"], vehicle["axles"]
    base = rear["x"] - front["x"]
    share = (rear["x"] - body["x"]) / base
    return np.array([front["x"], rear["x"]]), np.array([front["mass"] + share * body["mass"],
                                                        rear["mass"] + (1 - share) * body["mass"]])


def from_toml(name):
    """What the file says, read with tomllib only: spans, EI, monitors, axle loads, offsets, v."""
    doc = tomllib.loads((EXAMPLES / name).read_text())
    bridge, speed = doc["bridge"], doc["speed"]
    spans = list(bridge["spans"]) if isinstance(bridge["spans"], list) else [bridge["spans"]]
    assert bridge.get("ends", "pinned") in ("pinned", ["pinned", "pinned"])
    assert bridge.get("left", "pinned") == bridge.get("right", "pinned") == "pinned"
    EI = bridge["EI"] if isinstance(bridge["EI"], list) else [bridge["EI"]] * len(spans)
    nodes = np.concatenate([[0.0], np.cumsum(spans)])
    monitors = bridge.get("monitors", list(0.5 * (nodes[:-1] + nodes[1:])))
    if "convoy" in doc:
        convoy = doc["convoy"]
        car = convoy["vehicle"]
        if car.get("preset") == "ice3-car":
            x, masses = ice3_wheelsets()
        elif "bodies" in car:
            x, masses = lever_axles(car)
        else:
            x, masses = np.zeros(1), np.array([car["mass"] if "mass" in car else car["M1"] + car["M2"]])
        fronts = [convoy.get("offset", 0.0) + s * convoy["spacing"] for s in range(convoy["n"])]
    else:
        (vehicle,) = doc["vehicles"]
        x, masses = lever_axles(vehicle)
        fronts = [vehicle.get("offset", 0.0)]
    offsets = np.concatenate([f + x for f in fronts])
    masses = np.tile(masses, len(fronts))
    assert speed.get("a", 0.0) == 0.0 and set(speed) <= {"v0_kmh", "a", "alpha"}
    if "alpha" in speed:    # one pinned span: omega_1 = pi^2 sqrt(EI / rhoA l^4), v = alpha omega_1 l / pi
        (l,), rhoA = spans, bridge["rhoA"]
        v = speed["alpha"] * math.pi * math.sqrt(EI[0] / rhoA) / l
    else:
        v = speed["v0_kmh"] / 3.6
    return dict(doc=doc, spans=spans, EI=EI, length=float(nodes[-1]), monitors=np.array(monitors, float),
                weights=masses * doc.get("g", G), offsets=offsets, v=v)


def static_maxima(ref, times):
    """Max over ``times`` (and the instants an axle stands on a monitor) of the static
    downward deflection and sagging moment at the monitors, for all axles on the bridge."""
    v, offsets, L = ref["v"], ref["offsets"], ref["length"]
    at_monitor = (ref["monitors"][:, None] + offsets[None, :]).ravel() / v
    t = np.unique(np.concatenate([times, at_monitor]))
    x = v * t[:, None] - offsets[None, :]                       # (K, N) axle positions
    loads = (ref["weights"][None, :] * ((x >= 0) & (x <= L))).ravel()
    W, M = three_moment(ref["spans"], ref["EI"], ("pinned", "pinned"), ref["monitors"], np.clip(x, 0, L).ravel())
    shape = (len(ref["monitors"]), *x.shape)
    return (-(W * loads).reshape(shape).sum(-1)).max(1), (M * loads).reshape(shape).sum(-1).max(1)


# -- the examples, each run once through the CLI ----------------------------------------------------
@pytest.fixture(scope="module")
def example_runs(tmp_path_factory):
    cache, folder = {}, tmp_path_factory.mktemp("examples")

    def run(name):
        if name not in cache:
            csv_path = folder / f"{name}.csv"
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                code = main(["run", str(EXAMPLES / name), "--json", "--csv", str(csv_path)])
            assert code == 0, name
            header = csv_path.read_text().split("\n", 1)[0].split(",")
            table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)   # repr floats: exact
            cols = {h: table[:, i] for i, h in enumerate(header)}
            n_mon = sum(h.startswith("w_") for h in header)
            hist = dict(t=cols["t"], w=np.array([cols[f"w_{i}"] for i in range(n_mon)]))
            cache[name] = json.loads(out.getvalue()), hist
        return cache[name]
    return run


@pytest.mark.parametrize("name", ["paper_smooth.toml", "paper_rough.toml"])
def test_paper_files_give_the_presets_numbers(example_runs, name):
    """The file through the CLI against ``preset(name, alpha)`` through solve_cosim directly:
    the same crossing, so the same numbers (measured: bit for bit; 1e-12 allows for a
    different order of the same floating-point operations)."""
    doc = tomllib.loads((EXAMPLES / name).read_text())
    data, _ = example_runs(name)
    assert data["solver"] == doc["solver"]["solver"] == "cosim"
    ref = solve_cosim(preset(doc["name"], alpha=doc["speed"]["alpha"])).summary()
    for key in ("Dd", "Dm", "min_contact_force_ratio"):
        assert data[key] == pytest.approx(ref[key], rel=1e-12, abs=0), key
    for key in ("Dd_points", "Dm_points", "static_deflection", "static_moment"):
        np.testing.assert_allclose(data[key], ref[key], rtol=1e-12, atol=0, err_msg=key)
    # no separation at alpha = 0.5 on the smooth deck; at 0.64 on the rough one (above the
    # paper's alpha ~ 0.59, docs/readings.md Roughness) the wheel leaves the deck four times and
    # comes back three times in this model: the comparisons below are not empty
    assert (len(data["separations"]), len(data["impacts"])) == ((0, 0) if "smooth" in name else (4, 3))
    assert len(data["separations"]) == len(ref["separations"]) and len(data["impacts"]) == len(ref["impacts"])
    for got, want in zip(data["separations"], ref["separations"]):
        for key in ("t_start", "t_end", "x_start", "x_end", "xi_start", "xi_end"):
            assert got[key] == pytest.approx(want[key], rel=1e-12, abs=1e-15), key
        assert got["xi_start"] == pytest.approx(got["x_start"] / doc["bridge"]["spans"][0], rel=1e-14)
    for got, want in zip(data["impacts"], ref["impacts"]):
        assert got["t"] == pytest.approx(want["t"], rel=1e-12) and got["xi"] == pytest.approx(want["xi"], rel=1e-12)


@pytest.mark.parametrize("name", MULTI_SPAN + MULTI_AXLE)
def test_multi_span_static_maxima_are_the_three_moment_equations(example_runs, name):
    """static_deflection / static_moment of the run against the three-moment equation for
    the file's axle loads, sampled at the run's own times (t from its CSV) and at the
    instants an axle stands on a monitor; and D_d at each monitor is the CSV's largest
    downward deflection over that static maximum.  Measured: 4e-16; tolerance 1e-14."""
    ref = from_toml(name)
    data, hist = example_runs(name)
    assert data["solver"] == ref["doc"]["solver"]["solver"]
    np.testing.assert_array_equal(data["monitors"], ref["monitors"])
    crossing = (ref["length"] + ref["offsets"].max()) / ref["v"]      # first entry at t = 0, last exit
    assert data["crossing_time"] == pytest.approx(crossing, rel=1e-14)
    t, w = hist["t"], hist["w"]
    on = t <= crossing * (1 + 1e-12)
    assert on.sum() >= ref["doc"]["solver"].get("steps", 0) and t[on][-1] == pytest.approx(crossing, rel=1e-12)
    sw, sM = static_maxima(ref, t[on])
    np.testing.assert_allclose(data["static_deflection"], sw, rtol=1e-14, atol=0)
    np.testing.assert_allclose(data["static_moment"], sM, rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.array(data["Dd_points"]) * sw, (-w[:, on]).max(axis=1), rtol=1e-14, atol=0)
    assert data["Dd"] == max(data["Dd_points"]) and data["Dm"] == max(data["Dm_points"])


@pytest.mark.parametrize("name", MULTI_SPAN)
def test_multi_span_cosim_equals_monolithic(example_runs, name):
    """The file's solver (through the CLI) against the other one on the same scenario.  The
    implicit coupling converges the contact forces to coupling_tol of the axle load (the
    file's 1e-9 highway, the default 1e-10 railway), so the responses agree to that order:
    measured <= 2.4e-10 (highway) and <= 1.0e-11 (railway) relative; tolerance coupling_tol."""
    tol = tomllib.loads((EXAMPLES / name).read_text())["solver"].get("coupling_tol", 1e-10)
    data, _ = example_runs(name)
    scenario, options = load_scenario(EXAMPLES / name)
    other = (solve(scenario) if options["solver"] == "cosim" else solve_cosim(scenario)).summary()
    for key in ("Dd", "Dm", "min_contact_force_ratio"):
        assert data[key] == pytest.approx(other[key], rel=tol, abs=0), key
    for key in ("Dd_points", "Dm_points"):
        np.testing.assert_allclose(data[key], other[key], rtol=tol, atol=0, err_msg=key)
    assert len(data["separations"]) == len(other["separations"]) == 0   # tyres / wheels stay on


# crawl speed (m/s), time step (s), and tolerances on |D_d - 1| (the modal truncation of the
# deflection with the file's 12 / 10 modes: measured 2.5e-3, 1.0e-3) and on 1 - min p_c/W
# (measured 4.2e-3, 3.7e-4).  Wilson-theta with rigid contact is stable only up to a step:
# the railway's 2-DOF cars diverge with 0.22 s, its 10-DOF cars (bogies in pitch on their
# wheelsets, omega ~ 66 rad/s) with 0.1 s, not with 0.05 s
CRAWL = {"highway_3span_iso_c.toml": (1.0, 0.1, 5e-3, 1e-2),
         "railway_10_vehicle_train.toml": (2.0, 0.1, 2e-3, 1e-3),
         "half_car.toml": (1.0, 0.1, 2e-3, 1e-2),
         "railway_10dof_train.toml": (2.0, 0.05, 2e-3, 1e-3)}


@pytest.mark.parametrize("name", MULTI_SPAN + MULTI_AXLE)
def test_multi_span_crawl_speed_limit(name):
    """At walking pace the dynamic response is the static one: D_d -> 1 at every monitor and
    the contact force -> the axle load (the file's bridge, vehicles and roughness; alpha =
    0.006 highway, 0.007 railway)."""
    v, h, tol_d, tol_pc = CRAWL[name]
    scenario, _ = load_scenario(EXAMPLES / name)
    scenario = scenario.with_(speed=SpeedLaw(v))
    crawl = solve(scenario.with_(steps=math.ceil(scenario.crossing_time / h)))
    np.testing.assert_allclose(crawl.Dd_points, 1.0, rtol=0, atol=tol_d)
    assert 0.0 <= 1.0 - crawl.min_contact_force_ratio < tol_pc and not crawl.separations


def test_the_large_example_agrees_between_the_solvers():
    """examples/large_3span_20_vehicles.toml (the speed benchmark's large case: 20 vehicles in
    one fleet FMU on one bridge of 20 axle slots, 50 modes), at its 2000 steps: the co-simulation's D_d,
    D_m and smallest contact force equal the monolithic solver's to the coupling tolerance.
    (Not with fewer: at 1000 steps and below Wilson-theta on rigid contact diverges here,
    in both solvers, as it did before the multi-axle code.)"""
    scenario, options = load_scenario(EXAMPLES / "large_3span_20_vehicles.toml")
    assert options["solver"] == "cosim" and len(scenario.vehicles) == 20 and scenario.n_modes == 50
    assert scenario.steps == 2000 and len(scenario.beam.spans) == 3
    mono, co = solve(scenario), solve_cosim(scenario)
    for key in ("Dd", "Dm", "min_contact_force_ratio"):
        assert getattr(co, key) == pytest.approx(getattr(mono, key), rel=1e-10), key
    assert mono.separations == co.separations == []
