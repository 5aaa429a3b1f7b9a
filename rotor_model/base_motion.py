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

so a time step only combines precomputed matrices with scalar coefficients.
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


# ======================================================= the one definition of the base-motion coefficients ==
# Each entry is ``(name, expression)``, evaluated in order; an expression may use the earlier names, the base
# inputs named in _TABLE_INPUTS, ``t`` [s], ``speed`` [rad/s], ``gg`` (gravity acceleration, 0 when gravity is
# off), ``cos`` and ``sin``, with the operators + - * / only, so that it reads the same in Python and in C. Python
# evaluates it (:func:`fast_coefficients`, :func:`kinematics`, :func:`attitude_matrix`) and the C kernel includes
# the header written from it (:func:`c_header`, ``_kernel_coeffs.h``): one set of formulas, physics.md 6.1-6.3.
_TABLE_INPUTS = (("rxdd", 2), ("rydd", 5), ("rzdd", 8), ("th", 9), ("th_d", 10), ("th_dd", 11), ("ph", 12),
                 ("ph_d", 13), ("ph_dd", 14), ("ps", 15), ("ps_d", 16), ("ps_dd", 17))
_TRIG = (("ct", "cos(th)"), ("st", "sin(th)"), ("cf_", "cos(ph)"), ("sf_", "sin(ph)"), ("cp", "cos(ps)"),
         ("sp", "sin(ps)"))
#: Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) multiplied out (R_s components -> R components), row-major L0..L8
ATTITUDE_TABLE = _TRIG + (
    ("L0", "cp * cf_ - sp * st * sf_"), ("L1", "-sp * ct"), ("L2", "cp * sf_ + sp * st * cf_"),
    ("L3", "sp * cf_ + cp * st * sf_"), ("L4", "cp * ct"), ("L5", "sp * sf_ - cp * st * cf_"),
    ("L6", "-ct * sf_"), ("L7", "st"), ("L8", "ct * cf_"))
#: base kinematics in R_s and the scalar coefficients cf0..cf9 (load basis of FastOnboard) and ck0..ck9
#: (K* terms of STIFFNESS_TERMS, then omega_y for D* = omega_y A), at constant spin speed
COEFFICIENT_TABLE = _TRIG + (
    # angular velocity and acceleration of the base in R_s
    ("wx", "th_d * cf_ - ps_d * ct * sf_"),
    ("wy", "ph_d + ps_d * st"),
    ("wz", "th_d * sf_ + ps_d * ct * cf_"),
    ("wdx", "th_dd * cf_ - th_d * ph_d * sf_ - ps_dd * ct * sf_ + ps_d * th_d * st * sf_ - ps_d * ph_d * ct * cf_"),
    ("wdy", "ph_dd + ps_dd * st + ps_d * th_d * ct"),
    ("wdz", "th_dd * sf_ + th_d * ph_d * cf_ + ps_dd * ct * cf_ - ps_d * th_d * st * cf_ - ps_d * ph_d * ct * sf_"),
    # gamma = Lambda^T r_ddot with Lambda = Rz Rx Ry: a = Rz^T r_ddot, b = Rx^T a, gamma = Ry^T b = (gx, by, gz)
    ("ax", "cp * rxdd + sp * rydd"), ("ay", "-sp * rxdd + cp * rydd"), ("az", "rzdd"),
    ("by", "ct * ay + st * az"), ("bz", "-st * ay + ct * az"),
    ("gx", "cf_ * ax - sf_ * bz"), ("gz", "sf_ * ax + cf_ * bz"),
    # gravity (0, 0, -gg) of R projected on R_s
    ("gsx", "gg * sf_ * ct"), ("gsy", "-gg * st"), ("gsz", "-gg * cf_ * ct"),
    # unbalance: sin(W t + a) = S cos a + C sin a, cos(W t + a) = C cos a - S sin a (FastOnboard's Xs, Xc, Zc, Zs)
    ("sw", "speed + wy"), ("S", "sin(speed * t)"), ("C", "cos(speed * t)"),
    ("A", "sw * sw"), ("B", "wdy"),
    ("a1", "A + wz * wz"), ("b1", "B + wx * wz"), ("a2", "A + wx * wx"), ("b2", "B - wx * wz"),
    ("cf0", "gsx - gx"), ("cf1", "gsz - gz"), ("cf2", "-(wdx + wy * wz)"), ("cf3", "-(wdz - wx * wy)"),
    ("cf4", "-sw * wx"), ("cf5", "-sw * wz"),
    ("cf6", "a1 * S - b1 * C"), ("cf7", "a1 * C + b1 * S"), ("cf8", "-a2 * S + b2 * C"), ("cf9", "a2 * C + b2 * S"),
    ("ck0", "-wz * wz - wy * wy"), ("ck1", "-wx * wx - wy * wy"), ("ck2", "wx * wz"), ("ck3", "wz * wz - wy * wy"),
    ("ck4", "wx * wx - wy * wy"), ("ck5", "-wx * wz"), ("ck6", "speed * wy"), ("ck7", "wdy"), ("ck8", "wdy"),
    ("ck9", "wy"))
