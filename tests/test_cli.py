"""Tests of the command-line tool ``onboard-rotor`` (rotor_model.cli), run in-process via ``main(argv)`` and once as
a subprocess through ``python -m rotor_model.cli``.

References and tolerances:
* physics.md 8.6 (placeholder rig = the default rig): undamped 0 rpm frequencies 13.24, 13.24, 30.67, 31.26 Hz;
  damped at 992 rpm (29.99, 0.65 %), (30.96, 0.56 %); static sag 0.80 mm (D1), 1.67 mm (D2); internal-damping
  threshold about 16 700 rpm. The values are printed to 4 significant digits, so the tolerance is 0.1 % for
  frequencies (half a unit in the last printed digit is 0.04 % at 13.24 Hz) and 1 % (sag, last digit of 0.80 mm)
  or 1 % (threshold, "about") for the rest.
* The CLI contract: one JSON document on stdout with --json, "wrote ..." lines on stderr then, CSV +
  PNG files written, bad input -> one-line message naming the field on stderr and exit code 2, no traceback.
Every run uses small grids (--n, --n-speeds) to keep the file fast.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rotor_model.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    doc = json.loads(cap.out)          # exactly one JSON document on stdout
    assert "wrote " not in cap.out
    return doc, cap.err


def written(err):
    return [Path(line[len("wrote "):]) for line in err.splitlines() if line.startswith("wrote ")]


def test_modal_undamped_matches_physics_8_6(capsys, tmp_path):
    doc, err = run_json(capsys, ["modal", "--speed", "0", "--undamped", "--out", str(tmp_path), "--no-figures"])
    f = doc["frequencies_hz"]
    for got, ref in zip(f[:4], [13.24, 13.24, 30.67, 31.26]):
        assert got == pytest.approx(ref, rel=1e-3)
    assert all(abs(z) < 1e-9 for z in doc["damping_ratios"][:4])
    assert (tmp_path / "modal.csv").is_file()
    assert written(err) == [tmp_path / "modal.csv"]


def test_modal_992rpm_json_and_files(capsys, tmp_path):
    doc, err = run_json(capsys, ["modal", "--n-modes", "2", "--out", str(tmp_path)])  # default: 992 rpm
    assert doc["speed_rpm"] == pytest.approx(992.0)
    assert len(doc["frequencies_hz"]) == 2
    for key in ("frequencies_hz", "natural_frequencies_hz", "damping_ratios", "whirl", "real_poles_1_s"):
        assert key in doc
    assert doc["frequencies_hz"][0] == pytest.approx(29.99, rel=1e-3)
    assert doc["frequencies_hz"][1] == pytest.approx(30.96, rel=1e-3)
    assert doc["damping_ratios"][0] == pytest.approx(0.0065, abs=5e-5)
    assert doc["damping_ratios"][1] == pytest.approx(0.0056, abs=5e-5)
    assert doc["whirl"][:2] == ["backward", "forward"]
    assert set(doc["whirl"]) <= {"forward", "backward", "planar"}
    files = written(err)
    assert {p.name for p in files} == {"modal.csv", "modal.png"}
    assert all(p.stat().st_size > 0 for p in files)
    assert (tmp_path / "modal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_messages_go_to_stdout_without_json(capsys, tmp_path):
    assert main(["static", "--out", str(tmp_path), "--no-figures"]) == 0
    cap = capsys.readouterr()
    assert f"wrote {tmp_path / 'static.csv'}" in cap.out


def test_static_sag(capsys, tmp_path):
    doc, _ = run_json(capsys, ["static", "--speed", "0", "--out", str(tmp_path), "--no-figures"])
    assert doc["stations"]["D1"]["z_m"] == pytest.approx(-0.80e-3, rel=1e-2)
    assert doc["stations"]["D2"]["z_m"] == pytest.approx(-1.67e-3, rel=1e-2)
    assert set(doc["sensors_m"]) == {"D1x", "D1z", "D2x", "D2z"}


def test_frf_small_grid(capsys, tmp_path):
    doc, _ = run_json(capsys, ["frf", "--station", "D2", "--direction", "z", "--speed", "0", "--fmax", "100",
                               "--n", "41", "--out", str(tmp_path)])
    assert doc["excitation"] == {"station": "D2", "direction": "z"}
    assert doc["n_frequencies"] == 41
    assert doc["peaks"]["D2z"]["amplitude_m_per_N"] > 0
    assert doc["channels"]["D2z"] == {"station": "D2", "direction": "z"}
    lines = (tmp_path / "frf.csv").read_text().splitlines()
    assert len(lines) == 42 and lines[0].startswith("frequency_hz,")
    assert (tmp_path / "frf.png").is_file()


def test_campbell_small_grid(capsys, tmp_path):
    doc, _ = run_json(capsys, ["campbell", "--max-speed", "2400", "--n-speeds", "5", "--n-modes", "4",
                               "--out", str(tmp_path), "--no-figures"])
    assert len(doc["speeds_rpm"]) == 5 and doc["speeds_rpm"][-1] == pytest.approx(2400)
    crit = doc["critical_speeds"]
    assert crit, "the 1X line crosses the ~30 Hz modes below 2400 rpm"
    assert all(set(c) >= {"speed_rpm", "frequency_hz", "whirl", "mode"} for c in crit)
    assert all(1500 < c["speed_rpm"] < 2400 for c in crit)


def test_unbalance_orbits(capsys, tmp_path, model):
    """The CLI reports the library's steady unbalance response at the rig's 992 rpm (reference:
    ``unbalance_response``, itself checked against a time integration in test_default_rig): equal to 1e-12
    (the JSON round trip keeps every digit of a float)."""
    from rotor_model.solvers.frequency import unbalance_response
    from rotor_model.units import rpm_to_rad_s

    doc, _ = run_json(capsys, ["unbalance", "--out", str(tmp_path), "--no-figures"])
    ref = unbalance_response(model, rpm_to_rad_s(992.0)).amplitude
    assert set(doc["amplitude_m"]) == {"D1x", "D1z", "D2x", "D2z"}
    for k, v in doc["amplitude_m"].items():
        assert v == pytest.approx(ref[k], rel=1e-12), k
    assert set(doc["orbits"]) == {"D1", "D2"}
    for o in doc["orbits"].values():
        assert o["semi_major_m"] >= o["semi_minor_m"] >= 0
    assert (tmp_path / "unbalance_orbits.csv").is_file()


def test_simulate_with_base_rotation(capsys, tmp_path):
    doc, _ = run_json(capsys, ["simulate", "--t-end", "0.05", "--dt", "0.001", "--base-rz-amp", "0.01",
                               "--base-freq", "5", "--reduction", "400", "--out", str(tmp_path), "--no-figures"])
    assert doc["n_samples"] == 51
    assert doc["base"]["amplitudes"] == {"base_rz": 0.01}
    assert set(doc["max_abs_m"]) == {"D1x", "D1z", "D2x", "D2z"}
    assert all(v < 1e-2 for v in doc["max_abs_m"].values())
    assert (tmp_path / "simulate.csv").read_text().startswith("time_s,D1x_m")


def test_ply_table(capsys, tmp_path):
    doc, _ = run_json(capsys, ["ply-table", "--out", str(tmp_path), "--no-figures"])
    # physics.md 8.4 regression: EI = 309.67 N m^2 (printed to 5 digits -> 1e-4)
    assert doc["section"]["EI_N_m2"] == pytest.approx(309.67, rel=1e-4)
    assert len(doc["plies"]) == 19


def test_stability_threshold(capsys, tmp_path):
    doc, _ = run_json(capsys, ["stability", "--max-speed", "20000", "--n-grid", "8", "--out", str(tmp_path),
                               "--no-figures"])
    assert doc["threshold_speed_rpm"] == pytest.approx(16700, rel=1e-2)


def _bad_rig(tmp_path):
    from rotor_model.rig import load_rig  # noqa: F401  (the default file is the template)
    text = (ROOT / "rotor_model" / "data" / "default_rig.toml").read_text(encoding="utf-8")
    bad = text.replace("inner_diameter = 0.0128", "inner_diameter = 0.0200", 1)
    assert bad != text
    p = tmp_path / "bad_rig.toml"
    p.write_text(bad, encoding="utf-8")
    return p


def test_bad_rig_exit_code_2(capsys, tmp_path):
    code = main(["modal", "--rig", str(_bad_rig(tmp_path)), "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    assert code == 2
    assert "shaft.inner_diameter" in cap.err and "0.02" in cap.err
    assert "Traceback" not in cap.err
    assert len(cap.err.strip().splitlines()) == 1
    assert cap.out == ""


def test_bad_station_exit_code_2(capsys, tmp_path):
    code = main(["frf", "--station", "D9", "--n", "3", "--out", str(tmp_path)])
    cap = capsys.readouterr()
    assert code == 2 and "station" in cap.err and "D9" in cap.err


def test_missing_rig_file_exit_code_2(capsys, tmp_path):
    assert main(["static", "--rig", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    assert "rig file" in capsys.readouterr().err


def test_subprocess_json_and_bad_rig(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "rotor_model.cli", "static", "--json", "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["analysis"] == "static" and "D2" in doc["stations"]
    assert f"wrote {tmp_path / 'static.png'}" in r.stderr
    r = subprocess.run([sys.executable, "-m", "rotor_model.cli", "static", "--rig", str(_bad_rig(tmp_path)),
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    assert "shaft.inner_diameter" in r.stderr and "Traceback" not in r.stderr


def test_main_job_small(tmp_path):
    """The main job end to end with tiny grids and no figures (the full run is the README command)."""
    from rotor_model import report
    from rotor_model.rig import default_rig
    res = report.run_main(default_rig(), tmp_path, campbell_max_rpm=2400, campbell_n=4, stability_max_rpm=20000,
                          stability_n_grid=8, stability_n_curve=3, frf_n=11, figures=False)
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("ply_table", "static", "modal_0rpm", "modal_992rpm", "campbell", "stability", "frf_D2x",
                "frf_D2z", "unbalance_992rpm"):
        assert key in s["analyses"]
    assert s["analyses"]["modal_0rpm_undamped"]["frequencies_hz"][0] == pytest.approx(13.24, rel=1e-3)
    md = (tmp_path / "report.md").read_text()
    assert "Assumptions of the rig" in md and default_rig().assumptions[0] in md
    assert all(p.is_file() for p in res.files)


def test_import_is_light():
    """Importing the package computes nothing and does not import matplotlib."""
    code = "import sys, rotor_model; print('matplotlib' in sys.modules)"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.stdout.strip() == "False", r.stderr


_BLOCK_EXTRAS = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('matplotlib', 'fmpy', 'pythonfmu'):
            raise ImportError(f'blocked for the test: {name}')
        return None
sys.meta_path.insert(0, _Block())
"""


