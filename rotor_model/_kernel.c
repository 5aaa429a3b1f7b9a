/* The step kernel (see _kernel.h for the struct and the method). Plain C99, no Python API in the step code;
 * the PyInit stub at the end only lets setuptools build this file as an extension module. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "_kernel.h"
#include "_kernel_coeffs.h"

int rk_abi_version(void) { return RK_ABI_VERSION; }
long rk_struct_size(void) { return (long)sizeof(rk_step); }
long rk_work_size(int r) { return RK_WORK_SIZE(r); }

const char *rk_error_text(int code)
{
    switch (code) {
    case RK_OK: return "ok";
    case RK_E_ABI: return "abi: the struct was made for another kernel version";
    case RK_E_SIZE: return "sizes: expected r >= 1, n_lin, n_disk, n_valid, corrections >= 0, n_sub >= 1";
    case RK_E_NULL: return "a required array pointer is NULL";
    case RK_E_MODE: return "mode: expected RK_EXACT (with n_sub = 1, u_prev, interp), RK_HOLD (with hold weights, u_prev, x_s, g_s, "
                           "base_s, and interp with n_prev >= 1 when pending), RK_CORRECT (with interp, n_prev >= 1, "
                           "u_prev, x_s, g_s, base_s) or RK_SEQUENCE (with u_rows, u_prev, interp)";
    default: return "unknown error";
    }
}

int rk_check(const rk_step *s)
{
    if (!s || s->abi != RK_ABI_VERSION) return RK_E_ABI;
    if (s->r < 1 || s->n_lin < 0 || s->n_disk < 0 || s->n_valid < 0 || s->corrections < 0 || s->n_sub < 1)
        return RK_E_SIZE;
    if (!s->PhiT || !s->G1mG2T || !s->G2T || !s->QFT || !s->F || !s->KAT || !s->x || !s->g_rhs || !s->u || !s->u_last
        || !s->check || !s->work)
        return RK_E_NULL;
    if ((s->O && (!s->y || (s->n_disk && !s->disk_y))) || (s->n_valid && !s->V)) return RK_E_NULL;
    if (s->mode == RK_EXACT) return s->n_sub == 1 && s->u_prev && s->interp ? RK_OK : RK_E_MODE;
    if (s->mode == RK_SEQUENCE) return s->u_rows && s->u_prev && s->interp ? RK_OK : RK_E_MODE;
    if (s->mode != RK_HOLD && s->mode != RK_CORRECT) return RK_E_MODE;
    if (!s->u_prev || !s->x_s || !s->g_s || !s->base_s || (s->mode == RK_HOLD && !s->hold)) return RK_E_MODE;
    if ((s->mode == RK_CORRECT || s->pending) && (s->n_prev < 1 || !s->interp)) return RK_E_MODE;
    return RK_OK;
}

/* Products in four lanes. A dot product a . x of length n >= 4 is summed in four lanes l = 0..3: lane l takes
 * a_{b+l} x_{b+l} for the blocks b = 0, 4, .., n4 - 4 (n4 = n - n mod 4), in that order from 0, then, when n is
 * not a multiple of 4, for the block b = n - 4 of the last four elements with x_{b+l} replaced by 0 in the lanes
 * already summed (b + l < n4); the lanes are combined as (s_0 + s_1) + (s_2 + s_3). For n < 4 it is the plain
 * sum in order from 0. Every build computes exactly these operations (GCC/clang vector extensions of two lanes,
 * in SSE2, NEON or 128-bit AVX registers; plain C otherwise). On x86-64 nothing is fused into an FMA (neither the
 * baseline nor the AVX2 clone below enables FMA), so every x86-64 build gives the same bits (tests/test_kernel.py:
 * gcc and clang, vector, baseline and plain C builds). Where FMA is part of the baseline (aarch64) a compiler in
 * its default GNU mode may fuse a * b + c (gcc -std=c99 does not), which changes the last bits only. */
#if !defined(RK_VEC) && (defined(__GNUC__) || defined(__clang__))
#define RK_VEC 1        /* -DRK_VEC=0 builds the plain C path (tests/test_kernel.py compares the two) */
#endif
#ifndef RK_VEC
#define RK_VEC 0
#endif
#if RK_VEC
/* two lanes per vector (16 bytes: SSE2, NEON, and AVX's 128-bit form; GCC keeps wider generic vectors in memory
 * on a baseline x86-64 build), four lanes as a pair (lo: lanes 0, 1; hi: lanes 2, 3) */
