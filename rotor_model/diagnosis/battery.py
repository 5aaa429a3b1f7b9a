"""Hidden-effect battery: synthetic measurement sets that each hide one model discrepancy.

Every set is made without the inverse crime: the diagnosis works on the 33-element default rig, the hidden data
come from the truth rig refined to ``factor`` x more elements (:func:`refine_rig`), time integration at 0.25 ms
(the diagnosis' fast models are modal / harmonic balance), effect parameters drawn at random
(:func:`draw_case`) and 1 % noise. A set's folder holds the records and the 33-element *baseline* rig only; the
truth goes to a file outside the folder (:func:`make_set` refuses a truth file inside it).

Records of a set: ``frf_d2x``, ``frf_d2z`` (impact FRFs at rest, all four probes, so the cross FRFs are in) and
``run_<rpm>`` at 400, 700 and 992 rpm (fixed base, constant speed, from static equilibrium, steady window
10..12 s = 8000 samples). The window starts at 10 s: with a flexible
support the start-up transient still leaves 9e-4 of the 1X at 6-8 s (1.4e-4 at 10-12 s), which a fit to
harmonics reads as a model error.

Ranges of the hidden effects
----------------------------
Each effect module of :mod:`rotor_model.effects` holds its draw (``EffectType.draw``), its ranges (collected in
:data:`RANGES`; node/element numbers of the 33-element rig, refined by :func:`refine_rig`) and their
detectability: noise-free truth records with and without the effect at the low end of its range, the difference
in units of the 1 % noise sigma of its record (FRF: RMS / max over the 400 lines x 4 channels; runs: 1X/2X/3X
amplitudes of a joint harmonic fit over the 8000 samples, whose own uncertainty is sigma sqrt(2/8000) = 0.016).

Drift (:mod:`rotor_model.effects.parameter_drift`): for every effect other than ``none`` and
``parameter_drift``, with probability 0.5 a small drift is added as well, so that the diagnosis must separate
drift from new physics.
"""
from __future__ import annotations

import logging

import json
from pathlib import Path

import numpy as np

from ..assembly import build_model
from ..effects import DrawContext, effect_to_dict, effect_type, effect_types
from ..effects import effect_ids as registered_ids
from ..effects.parameter_drift import SMALL_DRIFT, small_drift
from ..errors import AnalysisError
from ..measurements import MeasurementSet, write_measurement_set
from ..rig import rig_from_dict, rig_to_dict, save_rig
from ..solvers.frequency import static
from ..updating.synth import synth_records

__all__ = ["RANGES", "refine_rig", "with_effect", "draw_case", "truth_rig", "make_set", "battery",
           "DEFAULT_SPEEDS_RPM"]

DEFAULT_SPEEDS_RPM = (400, 700, 992)
#: Documented ranges of draw_case per effect id (checked by the tests; the home of each is its effect module) and
#: of the small drift. Node/element numbers are of the 33-element rig.
RANGES = {**{k.id: k.ranges for k in effect_types() if k.ranges}, "small_drift": SMALL_DRIFT}


# --------------------------------------------------------------------------------------------------------------
# rigs
# --------------------------------------------------------------------------------------------------------------
def refine_rig(rig, factor: int = 2):
    """The same rig with every element split into ``factor`` equal elements.

    Node n becomes node factor (n - 1) + 1 (same position): bearings, disks and effects with a ``node`` keep their
    place (so does a second node ``node_b``); a breathing crack over element e moves to element factor (e - 1) + 1,
    the first sub-element (the crack then spans 1/factor of the original element, deliberately); a crack shorter
    than its element (``length`` < 1) moves to the sub-element holding its centre, its length and position
    rescaled (clipped to that sub-element).
    """
    if isinstance(factor, bool) or not isinstance(factor, int) or factor < 1:
        raise AnalysisError(f"factor: expected an integer >= 1, got {factor!r}")
    if factor == 1:
        return rig
    doc = rig_to_dict(rig)
    y = list(rig.node_positions)
    ny = [y[0]]
    for a, b in zip(y[:-1], y[1:]):
        ny += [a + (b - a) * k / factor for k in range(1, factor)] + [b]
    doc["mesh"] = {"node_positions": ny}

    def mapn(n):
        return factor * (n - 1) + 1

    for group in ("bearings", "disks"):
        for d in doc.get(group, {}).values():
            d["node"] = mapn(d["node"])
    for e in doc.get("effects", {}).values():
        for k in ("node", "node_b"):
            if k in e:
                e[k] = mapn(e[k])
        if "element" in e:
            ln = e.get("length", 1.0)
            if ln >= 1.0:
                e["element"] = factor * (e["element"] - 1) + 1
            else:   # a crack shorter than the element: the sub-element holding its centre
                x = e.get("position", 0.5) * factor
                k = min(int(x), factor - 1)
                e["element"] = factor * (e["element"] - 1) + 1 + k
                e["length"] = min(1.0, ln * factor)
                e["position"] = min(max(x - k, 0.0), 1.0)
    return rig_from_dict(doc, source=rig.source)


