"""The FMUs of vbi-cosim (importable as ``fmus``): the slave scripts ``bridge/`` and
``vehicle/`` (a variable table each, plus calls into vbi_kernels), what both slaves share
(``support.py``), their FMI front (``guard/``) and the builder (``build.py``)."""
