"""FMI 2.0 co-simulation slave ``OnboardRotor``: a thin pythonfmu adapter over ``rotor_model.cosim``.

Where it sits: ``rotor_model`` (physics) -> ``rotor_model.cosim.CosimRotor`` (stepper + interface table) -> this
module (FMI adapter) -> ``build_fmu.py`` (packages, fixes and validates the FMU). The FMU's binary is the
project's own FMI layer (``fmu_src/export/pyslave_fmi2.c``), not pythonfmu's; it calls the methods below and turns
their results into FMI statuses: ``None`` is fmi2OK, an int is that status, and an exception carrying
``fmi_status`` (:class:`FmiError`, :class:`FmiDiscard`) gives that status with its text logged as is. Any other
exception is a bug: fmi2Error with the traceback logged. fmi2Fatal is never returned.

No physics lives here. The adapter

* registers one FMI variable per row of the rig's interface table (``rotor_model.cosim.interface_table``), never a
  hard-coded name; the rig is ``resources/rig.toml`` when the FMU carries one (``build_fmu.py --rig``), else the
  packaged default rig;
* refuses, with fmi2Error and a message naming the value reference, the variable and the value: an unknown value
  reference, a value reference of another type, setting an output, a non-finite input, a parameter value the
  rotor rejects (out of range, not finite, a ``fixed`` parameter after initialization). A refused set changes
  nothing (every value reference of the call is checked before any value is applied; parameters are applied in
  order and the message says which were);
* calls :meth:`CosimRotor.initialize` in ``fmi2ExitInitializationMode`` and :meth:`CosimRotor.do_step` in
  ``fmi2DoStep``: a step the rotor refuses before stepping (bad step size, wrong communication point) is the
  caller's mistake (fmi2Error); a step that was attempted but left the finite range is numerical trouble
  (fmi2Discard); validity warnings give fmi2Warning (the first ``MAX_LOGGED_WARNINGS`` logged in full);
* keeps the FMU state (solver state, inputs, outputs, counters) as a dict and serializes it with the checked
  binary format of :mod:`rotor_model.cosim_state` (never pickle).

Nothing in this module is shared between instances: module level holds only constants and classes.
"""
from __future__ import annotations

import copy
import hashlib
import importlib
import math
import os
import sys
import traceback
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: Number of validity warnings logged in full per instance; later ones are counted.
MAX_LOGGED_WARNINGS = 20
#: Kind tag of the serialized FMU state (rotor_model.cosim_state); bump when the dict's layout changes.
STATE_KIND = "OnboardRotor-fmu-state/1"
#: Rig file inside the FMU's resources/ (written by build_fmu.py); absent: the packaged default rig.
RIG_FILE = "rig.toml"

_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"continuous": Fmi2Variability.continuous, "fixed": Fmi2Variability.fixed,
                "tunable": Fmi2Variability.tunable}
_OK, _WARNING = 0, 1


class FmiError(Exception):
    """The caller's mistake: fmi2Error, the message is logged as is (no traceback)."""

    fmi_status = int(Fmi2Status.error)


class FmiDiscard(Exception):
    """Recoverable numerical trouble: fmi2Discard, the message is logged as is."""

    fmi_status = int(Fmi2Status.discard)


def _load_cosim():
    """``rotor_model.cosim`` for a new instance.

    Python keeps imported modules for the life of the process, so a second FMU load in one process (for example
    two ``fmpy.simulate_fmu`` calls, each extracting the FMU into a new directory and deleting it afterwards)
    would find ``rotor_model`` imported from a directory that no longer exists. Such a stale package is dropped
    from ``sys.modules`` and imported again from this instance's ``resources/`` (on ``sys.path``). A package whose
    files exist (the developer's checkout, or an FMU's resources) is kept.
    """
    mod = sys.modules.get("rotor_model.cosim")
    if mod is not None and not os.path.exists(getattr(mod, "__file__", "") or ""):
        for name in [m for m in sys.modules if m == "rotor_model" or m.startswith("rotor_model.")]:
            del sys.modules[name]
    return importlib.import_module("rotor_model.cosim")


def _shapes(obj):
    """Shapes of the arrays in a (dataclass or dict) solver state, by field name."""
    fields = obj if isinstance(obj, dict) else getattr(obj, "__dict__", {})
    return {k: getattr(v, "shape", None) for k, v in fields.items()}


def _shapes_differ(a, b) -> bool:
    """Whether two solver states hold arrays of different shapes under one name (a field that one of them does
    not hold yet, None, such as the saved start of a predicted step before the first step, does not count)."""
    sa, sb = _shapes(a), _shapes(b)
    return set(sa) != set(sb) or any(sa[k] is not None and sb[k] is not None and sa[k] != sb[k] for k in sa)


