"""The two nuisances of a run that the engine fits with the unbalances (rotor_model.diagnosis.engine.Problem):
probe runout (a constant nX vector per channel, the same at every speed) and a rotor-angle offset per run whose
speed is off its set point (the angle at the window, extrapolated back to the keyphasor mark, then depends on a
speed history the record does not hold).

Reference: closed-form transforms of a clean set (``onboard-rotor synth``, nominal speed, white noise 1 % of the
record RMS). Runout: a track pattern r(psi) = sum_n Re(R_n e^{-i n psi}) of each station, read by a probe at angle
theta (from +z toward +x, the sense of rotation) at the rotor angle psi = theta - Omega t and added to every run's
samples, shows up as R_n in the z probe's nX amplitude and (-i)^n R_n in the x probe's, at every speed. Angle offset: shifting a run's time
axis by tau (time_s -> time_s + tau) turns its rotor angle Omega t into Omega t - Omega tau, an offset
delta = -Omega tau that rotates its nX by e^{i n delta}; labelling its set point 0.4 rpm off the true speed makes
the speed estimate differ significantly from it, which frees the offset.

Tolerances: the fitted runout within 5 of the largest harmonic standard deviation (sigma sqrt(2/N) per part:
a few 1e-8 m against vectors of 2e-6 to 6e-6 m); the offsets, relative to one run, to 2e-3 rad (the 1X phase
noise is about sigma / |Y1| sqrt(2/N) ~ 3e-4 rad); J with the nuisances fitted within the noise (< 2, the
noise level is 1), and without them far above it (> 20), so the test can fail both ways."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from rotor_model.diagnosis.engine import Problem
from rotor_model.updating.jobs import load_set

#: runout of each station's track, nX vector as its z probe reads it; the x probe reads (-i)^n times it
RUNOUT = {"D1": {1: 4e-6 * np.exp(0.7j), 2: 2e-6 * np.exp(-1.9j), 3: 2e-6 * np.exp(0.4j)},
          "D2": {1: 6e-6 * np.exp(-0.5j), 2: 3e-6 * np.exp(1.1j)}}
TAU = {"run_400": 2.0e-3, "run_700": -1.5e-3, "run_992": 1.0e-3}      # s


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    s = tmp_path_factory.mktemp("nuisance") / "set"
    r = subprocess.run([sys.executable, "-m", "rotor_model.cli", "synth", str(s), "--records",
                        "frf_d2x,run_400,run_700,run_992", "--n-freq", "200", "--seed", "11"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return load_set(s)


def _transformed(mset, runout=True, offsets=True):
    recs = []
    for rec in mset.records:
        if rec.id in TAU:
            t = np.asarray(rec.time_s, float)
            w = rec.speed_rad_s
            ch = {}
            for name, y in rec.channels.items():
                y = np.asarray(y, float).copy()
                for n, v in (RUNOUT[name[:-1]].items() if runout else ()):
                    # the track read at rotor angle theta - phi (probe angle theta from +z toward +x)
                    theta = 0.5 * np.pi if name[-1] == "x" else 0.0
                    y += (v * np.exp(1j * n * (w * t - theta))).real
                ch[name] = y
            kw = {"channels": ch}
            if offsets:
                kw.update(time_s=t + TAU[rec.id], speed_rpm=rec.speed_rpm + 0.4)
            rec = dataclasses.replace(rec, **kw)
        recs.append(rec)
    return dataclasses.replace(mset, records=tuple(recs))


def _J(P, fit, ids):
    return sum(fit.chi2[i] for i in ids) / sum(P.n_data[i] for i in ids)


def test_angle_offsets_are_recovered_up_to_their_common_rotation(clean):
    """A common rotation of every run, the unbalances and the runout is the one direction the data cannot fix
    (the prior of the offsets, std 0.5 rad about 0, picks one): the offsets are compared relative to run_992."""
    rig, _, mset = clean
    P = Problem(rig, _transformed(mset, runout=False))
    assert all(it.phase_free for it in P.runs)
    fit = P.baseline(train=P.all_ids)
    # the rotation each run's reduction carries: -Omega tau plus the estimated speed's extrapolation back to the
    # keyphasor mark (random, of the order of the propagated phase std), read off against the run at nominal
    P0 = Problem(rig, mset)
    y0 = {it.id: it.data[:, 0] for it in P0.runs}
    ref = {it.id: float(np.angle(np.sum(np.conj(y0[it.id]) * it.data[:, 0]))) for it in P.runs}
    assert all(abs(ref[it.id] + it.speed * TAU[it.id]) < 0.1 for it in P.runs)
    got = {it.id: fit.coefficients[f"phase.{it.id}"] for it in P.runs}
    for k in ("run_400", "run_700"):
        assert got[k] - got["run_992"] == pytest.approx(ref[k] - ref["run_992"], abs=2e-3), k
    assert _J(P, fit, [it.id for it in P.runs]) < 2.0


def test_runout_is_recovered_within_the_harmonic_noise(clean):
    rig, _, mset = clean
    P = Problem(rig, _transformed(mset, offsets=False))
    assert not any(it.phase_free for it in P.runs)
    test = P.decide_runout(P.all_ids)
    assert test["on"] and test["chi2_drop"] > 10 * test["threshold"]
    fit = P.baseline(train=P.all_ids)
    std = max(float(np.max(it.std_noise)) for it in P.runs)
    for st in ("D1", "D2"):
        for n in (1, 2, 3):
            got = fit.coefficients[f"runout.{st}.{n}X"]
            assert abs(got - RUNOUT[st].get(n, 0.0)) < 5 * std, (st, n, got)


def test_with_both_nuisances_the_runs_are_left_at_the_noise(clean):
    rig, _, mset = clean
    P = Problem(rig, _transformed(mset))
    runs = [it.id for it in P.runs]
    off = P.baseline(train=P.all_ids)
    assert P.decide_runout(P.all_ids)["on"]
    on = P.baseline(train=P.all_ids)
    assert _J(P, on, runs) < 2.0 < 20.0 < _J(P, off, runs)


def test_runout_stays_off_on_a_clean_set_and_the_angle_fixed_at_nominal_speed(clean):
    """A clean set at its nominal speed: no offset is freed (the speed estimate keeps the nominal), and the
    runout test does not pass (the likelihood-ratio test at p = 1e-4: a false switch-on is a 1e-4 event)."""
    rig, _, mset = clean
    P = Problem(rig, mset)
    assert not any(it.phase_free for it in P.runs)
    test = P.decide_runout(P.all_ids)
    assert not test["on"] and test["chi2_drop"] < test["threshold"]
    assert not any(k.startswith("phase.") or k.startswith("runout.") for k in P.baseline().coefficients)


def test_runout_needs_three_runs(clean):
    rig, _, mset = clean
    two = dataclasses.replace(mset, records=tuple(r for r in _transformed(mset).records if r.id != "run_700"))
    P = Problem(rig, two)
    test = P.decide_runout(P.all_ids)
    assert not test["on"] and "fewer than 3 runs" in test["reason"]
