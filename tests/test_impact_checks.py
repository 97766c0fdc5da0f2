"""Re-contact and impact checked from the RECORDED histories by code of this file alone.

The paper's rough case (one simply supported span, harmonic roughness eq. 74) has closed
forms for everything the checks need, written here and not taken from the solver:

* modes Phi_j(x) = sin(j pi x / l), generalised mass m_j = rhoA l / 2, stiffness
  k_j = m_j omega_j^2 with omega_j = (j pi / l)^2 sqrt(EI / rhoA);
* roughness r(x) = (d/2)(1 - cos(2 pi x / lbar)) and its derivatives;
* the deck surface under the wheel u = sum_j Phi_j(x) q_j + r(x) and its total rate
  ud = sum_j Phi_j(x) qd_j + v (sum_j Phi_j'(x) q_j + r'(x))  (eqs. 2-3);
* the vehicle's equations in equilibrium co-ordinates (flight and impact phase)
  M1 y1'' = P - (M1+M2) g + k (y2 - y1) + c (y2' - y1');
* compatibility at the end of the impact, eqs. 67-73, with the paper's tolerances;
* the perfectly plastic impulse J = (ud - y1d) / (1/M1 + sum Phi_j^2/m_j) and its loss of
  kinetic energy (mu/2)(a^2 - c^2), a = w_t - y1d, c = v (w_x + r').

Only the Result is read: t, x, mode, pc, y1, y2, y1d, y2d, y1dd, y2dd, q, qd, and the
separation and impact records.
"""
import math

import numpy as np
import pytest

from master.state import CONTACT, FLIGHT, IMPACT
from master.impact import ImpactSettings
from master.solver import solve
from master.scenario import paper_scenario

ALPHA = 0.64                       # the paper's rough case that separates and re-contacts
PAPER_EPS = dict(eps1=0.05, eps2=0.05, eps3=0.05, eps4=1e-5, eps5=0.05, eps6=0.05)  # section 3
SLSQP_SLACK = 1e-6                 # match_impact accepts constraint values >= -1e-6 (scaled)


