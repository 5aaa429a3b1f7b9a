"""Time-domain operators of the forcing / time-varying / nonlinear effects (pipeline: assembly -> **effect
operators** -> solvers). Formulas in :mod:`rotor_model.effects`.

Each operator is built once from the assembled model and offers ``prepare(T, speed)``, returning
``(kind, fn)`` with ``kind`` 'forcing' (``fn(t) -> generalised force``) or 'state' (``fn(t, z, zd) -> force``),
in the coordinates of the basis ``T`` (None: physical). The stepper adds forcing terms to the load and iterates
state terms with the onboard terms in its predictor-corrector.
"""
from __future__ import annotations

import math

import numpy as np

from .elements import shape_functions


def _unit(n, i):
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


def _proj(T, v):
    return v if T is None else T.T @ v


def _projm(T, A):
    return A if T is None else T.T @ A @ T


def _rotating(v_sin, v_cos, speed, beta, order=1):
    """Forcing fn(t) = sin(n phi) v_sin + cos(n phi) v_cos with phi = speed t + beta (n = ``order``)."""
    def fn(t):
        ph = order * speed * t + beta
        return math.sin(ph) * v_sin + math.cos(ph) * v_cos
    return fn


def curvature_matrices(L: float, phi: float):
    """B_tt, B_pp, B_tp = int N'^T N' dy of the section rotations theta, psi over an element (8x8).

    N_theta, N_psi are quadratic in xi, so central differences of the shape functions are exact up to round-off
    and 3-point Gauss quadrature integrates the products exactly.
    """
    gx, gw = np.polynomial.legendre.leggauss(3)
    h = 1e-4
    Btt = np.zeros((8, 8)); Bpp = np.zeros((8, 8)); Btp = np.zeros((8, 8))
    for x, w in zip(gx, gw):
        xi = 0.5 * (x + 1)
        _, _, tp, pp = shape_functions(xi + h, L, phi)
        _, _, tm, pm = shape_functions(xi - h, L, phi)
        dt = (tp - tm) / (2 * h * L)
        dp = (pp - pm) / (2 * h * L)
        ww = 0.5 * w * L
        Btt += ww * np.outer(dt, dt)
        Bpp += ww * np.outer(dp, dp)
        Btp += ww * np.outer(dt, dp)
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


class ShaftBowOp:
    def __init__(self, model, effect, length):
        n = model.n_dof
        P = np.zeros(n); Q = np.zeros(n)
        a = effect.amplitude
        y = model.y
        b = np.sin(np.pi * y / length)
        db = np.pi / length * np.cos(np.pi * y / length)
        P[0:model.n_shaft_dof:4] = a * b           # u = a b sin(phi)
        P[3:model.n_shaft_dof:4] = -a * db         # psi = -du/dy
        Q[1:model.n_shaft_dof:4] = a * b           # w = a b cos(phi)
        Q[2:model.n_shaft_dof:4] = a * db          # theta = dw/dy
        self.model, self.P, self.Q = model, P, Q
        self.beta = math.radians(effect.phase_deg)

    def bow(self, t, speed):
        """The bow shape q_b(t) [m, rad] (physical)."""
        ph = speed * t + self.beta
        return math.sin(ph) * self.P + math.cos(ph) * self.Q

    def _vectors(self, speed):
        m = self.model
        K = m.Ks + speed * m.Ki
        return K @ self.P - speed * (m.Di @ self.Q), K @ self.Q + speed * (m.Di @ self.P)

    def prepare(self, T, speed):
        As, Bc = self._vectors(speed)
        return "forcing", _rotating(_proj(T, As), _proj(T, Bc), speed, self.beta)

    def basis_loads(self, model):
        """Load vectors whose static deflections a reduced basis needs to represent this effect."""
        m = self.model
        return [m.Ks @ self.P, m.Ks @ self.Q, m.Ki @ self.P, m.Ki @ self.Q, m.Di @ self.P, m.Di @ self.Q]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        As, Bc = self._vectors(speed)
        return 1, (Bc - 1j * As) * np.exp(1j * self.beta)


