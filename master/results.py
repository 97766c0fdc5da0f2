"""The result of a crossing: histories, magnification factors, separations and impacts."""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field

import numpy as np


from .state import AHEAD, GONE, TYRE

__all__ = ["Result", "Recorder", "magnification", "describe", "jsonable", "atomic_write"]


@dataclass
class Result:
    """One simulated crossing.  Histories have time on the last axis.

    t : (K,) s.  w, M : (n_mon, K) deflection (m, upward) and sagging moment (N m) at
    ``monitors`` (m).  pc, y1, x : (N, K) contact force (N), motion (m) and position (m) of
    each axle (every vehicle's axles in turn, ``axles``; a 2-DOF vehicle's one is its
    wheel); mode : (N, K) int (see master.state.Mode).  y2 : (B, K) the body DOFs (m or
    rad, ``bodies``; a 2-DOF vehicle's one is its body's y2).
    q, qd : (n, K) modal co-ordinates (m) and their rates (m/s) of the accepted states,
    w(x, t) = sum_j Phi_j(x) q_j(t) with the shapes of vbi_kernels.bridge.modes (dimensionless,
    each of modal mass half the bridge mass: sin(j pi x / l) on one simple span).
    y1d, y2d : axle and body velocities (m/s, rad/s); y1dd, y2dd : their
    accelerations (m/s^2), all upward, as the accepted states carry them (so an outside
    check can rebuild the deck surface, eqs. 2-4, and the contact force, eq. 1).
    Dd, Dm : max over the monitors of Dd_points, Dm_points (-): the largest downward
    deflection / sagging moment during the crossing over its static maximum for the same
    loads.  min_contact_force_ratio : min over the crossing of p_c / W, W the axle's static
    load ((M1+M2) g for the 2-DOF vehicle).
    separations, impacts : lists of dicts (see ``summary``), each naming its ``vehicle`` and
    ``axle`` (indices from 0).  axles : a dict per axle (vehicle, axle, offset behind the
    group's front (m), static_load (N)); bodies : a dict per body DOF (vehicle, dof: its label).
    """

    t: np.ndarray
    w: np.ndarray
    M: np.ndarray
    pc: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    x: np.ndarray
    mode: np.ndarray
    monitors: np.ndarray
    crossing_time: float
    length: float
    Dd: float
    Dm: float
    Dd_points: np.ndarray
    Dm_points: np.ndarray
    static_w: np.ndarray
    static_M: np.ndarray
    min_contact_force_ratio: float
    separations: list
    impacts: list
    n_steps: int
    wall_s: float = 0.0
    scenario: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    q: np.ndarray = None
    qd: np.ndarray = None
    y1d: np.ndarray = None
    y2d: np.ndarray = None
    y1dd: np.ndarray = None
    y2dd: np.ndarray = None
    axles: list = field(default_factory=list)
    bodies: list = field(default_factory=list)

    def summary(self) -> dict:
        """The JSON object of ``vbi-cosim run --json``."""
        out = {
            "scenario": self.scenario,
            "Dd": self.Dd, "Dm": self.Dm,
            "Dd_points": self.Dd_points.tolist(), "Dm_points": self.Dm_points.tolist(),
            "monitors": self.monitors.tolist(),
            "static_deflection": self.static_w.tolist(), "static_moment": self.static_M.tolist(),
            "min_contact_force_ratio": self.min_contact_force_ratio,
            "separations": self.separations,
            "impacts": [{k: v for k, v in imp.items() if k != "velocity"} for imp in self.impacts],
            "axles": self.axles, "bodies": self.bodies,
            "n_steps": self.n_steps,
            "crossing_time": self.crossing_time,
            "wall_s": self.wall_s,
        }
        out.update(self.extra)
        return jsonable(out)

    def write_csv(self, path):
        """Histories as CSV: t, w_i, M_i per monitor, then pc_s, y1_s per axle s, y2_b per
        body DOF b, x_s, mode_s per axle (``axles`` and ``bodies`` say whose)."""
        header = ["t"] + [f"w_{i}" for i in range(len(self.monitors))] + [f"M_{i}" for i in range(len(self.monitors))]
        cols = [self.t[None, :], self.w, self.M]
        for name in ("pc", "y1", "y2", "x", "mode"):
            arr = getattr(self, name)
            header += [f"{name}_{s}" for s in range(arr.shape[0])]
            cols.append(arr)
        table = np.vstack(cols).T
        lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in table]
        atomic_write(path, "\n".join(lines) + "\n")


