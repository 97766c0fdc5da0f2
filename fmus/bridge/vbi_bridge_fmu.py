"""VbiBridge: the modal bridge (vbi_kernels.bridge.modal.ModalBridge) as an FMI 2.0 co-simulation slave:
a declarative variable table, parameter parsing and calls into the kernels (``setup``:
``ModalBridge.at_rest``; ``advance``: ``ModalBridge.advance``; outputs: ``under_wheels``,
``monitor``).  Equations, variables, input timing and the error contract: README.md here.

``fmus/build.py`` fixes ``axles``, ``monitors`` and ``modal`` (per-axle groups, monitor and modal
output slots) through pythonfmu's ``newargs``, rewriting the defaults of ``__init__`` in the
shipped copy: so no ``from __future__`` here (it prepends an import) and plain literal defaults.
"""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from vbi_kernels.bridge.beam import Beam
from vbi_kernels.bridge.modal import ModalBridge, travel
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import FMU_KINDS, FMU_PARAMETERS, ROUGHNESS_KINDS, fmu_roughness
from vbi_kernels.common.errors import ParameterError, check_whole
from vbi_kernels.common.steppers import make_stepper
from fmus.support import ERROR_ROW, MAX_SUBSTEPS, SlaveSupport, finite_inputs, parse_floats

PARAM, INPUT, OUTPUT = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
FIXED, CONT, EXACT = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Initial.exact

# parameters: name, type, start, description (the roughness ones as vbi_kernels.bridge.roughness declares them)
PARAMETERS = (
    ("spans", String, "25", "span lengths (m), comma/space separated"),
    ("EI", String, "5e10", "bending stiffness (N m^2), one value or one per span"),
    ("rhoA", String, "1e4", "mass per length (kg/m), one value or one per span"),
    ("left_end", String, "pinned", "outer end condition: pinned | clamped | free"),
    ("right_end", String, "pinned", "outer end condition: pinned | clamped | free"),
    ("n_modes", Integer, 8, "modes kept (-), >= 1"),
    ("damping", Real, 0.0, "modal damping ratio (-), >= 0"),
    ("roughness", String, "none", f"deck roughness: {' | '.join(FMU_KINDS)}"),
    *((p.fmu, {float: Real, int: Integer}.get(p.type, String), p.default, f"{kind}: {p.description}")
      for kind in FMU_KINDS for p in ROUGHNESS_KINDS[kind].parameters if p.fmu),
    ("integrator", String, "wilson", "wilson | newmark"),
    ("theta", Real, 1.4, "Wilson's theta (-), >= 1"),
    ("substeps", Integer, 1, f"internal steps per communication step (-), 1 .. {MAX_SUBSTEPS}"),
    ("monitor_positions", String, "", "extra monitor positions (m), after the mid-span of every span"),
)
# Real inputs and outputs, _i per axle, _k per monitor slot, _j per mode: name, unit, meaning
INPUTS = (("x", "m", "position at the start of the step"), ("v", "m/s", "horizontal speed at the start of the step"),
          ("a", "m/s2", "horizontal acceleration during the step"),
          ("F", "N", "upward force of the deck on the wheel at the end of the step"))
AXLE_OUTPUTS = (("u", "m", "deck surface w + r under the axle (eq. 2)"), ("ud", "m/s", "its total rate (eq. 3)"),
                ("udd", "m/s2", "its total acceleration (eq. 4)"),
                ("mobility", "1/kg", "sum of Phi_j(x)^2 / m_j under the axle"))
MONITOR_OUTPUTS = (("w", "m", "upward deflection"), ("M", "N m", "sagging moment EI w''"),
                   ("monitor_x", "m", "position (0: slot unused)"))
