#!/usr/bin/env python3
"""Build the bridge and vehicle FMUs (FMI 2.0 co-simulation, pythonfmu) and validate them.

    python build_fmus.py [--out DIR] [--axles N] [--monitors K] [--only NAME] [--force]

Each FMU bundles its kernel package under its own name (vbi_bridge, vbi_vehicle), declares
canGetAndSetFMUstate and canSerializeFMUstate, and must pass fmpy's validation with no
problem.  A build is skipped when the sources, the options and the pythonfmu version are
unchanged (content hash), so tests and the CLI can call ``build()`` cheaply.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
DEFAULT_OUT = ROOT / "build" / "fmus"

FMUS = {  # model identifier: (slave script, bundled kernel package)
    "VbiBridge": (ROOT / "fmus" / "bridge" / "vbi_bridge_fmu.py", ROOT / "fmus" / "bridge" / "vbi_bridge"),
    "VbiVehicle": (ROOT / "fmus" / "vehicle" / "vbi_vehicle_fmu.py", ROOT / "fmus" / "vehicle" / "vbi_vehicle"),
}
GUARD = ROOT / "fmus" / "guard" / "fmi2_guard.c"   # the FMI front put before pythonfmu's library


class BuildError(RuntimeError):
    """An FMU could not be built or failed validation."""


def _sources(script: Path, package: Path):
    files = [Path(__file__).resolve(), GUARD, script]   # this builder too: it decides what is shipped
    files += sorted(p for p in package.rglob("*.py") if "__pycache__" not in p.parts)
    return files


def _digest(name, script, package, newargs) -> str:
    import pythonfmu
    h = hashlib.sha256()
    h.update(json.dumps([name, newargs, pythonfmu.__version__, sys.version_info[:2]]).encode())
    for f in _sources(script, package):
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())   # follows the links of the shared files
    return h.hexdigest()


def build_one(name: str, out: Path, newargs: dict, force: bool = False) -> Path:
    """Build (or reuse) one FMU; returns its path."""
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    script, package = FMUS[name]
    out.mkdir(parents=True, exist_ok=True)
    fmu = out / f"{name}.fmu"
    stamp = out / f".{name}.sha256"
    digest = _digest(name, script, package, newargs)
    if not force and fmu.exists() and stamp.exists() and stamp.read_text() == digest:
        return fmu
    # The wrapper imports the slave by module name and, once a module of that name is loaded
    # in a process, every later FMU with the same name runs that first file (measured:
    # a 3-axle bridge FMU loaded after a 1-axle one ran the 1-axle script).  So the shipped
    # script gets a name unique to its content and options.
    module = f"{script.stem}_{digest[:12]}"
    with tempfile.TemporaryDirectory() as tmp:
        staged = Path(tmp) / package.name   # a clean copy: links resolved, no caches
        shutil.copytree(package, staged, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        staged_script = Path(tmp) / f"{module}.py"
        shutil.copy2(script, staged_script)
        sys.path.insert(0, tmp)             # the builder imports the script
        sys.modules.pop(module, None)       # an FMU of the same content, hosted in this process,
        try:                                # imported its own copy under this name
            built = FmuBuilder.build_FMU(staged_script, dest=out, project_files=[staged], newargs=newargs or None,
                                         canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        finally:
            while tmp in sys.path:          # the builder adds the script's folder once more
                sys.path.remove(tmp)
            sys.modules.pop(module, None)   # else an FMU instantiated later re-runs the deleted copy
    guard(Path(built))
    problems = validate_fmu(str(built))
    if problems:
        raise BuildError(f"{name}: fmpy validation found {len(problems)} problem(s):\n  " + "\n  ".join(problems))
    stamp.write_text(digest)
    return Path(built)


_TYPES = {"Real": "GV_REAL", "Integer": "GV_INTEGER", "Enumeration": "GV_INTEGER", "Boolean": "GV_BOOLEAN",
          "String": "GV_STRING"}


def _guard_config(md, impl: str) -> str:
    """guard_config.h: the variable table of fmi2_guard.c, indexed by value reference."""
    by_vr = {v.valueReference: v for v in md.modelVariables}
    rows = []
    for vr in range(max(by_vr) + 1 if by_vr else 0):
        v = by_vr.get(vr)
        if v is None:
            rows.append("    {0, 0, \"\"},")
            continue
        settable = v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")
        flags = ("GV_SET_INIT | GV_SET_RUN" if settable else
                 "GV_SET_INIT" if v.causality == "parameter" else "0")
        rows.append(f"    {{{_TYPES[v.type]}, {flags}, {json.dumps(v.name)}}},")
    error = next((v.valueReference for v in md.modelVariables if v.name == "error" and v.type == "String"), -1)
    return "\n".join([f"/* written by build_fmus.py from {md.modelName}'s modelDescription.xml */",
                      f"#define GUARD_IMPL {json.dumps(impl)}", f"#define GUARD_ERROR_VR {error}",
                      f"#define GUARD_N_VR {len(rows)}", "static const GuardVar GUARD_VARS[] = {", *rows, "};", ""])


def guard(fmu: Path) -> None:
    """Put fmi2_guard (fmus/guard/README.md) in front of pythonfmu's library for this platform:
    it becomes binaries/<platform>/<id>.so and loads pythonfmu's, renamed <id>.pythonfmu.so."""
    import fmpy
    from fmpy import read_model_description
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
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as dst:
            if folder + lib not in src.namelist():
                raise BuildError(f"{fmu.name}: pythonfmu shipped no {folder}{lib}")
            for item in src.infolist():
                data = src.read(item)
                if item.filename == folder + lib:
                    item.filename = folder + impl
                dst.writestr(item, data)
            entry = zipfile.ZipInfo(folder + lib, date_time=src.getinfo(folder + lib).date_time)
            entry.external_attr = 0o755 << 16
            dst.writestr(entry, shim.read_bytes(), zipfile.ZIP_DEFLATED)
        shutil.move(staged, fmu)


