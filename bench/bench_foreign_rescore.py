"""Score the reports of bench_foreign runs with the engine's two-effect rule (:func:`engine.pair_named`), applied to
the numbers each report records for its pairs (``two_effects.tried``): reports written by earlier versions of the
rule (a held-out chi^2 gate, no effect-size share) are scored as the rule stands, which is a function of those
numbers alone. A pair the rule does not name leaves the single effect as the extended model (its finding's
location, size and held-out J). Sets whose reports are gone can come from an earlier table of this script
(``--earlier``: its per-set rows, read back by :func:`scoring.parse_row_text`); a report in the folders wins.

    python bench/bench_foreign_rescore.py --rf REPORTS_RF --ross REPORTS_ROSS [--earlier TABLE.txt ...] \
        [--timing "workers 1, two at a time"] > bench/results/bench_foreign_<date>.txt
"""
import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotor_model.diagnosis.engine import noise_spread, pair_named  # noqa: E402
from rotor_model.diagnosis.scoring import parse_row_text, row_text, score, summary_text  # noqa: E402

BATTERIES = (("realistic_family", "rf"), ("ross_battery", "ross"))


def now_pair(r):
    rows = (r.get('two_effects') or {}).get('tried') or []
    best = None
    held = r["gain"]["held_out_records"] or [k for k, v in r["records"].items() if v["use"] == "training"]
    n_held = len(held)
    spread = noise_spread([r["records"][k]["n_numbers"] for k in held])
    for t in rows:
        _, ok = pair_named(t["single_score"], t["score"], n_held, t["lr_vs_first"]["significant"],
                           t["lr_vs_second"]["significant"], spread)
        if ok and (best is None or t['score'] < best['score']):
            best = t
    return best


def rescore(report_dir: Path, truth: Path) -> dict:
    r = json.loads((report_dir / "report.json").read_text())
    p = now_pair(r)
    causes = [r['cause']] + ([p['effects'][1]] if p else [])
    was = [c['effect'] for c in r.get('causes', [{'effect': r['cause']}])]
    r2 = dict(r, causes=[{'effect': c} for c in causes])
    if was != causes and len(was) > 1 and not p:
        # the report's pair is not named under the rule: the single effect's fit (its finding) is the extended model
        f = next(x for x in r['findings'] if x['effect'] == r['cause'])
        r2['extended_model'] = {}
        r2['gain'] = dict(r['gain'], extended=f['J_held_out'])
    s = score(r2, truth)
    timing = report_dir / "bench_seconds.txt"
    s.update(set=report_dir.name, named="+".join(causes), was="+".join(was),
             seconds=float(timing.read_text()) if timing.is_file() else r["stats"]["seconds"])
    return s


def earlier_rows(paths, prefix: str) -> dict:
    out = {}
    for p in paths:
        for line in Path(p).read_text().splitlines():
            if line.startswith(prefix + "_") and ": truth " in line:
                row = parse_row_text(line)
                out[row["set"]] = dict(row, source=Path(p).name)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rf", help="report folders of the realistic family (one per set)")
    ap.add_argument("--ross", help="report folders of the ROSS battery")
    ap.add_argument("--earlier", nargs="*", default=[], help="earlier tables of this script, for sets with no report")
    ap.add_argument("--timing", default="workers 1, two at a time", help="how the diagnoses were run")
    a = ap.parse_args(argv)
    for bat, prefix in BATTERIES:
        rows = earlier_rows(a.earlier, prefix)
        d = getattr(a, prefix)
        n_earlier = len(rows)
        for sd in (sorted(Path(d).iterdir()) if d else []):
            if (sd / "report.json").is_file():
                if sd.name in rows:
                    n_earlier -= 1
                rows[sd.name] = rescore(sd, ROOT / "tests" / "data" / bat / "truth" / f"{sd.name}.json")
        if not rows:
            continue
        rows = [rows[k] for k in sorted(rows)]
        print(f"== {bat}: {len(rows)} sets ({n_earlier} from earlier tables, {len(rows) - n_earlier} from reports)")
        for s in rows:
            print(row_text(s))
        for line in summary_text(rows, a.timing):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
