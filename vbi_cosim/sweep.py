"""Speed sweeps: many crossings of one scenario, in parallel, resumable.

    vbi-cosim sweep (--preset NAME | SCENARIO.toml) --alpha START:STOP:STEP [--recontact T ...]
                    [--solver cosim|monolithic] [--workers N] [--out DIR] [--resume] [--json]
                    [--executor process|dask --scheduler ADDRESS]
    vbi-cosim sweep --resume --out DIR          # continue the sweep in DIR as it was started

One run per (re-contact treatment, alpha).  For a preset, alpha is the paper's speed ratio
(``paper_scenario(alpha)``); for a scenario file it sets the (initial) group speed
v = alpha omega_1 L_ref / pi (``scenario.speed_from_alpha``: omega_1 the bridge's first
natural frequency, L_ref its longest span), everything else as in the file.

Execution: a pool of worker processes (``process``, default) or a dask.distributed cluster
(``dask``).  A worker keeps one CosimSystem per (vehicle count, modal slots) and moves it
from run to run with ``CosimSystem.reconfigure`` (fmi2Reset), so the FMUs are instantiated
once per worker, not once per run (an instantiation leaks: docs/pitfalls.md).

Files in ``--out DIR`` (``NAME`` is ``sweep`` for the CLI):

* ``NAME.jsonl`` -- the journal: a manifest line, then one line per finished run, appended
  and fsync'ed as each result arrives.  It is what ``--resume`` reads: the manifest is the
  sweep's settings (``spec_from_manifest``; settings given with ``--resume`` must equal
  them), runs already in it are skipped, a torn last line (a kill in mid-write) is dropped.
* ``NAME.csv`` -- the rows so far, sorted (treatment as given, then alpha), rewritten
  atomically (temporary file + os.replace) after every result.  It holds only
  deterministic columns, so a resumed sweep ends with the same file as an uninterrupted one.
* ``NAME.json`` -- the summary: manifest, status, rows with wall times, coupling
  statistics and the FMUs' warnings about the run (``fmu_warnings``, also printed by the
  CLI), written at the start and at the end.

A run the solver stops (SolverError, e.g. a coupling that does not converge) is a row
with its ``error``; a run that raises anything else (a worker lost, ...) is not recorded,
so ``--resume`` tries it again.
"""
from __future__ import annotations

import argparse
import atexit
import csv
import hashlib
import io
import json
import math
import multiprocessing
import multiprocessing.util
import os
import re
import shlex
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from concurrent.futures import Executor, ProcessPoolExecutor, as_completed

from tqdm import tqdm

from master.fmu_parameters import bridge_parameters, bridge_slots
from master.fmu_system import CosimSystem, check_cosim_scenario, modal_slots
from master.results import atomic_write, jsonable
from master.scenario import PRESETS, RECONTACT, fundamental_frequency, speed_from_alpha
from master.scenario import preset as preset_scenario
from master.solver import SOLVERS, SolverError, solve
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.kinematics import SpeedLaw

from .args import UsageError, positive_int
from .provenance import provenance
from .scenario_file import load_scenario

__all__ = ["SweepSpec", "SweepError", "parse_alpha", "build_spec", "spec_from_manifest", "run_sweep", "run_job",
           "print_warnings",
           "read_journal", "CSV_FIELDS", "add_sweep_parser", "cmd_sweep", "resume_command", "EXECUTORS"]

EXECUTORS = ("process", "dask")
CSV_FIELDS = ("alpha", "recontact", "Dd", "Dm", "min_contact_force_ratio", "n_separations", "n_impacts",
              "separations", "error")
JOURNAL_VERSION = 1
MAX_RUNS = 100_000


class SweepError(Exception):
    """A sweep that cannot start or continue as asked (the CLI prints it, exit code 2)."""


