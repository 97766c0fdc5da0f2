"""Coupling convergence: the co-simulation master through the FMUs against the monolithic solver."""
import numpy as np
import pytest

from master.state import CONTACT, FLIGHT, TYRE
from master.fmu_system import CosimSystem, CouplingError, solve_cosim
from master.impact import ImpactSettings
from master.solver import SolverError, solve
from master.scenario import Scenario, paper_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.bridge.roughness import Harmonic
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.tyre import Tyre
from vbi_kernels.vehicle.model import Vehicle


def same_events(mono, co, tol):
    """The two solvers' separations: the same vehicles in the same order, each start and
    end within ``tol`` (m) of the other's."""
    key = lambda s: (s["t_start"], s["vehicle"])   # noqa: E731
    a, b = sorted(mono.separations, key=key), sorted(co.separations, key=key)
    assert [s["vehicle"] for s in a] == [s["vehicle"] for s in b]
    for sa, sb in zip(a, b):
        assert abs(sa["x_start"] - sb["x_start"]) <= tol and abs(sa["x_end"] - sb["x_end"]) <= tol, (sa, sb)


# The co-simulation solves the monolithic solver's discrete equations (the same kernels,
# the same event location, an instant taken as a step of 1e-9 h against the limit of a
# vanishing step), so the two agree to what the coupling tolerance (1e-10) and that instant
# leave: measured across the rough sweep below <= 1.7e-11 on D_d and D_m and <= 2e-10 m on
# every separation's ends.  The impact matching is an SLSQP search over a flat objective
# (many pulses meet eqs. 67-73): from such differences it may end at another admissible
# pulse, up to 3.7e-2 apart in p_im and dt and 1.1e-3 in the impulse (alpha = 0.72's second
# impact, whose D_m then differs by 3.5e-8; every other impact of the sweep within 2e-8), and
# the events that follow by up to 2.3e-7 m (the three-vehicle convoy at alpha = 0.72).  The pulse's end value p_c0 is left
# out: eq. 73 only keeps it within 5 % of the force that follows, and with a short pulse
# nothing else depends on it (measured 9 % apart with every other figure within 1e-8).
RTOL, EVENT_TOL = 1e-10, 2e-9
RTOL_IMPACT, EVENT_TOL_IMPACT = 1e-7, 5e-7
PULSE_RTOL = dict(impulse=2e-3, p_im=5e-2, dt=5e-2, p_c_after=1e-3)


def same_pulses(mono, co):
    assert len(co.impacts) == len(mono.impacts)
    for a, b in zip(mono.impacts, co.impacts):
        assert a["success"] and b["success"]
        assert b["t"] == pytest.approx(a["t"], abs=EVENT_TOL_IMPACT / 10)
        for key, rtol in PULSE_RTOL.items():
            assert b[key] == pytest.approx(a[key], rel=rtol), key


@pytest.mark.parametrize("rough, alpha, recontact", [(False, 0.5, "no-impact"), (True, 0.5, "no-impact"),
                                                     (True, 0.64, "no-impact"), (True, 0.64, "impact")])
def test_cosim_agrees_with_monolithic_at_paper_steps(rough, alpha, recontact):
    sc = paper_scenario(alpha, rough=rough, recontact=recontact)
    mono, co = solve(sc), solve_cosim(sc)
    rtol, event_tol = (RTOL_IMPACT, EVENT_TOL_IMPACT) if recontact == "impact" else (RTOL, EVENT_TOL)
    assert co.Dd == pytest.approx(mono.Dd, rel=rtol)
    assert co.Dm == pytest.approx(mono.Dm, rel=rtol)
    same_events(mono, co, event_tol)
    assert (len(mono.separations) > 0) is (alpha > 0.6)
    landed = [sep for sep in mono.separations if sep["x_end"] < sc.beam.length]   # the others leave in the air
    assert len(mono.impacts) == (len(landed) if recontact == "impact" else 0)
    same_pulses(mono, co)
    c = co.extra["coupling"]
    assert c["iterations_max"] <= 5 and c["residual_max"] <= 1e-10
    # every separation was located by trial steps ending in tension, rolled back: the FMUs
    # said nothing of them (test_trial_steps_are_not_warned_of_but_accepted_ones_are)
    assert co.extra["fmu_warnings"] == []


