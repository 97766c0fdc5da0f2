"""Multi-axle vehicles through the monolithic solver (master.monolithic with LinearFleet):
the quarter car keeps its numbers, a decoupled half car is two quarter cars, a coupled
half car converges to an ODE integration of the assembled equations, the static
reference is the influence line, and per-axle events and impacts."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from master.scenario import Scenario, paper_scenario
from master.solver import solve
from master.state import AHEAD, CONTACT, FLIGHT, GONE
from vbi_cosim.cli import main
from vbi_cosim.figures import draw_axle_forces
from vbi_cosim.scenario_file import load_scenario, solve_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.bridge.roughness import Harmonic
from vbi_kernels.vehicle.kinematics import SpeedLaw
from vbi_kernels.vehicle.linear_impact import plastic_impact
from vbi_kernels.vehicle.model import Vehicle
from vbi_kernels.vehicle.presets import half_car, three_axle_truck
from vbi_kernels.vehicle.tyre import Tyre

from test_linear_phases import decoupled_half_car

L, EI, RHOA = 25.0, 5.0e10, 1.0e4


def paper_beam_scenario(vehicles, alpha, **kw):
    """The paper's 25 m span crossed at the speed parameter alpha by ``vehicles``."""
    base = paper_scenario(alpha)
    return Scenario(base.beam, tuple(vehicles), base.speed, **kw)


# -- the paper's quarter car keeps today's numbers ------------------------------------------
#: made by the 2-DOF vehicle code of revision 851905c (phases.contact_step / free_step in
#: master.monolithic), before the vehicles became LinearVehicles: paper_scenario(0.65,
#: rough=True, recontact=...) by master.solver.solve; (t_start, t_end) and (t, impulse)
QUARTER_CAR_NUMBERS = {
    'impact': dict(
        Dd=1.6464684791854176, Dm=1.386819028273414, ratio=0.0,
        separations=[(0.05540951917122546, 0.058234872303114034), (0.096269851369835, 0.09856450739568766), (0.1253181681807264, 0.12938469618970772), (0.13503864845482708, 0.13687741219561098)],
        impacts=[(0.058234872303114034, 188.48832638785876), (0.09856450739568766, 275.17246192945083), (0.12938469618970772, 1084.3527142640492)]),
    'plastic': dict(
        Dd=1.646463464323323, Dm=1.3864661322054759, ratio=0.0,
        separations=[(0.05540951917122546, 0.058234872303114034), (0.09627134121746551, 0.0985613811516759), (0.12532373063913846, 0.12937343282443622), (0.13503864310887245, 0.13687741219561098)],
        impacts=[(0.058234872303114034, 186.15295351752997), (0.0985613811516759, 269.42084861049227), (0.12937343282443622, 1064.1537961047688)]),
    'no-impact': dict(
        Dd=1.6325700387933737, Dm=1.3690256489170207, ratio=0.0,
        separations=[(0.05540951917122546, 0.058234872303114034), (0.06744659974164403, 0.06840688540405596), (0.09628647692274629, 0.09847762176752455), (0.12538047997326737, 0.12933183900739462), (0.1350059423396504, 0.13687741219561098)],
        impacts=[]),
}


def test_the_quarter_car_keeps_its_numbers():
    """The 2-DOF vehicle now runs as a LinearVehicle through linear_phases; the numbers the
    2-DOF code gave before (QUARTER_CAR_NUMBERS, made by it) are kept to
    1e-12, except the impact matching's impulses: SLSQP's finite differences lift
    rounding to ~1e-10 there."""
    for treatment, expected in QUARTER_CAR_NUMBERS.items():
        r = solve(paper_scenario(0.65, rough=True, recontact=treatment))
        assert r.Dd == pytest.approx(expected["Dd"], rel=1e-12), treatment
        assert r.Dm == pytest.approx(expected["Dm"], rel=1e-12), treatment
        assert r.min_contact_force_ratio == pytest.approx(expected["ratio"], rel=1e-12, abs=1e-15)
        np.testing.assert_allclose([[s["t_start"], s["t_end"]] for s in r.separations],
                                   np.array(expected["separations"]).reshape(-1, 2), rtol=1e-12)
        impacts = np.array(expected["impacts"]).reshape(-1, 2)
        got = np.array([[i["t"], i.get("impulse") or 0.0] for i in r.impacts]).reshape(-1, 2)
        np.testing.assert_allclose(got[:, 0], impacts[:, 0], rtol=1e-12)
        np.testing.assert_allclose(got[:, 1], impacts[:, 1], rtol=1e-12 if treatment == "plastic" else 1e-8)
        assert all(s["axle"] == 0 and s["vehicle"] == 0 for s in r.separations)


