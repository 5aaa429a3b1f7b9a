"""Co-simulation adapter (pipeline: solvers -> results -> **FMU / scenarios**): the object the FMU slave drives,
checked against the interface table (:mod:`rotor_model.interface`). No FMI here and no physics in the slave: the
slave only forwards calls.

Semantics (documented in docs/fmu.md and the FMU's documentation/index.html):

* Inputs: the 18 base inputs of :data:`~rotor_model.base_motion.INPUT_NAMES` (physics.md 6.1), set at each
  communication point t. Inside a communication step [t, t+h] the inputs are extended by a Taylor hold that uses
  the derivatives the master provides: positions to third order, velocities to second, accelerations to first
  order with the jerk estimated from the last two communication points (zero on the first step). The right-hand
  side at t is always re-evaluated with the inputs actually received at t.
* Internal fixed substeps: n = ceil(h / dt_internal) substeps of h/n; discretisations are cached by step size
  with a relative tolerance of 1e-9 (fmpy's communication steps jitter in the last bits).
* The run starts from the static equilibrium at the start time under the inputs then (gravity, base loads).
* Outputs: disk-centre displacements relative to the base (the rig's sensors), bearing forces on the base, absolute
  disk-centre positions in the inertial frame.
"""
from __future__ import annotations

import math

import numpy as np

from .assembly import build_model
from .base_motion import INPUT_NAMES
from .errors import CosimError, RigError, check_real
from .interface import interface_table, output_names
from .rig import Rig, load_rig
from .solvers.stepper import Stepper

#: validity limits of the linear model, checked after every step (warnings, not errors)
TILT_LIMIT = 0.05  # rad: physics.md 8.3, tilts of 0.02 rad already cost ~0.2 % through the rotor's own kinematics


_DEFAULT = {}
#: (rig content, parameters) -> (model, Stepper template, stability warnings). Every instance steps its own
#: :meth:`Stepper.clone` of the template: the shared matrices are read-only, the state and buffers are per instance.
_STEPPERS = {}


def _load(rig):
    if rig is None:
        if "rig" not in _DEFAULT:
            _DEFAULT["rig"] = load_rig(None)
        return _DEFAULT["rig"]
    return rig if isinstance(rig, Rig) else load_rig(rig)


#: build options of an FMU, beside its rig file in resources/ (written by ``build_fmu.py --variable-speed``)
OPTIONS_FILE = "fmu_options.toml"


def build_options(rig) -> dict:
    """The FMU build options beside a rig file path (:data:`OPTIONS_FILE`; absent: none)."""
    from pathlib import Path
    if not isinstance(rig, (str, Path)):
        return {}
    path = Path(rig).with_name(OPTIONS_FILE)
    if not path.is_file():
        return {}
    import tomllib
    opts = tomllib.loads(path.read_text(encoding="utf-8"))
    if set(opts) - {"variable_speed"} or not isinstance(opts.get("variable_speed", False), bool):
        raise CosimError(f"{path.name}: expected only 'variable_speed = true|false', got {opts!r}")
    return opts


