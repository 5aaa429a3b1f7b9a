"""The loads integrated as the cubic through four nodes per step, and the co-simulation step integrated again once
its end is known (physics.md 7.3 items 1 and 7; solvers/state_space.load_curvature, Stepper.advance)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from rotor_model import signals
from rotor_model.assembly import build_model
from rotor_model.cosim import CosimRotor
from rotor_model.rig import default_rig
from rotor_model.solvers import state_space
from rotor_model.solvers.stepper import Stepper
from rotor_model.solvers.time_response import simulate
from rotor_model.units import rpm_to_rad_s

W = rpm_to_rad_s(992)


def _one_step(A, B, h, f):
    Phi, G1mG2, G2 = state_space.foh_discretization(A, B, h)
    Q = state_space.load_curvature(A, B, h)
    foh = G1mG2 @ f(0.0) + G2 @ f(h)
    return foh, foh + sum(Q[i] @ f(s * h) for i, s in enumerate(state_space.LOAD_NODES))


def test_cubic_load_over_one_step_equals_the_closed_form():
    """Closed form: an undamped oscillator m x'' + k x = F t^3 from rest has x = (F/k) (t^3 - 6 t / w^2 +
    6 sin(w t) / w^3). One step of h = 1 ms (w h = 0.6, a stiff-ish mode) from rest: the four-node integral
    reproduces x(h) and x'(h) to 1e-12 of their size (round-off of the exponential); the first-order hold alone
    is off by 5e-2 (it takes t^3 as linear), so the test can tell the two apart."""
    m, k, F, h = 2.0, 1.8e5, 3.0e4, 1e-3
    w = math.sqrt(k / m)
    A = np.array([[0.0, 1.0], [-w * w, 0.0]])
    B = np.array([[0.0], [1.0 / m]])
    foh, cubic = _one_step(A, B, h, lambda t: np.array([F * t ** 3]))
    x = F / k * (h ** 3 - 6 * h / w ** 2 + 6 * math.sin(w * h) / w ** 3)
    v = F / k * (3 * h ** 2 - 6 / w ** 2 + 6 * math.cos(w * h) / w ** 2)
    exact = np.array([x, v])
    assert np.allclose(cubic, exact, rtol=1e-9, atol=1e-12 * np.abs(exact).max())
    assert np.abs(foh - exact).max() > 1e-2 * np.abs(exact).max()


def test_load_curvature_is_exact_for_cubics_and_adds_nothing_to_lines():
    """Independent code: scipy's adaptive quadrature (quad_vec, 1e-14) of int_0^h e^{A (h - s)} B f(s) ds for a
    damped 3-DOF system with a random cubic load: the four-node result agrees to 1e-12 relative. For a load linear
    in time the curvature term is zero to round-off (the hold is exact there), as sum Q_i = sum s_i Q_i = 0."""
    rng = np.random.default_rng(3)
    n = 3
    M = np.diag(rng.uniform(1, 2, n))
    K = rng.normal(size=(n, n)); K = K @ K.T + n * np.eye(n)
    C = 0.02 * K
    A = state_space.state_matrix(M, K * 1e4, C * 1e2)
    B = state_space.input_matrix(np.linalg.inv(M))
    h = 2e-3
    c = rng.normal(size=(4, n))
    cubic = (lambda s: sum(c[j] * (s / h) ** j for j in range(4)))
    exact = quad_vec(lambda s: expm(A * (h - s)) @ B @ cubic(s), 0.0, h, epsabs=1e-16, epsrel=1e-14)[0]
    _, got = _one_step(A, B, h, cubic)
    assert np.allclose(got, exact, rtol=1e-10, atol=1e-12 * np.abs(exact).max())
    Q = state_space.load_curvature(A, B, h)
    line = [c[0] + c[1] * s for s in state_space.LOAD_NODES]
    assert np.abs(sum(Q[i] @ line[i] for i in range(4))).max() <= 1e-14 * np.abs(B).max() * h * np.abs(c).max()


@pytest.fixture(scope="module")
def model():
    return build_model(default_rig())


def fig11(t_end=0.3):
    """The Fig. 11 case: base yaw 0.1 sin(2 pi 16.53 t) with an impact pulse along x (acceleration jumps at 0.1 s
    and 0.15 s)."""
    return signals.base_motion(rz=signals.sine(0.1, 992 / 60), x=signals.cosine_pulse(0.01, 0.1, 0.05))


def _err(Y, ref, names, every):
    return max(np.max(np.abs(Y[:, i] - ref.channels[c][every::every][:Y.shape[0]])) / np.ptp(ref.channels[c])
               for i, c in enumerate(names))


def test_library_at_the_studys_step_handles_acceleration_jumps(model):
    """Convergence reference: the library at 25 us (its own 0.1 ms run differs from it by 3.5e-7 of peak-to-peak,
    so it is converged far below the bound). At the study's 1 ms the Fig. 11 case with its impact pulse is
    within 2e-4 (measured 3.7e-5). With the loads held linearly between samples it was 5.1e-3: an acceleration
    jump inside a step then reads as a ramp, a spurious velocity impulse of a h / 2."""
    f = fig11()
    ref = simulate(model, W, 0.3, dt=2.5e-5, base=f, reduction=1000.0)
    a = simulate(model, W, 0.3, dt=1e-3, base=f, reduction=1000.0)
    names = [n for n, _ in model.sensors]
    assert max(np.max(np.abs(a.channels[c] - ref.channels[c][::40])) / np.ptp(ref.channels[c]) for c in names) < 2e-4


def test_cosim_state_at_each_communication_point_equals_library_steps(model):
    """Reference: the library stepper with the exact inputs (Stepper.step), same reduced model. The co-simulation
    path (Stepper.advance, as CosimRotor and both FMUs use it) at 1 ms in one substep predicts each step from the
    inputs at its start, then integrates it again once the inputs at its end arrive: that state equals the
    library's at every communication point. The two fixed points on the onboard terms start from different
    iterates (the prediction, the step's start); with 3 corrections both are converged and agree to 1e-12 of the
    largest state (measured 1.3e-14; with the default 1 correction 1e-7, the fixed point's own error). The
    prediction itself is off by its extrapolation, far more."""
    f = fig11()
    com = Stepper(model, W, dt=1e-3, reduction=1000.0, corrections=3)
    lib = Stepper(model, W, dt=1e-3, reduction=1000.0, corrections=3)
    com.initialize(0.0, f(0.0))
    lib.initialize(0.0, f(0.0))
    worst = pred = 0.0
    for k in range(200):
        com.advance(f(k * 1e-3), 1e-3, 1)
        if k:
            worst = max(worst, np.abs(com.state.x_s - lib.state.x).max() / np.abs(lib.state.x).max())
        lib.step(f((k + 1) * 1e-3))
        pred = max(pred, np.abs(com.state.x - lib.state.x).max() / np.abs(lib.state.x).max())
    assert worst <= 1e-12
    assert pred > 1e3 * worst        # the comparison can tell a prediction from the integrated state


CASES = {
    "pitch 0.05 rad, 10 Hz": signals.base_motion(ry=signals.sine(0.05, 10.0)),
    "yaw 0.1 rad, 16.53 Hz": signals.base_motion(rz=signals.sine(0.1, 16.53)),
    "roll 0.05 rad, 2 Hz": signals.base_motion(rx=signals.sine(0.05, 2.0)),
    "yaw + pitch + roll": signals.base_motion(rz=signals.sine(0.1, 16.53), ry=signals.sine(0.05, 10.0),
                                              rx=signals.sine(0.05, 2.0)),
    "Fig. 11: yaw + x impact": fig11(),
}


@pytest.mark.parametrize("name", list(CASES))
def test_fmu_twin_at_the_studys_step_is_within_2e_3(model, name):
    """The issue's accuracy target. Reference: the library's full-order model at 0.1 ms with 2 corrections
    (converged: previous test). The FMU's in-process twin (CosimRotor, reduced, one 1 ms substep per 1 ms
    communication step, inputs sampled at the communication points only) is within 2e-3 of each channel's
    peak-to-peak over 0.3 s (measured 1.4e-4 .. 7.8e-4, bench/bench_hold.py; the Taylor-only hold was 7.8e-3 on
    the yaw). The largest error is the first prediction, which has no previous point to estimate the jerk from."""
    f = CASES[name]
    ref = simulate(model, W, 0.3, dt=1e-4, base=f, corrections=2)
    rotor = CosimRotor()
    rotor.initialize(0.0, f(0.0))
    Y = np.empty((300, 4))
    for k in range(300):
        rotor.do_step(k * 1e-3, 1e-3, f(k * 1e-3))
        Y[k] = rotor.outputs()[:4]
    assert _err(Y, ref, [n for n, _ in model.sensors], 10) <= 2e-3