# -- a decoupled half car is two quarter cars ----------------------------------------------
@pytest.mark.parametrize("treatment", ["plastic", "no-impact"])
def test_a_decoupled_half_car_is_two_quarter_cars(treatment):
    """Pitch inertia m a b: the two suspension points move independently, so crossing the
    rough deck the half car is two 2-DOF vehicles a wheelbase apart, axle for axle, also
    through separations and re-contacts."""
    vehicle, quarters, a, b = decoupled_half_car()
    twins = [Vehicle(M1=q.M1[0], M2=q.M2[0], k=q.k[0], c=q.c[0], offset=o) for q, o in zip(quarters, (0.0, a + b))]
    common = dict(roughness=Harmonic(-0.004, 2.5), recontact=treatment, steps=300)
    half = solve(paper_beam_scenario([vehicle], 0.5, **common))
    pair = solve(paper_beam_scenario(twins, 0.5, **common))
    assert len(half.separations) >= 2 and {s["axle"] for s in half.separations} == {0, 1}
    assert [(s["vehicle"], s["axle"]) for s in pair.separations] != [(s["vehicle"], s["axle"]) for s in half.separations]
    np.testing.assert_allclose([s["t_start"] for s in half.separations], [s["t_start"] for s in pair.separations],
                               rtol=1e-9)
    assert [s["axle"] for s in half.separations] == [s["vehicle"] for s in pair.separations]
    assert [i["axle"] for i in half.impacts] == [i["vehicle"] for i in pair.impacts]
    np.testing.assert_allclose([i["impulse"] or 0.0 for i in half.impacts], [i["impulse"] or 0.0 for i in pair.impacts],
                               rtol=1e-8)
    # the histories at the step ends (where several rows share a time, an event's rounding
    # may record a graze of p ~ 1e-9 N on one side and not the other: the last row is taken)
    grid = half.t[0] + np.arange(1, 300) * (half.crossing_time / 300)
    rows = [[int(np.flatnonzero(np.isclose(r.t, t, rtol=0, atol=1e-12))[-1]) for t in grid] for r in (half, pair)]
    scale = np.abs(pair.pc).max()
    # off the bridge the half car's axle carries its road force, the 2-DOF vehicle 0 ...
    on = (pair.mode[:, rows[1]] != AHEAD) & (pair.mode[:, rows[1]] != GONE)
    assert np.all(half.mode[:, rows[0]] == pair.mode[:, rows[1]])
    assert np.max(np.abs(np.where(on, half.pc[:, rows[0]] - pair.pc[:, rows[1]], 0.0))) < 1e-7 * scale
    # (and past the far end it rides the road, the 2-DOF vehicle is no longer stepped)
    assert np.max(np.abs(np.where(on, half.y1[:, rows[0]] - pair.y1[:, rows[1]], 0.0))) < 1e-7 * np.abs(pair.y1).max()
    assert half.Dd == pytest.approx(pair.Dd, rel=1e-9)


def test_a_decoupled_half_car_on_tyres_is_two_quarter_cars():
    """Compliant contact: each axle on its own tyre, lifting off by itself; the decoupled half
    car and its two quarter cars give the same forces and tyre separations (measured 3e-14)."""
    vehicle, quarters, a, b = decoupled_half_car()
    twins = [Vehicle(M1=q.M1[0], M2=q.M2[0], k=q.k[0], c=q.c[0], offset=o) for q, o in zip(quarters, (0.0, a + b))]
    common = dict(roughness=Harmonic(-0.008, 2.5), steps=600, contact="compliant", tyre=Tyre("linear", 5.0e7, 2.0e3))
    half = solve(paper_beam_scenario([vehicle], 0.5, **common))
    pair = solve(paper_beam_scenario(twins, 0.5, **common))
    assert {s["axle"] for s in half.separations} == {0, 1}
    assert [(s["axle"], s["t_start"]) for s in half.separations] == [(s["vehicle"], s["t_start"]) for s in pair.separations]
    on = (pair.mode != AHEAD) & (pair.mode != GONE)
    assert half.t.shape == pair.t.shape and np.all(half.mode == pair.mode)
    assert np.max(np.abs(np.where(on, half.pc - pair.pc, 0.0))) < 1e-12 * np.abs(pair.pc).max()
    assert half.Dd == pytest.approx(pair.Dd, rel=1e-12)