def test_trial_steps_are_not_warned_of_but_accepted_ones_are():
    """The vehicle FMU warns of rigid contact in tension once a step starts from it still in
    contact (fmus/support.py, hold_warning).  Our master locates a separation with trial
    steps that end in tension and rolls them back: no warning (above).  With --recontact
    ignore it keeps the wheel on the deck through the tension on purpose: the accepted steps
    are warned of, once per instance, and the run hands the message on."""
    sc = paper_scenario(0.64, rough=True, recontact="ignore")
    co = solve_cosim(sc)
    assert co.min_contact_force_ratio < 0
    assert len(co.extra["fmu_warnings"]) == 1
    assert co.extra["fmu_warnings"][0].startswith("vehicle0: t = ")
    assert "rigid contact carries tension on axle 1, p_c_1 = -" in co.extra["fmu_warnings"][0]


@pytest.mark.parametrize("alpha", [0.52, 0.58, 0.6, 0.61, 0.62, 0.63, 0.65, 0.66, 0.68, 0.7, 0.72, 0.74, 0.75])
def test_cosim_equals_monolithic_across_the_rough_sweep(alpha):
    """The paper's rough case at its 200 steps, no-impact re-contact, one to six separations
    per crossing (0.62 starts one at a graze, where p_c turns tensile just after a step
    begins; 0.65 was once a separation apart): same events, D_d and D_m to 1e-10."""
    sc = paper_scenario(alpha, rough=True, recontact="no-impact")
    mono, co = solve(sc), solve_cosim(sc)
    assert co.Dd == pytest.approx(mono.Dd, rel=RTOL) and co.Dm == pytest.approx(mono.Dm, rel=RTOL)
    assert (len(mono.separations) > 0) is (alpha >= 0.6)
    same_events(mono, co, EVENT_TOL)


@pytest.mark.parametrize("alpha", [0.62, 0.68, 0.72, 0.75])
def test_impact_matching_equals_monolithic_across_the_rough_sweep(alpha):
    """With the paper's impact treatment: the same impacts (1 to 5), pulses and D factors."""
    sc = paper_scenario(alpha, rough=True, recontact="impact")
    mono, co = solve(sc), solve_cosim(sc)
    assert co.Dd == pytest.approx(mono.Dd, rel=RTOL_IMPACT) and co.Dm == pytest.approx(mono.Dm, rel=RTOL_IMPACT)
    same_events(mono, co, EVENT_TOL_IMPACT)
    assert len(mono.impacts) > 0
    same_pulses(mono, co)


@pytest.mark.parametrize("modes", [8, 50])
@pytest.mark.parametrize("acceleration", ["iqn-ils", "aitken"])
def test_implicit_iterations_at_most_five(modes, acceleration):
    sc = paper_scenario(0.64, rough=True, recontact="no-impact", n_modes=modes)
    co = solve_cosim(sc, acceleration=acceleration)
    c = co.extra["coupling"]
    assert c["scheme"] == f"implicit/{acceleration}"
    assert c["iterations_max"] <= 5, c
    assert c["residual_max"] <= 1e-10
    mono = solve(sc)
    assert co.Dd == pytest.approx(mono.Dd, rel=RTOL)
    same_events(mono, co, EVENT_TOL)


