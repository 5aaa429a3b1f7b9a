/* FMI 2.0 co-simulation runtime of the native OnboardRotor FMU (no Python at run time).
 *
 * One translation unit: this file includes the compiled step of the library (_kernel.c, the same source
 * rotor_model.kernel loads into Python; no second copy of the formulas) and the dense linear algebra
 * (linalg.c). The model's data (discretisation, load basis, onboard matrices, output rows) are read from
 * resources/model.bin at fmi2Instantiate (format: rotor_model/native/export.py), with magic, version, size,
 * checksum and GUID checks.
 *
 * Semantics are those of rotor_model.cosim.CosimRotor (docs/native_fmu.md): n = ceil(h / dt_internal) equal
 * substeps; each communication step first integrates the step just finished again from its saved start with
 * the inputs interpolated between both ends, then predicts the new step under the input hold (Taylor, with the
 * jerk from the last two communication points); loads integrated as the cubic through four nodes per substep;
 * static equilibrium at the start; outputs computed by the kernel. The weight tables (hold, interpolation) and
 * the loads' curvature term at dt_internal come from the model file; for other substeps the runtime computes
 * the discretisation and the curvature term itself (linalg.c).
 *
 * No global mutable data: every instance owns its model copy, its state and its caches. Nothing aborts the
 * host: every failure is a status with a log message naming the variable and the value.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef M_PI                  /* strict C99 (-std=c99 without _DEFAULT_SOURCE) does not define it */
#define M_PI 3.14159265358979323846
#endif

#include "_kernel.c"
#include "linalg.c"

/* The kernel's API: the one-struct rk_step of _kernel.h, the method of ABI 6 (four load nodes per substep,
 * prediction and correction of a communication step; the discretisation's matrices transposed); another kernel is
 * refused at compile time. */
#if !defined(RK_ABI_VERSION) || RK_ABI_VERSION != 6
#error "fmu_runtime.c is written for the step kernel of RK_ABI_VERSION 6 (rotor_model/_kernel.h)"
#endif
#define MAX_SUBSTEPS 100000     /* the weights of one call are 3 n_sub x 18 doubles (hold and interpolation) */

#define MODEL_MAGIC "ORNMODEL"
#define MODEL_VERSION 2u
#define STATE_MAGIC "ORNSTATE"
#define STATE_VERSION 2u
#define N_INPUTS 18
#define N_DISC 4          /* cached discretisations per instance (fmpy's step sizes jitter in the last bits) */
#define N_INTS 8          /* integer part of the FMU state */

static const char *const INPUT_NAMES[N_INPUTS] = {
    "base_x", "base_x_dot", "base_x_ddot", "base_y", "base_y_dot", "base_y_ddot",
    "base_z", "base_z_dot", "base_z_ddot", "base_rx", "base_rx_dot", "base_rx_ddot",
    "base_ry", "base_ry_dot", "base_ry_ddot", "base_rz", "base_rz_dot", "base_rz_ddot"};
static const char *const CONSTANT_NAMES[3] = {"rotor_speed", "dt_internal", "reduction_f_max"};

enum { MODE_INSTANTIATED = 1, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR };
static const char *const MODE_NAMES[] = {"?", "instantiated", "initialization mode", "step mode",
                                         "terminated", "error"};
enum { FLAG_DISP = 1, FLAG_TILT = 2 };

typedef struct {
    int r, n_lin, nd, nu, nv, n_trans, corrections, grav_default, n_nodes, n_out;
    double speed, g, dt, red, lim_disp, tilt_limit;
    double *Phi, *G1mG2, *G2, *A, *Minv, *Kr, *F0, *SX, *SZ, *md0, *ph0, *KA, *O, *disk_y, *V, *bounds;
    int nh, ni;              /* terms of the hold and interpolation tables */
    double *hold_p, *hold_q, *hold_C, *Q, *interp_p, *interp_q, *interp_C;
    const char **names;
    char *names_block;
    double *data;            /* every array above, one block */      /* n_out output names, then md and phase names per unbalance */
    char *message;           /* stability warning ("" when stable) */
    char guid[41];
    void *blob;
} Model;

/* a discretisation; the kernel takes its matrices transposed (_kernel.h): PhiT = Phi^T (2r x 2r),
 * G1mG2T (r x 2r), G2T (r x 2r), QFT (40 x 2r); the model file holds slot 0's untransposed (transposed at
 * instantiation), the others are transposed when computed */
typedef struct {
    double h;
    double *PhiT, *G1mG2T, *G2T;
    double *Q;               /* 4 x 2r x r: the loads' curvature term for the input matrix [0; Minv] */
    double *QFT;             /* 40 x 2r: [Q_i F^T]^T for the instance's load basis F */
    long qf_stamp;           /* loads_stamp QF was formed for (-1: not yet) */
} Disc;

/* a weight table evaluated at 3 n nodes (3 n x 18 doubles) and what it was evaluated for; with what does not
 * depend on b kept for the next evaluation: the powers a^p of the nodes (3 n x nt, for n and hs) and the
 * coefficients transposed (nt x 18, for the table C) */
typedef struct {
    double *w, *ap, CT[64 * 18];
    long cap;
    int n, variant, ap_n;
    double hs, b, ap_hs;
    const double *ct_of;
} Weights;

/* state: ints [mode, gravity, flags, pending, n_prev, rest, 0...], doubles (layout below), all in one block */
typedef struct {
    uint64_t tag;
    int ints[N_INTS];
    double d[];
} State;

typedef struct {
    Model m;
    const fmi2CallbackFunctions *cb;
    fmi2CallbackFunctions cbcopy;
    char *name;
    int logging;
    int ns;                  /* doubles in the state */
    int ints[N_INTS];
    double *sd;              /* the state's doubles */
    /* views into sd */
    double *t, *t_start, *x, *gv, *ulast, *prev, *u, *y, *md, *ph, *x_s, *g_s, *base_s, *hs_prev;
    double *F;               /* load basis (10 x r): F0 and the unbalance rows from md, ph */
    long loads_stamp;        /* counts the changes of F (the discretisations' QF follow it) */
    double *work, check[2];
    double *colmax;          /* column maxima of the active rows of V (check_limits) */
    Weights hold, interp;    /* the hold's and the interpolation's weights of the last call */
    double *eye, *zeros, *scratch;   /* identity / zero discretisation and scratch state (outputs at init) */
    double *KAT;             /* the model's KA as the kernel takes it (10 r x r: K_j^T, A^T) */
    int colmax_flags;        /* FLAGS they were computed for (-1: not yet) */
    double *backup;          /* the state's doubles before a step (restored when the step fails) */
    int backup_ints[N_INTS]; /* ... and its integers */
    Disc disc[N_DISC];
    int n_disc, next_slot;
    double *disc_work;
} Instance;

static void initial_outputs(Instance *c);

#define MODE(c) ((c)->ints[0])
#define GRAV(c) ((c)->ints[1])
#define FLAGS(c) ((c)->ints[2])
#define PENDING(c) ((c)->ints[3])   /* a predicted step to integrate again at the next communication point */
#define N_PREV(c) ((c)->ints[4])    /* its substeps (of *hs_prev) */
#define REST(c) ((c)->ints[5])      /* the pending step was predicted from inputs all zero at both its communication
                                     * points, with the loads of now (0 in states of earlier builds: not known) */

/* ------------------------------------------------------------------------------------------ utilities */
static void *mem_alloc(const Instance *c, size_t n, size_t size)
{
    if (c && c->cb && c->cb->allocateMemory) return c->cb->allocateMemory(n ? n : 1, size);
    return calloc(n ? n : 1, size);
}

static void mem_free(const Instance *c, void *p)
{
    if (!p) return;
    if (c && c->cb && c->cb->freeMemory) c->cb->freeMemory(p);
    else free(p);
}

static void logv(const fmi2CallbackFunctions *cb, const char *name, int always, fmi2Status status,
                 const char *category, const char *fmt, va_list ap)
{
    if (!cb || !cb->logger || !always) return;
    char buf[2048];
    vsnprintf(buf, sizeof buf, fmt, ap);
    for (char *p = buf; *p; p++) if (*p == '%') *p = '#';   /* the message is a format string for the master */
    cb->logger(cb->componentEnvironment, name ? name : "?", status, category, buf);
}

