"""Wall time of the default reproduction's sweeps (vbi_cosim.reproduce.SWEEPS) through
``vbi_cosim.sweep`` with the co-simulation solver (not a test).

    python benchmarks/bench_sweep.py [--workers 2] [--solver cosim|monolithic] [--fresh] [--only NAME]

Each sweep runs as ``vbi-cosim sweep --preset ... --alpha ... --recontact ... --solver cosim
--workers 2`` would (a process pool, FMU instances reused between runs through
CosimSystem.reconfigure), into a temporary folder.  Prints per sweep the runs, the wall
time, the summed run times (CPU-bound work divided over the workers) and the FMU
instantiations.  ``--fresh`` also times the same runs with a new CosimSystem per run
(solve_cosim), the cost the reuse avoids.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from vbi_cosim.reproduce import SWEEPS
from vbi_cosim.sweep import build_spec, run_sweep


def fresh_job(job):
    """One run with new FMU instances (for --fresh): what a sweep without reuse does."""
    from master.fmu_system import solve_cosim

    start = time.perf_counter()
    r = solve_cosim(job["scenario"])
    return dict(alpha=job["alpha"], recontact=job["recontact"], Dd=r.Dd, wall_s=time.perf_counter() - start,
                sys_path=len(sys.path))


def run_fresh(spec, workers):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    labels = {t if isinstance(t, str) else ",".join(t): t for t in spec.treatments}
    jobs = [dict(alpha=a, recontact=lab, scenario=spec.scenario(a, labels[lab])) for lab, a in spec.keys()]
    start = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(fresh_job, jobs))
    return rows, time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--solver", choices=("cosim", "monolithic"), default="cosim")
    parser.add_argument("--fresh", action="store_true", help="also time a new CosimSystem per run")
    parser.add_argument("--only", choices=sorted(SWEEPS), action="append")
    args = parser.parse_args()
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start; "
          f"solver {args.solver}, --workers {args.workers}")
    total_wall = total_runs = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, (rough, alphas, treatments) in SWEEPS.items():
            if args.only and name not in args.only:
                continue
            spec = build_spec(preset="paper-rough" if rough else "paper-smooth", alphas=[float(a) for a in alphas],
                              treatments=list(treatments), solver=args.solver)
            start = time.perf_counter()
            summary = run_sweep(spec, Path(tmp) / name, workers=args.workers, progress=False)
            wall = time.perf_counter() - start
            rows = summary["rows"]
            work = sum(r["wall_s"] for r in rows)
            inst = {}
            for r in rows:
                inst[r["worker"]] = max(inst.get(r["worker"], 0), r["fmu_instances"])
            total_wall += wall
            total_runs += len(rows)
            print(f"{name:<18} {len(rows):3d} runs  wall {wall:7.2f} s  ({wall / len(rows):5.3f} s/run)  "
                  f"sum of runs {work:7.2f} s  FMU instances {sum(inst.values())} in {len(inst)} worker(s)  "
                  f"status {summary['status']}")
            if args.fresh and args.solver == "cosim":
                fresh_rows, fresh_wall = run_fresh(spec, args.workers)
                same = all(f["Dd"] == r["Dd"] for f, r in zip(sorted(fresh_rows, key=lambda x: (x["recontact"], x["alpha"])),
                                                              sorted(rows, key=lambda x: (x["recontact"], x["alpha"]))))
                print(f"{'':<18} fresh instances per run: wall {fresh_wall:7.2f} s  "
                      f"({(fresh_wall - wall) / len(rows) * 1e3:+.1f} ms/run against reuse), "
                      f"worker sys.path up to {max(f['sys_path'] for f in fresh_rows)}, same D_d: {same}")
    print(f"{'all sweeps':<18} {total_runs:3d} runs  wall {total_wall:7.2f} s; load average "
          f"{os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
