"""Two effects fitted at once (rotor_model.diagnosis.candidates.pair and views, extended.extended_rig).

References:

* Superposition of linear structural changes (closed form): an added mass at one node changes only M (and G by its
  polar inertia), a bearing's cross coupling only K_b; the pair's structure must carry both changes, each exactly
  as the effect alone carries it: M_pair - M_0 = (M_a - M_0) + (M_b - M_0), same for G and K_b. The matrices are
  sums of the same element blocks, so the identity holds to rounding (1e-12 of the largest entry).
* Each effect's report fields (its module's ``report``) must read the same from the pair's view as from a fit of
  that effect alone with the same numbers: the view is a renaming, so the comparison is exact.
"""
from __future__ import annotations

import types

import numpy as np
import pytest

from rotor_model.assembly import build_model
from rotor_model.diagnosis.candidates import KEY, PAIR_KEY, candidates, pair, views
from rotor_model.diagnosis.engine import Fit, Problem
from rotor_model.diagnosis.extended import effect_parameters, extended_rig
from rotor_model.rig import default_rig, rig_to_dict


@pytest.fixture(scope="module")
def rig():
    return default_rig()


def _cand(rig, effect, **loc):
    for c in candidates(rig, effect):
        if all(c.location.get(k) == v for k, v in loc.items()):
            return c
    raise LookupError(f"{effect} {loc}")


def _structure(rig, cand):
    # Problem.structure needs only the baseline rig and its dict
    return Problem.structure(types.SimpleNamespace(rig0=rig, _dict0=rig_to_dict(rig)), cand)


def test_pair_renames_the_second_effect_and_adds_counts(rig):
    a = _cand(rig, "added_mass", node=12)
    m = _cand(rig, "misalignment", node=3, node_b=4)
    p = pair(a, m)
    assert p.effect == "added_mass" and p.partner is m
    assert set(p.tables) == {KEY, PAIR_KEY}
    assert p.tables[PAIR_KEY]["type"] == "misalignment"
    assert [q.name for q in p.params] == [q.name for q in a.params] + [f"{PAIR_KEY}.ratio_b"]
    assert p.n_linear == a.n_linear + m.n_linear == 4
    assert p.linear_effects and p.n_params == a.n_params + m.n_params
    assert p.label == "added_mass (node 12) + misalignment (node 3, node_b 4)"
    # one effect twice, or a pair of a pair, cannot be fitted this way
    assert pair(a, _cand(rig, "added_mass", node=20)) is None
    assert pair(p, m) is None


def test_pair_structure_superposes_each_effect(rig):
    a = _cand(rig, "added_mass", node=12)
    x = _cand(rig, "bearing_cross_coupling", bearing="bearing1")
    vals_a = {f"{KEY}.mass": 0.3, f"{KEY}.Id": 2e-4, f"{KEY}.Ip": 4e-4}
    vals_x = {"bearing1.kxz": 3.0e5, "bearing1.kzx": -2.0e5}
    m0 = build_model(rig)
    ma = build_model(_structure(rig, a).with_params(vals_a))
    mx = build_model(_structure(rig, x).with_params(vals_x))
    mp = build_model(_structure(rig, pair(a, x)).with_params({**vals_a, **vals_x}))
    for name in ("M", "G", "Kb", "Ks", "Db"):
        A0, Aa, Ax, Ap = (getattr(m, name) for m in (m0, ma, mx, mp))
        scale = max(np.abs(A0).max(), 1e-300)
        assert np.abs((Ap - A0) - ((Aa - A0) + (Ax - A0))).max() <= 1e-12 * scale, name
    assert np.abs(ma.M - m0.M).max() > 0.1 and np.abs(mx.Kb - m0.Kb).max() > 1e5      # both changes are there


def _fit(cand, values, coefficients):
    return Fit(cand.label, cand.effect, cand, values, coefficients, {"r": 1.0}, cand.n_params)


def test_views_read_each_effect_as_alone(rig):
    a = _cand(rig, "added_mass", node=12)
    m = _cand(rig, "misalignment", node=3, node_b=4)
    drift = {"bearing1.kxx": 2.1e5}
    unb = {"disk1": 0.3 + 0.1j, "disk2": -0.2j}
    va = {f"{KEY}.mass": 0.3, f"{KEY}.Id": 2e-4, f"{KEY}.Ip": 4e-4}
    cm = {f"{KEY}.x": 0.5 - 0.2j, f"{KEY}.z": 0.1 + 0.7j}
    pf = _fit(pair(a, m), {**va, f"{PAIR_KEY}.ratio_b": 0.25, **drift},
              {**unb, **{f"{PAIR_KEY}.{k.split('.', 1)[1]}": v for k, v in cm.items()}})
    f1, f2 = views(pf)
    alone_a = _fit(a, {**va, **drift}, unb)
    alone_m = _fit(m, {f"{KEY}.ratio_b": 0.25, **drift}, {**unb, **cm})
    assert f1.values == alone_a.values and f1.coefficients == alone_a.coefficients
    assert f2.values == alone_m.values and f2.coefficients == alone_m.coefficients
    assert effect_parameters(f1, rig) == effect_parameters(alone_a, rig)
    assert effect_parameters(f2, rig) == effect_parameters(alone_m, rig)
    assert f2.effect == "misalignment" and f2.candidate is m
    assert views(alone_a) == (alone_a,)


