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

import copy
import math
import pickle

import numpy as np

from .assembly import build_model
from .base_motion import INPUT_NAMES, attitude_matrix
from .errors import CosimError, RigError, check_real
from .interface import interface_table, output_names
from .rig import Rig, load_rig
from .solvers.stepper import Stepper

#: validity limits of the linear model, checked after every step (warnings, not errors)
TILT_LIMIT = 0.05  # rad: physics.md 8.3, tilts of 0.02 rad already cost ~0.2 % through the rotor's own kinematics


_DEFAULT = {}
_STEPPERS = {}      # (rig identity, parameters) -> (model, Stepper template): instantiate/reset reuse the build


def _load(rig):
    if rig is None:
        if "rig" not in _DEFAULT:
            _DEFAULT["rig"] = load_rig(None)
        return _DEFAULT["rig"]
    return rig if isinstance(rig, Rig) else load_rig(rig)


class CosimRotor:
    """The rotor as a co-simulation slave (library side). See the module docstring for the semantics."""

    def __init__(self, rig: Rig | str | None = None):
        self.rig0 = _load(rig)
        from .rig import rig_to_dict
        self._rig_key = repr(rig_to_dict(self.rig0))     # content, not identity, keys the model cache
        self.table = interface_table(self.rig0)
        self.vars = {v.name: v for v in self.table}
        self.output_names = tuple(v.name for v in self.table if v.causality == "output")
        self.params = {v.name: v.start for v in self.table if v.causality == "parameter"}
        self.stepper = None
        self._t = 0.0
        self._pending = []
        self._flags = set()
        self._prev = None  # (t, accelerations) at the previous communication point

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
        """Tunable unbalance changed: rebuild the unbalance load basis only (same discretisation)."""
        model = build_model(self._rig())
        st = self.stepper
        from .base_motion import FastOnboard, OnboardOperator
        op = OnboardOperator(model, st.T)
        st.op, st.fast = op, FastOnboard(op, unbalance=st.unbalance)
        st._KAflat = st.fast.KA.reshape(10, st.r * 2 * st.r)
        st._stacked = {}      # its own cache: the shared one holds the old load basis

    # ---- run ---------------------------------------------------------------------------------------------
    @staticmethod
    def _inputs(u):
        a = np.asarray(u, dtype=float).reshape(-1)
        if a.size != 18:
            raise CosimError(f"inputs: expected 18 values ({', '.join(INPUT_NAMES)}), got {a.size}")
        if not np.isfinite(a).all():
            i = int(np.nonzero(~np.isfinite(a))[0][0])
            raise CosimError(f"input {INPUT_NAMES[i]}: expected a finite value, got {float(a[i])!r}")
        return a

    def initialize(self, t0: float, inputs) -> list:
        """Build the model, start from static equilibrium at t0; returns warnings (e.g. unstable speed)."""
        if not math.isfinite(t0):
            raise CosimError(f"start time: expected a finite value [s], got {t0!r}")
        u = self._inputs(inputs)
        rig = self._rig()
        key = (self._rig_key, tuple(sorted(self.params.items())))
        if key not in _STEPPERS:
            model = build_model(rig)
            red = self.params["reduction_f_max"]
            template = Stepper(model, self.params["rotor_speed"], dt=self.params["dt_internal"],
                               reduction=red if red > 0 else None)
            template.discretization(self.params["dt_internal"])
            if len(_STEPPERS) >= 8:
                _STEPPERS.pop(next(iter(_STEPPERS)))
            _STEPPERS[key] = (model, template, self._stability_of(template))
        self.model, template, stab = _STEPPERS[key]
        self.stepper = copy.copy(template)     # shares the (read-only) matrices and caches, owns its state
        self.stepper.state = None
        self.stepper.initialize(t0, u)
        # compiled step (rotor_model.kernel) when nothing Python-only (effects) is in the right-hand side
        st = self.stepper
        self._kernel = None
        if not st._eff_force and not st._eff_state:
            from .kernel import advance_function
            self._kernel = advance_function()
            work = np.zeros(6 * st.r + 2 * st.r * st.r)   # f1, g1 (r), base, xt (2r), B (r x 2r)
            self._kbuf = (np.empty(2 * st.r), np.empty(st.r), np.empty(18), np.empty(6), np.empty(18))
            self._kp = tuple(b.ctypes.data for b in self._kbuf) + (work.ctypes.data,)
            self._kwork, self._kaddr, self._kgrav = work, None, int(bool(st._grav))
        self._ky_valid = None
        self._t = float(t0)
        self._prev = None
        self._flags = set()
        self._setup_outputs(rig)
        if self._kernel is not None:   # output rows for the compiled step
            self._kO = np.ascontiguousarray(self._O)
            self._kdy = np.ascontiguousarray(self._disk_y, dtype=float)
            self._ky = np.empty(self._n_lin + 3 * self._disk_y.size)
            self._kO_addr, self._kdy_addr, self._ky_addr = (self._kO.ctypes.data, self._kdy.ctypes.data,
                                                            self._ky.ctypes.data)
            self._kprev = np.zeros(8)       # [t_prev, has_prev, accelerations at t_prev]
            self._kcheck = np.zeros(2)      # [sum of squares of the state, max scaled linear-range measure]
            self._kV = np.ascontiguousarray(self._valid_scaled_all)
            self._kprev_addr, self._kcheck_addr, self._kV_addr = (self._kprev.ctypes.data, self._kcheck.ctypes.data,
                                                                  self._kV.ctypes.data)
        self._pending = list(stab)
        return list(self._pending)

    @staticmethod
    def _stability_of(st):
        r = st.r
        A = np.zeros((2 * r, 2 * r))
        A[:r, r:] = np.eye(r)
        A[r:, :r] = -st._Minv @ st.Kr
        A[r:, r:] = -st._Minv @ st.Cr
        lam = np.linalg.eigvals(A)
        i = int(np.argmax(lam.real))
        if lam[i].real > 0:
            return [f"rotor_speed = {st.speed:g} rad/s is in the unstable regime (above the internal-damping "
                    f"stability threshold): mode at {abs(lam[i].imag) / 2 / math.pi:.2f} Hz grows at "
                    f"{lam[i].real:.3g} 1/s; the response will diverge"]
        return []

    def _setup_outputs(self, rig):
        """Stack every linear output into Oz z + Ozd z' (one product each per call)."""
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
        self._n_lin = sum(a.shape[0] for a in rows_z)
        self._disk_rows = []
        for d in rig.disks:                                       # disk centre relative displacement (u, w)
            k = sum(a.shape[0] for a in rows_z)
            rows_z.append(st.output_matrix([m.dof(d.node, "u"), m.dof(d.node, "w")])); rows_zd.append(np.zeros((2, r)))
            self._disk_rows.append((k, rig.node_positions[d.node - 1] - rig.base_origin_y))
        self._O = np.hstack([np.vstack(rows_z), np.vstack(rows_zd)])      # acts on the state x = [z; z']
        self._disk_idx = np.array([[k, k + 1] for k, _ in self._disk_rows], dtype=int).reshape(-1, 2)
        self._disk_y = np.array([yd for _, yd in self._disk_rows])
        self._lim_disp = rig.shaft.outer_diameter
        n = m.n_nodes
        self._valid_rows = st.output_matrix([m.dof(k, d) for d in ("u", "w", "theta", "psi") for k in range(1, n + 1)])
        self._n_trans = 2 * n
        # rows scaled by their limits: one product and one max per step decide whether to look closer
        scale = np.concatenate([np.full(2 * n, 1.0 / self._lim_disp), np.full(2 * n, 1.0 / TILT_LIMIT)])
        self._valid_scaled = self._valid_scaled_all = scale[:, None] * self._valid_rows
        self._valid_rows_all = self._valid_rows
        self._hold_cache = {}

    @property
    def time(self) -> float:
        return self._t

    def _hold(self, u, tau, jerk):
        """Inputs at tau after the communication point (Taylor hold; module docstring): H(tau) @ [u, jerk]."""
        H = self._hold_cache.get(tau)
        if H is None:
            H = np.zeros((18, 24))
            for a in range(6):
                p, d, acc = 3 * a, 3 * a + 1, 3 * a + 2
                H[p, p], H[p, d], H[p, acc], H[p, 18 + a] = 1.0, tau, tau * tau / 2, tau ** 3 / 6
                H[d, d], H[d, acc], H[d, 18 + a] = 1.0, tau, tau * tau / 2
                H[acc, acc], H[acc, 18 + a] = 1.0, tau
            if len(self._hold_cache) > 64:
                self._hold_cache.clear()
            self._hold_cache[tau] = H
        return H @ np.concatenate([u, jerk])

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
        st = self.stepper
        s = st.state
        if self._kernel is not None:
            dt = self.params["dt_internal"]
            n = 1 if h <= dt * (1 + 1e-9) else math.ceil(h / dt * (1 - 1e-9))
            return self._advance_compiled(st, s, float(t), h / n, n, u, float(h))
        # re-evaluate the right-hand side at t with the inputs actually received (unless the hold predicted them)
        moving = u.any()
        reeval = moving or bool(s.u.any())
        if reeval:
            s.g = st.rhs(t, u, s.x)
            s.u = u
        prev = self._prev
        if moving and prev is not None and t - prev[0] > 0:
            jerk = (u[2::3] - prev[1]) / (t - prev[0])
            if not jerk.any():
                jerk = None
        else:
            jerk = None
        dt = self.params["dt_internal"]
        n = 1 if h <= dt * (1 + 1e-9) else math.ceil(h / dt * (1 - 1e-9))
        hs = h / n
        # restart the stepper's counter at the master's time (no drift against the master)
        s.t0, s.k = float(t), 0
        static = not moving or (jerk is None and not u[1::3].any() and not u[2::3].any())
        zj = np.zeros(6) if jerk is None else jerk
        for j in range(1, n + 1):
            st.step(u if static else self._hold(u, j * hs, zj), hs)
        self._prev = (float(t), u[2::3].copy())
        return self._after_step(t, h)

    def _advance_compiled(self, st, s, t, hs, n, u, h):
        """One communication step in the compiled kernel (same algorithm as the numpy path: jerk estimate, Taylor
        hold, re-evaluation at t, substeps, outputs, validity measures).

        The state lives in persistent buffers whose addresses are taken once (ctypes marshalling of array
        objects would cost more than the step itself)."""
        ka = self._kaddr     # (h, id(load basis), addresses): fmpy's steps jitter in the last bits -> tolerance
        if ka is None or ka[1] != id(st.fast) or abs(ka[0] - hs) > 1e-9 * hs:
            d = st.discretization(hs)
            mats = tuple(np.ascontiguousarray(a, dtype=float) for a in (d.Phi, d.G1mG2, d.G2, st.fast.F, st.fast.KA))
            self._kmats = mats
            self._kaddr = ka = (d.h, id(st.fast), tuple(a.ctypes.data for a in mats))
        kx, kg, ku, kj, kul = self._kbuf
        if s.x is not kx:
            kx[:] = s.x
            s.x = kx
        if s.g is not kg:
            kg[:] = s.g
            s.g = kg
        reeval = 1   # re-evaluate the load at t with the inputs received (at rest it recomputes the same values)
        ku[:] = u
        a, p = ka[2], self._kp
        self._kernel(st.r, n, t, hs, st.speed, st._g, self._kgrav, st.corrections, p[2], p[3], reeval,
                     a[0], a[1], a[2], a[3], a[4], p[0], p[1], p[4], p[5], self._n_lin, self._disk_y.size,
                     self._kO_addr, self._kdy_addr, self._ky_addr, self._kprev_addr, self._kV.shape[0],
                     self._kV_addr, self._kcheck_addr)
        s.u, s.t0, s.h, s.k = kul, t, hs, n
        self._ky_valid = kx
        self._t = t + h
        warnings, self._pending = self._pending, []
        if not math.isfinite(self._kcheck[0]):
            raise CosimError(f"state became non-finite at t = {self._t:g} s: the model left its validity "
                             f"(unstable or diverging); outputs are not usable")
        if self._kcheck[1] > 1.0 and self._valid_scaled is not None:
            warnings += self._validity(kx[:st.r])
        return warnings

    def _after_step(self, t, h):
        st = self.stepper
        s = st.state
        self._t = float(t) + float(h)
        warnings, self._pending = self._pending, []
        x = s.x
        if not math.isfinite(x @ x):        # NaN/inf anywhere propagates into the dot product
            raise CosimError(f"state became non-finite at t = {self._t:g} s: the model left its validity "
                             f"(unstable or diverging); outputs are not usable")
        if self._valid_scaled is not None and np.abs(self._valid_scaled @ x[:st.r]).max() > 1.0:
            warnings += self._validity(x[:st.r])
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
        st = self.stepper
        if st is None:
            return np.array([v.start for v in self.table if v.causality == "output"], dtype=float)
        if self._kernel is not None and self._ky_valid is st.state.x:
            return self._ky.copy()          # computed by the compiled step for this very state
        lin = self._O @ st.state.x
        u = st.state.u
        P = np.empty((self._disk_y.size, 3))
        P[:, 0] = lin[self._disk_idx[:, 0]]
        P[:, 1] = self._disk_y
        P[:, 2] = lin[self._disk_idx[:, 1]]
        if u[9] != 0.0 or u[12] != 0.0 or u[15] != 0.0:
            P = P @ attitude_matrix(u[9], u[12], u[15]).T
        P += u[[0, 3, 6]]
        return np.concatenate([lin[:self._n_lin], P.ravel()])

    # ---- state -----------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        st = self.stepper
        prev = self._prev
        if self.stepper is not None and self._kernel is not None:   # the compiled step keeps it in its buffer
            prev = (float(self._kprev[0]), self._kprev[2:].copy()) if self._kprev[1] else None
        return {"params": dict(self.params), "t": self._t, "prev": None if prev is None else
                (prev[0], prev[1].copy()), "flags": set(self._flags), "pending": list(self._pending),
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
        self._prev = None if state["prev"] is None else (state["prev"][0], state["prev"][1].copy())
        if self.stepper is not None and self._kernel is not None:
            self._kprev[:] = 0.0
            if self._prev is not None:
                self._kprev[0], self._kprev[1], self._kprev[2:] = self._prev[0], 1.0, self._prev[1]
            self._ky_valid = None
        self._flags = set(state["flags"])
        self._pending = list(state["pending"])
        if self.stepper is not None:
            self._narrow_validity()

    @staticmethod
    def state_to_bytes(state: dict) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def state_from_bytes(data: bytes) -> dict:
        return pickle.loads(data)


def __getattr__(name):
    # OUTPUT_NAMES is computed on first use, not at import (nothing happens at import time)
    if name == "OUTPUT_NAMES":
        return output_names()
    raise AttributeError(name)
