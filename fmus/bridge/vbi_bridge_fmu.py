"""VbiBridge: the modal bridge (vbi_kernels.bridge.modal.ModalBridge) as an FMI 2.0 co-simulation slave:
a declarative variable table, parameter parsing and calls into the kernels (``setup``:
``ModalBridge.at_rest``; ``advance``: ``ModalBridge.impulse`` and ``ModalBridge.advance``;
outputs: ``under_wheels``, ``monitor``, ``mobility_matrix``, ``compliance``, ``kinetic_energy``,
``point_velocity`` and ``StaticReference.step_response``).  Equations, variables, input
timing and the error contract: README.md here; what a master may rely on: docs/interface.md.

``fmus/build.py`` fixes ``axles``, ``spans``, ``monitors``, ``modal`` and ``points`` (per-axle groups,
span parameter slots, monitor, modal and deck-point output slots) and ``choices`` (Enumerations or
Integers) through pythonfmu's ``newargs``, rewriting the defaults of
``__init__`` in the shipped copy: so no ``from __future__`` here (it prepends an import) and
plain literal defaults.
"""
import os
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from vbi_kernels.bridge.beam import END_CONDITIONS, Beam
from vbi_kernels.bridge.modal import ModalBridge, travel
from vbi_kernels.bridge.modes import modal_basis
from vbi_kernels.bridge.roughness import FMU_KINDS, FMU_PARAMETERS, ROUGHNESS_KINDS, fmu_roughness
from vbi_kernels.bridge.static import StaticReference
from vbi_kernels.common.errors import ParameterError, check_nonnegative, check_positive, check_whole
from vbi_kernels.common.steppers import INTEGRATORS, MAX_THETA, make_stepper
from fmus.support import (ERROR_ROW, MAX_SUBSTEPS, PLAUSIBLE_DEFLECTION, TIMING_ROW, Choices, SlaveSupport,
                          check_choice_type, finite_inputs)

PARAM, INPUT, OUTPUT = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
FIXED, CONT, DISC, CALCULATED = Fmi2Variability.fixed, Fmi2Variability.continuous, Fmi2Variability.discrete, Fmi2Initial.calculated

# the choices, Enumerations of the model description (the kernels own the names)
ENDS = Choices.of("vbi.EndCondition", "outer end of the beam", END_CONDITIONS,
                  ("on a pinned support", "built in", "no support: an overhang"))
KINDS = Choices.of("vbi.Roughness", "deck roughness", FMU_KINDS)
INTEGRATORS_ = Choices.of("vbi.Integrator", "time stepper", INTEGRATORS,
                          ("Wilson's theta method", "Newmark's average acceleration"))


def _roughness_row(kind, p):
    """A rough_... parameter's row, as vbi_kernels.bridge.roughness declares it."""
    text = f"{kind}: {p.description}"
    if p.choices:
        choices = Choices.of("vbi." + "".join(word.capitalize() for word in p.name.split("_")), p.description,
                             p.choices)
        return (p.fmu, choices, p.default, None, f"{text}: {choices.listing()}")
    return (p.fmu, {float: Real, int: Integer}.get(p.type, String), p.default, p.unit, text, p.bounds)


# parameters: name, type, start, unit, description[, (min, max)]; the spans' after them, per slot
PARAMETERS = (
    ("left_end", ENDS, "pinned", None, "outer end condition: 1 pinned | 2 clamped | 3 free"),
    ("right_end", ENDS, "pinned", None, "outer end condition: 1 pinned | 2 clamped | 3 free"),
    ("n_modes", Integer, 8, None, "modes kept (-), >= 1", (1, None)),
    ("damping", Real, 0.0, "1", "modal damping ratio (-), >= 0", (0.0, None)),
    ("roughness", KINDS, "none", None, f"deck roughness: {KINDS.listing()}"),
    *(_roughness_row(kind, p) for kind in FMU_KINDS for p in ROUGHNESS_KINDS[kind].parameters if p.fmu),
    ("integrator", INTEGRATORS_, "wilson", None, "time stepper: 1 wilson | 2 newmark"),
    ("theta", Real, 1.4, "1", "Wilson's theta (-), >= 1", (1.0, MAX_THETA)),
    ("substeps", Integer, 1, None, f"internal steps per communication step (-), 1 .. {MAX_SUBSTEPS}",
     (1, MAX_SUBSTEPS)),
)
# per span slot s (the first n_spans are the bridge, from the left end): name, unit, start, meaning
SPAN_PARAMETERS = (("span", "m", 25.0, "length, > 0"), ("EI", "N.m2", 5e10, "bending stiffness, > 0"),
                   ("rhoA", "kg/m", 1e4, "mass per length, > 0"))
