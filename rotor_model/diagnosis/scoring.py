"""Scoring a diagnosis against a truth the way a user needs it: the cause, the location and the size, with a
confidence interval for each hit rate over a battery (reads ``report.json``, format ``rotor-diagnosis/1`` or
``/2``, and a truth file; never used by the diagnosis itself).

Truth files (normalised by :func:`load_truth` to ``[{"effect", "location", "size"}, ...]``, empty for a clean
set):

* ``{"cause": id, "location": {...}, "size": {...}}`` (the ROSS battery);
* ``{"causes": [{"effect_id": id, "location": {...}, "size": {...}}, ...]}`` (the realistic family; two
  effects at once possible);
* ``{"case": {"effect": id, "effect_table": {...}}}`` (the project's own battery, :mod:`battery`).

Rules (each a hit, a miss, or not scored when the truth or the report has nothing to compare):

* **cause**: the report's ``cause`` is one of the truth's effects (``none`` for a clean set). With two true
  effects, ``both_named`` also asks that the report name every one (``causes`` if the report lists several,
  else its cause).
* **location** (scored only when the named cause is right and the truth has a location): a bearing or a disk
  must be the same one (``bearing1`` = station ``B1``, ``disk2`` = ``D2``); a node within +-1 node; an element
  within +-1 element; a node against an element: within +-1 of the element's two nodes (element e spans nodes e
  and e + 1).
* **size** (scored when the cause is right and a size of the same meaning is in both): within a factor 1.5.
  Quantities compared, per effect (report key: truth key(s)): added_mass ``mass_kg``; base_flexibility
  ``mass_kg`` (truth: the mean of ``mass_x_kg``, ``mass_z_kg`` if given per axis); bearing_cross_coupling the
  larger of ``|kxz|``, ``|kzx|``; bearing_nonlinearity ``k3`` (truth: the larger of per-axis values);
  misalignment ``force_N`` (truth: ``force_N`` or the modulus of ``force_x_N``, ``force_z_N``);
  breathing_crack ``depth`` (the relative EI loss over an element; truth: ``depth``, or a part-element crack of
  loss kappa_t over a fraction l/L of the element, compliance-equivalent to kappa / (1 - kappa) = (l / L)
  kappa_t / (1 - kappa_t)); shaft_bow ``amplitude_m``; disk_skew ``angle_rad``; stiffness_asymmetry ``ratio``.
  A truth size of another meaning (ROSS's crack depth over the diameter, a misalignment given as an offset) is
  not scored, and the bench says how many were.

Confidence intervals: Wilson's score interval at 95 % (z = 1.96) for k hits out of n: (p + z^2/2n +- z
sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n), p = k / n; it stays inside [0, 1] and is not degenerate
at k = 0 or k = n (Wilson 1927, J. Am. Stat. Assoc. 22, 209).
"""
from __future__ import annotations

import json
import math
import re
import statistics
from pathlib import Path

from ..errors import AnalysisError
from ..effects import effect_ids

Z95 = 1.959963984540054
FACTOR = 1.5


def wilson(k: int, n: int, z: float = Z95):
    """(low, high) of Wilson's score interval for k successes in n trials; (0, 1) for n = 0."""
    if n < 0 or k < 0 or k > n:
        raise AnalysisError(f"wilson: expected 0 <= k <= n, got k = {k}, n = {n}")
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


# ---- truth -------------------------------------------------------------------------------------------------------
def load_truth(path_or_dict) -> list:
    """The truth's effects: ``[{"effect", "location", "size"}, ...]`` (``[]`` for a clean set)."""
    d = path_or_dict if isinstance(path_or_dict, dict) else json.loads(Path(path_or_dict).read_text())
    if "causes" in d and isinstance(d["causes"], list):
        out = [{"effect": c.get("effect_id", c.get("effect")), "location": dict(c.get("location") or {}),
                "size": dict(c.get("size") or {})} for c in d["causes"]]
    elif "cause" in d:
        out = [{"effect": d["cause"], "location": dict(d.get("location") or {}), "size": dict(d.get("size") or {})}]
    elif "case" in d:
        c = d["case"]
        tab = dict(c.get("effect_table") or {})
        if not tab and c["effect"] == "bearing_cross_coupling":
            # the own battery writes a cross coupling as values of the bearing ("bearing2.kxz"), not as a table
            cross = {k: v for k, v in (c.get("values") or {}).items() if k.endswith((".kxz", ".kzx"))}
            if cross:
                tab = {"bearing": next(iter(cross)).split(".")[0],
                       **{k.split(".")[1]: v for k, v in cross.items()}}
        loc = {k: tab[k] for k in ("node", "element", "bearing", "disk") if k in tab}
        out = [{"effect": c["effect"], "location": loc, "size": tab}]
    else:
        raise AnalysisError("truth: expected a 'cause', 'causes' or 'case' field, got " + ", ".join(sorted(d)))
    return [c for c in out if c["effect"] not in (None, "none")]


