"""``onboard-rotor diagnose SET_DIR --out DIR`` (pipeline: diagnosis engine -> **job** -> CLI): run the engine on a
measurement set, write ``report.json`` (format "rotor-diagnosis/2": /1 plus ``explained``, ``left``, the extended model's held-out J,
the calibrated model-form tolerance, each run's estimated speed and each FRF's noise model), ``report.md``, ``extended_rig.toml`` and the
figures (FRF overlays and residuals, orbits, residual spectra with the harmonics of the rotation marked).

Residuals are in noise units everywhere (J = mean square of (model - measured) / scale per record; 1 = the
noise level; scale = sqrt(sigma^2 + (model_tolerance |measured|)^2), see ``data``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import io_results as io
from ..effects import effect_ids, effect_type
from ..report import JobOutput
from ..rig import save_rig
from .candidates import KEY, PAIR_KEY, views
from .engine import diagnose
from .extended import effect_parameters, extended_rig, unbalance_values
from .selection import CELL_P, J_WELL_ABOVE, alike_threshold

FORMAT = "rotor-diagnosis/2"
GAIN_METRIC = ("mean over the held-out records of J, the mean square of (model - measured)/scale over the record's "
               "numbers (FRF real and imaginary parts per line and channel; 1X..3X harmonic amplitudes of a run); "
               "1 = the noise level. Each held-out record is predicted by the model fitted without it (one fold "
               "per held-out record).")

# ---- residual characterisation -------------------------------------------------------------------------------
def characterise(P, fit) -> dict:
    """Where and how a model's residual departs from the noise, per record (for the report and evidence)."""
    out = {}
    for it in P.frfs:
        pred = fit.prediction[it.id]
        r = np.abs(pred - it.data) / P.scale[it.id]
        k = np.unravel_index(int(np.argmax(r)), r.shape)
        cross = [i for i, n in enumerate(it.names) if n[-1] != it.direction]
        d = {"kind": "frf", "J": _J_rec(P, it.id, pred),
             "max_sigma": float(r[k]), "at_hz": float(it.f[k[1]]), "channel": it.names[k[0]]}
        d["bands"] = _bands(it.f, r)
        if cross:
            lev = np.sqrt(np.mean((np.abs(it.data[cross]) / it.sigma[cross]) ** 2))
            d["cross_channels_rms_sigma"] = float(lev)
            d["cross_channels_model_rms_sigma"] = float(np.sqrt(np.mean((np.abs(pred[cross])
                                                                        / it.sigma[cross]) ** 2)))
        d["peaks_measured_hz"] = _peaks(it.f, np.abs(it.data[[i for i in range(len(it.names)) if i not in cross]
                                                         or [0]]).max(axis=0))
        d["peaks_model_hz"] = _peaks(it.f, np.abs(pred[[i for i in range(len(it.names)) if i not in cross]
                                                  or [0]]).max(axis=0))
        out[it.id] = d
    for it in P.runs:
        pred = fit.prediction[it.id]
        dev = np.abs(pred - it.data) / P.scale[it.id]                     # (n_ch, N) in noise units
        amp = np.abs(it.data) / it.std_compared
        d = {"kind": "run", "speed_rpm": it.speed_rpm, "J": _J_rec(P, it.id, pred),
             "harmonic_departure_sigma": {f"{n + 1}X": {ch: float(dev[c, n]) for c, ch in enumerate(it.names)}
                                          for n in range(it.harmonics)},
             "measured_harmonic_sigma": {f"{n + 1}X": float(amp[:, n].max()) for n in range(it.harmonics)},
             "non_synchronous_rms_over_sigma": float(np.sqrt(np.mean(it.residual ** 2)) / it.sigma_t)}
        f, spec = _spectrum(it.t, it.residual, it.sigma_t)
        w = spec.max(axis=0)
        k = int(np.argmax(w[1:])) + 1
        d["largest_non_synchronous_peak"] = {"hz": float(f[k]), "order": float(f[k] / (it.speed / (2 * np.pi))),
                                             "sigma": float(w[k])}
        out[it.id] = d
    return out


