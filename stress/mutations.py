"""The curated mutations of stress/mutate.py: one-line changes to the physics and the coupling.

Each entry changes ONE line of one file (paths relative to the repository).  ``original`` must occur exactly once in that file: mutate.py
refuses to run (and ``--list`` shows NOT FOUND / NOT UNIQUE) when the code has moved, so an
entry is updated by copying the new text of the line here, never silently skipped.
``tests`` are pytest files or node ids ("file::test" matches every parametrisation of the
test); a listed file that does not exist (yet) is left out with a warning.  Keep them
small: the whole list should run in 30-60 min on 2 cores.

Fields: id (unique, stable), file, original (exact text, one line, unique in the file),
replacement, kind (the audit's category), why (one line: what the change means
physically), tests.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutation:
    id: str
    file: str
    original: str
    replacement: str
    kind: str
    why: str
    tests: tuple


# test groups: edit here when tests move between files
MONO = "tests/test_monolithic.py"
IMPACT = "tests/test_impact_checks.py"
REFS = "tests/test_references.py"
MULTI_AXLE = "tests/test_multi_axle.py"
EXAMPLES = "tests/test_examples.py"
COSIM_MULTI_AXLE = "tests/test_cosim_multi_axle.py"
COSIM = "tests/test_cosim.py"
FMU_B = "tests/test_fmu_bridge.py"
FMU_V = "tests/test_fmu_vehicle.py"
STEPPERS = "tests/test_steppers.py"
EVENTS = "tests/test_events.py"
SWEEP = "tests/test_sweep.py"
SCENARIO_FILE = "tests/test_scenario_file.py"
VEHICLE = "tests/test_vehicle.py"
TYRE = "tests/test_tyre.py"
MODES = "tests/test_beam_modes.py"
STATIC = "tests/test_static.py"
ROUGH = "tests/test_roughness.py"
MODAL = "tests/test_modal_bridge.py"

BRIDGE = "vbi_kernels/bridge/modal.py"
STEPPER = "vbi_kernels/common/steppers.py"
VEH = "vbi_kernels/vehicle/model.py"
TYRE_PY = "vbi_kernels/vehicle/tyre.py"

MUTATIONS = (
    # ---- the ones that once survived the suite (audit) ----------------------------------
    Mutation("results-static-M-x1.02", "vbi_kernels/bridge/static.py",
             "return (il_w.reshape(shape) * P).sum(-1), (il_M.reshape(shape) * P).sum(-1)",
             "return (il_w.reshape(shape) * P).sum(-1), 1.02 * (il_M.reshape(shape) * P).sum(-1)",
             "factor", "the static moment reference of D_m 2 % high: every D_m 2 % low",
             (REFS, MONO, STATIC, FMU_B)),
    Mutation("moving-force-free-vibration-sign", "vbi_kernels/bridge/moving_force.py",
             "shape = np.sin(j * np.pi * tau) - (a / j) * np.sin(j * j * np.pi * tau / a)",
             "shape = np.sin(j * np.pi * tau) + (a / j) * np.sin(j * j * np.pi * tau / a)",
             "sign", "the moving-force curve of Figs. 5-8 with its free vibration added, not subtracted",
             (REFS,)),
    Mutation("sanity-truncation-moment-uses-deflection-rate", "master/sanity.py",
             "M_modal = -EI * (phi2 * phi / modes.stiffness[:, None]).sum(axis=0)",
             "M_modal = -EI * (phi2 * phi / modes.stiffness[:, None])[:n_modes // 2].sum(axis=0)",
             "sampling", "the modal-truncation warning rebuilds the static moment from half the modes "
             "(it warns of a bias that is not there, and names too many modes)", ("tests/test_sanity.py",)),
    Mutation("static-over-steps-ends-only", "vbi_kernels/bridge/static.py",
             "X = np.concatenate([ends, crossings])",
             "X = ends",
             "sampling", "the monolithic solver's static reference over a run taken at step ends only: an "
             "axle standing on a monitor point between two steps is missed", (STATIC, MONO)),
    Mutation("static-peaks-step-ends-only", "vbi_kernels/bridge/static.py",
             "return w[:, 0], M[:, 0], w.min(axis=1), M.max(axis=1)",
             "return w[:, 0], M[:, 0], w[:, 0], M[:, 0]",
             "sampling", "the static reference of D_d, D_m taken at step ends only: an axle standing on a "
             "monitor point between two steps is missed (the bridge FMU's static outputs, the co-simulation)",
             (STATIC, FMU_B)),
    Mutation("bridge-monitor-EI-span1", BRIDGE,
             "EI = np.asarray(self.modes.beam.EI)[self.modes.beam.locate(np.asarray(monitors))[0]]",
             "EI = np.asarray(self.modes.beam.EI)[0 * self.modes.beam.locate(np.asarray(monitors))[0]]",
             "index", "monitor moments EI w'' use span 1's EI on every span (wrong on unequal sections)",
             (REFS, MONO, STATIC, f"{COSIM}::test_three_span_three_vehicles_agree")),
    Mutation("bridge-damping-x1.2", BRIDGE,
             "c = 2.0 * zeta * self.modes.omega * self.modes.mass",
             "c = 2.4 * zeta * self.modes.omega * self.modes.mass",
             "factor", "modal damping coefficient 20 % too high (2.4 zeta omega m instead of 2 zeta omega m)",
             (REFS, MONO, FMU_B)),
    Mutation("impact-eq73-tol-x10", "master/impact.py",
             'c["eq73"] = (s.eps6 * abs(p_c0) - abs(p_c0 - o.p_c)) / f_ref',
             'c["eq73"] = (10 * s.eps6 * abs(p_c0) - abs(p_c0 - o.p_c)) / f_ref',
             "tolerance", "eq. 73 (contact force continuity after the pulse) accepted 10x looser",
             (IMPACT, MONO)),
    Mutation("monolithic-recontact-gap-10um", "master/solver.py",
             "(lambda hh, s=s: system.advance(state, hh).gap[s])",
             "(lambda hh, s=s: system.advance(state, hh).gap[s] - 1e-5)",
             "tolerance", "re-contact located where the wheel is still 10 um above the deck",
             (IMPACT, MONO, f"{COSIM}::test_event_location_through_the_fmus")),
    Mutation("cosim-jacobi-is-gauss-seidel", "master/fmu_system.py",
             'seen = np.vstack([state.u, state.ud, state.udd]) * on if self.scheme == "jacobi" else deck',
             "seen = deck",
             "coupling", "the Jacobi scheme passes this step's deck to the vehicles (Gauss-Seidel)",
             (COSIM,)),

    # ---- steppers (shared by the bridge and the vehicle FMU) ----------------------------
    Mutation("stepper-wilson-gamma-0.6", STEPPER,
             'return cls("wilson", 1.0 / 6.0, 0.5, float(theta))',
             'return cls("wilson", 1.0 / 6.0, 0.6, float(theta))',
             "factor", "Wilson-theta with gamma = 0.6: numerically damped, first order",
             (STEPPERS, VEHICLE, MONO)),
    Mutation("stepper-newmark-beta-0.3", STEPPER,
             'return cls("newmark", 0.25, 0.5, 1.0)',
             'return cls("newmark", 0.3, 0.5, 1.0)',
             "factor", "Newmark beta 0.3 instead of the trapezoidal 1/4 (still 2nd order, not energy-exact)",
             (STEPPERS, MONO, REFS)),
    Mutation("stepper-a1-times-theta", STEPPER,
             "a1 = a + (a_tau - a) / self.theta",
             "a1 = a + (a_tau - a) * self.theta",
             "factor", "Wilson's interpolation back from t + theta h multiplies by theta instead of dividing",
             (STEPPERS, VEHICLE, TYRE)),
    Mutation("stepper-collocation-no-extrapolation", STEPPER,
             "return f0 + self.theta * (f1 - f0)",
             "return f0 + (f1 - f0)",
             "coupling", "interface loads taken at t + h instead of extrapolated to t + theta h (Wilson)",
             (STEPPERS, TYRE, FMU_V, MONO)),
    Mutation("stepper-x-predictor-sign", STEPPER,
             "x_pred = x + tau * v + (0.5 - self.beta) * tau * tau * a",
             "x_pred = x + tau * v + (0.5 + self.beta) * tau * tau * a",
             "sign", "displacement predictor with +beta: the step no longer solves the equation of motion",
             (STEPPERS,)),

    # ---- vehicle ---------------------------------------------------------------------
    Mutation("vehicle-contact-force-body-sign", VEH,
             "return (M1 + M2) * g + M1 * y1dd + M2 * y2dd",
             "return (M1 + M2) * g + M1 * y1dd - M2 * y2dd",
             "sign", "eq. 1 with the body's inertia subtracted: the contact force misses M2 y2''",
             (VEHICLE, FMU_V)),
    Mutation("vehicle-flight-preload-M1-only", VEH,
             "f[..., 0] = np.reshape(-fleet.weight(g), (-1,) + (1,) * (f.ndim - 2)) + P_tau",
             "f[..., 0] = np.reshape(-fleet.M1 * g, (-1,) + (1,) * (f.ndim - 2)) + P_tau",
             "factor", "free flight with only the wheel's weight as preload (gravity on M2 lost)",
             (VEHICLE, FMU_V)),
    Mutation("vehicle-wheel-force-sign", VEH,
             "f[..., 0] = np.reshape(-fleet.weight(g), (-1,) + (1,) * (f.ndim - 2)) + P_tau",
             "f[..., 0] = np.reshape(-fleet.weight(g), (-1,) + (1,) * (f.ndim - 2)) - P_tau",
             "sign", "the impact / tyre force pushes the wheel down instead of up",
             (VEHICLE, TYRE, FMU_V)),
    Mutation("vehicle-contact-spring-on-rate", VEH,
             "return stepper.step(h, fleet.M2, fleet.c, fleet.k, y2, y2d, y2dd, c * ud_tau + k * u_tau)",
             "return stepper.step(h, fleet.M2, fleet.c, fleet.k, y2, y2d, y2dd, c * ud_tau - k * u_tau)",
             "sign", "eq. 34: the suspension spring pulls the body away from the wheel",
             (VEHICLE, TYRE, FMU_V)),

    # ---- tyre ------------------------------------------------------------------------
    Mutation("tyre-damping-sign", TYRE_PY,
             "raw = W + k * e + c * ed",
             "raw = W + k * e - c * ed",
             "sign", "linear tyre law with the damper force reversed (an active tyre)",
             (TYRE, FMU_V)),
    Mutation("tyre-ends-slope-theta", TYRE_PY,
             "G = solve_excess_force(tyre, W, u1 - Yb[:, 0], stepper.beta * h * h * s,",
             "G = solve_excess_force(tyre, W, u1 - Yb[:, 0], stepper.theta * stepper.beta * h * h * s,",
             "coupling", "end-state tyre force solved with a theta too much in the wheel's compliance (Wilson)",
             (TYRE, FMU_V)),
    # (NEWTON_RTOL 1e-13 -> 1e-4 was dropped: Newton converges quadratically, the force
    # changed by 2e-15 W, i.e. equivalent in practice)
    Mutation("tyre-newton-one-iteration", TYRE_PY,
             "NEWTON_MAX_ITER = 100    # bisection fallback needs ~45 to reach NEWTON_RTOL",
             "NEWTON_MAX_ITER = 1    # bisection fallback needs ~45 to reach NEWTON_RTOL",
             "tolerance", "the tyre force from one Newton step only (Hertz: ~1e-6 W off the end-state force)",
             (TYRE, FMU_V)),

    # ---- modes, beam, static ------------------------------------------------------------
    Mutation("modes-normalisation-x1.02", "vbi_kernels/bridge/modes.py",
             "coef = coef @ T * np.sqrt(half_mass)",
             "coef = coef @ T * np.sqrt(1.02 * half_mass)",
             "factor", "mode shapes normalised to 1.02 x half the bridge mass (q, modal outputs scaled)",
             (MODES, STATIC, REFS)),
    Mutation("modes-moment-continuity-left-EI", "vbi_kernels/bridge/modes.py",
             "ml, mr = EI[r] * sl ** 2, EI[r + 1] * sr ** 2",
             "ml, mr = EI[r] * sl ** 2, EI[r] * sr ** 2",
             "index", "EI w'' continuity at inner supports with the left span's EI on both sides",
             (MODES, STATIC, REFS)),
    Mutation("beam-dsm-F2-x0.9", "vbi_kernels/bridge/beam.py",
             "np.stack([F3 * l, F1 * l2, F4 * l, F2 * l2], -1)], -2) * (EI / l ** 3)[:, None, None]",
             "np.stack([F3 * l, F1 * l2, F4 * l, 0.9 * F2 * l2], -1)], -2) * (EI / l ** 3)[:, None, None]",
             "factor", "dynamic stiffness: the far-end rotational term F2 10 % low (wrong frequencies)",
             (MODES,)),
    Mutation("static-kink-EI-span1", "vbi_kernels/bridge/static.py",
             "F[1, rows, dofs] = EI[:, None] * _hermite_dd(a, l)  # of an imposed curvature delta(x - a)",
             "F[1, rows, dofs] = EI[:1, None] * _hermite_dd(a, l)  # of an imposed curvature delta(x - a)",
             "index", "moment influence lines use the first evaluation point's EI for every point",
             (STATIC, REFS)),

    # ---- roughness -----------------------------------------------------------------------
    Mutation("rough-harmonic-slope-no-k", "vbi_kernels/bridge/roughness.py",
             "return np.asarray(half * (1.0 - c)), np.asarray(half * k * np.sin(k * x)), np.asarray(half * k * k * c)",
             "return np.asarray(half * (1.0 - c)), np.asarray(half * np.sin(k * x)), np.asarray(half * k * k * c)",
             "factor", "harmonic roughness slope r' without its factor 2 pi / l (v r' in u' wrong)",
             (ROUGH, FMU_B)),
    Mutation("rough-iso-midpoint-band-power", "vbi_kernels/bridge/roughness.py",
             "power = self.gd_n0 * ISO8608_N0 ** 2 * (1.0 / edges[:-1] - 1.0 / edges[1:])",
             "power = self.gd_n0 * (n / ISO8608_N0) ** -2.0 * dn",
             "factor", "ISO 8608 band power by the midpoint rule (the documented 6 % variance deficit)",
             (ROUGH,)),
    Mutation("rough-paper-depth-24EI", "vbi_kernels/bridge/roughness.py",
             "return cls(depth=-r_d * weight * span ** 3 / (48.0 * EI), wavelength=span / r_l)",
             "return cls(depth=-r_d * weight * span ** 3 / (24.0 * EI), wavelength=span / r_l)",
             "factor", "the paper's roughness depth twice the r_d x static deflection",
             (ROUGH, MONO)),

    # ---- the bridge kernel ---------------------------------------------------------------
    Mutation("bridge-surface-coriolis-x1", BRIDGE,
             "phi.T @ qdd + 2.0 * v * (phi1.T @ qd) + v * v * (phi2.T @ q) + a * (phi1.T @ q))",
             "phi.T @ qdd + 1.0 * v * (phi1.T @ qd) + v * v * (phi2.T @ q) + a * (phi1.T @ q))",
             "factor", "eq. 4: the 2 v w_xt term of the surface acceleration halved",
             (MONO, IMPACT, FMU_B)),

    # ---- the coupled step (master.monolithic) -----------------------------------------------
    Mutation("coupled-forces-at-step-end", "master/monolithic.py",
             "x_tau = self.positions(t0 + st.theta * h)[loaded]",
             "x_tau = self.positions(t0 + h)[loaded]",
             "coupling", "the monolithic bridge loads the wheels at t + h, not at the collocation time",
             (MONO, FMU_B, REFS)),
    Mutation("coupled-interface-solve-sign", "master/monolithic.py",
             "return np.linalg.solve(np.eye(nC) - dpc, pc0)",
             "return np.linalg.solve(np.eye(nC) + dpc, pc0)",
             "sign", "rigid-contact interface F1 = p_c(F1) solved with the sensitivity's sign flipped",
             (MONO, FMU_V)),
    Mutation("coupled-plastic-deck-impulse-sign", "master/monolithic.py",
             "return J, axles, -(phi @ J[:n_deck]) / self.bridge.modes.mass",
             "return J, axles, (phi @ J[:n_deck]) / self.bridge.modes.mass",
             "sign", "plastic impact pushes the deck up instead of down (momentum not balanced)",
             (MONO, IMPACT)),
    Mutation("coupled-plastic-mobility-2m", "master/monolithic.py",
             "return phi.T @ (phi / self.bridge.modes.mass[:, None])",
             "return phi.T @ (phi / (2 * self.bridge.modes.mass[:, None]))",
             "factor", "the deck's point mobility halved in the plastic impulse (effective mass doubled)",
             (MONO, IMPACT)),
    Mutation("linear-tyre-sensitivity-one-sided", "vbi_kernels/vehicle/linear_phases.py",
             "return (p[:, :columns] - p[:, columns:]) / (2.0 * delta)",
             "return (p[:, :columns] - p[:, columns:]) / delta",
             "factor", "the tyre axles' force sensitivity divides a central difference by one step, not two",
             ("tests/test_linear_tyre.py",)),
    Mutation("fleet-axles-at-the-front", "vbi_kernels/vehicle/linear.py",
             'set_(self, "offset", _frozen(np.concatenate([v.positions for v in vehicles])))',
             'set_(self, "offset", _frozen(np.concatenate([np.full(v.n_axles, v.offset) for v in vehicles])))',
             "index", "every axle of a vehicle at its front axle: the wheelbase lost (loads, entry times)",
             (MULTI_AXLE, EXAMPLES)),
    Mutation("road-axles-free", "master/monolithic.py",
             "phases[T], phases[R], phases[A] = DRIVEN, DRIVEN, DRIVEN",
             "phases[T], phases[R], phases[A] = DRIVEN, DRIVEN, DRIVEN; phases[road] = DRIVEN",
             "coupling", "an axle of a moving vehicle off the bridge is left free (falls) instead of riding the road",
             (MULTI_AXLE,)),
    Mutation("entry-bodies-not-at-rest-on-the-deck", "master/monolithic.py",
             "y1[ax], y2[body], y2d[body] = y, self._rest_on(j, y), 0.0",
             "y1[ax], y2d[body] = y, 0.0",
             "coupling", "a vehicle's first axle comes onto a raised deck with the bodies left at the road's height",
             (MULTI_AXLE, MONO)),

    Mutation("fmu-bridge-impulse-sign", BRIDGE,
             "return qd - dqd.reshape(dqd.shape + (1,) * (qd.ndim - dqd.ndim))",
             "return qd + dqd.reshape(dqd.shape + (1,) * (qd.ndim - dqd.ndim))",
             "sign", "the bridge FMU's impulse input pushes the deck up (a plastic impact through the FMUs)",
             (MODAL, FMU_B, "tests/test_cosim.py::test_plastic_impacts_through_the_fmus_equal_the_monolithic_solver")),
    Mutation("fmu-vehicle-impulse-twice", "vbi_kernels/vehicle/phases.py",
             "return replace(state, y1d=wheels_first(y1d) + wheels_first(J) / wheels_first(np.asarray(fleet.M1)))",
             "return replace(state, y1d=wheels_first(y1d) + 2 * wheels_first(J) / wheels_first(np.asarray(fleet.M1)))",
             "factor", "the vehicle FMU's impulse input doubled on the wheel",
             (VEHICLE, FMU_V, "tests/test_cosim.py::test_plastic_impacts_through_the_fmus_equal_the_monolithic_solver")),
    Mutation("cosim-plastic-no-cross-terms", "master/fmu_system.py",
             "lambda deck: mobility[np.ix_(deck, deck)], self._own_mobility,",
             "lambda deck: np.diag(np.diag(mobility)[deck]), self._own_mobility,",
             "coupling", "the plastic impulse through the FMUs ignores the mobility between wheels (only the "
             "diagonal): wrong with two wheels on the deck",
             ("tests/test_cosim.py::test_plastic_impacts_through_the_fmus_equal_the_monolithic_solver",
              COSIM_MULTI_AXLE)),
    Mutation("newton-jacobian-without-acceleration-term", "master/fmu_system.py",
             'jacobian[mine] += np.einsum("kab,kbl->al", S, C[:, cols])',
             'jacobian[mine] += np.einsum("kab,kbl->al", S[:2], C[:2, cols])',
             "coupling", "the interface Jacobian leaves out the contact force's dependence on the deck's "
             "acceleration (the axle's inertia): Newton still converges, in more passes",
             ("tests/test_cosim.py::test_newton_on_the_interface_matrices_takes_two_passes_a_step",)),
    Mutation("cosim-road-force-lost", "master/fmu_system.py",
             "F_out = np.where(on, F, np.where(step.road, road_force, 0.0))",
             "F_out = np.where(on, F, 0.0)",
             "coupling", "the co-simulation forgets the road's force on the axles off the bridge of a vehicle "
             "partly on it (the Result's contact forces there 0)", (COSIM_MULTI_AXLE,)),
    Mutation("road-tyres-rigid", "master/monolithic.py",
             "R = np.flatnonzero(road) if self.tyre is not None else np.zeros(0, int)",
             "R = np.zeros(0, int)",
             "coupling", "with compliant contact the monolithic solver holds the axles on the road rigidly "
             "instead of on their tyres (the FMUs' tyres ride the road)", (COSIM_MULTI_AXLE,)),
    Mutation("linear-fmu-sensitivity-transposed", "fmus/linear_vehicle/vbi_linear_vehicle_fmu.py",
             "(f\"dp_c_{name}_{a}_{b}\", self._sensitivity_at + (a - 1) * 4 * na + 4 * (b - 1) + k, \"sensitivity\",",
             "(f\"dp_c_{name}_{a}_{b}\", self._sensitivity_at + (b - 1) * 4 * na + 4 * (a - 1) + k, \"sensitivity\",",
             "index", "the multi-axle vehicle FMU's interface matrix dp_c_a/du_b is published transposed",
             ("tests/test_fmu_linear_vehicle.py",)),
    Mutation("fleet-fmu-sensitivity-in-the-first-copy", "fmus/linear_vehicle/vbi_linear_vehicle_fmu.py",
             "out[ax, 4 * ax.start:4 * ax.stop] = self._copy_sensitivity(",
             "out[ax, 0:4 * per] = self._copy_sensitivity(",
             "index", "a fleet FMU publishes every copy's interface block against the first copy's inputs",
             ("tests/test_fmu_linear_vehicle.py",)),
    Mutation("convoy-copies-at-one-place", "vbi_kernels/vehicle/linear.py",
             "tuple((o - front) + x for o in offsets for x in vehicle.axle_x),",
             "tuple(x for o in offsets for x in vehicle.axle_x),",
             "geometry", "a fleet FMU puts every copy where the first is (its x_a outputs; the offsets lost)",
             ("tests/test_fmu_linear_vehicle.py", "tests/test_linear_vehicle.py")),
    Mutation("fleet-master-reads-the-first-copy", "master/fmu_system.py",
             "axle[:, fleet.axles[j]], body[:, fleet.bodies[j]] = (part.T for part in fleet.split(j, dofs[u][k * n:(k + 1) * n]))",
             "axle[:, fleet.axles[j]], body[:, fleet.bodies[j]] = (part.T for part in fleet.split(j, dofs[u][:n]))",
             "index", "the master takes the first copy's motion for every vehicle of a fleet FMU (gaps, "
             "re-contact and histories of the others wrong)", (COSIM_MULTI_AXLE,)),
    Mutation("linear-fmu-impulse-ignored", "fmus/linear_vehicle/vbi_linear_vehicle_fmu.py",
             "state = apply_impulses(self._vehicle, self._state, J) if np.any(J) else self._state",
             "state = self._state",
             "coupling", "the multi-axle vehicle FMU ignores its impulse inputs J_a (a plastic impact "
             "through the FMUs)", ("tests/test_fmu_linear_vehicle.py", COSIM_MULTI_AXLE)),

    # ---- events and impacts -----------------------------------------------------------------
    Mutation("events-bracket-start-0.1", "master/events.py",
             "EVENT_START = 1e-9  # the bracket starts this fraction of the step after its beginning",
             "EVENT_START = 0.1  # the bracket starts this fraction of the step after its beginning",
             "tolerance", "event search starts a tenth into the step: an earlier event is placed at h/10",
             (MONO, IMPACT, f"{COSIM}::test_event_location_through_the_fmus")),
    Mutation("events-one-sample", "master/events.py",
             "SAMPLES = 4         # equal parts of the step searched in turn for the first sign change",
             "SAMPLES = 1         # equal parts of the step searched in turn for the first sign change",
             "off-by-one", "Brent on the whole step: a force that dips below 0 and back may be passed over",
             (EVENTS, MONO, IMPACT, f"{COSIM}::test_two_separations_in_one_macro_step")),
    Mutation("impact-pulse-impulse-no-pc0", "master/impact.py",
             "return 0.5 * a * self.p_im + 0.5 * b * (self.p_im + self.p_c0)",
             "return 0.5 * a * self.p_im + 0.5 * b * self.p_im",
             "factor", "the linear pulse's impulse leaves out the falling ramp's p_c0 share",
             (IMPACT, MONO)),
    Mutation("impact-eq71-sign", "master/impact.py",
             'c["eq71"] = o.y1d * o.ud / v_ref**2',
             'c["eq71"] = -o.y1d * o.ud / v_ref**2',
             "sign", "eq. 71 demands opposite signs of the wheel and deck velocities",
             (IMPACT, MONO)),
    Mutation("impact-eq70-sign", "master/impact.py",
             'c["eq70"] = -(a - b) / s.eps4',
             'c["eq70"] = (a - b) / s.eps4',
             "sign", "a wheel above the deck with opposite signs counts as compatible (eq. 67-70 case)",
             (IMPACT, MONO)),

    # ---- the solver loop (master.solver) ---------------------------------------------------
    Mutation("monolithic-detect-swapped", "master/solver.py",
             "if trial.F[s] < 0.0 <= state.F[s] and self.treatment(s) != \"ignore\":",
             "if state.F[s] < 0.0 <= trial.F[s] and self.treatment(s) != \"ignore\":",
             "index", "separation detected on the wrong edge (force turning compressive)",
             (MONO,)),
    Mutation("monolithic-last-step-dropped", "master/solver.py",
             "for k in range(1, self.n_total + 1):",
             "for k in range(1, self.n_total):",
             "off-by-one", "the step loop ends one step early (the exit / free vibration is cut short)",
             (MONO, REFS)),
    Mutation("monolithic-free-steps-floor", "master/solver.py",
             "self.n_total = scenario.steps + int(np.ceil(scenario.free_time / self.h - 1e-9))",
             "self.n_total = scenario.steps + int(scenario.free_time / self.h - 1e-9)",
             "off-by-one", "free-vibration steps rounded down: the run stops a step before free_time",
             (MONO, REFS)),
    Mutation("monolithic-max-events-2", "master/solver.py",
             "MAX_EVENTS_PER_STEP = 200",
             "MAX_EVENTS_PER_STEP = 2",
             "off-by-one", "at most 2 events per time step before the solver gives up",
             (EVENTS, MONO, IMPACT, f"{COSIM}::test_two_separations_in_one_macro_step")),
    Mutation("monolithic-plastic-is-no-impact", "master/solver.py",
             'if self.treatment(s) == "no-impact":',
             'if self.treatment(s) in ("no-impact", "plastic"):',
             "treatment", "the 'plastic' treatment re-attaches without the plastic impulse",
             (MONO, IMPACT)),
    Mutation("scenario-alpha-first-span", "master/scenario.py",
             "v = alpha * fundamental_frequency(beam) * max(beam.spans) / math.pi",
             "v = alpha * fundamental_frequency(beam) * beam.spans[0] / math.pi",
             "index", "alpha's reference length the first span, not the longest (multi-span speeds)",
             (f"{SWEEP}::test_alpha_in_a_file_and_in_a_sweep_is_the_same_speed_on_three_spans", SCENARIO_FILE)),
    Mutation("results-crossing-window-all", "master/results.py",
             "crossing = t <= crossing_time * (1 + 1e-12)",
             "crossing = t <= t[-1]",
             "index", "D_d and D_m also count the free vibration after the exit",
             (MONO, REFS)),

    # ---- the co-simulation master ---------------------------------------------------------------
    Mutation("cosim-residual-scale-x1e3", "master/fmu_system.py",
             "scale = max(weight, float(np.max(np.abs(F[unknown]))))",
             "scale = 1e3 * max(weight, float(np.max(np.abs(F[unknown]))))",
             "tolerance", "the interface residual scaled by 1000 axle loads: iteration stops 1000x early",
             (COSIM,)),
    Mutation("cosim-predictor-sign", "master/fmu_system.py",
             "F[unknown] += state.F_rate[unknown] * h      # linear extrapolation as the first guess",
             "F[unknown] -= state.F_rate[unknown] * h      # linear extrapolation as the first guess",
             "sign", "the first guess extrapolates the force rate backwards",
             (COSIM,)),
    Mutation("cosim-instant-x1e3", "master/fmu_system.py",
             "h = EPS_STEP * self.h_macro",
             "h = 1e3 * EPS_STEP * self.h_macro",
             "tolerance", "an instant through the FMUs is a step of 1e-6 h, not EPS_STEP h",
             (COSIM,)),

    # ---- the FMU slaves -------------------------------------------------------------------------
    Mutation("fmu-vehicle-flight-force-no-ramp", "vbi_kernels/vehicle/phases.py",
             "P_tau = stepper.at_collocation(state.p_c, P1)    # p_c: the force at the start",
             "P_tau = stepper.at_collocation(P1, P1)    # p_c: the force at the start",
             "coupling", "off the deck the wheel force jumps to its end value instead of a linear ramp "
             "(vehicle FMU and monolithic flight/impact/tyre wheels; Wilson only)",
             (VEHICLE, FMU_V, COSIM)),
    Mutation("fmu-vehicle-substep-ramp-lag", "vbi_kernels/vehicle/phases.py",
             "s = i / n",
             "s = (i - 1) / n",
             "off-by-one", "with substeps the inner surface samples lag one sub-step behind",
             (VEHICLE, FMU_V)),
    Mutation("fmu-bridge-on-deck-at-end", BRIDGE,
             "on = self.on_deck(travel(x0, v0, a0, s0 + 0.5 * hs))",
             "on = self.on_deck(travel(x0, v0, a0, s0 + hs))",
             "index", "a wheel counts as on the deck by its sub-step end position, not the mid-point "
             "(ModalBridge.advance: the bridge FMU)",
             (MODAL, FMU_B, COSIM, "tests/test_fmu_hosts.py::test_libcosim_agrees_with_monolithic_at_the_fine_step")),
    Mutation("bridge-advance-load-at-step-end", BRIDGE,
             "s_tau = s0 + theta * hs                            # the collocation time",
             "s_tau = s0 + hs                            # the collocation time",
             "coupling", "ModalBridge.advance loads the wheels at the (sub-)step end, not at the collocation time",
             (MODAL, FMU_B)),
    Mutation("bridge-advance-ramp-lag", BRIDGE,
             "Fa = F0 + (F1 - F0) * (j / n)                      # F linear over the step",
             "Fa = F0 + (F1 - F0) * ((j - 1) / n)                      # F linear over the step",
             "off-by-one", "with substeps the force at each sub-step start lags one sub-step behind the ramp",
             (MODAL, FMU_B)),
    Mutation("bridge-compliance-start-forces", BRIDGE,
             "q, qd, qdd = self.advance(h, rest, rest, rest, x0, v0, a0, np.zeros((N, N)), np.eye(N), substeps)",
             "q, qd, qdd = self.advance(h, rest, rest, rest, x0, v0, a0, np.eye(N), np.eye(N), substeps)",
             "coupling", "the interface matrices answer a change of the forces over the whole step, not of "
             "their end values (ModalBridge.compliance: the bridge FMU's du_dF_i_l)",
             (MODAL, "tests/test_fmu_bridge.py::test_compliance_outputs_equal_differences_of_the_fmu_with_rollback",
              "tests/test_cosim.py::test_one_newton_step_on_the_interface_matrices_solves_a_macro_step")),
    Mutation("bridge-compliance-speed-term", BRIDGE,
             "return (phi.T @ q, phi.T @ qd + v * (phi1.T @ q),",
             "return (phi.T @ q, phi.T @ qd,",
             "sign/term", "the deck's total rate under a moving wheel loses its convective term v w' "
             "(eq. 3: the surface, and the interface matrices)",
             (MODAL, FMU_B)),
    Mutation("vehicle-sensitivity-gravity", "vbi_kernels/vehicle/phases.py",
             "substeps, tyre, 0.0).p_c",
             "substeps, tyre, g).p_c",
             "coupling", "the contact force's sensitivity keeps the weight: dp_c/d(u, u', u'') offset by "
             "(M1 + M2) g (the vehicle FMU's dp_c_du ...)",
             ("tests/test_fmu_vehicle.py::test_force_sensitivity_equals_differences_of_the_fmu_with_rollback",
              "tests/test_cosim.py::test_one_newton_step_on_the_interface_matrices_solves_a_macro_step")),
    Mutation("fmu-warning-of-trial-steps", "fmus/support.py",
             "        self._held = []",
             "        pass",
             "coupling", "a setFMUstate keeps the warnings held for the step it undoes: a master's trial "
             "steps are warned of",
             ("tests/test_fmu_vehicle.py::test_tension_in_rigid_contact_is_flagged_and_warned_once_a_step_starts_from_it",
              "tests/test_cosim.py::test_cosim_agrees_with_monolithic_at_paper_steps")),
    Mutation("fmu-start-timing-rates-ignored", "fmus/support.py",
             "return now, now + h * np.array(finite_inputs(self, [f\"{n}{RATE_SUFFIX}\" for n in names]))",
             "return now, now + 0.0 * np.array(finite_inputs(self, [f\"{n}{RATE_SUFFIX}\" for n in names]))",
             "coupling", "with the FMI standard's input timing the inputs' derivatives set by the master are "
             "ignored: every input is held over the step",
             ("tests/test_fmu_bridge.py::test_standard_input_timing_holds_or_extrapolates_the_forces_with_their_derivatives",
              "tests/test_fmu_vehicle.py::test_standard_input_timing_extrapolates_the_inputs_with_their_derivatives")),
    Mutation("fmu-initial-outputs-stale", "fmus/support.py",
             "if self.__dict__.get(\"_preview_due\") and not getattr(self, \"_initialized\", False):",
             "if False and self.__dict__.get(\"_preview_due\") and not getattr(self, \"_initialized\", False):",
             "coupling", "outputs read in initialisation mode keep the default parameters' start values (a "
             "plain master copies them into the other FMU's inputs)",
             ("tests/test_fmu_vehicle.py::test_outputs_read_in_initialisation_mode_follow_the_parameters_set",
              "tests/test_fmu_hosts.py::test_libcosim_starts_from_the_initial_outputs_of_the_parameters_set")),
    Mutation("fmu-bridge-inputs-v-a-swapped", "fmus/bridge/vbi_bridge_fmu.py",
             'self._input_names = tuple(f"{q}_{i}" for q in ("x", "v", "a", "F") for i in range(1, self.n_axles + 1))',
             'self._input_names = tuple(f"{q}_{i}" for q in ("x", "a", "v", "F") for i in range(1, self.n_axles + 1))',
             "index", "the bridge FMU reads the speed input as the acceleration and vice versa",
             (FMU_B,)),
    Mutation("fmu-unit-power-sign", "fmus/support.py",
             "power = int(match.group(2) or 1) * (-1 if k else 1)",
             "power = int(match.group(2) or 1)",
             "sign", "a unit's denominator counts as a numerator in UnitDefinitions (N.s/m declared as kg m2 s-1)",
             ("tests/test_fmu_bridge.py::test_units_ranges_and_enumerations_are_declared",
              "tests/test_fmu_vehicle.py::test_fmpy_validation_and_capabilities")),
    Mutation("fmu-integer-choices-off-by-one", "fmus/support.py",
             "low, high = 1, len(choices.items)",
             "low, high = 0, len(choices.items) - 1",
             "index", "an integer build declares its choices 0 .. n - 1 while the slave reads 1 .. n",
             ("tests/test_fmu_hosts.py::test_integer_choices_are_the_enumerations_items_in_order",)),
    Mutation("ssp-bridge-start-force-zero", "master/ssp.py",
             'f"a_{i + 1}": float(speed.acceleration(t0)), f"F_{i + 1}": float(weight[i])})',
             'f"a_{i + 1}": float(speed.acceleration(t0)), f"F_{i + 1}": 0.0})',
             "coupling", "the SSP starts the bridge unloaded while the vehicle stands on it with its weight",
             ("tests/test_fmu_hosts.py::test_the_ssps_are_valid_ssp_1_0_with_integer_choices",
              "tests/test_fmu_hosts.py::test_ecos_runs_the_coupled_pair_from_an_ssp_like_libcosim")),
)
