"""Periodic steady state by harmonic balance (fixed base, constant speed).

    q(t) = Q_0 + sum_{n=1..N} Re(Q_n e^{i n Omega t})

The residual M q'' + C0 q' + K0 q - g(t, q, q') is sampled at ``n_samples`` points of one revolution, with g the
stepper's own right-hand side (gravity, unbalance and every effect of :mod:`rotor_model.effects`: forcing,
time-varying stiffness, nonlinear bearing), and projected on the harmonics (alternating frequency-time scheme).
Newton's method with a Jacobian by finite differences of the state-dependent part and the exact linear part;
one iteration is exact when the model is linear in q (LTI or parametric). The diagnosis uses this instead of
long time integrations; the tests compare it with the time stepper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError
from .stepper import Stepper


@dataclass(frozen=True, eq=False)
class HarmonicResult:
    speed: float
    harmonics: np.ndarray        #: (N + 1, n_dof) complex physical amplitudes; row 0 is the mean
    at_sensors: dict             #: sensor -> complex array (N + 1,)
    iterations: int
    residual: float


def periodic_response(model, speed: float, *, harmonics: int = 3, reduction: float | None = 1000.0,
                      n_samples: int | None = None, tol: float = 1e-10, max_iter: int = 20) -> HarmonicResult:
    if not speed > 0:
        raise AnalysisError(f"speed: expected a value > 0 rad/s for a periodic steady state, got {speed!r}")
    N = int(harmonics)
    ns = n_samples or max(8 * N + 8, 32)
    st = Stepper(model, speed, reduction=reduction, unbalance=True)
    r = st.r
    t = np.arange(ns) / ns * 2 * np.pi / speed
    E = np.exp(1j * speed * np.outer(np.arange(N + 1), t))          # (N+1, ns)
    nw = speed * np.arange(N + 1)
    u0 = np.zeros(18)
    blocks = [st.Kr - w * w * st.Mr + 1j * w * st.Cr for w in nw]

    def unpack(x):
        Q = np.zeros((N + 1, r), complex)
        Q[0] = x[:r]
        Q[1:] = (x[r:r + N * r] + 1j * x[r + N * r:]).reshape(N, r)
        return Q

    def pack(Q):
        return np.concatenate([Q[0].real, Q[1:].real.ravel(), Q[1:].imag.ravel()])

    def time_signals(Q):
        q = Q[0].real[None, :] + np.real(Q[1:].T @ E[1:]).T        # (ns, r)
        qd = np.real((Q[1:] * (1j * nw[1:, None])).T @ E[1:]).T
        return q, qd

    def g_harm(Q):
        q, qd = time_signals(Q)
        g = np.array([st.rhs(tj, u0, np.concatenate([q[j], qd[j]])) for j, tj in enumerate(t)])
        G = np.empty((N + 1, r), complex)
        G[0] = g.mean(axis=0)
        G[1:] = 2.0 / ns * (np.conj(E[1:]) @ g)
        return G

    def residual(x):
        Q = unpack(x)
        G = g_harm(Q)
        R = np.array([blocks[n] @ Q[n] for n in range(N + 1)]) - G
        R[0] = R[0].real
        return pack(R)

    x = np.zeros(r * (2 * N + 1))
    scale = None
    it = 0
    for it in range(1, max_iter + 1):
        R0 = residual(x)
        if scale is None:
            scale = max(np.max(np.abs(R0)), 1e-30)
        if np.max(np.abs(R0)) <= tol * scale:
            break
        # Jacobian: exact linear blocks minus finite differences of the state-dependent right-hand side
        J = np.empty((x.size, x.size))
        h = 1e-6 * max(np.max(np.abs(x)), 1e-6)
        for j in range(x.size):
            e = np.zeros(x.size); e[j] = h
            J[:, j] = (residual(x + e) - residual(x - e)) / (2 * h)
        x = x - np.linalg.solve(J, R0)
    Q = unpack(x)
    Qp = Q if st.T is None else Q @ st.T.T
    sens = {name: Qp[:, i] for name, i in model.sensors}
    return HarmonicResult(float(speed), Qp, sens, it, float(np.max(np.abs(residual(x))) / scale))
