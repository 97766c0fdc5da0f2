"""``vbi-cosim`` with no arguments: the paper's numerical example (section 3).

Sweeps behind Figs. 5-8 (smooth 0 < alpha <= 1, rough 0 < alpha <= 0.5) and Figs. 13-16
(rough, 0.5 <= alpha <= 0.75 under 'ignore', 'no-impact' and 'impact'), the histories of
Figs. 10-11 and the velocity distribution of Fig. 12 (alpha = 0.64).  Writes one CSV per
sweep, a JSON summary and PNG figures into the output folder.
"""
from __future__ import annotations

import contextlib
import csv
import io
import multiprocessing
import json
import os
import time

from concurrent.futures import ProcessPoolExecutor

import numpy as np

from master.fmu_system import solve_cosim
from master.solver import solve
from master.results import atomic_write, describe, jsonable
from master.scenario import paper_scenario
from vbi_kernels.bridge.moving_force import moving_force_amplification

from .figures import draw_all, read_results
from .provenance import provenance
from .report import REPORT_NAME, write_report
from . import sweep as sweeps

__all__ = ["reproduce", "SWEEPS", "QUICK_SWEEPS"]

#: finer where the curves turn (alpha 0.1 .. 0.3: the dip of D_d and D_m near 0.2)
_LOW_SPEEDS = np.round(np.r_[np.arange(0.05, 0.3, 0.025), np.arange(0.3, 1.0001, 0.05)], 4)
SWEEPS = {   # name: (rough, alphas, treatments)
    "fig05-08_smooth": (False, _LOW_SPEEDS, ("ignore",)),
    "fig07-08_rough": (True, _LOW_SPEEDS[_LOW_SPEEDS <= 0.5001], ("ignore",)),
    "fig13-16_rough": (True, np.round(np.arange(0.50, 0.7501, 0.01), 4), ("ignore", "no-impact", "impact")),
}
#: A coarse grid with every figure's features (separation, impacts): ``vbi-cosim --quick``.
QUICK_SWEEPS = {
    "fig05-08_smooth": (False, np.array([0.3, 0.6, 0.9]), ("ignore",)),
    "fig07-08_rough": (True, np.array([0.2, 0.4]), ("ignore",)),
    "fig13-16_rough": (True, np.array([0.55, 0.64, 0.7]), ("ignore", "no-impact", "impact")),
}
HISTORY_ALPHA = 0.64
#: the converged reference curves of Figs. 5-8: the monolithic solver with five times the
#: paper's modes and eight times its steps, on the same grid (``quick``: fewer)
REFERENCE = dict(n_modes=40, steps=1600)
QUICK_REFERENCE = dict(n_modes=16, steps=400)
#: the separation onset against the time step (Fig. 17, a finding of this project: at
#: converged steps the rough deck separates near x/l = 0.91 for alpha 0.48-0.49, which the
#: paper's 200 steps miss); rough deck, no-impact
ONSET = (np.round(np.arange(0.46, 0.5201, 0.01), 4), (200, 400, 800, 1600))
QUICK_ONSET = (np.array([0.48, 0.49]), (200, 400))
#: the moving-force curve's series (vbi_kernels.bridge.moving_force): enough for a figure
MOVING_FORCE = dict(n_terms=1001, samples=2001)


ROW_FIELDS = ("alpha", "recontact", "Dd", "Dm", "min_contact_force_ratio", "n_separations", "separations",
              "n_impacts", "wall_s", "warnings")


def run_sweep(rough, alphas, treatments, workers=1, progress=True, *, solver="monolithic", steps=None, n_modes=None,
              pool=None):
    """One sweep through vbi_cosim.sweep (``pool``, a process pool, or ``workers`` processes,
    or this one for 1); rows in the order treatments x alphas.  A run the solver stops ends
    the reproduction."""
    spec = sweeps.build_spec(preset="paper-rough" if rough else "paper-smooth", alphas=[float(a) for a in alphas],
                      treatments=list(treatments), solver=solver, steps=steps, n_modes=n_modes)
    summary = sweeps.run_sweep(spec, None, workers=workers,
                               executor=pool if pool is not None else "process" if workers > 1 else "inline",
                    progress=progress)
    bad = summary["failed"] + [r for r in summary["rows"] if r.get("error")]
    if bad:
        raise RuntimeError(f"{len(bad)} run(s) of the sweep failed, first: alpha = {bad[0]['alpha']}, "
                           f"recontact = {bad[0]['recontact']}: {bad[0]['error']}")
    return [{k: row[k] for k in ROW_FIELDS} for row in summary["rows"]]


def write_sweep_csv(path, rows, steps=False):
    """A sweep's rows as CSV (figures.read_sweep_csv reads it back); ``steps``: a column of
    each row's number of time steps first (the separation-onset study)."""
    fields = (["steps"] if steps else []) + ["alpha", "recontact", "Dd", "Dm", "min_contact_force_ratio",
                                             "n_separations", "n_impacts", "separations"]
    text = io.StringIO(newline="")
    w = csv.writer(text)
    w.writerow(fields)
    for row in rows:
        w.writerow([row[f] if f != "separations" else json.dumps(row[f]) for f in fields])
    atomic_write(path, text.getvalue())


def _pool(workers):
    """A process pool of ``workers`` (spawned: clean interpreters) for the sweeps, or none for 1."""
    if workers <= 1:
        return contextlib.nullcontext()
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


