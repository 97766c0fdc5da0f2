"""Impact on re-establishment of contact (paper section 2.4): one routine for both solvers.

At re-contact (t2) an assumed force pulse P_im(t) = p_im p(t) acts up on the wheel and down
on the deck for a short Delta t (eqs. 58-62, shape eq. 65/75).  ``match_impact`` finds
p_im, Delta t and the end force p_c0 with scipy's SLSQP so that at t2 + Delta t the wheel
and the deck are compatible in displacement (eqs. 67-70) and velocity (eqs. 71-72) and the
contact force is continuous (eq. 73), minimising the velocity mismatch (eq. 66).  The
caller supplies ``run(p_im, dt, p_c0)``: it restores the system at t2, runs the impact
phase and returns an ImpactOutcome; the monolithic solver steps its equations directly,
the co-simulation master steps the FMUs after a rollback.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from vbi_kernels.common.errors import ParameterError, check_positive, check_whole

from .state import CONTACT

__all__ = ["plastic_impulses", "plastic_on_deck", "Pulse", "ImpactSettings", "ImpactOutcome", "ImpactSolution", "compatibility", "match_impact"]

PULSE_SHAPES = ("linear", "sine")
# the constraints of compatibility(), one slot each for SLSQP
_CONSTRAINT_SLOTS = (("eq67",), ("eq68", "eq69"), ("eq70",), ("eq71",), ("eq72",), ("eq73",))


@dataclass(frozen=True)
class Pulse:
    """Impact force on [t2, t2 + dt] (N): 0 at t2, p_im at t2 + beta dt, p_c0 at t2 + dt.

    shape 'linear' is eq. (75) (for beta = 0.5); 'sine' uses quarter-sine rise and fall.
    After t2 + dt the value stays p_c0 (the contact force that follows).
    """

    t2: float
    dt: float
    p_im: float
    p_c0: float
    beta: float = 0.5
    shape: str = "linear"

    def __call__(self, t):
        s = np.clip((np.asarray(t, dtype=float) - self.t2) / self.dt, 0.0, 1.0)
        rise, fall = s / self.beta, (s - self.beta) / (1.0 - self.beta)
        if self.shape == "linear":
            up, down = self.p_im * rise, self.p_im + (self.p_c0 - self.p_im) * fall
        else:
            up = self.p_im * np.sin(0.5 * np.pi * rise)
            down = self.p_c0 + (self.p_im - self.p_c0) * np.cos(0.5 * np.pi * fall)
        value = np.where(s <= self.beta, up, down)
        return float(value) if value.ndim == 0 else value

    @property
    def impulse(self) -> float:
        """Integral of P_im over the pulse (N s)."""
        a, b = self.beta * self.dt, (1.0 - self.beta) * self.dt
        if self.shape == "linear":
            return 0.5 * a * self.p_im + 0.5 * b * (self.p_im + self.p_c0)
        return a * self.p_im * 2 / np.pi + b * (self.p_c0 + (self.p_im - self.p_c0) * 2 / np.pi)

    def substep_times(self, per_piece: int) -> np.ndarray:
        """Times from t2 to t2 + dt with ``per_piece`` equal sub-steps on each side of the peak."""
        peak = self.t2 + self.beta * self.dt
        return np.concatenate([np.linspace(self.t2, peak, per_piece + 1),
                               np.linspace(peak, self.t2 + self.dt, per_piece + 1)[1:]])


@dataclass(frozen=True)
class ImpactSettings:
    """Parameters of the impact matching; defaults are the paper's (section 3).

    eps1, eps2, eps3, eps5, eps6 : relative tolerances (-) of eqs. 67-69, 72, 73.
    eps4 : absolute displacement tolerance of eq. 70 (m).
    zeta1..zeta4 : tolerances of the re-contact criteria, eqs. 54-57 (zeta4 in m), reported.
    beta : peak position in the pulse (-, 0 < beta < 1); shape : 'linear' (eq. 75) or 'sine'.
    dt_max, dt_min : bounds on Delta t as fractions of the time step (-).
    substeps : sub-steps on each side of the peak.
    maxiter : SLSQP iterations.
    """

    eps1: float = 0.05
    eps2: float = 0.05
    eps3: float = 0.05
    eps4: float = 1e-5
    eps5: float = 0.05
    eps6: float = 0.05
    zeta1: float = 0.05
    zeta2: float = 0.05
    zeta3: float = 0.05
    zeta4: float = 1e-5
    beta: float = 0.5
    shape: str = "linear"
    dt_max: float = 1.0
    dt_min: float = 1e-4
    substeps: int = 8
    maxiter: int = 100

    def __post_init__(self):
        for name in ("eps1", "eps2", "eps3", "eps4", "eps5", "eps6", "zeta1", "zeta2", "zeta3", "zeta4",
                     "dt_max", "dt_min"):
            check_positive(f"impact.{name}", getattr(self, name))
        if not 0.0 < check_positive("impact.beta", self.beta) < 1.0:
            raise ParameterError("impact.beta", self.beta, "must lie strictly between 0 and 1")
        if self.shape not in PULSE_SHAPES:
            raise ParameterError("impact.shape", self.shape, f"must be one of {', '.join(PULSE_SHAPES)}")
        if self.dt_min >= self.dt_max:
            raise ParameterError("impact.dt_min", self.dt_min, f"must be below impact.dt_max = {self.dt_max}")
        for name, high in (("substeps", 10_000), ("maxiter", 100_000)):
            check_whole(f"impact.{name}", getattr(self, name), 1, high)


@dataclass(frozen=True)
class ImpactOutcome:
    """Wheel and deck at the end of a trial impact phase (m, m/s), and the contact force (N)
    that the re-established contact then carries."""

    y1: float
    y1d: float
    u: float
    ud: float
    p_c: float


@dataclass(frozen=True)
class ImpactSolution:
    """Result of the matching: the pulse, its outcome, the constraint values (>= 0 when met)."""

    pulse: Pulse
    outcome: ImpactOutcome
    constraints: dict
    success: bool
    message: str
    nfev: int

    @property
    def violation(self) -> float:
        return max(0.0, -min(self.constraints.values()))


def compatibility(o: ImpactOutcome, p_c0: float, s: ImpactSettings, v_ref: float, f_ref: float) -> dict:
    """Constraints (67)-(73) at the end of the impact, each as a value >= 0 when satisfied.

    Displacement (a = y1, b = u): same signs -> eq. 67 and 68 or 69 (the wheel at or just
    below the deck); a < 0 < b -> eq. 70; a > 0 > b (wheel above the deck, opposite
    signs) is not compatible.  ``v_ref`` (m/s) and ``f_ref`` (N) scale the velocity and
    force constraints.
    """
    a, b = o.y1, o.u
    c = {}
    if a * b > 0:
        c["eq67"] = s.eps1 - abs(a - b) / min(abs(a), abs(b))
        ratio = a / b if a > 0 else abs(b) / abs(a)
        eps = s.eps2 if a > 0 else s.eps3
        c["eq68" if a > 0 else "eq69"] = min(ratio - (1.0 - eps), 1.0 - ratio)
    elif a <= 0 <= b:
        c["eq70"] = (s.eps4 - max(b, abs(a))) / s.eps4
    else:
        c["eq70"] = -(a - b) / s.eps4
    c["eq71"] = o.y1d * o.ud / v_ref**2
    c["eq72"] = (s.eps5 * max(abs(o.y1d), abs(o.ud)) - abs(o.y1d - o.ud)) / v_ref
    c["eq73"] = (s.eps6 * abs(p_c0) - abs(p_c0 - o.p_c)) / f_ref
    return c


def match_impact(run, *, t2: float, h: float, weight: float, impulse_guess: float,
                 approach_velocity: float, settings: ImpactSettings) -> ImpactSolution:
    """SLSQP over (p_im, Delta t, p_c0) for the pulse that makes contact compatible.

    run : callable(Pulse) -> ImpactOutcome
        Restores the system at t2, runs the impact phase and reports.
    h : float  time step (s); Delta t is bounded by settings.dt_min*h .. settings.dt_max*h.
    weight : float  static axle load (N), the force scale.
    impulse_guess : float  e.g. the plastic impulse (N s), for the starting point.
    approach_velocity : float  |u' - y1'| at t2 (m/s), the velocity scale.
    """
    s = settings
    v_ref = max(abs(approach_velocity), 1e-9)
    cache = {}

    def pulse_of(z):
        return Pulse(t2, z[1] * h, z[0] * weight, z[2] * weight, s.beta, s.shape)

    def evaluate(z):
        key = tuple(np.round(z, 15))
        if key not in cache:
            pulse = pulse_of(z)
            outcome = run(pulse)
            cache[key] = (pulse, outcome, compatibility(outcome, pulse.p_c0, s, v_ref, weight))
        return cache[key]

    def objective(z):
        _, o, _ = evaluate(z)
        return ((o.y1d - o.ud) / v_ref) ** 2

    def constraints(z):
        # SLSQP needs the same number of constraints at every z, but eqs. 67-70 give two or
        # one by the signs of y1 and u: a slot whose equation does not apply here is met (1)
        c = evaluate(z)[2]
        return np.array([next((c[k] for k in slot if k in c), 1.0) for slot in _CONSTRAINT_SLOTS])

    dt0 = math.sqrt(s.dt_min * s.dt_max) * h
    pc0 = 1.0
    unit = Pulse(t2, dt0, 1.0, 0.0, s.beta, s.shape).impulse  # impulse per unit p_im
    rest = Pulse(t2, dt0, 0.0, weight * pc0, s.beta, s.shape).impulse
    p_im0 = max((impulse_guess + weight * dt0 - rest) / unit, 0.0) / weight
    z0 = np.array([p_im0, dt0 / h, pc0])
    bounds = [(0.0, None), (s.dt_min, s.dt_max), (0.0, None)]
    res = minimize(objective, z0, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "ineq", "fun": constraints}],
                   options={"maxiter": s.maxiter, "ftol": 1e-14})
    pulse, outcome, cons = evaluate(res.x)
    ok = bool(res.success) and min(cons.values()) >= -1e-6
    return ImpactSolution(pulse, outcome, cons, ok, str(res.message), len(cache))


def recontact_criteria(y1: float, u: float, s: ImpactSettings, slack: float = 1e-9) -> bool:
    """Eqs. (54)-(57): is the wheel back on the deck within the zeta tolerances?

    ``slack`` allows for the rounding of a located root (y1 = u to ~1e-12 m)."""
    if y1 * u > 0:
        ratio = y1 / u if y1 > 0 else abs(u) / abs(y1)
        eps = s.zeta2 if y1 > 0 else s.zeta3
        return abs(y1 - u) / min(abs(y1), abs(u)) <= s.zeta1 and 1 - eps <= ratio <= 1 + slack
    if y1 <= 0 <= u:
        return max(u, abs(y1)) <= s.zeta4
    return abs(y1 - u) <= s.zeta4


def plastic_on_deck(s: int, mode, road, deck_mobility, own, approach: float):
    """The impulses of a perfectly plastic impact of axle ``s`` (docs/vehicles-impact.md), for
    both systems: (impulses J, axle indices, the first ``n_deck`` of them on the deck).

    The striking axle and those in rigid contact (``mode``) meet the deck, whose mobility
    between their points ``deck_mobility(indices)`` gives (1/kg); the axles on the flat road
    (``road``, bool per axle) are held by it, a rigid road of no mobility.  ``own``: the
    fleet's own mobility over all axles (``linear_impact.fleet_mobility``); ``approach``:
    the deck's minus the axle's velocity (m/s)."""
    deck = np.concatenate([[s], np.flatnonzero(np.asarray(mode) == CONTACT)]).astype(int)
    axles = np.concatenate([deck, np.flatnonzero(road)]).astype(int)
    mobility = np.zeros((len(axles), len(axles)))
    mobility[:len(deck), :len(deck)] = deck_mobility(deck)
    return plastic_impulses(mobility, np.asarray(own)[np.ix_(axles, axles)], approach), axles, len(deck)


def plastic_impulses(mobility, own, approach: float) -> np.ndarray:
    """The impulses (N s, up on each axle, down on the deck) of a perfectly plastic impact of
    the first of the axles: its approach velocity (deck minus axle, m/s) is closed while
    the others, in contact, stay on the deck (docs/readings.md, Impact).

    mobility : (n, n) impulse mobility of the bare deck between the axle points (1/kg),
        the bridge FMU's ``mobility_i_l``; own : (n, n) the vehicles' own, E^T M^-1 E within
        each vehicle and 0 between vehicles (1/kg), or (n,) the wheel masses M1 (kg) of
        2-DOF vehicles, whose own mobility is diag(1/M1).
    """
    own = np.asarray(own, dtype=float)
    target = np.zeros(len(own))
    target[0] = approach
    return np.linalg.solve((np.diag(1.0 / own) if own.ndim == 1 else own) + mobility, target)
