"""``disk_skew``: the disk plane tilted by tau [rad] from the section, rotating. The disk's tilt angles are the
section's plus q_sk = tau (cos phi, -sin phi) on (theta, psi), phi = Omega t + beta, so
F = -(M_d q_sk'' + Omega G_d q_sk') = (I_d - I_p) tau Omega^2 (cos phi, -sin phi) (a moment unbalance).

Table: ``disk`` (key), ``angle`` tau [rad], ``phase_deg``. Verified: closed-form skewed-disk response (Genta,
Dynamics of Rotating Systems, 2005).

Diagnosis: per disk; angle and phase are one complex linear coefficient (unit :data:`SKEW_UNIT`). Signature: a
1X moment unbalance (scales as Omega^2, with a moment signature unlike a mass unbalance).

Battery: disk1 or disk2, angle [0.01, 0.03] rad, phase U(0, 360). 0.01 rad: 1X 0.1-0.9 sigma (disk1), 2-3 sigma
(disk2); the evidence is the moment signature of the 1X, not its size.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import project, rotating, unit
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, phase_deg

SKEW_UNIT = 1e-3             #: [rad] skew of a unit linear coefficient
RANGES = {"angle": (0.01, 0.03), "phase_deg": (0.0, 360.0)}


@dataclass(frozen=True)
class DiskSkew:
    key: str
    disk: str                   #: disk key ('disk1')
    angle: float                #: skew tau [rad]
    phase_deg: float = 0.0
    type: str = "disk_skew"

    def __post_init__(self):
        check_range(f"effects.{self.key}.angle", self.angle, 0.0, 0.2, "rad")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


class DiskSkewOp:
    def __init__(self, model, effect, disk_node, Id, Ip):
        self.i_t, self.i_p = model.dof(disk_node, "theta"), model.dof(disk_node, "psi")
        self.amp = (Id - Ip) * effect.angle
        self.beta = math.radians(effect.phase_deg)
        self.n = model.n_dof

    def prepare(self, T, speed):
        vc = np.zeros(self.n); vs = np.zeros(self.n)
        vc[self.i_t] = self.amp * speed ** 2          # theta: cos(phi)
        vs[self.i_p] = -self.amp * speed ** 2         # psi: -sin(phi)
        return "forcing", rotating(project(T, vs), project(T, vc), speed, self.beta)

    def basis_loads(self, model):
        return [unit(self.n, self.i_t), unit(self.n, self.i_p)]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        V = np.zeros(self.n, complex)
        V[self.i_t] = self.amp * speed ** 2
        V[self.i_p] = 1j * self.amp * speed ** 2      # Re(i e^{i phi}) = -sin(phi)
        return 1, V * np.exp(1j * self.beta)


def operator(model, e, rig, section):
    d = {x.key: x for x in rig.disks}[e.disk]
    _, Ip, Id = d.inertia
    return DiskSkewOp(model, e, d.node, Id, Ip)


def candidates(rig):
    return [Candidate("disk_skew", {"disk": d.key},
                      {KEY: {"type": "disk_skew", "disk": d.key, "angle": SKEW_UNIT, "phase_deg": 0.0}},
                      linear_effects=True, n_linear=2)
            for d in rig.disks]


def report(fit):
    z = fit.coefficients.get(KEY, 0j) * SKEW_UNIT
    return {"angle_rad": float(abs(z)), "phase_deg": phase_deg(z)}


def fitted_table(p):
    return {"angle": p["angle_rad"], "phase_deg": p["phase_deg"]}


def _draw(ctx):
    return {}, {"type": "disk_skew", "disk": ctx.choice(d.key for d in ctx.baseline.disks),
                "angle": ctx.uniform("angle"), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="disk_skew", rank=60, summary="a disk skewed on the shaft (moment unbalance)", spec=DiskSkew,
                    operator=operator, candidates=candidates, report=report, fitted_table=fitted_table,
                    signature="a 1X moment unbalance (scales as Omega^2, with a moment signature unlike a mass "
                              "unbalance)",
                    evidence=("departure_1x",), ranges=RANGES, draw=_draw)
