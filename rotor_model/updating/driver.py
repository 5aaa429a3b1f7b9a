"""Differential evolution (Storn & Price 1995, scipy) over a chosen parameter subset, then a local
least-squares polish and an identifiability analysis from the sensitivities at the optimum.

Parallel population evaluation: ``workers=N`` (processes on this machine) or ``dask=ADDRESS`` (an existing Dask
cluster, optional extra ``distributed``). Reproducible with ``seed`` (scipy's DE is deterministic for a given
seed, and the population is evaluated as a batch with ``updating='deferred'``).

Identifiability: J_s = d r / d z (central differences in unit-cube coordinates, r in noise units), covariance
s^2 V diag(1/sigma_k^2) V^T from the SVD J_s = U diag(sigma_k) V^T (no truncation: sigma_k floored at
``SV_FLOOR`` sigma_max only to stay finite) with s^2 = r.r/(N - p); per parameter the relative standard deviation
(of ln(value) for log-scaled parameters, std/|value| otherwise), the std in the parameter's unit, the sensitivity
norm, and the largest correlation with another parameter. A parameter is reported ``poorly identifiable`` when its
relative std exceeds ``rel_std_limit`` (default 0.25): because the records are insensitive to it, or because it
trades off against others (e.g. ply moduli and Poisson ratios, of which the beam sees only EI, kappa G S and
eta EI). This is a linearisation at the optimum: a parameter flagged identifiable is determined to about its
relative std if the model is right.

DE settings (defaults ``DEFAULT_MAXITER``/``DEFAULT_POPSIZE``/``DEFAULT_TOL``): popsize 10 (220 members for the
22 Table 3 parameters), 60 generations, tol 1e-6, latin-hypercube initial population with the baseline as one
member, then the least-squares polish. The full 22-parameter update is then 13,420 DE evaluations plus the
polish's; bench/bench_updating.py measures its wall time against the 10-minute target. DE alone does not reach
the noise level in 60 generations in 22 dimensions; the polish, a trust-region least-squares method on the
residual vector, takes it from DE's basin to the noise level (J ~ 1, as at the truth). The budget is set by the
10-minute target: more generations would still fit, but the polish already reaches J ~ 1, and the parameters it
leaves uncertain are those the identifiability analysis flags, which more generations cannot fix.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from .objective import UpdateObjective
from .parameters import ParameterSet

log = logging.getLogger(__name__)

#: default DE settings (see the module docstring and bench/bench_updating.py)
DEFAULT_MAXITER = 60
DEFAULT_POPSIZE = 10
DEFAULT_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class UpdateResult:
    names: tuple
    initial: dict
    updated: dict
    J_initial: float
    J_final: float
    residuals_initial: dict
    residuals_final: dict
    rel_std: dict
    sensitivity: dict
    max_correlation: dict
    identifiable: dict
    rig: object
    stats: dict = field(default_factory=dict)
    std: dict = field(default_factory=dict)      #: 1-sigma std in the parameter's unit (linearised)

    def to_dict(self):
        return {"parameters": {n: {"initial": self.initial[n], "updated": self.updated[n],
                                   "relative_std": self.rel_std[n],
                                   "std": self.std.get(n), "sensitivity": self.sensitivity[n],
                                   "max_correlation": self.max_correlation[n],
                                   "identifiable": self.identifiable[n]} for n in self.names},
                "objective": {"initial": self.J_initial, "final": self.J_final,
                              "definition": "mean over records of the mean-square residual in noise units "
                                            "(1 = at the noise level)"},
                "residuals_per_record": {"initial": self.residuals_initial, "final": self.residuals_final},
                "stats": self.stats}


class _DaskMap:
    def __init__(self, address):
        from distributed import Client
        self.client = Client(address)

    def __call__(self, func, iterable):
        futs = self.client.map(func, list(iterable), pure=False)
        return self.client.gather(futs)

    def close(self):
        self.client.close()


#: singular values of the noise-normalised sensitivity matrix below SV_FLOOR * s_max are floored there
SV_FLOOR = 1e-12


def identifiability(obj: UpdateObjective, z, rel_std_limit=0.25, h=1e-4, *, return_singular_values=False):
    """Per parameter (relative std, sensitivity norm, max |correlation|, identifiable, std in the parameter's unit)
    at the unit-cube point ``z``; see the module docstring. With ``return_singular_values``: (that dict, the
    singular values of the noise-normalised sensitivity matrix)."""
    p = len(z)
    r0 = obj.residual_vector(z)
    J = np.empty((r0.size, p))
    for j in range(p):
        zp, zm = z.copy(), z.copy()
        zp[j] = min(z[j] + h, 1.0)
        zm[j] = max(z[j] - h, 0.0)
        J[:, j] = (obj.residual_vector(zp) - obj.residual_vector(zm)) / (zp[j] - zm[j])
    # residual_vector is scaled by 1/sqrt(size * n_rec): undo to noise units for the covariance
    n_rec = len(obj.items)
    scale = np.concatenate([np.full(it["data"].size * (2 if it["kind"] == "frf" else 1),
                                    np.sqrt(it["data"].size * (2 if it["kind"] == "frf" else 1) * n_rec))
                            for it in obj.items])
    Jn, rn = J * scale[:, None], r0 * scale
    dof = max(rn.size - p, 1)
    s2 = float(rn @ rn / dof)
    # covariance from the SVD of the sensitivities, *without* truncating small singular values: a direction the
    # records cannot see (a near-null singular value, e.g. ply moduli trading off at constant EI) must give a
    # large std to every parameter in it, not be dropped (a truncated pseudo-inverse would report it as
    # well determined). Singular values are floored at SV_FLOOR * s_max only to keep the numbers finite.
    _, sv, Vt = np.linalg.svd(Jn, full_matrices=False)
    sv_eff = np.maximum(sv, SV_FLOOR * max(float(sv[0]) if sv.size else 0.0, 1e-300))
    cov = s2 * (Vt.T / sv_eff ** 2) @ Vt
    z_std = np.sqrt(np.clip(np.diag(cov), 0, None))
    d = np.where(z_std > 0, z_std, 1.0)
    corr = cov / np.outer(d, d)
    np.fill_diagonal(corr, 0.0)
    values = obj.params.values(z)
    out = {}
    for j, s in enumerate(obj.params.specs):
        rel = s.relative_std(z_std[j], values[s.name])
        sens = float(np.linalg.norm(Jn[:, j]))
        if sens < 1e-9:
            rel = float("inf")
        std = rel * abs(values[s.name]) if s.log else (s.hi - s.lo) * float(z_std[j])
        out[s.name] = (float(rel), sens, float(np.max(np.abs(corr[j]))) if p > 1 else 0.0, bool(rel <= rel_std_limit),
                       float(std) if sens >= 1e-9 else float("inf"))
    return (out, sv) if return_singular_values else out


def _initial_unit(params: ParameterSet, rig) -> tuple[np.ndarray, list]:
    """Unit-cube start point of the baseline rig: phases wrapped into [0, 360) deg, values outside the bounds
    clipped (returned as notes)."""
    z, notes = [], []
    for s in params.specs:
        v = rig.get(s.name)
        if s.name.endswith("unbalance_phase_deg"):
            v = v % 360.0
        zi = s.to_unit(v) if (v > 0 or not s.log) else -1.0
        if not 0.0 <= zi <= 1.0:
            notes.append(f"{s.name}: initial value {rig.get(s.name):.6g} lies outside the bounds "
                         f"[{s.lo:.6g}, {s.hi:.6g}]; DE starts from the nearest bound")
        z.append(min(max(zi, 0.0), 1.0))
    return np.array(z), notes


def update(rig, mset, names, *, bounds=None, seed: int = 0, workers: int = 1, dask: str | None = None,
           maxiter: int = DEFAULT_MAXITER, popsize: int = DEFAULT_POPSIZE, tol: float = DEFAULT_TOL,
           polish: bool = True, moving_base=False, rel_std_limit: float = 0.25) -> UpdateResult:
    """Identify ``names`` (rig vocabulary) from ``mset`` starting at ``rig``; see the module docstring.

    Parameters
    ----------
    rig : Rig
        Baseline model (the starting point; also the fixed values of every parameter not in ``names``).
    mset : MeasurementSet
        The records (FRF and fixed-base time records; moving-base ones with ``moving_base=True``).
    names : sequence of str
        Parameters to identify, e.g. :data:`~rotor_model.updating.parameters.TABLE3`.
    bounds : dict, optional
        ``name -> (lo, hi)`` overriding the registry's (Table 3) limits (SI, or the unit the name says).
    seed, workers, dask, maxiter, popsize, tol
        Differential evolution settings (scipy's meaning; ``popsize`` is a multiplier of ``len(names)``).
    polish : bool
        Finish with a bounded least-squares polish of the residual vector.

    Progress (one line per generation, ``generation k/maxiter: best J = ...``) goes to this module's logger.
    """
    params = ParameterSet.from_names(names, bounds, rig)
    obj = UpdateObjective(rig, mset, params, moving_base=moving_base)
    z0, notes = _initial_unit(params, rig)
    J0 = obj.value_of(rig)
    t0 = time.perf_counter()
    mapper = _DaskMap(dask) if dask else workers
    gen = [0]

    def cb(intermediate_result):
        gen[0] += 1
        log.info(f"generation {gen[0]}/{maxiter}: best J = {intermediate_result.fun:.6g} "
                     f"({time.perf_counter() - t0:.1f} s)")
        return False

    try:
        de = differential_evolution(obj, [(0.0, 1.0)] * len(names), seed=seed, maxiter=maxiter, popsize=popsize,
                                    tol=tol, polish=False, updating="deferred", workers=mapper, x0=z0, callback=cb,
                                    init="latinhypercube")
    finally:
        if dask:
            mapper.close()
    z = de.x
    t_de = time.perf_counter() - t0
    nfev_polish = 0
    polish_msg = None
    if polish:
        log.info(f"polish: least squares from J = {de.fun:.6g}")
        try:
            ls = least_squares(obj.residual_vector, z, bounds=(0.0, 1.0), x_scale=0.01, diff_step=1e-6,
                               max_nfev=50 * len(names))
            # ls.nfev excludes the finite-difference Jacobian evaluations (len(names) per Jacobian)
            nfev_polish = int(ls.nfev + (ls.njev or 0) * len(names))
            polish_msg = ls.message
            if obj(ls.x) <= obj(z):
                z = ls.x
        except (ValueError, np.linalg.LinAlgError) as exc:   # a rig the model rejects on the way: keep DE's
            polish_msg = f"polish stopped: {exc}"
    wall = time.perf_counter() - t0
    updated_rig = obj.rig_for(z)
    log.info(f"identifiability: sensitivities by central differences ({2 * len(names)} evaluations)")
    ident, sv = identifiability(obj, z, rel_std_limit, return_singular_values=True)
    values = params.values(z)
    return UpdateResult(names=tuple(names), initial={n: rig.get(n) for n in names}, updated=values,
                        J_initial=J0, J_final=obj(z), residuals_initial=obj.scores(rig),
                        residuals_final=obj.scores(updated_rig),
                        rel_std={n: v[0] for n, v in ident.items()}, sensitivity={n: v[1] for n, v in ident.items()},
                        max_correlation={n: v[2] for n, v in ident.items()},
                        identifiable={n: v[3] for n, v in ident.items()}, rig=updated_rig,
                        std={n: v[4] for n, v in ident.items()},
                        stats={"nfev": int(de.nfev + nfev_polish), "nfev_de": int(de.nfev),
                               "nfev_polish": nfev_polish, "generations": int(de.nit), "wall_s": wall,
                               "wall_de_s": t_de, "seed": seed, "maxiter": maxiter, "popsize": popsize, "tol": tol,
                               "polish": bool(polish), "polish_message": polish_msg,
                               "workers": workers if not dask else f"dask {dask}", "de_message": de.message,
                               "rel_std_limit": rel_std_limit, "notes": notes,
                               "sensitivity_singular_values": [float(v) for v in
                                                               sv],
                               "bounds": {sp.name: [sp.lo, sp.hi] for sp in params.specs},
                               "log_scaled": {sp.name: sp.log for sp in params.specs}})
