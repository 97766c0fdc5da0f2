"""The FMUs of vbi-cosim (importable as ``fmus``): the slave scripts ``bridge/`` and
``vehicle/`` (a variable table each, plus calls into vbi_kernels), what both slaves share
(``support.py``), their FMI front (``guard/``) and the builder (``build.py``), which ships
each slave with ``support.py`` and its kernels in one package unique to the build.  The
master imports only ``fmus.build`` from here; see docs/architecture.md and docs/pitfalls.md."""