typedef double rk_v2 __attribute__((vector_size(16)));
/* unaligned loads and stores of two doubles (macros: no vector crosses a function boundary) */
typedef double rk_v2u __attribute__((vector_size(16), aligned(8), may_alias));
#define rk_ld2(p) (*(const rk_v2u *)(p))
#define rk_st2(p, v) (*(rk_v2u *)(p) = (v))
#define rk_hsum(lo, hi) (((lo)[0] + (lo)[1]) + ((hi)[0] + (hi)[1]))
#endif
/* The matrix loops exist twice on x86-64 glibc hosts (gcc >= 6, clang >= 14): an AVX2 clone picked at load time
 * (ifunc) when the CPU has AVX2, and the baseline; same results (see above). -DRK_CLONES= builds the baseline
 * only. */
#if !defined(RK_CLONES) && defined(__x86_64__) && defined(__GLIBC__) && defined(__has_attribute) && RK_VEC
#if __has_attribute(target_clones)
#define RK_CLONES __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef RK_CLONES
#define RK_CLONES
#endif

/* dots[i] = row i of A (m x n, leading dimension lda) . x (acc == 0), or dots[i] += that (acc == 1), each summed
 * as above; four rows at a time share the loads of x and give independent sums (which hides the latency of the
 * additions) */
RK_CLONES static void row_dots_acc(int m, int n, int lda, const double *A, const double *x, double *dots, int acc)
{
    if (n < 4) {
        for (int i = 0; i < m; i++) {
            const double *row = A + (size_t)i * lda;
            double d = 0.0;
            for (int j = 0; j < n; j++) d += row[j] * x[j];
            dots[i] = acc ? dots[i] + d : d;
        }
        return;
    }
    const int n4 = n - n % 4, nt = n - 4;      /* nt: the last block, used when n4 < n */
    double xt[4];
    for (int l = 0; l < 4; l++) xt[l] = nt + l < n4 ? 0.0 : x[nt + l];
    int i = 0;
    for (; i + 4 <= m; i += 4) {
        const double *r0 = A + (size_t)i * lda, *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda;
        double d0, d1, d2, d3;
#if RK_VEC
        const rk_v2 z = {0.0, 0.0};
        rk_v2 s0 = z, t0 = z, s1 = z, t1 = z, s2 = z, t2 = z, s3 = z, t3 = z;   /* s: lanes 0, 1; t: 2, 3 */
#define RK_QUAD(b, xb)                                                                   \
        do {                                                                             \
            const rk_v2 xl = rk_ld2(xb), xh = rk_ld2((xb) + 2);                          \
            s0 += rk_ld2(r0 + (b)) * xl; t0 += rk_ld2(r0 + (b) + 2) * xh;                \
            s1 += rk_ld2(r1 + (b)) * xl; t1 += rk_ld2(r1 + (b) + 2) * xh;                \
            s2 += rk_ld2(r2 + (b)) * xl; t2 += rk_ld2(r2 + (b) + 2) * xh;                \
            s3 += rk_ld2(r3 + (b)) * xl; t3 += rk_ld2(r3 + (b) + 2) * xh;                \
        } while (0)
        for (int j = 0; j < n4; j += 4) RK_QUAD(j, x + j);
        if (n4 < n) RK_QUAD(nt, xt);
#undef RK_QUAD
        d0 = rk_hsum(s0, t0); d1 = rk_hsum(s1, t1); d2 = rk_hsum(s2, t2); d3 = rk_hsum(s3, t3);
#else
        double s[4][4] = {{0.0}};
        for (int j = 0; j < n; j += 4) {
            const int b = j < n4 ? j : nt;
            const double *xb = j < n4 ? x + j : xt;
            for (int l = 0; l < 4; l++) {
                s[0][l] += r0[b + l] * xb[l];
                s[1][l] += r1[b + l] * xb[l];
                s[2][l] += r2[b + l] * xb[l];
                s[3][l] += r3[b + l] * xb[l];
            }
        }
        d0 = (s[0][0] + s[0][1]) + (s[0][2] + s[0][3]); d1 = (s[1][0] + s[1][1]) + (s[1][2] + s[1][3]);
        d2 = (s[2][0] + s[2][1]) + (s[2][2] + s[2][3]); d3 = (s[3][0] + s[3][1]) + (s[3][2] + s[3][3]);
#endif
        if (acc) { d0 = dots[i] + d0; d1 = dots[i + 1] + d1; d2 = dots[i + 2] + d2; d3 = dots[i + 3] + d3; }
        dots[i] = d0; dots[i + 1] = d1; dots[i + 2] = d2; dots[i + 3] = d3;
    }
    for (; i < m; i++) {
        const double *row = A + (size_t)i * lda;
        double d0;
#if RK_VEC
        rk_v2 s0 = {0.0, 0.0}, t0 = s0;
        for (int j = 0; j < n4; j += 4) { s0 += rk_ld2(row + j) * rk_ld2(x + j); t0 += rk_ld2(row + j + 2) * rk_ld2(x + j + 2); }
        if (n4 < n) { s0 += rk_ld2(row + nt) * rk_ld2(xt); t0 += rk_ld2(row + nt + 2) * rk_ld2(xt + 2); }
        d0 = rk_hsum(s0, t0);
#else
        double s[4] = {0.0};
        for (int j = 0; j < n; j += 4) {
            const int b = j < n4 ? j : nt;
            const double *xb = j < n4 ? x + j : xt;
            for (int l = 0; l < 4; l++) s[l] += row[b + l] * xb[l];
        }
        d0 = (s[0] + s[1]) + (s[2] + s[3]);
#endif
        dots[i] = acc ? dots[i] + d0 : d0;
    }
}

