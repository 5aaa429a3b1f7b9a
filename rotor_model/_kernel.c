/* The step kernel (see _kernel.h for the struct and the method). Plain C99, no Python API in the step code;
 * the PyInit stub at the end only lets setuptools build this file as an extension module. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "_kernel.h"
#include "_kernel_coeffs.h"

int rk_abi_version(void) { return RK_ABI_VERSION; }
long rk_struct_size(void) { return (long)sizeof(rk_step); }

const char *rk_error_text(int code)
{
    switch (code) {
    case RK_OK: return "ok";
    case RK_E_ABI: return "abi: the struct was made for another kernel version";
    case RK_E_SIZE: return "sizes: expected r >= 1, n_lin, n_disk, n_valid, corrections >= 0, n_sub >= 1";
    case RK_E_NULL: return "a required array pointer is NULL";
    case RK_E_MODE: return "mode: expected RK_EXACT (with n_sub = 1), RK_HOLD (with hold weights) or RK_SEQUENCE "
                           "(with u_rows)";
    default: return "unknown error";
    }
}

int rk_check(const rk_step *s)
{
    if (!s || s->abi != RK_ABI_VERSION) return RK_E_ABI;
    if (s->r < 1 || s->n_lin < 0 || s->n_disk < 0 || s->n_valid < 0 || s->corrections < 0 || s->n_sub < 1)
        return RK_E_SIZE;
    if (!s->Phi || !s->G1mG2 || !s->G2 || !s->F || !s->KA || !s->x || !s->g_rhs || !s->u || !s->u_last
        || !s->check || !s->work)
        return RK_E_NULL;
    if ((s->O && (!s->y || (s->n_disk && !s->disk_y))) || (s->n_valid && !s->V)) return RK_E_NULL;
    if (s->mode == RK_EXACT) return s->n_sub == 1 ? RK_OK : RK_E_MODE;
    if (s->mode == RK_HOLD) return (s->hold && s->u_prev) ? RK_OK : RK_E_MODE;
    if (s->mode == RK_SEQUENCE) return s->u_rows ? RK_OK : RK_E_MODE;
    return RK_E_MODE;
}

/* dots[i] = row i of A (m x n) . x, each summed in the order j = 0 .. n-1 from 0 (so the result does not depend
 * on the blocking); four rows at a time give four independent sums, which hides the latency of the additions */
static void row_dots_ld(int m, int n, int lda, const double *A, const double *x, double *dots)
{
    int i = 0;
    for (; i + 4 <= m; i += 4) {
        const double *r0 = A + (size_t)i * lda, *r1 = r0 + lda, *r2 = r1 + lda, *r3 = r2 + lda;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (int j = 0; j < n; j++) {
            const double xj = x[j];
            s0 += r0[j] * xj;
            s1 += r1[j] * xj;
            s2 += r2[j] * xj;
            s3 += r3[j] * xj;
        }
        dots[i] = s0; dots[i + 1] = s1; dots[i + 2] = s2; dots[i + 3] = s3;
    }
    for (; i < m; i++) {
        const double *row = A + (size_t)i * lda;
        double s0 = 0.0;
        for (int j = 0; j < n; j++) s0 += row[j] * x[j];
        dots[i] = s0;
    }
}

/* the same for a contiguous A (m x n) */
static void row_dots(int m, int n, const double *A, const double *x, double *dots)
{
    row_dots_ld(m, n, n, A, x, dots);
}

