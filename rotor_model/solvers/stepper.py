"""Fixed-step time integration (physics.md 7.3): the one stepper of :func:`simulate` and the FMU.

Equation in physical (or reduced, q = T z) coordinates::

    M q'' + C0 q' + K0 q = f(t) - D*(t) q' - K*(t) q,      f = W(t) + F*(t) + F_u(t)

* The time-invariant part is discretised exactly (:func:`~.state_space.foh_discretization`, once per step
  size), with the loads integrated as the cubic through their values at four nodes per step
  (:func:`~.state_space.load_curvature`):
  ``x_{k+1} = Phi x_k + (Gamma1 - Gamma2) g_k + Gamma2 g_{k+1} + sum_i Q_i f(t_k + s_i h)``, x = [q; q'].
* The time-varying onboard terms -D* q' - K* q are moved into g and handled by a predictor-corrector
  (``corrections`` passes, default 1: a second pass changed the 1 ms error by <0.2 % in a roll+yaw check); they
  are small perturbations (physics.md 6.3 remarks).
* Two ways to advance: :meth:`Stepper.step` to inputs known at the new time (library runs; inside a step the
  inputs are interpolated between both ends, :func:`~.hold.interpolation_weights`), and :meth:`Stepper.advance`
  over a communication step from inputs received at its start (co-simulation): the step just finished is
  integrated again once its end is known, then the new one is predicted with the hold of
  :func:`~.hold.hold_weights` (physics.md 7.3 item 7).
* Time is ``t0 + k h`` from an integer counter (no drift); the state can be saved and restored exactly.
* The compiled kernel (:mod:`rotor_model.kernel`) runs the same algorithm when the right-hand side has no
  Python-only terms (effects); otherwise, or when it is not built, numpy does.
* Optional modal reduction (:func:`reduction_basis`, :mod:`.reduction`).
* Optional variable spin speed (``variable_speed=True``, docs/variable_speed.md): the inputs carry Omega(t) and
  dOmega/dt after the 18 base inputs; the discretisation stays at the reference ``speed`` and the speed-difference,
  spin-acceleration and rotor-angle terms join the right-hand side like the onboard terms (numpy path only).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernel
from ..base_motion import (FastOnboard, OnboardOperator, attitude_matrix, coefficient_arrays, fast_coefficients,
                           kinematics, variable_speed_coefficients)
from ..errors import AnalysisError
from . import state_space
from .communication import CommunicationStep
from .reduction import ritz_basis, unit_loads


def reduction_basis(model, f_max_hz: float = 1000.0) -> np.ndarray:
    """Ritz basis T (n_dof x r) of the stepper: modes of (K_s + K_b, M) below ``f_max_hz`` plus static corrections
    for the base loads, unbalances, bearings, sensors and the effects' own load patterns."""
    from ..effect_ops import effect_basis_loads
    op = OnboardOperator(model)
    dofs = [model.dof(b.node, d) for b in model.bearings for d in ("u", "w")] + [i for _, i in model.sensors]
    loads = [op.f_terms.T, op.unb_sel, unit_loads(model.n_dof, dofs)] + list(effect_basis_loads(model))
    return ritz_basis(model.M, model.Ks + model.Kb, loads, f_max_hz)


def _frozen(a):
    a = np.asarray(a)
    a.setflags(write=False)
    return a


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
    u: np.ndarray          #: base inputs at the current time (and Omega, dOmega/dt with a variable speed)
    dphi: float = 0.0      #: variable speed: rotor angle minus speed_ref * t [rad] (integral of Omega - speed_ref)
    #: the predicted communication step (Stepper.advance), integrated again once the inputs at its end arrive:
    #: its start state, right-hand side and Phi x_s + (Gamma1 - Gamma2) g_s, its substeps and substep size, the
    #: rotor angle there (None: nothing predicted)
    x_s: np.ndarray | None = None
    g_s: np.ndarray | None = None
    base_s: np.ndarray | None = None
    n_s: int = 0
    h_s: float = 0.0
    dphi_s: float = 0.0
    #: the hold's memory: time and inputs at the previous communication point (None: none yet)
    t_prev: float | None = None
    u_prev: np.ndarray | None = None

    def copy(self) -> "StepperState":
        c = (lambda a: None if a is None else np.array(a, dtype=float))
        return StepperState(c(self.x), int(self.k), float(self.t0), float(self.h), c(self.g), c(self.u),
                            float(self.dphi), c(self.x_s), c(self.g_s), c(self.base_s), int(self.n_s),
                            float(self.h_s), float(self.dphi_s),
                            None if self.t_prev is None else float(self.t_prev), c(self.u_prev))


