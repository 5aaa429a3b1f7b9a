"""Discrepancy diagnosis: compare the baseline with the records, name the missing effect, fit the extended model and
measure its gain on held-out records (pipeline: measurements + rig -> data reduction -> forward -> **engine** ->
report).

Procedure (the choices and their reasons are in docs/diagnosis.md):

1. Reduce the records (``data``): FRFs at rest, runs to harmonics 1X..3X; split into folds, each holding out one
   record (default: the median-speed run, then the last FRF). The *screening records* are those no fold holds
   out: steps 3-5 see only them, so no held-out record influences a fold's screening, location or fit.
2. Baseline: the rig as given, its unbalances fitted (a nuisance, not a cause). J = mean square (1 = noise).
3. Drift: the drift subset (bearing stiffness and damping, unbalances) fitted on the screening records; the
   model-form tolerance calibrated on its residuals (``selection.calibrate_tolerance``), the drift refitted.
4. Screening: every candidate of every effect id (``candidates``: locations x starts) is fitted with the drift
   subset frozen at the baseline values (its own parameters, the unbalances and its linear loads free), on the
   screening records; per effect the best location is kept.
5. Joint fit: the best ``n_joint`` effects by screening gain are refitted together with the drift subset, in
   every fold on that fold's training records, from the screening's values.
6. Admission: a likelihood-ratio test (p = 1e-4) against the nested reference in every fold, and a better
   cross-validated prediction of the held-out records (each predicted by the fold fit that left it out).
7. Selection among the admitted: score = sum over held-out records of J + 2 x (fitted real parameters) / n
   (Akaike's penalty per number, n the mean held-out record size). The lowest score names the cause: ``none``
   if the baseline wins, ``parameter_drift`` if drift alone wins. ``explained``: the chosen model leaves no cell
   well above the noise (``selection``; held-out records as predicted by the fold that left them out). The chosen model is then refitted on every record. Findings are
   ranked by Akaike weight. Without held-out records the training records are used (the report says so).
8. Two effects at once: the chosen effect is refitted together with each other leading effect that was admitted
   on its own (each other leading effect when the chosen one leaves the records unexplained, or their held-out J
   above ``PAIR_J``) (``candidates.pair``: one structure; the second effect at the place it is screened at on top
   of the first, on the screening records, and at the place it was screened at alone when that differs), in every
   fold from starts no held-out record influenced. A pair is named
   when it is significant against each of its effects alone (likelihood ratio in every fold) and removes at
   least ``PAIR_SHARE`` of what the single effect leaves above the noise on the held-out records (selection
   score); the best such pair becomes the extended model.
"""
from __future__ import annotations

import copy
import logging

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from ..assembly import build_model
from ..effects import searched_ids
from ..errors import AnalysisError
from ..rig import rig_from_dict, rig_to_dict
from .candidates import Candidate, Param, candidates, drift_params, pair, pair_name
from .data import reduce_set, split_held_out, split_lines
from .extended import unbalance_values
from .forward import Forward, FrfSpec, RunSpec
from .selection import (RHO_FLOOR, SHARE_OF_EXCESS, SIGNIFICANCE, accepted, alike, calibrate_tolerance,  # noqa: F401
                        cells, choose_place, excess_over_noise, findings, held_out_drop, held_score, left_over, mean_size,
                        significant, significant_in_every_fold)

PENALTY_PER_PARAMETER = 2.0
#: least-squares budgets (iterations; each adds a finite-difference Jacobian): joint fits, screening fits
MAX_ITERATIONS = 30
SCREEN_ITERATIONS = 15
#: a chosen single effect is tried with a second one when it leaves the records unexplained or their mean held-out
#: J above this (the issue's "extended model explains the records" level)
PAIR_J = 2.0
#: a second effect must also remove at least this share of what the chosen effect leaves above the noise on the
#: held-out records (its selection score minus one per held-out record, the score at the noise level); the same
#: share the admission asks of a first extension whose reference is already within the clean band (selection)
PAIR_SHARE = SHARE_OF_EXCESS
#: ... and that excess must be more than this many standard deviations of the held-out J sum at the noise level
#: (engine.noise_spread): below it, the single effect is at the noise and there is nothing left to explain
PAIR_NOISE_SIGMAS = 2.0
#: when the chosen effect leaves the records unexplained, every other effect is screened on top of it and this
#: many of the best there are fitted with it as pairs (beside the leading effects admitted on their own). Three: on
#: top of rf_016's collar its cubic bearing ranks third (J 2.43 on the screening records, after a misalignment,
#: 1.67, and a crack, 2.24, whose 2X lines take the cubic's 2X there and fail on the held-out records); with two,
#: the pair was never tried, with three it is named (held-out J 7.2 -> 3.6)
N_PARTNERS = 3


def __getattr__(name):
    if name == "EFFECTS":       # the effects the engine looks for: every registered id but the two verdicts
        return searched_ids()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Gauss-Newton steps of the runs' rotor-angle offsets (with the linear coefficients); prior std of an offset [rad]
PHASE_STEPS = 4
PHASE_PRIOR_RAD = 0.5


def _phase_offset(data, model, scale, delta0, steps: int = PHASE_STEPS):
    """Rotor-angle offset delta [rad] of one run: Gauss-Newton steps from ``delta0`` on
    sum |(e^{i n delta} model_n - data_n) / scale|^2 + (delta / PHASE_PRIOR_RAD)^2 (the prior removes the one
    direction the data cannot fix when every run is free: a common rotation of all runs and the unbalances)."""
    n = np.arange(1, data.shape[1] + 1)[None]
    d = float(delta0)
    for _ in range(steps):
        e = np.exp(1j * n * d)
        r = ((e * model - data) / scale).ravel()
        j = ((1j * n * e * model) / scale).ravel()
        g = float(np.sum((np.conj(j) * r).real)) + d / PHASE_PRIOR_RAD ** 2
        h = float(np.sum(np.abs(j) ** 2)) + 1.0 / PHASE_PRIOR_RAD ** 2
        d -= g / h
    return d


@dataclass(frozen=True, eq=False)
class Fit:
    label: str
    effect: str
    candidate: Candidate | None
    values: dict                     #: nonlinear parameters (rig vocabulary)
    coefficients: dict               #: linear coefficients (source -> complex)
    chi2: dict                       #: record id -> chi^2 (sum of squared normalised residuals)
    n_params: int
    rig: object = None
    nfev: int = 0
    basis: object = None             #: the Ritz basis it was fitted with (None once sent between processes)
    prediction: dict | None = None   #: record id -> prediction
    params: tuple = ()               #: the fitted nonlinear Params (restart points of a refit)
    fixed: dict = field(default_factory=dict)   #: values set, not fitted
    cv: dict | None = None           #: held-out record -> chi^2 of the model fitted without it
    folds: tuple = ()                #: the fit of each fold (on that fold's training records only)

    def total(self, ids):
        return float(sum(self.chi2[i] for i in ids))


@dataclass(frozen=True, eq=False)
class Diagnosis:
    cause: str
    findings: list
    baseline: Fit
    drift: Fit
    fits: dict                       #: effect -> joint Fit
    screening: dict                  #: effect -> (best screening Fit, n candidates)
    train: list
    held_out: list
    n_data: dict
    frfs: list
    runs: list
    skipped: list
    stats: dict = field(default_factory=dict)
    problem: object = None                              #: the Problem (records, scales, forward model)
    pair: Fit | None = None                             #: two effects at once, when named (step 8)

    @property
    def causes(self) -> tuple:
        """The effects named: the cause, and the second effect when two are named."""
        if self.pair is not None:
            return (self.cause, self.pair.candidate.partner.effect)
        return (self.cause,)

    @property
    def extended(self) -> Fit:
        if self.pair is not None:
            return self.pair
        if self.cause == "none":
            return self.baseline
        if self.cause == "parameter_drift":
            return self.drift
        return self.fits[self.cause]

    def J(self, fit, ids):
        n = sum(self.n_data[i] for i in ids)
        return fit.total(ids) / max(n, 1)

    def J_held(self, fit):
        """Mean over the held-out records of their J, each record predicted by the model fitted without it
        (cross-validation); training records when nothing is held out."""
        if not self.held_out:
            return float(np.mean([fit.chi2[k] / self.n_data[k] for k in self.train]))
        cv = fit.cv or {k: fit.chi2[k] for k in self.held_out}
        return float(np.mean([v / self.n_data[k] for k, v in cv.items()]))


