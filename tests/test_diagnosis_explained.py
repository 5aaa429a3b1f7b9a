"""``explained`` and ``none`` of the diagnosis (docs/diagnosis.md, steps 10 and 12): a clean set is ``none`` and
explained; a set whose discrepancy no examined model can produce is reported as not explained, with what is left.

Reference: the records' own construction. A clean set made by ``onboard-rotor synth`` (the baseline rig itself,
33-element time integration at 1 ms, 1 % noise) has nothing to explain: every model must fail to improve the
held-out records beyond the noise, so the baseline wins and no held-out cell exceeds its threshold (the
threshold is the 99.9 % point of the noise statistic, so a clean cell passes it with probability 0.999).
A stiffness asymmetry of 8 % (rotor stiffness depending on the rotation angle) makes a 2X response of the runs
(gravity-excited, physics.md 9) which neither the drift subset nor a cross-coupled bearing can make (both are
time-invariant, their runs have only the unbalance's 1X): with only those examined, the set is not explained,
and what is left are run harmonics at 2X (the first-order 2X of an asymmetric shaft under gravity). With the
asymmetry examined too, the same records are explained (measured: held-out J 1580 without it, 0.75 with it).
"""
from __future__ import annotations

import subprocess
import sys

from rotor_model.diagnosis.battery import with_effect
from rotor_model.diagnosis.engine import diagnose
from rotor_model.rig import default_rig, save_rig
from rotor_model.updating.jobs import load_set

RECORDS = "frf_d2x,frf_d2z,run_400,run_700,run_992"


def _synth(tmp_path, rig=None, seed=11):
    s = tmp_path / "set"
    args = [sys.executable, "-m", "rotor_model.cli", "synth", str(s), "--records", RECORDS, "--n-freq", "200",
            "--seed", str(seed)]
    if rig is not None:
        args += ["--rig", str(rig)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return load_set(s)[2]


def test_a_clean_set_is_none_and_explained(tmp_path):
    mset = _synth(tmp_path)
    d = diagnose(default_rig(), mset, effects=("bearing_cross_coupling", "added_mass"), n_joint=2)
    assert d.cause == "none"
    assert d.stats["explained"] is True and d.stats["left"] == []
    # the extended model is the baseline: its held-out J is the baseline's, at the noise level
    assert d.stats["J_held_out_extended"] == d.J_held(d.baseline) < 2.0


def test_an_effect_no_examined_model_makes_is_not_explained(tmp_path):
    truth = with_effect(default_rig(), {"type": "stiffness_asymmetry", "ratio": 0.08, "phase_deg": 30.0})
    path = tmp_path / "truth_rig.toml"
    save_rig(truth, path)
    mset = _synth(tmp_path, rig=path)
    d = diagnose(default_rig(), mset, effects=("bearing_cross_coupling",), n_joint=1)
    assert d.stats["explained"] is False
    left = d.stats["left"]
    assert left and all(c["J"] > c["threshold"] for c in left)
    assert any(c["cell"] == "2X" and c["record"].startswith("run") for c in left), left
    assert d.stats["J_held_out_extended"] > 2.0
    # with the asymmetry among the effects examined, the same records are explained (so the flag says what the
    # examined models can and cannot make, not that the set is hard)
    d = diagnose(default_rig(), mset, effects=("bearing_cross_coupling", "stiffness_asymmetry"), n_joint=2)
    assert d.cause == "stiffness_asymmetry" and d.stats["explained"] is True and d.stats["left"] == []
