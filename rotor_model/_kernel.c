/* Compiled inner loop of CosimRotor.do_step (rotor_model/kernel.py loads it with ctypes).
 *
 * Same algorithm as the numpy path of rotor_model.cosim / rotor_model.solvers.stepper, without effects:
 * Taylor input hold over the communication step, exact FOH discretisation of the time-invariant part, onboard
 * terms B(t) x = K*(t) q + D*(t) q' by a predictor-corrector. Coefficients as base_motion.fast_coefficients.
 * Row-major doubles. Returns 0.
 */
#include <math.h>
#include <string.h>

static int coeffs(const double *u, double t, double speed, double g, int grav, double *cf, double *ck)
{
    double rxdd = u[2], rydd = u[5], rzdd = u[8];
    double th = u[9], th_d = u[10], th_dd = u[11];
    double ph = u[12], ph_d = u[13], ph_dd = u[14];
    double ps = u[15], ps_d = u[16], ps_dd = u[17];
    double ct = cos(th), st = sin(th), cf_ = cos(ph), sf_ = sin(ph), cp = cos(ps), sp = sin(ps);
    double wx = th_d * cf_ - ps_d * ct * sf_;
    double wy = ph_d + ps_d * st;
    double wz = th_d * sf_ + ps_d * ct * cf_;
    double wdx = th_dd * cf_ - th_d * ph_d * sf_ - ps_dd * ct * sf_ + ps_d * th_d * st * sf_ - ps_d * ph_d * ct * cf_;
    double wdy = ph_dd + ps_dd * st + ps_d * th_d * ct;
    double wdz = th_dd * sf_ + th_d * ph_d * cf_ + ps_dd * ct * cf_ - ps_d * th_d * st * cf_ - ps_d * ph_d * ct * sf_;
    double ax = cp * rxdd + sp * rydd, ay = -sp * rxdd + cp * rydd, az = rzdd;
    double bz = -st * ay + ct * az;
    double gx = cf_ * ax - sf_ * bz, gz = sf_ * ax + cf_ * bz;
    double gg = grav ? g : 0.0;
    double gsx = gg * sf_ * ct, gsz = -gg * cf_ * ct;
    double sw = speed + wy, S = sin(speed * t), C = cos(speed * t);
    double A = sw * sw, B = wdy;
    double a1 = A + wz * wz, b1 = B + wx * wz, a2 = A + wx * wx, b2 = B - wx * wz;
    cf[0] = gsx - gx; cf[1] = gsz - gz; cf[2] = -(wdx + wy * wz); cf[3] = -(wdz - wx * wy);
    cf[4] = -sw * wx; cf[5] = -sw * wz;
    cf[6] = a1 * S - b1 * C; cf[7] = a1 * C + b1 * S; cf[8] = -a2 * S + b2 * C; cf[9] = a2 * C + b2 * S;
    if (wx == 0.0 && wy == 0.0 && wz == 0.0 && wdx == 0.0 && wdy == 0.0 && wdz == 0.0) return 0;
    ck[0] = -wz * wz - wy * wy; ck[1] = -wx * wx - wy * wy; ck[2] = wx * wz; ck[3] = wz * wz - wy * wy;
    ck[4] = wx * wx - wy * wy; ck[5] = -wx * wz; ck[6] = speed * wy; ck[7] = wdy; ck[8] = wdy; ck[9] = wy;
    return 1;
}

/* y = A x (a == 0: y is not read, it may be uninitialised) or y += A x (a == 1); A (m x n) */
static void gemv(int m, int n, const double *A, const double *x, double *y, double a)
{
    for (int i = 0; i < m; i++) {
        const double *row = A + (size_t)i * n;
        double s = 0.0;
        for (int j = 0; j < n; j++) s += row[j] * x[j];
        y[i] = (a == 0.0) ? s : y[i] + s;
    }
}

/* y = c^T M, M (k x n): y_j = sum_i c_i M_ij */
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

/* B (r x 2r) = sum_j ck_j KA_j, KA (10 r x 2r): blocks 0..8 are [K_j, 0], block 9 is [0, A] */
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
        const double *srcA = KA + ((size_t)9 * r + i) * n2 + r;
        for (int c = 0; c < r; c++) row[r + c] = ck[9] * srcA[c];
    }
}

/* g = f - B x  (B r x 2r) */
static void load_minus_B(int r, const double *f, const double *B, const double *x, double *g)
{
    for (int i = 0; i < r; i++) g[i] = f[i];
    const int n2 = 2 * r;
    for (int i = 0; i < r; i++) {
        const double *row = B + (size_t)i * n2;
        double s = 0.0;
        for (int j = 0; j < n2; j++) s += row[j] * x[j];
        g[i] -= s;
    }
}

/* outputs: lin = O x (n_lin probe/force rows, then 2 rows (u, w) per disk), absolute disk positions
 * r_O + Lambda_s (u, y_d, w), Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) from the inputs u */
