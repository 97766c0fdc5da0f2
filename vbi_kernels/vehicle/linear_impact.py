"""Perfectly plastic impact of axles of a ``LinearVehicle`` on the deck (docs/vehicles-impact.md).

The multi-axle counterpart of ``master.impact.plastic_impulses`` (docs/readings.md, Impact;
docs/vehicles.md, A following axle meeting a deflected deck).  Impulses J (N s, one per
axle, up on the axle, down on the deck) act in an instant: positions and forces do not
change, only velocities,

    vehicle   qd  -> qd + M^-1 E J          (E: the axle columns of the identity)
    deck      u'  -> u' - A J               (A: the deck's impulse mobility between the axle
                                             points, ModalBridge.mobility_matrix; 0 off it)

Springs and dampers carry finite forces, so no impulse: only M couples the axles to the
bodies, and for an assembled vehicle (M diagonal) an impulse moves its own axle alone.

The striking axles S close their approach velocity v = u' - y' (deck minus axle, > 0 when
they meet), the held axles H (already in contact) keep theirs; axles in neither take no
impulse.  With G = E^T M^-1 E + A over S u H:

    G J = r,   r = v on S, 0 on H.

G is symmetric positive definite: E^T M^-1 E is a principal block of M^-1 (M is SPD) and
A = Phi^T diag(1/m_j) Phi is a Gram matrix, positive semi-definite.  The contact is
unilateral for S: a striking axle whose J would be < 0 would have to pull the deck; it is
dropped from S (J = 0, it moves off the deck after the others' impulses) and the rest is
re-solved, by Murty's least-index principal pivoting: it ends at the unique solution of
the linear complementarity problem (G is a P-matrix) with every J_S >= 0 and no dropped
axle still approaching.  H is bilateral (as ``CoupledSystem.plastic``): a held axle may
take a negative reaction; ``PlasticImpact.held_pulling`` names those.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import LinAlgError, block_diag, cho_factor, cho_solve

from ..common.errors import ParameterError
from .linear import SYMMETRY_RTOL, LinearVehicle
from .linear_phases import LinearState

__all__ = ["PlasticImpact", "fleet_mobility", "vehicle_mobility", "plastic_impact", "apply_impulses"]

SIGN_RTOL = 1e-12     # J < 0 or a gap still closing by more than rounding of the solve


@dataclass(frozen=True)
class PlasticImpact:
    """The outcome of ``plastic_impact``.

    J : (n_axles,)    impulse on each axle (N s, up; down on the deck), 0 off S u H and
                      for dropped axles
    dqd : (n,)        the vehicle's velocity jump, M^-1 E J
    deck_dud : (n_axles,)  the deck's velocity jump under each axle, -A J (m/s)
    struck : tuple    the axles of S that strike (J >= 0, relative velocity closed)
    dropped : tuple   the axles of S that would pull (J < 0): left off, J = 0
    held_pulling : tuple  the axles of H whose reaction J < 0 (kept on the deck regardless)
    energy_lost : float   kinetic energy lost by vehicle + deck (J), see ``plastic_impact``
    """

    J: np.ndarray
    dqd: np.ndarray
    deck_dud: np.ndarray
    struck: tuple
    dropped: tuple
    held_pulling: tuple
    energy_lost: float


def fleet_mobility(fleet) -> np.ndarray:
    """E^T M^-1 E of every vehicle of a ``LinearFleet``, block-diagonal over its axles (1/kg):
    an impulse on an axle moves the axles of its own vehicle only."""
    return block_diag(*(vehicle_mobility(v) for v in fleet.vehicles))


def vehicle_mobility(vehicle: LinearVehicle) -> np.ndarray:
    """E^T M^-1 E (1/kg), (n_axles, n_axles): the axle velocity jumps per unit axle
    impulse.  diag(1/m_a) for an assembled vehicle (M diagonal)."""
    return _inverse_columns(vehicle)[list(vehicle.axle_dofs)]


def plastic_impact(vehicle: LinearVehicle, qd, strike, held, ud, mobility, convective=0.0) -> PlasticImpact:
    """Perfectly plastic impact of the axles ``strike`` (S) while the axles ``held`` (H)
    stay on the deck.

    vehicle : the LinearVehicle;  qd : (n,) its velocities just before
    strike, held : disjoint iterables of axle indices
    ud : (n_axles,) the deck's surface rate u' under each axle before (m/s, eq. 53)
    mobility : (n_axles, n_axles) the deck's impulse mobility A between the axle points
        (1/kg, symmetric, positive semi-definite; rows and columns 0 off the deck)
    convective : (n_axles,) or a number: the convective part c = v (w_x + r') of u' (m/s),
        used only for the energy: the material deck velocity is u' - c

    Energy: with a = u' - c - y' the material approach velocity, the kinetic energy of
    vehicle + deck falls by  a^T J - 1/2 J^T G J = a^T J - 1/2 r^T J.  For c = 0 and the
    held axles on the deck (v_H = 0) that is the closed form 1/2 r^T G^-1 r = 1/2 v^T J.
    """
    n_axles = vehicle.n_axles
    S, H = _axle_set("strike", strike, n_axles), _axle_set("held", held, n_axles)
    if set(S) & set(H):
        raise ParameterError("held", tuple(H), f"must not contain a striking axle (strike = {tuple(S)})")
    qd = _vector("qd", qd, vehicle.n_dofs)
    ud = _vector("ud", ud, n_axles)
    c = _vector("convective", np.broadcast_to(np.asarray(convective, dtype=float), (n_axles,)), n_axles)
    A = _mobility(mobility, n_axles)

    inv_E = _inverse_columns(vehicle)                     # M^-1 E, (n, n_axles)
    G_all = inv_E[list(vehicle.axle_dofs)] + A
    v = ud - qd[list(vehicle.axle_dofs)]                  # approach velocity, deck minus axle
    J = np.zeros(n_axles)
    active = list(S)                                      # Murty: start with every striker on
    for _ in range(2 ** len(S) + 1):                      # finite for a P-matrix; guard only
        rows = active + list(H)
        J = np.zeros(n_axles)
        if rows:
            r = np.concatenate([v[active], np.zeros(len(H))])
            J[rows] = _spd_solve(G_all[np.ix_(rows, rows)], r)
        w = v - G_all @ J                                 # approach velocity after, each axle
        J_tol = SIGN_RTOL * max(np.max(np.abs(J)), np.finfo(float).tiny)
        w_tol = SIGN_RTOL * max(np.max(np.abs(v[list(S)])) if S else 0.0, np.finfo(float).tiny)
        wrong = [i for i in S if (i in active and J[i] < -J_tol) or (i not in active and w[i] > w_tol)]
        if not wrong:
            break
        i = min(wrong)                                    # least index: no cycling
        active = sorted(set(active) ^ {i})
    else:
        raise RuntimeError(f"plastic impact of axles {S}: principal pivoting did not terminate")

    target = np.zeros(n_axles)
    target[active] = v[active]
    return PlasticImpact(
        J=J, dqd=inv_E @ J, deck_dud=-(A @ J), struck=tuple(active),
        dropped=tuple(i for i in S if i not in active),
        held_pulling=tuple(i for i in H if J[i] < -SIGN_RTOL * max(np.max(np.abs(J)), np.finfo(float).tiny)),
        energy_lost=float((v - c) @ J - 0.5 * target @ J))


def apply_impulses(vehicle: LinearVehicle, state: LinearState, J) -> LinearState:
    """``state`` just after axle impulses J (N s, (n_axles,)): qd + M^-1 E J; positions,
    accelerations and forces unchanged (as ``phases.impulse``).  The deck's modal velocities
    take ``ModalBridge.impulse`` with the same J."""
    J = _vector("J", J, vehicle.n_axles)
    qd = np.array(state.qd, dtype=float)
    if _diagonal(vehicle.M):        # each impulse moves its own axle: J / m_a, exactly
        axles = list(vehicle.axle_dofs)
        qd[axles] += J / np.diag(vehicle.M)[axles]
        return replace(state, qd=qd)
    return replace(state, qd=qd + _inverse_columns(vehicle) @ J)


# -- helpers ---------------------------------------------------------------------------
def _inverse_columns(vehicle):
    """M^-1 E by a Cholesky solve: M is SPD, and a non-diagonal M (a vehicle given by its
    matrices) couples an axle impulse into other DOFs."""
    E = np.zeros((vehicle.n_dofs, vehicle.n_axles))
    E[list(vehicle.axle_dofs), range(vehicle.n_axles)] = 1.0
    if _diagonal(vehicle.M):        # 1 / m_a exactly, as the 2-DOF vehicle's impulse
        return E / np.diag(vehicle.M)[:, None]
    return cho_solve(cho_factor(vehicle.M), E)


def _diagonal(M):
    return not np.any(M - np.diag(np.diag(M)))


def _spd_solve(G, r):
    try:
        return cho_solve(cho_factor(G), r)
    except LinAlgError:
        raise ParameterError("mobility", G, "E^T M^-1 E + A is not positive definite: the deck mobility "
                             "must be positive semi-definite") from None


def _axle_set(name, given, n_axles):
    try:
        axles = sorted(int(i) for i in given)
    except (TypeError, ValueError):
        raise ParameterError(name, given, "must be an iterable of axle indices") from None
    if len(set(axles)) != len(axles) or any(i < 0 or i >= n_axles for i in axles):
        raise ParameterError(name, given, f"must be distinct axle indices in 0..{n_axles - 1}")
    return axles


def _vector(name, given, n):
    x = np.asarray(given, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise ParameterError(name, given, f"must be {n} finite numbers")
    return x


def _mobility(given, n_axles):
    A = np.asarray(given, dtype=float)
    if A.shape != (n_axles, n_axles) or not np.all(np.isfinite(A)):
        raise ParameterError("mobility", given, f"must be a finite {n_axles} x {n_axles} matrix")
    if np.max(np.abs(A - A.T), initial=0.0) > SYMMETRY_RTOL * np.max(np.abs(A), initial=0.0):
        raise ParameterError("mobility", given, "must be symmetric")
    return 0.5 * (A + A.T)
