"""Scenario files (vbi_cosim.scenario_file, ``vbi-cosim run SCENARIO.toml``): the examples' contents,
the paper's files are the presets, a file runs the crossing built by hand, every bad input is
one line naming its key (exit 2).  The examples' numbers: tests/test_examples.py."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from scipy.optimize import brentq

from vbi_cosim.cli import main
from master.solver import solve
from master.scenario import Scenario, preset
from vbi_cosim.scenario_file import load_scenario, loads_scenario, solve_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.roughness import ISO8608, Harmonic, Profile
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.model import Vehicle
from vbi_kernels.vehicle.presets import half_car

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# -- the examples ------------------------------------------------------------------------
def test_paper_files_are_the_presets():
    smooth, options = load_scenario(EXAMPLES / "paper_smooth.toml")
    assert smooth == preset("paper-smooth")           # dataclass equality: every field, exactly
    assert options["solver"] == "cosim"
    rough, _ = load_scenario(EXAMPLES / "paper_rough.toml")
    assert rough == preset("paper-rough", alpha=0.64)
    assert rough.meta["alpha"] == 0.64


def test_paper_file_gives_the_presets_Dd_through_the_cli(capsys):
    code, a, _ = run_cli(capsys, "run", EXAMPLES / "paper_rough.toml", "--solver", "monolithic", "--json")
    assert code == 0
    code, b, _ = run_cli(capsys, "run", "--preset", "paper-rough", "--alpha", "0.64", "--solver", "monolithic", "--json")
    assert code == 0
    a, b = json.loads(a), json.loads(b)
    assert a["solver"] == "monolithic"                 # the flag overrides the file's cosim
    for key in ("Dd", "Dm", "min_contact_force_ratio", "n_steps"):
        assert a[key] == b[key]
    assert a["separations"] == b["separations"] and len(a["separations"]) == 4


# (each example against independent values: tests/test_examples.py)
def test_examples_text_output(capsys):
    code, out, _ = run_cli(capsys, "run", EXAMPLES / "railway_10_vehicle_train.toml")
    assert code == 0
    scenario, _ = load_scenario(EXAMPLES / "railway_10_vehicle_train.toml")
    ref = solve(scenario)                      # the file's solver, called directly
    lines = out.splitlines()
    assert lines[0] == ("railway 10-car train: 10 vehicle(s), recontact = impact, 10 modes, 500 steps "
                        "(wilson, monolithic)")
    assert lines[1] == (f"  D_d = {ref.Dd:.4f}   D_m = {ref.Dm:.4f}   "
                        f"min p_c/W = {ref.min_contact_force_ratio:.4f}")


def test_highway_and_railway_contents():
    hw, _ = load_scenario(EXAMPLES / "highway_3span_iso_c.toml")
    assert hw.beam.spans == (30.0, 40.0, 30.0) and hw.n_modes == 12 and hw.damping == 0.02
    assert [v.offset for v in hw.vehicles] == [0.0, 25.0, 50.0] and all(v.n_axles == 2 for v in hw.vehicles)
    np.testing.assert_array_equal(hw.vehicles[0].K, half_car().K)         # the half-car preset, written out
    assert hw.roughness == ISO8608("C", seed=1, n_min=0.05, n_max=0.5, n_waves=200)
    assert hw.speed.v0 == pytest.approx(25.0) and hw.contact == "compliant" and hw.tyre.stiffness == 2.0e6
    assert hw.steps == 1244                    # macro_step 0.005 s over (100 + 50 + 5.5) m at 25 m/s
    rail, _ = load_scenario(EXAMPLES / "railway_10_vehicle_train.toml")
    assert [v.offset for v in rail.vehicles] == [25.0 * s for s in range(10)]
    v = rail.vehicles[0]
    assert v.M1 + v.M2 == pytest.approx(5e4) and v.M1 / v.M2 == pytest.approx(0.15)
    assert math.sqrt(v.k / v.M2) == pytest.approx(2 * math.pi * 1.0)           # f_v = 1 Hz
    assert v.c / (2 * v.M2 * math.sqrt(v.k / v.M2)) == pytest.approx(0.2)
    assert rail.roughness == Harmonic(-0.002, 8.0) and rail.speed.v0 == pytest.approx(200 / 3.6)


# -- the schema in detail ------------------------------------------------------------------
BASE = """\
name = "test"
[bridge]
spans = [25.0]
EI = 5e10
rhoA = 1e4
[[vehicles]]
M1 = 25000.0
M2 = 100000.0
k = 1.4e7
c = 2.9e5
[speed]
v0 = 50.0
[solver]
solver = "monolithic"
steps = 50
"""


def edit(*pairs, base=BASE):
    text = base
    for old, new in pairs:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def test_ratio_keys_against_closed_forms():
    text = edit(("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5",
                 "kappa = 0.4\nkappa0 = 0.2\nOmega = 2.0\nzeta_v = 0.1"),
                ("spans = [25.0]", "spans = [20.0, 30.0]"), ("v0 = 50.0", "alpha = 0.3"))
    s, _ = loads_scenario(text)
    # omega_1 of two pinned spans 20 + 30 m (one EI, rhoA), independently of vbi_bridge: the
    # rotational dynamic stiffnesses at the middle support sum to zero,
    # coth(b l1) - cot(b l1) + coth(b l2) - cot(b l2) = 0, with b^4 = omega^2 rhoA / EI;
    # the first root lies between the poles b = pi/30 and pi/20
    f = lambda b: sum(1 / math.tanh(b * l) - 1 / math.tan(b * l) for l in (20.0, 30.0))   # noqa: E731
    beta = brentq(f, math.pi / 30 * (1 + 1e-9), math.pi / 20 * (1 - 1e-9), xtol=1e-16, rtol=1e-15)
    omega_1 = beta**2 * math.sqrt(5e10 / 1e4)
    v = s.vehicles[0]
    assert v.M1 + v.M2 == pytest.approx(0.4 * 1e4 * 50.0, rel=1e-14)           # kappa of the whole bridge
    assert v.M1 / v.M2 == pytest.approx(0.2, rel=1e-14)
    assert math.sqrt(v.k / v.M2) == pytest.approx(omega_1 / 2.0, rel=1e-14)
    assert s.speed.v0 == pytest.approx(0.3 * omega_1 * 30.0 / math.pi, rel=1e-14)   # the longest span
    assert s.monitors == (10.0, 35.0)


def test_ratio_and_physical_vehicles_agree():
    a, _ = loads_scenario(edit(("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5",
                                "mass = 125000.0\nkappa0 = 0.25\nomega_v = 11.832159566199232\nzeta_v = 0.1")))
    b, _ = loads_scenario(edit(("k = 1.4e7\nc = 2.9e5", "k = 1.4e7\nc = 236643.19132398464")))
    np.testing.assert_allclose([a.vehicles[0].M1, a.vehicles[0].M2, a.vehicles[0].k, a.vehicles[0].c],
                               [b.vehicles[0].M1, b.vehicles[0].M2, b.vehicles[0].k, b.vehicles[0].c], rtol=1e-14)


def test_solver_section_and_per_vehicle_recontact():
    text = edit(("[speed]", "[[vehicles]]\nM1 = 1e3\nM2 = 4e3\nk = 1e6\noffset = 10.0\n[speed]"),
                ("v0 = 50.0", "v0_kmh = 72.0\na = 0.5"),
                ("steps = 50", 'macro_step = 0.01\nrecontact = ["plastic", "ignore"]\nintegrator = "newmark"\n'
                               'scheme = "jacobi"\nacceleration = "aitken"\ncoupling_tol = 1e-8\nfree_time = 0.2\n'
                               'vehicle_fmus = "each"'))
    s, options = loads_scenario(text)
    assert [v.offset for v in s.vehicles] == [0.0, 10.0] and s.speed.v0 == pytest.approx(20.0) and s.speed.a == 0.5
    assert s.recontact == ("plastic", "ignore") and s.integrator == "newmark" and s.free_time == 0.2
    # the second vehicle, 10 m behind, leaves the 25 m span when the front is at 35 m:
    # 20 t + 0.5 t^2 / 2 = 35
    crossing = (-20.0 + math.sqrt(20.0**2 + 2 * 0.5 * 35.0)) / 0.5
    assert s.crossing_time == pytest.approx(crossing, rel=1e-14)
    assert s.steps == math.ceil(crossing / 0.01) == 172
    assert options == dict(solver="monolithic", scheme="jacobi", acceleration="aitken", coupling_tol=1e-8,
                           vehicle_fmus="each")
    with pytest.raises(ParameterError, match=r"solver.vehicle_fmus = 'some'.*fleet, each"):
        loads_scenario(text.replace('vehicle_fmus = "each"', 'vehicle_fmus = "some"'))


def test_profile_relative_to_the_file(tmp_path):
    x = np.linspace(-1.0, 26.0, 60)
    (tmp_path / "data").mkdir()
    np.savetxt(tmp_path / "data" / "deck.csv", np.c_[x, 1e-3 * np.sin(x)], delimiter=",", header="x,r")
    path = tmp_path / "s.toml"
    path.write_text(edit(("[speed]", '[roughness]\nkind = "profile"\npath = "data/deck.csv"\nsmoothing = 0.0\n[speed]')))
    s, _ = load_scenario(path)
    assert isinstance(s.roughness, Profile) and s.roughness.source == str(tmp_path / "data" / "deck.csv")
    # an interpolating cubic spline (smoothing 0) of 1e-3 sin x on knots h = 27/59 m apart:
    # error <= 5/384 h^4 max|r^(4)| = 5.7e-7 (measured 2.6e-8)
    h = 27.0 / 59
    np.testing.assert_allclose(s.roughness(np.array([3.0]))[0], 1e-3 * np.sin(3.0), rtol=0,
                               atol=5 / 384 * h**4 * 1e-3)


def base_by_hand(**kw):
    """BASE built directly (not through the parser), run by the monolithic solver."""
    beam = Beam((25.0,), (5e10,), (1e4,))
    return solve(Scenario(beam, (Vehicle(25000.0, 100000.0, 1.4e7, 2.9e5),), SpeedLaw(50.0), **{"steps": 50, **kw}))


def same_run(data, ref):
    for key in ("Dd", "Dm", "min_contact_force_ratio", "n_steps", "crossing_time"):
        assert data[key] == ref.summary()[key], key
    np.testing.assert_array_equal(data["Dd_points"], ref.Dd_points)


def test_base_is_valid_and_runs(tmp_path, capsys):
    path = tmp_path / "base.toml"
    path.write_text(BASE)
    code, out, err = run_cli(capsys, "run", path, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["solver"] == "monolithic"
    same_run(data, base_by_hand())


def test_cli_flags_with_a_file(tmp_path, capsys):
    path = tmp_path / "base.toml"
    path.write_text(BASE)
    code, out, _ = run_cli(capsys, "run", path, "--steps", "120", "--integrator", "newmark", "--modes", "4", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["scenario"]["integrator"] == "newmark" and data["scenario"]["n_modes"] == 4
    same_run(data, base_by_hand(steps=120, integrator="newmark", n_modes=4))
    for extra in (["--preset", "paper-smooth"], ["--alpha", "0.3"], ["--kappa", "0.3"]):
        code, out, err = run_cli(capsys, "run", path, *extra)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1


# -- malformed scenarios: one line naming the key and the value, exit code 2 ----------------
MALFORMED = [
    # wrong types
    ([("spans = [25.0]", 'spans = "long"')], "bridge.spans", "'long'"),
    ([("spans = [25.0]", 'spans = [25.0, "x"]')], "bridge.spans[1]", "'x'"),
    ([("M1 = 25000.0", 'M1 = "heavy"')], "vehicles[0].M1", "'heavy'"),
    ([("steps = 50", "steps = 2.5")], "solver.steps", "2.5"),
    ([("steps = 50", "steps = true")], "solver.steps", "True"),
    ([("v0 = 50.0", "v0 = [50.0]")], "speed.v0", "[50.0]"),
    ([("[speed]", '[roughness]\nkind = "iso8608"\nclass = 3\n[speed]')], "roughness.class", "3"),
    ([("[solver]", "[contact]\nmodel = 1\n[solver]")], "contact.model", "1"),
    ([('name = "test"', 'name = "test"\nimpact = 3')], "impact", "3"),
    ([("EI = 5e10", "EI = inf")], "bridge.EI", "inf"),
    # negative or out-of-range values
    ([("EI = 5e10", "EI = -5e10")], "bridge.EI", "-50000000000.0"),
    ([("spans = [25.0]", "spans = [25.0, 20.0]"), ("EI = 5e10", "EI = [5e10, -1.0]")], "bridge.EI[1]", "-1.0"),
    ([("[speed]", "[[vehicles]]\nM1 = 1e3\nM2 = -4e3\nk = 1e6\n[speed]")], "vehicles[1].M2", "-4000.0"),
    ([("c = 2.9e5", "c = -1.0")], "vehicles[0].c", "-1.0"),
    ([("v0 = 50.0", "v0 = -50.0")], "speed.v0", "-50.0"),
    ([("rhoA = 1e4", "rhoA = 1e4\ndamping = -0.1")], "bridge.damping", "-0.1"),
    ([("rhoA = 1e4", "rhoA = 1e4\nmodes = 0")], "bridge.modes", "0"),
    ([("rhoA = 1e4", "rhoA = 1e4\nmonitors = [30.0]")], "bridge.monitors[0]", "30.0"),
    ([("[solver]", "[impact]\neps1 = -0.05\n[solver]")], "impact.eps1", "-0.05"),
    ([("[solver]", "[impact]\nbeta = 1.5\n[solver]")], "impact.beta", "1.5"),
    ([("steps = 50", "steps = 50\ncoupling_tol = 0.0")], "solver.coupling_tol", "0.0"),
    ([("v0 = 50.0", "v0 = 50.0\na = -100.0")], "speed.a", "-100.0"),           # stops on the bridge
    ([("[speed]", '[roughness]\nkind = "harmonic"\ndepth = -0.01\nwavelength = -2.0\n[speed]')],
     "roughness.wavelength", "-2.0"),
    # missing keys
    ([("[bridge]\nspans = [25.0]\nEI = 5e10\nrhoA = 1e4\n", "")], "bridge", "None"),
    ([("EI = 5e10\n", "")], "bridge.EI", "None"),
    ([("k = 1.4e7\n", "")], "vehicles[0].k", "None"),
    ([("[speed]\nv0 = 50.0\n", "")], "speed", "None"),
    ([("v0 = 50.0", "a = 0.0")], "speed.v0", "None"),
    ([("[[vehicles]]\nM1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5\n", "")], "vehicles", "None"),
    ([("[speed]", '[roughness]\nkind = "harmonic"\ndepth = -0.01\n[speed]')], "roughness.wavelength", "None"),
    ([("[speed]", '[roughness]\nkind = "iso8608"\n[speed]')], "roughness.class", "None"),
    ([("[solver]", '[contact]\nmodel = "compliant"\n[solver]')], "contact.tyre", "None"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", "kappa = 0.5\nkappa0 = 0.25\nzeta_v = 0.1")],
     "vehicles[0].omega_v", "None"),
    # unknown keys
    ([('name = "test"', 'name = "test"\ncolour = "red"')], "colour", "'red'"),
    ([("rhoA = 1e4", "rhoA = 1e4\nspan = 3.0")], "bridge.span", "3.0"),
    ([("c = 2.9e5", "c = 2.9e5\nM3 = 1.0")], "vehicles[0].M3", "1.0"),
    ([("steps = 50", "steps = 50\nstpes = 100")], "solver.stpes", "100"),
    ([("[solver]", "[impact]\neps7 = 0.1\n[solver]")], "impact.eps7", "0.1"),
    ([("[speed]", '[roughness]\nkind = "harmonic"\ndepth = -0.01\nwavelength = 2.0\nclass = "C"\n[speed]')],
     "roughness.class", "'C'"),
    ([("[speed]", '[roughness]\nkind = "none"\nseed = 1\n[speed]')], "roughness.seed", "1"),
    ([("[solver]", '[contact]\nmodel = "compliant"\ntyre = { law = "linear", stiffnes = 1e6 }\n[solver]')],
     "contact.tyre.stiffnes", "1000000.0"),
    # bad choices and combinations
    ([("[speed]", '[roughness]\nkind = "bumpy"\n[speed]')], "roughness.kind", "'bumpy'"),
    ([("[speed]", '[roughness]\nkind = "iso8608"\nclass = "Z"\n[speed]')], "roughness.class", "'Z'"),
    ([("rhoA = 1e4", 'rhoA = 1e4\nends = "hinged"')], "bridge.ends[0]", "'hinged'"),
    ([("rhoA = 1e4", 'rhoA = 1e4\nends = ["free", "free"]')], "bridge.ends", "('free', 'free')"),
    ([('solver = "monolithic"', 'solver = "fast"')], "solver.solver", "'fast'"),
    ([("steps = 50", 'steps = 50\nrecontact = ["impact", "ignore"]')], "solver.recontact", "['impact', 'ignore']"),
    ([("steps = 50", 'steps = 50\nrecontact = "bounce"')], "solver.recontact", "'bounce'"),
    ([("steps = 50", "steps = 50\nmacro_step = 0.01")], "solver.macro_step", "0.01"),
    ([("c = 2.9e5", "c = 2.9e5\nkappa0 = 0.25")], "vehicles[0].kappa0", "0.25"),
    ([("v0 = 50.0", "v0 = 50.0\nv0_kmh = 180.0")], "speed.v0_kmh", "180.0"),
    ([("[speed]", "[convoy]\nn = 2\nspacing = 10.0\n[speed]")], "vehicles", "None"),
    # multi-axle vehicles
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'preset = "bus"')], "vehicles[0].preset", "'bus'"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'preset = "half-car"\nM1 = 1.0')], "vehicles[0].M1", "1.0"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'preset = "half-car"\nbodies = []')], "vehicles[0].bodies", "[]"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'bodies = [{ mass = 1e4 }]')], "vehicles[0].axles", "None"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'bodies = [{ mass = 1e4, x = 1.0, inertia = 1e4 }]\naxles = [{ mass = 500.0, x = 0.0, k = 1e6 }, '
               '{ mass = 500.0, x = 2.0, k = -1e6 }]')], "vehicles[0].axles[1].k", "-1000000.0"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'bodies = [{ mass = 1e4, x = 1.0, inertia = 1e4, colour = 1 }]\naxles = [{ mass = 500.0, x = 0.0, '
               'k = 1e6 }]')], "vehicles[0].bodies[0].colour", "1"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'bodies = [{ mass = 1e4, x = 1.0 }]\naxles = [{ mass = 500.0, x = 0.0, k = 1e6 }]')],
     "vehicles[0].axles.x", "0.0"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'M = [[1e4, 0.0], [0.0, 500.0]]\nC = [[0.0, 0.0], [0.0, 0.0]]\nK = [[1e6, -1e6], [-1e6, 1e6]]\n'
               'axle_dofs = [1]')], "vehicles[0].axle_x", "None"),
    ([("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", 'M = [[1e4, 0.0], [0.0, 500.0]]\nC = [[0.0, 0.0], [0.0, 0.0]]\nK = [[1e6, -1e6], [-1e5, 1e6]]\n'
               'axle_dofs = [1]\naxle_x = [0.0]')], "vehicles[0].K", "[[1000000.0, -1000000.0], [-100000.0, 1000000.0]]"),
]


@pytest.mark.parametrize("edits, key, value", MALFORMED, ids=[f"{k}-{i}" for i, (_, k, _) in enumerate(MALFORMED)])
def test_malformed_scenario_one_line(tmp_path, capsys, edits, key, value):
    path = tmp_path / "bad.toml"
    path.write_text(edit(*edits))
    code, out, err = run_cli(capsys, "run", path, "--json")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"vbi-cosim: error: {key} = {value}: "), lines[0]


def _one_line(capsys, path):
    code, out, err = run_cli(capsys, "run", path)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("text, where", [
    (BASE.replace("spans = [25.0]", "spans = [25.0"), "line 4, column 1"),
    (BASE.replace("EI = 5e10", "EI = 5e10\nEI = 6e10"), "line 5"),
    (BASE.replace("[speed]", "[speed"), "line 11"),
    (BASE + "[bridge]\nmodes = 4\n", "line 16"),
])
def test_bad_toml_syntax(tmp_path, capsys, text, where):
    path = tmp_path / "syntax.toml"
    path.write_text(text)
    line = _one_line(capsys, path)
    assert line.startswith(f"vbi-cosim: error: scenario = {str(path)!r}: not valid TOML: ") and where in line


def test_missing_scenario_file(tmp_path, capsys):
    line = _one_line(capsys, tmp_path / "nowhere.toml")
    assert line.startswith("vbi-cosim: error: scenario = ") and "nowhere.toml" in line and "cannot read" in line


def test_profile_file_missing(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(edit(("[speed]", '[roughness]\nkind = "profile"\npath = "missing.csv"\n[speed]')))
    line = _one_line(capsys, path)
    assert line.startswith("vbi-cosim: error: roughness.path = 'missing.csv': no such file") and str(tmp_path) in line


def test_profile_file_defects_name_the_key_and_line(tmp_path, capsys):
    (tmp_path / "bad.csv").write_text("x,r\n0,0\n1,oops\n")
    (tmp_path / "short.csv").write_text("".join(f"{x},0.0\n" for x in range(10)))
    for name, reason in (("bad.csv", "line 3"), ("short.csv", "not the whole bridge")):
        path = tmp_path / "s.toml"
        path.write_text(edit(("[speed]", f'[roughness]\nkind = "profile"\npath = "{name}"\n[speed]')))
        line = _one_line(capsys, path)
        assert line.startswith("vbi-cosim: error: roughness.path = ") and name in line and reason in line


def test_errors_are_parameter_errors():
    with pytest.raises(ParameterError) as info:
        loads_scenario(edit(("M1 = 25000.0", "M1 = 0.0")))
    assert info.value.field == "vehicles[0].M1" and info.value.value == 0.0



def test_multi_axle_vehicles_by_preset_parts_and_matrices():
    """A preset, its bodies and axles written out, and its matrices written out are the same
    vehicle, and all solve alike, through the co-simulation too (one VbiLinearVehicle FMU)."""
    ref = half_car()
    parts = ('bodies = [{ mass = 16000.0, x = 3.3, inertia = 9.0e4 }]\n'
             'axles = [{ mass = 700.0, x = 0.0, k = 4.0e5, c = 1.0e4 }, { mass = 1100.0, x = 5.5, k = 1.0e6, c = 1.0e4 }]')
    rows = lambda A: "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in A) + "]"  # noqa: E731
    matrices = (f"M = {rows(ref.M)}\nC = {rows(ref.C)}\nK = {rows(ref.K)}\naxle_dofs = [2, 3]\n"
                f"axle_x = [0.0, 5.5]\ntranslation = [1.0, 0.0, 1.0, 1.0]")
    built = [loads_scenario(edit(("M1 = 25000.0\nM2 = 100000.0\nk = 1.4e7\nc = 2.9e5", text)))[0] for text in ('preset = "half-car"', parts, matrices)]
    for sc in built:
        (v,) = sc.vehicles
        for name in ("M", "C", "K"):
            np.testing.assert_array_equal(getattr(v, name), getattr(ref, name))
        assert v.axle_x == ref.axle_x and v.axle_dofs == ref.axle_dofs
    results = [solve_scenario(sc, dict(solver="monolithic")) for sc in built]
    assert results[0].Dd == results[1].Dd == results[2].Dd
    assert [a["static_load"] for a in results[0].axles] == list(ref.static_loads(9.81))
    cosim = solve_scenario(built[2], dict(solver="cosim"))
    assert cosim.Dd == pytest.approx(results[0].Dd, rel=1e-9) and cosim.extra["solver"] == "cosim"