static void logmsg(const Instance *c, fmi2Status status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const char *cat = status >= fmi2Error ? "logStatusError" : status == fmi2Warning ? "logStatusWarning"
                                                                                       : "logEvents";
    /* errors and warnings are always reported; information only with logging on */
    logv(c->cb, c->name, status >= fmi2Warning || c->logging, status, cat, fmt, ap);
    va_end(ap);
}

static uint64_t fnv1a64(const unsigned char *p, size_t n)
{
    uint64_t h = 0xCBF29CE484222325ull;
    for (size_t i = 0; i < n; i++) { h ^= p[i]; h *= 0x100000001B3ull; }
    return h;
}

static uint32_t rd_u32(const unsigned char *p) { uint32_t v; memcpy(&v, p, 4); return v; }
static uint64_t rd_u64(const unsigned char *p) { uint64_t v; memcpy(&v, p, 8); return v; }
static int32_t rd_i32(const unsigned char *p) { int32_t v; memcpy(&v, p, 4); return v; }
static double rd_f64(const unsigned char *p) { double v; memcpy(&v, p, 8); return v; }

/* "file:///a/b", "file://localhost/a/b" or "file:/a/b" -> "/a/b" with %XX decoded; 0 on failure */
static int uri_to_path(const char *uri, char *out, size_t size)
{
    const char *p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    else if (p[0] != '/') return 0;
    size_t k = 0;
    for (; *p; p++) {
        if (k + 2 >= size) return 0;
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            char *end;
            long v = strtol(hex, &end, 16);
            if (*end) return 0;
            out[k++] = (char)v;
            p += 2;
        } else out[k++] = *p;
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = 0;
    return 1;
}

/* ------------------------------------------------------------------------------------------ model file */
#define HEADER_SIZE (8 + 4 + 4 + 8 + 40 + 14 * 4 + 8 * 8)

/* Read and check resources/model.bin into c->m; returns 0 or -1 (logged). */
static int load_model(Instance *c, const char *path, const char *guid)
{
    FILE *f = fopen(path, "rb");
    if (!f) { logmsg(c, fmi2Error, "fmi2Instantiate: cannot open the model file %s", path); return -1; }
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    fseek(f, 0, SEEK_SET);
    if (len < HEADER_SIZE + 8 || len > (1L << 30)) {
        fclose(f);
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s has %ld bytes; expected at least %d", path, len,
               HEADER_SIZE + 8);
        return -1;
    }
    unsigned char *b = mem_alloc(c, (size_t)len, 1);
    if (!b) { fclose(f); logmsg(c, fmi2Error, "fmi2Instantiate: out of memory"); return -1; }
    size_t got = fread(b, 1, (size_t)len, f);
    fclose(f);
    Model *m = &c->m;
    m->blob = b;
    if (got != (size_t)len) { logmsg(c, fmi2Error, "fmi2Instantiate: short read of %s", path); return -1; }
    if (memcmp(b, MODEL_MAGIC, 8) != 0) {
        logmsg(c, fmi2Error, "fmi2Instantiate: %s is not a native OnboardRotor model file (bad magic)", path);
        return -1;
    }
    uint32_t version = rd_u32(b + 8), hsize = rd_u32(b + 12);
    uint64_t total = rd_u64(b + 16);
    if (version != MODEL_VERSION || hsize != HEADER_SIZE || total != (uint64_t)len) {
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s: format version %u, header %u bytes, size %llu; "
               "expected version %u, header %d bytes, size %ld", path, version, hsize, (unsigned long long)total,
               MODEL_VERSION, HEADER_SIZE, len);
        return -1;
    }
    if (rd_u64(b + len - 8) != fnv1a64(b, (size_t)len - 8)) {
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s: checksum mismatch (file damaged)", path);
        return -1;
    }
    memcpy(m->guid, b + 24, 40);
    m->guid[40] = 0;
    if (!guid || strcmp(guid, m->guid) != 0) {
        logmsg(c, fmi2Error, "fmi2Instantiate: fmuGUID '%s' does not match the model file's GUID '%s'",
               guid ? guid : "(null)", m->guid);
        return -1;
    }
    const unsigned char *p = b + 64;
    int iv[14];
    for (int i = 0; i < 14; i++) iv[i] = rd_i32(p + 4 * i);
    p += 56;
    double dv[8];
    for (int i = 0; i < 8; i++) dv[i] = rd_f64(p + 8 * i);
    p += 64;
    m->r = iv[0]; m->n_lin = iv[1]; m->nd = iv[2]; m->nu = iv[3]; m->nv = iv[4]; m->n_trans = iv[5];
    m->corrections = iv[6]; m->grav_default = iv[7]; m->n_nodes = iv[10]; m->nh = iv[11]; m->ni = iv[12];
    int names_size = iv[8], msg_size = iv[9];
    m->speed = dv[0]; m->g = dv[1]; m->dt = dv[2]; m->red = dv[3]; m->lim_disp = dv[4]; m->tilt_limit = dv[5];
    const int r = m->r;
    if (r < 1 || r > 4096 || m->n_lin < 0 || m->nd < 0 || m->nu < 0 || m->nv < 0 || m->n_trans < 0 ||
        m->n_trans > m->nv || m->corrections < 0 || m->corrections > 16 || names_size < 0 || msg_size < 0 || m->nh < 1 || m->nh > 64 ||
        m->ni < 1 || m->ni > 64 ||
        !(m->dt > 0) || !isfinite(m->speed)) {
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s: inconsistent sizes (r = %d)", path, r);
        return -1;
    }
    const size_t n2 = 2 * (size_t)r;
#define N_ARRAYS 23
    size_t counts[N_ARRAYS] = {n2 * n2, n2 * r, n2 * r, n2 * n2, (size_t)r * r, (size_t)r * r, 6 * (size_t)r,
                               (size_t)m->nu * r, (size_t)m->nu * r, (size_t)m->nu, (size_t)m->nu,
                               10 * (size_t)r * n2, (size_t)(m->n_lin + 2 * m->nd) * n2, (size_t)m->nd,
                               (size_t)m->nv * r, 4 * (size_t)m->nu, (size_t)m->nh, (size_t)m->nh,
                               36 * (size_t)m->nh, 4 * n2 * r, (size_t)m->ni, (size_t)m->ni, 18 * (size_t)m->ni};
    size_t need = HEADER_SIZE + 8 + (size_t)names_size + (size_t)msg_size;
    for (int i = 0; i < N_ARRAYS; i++) need += 8 * counts[i];
    if (need != (size_t)len) {
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s: %ld bytes, the sizes in its header need %zu", path,
               len, need);
        return -1;
    }
    /* the arrays: copied into aligned memory */
    size_t nd_total = 0;
    for (int i = 0; i < N_ARRAYS; i++) nd_total += counts[i];
    double *arr = mem_alloc(c, nd_total, sizeof(double));
    if (!arr) { logmsg(c, fmi2Error, "fmi2Instantiate: out of memory"); return -1; }
    memcpy(arr, p, nd_total * sizeof(double));
    p += nd_total * sizeof(double);
    m->data = arr;
    double **dst[N_ARRAYS] = {&m->Phi, &m->G1mG2, &m->G2, &m->A, &m->Minv, &m->Kr, &m->F0, &m->SX, &m->SZ,
                              &m->md0, &m->ph0, &m->KA, &m->O, &m->disk_y, &m->V, &m->bounds, &m->hold_p,
                              &m->hold_q, &m->hold_C, &m->Q, &m->interp_p, &m->interp_q, &m->interp_C};
    double *q = arr;
    for (int i = 0; i < N_ARRAYS; i++) { *dst[i] = q; q += counts[i]; }
