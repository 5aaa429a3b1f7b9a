/* onboard-rotor step kernel: the fixed-step integrator of rotor_model.solvers.stepper in plain C.
 *
 * No Python here: rotor_model/kernel.py calls it through ctypes, and a native FMU runtime can compile
 * _kernel.c with this header and _kernel_coeffs.h (generated from rotor_model/base_motion.py) as they are.
 *
 * The method (physics.md 7.3): x = [z; z'] (2r values, reduced or physical coordinates), exact first-order-hold
 * discretisation of the time-invariant part for the substep hs (Phi, G1mG2 = Gamma1 - Gamma2, G2 = Gamma2),
 *     x_{k+1} = Phi x_k + G1mG2 g_k + G2 g_{k+1} + QF c,   g = cf . F - B(t) x,   B(t) = sum_j ck_j KA_j,
 * with cf, ck from rk_coefficients (the base-motion table), c the load coefficients cf at the substep's nodes
 * 0, 1/3, 2/3, 1 (the loads integrated exactly as the cubic through them: QF holds what that adds to the
 * first-order hold) and the onboard term B(t) x handled by a predictor-corrector of `corrections` passes (none
 * needed when the base does not rotate). The inputs at a substep's interior nodes come from weight tables.
 *
 * ONE struct, rk_step, carries everything; every matrix is row-major double, those of the discretisation and of
 * the onboard operator given transposed (PhiT = Phi^T etc.: column j of Phi is the row j of PhiT, the layout of
 * the products that accumulate whole output vectors; ABI 6). Sizes first:
 *   abi          RK_ABI_VERSION (checked: a kernel built from another header is refused)
 *   r            >= 1: coordinates; the state x has 2r values
 *   n_lin        >= 0: linear output rows of O (probes, bearing forces)
 *   n_disk       >= 0: disks; each gives 2 rows of O (u, w) and 3 absolute-position outputs
 *   n_valid      >= 0: rows of V
 *   corrections  >= 0: predictor-corrector passes for B(t) x
 *   gravity      0 or 1
 *   mode         RK_EXACT: one substep to the inputs u given at t0 + hs from u_prev given at t0 (library step;
 *                n_sub must be 1; the interior nodes from `interp`, 3 rows)
 *                RK_HOLD: a communication step (physics.md 7.3 item 7). u are the inputs at the communication point t0.
 *                First the state at t0: with `pending`, the step just finished is integrated again from its
 *                start (x_s, g_s, base_s) in n_prev substeps of hs, its inputs now interpolated between
 *                u_prev and u (weights `interp`), the last substep's fixed point starting from the predicted x;
 *                without, g is re-evaluated at t0 from x. Then the prediction to t0 + n_sub hs: n_sub substeps
 *                with the inputs extrapolated by the hold weights (`hold`) and the onboard operator B frozen at
 *                t0 (one pass); x, g_rhs, y are the prediction, x_s, g_s, base_s its start (pending on return)
 *                RK_CORRECT: only the first part of RK_HOLD with `pending` (the step just finished had another
 *                substep than the next one): x, g_rhs become the state and right-hand side at its end
 *                RK_SEQUENCE: n_sub steps, step j to the inputs u_rows[j-1] (18 each) given at t0 + j hs from
 *                u_rows[j-2] (u_prev for j = 1), interior nodes from `interp` (3 rows) (a whole library run in one
 *                call); the state after step j goes to x_rows[j-1] (2r each) if x_rows
 *   n_sub        >= 1: substeps of this call
 * Scalars:
 *   t0 [s]       time at the start of the call; substep j ends at t0 + j hs
 *   hs [s]       substep, the one Phi, G1mG2, G2 were computed for
 *   speed [rad/s], g [m/s^2]
 * Model data (read only):
 *   PhiT (2r x 2r), G1mG2T (r x 2r), G2T (r x 2r): Phi^T, (Gamma1 - Gamma2)^T, Gamma2^T
 *   QFT (40 x 2r): QF^T, QF = [Q_0 F^T, Q_1 F^T, Q_2 F^T, Q_3 F^T] (2r x 40) the loads' curvature term for this hs
 *                and load basis (rotor_model.solvers.state_space.load_curvature)
 *   F (10 x r)
 *   KAT (10r x r): the operator's blocks transposed, K_0^T .. K_8^T, A^T (B(t) = [sum_j ck_j K_j, ck_9 A]; in the
 *                library's layout KA (10r x 2r) the blocks 0..8 are [K_j 0] and block 9 [0 A])
 *   O ((n_lin + 2 n_disk) x 2r) or NULL (then y is not written), disk_y (n_disk): disk positions on the shaft
 *   V (n_valid x r) or NULL: validity rows scaled by their limits (check[1] > 1 means a limit is exceeded)
 *   hold (3 n_sub x 3 x 6), RK_HOLD only: the input at node i = 1..3 n_sub (node 3 (j-1) + m is at m/3 of
 *                substep j), axis a (0..5), component c (0 value, 1 rate, 2 acceleration) is
 *                sum_k hold[(3 (i-1) + c) 6 + k] z_k  with
 *                z = (u[3a], u[3a+1], u[3a+2], u_prev[3a], u_prev[3a+1], u_prev[3a+2]); the weights are made in
 *                Python (the one definition of the hold: rotor_model.solvers.hold.hold_weights)
 *   interp (3 n_prev x 3 x 6), RK_HOLD with pending and RK_CORRECT: the same layout, the inputs inside the step
 *                just finished from its end (u) and start (u_prev) values (rotor_model.solvers.hold.
 *                interpolation_weights); its last node takes u itself. RK_EXACT, RK_SEQUENCE: 3 rows for one step
 *   pending      RK_HOLD: 1 = the step just finished (n_prev substeps of hs, from x_s, g_s, base_s) is to be
 *                integrated again first; set to 1 on return
 *   n_prev       >= 1 with pending / RK_CORRECT: its substeps
 * Buffers:
 *   x (2r), g_rhs (r)  state and right-hand side at t0; on return at t0 + n_sub hs        (read/write)
 *   x_s (2r), g_s (r), base_s (2r)  RK_HOLD, RK_CORRECT: the start of the predicted step: its state, right-hand
 *                  side and Phi x_s + G1mG2 g_s (read with pending, written by RK_HOLD)
 *   u (18)         inputs (see mode)                                                        (read)
 *   u_prev (18)    RK_HOLD: inputs at the previous communication point                      (read)
 *   u_last (18)    inputs at the end of the call                                            (written)
 *   y (n_lin + 3 n_disk)  outputs at the end: O x, then r_O + Lambda_s (u, y_d, w) per disk (written if O)
 *   check (2)      [sum of x_i^2 (non-finite if any x_i is), max_i |(V z)_i|]               (written)
 *   work (RK_WORK_SIZE(r))  scratch
 *   u_rows (n_sub x 18), x_rows (n_sub x 2r) or NULL: RK_SEQUENCE only (read, written)
 * rk_advance returns RK_OK or a negative RK_E_* code (nothing is written then); rk_error_text names it.
 */
