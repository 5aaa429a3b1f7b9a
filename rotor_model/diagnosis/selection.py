"""Which model the records support (pipeline: engine fits -> **selection** -> report): the model-form tolerance
calibrated on the records, the likelihood-ratio admission in every fold, the held-out score, the Akaike
weights, and whether the chosen model explains the records (what is left where it does not).

Model-form tolerance. The comparison scale of a number is sqrt(sigma^2 + (rho |measured|)^2). rho is not fixed:
per record kind (FRF, run harmonics) it is the maximum-likelihood value of the model r ~ N(0, sigma^2 +
rho^2 |d|^2) for the residuals r the drift fit (the baseline's best fit without new physics) leaves on the
screening records (those no fold holds out), searched on a log grid between ``RHO_FLOOR`` (what a different
discretisation of the same physics leaves, see ``data``) and ``RHO_CAP``. Larger misfits are not absorbed:
they stay as residual for the extensions and for the ``explained`` statistic.

"Well above the noise" (``explained``: no cell of any record is; a held-out record as predicted by the fold fit
that left it out, the others in-sample): a cell - one channel of an FRF (2 x lines numbers) or one harmonic of a
run (2 x channels numbers) - is well above when its J exceeds max(3, chi^2_{n, 1 - 1e-3} / n): three times the
noise variance (an RMS departure of 1.7 sigma) and beyond the 99.9 % point of the mean square of n unit normal
numbers. The 3 is set on records of another code: on the clean sets of the ROSS battery (its baseline differs
from this one in shear coefficient and internal damping) the baseline leaves the drive-point FRF channel at its
first mode at J 2.2-2.5; the rubs leave their run harmonics at 5.7-300.
"""
from __future__ import annotations

import math

import numpy as np

#: false-alarm probability of the likelihood-ratio test that admits an extension (per extension and set)
SIGNIFICANCE = 1e-4
#: bounds of the calibrated model-form tolerance (relative to |measured|)
RHO_FLOOR = 3e-4
RHO_CAP = 3e-3
#: a cell's J is "well above the noise" beyond max(J_WELL_ABOVE, chi^2 quantile at 1 - CELL_P over n)
J_WELL_ABOVE = 3.0
CELL_P = 1e-3
#: a reference that already predicts the held-out records within the clean band (mean held-out J at most
#: ``J_CLEAN_MAX``, the upper end of what a clean set's baseline shows, docs/diagnosis.md) is extended only by a
#: model that removes at least ``SHARE_OF_EXCESS`` of what the reference leaves above the noise there; the same
#: share is asked of a second effect (engine, step 8)
J_CLEAN_MAX = 2.0
SHARE_OF_EXCESS = 0.5
#: confidence level of the places reported as fitting alike (the likelihood-ratio set of one location)
ALIKE_LEVEL = 0.95


# ---- the model-form tolerance --------------------------------------------------------------------------------
def calibrate_tolerance(P, fit, ids) -> dict:
    """Per record kind ("frf", "run"): the maximum-likelihood rho of r ~ N(0, sigma^2 + rho^2 |d|^2) for the
    residuals ``fit`` leaves on the records ``ids``, within [RHO_FLOOR, RHO_CAP]; with the J of those records at
    the floor and at rho (the statistics behind the choice)."""
    grid = np.geomspace(RHO_FLOOR, RHO_CAP, 161)
    out = {}
    for kind, items in (("frf", P.frfs), ("run", P.runs)):
        sel = [it for it in items if it.id in ids]
        if not sel:
            out[kind] = {"rho": RHO_FLOOR, "records": [], "J_at_floor": None, "J_at_rho": None}
            continue
        r2, s2, d2 = [], [], []
        for it in sel:
            r = fit.prediction[it.id] - it.data
            sig = it.sigma if kind == "frf" else it.std_compared
            r2.append(np.concatenate([r.real.ravel(), r.imag.ravel()]) ** 2)
            s2.append(np.tile(sig.ravel() ** 2, 2))
            d2.append(np.tile(np.abs(it.data).ravel() ** 2, 2))
        r2, s2, d2 = np.concatenate(r2), np.concatenate(s2), np.concatenate(d2)
        nll = [float(np.sum(np.log(s2 + g * g * d2) + r2 / (s2 + g * g * d2))) for g in grid]
        rho = float(grid[int(np.argmin(nll))])
        out[kind] = {"rho": rho, "records": [it.id for it in sel],
                     "J_at_floor": float(np.mean(r2 / (s2 + RHO_FLOOR ** 2 * d2))),
                     "J_at_rho": float(np.mean(r2 / (s2 + rho ** 2 * d2))),
                     "nll_drop": float(nll[0] - min(nll))}
    return out