def test_extended_rig_of_a_pair_holds_both_effects(rig):
    a = _cand(rig, "added_mass", node=12)
    x = _cand(rig, "bearing_cross_coupling", bearing="bearing2")
    m = _cand(rig, "misalignment", node=3, node_b=4)
    va = {f"{KEY}.mass": 0.3, f"{KEY}.Id": 2e-4, f"{KEY}.Ip": 4e-4}
    ext = extended_rig(_fit(pair(a, x), {**va, "bearing2.kxz": 3.0e5, "bearing2.kzx": -1e5},
                            {"disk1": 0.3 + 0.1j, "disk2": 0.1j}), rig)
    tabs = {e.key: e for e in ext.effects}
    assert set(tabs) == {KEY} and tabs[KEY].mass == pytest.approx(0.3)
    assert ext.get("bearing2.kxz") == pytest.approx(3.0e5) and ext.get("bearing2.kzx") == pytest.approx(-1e5)
    ext2 = extended_rig(_fit(pair(a, m), {**va, f"{PAIR_KEY}.ratio_b": 0.25},
                             {"disk1": 0.3, f"{PAIR_KEY}.x": 0.5 - 0.2j, f"{PAIR_KEY}.z": 0.1 + 0.7j}), rig)
    tabs = {e.key: e for e in ext2.effects}
    assert set(tabs) == {KEY, PAIR_KEY}
    alone = extended_rig(_fit(m, {f"{KEY}.ratio_b": 0.25}, {"disk1": 0.3, f"{KEY}.x": 0.5 - 0.2j,
                                                            f"{KEY}.z": 0.1 + 0.7j}), rig)
    want = {e.key: e for e in alone.effects}[KEY]
    got = tabs[PAIR_KEY]
    for f in ("force_x", "force_z", "phase_x_deg", "phase_z_deg", "ratio_b", "node", "node_b"):
        assert getattr(got, f) == pytest.approx(getattr(want, f)), f
    build_model(ext2)                       # the extended rig of a pair is a rig the library builds


def test_linear_loads_beside_a_cubic_bearing_are_refused_not_dropped(rig):
    """With a local nonlinearity (a cubic bearing) the runs are a harmonic balance of the fixed loads: loads fitted
    as linear coefficients (a misalignment's) have no columns there. Such a pair is refused by ``pair`` (in either
    order), and the forward model asked for those columns beside a cubic bearing raises instead of returning a
    prediction without the misalignment (before: its loads were silently dropped, and every such pair of the
    batteries ended 4e3 to 1.1e6 above the misalignment alone in chi^2). Reference: the definition."""
    from rotor_model.diagnosis.forward import Forward, RunSpec
    from rotor_model.errors import AnalysisError
    from rotor_model.rig import rig_from_dict
    from rotor_model.units import rpm_to_rad_s
    cubic = _cand(rig, "bearing_nonlinearity", bearing="bearing1")
    m = _cand(rig, "misalignment", node=3, node_b=4)
    assert cubic.nonlinear_unbalance and m.linear_effects
    assert pair(m, cubic) is None and pair(cubic, m) is None
    # the structure of both effects at once (what the refused pair would have fitted)
    both = rig_to_dict(rig)
    both["effects"] = {KEY: dict(cubic.tables[KEY], k3=1e14), PAIR_KEY: dict(m.tables[KEY])}
    r2 = rig_from_dict(both)
    out = tuple(i for _, i in build_model(r2, with_split=False).sensors)
    fw = Forward([], [RunSpec("run", rpm_to_rad_s(992.0), out)])
    with pytest.raises(AnalysisError, match="local nonlinearity"):
        fw.evaluate(r2, linear_unbalance=False, linear_effects=True)
    assert fw.evaluate(r2, linear_unbalance=False).runs["run"].fixed.shape == (len(out), 3)


