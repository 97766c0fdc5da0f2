"""Speed sweeps (vbi_cosim.sweep, ``vbi-cosim sweep``): resumable files, process pool against
dask, FMU instances reused between runs (CosimSystem.reconfigure), bad --alpha."""
import json
import os
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vbi_cosim.cli import build_parser, main
from master.fmu_system import CosimSystem, solve_cosim
from master.solver import solve
from master.scenario import paper_scenario
from vbi_cosim.sweep import (CSV_FIELDS, SweepError, build_spec, cmd_sweep, parse_alpha, read_journal, run_sweep,
                          spec_from_manifest)
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.model import Vehicle

ROOT = Path(__file__).resolve().parent.parent
# monolithic, rough deck, no-impact: quick runs, with separations above alpha ~ 0.59
SWEEP_ARGS = ["sweep", "--preset", "paper-rough", "--alpha", "0.1:0.8:0.1", "--recontact", "no-impact", "ignore",
              "--solver", "monolithic", "--steps", "100", "--workers", "2"]
N_RUNS = 16
STEPS = 100   # coarser than the paper's 200: the same code paths, quicker runs


def cli(args, **kw):
    return subprocess.run([sys.executable, "-m", "vbi_cosim", *args], capture_output=True, text=True, cwd=ROOT,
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


@pytest.mark.parametrize("args, names", [
    (["--alpha", "0.1:0.2:0.1"], ["--preset", "SCENARIO.toml"]),                                    # no scenario
    (["--preset", "paper-rough", "--alpha", "0.1:0.2:0.1", "--executor", "dask"], ["--scheduler"]),
])
def test_other_usage_errors_exit_2(capsys, tmp_path, args, names):
    assert main(["sweep", *args, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    for name in names:
        assert name in err, err
    assert not (tmp_path / "s").exists()


# -- interruption and resume ---------------------------------------------------------------------
# The CLI's sweep (cmd_sweep) with run_sweep's on_row hook, called once a row is in the journal
# and the CSV: after the N-th row the process kills itself and its pool workers (its own
# process group) with SIGKILL: no ``finally``, no summary, runs still under way in the
# workers.  No clock decides when.
KILL_AFTER = """
import os, signal, sys
from vbi_cosim.cli import build_parser
from vbi_cosim.sweep import cmd_sweep
n_rows, seen = int(sys.argv[1]), []
def kill(key, row):
    seen.append(key)
    if len(seen) == n_rows:
        os.killpg(os.getpgrp(), signal.SIGKILL)
sys.exit(cmd_sweep(build_parser().parse_args(sys.argv[2:]), on_row=kill))
"""
# The same with Ctrl-C: SIGINT to this process after the N-th row (the handler Python has in
# a terminal, even if this test runs where SIGINT is ignored), so the sweep stops as a user
# stops it and prints how to continue.
INTERRUPT_AFTER = """
import os, signal, sys, time
from vbi_cosim.cli import build_parser
from vbi_cosim.sweep import cmd_sweep
signal.signal(signal.SIGINT, signal.default_int_handler)
n_rows, seen = int(sys.argv[1]), []
def interrupt(key, row):
    seen.append(key)
    if len(seen) == n_rows:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(60)                      # never reached the end of: KeyboardInterrupt
sys.exit(cmd_sweep(build_parser().parse_args(sys.argv[2:]), on_row=interrupt))
"""
N_CUT = 5


def journal_lines(path):
    return Path(path).read_bytes().splitlines(keepends=True)


def test_killed_sweep_resumes_to_the_uninterrupted_csv(tmp_path):
    # the uninterrupted sweep, in this process; its rows are the solver's (run directly)
    spec = build_spec(preset="paper-rough", alphas=parse_alpha("0.1:0.8:0.1"), treatments=["no-impact", "ignore"],
                      solver="monolithic", steps=STEPS)
    assert run_sweep(spec, tmp_path / "ref", executor="inline", progress=False)["status"] == "complete"
    header, ref_rows = csv_rows(tmp_path / "ref" / "sweep.csv")
    assert header == ",".join(CSV_FIELDS) and len(ref_rows) == N_RUNS
    _, ref = read_journal(tmp_path / "ref" / "sweep.jsonl")
    assert list(ref) == spec.keys() and len(ref) == N_RUNS
    for treatment, alpha in (("no-impact", 0.1), ("no-impact", 0.8), ("ignore", 0.7)):
        row, direct = ref[treatment, alpha], solve(paper_scenario(alpha, rough=True, recontact=treatment, steps=STEPS))
        assert (row["Dd"], row["Dm"], row["min_contact_force_ratio"]) == (direct.Dd, direct.Dm,
                                                                          direct.min_contact_force_ratio)
        assert row["separations"] == [[x["xi_start"], x["xi_end"]] for x in direct.separations]
    # separations in it: no-impact at alpha 0.7 and 0.8 (ignore lets p_c go negative instead)
    assert [k for k, row in ref.items() if row["separations"]] == [("no-impact", 0.7), ("no-impact", 0.8)]

    out = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-c", KILL_AFTER, str(N_CUT), *SWEEP_ARGS, "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        proc.wait(timeout=300)                 # a safety net only: the kill comes after N_CUT rows
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the sweep was not killed"
    # exactly N_CUT complete rows: in the journal, in the CSV (as in the reference), no summary
    cut_journal = journal_lines(out / "sweep.jsonl")
    assert len(cut_journal) == 1 + N_CUT and cut_journal[-1].endswith(b"\n")
    _, cut = read_journal(out / "sweep.jsonl")
    assert len(cut) == N_CUT
    for key, row in cut.items():
        assert deterministic(row) == deterministic(ref[key]), key
    header, cut_rows = csv_rows(out / "sweep.csv")
    assert header == ",".join(CSV_FIELDS)
    assert cut_rows == [line for key, line in zip(spec.keys(), ref_rows) if key in cut]
    assert json.loads((out / "sweep.json").read_text())["status"] == "running"   # killed: never updated
    with open(out / "sweep.jsonl", "ab") as fh:             # as if killed in mid-write
        fh.write(b'{"row":{"alpha":0.8,"recontact":"ignore","Dd":1.6')

    res = cli([*SWEEP_ARGS, "--out", str(out), "--resume", "--json"])
    assert res.returncode == 0, res.stderr
    assert (out / "sweep.csv").read_text() == (tmp_path / "ref" / "sweep.csv").read_text()
    lines = journal_lines(out / "sweep.jsonl")
    assert lines[:1 + N_CUT] == cut_journal                 # appended to, the torn line cut off
    runs = [json.loads(line)["row"] for line in lines[1:]]
    assert len(runs) == N_RUNS                              # the N_CUT rows, then the others once each
    assert sorted((r["recontact"], r["alpha"]) for r in runs) == sorted(spec.keys())
    assert {(r["recontact"], r["alpha"]) for r in runs[N_CUT:]} == set(spec.keys()) - set(cut)
    for r in runs:
        assert deterministic(r) == deterministic(ref[r["recontact"], r["alpha"]])
    summary = json.loads(res.stdout)
    assert summary["status"] == "complete" and summary["n_done"] == N_RUNS and summary["failed"] == []
    assert [deterministic(r) for r in summary["rows"]] == [deterministic(ref[k]) for k in spec.keys()]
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
    assert capsys.readouterr().err == (f"vbi-cosim: error: argument --out: {out} already holds a sweep (sweep.jsonl); "
                                       f"continue it with: vbi-cosim sweep --resume --out {out}, or choose another "
                                       "--out\n")
    assert main([*base, "--alpha", "0.2:0.4:0.1", "--resume"]) == 2     # another sweep
    err = capsys.readouterr().err
    assert "--resume" in err and "alphas" in err
    again = run_sweep(spec, out, executor="inline", resume=True, progress=False)   # done: nothing to run
    assert again["rows"] == first["rows"] and (out / "sweep.csv").read_text() == csv_text


# The README's sweep ("vbi-cosim sweep --preset paper-rough --alpha 0.5:0.75:0.01 --recontact ignore
# no-impact impact --workers 2 --out sweep/"), on a coarser alpha grid with the quick solver
README_SWEEP = ["sweep", "--preset", "paper-rough", "--alpha", "0.5:0.75:0.05", "--recontact", "ignore", "no-impact",
                "impact", "--workers", "2", "--solver", "monolithic", "--steps", str(STEPS)]
README_RUNS = 18


@pytest.fixture(scope="module")
def readme_reference(tmp_path_factory):
    """The README sweep, uninterrupted: its CSV."""
    out = tmp_path_factory.mktemp("readme") / "sweep"
    spec = build_spec(preset="paper-rough", alphas=parse_alpha("0.5:0.75:0.05"),
                      treatments=["ignore", "no-impact", "impact"], solver="monolithic", steps=STEPS)
    assert run_sweep(spec, out, executor="inline", progress=False)["status"] == "complete"
    return (out / "sweep.csv").read_text()


def stop_after(n):
    """on_row hook: Ctrl-C (KeyboardInterrupt) once the n-th row is recorded."""
    seen = []

    def hook(key, row):
        seen.append(key)
        if len(seen) == n:
            raise KeyboardInterrupt
    return hook


@pytest.mark.parametrize("resume", [
    ["sweep", "--preset", "paper-rough", "--alpha", "0.5:0.75:0.05", "--out", "{out}", "--resume"],  # the README's
    ["sweep", "--resume", "--out", "{out}"],                                                          # the spec stored
])
def test_an_interrupted_sweep_resumes_without_repeating_its_spec(tmp_path, capsys, readme_reference, resume):
    out = str(tmp_path / "sweep")
    assert cmd_sweep(build_parser().parse_args([*README_SWEEP, "--out", out]), on_row=stop_after(N_CUT)) == 130
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"vbi-cosim: sweep interrupted; continue it with: vbi-cosim sweep --resume --out {out}")
    _, done = read_journal(tmp_path / "sweep" / "sweep.jsonl")
    assert len(done) == N_CUT
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["status"] == "interrupted"
    # the treatments, solver and steps come from the journal: the run is the README sweep's
    assert main([a.replace("{out}", out) for a in resume]) == 0, capsys.readouterr().err
    assert (tmp_path / "sweep" / "sweep.csv").read_text() == readme_reference
    assert len(journal_lines(tmp_path / "sweep" / "sweep.jsonl")) == 1 + README_RUNS   # none run twice
    assert json.loads((tmp_path / "sweep" / "sweep.json").read_text())["status"] == "complete"


@pytest.mark.parametrize("extra, message", [
    (["--recontact", "impact"], "treatments (--recontact): stored ignore no-impact impact, given impact"),
    (["--alpha", "0.5:0.7:0.1"], "alphas (--alpha): stored 6 value(s) 0.5..0.75, given 3 value(s) 0.5..0.7"),
    (["--steps", "50"], 'overrides (--steps / --modes): stored {"steps": 100}, given {"steps": 50}'),
    (["--solver", "cosim"], 'solver (--solver): stored "monolithic", given "cosim"'),
    (["--preset", "paper-smooth"], "source (--preset / SCENARIO.toml): stored paper-rough, given paper-smooth"),
])
def test_resume_with_another_spec_names_what_differs(tmp_path, capsys, extra, message):
    out = tmp_path / "sweep"
    spec = build_spec(preset="paper-rough", alphas=parse_alpha("0.5:0.75:0.05"), treatments=["ignore", "no-impact",
                      "impact"], solver="monolithic", steps=STEPS)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, executor="inline", progress=False, on_row=stop_after(2))
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    capsys.readouterr()
    journal = (out / "sweep.jsonl").read_bytes()
    assert main(["sweep", "--resume", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err == (f"vbi-cosim: error: argument --resume: {out / 'sweep.jsonl'} holds another sweep, differs in "
                   f"{message}; continue it with: vbi-cosim sweep --resume --out {out}\n")
    assert (out / "sweep.jsonl").read_bytes() == journal                     # untouched


def test_resume_of_nothing_and_spec_from_manifest(tmp_path, capsys):
    assert main(["sweep", "--resume", "--out", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err == ("vbi-cosim: error: give a scenario: --preset NAME or SCENARIO.toml (--resume: "
                                       f"{tmp_path / 'none' / 'sweep.jsonl'} holds no sweep to continue)\n")
    assert not (tmp_path / "none").exists()
    assert main(["sweep", "--preset", "paper-rough", "--out", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err == ("vbi-cosim: error: argument --alpha: required, START:STOP:STEP "
                                       "(e.g. 0.05:1:0.05)\n")
    # a scenario file's sweep, per-vehicle treatments included, is rebuilt from its manifest
    path = ROOT / "examples" / "highway_3span_iso_c.toml"          # three vehicles
    spec = build_spec(path=path, alphas=(0.1, 0.2), treatments=["no-impact", ("impact", "ignore", "no-impact")],
                      solver="monolithic", steps=STEPS)
    again = spec_from_manifest(json.loads(json.dumps(spec.manifest())))
    assert again == spec and again.treatments == ("no-impact", ("impact", "ignore", "no-impact"))
    assert again.keys() == spec.keys() == [("no-impact", 0.1), ("no-impact", 0.2), ("impact,ignore,no-impact", 0.1),
                                           ("impact,ignore,no-impact", 0.2)]
    with pytest.raises(SweepError, match="version"):
        spec_from_manifest({**spec.manifest(), "version": 99})


def test_the_interrupt_hint_is_a_command_that_continues_the_sweep(tmp_path, readme_reference):
    """Ctrl-C (SIGINT) in a sweep of the process pool: exit code 130, and the last line's
    command, run as printed (a shell, the venv's bin on PATH, the same folder), ends the sweep."""
    proc = subprocess.run([sys.executable, "-c", INTERRUPT_AFTER, str(N_CUT), *README_SWEEP, "--out", "sweep/"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 130, proc.stderr
    last = proc.stderr.splitlines()[-1]
    prefix = "vbi-cosim: sweep interrupted; continue it with: "
    assert last == prefix + "vbi-cosim sweep --resume --out sweep/"
    _, done = read_journal(tmp_path / "sweep" / "sweep.jsonl")
    assert len(done) == N_CUT
    bindir = Path(sys.executable).parent
    assert (bindir / "vbi-cosim").is_file(), "the console script (pip install -e .)"
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}
    command = last[len(prefix):]
    assert shlex.split(command)[0] == "vbi-cosim"
    res = subprocess.run(command, shell=True, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "sweep" / "sweep.csv").read_text() == readme_reference
    assert len(journal_lines(tmp_path / "sweep" / "sweep.jsonl")) == 1 + README_RUNS


def test_the_dask_extra_installs_from_a_checkout(monkeypatch):
    """The README's install line names an extra pyproject.toml has, and a sweep on dask without
    dask.distributed says that line."""
    try:
        import tomllib
    except ImportError:   # Python 3.10
        import tomli as tomllib
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert [d.split(">")[0] for d in extras["dask"]] == ["distributed"]
    assert ".venv/bin/pip install -e '.[dask]'" in (ROOT / "README.md").read_text()
    monkeypatch.setitem(sys.modules, "distributed", None)           # as if not installed
    spec = build_spec(preset="paper-smooth", alphas=(0.3,), solver="monolithic")
    with pytest.raises(SweepError) as exc:
        run_sweep(spec, None, executor="dask", scheduler="tcp://127.0.0.1:1", progress=False)
    assert str(exc.value) == ("argument --executor dask: needs dask.distributed, the 'dask' extra: pip install -e "
                              "'.[dask]' in the checkout (e.g. .venv/bin/pip install -e '.[dask]')")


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
    here = f"{os.uname().nodename}:{os.getpid()}"
    assert len(dask[1]["rows"]) == 2 and here not in {r["worker"] for r in dask[1]["rows"]}   # on the workers
    # the separation path is in it: no-impact at alpha 0.62 and 0.7 separate (ignore never records one)
    assert [(r["recontact"], r["alpha"]) for r in dask[0]["rows"] if r["n_separations"]] == [
        ("no-impact", 0.62), ("no-impact", 0.7)]
    # the co-simulation's coupling statistics too (iterations and residuals are deterministic)
    assert [r["coupling"] for r in dask[1]["rows"]] == [r["coupling"] for r in pool[1]["rows"]]
    assert all(r["coupling"]["macro_steps"] >= STEPS for r in dask[1]["rows"])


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
        instances, n_path = system.fmus, len(sys.path)
        first = solve(sc, system=system)
        system.reconfigure(other)
        second = solve(other, system=system)
        assert system.fmus == instances and len(instances) == 2 and len(sys.path) == n_path
        v = other.vehicles[0]
        two = other.with_(vehicles=(v, Vehicle(v.M1, v.M2, v.k, v.c, 5.0)))
        with pytest.raises(ParameterError, match="vehicles"):
            system.reconfigure(two)
        with pytest.raises(ParameterError, match="n_modes"):   # more than the bridge FMU's modal slots
            system.reconfigure(other.with_(n_modes=system.n_modal + 1))
    assert second.Dd == solve_cosim(other).Dd
    # the co-simulation against the monolithic solver: measured 4.7e-13 (coupling tolerance 1e-10)
    assert first.Dd == pytest.approx(solve(sc).Dd, rel=3e-11)


# -- scenario files ------------------------------------------------------------------------------------
def test_scenario_file_alpha_is_the_presets_speed_ratio(tmp_path):
    path = ROOT / "examples" / "paper_rough.toml"
    spec = build_spec(path=path, alphas=(0.3, 0.62), treatments=["no-impact"], solver="monolithic")
    rows = run_sweep(spec, None, executor="inline", progress=False)["rows"]
    assert [(r["recontact"], r["alpha"]) for r in rows] == [("no-impact", 0.3), ("no-impact", 0.62)]
    for row in rows:
        # one definition of alpha (scenario.speed_from_alpha): the same speed, bit for bit
        ref = solve(paper_scenario(row["alpha"], rough=True, recontact="no-impact"))
        assert (row["Dd"], row["Dm"]) == (ref.Dd, ref.Dm)
        assert row["n_separations"] == len(ref.separations) == (0 if row["alpha"] == 0.3 else 4)
        assert row["separations"] == [[x["xi_start"], x["xi_end"]] for x in ref.separations]


def test_alpha_in_a_file_and_in_a_sweep_is_the_same_speed_on_three_spans(tmp_path):
    """The 30 + 40 + 30 m example: [speed] alpha = 0.1 in the file and a sweep of the file at
    alpha 0.1 give one speed, alpha omega_1 L / pi with L the longest span (40 m) and omega_1
    the bridge's first natural frequency, and the same D_d.  (A sweep once used the first
    span: 17.45 against 23.26 m/s.)  D_d 1.3280: measured with the file's three two-axle trucks."""
    from vbi_cosim.scenario_file import load_scenario
    from vbi_kernels.bridge.beam import natural_frequencies

    text = (ROOT / "examples" / "highway_3span_iso_c.toml").read_text()
    assert "v0_kmh = 90.0" in text
    path = tmp_path / "alpha.toml"
    path.write_text(text.replace("v0_kmh = 90.0", "alpha = 0.1"))
    sc, _ = load_scenario(path)
    omega_1 = float(natural_frequencies(sc.beam, 1)[0])
    assert sc.speed.v0 == pytest.approx(0.1 * omega_1 * 40.0 / np.pi, rel=1e-14)
    assert sc.speed.v0 == pytest.approx(23.26, abs=0.01)
    spec = build_spec(path=path, alphas=(0.1,), treatments=["no-impact"], solver="monolithic")
    assert spec.scenario(0.1, "no-impact").speed.v0 == sc.speed.v0
    (row,) = run_sweep(spec, None, executor="inline", progress=False)["rows"]
    direct = solve(sc.with_(recontact="no-impact"))
    assert (row["Dd"], row["Dm"]) == (direct.Dd, direct.Dm)
    assert row["Dd"] == pytest.approx(1.3280, abs=1e-4)


def test_a_run_the_solver_stops_is_a_row_with_its_error(tmp_path):
    spec = build_spec(preset="paper-rough", alphas=(0.4,), treatments=["no-impact"], solver="cosim",
                      cosim={"max_iter": 1, "tol": 1e-14})
    summary = run_sweep(spec, tmp_path / "s", executor="inline", progress=False)
    (row,) = summary["rows"]
    assert summary["n_solver_errors"] == 1 and "did not converge" in row["error"] and row["Dd"] is None
    _, journal = read_journal(tmp_path / "s" / "sweep.jsonl")
    assert list(journal) == [("no-impact", 0.4)]


def test_a_sweep_keeps_each_runs_fmu_warnings(tmp_path):
    """The FMUs' warnings reach each run's row, the last step's included (end_run terminates
    the FMUs after the run), in a worker that reuses one system: --recontact ignore keeps the
    wheel on in tension at alpha = 0.64 (one warning), not at 0.3 (none); a fresh run says the same."""
    alphas = (0.64, 0.3, 0.64)
    spec = build_spec(preset="paper-rough", alphas=alphas[:2], treatments=["ignore"], solver="cosim", steps=STEPS)
    rows = {r["alpha"]: r for r in run_sweep(spec, tmp_path / "s", workers=1, progress=False)["rows"]}
    fresh = solve_cosim(paper_scenario(0.64, rough=True, recontact="ignore", steps=STEPS)).extra["fmu_warnings"]
    assert len(fresh) == 1 and rows[0.64]["fmu_warnings"] == fresh and rows[0.3]["fmu_warnings"] == []
    sc = [paper_scenario(a, rough=True, recontact="ignore", steps=STEPS) for a in alphas]
    with CosimSystem(sc[0]) as system:                     # reconfigure after a run keeps its warnings too
        solve(sc[0], system=system)
        for scenario in sc[1:]:
            system.reconfigure(scenario)
            solve(scenario, system=system)
        system.end_run()
        assert system.fmu_warnings == fresh + fresh
