"""Build the bridge and vehicle FMUs (FMI 2.0 co-simulation, pythonfmu) and validate them.

    python build_fmus.py [--out DIR] [--axles N] [--spans S] [--monitors K] [--modal M] [--points P]
                         [--choices enumeration|integer] [--resource FILE] [--only NAME] [--force] [--ssp]

Each FMU ships its slave script, the slave support (``support.py``) and the kernel
subpackages it needs, all inside one package whose name is unique to the build
(``vbi_fmu_<hash>``): pythonfmu imports a slave's modules by name once per process, so two
builds, or a host that imported the project's own ``vbi_kernels``, never share a module.
The FMI front ``guard/fmi2_guard.c`` is compiled in front of pythonfmu's library.  Every
FMU declares canGetAndSetFMUstate and canSerializeFMUstate and must pass fmpy's validation
with no problem.  A build is skipped when the sources, the options and the pythonfmu
version are unchanged (content hash), so tests and the CLI can call ``build()`` cheaply.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import html
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from xml.sax.saxutils import escape as xml_escape

import fmpy
import pythonfmu
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from pythonfmu.builder import FmuBuilder

from fmus.support import CHOICE_TYPES, INPUT_TIMINGS, RATE_SUFFIX  # noqa: F401 - INPUT_TIMINGS: for the master
from vbi_kernels.common.errors import ParameterError, check_whole
from vbi_kernels.vehicle.presets import from_spec

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
KERNELS = ROOT / "vbi_kernels"
SUPPORT = HERE / "support.py"
GUARD = HERE / "guard" / "fmi2_guard.c"   # the FMI front put before pythonfmu's library
LICENSE = ROOT / "LICENSE"
#: what the kernels import: the FMU's resources/requirements.txt (``pythonfmu deploy``)
RUNTIME = ("numpy", "scipy")

#: The checkout's build folder: the FMUs the co-simulation builds (fmus/axlesN-modalM) and
#: the lock processes take while they build them.
BUILD_DIR = ROOT / "build"
DEFAULT_OUT = BUILD_DIR / "fmus"
SPAN_SLOTS = 6     # span parameter slots span_s, EI_s, rhoA_s of a bridge FMU, unless asked for more
MONITOR_SLOTS = 8  # monitor output slots (and extra monitor position parameters) of a bridge FMU
# The master's builds (ensure_fmus): one build serves every mode count up to MODAL_SLOTS
# (sweeps reuse it), and the deck velocity at DECK_POINTS points (the impacts' energy).
MODAL_SLOTS = 50   # modal output slots q_j, qd_j of the master's bridge FMU, unless asked for more
DECK_POINTS = 201  # deck points point_x_p, wd_p of the master's bridge FMU
# A build for other tools (build(), build_fmus.py) has only the outputs it needs: modal
# slots for the default n_modes, no deck points (--modal, --points ask for them).
STANDALONE_MODAL = 8
STANDALONE_POINTS = 0


@dataclass(frozen=True)
class Fmu:
    """One FMU: its slave script and the kernel subpackages (of vbi_kernels) it bundles."""

    script: Path
    kernels: tuple


#: model identifier (= the slave's class name: pythonfmu names the FMU after it): what it is built from
FMUS = {
    "VbiBridge": Fmu(HERE / "bridge" / "vbi_bridge_fmu.py", ("common", "bridge")),
    "VbiVehicle": Fmu(HERE / "vehicle" / "vbi_vehicle_fmu.py", ("common", "vehicle")),
    "VbiLinearVehicle": Fmu(HERE / "linear_vehicle" / "vbi_linear_vehicle_fmu.py", ("common", "vehicle")),
}
#: the multi-axle vehicle a build of VbiLinearVehicle is for, unless asked for another
DEFAULT_LINEAR_VEHICLE = "half-car"
#: the FMUs the co-simulation master couples (ensure_fmus builds these, not every FMU)
MASTER_FMUS = ("VbiBridge", "VbiVehicle")
#: The slave scripts import these; the shipped copy imports the build's own package instead.
_IMPORTS = re.compile(r"\b(vbi_kernels|fmus\.support)\b")


class BuildError(RuntimeError):
    """An FMU could not be built or failed validation."""


def _sources(fmu: Fmu, kernels: Path):
    """(name in the FMU, file) of everything that decides what ships: the builder too."""
    files = [(f.name, f) for f in (Path(__file__).resolve(), GUARD, SUPPORT, fmu.script, LICENSE,
                                   fmu.script.parent / "README.md")]
    files.append(("kernels/__init__.py", kernels / "__init__.py"))
    for part in fmu.kernels:
        files += [(f"kernels/{p.relative_to(kernels).as_posix()}", p)
                  for p in sorted((kernels / part).rglob("*.py")) if "__pycache__" not in p.parts]
    return files


def _digest(name, fmu: Fmu, newargs, kernels: Path, resources=()) -> str:
    h = hashlib.sha256()
    # the interpreter too: the guard names its libpython and site-packages (_guard_config)
    h.update(json.dumps([name, newargs, pythonfmu.__version__, sys.version_info[:2], sys.prefix,
                         sysconfig.get_config_var("LIBDIR")]).encode())
    for label, f in _sources(fmu, kernels) + [(f"resources/{f.name}", f) for f in resources]:
        h.update(label.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _stage(fmu: Fmu, kernels: Path, tmp: Path, package: str, module: str) -> Path:
    """The build's package (kernels + slave support) and the slave script importing it, in tmp."""
    root = tmp / package
    root.mkdir()
    (root / "__init__.py").write_text(f'"""vbi-cosim kernels and slave support of one FMU build ({package})."""\n')
    shutil.copy2(SUPPORT, root / "support.py")
    (root / "kernels").mkdir()
    shutil.copy2(kernels / "__init__.py", root / "kernels" / "__init__.py")
    for part in fmu.kernels:
        shutil.copytree(kernels / part, root / "kernels" / part, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    text = fmu.script.read_text()
    names = {"vbi_kernels": f"{package}.kernels", "fmus.support": f"{package}.support"}
    script = tmp / f"{module}.py"
    script.write_text(_IMPORTS.sub(lambda m: names[m.group(1)], text))
    return script


def build_one(name: str, out: Path, newargs: dict, force: bool = False, *, kernels: Path = KERNELS,
              resources=()) -> Path:
    """Build (or reuse) one FMU; returns its path.  ``kernels``: the kernel package to bundle
    (another copy of vbi_kernels, for tests); ``resources``: files shipped in its resources
    folder (a bridge's roughness profiles, named by file name in ``rough_profile``)."""
    fmu_def = FMUS[name]
    kernels = Path(kernels)
    resources = _resources(resources)
    out.mkdir(parents=True, exist_ok=True)
    fmu = out / f"{name}.fmu"
    stamp = out / f".{name}.sha256"
    digest = _digest(name, fmu_def, newargs, kernels, resources)
    if not force and fmu.exists() and stamp.exists() and stamp.read_text() == digest:
        return fmu
    # Names unique to the content and options: the wrapper imports the slave and its package
    # by name, and once a module of that name is loaded in a process every later FMU with
    # the same name runs that first one (measured: a 3-axle bridge FMU loaded after a
    # 1-axle one ran the 1-axle script).
    module, package = f"{fmu_def.script.stem}_{digest[:12]}", f"vbi_fmu_{digest[:12]}"
    with tempfile.TemporaryDirectory() as tmp:
        staged_script = _stage(fmu_def, kernels, Path(tmp), package, module)
        sys.path.insert(0, tmp)             # the builder imports the script
        _forget(module, package)            # an FMU of the same content, hosted in this process,
        try:                                # imported its own copy under these names
            built = FmuBuilder.build_FMU(staged_script, dest=out, project_files=[Path(tmp) / package, *resources],
                                         newargs=newargs or None,
                                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        finally:
            while tmp in sys.path:          # the builder adds the script's folder once more
                sys.path.remove(tmp)
            _forget(module, package)        # else an FMU instantiated later re-runs the deleted copy
    built = Path(built)
    if built.name != fmu.name:   # pythonfmu names the FMU after the slave's class
        raise BuildError(f"{name}: the slave script's class is named {built.stem!r}: it must be the FMUS key")
    guard(built, fmu_def.script.parent / "README.md")
    problems = validate_fmu(str(built))
    if problems:
        raise BuildError(f"{name}: fmpy validation found {len(problems)} problem(s):\n  " + "\n  ".join(problems))
    stamp.write_text(digest)
    return Path(built)


def _resources(files) -> list:
    """The resource files as absolute paths; BuildError for a missing one or a clash of names."""
    paths = [Path(f).expanduser().resolve() for f in files]
    for f in paths:
        if not f.is_file():
            raise BuildError(f"--resource {f}: no such file")
    names = [f.name for f in paths]
    clash = sorted({n for n in names if names.count(n) > 1 or n.startswith("vbi_fmu_")})
    if clash:
        raise BuildError(f"--resource: the file names {clash} clash in the FMU's resources folder")
    return paths


def _forget(module: str, package: str) -> None:
    for key in [k for k in sys.modules if k == module or k == package or k.startswith(package + ".")]:
        del sys.modules[key]


_TYPES = {"Real": "GV_REAL", "Integer": "GV_INTEGER", "Enumeration": "GV_INTEGER", "Boolean": "GV_BOOLEAN",
          "String": "GV_STRING"}


def _guard_config(md, impl: str, libpython=None) -> str:
    """guard_config.h: the variable table of fmi2_guard.c, indexed by value reference, and
    what the guard needs to name a missing runtime: the modules of RUNTIME, and the shared
    libpython it loads when the host has no Python (``libpython``: (path, soname); default
    the building Python's, from sysconfig; "" where there is none: a static build)."""
    if libpython is None:
        soname = sysconfig.get_config_var("INSTSONAME") or ""
        soname = soname if ".so" in soname else ""      # a static libpython3.x.a cannot be loaded
        path = Path(sysconfig.get_config_var("LIBDIR") or "", soname)
        libpython = (str(path) if soname and path.is_file() else "", soname)
    by_vr = {v.valueReference: v for v in md.modelVariables}
    by_name = {v.name: v for v in md.modelVariables}
    rows = []
    for vr in range(max(by_vr) + 1 if by_vr else 0):
        v = by_vr.get(vr)
        if v is None:
            rows.append("    {0, 0, \"\", -1},")
            continue
        settable = v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")
        flags = ("GV_SET_INIT | GV_SET_RUN" if settable else
                 "GV_SET_INIT" if v.causality == "parameter" else "0")
        rate = by_name.get(f"{v.name}{RATE_SUFFIX}")
        rate = rate.valueReference if v.causality == "input" and rate is not None and rate.causality == "local" else -1
        rows.append(f"    {{{_TYPES[v.type]}, {flags}, {json.dumps(v.name)}, {rate}}},")
    error = next((v.valueReference for v in md.modelVariables if v.name == "error" and v.type == "String"), -1)
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    runtime = ", ".join(json.dumps(m) for m in RUNTIME)
    # where the building Python finds the runtime: the PYTHONPATH the guard's message suggests
    specs = [importlib.util.find_spec(m) for m in RUNTIME]
    sites = [str(Path(sp.origin).parent.parent) for sp in specs if sp is not None and sp.origin]
    pythonpath = os.pathsep.join(dict.fromkeys(sites)) or sysconfig.get_paths()["purelib"]
    return "\n".join([f"/* written by fmus/build.py from {md.modelName}'s modelDescription.xml */",
                      f"#define GUARD_IMPL {json.dumps(impl)}", f"#define GUARD_ERROR_VR {error}",
                      f"#define GUARD_RUNTIME {runtime}", f"#define GUARD_RUNTIME_TEXT {json.dumps(' and '.join(RUNTIME))}",
                      f"#define GUARD_PYTHON_VERSION {json.dumps(version)}",
                      f"#define GUARD_LIBPYTHON {json.dumps(libpython[0])}",
                      f"#define GUARD_LIBPYTHON_SONAME {json.dumps(libpython[1])}",
                      f"#define GUARD_PYTHONPATH {json.dumps(pythonpath)}",
                      f"#define GUARD_N_VR {len(rows)}", "static const GuardVar GUARD_VARS[] = {", *rows, "};", ""])


def _metadata() -> dict:
    """Version, licence and copyright of this project, and the runtime requirements, from its
    installed metadata (pyproject.toml) and LICENSE."""
    requires = [r.split(";")[0].strip() for r in metadata.requires("vbi-cosim") or ()]
    runtime = [r for r in requires if re.split(r"[<>=!~ ]", r)[0] in RUNTIME]
    if len(runtime) != len(RUNTIME):
        raise BuildError(f"pyproject.toml names {runtime} of the FMUs' runtime {RUNTIME}")
    return dict(version=metadata.version("vbi-cosim"), license="MIT",
                copyright=LICENSE.read_text().splitlines()[2].strip(), runtime=runtime)


def _model_description(xml: bytes, meta: dict) -> bytes:
    """pythonfmu's modelDescription.xml with what this build adds: canInterpolateInputs (the
    guard's fmi2SetRealInputDerivatives hands first derivatives to the slaves' ``_rate``
    locals), needsExecutionTool="false" (a Python with numpy and scipy is a runtime
    requirement, resources/requirements.txt, not a tool to couple to), version, licence,
    copyright and this project as the generation tool; the model structure's dependencies
    (none: no feedthrough) and initial unknowns (every output)."""
    text = xml.decode("utf-8")
    tool = f"vbi-cosim {meta['version']} (fmus/build.py) on PythonFMU {pythonfmu.__version__}"
    for pattern, value in ((r'canInterpolateInputs="false"', 'canInterpolateInputs="true"'),
                           (r'needsExecutionTool="true"', 'needsExecutionTool="false"'),
                           (r'generationTool="[^"]*"', f'generationTool="{tool}" version="{meta["version"]}" '
                                                       f'license="{meta["license"]}" '
                                                       f'copyright="{xml_escape(meta["copyright"])}"')):
        text, n = re.subn(pattern, value, text, count=1)
        if n != 1:
            raise BuildError(f"modelDescription.xml: no {pattern} to rewrite (pythonfmu {pythonfmu.__version__})")
    # the model structure: no output depends directly on an input (each is computed by a
    # step from the inputs of that step; an input set now acts from the next step), and
    # every output (initial = calculated) is an initial unknown, depending on the
    # parameters and the inputs set in initialisation mode (no dependencies attribute)
    outputs = re.search(r"<Outputs>(.*?)</Outputs>", text, re.S)
    if outputs is None:
        raise BuildError("modelDescription.xml: no <Outputs> in the model structure")
    indices = re.findall(r'<Unknown index="(\d+)"\s*/>', outputs.group(1))
    unknowns = "".join(f'\n\t\t\t<Unknown index="{i}" dependencies=""/>' for i in indices)
    initial = "".join(f'\n\t\t\t<Unknown index="{i}"/>' for i in indices)
    text = (text[:outputs.start()] + f"<Outputs>{unknowns}\n\t\t</Outputs>\n\t\t<InitialUnknowns>{initial}"
            f"\n\t\t</InitialUnknowns>" + text[outputs.end():])
    return text.encode("utf-8")


def _documentation(readme: Path, name: str) -> bytes:
    """documentation/index.html: the FMU folder's README as preformatted text."""
    body = html.escape(readme.read_text(encoding="utf-8"))
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name}</title></head>\n"
            f"<body><pre style=\"white-space: pre-wrap\">{body}</pre></body></html>\n").encode("utf-8")


