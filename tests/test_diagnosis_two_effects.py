"""Two effects at once, end to end (rotor_model.diagnosis.engine, step 8 of its procedure): a set hiding a
cross-coupled bearing and a misalignment must come out with both named, each at its place and size, and explained.

Reference: the set's truth, written by the project's own generator (``battery.make_set``: the rig refined 2x,
time integration of the runs, white noise 1 % of each record's RMS). This is the engine's own world (its effect
forms), so it checks the mechanics of the pair step - the misalignment alone already leaves the held-out records
near the noise (J 1.3), the cross coupling is admitted on its own, the pair is significant against each effect
alone and removes 85 % of what the misalignment leaves above the noise on the held-out records (50 % is
required; J 1.03) - not the tolerance to other forms
(the realistic family's two-effect sets do that, bench/bench_foreign.py).

Tolerances: location as a user scores it (rotor_model.diagnosis.scoring: the same bearing, a node within 1);
size within the scoring factor 1.5. The misalignment's size is compared as the records determine it, the pair's
resultant (1 - ratio) F and its moment ratio F d about the coupling: a pair across nodes 1-3 is the static
equivalent of the truth's across nodes 1-2 (ratio 2/3 for 0.8, with 0.6 of the force), and the two fit alike, so
the force alone depends on which partner was chosen. Measured at af93ec1 (the misalignment looked for at the
coupling and bearings): the pair at nodes 1-3, force 0.60 of the truth's, resultant 1.10 and moment 0.95 of the
truth's; the cross coupling within 6 % when the test was written (3951 and -4212 N/m for +-4000)."""
from __future__ import annotations

import math

import pytest

from rotor_model.diagnosis.battery import make_set
from rotor_model.diagnosis.candidates import views
from rotor_model.diagnosis.engine import diagnose
from rotor_model.diagnosis.extended import effect_parameters
from rotor_model.diagnosis.scoring import location_hit
from rotor_model.rig import default_rig
from rotor_model.updating.jobs import load_set

KXZ, KZX = 4.0e3, -4.0e3                      # bearing2 cross coupling [N/m] (40 % of its kxx, kzz ~ 1e4)
MIS = {"type": "misalignment", "node": 1, "node_b": 2, "ratio_b": 0.8, "force_x": 3.0, "phase_x_deg": 40.0,
       "force_z": 2.0, "phase_z_deg": 150.0}


@pytest.mark.slow
def test_two_hidden_effects_are_both_named(tmp_path):
    rig = default_rig()
    case = {"effect": "bearing_cross_coupling", "values": {"bearing2.kxz": KXZ, "bearing2.kzx": KZX},
            "effect_tables": [MIS]}
    s = make_set(rig, case, tmp_path / "set", seed=21, n_freq=200, truth_file=tmp_path / "truth.json")
    d = diagnose(rig, load_set(s)[2], effects=("added_mass", "bearing_cross_coupling", "misalignment"), workers=2)
    assert d.stats["two_effects"] and d.stats["two_effects"]["tried"], "no pair was tried"
    assert set(d.causes) == {"bearing_cross_coupling", "misalignment"}, d.stats["two_effects"]
    got = {v.effect: effect_parameters(v, rig) for v in views(d.extended)}
    cc, mis = got["bearing_cross_coupling"], got["misalignment"]
    assert location_hit(cc["location"], {"bearing": "bearing2"})
    assert location_hit(mis["location"], {"node": 1})
    assert 1 / 1.5 <= max(abs(cc["kxz_N_per_m"]), abs(cc["kzx_N_per_m"])) / KXZ <= 1.5, cc
    # the misalignment's size as the records determine it: the resultant of the pair and its moment about the
    # coupling (a pair across nodes 1-3 is the static equivalent of the truth's across nodes 1-2, ratio 2/3 for 0.8
    # with 0.6 of the force, so the force alone depends on which partner was chosen)
    y = rig.node_positions
    f_true = math.hypot(MIS["force_x"], MIS["force_z"])
    r = mis["ratio_b"]
    lever = y[mis["location"]["node_b"] - 1] - y[mis["location"]["node"] - 1]
    resultant, moment = (1 - r) * mis["force_N"], r * mis["force_N"] * lever
    assert 1 / 1.5 <= resultant / ((1 - MIS["ratio_b"]) * f_true) <= 1.5, mis
    assert 1 / 1.5 <= moment / (MIS["ratio_b"] * f_true * (y[MIS["node_b"] - 1] - y[MIS["node"] - 1])) <= 1.5, mis
    assert d.stats["explained"], d.stats["left"][:3]
