"""Leak-free cross-validation of the diagnosis (docs/diagnosis.md, steps 3 and 6-8): no record held out in a fold
may influence that fold's screening, location choice or fit.

Reference: the definition itself. With two folds (fold 0 holds out the median-speed run, fold 1 the last FRF),
a perturbation of the last FRF's data must leave every fit of fold 1 exactly as it was (same location, same
parameters to 1e-9 relative: the fits are deterministic, and an influence through a start point or a
screening choice moves them by far more than that; a least-squares fit stopped at xtol 1e-10 reproduces its
values to round-off), while fold 0, which trains on that FRF, moves (so the perturbation is one the engine
sees, and the test can fail)."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from rotor_model.diagnosis.candidates import drift_params
from rotor_model.diagnosis.engine import Problem, _restart, diagnose
from rotor_model.updating.jobs import load_set


@pytest.fixture(scope="module")
def synth_set(tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("cv"))


def _synth(tmp_path):
    s = tmp_path / "set"
    r = subprocess.run([sys.executable, "-m", "rotor_model.cli", "synth", str(s), "--records",
                        "frf_d2x,frf_d2z,run_400,run_700,run_992", "--n-freq", "200", "--set",
                        "bearing2.kzz=13000", "--seed", "5"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return load_set(s)


def _perturbed(mset, rid, factor, lines=slice(None)):
    recs = []
    for rec in mset.records:
        if rec.id == rid:
            def scaled(v):
                v = np.array(v)
                v[lines] = v[lines] * factor
                return v
            rec = dataclasses.replace(rec, channels={k: scaled(v) for k, v in rec.channels.items()})
        recs.append(rec)
    return dataclasses.replace(mset, records=tuple(recs))


def _fold_values(d, k):
    out = {"none": d.baseline.folds[k].coefficients, "parameter_drift": d.drift.folds[k].values}
    for e, f in d.fits.items():
        out[e] = (f.candidate.label, f.folds[k].values)
    return out


@pytest.mark.parametrize("line_folds", [False, True])
def test_a_held_out_record_does_not_influence_its_fold(synth_set, line_folds):
    """With ``line_folds`` the held-out FRF record is frf_d2z's odd lines (data.split_lines), its even lines train
    fold 1, and only the odd lines are perturbed: each half's noise model is its own, so fold 1 must not move."""
    rig, _, mset = synth_set
    kw = dict(effects=("bearing_cross_coupling", "added_mass"), n_joint=2, workers=1, line_folds=line_folds)
    d0 = diagnose(rig, mset, **kw)
    P = d0.problem
    held = "frf_d2z.b" if line_folds else "frf_d2z"
    assert [h for _, h in P.folds] == [["run_700"], [held]]
    assert held not in P.screen and "run_700" not in P.screen
    if line_folds:
        assert "frf_d2z.a" in P.screen and "frf_d2z.a" in P.folds[1][0]
    d1 = diagnose(rig, _perturbed(mset, "frf_d2z", 1.05, slice(1, None, 2) if line_folds else slice(None)), **kw)
    # the model-form tolerance is calibrated on the screening records only
    assert d1.problem.rho == P.rho
    # the screening (every candidate's fit and the location kept per effect) saw neither held-out record
    for e in d0.screening:
        s0, s1 = d0.screening[e][0], d1.screening[e][0]
        assert s0.candidate.label == s1.candidate.label
        for k, v in s0.values.items():
            assert np.isclose(s1.values[k], v, rtol=1e-9, atol=0), (e, k)
    # fold 1 (frf_d2z held out): the same fits
    a, b = _fold_values(d0, 1), _fold_values(d1, 1)
    assert a.keys() == b.keys()
    for e in a:
        va, vb = (a[e][1], b[e][1]) if isinstance(a[e], tuple) else (a[e], b[e])
        if isinstance(a[e], tuple):
            assert a[e][0] == b[e][0]
        for k, v in va.items():
            assert np.isclose(vb[k], v, rtol=1e-9, atol=0), (e, k)
    # fold 0 trains on frf_d2z: its drift fit moves
    a0, b0 = _fold_values(d0, 0)["parameter_drift"], _fold_values(d1, 0)["parameter_drift"]
    assert max(abs(b0[k] / a0[k] - 1) for k in a0 if a0[k]) > 1e-6


