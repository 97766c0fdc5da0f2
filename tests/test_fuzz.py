"""Property-based fuzzing (hypothesis) of every input surface: scenario files, CLI flags,
FMU parameters and inputs.

Each case must end in a clear error naming the field, or in a valid result with finite
numbers; never a traceback, a hang or NaN.  Bounded for CI: VBI_FUZZ_EXAMPLES examples
per property (default 60), derandomized so CI is reproducible.  ``stress/fuzz.py`` runs the
same properties with many more (random) examples.
"""
import collections
import contextlib
import ctypes
import io
import json
import math
import os
import re
import sys
import tempfile
import warnings
from copy import deepcopy
from functools import lru_cache
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vbi_cosim.cli import main
from vbi_kernels.common.errors import ParameterError
from master.fmi import fmi_value
from master.solver import SolverError, solve
from master.scenario import MAX_STEPS
from vbi_cosim.scenario_file import loads_scenario

EXAMPLES = int(os.environ.get("VBI_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=os.environ.get("VBI_FUZZ_RANDOM") != "1",
                database=None, suppress_health_check=list(HealthCheck), print_blob=True)
#: examples run per property (stress/fuzz.py prints them)
COUNTS = collections.Counter()
TMP = Path(tempfile.mkdtemp(prefix="vbi-fuzz-"))

# -- values -------------------------------------------------------------------------------
NASTY = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, -1e308, 1e-308, 5e-324,
                         1e300, 1e-300, 1e30, -1e30])


def numbers(lo, hi):
    """Mostly sensible floats in [lo, hi], often nasty ones, sometimes anything."""
    return st.one_of(st.floats(lo, hi), NASTY, st.floats())


WILD = st.one_of(NASTY, st.floats(), st.integers(-10**30, 10**400), st.booleans(), st.text(max_size=8),
                 st.lists(st.floats(-10, 10), max_size=3), st.just([]), st.just({}),
                 st.dictionaries(st.text("abc", max_size=3), st.integers(), max_size=2))
JUNK_TEXT = st.one_of(st.sampled_from(["", " ", "nan", "inf", "-inf", "1e999", "x", "1,5", "0x10", "1e", "--",
                                       "\u0663", "None", "25 30", "1_0"]), st.text(max_size=6))