class OnboardRotor(Fmi2Slave):
    """Flexible composite-shaft rotor on a moving base (FMI 2.0 co-simulation)."""

    author = "onboard-rotor developers"
    description = ("Onboard composite hollow-shaft rotor (SHBT + Kelvin-Voigt + Timoshenko FE) on a moving "
                   "base; inputs: base motion, outputs: sensor displacements relative to the base, bearing "
                   "forces, absolute disk positions")
    version = "0.2.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cosim = self._cosim = _load_cosim()
        from rotor_model import cosim_state

        self._state_codec = cosim_state
        self._CosimError = cosim.CosimError
        rig_path = os.path.join(self.resources, RIG_FILE) if self.resources else None
        self._rig_path = rig_path if rig_path and os.path.isfile(rig_path) else None
        self._rotor = cosim.CosimRotor(self._rig_path)
        self._table = tuple(getattr(self._rotor, "table", None) or cosim.interface_table(self._rotor.rig0))
        self._input_names = tuple(v.name for v in self._table if v.causality == "input")
        self._output_names = tuple(v.name for v in self._table if v.causality == "output")
        # inputs and outputs as plain lists (never re-bound: get_real/set_real hand them over directly)
        self._u = [0.0] * len(self._input_names)
        self._y = [0.0] * len(self._output_names)
        self._t0 = 0.0
        self._initialized = False
        self._init_fault: str | None = None   # why the last initialization failed
        self._n_warnings = 0
        # value reference -> (kind, index or name, table row); kinds: 'input', 'output', 'parameter'
        self._real: dict[int, tuple] = {}
        self._bool: dict[int, tuple] = {}
        self._names: dict[int, str] = {}
        for var in self._table:
            self._register(var)
        self._in_vrs = [vr for vr, (k, _, _) in self._real.items() if k == "input"]
        self._out_vrs = [vr for vr, (k, _, _) in self._real.items() if k == "output"]
        self._signature = hashlib.sha256(repr(self._interface_signature()).encode()).hexdigest()

    # ------------------------------------------------------------------ registration
    def _register(self, var) -> None:
        kwargs = dict(causality=_CAUSALITY[var.causality], variability=_VARIABILITY[var.variability],
                      description=var.description)
        rotor = self._rotor
        if var.causality == "input":
            k = self._input_names.index(var.name)
            self._u[k] = float(var.start)
            u = self._u
            getter, ref = (lambda k=k: u[k]), k
        elif var.causality == "output":
            k = self._output_names.index(var.name)
            y = self._y
            getter, ref = (lambda k=k: y[k]), k
        elif var.causality == "parameter":
            name = var.name
            getter, ref = (lambda name=name: rotor.get_parameter(name)), name
        else:  # pragma: no cover - the interface table only has these three
            raise ValueError(f"variable {var.name!r}: unsupported causality {var.causality!r}")
        if var.type == "Boolean":
            if var.variability == "continuous":
                kwargs["variability"] = Fmi2Variability.discrete
            sv = Boolean(var.name, getter=lambda g=getter: bool(g()), setter=None, **kwargs)
        else:
            sv = Real(var.name, getter=lambda g=getter: float(g()), setter=None, **kwargs)
        self.register_variable(sv, nested=False)
        table = self._bool if var.type == "Boolean" else self._real
        table[sv.value_reference] = (var.causality, ref, var)
        self._names[sv.value_reference] = var.name

    # ------------------------------------------------------------------ get/set
    def _describe(self, vr) -> str:
        name = self._names.get(vr)
        return f"value reference {vr} ({name})" if name else f"value reference {vr} (unknown to this FMU)"

    def _lookup(self, table: dict, vrs, type_name: str, setting: bool) -> list:
        rows = []
        for vr in vrs:
            row = table.get(vr)
            if row is None:
                other = "of another type" if vr in self._names else "unknown"
                raise FmiError(f"{self._describe(vr)} is {other}: not a {type_name} variable of this FMU "
                               f"(nothing was {'set' if setting else 'read'})")
            if setting and row[0] == "output":
                raise FmiError(f"{self._describe(vr)} is an output: it cannot be set (nothing was set)")
            rows.append(row)
        return rows

    def set_real(self, vrs, values):
        u = self._u
        if vrs == self._in_vrs:                                # the hot path: all inputs in table order
            if math.isfinite(sum(values)):                     # NaN/inf propagate into the sum
                u[:] = values
                return None
        rows = self._lookup(self._real, vrs, "Real", setting=True)
        for (kind, ref, var), vr, value in zip(rows, vrs, values):
            if kind == "input" and not math.isfinite(value):
                raise FmiError(f"fmi2SetReal: input {var.name} ({self._describe(vr)}): expected a finite value "
                               f"[{var.unit}], got {value!r}; no value of this call was set")
        done = []
        for (kind, ref, var), value in zip(rows, values):
            if kind == "input":
                u[ref] = float(value)
            else:
                self._set_parameter(var, value, done)
            done.append(var.name)
        return None

    def _set_parameter(self, var, value, done) -> None:
        try:
            self._rotor.set_parameter(var.name, value)
        except self._CosimError as exc:
            applied = f"; values applied before it in this call: {', '.join(done)}" if done else ""
            raise FmiError(f"set {var.name} = {value!r} refused, value {self._rotor.get_parameter(var.name)!r} "
                           f"kept: {exc}{applied}") from None

    def get_real(self, vrs):
        if vrs == self._out_vrs:                               # the hot path: all outputs in table order
            return self._y
        out = []
        for kind, ref, var in self._lookup(self._real, vrs, "Real", setting=False):
            out.append(self._u[ref] if kind == "input" else self._y[ref] if kind == "output"
                       else float(self._rotor.get_parameter(ref)))
        return out

    def set_boolean(self, vrs, values):
        rows = self._lookup(self._bool, vrs, "Boolean", setting=True)
        done = []
        for (kind, ref, var), value in zip(rows, values):
            self._set_parameter(var, bool(value), done)
            done.append(var.name)

    def get_boolean(self, vrs):
        return [bool(self._rotor.get_parameter(ref)) for _, ref, _ in
                self._lookup(self._bool, vrs, "Boolean", setting=False)]

    def _no_such(self, vrs, type_name):
        for vr in vrs:
            raise FmiError(f"{self._describe(vr)}: this FMU has no {type_name} variables")
        return []

    def get_integer(self, vrs):
        return self._no_such(vrs, "Integer")

    def set_integer(self, vrs, values):
        self._no_such(vrs, "Integer")

    def get_string(self, vrs):
        return self._no_such(vrs, "String")

    def set_string(self, vrs, values):
        self._no_such(vrs, "String")

    # ------------------------------------------------------------------ model description
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:
        """pythonfmu's XML plus min/max and ModelStructure/InitialUnknowns (units: build_fmu.py)."""
        root = super().to_xml(model_options)
        by_name = {v.name: v for v in self._table}
        initial_unknowns = []
        for index, sv in enumerate(root.find("ModelVariables").findall("ScalarVariable"), start=1):
            var = by_name[sv.get("name")]
            real = sv.find("Real")
            if real is not None:
                if var.min is not None:
                    real.set("min", f"{var.min:.16g}")
                if var.max is not None:
                    real.set("max", f"{var.max:.16g}")
            if sv.get("causality") == "output" and sv.get("initial") in (None, "calculated", "approx"):
                initial_unknowns.append(index)
        if initial_unknowns:
            node = SubElement(root.find("ModelStructure"), "InitialUnknowns")
            for index in initial_unknowns:
                SubElement(node, "Unknown", attrib=dict(index=str(index)))
        return root

    # ------------------------------------------------------------------ FMI life cycle
    def setup_experiment(self, start_time: float, stop_time, tolerance):
        if not math.isfinite(start_time):
            raise FmiError(f"fmi2SetupExperiment: startTime must be finite [s], got {start_time!r}")
        self._t0 = float(start_time)

    def exit_initialization_mode(self):
        try:
            warnings = self._rotor.initialize(self._t0, list(self._u))
            self._y[:] = self._rotor.outputs().tolist()
        except self._CosimError as exc:
            self._init_fault = f"initialization at t = {self._t0!r} s failed: {exc}"
            raise FmiError(self._init_fault) from None
        except Exception:
            self._init_fault = f"initialization at t = {self._t0!r} s failed:\n{traceback.format_exc()}"
            raise
        self._init_fault = None
        self._initialized = True
        return self._warn_all(warnings)

    def do_step(self, current_time: float, step_size: float):
        if not self._initialized:
            raise FmiError(f"fmi2DoStep(t = {current_time!r} s) refused: "
                           + (self._init_fault or "the FMU is not initialized (call fmi2ExitInitializationMode)"))
        rotor = self._rotor
        t_before = rotor.time
        try:
            warnings = rotor.do_step(current_time, step_size, self._u)
        except self._CosimError as exc:
            if rotor.time == t_before:     # refused before stepping: the arguments were wrong
                raise FmiError(f"fmi2DoStep(t = {current_time!r} s, h = {step_size!r} s) refused: {exc}") from None
            raise FmiDiscard(f"fmi2DoStep(t = {current_time!r} s, h = {step_size!r} s): {exc}") from None
        y = rotor.outputs().tolist()
        if not math.isfinite(sum(y)):
            bad = ", ".join(f"{n} = {v!r}" for n, v in zip(self._output_names, y) if not math.isfinite(v))
            raise FmiDiscard(f"fmi2DoStep(t = {current_time!r} s, h = {step_size!r} s): non-finite output(s) "
                             f"{bad}; outputs keep their last finite values")
        self._y[:] = y
        return self._warn_all(warnings) if warnings else None

    def _warn_all(self, warnings) -> int:
        for message in warnings:
            self._n_warnings += 1
            if self._n_warnings <= MAX_LOGGED_WARNINGS:
                self.log(f"model validity: {message}", Fmi2Status.warning)
                if self._n_warnings == MAX_LOGGED_WARNINGS:
                    self.log(f"{MAX_LOGGED_WARNINGS} validity warnings logged; further ones are counted and "
                             "reported at fmi2Terminate", Fmi2Status.warning)
        return _WARNING if warnings else _OK

    def terminate(self):
        if self._n_warnings > MAX_LOGGED_WARNINGS:
            self.log(f"{self._n_warnings} validity warnings in total "
                     f"({self._n_warnings - MAX_LOGGED_WARNINGS} not logged individually)", Fmi2Status.warning)

    # ------------------------------------------------------------------ FMU state
    def _interface_signature(self):
        return tuple((v.name, v.causality, v.variability, v.type) for v in self._table)

    def _get_fmu_state(self) -> dict[str, Any]:
        return {"signature": self._signature, "rotor": copy.deepcopy(self._rotor.get_state()),
                "u": list(self._u), "y": list(self._y), "t0": self._t0, "initialized": self._initialized,
                "init_fault": self._init_fault, "n_warnings": self._n_warnings}

    def _check_fmu_state(self, state) -> dict[str, Any]:
        keys = {"signature", "rotor", "u", "y", "t0", "initialized", "init_fault", "n_warnings"}
        if not isinstance(state, dict) or set(state) != keys:
            raise FmiError(f"FMU state: expected a state of this FMU (keys {sorted(keys)}), got "
                           f"{sorted(state) if isinstance(state, dict) else type(state).__name__}")
        if state["signature"] != self._signature:
            raise FmiError("FMU state: saved by an FMU with another interface (other rig or version); not restored")
        for name, n in (("u", len(self._u)), ("y", len(self._y))):
            v = state[name]
            if not (isinstance(v, list) and len(v) == n and all(isinstance(x, float) for x in v)):
                raise FmiError(f"FMU state: '{name}' must be {n} floats")
        self._state_codec.check_cosim_state(state["rotor"])
        return state

    def _set_fmu_state(self, state: dict[str, Any]):
        try:
            self._check_fmu_state(state)
        except self._state_codec.StateFormatError as exc:
            raise FmiError(f"fmi2SetFMUstate: {exc}; not restored") from None
        backup = self._get_fmu_state()
        mine, theirs = backup["rotor"], state["rotor"]
        if mine["params"] == theirs["params"] and _shapes_differ(mine["stepper"], theirs["stepper"]) \
                and mine["stepper"] is not None and theirs["stepper"] is not None:
            raise FmiError("fmi2SetFMUstate: the solver state's array sizes do not match this model's "
                           f"({_shapes(theirs['stepper'])} instead of {_shapes(mine['stepper'])}); not restored")
        try:
            self._rotor.set_state(copy.deepcopy(state["rotor"]))
        except Exception as exc:
            self._rotor.set_state(backup["rotor"])       # the instance keeps the state it had
            detail = str(exc) if isinstance(exc, self._CosimError) else traceback.format_exc()
            raise FmiError(f"fmi2SetFMUstate: the state could not be restored, the previous one is kept: "
                           f"{detail}") from None
        self._u[:] = state["u"]
        self._y[:] = state["y"]
        self._t0 = state["t0"]
        self._initialized = bool(state["initialized"])
        self._init_fault = state["init_fault"]
        self._n_warnings = int(state["n_warnings"])

    def _fmu_state_to_bytes(self, state: dict[str, Any]) -> bytes:
        return self._state_codec.encode(self._check_fmu_state(state), kind=STATE_KIND)

    def _fmu_state_from_bytes(self, data: bytes) -> dict[str, Any]:
        try:
            return self._check_fmu_state(self._state_codec.decode(data, kind=STATE_KIND))
        except self._state_codec.StateFormatError as exc:
            raise FmiError(f"fmi2DeSerializeFMUstate: {exc}") from None