# ---- admission and score ---------------------------------------------------------------------------------------
def significant(P, ref, ext, train=None) -> tuple:
    """Likelihood-ratio test of a nested extension on training records: (passes, delta chi^2, threshold).

    Under the null (the extension is not needed) the drop in chi^2 is chi^2-distributed with the number of added
    parameters; the threshold is its 1 - ``SIGNIFICANCE`` quantile."""
    train = P.train if train is None else train
    drop = ref.total(train) - ext.total(train)
    thr = lr_threshold(ext.n_params - ref.n_params)
    return drop > thr, float(drop), thr


def lr_threshold(added: int) -> float:
    """The chi^2 drop a chance improvement with ``added`` more parameters (at least 1) stays below at
    p = ``SIGNIFICANCE``: the 1 - SIGNIFICANCE quantile of chi^2 with that many degrees of freedom."""
    return _chi2_quantile(1.0 - SIGNIFICANCE, max(int(added), 1))


def _chi2_quantile(q: float, dof: int) -> float:
    from scipy.stats import chi2 as chi2_dist
    return float(chi2_dist.ppf(q, dof))


def alike_threshold(level: float = ALIKE_LEVEL) -> float:
    """The ``level`` quantile of chi^2 with one degree of freedom (3.84 at 95 %)."""
    return _chi2_quantile(level, 1)


def alike(chi2_by_label: dict, level: float = ALIKE_LEVEL) -> list:
    """The candidates (of one effect, screened on the same records) whose chi^2 is within the ``level``
    quantile of chi^2 with one degree of freedom of the best one (3.84 at 95 %): the likelihood-ratio
    confidence set of the effect's place (and start). [(label, chi^2 above the best)], best first."""
    if not chi2_by_label:
        return []
    thr = alike_threshold(level)
    lo = min(chi2_by_label.values())
    return [(k, float(v - lo)) for k, v in sorted(chi2_by_label.items(), key=lambda kv: kv[1]) if v - lo <= thr]


def choose_place(chi2_by_label: dict, rank_by_label: dict, level: float = ALIKE_LEVEL) -> str:
    """The candidate (of one effect, screened on the same records) a screening names: among those that fit
    alike (:func:`alike`: within the ``level`` quantile of chi^2 with one degree of freedom of the best), the
    lowest ``rank_by_label`` (``Candidate.rank``: where the effect is expected first), the lower chi^2 among equal
    ranks. With every rank equal: the best chi^2."""
    near = [k for k, _ in alike(chi2_by_label, level)]
    return min(near, key=lambda k: (rank_by_label.get(k, 0), chi2_by_label[k]))


def held_out_drop(P, ref, ext) -> tuple:
    """(passes, drop, threshold): the drop of the held-out records' chi^2 (each predicted by the fold that left it
    out) from ``ref`` to ``ext`` against :func:`lr_threshold` of the added parameters; (True, None, None) without
    held-out records (nothing to test)."""
    if not P.held or not ref.cv or not ext.cv:
        return True, None, None
    drop = float(sum(ref.cv[k] - ext.cv[k] for k in ext.cv))
    thr = lr_threshold(ext.n_params - ref.n_params)
    return drop > thr, drop, thr


def significant_in_every_fold(P, ref, ext) -> tuple:
    """The test in every fold, each on its own training records with that fold's fits (no held-out record
    enters): passes only if it passes in all; the numbers are those of the fold with the smallest margin."""
    rf, ef = ref.folds or (ref,), ext.folds or (ext,)
    if len(rf) != len(P.folds) or len(ef) != len(P.folds):
        return significant(P, ref, ext)
    res = [significant(P, r, e, train) for r, e, (train, _) in zip(rf, ef, P.folds)]
    worst = min(res, key=lambda t: t[1] - t[2])
    return all(t[0] for t in res), worst[1], worst[2]


