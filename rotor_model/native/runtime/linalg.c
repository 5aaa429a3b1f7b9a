/* Dense linear algebra of the native FMU runtime (included by fmu_runtime.c; one translation unit).
 *
 * - lu_solve: Gaussian elimination with partial pivoting, several right-hand sides (static equilibrium, Pade
 *   denominator);
 * - expm_pade13: matrix exponential by scaling and squaring with the [13/13] Pade approximant
 *   (N. J. Higham, "The scaling and squaring method for the matrix exponential revisited", SIAM J. Matrix
 *   Anal. Appl. 26 (2005) 1179-1193, Algorithm 2.3 with theta_13 = 5.371920351148152), used for the exact
 *   first-order-hold discretisation of a substep other than the exported dt_internal;
 * - balance: diagonal similarity by powers of 2 (exact; Parlett and Reinsch, Numer. Math. 13 (1969) 293-304):
 *   the augmented matrix of the rotor is badly scaled (1-norm ~1e6 at 1 ms, ~1e4 balanced), and squaring it
 *   20 times instead of 11 costs 1e-6 of Phi; balanced, the result agrees with scipy.linalg.expm to ~1e-13;
 * - foh_discretize: the augmented-matrix construction of rotor_model.solvers.stepper.Stepper.discretization.
 * - load_curvature: the same for the loads' curvature term (rotor_model.solvers.state_space.load_curvature).
 * Row-major doubles. Work memory comes from the caller (no allocation here).
 */
#include <math.h>
#include <string.h>

/* Solve A X = B in place: A (n x n) is overwritten by its LU factors, B (n x m) by X. Returns 0, or -1 when a
 * pivot is zero or not finite (singular or non-finite matrix). */
static int lu_solve(int n, double *A, double *B, int m)
{
    for (int k = 0; k < n; k++) {
        int p = k;
        double best = fabs(A[(size_t)k * n + k]);
        for (int i = k + 1; i < n; i++) {
            double v = fabs(A[(size_t)i * n + k]);
            if (v > best) { best = v; p = i; }
        }
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                double t = A[(size_t)k * n + j]; A[(size_t)k * n + j] = A[(size_t)p * n + j]; A[(size_t)p * n + j] = t;
            }
            for (int j = 0; j < m; j++) {
                double t = B[(size_t)k * m + j]; B[(size_t)k * m + j] = B[(size_t)p * m + j]; B[(size_t)p * m + j] = t;
            }
        }
        const double piv = A[(size_t)k * n + k];
        for (int i = k + 1; i < n; i++) {
            double l = A[(size_t)i * n + k] / piv;
            if (l == 0.0) continue;
            A[(size_t)i * n + k] = l;
            for (int j = k + 1; j < n; j++) A[(size_t)i * n + j] -= l * A[(size_t)k * n + j];
            for (int j = 0; j < m; j++) B[(size_t)i * m + j] -= l * B[(size_t)k * m + j];
        }
    }
    for (int k = n - 1; k >= 0; k--) {
        const double piv = A[(size_t)k * n + k];
        for (int j = 0; j < m; j++) {
            double s = B[(size_t)k * m + j];
            for (int i = k + 1; i < n; i++) s -= A[(size_t)k * n + i] * B[(size_t)i * m + j];
            B[(size_t)k * m + j] = s / piv;
        }
    }
    return 0;
}

/* C = A B, all n x n (C distinct from A and B) */
static void matmul(int n, const double *A, const double *B, double *C)
{
    for (int i = 0; i < n; i++) {
        double *c = C + (size_t)i * n;
        for (int j = 0; j < n; j++) c[j] = 0.0;
        for (int k = 0; k < n; k++) {
            const double a = A[(size_t)i * n + k];
            if (a == 0.0) continue;
            const double *b = B + (size_t)k * n;
            for (int j = 0; j < n; j++) c[j] += a * b[j];
        }
    }
}

