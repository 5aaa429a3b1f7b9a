"""Exact nonlinear reference (test oracle): rigid axisymmetric disk on a moving base.

Where this sits
---------------
This is an *independent* oracle for the onboard terms of ``docs``/physics.md section 6 (benchmark
section 8.3).  It imports nothing from ``rotor_model`` and contains no linearised formula: the disk is
integrated with the full Newton-Euler equations in the inertial frame, its attitude as a unit
quaternion, and the relative coordinates (u, w, theta, psi) are *extracted* from the absolute state
afterwards.  Only numpy and scipy are used.

Frames and conventions (physics.md section 1)
---------------------------------------------
* Inertial frame R (X, Y, Z), Z up, gravity ``-g Z``.
* Base frame R_s, origin O_s at ``r_O(t)`` (components in R), attitude
  ``Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s)`` mapping R_s components to R components.
  ``Rx, Ry, Rz`` are the right-handed elementary rotations, e.g. ``Ry(a) e_z = (sin a, 0, cos a)``,
  so a positive angle about +y carries +z toward +x (the spin sense of physics.md).
* Base angular velocity ``omega_s`` (components in R_s) is defined by ``Lambda_s^T dLambda_s/dt = [omega_s]x``
  and is computed here from the Cardan rates by composing the three elementary angular velocities
  (not from the physics.md closed forms; a test checks it against finite differences of Lambda_s).
* Disk body frame b: principal axes, body y = disk (spin) axis; inertia ``diag(I_d, I_p, I_d)``.
  Quaternion ``q`` (scalar first) gives ``Q = R(q)``: body components -> R components.
* Relative attitude ``R_rel = Lambda_s^T Q = Rz(psi) Rx(theta) Ry(phi)`` (L&F sequence: psi about z_s,
  theta about x1, spin phi about the disk axis), extracted exactly as::

      theta = asin(R_rel[2,1]),  psi = atan2(-R_rel[0,1], R_rel[1,1]),  phi = atan2(-R_rel[2,0], R_rel[2,2])

  The disk axis in R_s is ``b = R_rel e_y = (-sin psi cos theta, cos psi cos theta, sin theta)``, so
  ``theta > 0`` tilts the axis toward +z_s (theta ~ dw/dy) and ``psi > 0`` toward -x_s (psi ~ -du/dy).
* Translations: ``d = Lambda_s^T (r_G - r_O) - (0, y_d, 0) = (u, v, w)`` (R_s components);
  u along x_s, v axial (along y_s), w along z_s.
* Relative angular velocity (R_s components) ``W_r = R_rel omega_b - omega_s
  = psi' z_s + theta' x1 + phi' b`` with ``x1 = (cos psi, sin psi, 0)``, ``y1 = (-sin psi, cos psi, 0)``;
  hence ``theta' = W_r.x1``, ``psi' = W_r.(sin psi tan theta, -cos psi tan theta, 1)``,
  ``phi' = W_r.y1 / cos theta``.

Supports (all forces act at the disk centre, reactions go into the prescribed base)
------------------------------------------------------------------------------------
* Translational: force (R_s components) ``F = -diag(k, k_axial, k) d - diag(c, c_axial, c) d'``, with
  ``d'`` the rate of ``d`` seen from R_s (linear in the R_s components: exact for any base motion).
* Tilt spring: potential ``V = k_r alpha^2 / 2``, alpha = angle between the disk axis b and y_s.
  Moment ``M = -k_r (alpha / sin alpha) (y_s x b)``; for small tilts ``M ~ -k_r (theta, 0, psi)``.
  Isotropic (independent of the spin angle and of the tilt direction).
* Tilt damper: ``M = -c_r (W_r - (W_r.b) b)`` = ``-c_r b x db/dt`` (non-rotating damping acting on the
  rate of the axis direction only, not on the spin); small tilts: ``-c_r (theta', 0, psi')``.
* Drive (spin relative to the base held at Omega).  Two realisations:

  - ``drive="constraint"`` (default): exact ideal rheonomic constraint ``phi = Omega t + phi0`` on the
    L&F (Cardan) spin angle.  The constraint torque is the Lagrange multiplier of that constraint:
    ``M = mu * y1 / cos theta`` (does no virtual work on psi, theta, only on phi).  mu is solved at every
    call from the acceleration-level constraint ``phi'' = -2a(phi' - Omega) - a^2 (phi - Omega t)``
    (Baumgarte, ``a = params["baumgarte"]``, only removes integration drift).
  - ``drive="spring"``: the same torque direction, ``mu = -k_drive (phi - Omega t) - c_drive (phi' - Omega)``
    (a stiff PD drive; converges to the constraint as k_drive -> inf, see the tests).

  ``drive_axis="disk"`` instead applies the drive torque along the disk axis b (a motor torque through the
  shaft).  This is NOT the L&F assumption: it adds a generalised force mu*sin(theta) on psi (mu ~ I_p dw_y/dt),
  a term of order (base roll acceleration) x tilt.  Default ``"cardan"`` matches physics.md 6.2/6.3.

Equations integrated (state y, 14 + 1 components)
-------------------------------------------------
``r_G`` (R), ``v_G`` (R), ``q`` (4), ``omega_b`` (body), ``W_drive`` (work done by the drive torque)::

    m dv_G/dt = Lambda_s F - m g Z
    I domega_b/dt + omega_b x I omega_b = R_rel^T M_total
    dq/dt = q (x) (0, omega_b) / 2 + lam (1 - |q|^2) q        (constraint-stabilised quaternion)

with scipy ``solve_ivp`` (DOP853 by default, rtol 1e-11).

API
---
``simulate_exact(params, base, t_end, t_eval, y0=None) -> dict`` and base factories ``fixed``, ``pitch``,
``yaw``, ``roll``, ``roll_rate``, ``yaw_rate``, ``translation``, ``acceleration``, ``combine``.
``BENCH_PARAMS`` and ``bench_cases()`` reproduce physics.md 8.3 ("mix3" = pitch + yaw + roll of 8.3 summed
as Cardan angles).  ``python tests/exact_rigid_disk.py`` runs those cases.

Notes
-----
* The centre of mass is the spring attachment point, so translations (u, v, w) are exactly decoupled
  from the attitude; tilts are driven by the base rotation only (pure base roll about y_s or pure
  translation gives theta = psi = 0 exactly).
* Cost: the 1e8 N/m axial spring (1e4 rad/s, almost undamped) limits DOP853 to ~5e-5 s steps at
  rtol 1e-11; a 2 s moving-base run takes ~0.45 M right-hand-side calls (~20-40 s of CPU).
* ``params["fast"]`` (default True) selects a scalar pure-Python right-hand side; ``_Model.rhs`` is the
  numpy reference implementation of the same equations (checked equal to round-off in the tests).
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "simulate_exact", "fixed", "pitch", "yaw", "roll", "roll_rate", "yaw_rate", "translation", "acceleration",
    "combine", "BENCH_PARAMS", "bench_cases", "base_rotation", "base_omega", "cardan_rel",
    "linear_tilt_frequencies",
]

EY = np.array([0.0, 1.0, 0.0])
EZ = np.array([0.0, 0.0, 1.0])
EX = np.array([1.0, 0.0, 0.0])

DEFAULTS = dict(
    m=1.0, I_d=0.012, I_p=0.02, y_d=0.3, k=1e4, k_axial=1e8, c=2.0, c_axial=None, k_r=200.0, c_r=0.02,
    Omega=50.0, g=9.81, phi0=0.0,
    drive="constraint", drive_axis="cardan", k_drive=1e6, c_drive=None, baumgarte=100.0,
    method="DOP853", rtol=1e-11, atol=None, max_step=np.inf, quat_stab=10.0, fast=True,
)

#: physics.md 8.3 parameters (SI units).
BENCH_PARAMS = dict(m=1.0, I_d=0.012, I_p=0.02, y_d=0.3, k=1e4, k_axial=1e8, c=2.0, k_r=200.0,
                    c_r=0.02, Omega=50.0, g=9.81)


# ----------------------------------------------------------------------------------------------
# rotations
def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def base_rotation(angles):
    """Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) (R_s components -> R components). angles in rad."""
    ps, th, ph = angles
    return _rz(ps) @ _rx(th) @ _ry(ph)


def base_omega(angles, rates, accs):
    """Base angular velocity and acceleration (rad/s, rad/s^2), components in R_s.

    Composition of elementary angular velocities: omega = phi' e_y + theta' a + psi' b with
    a = Ry^T e_x, b = Ry^T Rx^T e_z; time derivatives from d(R^T)/dt = -[rate e]x R^T.
    """
    ps, th, ph = angles
    dps, dth, dph = rates
    ddps, ddth, ddph = accs
    ryt = _ry(ph).T
    a = ryt @ EX
    b = ryt @ _rx(th).T @ EZ
    om = dph * EY + dth * a + dps * b
    adot = -dph * np.cross(EY, a)
    bdot = -np.cross(dph * EY + dth * a, b)
    omd = ddph * EY + ddth * a + dth * adot + ddps * b + dps * bdot
    return om, omd


def _quat_to_mat(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _mat_to_quat(R):
    """Rotation matrix -> unit quaternion (scalar first), Shepperd's method."""
    tr = np.trace(R)
    cands = [tr, R[0, 0], R[1, 1], R[2, 2]]
    i = int(np.argmax(cands))
    if i == 0:
        w = 0.5 * math.sqrt(1 + tr)
        x = (R[2, 1] - R[1, 2]) / (4 * w)
        y = (R[0, 2] - R[2, 0]) / (4 * w)
        z = (R[1, 0] - R[0, 1]) / (4 * w)
    elif i == 1:
        x = 0.5 * math.sqrt(1 + R[0, 0] - R[1, 1] - R[2, 2])
        w = (R[2, 1] - R[1, 2]) / (4 * x)
        y = (R[0, 1] + R[1, 0]) / (4 * x)
        z = (R[0, 2] + R[2, 0]) / (4 * x)
    elif i == 2:
        y = 0.5 * math.sqrt(1 - R[0, 0] + R[1, 1] - R[2, 2])
        w = (R[0, 2] - R[2, 0]) / (4 * y)
        x = (R[0, 1] + R[1, 0]) / (4 * y)
        z = (R[1, 2] + R[2, 1]) / (4 * y)
    else:
        z = 0.5 * math.sqrt(1 - R[0, 0] - R[1, 1] + R[2, 2])
        w = (R[1, 0] - R[0, 1]) / (4 * z)
        x = (R[0, 2] + R[2, 0]) / (4 * z)
        y = (R[1, 2] + R[2, 1]) / (4 * z)
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def cardan_rel(R_rel):
    """(psi, theta, phi) of R_rel = Rz(psi) Rx(theta) Ry(phi), rad."""
    theta = math.asin(max(-1.0, min(1.0, R_rel[2, 1])))
    psi = math.atan2(-R_rel[0, 1], R_rel[1, 1])
    phi = math.atan2(-R_rel[2, 0], R_rel[2, 2])
    return psi, theta, phi


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


