"""Generate the realistic family of measurement sets (format "rotor-measurements/1") for the default rig.

Usage (from the repository root)::

    PYTHONPATH=$PWD python tools/realistic_family/generate.py [--out tests/data/realistic_family]
        [--seed 20261216] [--only rf_007,rf_012] [--records ...]

Writes ``<out>/sets/<name>/`` (measurement.json + CSVs; ``rig: null``, the default rig) and the truth of each set
to ``<out>/truth/<name>.json``, outside the set folder. See README.md beside this file for what the sets
contain and why.

Measurement artefacts (added here, not in the files' metadata):

* FRFs: H (1 + e_p) + e_f, e_p complex Gaussian of std ``frf_rel`` (force and response gain noise: grows with
  |H|), e_f complex Gaussian of std ``frf_floor_rel`` x max |H| of the driving-point channel (the floor, which is
  all the cross channels of a symmetric rotor carry). No ``noise_std`` is written.
* Runs: white noise of std sqrt((time_rel RMS_ch)^2 + time_floor^2) per channel, a probe gap offset per
  channel, probe runout (slow-roll) on some sets, ball-pass force lines on some sets (in the integration),
  a speed offset and a slow sinusoidal drift of the true speed, the time axis being the true time whose origin
  is the keyphasor pulse (phi(0) = 0), while ``speed_rpm`` is the drive's set point.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from cases import EFFECT_ID, PLAN, draw_case
from integrate import SpeedProfile, integrate
from truth_model import TruthModel

DEFAULT_SEED = 20261216
FORMAT = "rotor-measurements/1"
H_STEP = 1.0 / 5000.0
PROBE_ANGLE = {"x": 0.5 * math.pi, "z": 0.0}      # probe positions, from +z toward +x (the spin sense)


def set_names(seed=DEFAULT_SEED):
    """Set index -> folder name (shuffled: a name says nothing about the effect)."""
    perm = np.random.default_rng([int(seed), 999]).permutation(len(PLAN))
    return {i: f"rf_{int(perm[i]):03d}" for i in range(len(PLAN))}


def _fmt_csv(path, header, cols, fmts):
    data = np.column_stack(cols)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, data, fmt=fmts, delimiter=",")


def _runout(art, channel, phi):
    ro = (art.get("runout") or {}).get(channel[:-1])
    if not ro:
        return 0.0
    psi = PROBE_ANGLE[channel[-1]] - phi         # rotor-fixed angle under the probe
    return sum(a * np.cos(k * psi + math.radians(b)) for k, a, b in ro)


def frf_record(tm, d, station, direction, rng, channels):
    g = d["frf_grid"]
    f = np.arange(1, round(g["f_max_hz"] / g["df_hz"]) + 1) * g["df_hz"]
    H = tm.frf(f, station, direction)
    drive = f"{station}{direction}"
    floor = d["noise"]["frf_floor_rel"] * float(np.max(np.abs(H[drive])))
    p = d["noise"]["frf_rel"]
    out = {}
    for c in channels:
        ep = p * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        ef = floor * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        out[c] = H[c] * (1 + ep) + ef
    return f, out


def run_record(tm, d, run, rng, channels):
    sp = SpeedProfile(run["set_point_rpm"] + run["offset_rpm"], run["drift_rpm"], run["drift_period_s"],
                      math.radians(run["drift_phase_deg"]))
    k = round(1.0 / (H_STEP * run["sample_rate_hz"]))
    t0 = round(run["run_in_s"] * run["sample_rate_hz"]) / run["sample_rate_hz"]
    t_end = t0 + round(run["length_s"] * run["sample_rate_hz"]) / run["sample_rate_hz"]
    t, Y = integrate(tm, sp, t_end, h=H_STEP, out_every=k, t_out=t0)
    phi = sp.phi(t)
    N = d["noise"]
    out = {}
    for c in channels:
        y = Y[c] + _runout(tm.case["artefacts"], c, phi)
        sig = math.hypot(N["time_rel"] * float(np.std(y)), N["time_floor_m"])
        out[c] = y + sig * rng.standard_normal(y.size) + float(rng.uniform(-1, 1)) * N.get("probe_offset_m", 5e-4)
    true_rpm = sp.omega(t) * 30 / math.pi
    return t, out, {"true_mean_rpm": float(np.mean(true_rpm)), "true_min_rpm": float(true_rpm.min()),
                    "true_max_rpm": float(true_rpm.max())}


def record_ids(d):
    ids = [f"hammer_{s}{x}" for s, x in d["frfs"]]
    ids += [f"steady_{r['set_point_rpm']}rpm" for r in d["runs"]]
    return ids


def make_set(index, root, *, seed=DEFAULT_SEED, rig=None, records=None, log=None):
    """Write set ``index`` under ``root/sets/<name>`` and its truth to ``root/truth/<name>.json``.

    ``records``: only these record ids (for regeneration checks; the truth file is then not written)."""
    from rotor_model.rig import default_rig
    rig = rig or default_rig()
    name = set_names(seed)[index]
    d = draw_case(index, seed, rig)
    tm = TruthModel(rig, d["case"])
    tm.static()
    out = Path(root) / "sets" / name
    out.mkdir(parents=True, exist_ok=True)
    miss = d["case"]["artefacts"]["missing_channel"]
    entries, run_truth = [], []
    ids = record_ids(d)
    for j, rid in enumerate(ids):
        rng = np.random.default_rng([int(seed), int(index), j])
        chans = list(d["channels"])
        if miss and (miss["records"] == "all" or (miss["records"] == "first_frf" and j == 0)):
            chans.remove(miss["channel"])
        if j < len(d["frfs"]):
            st, di = d["frfs"][j]
            entry = {"id": rid, "kind": "frf", "file": f"{rid}.csv", "speed_rpm": 0,
                     "excitation": {"station": st, "direction": di}, "channels": chans,
                     "description": "impact hammer test at rest, rotor angle 0 (keyphasor mark at the probe)"}
            if records is None or rid in records:
                f, H = frf_record(tm, d, st, di, rng, chans)
                cols, hdr = [f], ["frequency_hz"]
                for c in chans:
                    cols += [H[c].real, H[c].imag]
                    hdr += [f"{c}_re", f"{c}_im"]
                _fmt_csv(out / entry["file"], hdr, cols, ["%.6g"] + ["%.5g"] * (len(cols) - 1))
        else:
            run = d["runs"][j - len(d["frfs"])]
            entry = {"id": rid, "kind": "time", "file": f"{rid}.csv", "speed_rpm": run["set_point_rpm"],
                     "base_motion": None, "channels": chans, "steady": run["steady"],
                     "sample_rate_hz": run["sample_rate_hz"],
                     "description": f"constant-speed run, drive set point {run['set_point_rpm']} rpm"}
            if records is None or rid in records:
                t0 = time.perf_counter()
                t, Y, info = run_record(tm, d, run, rng, chans)
                _fmt_csv(out / entry["file"], ["time_s"] + chans, [t] + [Y[c] for c in chans],
                         ["%.5f"] + ["%.6g"] * len(chans))
                run_truth.append({"record": rid, **run, **info})
                if log:
                    log(f"  {rid}: {t.size} samples, {time.perf_counter() - t0:.1f} s")
        entries.append(entry)
    doc = {"format": FORMAT, "description": "onboard-rotor realistic family: default rig, independent generator "
           "(tools/realistic_family)", "rig": None, "records": entries}
    (out / "measurement.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    if records is None:
        tdir = Path(root) / "truth"
        tdir.mkdir(parents=True, exist_ok=True)
        cause = "none" if not d["causes"] else d["causes"][0]["effect_id"]
        truth = {"set": name, "index": index, "seed": seed,
                 "expected_causes": [c["effect_id"] for c in d["causes"]] or ["none"],
                 "expected_cause": cause, "causes": d["causes"], "truth_model_case": d["case"],
                 "runs": run_truth, "noise": d["noise"], "channels": d["channels"], "frf_grid": d["frf_grid"],
                 "records": ids, "generator": {"integrator": "generalised-alpha, rho_inf 0.9, full order",
                                               "step_s": H_STEP, "mesh": "baseline 34 nodes + effect nodes"}}
        (tdir / f"{name}.json").write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(HERE.parents[1] / "tests" / "data" / "realistic_family"))
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--only", default=None, help="comma-separated set names (rf_000 ...) or indices")
    a = ap.parse_args(argv)
    names = set_names(a.seed)
    todo = range(len(PLAN))
    if a.only:
        want = set(a.only.split(","))
        todo = [i for i in todo if names[i] in want or str(i) in want]
    for i in todo:
        t0 = time.perf_counter()
        make_set(i, a.out, seed=a.seed, log=print)
        forms = "+".join(PLAN[i]) or "clean"
        print(f"{names[i]} (index {i}, {forms} -> {[EFFECT_ID.get(f) for f in PLAN[i]] or ['none']}): "
              f"{time.perf_counter() - t0:.1f} s", flush=True)


if __name__ == "__main__":
    main()