/* E -> D^-1 E D with D = diag(d), d_i powers of 2, so that row and column 1-norms are about equal */
static void balance(int n, double *E, double *d)
{
    for (int i = 0; i < n; i++) d[i] = 1.0;
    for (int sweep = 0, done = 0; !done && sweep < 100; sweep++) {
        done = 1;
        for (int i = 0; i < n; i++) {
            double c = 0.0, r = 0.0;
            for (int j = 0; j < n; j++)
                if (j != i) { c += fabs(E[(size_t)j * n + i]); r += fabs(E[(size_t)i * n + j]); }
            if (c == 0.0 || r == 0.0) continue;
            double g = r / 2.0, f = 1.0;
            const double s = c + r;
            while (c < g) { f *= 2.0; c *= 4.0; }
            g = r * 2.0;
            while (c > g) { f /= 2.0; c /= 4.0; }
            if ((c + r) / f < 0.95 * s) {
                done = 0;
                d[i] *= f;
                for (int j = 0; j < n; j++) E[(size_t)i * n + j] /= f;
                for (int j = 0; j < n; j++) E[(size_t)j * n + i] *= f;
            }
        }
    }
}

/* X = exp(E), E and X n x n; work: 7 n^2 doubles. E is scaled in place. Returns 0 or -1 (not finite). */
static int expm_pade13(int n, double *E, double *X, double *work)
{
    static const double b[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                 1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
    const size_t nn = (size_t)n * n;
    double *A2 = work, *A4 = A2 + nn, *A6 = A4 + nn, *U = A6 + nn, *V = U + nn, *T = V + nn, *P = T + nn;
    double norm = 0.0;                       /* 1-norm: largest column sum */
    for (int j = 0; j < n; j++) {
        double s = 0.0;
        for (int i = 0; i < n; i++) s += fabs(E[(size_t)i * n + j]);
        if (s > norm) norm = s;
    }
    if (!isfinite(norm)) return -1;
    int s = 0;
    if (norm > 5.371920351148152) s = (int)ceil(log2(norm / 5.371920351148152));
    if (s > 0) {
        const double f = ldexp(1.0, -s);
        for (size_t i = 0; i < nn; i++) E[i] *= f;
    }
    matmul(n, E, E, A2);
    matmul(n, A2, A2, A4);
    matmul(n, A4, A2, A6);
    for (size_t i = 0; i < nn; i++) T[i] = b[13] * A6[i] + b[11] * A4[i] + b[9] * A2[i];
    matmul(n, A6, T, P);
    for (size_t i = 0; i < nn; i++) P[i] += b[7] * A6[i] + b[5] * A4[i] + b[3] * A2[i];
    for (int i = 0; i < n; i++) P[(size_t)i * n + i] += b[1];
    matmul(n, E, P, U);
    for (size_t i = 0; i < nn; i++) T[i] = b[12] * A6[i] + b[10] * A4[i] + b[8] * A2[i];
    matmul(n, A6, T, V);
    for (size_t i = 0; i < nn; i++) V[i] += b[6] * A6[i] + b[4] * A4[i] + b[2] * A2[i];
    for (int i = 0; i < n; i++) V[(size_t)i * n + i] += b[0];
    for (size_t i = 0; i < nn; i++) { T[i] = V[i] - U[i]; X[i] = V[i] + U[i]; }
    if (lu_solve(n, T, X, n) != 0) return -1;
    for (int k = 0; k < s; k++) {
        matmul(n, X, X, T);
        memcpy(X, T, nn * sizeof(double));
    }
    return 0;
}

/* exp(h [[A, [0; Minv], 0 .. 0], [0, 0, I, ..], ..]) for a chain of `chain` identity blocks after the input
 * block (the Van Loan matrix of the polynomial-hold integrals): X (N x N, N = 2r + (chain + 1) r), balanced and
 * unbalanced again. work: N^2 * 8 + N doubles. Returns N, or -1. */
static int augmented_expm(int r, const double *A, const double *Minv, double h, int chain, double *X, double *work)
{
    const int n = 2 * r, N = n + (chain + 1) * r;
    const size_t NN = (size_t)N * N;
    double *E = work, *w = E + NN, *d = w + 7 * NN;
    memset(E, 0, NN * sizeof(double));
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) E[(size_t)i * N + j] = A[(size_t)i * n + j] * h;
    for (int i = 0; i < r; i++)
        for (int j = 0; j < r; j++) E[(size_t)(r + i) * N + n + j] = Minv[(size_t)i * r + j] * h;
    for (int k = 0; k < chain; k++)
        for (int i = 0; i < r; i++) E[(size_t)(n + k * r + i) * N + n + (k + 1) * r + i] = 1.0;
    balance(N, E, d);
    if (expm_pade13(N, E, X, w) != 0) return -1;
    for (int i = 0; i < N; i++)          /* exp(E) = D exp(D^-1 E D) D^-1 */
        for (int j = 0; j < N; j++) X[(size_t)i * N + j] *= d[i] / d[j];
    return N;
}