/* the same for a contiguous A (m x n) */
static void row_dots(int m, int n, const double *A, const double *x, double *dots)
{
    row_dots_acc(m, n, n, A, x, dots, 0);
}

/* y = A x (acc == 0) or y += A x (acc == 1); A (m x n); y must not alias x */
static void gemv(int m, int n, const double *A, const double *x, double *y, int acc)
{
    row_dots_acc(m, n, n, A, x, y, acc);
}

/* Products on a transposed matrix: y = A x (acc == 0) or y += A x (acc == 1) for A (m x n) given as AT = A^T
 * (n x m, row-major: row j is column j of A). Each output is one sum in order over j from 0, started from 0.0
 * (acc == 0) or from y_i (acc == 1): y_i = ((y_i + a_i0 x_0) + a_i1 x_1) + ... + a_i,n-1 x_n-1. No output's
 * sum depends on another's, so the vector path (two outputs per register, up to 24 outputs held in 12
 * registers during one pass over x and AT, the loads of AT contiguous) does exactly the operations of the plain
 * C loop: every build gives the same bits (nothing fused, see above). Against the row form (row_dots_acc) there
 * are no per-row horizontal sums or tails and x is read once per 24 outputs. y must not alias x.
 * gemv_t_plain: the plain loop for the outputs [i0, m) of y (the whole product in the plain C build). */
static void gemv_t_plain(int i0, int m, int n, const double *AT, const double *x, double *y, int acc)
{
    if (!acc) for (int i = i0; i < m; i++) y[i] = 0.0;
    for (int j = 0; j < n; j++) {
        const double *col = AT + (size_t)j * m, xj = x[j];
        for (int i = i0; i < m; i++) y[i] += col[i] * xj;
    }
}

#if RK_VEC
#define RK_TB 12        /* registers of outputs per pass (of the 16 SSE/AVX registers: one for x_j, spare) */
/* outputs y[0 .. 2 W) of the product, columns AT + j ld (W a constant after inlining) */
static inline __attribute__((always_inline)) void tblock(const int W, int n, int ld, const double *AT,
                                                         const double *x, double *y, int acc)
{
    const rk_v2 z = {0.0, 0.0};
    rk_v2 a[RK_TB];
    for (int w = 0; w < W; w++) a[w] = z;
    if (acc) for (int w = 0; w < W; w++) a[w] = rk_ld2(y + 2 * w);
    for (int j = 0; j < n; j++) {
        const double *col = AT + (size_t)j * ld;
        const rk_v2 xj = {x[j], x[j]};
        for (int w = 0; w < W; w++) a[w] += rk_ld2(col + 2 * w) * xj;
    }
    for (int w = 0; w < W; w++) rk_st2(y + 2 * w, a[w]);
}
#endif

