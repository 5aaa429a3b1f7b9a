"""Noise estimated from the data (rotor_model.diagnosis.noise).

Reference: synthetic FRFs with known noise on a smooth analytic H, a 2-DOF receptance (two modes in modal
superposition: H = sum_r 1 / (w_r^2 - w^2 + 2 i zeta_r w_r w), 40 Hz / 3 % and 110 Hz / 4 %), 2000 lines over
0.5-250 Hz (df = 0.125 Hz: 9.6 lines in the narrower half-power band 2 zeta f = 2.4 Hz). Noise: circular complex
Gaussian, real and imaginary parts each of std sqrt(floor^2 + (p |H|)^2) (p = 1 %, floor = 0.2 % of max |H|).

Tolerances. The estimator's own standard errors (inverse Fisher information of the exponential model of
|fourth difference|^2, times the correlation inflation 2.627 of adjacent fourth differences) are checked
against the spread of the estimates over 60 noise draws (not optimistic by more than 25 %: the relative standard error of a std from
60 draws is 1/sqrt(2 x 59) = 9 %, so 25 % is 2.7 of those); each single-draw estimate must then lie within 4 of
its standard errors of the truth (two-sided normal tail 6e-5 per check). For N = 1996 fourth differences the
floor of a floor-only channel has a relative standard error sqrt(2.627 / 1996) / 2 = 1.8 %, p of a
proportional-only channel about 2 % (measured below, not assumed). The curvature of H (H'' df^2) is not noise: its contribution is
bounded below (it biases p by about 0.5 of its standard error on this grid).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotor_model.diagnosis.noise import (DEFAULT_ORDER, INFLATION, _inflation, band_check, difference_filter,
                                        estimate_frf_noise, fit_channel, time_noise)
from rotor_model.errors import AnalysisError

F = np.linspace(0.5, 250.0, 2000)


def receptance(f):
    w = 2 * np.pi * f
    H = 0j
    for fn, zeta, r in ((40.0, 0.03, 1.0), (110.0, 0.04, 0.6)):
        wn = 2 * np.pi * fn
        H = H + r / (wn ** 2 - w ** 2 + 2j * zeta * wn * w)
    return H


H0 = receptance(F)
P_TRUE = 0.01
FLOOR_TRUE = 2e-3 * np.abs(H0).max()


def cnoise(rng, std):
    std = np.broadcast_to(std, F.shape)
    return std * rng.standard_normal(F.size) + 1j * std * rng.standard_normal(F.size)


def record(rng):
    """Channels: both noises on H; the floor alone on a zero response (a cross channel of a symmetric rotor);
    proportional noise alone on H."""
    return np.vstack([H0 + cnoise(rng, np.sqrt(FLOOR_TRUE ** 2 + (P_TRUE * np.abs(H0)) ** 2)),
                      cnoise(rng, FLOOR_TRUE),
                      H0 + cnoise(rng, P_TRUE * np.abs(H0))])


C = difference_filter(DEFAULT_ORDER)
KAPPA = _inflation(C)                       # variance inflation of the default (fourth) difference
N_LINES = F.size - DEFAULT_ORDER


def test_inflation_of_difference_sums_is_the_closed_form():
    """Correlation of adjacent second differences: -4/6 at lag 1, 1/6 at lag 2; |rho|^2 sums to 4/9 + 1/36.
    Fourth differences (taps 1, -4, 6, -4, 1, sum of squares 70): -56/70, 28/70, -8/70, 1/70."""
    assert INFLATION == pytest.approx(1 + 2 * (4 / 9 + 1 / 36), rel=1e-12)
    assert DEFAULT_ORDER == 4
    assert KAPPA == pytest.approx(1 + 2 * ((56 / 70) ** 2 + (28 / 70) ** 2 + (8 / 70) ** 2 + (1 / 70) ** 2),
                                  rel=1e-12)


def test_curvature_of_the_reference_receptance_is_small_against_the_noise():
    """The noise-free H's own fourth difference over the noise it is compared with: the estimate is only
    meaningful where this is small. Closed form of the bias on u_k: |d H0|^2 / (2 sum c^2) over m_k."""
    d = np.convolve(H0, C[::-1], mode="valid")
    h = DEFAULT_ORDER // 2
    m = FLOOR_TRUE ** 2 + (P_TRUE * np.abs(H0[h:-h])) ** 2
    ratio = np.abs(d) ** 2 / (2 * np.sum(C * C)) / m
    assert np.mean(ratio) < 0.005          # 0.5 % of the mean roughness: below the 1.8 % standard error


@pytest.fixture(scope="module")
def draws():
    rng = np.random.default_rng(20261216)
    return [estimate_frf_noise(record(rng)) for _ in range(60)]


def test_standard_errors_match_the_spread_over_noise_draws(draws):
    fl = np.array([d.floor for d in draws])
    pp = np.array([d.p for d in draws])
    se_fl = np.mean([d.se_floor for d in draws], axis=0)
    se_p = np.mean([d.se_p for d in draws], axis=0)
    # floor of channels 0 and 1, p of channels 0 and 2 (the identified ones). The quoted errors may be
    # conservative where the weights 1/m_k^2 vary (the inflation 2.627 is that of equal weights: measured up to
    # 1.45 x the spread on channel 0), never optimistic by more than the draws' 25 %
    for emp, pred in ((fl[:, 0].std(ddof=1), se_fl[0]), (fl[:, 1].std(ddof=1), se_fl[1]),
                      (pp[:, 0].std(ddof=1), se_p[0]), (pp[:, 2].std(ddof=1), se_p[2])):
        assert pred / 1.6 <= emp <= 1.25 * pred, (emp, pred)
    # the floor-only channel (p dropped as not significant): the one-parameter closed form
    # sqrt(2.627 / 1996) / 2 = 1.8 %, at most 1.3 x that (the weights vary a little with the clipped a_k)
    one = np.sqrt(KAPPA / N_LINES) / 2
    assert 0.97 * one <= se_fl[1] / FLOOR_TRUE <= 1.3 * one      # 0.97: the estimated floor (1.8 %) vs the true


def test_floor_and_p_come_back_within_their_standard_errors():
    rng = np.random.default_rng(7)
    nm = estimate_frf_noise(record(rng))
    # both noises
    assert abs(nm.floor[0] - FLOOR_TRUE) <= 4 * nm.se_floor[0]
    assert abs(nm.p[0] - P_TRUE) <= 4 * nm.se_p[0]
    assert nm.se_p[0] / P_TRUE < 0.1 and nm.se_floor[0] / FLOOR_TRUE < 0.03
    # floor only (cross channel): the floor within 4 standard errors, and p (not identified: |H| is the noise)
    # adds less than 1 % to sigma^2 anywhere
    assert abs(nm.floor[1] - FLOOR_TRUE) <= 4 * nm.se_floor[1]
    sig = nm.sigma(record(rng))[1]
    assert np.max(sig / nm.floor[1]) < 1.01
    # proportional only: p within 4 standard errors; the modelled sigma within 4 x p's relative error of the
    # true p |H| at the median line (the fitted floor matters only near the antiresonance, < 20 % there)
    assert abs(nm.p[2] - P_TRUE) <= 4 * nm.se_p[2]
    rel = np.abs(nm.sigma(H0[None])[2] / (P_TRUE * np.abs(H0)) - 1)
    assert np.median(rel) <= 4 * nm.se_p[2] / P_TRUE and rel.max() < 0.2


def test_sigma_follows_the_resonance_and_the_band_check_is_one():
    """sigma at the 40 Hz peak against 200 Hz (a decade lower |H|): the model's ratio; the roughness over the
    model's noise per quarter band is 1 within 4 x its standard error sqrt(2.627 / 500) / 2 = 3.6 % (+2 %)."""
    rng = np.random.default_rng(11)
    Hm = record(rng)
    nm = estimate_frf_noise(Hm)
    k40, k200 = np.argmin(abs(F - 40)), np.argmin(abs(F - 200))
    s_true = np.sqrt(FLOOR_TRUE ** 2 + (P_TRUE * np.abs(H0[[k40, k200]])) ** 2)
    s = nm.sigma(Hm)[0, [k40, k200]]
    # at the peak sigma ~ p |H|: within 4 x p's relative standard error (+1 %: the measured, noisy |H| enters)
    assert s == pytest.approx(s_true, rel=4 * nm.se_p[0] / nm.p[0] + 0.01)
    assert s_true[0] / s_true[1] > 5            # the check is meaningful: sigma varies along the record
    edges, r = band_check(Hm, nm, F)
    assert np.all(np.abs(r[[0, 2]] - 1) < 4 * np.sqrt(KAPPA / 500) / 2 + 0.02)


