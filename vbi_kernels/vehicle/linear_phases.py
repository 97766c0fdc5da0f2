"""One step of a ``LinearVehicle`` whose axles each have their own phase: contact, flight, impact.

The multi-axle counterpart of ``phases.py`` (same codes; equations in docs/vehicles.md,
Notes for the integration; the step in docs/vehicles-phases.md).  H are the DOFs of the
axles in CONTACT (held on the surface), F all others (bodies, axles in FLIGHT or IMPACT):

* a held axle goes from its state at the step's start to the surface's over the step,
  collocated as ``phases.contact_step`` does y1: y_tau = y_0 + theta (u_1 - y_0), likewise
  y' and y''; it ends on the surface, y, y', y'' = u, u', u'';
* the free DOFs take one step of the stepper on
      M_FF q_F'' + C_FF q_F' + K_FF q_F = f_F - (M_FH u_H'' + C_FH u_H' + K_FH u_H)
  with f_F = p - W on the free axles, p linear from its start value to P at the end (0 in
  FLIGHT), as ``phases.free_step``; 0 on the bodies;
* every deck force p is a load of the whole system, linear over the step like the
  stepper's loads: a free axle's is given, a held axle's is the unknown, found where the
  equations hold (t + theta h) as p_tau = W + rows_H(M q'' + C q' + K q) and carried to the
  end, p_1 = p_0 + (p_tau - p_0) / theta.  For any vehicle sum p = sum W + r^T M q''
  (momentum) then holds at every step's end if it held at the start (``initial_state``
  starts so); for the quarter car that is eq. (1), exactly.  Newmark (theta = 1) has p_1 =
  ``LinearVehicle.contact_forces`` of the end state; Wilson's end state does not satisfy
  the equations, so that differs, by O(h^2) (0.4 % of the half car's dynamic force range
  at h = 0.01 s), and would not be eq. (1).

States are (n,) or with trailing batch columns (n, K), p (n_axles,) or (n_axles, K); the
inputs (``phases.Inputs``, one value per axle) broadcast against them.  A step is affine in
its end inputs unless an axle is COMPLIANT: a free axle on its tyre (tyre.py's conventions),
its p linear from p_0 to the tyre force of the end state, solved jointly for all tyres
(``_tyre_end_forces``).  One phase per axle for all columns.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..common.steppers import Stepper
from .linear import LinearVehicle
from .model import GRAVITY
from .phases import COMPLIANT, CONTACT, FLIGHT, IMPACT, SENSITIVITY_STEP, Inputs
from .tyre import NEWTON_MAX_ITER, NEWTON_RTOL, Tyre, solve_excess_force, tyre_force

__all__ = ["RIGID_PHASES", "PHASES", "LinearState", "phase_step", "communication_step", "initial_state",
           "force_sensitivity"]

#: the phases an axle of a LinearVehicle can be in (codes of phases.py)
RIGID_PHASES = (CONTACT, FLIGHT, IMPACT)
#: with a tyre, COMPLIANT as well
PHASES = RIGID_PHASES + (COMPLIANT,)

#: theta = 1: its zero step gives the accelerations the equations require (Stepper.consistent)
_AT_ONCE = Stepper.newmark()


@dataclass(frozen=True)
class LinearState:
    """DOFs q (bodies' z, theta, then axles' y; m, rad, up from static equilibrium), their
    rates and accelerations, (n,) or (n, K); and the upward deck force on each axle p (N),
    (n_axles,) or (n_axles, K)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    p: np.ndarray