# Real inputs and outputs, _i per axle, _k per monitor slot, _j per mode: name, unit, meaning
# (name, unit, meaning, start): the starts make the default experiment a response, the
# default vehicle's axle load (M1 + M2) g standing at the default span's middle from t = 0
# (a host that sets no input holds them: a moving axle needs a master moving x)
INPUTS = (("x", "m", "position at the start of the step", 12.5),
          ("v", "m/s", "horizontal speed at the start of the step", 0.0),
          ("a", "m/s2", "horizontal acceleration during the step", 0.0),
          ("F", "N", "upward force of the deck on the wheel, at the step start (input_timing = start) or end",
           1226250.0))
AXLE_OUTPUTS = (("u", "m", "deck surface w + r under the axle (eq. 2)"), ("ud", "m/s", "its total rate (eq. 3)"),
                ("udd", "m/s2", "its total acceleration (eq. 4)"),
                ("mobility", "1/kg", "sum of Phi_j(x)^2 / m_j under the axle"))
MONITOR_OUTPUTS = (("w", "m", "upward deflection"), ("M", "N.m", "sagging moment EI w''"),
                   ("monitor_x", "m", "position (0: slot unused)"))
MODAL_OUTPUTS = (("q", "m", "modal co-ordinate"), ("qd", "m/s", "modal velocity"))
# appended after the groups above (value references in this order, ``error`` last)
AXLE_PARAMETERS = (("W", "N", "static axle load (M1 + M2) g, the load of the static reference, >= 0 "
                              "(0 leaves the axle out of it)"),)
DECK_OUTPUTS = (("length", "m", "total length L = sum of the spans: an axle is on the deck for 0 <= x <= L"),
                ("r_entry", "m", "roughness at x = 0: the level of the approach road"),
                ("kinetic_energy", "J", "kinetic energy of the bridge, 1/2 sum_j m_j qd_j^2"))
COUNT_OUTPUTS = (("monitor_count", "monitor slots in use: the first ones (-)"),
                 ("mode_count", "modal slots in use, min(n_modes, modal) (-)"))
STATIC_OUTPUTS = (("w_static", "m", "static deflection (up) under the loads W at the axle positions at the step end"),
                  ("M_static", "N.m", "static sagging moment under the loads W at the step end"),
                  ("w_static_min", "m", "lowest static deflection over the step (step end and monitor crossings)"),
                  ("M_static_max", "N.m", "largest static moment over the step (step end and monitor crossings)"))
PAIR_OUTPUTS = (("mobility", "1/kg", "impulse mobility sum_j Phi_j(x_i) Phi_j(x_l) / m_j between the points "
                                     "under the axles; 0 if either is off the bridge"),
                *((f"d{name}_dF", f"{unit}/N", f"d{name}_i/dF_l over the last step: the end-of-step {name} under "
                                               f"axle i per unit end-of-step force F_l (exact: the step is affine in "
                                               f"F); 0 before the first step") for name, unit in
                  (("u", "m"), ("ud", "m/s"), ("udd", "m/s2"))))
POINT_OUTPUTS = (("point_x", "m", "position (p - 1) L / (P - 1) on the deck"),
                 ("wd", "m/s", "deck velocity dw/dt at point_x"))
# discrete Real inputs per axle, appended after every output group (before ``error``)
IMPULSE_INPUTS = (("J", "N.s", "impulse of the deck on the wheel, upward on the wheel (downward on the deck), "
                               "applied at the start of every step while nonzero (set it back to 0)"),)
FLAG_OUTPUTS = (("implausible", f"1 if at the end of the step a deflection (monitors, under the axles) exceeded "
                                 f"{PLAUSIBLE_DEFLECTION:g} of the longest span: the coupling has probably diverged"),)
#: the outputs computed when first read after a step, by group: the static reference, the
#: mobility matrix, the interface matrices, the deck velocity at the points
LAZY_GROUPS = frozenset({"static", "mobility", "compliance", "points"})
# kernel ParameterError.field -> the FMU parameter a user has to change (roughness: fmu_roughness)
_FIELD_TO_PARAMETER = {"left": "left_end", "right": "right_end", "ends": "left_end/right_end", "n": "n_modes"}