def test_white_noise_alone_gives_the_old_single_level():
    """A white record (floor only, on H): the model reduces to the updating's median estimator's level."""
    from rotor_model.updating.objective import sigma_frf
    rng = np.random.default_rng(3)
    h = H0 + cnoise(rng, FLOOR_TRUE)
    fl, p, se_fl, se_p, n = fit_channel(h)
    assert abs(fl - FLOOR_TRUE) <= 4 * se_fl
    assert sigma_frf(h) == pytest.approx(fl, rel=0.1)     # the median estimator's own spread is ~3 %
    # the curvature of the peaks can read as a little proportional noise: away from them (curvature roughness
    # below 10 % of the floor's) sigma is the floor within 4 of its standard errors at the median line
    hw = DEFAULT_ORDER // 2
    d = np.abs(np.convolve(H0, C[::-1], mode="valid"))
    away = np.r_[[False] * hw, d ** 2 / (2 * np.sum(C * C)) < 0.1 * FLOOR_TRUE ** 2, [False] * hw]
    assert away.mean() > 0.8
    sig = np.sqrt(fl ** 2 + (p * np.abs(h)) ** 2)
    assert abs(np.median(sig[away]) - FLOOR_TRUE) <= 4 * se_fl


def test_time_noise_per_channel():
    """Residual RMS with the fitted parameters' degrees of freedom taken off: unbiased for sigma^2 (reference:
    the residual of a linear least-squares fit has E[r^T r] = (n - p) sigma^2)."""
    rng = np.random.default_rng(5)
    t = np.linspace(0, 1, 4001)
    X = np.column_stack([np.ones_like(t), np.cos(20 * t), np.sin(20 * t)])
    sig = np.array([1e-6, 3e-6])
    Y = np.vstack([X @ rng.normal(size=3) + s * rng.standard_normal(t.size) for s in sig])
    coef = np.linalg.lstsq(X, Y.T, rcond=None)[0]
    s = time_noise(Y - (X @ coef).T, 3)
    # relative standard error of a std from 3998 dof: 1 / sqrt(2 x 3998) = 1.1 %; 4 of them
    assert s == pytest.approx(sig, rel=0.045)
    with pytest.raises(AnalysisError, match="samples"):
        time_noise(np.zeros((1, 3)), 3)