# -- the alpha range ------------------------------------------------------------------------
def parse_alpha(text: str) -> tuple:
    """'START:STOP:STEP' -> the alphas START, START+STEP, ... <= STOP (STOP included when
    the range hits it, up to rounding); each rounded to 10 decimals."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP (e.g. 0.05:1:0.05), got {text!r}")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"START, STOP and STEP must be numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise argparse.ArgumentTypeError(f"START, STOP and STEP must be finite, got {text!r}")
    if step <= 0:
        raise argparse.ArgumentTypeError(f"STEP must be > 0, got {text!r}")
    if start <= 0:
        raise argparse.ArgumentTypeError(f"START must be > 0 (alpha is a speed ratio), got {text!r}")
    if stop < start:
        raise argparse.ArgumentTypeError(f"STOP must be >= START, got {text!r}")
    count = (stop - start) / step + 1e-9 + 1   # inf when STEP is tiny against STOP - START
    if not count < MAX_RUNS + 1:
        raise argparse.ArgumentTypeError(f"{count:.0f} values: at most {MAX_RUNS}, got {text!r}")
    count = math.floor(count)
    return tuple(round(start + k * step, 10) for k in range(count))


# -- what to sweep ------------------------------------------------------------------------------
def _label(treatment) -> str:
    return treatment if isinstance(treatment, str) else ",".join(treatment)


@dataclass
class SweepSpec:
    """A sweep: where the scenario comes from, the alphas and treatments, the solver.

    ``source`` is {"preset": NAME} or {"file": PATH, "sha256": ...}; ``treatments`` a tuple
    of re-contact treatments (a string, or a tuple with one per vehicle); ``cosim`` the
    CosimSystem keywords; ``overrides`` Scenario fields applied to every run (steps,
    n_modes).  ``scenarios()`` builds every run's Scenario (and checks them)."""

    source: dict
    alphas: tuple
    treatments: tuple
    solver: str = "cosim"
    cosim: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)
    _base: object = field(default=None, repr=False, compare=False)

    def manifest(self) -> dict:
        return {"version": JOURNAL_VERSION, "source": self.source, "solver": self.solver,
                "cosim": self.cosim if self.solver == "cosim" else {}, "overrides": self.overrides,
                "treatments": [_label(t) for t in self.treatments], "alphas": [float(a) for a in self.alphas]}

    def keys(self) -> list:
        """(treatment label, alpha) of every run, in the order of the CSV."""
        return [(_label(t), float(a)) for t in self.treatments for a in self.alphas]

    def scenario(self, alpha, treatment):
        if "preset" in self.source:
            return preset_scenario(self.source["preset"], alpha=float(alpha), recontact=treatment, **self.overrides)
        return _file_scenario(self._base, float(alpha), treatment, self.overrides)


def _file_scenario(base, alpha, treatment, overrides):
    """The file's scenario at the speed of ``alpha`` (scenario.speed_from_alpha; the
    acceleration and the start kept)."""
    speed = SpeedLaw(speed_from_alpha(alpha, base.beam), base.speed.a, base.speed.x0)
    meta = {**base.meta, "alpha": alpha, "omega_1": fundamental_frequency(base.beam)}
    return base.with_(speed=speed, recontact=treatment if treatment is not None else base.recontact,
                      meta=meta, **overrides)


_COSIM_KEYS = {"scheme": "scheme", "acceleration": "acceleration", "coupling_tol": "tol", "tol": "tol",
               "max_iter": "max_iter", "allow_unstable": "allow_unstable", "vehicle_fmus": "vehicle_fmus"}


