"""Time-domain effect operators: the protocol and the parts the effects share (pipeline: assembly -> **effect
operators** -> solvers). Each effect's own operator lives in its module of :mod:`rotor_model.effects`.

Operator protocol. An operator is built once from the assembled model (``EffectType.operator``) and offers

* ``prepare(T, speed)`` -> ``(kind, fn)``, ``kind`` 'forcing' (``fn(t) -> generalised force``) or 'state'
  (``fn(t, z, zd) -> force``), in the coordinates of the basis ``T`` (None: physical). The stepper adds forcing
  terms to the load and iterates state terms with the onboard terms in its predictor-corrector;
* ``basis_loads(model)`` -> load vectors whose static deflections a Ritz basis must contain;
* a state effect that acts at rest: ``tangent_stiffness(q)`` and ``restoring_force(q)`` (frozen at rest:
  :func:`rest_equilibrium`, :func:`frozen_stiffness`); one that is linear in q says so (``linear_at_rest``
  True: its ``tangent_stiffness`` does not read q), and a local one (below) also gives ``local_stiffness(u)``,
  the tangent on its ``local_dofs``: the rest equilibrium is then solved on those few DOFs;
* one harmonic-space form, for the periodic steady state of the diagnosis' forward model:
  ``harmonic_load(speed)`` -> (order, V), the load Re(V e^{i order speed t}) (forcing effects; one with
  components, each linear in its own amplitude and at its own order, also gives ``harmonic_loads(speed)`` ->
  [(suffix, order, V)], which the forward model prefers); or the attributes
  of :class:`StiffnessVariationOp` (``S, A, B, beta, fourier()``: a stiffness varying with the rotor angle); or
  ``local_dofs`` and ``local_force(u)`` (a nonlinear force that depends on a few DOFs only: harmonic balance
  condensed on them; ``u`` is (n_local, n_samples) and the force must be instantaneous, each sample's force
  from that sample's displacements, so that samples of several states can be laid out side by side).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .elements import shape_functions


def unit(n, i):
    e = np.zeros(n)
    e[i] = 1.0
    return e


def effect_basis_loads(model) -> list:
    """Load vectors of every effect of the model whose static deflections a Ritz basis must contain (so that a
    reduced model represents the effect: the crack's local stiffness change, the bow's loads, ...)."""
    out = []
    for op in model.extra.get("effects", ()):
        out += op.basis_loads(model)
    return out


def project(T, v):
    return v if T is None else T.T @ v


def project_matrix(T, A):
    return A if T is None else T.T @ A @ T


def rotating(v_sin, v_cos, speed, beta, order=1):
    """Forcing fn(t) = sin(n phi) v_sin + cos(n phi) v_cos with phi = speed t + beta (n = ``order``)."""
    def fn(t):
        ph = order * speed * t + beta
        return math.sin(ph) * v_sin + math.cos(ph) * v_cos
    return fn


@functools.lru_cache(maxsize=4096)
def curvature_matrices(L: float, phi: float, xa: float = 0.0, xb: float = 1.0):
    """B_tt, B_pp, B_tp = int N'^T N' dy of the section rotations theta, psi over the part [xa, xb] (element
    coordinates; default the whole element) of an element (8x8).

    N_theta, N_psi are quadratic in xi, so central differences of the shape functions are exact up to round-off
    and 3-point Gauss quadrature integrates the products exactly. They depend on the element's geometry only, so
    they are cached (every forward evaluation of the diagnosis rebuilds the operators): the arrays returned are
    shared and read-only.
    """
    gx, gw = np.polynomial.legendre.leggauss(3)
    h = 1e-4
    Btt = np.zeros((8, 8)); Bpp = np.zeros((8, 8)); Btp = np.zeros((8, 8))
    for x, w in zip(gx, gw):
        xi = xa + 0.5 * (x + 1) * (xb - xa)
        _, _, tp, pp = shape_functions(xi + h, L, phi)
        _, _, tm, pm = shape_functions(xi - h, L, phi)
        dt = (tp - tm) / (2 * h * L)
        dp = (pp - pm) / (2 * h * L)
        ww = 0.5 * w * L * (xb - xa)
        Btt += ww * np.outer(dt, dt)
        Bpp += ww * np.outer(dp, dp)
        Btp += ww * np.outer(dt, dp)
    for X in (Btt, Bpp, Btp):
        X.flags.writeable = False
    return Btt, Bpp, Btp


def _global_curvature(model, section, elements):
    """Global S = B_tt + B_pp, A = B_tt - B_pp, B = B_tp + B_pt (times EI) over the listed 0-based elements."""
    n = model.n_dof
    S = np.zeros((n, n)); A = np.zeros((n, n)); B = np.zeros((n, n))
    for e in elements:
        L = model.y[e + 1] - model.y[e]
        Btt, Bpp, Btp = curvature_matrices(L, section.shear_parameter(L))
        idx = np.arange(4 * e, 4 * e + 8)
        ix = np.ix_(idx, idx)
        S[ix] += section.EI * (Btt + Bpp)
        A[ix] += section.EI * (Btt - Bpp)
        B[ix] += section.EI * (Btp + Btp.T)
    return S, A, B


class StiffnessVariationOp:
    """Delta K(t) = c0(phi) S + c_c(phi) A + c_s(phi) B on some elements (asymmetry and breathing crack)."""

    #: frozen at the rest angle it is a constant stiffness: ``tangent_stiffness`` does not read q, and
    #: :func:`rest_equilibrium` calls it with None
    linear_at_rest = True

    def __init__(self, model, section, elements, coeffs, phase_deg, series=None):
        self.S, self.A, self.B = _global_curvature(model, section, elements)
        self.coeffs = coeffs       # phi -> (c0, cc, cs)
        self.series = series       # None, or n_max -> {k: (a_k, b_k, c_k)}: the exact Fourier series of coeffs
        self.beta = math.radians(phase_deg)

    def delta_K(self, t, speed):
        c0, cc, cs = self.coeffs(speed * t + self.beta)
        return c0 * self.S + cc * self.A + cs * self.B

    def basis_loads(self, model):
        """The variation applied to the static sag and to the static deflections under unit loads at the
        unbalances (the response it modulates), and, for a local variation (a crack), unit loads at its DOFs."""
        K0 = model.K0(0.0)
        base = [np.linalg.solve(K0, model.gravity_force((0.0, 0.0, -1.0)))]
        for ub in model.unbalances:
            for d in ("u", "w"):
                base.append(np.linalg.solve(K0, unit(model.n_dof, model.dof(ub.node, d))))
        out = [X @ v for X in (self.S, self.A, self.B) for v in base]
        rows = np.flatnonzero(np.abs(self.S).sum(axis=1) + np.abs(self.A).sum(axis=1))
        if rows.size <= 16:
            out += [unit(model.n_dof, i) for i in rows]
        return out

    def tangent_stiffness(self, q):
        """Stiffness at rest (rotor angle 0): Delta K(t = 0)."""
        return self.delta_K(0.0, 0.0)

    def restoring_force(self, q):
        return self.delta_K(0.0, 0.0) @ q

    def fourier(self, n_max: int = 4, n_samples: int = 64) -> dict:
        """Fourier coefficients of the variation: Delta K(t) = sum_k e^{i k phi} (a_k S + b_k A + c_k B) with
        phi = Omega t + beta; returns {k: (a_k, b_k, c_k)} for k = -n_max..n_max (exact for trigonometric
        coefficient functions of degree <= n_max when n_samples > 2 n_max). An op given its coefficients' series in
        closed form (a switching law, whose sampled FFT would alias) returns that instead."""
        if self.series is not None:
            return self.series(n_max)
        ph = 2 * np.pi * np.arange(n_samples) / n_samples
        C = np.array([self.coeffs(p) for p in ph])          # (ns, 3)
        F = np.fft.fft(C, axis=0) / n_samples                # F[k] multiplies e^{i k phi}
        return {k: tuple(F[k % n_samples]) for k in range(-n_max, n_max + 1)}

    def prepare(self, T, speed):
        S, A, B = project_matrix(T, self.S), project_matrix(T, self.A), project_matrix(T, self.B)
        r = S.shape[0]
        stack = np.vstack([S, A, B])
        coeffs, beta = self.coeffs, self.beta

        def fn(t, z, zd):
            c0, cc, cs = coeffs(speed * t + beta)
            y = (stack @ z).reshape(3, r)
            return -(c0 * y[0] + cc * y[1] + cs * y[2])
        return "state", fn


# ---- the effects frozen at rest (impact FRFs at zero speed) ------------------------------------------------------
def rest_equilibrium(model) -> np.ndarray:
    """Static equilibrium at rest (speed 0, rotor angle 0) with the state-dependent effects: K0 q = W + g(q).

    Effects linear in q (``linear_at_rest``) add their stiffness K_l; local nonlinear ones (``local_stiffness``:
    a cubic bearing) are solved on their few DOFs b by static condensation, exactly: with X = K_l^-1 [W, E_b]
    (one factorization), q = q_W + G f(u_b), where u_b solves u_b = q_W,b + G_b f(u_b) (Newton with the local
    tangent); the same equations as a Newton on every DOF, at a fraction of its cost (a 2 x 2 Newton instead of
    one n x n solve per iteration; the two agree to ~1e-11 of the sag). Any other effect: Newton on every DOF
    with the effects' tangent stiffness. Physical DOFs [m, rad].
    """
    K = model.K0(0.0)
    W = model.gravity_force()
    ops = [op for op in model.extra.get("effects", ()) if hasattr(op, "tangent_stiffness")]
    if not ops:
        return np.linalg.solve(K, W)
    linear = [op for op in ops if getattr(op, "linear_at_rest", False)]
    local = [op for op in ops if hasattr(op, "local_stiffness") and hasattr(op, "local_dofs")]
    if len(linear) + len(local) == len(ops):
        return _rest_condensed(K + sum(op.tangent_stiffness(None) for op in linear), W, local)
    q = np.linalg.solve(K, W)
    scale = max(np.max(np.abs(W)), 1e-30)
    for _ in range(50):
        Kt = K + sum(op.tangent_stiffness(q) for op in ops)
        r = K @ q + sum(op.restoring_force(q) for op in ops) - W
        if np.max(np.abs(r)) <= 1e-12 * scale:
            break
        q = q - np.linalg.solve(Kt, r)
    return q


def local_layout(local) -> tuple:
    """(idx, slices): the ``local_dofs`` of the local nonlinearities ``local`` one after the other, and each one's
    slice of them (the condensed rest equilibrium and the diagnosis' condensed harmonic balance)."""
    idx, slices = [], []
    for op in local:
        slices.append(slice(len(idx), len(idx) + len(op.local_dofs)))
        idx += list(op.local_dofs)
    return idx, slices


def _rest_condensed(Kl, W, local, tol: float = 1e-13, max_iter: int = 100) -> np.ndarray:
    """K_l q = W + f(q_b) with f the local forces on the DOFs b (see :func:`rest_equilibrium`)."""
    if not local:
        return np.linalg.solve(Kl, W)
    idx, slices = local_layout(local)
    parts = list(zip(local, slices))
    E = np.zeros((Kl.shape[0], len(idx)))
    E[idx, np.arange(len(idx))] = 1.0
    X = np.linalg.solve(Kl, np.column_stack([W, E]))
    qW, G = X[:, 0], X[:, 1:]
    qWb, Gb = qW[idx], G[idx]

    def force(ub):
        f = np.empty(len(idx))
        for op, sl in parts:
            f[sl] = op.local_force(ub[sl, None])[:, 0]
        return f

    ub = qWb.copy()
    scale = max(np.max(np.abs(qWb)), 1e-30)
    for _ in range(max_iter):
        R = ub - qWb - Gb @ force(ub)
        if np.max(np.abs(R)) <= tol * scale:
            break
        Kt = np.zeros((len(idx), len(idx)))
        for op, sl in parts:
            Kt[sl, sl] = op.local_stiffness(ub[sl])
        ub = ub - np.linalg.solve(np.eye(len(idx)) + Gb @ Kt, R)
    return qW + G @ force(ub)


def frozen_stiffness(model):
    """Delta K of the effects frozen at rest: the stiffness variation at the rest angle (asymmetry, crack) and the
    cubic bearing linearised about the static sag (k3 (3u^2 + w^2), k3 (u^2 + 3w^2), 2 k3 u w). None if no effect
    changes the stiffness. Forcing effects (bow, skew, misalignment) do not act at rest."""
    ops = [op for op in model.extra.get("effects", ()) if hasattr(op, "tangent_stiffness")]
    if not ops:
        return None
    q = rest_equilibrium(model)
    return sum(op.tangent_stiffness(q) for op in ops)
