"""A general linear vehicle: rigid bodies on springs and dampers, riding on its axles.

Co-ordinates are upward from the static equilibrium, as in ``model.py`` (docs/readings.md,
Equilibrium co-ordinates): gravity enters only through the static preload, so the vehicle
at rest on a flat road has q = 0 and each axle presses on the road with its static load W_i.

Geometry.  Longitudinal positions x (m) are measured *backwards* from the vehicle's front
axle: x = 0 at the front axle, x > 0 towards the rear (the sense of ``Vehicle.offset``).

Degrees of freedom, in this order:

* each body b: its bounce z_b (m, up) and, if it has a pitch inertia, its pitch theta_b
  (rad, > 0 nose up).  A point of the body at x moves up by
      w_b(x) = z_b - (x - x_b) theta_b            (x_b: its centre of mass),
  so with theta_b > 0 points ahead of the centre of mass (x < x_b) rise.  A bounce-only
  body is a point body, joined to others only at x_b;
* each axle a: its unsprung mass's y_a (m, up), at x_a; it meets the deck there.

Every spring and damper is vertical and joins two points at the same x.  With the row
vector L of the element's stretch (w_upper - w_lower, or w_body(x_a) - y_a for an axle's
suspension), the element adds k L^T L to K and c L^T L to C, and M = diag(masses and
inertias).  In contact axle a rides the surface, y_a = u(x_a).  On the deck and off it the
equations of motion are

    M q'' + C q' + K q = f,   f = P - W on the axle DOFs, 0 on the others,

with P the upward deck force on each axle (0 in flight) and W the static axle loads;
the contact force is p = W + (M q'' + C q' + K q) on the axle rows (``contact_forces``),
which for the quarter car is eq. (1) of the paper.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh

from ..common.errors import ParameterError, check_finite, check_nonnegative, check_positive, check_whole
from .model import GRAVITY, Vehicle

__all__ = ["Body", "Connection", "Axle", "LinearVehicle", "LinearFleet", "convoy"]

SYMMETRY_RTOL = 1e-12       # on the largest entry: rounding, not modelling
DEFINITE_TOL = 1e-12        # smallest eigenvalue of the unit-diagonal scaled matrix
TRANSLATION_RTOL = 1e-9     # K r, C r = 0: a rigid lift stretches nothing


@dataclass(frozen=True)
class Body:
    """A rigid body (car body, bogie, truck chassis).

    Attributes
    ----------
    mass : float     kg, > 0
    x : float        m, its centre of mass behind the front axle (any sign)
    inertia : float or None   pitch inertia about its centre of mass (kg m^2), > 0;
                     None: bounce only (no pitch DOF), a point body: whatever joins it
                     must do so at its x (else it would need a moment from nowhere)
    """

    mass: float
    x: float = 0.0
    inertia: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "mass", check_positive("body_mass", self.mass))
        object.__setattr__(self, "x", check_finite("body_x", self.x))
        if self.inertia is not None:
            object.__setattr__(self, "inertia", check_positive("body_inertia", self.inertia))


@dataclass(frozen=True)
class Connection:
    """A vertical spring and damper between two bodies (a secondary suspension).

    Attributes
    ----------
    upper, lower : int   indices of the two bodies (different)
    x : float            m behind the front axle, where it joins them
    k : float            stiffness (N/m), > 0
    c : float            damping (N s/m), >= 0
    """

    upper: int
    lower: int
    x: float
    k: float
    c: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "upper", check_whole("connection_upper", self.upper, low=0))
        object.__setattr__(self, "lower", check_whole("connection_lower", self.lower, low=0))
        if self.lower == self.upper:
            raise ParameterError("connection_lower", self.lower, "must differ from connection_upper")
        object.__setattr__(self, "x", check_finite("connection_x", self.x))
        object.__setattr__(self, "k", check_positive("connection_k", self.k))
        object.__setattr__(self, "c", check_nonnegative("connection_c", self.c))


@dataclass(frozen=True)
class Axle:
    """An axle: an unsprung mass meeting the deck at x, hung from a body by its suspension.

    Attributes
    ----------
    mass : float   unsprung mass (kg), > 0
    x : float      m behind the front axle, >= 0; the suspension acts on ``body`` there
                   (its lever arm is x - body.x)
    k : float      suspension stiffness (N/m), > 0
    c : float      suspension damping (N s/m), >= 0
    body : int     index of the body it carries
    """

    mass: float
    x: float
    k: float
    c: float = 0.0
    body: int = 0

    def __post_init__(self):
        object.__setattr__(self, "mass", check_positive("axle_mass", self.mass))
        object.__setattr__(self, "x", check_nonnegative("axle_x", self.x))
        object.__setattr__(self, "k", check_positive("axle_k", self.k))
        object.__setattr__(self, "c", check_nonnegative("axle_c", self.c))
        object.__setattr__(self, "body", check_whole("axle_body", self.body, low=0))


@dataclass(frozen=True, eq=False)
class LinearVehicle:
    """A linear vehicle by its matrices: ``M q'' + C q' + K q = f`` (see the module).

    Build one from bodies, connections and axles (``assemble``), from the paper's 2-DOF
    vehicle (``from_vehicle``), or give the matrices directly.

    Attributes
    ----------
    M, C, K : (n, n) arrays   mass (kg, kg m^2), damping, stiffness; symmetric, M positive
        definite, C and K positive semi-definite
    axle_dofs : tuple of int  the DOF of each axle's y (distinct indices into q); the
        others are body DOFs
    axle_x : tuple of float   each axle's position behind the front axle (m), >= 0, the
        front axle at 0
    translation : (n,) array or None   r, the motion of each DOF under a rigid unit lift of
        the whole vehicle: 1 for vertical displacements, 0 for rotations; None: all 1.
        Gravity's load is -g M r, and K r = C r = 0 is required (no spring to the ground)
    offset : float            distance of the front axle behind the front of the group (m), >= 0
    labels : tuple of str or None   a name for each DOF; None: q0, q1, ...

    The bodies must rest on the axles: K restricted to the body DOFs must be positive
    definite (no mechanism), and every static axle load must be > 0.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    axle_dofs: tuple
    axle_x: tuple
    translation: np.ndarray | None = None
    offset: float = 0.0
    labels: tuple | None = None
    _loads_per_g: np.ndarray = field(init=False, repr=False)   # W / g (kg)

    def __post_init__(self):
        M = _square("M", self.M)
        n = M.shape[0]
        C, K = _square("C", self.C, n), _square("K", self.K, n)
        for name, given, A in (("M", self.M, M), ("C", self.C, C), ("K", self.K, K)):
            A = _symmetric(name, given, A)
            _definite(name, given, A, strict=(name == "M"))
            object.__setattr__(self, name, _frozen(A))
        axles = _axle_dofs(self.axle_dofs, n)
        object.__setattr__(self, "axle_dofs", axles)
        object.__setattr__(self, "axle_x", _axle_x(self.axle_x, len(axles)))
        r = _translation(self.translation, n, axles, self.K, self.C)
        object.__setattr__(self, "translation", _frozen(r))
        object.__setattr__(self, "offset", check_nonnegative("offset", self.offset))
        labels = tuple(f"q{i}" for i in range(n)) if self.labels is None else tuple(map(str, self.labels))
        if len(labels) != n:
            raise ParameterError("labels", self.labels, f"must name each of the {n} DOFs")
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "_loads_per_g", _frozen(self._static_loads_per_g()))

    # -- construction ----------------------------------------------------------------
    @classmethod
    def assemble(cls, bodies, axles, connections=(), offset=0.0) -> "LinearVehicle":
        """From ``Body``, ``Axle`` and ``Connection`` lists; DOFs: each body's z (and theta),
        in order, then each axle's y, labelled z0, theta0, ..., y0, y1, ..."""
        bodies, axles, connections = tuple(bodies), tuple(axles), tuple(connections)
        if not bodies:
            raise ParameterError("bodies", [], "at least one body is needed")
        if not axles:
            raise ParameterError("axles", [], "at least one axle is needed")
        for c in connections:
            for name in ("upper", "lower"):
                if getattr(c, name) >= len(bodies):
                    raise ParameterError(f"connection_{name}", getattr(c, name),
                                         f"no such body: there are {len(bodies)}")
        for a in axles:
            if a.body >= len(bodies):
                raise ParameterError("axle_body", a.body, f"no such body: there are {len(bodies)}")
        joints = [("axle_x", a.x, a.body) for a in axles]
        joints += [("connection_x", c.x, i) for c in connections for i in (c.upper, c.lower)]
        for name, x, i in joints:
            if bodies[i].inertia is None and x != bodies[i].x:
                raise ParameterError(name, x, f"body {i} has no pitch inertia (bounce only): it can be joined "
                                     f"only at its centre of mass, x = {bodies[i].x!r}")

        labels, masses, z, theta = [], [], [], []
        for i, b in enumerate(bodies):
            z.append(len(masses))
            labels.append(f"z{i}")
            masses.append(b.mass)
            theta.append(None if b.inertia is None else len(masses))
            if b.inertia is not None:
                labels.append(f"theta{i}")
                masses.append(b.inertia)
        first_axle = len(masses)
        labels += [f"y{j}" for j in range(len(axles))]
        masses += [a.mass for a in axles]
        n = len(masses)

        def point(i, x):            # the row of w_i(x) = z_i - (x - x_i) theta_i
            row = np.zeros(n)
            row[z[i]] = 1.0
            if theta[i] is not None:
                row[theta[i]] = -(x - bodies[i].x)
            return row

        K, C = np.zeros((n, n)), np.zeros((n, n))
        stretches = [(point(c.upper, c.x) - point(c.lower, c.x), c.k, c.c) for c in connections]
        for j, a in enumerate(axles):
            L = point(a.body, a.x)
            L[first_axle + j] -= 1.0
            stretches.append((L, a.k, a.c))
        for L, k, c in stretches:
            LL = np.outer(L, L)
            K += k * LL
            C += c * LL
        translation = np.array([0.0 if label.startswith("theta") else 1.0 for label in labels])
        return cls(np.diag(masses), C, K, tuple(range(first_axle, n)), tuple(a.x for a in axles),
                   translation, offset, tuple(labels))

    @classmethod
    def from_vehicle(cls, vehicle: Vehicle) -> "LinearVehicle":
        """The paper's 2-DOF vehicle (model.Vehicle) as a bounce-only body on one axle:
        q = (y2, y1), M = diag(M2, M1), K = k [[1, -1], [-1, 1]], C likewise, W = (M1+M2) g."""
        return cls.assemble([Body(vehicle.M2)], [Axle(vehicle.M1, 0.0, vehicle.k, vehicle.c)],
                            offset=vehicle.offset)

    # -- description -----------------------------------------------------------------
    @property
    def n_dofs(self) -> int:
        return self.M.shape[0]

    @property
    def n_axles(self) -> int:
        return len(self.axle_dofs)

    @property
    def body_dofs(self) -> tuple:
        """The DOFs that are not an axle's y, in order."""
        axles = set(self.axle_dofs)
        return tuple(i for i in range(self.n_dofs) if i not in axles)

    @property
    def mass(self) -> float:
        """Total mass r^T M r (kg)."""
        return float(self.translation @ self.M @ self.translation)

    @property
    def positions(self) -> np.ndarray:
        """Each axle's distance behind the front of the group, offset + x_a (m)."""
        return self.offset + np.asarray(self.axle_x)

    def split(self, in_contact=None):
        """(free, held): the DOF indices the equations of motion solve for, and those the
        deck prescribes (the y of each axle in contact; ``in_contact``, one bool per axle,
        default all).  The bodies and the axles in flight are free."""
        on = np.ones(self.n_axles, bool) if in_contact is None else np.asarray(in_contact, bool)
        if on.shape != (self.n_axles,):
            raise ParameterError("in_contact", in_contact,
                                 f"must give one flag for each of the {self.n_axles} axles")
        held = tuple(d for d, c in zip(self.axle_dofs, on) if c)
        return tuple(i for i in range(self.n_dofs) if i not in held), held

    # -- statics and modes -------------------------------------------------------------
    def static_loads(self, g=GRAVITY) -> np.ndarray:
        """W_i (N): the static load of each axle on a rigid flat road (see ``_static_loads_per_g``)."""
        return self._loads_per_g * g

    def weight(self, g=GRAVITY) -> float:
        """Total weight (N); equal to the sum of the static axle loads."""
        return self.mass * g

    def natural_frequencies(self, held=True) -> np.ndarray:
        """Undamped natural frequencies (rad/s), ascending: on a rigid road with every axle
        held (``held``, the body DOFs alone), or of the free vehicle (all DOFs, including
        its rigid-body modes at 0)."""
        dofs = list(self.body_dofs if held else range(self.n_dofs))
        if not dofs:
            return np.zeros(0)
        lam = eigh(self.K[np.ix_(dofs, dofs)], self.M[np.ix_(dofs, dofs)], eigvals_only=True)
        return np.sqrt(np.clip(lam, 0.0, None))     # rigid modes: -1e-16, not imaginary

    # -- loads -----------------------------------------------------------------------
    def forces(self, P=0.0, g=GRAVITY) -> np.ndarray:
        """The right-hand side f of M q'' + C q' + K q = f, (..., n): P - W on the axle
        DOFs, 0 on the others; P the upward deck force on each axle (N; 0 in flight),
        (..., n_axles) or one number for all.  DOFs last, as the stepper's dense states."""
        P = np.asarray(P, dtype=float) + np.zeros(self.n_axles)
        f = np.zeros(P.shape[:-1] + (self.n_dofs,))
        f[..., list(self.axle_dofs)] = P - self.static_loads(g)
        return f

    def contact_forces(self, q, qd, qdd, g=GRAVITY) -> np.ndarray:
        """Upward deck force on each axle, p = W + (M q'' + C q' + K q) on its row (N), from
        the DOFs, their rates and accelerations (arrays (..., n)); it is the P for which
        the equations of motion hold, so 0 in flight and eq. (1) for the quarter car."""
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        rows = qdd @ self.M + qd @ self.C + q @ self.K           # symmetric: (M q)^T = q^T M
        return self.static_loads(g) + rows[..., list(self.axle_dofs)]

    def _static_loads_per_g(self) -> np.ndarray:
        """W / g (kg).  The axles held at the road (y = 0), the bodies settle under
        gravity, K_bb q_b = -g (M r)_b, and each axle carries its own weight and its
        suspension's force: W = g (M r)_a + K_ab q_b = g [(M r)_a - K_ab K_bb^-1 (M r)_b].
        The springs share the load, so this holds for statically indeterminate vehicles
        too.  sum W = g r^T M r because K r = 0; for an assembled vehicle the moments
        balance as well, because a rigid tilt of the whole vehicle stretches no spring."""
        bodies, axles = list(self.body_dofs), list(self.axle_dofs)
        Mr = self.M @ self.translation
        Kbb = self.K[np.ix_(bodies, bodies)]
        _definite("K", self.K, Kbb, strict=True, what="on the body DOFs (the bodies must rest on the axles)",
                  names=[self.labels[i] for i in bodies])
        qb = -np.linalg.solve(Kbb, Mr[bodies]) if bodies else np.zeros(0)
        W = Mr[axles] + self.K[np.ix_(axles, bodies)] @ qb
        if np.any(W <= 0.0):
            i = int(np.argmin(W))
            raise ParameterError("static_loads", tuple(float(w) for w in W * GRAVITY),
                                 f"axle {i} does not press on the road at rest (N, at g = {GRAVITY}): "
                                 "every axle must carry load; move the centres of mass or the axles")
        return W


