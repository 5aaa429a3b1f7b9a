"""``bearing_cross_coupling``: cross-coupled bearing stiffness. Not an effect table: it is the bearings' own
``kxz, kzx`` (and ``dxz, dzx``) of the linear bearing element.

Diagnosis: per bearing, kxz and kzx fitted (linear scaling, |k| <= 0.9 sqrt(kxx kzz)); signature: cross FRFs at
rest and tilted 1X ellipses.

Battery: one bearing; kxz = kzx = rho sqrt(kxx kzz), |rho| in [0.2, 0.5], random sign (rotated principal axes:
about 6-15 deg at B1, 45 deg with k(1 +- rho) at the isotropic B2). Raised from 0.15: at B1 rho = 0.15 gives
only 0.18 sigma RMS (max 5.4) in frf_d2z and 0.1 sigma 1X in the runs (1 % noise).
"""
from __future__ import annotations

import math

from . import Candidate, EffectType, Param

RANGES = {"rho_abs": (0.2, 0.5)}


def candidates(rig):
    out = []
    for b in rig.bearings:
        s = math.sqrt(b.kxx * b.kzz)
        out.append(Candidate("bearing_cross_coupling", {"bearing": b.key},
                             params=(Param(f"{b.key}.kxz", 0.0, -0.9 * s, 0.9 * s, log=False, null=b.kxz),
                                     Param(f"{b.key}.kzx", 0.0, -0.9 * s, 0.9 * s, log=False, null=b.kzx))))
    return out


def report(fit):
    b, v = fit.candidate.location["bearing"], fit.values
    return {"kxz_N_per_m": v[f"{b}.kxz"], "kzx_N_per_m": v[f"{b}.kzx"]}


def _draw(ctx):
    bkeys = [b.key for b in ctx.baseline.bearings]
    b = {x.key: x for x in ctx.current.bearings}[ctx.choice(bkeys)]
    rho = ctx.uniform("rho_abs") * (1.0 if ctx.rng.uniform() < 0.5 else -1.0)
    k = rho * math.sqrt(b.kxx * b.kzz)
    return {f"{b.key}.kxz": k, f"{b.key}.kzx": k}, None


EFFECT = EffectType(id="bearing_cross_coupling", rank=20, summary="cross-coupled bearing stiffness kxz, kzx",
                    candidates=candidates, report=report,
                    signature="cross FRFs at rest and tilted 1X ellipses", evidence=("cross_frf",),
                    ranges=RANGES, draw=_draw)