def test_macro_step_convergence_equals_monolithic(fine_reference):
    """Halving the macro step four times: the co-simulation converges to the fine monolithic
    reference, and at every step its error is the monolithic solver's own (the same discrete
    equations)."""
    sc, ref = fine_reference
    counts = np.array([200, 400, 800, 1600, 3200])
    err_c, err_m = [], []
    t_ref, w_ref = ref
    for n in counts:
        grid = np.linspace(t_ref[0], t_ref[-1], n + 1)
        exact = np.interp(grid, t_ref, w_ref)
        err_c.append(np.max(np.abs(_midspan(solve_cosim(sc.with_(steps=int(n))), grid) - exact)))
        err_m.append(np.max(np.abs(_midspan(solve(sc.with_(steps=int(n))), grid) - exact)))
    err_c, err_m = np.array(err_c), np.array(err_m)
    order = np.polyfit(np.log(1.0 / counts), np.log(err_c), 1)[0]
    assert order > 1.3, (order, err_c)            # fitted order ~1.6 (pre-asymptotic at 200 steps)
    np.testing.assert_allclose(err_c, err_m, rtol=1e-6)


def _midspan(result, grid=None):
    """Mid-span deflection once per time (a switch records its instant twice; through the
    FMUs an instant is a step of 1e-9 h), on ``grid`` if given."""
    t, first = np.unique(result.t, return_index=True)
    w = result.w[0][first]
    return (t, w) if grid is None else np.interp(grid, t, w)


@pytest.fixture(scope="module")
def fine_reference():
    sc = paper_scenario(0.5, recontact="ignore")
    return sc, _midspan(solve(sc.with_(steps=25600, integrator="newmark")))