@dataclass(frozen=True, eq=False)
class LinearFleet:
    """Vehicles one behind the other, their axles and body DOFs numbered through the fleet.

    What the coupled solver keeps per axle (over all vehicles, front vehicle first, each
    vehicle's axles in its order) and per body DOF (each vehicle's ``body_dofs`` in turn).
    ``Vehicle`` entries (the paper's 2-DOF model) become ``LinearVehicle.from_vehicle``.

    Attributes
    ----------
    vehicles : tuple of LinearVehicle
    vehicle_of : (n_axles,) int   the vehicle of each axle
    local : (n_axles,) int        its index among that vehicle's axles
    offset : (n_axles,) float     its distance behind the front of the group (m)
    axles, bodies : tuple of slice   each vehicle's axles and body DOFs in the fleet's arrays
    kind : tuple of int          vehicles with equal matrices share a kind (a step can batch them)
    """

    vehicles: tuple
    vehicle_of: np.ndarray = field(init=False)
    local: np.ndarray = field(init=False)
    offset: np.ndarray = field(init=False)
    axles: tuple = field(init=False)
    bodies: tuple = field(init=False)
    kind: tuple = field(init=False)

    def __post_init__(self):
        vehicles = tuple(LinearVehicle.from_vehicle(v) if isinstance(v, Vehicle) else v for v in self.vehicles)
        if not vehicles:
            raise ParameterError("vehicles", [], "at least one vehicle is needed")
        for v in vehicles:
            if not isinstance(v, LinearVehicle):
                raise ParameterError("vehicles", v, "each must be a Vehicle or a LinearVehicle")
        set_ = object.__setattr__
        set_(self, "vehicles", vehicles)
        counts = [v.n_axles for v in vehicles]
        ends, body_ends = np.cumsum([0] + counts), np.cumsum([0] + [len(v.body_dofs) for v in vehicles])
        set_(self, "axles", tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])))
        set_(self, "bodies", tuple(slice(int(a), int(b)) for a, b in zip(body_ends[:-1], body_ends[1:])))
        set_(self, "vehicle_of", np.repeat(np.arange(len(vehicles)), counts))
        set_(self, "local", np.concatenate([np.arange(c) for c in counts]))
        set_(self, "offset", _frozen(np.concatenate([v.positions for v in vehicles])))
        kinds, keys = [], {}
        for v in vehicles:
            key = (v.M.tobytes(), v.C.tobytes(), v.K.tobytes(), v.axle_dofs, v.translation.tobytes())
            kinds.append(keys.setdefault(key, len(keys)))
        set_(self, "kind", tuple(kinds))

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.vehicles)

    @property
    def n_axles(self) -> int:
        return len(self.vehicle_of)

    @property
    def n_bodies(self) -> int:
        """Body DOFs over the fleet."""
        return self.bodies[-1].stop

    def weight(self, g=GRAVITY) -> np.ndarray:
        """Static load of every axle (N), (n_axles,)."""
        return np.concatenate([v.static_loads(g) for v in self.vehicles])

    def axle_masses(self) -> np.ndarray:
        """Each axle's unsprung mass, the diagonal of M on its DOF (kg), (n_axles,)."""
        return np.concatenate([np.diag(v.M)[list(v.axle_dofs)] for v in self.vehicles])

    def dofs(self, j, y, z):
        """Vehicle j's DOF vector from the fleet's axle array y and body array z, (n_axles,
        ...) and (n_bodies, ...); ``split`` is its inverse."""
        v = self.vehicles[j]
        y, z = np.asarray(y)[self.axles[j]], np.asarray(z)[self.bodies[j]]
        q = np.empty((v.n_dofs,) + y.shape[1:])
        q[list(v.axle_dofs)], q[list(v.body_dofs)] = y, z
        return q

    def split(self, j, q):
        """(axle rows, body rows) of vehicle j's DOF array q, (n_dofs, ...)."""
        v = self.vehicles[j]
        return q[list(v.axle_dofs)], q[list(v.body_dofs)]