def build_spec(*, preset=None, path=None, alphas, treatments=None, solver=None, steps=None, n_modes=None,
               cosim=None) -> SweepSpec:
    """A SweepSpec from a preset name or a scenario file (vbi_cosim.scenario_file.load_scenario),
    with every run's scenario built and checked (ParameterError names a bad field)."""
    if (preset is None) == (path is None):
        raise SweepError("give a scenario: --preset NAME or SCENARIO.toml (one of them)")
    overrides = {k: v for k, v in dict(steps=steps, n_modes=n_modes).items() if v is not None}
    cosim_kw = {}
    base = None
    if preset is not None:
        if preset not in PRESETS:
            raise ParameterError("preset", preset, f"must be one of {', '.join(PRESETS)}")
        source = {"preset": preset}
        file_solver = None
    else:
        path = Path(path)
        if not path.is_file():
            raise SweepError(f"SCENARIO.toml: no such file: {path}")
        base, options = load_scenario(str(path))
        options = dict(options or {})
        file_solver = options.get("solver")
        for key, kw in _COSIM_KEYS.items():
            if options.get(key) is not None:
                cosim_kw[kw] = options[key]
        if options.get("macro_step") is not None and steps is None:
            overrides["steps"] = max(1, math.ceil(base.crossing_time / float(options["macro_step"]) - 1e-9))
        source = {"file": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    cosim_kw.update(cosim or {})
    solver = solver or file_solver or "cosim"
    if solver not in SOLVERS:
        raise ParameterError("solver", solver, f"must be one of {', '.join(SOLVERS)}")
    if treatments:
        for t in treatments:
            if isinstance(t, str) and t not in RECONTACT:
                raise ParameterError("recontact", t, f"must be one of {', '.join(RECONTACT)}")
        treatments = tuple(dict.fromkeys(tuple(t) if not isinstance(t, str) else t for t in treatments))
    else:
        treatments = ("impact",) if base is None else (base.recontact,)
    alphas = tuple(sorted(dict.fromkeys(float(a) for a in alphas)))
    if not alphas:
        raise SweepError("argument --alpha: no values")
    spec = SweepSpec(source, alphas, treatments, solver, cosim_kw, overrides, base)
    # every run's scenario, checked here so that bad input stops the sweep before it starts
    for t in treatments:
        for a in alphas:
            scenario = spec.scenario(a, t)
            if solver == "cosim":
                _check_for_cosim(scenario, cosim_kw)
    return spec


def spec_from_manifest(manifest, *, preset=None, path=None, alphas=None, treatments=None, solver=None,
                       steps=None, n_modes=None) -> SweepSpec:
    """The sweep a journal's manifest describes (``read_journal``), rebuilt by build_spec: what
    ``--resume --out DIR`` continues.  A keyword given (not None) replaces the stored value
    (the scenario is stored as a preset name or a file and its sha256), so that
    ``run_sweep(spec, DIR, resume=True)`` refuses a sweep that differs and names the fields."""
    if not isinstance(manifest, dict) or manifest.get("version") != JOURNAL_VERSION:
        version = manifest.get("version") if isinstance(manifest, dict) else None
        raise SweepError(f"argument --resume: the journal's version is {version!r}, this vbi-cosim reads "
                         f"{JOURNAL_VERSION}; choose another --out")
    if preset is None and path is None:
        preset, path = manifest["source"].get("preset"), manifest["source"].get("file")
    stored = manifest.get("overrides") or {}
    if treatments is None:
        treatments = [tuple(t.split(",")) if "," in t else t for t in manifest["treatments"]]
    return build_spec(preset=preset, path=path, alphas=manifest["alphas"] if alphas is None else alphas,
                      treatments=treatments, solver=solver or manifest["solver"],
                      steps=stored.get("steps") if steps is None else steps,
                      n_modes=stored.get("n_modes") if n_modes is None else n_modes,
                      cosim=manifest.get("cosim") or None)


def _check_for_cosim(scenario, cosim_kw):
    check_cosim_scenario(scenario, cosim_kw.get("scheme", "implicit"), cosim_kw.get("allow_unstable", False))
    bridge_parameters(scenario)          # a roughness the bridge FMU cannot take raises


# -- the worker side ------------------------------------------------------------------------------
_local = threading.local()            # one set of systems per worker thread (dask threads)
_registry = []                        # every system made in this process, closed at exit
_registry_lock = threading.Lock()
COUNTERS = {"systems": 0, "fmu_instances": 0, "reconfigures": 0}


def _close_all():
    with _registry_lock:
        systems, _registry[:] = list(_registry), []
    for system in systems:
        try:
            system.close()
        except Exception:   # noqa: BLE001 - at exit: close what can be closed
            pass


def _system_for(scenario, options):
    """This thread's CosimSystem for the scenario's vehicle count, moved to ``scenario``."""
    systems = getattr(_local, "systems", None)
    if systems is None:
        systems = _local.systems = {}
    key = (len(scenario.vehicles), modal_slots(scenario.n_modes), tuple(sorted(bridge_slots(scenario).items())),
           tuple(sorted(options.items())))
    system = systems.get(key)
    if system is not None:
        try:
            system.reconfigure(scenario)
        except BaseException:
            _forget(key)
            raise
        COUNTERS["reconfigures"] += 1
        return system, key
    system = CosimSystem(scenario, **options)    # ensure_fmus locks the build folder
    COUNTERS["systems"] += 1
    COUNTERS["fmu_instances"] += 1 + len(scenario.vehicles)
    with _registry_lock:
        if not _registry:
            atexit.register(_close_all)
            try:   # a pool worker leaves through multiprocessing's exit, not always atexit
                multiprocessing.util.Finalize(None, _close_all, exitpriority=10)
            except Exception:   # noqa: BLE001
                pass
        _registry.append(system)
    systems[key] = system
    return system, key


def _forget(key):
    """Drop a system after an unexpected failure, without touching it (an instance that
    returned fmi2Fatal must not be called again: fmus/guard/README.md)."""
    systems = getattr(_local, "systems", {})
    system = systems.pop(key, None)
    if system is not None:
        with _registry_lock:
            if system in _registry:
                _registry.remove(system)


def print_warnings(rows, file=None):
    """The runs' sanity warnings on stderr, each kind once: a warning of every run as it is;
    one of some runs (the same sentence but for its numbers) with how many and which alphas,
    the first run's sentence shown."""
    file = sys.stderr if file is None else file
    kinds = {}
    for row in rows:
        for warning in dict.fromkeys(row.get("warnings", ())):
            kinds.setdefault(re.sub(r"\d[\d.e+-]*", "#", warning), []).append((row, warning))
    for said in kinds.values():
        row, warning = said[0]
        if len(said) == len(rows) and len({w for _, w in said}) == 1 and len(rows) > 1:
            print(f"vbi-cosim: warning (every run): {warning}", file=file)
        elif len(said) == 1:
            print(f"vbi-cosim: run alpha = {row['alpha']:g}, recontact = {row['recontact']}: warning: {warning}",
                  file=file)
        else:
            alphas = sorted({float(r["alpha"]) for r, _ in said})
            print(f"vbi-cosim: warning ({len(said)} runs, alpha {alphas[0]:g} to {alphas[-1]:g}; the first: alpha = "
                  f"{row['alpha']:g}, recontact = {row['recontact']}): {warning}", file=file)


def _result_row(result) -> dict:
    return dict(Dd=result.Dd, Dm=result.Dm, min_contact_force_ratio=result.min_contact_force_ratio,
                n_separations=len(result.separations),
                separations=[[s["xi_start"], s["xi_end"]] for s in result.separations],
                n_impacts=len(result.impacts), error="")


def run_job(job: dict) -> dict:
    """One run of a sweep (in a worker): ``job`` has alpha, recontact (label), scenario,
    solver and cosim options; returns the row (deterministic fields + worker facts)."""
    scenario, solver = job["scenario"], job["solver"]
    start = time.perf_counter()
    row = dict(alpha=job["alpha"], recontact=job["recontact"])
    extra = {}
    try:
        if solver == "monolithic":
            result = solve(scenario)
        else:
            system, key = _system_for(scenario, job.get("cosim", {}))
            try:
                result = solve(scenario, system=system)
                extra["coupling"] = system.stats.summary()
            except SolverError:
                extra["coupling"] = system.stats.summary()
                raise
            except BaseException:
                _forget(key)
                raise
            finally:
                if key in getattr(_local, "systems", {}):
                    extra["fmu_warnings"] = system.end_run()    # this run's, its last step's included
        row.update(_result_row(result))
        extra["warnings"] = result.extra.get("warnings", [])
    except SolverError as exc:
        row.update(Dd=None, Dm=None, min_contact_force_ratio=None, n_separations=None, separations=[],
                   n_impacts=None, error=f"the solver stopped {exc}")
        if exc.partial is not None:
            extra["warnings"] = exc.partial.extra.get("warnings", [])
    row.update(solver=solver, wall_s=time.perf_counter() - start, worker=f"{socket.gethostname()}:{os.getpid()}",
               thread=threading.get_ident(), fmu_instances=COUNTERS["fmu_instances"],
               reconfigures=COUNTERS["reconfigures"], sys_path=len(sys.path), **extra)
    return row


# -- executors -------------------------------------------------------------------------------------
def _execute(jobs, executor, workers, scheduler):
    """Yield (job, row) or (job, exception) as the runs finish."""
    if not jobs:
        return
    if isinstance(executor, Executor):   # a pool shared by several sweeps: its workers keep their FMUs
        futures = {executor.submit(run_job, job): job for job in jobs}
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                yield futures[fut], (exc if exc is not None else fut.result())
        finally:
            for fut in futures:
                fut.cancel()
    elif executor == "inline":
        for job in jobs:
            try:
                yield job, run_job(job)
            except Exception as exc:   # noqa: BLE001 - reported, not recorded
                yield job, exc
    elif executor == "process":
        # spawn: a clean interpreter per worker (the parent may hold FMUs, threads, a dask client)
        pool = ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"))
        try:
            futures = {pool.submit(run_job, job): job for job in jobs}
            for fut in as_completed(futures):
                exc = fut.exception()
                yield futures[fut], (exc if exc is not None else fut.result())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    elif executor == "dask":
        try:   # optional: the 'dask' extra
            from distributed import Client
            from distributed import as_completed as dask_completed
        except ImportError:
            raise SweepError("argument --executor dask: needs dask.distributed, the 'dask' extra: pip install -e "
                             "'.[dask]' in the checkout (e.g. .venv/bin/pip install -e '.[dask]')") from None
        if scheduler is None:
            raise SweepError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        own = not hasattr(scheduler, "map")
        try:
            client = Client(scheduler, timeout="20s", set_as_default=False) if own else scheduler
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            futures = client.map(run_job, jobs, pure=False)
            index = {fut.key: job for fut, job in zip(futures, jobs)}
            for fut in dask_completed(futures, loop=client.loop):
                try:
                    row = fut.result()
                except Exception as exc:   # noqa: BLE001 - reported, not recorded
                    row = exc
                yield index[fut.key], row
                fut.release()
        finally:
            if own:
                client.close()
    else:
        raise SweepError(f"argument --executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}")


# -- files ------------------------------------------------------------------------------------------
def _csv_text(rows, order) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_FIELDS)
    for key in order:
        row = rows.get(key)
        if row is None:
            continue
        cells = []
        for f in CSV_FIELDS:
            value = row.get(f)
            if f == "separations":
                cells.append(json.dumps(value or []))
            elif value is None:
                cells.append("")
            else:
                cells.append(repr(value) if isinstance(value, float) else value)
        w.writerow(cells)
    return buf.getvalue()


