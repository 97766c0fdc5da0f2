"""Sanity checks of a scenario: a number that is probably wrong comes with a warning.

Each check is cheap, runs before the crossing and does not depend on the solver; each
warning is one sentence naming the quantity, its value, why it matters and what to
change.  ``solver.solve`` puts them in ``Result.extra["warnings"]`` (the JSON ``warnings``
list); the command line prints them on stderr as they are found.  The thresholds are
here, once (docs/readings.md, Sanity warnings, says how they were chosen).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import Harmonic, ISO8608
from vbi_kernels.bridge.static import influence_lines

__all__ = ["scenario_warnings", "modal_truncation", "static_truncation", "MIN_STEPS_PER_PERIOD", "MAX_PLAUSIBLE_SPEED",
           "TRUNCATION_TOL", "EXPLICIT_SCHEMES"]

#: time steps per period of the bridge's first mode and of the vehicles' modes on a rigid
#: road below which D_d, D_m are not converged (Wilson-theta's period error is ~1 % at 10)
MIN_STEPS_PER_PERIOD = 10
#: m/s (540 km/h): beyond every road and rail vehicle (the fastest trains run at about 100 m/s)
MAX_PLAUSIBLE_SPEED = 150.0
#: relative error of the static response rebuilt from the retained modes (one axle load on
#: a monitor) beyond which D_d or D_m is biased by about as much
TRUNCATION_TOL = 0.01
#: time steps per shortest road wavelength below which the wheel's input is aliased
MIN_STEPS_PER_WAVELENGTH = 4
#: co-simulation schemes that exchange the forces once a macro step (first order in h)
EXPLICIT_SCHEMES = ("gauss-seidel", "jacobi")


def scenario_warnings(scenario, *, scheme: str = "implicit") -> list:
    """The warnings of ``scenario`` (a master.scenario.Scenario), as sentences; ``scheme``:
    the co-simulation's coupling scheme (explicit ones are first order)."""
    h = scenario.crossing_time / scenario.steps
    out = []
    out += _steps(scenario, h)
    out += _speed(scenario)
    out += _road(scenario, h)
    out += modal_truncation(scenario.beam, scenario.n_modes, tuple(scenario.monitors))
    if scheme in EXPLICIT_SCHEMES:
        out.append(f"scheme = '{scheme}' exchanges the forces once a macro step: its results are first order in "
                   f"the step (h = {h:.3g} s; halving it halves the error), and rigid contact is unstable under it; "
                   "the implicit scheme (the default) solves each step's interface to the tolerance")
    return out


def _steps(scenario, h) -> list:
    """Too few steps for the bridge's first mode, for the vehicles' modes, or for the bridge's highest mode."""
    out = []
    omega = _frequencies(scenario.beam, scenario.n_modes)
    T1, Tn = 2.0 * math.pi / omega[0], 2.0 * math.pi / omega[-1]
    need = _count(MIN_STEPS_PER_PERIOD * scenario.crossing_time / T1)
    if T1 / h < MIN_STEPS_PER_PERIOD:
        out.append(f"steps = {scenario.steps} over the {scenario.crossing_time:.4g} s crossing give {T1 / h:.3g} steps per "
                   f"period of the bridge's first mode (f1 = {1.0 / T1:.4g} Hz), fewer than {MIN_STEPS_PER_PERIOD}: "
                   f"D_d and D_m are not converged; take at least {need} steps (a macro step of at most "
                   f"{T1 / MIN_STEPS_PER_PERIOD:.3g} s)")
    fastest = max((float(v.natural_frequencies(held=True).max(initial=0.0)), j)
                  for j, v in enumerate(scenario.linear_fleet().vehicles))
    if fastest[0] > 0.0 and 2.0 * math.pi / fastest[0] / h < MIN_STEPS_PER_PERIOD:
        Tv = 2.0 * math.pi / fastest[0]
        out.append(f"the time step h = {h:.3g} s gives {Tv / h:.3g} steps per period of vehicle {fastest[1]}'s highest mode "
                   f"on a rigid road (f = {1.0 / Tv:.4g} Hz), fewer than {MIN_STEPS_PER_PERIOD}: its response is "
                   f"not converged; take at least {_count(MIN_STEPS_PER_PERIOD * scenario.crossing_time / Tv)} "
                   "steps")
    if h > Tn and T1 / h >= MIN_STEPS_PER_PERIOD:
        first = int(np.flatnonzero(2.0 * math.pi / omega < h)[0]) + 1
        out.append(f"bridge modes {first}..{scenario.n_modes} have periods shorter than the time step h = {h:.3g} s "
                   f"(mode {scenario.n_modes}: {Tn:.3g} s): the stepper cannot follow their vibration; take "
                   f"{_count(scenario.crossing_time / Tn)} steps or more, or fewer modes")
    return out


