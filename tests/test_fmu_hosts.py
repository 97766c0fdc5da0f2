"""Both FMUs in hosts other than our own master: libcosim (a C++ fixed-step master, run
in-process through libcosimpy), the ecos CLI (a non-Python host, from ecospy) and fmpy with
both FMUs and several instances in one process.

1. libcosim couples bridge and vehicle (compliant contact) over the paper crossing; the
   result agrees with the monolithic solver under the same contact model, and the
   difference is first order in the step, as the Jacobi exchange predicts.
2. ecos runs each FMU alone (exit code 0, the expected CSV columns, the numbers of
   fmpy.simulate_fmu to the CSV's 6 decimals) and the coupled pair from an SSP (the numbers
   of libcosim).
3. One fmpy process holds the bridge and two vehicle instances, couples them like libcosim,
   then instantiates and frees the vehicle and the bridge FMU 200 times each, alternating,
   and exits with code 0.  It runs in a subprocess (this file as a script), so a crash,
   including one in the interpreter's exit, fails the test instead of killing pytest, and the
   ~400 sys.path entries that pythonfmu adds (one per instantiate) stay out of pytest.
"""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:   # build_fmus.py lives at the top of the repository
    sys.path.insert(0, str(ROOT))
import build_fmus  # noqa: E402
from fmpy import read_model_description  # noqa: E402
from master.fmi import fmi_value  # noqa: E402
from master.solver import solve  # noqa: E402
from master.ssp import (PAPER_TYRE_DEFLECTION, component_values, connections, package,  # noqa: E402
                        paper_ssp_scenario, write_ssp)

NS = 1_000_000_000      # libcosim counts time in nanoseconds
ALPHA = 0.5             # the paper crossing: paper_scenario(0.5)
STEPS = (200, 400, 800)  # libcosim step counts over the crossing (the order study)
FINE = STEPS[-1]

# Tyre: linear, static deflection 0.5 mm: k_t = 20 (M1+M2) g / 0.01 = 2.45e9 N/m
# (master.ssp.PAPER_TYRE_DEFLECTION: the paper's cases as plain masters run them).
#
# libcosim's fixed-step master is Jacobi: every coupling variable reaches the other FMU one
# macro step late (the vehicle rides the deck surface of the previous step end, the deck
# carries the tyre force of the previous step end).  The tyre force is therefore explicit
# in the deck motion, and the wheel-on-tyre mode, which the monolithic solver integrates
# implicitly, is only integrated well while the step resolves it: omega_t h small, with
# omega_t = sqrt(k_t / M1) = 313 rad/s here (about 9 times the bridge's first frequency,
# 35.3 rad/s), so omega_t h = 0.28 at 200 steps and 0.07 at 800.  Measured: with this tyre
# all three step counts are in the asymptotic first-order range.  A stiffer tyre, 100 W/0.01
# (omega_t h = 0.62 at 200 steps), makes the 200-step coupling unstable: the lagged force
# pumps energy into the wheel, which chatters on the deck (contact force 0 in 54% of the
# steps, peaks of 12 W; D_d 7% off); the unilateral tyre keeps it bounded.  A softer one,
# 5 W/0.01, gives about the same errors (1.16e-2, 2.86e-3 at 200, 800 steps).
assert PAPER_TYRE_DEFLECTION == 0.01 / 20.0


def scenario(steps=STEPS[0]):
    """paper_scenario(0.5) with compliant contact on the linear tyre; ``steps`` per crossing."""
    return paper_ssp_scenario("paper-smooth", ALPHA, steps)


def fmu_parameters(sc):
    """(bridge, vehicle) start values of the FMUs for Scenario ``sc``, as the SSP writer
    gives them (master.ssp.component_values): the same physics and integrator as the
    monolithic solver, the standard input timing, the bridge's inputs at t0 consistent with
    the vehicle's initial outputs.  Enumerations by item name (``typed`` gives the values)."""
    values = component_values(sc)
    assert set(values) == {"bridge", "vehicle1"}
    return values["bridge"], values["vehicle1"]


def typed(fmu, values):
    """``values`` with every choice's item name replaced by its Integer value (what hosts set)."""
    var = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    return {name: fmi_value(var[name], value) for name, value in values.items()}


# (from, output, to, input): master.ssp.connections, the vehicle instance named "vehicle".
# With the FMI standard's input timing (the FMUs' default) every input is the value at the
# step's start: with Jacobi exchange the other FMU's output at the previous step end.  The
# kinematics x_1, v_1, a_1 are exact so; F_1, u, ud, udd are held over the step (libcosim
# sets no input derivatives): the first-order coupling error.
CONNECTIONS = [tuple(part.replace("vehicle1", "vehicle") for part in link) for link in connections(1)]
RECORDED = {"bridge": ("w_1", "M_1"), "vehicle": ("p_c", "y1", "x")}


def step_ns(sc, steps):
    """libcosim's step in whole nanoseconds (the monolithic step is T/steps exactly; the
    rounding, < 0.5 ns of 0.22-0.89 ms, moves the histories by ~1e-6 relative)."""
    return round(sc.crossing_time / steps * NS)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs with their choices as Integers: libcosim and ecos ignore Enumeration variables
    (test_enumerations_are_ignored_by_libcosim_and_ecos)."""
    return build_fmus.build(tmp_path_factory.mktemp("host_fmus"), axles=1, choices="integer")


# -- 1. libcosim ------------------------------------------------------------------------
def libcosim_crossing(fmus, steps, **overrides):
    """The paper crossing under libcosim's fixed-step master; histories after each step.
    ``overrides``: {"bridge": {...}, "vehicle": {...}} start values replacing the scenario's."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed: pip install -e '.[test]'")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    sc = scenario(steps)
    params = dict(zip(("bridge", "vehicle"), fmu_parameters(sc)))
    for name, values in overrides.items():
        params[name].update(values)
    params = {name: typed(fmus[ident], params[name]) for name, ident in (("bridge", "VbiBridge"),
                                                                          ("vehicle", "VbiVehicle"))}
    ex = CosimExecution.from_step_size(step_size=step_ns(sc, steps))
    index, refs = {}, {}
    for name, fmu in (("bridge", fmus["VbiBridge"]), ("vehicle", fmus["VbiVehicle"])):
        index[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name=name))
        refs[name] = {v.name.decode(): v.reference for v in ex.slave_variables(index[name])}
        for var, value in params[name].items():
            setter = (ex.string_initial_value if isinstance(value, str) else
                      ex.integer_initial_value if isinstance(value, int) else ex.real_initial_value)
            assert setter(index[name], refs[name][var], value), (name, var)
    for a, out, b, inp in CONNECTIONS:
        assert ex.connect_real_variables(index[a], refs[a][out], index[b], refs[b][inp]) is not None
    last = CosimObserver.create_last_value()
    ex.add_observer(last)
    rows, t = [], []
    for k in range(steps):
        assert ex.step(1), f"libcosim step {k + 1} failed (an FMU discarded it)"
        t.append(ex.status().current_time / NS)
        rows.append([v for name, names in RECORDED.items()
                     for v in last.last_real_values(index[name], [refs[name][n] for n in names])])
    errors = [last.last_string_values(index[name], [refs[name]["error"]])[0].decode() for name in index]
    flags = {f"{name}.{flag}": last.last_integer_values(index[name], [refs[name][flag]])[0]
             for name, flag in (("vehicle", "tension"), ("vehicle", "implausible"), ("bridge", "implausible"))}
    del ex
    out = dict(zip([n for names in RECORDED.values() for n in names], np.array(rows).T))
    return dict(out, t=np.array(t), errors=errors, h=step_ns(sc, steps) / NS, flags=flags)