#: the base rotates (ck is needed) unless all of these are exactly zero
ROTATION_TERMS = ("wx", "wy", "wz", "wdx", "wdy", "wdz")
#: variable spin speed (docs/variable_speed.md): the same table with ``speed`` = Omega(t), the rotor angle
#: phi(t) = speed_ref t + dphi (dphi = integral of Omega - speed_ref, carried by the stepper's state) in the
#: unbalance phase, and the spin acceleration ``speed_dot`` in the unbalance's tangential term and in the
#: (omega_dot_y + Omega_dot) P_psi_theta term of K* (physics.md 5.3 and 6.3). At Omega = speed_ref, speed_dot = 0,
#: dphi = 0 every value equals the fixed-speed table's bit for bit. Python only: the C kernel keeps the fixed speed.
VARIABLE_SPEED_CHANGES = (("S", "sin(speed_ref * t + dphi)"), ("C", "cos(speed_ref * t + dphi)"),
                          ("B", "wdy + speed_dot"), ("ck8", "wdy + speed_dot"))
VARIABLE_SPEED_TABLE = tuple((n, dict(VARIABLE_SPEED_CHANGES).get(n, e)) for n, e in COEFFICIENT_TABLE)
_CF = tuple(f"cf{i}" for i in range(10))
_CK = tuple(f"ck{i}" for i in range(10))
_KIN = ("wx", "wy", "wz", "wdx", "wdy", "wdz", "gx", "by", "gz", "gsx", "gsy", "gsz")