def convoy(vehicle: LinearVehicle, offsets) -> LinearVehicle:
    """Identical copies of ``vehicle`` as one LinearVehicle (what a fleet FMU steps): copy k
    with its front axle ``offsets[k]`` (m, >= 0) behind the front of the group.

    The matrices are block-diagonal, DOFs and axles copy by copy (DOF i of copy k is
    k n + i, its axle b is k A + b), so each copy moves exactly as it would alone: no
    spring joins them.  One copy is ``vehicle`` itself at ``offsets[0]``."""
    offsets = _distances("offsets", offsets, "distance")
    if not offsets:
        raise ParameterError("offsets", offsets, "at least one copy is needed")
    if len(offsets) == 1:
        return LinearVehicle(vehicle.M, vehicle.C, vehicle.K, vehicle.axle_dofs, vehicle.axle_x,
                             vehicle.translation, offsets[0], vehicle.labels)
    n, count, front = vehicle.n_dofs, len(offsets), min(offsets)

    def blocks(A):
        out = np.zeros((count * n, count * n))
        for k in range(count):
            out[k * n:(k + 1) * n, k * n:(k + 1) * n] = A
        return out

    return LinearVehicle(blocks(vehicle.M), blocks(vehicle.C), blocks(vehicle.K),
                         tuple(k * n + d for k in range(count) for d in vehicle.axle_dofs),
                         tuple((o - front) + x for o in offsets for x in vehicle.axle_x),
                         np.tile(vehicle.translation, count), front,
                         tuple(f"{label}.{k + 1}" for k in range(count) for label in vehicle.labels))


