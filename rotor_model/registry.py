"""The parameter registry: the one home of what a rig parameter is (pipeline: beside the rig; read by the rig
loader, the FMU interface table, updating and diagnosis).

A parameter is addressed by its name in the rig vocabulary, ``<head>.<attr>``: ``bearing2.kzz``, ``ud.E_l``,
``damping.eta2``, ``disk1.unbalance``, ``operation.speed_rpm``. The head is a group name (``damping``, ``shaft``,
``gravity``, ``base``, ``operation``) or the key of a component of the rig (a material, bearing, disk or effect),
so a concrete name is resolved against a rig. For every kind of parameter (:data:`KINDS`, one per group and
attribute) the registry holds

* ``unit`` and ``description``;
* ``valid``: the range the rig loader accepts (plausibility limits that keep every matrix finite);
* ``bounds``: the search range of updating and the FMU parameter's [min, max]. The study's Table 3 gives them
  for the 22 identified parameters of its rig (:data:`TABLE3_BOUNDS`, by name); a few kinds have default bounds
  (the bearings' cross terms); the others have none;
* ``variability``: ``tunable`` (may change during a run: it only scales a load) or ``fixed``;
* ``log``: searched in log10 space (bounds spanning two decades or more, positive);
* ``drift``: part of the diagnosis's drift subset, fitted within a factor :data:`DRIFT_FACTOR` of the baseline
  (log scaled).

Effect parameters (``<effect key>.<field>``) are resolved through :mod:`rotor_model.effects`; they have no unit
and no bounds here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import RigError, check_real, show

# Plausibility limits (SI). They are far outside any real rig; their job is to keep every number that reaches
# the element matrices finite (a 1e300 m shaft or a 1e300 Pa modulus overflows to inf/NaN in K and M).
MAX_LENGTH = 1e3            #: shaft length [m]
MIN_LENGTH = 1e-3           #: shaft length [m]: shorter elements make EI/L^3 overflow
MAX_DIAMETER = 10.0         #: shaft and disk diameters, disk thickness [m]
MIN_DIAMETER = 1e-4         #: shaft outer diameter [m]: below this I ~ d^4 underflows towards 0
MAX_DENSITY = 1e5           #: [kg/m^3] (osmium: 2.26e4)
MIN_DENSITY = 1e-3          #: [kg/m^3]: M must stay positive definite
MAX_MODULUS = 1e13          #: E_l, E_t, G_lt [Pa] (diamond: 1.2e12)
MAX_BEARING = 1e15          #: |k..| [N/m] and |d..| [N.s/m]

DRIFT_FACTOR = 3.0          #: drift parameters are fitted within [value / 3, value * 3]

#: the groups whose head is a fixed word (the other heads are keys of the rig's components)
RESERVED = ("damping", "shaft", "gravity", "base", "operation")


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval of accepted values."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def check(self, name: str, value, unit: str = "", error: type = RigError) -> float:
        """``float(value)`` or ``error`` in the package's one message form (:func:`~rotor_model.errors.check_real`)."""
        return check_real(name, value, self.lo, self.hi, "" if unit == "1" else unit, lo_open=self.lo_open,
                          hi_open=self.hi_open, error=error)


@dataclass(frozen=True)
class ParameterKind:
    """One attribute of one group: what every parameter ``<head>.<attr>`` of that group is."""

    group: str                  #: 'material' | 'damping' | 'shaft' | 'bearing' | 'disk' | 'gravity' | 'base' | ...
    attr: str
    unit: str                   #: SI unit, FMI spelling ('N.s/m'); '1' for a ratio
    description: str
    valid: Range                #: what the rig loader accepts
    variability: str = "fixed"  #: 'fixed' | 'tunable'
    log: bool = False
    bounds: tuple | None = None  #: default search / FMU range when TABLE3_BOUNDS has none for the name
    drift: bool = False


@dataclass(frozen=True)
class Parameter:
    """One concrete parameter of one rig."""

    name: str
    value: float
    unit: str
    description: str            #: names the component, e.g. "bearing stiffness z-z (bearing2)"
    bounds: tuple | None
    variability: str
    log: bool
    valid: Range
    kind: ParameterKind | None = None   #: None for effect parameters

    def check(self, value, error: type = RigError) -> float:
        """``float(value)`` if it is a valid value of this parameter (``valid``), else ``error`` naming it."""
        return self.valid.check(self.name, value, self.unit, error)


def _k(group, attr, unit, description, valid, **kw):
    return ParameterKind(group, attr, unit, description, valid, **kw)


