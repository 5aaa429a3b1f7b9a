"""The one first-order form of M q'' + C q' + K q = f: its state matrix, modal decomposition and discretisation.

x = [q; q'],  x' = A x + B f,  A = [[0, I], [-M^-1 K, -M^-1 C]],  B = [0; M^-1]   (physics.md 7.2-7.3).

Used by the frequency solvers (modes, stability), the stepper (discretisation, stability warning), updating and
diagnosis (modal FRFs).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse.linalg as spla


def state_matrix(M, K, C, Minv=None) -> np.ndarray:
    """A of x' = A x (2n x 2n)."""
    n = M.shape[0]
    Minv = np.linalg.inv(M) if Minv is None else Minv
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ K
    A[n:, n:] = -Minv @ C
    return A


def input_matrix(Minv, loads=None) -> np.ndarray:
    """B of x' = A x + B f (2n x n), or B loads^T (2n x m) for forces f = loads^T c (loads: m x n)."""
    n = Minv.shape[0]
    Bq = Minv if loads is None else Minv @ np.asarray(loads).T
    return np.vstack([np.zeros((n, Bq.shape[1])), Bq])


def eigenvalues(M, K, C) -> np.ndarray:
    """Eigenvalues of A (no vectors)."""
    return np.linalg.eigvals(state_matrix(M, K, C))


def modes(M, K, C):
    """Eigenvalues lam (2n) and the displacement parts of the right eigenvectors of A (n x 2n)."""
    lam, V = np.linalg.eig(state_matrix(M, K, C))
    return lam, V[:M.shape[0]]


def lowest_modes(M, K, C, k: int):
    """The ``k`` eigenvalues of A of smallest modulus and the displacement parts of their right eigenvectors
    (n x k), by ARPACK (implicitly restarted Arnoldi) in shift-invert mode about 0, without forming A:
    A^-1 = [[-K^-1 C, -K^-1 M], [I, 0]], one LU of K reused for every product.

    ``tol=0`` asks ARPACK for machine precision on the Ritz values of A^-1, a fixed start vector makes the run
    deterministic. The problem is solved in the coordinates q = S p, S = diag(K)^-1/2 (same eigenvalues; the
    returned vectors are mapped back), where K is far better conditioned (1.5e5 against 1e12 on the default
    rig), so that the products with K^-1 lose little. Raises ValueError when K is singular (a free rotor: use :func:`modes`)."""
    n = M.shape[0]
    if not 1 <= k < 2 * n - 1:
        raise ValueError(f"k: expected 1 <= k < {2 * n - 1}, got {k}")
    d = np.abs(np.diag(K))
    s = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    M, K, C = (X * s[:, None] * s[None, :] for X in (M, K, C))      # symmetric diagonal scaling: cond(K) drops
    lu, piv = sla.lu_factor(K, check_finite=False)
    if not np.all(np.isfinite(lu)) or np.min(np.abs(np.diag(lu))) <= 1e-14 * np.max(np.abs(np.diag(lu))):
        raise ValueError("K: singular (a free rotor has a zero eigenvalue; shift-invert about 0 needs K^-1)")
    getrs = sla.lapack.dgetrs
    Mc, Cc = np.asarray(M, dtype=float), np.asarray(C, dtype=float)

    def matvec(x):
        x = np.asarray(x, dtype=float).ravel()
        y = np.empty(2 * n)
        b, info = getrs(lu, piv, Cc @ x[:n] + Mc @ x[n:])
        y[:n] = -b
        y[n:] = x[:n]
        return y

    op = spla.LinearOperator((2 * n, 2 * n), matvec=matvec, dtype=float)
    theta, V = spla.eigs(op, k=k, which="LM", v0=np.ones(2 * n), tol=0)
    return 1.0 / theta, V[:n] * s[:, None]


def modal_decomposition(M, K, C):
    """Diagonalisation of the full first-order system: lam, V, V^-1 (of A itself) and M^-1."""
    Minv = np.linalg.inv(M)
    lam, V = np.linalg.eig(state_matrix(M, K, C, Minv))
    return lam, V, np.linalg.inv(V), Minv


def foh_discretization(A, B, h: float):
    """Exact first-order-hold discretisation of x' = A x + B f over a step h:
    x1 = Phi x0 + (Gamma1 - Gamma2) f0 + Gamma2 f1, from one augmented exponential (Van Loan).

    Returns (Phi, Gamma1 - Gamma2, Gamma2)."""
    n, m = B.shape
    E = np.zeros((n + 2 * m, n + 2 * m))
    E[:n, :n] = A * h
    E[:n, n:n + m] = B * h
    E[n:n + m, n + m:] = np.eye(m)
    X = sla.expm(E)
    Phi, G1, G2 = X[:n, :n], X[:n, n:n + m], X[:n, n + m:]
    return np.ascontiguousarray(Phi), G1 - G2, np.ascontiguousarray(G2)
