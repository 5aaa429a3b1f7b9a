"""Discrepancy diagnosis: the fast forward model against independent solvers, the data reduction, the
report, the command on sets from `onboard-rotor synth` and from another simulator, and the hidden-effect battery.

References:
* forward model (harmonic-space linear algebra: LTP solve, condensed harmonic balance) vs
  solvers.harmonic.periodic_response (time-sampled residual, alternating frequency-time, Newton on the whole
  reduced model) and vs solvers.frequency (full-order direct solves);
* harmonic fit vs least-squares theory (exact recovery without noise; the std formula);
* the battery: truths drawn at random on a 66-element mesh, time integration at 0.25 ms, 1 % noise, answer
  kept outside the set (rotor_model.diagnosis.battery).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rotor_model.assembly import build_model
from rotor_model.diagnosis.battery import battery, confusion_text, evaluate_battery
from rotor_model.diagnosis.data import harmonic_fit
from rotor_model.diagnosis.forward import Forward, FrfSpec, RunSpec
from rotor_model.effects import EFFECT_IDS
from rotor_model.rig import default_rig, load_rig, rig_from_dict, rig_to_dict
from rotor_model.solvers.frequency import frf, unbalance_response
from rotor_model.solvers.harmonic import periodic_response
from rotor_model.units import rpm_to_rad_s

sys.path.insert(0, str(Path(__file__).parent))
from op_views import NoLocalTangent  # noqa: E402

W992 = rpm_to_rad_s(992)


def with_effect(rig, table):
    d = rig_to_dict(rig)
    d["effects"] = {"e": table} if table else {}
    return rig_from_dict(d)


@pytest.fixture(scope="module")
def rig():
    return default_rig()


EFFECT_TABLES = {
    "stiffness_asymmetry": {"type": "stiffness_asymmetry", "ratio": 0.05, "phase_deg": 30.0},
    "breathing_crack": {"type": "breathing_crack", "element": 10, "depth": 0.5, "phase_deg": 40.0},
    "bearing_nonlinearity": {"type": "bearing_nonlinearity", "bearing": "bearing2", "k3": 1e9},
    "shaft_bow": {"type": "shaft_bow", "amplitude": 5e-5, "phase_deg": 70.0},
    "disk_skew": {"type": "disk_skew", "disk": "disk2", "angle": 0.02, "phase_deg": 10.0},
    "misalignment": {"type": "misalignment", "node": 3, "force": 3.0, "angle_deg": 30.0, "phase_deg": 50.0},
}


@pytest.mark.parametrize("effect", sorted(EFFECT_TABLES))
def test_forward_harmonics_match_time_sampled_harmonic_balance(rig, effect):
    """1X..3X of the forward model equal periodic_response's (a different algorithm: the equations sampled in time
    over one revolution, projected on 5 harmonics, Newton) to 1e-5 of the 1X amplitude. Measured: 1e-9..1e-11
    for the LTI, forcing and cubic cases; the parametric ones differ by the harmonic truncation (forward keeps 4,
    the reference 5 harmonics): up to 3e-4 of their own 3X, i.e. < 1e-6 of 1X."""
    r = with_effect(rig, EFFECT_TABLES[effect])
    m = build_model(r, with_split=False)
    outs = tuple(i for _, i in m.sensors)
    Y = Forward([], [RunSpec("run", W992, outs)]).evaluate(r, linear_unbalance=False).runs["run"].fixed
    h = periodic_response(build_model(r), W992, harmonics=5, reduction=1500.0)
    Yh = np.array([h.at_sensors[n][1:4] for n, _ in m.sensors])
    scale = np.max(np.abs(Yh[:, 0]))
    assert np.max(np.abs(Y - Yh)) <= 1e-5 * scale
    if effect in ("stiffness_asymmetry", "breathing_crack", "bearing_nonlinearity", "misalignment"):
        assert np.max(np.abs(Yh[:, 1])) > 1e-4 * scale        # the comparison covers a real 2X


@pytest.mark.parametrize("orders", [(), (2,), (1, 2, 3)])
def test_harmonic_solver_equals_the_dense_two_sided_solve(orders):
    """HarmonicSolver (real form on n >= 0, split into the groups of harmonics the D_k connect) against the dense
    complex system on all 2 Ns + 1 harmonics (independent: assembled block by block, np.linalg.solve), for a
    random real periodic operator: block-diagonal (no D_k), even orders only (the asymmetry: two groups) and all
    orders (the crack: one group); real loads and arbitrary complex ones (the condensed harmonic balance's unit
    loads). The same linear system: equal to round-off, 1e-11 of the solution for a condition number ~1e3."""
    from rotor_model.diagnosis.forward import HarmonicSolver
    rng = np.random.default_rng(7)
    r, Ns, W = 6, 4, 1.3
    nh = 2 * Ns + 1

    def sym():
        A = rng.normal(size=(r, r))
        return A + A.T
    K, M, C = sym() + 12 * np.eye(r), np.eye(r), 0.1 * sym()
    D = {0: 0.3 * sym(), **{k: 0.3 * (rng.normal(size=(r, r)) + 1j * rng.normal(size=(r, r))) for k in orders}}
    Z = [K - (n * W) ** 2 * M + 1j * n * W * C for n in range(Ns + 1)]
    full = {**D, **{-k: np.conj(v) for k, v in D.items()}}
    L = np.zeros((nh * r, nh * r), complex)
    for i, n in enumerate(range(-Ns, Ns + 1)):
        L[i * r:(i + 1) * r, i * r:(i + 1) * r] += Z[n] if n >= 0 else np.conj(Z[-n])
        for j, m in enumerate(range(-Ns, Ns + 1)):
            if n - m in full:
                L[i * r:(i + 1) * r, j * r:(j + 1) * r] += full[n - m]
    solver = HarmonicSolver(Z, D)
    assert len(solver.parts) == {(): Ns + 1, (2,): 2, (1, 2, 3): 1}[orders]
    F = rng.normal(size=(nh, r, 3)) + 1j * rng.normal(size=(nh, r, 3))
    real = (F + np.conj(F[::-1])) / 2                           # F_{-n} = conj(F_n)
    for G in (real.reshape(nh * r, 3), F.reshape(nh * r, 3), F.reshape(nh * r, 3)[:, 0]):
        X = np.linalg.solve(L, G)
        assert np.max(np.abs(solver(G) - X)) <= 1e-11 * np.max(np.abs(X))


def test_harmonic_solver_factorizes_only_the_parts_a_load_reaches():
    """HarmonicSolver factorizes a part the first time a load reaches it: for a block-diagonal operator loaded at
    0X and 1X only (gravity and unbalance on a time-invariant rig) two of its Ns + 1 parts are factorized, the
    response equals the dense complex solve on all harmonics (independent: np.linalg.solve, 1e-11 as above) and
    the harmonics no load reaches are exactly zero, as the dense solve gives them to round-off."""
    from rotor_model.diagnosis.forward import HarmonicSolver
    rng = np.random.default_rng(3)
    r, Ns, W = 5, 4, 0.9
    nh = 2 * Ns + 1
    A = rng.normal(size=(r, r))
    K, C = A @ A.T + 10 * np.eye(r), 0.05 * np.eye(r)
    Z = [K - (n * W) ** 2 * np.eye(r) + 1j * n * W * C for n in range(Ns + 1)]
    solver = HarmonicSolver(Z, {})
    F = np.zeros((nh, r), complex)
    F[Ns] = rng.normal(size=r)                                   # 0X, real
    F[Ns + 1] = rng.normal(size=r) + 1j * rng.normal(size=r)     # 1X and its conjugate at -1X
    F[Ns - 1] = np.conj(F[Ns + 1])
    X = solver(F.ravel()).reshape(nh, r)
    assert sum(p[2] is not None for p in solver.parts) == 2
    dense = np.array([np.linalg.solve(Z[abs(n)] if n >= 0 else np.conj(Z[-n]), F[Ns + n])
                      for n in range(-Ns, Ns + 1)])
    assert np.max(np.abs(X - dense)) <= 1e-11 * np.max(np.abs(dense))
    assert not np.any(X[Ns + 2:]) and not np.any(X[:Ns - 1])


def test_forward_cubic_balance_analytical_jacobian_equals_finite_differences(rig):
    """The condensed harmonic balance of a cubic bearing (forward._local_balance) with the analytical Jacobian
    (AFT of the local tangent, local_stiffness) against the same balance with the central-difference Jacobian
    (the operator seen without local_stiffness): the same equations and Newton tolerance (1e-10 of the state), so
    the 1X..3X agree to 1e-8 of the 1X, at the stiffest axis-wise cubic the diagnosis meets (k3z 1e17 N/m^3 at B1,
    the realistic family's range), where the 2X is a real part of the response (> 1e-3 of the 1X)."""
    r = with_effect(rig, {"type": "bearing_nonlinearity", "bearing": "bearing1", "k3x": 1e16, "k3z": 1e17})
    m = build_model(r, with_split=False)
    outs = tuple(i for _, i in m.sensors)
    fw = Forward([], [RunSpec("run", W992, outs)])
    Y = fw.evaluate(r, linear_unbalance=False, model=m).runs["run"].fixed
    m2 = build_model(r, with_split=False)
    m2.extra["effects"] = [NoLocalTangent(op) for op in m2.extra["effects"]]
    Y2 = fw.evaluate(r, linear_unbalance=False, model=m2).runs["run"].fixed
    scale = np.max(np.abs(Y[:, 0]))
    assert np.max(np.abs(Y - Y2)) <= 1e-8 * scale
    assert np.max(np.abs(Y[:, 1])) > 1e-3 * scale


def test_forward_lti_runs_and_frfs_match_full_order_direct_solves(rig):
    """No effect: the 1X equals unbalance_response (full-order complex solve) and the FRFs at rest equal frf()
    (full-order direct solve per line) to 1e-6 of their peaks (Ritz basis with static corrections: measured 3e-8);
    with the linear unbalance columns, the rig's own unbalance coefficients give back the same 1X (1e-12)."""
    from rotor_model.diagnosis.forward import UNBALANCE_UNIT
    m = build_model(rig, with_split=False)
    outs = tuple(i for _, i in m.sensors)
    f = np.linspace(0.5, 250.0, 300)
    fw = Forward([FrfSpec("h", m.station_dof("D2", "z"), outs, f)], [RunSpec("run", W992, outs)])
    p = fw.evaluate(rig, linear_unbalance=False)
    ref = frf(m, 0.0, f, ("D2", "z")).responses
    H = np.array([ref[n] for n, _ in m.sensors])
    assert np.max(np.abs(p.frf["h"] - H)) <= 1e-6 * np.max(np.abs(H))
    u = unbalance_response(m, W992).complex_amplitude
    X = np.array([u[n] for n, _ in m.sensors])
    assert np.max(np.abs(p.runs["run"].fixed[:, 0] - X)) <= 1e-6 * np.max(np.abs(X))
    lin = fw.evaluate(rig).runs["run"]
    c = []
    for d in rig.disks:
        z = d.unbalance * np.exp(1j * math.radians(d.unbalance_phase_deg)) / UNBALANCE_UNIT
        c += [z.real, z.imag]
    Y = lin.fixed + np.tensordot(np.array(c), lin.columns, 1)
    assert np.max(np.abs(Y - p.runs["run"].fixed)) <= 1e-12 * np.max(np.abs(X))


@pytest.mark.parametrize("effect", ["stiffness_asymmetry", "breathing_crack", "bearing_nonlinearity"])
def test_forward_frfs_at_rest_include_the_frozen_effects(rig, effect):
    """FRFs at rest (vertical impact at D2) of a rig with a stiffness effect: forward (reduced, modal) = frf()
    (full order, direct, with the effect frozen) to 1e-6 of the peak, and the effect changes the FRF by more than
    1e-3 of the peak (an open crack softens vertical bending only, hence the vertical impact)."""
    f = np.linspace(0.5, 250.0, 300)
    m0 = build_model(rig)
    H0 = np.array([frf(m0, 0.0, f, ("D2", "z")).responses[n] for n, _ in m0.sensors])
    change = 0.0
    # a breathing crack is closed at one rest angle and open at the other (whichever side is in tension)
    for phase in ((0.0, 180.0) if effect == "breathing_crack" else (EFFECT_TABLES[effect].get("phase_deg"),)):
        table = dict(EFFECT_TABLES[effect])
        if phase is not None:
            table["phase_deg"] = phase
        r = with_effect(rig, table)
        m = build_model(r, with_split=False)
        outs = tuple(i for _, i in m.sensors)
        p = Forward([FrfSpec("h", m.station_dof("D2", "z"), outs, f)], []).evaluate(r)
        ref = frf(m, 0.0, f, ("D2", "z")).responses
        H = np.array([ref[n] for n, _ in m.sensors])
        peak = np.max(np.abs(H))
        assert np.max(np.abs(p.frf["h"] - H)) <= 1e-6 * peak
        change = max(change, np.max(np.abs(H - H0)) / peak)
    assert change > 1e-3


def test_harmonic_fit_recovers_harmonics_and_states_their_uncertainty():
    """Least-squares theory: without noise the joint fit recovers mean + 1X..3X exactly (1e-12) over a window that
    is not an integer number of revolutions; with white noise of std s, the spread of the fitted real parts over
    400 draws matches the formula's std (s sqrt(2/N) for a long window) within 15 % (400 draws: 7 % std of a
    std estimate, 2 sigma)."""
    w = 2 * np.pi * 16.53
    t = np.arange(0, 1.03, 1e-3)
    X = np.array([1.0 - 0.5j, 0.2 + 0.1j, -0.03j])
    y = 0.7 + sum(np.real(X[n] * np.exp(1j * (n + 1) * w * t)) for n in range(3))
    amp, std, res = harmonic_fit(t, y[None], w, 5)
    assert np.max(np.abs(amp[0, :3] - X)) < 1e-12 and np.max(np.abs(amp[0, 3:])) < 1e-12
    assert std[0] == pytest.approx(math.sqrt(2 / t.size), rel=0.02)
    rng = np.random.default_rng(1)
    draws = np.array([harmonic_fit(t, (y + 0.1 * rng.standard_normal(t.size))[None], w, 5)[0][0, 0].real
                      for _ in range(400)])
    assert np.std(draws) == pytest.approx(0.1 * std[0], rel=0.15)


# ---- the command -------------------------------------------------------------------------------------------------
def _run_cli(*args):
    return subprocess.run([sys.executable, "-m", "rotor_model.cli", *args], capture_output=True, text=True,
                          timeout=900)


def test_diagnose_command_on_a_synth_set_names_parameter_drift(tmp_path):
    """A set made by `onboard-rotor synth` with bearing values off (the time records from 33-element time
    integration at 1 ms): the report says parameter_drift, its format and content are complete, the extended rig
    loads and reproduces the held-out records better than the baseline."""
    s = tmp_path / "set"
    r = _run_cli("synth", str(s), "--records", "frf_d2x,frf_d2z,run_400,run_700,run_992", "--n-freq", "300",
                 "--set", "bearing2.kzz=13000", "--set", "bearing1.dzz=5000", "--set", "disk1.unbalance=3.0e-3",
                 "--seed", "3")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    r = _run_cli("diagnose", str(s), "--out", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "report.json").read_text())
    assert doc["format"] == "rotor-diagnosis/2"
    assert doc["cause"] == "parameter_drift"
    # the drift explains the set (synth: the same model, so nothing is left well above the noise)
    assert doc["explained"] is True and doc["left"] == []
    assert doc["extended_model"]["J_held_out"] == pytest.approx(doc["gain"]["extended"], rel=1e-12)
    tol = doc["method"]["model_tolerance"]
    assert set(tol) == {"frf", "run"} and all(3e-4 <= v <= 3e-3 for v in tol.values())
    for rid, r in doc["records"].items():
        assert ("noise_model" in r) == rid.startswith("frf"), rid
        if rid.startswith("run"):
            assert r["speed"]["nominal_rpm"] == pytest.approx(float(rid[4:]))
            assert r["non_synchronous_tones"] == []        # white noise only: no line to find
    assert [f["effect"] for f in doc["findings"]][0] == "parameter_drift"
    _check_findings(doc)
    assert set(doc["baseline"]["residual"]) == {"frf_d2x", "frf_d2z", "run_400", "run_700", "run_992"}
    g = doc["gain"]
    assert g["held_out_records"] and g["extended"] < g["baseline"]
    assert doc["extended_model"]["parameters"]["bearing2.kzz"]["value"] == pytest.approx(13000, rel=0.05)
    ext = load_rig(out / doc["extended_model"]["rig_file"])
    assert ext.get("bearing2.kzz") == pytest.approx(13000, rel=0.05)
    md = (out / "report.md").read_text()
    for rid in doc["baseline"]["residual"]:
        assert rid in md
    for f in doc["figures"]:
        assert (out / f).stat().st_size > 1000


