"""Speed sweeps (master.sweep, ``vbi-cosim sweep``): resumable files, process pool against
dask, FMU instances reused between runs (CosimSystem.reconfigure), bad --alpha."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from master.cli import main
from master.cosim import CosimSystem, solve_cosim
from master.monolithic import solve
from master.scenario import paper_scenario
from master.sweep import CSV_FIELDS, build_spec, parse_alpha, read_journal, run_sweep
from vbi_bridge.errors import ParameterError
from vbi_vehicle.vehicle import Vehicle

ROOT = Path(__file__).resolve().parent.parent
# monolithic, rough deck, no-impact: quick runs, with separations above alpha ~ 0.59
SWEEP_ARGS = ["sweep", "--preset", "paper-rough", "--alpha", "0.1:0.8:0.1", "--recontact", "no-impact", "ignore",
              "--solver", "monolithic", "--steps", "100", "--workers", "2"]
N_RUNS = 16
STEPS = 100   # coarser than the paper's 200: the same code paths, quicker runs


def cli(args, **kw):
    return subprocess.run([sys.executable, "-m", "master", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=120, **kw)


def csv_rows(path):
    lines = Path(path).read_text().splitlines()
    return lines[0], lines[1:]


def deterministic(row):
    return {k: row[k] for k in CSV_FIELDS}


# -- --alpha ---------------------------------------------------------------------------------
@pytest.mark.parametrize("spec", ["0.1:0.5", "1:0:0.1", "a:b:c", "0.1:0.5:0", "0.1:0.5:-0.1", "0:0.5:0.1",
                                  "0.1:nan:0.1", "0.1:0.5:0.1:0.2"])
def test_bad_alpha_spec_exits_2_with_one_line_naming_alpha(capsys, tmp_path, spec):
    rc = main(["sweep", "--preset", "paper-rough", "--alpha", spec, "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "--alpha" in err, err
    assert not (tmp_path / "s").exists()


def test_alpha_range_includes_stop_and_rounds():
    assert parse_alpha("0.05:1:0.05") == tuple(round(0.05 * k, 10) for k in range(1, 21))
    assert len(parse_alpha("0.5:0.75:0.01")) == 26 and parse_alpha("0.5:0.75:0.01")[-1] == 0.75
    assert parse_alpha("0.3:0.3:0.1") == (0.3,)
    assert parse_alpha("0.1:0.35:0.1") == (0.1, 0.2, 0.3)


def test_other_usage_errors_exit_2(capsys, tmp_path):
    out = str(tmp_path / "s")
    for args in (["--alpha", "0.1:0.2:0.1"],                                          # no scenario
                 ["--preset", "paper-rough", "--alpha", "0.1:0.2:0.1", "--executor", "dask"],   # no --scheduler
                 ["--preset", "paper-rough", "--alpha", "0.1:0.2:0.1", "--recontact", "plastic"]):  # cosim
        assert main(["sweep", *args, "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
    assert "--scheduler" in err or "plastic" in err


# -- interruption and resume ---------------------------------------------------------------------
def test_killed_sweep_resumes_to_the_uninterrupted_csv(tmp_path):
    # the uninterrupted sweep, in this process
    spec = build_spec(preset="paper-rough", alphas=parse_alpha("0.1:0.8:0.1"), treatments=["no-impact", "ignore"],
                      solver="monolithic", steps=STEPS)
    assert run_sweep(spec, tmp_path / "ref", executor="inline", progress=False)["status"] == "complete"
    header, ref_rows = csv_rows(tmp_path / "ref" / "sweep.csv")
    assert header == ",".join(CSV_FIELDS) and len(ref_rows) == N_RUNS
    assert any('[[' in r for r in ref_rows)              # separations are in it

    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "master", *SWEEP_ARGS, "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    csv_path, seen = out / "sweep.csv", 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if csv_path.exists():
                seen = len(csv_path.read_text().splitlines()) - 1
                if seen >= 3:
                    break
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)          # the CLI and its workers (own session)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the sweep ended before it was killed"
    header, cut_rows = csv_rows(csv_path)
    assert header == ",".join(CSV_FIELDS) and 3 <= len(cut_rows) < N_RUNS
    assert set(cut_rows) <= set(ref_rows)                 # complete rows only, all right
    _, journal_rows = read_journal(out / "sweep.jsonl")
    assert len(journal_rows) >= len(cut_rows)
    with open(out / "sweep.jsonl", "ab") as fh:             # as if killed in mid-write
        fh.write(b'{"row":{"alpha":0.8,"recontact":"ignore","Dd":1.6')

    res = cli([*SWEEP_ARGS, "--out", str(out), "--resume", "--json"])
    assert res.returncode == 0, res.stderr
    assert (out / "sweep.csv").read_text() == (tmp_path / "ref" / "sweep.csv").read_text()
    lines = [json.loads(line) for line in (out / "sweep.jsonl").read_text().splitlines()]
    runs = [(x["row"]["recontact"], x["row"]["alpha"]) for x in lines if "row" in x]
    assert len(runs) == N_RUNS == len(set(runs))            # none lost, none run twice
    summary = json.loads(res.stdout)
    assert summary["status"] == "complete" and summary["n_done"] == N_RUNS
    assert json.loads((out / "sweep.json").read_text())["status"] == "complete"


def test_resume_checks_it_is_the_same_sweep(tmp_path, capsys):
    out = tmp_path / "s"
    spec = build_spec(preset="paper-smooth", alphas=(0.2, 0.3), treatments=["ignore"], solver="monolithic")
    first = run_sweep(spec, out, executor="inline", progress=False)
    assert first["status"] == "complete" and len(first["rows"]) == 2
    csv_text = (out / "sweep.csv").read_text()
    base = ["sweep", "--preset", "paper-smooth", "--recontact", "ignore", "--solver", "monolithic",
            "--out", str(out)]
    assert main([*base, "--alpha", "0.2:0.3:0.1"]) == 2                 # no --resume: refuses to overwrite
    assert "--out" in capsys.readouterr().err
    assert main([*base, "--alpha", "0.2:0.4:0.1", "--resume"]) == 2     # another sweep
    err = capsys.readouterr().err
    assert "--resume" in err and "alphas" in err
    again = run_sweep(spec, out, executor="inline", resume=True, progress=False)   # done: nothing to run
    assert again["rows"] == first["rows"] and (out / "sweep.csv").read_text() == csv_text


# -- dask -----------------------------------------------------------------------------------------
def test_dask_cluster_gives_the_process_pool_numbers(tmp_path):
    distributed = pytest.importorskip("distributed")
    specs = [build_spec(preset="paper-rough", alphas=(0.3, 0.62, 0.7), treatments=["no-impact", "ignore"],
                        solver="monolithic", steps=STEPS),
             build_spec(preset="paper-rough", alphas=(0.4, 0.62), treatments=["no-impact"], solver="cosim",
                        steps=STEPS)]
    pool = [run_sweep(s, tmp_path / f"pool{i}", workers=2, progress=False) for i, s in enumerate(specs)]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        dask = [run_sweep(s, tmp_path / f"dask{i}", executor="dask", scheduler=cluster.scheduler_address,
                          progress=False) for i, s in enumerate(specs)]
    for p, d, i in zip(pool, dask, range(2)):
        assert p["status"] == d["status"] == "complete"
        assert [deterministic(r) for r in d["rows"]] == [deterministic(r) for r in p["rows"]]
        assert (tmp_path / f"dask{i}" / "sweep.csv").read_text() == (tmp_path / f"pool{i}" / "sweep.csv").read_text()
    assert all(r["worker"] != f"{os.uname().nodename}:{os.getpid()}" for r in dask[1]["rows"])  # on the workers
    assert any(r["n_separations"] for r in dask[0]["rows"]) and all(r["coupling"] for r in dask[1]["rows"])


# -- reuse of the FMU instances -------------------------------------------------------------------------
def test_cosim_sweep_instantiates_the_fmus_once_per_worker(tmp_path):
    alphas = (0.3, 0.5, 0.62)
    spec = build_spec(preset="paper-rough", alphas=alphas, treatments=["no-impact"], solver="cosim", steps=STEPS)
    summary = run_sweep(spec, tmp_path / "s", workers=1, progress=False)
    rows = summary["rows"]
    assert summary["status"] == "complete" and len(rows) == 3
    assert len({r["worker"] for r in rows}) == 1                          # one worker did all three
    assert [r["fmu_instances"] for r in rows] == [2, 2, 2]                # one bridge + one vehicle, once
    assert sorted(r["reconfigures"] for r in rows) == [0, 1, 2]
    assert len({r["sys_path"] for r in rows}) == 1                        # no sys.path entry per run
    for row, alpha in zip(rows, alphas):
        fresh = solve_cosim(paper_scenario(alpha, rough=True, recontact="no-impact", steps=STEPS))
        assert row["Dd"] == fresh.Dd and row["Dm"] == fresh.Dm
        assert row["min_contact_force_ratio"] == fresh.min_contact_force_ratio
        assert row["separations"] == [[s["xi_start"], s["xi_end"]] for s in fresh.separations]
        assert row["coupling"] == fresh.extra["coupling"]
    assert rows[-1]["n_separations"] > 0


def test_reconfigure_keeps_the_instances_and_refuses_another_fleet():
    sc = paper_scenario(0.4, rough=True, recontact="no-impact", steps=60)
    other = paper_scenario(0.3, recontact="no-impact", steps=60)
    with CosimSystem(sc) as system:
        instances, n_path = [inst.fmu for inst in system._fmus], len(sys.path)
        first = solve(sc, system=system)
        system.reconfigure(other)
        second = solve(other, system=system)
        assert [inst.fmu for inst in system._fmus] == instances and len(sys.path) == n_path
        v = other.vehicles[0]
        two = other.with_(vehicles=(v, Vehicle(v.M1, v.M2, v.k, v.c, 5.0)))
        with pytest.raises(ParameterError, match="vehicles"):
            system.reconfigure(two)
        with pytest.raises(ParameterError, match="plastic"):
            system.reconfigure(other.with_(recontact="plastic"))
    assert second.Dd == solve_cosim(other).Dd
    assert first.Dd == pytest.approx(solve(sc).Dd, rel=1e-9)


# -- scenario files ------------------------------------------------------------------------------------
def test_scenario_file_alpha_is_the_presets_speed_ratio(tmp_path):
    pytest.importorskip("master.scenario_file")
    path = ROOT / "examples" / "paper_rough.toml"
    if not path.exists():
        pytest.skip("examples/paper_rough.toml is missing")
    spec = build_spec(path=path, alphas=(0.3, 0.62), treatments=["no-impact"], solver="monolithic")
    rows = run_sweep(spec, None, executor="inline", progress=False)["rows"]
    for row in rows:
        ref = solve(paper_scenario(row["alpha"], rough=True, recontact="no-impact"))
        assert row["Dd"] == pytest.approx(ref.Dd, rel=1e-9) and row["Dm"] == pytest.approx(ref.Dm, rel=1e-9)
        assert row["n_separations"] == len(ref.separations)


def test_a_run_the_solver_stops_is_a_row_with_its_error(tmp_path):
    spec = build_spec(preset="paper-rough", alphas=(0.4,), treatments=["no-impact"], solver="cosim",
                      cosim={"max_iter": 1, "tol": 1e-14})
    summary = run_sweep(spec, tmp_path / "s", executor="inline", progress=False)
    (row,) = summary["rows"]
    assert summary["n_solver_errors"] == 1 and "did not converge" in row["error"] and row["Dd"] is None
    _, journal = read_journal(tmp_path / "s" / "sweep.jsonl")
    assert list(journal) == [("no-impact", 0.4)]
