"""FMI 2.0 co-simulation slave ``OnboardRotor``: a thin pythonfmu adapter over ``rotor_model.cosim``.

Where it sits: ``rotor_model`` (physics) -> ``rotor_model.cosim.CosimRotor`` (stepper + interface
table) -> this module (FMI adapter) -> ``build_fmu.py`` (packages, fixes and validates the FMU).

No physics lives here. The adapter

* registers one FMI variable per row of :func:`rotor_model.cosim.interface_table` (never a hard-coded
  name), with causality, variability, start, min/max and the unit written in the description;
* forwards parameters to :meth:`CosimRotor.set_parameter` as soon as they are set, so a bad value is
  reported at ``fmi2SetReal``/``fmi2SetBoolean`` time (log message with status error naming the variable
  and the value). pythonfmu 0.7.0 turns any Python exception in a setter into ``fmi2Fatal``, so the setter
  does not raise: it keeps the previous value and latches the fault; every following ``fmi2DoStep``
  returns ``fmi2Discard`` (and logs the reason) until the variable is set to a valid value, the state is
  restored with ``fmi2SetFMUstate`` or the instance is reset;
* calls :meth:`CosimRotor.initialize` in ``fmi2ExitInitializationMode`` (static equilibrium) and
  :meth:`CosimRotor.do_step` in ``fmi2DoStep``; every exception is caught, logged with its text (and the
  traceback for anything that is not a :class:`CosimError`) and answered with ``fmi2Discard``;
* logs the stepper's validity warnings (status warning; the first ``MAX_LOGGED_WARNINGS`` in full, then
  a count at ``fmi2Terminate``) and discards a step whose outputs are not finite;
* keeps the FMU state (solver state, inputs, outputs, latched faults) as a picklable dict so that
  ``fmi2GetFMUstate``/``fmi2SetFMUstate``/``fmi2(De)SerializeFMUstate`` carry the solver state.

Messages reach the master only when it switches logging on (``loggingOn=fmi2True`` at instantiation, or
``fmi2SetDebugLogging``); statuses are returned in every case.
"""
from __future__ import annotations

import copy
import importlib
import math
import os
import pickle
import sys
import traceback

import numpy as np

#: Number of validity warnings logged in full per instance; later ones are counted.
MAX_LOGGED_WARNINGS = 20
#: Version of the pickled FMU-state layout (checked on restore).
STATE_FORMAT = 1


def _load_cosim():
    """``rotor_model.cosim`` for a new instance.

    Python keeps imported modules for the life of the process, so a second FMU load in one process (for
    example two ``fmpy.simulate_fmu`` calls, each extracting the FMU into a new directory and deleting it
    afterwards) would find ``rotor_model`` imported from a directory that no longer exists, whose data
    files (the rig file) cannot be read. Such a stale package is dropped from ``sys.modules`` and imported
    again from this instance's ``resources/`` (first on ``sys.path``). A package whose files exist (the
    developer's checkout, or the FMU's own resources) is kept.
    """
    mod = sys.modules.get("rotor_model.cosim")
    if mod is not None and not os.path.exists(getattr(mod, "__file__", "") or ""):
        for name in [m for m in sys.modules if m == "rotor_model" or m.startswith("rotor_model.")]:
            del sys.modules[name]
    return importlib.import_module("rotor_model.cosim")


def _dedupe_sys_path(entry) -> None:
    """pythonfmu 0.7.0 inserts the resources directory into sys.path at every fmi2Instantiate; keep one."""
    if entry and sys.path.count(entry) > 1:
        first = sys.path.index(entry)
        sys.path[:] = [p for i, p in enumerate(sys.path) if p != entry or i == first]


# pythonfmu 0.7.0 re-executes this file at every fmi2Instantiate (findClass in PySlaveInstance.cpp, with
# this module's __dict__ as globals and a fresh dict as locals) and leaks, per execution, the class it
# finds and a list for every class bound in the locals. So the class and every imported class are bound
# once per process, at the first import, and re-used: a re-execution binds only OnboardRotor. findClass
# also releases one reference to this module's __dict__ that it never took (Py_DECREF of the borrowed
# PyModule_GetDict result); the leaked classes' methods used to mask that, so every re-execution takes
# one reference on purpose (a list of the same dict, 8 bytes per instance). Without it the dict is freed
# after as many instantiations as it has references (~75) and the host crashes (seen in a soak test).
if "OnboardRotor" in globals():
    OnboardRotor = globals()["OnboardRotor"]
    _PYTHONFMU_DICT_REFS.append(globals())
