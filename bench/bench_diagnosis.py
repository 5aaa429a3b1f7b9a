"""Benchmark of the discrepancy diagnosis: a hidden-effect battery, its confusion matrix, accuracy and the
time per diagnosis.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python bench/bench_diagnosis.py [--per-effect 3] [--seed 2026] [--workers 2] \
        [--root DIR] | tee bench/results/bench_diagnosis.txt

Sets come from :func:`rotor_model.diagnosis.battery.battery`: every effect id (``none`` and ``parameter_drift``
included) ``--per-effect`` times, each with its location, magnitude and noise seed drawn at random, made on the
66-element refinement of the rig by time integration at 0.25 ms with 1 % noise; the diagnosis sees the 33-element
baseline and the records only, and the truth file is read after the diagnosis. Targets: >= 90 % correct
causes, no false cause on ``none`` sets, < 3 min per diagnosis on this machine (2 cores, ``--workers 2``).
The machine is shared: timings fluctuate.
"""
from __future__ import annotations

import logging
import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotor_model.diagnosis.battery import battery, confusion_text, evaluate_battery  # noqa: E402
from rotor_model.effects import EFFECT_IDS  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-effect", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--root", default=None, help="battery folder (default: a temporary one); reused if present")
    a = ap.parse_args(argv)
    root = Path(a.root) if a.root else Path(tempfile.mkdtemp(prefix="diag_battery_"))
    t0 = time.perf_counter()
    pairs = battery(EFFECT_IDS, a.per_effect, root, seed=a.seed, reuse=True)
    t_gen = time.perf_counter() - t0
    print(f"battery: {len(pairs)} sets ({a.per_effect} per effect id, seed {a.seed}) in {root}, generated (or "
          f"reused) in {t_gen:.0f} s", flush=True)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
    res = evaluate_battery(pairs, workers=a.workers)
    print()
    print(confusion_text(res))
    none = [r for r in res if r["truth"] == "none"]
    false_none = [r for r in none if r["cause"] != "none"]
    times = sorted(r["seconds"] for r in res)
    gains = [r for r in res if r["truth"] != "none" and r["cause"] == r["truth"]]
    print(f"none sets: {len(none)}, false causes on them: {len(false_none)}")
    print(f"time per diagnosis (workers {a.workers}): median {times[len(times) // 2]:.1f} s, max {times[-1]:.1f} s, "
          f"mean {sum(times) / len(times):.1f} s")
    if gains:
        pos = sum(r["J_extended"] < r["J_baseline"] for r in gains)
        print(f"held-out gain positive on {pos}/{len(gains)} correctly diagnosed effect sets")
    wrong = [r for r in res if r["truth"] != r["cause"]]
    for r in wrong:
        print(f"wrong: {Path(r['set']).name}: truth {r['truth']}, cause {r['cause']} ({r['label']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
