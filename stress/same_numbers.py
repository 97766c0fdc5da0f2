#!/usr/bin/env python3
"""Did a refactor move a number?  Runs the paper's presets and every example with both
solvers in this checkout and in another git revision, and prints the largest differences.

    .venv/bin/python stress/same_numbers.py --against REV [--solver monolithic|cosim|both]
                                            [--cases NAME ...] [--steps N]

Each tree runs in its own interpreter with its own packages first on PYTHONPATH (the other
revision is exported with ``git archive`` into a temporary folder and builds its own FMUs
there).  Compared: D_d, D_m, the minimum contact-force ratio, every history (w, M, p_c, y1,
y2, q, qd, relative to each history's largest value) and the events (separations: start and
end time and position; impacts: time and position).  Exit code 1 when a relative
difference exceeds --rtol (default 1e-12 monolithic, 1e-8 co-simulation, whose histories
agree to the coupling tolerance), or the events differ in number or kind.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HISTORIES = ("w", "M", "pc", "y1", "y2", "q", "qd")
#: (name, how to build the scenario): presets at the paper's settings, and the examples
PRESETS = {"paper-smooth@0.5": ("paper-smooth", 0.5), "paper-rough@0.65": ("paper-rough", 0.65)}

# Runs inside a tree; works with the layout before the house moved (master.monolithic.solve,
# master.cosim, master.scenario_file) and after it (master.solver, master.fmu_system, vbi_cosim).
DRIVER = r'''
import json, sys
import numpy as np
case, kind, solver, steps = json.loads(sys.argv[1])
import os, master
# by file, not by a failed import: the editable install would find a missing submodule of
# the other tree's master in this checkout
if os.path.exists(os.path.join(os.path.dirname(master.__file__), "solver.py")):
    from master.solver import solve
    from master.fmu_system import solve_cosim
    from vbi_cosim.scenario_file import load_scenario
else:
    from master.monolithic import solve
    from master.cosim import solve_cosim
    from master.scenario_file import load_scenario
from master.scenario import preset
if kind == "preset":
    name, alpha = case
    sc = preset(name, alpha=alpha, **({"steps": steps} if steps else {}))
else:
    sc, _ = load_scenario(case)
    if steps:
        sc = sc.with_(steps=steps)
res = solve(sc) if solver == "monolithic" else solve_cosim(sc)
hist = {k: np.asarray(getattr(res, k)).tolist() for k in %r if getattr(res, k, None) is not None}
events = dict(separations=[[s.get("t_start"), s.get("t_end"), s.get("x_start"), s.get("x_end")]
                           for s in res.separations],
              impacts=[[i["t"], i["x"], i["kind"]] for i in res.impacts])
print(json.dumps(dict(Dd=res.Dd, Dm=res.Dm, ratio=res.min_contact_force_ratio, t=res.t.tolist(),
                      hist=hist, events=events)))
''' % (HISTORIES,)


def export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "archive", "--format=tar", rev], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest


def run(tree: Path, case, kind, solver, steps) -> dict:
    paths = [str(tree), str(tree / "fmus" / "bridge"), str(tree / "fmus" / "vehicle")]   # old layout too
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths), MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps([case, kind, solver, steps])], cwd=tree,
                          env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{tree}: {case} ({solver}) failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare(a: dict, b: dict) -> tuple[float, str]:
    """(largest relative difference, what it is), or (inf, why) when not comparable."""
    if len(a["t"]) != len(b["t"]):
        return np.inf, f"{len(a['t'])} vs {len(b['t'])} recorded states"
    for key in ("separations", "impacts"):
        if len(a["events"][key]) != len(b["events"][key]):
            return np.inf, f"{len(a['events'][key])} vs {len(b['events'][key])} {key}"
    worst, what = 0.0, ""

    def note(value, label):
        nonlocal worst, what
        if value > worst:
            worst, what = value, label

    for key in ("Dd", "Dm", "ratio"):
        note(abs(a[key] - b[key]) / max(abs(a[key]), 1e-300), key)
    note(float(np.max(np.abs(np.subtract(a["t"], b["t"])))) / max(a["t"][-1], 1e-300), "t")
    for key in a["hist"]:
        x, y = np.asarray(a["hist"][key]), np.asarray(b["hist"][key])
        scale = np.max(np.abs(x), axis=-1, keepdims=True)
        scale[scale == 0] = 1.0
        note(float(np.max(np.abs(x - y) / scale)) if x.size else 0.0, key)
    for key in ("separations", "impacts"):
        for ea, eb in zip(a["events"][key], b["events"][key]):
            if ea[-1] != eb[-1] and isinstance(ea[-1], str):
                return np.inf, f"{key}: {ea[-1]} vs {eb[-1]}"
            nums = [(p, q) for p, q in zip(ea, eb) if isinstance(p, float) and isinstance(q, float)]
            for p, q in nums:
                note(abs(p - q) / max(abs(p), 1.0), key)
    return worst, what


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, metavar="REV", help="the git revision to compare with")
    parser.add_argument("--solver", choices=("monolithic", "cosim", "both"), default="both")
    parser.add_argument("--cases", nargs="*", default=None, help="preset@alpha names or example file names")
    parser.add_argument("--steps", type=int, default=None, help="override every case's time steps")
    parser.add_argument("--rtol", type=float, default=None, help="largest accepted relative difference")
    args = parser.parse_args(argv)
    cases = [(v, "preset", k) for k, v in PRESETS.items()]
    cases += [(str(p.relative_to(ROOT)), "file", p.name) for p in sorted((ROOT / "examples").glob("*.toml"))]
    if args.cases:
        cases = [c for c in cases if c[2] in args.cases]
    solvers = ("monolithic", "cosim") if args.solver == "both" else (args.solver,)
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        other = export(args.against, Path(tmp))
        for case, kind, label in cases:
            for solver in solvers:
                rtol = args.rtol if args.rtol is not None else (1e-12 if solver == "monolithic" else 1e-8)
                here = run(ROOT, case, kind, solver, args.steps)
                there = run(other, case, kind, solver, args.steps)
                worst, what = compare(here, there)
                ok = worst <= rtol
                failed |= not ok
                print(f"{label:34s} {solver:10s} max rel. difference {worst:9.2e} ({what or '-'})"
                      f"  {'ok' if ok else 'DIFFERS'}  D_d {here['Dd']:.10f}", flush=True)
        shutil.rmtree(other / "build", ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
