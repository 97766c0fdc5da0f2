"""The monolithic reference solver: the coupled step solved directly, with events.

The loop's named steps are the ones the co-simulation master takes too: step, detect an
event, locate it inside the step (``events.locate``), switch the vehicle's mode, and on
re-contact treat the impact (``impact.match_impact`` or the plastic closed form).
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .state import CONTACT, FLIGHT, IMPACT, State
from .system import System
from .events import locate
from .impact import ImpactOutcome, match_impact, recontact_criteria
from .results import Recorder, Result
from .sanity import scenario_warnings

__all__ = ["solve", "SolverError", "SOLVERS"]

#: The two ways to solve a scenario: through the FMUs (fmu_system.solve_cosim, the default)
#: or directly (solve with the monolithic CoupledSystem).
SOLVERS = ("cosim", "monolithic")

MAX_EVENTS_PER_STEP = 200
_FINITE = ("q", "qd", "qdd", "y1", "y1d", "y1dd", "y2", "y2d", "y2dd", "u", "ud", "F")


class SolverError(RuntimeError):
    """The solver could not go on; ``partial`` holds the Result up to ``t``."""

    def __init__(self, message, t, partial=None):
        super().__init__(message if message.startswith("at t =") else f"at t = {t:.9g} s: {message}")
        # reads as a sentence after "the solver stopped ": at t = ... s: what happened
        self.t, self.partial = t, partial


def solve(scenario, *, progress=None, system=None) -> Result:
    """Simulate ``scenario`` (a Scenario) and return its Result.

    ``system`` defaults to the scenario's CoupledSystem (the monolithic solver); the
    co-simulation passes its CosimSystem, which steps the FMUs instead.  The scenario's
    sanity warnings (sanity.scenario_warnings) go in ``extra["warnings"]``, also of a
    partial result."""
    start = time.perf_counter()
    system = scenario.system() if system is None else system
    warnings = scenario_warnings(scenario, scheme=getattr(system, "scheme", "implicit"))
    runner = _Runner(system, scenario)
    try:
        runner.run(progress)
    except (FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:  # CouplingError too
        partial = (runner.recorder.result(scenario, runner.n_steps, time.perf_counter() - start)
                   if runner.recorder.rows else None)
        if partial is not None:
            partial.extra["warnings"] = warnings
        raise SolverError(str(exc), runner.state.t, partial) from exc
    result = runner.recorder.result(scenario, runner.n_steps, time.perf_counter() - start)
    result.extra["warnings"] = warnings
    return result


class _Runner:
    def __init__(self, system: System, scenario):
        self.system, self.scenario = system, scenario
        self.t0 = float(system.t_enter.min())
        self.h = scenario.crossing_time / scenario.steps
        self.n_total = scenario.steps + int(np.ceil(scenario.free_time / self.h - 1e-9))
        self.tol = 1e-9 * self.h
        self.state = replace(system.initial_state(), t=self.t0)
        self.recorder = Recorder(system)
        self.n_steps = 0

    def run(self, progress):
        system = self.system
        self.state = system.enter_and_leave(self.state, self.tol)
        self.recorder.add(self.state)
        kinematic = system.kinematic_times()
        t_end = self.t0 + self.scenario.crossing_time + self.scenario.free_time
        for k in range(1, self.n_total + 1):
            t_target = min(self.t0 + k * self.h, t_end)
            for _ in range(MAX_EVENTS_PER_STEP):
                if self.state.t >= t_target - self.tol:
                    break
                later = kinematic[kinematic > self.state.t + self.tol]
                t_next = min(t_target, later[0]) if len(later) else t_target
                self.step_to(t_next)
                self.switch_kinematic()
            else:
                raise RuntimeError(f"more than {MAX_EVENTS_PER_STEP} events in one time step: the step is probably too "
                                   "long for the motion (take more steps)")
            if progress is not None:
                progress(k, self.n_total)

    # -- named steps ------------------------------------------------------------------
    def switch_kinematic(self):
        """Vehicles entering or leaving at this instant; the switched state is recorded too,
        so a history holds both sides of every switch at the same time."""
        switched = self.system.enter_and_leave(self.state, self.tol)
        if switched is not self.state:
            self.accept(switched)

    def step_to(self, t_next):
        """Step to t_next, or to the first event before it, and handle that event."""
        # an axle put on the deck in tension (entering, or re-attached, where the deck
        # curves away faster than gravity allows) leaves it at once
        for s in np.flatnonzero((self.state.mode == CONTACT) & (self.state.F < 0.0)):
            if self.treatment(s) != "ignore":
                self.separate(s)
        system, state = self.system, self.state
        h = t_next - state.t
        trial = system.advance(state, h)
        self.n_steps += 1
        events = self.detect(state, trial)
        if not events:
            self.accept(trial)
            return
        found = []
        for s, kind in events:
            value = (lambda hh, s=s: system.advance(state, hh).F[s]) if kind == "separation" else \
                    (lambda hh, s=s: system.advance(state, hh).gap[s])
            found.append((locate(value, h, xtol=self.tol), s, kind))
        h_event, s, kind = min(found)
        at_event = system.advance(state, h_event)
        self.accept(at_event)
        if kind == "separation":
            self.separate(s)
        else:
            self.recontact_vehicle(s)

    def detect(self, state: State, trial: State):
        """Axles whose contact force turns tensile or whose gap closes within the step."""
        events = []
        for s in np.flatnonzero(state.mode == CONTACT):
            if trial.F[s] < 0.0 <= state.F[s] and self.treatment(s) != "ignore":
                events.append((s, "separation"))
        for s in np.flatnonzero(state.mode == FLIGHT):
            if trial.gap[s] < 0.0:
                events.append((s, "recontact"))
        return events

    def treatment(self, s) -> str:
        """The re-contact treatment of axle s: its vehicle's."""
        return self.scenario.treatment(int(self.system.vehicle_of[s]))

    def accept(self, state):
        bad = [name for name in _FINITE if not np.isfinite(getattr(state, name)).all()]
        if bad or not np.isfinite(state.t):
            raise FloatingPointError(f"the state is no longer finite ({', '.join(bad) or 't'}): inputs too "
                                     "large or too small for floating point?")
        self.state = state
        self.recorder.add(state)

    def separate(self, s):
        """Switch axle s to free flight at p_c = 0 (eqs. 51-53).  Its vehicle's bodies'
        accelerations do not jump (the springs' forces are continuous); the recorded
        ``accel_jump_y2`` is the largest of theirs, as a check."""
        system, before = self.system, self.state
        if before.F[s] < 0.0:   # put on in tension, or tensile just after the step began:
            self.recorder.drop_last(before.t)   # that instant's tension never acts
        after = system.instant(before.with_axle(s, mode=FLIGHT))
        x = float(system.positions(before.t)[s])
        body = system.bodies_of[s]
        jump = after.y2dd[body] - before.y2dd[body]
        self.recorder.separation_started(
            s, before.t, x, pc_at_start=float(before.F[s]),
            accel_jump_y1=float(after.y1dd[s] - before.y1dd[s]),
            accel_jump_y2=float(jump[np.argmax(np.abs(jump))]) if len(jump) else 0.0)
        self.accept(after)

    def recontact_vehicle(self, s):
        """The gap closed at t2: re-attach as the treatment says."""
        system, before = self.system, self.state
        t2, x2 = before.t, float(system.positions(before.t)[s])
        self.recorder.separation_ended(s, t2, x2)
        approach = float(before.ud[s] - before.y1d[s])
        record = dict(vehicle=int(system.vehicle_of[s]), axle=int(system.axle_of[s]), t=t2, x=x2,
                      xi=x2 / system.length, approach_velocity=approach, kind=self.treatment(s),
                      criteria_met=bool(recontact_criteria(before.y1[s], before.u[s], self.scenario.impact)))
        if self.treatment(s) == "no-impact":
            self.accept(self.attach(before, s))
            return
        J = system.plastic_impulse(before, s)
        if self.treatment(s) == "plastic":
            after = system.plastic(before, s)
            record.update(impulse=J, dt=0.0, p_im=None, p_c_after=float(after.F[s]),
                          energy_loss=system.kinetic_energy(before) - system.kinetic_energy(after))
        else:
            solution, states = self.match(before, s, J, approach)
            for st in states:
                self.accept(st)
            after = self.attach(self.state, s)
            p = solution.pulse
            record.update(impulse=p.impulse, dt=p.dt, p_im=p.p_im, p_c0=p.p_c0, p_c_after=float(after.F[s]),
                          plastic_impulse=J, success=solution.success,
                          message=solution.message, violation=solution.violation,
                          constraints=solution.constraints, evaluations=solution.nfev)
        x, v_before = system.velocity_profile(before)
        record["velocity"] = dict(x=x, before=v_before, after=system.velocity_profile(after)[1])
        self.recorder.impacts.append(record)
        self.accept(after)

    def attach(self, state, s):
        return self.system.instant(state.with_axle(s, mode=CONTACT, pulse=None))

    def match(self, at_t2, s, plastic_impulse, approach):
        """Impact matching at t2 by SLSQP, each trial an impact phase from the checkpoint."""
        system, settings = self.system, self.scenario.impact
        trials = {}

        def run(pulse):
            states = [at_t2.with_axle(s, mode=IMPACT, pulse=pulse, F=pulse(pulse.t2))]
            for t in pulse.substep_times(settings.substeps)[1:]:
                states.append(system.advance(states[-1], t - states[-1].t))
            end = states[-1]
            attached = self.attach(end, s)
            trials[pulse] = states[1:]
            return ImpactOutcome(end.y1[s], end.y1d[s], end.u[s], end.ud[s], attached.F[s])

        solution = match_impact(run, t2=at_t2.t, h=self.h, weight=float(system.weight[s]),
                                impulse_guess=plastic_impulse, approach_velocity=approach,
                                settings=settings)
        if solution.pulse not in trials:
            run(solution.pulse)
        return solution, trials[solution.pulse]
