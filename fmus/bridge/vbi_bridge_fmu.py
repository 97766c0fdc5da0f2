"""VbiBridge: the modal bridge (vbi_bridge.ModalBridge) as an FMI 2.0 co-simulation slave.

A thin adapter: parameters -> kernels in ``setup()``, inputs -> ``ModalBridge.step`` in
``advance()``, ``ModalBridge.surface``/``monitor`` -> outputs.  Equations, variables, input
timing and the error contract are in README.md next to this file.

Built by ``build_fmus.py``, which fixes ``axles`` and ``monitors`` (the number of per-axle
input/output groups and of monitor output slots) through pythonfmu's ``newargs``: the
builder rewrites the defaults of ``__init__`` in the shipped copy of this script.  So this
file must not start with ``from __future__`` (the builder prepends an import line), and the
defaults of ``axles`` and ``monitors`` must stay plain literals.
"""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from vbi_kernels.bridge.beam import Beam
from vbi_kernels.bridge.modal import ModalBridge
from vbi_kernels.common.errors import ParameterError
from fmus.support import MAX_SUBSTEPS, SlaveSupport, finite_inputs, parse_floats
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import make_roughness
from vbi_kernels.common.steppers import make_stepper

PARAM, INPUT, OUTPUT = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
FIXED, CONT, DISC, EXACT = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Variability.discrete, Fmi2Initial.exact

ROUGHNESS_KINDS = ("none", "harmonic", "iso8608", "profile")
# kernel ParameterError.field -> the FMU parameter a user has to change
_FIELD_TO_PARAMETER = {
    "left": "left_end", "right": "right_end", "ends": "left_end/right_end", "n": "n_modes",
    "monitors": "monitor_positions", "roughness.kind": "roughness", "roughness.depth": "rough_depth",
    "roughness.wavelength": "rough_wavelength", "roughness.road_class": "rough_class",
    "roughness.seed": "rough_seed", "roughness.n_min": "rough_n_min", "roughness.n_max": "rough_n_max",
    "roughness.n_waves": "rough_n_waves", "roughness.path": "rough_profile", "profile": "rough_profile",
    "profile.x": "rough_profile", "profile.r": "rough_profile", "roughness.smoothing": "rough_smoothing",
    "profile.smoothing": "rough_smoothing",
}