def _check_findings(doc):
    """The findings follow from their own numbers by the documented rules (docs/diagnosis.md, steps 6-7), so that a
    report whose ranking, admission or weights went wrong fails:

    * every effect id was examined: screened and fitted, with a training J (an id the engine skipped would only
      appear as a number-less "not examined" entry);
    * selection score = sum over the n_h held-out records of J + 2 x parameters / n (n the mean held-out record
      size), i.e. n_h J_held_out + 2 k / n;
    * an admitted extension predicts the held-out records better than the baseline (and an effect better than the
      drift-only fit);
    * the cause is the admitted model with the lowest score, and the weights are the Akaike weights
      exp(-(s - s_min) n / 2) normalised over the admitted (0 for the others): the cause's weight exceeds the
      runner-up's by the likelihood ratio of their scores.
    """
    held = doc["gain"]["held_out_records"]
    n = sum(doc["records"][k]["n_numbers"] for k in held) / len(held)
    by = {f["effect"]: f for f in doc["findings"]}
    assert set(by) == set(EFFECT_IDS) and len(by) == len(doc["findings"])
    assert all(f.get("J_train") is not None for f in doc["findings"])
    scored = [f for f in doc["findings"] if f["selection_score"] is not None]
    assert {"none", "parameter_drift"} <= {f["effect"] for f in scored}
    for f in scored:
        assert f["selection_score"] == pytest.approx(len(held) * f["J_held_out"] + 2 * f["n_params"] / n,
                                                     rel=1e-9)
    admitted = [f for f in scored if f["admitted"]]
    for f in admitted:
        if f["effect"] != "none":
            assert f["J_held_out"] < by["none"]["J_held_out"]
        if f["effect"] not in ("none", "parameter_drift"):
            assert f["J_held_out"] < by["parameter_drift"]["J_held_out"]
    best = min(admitted, key=lambda f: f["selection_score"])
    assert best["effect"] == doc["cause"]
    w = {f["effect"]: math.exp(max(-0.5 * (f["selection_score"] - best["selection_score"]) * n, -700.0))
         for f in admitted}
    for f in doc["findings"]:
        assert f["score"] == pytest.approx(w.get(f["effect"], 0.0) / sum(w.values()), rel=1e-9, abs=1e-300)


