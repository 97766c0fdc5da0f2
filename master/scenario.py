"""One scenario object for both solvers: the bridge, the vehicles, the roughness, the solver.

``paper_scenario`` builds the paper's numerical example (section 3) from its dimensionless
parameters; physical values are ours (a 25 m span), D_d and D_m do not depend on them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from vbi_kernels.bridge.beam import Beam, natural_frequencies
from vbi_kernels.bridge.modal import ModalBridge
from vbi_kernels.common.errors import ParameterError, check_nonnegative, check_positive, check_whole
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import Harmonic, Smooth
from vbi_kernels.common.steppers import make_stepper
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear import LinearFleet
from vbi_kernels.vehicle.model import GRAVITY, Vehicle
from vbi_kernels.vehicle.phases import CONTACT_MODELS

from .impact import ImpactSettings
from .monolithic import CoupledSystem

__all__ = ["Scenario", "paper_scenario", "PRESETS", "RECONTACT", "CONTACT_MODELS", "preset", "MAX_STEPS",
           "MAX_MODES", "steps_for_macro_step", "fundamental_frequency", "speed_from_alpha"]

RECONTACT = ("ignore", "no-impact", "impact", "plastic")
PRESETS = ("paper-smooth", "paper-rough")

# Physical defaults of the paper presets (the paper gives only ratios).
PAPER_SPAN = 25.0        # m
PAPER_EI = 5.0e10        # N m^2
PAPER_RHOA = 1.0e4       # kg/m

# Upper bounds that turn a run of years (or an endless loop) into a clear error.
MAX_STEPS = 10_000_000   # time steps of one run, crossing and free vibration each
MAX_MODES = 10_000       # bridge modes kept


def steps_for_macro_step(crossing_time: float, macro_step: float, field: str = "macro_step") -> int:
    """Time steps over a crossing of ``crossing_time`` (s) with steps of about ``macro_step``
    (s, > 0): ceil(crossing_time / macro_step), at least 1; ParameterError(field) beyond MAX_STEPS."""
    macro_step = check_positive(field, macro_step)
    n = crossing_time / macro_step
    if not n <= MAX_STEPS:    # also inf and nan
        raise ParameterError(field, macro_step, f"gives {n:.3g} steps over the {crossing_time:.6g} s crossing; "
                             f"at most {MAX_STEPS}")
    return max(1, math.ceil(n - 1e-9))


def fundamental_frequency(beam) -> float:
    """omega_1 (rad/s) of ``beam``: pi^2 sqrt(EI / (rhoA l^4)) for one pinned span (the
    paper's closed form), else the dynamic stiffness method's first root.  ParameterError
    ('spans') where it leaves the floating-point range."""
    if beam.n_spans == 1 and beam.left == beam.right == "pinned":
        span, EI, rhoA = beam.spans[0], beam.EI[0], beam.rhoA[0]
        try:
            omega = math.pi**2 * math.sqrt(EI / (rhoA * span**4))
        except (ArithmeticError, ValueError):
            omega = math.inf
        if not (math.isfinite(omega) and omega > 0):
            raise ParameterError("spans", span, f"with EI = {EI:g} and rhoA = {rhoA:g} the natural "
                                 "frequency is beyond floating-point range")
        return omega
    return float(natural_frequencies(beam, 1)[0])


def speed_from_alpha(alpha: float, beam) -> float:
    """The speed v (m/s) of the speed parameter alpha = pi v / (omega_1 L_ref): omega_1 the
    bridge's fundamental frequency, L_ref the span for one span and the longest span for
    several (the span whose first mode governs).  The one definition of alpha, for presets,
    scenario files, sweeps and figures (docs/readings.md, Definitions)."""
    v = alpha * fundamental_frequency(beam) * max(beam.spans) / math.pi
    if not math.isfinite(v):
        raise ParameterError("alpha", alpha, f"gives a speed v0 = {v!r} m/s: must be finite")
    return v


@dataclass(frozen=True)
class Scenario:
    """A crossing to simulate.

    beam : Beam; vehicles : tuple of Vehicle (the paper's 2-DOF model) or LinearVehicle
        (bodies on several axles; vbi_kernels.vehicle.linear); speed : SpeedLaw (of the
        group's front);
    roughness : callable r, r', r'' = roughness(x); n_modes : modes kept;
    damping : modal damping ratio (-); g : gravity (m/s^2);
    integrator : 'wilson' | 'newmark'; theta : Wilson's theta;
    steps : time steps over the crossing (first entry to last exit);
    recontact : 'ignore' | 'no-impact' | 'impact' | 'plastic', for all vehicles or a tuple
        with one per vehicle;
    impact : ImpactSettings; free_time : free vibration after the last exit (s);
    monitors : positions of deflection/moment output (m), default the mid-span of every span;
    contact : 'rigid' (the paper: the wheel follows the deck) or 'compliant' (a unilateral
        tyre between wheel and deck, ``tyre``; separation and re-contact then happen by
        themselves and ``recontact`` does not apply).
    """

    beam: Beam
    vehicles: tuple
    speed: SpeedLaw
    roughness: object = field(default_factory=Smooth)
    n_modes: int = 8
    damping: float = 0.0
    g: float = GRAVITY
    integrator: str = "wilson"
    theta: float = 1.4
    steps: int = 200
    recontact: str = "impact"
    impact: ImpactSettings = field(default_factory=ImpactSettings)
    free_time: float = 0.0
    monitors: tuple = None
    contact: str = "rigid"
    tyre: object = None
    name: str = "custom"
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        vehicles = tuple(self.vehicles)
        if not vehicles:
            raise ParameterError("vehicles", [], "at least one vehicle is needed")
        object.__setattr__(self, "vehicles", vehicles)
        check_whole("n_modes", self.n_modes, high=MAX_MODES)
        check_whole("steps", self.steps, high=MAX_STEPS)
        check_nonnegative("damping", self.damping)
        check_positive("g", self.g)
        check_nonnegative("free_time", self.free_time)
        make_stepper(self.integrator, self.theta)
        treatments = (self.recontact,) if isinstance(self.recontact, str) else tuple(self.recontact)
        if len(treatments) not in (1, len(vehicles)):
            raise ParameterError("recontact", self.recontact, f"give one treatment or one per vehicle ({len(vehicles)})")
        for value in treatments:
            if value not in RECONTACT:
                raise ParameterError("recontact", value, f"must be one of {', '.join(RECONTACT)}")
        if self.contact not in CONTACT_MODELS:
            raise ParameterError("contact", self.contact, f"must be one of {', '.join(CONTACT_MODELS)}")
        if self.contact == "compliant" and self.tyre is None:
            raise ParameterError("tyre", None, "compliant contact needs a tyre (vbi_kernels.vehicle.tyre.Tyre)")
        if hasattr(self.roughness, "check_covers"):   # a measured profile must span the bridge
            self.roughness.check_covers(self.beam.length)
        if self.monitors is None:
            object.__setattr__(self, "monitors", tuple(self.beam.midspans))
        # the group must get across: raises if it stops on the bridge
        for offset in self.linear_fleet().offset:
            self.speed.time_at(self.beam.length, offset)
        crossing = self.crossing_time
        if not (math.isfinite(crossing) and crossing > 0.0):
            raise ParameterError("speed", self.speed.v0, f"the crossing takes {crossing!r} s: must be finite and > 0")
        free_steps = self.free_time * self.steps / crossing
        if not free_steps <= MAX_STEPS:
            raise ParameterError("free_time", self.free_time, f"is {free_steps:.3g} time steps of "
                                 f"{crossing / self.steps:.3g} s; at most {MAX_STEPS}")

    def treatment(self, s: int) -> str:
        """Re-contact treatment of vehicle ``s``."""
        return self.recontact if isinstance(self.recontact, str) else self.recontact[s]

    def with_(self, **changes) -> "Scenario":
        return replace(self, **changes)

    def bridge(self) -> ModalBridge:
        modes = modal_basis(self.beam, self.n_modes)
        return ModalBridge(modes, make_stepper(self.integrator, self.theta), self.roughness,
                           self.damping, self.monitors)

    @property
    def two_dof(self) -> bool:
        """Whether every vehicle is the paper's 2-DOF model (an SSP then uses VbiVehicle)."""
        return all(isinstance(v, Vehicle) for v in self.vehicles)

    def linear_fleet(self) -> LinearFleet:
        """Every vehicle as a LinearVehicle, the axles numbered through the fleet (built
        once per Scenario: its checks and crossing_time read it too)."""
        fleet = self.__dict__.get("_linear_fleet")
        if fleet is None:
            fleet = LinearFleet(self.vehicles)      # checks each is a Vehicle or a LinearVehicle
            object.__setattr__(self, "_linear_fleet", fleet)
        return fleet

    def system(self):
        """The discrete coupled equations of this scenario (master.monolithic.CoupledSystem)."""
        return CoupledSystem(self.bridge(), self.linear_fleet(), self.speed, self.g,
                             self.tyre if self.contact == "compliant" else None)

    @property
    def crossing_time(self) -> float:
        """From the first axle's entry to the last axle's exit (s)."""
        offsets = self.linear_fleet().offset
        enter = min(self.speed.time_at(0.0, float(o)) for o in offsets)
        leave = max(self.speed.time_at(self.beam.length, float(o)) for o in offsets)
        return float(leave - enter)


#: how the paper's eq. (74) example is read (docs/readings.md, Roughness), said with every result
ROUGHNESS_READING = ("r(x) = (d/2)(1 - cos 2 pi x / l_bar) with r_l = l / l_bar (r_l waves on the span) and "
                     "d = -r_d (m1 + m2) g l^3 / (48 EI): the depth r_d times the static mid-span deflection "
                     "under the vehicle's weight, troughs downward")


def paper_scenario(alpha: float = 0.5, *, rough: bool = False, kappa: float = 0.5, kappa0: float = 0.25,
                   Omega: float = 3.0, zeta_v: float = 0.125, r_d: float = 0.05, r_l: float = 10.0,
                   span: float = PAPER_SPAN, EI: float = PAPER_EI, rhoA: float = PAPER_RHOA,
                   g: float = GRAVITY, **solver) -> Scenario:
    """The paper's example: one simply supported span, one vehicle entering at x = 0.

    alpha = v pi / (omega_b1 l); kappa = (m1+m2)/(rho A l); kappa0 = m1/m2;
    Omega = omega_b1/omega_v; zeta_v = c/(2 m2 omega_v).  ``rough`` adds eq. (74) roughness
    with r_d, r_l under the reading of docs/readings.md, Roughness (ten waves a span, depth
    r_d x the static mid-span deflection, troughs downward).  Other keywords go to Scenario.
    """
    alpha = check_positive("alpha", alpha)
    kappa = check_positive("kappa", kappa)
    beam = Beam.uniform([check_positive("span", span)], check_positive("EI", EI), check_positive("rhoA", rhoA))
    omega_b1 = math.pi**2 * math.sqrt(EI / (rhoA * span**4))
    mass = kappa * rhoA * span
    vehicle = Vehicle.from_ratios(mass, kappa0, omega_b1 / check_positive("Omega", Omega), zeta_v)
    try:
        roughness = Harmonic.from_paper(r_d, r_l, span, EI, mass * g) if rough else Smooth()
    except ParameterError as exc:   # a product beyond the float range: name the ratio that drove it
        if exc.field not in ("depth", "weight"):
            raise
        raise ParameterError("kappa", kappa, f"gives a roughness {exc.field} = {exc.value!r}: {exc.reason}") from None
    speed = SpeedLaw(speed_from_alpha(alpha, beam))
    meta = dict(alpha=alpha, kappa=kappa, kappa0=kappa0, Omega=Omega, zeta_v=zeta_v, rough=rough,
                r_d=r_d if rough else 0.0, r_l=r_l if rough else 0.0)
    if rough:
        meta["roughness_reading"] = ROUGHNESS_READING
    name = "paper-rough" if rough else "paper-smooth"
    return Scenario(beam, (vehicle,), speed, roughness, g=g, name=name, meta=meta, **solver)


def preset(name: str, **kw) -> Scenario:
    """A named preset: 'paper-smooth' or 'paper-rough'."""
    if name not in PRESETS:
        raise ParameterError("preset", name, f"must be one of {', '.join(PRESETS)}")
    return paper_scenario(rough=(name == "paper-rough"), **kw)
