"""Soak: many co-simulation runs in one process on the same FMU instances (not a test;
``tests/test_soak.py`` runs a short version of it through ``soak()`` and ``check()``).

    python benchmarks/soak.py [-n 1000] [--steps 40] [--warmup 20] [--leak-kib 0] [--json]

One CosimSystem is made, then every run is ``reconfigure(scenario)`` (fmi2Reset of both
FMUs, no new instance) and ``solve(scenario, system=...)``, cycling through the paper's
rough case at

    alpha 0.50 no-impact   no separation
    alpha 0.66 no-impact   a separation and a re-contact (flight, no impact phase)
    alpha 0.50 impact      no separation
    alpha 0.75 impact      separations and one impact matched by SLSQP (rolled-back phases)

with ``--steps`` macro steps over the crossing and 2 impact sub-steps each side of the
pulse's peak (IMPACT_SUBSTEPS; the default 8 makes the impact run three times as long).  After every run (and a gc.collect()) the
resident set size is read; at the start, after the instantiation, after the warm-up run,
at the end and after close it records sys.path, open file descriptors, threads,
len(sys.modules), the gc object count and the folders in a private temporary directory (the
FMUs are extracted there: fmpy makes its unzip folders with tempfile.mkdtemp).

Prints the figures and exits 1 naming each bound exceeded (``BOUNDS``; ``--bound`` NAME=VALUE
changes one), so it can serve as a check.  ``--leak-kib K`` keeps K KiB more per run on
purpose, to see the check trip.
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import mmap
import json
import os
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field

import numpy as np

CYCLE = ((0.50, "no-impact"), (0.66, "no-impact"), (0.50, "impact"), (0.75, "impact"))
IMPACT_SUBSTEPS = 2      # sub-steps each side of the pulse's peak (the paper's 8 would treble the run)

# The bounds of check() for the 1,000-run default.  Measured (1,000 runs): RSS +0.22 KiB/run
# fitted, +0.2 MiB end to end, gc objects +3, every count below unchanged.  8 KiB/run is ~35x
# the measured slope and a twelfth of a 100 KiB/run leak.
BOUNDS = {
    "slope_kib_per_run": 8.0,         # RSS, fitted slope over the last two thirds of the runs
    "tail_growth_kib_per_run": 8.0,   # RSS, (end - at the start of the last two thirds) / runs
    "growth_mib": 8.0,                # RSS, end minus after the warm-up
    "gc_objects_growth": 2000,        # live Python objects, end minus after the warm-up
    "sys_path_growth": 0,             # sys.path entries, end minus after the instantiation
    "fds_growth": 0,                  # open file descriptors, end minus after the warm-up
    "threads_growth": 0,
    "modules_growth": 0,              # len(sys.modules), end minus after the warm-up
    "tmp_dirs_growth": 0,             # folders in the private temp dir, end minus after the instantiation
    "tmp_dirs_after_close": 0,        # left after CosimSystem.close()
    "result_mismatches": 0,           # repeats of one scenario whose result differs from its first
}


def _rss() -> int:
    import psutil
    return psutil.Process().memory_info().rss


def probe(tmp=None) -> dict:
    """The process facts compared before and after (cheap except the gc count)."""
    import psutil

    proc = psutil.Process()
    gc.collect()
    return dict(rss=proc.memory_info().rss, sys_path=list(sys.path), fds=proc.num_fds(),
                threads=proc.num_threads(), py_threads=threading.active_count(), modules=len(sys.modules),
                gc_objects=len(gc.get_objects()),
                tmp_dirs=sorted(os.listdir(tmp)) if tmp is not None else [])


@contextlib.contextmanager
def private_tempdir():
    """tempfile's default directory pointed at a fresh folder (fmpy.extract uses mkdtemp()),
    so folders left behind are counted without other processes' noise; restored after."""
    saved = tempfile.tempdir
    with tempfile.TemporaryDirectory(prefix="vbi-soak-") as tmp:
        tempfile.tempdir = tmp
        try:
            yield tmp
        finally:
            tempfile.tempdir = saved


@dataclass
class SoakReport:
    runs: int
    steps: int
    warmup: int
    wall_s: float
    rss: list                       # bytes after each run
    probes: dict                    # start, instantiated, warmup, end, closed -> probe()
    results: list                   # (alpha, recontact, Dd, Dm, n_separations, n_impacts) per run
    run_s: list                     # wall time of each run (reconfigure + solve), s
    cycle: tuple = CYCLE
    leak_kib: float = 0.0
    figures: dict = field(default_factory=dict)


def scenarios(steps: int, cycle=CYCLE, impact_substeps: int = IMPACT_SUBSTEPS):
    from master.impact import ImpactSettings
    from master.scenario import paper_scenario
    impact = ImpactSettings(substeps=impact_substeps)
    return [paper_scenario(alpha, rough=True, recontact=recontact, steps=steps, impact=impact)
            for alpha, recontact in cycle]


