"""Model-updating jobs behind ``onboard-rotor synth`` and ``onboard-rotor update`` (pipeline: updating -> **jobs**
-> CLI).

:func:`run_synth` writes a measurement set with a known truth; :func:`run_update` reads a set (made by
:func:`~rotor_model.updating.synth.synth` or by any other simulator or rig in the "rotor-measurements/1" format;
``truth.json`` is never read), identifies the chosen parameters with :func:`~rotor_model.updating.driver.update`
and writes the updated rig, a JSON and a Markdown report and the overlay figures. Both return a
:class:`~rotor_model.report.JobOutput` (JSON-ready document + files written), like the analysis jobs of
:mod:`rotor_model.report`.
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path


from .. import io_results as io
from ..errors import AnalysisError
from ..measurements import read_measurement_set
from ..report import JobOutput
from ..rig import load_rig, save_rig
from ..units import rad_s_to_rpm
from ..registry import TABLE3

__all__ = ["parse_assignments", "parse_bounds", "parse_params", "load_set", "run_synth", "run_update"]

log = logging.getLogger(__name__)


def _number(item: str, text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise AnalysisError(f"{item}: expected {what} as a number, got {text!r}") from None
    if not math.isfinite(v):
        raise AnalysisError(f"{item}: expected {what} as a finite number, got {text!r}")
    return v


def parse_assignments(items, rig) -> dict:
    """``["bearing1.kzz=2.4e5", ...]`` -> ``{name: value}``; names checked against the rig's vocabulary.

    Values are then validated by :meth:`~rotor_model.rig.Rig.with_params` (the rig file's ranges).
    """
    out = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise AnalysisError(f"--set {item!r}: expected NAME=VALUE, e.g. bearing1.kzz=2.4e5")
        if name not in rig.parameter_names():
            raise AnalysisError(f"--set {item}: unknown parameter name {name!r}; expected one of "
                                f"{list(rig.parameter_names())}")
        out[name] = _number(f"--set {item}", text, f"the value of {name}")
    return out


def parse_bounds(items, rig) -> dict:
    """``["bearing1.kzz=1e4:1e6", ...]`` -> ``{name: (lo, hi)}``."""
    out = {}
    for item in items or []:
        name, sep, rng = item.partition("=")
        name = name.strip()
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2 or not name:
            raise AnalysisError(f"--bounds {item!r}: expected NAME=LO:HI, e.g. bearing1.kzz=1e4:1e6")
        if name not in rig.parameter_names():
            raise AnalysisError(f"--bounds {item}: unknown parameter name {name!r}; expected one of "
                                f"{list(rig.parameter_names())}")
        a = _number(f"--bounds {item}", lo, f"the lower bound of {name}")
        b = _number(f"--bounds {item}", hi, f"the upper bound of {name}")
        if not a < b:
            raise AnalysisError(f"--bounds {item}: expected LO < HI for {name}, got {a:g} >= {b:g}")
        out[name] = (a, b)
    return out


def parse_params(text, rig) -> list:
    """``None`` or ``"table3"`` -> the Table 3 parameters the rig has; else a comma list checked by name."""
    have = set(rig.parameter_names())
    if text is None or text.strip().lower() == "table3":
        return [n for n in TABLE3 if n in have]
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise AnalysisError(f"--params: expected a comma-separated list of parameter names or 'table3', got {text!r}")
    for n in names:
        if n not in have:
            raise AnalysisError(f"--params: unknown parameter name {n!r}; expected one of {sorted(have)}")
    if len(set(names)) != len(names):
        raise AnalysisError(f"--params: each parameter once, got {names}")
    return names


def load_set(set_dir):
    """(baseline rig, rig path or None, measurement set) of a set folder.

    The baseline is the rig file ``measurement.json`` names (key ``rig``, relative to the set) or the packaged
    default rig; the set is then read against that rig's stations. A named rig file that does not exist is a
    :class:`~rotor_model.measurements.MeasurementError` naming it.
    """
    folder = Path(set_dir)
    rig_name = None
    try:
        doc = json.loads((folder / "measurement.json").read_text(encoding="utf-8-sig"))
        if isinstance(doc, dict) and isinstance(doc.get("rig"), str) and doc["rig"].strip():
            rig_name = doc["rig"]
    except (OSError, ValueError):
        pass                      # the reader below reports the problem with file, key, column and row
    if rig_name is None:
        rig, rig_path = load_rig(None), None
    else:
        rig_path = (folder / rig_name).resolve()
        if not rig_path.is_file():
            read_measurement_set(folder)      # raises: "<rig>: rig file is missing (listed in measurement.json...)"
        rig = load_rig(rig_path)
    mset = read_measurement_set(folder, stations=rig.stations())
    return rig, rig_path, mset


def run_synth(rig, out, *, values: dict, records, noise: float = 0.01, seed: int = 0, fmax_hz: float = 250.0,
              n_freq: int = 500, rig_path=None) -> JobOutput:
    """Write a synthetic measurement set made from ``rig.with_params(values)`` to ``out`` (see
    :func:`~rotor_model.updating.synth.synth`); the document lists the set, its records and the truth values."""
    from ..errors import RigError
    from .synth import synth
    for k, v in values.items():        # validate every value before any simulation, naming the --set item
        try:
            rig.with_params({k: v})
        except RigError as exc:
            raise RigError(f"--set {k}={v:g}: {exc}") from None
    log.info(f"synth: simulating {', '.join(records)} (noise {noise:g}, seed {seed})")
    folder = synth(rig, out, values=values, records=tuple(records), noise=noise, seed=seed, f_max_hz=fmax_hz,
                   n_freq=n_freq)
    files = [folder / "measurement.json", folder / "baseline_rig.toml", folder / "truth.json"]
    ms = json.loads((folder / "measurement.json").read_text(encoding="utf-8"))
    files[1:1] = [folder / r["file"] for r in ms["records"]]
    doc = {"set": str(folder), "baseline_rig": str(rig_path) if rig_path else "default rig (packaged)",
           "records": [r["id"] for r in ms["records"]], "noise": noise, "seed": seed,
           "truth": {k: rig.with_params(values).get(k) for k in values},
           "baseline": {k: rig.get(k) for k in values}}
    return JobOutput(doc=doc, files=tuple(files))


def _overlay_figures(obj, rig0, rig1, mset, out: Path, n_rev: float = 4.0) -> list:
    """FRF, orbit and time-trace figures: measured vs initial vs updated model, one set per record used."""
    from .. import plotting
    m0, m1 = obj.model_responses(rig0), obj.model_responses(rig1)
    files = []
    for it in obj.items:
        rid, names = it["id"], it["names"]
        if it["kind"] == "frf":
            rec = mset.record(rid)
            meas = {n: it["data"][k] for k, n in enumerate(names)}
            ini = {n: m0[rid][k] for k, n in enumerate(names)}
            upd = {n: m1[rid][k] for k, n in enumerate(names)}
            fig = plotting.update_frf_figure(it["f"], meas, ini, upd,
                                             title=f"{rid}: receptance, force at {rec.station} {rec.direction}, "
                                                   f"{rad_s_to_rpm(it['speed']):.0f} rpm")
            files.append(plotting.save(fig, out / f"{rid}_frf.png"))
            continue
        meas = {n: it["data"][k] for k, n in enumerate(names)}
        ini = {n: m0[rid][k] for k, n in enumerate(names)}
        upd = {n: m1[rid][k] for k, n in enumerate(names)}
        t = it["t"]
        rpm = rad_s_to_rpm(it["speed"])
        if rpm > 0:
            span = n_rev * 60.0 / rpm
            sel = t <= t[0] + span
            if sel.sum() < 10:
                sel = slice(None)
        else:
            sel = slice(None)
        pairs = {}
        for n in names:
            if n.endswith("x") and n[:-1] + "z" in names:
                pairs[n[:-1]] = (n, n[:-1] + "z")
        if pairs:
            cut = {k: {n: v[n][sel] for n in v} for k, v in (("m", meas), ("i", ini), ("u", upd))}
            fig = plotting.update_orbit_figure(cut["m"], cut["i"], cut["u"], pairs,
                                               title=f"{rid}: orbits at {rpm:.0f} rpm, {n_rev:g} revolutions, means "
                                                     f"removed")
            files.append(plotting.save(fig, out / f"{rid}_orbits.png"))
        fig = plotting.update_time_figure(t[sel], {n: meas[n][sel] for n in names}, {n: ini[n][sel] for n in names},
                                          {n: upd[n][sel] for n in names},
                                          title=f"{rid}: time traces at {rpm:.0f} rpm, means removed")
        files.append(plotting.save(fig, out / f"{rid}_time.png"))
    return files


def run_update(set_dir, out, *, params=None, bounds=None, seed: int = 0, workers: int = 1, dask=None,
               maxiter: int | None = None, popsize: int | None = None, polish: bool = True,
               moving_base: bool = False, figures: bool = True, command: str | None = None) -> JobOutput:
    """Update the set's baseline rig against the set; write ``updated_rig.toml``, ``update_report.json``,
    ``update_report.md`` and the overlay figures into ``out``.

    ``params``: ``None``/``"table3"`` or a comma list; ``bounds``: ``["name=lo:hi", ...]``; the DE settings
    default to :data:`~rotor_model.updating.driver.DEFAULT_MAXITER` and
    :data:`~rotor_model.updating.driver.DEFAULT_POPSIZE`.
    """
    from . import driver
    from .objective import OBJECTIVE_DEFINITION
    rig, rig_path, mset = load_set(set_dir)
    names = parse_params(params, rig)
    bnd = parse_bounds(bounds, rig)
    for n in bnd:
        if n not in names:
            raise AnalysisError(f"--bounds {n}: the parameter is not being updated (add it to --params)")
    maxiter = driver.DEFAULT_MAXITER if maxiter is None else maxiter
    popsize = driver.DEFAULT_POPSIZE if popsize is None else popsize
    for k, v, lo in (("--maxiter", maxiter, 1), ("--popsize", popsize, 2), ("--workers", workers, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise AnalysisError(f"{k}: expected an integer >= {lo}, got {v!r}")
    log.info(f"update: {len(names)} parameters from {set_dir} ({len(mset.records)} records), baseline "
             f"{rig_path or 'default rig'}")
    res = driver.update(rig, mset, names, bounds=bnd, seed=seed, workers=workers, dask=dask, maxiter=maxiter,
                        popsize=popsize, polish=polish, moving_base=moving_base)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [save_rig(res.rig, out / "updated_rig.toml")]
    from .objective import UpdateObjective
    from .parameters import ParameterSet
    obj = UpdateObjective(rig, mset, ParameterSet.from_names(names, bnd, rig), moving_base=moving_base)
    figs = _overlay_figures(obj, rig, res.rig, mset, out) if figures else []
    doc = res.to_dict()
    doc["objective"]["definition"] = OBJECTIVE_DEFINITION
    doc["objective"]["records_used"] = [it["id"] for it in obj.items]
    doc["objective"]["records_skipped"] = [r.id for r in mset.records if r.id not in doc["objective"]["records_used"]]
    doc["objective"]["noise_sigma"] = {it["id"]: it["sigma"] for it in obj.items}
    doc.update({"set": str(Path(set_dir).resolve()), "baseline_rig": str(rig_path) if rig_path else
                "default rig (packaged)", "updated_rig": str(files[0]), "command": command,
                "figures": [str(f) for f in figs]})
    files.append(io.write_json(doc, out / "update_report.json"))
    files.append(io.write_update_report_md(doc, out / "update_report.md"))
    return JobOutput(doc=doc, files=tuple(files + figs))
