"""Onboard (moving-base) terms: kinematics, the two evaluation routes, and the invariants of physics.md 8.7."""
import dataclasses
import math

import numpy as np
import pytest

from rotor_model.base_motion import (INPUT_NAMES, FastOnboard, OnboardOperator, attitude_matrix, fast_coefficients,
                                     kinematics)
from rotor_model.solvers.stepper import Stepper
from rotor_model.solvers.time_response import simulate

RNG = np.random.default_rng(7)


def angles(t):
    """A smooth, large-angle attitude history (theta_s, phi_s, psi_s) and its derivatives (analytic)."""
    a = np.array([0.4, 0.3, 0.5]); w = np.array([1.3, 2.1, 0.7]); p = np.array([0.2, 1.0, -0.4])
    return a * np.sin(w * t + p), a * w * np.cos(w * t + p), -a * w * w * np.sin(w * t + p)


def _u(t):
    (v, d, dd) = angles(t)   # each (theta, phi, psi)
    u = np.zeros(18)
    u[[2, 5, 8]] = (0.3, -0.2, 0.5)
    for j, base in enumerate((9, 12, 15)):
        u[base:base + 3] = v[j], d[j], dd[j]
    return u


def _attitude_oracle(th, ph, ps):
    """Lambda_s = Rz(psi_s) Rx(theta_s) Ry(phi_s) as a product of the three elementary rotations (physics.md 1):
    the 3x3-matrix route, independent of the multiplied-out table in base_motion."""
    c, s = math.cos, math.sin
    Rz = np.array([[c(ps), -s(ps), 0], [s(ps), c(ps), 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, c(th), -s(th)], [0, s(th), c(th)]])
    Ry = np.array([[c(ph), 0, s(ph)], [0, 1, 0], [-s(ph), 0, c(ph)]])
    return Rz @ Rx @ Ry


def test_attitude_table_equals_rotation_product():
    """The multiplied-out attitude matrix of the coefficient table equals the product of the elementary
    rotations (round-off: 1e-15 absolute on entries of size <= 1)."""
    for t in (0.0, 0.37, 1.9):
        np.testing.assert_allclose(attitude_matrix(*(_u(t)[[9, 12, 15]])), _attitude_oracle(*(_u(t)[[9, 12, 15]])),
                                   rtol=0, atol=1e-15)


def test_kinematics_against_numerical_differentiation():
    """physics.md 6.1 formulas (the coefficient table) vs an independent route, the 3x3 attitude matrix built as
    a product of elementary rotations: skew(omega) = Lambda^T dLambda/dt and
    omega_dot = d omega/dt by central differences (step 1e-5 s: truncation ~1e-10, round-off ~1e-11), gravity
    Lambda^T (0, 0, -g) and gamma = Lambda^T r_ddot directly. Large angles (0.3-0.5 rad) so that a small-angle
    formula would fail by several per cent."""
    h = 1e-5
    for t in (0.0, 0.37, 1.9):
        k = kinematics(_u(t))
        L = lambda s: _attitude_oracle(*(_u(s)[[9, 12, 15]]))
        W = L(t).T @ (L(t + h) - L(t - h)) / (2 * h)
        omega_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        np.testing.assert_allclose(k.omega, omega_fd, atol=1e-8)
        wd_fd = (kinematics(_u(t + h)).omega - kinematics(_u(t - h)).omega) / (2 * h)
        np.testing.assert_allclose(k.omega_dot, wd_fd, atol=1e-6)
        np.testing.assert_allclose(k.g_s, L(t).T @ np.array([0, 0, -9.81]), atol=1e-13)
        np.testing.assert_allclose(k.gamma, L(t).T @ np.array([0.3, -0.2, 0.5]), atol=1e-13)


