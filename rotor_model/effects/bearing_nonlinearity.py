"""``bearing_nonlinearity``: a cubic radial spring at a bearing, F = -k3 (u^2 + w^2) (u, w) on the shaft node
(with a flexible housing it is not relative to the housing).

Table: ``bearing`` (key), ``k3`` [N/m^3]. Verified: exact circular orbits m w^2 A = k A + k3 A^3; Newton static
equilibrium; harmonic balance vs time integration; frozen at rest = the tangent linear bearing.

Diagnosis: per bearing, k3 fitted (log, 1e4..1e15, start :data:`CUBIC_SCREEN_START`); the model is nonlinear
in q, so the unbalances become nonlinear parameters. Signature: 2X/3X super-harmonics and a gravity-dependent
vertical bearing stiffness.

Battery: one bearing; k3 such that 3 k3 w_s^2 (w_s: static sag at the bearing) is a fraction [0.2, 0.5] of its
kzz. Raised from [0.1, 0.4]: at 0.1 the at-rest signature is a 10 % kzz change, which a drift reproduces, and the
distinguishing 2X is only 0.02-0.03 sigma at B2 (0.1 sigma at B1; 1 % noise).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..effect_ops import unit
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param

CUBIC_SCREEN_START = 1e8     #: [N/m^3]
RANGES = {"frac": (0.2, 0.5)}


@dataclass(frozen=True)
class BearingNonlinearity:
    key: str
    bearing: str
    k3: float                   #: cubic radial stiffness [N/m^3]
    type: str = "bearing_nonlinearity"

    def __post_init__(self):
        check_range(f"effects.{self.key}.k3", self.k3, 0.0, 1e16, "N/m^3")


class CubicBearingOp:
    def __init__(self, model, effect, node):
        self.iu, self.iw = model.dof(node, "u"), model.dof(node, "w")
        self.local_dofs = (self.iu, self.iw)
        self.k3 = effect.k3
        self.n = model.n_dof

    def basis_loads(self, model):
        return [unit(self.n, self.iu), unit(self.n, self.iw)]

    def restoring_force(self, q):
        """k3 (u^2 + w^2) (u, w) on the bearing DOFs (the force on the shaft is minus this)."""
        f = np.zeros(self.n)
        u, w = q[self.iu], q[self.iw]
        r2 = u * u + w * w
        f[self.iu], f[self.iw] = self.k3 * r2 * u, self.k3 * r2 * w
        return f

    def local_force(self, u):
        """The force on the shaft at ``local_dofs`` for their displacements ``u`` (2, n_samples)."""
        uu, ww = u
        r2 = uu * uu + ww * ww
        return np.array([-self.k3 * r2 * uu, -self.k3 * r2 * ww])

    def tangent_stiffness(self, q):
        """d(restoring force)/dq: k3 [[3u^2 + w^2, 2uw], [2uw, u^2 + 3w^2]] on (u, w)."""
        Kt = np.zeros((self.n, self.n))
        u, w = q[self.iu], q[self.iw]
        iu, iw = self.iu, self.iw
        Kt[iu, iu] = self.k3 * (3 * u * u + w * w)
        Kt[iw, iw] = self.k3 * (u * u + 3 * w * w)
        Kt[iu, iw] = Kt[iw, iu] = 2 * self.k3 * u * w
        return Kt

    def prepare(self, T, speed):
        rows = [self.iu, self.iw]
        C = np.eye(self.n)[rows] if T is None else T[rows]
        k3 = self.k3

        def fn(t, z, zd):
            u, w = C @ z
            r2 = u * u + w * w
            return -k3 * r2 * (C[0] * u + C[1] * w)
        return "state", fn


def operator(model, e, rig, section):
    return CubicBearingOp(model, e, {b.key: b for b in rig.bearings}[e.bearing].node)


def candidates(rig):
    return [Candidate("bearing_nonlinearity", {"bearing": b.key},
                      {KEY: {"type": "bearing_nonlinearity", "bearing": b.key, "k3": CUBIC_SCREEN_START}},
                      (Param(f"{KEY}.k3", CUBIC_SCREEN_START, 1e4, 1e15),), nonlinear_unbalance=True)
            for b in rig.bearings]


def report(fit):
    return {"k3_N_per_m3": fit.values[f"{KEY}.k3"]}


def _draw(ctx):
    b = {x.key: x for x in ctx.baseline.bearings}[ctx.choice(x.key for x in ctx.baseline.bearings)]
    ws = ctx.static_w(ctx.baseline, b.node)
    frac = ctx.uniform("frac")
    return {}, {"type": "bearing_nonlinearity", "bearing": b.key, "k3": frac * b.kzz / (3.0 * ws * ws)}


EFFECT = EffectType(id="bearing_nonlinearity", rank=90, summary="a cubic radial spring at a bearing",
                    spec=BearingNonlinearity, operator=operator, candidates=candidates, report=report,
                    signature="2X/3X super-harmonics and a gravity-dependent vertical bearing stiffness",
                    evidence=("harmonics_2x3x",), ranges=RANGES, draw=_draw)
