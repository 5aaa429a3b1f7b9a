"""Model extensions for effects the linear baseline omits (physics.md 9), selectable in the rig file.

Each effect is a frozen dataclass of SI parameters, read from ``[effects.<key>]`` with ``type = "<effect id>"``;
its parameters join the rig vocabulary as ``<key>.<field>``. Two kinds:

* **model-level** (change the matrices; the solvers see an ordinary linear model):
  ``added_mass`` (a rigid point mass/inertia at a node), ``base_flexibility`` (the bearing housing is a mass on
  springs and dampers to the base: two extra DOFs per support, a support mode under the bearing);
  ``bearing_cross_coupling`` is not an effect object: it is the bearings' ``kxz, kzx, dxz, dzx``.
* **forcing / time-varying / nonlinear** (enter the stepper's right-hand side, in physical coordinates):

  - ``shaft_bow``: a residual bow q_b rotating with the shaft, amplitude a [m] with shape sin(pi y/L), phase beta;
    the elastic and internal-damping forces act on q - q_b: F = (K_s + Omega K_i) q_b + D_i q_b'
    (the probes see q, which includes the bow: slow-roll runout).
  - ``disk_skew``: the disk plane tilted by tau [rad] from the section, rotating: the disk's tilt angles are the
    section's plus q_sk = tau (cos phi, -sin phi) on (theta, psi), phi = Omega t + beta, so
    F = -(M_d q_sk'' + Omega G_d q_sk') = (I_d - I_p) tau Omega^2 (cos phi, -sin phi) (moment unbalance).
  - ``stiffness_asymmetry``: EI_1,2 = EI (1 +- eps) along rotating principal axes at phi = Omega t + beta:
    Delta K(t) = eps sum_e EI_e [cos 2phi (B_tt - B_pp) - sin 2phi (B_tp + B_pt)], B_ab = int N_a'^T N_b' dy
    (bending curvatures theta', psi'); 2X response with gravity. Internal damping keeps the symmetric form.
  - ``breathing_crack``: a crack in one element, weight-dominated breathing (Mayes & Davies): EI_1 = EI (1 - kappa
    f(phi)), EI_2 = EI with f = (1 + cos phi)/2, i.e. Delta K(t) = -kappa f/2 EI [(B_tt + B_pp) + cos 2phi
    (B_tt - B_pp) - sin 2phi (B_tp + B_pt)] on the cracked element: 1X, 2X, 3X.
  - ``bearing_nonlinearity``: a cubic radial spring at a bearing, F = -k3 (u^2 + w^2) (u, w) [k3 in N/m^3].
  - ``misalignment``: a 2X load fixed in the base frame at a station, F = F2 cos(2 Omega t + beta) along the
    direction at angle alpha from +z_s toward +x_s.

Rotor angle convention as the unbalance (physics.md 5.3): phi = Omega t + beta, measured from +z_s toward +x_s.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields

import numpy as np

from .errors import RigError, check_positive, check_range

EFFECT_IDS = ("none", "parameter_drift", "bearing_cross_coupling", "added_mass", "base_flexibility", "shaft_bow",
              "disk_skew", "stiffness_asymmetry", "breathing_crack", "bearing_nonlinearity", "misalignment")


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


@dataclass(frozen=True)
class BaseFlexibility:
    key: str
    bearing: str                #: key of the bearing whose housing is flexible (e.g. 'bearing2')
    mass: float                 #: housing/support mass [kg]
    kxx: float                  #: support stiffness to the base [N/m]
    kzz: float
    dxx: float = 0.0            #: support damping [N s/m]
    dzz: float = 0.0
    type: str = "base_flexibility"

    def __post_init__(self):
        p = f"effects.{self.key}"
        check_positive(f"{p}.mass", self.mass, "kg")
        check_positive(f"{p}.kxx", self.kxx, "N/m")
        check_positive(f"{p}.kzz", self.kzz, "N/m")
        check_range(f"{p}.dxx", self.dxx, 0.0, 1e9, "N s/m")
        check_range(f"{p}.dzz", self.dzz, 0.0, 1e9, "N s/m")


@dataclass(frozen=True)
class ShaftBow:
    key: str
    amplitude: float            #: bow at mid-shaft [m]
    phase_deg: float = 0.0
    type: str = "shaft_bow"

    def __post_init__(self):
        check_range(f"effects.{self.key}.amplitude", self.amplitude, 0.0, 0.1, "m")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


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


@dataclass(frozen=True)
class StiffnessAsymmetry:
    key: str
    ratio: float                #: eps = (EI_1 - EI_2) / (EI_1 + EI_2)
    phase_deg: float = 0.0      #: direction of the stiffer axis at t = 0
    type: str = "stiffness_asymmetry"

    def __post_init__(self):
        check_range(f"effects.{self.key}.ratio", self.ratio, 0.0, 0.5, "")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


@dataclass(frozen=True)
class BreathingCrack:
    key: str
    element: int                #: 1-based element number
    depth: float                #: kappa: relative loss of EI across the crack when fully open
    phase_deg: float = 0.0      #: direction of the crack (fully open when phi = 0 points down... see module doc)
    type: str = "breathing_crack"

    def __post_init__(self):
        check_range(f"effects.{self.key}.depth", self.depth, 0.0, 0.9, "")
        check_range(f"effects.{self.key}.phase_deg", self.phase_deg, -360.0, 360.0, "deg")


@dataclass(frozen=True)
class BearingNonlinearity:
    key: str
    bearing: str
    k3: float                   #: cubic radial stiffness [N/m^3]
    type: str = "bearing_nonlinearity"

    def __post_init__(self):
        check_range(f"effects.{self.key}.k3", self.k3, 0.0, 1e16, "N/m^3")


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


TYPES = {c.__dataclass_fields__["type"].default: c for c in
         (AddedMass, BaseFlexibility, ShaftBow, DiskSkew, StiffnessAsymmetry, BreathingCrack, BearingNonlinearity,
          Misalignment)}


def effect_fields(effect) -> tuple:
    """Numeric parameter names of an effect (its part of the rig vocabulary)."""
    return tuple(f.name for f in fields(effect) if f.name not in ("key", "type", "node", "bearing", "disk",
                                                                   "element"))


def parse_effects(table: dict, rig_parts: dict) -> tuple:
    """Effects from the ``[effects]`` TOML table; ``rig_parts`` gives stations, disks, bearings, nodes, elements."""
    out = []
    for key, d in table.items():
        w = f"effects.{key}"
        if not isinstance(d, dict):
            raise RigError(f"{w}: expected a table with a 'type', got {d!r}")
        typ = d.get("type")
        if typ not in TYPES:
            raise RigError(f"{w}.type: expected one of {sorted(TYPES)}, got {typ!r}")
        cls = TYPES[typ]
        allowed = {f.name for f in fields(cls)} - {"key"} | ({"station"} if "node" in cls.__dataclass_fields__
                                                            else set())
        for k in d:
            if k not in allowed:
                raise RigError(f"{w}.{k}: unknown key for type {typ!r}; expected one of {sorted(allowed)}")
        kw = {}
        for f in fields(cls):
            if f.name in ("key", "type"):
                continue
            if f.name == "node":
                kw["node"] = _node(d, w, rig_parts)
                continue
            if f.name in ("bearing", "disk"):
                v = d.get(f.name)
                pool = rig_parts["bearings" if f.name == "bearing" else "disks"]
                if v not in pool:
                    raise RigError(f"{w}.{f.name}: expected one of {sorted(pool)}, got {v!r}")
                kw[f.name] = v
                continue
            if f.name == "element":
                v = d.get("element")
                ne = rig_parts["n_elements"]
                if isinstance(v, bool) or not isinstance(v, int) or not (1 <= v <= ne):
                    raise RigError(f"{w}.element: expected an integer in [1, {ne}], got {v!r}")
                kw["element"] = v
                continue
            if f.name in d:
                v = d[f.name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise RigError(f"{w}.{f.name}: expected a finite number, got {v!r}")
                kw[f.name] = float(v)
            elif f.default is MISSING:
                raise RigError(f"{w}.{f.name}: required number is missing")
        out.append(cls(key=key, **kw))
    return tuple(out)


def _node(d, w, parts):
    if "station" in d and "node" in d:
        raise RigError(f"{w}: give either 'node' or 'station', not both")
    if "station" in d:
        st = d["station"]
        if st not in parts["stations"]:
            raise RigError(f"{w}.station: expected one of {sorted(k for k in parts['stations'] if k[0] != 'N')}, "
                           f"got {st!r}")
        return parts["stations"][st]
    n = d.get("node")
    nn = parts["n_nodes"]
    if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= nn):
        raise RigError(f"{w}.node: expected an integer in [1, {nn}] (or a 'station'), got {n!r}")
    return n


def effect_to_dict(e) -> dict:
    return {f.name: getattr(e, f.name) for f in fields(e) if f.name != "key"}