def _J_rec(P, rid, pred):
    r = (pred - P.items[rid].data) / P.scale[rid]
    return float(np.mean(np.concatenate([r.real.ravel(), r.imag.ravel()]) ** 2))


def _bands(f, r, edges=(0, 20, 40, 80, 160, 1e9)):
    out = {}
    for a, b in zip(edges[:-1], edges[1:]):
        m = (f >= a) & (f < b)
        if m.any():
            out[f"{a:g}-{b:g} Hz" if b < 1e8 else f">= {a:g} Hz"] = float(np.sqrt(np.mean(r[:, m] ** 2)))
    return out


def _peaks(f, mag, n=6):
    """Frequencies of the largest local maxima of |H| (prominent peaks)."""
    i = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    i = i[np.argsort(mag[i])[::-1][:n]]
    return sorted(float(f[k]) for k in i if mag[k] > 0.05 * mag.max())


def _spectrum(t, y, sigma):
    """One-sided amplitude spectrum (Hann window, amplitude-corrected) of the rows of y, in units of the noise
    amplitude a white noise of std sigma leaves per line (so that noise is ~1)."""
    n = t.size
    w = np.hanning(n)
    Y = np.fft.rfft(y * w, axis=1) * 2 / w.sum()
    f = np.fft.rfftfreq(n, float(np.median(np.diff(t))))
    noise = sigma * 2 * np.sqrt(np.sum(w ** 2)) / w.sum()
    return f, np.abs(Y).T / noise


# ---- evidence -------------------------------------------------------------------------------------------------
def _evidence(P, d, entry, char_base):
    e = entry["effect"]
    if e == "none":
        return (f"the baseline as given leaves J = {entry['J_train']:.4g} on the training records and "
                f"{entry['J_held_out']:.4g} on the held-out records (1 = noise); "
                + ("no extension improves the held-out prediction beyond the noise" if d.cause == "none"
                   else "an extension explains the data better (see above)"))
    if "lr" not in entry:
        return "not examined"
    lr = entry["lr"]
    txt = (f"fit on the training records: J {entry['J_ref_train']:.4g} ({entry['reference']}) -> "
           f"{entry['J_train']:.4g}; chi^2 drop {lr['chi2_drop']:.1f} against {lr['threshold']:.1f}, the level a "
           f"chance improvement with {lr['added_parameters']} more parameter(s) stays below at p = 1e-4 "
           f"({'significant' if lr['significant'] else 'not significant'})")
    if entry.get("screened_only"):
        txt += (f"; screened over {entry['n_candidates']} location/start candidates with the drift subset frozen, "
                f"not among the leading effects")
        return txt
    if P.held:
        txt += f"; held-out J {entry['J_ref_held_out']:.4g} -> {entry['J_held_out']:.4g}"
        if not entry.get("admitted", True):
            pr = entry.get("practical") or {}
            if not lr["significant"]:
                why = "not significant on the training records"
            elif pr.get("passes", True) or (pr.get("share_removed") or 0.0) <= 0.0:
                why = "no better prediction of the held-out records"
            else:
                why = (f"the reference already predicts the held-out records within the clean band (mean J "
                       f"{pr['reference_J_held_out']:.3g}), and this removes {pr['share_removed']:.0%} of what it "
                       f"leaves above the noise there, less than the {pr['required_share']:.0%} asked")
            txt += " - not admitted: " + why
    kind = effect_type(e)
    if kind.signature:
        txt += f". Signature sought: {kind.signature}"
        txt += _signature_numbers(P, kind, char_base)
    return txt


def _cross_frf(P, cb):
    out = []
    for it in P.frfs:
        c = cb[it.id]
        if "cross_channels_rms_sigma" in c:
            out.append(f"cross FRFs of {it.id}: {c['cross_channels_rms_sigma']:.3g} sigma RMS measured "
                       f"(noise alone: 1.41), {c['cross_channels_model_rms_sigma']:.3g} predicted by the baseline")
    return out