# ----------------------------------------------------------------------------------------------
# base motions: base(t) -> dict(r, r_dot, r_ddot [m, m/s, m/s^2 in R], angles, angles_dot, angles_ddot
# [(psi_s, theta_s, phi_s) in rad, rad/s, rad/s^2])
def _zero_state():
    # plain lists of floats (cheap to build at every right-hand-side call)
    return dict(r=[0.0, 0.0, 0.0], r_dot=[0.0, 0.0, 0.0], r_ddot=[0.0, 0.0, 0.0], angles=[0.0, 0.0, 0.0],
                angles_dot=[0.0, 0.0, 0.0], angles_ddot=[0.0, 0.0, 0.0])


def fixed():
    """Base at rest (R_s = R)."""
    return lambda t: _zero_state()


def _angle_sine(index, amp, freq):
    def base(t):
        s = _zero_state()
        s["angles"][index] = amp * math.sin(freq * t)
        s["angles_dot"][index] = amp * freq * math.cos(freq * t)
        s["angles_ddot"][index] = -amp * freq * freq * math.sin(freq * t)
        return s
    return base


def yaw(amp, freq):
    """psi_s(t) = amp sin(freq t) (about Z). amp rad, freq rad/s."""
    return _angle_sine(0, amp, freq)


def pitch(amp, freq):
    """theta_s(t) = amp sin(freq t) (about x1 ~ x_s). amp rad, freq rad/s."""
    return _angle_sine(1, amp, freq)