# -- the closed forms -------------------------------------------------------------------
class Reference:
    """Closed forms of the paper case, from the scenario's plain numbers only."""

    def __init__(self, sc):
        assert len(sc.beam.spans) == 1 and (sc.beam.left, sc.beam.right) == ("pinned", "pinned")
        assert sc.damping == 0.0        # the modal momentum balances below leave damping out
        self.l = float(sc.beam.spans[0])
        self.EI, self.rhoA = float(sc.beam.EI[0]), float(sc.beam.rhoA[0])
        self.n = sc.n_modes
        self.j = np.arange(1, self.n + 1)
        self.m = np.full(self.n, self.rhoA * self.l / 2)                       # kg
        self.omega = (self.j * math.pi / self.l) ** 2 * math.sqrt(self.EI / self.rhoA)
        self.k_modal = self.m * self.omega**2
        rough = sc.roughness.describe()
        assert rough["kind"] == "harmonic"
        self.d, self.lbar = float(rough["depth"]), float(rough["wavelength"])
        veh = sc.vehicles[0]
        self.M1, self.M2, self.k, self.c = veh.M1, veh.M2, veh.k, veh.c
        self.g = sc.g
        assert sc.speed.a == 0.0 and sc.speed.x0 == 0.0 and veh.offset == 0.0
        self.v = float(sc.speed.v0)
        self.h = sc.crossing_time / sc.steps      # the time step (s); events located to 1e-9 h

    # shapes (n, K) at positions x (K,)
    def phi(self, x):
        return np.sin(np.outer(self.j, x) * math.pi / self.l)

    def phi1(self, x):
        return (self.j[:, None] * math.pi / self.l) * np.cos(np.outer(self.j, x) * math.pi / self.l)

    def r(self, x):
        return 0.5 * self.d * (1.0 - np.cos(2 * math.pi * np.asarray(x) / self.lbar))

    def r1(self, x):
        kk = 2 * math.pi / self.lbar
        return 0.5 * self.d * kk * np.sin(kk * np.asarray(x))

    def position(self, t):
        return self.v * np.asarray(t, dtype=float)

    def surface(self, res, k):
        """u, ud under the wheel at recorded rows k (from q, qd, the recorded time)."""
        k = np.atleast_1d(k)
        x = self.position(res.t[k])
        phi, phi1 = self.phi(x), self.phi1(x)
        q, qd = res.q[:, k], res.qd[:, k]
        u = (phi * q).sum(0) + self.r(x)
        ud = (phi * qd).sum(0) + self.v * ((phi1 * q).sum(0) + self.r1(x))
        return u, ud

    def kinetic_energy(self, res, k):
        return 0.5 * self.M1 * res.y1d[0, k] ** 2 + 0.5 * np.sum(self.m * res.qd[:, k] ** 2)

    def plastic(self, res, k):
        """Plastic impulse (N s), effective mass mu (kg) and the plastic loss (J) at row k
        (the wheel in flight just before the impact)."""
        x = self.position(res.t[k])
        phi, phi1 = self.phi([x])[:, 0], self.phi1([x])[:, 0]
        mu = 1.0 / (1.0 / self.M1 + np.sum(phi**2 / self.m))
        y1d = res.y1d[0, k]
        a = phi @ res.qd[:, k] - y1d                                 # material approach
        c = self.v * (phi1 @ res.q[:, k] + float(self.r1(x)))        # convective
        return mu * (a + c), mu, 0.5 * mu * (a * a - c * c)

    def pulse(self, t, imp, beta=0.5):
        """Eq. 75: 0 at t2, p_im at t2 + beta dt, p_c0 at t2 + dt (linear pieces)."""
        s = (np.asarray(t) - imp["t"]) / imp["dt"]
        up = imp["p_im"] * s / beta
        down = imp["p_im"] + (imp["p_c0"] - imp["p_im"]) * (s - beta) / (1 - beta)
        return np.where(s <= beta, up, down)


def compatibility_67_73(y1, u, y1d, ud, p_c0, p_c, eps):
    """Eqs. 67-73 as (name, satisfied, margin) with margin the violation in its own units."""
    out = []
    if y1 * u > 0:      # same signs: relative gap (67) and the wheel at or just below (68/69)
        rel = abs(y1 - u) / min(abs(y1), abs(u))
        out.append(("eq67", rel <= eps["eps1"], rel - eps["eps1"]))
        if y1 > 0:
            ratio = y1 / u
            out.append(("eq68", 1 - eps["eps2"] <= ratio <= 1.0, max(1 - eps["eps2"] - ratio, ratio - 1.0)))
        else:
            ratio = abs(u) / abs(y1)
            out.append(("eq69", 1 - eps["eps3"] <= ratio <= 1.0, max(1 - eps["eps3"] - ratio, ratio - 1.0)))
    elif y1 <= 0 <= u:  # opposite signs, wheel below: both within eps4 of the mean line
        out.append(("eq70", max(u, -y1) <= eps["eps4"], max(u, -y1) - eps["eps4"]))
    else:               # wheel above the deck with opposite signs: not in contact
        out.append(("eq70", False, y1 - u))
    out.append(("eq71", y1d * ud >= 0.0, -y1d * ud))
    mismatch = abs(y1d - ud)
    out.append(("eq72", mismatch <= eps["eps5"] * max(abs(y1d), abs(ud)),
                mismatch - eps["eps5"] * max(abs(y1d), abs(ud))))
    jump = abs(p_c0 - p_c)
    out.append(("eq73", jump <= eps["eps6"] * abs(p_c0), jump - eps["eps6"] * abs(p_c0)))
    return out