# -- one wheel flies while the other keeps contact -------------------------------------------
def test_one_axle_flies_while_the_other_keeps_contact():
    """On a rough deck the half car's front axle separates alone; its separation record
    names vehicle and axle; the plastic impact's energy loss is the closed form of
    linear_impact.plastic_impact (the held axle kept on the deck by the deck's mobility)."""
    sc = paper_beam_scenario([half_car()], 0.5, roughness=Harmonic(-0.004, 2.5), recontact="plastic", steps=400)
    r = solve(sc)
    alone = (r.mode[0] == FLIGHT) & (r.mode[1] == CONTACT)
    assert alone.any()
    assert all(set(s) >= {"vehicle", "axle", "t_start", "t_end"} for s in r.separations)
    assert r.impacts and all(i["vehicle"] == 0 for i in r.impacts)
    # the first impact of one axle with the other held on the deck, redone by the kernel
    system = sc.system()
    def row(imp):                                         # the row just before the impact
        return int(np.flatnonzero(r.t == imp["t"])[0])

    held = [i for i in r.impacts if r.mode[1 - i["axle"], row(i)] == CONTACT]
    assert held
    imp = held[0]
    k, s, other = row(imp), imp["axle"], 1 - imp["axle"]
    x = system.positions(imp["t"])
    mobility = system.bridge.mobility_matrix(x)
    qd = np.empty(4)
    vehicle = sc.vehicles[0]
    qd[list(vehicle.axle_dofs)] = r.y1d[:, k]
    qd[list(vehicle.body_dofs)] = r.y2d[:, k]
    u_rate = system.bridge.surface(r.q[:, k], r.qd[:, k], np.zeros_like(r.q[:, k]), x, sc.speed.v0, 0.0)[1]
    convective = u_rate - system.bridge.velocity_field(r.qd[:, k], x)
    kernel = plastic_impact(vehicle, qd, [s], [other], u_rate, mobility, convective)
    assert imp["impulse"] == pytest.approx(kernel.J[s], rel=1e-9)
    assert imp["energy_loss"] == pytest.approx(kernel.energy_lost, rel=1e-9)


