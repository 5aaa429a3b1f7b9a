"""The one reduced (Ritz) basis of the package: the stepper, updating and diagnosis all reduce with it.

T = Rayleigh-Ritz on span{undamped modes of (K, M) below f_max, static corrections K^-1 f of the load patterns f}
(physics.md 7.3). The static vectors are made M-orthogonal to the modes, scaled to unit norm (so that the rank
test compares directions, not load magnitudes), and those that are dependent to ``RANK_TOL`` relative (pivoted QR)
are dropped. The columns of T are the M-orthonormal eigenvectors of the reduced (K, M) pair, in ascending order.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

#: relative size of a pivoted-QR diagonal below which a static-correction vector counts as dependent
RANK_TOL = 1e-8


def unit_loads(n_dof: int, dofs) -> np.ndarray:
    """Columns e_i (n_dof x len) for the sorted, distinct ``dofs``."""
    dofs = sorted(set(int(i) for i in dofs))
    E = np.zeros((n_dof, len(dofs)))
    E[dofs, np.arange(len(dofs))] = 1.0
    return E


def ritz_basis(M, K, loads, f_max_hz: float = 1000.0, *, rank_tol: float = RANK_TOL) -> np.ndarray:
    """Ritz basis T (n x r) of the symmetric pair (K, M) for the load patterns ``loads`` (n x m, or a list of
    vectors and matrices; complex ones count with their real and imaginary parts)."""
    K = 0.5 * (K + K.T)
    n = K.shape[0]
    cols = []
    for v in (loads if isinstance(loads, (list, tuple)) else [loads]):
        v = np.asarray(v)
        cols.append(np.real(v).reshape(n, -1))
        if np.iscomplexobj(v):
            cols.append(np.imag(v).reshape(n, -1))
    w2, V = sla.eigh(K, M)          # all modes: the divide-and-conquer vectors are more accurate than a subset's
    V = V[:, w2 < (2 * np.pi * f_max_hz) ** 2]
    E = np.hstack(cols) if cols else np.zeros((n, 0))
    E = E[:, np.linalg.norm(E, axis=0) > 0]
    span = V
    if E.shape[1]:
        S = np.linalg.solve(K, E)
        S -= V @ (V.T @ (M @ S))
        S /= np.maximum(np.linalg.norm(S, axis=0), 1e-300)
        Q, R, _ = sla.qr(S, mode="economic", pivoting=True)
        d = np.abs(np.diag(R))
        rank = int(np.sum(d > rank_tol * d[0])) if d.size and d[0] > 0 else 0
        span = np.hstack([V, Q[:, :rank]])
    Kr, Mr = span.T @ K @ span, span.T @ M @ span
    _, W = sla.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    return span @ W