@pytest.fixture(scope="module")
def crossing(fmus):
    """crossing(steps) -> (libcosim histories, monolithic Result), computed once each."""
    cache = {}

    def get(steps):
        if steps not in cache:
            cosim = libcosim_crossing(fmus, steps)
            mono = solve(scenario(steps))
            cache[steps] = (cosim, mono)
        return cache[steps]

    return get


def deviation(cosim, mono):
    """(max |w_cosim - w_mono| / max |w_mono| at mid-span over the steps, relative D_d error)."""
    _, first = np.unique(mono.t, return_index=True)   # switch instants are recorded twice
    w_mono = mono.w[0][first]
    assert len(w_mono) == len(cosim["w_1"]) + 1       # t0 plus one value per step
    history = np.max(np.abs(cosim["w_1"] - w_mono[1:])) / np.max(np.abs(w_mono))
    Dd = np.max(-cosim["w_1"]) / mono.static_w[0]    # the same static reference W l^3 / 48 EI
    return history, abs(Dd - mono.Dd) / mono.Dd


def test_libcosim_runs_the_paper_crossing(crossing):
    cosim, mono = crossing(FINE)
    assert cosim["errors"] == ["", ""]
    np.testing.assert_allclose(cosim["t"], np.arange(1, FINE + 1) * cosim["h"], rtol=0, atol=1e-12)
    sc = scenario(FINE)
    np.testing.assert_allclose(cosim["x"], sc.speed.v0 * cosim["t"], rtol=1e-12, atol=1e-12)
    assert cosim["x"][-1] == pytest.approx(sc.beam.length, rel=1e-5)   # the axle reached the far end
    weight = (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    assert 0.5 * weight < cosim["p_c"].min() < weight < cosim["p_c"].max() < 1.5 * weight   # it stays on
    assert mono.Dd > 1.4 and not mono.separations


def test_libcosim_diverging_on_rigid_contact_is_warned_naming_what_left_its_bounds(fmus, capfd):
    """Rigid contact with M1 = 50 t under libcosim's Jacobi exchange: the added-mass
    instability takes D_d to ~1e17 (measured), which once went by without a word.  Now the
    FMUs flag it and log warnings naming the quantity, its value and its bound: tension in
    rigid contact, |p_c| beyond 100 axle loads, a deflection beyond a tenth of the span;
    each once.  libcosim prints FMU messages on standard output."""
    sc = scenario(200)
    weight = (5.0e4 + sc.vehicles[0].M2) * sc.g
    cosim = libcosim_crossing(fmus, 200, vehicle=dict(contact="rigid", M1=5.0e4),
                              bridge=dict(F_1=weight))
    assert np.abs(cosim["w_1"]).max() > 100.0                  # diverged, as before (metres)
    assert cosim["errors"] == ["", ""]                          # finite: no error, but ...
    assert cosim["flags"] == {"vehicle.tension": 1, "vehicle.implausible": 1, "bridge.implausible": 1}
    logged = capfd.readouterr().out
    warnings = [line for line in logged.splitlines() if "status=warning" in line]
    assert len(warnings) == 3, logged
    for words in ("rigid contact carries tension, p_c = -", "axle loads (M1 + M2) g = 1471500 N, beyond 100",
                  "beyond 0.1 of the longest span (2.5 m)"):
        assert sum(words in line for line in warnings) == 1, (words, warnings)


def test_libcosim_agrees_with_monolithic_at_the_fine_step(crossing):
    history, Dd = deviation(*crossing(FINE))
    # measured at 800 steps (standard input timing, held over the step): history 3.30e-3,
    # D_d 2.18e-3 (relative); bounds ~1.7x that.  (With input_timing = end: 2.72e-3, 1.80e-3.)
    assert history < 5.5e-3
    assert Dd < 3.6e-3


#: the accuracy a standard master gets here: |D_d - D_d(monolithic)| <= C h, C in 1/s.
#: Measured (libcosim, input_timing = start, inputs held): 16.7, 16.5, 15.6 at 200, 400, 800
#: steps, i.e. a relative error of about 1.8 h / T over a crossing of T s (docs/other-tools.md)
ERROR_CONSTANT = 16.7


def test_libcosim_coupling_error_is_first_order(crossing):
    """Jacobi lags each coupling variable by one step: the error vs the monolithic solver
    (same contact model, integrator and step) is O(h), so 4x more steps give ~4x less.
    Measured (standard timing): history 1.72e-2, 7.00e-3, 3.30e-3; D_d 9.35e-3, 4.62e-3,
    2.18e-3 at 200, 400, 800 steps; the constant of |Delta D_d| <= C h: ERROR_CONSTANT."""
    errors = np.array([deviation(*crossing(n)) for n in STEPS])    # (steps, [history, Dd])
    for n, (_, Dd) in zip(STEPS, errors):
        cosim, mono = crossing(n)
        assert Dd * mono.Dd / cosim["h"] <= 1.05 * ERROR_CONSTANT
    for j, what in enumerate(("history", "D_d")):
        order = -np.polyfit(np.log(STEPS), np.log(errors[:, j]), 1)[0]
        assert 0.7 < order < 1.5, f"{what}: fitted order {order:.2f}, errors {errors[:, j]}"
        ratio = errors[0, j] / errors[-1, j]
        assert 4.0**0.7 < ratio < 4.0**1.5, f"{what}: 4x more steps reduced the error {ratio:.2f}x"


# -- 2. the ecos CLI -----------------------------------------------------------------------
HALF_UNIT = 0.5e-6 * (1 + 1e-9)   # ecos prints Reals with %f: rounding to 6 decimals
# ecos 0.7.2 running the coupled pair from an SSP sometimes aborts in its own teardown, after
# "Terminated." and a complete CSV ("corrupted double-linked list", SIGABRT): measured 1 to 2
# runs in 6, at this session's start revision as well.  A run counts only with exit code 0;
# such an abort is run again, up to this many times in all (docs/pitfalls.md).
ECOS_ATTEMPTS = 3
HINT_SIGSEGV = ("ecos died with SIGSEGV.  Known cause: a pythonfmu 0.7.0 FMU that imports "
                "scipy.interpolate at module level crashes the "
                "embedded interpreter in Py_FinalizeEx when ecos unloads it, after the CSV is "
                "written.  Importing make_smoothing_spline lazily, inside Profile, avoids it.")


class Ecos:
    def __init__(self, exe, env):
        self.exe, self.env = exe, env

    def run(self, target, h, stop):
        """Simulate ``target`` (an .fmu or .ssp in its folder), parameter set 'initialValues'
        if it is an SSP; returns (completed process, its log text, CSV header, CSV rows)."""
        assert stop / h >= 10 - 1e-9, "ecos dies with SIGFPE with fewer than 10 steps"
        csv = target.with_suffix(".csv")
        csv.unlink(missing_ok=True)
        cmd = [str(self.exe), "simulate", "--path", target.name, "--stepSize", repr(h), "--stopTime", repr(stop),
               "-l", "debug", "--debugLogging"]   # FMU messages appear only with both
        if target.suffix == ".ssp":
            cmd += ["--parameterSet", "initialValues"]
        for _ in range(ECOS_ATTEMPTS):
            proc = subprocess.run(cmd, cwd=target.parent, env=self.env, capture_output=True, text=True, timeout=300)
            log = proc.stdout + proc.stderr
            if not (proc.returncode == -6 and "Terminated." in proc.stdout):
                break
            csv.unlink(missing_ok=True)    # aborted in its own teardown, after a whole run: again
        assert proc.returncode == 0, (f"ecos exit code {proc.returncode}"
                                      + (f"\n{HINT_SIGSEGV}" if proc.returncode in (-11, 139) else "")
                                      + f"\n{log[-2000:]}")
        # ecos ignores FMU statuses (rc 0 on Discard): the log is where they show
        for status in ("fmi2Error", "fmi2Fatal", "fmi2Discard"):
            assert status not in log, log[-2000:]
        assert csv.is_file(), log[-2000:]
        lines = csv.read_text().splitlines()
        header = lines[0].split(", ")   # fields are separated by comma AND space
        rows = [line.split(", ") for line in lines[1:]]
        assert all(len(r) == len(header) for r in rows), "a CSV row does not match the header"
        return proc, log, header, rows


@pytest.fixture(scope="module")
def ecos(tmp_path_factory):
    """The ecos binary of ecospy, ready to run pythonfmu FMUs, or a skip that says why not."""
    ecospy = pytest.importorskip("ecospy", reason="ecospy is not installed: pip install -e '.[test]'")
    source = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not source.is_file():
        pytest.skip(f"ecospy ships no Linux ecos binary at {source}")
    exe = tmp_path_factory.mktemp("ecos_bin") / "ecos"
    shutil.copy2(source, exe)   # the wheel ships it without the exec bit; site-packages stays untouched
    exe.chmod(0o755)
    # The FMU's .so has no NEEDED entry for libpython: the host must provide the interpreter,
    # and it must be this one (its numpy/scipy); Debian's own libpython is another Python.
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    libpython = Path(libdir or "", soname or "")
    if not (libdir and soname and libpython.is_file() and ".so" in soname):
        pytest.skip(f"this Python has no shared libpython ({libpython}): ecos needs one to run pythonfmu FMUs")
    # The embedded interpreter starts from the base prefix, not the venv: give it our packages.
    env = dict(os.environ, LD_PRELOAD=str(libpython), PYTHONPATH=sysconfig.get_paths()["purelib"])
    probe = subprocess.run([str(exe), "--version"], env=env, capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        pytest.skip(f"the ecos binary cannot start (exit code {probe.returncode}): "
                    f"{(probe.stderr or probe.stdout).strip()[:300]}; it needs libtbb.so.12 "
                    f"(apt-get install libtbb12, which .ci/run does)")
    return Ecos(exe, env)


def column(header, rows, name):
    """A column of the ecos CSV by its header name, e.g. 'bridge::w_1[REAL]'."""
    assert name in header, f"{name} not among the CSV columns"
    i = header.index(name)
    values = [r[i] for r in rows]
    return np.array(values, dtype=float) if name.endswith(("[REAL]", "[INT]")) or name == "time" else values


def compare_with_fmpy(header, rows, instance, result, names, h):
    """ecos row k is the state after k steps, t = k h (ecos may write no row at the stop time)."""
    n = len(rows)
    assert n in (len(result) - 1, len(result))
    np.testing.assert_allclose(column(header, rows, "time"), result["time"][:n], rtol=0, atol=1e-9 + 1e-6 * h)
    for name in names:
        ours, theirs = column(header, rows, f"{instance}::{name}[REAL]"), result[name][:n]
        worst = np.max(np.abs(ours - theirs) - (HALF_UNIT + 4e-16 * np.abs(theirs)))
        assert worst <= 0.0, f"{name}: ecos and fmpy differ beyond the CSV's rounding by {worst:.3g}"


def test_ecos_runs_the_bridge_alone_like_fmpy(ecos, fmus, tmp_path):
    from fmpy import simulate_fmu
    # a fixed axle at x = 10 m under a constant 1e7 N (set once, never connected): deflections
    # of ~0.1 m, so the CSV's 6 decimals carry 5 digits; moments ~1e7 N m carry ~13
    values = dict(x_1=10.0, F_1=1.0e7, n_modes=6, damping=0.01, EI_1=4e10)
    h, stop = 1e-3, 0.1
    ssp = package(tmp_path / "Bridge.ssp", {"bridge": (fmus["VbiBridge"], values)})
    _, log, header, rows = ecos.run(ssp, h, stop)
    assert "Parameterset 'initialValues' applied to 1 instances" in log
    names = ("w_1", "M_1", "u_1", "ud_1", "udd_1", "mobility_1")
    for name in ("iterations", "time", "bridge::error[STR]", "bridge::n_modes[INT]", "bridge::span_1[REAL]",
                 *(f"bridge::{n}[REAL]" for n in names + ("x_1", "F_1", "monitor_x_1", "w_8"))):
        assert name in header
    assert len(rows) >= round(stop / h)
    assert set(column(header, rows, "bridge::error[STR]")) == {""}
    assert set(column(header, rows, "bridge::n_modes[INT]")) == {6.0}          # the parameter set took effect
    assert set(column(header, rows, "bridge::F_1[REAL]")) == {1.0e7}
    assert np.max(np.abs(column(header, rows, "bridge::u_1[REAL]"))) > 0.05    # big enough for 6 decimals
    result = simulate_fmu(str(fmus["VbiBridge"]), stop_time=stop, output_interval=h, start_values=values,
                          output=list(names))
    compare_with_fmpy(header, rows, "bridge", result, names, h)


def test_ecos_runs_the_vehicle_alone_like_fmpy(ecos, fmus, tmp_path):
    from fmpy import simulate_fmu
    # free flight: released at t0 from static equilibrium (mode 2), the wheel drops ~0.25 m
    values = dict(contact="rigid", mode=2, M2=8.0e4, v0=25.0, x0=-3.0)
    h, stop = 2e-3, 0.2
    ssp = package(tmp_path / "Vehicle.ssp", {"vehicle": (fmus["VbiVehicle"], values)})
    _, log, header, rows = ecos.run(ssp, h, stop)
    assert "Parameterset 'initialValues' applied to 1 instances" in log
    names = ("y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "p_c", "x", "v", "gap")
    for name in ("iterations", "time", "vehicle::error[STR]", "vehicle::mode[INT]", "vehicle::in_contact[INT]",
                 "vehicle::contact[INT]", *(f"vehicle::{n}[REAL]" for n in names + ("u", "M2"))):
        assert name in header
    assert len(rows) >= round(stop / h)
    assert set(column(header, rows, "vehicle::error[STR]")) == {""}
    assert set(column(header, rows, "vehicle::in_contact[INT]")) == {0.0}
    assert set(column(header, rows, "vehicle::contact[INT]")) == {1.0}            # rigid, by its name
    assert set(column(header, rows, "vehicle::M2[REAL]")) == {8.0e4}
    assert np.all(column(header, rows, "vehicle::p_c[REAL]") == 0.0)
    assert column(header, rows, "vehicle::y1[REAL]")[-1] < -0.2
    result = simulate_fmu(str(fmus["VbiVehicle"]), stop_time=stop, output_interval=h,
                          start_values=typed(fmus["VbiVehicle"], values), output=list(names))
    compare_with_fmpy(header, rows, "vehicle", result, names, h)
    x = column(header, rows, "vehicle::x[REAL]")
    np.testing.assert_allclose(x, -3.0 + 25.0 * column(header, rows, "time"), atol=1e-6)


def test_ecos_runs_the_coupled_pair_from_an_ssp_like_libcosim(ecos, fmus, crossing, tmp_path):
    """The paper crossing's SSP (master.ssp.write_ssp) under ecos: its master exchanges like
    libcosim's (Jacobi), so with the same step the two hosts agree to the CSV's 6 decimals
    (p_c ~1e6 N: ~13 digits); Enumerations given as Integers take effect."""
    steps = STEPS[0]
    cosim, mono = crossing(steps)
    ssp = write_ssp(tmp_path / "Vbi.ssp", scenario(steps), fmu_dir=fmus["VbiBridge"].parent)
    h = cosim["h"]   # libcosim's whole-nanosecond step, so both hosts take the same steps
    _, log, header, rows = ecos.run(ssp, h, steps * h)
    assert "Parameterset 'initialValues' applied to 2 instances" in log
    assert len(rows) >= steps
    n = min(len(rows) - 1, steps)
    for instance, name in (("bridge", "error"), ("vehicle1", "error")):
        assert set(column(header, rows, f"{instance}::{name}[STR]")) == {""}
    contact = [c for c in header if c.startswith("vehicle1::contact[")]
    assert len(contact) == 1 and set(column(header, rows, contact[0])) == {2.0}     # compliant
    np.testing.assert_allclose(column(header, rows, "time")[1:n + 1], cosim["t"][:n], rtol=0, atol=1e-6)
    for instance, name in (("vehicle1", "p_c"), ("vehicle1", "y1"), ("vehicle1", "x"), ("bridge", "w_1"),
                           ("bridge", "M_1")):
        ours, theirs = column(header, rows, f"{instance}::{name}[REAL]")[1:n + 1], cosim[name][:n]
        # rounding, plus the hosts' different float sums of the time (measured: < 1e-12 relative)
        bound = HALF_UNIT + 1e-9 * np.max(np.abs(theirs))
        assert np.max(np.abs(ours - theirs)) <= bound, (name, np.max(np.abs(ours - theirs)))
    Dd = np.max(-column(header, rows, "bridge::w_1[REAL]")) / mono.static_w[0]     # the stated accuracy
    assert abs(Dd - mono.Dd) <= 1.05 * ERROR_CONSTANT * h


# -- 3. one fmpy process: both FMUs, two vehicles, 200 cycles -------------------------------
CYCLES = 200


def fmpy_process(bridge_fmu, vehicle_fmu, steps, workdir):
    """Run in a subprocess (``python this_file.py --fmpy-process ...``); returns a dict.

    A bridge and two vehicle instances alive together: vehicle 1 coupled to the bridge as
    libcosim couples them (Jacobi, same step), vehicle 2 its twin fed the same deck surface.
    Then CYCLES x (instantiate, initialise, step, free) of the vehicle FMU and of the bridge
    FMU, alternating.  fmpy 0.3.32's freeInstance also unloads the library: an FMU2Slave
    object is never used again after it, each cycle makes a new one."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    opened = {}
    for key, path in (("bridge", bridge_fmu), ("vehicle", vehicle_fmu)):
        md = read_model_description(path)
        opened[key] = (md, extract(path, os.path.join(workdir, key)), {v.name: v for v in md.modelVariables})

    def make(key, name, values):
        md, folder, var = opened[key]
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        put(key, fmu, values)
        fmu.exitInitializationMode()
        return fmu

    def put(key, fmu, values):
        var = opened[key][2]
        for n, value in values.items():
            setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                      "String": fmu.setString}[var[n].type]
            setter([var[n].valueReference], [fmi_value(var[n], value)])

    def get(key, fmu, *names):
        var = opened[key][2]
        return fmu.getReal([var[n].valueReference for n in names])

    def error(key, fmu):
        return fmu.getString([opened[key][2]["error"].valueReference])[0].decode()

    def close(fmu):
        fmu.terminate()
        fmu.freeInstance()

    sc = scenario(steps)
    bridge_values, vehicle_values = fmu_parameters(sc)
    h_ns = step_ns(sc, steps)
    bridge = make("bridge", "bridge", bridge_values)
    one = make("vehicle", "vehicle1", vehicle_values)
    two = make("vehicle", "vehicle2", vehicle_values)
    w, pc, pc_twin = [], [], []
    for k in range(steps):
        x, v, a, p = get("vehicle", one, "x", "v", "a", "p_c")           # previous step's end
        surface = dict(zip(("u", "ud", "udd"), get("bridge", bridge, "u_1", "ud_1", "udd_1")))
        put("bridge", bridge, dict(x_1=x, v_1=v, a_1=a, F_1=p))
        put("vehicle", one, surface)
        put("vehicle", two, surface)
        t, h = k * h_ns / NS, h_ns / NS                                   # libcosim's times
        for fmu in (bridge, one, two):
            fmu.doStep(t, h)
        w.append(get("bridge", bridge, "w_1")[0])
        pc.append(get("vehicle", one, "p_c")[0])
        pc_twin.append(get("vehicle", two, "p_c")[0])
    errors = [error("bridge", bridge), error("vehicle", one), error("vehicle", two)]
    for fmu in (two, bridge, one):
        close(fmu)

    start, path_before = time.perf_counter(), len(sys.path)
    vehicle_y2, bridge_w = [], []
    for i in range(CYCLES):
        fmu = make("vehicle", f"cycle_vehicle{i}", dict(M2=1.0e5 + 1.0e3 * (i % 2), u=0.0, ud=4e-2))
        put("vehicle", fmu, dict(u=1e-4, ud=4e-2))
        fmu.doStep(0.0, 1e-3)
        vehicle_y2.append((i % 2, get("vehicle", fmu, "y2")[0]))
        close(fmu)
        md, folder, var = opened["bridge"]
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"cycle_bridge{i}")
        fmu.instantiate()
        if i % 10 == 0:   # initialising computes the modes (~50 ms): now and then
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            put("bridge", fmu, dict(n_modes=2, x_1=10.0, F_1=1.0e5))
            fmu.exitInitializationMode()
            fmu.doStep(0.0, 1e-3)
            bridge_w.append(get("bridge", fmu, "w_1")[0])
            fmu.terminate()
        fmu.freeInstance()
    return dict(w=w, pc=pc, pc_twin=pc_twin, errors=errors, vehicle_y2=vehicle_y2, bridge_w=bridge_w,
                cycle_seconds=time.perf_counter() - start, sys_path_growth=len(sys.path) - path_before)


def test_both_fmus_and_two_vehicles_in_one_fmpy_process(fmus, crossing, tmp_path):
    steps = STEPS[0]
    cmd = [sys.executable, str(Path(__file__).resolve()), "--fmpy-process", str(fmus["VbiBridge"]),
           str(fmus["VbiVehicle"]), str(steps), str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, f"exit code {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["errors"] == ["", "", ""]
    # coupled by hand through fmpy, the pair reproduces libcosim (same scheme, same times;
    # measured: 8e-16 and 3e-14 relative, the hosts' float sums of the time)
    cosim, _ = crossing(steps)
    np.testing.assert_allclose(out["w"], cosim["w_1"], rtol=0, atol=1e-11 * np.max(np.abs(cosim["w_1"])))
    np.testing.assert_allclose(out["pc"], cosim["p_c"], rtol=0, atol=1e-11 * np.max(np.abs(cosim["p_c"])))
    assert out["pc_twin"] == out["pc"]      # the second instance: its own state, the same numbers
    # the cycles: every instance computed the same as the others with its parameters
    assert len(out["vehicle_y2"]) == CYCLES and len(out["bridge_w"]) == CYCLES // 10
    by_mass = {m: {y for mm, y in out["vehicle_y2"] if mm == m} for m in (0, 1)}
    assert all(len(values) == 1 for values in by_mass.values()) and by_mass[0] != by_mass[1]
    assert len(set(out["bridge_w"])) == 1 and out["bridge_w"][0] < 0.0
    assert out["sys_path_growth"] == 2 * CYCLES   # pythonfmu: one sys.path entry per instantiate


if __name__ == "__main__" and len(sys.argv) == 6 and sys.argv[1] == "--fmpy-process":
    result = fmpy_process(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5])
    print(json.dumps(result))


# -- 4. what another tool reads from the FMU file ---------------------------------------------
def test_both_fmus_carry_metadata_documentation_licences_and_requirements(fmus):
    """What a new user's tool reads: needsExecutionTool false (PyFMI refuses "true"), this
    project's version, licence and copyright and itself as the generation tool; the FMU
    folder's README as documentation/index.html, this project's and pythonfmu's licence texts
    under licenses/, the runtime requirements (numpy, scipy) in resources/requirements.txt
    for ``pythonfmu deploy``; binaries only for the platform built (guarded) and tested here."""
    import fmpy
    from importlib import metadata
    from fmpy import read_model_description

    for name, path in fmus.items():
        md = read_model_description(str(path))
        assert md.coSimulation.needsExecutionTool is False and md.coSimulation.canInterpolateInputs is True
        assert md.version == metadata.version("vbi-cosim") and md.license == "MIT"
        assert md.copyright == "Copyright (c) 2026 the vbi-cosim developers"
        assert md.generationTool.startswith("vbi-cosim ") and "PythonFMU 0.7.0" in md.generationTool
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            folder = {"VbiBridge": "bridge", "VbiVehicle": "vehicle", "VbiLinearVehicle": "linear_vehicle"}[name]
            readme = (ROOT / "fmus" / folder / "README.md").read_text()
            page = z.read("documentation/index.html").decode()
            assert page.startswith("<!DOCTYPE html>") and readme.splitlines()[0].replace("`", "") in page.replace("`", "")
            assert z.read("licenses/LICENSE.txt") == (ROOT / "LICENSE").read_bytes()
            assert b"MIT License" in z.read("licenses/pythonfmu-LICENSE.txt")
            assert z.read("resources/requirements.txt").decode().split() == ["numpy>=1.24", "scipy>=1.10"]
            platforms = {n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2}
            assert platforms == {fmpy.platform}


def test_fmutool_check_finds_nothing(fmus, tmp_path):
    """fmu-manipulation-toolbox's checker (generic conformity and semantic checks against
    FMI 2.0) reports no warning or error on either FMU, with its choices as Enumerations (the
    standard build: units, types, bounds) or as Integers (the hosts' build)."""
    tool = Path(sys.executable).with_name("fmutool")
    if not tool.exists():
        pytest.skip("fmutool is not installed: pip install -e '.[test]'")
    for path in [*fmus.values(), *build_fmus.build(tmp_path).values()]:
        done = subprocess.run([str(tool), "-input", str(path), "-check"], capture_output=True, text=True, timeout=300)
        out = done.stdout + done.stderr
        assert done.returncode == 0, out
        assert "This FMU seems to be compliant with FMI-2.0." in out and "No semantic error" in out, out
        assert not [line for line in out.splitlines() if line.startswith(("WARNING", "ERROR"))], out


def test_libcosim_starts_from_the_initial_outputs_of_the_parameters_set(fmus, tmp_path):
    """libcosim copies the outputs it reads in initialisation mode to the connected inputs:
    with M1 = 50 t starting at x0 = 12.5 m the bridge's first step must carry
    p_c = (M1 + M2) g = 1,471,500 N at 12.5 m (it once carried the default vehicle's
    1,226,250 N at 0: a first-step deflection 4.2x off).  The same first step by hand
    through fmpy, with those inputs set explicitly, gives the same deflection."""
    from fmpy import extract
    from master.fmi import Instance

    sc = scenario(200)
    weight = (5.0e4 + sc.vehicles[0].M2) * sc.g
    cosim = libcosim_crossing(fmus, 200, vehicle=dict(M1=5.0e4, x0=12.5), bridge=dict(F_1=0.0, x_1=0.0))
    bridge, _ = fmu_parameters(sc)
    bridge.update(x_1=12.5, F_1=weight)
    inst = Instance(str(fmus["VbiBridge"]), extract(str(fmus["VbiBridge"]), str(tmp_path / "b")), "bridge")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.set({k: v for k, v in bridge.items() if not k.endswith("_1")})
        inst.fmu.enterInitializationMode()
        inst.set({k: v for k, v in bridge.items() if k.endswith("_1")})
        inst.initialised = True
        inst.fmu.exitInitializationMode()
        inst.step(0.0, cosim["h"])
        w = inst.get(["w_1"])[0]
    finally:
        inst.close()
    assert w < 0 and cosim["w_1"][0] == pytest.approx(w, rel=1e-12)


def test_the_libcosim_example_runs_as_documented(crossing, capsys):
    """examples/libcosim_pair.py (docs/other-tools.md) couples the pair in libcosim as written
    and lands within the stated C h of the monolithic solver (same tyre and step)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("libcosim_pair", ROOT / "examples" / "libcosim_pair.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    Dd = example.main(200)
    cosim, mono = crossing(200)
    assert "error '', flags {'implausible': 0}" in capsys.readouterr().out
    assert Dd == pytest.approx(np.max(-cosim["w_1"]) / mono.static_w[0], rel=1e-12)   # the test's own coupling
    assert abs(Dd - mono.Dd) <= 1.05 * ERROR_CONSTANT * cosim["h"]


# -- 4. the SSPs (master.ssp): valid SSP 1.0, run by fmpy's SSP reader and ecos ------------------
#: with separation (the paper's rough deck: the tyre leaves the deck in ~15% of the crossing)
#: the Jacobi error constant is ~15x the smooth one's, and first order only from ~1600 steps:
#: measured (fmpy's SSP reader) |Delta D_d| / h = 245, 238, 234 1/s at 3200, 6400, 12800 steps
#: (13, 37, 61, 252 at 200, 400, 800, 1600: pre-asymptotic chatter).  docs/other-tools.md.
SEPARATION_ERROR_CONSTANT = 250.0
ROUGH_STEPS = 3200


@pytest.fixture(scope="module")
def paper_ssps(fmus, tmp_path_factory):
    """{case: (scenario, .ssp, monolithic Result)} for the paper's two cases as plain masters
    run them (the Result: the same tyre and step, computed once for the tests of both hosts)."""
    folder = tmp_path_factory.mktemp("ssp")
    cases = {"paper-smooth": STEPS[0], "paper-rough": ROUGH_STEPS}
    return {name: (sc, write_ssp(folder / f"{name}.ssp", sc, fmu_dir=fmus["VbiBridge"].parent), solve(sc))
            for name, sc in ((n, paper_ssp_scenario(n, ALPHA, steps)) for n, steps in cases.items())}


def test_the_ssps_are_valid_ssp_1_0_with_integer_choices(paper_ssps):
    """SystemStructure.ssd and resources/initialValues.ssv validate against the SSP 1.0
    schemas (fmpy's copies); the components, connections and values are the scenario's,
    every choice an Integer (its item's value), no String a host could not set."""
    from fmpy.ssp.ssd import read_ssd, read_ssv, validate_tree
    from lxml import etree

    sc, ssp, _ = paper_ssps["paper-rough"]
    with zipfile.ZipFile(ssp) as z:
        assert {"SystemStructure.ssd", "resources/initialValues.ssv", "resources/VbiBridge.fmu",
                "resources/VbiVehicle.fmu"} == set(z.namelist())
        validate_tree(etree.fromstring(z.read("SystemStructure.ssd")), "SystemStructureDescription.xsd")
        validate_tree(etree.fromstring(z.read("resources/initialValues.ssv")), "SystemStructureParameterValues.xsd")
    ssd = read_ssd(str(ssp))
    components = {c.name: c for c in ssd.system.elements}
    assert set(components) == {"bridge", "vehicle1"}
    links = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert links == set(connections(1))
    bound = {p.name: (p.type, p.value) for p in components["bridge"].parameterBindings[0].parameterValues[0].parameters}
    assert bound["roughness"] == ("Integer", "2") and bound["rough_depth"][0] == "Real"      # harmonic
    assert bound["input_timing"] == ("Integer", "1") and bound["left_end"] == ("Integer", "1")
    assert float(bound["span_1"][1]) == sc.beam.spans[0] and bound["n_spans"] == ("Integer", "1")
    v = sc.vehicles[0]      # the bridge's inputs at the start: the axle at the entry, with its weight
    assert [float(bound[n][1]) for n in ("x_1", "v_1", "F_1")] == [0.0, sc.speed.v0, (v.M1 + v.M2) * sc.g]
    vehicle = {p.name: (p.type, p.value)
               for p in components["vehicle1"].parameterBindings[0].parameterValues[0].parameters}
    assert vehicle["contact"] == ("Integer", "2") and float(vehicle["tyre_k"][1]) == sc.tyre.stiffness
    flat = {p.name: (p.type, p.value) for p in read_ssv(str(ssp), resource="resources/initialValues.ssv").parameters}
    assert flat == {**{f"bridge.{n}": v for n, v in bound.items()}, **{f"vehicle1.{n}": v for n, v in vehicle.items()}}
    assert all(t in ("Real", "Integer") for t, _ in flat.values())


def _fmpy_ssp_Dd(sc, ssp):
    from fmpy.ssp.ssd import read_ssv
    from fmpy.ssp.simulation import simulate_ssp

    h = sc.crossing_time / sc.steps
    result = simulate_ssp(str(ssp), start_time=0.0, stop_time=sc.crossing_time - 1e-9 * h, step_size=h,
                          parameter_set=read_ssv(str(ssp), resource="resources/initialValues.ssv"))
    assert len(result) == sc.steps
    return np.max(-result["bridge.w_1"]), h


@pytest.mark.parametrize("case, constant", [("paper-smooth", ERROR_CONSTANT),
                                            ("paper-rough", SEPARATION_ERROR_CONSTANT)])
def test_fmpy_runs_the_paper_ssps_within_the_stated_accuracy(paper_ssps, case, constant):
    """fmpy's SSP reader (a Jacobi master) runs each SSP as written, with the parameter set it
    ships; its D_d is within C h of the monolithic solver's under the same tyre and step."""
    sc, ssp, mono = paper_ssps[case]
    lowest, h = _fmpy_ssp_Dd(sc, ssp)
    Dd = lowest / mono.static_w[0]
    assert abs(Dd - mono.Dd) <= 1.05 * constant * h, (Dd, mono.Dd, abs(Dd - mono.Dd) / h)
    assert abs(Dd - mono.Dd) > 0.3 * constant * h          # the constant is a measurement, not a loose bound


def test_a_multi_axle_scenario_as_an_ssp_runs_in_fmpy_at_first_order(tmp_path):
    """A half car on tyres as an SSP: the bridge of two axle slots and one VbiLinearVehicle
    component, each axle's force, kinematics and deck surface wired to its slot, the vehicle
    connectors listed once (v and a feed both slots).  fmpy's SSP reader (Jacobi) converges
    to the monolithic solver at first order: measured |Delta D_d| / h = 0.222 and 0.192 1/s
    at 400 and 800 steps (0.165 at 1600)."""
    from fmpy.ssp.ssd import read_ssd
    from master.scenario import Scenario, paper_scenario
    from vbi_kernels.vehicle.presets import half_car
    from vbi_kernels.vehicle.tyre import Tyre

    # its own build folder: a 2-axle bridge written into the shared one would replace the
    # 1-axle build the other tests of this module load from there
    base, errors = paper_scenario(0.3), []
    for steps in (400, 800):
        sc = Scenario(base.beam, (half_car(),), base.speed, steps=steps, contact="compliant",
                      tyre=Tyre("linear", 2e7, 0.0), recontact="no-impact")
        ssp = write_ssp(tmp_path / f"half{steps}.ssp", sc, fmu_dir=tmp_path / "fmus")
        with zipfile.ZipFile(ssp) as z:
            assert {"resources/VbiBridge.fmu", "resources/VbiLinearVehicle.fmu"} <= set(z.namelist())
        ssd = read_ssd(str(ssp))
        assert {c.name for c in ssd.system.elements} == {"bridge", "vehicle1"}
        links = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
        assert links == set(connections(1, [2])) and ("vehicle1", "p_c_2", "bridge", "F_2") in links
        lowest, h = _fmpy_ssp_Dd(sc, ssp)
        mono = solve(sc)
        errors.append(abs(lowest / mono.static_w[0] - mono.Dd) / h)
    assert 0.1 < errors[1] < errors[0] < 0.3, errors
    # two shapes of vehicle: two VbiLinearVehicle builds, each under its own name in resources/
    from vbi_kernels.vehicle.presets import three_axle_truck
    mixed = Scenario(base.beam, (half_car(), three_axle_truck(offset=12.0)), base.speed, steps=200,
                     contact="compliant", tyre=Tyre("linear", 2e7, 0.0))
    ssp = write_ssp(tmp_path / "mixed.ssp", mixed, fmu_dir=tmp_path / "fmus")
    sources = {c.name: c.source for c in read_ssd(str(ssp)).system.elements}
    assert len(set(sources.values())) == 3 and set(zipfile.ZipFile(ssp).namelist()) >= set(sources.values())
    assert ("vehicle2", "p_c_3", "bridge", "F_5") in set(connections(2, [2, 3]))
    assert _fmpy_ssp_Dd(mixed, ssp)[0] > 0


def test_ecos_runs_the_rough_paper_ssp_within_the_stated_accuracy(ecos, paper_ssps):
    """ecos runs the rough case's SSP (separation and re-contact on the tyre) from the package
    alone, parameter set initialValues, within C h of the monolithic solver."""
    sc, ssp, mono = paper_ssps["paper-rough"]
    h = sc.crossing_time / sc.steps
    _, log, header, rows = ecos.run(ssp, h, sc.crossing_time)
    assert "Parameterset 'initialValues' applied to 2 instances" in log
    Dd = np.max(-column(header, rows, "bridge::w_1[REAL]")) / mono.static_w[0]
    assert abs(Dd - mono.Dd) <= 1.05 * SEPARATION_ERROR_CONSTANT * h, (Dd, mono.Dd, abs(Dd - mono.Dd) / h)
    assert np.min(column(header, rows, "vehicle1::p_c[REAL]")) == 0.0        # it did separate


def test_libcosim_ignores_enumeration_variables(tmp_path):
    """Why the hosts' FMUs are built with --choices integer: libcosim (libcosimpy 0.0.6) lists
    no Enumeration variable of the standard build, so none could be set (ecos 0.7.2 likewise
    writes no column for them and applies no value: measured)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is not installed: pip install -e '.[test]'")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    standard = build_fmus.build(tmp_path, names=["VbiVehicle"])["VbiVehicle"]
    ex = CosimExecution.from_step_size(step_size=1_000_000)
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=str(standard), instance_name="vehicle"))
    listed = {v.name.decode() for v in ex.slave_variables(index)}
    enums = {v.name for v in read_model_description(str(standard)).modelVariables if v.type == "Enumeration"}
    assert enums == {"contact", "tyre_law", "integrator", "mode", "input_timing"}
    assert not enums & listed and {"M1", "substeps", "error"} <= listed
    del ex


def test_integer_choices_are_the_enumerations_items_in_order(fmus, tmp_path):
    """An ``integer`` build declares each choice as an Integer of min 1, max n, described item
    by item; master.fmu_parameters.CHOICES (which sets them by name) lists the standard
    build's Enumeration items in order, for both FMUs."""
    from master.fmu_parameters import CHOICES

    standard = build_fmus.build(tmp_path)
    seen = set()
    for ident in ("VbiBridge", "VbiVehicle"):
        enum = {v.name: v for v in read_model_description(str(standard[ident])).modelVariables}
        integer = {v.name: v for v in read_model_description(str(fmus[ident])).modelVariables}
        for name, v in enum.items():
            if v.type != "Enumeration":
                assert integer[name].type == v.type, name
                continue
            seen.add(name)
            items = tuple(item.name for item in v.declaredType.items)
            assert CHOICES[name] == items, name
            assert [int(item.value) for item in v.declaredType.items] == list(range(1, len(items) + 1))
            assert (integer[name].type, integer[name].min, integer[name].max) == ("Integer", "1", str(len(items)))
            assert integer[name].start == v.start
            assert all(f"{k} {item}" in integer[name].description or f"{k} ({item})" in integer[name].description
                       for k, item in enumerate(items, start=1)), integer[name].description
    assert seen == set(CHOICES)


#: the accuracy of a Jacobi master that also sets the inputs' derivatives (fmi2SetRealInputDerivatives,
#: order 1) from the last two exchanged values: |Delta D_d| / h measured 0.44, 0.34, 0.10 1/s at
#: 200, 400, 800 steps (16.70, 16.48, 15.53 without them: libcosim's ERROR_CONSTANT)
RATES_ERROR_CONSTANT = 0.5


def jacobi_crossing(fmus, steps, rates):
    """The paper crossing (scenario(steps)) under a plain Jacobi master written on fmpy
    (master.fmi.Instance: no iteration, no rollback), standard input timing; with ``rates``
    it sets every input's derivative from the last two values it exchanged.  Returns
    (D_d, monolithic Result, h)."""
    from fmpy import extract

    from master.fmi import Instance

    sc = scenario(steps)
    bridge_values, vehicle_values = fmu_parameters(sc)
    dirs = [extract(str(fmus[name])) for name in ("VbiBridge", "VbiVehicle")]
    bridge, vehicle = Instance(str(fmus["VbiBridge"]), dirs[0], "bridge"), Instance(str(fmus["VbiVehicle"]),
                                                                                  dirs[1], "vehicle")
    try:
        for inst, values in ((bridge, bridge_values), (vehicle, vehicle_values)):
            inst.fmu.setupExperiment(startTime=0.0)
            inst.set(values)
            inst.fmu.enterInitializationMode()
            inst.initialised = True
            inst.fmu.exitInitializationMode()
        h, lowest, previous = sc.crossing_time / steps, 0.0, None
        surface_vrs = [vehicle.vr[n] for n in ("u", "ud", "udd")]
        for k in range(steps):
            p_c, x, v, a = vehicle.get(["p_c", "x", "v", "a"])
            surface = bridge.get(["u_1", "ud_1", "udd_1"])
            bridge.set({"F_1": p_c, "x_1": x, "v_1": v, "a_1": a})
            vehicle.set(dict(zip(("u", "ud", "udd"), surface)))
            if rates and previous is not None:
                bridge.fmu.setRealInputDerivatives([bridge.vr["F_1"]], [1], [(p_c - previous[0]) / h])
                vehicle.fmu.setRealInputDerivatives(surface_vrs, [1, 1, 1], list((surface - previous[1]) / h))
            previous = (p_c, surface)
            bridge.step(k * h, h)
            vehicle.step(k * h, h)
            lowest = min(lowest, bridge.get(["w_1"])[0])
        assert (bridge.error(), vehicle.error()) == ("", "")
    finally:
        for inst in (bridge, vehicle):
            inst.close()
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
    mono = solve(sc)
    return -lowest / mono.static_w[0], mono, h


def test_a_jacobi_master_setting_input_derivatives_gains_an_order(fmus):
    """The FMUs' fmi2SetRealInputDerivatives in a coupled run: held inputs give libcosim's
    first-order error (ERROR_CONSTANT); extrapolating each input with the rate of its last two
    values cuts the D_d error ~40x at 200 steps and makes it fall faster than first order."""
    errors = {}
    for steps in (200, 800):
        for rates in (False, True):
            Dd, mono, h = jacobi_crossing(fmus, steps, rates)
            errors[steps, rates] = abs(Dd - mono.Dd) / h
    assert errors[200, False] == pytest.approx(ERROR_CONSTANT, rel=0.02)       # libcosim's, as measured there
    assert errors[200, True] <= RATES_ERROR_CONSTANT and errors[800, True] <= RATES_ERROR_CONSTANT
    assert errors[200, False] / errors[200, True] > 20.0
    assert errors[200, True] / errors[800, True] > 2.0                          # per h: beyond first order