def test_a_fit_ends_no_worse_than_its_best_start(synth_set):
    """``Problem.fit(..., starts=...)`` starts the local fit from the lowest-cost of its start points, so it ends no
    worse than any of them (a trust-region step is only taken when it lowers the cost). The drift subset contains
    the baseline (bearing values at the rig's, unbalances fitted): started far off (every bearing value x 2.5)
    with one iteration, the fit stays far above the baseline; given the rig's values as a second start, it ends
    at or below the baseline's chi^2 (slack 1e-9 relative: round-off of the same residual). Without the rig's
    values among the starts a weak added mass of the own battery (set_000, seed 20261213) had its drift fit end
    at J 3.3 against the baseline's 1.9, and every joint fit with it."""
    rig, _, mset = synth_set
    P = Problem(rig, mset)
    train = P.folds[1][0]
    dp = drift_params(rig)
    far = [_restart(p, p.start * 2.5) if "bearing" in p.name else p for p in dp]
    ref = P.baseline(train=train).total(train)
    bad = P.fit("drift", "parameter_drift", None, far, train=train, max_nfev=1)
    assert bad.total(train) > 2 * ref
    good = P.fit("drift", "parameter_drift", None, far, train=train, max_nfev=1,
                 starts=[{p.name: p.start for p in dp}])
    assert good.total(train) <= ref * (1 + 1e-9)


def test_every_fold_drift_fit_ends_no_worse_than_the_baseline(synth_set):
    """In the engine, every fold's drift fit has the rig's values among its starts, so on that fold's training
    records it ends at or below the baseline it contains (same reference and slack as above)."""
    rig, _, mset = synth_set
    d = diagnose(rig, mset, effects=("bearing_cross_coupling",), n_joint=1, workers=1)
    P = d.problem
    for k, (train, _) in enumerate(P.folds):
        ref = P.baseline(train=train).total(train)
        assert d.drift.folds[k].total(train) <= ref * (1 + 1e-9), k


def test_line_folds_split_every_frf_into_its_alternate_lines(synth_set):
    """``line_folds`` (data.split_lines): each FRF becomes <id>.a (even lines) and <id>.b (odd lines), which
    interleave back to the whole record exactly (reference: the record itself); the default fold holds out the
    last FRF's odd lines; a record named whole in ``held_out`` holds out both halves; each half's noise model is
    fitted on its own lines (its sigma differs from the whole record's at the same lines)."""
    rig, _, mset = synth_set
    whole = Problem(rig, mset)
    P = Problem(rig, mset, line_folds=True)
    assert [it.id for it in P.frfs] == [f"{it.id}.{h}" for it in whole.frfs for h in "ab"]
    for it in whole.frfs:
        a, b = P.items[it.id + ".a"], P.items[it.id + ".b"]
        f = np.empty(it.f.size)
        f[0::2], f[1::2] = a.f, b.f
        data = np.empty_like(it.data)
        data[:, 0::2], data[:, 1::2] = a.data, b.data
        assert np.array_equal(f, it.f) and np.array_equal(data, it.data)
        if it.noise_source == "estimated":
            assert not np.allclose(a.sigma, it.sigma[:, 0::2], rtol=1e-6)
    assert P.folds[1][1] == [whole.frfs[-1].id + ".b"]
    named = Problem(rig, mset, line_folds=True, held_out=[whole.frfs[-1].id])
    assert named.held == [whole.frfs[-1].id + ".a", whole.frfs[-1].id + ".b"]


def _second_located(rig, mset):
    """Step 8's location of a second effect (an added mass) on top of a first (bearing2's cross coupling fitted
    with the drift subset on the screening records), as the engine screens it."""
    from rotor_model.diagnosis.candidates import candidates
    from rotor_model.diagnosis.engine import _Pool, _screen_second
    P = Problem(rig, mset)
    S = P.screen
    c = next(c for c in candidates(rig, "bearing_cross_coupling") if "bearing2" in c.label)
    first = P.fit(c.label, c.effect, c, list(c.params) + list(drift_params(rig)), train=S)
    solo = candidates(rig, "added_mass")[20]            # a location the coarse pass does not hold (node 21)
    with _Pool(P, 1) as pool:
        f, n, _ = _screen_second(P, pool, first, "added_mass", solo, rig, S)
    return f, n


