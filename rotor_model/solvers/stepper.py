"""Fixed-step time integration (physics.md 7.3): the stepper the FMU and :func:`simulate` share.

Equation in physical (or reduced, q = T z) coordinates::

    M q'' + C0 q' + K0 q = f(t) - D*(t) q' - K*(t) q,      f = W(t) + F*(t) + F_u(t)

* The time-invariant part is discretised exactly with a first-order hold on the right-hand side
  (augmented matrix exponential, computed once per step size):
  ``x_{k+1} = Phi x_k + (Gamma1 - Gamma2) g_k + Gamma2 g_{k+1}``, x = [q; q'].
* The time-varying onboard terms -D* q' - K* q are moved into g and handled by a predictor-corrector
  (``corrections`` passes, default 1: a second pass changed the 1 ms error by <0.2 % in a roll+yaw check); they are small perturbations (physics.md 6.3 remarks). When the base does
  not rotate they vanish and the step is exact for piecewise-linear forcing.
* Time is ``t0 + k h`` from an integer counter (no drift); the state (x, k, t0, h, last forcing) can be saved and
  restored exactly.
* Optional modal reduction (:func:`reduction_basis`): undamped modes of (K_s + K_b, M) below ``f_max`` plus
  static-correction vectors for every load pattern the model has (gravity, base loads, unbalances, bearing
  forces), orthonormalised by Rayleigh-Ritz. It also removes most of the stiff bearing poles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..base_motion import FastOnboard, OnboardOperator, fast_coefficients, kinematics
from ..errors import AnalysisError


def reduction_basis(model, f_max_hz: float = 1000.0) -> np.ndarray:
    """Ritz basis T (n_dof x r): modes of (K_s + K_b, M) below ``f_max_hz`` plus static corrections for the base
    loads, unbalances, bearings, sensors and the effects' own load patterns (effect_ops.effect_basis_loads)."""
    Ksym = model.Ks + model.Kb
    w2, V = sla.eigh(Ksym, model.M)
    keep = w2 < (2 * np.pi * f_max_hz) ** 2
    modes = V[:, keep]
    op = OnboardOperator(model)
    loads = [op.f_terms[i] for i in range(op.f_terms.shape[0])]
    loads += [op.unb_sel[:, j] for j in range(op.unb_sel.shape[1])]
    for b in model.bearings:
        for d in ("u", "w"):
            e = np.zeros(model.n_dof)
            e[model.dof(b.node, d)] = 1.0
            loads.append(e)
    for name, i in model.sensors:
        e = np.zeros(model.n_dof)
        e[i] = 1.0
        loads.append(e)
    from ..effect_ops import effect_basis_loads
    loads += effect_basis_loads(model)      # what the effects need (e.g. a crack's local stiffness change)
    S = np.linalg.solve(Ksym, np.array(loads).T)
    S = S - modes @ (modes.T @ (model.M @ S))
    # drop dependent static vectors (relative to their own size), then Rayleigh-Ritz on the whole span
    Q, Rr, piv = sla.qr(S, mode="economic", pivoting=True)
    rank = int(np.sum(np.abs(np.diag(Rr)) > 1e-8 * abs(Rr[0, 0]))) if S.size else 0
    span = np.hstack([modes, Q[:, :rank]])
    Mr = span.T @ model.M @ span
    Kr = span.T @ Ksym @ span
    _, W = sla.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    return span @ W


@dataclass(frozen=True, eq=False)
class Discretization:
    h: float
    Phi: np.ndarray
    G1mG2: np.ndarray
    G2: np.ndarray


@dataclass
class StepperState:
    """Everything needed to continue a run bit-identically (picklable)."""

    x: np.ndarray
    k: int
    t0: float
    h: float
    g: np.ndarray          #: right-hand side at the current time (generalised forces)
    u: np.ndarray          #: base inputs at the current time