_POS_MODULUS = Range(0.0, MAX_MODULUS, lo_open=True)
_ETA = Range(0.0, 1e-2)
_K_DIRECT = Range(0.0, MAX_BEARING, lo_open=True)
_D_DIRECT = Range(0.0, MAX_BEARING)
_CROSS = Range(-MAX_BEARING, MAX_BEARING)
_DENSITY = Range(MIN_DENSITY, MAX_DENSITY)
_DISK_SIZE = Range(0.0, MAX_DIAMETER, lo_open=True)

#: every kind of parameter, in the vocabulary's order within each group
KINDS = {(k.group, k.attr): k for k in (
    _k("material", "E_l", "Pa", "ply Young's modulus along the fibres", _POS_MODULUS),
    _k("material", "E_t", "Pa", "ply Young's modulus across the fibres", _POS_MODULUS),
    _k("material", "G_lt", "Pa", "ply in-plane shear modulus", _POS_MODULUS, log=True),
    _k("material", "nu_lt", "1", "ply major Poisson ratio", Range(0.0, 1.0, hi_open=True)),
    _k("material", "E", "Pa", "woven ply Young's modulus (E_l = E_t)", _POS_MODULUS),
    _k("damping", "eta1", "s", "Kelvin-Voigt retardation time, fibre direction", _ETA, log=True),
    _k("damping", "eta2", "s", "Kelvin-Voigt retardation time, transverse", _ETA, log=True),
    _k("damping", "eta3", "s", "Kelvin-Voigt retardation time, shear", _ETA, log=True),
    _k("shaft", "length", "m", "shaft length", Range(MIN_LENGTH, MAX_LENGTH)),
    _k("shaft", "outer_diameter", "m", "shaft outer diameter", Range(MIN_DIAMETER, MAX_DIAMETER)),
    _k("shaft", "inner_diameter", "m", "shaft inner diameter (below the outer diameter)",
       Range(0.0, MAX_DIAMETER, hi_open=True)),
    _k("shaft", "density", "kg/m3", "homogeneous density of the laminate", _DENSITY),
    _k("bearing", "kxx", "N/m", "bearing stiffness x-x", _K_DIRECT, log=True, drift=True),
    _k("bearing", "kzz", "N/m", "bearing stiffness z-z", _K_DIRECT, log=True, drift=True),
    _k("bearing", "dxx", "N.s/m", "bearing damping x-x", _D_DIRECT, log=True, drift=True),
    _k("bearing", "dzz", "N.s/m", "bearing damping z-z", _D_DIRECT, log=True, drift=True),
    _k("bearing", "kxz", "N/m", "bearing cross stiffness x-z", _CROSS, bounds=(-1e7, 1e7)),
    _k("bearing", "kzx", "N/m", "bearing cross stiffness z-x", _CROSS, bounds=(-1e7, 1e7)),
    _k("bearing", "dxz", "N.s/m", "bearing cross damping x-z", _CROSS, bounds=(-1e6, 1e6)),
    _k("bearing", "dzx", "N.s/m", "bearing cross damping z-x", _CROSS, bounds=(-1e6, 1e6)),
    _k("disk", "unbalance", "kg.m", "disk unbalance m_u d", Range(0.0, 1.0), variability="tunable", log=True),
    _k("disk", "unbalance_phase_deg", "deg", "disk unbalance phase from +z_s toward +x_s", Range(-360.0, 360.0),
       variability="tunable"),
    _k("disk", "thickness", "m", "disk thickness", _DISK_SIZE),
    _k("disk", "outer_diameter", "m", "disk outer diameter", _DISK_SIZE),
    _k("disk", "inner_diameter", "m", "disk inner diameter (below the outer diameter)",
       Range(0.0, MAX_DIAMETER, hi_open=True)),
    _k("disk", "density", "kg/m3", "disk density", _DENSITY),
    _k("gravity", "g", "m/s2", "acceleration of gravity", Range(0.0, 100.0)),
    _k("base", "origin_y", "m", "axial coordinate of the base-frame origin O_s", Range(-1e3, 1e3)),
    _k("operation", "speed_rpm", "rpm", "default operating speed", Range(0.0, 1e6)),
)}

#: Table 3 of the study: bounds (min, max) of the 22 identified parameters of its rig, in its order
TABLE3_BOUNDS = {
    "ud.E_l": (70e9, 150e9), "ud.E_t": (70e9, 150e9), "woven.E": (20e9, 80e9),
    "ud.G_lt": (1e8, 10e9), "woven.G_lt": (1e8, 10e9), "ud.nu_lt": (0.05, 0.5), "woven.nu_lt": (0.05, 0.5),
    "damping.eta1": (1e-8, 1e-5), "damping.eta2": (1e-8, 1e-5), "damping.eta3": (1e-8, 1e-5),
    "bearing1.kxx": (1e3, 1e7), "bearing1.kzz": (1e3, 1e7), "bearing1.dxx": (1e2, 1e6), "bearing1.dzz": (1e2, 1e6),
    "bearing2.kxx": (1e3, 1e7), "bearing2.kzz": (1e3, 1e7), "bearing2.dxx": (1e2, 1e6), "bearing2.dzz": (1e2, 1e6),
    "disk1.unbalance": (1e-6, 1e-2), "disk1.unbalance_phase_deg": (0.0, 360.0),
    "disk2.unbalance": (1e-6, 1e-2), "disk2.unbalance_phase_deg": (0.0, 360.0),
}
TABLE3 = tuple(TABLE3_BOUNDS)   #: the 22 names, in the study's order


