"""The monolithic solver against closed forms, the paper's statements and its own convergence."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from master.monolithic import CoupledSystem
from master.state import AHEAD, CONTACT, FLIGHT, GONE
from master.solver import solve
from master.scenario import Scenario, paper_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.model import Vehicle

# D_d of the closed-form moving-force series below, converged in modes (docs/readings.md, Reference values)
MOVING_FORCE_DD = {0.1: 1.0965, 0.3: 1.4105, 0.5: 1.7054, 0.6: 1.7311, 0.8: 1.6762}


def moving_force_deflection(x, t, P, l, EI, v, omega1, n_terms=200):
    """Undamped simply supported beam under a constant force P moving at v (Fryba's series)."""
    alpha = math.pi * v / (omega1 * l)
    j = np.arange(1, n_terms + 1)[:, None]
    terms = np.sin(j * math.pi * x / l) * (np.sin(j * math.pi * v * t / l) - alpha / j * np.sin(j**2 * omega1 * t)) \
        / (j**2 * (j**2 - alpha**2))
    return -2 * P * l**3 / (math.pi**4 * EI) * terms.sum(0)


@pytest.mark.parametrize("alpha", sorted(MOVING_FORCE_DD))
def test_kappa_to_zero_gives_moving_force_at_paper_steps(alpha):
    result = solve(paper_scenario(alpha, kappa=1e-7, recontact="ignore"))
    assert result.Dd == pytest.approx(MOVING_FORCE_DD[alpha], rel=5e-3)


@pytest.mark.parametrize("alpha", [0.3, 0.6])
def test_kappa_to_zero_gives_moving_force_at_fine_steps(alpha):
    result = solve(paper_scenario(alpha, kappa=1e-7, recontact="ignore", steps=3000, integrator="newmark"))
    assert result.Dd == pytest.approx(MOVING_FORCE_DD[alpha], rel=1e-3)


def test_moving_force_history_matches_series():
    """The whole mid-span history, not only its peak, against the closed-form series."""
    sc = paper_scenario(0.5, kappa=1e-7, recontact="ignore", steps=2000, integrator="newmark", n_modes=8)
    r = solve(sc)
    l, EI = sc.beam.spans[0], sc.beam.EI[0]
    omega1 = math.pi**2 * math.sqrt(EI / (sc.beam.rhoA[0] * l**4))
    P = (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    exact = moving_force_deflection(l / 2, r.t, P, l, EI, sc.speed.v0, omega1, n_terms=8)
    assert np.max(np.abs(r.w[0] - exact)) < 2e-4 * np.max(np.abs(exact))


def midspan_on_grid(result):
    """Mid-span deflection once per time (a switch records its instant twice)."""
    _, first = np.unique(result.t, return_index=True)
    return result.w[0][first]


@pytest.fixture(scope="module")
def fine_paper_reference():
    """Mid-span deflection of the smooth paper case at alpha = 0.5 with 25,600 Newmark steps."""
    sc = paper_scenario(0.5, recontact="ignore")
    return sc, midspan_on_grid(solve(sc.with_(steps=25600, integrator="newmark")))


@pytest.mark.parametrize("integrator", ["wilson", "newmark"])
def test_convergence_order_two_on_paper_case(integrator, fine_paper_reference):
    """Max error of the mid-span history on the 1600-step grid, fitted over three halvings.
    (Coarser grids are pre-asymptotic: with 8 modes the 7th has omega_7 h = 1.5 at 200 steps
    and its phase error accumulates over ~300 rad during the crossing.)"""
    sc, ref = fine_paper_reference
    counts = np.array([1600, 3200, 6400])
    err = [np.max(np.abs(midspan_on_grid(solve(sc.with_(steps=int(n), integrator=integrator)))[:: n // 1600]
                         - ref[:: 25600 // 1600])) for n in counts]
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.85 < order < 2.15, (order, err)


def test_smooth_bridge_never_separates():
    for alpha in np.arange(0.1, 1.01, 0.1):
        r = solve(paper_scenario(float(alpha), recontact="no-impact"))
        assert r.separations == [], alpha
        assert r.min_contact_force_ratio > 0


@pytest.mark.parametrize("alpha, separates", [(0.3, False), (0.55, False), (0.65, True), (0.7, True), (0.75, True)])
def test_rough_bridge_separation_as_the_paper_says(alpha, separates):
    r = solve(paper_scenario(alpha, rough=True, recontact="no-impact"))
    assert bool(r.separations) is separates
    if separates:   # the contact force never turns tensile once separation is allowed
        assert r.min_contact_force_ratio > -1e-6
    else:
        assert r.min_contact_force_ratio > 0


def test_separation_found_inside_step_with_continuous_accelerations():
    sc = paper_scenario(0.64, rough=True, recontact="no-impact")
    r = solve(sc)
    g = sc.g
    assert len(r.separations) >= 2
    for sep in r.separations:
        assert abs(sep["pc_at_start"]) < 1e-6 * (sc.vehicles[0].M1 + sc.vehicles[0].M2) * g
        assert abs(sep["accel_jump_y1"]) < 1e-3 * g and abs(sep["accel_jump_y2"]) < 1e-3 * g
    # located inside steps: separation times are not on the time grid
    h = r.crossing_time / sc.steps
    offgrid = [abs(sep["t_start"] / h - round(sep["t_start"] / h)) for sep in r.separations]
    assert max(offgrid) > 1e-3


def test_ignore_allows_tension_and_others_do_not():
    ignore = solve(paper_scenario(0.64, rough=True, recontact="ignore"))
    assert ignore.min_contact_force_ratio < -0.1
    assert ignore.separations == [] and ignore.impacts == []


# test_recontact_gap_closes_at_located_time and test_impact_matching_meets_constraints_and_tends_to_plastic
# are in tests/test_impact_checks.py: they rebuild the deck surface and eqs. 67-73 from the
# recorded histories there, independently of the solver's own constraint values.


def test_plastic_impact_conserves_momentum_and_loses_half_mu_dv2():
    """J = mu (u' - y1'), modal momenta balance, and the kinetic energy lost is
    mu/2 (a^2 - c^2), a = w' - y1' the material approach velocity, c = v (w_x + r') the
    convective part of u'; with c = 0 that is mu/2 (u' - y1')^2 (docs/readings.md, Impact)."""
    sc = paper_scenario(0.64, rough=True, recontact="plastic")
    system = CoupledSystem(sc.bridge(), sc.linear_fleet(), sc.speed, sc.g)
    state = system.enter_and_leave(system.initial_state(), 1e-12)
    for _ in range(60):
        state = system.advance(state, 1e-3)
    rng = np.random.default_rng(1)
    state = state.with_axle(0, mode=FLIGHT, F=0.0)
    state = system.instant(replace(state, qd=rng.normal(size=state.qd.shape) * 1e-3))
    state = state.with_axle(0, y1d=float(state.ud[0]) - 0.05)
    J, wheels, dqd = system.plastic_impulses(state, 0)
    M1, m = sc.vehicles[0].M1, system.bridge.modes.mass
    phi = system.bridge.modes.shapes(system.positions(state.t)[[0]], (0,))[0][:, 0]
    y1d_after = state.y1d[0] + J[0] / M1
    qd_after = state.qd + dqd
    np.testing.assert_allclose(m * dqd, -phi * J[0], rtol=1e-12)          # modal momentum balance
    assert y1d_after == pytest.approx(phi @ qd_after + (state.ud[0] - phi @ state.qd), rel=1e-12)
    ke = lambda y1d, qd: 0.5 * M1 * y1d**2 + 0.5 * np.sum(m * qd**2)      # noqa: E731
    mu = 1.0 / (1.0 / M1 + np.sum(phi**2 / m))
    dv = state.ud[0] - state.y1d[0]
    a, c = phi @ state.qd - state.y1d[0], state.ud[0] - phi @ state.qd
    assert abs(c) > 1e-3 * abs(a)      # the convective part matters here
    assert ke(state.y1d[0], state.qd) - ke(y1d_after, qd_after) == pytest.approx(0.5 * mu * (a**2 - c**2), rel=1e-9)
    assert J[0] == pytest.approx(mu * dv, rel=1e-12)


def test_impact_velocity_change_is_the_impulse_response():
    """Fig. 12's velocity jump: the deck takes the pulse's impulse at the wheel,
    dw'(x) = -sum_j Phi_j(x) Phi_j(x2) I / m_j (up to the deck's own motion during dt)."""
    sc = paper_scenario(0.64, rough=True, recontact="impact")
    r = solve(sc)
    modes = sc.bridge().modes
    for imp in r.impacts:
        vel = imp["velocity"]
        phi_x = modes.shapes(np.asarray(vel["x"]), (0,))[0]
        phi_0 = modes.shapes(np.array([imp["x"]]), (0,))[0][:, 0]
        expected = -(phi_x.T @ (phi_0 * imp["impulse"] / modes.mass))
        change = vel["after"] - vel["before"]
        assert np.max(np.abs(change - expected)) < 0.05 * np.max(np.abs(expected))
        assert np.max(np.abs(change)) > 0.05 * np.max(np.abs(vel["before"]))


def test_three_span_moving_forces_match_direct_modal_integration():
    """Vehicles that act as moving forces (1 kg wheels, bodies on a very soft suspension) on a
    3-span bridge: the solver's bridge equals the moving-force modal ODE solved by scipy."""
    from scipy.integrate import solve_ivp
    from vbi_kernels.bridge.modes import modal_basis

    beam = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
    vehicles = tuple(Vehicle(M1=1.0, M2=2e4, k=2e4 * 0.05**2, c=0.0, offset=o) for o in (0.0, 15.0, 35.0))
    speed = SpeedLaw(30.0)
    sc = Scenario(beam, vehicles, speed, n_modes=10, steps=8000, recontact="ignore", integrator="newmark")
    r = solve(sc)
    modes = modal_basis(beam, 10)
    P = np.array([(v.M1 + v.M2) * sc.g for v in vehicles])
    offsets = np.array([v.offset for v in vehicles])

    def rhs(t, z):
        q, qd = z[:10], z[10:]
        x = speed.position(t, offsets)
        on = (x >= 0) & (x <= beam.length)
        f = -(modes.shapes(np.clip(x, 0, beam.length), (0,))[0] @ (P * on))
        return np.concatenate([qd, (f - modes.stiffness * q) / modes.mass])

    t, first = np.unique(r.t, return_index=True)   # a switch records its instant twice
    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(20), t_eval=t, rtol=1e-10, atol=1e-12, max_step=t[-1] / 2000)
    phi_mid = modes.shapes(np.asarray(sc.monitors), (0,))[0]
    w_ref = phi_mid.T @ sol.y[:10]
    assert np.max(np.abs(r.w[:, first] - w_ref)) < 3e-3 * np.max(np.abs(w_ref))  # 2nd-order error of 8000 steps


def moving_oscillators_reference(beam, vehicles, v0, acc, n_modes, t_eval, g):
    """Vehicles in rigid contact on a smooth deck (moving sprung masses on the modal bridge)
    integrated by scipy, one piece between consecutive entry and exit times:

        (m + sum_s M1 Phi_s Phi_s^T) q'' = -K q - sum_s Phi_s [(M1+M2) g + M1 b_s + M2 y2''_s],
        M2 y2''_s = -k (y2_s - u_s) - c (y2'_s - u'_s),
        u_s = Phi_s q, u'_s = Phi_s q' + v Phi'_s q, b_s = 2 v Phi'_s q' + (v^2 Phi''_s + a Phi'_s) q,

    a vehicle entering in static equilibrium (y2 = u = 0 at the support, y2' = 0).
    Entry and exit times from the closed form of x(t) = v0 t + a t^2 / 2 - offset.
    Returns (modes, q (n, K), entry times, exit times)."""
    from scipy.integrate import solve_ivp
    from vbi_kernels.bridge.modes import modal_basis

    modes = modal_basis(beam, n_modes)
    m, K, n, L = modes.mass, modes.stiffness, n_modes, beam.length
    off = np.array([v.offset for v in vehicles])
    M1, M2, k, c = (np.array([getattr(v, name) for v in vehicles]) for name in ("M1", "M2", "k", "c"))
    t_in = (-v0 + np.sqrt(v0**2 + 2 * acc * off)) / acc
    t_out = (-v0 + np.sqrt(v0**2 + 2 * acc * (off + L))) / acc
    N = len(vehicles)

    def rhs(t, z, on):
        q, qd, y2, y2d = z[:n], z[n:2 * n], z[2 * n:2 * n + N], z[2 * n + N:]
        x, v = v0 * t + 0.5 * acc * t * t - off, v0 + acc * t
        ph, ph1, ph2 = modes.shapes(np.clip(x, 0.0, L), (0, 1, 2))
        A, f, y2dd = np.diag(m), -K * q, np.zeros(N)
        for s in on:
            p, p1, p2 = ph[:, s], ph1[:, s], ph2[:, s]
            u, ud = p @ q, p @ qd + v * (p1 @ q)
            y2dd[s] = (-k[s] * (y2[s] - u) - c[s] * (y2d[s] - ud)) / M2[s]
            A = A + M1[s] * np.outer(p, p)
            f = f - p * ((M1[s] + M2[s]) * g + M1[s] * (2 * v * (p1 @ qd) + (v * v * p2 + acc * p1) @ q)
                         + M2[s] * y2dd[s])
        return np.concatenate([qd, np.linalg.solve(A, f), y2d, y2dd])

    edges = np.unique(np.concatenate([[t_eval[0]], t_in, t_out]))
    z, q = np.zeros(2 * n + 2 * N), np.zeros((n, len(t_eval)))
    for a, b in zip(edges[:-1], edges[1:]):
        on = [s for s in range(N) if t_in[s] <= a + 1e-12 and t_out[s] >= b - 1e-12]
        sel = (t_eval >= a) & (t_eval <= b)
        sol = solve_ivp(rhs, (a, b), z, args=(on,), t_eval=np.concatenate([t_eval[sel], [b]]),
                        rtol=1e-10, atol=1e-13, method="DOP853")
        q[:, sel] = sol.y[:n, :-1]
        z = sol.y[:, -1]
    return modes, q, t_in, t_out


def test_convoy_enters_and_leaves_in_order():
    """Two accelerating vehicles on a two-span bridge: each comes on and goes off at the
    closed-form times of its offset, the rows run in time order, and the deflections equal
    scipy's integration of the moving sprung masses (2 modes, so that 3200 Newmark steps
    resolve both: error 2.7e-3, second order)."""
    beam = Beam.uniform((20.0, 20.0), 5e10, 1e4)
    offsets = (0.0, 12.0)
    vehicles = tuple(Vehicle(M1=5e3, M2=2e4, k=2e4 * 40.0, c=2e3, offset=o) for o in offsets)
    v0, acc = 20.0, 1.0
    sc = Scenario(beam, vehicles, SpeedLaw(v0, a=acc), recontact="no-impact", n_modes=2, steps=3200,
                  integrator="newmark")
    r = solve(sc)
    assert np.all(np.diff(r.t) >= 0.0)                       # rows in time order
    assert r.separations == [] and r.min_contact_force_ratio > 0
    t, first = np.unique(r.t, return_index=True)
    modes, q_ref, t_in, t_out = moving_oscillators_reference(beam, vehicles, v0, acc, 2, t, sc.g)
    assert t_in[0] == 0.0 and t_in[1] == pytest.approx(-20.0 + math.sqrt(424.0), rel=1e-15)
    assert t_out[0] == pytest.approx(-20.0 + math.sqrt(480.0)) and t_out[1] == pytest.approx(-20.0 + math.sqrt(504.0))
    assert t_in[1] < t_out[0]                                 # both on the bridge for a while
    for s in range(2):
        on = np.flatnonzero(r.mode[s] == CONTACT)
        enter, leave = on[0], np.flatnonzero(r.mode[s] == GONE)[0]
        assert r.t[enter] == pytest.approx(t_in[s], abs=1e-12)
        assert r.t[leave] == pytest.approx(t_out[s], abs=1e-12) and r.t[on[-1]] == r.t[leave]
        assert np.all(r.mode[s, :enter] == AHEAD) and np.all(r.mode[s, leave:] == GONE)
        assert np.all(r.mode[s, enter:leave] == CONTACT)
        np.testing.assert_allclose(r.x[s], v0 * r.t + 0.5 * acc * r.t**2 - offsets[s], rtol=0, atol=1e-12)
        assert r.x[s, enter] == pytest.approx(0.0, abs=1e-9) and r.x[s, on[-1]] == pytest.approx(40.0, abs=1e-9)
    # the second vehicle's entry and the first's exit are recorded instants on both sides
    for s, tt in ((1, t_in[1]), (0, t_out[0])):
        assert np.sum(np.abs(r.t - tt) < 1e-12) == 2
    assert r.t[-1] == pytest.approx(r.crossing_time) and r.crossing_time == pytest.approx(t_out[1])
    w_ref = modes.shapes(np.asarray(sc.monitors), (0,))[0].T @ q_ref
    err = np.max(np.abs(r.w[:, first] - w_ref)) / np.max(np.abs(w_ref))
    assert err < 5e-3, err
    # the D factors' numerator is the largest downward deflection of the reference
    np.testing.assert_allclose(r.Dd_points * r.static_w, (-w_ref).max(axis=1), rtol=5e-3)


def test_free_vibration_after_exit_conserves_energy_with_newmark():
    """After the vehicle leaves, the undamped bridge vibrates freely; the trapezoidal rule
    conserves the modal energy of a linear undamped system exactly."""
    sc = paper_scenario(0.5, recontact="no-impact", integrator="newmark", free_time=0.5)
    system = CoupledSystem(sc.bridge(), sc.linear_fleet(), sc.speed, sc.g)
    r = solve(sc)
    assert r.t[-1] == pytest.approx(r.crossing_time + 0.5, rel=1e-9)
    after = r.t > r.crossing_time
    assert np.all(r.mode[0, after] == GONE) and np.ptp(r.w[0, after]) > 0
    # D factors count only the crossing
    assert r.Dd == pytest.approx(solve(sc.with_(free_time=0.0)).Dd, rel=1e-12)
    # the free phase's step: modal energy constant
    rng = np.random.default_rng(0)
    state = replace(system.initial_state(), q=rng.normal(size=8) * 1e-3, qd=rng.normal(size=8) * 1e-2,
                    mode=np.array([GONE]))
    state = system.instant(state)
    modes = system.bridge.modes
    energy = lambda st: 0.5 * np.sum(modes.mass * st.qd**2 + modes.stiffness * st.q**2)  # noqa: E731
    e0 = energy(state)
    for _ in range(500):
        state = system.advance(state, 1e-3)
    assert energy(state) == pytest.approx(e0, rel=1e-12)


def test_per_vehicle_treatment_and_writers(tmp_path):
    beam = Beam.uniform((25.0,), 5e10, 1e4)
    from vbi_kernels.bridge.roughness import Harmonic
    vehicles = tuple(Vehicle.from_ratios(6e4, 0.25, 12.0, 0.125, offset=o) for o in (0.0, 10.0))
    sc = Scenario(beam, vehicles, SpeedLaw(60.0), roughness=Harmonic(-0.006, 2.5),
                  recontact=("ignore", "no-impact"), steps=400)
    r = solve(sc)
    weight = 6e4 * sc.g
    # the 'no-impact' vehicle separates, also after its entry, and never pulls on the deck
    seps = [sep for sep in r.separations if sep["vehicle"] == 1]
    entry = 10.0 / 60.0
    later = [sep for sep in seps if sep["t_start"] > entry + 0.05]
    assert len(later) >= 3 and sum(sep["t_end"] < r.crossing_time for sep in later) >= 2  # and re-contacts
    assert all(abs(sep["pc_at_start"]) < 1e-6 * weight for sep in later)   # located where p_c = 0
    assert np.any(r.mode[1] == FLIGHT)
    in_contact = r.mode[1] == CONTACT
    assert r.pc[1, in_contact].min() > -1e-6 * weight
    # the 'ignore' vehicle carries tension and never leaves the deck
    assert all(sep["vehicle"] == 1 for sep in r.separations)
    assert r.pc[0, r.mode[0] == CONTACT].min() < -0.3 * weight
    assert np.all(np.isin(r.mode[0], (AHEAD, CONTACT, GONE)))
    assert r.min_contact_force_ratio < -0.3
    r.write_csv(tmp_path / "h.csv")
    table = np.genfromtxt(tmp_path / "h.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(table["t"], r.t)
    np.testing.assert_array_equal(table["pc_1"], r.pc[1])
    np.testing.assert_array_equal(table["mode_1"], r.mode[1])
    data = json.loads(json.dumps(r.summary()))
    assert data["Dd"] == r.Dd and data["n_steps"] == r.n_steps
    with pytest.raises(ValueError):
        sc.with_(recontact=("ignore",) * 3)