def soak(n: int = 1000, *, steps: int = 40, warmup: int = 20, cycle=CYCLE, leak_kib: float = 0.0,
         progress: bool = False) -> SoakReport:
    """``n`` runs on one CosimSystem moved between scenarios by reconfigure; returns the
    measurements (figures() computes the derived numbers, check() compares with BOUNDS)."""
    from master.fmu_system import CosimSystem
    from master.solver import solve

    if not 1 <= warmup < n:
        raise ValueError(f"warmup = {warmup}: must be in [1, n)")
    cases = scenarios(steps, cycle)
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=n, unit="run", file=sys.stderr, dynamic_ncols=True)
        except ImportError:
            pass
    kept = []                       # --leak-kib: what a leaking run would keep
    rss, results, run_s, probes = [], [], [], {}
    with private_tempdir() as tmp:
        probes["start"] = probe(tmp)
        system = CosimSystem(cases[0])
        try:
            probes["instantiated"] = probe(tmp)
            start = time.perf_counter()
            for i in range(n):
                sc = cases[i % len(cases)]
                t_run = time.perf_counter()
                system.reconfigure(sc)
                r = solve(sc, system=system)
                results.append((sc.meta["alpha"], sc.recontact, float(r.Dd), float(r.Dm), len(r.separations),
                                len(r.impacts)))
                run_s.append(time.perf_counter() - t_run)
                del r
                if leak_kib:   # fresh pages (not heap memory freed earlier), written, so resident
                    block = mmap.mmap(-1, int(leak_kib * 1024))
                    block.write(b"x" * len(block))
                    kept.append(block)
                gc.collect()
                rss.append(_rss())
                if i + 1 == warmup:
                    probes["warmup"] = probe(tmp)
                if bar is not None:
                    bar.update()
                    bar.set_postfix_str(f"RSS {rss[-1] / 2**20:.1f} MiB", refresh=False)
            wall = time.perf_counter() - start
            probes["end"] = probe(tmp)
        finally:
            if bar is not None:
                bar.close()
            system.close()
        del system
        probes["closed"] = probe(tmp)
    report = SoakReport(runs=n, steps=steps, warmup=warmup, wall_s=wall, rss=rss, probes=probes,
                        results=results, run_s=run_s, cycle=tuple(cycle), leak_kib=leak_kib)
    report.figures = figures(report)
    return report


