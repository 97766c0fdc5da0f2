"""The command line: JSON contracts and the bad-input contract (exit 2, one line)."""
import ast
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from vbi_cosim.cli import build_parser, check_reproduction_flags, main
from master.fmu_system import solve_cosim
from master.scenario import paper_scenario

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def frequencies(n, spans, EI, rhoA, top):
    """The first n natural frequencies (rad/s, below ``top``) of a continuous beam on rigid
    supports, pinned at both ends, independently of vbi_bridge: the roots in omega of
    det K(omega) = 0, K the rotational dynamic stiffness of the support rotations, assembled from each
    span's near-end stiffness S and carry-over C (Euler-Bernoulli, b^4 = omega^2 rhoA / EI,
    L = b l):  S = EI b (cosh L sin L - sinh L cos L) / (1 - cosh L cos L),
    C = EI b (sinh L - sin L) / (1 - cosh L cos L).  Sign changes of det K at its poles are
    not roots (|det| is large there)."""
    n_s = len(spans)

    def det(omega):
        K = np.zeros((n_s + 1, n_s + 1))
        for s, (l, E, m) in enumerate(zip(spans, EI, rhoA)):
            b = (omega**2 * m / E) ** 0.25
            L = b * l
            ch, sh, c, si = math.cosh(L), math.sinh(L), math.cos(L), math.sin(L)
            S, C = ch * si - sh * c, sh - si
            K[s:s + 2, s:s + 2] += E * b / (1 - ch * c) * np.array([[S, C], [C, S]])
        return np.linalg.det(K)

    grid = np.linspace(top * 1e-3, top, 4001)
    values = [det(w) for w in grid]
    roots = []
    for lo, hi, f_lo, f_hi in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if f_lo * f_hi < 0:
            root = brentq(det, lo, hi, xtol=1e-15, rtol=1e-15)
            if abs(det(root)) < 1e-6 * (abs(f_lo) + abs(f_hi)):
                roots.append(root)
    assert len(roots) >= n
    return np.array(roots[:n])


def test_modes_json_matches_table(capsys):
    code, out, _ = run_cli(capsys, "modes", "--spans", "10", "10", "10", "-n", "6", "--json")
    assert code == 0
    data = json.loads(out)
    # the published lambda = l (omega^2 rhoA / EI)^(1/4) (4 decimals) and the roots, EI = rhoA = 1
    np.testing.assert_allclose(data["lambda"], [3.1416, 3.5564, 4.2975, 6.2832, 6.7076, 7.4295], atol=1e-4)
    omega = frequencies(6, [10.0] * 3, [1.0] * 3, [1.0] * 3, top=0.6)   # (measured: <= 1 ulp apart)
    np.testing.assert_allclose(data["omega"], omega, rtol=1e-14)
    assert data["provenance"]["beam"]["spans"] == [10.0, 10.0, 10.0] and data["provenance"]["n_modes"] == 6
    np.testing.assert_allclose(data["lambda"], 10.0 * np.sqrt(omega), rtol=1e-14)
    assert data["lambda"][0] == pytest.approx(math.pi, rel=1e-14)
    assert data["lambda"][3] == pytest.approx(2 * math.pi, rel=1e-14)


