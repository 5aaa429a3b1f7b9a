"""``breathing_crack``: a crack in one element with weight-dominated breathing (Mayes & Davies): EI_1 = EI (1 -
kappa f(phi)), EI_2 = EI with the open fraction f = (1 - s cos phi)/2 (s the sign of the static curvature), i.e.
Delta K(t) = -kappa f/2 EI [(B_tt + B_pp) + cos 2phi (B_tt - B_pp) - sin 2phi (B_tp + B_pt)] on the cracked element:
1X, 2X and 3X with gravity.

Table: ``element`` (1-based), ``depth`` kappa (relative loss of EI across the crack when fully open),
``phase_deg`` (crack direction at t = 0, from +z_s toward +x_s). Verified: fully-open identity Delta K = -kappa EI
B_tt; 1X/2X/3X vs first-order perturbation; harmonic balance vs time integration.

Diagnosis: in every element, depth (log, start grid 0.05/0.2/0.5) and phase (grid of 45 deg) fitted. Signature:
1X, 2X and 3X with gravity, phase tied to the crack.

Battery: element 8..30, depth [0.3, 0.6], phase U(0, 360). Narrowed from 2..31: the static bending moment vanishes
at the free drive end and over B1 (elements 1..4 give < 0.01 sigma in every harmonic), and grows to 0.1 sigma 2X
at element 7 (depth 0.3, refined mesh: the crack spans half a 33-element); element 31 gives 0.08 sigma 2X (plus
FRF evidence only if open at rest). Elements 9..30: 0.2-1 sigma in 2X or 3X (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import StiffnessVariationOp
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param

RANGES = {"element": (8, 30), "depth": (0.3, 0.6), "phase_deg": (0.0, 360.0)}


@dataclass(frozen=True)
class BreathingCrack:
    key: str
    element: int                #: 1-based element number
    depth: float                #: kappa: relative loss of EI across the crack when fully open
    phase_deg: float = 0.0      #: direction of the crack at t = 0 (from +z_s toward +x_s)
    type: str = "breathing_crack"

    def __post_init__(self):
        check_range(f"effects.{self.key}.depth", self.depth, 0.0, 0.9, "")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


def crack_op(model, section, effect, sag_sign):
    """Breathing (Mayes & Davies): open fraction f = (1 - s cos phi)/2 with s the sign of the static curvature
    (s = +1: sagging, bottom fibres in tension, the crack opens when it is at the bottom, phi = 180 deg)."""
    kap = effect.depth

    def coeffs(ph):
        f = 0.5 * (1.0 - sag_sign * math.cos(ph))
        c = -0.5 * kap * f
        return c, c * math.cos(2 * ph), -c * math.sin(2 * ph)
    return StiffnessVariationOp(model, section, [effect.element - 1], coeffs, effect.phase_deg)


def operator(model, e, rig, section):
    q = np.linalg.solve(model.K0(0.0), model.gravity_force((0.0, 0.0, -1.0)))
    k = e.element - 1
    curv = q[4 * (k + 1) + 2] - q[4 * k + 2]       # d theta over the element ~ w'' L
    return crack_op(model, section, e, 1.0 if curv >= 0 else -1.0)


def candidates(rig):
    return [Candidate("breathing_crack", {"element": e},
                      {KEY: {"type": "breathing_crack", "element": e, "depth": 0.1, "phase_deg": 0.0}},
                      (Param(f"{KEY}.depth", 0.1, 1e-3, 0.85, grid=(0.05, 0.2, 0.5)),
                       Param(f"{KEY}.phase_deg", 0.0, -360.0, 360.0, log=False,
                             grid=tuple(np.arange(0.0, 360.0, 45.0)))))
            for e in range(1, rig.n_nodes)]


def report(fit):
    v = fit.values
    return {"depth": v[f"{KEY}.depth"], "phase_deg": v[f"{KEY}.phase_deg"] % 360.0}


def _draw(ctx):
    lo, hi = ctx.ranges["element"]
    return {}, {"type": "breathing_crack", "element": int(ctx.rng.integers(lo, hi + 1)),
                "depth": ctx.uniform("depth"), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="breathing_crack", rank=80, summary="a breathing crack in one element", spec=BreathingCrack,
                    operator=operator, candidates=candidates, report=report,
                    signature="1X, 2X and 3X with gravity, phase tied to the crack",
                    evidence=("harmonics_2x3x", "departure_1x"), ranges=RANGES, draw=_draw)
