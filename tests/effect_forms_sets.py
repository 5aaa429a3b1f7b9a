"""Measurement sets written from the diagnosis' forward model (harmonic space, no time integration), for the
tests of the wider effect forms: FRFs at rest and 1X..3X runs of a truth rig, written as plain csv/json in the
measurement format, with white noise of a given fraction of each record's RMS and no ``noise_std``."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rotor_model.assembly import build_model
from rotor_model.diagnosis.forward import Forward, FrfSpec, RunSpec
from rotor_model.units import rpm_to_rad_s

CHANNELS = ("D1x", "D1z", "D2x", "D2z")
SPEEDS_RPM = (400, 700, 992)


def write_forward_set(folder: Path, truth, *, noise: float = 0.01, seed: int = 0, speeds_rpm=SPEEDS_RPM):
    rng = np.random.default_rng(seed)
    m = build_model(truth, with_split=False)
    sens = dict(m.sensors)
    out = tuple(sens[c] for c in CHANNELS)
    f = np.linspace(0.25, 200.0, 320)
    frfs = [FrfSpec(f"impact_D2{d}", m.station_dof("D2", d), out, f) for d in ("x", "z")]
    runs = [RunSpec(f"run_{r}", rpm_to_rad_s(r), out) for r in speeds_rpm]
    pred = Forward(frfs, runs).evaluate(truth, linear_unbalance=False)
    folder.mkdir(parents=True)
    recs = []
    for s in frfs:
        H = pred.frf[s.id]
        sig = noise * np.sqrt(np.mean(np.abs(H) ** 2))
        Hn = H + sig * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
        cols = [f] + [x for h in Hn for x in (h.real, h.imag)]
        hdr = "frequency_hz," + ",".join(f"{n}_{p}" for n in CHANNELS for p in ("re", "im"))
        np.savetxt(folder / f"{s.id}.csv", np.column_stack(cols), delimiter=",", header=hdr, comments="")
        recs.append({"id": s.id, "kind": "frf", "file": f"{s.id}.csv", "speed_rpm": 0,
                     "excitation": {"station": "D2", "direction": s.id[-1]}, "channels": list(CHANNELS)})
    for s, rpm in zip(runs, speeds_rpm):
        Y = pred.runs[s.id].fixed                                   # (4, 3) one-sided 1X..3X
        t = np.arange(4000) / 2000.0
        E = np.exp(1j * np.outer(np.arange(1, Y.shape[1] + 1), s.speed * t))
        y = np.real(Y @ E)
        sig = noise * np.sqrt(np.mean(y ** 2))
        y = y + sig * rng.standard_normal(y.shape)
        np.savetxt(folder / f"{s.id}.csv", np.column_stack([t, *y]), delimiter=",",
                   header="time_s," + ",".join(CHANNELS), comments="")
        recs.append({"id": s.id, "kind": "time", "file": f"{s.id}.csv", "speed_rpm": rpm, "steady": True,
                     "base_motion": None, "channels": list(CHANNELS)})
    (folder / "measurement.json").write_text(json.dumps({"format": "rotor-measurements/1",
                                                         "description": "forward-model set", "rig": None,
                                                         "records": recs}))
    return folder