def kind(group: str, attr: str) -> ParameterKind:
    """The kind of ``<group>.<attr>`` (``KeyError`` if there is none)."""
    return KINDS[(group, attr)]


def attrs(group: str) -> tuple:
    """The attributes of a group, in the vocabulary's order."""
    return tuple(a for g, a in KINDS if g == group)


def check(group: str, attr: str, value, where: str) -> float:
    """Validate ``value`` of a ``<group>.<attr>`` parameter against its ``valid`` range; ``where`` names it in
    the message (the loader uses the file's path, e.g. ``bearings.bearing1.kxx``)."""
    k = KINDS[(group, attr)]
    return k.valid.check(where, value, k.unit)


def locate(rig, head: str, attr: str):
    """(kind, component) of ``<head>.<attr>`` on ``rig``: the component is the material, bearing, disk or effect
    object (None for the groups of :data:`RESERVED`); the kind is None for an effect field. RigError if ``rig``
    has no such parameter."""
    if head in RESERVED:
        if (head, attr) in KINDS:
            return KINDS[(head, attr)], None
    elif head in rig.materials:
        if ("material", attr) in KINDS:
            return KINDS[("material", attr)], rig.materials[head]
    else:
        for group, comps in (("bearing", rig.bearings), ("disk", rig.disks)):
            for c in comps:
                if c.key == head and (group, attr) in KINDS:
                    return KINDS[(group, attr)], c
        from .effects import effect_fields
        for e in rig.effects:
            if e.key == head and attr in effect_fields(e):
                return None, e
    name = f"{head}.{attr}" if head else attr
    raise RigError(f"parameter name: expected one of {list(parameter_names(rig))}, got {show(name)}")


def parameter_names(rig) -> tuple:
    """Every scalar parameter of ``rig`` addressable by name, in the vocabulary's order."""
    from .effects import effect_fields
    names = []
    for mk, m in rig.materials.items():
        names += [f"{mk}.{a}" for a in attrs("material") if a != "E" or m.E_l == m.E_t]
    names += [f"damping.{a}" for a in attrs("damping")]
    names += [f"shaft.{a}" for a in attrs("shaft")]
    for b in rig.bearings:
        names += [f"{b.key}.{a}" for a in attrs("bearing")]
    for d in rig.disks:
        names += [f"{d.key}.{a}" for a in attrs("disk")]
    for e in rig.effects:
        names += [f"{e.key}.{a}" for a in effect_fields(e)]
    names += ["gravity.g", "base.origin_y", "operation.speed_rpm"]
    return tuple(names)


def parameter(rig, name: str) -> Parameter:
    """The registry's entry for parameter ``name`` of ``rig`` (its current value included)."""
    if not isinstance(name, str):
        raise RigError(f"parameter name: expected a string such as 'bearing1.kzz', got {show(name)}")
    head, _, attr = name.rpartition(".")
    k, comp = locate(rig, head, attr)
    value = float(rig.get(name))
    if k is None:
        return Parameter(name, value, "", f"{comp.type} effect '{comp.key}': {attr} (SI; see rotor_model.effects)",
                         None, "fixed", False, Range())
    bounds = TABLE3_BOUNDS.get(name, k.bounds)
    return Parameter(name, value, k.unit, f"{k.description} ({head})", bounds, k.variability, k.log, k.valid, k)


def parameters(rig) -> tuple:
    """Every :class:`Parameter` of ``rig``, in the vocabulary's order."""
    return tuple(parameter(rig, n) for n in parameter_names(rig))


def drift_parameters(rig) -> tuple:
    """The drift subset of ``rig``: each nonzero drift parameter (the bearings' kxx, kzz, dxx, dzz) with bounds
    [value / DRIFT_FACTOR, value * DRIFT_FACTOR], log scaled."""
    out = []
    for p in parameters(rig):
        if p.kind is not None and p.kind.drift and p.value > 0:
            out.append(Parameter(p.name, p.value, p.unit, p.description,
                                 (p.value / DRIFT_FACTOR, p.value * DRIFT_FACTOR), p.variability, True, p.valid,
                                 p.kind))
    return tuple(out)
