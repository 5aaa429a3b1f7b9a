"""Scoring of diagnoses against truths (rotor_model.diagnosis.scoring), on hand-made report/truth pairs: every
rule once hit and once missed. Reference for the intervals: Wilson's score interval (Wilson 1927), values from
its closed form at the ends (k = 0: upper z^2 / (n + z^2); k = n: lower n / (n + z^2)) and
k = 8, n = 10: [0.4902, 0.9433], evaluated by hand from the score-interval formula."""
from __future__ import annotations

import json

import pytest

from rotor_model.diagnosis.scoring import (confusion_table, load_truth, location_hit, parse_row_text, rate_text,
                                           row_text, score, size_hit, summarise, summary_text, wilson)
from rotor_model.errors import AnalysisError


def report(cause, params=None, causes=None, explained=True):
    r = {"format": "rotor-diagnosis/1", "cause": cause, "explained": explained,
         "findings": [{"effect": cause, "parameters": params or {}}],
         "extended_model": {"effect": cause, "parameters": params or {}}, "gain": {"extended": 1.2}}
    if causes is not None:
        r["causes"] = causes
    return r


ROSS_CRACK = {"cause": "breathing_crack", "location": {"element": 15, "nodes": [15, 16]},
              "size": {"depth_ratio": 0.45}}
FAMILY_MASS = {"causes": [{"effect_id": "added_mass", "location": {"node": 15, "element": 14},
                           "size": {"mass_kg": 0.2}}]}
FAMILY_PEDESTAL = {"causes": [{"effect_id": "base_flexibility",
                               "location": {"bearing": "bearing2", "station": "B2", "node": 28},
                               "size": {"mass_x_kg": 3.0, "mass_z_kg": 3.4}}]}
TWO = {"causes": [{"effect_id": "added_mass", "location": {"node": 15}, "size": {"mass_kg": 0.2}},
                  {"effect_id": "breathing_crack", "location": {"element": 10},
                   "size": {"bending_stiffness_loss_open": 0.75, "length_over_element": 0.5}}]}
CLEAN = {"cause": "none", "location": {}, "size": {}}


def test_wilson_interval_closed_form_values():
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    # the ends in closed form: k = 0 -> upper z^2 / (n + z^2); k = n -> lower n / (n + z^2)
    z2 = 1.959963984540054 ** 2
    assert wilson(0, 10)[1] == pytest.approx(z2 / (10 + z2), rel=1e-12)
    assert wilson(10, 10) == pytest.approx((10 / (10 + z2), 1.0), rel=1e-12)
    assert wilson(0, 0) == (0.0, 1.0)
    with pytest.raises(AnalysisError, match="0 <= k <= n"):
        wilson(3, 2)


def test_cause_hit_and_miss_and_clean_sets():
    assert score(report("breathing_crack", {"location": {"element": 15}}), ROSS_CRACK)["cause_hit"]
    assert not score(report("base_flexibility", {"location": {"bearing": "bearing1"}}), ROSS_CRACK)["cause_hit"]
    assert score(report("none"), CLEAN)["cause_hit"]
    s = score(report("stiffness_asymmetry"), CLEAN)
    assert not s["cause_hit"] and s["truth"] == "none"
    # a wrong cause is not scored for location or size
    assert s["location_hit"] is None and s["size_hit"] is None


def test_location_node_element_bearing_disk_rules():
    # element within +-1
    assert location_hit({"element": 16}, {"element": 15})
    assert not location_hit({"element": 17}, {"element": 15})
    # node within +-1
    assert location_hit({"node": 14}, {"node": 15, "element": 14})
    assert not location_hit({"node": 17}, {"node": 15})
    # node against element: within +-1 of the element's nodes e, e + 1
    assert location_hit({"node": 17}, {"element": 15}) and not location_hit({"node": 18}, {"element": 15})
    assert location_hit({"element": 13}, {"node": 15}) and not location_hit({"element": 12}, {"node": 15})
    # the right bearing: by name or station, a node of the other one is wrong
    assert location_hit({"bearing": "bearing2"}, FAMILY_PEDESTAL["causes"][0]["location"])
    assert not location_hit({"bearing": "bearing1"}, FAMILY_PEDESTAL["causes"][0]["location"])
    assert location_hit({"node": 28, "station": "B2"}, {"bearing": "bearing2", "node": 28})
    assert not location_hit({"node": 3, "station": "B1"}, {"bearing": "bearing2", "node": 28})
    # the right disk: disk 1 taken for disk 2 is wrong
    assert location_hit({"disk": "disk2"}, {"station": "D2", "node": 20})
    assert not location_hit({"disk": "disk1"}, {"station": "D2", "node": 20})
    assert location_hit({}, {}) is None