def test_modes_clamped_and_per_span_sections(capsys):
    code, out, _ = run_cli(capsys, "modes", "--spans", "1", "1", "--ends", "clamped", "-n", "4", "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(data["lambda"], [3.9266, 4.7300, 7.0686, 7.8532], atol=1e-4)
    # two equal spans, outer ends clamped: a symmetric mode has no rotation over the middle
    # support (each span clamped-clamped: cos L cosh L = 1), an antisymmetric one no moment
    # there (clamped-pinned: tan L = tanh L)
    cc = [brentq(lambda L: math.cos(L) * math.cosh(L) - 1, a, a + 1, xtol=1e-15) for a in (4.2, 7.4)]
    cp = [brentq(lambda L: math.tan(L) - math.tanh(L), a, a + 0.5, xtol=1e-15) for a in (3.7, 6.9)]
    np.testing.assert_allclose(data["lambda"], sorted(cc + cp), rtol=1e-14)
    np.testing.assert_allclose(data["omega"], np.square(sorted(cc + cp)), rtol=1e-14)   # l = EI = rhoA = 1
    code, out, _ = run_cli(capsys, "modes", "--spans", "20", "30", "--EI", "4e10", "6e10", "--rhoA", "1e4", "-n", "2")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].split() == ["i", "omega", "(rad/s)", "f", "(Hz)", "lambda"] and len(lines) == 3
    table = np.array([[float(v) for v in line.split()] for line in lines[1:]])
    omega = frequencies(2, [20.0, 30.0], [4e10, 6e10], [1e4, 1e4], top=120.0)
    np.testing.assert_array_equal(table[:, 0], [1, 2])
    np.testing.assert_allclose(table[:, 1], omega, rtol=6e-8)                  # printed to 8 digits
    np.testing.assert_allclose(table[:, 2], omega / (2 * math.pi), rtol=6e-6)  # 6 digits
    np.testing.assert_allclose(table[:, 3], 20.0 * (omega**2 * 1e4 / 4e10) ** 0.25, rtol=0, atol=5e-7)


def test_run_json_fields(capsys):
    code, out, _ = run_cli(capsys, "run", "--preset", "paper-rough", "--alpha", "0.65", "--recontact", "no-impact", "--json")
    assert code == 0
    data = json.loads(out)
    for key in ("Dd", "Dm", "min_contact_force_ratio", "separations", "impacts", "n_steps", "wall_s"):
        assert key in data
    ref = solve_cosim(paper_scenario(0.65, rough=True, recontact="no-impact")).summary()   # the default solver
    for key in ("Dd", "Dm", "min_contact_force_ratio", "n_steps", "Dd_points", "static_deflection"):
        assert data[key] == ref[key], key
    assert data["separations"] == ref["separations"] and data["impacts"] == ref["impacts"] == []
    assert data["separations"], "separation expected at alpha = 0.65"
    for sep in data["separations"]:
        assert set(sep) >= {"t_start", "t_end", "x_start", "x_end", "xi_start", "xi_end"}
        assert 0 <= sep["xi_start"] < sep["xi_end"] <= 1
        assert sep["xi_start"] == pytest.approx(sep["x_start"] / 25.0, rel=1e-14)
    prov = data["provenance"]       # where it came from: docs/results.md
    assert prov["solver"] == {"name": "cosim", "scheme": "implicit", "acceleration": "newton", "coupling_tol": 1e-10,
                              "vehicle_fmus": "fleet"}
    assert prov["scenario"] == data["scenario"] and prov["scenario"]["alpha"] == 0.65
    assert prov["scenario"]["roughness_reading"].startswith("r(x) = (d/2)(1 - cos 2 pi x / l_bar)")
    assert set(prov["packages"]) == {"numpy", "scipy", "fmpy", "pythonfmu"} and prov["version"]


def test_run_flags_change_the_solution(capsys):
    _, a, _ = run_cli(capsys, "run", "--preset", "paper-smooth", "--alpha", "0.3", "--json")
    _, b, _ = run_cli(capsys, "run", "--preset", "paper-smooth", "--alpha", "0.3", "--steps", "400",
                      "--integrator", "newmark", "--modes", "4", "--json")
    a, b = json.loads(a), json.loads(b)
    ref_a = solve_cosim(paper_scenario(0.3))
    ref_b = solve_cosim(paper_scenario(0.3, steps=400, integrator="newmark", n_modes=4))
    for data, ref in ((a, ref_a), (b, ref_b)):
        assert (data["Dd"], data["Dm"], data["n_steps"]) == (ref.Dd, ref.Dm, ref.n_steps)
    assert (a["n_steps"], b["n_steps"]) == (200, 400)
    # two discretisations of one crossing: close (measured 1.7e-3), not equal
    assert a["Dd"] != b["Dd"] and abs(a["Dd"] - b["Dd"]) < 0.01


