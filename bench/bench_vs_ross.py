"""Speed against ROSS 3.1 (``ross-rotordynamics``) on the default rig: the same analyses, timed in one run.

A benchmark, never a CI test. It needs a Python >= 3.13 environment with ROSS 3.1 and numpy/scipy (the
project's own dependencies). Run from the repository root::

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD nice -n 10 /work/ross-venv/bin/python bench/bench_vs_ross.py

(``--repeats N``, default 3; the best of the repeats is kept for each side). It prints the table
``analysis | ROSS s | here s | ratio`` and writes it to ``bench/results/bench_vs_ross.txt``. The ROSS rotor is
``tools/ross_rig.py`` (the default rig in ROSS's elements, validated there against ``modal``). Every analysis
runs once untimed on both sides first (ROSS's numba JIT takes ~6 s on its first modal call). Both sides start
from an already built model (``rotor_model.assembly.build_model`` / ``ross.Rotor``). What each row times:

1-2. modal at 992 rpm: ``Rotor.run_modal(speed)`` (ROSS defaults: 12 modes from ARPACK shift-invert, k = 24
   eigenvalues; its memo cache is cleared before every call) vs ``modal(model, speed, n_modes=12)`` (the 12
   lowest modes, ARPACK shift-invert about 0). A second row gives ROSS's dense solve of all modes
   (``sparse=False``) vs ``modal(model, speed)`` (all modes, dense LAPACK). Both sides run LAPACK's dgeev
   (O(n^3)), on 408 states there and 272 here: the ratio of that row is the cube of the size ratio, (408/272)^3 =
   3.4, whatever either side adds around it; no exact solver for every mode does less work.
3. full-order 10 s / 1 ms time response of the unbalance at 992 rpm: ``Rotor.run_time_response`` (lsim of the
   full 408-state model, ROSS's default method) vs ``simulate(model, speed, 10, dt=1e-3)`` (full order, 272 states).
4. FRF at 1,000 lines 0-250 Hz at rest: ``Rotor.run_freq_response(speed_range, speed=0)`` (ROSS computes every
   input/output pair in one sweep; its memo cache is cleared before every call) vs ``frf`` for the two impact
   directions at D2 (x, z) on the four probes.
5. unbalance response over 100 speeds 10-1500 rpm: ``Rotor.run_unbalance_response`` with both disks' unbalances
   (ROSS solves the full transfer matrix at each speed, then multiplies it by the force; cache cleared) vs
   ``unbalance_response(model, speed)`` at each speed.
6. reduced-order 10 s / 1 ms time response at 992 rpm: ROSS's pseudo-modal reduction (``model_reduction=
   {"method": "pseudomodal", "num_modes": N}``, which ROSS integrates with its Newmark scheme) with N = the
   number of ROSS undamped modes below 1 kHz, vs ``simulate(..., reduction=1000.0)`` (modes below 1 kHz plus
   static corrections).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))
warnings.filterwarnings("ignore")

import ross_rig

from rotor_model.assembly import build_model
from rotor_model.rig import default_rig
from rotor_model.solvers.frequency import frf, modal, unbalance_response
from rotor_model.solvers.time_response import simulate

RPM = 992.0
W = RPM * math.pi / 30


def best(fn, repeats):
    ts = []
    for _ in range(repeats):
        with contextlib.redirect_stdout(io.StringIO()):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return min(ts)


def profile_top(fn, n=8):
    import cProfile
    import pstats
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    out = io.StringIO()
    st = pstats.Stats(pr, stream=out)
    st.sort_stats("tottime").print_stats(n)
    keep = [ln.replace(str(ROOT) + "/", "").replace(sys.prefix + "/", "")
            for ln in out.getvalue().splitlines() if ln.strip() and not ln.lstrip().startswith(("Ordered", "List"))]
    return "\n".join(keep)


def ross_unbalance_force(rotor, rig, t):
    """(n_t, ndof) unbalance forces of the rig's disks in ROSS axes (phase + 90 deg, see tools/ross_rig.py)."""
    F = np.zeros((t.size, rotor.ndof))
    for d in rig.disks:
        a = d.unbalance * W ** 2
        ph = math.radians(d.unbalance_phase_deg) + math.pi / 2
        n0 = ross_rig.NDOF * (d.node - 1)
        F[:, n0] += a * np.cos(W * t + ph)
        F[:, n0 + 1] += a * np.sin(W * t + ph)
    return F