MODAL_OUTPUTS = (("q", "m", "modal co-ordinate"), ("qd", "m/s", "modal velocity"))
# kernel ParameterError.field -> the FMU parameter a user has to change (roughness: fmu_roughness)
_FIELD_TO_PARAMETER = {"left": "left_end", "right": "right_end", "ends": "left_end/right_end", "n": "n_modes",
                       "monitors": "monitor_positions"}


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
        # set at build time (fmus/build.py checks them): an error here is the builder's
        self.n_axles, self.n_slots, self.n_modal = (check_whole(name, value, low) for name, value, low in
                                                    (("axles", axles, 1), ("monitors", monitors, 0), ("modal", modal, 0)))
        self._input_names = tuple(f"{q}_{i}" for q in ("x", "v", "a", "F") for i in range(1, self.n_axles + 1))
        self.error = ""
        self._t, self._initialized = 0.0, False
        self.register_table((name, PARAM, FIXED, kind, start, None, text) for name, kind, start, text in PARAMETERS)
        for i in range(1, self.n_axles + 1):
            for name, unit, what in INPUTS:
                setattr(self, f"{name}_{i}", 0.0)
                self.register_variable(Real(f"{name}_{i}", causality=INPUT, variability=CONT,
                                            description=f"axle {i}: {what} ({unit})"))
        # Real outputs live in one array (rollback copies one array, not hundreds of
        # attributes); each variable reads its entry through a getter.
        groups = ([(n, self.n_axles, f"axle {{}}: {what} ({u}); 0 off the bridge") for n, u, what in AXLE_OUTPUTS]
                  + [(n, self.n_slots, f"monitor {{}}: {what} ({u})") for n, u, what in MONITOR_OUTPUTS]
                  + [(n, self.n_modal, f"mode {{}}: {what} ({u}); 0 beyond n_modes") for n, u, what in MODAL_OUTPUTS])
        ends = np.cumsum([0] + [count for _, count, _ in groups]).tolist()
        self._slices = {name: slice(a, b) for (name, _, _), a, b in zip(groups, ends, ends[1:])}
        self._out = np.zeros(ends[-1])
        per_axle = len(AXLE_OUTPUTS)
        order = ([(g, i) for i in range(1, self.n_axles + 1) for g in groups[:per_axle]]
                 + [(g, k) for g in groups[per_axle:] for k in range(1, g[1] + 1)])
        for (name, _, text), k in order:
            index = self._slices[name].start + k - 1
            self.register_variable(Real(f"{name}_{k}", causality=OUTPUT, variability=CONT, initial=EXACT,
                                        description=text.format(k), getter=lambda i=index: float(self._out[i])))
        self.register_table([ERROR_ROW])

    # -- SlaveSupport hooks ------------------------------------------------------------
    def setup(self):
        """Build the bridge from the parameters; state at rest with consistent q''."""
        self._bridge, self._slot_x, self._substeps = self._build()
        x, v, a, F = self._inputs()
        self._q, self._qd, self._qdd = self._bridge.at_rest(x, F)
        self._F_prev = F
        self._out[self._slices["monitor_x"]][:len(self._slot_x)] = self._slot_x
        self._publish(x, v, a)

    def advance(self, t, h):
        """One communication step of length h (s) in ``substeps`` equal steps."""
        x0, v0, a0, F1 = self._inputs()
        q, qd, qdd = self._bridge.advance(h, self._q, self._qd, self._qdd, x0, v0, a0, self._F_prev, F1,
                                          self._substeps)
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()):
            raise FloatingPointError("the modal state is no longer finite")
        self._q, self._qd, self._qdd, self._F_prev = q, qd, qdd, F1
        self._publish(travel(x0, v0, a0, h), v0 + a0 * h, a0)

    # -- helpers -------------------------------------------------------------------------
    def _build(self):
        """(ModalBridge, output monitor positions, substeps); a bad value raises ValueError
        naming the FMU parameter (kernel field names translated, value as the user set it)."""
        try:
            spans = parse_floats("spans", self.spans)
            EI, rhoA = (parse_floats(name, getattr(self, name)) for name in ("EI", "rhoA"))
            EI, rhoA = (values * len(spans) if len(values) == 1 else values for values in (EI, rhoA))
            beam = Beam(spans, EI, rhoA, str(self.left_end).strip(), str(self.right_end).strip())
            n_modes = check_whole("n_modes", self.n_modes, 1)
            check_whole("substeps", self.substeps, 1, MAX_SUBSTEPS)
            stepper = make_stepper(str(self.integrator).strip().lower(), self.theta)
            rough = fmu_roughness(self.roughness, {p.fmu: getattr(self, p.fmu) for p in FMU_PARAMETERS}, beam.length)
            extra = parse_floats("monitor_positions", self.monitor_positions) if str(self.monitor_positions).strip() else ()
            monitors = tuple(map(float, beam.midspans)) + extra
            bridge = ModalBridge(modal_basis(beam, n_modes), stepper, rough, self.damping, monitors)
        except ParameterError as exc:
            name = _FIELD_TO_PARAMETER.get(exc.field, exc.field)
            shown = getattr(self, name) if name in self.__dict__ else exc.value   # as the user set it
            raise ValueError(f"parameter '{name}' = {shown!r}: {exc.reason}") from None
        if len(monitors) > self.n_slots:
            self.log(f"{len(monitors)} monitor positions but {self.n_slots} output slots: "
                     f"positions {monitors[self.n_slots:]} are not output", Fmi2Status.warning)
        return bridge, monitors[:self.n_slots], int(self.substeps)

    def _inputs(self):
        """x, v, a (step start), F (step end) as arrays (N,); ValueError naming a non-finite one."""
        return tuple(np.array(finite_inputs(self, self._input_names)).reshape(4, self.n_axles))

    def _publish(self, x, v, a):
        """Outputs at positions x (speeds v, accelerations a) from the current modal state."""
        bridge, out, sl = self._bridge, self._out, self._slices
        for (name, _, _), values in zip(AXLE_OUTPUTS, bridge.under_wheels(self._q, self._qd, self._qdd, x, v, a)):
            out[sl[name]] = values
        m, n_mon = min(self.n_modal, bridge.n), len(self._slot_x)
        out[sl["q"]][:m], out[sl["qd"]][:m] = self._q[:m], self._qd[:m]
        w, M = bridge.monitor(self._q)
        out[sl["w"]][:n_mon], out[sl["M"]][:n_mon] = w[:n_mon], M[:n_mon]
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:   # e.g. a speed so large that v^2 r'' overflows
            name = next(n for n, part in sl.items() if part.start <= bad[0] < part.stop)
            k = bad[0] - sl[name].start + 1
            raise FloatingPointError(f"output {name}_{k} = {float(out[bad[0]])!r} is not finite")
