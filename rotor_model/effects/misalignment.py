"""``misalignment``: a 2X load fixed in the base frame at a station, F = F2 cos(2 Omega t + beta) along the
direction at angle alpha from +z_s toward +x_s.

Table: ``node`` or ``station``, ``force`` [N], ``angle_deg``, ``phase_deg``. Verified: frequency-domain solution
at 2 Omega.

Diagnosis: at every node; the direction is nonlinear (grid over half a turn: a load along alpha + 180 is the
same load with the phase + 180), force and phase one complex linear coefficient (unit
:data:`MISALIGNMENT_UNIT`). Signature: a 2X load fixed in the base frame (no change of the FRFs at rest).

Battery: node 1 (drive-end coupling) or a bearing node, force [1, 5] N, angle and phase U(0, 360). 1 N at B1: 2X
1.1 sigma at 400 rpm; at node 1 or B2: 4-17 sigma (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import project, rotating
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param, phase_deg

MISALIGNMENT_UNIT = 1.0      #: [N] load of a unit linear coefficient
RANGES = {"force": (1.0, 5.0), "angle_deg": (0.0, 360.0), "phase_deg": (0.0, 360.0)}


@dataclass(frozen=True)
class Misalignment:
    key: str
    node: int
    force: float                #: 2X load amplitude [N]
    angle_deg: float = 0.0      #: load direction from +z_s toward +x_s
    phase_deg: float = 0.0
    type: str = "misalignment"

    def __post_init__(self):
        check_range(f"effects.{self.key}.force", self.force, 0.0, 1e5, "N")
        check_range(f"effects.{self.key}.angle_deg", self.angle_deg, -360.0, 360.0, "deg")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


class MisalignmentOp:
    def __init__(self, model, effect):
        v = np.zeros(model.n_dof)
        a = math.radians(effect.angle_deg)
        v[model.dof(effect.node, "u")] = effect.force * math.sin(a)
        v[model.dof(effect.node, "w")] = effect.force * math.cos(a)
        self.v = v
        self.beta = math.radians(effect.phase_deg)

    def prepare(self, T, speed):
        v = project(T, self.v)
        return "forcing", rotating(np.zeros_like(v), v, speed, self.beta, order=2)

    def basis_loads(self, model):
        return [self.v]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        return 2, self.v * np.exp(1j * self.beta)


def operator(model, e, rig, section):
    return MisalignmentOp(model, e)


def candidates(rig):
    return [Candidate("misalignment", {"node": n},
                      {KEY: {"type": "misalignment", "node": n, "force": MISALIGNMENT_UNIT, "angle_deg": 0.0,
                             "phase_deg": 0.0}},
                      (Param(f"{KEY}.angle_deg", 0.0, -90.0, 270.0, log=False,
                             grid=tuple(np.arange(0.0, 180.0, 15.0))),),
                      linear_effects=True, n_linear=2)
            for n in range(1, rig.n_nodes + 1)]


def report(fit):
    z = fit.coefficients.get(KEY, 0j) * MISALIGNMENT_UNIT
    return {"force_N": float(abs(z)), "angle_deg": float(fit.values[f"{KEY}.angle_deg"] % 360.0),
            "phase_deg": phase_deg(z)}


def fitted_table(p):
    return {"force": p["force_N"], "angle_deg": p["angle_deg"], "phase_deg": p["phase_deg"]}


def _draw(ctx):
    nodes = sorted({1} | {b.node for b in ctx.baseline.bearings})
    return {}, {"type": "misalignment", "node": ctx.choice(nodes), "force": ctx.uniform("force"),
                "angle_deg": ctx.phase(), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="misalignment", rank=100, summary="a 2X load fixed in the base frame", spec=Misalignment,
                    operator=operator, candidates=candidates, report=report, fitted_table=fitted_table,
                    signature="a 2X load fixed in the base frame (no change of the FRFs at rest)",
                    evidence=("harmonics_2x3x",), ranges=RANGES, draw=_draw)