def with_effect(rig, table: dict | None, key: str = "hidden"):
    """``rig`` with the effect ``table`` (``{"type": ..., fields}``) added as ``[effects.<key>]``."""
    if table is None:
        return rig
    doc = rig_to_dict(rig)
    doc.setdefault("effects", {})[key] = dict(table)
    return rig_from_dict(doc, source=rig.source)


def truth_rig(baseline, case: dict, factor: int = 2):
    """The refined truth rig of a case: refine_rig(baseline.with_params(values) + effect table, factor). A case
    with ``effect_tables`` (a list) holds several effects at once: ``[effects.hidden]``, ``[effects.hidden2]``..."""
    r = baseline.with_params(dict(case.get("values") or {}))
    for i, table in enumerate(case.get("effect_tables") or [case.get("effect_table")]):
        r = with_effect(r, table, key="hidden" if i == 0 else f"hidden{i + 1}")
    return refine_rig(r, factor)


# --------------------------------------------------------------------------------------------------------------
# hidden truths
# --------------------------------------------------------------------------------------------------------------
def _static_w(baseline, node):
    m = build_model(baseline)
    return float(static(m).displacement[m.dof(node, "w")])


def draw_case(effect_id: str, rng, baseline) -> dict:
    """A hidden truth: ``{"effect", "values", "effect_table", "drift"}``.

    ``values``: rig-vocabulary parameter changes (absolute values, e.g. ``{"bearing1.kzz": 1.9e5}``);
    ``effect_table``: the ``[effects.hidden]`` table (``type`` and fields, 33-element node/element numbers) or
    None; ``drift``: whether a drift was added to the effect (for ``parameter_drift``: always; ``none``: never).
    Ranges: :data:`RANGES` and the effect modules.
    """
    if effect_id not in registered_ids():
        raise AnalysisError(f"effect_id: expected one of {list(registered_ids())}, got {effect_id!r}")
    kind = effect_type(effect_id)
    values, table, drift = {}, None, False
    if kind.small_drift:
        drift = bool(rng.uniform() < 0.5)
        if drift:
            values = small_drift(rng, baseline)
    if kind.draw is not None:
        ctx = DrawContext(rng, baseline, baseline.with_params(values), kind.ranges, _static_w)
        more, table = kind.draw(ctx)
        values.update(more)
    if not kind.small_drift:
        drift = bool(values)
    return {"effect": effect_id, "values": {k: float(v) for k, v in values.items()}, "effect_table": table,
            "drift": drift}


# --------------------------------------------------------------------------------------------------------------
# sets
# --------------------------------------------------------------------------------------------------------------
def _inside(p: Path, folder: Path) -> bool:
    p, folder = p.resolve(), folder.resolve()
    return p == folder or folder in p.parents


def make_set(baseline, case: dict, out_dir, *, seed: int, noise: float = 0.01, speeds_rpm=DEFAULT_SPEEDS_RPM,
             n_freq: int = 400, f_max_hz: float = 250.0, dt: float = 2.5e-4, window=(10.0, 12.0), factor: int = 2,
             truth_file=None, reduction="auto") -> Path:
    """Write the measurement set of ``case`` to ``out_dir``; the truth to ``truth_file`` (outside ``out_dir``).

    Truth rig: :func:`truth_rig` (refined ``factor`` x). Records: ``frf_d2x``, ``frf_d2z`` and ``run_<rpm>`` per
    speed, by :func:`rotor_model.updating.synth.synth_records`. The set's rig is the 33-element ``baseline``
    (``baseline_rig.toml`` beside the records); nothing about the truth is written in ``out_dir``.

    ``reduction`` of the stepper: ``"auto"`` is 1500 Hz (error < 1e-8 of the signal RMS against full order for
    the linear rig, cubic bearing and flexible support, 9e-5 for the asymmetry; for a crack 3e-5 of its 2X
    and 7e-5 of its 3X since the stepper's Ritz basis holds the effects' load patterns - before that it missed
    ~45 % of the crack's 2X). Or a float [Hz] or None (full order).
    """
    out = Path(out_dir)
    if truth_file is not None and _inside(Path(truth_file), out):
        raise AnalysisError(f"truth_file: expected a path outside the set folder {str(out)!r} (the answer must not "
                            f"be in the set), got {str(truth_file)!r}")
    truth = truth_rig(baseline, case, factor)
    if reduction == "auto":
        reduction = 1500.0
    records = ("frf_d2x", "frf_d2z") + tuple(f"run_{int(r) if float(r).is_integer() else r}" for r in speeds_rpm)
    recs = synth_records(truth, records=records, noise=noise, seed=seed, f_max_hz=f_max_hz, n_freq=n_freq,
                         window=tuple(window), dt=dt, reduction=reduction)
    out.mkdir(parents=True, exist_ok=True)
    rig_file = (out / "baseline_rig.toml").resolve()
    save_rig(baseline, rig_file)
    write_measurement_set(MeasurementSet(description=f"synthetic measurement set: noise {noise:g}",
                                         records=tuple(recs)), out, rig=rig_file, overwrite=True)
    if truth_file is not None:
        tf = Path(truth_file)
        tf.parent.mkdir(parents=True, exist_ok=True)
        tf.write_text(json.dumps({
            "set": str(out.resolve()), "case": case, "seed": seed, "noise": noise, "factor": factor, "dt": dt,
            "window": list(window), "records": [r.id for r in recs],
            "truth_effects": {e.key: effect_to_dict(e) for e in truth.effects},
            "truth_values": {k: truth.get(k) for k in case.get("values", {})}}, indent=2))
    return out