def ross_modes_below(rotor, f_max):
    from scipy.linalg import eigh
    lam = eigh(rotor.K(0.0), rotor.M(0.0), eigvals_only=True)
    return int(np.sum(np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi) < f_max))


def cases(rig, model, rotor):
    t = np.arange(10001) * 1e-3
    F = ross_unbalance_force(rotor, rig, t)
    f = np.linspace(0.0, 250.0, 1000)
    speeds_rpm = np.linspace(10.0, 1500.0, 100)
    sw = speeds_rpm * math.pi / 30
    n_red = ross_modes_below(rotor, 1000.0)
    ub_nodes = [d.node - 1 for d in rig.disks]
    ub_mag = [d.unbalance for d in rig.disks]
    ub_ph = [math.radians(d.unbalance_phase_deg) + math.pi / 2 for d in rig.disks]
    def ross_frf():
        rotor._run_freq_response.cache_clear()    # memoised per rotor, like run_modal
        rotor.run_freq_response(speed_range=2 * np.pi * f, speed=0.0)

    def ross_unbalance():
        rotor._run_freq_response.cache_clear()    # run_unbalance_response goes through run_freq_response
        rotor.run_unbalance_response(ub_nodes, ub_mag, ub_ph, speed_range=sw)

    def here_frf():
        for d in ("x", "z"):
            frf(model, 0.0, f, ("D2", d))

    def ross_modal(**kw):
        rotor.run_modal.cache_clear()         # run_modal is memoised per rotor: time the solve, not the cache
        rotor.run_modal(W, **kw)

    return [
        ("modal at 992 rpm, 12 lowest modes (ARPACK on both sides)", ross_modal,
         lambda: modal(model, W, n_modes=12)),
        ("modal at 992 rpm, all modes (ROSS sparse=False)", lambda: ross_modal(sparse=False),
         lambda: modal(model, W)),
        ("full-order 10 s / 1 ms time response", lambda: rotor.run_time_response(W, F, t),
         lambda: simulate(model, W, 10.0, dt=1e-3)),
        ("FRF at 1,000 lines", ross_frf, here_frf),
        ("unbalance response (100 speeds)",
         ross_unbalance,
         lambda: [unbalance_response(model, s) for s in sw]),
        (f"reduced-order 10 s / 1 ms time response (ROSS pseudo-modal {n_red} modes, Newmark)",
         lambda: rotor.run_time_response(W, F, t, model_reduction={"method": "pseudomodal", "num_modes": n_red}),
         lambda: simulate(model, W, 10.0, dt=1e-3, reduction=1000.0)),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", type=int, nargs="*", help="row numbers (1-6) to run")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile of our side for rows below 5x")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "bench_vs_ross.txt"))
    a = ap.parse_args(argv)
    import ross
    rig = default_rig()
    model = build_model(rig)
    rotor = ross_rig.build_rotor(rig)
    rows = []
    for i, (name, fr, fh) in enumerate(cases(rig, model, rotor), start=1):
        if a.only and i not in a.only:
            continue
        with contextlib.redirect_stdout(io.StringIO()):
            fr()                              # warm-up, not timed: ROSS's numba JIT (~6 s on the first modal)
            fh()                              # and our compiled kernel's first load
        tr = best(fr, a.repeats)
        th = best(fh, a.repeats)
        rows.append((name, tr, th, tr / th))
        print(f"{name}: ROSS {tr:.4f} s, here {th:.4f} s, ratio {tr / th:.1f}", flush=True)
    head = (f"bench_vs_ross: default rig, ROSS {ross.__version__} vs onboard-rotor, best of {a.repeats}, "
            f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    lines = [head, "", "| analysis | ROSS s | here s | ratio |", "|---|---|---|---|"]
    lines += [f"| {n} | {tr:.4f} | {th:.4f} | {r:.1f}x |" for n, tr, th, r in rows]
    below = [n for n, _, _, r in rows if r < 5]
    lines += ["", "target ratio >= 5 on every row: " + ("met" if not below else "NOT met on: " + "; ".join(below))]
    if below and not a.no_profile:
        lines += ["", "cProfile of our side (one call, top entries by own time) for the rows below 5x:"]
        for name, _, fh in cases(rig, model, rotor):
            if name in below:
                lines += ["", f"--- {name}", profile_top(fh)]
    text = "\n".join(lines) + "\n"
    print(text)
    if not a.only:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