/* every caller has m = 2r outputs; an odd m's last output is the plain loop's */
RK_CLONES static void gemv_t(int m, int n, const double *AT, const double *x, double *y, int acc)
{
#if RK_VEC
    int i = 0;
    for (; i + 2 * RK_TB <= m; i += 2 * RK_TB) tblock(RK_TB, n, m, AT + i, x, y + i, acc);
    switch ((m - i) / 2) {
#define RK_TAIL(W) case W: tblock(W, n, m, AT + i, x, y + i, acc); break;
    RK_TAIL(1) RK_TAIL(2) RK_TAIL(3) RK_TAIL(4) RK_TAIL(5) RK_TAIL(6) RK_TAIL(7) RK_TAIL(8) RK_TAIL(9) RK_TAIL(10)
    RK_TAIL(11)
#undef RK_TAIL
    default: break;
    }
    if (m & 1) gemv_t_plain(m - 1, m, n, AT, x, y, acc);
#else
    gemv_t_plain(0, m, n, AT, x, y, acc);
#endif
}

/* y = c^T M, M (k x n) */
static void combine(int k, int n, const double *c, const double *M, double *y)
{
    for (int j = 0; j < n; j++) y[j] = 0.0;
    for (int i = 0; i < k; i++) {
        const double ci = c[i];
        if (ci == 0.0) continue;
        const double *row = M + (size_t)i * n;
        for (int j = 0; j < n; j++) y[j] += ci * row[j];
    }
}

/* BT = B^T, B = sum_j ck_j KA_j (r x 2r), from KAT (the blocks transposed: K_j^T for j = 0..8, then A^T): BT is
 * 2r x rb, rb = r rounded up to even (row c is column c of B, then a zero when r is odd: the products on it take
 * whole register pairs, gemv_t). Its lower half (ck_9 A^T) is left unwritten when ck_9 == 0 (load_minus_B then
 * skips it). Each element is summed over the nine blocks at once (one store per element instead of nine
 * read-modify-writes: 15 % of a moving-base communication step); a zero ck_j adds zeros. */
RK_CLONES static void form_B(int r, const double *ck, const double *KAT, double *BT)
{
    const int rb = r + (r & 1);
    const size_t blk = (size_t)r * r;
    const double c0 = ck[0], c1 = ck[1], c2 = ck[2], c3 = ck[3], c4 = ck[4], c5 = ck[5], c6 = ck[6], c7 = ck[7],
                 c8 = ck[8], c9 = ck[9];
    for (int i = 0; i < r; i++) {
        double *row = BT + (size_t)i * rb;
        const double *k0 = KAT + (size_t)i * r;
        const double *k1 = k0 + blk, *k2 = k1 + blk, *k3 = k2 + blk, *k4 = k3 + blk, *k5 = k4 + blk, *k6 = k5 + blk,
                     *k7 = k6 + blk, *k8 = k7 + blk;
        if (rb > r) row[r] = 0.0;
#if RK_VEC
        if (r >= 2) {
            /* the same sums two elements at a time; the last two elements of the row as one more pair (the one
             * it shares with the pair before, when r is odd, is computed twice, to the same value) */
            for (int c = 0;; c += 2) {
                if (c > r - 2) c = r - 2;
                rk_st2(row + c, ((((((((0.0 + c0 * rk_ld2(k0 + c)) + c1 * rk_ld2(k1 + c)) + c2 * rk_ld2(k2 + c))
                                     + c3 * rk_ld2(k3 + c)) + c4 * rk_ld2(k4 + c)) + c5 * rk_ld2(k5 + c))
                                  + c6 * rk_ld2(k6 + c)) + c7 * rk_ld2(k7 + c)) + c8 * rk_ld2(k8 + c));
                if (c == r - 2) break;
            }
            continue;
        }
#endif
        for (int c = 0; c < r; c++)        /* the terms in the order j = 0 .. 8, as a sum from zero */
            row[c] = ((((((((0.0 + c0 * k0[c]) + c1 * k1[c]) + c2 * k2[c]) + c3 * k3[c]) + c4 * k4[c]) + c5 * k5[c])
                      + c6 * k6[c]) + c7 * k7[c]) + c8 * k8[c];
    }
    if (c9 == 0.0) return;
    for (int i = 0; i < r; i++) {
        double *row = BT + (size_t)(r + i) * rb;
        const double *a9 = KAT + 9 * blk + (size_t)i * r;
        for (int c = 0; c < r; c++) row[c] = c9 * a9[c];
        if (rb > r) row[r] = 0.0;
    }
}

