"""Where a result came from: the ``provenance`` object of every JSON the command line writes.

    version    the package's version, and ``commit`` (``+dirty`` when the tree has changes)
               when it runs from a git checkout
    created    ISO 8601 time (UTC) the result was made
    solver     the solver and, for the co-simulation, its coupling settings
    scenario   every parameter of the scenario (master.results.describe), when there is one
    python, packages   the interpreter and the numerical packages' versions
    command    the command line, when there is one

A reproduction's adds the wall time of each sweep; paths in it are relative to its folder.
"""
from __future__ import annotations

import datetime
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from master.results import describe, jsonable

__all__ = ["provenance", "solver_settings", "PACKAGES"]

#: the packages whose versions decide the numbers
PACKAGES = ("numpy", "scipy", "fmpy", "pythonfmu")
_ROOT = Path(__file__).resolve().parents[1]


def solver_settings(options: dict) -> dict:
    """The solver of ``options`` (scenario_file's: solver, scheme, ...) with its coupling
    settings when it is the co-simulation."""
    solver = options.get("solver", "cosim")
    if solver != "cosim":
        return {"name": solver}
    return {"name": solver, **{k: options[k] for k in ("scheme", "acceleration", "coupling_tol", "vehicle_fmus")
                                if k in options}}


def provenance(solver: dict, scenario=None, argv=None, **extra) -> dict:
    """The provenance object (module docstring) of a result made by ``solver`` (its settings:
    ``solver_settings``) of ``scenario`` (None for a result of many, e.g. a sweep: ``extra``
    says what)."""
    out = {"version": _version(), **_commit(), "created": datetime.datetime.now(datetime.timezone.utc)
           .isoformat(timespec="seconds"), "solver": solver}
    if scenario is not None:
        out["scenario"] = describe(scenario)
    out["python"] = platform.python_version()
    out["packages"] = {name: _package_version(name) for name in PACKAGES}
    argv = sys.argv if argv is None else argv
    if argv:
        out["command"] = " ".join([Path(argv[0]).name] + list(argv[1:]))
    out.update(extra)
    return jsonable(out)


def _version() -> str:
    return _package_version("vbi-cosim")


def _package_version(name) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _commit() -> dict:
    """{"commit": hash[+dirty]} when the package runs from a git checkout, else {}."""
    if not (_ROOT / ".git").exists():
        return {}
    try:
        head = subprocess.run(["git", "-C", str(_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": head + ("+dirty" if dirty else "")} if head else {}