def impact_rows(res, imp):
    """Rows of one matched impact: k2 (wheel in flight at t2), the impact phase up to kend
    (t2 + dt), and kafter (re-attached at t2 + dt)."""
    t2, dt = imp["t"], imp["dt"]
    k2 = np.flatnonzero((res.t == t2) & (res.mode[0] == FLIGHT))
    assert len(k2) == 1, "one flight row at the located re-contact"
    k2 = int(k2[0])
    kend = k2
    while kend + 1 < len(res.t) and res.mode[0, kend + 1] == IMPACT:
        kend += 1
    assert kend > k2 + 1, "the impact phase is recorded"
    assert res.t[kend] == pytest.approx(t2 + dt, rel=0, abs=4 * np.finfo(float).eps * t2)
    kafter = kend + 1
    assert res.t[kafter] == res.t[kend] and res.mode[0, kafter] == CONTACT, \
        "re-attached at t2 + dt (not dropped for tension)"
    return k2, kend, kafter


def trapezoid(y, t):
    """Trapezoidal integral over the last axis."""
    return np.sum(0.5 * (y[..., 1:] + y[..., :-1]) * np.diff(t), axis=-1)


# -- the runs -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs():
    out = {}
    for treatment in ("no-impact", "impact", "plastic"):
        sc = paper_scenario(ALPHA, rough=True, recontact=treatment)
        out[treatment] = (sc, Reference(sc), solve(sc))
    return out


def test_reference_surface_reproduces_contact_rows(runs):
    """The closed-form modes and roughness are the solver's: in contact the wheel rides the
    surface (y1 = u, y1' = u'), rebuilt here from the recorded q, qd."""
    sc, ref, r = runs["no-impact"]
    on = np.flatnonzero(r.mode[0] == CONTACT)
    assert len(on) > 100
    np.testing.assert_allclose(r.x[0, on], ref.position(r.t[on]), rtol=0, atol=1e-12)
    u, ud = ref.surface(r, on)
    assert np.max(np.abs(r.y1[0, on] - u)) < 1e-15 + 1e-12 * np.max(np.abs(u))
    assert np.max(np.abs(r.y1d[0, on] - ud)) < 1e-12 * np.max(np.abs(ud))
    # eq. 1 from the recorded accelerations is the recorded contact force
    pc = (ref.M1 + ref.M2) * ref.g + ref.M1 * r.y1dd[0, on] + ref.M2 * r.y2dd[0, on]
    assert np.max(np.abs(r.pc[0, on] - pc)) < 1e-9 * (ref.M1 + ref.M2) * ref.g


@pytest.mark.parametrize("treatment", ["no-impact", "impact", "plastic"])
def test_recontact_gap_closes_at_located_time(runs, treatment):
    """At each located re-contact the gap y1 - u (u rebuilt here) is zero within what the
    location tolerance allows, |gap| <= 2 |u' - y1'| * 1e-9 h + rounding; during each
    recorded flight it is positive."""
    sc, ref, r = runs[treatment]
    recontacts = [sep for sep in r.separations if sep["t_end"] < r.crossing_time - ref.h]
    assert len(recontacts) >= 3
    assert r.separations[-1]["t_end"] == pytest.approx(r.crossing_time)   # the last ends at the exit
    if treatment != "no-impact":
        assert [imp["t"] for imp in r.impacts] == [sep["t_end"] for sep in recontacts]
    xtol = 1e-9 * ref.h
    for i, sep in enumerate(recontacts):
        at = np.flatnonzero((r.t == sep["t_end"]) & (r.mode[0] == FLIGHT))
        assert len(at) == 1
        k = int(at[0])
        u, ud = ref.surface(r, k)
        gap, approach = r.y1[0, k] - u[0], ud[0] - r.y1d[0, k]
        assert approach > 0, "the wheel comes down onto the deck"
        bound = 2 * approach * xtol + 1e-16 + 8 * np.finfo(float).eps * abs(u[0])
        assert abs(gap) <= bound, (sep["t_end"], gap, bound)
        if treatment != "no-impact":
            assert r.impacts[i]["approach_velocity"] == pytest.approx(approach, rel=1e-9)
        # the flight: from the separation row to the re-contact row, in flight throughout
        start = np.flatnonzero((r.t == sep["t_start"]) & (r.mode[0] == FLIGHT))
        assert len(start) == 1 and start[0] < k
        inside = np.arange(start[0] + 1, k)
        assert np.all(r.mode[0, inside] == FLIGHT)
        g_in = r.y1[0, inside] - ref.surface(r, inside)[0]
        assert np.all(g_in > 0), (sep, g_in.min())
        # it starts on the deck
        g0 = r.y1[0, start[0]] - ref.surface(r, start[0])[0][0]
        assert abs(g0) < 1e-15