#undef N_ARRAYS
    for (size_t i = 0; i < nd_total; i++)
        if (!isfinite(arr[i])) {
            logmsg(c, fmi2Error, "fmi2Instantiate: model file %s holds a non-finite number", path);
            return -1;
        }
    m->n_out = m->n_lin + 3 * m->nd;
    int n_names = m->n_out + 2 * m->nu;
    m->names = mem_alloc(c, (size_t)n_names, sizeof(char *));
    char *names = m->names_block = mem_alloc(c, (size_t)names_size + (size_t)msg_size + 2, 1);
    if (!m->names || !names) { logmsg(c, fmi2Error, "fmi2Instantiate: out of memory"); return -1; }
    memcpy(names, p, (size_t)names_size);
    names[names_size] = 0;
    int k = 0;
    for (int i = 0; i < names_size && k < n_names; k++) {
        m->names[k] = names + i;
        i += (int)strlen(names + i) + 1;
    }
    if (k != n_names || (names_size > 0 && names[names_size - 1] != 0)) {
        logmsg(c, fmi2Error, "fmi2Instantiate: model file %s: %d variable names, expected %d", path, k, n_names);
        return -1;
    }
    m->message = names + names_size + 1;
    memcpy(m->message, p + names_size, (size_t)msg_size);
    m->message[msg_size] = 0;
    mem_free(c, b);
    m->blob = NULL;
    return 0;
}

/* -------------------------------------------------------------------------------------- instance layout */
static void rebuild_loads(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r;
    memcpy(c->F, m->F0, sizeof(double) * 6 * (size_t)r);
    double *Xs = c->F + 6 * r, *Xc = Xs + r, *Zc = Xc + r, *Zs = Zc + r;
    for (int i = 0; i < r; i++) {
        double xs = 0.0, xc = 0.0, zc = 0.0, zs = 0.0;
        for (int j = 0; j < m->nu; j++) {
            const double ph = c->ph[j] * (M_PI / 180.0);        /* math.radians */
            const double a = c->md[j] * cos(ph), s = c->md[j] * sin(ph);
            xs += m->SX[(size_t)j * r + i] * a; xc += m->SX[(size_t)j * r + i] * s;
            zs += m->SZ[(size_t)j * r + i] * a; zc += m->SZ[(size_t)j * r + i] * s;
        }
        Xs[i] = xs; Xc[i] = xc; Zc[i] = zc; Zs[i] = zs;
    }
    c->loads_stamp++;        /* every discretisation's QF is formed again for this F */
}

/* start values: inputs 0, unbalances and gravity of the build, time 0, nothing computed yet */
static void start_values(Instance *c)
{
    memset(c->sd, 0, sizeof(double) * (size_t)c->ns);
    memset(c->ints, 0, sizeof c->ints);
    MODE(c) = MODE_INSTANTIATED;
    GRAV(c) = c->m.grav_default;
    memcpy(c->md, c->m.md0, sizeof(double) * (size_t)c->m.nu);
    memcpy(c->ph, c->m.ph0, sizeof(double) * (size_t)c->m.nu);
    rebuild_loads(c);
}

/* AT (n x m) = A^T of A (m x n, leading dimension lda) */
static void transpose(int m, int n, const double *A, size_t lda, double *AT)
{
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) AT[(size_t)j * m + i] = A[(size_t)i * lda + j];
}

/* d's PhiT, G1mG2T, G2T in the block T (8 r^2 doubles, in that order), transposed from Phi, G1mG2, G2 */
static void set_disc(Disc *d, int r, double *T, const double *Phi, const double *G1mG2, const double *G2)
{
    const int n2 = 2 * r;
    d->PhiT = T; d->G1mG2T = T + (size_t)n2 * n2; d->G2T = d->G1mG2T + (size_t)n2 * r;
    transpose(n2, n2, Phi, n2, d->PhiT);
    transpose(n2, r, G1mG2, r, d->G1mG2T);
    transpose(n2, r, G2, r, d->G2T);
}

static int layout(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r;
    /* t, t_start, x (2r), gv (r), ulast (18), prev (20: t, has, inputs (18) at the previous communication
     * point), u (18), y (n_out), md (nu), ph (nu), x_s (2r), g_s (r), base_s (2r) (the start of the predicted
     * step), hs_prev (its substep) */
    c->ns = 2 + 3 * r + 18 + 20 + 18 + m->n_out + 2 * m->nu + 5 * r + 1;
    c->sd = mem_alloc(c, (size_t)c->ns, sizeof(double));
    c->backup = mem_alloc(c, (size_t)c->ns, sizeof(double));
    c->F = mem_alloc(c, 10 * (size_t)r, sizeof(double));
    c->work = mem_alloc(c, (size_t)RK_WORK_SIZE(r), sizeof(double));
    c->colmax = mem_alloc(c, (size_t)r, sizeof(double));
    c->colmax_flags = -1;
    if (!c->sd || !c->backup || !c->F || !c->work || !c->colmax) return -1;
    const size_t n2 = 2 * (size_t)r;
    c->eye = mem_alloc(c, n2 * n2, sizeof(double));
    c->zeros = mem_alloc(c, n2 * (r > 40 ? (size_t)r : 40), sizeof(double));   /* G1mG2, G2 and QF of zero */
    c->scratch = mem_alloc(c, 8 * (size_t)r + 18 + 54, sizeof(double));
    c->KAT = mem_alloc(c, 10 * (size_t)r * r, sizeof(double));
    c->disc[0].PhiT = mem_alloc(c, n2 * n2 + 2 * n2 * r + 40 * n2, sizeof(double));   /* PhiT, G1mG2T, G2T, QFT */
    if (!c->eye || !c->zeros || !c->scratch || !c->disc[0].PhiT || !c->KAT) return -1;
    for (int j = 0; j < 10; j++)         /* block j of KA: [K_j 0] (j < 9), [0 A] (j = 9) */
        transpose(r, r, m->KA + (size_t)j * r * n2 + (j == 9 ? r : 0), n2, c->KAT + (size_t)j * r * r);
    for (size_t i = 0; i < n2; i++) c->eye[i * n2 + i] = 1.0;
    double *p = c->sd;
    c->t = p++; c->t_start = p++;
    c->x = p; p += 2 * r;
    c->gv = p; p += r;
    c->ulast = p; p += 18;
    c->prev = p; p += 20;
    c->u = p; p += 18;
    c->y = p; p += m->n_out;
    c->md = p; p += m->nu;
    c->ph = p; p += m->nu;
    c->x_s = p; p += 2 * r;
    c->g_s = p; p += r;
    c->base_s = p; p += 2 * r;
    c->hs_prev = p; p += 1;
    c->disc[0].h = m->dt;
    set_disc(&c->disc[0], r, c->disc[0].PhiT, m->Phi, m->G1mG2, m->G2);
    c->disc[0].Q = m->Q; c->disc[0].QFT = c->disc[0].G2T + n2 * r;
    c->disc[0].qf_stamp = -1;
    c->n_disc = 1;
    return 0;
}

static void free_instance(Instance *c)
{
    if (!c) return;
    for (int i = 0; i < N_DISC; i++) mem_free(c, c->disc[i].PhiT);     /* NULL when not allocated */
    mem_free(c, c->disc_work);
    mem_free(c, c->sd);
    mem_free(c, c->backup);
    mem_free(c, c->F);
    mem_free(c, c->work);
    mem_free(c, c->KAT);
    mem_free(c, c->colmax);
    mem_free(c, c->hold.w);
    mem_free(c, c->interp.w);
    mem_free(c, c->hold.ap);
    mem_free(c, c->interp.ap);
    mem_free(c, c->eye);
    mem_free(c, c->zeros);
    mem_free(c, c->scratch);
    mem_free(c, c->m.names_block);
    mem_free(c, (void *)c->m.names);
    mem_free(c, c->m.data);
    mem_free(c, c->m.blob);
    mem_free(c, c->name);
    const fmi2CallbackFunctions cb = c->cbcopy;
    if (cb.freeMemory) cb.freeMemory(c);
    else free(c);
}