class VbiBridge(SlaveSupport, Fmi2Slave):
    """Multi-span Bernoulli-Euler bridge in modal co-ordinates under ``axles`` moving forces."""

    author = "vbi-cosim"
    description = ("Modal multi-span bridge under moving wheel forces (Cheng et al. 1999, eqs. 26-33); "
                   "outputs the deck surface under each axle (eqs. 2-4) and monitor deflections/moments")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.2, step_size=0.001)
    # built in setup(), never mutated afterwards: rollback shares them instead of copying
    SHARED_STATE = frozenset({"_bridge", "_slices"})

    def __init__(self, axles=1, monitors=8, modal=50, **kwargs):
        super().__init__(**kwargs)
        if isinstance(axles, bool) or int(axles) != axles or axles < 1:
            raise ValueError(f"axles = {axles!r}: must be a whole number >= 1 (set at build time)")
        if isinstance(monitors, bool) or int(monitors) != monitors or monitors < 0:
            raise ValueError(f"monitors = {monitors!r}: must be a whole number >= 0 (set at build time)")
        if isinstance(modal, bool) or int(modal) != modal or modal < 0:
            raise ValueError(f"modal = {modal!r}: must be a whole number >= 0 (set at build time)")
        self.n_axles, self.n_slots, self.n_modal = int(axles), int(monitors), int(modal)
        self._input_names = tuple(f"{q}_{i}" for q in ("x", "v", "a", "F") for i in range(1, self.n_axles + 1))
        self.error = ""
        self._t, self._initialized = 0.0, False

        def param(var, value):
            setattr(self, var.name, value)
            self.register_parameter(var)

        param(String("spans", causality=PARAM, variability=FIXED,
                     description="span lengths (m), comma/space separated"), "25")
        param(String("EI", causality=PARAM, variability=FIXED,
                     description="bending stiffness (N m^2), one value or one per span"), "5e10")
        param(String("rhoA", causality=PARAM, variability=FIXED,
                     description="mass per length (kg/m), one value or one per span"), "1e4")
        for end in ("left_end", "right_end"):
            param(String(end, causality=PARAM, variability=FIXED,
                         description="outer end condition: pinned | clamped | free"), "pinned")
        param(Integer("n_modes", causality=PARAM, variability=FIXED, description="modes kept (-), >= 1"), 8)
        param(Real("damping", causality=PARAM, variability=FIXED, description="modal damping ratio (-), >= 0"), 0.0)
        param(String("roughness", causality=PARAM, variability=FIXED,
                     description="deck roughness: none | harmonic | iso8608 | profile"), "none")
        param(Real("rough_depth", causality=PARAM, variability=FIXED,
                   description="harmonic: depth d (m) of r = (d/2)(1 - cos 2 pi x / l), eq. 74"), 0.0)
        param(Real("rough_wavelength", causality=PARAM, variability=FIXED,
                   description="harmonic: wavelength l (m), > 0"), 2.5)
        param(String("rough_class", causality=PARAM, variability=FIXED,
                     description="iso8608: road class A..H"), "A")
        param(Integer("rough_seed", causality=PARAM, variability=FIXED,
                      description="iso8608: seed of the random phases (-), >= 0"), 0)
        param(Real("rough_n_min", causality=PARAM, variability=FIXED,
                   description="iso8608: lowest spatial frequency (cycles/m)"), 0.01)
        param(Real("rough_n_max", causality=PARAM, variability=FIXED,
                   description="iso8608: highest spatial frequency (cycles/m)"), 10.0)
        param(Integer("rough_n_waves", causality=PARAM, variability=FIXED,
                      description="iso8608: number of harmonic components (-)"), 1000)
        param(String("rough_profile", causality=PARAM, variability=FIXED,
                     description="profile: path of a CSV file of x (m), r (m) covering the bridge"), "")
        param(Real("rough_smoothing", causality=PARAM, variability=FIXED,
                   description="profile: spline smoothing (m^3); < 0 chooses it by GCV"), -1.0)
        param(String("integrator", causality=PARAM, variability=FIXED, description="wilson | newmark"), "wilson")
        param(Real("theta", causality=PARAM, variability=FIXED, description="Wilson's theta (-), >= 1"), 1.4)
        param(Integer("substeps", causality=PARAM, variability=FIXED,
                      description="internal steps per communication step (-), 1 .. 10000"), 1)
        param(String("monitor_positions", causality=PARAM, variability=FIXED,
                     description="extra monitor positions (m), after the mid-span of every span"), "")

        reg = self.register_variable
        for i in range(1, self.n_axles + 1):
            for name, unit, what in (("x", "m", "position at the start of the step"),
                                     ("v", "m/s", "horizontal speed at the start of the step"),
                                     ("a", "m/s2", "horizontal acceleration during the step"),
                                     ("F", "N", "upward force of the deck on the wheel at the end of the step")):
                setattr(self, f"{name}_{i}", 0.0)
                reg(Real(f"{name}_{i}", causality=INPUT, variability=CONT, description=f"axle {i}: {what} ({unit})"))
        # Real outputs live in one array (rollback copies one array, not hundreds of
        # attributes); each variable reads its entry through a getter.
        groups = [(name, self.n_axles, f"axle {{}}: {what} ({unit}); 0 off the bridge")
                  for name, unit, what in (("u", "m", "deck surface w + r under the axle (eq. 2)"),
                                           ("ud", "m/s", "its total rate (eq. 3)"),
                                           ("udd", "m/s2", "its total acceleration (eq. 4)"),
                                           ("mobility", "1/kg", "sum of Phi_j(x)^2 / m_j under the axle"))]
        groups += [(name, self.n_slots, f"monitor {{}}: {what} ({unit})")
                   for name, unit, what in (("w", "m", "upward deflection"), ("M", "N m", "sagging moment EI w''"),
                                            ("monitor_x", "m", "position (0: slot unused)"))]
        groups += [(name, self.n_modal, f"mode {{}}: {what} ({unit}); 0 beyond n_modes")
                   for name, unit, what in (("q", "m", "modal co-ordinate"), ("qd", "m/s", "modal velocity"))]
        self._slices, start = {}, 0
        for name, count, _ in groups:
            self._slices[name] = slice(start, start + count)
            start += count
        self._out = np.zeros(start)
        for i in range(1, self.n_axles + 1):
            for name, count, text in groups[:4]:
                self._register_output(name, i, text)
        for name, count, text in groups[4:]:
            for k in range(1, count + 1):
                self._register_output(name, k, text)
        reg(String("error", causality=OUTPUT, variability=DISC, initial=EXACT,
                   description="'' or the message that stopped the FMU"))

    def _register_output(self, name, k, text):
        index = self._slices[name].start + k - 1
        self.register_variable(Real(f"{name}_{k}", causality=OUTPUT, variability=CONT, initial=EXACT,
                                    description=text.format(k), getter=lambda: float(self._out[index])))

    # -- SlaveSupport hooks ------------------------------------------------------------
    def setup(self):
        """Build the bridge from the parameters; state at rest with consistent q''."""
        bridge, slots, self._substeps = self._build()
        self._bridge, self._slot_x = bridge, slots
        self._length = bridge.modes.beam.length
        x, v, a, F = self._inputs()
        n = bridge.n
        self._q, self._qd = np.zeros(n), np.zeros(n)
        on = self._on_deck(x)
        self._qdd = bridge.equilibrium_acceleration(self._q, self._qd, x[on], F[on])
        self._F_prev = F
        for k, xm in enumerate(slots, start=1):
            self._out[self._slices["monitor_x"].start + k - 1] = float(xm)
        self._publish(x, v, a)

    def advance(self, t, h):
        """One communication step of length h (s) in ``substeps`` equal steps."""
        bridge, theta, n = self._bridge, self._bridge.stepper.theta, self._substeps
        x0, v0, a0, F1 = self._inputs()
        F0, hs = self._F_prev, h / n
        q, qd, qdd = self._q, self._qd, self._qdd
        for j in range(n):
            s0 = j * hs
            Fa = F0 + (F1 - F0) * (j / n)                      # F linear over the step
            Fb = F1 if j == n - 1 else F0 + (F1 - F0) * ((j + 1) / n)
            on = self._on_deck(self._position(x0, v0, a0, s0 + 0.5 * hs))
            s_tau = s0 + theta * hs                            # Wilson's collocation time
            q, qd, qdd = bridge.step(hs, q, qd, qdd, self._position(x0, v0, a0, s_tau)[on],
                                     (Fa + theta * (Fb - Fa))[on])
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()):
            raise FloatingPointError("the modal state is no longer finite")
        self._q, self._qd, self._qdd, self._F_prev = q, qd, qdd, F1
        self._publish(self._position(x0, v0, a0, h), v0 + a0 * h, a0)

    # -- helpers -------------------------------------------------------------------------
    def _build(self):
        """(ModalBridge, output monitor positions, substeps); a bad value raises ValueError
        naming the FMU parameter (kernel field names translated, value as the user set it)."""
        try:
            spans = parse_floats("spans", self.spans)
            n_s = len(spans)
            EI, rhoA = (self._per_span(name, n_s) for name in ("EI", "rhoA"))
            beam = Beam(spans, EI, rhoA, str(self.left_end).strip(), str(self.right_end).strip())
            if isinstance(self.n_modes, bool) or int(self.n_modes) < 1:
                raise ParameterError("n_modes", self.n_modes, "must be a whole number >= 1")
            if not 1 <= int(self.substeps) <= MAX_SUBSTEPS:
                raise ParameterError("substeps", self.substeps, f"must be a whole number 1 .. {MAX_SUBSTEPS}")
            stepper = make_stepper(str(self.integrator).strip().lower(), self.theta)
            rough = self._roughness()
            if hasattr(rough, "check_covers"):
                rough.check_covers(beam.length)
            extra = parse_floats("monitor_positions", self.monitor_positions) if str(self.monitor_positions).strip() else ()
            monitors = tuple(beam.midspans) + extra
            bridge = ModalBridge(modal_basis(beam, int(self.n_modes)), stepper, rough, self.damping, monitors)
        except ParameterError as exc:
            name = _FIELD_TO_PARAMETER.get(exc.field, exc.field)
            shown = getattr(self, name) if name in self.__dict__ else exc.value   # as the user set it
            raise ValueError(f"parameter '{name}' = {shown!r}: {exc.reason}") from None
        if len(monitors) > self.n_slots:
            self.log(f"{len(monitors)} monitor positions but {self.n_slots} output slots: "
                     f"positions {monitors[self.n_slots:]} are not output", Fmi2Status.warning)
        return bridge, monitors[:self.n_slots], int(self.substeps)

    def _per_span(self, name, n_s):
        values = parse_floats(name, getattr(self, name))
        return values * n_s if len(values) == 1 else values

    def _roughness(self):
        kind = str(self.roughness).strip().lower()
        if kind not in ROUGHNESS_KINDS:
            raise ParameterError("roughness", self.roughness, f"must be one of {', '.join(ROUGHNESS_KINDS)}")
        if kind == "harmonic":
            return make_roughness(kind, depth=self.rough_depth, wavelength=self.rough_wavelength)
        if kind == "iso8608":
            return make_roughness(kind, road_class=str(self.rough_class).strip(), seed=self.rough_seed,
                                  n_min=self.rough_n_min, n_max=self.rough_n_max, n_waves=self.rough_n_waves)
        if kind == "profile":
            path = str(self.rough_profile).strip()
            if not path:
                raise ParameterError("rough_profile", self.rough_profile, "roughness 'profile' needs the path of a CSV file")
            smoothing = None if self.rough_smoothing < 0 else self.rough_smoothing
            return make_roughness(kind, path=path, smoothing=smoothing)
        return make_roughness(kind)

    def _inputs(self):
        """Inputs as arrays (N,): x, v, a at the step start, F at its end; ValueError naming
        the first input that is not finite."""
        return tuple(np.array(finite_inputs(self, self._input_names)).reshape(4, self.n_axles))

    @staticmethod
    def _position(x0, v0, a0, s):
        return x0 + v0 * s + 0.5 * a0 * s * s

    def _on_deck(self, x, slack=0.0):
        return (x >= -slack) & (x <= self._length + slack)

    def _publish(self, x, v, a):
        """Outputs at positions x (speeds v, accelerations a) from the current modal state."""
        bridge, q, qd, qdd = self._bridge, self._q, self._qd, self._qdd
        # the step ending at the far end puts x at L to rounding: same slack as a Profile's
        on = self._on_deck(x, 1e-9 * self._length)
        out, sl = self._out, self._slices
        for name in ("u", "ud", "udd", "mobility"):
            out[sl[name]] = 0.0
        if on.any():
            (out[sl["u"]][on], out[sl["ud"]][on], out[sl["udd"]][on]) = bridge.surface(q, qd, qdd, x[on], v[on], a[on])
            out[sl["mobility"]][on] = bridge.mobility(x[on])
        m = min(self.n_modal, bridge.n)
        out[sl["q"]][:m], out[sl["qd"]][:m] = q[:m], qd[:m]
        w, M = bridge.monitor(q)
        n_mon = len(self._slot_x)
        out[sl["w"]][:n_mon], out[sl["M"]][:n_mon] = w, M
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:   # e.g. a speed so large that v^2 r'' overflows
            name = next(n for n, part in sl.items() if part.start <= bad[0] < part.stop)
            raise FloatingPointError(f"output {name}_{bad[0] - sl[name].start + 1} = {float(out[bad[0]])!r} "
                                     "is not finite")