def test_event_location_through_the_fmus():
    """Separations and re-contacts located inside macro steps, through rolled-back FMU
    steps, at the monolithic solver's instants to its location tolerance (1e-9 h)."""
    sc = paper_scenario(0.64, rough=True, recontact="no-impact")
    mono, co = solve(sc), solve_cosim(sc)
    weight = (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    h = co.crossing_time / sc.steps
    assert len(co.separations) == len(mono.separations) == 4
    for a, b in zip(mono.separations, co.separations):
        assert abs(b["pc_at_start"]) < 1e-6 * weight            # p_c = 0 where the flight begins
        for key in ("t_start", "t_end"):
            assert abs(a[key] - b[key]) < 2e-9 * h, (key, a[key], b[key])
    offgrid = [abs(s["t_start"] / h - round(s["t_start"] / h)) for s in co.separations]
    assert min(offgrid) > 1e-3     # located inside macro steps, not at their ends
    # the recorded contact force: 0 in flight, tensile nowhere
    flying = co.mode[0] == FLIGHT
    assert flying.any() and np.all(co.pc[0, flying] == 0.0) and co.min_contact_force_ratio > -1e-6


def test_two_separations_in_one_macro_step():
    """The paper's rough case with its vehicle split in two halves 2 cm apart: both leave the
    deck within the same macro step, each located on its own, as in the monolithic solver."""
    paper = paper_scenario(0.66, rough=True, recontact="no-impact")
    v = paper.vehicles[0]
    halves = tuple(Vehicle(M1=v.M1 / 2, M2=v.M2 / 2, k=v.k / 2, c=v.c / 2, offset=o) for o in (0.0, 0.02))
    sc = paper.with_(vehicles=halves)
    mono, co = solve(sc), solve_cosim(sc)
    h = co.crossing_time / sc.steps
    starts = sorted((s["t_start"], s["vehicle"]) for s in co.separations)
    same_step = [(a, b) for (a, va), (b, vb) in zip(starts, starts[1:])
                 if va != vb and int(a // h) == int(b // h) and a != b]
    assert same_step, starts
    same_events(mono, co, EVENT_TOL)
    assert co.Dd == pytest.approx(mono.Dd, rel=RTOL)


def test_impact_matching_through_fmus_tends_to_plastic_as_the_monolithic_solver():
    """The pulse matched through the FMUs is the monolithic solver's, and as the allowed
    duration shrinks its impulse tends to the plastic impulse (the small-dt limit)."""
    base = paper_scenario(0.64, rough=True, recontact="impact")
    gaps = []
    for dt_max in (0.3, 0.003):
        sc = base.with_(impact=ImpactSettings(dt_max=dt_max, dt_min=dt_max / 100))
        co, mono = solve_cosim(sc), solve(sc)
        same_pulses(mono, co)
        first = co.impacts[0]
        assert first["plastic_impulse"] == pytest.approx(mono.impacts[0]["plastic_impulse"], rel=1e-9)
        assert first["dt"] <= dt_max * co.crossing_time / sc.steps * (1 + 1e-9)
        gaps.append(abs(first["impulse"] - first["plastic_impulse"]) / first["plastic_impulse"])
    assert gaps[1] < gaps[0] / 10 and gaps[1] < 2e-3


def test_three_span_three_vehicles_agree():
    """Three heavy vehicles, entering one after another mid-step, on a 3-span bridge with
    unequal spans and EI, accelerating on a rough deck: 19 separations (every vehicle), the
    same in both solvers, and D_d, D_m at every mid-span to 1e-9 (achieved 1.3e-10)."""
    beam = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
    vehicles = tuple(Vehicle.from_ratios(1.5e5, 0.25, 12.0, 0.125, offset=o) for o in (0.0, 9.0, 21.0))
    sc = Scenario(beam, vehicles, SpeedLaw(80.0, a=0.5), roughness=Harmonic(-0.003, 3.0), n_modes=12,
                  steps=400, recontact="no-impact")
    mono, co = solve(sc), solve_cosim(sc)
    assert {s["vehicle"] for s in mono.separations} == {0, 1, 2} and len(mono.separations) == 19
    np.testing.assert_allclose(co.Dd_points, mono.Dd_points, rtol=10 * RTOL)
    np.testing.assert_allclose(co.Dm_points, mono.Dm_points, rtol=10 * RTOL)
    same_events(mono, co, EVENT_TOL)


def test_three_vehicles_on_a_smooth_deck_agree():
    """No separation, constant speed, three vehicles on three spans: what several vehicles add
    (entries mid-step, vehicles not stepped while off the bridge) changes nothing."""
    beam = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
    vehicles = tuple(Vehicle.from_ratios(4.0e4, 0.25, 15.0, 0.1, offset=o) for o in (0.0, 9.0, 21.0))
    sc = Scenario(beam, vehicles, SpeedLaw(30.0), n_modes=12, steps=400, recontact="no-impact")
    mono, co = solve(sc), solve_cosim(sc)
    assert mono.separations == [] and co.separations == []
    np.testing.assert_allclose(co.Dd_points, mono.Dd_points, rtol=RTOL)
    np.testing.assert_allclose(co.Dm_points, mono.Dm_points, rtol=RTOL)
    t, first = np.unique(co.t, return_index=True)
    w_co = np.array([np.interp(t, t, row[first]) for row in co.w])
    tm, fm = np.unique(mono.t, return_index=True)
    w_mono = np.array([np.interp(t, tm, row[fm]) for row in mono.w])
    assert np.max(np.abs(w_co - w_mono)) < 1e-9 * np.max(np.abs(w_mono))


@pytest.mark.parametrize("scheme, order, constant", [("jacobi", 1.0, 1.04), ("gauss-seidel", 2.0, 15.6)])
def test_explicit_schemes_converge_to_the_monolithic_solver_at_their_own_rates(scheme, order, constant):
    """Compliant contact (a linear tyre, 1e9 N/m) under a plain explicit exchange: the error
    in D_d against the monolithic solver of the same discrete equations falls like C h^p.
    Measured on 200/400/800 steps: Jacobi (the vehicles see the deck of the step's start)
    first order, |dD_d/D_d| = 1.04 / steps at 800 steps; Gauss-Seidel (they see this step's
    deck) second order, 15.6 / steps^2 — so a Jacobi that behaved as Gauss-Seidel fails here.
    (The entry instant passes the bridge the static load from its start, as the monolithic
    solver has it; with the force ramped up from 0 in that instant the constant was 11.)"""
    errors, counts = [], np.array([200, 400, 800])
    for n in counts:
        sc = paper_scenario(0.5, rough=True, recontact="no-impact", contact="compliant",
                            tyre=Tyre("linear", 1e9, 0.0), steps=int(n))
        mono = solve(sc)
        errors.append(abs(solve_cosim(sc, scheme=scheme).Dd - mono.Dd) / mono.Dd)
    fitted = -np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert fitted == pytest.approx(order, abs=0.2), (fitted, errors)
    assert errors[-1] * counts[-1] ** order == pytest.approx(constant, rel=0.1), errors
    implicit = solve_cosim(sc, scheme="implicit")
    assert abs(implicit.Dd - mono.Dd) < 1e-10 * mono.Dd


def test_explicit_coupling_on_rigid_contact_is_refused_and_unstable():
    sc = paper_scenario(0.5, recontact="ignore", steps=200)
    for scheme in ("jacobi", "gauss-seidel"):
        with pytest.raises(ParameterError) as exc:
            CosimSystem(sc, scheme=scheme)
        assert exc.value.field == "scheme"
        # forced anyway: the added-mass instability; a smaller step does not help
        with pytest.raises(SolverError) as err:
            solve_cosim(sc, scheme=scheme, allow_unstable=True)
        assert "diverged" in str(err.value) and err.value.partial is not None
        assert err.value.partial.t[-1] < sc.crossing_time


def test_non_convergence_is_an_error_naming_time_and_residual():
    sc = paper_scenario(0.5, recontact="ignore", steps=20)
    with pytest.raises(SolverError) as err:
        solve_cosim(sc, max_iter=1, tol=1e-14)
    message = str(err.value)
    assert "did not converge" in message and "residual" in message and "t =" in message
    assert isinstance(err.value.__cause__, CouplingError)


@pytest.mark.slow
def test_hard_impacts_on_a_coarse_grid_are_not_taken_for_a_blow_up():
    """alpha = 0.85, rough, 30 steps: trial steps of the impact matching press the wheel into
    the deck with ~7e4 axle loads.  A converged implicit step there is the monolithic step, so
    it must neither be called a divergence nor fail a tolerance relative to the axle load that
    rounding at such forces cannot meet (both stopped this run before)."""
    sc = paper_scenario(0.85, rough=True, recontact="impact", steps=30)
    result = solve_cosim(sc)
    assert result.t[-1] == pytest.approx(sc.crossing_time + sc.free_time, rel=1e-6)   # ran to the end
    assert len(result.impacts) > 5 and np.isfinite(result.Dd)


def test_the_cosimulation_builds_no_model_of_the_bridge_in_the_master(monkeypatch):
    """The master couples the FMUs by their contract alone (docs/interface.md): with this
    process's own modal solver, mode shapes, influence lines, roughness and bridge step made
    to raise (the FMUs run their own bundled copies), the co-simulation runs and gives the
    monolithic solver's D_d, D_m, events and impacts, with three vehicles on the deck."""
    import vbi_kernels.bridge.modal as modal
    import vbi_kernels.bridge.modes as modes
    import vbi_kernels.bridge.roughness as roughness
    import vbi_kernels.bridge.static as static
    import master.scenario

    sc = paper_scenario(0.72, rough=True, recontact="impact")
    cases = [(s, solve(s)) for s in (sc, _convoy(sc, "impact"))]

    def forbidden(*args, **kwargs):
        raise AssertionError("the master process used its own model of the bridge")

    for owner, name in ((modal.ModalBridge, "__post_init__"), (modal.ModalBridge, "step"),
                        (modal.ModalBridge, "advance"), (modal.ModalBridge, "surface"),
                        (modes.Modes, "shapes"), (modes, "modal_basis"), (master.scenario, "modal_basis"),
                        (static, "influence_lines"), (static.StaticReference, "response"),
                        (static.StaticReference, "step_extremes"), (roughness.Harmonic, "__call__"),
                        (roughness.ISO8608, "__call__"), (roughness.Profile, "__call__")):
        monkeypatch.setattr(owner, name, forbidden)
    for scenario, mono in cases:
        co = solve_cosim(scenario)
        assert co.Dd == pytest.approx(mono.Dd, rel=RTOL_IMPACT) and co.Dm == pytest.approx(mono.Dm, rel=RTOL_IMPACT)
        same_events(mono, co, EVENT_TOL_IMPACT)
        same_pulses(mono, co)
        np.testing.assert_allclose(co.static_w, mono.static_w, rtol=1e-12)
        np.testing.assert_allclose(co.static_M, mono.static_M, rtol=1e-12)
        assert len(mono.impacts) > 0
        for a, b in zip(mono.impacts, co.impacts):   # Fig. 12's velocity profiles, from the FMU's points
            np.testing.assert_allclose(b["velocity"]["x"], a["velocity"]["x"], rtol=1e-12, atol=1e-12)
            scale = np.abs(a["velocity"]["before"]).max()
            np.testing.assert_allclose(b["velocity"]["before"], a["velocity"]["before"], rtol=0,
                                       atol=max(1e-6 * scale, 1e-12))
    assert len(cases[1][1].impacts) > 0 or len(cases[1][1].separations) > 0


def _convoy(sc, recontact):
    """The paper's vehicle and two others behind it: three wheels on the deck at once."""
    return Scenario(beam=sc.beam, vehicles=(*sc.vehicles, Vehicle(2.0e4, 8.0e4, 1.1e7, 2.5e5, offset=9.0),
                                            Vehicle(3.0e4, 1.2e5, 1.7e7, 3.5e5, offset=17.0)),
                    speed=sc.speed, roughness=sc.roughness, n_modes=sc.n_modes, steps=sc.steps, recontact=recontact)


@pytest.mark.parametrize("convoy", [False, True], ids=["one vehicle", "three vehicles"])
def test_plastic_impacts_through_the_fmus_equal_the_monolithic_solver(convoy):
    """--recontact plastic through the FMUs' impulse inputs, with the bridge FMU's mobility
    between every wheel on the deck: the monolithic solver's D_d and D_m to 1e-6, the same
    events, the same impulses and energy losses (an instant of 1e-9 h against none)."""
    sc = paper_scenario(0.72, rough=True, recontact="plastic")
    sc = _convoy(sc, "plastic") if convoy else sc
    mono, co = solve(sc), solve_cosim(sc)
    assert len(mono.impacts) > 0 and len(co.impacts) == len(mono.impacts)
    assert co.extra["fmu_warnings"] == []
    assert co.Dd == pytest.approx(mono.Dd, rel=1e-6) and co.Dm == pytest.approx(mono.Dm, rel=1e-6)
    same_events(mono, co, 1e-6)
    for a, b in zip(mono.impacts, co.impacts):
        assert b["t"] == pytest.approx(a["t"], abs=1e-9)
        assert b["impulse"] == pytest.approx(a["impulse"], rel=1e-6)
        assert b["energy_loss"] == pytest.approx(a["energy_loss"], rel=1e-5)
    if convoy:   # some impact lands while another wheel rides the deck: the cross terms act
        shared = 0
        for imp in mono.impacts:
            k = int(np.searchsorted(mono.t, imp["t"]))
            others = [s for s in range(len(sc.vehicles)) if s != imp["vehicle"]]
            shared += any(mono.mode[s, k] == CONTACT for s in others)
        assert shared > 0


@pytest.mark.parametrize("contact", ["rigid", "linear tyre"])
def test_one_newton_step_on_the_interface_matrices_solves_a_macro_step(contact):
    """The interface matrices of the contract (the bridge's du_dF_i_l, dud_dF_i_l,
    dudd_dF_i_l and the vehicles' dp_c_du, dp_c_dud, dp_c_dudd: docs/interface.md) make the
    residual's Jacobian exact where the step is affine, rigid contact or a linear tyre:
    from a first pass with a guess 10% off, one Newton step gives forces whose pass has a
    residual at rounding (1e-11 of the axle load), three wheels on the deck at once."""
    sc = _convoy(paper_scenario(0.5, rough=False, recontact="impact"), "impact")
    if contact != "rigid":
        sc = sc.with_(contact="compliant", tyre=Tyre("linear", 4e8, 2e4))   # loaded all along here
    with CosimSystem(sc) as system:
        h, tol = sc.crossing_time / sc.steps, 1e-12
        state = system.enter_and_leave(system.initial_state(), tol)
        arrivals = np.sort(system.kinematic_times())
        while not np.isin(state.mode, (CONTACT, TYRE)).all():   # until all three are on the deck
            later = arrivals[arrivals > state.t + tol]
            state = system.advance(state, min(h, later[0] - state.t) if len(later) else h)
            state = system.enter_and_leave(state, tol)
        state = system.advance(state, h)
        step = system._plan(state, h)
        N, idx = len(sc.vehicles), range(1, len(sc.vehicles) + 1)
        assert len(step.unknown) == N
        F = system._first_guess(step) * 1.1
        _, pc = system._pass(step, F)
        bridge, vehicles = system._bridge_fmu, system._vehicle_fmus
        C = [bridge.get([f"{q}_dF_{i}_{l}" for i in idx for l in idx]).reshape(N, N) for q in ("du", "dud", "dudd")]
        S = np.array([v.get(["dp_c_du_1_1", "dp_c_dud_1_1", "dp_c_dudd_1_1"]) for v in vehicles])   # (N, 3)
        assert (np.abs(C[0] - np.diag(np.diag(C[0]))) > 0).any()                         # cross terms
        jacobian = sum(S[:, k, None] * C[k] for k in range(3)) - np.eye(N)
        F_new = F - np.linalg.solve(jacobian, pc - F)
        _, pc_new = system._pass(step, F_new, rollback=True)
        weight = float(system.weight.max())
        assert (pc_new > 0).all()                                   # every wheel loaded: affine
        assert np.abs(pc - F).max() / weight > 1e-2                # the guess was far off ...
        assert np.abs(pc_new - F_new).max() / weight < 1e-11       # ... one Newton step: rounding


@pytest.mark.parametrize("multi_axle", [False, True], ids=["three 2-DOF vehicles", "half car and truck"])
def test_newton_on_the_interface_matrices_takes_two_passes_a_step(multi_axle):
    """The default acceleration: with rigid contact the macro step is affine in the forces,
    so the Jacobian sum_k S_k C_k - I read after the first pass is exact and the second
    pass meets the tolerance: at most two passes a step (one where nothing is unknown),
    the residual at rounding, with several axles on the deck coupled through the deck and,
    for the half car and the truck, through their bodies.  IQN-ILS needs more."""
    from vbi_kernels.vehicle.presets import half_car, three_axle_truck

    sc = _convoy(paper_scenario(0.5, rough=True, recontact="no-impact"), "no-impact")
    if multi_axle:
        sc = Scenario(beam=sc.beam, vehicles=(half_car(), three_axle_truck(offset=9.0)), speed=sc.speed,
                      roughness=sc.roughness, n_modes=sc.n_modes, steps=sc.steps, recontact="no-impact")
    newton, iqn = solve_cosim(sc), solve_cosim(sc, acceleration="iqn-ils")
    stats = newton.extra["coupling"]
    assert stats["scheme"] == "implicit/newton" and stats["iterations_max"] == 2, stats
    assert stats["residual_max"] < 1e-13, stats
    assert iqn.extra["coupling"]["iterations_mean"] > stats["iterations_mean"] + 0.3
    assert newton.Dd == pytest.approx(iqn.Dd, rel=1e-9)