class Problem:
    """The records, the forward model and the residuals of the diagnosis of one set against one rig."""

    def __init__(self, rig, mset, *, held_out=None, model_tolerance: float = RHO_FLOOR,
                 harmonics: int = 3, line_folds: bool = False):
        self.rig0 = rig
        self.model0 = build_model(rig, with_split=False)
        frfs, self.runs, self.skipped = reduce_set(mset, self.model0, harmonics=harmonics)
        # line_folds: every FRF as two records of alternate lines, so that a fold holds out half an FRF's lines,
        # not the whole FRF (data.split_lines)
        self.line_folds = bool(line_folds)
        self.frfs = split_lines(frfs) if self.line_folds else frfs
        train, self.held = split_held_out(self.frfs, self.runs, held_out)
        ids = [it.id for it in self.frfs + self.runs]
        if held_out is None and len(self.held) == 2:
            # two folds, each holding out one record: the median-speed run (trained on both FRFs and the other
            # runs), then the last FRF (trained on the other FRF and every run; with line_folds the last FRF's
            # odd lines, trained on everything else, its even lines included)
            self.folds = [([i for i in ids if i != h], [h]) for h in self.held]
        else:
            self.folds = [(train, list(self.held))]
        self.train = self.folds[0][0]          # the first fold's training (reported J train)
        # screening, location choice and the tolerance see only the records no fold holds out (leak-free)
        self.screen = [i for i in ids if not any(i in held for _, held in self.folds)]
        self.all_ids = ids
        self.harmonics = harmonics
        self.forward = Forward([FrfSpec(it.id, it.in_dof, it.out_dofs, it.f) for it in self.frfs],
                               [RunSpec(it.id, it.speed, it.out_dofs) for it in self.runs], harmonics=harmonics)
        self.set_tolerance({"frf": float(model_tolerance), "run": float(model_tolerance)})
        self.items = {it.id: it for it in self.frfs + self.runs}
        self.n_data = {k: it.n_data for k, it in self.items.items()}
        # probe runout (slow-roll): a track pattern fixed to the rotor, read by a station's x and z probes as
        # constant nX vectors at every speed; a nuisance of the data, fitted with the unbalances when
        # :meth:`decide_runout` finds it significant. One complex vector per station and harmonic, in the z
        # probe's phase: a probe at angle theta from +z toward +x (the sense of rotation) reads the track at
        # rotor angle theta - phi, so the x probe (theta = 90 deg) reads (-i)^n times the z probe's nX
        self.runout_keys = tuple(f"runout.{st}.{n}X" for st in sorted({c[:-1] for it in self.runs for c in it.names})
                                 for n in range(1, harmonics + 1))
        self.runout = False
        self._dict0 = rig_to_dict(rig)
        self.nfev = 0

    def set_tolerance(self, rho: dict):
        """Comparison scales sqrt(sigma^2 + (rho |measured|)^2) with rho per record kind ("frf", "run")."""
        self.rho = dict(rho)
        self.scale = self.scales(self.rho)

    def scales(self, rho: dict) -> dict:
        """Record id -> comparison scale sqrt(sigma^2 + (rho |measured|)^2) at the tolerances ``rho`` per kind."""
        out = {it.id: np.sqrt(it.sigma ** 2 + (rho["frf"] * np.abs(it.data)) ** 2) for it in self.frfs}
        out.update({it.id: np.sqrt(it.std_compared ** 2 + (rho["run"] * np.abs(it.data)) ** 2) for it in self.runs})
        return out

    # ---- rigs ----------------------------------------------------------------------------------------------
    def structure(self, cand: Candidate | None):
        """The rig of a candidate's structure (its effect tables added to the baseline), parameters at start."""
        if cand is None or not cand.tables:
            return self.rig0
        d = dict(self._dict0)
        eff = dict(d.get("effects", {}))
        eff.update({k: dict(v) for k, v in cand.tables.items()})
        d["effects"] = eff
        return rig_from_dict(d)

    # ---- residuals -----------------------------------------------------------------------------------------
    def predict(self, rig, *, basis=None, linear=True, linear_effects=False, train=None, only_train=False):
        """(prediction per record, linear coefficients, basis). With ``linear``, the unbalances (and with
        ``linear_effects`` the effects' loads) are fitted on the training runs by weighted linear least squares."""
        self.nfev += 1
        train = self.train if train is None else train
        p = self.forward.evaluate(rig, basis=basis, linear_unbalance=linear, linear_effects=linear_effects,
                                  records=None if only_train is False else train)
        pred = dict(p.frf)
        coef = {}
        runs = [it for it in self.runs if it.id in p.runs]
        names = p.runs[runs[0].id].names if runs else ()     # the same linear columns for every run
        columns = {it.id: p.runs[it.id].columns.reshape(-1, len(it.out_dofs), self.harmonics) for it in runs}
        if self.runout and runs:
            names = tuple(names) + tuple((k, part) for k in self.runout_keys for part in ("re", "im"))
            columns = {it.id: np.concatenate([columns[it.id], self._runout_columns(it)]) for it in runs}
        n = np.arange(1, self.harmonics + 1)
        c, delta = self._linear_fit(p, runs, names, columns, train)
        model = {it.id: p.runs[it.id].fixed + (np.tensordot(c, columns[it.id], 1) if names else 0.0) for it in runs}
        for it in runs:
            if it.phase_free and it.id not in train:
                delta[it.id] = _phase_offset(it.data, model[it.id], self.scale[it.id], 0.0)
            pred[it.id] = model[it.id] * np.exp(1j * n * delta[it.id])[None] if it.phase_free else model[it.id]
        for (src, part), v in zip(names, c):
            coef[src] = coef.get(src, 0j) + (v if part == "re" else 1j * v)
        for it in runs:
            if it.phase_free:
                coef[f"phase.{it.id}"] = delta[it.id]
        return pred, coef, p.basis

    def _linear_fit(self, p, runs, names, columns, train):
        """(c, delta): the linear coefficients c of the ``names`` columns, by weighted least squares on the
        training runs, and each run's rotor-angle offset delta. A run whose rotor-angle origin is uncertain
        (``phase_free``) gets an offset (its nX rotated by e^{i n delta}), fitted jointly with c by Gauss-Newton
        on the residual in the model's angle, (fixed + columns c - e^{-i n delta} data) / scale, linear in c;
        held-out runs get theirs afterwards, in :meth:`predict`, against the fitted prediction (the offset is
        the record's own phase reference, not a model parameter)."""
        n = np.arange(1, self.harmonics + 1)
        fit_runs = [it for it in runs if it.id in train]
        free = [it for it in fit_runs if it.phase_free]
        col = {it.id: j for j, it in enumerate(free)}
        delta = {it.id: 0.0 for it in runs}
        c = np.zeros(len(names))
        for step in range(PHASE_STEPS + 1 if free else 1):
            last = step == PHASE_STEPS or not free
            rows, rhs = [], []
            for it in fit_runs:
                s = self.scale[it.id]
                Yr = it.data * np.exp(-1j * n * delta[it.id])[None]
                A = np.zeros((it.data.size, len(names) + (0 if last else len(free))), complex)
                if names:
                    A[:, :len(names)] = (columns[it.id] / s[None]).reshape(len(names), -1).T
                if not last and it.id in col:
                    A[:, len(names) + col[it.id]] = (1j * n[None] * Yr / s).ravel()
                b = ((Yr - p.runs[it.id].fixed) / s).ravel()
                rows.append(np.vstack([A.real, A.imag]))
                rhs.append(np.concatenate([b.real, b.imag]))
            if not last:                 # the prior of the offsets: (delta + step) / PHASE_PRIOR_RAD
                P_rows = np.zeros((len(free), len(names) + len(free)))
                P_rows[:, len(names):] = np.eye(len(free)) / PHASE_PRIOR_RAD
                rows.append(P_rows)
                rhs.append(-np.array([delta[it.id] for it in free]) / PHASE_PRIOR_RAD)
            if rows and rows[0].shape[1]:
                x, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
                c = x[:len(names)]
                if not last:
                    for it in free:
                        delta[it.id] += float(x[len(names) + col[it.id]])
        return c, delta

    def _runout_columns(self, it):
        """(2 n_keys, n_ch, harmonics) columns of the runout vectors for run ``it``: a unit real and a unit
        imaginary nX vector R of the key's station, read as R by its z probe and (-i)^n R by its x probe (zero
        on channels the run lacks)."""
        H = self.harmonics
        C = np.zeros((len(self.runout_keys), 2, len(it.names), H), complex)
        for j, k in enumerate(self.runout_keys):
            st, n = k.split(".")[1], int(k.split(".")[2][:-1])
            for d, g in (("z", 1.0), ("x", (-1j) ** n)):
                if st + d in it.names:
                    C[j, 0, it.names.index(st + d), n - 1] = g
                    C[j, 1, it.names.index(st + d), n - 1] = 1j * g
        return C.reshape(-1, len(it.names), H)

    @property
    def n_runout(self):
        """Real parameters of the runout nuisance (0 when it is off)."""
        return 2 * len(self.runout_keys) if self.runout else 0

    def decide_runout(self, train) -> dict:
        """Switch the runout nuisance on when it is identifiable (>= 3 runs, so that every fold trains on >= 2
        speeds) and significant on ``train``: the baseline with its unbalances fitted, with and without it,
        compared by the likelihood-ratio test of :func:`selection.significant` (p = 1e-4). Returns the test."""
        out = {"runs": len(self.runs), "parameters": 2 * len(self.runout_keys), "on": False}
        self.runout = False
        if len(self.runs) < 3 or not self.runout_keys:
            out["reason"] = "fewer than 3 runs: a constant nX per station is not separable from the response"
            return out
        off = self.baseline(train=train)
        self.runout = True
        passes, drop, thr = significant(self, off, self.baseline(train=train), train)
        self.runout = bool(passes)
        out.update({"on": self.runout, "chi2_drop": drop, "threshold": thr})
        return out

    def residuals(self, pred) -> dict:
        out = {}
        for k, it in self.items.items():
            if k not in pred:
                continue
            r = (pred[k] - it.data) / self.scale[k]
            out[k] = np.concatenate([r.real.ravel(), r.imag.ravel()])
        return out

    def chi2(self, pred) -> dict:
        return {k: float(v @ v) for k, v in self.residuals(pred).items()}

    # ---- fitting -------------------------------------------------------------------------------------------
    def fit(self, label, effect, cand, params, fixed_values=None, *, max_nfev=None, basis=None, train=None,
            starts=()):
        """Least squares over ``params`` (rig vocabulary) on the ``train`` records (default: the first fold's),
        the linear coefficients by variable projection; ``fixed_values`` are set and not fitted. ``starts``:
        other start points (dicts name -> value; names missing keep the parameter's start): the local fit
        starts from whichever of them and the parameters' own start has the lowest chi^2 on ``train``, so the
        fit ends no worse than any of them (a trust-region step is only taken when it lowers the cost). A fit
        started from its parameters' grid also runs from the ``mirror`` of its end point (the twin minimum of a
        crack's phase) and keeps the lower cost. Returns a :class:`Fit` (chi^2 on every record)."""
        train = list(self.train if train is None else train)
        rig_s = self.structure(cand)
        fixed_values = dict(fixed_values or {})
        lin_eff = bool(cand and cand.linear_effects)
        nonlin_unb = bool(cand and cand.nonlinear_unbalance)
        params = list(params)
        if nonlin_unb:
            params += self._unbalance_params(fixed_values)
        start_rig = rig_s.with_params({**fixed_values, **{p.name: p.start for p in params}})
        if basis is None:
            basis = self.forward.basis(build_model(start_rig, with_split=False))
        n0 = self.nfev

        def rig_of(x):
            vals = dict(fixed_values)
            vals.update({p.name: p.from_x(xi) for p, xi in zip(params, x)})
            return rig_s.with_params(vals)

        def res(x, ids):
            try:
                pred, coef, _ = self.predict(rig_of(x), basis=basis, linear=not nonlin_unb,
                                             linear_effects=lin_eff, only_train=True, train=train)
            except (ValueError, np.linalg.LinAlgError, AnalysisError):
                return None, None
            r = self.residuals(pred)
            return np.concatenate([r[i] for i in ids]), (pred, coef)

        n_train = sum(self.n_data[i] for i in train)

        def fun(x):
            v, _ = res(x, train)
            if v is None:
                return np.full(n_train, 1e6)
            return v

        gridded = any(p.grid for p in params)
        if gridded:
            params = self._grid_start(params, rig_s, fixed_values, basis, nonlin_unb, lin_eff, train)
        if params and starts:
            params = self._best_start(params, starts, fun)
        if params:
            x0 = np.array([p.to_x(p.start) for p in params])
            lo = np.array([p.x_bounds[0] for p in params])
            hi = np.array([p.x_bounds[1] for p in params])
            x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
            # max_nfev counts iterations here (the finite-difference Jacobian's evaluations come on top)
            def local(start):
                return least_squares(fun, start, bounds=(lo, hi), method="trf", diff_step=1e-6, x_scale=1.0,
                                     max_nfev=max_nfev or MAX_ITERATIONS, xtol=1e-10, ftol=1e-10)

            sol = local(x0)
            x = sol.x
            twins = [i for i, p in enumerate(params) if p.mirror is not None]
            if gridded and twins:
                # the grid picked one of two twin basins (a crack's phase and phase + 180 deg fit the 2X alike);
                # the local fit runs again from the mirror of its end point, and the lower cost is kept
                xm = x.copy()
                for i in twins:
                    xm[i] = params[i].to_x(params[i].mirrored(params[i].from_x(x[i])))
                alt = local(np.clip(xm, lo + 1e-9, hi - 1e-9))
                if alt.cost < sol.cost:
                    x = alt.x
        else:
            x = np.zeros(0)
        rig = rig_of(x)
        pred, coef, _ = self.predict(rig, basis=basis, linear=not nonlin_unb, linear_effects=lin_eff, train=train)
        values = {p.name: p.from_x(xi) for p, xi in zip(params, x)}
        n_par = len(params) + (0 if nonlin_unb else 2 * len(self.rig0.disks)) + (cand.n_linear if cand else 0) \
            + self.n_runout
        return Fit(label, effect, cand, {**fixed_values, **values}, coef, self.chi2(pred), n_par, rig,
                   self.nfev - n0, basis=basis, prediction=pred, params=tuple(params),
                   fixed={k: v for k, v in fixed_values.items() if k not in values})

    def refit(self, fit, train):
        """The same model refitted on other training records, started from ``fit``'s values."""
        params = [_restart(p, fit.values[p.name]) for p in fit.params]
        if fit.candidate is not None and fit.candidate.nonlinear_unbalance:
            params = [p for p in params if ".unbalance" not in p.name]     # fit() adds them again
            fixed = {**fit.fixed, **{k: v for k, v in fit.values.items() if ".unbalance" in k}}
        else:
            fixed = dict(fit.fixed)
        return self.fit(fit.label, fit.effect, fit.candidate, params, fixed, basis=fit.basis, train=train)

    def per_fold(self, make) -> Fit:
        """The model fitted in every fold by ``make(train, k)`` on fold ``k``'s training records only: the first
        fold's fit with ``folds`` (every fold's fit) and ``cv`` (each held-out record's chi^2 from the fold that
        left it out). ``make`` must start from values that no record held out in fold ``k`` influenced."""
        return self.folded([make(train, k) for k, (train, _) in enumerate(self.folds)])

    def folded(self, fits) -> Fit:
        """The first fold's fit with ``folds`` and ``cv`` (see :meth:`per_fold`) from the fits of every fold."""
        fits = tuple(fits)
        cv = {h: fits[k].chi2[h] for k, (_, held) in enumerate(self.folds) for h in held} if self.held else None
        return replace(fits[0], folds=fits, cv=cv)

    def _best_start(self, params, starts, fun):
        """``params`` restarted at the start point (theirs or one of ``starts``) of lowest cost ``fun``."""
        best, best_v = None, math.inf
        for st in [{}, *starts]:
            vals = {p.name: min(max(st.get(p.name, p.start), p.lo), p.hi) for p in params}
            r = fun(np.array([p.to_x(vals[p.name]) for p in params]))
            v = float(r @ r)
            if v < best_v:
                best, best_v = vals, v
        return [_restart(p, best[p.name]) for p in params]

    def _grid_start(self, params, rig_s, fixed_values, basis, nonlin_unb, lin_eff, train):
        """Evaluate the training chi^2 on the grid of the parameters that have one (the others at their start)
        and restart from the best point (phases and sizes of periodic effects have several local minima)."""
        import itertools
        gridded = [p for p in params if p.grid]
        best, best_v = None, math.inf
        for combo in itertools.product(*(p.grid for p in gridded)):
            vals = dict(fixed_values)
            vals.update({p.name: p.start for p in params})
            vals.update({p.name: v for p, v in zip(gridded, combo)})
            try:
                pred, _, _ = self.predict(rig_s.with_params(vals), basis=basis, linear=not nonlin_unb,
                                          linear_effects=lin_eff, only_train=True, train=train)
            except (ValueError, np.linalg.LinAlgError, AnalysisError):
                continue
            v = sum(self.chi2(pred).values())
            if v < best_v:
                best, best_v = combo, v
        if best is None:
            return params
        new = dict(zip((p.name for p in gridded), best))
        return [_restart(p, new[p.name]) if p.name in new else p for p in params]

    def _unbalance_params(self, fixed_values):
        out = []
        for d in self.rig0.disks:
            md = max(fixed_values.get(f"{d.key}.unbalance", d.unbalance), 1e-7)
            ph = fixed_values.get(f"{d.key}.unbalance_phase_deg", d.unbalance_phase_deg)
            out.append(Param(f"{d.key}.unbalance", md, md / 20, md * 20))
            out.append(Param(f"{d.key}.unbalance_phase_deg", ph, ph - 180.0, ph + 180.0, log=False))
        return out

    def baseline(self, train=None, basis=None, *, fit_unbalance=True) -> Fit:
        """The rig as given; with ``fit_unbalance`` its unbalances fitted (linear, closed form) on ``train``
        (the unbalance is a nuisance, not a cause, so a clean set is ``none`` whatever the rig file's
        unbalance)."""
        train = self.train if train is None else train
        pred, coef, basis = self.predict(self.rig0, basis=basis, linear=fit_unbalance, train=train)
        if fit_unbalance:
            return Fit("baseline (rig as given, unbalances fitted)", "none", None, {}, coef, self.chi2(pred),
                       2 * len(self.rig0.disks) + self.n_runout, self.rig0, 1, basis=basis, prediction=pred)
        return Fit("baseline (rig as given)", "none", None, {}, coef, self.chi2(pred), self.n_runout, self.rig0, 1,
                   basis=basis, prediction=pred)


