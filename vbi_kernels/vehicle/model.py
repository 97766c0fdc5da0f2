"""The 2-DOF vehicle of the paper (Fig. 1): unsprung M1 on the deck, sprung M2 on k and c.

Coordinates y1, y2 are upward from the static equilibrium positions (paper, section 2),
so gravity appears only through the preload it leaves out (docs/readings.md, Equilibrium
co-ordinates):

* contact (eq. 34 with y1 = u, the deck surface under the wheel):
      M2 y2'' + c (y2' - u') + k (y2 - u) = 0,   p_c = (M1+M2) g + M1 u'' + M2 y2''  (eq. 1)
* free flight and impact phase (eqs. 51, 59 in equilibrium coordinates):
      M1 y1'' - c (y2'-y1') - k (y2-y1) = -(M1+M2) g + P,   M2 y2'' + c (y2'-y1') + k (y2-y1) = 0
  with P = 0 in flight and the impact force P_im(t) during impact; at p_c = 0 both
  accelerations are continuous.

All functions are vectorised over a fleet of vehicles (arrays of shape (N,)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..common.errors import ParameterError, check_nonnegative, check_positive

__all__ = ["Vehicle", "Fleet", "contact_force", "step_contact", "step_free", "free_matrices",
           "free_flight_exact", "GRAVITY"]

GRAVITY = 9.81  # m/s^2, the default g


@dataclass(frozen=True)
class Vehicle:
    """One 2-DOF vehicle.

    Attributes
    ----------
    M1 : float  unsprung mass (kg), > 0
    M2 : float  sprung mass (kg), > 0
    k : float   suspension stiffness (N/m), > 0
    c : float   suspension damping (N s/m), >= 0
    offset : float  distance behind the front of the group (m), >= 0
    """

    M1: float
    M2: float
    k: float
    c: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        for name in ("M1", "M2", "k"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("c", "offset"):
            object.__setattr__(self, name, check_nonnegative(name, getattr(self, name)))

    @classmethod
    def from_ratios(cls, mass, kappa0, omega_v, zeta_v, offset=0.0):
        """From total mass (kg), kappa0 = M1/M2, omega_v = sqrt(k/M2) (rad/s), zeta_v = c/(2 M2 omega_v)."""
        mass = check_positive("vehicle mass", mass)
        kappa0 = check_positive("kappa0", kappa0)
        omega_v = check_positive("omega_v", omega_v)
        zeta_v = check_nonnegative("zeta_v", zeta_v)
        M2 = mass / (1.0 + kappa0)
        return cls(M1=kappa0 * M2, M2=M2, k=M2 * omega_v**2, c=2.0 * zeta_v * M2 * omega_v, offset=offset)


@dataclass(frozen=True)
class Fleet:
    """Arrays over the N vehicles of a group (each (N,), SI units as in Vehicle)."""

    M1: np.ndarray
    M2: np.ndarray
    k: np.ndarray
    c: np.ndarray
    offset: np.ndarray

    @classmethod
    def of(cls, vehicles) -> "Fleet":
        vehicles = tuple(vehicles)
        if not vehicles:
            raise ParameterError("vehicles", [], "at least one vehicle is needed")
        return cls(*(np.array([getattr(v, f) for v in vehicles], dtype=float)
                     for f in ("M1", "M2", "k", "c", "offset")))

    @property
    def n(self) -> int:
        return len(self.M1)

    def weight(self, g=GRAVITY):
        """Static axle loads (M1+M2) g (N)."""
        return (self.M1 + self.M2) * g

    def take(self, idx) -> "Fleet":
        return Fleet(*(getattr(self, f)[idx] for f in ("M1", "M2", "k", "c", "offset")))


def contact_force(M1, M2, y1dd, y2dd, g=GRAVITY):
    """Eq. (1): the upward force of the deck on the wheel, p_c (N)."""
    return (M1 + M2) * g + M1 * y1dd + M2 * y2dd


def step_contact(stepper, h, fleet, y2, y2d, y2dd, u_tau, ud_tau):
    """Sprung masses over one step with the wheels riding the surface (eq. 34, y1 = u).

    ``u_tau``, ``ud_tau`` are the surface elevation (m) and its total rate (m/s) under the
    wheels at the collocation time; arrays may carry trailing batch columns.
    """
    shape = (-1,) + (1,) * (np.ndim(u_tau) - 1)
    c, k = np.reshape(fleet.c, shape), np.reshape(fleet.k, shape)
    return stepper.step(h, fleet.M2, fleet.c, fleet.k, y2, y2d, y2dd, c * ud_tau + k * u_tau)


def free_matrices(fleet):
    """Stacks (N, 2, 2) of mass, damping and stiffness for the free vehicle, DOFs (y1, y2)."""
    n = fleet.n
    M = np.zeros((n, 2, 2))
    M[:, 0, 0], M[:, 1, 1] = fleet.M1, fleet.M2
    pattern = np.array([[1.0, -1.0], [-1.0, 1.0]])
    return M, fleet.c[:, None, None] * pattern, fleet.k[:, None, None] * pattern


def step_free(stepper, h, fleet, Y, Yd, Ydd, P_tau, g=GRAVITY):
    """Wheels and bodies in flight (P = 0) or under a wheel force P (N, upward), one step.

    Y, Yd, Ydd : (N, 2) arrays of (y1, y2) and their rates, or (N, K, 2) with K batch
    columns; P_tau : (N,) or (N, K), the wheel force at the collocation time.
    """
    M, C, K = free_matrices(fleet)
    if np.ndim(Y) == 3:
        M, C, K = M[:, None], C[:, None], K[:, None]
    f = np.zeros(np.broadcast_shapes(np.shape(Y), np.shape(P_tau) + (2,)))
    f[..., 0] = np.reshape(-fleet.weight(g), (-1,) + (1,) * (f.ndim - 2)) + P_tau
    return stepper.step(h, M, C, K, Y, Yd, Ydd, f)


def free_flight_exact(vehicle: Vehicle, t, y1, y1d, y2, y2d, g=GRAVITY):
    """Closed-form free flight from (y1, y1', y2, y2') at t = 0, for 0 < zeta < 1.

    The centre of mass falls freely; the stretch e = y2 - y1 is a damped oscillator,
    mu e'' + c e' + k e = M2 g with mu = M1 M2/(M1+M2).  Returns y1(t), y2(t).
    """
    M1, M2, k, c = vehicle.M1, vehicle.M2, vehicle.k, vehicle.c
    mass, mu = M1 + M2, M1 * M2 / (M1 + M2)
    t = np.asarray(t, dtype=float)
    ycm = (M1 * y1 + M2 * y2) / mass + (M1 * y1d + M2 * y2d) / mass * t - 0.5 * g * t**2
    wn, zeta = np.sqrt(k / mu), c / (2.0 * np.sqrt(k * mu))
    wd = wn * np.sqrt(1.0 - zeta**2)
    e_static = M2 * g / k
    e0, ed0 = (y2 - y1) - e_static, y2d - y1d
    e = e_static + np.exp(-zeta * wn * t) * (e0 * np.cos(wd * t) + (ed0 + zeta * wn * e0) / wd * np.sin(wd * t))
    return ycm - M2 / mass * e, ycm + M1 / mass * e
