"""``vbi-cosim`` with no arguments: the paper's numerical example (section 3).

Sweeps behind Figs. 5-8 (smooth 0 < alpha <= 1, rough 0 < alpha <= 0.5) and Figs. 13-16
(rough, 0.5 <= alpha <= 0.75 under 'ignore', 'no-impact' and 'impact'), the histories of
Figs. 10-11 and the velocity distribution of Fig. 12 (alpha = 0.64).  Writes one CSV per
sweep, a JSON summary and PNG figures into the output folder.
"""
from __future__ import annotations

import csv
import json
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .monolithic import solve
from .results import _atomic_write, _jsonable
from .scenario import paper_scenario

__all__ = ["reproduce", "SWEEPS"]

SWEEPS = {   # name: (rough, alphas, treatments)
    "fig05-08_smooth": (False, np.round(np.arange(0.05, 1.0001, 0.05), 4), ("ignore",)),
    "fig07-08_rough": (True, np.round(np.arange(0.05, 0.5001, 0.05), 4), ("ignore",)),
    "fig13-16_rough": (True, np.round(np.arange(0.50, 0.7501, 0.01), 4), ("ignore", "no-impact", "impact")),
}
HISTORY_ALPHA = 0.64


def _one(job):
    rough, alpha, treatment = job
    r = solve(paper_scenario(float(alpha), rough=rough, recontact=treatment))
    return dict(alpha=float(alpha), recontact=treatment, Dd=r.Dd, Dm=r.Dm,
                min_contact_force_ratio=r.min_contact_force_ratio, n_separations=len(r.separations),
                separations=[(s["xi_start"], s["xi_end"]) for s in r.separations],
                n_impacts=len(r.impacts), wall_s=r.wall_s)


def run_sweep(rough, alphas, treatments, workers=1, progress=True):
    jobs = [(rough, a, t) for t in treatments for a in alphas]
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            rows = list(_bar(pool.map(_one, jobs), len(jobs), progress))
    else:
        rows = [_one(job) for job in _bar(jobs, len(jobs), progress)]
    return rows


def _bar(iterable, total, enabled):
    if not enabled:
        return iterable
    from tqdm import tqdm
    return tqdm(iterable, total=total, file=__import__("sys").stderr, leave=False)


def write_sweep_csv(path, rows):
    fields = ["alpha", "recontact", "Dd", "Dm", "min_contact_force_ratio", "n_separations", "n_impacts",
              "separations"]
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(fields)
        for row in rows:
            w.writerow([row[f] if f != "separations" else json.dumps(row[f]) for f in fields])
    os.replace(tmp, path)


def reproduce(out="results", *, workers=1, progress=True, sweeps=None, figures=True) -> dict:
    """Run the paper's sweeps and histories; returns the summary (also written as JSON)."""
    os.makedirs(out, exist_ok=True)
    summary = {"sweeps": {}, "files": []}
    for name, (rough, alphas, treatments) in (sweeps or SWEEPS).items():
        rows = run_sweep(rough, alphas, treatments, workers, progress)
        path = os.path.join(out, f"{name}.csv")
        write_sweep_csv(path, rows)
        summary["sweeps"][name] = rows
        summary["files"].append(path)
    histories = {}
    for treatment in ("ignore", "no-impact", "impact"):
        r = solve(paper_scenario(HISTORY_ALPHA, rough=True, recontact=treatment))
        path = os.path.join(out, f"fig10-11_history_{treatment}.csv")
        r.write_csv(path)
        summary["files"].append(path)
        histories[treatment] = r
    impact = histories["impact"].impacts
    summary["fig12_velocity"] = _jsonable([imp["velocity"] | {"xi": imp["xi"]} for imp in impact])
    if figures:
        from .figures import draw_all
        summary["files"] += draw_all(out, summary, histories)
    path = os.path.join(out, "summary.json")
    _atomic_write(path, json.dumps(_jsonable(summary), indent=1))
    summary["files"].append(path)
    return summary


def print_table(summary):
    for name, rows in summary["sweeps"].items():
        print(f"\n{name}")
        print(f"{'alpha':>6} {'recontact':>10} {'D_d':>8} {'D_m':>8} {'min pc/W':>9} {'sep':>4}")
        for row in rows:
            print(f"{row['alpha']:6.2f} {row['recontact']:>10} {row['Dd']:8.4f} {row['Dm']:8.4f} "
                  f"{row['min_contact_force_ratio']:9.4f} {row['n_separations']:4d}")