def jsonable(obj):
    """``obj`` with numpy arrays and scalars as lists and Python numbers (non-finite floats as
    None), ready for json.dumps."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def atomic_write(path, data):
    """Write ``data`` (str or bytes) to ``path`` through a temporary file, flushed to disk,
    and os.replace: a reader, or a run killed half-way, never sees half a file."""
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def magnification(static_w, static_M, t, w, M, crossing_time):
    """D_d, D_m per monitor: dynamic maximum over the crossing / static maximum.

    ``static_w`` (downward, m) and ``static_M`` (N m) are the static maxima under the same
    axle loads: the system's ``static_accumulator`` over every recorded step, which include the
    instants an axle stands on a monitor point, so a single load on a simple span gives
    exactly (m1+m2) g l^3/48EI and (m1+m2) g l/4.
    """
    crossing = t <= crossing_time * (1 + 1e-12)
    Dd = (-w[:, crossing]).max(axis=1) / static_w
    Dm = M[:, crossing].max(axis=1) / static_M
    return Dd, Dm, static_w, static_M


class Recorder:
    """Collects accepted states; ``result`` turns them into a Result."""

    def __init__(self, system):
        self.system = system
        self.rows = []
        self.separations, self.impacts = [], []
        self._open = {}
        self._last = None                       # the state added last
        self._static = system.static_accumulator()   # the static reference, step by step

    def add(self, state):
        # the static reference over the step from the last state to this one (the system's
        # own: exact influence lines here, the bridge FMU's outputs in co-simulation)
        self._static.add(self._last, state)
        self._last = state
        w, M = self.system.monitor(state)
        self.rows.append((state.t, w, M, state.F.copy(), state.y1.copy(), state.y2.copy(),
                          self.system.positions(state.t), state.mode.copy(),
                          np.array(state.q, dtype=float), np.array(state.qd, dtype=float),
                          state.y1d.copy(), state.y2d.copy(), state.y1dd.copy(), state.y2dd.copy()))

    def drop_last(self, t):
        """Forget the last row if it is at time t."""
        if self.rows and self.rows[-1][0] == t:
            self.rows.pop()

    def separation_started(self, s, t, x, **extra):
        """Axle s leaves the deck at t, x (m)."""
        system = self.system
        self._open[s] = dict(vehicle=int(system.vehicle_of[s]), axle=int(system.axle_of[s]), t_start=t,
                             x_start=x, **extra)

    def separation_ended(self, s, t, x):
        rec = self._open.pop(s, None)
        if rec is not None:
            length = self.system.length
            rec.update(t_end=t, x_end=x, xi_start=rec["x_start"] / length, xi_end=x / length)
            self.separations.append(rec)

    def _tyre_separations(self, t, F, x, mode):
        """With compliant contact the tyre lets go by itself: intervals of zero tyre force."""
        for s in range(F.shape[0]):
            free = (mode[s] == TYRE) & (F[s] <= 0.0)
            edges = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2]):
                self.separation_started(s, float(t[a]), float(x[s, a]))
                if b < len(t):
                    self.separation_ended(s, float(t[b]), float(x[s, b]))

    def result(self, scenario, n_steps, wall_s) -> Result:
        system = self.system
        t, w, M, F, y1, y2, x, mode, q, qd, y1d, y2d, y1dd, y2dd = (np.array(col) for col in zip(*self.rows))
        w, M, F, y1, y2, x, mode, q, qd, y1d, y2d, y1dd, y2dd = (
            arr.T for arr in (w, M, F, y1, y2, x, mode, q, qd, y1d, y2d, y1dd, y2dd))
        self._tyre_separations(t, F, x, mode)
        for s in list(self._open):   # still in the air when leaving: ends at the exit
            self.separation_ended(s, float(system.t_leave[s]), system.length)
        crossing_time = float(system.t_leave.max())
        w_min, M_max = self._static.extremes()
        Dd_p, Dm_p, sw, sM = magnification(-w_min, M_max, t, w, M, crossing_time)
        on = (mode != AHEAD) & (mode != GONE) & (t[None, :] <= crossing_time)
        ratio = np.where(on, F / system.weight[:, None], np.inf)
        return Result(t=t, w=w, M=M, pc=F, y1=y1, y2=y2, x=x, mode=mode,
                      monitors=np.asarray(system.monitors), crossing_time=crossing_time,
                      length=system.length, Dd=float(Dd_p.max()), Dm=float(Dm_p.max()),
                      Dd_points=Dd_p, Dm_points=Dm_p, static_w=sw, static_M=sM,
                      min_contact_force_ratio=float(ratio.min()),
                      separations=sorted(self.separations, key=lambda r: (r["t_start"], r["vehicle"], r["axle"])),
                      impacts=self.impacts, n_steps=n_steps, wall_s=wall_s,
                      scenario=describe(scenario), q=q, qd=qd, y1d=y1d, y2d=y2d, y1dd=y1dd, y2dd=y2dd,
                      axles=[dict(vehicle=int(j), axle=int(i), offset=float(o), static_load=float(W))
                             for j, i, o, W in zip(system.vehicle_of, system.axle_of, system.crossing.offsets,
                                                   system.weight)],
                      bodies=[dict(vehicle=int(j), dof=label) for j, label in system.body_labels])


def describe(scenario) -> dict:
    """JSON-able description of a Scenario."""
    rough = scenario.roughness.describe() if hasattr(scenario.roughness, "describe") else {"kind": "custom"}
    tyre = scenario.tyre if scenario.contact == "compliant" else None
    return jsonable(dict(
        name=scenario.name, spans=scenario.beam.spans, EI=scenario.beam.EI, rhoA=scenario.beam.rhoA,
        ends=[scenario.beam.left, scenario.beam.right], n_modes=scenario.n_modes, damping=scenario.damping,
        monitors=list(scenario.monitors),
        vehicles=[_vehicle(v, scenario.g) for v in scenario.vehicles],
        speed=dict(v0=scenario.speed.v0, a=scenario.speed.a, x0=scenario.speed.x0), roughness=rough,
        contact=scenario.contact,
        tyre=None if tyre is None else dict(law=tyre.law, stiffness=tyre.stiffness, damping=tyre.damping,
                                            exponent=tyre.exponent),
        integrator=scenario.integrator, theta=scenario.theta, steps=scenario.steps, h=scenario.crossing_time /
        scenario.steps, recontact=scenario.recontact, impact=asdict(scenario.impact), free_time=scenario.free_time,
        g=scenario.g, **scenario.meta))


def _vehicle(v, g) -> dict:
    """A vehicle as the JSON describes it: the 2-DOF model by its four values, a
    LinearVehicle by its matrices, axles and static axle loads (N)."""
    if hasattr(v, "M1"):
        return dict(M1=v.M1, M2=v.M2, k=v.k, c=v.c, offset=v.offset)
    return dict(kind="linear", labels=list(v.labels), axle_dofs=list(v.axle_dofs), axle_x=list(v.axle_x),
                offset=v.offset, mass=v.mass, static_loads=v.static_loads(g), M=v.M, C=v.C, K=v.K)