def _frf_peaks(P, cb):
    out = []
    for it in P.frfs:
        c = cb[it.id]
        out.append(f"{it.id}: peaks measured at {', '.join(f'{x:.1f}' for x in c['peaks_measured_hz'])} Hz, "
                   f"baseline at {', '.join(f'{x:.1f}' for x in c['peaks_model_hz'])} Hz; largest residual "
                   f"{c['max_sigma']:.3g} sigma at {c['at_hz']:.1f} Hz ({c['channel']})")
    return out


def _harmonics_2x3x(P, cb):
    out = []
    for it in P.runs:
        c = cb[it.id]
        out.append(f"{it.id}: measured 2X {c['measured_harmonic_sigma']['2X']:.3g} sigma, 3X "
                   f"{c['measured_harmonic_sigma']['3X']:.3g} sigma of their estimation noise (the baseline has "
                   f"none)")
    return out


def _departure_1x(P, cb):
    out = []
    for it in P.runs:
        dev = max(cb[it.id]["harmonic_departure_sigma"]["1X"].values())
        out.append(f"{it.id}: 1X departs from the baseline by up to {dev:.3g} noise units")
    return out


#: the measured quantities an effect's signature can point to (``EffectType.evidence`` names them), in the order
#: the report quotes them; each gives its sentences from the baseline's residual characterisation
EVIDENCE = {"cross_frf": _cross_frf, "frf_peaks": _frf_peaks, "harmonics_2x3x": _harmonics_2x3x,
            "departure_1x": _departure_1x}


def _signature_numbers(P, kind, cb):
    """The measured quantities behind an effect's signature (baseline residual, noise units)."""
    unknown = set(kind.evidence) - set(EVIDENCE)
    if unknown:
        raise ValueError(f"{kind.id}.evidence: expected tags among {list(EVIDENCE)}, got {sorted(unknown)}")
    bits = [b for tag, fn in EVIDENCE.items() if tag in kind.evidence for b in fn(P, cb)]
    return ("; measured: " + "; ".join(bits)) if bits else ""


