"""``stiffness_asymmetry``: EI_1,2 = EI (1 +- eps) along rotating principal axes at phi = Omega t + beta:
Delta K(t) = eps sum_e EI_e [cos 2phi (B_tt - B_pp) - sin 2phi (B_tp + B_pt)], B_ab = int N_a'^T N_b' dy (bending
curvatures theta', psi'); a 2X response with gravity. Bending only: shear and internal damping keep their
symmetric form.

Table: ``ratio`` eps = (EI_1 - EI_2) / (EI_1 + EI_2), ``phase_deg`` (direction of the stiffer axis at t = 0).
Verified: frozen-axes Euler-Bernoulli frequencies sqrt(1 +- eps); first-order harmonic perturbation of the 2X.

Diagnosis: one candidate, ratio (log, start grid 0.005/0.02/0.06) and phase (grid of 15 deg over half a turn)
fitted. Signature: 2X with gravity, and cross FRFs at rest from the rotated principal axes.

Battery: ratio [0.02, 0.08], phase U(0, 360). 0.02: 2X 2 sigma at 400 rpm; the frozen asymmetry at rest makes
cross FRFs of ~80 sigma RMS (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import StiffnessVariationOp
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param

RANGES = {"ratio": (0.02, 0.08), "phase_deg": (0.0, 360.0)}


@dataclass(frozen=True)
class StiffnessAsymmetry:
    key: str
    ratio: float                #: eps = (EI_1 - EI_2) / (EI_1 + EI_2)
    phase_deg: float = 0.0      #: direction of the stiffer axis at t = 0
    type: str = "stiffness_asymmetry"

    def __post_init__(self):
        check_range(f"effects.{self.key}.ratio", self.ratio, 0.0, 0.5, "")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


def asymmetry_op(model, section, effect):
    eps = effect.ratio
    return StiffnessVariationOp(model, section, range(model.n_nodes - 1),
                                lambda ph: (0.0, eps * math.cos(2 * ph), -eps * math.sin(2 * ph)), effect.phase_deg)


def operator(model, e, rig, section):
    return asymmetry_op(model, section, e)


def candidates(rig):
    return [Candidate("stiffness_asymmetry", {},
                      {KEY: {"type": "stiffness_asymmetry", "ratio": 0.01, "phase_deg": 0.0}},
                      (Param(f"{KEY}.ratio", 0.01, 1e-4, 0.45, grid=(0.005, 0.02, 0.06), null=1e-4),
                       Param(f"{KEY}.phase_deg", 0.0, -180.0, 180.0, log=False,
                             grid=tuple(np.arange(-90.0, 90.0, 15.0)))))]


def report(fit):
    v = fit.values
    return {"ratio": v[f"{KEY}.ratio"], "phase_deg": v[f"{KEY}.phase_deg"] % 180.0}


def _draw(ctx):
    return {}, {"type": "stiffness_asymmetry", "ratio": ctx.uniform("ratio"), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="stiffness_asymmetry", rank=70, summary="unequal bending stiffness on rotating principal axes",
                    spec=StiffnessAsymmetry, operator=operator, candidates=candidates, report=report,
                    signature="2X with gravity, and cross FRFs at rest from the rotated principal axes",
                    evidence=("cross_frf", "harmonics_2x3x"), ranges=RANGES, draw=_draw)
