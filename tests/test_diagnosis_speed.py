"""Speed and phase of a run from its data (rotor_model.diagnosis.speed).

Reference: synthetic probe signals y_c = Re(Y1_c e^{i phi} + Y2_c e^{2 i phi}) + white noise, phi(t) the closed-form
angle of a speed that is offset and drifts linearly (phi(0) = 0 at the keyphasor mark), nominal 992 rpm.

Closed form of the nominal-speed fit's error: on a window [t_a, t_b] a fit at the nominal angle Omega_0 t of a
signal at Omega_0 t + dphi(t) returns Y1 times the window mean of e^{i dphi(t)} (to first order in the leakage of
a 0.1 rpm offset, which is 0.1 rpm / (60 / 2 s) = 0.3 % of a lobe). For dphi = d Omega t on [10, 12] s and
d Omega = 0.1 rpm: |1 - mean e^{i dphi}| = 0.115, an 11 % amplitude error; the test adds a drift of 0.3 rpm
over the 12 s since the mark (10 % then).

Tolerances: the estimated fit must recover Y1 within 4 of its stated standard deviations (noise part
sigma sqrt(2 / N) per part, and the propagated speed part); the stated speed standard deviation is checked
against 40 noise draws.
"""
from __future__ import annotations

import numpy as np
import pytest

from rotor_model.diagnosis.speed import RPM, estimate_speed, harmonic_fit_phase, harmonic_std, phase_angle
from rotor_model.errors import AnalysisError

NOM = 992.0 * RPM
Y1 = np.array([1e-4 * np.exp(0.3j), 0.7e-4 * np.exp(-1.1j)])
Y2 = np.array([5e-6, 3e-6j])


def signals(t, phi, noise, rng):
    return np.vstack([(Y1[c] * np.exp(1j * phi) + Y2[c] * np.exp(2j * phi)).real
                      + noise * rng.standard_normal(t.size) for c in range(2)])


def test_offset_and_drift_at_10_12_s_are_recovered_where_the_nominal_fit_loses_11_percent():
    rng = np.random.default_rng(992)
    # the run from the keyphasor mark at 0 to 12 s: 992.1 rpm at 6 s, drifting +0.3 rpm over the 12 s; the
    # window is the last 2 s (a record that is not steady), 0.05 rpm of drift inside it
    t = np.arange(10.0, 12.0, 1 / 4000.0)
    w_6, alpha = 992.1 * RPM, 0.3 * RPM / 12.0
    phi = phase_angle(t, w_6, alpha, 6.0)
    drift_rpm = alpha * (t[-1] - t[0]) / RPM
    noise = 1e-6                                          # 1 % of |Y1|
    y = signals(t, phi, noise, rng)
    # the nominal fit and its closed form
    a0, _, _ = harmonic_fit_phase(NOM * t, y, 6)
    closed = np.abs(1 - np.mean(np.exp(1j * (phi - NOM * t))))
    err0 = np.abs(a0[:, 0] - Y1) / np.abs(Y1)
    assert err0 == pytest.approx(closed, rel=0.01)        # 1 %: the leakage neglected in the closed form
    assert 0.09 < closed < 0.13
    # the estimate
    est = estimate_speed(t, y, NOM)
    assert est.used
    s = est.as_dict()
    assert abs(s["speed_rpm"] - (992.1 + 0.3 * (est.t_c - 6.0) / 12.0)) <= 4 * s["std_rpm"]
    assert abs(s["drift_rpm_over_window"] - drift_rpm) <= 4 * s["drift_std_rpm"]
    a, std1, r = harmonic_fit_phase(est.phi(t), y, 6)
    std = harmonic_std(std1, np.full(2, noise), a, est)
    assert np.all(np.abs(a[:, 0] - Y1) <= 4 * np.sqrt(2) * std[:, 0])     # complex error: 2 parts
    # the keyphasor is 10 s before the window: the drift estimated on 2 s and extrapolated over 11 s
    # (phi(t_c) moves by t_c^2 / 2 x d alpha) dominates the 1X's uncertainty (3.8 % measured), below the
    # 10 % the nominal fit loses; records that start at the keyphasor mark do not pay it (next test)
    assert np.all(std[:, 0] / np.abs(Y1) < 0.05)
    assert np.all(std[:, 0] > std1[0] * noise)