def finite_tree(value, where="result"):
    """Assert every number in a JSON-like tree is finite."""
    if isinstance(value, dict):
        for k, v in value.items():
            finite_tree(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            finite_tree(v, f"{where}[{i}]")
    elif isinstance(value, (float, int)) and not isinstance(value, bool):
        assert math.isfinite(value), f"{where} = {value!r} in a run that reported success"


def _norm(text):
    return text.lower().replace("-", "").replace("_", "")


# -- TOML text from a dict (tomllib cannot write) -------------------------------------------
def _toml_string(text):
    out = []
    for c in text:
        o = ord(c)
        out.append(c if 0x20 <= o < 0x7F and c not in '"\\' else (f"\\u{o:04x}" if o < 0x10000 else f"\\U{o:08x}"))
    return '"' + "".join(out) + '"'


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{_toml_string(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_doc(doc: dict) -> str:
    lines = [f"{_toml_string(k)} = {toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{_toml_string(k)}]")
            lines += [f"{_toml_string(a)} = {toml_value(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f"[[{_toml_string(k)}]]")
                lines += [f"{_toml_string(a)} = {toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


# -- (a) scenario files ---------------------------------------------------------------------
BASE = {"name": "fuzz", "bridge": {"spans": [25.0], "EI": 5e10, "rhoA": 1e4},
        "vehicles": [{"M1": 25000.0, "M2": 1e5, "k": 1.4e7, "c": 2.9e5}],
        "speed": {"v0": 50.0}, "solver": {"solver": "monolithic", "steps": 12}}
EXTRAS = {   # optional valid sections: name -> (path, value)
    "three spans": (("bridge", "spans"), [20.0, 30.0, 20.0]),
    "ends": (("bridge", "ends"), ["clamped", "pinned"]),
    "modes": (("bridge", "modes"), 4),
    "damping": (("bridge", "damping"), 0.02),
    "monitors": (("bridge", "monitors"), [5.0, 12.5]),
    "harmonic": (("roughness",), {"kind": "harmonic", "depth": -0.001, "wavelength": 2.5}),
    "paper": (("roughness",), {"kind": "paper", "r_d": 0.05, "r_l": 10.0}),
    "iso8608": (("roughness",), {"kind": "iso8608", "class": "C", "seed": 3, "n_waves": 200}),
    "compliant": (("contact",), {"model": "compliant", "tyre": {"law": "hertz", "stiffness": 1e9, "exponent": 1.5}}),
    "impact": (("impact",), {"eps1": 0.05, "substeps": 4}),
    "speed": (("speed",), {"alpha": 0.3, "a": 0.5}),
    "kmh": (("speed",), {"v0_kmh": 100.0}),
    "ratios": (("vehicles",), [{"kappa": 0.4, "kappa0": 0.25, "Omega": 3.0, "zeta_v": 0.1}]),
    "two": (("vehicles",), [{"M1": 1e3, "M2": 4e3, "k": 1e6}, {"M1": 2e3, "M2": 8e3, "k": 2e6, "offset": 10.0}]),
    "solver": (("solver",), {"solver": "monolithic", "macro_step": 0.05, "integrator": "newmark",
                             "recontact": "no-impact", "free_time": 0.01}),
}
KEYS = {   # section -> keys a mutation may touch (besides an unknown one)
    "": ("name", "g", "bridge", "vehicles", "speed", "roughness", "convoy", "solver", "impact", "contact"),
    "bridge": ("spans", "EI", "rhoA", "ends", "left", "right", "modes", "damping", "monitors"),
    "vehicles": ("M1", "M2", "k", "c", "offset", "kappa", "kappa0", "Omega", "omega_v", "mass", "zeta_v"),
    "speed": ("v0", "v0_kmh", "alpha", "a"),
    "roughness": ("kind", "depth", "wavelength", "r_d", "r_l", "class", "seed", "n_min", "n_max", "n_waves",
                  "Gd0", "path", "smoothing", "span", "EI", "weight"),
    "solver": ("solver", "steps", "macro_step", "integrator", "theta", "recontact", "scheme", "acceleration",
               "coupling_tol", "free_time"),
    "contact": ("model", "tyre"),
    "impact": ("eps1", "eps4", "zeta4", "beta", "shape", "dt_max", "dt_min", "substeps", "maxiter"),
}
# an error in these sections may come from a change in the key (values are derived from it)
DEPENDS = {"g": {"roughness"}, "convoy": {"vehicles", "roughness", "speed", "solver"}, "bridge": {"vehicles", "roughness", "speed", "solver"},
           "vehicles": {"roughness", "speed", "solver"}, "speed": {"solver"}, "roughness": set(),
           "solver": {"speed"}, "contact": set(), "impact": set()}
DELETE = object()


@st.composite
def scenario_docs(draw):
    """(doc, sections mutated): BASE, some valid extras, 0-3 mutations."""
    doc = deepcopy(BASE)
    for name in draw(st.lists(st.sampled_from(sorted(EXTRAS)), max_size=4, unique=True)):
        path, value = EXTRAS[name]
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = deepcopy(value)
    mutated = set()
    for _ in range(draw(st.integers(0, 3))):
        section = draw(st.sampled_from(sorted(KEYS)))
        key = draw(st.one_of(st.sampled_from(KEYS[section]), st.just("zz_unknown")))
        value = draw(st.one_of(WILD, st.just(DELETE), numbers(-1e3, 1e6)))
        if section == "":
            table = doc
        elif section == "vehicles":
            table = doc["vehicles"][0] if isinstance(doc.get("vehicles"), list) and doc["vehicles"] else None
        else:
            table = doc.setdefault(section, {}) if isinstance(doc.get(section, {}), dict) else None
        if table is None:
            continue
        if value is DELETE:
            table.pop(key, None)
        else:
            table[key] = value
        mutated.add(section if section else key)
    return doc, mutated


def _section_of(field):
    return re.split(r"[.\[]", field, maxsplit=1)[0]


def check_rejection(exc, mutated, *, extra=()):
    """A ParameterError: one line, naming a key path in (or derived from) a mutated section."""
    line = str(exc)
    assert "\n" not in line and exc.field, line
    assert line.startswith(f"{exc.field} = "), line
    top = _section_of(exc.field)
    allowed = set(mutated) | set(extra)
    for section in list(allowed):
        allowed |= DEPENDS.get(section, set())
    assert top in allowed, (line, mutated)


def check_scenario(scenario):
    """A scenario that loaded: finite, bounded, and its roughness finite along the bridge."""
    beam = scenario.beam
    for values in (beam.spans, beam.EI, beam.rhoA):
        assert all(math.isfinite(v) and v > 0 for v in values)
    for v in scenario.vehicles:
        for name in ("M1", "M2", "k", "c", "offset"):
            assert math.isfinite(getattr(v, name)), (name, v)
    T = scenario.crossing_time
    assert math.isfinite(T) and T > 0 and 1 <= scenario.steps <= MAX_STEPS
    x = np.linspace(0.0, beam.length, 64)
    for part in scenario.roughness(x):
        assert np.isfinite(part).all(), scenario.roughness


def solve_briefly(scenario, mutated):
    """A loaded scenario solved on a coarse grid: a finite result, a SolverError (the
    documented 'cannot go on', exit code 1) or a one-line ParameterError."""
    coarse = scenario.with_(steps=min(scenario.steps, 12), free_time=0.0)
    try:
        result = solve(coarse)
    except SolverError as exc:
        assert str(exc).startswith("at t = "), str(exc)
        return "solver-error"
    except ParameterError as exc:   # found by a kernel when the bridge is built: its own field name
        assert exc.field and "\n" not in str(exc) and str(exc).startswith(f"{exc.field} = "), str(exc)
        return "rejected at solve"
    finite_tree(result.summary())
    return "ok"


@FUZZ
@given(case=scenario_docs())
def test_scenario_file_values_types_and_keys(case):
    COUNTS["scenario file: values, types, keys"] += 1
    doc, mutated = case
    try:
        scenario, options = loads_scenario(toml_doc(doc), base_dir=TMP)
    except ParameterError as exc:
        assert mutated, f"the unmutated document was rejected: {exc}"
        check_rejection(exc, mutated)
        return
    check_scenario(scenario)
    assert options["solver"] in ("cosim", "monolithic")
    solve_briefly(scenario, mutated)


@st.composite
def profile_files(draw):
    """(CSV text, whether it is a well-formed profile covering 0 .. 25 m)."""
    kind = draw(st.sampled_from(["valid", "empty", "garbled", "non-monotonic", "nan", "single", "short", "random",
                                 "partial"]))
    sep = draw(st.sampled_from([",", " ", "\t", " , "]))
    header = draw(st.sampled_from(["", "x,r\n", "# measured\n", "x r\n"]))
    if kind == "empty":
        return draw(st.sampled_from(["", "\n\n", "x,r\n", "# nothing\n"])), False
    if kind == "garbled":
        return header + draw(st.text(max_size=60)), None
    n = draw(st.integers(5, 40))
    x = np.linspace(-1.0, 26.0, n)
    r = np.array(draw(st.lists(st.floats(-0.01, 0.01), min_size=n, max_size=n)))
    valid = kind == "valid"
    if kind == "non-monotonic":
        i = draw(st.integers(1, n - 1))
        x[i] = x[i - 1] - draw(st.sampled_from([0.0, 0.5, 30.0]))
    elif kind == "nan":
        (x if draw(st.booleans()) else r)[draw(st.integers(0, n - 1))] = draw(st.sampled_from([math.nan, math.inf]))
    elif kind == "single":
        x, r = x[:1], r[:1]
    elif kind == "short":
        m = draw(st.integers(2, 4))
        x, r = x[:m], r[:m]
    elif kind == "partial":
        x = np.linspace(3.0, 20.0, n)     # does not cover the bridge
    elif kind == "random":
        x = np.array(draw(st.lists(numbers(-50, 50), min_size=n, max_size=n)))
        r = np.array(draw(st.lists(numbers(-1, 1), min_size=n, max_size=n)))
        valid = None
    rows = [f"{float(a)!r}{sep}{float(b)!r}" for a, b in zip(x, r)]
    if draw(st.booleans()):
        rows.insert(draw(st.integers(0, len(rows))), draw(st.sampled_from(["", "# note", "1", "1,2,3", "a,b"])))
        valid = None if valid else valid
    return header + "\n".join(rows) + "\n", valid


@FUZZ
@given(profile=profile_files(), smoothing=st.one_of(st.none(), numbers(0.0, 10.0), st.just("x")),
       name=st.sampled_from(["p.csv", "sub dir/p q.csv"]))
def test_scenario_file_roughness_profiles(profile, smoothing, name):
    COUNTS["scenario file: roughness profiles"] += 1
    text, valid = profile
    path = TMP / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    doc = deepcopy(BASE)
    doc["roughness"] = {"kind": "profile", "path": name}
    if smoothing is not None:
        doc["roughness"]["smoothing"] = smoothing
    smoothing_ok = smoothing is None or (isinstance(smoothing, float) and math.isfinite(smoothing) and smoothing >= 0)
    try:
        scenario, _ = loads_scenario(toml_doc(doc), base_dir=TMP)
    except ParameterError as exc:
        line = str(exc)
        assert "\n" not in line
        assert exc.field in ("roughness.path", "roughness.smoothing"), line
        if exc.field == "roughness.path":
            assert Path(name).name in line, line          # the file is named
        assert not (valid and smoothing_ok and exc.field == "roughness.path" and "spline" not in line), line
        return
    assert valid is not False and smoothing_ok, f"a bad profile loaded: {text!r}"
    check_scenario(scenario)


# -- (b) the CLI ----------------------------------------------------------------------------
def run_cli(argv):
    """main(argv) in this process: (exit code, stdout, stderr); warnings kept off stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def check_cli_outcome(argv, code, out, err, names):
    """0 with finite JSON (its sanity warnings said on stderr too), 2 with one line naming a
    flag of ``names``, or 1 with one line 'the solver stopped at t = ...' after the
    warnings.  ``names`` maps each fuzzed flag to the words that name it."""
    warned = [line for line in err.strip().splitlines() if line.startswith("vbi-cosim: warning: ")]
    lines = [line for line in err.strip().splitlines() if not line.startswith("vbi-cosim: warning: ")]
    if code == 0:
        said = json.loads(out)
        finite_tree(said)
        if "warnings" in said:       # a run's: said on stderr as in its JSON
            assert [f"vbi-cosim: warning: {w}" for w in said["warnings"]] == warned, (argv, err)
        return "ok"
    assert len(lines) == 1, (argv, err)
    if code == 1:
        assert lines[0].startswith("vbi-cosim: the solver stopped at t = "), (argv, lines[0])
        return "solver stopped"
    assert code == 2, (argv, code, err)
    assert lines[0].startswith("vbi-cosim: error: ") and out == "", (argv, lines[0])
    assert any(_norm(w) in _norm(lines[0]) for words in names.values() for w in words), (argv, lines[0], names)
    return "rejected"


def flag_values(sensible):
    """A flag's value as text: sensible, nasty numbers, junk."""
    return st.one_of(sensible.map(repr), NASTY.map(repr), JUNK_TEXT, st.integers(-10, 10**25).map(str))


MODES_FLAGS = {"--spans": (st.floats(1.0, 100.0), ("--spans", "spans")),
               "--EI": (st.floats(1e3, 1e12), ("--EI", "EI =")),
               "--rhoA": (st.floats(1.0, 1e5), ("--rhoA", "rhoA =")),
               "--ends": (st.sampled_from(["pinned", "clamped", "free"]), ("--ends", "ends")),
               "-n": (st.integers(1, 12), ("-n", "n =")),
               "--json": (None, ())}


@st.composite
def modes_argv(draw):
    argv, names = ["modes"], {}
    chosen = draw(st.lists(st.sampled_from(sorted(MODES_FLAGS)), unique=True, max_size=5))
    if "--spans" not in chosen:
        if draw(st.integers(0, 9)):
            chosen.append("--spans")
        else:
            names["--spans"] = ("--spans",)      # missing: the error names it
    for flag in chosen:
        sensible, words = MODES_FLAGS[flag]
        if sensible is None:
            argv.append(flag)
            continue
        wild = draw(st.booleans())
        many = flag in ("--spans", "--EI", "--rhoA", "--ends")
        count = draw(st.integers(1, 3)) if many else 1
        values = [draw(flag_values(sensible) if wild and draw(st.booleans()) else sensible.map(str))
                  for _ in range(count)]
        if flag == "--ends" and wild:
            values = [draw(st.one_of(st.sampled_from(["pinned", "clamped", "free"]), JUNK_TEXT)) for _ in values]
        if len(values) == 1 and not many:
            argv.append(f"{flag}={values[0]}")
        else:
            argv += [flag] + values
        names[flag] = words
    if "--json" not in argv:
        argv.append("--json")
    return argv, names


@FUZZ
@given(case=modes_argv())
def test_cli_modes(case):
    COUNTS["cli: modes"] += 1
    argv, names = case
    code, out, err = run_cli(argv)
    if code == 0:
        data = json.loads(out)
        omega = np.array(data["omega"])
        assert omega.size and np.isfinite(omega).all() and (omega > 0).all() and (np.diff(omega) >= 0).all(), out
    check_cli_outcome(argv, code, out, err, names)


RUN_FLAGS = {   # flag -> (sensible values, words naming it)
    "--alpha": (st.floats(0.05, 1.0), ("--alpha", "alpha")),
    "--kappa": (st.floats(0.05, 1.0), ("--kappa", "kappa")),
    "--theta": (st.floats(1.0, 2.0), ("--theta", "theta")),
    "--steps": (st.integers(1, 20), ("--steps", "steps")),
    "--modes": (st.integers(1, 10), ("--modes", "n_modes")),
    "--free-time": (st.floats(0.0, 0.05), ("--free-time", "free_time")),
    "--macro-step": (st.floats(0.02, 1.0), ("--macro-step", "macro_step")),
    "--coupling-tol": (st.floats(1e-12, 1e-6), ("--coupling-tol", "coupling_tol")),
    "--integrator": (st.sampled_from(["wilson", "newmark"]), ("--integrator", "integrator")),
    "--recontact": (st.sampled_from(["ignore", "no-impact", "impact", "plastic"]), ("--recontact", "recontact")),
    "--preset": (st.sampled_from(["paper-rough", "paper-smooth"]), ("--preset", "preset")),
}


@st.composite
def run_argv(draw):
    """``run --solver monolithic`` with fuzzed flags, at most 20 steps when valid."""
    argv, names = ["run", "--solver", "monolithic", "--json"], {}
    chosen = draw(st.lists(st.sampled_from(sorted(RUN_FLAGS)), unique=True, max_size=5))
    if "--macro-step" not in chosen and "--steps" not in chosen:
        argv.append(f"--steps={draw(st.integers(1, 20))}")
    for flag in chosen:
        sensible, words = RUN_FLAGS[flag]
        wild = draw(st.integers(0, 2)) == 0
        value = draw(flag_values(sensible) if wild else sensible.map(str))
        if flag == "--free-time" and wild:      # a valid but long free vibration is not the point
            value = draw(st.one_of(NASTY.filter(lambda v: not 0 < v < 1e3).map(repr), JUNK_TEXT))
        if flag == "--steps" and wild:
            value = draw(st.one_of(JUNK_TEXT, st.sampled_from(["0", "-3", "2.5", "1e3", str(10**30), "20"])))
        if flag == "--modes" and wild:
            value = draw(st.one_of(JUNK_TEXT, st.sampled_from(["0", "-1", "1.5", str(10**9), "3"])))
        if flag == "--macro-step" and wild:
            value = draw(st.one_of(JUNK_TEXT, NASTY.filter(lambda v: not 1e-3 < v < 1e300).map(repr)))
        argv.append(f"{flag}={value}")
        names[flag] = words
    return argv, names or {"--steps": ("--steps",)}


@FUZZ
@given(case=run_argv())
def test_cli_run(case):
    COUNTS["cli: run"] += 1
    argv, names = case
    code, out, err = run_cli(argv)
    check_cli_outcome(argv, code, out, err, names)


@st.composite
def sweep_argv(draw):
    """``sweep`` with a fuzzed --alpha range and flags; a valid one has at most 2 runs."""
    start = draw(flag_values(st.floats(0.05, 1.0)))
    stop = draw(flag_values(st.floats(0.05, 1.0)))
    step = draw(flag_values(st.floats(0.01, 1.0)))
    parts = draw(st.sampled_from([[start, stop, step], [start, stop], [start], [start, stop, step, step]]))
    sep = draw(st.sampled_from([":", ":", ",", " : "]))
    try:
        a, b, c = (float(p) for p in parts)
        if all(map(math.isfinite, (a, b, c))) and a > 0 and c > 0 and b >= a and (b - a) / c >= 1:
            parts = [parts[0], repr(a + 0.5 * c), parts[2]]   # keep a valid sweep to one run
    except (ValueError, TypeError):
        pass
    argv = ["sweep", "--preset", draw(st.sampled_from(["paper-smooth", "bad"])) if draw(st.integers(0, 5)) == 0
            else "paper-smooth", f"--alpha={sep.join(parts)}", "--solver", "monolithic", "--steps",
            draw(st.sampled_from(["3", "3", "0", "x"])), "--out", "OUT", "--json"]
    names = {"--alpha": ("--alpha", "alpha"), "--steps": ("--steps",), "--preset": ("--preset",)}
    if draw(st.integers(0, 3)) == 0:
        argv += ["--workers", draw(st.sampled_from(["0", "-1", "x", "1.5"]))]
        names["--workers"] = ("--workers",)
    return argv, names


@FUZZ
@given(case=sweep_argv())
def test_cli_sweep(case):
    COUNTS["cli: sweep"] += 1
    argv, names = case
    argv = [tempfile.mkdtemp(dir=TMP) if a == "OUT" else a for a in argv]
    code, out, err = run_cli(argv)
    if code == 0:
        rows = json.loads(out)["rows"]
        assert rows and all(not r.get("error") for r in rows), out
    check_cli_outcome(argv, code, out, err, names)


# -- (c) the FMUs through fmpy --------------------------------------------------------------
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
LIBC = ctypes.CDLL(None)


@lru_cache(maxsize=None)
def _fmu(name):
    """(model description, unzipped folder) of the FMU ``name``, built once (cached)."""
    from fmpy import extract, read_model_description

    from fmus.build import ensure_fmus
    path = ensure_fmus(1)[name]
    return read_model_description(str(path)), extract(str(path), str(TMP / f"unzipped-{name}"))


class FMU:
    """One instance reused for every example (fmi2Reset between them), its log records."""

    _live = {}

    @classmethod
    def get(cls, name):
        inst = cls._live.get(name)
        if inst is not None and not inst.dead:
            inst.restart()
        if inst is None or inst.dead:
            inst = cls._live[name] = cls(name)
        return inst

    def __init__(self, name):
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        md, unzipped = _fmu(name)
        self.name, self.var = name, {v.name: v for v in md.modelVariables}
        self.records, self.dead = [], False

        def log(component, instance, status, category, message):   # a printf format: '%' is '%%'
            self.records.append((status, message.decode(errors="replace").replace("%%", "%") if message else ""))

        self._logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(LIBC.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(LIBC.free)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=f"fuzz-{name}")
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.outputs = [n for n, v in self.var.items() if v.causality == "output" and v.type == "Real"]

    def restart(self):
        """fmi2Reset: the slave again with its default parameters (dead if refused)."""
        from fmpy.fmi1 import FMICallException
        self.records.clear()
        try:
            self.fmu.reset()
        except FMICallException:
            self.dead = True

    def call(self, fn, *args):
        """fmpy call; an FMICallException is returned (never Fatal: that would be a crash)."""
        from fmpy.fmi1 import FMICallException
        try:
            fn(*args)
        except FMICallException as exc:
            assert exc.status != FATAL, f"fmi2Fatal: {self.records[-3:]}"
            assert exc.status in (DISCARD, ERROR), exc.status
            return exc
        return None

    def set(self, values):
        for name, value in values.items():
            v = self.var[name]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Enumeration": self.fmu.setInteger,
                      "String": self.fmu.setString}[v.type]
            setter([v.valueReference], [fmi_value(v, value)])

    def error(self):
        return self.fmu.getString([self.var["error"].valueReference])[0].decode(errors="replace")

    def message(self):
        """The error output, else the last error-level log message."""
        return self.error() or next((m for s, m in reversed(self.records) if s >= ERROR), "")

    def real_outputs(self):
        return dict(zip(self.outputs, self.fmu.getReal([self.var[n].valueReference for n in self.outputs])))


def _tagged(valid, wild):
    """(value, is_valid) from a valid or a wild strategy."""
    return st.one_of(valid.map(lambda v: (v, True)), wild.map(lambda v: (v, False)))


WILD_REAL = st.one_of(NASTY, st.floats())
WILD_INT = st.one_of(st.integers(-5, 5), st.sampled_from([0, -1, 2**31 - 1, -2**31, 10**7]))


def _profile_path():
    good = TMP / "deck.csv"
    if not good.exists():
        x = np.linspace(-1.0, 200.0, 80)
        np.savetxt(good, np.c_[x, 1e-3 * np.sin(x)], delimiter=",", header="x,r")
    bad = {"empty.csv": "", "garbled.csv": "x,r\n1,2\nzz\n", "nan.csv": "".join(f"{i},nan\n" for i in range(9)),
           "single.csv": "0,0\n", "backwards.csv": "".join(f"{-i},0\n" for i in range(9))}
    for name, text in bad.items():
        (TMP / name).write_text(text)
    return st.one_of(st.just(str(good)).map(lambda p: (p, True)),
                     st.sampled_from([str(TMP / n) for n in bad] + [str(TMP / "missing.csv"), str(TMP), "", "\u0000"])
                     .map(lambda p: (p, False)))


#: a choice (an Enumeration, set as an Integer): an item by its name or its value, or a value that is none
WILD_CHOICE = st.one_of(st.integers(-5, 12), st.sampled_from([0, 2**31 - 1, -2**31]))


def _choice(items, valid=None):
    valid = list(valid or items)
    return _tagged(st.one_of(st.sampled_from(valid), st.sampled_from([items.index(i) + 1 for i in valid])),
                   WILD_CHOICE.filter(lambda k: not 1 <= k <= len(items)))


ENDS, KINDS = ("pinned", "clamped", "free"), ("none", "harmonic", "iso8608", "profile")
SPAN_PARAMS = {f"{name}_{s}": _tagged(st.floats(lo, hi), WILD_REAL) for s in (1, 2, 3)
               for name, lo, hi in (("span", 5.0, 50.0), ("EI", 1e9, 1e11), ("rhoA", 1e3, 1e5))}
MONITOR_PARAMS = {f"monitor_position_{k}": _tagged(st.floats(0.0, 5.0), WILD_REAL) for k in (1, 2)}
BRIDGE_PARAMS = {
    "n_spans": _tagged(st.integers(1, 3), WILD_INT),
    **SPAN_PARAMS,
    "left_end": _choice(ENDS, ["pinned", "clamped"]),
    "right_end": _choice(ENDS, ["pinned", "clamped"]),
    "n_modes": _tagged(st.integers(1, 12), WILD_INT),
    "damping": _tagged(st.floats(0.0, 0.1), WILD_REAL),
    "roughness": _choice(KINDS, ["none", "harmonic", "iso8608"]),
    "rough_depth": _tagged(st.floats(-0.01, 0.01), WILD_REAL),
    "rough_wavelength": _tagged(st.floats(0.5, 10.0), WILD_REAL),
    "rough_class": _choice(tuple("ABCDEFGH")),
    "rough_seed": _tagged(st.integers(0, 1000), WILD_INT),
    "rough_n_min": _tagged(st.floats(0.01, 0.5), WILD_REAL),
    "rough_n_max": _tagged(st.floats(1.0, 10.0), WILD_REAL),
    "rough_n_waves": _tagged(st.integers(1, 500), WILD_INT),
    "rough_smoothing": _tagged(st.floats(-1.0, 1.0), WILD_REAL),
    "integrator": _choice(("wilson", "newmark")),
    "theta": _tagged(st.floats(1.0, 2.0), WILD_REAL),
    "substeps": _tagged(st.integers(1, 4), WILD_INT),
    "n_monitor_positions": _tagged(st.integers(0, 2), WILD_INT),
    **MONITOR_PARAMS,
}
VEHICLE_PARAMS = {
    **{n: _tagged(st.floats(lo, hi), WILD_REAL) for n, lo, hi in (
        ("M1", 1e2, 1e5), ("M2", 1e3, 1e6), ("k", 1e5, 1e8), ("c", 0.0, 1e6), ("g", 1.0, 20.0),
        ("offset", 0.0, 50.0), ("v0", 1.0, 50.0), ("a0", -1.0, 1.0), ("x0", -10.0, 10.0),
        ("tyre_k", 1e7, 1e10), ("tyre_c", 0.0, 1e4), ("tyre_exponent", 1.0, 2.0), ("theta", 1.0, 2.0))},
    "contact": _choice(("rigid", "compliant")),
    "tyre_law": _choice(("linear", "hertz")),
    "integrator": _choice(("wilson", "newmark")),
    "substeps": _tagged(st.integers(1, 4), WILD_INT),
}


@st.composite
def fmu_case(draw, params, inputs, mode_input=False):
    """(parameters {name: (value, valid)}, steps [(h, {input: value})]): some parameters
    set, a few steps with sensible or wild inputs."""
    chosen = draw(st.lists(st.sampled_from(sorted(params)), unique=True, max_size=6))
    values = {name: draw(params[name]) for name in chosen}
    if params is BRIDGE_PARAMS and draw(st.integers(0, 3)) == 0:
        values["roughness"] = ("profile", True)
        values["rough_profile"] = draw(_profile_path())
    steps = []
    for _ in range(draw(st.integers(1, 4))):
        h = draw(st.one_of(st.just(1e-3), st.just(1e-3), st.sampled_from([0.0, -1e-3, math.nan, math.inf, 1e300, 5.0])))
        step = {}
        for name, (lo, hi) in inputs.items():
            if draw(st.integers(0, 2)):
                step[name] = draw(st.floats(lo, hi) if draw(st.integers(0, 3)) else WILD_REAL)
        if mode_input and draw(st.booleans()):
            step["mode"] = draw(st.one_of(st.integers(1, 3), WILD_INT))
        steps.append((h, step))
    return values, steps


PARAM_NAME = re.compile(r"parameter '([^']+)'")


def check_fmu_case(name, values, steps, aliases):
    """Rejected (FMICallException from exitInitializationMode/doStep, or a non-empty error
    output) with a message naming a parameter/input we set, or finite outputs."""
    fmu = FMU.get(name)
    params = {k: v for k, (v, _) in values.items()}
    all_valid = all(ok for _, ok in values.values())
    for call in (lambda: fmu.fmu.setupExperiment(None, 0.0), fmu.fmu.enterInitializationMode):
        assert fmu.call(call) is None, fmu.records
    fmu.set(params)
    failed = fmu.call(fmu.fmu.exitInitializationMode)
    message = fmu.message()
    if failed is not None or message:
        assert message, "rejected without a message"
        named = {p for m in PARAM_NAME.findall(message) for p in m.split("/")}
        named |= set(re.findall(r"input '([^']+)'", message))
        allowed = set(params)
        for p in params:
            allowed |= aliases.get(p, set())
        assert named and named <= allowed | {"u", "ud", "udd", "P"}, (message, sorted(params))
        assert not all_valid or "input '" in message, f"valid parameters rejected: {message} ({params})"
        if failed is None:       # the current binary: initialisation 'succeeds', doStep must not
            assert fmu.call(fmu.fmu.doStep, 0.0, 1e-3, False) is not None, message
        return "rejected"
    t = 0.0
    for h, inputs in steps:
        fmu.set(inputs)
        failed = fmu.call(fmu.fmu.doStep, t, h, False)
        if failed is not None:
            text = next((m for s, m in reversed(fmu.records) if s >= ERROR), "") or fmu.error()
            assert text, "a refused step without a message"
            bad = [k for k, v in inputs.items() if isinstance(v, float) and not math.isfinite(v)]
            if not (h > 0 and math.isfinite(h)):
                assert "step size" in text, text
            elif bad:
                assert any(f"input '{k}'" in text for k in bad), (text, inputs)
            else:
                assert re.search(r"finite|input 'mode'|did not converge|outside|must", text), text
            return "step refused"
        for out, value in fmu.real_outputs().items():
            assert math.isfinite(value), f"{out} = {value!r} after a successful step (t = {t}, {params}, {inputs})"
        assert fmu.error() == ""
        t += h
    return "ok"


#: a deck parameter may bring out a fault in another: a span's length moves the monitors off the
#: deck, the spans in use bring the slots' values in
DECK = {"n_spans", *SPAN_PARAMS, "left_end", "right_end", "n_monitor_positions", *MONITOR_PARAMS}
BRIDGE_ALIASES = {"roughness": {"rough_profile", "rough_depth", "rough_wavelength", "rough_class", "rough_seed",
                                "rough_n_min", "rough_n_max", "rough_n_waves", "rough_smoothing"},
                  **{name: DECK for name in DECK}, "theta": {"integrator"}}
VEHICLE_ALIASES = {"contact": {"tyre_k", "tyre_c", "tyre_law", "tyre_exponent"}, "integrator": {"theta"},
                   "theta": {"integrator"}}


@FUZZ
@given(case=fmu_case(BRIDGE_PARAMS, {"x_1": (-5.0, 60.0), "v_1": (0.0, 40.0), "a_1": (-2.0, 2.0),
                                     "F_1": (-1e6, 1e6)}))
def test_fmu_bridge_parameters_and_inputs(case):
    COUNTS["fmu: bridge"] += 1
    check_fmu_case("VbiBridge", *case, BRIDGE_ALIASES)


@FUZZ
@given(case=fmu_case(VEHICLE_PARAMS, {"u": (-0.01, 0.01), "ud": (-0.1, 0.1), "udd": (-5.0, 5.0),
                                      "P": (0.0, 1e6)}, mode_input=True))
def test_fmu_vehicle_parameters_and_inputs(case):
    COUNTS["fmu: vehicle"] += 1
    check_fmu_case("VbiVehicle", *case, VEHICLE_ALIASES)


#: every property, for stress/fuzz.py
PROPERTIES = [test_scenario_file_values_types_and_keys, test_scenario_file_roughness_profiles, test_cli_modes,
              test_cli_run, test_cli_sweep, test_fmu_bridge_parameters_and_inputs,
              test_fmu_vehicle_parameters_and_inputs]

if __name__ == "__main__":   # pragma: no cover - use pytest or stress/fuzz.py
    sys.exit("run with pytest, or stress/fuzz.py")
