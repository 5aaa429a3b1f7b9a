"""``misalignment``: a 2X load fixed in the base frame, F = Re(V e^{2 i Omega t}).

Forms (one table; the fields add up):

* the **line load** at ``node``: F2 cos(2 Omega t + beta) along the direction at angle alpha from +z_s toward
  +x_s (``force`` [N], ``angle_deg``, ``phase_deg``);
* the **elliptic load** at ``node``: independent x and z components, F_x cos(2 Omega t + beta_x) and F_z cos(2
  Omega t + beta_z) (``force_x``, ``phase_x_deg``, ``force_z``, ``phase_z_deg``): an elliptic 2X orbit of the
  load; the line load is the special case beta_x = beta_z (mod 180 deg);
* a **pair across a coupling**: with ``node_b`` (or ``station_b``), minus ``ratio_b`` times the load at
  ``node`` acts at ``node_b`` (``ratio_b`` = 1: a pure force couple; 0, the default: no second load).

Verified: frequency-domain solution at 2 Omega; the elliptic load with equal phases equals the line load.

Diagnosis: at every node, the elliptic load with a partner node (the next node, and the one after it, as the
other side of a coupling): F_x and F_z are two complex linear coefficients (unit :data:`MISALIGNMENT_UNIT`), the
partner's ratio one nonlinear parameter (linear scale [-1.5, 1.5], start 0: the single-node load). This nests the
narrow line load of one node (ratio 0, equal phases), which the battery draws. The former line-load candidate
fitted the direction on a 15-deg grid; the elliptic form needs no grid. Signature: a 2X load fixed in the base
frame (no change of the FRFs at rest).

Not modelled: a parallel or angular shaft offset as a geometric (displacement) input; its 2X reaction through a
flexible coupling is the force pair above.

Battery: node 1 (drive-end coupling) or a bearing node, force [1, 5] N, angle and phase U(0, 360). 1 N at B1: 2X
1.1 sigma at 400 rpm; at node 1 or B2: 4-17 sigma (1 % noise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..effect_ops import project, rotating, unit
from ..errors import check_range
from . import CANDIDATE_KEY as KEY
from . import Candidate, EffectType, Param, phase_deg

MISALIGNMENT_UNIT = 1.0      #: [N] load of a unit linear coefficient
RANGES = {"force": (1.0, 5.0), "angle_deg": (0.0, 360.0), "phase_deg": (0.0, 360.0)}
RATIO_B = (-1.5, 1.5)        #: bounds of the fitted partner ratio


@dataclass(frozen=True)
class Misalignment:
    key: str
    node: int
    force: float = 0.0          #: line load: 2X amplitude [N]
    angle_deg: float = 0.0      #: line load: direction from +z_s toward +x_s
    phase_deg: float = 0.0
    force_x: float = 0.0        #: elliptic load: x amplitude [N]
    phase_x_deg: float = 0.0
    force_z: float = 0.0        #: elliptic load: z amplitude [N]
    phase_z_deg: float = 0.0
    node_b: int | None = None   #: partner node across a coupling (None: no second load)
    ratio_b: float = 0.0        #: the load at node_b is -ratio_b times the load at node
    type: str = "misalignment"

    def __post_init__(self):
        p = f"effects.{self.key}"
        for f in ("force", "force_x", "force_z"):
            check_range(f"{p}.{f}", getattr(self, f), 0.0, 1e5, "N")
        for f in ("angle_deg", "phase_deg", "phase_x_deg", "phase_z_deg"):
            check_range(f"{p}.{f}", getattr(self, f), -360.0, 360.0, "deg")
        check_range(f"{p}.ratio_b", self.ratio_b, -10.0, 10.0, "")
        if self.node_b is not None and self.node_b == self.node:
            raise ValueError(f"{p}.node_b: expected a node other than node {self.node}, got {self.node_b}")


class MisalignmentOp:
    def __init__(self, model, effect):
        n = model.n_dof
        iu, iw = model.dof(effect.node, "u"), model.dof(effect.node, "w")
        a = math.radians(effect.angle_deg)
        comps = []                               # (suffix, V at node) complex physical loads at order 2
        if effect.force:
            v = np.zeros(n, complex)
            v[iu], v[iw] = effect.force * math.sin(a), effect.force * math.cos(a)
            comps.append(("", v * np.exp(1j * math.radians(effect.phase_deg))))
        for sfx, i, F, ph in (("x", iu, effect.force_x, effect.phase_x_deg),
                              ("z", iw, effect.force_z, effect.phase_z_deg)):
            if F:
                v = np.zeros(n, complex)
                v[i] = F * np.exp(1j * math.radians(ph))
                comps.append((sfx, v))
        if effect.node_b is not None and effect.ratio_b:
            ju, jw = model.dof(effect.node_b, "u"), model.dof(effect.node_b, "w")
            for k, (sfx, v) in enumerate(comps):
                w = v.copy()
                w[ju] -= effect.ratio_b * v[iu]
                w[jw] -= effect.ratio_b * v[iw]
                comps[k] = (sfx, w)
        self.components = comps
        self.dofs = [iu, iw] + ([model.dof(effect.node_b, "u"), model.dof(effect.node_b, "w")]
                                if effect.node_b is not None else [])
        self.V = sum((v for _, v in comps), np.zeros(n, complex))

    def prepare(self, T, speed):
        Vr, Vi = project(T, self.V.real), project(T, self.V.imag)
        # Re(V e^{2 i phi}) = cos(2 phi) Re V - sin(2 phi) Im V
        return "forcing", rotating(-Vi, Vr, speed, 0.0, order=2)

    def basis_loads(self, model):
        """Unit loads at the node and the partner node (the partner's ratio may change in a fit)."""
        return [unit(model.n_dof, i) for i in self.dofs]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex)."""
        return 2, self.V

    def harmonic_loads(self, speed):
        """The load by component [(suffix, order, V)]: each is linear in its own complex amplitude (the
        diagnosis fits them as separate linear coefficients ``<key>.<suffix>``; suffix '' for the line load)."""
        return [(sfx, 2, v) for sfx, v in self.components]


def operator(model, e, rig, section):
    return MisalignmentOp(model, e)


def _candidate(n, nb):
    return Candidate("misalignment", {"node": n, "node_b": nb},
                     {KEY: {"type": "misalignment", "node": n, "force_x": MISALIGNMENT_UNIT,
                            "force_z": MISALIGNMENT_UNIT, "node_b": nb, "ratio_b": 0.0}},
                     (Param(f"{KEY}.ratio_b", 0.0, *RATIO_B, log=False),),
                     linear_effects=True, n_linear=4)


def candidates(rig):
    nn = rig.n_nodes
    out = []
    for step in (1, 2):
        for n in range(1, nn + 1):
            nb = n + step if n + step <= nn else n - step
            out.append(_candidate(n, nb))
    return out


def report(fit):
    c = fit.coefficients
    fx = c.get(f"{KEY}.x", 0j) * MISALIGNMENT_UNIT
    fz = c.get(f"{KEY}.z", 0j) * MISALIGNMENT_UNIT
    out = {"force_N": float(math.hypot(abs(fx), abs(fz))), "force_x_N": float(abs(fx)),
           "phase_x_deg": phase_deg(fx), "force_z_N": float(abs(fz)), "phase_z_deg": phase_deg(fz),
           "ratio_b": float(fit.values.get(f"{KEY}.ratio_b", 0.0))}
    # the direction and phase of the equivalent line load (exact when the phases agree mod 180 deg)
    z = fz if abs(fz) >= abs(fx) else fx
    s = 1.0 if abs(z) == 0 else np.conj(z) / abs(z)
    out["angle_deg"] = float(math.degrees(math.atan2((fx * s).real, (fz * s).real)) % 360.0)
    return out


def fitted_table(p):
    return {"force_x": p["force_x_N"], "phase_x_deg": p["phase_x_deg"], "force_z": p["force_z_N"],
            "phase_z_deg": p["phase_z_deg"], "ratio_b": p["ratio_b"]}


def _draw(ctx):
    nodes = sorted({1} | {b.node for b in ctx.baseline.bearings})
    return {}, {"type": "misalignment", "node": ctx.choice(nodes), "force": ctx.uniform("force"),
                "angle_deg": ctx.phase(), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="misalignment", rank=100, summary="a 2X load fixed in the base frame", spec=Misalignment,
                    operator=operator, candidates=candidates, report=report, fitted_table=fitted_table,
                    signature="a 2X load fixed in the base frame (no change of the FRFs at rest)",
                    evidence=("harmonics_2x3x",), ranges=RANGES, draw=_draw)
