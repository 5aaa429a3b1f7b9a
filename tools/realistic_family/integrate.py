"""Time integration of the realistic family's truth model: generalised-alpha (Chung & Hulbert 1993, J. Appl.
Mech. 60:371), implicit, second order, on the full-order model (no modal reduction), written here.

The project's stepper is an exact first-order-hold discretisation of a modally reduced state space; this is a
different scheme (Newmark family with controllable high-frequency dissipation, rho_inf = 0.9 by default), on
the full matrices. Linear terms at the run's mean speed are implicit; the small speed-drift terms
-(Omega(t) - Omega_mean)(G v + K_i x) are explicit (from the previous step); the crack's switching stiffness and
the cubic springs' departure from their linearisation is implicit by fixed-point iteration (``iterations``
corrections per step, each re-using the one LU factorisation); the crack's open stiffness is exactly implicit
(a rank-4 Woodbury update of the factorised matrix at the current crack direction), its switch decided at the
predicted mid-step curvature and re-decided once if the solved state disagrees.

Accuracy (linear, lightly damped): relative period error ~ (w h)^2 / 12 for a harmonic at w; with the default
h = 1/5000 s (the generator's) it is 3.6e-5 at 1X of 992 rpm and 3.2e-4 at 3X (checked against a frequency-domain solve in
tests/test_realistic_family_data.py).
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla


class SpeedProfile:
    """Omega(t) = Omega_mean + a sin(2 pi t / T + psi) [rad/s]; phi(t) = integral from 0 (phi(0) = 0)."""

    def __init__(self, mean_rpm, drift_rpm, period_s, psi_rad):
        self.om = mean_rpm * math.pi / 30.0
        self.a = drift_rpm * math.pi / 30.0
        self.T = period_s
        self.psi = psi_rad

    def omega(self, t):
        return self.om + self.a * np.sin(2 * math.pi * t / self.T + self.psi)

    def omega_dot(self, t):
        return self.a * (2 * math.pi / self.T) * np.cos(2 * math.pi * t / self.T + self.psi)

    def phi(self, t):
        k = 2 * math.pi / self.T
        return self.om * t + (self.a / k) * (math.cos(self.psi) - np.cos(k * t + self.psi))


def steady_initial_state(tm, sp: SpeedProfile):
    """Static equilibrium plus the steady response of the linearised model to the unbalance (1X), the couple
    (2X) and the ball-pass tones at the initial speed: starts the run close to its steady state."""
    x = tm.x_static.copy()
    v = np.zeros(tm.n)
    om = float(sp.omega(0.0))
    K = tm.K_lin() + om * tm.Ki
    C = tm.Dl + om * tm.G
    loads = [(1.0, om ** 2 * (tm.Q - 1j * tm.P), 0.0), (2.0, tm.Vc - 1j * tm.Vs, 0.0)]
    loads += [(c, vec.astype(complex), ph) for c, ph, vec in tm.tones]
    for order, F, ph in loads:
        if not np.any(F):
            continue
        w = order * om
        X = np.linalg.solve(K - w * w * tm.M + 1j * w * C, F) * np.exp(1j * ph)
        x += X.real
        v += (1j * w * X).real
    return x, v


def alpha_parameters(rho_inf):
    """(alpha_m, alpha_f, gamma, beta) of generalised-alpha for the spectral radius rho_inf at infinity."""
    am = (2 * rho_inf - 1) / (rho_inf + 1)
    af = rho_inf / (rho_inf + 1)
    return am, af, 0.5 - am + af, 0.25 * (1 - am + af) ** 2


def step_matrices(tm, om, h, rho_inf):
    """(M, K, C, S) at the mean speed ``om``: S = (1 - am) M + (1 - af) gamma h C + (1 - af) beta h^2 K."""
    am, af, ga, be = alpha_parameters(rho_inf)
    M, K = tm.M, tm.K_lin() + om * tm.Ki
    C = tm.Dl + om * tm.G
    return M, K, C, (1 - am) * M + (1 - af) * ga * h * C + (1 - af) * be * h * h * K


class CrackStep:
    """Solve of one generalised-alpha step with the crack: S a = r when closed, (S + U cK V) a = r + T^T Kp T x_pm
    when open (U = E T^T, V = T E^T, cK = -c Kp, c = (1 - alpha_f) beta h^2), by the Woodbury identity
    (S + U cK V)^-1 = S^-1 - S^-1 U cK (I + V S^-1 U cK)^-1 V S^-1 with S^-1 U = nx Zx + nz Zz precomputed.
    The open/closed state is decided at the predicted mid-step curvature and re-decided once from the solution."""

    def __init__(self, tm, solve, c):
        cr = tm.crack
        self.cd, self.Kp, self.gamma, self.solve, self.c = cr["dofs"], cr["Kp"], cr["gamma"], solve, c
        Tx, Tz = np.zeros((4, 8)), np.zeros((4, 8))
        for j, o in ((0, 0), (2, 4)):
            Tx[j, o], Tx[j + 1, o + 3] = 1.0, -1.0
            Tz[j, o + 1], Tz[j + 1, o + 2] = 1.0, 1.0
        E = np.zeros((tm.n, 8))
        E[self.cd, np.arange(8)] = 1.0
        self.Tx, self.Tz = Tx, Tz
        self.Zx, self.Zz = solve(E @ Tx.T), solve(E @ Tz.T)
        self.cK = -c * self.Kp

    def __call__(self, r, xpm, phi):
        cd, Kp, solve = self.cd, self.Kp, self.solve
        gam = phi + self.gamma
        nx, nz = math.sin(gam), math.cos(gam)
        T = nx * self.Tx + nz * self.Tz

        def curv(xx):
            v = T @ xx[cd]
            return v[3] - v[1]
        s_open = curv(xpm) < 0.0
        for _ in range(2):
            if s_open:
                rr = r.copy()
                rr[cd] += T.T @ (Kp @ (T @ xpm[cd]))
                y = solve(rr)
                Z = nx * self.Zx + nz * self.Zz
                VZ = T @ Z[cd]
                a1 = y - Z @ (self.cK @ np.linalg.solve(np.eye(4) + VZ @ self.cK, T @ y[cd]))
            else:
                a1 = solve(r)
            now = curv(xpm + self.c * a1) < 0.0
            if now == s_open:
                break
            s_open = now
        return a1


def integrate(tm, sp: SpeedProfile, t_end, *, h=1.0 / 8000, out_every=8, t_out=0.0, rho_inf=0.9,
              iterations=2):
    """Integrate from the steady initial state to ``t_end`` [s]; return (t, Y) of the probe DOFs sampled every
    ``out_every`` steps from ``t_out`` on (Y: dict name -> array)."""
    am, af, ga, be = alpha_parameters(rho_inf)
    om = sp.om
    M, K, C, S = step_matrices(tm, om, h, rho_inf)
    lu = sla.lu_factor(S, check_finite=False)

    def solve(r):
        return sla.lu_solve(lu, r, check_finite=False)
    G, Ki, W = tm.G, tm.Ki, tm.W
    P, Q, Vc, Vs = tm.P, tm.Q, tm.Vc, tm.Vs
    tones = tm.tones
    x, v = steady_initial_state(tm, sp)

    def force(t, xx, vv):
        phi = float(sp.phi(t))
        o, od = float(sp.omega(t)), float(sp.omega_dot(t))
        s, c = math.sin(phi), math.cos(phi)
        f = W + (o * o * s - od * c) * P + (o * o * c + od * s) * Q
        if Vc.any() or Vs.any():
            f = f + math.cos(2 * phi) * Vc + math.sin(2 * phi) * Vs
        for order, ph, vec in tones:
            f = f + math.cos(order * phi + ph) * vec
        d = o - om
        if d != 0.0:
            f = f - d * (G @ vv + Ki @ xx)
        return f, phi

    def nl(xx):
        g = np.zeros_like(xx)
        for i, val in tm.cubic_force(xx):
            g[i] += val
        return g

    cr = tm.crack
    if cr is not None:
        crack_solve = CrackStep(tm, solve, (1 - af) * be * h * h)
    f0, phi0 = force(0.0, x, v)
    g0 = nl(x) if tm.cubic else 0.0
    if cr is not None:
        g0 = g0 + (np.zeros(tm.n) if tm.crack_force(x, phi0) is None else
                   np.bincount(cr["dofs"], tm.crack_force(x, phi0)[1], minlength=tm.n))
    a = np.linalg.solve(M, f0 + g0 - C @ v - K @ x)
    n = round(t_end / h)
    rows = np.array(list(tm.sensor_dofs.values()))
    k0 = math.ceil(t_out / h - 1e-9)
    k0 += (-k0) % out_every
    ks = list(range(k0, n + 1, out_every))
    Y = np.empty((len(ks), rows.size))
    j = 0
    if ks and ks[0] == 0:
        Y[0] = x[rows]
        j = 1
    c2 = (1 - af) * be * h * h
    for k in range(1, n + 1):
        tm_ = (k - af) * h
        xp = x + h * v + (h * h * (0.5 - be)) * a
        vp = v + (h * (1 - ga)) * a
        f, phi = force(tm_, x, v)
        xpm = (1 - af) * xp + af * x
        r0 = f - M @ (am * a) - C @ ((1 - af) * vp + af * v) - K @ xpm
        sol = (lambda r, xpm=xpm, phi=phi: crack_solve(r, xpm, phi)) if cr is not None else solve
        if tm.cubic:
            a1 = sol(r0 + nl(xpm))
            for _ in range(iterations):
                a1 = sol(r0 + nl(xpm + c2 * a1))
        else:
            a1 = sol(r0)
        x = xp + (be * h * h) * a1
        v = vp + (ga * h) * a1
        a = a1
        if j < len(ks) and k == ks[j]:
            Y[j] = x[rows]
            j += 1
    t = np.array(ks) * h
    return t, {name: Y[:, i] for i, name in enumerate(tm.sensor_dofs)}