/* y = A x (acc == 0) or y += A x (acc == 1); A (m x n); y must not alias x */
static void gemv(int m, int n, const double *A, const double *x, double *y, int acc)
{
    if (!acc) { row_dots(m, n, A, x, y); return; }
    int i = 0;
    double d[4];
    for (; i + 4 <= m; i += 4) {
        row_dots(4, n, A + (size_t)i * n, x, d);
        y[i] += d[0]; y[i + 1] += d[1]; y[i + 2] += d[2]; y[i + 3] += d[3];
    }
    if (i < m) {
        row_dots(m - i, n, A + (size_t)i * n, x, d);
        for (int k = 0; i + k < m; k++) y[i + k] += d[k];
    }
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

/* B (r x 2r) = sum_j ck_j KA_j; the right half (ck_9 A) is left unwritten when ck_9 == 0 (load_minus_B then
 * skips it) */
static void form_B(int r, const double *ck, const double *KA, double *B)
{
    const int n2 = 2 * r;
    for (int i = 0; i < r; i++) {
        double *row = B + (size_t)i * n2;
        for (int c = 0; c < r; c++) row[c] = 0.0;
        for (int j = 0; j < 9; j++) {
            const double cj = ck[j];
            if (cj == 0.0) continue;
            const double *src = KA + ((size_t)j * r + i) * n2;
            for (int c = 0; c < r; c++) row[c] += cj * src[c];
        }
        if (ck[9] == 0.0) continue;
        const double *srcA = KA + ((size_t)9 * r + i) * n2 + r;
        for (int c = 0; c < r; c++) row[r + c] = ck[9] * srcA[c];
    }
}

/* g = f - B x (B from form_B with the same ck); g must not alias x. With ck_9 == 0 the right half of B is zero
 * and its terms are left out: they would add only zeros after the left half's sum, so g is the same (for a
 * finite x; a non-finite state is caught by the check of x itself). */
static void load_minus_B(int r, const double *ck, const double *f, const double *B, const double *x, double *g)
{
    row_dots_ld(r, ck[9] == 0.0 ? r : 2 * r, 2 * r, B, x, g);
    for (int i = 0; i < r; i++) g[i] = f[i] - g[i];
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

int rk_advance(rk_step *s)
{
    const int err = rk_check(s);
    if (err) return err;
    const int r = s->r, n2 = 2 * r;
    double cf[10], ck[10], u1[18];
    double *f1 = s->work;          /* r */
    double *g1 = f1 + r;           /* r */
    double *base = g1 + r;         /* 2r */
    double *xt = base + n2;        /* 2r */
    double *B = xt + n2;           /* r x 2r */
    double *x = s->x, *gv = s->g_rhs;
    if (s->mode == RK_HOLD) {      /* the right-hand side at t0 with the inputs received there */
        const int rot = rk_coefficients(s->u, s->t0, s->speed, s->g, s->gravity, cf, ck);
        combine(10, r, cf, s->F, f1);
        if (rot) { form_B(r, ck, s->KA, B); load_minus_B(r, ck, f1, B, x, gv); }
        else memcpy(gv, f1, sizeof(double) * r);
    }
    for (int j = 1; j <= s->n_sub; j++) {
        const double t1 = s->t0 + j * s->hs;
        if (s->mode == RK_EXACT) memcpy(u1, s->u, sizeof u1);
        else if (s->mode == RK_SEQUENCE) memcpy(u1, s->u_rows + (size_t)(j - 1) * 18, sizeof u1);
        else {
            const double *w = s->hold + (size_t)(j - 1) * 18;
            for (int a = 0; a < 6; a++) {
                const double z[6] = {s->u[3 * a], s->u[3 * a + 1], s->u[3 * a + 2],
                                     s->u_prev[3 * a], s->u_prev[3 * a + 1], s->u_prev[3 * a + 2]};
                for (int c = 0; c < 3; c++) {
                    const double *wc = w + 6 * c;
                    u1[3 * a + c] = wc[0] * z[0] + wc[1] * z[1] + wc[2] * z[2] + wc[3] * z[3] + wc[4] * z[4]
                                    + wc[5] * z[5];
                }
            }
        }
        const int rot = rk_coefficients(u1, t1, s->speed, s->g, s->gravity, cf, ck);
        combine(10, r, cf, s->F, f1);
        gemv(n2, n2, s->Phi, x, base, 0);
        gemv(n2, r, s->G1mG2, gv, base, 1);
        if (!rot) {
            memcpy(x, base, sizeof(double) * n2);
            gemv(n2, r, s->G2, f1, x, 1);
            memcpy(gv, f1, sizeof(double) * r);
        } else {
            form_B(r, ck, s->KA, B);
            memcpy(xt, x, sizeof(double) * n2);
            for (int it = 0; it <= s->corrections; it++) {
                load_minus_B(r, ck, f1, B, xt, g1);
                memcpy(xt, base, sizeof(double) * n2);
                gemv(n2, r, s->G2, g1, xt, 1);
            }
            load_minus_B(r, ck, f1, B, xt, g1);
            memcpy(x, xt, sizeof(double) * n2);
            memcpy(gv, g1, sizeof(double) * r);
        }
        if (s->mode == RK_SEQUENCE && s->x_rows) memcpy(s->x_rows + (size_t)(j - 1) * n2, x, sizeof(double) * n2);
    }
    memcpy(s->u_last, u1, sizeof u1);
    if (s->O) {
        /* the output rows use B's space (r x 2r >= n_lin + 2 n_disk is not guaranteed: fall back to a VLA) */
        const int nrows = s->n_lin + 2 * s->n_disk;
        if (nrows <= 2 * r * r) outputs(s, u1, B);
        else { double lin[nrows]; outputs(s, u1, lin); }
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
