"""Time stepper (physics.md 7.3): accuracy at 1 ms, state save/restore, counter time, reduction, and the
cross-checks between the time and frequency domains."""
import math

import numpy as np
import pytest

from rotor_model.solvers.frequency import modal, unbalance_response
from rotor_model.solvers.stepper import Stepper
from rotor_model.solvers.time_response import simulate

W = 2 * math.pi * 992 / 60


def rot_base(t, amp=0.1, axis=15, freq=W):
    """Sinusoidal base rotation about z_s at the spin frequency (the study's Fig. 11 rotation, Lambda = 0.1 rad)."""
    u = np.zeros(18)
    u[axis:axis + 3] = amp * np.sin(freq * t), amp * freq * np.cos(freq * t), -amp * freq ** 2 * np.sin(freq * t)
    return u


def combo_base(t):
    """Yaw at the spin frequency plus a roll component (exercises D* = omega_y A and every K* term)."""
    return rot_base(t) + rot_base(t, 0.05, 12, 30.0) + rot_base(t, 0.03, 9, 20.0)


def rel_err(a, ref):
    return max(np.max(np.abs(a.channels[k] - ref.channels[k])) / np.ptp(ref.channels[k]) for k in ref.channels)


def test_foh_accuracy_fixed_base(model):
    """physics.md 8.7 item 8: exact FOH discretisation at 1 ms vs the same at 0.1 ms, fixed-base unbalance run:
    <= 2e-3 of the dynamic amplitude (the spec's independent implementation measured 8.9e-4)."""
    ref = simulate(model, W, 1.0, dt=1e-4, output_every=10, reduction=1000.0)
    a = simulate(model, W, 1.0, dt=1e-3, reduction=1000.0)
    assert rel_err(a, ref) < 2e-3


def test_predictor_corrector_accuracy_moving_base(model):
    """physics.md 7.3 item 2: base rotation (yaw + roll + pitch) at 1 ms vs a 0.1 ms run of the full-order model
    with 3 corrections: <= 2e-3 of peak-to-peak (spec measured 1.0e-3 for its case; this run measures ~5e-4)."""
    ref = simulate(model, W, 0.6, dt=1e-4, output_every=10, base=combo_base, corrections=3)
    a = simulate(model, W, 0.6, dt=1e-3, base=combo_base, reduction=1000.0)
    assert rel_err(a, ref) < 2e-3


def test_reduction_error_against_full_model(model):
    """Modal reduction (modes < 1 kHz + static corrections) vs the full 272-state model under a moving base,
    same step: <= 1e-5 of peak-to-peak (measured 2.5e-7: the truncated modes are quasi-static)."""
    full = simulate(model, W, 0.3, base=combo_base)
    red = simulate(model, W, 0.3, base=combo_base, reduction=1000.0)
    assert red.info["n_states"] < full.info["n_states"] / 4
    assert rel_err(red, full) < 1e-5


def test_time_response_matches_frequency_domain_unbalance(model):
    """Two paths: the steady 1X amplitude fitted (least squares on sin/cos at the spin frequency) over the last 2 s
    of a 12 s run equals the harmonic solution of unbalance_response; 2e-3 (FOH error ~1e-3, transients decayed
    to < 1e-5 since the slowest pole decays at 1.1 1/s)."""
    r = simulate(model, W, 12.0, reduction=1000.0)
    ref = unbalance_response(model, W)
    sel = r.time >= 10.0
    t = r.time[sel]
    X = np.column_stack([np.cos(W * t), np.sin(W * t), np.ones_like(t)])
    for name, c in ref.complex_amplitude.items():
        a, b, _ = np.linalg.lstsq(X, r.channels[name][sel], rcond=None)[0]
        # x = Re(C e^{iWt}) = Re(C) cos - Im(C) sin
        assert complex(a, -b) == pytest.approx(c, abs=2e-3 * abs(c))


