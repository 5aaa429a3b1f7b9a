"""The default rig against the cross-check values of docs/physics.md 8.6 and docs/rig_assumptions.md (an
independent implementation of the same assumptions). Tolerances follow the digits quoted there."""
import dataclasses

import numpy as np
import pytest

from rotor_model.solvers.frequency import modal, stability_threshold, static, unbalance_response
from rotor_model.solvers.time_response import simulate
from rotor_model.units import rad_s_to_rpm, rpm_to_rad_s

W = rpm_to_rad_s(992)


def close(actual, desired, atol):
    """Element-wise |actual - desired| <= atol with per-element tolerances (numpy's helper takes scalars only)."""
    actual, desired, atol = (np.asarray(v, dtype=float) for v in (actual, desired, atol))
    assert np.all(np.abs(actual - desired) <= atol), (actual, desired, atol)


def test_undamped_frequencies_at_rest(model):
    """docs/rig_assumptions.md / physics.md 8.6: 13.24, 13.24, 30.67, 31.26, 189.27, 193.51, 303.16, 325.73 Hz.
    Tolerance 0.006 Hz (half the last quoted digit) plus 5e-5 relative: the quoted digits (5e-5 at 189 Hz, where
    the spec's 189.27 is 189.2758 here) and the spec's own statement that implementation variants of the mass
    matrix differ by up to 1e-4."""
    m = dataclasses.replace(model, Db=0 * model.Db, Di=0 * model.Di, Ki=0 * model.Ki)
    f = modal(m, 0.0, n_modes=8).damped_frequency_hz
    np.testing.assert_allclose(f, [13.24, 13.24, 30.67, 31.26, 189.27, 193.51, 303.16, 325.73], atol=0.006, rtol=5e-5)


def test_damped_modes_at_992_rpm(model):
    """physics.md 8.6: (29.99 Hz, 0.65 %), (30.96, 0.56 %), (68.96, 25.6 %), (70.53, 3.0 %), (311.1, 0.8 %),
    (335.4, 0.8 %); overdamped poles -1.10, -9.94, -13.4, -26.6 1/s; tolerances half the last quoted digit."""
    r = modal(model, W, n_modes=6)
    close(r.damped_frequency_hz, [29.99, 30.96, 68.96, 70.53, 311.1, 335.4],
          ([6e-3, 6e-3, 6e-3, 6e-3, 0.06, 0.06]))
    close(100 * r.damping_ratio, [0.65, 0.56, 25.6, 3.0, 0.8, 0.8],
          ([6e-3, 6e-3, 0.06, 0.06, 0.06, 0.06]))
    close(r.real_poles[:4], [-1.10, -9.94, -13.4, -26.6], ([6e-3, 6e-3, 0.06, 0.06]))
    # the lower of the split pair whirls backward, the upper forward (gyroscopic splitting, physics.md 1)
    assert r.whirl[:2] == ("backward", "forward")


def test_static_sag(model):
    """physics.md 8.6: static sag 0.80 mm (D1) and 1.67 mm (D2), downward; no horizontal sag at rest."""
    s = static(model).at_sensors
    assert s["D1z"] == pytest.approx(-0.80e-3, abs=6e-6) and s["D2z"] == pytest.approx(-1.67e-3, abs=6e-6)
    assert abs(s["D1x"]) < 1e-15 and abs(s["D2x"]) < 1e-15


def test_internal_damping_threshold(model):
    """physics.md 4.3 / 8.6: threshold ~16 700 rpm, unstable mode ~37 Hz forward (quoted to 3 digits: 0.5 %)."""
    r = stability_threshold(model, max_speed=rpm_to_rad_s(20000), n_grid=20)
    assert rad_s_to_rpm(r.threshold_speed) == pytest.approx(16700, rel=5e-3)
    assert r.frequency_hz == pytest.approx(37.0, abs=0.5) and r.whirl == "forward"


def test_unbalance_response_with_start_up(model):
    """physics.md 8.6: 'unbalance + gravity response at 992 rpm ~1.6 mm (D1) and ~1.1 mm (D2)': the largest
    horizontal excursion from the static position in a 10 s run from static equilibrium (start-up transient
    included), quoted to 2 digits: 5 %.

    The steady 1X amplitudes of the harmonic solve (``unbalance_response``) are checked against an independent
    path, the same run's last second: a least-squares fit of cos, sin and a constant at the spin frequency. The
    time stepper integrates the loads as the cubic through four nodes per 1 ms step (physics.md 7.3): a
    sinusoid's interpolation error is at most (W h)^4 / 24 * 0.012 ~ 6e-8 of it (the cubic remainder term for
    nodes h/3 apart), where the first-order hold it replaced scaled the fundamental by sinc^2(W h / 2) =
    1 - 9.0e-4. So the fit must equal the harmonic amplitude to 1e-4; what remains is the start-up transient of
    the least-damped mode (0.56 % at 31 Hz) after 9 s, exp(-9.8) ~ 6e-5 of its initial size, and the Ritz
    reduction at 1 kHz (< 1e-5, test_updating); measured 1e-6..3e-6. The old hold's factor would fail this
    (9e-4 > 1e-4)."""
    r = simulate(model, W, 10.0, reduction=1000.0)
    assert np.max(np.abs(r.channels["D1x"] - r.channels["D1x"][0])) == pytest.approx(1.6e-3, rel=0.05)
    assert np.max(np.abs(r.channels["D2x"] - r.channels["D2x"][0])) == pytest.approx(1.1e-3, rel=0.05)
    a = unbalance_response(model, W).amplitude
    tail = r.time >= r.time[-1] - 1.0
    t = r.time[tail]
    basis = np.column_stack([np.cos(W * t), np.sin(W * t), np.ones_like(t)])
    for ch in ("D1x", "D1z", "D2x", "D2z"):
        c = np.linalg.lstsq(basis, r.channels[ch][tail], rcond=None)[0]
        assert np.hypot(c[0], c[1]) == pytest.approx(a[ch], rel=1e-4), ch