def roll(amp, freq):
    """phi_s(t) = amp sin(freq t) (about y_s, the shaft axis). amp rad, freq rad/s."""
    return _angle_sine(2, amp, freq)


def roll_rate(rate):
    """phi_s(t) = rate t (steady base roll about the shaft axis), rate in rad/s."""
    def base(t):
        s = _zero_state()
        s["angles"][2] = rate * t
        s["angles_dot"][2] = rate
        return s
    return base


def yaw_rate(rate):
    """psi_s(t) = rate t (steady base rotation about the vertical Z), rate in rad/s."""
    def base(t):
        s = _zero_state()
        s["angles"][0] = rate * t
        s["angles_dot"][0] = rate
        return s
    return base


def _axis_vec(axis):
    if isinstance(axis, str):
        return {"x": EX, "y": EY, "z": EZ}[axis.lower()].copy()
    if isinstance(axis, (int, np.integer)):
        return np.eye(3)[int(axis)]
    v = np.asarray(axis, float)
    if v.shape != (3,):
        raise ValueError(f"axis must be 'x'|'y'|'z', 0..2 or a 3-vector, got {axis!r}")
    return v


def translation(axis, amp, freq):
    """r_O(t) = amp sin(freq t) e_axis (inertial R axes X, Y, Z). amp m, freq rad/s."""
    e = [float(v) for v in _axis_vec(axis)]

    def base(t):
        s = _zero_state()
        sn, cs = math.sin(freq * t), math.cos(freq * t)
        s["r"] = [amp * sn * ei for ei in e]
        s["r_dot"] = [amp * freq * cs * ei for ei in e]
        s["r_ddot"] = [-amp * freq * freq * sn * ei for ei in e]
        return s
    return base


def acceleration(a_vec):
    """r_O(t) = a t^2 / 2 (constant inertial acceleration a_vec, m/s^2, components in R)."""
    a = [float(v) for v in np.asarray(a_vec, float).ravel()]

    def base(t):
        s = _zero_state()
        s["r"] = [0.5 * ai * t * t for ai in a]
        s["r_dot"] = [ai * t for ai in a]
        s["r_ddot"] = list(a)
        return s
    return base


