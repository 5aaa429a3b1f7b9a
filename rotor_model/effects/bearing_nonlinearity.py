"""``bearing_nonlinearity``: a cubic spring at a bearing on the shaft node (with a flexible housing it is not
relative to the housing): radial F = -k3 (u^2 + w^2) (u, w), plus an axis-wise (anisotropic) part
F = -(k3x u^3, k3z w^3).

Table: ``bearing`` (key), ``k3`` [N/m^3], ``k3x``, ``k3z`` [N/m^3] (default 0: the radial form). Verified: exact circular orbits m w^2 A = k A + k3 A^3; Newton static
equilibrium; harmonic balance vs time integration; frozen at rest = the tangent linear bearing.

Diagnosis: per bearing, two forms: the radial k3 (log, 1e4..:data:`K3_MAX`, start :data:`CUBIC_SCREEN_START`),
and the axis-wise pair k3x, k3z (same scale and bounds; a stiff rolling-element or clearance bearing is stiffer
vertically, where gravity loads it). The bound was 1e15, then 1e17: a stiff cubic bearing (3 k3 w_s^2 a fraction,
or a multiple, of kzz with a small sag w_s) needs up to ~1e17 (the realistic family's rf_006: 2.3e17). Start grid
:data:`K3_GRID` (two decades apart; the axis-wise form tries every pair). The model is nonlinear in q, so the unbalances become nonlinear
parameters. Signature: 2X/3X super-harmonics and a gravity-dependent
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
K3_MAX = 1e18                #: [N/m^3] upper bound of the fitted cubic stiffnesses
#: start grid of every fitted cubic stiffness [N/m^3], one value every two decades: the stiffness that matters
#: spans nine decades (the rig's B2, sag 1.4 mm: 3 k3 w_s^2 = kzz at 1.8e9; B1, sag 16 um: at 2.5e14; the
#: realistic family's stiff B1 cubics reach 2.3e17), and from the start (1e8, no effect) a local fit sees no
#: gradient towards them
K3_GRID = (1e9, 1e11, 1e13, 1e15, 1e17)
RANGES = {"frac": (0.2, 0.5)}


@dataclass(frozen=True)
class BearingNonlinearity:
    key: str
    bearing: str
    k3: float = 0.0             #: cubic radial stiffness [N/m^3]
    k3x: float = 0.0            #: axis-wise cubic stiffness, horizontal: F_x = -k3x u^3 [N/m^3]
    k3z: float = 0.0            #: axis-wise cubic stiffness, vertical: F_z = -k3z w^3 [N/m^3]
    type: str = "bearing_nonlinearity"

    def __post_init__(self):
        for f in ("k3", "k3x", "k3z"):
            check_range(f"effects.{self.key}.{f}", getattr(self, f), 0.0, 1e19, "N/m^3")


class CubicBearingOp:
    def __init__(self, model, effect, node):
        self.iu, self.iw = model.dof(node, "u"), model.dof(node, "w")
        self.local_dofs = (self.iu, self.iw)
        self.k3, self.k3x, self.k3z = effect.k3, effect.k3x, effect.k3z
        self.n = model.n_dof

    def basis_loads(self, model):
        return [unit(self.n, self.iu), unit(self.n, self.iw)]

    def restoring_force(self, q):
        """k3 (u^2 + w^2) (u, w) + (k3x u^3, k3z w^3) on the bearing DOFs (the force on the shaft is minus this)."""
        f = np.zeros(self.n)
        f[self.iu], f[self.iw] = -self.local_force(np.array([[q[self.iu]], [q[self.iw]]]))[:, 0]
        return f

    def local_force(self, u):
        """The force on the shaft at ``local_dofs`` for their displacements ``u`` (2, n_samples)."""
        uu, ww = u
        r2 = uu * uu + ww * ww
        return np.array([-(self.k3 * r2 + self.k3x * uu * uu) * uu, -(self.k3 * r2 + self.k3z * ww * ww) * ww])

    def local_stiffness(self, u):
        """-d(local_force)/du at the displacements ``u`` = (u, w) of ``local_dofs``:
        k3 [[3u^2 + w^2, 2uw], [2uw, u^2 + 3w^2]] + diag(3 k3x u^2, 3 k3z w^2)."""
        uu, ww = u
        c = 2 * self.k3 * uu * ww
        return np.array([[self.k3 * (3 * uu * uu + ww * ww) + 3 * self.k3x * uu * uu, c],
                         [c, self.k3 * (uu * uu + 3 * ww * ww) + 3 * self.k3z * ww * ww]])

    def tangent_stiffness(self, q):
        """d(restoring force)/dq: :meth:`local_stiffness` on the bearing DOFs."""
        Kt = np.zeros((self.n, self.n))
        d = [self.iu, self.iw]
        Kt[np.ix_(d, d)] = self.local_stiffness(q[d])
        return Kt

    def prepare(self, T, speed):
        rows = [self.iu, self.iw]
        C = np.eye(self.n)[rows] if T is None else T[rows]
        k3, k3x, k3z = self.k3, self.k3x, self.k3z

        def fn(t, z, zd):
            u, w = C @ z
            r2 = u * u + w * w
            return -(k3 * r2 + k3x * u * u) * u * C[0] - (k3 * r2 + k3z * w * w) * w * C[1]
        return "state", fn


def operator(model, e, rig, section):
    return CubicBearingOp(model, e, {b.key: b for b in rig.bearings}[e.bearing].node)


def candidates(rig):
    """Per bearing: the radial form (k3), then the axis-wise form (k3x, k3z)."""
    out = []
    for b in rig.bearings:
        out.append(Candidate("bearing_nonlinearity", {"bearing": b.key},
                             {KEY: {"type": "bearing_nonlinearity", "bearing": b.key, "k3": CUBIC_SCREEN_START}},
                             (Param(f"{KEY}.k3", CUBIC_SCREEN_START, 1e4, K3_MAX, grid=K3_GRID, null=1e4),), nonlinear_unbalance=True))
    for b in rig.bearings:
        out.append(Candidate("bearing_nonlinearity", {"bearing": b.key, "form": "axis-wise"},
                             {KEY: {"type": "bearing_nonlinearity", "bearing": b.key, "k3x": CUBIC_SCREEN_START,
                                    "k3z": CUBIC_SCREEN_START}},
                             (Param(f"{KEY}.k3x", CUBIC_SCREEN_START, 1e4, K3_MAX, grid=K3_GRID, null=1e4),
                              Param(f"{KEY}.k3z", CUBIC_SCREEN_START, 1e4, K3_MAX, grid=K3_GRID, null=1e4)), nonlinear_unbalance=True))
    return out


def report(fit):
    """``k3_N_per_m3``: the radial k3, or for the axis-wise form the larger of k3x, k3z (the size scored)."""
    v = fit.values
    if f"{KEY}.k3x" in v:
        kx, kz = v[f"{KEY}.k3x"], v[f"{KEY}.k3z"]
        return {"k3_N_per_m3": max(kx, kz), "k3x_N_per_m3": kx, "k3z_N_per_m3": kz, "form": "axis-wise"}
    return {"k3_N_per_m3": v[f"{KEY}.k3"]}


def _draw(ctx):
    b = {x.key: x for x in ctx.baseline.bearings}[ctx.choice(x.key for x in ctx.baseline.bearings)]
    ws = ctx.static_w(ctx.baseline, b.node)
    frac = ctx.uniform("frac")
    return {}, {"type": "bearing_nonlinearity", "bearing": b.key, "k3": frac * b.kzz / (3.0 * ws * ws)}


EFFECT = EffectType(id="bearing_nonlinearity", rank=90, summary="a cubic radial spring at a bearing",
                    spec=BearingNonlinearity, operator=operator, candidates=candidates, report=report,
                    signature="2X/3X super-harmonics and a gravity-dependent vertical bearing stiffness",
                    evidence=("harmonics_2x3x",), ranges=RANGES, draw=_draw)