# -- checks of a matrix-given vehicle, each naming the field and what was given ---------
def _frozen(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _square(name, given, n=None):
    try:
        A = np.array(given, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, given, "must be a matrix of numbers") from None
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ParameterError(name, given, f"must be a non-empty square matrix, not of shape {A.shape}")
    if n is not None and A.shape[0] != n:
        raise ParameterError(name, given, f"must be {n} x {n}, like M, not {A.shape[0]} x {A.shape[1]}")
    if not np.all(np.isfinite(A)):
        raise ParameterError(name, given, "must be finite")
    return A


def _symmetric(name, given, A):
    i, j = np.unravel_index(np.argmax(np.abs(A - A.T)), A.shape)
    if abs(A[i, j] - A[j, i]) > SYMMETRY_RTOL * np.max(np.abs(A)):
        raise ParameterError(name, given, f"must be symmetric: [{i}, {j}] = {float(A[i, j])!r} "
                                          f"but [{j}, {i}] = {float(A[j, i])!r}")
    return 0.5 * (A + A.T)          # exact for a symmetric matrix: (a + a)/2 = a


def _definite(name, given, A, strict, what="", names=None):
    """Positive definite (``strict``) or semi-definite, judged on D^-1/2 A D^-1/2 with D
    its diagonal, so that DOFs in different units (m, rad) weigh alike."""
    d = np.diag(A).copy()
    kind = "positive definite" if strict else "positive semi-definite"
    where = f" {what}" if what else ""
    bad = np.flatnonzero(d <= 0.0 if strict else d < 0.0)
    if bad.size:
        dof = bad[0] if names is None else names[bad[0]]
        raise ParameterError(name, given, f"must be {kind}{where}: its diagonal entry for DOF {dof} "
                                          f"is {float(d[bad[0]])!r}")
    zero = d == 0.0                 # semi-definite: such a row must vanish
    if np.any(A[zero] != 0.0):
        raise ParameterError(name, given, f"must be {kind}{where}: a row with a zero diagonal has other "
                                          "entries")
    keep = ~zero
    s = 1.0 / np.sqrt(d[keep])
    lam = np.linalg.eigvalsh(A[np.ix_(keep, keep)] * np.outer(s, s))[0] if keep.any() else 1.0
    if lam < (DEFINITE_TOL if strict else -DEFINITE_TOL):
        raise ParameterError(name, given, f"must be {kind}{where}: smallest scaled eigenvalue {lam:.3g}")


def _axle_dofs(given, n):
    try:
        dofs = tuple(given)
    except TypeError:
        raise ParameterError("axle_dofs", given, "must be a sequence of DOF indices") from None
    if not dofs:
        raise ParameterError("axle_dofs", given, "at least one axle is needed")
    try:
        dofs = tuple(check_whole("axle_dofs", d, low=0, high=n - 1) for d in dofs)
    except ParameterError as exc:       # name the sequence given, and what is wrong in it
        raise ParameterError("axle_dofs", given, f"each {exc.reason} (n = {n} DOFs)") from None
    if len(set(dofs)) != len(dofs):
        raise ParameterError("axle_dofs", given, "must be distinct")
    return dofs


def _distances(field, given, what):
    """``given`` as a tuple of floats >= 0 (m); ParameterError(field, given, ...) otherwise."""
    try:
        return tuple(check_nonnegative(field, x) for x in given)
    except TypeError:
        raise ParameterError(field, given, f"must be a sequence of {what}s (m)") from None
    except ParameterError as exc:
        raise ParameterError(field, given, f"each {what} {exc.reason}") from None


def _axle_x(given, count):
    xs = _distances("axle_x", given, "position")
    if len(xs) != count:
        raise ParameterError("axle_x", given, f"must give a position for each of the {count} axles")
    if min(xs) != 0.0:
        raise ParameterError("axle_x", given, "the front axle is at x = 0: positions are measured from it")
    return xs


def _translation(given, n, axles, K, C):
    r = np.ones(n) if given is None else np.array(given, dtype=float)
    if r.shape != (n,) or not np.all(np.isfinite(r)):
        raise ParameterError("translation", given, f"must be {n} finite numbers")
    if np.any(r[list(axles)] != 1.0):
        raise ParameterError("translation", given, "must be 1 on the axle DOFs: a lift raises every wheel")
    for name, A in (("K", K), ("C", C)):
        residual, scale = np.abs(A @ r), np.abs(A) @ np.abs(r)
        if np.any(residual > TRANSLATION_RTOL * scale):
            raise ParameterError("translation", given, f"must be a rigid lift: {name} r = {A @ r} is not 0 "
                                 "(a vehicle has no spring or damper to the ground)")
    return r