def figures(report: SoakReport) -> dict:
    """Derived numbers: RSS growth after the warm-up; over the last two thirds of the runs
    (from run max(warmup, n/3)) the growth per run and the fitted slope; the fitted slope
    over the second half; the growth of every probed count; result mismatches between
    repeats of one scenario (reset must leave nothing of the run before)."""
    rss = np.asarray(report.rss, dtype=float)
    n, w = len(rss), report.warmup
    p = report.probes

    def slope(lo):
        k = np.arange(lo, n)
        return float(np.polyfit(k, rss[lo:], 1)[0]) / 1024 if len(k) >= 3 else float("nan")

    tail = max(w, n // 3)            # index of the first run of the last two thirds
    first, mismatches = {}, 0
    for res in report.results:
        key = res[:2]
        if key in first and first[key] != res:
            mismatches += 1
        first.setdefault(key, res)
    f = dict(
        rss_start_mib=p["start"]["rss"] / 2**20,
        rss_instantiated_mib=p["instantiated"]["rss"] / 2**20,
        rss_warmup_mib=rss[w - 1] / 2**20,
        rss_end_mib=rss[-1] / 2**20,
        rss_max_mib=float(rss.max()) / 2**20,
        growth_mib=(rss[-1] - rss[w - 1]) / 2**20,
        growth_kib_per_run=(rss[-1] - rss[w - 1]) / 1024 / max(1, n - w),
        tail_from_run=tail + 1,
        tail_growth_kib_per_run=(rss[-1] - rss[tail - 1]) / 1024 / max(1, n - tail),
        slope_kib_per_run=slope(tail),
        slope_second_half_kib_per_run=slope(n // 2),
        sys_path=[len(p[k]["sys_path"]) for k in ("start", "instantiated", "warmup", "end", "closed")],
        sys_path_growth=len(p["end"]["sys_path"]) - len(p["instantiated"]["sys_path"]),
        sys_path_same=p["end"]["sys_path"] == p["instantiated"]["sys_path"],
        gc_objects_growth=p["end"]["gc_objects"] - p["warmup"]["gc_objects"],
        tmp_dirs_growth=len(p["end"]["tmp_dirs"]) - len(p["instantiated"]["tmp_dirs"]),
        tmp_dirs_after_close=len(p["closed"]["tmp_dirs"]) - len(p["start"]["tmp_dirs"]),
        result_mismatches=mismatches,
        case_ms={f"{a} {rc}": 1e3 * float(np.mean([t for r, t in zip(report.results, report.run_s) if r[:2] == (a, rc)]))
                 for a, rc in dict.fromkeys(r[:2] for r in report.results)},
        separations=sum(r[4] for r in report.results),
        impacts=sum(r[5] for r in report.results),
    )
    for name in ("fds", "threads", "modules"):
        f[f"{name}_growth"] = p["end"][name] - p["warmup"][name]
    return f


def check(report: SoakReport, bounds=None) -> list:
    """The bounds exceeded, one line each (empty: all within).  sys.path must also be the
    very same list (sys_path_same)."""
    bounds = {**BOUNDS, **(bounds or {})}
    f = report.figures
    failed = [f"{name} = {f[name]:.6g} > bound {bound:g}" for name, bound in bounds.items()
              if not f[name] <= bound]          # NaN fails too
    if not f["sys_path_same"]:
        failed.append("sys.path changed between the instantiation and the end")
    return failed


def describe(report: SoakReport) -> str:
    f, p = report.figures, report.probes
    row = lambda name: " -> ".join(str(p[k][name]) for k in ("start", "instantiated", "warmup", "end", "closed"))  # noqa: E731
    lines = [
        f"runs {report.runs} ({report.steps} macro steps each, cycle {', '.join(f'{a} {r}' for a, r in report.cycle)}), "
        f"wall {report.wall_s:.1f} s ({1e3 * report.wall_s / report.runs:.0f} ms/run); "
        f"{f['separations']} separations, {f['impacts']} impacts in all"
        + (f"; deliberate leak {report.leak_kib:g} KiB/run" if report.leak_kib else ""),
        "mean run time by case: " + ", ".join(f"{k} {v:.0f} ms" for k, v in f["case_ms"].items()),
        f"RSS: start {f['rss_start_mib']:.1f} MiB, after instantiation {f['rss_instantiated_mib']:.1f}, "
        f"after run {report.warmup} {f['rss_warmup_mib']:.2f}, end {f['rss_end_mib']:.2f}, max {f['rss_max_mib']:.2f}",
        f"RSS growth after the warm-up: {f['growth_mib']:+.2f} MiB = {f['growth_kib_per_run']:+.2f} KiB/run; "
        f"from run {f['tail_from_run']} on (the last 2/3): {f['tail_growth_kib_per_run']:+.2f} KiB/run, "
        f"fitted slope {f['slope_kib_per_run']:+.3f} KiB/run; second half: fitted slope "
        f"{f['slope_second_half_kib_per_run']:+.3f} KiB/run",
        "probes at start -> instantiated -> warm-up -> end -> closed:",
        f"  len(sys.path) {' -> '.join(str(n) for n in f['sys_path'])}   (same list at end: {f['sys_path_same']})",
        f"  open fds      {row('fds')}",
        f"  threads (OS)  {row('threads')};  threading.active_count {row('py_threads')}",
        f"  sys.modules   {row('modules')}",
        f"  gc objects    {row('gc_objects')}",
        f"  temp folders  {' -> '.join(str(len(p[k]['tmp_dirs'])) for k in ('start', 'instantiated', 'warmup', 'end', 'closed'))}",
        f"  result mismatches between repeats of a scenario: {f['result_mismatches']}",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", "--runs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--leak-kib", type=float, default=0.0, help="keep this much more per run (to see the check trip)")
    parser.add_argument("--bound", action="append", default=[], metavar="NAME=VALUE",
                        help=f"change a bound ({', '.join(BOUNDS)})")
    parser.add_argument("--json", action="store_true", help="also print the figures as one JSON object")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--rss-out", metavar="FILE", help="write the RSS after each run (bytes), one a line")
    args = parser.parse_args(argv)
    bounds = {}
    for item in args.bound:
        name, _, value = item.partition("=")
        if name not in BOUNDS:
            parser.error(f"--bound {item}: unknown bound {name!r}")
        bounds[name] = float(value)
    report = soak(args.runs, steps=args.steps, warmup=args.warmup, leak_kib=args.leak_kib,
                  progress=not args.no_progress)
    print(describe(report))
    if args.rss_out:
        with open(args.rss_out, "w") as fh:
            fh.write("".join(f"{v}\n" for v in report.rss))
    if args.json:
        print(json.dumps({**report.figures, "runs": report.runs, "wall_s": report.wall_s}))
    failed = check(report, bounds)
    used = {**BOUNDS, **bounds}
    print("bounds: " + ", ".join(f"{k} <= {v:g}" for k, v in used.items()))
    if failed:
        print("EXCEEDED: " + "; ".join(failed))
        return 1
    print("all within bounds")
    return 0


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    os._exit(status)   # as the CLI: no interpreter exit handlers after FMUs were hosted (tests/conftest.py)
