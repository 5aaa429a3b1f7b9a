"""``added_mass``: a rigid point mass (and inertia) at a node, added to M, G and the onboard matrices.

Table: ``node`` or ``station``, ``mass`` [kg], ``Id`` (diametral) and ``Ip`` (polar, rotates with the shaft)
[kg m^2], default 0. Verified: Rayleigh quotient, first order in the mass.

Diagnosis: at every node, a collar: the mass (log scale, 1e-4..2 kg, start grid :data:`MASS_GRID`) and its diametral and
polar inertias Id, Ip (log scale, :data:`INERTIA_MIN`..:data:`INERTIA_MAX`, start :data:`INERTIA_START`: the
point mass in effect) fitted. Id moves the
bending modes through the section rotation at the node (the FRFs at rest); Ip only acts gyroscopically at speed
(weakly identified: it stays near 0 when the data do not ask for it). Signature: FRF peaks lowered
mode by mode according to the mode shape at the mass.

Battery: node in 2..33, mass in [0.03, 0.15] kg (disks 0.75 kg, shaft 0.19 kg). Weakest: at the B2 node (28),
0.28 sigma RMS / max 7.9 in frf_d2z; at B1's neighbour node 2, 2.2 sigma RMS; mid-span 66 sigma (noise-free truth
records with and without the effect, in units of the 1 % noise sigma; FRF: RMS / max over the 400 lines x 4
channels).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
#: [kg m^2] upper bound of the fitted collar inertias (a 0.75 kg disk of the rig has Id ~ 1e-3)
INERTIA_MAX = 2e-3
#: [kg m^2] start and lower bound of the fitted inertias (log scale; 1e-6 is 0.1 % of a disk's Id: the point
#: mass in effect). A start on a bound (0, linear scale) stalled the trust-region fit at its start.
INERTIA_START, INERTIA_MIN = 1e-6, 1e-9
#: [kg] start grid of the mass, 0.01..1 kg in steps of x1.52 (the FRF peaks a mass moves give local minima:
#: from 0.02 kg alone the fit of 0.13 kg at mid-span stopped at 0.043 kg; from a grid of 4 points (x3), 0.17 kg
#: stopped at 0.105 kg, chi^2 6300 times the noise)
MASS_GRID = tuple(float(m) for m in np.geomspace(0.01, 1.0, 12))


def model_parts(e, rig):
    return {"disks": [(e.node, e.mass, e.Ip, e.Id)]}


def candidates(rig):
    return [Candidate("added_mass", {"node": n},
                      {KEY: {"type": "added_mass", "node": n, "mass": 0.02, "Id": INERTIA_START,
                                          "Ip": INERTIA_START}},
                      (Param(f"{KEY}.mass", 0.02, 1e-4, 2.0, grid=MASS_GRID, null=1e-4),
                       Param(f"{KEY}.Id", INERTIA_START, INERTIA_MIN, INERTIA_MAX, null=INERTIA_MIN),
                       Param(f"{KEY}.Ip", INERTIA_START, INERTIA_MIN, INERTIA_MAX, null=INERTIA_MIN)))
            for n in range(1, rig.n_nodes + 1)]


def report(fit):
    v = fit.values
    return {"mass_kg": v[f"{KEY}.mass"], "Id_kg_m2": v.get(f"{KEY}.Id", 0.0), "Ip_kg_m2": v.get(f"{KEY}.Ip", 0.0)}


def _draw(ctx):
    lo, hi = ctx.ranges["node"]
    return {}, {"type": "added_mass", "node": int(ctx.rng.integers(lo, hi + 1)), "mass": ctx.uniform("mass")}


EFFECT = EffectType(id="added_mass", rank=30, summary="a rigid point mass at a node", spec=AddedMass,
                    model_parts=model_parts, candidates=candidates, report=report,
                    signature="FRF peaks lowered mode by mode according to the mode shape at the mass",
                    evidence=("frf_peaks",), ranges=RANGES, draw=_draw)