def test_record_from_the_keyphasor_mark_recovers_1x_within_the_noise():
    """A steady record from t = 0 (the realistic family's and ROSS's layout), 4 s at 500 Hz, 992.1 rpm with
    +0.3 rpm of drift: the 1X within 4 standard deviations, the speed part of it below the noise part x 3."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 4.0, 1 / 500.0)
    phi = phase_angle(t, 992.1 * RPM, 0.3 * RPM / 4.0, 2.0)
    y = signals(t, phi, 1e-6, rng)
    est = estimate_speed(t, y, NOM)
    a, std1, _ = harmonic_fit_phase(est.phi(t), y, 6)
    std = harmonic_std(std1, np.full(2, 1e-6), a, est)
    assert np.all(np.abs(a[:, 0] - Y1) <= 4 * np.sqrt(2) * std[:, 0])
    assert np.all(std[:, 0] < 3 * std1[0] * 1e-6)
    a0, _, _ = harmonic_fit_phase(NOM * t, y, 6)
    assert np.all(np.abs(a0[:, 0] - Y1) > 6 * np.sqrt(2) * std[:, 0])       # the nominal fit is off (1 %)


def test_record_at_exactly_nominal_speed_keeps_the_nominal_angle():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 2.0, 1 / 2000.0)
    y = signals(t, NOM * t, 1e-6, rng)
    est = estimate_speed(t, y, NOM)
    # chi^2 (2 dof) of the estimate against the nominal is below the 1e-3 quantile with probability 0.999
    assert not est.used and est.chi2 < 13.8
    np.testing.assert_array_equal(est.phi(t), NOM * t)


def test_stated_speed_std_matches_the_spread_over_draws():
    """40 draws of a 2 s record at 500 Hz (the realistic family's sampling): the spread of the estimated
    speed within 40 % of the stated std (relative standard error of a std from 40 draws: 11 %)."""
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 2.0, 1 / 500.0)
    phi = phase_angle(t, 992.3 * RPM, 0.0, 1.0)
    out = [estimate_speed(t, signals(t, phi, 3e-6, rng), NOM).as_dict() for _ in range(40)]
    sp = np.array([o["speed_rpm"] for o in out])
    st = np.mean([o["std_rpm"] for o in out])
    assert abs(sp.mean() - 992.3) < 4 * st / np.sqrt(40) + 1e-9
    assert sp.std(ddof=1) == pytest.approx(st, rel=0.4)


def test_a_large_tachometer_offset_is_found_by_the_scan():
    """3 rpm off on a 2 s record: 0.1 of a lobe (30 rpm), outside a purely local start only if the lobe
    were narrow; a 10 s record makes the lobe 6 rpm and the offset half of it."""
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 10.0, 1 / 500.0)
    y = signals(t, 995.0 * RPM * t, 1e-6, rng)
    est = estimate_speed(t, y, NOM)
    assert est.used and abs(est.speed_rpm - 995.0) <= 4 * est.as_dict()["std_rpm"]


def test_bad_input_names_the_quantity():
    with pytest.raises(AnalysisError, match="nominal speed"):
        estimate_speed(np.arange(100.0), np.zeros((1, 100)), 0.0)
    with pytest.raises(AnalysisError, match="samples"):
        estimate_speed(np.arange(10.0), np.zeros((1, 10)), NOM)


def test_speeds_of_the_realistic_family_runs_come_back():
    """Independent data: the realistic family's generator (tools/realistic_family) turns the rotor at the set
    point + an offset (up to +-0.4 rpm) + a slow sinusoidal drift (0.1-0.3 rpm, period 3-12 s), stated in the
    truth file (true mean, min and max over each record), never in the set. The estimate over the steady
    records (the whole record is the window) must lie within the true speed's range over the record widened
    by 4 of its standard deviations (the linear model of a sinusoidal drift gives the speed at the window
    centre, anywhere in that range), and be used (the offsets are far above the estimation noise)."""
    import json
    from pathlib import Path

    from rotor_model.measurements import read_measurement_set
    root = Path(__file__).parent / "data" / "realistic_family"
    n = 0
    for name in ("rf_003", "rf_007", "rf_010", "rf_030"):
        tr = {r["record"]: r for r in json.loads((root / "truth" / f"{name}.json").read_text())["runs"]}
        for rec in read_measurement_set(root / "sets" / name).records:
            if hasattr(rec, "frequency_hz") or not tr[rec.id]["steady"]:
                continue
            t = np.asarray(rec.time_s, float)
            y = np.array([np.asarray(rec.channels[c], float) for c in rec.channels])
            est = estimate_speed(t, y, rec.speed_rpm * RPM, n_fit=3)
            s, r = est.as_dict(), tr[rec.id]
            assert est.used
            assert r["true_min_rpm"] - 4 * s["std_rpm"] <= s["speed_rpm"] <= r["true_max_rpm"] + 4 * s["std_rpm"]
            n += 1
    assert n >= 10


def test_reduce_set_carries_speed_and_noise_and_keeps_the_old_reduction_at_nominal_speed():
    """The wiring (data.reduce_set): on a realistic-family set the runs are fitted at the estimated angle (the
    forward model's speed is the estimate), FRF weights come from the per-line noise model; on an in-memory
    set with ``noise_std`` at exactly the nominal speed, the reduction is the nominal one (the same amplitudes
    as data.harmonic_fit, to rounding, and a uniform sigma)."""
    from pathlib import Path

    from rotor_model.assembly import build_model
    from rotor_model.diagnosis.data import harmonic_fit, reduce_set
    from rotor_model.measurements import FrfRecord, MeasurementSet, TimeRecord, read_measurement_set
    from rotor_model.rig import default_rig
    model = build_model(default_rig(), with_split=False)
    root = Path(__file__).parent / "data" / "realistic_family" / "sets" / "rf_003"
    frfs, runs, _ = reduce_set(read_measurement_set(root), model)
    for it in frfs:
        assert it.noise_source == "estimated" and it.sigma.shape == it.data.shape
        assert set(it.noise_summary()["channels"]) == set(it.names)
    for it in runs:
        s = it.speed_summary()
        assert s["used"] and it.speed == pytest.approx(s["speed_rpm"] * RPM, rel=1e-12)
        assert it.sigma_ch.shape == (len(it.names),) and it.noise_source == "residual"
        assert np.all(it.std[:, 0] > 0)
    # exactly nominal, noise_std given
    rng = np.random.default_rng(8)
    t = np.arange(0.0, 2.0, 1 / 2000.0)
    y = signals(t, NOM * t, 1e-6, rng)
    f = np.linspace(1.0, 200.0, 400)
    h = 1e-6 / (1 - (f / 80.0) ** 2 + 0.05j * f / 80.0)
    ms = MeasurementSet(records=(
        TimeRecord(id="run", speed_rpm=992.0, time_s=t, channels={"D1x": y[0], "D1z": y[1]}, steady=True,
                   noise_std=1e-6),
        FrfRecord(id="frf", speed_rpm=0.0, station="D2", direction="x", frequency_hz=f,
                  channels={"D2x": h, "D2z": 0 * h + 1e-9}, noise_std=2e-9)))
    frfs, runs, _ = reduce_set(ms, model)
    assert not runs[0].speed_estimate.used and runs[0].speed == NOM
    a, std1, _ = harmonic_fit(t, y, NOM, 6)
    np.testing.assert_allclose(runs[0].amp, a, rtol=0, atol=1e-12 * np.abs(a).max())
    np.testing.assert_allclose(runs[0].std, np.broadcast_to(std1 * 1e-6, a.shape), rtol=1e-12)
    assert frfs[0].noise_source == "noise_std" and np.all(frfs[0].sigma == 2e-9)


def test_speeds_of_the_ross_battery_runs_come_back():
    """Independent data: the ROSS battery (tools/ross_battery) runs each record at a constant speed drawn
    around the nominal, stated per run in the truth file (``true_speed_rpm``), never in the set; the records
    start at the keyphasor mark. Where the estimate is used it lies within 4 of its standard deviations of the
    truth; where it is not, the truth is within 4 standard deviations of the nominal."""
    import json
    from pathlib import Path

    from rotor_model.measurements import read_measurement_set
    root = Path(__file__).parent / "data" / "ross_battery"
    n_used = 0
    for name in ("ross_016", "ross_023"):
        true = json.loads((root / "truth" / f"{name}.json").read_text())["true_speed_rpm"]
        for rec in read_measurement_set(root / "sets" / name).records:
            if hasattr(rec, "frequency_hz"):
                continue
            t = np.asarray(rec.time_s, float)
            y = np.array([np.asarray(rec.channels[c], float) for c in rec.channels])
            est = estimate_speed(t, y, rec.speed_rpm * RPM, n_fit=3)
            s, truth = est.as_dict(), true[str(int(round(rec.speed_rpm)))]
            ref = s["speed_rpm"] if est.used else rec.speed_rpm
            assert abs(ref - truth) <= 4 * s["std_rpm"], (name, rec.id, s, truth)
            n_used += est.used
    assert n_used >= 3