@pytest.mark.slow
def test_a_rig_with_a_cubic_bearing_is_diagnosed_without_the_linear_load_effects(tmp_path):
    """A baseline rig that itself carries a cubic bearing (e.g. an extended rig of an earlier diagnosis) is
    diagnosed with the effects whose loads are linear coefficients (bow, skew, misalignment) left out and named
    in the report's method, instead of failing in the forward model (which refuses those loads beside a local
    nonlinearity, test above). Reference: the definition; the set is the project's own (synth, 1 % noise)."""
    import subprocess
    import sys
    from rotor_model.diagnosis.engine import diagnose
    from rotor_model.rig import rig_from_dict, save_rig
    from rotor_model.updating.jobs import load_set
    base = rig_to_dict(default_rig())
    base["effects"] = {"cubic": {"type": "bearing_nonlinearity", "bearing": "bearing1", "k3": 1e14}}
    rig_file = save_rig(rig_from_dict(base), tmp_path / "rig.toml")
    s = tmp_path / "set"
    r = subprocess.run([sys.executable, "-m", "rotor_model.cli", "synth", str(s), "--rig", str(rig_file),
                        "--records", "frf_d2x,frf_d2z,run_400,run_700,run_992", "--n-freq", "120", "--seed", "3"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    rig, _, mset = load_set(s)
    assert any(e.type == "bearing_nonlinearity" for e in rig.effects)
    d = diagnose(rig, mset, effects=("misalignment", "added_mass"), n_joint=1, workers=1)
    assert set(d.stats["skipped_effects"]) == {"misalignment"}
    assert "misalignment" not in d.screening and "added_mass" in d.screening
    assert d.cause in ("none", "parameter_drift", "added_mass")


def test_the_first_effect_elsewhere_is_its_best_screened_place_at_another_listed_site(rig):
    """engine._elsewhere: the pair screening also tries the first effect at its best screened place beyond the
    chosen place's fine pass (+-2 nodes, the couplings of a misalignment) or at another bearing or disk; a
    cubic's form at the same bearing is the same place; never for an effect searched along the shaft (an added
    mass, a crack: there the fine pass refines the screening's two best places). Reference: the definition, on
    the rig's candidates."""
    from rotor_model.diagnosis.engine import _along_shaft, _elsewhere
    allm = candidates(rig, "added_mass")
    masses = {c.location["node"]: c for c in allm}
    assert _along_shaft(allm) and _along_shaft(candidates(rig, "breathing_crack"))
    assert _elsewhere(masses[12], [masses[n] for n in (12, 14, 10, 9, 20)], allm) is None
    mis = candidates(rig, "misalignment")
    assert not _along_shaft(mis)
    by_node = sorted(mis, key=lambda c: c.location["node"])
    far = [c for c in by_node if abs(c.location["node"] - by_node[0].location["node"]) > 2]
    near = [c for c in by_node if c is not by_node[0] and c not in far]
    assert far
    assert _elsewhere(by_node[0], [by_node[0], *near, far[0]], mis) is far[0]
    assert _elsewhere(by_node[0], [by_node[0], *near], mis) is None
    cubic = candidates(rig, "bearing_nonlinearity")
    b1 = [c for c in cubic if c.location["bearing"] == "bearing1"]
    b2 = [c for c in cubic if c.location["bearing"] == "bearing2"]
    assert _elsewhere(b1[0], b1 + b2, cubic) is b2[0]
    assert _elsewhere(b1[0], b1, cubic) is None


def test_noise_spread_is_the_standard_deviation_of_a_held_out_J_sum_at_the_noise():
    """engine.noise_spread against a Monte Carlo of the noise itself: J of a record of N numbers, each a unit
    normal residual, summed over an FRF (3200 numbers) and a run (24). Closed form: chi-square variance 2N, so
    Var(J) = 2 / N. 20000 draws give the standard deviation to about 0.5 % (1 / sqrt(2 x 20000)); 3 % is six of
    those."""
    from rotor_model.diagnosis.engine import noise_spread
    rng = np.random.default_rng(7)
    sizes = (3200, 24)
    sums = sum((rng.standard_normal((20000, n)) ** 2).mean(axis=1) for n in sizes)
    assert np.std(sums) == pytest.approx(noise_spread(sizes), rel=0.03)
    assert noise_spread(sizes) == pytest.approx(np.sqrt(2 / 3200 + 2 / 24), rel=1e-12)


def test_a_pair_is_not_named_beside_a_single_effect_already_at_the_noise():
    """engine.pair_named: the share of the excess counts only when the excess is more than PAIR_NOISE_SIGMAS
    noise spreads (ross_012's numbers: single score 2.029 on 2 held-out records, the pair 1.975, spread 0.29:
    refused; the same gain on a single effect far above the noise: named). Reference: the rule's definition."""
    from rotor_model.diagnosis.engine import PAIR_NOISE_SIGMAS, pair_named
    spread = 0.29
    assert pair_named(2.029, 1.975, 2, True, True, spread) == (False, False)
    assert pair_named(2.029, 1.975, 2, True, True, 0.0) == (True, True)        # the rule before: named
    assert pair_named(9.8, 2.1, 2, True, True, spread) == (True, True)          # rf_005-like: named
    assert pair_named(9.8, 2.1, 2, True, False, spread) == (True, False)        # not significant against one
    edge = 2 + PAIR_NOISE_SIGMAS * spread
    assert pair_named(edge - 1e-9, 2.0, 2, True, True, spread)[0] is False
    assert pair_named(edge + 1e-9, 2.0, 2, True, True, spread)[0] is True