def phase_step(stepper, h, vehicle: LinearVehicle, phases, state: LinearState, end: Inputs,
               g=GRAVITY, tyre: Tyre | None = None) -> LinearState:
    """One step of length h (s; 0 is an instant, Stepper.step) with each axle in its phase
    (``phases``: a code of PHASES per axle, or one for all) and the inputs ``end`` at the
    step's end: surface u, u', u'' under each axle (used by the axles in CONTACT; u, u' by
    those in COMPLIANT) and the force P (by those in IMPACT).  COMPLIANT needs ``tyre``, the
    same for every axle, each with its static load W_i."""
    codes = _codes(vehicle, phases, tyre)
    n, na = vehicle.n_dofs, vehicle.n_axles
    trailing = {np.shape(a)[1:] for a in (state.q, state.qd, state.qdd, state.p, *end)}
    batch = trailing.pop() if len(trailing) == 1 else np.broadcast_shapes(*trailing)
    q0, qd0, qdd0 = (_lead(a, n, batch) for a in (state.q, state.qd, state.qdd))
    p0 = _lead(state.p, na, batch)
    u1, ud1, udd1, P1 = (_lead(a, na, batch) for a in end)
    W = _lead(vehicle.static_loads(g), na, batch)
    # the free axles' end forces: P in IMPACT, 0 in FLIGHT, the tyre's in COMPLIANT
    P_end = np.where(_lead(codes == IMPACT, na, batch), P1, 0.0)
    tyres = np.flatnonzero(codes == COMPLIANT)
    if tyres.size:
        dofs = [vehicle.axle_dofs[a] for a in tyres]
        # the step is affine in the tyres' end forces: the step with P = W on them ...
        P_end[tyres] = W[tyres]
        base = _step(stepper, h, vehicle, codes, q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W)
        # ... and its columns, the step from rest (no gravity, still deck) under unit end forces
        rest_q, rest_p = np.zeros((n, tyres.size)), np.zeros((na, tyres.size))
        unit = rest_p.copy()
        unit[tyres, np.arange(tyres.size)] = 1.0
        cols = _step(stepper, h, vehicle, codes, rest_q, rest_q, rest_q, rest_p, rest_p, rest_p, rest_p,
                     unit, rest_p)
        P_end[tyres] = _tyre_end_forces(tyre, W[tyres], u1[tyres] - base.q[dofs], ud1[tyres] - base.qd[dofs],
                                        cols.q[dofs], cols.qd[dofs])
        # the step itself with those forces (a slack tyre's axle moves exactly as in FLIGHT), by
        # the generic step: a tyre at the edge of slack can have no root (its damping's jump),
        # where a last-bit difference would pick another end force, so every column is
        # computed as it would be alone
        return _step(stepper, h, vehicle, codes, q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W)
    # rigid phases: the step by its matrix, one product
    return _affine_step(stepper, h, vehicle, codes, q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W)


#: each vehicle's step maps, by phase codes, step and stepper (_transfer); a few per vehicle
_TRANSFERS = weakref.WeakKeyDictionary()
MAX_TRANSFERS = 32


def _transfer(stepper, h, vehicle, codes):
    """(T, columns): the step ``_step`` as one matrix, [q1; q1'; q1''; p1] = T z with
    z = [q0; q0'; q0''; p0; u1; u1'; u1''; P_end; W], and each input's columns of T (slices
    by name).  The step is linear in all of them for fixed phases, h and stepper, so T is
    ``_step`` of the unit columns, built once and kept per vehicle (the oldest dropped
    beyond MAX_TRANSFERS: event steps each have their own h)."""
    n, na = vehicle.n_dofs, vehicle.n_axles
    key = (tuple(int(c) for c in codes), float(h), stepper.beta, stepper.gamma, stepper.theta)
    table = _TRANSFERS.get(vehicle)
    if table is None:
        table = _TRANSFERS[vehicle] = {}
    found = table.get(key)
    if found is None:
        names = ("q0", "qd0", "qdd0", "p0", "u1", "ud1", "udd1", "P_end", "W")
        sizes = (n, n, n, na, na, na, na, na, na)
        ends = np.cumsum((0,) + sizes)
        unit = np.eye(int(ends[-1]))
        end = _step(stepper, h, vehicle, codes, *(unit[a:b] for a, b in zip(ends[:-1], ends[1:])))
        T = np.vstack([end.q, end.qd, end.qdd, end.p])
        T.setflags(write=False)
        if len(table) >= MAX_TRANSFERS:
            del table[next(iter(table))]
        found = table[key] = (T, {name: slice(int(a), int(b)) for name, a, b in zip(names, ends[:-1], ends[1:])})
    return found