#ifndef RK_KERNEL_H
#define RK_KERNEL_H

#define RK_ABI_VERSION 6
#define RK_EXACT 0
#define RK_HOLD 1
#define RK_SEQUENCE 2
#define RK_CORRECT 3
#define RK_WORK_SIZE(r) (10 * (long)(r) + 1 + 2 * (long)(r) * ((long)(r) + 1))

enum { RK_OK = 0, RK_E_ABI = -1, RK_E_SIZE = -2, RK_E_NULL = -3, RK_E_MODE = -4 };

typedef struct rk_step {
    int abi, r, n_lin, n_disk, n_valid, corrections, gravity, mode, n_sub, pending, n_prev;
    double t0, hs, speed, g;
    const double *PhiT, *G1mG2T, *G2T, *QFT, *F, *KAT, *O, *disk_y, *V, *hold, *interp;
    double *x, *g_rhs, *x_s, *g_s, *base_s;
    const double *u, *u_prev;
    double *u_last, *y, *check, *work;
    const double *u_rows;
    double *x_rows;
} rk_step;

int rk_abi_version(void);
long rk_struct_size(void);
long rk_work_size(int r);     /* RK_WORK_SIZE(r) */
int rk_check(const rk_step *s);
int rk_advance(rk_step *s);
const char *rk_error_text(int code);

#endif
