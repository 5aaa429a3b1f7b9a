"""Benchmark of model updating: one objective evaluation, and a full 22-parameter update.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python bench/bench_updating.py [--workers 2] [--maxiter 60] [--popsize 10] \
        | tee bench/results/bench_updating.txt

(a) Wall time of one evaluation of the updating objective for the study's records (``frf_d2x``, ``frf_d2z``,
    ``run_992`` from :func:`rotor_model.updating.synth.synth`, 500 frequency lines to 250 Hz, 2001 time samples per
    channel), median over 20 points drawn uniformly in the unit cube of the 22 Table 3 parameters (what DE
    evaluates), with the breakdown: parameters -> rig (``Rig.with_params``), assembly (``build_model``), Ritz basis
    (eigen-solution to 1 kHz + static corrections), FRFs (reduced first-order modal solution of both records),
    unbalance (one reduced complex solve + the 1X time series).
(b) A full 22-parameter update (Table 3 parameters and bounds) from the default rig on a synthetic set made with
    a truth that differs from it (bearings -25..+40 %, unbalances and phases changed, moduli +-10 %; Poisson ratios
    and retardation times kept), with ``--workers 2``: wall time, evaluations, J before/after and the recovery
    table (true, initial, identified, relative std, identifiable).

The machine is shared: timings fluctuate; compare ratios within one run.
"""
from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotor_model.assembly import build_model  # noqa: E402
from rotor_model.measurements import read_measurement_set  # noqa: E402
from rotor_model.rig import load_rig  # noqa: E402
from rotor_model.updating import driver  # noqa: E402
from rotor_model.updating.driver import DEFAULT_MAXITER, DEFAULT_POPSIZE, update  # noqa: E402
from rotor_model.updating.fast import FastFixedBase  # noqa: E402
from rotor_model.updating.objective import UpdateObjective  # noqa: E402
from rotor_model.updating.parameters import TABLE3, ParameterSet  # noqa: E402
from rotor_model.updating.synth import synth  # noqa: E402

#: the benchmark's truth (differs from the default rig: bearings -25..+40 %, unbalances and phases, moduli +-10 %)
TRUTH = {"bearing1.kxx": 6.07e5, "bearing1.kzz": 2.37e5, "bearing1.dxx": 4.84e4, "bearing1.dzz": 9.26e3,
         "bearing2.kxx": 1.30e4, "bearing2.kzz": 7.5e3, "bearing2.dxx": 1.13e4, "bearing2.dzz": 1.43e3,
         "disk1.unbalance": 2.8e-3, "disk1.unbalance_phase_deg": 320.0, "disk2.unbalance": 1.2e-4,
         "disk2.unbalance_phase_deg": 250.0, "ud.E_l": 112e9, "ud.E_t": 118e9, "woven.E": 51e9,
         "ud.G_lt": 0.99e9, "woven.G_lt": 2.75e9}