else:
    from typing import Any, Dict
    from xml.etree.ElementTree import Element, SubElement

    from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
    from pythonfmu.enums import Fmi2Status

    _PYTHONFMU_DICT_REFS: list = []
    _CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
                  "parameter": Fmi2Causality.parameter}
    _VARIABILITY = {"continuous": Fmi2Variability.continuous, "fixed": Fmi2Variability.fixed,
                    "tunable": Fmi2Variability.tunable}

    class OnboardRotor(Fmi2Slave):
        """Flexible composite-shaft rotor on a moving base (FMI 2.0 co-simulation, pythonfmu)."""

        author = "onboard-rotor developers"
        description = ("Onboard composite hollow-shaft rotor (SHBT + Kelvin-Voigt + Timoshenko FE) on a "
                       "moving base; inputs: base motion, outputs: disk displacements relative to the base")
        version = "0.1.0"
        default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            _dedupe_sys_path(self.resources)
            cosim = self._cosim = _load_cosim()
            self._CosimError = cosim.CosimError
            self._input_names = tuple(cosim.INPUT_NAMES)
            self._output_names = tuple(cosim.OUTPUT_NAMES)
            self._rotor = cosim.CosimRotor()
            self._table = cosim.interface_table()
            # inputs and outputs as plain lists (never re-bound: the getters/setters close over them)
            self._u = [0.0] * len(self._input_names)
            self._y = [0.0] * len(self._output_names)
            self._real_setters: Dict[int, Any] = {}
            self._real_getters: Dict[int, Any] = {}
            self._t0 = 0.0
            self._faults: Dict[str, str] = {}   # variable name -> message of a rejected set
            self._init_fault: str | None = None  # message of a failed initialization
            self._n_warnings = 0
            for var in self._table:
                self._register(var)

        # ------------------------------------------------------------------ registration
        def _register(self, var) -> None:
            kwargs = dict(causality=_CAUSALITY[var.causality], variability=_VARIABILITY[var.variability],
                          description=var.description)
            if var.causality == "input":
                k = self._input_names.index(var.name)
                self._u[k] = float(var.start)
                u = self._u
                getter = lambda k=k: u[k]
                setter = lambda v, k=k: u.__setitem__(k, float(v))
            elif var.causality == "output":
                k = self._output_names.index(var.name)
                y = self._y
                getter = lambda k=k: y[k]
                setter = None
            elif var.causality == "parameter":
                name = var.name
                if var.type == "Boolean":
                    getter = lambda name=name: bool(self._rotor.get_parameter(name))
                else:
                    getter = lambda name=name: float(self._rotor.get_parameter(name))
                setter = lambda v, name=name: self._set_parameter(name, v)
            else:  # pragma: no cover - the interface table only has these three
                raise ValueError(f"variable {var.name!r}: unsupported causality {var.causality!r}")
            cls = Boolean if var.type == "Boolean" else Real
            if var.type == "Boolean" and var.variability == "continuous":
                kwargs["variability"] = Fmi2Variability.discrete
            sv = cls(var.name, getter=getter, setter=setter, **kwargs)
            self.register_variable(sv, nested=False)
            if cls is Real:
                self._real_getters[sv.value_reference] = getter
                if setter is not None:
                    self._real_setters[sv.value_reference] = setter

        def set_real(self, vrs, values):
            """pythonfmu's set_real without its per-variable isinstance checks (same errors)."""
            setters = self._real_setters
            for vr, value in zip(vrs, values):
                try:
                    setter = setters[vr]
                except KeyError:
                    raise TypeError(f"Variable with valueReference={vr} is not a settable Real") from None
                setter(value)

        def get_real(self, vrs):
            """pythonfmu's get_real without its per-variable isinstance checks (same errors)."""
            getters = self._real_getters
            try:
                return [float(getters[vr]()) for vr in vrs]
            except KeyError as exc:
                raise TypeError(f"Variable with valueReference={exc.args[0]} is not of type Real!") from None

        def _set_parameter(self, name: str, value) -> None:
            try:
                self._rotor.set_parameter(name, value)
            except Exception as exc:  # CosimError expected; anything else is a bug, logged the same way
                msg = f"set {name} = {value!r} rejected, previous value {self._safe_get(name)!r} kept: {exc}"
                if not isinstance(exc, self._CosimError):
                    msg += "\n" + traceback.format_exc()
                self._faults[name] = msg
                self.log(msg, Fmi2Status.error)
            else:
                self._faults.pop(name, None)

        def _safe_get(self, name: str):
            try:
                return self._rotor.get_parameter(name)
            except Exception:  # pragma: no cover
                return None

        # ------------------------------------------------------------------ model description
        def to_xml(self, model_options: Dict[str, str] = dict()) -> Element:
            """pythonfmu's XML plus min/max, ModelStructure/InitialUnknowns (fmpy validate_fmu is empty)."""
            root = super().to_xml(model_options)
            by_name = {v.name: v for v in self._table}
            model_variables = root.find("ModelVariables")
            initial_unknowns = []
            for index, sv in enumerate(model_variables.findall("ScalarVariable"), start=1):
                var = by_name[sv.get("name")]
                real = sv.find("Real")
                if real is not None:
                    if var.min is not None:
                        real.set("min", f"{var.min:.16g}")
                    if var.max is not None:
                        real.set("max", f"{var.max:.16g}")
                if sv.get("causality") == "output" and sv.get("initial") in (None, "calculated", "approx"):
                    initial_unknowns.append(index)
            structure = root.find("ModelStructure")
            if initial_unknowns:
                node = SubElement(structure, "InitialUnknowns")
                for index in initial_unknowns:
                    SubElement(node, "Unknown", attrib=dict(index=str(index)))
            return root

        # ------------------------------------------------------------------ FMI life cycle
        def setup_experiment(self, start_time: float, stop_time, tolerance):
            self._t0 = float(start_time)

        def exit_initialization_mode(self):
            try:
                self._rotor.initialize(self._t0, list(self._u))
                self._y[:] = np.asarray(self._rotor.outputs(), dtype=float).tolist()
                self._init_fault = None
            except Exception as exc:
                self._init_fault = f"initialization at t = {self._t0!r} s failed: {exc}"
                if not isinstance(exc, self._CosimError):
                    self._init_fault += "\n" + traceback.format_exc()
                self.log(self._init_fault, Fmi2Status.error)

        def do_step(self, current_time: float, step_size: float) -> bool:
            try:
                if self._init_fault is not None:
                    self.log(f"doStep(t = {current_time!r} s) refused: {self._init_fault}", Fmi2Status.error)
                    return False
                if self._faults:
                    self.log(f"doStep(t = {current_time!r} s) refused, rejected parameter value(s): "
                             + "; ".join(self._faults.values()), Fmi2Status.error)
                    return False
                warnings = self._rotor.do_step(current_time, step_size, list(self._u))
                y = np.asarray(self._rotor.outputs(), dtype=float).tolist()
                for w in warnings:
                    self._warn(w)
                if not all(map(math.isfinite, y)):
                    bad = ", ".join(f"{n} = {v!r}" for n, v in zip(self._output_names, y) if not math.isfinite(v))
                    self.log(f"doStep(t = {current_time!r} s, h = {step_size!r} s): non-finite output(s) "
                             f"{bad}; step discarded, outputs keep their last finite values", Fmi2Status.error)
                    return False
                self._y[:] = y
                return True
            except self._CosimError as exc:
                self.log(f"doStep(t = {current_time!r} s, h = {step_size!r} s) rejected: {exc}",
                         Fmi2Status.error)
                return False
            except Exception:
                self.log(f"doStep(t = {current_time!r} s, h = {step_size!r} s) failed:\n"
                         + traceback.format_exc(), Fmi2Status.error)
                return False

        def _warn(self, message: str) -> None:
            self._n_warnings += 1
            if self._n_warnings <= MAX_LOGGED_WARNINGS:
                self.log(f"model validity: {message}", Fmi2Status.warning)
                if self._n_warnings == MAX_LOGGED_WARNINGS:
                    self.log(f"{MAX_LOGGED_WARNINGS} validity warnings logged; further ones are counted and "
                             "reported at fmi2Terminate", Fmi2Status.warning)

        def terminate(self):
            if self._n_warnings > MAX_LOGGED_WARNINGS:
                self.log(f"{self._n_warnings} validity warnings in total "
                         f"({self._n_warnings - MAX_LOGGED_WARNINGS} not logged individually)",
                         Fmi2Status.warning)

        # ------------------------------------------------------------------ FMU state
        def _interface_signature(self):
            return tuple((v.name, v.causality, v.variability, v.type) for v in self._table)

        def _get_fmu_state(self) -> Dict[str, Any]:
            return {"format": STATE_FORMAT, "interface": self._interface_signature(),
                    "rotor": copy.deepcopy(self._rotor.get_state()), "u": list(self._u),
                    "y": list(self._y), "t0": self._t0, "faults": dict(self._faults),
                    "init_fault": self._init_fault, "n_warnings": self._n_warnings}

        def _set_fmu_state(self, state: Dict[str, Any]):
            try:
                if state.get("format") != STATE_FORMAT or state.get("interface") != self._interface_signature():
                    raise ValueError("FMU state was saved by a different FMU version (format or interface "
                                     "differ); not restored")
                self._rotor.set_state(copy.deepcopy(state["rotor"]))
                self._u[:] = state["u"]
                self._y[:] = state["y"]
                self._t0 = state["t0"]
                self._faults = dict(state["faults"])
                self._init_fault = state["init_fault"]
                self._n_warnings = state["n_warnings"]
            except Exception as exc:
                self._init_fault = f"fmi2SetFMUstate failed: {exc}\n{traceback.format_exc()}"
                self.log(self._init_fault, Fmi2Status.error)

        @staticmethod
        def _fmu_state_to_bytes(state: Dict[str, Any]) -> bytes:
            return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

        @staticmethod
        def _fmu_state_from_bytes(state: bytes) -> Dict[str, Any]:
            return pickle.loads(state)
