"""``misalignment``: a 2X load fixed in the base frame, F = Re(V e^{2 i Omega t}) (a flexible coupling), or a 1X
load turning with the rotor (a rigid coupling with a parallel offset).

Forms (one table; the fields add up):

* the **line load** at ``node``: F2 cos(2 Omega t + beta) along the direction at angle alpha from +z_s toward
  +x_s (``force`` [N], ``angle_deg``, ``phase_deg``);
* the **elliptic load** at ``node``: independent x and z components, F_x cos(2 Omega t + beta_x) and F_z cos(2
  Omega t + beta_z) (``force_x``, ``phase_x_deg``, ``force_z``, ``phase_z_deg``): an elliptic 2X orbit of the
  load; the line load is the special case beta_x = beta_z (mod 180 deg);
* the **rigid-coupling load** at ``node``: a force of constant magnitude F1 turning with the rotor, F_x = F1
  sin(Omega t + beta1), F_z = F1 cos(Omega t + beta1) (``force_1x`` [N], ``phase_1x_deg``), the unbalance's
  sense and form without its Omega^2. A rigid coupling joining two shafts with a parallel offset delta forces
  them together with k delta along the offset, which turns with the shafts (Hussain & Redmond 2002, the model
  of ROSS's rigid coupling); its mean part is a static load the probes' free offsets do not see;
* a **pair across a coupling**: with ``node_b`` (or ``station_b``), minus ``ratio_b`` times the load at
  ``node`` acts at ``node_b`` (``ratio_b`` = 1: a pure force couple; 0, the default: no second load).

Verified: frequency-domain solution at 2 Omega; the elliptic load with equal phases equals the line load; the
rigid-coupling load at a disk node equals an unbalance F1 / Omega^2 there (the forward model's unbalance path);
the forward model equals the harmonic balance that samples the time-domain forcing, for every form.

Diagnosis: at every coupling and bearing the rig declares (:func:`places`; every node when it declares no
coupling), the elliptic load with a partner node (the next node, and the one after it, as the
other side of a coupling): F_x and F_z are two complex linear coefficients (unit :data:`MISALIGNMENT_UNIT`), the
partner's ratio one nonlinear parameter (linear scale [-1.5, 1.5], start 0: the single-node load). This nests the
narrow line load of one node (ratio 0, equal phases), which the battery draws. The former line-load candidate
fitted the direction on a 15-deg grid; the elliptic form needs no grid. Signature: a 2X load fixed in the base
frame (no change of the FRFs at rest). And at the same nodes, the rigid-coupling load with the next node as partner
(``form: rigid`` in the candidate's location; one complex coefficient, the ratio as above): a 1X that does not
scale as Omega^2, largest where the unbalance response is small (low speed).

Not modelled: a parallel or angular shaft offset as a geometric (displacement) input; its 2X reaction through a
flexible coupling is the force pair above, its reaction through a rigid coupling the turning 1X load.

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
    force_1x: float = 0.0       #: rigid-coupling load: 1X amplitude turning with the rotor [N]
    phase_1x_deg: float = 0.0
    node_b: int | None = None   #: partner node across a coupling (None: no second load)
    ratio_b: float = 0.0        #: the load at node_b is -ratio_b times the load at node
    type: str = "misalignment"

    def __post_init__(self):
        p = f"effects.{self.key}"
        for f in ("force", "force_x", "force_z", "force_1x"):
            check_range(f"{p}.{f}", getattr(self, f), 0.0, 1e5, "N")
        for f in ("angle_deg", "phase_deg", "phase_x_deg", "phase_z_deg", "phase_1x_deg"):
            check_range(f"{p}.{f}", getattr(self, f), -360.0, 360.0, "deg")
        check_range(f"{p}.ratio_b", self.ratio_b, -10.0, 10.0, "")
        if self.node_b is not None and self.node_b == self.node:
            raise ValueError(f"{p}.node_b: expected a node other than node {self.node}, got {self.node_b}")


class MisalignmentOp:
    def __init__(self, model, effect):
        n = model.n_dof
        iu, iw = model.dof(effect.node, "u"), model.dof(effect.node, "w")
        a = math.radians(effect.angle_deg)
        comps = []                      # (suffix, order, V) complex physical loads, Re(V e^{i order phi})
        if effect.force:
            v = np.zeros(n, complex)
            v[iu], v[iw] = effect.force * math.sin(a), effect.force * math.cos(a)
            comps.append(("", 2, v * np.exp(1j * math.radians(effect.phase_deg))))
        for sfx, i, F, ph in (("x", iu, effect.force_x, effect.phase_x_deg),
                              ("z", iw, effect.force_z, effect.phase_z_deg)):
            if F:
                v = np.zeros(n, complex)
                v[i] = F * np.exp(1j * math.radians(ph))
                comps.append((sfx, 2, v))
        if effect.force_1x:
            # turning with the rotor in the unbalance's sense: Re(-i e^{i phi}) = sin phi on x, cos phi on z
            v = np.zeros(n, complex)
            v[iu], v[iw] = -1j, 1.0
            comps.append(("r", 1, v * effect.force_1x * np.exp(1j * math.radians(effect.phase_1x_deg))))
        if effect.node_b is not None and effect.ratio_b:
            ju, jw = model.dof(effect.node_b, "u"), model.dof(effect.node_b, "w")
            for k, (sfx, order, v) in enumerate(comps):
                w = v.copy()
                w[ju] -= effect.ratio_b * v[iu]
                w[jw] -= effect.ratio_b * v[iw]
                comps[k] = (sfx, order, w)
        self.components = comps
        self.dofs = [iu, iw] + ([model.dof(effect.node_b, "u"), model.dof(effect.node_b, "w")]
                                if effect.node_b is not None else [])
        self.n_dof = n
        self.by_order = {}
        for _, order, v in comps:
            self.by_order[order] = self.by_order.get(order, np.zeros(n, complex)) + v

    def prepare(self, T, speed):
        # Re(V e^{n i phi}) = cos(n phi) Re V - sin(n phi) Im V, summed over the orders present
        fns = [rotating(-project(T, V.imag), project(T, V.real), speed, 0.0, order=order)
               for order, V in sorted(self.by_order.items())]
        if len(fns) == 1:
            return "forcing", fns[0]
        return "forcing", lambda t: sum(f(t) for f in fns)

    def basis_loads(self, model):
        """Unit loads at the node and the partner node (the partner's ratio may change in a fit)."""
        return [unit(model.n_dof, i) for i in self.dofs]

    def harmonic_load(self, speed):
        """(order, V): the forcing is Re(V e^{i order speed t}) (physical DOFs, complex). A table with loads of
        both orders has no single (order, V): :meth:`harmonic_loads` gives them by component."""
        if len(self.by_order) > 1:
            raise ValueError("misalignment: loads at 1X and 2X; use harmonic_loads")
        if not self.by_order:
            return 2, np.zeros(self.n_dof, complex)
        return next(iter(self.by_order.items()))

    def harmonic_loads(self, speed):
        """The load by component [(suffix, order, V)]: each is linear in its own complex amplitude (the
        diagnosis fits them as separate linear coefficients ``<key>.<suffix>``; suffix '' for the line load,
        'x', 'z' for the elliptic load, 'r' for the rigid-coupling load)."""
        return list(self.components)


def operator(model, e, rig, section):
    return MisalignmentOp(model, e)


def _candidate(n, nb, rank=0):
    return Candidate("misalignment", {"node": n, "node_b": nb},
                     {KEY: {"type": "misalignment", "node": n, "force_x": MISALIGNMENT_UNIT,
                            "force_z": MISALIGNMENT_UNIT, "node_b": nb, "ratio_b": 0.0}},
                     (Param(f"{KEY}.ratio_b", 0.0, *RATIO_B, log=False),),
                     linear_effects=True, n_linear=4, rank=rank)


def _candidate_rigid(n, nb, rank=0):
    return Candidate("misalignment", {"node": n, "node_b": nb, "form": "rigid"},
                     {KEY: {"type": "misalignment", "node": n, "force_1x": MISALIGNMENT_UNIT, "node_b": nb,
                            "ratio_b": 0.0}},
                     (Param(f"{KEY}.ratio_b", 0.0, *RATIO_B, log=False),),
                     linear_effects=True, n_linear=2, rank=rank)


def places(rig) -> tuple:
    """Nodes where a misalignment is looked for: the rig's couplings and bearings when it declares a coupling
    (a misalignment's loads act where shafts are joined or a bearing is out of line), else every node."""
    if rig.couplings:
        return tuple(sorted({c.node for c in rig.couplings} | {b.node for b in rig.bearings}))
    return tuple(range(1, rig.n_nodes + 1))


def place_rank(rig, node) -> int:
    """0 at a coupling (or anywhere when the rig declares none), 1 elsewhere (a bearing): where records that
    cannot tell the places apart name the misalignment (a coupling's fault first; ``Candidate.rank``)."""
    return 0 if not rig.couplings or node in {c.node for c in rig.couplings} else 1


def candidates(rig):
    nn = rig.n_nodes
    nodes = places(rig)
    out = []
    for step in (1, 2):
        for n in nodes:
            nb = n + step if n + step <= nn else n - step
            out.append(_candidate(n, nb, place_rank(rig, n)))
    for n in nodes:
        out.append(_candidate_rigid(n, n + 1 if n < nn else n - 1, place_rank(rig, n)))
    return out


def report(fit):
    c = fit.coefficients
    if f"{KEY}.r" in c:
        f1 = c[f"{KEY}.r"] * MISALIGNMENT_UNIT
        return {"form": "rigid", "force_1x_N": float(abs(f1)), "phase_1x_deg": phase_deg(f1),
                "force_N": float(abs(f1)), "ratio_b": float(fit.values.get(f"{KEY}.ratio_b", 0.0))}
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
    if p.get("form") == "rigid":
        return {"force_1x": p["force_1x_N"], "phase_1x_deg": p["phase_1x_deg"], "ratio_b": p["ratio_b"]}
    return {"force_x": p["force_x_N"], "phase_x_deg": p["phase_x_deg"], "force_z": p["force_z_N"],
            "phase_z_deg": p["phase_z_deg"], "ratio_b": p["ratio_b"]}


def _draw(ctx):
    nodes = sorted({1} | {b.node for b in ctx.baseline.bearings})
    return {}, {"type": "misalignment", "node": ctx.choice(nodes), "force": ctx.uniform("force"),
                "angle_deg": ctx.phase(), "phase_deg": ctx.phase()}


EFFECT = EffectType(id="misalignment", rank=100,
                    summary="a 2X load fixed in the base frame, or a 1X load turning with the rotor (rigid coupling)",
                    spec=Misalignment, operator=operator, candidates=candidates, report=report,
                    fitted_table=fitted_table,
                    signature="a 2X load fixed in the base frame, or a 1X load that does not scale as Omega^2 "
                              "(no change of the FRFs at rest)",
                    evidence=("harmonics_2x3x",), ranges=RANGES, draw=_draw)
