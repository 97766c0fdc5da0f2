"""Soak, short: 100 co-simulation runs in this process on the same FMU instances
(CosimSystem.reconfigure, fmi2Reset), through benchmarks/soak.py's soak() and check() — the
1,000-run version is ``python benchmarks/soak.py``.

Bounds, from measurement (the comment at TAIL_KIB_PER_RUN): after a 20-run warm-up, sys.path,
open file descriptors, threads and sys.modules do not change at all; no temporary folder is
added and none is left after close; a repeated scenario gives bit-identical results; and
the resident set grows by at most TAIL_KIB_PER_RUN per run over the last two thirds of the
runs (both the end-to-end growth and the fitted slope).  A leak of 100 KiB a run trips it,
which the last test shows.
"""
import importlib.util
import sys
from pathlib import Path

import pytest

_path = Path(__file__).resolve().parent.parent / "benchmarks" / "soak.py"
_spec = importlib.util.spec_from_file_location("vbi_soak", _path)
soak_module = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = soak_module           # dataclasses look their module up there
_spec.loader.exec_module(soak_module)

RUNS, WARMUP = 100, 20
# Measured on soak.CYCLE (paper rough case, 40 macro steps, 2 impact sub-steps each side):
# after the warm-up the RSS rises by one 4 KiB page every ~20-30 runs, a steady +0.2 KiB/run
# (1,000 runs: fitted +0.22 KiB/run, +0.2 MiB in all; 100 runs: 0 to +4 KiB/run end to end,
# the page steps being coarse over few runs).  20 KiB/run is 5x the worst short-run figure and
# ~90x the long-run slope, room for one stray 1 MiB arena step over the 67 tail runs
# (~15 KiB/run), and a fifth of the 100 KiB/run leak the last test injects and must catch.
TAIL_KIB_PER_RUN = 20.0
BOUNDS = dict(soak_module.BOUNDS, slope_kib_per_run=TAIL_KIB_PER_RUN, tail_growth_kib_per_run=TAIL_KIB_PER_RUN)


@pytest.fixture(scope="module")
def report():
    return soak_module.soak(RUNS, warmup=WARMUP)


@pytest.mark.slow
def test_sys_path_unchanged_over_the_runs(report):
    p = report.probes
    assert p["end"]["sys_path"] == p["instantiated"]["sys_path"] == p["warmup"]["sys_path"]


@pytest.mark.slow
def test_fds_threads_modules_unchanged(report):
    p = report.probes
    for name in ("fds", "threads", "py_threads", "modules"):
        assert p["end"][name] == p["warmup"][name], (name, p["warmup"][name], p["end"][name])
    assert report.figures["gc_objects_growth"] <= BOUNDS["gc_objects_growth"], report.figures


@pytest.mark.slow
def test_no_temporary_folder_added_or_left(report):
    p = report.probes
    assert p["end"]["tmp_dirs"] == p["instantiated"]["tmp_dirs"]      # the two extracted FMUs
    assert len(p["instantiated"]["tmp_dirs"]) == 2
    assert p["closed"]["tmp_dirs"] == p["start"]["tmp_dirs"] == []


@pytest.mark.slow
def test_repeated_scenarios_give_identical_results_and_exercise_the_events(report):
    f = report.figures
    assert f["result_mismatches"] == 0
    assert f["separations"] > 0 and f["impacts"] > 0                # flight and impact paths ran


@pytest.mark.slow
def test_resident_memory_growth_bounded(report):
    f = report.figures
    assert f["tail_growth_kib_per_run"] <= TAIL_KIB_PER_RUN, soak_module.describe(report)
    assert f["slope_kib_per_run"] <= TAIL_KIB_PER_RUN, soak_module.describe(report)
    assert soak_module.check(report, BOUNDS) == [], soak_module.describe(report)


@pytest.mark.slow
def test_the_bound_trips_on_a_leak_of_100_kib_a_run():
    leaky = soak_module.soak(25, warmup=5, steps=20, cycle=((0.5, "no-impact"),), leak_kib=100)
    failed = soak_module.check(leaky, BOUNDS)
    assert any(line.startswith("slope_kib_per_run") for line in failed), failed
    assert any(line.startswith("tail_growth_kib_per_run") for line in failed), failed
    assert leaky.figures["slope_kib_per_run"] == pytest.approx(100, rel=0.2)


def test_sys_path_unchanged_over_instantiations():
    """pythonfmu puts each instance's resources folder on sys.path for good; closing a
    CosimSystem takes its folders off, so new systems one after another add nothing."""
    from master.fmu_system import CosimSystem
    from master.scenario import paper_scenario

    scenario, before = paper_scenario(0.5, rough=True, steps=10), list(sys.path)
    for _ in range(5):
        with CosimSystem(scenario):
            assert len(sys.path) > len(before)      # the open instances' folders
    assert sys.path == before
