"""Score the reports of a stopped bench_foreign run with the two-effect rule of the engine (55bbf25), applied to the
numbers each report records for its pairs (``two_effects.tried``): some reports of the 24 Dec 2026 run were written
by earlier versions of the rule (a held-out chi^2 gate, no effect-size share), and the rule is a function of those
numbers alone. A pair the rule does not name leaves the single effect as the extended model (its finding's
location, size and held-out J).

    python bench/bench_foreign_rescore.py REPORTS_RF REPORTS_ROSS > bench/results/bench_foreign_partial.txt
"""
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotor_model.diagnosis.engine import pair_named  # noqa: E402
from rotor_model.diagnosis.scoring import confusion_table, rate_text, score, summarise  # noqa: E402



def now_pair(r):
    rows = (r.get('two_effects') or {}).get('tried') or []
    best = None
    n_held = len(r["gain"]["held_out_records"]) or sum(v["use"] == "training" for v in r["records"].values())
    for t in rows:
        _, ok = pair_named(t["single_score"], t["score"], n_held, t["lr_vs_first"]["significant"],
                           t["lr_vs_second"]["significant"])
        if ok and (best is None or t['score'] < best['score']):
            best = t
    return best
for bat, d in (("realistic_family", sys.argv[1]), ("ross_battery", sys.argv[2])):
    rows = []
    for sd in sorted(Path(d).iterdir()):
        rp = sd / "report.json"
        if not rp.is_file():
            continue
        r = json.loads(rp.read_text())
        p = now_pair(r)
        causes = [r['cause']] + ([p['effects'][1]] if p else [])
        was = [c['effect'] for c in r.get('causes', [{'effect': r['cause']}])]
        r2 = dict(r, causes=[{'effect': c} for c in causes])
        if was != causes and len(was) > 1 and not p:
            # the report's pair is not named under the final rule: the single effect's fit (its finding) is the
            # extended model
            f = next(x for x in r['findings'] if x['effect'] == r['cause'])
            r2['extended_model'] = {}
            r2['gain'] = dict(r['gain'], extended=f['J_held_out'])
        s = score(r2, ROOT / "tests" / "data" / bat / "truth" / f"{sd.name}.json")
        timing = sd / "bench_seconds.txt"
        s.update(set=sd.name, named="+".join(causes), was="+".join(was),
                 seconds=float(timing.read_text()) if timing.is_file() else r["stats"]["seconds"])
        rows.append(s)
    print(f"== {bat}: {len(rows)} sets")
    for s in rows:
        print(f"{s['set']}: truth {s['truth']}, named {s['named']}" + (f" (report: {s['was']})" if s['was'] != s['named'] else "") +
              f"; cause {'right' if s['cause_hit'] else 'WRONG'}, location {s['location_hit']}, size {s['size_hit']}, both {s['both_named']}, explained {s['explained']}, held-out J {s['J_held_out']:.3g}, {s['seconds']:.0f} s")
    sm = summarise(rows)
    print(confusion_table(sm['confusion']))
    for k in ('cause', 'cause_in_list', 'outside_list_unexplained', 'location', 'size', 'both_named'):
        print(rate_text(k, sm[k]))
    print(f"false cause on clean sets: {sm['false_cause_on_clean']} of {sm['clean_sets']}")
    eff = [r for r in rows if r['truth'] != 'none']
    print(f"held-out J <= 2 on effect sets: {sum(r['J_held_out'] <= 2 for r in eff)}/{len(eff)}")
    ts = sorted(r['seconds'] for r in rows)
    print(f"time (workers 1, beside other jobs): median {statistics.median(ts):.0f} s, max {ts[-1]:.0f} s")
