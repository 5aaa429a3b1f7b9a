/* GENERATED from rotor_model/base_motion.py (COEFFICIENT_TABLE, ATTITUDE_TABLE) by
 * rotor_model.base_motion.write_c_header(); do not edit (tests/test_kernel.py checks it is current).
 *
 * rk_coefficients: cf[10] (load basis coefficients) and, if the base rotates (return 1), ck[10]
 * (onboard operator coefficients) from the 18 base inputs u at time t, spin speed and gravity.
 * rk_attitude: the attitude matrix Lambda_s (row-major, 9) from the angles in u. */
#ifndef RK_KERNEL_COEFFS_H
#define RK_KERNEL_COEFFS_H
#include <math.h>

static inline int rk_coefficients(const double *u, double t, double speed, double g, int gravity,
                                  double *cf, double *ck)
{
    const double rxdd = u[2];
    const double rydd = u[5];
    const double rzdd = u[8];
    const double th = u[9];
    const double th_d = u[10];
    const double th_dd = u[11];
    const double ph = u[12];
    const double ph_d = u[13];
    const double ph_dd = u[14];
    const double ps = u[15];
    const double ps_d = u[16];
    const double ps_dd = u[17];
    const double gg = gravity ? g : 0.0;
    const double ct = cos(th);
    const double st = sin(th);
    const double cf_ = cos(ph);
    const double sf_ = sin(ph);
    const double cp = cos(ps);
    const double sp = sin(ps);
    const double wx = th_d * cf_ - ps_d * ct * sf_;
    const double wy = ph_d + ps_d * st;
    const double wz = th_d * sf_ + ps_d * ct * cf_;
    const double wdx = th_dd * cf_ - th_d * ph_d * sf_ - ps_dd * ct * sf_ + ps_d * th_d * st * sf_ - ps_d * ph_d * ct * cf_;
    const double wdy = ph_dd + ps_dd * st + ps_d * th_d * ct;
    const double wdz = th_dd * sf_ + th_d * ph_d * cf_ + ps_dd * ct * cf_ - ps_d * th_d * st * cf_ - ps_d * ph_d * ct * sf_;
    const double ax = cp * rxdd + sp * rydd;
    const double ay = -sp * rxdd + cp * rydd;
    const double az = rzdd;
    const double bz = -st * ay + ct * az;
    const double gx = cf_ * ax - sf_ * bz;
    const double gz = sf_ * ax + cf_ * bz;
    const double gsx = gg * sf_ * ct;
    const double gsz = -gg * cf_ * ct;
    const double sw = speed + wy;
    const double S = sin(speed * t);
    const double C = cos(speed * t);
    const double A = sw * sw;
    const double B = wdy;
    const double a1 = A + wz * wz;
    const double b1 = B + wx * wz;
    const double a2 = A + wx * wx;
    const double b2 = B - wx * wz;
    const double cf0 = gsx - gx;
    const double cf1 = gsz - gz;
    const double cf2 = -(wdx + wy * wz);
    const double cf3 = -(wdz - wx * wy);
    const double cf4 = -sw * wx;
    const double cf5 = -sw * wz;
    const double cf6 = a1 * S - b1 * C;
    const double cf7 = a1 * C + b1 * S;
    const double cf8 = -a2 * S + b2 * C;
    const double cf9 = a2 * C + b2 * S;
    const double ck0 = -wz * wz - wy * wy;
    const double ck1 = -wx * wx - wy * wy;
    const double ck2 = wx * wz;
    const double ck3 = wz * wz - wy * wy;
    const double ck4 = wx * wx - wy * wy;
    const double ck5 = -wx * wz;
    const double ck6 = speed * wy;
    const double ck7 = wdy;
    const double ck8 = wdy;
    const double ck9 = wy;
    cf[0] = cf0;
    cf[1] = cf1;
    cf[2] = cf2;
    cf[3] = cf3;
    cf[4] = cf4;
    cf[5] = cf5;
    cf[6] = cf6;
    cf[7] = cf7;
    cf[8] = cf8;
    cf[9] = cf9;
    if (wx == 0.0 && wy == 0.0 && wz == 0.0 && wdx == 0.0 && wdy == 0.0 && wdz == 0.0) return 0;
    ck[0] = ck0;
    ck[1] = ck1;
    ck[2] = ck2;
    ck[3] = ck3;
    ck[4] = ck4;
    ck[5] = ck5;
    ck[6] = ck6;
    ck[7] = ck7;
    ck[8] = ck8;
    ck[9] = ck9;
    return 1;
}

static inline void rk_attitude(const double *u, double *L)
{
    const double th = u[9], ph = u[12], ps = u[15];
    const double ct = cos(th);
    const double st = sin(th);
    const double cf_ = cos(ph);
    const double sf_ = sin(ph);
    const double cp = cos(ps);
    const double sp = sin(ps);
    const double L0 = cp * cf_ - sp * st * sf_;
    const double L1 = -sp * ct;
    const double L2 = cp * sf_ + sp * st * cf_;
    const double L3 = sp * cf_ + cp * st * sf_;
    const double L4 = cp * ct;
    const double L5 = sp * sf_ - cp * st * cf_;
    const double L6 = -ct * sf_;
    const double L7 = st;
    const double L8 = ct * cf_;
    L[0] = L0;
    L[1] = L1;
    L[2] = L2;
    L[3] = L3;
    L[4] = L4;
    L[5] = L5;
    L[6] = L6;
    L[7] = L7;
    L[8] = L8;
}

#endif
