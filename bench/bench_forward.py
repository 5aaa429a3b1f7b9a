"""Benchmark of the diagnosis' forward model: the time of one evaluation (every record of a set predicted for one
rig, as a fit's least-squares step asks it) for the baseline and one candidate of every effect id, at the
candidate's start and its largest size, optionally against another checkout of the package in the same run.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python bench/bench_forward.py [--set tests/data/realistic_family/sets/rf_013] \
        [--repeat 40] [--ref DIR] | tee bench/results/bench_forward.txt

``--ref DIR``: a directory holding another version of the package (``DIR/rotor_model``, e.g. ``git worktree add
/tmp/ref HEAD~1``); its times are measured in a subprocess, alternating with this checkout's, round by round, and
the ratio ref / this is printed per case, so that the two are compared under the same load. The machine is
shared: a ratio is the median over ``--rounds`` rounds.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cases(rig):
    """(name, candidate or None, values) for the baseline and each effect id's first candidate, at its start and
    at the upper bound of its size parameters (the stiffest cubic, the deepest crack)."""
    from rotor_model.diagnosis.candidates import candidates
    from rotor_model.effects import searched_ids
    out = [("baseline", None, {})]
    for eff in searched_ids():
        cs = candidates(rig, eff)
        c = cs[0]
        out.append((f"{eff} start", c, {p.name: p.start for p in c.params}))
        out.append((f"{eff} high", c, {p.name: (p.hi if p.log else p.start) for p in c.params}))
    return out


def time_cases(set_dir: str, repeat: int) -> dict:
    """Name -> seconds per evaluation (best of three batches of ``repeat``)."""
    from rotor_model.diagnosis.engine import Problem
    from rotor_model.updating.jobs import load_set
    rig, _, mset = load_set(set_dir)
    P = Problem(rig, mset)
    out = {}
    for name, c, vals in cases(rig):
        r = P.structure(c).with_params(vals) if c is not None else rig
        lin = not (c is not None and c.nonlinear_unbalance)
        lin_eff = bool(c is not None and c.linear_effects)
        _, _, basis = P.predict(r, linear=lin, linear_effects=lin_eff)
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(repeat):
                P.predict(r, basis=basis, linear=lin, linear_effects=lin_eff)
            best = min(best, (time.perf_counter() - t0) / repeat)
        out[name] = best
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default=str(ROOT / "tests/data/realistic_family/sets/rf_013"))
    ap.add_argument("--repeat", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--ref", default=None, help="a directory holding another version of rotor_model")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)      # the subprocess' output
    a = ap.parse_args(argv)
    if a.json:
        print(json.dumps(time_cases(a.set, a.repeat)))
        return 0
    sys.path.insert(0, str(ROOT))
    here, ref = [], []
    for _ in range(a.rounds):
        here.append(time_cases(a.set, a.repeat))
        if a.ref:
            cmd = [sys.executable, str(Path(__file__).resolve()), "--json", "--set", a.set, "--repeat", str(a.repeat)]
            res = subprocess.run(cmd, cwd=a.ref, env={**os.environ, "PYTHONPATH": str(a.ref)},
                                 capture_output=True, text=True, check=True)
            ref.append(json.loads(res.stdout.strip().splitlines()[-1]))
    print(f"# forward evaluations of {a.set}: ms per evaluation (best of 3 x {a.repeat}), median over "
          f"{a.rounds} rounds" + (f"; ref = {a.ref}" if a.ref else ""))
    print(f"{'case':40s} {'this':>9s}" + (f" {'ref':>9s} {'ref/this':>9s}" if a.ref else ""))
    for name in here[0]:
        h = statistics.median(x[name] for x in here) * 1e3
        line = f"{name:40s} {h:9.2f}"
        if a.ref:
            r = statistics.median(x[name] for x in ref) * 1e3
            line += f" {r:9.2f} {r / h:9.2f}"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