# ---- location ----------------------------------------------------------------------------------------------------
def _named(loc, kind):
    """'bearing1'/'disk2' from a location's bearing/disk or its station (B1, D2)."""
    v = loc.get(kind)
    if v is not None:
        v = str(v)
        return v if v.startswith(kind) else f"{kind}{v.lstrip('BD')}"
    st = str(loc.get("station", ""))
    prefix = {"bearing": "B", "disk": "D"}[kind]
    if len(st) >= 2 and st[0] == prefix and st[1:].isdigit():
        return f"{kind}{st[1:]}"
    return None


def location_hit(report_loc: dict, truth_loc: dict):
    """True/False, or None when the truth has no location to score. A bearing or disk (named, or as a station)
    is compared by name when both sides give one; otherwise nodes and elements (the truth's node first)."""
    rl, tl = report_loc or {}, truth_loc or {}
    for kind in ("bearing", "disk"):
        t, r = _named(tl, kind), _named(rl, kind)
        if t is not None and r is not None:
            return r == t
        if t is not None and "node" not in tl:
            return False                       # a bearing effect reported without a bearing or node
    tn, te = tl.get("node"), tl.get("element")
    rn, re_ = rl.get("node"), rl.get("element")
    if tn is not None:
        if rn is not None:
            return abs(int(rn) - int(tn)) <= 1
        if re_ is not None:                    # element e spans nodes e, e + 1
            return int(tn) - 2 <= int(re_) <= int(tn) + 1
        return False
    if te is not None:
        if re_ is not None:
            return abs(int(re_) - int(te)) <= 1
        if rn is not None:
            return int(te) - 1 <= int(rn) <= int(te) + 2
        return False
    return None


# ---- size --------------------------------------------------------------------------------------------------------
def _get(d, *keys):
    for k in keys:
        if k in d and isinstance(d[k], (int, float)) and not isinstance(d[k], bool):
            return float(d[k])
    return None


def _truth_size(effect, s):
    if effect == "added_mass":
        return _get(s, "mass_kg", "mass", "m_kg")
    if effect == "base_flexibility":
        m = _get(s, "mass_kg", "mass")
        if m is None and _get(s, "mass_x_kg") is not None and _get(s, "mass_z_kg") is not None:
            m = 0.5 * (_get(s, "mass_x_kg") + _get(s, "mass_z_kg"))
        return m
    if effect == "bearing_cross_coupling":
        v = [x for x in (_get(s, "kxz_N_m", "kxz_N_per_m", "kxz"), _get(s, "kzx_N_m", "kzx_N_per_m", "kzx"))
             if x is not None]
        return max(abs(x) for x in v) if v else None
    if effect == "bearing_nonlinearity":
        v = [x for x in (_get(s, "k3_N_m3", "k3_N_per_m3", "k3"), _get(s, "k3x_N_m3"), _get(s, "k3z_N_m3"))
             if x is not None]
        return max(abs(x) for x in v) if v else None
    if effect == "misalignment":
        f = _get(s, "force_N", "force")
        if f is None and _get(s, "force_x_N") is not None:
            f = math.hypot(_get(s, "force_x_N"), _get(s, "force_z_N") or 0.0)
        return f
    if effect == "breathing_crack":
        k = _get(s, "depth")
        kt, frac = _get(s, "bending_stiffness_loss_open"), _get(s, "length_over_element")
        if k is None and kt is not None and frac is not None and kt < 1:
            r = frac * kt / (1 - kt)
            k = r / (1 + r)
        return k
    if effect == "shaft_bow":
        return _get(s, "amplitude_m", "amplitude")
    if effect == "disk_skew":
        return _get(s, "angle_rad", "angle")
    if effect == "stiffness_asymmetry":
        return _get(s, "ratio")
    return None


def _report_size(effect, p):
    if effect == "bearing_cross_coupling":
        v = [x for x in (_get(p, "kxz_N_per_m"), _get(p, "kzx_N_per_m")) if x is not None]
        return max(abs(x) for x in v) if v else None
    key = {"added_mass": "mass_kg", "base_flexibility": "mass_kg", "bearing_nonlinearity": "k3_N_per_m3",
           "misalignment": "force_N", "breathing_crack": "depth", "shaft_bow": "amplitude_m",
           "disk_skew": "angle_rad", "stiffness_asymmetry": "ratio"}.get(effect)
    return None if key is None else _get(p, key)