def diagnose(rig, mset, *, held_out=None, effects=None, n_joint: int = 3,
             model_tolerance: float | None = None, workers: int = 1, line_folds: bool = False) -> Diagnosis:
    """Diagnose a measurement set against a baseline rig (see the module docstring). ``effects``: the ids to look
    for (default: every searched id of the effect registry). ``line_folds``: hold out the odd lines of the last
    FRF instead of the whole FRF (:func:`data.split_lines`; docs/diagnosis.md, Limits)."""
    t0 = time.perf_counter()
    say = logging.getLogger(__name__).info     # progress lines (the CLI prints them on stderr)
    searched = searched_ids()
    effects = searched if effects is None else tuple(effects)
    unknown = [e for e in effects if e not in searched]
    if unknown:
        raise AnalysisError(f"effects: expected ids among {list(searched)}, got {unknown}")
    rho0 = RHO_FLOOR if model_tolerance is None else model_tolerance
    P = Problem(rig, mset, held_out=held_out, model_tolerance=rho0, line_folds=line_folds)
    # loads fitted as linear coefficients (bow, skew, misalignment) cannot sit beside a local nonlinearity of the
    # baseline rig (a cubic bearing in the rig file): its harmonic balance carries fixed loads only (forward)
    skipped = {}
    if any(hasattr(op, "local_force") for op in P.model0.extra.get("effects", ())):
        skipped = {e: "not searched: its loads are linear coefficients, which the harmonic balance of the rig's "
                      "local nonlinearity (a cubic bearing) cannot carry"
                   for e in effects if all(c.linear_effects for c in candidates(rig, e))}
        effects = tuple(e for e in effects if e not in skipped)
        if not effects:
            raise AnalysisError(f"effects: none can be searched beside the rig's local nonlinearity: {skipped}")
    # probe runout, a nuisance of the data: tested on the baseline (screening records). An effect's nX can also
    # pass that test (a misalignment's 2X below the criticals changes little with speed), so the one-effect stage
    # runs first without it; only when that leaves the records unexplained does it run again with it, the better
    # of the two one-effect models on the held-out records, at one common scale, is kept, and the two-effect stage
    # runs for that variant only
    runout = P.decide_runout(P.screen)
    say(f"probe runout test on the baseline: {runout}")
    if not runout["on"]:
        d = _two_effect_stage(_one_effect_stage(P, rig, effects, n_joint, model_tolerance, workers, t0))
    else:
        P.runout = False
        st_off = _one_effect_stage(P, rig, effects, n_joint, model_tolerance, workers, t0)
        if not st_off["left"]:
            runout.update(on=False, decision="the records are explained without it")
            st = st_off
        else:
            P_on = copy.copy(P)              # the same reduced records and forward model, its own scales
            P_on.runout, P_on.nfev = True, 0
            P_on.set_tolerance({"frf": float(rho0), "run": float(rho0)})
            st_on = _one_effect_stage(P_on, rig, effects, n_joint, model_tolerance, workers, t0)
            # compared on the one-effect models: the runout is a nuisance of the records, not of the number of
            # effects, and the two-effect stage (most of the cost beside a crack) then runs for the variant kept
            s_off = _common_score(P, st_off["models"][st_off["best"]])
            s_on = _common_score(P_on, st_on["models"][st_on["best"]])
            runout["variants"] = {"off": {"cause": st_off["best"], "score": s_off},
                                  "on": {"cause": st_on["best"], "score": s_on}}
            runout["compared"] = "the one-effect models (the two-effect stage runs for the variant kept)"
            runout["on"] = bool(s_on < s_off)
            runout["decision"] = ("better on the held-out records with it" if runout["on"] else
                                  "not better on the held-out records with it")
            st = st_on if runout["on"] else st_off
        d = _two_effect_stage(st)
        if "variants" in runout:
            d.stats["evaluations"] = P.nfev + P_on.nfev        # both variants' (they count apart)
    say(f"probe runout nuisance: {'on' if runout['on'] else 'off'} ({runout.get('decision', 'test')})")
    d.stats["runout_test"] = runout
    d.stats["skipped_effects"] = skipped
    d.stats["seconds"] = time.perf_counter() - t0
    return d


