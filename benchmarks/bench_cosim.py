"""Co-simulation against monolithic wall time, as ratios measured in one run (not a test).

    python benchmarks/bench_cosim.py [--large-steps N]

Prints, for the paper case (smooth and rough with impact) and the large case (3 spans,
50 modes, 20 vehicles), the wall time of both solvers, their ratio, and the coupling
statistics.  Targets: ratio <= 2 on the paper case, <= 1.3 on the large case.
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_monolithic import large_case  # noqa: E402

from master.fmu_system import scenario_fmus, solve_cosim  # noqa: E402
from master.solver import solve  # noqa: E402
from master.scenario import paper_scenario  # noqa: E402


def compare(name, scenario):
    scenario_fmus(scenario)                     # built outside the timing
    t0 = time.perf_counter()
    mono = solve(scenario)
    t1 = time.perf_counter()
    co = solve_cosim(scenario)
    t2 = time.perf_counter()
    c = co.extra["coupling"]
    print(f"{name:<32} monolithic {t1 - t0:7.3f} s   cosim {t2 - t1:7.3f} s   ratio {(t2 - t1) / (t1 - t0):5.2f}"
          f"   iterations mean {c['iterations_mean']:.2f} max {c['iterations_max']}"
          f"   |Dd diff| {abs(co.Dd - mono.Dd) / mono.Dd:.1e}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--large-steps", type=int, default=20000)
    args = parser.parse_args()
    compare("paper smooth, alpha 0.5", paper_scenario(0.5, recontact="no-impact"))
    compare("paper rough, alpha 0.64, impact", paper_scenario(0.64, rough=True, recontact="impact"))
    compare(f"large, {args.large_steps} steps", large_case(args.large_steps))