@pytest.mark.parametrize("args, names", [
    (["run", "--alpha", "-1"], "alpha"),
    (["run", "--alpha", "0"], "alpha"),
    (["run", "--alpha", "nan"], "--alpha"),
    (["run", "--modes", "0"], "--modes"),
    (["run", "--steps", "x"], "--steps"),
    (["run", "--kappa", "-0.5"], "kappa"),
    (["run", "--theta", "0.9"], "theta"),
    (["run", "--preset", "nope"], "--preset"),
    (["run", "--recontact", "bounce"], "--recontact"),
    (["run", "--bogus"], "--bogus"),
    (["modes", "--spans", "10", "-3"], "spans"),
    (["modes", "--spans", "10", "--EI", "0"], "EI"),
    (["modes", "--spans", "10", "--rhoA", "-1"], "rhoA"),
    (["modes", "--spans", "10", "--ends", "free"], "ends"),
    (["modes", "--spans", "10", "-n", "0"], "-n"),
    (["frobnicate"], "frobnicate"),
    (["ssp", str(ROOT / "examples" / "paper_smooth.toml"), "--out", "x.ssp"], "contact = 'rigid'"),
    (["ssp", "--preset", "paper-smooth", "--alpha", "-1", "--out", "x.ssp"], "alpha"),
    (["ssp", "--preset", "paper-rough"], "--out"),
])
def test_bad_input_exits_2_with_one_line_naming_the_field(capsys, args, names):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert names in lines[0]


def test_entry_point_exit_code():
    """The real process: ``python -m vbi_cosim`` with a bad flag exits 2, prints one line."""
    proc = subprocess.run([sys.executable, "-m", "vbi_cosim", "run", "--alpha", "-2"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "alpha" in proc.stderr


@pytest.mark.parametrize("flag", ["--csv", "--figure"])
def test_an_output_path_in_no_folder_is_refused_before_the_run(tmp_path, capsys, flag):
    """A mistyped --csv or --figure path: one line naming the flag and the path, exit 2,
    before the run (a result computed first would be lost to it); a folder as the path too."""
    missing = str(tmp_path / "no" / "such" / "out.png")
    code, out, err = run_cli(capsys, "run", "--preset", "paper-smooth", "--solver", "monolithic", flag, missing)
    assert code == 2 and out == "" and err.strip() == (f"vbi-cosim: error: argument {flag}: cannot write "
                                                       f"{missing!r}: no folder {str(tmp_path / 'no' / 'such')!r}")
    code, out, err = run_cli(capsys, "run", "--preset", "paper-smooth", "--solver", "monolithic", flag, str(tmp_path))
    assert code == 2 and f"argument {flag}: " in err and "is a folder" in err and len(err.strip().splitlines()) == 1


def test_a_reader_that_goes_away_ends_the_run_without_a_traceback():
    """``vbi-cosim ... | head``: stdout's reader is gone before anything is written (the pipe's
    read end closed first); the command ends with 128 + SIGPIPE and nothing on stderr."""
    read, write = os.pipe()
    os.close(read)
    proc = subprocess.run([sys.executable, "-m", "vbi_cosim", "modes", "--spans", "25", "--EI", "5e10",
                           "--rhoA", "1e4", "-n", "3"], stdout=write, stderr=subprocess.PIPE, text=True)
    os.close(write)
    assert proc.returncode == 128 + signal.SIGPIPE and proc.stderr == ""


# -- the reproduction's options and the commands' ----------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--out", "{tmp}/x", "run", "--preset", "paper-smooth"],
     "argument --out {tmp}/x: an option of the reproduction (vbi-cosim without a command), not of 'run'; "
     "'run' writes the histories with --csv PATH"),
    (["--solver", "monolithic", "run"],
     "argument --solver monolithic: an option of the reproduction (vbi-cosim without a command), not of 'run'; "
     "give it after the command: vbi-cosim run ... --solver NAME"),
    (["--out", "{tmp}/x", "sweep", "--preset", "paper-smooth", "--alpha", "0.1:0.2:0.1"],
     "argument --out {tmp}/x: an option of the reproduction (vbi-cosim without a command), not of 'sweep'; "
     "give it after the command: vbi-cosim sweep ... --out DIR"),
    (["--workers", "3", "sweep", "--resume", "--out", "{tmp}/x"],
     "argument --workers 3: an option of the reproduction (vbi-cosim without a command), not of 'sweep'; "
     "give it after the command: vbi-cosim sweep ... --workers N"),
    (["--quick", "modes", "--spans", "10"],
     "argument --quick: an option of the reproduction (vbi-cosim without a command), not of 'modes'; "
     "'modes' has no --quick"),
    (["--out", "{tmp}/x", "plot", "{tmp}"],
     "argument --out {tmp}/x: an option of the reproduction (vbi-cosim without a command), not of 'plot'; "
     "'plot' writes into RESULT_DIR or --dest DIR"),
])
def test_reproduction_options_before_a_command_are_refused(capsys, tmp_path, args, message):
    """`vbi-cosim --out X run ...` used to ignore --out: now exit 2, one line naming the flag
    and its value, and nothing written."""
    code, out, err = run_cli(capsys, *[a.replace("{tmp}", str(tmp_path)) for a in args])
    assert (code, out) == (2, "")
    assert err == f"vbi-cosim: error: {message.replace('{tmp}', str(tmp_path))}\n"
    assert list(tmp_path.iterdir()) == []