def _common_score(P, f) -> float:
    """Held-out score of the model ``f`` (a fit of Problem ``P`` with its fold fits) at a scale that does not
    depend on its calibration: sum over the held-out records of the mean square of (prediction of the fold that
    left it out - measured) over the noise alone (FRFs: sigma; runs: the compared std) with the tolerance at its
    floor, plus Akaike's 2 per fitted real number over the mean held-out record size (as the selection's score)."""
    scale = P.scales({"frf": RHO_FLOOR, "run": RHO_FLOOR})
    total = 0.0
    for k, (train, held) in enumerate(P.folds):
        fk = f.folds[k] if f.folds else f
        for h in held if held else train:          # nothing held out: the training records, in-sample
            r = (fk.prediction[h] - P.items[h].data) / scale[h]
            total += float(np.mean(np.abs(r) ** 2) / 2.0)
    return total + PENALTY_PER_PARAMETER * f.n_params / mean_size(P)


def _one_effect_stage(P, rig, effects, n_joint, model_tolerance, workers, t0) -> dict:
    """Steps 2-7 of the module docstring on a Problem whose runout nuisance is set: the tolerance, the screening,
    the joint fits and the choice among one effect, the drift and none. Returns what the two-effect stage
    (:func:`_two_effect_stage`, step 8) goes on from, among it ``left`` (the cells the chosen one effect leaves
    well above the noise: none when it explains the records) and ``models`` (the fits compared, by effect)."""
    say = logging.getLogger(__name__).info
    dparams = drift_params(rig)
    S = P.screen
    label_d = "parameter drift (bearings, unbalances)"
    # the model-form tolerance: calibrated on the drift fit's residuals on the screening records, unless given
    drift_s = P.fit(label_d, "parameter_drift", None, dparams, train=S)
    tolerance = None
    if model_tolerance is None:
        tolerance = calibrate_tolerance(P, drift_s, S)
        P.set_tolerance({k: v["rho"] for k, v in tolerance.items()})
        # refitted at the calibrated scale from the better of the rig's values and the first fit's
        drift_s = P.fit(label_d, "parameter_drift", None, dparams, train=S, starts=[drift_s.values])
    say(f"tolerance {P.rho}; drift on the screening records: J {_J(P, drift_s, S):.3g}")
    base_s = P.baseline(train=S)
    # screening (screening records only): each candidate with the drift subset frozen at the baseline values
    screening = {}
    t1 = time.perf_counter()
    fixed = {p.name: p.start for p in dparams}
    fixed_unb = unbalance_values(drift_s.coefficients, rig)
    with _Pool(P, workers) as pool:
        # coarse pass: every candidate without a location grid, every 3rd node/element of the others
        pending = {}
        for eff in effects:
            allc = candidates(rig, eff)
            pending[eff] = (allc, _coarse_pass(allc))
        jobs = [(eff, c) for eff in effects for c in pending[eff][1]]
        results = pool.map(_screen_one, [(eff, c, fixed, fixed_unb, S) for eff, c in jobs])
        by_eff = {eff: [] for eff in effects}
        for (eff, c), f in zip(jobs, results):
            by_eff[eff].append(f)
        # fine pass: the neighbours (+-2) of the two best coarse locations
        jobs = []
        for eff in effects:
            allc, coarse = pending[eff]
            if len(coarse) == len(allc):
                continue
            near = _near_best([f.candidate for f in sorted(by_eff[eff], key=lambda f: f.total(S))])
            first = {c.label for c in coarse}
            jobs += [(eff, c) for c in allc if c.label not in first and _grid(c) in near]
        results = pool.map(_screen_one, [(eff, c, fixed, fixed_unb, S) for eff, c in jobs])
        for (eff, c), f in zip(jobs, results):
            by_eff[eff].append(f)
        alike_places, ranked = {}, {}
        for eff in effects:
            fl = by_eff[eff]
            best = _chosen(fl, S, lambda c: c.rank)
            screening[eff] = (best, len(fl))
            ranked[eff] = [f.candidate for f in sorted(fl, key=lambda f: f.total(S))]
            alike_places[eff] = [{"label": k, "chi2_above_best": v}
                                 for k, v in alike({f.label: f.total(S) for f in fl})]
            low = min(fl, key=lambda f: f.total(S))
            pref = "" if low is best else (f"; preferred for its lower rank to {low.label}, which fits alike "
                                           f"({best.total(S) - low.total(S):.3g} lower in chi^2)")
            say(f"screen {eff}: best {best.label}, J screening records {_J(P, best, S):.4g} ({len(fl)} candidates)"
                + pref)
        t2 = time.perf_counter()
        # every fold refits each model on its own training records, from starts no held-out record influenced
        # the baseline: the rig as given, or with its unbalances fitted, whichever scores better on the held-out
        # records (a probe runout or another unmodelled 1X term can pull fitted unbalances away from the rig's)
        nbar = mean_size(P)
        variants = [P.per_fold(lambda tr, k: P.baseline(train=tr, basis=base_s.basis, fit_unbalance=fu))
                    for fu in (False, True)]
        base = min(variants, key=lambda f: held_score(P, f) + PENALTY_PER_PARAMETER * f.n_params / nbar)
        gain = {e: drift_s.total(S) - s[0].total(S) - PENALTY_PER_PARAMETER * s[0].candidate.n_params
                for e, s in screening.items()}
        lead = [e for e in sorted(gain, key=gain.get, reverse=True)][:n_joint]
        # the fits below are independent within each of two rounds, so the pool runs them side by side (the
        # same fits as one after the other: the results do not depend on the number of workers).
        # Round 1: the drift subset in every fold, from the better, on the fold's own training records, of the
        # rig's values (where the fit cannot end worse than the baseline) and the screening records' drift fit;
        # and the joint fit of each leading effect on the screening records (no fold holds any of them out),
        # from two starts, the better kept: the screening's point (its effect values, the drift subset at the
        # rig's values) and the same effect values with the screening records' drift fit. The lower start cost
        # is no guide: a drift fit that absorbed part of an asymmetry starts lower and ends at J 232 where the
        # screening's point ends at 0.96 (own battery, set_006).
        setup = {}
        for eff in lead:
            sf = screening[eff][0]
            c = sf.candidate
            start = {p.name: sf.values[p.name] for p in c.params}
            params = [_restart(p, start[p.name]) for p in c.params] + list(dparams)
            setup[eff] = (c, start, params, _unbalance_start(c, sf, rig))
        jobs = [(label_d, "parameter_drift", None, dparams, None, {"train": tr, "starts": [drift_s.values]})
                for tr, _ in P.folds]
        for eff in lead:
            c, start, params, unb = setup[eff]
            jobs += [(c.label, eff, c, params, unb, {"train": S}),
                     (c.label, eff, c, params, unb, {"train": S, "starts": [{**start, **drift_s.values}]})]
        out = pool.map(_fit_one, jobs)
        nf = len(P.folds)
        drift = P.folded(out[:nf])
        say(f"baseline: J train {_J(P, base, P.train):.3g}; drift: J train {_J(P, drift, P.train):.3g}")
        joint_s = {}
        for i, eff in enumerate(lead):
            joint_s[eff] = min(out[nf + 2 * i:nf + 2 * i + 2], key=lambda f: f.total(S))
            say(f"joint {eff} on the screening records: J {_J(P, joint_s[eff], S):.4g}")
        # Round 2: each leading effect in every fold, from the best, on the fold's training records, of the
        # screening records' joint fit, the screening's point and the effect values with the fold's own drift fit
        jobs = []
        for eff in lead:
            c, start, params, unb = setup[eff]
            jobs += [(c.label, eff, c, params, unb,
                      {"train": tr, "starts": [joint_s[eff].values, {**start, **drift.folds[k].values}]})
                     for k, (tr, _) in enumerate(P.folds)]
        out = pool.map(_fit_one, jobs)
        fits = {}
        for i, eff in enumerate(lead):
            fits[eff] = f = P.folded(out[i * nf:(i + 1) * nf])
            say(f"joint {eff}: J train {_J(P, f, P.train):.4g} ({sum(x.nfev for x in f.folds)} evaluations)")
    models = {"none": base, "parameter_drift": drift, **fits}
    t3 = time.perf_counter()
    # selection
    ids = P.held if P.held else P.train
    score = {k: held_score(P, f) + PENALTY_PER_PARAMETER * f.n_params / nbar for k, f in models.items()}
    acc = accepted(P, base, drift, fits)
    best = min(acc, key=score.get)
    base_left = left_over(cells(P, base, P.all_ids))      # what the baseline leaves (reported, not a gate)
    finds = findings(P, models, score, screening, ids, acc, base_s)
    chosen = models[best]
    held_cells = cells(P, chosen, ids)
    # explained: no cell of any record well above the noise under the chosen model, a held-out record predicted
    # by the fold fit that left it out, every other one by the fit that saw it (a cell still well above the noise
    # after the model was fitted to it is unexplained a fortiori: a rub at one speed only, never held out)
    left = left_over(cells(P, chosen, P.all_ids))
    # partners: when the chosen effect leaves the records unexplained (or above PAIR_J), every other screened
    # effect, ranked on top of it below; else the leading effects admitted on their own (step 6: significant
    # against the drift fit and better on the held-out records), which a second effect the chosen one does not
    # explain away is
    partners, admitted, short = [], [], False
    if best not in ("none", "parameter_drift"):
        short = bool(left) or held_score(P, chosen) / len(ids) > PAIR_J
        admitted = [e for e in lead if e != best and e in acc]
        # short: forward stepwise selection, every other screened effect is screened on top of the chosen one and
        # the N_PARTNERS best there are tried (a second effect screened alone against the baseline competes with
        # the first one's residual: rf_014's cross coupling beside a misalignment was the fourth, not a leader)
        partners = [e for e in screening if e != best] if short else admitted
    # the first effect's best screened place elsewhere, for the pair screening (step 8)
    elsewhere = (_elsewhere(screening[best][0].candidate, ranked[best], pending[best][0]) if partners else None)
    say(f"one effect: {best} (explained: {not left}): {time.perf_counter() - t0:.1f} s")
    return {"problem": P, "rig": rig, "workers": workers, "t0": t0, "t1": t1, "t2": t2, "t3": t3, "best": best,
            "models": models, "base": base, "drift": drift, "fits": fits, "screening": screening,
            "elsewhere": elsewhere, "dparams": dparams, "score": score, "nbar": nbar, "ids": ids, "finds": finds,
            "chosen": chosen, "held_cells": held_cells, "left": left, "partners": partners,
            "admitted": admitted, "short": short, "tolerance": tolerance, "base_left": base_left,
            "alike_places": alike_places}