def _affine_step(stepper, h, vehicle, codes, q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W) -> LinearState:
    """``_step`` by its matrix (_transfer): one product for every batch column."""
    n = vehicle.n_dofs
    T, _ = _transfer(stepper, h, vehicle, codes)
    shape = q0.shape[1:]
    z = np.concatenate([a.reshape(a.shape[0], -1) for a in (q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W)])
    out = T @ z
    return LinearState(*(part.reshape((part.shape[0],) + shape) for part in
                         (out[:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:])))


def _step(stepper, h, vehicle, codes, q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W) -> LinearState:
    """The step with the free axles' end forces P_end given (all arrays (rows,) + batch)."""
    n, theta = vehicle.n_dofs, stepper.theta
    shape = q0.shape[1:]
    if len(shape) > 1:     # the batch axes as K columns: below, every operation is a row gather or a product
        q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W = (a.reshape(a.shape[0], -1) for a in
                                                      (q0, qd0, qdd0, p0, u1, ud1, udd1, P_end, W))
    batch = q0.shape[1:]
    part = _partition(vehicle, tuple(int(c) for c in codes))
    F, H, held, free = part.F, part.H, part.held, part.free

    # held axles: from their start state to the surface, collocated as phases.contact_step
    uH, udH, uddH = (stepper.at_collocation(a[H], b[held]) for a, b in ((q0, u1), (qd0, ud1), (qdd0, udd1)))
    # free axles: their force linear from p at the start to its end value
    P_free = P_end[free]
    P_tau = stepper.at_collocation(p0[free], P_free)
    f = np.zeros((len(F),) + batch)
    f[part.free_rows] = P_tau - W[free]
    f -= _dot(part.M_FH, uddH) + _dot(part.C_FH, udH) + _dot(part.K_FH, uH)

    x0, v0, a0 = q0[F], qd0[F], qdd0[F]
    if len(F):
        x1, v1, a1 = stepper.step_columns(h, part.M_FF, part.C_FF, part.K_FF, x0, v0, a0, f)
    else:
        x1, v1, a1 = x0, v0, a0

    # the free DOFs where the equations hold, t + theta h, on the stepper's trajectory
    tau = theta * h
    a_tau = a0 + theta * (a1 - a0)
    v_tau = v0 + tau * ((1.0 - stepper.gamma) * a0 + stepper.gamma * a_tau)
    x_tau = x0 + tau * v0 + tau * tau * ((0.5 - stepper.beta) * a0 + stepper.beta * a_tau)
    q_tau, qd_tau, qdd_tau = (np.empty((n,) + batch) for _ in range(3))
    for arr, onF, onH in ((q_tau, x_tau, uH), (qd_tau, v_tau, udH), (qdd_tau, a_tau, uddH)):
        arr[F], arr[H] = onF, onH
    # the held axles' force there, carried to the end like the stepper's loads
    p_tau = W[held] + _dot(part.M_H, qdd_tau) + _dot(part.C_H, qd_tau) + _dot(part.K_H, q_tau)
    p1 = np.empty((vehicle.n_axles,) + batch)
    p1[held] = p0[held] + (p_tau - p0[held]) / theta
    p1[free] = P_free

    q1, qd1, qdd1 = (np.empty((n,) + batch) for _ in range(3))
    for arr, onF, onH in ((q1, x1, u1), (qd1, v1, ud1), (qdd1, a1, udd1)):
        arr[F], arr[H] = onF, onH[held]
    if len(shape) > 1:
        q1, qd1, qdd1, p1 = (a.reshape((a.shape[0],) + shape) for a in (q1, qd1, qdd1, p1))
    return LinearState(q1, qd1, qdd1, p1)