def _pythonfmu_license() -> bytes:
    files = [f for f in metadata.files("pythonfmu") or () if f.name.upper().startswith("LICENSE")]
    if not files:
        raise BuildError("pythonfmu's licence text is not installed with it: cannot ship it in the FMU")
    return files[0].locate().read_bytes()


def guard(fmu: Path, readme: Path) -> None:
    """Put fmi2_guard (guard/README.md) in front of pythonfmu's library for this platform:
    it becomes binaries/<platform>/<id>.so and loads pythonfmu's, renamed <id>.pythonfmu.so.
    The FMU also gets its modelDescription's additions (``_model_description``), only this
    platform's binaries, documentation/index.html (``readme``), licenses/ (this project's
    and pythonfmu's) and resources/requirements.txt."""
    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    folder = f"binaries/{fmpy.platform}/"
    lib, impl = f"{ident}{fmpy.sharedLibraryExtension}", f"{ident}.pythonfmu{fmpy.sharedLibraryExtension}"
    if fmpy.system == "windows":
        raise BuildError("fmi2_guard is built with a Unix C compiler: build the FMUs on Linux or macOS")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise BuildError("a C compiler is needed for the FMUs' FMI front (fmus/guard): install gcc or set CC")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "guard_config.h").write_text(_guard_config(md, impl))
        shim = Path(tmp) / lib
        headers = Path(fmpy.__file__).parent / "c-code"   # the standard's fmi2 headers, shipped by fmpy
        cmd = [cc, "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror",
               f"-I{tmp}", f"-I{headers}", "-o", str(shim), str(GUARD), "-ldl", "-lpthread"]
        if fmpy.system == "linux":
            cmd.insert(-3, "-Wl,-Bsymbolic")
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise BuildError(f"cannot run the C compiler {cc!r} (CC): {exc}") from None
        if done.returncode != 0:
            raise BuildError(f"compiling {GUARD.name} failed ({' '.join(cmd)}):\n{done.stderr[-3000:]}")
        staged = Path(tmp) / fmu.name
        meta = _metadata()
        added = {"documentation/index.html": _documentation(readme, md.modelName),
                 "licenses/LICENSE.txt": LICENSE.read_bytes(), "licenses/pythonfmu-LICENSE.txt": _pythonfmu_license(),
                 "resources/requirements.txt": ("\n".join(meta["runtime"]) + "\n").encode()}
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as dst:
            if folder + lib not in src.namelist():
                raise BuildError(f"{fmu.name}: pythonfmu shipped no {folder}{lib}")
            for item in src.infolist():
                if item.filename.startswith("binaries/") and not item.filename.startswith(folder):
                    continue    # only the platform built (guarded) and tested here: not pythonfmu's win64
                data = src.read(item)
                if item.filename == folder + lib:
                    item.filename = folder + impl
                if item.filename == "modelDescription.xml":
                    data = _model_description(data, meta)
                dst.writestr(item, data)
            for name, data in added.items():
                dst.writestr(zipfile.ZipInfo(name, date_time=src.getinfo("modelDescription.xml").date_time), data,
                             zipfile.ZIP_DEFLATED)
            entry = zipfile.ZipInfo(folder + lib, date_time=src.getinfo(folder + lib).date_time)
            entry.external_attr = 0o755 << 16
            dst.writestr(entry, shim.read_bytes(), zipfile.ZIP_DEFLATED)
        shutil.move(staged, fmu)


