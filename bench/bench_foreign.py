"""Benchmark of the diagnosis on measurement sets this code did not fit with: runs
``onboard-rotor diagnose`` as a user would (a subprocess per set, ``--workers 2``), scores every report against
its truth (cause, location, size; :mod:`rotor_model.diagnosis.scoring`) and prints the confusion matrix, the hit
rates with Wilson 95 % intervals, the held-out J of the extended models and the time per diagnosis.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python bench/bench_foreign.py tests/data/ross_battery [--only ross_002,ross_016] \
        [--workers 2] [--out DIR] [--results bench/results/bench_foreign_ross.txt] [--resume]

A battery folder holds ``sets/<name>/`` (measurement sets) and ``truth/<name>.json`` (outside the sets, read only
after the diagnosis). The table goes to stdout and to ``--results`` (default
``bench/results/bench_foreign_<battery>.txt``), the per-set rows as JSON beside it. The machine is shared:
timings fluctuate. Targets: ROSS >= 80 % cause, >= 70 % location; realistic family >= 90 % cause,
>= 80 % location, both effects named on >= 60 % of the two-effect sets; no false cause on clean sets; held-out J
<= 2 on >= 80 % of the effect sets; <= 2 min per diagnosis.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotor_model.diagnosis.scoring import row_text, score, summarise, summary_text  # noqa: E402


def diagnose(set_dir: Path, out: Path, workers: int, extra=()):
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "rotor_model.cli", "diagnose", str(set_dir), "--out", str(out), "--workers",
           str(workers), "--no-figures", *extra]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    return time.perf_counter() - t0, p


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("battery", help="folder with sets/<name>/ and truth/<name>.json")
    ap.add_argument("--only", default=None, help="comma-separated set names")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="where the reports go (default: a temporary folder)")
    ap.add_argument("--results", default=None, help="table file (default bench/results/bench_foreign_<name>.txt)")
    ap.add_argument("--line-folds", action="store_true", help="pass --line-folds to the diagnosis")
    ap.add_argument("--resume", action="store_true",
                    help="keep the reports already in --out (a run that was stopped goes on where it stopped; "
                         "their times are the ones recorded then)")
    a = ap.parse_args(argv)
    bat = Path(a.battery)
    sets = sorted(p for p in (bat / "sets").iterdir() if (p / "measurement.json").is_file())
    if a.only:                   # in the order given (a run that may be stopped does the sets that matter first)
        by_name = {s.name: s for s in sets}
        sets = [by_name[n] for n in a.only.split(",") if n in by_name]
    if not sets:
        print(f"no measurement sets under {bat / 'sets'}", file=sys.stderr)
        return 2
    out_root = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_foreign_"))
    rows, lines, kept = [], [], []

    def say(s=""):
        print(s, flush=True)
        lines.append(s)

    say(f"battery {bat} ({len(sets)} sets), onboard-rotor diagnose --workers {a.workers}, reports in {out_root}")
    res = Path(a.results) if a.results else ROOT / "bench" / "results" / f"bench_foreign_{bat.name}.txt"
    res.parent.mkdir(parents=True, exist_ok=True)
    for sd in sets:
        truth = bat / "truth" / f"{sd.name}.json"
        rp = out_root / sd.name / "report.json"
        timing = out_root / sd.name / "bench_seconds.txt"
        if a.resume and rp.is_file() and timing.is_file():
            dt, p = float(timing.read_text()), subprocess.CompletedProcess([], 0, "", "")
            kept.append(json.loads(rp.read_text()).get("stats", {}).get("workers"))
        else:
            dt, p = diagnose(sd, out_root / sd.name, a.workers, ["--line-folds"] if a.line_folds else [])
            if rp.is_file():
                timing.write_text(f"{dt:.3f}\n")
        if p.returncode != 0 or not rp.is_file():
            tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["?"]
            say(f"{sd.name}: diagnose failed (exit {p.returncode}) after {dt:.0f} s: {tail[0]}")
            rows.append({"set": sd.name, "truth": "?", "cause": "error", "cause_hit": False, "seconds": dt,
                         "location_hit": None, "size_hit": None, "both_named": None})
            continue
        r = score(rp, truth)
        r.update({"set": sd.name, "seconds": dt})
        rows.append(r)
        say(row_text(r))
        # the rows so far, so that a stopped run still leaves what it measured
        res.with_suffix(".partial.json").write_text(json.dumps({"rows": rows}, indent=1, default=str))
    scored = [r for r in rows if r["truth"] != "?"]
    sm = summarise(scored)
    say()
    timing = f"workers {a.workers}, subprocess wall clock"
    if kept:
        # a report kept by --resume was made by another run: say how (its report records the workers it used)
        counts = Counter(kept)
        ran = len(rows) - len(kept)
        timing = ((f"workers {a.workers} for the {ran} sets diagnosed by this run; " if ran else "") +
                  f"{len(kept)} reports kept by --resume, made with workers " +
                  ", ".join(f"{'not recorded' if w is None else w} ({n})" for w, n in counts.items()) +
                  ", their time as recorded then, subprocess wall clock")
    for line in summary_text(scored, timing):
        say(line)
    errors = sum(r["cause"] == "error" for r in rows)
    if errors:
        say(f"failed diagnoses: {errors}")
    res.write_text("\n".join(lines) + "\n")
    res.with_suffix(".json").write_text(json.dumps({"summary": sm, "rows": rows}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
