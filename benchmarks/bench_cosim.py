"""Co-simulation against monolithic wall time, as ratios measured in one run (not a test).

    python benchmarks/bench_cosim.py [--large-steps N] [--repeat R]

Prints, for the paper case (rough, alpha = 0.65, no-impact, 800 steps) and the large case
(examples/large_3span_20_vehicles.toml: 3 spans, 50 modes, 20 vehicles, 2000 steps), the
wall time of both solvers (the best of R runs each, alternated), their ratio, the coupling
statistics and the difference in D_d.  Targets (issue "Speed"): ratio <= 1.5 on the paper
case, <= 2.0 on the large case with D_d equal to 1e-6.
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

TARGETS = {"paper": 1.5, "large": 2.0}


def compare(name, scenario, target, repeat):
    scenario_fmus(scenario)                     # built outside the timing
    walls = {"mono": [], "cosim": []}
    for _ in range(repeat):                     # alternated: a drift of the machine hits both
        t0 = time.perf_counter()
        mono = solve(scenario)
        t1 = time.perf_counter()
        co = solve_cosim(scenario)
        t2 = time.perf_counter()
        walls["mono"].append(t1 - t0)
        walls["cosim"].append(t2 - t1)
    m, c = min(walls["mono"]), min(walls["cosim"])
    stats = co.extra["coupling"]
    ratio = c / m
    print(f"{name:<40} monolithic {m:7.3f} s   cosim {c:7.3f} s   ratio {ratio:5.2f} (target <= {target})"
          f"   {stats['scheme']}: passes mean {stats['iterations_mean']:.2f} max {stats['iterations_max']}"
          f"   |dD_d|/D_d {abs(co.Dd - mono.Dd) / mono.Dd:.1e}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--large-steps", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    compare("paper rough, alpha 0.65, no-impact, 800", paper_scenario(0.65, rough=True, recontact="no-impact",
                                                                      steps=800), TARGETS["paper"], args.repeat)
    compare(f"large, {args.large_steps} steps", large_case(args.large_steps), TARGETS["large"], max(1, args.repeat - 2))