def test_discretisation_eigenvalues_equal_modal_solver(model):
    """Cross-check of two paths: eig(Phi) of the exact discretisation = exp(lambda h) for the modal solver's
    eigenvalues (full order, 992 rpm), i.e. log(mu)/h recovers lambda to 1e-8 relative for the first 6 modes."""
    st = Stepper(model, W, dt=1e-3)
    mu = np.linalg.eigvals(st.discretization(1e-3).Phi)
    lam = np.log(mu[np.abs(mu) > 1e-6].astype(complex)) / 1e-3
    for ev in modal(model, W, n_modes=6).eigenvalues:
        assert np.min(np.abs(lam - ev)) < 1e-8 * abs(ev)


def test_state_save_restore_is_bit_identical(model):
    """Save at t1, continue to t2, restore, redo: identical to the last bit (same operations on same data)."""
    st = Stepper(model, W, reduction=1000.0)
    st.initialize(0.0, rot_base(0.0))
    for k in range(1, 101):
        st.step(rot_base(k * 1e-3))
    saved = st.get_state()
    for k in range(101, 301):
        st.step(rot_base(k * 1e-3))
    first = st.state.x.copy()
    st.set_state(saved)
    for k in range(101, 301):
        st.step(rot_base(k * 1e-3))
    np.testing.assert_array_equal(st.state.x, first)


def test_time_comes_from_an_integer_counter(model):
    """Reference: the Reference FMUs' habit t = t0 + k h, one rounding of the exact time. After 10,000 steps of
    1 ms from t0 = 0.1 s the time is 10.1 s to 2 ulp (a running sum t += h is off by 1.6e-13 = 89 ulp here, so
    this fails for it); the communication-step path (advance) keeps the same counter."""
    st = Stepper(model, W, reduction=1000.0)
    st.initialize(0.1, np.zeros(18))
    for _ in range(10000):
        st.step(np.zeros(18))
    assert abs(st.time - 10.1) <= 2 * np.spacing(10.1)
    for _ in range(1000):
        st.advance(np.zeros(18), 1e-3, 1)
    assert abs(st.time - 11.1) <= 2 * np.spacing(11.1)


def test_start_from_static_equilibrium_without_unbalance(model):
    """With no unbalance and a fixed base the run starts at the static equilibrium and stays there
    (no spurious drop transient, physics.md 5.4): drift < 1e-12 m over 1 s."""
    r = simulate(model, W, 1.0, unbalance=False, reduction=1000.0)
    for v in r.channels.values():
        assert np.ptp(v) < 1e-12


def test_clones_are_independent(model):
    """Reference: each stepper run alone. Two clones of one stepper stepped interleaved (and one of them given
    another unbalance) give bit for bit the states of separate runs; the shared matrices are read-only."""
    base = Stepper(model, W, reduction=1000.0)
    a, b = base.clone(), base.clone()
    solo_a, solo_b = base.clone(), base.clone()
    for st in (a, b, solo_a, solo_b):
        st.initialize(0.0, rot_base(0.0))
    md = [2 * u.md for u in model.unbalances]
    ph = [u.phase for u in model.unbalances]
    b.set_unbalance(md, ph)
    solo_b.set_unbalance(md, ph)
    for k in range(1, 201):
        a.advance(rot_base(k * 1e-3), 1e-3, 2)
        b.advance(rot_base(k * 1e-3), 1e-3, 2)
    for k in range(1, 201):
        solo_a.advance(rot_base(k * 1e-3), 1e-3, 2)
    for k in range(1, 201):
        solo_b.advance(rot_base(k * 1e-3), 1e-3, 2)
    np.testing.assert_array_equal(a.state.x, solo_a.state.x)
    np.testing.assert_array_equal(b.state.x, solo_b.state.x)
    assert not np.array_equal(a.state.x, b.state.x)
    for arr in (base.Mr, base.Kr, base.fast.F, base.discretization(1e-3).Phi, base.op.K_terms):
        with pytest.raises(ValueError):
            arr[0, 0] = 1.0