def test_run_csv_is_where_run_writes(capsys, tmp_path):
    """The option 'run' has instead: --csv writes the histories there."""
    path = tmp_path / "h.csv"
    code, out, _ = run_cli(capsys, "run", "--preset", "paper-smooth", "--alpha", "0.3", "--solver", "monolithic",
                           "--steps", "50", "--csv", str(path), "--json")
    assert code == 0 and json.loads(out)["n_steps"] >= 50
    from master.solver import solve
    solve(paper_scenario(0.3, steps=50)).write_csv(tmp_path / "direct.csv")
    assert path.read_text() == (tmp_path / "direct.csv").read_text()


# -- help ----------------------------------------------------------------------------------------
COMMANDS = ([], ["modes"], ["run"], ["plot"], ["sweep"])


def help_entries(capsys, monkeypatch, command):
    """{option or positional: its help text} as ``vbi-cosim COMMAND --help`` prints them."""
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit) as exc:
        main([*command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    entries, current = {}, None
    for line in text.splitlines():
        if re.match(r"^  \S", line):                   # '  --flag ARG    help' or '  --flag ARG' alone
            name, *rest = re.split(r"\s{2,}", line.strip(), maxsplit=1)
            current = name
            entries[name] = rest[0] if rest else ""
        elif current is not None and re.match(r"^ {3,}\S", line):
            entries[current] = f"{entries[current]} {line.strip()}".strip()   # help on the next lines
        else:
            current = None                              # a blank line, a section title
    return text, entries


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: " ".join(c) or "reproduction")
def test_every_option_of_every_command_has_help(capsys, monkeypatch, command):
    text, entries = help_entries(capsys, monkeypatch, command)
    assert "-h, --help" in entries and len(entries) >= 3, text
    assert [name for name, help in entries.items() if not help] == [], text


def test_help_of_integrator_and_the_reproductions_folders(capsys, monkeypatch):
    _, run = help_entries(capsys, monkeypatch, ["run"])
    (integrator,) = [h for name, h in run.items() if name.startswith("--integrator")]
    assert integrator == ("time integration: wilson (Wilson-theta, theta from --theta, default) or newmark "
                          "(average acceleration)")
    _, top = help_entries(capsys, monkeypatch, [])
    assert top["--out DIR"] == ("output folder of the reproduction (default results/ with --solver cosim, "
                                "results-monolithic/ with --solver monolithic); its files are replaced")


# -- the README's commands -------------------------------------------------------------------------


def readme_commands():
    """Every ``vbi-cosim ...`` line of the README's bash blocks (continuations joined)."""
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    lines = [line for block in blocks for line in block.replace("\\\n", " ").splitlines()]
    return [words[1:] for words in map(lambda line: shlex.split(line, comments=True), lines)
            if words[:1] == ["vbi-cosim"]]


def test_readme_says_how_to_reach_the_command():
    text = (ROOT / "README.md").read_text()
    using = text[text.index("## Using it"):]
    assert "`. .venv/bin/activate`" in using and "`.venv/bin/vbi-cosim`" in using
    assert re.search(r"```bash\n\. \.venv/bin/activate\n", using)
    assert len(readme_commands()) == 18


@pytest.mark.parametrize("words", readme_commands(), ids=lambda w: " ".join(w) or "reproduction")
def test_readme_commands_parse(words):
    """Each README command is one this CLI takes (the runs themselves are the other tests')."""
    args = build_parser().parse_args(words)
    if args.command is not None:
        check_reproduction_flags(args)
    scenario = getattr(args, "scenario", None)
    assert scenario is None or (ROOT / scenario).is_file()


# -- no private name across modules ----------------------------------------------------------------
PROJECT = ("master", "vbi_bridge", "vbi_vehicle")


def private_imports(path):
    """'path: from M import _name' and 'path: M._name' for the project's modules M."""
    tree = ast.parse(path.read_text())
    rel = path.relative_to(ROOT).as_posix()
    modules, found = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").split(".")[0] in PROJECT):
            source = "." * node.level + (node.module or "")
            for alias in node.names:
                if alias.name.startswith("_"):
                    found.append(f"{rel}: from {source} import {alias.name}")
                elif node.module in PROJECT:                  # from master import sweep
                    modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PROJECT:
                    modules.add(alias.asname or alias.name)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.endswith("__"):
            try:
                base = ast.unparse(node.value)
            except Exception:   # noqa: BLE001
                continue
            if base in modules:
                found.append(f"{rel}: {base}.{node.attr}")
    return found


def test_no_private_name_is_imported_from_another_module():
    files = [*ROOT.glob("master/*.py"), *ROOT.glob("vbi_cosim/*.py"), *ROOT.glob("vbi_kernels/**/*.py"),
             *ROOT.glob("tests/*.py"), *ROOT.glob("benchmarks/*.py"), ROOT / "build_fmus.py",
             *ROOT.glob("fmus/**/*.py")]
    found = sorted(f for path in files for f in private_imports(path))
    assert len(files) > 40
    assert found == [], found


def test_ssp_writes_a_valid_package_of_a_preset_and_warns_of_too_few_steps(capsys, tmp_path):
    """``vbi-cosim ssp``: the package master.ssp writes (tests/test_fmu_hosts.py runs them),
    and a warning when the step does not resolve the wheel on its tyre (omega_t h > 0.3)."""
    from fmpy.ssp.ssd import read_ssd

    code, out, err = run_cli(capsys, "ssp", "--preset", "paper-rough", "--steps", "400", "--out",
                             str(tmp_path / "rough.ssp"))
    assert code == 0 and err == "" and "rough.ssp: paper-rough, 1 vehicle(s)" in out
    assert "steps of 0.000444852 s" in out                  # the crossing's 0.177941 s in 400
    ssd = read_ssd(str(tmp_path / "rough.ssp"))            # validates against the SSP 1.0 schema
    assert [c.name for c in ssd.system.elements] == ["bridge", "vehicle1"]
    code, out, err = run_cli(capsys, "ssp", "--preset", "paper-smooth", "--steps", "50", "--out",
                             str(tmp_path / "coarse.ssp"))
    assert code == 0 and "omega_t h = 1.11 > 0.3" in err and (tmp_path / "coarse.ssp").is_file()
    # the README's command: a scenario file with three vehicles on tyres
    words = next(w for w in readme_commands() if w[:1] == ["ssp"])
    code, out, err = run_cli(capsys, *[str(ROOT / w) if w.endswith(".toml") else w for w in words[:-1]],
                             str(tmp_path / "highway.ssp"))
    assert code == 0 and "3 vehicle(s)" in out
    elements = [c.name for c in read_ssd(str(tmp_path / "highway.ssp")).system.elements]
    assert elements == ["bridge", "vehicle1", "vehicle2", "vehicle3"]


def test_run_hands_on_the_fmus_warnings_naming_the_fmu(capsys):
    """A warning an FMU logged about an accepted step reaches the user on stderr, one line
    naming the FMU instance (here: --recontact ignore keeps the wheel on in tension)."""
    code, out, err = run_cli(capsys, "run", "--preset", "paper-rough", "--alpha", "0.64", "--recontact", "ignore")
    assert code == 0 and "D_d = " in out
    lines = [line for line in err.strip().splitlines() if not line.startswith("vbi-cosim: warning: ")]   # sanity's
    assert len(lines) == 1 and lines[0].startswith("vbi-cosim: warning from FMU vehicle0: t = "), err
    assert "rigid contact carries tension" in lines[0]