def test_size_within_a_factor_1_5():
    assert size_hit("added_mass", {"mass_kg": 0.29}, {"mass_kg": 0.2})
    assert not size_hit("added_mass", {"mass_kg": 0.31}, {"mass_kg": 0.2})
    assert size_hit("added_mass", {"mass_kg": 0.14}, {"mass_kg": 0.2})
    assert not size_hit("added_mass", {"mass_kg": 0.13}, {"mass_kg": 0.2})
    # per-axis truths: the mean pedestal mass, the larger cubic stiffness, the larger cross-coupling
    assert size_hit("base_flexibility", {"mass_kg": 4.0}, {"mass_x_kg": 3.0, "mass_z_kg": 3.4})
    assert not size_hit("base_flexibility", {"mass_kg": 5.0}, {"mass_x_kg": 3.0, "mass_z_kg": 3.4})
    assert size_hit("bearing_nonlinearity", {"k3_N_per_m3": 2e16}, {"k3x_N_m3": 2e15, "k3z_N_m3": 2.9e16})
    assert size_hit("bearing_cross_coupling", {"kxz_N_per_m": 100.0, "kzx_N_per_m": -4000.0},
                    {"kxz_N_m": 1900.0, "kzx_N_m": 4500.0})
    assert size_hit("misalignment", {"force_N": 6.0}, {"force_x_N": 5.6, "force_z_N": 2.1})
    # a part-element crack: compliance-equivalent whole-element depth; 0.75 over half the element -> 0.6
    assert size_hit("breathing_crack", {"depth": 0.6}, {"bending_stiffness_loss_open": 0.75,
                                                      "length_over_element": 0.5})
    assert not size_hit("breathing_crack", {"depth": 0.35}, {"bending_stiffness_loss_open": 0.75,
                                                           "length_over_element": 0.5})
    # a size of another meaning is not scored
    assert size_hit("breathing_crack", {"depth": 0.4}, {"depth_ratio": 0.45}) is None


def test_score_of_whole_reports_location_and_size():
    s = score(report("added_mass", {"location": {"node": 16}, "mass_kg": 0.25}), FAMILY_MASS)
    assert s["cause_hit"] and s["location_hit"] and s["size_hit"]
    s = score(report("added_mass", {"location": {"node": 22}, "mass_kg": 0.5}), FAMILY_MASS)
    assert s["cause_hit"] and s["location_hit"] is False and s["size_hit"] is False
    s = score(report("breathing_crack", {"location": {"element": 14}, "depth": 0.5}), ROSS_CRACK)
    assert s["location_hit"] and s["size_hit"] is None


def test_two_effects_both_named_or_not():
    s = score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2},
                     causes=["added_mass", "breathing_crack"]), TWO)
    assert s["cause_hit"] and s["both_named"]
    s = score(report("breathing_crack", {"location": {"element": 10}, "depth": 0.6}), TWO)
    assert s["cause_hit"] and s["both_named"] is False and s["location_hit"]


def test_a_second_effect_the_truth_does_not_hold_is_counted():
    """summarise counts the sets named with two effects and those whose second one is not in the truth (a pair
    named on a one-effect set, or the wrong partner on a two-effect set); the first cause is scored as before."""
    rows = [score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2},
                         causes=["added_mass", "breathing_crack"]), TWO),
            score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2},
                         causes=["added_mass", "base_flexibility"]), TWO),
            score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2},
                         causes=["added_mass", "misalignment"]), FAMILY_MASS),
            score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2}), FAMILY_MASS)]
    assert [r["cause_hit"] for r in rows] == [True] * 4
    sm = summarise(rows)
    assert (sm["named_two"], sm["false_second"]) == (3, 2)
    assert "named with two effects: 3 sets, 2 of them" in "\n".join(summary_text(
        [dict(r, seconds=1.0) for r in rows], "test"))


RUB = {"cause": "rubbing", "location": {"node": 16}, "size": {"clearance": 1.8e-3}}


def test_outside_the_list_counts_when_not_explained():
    """A truth with no candidate (ROSS's rub) is handled right when the report says `explained: false`, whatever
    it names; `cause` still counts it as a miss, `cause_in_list` leaves it out (the issue's two targets)."""
    rows = [score(report("none", explained=False), RUB), score(report("misalignment", explained=True), RUB),
            score(report("none"), CLEAN), score(report("misalignment"), CLEAN)]
    assert [r["outside_list"] for r in rows] == [True, True, False, False]
    assert [r["outside_handled"] for r in rows] == [True, False, None, None]
    sm = summarise(rows)
    assert (sm["cause"]["hits"], sm["cause"]["n"]) == (1, 4)
    assert (sm["cause_in_list"]["hits"], sm["cause_in_list"]["n"]) == (1, 2)
    assert (sm["outside_list_unexplained"]["hits"], sm["outside_list_unexplained"]["n"]) == (1, 2)