def reproduce(out="results", *, workers=1, progress=True, sweeps=None, figures=True, quick=False,
              solver="cosim") -> dict:
    """Run the paper's sweeps and histories; returns the summary (also written as JSON).

    ``solver``: 'cosim' (through the FMUs, the default) or 'monolithic' (the fast path).
    ``sweeps`` replaces the grid (name: (rough, alphas, treatments), names as in SWEEPS);
    ``quick`` uses QUICK_SWEEPS.  The figures are drawn from the files written
    (figures.draw_all(out, figures.read_results(out))), as ``vbi-cosim plot`` does.  The
    summary's ``files`` are relative to ``out``; its ``provenance`` (vbi_cosim.provenance) says
    each sweep's grid, base scenario and wall time.
    """
    os.makedirs(out, exist_ok=True)
    summary = {"solver": solver, "sweeps": {}, "files": []}
    grid = {}
    # one pool for every sweep: its workers start once and keep their FMU instances
    with _pool(workers) as pool:
        for name, (rough, alphas, treatments) in (sweeps or (QUICK_SWEEPS if quick else SWEEPS)).items():
            start = time.perf_counter()
            rows = run_sweep(rough, alphas, treatments, workers, progress, solver=solver, pool=pool)
            path = os.path.join(out, f"{name}.csv")
            write_sweep_csv(path, rows)
            summary["sweeps"][name] = rows
            summary["files"].append(path)
            grid[name] = dict(alphas=list(alphas), treatments=list(treatments), wall_s=time.perf_counter() - start,
                              workers=workers, scenario=describe(paper_scenario(float(alphas[0]), rough=rough)))
        references = QUICK_REFERENCE if quick else REFERENCE
        summary["references"] = {}
        for name in ("fig05-08_smooth", "fig07-08_rough"):
            if name not in summary["sweeps"]:
                continue
            rough, alphas, _ = (sweeps or (QUICK_SWEEPS if quick else SWEEPS))[name]
            start = time.perf_counter()
            rows = run_sweep(rough, alphas, ("ignore",), workers, progress, solver="monolithic", pool=pool,
                                 **references)
            path = os.path.join(out, f"{name}_reference.csv")
            write_sweep_csv(path, rows)
            summary["files"].append(path)
            summary["references"][name] = dict(file=os.path.basename(path), solver="monolithic", **references,
                                               wall_s=time.perf_counter() - start)
            summary["references"][name]["moving_force"] = {
                "alphas": [float(a) for a in alphas],
                **dict(zip(("Dd", "Dm"), map(list, zip(*(moving_force_amplification(float(a), **MOVING_FORCE)
                                                         for a in alphas)))))}
        onset_alphas, onset_steps = QUICK_ONSET if quick else ONSET
        start, onset = time.perf_counter(), []
        for steps in onset_steps:
            onset += [dict(row, steps=steps) for row in run_sweep(True, onset_alphas, ("no-impact",), workers, progress,
                                                                  solver="monolithic", steps=steps, pool=pool)]
        path = os.path.join(out, "fig17_separation_onset.csv")
        write_sweep_csv(path, onset, steps=True)
        summary["files"].append(path)
        summary["separation_onset"] = dict(file=os.path.basename(path), solver="monolithic", steps=list(onset_steps),
                                           alphas=[float(a) for a in onset_alphas], wall_s=time.perf_counter() - start,
                                           rows=onset)
    summary["histories"] = {}
    for treatment in ("ignore", "no-impact", "impact"):
        scenario = paper_scenario(HISTORY_ALPHA, rough=True, recontact=treatment)
        r = solve_cosim(scenario) if solver == "cosim" else solve(scenario)
        name = f"fig10-11_history_{treatment}.csv"
        r.write_csv(os.path.join(out, name))
        summary["files"].append(os.path.join(out, name))
        summary["histories"][treatment] = dict(
            file=name, alpha=HISTORY_ALPHA, wall_s=r.wall_s, weight=float(scenario.linear_fleet().weight(scenario.g)[0]),
            steps=scenario.steps, length=r.length, crossing_time=r.crossing_time, Dd=r.Dd, Dm=r.Dm,
            separations=r.separations, impacts=[{k: v for k, v in imp.items() if k != "velocity"} for imp in r.impacts],
            impact_settings=dict(beta=scenario.impact.beta, shape=scenario.impact.shape),
            warnings=r.extra.get("warnings", []))
        if treatment == "impact":
            summary["fig12_velocity"] = [imp["velocity"] | {"xi": imp["xi"]} for imp in r.impacts]
    summary["provenance"] = provenance({"name": solver}, sweeps=grid,
                                       histories={t: describe(paper_scenario(HISTORY_ALPHA, rough=True, recontact=t))
                                                  for t in summary["histories"]})
    path = os.path.join(out, "summary.json")
    summary["files"].append(path)
    if figures:   # drawn from the files just written, as `vbi-cosim plot` draws them
        atomic_write(path, json.dumps(jsonable(summary), indent=1))
        summary["files"][-1:-1] = draw_all(out, read_results(out))
    summary["files"] = [os.path.relpath(f, out) for f in summary["files"]]
    if figures:
        summary["files"].append(REPORT_NAME)
    atomic_write(path, json.dumps(jsonable(summary), indent=1))
    if figures:   # the figures, numbers and provenance in one HTML file
        write_report(out)
    return jsonable(summary)


def print_table(summary):
    for name, rows in summary["sweeps"].items():
        print(f"\n{name}")
        print(f"{'alpha':>6} {'recontact':>10} {'D_d':>8} {'D_m':>8} {'min pc/W':>9} {'sep':>4}")
        for row in rows:
            print(f"{row['alpha']:6.2f} {row['recontact']:>10} {row['Dd']:8.4f} {row['Dm']:8.4f} "
                  f"{row['min_contact_force_ratio']:9.4f} {row['n_separations']:4d}")
