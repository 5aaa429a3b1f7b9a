"""Differential evolution (Storn & Price 1995, scipy) over a chosen parameter subset, then a local
least-squares polish and an identifiability analysis from the sensitivities at the optimum.

Parallel population evaluation: ``workers=N`` (processes on this machine) or ``dask=ADDRESS`` (an existing Dask
cluster, optional extra ``distributed``). Reproducible with ``seed`` (scipy's DE is deterministic for a given
seed, and the population is evaluated as a batch with ``updating='deferred'``).

Identifiability: J_s = d r / d z (central differences in unit-cube coordinates), covariance s^2 (J_s^T J_s)^+ with
s^2 = r.r/(N - p) in noise units; per parameter the relative standard deviation, the sensitivity norm, and the
largest correlation with another parameter. A parameter is reported ``poorly identifiable`` when its relative
std exceeds ``rel_std_limit`` (default 0.25), e.g. because the records are insensitive to it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from .objective import UpdateObjective
from .parameters import ParameterSet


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

    def to_dict(self):
        return {"parameters": {n: {"initial": self.initial[n], "updated": self.updated[n],
                                   "relative_std": self.rel_std[n], "sensitivity": self.sensitivity[n],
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


def identifiability(obj: UpdateObjective, z, rel_std_limit=0.25, h=1e-4):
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
    cov = s2 * np.linalg.pinv(Jn.T @ Jn, rcond=1e-12)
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
        out[s.name] = (float(rel), sens, float(np.max(np.abs(corr[j]))) if p > 1 else 0.0, bool(rel <= rel_std_limit))
    return out


def update(rig, mset, names, *, bounds=None, seed: int = 0, workers: int = 1, dask: str | None = None,
           maxiter: int = 60, popsize: int = 10, tol: float = 1e-6, polish: bool = True, moving_base=False,
           progress=None, rel_std_limit: float = 0.25) -> UpdateResult:
    """Identify ``names`` (rig vocabulary) from ``mset`` starting at ``rig``; see the module docstring."""
    params = ParameterSet.from_names(names, bounds)
    obj = UpdateObjective(rig, mset, params, moving_base=moving_base)
    z0 = np.clip(params.unit({n: rig.get(n) for n in names}), 0, 1)
    J0 = obj(z0)
    t0 = time.perf_counter()
    mapper = _DaskMap(dask) if dask else workers
    gen = [0]

    def cb(xk, convergence=None):
        gen[0] += 1
        if progress:
            progress(f"generation {gen[0]}/{maxiter}: best J = {obj(xk):.6g}")
        return False

    try:
        de = differential_evolution(obj, [(0.0, 1.0)] * len(names), seed=seed, maxiter=maxiter, popsize=popsize,
                                    tol=tol, polish=False, updating="deferred", workers=mapper, x0=z0, callback=cb,
                                    init="latinhypercube")
    finally:
        if dask:
            mapper.close()
    z = de.x
    nfev = de.nfev
    if polish:
        ls = least_squares(obj.residual_vector, z, bounds=(0.0, 1.0), x_scale=0.01, diff_step=1e-6,
                           max_nfev=50 * len(names))
        if obj(ls.x) <= obj(z):
            z = ls.x
        nfev += ls.nfev
    wall = time.perf_counter() - t0
    updated_rig = obj.rig_for(z)
    ident = identifiability(obj, z, rel_std_limit)
    return UpdateResult(names=tuple(names), initial={n: rig.get(n) for n in names}, updated=params.values(z),
                        J_initial=J0, J_final=obj(z), residuals_initial=obj.scores(rig),
                        residuals_final=obj.scores(updated_rig),
                        rel_std={n: v[0] for n, v in ident.items()}, sensitivity={n: v[1] for n, v in ident.items()},
                        max_correlation={n: v[2] for n, v in ident.items()},
                        identifiable={n: v[3] for n, v in ident.items()}, rig=updated_rig,
                        stats={"nfev": int(nfev), "generations": int(de.nit), "wall_s": wall, "seed": seed,
                               "workers": workers if not dask else f"dask {dask}", "de_message": de.message})