/* ------------------------------------------------------------------------------------------ life cycle */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible;
    const char *name = instanceName ? instanceName : "?";
    if (!functions) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: this FMU supports co-simulation only (fmuType = fmi2CoSimulation)");
        return NULL;
    }
    Instance *c = functions->allocateMemory ? functions->allocateMemory(1, sizeof(Instance))
                                            : calloc(1, sizeof(Instance));
    if (!c) return NULL;
    memset(c, 0, sizeof *c);
    c->cbcopy = *functions;
    c->cb = &c->cbcopy;
    c->logging = loggingOn ? 1 : 0;
    c->name = mem_alloc(c, strlen(name) + 1, 1);
    if (c->name) strcpy(c->name, name);
    char dir[4096], path[4200];
    if (!fmuResourceLocation || !uri_to_path(fmuResourceLocation, dir, sizeof dir)) {
        logmsg(c, fmi2Error, "fmi2Instantiate: fmuResourceLocation '%s' is not a file URI of the FMU's resources/",
               fmuResourceLocation ? fmuResourceLocation : "(null)");
        free_instance(c);
        return NULL;
    }
    snprintf(path, sizeof path, "%s/model.bin", dir);
    if (load_model(c, path, fmuGUID) != 0 || layout(c) != 0) {
        logmsg(c, fmi2Error, "fmi2Instantiate: instance '%s' not created", name);
        free_instance(c);
        return NULL;
    }
    start_values(c);
    logmsg(c, fmi2OK, "instantiated from %s (r = %d, speed %.17g rad/s, dt_internal %.17g s)", path, c->m.r,
           c->m.speed, c->m.dt);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free_instance((Instance *)c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c_, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        const char *s = categories ? categories[i] : NULL;
        if (!s || (strcmp(s, "logStatusError") && strcmp(s, "logStatusWarning") && strcmp(s, "logEvents"))) {
            logmsg(c, fmi2Error, "fmi2SetDebugLogging: unknown log category '%s' (expected logStatusError, "
                   "logStatusWarning or logEvents)", s ? s : "(null)");
            return fmi2Error;
        }
    }
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

static int require_mode(Instance *c, const char *fn, int allowed_mask)
{
    if (!c) return 0;
    if (allowed_mask & (1 << MODE(c))) return 1;
    logmsg(c, fmi2Error, "%s: not allowed in %s", fn, MODE_NAMES[MODE(c)]);
    return 0;
}
#define M_(x) (1 << (x))

fmi2Status fmi2SetupExperiment(fmi2Component c_, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = c_;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!require_mode(c, "fmi2SetupExperiment", M_(MODE_INSTANTIATED))) return fmi2Error;
    if (!isfinite(startTime)) {
        logmsg(c, fmi2Error, "fmi2SetupExperiment: startTime: expected a finite value [s], got %g", startTime);
        return fmi2Error;
    }
    *c->t_start = *c->t = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c_)
{
    Instance *c = c_;
    if (!require_mode(c, "fmi2EnterInitializationMode", M_(MODE_INSTANTIATED))) return fmi2Error;
    MODE(c) = MODE_INIT;
    return fmi2OK;
}

/* static equilibrium at t0 under the inputs u (Stepper.equilibrium): (Kr + K*(t0)) z = f, velocity 0 */
static int equilibrium(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r, n2 = 2 * r;
    double cf[10], ck[10];
    int rot = rk_coefficients(c->u, *c->t, m->speed, m->g, GRAV(c), cf, ck);
    double *K = mem_alloc(c, (size_t)r * r + r, sizeof(double));
    if (!K) return -1;
    double *f = K + (size_t)r * r;
    memcpy(K, m->Kr, sizeof(double) * (size_t)r * r);
    if (rot)
        for (int j = 0; j < 9; j++)
            for (int i = 0; i < r; i++)
                for (int k = 0; k < r; k++) K[(size_t)i * r + k] += ck[j] * m->KA[((size_t)j * r + i) * n2 + k];
    for (int i = 0; i < r; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += cf[j] * m->F0[(size_t)j * r + i];
        f[i] = s;
    }
    int rc = lu_solve(r, K, f, 1);
    if (rc == 0) {
        memcpy(c->x, f, sizeof(double) * r);
        memset(c->x + r, 0, sizeof(double) * r);
    }
    mem_free(c, K);
    return rc;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c_)
{
    Instance *c = c_;
    if (!require_mode(c, "fmi2ExitInitializationMode", M_(MODE_INIT))) return fmi2Error;
    if (equilibrium(c) != 0) {
        logmsg(c, fmi2Error, "fmi2ExitInitializationMode: the static equilibrium at t = %.17g s has no solution "
               "(singular stiffness under the inputs given)", *c->t);
        MODE(c) = MODE_ERROR;
        return fmi2Error;
    }
    memcpy(c->ulast, c->u, sizeof(double) * 18);
    memset(c->prev, 0, sizeof(double) * 20);      /* no previous communication point yet */
    memset(c->gv, 0, sizeof(double) * c->m.r);    /* re-evaluated at the first step (nothing pending) */
    PENDING(c) = 0; N_PREV(c) = 0; REST(c) = 0; *c->hs_prev = 0.0;
    initial_outputs(c);
    FLAGS(c) = 0;
    MODE(c) = MODE_STEP;
    if (c->m.message[0]) logmsg(c, fmi2Warning, "model validity: %s", c->m.message);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c_)
{
    Instance *c = c_;
    if (!require_mode(c, "fmi2Terminate", M_(MODE_STEP) | M_(MODE_ERROR))) return fmi2Error;
    MODE(c) = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c_)
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    start_values(c);
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------ variables */
/* value references: 0..17 inputs, 18.. outputs, then md, phase per unbalance, the three constants, and the
 * Boolean gravity_on (all numbered in one sequence; modelDescription.xml written by rotor_model.native) */
static int vr_out0(const Instance *c) { (void)c; return N_INPUTS; }
static int vr_par0(const Instance *c) { return N_INPUTS + c->m.n_out; }
static int vr_const0(const Instance *c) { return vr_par0(c) + 2 * c->m.nu; }
static int vr_gravity(const Instance *c) { return vr_const0(c) + 3; }