class DiskSkewOp:
    def __init__(self, model, effect, disk_node, Id, Ip):
        self.i_t, self.i_p = model.dof(disk_node, "theta"), model.dof(disk_node, "psi")
        self.amp = (Id - Ip) * effect.angle
        self.beta = math.radians(effect.phase_deg)
        self.n = model.n_dof

    def prepare(self, T, speed):
        vc = np.zeros(self.n); vs = np.zeros(self.n)
        vc[self.i_t] = self.amp * speed ** 2          # theta: cos(phi)
        vs[self.i_p] = -self.amp * speed ** 2         # psi: -sin(phi)
        return "forcing", _rotating(_proj(T, vs), _proj(T, vc), speed, self.beta)

    def basis_loads(self, model):
        return [_unit(self.n, self.i_t), _unit(self.n, self.i_p)]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        V = np.zeros(self.n, complex)
        V[self.i_t] = self.amp * speed ** 2
        V[self.i_p] = 1j * self.amp * speed ** 2      # Re(i e^{i phi}) = -sin(phi)
        return 1, V * np.exp(1j * self.beta)


class StiffnessVariationOp:
    """Delta K(t) = c0(phi) S + c_c(phi) A + c_s(phi) B on some elements (asymmetry and breathing crack)."""

    def __init__(self, model, section, elements, coeffs, phase_deg):
        self.S, self.A, self.B = _global_curvature(model, section, elements)
        self.coeffs = coeffs       # phi -> (c0, cc, cs)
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
                base.append(np.linalg.solve(K0, _unit(model.n_dof, model.dof(ub.node, d))))
        out = [X @ v for X in (self.S, self.A, self.B) for v in base]
        rows = np.flatnonzero(np.abs(self.S).sum(axis=1) + np.abs(self.A).sum(axis=1))
        if rows.size <= 16:
            out += [_unit(model.n_dof, i) for i in rows]
        return out

    def tangent_stiffness(self, q):
        """Stiffness at rest (rotor angle 0): Delta K(t = 0)."""
        return self.delta_K(0.0, 0.0)

    def restoring_force(self, q):
        return self.delta_K(0.0, 0.0) @ q

    def fourier(self, n_max: int = 4, n_samples: int = 64) -> dict:
        """Fourier coefficients of the variation: Delta K(t) = sum_k e^{i k phi} (a_k S + b_k A + c_k B) with
        phi = Omega t + beta; returns {k: (a_k, b_k, c_k)} for k = -n_max..n_max (exact for trigonometric
        coefficient functions of degree <= n_max when n_samples > 2 n_max)."""
        ph = 2 * np.pi * np.arange(n_samples) / n_samples
        C = np.array([self.coeffs(p) for p in ph])          # (ns, 3)
        F = np.fft.fft(C, axis=0) / n_samples                # F[k] multiplies e^{i k phi}
        return {k: tuple(F[k % n_samples]) for k in range(-n_max, n_max + 1)}

    def prepare(self, T, speed):
        S, A, B = _projm(T, self.S), _projm(T, self.A), _projm(T, self.B)
        r = S.shape[0]
        stack = np.vstack([S, A, B])
        coeffs, beta = self.coeffs, self.beta

        def fn(t, z, zd):
            c0, cc, cs = coeffs(speed * t + beta)
            y = (stack @ z).reshape(3, r)
            return -(c0 * y[0] + cc * y[1] + cs * y[2])
        return "state", fn


def asymmetry_op(model, section, effect):
    eps = effect.ratio
    return StiffnessVariationOp(model, section, range(model.n_nodes - 1),
                                lambda ph: (0.0, eps * math.cos(2 * ph), -eps * math.sin(2 * ph)), effect.phase_deg)


def crack_op(model, section, effect, sag_sign):
    """Breathing (Mayes & Davies): open fraction f = (1 - s cos phi)/2 with s the sign of the static curvature
    (s = +1: sagging, bottom fibres in tension, the crack opens when it is at the bottom, phi = 180 deg)."""
    kap = effect.depth

    def coeffs(ph):
        f = 0.5 * (1.0 - sag_sign * math.cos(ph))
        c = -0.5 * kap * f
        return c, c * math.cos(2 * ph), -c * math.sin(2 * ph)
    return StiffnessVariationOp(model, section, [effect.element - 1], coeffs, effect.phase_deg)