def _two_effect_stage(st) -> Diagnosis:
    """Step 8 (the second effect, :func:`_second_effect`) and the extended model on the one-effect stage ``st``
    (:func:`_one_effect_stage`): the Diagnosis."""
    say = logging.getLogger(__name__).info
    P, rig, workers, t0, best = st["problem"], st["rig"], st["workers"], st["t0"], st["best"]
    models, base, drift, fits, screening = st["models"], st["base"], st["drift"], st["fits"], st["screening"]
    dparams, score, nbar, ids, finds = st["dparams"], st["score"], st["nbar"], st["ids"], st["finds"]
    chosen, held_cells, left, partners = st["chosen"], st["held_cells"], st["left"], st["partners"]
    admitted, short, S = st["admitted"], st["short"], P.screen
    pair_fit, two = None, None
    if partners:
        pair_fit, two = _second_effect(P, best, fits, screening, partners, dparams, rig, workers, score[best], nbar,
                                       S, keep=admitted if short else None, elsewhere=st["elsewhere"])
        say(f"two effects: {two['decision']}")
        if pair_fit is not None:
            chosen = pair_fit
            held_cells = cells(P, chosen, ids)
            left = left_over(cells(P, chosen, P.all_ids))
    # the extended model: the chosen one refitted on every record (its held-out J is the cross-validated one)
    if pair_fit is not None:
        pair_fit = replace(P.refit(chosen, P.all_ids), cv=chosen.cv, folds=chosen.folds)
    elif best != "none":
        final = replace(P.refit(chosen, P.all_ids), cv=chosen.cv, folds=chosen.folds)
        models[best] = final
        if best == "parameter_drift":
            drift = final
        else:
            fits[best] = final
        for entry in finds:
            if entry["effect"] == best:
                entry["fit"] = final
    say(f"cause {best} (explained: {not left}): {time.perf_counter() - t0:.1f} s")
    stats = {"seconds": time.perf_counter() - t0, "screening_s": st["t2"] - st["t1"], "joint_s": st["t3"] - st["t2"],
             "evaluations": P.nfev, "selection_records": ids,
             "selection_on": "held-out records" if P.held else "training records (nothing held out)",
             "model_tolerance": P.rho, "tolerance_calibration": st["tolerance"], "score": score,
             "screening_records": list(S), "explained": not left, "left": left, "held_out_cells": held_cells,
             "baseline_left": st["base_left"], "J_held_out_extended": held_score(P, chosen) / len(ids),
             "two_effects": two, "alike": st["alike_places"]}
    return Diagnosis(best, finds, base, drift, fits, screening, P.train, P.held, P.n_data, P.frfs, P.runs,
                     P.skipped, stats, P, pair_fit)