def combine(*bases):
    """Sum of base motions (angles and positions add; for rotations this is the sum of the Cardan
    angles, i.e. Lambda_s is built from the summed angles)."""
    def base(t):
        s = _zero_state()
        for b in bases:
            bt = b(t)
            for key, val in s.items():
                bv = bt[key]
                val[0] += float(bv[0])
                val[1] += float(bv[1])
                val[2] += float(bv[2])
        return s
    return base


def bench_cases():
    """physics.md 8.3 base motions (2 s each)."""
    return {
        "pitch": pitch(0.2, 15.0),
        "yaw": yaw(0.2, 12.0),
        "roll": roll(0.2, 10.0),
        "mix3": combine(pitch(0.2, 15.0), yaw(0.2, 12.0), roll(0.2, 10.0)),
        "trans_x": translation("x", 0.02, 20.0),
        "trans_z": translation("z", 0.01, 25.0),
    }


def linear_tilt_frequencies(I_d, I_p, k_r, Omega):
    """Closed-form rigid-disk tilt frequencies (rad/s): (forward, backward).

    From I_d z'' - i I_p Omega z' + k_r z = 0 with z = theta - i psi (fixed base, L&F signs):
    omega_fw = [I_p Omega + sqrt((I_p Omega)^2 + 4 I_d k_r)] / (2 I_d) (z ~ e^{+i w t}: theta = cos,
    psi = -sin, the axis tip (x, z) = (-psi, theta) turns from +z toward +x, same sense as the spin);
    omega_bw = [-I_p Omega + sqrt(...)] / (2 I_d).
    """
    a = I_p * Omega
    r = math.sqrt(a * a + 4 * I_d * k_r)
    return (a + r) / (2 * I_d), (-a + r) / (2 * I_d)


# ----------------------------------------------------------------------------------------------
def _params(params):
    p = dict(DEFAULTS)
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown parameter(s) {sorted(unknown)}; expected a subset of {sorted(DEFAULTS)}")
    p.update(params)
    if p["c_axial"] is None:
        p["c_axial"] = p["c"]
    if p["c_drive"] is None:  # critically damped drive on I_p
        p["c_drive"] = 2.0 * math.sqrt(p["k_drive"] * p["I_p"])
    for key in ("m", "I_d", "I_p"):
        if not p[key] > 0:
            raise ValueError(f"{key} must be > 0, got {p[key]}")
    if p["drive"] not in ("constraint", "spring", "none"):
        raise ValueError(f"drive must be 'constraint', 'spring' or 'none', got {p['drive']!r}")
    if p["drive_axis"] not in ("cardan", "disk"):
        raise ValueError(f"drive_axis must be 'cardan' or 'disk', got {p['drive_axis']!r}")
    return p


def _base_kin(base, t):
    b = base(t)
    ang = np.asarray(b["angles"], float)
    Lam = base_rotation(ang)
    om, omd = base_omega(ang, np.asarray(b["angles_dot"], float), np.asarray(b["angles_ddot"], float))
    return (Lam, om, omd, np.asarray(b["r"], float), np.asarray(b["r_dot"], float),
            np.asarray(b["r_ddot"], float))