def battery(effect_ids, n_per_effect: int, root, *, seed: int, baseline=None, reuse: bool = False, **kw) -> list:
    """``n_per_effect`` sets per effect id under ``root/sets/set_<k>``, truths in ``root/truth/set_<k>.json``.

    Deterministic in ``seed``. The set numbers are shuffled, so a folder name says nothing about its effect.
    With ``reuse``, a set already in ``root`` whose truth file holds the same case is kept. Keyword arguments go
    to :func:`make_set`. Returns ``[(set_dir, truth_path), ...]`` in set-number order.
    """
    from ..rig import default_rig
    baseline = default_rig() if baseline is None else baseline
    ids = [e for e in effect_ids for _ in range(int(n_per_effect))]
    for e in ids:
        if e not in registered_ids():
            raise AnalysisError(f"effect_ids: expected ids from {list(registered_ids())}, got {e!r}")
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(ids))
    root = Path(root)
    out = [None] * len(ids)
    for j, k in enumerate(order):          # j-th drawn case goes to set number k
        case_rng = np.random.default_rng([int(seed), j])
        case = draw_case(ids[j], case_rng, baseline)
        name = f"set_{int(k):03d}"
        sd, tp = root / "sets" / name, root / "truth" / f"{name}.json"
        set_seed = int(case_rng.integers(2 ** 31))
        if reuse and (sd / "measurement.json").is_file() and tp.is_file() and \
                json.loads(tp.read_text())["case"] == json.loads(json.dumps(case)):
            out[k] = (sd, tp)      # made before by the same seed (same case): keep it
            continue
        make_set(baseline, case, sd, seed=set_seed, truth_file=tp, **kw)
        out[k] = (sd, tp)
    return out


def evaluate_battery(pairs, *, workers: int = 1) -> list:
    """Diagnose every set of ``pairs`` (from :func:`battery`) and compare with its truth file (read only after the
    diagnosis). Returns one dict per set: set, truth, cause, held-out J (baseline, extended), seconds."""
    import time

    from ..updating.jobs import load_set
    from .engine import diagnose
    out = []
    for sd, tp in pairs:
        rig, _, mset = load_set(sd)
        t0 = time.perf_counter()
        d = diagnose(rig, mset, workers=workers)
        dt = time.perf_counter() - t0
        truth = json.loads(Path(tp).read_text())["case"]["effect"]
        res = {"set": str(sd), "truth": truth, "cause": d.cause, "seconds": dt,
               "J_baseline": d.J_held(d.baseline), "J_extended": d.J_held(d.extended),
               "explained": d.stats.get("explained"),
               "label": d.extended.label}
        out.append(res)
        logging.getLogger(__name__).info(
            f"{Path(sd).name}: truth {truth}, cause {d.cause} ({d.extended.label}), held-out J "
            f"{res['J_baseline']:.4g} -> {res['J_extended']:.4g}, {dt:.1f} s")
    return out


def confusion(results) -> tuple:
    """(ids, matrix) with matrix[i][j] = number of sets whose truth is ids[i] and reported cause ids[j]."""
    ids = list(registered_ids())
    M = [[0] * len(ids) for _ in ids]
    for r in results:
        M[ids.index(r["truth"])][ids.index(r["cause"])] += 1
    return ids, M


def confusion_text(results) -> str:
    ids, M = confusion(results)
    short = {e: e[:10] for e in ids}
    w = max(len(e) for e in ids)
    lines = ["truth \\ cause".ljust(w) + " " + " ".join(short[e].rjust(10) for e in ids)]
    for e, row in zip(ids, M):
        lines.append(e.ljust(w) + " " + " ".join(str(v).rjust(10) for v in row))
    n = len(results)
    ok = sum(r["truth"] == r["cause"] for r in results)
    lines.append(f"accuracy {ok}/{n} = {ok / max(n, 1):.1%}")
    return "\n".join(lines)