def _second_effect(P, best, fits, screening, partners, dparams, rig, workers, single_score, nbar, S,
                   keep=None, elsewhere=None):
    """Step 8: the chosen effect ``best`` fitted together with each of ``partners``, in every fold on that fold's
    training records, at up to two locations of the second: where it is screened on top of the first
    (:func:`_screen_second`, on the screening records ``S``, on top of the chosen effect's screening fit there:
    its effect values with the drift subset at the rig's values, so that a drift fitted beside the first cannot
    have absorbed the second's signature; rf_005's pedestal on top of a misalignment: J 4.0 on top of the joint
    fit, 1.1 on top of the screening fit) and, when that is elsewhere, where it was screened alone (step 4).

    The pair screening: at the second's on-top place (else its alone place), the pair is fitted on ``S`` from
    both effects' start grids at once (:func:`_pair_screen`), with the first at its chosen place and at
    ``elsewhere`` (the first's best screened candidate at another place, :func:`_elsewhere`): a stepwise search
    places the first effect alone and the second on top of it with the first frozen, and two effects that
    interact defeat it (rf_019: a pedestal at bearing 2 and a collar mid-span screen alone as a pedestal at
    bearing 1, J 117 with any collar on top; both grids at once with the pedestal at bearing 2 reach J 0.98).

    Starts of the fold fits: the single fit of that fold with the second effect at the values of its screening
    there, or at its null (``Param.null``: the pair then ends no worse than the single effect, which it
    contains), and the pair screening's point; at the location screened alone, also its own joint fit of that
    fold (and the alone screening's values when the two screenings agree on the place). With the first
    elsewhere, the pair screening's point only. The held-out score chooses among the pairs named. ``keep`` (a
    list): ``partners`` are all screened on top of the first, and only ``keep`` and the ``N_PARTNERS`` best there
    (chi^2 on ``S`` + the penalty per parameter) are fitted as pairs. Returns (the pair fit named, or None; what
    was tried and why)."""
    single = fits[best]
    first_s = screening[best][0]
    jobs, tried = [], []
    with _Pool(P, workers) as pool:
        if keep is None:
            located = {e2: _screen_second(P, pool, first_s, e2, screening[e2][0].candidate, rig, S)
                       for e2 in partners}
        else:
            # every effect's coarse pass ranks them; the fine pass runs for those tried only
            coarse = {e2: _screen_second(P, pool, first_s, e2, screening[e2][0].candidate, rig, S, fine=False)
                      for e2 in partners}
            rank_score = {e2: v[0].total(S) + PENALTY_PER_PARAMETER * v[0].n_params
                          for e2, v in coarse.items() if v is not None}
            ranked = sorted(rank_score, key=rank_score.get)
            chosen = set(ranked[:N_PARTNERS]) | set(keep)
            partners = [e for e in partners if e in chosen]
            located = {e2: _screen_second(P, pool, first_s, e2, screening[e2][0].candidate, rig, S,
                                          done=coarse[e2][2]) if coarse[e2] is not None else None
                       for e2 in partners}
            logging.getLogger(__name__).info(
                f"screened on top of {best}: " + ", ".join(f"{e} J {_J(P, coarse[e][0], S):.4g}" for e in ranked)
                + f"; pairs tried with {', '.join(partners) or 'none'}")
    on_top = {e2: {"J_screening": _J(P, v[0], S), "candidates": v[1]} for e2, v in located.items()
              if v is not None}
    if keep is not None:
        on_top.update({e2: {"J_screening": _J(P, v[0], S), "candidates": v[1], "coarse_pass_only": True}
                       for e2, v in coarse.items() if v is not None and e2 not in on_top})
    # the pair screening: both grids at once on S, the second at its on-top place (else alone), the first at its
    # chosen place and elsewhere
    firsts = [single.candidate] + ([elsewhere] if elsewhere is not None else [])
    places2 = {e2: (located[e2][0].candidate.partner if located[e2] is not None else screening[e2][0].candidate)
               for e2 in partners}
    keys = [(e2, c1) for e2 in partners for c1 in firsts if pair(c1, places2[e2]) is not None]
    with _Pool(P, workers) as pool:
        paired = dict(zip([(e2, c1.label) for e2, c1 in keys],
                          pool.map(_fit_light, [_pair_screen(P, best, c1, places2[e2], dparams, first_s, rig, S)
                                                for e2, c1 in keys])))
    for e2 in partners:
        solo = screening[e2][0]
        solo_values = {pair_name(n): v for n, v in solo.values.items()}
        own_fit = fits.get(e2)
        # where the second effect is tried: where it was screened on top of the first and, when that is elsewhere,
        # where it was screened alone (the held-out score chooses between the pairs as between partners)
        places = []
        if located[e2] is not None:
            cond, n_cand, _ = located[e2]
            places.append((cond.candidate.partner, {pair_name(n): v for n, v in cond.values.items()},
                           {"by": "on top of the first", "label": cond.candidate.partner.label,
                            "J_screening": _J(P, cond, S), "candidates": n_cand}))
        if not places or places[0][0].label != solo.candidate.label:
            places.append((solo.candidate, solo_values, {"by": "alone", "label": solo.candidate.label}))
        for c2, values2, where in places:
            own2 = {pair_name(p.name) for p in c2.params}
            at_solo = c2.label == solo.candidate.label
            for c1 in firsts:
                pc = pair(c1, c2)
                g = paired.get((e2, c1.label)) if c2.label == places2[e2].label else None
                if pc is None or (c1 is not single.candidate and g is None):
                    continue
                at = dict(where)
                if g is not None:
                    at["pair_screening_J"] = _J(P, g, S)
                if c1 is not single.candidate:
                    at["first_moved_to"] = c1.label
                for k, (tr, _) in enumerate(P.folds):
                    if c1 is not single.candidate:
                        # the first elsewhere: from the pair screening's point (the drift subset at the rig's values)
                        params = [_restart(p, g.values[p.name]) for p in pc.params] + list(dparams)
                        fixed = {n: v for n, v in g.values.items() if ".unbalance" in n} \
                            if pc.nonlinear_unbalance else {}
                        jobs.append((pc.label, best, pc, params, fixed, {"train": tr}))
                        continue
                    f1 = single.folds[k] if single.folds else single
                    start = {**{n: v for n, v in values2.items() if n in own2}, **f1.values}
                    params = [_restart(p, start.get(p.name, p.start)) for p in pc.params]
                    params += [_restart(p, f1.values.get(p.name, p.start)) for p in dparams]
                    fixed = _unbalances(f1, rig) if pc.nonlinear_unbalance else {}
                    # the nested point: the second effect at its null (the fit then ends no worse than the single
                    # one)
                    nested = {p.name: p.null for p in pc.params if p.name in own2 and p.null is not None}
                    starts = [nested] if nested else []
                    if g is not None:
                        starts.append(dict(g.values))
                    if at_solo:
                        if where["by"] != "alone":         # both screenings put it here: the alone values too
                            starts.append({n: v for n, v in solo_values.items() if n in own2})
                        if own_fit is not None:
                            gf = own_fit.folds[k] if own_fit.folds else own_fit
                            starts.append({pair_name(n): v for n, v in gf.values.items() if pair_name(n) in own2})
                    jobs.append((pc.label, best, pc, params, fixed, {"train": tr, "starts": starts}))
                tried.append((e2, pc, at))
    if not tried:
        return None, {"tried": [], "decision": "no other effect can be fitted with it",
                      "screened_on_top": on_top}
    nf = len(P.folds)
    with _Pool(P, workers) as pool:
        out = pool.map(_fit_one, jobs)
    named, rows = None, []
    n_held = len(P.held or P.train)
    spread = noise_spread([P.n_data[i] for i in (P.held or P.train)])
    excess = pair_excess(single_score, n_held)
    for i, (e2, pc, located_at) in enumerate(tried):
        pf = P.folded(out[i * nf:(i + 1) * nf])
        s = held_score(P, pf) + PENALTY_PER_PARAMETER * pf.n_params / nbar
        ok1, d1, t1 = significant_in_every_fold(P, single, pf)
        ok2, d2, t2 = significant_in_every_fold(P, fits[e2], pf) if e2 in fits else (True, None, None)
        # the held-out chi^2 drop against the likelihood-ratio threshold: reported, not a gate. It pools the
        # numbers, so an FRF (~3000 numbers) outweighs a run (24), which is why the selection score counts each
        # record once: the true pair of rf_005 lowered that score from 9.9 to 4.2 (its run far better) while the
        # held-out chi^2 rose by 1427 (its FRF 0.5 J worse)
        ok3, d3, t3 = held_out_drop(P, single, pf)
        # effect size: significance alone names a second effect wherever another code's model-form error leaves
        # something for it to absorb (ROSS sets with one effect got a stiffness asymmetry or a misalignment beside
        # the chosen cause for 1-16 % of what that cause left above the noise; the true pairs of the realistic
        # family removed 67-73 %)
        ok4, ok = pair_named(single_score, s, n_held, ok1, ok2, spread)
        rows.append({"effects": [best, e2], "label": pc.label, "second_screened": located_at,
                     "score": s, "single_score": single_score,
                     "J_held_out": held_score(P, pf) / n_held, "n_held_out": n_held, "n_params": pf.n_params,
                     "lr_vs_first": {"significant": bool(ok1), "chi2_drop": d1, "threshold": t1},
                     "lr_vs_second": {"significant": bool(ok2), "chi2_drop": d2, "threshold": t2},
                     "held_out_drop": {"significant": bool(ok3), "chi2_drop": d3, "threshold": t3,
                                       "gate": False},
                     "share_of_excess": {"enough": ok4, "score_gain": single_score - s, "excess": excess,
                                         "required_share": PAIR_SHARE, "noise_spread": spread,
                                         "required_excess": PAIR_NOISE_SIGMAS * spread},
                     "named": ok, "fit": pf})
        if ok and (named is None or s < named[1]):
            named = (pf, s, e2)
    for r in rows:
        r["chosen"] = named is not None and r["fit"] is named[0]
        del r["fit"]
    if named is None:
        return None, {"tried": rows, "decision": f"{best} alone: no pair is significant against both its effects "
                      f"and removes {PAIR_SHARE:.0%} of what {best} leaves above the noise on the held-out records",
                      "screened_on_top": on_top}
    return named[0], {"tried": rows, "decision": f"{best} and {named[2]} named together",
                      "screened_on_top": on_top}