/* g = f - B x (BT from form_B with the same ck; t: rb doubles of scratch); g must not alias x. With ck_9 == 0 the
 * lower half of BT is zero and its terms are left out: they would add only zeros after the upper half's sum, so
 * g is the same (for a finite x; a non-finite state is caught by the check of x itself). */
static void load_minus_B(int r, const double *ck, const double *f, const double *BT, const double *x, double *t,
                         double *g)
{
    gemv_t(r + (r & 1), ck[9] == 0.0 ? r : 2 * r, BT, x, t, 0);
    for (int i = 0; i < r; i++) g[i] = f[i] - t[i];
}

static void outputs(const rk_step *s, const double *u, double *lin)
{
    const int n2 = 2 * s->r, nrows = s->n_lin + 2 * s->n_disk;
    gemv(nrows, n2, s->O, s->x, lin, 0);
    for (int i = 0; i < s->n_lin; i++) s->y[i] = lin[i];
    if (!s->n_disk) return;
    double L[9];
    rk_attitude(u, L);
    for (int d = 0; d < s->n_disk; d++) {
        const double p0 = lin[s->n_lin + 2 * d], p1 = s->disk_y[d], p2 = lin[s->n_lin + 2 * d + 1];
        for (int k = 0; k < 3; k++)
            s->y[s->n_lin + 3 * d + k] = u[3 * k] + L[3 * k] * p0 + L[3 * k + 1] * p1 + L[3 * k + 2] * p2;
    }
}

/* u1 = the inputs from weights w (3 x 6 per axis, see _kernel.h) applied to (u, up) */
static void weighted_inputs(const double *w, const double *u, const double *up, double *u1)
{
    for (int a = 0; a < 6; a++) {
        const double z[6] = {u[3 * a], u[3 * a + 1], u[3 * a + 2], up[3 * a], up[3 * a + 1], up[3 * a + 2]};
        for (int c = 0; c < 3; c++) {
            const double *wc = w + 6 * c;
            u1[3 * a + c] = wc[0] * z[0] + wc[1] * z[1] + wc[2] * z[2] + wc[3] * z[3] + wc[4] * z[4] + wc[5] * z[5];
        }
    }
}

/* Scratch of one call (in s->work, RK_WORK_SIZE(r)); BT: 2r x rb (form_B), t: rb (rb <= r + 1) */
typedef struct { double *f1, *g1, *base, *xt, *f0, *pred, *t, *BT; } rk_work;

static rk_work work_of(const rk_step *s)
{
    const int r = s->r;
    rk_work w;
    w.f1 = s->work; w.g1 = w.f1 + r; w.base = w.g1 + r; w.xt = w.base + 2 * r; w.f0 = w.xt + 2 * r;
    w.pred = w.f0 + r; w.t = w.pred + 2 * r; w.BT = w.t + r + 1;
    return w;
}

/* One substep of hs to the inputs u1 at t1 from (x, gv), in place: x_{k+1} = base + G2 g_{k+1} + QF c with base =
 * Phi x + G1mG2 g (given in w->base when base_given, else computed) and c the load coefficients at the substep's
 * four nodes (cf0 at its start, the two interior inputs ui (2 x 18) at 1/3 and 2/3, u1 at its end): the loads'
 * curvature beyond the first-order hold. The onboard term's fixed point starts from xg (x itself when NULL, never
 * w->xt) and runs `passes` times. On return cf0 holds the end's load coefficients (the next substep's start), ck
 * the end's operator coefficients, f1 = f(t1) and, when the base rotates (returned 1), B(t1) is in the scratch. */
