"""The committed realistic family (tests/data/realistic_family, made by tools/realistic_family/generate.py).

Checks: every set loads with the project's reader against the default rig's stations, carries no
``noise_std``, and has a truth file outside its folder naming causes the diagnosis knows; the generator's
integrator against a frequency-domain solve; one set's records regenerated from its seed equal the committed
files.
"""
from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from rotor_model.effects import EFFECT_IDS
from rotor_model.measurements import read_measurement_set
from rotor_model.rig import default_rig

ROOT = Path(__file__).resolve().parent / "data" / "realistic_family"
TOOL = Path(__file__).resolve().parents[1] / "tools" / "realistic_family"
SETS = sorted(p for p in (ROOT / "sets").iterdir() if p.is_dir()) if (ROOT / "sets").is_dir() else []


def _tool(name):
    if str(TOOL) not in sys.path:
        sys.path.insert(0, str(TOOL))
    return importlib.import_module(name)


def test_family_has_at_least_40_sets():
    assert len(SETS) >= 40


@pytest.mark.parametrize("folder", SETS, ids=[p.name for p in SETS])
def test_set_loads_and_has_truth(folder):
    rig = default_rig()
    mset = read_measurement_set(folder, stations=rig.stations())
    assert len(mset.frf_records) >= 2 and len(mset.time_records) >= 3
    assert all(r.noise_std is None for r in mset.records)
    truth_file = ROOT / "truth" / f"{folder.name}.json"
    assert truth_file.is_file() and not (folder / "truth.json").exists()
    truth = json.loads(truth_file.read_text())
    assert truth["set"] == folder.name
    assert set(truth["expected_causes"]) <= set(EFFECT_IDS)
    assert truth["records"] == [r.id for r in mset.records]
    for c in truth["causes"]:
        assert c["location"] and c["size"]
    for run in truth["runs"]:       # the true speed is off the set point by the drawn offset and drift
        assert abs(run["true_mean_rpm"] - run["set_point_rpm"]) <= 0.4 + 0.3 + 1e-9


def test_integrator_matches_frequency_domain_steady_state():
    """Reference: the steady 1X unbalance response of the project's full-order direct solve
    (solvers.frequency.unbalance_response) on the same linear rig. Generalised-alpha at h = 0.2 ms has a relative
    period error ~ (w h)^2/12 = 3.6e-5 at 992 rpm plus its numerical damping (rho_inf 0.9); the tolerance 2e-4 of
    the 1X amplitude is 5x that and 50x below the family's 1 % noise."""
    from rotor_model.assembly import build_model
    from rotor_model.solvers.frequency import unbalance_response
    tmod, integ, cases = _tool("truth_model"), _tool("integrate"), _tool("cases")
    rig = default_rig()
    bear = {b.key: {f: float(getattr(b, f)) for f in cases.BEARING_FIELDS} for b in rig.bearings}
    case = {"effects": [], "bearings": bear, "artefacts": {},
            "unbalance": {d.key: (d.unbalance, d.unbalance_phase_deg) for d in rig.disks}}
    tm = tmod.TruthModel(rig, case)
    tm.static()
    sp = integ.SpeedProfile(992.0, 0.0, 5.0, 0.0)
    t, Y = integ.integrate(tm, sp, 0.6, h=2e-4, out_every=2, t_out=0.3)
    ref = unbalance_response(build_model(rig, with_split=False), sp.om)
    X = np.column_stack([np.ones_like(t), np.cos(sp.om * t), np.sin(sp.om * t)])
    for name, y in Y.items():
        c = np.linalg.lstsq(X, y, rcond=None)[0]
        A, R = c[1] - 1j * c[2], ref.complex_amplitude[name]
        assert abs(A - R) <= 2e-4 * abs(R), name


def test_regenerate_one_set_equals_committed(tmp_path):
    """Regeneration check: the FRFs and the shortest run of the cheapest committed set, regenerated from the
    seed, equal the committed CSVs. Tolerance: 1e-5 of each column's largest value (the files hold 5-6
    significant digits; BLAS differences between machines change the last ones at most)."""
    gen = _tool("generate")
    names = gen.set_names(gen.DEFAULT_SEED)
    index = next(i for i, n in names.items() if gen.PLAN[i] == ())           # a clean set: linear, cheapest
    name = names[index]
    truth = json.loads((ROOT / "truth" / f"{name}.json").read_text())
    shortest = min(truth["runs"], key=lambda r: r["run_in_s"] + r["length_s"])["record"]
    frfs = [r for r in truth["records"] if r.startswith("hammer_")]
    gen.make_set(index, tmp_path, records=set(frfs + [shortest]))
    for rid in frfs + [shortest]:
        new = np.genfromtxt(tmp_path / "sets" / name / f"{rid}.csv", delimiter=",", names=True)
        old = np.genfromtxt(ROOT / "sets" / name / f"{rid}.csv", delimiter=",", names=True)
        assert new.dtype.names == old.dtype.names and new.shape == old.shape, rid
        for col in old.dtype.names:
            scale = float(np.max(np.abs(old[col])))
            assert np.max(np.abs(new[col] - old[col])) <= 1e-5 * scale + 1e-300, (rid, col)
    assert json.loads((tmp_path / "sets" / name / "measurement.json").read_text()) == \
        json.loads((ROOT / "sets" / name / "measurement.json").read_text())


def test_crack_step_equals_dense_solve():
    """Reference: numpy.linalg.solve of the open-crack step matrix S - c T^T Kp T (dense). The Woodbury update
    is exact algebra, so the tolerance is round-off: 1e-8 of the solution (cond(S) ~ 1e6 here)."""
    import scipy.linalg as sla
    tmod, integ, cases = _tool("truth_model"), _tool("integrate"), _tool("cases")
    rig = default_rig()
    index = next(i for i, p in enumerate(cases.PLAN) if p == ("crack",))
    tm = tmod.TruthModel(rig, cases.draw_case(index, 1, rig)["case"])
    tm.static()
    h, rho = 2e-4, 0.9
    _, af, _, be = integ.alpha_parameters(rho)
    _, _, _, S = integ.step_matrices(tm, 100.0, h, rho)
    lu = sla.lu_factor(S)
    step = integ.CrackStep(tm, lambda r: sla.lu_solve(lu, r), (1 - af) * be * h * h)
    rng = np.random.default_rng(3)
    cd = tm.crack["dofs"]
    checked = 0
    for phi in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
        T = tm._crack_plane(phi)
        xpm = 1e-4 * rng.standard_normal(tm.n)
        if not tm.crack_open(xpm, phi):
            continue
        r = 1e-3 * rng.standard_normal(tm.n)
        a = step(r, xpm, phi)
        Sd = S.copy()
        Sd[np.ix_(cd, cd)] -= step.c * T.T @ tm.crack["Kp"] @ T
        rr = r.copy()
        rr[cd] += T.T @ tm.crack["Kp"] @ T @ xpm[cd]
        ref = np.linalg.solve(Sd, rr)
        if tm.crack_open(xpm + step.c * ref, phi):       # the step keeps the open state: compare
            assert np.max(np.abs(a - ref)) <= 1e-8 * np.max(np.abs(ref))
            checked += 1
    assert checked >= 3
