"""The physics of vbi-cosim as pure functions and frozen dataclasses over numpy arrays
(numpy and scipy only): ``common`` (ParameterError and value checks, the time steppers),
``bridge`` (beam and exact modes, the modal bridge, roughness, static influence lines) and
``vehicle`` (the 2-DOF model and its phases, the tyre, kinematics).

The monolithic solver, the FMU slaves and the tests call these; each FMU bundles a copy of
this package under a name unique to its build (fmus/build.py).  Inside the package every
import is relative, so the copy needs no edit.
"""