def _screen_second(P, pool, first, e2, solo, rig, S, *, fine=True, done=None):
    """Where a second effect ``e2`` sits given the first: every candidate of ``e2`` paired with ``first``'s
    candidate and fitted on the screening records ``S`` with ``first``'s values (its effect, the drift subset,
    the unbalances when they are nonlinear parameters) frozen, only the second's own parameters, the linear
    loads and (else) the unbalances free: a coarse pass, then the neighbours (+-2) of the two best, as step 4
    does alone, and ``solo`` (the location ``e2`` was screened at alone) in any case. A second effect screened
    alone against the baseline can take its place from the first's signature (own battery: an added mass near a
    crack, a second support where the first one's pedestal is). ``fine`` False: the coarse pass only; ``done``: the
    fits of an earlier call (label -> fit), not repeated. Returns (the best pair fit on ``S``, the number of
    candidates fitted, the fits by label), or None when no candidate of ``e2`` pairs with ``first``'s."""
    fixed = dict(first.values)
    unb = {} if first.candidate.nonlinear_unbalance else unbalance_values(first.coefficients, rig)

    def job(c2):
        pc = pair(first.candidate, c2)
        if pc is None:
            return None
        own2 = {pair_name(p.name) for p in c2.params}
        fx = {k: v for k, v in fixed.items() if k not in own2}
        if pc.nonlinear_unbalance:
            fx.update(unb)
        params = [p for p in pc.params if p.name in own2]
        return (pc.label, first.effect, pc, params, fx, {"max_nfev": SCREEN_ITERATIONS, "train": list(S)})

    allc = candidates(rig, e2)
    coarse = {c.label for c in _coarse_pass(allc)}
    first_pass = [c for c in allc if c.label in coarse or c.label == solo.label]
    done = dict(done or {})
    for batch in (first_pass, None):
        if batch is None:                    # fine pass: the neighbours of the two best so far
            if len(first_pass) == len(allc) or not done or not fine:
                break
            near = _near_best([f.candidate.partner for f in sorted(done.values(), key=lambda f: f.total(S))])
            batch = [c for c in allc if c.label not in done and _grid(c) in near]
        items = [(c, job(c)) for c in batch if c.label not in done]
        items = [(c, j) for c, j in items if j is not None]
        for (c, _), f in zip(items, pool.map(_fit_light, [j for _, j in items])):
            done[c.label] = f
    if not done:
        return None
    return _chosen(list(done.values()), S, lambda c: c.partner.rank), len(done), done


