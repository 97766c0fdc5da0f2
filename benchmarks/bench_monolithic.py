"""Monolithic solver speed: the paper case and a large case (3 spans, 50 modes, 20 vehicles,
20,000 steps).  Prints wall time and steps per second.  Not a test: machines are shared.

    python benchmarks/bench_monolithic.py
"""
import time

from master.solver import solve
from master.scenario import Scenario, paper_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.model import Vehicle


def large_case(steps=20000):
    beam = Beam.uniform((30.0, 40.0, 30.0), 8e10, 1.2e4)
    vehicles = tuple(Vehicle(M1=4e3, M2=1.6e4, k=1.6e4 * (2 * 3.1416 * 2.0) ** 2, c=1.2e4, offset=8.0 * i)
                     for i in range(20))
    return Scenario(beam, vehicles, SpeedLaw(25.0), n_modes=50, steps=steps, recontact="no-impact")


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