def test_fast_path_equals_readable_operators(model):
    """The stepper's stacked fast path (coefficients x precomputed basis) equals the readable operators
    K*(t), D*(t), W + F*(t) + onboard unbalance of physics.md 6.3 (same formulas, independent code paths;
    round-off tolerance 1e-12 relative)."""
    op = OnboardOperator(model)
    fast = FastOnboard(op)
    speed = 103.88
    q, v = RNG.standard_normal(model.n_dof) * 1e-3, RNG.standard_normal(model.n_dof) * 1e-2
    for t in (0.0, 0.123, 2.5):
        u = _u(t)
        kin = kinematics(u)
        cf, ck = fast_coefficients(tuple(u), t, speed, 9.81, True)
        f_ref = op.external_force(t, kin, speed)
        f_fast = np.asarray(cf) @ fast.F
        assert np.max(np.abs(f_fast - f_ref)) <= 1e-12 * np.max(np.abs(f_ref))
        x = np.concatenate([q, v])
        lhs = np.asarray(ck) @ (fast.KA @ x).reshape(10, -1)
        ref = op.K_star(kin, speed) @ q + op.D_star(kin) @ v
        assert np.max(np.abs(lhs - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_zero_base_motion_is_the_fixed_base_model(model):
    """physics.md 8.7 item 4: with the base at rest the onboard terms vanish, W = -g M e_w, and a time run with an
    explicit all-zero base equals the fixed-base run bit for bit (same code path once the terms vanish); the
    equilibrium is the static solution (1e-10: two linear solves of the same system)."""
    op = OnboardOperator(model)
    kin = kinematics(np.zeros(18))
    assert not op.K_star(kin, 100.0).any() and not op.D_star(kin).any()
    f = op.external_force(0.0, kin, 100.0, unbalance=False)
    np.testing.assert_allclose(f, model.gravity_force(), rtol=0, atol=1e-14 * np.max(np.abs(f)))  # 2 summation orders
    a = simulate(model, 103.88, 0.2, reduction=1000.0)
    b = simulate(model, 103.88, 0.2, reduction=1000.0, base={n: 0.0 for n in INPUT_NAMES})
    for k in a.channels:
        np.testing.assert_array_equal(a.channels[k], b.channels[k])
    st = Stepper(model, 103.88)
    from rotor_model.solvers.frequency import static
    np.testing.assert_allclose(st.equilibrium(0.0, np.zeros(18))[:model.n_dof], static(model, 103.88).displacement,
                               rtol=1e-10, atol=1e-15)


def _stiffened(model, lam):
    return dataclasses.replace(model, Ks=lam * model.Ks, Kb=lam * model.Kb, Di=lam * model.Di, Ki=lam * model.Ki,
                               gravity_enabled=False, unbalances=())


def test_infinitely_stiff_rotor_follows_the_base(model):
    """physics.md 8.7 item 5: scaling shaft and bearing stiffness by lambda makes the relative deflection vanish
    as 1/lambda under any base motion (here translation + pitch + yaw + roll). The ratio of the peak relative
    deflection at lambda = 1e3 and 1e4 must be 10 within 2 % (higher-order terms are O(1/lambda))."""
    w = 2 * math.pi * 3.0
    def base(t):
        u = np.zeros(18)
        for i, a in ((0, 0.01), (6, 0.02)):          # base_x, base_z
            u[i:i + 3] = a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
        for i, a in ((9, 0.05), (12, 0.03), (15, 0.04)):   # rx, ry, rz
            u[i:i + 3] = a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
        return u
    peaks = []
    for lam in (1e3, 1e4):
        r = simulate(_stiffened(model, lam), 103.88, 0.5, base=base, keep_states=True)
        peaks.append(np.max(np.abs(r.states[:, 0::4])) + np.max(np.abs(r.states[:, 1::4])))
    assert peaks[0] / peaks[1] == pytest.approx(10.0, rel=0.02)


@pytest.mark.parametrize("axis", ["rx", "rz", "rz_on_pitched_base"])
def test_steady_base_rotation_gives_KplusKstar_inverse_Fstar(model, axis):
    """physics.md 8.7 item 5: under base rotation at a constant rate about one axis (g = 0, no unbalance,
    everything time-invariant) the time response from rest settles to (K + K*)^-1 F*, computed independently
    with the readable full-order operators. 'rz_on_pitched_base' (theta_s = 0.3 rad fixed, psi_s = rate t) gives
    a constant omega with both omega_y (roll-like) and omega_z components. (Pure roll at a constant rate loads
    nothing without gravity, so it is not a case here.) 25 s lets the slowest pole (-1.10 1/s) decay to 1e-12; tolerance
    1e-6 of the deflection covers the reduced model's truncation (measured 1e-7)."""
    m = dataclasses.replace(model, gravity_enabled=False, unbalances=())
    rate = 2.0
    i = {"rx": 9, "rz": 15, "rz_on_pitched_base": 15}[axis]
    def base(t):
        u = np.zeros(18)
        u[i], u[i + 1] = rate * t, rate
        if axis == "rz_on_pitched_base":
            u[9] = 0.3
        return u
    r = simulate(m, 103.88, 25.0, base=base, reduction=1000.0, keep_states=True, output_every=25000)
    op = OnboardOperator(m)
    kin = kinematics(base(25.0), gravity=False)
    q_ref = np.linalg.solve(m.K0(103.88) + op.K_star(kin, 103.88),
                            op.external_force(25.0, kin, 103.88, unbalance=False))
    assert np.max(np.abs(q_ref)) > 1e-7   # the load is real
    np.testing.assert_allclose(r.states[-1], q_ref, atol=1e-6 * np.max(np.abs(q_ref)))