def _pair_screen(P, effect, c1, c2, dparams, first_s, rig, S):
    """The :func:`_fit_one` job of a pair screening: ``c1`` and ``c2`` fitted at once on the screening records
    ``S``, the drift subset at the rig's values, the unbalances free (linear, or nonlinear parameters from the
    first's screening fit ``first_s`` when the pair has a local nonlinearity), ``SCREEN_ITERATIONS`` local steps.
    Starts: with ``c1`` at the first's screened place (``first_s``'s candidate), the first's screening values and
    the second's start grid; with ``c1`` elsewhere, both candidates' grids (their product: at most 36 x 24 points,
    a pedestal beside a crack), since the first's values there were screened without the second."""
    pc = pair(c1, c2)
    fixed = {p.name: p.start for p in dparams}
    if pc.nonlinear_unbalance:
        fixed.update(_unbalances(first_s, rig))
    params = list(pc.params)
    if c1.label == first_s.candidate.label:
        own1 = {p.name for p in c1.params}
        params = [_restart(p, first_s.values[p.name]) if p.name in own1 else p for p in params]
    return (pc.label, effect, pc, params, fixed, {"max_nfev": SCREEN_ITERATIONS, "train": list(S)})


def _unbalances(fit, rig) -> dict:
    """A fit's unbalances as rig values: its fitted parameters when they are nonlinear ones (a cubic bearing),
    else from its linear coefficients (:func:`unbalance_values`); a pair with a cubic starts from them."""
    if fit.candidate is not None and fit.candidate.nonlinear_unbalance:
        return {n: v for n, v in fit.values.items() if ".unbalance" in n}
    return unbalance_values(fit.coefficients, rig)


def _elsewhere(chosen, ranked, allc):
    """The best of ``ranked`` (one effect's screened candidates, best first) at another place than ``chosen``: a
    node or element more than 2 away (the fine pass's reach), or another bearing or disk; None if there is none,
    and None when the effect's candidates ``allc`` run along the shaft (:func:`_along_shaft`: a crack, an added
    mass). There the location screening already ranks every third place and refines around the two best, and the
    pair stage's 40 tries with such a first effect moved (19 sets of the realistic and ROSS families, 25 Dec 2026)
    never named a true pair and once a false one (rf_032: the crack moved to element 18, a pedestal beside it),
    while they cost a third of the pair stage beside a crack (two grids at once, then the fold fits from there).
    The listed places (the two bearings, the two disks, the couplings) keep it: a second effect can make the first
    one's two sites swap (rf_019: a pedestal at bearing 2 beside a collar screens alone at bearing 1)."""
    if _along_shaft(allc):
        return None
    g0 = _grid(chosen)

    def place(c):
        return {k: v for k, v in c.location.items() if k != "form"}

    for c in ranked:
        g = _grid(c)
        if g0 is not None and g is not None:
            if abs(g - g0) > 2:
                return c
        elif place(c) != place(chosen):
            return c
    return None


def _chosen(fl, S, rank):
    """The fit of ``fl`` (one effect's candidates screened on ``S``) whose place the screening names
    (:func:`selection.choose_place`: the lowest ``rank(candidate)`` among those that fit alike, else the best)."""
    by_label = {f.label: f for f in fl}
    return by_label[choose_place({k: f.total(S) for k, f in by_label.items()},
                                 {k: rank(f.candidate) for k, f in by_label.items()})]


def pair_excess(single_score: float, n_held: int) -> float:
    """What the single effect leaves above the noise on the ``n_held`` held-out records: its selection score minus
    one per record (J = 1 is the noise), at least 0 (:func:`selection.excess_over_noise`)."""
    return excess_over_noise(single_score, n_held)


def noise_spread(n_numbers) -> float:
    """The standard deviation, at the noise level, of a sum of J over records of ``n_numbers`` numbers each: J is
    the mean of N squared unit normal numbers, whose variance is 2 / N (chi-square with N degrees of freedom,
    divided by N). An FRF (3200 numbers) 0.025, a run's harmonics (24) 0.29."""
    return math.sqrt(sum(2.0 / n for n in n_numbers))


def pair_named(single_score: float, score: float, n_held: int, significant_first: bool,
               significant_second: bool, spread: float = 0.0) -> tuple:
    """Step 8's rule, a function of the numbers the report keeps for each pair: (share_enough, named). Named when
    the pair is significant against each of its effects alone and removes at least ``PAIR_SHARE`` of what the single
    effect leaves above the noise on the ``n_held`` held-out records (its selection score minus one per record),
    and when that excess is itself more than ``PAIR_NOISE_SIGMAS`` times ``spread`` (:func:`noise_spread` of the
    held-out records): an excess the noise alone makes leaves nothing for a second effect to explain (ross_012, a
    pedestal alone at held-out J 1.01, got an added mass beside it for a gain of 0.05 on an excess of 0.03)."""
    excess = pair_excess(single_score, n_held)
    enough = excess > PAIR_NOISE_SIGMAS * spread and single_score - score >= PAIR_SHARE * excess
    return bool(enough), bool(significant_first and significant_second and enough and score < single_score)


def _restart(p, value):
    """The parameter restarted at ``value`` (clipped to its bounds), without a grid (its mirror kept: a fit
    whose grid picked the start still tries the twin basin)."""
    v = min(max(value, p.lo), p.hi)
    return Param(p.name, v, p.lo, p.hi, p.log, mirror=p.mirror)


def _unbalance_start(c, s, rig):
    """Cubic bearing: the screening's unbalances start the joint fit (they are nonlinear parameters there)."""
    if not c.nonlinear_unbalance:
        return {}
    return {k: v for k, v in s.values.items() if ".unbalance" in k}


def _grid(c):
    return c.location.get("node", c.location.get("element"))


def _near_best(ranked) -> set:
    """The grid positions (node or element numbers) within 2 of the two best of the ``ranked`` candidates (best
    first): the fine pass of a location screening."""
    near = set()
    for c in ranked[:2]:
        g = _grid(c)
        if g is not None:
            near.update(range(g - 2, g + 3))
    return near


def _along_shaft(allc) -> bool:
    """Whether an effect's candidates ``allc`` run over consecutive nodes or elements (a search along the shaft),
    not over a few listed places (the couplings and bearings of a misalignment, the bearings, the disks)."""
    g = sorted({_grid(c) for c in allc if _grid(c) is not None})
    return bool(g) and g == list(range(g[0], g[-1] + 1))


def _coarse_pass(allc) -> list:
    """The coarse pass of a location screening: every 3rd node or element when the candidates run along the
    shaft (:func:`_along_shaft`), else every candidate."""
    if not _along_shaft(allc):
        return list(allc)
    return [c for c in allc if _grid(c) is None or (_grid(c) - 1) % 3 == 0]


_PROBLEM = None


def _fit_one(args):
    """One :meth:`Problem.fit` in a pool process: (label, effect, candidate, params, fixed values, keywords)."""
    label, eff, cand, params, fixed, kw = args
    return _PROBLEM.fit(label, eff, cand, params, fixed, **kw)


def _fit_light(args):
    """:func:`_fit_one` without the basis and the predictions (what travels between processes stays small)."""
    return replace(_fit_one(args), basis=None, prediction=None)


def _screen_one(args):
    eff, cand, fixed, fixed_unb, train = args
    P = _PROBLEM
    fx = dict(fixed)
    if cand.nonlinear_unbalance:
        fx.update(fixed_unb)
    f = P.fit(cand.label, eff, cand, cand.params, fx, max_nfev=SCREEN_ITERATIONS, train=train)
    return replace(f, basis=None, prediction=None)      # keep what travels between processes small


class _Pool:
    """Screening map: in this process, or in ``workers`` forked processes sharing the Problem."""

    def __init__(self, P, workers):
        self.P, self.workers = P, int(workers or 1)
        self.pool = None

    def __enter__(self):
        global _PROBLEM
        _PROBLEM = self.P
        if self.workers > 1:
            import multiprocessing as mp
            self.pool = mp.get_context("fork").Pool(self.workers)
        return self

    def map(self, fn, items):
        if self.pool is None:
            return [fn(i) for i in items]
        out = self.pool.map(fn, items, chunksize=1)
        self.P.nfev += sum(f.nfev for f in out)
        return out

    def __exit__(self, *exc):
        global _PROBLEM
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
        _PROBLEM = None
        return False


def _J(P, fit, ids):
    if not ids:
        return float("nan")
    return fit.total(ids) / sum(P.n_data[i] for i in ids)
