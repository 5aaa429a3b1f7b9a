"""``parameter_drift``: the verdict that the baseline's own parameters moved (no table in the rig file).

The drift subset (:func:`rotor_model.registry.drift_parameters`: the parameter kinds marked ``drift``, each
bearing's ``kxx, kzz, dxx, dzz`` (those > 0), within a factor ``DRIFT_FACTOR`` = 3 of the baseline, log scaled);
the unbalances (magnitude and phase of each disk) are always fitted, as linear coefficients. The
diagnosis fits it first, freezes it while screening the extensions and refits it with each leading extension.

Battery: kxx, kzz, dxx, dzz of both bearings x exp(U(-0.35, 0.35)) with at least two of the eight moved by more
than 15 %, unbalance magnitudes x U(0.8, 1.25), phases + U(-20, 20) deg. The *small* drift added to the other
effects' sets with probability 0.5 (so that the diagnosis must separate drift from new physics): the same
bearing values x exp(N(0, 0.03)), unbalance magnitudes x U(0.97, 1.03).
"""
from __future__ import annotations

import math

import numpy as np

from .. import registry
from . import EffectType, Param

#: the bearing values that drift (the registry's drift kinds)
BEARING_FIELDS = tuple(a for a in registry.attrs("bearing") if registry.kind("bearing", a).drift)
RANGES = {"log_factor": (-0.35, 0.35), "unbalance_factor": (0.8, 1.25), "phase_shift_deg": (-20.0, 20.0)}
SMALL_DRIFT = {"log_sigma": 0.03, "unbalance_factor": (0.97, 1.03)}


def drift_params(rig) -> tuple:
    """The drift subset of ``rig`` as fitted parameters (see the module docstring)."""
    return tuple(Param(p.name, p.value, p.bounds[0], p.bounds[1], log=p.log) for p in registry.drift_parameters(rig))


def small_drift(rng, baseline) -> dict:
    """The small drift of the battery (rig-vocabulary values)."""
    s = SMALL_DRIFT
    v = {}
    for b in baseline.bearings:
        for f in BEARING_FIELDS:
            x = getattr(b, f)
            if x > 0:
                v[f"{b.key}.{f}"] = x * math.exp(rng.normal(0.0, s["log_sigma"]))
    for d in baseline.disks:
        if d.unbalance > 0:
            v[f"{d.key}.unbalance"] = d.unbalance * float(rng.uniform(*s["unbalance_factor"]))
    return v


def _draw(ctx):
    r, rng, baseline = ctx.ranges, ctx.rng, ctx.baseline
    names = [(b, f) for b in baseline.bearings for f in BEARING_FIELDS if getattr(b, f) > 0]
    while True:
        logs = rng.uniform(*r["log_factor"], size=len(names))
        if np.sum(np.abs(np.expm1(logs)) > 0.15) >= 2:
            break
    v = {f"{b.key}.{f}": getattr(b, f) * math.exp(float(lg)) for (b, f), lg in zip(names, logs)}
    for d in baseline.disks:
        if d.unbalance > 0:
            v[f"{d.key}.unbalance"] = d.unbalance * ctx.uniform("unbalance_factor")
        ph = d.unbalance_phase_deg + ctx.uniform("phase_shift_deg")
        v[f"{d.key}.unbalance_phase_deg"] = (ph + 360.0) % 360.0
    return v, None


EFFECT = EffectType(id="parameter_drift", rank=10, summary="the baseline's bearing values and unbalances moved",
                    searched=False, ranges=RANGES, draw=_draw, small_drift=False)