def test_summary_rates_intervals_and_confusion(tmp_path):
    rows = [score(report("none"), CLEAN), score(report("misalignment"), CLEAN),
            score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2}), FAMILY_MASS),
            score(report("added_mass", {"location": {"node": 30}, "mass_kg": 0.2}), FAMILY_MASS)]
    sm = summarise(rows)
    assert sm["cause"]["hits"] == 3 and sm["cause"]["n"] == 4
    assert sm["location"]["hits"] == 1 and sm["location"]["n"] == 2
    assert sm["size"]["hits"] == 2 and sm["false_cause_on_clean"] == 1
    assert sm["cause"]["ci95"] == pytest.approx(list(wilson(3, 4)))
    assert sm["confusion"] == {"none": {"none": 1, "misalignment": 1}, "added_mass": {"added_mass": 2}}
    assert "misalignment" in confusion_table(sm["confusion"])
    assert "3/4 = 75 %" in rate_text("cause", sm["cause"])
    # files: truths read from disk, in each of the three formats
    (tmp_path / "t.json").write_text(json.dumps({"case": {"effect": "added_mass",
                                                          "effect_table": {"node": 12, "mass_kg": 0.1}}}))
    assert load_truth(tmp_path / "t.json")[0]["location"] == {"node": 12}
    assert load_truth(CLEAN) == [] and load_truth(FAMILY_MASS)[0]["effect"] == "added_mass"
    with pytest.raises(AnalysisError, match="cause"):
        load_truth({"foo": 1})


def test_row_text_reads_back_to_the_same_summary():
    """A table an earlier run left as text is scored as its reports were: every row of :func:`row_text` reads
    back by :func:`parse_row_text` to the fields :func:`summarise` counts (exact: the only number rounded in
    the text is the held-out J, to 3 digits, and the seconds; the test's values are given to that precision),
    and a line of another form is refused, not skipped."""
    rows = [score(report("none", explained=False), RUB), score(report("none"), CLEAN),
            score(report("misalignment"), CLEAN),
            score(report("added_mass", {"location": {"node": 15}, "mass_kg": 0.2}), FAMILY_MASS),
            score(report("added_mass", {"location": {"node": 30}, "mass_kg": 0.5}), FAMILY_MASS)]
    for k, r in enumerate(rows):
        r.update(set=f"x_{k:03d}", seconds=100.0 + k, J_held_out=[0.912, 2.06, 51.9, None, 1e3][k])
    back = [parse_row_text(row_text(r)) for r in rows]
    keys = ("truth", "cause", "cause_hit", "location_hit", "size_hit", "both_named", "explained", "outside_list",
            "outside_handled", "J_held_out", "seconds")
    assert [{k: b[k] for k in keys} for b in back] == [{k: r[k] for k in keys} for r in rows]
    assert summarise(back) == summarise(rows)
    with pytest.raises(AnalysisError, match="bench row"):
        parse_row_text("x_000: diagnose failed (exit 1) after 12 s: boom")


def test_own_battery_cross_coupling_truth_has_bearing_and_size():
    """The own battery writes a cross coupling as the bearing's values (``bearing2.kxz``), not as an effect table;
    its location (the bearing) and size (the larger |k|) are scored like the other batteries' (the rules of the
    module docstring: the same bearing; within a factor 1.5)."""
    own = {"case": {"effect": "bearing_cross_coupling", "effect_table": None, "drift": True,
                    "values": {"bearing1.kxx": 8.7e5, "bearing2.kxz": -2530.0, "bearing2.kzx": -2530.0}}}
    assert load_truth(own)[0]["location"] == {"bearing": "bearing2"}
    right = score(report("bearing_cross_coupling", {"location": {"bearing": "bearing2"}, "kxz_N_per_m": -2400.0,
                                                    "kzx_N_per_m": -2600.0}), own)
    other = score(report("bearing_cross_coupling", {"location": {"bearing": "bearing1"}, "kxz_N_per_m": -6000.0,
                                                    "kzx_N_per_m": 0.0}), own)
    assert (right["location_hit"], right["size_hit"]) == (True, True)
    assert (other["location_hit"], other["size_hit"]) == (False, False)