static int substep(const rk_step *s, const rk_work *w, const double *u1, const double *ui, double t1, double *x,
                   double *gv, int base_given, const double *xg, int passes, double *cf0, double *ck)
{
    const int r = s->r, n2 = 2 * r;
    double c[40], ckn[10];
    memcpy(c, cf0, sizeof(double) * 10);
    for (int i = 1; i <= 2; i++)
        rk_coefficients(ui + 18 * (i - 1), t1 - (3 - i) * s->hs / 3.0, s->speed, s->g, s->gravity, c + 10 * i, ckn);
    const int rot = rk_coefficients(u1, t1, s->speed, s->g, s->gravity, c + 30, ck);
    memcpy(cf0, c + 30, sizeof(double) * 10);
    combine(10, r, c + 30, s->F, w->f1);
    if (!base_given) {
        gemv_t(n2, n2, s->PhiT, x, w->base, 0);
        gemv_t(n2, r, s->G1mG2T, gv, w->base, 1);
    }
    gemv_t(n2, 40, s->QFT, c, w->base, 1);
    if (!rot) {
        memcpy(x, w->base, sizeof(double) * n2);
        gemv_t(n2, r, s->G2T, w->f1, x, 1);
        memcpy(gv, w->f1, sizeof(double) * r);
        return 0;
    }
    form_B(r, ck, s->KAT, w->BT);
    memcpy(w->xt, xg ? xg : x, sizeof(double) * n2);
    for (int it = 0; it < passes; it++) {
        load_minus_B(r, ck, w->f1, w->BT, w->xt, w->t, w->g1);
        memcpy(w->xt, w->base, sizeof(double) * n2);
        gemv_t(n2, r, s->G2T, w->g1, w->xt, 1);
    }
    load_minus_B(r, ck, w->f1, w->BT, w->xt, w->t, w->g1);
    memcpy(x, w->xt, sizeof(double) * n2);
    memcpy(gv, w->g1, sizeof(double) * r);
    return 1;
}

/* the two interior inputs of a substep from rows `rows` (2 x 18 weights) of a weight table on (u, up) */
static void interior_inputs(const double *rows, const double *u, const double *up, double *ui)
{
    weighted_inputs(rows, u, up, ui);
    weighted_inputs(rows + 18, u, up, ui + 18);
}

/* The step just finished, integrated again from its start (x_s, g_s, base_s) with the inputs interpolated between
 * its start (u_prev, at t0 - n_prev hs) and end (u, at t0): x, g_rhs become its end. The last substep's fixed
 * point starts from the prediction (x on entry) with max(corrections, 1) passes (it is one step of the
 * extrapolation away from the fixed point), the others from their start with corrections + 1.
 * Returns whether the base rotates at the end (then B there is in the scratch); cf0 = the end's load
 * coefficients, ck its operator coefficients. */
static int correct(rk_step *s, const rk_work *w, double *cf0, double *ck)
{
    const int r = s->r, n2 = 2 * r, n = s->n_prev;
    double *x = s->x, *gv = s->g_rhs, u1[18], ui[36], ckn[10];
    int rot = 0;
    memcpy(w->pred, x, sizeof(double) * n2);
    memcpy(x, s->x_s, sizeof(double) * n2);
    memcpy(gv, s->g_s, sizeof(double) * r);
    memcpy(w->base, s->base_s, sizeof(double) * n2);
    rk_coefficients(s->u_prev, s->t0 - n * s->hs, s->speed, s->g, s->gravity, cf0, ckn);
    for (int j = 1; j <= n; j++) {
        const double t1 = s->t0 - (n - j) * s->hs;
        const double *rows = s->interp + (size_t)(j - 1) * 54;
        interior_inputs(rows, s->u, s->u_prev, ui);
        if (j == n) {
            memcpy(u1, s->u, sizeof u1);
            rot = substep(s, w, u1, ui, t1, x, gv, j == 1, w->pred, s->corrections > 1 ? s->corrections : 1, cf0,
                          ck);
        } else {
            weighted_inputs(rows + 36, s->u, s->u_prev, u1);
            rot = substep(s, w, u1, ui, t1, x, gv, j == 1, NULL, s->corrections + 1, cf0, ck);
        }
    }
    return rot;
}