def size_hit(effect, report_params: dict, truth_size: dict, factor: float = FACTOR):
    """True/False (within ``factor`` either way), or None when there is no size of the same meaning."""
    t, r = _truth_size(effect, truth_size or {}), _report_size(effect, report_params or {})
    if t is None or r is None or t == 0:
        return None
    q = abs(r) / abs(t)
    return 1.0 / factor <= q <= factor


# ---- one report --------------------------------------------------------------------------------------------------
def _finding(report, effect):
    for f in report.get("findings", []):
        if f.get("effect") == effect:
            return f
    return None


def _outside_list(true_ids) -> list:
    """The truths the tool has no candidate for (ROSS's rub)."""
    return [t for t in true_ids if t not in effect_ids()]


def score(report, truth) -> dict:
    """Score one report (dict or path to report.json) against one truth (dict or path): ``{"truth", "cause",
    "cause_hit", "both_named", "location_hit", "size_hit", "explained", "J_held_out"}`` (None = not scored)."""
    rep = report if isinstance(report, dict) else json.loads(Path(report).read_text())
    tr = load_truth(truth)
    true_ids = [c["effect"] for c in tr] or ["none"]
    cause = rep.get("cause")
    named = rep.get("causes") if isinstance(rep.get("causes"), list) else [cause]
    named = [c if isinstance(c, str) else c.get("effect") for c in named]
    hit = cause in true_ids
    # a truth the tool has no candidate for (ROSS's rub) is handled right when the report says the records are
    # not explained, whatever it names (the target: "reported with explained: false")
    outside = _outside_list(true_ids)
    out = {"truth": "+".join(true_ids), "cause": cause, "named": "+".join(str(c) for c in named), "cause_hit": hit,
           "outside_list": bool(outside), "outside_handled": (rep.get("explained") is False) if outside else None,
           "both_named": (all(t in named for t in true_ids) if len(true_ids) > 1 else None),
           "location_hit": None, "size_hit": None,
           "explained": rep.get("explained"), "J_held_out": (rep.get("gain") or {}).get("extended")}
    if hit and cause not in ("none", "parameter_drift"):
        t = next(c for c in tr if c["effect"] == cause)
        ext = rep.get("extended_model") or {}
        params = ext.get("parameters") if ext.get("effect") == cause else None
        if not params:
            f = _finding(rep, cause)
            params = (f or {}).get("parameters") or {}
        out["location_hit"] = location_hit(params.get("location") or {}, t["location"])
        out["size_hit"] = size_hit(cause, params, t["size"])
    return out


# ---- a battery ---------------------------------------------------------------------------------------------------
def _rate(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None]
    k, n = sum(bool(v) for v in vals), len(vals)
    lo, hi = wilson(k, n)
    return {"hits": k, "n": n, "rate": (k / n if n else None), "ci95": [lo, hi]}


def summarise(rows) -> dict:
    """Hit rates with Wilson 95 % intervals and the confusion matrix (truth -> named cause) of scored rows.
    ``cause`` counts every set; ``cause_in_list`` only those whose truth has a candidate, and
    ``outside_list_unexplained`` the others reported ``explained: false``."""
    conf = {}
    for r in rows:
        conf.setdefault(r["truth"], {}).setdefault(r["cause"], 0)
        conf[r["truth"]][r["cause"]] += 1
    clean = [r for r in rows if r["truth"] == "none"]
    inside = [r for r in rows if not r.get("outside_list")]
    # sets named with two effects, and those whose second one the truth does not hold
    pairs = [r for r in rows if len(str(r.get("named") or "").split("+")) > 1]
    false2 = [r for r in pairs if str(r["named"]).split("+")[1] not in str(r["truth"]).split("+")]
    return {"n_sets": len(rows), "cause": _rate(rows, "cause_hit"), "cause_in_list": _rate(inside, "cause_hit"),
            "outside_list_unexplained": _rate(rows, "outside_handled"), "location": _rate(rows, "location_hit"),
            "size": _rate(rows, "size_hit"), "both_named": _rate(rows, "both_named"),
            "false_cause_on_clean": sum(r["cause"] != "none" for r in clean), "clean_sets": len(clean),
            "named_two": len(pairs), "false_second": len(false2), "confusion": conf}