class Stepper(CommunicationStep):
    """Fixed-step integrator of the onboard rotor at constant spin ``speed`` [rad/s].

    Parameters
    ----------
    model : :class:`~rotor_model.assembly.Model`
    speed : spin relative to the base [rad/s], held by the drive
    dt : internal step [s]
    reduction : None (full order) or f_max [Hz] of the modal basis
    corrections : predictor-corrector passes for the onboard terms
    unbalance : include unbalance forces
    use_kernel : use the compiled kernel when it is available
    variable_speed : the spin is an input: every input vector has 20 values, the 18 base inputs then Omega(t)
        [rad/s] and dOmega/dt [rad/s^2]; ``speed`` is the reference speed of the discretisation (choose it inside
        the speed range of the run). Runs on the numpy path; time-domain effects are not supported.

    The matrices are read-only; :meth:`clone` gives an independent stepper sharing them.
    """

    def __init__(self, model, speed: float, *, dt: float = 1e-3, reduction: float | None = None,
                 corrections: int = 1, unbalance: bool = True, use_kernel: bool = True,
                 variable_speed: bool = False):
        if not (math.isfinite(speed) and speed >= 0):
            raise AnalysisError(f"speed: expected a finite value >= 0 rad/s, got {speed!r}")
        self._check_dt(dt)
        self.variable_speed = bool(variable_speed)
        if self.variable_speed and model.extra.get("effects"):
            raise AnalysisError("variable_speed: expected a model without time-domain effects (their loads assume "
                                f"a constant speed), got {len(model.extra['effects'])} effect(s): "
                                f"{', '.join(type(e).__name__ for e in model.extra['effects'])}")
        self.n_inputs = 20 if self.variable_speed else 18
        self.model = model
        self.speed = float(speed)
        self.unbalance = bool(unbalance)
        self.corrections = int(corrections)
        self.T = None if reduction is None else _frozen(reduction_basis(model, reduction))
        T = self.T
        P = (lambda X: X) if T is None else (lambda X: T.T @ X @ T)
        self.Mr = _frozen(P(model.M))
        self.Kr = _frozen(P(model.K0(self.speed)))
        self.Cr = _frozen(P(model.C0(self.speed)))
        self.r = self.Mr.shape[0]
        # variable speed: (Omega - speed) (K_i q + G q') = (Omega - speed) KG x
        self._KG = _frozen(np.hstack([P(model.Ki), P(model.G)])) if self.variable_speed else None
        self.op = OnboardOperator(model, T)
        for a in vars(self.op).values():
            if isinstance(a, np.ndarray):
                a.setflags(write=False)
        self._Minv = _frozen(np.linalg.inv(self.Mr))
        self._g, self._grav = model.g, model.gravity_enabled
        self._disc = {}
        self.h = float(dt)
        self._want_kernel = bool(use_kernel)
        self._set_fast(FastOnboard(self.op, unbalance=self.unbalance))
        self._fresh()

    def _fresh(self):
        """The per-instance mutable parts (state, effect closures, kernel buffers, caches of derived matrices)."""
        self._eff_force, self._eff_state = [], []
        for op in self.model.extra.get("effects", ()):
            kind, fn = op.prepare(self.T, self.speed)
            (self._eff_force if kind == "forcing" else self._eff_state).append(fn)
        self._n_corr = max(self.corrections, 2) if self._eff_state else self.corrections
        self._stacked = {}
        self._holds = {}
        self._run_cf = None
        self._kb = None
        self._kernel_fresh = False
        self._outmap = None
        self.state = None
        self.set_kernel(self._want_kernel)

    @property
    def uses_kernel(self) -> bool:
        """Whether the steps run in the compiled kernel."""
        return self._use_kernel

    def set_kernel(self, enabled: bool) -> None:
        """Use the compiled kernel (when it is available and no effect is Python-only) or the numpy path."""
        self._want_kernel = bool(enabled)
        self._use_kernel = (self._want_kernel and not self._eff_force and not self._eff_state
                            and not self.variable_speed and kernel.available())
        self._kernel_fresh = False

    def clone(self) -> "Stepper":
        """An independent stepper with the same (read-only, shared) matrices and its own state and buffers."""
        new = object.__new__(Stepper)
        new.__dict__.update({k: v for k, v in self.__dict__.items()})
        new._disc = dict(self._disc)       # entries are frozen
        new._fresh()
        return new

    def _set_fast(self, fast):
        for a in (fast.F, fast.KA):
            a.setflags(write=False)
        self.fast = fast
        self._KAflat = fast.KA.reshape(10, self.r * 2 * self.r)   # B(t) = (ck @ KAflat).reshape(r, 2r)
        self._stacked = {}
        if getattr(self, "_kb", None) is not None:
            self._kb.set_loads(fast.F, fast.KA)

    def set_unbalance(self, md, phase) -> None:
        """Change the unbalances (m_u d [kg m] and phase [rad], one per unbalance of the model) during a run:
        only the load basis changes (the discretisation stays)."""
        self._set_fast(FastOnboard(self.op, unbalance=self.unbalance, md=md, phase=phase))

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
        A = state_space.state_matrix(self.Mr, self.Kr, self.Cr, self._Minv)
        Phi, G1mG2, G2 = state_space.foh_discretization(A, state_space.input_matrix(self._Minv), h)
        d = Discretization(h, _frozen(Phi), _frozen(G1mG2), _frozen(G2))
        if len(self._disc) > 16:
            self._disc.pop(next(iter(self._disc)))
        self._disc[h] = d
        return d

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the (reduced) fixed-base first-order system at this speed."""
        return state_space.eigenvalues(self.Mr, self.Kr, self.Cr)

    # ---- forcing ---------------------------------------------------------------------------------------------
    def rhs(self, t: float, u, x, dphi: float | None = None) -> np.ndarray:
        """Generalised right-hand side g = f(t) - D* q' - K* q at time t, inputs u (18, or 20 with a variable
        speed), state x; ``dphi``: rotor angle minus speed t (variable speed; default the current state's)."""
        if self.variable_speed:
            u = self._check_inputs(u)
            cf, B = self._variable_terms(u, t, self.state.dphi if dphi is None else dphi)
            g = np.asarray(cf) @ self.fast.F
            return g if B is None else g - B @ x
        cf, ck = fast_coefficients(tuple(map(float, u)), t, self.speed, self._g, self._grav)
        g = np.asarray(cf) @ self.fast.F
        for fn in self._eff_force:
            g = g + fn(t)
        if ck is not None:
            g = g - (np.asarray(ck) @ self._KAflat).reshape(self.r, 2 * self.r) @ x
        for fn in self._eff_state:
            g = g + fn(t, x[:self.r], x[self.r:])
        return g

    def _check_inputs(self, u) -> np.ndarray:
        u = np.array(u, dtype=float).reshape(-1)
        if u.size != self.n_inputs:
            what = ("the 18 base inputs, then Omega [rad/s] and dOmega/dt [rad/s2]" if self.variable_speed
                    else "the base inputs")
            raise AnalysisError(f"inputs: expected {self.n_inputs} values ({what}), got {u.size}")
        if self.variable_speed and not np.isfinite(u[18:]).all():
            raise AnalysisError(f"inputs: expected a finite spin speed [rad/s] and acceleration [rad/s2], got "
                                f"{u[18]!r} and {u[19]!r}")
        return u

    def _variable_terms(self, u, t, dphi):
        """Variable speed: load coefficients cf and the operator B (r x 2r) of K* q + D* q' + the speed-difference
        terms at time t (None when the base does not rotate and the spin is at the reference speed, unaccelerated).
        """
        cf, ck = variable_speed_coefficients(tuple(u[:18].tolist()), t, float(u[18]), self.speed, float(u[19]),
                                             dphi, self._g, self._grav)
        if ck is None:
            return cf, None
        B = (np.asarray(ck) @ self._KAflat).reshape(self.r, 2 * self.r)
        d = float(u[18]) - self.speed
        if d != 0.0:
            B = B + d * self._KG
        return cf, B

    def equilibrium(self, t: float, u) -> np.ndarray:
        """Static equilibrium state at time t under the base inputs u (no unbalance, zero velocity); with a
        variable speed at the stiffness of Omega(t), dOmega/dt in u."""
        kin = kinematics(u[:18], self._g, self._grav)
        if self.variable_speed:
            u = self._check_inputs(u)
            sp, sd = float(u[18]), float(u[19])
            f = self.op.external_force(t, kin, sp, unbalance=False)
            K = self.Kr + (sp - self.speed) * self._KG[:, :self.r] + self.op.K_star(kin, sp, sd)
            return np.concatenate([np.linalg.solve(K, f), np.zeros(self.r)])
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
    def initialize(self, t0: float, u, x0=None, *, angle0: float | None = None) -> None:
        """Start at time t0 [s] from x0 (default: static equilibrium) with inputs u (18 values, or 20 with a
        variable speed). ``angle0``: variable speed, rotor angle at t0 [rad] (the unbalance phase adds to it);
        default speed * t0, the fixed-speed stepper's angle."""
        u = self._check_inputs(u)
        if angle0 is not None and not self.variable_speed:
            raise AnalysisError("angle0: expected only with variable_speed=True (the fixed speed's angle is speed t)")
        if angle0 is not None and not math.isfinite(angle0):
            raise AnalysisError(f"angle0: expected a finite rotor angle [rad], got {angle0!r}")
        dphi = 0.0 if angle0 is None else float(angle0) - self.speed * float(t0)
        x = self.equilibrium(t0, u) if x0 is None else np.array(x0, dtype=float)
        g = self.rhs(t0, u, x, dphi) if self.variable_speed else self.rhs(t0, u, x)
        self.state = StepperState(x=x, k=0, t0=float(t0), h=self.h, g=g, u=u, dphi=dphi)
        self._kernel_fresh = False

    @property
    def time(self) -> float:
        s = self.state
        return s.t0 + s.k * s.h

    def get_state(self) -> StepperState:
        return self.state.copy()

    def set_state(self, s: StepperState) -> None:
        self.state = s.copy()
        self._kernel_fresh = False

    @property
    def hold_memory(self):
        """(t, inputs) at the previous communication point, or None (what :meth:`advance`'s hold remembers)."""
        s = self.state
        return None if s is None or s.t_prev is None else (s.t_prev, s.u_prev.copy())

    @hold_memory.setter
    def hold_memory(self, value):
        s = self.state
        if value is None:
            s.t_prev = s.u_prev = None
        else:
            s.t_prev, s.u_prev = float(value[0]), np.array(value[1], dtype=float).reshape(self.n_inputs)

    # ---- stepping --------------------------------------------------------------------------------------------
    def step(self, u_next, h: float | None = None) -> None:
        """Advance one step of ``h`` (default the current step) to inputs ``u_next`` (18, or 20 with a variable
        speed) at the new time. Inside the step the inputs are the quintic interpolation between both ends
        (:func:`~.hold.interpolation_weights`; the load nodes). A variable speed's rotor angle grows by the
        cubic-Hermite integral of Omega from its values and derivatives at both ends (exact for a speed cubic in
        time)."""
        s = self.state
        if s.x_s is not None:
            # after a predicted communication step: continue from the prediction (its g evaluated at its end)
            s.x_s = s.g_s = s.base_s = None
            s.g = self.rhs(self.time, s.u, s.x)
        if h is not None and abs(h - s.h) > 1e-12 * s.h:
            # restart the counter at the current time with the new step
            s.t0, s.k, s.h = s.t0 + s.k * s.h, 0, float(h)
        u1 = self._check_inputs(u_next)
        t0, t1 = s.t0 + s.k * s.h, s.t0 + (s.k + 1) * s.h
        Wi, Wi_addr = self._weights("interp", s.h / 3, 3, s.h)
        if self.variable_speed:
            span = self._angle_span(s.u, u1, s.h)
            cf, B = self._variable_terms(u1, t1, s.dphi + span)
            c = self._node_coefficients(self._axis_data(u1, s.u, span), Wi, 0, t1, s.h, s.dphi,
                                        self._cf(s.u, t0, s.dphi), cf)
            self._numpy_step(u1, cf, B, t1, s.dphi + span, c=c)
            return
        cf, ck = fast_coefficients(tuple(u1.tolist()), t1, self.speed, self._g, self._grav)
        if ck is not None and self._use_kernel:
            # rotating base: the compiled step (numpy's one stacked product is faster for the linear case)
            kb = self._kernel(s.h)
            kb.u[:] = u1
            kb.u_prev[:] = s.u
            kb.run(kernel.EXACT, t0, s.h, 1, interp_address=Wi_addr, n_prev=0, pending=False)
            s.u, s.k = u1, s.k + 1
            self._kernel_fresh = True
            return
        c = self._node_coefficients(self._axis_data(u1, s.u), Wi, 0, t1, s.h, None, self._cf(s.u, t0, None), cf)
        self._numpy_step(u1, cf, self._operator(ck), t1, c=c)

    def _operator(self, ck):
        """B (r x 2r) with K* q + D* q' = B x, from the coefficients ck (None: the base does not rotate)."""
        return None if ck is None else (np.asarray(ck) @ self._KAflat).reshape(self.r, 2 * self.r)

    def run(self, U) -> np.ndarray:
        """:meth:`step` to each row of ``U`` (n x 18, the inputs at the new times) in turn; returns the states after
        each step (n x 2r). When the base does not rotate and no effect acts, the forcing of every step is one
        matrix product up front and a step is x_k = Phi x_{k-1} + (that forcing)."""
        U = np.asarray(U, dtype=float)
        n = U.shape[0]
        X = np.empty((n, 2 * self.r))
        s = self.state
        if s.x_s is not None and n:          # after a predicted communication step: an ordinary first step
            self.step(U[0])
            X[0] = self.state.x
            if n > 1:
                X[1:] = self.run(U[1:])
            return X
        linear = n > 1 and not self._eff_force and not self._eff_state and not self.variable_speed
        if linear:
            t = s.t0 + (s.k + 1 + np.arange(n)) * s.h
            cf, rot = coefficient_arrays(U, t, self.speed, self._g, self._grav)
            linear = not rot.any()
        if not linear and self._use_kernel and n:
            kb = self._kernel(s.h)                 # the whole run in one call of the compiled kernel
            Uc = np.ascontiguousarray(U)
            kb.u_prev[:] = s.u
            _, Wi_addr = self._weights("interp", s.h / 3, 3, s.h)
            kb.run_sequence(s.t0 + s.k * s.h, s.h, Uc, X, interp_address=Wi_addr)
            s.u, s.k = Uc[-1].copy(), s.k + n
            self._kernel_fresh = True
            return X
        if not linear:
            for k in range(n):
                self.step(U[k])
                X[k] = self.state.x
            return X
        # the current right-hand side is a combination of the load basis unless it holds onboard terms or was
        # set from outside: then the first step is an ordinary one
        last = self._run_cf
        if last is not None and last[0] is s.g and last[1] is self.fast:     # the previous run() left it so
            c0, ck0 = last[2], None
        else:
            c0, ck0 = fast_coefficients(tuple(s.u.tolist()), self.time, self.speed, self._g, self._grav)
            c0 = np.asarray(c0)
        first = 0
        if ck0 is not None or not np.array_equal(c0 @ self.fast.F, s.g):
            self.step(U[0])
            X[0], c0, first = self.state.x, cf[0], 1
        Phi, G1mG2F, G2F = self._load_discretization(self.state.h)
        QF = self._curvature(self.state.h)
        # the load coefficients at the interior nodes of every step, from the interpolation between its ends
        starts = np.vstack([s.u[None, :] if first == 0 else U[:1], U[first:-1]])
        ends = U[first:]
        t_start = self.state.t0 + (self.state.k + np.arange(n - first)) * self.state.h
        Wi, _ = self._weights("interp", self.state.h / 3, 3, self.state.h)
        inner = []
        for m in (0, 1):
            Um = self._interpolated(Wi[m], ends, starts)
            inner.append(coefficient_arrays(Um, t_start + (m + 1) * self.state.h / 3, self.speed, self._g,
                                            self._grav)[0])
        cfs = np.vstack([c0, cf[first:-1]])
        Fc = (np.hstack([cfs, cf[first:]]) @ np.vstack([G1mG2F.T, G2F.T])
              + np.hstack([cfs, inner[0], inner[1], cf[first:]]) @ QF.T)
        x = self.state.x
        for k in range(first, n):
            np.dot(Phi, x, out=X[k])
            X[k] += Fc[k - first]
            x = X[k]
        s = self.state
        s.x, s.g, s.u, s.k = X[-1].copy(), cf[-1] @ self.fast.F, U[-1].copy(), s.k + n - first
        self._run_cf = (s.g, self.fast, cf[-1])
        self._kernel_fresh = False
        return X

    @staticmethod
    def _interpolated(Wm, ends, starts):
        """Inputs (rows) at one node from weights Wm (3 x 6) on (end, start) per axis, for many steps at once."""
        E, S = ends.reshape(-1, 6, 3), starts.reshape(-1, 6, 3)
        return (E @ Wm[:, :3].T + S @ Wm[:, 3:].T).reshape(-1, 18)

    def _load_discretization(self, h):
        """(Phi, (Gamma1 - Gamma2) F^T, Gamma2 F^T) for step h: the FOH discretisation with the load basis F as the
        input (10 columns instead of r: a far smaller exponential), cached per step and load basis."""
        key = ("loads", h)
        d = self._stacked.get(key)
        if d is None:
            A = state_space.state_matrix(self.Mr, self.Kr, self.Cr, self._Minv)
            d = self._stacked[key] = tuple(_frozen(a) for a in state_space.foh_discretization(
                A, state_space.input_matrix(self._Minv, self.fast.F), h))
        return d

    def _curvature(self, h):
        """QF (2r x 40) = [Q_0 F^T .. Q_3 F^T] of :func:`~.state_space.load_curvature` for step h and the load
        basis, cached like :meth:`_load_discretization`."""
        h = self.discretization(h).h          # the cached step within 1e-9 (a master's steps jitter in the last bit)
        key = ("curvature", h)
        q = self._stacked.get(key)
        if q is None:
            A = state_space.state_matrix(self.Mr, self.Kr, self.Cr, self._Minv)
            Q = state_space.load_curvature(A, state_space.input_matrix(self._Minv, self.fast.F), h)
            q = self._stacked[key] = _frozen(np.ascontiguousarray(np.hstack(list(Q))))
        return q

    def _numpy_step(self, u1, cf, B, t1, dphi1=None, *, base=None, start=None, passes=None, c=None):
        """One step to time t1: inputs u1, load coefficients cf, onboard operator B (or None) there; ``dphi1``
        the variable speed's angle at t1; ``c`` (40) the load coefficients at the step's nodes (the curvature term).
        ``base``: Phi x + (Gamma1 - Gamma2) g when known; ``start``: where the fixed point on the state-dependent
        terms starts (default the current state) and its ``passes`` (default 1 + corrections). The same algorithm
        as the kernel's ``substep``."""
        s = self.state
        self._kernel_fresh = False
        if dphi1 is not None:
            s.dphi = dphi1
        d = self.discretization(s.h)
        curv = self._curvature(s.h) @ c
        if base is None and B is None and not self._eff_state and not self._eff_force:
            # linear, time-invariant step: x1 = Phi x + (G1 - G2) g + G2 F^T cf1 in one product
            cfv = np.asarray(cf)
            S = self._stacked.get(d.h)
            if S is None:
                S = self._stacked[d.h] = _frozen(np.hstack([d.Phi, d.G1mG2, d.G2 @ self.fast.F.T]))
            s.x = S @ np.concatenate([s.x, s.g, cfv]) + curv
            s.g, s.u, s.k = cfv @ self.fast.F, u1, s.k + 1
            return
        f1 = np.asarray(cf) @ self.fast.F
        for fn in self._eff_force:
            f1 = f1 + fn(t1)
        if base is None:
            base = d.Phi @ s.x + d.G1mG2 @ s.g
        base = base + curv
        if B is None and not self._eff_state:
            g1 = f1
            x = base + d.G2 @ g1
        else:
            r = self.r
            eff = self._eff_state

            def g_of(x):
                g = f1 if B is None else f1 - B @ x
                for fn in eff:
                    g = g + fn(t1, x[:r], x[r:])
                return g
            x = s.x if start is None else start
            for _ in range(1 + self._n_corr if passes is None else passes):
                g1 = g_of(x)
                x = base + d.G2 @ g1
            g1 = g_of(x)
        s.x, s.g, s.u, s.k = x, g1, u1, s.k + 1

    # ---- compiled kernel -----------------------------------------------------------------------------------
    def _kernel(self, hs):
        """This stepper's kernel struct, with the discretisation for ``hs`` and the state in its buffers."""
        kb = self._kb
        if kb is None:
            kb = self._kb = kernel.KernelStep(self.r, speed=self.speed, g=self._g, gravity=self._grav,
                                              corrections=self._n_corr)
            kb.set_loads(self.fast.F, self.fast.KA)
            if self._outmap is not None:
                kb.set_outputs(*self._outmap[:4])
        if kb.h is None or abs(kb.h - hs) > 1e-9 * hs or kb.curvature_key != id(self.fast):
            d = self.discretization(hs)
            kb.set_discretization(d.h, d.Phi, d.G1mG2, d.G2, self._curvature(d.h))
            kb.curvature_key = id(self.fast)
        s = self.state
        if s.x is not kb.x:
            kb.x[:] = s.x
            s.x = kb.x
        if s.g is not kb.g:
            kb.g[:] = s.g
            s.g = kb.g
        for name in ("x_s", "g_s", "base_s"):
            a = getattr(s, name)
            if a is not None and a is not getattr(kb, name):
                getattr(kb, name)[:] = a
                setattr(s, name, getattr(kb, name))
        return kb

    # ---- outputs ---------------------------------------------------------------------------------------------
    def set_outputs(self, O, n_lin: int, disk_y, V=None) -> None:
        """Outputs evaluated after every step (by the kernel when it runs): the rows ``O`` ((n_lin + 2 n_disk) x 2r)
        act on the state; the last 2 n_disk rows are disk displacements (u, w), turned into absolute positions
        r_O + Lambda_s (u, y_d, w) with ``disk_y`` (n_disk) along the shaft. ``V`` (n_valid x r): rows whose
        largest |V z| :meth:`measures` reports."""
        O = _frozen(np.ascontiguousarray(O, dtype=float))
        disk_y = _frozen(np.asarray(disk_y, dtype=float).reshape(-1))
        V = None if V is None else _frozen(np.ascontiguousarray(V, dtype=float))
        if O.shape != (int(n_lin) + 2 * disk_y.size, 2 * self.r):
            raise AnalysisError(f"outputs: expected O of shape ({int(n_lin) + 2 * disk_y.size}, {2 * self.r}), "
                                f"got {O.shape}")
        if V is not None and (V.ndim != 2 or V.shape[1] != self.r):
            raise AnalysisError(f"outputs: expected V with {self.r} columns, got shape {V.shape}")
        self._outmap = (O, int(n_lin), disk_y, V)
        if self._kb is not None:
            self._kb.set_outputs(O, int(n_lin), disk_y, V)
        self._kernel_fresh = False

    def outputs(self) -> np.ndarray:
        """The outputs of :meth:`set_outputs` for the current state and inputs."""
        if self._kernel_fresh:
            return self._kb.y.copy()           # computed by the compiled step for this very state
        O, n_lin, disk_y, _ = self._outmap
        s = self.state
        lin = O @ s.x
        u = s.u
        P = np.empty((disk_y.size, 3))
        P[:, 0] = lin[n_lin::2]
        P[:, 1] = disk_y
        P[:, 2] = lin[n_lin + 1::2]
        if u[9] != 0.0 or u[12] != 0.0 or u[15] != 0.0:
            P = P @ attitude_matrix(u[9], u[12], u[15]).T
        P += u[[0, 3, 6]]
        return np.concatenate([lin[:n_lin], P.ravel()])

    def measures(self) -> tuple:
        """(sum of squares of the state (non-finite if any entry is), max |V z|) for the current state."""
        if self._kernel_fresh:
            return float(self._kb.check[0]), float(self._kb.check[1])
        x = self.state.x
        V = None if self._outmap is None else self._outmap[3]
        vm = float(np.abs(V @ x[:self.r]).max()) if V is not None and V.shape[0] else 0.0
        return float(x @ x), vm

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