def build(out=DEFAULT_OUT, axles: int = 1, force: bool = False, *, spans: int = SPAN_SLOTS,
          monitors: int = MONITOR_SLOTS, modal: int = STANDALONE_MODAL, points: int = STANDALONE_POINTS, names=None,
          kernels: Path = KERNELS, resources=(), choices: str = CHOICE_TYPES[0],
          vehicle: str = DEFAULT_LINEAR_VEHICLE, fleet: int = 1) -> dict:
    """Build the FMUs into ``out``; returns {model identifier: path}.

    ``axles``, ``spans``, ``monitors``, ``modal`` and ``points`` fix the bridge's number of
    per-axle variable groups, of span parameter slots (span_s, EI_s, rhoA_s), of monitor
    output slots (and extra monitor positions), of modal output slots (q_j, qd_j) and of
    deck points (point_x_p, wd_p, evenly spaced over [0, L]); they become the ``__init__``
    defaults of the shipped slave.  ``resources``: files for the bridge's resources folder.
    ``choices``: the choices (contact, end conditions, ...) as FMI Enumerations, the standard's,
    or as Integers 1 .. n for hosts that ignore Enumerations (libcosim, ecos; CHOICE_TYPES).
    ``vehicle``: what VbiLinearVehicle is built for (its number of axles and DOFs, and its
    start values): a preset name (vbi_kernels.vehicle.presets) or ``"A axles, N dofs"``;
    ``fleet``: how many identical copies of it one instance carries (a convoy's FMU).
    ``names`` limits the build to some model identifiers (default: all of ``FMUS``).
    An FMU file is always named ``<model identifier>.fmu``: build different axle counts
    into different folders.
    """
    for field, value, low in (("axles", axles, 1), ("spans", spans, 1), ("monitors", monitors, 0),
                              ("modal", modal, 0), ("points", points, 0), ("fleet", fleet, 1)):
        try:
            check_whole(field, value, low)
        except ParameterError as exc:
            raise BuildError(str(exc)) from None
    if choices not in CHOICE_TYPES:
        raise BuildError(f"choices = {choices!r}: must be one of {', '.join(CHOICE_TYPES)}")
    names = tuple(FMUS) if names is None else tuple(names)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise BuildError(f"unknown FMU(s) {unknown}: choose from {list(FMUS)}")
    newargs = {"VbiBridge": {"axles": axles, "spans": spans, "monitors": monitors, "modal": modal, "points": points,
                             "choices": choices},
               "VbiVehicle": {"choices": choices}, "VbiLinearVehicle": {"choices": choices, "vehicle": vehicle,
                                                                            **({"fleet": fleet} if fleet != 1 else {})}}
    if "VbiLinearVehicle" in names:
        _check_vehicle(vehicle)
    out = Path(out)
    return {name: build_one(name, out, newargs.get(name, {}), force, kernels=kernels,
                            resources=resources if name == "VbiBridge" else ())
            for name in names}