static void outputs(int n2, int n_lin, int nd, const double *O, const double *disk_y, const double *u,
                    const double *x, double *y)
{
    const int nrows = n_lin + 2 * nd;
    double lin[nrows > 0 ? nrows : 1];
    gemv(nrows, n2, O, x, lin, 0.0);
    for (int i = 0; i < n_lin; i++) y[i] = lin[i];
    double ct = cos(u[9]), st = sin(u[9]), cf = cos(u[12]), sf = sin(u[12]), cp = cos(u[15]), sp = sin(u[15]);
    double L[9] = {cp * cf - sp * st * sf, -sp * ct, cp * sf + sp * st * cf,
                   sp * cf + cp * st * sf, cp * ct, sp * sf - cp * st * cf,
                   -ct * sf, st, ct * cf};
    for (int d = 0; d < nd; d++) {
        double p0 = lin[n_lin + 2 * d], p1 = disk_y[d], p2 = lin[n_lin + 2 * d + 1];
        for (int k = 0; k < 3; k++)
            y[n_lin + 3 * d + k] = u[3 * k] + L[3 * k] * p0 + L[3 * k + 1] * p1 + L[3 * k + 2] * p2;
    }
}

int cosim_advance(int r, int nsub, double t0, double hs, double speed, double gacc, int grav, int corrections,
                  const double *u0, double *jerk, int reeval,
                  const double *Phi, const double *G1mG2, const double *G2, const double *F, const double *KA,
                  double *x, double *gv, double *ulast, double *work,
                  int n_lin, int nd, const double *O, const double *disk_y, double *y,
                  double *prev, int nv, const double *V, double *check)
{
    /* reeval < 0: library step (Stepper.step) - u0 is the exact input at t0 + hs, one step, no hold */
    const int exact_inputs = reeval < 0;
    if (exact_inputs) { reeval = 0; nsub = 1; }
    /* jerk from the accelerations at the previous communication point: prev = [t_prev, has_prev, acc x6] */
    int moving = 0;
    for (int i = 0; i < 18; i++) if (u0[i] != 0.0) { moving = 1; break; }
    for (int a = 0; a < 6; a++) jerk[a] = 0.0;
    if (moving && prev[1] != 0.0 && t0 - prev[0] > 0.0)
        for (int a = 0; a < 6; a++) jerk[a] = (u0[3 * a + 2] - prev[2 + a]) / (t0 - prev[0]);
    prev[0] = t0; prev[1] = 1.0;
    for (int a = 0; a < 6; a++) prev[2 + a] = u0[3 * a + 2];
    const int n2 = 2 * r;
    double cf[10], ck[10], u1[18];
    double *f1 = work;             /* r */
    double *g1 = f1 + r;           /* r */
    double *base = g1 + r;         /* 2r */
    double *xt = base + n2;        /* 2r */
    double *B = xt + n2;           /* r * 2r */
    if (reeval) {
        int rot = coeffs(u0, t0, speed, gacc, grav, cf, ck);
        combine(10, r, cf, F, f1);
        if (rot) { form_B(r, ck, KA, B); load_minus_B(r, f1, B, x, gv); }
        else memcpy(gv, f1, sizeof(double) * r);
    }
    for (int j = 1; j <= nsub; j++) {
        double tau = j * hs, t1 = t0 + j * hs;
        if (exact_inputs) memcpy(u1, u0, sizeof(double) * 18);
        else for (int a = 0; a < 6; a++) {
            double p = u0[3 * a], d = u0[3 * a + 1], acc = u0[3 * a + 2], jk = jerk[a];
            u1[3 * a] = p + tau * d + tau * tau / 2 * acc + tau * tau * tau / 6 * jk;
            u1[3 * a + 1] = d + tau * acc + tau * tau / 2 * jk;
            u1[3 * a + 2] = acc + tau * jk;
        }
        int rot = coeffs(u1, t1, speed, gacc, grav, cf, ck);
        combine(10, r, cf, F, f1);
        gemv(n2, n2, Phi, x, base, 0.0);
        gemv(n2, r, G1mG2, gv, base, 1.0);
        if (!rot) {
            memcpy(x, base, sizeof(double) * n2);
            gemv(n2, r, G2, f1, x, 1.0);
            memcpy(gv, f1, sizeof(double) * r);
        } else {
            form_B(r, ck, KA, B);
            memcpy(xt, x, sizeof(double) * n2);
            for (int it = 0; it <= corrections; it++) {
                load_minus_B(r, f1, B, xt, g1);
                memcpy(xt, base, sizeof(double) * n2);
                gemv(n2, r, G2, g1, xt, 1.0);
            }
            load_minus_B(r, f1, B, xt, g1);
            memcpy(x, xt, sizeof(double) * n2);
            memcpy(gv, g1, sizeof(double) * r);
        }
    }
    memcpy(ulast, u1, sizeof(double) * 18);
    if (y) outputs(n2, n_lin, nd, O, disk_y, u1, x, y);
    /* check[0]: sum of squares of the state (non-finite if any entry is); check[1]: max |V z| (V scaled by the
     * linear-range limits, so > 1 means a limit is exceeded) */
    double ss = 0.0;
    for (int i = 0; i < n2; i++) ss += x[i] * x[i];
    check[0] = ss;
    double vm = 0.0;
    for (int i = 0; i < nv; i++) {
        const double *row = V + (size_t)i * r;
        double v = 0.0;
        for (int j = 0; j < r; j++) v += row[j] * x[j];
        v = fabs(v);
        if (v > vm) vm = v;
    }
    check[1] = vm;
    return 0;
}