class CubicBearingOp:
    def __init__(self, model, effect, node):
        self.iu, self.iw = model.dof(node, "u"), model.dof(node, "w")
        self.k3 = effect.k3
        self.n = model.n_dof

    def basis_loads(self, model):
        return [_unit(self.n, self.iu), _unit(self.n, self.iw)]

    def restoring_force(self, q):
        """k3 (u^2 + w^2) (u, w) on the bearing DOFs (the force on the shaft is minus this)."""
        f = np.zeros(self.n)
        u, w = q[self.iu], q[self.iw]
        r2 = u * u + w * w
        f[self.iu], f[self.iw] = self.k3 * r2 * u, self.k3 * r2 * w
        return f

    def tangent_stiffness(self, q):
        """d(restoring force)/dq: k3 [[3u^2 + w^2, 2uw], [2uw, u^2 + 3w^2]] on (u, w)."""
        Kt = np.zeros((self.n, self.n))
        u, w = q[self.iu], q[self.iw]
        iu, iw = self.iu, self.iw
        Kt[iu, iu] = self.k3 * (3 * u * u + w * w)
        Kt[iw, iw] = self.k3 * (u * u + 3 * w * w)
        Kt[iu, iw] = Kt[iw, iu] = 2 * self.k3 * u * w
        return Kt

    def prepare(self, T, speed):
        rows = [self.iu, self.iw]
        C = np.eye(self.n)[rows] if T is None else T[rows]
        k3 = self.k3

        def fn(t, z, zd):
            u, w = C @ z
            r2 = u * u + w * w
            return -k3 * r2 * (C[0] * u + C[1] * w)
        return "state", fn


class MisalignmentOp:
    def __init__(self, model, effect):
        v = np.zeros(model.n_dof)
        a = math.radians(effect.angle_deg)
        v[model.dof(effect.node, "u")] = effect.force * math.sin(a)
        v[model.dof(effect.node, "w")] = effect.force * math.cos(a)
        self.v = v
        self.beta = math.radians(effect.phase_deg)

    def prepare(self, T, speed):
        v = _proj(T, self.v)
        return "forcing", _rotating(np.zeros_like(v), v, speed, self.beta, order=2)

    def basis_loads(self, model):
        return [self.v]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        return 2, self.v * np.exp(1j * self.beta)


# ---- the effects frozen at rest (impact FRFs at zero speed) ------------------------------------------------------
def rest_equilibrium(model) -> np.ndarray:
    """Static equilibrium at rest (speed 0, rotor angle 0) with the state-dependent effects: K0 q = W + g(q).

    Newton with the effects' tangent stiffness; linear effects converge in one step. Physical DOFs [m, rad].
    """
    K = model.K0(0.0)
    W = model.gravity_force()
    q = np.linalg.solve(K, W)
    ops = [op for op in model.extra.get("effects", ()) if hasattr(op, "tangent_stiffness")]
    if not ops:
        return q
    scale = max(np.max(np.abs(W)), 1e-30)
    for _ in range(50):
        Kt = K + sum(op.tangent_stiffness(q) for op in ops)
        r = K @ q + sum(op.restoring_force(q) for op in ops) - W
        if np.max(np.abs(r)) <= 1e-12 * scale:
            break
        q = q - np.linalg.solve(Kt, r)
    return q


def frozen_stiffness(model):
    """Delta K of the effects frozen at rest: the stiffness variation at the rest angle (asymmetry, crack) and the
    cubic bearing linearised about the static sag (k3 (3u^2 + w^2), k3 (u^2 + 3w^2), 2 k3 u w). None if no effect
    changes the stiffness. Forcing effects (bow, skew, misalignment) do not act at rest."""
    ops = [op for op in model.extra.get("effects", ()) if hasattr(op, "tangent_stiffness")]
    if not ops:
        return None
    q = rest_equilibrium(model)
    return sum(op.tangent_stiffness(q) for op in ops)