def ensure_fmus(axles: int, out=None, modal: int = MODAL_SLOTS, *, spans: int = SPAN_SLOTS,
                monitors: int = MONITOR_SLOTS, choices: str = CHOICE_TYPES[0], points: int = DECK_POINTS) -> dict:
    """Paths of the bridge (``axles`` axles, ``modal`` modal output slots, ``spans`` span
    slots, ``monitors`` monitor slots) and vehicle FMUs, with ``choices`` (CHOICE_TYPES), in
    ``out`` (default build/fmus/axlesN-modalM, and -spansS, -monitorsK, -pointsP, -integer when
    not the default), built if needed; ``points`` deck points."""
    if out is None:
        tag = "".join(f"-{name}{n}" for name, n, default in (("spans", spans, SPAN_SLOTS),
                                                              ("monitors", monitors, MONITOR_SLOTS),
                                                              ("points", points, DECK_POINTS)) if n != default)
        tag += f"-{choices}" if choices != CHOICE_TYPES[0] else ""
        out = DEFAULT_OUT / f"axles{axles}-modal{modal}{tag}"
    with build_lock():
        return build(Path(out), axles=axles, spans=spans, monitors=monitors, modal=modal, points=points,
                     names=MASTER_FMUS, choices=choices)


def ensure_vehicle_fmu(n_axles: int, n_dofs: int, root=None, *, choices: str = CHOICE_TYPES[0],
                       fleet: int = 1) -> Path:
    """The path of a VbiLinearVehicle for ``fleet`` identical vehicles of ``n_axles`` axles and
    ``n_dofs`` DOFs (a master sets their matrices), in ``root``/vehicle-Aaxles-Ndofs (and
    -xK for a fleet, -integer; ``root`` default build/fmus), built if needed."""
    spec = f"{n_axles} axles, {n_dofs} dofs"
    folder = (f"vehicle-{n_axles}axles-{n_dofs}dofs" + (f"-x{fleet}" if fleet != 1 else "")
              + (f"-{choices}" if choices != CHOICE_TYPES[0] else ""))
    out = Path(DEFAULT_OUT if root is None else root) / folder
    with build_lock():
        return build(Path(out), names=("VbiLinearVehicle",), choices=choices, vehicle=spec,
                     fleet=fleet)["VbiLinearVehicle"]