def test_diagnose_command_rejects_bad_input_with_a_message(tmp_path):
    """Exit code 2 and a one-line message naming what is wrong: a folder that is no set, an unknown effect id."""
    r = _run_cli("diagnose", str(tmp_path / "missing"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert "measurement.json" in r.stderr
    r = _run_cli("diagnose", str(tmp_path), "--out", str(tmp_path / "o"), "--effects", "rub")
    assert r.returncode == 2
    assert "--effects" in r.stderr and "'rub'" in r.stderr and "misalignment" in r.stderr


def _write_foreign_set(folder: Path, truth):
    """A set as another simulator would write it, with plain csv/json (not this package's writer): frequency-
    domain full-order solves (frf() and direct 1X/2X harmonic solves of the misalignment load) on a 66-element
    refinement, an FRF grid of its own, keyphasor time starting at 3 s, 2 kHz sampling, no noise_std, records
    not marked steady, 1 % noise."""
    from rotor_model.diagnosis.battery import refine_rig
    from rotor_model.solvers.frequency import unbalance_load
    rng = np.random.default_rng(7)
    tr = refine_rig(truth)
    m = build_model(tr)
    folder.mkdir(parents=True)
    recs = []
    f = np.linspace(0.25, 200.0, 320)
    for d in ("x", "z"):
        H = frf(m, 0.0, f, ("D2", d)).responses
        sig = 0.01 * np.sqrt(np.mean([np.abs(v) ** 2 for v in H.values()]))
        rows = [f]
        for n in ("D1x", "D1z", "D2x", "D2z"):
            h = H[n] + sig * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
            rows += [h.real, h.imag]
        hdr = "frequency_hz," + ",".join(f"{n}_{p}" for n in ("D1x", "D1z", "D2x", "D2z") for p in ("re", "im"))
        np.savetxt(folder / f"imp_{d}.csv", np.column_stack(rows), delimiter=",", header=hdr, comments="")
        recs.append({"id": f"impact_D2{d}", "kind": "frf", "file": f"imp_{d}.csv", "speed_rpm": 0,
                     "excitation": {"station": "D2", "direction": d}, "channels": ["D1x", "D1z", "D2x", "D2z"]})
    mis = tr.effects[0]
    for rpm in (400, 700, 992):
        w = rpm_to_rad_s(rpm)
        Z = lambda n: m.K0(w) - (n * w) ** 2 * m.M + 1j * n * w * m.C0(w)  # noqa: E731
        X1 = np.linalg.solve(Z(1), unbalance_load(m, w))
        F2 = np.zeros(m.n_dof, complex)
        a = math.radians(mis.angle_deg)
        F2[m.dof(mis.node, "u")] = mis.force * math.sin(a) * np.exp(1j * math.radians(mis.phase_deg))
        F2[m.dof(mis.node, "w")] = mis.force * math.cos(a) * np.exp(1j * math.radians(mis.phase_deg))
        X2 = np.linalg.solve(Z(2), F2)
        t = 3.0 + np.arange(4000) / 2000.0
        cols = [t]
        sens = dict(m.sensors)
        ys = {n: np.real(X1[i] * np.exp(1j * w * t) + X2[i] * np.exp(2j * w * t)) for n, i in sens.items()}
        sig = 0.01 * np.sqrt(np.mean([np.var(v) for v in ys.values()]))
        for n in ("D2z", "D1x", "D2x", "D1z"):                    # its own channel order
            cols.append(ys[n] + sig * rng.standard_normal(t.size) + rng.uniform(-1e-3, 1e-3))
        np.savetxt(folder / f"r{rpm}.csv", np.column_stack(cols), delimiter=",",
                   header="time_s,D2z,D1x,D2x,D1z", comments="")
        recs.append({"id": f"coast_{rpm}", "kind": "time", "file": f"r{rpm}.csv", "speed_rpm": rpm,
                     "base_motion": None, "channels": ["D2z", "D1x", "D2x", "D1z"]})
    (folder / "measurement.json").write_text(json.dumps({"format": "rotor-measurements/1",
                                                         "description": "foreign simulator", "rig": None,
                                                         "records": recs}))


def test_diagnose_a_set_from_another_simulator_finds_misalignment(tmp_path, rig):
    """Format interoperability and physics: a set written by independent code (see _write_foreign_set) with a
    hidden 2X load at the drive-end bearing; the default rig is the baseline (rig: null). The cause is
    misalignment, located at B1's node (the truth), with the load within 20 % (the noise and the refined mesh
    leave a few %), and the held-out gain is positive."""
    truth = with_effect(rig, {"type": "misalignment", "node": 3, "force": 2.5, "angle_deg": 60.0,
                              "phase_deg": 200.0})
    s = tmp_path / "foreign"
    _write_foreign_set(s, truth)
    out = tmp_path / "out"
    r = _run_cli("diagnose", str(s), "--out", str(out), "--workers", "2", "--no-figures")
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "report.json").read_text())
    assert doc["cause"] == "misalignment"
    p = doc["extended_model"]["parameters"]
    assert p["location"]["node"] == 3
    assert p["force_N"] == pytest.approx(2.5, rel=0.2)
    assert doc["gain"]["extended"] < doc["gain"]["baseline"]


# ---- the hidden-effect battery -----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.timeout(3600)      # 12 diagnoses in one test (a set that needs the runout pass costs two)
def test_hidden_effect_battery_names_every_effect(tmp_path):
    """One set per effect id plus a second `none` set, truths drawn at random (seed 20261213; the diagnosis never
    sees them). Every cause must be right, no false cause on the none sets, and the held-out gain positive on
    every effect set (J extended < J baseline on the held-out records)."""
    ids = list(EFFECT_IDS) + ["none"]
    pairs = battery(ids, 1, tmp_path, seed=20261213)
    res = evaluate_battery(pairs, workers=2)
    print(confusion_text(res))
    for r in res:
        print(r)
    wrong = [(r["truth"], r["cause"], r["label"]) for r in res if r["truth"] != r["cause"]]
    assert not wrong
    for r in res:
        if r["truth"] != "none":
            assert r["J_extended"] < r["J_baseline"], r