class CosimRotor:
    """The rotor as a co-simulation slave (library side). See the module docstring for the semantics.

    ``variable_speed``: the spin speed and acceleration are inputs 19-20 (docs/variable_speed.md); default: the
    FMU build option beside a rig file path, else False (fixed speed)."""

    def __init__(self, rig: Rig | str | None = None, *, variable_speed: bool | None = None):
        self.variable_speed = bool(build_options(rig).get("variable_speed", False) if variable_speed is None
                                   else variable_speed)
        self.rig0 = _load(rig)
        from .rig import rig_to_dict
        self._rig_key = repr(rig_to_dict(self.rig0))     # content, not identity, keys the model cache
        if self.variable_speed and self.rig0.effects:
            raise CosimError(f"variable_speed: expected a rig without model extensions (their loads assume a "
                             f"constant speed), got {[e.key for e in self.rig0.effects]}")
        self.n_inputs = 20 if self.variable_speed else 18
        self._acc = list(range(2, 18, 3)) + ([19] if self.variable_speed else [])   # accelerations in the inputs
        self.table = interface_table(self.rig0, variable_speed=self.variable_speed)
        self.vars = {v.name: v for v in self.table}
        self.output_names = tuple(v.name for v in self.table if v.causality == "output")
        self.params = {v.name: v.start for v in self.table if v.causality == "parameter"}
        self.stepper = None
        self._t = 0.0
        self._pending = []
        self._flags = set()

    # ---- parameters ----------------------------------------------------------------------------------------
    def set_parameter(self, name: str, value) -> None:
        v = self.vars.get(name)
        if v is None or v.causality != "parameter":
            raise CosimError(f"parameter name: expected one of "
                             f"{sorted(k for k, x in self.vars.items() if x.causality == 'parameter')}, got {name!r}")
        if v.type == "Boolean":
            value = bool(value)
        else:
            value = check_real(f"parameter {name}", value, -math.inf if v.min is None else v.min,
                               math.inf if v.max is None else v.max, v.unit, error=CosimError)
        if self.stepper is not None:
            if v.variability != "tunable":
                raise CosimError(f"parameter {name}: expected before initialization (variability 'fixed'), got "
                                 f"{value!r} after it (current value {self.params[name]!r})")
            self.params[name] = value
            self._rebuild_loads()
            return
        self.params[name] = value

    def get_parameter(self, name: str):
        if name not in self.params:
            raise CosimError(f"parameter {name!r}: unknown")
        return self.params[name]

    def _rig(self) -> Rig:
        rp = {k: v for k, v in self.params.items() if k in set(self.rig0.parameter_names())}
        try:
            rig = self.rig0.with_params(rp)
        except RigError as exc:
            raise CosimError(str(exc)) from None
        from dataclasses import replace
        return replace(rig, gravity_enabled=bool(self.params["gravity_on"]))

    def _rebuild_loads(self):
        """A tunable unbalance changed: the stepper swaps its load basis (same discretisation)."""
        ub = build_model(self._rig(), with_split=False).unbalances
        self.stepper.set_unbalance([u.md for u in ub], [u.phase for u in ub])

    # ---- run ---------------------------------------------------------------------------------------------
    def _inputs(self, u):
        if type(u) is list and len(u) == self.n_inputs:
            try:                                  # the hot path (the FMU's list of floats): NaN/inf propagate
                if math.isfinite(sum(u)):         # into the sum (an overflow to inf takes the full check below)
                    return np.array(u, dtype=float)
            except TypeError:
                pass
        a = np.asarray(u, dtype=float).reshape(-1)
        names = [v.name for v in self.table if v.causality == "input"] if self.variable_speed else INPUT_NAMES
        if a.size != self.n_inputs:
            raise CosimError(f"inputs: expected {self.n_inputs} values ({', '.join(names)}), got {a.size}")
        if not np.isfinite(a).all():
            i = int(np.nonzero(~np.isfinite(a))[0][0])
            raise CosimError(f"input {names[i]}: expected a finite value, got {float(a[i])!r}")
        return a

    def initialize(self, t0: float, inputs) -> list:
        """Build the model, start from static equilibrium at t0; returns warnings (e.g. unstable speed)."""
        if not math.isfinite(t0):
            raise CosimError(f"start time: expected a finite value [s], got {t0!r}")
        u = self._inputs(inputs)
        rig = self._rig()
        key = (self._rig_key, tuple(sorted(self.params.items())), self.variable_speed)
        if key not in _STEPPERS:
            model = build_model(rig)
            for a in vars(model).values():          # shared by every instance: read-only
                if isinstance(a, np.ndarray):
                    a.setflags(write=False)
            red = self.params["reduction_f_max"]
            template = Stepper(model, self.params["rotor_speed"], dt=self.params["dt_internal"],
                               reduction=red if red > 0 else None, variable_speed=self.variable_speed)
            template.discretization(self.params["dt_internal"])
            if len(_STEPPERS) >= 8:
                _STEPPERS.pop(next(iter(_STEPPERS)))
            _STEPPERS[key] = (model, template, tuple(self._stability_of(template)))
        self.model, template, stab = _STEPPERS[key]
        self.stepper = template.clone()
        self.stepper.initialize(t0, u)
        self._t = float(t0)
        self._flags = set()
        self._setup_outputs(rig)
        self._pending = list(stab)
        return list(self._pending)

    @staticmethod
    def _stability_of(st):
        lam = st.eigenvalues()
        i = int(np.argmax(lam.real))
        if lam[i].real > 0:
            return [f"rotor_speed = {st.speed:g} rad/s is in the unstable regime (above the internal-damping "
                    f"stability threshold): mode at {abs(lam[i].imag) / 2 / math.pi:.2f} Hz grows at "
                    f"{lam[i].real:.3g} 1/s; the response will diverge"]
        return []

    def _setup_outputs(self, rig):
        """The outputs as rows on the state x = [z; z'] (probes, bearing forces, disk centres) and the validity
        rows, handed to the stepper (which evaluates them after every step)."""
        st, m = self.stepper, self.model
        rows_z, rows_zd = [], []
        r = st.r
        zero = np.zeros((1, r))
        for _, i in m.sensors:                                    # probe displacements
            rows_z.append(st.output_matrix([i])); rows_zd.append(zero)
        for b in m.bearings:                                      # force on the base
            if b.support is None:
                Cb = st.output_matrix([m.dof(b.node, "u"), m.dof(b.node, "w")])
                Kf, Df = b.K @ Cb, b.D @ Cb
            else:                                                 # through the flexible housing
                Ca = st.output_matrix(list(b.support))
                Kf, Df = b.Ks @ Ca, b.Ds @ Ca
            rows_z.append(Kf); rows_zd.append(Df)
        n_lin = sum(a.shape[0] for a in rows_z)
        disk_y = []
        for d in rig.disks:                                       # disk centre relative displacement (u, w)
            rows_z.append(st.output_matrix([m.dof(d.node, "u"), m.dof(d.node, "w")])); rows_zd.append(np.zeros((2, r)))
            disk_y.append(rig.node_positions[d.node - 1] - rig.base_origin_y)
        O = np.hstack([np.vstack(rows_z), np.vstack(rows_zd)])
        self._lim_disp = rig.shaft.outer_diameter
        n = m.n_nodes
        self._valid_rows = st.output_matrix([m.dof(k, d) for d in ("u", "w", "theta", "psi") for k in range(1, n + 1)])
        self._n_trans = 2 * n
        # rows scaled by their limits: one product and one max per step decide whether to look closer
        scale = np.concatenate([np.full(2 * n, 1.0 / self._lim_disp), np.full(2 * n, 1.0 / TILT_LIMIT)])
        self._valid_scaled = self._valid_scaled_all = scale[:, None] * self._valid_rows
        self._valid_rows_all = self._valid_rows
        st.set_outputs(O, n_lin, disk_y, self._valid_scaled_all)

    @property
    def time(self) -> float:
        return self._t

    def do_step(self, t: float, h: float, inputs) -> list:
        """Advance from t to t + h [s] with the inputs received at t; returns validity warnings."""
        if self.stepper is None:
            raise CosimError("do_step: the slave is not initialised (call initialize first)")
        if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
            raise CosimError(f"communication step size: expected a finite value > 0 s, got {h!r}")
        if not math.isfinite(t) or abs(t - self._t) > 1e-9 * max(1.0, abs(t)) + 1e-3 * h:
            raise CosimError(f"current communication point: expected t = {self._t!r} s (the end of the last step), "
                             f"got {t!r}")
        u = self._inputs(inputs)
        dt = self.params["dt_internal"]
        n = 1 if h <= dt * (1 + 1e-9) else math.ceil(h / dt * (1 - 1e-9))
        # the stepper's counter restarts at the master's time (no drift against the master)
        self.stepper.advance(u, float(h), n, t=float(t))
        self._t = float(t) + float(h)
        warnings, self._pending = self._pending, []
        ss, vmax = self.stepper.measures()
        if not math.isfinite(ss):        # NaN/inf anywhere propagates into the sum of squares
            raise CosimError(f"state became non-finite at t = {self._t:g} s: the model left its validity "
                             f"(unstable or diverging); outputs are not usable")
        if vmax > 1.0 and self._valid_scaled is not None:
            warnings += self._validity(self.stepper.state.x[:self.stepper.r])
        return warnings

    def _validity(self, z):
        """Linear-range checks on every node (each reported once per run)."""
        out = []
        v = np.abs(self._valid_rows @ z)
        dmax = float(v[:self._n_trans].max()) if self._n_trans else 0.0
        tmax = float(v[self._n_trans:].max()) if v.size > self._n_trans else 0.0
        if dmax > self._lim_disp and "disp" not in self._flags:
            self._flags.add("disp")
            out.append(f"t = {self._t:g} s: relative displacement {dmax:.4g} m exceeds the linear-range limit "
                       f"{self._lim_disp:g} m (shaft outer diameter); results are outside the linear model's "
                       f"validity (reported once per run)")
        if tmax > TILT_LIMIT and "tilt" not in self._flags:
            self._flags.add("tilt")
            out.append(f"t = {self._t:g} s: section tilt {tmax:.4g} rad exceeds the linear-range limit "
                       f"{TILT_LIMIT:g} rad (reported once per run)")
        if out:
            self._narrow_validity()
        return out

    def _narrow_validity(self):
        """Keep checking only the limits not reported yet (from ``self._flags``)."""
        n = 2 * self.model.n_nodes
        self._valid_rows, self._valid_scaled, self._n_trans = self._valid_rows_all, self._valid_scaled_all, n
        if self._flags >= {"disp", "tilt"}:
            self._valid_scaled = None
        elif "disp" in self._flags:
            self._valid_scaled, self._valid_rows, self._n_trans = (self._valid_scaled_all[n:],
                                                                    self._valid_rows_all[n:], 0)
        elif "tilt" in self._flags:
            self._valid_scaled, self._valid_rows = self._valid_scaled_all[:n], self._valid_rows_all[:n]

    def outputs(self) -> np.ndarray:
        """Output vector in the order of the interface table's outputs."""
        if self.stepper is None:
            return np.array([v.start for v in self.table if v.causality == "output"], dtype=float)
        return self.stepper.outputs()

    # ---- state -----------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        st = self.stepper
        return {"params": dict(self.params), "t": self._t, "flags": set(self._flags), "pending": list(self._pending),
                "stepper": None if st is None else st.get_state()}

    def set_state(self, state: dict) -> None:
        rebuild = state["params"] != self.params or (self.stepper is None) != (state["stepper"] is None)
        self.params = dict(state["params"])
        if state["stepper"] is None:
            self.stepper = None
        elif rebuild or self.stepper is None:
            s = state["stepper"]
            self.initialize(s.t0 + s.k * s.h, s.u)
        if state["stepper"] is not None:
            self.stepper.set_state(state["stepper"])
        self._t = state["t"]
        self._flags = set(state["flags"])
        self._pending = list(state["pending"])
        if self.stepper is not None:
            self._narrow_validity()


def __getattr__(name):
    # OUTPUT_NAMES is computed on first use, not at import (nothing happens at import time)
    if name == "OUTPUT_NAMES":
        return output_names()
    raise AttributeError(name)
