"""``added_mass``: a rigid point mass (and inertia) at a node, added to M, G and the onboard matrices.

Table: ``node`` or ``station``, ``mass`` [kg], ``Id`` (diametral) and ``Ip`` (polar, rotates with the shaft)
[kg m^2], default 0. Verified: Rayleigh quotient, first order in the mass.

Diagnosis: at every node, the mass fitted (log scale, 1e-4..2 kg, start 0.02 kg); signature: FRF peaks lowered
mode by mode according to the mode shape at the mass.

Battery: node in 2..33, mass in [0.03, 0.15] kg (disks 0.75 kg, shaft 0.19 kg). Weakest: at the B2 node (28),
0.28 sigma RMS / max 7.9 in frf_d2z; at B1's neighbour node 2, 2.2 sigma RMS; mid-span 66 sigma (noise-free truth
records with and without the effect, in units of the 1 % noise sigma; FRF: RMS / max over the 400 lines x 4
channels).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import check_positive, check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param


@dataclass(frozen=True)
class AddedMass:
    key: str
    node: int
    mass: float                 #: [kg]
    Id: float = 0.0             #: diametral inertia [kg m^2]
    Ip: float = 0.0             #: polar inertia [kg m^2] (rotates with the shaft)
    type: str = "added_mass"

    def __post_init__(self):
        check_positive(f"effects.{self.key}.mass", self.mass, "kg")
        check_range(f"effects.{self.key}.Id", self.Id, 0.0, 1e3, "kg m^2")
        check_range(f"effects.{self.key}.Ip", self.Ip, 0.0, 1e3, "kg m^2")


RANGES = {"node": (2, 33), "mass": (0.03, 0.15)}


def model_parts(e, rig):
    return {"disks": [(e.node, e.mass, e.Ip, e.Id)]}


def candidates(rig):
    return [Candidate("added_mass", {"node": n}, {KEY: {"type": "added_mass", "node": n, "mass": 0.02}},
                      (Param(f"{KEY}.mass", 0.02, 1e-4, 2.0),))
            for n in range(1, rig.n_nodes + 1)]


def report(fit):
    return {"mass_kg": fit.values[f"{KEY}.mass"]}


def _draw(ctx):
    lo, hi = ctx.ranges["node"]
    return {}, {"type": "added_mass", "node": int(ctx.rng.integers(lo, hi + 1)), "mass": ctx.uniform("mass")}


EFFECT = EffectType(id="added_mass", rank=30, summary="a rigid point mass at a node", spec=AddedMass,
                    model_parts=model_parts, candidates=candidates, report=report,
                    signature="FRF peaks lowered mode by mode according to the mode shape at the mass",
                    evidence=("frf_peaks",), ranges=RANGES, draw=_draw)