def check_matched_impact(ref, r, imp, eps=PAPER_EPS):
    """Everything about one matched impact from the histories; returns a dict of numbers."""
    k2, kend, kafter = impact_rows(r, imp)
    t = r.t[k2:kend + 1]
    F = r.pc[0, k2:kend + 1].copy()
    assert F[0] == 0.0                                     # in flight at t2
    # the recorded force is the pulse of eq. 75 with the recorded p_im, dt, p_c0
    np.testing.assert_allclose(F[1:], ref.pulse(t[1:], imp), rtol=1e-9, atol=1e-9 * imp["p_im"])
    # at t2 + dt (to the rounding of the time, on a slope of ~1e13 N/s)
    assert F[-1] == pytest.approx(imp["p_c0"], abs=1e-9 * imp["p_im"])
    assert t[np.argmax(F)] == pytest.approx(imp["t"] + 0.5 * imp["dt"], rel=1e-12)
    impulse = trapezoid(F, t)                              # exact: F is piecewise linear between rows
    assert imp["impulse"] == pytest.approx(impulse, rel=1e-9)
    assert impulse == pytest.approx(0.5 * imp["dt"] * imp["p_im"] + 0.25 * imp["dt"] * imp["p_c0"], rel=1e-9)

    # eqs. 67-73 at t2 + dt, eq. 73 against the force the solver has after re-attachment
    u, ud = ref.surface(r, kend)
    p_after = r.pc[0, kafter]
    eq1 = (ref.M1 + ref.M2) * ref.g + ref.M1 * r.y1dd[0, kafter] + ref.M2 * r.y2dd[0, kafter]
    assert p_after == pytest.approx(eq1, rel=1e-9)
    assert p_after == imp["p_c_after"]
    weight = (ref.M1 + ref.M2) * ref.g
    slack = dict(eq67=SLSQP_SLACK, eq68=SLSQP_SLACK, eq69=SLSQP_SLACK, eq70=SLSQP_SLACK * eps["eps4"],
                 eq71=SLSQP_SLACK * imp["approach_velocity"] ** 2,
                 eq72=SLSQP_SLACK * imp["approach_velocity"], eq73=SLSQP_SLACK * weight)
    checks = compatibility_67_73(r.y1[0, kend], u[0], r.y1d[0, kend], ud[0], imp["p_c0"], p_after, eps)
    for name, ok, margin in checks:
        assert ok or margin <= slack[name], (imp["t"], name, margin, checks)
    # the wheel is re-attached where it was: the displacement it skips is below eq. 67's
    assert abs(r.y1[0, kafter] - r.y1[0, kend]) <= eps["eps1"] * abs(r.y1[0, kend])

    # momentum of the wheel: M1 dy1' = impulse - int (M1+M2) g - k (y2-y1) - c (y2'-y1') dt
    y1, y2, y1d, y2d = (arr[0, k2:kend + 1] for arr in (r.y1, r.y2, r.y1d, r.y2d))
    rest = trapezoid(-weight + ref.k * (y2 - y1) + ref.c * (y2d - y1d), t)
    wheel = ref.M1 * (y1d[-1] - y1d[0])
    wheel_err = abs(wheel - (impulse + rest)) / impulse
    # modal momenta of the deck: m_j dqd_j + int k_j q_j dt = -int Phi_j(x(t)) F dt
    phi_t = ref.phi(ref.position(t))
    deck = ref.m * (r.qd[:, kend] - r.qd[:, k2]) + ref.k_modal * trapezoid(r.q[:, k2:kend + 1], t)
    load = -trapezoid(phi_t * F, t)
    deck_err = np.max(np.abs(deck - load)) / impulse
    # ... which is -Phi_j(x2) I up to the deck's own motion during dt
    phi2 = ref.phi([ref.position(imp["t"])])[:, 0]
    deck_point_err = np.max(np.abs(ref.m * (r.qd[:, kend] - r.qd[:, k2]) + phi2 * impulse)) / impulse
    J, mu, loss = ref.plastic(r, k2)
    assert imp["plastic_impulse"] == pytest.approx(J, rel=1e-9)
    lost = ref.kinetic_energy(r, k2) - ref.kinetic_energy(r, kafter)
    return dict(wheel_err=wheel_err, deck_err=deck_err, deck_point_err=deck_point_err,
                rest_share=abs(rest) / impulse, impulse=impulse, J=J, loss=loss, lost=lost, dt=imp["dt"],
                checks=checks, p_after=p_after)