def read_journal(path):
    """(manifest, rows) of a journal: rows keyed by (treatment, alpha), the first of a key
    kept; a torn last line is dropped (and cut from the file, so appends stay clean)."""
    path = Path(path)
    if not path.exists():
        return None, {}
    data = path.read_bytes()
    complete = data[:data.rfind(b"\n") + 1]
    if len(complete) != len(data):
        with open(path, "r+b") as fh:
            fh.truncate(len(complete))
            fh.flush()
            os.fsync(fh.fileno())
    manifest, rows = None, {}
    for n, line in enumerate(complete.splitlines()):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
        except ValueError:
            raise SweepError(f"--resume: {path} line {n + 1} is not JSON; the journal is damaged") from None
        if "manifest" in obj:
            manifest = manifest or obj["manifest"]
        elif "row" in obj:
            row = obj["row"]
            rows.setdefault((row["recontact"], float(row["alpha"])), row)
    return manifest, rows


def _encode(obj) -> bytes:
    return (json.dumps(jsonable(obj), separators=(",", ":")) + "\n").encode()


# -- the sweep ----------------------------------------------------------------------------------------
#: The manifest's fields and the command-line flags that set them (for the resume error).
_MANIFEST_FLAGS = {"source": "--preset / SCENARIO.toml", "alphas": "--alpha", "treatments": "--recontact",
                   "solver": "--solver", "overrides": "--steps / --modes", "cosim": "the file's [solver]",
                   "version": "journal version"}