class _Model:
    def __init__(self, p, base):
        self.p = p
        self.base = base
        self.I = np.array([p["I_d"], p["I_p"], p["I_d"]])
        self.Kt = np.array([p["k"], p["k_axial"], p["k"]])
        self.Ct = np.array([p["c"], p["c_axial"], p["c"]])
        self.dnom = np.array([0.0, p["y_d"], 0.0])

    def kinematics(self, t, y):
        """Everything derived from the state: relative coordinates and rates, forces, moments."""
        p = self.p
        Lam, om_s, omd_s, rO, vO, aO = _base_kin(self.base, t)
        rG, vG, q, wb = y[0:3], y[3:6], y[6:10], y[10:13]
        qn = q / math.sqrt(q @ q)
        Q = _quat_to_mat(qn)
        Rrel = Lam.T @ Q
        rho = Lam.T @ (rG - rO)               # centre position from O_s, R_s components
        d = rho - self.dnom                    # (u, v, w)
        ddot = Lam.T @ (vG - vO) - np.cross(om_s, rho)   # rate of d seen from R_s
        psi, theta, phi = cardan_rel(Rrel)
        cps, sps = math.cos(psi), math.sin(psi)
        cth, sth = math.cos(theta), math.sin(theta)
        x1 = np.array([cps, sps, 0.0])
        y1 = np.array([-sps, cps, 0.0])
        bax = Rrel[:, 1]                       # disk axis in R_s
        w_abs_s = Rrel @ wb                    # absolute angular velocity, R_s components
        Wr = w_abs_s - om_s                    # relative angular velocity, R_s components
        thd = Wr @ x1
        psd = Wr @ np.array([sps * sth / cth, -cps * sth / cth, 1.0])
        phd = (Wr @ y1) / cth
        # translational support force (R_s)
        F_s = -self.Kt * d - self.Ct * ddot
        # tilt spring / damper moments (R_s)
        cr = np.cross(EY, bax)
        sa = math.sqrt(cr @ cr)
        alpha = math.atan2(sa, bax[1])
        fac = alpha / sa if sa > 1e-300 else 1.0
        M_s = -p["k_r"] * fac * cr - p["c_r"] * (Wr - (Wr @ bax) * bax)
        return dict(Lam=Lam, om_s=om_s, omd_s=omd_s, aO=aO, Q=Q, Rrel=Rrel, d=d, ddot=ddot, psi=psi,
                    theta=theta, phi=phi, thd=thd, psd=psd, phd=phd, x1=x1, y1=y1, bax=bax, cth=cth,
                    sth=sth, Wr=Wr, w_abs_s=w_abs_s, F_s=F_s, M_s=M_s, alpha=alpha, qn=qn, q=q, wb=wb,
                    vG=vG, rG=rG)

    def drive_dir(self, k):
        if self.p["drive_axis"] == "cardan":
            return k["y1"] / k["cth"]
        return k["bax"]

    def rhs(self, t, y):
        p = self.p
        k = self.kinematics(t, y)
        Rrel, wb = k["Rrel"], k["wb"]
        Iw = self.I * wb
        M_b = Rrel.T @ k["M_s"]
        a0 = (M_b - np.cross(wb, Iw)) / self.I
        mu = 0.0
        if p["drive"] != "none":
            dvec = self.drive_dir(k)
            e_phi = _wrap(k["phi"] - p["Omega"] * t - p["phi0"])
            e_phd = k["phd"] - p["Omega"]
            if p["drive"] == "spring":
                mu = -p["k_drive"] * e_phi - p["c_drive"] * e_phd
            else:
                a = p["baumgarte"]
                target = -2.0 * a * e_phd - a * a * e_phi
                cth, sth, y1, Wr = k["cth"], k["sth"], k["y1"], k["Wr"]
                # phi' = W_r.y1 / cos(theta);  dy1/dt = -psi' x1;  dW_r/dt = -om_s x (R_rel w_b) + R_rel dw_b - omd_s
                Wr_dot0 = -np.cross(k["om_s"], k["w_abs_s"]) + Rrel @ a0 - k["omd_s"]
                phdd0 = ((Wr_dot0 @ y1) - k["psd"] * (Wr @ k["x1"])) / cth + (Wr @ y1) * sth * k["thd"] / cth ** 2
                h = (Rrel @ ((Rrel.T @ dvec) / self.I)) @ y1 / cth
                mu = (target - phdd0) / h
            M_b = M_b + mu * (Rrel.T @ dvec)
            a_w = (M_b - np.cross(wb, Iw)) / self.I
            P_drive = mu * (dvec @ k["w_abs_s"])
        else:
            a_w = a0
            P_drive = 0.0
        acc = (k["Lam"] @ k["F_s"]) / p["m"] - np.array([0.0, 0.0, p["g"]])
        q = k["q"]
        w0, x0, y0_, z0 = q
        wx, wy, wz = wb
        qdot = 0.5 * np.array([
            -x0 * wx - y0_ * wy - z0 * wz,
            w0 * wx + y0_ * wz - z0 * wy,
            w0 * wy + z0 * wx - x0 * wz,
            w0 * wz + x0 * wy - y0_ * wx,
        ]) + p["quat_stab"] * (1.0 - q @ q) * q
        out = np.empty(14)
        out[0:3] = k["vG"]
        out[3:6] = acc
        out[6:10] = qdot
        out[10:13] = a_w
        out[13] = P_drive
        self._last_mu = mu
        return out

    def initial_state(self, t0, y0):
        p = self.p
        Lam, om_s, omd_s, rO, vO, aO = _base_kin(self.base, t0)
        g_s = Lam.T @ np.array([0.0, 0.0, -p["g"]])
        if y0 is None:
            d = p["m"] * g_s / self.Kt          # static sag under gravity in R_s
            theta = psi = 0.0
            dd = np.zeros(3)
            thd = psd = 0.0
        else:
            if isinstance(y0, dict):
                g = lambda key, dflt=0.0: float(y0.get(key, dflt))  # noqa: E731
                u, w, theta, psi = g("u"), g("w"), g("theta"), g("psi")
                ud, wd, thd, psd = g("u_dot"), g("w_dot"), g("theta_dot"), g("psi_dot")
                v = g("v", p["m"] * g_s[1] / self.Kt[1])
                vd = g("v_dot")
            else:
                arr = np.asarray(y0, float).ravel()
                if arr.size not in (8, 10):
                    raise ValueError("y0 must be a dict or an array [u, w, theta, psi, u', w', theta', psi'"
                                     f"(, v, v')], got {arr.size} values")
                u, w, theta, psi, ud, wd, thd, psd = arr[:8]
                v, vd = (arr[8], arr[9]) if arr.size == 10 else (p["m"] * g_s[1] / self.Kt[1], 0.0)
            d = np.array([u, v, w])
            dd = np.array([ud, vd, wd])
        rho = self.dnom + d
        rG = rO + Lam @ rho
        vG = vO + Lam @ (np.cross(om_s, rho) + dd)
        phi = p["Omega"] * t0 + p["phi0"]
        Rrel = _rz(psi) @ _rx(theta) @ _ry(phi)
        Q = Lam @ Rrel
        x1 = np.array([math.cos(psi), math.sin(psi), 0.0])
        Wr = psd * EZ + thd * x1 + p["Omega"] * Rrel[:, 1]
        wb = Rrel.T @ (om_s + Wr)
        return np.concatenate([rG, vG, _mat_to_quat(Q), wb, [0.0]])


