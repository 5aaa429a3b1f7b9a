"""The committed ROSS battery (tests/data/ross_battery, made by tools/ross_battery/generate.py with ROSS 3.1).

No ROSS here: these tests check that every committed set reads with the project's reader, that every set has
its truth file outside its folder, and that the clean sets agree with this project's model as far as the known
model-form differences allow (a check of the generator's axis, sign, phase and keyphasor conventions).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rotor_model.effects import EFFECT_IDS
from rotor_model.measurements import FrfRecord, TimeRecord, read_measurement_set

DATA = Path(__file__).parent / "data" / "ross_battery"
SETS = sorted((DATA / "sets").glob("ross_*"))
RECORDS = {"frf_d2x", "frf_d2z", "run_400", "run_700", "run_992"}
CHANNELS = {"D1x", "D1z", "D2x", "D2z"}


def truth_of(set_dir):
    return json.loads((DATA / "truth" / f"{set_dir.name}.json").read_text())


def test_battery_size_and_coverage():
    assert len(SETS) >= 40
    kinds = {truth_of(s)["ross_effect"] for s in SETS}
    assert kinds == {"clean", "crack_gasch", "crack_mayes", "misalignment_flex", "misalignment_rigid", "rubbing",
                     "added_disk", "point_mass", "cross_coupling", "pedestal", "drift"}
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file())
    assert total < 20e6, f"battery size: expected < 20 MB, got {total / 1e6:.1f} MB"


@pytest.mark.parametrize("set_dir", SETS, ids=[s.name for s in SETS])
def test_set_reads_and_has_its_truth_outside(set_dir):
    ms = read_measurement_set(set_dir)
    assert set(ms.ids) == RECORDS
    for r in ms.records:
        assert set(r.channels) == CHANNELS
        assert r.noise_std is None                       # the noise level must be estimated from the data
        assert isinstance(r, FrfRecord if r.id.startswith("frf") else TimeRecord)
    assert not any("truth" in p.name for p in set_dir.iterdir())
    t = truth_of(set_dir)
    assert t["set"] == set_dir.name
    assert t["cause"] in set(EFFECT_IDS) | {"rubbing"}
    if t["cause"] not in ("none", "parameter_drift"):
        assert t["location"], "an effect's truth names its location"
    assert set(t["true_speed_rpm"]) == {"400", "700", "992"}
    for nominal, true in t["true_speed_rpm"].items():
        assert abs(true / float(nominal) - 1) <= 1e-3      # drawn around the nominal speed


CLEAN = [s for s in SETS if truth_of(s)["ross_effect"] == "clean"]


@pytest.mark.parametrize("set_dir", CLEAN, ids=[s.name for s in CLEAN])
def test_clean_sets_match_this_model_within_the_model_form_difference(set_dir, model):
    """Reference: this project's steady unbalance response and FRF (an independent code, ROSS, made the data).

    With ROSS's shear coefficient matched and internal damping off, the two codes agree to 1e-11
    (tools/ross_rig_validation.txt); the data keep ROSS's own Cowper kappa (modes +5e-4 to +9e-3) and have no
    rotating internal damping. 1X: the fitted amplitude ratio lies within 0.3 % of 1 at 400-992 rpm, the 1X fit's
    noise is 1 % x sqrt(2 / 1000) = 0.05 % of the RMS; 2 % leaves margin and still catches a sign, phase or
    speed error (a 90 deg phase slip gives |ratio - 1| = 1.4). FRF: at rest the internal damping changes the
    30.5 Hz peak by 19 %; the measured RMS difference is 4-10 %, bounded here by 20 %.
    """
    from rotor_model.solvers.frequency import frf, unbalance_response
    ms = read_measurement_set(set_dir)
    true_rpm = truth_of(set_dir)["true_speed_rpm"]
    for r in ms.time_records:
        w = true_rpm[str(int(r.speed_rpm))] * math.pi / 30
        X_ref = unbalance_response(model, w).complex_amplitude
        t = r.time_s
        A = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
        for name, y in r.channels.items():
            c = np.linalg.lstsq(A, y, rcond=None)[0]
            ratio = (c[1] - 1j * c[2]) / X_ref[name]
            assert abs(ratio - 1) < 0.02, f"{set_dir.name} {r.id} {name}: 1X ratio {ratio:.4f}"
    for r in ms.frf_records:
        h = frf(model, 0.0, r.frequency_hz, (r.station, r.direction)).responses
        name = f"{r.station}{r.direction}"
        rel = np.sqrt(np.mean(np.abs(r.channels[name] - h[name]) ** 2) / np.mean(np.abs(h[name]) ** 2))
        assert rel < 0.2, f"{set_dir.name} {r.id} {name}: RMS difference {rel:.3f}"