def _show(field, value):
    if field == "alphas" and value:
        return f"{len(value)} value(s) {min(value):g}..{max(value):g}"
    if field == "treatments":
        return " ".join(value)
    if field == "source" and isinstance(value, dict):
        return value.get("preset") or value.get("file")
    return json.dumps(value)


def _differences(stored, given) -> str:
    """'alphas (--alpha): stored 26 value(s) 0.5..0.75, given 3 value(s) 0.5..0.7; ...'"""
    fields = sorted(k for k in set(stored) | set(given) if stored.get(k) != given.get(k))
    return "; ".join(f"{k} ({_MANIFEST_FLAGS.get(k, k)}): stored {_show(k, stored.get(k))}, "
                     f"given {_show(k, given.get(k))}" for k in fields)


def run_sweep(spec: SweepSpec, out=None, *, name="sweep", workers=2, executor="process", scheduler=None,
              resume=False, overwrite=False, progress=True, on_row=None) -> dict:
    """Run ``spec``; returns the summary (rows sorted as the CSV, ``status``, ``failed``).

    ``out`` None keeps everything in memory.  With files, an existing journal is an error
    unless ``resume`` (continue it: it must be the same sweep) or ``overwrite``.
    ``executor``: 'process' (``workers`` processes), a concurrent.futures Executor (a pool
    several sweeps share, whose workers then keep their FMU instances), 'dask' (``scheduler``: an address or a
    distributed.Client) or 'inline' (this process).

    ``on_row(key, row)``, if given, is called after each finished run is recorded (the
    journal appended, the CSV rewritten), ``key`` = (treatment label, alpha); an exception
    it raises (KeyboardInterrupt, ...) stops the sweep as an interruption does: the summary
    says 'interrupted' and ``resume`` continues from the rows recorded."""
    start = time.perf_counter()
    manifest = spec.manifest()
    order = spec.keys()
    rows, journal = {}, None
    paths = {}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = {kind: out / f"{name}.{kind}" for kind in ("csv", "jsonl", "json")}
        old_manifest, old_rows = read_journal(paths["jsonl"]) if paths["jsonl"].exists() else (None, {})
        if old_manifest is not None and not (resume or overwrite):
            raise SweepError(f"argument --out: {out} already holds a sweep ({paths['jsonl'].name}); continue it "
                             f"with: vbi-cosim sweep --resume --out {shlex.quote(str(out))}, or choose another --out")
        if resume and old_manifest is not None:
            if old_manifest != manifest:
                raise SweepError(f"argument --resume: {paths['jsonl']} holds another sweep, differs in "
                                 f"{_differences(old_manifest, manifest)}; continue it with: vbi-cosim sweep "
                                 f"--resume --out {shlex.quote(str(out))}")
            wanted = set(order)
            rows = {k: v for k, v in old_rows.items() if k in wanted}
        else:
            atomic_write(paths["jsonl"], _encode({"manifest": manifest}))
            for p in (paths["csv"], paths["json"]):
                if p.exists():
                    p.unlink()
        journal = open(paths["jsonl"], "ab")
        atomic_write(paths["csv"], _csv_text(rows, order).encode())
        _write_summary(paths, manifest, rows, order, "running", [], 0.0)
    todo = [k for k in order if k not in rows]
    by_label = {_label(t): t for t in spec.treatments}
    jobs = [dict(alpha=a, recontact=label, scenario=spec.scenario(a, by_label[label]), solver=spec.solver,
                 cosim=spec.cosim) for label, a in todo]
    failed = []
    bar = None
    if progress:
        bar = tqdm(total=len(order), initial=len(order) - len(todo), file=sys.stderr, desc="sweep",
                   unit="run", leave=False, dynamic_ncols=True)
    status = "running"
    results = _execute(jobs, executor, workers, scheduler)
    try:
        for job, row in results:
            key = (job["recontact"], float(job["alpha"]))
            if isinstance(row, BaseException):
                failed.append(dict(alpha=key[1], recontact=key[0], error=f"{type(row).__name__}: {row}"))
            else:
                line = _encode({"row": row})
                row = json.loads(line)["row"]         # exactly what a resume would read
                if journal is not None:
                    journal.write(line)
                    journal.flush()
                    os.fsync(journal.fileno())
                rows[key] = row
                if out is not None:
                    atomic_write(paths["csv"], _csv_text(rows, order).encode())
                if on_row is not None:
                    on_row(key, row)
            if bar is not None:
                bar.update(1)
        status = "complete" if not failed else "incomplete"
    finally:
        results.close()              # the pool shut down (runs under way finish, the rest cancelled)
        if bar is not None:
            bar.close()
        if journal is not None:
            journal.close()
        if out is not None:
            _write_summary(paths, manifest, rows, order, status if status != "running" else "interrupted",
                           failed, time.perf_counter() - start)
    summary = _summary(manifest, rows, order, status, failed, time.perf_counter() - start)
    summary["files"] = [str(p) for p in paths.values()]
    return summary


