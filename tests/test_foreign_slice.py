"""CI's slice of the two test worlds this project did not fit with: the ROSS battery (an independent FE code's
FRFs and time integration, tools/ross_battery) and the realistic family (our code with deliberately different
effect forms, noise, speed errors and artefacts, tools/realistic_family).

Reference: each set's truth (tests/data/<battery>/truth/<set>.json, written by its generator and read only after
the diagnosis). A set is diagnosed as a user would do it (``onboard-rotor diagnose`` in a subprocess,
``--workers 2``) and scored on what a user needs (rotor_model.diagnosis.scoring): the cause, the location
(node or element within 1, the right bearing or disk), the size (within a factor 1.5), and ``explained``.

The slice holds what the diagnosis gets right today, so that CI catches a regression: a clean ROSS set (none,
explained), a ROSS rub (outside the effect list: not explained), the realistic family's collar (added mass
with rotary inertia: cause, location and size) and a clean realistic set with probe runout and a drifting speed
(none, explained: it was named misalignment before the run nuisances, docs/diagnosis_data.md) and its stiffest cubic
bearing (cause, location, size, explained), and a two-effect set (both named, explained).
bench/bench_foreign.py scores whole batteries (results and what fails
in docs/diagnosis.md and bench/results/)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rotor_model.diagnosis.scoring import score

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

SLICE = [
    ("ross_battery", "ross_016", {"cause_hit": True, "explained": True}),                 # clean
    ("ross_battery", "ross_000", {"explained": False}),                                   # rubbing
    ("realistic_family", "rf_008", {"cause_hit": True, "location_hit": True, "size_hit": True}),   # collar
    ("realistic_family", "rf_010", {"cause_hit": True, "explained": True}),   # clean, probe runout, speed drift
    # a very stiff vertical cubic at B1 (k3z 2.3e17 N/m^3, one channel missing): named parameter drift before the
    # cubic's start grid and the 1e18 bound (with the bound but no grid: still drift)
    ("realistic_family", "rf_006", {"cause_hit": True, "location_hit": True, "size_hit": True, "explained": True}),
    # two effects: a 2X couple across the coupling and a pedestal at B2; the pedestal was found only on top of the
    # misalignment's screening fit (on top of its joint fit, whose drift subset takes part of it, it was not)
    ("realistic_family", "rf_005", {"cause_hit": True, "both_named": True, "explained": True}),
]


@pytest.mark.slow
@pytest.mark.parametrize("battery, name, expect", SLICE)
def test_foreign_set_is_diagnosed_as_its_truth_says(tmp_path, battery, name, expect):
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "rotor_model.cli", "diagnose", str(DATA / battery / "sets" / name),
                        "--out", str(out), "--workers", "2", "--no-figures"], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=1500)
    assert p.returncode == 0, p.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    s = score(report, DATA / battery / "truth" / f"{name}.json")
    got = {k: s[k] for k in expect}
    assert got == expect, (s, report.get("left"))
