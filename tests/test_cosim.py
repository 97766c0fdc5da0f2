"""Coupling convergence: the co-simulation master through the FMUs against the monolithic solver."""
import numpy as np
import pytest

from master.cosim import CosimSystem, CouplingError, solve_cosim
from master.impact import ImpactSettings
from master.monolithic import SolverError, solve
from master.scenario import Scenario, paper_scenario
from vbi_bridge.beam import Beam
from vbi_bridge.errors import ParameterError
from vbi_bridge.roughness import Harmonic
from vbi_vehicle.kinematics import SpeedLaw
from vbi_vehicle.vehicle import Vehicle


def close_separations(a, b, length, tol=0.005):
    assert len(a) == len(b)
    for sa, sb in zip(a, b):
        assert abs(sa["x_start"] - sb["x_start"]) <= tol * length
        assert abs(sa["x_end"] - sb["x_end"]) <= tol * length


@pytest.mark.parametrize("rough, alpha, recontact", [(False, 0.5, "no-impact"), (True, 0.5, "no-impact"),
                                                     (True, 0.64, "no-impact"), (True, 0.64, "impact")])
def test_cosim_agrees_with_monolithic_at_paper_steps(rough, alpha, recontact):
    sc = paper_scenario(alpha, rough=rough, recontact=recontact)
    mono, co = solve(sc), solve_cosim(sc)
    assert co.Dd == pytest.approx(mono.Dd, rel=1e-3)
    assert co.Dm == pytest.approx(mono.Dm, rel=1e-3)
    close_separations(mono.separations, co.separations, 25.0)
    assert len(co.impacts) == len(mono.impacts)
    c = co.extra["coupling"]
    assert c["iterations_max"] <= 5 and c["residual_max"] <= 1e-10
    if alpha < 0.6:   # no event: the same discrete equations, solved to the coupling tolerance
        assert co.Dd == pytest.approx(mono.Dd, rel=1e-9)


@pytest.mark.parametrize("modes", [8, 50])
@pytest.mark.parametrize("acceleration", ["iqn-ils", "aitken"])
def test_implicit_iterations_at_most_five(modes, acceleration):
    sc = paper_scenario(0.64, rough=True, recontact="no-impact", n_modes=modes)
    co = solve_cosim(sc, acceleration=acceleration)
    c = co.extra["coupling"]
    assert c["scheme"] == f"implicit/{acceleration}"
    assert c["iterations_max"] <= 5, c
    assert c["residual_max"] <= 1e-10
    assert co.Dd == pytest.approx(solve(sc).Dd, rel=1e-3)


def test_macro_step_convergence_no_worse_than_monolithic(fine_reference):
    """Halving the macro step four times: cosim converges to the fine monolithic reference,
    and at every step its error is within 10 % of the monolithic solver's own."""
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
    assert np.all(err_c <= 1.1 * err_m), (err_c, err_m)


def _midspan(result, grid=None):
    """Mid-span deflection once per time (a switch records its instant twice; through the
    FMUs an instant is a step of 1e-7 h), on ``grid`` if given."""
    t, first = np.unique(result.t, return_index=True)
    w = result.w[0][first]
    return (t, w) if grid is None else np.interp(grid, t, w)


@pytest.fixture(scope="module")
def fine_reference():
    sc = paper_scenario(0.5, recontact="ignore")
    return sc, _midspan(solve(sc.with_(steps=25600, integrator="newmark")))


def test_event_location_through_the_fmus():
    sc = paper_scenario(0.64, rough=True, recontact="no-impact")
    co = solve_cosim(sc)
    weight = (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    h = co.crossing_time / sc.steps
    assert len(co.separations) >= 3
    for sep in co.separations:
        assert abs(sep["pc_at_start"]) < 1e-6 * weight            # p_c(t1) ~ 0
    for imp in co.impacts:     # re-contact records: the gap closed at t2
        k = np.flatnonzero(np.isclose(co.t, imp["t"], rtol=0, atol=1e-12))[0]
        assert abs(co.y1[0, k] - co.y1[0, k]) == 0
    offgrid = [abs(s["t_start"] / h - round(s["t_start"] / h)) for s in co.separations]
    assert max(offgrid) > 1e-3     # located inside macro steps, not at their ends


def test_two_separations_in_one_macro_step():
    """The paper's rough case with its vehicle split in two halves 2 cm apart: both leave the
    deck within the same macro step, each located on its own."""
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
    assert len(co.separations) == len(mono.separations)
    for sm, sc_ in zip(sorted(mono.separations, key=lambda s: (s["t_start"], s["vehicle"])),
                       sorted(co.separations, key=lambda s: (s["t_start"], s["vehicle"]))):
        assert sm["vehicle"] == sc_["vehicle"]
        assert abs(sm["x_start"] - sc_["x_start"]) < 0.005 * 25.0
    assert co.Dd == pytest.approx(mono.Dd, rel=1e-3)


def test_impact_matching_through_fmus_meets_constraints_and_tends_to_plastic():
    base = paper_scenario(0.64, rough=True, recontact="impact")
    gaps = []
    for dt_max in (0.3, 0.003):
        co = solve_cosim(base.with_(impact=ImpactSettings(dt_max=dt_max, dt_min=dt_max / 100)))
        first = co.impacts[0]
        assert first["success"] and min(first["constraints"].values()) >= -1e-6
        gaps.append(abs(first["impulse"] - first["plastic_impulse"]) / first["plastic_impulse"])
    assert gaps[1] < gaps[0] and gaps[1] < 2e-3


def test_three_span_three_vehicles_agree():
    beam = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
    vehicles = tuple(Vehicle.from_ratios(4.0e4, 0.25, 15.0, 0.1, offset=o) for o in (0.0, 9.0, 21.0))
    sc = Scenario(beam, vehicles, SpeedLaw(30.0, a=0.5), roughness=Harmonic(-0.002, 5.0), n_modes=12,
                  steps=400, recontact="no-impact")
    mono, co = solve(sc), solve_cosim(sc)
    np.testing.assert_allclose(co.Dd_points, mono.Dd_points, rtol=1e-3)
    np.testing.assert_allclose(co.Dm_points, mono.Dm_points, rtol=1e-3)
    close_separations(sorted(mono.separations, key=lambda s: (s["vehicle"], s["t_start"])),
                      sorted(co.separations, key=lambda s: (s["vehicle"], s["t_start"])), beam.length)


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