class VbiBridge(SlaveSupport, Fmi2Slave):
    """Multi-span Bernoulli-Euler bridge in modal co-ordinates under ``axles`` moving forces."""

    author = "vbi-cosim"
    description = ("Modal multi-span bridge under moving wheel forces (Cheng et al. 1999, eqs. 26-33); "
                   "outputs the deck surface under each axle (eqs. 2-4) and monitor deflections/moments")
    # with the default inputs: the span's vibration under a load applied at t = 0, about
    # three periods of its first mode
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.5, step_size=0.001)
    # built in setup(), never mutated afterwards: rollback shares them instead of copying
    SHARED_STATE = frozenset({"_bridge", "_static", "_W", "_slices", "_out_names", "_lazy_of", "_lazy_slices"})

    def __init__(self, axles=1, spans=6, monitors=8, modal=50, points=201, choices="enumeration", **kwargs):
        super().__init__(**kwargs)
        self.choice_type = check_choice_type(choices)
        # set at build time (fmus/build.py checks them): an error here is the builder's
        self.n_axles, self.n_span_slots, self.n_slots, self.n_modal, self.n_points = (
            check_whole(name, value, low) for name, value, low in
            (("axles", axles, 1), ("spans", spans, 1), ("monitors", monitors, 0), ("modal", modal, 0),
             ("points", points, 0)))
        self._input_names = tuple(f"{q}_{i}" for q in ("x", "v", "a", "F") for i in range(1, self.n_axles + 1))
        self._impulse_names = tuple(f"{name}_{i}" for name, _, _ in IMPULSE_INPUTS
                                    for i in range(1, self.n_axles + 1))
        self.error = ""
        self._t, self._initialized = 0.0, False
        self.register_table((name, PARAM, FIXED, *rest) for name, *rest in PARAMETERS)
        self.register_table([("n_spans", PARAM, FIXED, Integer, 1, None,
                              "spans in use: span_s, EI_s, rhoA_s for s = 1 .. n_spans, from the left end",
                              (1, self.n_span_slots))])
        self.register_table((f"{name}_{s}", PARAM, FIXED, Real, start, unit, f"span {s}: {what}", (0.0, None))
                            for s in range(1, self.n_span_slots + 1) for name, unit, start, what in SPAN_PARAMETERS)
        self.register_table([("n_monitor_positions", PARAM, FIXED, Integer, 0, None,
                              "extra monitors in use: monitor_position_k for k = 1 .. n_monitor_positions",
                              (0, self.n_slots))])
        self.register_table((f"monitor_position_{k}", PARAM, FIXED, Real, 0.0, "m",
                             f"extra monitor {k}: position, 0 .. L; the monitors are the mid-span of every span, "
                             f"then these", (0.0, None)) for k in range(1, self.n_slots + 1))
        self.register_table((f"{name}_{i}", INPUT, CONT, Real, start, unit, f"axle {i}: {what} ({unit})")
                            for i in range(1, self.n_axles + 1) for name, unit, what, start in INPUTS)
        # Real outputs live in one array (rollback copies one array, not hundreds of
        # attributes); each variable reads its entry through a getter.  A group is
        # (key, variable names, descriptions), contiguous in the array.
        axles, slots = range(1, self.n_axles + 1), range(1, self.n_slots + 1)
        modal, points = range(1, self.n_modal + 1), range(1, self.n_points + 1)
        per_axle = [(n, [f"{n}_{i}" for i in axles], [f"axle {i}: {what} ({u}); 0 off the bridge" for i in axles])
                    for n, u, what in AXLE_OUTPUTS]
        per_slot = [(n, [f"{n}_{k}" for k in slots], [f"monitor {k}: {what} ({u})" for k in slots])
                    for n, u, what in MONITOR_OUTPUTS]
        per_mode = [(n, [f"{n}_{j}" for j in modal], [f"mode {j}: {what} ({u}); 0 beyond n_modes" for j in modal])
                    for n, u, what in MODAL_OUTPUTS]
        deck = [(n, [n], [f"{what} ({u})"]) for n, u, what in DECK_OUTPUTS]
        static = [(n, [f"{n}_{k}" for k in slots], [f"monitor {k}: {what} ({u})" for k in slots])
                  for n, u, what in STATIC_OUTPUTS]
        pairs = [(f"{n}_pairs", [f"{n}_{i}_{l}" for i in axles for l in axles],
                  [f"axles {i}, {l}: {what} ({u})" for i in axles for l in axles]) for n, u, what in PAIR_OUTPUTS]
        per_point = [(n, [f"{n}_{p}" for p in points], [f"point {p}: {what} ({u})" for p in points])
                     for n, u, what in POINT_OUTPUTS]
        groups = per_axle + per_slot + per_mode + deck + static + pairs + per_point
        unit_of = {**{n: u for n, u, _ in AXLE_OUTPUTS + MONITOR_OUTPUTS + MODAL_OUTPUTS + DECK_OUTPUTS
                      + STATIC_OUTPUTS + POINT_OUTPUTS}, **{f"{n}_pairs": u for n, u, _ in PAIR_OUTPUTS}}
        ends = np.cumsum([0] + [len(names) for _, names, _ in groups]).tolist()
        self._slices = {key: slice(a, b) for (key, _, _), a, b in zip(groups, ends, ends[1:])}
        self._out_names = tuple(name for _, names, _ in groups for name in names)
        self._out = np.zeros(ends[-1])
        # the lazy groups: computed when first read after a step (LAZY_GROUPS)
        self._lazy_of = {**{key: "static" for key, _, _ in static}, "mobility_pairs": "mobility",
                         **{key: "compliance" for key, _, _ in pairs if key != "mobility_pairs"},
                         **{key: "points" for key, _, _ in per_point}}
        self._lazy_slices = {group: [self._slices[key] for key, g in self._lazy_of.items() if g == group]
                             for group in LAZY_GROUPS}
        self._pending, self._due = None, frozenset()

        def register_outputs(entries, lazy=False):   # (key, position in the group, name, description)
            self.register_outputs_in((name, self._slices[key].start + k, self._lazy_of[key] if lazy else None,
                                      unit_of[key], text) for key, k, name, text in entries)

        def entries(some):
            return [(key, k, name, text) for key, names, texts in some for k, (name, text) in enumerate(zip(names, texts))]

        # the first value references as before: u, ud, udd, mobility per axle, then monitors and modes
        register_outputs([(key, i, names[i], texts[i]) for i in range(self.n_axles) for key, names, texts in per_axle]
                         + entries(per_slot + per_mode))
        self.register_table((f"{name}_{i}", PARAM, FIXED, Real, 0.0, u, f"axle {i}: {what} ({u})", (0.0, None))
                            for i in axles for name, u, what in AXLE_PARAMETERS)
        register_outputs(entries(deck))
        self.register_table((name, OUTPUT, DISC, Integer, 0, None, what) for name, what in COUNT_OUTPUTS)
        register_outputs(entries(static + pairs + per_point), lazy=True)
        self.register_table((f"{name}_{i}", INPUT, DISC, Real, 0.0, u, f"axle {i}: {what} ({u})")
                            for name, u, what in IMPULSE_INPUTS for i in axles)
        self.register_table((name, OUTPUT, DISC, Integer, 0, None, what) for name, what in FLAG_OUTPUTS)
        self.register_table([TIMING_ROW])
        self._force_names = tuple(f"F_{i}" for i in axles)
        self.register_rates(self._force_names, ["N"] * self.n_axles)
        self.register_table([ERROR_ROW])

    # -- SlaveSupport hooks ------------------------------------------------------------
    def setup(self):
        """Build the bridge from the parameters; state at rest with consistent q''."""
        self._timing = self.checked_timing()
        self._bridge, self._static, self._W, self._slot_x, self._substeps = self._build()
        x, v, a, F = self._inputs()
        self._impulses()                                  # checked here, applied from the first step on
        self._q, self._qd, self._qdd = self._bridge.at_rest(x, F)
        self._F_prev = F
        bridge, out, sl = self._bridge, self._out, self._slices
        out[sl["monitor_x"]][:len(self._slot_x)] = self._slot_x
        out[sl["length"]] = bridge.modes.beam.length
        out[sl["r_entry"]] = bridge.roughness(np.zeros(1))[0]
        out[sl["point_x"]] = bridge.points
        self.monitor_count, self.mode_count = len(self._slot_x), min(self.n_modal, bridge.n)
        self._publish(x, v, a, 0.0)

    def advance(self, t, h):
        """One communication step of length h (s) in ``substeps`` equal steps, after the
        impulses J at its start (the axles at x0 on the deck)."""
        x0, v0, a0 = np.array(finite_inputs(self, self._input_names[:3 * self.n_axles])).reshape(3, self.n_axles)
        F0, F1 = self.input_ends(self._force_names, self._F_prev, h)
        qd = self._bridge.impulse(self._qd, x0, self._impulses())
        q, qd, qdd = self._bridge.advance(h, self._q, qd, self._qdd, x0, v0, a0, F0, F1, self._substeps)
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()):
            raise FloatingPointError("the modal state is no longer finite")
        self._q, self._qd, self._qdd, self._F_prev = q, qd, qdd, F1
        self._publish(x0, v0, a0, h)
        self._check_plausible(t + h)

    # -- helpers -------------------------------------------------------------------------
    def _build(self):
        """(ModalBridge, StaticReference of the output monitors, axle loads W, output monitor
        positions, substeps); a bad value raises ValueError naming the FMU parameter (kernel
        field names translated, value as the user set it)."""
        try:
            n_spans = check_whole("n_spans", self.n_spans, 1, self.n_span_slots)
            spans, EI, rhoA = (tuple(check_positive(f"{name}_{s}", getattr(self, f"{name}_{s}"))
                                     for s in range(1, n_spans + 1)) for name, *_ in SPAN_PARAMETERS)
            beam = Beam(spans, EI, rhoA, self.chosen("left_end"), self.chosen("right_end"))
            n_modes = check_whole("n_modes", self.n_modes, 1)
            check_whole("substeps", self.substeps, 1, MAX_SUBSTEPS)
            stepper = make_stepper(self.chosen("integrator"), self.theta)
            rough = fmu_roughness(self.chosen("roughness"), self._roughness_values(), beam.length)
            n_extra = check_whole("n_monitor_positions", self.n_monitor_positions, 0, self.n_slots)
            extra = tuple(self._on_deck(f"monitor_position_{k}", beam.length) for k in range(1, n_extra + 1))
            monitors = tuple(map(float, beam.midspans)) + extra
            W = np.array([check_nonnegative(f"W_{i}", getattr(self, f"W_{i}")) for i in range(1, self.n_axles + 1)])
            bridge = ModalBridge(modal_basis(beam, n_modes), stepper, rough, self.damping, monitors,
                                 np.linspace(0.0, beam.length, self.n_points))
        except ParameterError as exc:
            name = _FIELD_TO_PARAMETER.get(exc.field, exc.field)
            if name in ("spans", "EI", "rhoA"):   # the beam's, of every span in use: their slots
                slots = range(1, int(self.n_spans) + 1)
                quantities = [q for q, *_ in SPAN_PARAMETERS] if name == "spans" else [name]
                name = "/".join(f"{q}_{s}" for s in slots for q in quantities)
            shown = getattr(self, name) if name in self.__dict__ else exc.value   # as the user set it
            raise ValueError(f"parameter '{name}' = {shown!r}: {exc.reason}") from None
        if len(monitors) > self.n_slots:
            self.log(f"{len(monitors)} monitor positions but {self.n_slots} output slots: "
                     f"positions {monitors[self.n_slots:]} are not output", Fmi2Status.warning)
        slot_x = monitors[:self.n_slots]
        return bridge, StaticReference(beam, slot_x), W, slot_x, int(self.substeps)

    def _on_deck(self, name, length):
        x = getattr(self, name)
        if not (isinstance(x, (int, float)) and 0.0 <= x <= length):
            raise ParameterError(name, x, f"must be on the deck, 0 .. L = {length:g} m")
        return float(x)

    def _roughness_values(self) -> dict:
        """The rough_... parameters as fmu_roughness takes them: a choice by its name, a
        profile's file name in the FMU's resources folder (an absolute path as it is)."""
        values = {p.fmu: self.chosen(p.fmu) if p.choices else getattr(self, p.fmu) for p in FMU_PARAMETERS}
        for p in FMU_PARAMETERS:
            path = str(values[p.fmu]).strip() if p.type is Path else ""
            if path and not os.path.isabs(path):
                resources = self.resources or "."
                if not os.path.isfile(os.path.join(resources, path)):
                    raise ParameterError(p.fmu, values[p.fmu], f"no such file in the FMU's resources folder "
                                         f"({resources}): give an absolute path, or build the FMU with the file "
                                         f"(build_fmus.py --resource FILE)")
                values[p.fmu] = os.path.join(resources, path)
        return values

    def _inputs(self):
        """x, v, a, F as arrays (N,), as set (initialisation); ValueError naming a non-finite one."""
        return tuple(np.array(finite_inputs(self, self._input_names)).reshape(4, self.n_axles))

    def _impulses(self):
        """The impulses J (N s) as an array (N,); ValueError naming a non-finite one."""
        return np.array(finite_inputs(self, self._impulse_names))

    def _publish(self, x0, v0, a0, h):
        """Outputs at the end of a step of length h (0 at initialisation) from axle positions
        x0, speeds v0 and accelerations a0 at its start, from the current modal state."""
        bridge, out, sl = self._bridge, self._out, self._slices
        x, v, a = travel(x0, v0, a0, h), v0 + a0 * h, a0
        for (name, _, _), values in zip(AXLE_OUTPUTS, bridge.under_wheels(self._q, self._qd, self._qdd, x, v, a)):
            out[sl[name]] = values
        m, n_mon = min(self.n_modal, bridge.n), len(self._slot_x)
        out[sl["q"]][:m], out[sl["qd"]][:m] = self._q[:m], self._qd[:m]
        w, M = bridge.monitor(self._q)
        out[sl["w"]][:n_mon], out[sl["M"]][:n_mon] = w[:n_mon], M[:n_mon]
        out[sl["kinetic_energy"]] = bridge.kinetic_energy(self._qd)
        bad = np.flatnonzero(~np.isfinite(out))
        if bad.size:   # e.g. a speed so large that v^2 r'' overflows
            raise FloatingPointError(f"output {self._out_names[bad[0]]} = {float(out[bad[0]])!r} is not finite")
        # the static reference, the mobility matrix, the interface matrices and the deck
        # points: each group when first read (a master iterating a step reads the static
        # reference once, for the step it accepts; the interface matrices after a trial)
        self._pending, self._due = (x0, v0, a0, h, x), LAZY_GROUPS

    def _check_plausible(self, t):
        """Flag (and warn of, once the next step starts from this one) a deflection beyond
        PLAUSIBLE_DEFLECTION of the longest span (the forces: the vehicle FMU's check)."""
        out, sl, n_mon = self._out, self._slices, len(self._slot_x)
        limit = PLAUSIBLE_DEFLECTION * max(self._bridge.modes.beam.spans)
        deflections = np.concatenate([out[sl["w"]][:n_mon], out[sl["u"]]])
        k = int(np.argmax(np.abs(deflections)))
        worst = float(deflections[k])
        self.implausible = int(abs(worst) > limit)
        if self.implausible:
            name = f"w_{k + 1}" if k < n_mon else f"u_{k - n_mon + 1}"
            self.hold_warning("deflection", f"t = {t:.9g} s: {name} = {worst:.6g} m, beyond {PLAUSIBLE_DEFLECTION:g} "
                              f"of the longest span ({limit:.6g} m): the coupling has probably diverged; the output "
                              "'implausible' flags every such step (this is logged once)")

    def compute_group(self, group):
        """One lazy group of outputs for the step just taken (LAZY_GROUPS; SlaveSupport
        computes it when first read)."""
        x0, v0, a0, h, x = self._pending
        bridge, out, sl, n_mon = self._bridge, self._out, self._slices, len(self._slot_x)
        if group == "static":
            for name, values in zip(("w_static", "M_static", "w_static_min", "M_static_max"),
                                    self._static.step_response(x0, v0, a0, h, self._W)):
                out[sl[name]][:n_mon] = values
        elif group == "mobility":
            out[sl["mobility_pairs"]] = bridge.mobility_matrix(x).ravel()
        elif group == "compliance" and h > 0.0:   # at initialisation no step has been taken: 0
            for name, block in zip(("du_dF", "dud_dF", "dudd_dF"), bridge.compliance(h, x0, v0, a0, self._substeps)):
                out[sl[f"{name}_pairs"]] = block.ravel()
        elif group == "points":
            out[sl["wd"]] = bridge.point_velocity(self._qd)
        for part in self._lazy_slices[group]:
            bad = np.flatnonzero(~np.isfinite(out[part]))
            if bad.size:
                raise FloatingPointError(f"output {self._out_names[part.start + bad[0]]} is not finite")