# ---- the document -----------------------------------------------------------------------------------------------
def document(d, rig, *, set_dir=None, rig_file="extended_rig.toml") -> dict:
    P = d.problem
    char_base = characterise(P, d.baseline)
    ext = d.extended
    char_ext = characterise(P, ext)
    findings = []
    for entry in d.findings:
        e, f = entry["effect"], entry["fit"]
        if e == "none":
            params = {}
        elif e == "parameter_drift":
            params = _drift_parameters(f, rig)
        else:
            params = effect_parameters(f, rig)
            params["drift"] = _drift_parameters(f, rig)
        findings.append({"effect": e, "score": float(entry["score"]), "evidence": _evidence(P, d, entry, char_base),
                         "parameters": params, "label": entry["label"], "n_params": entry["n_params"],
                         "J_train": entry["J_train"], "J_held_out": entry["J_held_out"],
                         "selection_score": entry["selection_score"], "admitted": entry.get("admitted", False),
                         **({"practical": entry["practical"]} if "practical" in entry else {}),
                         **({"alike": d.stats["alike"][e]} if e in d.stats.get("alike", {}) else {})})
    # every effect id appears once (effects the engine was not asked to look for are listed as such)
    seen = {f["effect"] for f in findings}
    for e in effect_ids():
        if e not in seen:
            findings.append({"effect": e, "score": 0.0, "evidence": "not examined (not in the effects asked for)",
                             "parameters": {}})
    held = list(P.held)
    ext_params = {} if d.cause == "none" else (_drift_parameters(ext, rig) if d.cause == "parameter_drift"
                                               else effect_parameters(views(ext)[0], rig))
    # every effect named, with its fitted location and size (two when a pair is named, step 8 of the engine)
    causes = [{"effect": d.cause, "parameters": ext_params}]
    if d.pair is not None:
        second = views(ext)[1]
        causes.append({"effect": second.effect, "parameters": effect_parameters(second, rig)})
    doc = {
        "format": FORMAT,
        "set": None if set_dir is None else str(set_dir),
        "cause": d.cause,
        "causes": causes,
        "explained": bool(d.stats["explained"]),
        "left": d.stats["left"],
        "findings": findings,
        "baseline": {"residual": {k: v["J"] for k, v in char_base.items()},
                     "where": char_base},
        "extended_model": {"effect": d.cause, "effects": list(d.causes), "label": ext.label,
                           "parameters": ext_params,
                           "rig_file": rig_file, "residual": {k: v["J"] for k, v in char_ext.items()},
                           "J_held_out": d.stats["J_held_out_extended"],
                           "held_out_cells": d.stats["held_out_cells"],
                           "where": char_ext},
        "gain": {"metric": GAIN_METRIC if held else GAIN_METRIC.replace("held-out", "training") +
                 " (nothing could be held out: too few records)",
                 "baseline": d.J_held(d.baseline), "extended": d.J_held(ext),
                 "held_out_records": held},
        "records": {k: {"kind": "frf" if k in {i.id for i in P.frfs} else "run",
                        "use": "held out" if k in held else "training", "n_numbers": P.n_data[k],
                        "noise": float(P.items[k].sigma_level if hasattr(P.items[k], "sigma") else P.items[k].sigma_t),
                        **({"noise_model": P.items[k].noise_summary()} if hasattr(P.items[k], "noise_summary")
                           else {"speed": P.items[k].speed_summary(),
                                 "non_synchronous_tones": [tn.as_dict(P.items[k].names)
                                                           for tn in P.items[k].tones]})}
                    for k in P.items},
        "skipped_records": [{"id": i, "reason": r} for i, r in P.skipped],
        "probe_runout": _runout(d, ext),
        "two_effects": d.stats.get("two_effects") or {"tried": [], "decision": "not tried (the cause is none or "
                                                      "a drift, or it explains the records and no other leading "
                                                      "effect was admitted on its own)"},
        "method": {"selection": d.stats["selection_on"], "penalty_per_parameter": 2.0,
                   "significance": "likelihood-ratio test at p = 1e-4 on the training records",
                   "model_tolerance": dict(P.rho), "tolerance_calibration": d.stats["tolerance_calibration"],
                   "screening_records": d.stats["screening_records"],
                   "effects_not_searched": d.stats.get("skipped_effects") or {},
                   "well_above_noise": ("a cell (FRF channel, run harmonic) of n numbers whose J exceeds "
                                        f"max({J_WELL_ABOVE:g}, chi2_(n, {1 - CELL_P:g}) / n)"),
                   "harmonics_compared": P.runs[0].harmonics if P.runs else None},
        "stats": {"seconds": d.stats["seconds"], "screening_s": d.stats["screening_s"],
                  "joint_s": d.stats["joint_s"], "evaluations": d.stats["evaluations"]},
    }
    return doc


def _runout(d, fit):
    """The runout nuisance: its test and, when on, the vectors fitted with the extended model, per station and
    harmonic as the z probe reads them, y_z = A cos(n phi + phase) (A [m], phase [deg], phi the rotor angle from
    the keyphasor; the x probe reads the same track a quarter turn later, y_x = A cos(n (phi - 90 deg) +
    phase))."""
    out = {"test": d.stats.get("runout_test")}
    if d.problem is not None and d.problem.runout:
        fitted = {}
        for k, v in fit.coefficients.items():
            if k.startswith("runout."):
                _, st, n = k.split(".")
                fitted.setdefault(st, {})[n] = {"amplitude_m": float(abs(v)),
                                                "phase_deg": float(np.degrees(np.angle(v)) % 360.0)}
        out["fitted"] = fitted
    return out


