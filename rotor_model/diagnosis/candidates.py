"""Candidate model extensions of the diagnosis: for every effect id, where it can sit and which parameters are fitted
(pipeline: effects -> **candidates** -> engine).

A candidate is one effect at one location (node, element, bearing or disk, as named in the rig file), with

* nonlinear parameters (rig vocabulary names ``<key>.<field>``, fitted by nonlinear least squares), and
* linear coefficients: the complex unbalance of each disk and, for the forcing effects (bow, skew, 2X load), the
  complex amplitude of the load, fitted in closed form (variable projection; see ``forward``).

Parameter counts (used by the selection penalty) count every fitted real number: a complex coefficient is 2.
Bounds and starting values are physical: start values are never the answer of a test set (the test generator
draws its truths at random, see ``battery``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

KEY = "diag"                 #: key of the candidate effect in the extended rig ([effects.diag])
BOW_UNIT = 1e-5              #: [m] bow amplitude of a unit linear coefficient
SKEW_UNIT = 1e-3             #: [rad]
MISALIGNMENT_UNIT = 1.0      #: [N]
CUBIC_SCREEN_START = 1e8     #: [N/m^3]


@dataclass(frozen=True)
class Param:
    name: str                #: rig vocabulary name
    start: float
    lo: float
    hi: float
    log: bool = True
    grid: tuple = ()         #: values tried before the local fit (the best combination starts it)

    def to_x(self, v):
        return math.log(v / self.start) if self.log else (v - self.start) / self.scale

    def from_x(self, x):
        return self.start * math.exp(x) if self.log else self.start + x * self.scale

    @property
    def scale(self):
        return max(self.hi - self.lo, 1e-300)

    @property
    def x_bounds(self):
        return (math.log(self.lo / self.start), math.log(self.hi / self.start)) if self.log else \
            ((self.lo - self.start) / self.scale, (self.hi - self.start) / self.scale)


@dataclass(frozen=True)
class Candidate:
    effect: str
    location: dict                           #: e.g. {"node": 12}, {"bearing": "bearing2"}, {}
    tables: dict = field(default_factory=dict)   #: [effects.<key>] tables of the extension
    params: tuple = ()                       #: nonlinear Params of the effect
    linear_effects: bool = False             #: the tables' forcing amplitudes are linear coefficients
    n_linear: int = 0                        #: real linear coefficients beyond the unbalances
    nonlinear_unbalance: bool = False        #: cubic bearing: the unbalances are nonlinear parameters

    @property
    def label(self):
        loc = ", ".join(f"{k} {v}" for k, v in self.location.items())
        return f"{self.effect}" + (f" ({loc})" if loc else "")

    @property
    def n_params(self):
        return len(self.params) + self.n_linear


def drift_params(rig):
    """The drift subset: each bearing's kxx, kzz, dxx, dzz within a factor 3 of the baseline (log scaled). The
    unbalances (magnitude and phase of each disk) are always fitted, as linear coefficients."""
    out = []
    for b in rig.bearings:
        for f in ("kxx", "kzz", "dxx", "dzz"):
            v = getattr(b, f)
            if v > 0:
                out.append(Param(f"{b.key}.{f}", v, v / 3.0, v * 3.0))
    return tuple(out)


def candidates(rig, effect: str, *, support_freqs_hz=(35.0, 50.0, 70.0, 100.0, 140.0, 200.0)):
    """Every (location, start) candidate of ``effect`` on ``rig`` (a list; the engine screens them)."""
    n_nodes, n_el = rig.n_nodes, rig.n_nodes - 1
    out = []
    if effect == "bearing_cross_coupling":
        for b in rig.bearings:
            s = math.sqrt(b.kxx * b.kzz)
            out.append(Candidate(effect, {"bearing": b.key},
                                 params=(Param(f"{b.key}.kxz", 0.0, -0.9 * s, 0.9 * s, log=False),
                                         Param(f"{b.key}.kzx", 0.0, -0.9 * s, 0.9 * s, log=False))))
    elif effect == "added_mass":
        for n in range(1, n_nodes + 1):
            out.append(Candidate(effect, {"node": n},
                                 {KEY: {"type": "added_mass", "node": n, "mass": 0.02}},
                                 (Param(f"{KEY}.mass", 0.02, 1e-4, 2.0),)))
    elif effect == "base_flexibility":
        # one candidate per bearing; the support stiffnesses start from the best point of a grid of support
        # frequencies (x and z independently, 1 kg housing), the damping at 3 % of critical
        m = 1.0
        kk = [m * (2 * math.pi * f) ** 2 for f in support_freqs_hz]
        k0 = kk[len(kk) // 2]
        d0 = 2 * 0.03 * math.sqrt(k0 * m)
        for b in rig.bearings:
            out.append(Candidate(effect, {"bearing": b.key},
                                 {KEY: {"type": "base_flexibility", "bearing": b.key, "mass": m, "kxx": k0,
                                        "kzz": k0, "dxx": d0, "dzz": d0}},
                                 (Param(f"{KEY}.mass", m, 0.05, 20.0),
                                  Param(f"{KEY}.kxx", k0, k0 / 100, k0 * 100, grid=tuple(kk)),
                                  Param(f"{KEY}.kzz", k0, k0 / 100, k0 * 100, grid=tuple(kk)),
                                  Param(f"{KEY}.dxx", d0, d0 / 100, d0 * 100),
                                  Param(f"{KEY}.dzz", d0, d0 / 100, d0 * 100))))
    elif effect == "shaft_bow":
        out.append(Candidate(effect, {}, {KEY: {"type": "shaft_bow", "amplitude": BOW_UNIT, "phase_deg": 0.0}},
                             linear_effects=True, n_linear=2))
    elif effect == "disk_skew":
        for d in rig.disks:
            out.append(Candidate(effect, {"disk": d.key},
                                 {KEY: {"type": "disk_skew", "disk": d.key, "angle": SKEW_UNIT, "phase_deg": 0.0}},
                                 linear_effects=True, n_linear=2))
    elif effect == "stiffness_asymmetry":
        out.append(Candidate(effect, {},
                             {KEY: {"type": "stiffness_asymmetry", "ratio": 0.01, "phase_deg": 0.0}},
                             (Param(f"{KEY}.ratio", 0.01, 1e-4, 0.45, grid=(0.005, 0.02, 0.06)),
                              Param(f"{KEY}.phase_deg", 0.0, -180.0, 180.0, log=False,
                                    grid=tuple(np.arange(-90.0, 90.0, 15.0))))))
    elif effect == "breathing_crack":
        for e in range(1, n_el + 1):
            out.append(Candidate(effect, {"element": e},
                                 {KEY: {"type": "breathing_crack", "element": e, "depth": 0.1, "phase_deg": 0.0}},
                                 (Param(f"{KEY}.depth", 0.1, 1e-3, 0.85, grid=(0.05, 0.2, 0.5)),
                                  Param(f"{KEY}.phase_deg", 0.0, -360.0, 360.0, log=False,
                                        grid=tuple(np.arange(0.0, 360.0, 45.0))))))
    elif effect == "bearing_nonlinearity":
        for b in rig.bearings:
            out.append(Candidate(effect, {"bearing": b.key},
                                 {KEY: {"type": "bearing_nonlinearity", "bearing": b.key, "k3": CUBIC_SCREEN_START}},
                                 (Param(f"{KEY}.k3", CUBIC_SCREEN_START, 1e4, 1e15),), nonlinear_unbalance=True))
    elif effect == "misalignment":
        # the effect's own model: a 2X line load along angle_deg (nonlinear, grid over half a turn; a load along
        # a + 180 is the same load with the phase + 180), force and phase as one complex linear coefficient
        for n in range(1, n_nodes + 1):
            out.append(Candidate(effect, {"node": n},
                                 {KEY: {"type": "misalignment", "node": n, "force": MISALIGNMENT_UNIT,
                                        "angle_deg": 0.0, "phase_deg": 0.0}},
                                 (Param(f"{KEY}.angle_deg", 0.0, -90.0, 270.0, log=False,
                                        grid=tuple(np.arange(0.0, 180.0, 15.0))),),
                                 linear_effects=True, n_linear=2))
    else:
        raise ValueError(f"effect: no candidates for {effect!r}")
    return out
