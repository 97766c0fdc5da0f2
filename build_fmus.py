#!/usr/bin/env python3
"""Build the bridge and vehicle FMUs: ``python build_fmus.py --help``.  The builder is
``fmus/build.py`` (importable as ``fmus.build``), beside the slaves it builds."""
from fmus.build import BuildError, build, build_one, ensure_fmus, main  # noqa: F401 - the builder's API

if __name__ == "__main__":
    raise SystemExit(main())