@dataclass(frozen=True)
class _Partition:
    """A vehicle's DOFs split by its axles' phases (``LinearVehicle.split``) and the blocks
    of its matrices the step uses: built once per vehicle and phases (``_partition``)."""

    F: np.ndarray          # free DOFs
    H: np.ndarray          # held DOFs (the y of each axle in CONTACT)
    held: np.ndarray       # the axles in CONTACT
    free: np.ndarray       # the others
    free_rows: np.ndarray  # the free axles' rows among F
    M_FF: np.ndarray
    C_FF: np.ndarray
    K_FF: np.ndarray
    M_FH: np.ndarray
    C_FH: np.ndarray
    K_FH: np.ndarray
    M_H: np.ndarray        # the held rows, every column
    C_H: np.ndarray
    K_H: np.ndarray


#: each vehicle's partitions by phase codes, kept while the vehicle lives (a sweep makes new
#: vehicles run after run: a cache by identity that outlived them would grow with every run)
_PARTITIONS = weakref.WeakKeyDictionary()


def _partition(vehicle: LinearVehicle, codes: tuple) -> _Partition:
    """The partition of ``vehicle`` (immutable, hashed by identity: LinearVehicle has
    eq=False) for the phase ``codes`` of its axles, built once."""
    table = _PARTITIONS.get(vehicle)
    if table is None:
        table = _PARTITIONS[vehicle] = {}
    part = table.get(codes)
    if part is None:
        part = table[codes] = _new_partition(vehicle, codes)
    return part


def _new_partition(vehicle: LinearVehicle, codes: tuple) -> _Partition:
    on = np.array(codes) == CONTACT
    F, H = (np.array(dofs, dtype=int) for dofs in vehicle.split(on))
    held, free = np.flatnonzero(on), np.flatnonzero(~on)
    rows = {int(d): i for i, d in enumerate(F)}
    blocks = {}
    for name in ("M", "C", "K"):
        A = getattr(vehicle, name)
        blocks.update({f"{name}_FF": np.ascontiguousarray(A[np.ix_(F, F)]), f"{name}_FH": A[np.ix_(F, H)],
                       f"{name}_H": A[H]})
    return _Partition(F, H, held, free, np.array([rows[vehicle.axle_dofs[a]] for a in free], dtype=int), **blocks)


def communication_step(stepper, h, vehicle: LinearVehicle, phases, state: LinearState, start: Inputs,
                       end: Inputs, substeps=1, g=GRAVITY, tyre: Tyre | None = None) -> LinearState:
    """``substeps`` equal steps over h, the inputs linear from ``start`` (their values at
    the step's start) to ``end``: sub-step i ends with those i/n of the way (the last
    exactly with ``end``), as ``phases.communication_step``."""
    n = int(substeps)
    for i in range(1, n + 1):
        state = phase_step(stepper, h / n, vehicle, phases, state, end if i == n else start.ramp(end, i / n), g,
                           tyre)
    return state


def initial_state(vehicle: LinearVehicle, in_contact, u, ud, udd, P=0.0, g=GRAVITY) -> LinearState:
    """Static equilibrium relative to the surface: every axle at u (one value per axle, or
    (n_axles, K)) with y' = u', the bodies where they rest on them unstretched by a rigid
    lift (K_bb q_b = -K_ba u; 0 on a flat road) and still; the accelerations and forces
    consistent (the zero step at theta = 1): the axles ``in_contact`` (a bool per axle)
    held, the others free under P (N, up; 0 in flight).  For the quarter car this is
    ``phases.initial_state``: y1 = y2 = u, y1' = u', y2' = 0."""
    on = np.asarray(in_contact, dtype=bool)
    on = np.broadcast_to(on, (vehicle.n_axles,)) if on.ndim == 0 else on
    vehicle.split(on)                         # one flag per axle, else a ParameterError naming it
    batch = np.broadcast_shapes(*(np.shape(a)[1:] for a in (u, ud, udd, P)))
    u, ud, udd, P = (_lead(a, vehicle.n_axles, batch) for a in (u, ud, udd, P))
    bodies, axles = list(vehicle.body_dofs), list(vehicle.axle_dofs)
    q, qd = np.zeros((vehicle.n_dofs,) + batch), np.zeros((vehicle.n_dofs,) + batch)
    q[axles], qd[axles] = u, ud
    if bodies:
        lift = _dot(vehicle.K[np.ix_(bodies, axles)], u).reshape(len(bodies), -1)
        q[bodies] = -np.linalg.solve(vehicle.K[np.ix_(bodies, bodies)], lift).reshape((len(bodies),) + batch)
    p = np.where(_lead(on, vehicle.n_axles, batch), _lead(vehicle.static_loads(g), vehicle.n_axles, batch), P)
    rest = LinearState(q, qd, np.zeros_like(q), p)
    return phase_step(_AT_ONCE, 0.0, vehicle, np.where(on, CONTACT, IMPACT), rest, Inputs(u, ud, udd, P), g)