def _check_vehicle(spec):
    """BuildError unless ``spec`` names a vehicle VbiLinearVehicle can be built for."""
    try:
        from_spec(spec)
    except ParameterError as exc:
        raise BuildError(f"vehicle = {spec!r}: {exc.reason}") from None


@contextlib.contextmanager
def build_lock():
    """An exclusive file lock while FMUs are built: processes on one machine (a sweep's
    workers, a run beside them) would otherwise build the same FMU into one folder at once."""
    try:
        import fcntl
    except ImportError:        # not POSIX: no lock
        yield
        return
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with open(BUILD_DIR / ".fmu-build.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def main(argv=None, ssp_writer=None) -> int:
    """The command line; ``ssp_writer(out)``: writes the paper's SSPs into ``out`` and returns
    their paths (``--ssp``: build_fmus.py passes master.ssp's, which builds on this module)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default build/fmus)")
    parser.add_argument("--axles", type=int, default=1, help="axles (vehicles) the bridge FMU takes (default 1)")
    parser.add_argument("--spans", type=int, default=SPAN_SLOTS,
                        help=f"span parameter slots span_s, EI_s, rhoA_s of the bridge FMU (default {SPAN_SLOTS})")
    parser.add_argument("--monitors", type=int, default=MONITOR_SLOTS,
                        help=f"monitor output slots of the bridge FMU (default {MONITOR_SLOTS})")
    parser.add_argument("--modal", type=int, default=STANDALONE_MODAL,
                        help=f"modal output slots q_j, qd_j of the bridge FMU (default {STANDALONE_MODAL}, the "
                             f"default n_modes; the master's builds have {MODAL_SLOTS})")
    parser.add_argument("--points", type=int, default=STANDALONE_POINTS,
                        help=f"deck points point_x_p, wd_p (deck velocity) of the bridge FMU (default "
                             f"{STANDALONE_POINTS}; the master's builds have {DECK_POINTS})")
    parser.add_argument("--choices", choices=CHOICE_TYPES, default=CHOICE_TYPES[0],
                        help="the choices (contact, end conditions, ...) as FMI Enumerations (default) or as "
                             "Integers 1 .. n, for hosts that ignore Enumerations (libcosim, ecos)")
    parser.add_argument("--resource", action="append", default=[], metavar="FILE",
                        help="ship FILE in the bridge FMU's resources folder: a roughness profile that "
                             "rough_profile then names by its file name (repeatable)")
    parser.add_argument("--vehicle", default=DEFAULT_LINEAR_VEHICLE,
                        help="what VbiLinearVehicle is built for (its axles, DOFs and start values): a preset "
                             f"(default {DEFAULT_LINEAR_VEHICLE}; paper-quarter-car, half-car, three-axle-truck, "
                             "ice3-car) or 'A axles, N dofs'")
    parser.add_argument("--fleet", type=int, default=1,
                        help="identical vehicles one VbiLinearVehicle instance carries (default 1; a convoy's "
                             "FMU: axles and DOFs numbered vehicle by vehicle)")
    parser.add_argument("--only", choices=sorted(FMUS), action="append", help="build only this FMU (repeatable)")
    parser.add_argument("--force", action="store_true", help="rebuild even if unchanged")
    parser.add_argument("--ssp", action="store_true",
                        help="also write paper-smooth.ssp and paper-rough.ssp into --out: the paper's cases on "
                             "a compliant tyre, for any FMI master that reads SSP (docs/other-tools.md)")
    args = parser.parse_args(argv)
    if args.ssp and ssp_writer is None:
        parser.error("--ssp: run build_fmus.py (it writes the SSPs with master.ssp)")
    try:
        paths = build(args.out, args.axles, args.force, spans=args.spans, monitors=args.monitors, modal=args.modal,
                      points=args.points, names=args.only, resources=args.resource, choices=args.choices,
                      vehicle=args.vehicle, fleet=args.fleet)
    except BuildError as exc:
        print(f"build_fmus: error: {exc}", file=sys.stderr)
        return 1
    for name, path in paths.items():
        print(f"{name}: {path}  (validated)")
    if args.ssp:
        for path in ssp_writer(Path(args.out)):
            print(f"{path.name}: {path}  (SSP 1.0; parameter set initialValues)")
    return 0


