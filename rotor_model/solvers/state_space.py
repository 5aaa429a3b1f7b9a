"""The one first-order form of M q'' + C q' + K q = f: its state matrix, modal decomposition and discretisation.

x = [q; q'],  x' = A x + B f,  A = [[0, I], [-M^-1 K, -M^-1 C]],  B = [0; M^-1]   (physics.md 7.2-7.3).

Used by the frequency solvers (modes, stability), the stepper (discretisation, stability warning), updating and
diagnosis (modal FRFs).
"""
from __future__ import annotations

import math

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


#: the load nodes of a step (fractions of it): the loads are integrated as the cubic through their values there
LOAD_NODES = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)


def load_curvature(A, B, h: float) -> np.ndarray:
    """What integrating the loads exactly as the cubic through their values at :data:`LOAD_NODES` adds to the
    first-order hold of :func:`foh_discretization`, over a step h: Q (4, n, m) such that

        x1 = Phi x0 + (Gamma1 - Gamma2) f0 + Gamma2 f1 + sum_i Q[i] f(t0 + LOAD_NODES[i] h).

    The moments P_k = int_0^h e^{A (h - s)} B (s/h)^k ds (k = 0..3) come from one augmented exponential (Van Loan,
    a chain of three identity blocks: block k of its top row is P_k / k!); the cubic's Lagrange weights turn them
    into node weights L_i, and Q = L - (the hold's weights Gamma1 - Gamma2 at node 0 and Gamma2 at node 3).
    sum_i Q[i] = 0 and sum_i s_i Q[i] = 0: loads constant or linear over the step get nothing added."""
    n, m = B.shape
    E = np.zeros((n + 4 * m, n + 4 * m))
    E[:n, :n] = A * h
    E[:n, n:n + m] = B * h
    for k in range(3):
        E[n + k * m:n + (k + 1) * m, n + (k + 1) * m:n + (k + 2) * m] = np.eye(m)
    X = sla.expm(E)
    P = [X[:n, n + k * m:n + (k + 1) * m] * math.factorial(k) for k in range(4)]
    s = np.array(LOAD_NODES)
    C = np.linalg.inv(s[:, None] ** np.arange(4)[None, :])      # monomial coefficients of the Lagrange basis
    L = [sum(C[k, i] * P[k] for k in range(4)) for i in range(4)]
    L[0] = L[0] - (P[0] - P[1])
    L[3] = L[3] - P[1]
    return np.ascontiguousarray(np.array(L))