class Stepper:
    """Fixed-step integrator of the onboard rotor at constant spin ``speed`` [rad/s].

    Parameters
    ----------
    model : :class:`~rotor_model.assembly.Model`
    speed : spin relative to the base [rad/s], held by the drive
    dt : internal step [s]
    reduction : None (full order) or f_max [Hz] of the modal basis
    corrections : predictor-corrector passes for the onboard terms
    unbalance : include unbalance forces
    """

    def __init__(self, model, speed: float, *, dt: float = 1e-3, reduction: float | None = None,
                 corrections: int = 1, unbalance: bool = True, use_kernel: bool = True):
        if not (math.isfinite(speed) and speed >= 0):
            raise AnalysisError(f"speed: expected a finite value >= 0 rad/s, got {speed!r}")
        self._check_dt(dt)
        self.model = model
        self.speed = float(speed)
        self.unbalance = bool(unbalance)
        self.corrections = int(corrections)
        self.T = None if reduction is None else reduction_basis(model, reduction)
        T = self.T
        P = (lambda X: X) if T is None else (lambda X: T.T @ X @ T)
        self.Mr = P(model.M)
        self.Kr = P(model.K0(self.speed))
        self.Cr = P(model.C0(self.speed))
        self.r = self.Mr.shape[0]
        self.op = OnboardOperator(model, T)
        self.fast = FastOnboard(self.op, unbalance=self.unbalance)
        self._KAflat = self.fast.KA.reshape(10, self.r * 2 * self.r)   # B(t) = (ck @ KAflat).reshape(r, 2r)
        self._g, self._grav = model.g, model.gravity_enabled
        # effects (rotor_model.effects): forcing terms join the load, state terms the corrector loop
        self._eff_force, self._eff_state = [], []
        for op in model.extra.get("effects", ()):
            kind, fn = op.prepare(T, self.speed)
            (self._eff_force if kind == "forcing" else self._eff_state).append(fn)
        if self._eff_state:
            self.corrections = max(self.corrections, 2)
        self._Minv = np.linalg.inv(self.Mr)
        self._disc = {}
        self._stacked = {}     # step -> [Phi, G1 - G2, G2 F^T] (depends on the load basis F: reset when F changes)
        self._out_rows = None
        self.state = None
        self.h = float(dt)
        # compiled step (rotor_model.kernel) unless disabled with use_kernel=False or unavailable
        from ..kernel import advance_function
        self._use_kernel = bool(use_kernel) and advance_function() is not None

    # ---- discretisation ---------------------------------------------------------------------------------
    @staticmethod
    def _check_dt(dt):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 1.0):
            raise AnalysisError(f"dt: expected a step in (0, 1] s, got {dt!r}")

    def discretization(self, h: float) -> Discretization:
        """Exact FOH discretisation for step ``h`` [s], cached with a relative tolerance of 1e-9."""
        for key, d in self._disc.items():
            if abs(key - h) <= 1e-9 * h:
                return d
        r = self.r
        A = np.zeros((2 * r, 2 * r))
        A[:r, r:] = np.eye(r)
        A[r:, :r] = -self._Minv @ self.Kr
        A[r:, r:] = -self._Minv @ self.Cr
        B = np.zeros((2 * r, r))
        B[r:] = self._Minv
        n = 2 * r
        E = np.zeros((n + 2 * r, n + 2 * r))
        E[:n, :n] = A * h
        E[:n, n:n + r] = B * h
        E[n:n + r, n + r:] = np.eye(r)
        X = sla.expm(E)
        Phi, G1, G2 = X[:n, :n], X[:n, n:n + r], X[:n, n + r:]
        d = Discretization(h, Phi, G1 - G2, G2)
        if len(self._disc) > 16:
            self._disc.pop(next(iter(self._disc)))
        self._disc[h] = d
        return d

    # ---- forcing ---------------------------------------------------------------------------------------------
    def _kin(self, u):
        return kinematics(u, self.model.g, self.model.gravity_enabled)

    def rhs(self, t: float, u, x) -> np.ndarray:
        """Generalised right-hand side g = f(t) - D* q' - K* q at time t, inputs u (18), state x."""
        cf, ck = fast_coefficients(tuple(map(float, u)), t, self.speed, self._g, self._grav)
        g = np.asarray(cf) @ self.fast.F
        for fn in self._eff_force:
            g = g + fn(t)
        if ck is not None:
            g = g - (np.asarray(ck) @ self._KAflat).reshape(self.r, 2 * self.r) @ x
        for fn in self._eff_state:
            g = g + fn(t, x[:self.r], x[self.r:])
        return g

    def equilibrium(self, t: float, u) -> np.ndarray:
        """Static equilibrium state at time t under the base inputs u (no unbalance, zero velocity)."""
        kin = self._kin(u)
        f = self.op.external_force(t, kin, self.speed, unbalance=False)
        K = self.Kr + self.op.K_star(kin, self.speed)
        z = np.linalg.solve(K, f)
        if self._eff_state:   # effects that depend on the state (cubic bearing, stiffness variation) at t
            zero = np.zeros(self.r)

            def resid(z):
                return K @ z - f - sum(fn(t, z, zero) for fn in self._eff_state)
            scale = max(np.max(np.abs(f)), 1e-30)
            for _ in range(30):   # Newton, Jacobian by central differences (the effects are smooth)
                r0 = resid(z)
                if np.max(np.abs(r0)) <= 1e-12 * scale:
                    break
                h = 1e-7 * max(np.max(np.abs(z)), 1e-9)
                J = np.empty((self.r, self.r))
                for j in range(self.r):
                    e = np.zeros(self.r); e[j] = h
                    J[:, j] = (resid(z + e) - resid(z - e)) / (2 * h)
                z = z - np.linalg.solve(J, r0)
        return np.concatenate([z, np.zeros(self.r)])

    # ---- state -----------------------------------------------------------------------------------------------
    def initialize(self, t0: float, u, x0=None) -> None:
        """Start at time t0 [s] from x0 (default: static equilibrium) with base inputs u (18 values)."""
        u = np.array(u, dtype=float)
        x = self.equilibrium(t0, u) if x0 is None else np.array(x0, dtype=float)
        self.state = StepperState(x=x, k=0, t0=float(t0), h=self.h, g=self.rhs(t0, u, x), u=u)

    @property
    def time(self) -> float:
        s = self.state
        return s.t0 + s.k * s.h

    def get_state(self) -> StepperState:
        s = self.state
        return StepperState(s.x.copy(), s.k, s.t0, s.h, s.g.copy(), s.u.copy())

    def set_state(self, s: StepperState) -> None:
        self.state = StepperState(s.x.copy(), s.k, s.t0, s.h, s.g.copy(), s.u.copy())

    def step(self, u_next, h: float | None = None) -> None:
        """Advance one step of ``h`` (default the current step) to inputs ``u_next`` (18) at the new time."""
        s = self.state
        if h is not None and abs(h - s.h) > 1e-12 * s.h:
            # restart the counter at the current time with the new step
            s.t0, s.k, s.h = s.t0 + s.k * s.h, 0, float(h)
        d = self.discretization(s.h)
        t1 = s.t0 + (s.k + 1) * s.h
        u1 = np.array(u_next, dtype=float)
        cf, ck = fast_coefficients(tuple(u1.tolist()), t1, self.speed, self._g, self._grav)
        if ck is not None and self._use_kernel and not self._eff_state and not self._eff_force:
            # rotating base: the compiled step (numpy's one stacked product is faster for the linear case)
            self._kernel_step(d, s, u1)
            return
        if ck is None and not self._eff_state and not self._eff_force:
            # linear, time-invariant step: x1 = Phi x + (G1 - G2) g + G2 F^T cf1 in one product
            cfv = np.asarray(cf)
            S = self._stacked.get(d.h)
            if S is None:
                S = self._stacked[d.h] = np.hstack([d.Phi, d.G1mG2, d.G2 @ self.fast.F.T])
            s.x = S @ np.concatenate([s.x, s.g, cfv])
            s.g, s.u, s.k = cfv @ self.fast.F, u1, s.k + 1
            return
        f1 = np.asarray(cf) @ self.fast.F
        for fn in self._eff_force:
            f1 = f1 + fn(t1)
        base = d.Phi @ s.x + d.G1mG2 @ s.g
        if ck is None and not self._eff_state:
            g1 = f1
            x = base + d.G2 @ g1
        else:
            r = self.r
            eff = self._eff_state
            # onboard operator of this instant, formed once: K* q + D* q' = B x
            B = None if ck is None else (np.asarray(ck) @ self._KAflat).reshape(r, 2 * r)

            def g_of(x):
                g = f1 if B is None else f1 - B @ x
                for fn in eff:
                    g = g + fn(t1, x[:r], x[r:])
                return g
            x = s.x
            for _ in range(1 + self.corrections):
                g1 = g_of(x)
                x = base + d.G2 @ g1
            g1 = g_of(x)
        s.x, s.g, s.u, s.k = x, g1, u1, s.k + 1

    def _kernel_step(self, d, s, u1):
        """The same step in the compiled kernel (rotor_model/_kernel.c, 'exact inputs' mode)."""
        from ..kernel import advance_function
        f = advance_function()
        kb = self.__dict__.get("_kb")
        if kb is None or kb["fast"] is not self.fast or kb["h"] != d.h:
            mats = tuple(np.ascontiguousarray(a, dtype=float) for a in (d.Phi, d.G1mG2, d.G2, self.fast.F,
                                                                      self.fast.KA))
            bufs = (np.zeros(2 * self.r), np.zeros(self.r), np.zeros(18), np.zeros(6), np.zeros(18),
                    np.zeros(6 * self.r + 2 * self.r * self.r), np.zeros(8), np.zeros(2))
            kb = self._kb = {"fast": self.fast, "h": d.h, "mats": mats, "bufs": bufs,
                             "a": tuple(m.ctypes.data for m in mats), "p": tuple(b.ctypes.data for b in bufs)}
        kx, kg, ku = kb["bufs"][:3]
        kx[:] = s.x
        kg[:] = s.g
        ku[:] = u1
        a, p = kb["a"], kb["p"]
        f(self.r, 1, s.t0 + s.k * s.h, s.h, self.speed, self._g, int(bool(self._grav)), self.corrections, p[2], p[3],
          -1, a[0], a[1], a[2], a[3], a[4], p[0], p[1], p[4], p[5], 0, 0, 0, 0, 0, p[6], 0, 0, p[7])
        s.x, s.g, s.u, s.k = kx.copy(), kg.copy(), np.array(u1, dtype=float), s.k + 1

    # ---- outputs ---------------------------------------------------------------------------------------------
    def physical(self, x=None) -> np.ndarray:
        """Physical displacement vector q [m, rad] of state x (default the current state)."""
        x = self.state.x if x is None else x
        z = x[:self.r]
        return z if self.T is None else self.T @ z

    def physical_velocity(self, x=None) -> np.ndarray:
        x = self.state.x if x is None else x
        v = x[self.r:]
        return v if self.T is None else self.T @ v

    def output_matrix(self, dofs) -> np.ndarray:
        """Rows mapping the (reduced) displacement z to the physical dofs listed."""
        dofs = list(dofs)
        return np.eye(self.r)[dofs] if self.T is None else self.T[dofs]
