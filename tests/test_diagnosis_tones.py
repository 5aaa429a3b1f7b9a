"""Non-synchronous tones found and fitted beside a run's harmonics (rotor_model.diagnosis.tones).

Reference signals: four probe channels y_c = Re(sum_n Y_nc e^{i n phi}) + A_c cos(w t + p_c) + white noise, phi
the rotor angle at 992 rpm, a 2 s window at 500 Hz (the realistic family's records are 1.4-3.6 s at 500 Hz and
carry ball-pass tones at 2.9-3.7 orders).

Independent references:
- the leakage of a line into a harmonic fitted without it: to first order (the harmonics many lobes apart), the
  single-frequency fit's closed form, the window mean of e^{i (w - n Omega) t}, a Dirichlet kernel;
- the frequency's Cramer-Rao bound for a real sinusoid in white noise (Kay, Fundamentals of Statistical Signal
  Processing I, 1993, example 3.14): var(w) >= 12 / (eta N (N^2 - 1) dt^2), SNR eta = A^2 / (2 sigma^2), with the Fisher information
  of several channels sharing the frequency summed over the channels (sum of eta_c); beside harmonics, the
  same bound with them as nuisance parameters (the Schur complement of the Fisher matrix, built here from the
  signal's derivative; without harmonics it is checked to reduce to Kay's closed form);
- Monte Carlo scatter over noise draws, against the standard deviation the fit states.

Tolerances: Monte Carlo ratios of a standard deviation over n draws have a relative standard error of
1 / sqrt(2 n) (7 % for n = 100), so [0.75, 1.33] is about 4 standard errors either way; the false-alarm count
is bounded by a binomial tail (see the test).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotor_model.diagnosis.speed import RPM, estimate_speed, harmonic_fit_phase
from rotor_model.diagnosis.tones import EXCLUDE_LOBES, P_FALSE, find_tones

W = 992.0 * RPM
FR = W / (2 * np.pi)
T_S = 2.0
DT = 1 / 500.0
T = np.arange(0.0, T_S, DT)
Y = np.array([[1e-4 * np.exp(0.3j), 5e-6 * np.exp(1j), 3e-6 * np.exp(-2j)],
              [0.7e-4 * np.exp(-1.1j), 4e-6, 2e-6j],
              [0.5e-4 * np.exp(2.0j), 3e-6j, 1.5e-6],
              [0.9e-4, 2e-6 * np.exp(0.5j), 2.5e-6 * np.exp(1.5j)]])       # (channel, harmonic 1..3)
SIGMA = 1e-6


def harmonics(phi):
    n = np.arange(1, Y.shape[1] + 1)
    return (Y[:, :, None] * np.exp(1j * n[None, :, None] * phi[None, None, :])).sum(axis=1).real


def tone(f_hz, amp, phase):
    return amp[:, None] * np.cos(2 * np.pi * f_hz * T[None, :] + phase[:, None])


TONE_AMP = np.array([4e-6, 3e-6, 2e-6, 5e-6])       # 4 sigma per sample: like a ball-pass tone of ~1 N
TONE_PH = np.array([0.1, 1.2, -2.0, 2.5])


@pytest.mark.parametrize("lobes", [0.6, 2.5])
def test_a_line_near_3x_is_found_and_removed_from_the_3x_estimate(lobes):
    rng = np.random.default_rng(3)
    f_tone = 3 * FR + lobes / T_S
    clean = harmonics(W * T) + tone(f_tone, TONE_AMP, TONE_PH)
    # without the tone: the 3X estimate carries the leakage; closed form (single-frequency fit, the image term at
    # w + 3 Omega neglected): A e^{ip} times the window mean of e^{i (w - 3 Omega) t}, since A cos(w t + p) =
    # Re(A e^{ip} e^{i w t}) in the fit's convention y = Re(Y e^{i n phi})
    a0, _, _ = harmonic_fit_phase(W * T, clean, 6)
    kern = np.mean(np.exp(1j * (2 * np.pi * f_tone - 3 * W) * T))
    leak = TONE_AMP * np.exp(1j * TONE_PH) * kern
    err0 = a0[:, 2] - Y[:, 2]
    # 10 % of the leakage: the joint fit's coupling to 2X and 4X, |kernel| ~ 1 / (pi x 33 lobes) = 1 % each,
    # and the image term
    assert np.all(np.abs(err0 - leak) < 0.1 * np.abs(leak))
    errs, zs, dfs = [], [], []
    for _ in range(100):
        y = clean + SIGMA * rng.standard_normal(clean.shape)
        tones = find_tones(T, W * T, y, 6, 3)
        assert len(tones) == 1
        dfs.append(tones[0].hz - f_tone)
        a, std1, _ = harmonic_fit_phase(W * T, y, 6, t=T, tones=[2 * np.pi * tn.hz for tn in tones])
        e = a[:, 2] - Y[:, 2]
        errs.append(e)
        zs.append(np.concatenate([e.real, e.imag]) / (std1[2] * SIGMA))
    errs, zs = np.array(errs), np.array(zs)
    # the leakage was 22 (0.6 lobe) or 6 (2.5 lobes) of the 3X's noise standard deviations without a tone
    # (sigma sqrt(2 / N) per part), on the weakest channel; with the tone fitted the error is noise-sized (at
    # 0.6 lobe inflated about 2 times by the tone's correlation with the 3X)
    rms = np.sqrt(np.mean(np.abs(errs) ** 2))
    assert np.min(np.abs(leak)) > (8 if lobes < 1 else 3) * rms
    # the stated standard deviation (joint design) matches the scatter
    assert 0.75 < np.sqrt(np.mean(zs ** 2)) < 1.33
    # the frequency against its Cramer-Rao bound with the harmonics and the tone's amplitudes as nuisance
    # parameters (the Schur complement of the Fisher matrix; it reduces to Kay's closed form without harmonics)
    ratio = np.sqrt(np.mean(np.square(dfs))) / crb_hz(f_tone, with_harmonics=True)
    assert 0.75 < ratio < 1.33
    assert crb_hz(f_tone, with_harmonics=False) == pytest.approx(
        np.sqrt(24 * SIGMA ** 2 / (np.sum(TONE_AMP ** 2) * T.size * (T.size ** 2 - 1) * DT ** 2)) / (2 * np.pi),
        rel=0.01)                                     # 1 %: the closed form's large-N approximations


def crb_hz(f_tone, with_harmonics):
    """Cramer-Rao bound [Hz] of the tone's frequency: 1 / sqrt(sum_c |P d_c|^2 / sigma^2), d_c = dy_c / dw,
    P the projection onto the complement of the linear columns (mean and harmonics if ``with_harmonics``, the
    tone's own cos and sin)."""
    w = 2 * np.pi * f_tone
    cols = [np.cos(w * T), np.sin(w * T)]
    if with_harmonics:
        cols.append(np.ones_like(T))
        for n in range(1, 7):
            cols += [np.cos(n * W * T), np.sin(n * W * T)]
    Q, _ = np.linalg.qr(np.column_stack(cols))
    d = -TONE_AMP[:, None] * T[None, :] * np.sin(w * T[None, :] + TONE_PH[:, None])
    Pd = d - (d @ Q) @ Q.T
    return 1.0 / np.sqrt(np.sum(Pd ** 2) / SIGMA ** 2) / (2 * np.pi)


def test_no_tone_is_found_in_noise_beyond_the_stated_false_alarm_rate():
    # 300 runs of harmonics and white noise, noise level estimated from the data. With P_FALSE = 1e-3 per run,
    # P(>= 3 false tones in 300) = 3.6e-3 (binomial): a search that under-counts its trials (the grid is
    # oversampled 8 times and refined) would exceed it.
    rng = np.random.default_rng(11)
    clean = harmonics(W * T)
    found = sum(len(find_tones(T, W * T, clean + SIGMA * rng.standard_normal(clean.shape), 6, 3))
                for _ in range(300))
    assert P_FALSE == 1e-3
    assert found <= 2


def test_a_line_within_the_exclusion_zone_is_left_to_the_harmonic():
    # 0.1 lobe from 3X: no fit on this record can tell it from the 3X itself; it is not searched (the documented
    # consequence: it stays in the 3X estimate)
    f_tone = 3 * FR + 0.1 / T_S
    assert 0.1 < EXCLUDE_LOBES
    y = harmonics(W * T) + tone(f_tone, TONE_AMP, TONE_PH)
    assert all(tn.lobes >= EXCLUDE_LOBES for tn in find_tones(T, W * T, y, 6, 3))


def test_the_speed_estimate_with_the_tone_is_not_pulled_by_it():
    # a run 0.2 rpm off the nominal with a strong line 0.6 lobe above 3X: the speed fitted with the tone's
    # columns lands within 4 stated standard deviations of the truth
    rng = np.random.default_rng(5)
    w_true = W + 0.2 * RPM
    f_tone = 3 * w_true / (2 * np.pi) + 0.6 / T_S
    y = harmonics(w_true * T) + tone(f_tone, 5 * TONE_AMP, TONE_PH) + SIGMA * rng.standard_normal((4, T.size))
    est0 = estimate_speed(T, y, W, n_fit=3)
    tones = find_tones(T, est0.phi(T), y, 6, 3)
    assert len(tones) >= 1 and abs(tones[0].hz - f_tone) < 0.05 / T_S
    est = estimate_speed(T, y, W, n_fit=3, tones=[2 * np.pi * tn.hz for tn in tones])
    s = est.as_dict()
    assert abs(s["speed_rpm"] - w_true / RPM) <= 4 * s["std_rpm"]


def test_the_realistic_familys_ball_pass_tone_is_found_in_every_run_of_rf_003():
    """Independent data: rf_003 (tools/realistic_family) carries an outer-race ball-pass force at bearing 1 of
    order 3.641 (its truth file), integrated with the rotor. data.reduce_set finds it in each of the three runs
    at that order (to 0.002: the speed drifts by up to 0.3 rpm, 0.07 %, and the order is taken at the window's
    mean speed) and fits it beside the harmonics."""
    import json
    from pathlib import Path

    from rotor_model.assembly import build_model
    from rotor_model.diagnosis.data import reduce_set
    from rotor_model.measurements import read_measurement_set
    from rotor_model.rig import default_rig
    root = Path(__file__).parent / "data" / "realistic_family"
    truth = json.loads((root / "truth" / "rf_003.json").read_text())
    order = truth["truth_model_case"]["artefacts"]["ball_pass"][0]["order"]
    _, runs, _ = reduce_set(read_measurement_set(root / "sets" / "rf_003"), build_model(default_rig(),
                                                                                         with_split=False))
    assert len(runs) == 3
    for it in runs:
        assert any(abs(tn.order - order) < 2e-3 for tn in it.tones), (it.id, it.tones)