def build(out=DEFAULT_OUT, axles: int = 1, force: bool = False, *, monitors: int = 8, modal: int = 50,
          names=None) -> dict:
    """Build the FMUs into ``out``; returns {model identifier: path}.

    ``axles``, ``monitors`` and ``modal`` fix the bridge's number of per-axle variable
    groups, of monitor output slots and of modal output slots (q_j, qd_j); they become the
    ``__init__`` defaults of the shipped slave.
    ``names`` limits the build to some model identifiers (default: all of ``FMUS``).
    An FMU file is always named ``<model identifier>.fmu``: build different axle counts
    into different folders.
    """
    for field, value, low in (("axles", axles, 1), ("monitors", monitors, 0), ("modal", modal, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise BuildError(f"{field} = {value!r}: must be a whole number >= {low}")
    names = tuple(FMUS) if names is None else tuple(names)
    unknown = [n for n in names if n not in FMUS]
    if unknown:
        raise BuildError(f"unknown FMU(s) {unknown}: choose from {list(FMUS)}")
    newargs = {"VbiBridge": {"axles": axles, "monitors": monitors, "modal": modal}, "VbiVehicle": {}}
    out = Path(out)
    return {name: build_one(name, out, newargs[name], force) for name in names}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default build/fmus)")
    parser.add_argument("--axles", type=int, default=1, help="axles (vehicles) the bridge FMU takes (default 1)")
    parser.add_argument("--monitors", type=int, default=8, help="monitor output slots of the bridge FMU (default 8)")
    parser.add_argument("--modal", type=int, default=50, help="modal output slots q_j, qd_j of the bridge FMU (default 50)")
    parser.add_argument("--only", choices=sorted(FMUS), action="append", help="build only this FMU (repeatable)")
    parser.add_argument("--force", action="store_true", help="rebuild even if unchanged")
    args = parser.parse_args(argv)
    try:
        paths = build(args.out, args.axles, args.force, monitors=args.monitors, modal=args.modal, names=args.only)
    except BuildError as exc:
        print(f"build_fmus: error: {exc}", file=sys.stderr)
        return 1
    for name, path in paths.items():
        print(f"{name}: {path}  (validated)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