def _python_functions():
    """The table as Python functions (compiled once from the constant strings above)."""
    unpack = ", ".join(_input_name(i) for i in range(18))
    coeff = "\n    ".join(f"{n} = {e}" for n, e in COEFFICIENT_TABLE)
    att = "\n    ".join(f"{n} = {e}" for n, e in ATTITUDE_TABLE)
    rot = " and ".join(f"{n} == 0.0" for n in ROTATION_TERMS)
    src = (f"def coefficients(u, t, speed, g, gravity):\n    ({unpack},) = u\n    gg = g if gravity else 0.0\n"
           f"    {coeff}\n    cf = ({', '.join(_CF)})\n    if {rot}:\n        return cf, None\n"
           f"    return cf, ({', '.join(_CK)})\n\n"
           f"def kinematic_values(u, t, speed, g, gravity):\n    ({unpack},) = u\n    gg = g if gravity else 0.0\n"
           f"    {coeff}\n    return ({', '.join(_KIN)})\n\n"
           f"def attitude(th, ph, ps):\n    {att}\n    return ({', '.join(f'L{i}' for i in range(9))})\n")
    vcoeff = "\n    ".join(f"{n} = {e}" for n, e in VARIABLE_SPEED_TABLE)
    src += (f"\ndef variable_coefficients(u, t, speed, speed_ref, speed_dot, dphi, g, gravity):\n"
            f"    ({unpack},) = u\n    gg = g if gravity else 0.0\n"
            f"    {vcoeff}\n    cf = ({', '.join(_CF)})\n"
            f"    if {rot} and speed == speed_ref and speed_dot == 0.0:\n        return cf, None\n"
            f"    return cf, ({', '.join(_CK)})\n")
    ns = {"cos": math.cos, "sin": math.sin}
    exec(compile(src, "<rotor_model.base_motion tables>", "exec"), ns)   # noqa: S102 - the module's own constants
    # the same table over arrays of instants (rows of inputs): cf (n, 10) and whether the base rotates (n,)
    rot_any = " | ".join(f"({n} != 0.0)" for n in ROTATION_TERMS)
    vsrc = (f"def coefficient_arrays(U, t, speed, g, gravity):\n    ({unpack},) = U.T\n"
            f"    gg = g if gravity else 0.0\n    {coeff}\n"
            f"    cf = np.stack(np.broadcast_arrays({', '.join(_CF)}), axis=1)\n"
            f"    return cf, np.broadcast_to({rot_any}, t.shape)\n")
    vns = {"cos": np.cos, "sin": np.sin, "np": np}
    exec(compile(vsrc, "<rotor_model.base_motion tables (arrays)>", "exec"), vns)   # noqa: S102 - as above
    return (ns["coefficients"], ns["kinematic_values"], ns["attitude"], vns["coefficient_arrays"],
            ns["variable_coefficients"])


def _input_name(i):
    for n, j in _TABLE_INPUTS:
        if j == i:
            return n
    return "_"


def c_header() -> str:
    """The C text of the tables (``rotor_model/_kernel_coeffs.h``): rk_coefficients and rk_attitude."""
    need = _needed(COEFFICIENT_TABLE, _CF + _CK + ROTATION_TERMS)
    ins = "".join(f"    const double {n} = u[{i}];\n" for n, i in _TABLE_INPUTS if n in need)
    coeff = "".join(f"    const double {n} = {e};\n" for n, e in COEFFICIENT_TABLE if n in need)
    att = "".join(f"    const double {n} = {e};\n" for n, e in ATTITUDE_TABLE)
    rot = " && ".join(f"{n} == 0.0" for n in ROTATION_TERMS)
    return ("/* GENERATED from rotor_model/base_motion.py (COEFFICIENT_TABLE, ATTITUDE_TABLE) by\n"
            " * rotor_model.base_motion.write_c_header(); do not edit (tests/test_kernel.py checks it is current).\n"
            " *\n"
            " * rk_coefficients: cf[10] (load basis coefficients) and, if the base rotates (return 1), ck[10]\n"
            " * (onboard operator coefficients) from the 18 base inputs u at time t, spin speed and gravity.\n"
            " * rk_attitude: the attitude matrix Lambda_s (row-major, 9) from the angles in u. */\n"
            "#ifndef RK_KERNEL_COEFFS_H\n#define RK_KERNEL_COEFFS_H\n#include <math.h>\n\n"
            "static inline int rk_coefficients(const double *u, double t, double speed, double g, int gravity,\n"
            "                                  double *cf, double *ck)\n{\n"
            f"{ins}    const double gg = gravity ? g : 0.0;\n{coeff}"
            + "".join(f"    cf[{i}] = cf{i};\n" for i in range(10))
            + f"    if ({rot}) return 0;\n"
            + "".join(f"    ck[{i}] = ck{i};\n" for i in range(10))
            + "    return 1;\n}\n\n"
            "static inline void rk_attitude(const double *u, double *L)\n{\n"
            "    const double th = u[9], ph = u[12], ps = u[15];\n" + att
            + "".join(f"    L[{i}] = L{i};\n" for i in range(9))
            + "}\n\n#endif\n")