def test_matched_impacts_meet_eqs_67_to_73_and_balance_momentum(runs):
    sc, ref, r = runs["impact"]
    assert len(r.impacts) >= 3
    for imp in r.impacts:
        assert imp["success"], imp["message"]
        out = check_matched_impact(ref, r, imp)
        # M1 dy1' = pulse impulse - (weight and suspension) * dt: the Wilson step integrates
        # a force linear in time exactly, so only rounding is left (measured <= 2e-8)
        assert out["wheel_err"] < 1e-6, out
        assert out["rest_share"] < 0.05, out          # ... and that rest is small (<= 2.4 %)
        # m_j dqd_j + int k_j q_j = -int Phi_j F: to the step's error over a sub-step
        # (measured <= 1e-4, first order in dt, see the next test)
        assert out["deck_err"] < 5e-4, out


@pytest.fixture(scope="module")
def shrinking_pulses():
    base = paper_scenario(ALPHA, rough=True, recontact="impact")
    ref = Reference(base)
    out = []
    for dt_max in (0.3, 0.03, 0.003):
        r = solve(base.with_(impact=ImpactSettings(dt_max=dt_max, dt_min=dt_max / 100)))
        out.append((dt_max, r, check_matched_impact(ref, r, r.impacts[0])))
    return ref, out


def test_impact_matching_meets_constraints_and_tends_to_plastic(shrinking_pulses):
    """As dt_max shrinks the matched pulse meets eqs. 67-73 (checked by check_matched_impact,
    independently of the solver's constraint values) and its impulse and the kinetic energy
    lost tend to the plastic ones computed here, to first order in dt (measured: dt = 2e-5,
    2e-6, 2e-7 s give impulse errors 3.2e-2, 3.2e-3, 3.0e-4 and energy errors 0.16, 1.6e-2,
    1.6e-3); the deck's modal momenta tend to -Phi_j(x2) times the impulse."""
    ref, out = shrinking_pulses
    dts, gaps, losses, point, deck = [], [], [], [], []
    for dt_max, r, o in out:
        first = r.impacts[0]
        assert first["success"], first["message"]
        assert o["dt"] <= dt_max * ref.h * (1 + 1e-9)
        assert o["wheel_err"] < 1e-6 and o["deck_err"] < 5e-4
        dts.append(o["dt"])
        gaps.append(abs(o["impulse"] - o["J"]) / o["J"])
        losses.append(abs(o["lost"] - o["loss"]) / abs(o["loss"]))
        point.append(o["deck_point_err"])
        deck.append(o["deck_err"])
    detail = dict(dt=dts, impulse=gaps, energy=losses, deck_point=point, deck=deck)
    for name in ("impulse", "energy", "deck_point", "deck"):
        errors = detail[name]
        assert errors[0] > errors[1] > errors[2], detail
        order = np.polyfit(np.log(dts), np.log(errors), 1)[0]
        assert 0.9 < order < 1.1, (name, order, detail)
    assert gaps[2] < 5e-4 and losses[2] < 3e-3 and point[2] < 5e-3, detail