def _summary(manifest, rows, order, status, failed, wall):
    done = [rows[k] for k in order if k in rows]
    return {"manifest": manifest, "status": status, "n_runs": len(order), "n_done": len(done),
            "n_solver_errors": sum(1 for r in done if r.get("error")), "failed": failed, "wall_s": wall,
            "rows": done, "provenance": provenance({"name": manifest["solver"], **manifest["cosim"]},
                                                   source=manifest["source"], overrides=manifest["overrides"])}


def _write_summary(paths, manifest, rows, order, status, failed, wall):
    summary = _summary(manifest, rows, order, status, failed, wall)
    summary["files"] = [str(p) for p in paths.values()]
    atomic_write(paths["json"], (json.dumps(summary, indent=1) + "\n").encode())


# -- command line -----------------------------------------------------------------------------------------
def add_sweep_parser(sub):
    """The ``sweep`` subcommand on the CLI's subparsers."""
    p = sub.add_parser(
        "sweep", help="a speed sweep: one crossing per alpha (and re-contact treatment), parallel, resumable",
        description="Run one crossing per alpha in START:STOP:STEP (and per --recontact treatment) in parallel; "
        "results are appended to DIR/sweep.csv (sorted by treatment, then alpha), DIR/sweep.jsonl (journal, "
        "read by --resume) and DIR/sweep.json (summary).  With --preset, alpha is the paper's speed ratio "
        "v pi/(omega_1 l); with SCENARIO.toml it sets the group's (initial) speed v = alpha omega_1 L / pi, "
        "omega_1 being the bridge's first natural frequency and L its longest span (put the file before "
        "--recontact).  'vbi-cosim sweep --resume --out DIR' continues the sweep in DIR as it was started "
        "(the journal holds its settings); settings given with --resume must be the stored ones.  "
        "Exit code 0: all runs done; 1: a run failed or the solver stopped one (its row has "
        "the error; runs that failed otherwise are retried by --resume); 2: bad input; 130: interrupted.")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml", help="a scenario file (instead of --preset)")
    p.add_argument("--preset", choices=PRESETS, default=None,
                   help=f"a preset scenario ({', '.join(PRESETS)}), instead of SCENARIO.toml")
    p.add_argument("--alpha", type=parse_alpha, default=None, metavar="START:STOP:STEP",
                   help="speed ratios START, START+STEP, ... up to STOP (inclusive), e.g. 0.05:1:0.05 "
                   "(required, except with --resume)")
    p.add_argument("--recontact", choices=RECONTACT, nargs="+", default=None, metavar="T",
                   help=f"re-contact treatment(s), one run per alpha each ({', '.join(RECONTACT)}; "
                   "default: the scenario's, 'impact' for a preset)")
    p.add_argument("--solver", choices=SOLVERS, default=None,
                   help="cosim (FMUs, reused between runs; default) or monolithic")
    p.add_argument("--steps", type=positive_int, default=None, help="time steps over each crossing")
    p.add_argument("--modes", type=positive_int, default=None, help="bridge modes")
    p.add_argument("--workers", dest="sweep_workers", type=positive_int, default=None, metavar="N",
                   help="worker processes of --executor process (default 2)")
    p.add_argument("--out", dest="sweep_out", default="sweep", metavar="DIR",
                   help="output folder (default sweep/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR (its settings from DIR/sweep.jsonl): runs already done are "
                   "skipped")
    p.add_argument("--json", action="store_true", help="print the summary (all rows) as JSON")
    p.add_argument("--executor", choices=EXECUTORS, default="process",
                   help="process (a local process pool, default) or dask (a dask.distributed cluster)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address for --executor dask (e.g. tcp://127.0.0.1:8786)")
    return p


