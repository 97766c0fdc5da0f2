"""The bridge's moments, static response and damping against references written here.

Every expected value below comes from outside the code under test: the closed-form
moving-force series, a static Hermite finite-element beam assembled in this file, the
damped single-degree-of-freedom closed form, and scipy's solve_ivp on modal equations
written here.  Tolerances are a few times the error each check achieves (given in the
docstrings), so that a wrong factor of a few per cent fails.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from master.solver import solve
from master.scenario import paper_scenario
from vbi_kernels.bridge.beam import Beam
from vbi_kernels.bridge.modal import ModalBridge
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.moving_force import moving_force_amplification
from vbi_kernels.bridge.static import influence_lines
from vbi_kernels.common.steppers import Stepper

# --- 1. moving force: mid-span moment and D_m against the closed-form series -------------


def moving_force_moment(x, t, P, l, v, omega1, n_terms):
    """Sagging moment -EI w_xx (w downward) of the undamped simply supported beam under a
    constant downward force P entering at t = 0 with speed v, the series truncated at
    n_terms (Fryba; w = 2 P l^3/(pi^4 EI) sum sin(j pi x/l) [sin(j pi v t/l)
    - (alpha/j) sin(omega_j t)] / (j^2 (j^2 - alpha^2)), omega_j = j^2 omega1):

        M = 2 P l / pi^2 sum_j sin(j pi x/l) [sin(j pi v t/l) - (alpha/j) sin(omega_j t)] / (j^2 - alpha^2)
    """
    alpha = math.pi * v / (omega1 * l)
    j = np.arange(1, n_terms + 1)[:, None]
    t = np.asarray(t, dtype=float)[None, :]
    terms = np.sin(j * math.pi * x / l) * (np.sin(j * math.pi * v * t / l) - alpha / j * np.sin(j**2 * omega1 * t)) \
        / (j**2 - alpha**2)
    return 2.0 * P * l / math.pi**2 * terms.sum(0)


def series_peak(x, P, l, v, omega1, n_terms, t_end):
    """max over 0 <= t <= t_end of the truncated series at x: a grid, then a bounded search."""
    grid = np.linspace(0.0, t_end, 20001)
    k = int(np.argmax(moving_force_moment(x, grid, P, l, v, omega1, n_terms)))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(lambda s: -moving_force_moment(x, [s], P, l, v, omega1, n_terms)[0],
                          bounds=(lo, hi), method="bounded", options=dict(xatol=1e-12))
    return -res.fun


N_MODES = 8


def moving_force_run(alpha, steps, integrator="newmark"):
    """A vehicle of 1e-7 of the span's mass (a moving force) with monitors at l/4 and l/2;
    returns the result and its errors against the same 8-term series: max |M - M_series|
    over the history / max |M_series| and D_m / D_m,series - 1, per monitor."""
    sc = paper_scenario(alpha, kappa=1e-7, recontact="ignore", n_modes=N_MODES, integrator=integrator,
                        steps=steps, monitors=(6.25, 12.5))
    r = solve(sc)
    l, EI, rhoA = sc.beam.spans[0], sc.beam.EI[0], sc.beam.rhoA[0]
    omega1 = math.pi**2 * math.sqrt(EI / (rhoA * l**4))
    P = (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    v = sc.speed.v0
    hist, dm = [], []
    for i, x in enumerate(r.monitors):
        exact = moving_force_moment(x, r.t, P, l, v, omega1, N_MODES)
        hist.append(np.max(np.abs(r.M[i] - exact)) / np.max(np.abs(exact)))
        static = P * x * (l - x) / l                       # exact static maximum, load over x
        dm.append(r.Dm_points[i] / (series_peak(x, P, l, v, omega1, N_MODES, l / v) / static) - 1.0)
    return r, P, l, np.array(hist), np.array(dm)


@pytest.fixture(scope="module")
def alpha08_runs():
    return {steps: moving_force_run(0.8, steps) for steps in (1000, 2000, 4000)}


@pytest.fixture(scope="module")
def alpha08_wilson_runs():
    return {steps: moving_force_run(0.8, steps, "wilson") for steps in (1000, 2000, 4000)}


def test_static_moment_maxima_are_exact(alpha08_runs):
    """static_M (the denominator of D_m) is P a b / l under the load: 3 P l/16 at l/4 and
    P l/4 at mid-span, to round-off (achieved 2e-16)."""
    r, P, l, _, _ = alpha08_runs[4000]
    np.testing.assert_allclose(r.static_M, [3 * P * l / 16, P * l / 4], rtol=1e-13)
    assert r.Dm == max(r.Dm_points)


def test_moving_force_moment_history_and_dm_at_alpha_08(alpha08_runs):
    """alpha = 0.8, 4000 Newmark steps, 8 modes, against the 8-term series at l/4 and l/2:
    history error 1.1e-4 and 7.2e-5 of the peak; D_m error 9.8e-5 and 3.0e-5 (D_m,series
    = 1.3517 at mid-span).  Tolerance 3e-4 for both."""
    r, P, l, hist, dm = alpha08_runs[4000]
    assert np.all(hist < 3e-4), hist
    assert np.all(np.abs(dm) < 3e-4), dm


def test_moving_force_moment_history_and_dm_at_alpha_03():
    """alpha = 0.3 (a longer crossing, 4000 steps): history error 8.8e-4 (l/4) and 5.1e-4
    (l/2); D_m error 2.3e-5 and -9.7e-5.  Tolerances 2.5e-3 and 3e-4."""
    _, _, _, hist, dm = moving_force_run(0.3, 4000)
    assert np.all(hist < 2.5e-3), hist
    assert np.all(np.abs(dm) < 3e-4), dm


def fitted_orders(runs, which):
    """Slope of log(error) against log(h) per monitor; which = 3 (history) or 4 (D_m)."""
    counts = np.array(sorted(runs))
    err = np.array([np.abs(runs[n][which]) for n in counts])      # (3, n_mon)
    return np.array([np.polyfit(np.log(1.0 / counts), np.log(e), 1)[0] for e in err.T]), err


def test_moving_force_dm_converges_at_order_two(alpha08_runs):
    """Newmark: D_m and the moment history converge to the series at order 2 in the step
    (1000, 2000, 4000 steps at alpha = 0.8: D_m error 4.6e-4, 1.2e-4, 3.0e-5 at mid-span;
    fitted orders 1.98-2.00 for the history, 1.95-2.06 for D_m; bounds 1.9-2.15)."""
    for which in (3, 4):
        order, err = fitted_orders(alpha08_runs, which)
        assert np.all((order > 1.9) & (order < 2.15)), (which, order, err)


def test_moving_force_with_wilson_converges_at_order_two(alpha08_wilson_runs):
    """Wilson-theta (1.4), the paper's integrator, the same runs: the moment history
    converges at order 2 (errors 3.6e-3, 9.6e-4, 2.4e-4 at l/4; fitted orders 1.95 and 1.92,
    bounds 1.85-2.15; the wheel loading the deck at t + h instead of t + theta h makes them
    1.4); history error at 4000 steps 2.4e-4, tolerance 7e-4.  D_m at 4000 steps: errors
    2.2e-4 (l/4) and 6.6e-5 (l/2), tolerance 6e-4."""
    order, err = fitted_orders(alpha08_wilson_runs, 3)
    assert np.all((order > 1.85) & (order < 2.15)), (order, err)
    assert np.all(err[-1] < 7e-4), err[-1]
    assert np.all(np.abs(alpha08_wilson_runs[4000][4]) < 6e-4)


# --- 2. static moments on a three-span bridge with unequal EI, against FE -----------------

THREE = Beam((20.0, 30.0, 20.0), (4e10, 6e10, 4e10), (9e3, 1.1e4, 9e3))
OVERHANG = Beam((6.0, 28.0, 20.0), (1.0e10, 1.6e10, 1.2e10), (9e3, 1.2e4, 1.0e4), "free", "clamped")


def fe_static(beam, x_load, x_eval):
    """Static Hermite-cubic FE of ``beam`` under a unit downward load at x_load.

    Nodes at the supports, the load and the evaluation points, so the FE is exact (the
    true deflection is cubic between them).  Returns the upward deflection (m/N) and the
    sagging moment EI w'' (N m/N) at x_eval, the moment from the curvature of the element
    to the right of a node (the last element at the right end).
    """
    supports = beam.nodes
    nodes = np.unique(np.concatenate([supports, [x_load], x_eval]))
    n = nodes.size
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    EI = np.asarray(beam.EI)[np.searchsorted(supports[1:-1], mid)]     # EI of each element
    K = np.zeros((2 * n, 2 * n))
    for e in range(n - 1):
        h = nodes[e + 1] - nodes[e]
        K[2 * e:2 * e + 4, 2 * e:2 * e + 4] += EI[e] / h**3 * np.array(
            [[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
             [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    f = np.zeros(2 * n)
    f[2 * np.searchsorted(nodes, x_load)] = -1.0
    fixed = [2 * np.searchsorted(nodes, s) for s in supports[1:-1]]
    for end, node in ((beam.left, 0), (beam.right, n - 1)):
        if end != "free":
            fixed.append(2 * node)
        if end == "clamped":
            fixed.append(2 * node + 1)
    free = np.setdiff1d(np.arange(2 * n), fixed)
    u = np.zeros(2 * n)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    i = np.searchsorted(nodes, x_eval)
    e = np.minimum(i, n - 2)
    h = nodes[e + 1] - nodes[e]
    s = (np.asarray(x_eval) - nodes[e]) / h
    curv = ((12 * s - 6) / h**2 * u[2 * e] + (6 * s - 4) / h * u[2 * e + 1]
            + (6 - 12 * s) / h**2 * u[2 * e + 2] + (6 * s - 2) / h * u[2 * e + 3])
    return u[2 * i], EI[e] * curv


def test_fe_reference_is_the_three_moment_solution():
    """The FE itself against the three-moment equation of the symmetric three-span beam
    under a load in span 1 (support moments M_B, M_C from a 2x2 system): 1e-12."""
    l1, l2, l3 = THREE.spans
    E1, E2, E3 = THREE.EI
    a = 7.0
    # 2 M_B (l1/E1 + l2/E2) + M_C l2/E2 = -a (l1^2 - a^2)/(l1 E1);  M_B l2/E2 + 2 M_C (l2/E2 + l3/E3) = 0
    A = np.array([[2 * (l1 / E1 + l2 / E2), l2 / E2], [l2 / E2, 2 * (l2 / E2 + l3 / E3)]])
    MB, MC = np.linalg.solve(A, [-a * (l1**2 - a**2) / (l1 * E1), 0.0])
    x = np.array([5.0, 20.0, 35.0, 50.0, 60.0])
    want = np.array([5.0 * (l1 - a) / l1 + MB * 5.0 / l1, MB, 0.5 * (MB + MC), MC, 0.5 * MC])
    _, M = fe_static(THREE, a, x)
    np.testing.assert_allclose(M, want, rtol=1e-12, atol=1e-12 * l1)


MONITORS = np.array([10.0, 20.0, 35.0, 50.0, 60.0])   # mid-spans and the inner supports
LOADS = np.array([4.0, 13.0, 27.0, 41.0, 57.0, 66.0])  # in every span, none on a monitor


def test_modal_static_moments_on_three_unequal_spans_match_fe():
    """Static modal solution q_j = -Phi_j(a) P / k_j through ModalBridge.monitor (100 modes)
    against the FE, at every monitor for loads in every span.  Achieved: deflection 1.8e-6,
    moment 1.7e-3 of the largest value of each load case (the moment series converges like
    1/n).  Tolerances 6e-6 and 5e-3.  With span 1's EI on every span the middle span's
    moments would be 2/3 of these."""
    modes = modal_basis(THREE, 100)
    bridge = ModalBridge(modes, Stepper.newmark(), monitors=MONITORS)
    P = 1.0e5
    phi = modes.shapes(LOADS, (0,))[0]                    # (n, K)
    for k, a in enumerate(LOADS):
        w, M = bridge.monitor(-phi[:, k] * P / modes.stiffness)
        w_fe, M_fe = fe_static(THREE, a, MONITORS)
        w_fe, M_fe = P * w_fe, P * M_fe
        assert np.max(np.abs(w - w_fe)) < 6e-6 * np.max(np.abs(w_fe)), (a, w, w_fe)
        assert np.max(np.abs(M - M_fe)) < 5e-3 * np.max(np.abs(M_fe)), (a, M, M_fe)


@pytest.mark.parametrize("beam", [THREE, OVERHANG], ids=["three-unequal", "overhang-clamped"])
def test_influence_lines_match_fe(beam):
    """vbi_kernels.bridge.static.influence_lines (used for the D factors' static maxima) against the
    FE at mid-spans, supports, ends and quarter points, for 2 loads between each two of
    them (none close to a node, so the FE has no tiny element to lose digits in): exact to
    round-off (achieved 1.1e-13 and 1.5e-12 of the largest value).  Tolerance 1e-11."""
    nodes = beam.nodes
    x_eval = np.unique(np.concatenate([nodes, 0.5 * (nodes[:-1] + nodes[1:]), 0.25 * (3 * nodes[:-1] + nodes[1:])]))
    gaps = np.diff(x_eval)   # loads 3/10 and 7/10 of the way between response points
    x_load = np.concatenate([x_eval[:-1] + 0.3 * gaps, x_eval[:-1] + 0.7 * gaps])
    w, M = influence_lines(beam, x_eval, x_load)
    for k, a in enumerate(x_load):
        w_fe, M_fe = fe_static(beam, a, x_eval)
        assert np.max(np.abs(w[:, k] - w_fe)) < 1e-11 * np.max(np.abs(w_fe)), a
        assert np.max(np.abs(M[:, k] - M_fe)) < 1e-11 * np.max(np.abs(M_fe)), a


# --- 3. modal damping against the damped closed form and the logarithmic decrement --------

SPAN, EI_S, RHOA_S = 25.0, 5.0e10, 1.0e4
OMEGA1 = math.pi**2 * math.sqrt(EI_S / (RHOA_S * SPAN**4))   # simply supported: omega_j = j^2 omega1


def damped_free(t, q0, qd0, omega, zeta):
    """q(t) = e^{-zeta w t} (q0 cos w_d t + (qd0 + zeta w q0)/w_d sin w_d t), per column."""
    wd = omega * np.sqrt(1.0 - zeta**2)
    t = np.asarray(t)[:, None]
    return np.exp(-zeta * omega * t) * (q0 * np.cos(wd * t) + (qd0 + zeta * omega * q0) / wd * np.sin(wd * t))


def peaks(y, t):
    """Local maxima of a sampled signal, refined by a parabola through the 3 samples."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    a, b, c = y[i - 1], y[i], y[i + 1]
    d = 0.5 * (a - c) / (a - 2 * b + c)
    return t[i] + d * (t[i + 1] - t[i]), b - 0.25 * (a - c) * d


def zeta_from_peaks(y, t):
    """Damping ratio from the logarithmic decrement of successive peaks,
    delta = ln(y_k / y_k+1) = 2 pi zeta / sqrt(1 - zeta^2)."""
    _, yp = peaks(y, t)
    delta = np.log(yp[:-1] / yp[1:])
    return delta / np.sqrt(4 * np.pi**2 + delta**2)


def test_modal_free_vibration_matches_damped_closed_form():
    """Three modes of a simple span, each with its own ratio (0.02, 0.05, 0.01), stepped
    freely by ModalBridge with Newmark, h = T1/2000 over 10 T1.  Each modal co-ordinate
    against the damped closed form: errors 1.5e-5, 1.1e-4, 2.5e-3 of its amplitude
    (tolerances 5e-5, 4e-4, 8e-3); zeta from the logarithmic decrement of each mode:
    relative errors 1.6e-6, 2.6e-5, 1.3e-4, about (omega_j h)^2 / 6 (tolerances 5e-6,
    8e-5, 4e-4).  And the iterates are the trapezoidal rule's exact discrete solution,
    built here from its 2x2 amplification matrix: 2e-12 (tolerance 1e-10)."""
    zeta = np.array([0.02, 0.05, 0.01])
    omega = OMEGA1 * np.arange(1, 4) ** 2
    modes = modal_basis(Beam.uniform(SPAN, EI_S, RHOA_S), 3)
    bridge = ModalBridge(modes, Stepper.newmark(), damping=zeta)
    h = 2 * math.pi / OMEGA1 / 2000
    q0, qd0 = np.array([1e-3, -4e-4, 2e-4]), np.array([0.0, 0.05, -0.02])
    q, qd = q0.copy(), qd0.copy()
    qdd = bridge.equilibrium_acceleration(q, qd, [0.0], [0.0])
    out = [q]
    for _ in range(20000):
        q, qd, qdd = bridge.step(h, q, qd, qdd, [0.0], np.zeros(1))
        out.append(q)
    t = h * np.arange(len(out))
    got, want = np.array(out), damped_free(t, q0, qd0, omega, zeta)
    err = np.max(np.abs(got - want), axis=0) / np.max(np.abs(want), axis=0)
    assert np.all(err < [5e-5, 4e-4, 8e-3]), err
    # Newmark's average acceleration is the trapezoidal rule on z = (q, q'), z' = A z:
    # z_n = R^n z_0, R = (I - h A/2)^-1 (I + h A/2), here by R's eigen-decomposition
    for j in range(3):
        A = np.array([[0.0, 1.0], [-omega[j] ** 2, -2.0 * zeta[j] * omega[j]]])
        mu, V = np.linalg.eig(np.linalg.solve(np.eye(2) - 0.5 * h * A, np.eye(2) + 0.5 * h * A))
        c = np.linalg.solve(V, [q0[j], qd0[j]])
        trap = np.real((V[0] * c) @ mu[:, None] ** np.arange(len(t)))
        assert np.max(np.abs(got[:, j] - trap)) < 1e-10 * np.max(np.abs(trap)), j
    for j in range(3):
        z = zeta_from_peaks(got[:, j], t)
        assert z.size >= 8
        assert np.max(np.abs(z / zeta[j] - 1)) < [5e-6, 8e-5, 4e-4][j], (j, z)


def test_damped_crossing_and_free_vibration_match_modal_ode():
    """paper_scenario with damping 0.02, one mode, a moving force (kappa = 1e-7) at alpha =
    1.5 and 10 periods of free vibration after the exit (170 Newmark steps over the
    crossing, h = T1/510).  The mid-span deflection against solve_ivp on
    q'' + 2 zeta w1 q' + w1^2 q = -2P/(rhoA l) sin(pi v t/l) written here: 2.4e-4 of the peak
    (tolerance 7e-4).  zeta from the logarithmic decrement in the free phase: 2.5e-5
    relative (tolerance 1e-4).  D_d and D_m count the crossing only (the free vibration
    reaches 1.146, more than the crossing's 1.0007): 5.8e-5 from the ODE's (tolerance 2e-4).
    The run lasts the crossing plus free_time."""
    zeta = 0.02
    T1 = 2 * math.pi / OMEGA1
    sc = paper_scenario(1.5, kappa=1e-7, recontact="ignore", n_modes=1, integrator="newmark", steps=170,
                        damping=zeta, free_time=10 * T1)
    l, rhoA = sc.beam.spans[0], sc.beam.rhoA[0]
    assert (l, sc.beam.EI[0], rhoA) == (SPAN, EI_S, RHOA_S)
    r = solve(sc)
    v, P = sc.speed.v0, (sc.vehicles[0].M1 + sc.vehicles[0].M2) * sc.g
    t_exit = l / v

    def rhs(t, z):
        f = -2 * P / (rhoA * l) * math.sin(math.pi * v * t / l) if t <= t_exit else 0.0
        return [z[1], f - 2 * zeta * OMEGA1 * z[1] - OMEGA1**2 * z[0]]

    t, first = np.unique(r.t, return_index=True)
    assert t[-1] == pytest.approx(t_exit + 10 * T1, rel=1e-12)
    on = t <= t_exit
    opts = dict(rtol=1e-12, atol=1e-18, method="DOP853")
    s1 = solve_ivp(rhs, (0.0, t_exit), [0.0, 0.0], t_eval=t[on], dense_output=True, **opts)
    s2 = solve_ivp(rhs, (t_exit, t[-1]), s1.y[:, -1], t_eval=t[~on], **opts)
    w_ref = np.concatenate([s1.y[0], s2.y[0]])          # Phi_1(l/2) = 1
    w = r.w[0][first]
    assert np.max(np.abs(w - w_ref)) < 7e-4 * np.max(np.abs(w_ref))
    free = t > r.crossing_time
    z = zeta_from_peaks(w[free], t[free])
    assert z.size >= 9
    assert np.max(np.abs(z / zeta - 1)) < 1e-4, z
    # magnification over the crossing: static P l^3/(48 EI) and P l/4; one mode's moment
    # at mid-span is EI (pi/l)^2 (-q)
    w_max = -s1.sol(np.linspace(0.0, t_exit, 100001))[0].min()
    assert r.Dd == pytest.approx(w_max / (P * l**3 / (48 * EI_S)), rel=2e-4)
    assert r.Dm == pytest.approx(w_max * EI_S * (math.pi / l) ** 2 / (P * l / 4), rel=2e-4)
    assert -w[free].min() > 1.1 * w_max      # so counting the free phase would change both


# --- the moving-force curve of Figs. 5-8 (vbi_kernels.bridge.moving_force) -----------------------
@pytest.mark.parametrize("alpha, Dd", [(0.1, 1.0965), (0.3, 1.4105), (0.5, 1.7054), (0.6, 1.7311), (0.8, 1.6762),
                                       (0.617, 1.7317)])
def test_the_moving_force_curve_is_frybas_series(alpha, Dd):
    """D_d against the series' published values (converged in modes: docs/readings.md,
    Reference values); D_m against this file's own truncated series, 2001 odd terms, at its
    peak found by a bounded search (l, EI, P drop out: alpha alone)."""
    got_d, got_m = moving_force_amplification(alpha)
    assert got_d == pytest.approx(Dd, abs=6e-5)
    if alpha in (0.3, 0.8):       # the moment's series is slow to sum: two speeds
        l, omega1 = 25.0, 20.0
        v = alpha * omega1 * l / math.pi
        M = series_peak(l / 2, 1.0, l, v, omega1, 2001, l / v)     # its truncation: ~5e-4 (1/n)
        assert got_m == pytest.approx(M / (l / 4), rel=1e-3)