def force_sensitivity(stepper, h, vehicle: LinearVehicle, phases, substeps=1, state: LinearState | None = None,
                      start: Inputs | None = None, end: Inputs | None = None, g=GRAVITY,
                      tyre: Tyre | None = None) -> np.ndarray:
    """dp/d(end inputs), (n_axles, 4 n_axles): column 4 j + k is how the end-of-step deck
    forces of ``communication_step`` (h > 0) move with input k (u, u', u'', P) of axle j at
    the step's end (N/m, N s/m, N s^2/m, -).

    Rigid phases (CONTACT, FLIGHT, IMPACT): exact.  The step is affine in the end inputs,
    so this is the step of a vehicle at rest under unit end inputs without gravity, one
    column each; it depends on neither the state nor the start inputs (``state``,
    ``start``, ``end`` may be left out).  With an axle COMPLIANT (the tyres' end forces
    solve a nonlinear system): central differences of the whole step from ``state`` with
    ``start`` and ``end`` (all needed then), every input shifted in turn in one batch, by
    SENSITIVITY_STEP of each axle's static tyre deflection (over h, h^2 for the rates; of
    its static load for P), as ``phases.force_sensitivity``: exact to rounding for linear
    tyres that stay loaded (or slack) across the shift."""
    na = vehicle.n_axles
    columns = 4 * na
    codes = _codes(vehicle, phases, tyre)
    if not np.any(codes == COMPLIANT):
        unit = np.eye(columns).reshape(na, 4, columns)
        rest = LinearState(*(np.zeros((vehicle.n_dofs, columns)),) * 3, np.zeros((na, columns)))
        zero = np.zeros((na, columns))
        return communication_step(stepper, h, vehicle, codes, rest, Inputs(zero, zero, zero, zero),
                                  Inputs(*(unit[:, k] for k in range(4))), substeps, 0.0).p
    if state is None or start is None or end is None:
        raise ValueError("force_sensitivity of a COMPLIANT axle needs the step's state, start and end inputs")
    W = vehicle.static_loads(g)
    du = SENSITIVITY_STEP * np.asarray(tyre.static_deflection(W), dtype=float)
    delta = np.stack([du, du / h, du / h**2, SENSITIVITY_STEP * W], axis=1).ravel()   # (4 n_axles,)
    shift = np.concatenate([np.diag(delta), -np.diag(delta)], axis=1).reshape(na, 4, 2 * columns)
    def per_axle(inputs):                  # (n_axles, 1): one column, broadcast to the batch
        return Inputs(*(np.broadcast_to(np.asarray(x, dtype=float), (na,))[:, None] for x in inputs))

    ends = Inputs(*(x + shift[:, k] for k, x in enumerate(per_axle(end))))
    p = communication_step(stepper, h, vehicle, codes, state, per_axle(start), ends, substeps, g, tyre).p
    return (p[:, :columns] - p[:, columns:]) / (2.0 * delta)


# -- helpers ---------------------------------------------------------------------------
def _codes(vehicle, phases, tyre=None):
    try:
        codes = np.broadcast_to(np.asarray(phases), (vehicle.n_axles,))
    except ValueError:
        raise ValueError(f"phases {phases!r}: must give one phase for each of the {vehicle.n_axles} "
                         "axles, or one for all") from None
    allowed = RIGID_PHASES if tyre is None else PHASES
    if set(codes.tolist()) <= set(allowed):
        return codes
    for code in codes:
        if code not in allowed:
            raise ValueError(f"phase {code!r}: must be one of {allowed} (CONTACT, FLIGHT, IMPACT"
                             + ("; COMPLIANT needs a tyre)" if tyre is None else ", COMPLIANT)"))
    return codes


