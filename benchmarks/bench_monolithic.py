"""Monolithic solver speed: the paper case and the large case (examples/large_3span_20_vehicles.toml:
3 spans, 50 modes, 20 vehicles) at 20,000 steps.  Prints wall time and steps per second.  Not a test: machines are shared.

    python benchmarks/bench_monolithic.py
"""
import time
from pathlib import Path

from master.solver import solve
from master.scenario import paper_scenario
from vbi_cosim.scenario_file import load_scenario


def large_case(steps=20000):
    """examples/large_3span_20_vehicles.toml (3 spans, 50 modes, 20 vehicles) at ``steps``."""
    scenario, _ = load_scenario(Path(__file__).resolve().parents[1] / "examples" / "large_3span_20_vehicles.toml")
    return scenario.with_(steps=steps)


def timed(name, scenario):
    t0 = time.perf_counter()
    result = solve(scenario)
    wall = time.perf_counter() - t0
    print(f"{name:<34} {result.n_steps:>7d} steps  {wall:8.3f} s  {result.n_steps / wall:9.0f} steps/s"
          f"  (solve {result.wall_s:.3f} s, Dd = {result.Dd:.4f})")
    return wall


if __name__ == "__main__":
    timed("paper smooth, alpha 0.5", paper_scenario(0.5, recontact="no-impact"))
    timed("paper rough, alpha 0.64, impact", paper_scenario(0.64, rough=True, recontact="impact"))
    timed("large: 3 spans, 50 modes, 20 veh", large_case())