def _needed(table, outputs):
    """Names of ``table`` (and inputs) that the ``outputs`` depend on (so the C text has no unused values)."""
    import re
    expr = dict(table)
    need, todo = set(), list(outputs)
    while todo:
        n = todo.pop()
        if n in need:
            continue
        need.add(n)
        todo.extend(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", expr.get(n, "")))
    return need


def write_c_header(path=None):
    """Write :func:`c_header` to ``path`` (default ``_kernel_coeffs.h`` beside this module)."""
    from pathlib import Path
    path = Path(__file__).resolve().parent / "_kernel_coeffs.h" if path is None else Path(path)
    path.write_text(c_header())
    return path


_coefficients, _kinematic_values, _attitude, _coefficient_arrays, _variable_coefficients = _python_functions()


def attitude_matrix(rx: float, ry: float, rz: float) -> np.ndarray:
    """Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) (R_s components -> R components); rx=theta_s, ry=phi_s, rz=psi_s."""
    return np.array(_attitude(rx, ry, rz)).reshape(3, 3)


def kinematics(u, g: float = 9.81, gravity: bool = True) -> BaseKinematics:
    """Exact base kinematics from the 18 inputs ``u`` (order :data:`INPUT_NAMES`); physics.md 6.1.

    Evaluated from :data:`COEFFICIENT_TABLE` (tests/test_onboard.py checks it against the attitude matrix and
    finite differences of it)."""
    v = _kinematic_values(tuple(np.asarray(u, dtype=float).tolist()), 0.0, 0.0, g, gravity)
    return BaseKinematics(np.array(v[0:3]), np.array(v[3:6]), np.array(v[6:9]), np.array(v[9:12]))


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
    ``u`` is a sequence of 18 floats. Evaluated from :data:`COEFFICIENT_TABLE` (the C kernel uses the same table).
    """
    return _coefficients(u, t, speed, g, gravity)


def variable_speed_coefficients(u, t: float, speed: float, speed_ref: float, speed_dot: float, dphi: float,
                                g: float, gravity: bool):
    """:func:`fast_coefficients` for a variable spin (:data:`VARIABLE_SPEED_TABLE`): ``speed`` = Omega(t) [rad/s],
    ``speed_dot`` = dOmega/dt [rad/s^2], rotor angle ``speed_ref * t + dphi`` [rad]. ``ck`` is None only when the
    base does not rotate and the spin is at ``speed_ref`` without acceleration (then the step is the fixed-speed
    one). The speed-difference terms (Omega - speed_ref) (K_i q + G q') are the stepper's."""
    return _variable_coefficients(u, t, speed, speed_ref, speed_dot, dphi, g, gravity)


def coefficient_arrays(U, t, speed: float, g: float, gravity: bool):
    """:func:`fast_coefficients` for many instants at once: ``U`` (n, 18) inputs at the times ``t`` (n);
    returns cf (n, 10) and a boolean (n) that is True where the base rotates (ck would be needed)."""
    U = np.asarray(U, dtype=float)
    return _coefficient_arrays(U, np.asarray(t, dtype=float), speed, g, gravity)


class FastOnboard:
    """Stacked operators for one matrix-vector product per right-hand-side evaluation.

    ``F`` (10 x r): load basis, so that f(t) = cf @ F. Rows 6..9 are the unbalance vectors
    Xs = sum_j m_j d_j cos(a_j) e_x,j, Xc = sum_j m_j d_j sin(a_j) e_x,j, and likewise Zc, Zs for z, using
    sin(Wt + a) = S cos a + C sin a and cos(Wt + a) = C cos a - S sin a.
    ``KA`` (10 r x 2 r): [K_1 .. K_9 acting on q; A acting on q'], so K* q + D* q' = ck @ (KA @ x).reshape(10, r).
    """

    def __init__(self, op: OnboardOperator, unbalance: bool = True, md=None, phase=None):
        r = op.A.shape[0]
        md = op.unb_md if md is None else np.asarray(md, dtype=float)
        ph = op.unb_phase if phase is None else np.asarray(phase, dtype=float)
        if md.shape != op.unb_md.shape or ph.shape != op.unb_md.shape:
            raise ValueError(f"unbalances: expected {op.unb_md.size} values of m_u d and of phase, got "
                             f"{md.size} and {ph.size}")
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