def _tyre_end_forces(tyre, W, e0, ed0, D, Dd, newton_iter=NEWTON_MAX_ITER):
    """The tyres' end forces P, (m,) + batch: the root of  P = F(e0 - D (P - W), ed0 - Dd (P - W))
    (tyre_force, per axle, unilateral).  e0, ed0: each tyre's compression and its rate at
    the end of the step with P = W; D, Dd (m, m): d(y, y' of tyre i at the end)/d(P_j).

    D = beta h^2 A and Dd = gamma h A with A = [S_FF^-1] on the tyres' rows (symmetric
    positive definite), so the Jacobian I + diag(dF/de) D + diag(dF/de') Dd is never
    singular.  Newton from P = W on the vector, with that exact Jacobian; it is
    semismooth where a tyre is slack (its row is the identity, so its P lands on 0).  For
    the linear law each Newton step is the direct linear solve with the current set of
    loaded tyres, so it stops once that set is right.  Should it not converge (a cycling
    set, a bad Hertz kink): Gauss-Seidel over the axles, each an exact scalar solve
    (tyre.solve_excess_force, bracketed)."""
    shape = np.broadcast_shapes(np.shape(W), np.shape(e0), np.shape(ed0))
    W, e0, ed0 = (np.broadcast_to(a, shape).reshape(shape[0], -1) for a in (W, e0, ed0))
    m = shape[0]
    tol = NEWTON_RTOL * W
    P = W.copy()
    for _ in range(newton_iter):
        F, dF_de, dF_ded = tyre_force(tyre, W, e0 - D @ (P - W), ed0 - Dd @ (P - W))
        J = np.eye(m)[:, :, None] + dF_de[:, None, :] * D[:, :, None] + dF_ded[:, None, :] * Dd[:, :, None]
        step = np.linalg.solve(np.moveaxis(J, -1, 0), (P - F).T[..., None])[..., 0].T
        P = P - step
        if np.all(np.abs(step) <= tol):
            break
    else:
        P = _gauss_seidel(tyre, W, e0, ed0, D, Dd, tol)
    # the end force is the tyre's of the end state: >= 0, and exactly 0 on a slack tyre
    return tyre_force(tyre, W, e0 - D @ (P - W), ed0 - Dd @ (P - W))[0].reshape(shape)


def _gauss_seidel(tyre, W, e0, ed0, D, Dd, tol):
    """The fallback of _tyre_end_forces: sweeps over the axles, each solved exactly with the
    others held (its own equation is monotone: D_ii, Dd_ii > 0)."""
    P = W.copy()
    for _ in range(NEWTON_MAX_ITER):
        change = np.zeros_like(W)
        for i in range(len(W)):
            G = P - W
            others = G - np.eye(len(W))[i][:, None] * G        # G with its i-th row 0
            Gi = solve_excess_force(tyre, W[i], e0[i] - D[i] @ others, np.full_like(W[i], D[i, i]),
                                     ed0[i] - Dd[i] @ others, np.full_like(W[i], Dd[i, i]))
            change[i] = np.abs(W[i] + Gi - P[i])
            P[i] = W[i] + Gi
        if np.all(change <= tol):
            break
    return P


def _lead(x, n, batch):
    """x as (n,) + batch: one value for all, one per row, or per row and column."""
    x = np.asarray(x)
    if x.shape == (n,) + batch:
        return x
    if x.ndim:
        x = x.reshape(x.shape + (1,) * (1 + len(batch) - x.ndim))
    return np.broadcast_to(x, (n,) + batch)


def _dot(A, x):
    """A @ x over the leading axis of x, whatever its batch axes."""
    return A @ x if x.ndim <= 2 else np.tensordot(A, x, axes=1)
