"""``onboard-rotor synth`` and ``onboard-rotor update`` end to end, through :func:`rotor_model.cli.main`.

References: the truth values the set was made with (``--set``), the rig loader (:func:`rotor_model.rig.load_rig`)
for the written rig, JSON (RFC 8259) for the report, and the error rules of the CLI (one line naming the item,
exit code 2).
"""
import json
import shutil

import pytest

from rotor_model.cli import EXIT_BAD_INPUT, main
from rotor_model.rig import load_rig

TRUTH = {"bearing1.kzz": 2.4e5, "disk1.unbalance": 3.0e-3}


@pytest.fixture(scope="module")
def synth_set(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli") / "set"
    argv = ["synth", str(d), "--set", f"bearing1.kzz={TRUTH['bearing1.kzz']}",
            "--set", f"disk1.unbalance={TRUTH['disk1.unbalance']}", "--seed", "2", "--n-freq", "200"]
    assert main(argv) == 0
    return d


def test_synth_writes_a_readable_set_with_its_truth(synth_set, capsys):
    """The set holds measurement.json, one CSV per record, the baseline rig and truth.json; truth.json repeats
    the --set values exactly (they are written as floats by json: exact round trip) and the set reads back
    with the format's reader."""
    from rotor_model.measurements import read_measurement_set
    files = {p.name for p in synth_set.iterdir()}
    assert {"measurement.json", "frf_d2x.csv", "frf_d2z.csv", "run_992.csv", "baseline_rig.toml",
            "truth.json"} <= files
    truth = json.loads((synth_set / "truth.json").read_text())
    assert truth["values"] == TRUTH
    ms = read_measurement_set(synth_set)
    assert ms.ids == ("frf_d2x", "frf_d2z", "run_992")
    assert ms.rig.name == "baseline_rig.toml"


def test_update_cli_writes_rig_reports_and_figures(synth_set, tmp_path, capsys):
    """synth -> update on a 2-parameter subset with a short DE (maxiter 5, popsize 5) plus the polish: every
    output is written, the JSON parses, the updated rig loads, and - reference: the truth of the set - both
    parameters come back within 3 % (the 1 % noise on ~2,000-8,000 samples gives relative stds of ~1e-3..1e-2;
    3 % leaves room for the short DE) with J at the noise level (0.9..1.1: the spread of a mean of >= 1,600
    squared unit normals is < 4 %)."""
    out = tmp_path / "upd"
    rc = main(["update", str(synth_set), "--out", str(out), "--params", "bearing1.kzz,disk1.unbalance",
               "--maxiter", "5", "--popsize", "5", "--seed", "1", "--json"])
    assert rc == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)                            # --json: stdout is one JSON document
    assert "generation 1/5" in cap.err                  # progress on stderr
    for name in ("updated_rig.toml", "update_report.json", "update_report.md", "frf_d2x_frf.png",
                 "frf_d2z_frf.png", "run_992_orbits.png", "run_992_time.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rep = json.loads((out / "update_report.json").read_text())
    assert rep == doc
    assert rep["set"] == str(synth_set.resolve())
    assert rep["command"].startswith("onboard-rotor update")
    assert set(rep["residuals_per_record"]["final"]) == {"frf_d2x", "frf_d2z", "run_992"}
    assert "noise" in rep["objective"]["definition"]
    assert 0.9 < rep["objective"]["final"] < 1.1 < 10 < rep["objective"]["initial"]
    rig = load_rig(out / "updated_rig.toml")
    for n, v in TRUTH.items():
        assert rig.get(n) == pytest.approx(rep["parameters"][n]["updated"], rel=1e-12)
        assert rig.get(n) == pytest.approx(v, rel=0.03), n
        assert rep["parameters"][n]["identifiable"]
    md = (out / "update_report.md").read_text()
    assert "| `bearing1.kzz` |" in md and "| `run_992` |" in md


def test_update_works_without_truth_and_with_the_default_rig(synth_set, tmp_path, capsys):
    """A set from another simulator has no truth.json and may name no rig (``"rig": null`` = the default rig):
    update must not need either (reference: the format document). No polish, 2 generations: only the
    mechanics are checked, so no tolerance on the values."""
    d = tmp_path / "foreign"
    shutil.copytree(synth_set, d)
    (d / "truth.json").unlink()
    (d / "baseline_rig.toml").unlink()
    doc = json.loads((d / "measurement.json").read_text())
    doc["rig"] = None
    (d / "measurement.json").write_text(json.dumps(doc))
    rc = main(["update", str(d), "--out", str(tmp_path / "o"), "--params", "disk1.unbalance", "--maxiter", "2",
               "--popsize", "4", "--no-polish", "--no-figures"])
    assert rc == 0
    rep = json.loads((tmp_path / "o" / "update_report.json").read_text())
    assert rep["baseline_rig"].startswith("default rig")
    assert list(rep["parameters"]) == ["disk1.unbalance"]


@pytest.mark.parametrize("argv, named", [
    (["--set", "bearing9.kzz=1e5"], "bearing9.kzz"),                 # unknown NAME
    (["--set", "bearing1.kzz=-5"], "bearing1.kzz"),                   # out of the rig's range (> 0)
    (["--set", "disk1.unbalance_phase_deg=400"], "disk1.unbalance_phase_deg"),   # out of [-360, 360] deg
    (["--set", "bearing1.kzz=stiff"], "bearing1.kzz"),                # not a number
    (["--set", "bearing1.kzz"], "bearing1.kzz"),                      # no '='
    (["--records", "frf_d2x,frf_d9x"], "frf_d9x"),                    # no station D9
    (["--records", "run_fast"], "run_fast"),                          # no speed in the id
])
def test_synth_bad_input_exits_2_naming_the_item(argv, named, tmp_path, capsys):
    """Bad --set NAME/VALUE and bad record ids: exit code 2, one line on stderr naming the item, nothing
    written (reference: the CLI's error rule)."""
    out = tmp_path / "never"
    rc = main(["synth", str(out), *argv])
    assert rc == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("onboard-rotor synth: error:") and named in err[-1]
    assert not out.exists()


def test_update_missing_rig_is_a_named_error(synth_set, tmp_path, capsys):
    """A set whose measurement.json names a rig file that does not exist: exit code 2 and a message naming
    that file and the key 'rig' (reference: the format's reader rules)."""
    d = tmp_path / "norig"
    shutil.copytree(synth_set, d)
    doc = json.loads((d / "measurement.json").read_text())
    doc["rig"] = "rigs/missing_rig.toml"
    (d / "measurement.json").write_text(json.dumps(doc))
    rc = main(["update", str(d), "--out", str(tmp_path / "o"), "--params", "disk1.unbalance", "--maxiter", "1"])
    assert rc == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "missing_rig.toml" in err and "'rig'" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, named", [
    (["--params", "bearing1.kzz,bearing7.kxx"], "bearing7.kxx"),
    (["--params", "bearing1.kzz", "--bounds", "bearing1.kzz=5e5:1e4"], "bearing1.kzz"),
    (["--params", "bearing1.kzz", "--bounds", "bearing1.kzz=low:1e4"], "bearing1.kzz"),
    (["--params", "shaft.density"], "shaft.density"),                 # no Table 3 bounds: give --bounds
])
def test_update_bad_parameters_exit_2_naming_them(synth_set, tmp_path, capsys, argv, named):
    """Unknown parameter names, inverted or non-numeric bounds and parameters without default bounds: exit 2,
    the message names the parameter."""
    rc = main(["update", str(synth_set), "--out", str(tmp_path / "o"), "--maxiter", "1", *argv])
    assert rc == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("onboard-rotor update: error:") and named in err