static const char *real_name(const Instance *c, fmi2ValueReference vr)
{
    long v = (long)vr;
    if (v < N_INPUTS) return INPUT_NAMES[v];
    if (v < vr_par0(c)) return c->m.names[v - vr_out0(c)];
    if (v < vr_const0(c)) return c->m.names[c->m.n_out + (v - vr_par0(c))];
    if (v < vr_gravity(c)) return CONSTANT_NAMES[v - vr_const0(c)];
    return NULL;
}

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    if (nvr && (!vr || !value)) { logmsg(c, fmi2Error, "fmi2GetReal: NULL array"); return fmi2Error; }
    for (size_t i = 0; i < nvr; i++) {
        long v = (long)vr[i];
        if (v < N_INPUTS) value[i] = c->u[v];
        else if (v < vr_par0(c)) value[i] = c->y[v - vr_out0(c)];
        else if (v < vr_const0(c)) {
            int k = (int)(v - vr_par0(c));
            value[i] = (k % 2 == 0) ? c->md[k / 2] : c->ph[k / 2];
        } else if (v < vr_gravity(c)) {
            int k = (int)(v - vr_const0(c));
            value[i] = k == 0 ? c->m.speed : k == 1 ? c->m.dt : c->m.red;
        } else {
            logmsg(c, fmi2Error, "fmi2GetReal: value reference %u is not a Real variable of this FMU (Reals are 0 "
                   "to %d)", vr[i], vr_gravity(c) - 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    if (!require_mode(c, "fmi2SetReal", M_(MODE_INSTANTIATED) | M_(MODE_INIT) | M_(MODE_STEP))) return fmi2Error;
    if (nvr && (!vr || !value)) { logmsg(c, fmi2Error, "fmi2SetReal: NULL array"); return fmi2Error; }
    /* check everything first: a rejected call changes nothing */
    for (size_t i = 0; i < nvr; i++) {
        long v = (long)vr[i];
        double x = value[i];
        const char *name = real_name(c, vr[i]);
        if (!name) {
            logmsg(c, fmi2Error, "fmi2SetReal: value reference %u is not a Real variable of this FMU", vr[i]);
            return fmi2Error;
        }
        if (v >= N_INPUTS && v < vr_par0(c)) {
            logmsg(c, fmi2Error, "fmi2SetReal: %s (value reference %u) is an output and cannot be set (value %.17g)",
                   name, vr[i], x);
            return fmi2Error;
        }
        if (v >= vr_const0(c)) {
            const double cur = v == vr_const0(c) ? c->m.speed : v == vr_const0(c) + 1 ? c->m.dt : c->m.red;
            if (x == cur) continue;     /* setting a constant to its value is harmless */
            logmsg(c, fmi2Error, "fmi2SetReal: %s is a constant of this native FMU (built for %.17g); got %.17g: "
                   "rebuild the FMU with the value wanted (python -m rotor_model.native --help)", name, cur, x);
            return fmi2Error;
        }
        if (!isfinite(x)) {
            logmsg(c, fmi2Error, "fmi2SetReal: %s: expected a finite value, got %g", name, x);
            return fmi2Error;
        }
        if (v >= vr_par0(c)) {
            int k = (int)(v - vr_par0(c));
            const double *bd = c->m.bounds + 4 * (k / 2) + 2 * (k % 2);
            double lo = bd[0], hi = bd[1];
            if (x < lo || x > hi) {
                logmsg(c, fmi2Error, "fmi2SetReal: %s: expected a value in [%g, %g] %s, got %.17g", name, lo, hi,
                       (k % 2 == 0) ? "kg.m" : "deg", x);
                return fmi2Error;
            }
        }
    }
    int loads = 0;
    for (size_t i = 0; i < nvr; i++) {
        long v = (long)vr[i];
        if (v < N_INPUTS) c->u[v] = value[i];
        else if (v >= vr_par0(c) && v < vr_const0(c)) {
            int k = (int)(v - vr_par0(c));
            if (k % 2 == 0) c->md[k / 2] = value[i]; else c->ph[k / 2] = value[i];
            loads = 1;
        }
    }
    if (loads) { rebuild_loads(c); REST(c) = 0; }   /* the pending prediction had the loads before */
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if ((long)vr[i] != vr_gravity(c)) {
            logmsg(c, fmi2Error, "fmi2GetBoolean: value reference %u is not a Boolean variable of this FMU (the "
                   "only one is gravity_on, %d)", vr[i], vr_gravity(c));
            return fmi2Error;
        }
        value[i] = GRAV(c) ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    if (!require_mode(c, "fmi2SetBoolean", M_(MODE_INSTANTIATED) | M_(MODE_INIT) | M_(MODE_STEP))) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if ((long)vr[i] != vr_gravity(c)) {
            logmsg(c, fmi2Error, "fmi2SetBoolean: value reference %u is not a Boolean variable of this FMU (the "
                   "only one is gravity_on, %d)", vr[i], vr_gravity(c));
            return fmi2Error;
        }
        if (value[i] != fmi2True && value[i] != fmi2False) {
            logmsg(c, fmi2Error, "fmi2SetBoolean: gravity_on: expected fmi2True (1) or fmi2False (0), got %d",
                   (int)value[i]);
            return fmi2Error;
        }
        if (MODE(c) == MODE_STEP && (value[i] != 0) != (GRAV(c) != 0)) {
            logmsg(c, fmi2Error, "fmi2SetBoolean: gravity_on is fixed (variability 'fixed'): it can only be set "
                   "before fmi2ExitInitializationMode; got %d after it (current value %d)", (int)value[i], GRAV(c));
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) GRAV(c) = value[i] ? 1 : 0;
    return fmi2OK;
}

static fmi2Status no_vars(Instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr)
{
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logmsg(c, fmi2Error, "%s: value reference %u: this FMU has no variable of this type", fn, vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ (void)value; return no_vars(c, "fmi2GetInteger", vr, nvr); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ (void)value; return no_vars(c, "fmi2SetInteger", vr, nvr); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ (void)value; return no_vars(c, "fmi2GetString", vr, nvr); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ (void)value; return no_vars(c, "fmi2SetString", vr, nvr); }

/* ------------------------------------------------------------------------------------------ stepping */
/* x^e for the integer exponents of the weight tables (repeated products; pow otherwise) */
static double ipow(double x, double e)
{
    if (e == floor(e) && fabs(e) <= 16.0) {
        int k = (int)fabs(e);
        double v = 1.0;
        for (int i = 0; i < k; i++) v *= x;
        return e < 0 ? 1.0 / v : v;
    }
    return pow(x, e);
}

/* A weight table of the model file (exponents p, q and coefficients C of nt terms per entry, 18 entries;
 * rotor_model.native.export.hold_table / interpolation_table) evaluated at the 3 n nodes of n substeps of hs,
 * node i = 0 .. 3n - 1 at a = (i + 1) (hs / 3) / dt_internal, with b = (the other length) / dt_internal
 * (b = 0: no previous point, the terms without b only), into w (3 n x 18, the kernel's layout). The last
 * call's weights are kept when n, hs, b and the table are the same. Each entry is summed over the terms in their
 * order from 0 (entries side by side: the e loop vectorizes), so the weights do not depend on what was kept.
 * Returns 0 or -1 (out of memory). */
static int table_weights(Instance *c, Weights *w, const double *p, const double *q, const double *C, int nt,
                         int variant, int n, double hs, double b)
{
    if (w->w && w->n == n && w->hs == hs && w->b == b && w->variant == variant) return 0;
    const long rows = 3 * (long)n;
    if (w->cap < rows) {
        mem_free(c, w->w);
        mem_free(c, w->ap);
        w->w = mem_alloc(c, (size_t)rows * 18, sizeof(double));
        w->ap = mem_alloc(c, (size_t)rows * (size_t)nt, sizeof(double));
        w->cap = w->w && w->ap ? rows : 0;
        w->n = 0;
        w->ap_n = 0;
        if (!w->cap) return -1;
    }
    const double h3 = hs / 3.0, dt = c->m.dt;
    if (w->ap_n != n || w->ap_hs != hs) {
        for (long i = 0; i < rows; i++) {
            const double a = (double)(i + 1) * h3 / dt;
            for (int k = 0; k < nt; k++) w->ap[i * nt + k] = ipow(a, p[k]);
        }
        w->ap_n = n; w->ap_hs = hs;
    }
    if (w->ct_of != C) {
        for (int k = 0; k < nt; k++)
            for (int e = 0; e < 18; e++) w->CT[k * 18 + e] = C[(size_t)e * nt + k];
        w->ct_of = C;
    }
    double bq[64];
    for (int k = 0; k < nt; k++) bq[k] = b > 0.0 ? ipow(b, -q[k]) : (q[k] == 0.0 ? 1.0 : 0.0);
    for (long i = 0; i < rows; i++) {
        double s[18] = {0.0};
        for (int k = 0; k < nt; k++) {
            const double mono = w->ap[i * nt + k] * bq[k];
            const double *ct = w->CT + k * 18;
            for (int e = 0; e < 18; e++) s[e] += ct[e] * mono;
        }
        memcpy(w->w + i * 18, s, sizeof s);
    }
    w->n = n; w->hs = hs; w->b = b; w->variant = variant;
    return 0;
}

/* the kernel's struct for this instance with the discretisation d (mode and step fields are the caller's) */
static void kernel_struct(Instance *c, const Disc *d, rk_step *s)
{
    const Model *m = &c->m;
    memset(s, 0, sizeof *s);
    s->abi = RK_ABI_VERSION; s->r = m->r; s->n_lin = m->n_lin; s->n_disk = m->nd; s->n_valid = 0;
    s->corrections = m->corrections; s->gravity = GRAV(c); s->speed = m->speed; s->g = m->g;
    s->PhiT = d->PhiT; s->G1mG2T = d->G1mG2T; s->G2T = d->G2T; s->QFT = d->QFT; s->F = c->F; s->KAT = c->KAT; s->O = m->O;
    s->disk_y = m->disk_y; s->V = NULL;
    s->x = c->x; s->g_rhs = c->gv; s->x_s = c->x_s; s->g_s = c->g_s; s->base_s = c->base_s; s->u = c->u;
    s->u_last = c->ulast; s->y = c->y; s->check = c->check; s->work = c->work;
}

static Disc *discretization(Instance *c, double hs);

/* One communication step from t over n substeps of hs with the inputs received at t, as
 * rotor_model.solvers.stepper.Stepper.advance runs it in the kernel: the step just finished (pending: its end
 * is t) integrated again from its saved start with the inputs interpolated between both ends (in its own call,
 * RK_CORRECT, when its substep was another), then the prediction under the hold; the outputs at the end. The
 * linear-range check is done in check_limits (same rows, same test as the kernel's). Returns 0 or -1. */
static int kernel_step(Instance *c, double t, double hs, int n)
{
    const Model *m = &c->m;
    /* the hold's previous point counts only when an input is non-zero (Stepper.advance) */
    int moving = 0;
    for (int i = 0; i < 18; i++) if (c->u[i] != 0.0) { moving = 1; break; }
    const double zero_prev[18] = {0};
    const int has_prev = c->prev[1] != 0.0;
    const double dtp = has_prev && moving && t - c->prev[0] > 0.0 ? t - c->prev[0] : 0.0;
    const int n_prev = N_PREV(c);
    const double hs_prev = *c->hs_prev;
    const int pending = PENDING(c) && has_prev && n_prev >= 1 && hs_prev > 0.0
                        && fabs(t - (c->prev[0] + n_prev * hs_prev)) <= 1e-6 * hs_prev;
    const int same = pending && fabs(hs_prev - hs) <= 1e-12 * hs;
    /* Base at rest: inputs all zero at this point and at the two before. The correction of the step just
     * finished would integrate it again with the inputs of its prediction (zero at every node, as any weights
     * give zero from zero inputs), the same discretisation, loads and start; only its node times, recomputed
     * from t instead of carried from the prediction's start, may differ in their last bit (the unbalance's
     * phase, ~1e-16 relative). The prediction is kept (and g re-evaluated at t, as the correction's end gives
     * it): the step at rest costs one integration instead of two. */
    const double *up = has_prev ? c->prev + 2 : zero_prev;
    int up_zero = 1;
    for (int i = 0; i < 18; i++) if (up[i] != 0.0) { up_zero = 0; break; }
    const int keep = same && REST(c) && !moving;
    if (table_weights(c, &c->hold, m->hold_p, m->hold_q, m->hold_C + (dtp > 0.0 ? 18 * (size_t)m->nh : 0), m->nh,
                      dtp > 0.0, n, hs, dtp / m->dt) != 0)
        return -1;
    if (pending && !keep && table_weights(c, &c->interp, m->interp_p, m->interp_q, m->interp_C, m->ni, 0, n_prev, hs_prev,
                                 n_prev * hs_prev / m->dt) != 0)
        return -1;
    rk_step s;
    if (pending && !same) {
        const Disc *dp = discretization(c, hs_prev);
        if (!dp) return -1;
        kernel_struct(c, dp, &s);
        s.mode = RK_CORRECT; s.n_sub = n_prev; s.t0 = t; s.hs = hs_prev; s.u_prev = up;
        s.interp = c->interp.w; s.n_prev = n_prev; s.pending = 1;
        if (rk_advance(&s) != RK_OK) return -1;
    }
    const Disc *d = discretization(c, hs);
    if (!d) return -1;
    kernel_struct(c, d, &s);
    s.mode = RK_HOLD; s.n_sub = n; s.t0 = t; s.hs = hs; s.u_prev = up;
    s.hold = c->hold.w;
    const int again = same && !keep;
    s.interp = again ? c->interp.w : NULL; s.n_prev = again ? n_prev : 0; s.pending = again;
    if (rk_advance(&s) != RK_OK) return -1;
    PENDING(c) = 1; N_PREV(c) = n; REST(c) = !moving && up_zero; *c->hs_prev = hs;
    c->prev[0] = t; c->prev[1] = 1.0;
    memcpy(c->prev + 2, c->u, sizeof(double) * 18);
    return 0;
}

/* The outputs for the state and inputs at initialisation, by the kernel's own output code: an exact-input call
 * on a copy of the state with Phi = I and Gamma1 - Gamma2 = Gamma2 = QF = 0 leaves the state as it is and
 * evaluates the outputs at the inputs u. */
static void initial_outputs(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r;
    double *x = c->scratch, *g = x + 2 * r, *ul = g + r, *iw = ul + 18;
    memcpy(x, c->x, sizeof(double) * 2 * (size_t)r);
    memset(g, 0, sizeof(double) * (size_t)r);
    memset(iw, 0, sizeof(double) * 54);          /* interior nodes: their loads meet QF = 0 */
    Disc d0 = {0.0, c->eye, c->zeros, c->zeros, NULL, c->zeros, 0};
    rk_step s;
    kernel_struct(c, &d0, &s);
    s.mode = RK_EXACT; s.n_sub = 1; s.t0 = *c->t; s.hs = 0.0; s.x = x; s.g_rhs = g; s.u_prev = c->u;
    s.interp = iw; s.u_last = ul; s.x_s = s.g_s = s.base_s = NULL;
    rk_advance(&s);
}

/* QF = [Q_0 F^T, .., Q_3 F^T] (2r x 40) of d for the instance's load basis F (10 x r), stored transposed */
static void form_qf(Instance *c, Disc *d)
{
    const int r = c->m.r, n2 = 2 * r;
    for (int k = 0; k < 4; k++) {
        const double *Qk = d->Q + (size_t)k * n2 * r;
        for (int i = 0; i < n2; i++) {
            const double *row = Qk + (size_t)i * r;
            for (int l = 0; l < 10; l++) {
                const double *f = c->F + (size_t)l * r;
                double v = 0.0;
                for (int j = 0; j < r; j++) v += row[j] * f[j];
                d->QFT[(size_t)(10 * k + l) * n2 + i] = v;
            }
        }
    }
    d->qf_stamp = c->loads_stamp;
}

/* The discretisation for the substep hs: the exported one (slot 0), one computed before (kept in up to
 * N_DISC - 1 slots, reused round robin), or computed now (foh_discretize, load_curvature); its QF formed for the
 * current load basis. NULL when out of memory or not finite. */
static Disc *discretization(Instance *c, double hs)
{
    Disc *d = NULL;
    for (int i = 0; i < c->n_disc && !d; i++)
        if (fabs(c->disc[i].h - hs) <= 1e-9 * hs) d = &c->disc[i];
    if (!d) {
        const int r = c->m.r;
        const size_t n2 = 2 * (size_t)r;
        const size_t nw = 9 * 36 * (size_t)r * r + 6 * (size_t)r;     /* then Phi, G1mG2, G2 before transposing */
        if (!c->disc_work) {
            c->disc_work = mem_alloc(c, nw + n2 * n2 + 2 * n2 * r, sizeof(double));
            if (!c->disc_work) return NULL;
        }
        int slot = c->n_disc < N_DISC ? c->n_disc : 1 + (c->next_slot++ % (N_DISC - 1));
        d = &c->disc[slot];
        if (slot == c->n_disc) {
            d->PhiT = mem_alloc(c, n2 * n2 + 2 * n2 * r + 4 * n2 * r + 40 * n2, sizeof(double));
            if (!d->PhiT) return NULL;
            d->Q = d->PhiT + n2 * n2 + 2 * n2 * r;
            d->QFT = d->Q + 4 * n2 * r;
            c->n_disc++;
        }
        d->h = -1.0;
        d->qf_stamp = -1;
        double *Phi = c->disc_work + nw, *G1mG2 = Phi + n2 * n2, *G2 = G1mG2 + n2 * r;
        if (foh_discretize(r, c->m.A, c->m.Minv, hs, Phi, G1mG2, G2, c->disc_work) != 0) return NULL;
        set_disc(d, r, d->PhiT, Phi, G1mG2, G2);
        if (load_curvature(r, c->m.A, c->m.Minv, hs, d->Q, c->disc_work) != 0) return NULL;
        d->h = hs;
    }
    if (d->qf_stamp != c->loads_stamp) form_qf(c, d);
    return d;
}

/* Rows of V (scaled by their limits) not reported yet: all, the tilts only, the displacements only, none. */
static void active_rows(const Instance *c, const double **V, int *nv)
{
    const Model *m = &c->m;
    *V = m->V;
    *nv = m->nv;
    if ((FLAGS(c) & FLAG_DISP) && (FLAGS(c) & FLAG_TILT)) *nv = 0;
    else if (FLAGS(c) & FLAG_DISP) { *V = m->V + (size_t)m->n_trans * m->r; *nv = m->nv - m->n_trans; }
    else if (FLAGS(c) & FLAG_TILT) *nv = m->n_trans;
}

/* 1 when a not yet reported row of |V z| exceeds 1 (the kernel's check[1] > 1 test, CosimRotor's). First the
 * bound sum_j max_i |V_ij| |z_j| >= max_i |(V z)_i| (r products instead of nv r): only when it exceeds 1 are the
 * rows evaluated. */
static int check_limits(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r;
    if (c->colmax_flags != FLAGS(c)) {
        const double *V;
        int nv;
        active_rows(c, &V, &nv);
        for (int j = 0; j < r; j++) {
            double mx = 0.0;
            for (int i = 0; i < nv; i++) mx = fmax(mx, fabs(V[(size_t)i * r + j]));
            c->colmax[j] = mx;
        }
        c->colmax_flags = FLAGS(c);
    }
    double bound = 0.0;
    for (int j = 0; j < r; j++) bound += c->colmax[j] * fabs(c->x[j]);
    if (!(bound > 1.0)) return 0;
    const double *V;
    int nv;
    active_rows(c, &V, &nv);
    for (int i = 0; i < nv; i++) {
        const double *row = V + (size_t)i * r;
        double v = 0.0;
        for (int j = 0; j < r; j++) v += row[j] * c->x[j];
        if (fabs(v) > 1.0) return 1;
    }
    return 0;
}

static void validity(Instance *c)
{
    const Model *m = &c->m;
    const int r = m->r;
    double dmax = 0.0, tmax = 0.0;
    for (int i = 0; i < m->nv; i++) {
        const double *row = m->V + (size_t)i * r;
        double v = 0.0;
        for (int j = 0; j < r; j++) v += row[j] * c->x[j];
        v = fabs(v);
        if (i < m->n_trans) { if (v * m->lim_disp > dmax) dmax = v * m->lim_disp; }
        else if (v * m->tilt_limit > tmax) tmax = v * m->tilt_limit;
    }
    if (dmax > m->lim_disp && !(FLAGS(c) & FLAG_DISP)) {
        FLAGS(c) |= FLAG_DISP;
        logmsg(c, fmi2Warning, "model validity: t = %g s: relative displacement %.4g m exceeds the linear-range "
               "limit %g m (shaft outer diameter); results are outside the linear model's validity (reported once "
               "per run)", *c->t, dmax, m->lim_disp);
    }
    if (tmax > m->tilt_limit && !(FLAGS(c) & FLAG_TILT)) {
        FLAGS(c) |= FLAG_TILT;
        logmsg(c, fmi2Warning, "model validity: t = %g s: section tilt %.4g rad exceeds the linear-range limit %g "
               "rad (reported once per run)", *c->t, tmax, m->tilt_limit);
    }
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = c_;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!require_mode(c, "fmi2DoStep", M_(MODE_STEP))) return fmi2Error;
    const Model *m = &c->m;
    if (!(isfinite(h) && h > 0)) {
        logmsg(c, fmi2Error, "fmi2DoStep: communication step size: expected a finite value > 0 s, got %.17g", h);
        return fmi2Error;
    }
    if (!isfinite(t) || fabs(t - *c->t) > 1e-9 * fmax(1.0, fabs(t)) + 1e-3 * h) {
        logmsg(c, fmi2Error, "fmi2DoStep: current communication point: expected t = %.17g s (the end of the last "
               "step), got %.17g", *c->t, t);
        return fmi2Error;
    }
    const double dt = m->dt;
    int n = 1;
    if (h > dt * (1 + 1e-9)) {
        double nn = ceil(h / dt * (1 - 1e-9));
        if (nn > MAX_SUBSTEPS) {
            logmsg(c, fmi2Error, "fmi2DoStep: communication step size %.17g s would need %.3g substeps of "
                   "dt_internal = %g s (at most %d per step)", h, nn, dt, MAX_SUBSTEPS);
            return fmi2Error;
        }
        n = (int)nn;
    }
    const double hs = h / n;
    memcpy(c->backup, c->sd, sizeof(double) * (size_t)c->ns);
    memcpy(c->backup_ints, c->ints, sizeof c->ints);
    if (kernel_step(c, t, hs, n) != 0) {
        memcpy(c->sd, c->backup, sizeof(double) * (size_t)c->ns);
        memcpy(c->ints, c->backup_ints, sizeof c->ints);
        logmsg(c, fmi2Error, "fmi2DoStep(t = %.17g s, h = %.17g s): no discretisation for the substep %.17g s, or "
               "the step kernel refused the call (out of memory, not finite or inconsistent sizes)", t, h, hs);
        return fmi2Error;
    }
    int finite = isfinite(c->check[0]);
    for (int i = 0; i < m->n_out && finite; i++) finite = isfinite(c->y[i]);
    if (!finite) {
        memcpy(c->sd, c->backup, sizeof(double) * (size_t)c->ns);
        memcpy(c->ints, c->backup_ints, sizeof c->ints);
        logmsg(c, fmi2Error, "fmi2DoStep(t = %.17g s, h = %.17g s): the state became non-finite: the model left "
               "its validity (unstable or diverging); step discarded, state and outputs kept at t = %.17g s", t, h,
               *c->t);
        return fmi2Discard;
    }
    *c->t = t + h;
    if (check_limits(c)) validity(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (c) logmsg(c, fmi2Error, "fmi2CancelStep: this FMU steps synchronously (fmi2DoStep never returns "
                  "fmi2Pending); nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c) logmsg(c, fmi2Error, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs = false): give "
                  "the derivatives as the _dot and _ddot inputs");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c) logmsg(c, fmi2Error, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vU[], size_t nU,
                                        const fmi2ValueReference vK[], size_t nK, const fmi2Real dvK[],
                                        fmi2Real dvU[])
{
    (void)vU; (void)nU; (void)vK; (void)nK; (void)dvK; (void)dvU;
    if (c) logmsg(c, fmi2Error, "fmi2GetDirectionalDerivative: not supported "
                  "(providesDirectionalDerivative = false)");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    if (c) logmsg(c, fmi2OK, "fmi2GetStatus: no asynchronous step; nothing to report");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = c_;
    if (!c || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = *c->t; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }

fmi2Status fmi2GetBooleanStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = c_;
    if (!c || !value) return fmi2Error;
    if (s == fmi2Terminated) { *value = MODE(c) == MODE_TERMINATED; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }

/* ------------------------------------------------------------------------------------------ FMU state */
#define STATE_TAG 0x4f524e5354415445ull   /* "ORNSTATE": marks a state block this runtime allocated */

static size_t state_bytes(const Instance *c) { return sizeof(State) + sizeof(double) * (size_t)c->ns; }

fmi2Status fmi2GetFMUstate(fmi2Component c_, fmi2FMUstate *FMUstate)
{
    Instance *c = c_;
    if (!c || !FMUstate) return fmi2Error;
    State *s = *FMUstate;
    if (s && s->tag != STATE_TAG) {
        logmsg(c, fmi2Error, "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this FMU");
        return fmi2Error;
    }
    if (!s) {
        s = mem_alloc(c, 1, state_bytes(c));
        if (!s) { logmsg(c, fmi2Error, "fmi2GetFMUstate: out of memory"); return fmi2Error; }
        s->tag = STATE_TAG;
    }
    memcpy(s->ints, c->ints, sizeof c->ints);
    memcpy(s->d, c->sd, sizeof(double) * (size_t)c->ns);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c_, fmi2FMUstate FMUstate)
{
    Instance *c = c_;
    const State *s = FMUstate;
    if (!c) return fmi2Error;
    if (!s || s->tag != STATE_TAG) {
        logmsg(c, fmi2Error, "fmi2SetFMUstate: not a state of this FMU (NULL or foreign pointer)");
        return fmi2Error;
    }
    memcpy(c->ints, s->ints, sizeof c->ints);
    memcpy(c->sd, s->d, sizeof(double) * (size_t)c->ns);
    rebuild_loads(c);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c_, fmi2FMUstate *FMUstate)
{
    Instance *c = c_;
    if (!c || !FMUstate) return fmi2Error;
    State *s = *FMUstate;
    if (!s) return fmi2OK;
    if (s->tag != STATE_TAG) {
        logmsg(c, fmi2Error, "fmi2FreeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    s->tag = 0;
    mem_free(c, s);
    *FMUstate = NULL;
    return fmi2OK;
}

/* serialized: magic[8] version u32, reserved u32, size u64, guid[40], r i32, n_out i32, nu i32, ns i32,
 * ints[N_INTS] i32, doubles[ns] f64, FNV-1a 64 checksum u64 (little-endian, as in memory on linux64) */
#define SER_HEAD (8 + 4 + 4 + 8 + 40 + 4 * 4 + 4 * N_INTS)

static size_t ser_size(const Instance *c) { return SER_HEAD + 8 * (size_t)c->ns + 8; }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c_, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *c = c_;
    if (!c || !size) return fmi2Error;
    const State *s = FMUstate;
    if (!s || s->tag != STATE_TAG) {
        logmsg(c, fmi2Error, "fmi2SerializedFMUstateSize: not a state of this FMU");
        return fmi2Error;
    }
    *size = ser_size(c);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c_, fmi2FMUstate FMUstate, fmi2Byte out[], size_t size)
{
    Instance *c = c_;
    if (!c) return fmi2Error;
    const State *s = FMUstate;
    if (!s || s->tag != STATE_TAG || !out) {
        logmsg(c, fmi2Error, "fmi2SerializeFMUstate: not a state of this FMU, or no buffer");
        return fmi2Error;
    }
    if (size < ser_size(c)) {
        logmsg(c, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size, ser_size(c));
        return fmi2Error;
    }
    unsigned char *p = (unsigned char *)out;
    uint32_t version = STATE_VERSION, zero = RK_ABI_VERSION;    /* the state's meaning depends on the kernel's hold */
    uint64_t total = ser_size(c);
    int32_t dims[4] = {c->m.r, c->m.n_out, c->m.nu, c->ns};
    memcpy(p, STATE_MAGIC, 8);
    memcpy(p + 8, &version, 4);
    memcpy(p + 12, &zero, 4);
    memcpy(p + 16, &total, 8);
    memset(p + 24, 0, 40);
    memcpy(p + 24, c->m.guid, strlen(c->m.guid));
    memcpy(p + 64, dims, 16);
    for (int i = 0; i < N_INTS; i++) { int32_t v = s->ints[i]; memcpy(p + 80 + 4 * i, &v, 4); }
    memcpy(p + SER_HEAD, s->d, 8 * (size_t)c->ns);
    uint64_t h = fnv1a64(p, total - 8);
    memcpy(p + total - 8, &h, 8);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c_, const fmi2Byte in[], size_t size, fmi2FMUstate *FMUstate)
{
    Instance *c = c_;
    if (!c || !FMUstate) return fmi2Error;
    const unsigned char *p = (const unsigned char *)in;
    const size_t want = ser_size(c);
    if (!p || size < SER_HEAD + 8) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes, too short for a serialized state (%zu bytes)",
               size, want);
        return fmi2Error;
    }
    if (memcmp(p, STATE_MAGIC, 8) != 0) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: not a serialized state of this FMU (bad magic)");
        return fmi2Error;
    }
    uint32_t version = rd_u32(p + 8);
    if (version != STATE_VERSION || rd_u32(p + 12) != RK_ABI_VERSION) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: state format version %u (kernel %u), this FMU reads "
               "version %u (kernel %u)%s", version, rd_u32(p + 12), STATE_VERSION, (unsigned)RK_ABI_VERSION,
               version < STATE_VERSION ? ": the state was saved by an earlier version of this FMU, whose step "
               "did not keep the predicted step's start; it cannot be continued" : "");
        return fmi2Error;
    }
    if (size != want || rd_u64(p + 16) != want) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes (header says %llu); this FMU's states have %zu",
               size, (unsigned long long)rd_u64(p + 16), want);
        return fmi2Error;
    }
    if (rd_u64(p + want - 8) != fnv1a64(p, want - 8)) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: checksum mismatch (state damaged)");
        return fmi2Error;
    }
    char guid[41];
    memcpy(guid, p + 24, 40);
    guid[40] = 0;
    if (strcmp(guid, c->m.guid) != 0 || rd_i32(p + 64) != c->m.r || rd_i32(p + 68) != c->m.n_out ||
        rd_i32(p + 72) != c->m.nu || rd_i32(p + 76) != c->ns) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: the state was saved by another FMU (GUID %s)", guid);
        return fmi2Error;
    }
    int ints[N_INTS];
    for (int i = 0; i < N_INTS; i++) ints[i] = rd_i32(p + 80 + 4 * i);
    if (ints[0] < MODE_INSTANTIATED || ints[0] > MODE_ERROR || (ints[1] != 0 && ints[1] != 1) ||
        ints[2] < 0 || ints[2] > 3 || (ints[3] != 0 && ints[3] != 1) || ints[4] < 0 || ints[4] > MAX_SUBSTEPS ||
        (ints[5] != 0 && ints[5] != 1) || ints[6] != 0 || ints[7] != 0) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: invalid mode/gravity/flags/pending/substeps/rest (%d, %d, %d, "
               "%d, %d, %d; reserved %d, %d: expected 0)", ints[0], ints[1], ints[2], ints[3], ints[4], ints[5],
               ints[6], ints[7]);
        return fmi2Error;
    }
    const double hs_prev = rd_f64(p + SER_HEAD + 8 * (size_t)(c->hs_prev - c->sd));
    if (ints[3] && (ints[4] < 1 || !(hs_prev > 0.0))) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: a pending step of %d substeps of %g s (expected >= 1 "
               "substep of > 0 s)", ints[4], hs_prev);
        return fmi2Error;
    }
    for (int i = 0; i < c->ns; i++)
        if (!isfinite(rd_f64(p + SER_HEAD + 8 * (size_t)i))) {
            logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: value %d of the state is not finite", i);
            return fmi2Error;
        }
    const size_t md_off = (size_t)(c->md - c->sd);
    for (int j = 0; j < 2 * c->m.nu; j++) {     /* md, then phase, per unbalance: inside their ranges */
        double v = rd_f64(p + SER_HEAD + 8 * (md_off + (size_t)(j % c->m.nu) + (size_t)(j / c->m.nu) * c->m.nu));
        const double *bd = c->m.bounds + 4 * (j % c->m.nu) + 2 * (j / c->m.nu);
        if (v < bd[0] || v > bd[1]) {
            logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: unbalance parameter %d = %.17g outside [%g, %g]", j, v,
                   bd[0], bd[1]);
            return fmi2Error;
        }
    }
    State *s = *FMUstate;
    if (s && s->tag != STATE_TAG) {
        logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: *FMUstate is neither NULL nor a state of this FMU");
        return fmi2Error;
    }
    if (!s) {
        s = mem_alloc(c, 1, state_bytes(c));
        if (!s) { logmsg(c, fmi2Error, "fmi2DeSerializeFMUstate: out of memory"); return fmi2Error; }
        s->tag = STATE_TAG;
    }
    memcpy(s->ints, ints, sizeof ints);
    memcpy(s->d, p + SER_HEAD, 8 * (size_t)c->ns);
    *FMUstate = s;
    return fmi2OK;
}
