"""Synthetic measurement sets with a known truth (``onboard-rotor synth``).

The truth rig (a rig file with chosen parameter values) is simulated with the full-order model - FRFs by direct
solve, time records by time integration from static equilibrium - and Gaussian noise is added: complex noise
(independent real and imaginary parts) of std ``noise x RMS|H|`` per FRF record, and std ``noise x RMS(y - mean)``
per time channel, plus a random probe offset per time channel (the format says means carry no information).
The set's ``measurement.json`` names the *baseline* rig (what a user would start from), never the truth; the
truth goes to ``truth.json`` beside it for tests and demonstrations.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..assembly import build_model
from ..errors import AnalysisError, check_real
from ..measurements import FrfRecord, MeasurementSet, TimeRecord, write_measurement_set
from ..rig import save_rig
from ..solvers.frequency import frf
from ..solvers.time_response import simulate
from ..units import rpm_to_rad_s

DEFAULT_RECORDS = ("frf_d2x", "frf_d2z", "run_992")


def run_speed_rpm(rid: str) -> float:
    """Speed [rpm] of a record id ``run_<rpm>`` (``run_992`` -> 992.0); AnalysisError naming the id otherwise."""
    try:
        rpm = float(rid[4:])
    except ValueError:
        rpm = float("nan")
    if not (rid.startswith("run_") and 0.0 < rpm <= 1e5):
        raise AnalysisError(f"record id {rid!r}: expected 'run_<rpm>' with a speed in (0, 1e5] rpm, e.g. 'run_992'")
    return rpm


def _frf_station(rid: str, model) -> tuple:
    """(station, direction) of a record id ``frf_<station><x|z>`` (``frf_d2x`` -> ('D2', 'x'))."""
    spec = rid[4:]
    direction = spec[-1:]
    lookup = {k.lower(): k for k in model.stations}
    if spec[:-1].lower() not in lookup or direction not in ("x", "z"):
        raise AnalysisError(f"record id {rid!r}: expected 'frf_<station><x|z>' with a station of the rig "
                            f"({sorted(k for k in model.stations if k[0] != 'N')}), got {spec!r}")
    return lookup[spec[:-1].lower()], direction


def synth_records(truth, *, records=DEFAULT_RECORDS, noise: float = 0.01, seed: int = 0, f_max_hz: float = 250.0,
                  n_freq: int = 500, window=(8.0, 10.0), dt: float = 1e-3,
                  base=None, reduction: float | None = None):
    """Records of the study's kind for the rig ``truth``: ``frf_<station><dir>`` impact FRFs at rest on
    ``n_freq`` lines up to ``f_max_hz`` [Hz], and ``run_<rpm>`` unbalance runs at the speed the id names (fixed
    base, or with ``base``: an 18-input callable), sampled every ``dt`` [s] over ``window`` [s]."""
    noise = check_real("noise", noise, 0.0, 1.0, hi_open=True, error=AnalysisError)
    if not (isinstance(n_freq, int) and 3 <= n_freq <= 100000):
        raise AnalysisError(f"n_freq: expected an integer in [3, 100000], got {n_freq!r}")
    f_max_hz = check_real("f_max_hz", f_max_hz, 0.0, 1e5, "Hz", lo_open=True, error=AnalysisError)
    for rid in records:   # check every id before the (slow) simulations
        if rid.startswith("run_"):
            run_speed_rpm(rid)
        elif not rid.startswith("frf_"):
            raise AnalysisError(f"record id {rid!r}: expected 'frf_<station><x|z>' or 'run_<rpm>'")
    rng = np.random.default_rng(seed)
    model = build_model(truth)
    chans = [name for name, _ in model.sensors]
    for rid in records:
        if rid.startswith("frf_"):
            _frf_station(rid, model)
    out = []
    f = np.linspace(f_max_hz / n_freq, f_max_hz, n_freq)
    for rid in records:
        if rid.startswith("frf_"):
            station, direction = _frf_station(rid, model)
            r = frf(model, 0.0, f, (station, direction))
            H = {k: v for k, v in r.responses.items() if k in chans}
            scale = np.sqrt(np.mean(np.abs(np.array(list(H.values()))) ** 2))
            sig = noise * scale
            Hn = {k: v + sig * (rng.standard_normal(v.size) + 1j * rng.standard_normal(v.size)) for k, v in H.items()}
            out.append(FrfRecord(rid, 0.0, station, direction, f, Hn, noise_std=sig if noise > 0 else None))
        elif rid.startswith("run_"):
            speed_rpm = run_speed_rpm(rid)
            t_end = window[1]
            sim = simulate(model, rpm_to_rad_s(speed_rpm), t_end, dt=dt, base=base, reduction=reduction)
            keep = sim.time >= window[0] - 1e-12
            t = sim.time[keep]
            Y = {}
            rms = np.sqrt(np.mean([np.var(sim.channels[k][keep]) for k in chans]))
            sig = noise * rms
            for k in chans:
                y = sim.channels[k][keep]
                Y[k] = y + sig * rng.standard_normal(y.size) + rng.uniform(-1e-3, 1e-3)
            bm = None
            if base is not None:
                from ..base_motion import INPUT_NAMES
                from ..measurements import BaseMotion
                U = sim.inputs[keep]
                bm = BaseMotion.from_columns(t, {n: U[:, i] for i, n in enumerate(INPUT_NAMES)})
            out.append(TimeRecord(rid, float(speed_rpm), t, Y, base_motion=bm, steady=base is None,
                                  noise_std=sig if noise > 0 else None))
        else:
            raise AnalysisError(f"record id {rid!r}: expected 'frf_<station><x|z>' or 'run_<rpm>'")
    return out


def synth(baseline, out_dir, *, values: dict | None = None, records=DEFAULT_RECORDS, noise: float = 0.01,
          seed: int = 0, **kw) -> Path:
    """Write a measurement set made from ``baseline.with_params(values)`` to ``out_dir``.

    The set's rig is a copy of the baseline written beside it (``baseline_rig.toml``), so the set is
    self-contained. ``truth.json`` holds the chosen values (``values``) and, for reference, every Table 3
    parameter of the truth rig that exists in it (``table3``). Keyword arguments go to :func:`synth_records`.
    """
    truth = baseline.with_params(values or {})
    recs = synth_records(truth, records=records, noise=noise, seed=seed, **kw)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rig_file = (out / "baseline_rig.toml").resolve()   # absolute: the writer stores it relative to the set
    save_rig(baseline, rig_file)
    write_measurement_set(MeasurementSet(description=f"synthetic set: noise {noise:g}, seed {seed}, truth in "
                                         f"truth.json", records=tuple(recs)), out, rig=rig_file, overwrite=True)
    from ..registry import TABLE3
    names = set(truth.parameter_names())
    (out / "truth.json").write_text(json.dumps({"values": {k: truth.get(k) for k in (values or {})},
                                                "table3": {k: truth.get(k) for k in TABLE3 if k in names},
                                                "noise": noise, "seed": seed,
                                                "records": [r.id for r in recs]}, indent=2))
    return out