def test_library_works_without_the_extras(tmp_path):
    """matplotlib, fmpy and pythonfmu are extras ([plots], [fmu]): with all three blocked the library imports and
    analyses run (EI and the static sag of physics.md 8.4/8.6 to their printed digits); a figure, or the main
    job's scenario step, ends with a one-line error naming the extra."""
    code = _BLOCK_EXTRAS + (
        "import rotor_model, rotor_model.solvers, rotor_model.solvers.frequency, rotor_model.cosim, "
        "rotor_model.report, rotor_model.updating.driver, rotor_model.diagnosis.engine, scenarios.run_all\n"
        "from rotor_model import default_rig, static, build_model\n"
        "print(round(default_rig().laminate_section().EI, 2), round(static(build_model(default_rig())).at_sensors['D2z'] * 1e3, 2))\n"
        "from rotor_model.cli import main\n"
        f"assert main(['static', '--out', {str(tmp_path)!r}, '--no-figures']) == 0\n"
        f"assert main(['static', '--out', {str(tmp_path)!r}]) == 2\n"
        f"assert main(['main', '--out', {str(tmp_path / 'm')!r}]) == 2\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0] == "309.67 -1.67"   # physics.md 8.4 (EI) and 8.6 (D2 sag), printed digits
    errors = [line for line in r.stderr.splitlines() if ": error: " in line]
    assert len(errors) == 2, r.stderr
    assert "matplotlib" in errors[0] and "onboard-rotor[plots]" in errors[0]
    assert "fmpy" in errors[1] and "onboard-rotor[fmu]" in errors[1]
    assert not (tmp_path / "m" / "summary.json").exists()   # the check runs before the analyses


def test_main_job_checks_the_fmu_first(capsys, tmp_path):
    """The scenario step needs a built FMU (python build_fmu.py); a missing one is reported before any
    analysis runs, naming the option and the path."""
    missing = tmp_path / "none.fmu"
    assert main(["main", "--out", str(tmp_path / "out"), "--fmu", str(missing)]) == 2
    err = capsys.readouterr().err
    assert "--fmu: expected a built FMU" in err and str(missing) in err and "build_fmu.py" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_ci_runs_the_readme_test_command():
    """The README's second line is, character for character, the command .ci/run runs (under set -euo pipefail,
    so any failure, or a tier that collects no test, fails CI); it runs ruff and both test tiers."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert readme[1] in ci and "set -euo pipefail" in ci
    assert "pip install -e '.[all,test]'" in readme[1] and "ruff check ." in readme[1]
    assert readme[1].endswith("python -m pytest -q && .venv/bin/python -m pytest -q -m slow")
    assert "pip install '.[all]'" in readme[0] and "build_fmu.py" in readme[0] and "onboard-rotor main" in readme[0]


@pytest.mark.slow
def test_main_job_runs_the_scenarios_through_the_package(capsys, tmp_path):
    """The main job's scenario step: the package ``scenarios`` (its API, no script of the checkout) runs every
    study case through a built FMU and report.md links the scenario report (shortened runs, no figures)."""
    sys.path.append(str(ROOT / "tests"))
    import test_fmu_common  # builds the FMU once per session (shared with the FMU tests)

    doc, err = run_json(capsys, ["main", "--out", str(tmp_path), "--fmu", str(test_fmu_common.fmu_path()),
                                 "--scenario-stop-time", "0.05", "--no-figures", "--n", "11", "--n-speeds", "4"])
    assert "[1/10] ply table (SHBT) ..." in err            # progress lines (logging) on stderr
    assert doc["scenarios"]["report"] == str(tmp_path / "scenarios" / "report.md")
    assert "(scenarios/report.md)" in (tmp_path / "report.md").read_text(encoding="utf-8")
    s = json.loads((tmp_path / "scenarios" / "summary.json").read_text())
    assert s["stop_time_s"] == 0.05 and set(s["cases"]) >= {"fig09_translations", "fig12_rot_x_impacts_z"}
