"""Self-verification of the exact rigid-disk oracle (tests/exact_rigid_disk.py).

These tests check the oracle against closed forms and invariants only; the comparison with the
library's linear onboard model (physics.md 8.3) lives elsewhere.  Parameters are physics.md 8.3
(m = 1 kg, I_d = 0.012, I_p = 0.02 kg m^2, y_d = 0.3 m, k = 1e4 N/m, k_axial = 1e8 N/m, k_r = 200 N m/rad,
Omega = 50 rad/s) unless a test says otherwise.
"""
import math
import os
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import exact_rigid_disk as E  # noqa: E402

P = dict(E.BENCH_PARAMS)
G = 9.81


# ------------------------------------------------------------------ building blocks
def test_cardan_roundtrip():
    """Reference: definition R_rel = Rz(psi) Rx(theta) Ry(phi).  Tolerance 1e-12 rad: round-off of
    asin/atan2 on unit-norm matrices (|theta| < 1.2 rad here, away from the gimbal lock)."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        ps, th, ph = rng.uniform(-3, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
        R = E._rz(ps) @ E._rx(th) @ E._ry(ph)
        assert np.allclose(E.cardan_rel(R), (ps, th, ph), atol=1e-12, rtol=0)
        # sign conventions of physics.md 1: disk axis b = R e_y; theta > 0 tilts it toward +z_s,
        # psi > 0 toward -x_s; a positive spin carries +z_s toward +x_s
    assert E._rx(0.1)[2, 1] > 0 and E._rz(0.1)[0, 1] < 0 and E._ry(0.1)[0, 2] > 0
    q = E._mat_to_quat(E._rz(0.3) @ E._rx(-0.2) @ E._ry(2.0))
    assert np.allclose(E._quat_to_mat(q), E._rz(0.3) @ E._rx(-0.2) @ E._ry(2.0), atol=1e-14)


def test_base_omega_matches_finite_differences():
    """Reference: [omega_s]x = Lambda_s^T dLambda_s/dt (definition), central differences with
    h = 1e-5 s; truncation error ~ h^2 |d^3 Lambda/dt^3| ~ 1e-10 * 2e4 = 2e-6 for the fastest base
    used (rates ~ 4 rad/s, angular accelerations ~ 60 rad/s^2) -> tolerance 1e-5 (omega) / 1e-4 (omega dot)."""
    b = E.combine(E.pitch(0.3, 15.0), E.yaw(0.25, 12.0), E.roll(0.4, 10.0))
    h = 1e-5
    for t in (0.0, 0.13, 0.71, 1.37):
        def lam(s):
            return E.base_rotation(b(s)["angles"])
        dL = (lam(t + h) - lam(t - h)) / (2 * h)
        W = lam(t).T @ dL
        st = b(t)
        om, omd = E.base_omega(st["angles"], st["angles_dot"], st["angles_ddot"])
        assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], om, atol=1e-5, rtol=0)
        assert np.allclose(W + W.T, 0, atol=1e-7)  # FD round-off ~1e-8
        def omf(s):
            ss = b(s)
            return E.base_omega(ss["angles"], ss["angles_dot"], ss["angles_ddot"])[0]
        assert np.allclose((omf(t + h) - omf(t - h)) / (2 * h), omd, atol=1e-4, rtol=0)


@pytest.mark.parametrize("drive", ["constraint", "spring", "none"])
@pytest.mark.parametrize("axis", ["cardan", "disk"])
def test_fast_rhs_equals_reference_rhs(drive, axis):
    """Two implementations of the same right-hand side (numpy _Model.rhs and the scalar fast one)
    must agree to round-off: tolerance 1e-11 relative to the largest derivative."""
    p = E._params(dict(P, drive=drive, drive_axis=axis))
    b = E.combine(E.pitch(0.2, 15), E.yaw(0.3, 12), E.roll(0.25, 10), E.translation("x", 0.02, 20),
                  E.acceleration([1.0, 2.0, 3.0]))
    model = E._Model(p, b)
    fast = E._make_fast_rhs(model)
    rng = np.random.default_rng(1)
    for _ in range(5):
        t = rng.uniform(0, 2)
        y = model.initial_state(t, rng.normal(size=10) * 0.1)
        y[6:10] *= 1.001  # off the unit sphere: exercises the normalisation / stabilisation term
        a, c = model.rhs(t, y), fast(t, y)
        assert np.max(np.abs(a - c)) <= 1e-11 * np.max(np.abs(a))


# ------------------------------------------------------------------ (a) gyroscopic tilt frequencies
@pytest.mark.parametrize("sense", ["forward", "backward"])
def test_tilt_whirl_frequencies_and_sense(sense):
    """Reference: linear rigid disk, fixed base, no gravity:
    I_d theta'' - I_p Omega psi' + k_r theta = 0, I_d psi'' + I_p Omega theta' + k_r psi = 0, i.e. for
    z = theta - i psi: I_d z'' - i I_p Omega z' + k_r z = 0, roots
    omega = [+-I_p Omega + sqrt((I_p Omega)^2 + 4 I_d k_r)] / (2 I_d).
    Forward (the '+' root, 177.32 rad/s): z = eps e^{+i w t}, theta = eps cos, psi = -eps sin, psi/theta = +i
    (the axis tip (x, z) = (-psi, theta) turns from +z toward +x like the spin; same sense as
    u/w = -i of physics.md 1 since psi ~ -du/dy).  Backward (93.99 rad/s): z = eps e^{-i w t}.
    Launching the pure mode, the exact solution must stay on it.  Tolerance: the exact model deviates
    from the linear one by O(eps^2) (measured 7.6e-7 relative at eps = 1e-4 over 1 s (177 rad of phase),
    7.6e-5 at eps = 1e-3: quadratic, i.e. genuine nonlinearity, integration error ~1e-9) -> 3e-6."""
    prm = dict(P, g=0.0, c=0.0, c_r=0.0)
    wf, wb = E.linear_tilt_frequencies(P["I_d"], P["I_p"], P["k_r"], P["Omega"])
    assert wf == pytest.approx(177.3235, rel=1e-6) and wb == pytest.approx(93.9902, rel=1e-6)
    eps = 1e-4
    t = np.linspace(0.0, 1.0, 2001)
    if sense == "forward":
        y0, zref = [0, 0, eps, 0, 0, 0, 0, -eps * wf], eps * np.exp(1j * wf * t)
    else:
        y0, zref = [0, 0, eps, 0, 0, 0, 0, +eps * wb], eps * np.exp(-1j * wb * t)
    r = E.simulate_exact(prm, None, 1.0, t, y0=y0)
    z = r["theta"] - 1j * r["psi"]
    assert np.max(np.abs(z - zref)) <= 3e-6 * eps
    assert np.max(np.abs(r["u"])) == 0.0 and np.max(np.abs(r["w"])) == 0.0  # decoupled (no gravity)
    assert np.max(np.abs(r["spin_err"])) < 1e-11


# ------------------------------------------------------------------ (b) static sag
def test_static_sag_fixed_base():
    """Reference: linear springs in R_s, no moment from gravity about the centre:
    u = 0, w = -m g / k, v = 0, no tilt (exact, not only linear).
    (i) from rest at the undeflected position with heavy damping (zeta = 0.5 lateral, ~1 axial, transient
    e^{-75} after 1.5 s): final state to 1e-10 relative (round-off + integration error);
    (ii) default initial condition (the equilibrium) must stay put to 1e-12 m."""
    prm = dict(P, c=100.0, c_axial=2e4, c_r=2.0)
    r = E.simulate_exact(prm, None, 1.5, np.linspace(0, 1.5, 31), y0=np.zeros(10))
    assert abs(r["u"][-1]) < 1e-13
    assert r["w"][-1] == pytest.approx(-P["m"] * G / P["k"], rel=1e-10)
    assert abs(r["theta"][-1]) < 1e-13 and abs(r["psi"][-1]) < 1e-13
    r = E.simulate_exact(P, None, 0.5, np.linspace(0, 0.5, 51))
    assert np.max(np.abs(r["w"] + P["m"] * G / P["k"])) < 1e-12
    assert np.max(np.abs(r["u"])) < 1e-12 and np.max(np.abs(r["theta"])) < 1e-12


# ------------------------------------------------------------------ (c) base translational acceleration
def test_constant_base_acceleration():
    """Reference: in a frame translating with constant acceleration a X the disk feels -m a X, so
    u -> -m a / k (exact, base attitude fixed), w stays -m g / k.  a = 2 m/s^2, heavy damping,
    transient e^{-75}: tolerance 1e-9 relative."""
    a = 2.0
    prm = dict(P, c=100.0, c_axial=2e4, c_r=2.0)
    r = E.simulate_exact(prm, E.acceleration([a, 0.0, 0.0]), 1.5, np.linspace(0, 1.5, 31))
    assert r["u"][-1] == pytest.approx(-P["m"] * a / P["k"], rel=1e-9)
    assert r["w"][-1] == pytest.approx(-P["m"] * G / P["k"], rel=1e-9)
    assert abs(r["theta"][-1]) < 1e-13 and abs(r["psi"][-1]) < 1e-13


# ------------------------------------------------------------------ exact steady precession (rotating base)
@pytest.mark.slow
def test_steady_yaw_rate_exact_precession():
    """Reference: steady base rotation Omega_z about the vertical, no gravity, no damping.  A relative
    equilibrium exists with psi = u = w = 0, axial stretch v = m Omega_z^2 y_d / (k_axial - m Omega_z^2)
    and a constant tilt theta* solving the exact (nonlinear) moment balance M = Omega_z Z x H:
        k_r theta = I_p Omega Omega_z cos(theta) + (I_p - I_d) Omega_z^2 sin(theta) cos(theta)
    (theta* = 0.0501374 rad for Omega_z = 10 rad/s; the linearised value I_p Omega Omega_z /
    (k_r + (I_d - I_p) Omega_z^2) = 0.0502008 differs by 6e-5 rad).  Started on it, the exact model must
    stay there: tolerance 1e-10 rad / 1e-12 m (integration error; measured ~2e-14), i.e. far below the
    nonlinear correction, so this checks the rotating-base inertia terms and the gyroscopic sign
    (yaw excites theta, physics.md 6.3)."""
    Oz = 10.0
    m, Id, Ip, kr, Om = P["m"], P["I_d"], P["I_p"], P["k_r"], P["Omega"]
    th = brentq(lambda x: kr * x - (Ip * Om * Oz * math.cos(x) + (Ip - Id) * Oz ** 2 * math.sin(x) * math.cos(x)),
                0.0, 0.5)
    v = m * Oz ** 2 * P["y_d"] / (P["k_axial"] - m * Oz ** 2)
    prm = dict(P, g=0.0, c=0.0, c_r=0.0)
    r = E.simulate_exact(prm, E.yaw_rate(Oz), 0.3, np.linspace(0, 0.3, 61), y0=[0, 0, th, 0, 0, 0, 0, 0, v, 0])
    assert th == pytest.approx(0.0501374, abs=1e-7)
    assert np.max(np.abs(r["theta"] - th)) < 1e-10
    assert np.max(np.abs(r["psi"])) < 1e-10
    assert np.max(np.abs(r["u"])) < 1e-12 and np.max(np.abs(r["w"])) < 1e-12
    assert np.max(np.abs(r["v"] - v)) < 1e-12


# ------------------------------------------------------------------ (d) energy and momentum
def test_energy_balance_with_drive_work():
    """Reference: fixed base, no damping: d(T + V)/dt = power of the drive torque (the only
    non-conservative force), so E(t) - W_drive(t) = E(0).  Motion: lateral + tilt oscillation
    (tilt 0.02 rad, so the drive torque is non-zero through the gyroscopic coupling); the energy exchanged
    with the drive is ~0.04 J out of 25 J of spin energy.  Tolerance 1e-9 J (measured 1.1e-11 J;
    rtol 1e-11 on 25 J)."""
    prm = dict(P, c=0.0, c_axial=0.0, c_r=0.0)
    r = E.simulate_exact(prm, None, 1.0, np.linspace(0, 1, 201),
                         y0=[1e-3, -2e-3, 0.02, -0.01, 0.1, 0.0, 0.0, 1.0])
    assert np.ptp(r["W_drive"]) > 1e-2  # the check is not vacuous
    assert np.max(np.abs(r["energy"] - r["W_drive"] - r["energy"][0])) < 1e-9


def test_free_disk_conserves_energy_and_angular_momentum():
    """Reference: torque-free rigid body (no drive, no tilt spring, no gravity, springs at the centre):
    kinetic + spring energy and the angular momentum about the centre H = Q I omega_b are invariants.
    Large non-gyroscope-like motion (tumbling rates 3 rad/s on 50 rad/s).  Tolerance 1e-10 relative
    (rtol 1e-11, 2001 outputs)."""
    prm = dict(P, c=0.0, c_axial=0.0, c_r=0.0, k_r=0.0, g=0.0, drive="none")
    r = E.simulate_exact(prm, None, 1.0, np.linspace(0, 1, 201),
                         y0=[1e-3, -2e-3, 0.02, -0.01, 0.1, 0.0, 3.0, 1.0])
    assert np.ptp(r["energy"]) < 1e-10 * r["energy"][0]
    I = np.array([P["I_d"], P["I_p"], P["I_d"]])
    H = np.array([E._quat_to_mat(y[6:10] / np.linalg.norm(y[6:10])) @ (I * y[10:13]) for y in r["y"].T])
    assert np.max(np.abs(H - H[0])) < 1e-10 * np.linalg.norm(H[0])
    assert np.max(np.abs(r["quat_norm_err"])) < 1e-12


# ------------------------------------------------------------------ (e) drive realisation
@pytest.mark.slow
def test_independent_of_drive_stiffness_and_baumgarte():
    """Reference: the ideal constraint phi = Omega t.  A PD drive (critically damped) converges to it as
    1/k_drive (measured on the 3-axis mix over 0.3 s: 4.1e-6, 4.4e-7, 4.5e-8, 4.5e-9 rad max tilt
    difference for k_drive = 1e4..1e7, tilt 0.033 rad).  Tests: ratio of errors for k_drive 1e5 -> 1e6
    between 7 and 13 (first-order convergence), error at 1e6 below 1e-7 rad (3e-6 relative, i.e. 1000x
    below the 0.1-0.3 % library tolerance), and Baumgarte gain 100 vs 30 identical to 1e-12 rad."""
    T = 0.15
    t = np.linspace(0, T, 151)
    b = E.bench_cases()["mix3"]
    ref = E.simulate_exact(P, b, T, t)
    err = {}
    for kd in (1e5, 1e6):
        r = E.simulate_exact(dict(P, drive="spring", k_drive=kd), b, T, t)
        err[kd] = max(np.max(np.abs(r[q] - ref[q])) for q in ("theta", "psi"))
        assert max(np.max(np.abs(r[q] - ref[q])) for q in ("u", "w")) < 1e-14  # translations decoupled
    assert 7.0 < err[1e5] / err[1e6] < 13.0
    assert err[1e6] < 1e-7
    r = E.simulate_exact(dict(P, baumgarte=30.0), b, T, t)
    assert max(np.max(np.abs(r[q] - ref[q])) for q in ("theta", "psi")) < 1e-12
    assert np.max(np.abs(ref["spin_err"])) < 1e-12