def test_plastic_recontact_moves_wheel_with_deck_and_balances_momentum(runs):
    sc, ref, r = runs["plastic"]
    assert len(r.impacts) >= 3
    for imp in r.impacts:
        before = np.flatnonzero((r.t == imp["t"]) & (r.mode[0] == FLIGHT))
        after = np.flatnonzero((r.t == imp["t"]) & (r.mode[0] == CONTACT))
        assert len(before) == 1 and len(after) == 1 and after[0] == before[0] + 1
        kb, ka = int(before[0]), int(after[0])
        J, mu, loss = ref.plastic(r, kb)
        u_a, ud_a = ref.surface(r, ka)
        # no jump in position beyond the located gap (test_recontact_gap_closes_at_located_time)
        assert abs(r.y1[0, ka] - r.y1[0, kb]) <= 2 * imp["approach_velocity"] * 1e-9 * ref.h + 1e-16
        assert r.y1[0, ka] == pytest.approx(u_a[0], abs=1e-16)
        assert r.y1d[0, ka] == pytest.approx(ud_a[0], rel=1e-12)               # moves with the deck
        wheel = ref.M1 * (r.y1d[0, ka] - r.y1d[0, kb])
        assert wheel == pytest.approx(J, rel=1e-9)                              # the plastic impulse
        phi = ref.phi([ref.position(imp["t"])])[:, 0]
        deck = ref.m * (r.qd[:, ka] - r.qd[:, kb])
        np.testing.assert_allclose(deck, -phi * wheel, rtol=0, atol=1e-9 * abs(wheel))  # third law
        np.testing.assert_array_equal(r.q[:, ka], r.q[:, kb])
        lost = ref.kinetic_energy(r, kb) - ref.kinetic_energy(r, ka)
        assert lost == pytest.approx(loss, rel=1e-7, abs=1e-9 * mu * imp["approach_velocity"] ** 2)
        assert imp["impulse"] == pytest.approx(J, rel=1e-9)
        assert imp["energy_loss"] == pytest.approx(lost, rel=1e-7, abs=1e-9 * mu * imp["approach_velocity"] ** 2)


@pytest.mark.parametrize("y1, u", [(2e-3, 2.05e-3), (2e-3, 1.9e-3), (-2e-3, -2.05e-3), (-2e-3, -1.8e-3),
                                   (-4e-6, 3e-6), (-4e-6, 3e-5), (3e-6, -4e-6), (1e-3, -1e-3), (0.0, 0.0)])
@pytest.mark.parametrize("y1d, ud", [(-0.10, -0.102), (-0.1, 0.05), (0.2, 0.1)])
def test_solver_constraints_agree_with_eqs_67_to_73_in_every_sign_case(y1, u, y1d, ud):
    """The matching's compatibility() against this file's eqs. 67-73 over every sign case of
    y1 and u (same signs above and below, the wheel below the deck with opposite signs, the
    wheel above it with opposite signs — never compatible) and of the velocities: each
    constraint is met (>= 0) exactly where the written equation holds."""
    from master.impact import ImpactOutcome, compatibility

    p_c0, p_c = 5.0e5, 5.1e5
    mine = {name: ok for name, ok, _ in compatibility_67_73(y1, u, y1d, ud, p_c0, p_c, PAPER_EPS)}
    theirs = compatibility(ImpactOutcome(y1, y1d, u, ud, p_c), p_c0, ImpactSettings(), 0.1, 1e6)
    assert set(theirs) == set(mine)
    for name, ok in mine.items():
        assert (theirs[name] >= 0.0) is ok, (name, theirs[name])