/* Exact FOH discretisation for step h (Stepper.discretization): with the continuous system matrix A (2r x 2r)
 * and input matrix [0; Minv], exp of the augmented matrix gives Phi (2r x 2r), G1 and G2 (2r x r).
 * work: (4r)^2 * 9 + 4r doubles. Returns 0 or -1. */
static int foh_discretize(int r, const double *A, const double *Minv, double h, double *Phi, double *G1mG2,
                          double *G2, double *work)
{
    const int n = 2 * r;
    double *X = work;
    const int N = augmented_expm(r, A, Minv, h, 1, X, X + (size_t)16 * r * r);
    if (N < 0) return -1;
    for (int i = 0; i < n; i++) {
        const double *row = X + (size_t)i * N;
        for (int j = 0; j < n; j++) Phi[(size_t)i * n + j] = row[j];
        for (int j = 0; j < r; j++) {
            G2[(size_t)i * r + j] = row[n + r + j];
            G1mG2[(size_t)i * r + j] = row[n + j] - row[n + r + j];
        }
    }
    return 0;
}

/* The loads' curvature term for step h (rotor_model.solvers.state_space.load_curvature) for the input matrix
 * B = [0; Minv] (2r x r): Q (4 x 2r x r) such that x1 = Phi x0 + (G1 - G2) f0 + G2 f1 + sum_i Q_i f(t0 + s_i h),
 * s = 0, 1/3, 2/3, 1, integrates the loads exactly as the cubic through those nodes. The moments
 * P_k = int_0^h e^{A (h - s)} B (s/h)^k ds (k = 0..3) come from one augmented exponential (a chain of three
 * identity blocks: block k of its top row is P_k / k!); the cubic's Lagrange weights turn them into node weights
 * L_i, and Q = L minus the first-order hold's weights (P0 - P1 at node 0, P1 at node 3). work: (6r)^2 * 9 + 6r
 * doubles. Returns 0 or -1. */
static int load_curvature(int r, const double *A, const double *Minv, double h, double *Q, double *work)
{
    const int n = 2 * r;
    const size_t nr = (size_t)n * r;
    double *X = work;
    const int N = augmented_expm(r, A, Minv, h, 3, X, X + (size_t)36 * r * r);
    if (N < 0) return -1;
    /* the Lagrange basis of the nodes in monomial coefficients: V^-1, V[i][k] = s_i^k */
    double V[16], Cl[16];
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 4; k++) {
            V[4 * i + k] = k == 0 ? 1.0 : pow(i / 3.0, k);
            Cl[4 * i + k] = i == k ? 1.0 : 0.0;
        }
    if (lu_solve(4, V, Cl, 4) != 0) return -1;
    static const double fact[4] = {1.0, 1.0, 2.0, 6.0};
    for (int i = 0; i < n; i++)
        for (int j = 0; j < r; j++) {
            double P[4];
            for (int k = 0; k < 4; k++) P[k] = X[(size_t)i * N + n + k * r + j] * fact[k];
            for (int m = 0; m < 4; m++) {
                double L = 0.0;
                for (int k = 0; k < 4; k++) L += Cl[4 * k + m] * P[k];
                if (m == 0) L -= P[0] - P[1];
                if (m == 3) L -= P[1];
                Q[(size_t)m * nr + (size_t)i * r + j] = L;
            }
        }
    return 0;
}
