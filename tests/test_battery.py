"""Hidden-effect battery (rotor_model.diagnosis.battery): refined truth mesh, random truths, sets without answers."""
import json
import math

import numpy as np
import pytest

from rotor_model.assembly import build_model
from rotor_model.diagnosis.battery import RANGES, battery, draw_case, make_set, refine_rig, truth_rig, with_effect
from rotor_model.effects import EFFECT_IDS
from rotor_model.errors import AnalysisError
from rotor_model.measurements import read_measurement_set
from rotor_model.rig import load_rig
from rotor_model.solvers.frequency import modal, static

# tiny records: the tests check the plumbing, not the physics (see the module docstring for the real numbers)
TINY = dict(n_freq=12, f_max_hz=120.0, dt=1e-3, window=(0.1, 0.2), speeds_rpm=(992,), reduction=1500.0)


def test_refine_rig_coincides_with_the_33_element_rig(rig):
    """Reference: mesh convergence of Timoshenko elements (the 33-element model is converged to ~1e-5 for these
    modes), so the 66-element rig must agree to < 1e-3 in static sag and the first 4 natural frequencies; every
    component keeps its position (node n -> 2 (n - 1) + 1)."""
    rf = refine_rig(rig, 2)
    assert rf.n_nodes == 2 * (rig.n_nodes - 1) + 1
    for a, b in zip(rig.bearings + rig.disks, rf.bearings + rf.disks):
        assert b.node == 2 * (a.node - 1) + 1
        assert rf.node_positions[b.node - 1] == pytest.approx(rig.node_positions[a.node - 1], abs=1e-12)
    m, mf = build_model(rig), build_model(rf)
    s, sf = static(m).at_sensors, static(mf).at_sensors
    for k in ("D1z", "D2z"):
        assert abs(sf[k] / s[k] - 1) < 1e-3
    f, ff = modal(m).damped_frequency_hz[:4], modal(mf).damped_frequency_hz[:4]
    assert np.all(np.abs(ff / f - 1) < 1e-3)


def test_refine_rig_maps_effect_nodes_and_elements(rig):
    """Node effects keep their position; a crack in element e goes to the first sub-element 2 (e - 1) + 1."""
    r = with_effect(rig, {"type": "misalignment", "station": "B2", "force": 1.0})
    r = with_effect(r, {"type": "breathing_crack", "element": 10, "depth": 0.3}, key="cr")
    rf = refine_rig(r, 2)
    e = {x.key: x for x in rf.effects}
    assert e["hidden"].node == 2 * (28 - 1) + 1 and e["cr"].element == 19
    assert rf.node_positions[e["hidden"].node - 1] == pytest.approx(rig.node_positions[27])


def _check_case(case, base):
    """Every drawn number inside the documented ranges (RANGES and the module docstring)."""
    eid, v, t = case["effect"], case["values"], case["effect_table"]
    brg = {b.key: b for b in base.bearings}
    dsk = {d.key: d for d in base.disks}
    if eid == "none":
        assert v == {} and t is None
        return
    drift_keys = [k for k in v if k.rsplit(".", 1)[1] in ("kxx", "kzz", "dxx", "dzz", "unbalance",
                                                          "unbalance_phase_deg")]
    if eid == "parameter_drift":
        R = RANGES["parameter_drift"]
        moved = 0
        for k in drift_keys:
            head, f = k.rsplit(".", 1)
            if f == "unbalance":
                assert R["unbalance_factor"][0] <= v[k] / dsk[head].unbalance <= R["unbalance_factor"][1]
            elif f == "unbalance_phase_deg":
                d = (v[k] - dsk[head].unbalance_phase_deg + 180.0) % 360.0 - 180.0
                assert abs(d) <= 20.0 + 1e-9
            else:
                lg = math.log(v[k] / getattr(brg[head], f))
                assert R["log_factor"][0] <= lg <= R["log_factor"][1]
                moved += abs(math.expm1(lg)) > 0.15
        assert moved >= 2 and t is None
        return
    for k in drift_keys:      # small drift (or none)
        head, f = k.rsplit(".", 1)
        ref = dsk[head].unbalance if f == "unbalance" else getattr(brg[head], f)
        r = v[k] / ref
        if f == "unbalance":
            assert 0.97 <= r <= 1.03
        else:
            assert abs(math.log(r)) < 6 * RANGES["small_drift"]["log_sigma"]
    assert case["drift"] == bool(drift_keys)
    cur = base.with_params({k: v[k] for k in drift_keys})
    R = RANGES[eid]
    if eid == "bearing_cross_coupling":
        assert t is None
        (key,) = {k.split(".")[0] for k in v if k.endswith((".kxz", ".kzx"))}
        b = {x.key: x for x in cur.bearings}[key]
        rho = v[f"{key}.kxz"] / math.sqrt(b.kxx * b.kzz)
        assert v[f"{key}.kzx"] == v[f"{key}.kxz"] and R["rho_abs"][0] <= abs(rho) <= R["rho_abs"][1]
        return
    assert t["type"] == eid
    inside = lambda x, lo_hi: lo_hi[0] <= x <= lo_hi[1]
    for f in ("mass", "amplitude", "angle", "ratio", "depth", "force", "phase_deg", "angle_deg"):
        if f in t and f in R:
            assert inside(t[f], R[f]), (eid, f, t[f])
    if eid == "added_mass":
        assert inside(t["node"], R["node"])
    elif eid == "breathing_crack":
        assert inside(t["element"], R["element"])
    elif eid == "disk_skew":
        assert t["disk"] in dsk
    elif eid == "base_flexibility":
        m = t["mass"]
        for a in ("xx", "zz"):
            k, d = t["k" + a], t["d" + a]
            assert inside(math.sqrt(k / m) / (2 * math.pi), R["f_support_hz"])
            assert inside(d / (2 * math.sqrt(k * m)), R["zeta"])
    elif eid == "bearing_nonlinearity":
        b = brg[t["bearing"]]
        mb = build_model(base)
        ws = static(mb).displacement[mb.dof(b.node, "w")]
        assert inside(3 * t["k3"] * ws ** 2 / b.kzz, R["frac"])
    elif eid == "misalignment":
        assert t["node"] in {1} | {b.node for b in base.bearings}