class _Progress(logging.Handler):
    """Prints the updating driver's log messages, at most one 'generation' line every 15 s."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.last = 0.0

    def emit(self, record):
        msg = record.getMessage()
        if time.perf_counter() - self.last > 15 or not msg.startswith("generation"):
            print("    " + msg, flush=True)
            self.last = time.perf_counter()


def bench_objective(rig, mset, n: int = 20, seed: int = 0):
    ps = ParameterSet.from_names(TABLE3)
    obj = UpdateObjective(rig, mset, ps)
    rng = np.random.default_rng(seed)
    Z = rng.random((n, len(TABLE3)))
    obj(Z[0])                                     # warm-up (imports, caches)
    tot, parts = [], {"rig": [], "assembly": [], "basis": [], "frf": [], "unbalance": []}
    for z in Z:
        t0 = time.perf_counter()
        obj(z)
        tot.append(time.perf_counter() - t0)
    for z in Z:
        t0 = time.perf_counter()
        r = obj.rig_for(z)
        t1 = time.perf_counter()
        build_model(r, with_split=False)
        t2 = time.perf_counter()
        fb = FastFixedBase(r, obj.dofs, obj.f_max)   # builds the model again, then the basis
        t3 = time.perf_counter()
        for it in obj.items:
            if it["kind"] == "frf":
                fb.frf(it["speed"], it["f"], it["in_dof"], it["out"])
        t4 = time.perf_counter()
        for it in obj.items:
            if it["kind"] == "time":
                X = fb.unbalance(it["speed"], it["out"])
                ph = it["speed"] * it["t"]
                _ = X.real[:, None] * np.cos(ph)[None, :] - X.imag[:, None] * np.sin(ph)[None, :]
        t5 = time.perf_counter()
        parts["rig"].append(t1 - t0)
        parts["assembly"].append(t2 - t1)
        parts["basis"].append((t3 - t2) - (t2 - t1))
        parts["frf"].append(t4 - t3)
        parts["unbalance"].append(t5 - t4)
    med = float(np.median(tot))
    print("(a) one objective evaluation, records " + ", ".join(f"{it['id']} {it['data'].shape}" for it in obj.items))
    print(f"    median over {n} random points of the 22-parameter unit cube: {1e3 * med:.2f} ms "
          f"(min {1e3 * min(tot):.2f}, max {1e3 * max(tot):.2f} ms)")
    print(f"    Ritz basis size: {fb.T.shape[1]} of {fb.model.n_dof} DOF")
    for k, v in parts.items():
        m = float(np.median(v))
        print(f"    {k:10s} {1e3 * m:7.2f} ms  ({100 * m / med:4.0f} % of the median evaluation)")
    return med


def bench_update(rig, mset, workers: int, maxiter: int, popsize: int, seed: int):
    ps = ParameterSet.from_names(TABLE3)
    obj = UpdateObjective(rig, mset, ps)
    truth_rig = rig.with_params(TRUTH)
    J_truth = obj.value_of(truth_rig)
    print(f"\n(b) full update: {len(TABLE3)} Table 3 parameters, default bounds, from the default rig; "
          f"workers={workers}, popsize={popsize}, maxiter={maxiter}, seed={seed}")
    t0 = time.perf_counter()
    driver_log = logging.getLogger(driver.__name__)
    handler, level = _Progress(), driver_log.level
    driver_log.addHandler(handler)
    driver_log.setLevel(logging.INFO)
    try:
        res = update(rig, mset, list(TABLE3), seed=seed, workers=workers, maxiter=maxiter, popsize=popsize)
    finally:
        driver_log.removeHandler(handler)
        driver_log.setLevel(level)
    wall = time.perf_counter() - t0
    st = res.stats
    print(f"    wall time {wall:.1f} s (DE {st['wall_de_s']:.1f} s, {st['generations']} generations, "
          f"{st['nfev_de']} evaluations; polish {st['nfev_polish']} evaluations; identifiability + reports "
          f"{wall - st['wall_s']:.1f} s)")
    print(f"    evaluations: {st['nfev']} ({1e3 * st['wall_s'] / st['nfev']:.2f} ms wall per evaluation)")
    print(f"    J: initial {res.J_initial:.5g} -> final {res.J_final:.5g}; J at the truth {J_truth:.5g} "
          f"(the noise level)")
    print("    per record (initial -> final): " + ", ".join(
        f"{k} {res.residuals_initial[k]:.4g} -> {res.residuals_final[k]:.4g}" for k in res.residuals_final))
    sv = np.array(st["sensitivity_singular_values"])
    print(f"    singular values of the sensitivity matrix: max {sv[0]:.3g}, min {sv[-1]:.3g}; "
          f"{int(np.sum(sv > 1e-6 * sv[0]))} of {sv.size} above 1e-6 max")
    print("\n    recovery table (relative std: 1 sigma of ln(value) for log-scaled parameters, std/|value| "
          "otherwise; identifiable = relative std <= 0.25)")
    print(f"    {'parameter':28s} {'true':>11s} {'initial':>11s} {'identified':>11s} {'error':>8s} "
          f"{'rel. std':>9s} {'identifiable':>12s} {'|err|<3sd':>9s}")
    ok_all = True
    for n in TABLE3:
        tv = truth_rig.get(n)
        err = (res.updated[n] - tv) / abs(tv)
        rs = res.rel_std[n]
        ident = res.identifiable[n]
        in3 = abs(err) <= 3 * rs + 1e-3
        if ident:
            ok_all &= bool(in3)
        print(f"    {n:28s} {tv:11.4g} {rig.get(n):11.4g} {res.updated[n]:11.4g} {100 * err:+7.1f}% "
              f"{rs:9.3g} {'yes' if ident else 'no':>12s} {'yes' if in3 else 'no':>9s}")
    n_id = sum(res.identifiable.values())
    print(f"\n    {n_id} of {len(TABLE3)} parameters identifiable from these records; every identifiable one "
          f"within 3 reported std of the truth: {'yes' if ok_all else 'NO'}")
    print(f"    target: full update < 600 s on this 2-core machine: {'met' if wall < 600 else 'NOT met'} "
          f"({wall:.0f} s)")
    return res, wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--maxiter", type=int, default=DEFAULT_MAXITER)
    ap.add_argument("--popsize", type=int, default=DEFAULT_POPSIZE)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-update", action="store_true", help="only (a)")
    args = ap.parse_args(argv)
    rig = load_rig()
    print(f"bench_updating: {time.strftime('%Y-%m-%d %H:%M:%S')}, numpy {np.__version__}")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        synth(rig, d, values=TRUTH, noise=0.01, seed=0)      # records frf_d2x, frf_d2z, run_992; 500 lines
        print(f"synthetic set (1 % noise, seed 0) made in {time.perf_counter() - t0:.1f} s")
        mset = read_measurement_set(d, stations=rig.stations())
        bench_objective(rig, mset)
        if not args.skip_update:
            bench_update(rig, mset, args.workers, args.maxiter, args.popsize, args.seed)


if __name__ == "__main__":
    main()