@pytest.mark.slow
def test_the_second_effect_location_sees_no_held_out_record(synth_set):
    """The second effect of a pair is located on the screening records only (engine._screen_second): perturbing
    either held-out record (the last FRF, the median-speed run) by 5 % leaves its location and values the same to
    1e-9 (as above), while perturbing a screening record (the first FRF) moves them, so the test can fail. The
    screening fits every coarse location, the neighbours of the two best and the location screened alone."""
    rig, _, mset = synth_set
    f0, n0 = _second_located(rig, mset)
    assert n0 >= 12
    for rid in ("frf_d2z", "run_700"):
        f1, n1 = _second_located(rig, _perturbed(mset, rid, 1.05))
        assert (f1.candidate.label, n1) == (f0.candidate.label, n0), rid
        for k, v in f0.values.items():
            assert np.isclose(f1.values[k], v, rtol=1e-9, atol=0), (rid, k)
    f2, _ = _second_located(rig, _perturbed(mset, "frf_d2x", 1.05))
    moved = max(abs(f2.values[k] / v - 1) for k, v in f0.values.items() if v and k in f2.values)
    assert f2.candidate.label != f0.candidate.label or moved > 1e-6


def _pair_screened(rig, mset):
    """Step 8's pair screening (engine._pair_screen): bearing2's cross coupling and an added mass at node 17
    fitted at once on the screening records from both start grids, the drift subset at the rig's values."""
    from rotor_model.diagnosis.candidates import candidates
    from rotor_model.diagnosis.engine import _fit_one, _pair_screen, _screen_one
    import rotor_model.diagnosis.engine as E
    P = Problem(rig, mset)
    S = P.screen
    dp = drift_params(rig)
    c1 = next(c for c in candidates(rig, "bearing_cross_coupling") if "bearing2" in c.label)
    c2 = next(c for c in candidates(rig, "added_mass") if c.location == {"node": 17})
    E._PROBLEM = P
    try:
        first = _screen_one(("bearing_cross_coupling", c1, {p.name: p.start for p in dp}, {}, S))
        return _fit_one(_pair_screen(P, "bearing_cross_coupling", c1, c2, dp, first, rig, S))
    finally:
        E._PROBLEM = None


@pytest.mark.slow
def test_the_pair_screening_sees_no_held_out_record(synth_set):
    """The pair screening of step 8 (both effects' grids at once) fits on the screening records only: perturbing
    either held-out record by 5 % leaves its values the same to 1e-9 (as above), perturbing a screening record
    (the first FRF) moves them, so the test can fail."""
    rig, _, mset = synth_set
    f0 = _pair_screened(rig, mset)
    assert any(k.startswith("second.") for k in f0.values)
    for rid in ("frf_d2z", "run_700"):
        f1 = _pair_screened(rig, _perturbed(mset, rid, 1.05))
        for k, v in f0.values.items():
            assert np.isclose(f1.values[k], v, rtol=1e-9, atol=0), (rid, k)
    f2 = _pair_screened(rig, _perturbed(mset, "frf_d2x", 1.05))
    assert max(abs(f2.values[k] / v - 1) for k, v in f0.values.items() if v) > 1e-6


def test_a_pair_started_at_the_second_effects_null_ends_no_worse_than_the_first_alone(synth_set):
    """The pair step's nested start (engine._second_effect, ``Param.null``): a pair contains its first effect (the
    second at its null), so a pair fit given that start ends no worse than the first effect's own fit, up to the
    Ritz basis. Reference: that fit's chi^2 on the same training records. Slack 2 % relative: a fit keeps the
    Ritz basis of its first start (here the rotor with a 1 kg mass at mid-span, Problem.fit), which represents
    the rotor without it to about 1 % in chi^2 (measured: 3262 against 3224); the second effect at its null (1e-4
    kg) adds far less. Started only from the far point with one iteration, the pair ends far above it (> 2x),
    so the start is what the test checks."""
    from rotor_model.diagnosis.candidates import candidates, pair
    rig, _, mset = synth_set
    P = Problem(rig, mset)
    train = P.folds[0][0]
    dp = drift_params(rig)
    c = next(c for c in candidates(rig, "bearing_cross_coupling") if "bearing2" in c.label)
    single = P.fit(c.label, c.effect, c, list(c.params) + list(dp), train=train)
    c2 = next(c for c in candidates(rig, "added_mass") if c.location == {"node": 17})
    pc = pair(c, c2)
    far = {**single.values, "second.mass": 1.0}
    params = [_restart(p, far.get(p.name, p.start)) for p in pc.params] + \
        [_restart(p, single.values[p.name]) for p in dp]
    nested = {p.name: p.null for p in pc.params if p.name.startswith("second.") and p.null is not None}
    assert set(nested) == {"second.mass", "second.Id", "second.Ip"}
    bad = P.fit(pc.label, c.effect, pc, params, train=train, max_nfev=1)
    assert bad.total(train) > 2 * single.total(train)
    good = P.fit(pc.label, c.effect, pc, params, train=train, max_nfev=1, starts=[nested])
    assert good.total(train) <= single.total(train) * 1.02