def test_draw_case_is_deterministic_and_inside_the_documented_ranges(rig):
    """Reference: the ranges of RANGES / the module docstring; 50 draws per effect; same seed, same case."""
    for eid in EFFECT_IDS:
        assert draw_case(eid, np.random.default_rng(7), rig) == draw_case(eid, np.random.default_rng(7), rig)
        rng = np.random.default_rng(123)
        drifts = 0
        for _ in range(50):
            c = draw_case(eid, rng, rig)
            assert c["effect"] == eid
            _check_case(c, rig)
            truth_rig(rig, c, factor=1)          # every drawn case makes a valid rig
            drifts += c["drift"]
        if eid not in ("none", "parameter_drift"):
            assert 10 <= drifts <= 40           # probability 0.5 (binomial(50, 0.5): 10..40 at < 1e-5)
    with pytest.raises(AnalysisError, match="effect_id"):
        draw_case("cracks", np.random.default_rng(0), rig)


@pytest.mark.parametrize("eid", ["breathing_crack", "bearing_cross_coupling", "misalignment"])
def test_make_set_hides_the_truth(rig, tmp_path, eid):
    """The set folder holds records and the 33-element baseline only: no effect string, no truth; the set reads
    back; the truth file (outside) holds the case. A truth file inside the folder is refused."""
    case = draw_case(eid, np.random.default_rng(3), rig)
    sd, tf = tmp_path / "set", tmp_path / "answers" / "truth.json"
    make_set(rig, case, sd, seed=5, truth_file=tf, **TINY)
    for p in sd.rglob("*"):
        if p.is_file():
            text = p.read_text(encoding="utf-8").lower()
            assert eid not in text and "hidden" not in text and "truth" not in text, p.name
    ms = read_measurement_set(sd)
    assert set(ms.ids) == {"frf_d2x", "frf_d2z", "run_992"}
    assert {len(r.channel_names) for r in ms.records} == {4}
    base_back = load_rig(ms.rig)
    assert base_back.n_nodes == rig.n_nodes and base_back.effects == () and \
        all(b.kxz == 0 and b.kzx == 0 for b in base_back.bearings)
    t = json.loads(tf.read_text())
    assert t["case"] == json.loads(json.dumps(case)) and t["seed"] == 5
    if case["effect_table"]:
        assert t["truth_effects"]["hidden"]["type"] == eid
    with pytest.raises(AnalysisError, match="truth_file"):
        make_set(rig, case, sd, seed=5, truth_file=sd / "sub" / "t.json", **TINY)


def test_battery_is_deterministic(tmp_path):
    """Same seed, same truths and the same records; set names do not follow the effect order."""
    ids = ("none", "shaft_bow")
    a = battery(ids, 1, tmp_path / "a", seed=11, **TINY)
    b = battery(ids, 1, tmp_path / "b", seed=11, **TINY)
    assert len(a) == 2 and all(s.is_dir() and t.is_file() for s, t in a)
    for (sa, ta), (sb, tb) in zip(a, b):
        assert sa.name == sb.name
        ja, jb = json.loads(ta.read_text()), json.loads(tb.read_text())
        assert ja["case"] == jb["case"] and ja["seed"] == jb["seed"]
        ra, rb = read_measurement_set(sa), read_measurement_set(sb)
        for x, y in zip(ra.records, rb.records):
            for k in x.channel_names:
                assert np.array_equal(x.channels[k], y.channels[k])