# -- a coupled half car against an ODE integration of the assembled equations ----------------
def half_car_reference(vehicle, v, n_modes, t_eval):
    """Midspan deflection and axle forces of ``vehicle`` crossing the smooth simple span at v,
    every axle riding the deck (or the flat road off it), by solve_ivp (DOP853) on
    (modal + body) ODEs built here from closed forms: shapes sin(j pi x / L), modal masses
    rho A L / 2, axle accelerations u'' = Phi q'' + 2 v Phi' q' + v^2 Phi'' q."""
    j = np.arange(1, n_modes + 1)
    kj = j * math.pi / L
    m_modal = np.full(n_modes, RHOA * L / 2)
    k_modal = m_modal * kj**4 * EI / RHOA
    M, C, K = vehicle.M, vehicle.C, vehicle.K
    axles, bodies = list(vehicle.axle_dofs), list(vehicle.body_dofs)
    W = vehicle.static_loads(9.81)
    offsets = vehicle.positions
    n, nb = n_modes, len(bodies)

    def parts(t, Y):
        q, qd, z, zd = Y[:n], Y[n:2 * n], Y[2 * n:2 * n + nb], Y[2 * n + nb:]
        x = v * t - offsets
        on = (x >= 0) & (x <= L)
        phi = np.where(on[:, None], np.sin(np.outer(x, kj)), 0.0)
        phi1 = np.where(on[:, None], kj * np.cos(np.outer(x, kj)), 0.0)
        phi2 = np.where(on[:, None], -kj**2 * np.sin(np.outer(x, kj)), 0.0)
        y, yd = phi @ q, phi @ qd + v * phi1 @ q
        g = 2 * v * phi1 @ qd + v * v * phi2 @ q          # y'' = phi q'' + g
        rest = C[np.ix_(axles, bodies)] @ zd + C[np.ix_(axles, axles)] @ yd + K[np.ix_(axles, bodies)] @ z \
            + K[np.ix_(axles, axles)] @ y
        m_axle = np.diag(M)[axles]
        A = np.diag(m_modal) + phi.T @ (m_axle[:, None] * phi)
        qdd = np.linalg.solve(A, -k_modal * q - phi.T @ (W + m_axle * g + rest))
        ydd = phi @ qdd + g
        p = W + m_axle * ydd + rest
        zdd = -np.linalg.solve(M[np.ix_(bodies, bodies)], C[np.ix_(bodies, bodies)] @ zd + C[np.ix_(bodies, axles)] @ yd
                               + K[np.ix_(bodies, bodies)] @ z + K[np.ix_(bodies, axles)] @ y)
        return qd, qdd, zd, zdd, p, np.sin(kj * L / 2) @ q

    def rhs(t, Y):
        qd, qdd, zd, zdd, _, _ = parts(t, Y)
        return np.concatenate([qd, qdd, zd, zdd])

    breaks = np.unique(np.concatenate([[0.0], offsets / v, (L + offsets) / v, [t_eval[-1]]]))
    Y = np.zeros(2 * n + 2 * nb)
    w, p = np.empty(len(t_eval)), np.empty((len(axles), len(t_eval)))
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        inside = (t_eval >= t0) & (t_eval <= t1)
        sol = solve_ivp(rhs, (t0, t1), Y, method="DOP853", rtol=1e-11, atol=1e-14, dense_output=True)
        for i in np.flatnonzero(inside):
            _, _, _, _, p[:, i], w[i] = parts(t_eval[i], sol.sol(t_eval[i]))
        Y = sol.y[:, -1]
    return w, p


@pytest.mark.parametrize("integrator", ["newmark", "wilson"])
def test_a_coupled_half_car_converges_to_the_ode_reference(integrator):
    """Smooth deck, pitch coupled (the half-car preset): the monolithic solver's midspan
    deflection approaches the ODE reference at second order, the axle forces too."""
    vehicle = half_car()
    sc0 = paper_beam_scenario([vehicle], 0.25, n_modes=4, integrator=integrator)
    v = sc0.speed.v0
    errors = []
    for steps in (400, 800, 1600):
        r = solve(sc0.with_(steps=steps))
        t, first = np.unique(r.t, return_index=True)
        w_ref, p_ref = half_car_reference(vehicle, v, 4, t)
        on = (r.mode[:, first] == CONTACT)
        ew = np.max(np.abs(r.w[0, first] - w_ref)) / np.abs(w_ref).max()
        ep = np.max(np.abs(np.where(on, r.pc[:, first] - p_ref, 0.0))) / vehicle.weight()
        errors.append((ew, ep))
    (w1, p1), (w2, p2), (w3, p3) = errors
    # measured: deflection 1.1e-3, 3.1e-4, 7.8e-5 (Newmark), 1.7e-3, 6.4e-4, 1.7e-4 (Wilson);
    # the axle forces, kinked at every axle's entry and exit, converge more slowly
    assert math.log2(w2 / w3) > 1.7 and w3 < 3e-4, errors
    assert p3 < p2 < p1 and p3 < 6e-4, errors