def resume_command(out) -> str:
    """The command that continues the sweep in ``out``, as printed after an interruption."""
    return f"vbi-cosim sweep --resume --out {shlex.quote(str(out))}"


def cmd_sweep(args, *, on_row=None) -> int:
    """``vbi-cosim sweep``; ``on_row`` as in run_sweep."""
    if args.scenario is not None and args.preset is not None:
        raise UsageError("give --preset NAME or SCENARIO.toml, not both")
    if args.executor == "dask" and not args.scheduler:
        raise UsageError("argument --scheduler: --executor dask needs --scheduler ADDRESS")
    if args.executor != "dask" and args.scheduler:
        raise UsageError(f"argument --scheduler {args.scheduler}: only with --executor dask")
    out = args.sweep_out
    journal = Path(out) / "sweep.jsonl"
    given = dict(preset=args.preset, path=args.scenario, alphas=args.alpha, treatments=args.recontact,
                 solver=args.solver, steps=args.steps, n_modes=args.modes)
    try:
        manifest = read_journal(journal)[0] if args.resume else None
        if manifest is not None:
            spec = spec_from_manifest(manifest, **given)
        else:
            if args.scenario is None and args.preset is None:
                raise UsageError("give a scenario: --preset NAME or SCENARIO.toml" + (
                    f" (--resume: {journal} holds no sweep to continue)" if args.resume else ""))
            if args.alpha is None:
                raise UsageError("argument --alpha: required, START:STOP:STEP (e.g. 0.05:1:0.05)" + (
                    f" (--resume: {journal} holds no sweep to continue)" if args.resume else ""))
            spec = build_spec(**given)
        summary = run_sweep(spec, out, workers=args.sweep_workers or 2, executor=args.executor,
                            scheduler=args.scheduler, resume=args.resume, on_row=on_row)
    except SweepError as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        if journal.exists():
            print(f"vbi-cosim: sweep interrupted; continue it with: {resume_command(out)}", file=sys.stderr)
        else:
            print("vbi-cosim: sweep interrupted before it started", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{'alpha':>8} {'recontact':>10} {'D_d':>8} {'D_m':>8} {'min pc/W':>9} {'sep':>4}")
        for row in summary["rows"]:
            if row.get("error"):
                print(f"{row['alpha']:8.4g} {row['recontact']:>10}  {row['error']}")
            else:
                print(f"{row['alpha']:8.4g} {row['recontact']:>10} {row['Dd']:8.4f} {row['Dm']:8.4f} "
                      f"{row['min_contact_force_ratio']:9.4f} {row['n_separations']:4d}")
        print(f"{summary['n_done']}/{summary['n_runs']} runs in {summary['wall_s']:.1f} s; "
              f"files in {os.path.join(out, '')}", file=sys.stderr)
    print_warnings(summary["rows"])
    for row in summary["rows"]:
        for warning in row.get("fmu_warnings", ()):
            print(f"vbi-cosim: run alpha = {row['alpha']:g}, recontact = {row['recontact']}: warning from FMU "
                  f"{warning}", file=sys.stderr)
    for f in summary["failed"]:
        print(f"vbi-cosim: run alpha = {f['alpha']:g}, recontact = {f['recontact']} failed: {f['error']}",
              file=sys.stderr)
    if summary["failed"]:
        print(f"vbi-cosim: {len(summary['failed'])} run(s) not done; retry them with: {resume_command(out)}",
              file=sys.stderr)
        return 1
    return 1 if summary["n_solver_errors"] else 0
