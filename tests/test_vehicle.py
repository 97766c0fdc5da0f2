"""Vehicle kernels against closed forms."""
import numpy as np
import pytest

from vbi_vehicle.errors import ParameterError
from vbi_bridge.steppers import Stepper
from vbi_vehicle.kinematics import SpeedLaw
from vbi_vehicle.vehicle import Fleet, Vehicle, contact_force, free_flight_exact, step_free

VEH = Vehicle(M1=2.5e4, M2=1.0e5, k=1.0e5 * 12.0**2, c=2 * 0.125 * 1.0e5 * 12.0)
G = 9.81


def fly(stepper, n, t_end, y0):
    fleet = Fleet.of([VEH])
    Y, Yd = np.array([[y0[0], y0[2]]]), np.array([[y0[1], y0[3]]])
    Ydd = step_free(stepper.consistent, 0.0, fleet, Y, Yd, np.zeros_like(Y), np.zeros(1), G)[2]
    out = [Y[0].copy()]
    for _ in range(n):
        Y, Yd, Ydd = step_free(stepper, t_end / n, fleet, Y, Yd, Ydd, np.zeros(1), G)
        out.append(Y[0].copy())
    return np.array(out)


@pytest.mark.parametrize("stepper", [Stepper.wilson(1.4), Stepper.newmark()], ids=["wilson", "newmark"])
def test_free_flight_matches_analytic_solution_under_gravity(stepper):
    y0 = (0.001, 0.2, -0.002, 0.05)          # y1, y1', y2, y2' at separation
    t_end, counts = 0.3, np.array([100, 200, 400, 800])
    t = np.linspace(0, t_end, counts[0] + 1)
    y1, y2 = free_flight_exact(VEH, t, *y0, g=G)
    exact = np.stack([y1, y2], -1)
    err = [np.max(np.abs(fly(stepper, n, t_end, y0)[:: n // counts[0]] - exact)) for n in counts]
    order = np.polyfit(np.log(1.0 / counts), np.log(err), 1)[0]
    assert 1.9 < order < 2.1
    assert err[-1] < 1e-4 * np.max(np.abs(exact))


def test_analytic_free_flight_is_consistent():
    """The closed form itself: centre of mass falls at g, equations of motion hold."""
    t = np.linspace(0, 0.5, 2001)
    y1, y2 = free_flight_exact(VEH, t, 0.0, 0.1, 0.0, 0.0, g=G)
    dt = t[1] - t[0]
    acc = lambda y: (y[2:] - 2 * y[1:-1] + y[:-2]) / dt**2      # noqa: E731
    vel = lambda y: (y[2:] - y[:-2]) / (2 * dt)                 # noqa: E731
    ycm = (VEH.M1 * y1 + VEH.M2 * y2) / (VEH.M1 + VEH.M2)
    np.testing.assert_allclose(acc(ycm), -G, rtol=1e-4)
    body = VEH.M2 * acc(y2) + VEH.c * (vel(y2) - vel(y1)) + VEH.k * (y2 - y1)[1:-1]
    assert np.max(np.abs(body)) < 1e-3 * VEH.M2 * G
    # at separation (p_c = 0 in contact with the wheel at rest on a still deck) nothing jumps:
    # free-flight accelerations from equilibrium are zero for the body and -(M1+M2) g / M1 + ... = 0 only with preload
    a1 = (VEH.k * (0.0 - 0.0) - (VEH.M1 + VEH.M2) * G) / VEH.M1
    assert contact_force(VEH.M1, VEH.M2, a1, 0.0, G) == pytest.approx(0.0, abs=1e-9)


def test_contact_force_static_and_dynamic():
    assert contact_force(2.0, 3.0, 0.0, 0.0, 10.0) == 50.0
    assert contact_force(2.0, 3.0, 1.0, -2.0, 10.0) == 50.0 + 2.0 - 6.0


def test_from_ratios_gives_the_paper_parameters():
    v = Vehicle.from_ratios(1.25e5, 0.25, 12.0, 0.125)
    assert v.M1 / v.M2 == pytest.approx(0.25)
    assert v.M1 + v.M2 == pytest.approx(1.25e5)
    assert np.sqrt(v.k / v.M2) == pytest.approx(12.0)
    assert v.c / (2 * v.M2 * 12.0) == pytest.approx(0.125)


@pytest.mark.parametrize("field, kwargs", [("M1", dict(M1=-1.0)), ("M2", dict(M2=0.0)), ("k", dict(k=float("nan"))),
                                           ("c", dict(c=-1.0)), ("offset", dict(offset=-2.0))])
def test_bad_vehicle_named(field, kwargs):
    args = dict(M1=1.0, M2=1.0, k=1.0, c=0.0, offset=0.0) | kwargs
    with pytest.raises(ParameterError) as exc:
        Vehicle(**args)
    assert exc.value.field == field


def test_speed_law():
    law = SpeedLaw(10.0, a=2.0)
    t = law.time_at(25.0, offset=5.0)
    assert law.position(t, 5.0) == pytest.approx(25.0)
    assert law.speed(t) == pytest.approx(10.0 + 2.0 * t)
    with pytest.raises(ParameterError) as exc:
        SpeedLaw(10.0, a=-1.0).time_at(60.0)
    assert exc.value.field == "a"
    with pytest.raises(ParameterError):
        SpeedLaw(0.0)