# -- static axle loads and the static reference ----------------------------------------------
def test_static_reference_is_the_influence_line_of_the_axle_loads():
    """D_d's denominator for a three-load vehicle: the lowest static midspan deflection over
    the recorded instants under the static axle loads, each load by the closed-form
    influence line of a simple span, P b x (L^2 - b^2 - x^2) / (6 EI L)."""
    truck = three_axle_truck()
    sc = paper_beam_scenario([truck], 0.2, steps=200)
    r = solve(sc)
    W = truck.static_loads(sc.g)

    def deflection(xs, x=L / 2):        # downward, m
        total = 0.0
        for P, xi in zip(W, xs):
            if 0.0 <= xi <= L:
                a_, b_ = (xi, L - xi) if x <= xi else (L - xi, xi)
                xx = x if x <= xi else L - x
                total += P * b_ * xx * (L**2 - b_**2 - xx**2) / (6 * EI * L)
        return total

    # the instants the solver considers: its rows, and each axle standing on the midspan
    times = np.concatenate([r.t, (L / 2 + truck.positions) / sc.speed.v0])
    expected = max(deflection(sc.speed.position(t, truck.positions)) for t in times if t <= r.crossing_time)
    assert r.static_w[0] == pytest.approx(expected, rel=1e-10)
    assert r.Dd == pytest.approx(-r.w[0][r.t <= r.crossing_time].min() / expected, rel=1e-10)


def test_a_vehicle_longer_than_the_bridge_crosses():
    """A short span under a long vehicle: the front axle leaves before the rear one enters;
    the vehicle is stepped throughout, its axles on the road before and after."""
    beam = Beam.uniform([4.0], EI, RHOA)
    sc = Scenario(beam, (half_car(),), SpeedLaw(10.0), steps=200)
    r = solve(sc)
    assert np.isfinite(r.Dd) and r.Dd > 0
    assert not r.separations


def test_cli_run_names_the_axles_and_draws_their_forces(tmp_path, capsys):
    """``vbi-cosim run examples/half_car.toml --figure PNG``: each separation line names
    vehicle and axle, the figure has one contact-force line per axle with the axle's
    re-contacts marked, and the JSON's axles say whose each force column is."""
    example = Path(__file__).resolve().parents[1] / "examples" / "half_car.toml"
    png = tmp_path / "half_car.png"
    assert main(["run", str(example), "--figure", str(png)]) == 0
    out = capsys.readouterr().out
    assert "(vehicle 0, axle 1)" in out and png.stat().st_size > 10_000
    record = {}
    scenario, options = load_scenario(example)
    result = solve_scenario(scenario, options)
    draw_axle_forces(result, str(tmp_path / "again.png"), record=record)
    labels = [line["label"] for line in record["again.png"]]
    assert labels[:2] == ["axle 0", "axle 1"] and "axle 1 re-contact" in labels
    force = next(line for line in record["again.png"] if line["label"] == "axle 1")
    np.testing.assert_array_equal(force["y"], result.pc[1] / result.axles[1]["static_load"])
    assert [a["offset"] for a in result.axles] == [0.0, 5.0]


def test_a_vehicle_comes_on_in_static_equilibrium_relative_to_the_deck():
    """A deck raised by 1 cm (a constant roughness): the approach road is at the deck's entry
    level, so the half car's front axle comes on at u = 1 cm with the rear one on the road
    at 1 cm too, the body raised to rest unstretched on both (K_bb q_b = -K_ba y, a rigid
    lift), and the axle forces are the static loads at that instant."""
    def raised(x):
        x = np.asarray(x, dtype=float)
        return np.full_like(x, 0.01), np.zeros_like(x), np.zeros_like(x)

    vehicle = half_car()
    sc = paper_beam_scenario([vehicle], 0.25, roughness=raised)
    system = sc.system()
    state = system.enter_and_leave(system.initial_state(), 1e-12)
    assert list(state.mode) == [CONTACT, AHEAD] and state.y1[0] == 0.01 and state.y1[1] == 0.01
    q = np.empty(4)
    q[list(vehicle.axle_dofs)], q[list(vehicle.body_dofs)] = state.y1, state.y2
    np.testing.assert_allclose(vehicle.K @ q, 0.0, atol=1e-9 * vehicle.weight())     # no spring stretched
    np.testing.assert_allclose(state.F, vehicle.static_loads(sc.g), rtol=1e-12)
    z, theta = state.y2
    assert z - (0.0 - 3.3) * theta == pytest.approx(0.01, rel=1e-12)               # the body over the axles
    assert z - (5.5 - 3.3) * theta == pytest.approx(0.01, rel=1e-12)
    assert theta == pytest.approx(0.0, abs=1e-15)                                    # not tilted