def test_bad_input_is_rejected_with_its_shape():
    with pytest.raises(AnalysisError, match="at least 8 lines"):
        fit_channel(np.ones(5, complex))


def test_floor_of_the_realistic_family_records_comes_back():
    """Independent data: the realistic family's generator (tools/realistic_family) adds to each FRF channel a
    floor of circular complex noise, std ``frf_floor_rel`` x max |H| of the driving-point channel per part
    (stated in the truth file, never in the set). The estimated floor of every channel within 4 of its
    standard errors (about 3.6 % for 496 lines). The generator's proportional noise (0.8 % of |H|) exceeds the
    floor only near the peaks, so p is mostly dropped as not significant; where it is kept, the curvature of
    the 0.5 Hz grid's peaks inflates it (1.0-1.6 x measured), which is not checked here."""
    import json
    from pathlib import Path

    from rotor_model.measurements import read_measurement_set
    root = Path(__file__).parent / "data" / "realistic_family"
    for name in ("rf_003", "rf_010"):
        tr = json.loads((root / "truth" / f"{name}.json").read_text())
        for rec in read_measurement_set(root / "sets" / name).records:
            if not hasattr(rec, "frequency_hz"):
                continue
            names = list(rec.channels)
            H = np.array([rec.channels[n] for n in names])
            nm = estimate_frf_noise(H)
            floor = tr["noise"]["frf_floor_rel"] * np.abs(H[names.index(rec.station + rec.direction)]).max()
            assert np.all(np.abs(nm.floor - floor) <= 4 * nm.se_floor), (name, rec.id, nm.floor / floor)