def _drift_parameters(f, rig):
    own = {p.name for p in f.candidate.params} if f.candidate is not None else set()
    out = {}
    for k, v in f.values.items():
        if k.startswith(KEY) or k.startswith(PAIR_KEY) or k in own:
            continue
        try:
            out[k] = {"value": float(v), "baseline": float(rig.get(k))}
        except Exception:       # pragma: no cover - a vocabulary name the rig cannot read back
            out[k] = {"value": float(v)}
    for k, v in unbalance_values(f.coefficients, rig).items():
        out[k] = {"value": v, "baseline": float(rig.get(k))}
    return out


# ---- views for figures ------------------------------------------------------------------------------------------
def _reconstruct(it, Y):
    """Time signal of harmonic amplitudes Y (n_ch, N) on the record's samples, with the measured mean."""
    n = np.arange(1, Y.shape[1] + 1)
    E = np.exp(1j * it.speed * np.outer(n, it.t))
    y = np.real(Y @ E)
    return y + (it.y - y).mean(axis=1, keepdims=True)


def figures(d, out: Path) -> list:
    from .. import plotting as pl
    P = d.problem
    files = []
    ext = d.extended
    labels = ("measured", "baseline", f"extended ({d.cause})")
    for it in P.frfs:
        meas = dict(zip(it.names, it.data))
        b = dict(zip(it.names, d.baseline.prediction[it.id]))
        e = dict(zip(it.names, ext.prediction[it.id]))
        files.append(pl.save(pl.update_frf_figure(it.f, meas, b, e, labels=labels,
                                                  title=f"{it.id}: measured vs simulated"), out / f"frf_{it.id}.png"))
        res = {lab: dict(zip(it.names, np.abs(fit.prediction[it.id] - it.data) / P.scale[it.id]))
               for lab, fit in (("baseline", d.baseline), (labels[2], ext))}
        files.append(pl.save(pl.frf_residual_figure(it.f, res, title=f"{it.id}: residual in noise units"),
                             out / f"frf_residual_{it.id}.png"))
    for it in P.runs:
        rev = 2 * np.pi / it.speed
        k = it.t <= it.t[0] + 3 * rev
        yb, ye = _reconstruct(it, d.baseline.prediction[it.id]), _reconstruct(it, ext.prediction[it.id])
        meas = {n: it.y[i][k] for i, n in enumerate(it.names)}
        b = {n: yb[i][k] for i, n in enumerate(it.names)}
        e = {n: ye[i][k] for i, n in enumerate(it.names)}
        pairs = {}
        for n in it.names:
            if n.endswith("x") and n[:-1] + "z" in it.names:
                pairs[n[:-1]] = (n, n[:-1] + "z")
        if pairs:
            files.append(pl.save(pl.update_orbit_figure(meas, b, e, pairs, labels=labels,
                                                        title=f"{it.id}: orbits over 3 revolutions"),
                                 out / f"orbit_{it.id}.png"))
        spectra = {}
        for lab, y in (("baseline", yb), (labels[2], ye)):
            f, S = _spectrum(it.t, it.y - y, it.sigma_t)
            spectra[lab] = {n: S[:, i] for i, n in enumerate(it.names)}
        files.append(pl.save(pl.residual_spectrum_figure(f, spectra, it.speed / (2 * np.pi),
                                                         title=f"{it.id}: spectrum of measured - simulated"),
                             out / f"spectrum_{it.id}.png"))
    return files