int rk_advance(rk_step *s)
{
    const int err = rk_check(s);
    if (err) return err;
    const int r = s->r, n2 = 2 * r;
    const rk_work w = work_of(s);
    double u1[18], ui[36], cf0[10], ck[10];
    double *x = s->x, *gv = s->g_rhs;
    if (s->mode == RK_EXACT || s->mode == RK_SEQUENCE) {
        /* steps between inputs known at both ends: the interior nodes from the interpolation (3 rows) */
        const double *start = s->u_prev;
        rk_coefficients(start, s->t0, s->speed, s->g, s->gravity, cf0, ck);
        for (int j = 1; j <= s->n_sub; j++) {
            const double *uj = s->mode == RK_EXACT ? s->u : s->u_rows + (size_t)(j - 1) * 18;
            memcpy(u1, uj, sizeof u1);
            interior_inputs(s->interp, u1, start, ui);
            substep(s, &w, u1, ui, s->t0 + j * s->hs, x, gv, 0, NULL, s->corrections + 1, cf0, ck);
            if (s->mode == RK_SEQUENCE && s->x_rows) memcpy(s->x_rows + (size_t)(j - 1) * n2, x, sizeof(double) * n2);
            start = uj;
        }
    } else if (s->mode == RK_CORRECT) {
        correct(s, &w, cf0, ck);
        memcpy(u1, s->u, sizeof u1);
    } else {
        /* the state at t0: the step just finished integrated again, or g re-evaluated with the inputs received */
        int rot;
        double ck0[10];
        if (s->pending) rot = correct(s, &w, cf0, ck0);
        else {
            rot = rk_coefficients(s->u, s->t0, s->speed, s->g, s->gravity, cf0, ck0);
            combine(10, r, cf0, s->F, w.f1);
            if (rot) { form_B(r, ck0, s->KAT, w.BT); load_minus_B(r, ck0, w.f1, w.BT, x, w.t, gv); }
            else memcpy(gv, w.f1, sizeof(double) * r);
        }
        memcpy(s->x_s, x, sizeof(double) * n2);
        memcpy(s->g_s, gv, sizeof(double) * r);
        combine(10, r, cf0, s->F, w.f0);
        /* the prediction: inputs from the hold, B frozen at t0, one pass (g at a substep's end from the state at
         * its start); g_{k+1} = g_k + f_{k+1} - f_k on the first substep, where both use the state at t0 */
        for (int j = 1; j <= s->n_sub; j++) {
            const double t1 = s->t0 + j * s->hs;
            const double *rows = s->hold + (size_t)(j - 1) * 54;
            double c[40];
            memcpy(c, cf0, sizeof(double) * 10);
            weighted_inputs(rows, s->u, s->u_prev, u1);
            rk_coefficients(u1, t1 - 2.0 * s->hs / 3.0, s->speed, s->g, s->gravity, c + 10, ck);
            weighted_inputs(rows + 18, s->u, s->u_prev, u1);
            rk_coefficients(u1, t1 - s->hs / 3.0, s->speed, s->g, s->gravity, c + 20, ck);
            weighted_inputs(rows + 36, s->u, s->u_prev, u1);
            rk_coefficients(u1, t1, s->speed, s->g, s->gravity, c + 30, ck);
            memcpy(cf0, c + 30, sizeof(double) * 10);
            combine(10, r, c + 30, s->F, w.f1);
            gemv_t(n2, n2, s->PhiT, x, w.base, 0);
            gemv_t(n2, r, s->G1mG2T, gv, w.base, 1);
            if (j == 1) memcpy(s->base_s, w.base, sizeof(double) * n2);
            gemv_t(n2, 40, s->QFT, c, w.base, 1);
            if (!rot) memcpy(w.g1, w.f1, sizeof(double) * r);
            else if (j == 1) for (int i = 0; i < r; i++) w.g1[i] = gv[i] + (w.f1[i] - w.f0[i]);
            else load_minus_B(r, ck0, w.f1, w.BT, x, w.t, w.g1);
            memcpy(x, w.base, sizeof(double) * n2);
            gemv_t(n2, r, s->G2T, w.g1, x, 1);
            memcpy(gv, w.g1, sizeof(double) * r);
        }
        s->pending = 1;
    }
    memcpy(s->u_last, u1, sizeof u1);
    if (s->O) {
        const int nrows = s->n_lin + 2 * s->n_disk;
        double lin[nrows > 0 ? nrows : 1];
        outputs(s, u1, lin);
    }
    double ss = 0.0;
    for (int i = 0; i < n2; i++) ss += x[i] * x[i];
    s->check[0] = ss;
    double vm = 0.0, d[4];
    for (int i = 0; i < s->n_valid; i += 4) {
        const int m = s->n_valid - i < 4 ? s->n_valid - i : 4;
        row_dots(m, r, s->V + (size_t)i * r, x, d);
        for (int k = 0; k < m; k++) {
            const double v = fabs(d[k]);
            if (v > vm) vm = v;
        }
    }
    s->check[1] = vm;
    return RK_OK;
}

#ifdef RK_PYTHON_EXTENSION
/* setuptools builds this file as the extension module rotor_model._kernel; Python never imports it (ctypes
 * loads the same library and calls rk_advance), so the module is empty. */
#include <Python.h>
static struct PyModuleDef rk_module = {PyModuleDef_HEAD_INIT, "_kernel", "onboard-rotor step kernel (ctypes)",
                                       -1, NULL, NULL, NULL, NULL, NULL};
PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&rk_module); }
#endif