def held_score(P, f):
    """Sum over the held-out records of their J (mean square in noise units), each record predicted by the model
    fitted without it; every record counts once, whatever its size (an FRF has ~3000 numbers, a run's harmonics
    24: pooling them would let a small systematic FRF shift outweigh a run the model fails). Training records
    when nothing is held out."""
    if not P.held:
        return float(sum(f.chi2[i] / P.n_data[i] for i in P.train))
    return float(sum(v / P.n_data[k] for k, v in f.cv.items()))


def mean_size(P):
    ids = P.held or P.train
    return sum(P.n_data[i] for i in ids) / len(ids)


def excess_over_noise(score: float, n_held: int) -> float:
    """What a model leaves above the noise on ``n_held`` held-out records: its held-out score (a sum of J over
    the records) minus one per record (J = 1 is the noise), at least 0."""
    return max(score - n_held, 0.0)


def removed_share(ref_score: float, score: float, n_held: int):
    """The share of the reference's excess over the noise (:func:`excess_over_noise`) that the extension removes
    on the held-out records; None when the reference has none (at or below the noise everywhere)."""
    ex = excess_over_noise(ref_score, n_held)
    return None if ex <= 0.0 else (ref_score - score) / ex


def worth_naming(ref_score: float, score: float, n_held: int) -> bool:
    """The practical test beside the likelihood-ratio one: a reference whose mean held-out J is above
    ``J_CLEAN_MAX`` may be extended by any better model; one already within the clean band only by a model that
    removes at least ``SHARE_OF_EXCESS`` of what it leaves above the noise. A model-form difference that the
    rig's own parameters soak up in part (the ROSS battery's clean ross_029: a bearing damping x2.6 takes the
    baseline's mean held-out J from 1.42 to 1.29, 31 % of its excess) is no cause to report."""
    if n_held <= 0 or ref_score / n_held > J_CLEAN_MAX:
        return True
    share = removed_share(ref_score, score, n_held)
    return share is None or share >= SHARE_OF_EXCESS


def practical_reference(h: dict, k: str) -> float:
    """The held-out score the practical test (:func:`worth_naming`) compares model ``k`` with, from the held-out
    scores ``h`` by model: the baseline's for the drift fit, the better of the baseline's and the drift fit's for
    an effect."""
    return h["none"] if k == "parameter_drift" else min(h["none"], h["parameter_drift"])


def accepted(P, base, drift, fits):
    """Models that improve on their reference beyond the noise: significant on the training records of every
    fold (likelihood ratio), better on the held-out records (cross-validated) and, where the reference already
    predicts them within the clean band, by a practical share (:func:`worth_naming`). The baseline is always a
    candidate."""
    acc = {"none": base}
    n = len(P.held or P.train)
    h = {k: held_score(P, f) for k, f in (("none", base), ("parameter_drift", drift), *fits.items())}
    ok, _, _ = significant_in_every_fold(P, base, drift)
    if ok and h["parameter_drift"] < h["none"] and worth_naming(h["none"], h["parameter_drift"], n):
        acc["parameter_drift"] = drift
    for e, f in fits.items():
        ok, _, _ = significant_in_every_fold(P, drift, f)
        ref = practical_reference(h, e)
        if ok and h[e] < ref and worth_naming(ref, h[e], n):
            acc[e] = f
    return acc


# ---- explained or not ----------------------------------------------------------------------------------------
def cell_threshold(n):
    """The J beyond which a cell of n numbers is well above the noise (module docstring)."""
    return max(J_WELL_ABOVE, _chi2_quantile(1.0 - CELL_P, n) / n)


