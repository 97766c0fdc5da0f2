"""The general linear vehicle (vbi_kernels.vehicle.linear) and its presets, against things
derived independently: the 2-DOF model, closed forms, the lever rule and the least
complementary energy of the suspension springs."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from master.scenario import paper_scenario
from vbi_kernels.common.errors import ParameterError
from vbi_kernels.vehicle.linear import Axle, Body, Connection, LinearVehicle, convoy
from vbi_kernels.vehicle.model import Fleet, Vehicle, contact_force, free_matrices
from vbi_kernels.vehicle.presets import PRESETS, ice3_car, paper_quarter_car, preset, three_axle_truck

G = 9.81
VEH = Vehicle(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0, offset=4.0)
SWAP = [1, 0]                       # (y1, y2) of model.py <-> (z0 = y2, y0 = y1) here


def close(a, b, rtol=1e-12):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * np.max(np.abs(b)))


def moments_about_front_axle(vehicle, bodies, axles):
    """(sum W_i x_i, g sum m_j x_j) over every mass, bodies and axles."""
    W = vehicle.static_loads(G)
    return W @ np.array([a.x for a in axles]), G * sum(p.mass * p.x for p in (*bodies, *axles))


def spring_shared_loads(body, axles):
    """Static axle loads of one rigid body on n >= 2 axle springs, found without K: the
    suspension forces F minimise the complementary energy sum F_i^2 / (2 k_i) subject to
    equilibrium, sum F = m g and sum F x = m g x_c (a weighted least-norm problem,
    F = D A^T (A D A^T)^-1 b); each axle adds its own weight."""
    A = np.array([[1.0] * len(axles), [a.x for a in axles]])
    D = np.diag([a.k for a in axles])
    b = body.mass * G * np.array([1.0, body.x])
    F = D @ A.T @ np.linalg.solve(A @ D @ A.T, b)
    return F + G * np.array([a.mass for a in axles])


# -- the quarter car is the paper's 2-DOF vehicle ----------------------------------------
def test_quarter_car_has_the_2dof_matrices_and_load():
    lv = LinearVehicle.from_vehicle(VEH)
    M, C, K = (a[0] for a in free_matrices(Fleet.of([VEH])))
    for mine, theirs in ((lv.M, M), (lv.C, C), (lv.K, K)):
        close(mine, theirs[np.ix_(SWAP, SWAP)])
    close(lv.static_loads(G), Fleet.of([VEH]).weight(G))
    assert lv.labels == ("z0", "y0") and lv.axle_dofs == (1,) and lv.body_dofs == (0,)
    assert lv.positions.tolist() == [VEH.offset]


def test_quarter_car_frequencies_are_the_closed_form():
    lv = LinearVehicle.from_vehicle(VEH)
    close(lv.natural_frequencies(held=True), [np.sqrt(VEH.k / VEH.M2)])       # wheel on a rigid road
    mu = VEH.M1 * VEH.M2 / (VEH.M1 + VEH.M2)                                  # free: rigid lift + stretch
    np.testing.assert_allclose(lv.natural_frequencies(held=False), [0.0, np.sqrt(VEH.k / mu)],
                               rtol=1e-12, atol=1e-5)


def test_quarter_car_contact_force_is_eq_1():
    """With the body equation satisfied, the axle row gives p_c = (M1+M2) g + M1 y1'' + M2 y2''."""
    lv = LinearVehicle.from_vehicle(VEH)
    rng = np.random.default_rng(1)
    y1, y2, y1d, y2d, y1dd = rng.normal(size=(5, 7)) * [[1e-3], [1e-3], [1e-2], [1e-2], [1.0]]
    y2dd = -(VEH.c * (y2d - y1d) + VEH.k * (y2 - y1)) / VEH.M2
    p = lv.contact_forces(np.stack([y2, y1], -1), np.stack([y2d, y1d], -1), np.stack([y2dd, y1dd], -1), G)
    close(p[:, 0], contact_force(VEH.M1, VEH.M2, y1dd, y2dd, G), rtol=1e-10)


def test_forces_and_contact_forces_are_inverse():
    """For a motion obeying the body equations (any axle motion), f(p(q, q', q'')) is
    M q'' + C q' + K q on every row."""
    lv = three_axle_truck()
    b, a = list(lv.body_dofs), list(lv.axle_dofs)
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.normal(size=(3, 4, lv.n_dofs))
    rest = qdd[:, a] @ lv.M[np.ix_(a, b)] + qd @ lv.C[:, b] + q @ lv.K[:, b]
    qdd[:, b] = -np.linalg.solve(lv.M[np.ix_(b, b)], rest.T).T
    P = lv.contact_forces(q, qd, qdd, G)
    close(lv.forces(P, G), qdd @ lv.M + qd @ lv.C + q @ lv.K, rtol=1e-9)
    assert np.all(lv.forces(lv.static_loads(G), G) == 0.0)           # at rest on the road: nothing moves
    close(lv.forces(0.0, G)[a], -lv.static_loads(G))                 # in flight the whole weight pulls


def test_paper_preset_is_the_paper_scenarios_vehicle():
    lv, v = paper_quarter_car(), paper_scenario().vehicles[0]
    ref = LinearVehicle.from_vehicle(v)
    for name in ("M", "C", "K"):
        assert np.array_equal(getattr(lv, name), getattr(ref, name))
    close(lv.static_loads(G), [(v.M1 + v.M2) * G])
    assert v.M1 + v.M2 == pytest.approx(125000.0) and v.M1 / v.M2 == pytest.approx(0.25)


# -- half car: decoupled axles and the lever rule ---------------------------------------
def half(m, a, b, J, mf, mr, kf, kr, cf=0.0, cr=0.0):
    return LinearVehicle.assemble([Body(m, a, J)], [Axle(mf, 0.0, kf, cf), Axle(mr, a + b, kr, cr)])


@settings(derandomize=True, max_examples=40, deadline=None)
@given(m=st.floats(1e3, 5e4), a=st.floats(0.5, 6.0), b=st.floats(0.5, 6.0), mf=st.floats(100, 3000),
       mr=st.floats(100, 3000), kf=st.floats(1e5, 5e6), kr=st.floats(1e5, 5e6))
def test_decoupled_half_car_is_two_quarter_cars(m, a, b, mf, mr, kf, kr):
    """J = m a b: the body's mass splits into m b/L over the front axle and m a/L over the
    rear with no coupling (kinetic energy in the end-point motions has no cross term), so
    each end is a quarter car."""
    L = a + b
    lv = half(m, a, b, m * a * b, mf, mr, kf, kr)
    quarters = [Vehicle(M1=mf, M2=m * b / L, k=kf), Vehicle(M1=mr, M2=m * a / L, k=kr)]
    held = sorted(np.sqrt(q.k / q.M2) for q in quarters)
    free = sorted([0.0, 0.0] + [np.sqrt(q.k * (q.M1 + q.M2) / (q.M1 * q.M2)) for q in quarters])
    np.testing.assert_allclose(lv.natural_frequencies(held=True), held, rtol=1e-9)
    np.testing.assert_allclose(lv.natural_frequencies(held=False), free, rtol=1e-8, atol=1e-5)


def test_half_car_static_loads_are_the_lever_rule():
    m, a, b, mf, mr = 16000.0, 3.3, 2.2, 700.0, 1100.0
    for kf, kr in ((4e5, 1e6), (1e6, 1e5), (3e6, 3e6)):         # determinate: the springs do not matter
        lv = half(m, a, b, 9e4, mf, mr, kf, kr)
        close(lv.static_loads(G), G * np.array([m * b / (a + b) + mf, m * a / (a + b) + mr]), rtol=1e-11)
    close(PRESETS["half-car"]().static_loads(G), G * np.array([7100.0, 10700.0]), rtol=1e-11)


# -- statically indeterminate and multi-body vehicles ------------------------------------
TRUCK_BODY = Body(22000.0, 3.9, 1.6e5)
TRUCK_AXLES = (Axle(700.0, 0.0, 6.0e5, 1.5e4), Axle(1000.0, 4.6, 1.2e6, 2e4), Axle(1000.0, 5.95, 1.2e6, 2e4))


def test_three_axle_truck_shares_its_load_by_the_springs():
    lv = three_axle_truck()
    assert lv.n_dofs == 5 and lv.n_axles == 3
    close(lv.M, LinearVehicle.assemble([TRUCK_BODY], TRUCK_AXLES).M)   # the preset is what this test assumes
    close(lv.K, LinearVehicle.assemble([TRUCK_BODY], TRUCK_AXLES).K)
    W = lv.static_loads(G)
    close(W, spring_shared_loads(TRUCK_BODY, TRUCK_AXLES), rtol=1e-10)
    close(W.sum(), lv.weight(G))
    close(*moments_about_front_axle(lv, [TRUCK_BODY], TRUCK_AXLES), rtol=1e-11)
    # a stiffer rear tandem axle takes more: the loads depend on the springs
    stiff = LinearVehicle.assemble([TRUCK_BODY], TRUCK_AXLES[:2] + (Axle(1000.0, 5.95, 5e6),))
    assert stiff.static_loads(G)[2] > W[2]


@settings(derandomize=True, max_examples=60, deadline=None)
@given(data=st.data(), n=st.integers(2, 5))
def test_any_body_on_axle_springs_matches_least_complementary_energy(data, n):
    span = data.draw(st.floats(1.0, 20.0))
    xs = [0.0] + sorted(data.draw(st.floats(0.0, span)) for _ in range(n - 2)) + [span]
    axles = [Axle(data.draw(st.floats(50, 3000)), x, data.draw(st.floats(1e5, 1e7))) for x in xs]
    mass, x, inertia = (data.draw(st.floats(*bounds)) for bounds in ((1e3, 6e4), (-2.0, span + 2.0), (1e3, 1e6)))
    body = Body(mass, x, inertia)
    W = spring_shared_loads(body, axles)
    if np.any(W <= 0.0):               # some axle would lift off: refused, naming the loads
        with pytest.raises(ParameterError) as exc:
            LinearVehicle.assemble([body], axles)
        assert exc.value.field == "static_loads"
        return
    lv = LinearVehicle.assemble([body], axles)
    close(lv.static_loads(G), W, rtol=1e-8)
    close(lv.static_loads(G).sum(), G * (body.mass + sum(a.mass for a in axles)), rtol=1e-12)


def test_ice3_car_loads_by_levels_and_has_10_dofs():
    lv = ice3_car()
    assert lv.n_dofs == 10 and lv.n_axles == 4
    assert lv.labels == ("z0", "theta0", "z1", "theta1", "z2", "theta2", "y0", "y1", "y2", "y3")
    # determinate level by level: car body on two pivots, each bogie on two wheelsets
    car, bogie, wheelset = 47800.0, 3500.0, 1800.0
    close(lv.static_loads(G), np.full(4, G * (car / 4 + bogie / 2 + wheelset)), rtol=1e-11)
    close(lv.static_loads(G).sum(), lv.weight(G))
    close(lv.static_loads(G) @ np.array(lv.axle_x), G * (car * 9.9375 + bogie * (1.25 + 18.625)
                                                          + wheelset * sum(lv.axle_x)), rtol=1e-11)


def test_an_off_centre_car_body_by_the_lever_rule_and_moment_balance():
    pivots, base = (1.25, 18.625), 2.5
    bodies = [Body(40000.0, 8.0, 2e6), Body(3000.0, pivots[0], 2000.0), Body(3200.0, pivots[1], 2500.0)]
    axles = [Axle(1700.0, 0.0, 2e6, body=1), Axle(1800.0, base, 1e6, body=1),
             Axle(1900.0, 17.375, 3e6, body=2), Axle(2000.0, 19.875, 2e6, body=2)]
    lv = LinearVehicle.assemble(bodies, axles, [Connection(0, 1, pivots[0], 5e5), Connection(0, 2, pivots[1], 8e5)])
    span = pivots[1] - pivots[0]
    pivot = G * bodies[0].mass * np.array([pivots[1] - bodies[0].x, bodies[0].x - pivots[0]]) / span
    hand = []
    for j, (p, b) in enumerate(zip(pivot, bodies[1:])):      # bogie centre of mass at its pivot: halves
        hand += [(p + G * b.mass) / 2 + G * axles[2 * j + i].mass for i in (0, 1)]
    close(lv.static_loads(G), hand, rtol=1e-11)
    close(*moments_about_front_axle(lv, bodies, axles), rtol=1e-11)


# -- every preset -----------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_well_formed(name):
    lv = preset(name)
    M, C, K = lv.M, lv.C, lv.K
    for A in (M, C, K):
        assert np.array_equal(A, A.T)
    assert np.linalg.eigvalsh(M).min() > 0.0
    for A in (C, K):                                   # semi-definite up to rounding
        lam = np.linalg.eigvalsh(A)
        assert lam.min() >= -1e-9 * lam.max()
    W = lv.static_loads(G)
    assert np.all(W > 0.0)
    close(W.sum(), lv.weight(G), rtol=1e-11)
    assert np.max(np.abs(K @ lv.translation)) <= 1e-9 * np.max(np.abs(K))    # a rigid lift stretches nothing
    assert lv.axle_x[0] == 0.0 and all(x >= 0.0 for x in lv.axle_x)
    assert np.all(lv.natural_frequencies(held=True) > 0.0)
    free, held = lv.split()
    assert set(held) == set(lv.axle_dofs) and set(free) == set(lv.body_dofs)


def test_split_frees_the_axles_in_flight():
    lv = ice3_car()
    free, held = lv.split([True, False, True, True])
    assert held == (6, 8, 9) and free == (0, 1, 2, 3, 4, 5, 7)
    with pytest.raises(ParameterError) as exc:
        lv.split([True, False])
    assert exc.value.field == "in_contact"


def test_matrices_given_directly_equal_the_assembled_vehicle():
    lv = three_axle_truck()
    again = LinearVehicle(lv.M.tolist(), lv.C, lv.K, lv.axle_dofs, lv.axle_x, lv.translation, offset=2.0)
    close(again.static_loads(G), lv.static_loads(G))
    close(again.natural_frequencies(), lv.natural_frequencies())
    assert again.labels == ("q0", "q1", "q2", "q3", "q4") and again.positions[0] == 2.0


# -- bad input: each error names its field and the value given ----------------------------
@pytest.mark.parametrize("field, value, make", [
    ("body_mass", -1.0, lambda: Body(-1.0)),
    ("body_x", "ahead", lambda: Body(1.0, "ahead")),
    ("body_inertia", 0.0, lambda: Body(1.0, 0.0, 0.0)),
    ("axle_mass", 0.0, lambda: Axle(0.0, 0.0, 1e6)),
    ("axle_x", -0.5, lambda: Axle(100.0, -0.5, 1e6)),
    ("axle_k", 0.0, lambda: Axle(100.0, 0.0, 0.0)),
    ("axle_c", -1.0, lambda: Axle(100.0, 0.0, 1e6, -1.0)),
    ("axle_body", 1.5, lambda: Axle(100.0, 0.0, 1e6, body=1.5)),
    ("connection_lower", 0, lambda: Connection(0, 0, 1.0, 1e6)),
    ("connection_k", -2.0, lambda: Connection(0, 1, 1.0, -2.0)),
    ("axle_body", 3, lambda: LinearVehicle.assemble([Body(1e4)], [Axle(100.0, 0.0, 1e6, body=3)])),
    ("connection_upper", 2, lambda: LinearVehicle.assemble([Body(1e4), Body(1e3)], [Axle(100.0, 0.0, 1e6, body=1)],
                                                           [Connection(2, 1, 0.0, 1e6)])),
    ("offset", -1.0, lambda: LinearVehicle.assemble([Body(1e4)], [Axle(100.0, 0.0, 1e6)], offset=-1.0)),
    ("axle_x", (1.0,), lambda: LinearVehicle.assemble([Body(1e4, 1.0)], [Axle(100.0, 1.0, 1e6)])),
    ("bodies", [], lambda: LinearVehicle.assemble([], [Axle(100.0, 0.0, 1e6)])),
    ("axle_x", 2.0, lambda: LinearVehicle.assemble([Body(1e4)], [Axle(100.0, 0.0, 1e6), Axle(100.0, 2.0, 1e6)])),
    ("connection_x", 1.0, lambda: LinearVehicle.assemble([Body(1e4, 0.0, 1e4), Body(1e3)],
                                                         [Axle(100.0, 0.0, 1e6, body=1)], [Connection(0, 1, 1.0, 1e6)])),
    ("vehicle_preset", "tram", lambda: preset("tram")),
])
def test_bad_parameters_are_named(field, value, make):
    with pytest.raises(ParameterError) as exc:
        make()
    assert (exc.value.field, exc.value.value) == (field, value)
    assert field in str(exc.value) and repr(value) in str(exc.value)


def test_an_unsupported_body_is_a_mechanism():
    """A pitching body on one axle only would rotate freely: K on the body DOFs is singular."""
    with pytest.raises(ParameterError) as exc:
        LinearVehicle.assemble([Body(1e4, 0.0, 1e4)], [Axle(100.0, 0.0, 1e6)])
    assert exc.value.field == "K" and "body DOFs" in exc.value.reason


def test_a_centre_of_mass_beyond_the_axles_lifts_one():
    with pytest.raises(ParameterError) as exc:
        LinearVehicle.assemble([Body(1e4, 8.0, 5e4)], [Axle(100.0, 0.0, 1e6), Axle(100.0, 5.0, 1e6)])
    assert exc.value.field == "static_loads" and exc.value.value[0] < 0.0 < exc.value.value[1]


Q = LinearVehicle.from_vehicle(VEH)
BAD_MATRICES = [
    ("M", dict(M=np.ones((2, 3)))),
    ("M", dict(M=[[1.0, 0.0], [0.0, -1.0]])),
    ("M", dict(M=[[1.0, 2.0], [2.0, 1.0]])),                                  # indefinite
    ("K", dict(K=[[1.0, -1.0], [-1.1, 1.0]])),                                # not symmetric
    ("K", dict(K=[[1.0, 2.0], [2.0, 1.0]])),                                  # indefinite
    ("K", dict(K=np.eye(3))),
    ("C", dict(C=[[np.inf, 0.0], [0.0, 1.0]])),
    ("axle_dofs", dict(axle_dofs=(2,))),
    ("axle_dofs", dict(axle_dofs=(1, 1))),
    ("axle_x", dict(axle_x=(0.0, 1.0))),
    ("translation", dict(translation=[1.0, 0.0])),
    ("translation", dict(translation=[0.5, 1.0])),                             # K r = 0 fails
    ("labels", dict(labels=("a",))),
]


@pytest.mark.parametrize("field, change", BAD_MATRICES, ids=[f"{f}-{i}" for i, (f, _) in enumerate(BAD_MATRICES)])
def test_bad_matrices_are_named(field, change):
    args = dict(M=Q.M, C=Q.C, K=Q.K, axle_dofs=Q.axle_dofs, axle_x=Q.axle_x, translation=Q.translation)
    args.update(change)
    with pytest.raises(ParameterError) as exc:
        LinearVehicle(**args)
    assert exc.value.field == field
    assert exc.value.value is change[field]                    # what was given, as given


def test_a_convoy_is_its_copies_side_by_side():
    """linear.convoy of three half cars: block-diagonal matrices, each copy's static loads,
    frequencies (three times each) and positions (its offset plus its own axle_x); one copy
    is the vehicle itself at its offset; bad offsets are named."""
    car = PRESETS["half-car"]()
    fleet = convoy(car, (4.0, 0.0, 20.5))
    n = car.n_dofs
    for k in range(3):
        block = slice(k * n, (k + 1) * n)
        np.testing.assert_array_equal(fleet.K[block, block], car.K)
    assert np.count_nonzero(fleet.M) == 3 * np.count_nonzero(car.M)
    np.testing.assert_allclose(fleet.static_loads(), np.tile(car.static_loads(), 3), rtol=1e-13)
    np.testing.assert_allclose(fleet.natural_frequencies(), np.sort(np.tile(car.natural_frequencies(), 3)), rtol=1e-10)
    np.testing.assert_allclose(fleet.positions, [4.0, 9.5, 0.0, 5.5, 20.5, 26.0], rtol=0, atol=1e-14)
    assert fleet.axle_dofs == (2, 3, 6, 7, 10, 11) and fleet.labels[4] == "z0.2"
    one = convoy(car, (7.0,))
    assert one.offset == 7.0 and np.array_equal(one.K, car.K)
    with pytest.raises(ParameterError, match="offsets"):
        convoy(car, (0.0, -1.0))
    with pytest.raises(ParameterError, match="at least one copy"):
        convoy(car, ())
