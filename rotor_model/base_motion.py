"""Onboard (moving-base) terms (pipeline stage 6: assembly -> **base motion** -> solvers).

Inputs are the base translations of the origin O_s in the inertial frame R and the base attitude angles, each
with first and second derivatives, named as the FMU inputs and the measurement format:
``base_x, base_y, base_z`` [m], ``base_rx`` = theta_s, ``base_ry`` = phi_s, ``base_rz`` = psi_s [rad]
(sequence psi_s about Z, theta_s about x1, phi_s about y2; physics.md 1 and 6.1), plus ``_dot``, ``_ddot``.

Exact base kinematics (no small-angle assumption, physics.md 6.1) give the base angular velocity omega and
acceleration omega_dot in R_s, the absolute acceleration of O_s projected on R_s (gamma) and gravity in R_s (g_s).
The rotor is linear in its deflections relative to the base; the onboard terms of physics.md 6.3 are

    D*(t) = omega_y A,  A = 2 M R + G
    K*(t) = sum_j c_j(t) K_j     (nine fixed matrices, :data:`STIFFNESS_TERMS`)
    W(t) + F*(t) = sum_j b_j(t) f_j + onboard unbalance     (six fixed vectors, :data:`FORCE_TERMS`)

so a time step only combines precomputed matrices with scalar coefficients (style.md habit 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AXES = ("x", "y", "z", "rx", "ry", "rz")
#: the 18 input names, in the order used by every vector of base inputs in the package and the FMU
INPUT_NAMES = tuple(f"base_{a}{s}" for a in AXES for s in ("", "_dot", "_ddot"))
INPUT_UNITS = tuple(u for a in AXES for u in (("m", "m/s", "m/s2") if a in "xyz" else ("rad", "rad/s", "rad/s2")))

#: names of the fixed matrices of K*(t), in coefficient order
STIFFNESS_TERMS = ("Muu", "Mww", "Muw+Mwu", "Dtt-Ptt", "Dpp-Ppp", "(Dtp-Ptp)+(Dpt-Ppt)", "GR", "MR", "Ppt")
#: names of the fixed load vectors of W + F*, in coefficient order
FORCE_TERMS = ("M e_u", "M e_w", "M e_theta", "M e_psi", "G e_theta", "G e_psi")


@dataclass(frozen=True)
class BaseKinematics:
    """Base-frame quantities at one instant (components in R_s, SI)."""

    omega: np.ndarray        #: angular velocity [rad/s]
    omega_dot: np.ndarray    #: angular acceleration [rad/s^2]
    gamma: np.ndarray        #: absolute acceleration of O_s [m/s^2]
    g_s: np.ndarray          #: gravity [m/s^2]


def attitude_matrix(rx: float, ry: float, rz: float) -> np.ndarray:
    """Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) (R_s components -> R components); rx=theta_s, ry=phi_s, rz=psi_s."""
    cp, sp = math.cos(rz), math.sin(rz)
    ct, st = math.cos(rx), math.sin(rx)
    cf, sf = math.cos(ry), math.sin(ry)
    # Rz(psi) Rx(theta) Ry(phi) multiplied out
    return np.array([[cp * cf - sp * st * sf, -sp * ct, cp * sf + sp * st * cf],
                     [sp * cf + cp * st * sf, cp * ct, sp * sf - cp * st * cf],
                     [-ct * sf, st, ct * cf]])


def kinematics(u, g: float = 9.81, gravity: bool = True) -> BaseKinematics:
    """Exact base kinematics from the 18 inputs ``u`` (order :data:`INPUT_NAMES`); physics.md 6.1."""
    u = np.asarray(u, dtype=float)
    r_dd = u[[2, 5, 8]]
    th, th_d, th_dd = u[9], u[10], u[11]      # base_rx  = theta_s
    ph, ph_d, ph_dd = u[12], u[13], u[14]     # base_ry  = phi_s
    ps, ps_d, ps_dd = u[15], u[16], u[17]     # base_rz  = psi_s
    ct, st = math.cos(th), math.sin(th)
    cf, sf = math.cos(ph), math.sin(ph)
    wx = th_d * cf - ps_d * ct * sf
    wy = ph_d + ps_d * st
    wz = th_d * sf + ps_d * ct * cf
    wdx = (th_dd * cf - th_d * ph_d * sf - ps_dd * ct * sf + ps_d * th_d * st * sf - ps_d * ph_d * ct * cf)
    wdy = ph_dd + ps_dd * st + ps_d * th_d * ct
    wdz = (th_dd * sf + th_d * ph_d * cf + ps_dd * ct * cf - ps_d * th_d * st * cf - ps_d * ph_d * ct * sf)
    Lam = attitude_matrix(th, ph, ps)
    gamma = Lam.T @ r_dd
    gg = g if gravity else 0.0
    g_s = -gg * np.array([-sf * ct, st, cf * ct])
    return BaseKinematics(np.array([wx, wy, wz]), np.array([wdx, wdy, wdz]), gamma, g_s)


class OnboardOperator:
    """Precomputed onboard matrices of a model, in physical or reduced coordinates.

    Parameters
    ----------
    model : :class:`~rotor_model.assembly.Model`
    T : optional (n_dof, r) basis; matrices are projected as T^T X T, vectors as T^T f.
    """

    def __init__(self, model, T=None):
        s = model.split
        R = model.R
        M, G = model.M, model.G
        mats = [s["Muu"], s["Mww"], s["Muw"] + s["Mwu"], s["Dtt"] - s["Ptt"], s["Dpp"] - s["Ppp"],
                (s["Dtp"] - s["Ptp"]) + (s["Dpt"] - s["Ppt"]), G @ R, M @ R, s["Ppt"]]
        e = model.rigid_vectors()
        vecs = [M @ e["u"], M @ e["w"], M @ e["theta"], M @ e["psi"], G @ e["theta"], G @ e["psi"]]
        A = 2.0 * M @ R + G
        n = model.n_dof
        self.T = None if T is None else np.asarray(T)
        P = (lambda X: X) if T is None else (lambda X: self.T.T @ X @ self.T)
        p = (lambda v: v) if T is None else (lambda v: self.T.T @ v)
        self.K_terms = np.stack([P(X) for X in mats])          # (9, r, r)
        self.A = P(A)
        self.f_terms = np.stack([p(v) for v in vecs])           # (6, r)
        # unbalance: force on (u, w) of node k -> columns of a (n, 2*nu) selection
        sel = np.zeros((n, 2 * len(model.unbalances)))
        for j, ub in enumerate(model.unbalances):
            sel[model.dof(ub.node, "u"), 2 * j] = 1.0
            sel[model.dof(ub.node, "w"), 2 * j + 1] = 1.0
        self.unb_sel = sel if T is None else self.T.T @ sel
        self.unb_md = np.array([ub.md for ub in model.unbalances])
        self.unb_phase = np.array([ub.phase for ub in model.unbalances])
        self.g = model.g
        self.gravity = model.gravity_enabled
        r = self.A.shape[0]
        # K_terms flattened for one matrix-vector product per step: (9 r, r)
        self._K_flat = self.K_terms.reshape(9 * r, r)

    # ---- coefficients --------------------------------------------------------------------------------------
    @staticmethod
    def stiffness_coefficients(kin: BaseKinematics, speed: float, speed_dot: float = 0.0) -> np.ndarray:
        wx, wy, wz = kin.omega
        wdy = kin.omega_dot[1]
        return np.array([-wz * wz - wy * wy, -wx * wx - wy * wy, wx * wz, wz * wz - wy * wy, wx * wx - wy * wy,
                         -wx * wz, speed * wy, wdy, wdy + speed_dot])

    @staticmethod
    def force_coefficients(kin: BaseKinematics, speed: float) -> np.ndarray:
        wx, wy, wz = kin.omega
        wdx, _, wdz = kin.omega_dot
        gx, _, gz = kin.g_s
        ax, _, az = kin.gamma
        return np.array([gx - ax, gz - az, -(wdx + wy * wz), -(wdz - wx * wy), -(speed + wy) * wx,
                         -(speed + wy) * wz])

    # ---- operators --------------------------------------------------------------------------------------
    def K_star(self, kin, speed, speed_dot=0.0) -> np.ndarray:
        c = self.stiffness_coefficients(kin, speed, speed_dot)
        return np.tensordot(c, self.K_terms, axes=1)

    def D_star(self, kin) -> np.ndarray:
        return kin.omega[1] * self.A

    def unbalance_force(self, t: float, speed: float, kin: BaseKinematics | None = None, speed_dot: float = 0.0
                        ) -> np.ndarray:
        """Unbalance force at time t [N]: fixed base (physics.md 5.3) or onboard (6.3) if ``kin`` is given.

        The rotor angle relative to the base is ``speed * t + phase`` (constant speed).
        """
        if self.unb_md.size == 0:
            return np.zeros(self.unb_sel.shape[0])
        ph = speed * t + self.unb_phase
        s, c = np.sin(ph), np.cos(ph)
        if kin is None:
            fx = self.unb_md * (speed * speed * s - speed_dot * c)
            fz = self.unb_md * (speed * speed * c + speed_dot * s)
        else:
            wx, wy, wz = kin.omega
            sw, swd = speed + wy, speed_dot + kin.omega_dot[1]
            fx = self.unb_md * (sw * sw * s - swd * c + wz * wz * s - wx * wz * c)
            fz = self.unb_md * (sw * sw * c + swd * s + wx * wx * c - wx * wz * s)
        f = np.empty(2 * self.unb_md.size)
        f[0::2] = fx
        f[1::2] = fz
        return self.unb_sel @ f

    def external_force(self, t: float, kin: BaseKinematics, speed: float, *, unbalance: bool = True,
                       speed_dot: float = 0.0) -> np.ndarray:
        """W(t) + F*(t) + onboard unbalance force [N] (physics.md 6.3)."""
        f = self.force_coefficients(kin, speed) @ self.f_terms
        if unbalance:
            f = f + self.unbalance_force(t, speed, kin, speed_dot)
        return f

    def apply(self, kin: BaseKinematics, speed: float, q: np.ndarray, v: np.ndarray, speed_dot: float = 0.0
              ) -> np.ndarray:
        """K*(t) q + D*(t) v without forming K* (one stacked matrix-vector product)."""
        c = self.stiffness_coefficients(kin, speed, speed_dot)
        Kq = (self._K_flat @ q).reshape(9, -1)
        return c @ Kq + kin.omega[1] * (self.A @ v)


# ============================================================================== fast path for the stepper ==
def fast_coefficients(u, t: float, speed: float, g: float, gravity: bool):
    """Scalar coefficients of the right-hand side for :class:`FastOnboard`, in pure-Python floats.

    Returns ``(cf, ck)``: ``cf`` (10 values) multiplies the load basis [6 base/gravity vectors, 4 unbalance
    vectors]; ``ck`` (10 values: 9 K* terms and omega_y for A) or None when the base does not rotate.
    Same formulas as :func:`kinematics` and :class:`OnboardOperator` (checked against them in the tests).
    """
    (_, _, rxdd, _, _, rydd, _, _, rzdd, th, th_d, th_dd, ph, ph_d, ph_dd, ps, ps_d, ps_dd) = u
    ct, st = math.cos(th), math.sin(th)
    cf_, sf_ = math.cos(ph), math.sin(ph)
    cp, sp = math.cos(ps), math.sin(ps)
    wx = th_d * cf_ - ps_d * ct * sf_
    wy = ph_d + ps_d * st
    wz = th_d * sf_ + ps_d * ct * cf_
    wdx = th_dd * cf_ - th_d * ph_d * sf_ - ps_dd * ct * sf_ + ps_d * th_d * st * sf_ - ps_d * ph_d * ct * cf_
    wdy = ph_dd + ps_dd * st + ps_d * th_d * ct
    wdz = th_dd * sf_ + th_d * ph_d * cf_ + ps_dd * ct * cf_ - ps_d * th_d * st * cf_ - ps_d * ph_d * ct * sf_
    # gamma = Lambda^T r_ddot with Lambda = Rz(ps) Rx(th) Ry(ph): columns of Lambda are the R_s axes in R
    # a = Rz^T r, b = Rx^T a, gamma = Ry^T b
    ax = cp * rxdd + sp * rydd
    ay = -sp * rxdd + cp * rydd
    az = rzdd
    by = ct * ay + st * az
    bz = -st * ay + ct * az
    gx = cf_ * ax - sf_ * bz
    gz = sf_ * ax + cf_ * bz
    gg = g if gravity else 0.0
    gsx = gg * sf_ * ct
    gsz = -gg * cf_ * ct
    sw = speed + wy
    S, C = math.sin(speed * t), math.cos(speed * t)
    A = sw * sw
    B = wdy            # speed_dot = 0
    a1 = A + wz * wz
    b1 = B + wx * wz
    a2 = A + wx * wx
    b2 = B - wx * wz
    cf = (gsx - gx, gsz - gz, -(wdx + wy * wz), -(wdz - wx * wy), -sw * wx, -sw * wz,
          a1 * S - b1 * C,          # Xs
          a1 * C + b1 * S,          # Xc
          -a2 * S + b2 * C,         # Zc  (see FastOnboard for the vector definitions)
          a2 * C + b2 * S)          # Zs
    if wx == 0.0 and wy == 0.0 and wz == 0.0 and wdx == 0.0 and wdy == 0.0 and wdz == 0.0:
        return cf, None
    ck = (-wz * wz - wy * wy, -wx * wx - wy * wy, wx * wz, wz * wz - wy * wy, wx * wx - wy * wy, -wx * wz,
          speed * wy, wdy, wdy, wy)
    return cf, ck


class FastOnboard:
    """Stacked operators for one matrix-vector product per right-hand-side evaluation.

    ``F`` (10 x r): load basis, so that f(t) = cf @ F. Rows 6..9 are the unbalance vectors
    Xs = sum_j m_j d_j cos(a_j) e_x,j, Xc = sum_j m_j d_j sin(a_j) e_x,j, and likewise Zc, Zs for z, using
    sin(Wt + a) = S cos a + C sin a and cos(Wt + a) = C cos a - S sin a.
    ``KA`` (10 r x 2 r): [K_1 .. K_9 acting on q; A acting on q'], so K* q + D* q' = ck @ (KA @ x).reshape(10, r).
    """

    def __init__(self, op: OnboardOperator, unbalance: bool = True):
        r = op.A.shape[0]
        md, ph = op.unb_md, op.unb_phase
        selx = op.unb_sel[:, 0::2]
        selz = op.unb_sel[:, 1::2]
        z = np.zeros(r)
        if unbalance and md.size:
            Xs = selx @ (md * np.cos(ph)); Xc = selx @ (md * np.sin(ph))
            Zs = selz @ (md * np.cos(ph)); Zc = selz @ (md * np.sin(ph))
        else:
            Xs = Xc = Zs = Zc = z
        # order matches fast_coefficients: Xs, Xc, Zc, Zs with coefficients derived there
        self.F = np.vstack([op.f_terms, Xs, Xc, Zc, Zs])
        KA = np.zeros((10 * r, 2 * r))
        for j in range(9):
            KA[j * r:(j + 1) * r, :r] = op.K_terms[j]
        KA[9 * r:, r:] = op.A
        self.KA = KA
        self.r = r