# ---- markdown -----------------------------------------------------------------------------------------------------
def report_md(doc, figs=()) -> str:
    named = " + ".join(c["effect"] for c in doc.get("causes") or [{"effect": doc["cause"]}])
    L = [f"# Discrepancy diagnosis: cause `{named}`", ""]
    g = doc["gain"]
    L.append(f"Set: `{doc['set']}`. Cause: **{named}**. Held-out records: "
             f"{', '.join(g['held_out_records']) or 'none'}. Gain ({'held-out' if g['held_out_records'] else 'training'}"
             f" J, 1 = noise): baseline {g['baseline']:.4g} -> extended {g['extended']:.4g}.")
    L.append("")
    if not doc["explained"]:
        L.append(f"**Not explained**: even the best model (`{named}`, the nearest, not a diagnosis) leaves "
                 f"records well above the noise ({doc['method']['well_above_noise']}; a held-out record as predicted "
                 f"by the fit that did not see it). What is left:")
        L.append("")
        L += ["| record | held out | cell | J | threshold | where |", "|---|---|---|---|---|---|"]
        for c in doc["left"]:
            where = (f"largest {c['peak_sigma']:.3g} sigma at {c['peak_hz']:.1f} Hz" if "peak_hz" in c
                     else f"{c['speed_rpm']:g} rpm, worst channel {c['worst_channel']}")
            L.append(f"| {c['record']} | {'yes' if c.get('held_out') else 'no'} | {c['cell']} | {c['J']:.3g} | "
                     f"{c['threshold']:.3g} | {where} |")
        L.append("")
    L.append(f"Metric: {g['metric']}")
    L.append("")
    em = doc["extended_model"]
    L += ["## Extended model", "", f"`{em['label']}` written to `{em['rig_file']}`.", ""]
    if em["parameters"]:
        L.append("```")
        L += _flat(em["parameters"])
        L.append("```")
        L.append("")
    for c in (doc.get("causes") or [])[1:]:
        L += [f"Second effect, fitted at once: **{c['effect']}**", "", "```"] + _flat(c["parameters"]) + ["```", ""]
    two = doc.get("two_effects") or {}
    if two.get("tried"):
        L += ["Two effects at once (named when the pair is significant against each of its effects alone, "
              "likelihood ratio in every fold, and removes the required share of what the single effect leaves "
              "above the noise on the held-out records; the held-out chi^2 drop is shown, not a gate): "
              + two["decision"], "",
              "| pair | held-out J | score | single's score | LR vs first | LR vs second | share enough | "
              "held-out drop | named |", "|---|---|---|---|---|---|---|---|---|"]
        for r in two["tried"]:
            yn = {k: "yes" if r[k]["significant"] else "no" for k in ("lr_vs_first", "lr_vs_second", "held_out_drop")}
            L.append(f"| {r['label']} | {r['J_held_out']:.3g} | {r['score']:.4g} | {r['single_score']:.4g} | "
                     f"{yn['lr_vs_first']} | {yn['lr_vs_second']} | "
                     f"{'yes' if r['share_of_excess']['enough'] else 'no'} | {yn['held_out_drop']} | "
                     f"{'yes' if r['named'] else 'no'} |")
        L.append("")
    L += ["## Findings (most likely first)", "",
          "| rank | effect | weight | J train | J held-out | parameters |", "|---|---|---|---|---|---|"]
    for i, f in enumerate(doc["findings"], 1):
        if "J_train" not in f:
            continue
        jh = f.get("J_held_out")
        L.append(f"| {i} | {f['effect']} | {f['score']:.3g} | {f['J_train']:.4g} | "
                 f"{'-' if jh is None else f'{jh:.4g}'} | {f.get('label', '')} |")
    L.append("")
    L += ["### Why the named cause explains the data and the others do not", ""]
    for f in doc["findings"]:
        L.append(f"- **{f['effect']}**: {f['evidence']}.")
        if len(f.get("alike") or ()) > 1:
            L.append(f"  Candidates that fit alike on the screening records (within {alike_threshold():.2f} in chi^2 of "
                     f"the best, the 95 % likelihood-ratio set): "
                     + "; ".join(f"{a['label']} (+{a['chi2_above_best']:.2g})" for a in f["alike"]) + ".")
    L.append("")
    L += ["## Records: where the baseline departs from the noise", "",
          "| record | use | J baseline | J extended | where |", "|---|---|---|---|---|"]
    for rid, r in doc["records"].items():
        wb = doc["baseline"]["where"][rid]
        we = doc["extended_model"]["where"][rid]
        if wb["kind"] == "frf":
            where = (f"max {wb['max_sigma']:.3g} sigma at {wb['at_hz']:.1f} Hz ({wb['channel']}); bands: " +
                     ", ".join(f"{k} {v:.2g}" for k, v in wb["bands"].items()))
        else:
            hd = wb["harmonic_departure_sigma"]
            where = "; ".join(f"{h}: up to {max(v.values()):.3g} sigma" for h, v in hd.items())
            ns = wb["largest_non_synchronous_peak"]
            where += (f"; non-synchronous residual {wb['non_synchronous_rms_over_sigma']:.3g} x noise RMS, largest "
                      f"peak {ns['sigma']:.3g} at {ns['hz']:.2f} Hz ({ns['order']:.2f}X)")
        L.append(f"| {rid} | {r['use']} | {wb['J']:.4g} | {we['J']:.4g} | {where} |")
    L.append("")
    L += ["## Noise and speed from the data", ""]
    for rid, r in doc["records"].items():
        if "noise_model" in r:
            nm = r["noise_model"]
            ch = "; ".join(f"{c}: " + ", ".join(f"{k} {v:.3g}" for k, v in x.items() if isinstance(v, float))
                           for c, x in (nm.get("channels") or {}).items())
            L.append(f"- {rid}: noise {nm['source']}, RMS sigma {nm['rms_sigma']:.3g}; {ch}")
        elif r.get("speed"):
            L.append(f"- {rid}: speed " + ", ".join(f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {v}"
                                                     for k, v in r["speed"].items()))
        if r.get("non_synchronous_tones"):
            L.append(f"- {rid}: non-synchronous tones fitted beside the harmonics: " + "; ".join(
                f"{tn['hz']:.3f} Hz ({tn['order']:.3f}X, {tn['lobes_from_harmonic']:.2f} lobes from the nearest "
                f"harmonic, up to {max(tn['amplitude_m'].values()):.3g} m, chi^2 drop {tn['chi2_drop']:.0f} "
                f"against {tn['threshold']:.0f})" for tn in r["non_synchronous_tones"]))
    L.append("")
    if doc["skipped_records"]:
        L += ["Skipped records: " + "; ".join(f"{s['id']} ({s['reason']})" for s in doc["skipped_records"]), ""]
    m = doc["method"]
    L += ["## Method", "",
          f"Selection on {m['selection']}: score = chi^2 + {m['penalty_per_parameter']:g} per fitted parameter; an "
          f"extension is admitted only if {m['significance']} and it improves the held-out chi^2. Residual scale: "
          f"noise and a model tolerance of " + ", ".join(f"{v:.3g} ({k})" for k, v in m["model_tolerance"].items())
          + " x |measured| (calibrated on the drift fit's residuals, see docs/diagnosis.md). "
          f"{doc['stats']['evaluations']} model evaluations in {doc['stats']['seconds']:.1f} s.", ""]
    if figs:
        L += ["## Figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in figs] + [""]
    return "\n".join(L)


def _flat(d, prefix=""):
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _flat(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k} = {v:.6g}" if isinstance(v, float) else f"{prefix}{k} = {v}")
    return out


def run_diagnose(set_dir, out, *, workers: int = 1, held_out=None, effects=None, figures_: bool = True,
                 model_tolerance=None, line_folds: bool = False) -> JobOutput:
    from ..updating.jobs import load_set
    rig, rig_path, mset = load_set(set_dir)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kw = {} if model_tolerance is None else {"model_tolerance": float(model_tolerance)}
    d = diagnose(rig, mset, held_out=held_out, effects=effects, workers=workers, line_folds=line_folds, **kw)
    files = [save_rig(extended_rig(d.extended, rig), out / "extended_rig.toml")]
    figs = figures(d, out) if figures_ else []
    doc = document(d, rig, set_dir=Path(set_dir).resolve())
    doc["figures"] = [Path(f).name for f in figs]
    doc["stats"]["workers"] = int(workers or 1)
    files.append(io.write_json(doc, out / "report.json"))
    (out / "report.md").write_text(report_md(doc, figs), encoding="utf-8")
    files.append(out / "report.md")
    return JobOutput(doc, tuple(files) + tuple(figs))