def cells(P, f, ids, *, held_fits=None):
    """Per record of ``ids``: J per cell (FRF channel or run harmonic), its threshold and whether it is well
    above the noise. A held-out record is predicted by the fold fit that left it out (``f.folds``)."""
    out = {}
    fold_of = {h: k for k, (_, held) in enumerate(P.folds) for h in held}
    for rid in ids:
        it = P.items[rid]
        src = f
        if rid in P.held and f.folds and rid in fold_of:
            src = f.folds[fold_of[rid]]
        pred = src.prediction[rid] if src.prediction is not None else None
        if pred is None:
            continue
        z = np.abs(pred - it.data) ** 2 / P.scale[rid] ** 2        # (n_ch, n) re^2 + im^2 per number pair
        rows = []
        if rid in {x.id for x in P.frfs}:
            for c, name in enumerate(it.names):
                n = 2 * z.shape[1]
                J = float(z[c].sum() / n)
                k = int(np.argmax(z[c]))
                rows.append({"cell": name, "J": J, "threshold": cell_threshold(n), "peak_hz": float(it.f[k]),
                             "peak_sigma": float(np.sqrt(z[c, k] / 2))})
        else:
            for h in range(z.shape[1]):
                n = 2 * z.shape[0]
                J = float(z[:, h].sum() / n)
                c = int(np.argmax(z[:, h]))
                rows.append({"cell": f"{h + 1}X", "J": J, "threshold": cell_threshold(n),
                             "worst_channel": it.names[c], "speed_rpm": it.speed_rpm})
        for r in rows:
            r["well_above"] = r["J"] > r["threshold"]
            r["held_out"] = rid in P.held
        out[rid] = rows
    return out


def left_over(cellmap):
    """The cells well above the noise (what a model leaves unexplained), largest J first."""
    out = []
    for rid, rows in cellmap.items():
        out += [{"record": rid, **r} for r in rows if r["well_above"]]
    return sorted(out, key=lambda r: -r["J"])


# ---- findings ---------------------------------------------------------------------------------------------------
def findings(P, models, score, screening, ids, acc, screen_refs):
    """Ranked findings: the admitted models by Akaike weight exp(-(score - best) n/2) (n the mean held-out record
    size: the score in chi^2 units), normalised over the admitted; then the models that were not admitted
    (weight 0: not significant, or no better on the held-out records), then the screened-only effects (their
    test against the drift subset frozen at the baseline, on the screening records)."""
    best = min(score[k] for k in acc)
    nbar = mean_size(P)
    w = {k: (math.exp(max(-0.5 * (s - best) * nbar, -700.0)) if k in acc else 0.0) for k, s in score.items()}
    tot = sum(w.values())
    out = []
    nh = len(P.held or P.train)
    h = {k: held_score(P, f) for k, f in models.items()}
    for k, f in models.items():
        entry = {"effect": k, "score": w[k] / tot, "label": f.label, "n_params": f.n_params,
                 "selection_score": score[k], "J_train": _J(P, f, P.train), "J_held_out": held_score(P, f) / nh,
                 "fit": f, "admitted": k in acc}
        if k != "none":
            ref = models["none"] if k == "parameter_drift" else models["parameter_drift"]
            ok, drop, thr = significant_in_every_fold(P, ref, f)
            h_ref, h_k = practical_reference(h, k), h[k]
            entry.update(reference="baseline" if k == "parameter_drift" else "drift-only fit",
                         J_ref_train=_J(P, ref, P.train), J_ref_held_out=held_score(P, ref) / nh,
                         lr={"significant": ok, "chi2_drop": drop, "threshold": thr,
                             "added_parameters": max(f.n_params - ref.n_params, 1)},
                         practical={"reference_J_held_out": h_ref / nh,
                                    "share_removed": removed_share(h_ref, h_k, nh),
                                    "required_share": SHARE_OF_EXCESS if h_ref / nh <= J_CLEAN_MAX else None,
                                    "passes": worth_naming(h_ref, h_k, nh)})
        out.append(entry)
    base_s = screen_refs
    for e, (s, n) in screening.items():
        if e in models:
            continue
        ok, drop, thr = significant(P, base_s, s, P.screen)
        out.append({"effect": e, "score": 0.0, "label": s.label, "n_params": s.n_params,
                    "selection_score": None, "J_train": _J(P, s, P.screen), "J_held_out": None, "fit": s,
                    "screened_only": True, "n_candidates": n, "reference": "baseline",
                    "J_ref_train": _J(P, base_s, P.screen),
                    "lr": {"significant": ok, "chi2_drop": drop, "threshold": thr,
                           "added_parameters": max(s.n_params - base_s.n_params, 1)}})
    out.sort(key=lambda d: (-d["score"], not d.get("admitted", False), d["selection_score"] is None,
                            d["selection_score"] if d["selection_score"] is not None else d["J_train"]))
    return out


def _J(P, fit, ids):
    if not ids:
        return float("nan")
    return fit.total(ids) / sum(P.n_data[i] for i in ids)