# ----------------------------------------------------------------------------------------------
# Fast scalar (pure-Python) version of _Model.rhs: same equations, written with floats because
# numpy call overhead dominates for 3-vectors.  test_exact_rigid_disk checks it against _Model.rhs.
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mv(A, v):   # A v, A as tuple of rows
    return (_dot(A[0], v), _dot(A[1], v), _dot(A[2], v))


def _mtv(A, v):  # A^T v
    return (A[0][0] * v[0] + A[1][0] * v[1] + A[2][0] * v[2],
            A[0][1] * v[0] + A[1][1] * v[1] + A[2][1] * v[2],
            A[0][2] * v[0] + A[1][2] * v[1] + A[2][2] * v[2])


def _mtm(A, B):  # A^T B
    return tuple(tuple(A[0][i] * B[0][j] + A[1][i] * B[1][j] + A[2][i] * B[2][j] for j in range(3))
                 for i in range(3))


def _make_fast_rhs(model):
    p = model.p
    base = model.base
    Id, Ip = p["I_d"], p["I_p"]
    m, g = p["m"], p["g"]
    kx, ky = p["k"], p["k_axial"]
    cx, cy = p["c"], p["c_axial"]
    kr, crr = p["k_r"], p["c_r"]
    yd = p["y_d"]
    Om, phi0 = p["Omega"], p["phi0"]
    drive, cardan = p["drive"], p["drive_axis"] == "cardan"
    kd, cd, ab = p["k_drive"], p["c_drive"], p["baumgarte"]
    lamq = p["quat_stab"]
    sqrt, sin, cos, atan2, asin = math.sqrt, math.sin, math.cos, math.atan2, math.asin
    twopi, pi = 2 * math.pi, math.pi

    def rhs(t, y):
        (x0, x1_, x2, v0, v1, v2, qw, qx, qy, qz, wx, wy, wz, _) = y.tolist()
        b = base(t)
        ps, th, ph = [float(a) for a in b["angles"]]
        dps, dth, dph = [float(a) for a in b["angles_dot"]]
        ddps, ddth, ddph = [float(a) for a in b["angles_ddot"]]
        rO = [float(a) for a in b["r"]]
        vO = [float(a) for a in b["r_dot"]]
        # Lambda_s = Rz Rx Ry
        cz, sz, cxx, sxx, cyy, syy = cos(ps), sin(ps), cos(th), sin(th), cos(ph), sin(ph)
        Lam = ((cz * cyy - sz * sxx * syy, -sz * cxx, cz * syy + sz * sxx * cyy),
               (sz * cyy + cz * sxx * syy, cz * cxx, sz * syy - cz * sxx * cyy),
               (-cxx * syy, sxx, cxx * cyy))
        # base angular velocity / acceleration (R_s): om = dph ey + dth a + dps bb
        a_ = (cyy, 0.0, syy)                       # Ry^T e_x
        bb = (-cxx * syy, sxx, cxx * cyy)           # Ry^T Rx^T e_z
        om = (dth * a_[0] + dps * bb[0], dph + dps * bb[1], dth * a_[2] + dps * bb[2])
        adot = _cross((0.0, -dph, 0.0), a_)
        wtmp = (dth * a_[0], dph, dth * a_[2])
        bdot = _cross(bb, wtmp)
        omd = (ddth * a_[0] + dth * adot[0] + ddps * bb[0] + dps * bdot[0],
               ddph + dth * adot[1] + ddps * bb[1] + dps * bdot[1],
               ddth * a_[2] + dth * adot[2] + ddps * bb[2] + dps * bdot[2])
        # disk attitude
        nq = sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        w_, x_, y_, z_ = qw / nq, qx / nq, qy / nq, qz / nq
        Q = ((1 - 2 * (y_ * y_ + z_ * z_), 2 * (x_ * y_ - w_ * z_), 2 * (x_ * z_ + w_ * y_)),
             (2 * (x_ * y_ + w_ * z_), 1 - 2 * (x_ * x_ + z_ * z_), 2 * (y_ * z_ - w_ * x_)),
             (2 * (x_ * z_ - w_ * y_), 2 * (y_ * z_ + w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_)))
        R = _mtm(Lam, Q)
        rho = _mtv(Lam, (x0 - rO[0], x1_ - rO[1], x2 - rO[2]))
        d = (rho[0], rho[1] - yd, rho[2])
        vr = _mtv(Lam, (v0 - vO[0], v1 - vO[1], v2 - vO[2]))
        oc = _cross(om, rho)
        dd = (vr[0] - oc[0], vr[1] - oc[1], vr[2] - oc[2])
        F = (-kx * d[0] - cx * dd[0], -ky * d[1] - cy * dd[1], -kx * d[2] - cx * dd[2])
        FR = _mv(Lam, F)
        wb = (wx, wy, wz)
        wa = _mv(R, wb)
        Wr = (wa[0] - om[0], wa[1] - om[1], wa[2] - om[2])
        bax = (R[0][1], R[1][1], R[2][1])
        sa = sqrt(bax[2] * bax[2] + bax[0] * bax[0])
        alpha = atan2(sa, bax[1])
        fac = alpha / sa if sa > 1e-300 else 1.0
        wpar = _dot(Wr, bax)
        Ms = (-kr * fac * bax[2] - crr * (Wr[0] - wpar * bax[0]),
              -crr * (Wr[1] - wpar * bax[1]),
              kr * fac * bax[0] - crr * (Wr[2] - wpar * bax[2]))
        Mb = _mtv(R, Ms)
        Iw = (Id * wx, Ip * wy, Id * wz)
        gy = _cross(wb, Iw)
        a0 = ((Mb[0] - gy[0]) / Id, (Mb[1] - gy[1]) / Ip, (Mb[2] - gy[2]) / Id)
        P = 0.0
        if drive != "none":
            sth = max(-1.0, min(1.0, R[2][1]))
            theta = asin(sth)
            cth = cos(theta)
            psi = atan2(-R[0][1], R[1][1])
            phi = atan2(-R[2][0], R[2][2])
            cps, sps = cos(psi), sin(psi)
            x1 = (cps, sps, 0.0)
            y1 = (-sps, cps, 0.0)
            thd = _dot(Wr, x1)
            psd = Wr[0] * sps * sth / cth - Wr[1] * cps * sth / cth + Wr[2]
            wy1 = _dot(Wr, y1)
            phd = wy1 / cth
            e_phi = (phi - Om * t - phi0 + pi) % twopi - pi
            e_phd = phd - Om
            dvec = (y1[0] / cth, y1[1] / cth, 0.0) if cardan else bax
            dvb = _mtv(R, dvec)
            if drive == "spring":
                mu = -kd * e_phi - cd * e_phd
            else:
                target = -2.0 * ab * e_phd - ab * ab * e_phi
                ra0 = _mv(R, a0)
                ow = _cross(om, wa)
                Wd0 = (ra0[0] - ow[0] - omd[0], ra0[1] - ow[1] - omd[1], ra0[2] - ow[2] - omd[2])
                phdd0 = (_dot(Wd0, y1) - psd * _dot(Wr, x1)) / cth + wy1 * sth * thd / (cth * cth)
                hv = _mv(R, (dvb[0] / Id, dvb[1] / Ip, dvb[2] / Id))
                h = _dot(hv, y1) / cth
                mu = (target - phdd0) / h
            a0 = (a0[0] + mu * dvb[0] / Id, a0[1] + mu * dvb[1] / Ip, a0[2] + mu * dvb[2] / Id)
            P = mu * _dot(dvec, wa)
        nn = lamq * (1.0 - (qw * qw + qx * qx + qy * qy + qz * qz))
        return np.array([
            v0, v1, v2,
            FR[0] / m, FR[1] / m, FR[2] / m - g,
            0.5 * (-qx * wx - qy * wy - qz * wz) + nn * qw,
            0.5 * (qw * wx + qy * wz - qz * wy) + nn * qx,
            0.5 * (qw * wy + qz * wx - qx * wz) + nn * qy,
            0.5 * (qw * wz + qx * wy - qy * wx) + nn * qz,
            a0[0], a0[1], a0[2], P])

    return rhs