def confusion_table(conf: dict) -> str:
    truths = sorted(conf)
    named = sorted({c for v in conf.values() for c in v})
    w = max([len(t) for t in truths + named] + [5])
    lines = ["truth \\ named".ljust(w) + " | " + " ".join(n[:12].rjust(12) for n in named)]
    for t in truths:
        lines.append(t.ljust(w) + " | " + " ".join(str(conf[t].get(n, "")).rjust(12) for n in named))
    return "\n".join(lines)


def rate_text(name, r) -> str:
    if not r["n"]:
        return f"{name}: not scored on any set"
    return (f"{name}: {r['hits']}/{r['n']} = {100 * r['rate']:.0f} % (Wilson 95 %: {100 * r['ci95'][0]:.0f}-"
            f"{100 * r['ci95'][1]:.0f} %)")


# ---- the bench's per-set rows as text, and back ------------------------------------------------------------------

def row_text(r) -> str:
    """One scored set as a line of a bench table: ``name: truth T, named N[ (report: R)]; cause right|WRONG,
    location L, size S, both B, explained E, held-out J V, T s`` (``report`` when a rescore named other causes
    than the report did). :func:`parse_row_text` reads it back."""
    named = r.get("named") or r["cause"]
    was = r.get("was") or named
    j = r.get("J_held_out")
    return (f"{r['set']}: truth {r['truth']}, named {named}" + (f" (report: {was})" if was != named else "")
            + f"; cause {'right' if r['cause_hit'] else 'WRONG'}, location {r['location_hit']}, size "
            f"{r['size_hit']}, both {r['both_named']}, explained {r['explained']}, held-out J "
            f"{'None' if j is None else format(j, '.3g')}, {r['seconds']:.0f} s")


_ROW = re.compile(r"^(?P<set>[\w.-]+): truth (?P<truth>[\w+]+), named (?P<named>[\w+]+)(?: \(report: (?P<was>[\w+]+)\))?; "
                  r"cause (?P<hit>right|WRONG), location (?P<loc>\w+), size (?P<size>\w+), both (?P<both>\w+), "
                  r"explained (?P<expl>\w+), held-out J (?P<J>[-+.\w]+), (?P<sec>[\d.]+) s$")


def parse_row_text(line: str) -> dict:
    """The row of :func:`row_text` back as a scored row (what :func:`summarise` needs), for tables an earlier run
    left as text. Raises AnalysisError on a line of another form."""
    m = _ROW.match(line.strip())
    if not m:
        raise AnalysisError(f"parse_row_text: expected a bench row 'name: truth ..., named ...; cause ...', got "
                            f"{line.strip()[:80]!r}")
    tri = {"True": True, "False": False, "None": None}

    def flag(v):
        if v not in tri:
            raise AnalysisError(f"parse_row_text: expected True, False or None, got {v!r} in {line.strip()[:80]!r}")
        return tri[v]
    outside = _outside_list(m["truth"].split("+"))
    expl = flag(m["expl"])
    return {"set": m["set"], "truth": m["truth"], "named": m["named"], "was": m["was"] or m["named"],
            "cause": m["named"].split("+")[0], "cause_hit": m["hit"] == "right", "location_hit": flag(m["loc"]),
            "size_hit": flag(m["size"]), "both_named": flag(m["both"]), "explained": expl,
            "outside_list": bool(outside), "outside_handled": (expl is False) if outside else None,
            "J_held_out": None if m["J"] == "None" else float(m["J"]), "seconds": float(m["sec"])}


def summary_text(rows, timing: str) -> list:
    """The bench's summary of scored rows as lines: the confusion matrix, the hit rates with their intervals, the
    clean sets, the held-out J of the effect sets and the time per diagnosis (``timing`` says how it was run)."""
    sm = summarise(rows)
    out = ["confusion matrix (rows: truth, columns: named cause)", confusion_table(sm["confusion"]), ""]
    out += [rate_text(k, sm[k]) for k in ("cause", "cause_in_list", "outside_list_unexplained", "location", "size",
                                          "both_named")]
    out.append(f"false cause on clean sets: {sm['false_cause_on_clean']} of {sm['clean_sets']}")
    out.append(f"named with two effects: {sm['named_two']} sets, {sm['false_second']} of them with a second effect "
               f"the truth does not hold")
    eff = [r for r in rows if r["truth"] != "none" and r.get("J_held_out") is not None]
    out.append(f"extended model's held-out J <= 2: {sum(r['J_held_out'] <= 2.0 for r in eff)}/{len(eff)} effect sets")
    ts = sorted(r["seconds"] for r in rows)
    if ts:
        out.append(f"time per diagnosis ({timing}): median {statistics.median(ts):.0f} s, max {ts[-1]:.0f} s, "
                   f"mean {sum(ts) / len(ts):.0f} s")
    return out
