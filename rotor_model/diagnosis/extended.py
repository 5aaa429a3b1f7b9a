"""The extended model of a diagnosis: the fitted effect's location and SI size for the report, and the extended
rig (pipeline: engine -> **extended** -> job). The size fields of each effect come from its module
(``EffectType.report``, ``EffectType.fitted_table``; :mod:`rotor_model.effects`).
"""
from __future__ import annotations

import math

from ..effects import effect_type
from ..rig import rig_from_dict, rig_to_dict
from .candidates import KEY, PAIR_KEY, views
from .forward import UNBALANCE_UNIT


def unbalance_values(coef, rig):
    """Rig-vocabulary unbalance values from fitted linear coefficients (magnitude [kg m], phase [deg])."""
    out = {}
    for d in rig.disks:
        if d.key in coef:
            c = coef[d.key] * UNBALANCE_UNIT
            out[f"{d.key}.unbalance"] = float(abs(c))
            out[f"{d.key}.unbalance_phase_deg"] = float(math.degrees(math.atan2(c.imag, c.real)) % 360.0)
    return out


def effect_parameters(fit, rig) -> dict:
    """Location and SI size of a fitted effect, for the report (and the extended rig's effect table)."""
    c = fit.candidate
    if c is None:
        return {}
    loc = {k: v for k, v in c.location.items() if not k.startswith("start")}
    out = {"location": loc}
    if "node" in loc:
        out["location"]["y_m"] = float(rig.node_positions[loc["node"] - 1])
        st = [k for k, n in rig.stations().items() if n == loc["node"] and not k.startswith("N")]
        if st:
            out["location"]["station"] = st[0]
    if "element" in loc:
        e = loc["element"]
        out["location"]["y_m"] = [float(rig.node_positions[e - 1]), float(rig.node_positions[e])]
    out.update(effect_type(fit.effect).report(fit))
    return out


def extended_rig(fit, rig0):
    """The extended rig: the fitted drift values, unbalances and the effect(s) with their fitted sizes (a second
    effect fitted at once under ``[effects.second]``)."""
    vals = {k: v for k, v in fit.values.items() if not (k.startswith(KEY) or k.startswith(PAIR_KEY))}
    vals.update(unbalance_values(fit.coefficients, rig0))
    d = rig_to_dict(rig0.with_params(vals))
    eff = dict(d.get("effects", {}))
    for key, view in zip((KEY, PAIR_KEY), views(fit)):
        c = view.candidate
        if c is None or KEY not in c.tables:
            continue
        p = effect_parameters(view, rig0)
        t = dict(c.tables[KEY])
        for k, v in view.values.items():
            if k.startswith(KEY + "."):
                t[k.split(".", 1)[1]] = v
        kind = effect_type(view.effect)
        if kind.fitted_table is not None:
            t.update(kind.fitted_table(p))
        eff[key] = t
    if eff:
        d["effects"] = eff
    return rig_from_dict(d)