def simulate_exact(params: dict, base, t_end: float, t_eval, y0=None) -> dict:
    """Exact nonlinear simulation of the rigid disk on a moving base.

    Parameters
    ----------
    params : dict
        SI values; keys (defaults in ``DEFAULTS``): m [kg], I_d, I_p [kg m^2], y_d [m] (nominal centre
        (0, y_d, 0) in R_s), k [N/m] (x_s, z_s), k_axial [N/m] (y_s), c, c_axial [N s/m], k_r [N m/rad],
        c_r [N m s/rad], Omega [rad/s] (spin relative to the base, L&F Cardan angle), g [m/s^2],
        phi0 [rad], drive ('constraint' | 'spring' | 'none'), drive_axis ('cardan' | 'disk'),
        k_drive [N m/rad], c_drive [N m s/rad] (default critical on I_p), baumgarte [1/s],
        method, rtol, atol (scalar or 14-array; default scaled per state), max_step, quat_stab [1/s].
    base : callable or None
        ``base(t)`` -> dict with "r", "r_dot", "r_ddot" (R components, m) and "angles", "angles_dot",
        "angles_ddot" ((psi_s, theta_s, phi_s), rad).  None = fixed base.
    t_end : float
        End time [s] (start is 0).
    t_eval : array
        Output times [s].
    y0 : None, dict or array
        Relative initial state [u, w, theta, psi, u', w', theta', psi' (, v, v')] (or dict with those
        names, '_dot' for rates).  Default: static sag under gravity for the base attitude at t = 0
        (d = m Lambda_s^T g / diag(k, k_axial, k)), no tilt, zero relative rates, phi = phi0.

    Returns
    -------
    dict of arrays over t: "t", "u", "w", "v", "theta", "psi", "u_dot", "w_dot", "v_dot", "theta_dot",
    "psi_dot", "spin_err" (phi - Omega t - phi0, rad), "spin_rate" (phi', rad/s), "tilt" (cone angle alpha,
    rad), "energy" (disk kinetic + spring + gravity potential, J; meaningful for a fixed base),
    "W_drive" (work of the drive torque, J), "quat_norm_err", "nfev", "cpu_time" [s], "y" (raw states).
    """
    p = _params(params)
    if base is None:
        base = fixed()
    model = _Model(p, base)
    t_eval = np.asarray(t_eval, float)
    yinit = model.initial_state(0.0, y0)
    if p["atol"] is None:
        Om = max(abs(p["Omega"]), 1.0)
        atol = np.array([1e-13] * 3 + [1e-12] * 3 + [1e-13] * 4 + [1e-12 * Om] * 3 + [1e-10])
    else:
        atol = p["atol"]
    t0 = time.perf_counter()
    fun = _make_fast_rhs(model) if p["fast"] else model.rhs
    sol = solve_ivp(fun, (0.0, t_end), yinit, method=p["method"], t_eval=t_eval, rtol=p["rtol"],
                    atol=atol, max_step=p["max_step"])
    cpu = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    n = sol.t.size
    keys = ["u", "w", "v", "theta", "psi", "u_dot", "w_dot", "v_dot", "theta_dot", "psi_dot", "spin_err",
            "spin_rate", "tilt", "energy", "quat_norm_err"]
    out = {key: np.empty(n) for key in keys}
    for i in range(n):
        t, y = sol.t[i], sol.y[:, i]
        k = model.kinematics(t, y)
        d, dd = k["d"], k["ddot"]
        out["u"][i], out["v"][i], out["w"][i] = d
        out["u_dot"][i], out["v_dot"][i], out["w_dot"][i] = dd
        out["theta"][i], out["psi"][i] = k["theta"], k["psi"]
        out["theta_dot"][i], out["psi_dot"][i] = k["thd"], k["psd"]
        out["spin_err"][i] = _wrap(k["phi"] - p["Omega"] * t - p["phi0"])
        out["spin_rate"][i] = k["phd"]
        out["tilt"][i] = k["alpha"]
        wb = k["wb"]
        T = 0.5 * p["m"] * (k["vG"] @ k["vG"]) + 0.5 * (model.I @ (wb * wb))
        V = 0.5 * (model.Kt @ (d * d)) + 0.5 * p["k_r"] * k["alpha"] ** 2 + p["m"] * p["g"] * k["rG"][2]
        out["energy"][i] = T + V
        out["quat_norm_err"][i] = math.sqrt(y[6:10] @ y[6:10]) - 1.0
    out["t"] = sol.t
    out["W_drive"] = sol.y[13].copy()
    out["y"] = sol.y
    out["nfev"] = sol.nfev
    out["cpu_time"] = cpu
    return out


def run_bench(t_end=2.0, n=2001, params=None, verbose=True):
    """Run the physics.md 8.3 cases; returns {name: result}."""
    prm = dict(BENCH_PARAMS)
    if params:
        prm.update(params)
    t_eval = np.linspace(0.0, t_end, n)
    res = {}
    for name, b in bench_cases().items():
        r = simulate_exact(prm, b, t_end, t_eval)
        res[name] = r
        if verbose:
            print(f"{name:8s} cpu {r['cpu_time']:6.2f} s  nfev {r['nfev']:7d}  "
                  f"max|u| {np.max(np.abs(r['u'])):.4e}  max|w-w0| {np.max(np.abs(r['w'] - r['w'][0])):.4e}  "
                  f"max|theta| {np.max(np.abs(r['theta'])):.4e}  max|psi| {np.max(np.abs(r['psi'])):.4e}  "
                  f"max|spin_err| {np.max(np.abs(r['spin_err'])):.1e}")
    return res


if __name__ == "__main__":
    run_bench()
