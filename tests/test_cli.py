"""The command line: JSON contracts and the bad-input contract (exit 2, one line)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from master.cli import main


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_modes_json_matches_table(capsys):
    code, out, _ = run_cli(capsys, "modes", "--spans", "10", "10", "10", "-n", "6", "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(data["lambda"], [3.1416, 3.5564, 4.2975, 6.2832, 6.7076, 7.4295], atol=1e-4)
    omega = np.array(data["omega"])
    np.testing.assert_allclose(omega, np.array(data["lambda"]) ** 2 / 100.0, rtol=1e-12)  # EI = rhoA = 1


def test_modes_clamped_and_per_span_sections(capsys):
    code, out, _ = run_cli(capsys, "modes", "--spans", "1", "1", "--ends", "clamped", "-n", "4", "--json")
    assert code == 0
    np.testing.assert_allclose(json.loads(out)["lambda"], [3.9266, 4.7300, 7.0686, 7.8532], atol=1e-4)
    code, out, _ = run_cli(capsys, "modes", "--spans", "20", "30", "--EI", "4e10", "6e10", "--rhoA", "1e4", "-n", "2")
    assert code == 0 and "omega" in out


def test_run_json_fields(capsys):
    code, out, _ = run_cli(capsys, "run", "--preset", "paper-rough", "--alpha", "0.65", "--recontact", "no-impact", "--json")
    assert code == 0
    data = json.loads(out)
    for key in ("Dd", "Dm", "min_contact_force_ratio", "separations", "impacts", "n_steps", "wall_s"):
        assert key in data
    assert data["separations"], "separation expected at alpha = 0.65"
    for sep in data["separations"]:
        assert set(sep) >= {"t_start", "t_end", "x_start", "x_end", "xi_start", "xi_end"}
        assert 0 <= sep["xi_start"] < sep["xi_end"] <= 1
        assert sep["xi_start"] == pytest.approx(sep["x_start"] / 25.0)


def test_run_flags_change_the_solution(capsys):
    _, a, _ = run_cli(capsys, "run", "--preset", "paper-smooth", "--alpha", "0.3", "--json")
    _, b, _ = run_cli(capsys, "run", "--preset", "paper-smooth", "--alpha", "0.3", "--steps", "400",
                      "--integrator", "newmark", "--modes", "4", "--json")
    a, b = json.loads(a), json.loads(b)
    assert b["n_steps"] >= 400 and a["n_steps"] < 400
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
])
def test_bad_input_exits_2_with_one_line_naming_the_field(capsys, args, names):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert names in lines[0]


def test_entry_point_exit_code():
    """The real process: ``python -m master`` with a bad flag exits 2, prints one line."""
    proc = subprocess.run([sys.executable, "-m", "master", "run", "--alpha", "-2"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "alpha" in proc.stderr