def _count(x) -> str:
    """A count to advise, rounded up: a number beyond any run is said as such."""
    return f"{math.ceil(x)}" if math.isfinite(x) and x < 1e12 else "far more than 10^12"


@functools.lru_cache(maxsize=64)
def _frequencies(beam, n_modes):
    """The bridge's natural frequencies (rad/s): a sweep asks for the same ones every run."""
    return modal_basis(beam, n_modes).omega


def _road(scenario, h) -> list:
    """A road whose shortest wavelength passes in fewer than MIN_STEPS_PER_WAVELENGTH steps:
    the surface under the wheel, its rate and acceleration (v^2 r'') are sampled too coarsely."""
    rough = scenario.roughness
    shortest = (1.0 / rough.n_max if isinstance(rough, ISO8608) else
                rough.wavelength if isinstance(rough, Harmonic) else None)
    v = max(abs(float(scenario.speed.speed(0.0))), abs(float(scenario.speed.speed(scenario.crossing_time))))
    if shortest is None or v * h * MIN_STEPS_PER_WAVELENGTH <= shortest:
        return []
    rigid = " (rigid contact: the wheel follows every wavelength; a tyre filters them)" \
        if scenario.contact == "rigid" else ""
    return [f"the road's shortest wavelength, {shortest:.3g} m, passes in {shortest / (v * h):.3g} time steps "
            f"(v h = {v * h:.3g} m), fewer than {MIN_STEPS_PER_WAVELENGTH}: the wheel's input is aliased{rigid}; "
            f"take at least {_count(MIN_STEPS_PER_WAVELENGTH * v * scenario.crossing_time / shortest)} steps, or "
            "a road with longer waves"]


def _speed(scenario) -> list:
    """A speed beyond every vehicle (anywhere on the crossing)."""
    speed = scenario.speed
    v = max(abs(float(speed.speed(0.0))), abs(float(speed.speed(scenario.crossing_time))))
    if v <= MAX_PLAUSIBLE_SPEED:
        return []
    alpha = scenario.meta.get("alpha")
    said = f" (alpha = {alpha:g})" if alpha is not None else ""
    return [f"the speed reaches {v:.4g} m/s = {3.6 * v:.4g} km/h{said}, beyond every road and rail vehicle "
            f"(> {MAX_PLAUSIBLE_SPEED:g} m/s): a nondimensional study, not a real crossing"]


@functools.lru_cache(maxsize=64)
def modal_truncation(beam, n_modes: int, monitors: tuple) -> tuple:
    """Warnings (a tuple of sentences) where ``n_modes`` modes rebuild the static deflection
    or moment at a monitor, under one axle load on it (the worst case), worse than
    TRUNCATION_TOL against the exact influence lines: D_d, D_m there are then low (or high)
    by up to about as much.  Each says how many modes would do: under a point load the
    modal moment converges as 1/n and the deflection as 1/n^3 (measured on the paper's
    span: 5.0 % low with 8 modes, 1.0 % with 40), so from the error at n."""
    monitors = tuple(float(m) for m in monitors)
    if not monitors:
        return ()
    w_err, M_err = static_truncation(beam, n_modes, monitors)
    out = []
    for k, x in enumerate(monitors):
        bad = [(name, err, rate) for name, err, rate in (("deflection", w_err[k], 3), ("moment", M_err[k], 1))
               if abs(err) > TRUNCATION_TOL]
        if not bad:
            continue
        enough = _count(max(n_modes * (abs(err) / TRUNCATION_TOL) ** (1.0 / rate) for _, err, rate in bad))
        text = " and ".join(f"the static {name} {abs(err):.1%} {'low' if err < 0 else 'high'}" for name, err, _ in bad)
        which = " and ".join(f"D_{name[0]}" for name, _, _ in bad)
        out.append(f"{n_modes} modes rebuild, under an axle load on the monitor at x = {x:g} m, {text}: {which} there "
                   f"is off by up to about as much; about {enough} modes bring it within {TRUNCATION_TOL:.0%}")
    return tuple(out)


def static_truncation(beam, n_modes, monitors):
    """Relative errors (modal - exact) / exact of the static deflection and moment at each
    monitor under a unit load on it, the modal ones from ``n_modes`` modes."""
    modes = modal_basis(beam, n_modes)
    x = np.asarray(monitors)
    phi, phi2 = modes.shapes(x, (0, 2))
    span, _ = beam.locate(x)
    EI = np.asarray(beam.EI)[span]
    w_modal = -(phi * phi / modes.stiffness[:, None]).sum(axis=0)
    M_modal = -EI * (phi2 * phi / modes.stiffness[:, None]).sum(axis=0)
    w_exact, M_exact = (np.diag(a) for a in influence_lines(beam, x, x))
    with np.errstate(divide="ignore", invalid="ignore"):
        return (np.where(w_exact != 0, w_modal / w_exact - 1.0, 0.0), np.where(M_exact != 0, M_modal / M_exact - 1.0, 0.0))
