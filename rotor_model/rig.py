"""Rig description: dataclasses, TOML loading/saving, validation, and the parameter vocabulary.

A :class:`Rig` is the single source of every physical value and modelling switch (rig.md). The same dotted names
(``bearing1.kzz``, ``ud.E_l``, ``damping.eta2``, ``disk1.unbalance``...) address parameters in the rig file, the
FMU, model updating and the scenarios (style.md habit 8). Everything is SI inside; degrees and rpm appear only in
fields whose name says so (``unbalance_phase_deg``, ``speed_rpm``).

Loading rejects bad input with :class:`~rotor_model.errors.RigError` naming the field, the expected range and the
value received.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

from .errors import RigError, check_positive, check_range
from .laminate import LaminateSection, Ply, homogenize, plies_from_sequence
from .materials import PlyMaterial
from .sections import BeamSection, tube_section

FORMAT = "rotor-rig/1"
DIRECTIONS = ("x", "z")


@dataclass(frozen=True)
class Shaft:
    length: float            #: [m]
    outer_diameter: float    #: [m]
    inner_diameter: float    #: [m]
    density: float           #: homogeneous density of the laminate [kg/m^3]

    def __post_init__(self):
        check_positive("shaft.length", self.length, "m")
        check_positive("shaft.outer_diameter", self.outer_diameter, "m")
        check_range("shaft.inner_diameter", self.inner_diameter, 0.0, self.outer_diameter, "m", hi_open=True)
        check_positive("shaft.density", self.density, "kg/m^3")


@dataclass(frozen=True)
class Laminate:
    plies: tuple          #: Ply objects, inner -> outer (after applying ply_order)
    ply_order: str = "inner_first"
    sequence: tuple | None = None          #: printed sequence if the plies were expanded from it
    woven_thickness_factor: float | None = None


@dataclass(frozen=True)
class Damping:
    eta1: float = 0.0     #: fibre-direction retardation time [s]
    eta2: float = 0.0     #: transverse [s]
    eta3: float = 0.0     #: in-plane shear [s]
    model: str = "directional"

    def __post_init__(self):
        for k in ("eta1", "eta2", "eta3"):
            check_range(f"damping.{k}", getattr(self, k), 0.0, 1e-2, "s")
        if self.model not in ("directional", "family"):
            raise RigError(f"damping.model: expected 'directional' or 'family', got {self.model!r}")


@dataclass(frozen=True)
class ModelSwitches:
    shear_model: str = "shbt_inplane"      #: 'shbt_inplane' | 'G_lt' | 'none'
    poisson_form: str = "seed"             #: 'seed' (study Eq. 4) | 'textbook'
    full_timoshenko_mass: bool = True      #: False: Phi = 0 in M and G (Lalanne & Ferraris variant)
    kappa_material: str = "ud"             #: material whose nu_lt gives Cowper's kappa
    internal_damping: bool = True          #: include D_i, K_i

    def __post_init__(self):
        if self.shear_model not in ("shbt_inplane", "G_lt", "none"):
            raise RigError(f"model.shear_model: expected 'shbt_inplane', 'G_lt' or 'none', got {self.shear_model!r}")
        if self.poisson_form not in ("seed", "textbook"):
            raise RigError(f"model.poisson_form: expected 'seed' or 'textbook', got {self.poisson_form!r}")
        for k in ("full_timoshenko_mass", "internal_damping"):
            if not isinstance(getattr(self, k), bool):
                raise RigError(f"model.{k}: expected true or false, got {getattr(self, k)!r}")


@dataclass(frozen=True)
class Disk:
    key: str
    station: str
    node: int                    #: 1-based node number
    thickness: float             #: [m]
    outer_diameter: float        #: [m]
    inner_diameter: float        #: [m]
    density: float               #: [kg/m^3]
    unbalance: float = 0.0       #: m_u * d [kg m]
    unbalance_phase_deg: float = 0.0   #: from +z_s toward +x_s, in the sense of rotation [deg]

    def __post_init__(self):
        p = f"disks.{self.key}"
        check_positive(f"{p}.thickness", self.thickness, "m")
        check_positive(f"{p}.outer_diameter", self.outer_diameter, "m")
        check_range(f"{p}.inner_diameter", self.inner_diameter, 0.0, self.outer_diameter, "m", hi_open=True)
        check_positive(f"{p}.density", self.density, "kg/m^3")
        check_range(f"{p}.unbalance", self.unbalance, 0.0, 1.0, "kg m")
        check_range(f"{p}.unbalance_phase_deg", self.unbalance_phase_deg, -360.0, 360.0, "deg")

    @property
    def inertia(self):
        """(mass [kg], I_p, I_d [kg m^2]) of the rigid annular disk."""
        from .elements import disk_inertia
        return disk_inertia(self.thickness, self.outer_diameter, self.inner_diameter, self.density)


@dataclass(frozen=True)
class Bearing:
    key: str
    station: str
    node: int
    kxx: float
    kzz: float
    dxx: float = 0.0
    dzz: float = 0.0
    kxz: float = 0.0
    kzx: float = 0.0
    dxz: float = 0.0
    dzx: float = 0.0

    def __post_init__(self):
        p = f"bearings.{self.key}"
        check_positive(f"{p}.kxx", self.kxx, "N/m")
        check_positive(f"{p}.kzz", self.kzz, "N/m")
        for k in ("dxx", "dzz"):
            check_range(f"{p}.{k}", getattr(self, k), 0.0, math.inf, "N s/m", hi_open=True)
        for k in ("kxz", "kzx", "dxz", "dzx"):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise RigError(f"{p}.{k}: expected a finite number, got {v!r}")


@dataclass(frozen=True)
class Sensor:
    name: str        #: channel name, e.g. 'D1x'
    station: str
    direction: str   #: 'x' or 'z'


@dataclass(frozen=True)
class Rig:
    """A complete rig description (see ``data/default_rig.toml`` for the documented default)."""

    name: str
    shaft: Shaft
    materials: dict
    laminate: Laminate
    damping: Damping
    model: ModelSwitches
    node_positions: tuple          #: axial coordinates of the nodes from the drive end [m]
    disks: tuple
    bearings: tuple
    sensors: tuple
    gravity_enabled: bool = True
    g: float = 9.81                #: [m/s^2]
    base_origin_y: float = 0.0     #: axial coordinate of the base-frame origin O_s [m]
    speed_rpm: float = 992.0       #: default operating speed [rpm]
    assumptions: tuple = ()        #: human-readable notes, printed by tools
    source: str | None = None

    # ----- derived properties -------------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.node_positions)

    def laminate_section(self) -> LaminateSection:
        """SHBT homogenisation of the shaft laminate (ply table included)."""
        d = self.damping
        return homogenize(self.laminate.plies, self.materials, self.shaft.inner_diameter / 2,
                          self.shaft.outer_diameter / 2, eta=(d.eta1, d.eta2, d.eta3), eta_model=d.model,
                          shear_model=self.model.shear_model, poisson_form=self.model.poisson_form,
                          kappa_material=self.model.kappa_material)

    def beam_section(self) -> BeamSection:
        lam = self.laminate_section()
        beta = lam.beta_eff if self.model.internal_damping else 0.0
        return tube_section(self.shaft.inner_diameter / 2, self.shaft.outer_diameter / 2, self.shaft.density,
                            lam.EI, lam.GS_shear, beta)

    def stations(self) -> dict:
        """Station name -> 1-based node: disks, bearings, and 'N<k>' for every node."""
        st = {f"N{k}": k for k in range(1, self.n_nodes + 1)}
        for c in self.disks + self.bearings:
            st[c.station] = c.node
        return st

    def station_node(self, station) -> int:
        """1-based node of a station name (``'D2'``, ``'B1'``, ``'N12'``) or node number."""
        st = self.stations()
        if isinstance(station, int) and not isinstance(station, bool):
            if 1 <= station <= self.n_nodes:
                return station
            raise RigError(f"station: expected a node number in [1, {self.n_nodes}], got {station}")
        if isinstance(station, str) and station in st:
            return st[station]
        raise RigError(f"station: expected one of {sorted(k for k in st if not k.startswith('N'))} or N1..N"
                       f"{self.n_nodes}, got {station!r}")

    # ----- parameter vocabulary ---------------------------------------------------------------------------
    def parameter_names(self) -> tuple:
        """Every scalar parameter addressable by name (FMU, updating, scenarios)."""
        names = []
        for mk, m in self.materials.items():
            names += [f"{mk}.{f}" for f in ("E_l", "E_t", "G_lt", "nu_lt")]
            if m.E_l == m.E_t:
                names.append(f"{mk}.E")
        names += [f"damping.{k}" for k in ("eta1", "eta2", "eta3")]
        names += [f"shaft.{k}" for k in ("length", "outer_diameter", "inner_diameter", "density")]
        for b in self.bearings:
            names += [f"{b.key}.{k}" for k in ("kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx")]
        for d in self.disks:
            names += [f"{d.key}.{k}" for k in ("unbalance", "unbalance_phase_deg", "thickness", "outer_diameter",
                                                 "inner_diameter", "density")]
        names += ["gravity.g", "base.origin_y", "operation.speed_rpm"]
        return tuple(names)

    def get(self, name: str) -> float:
        """Value of the parameter ``name`` (SI, or the unit its name says)."""
        head, _, attr = name.rpartition(".")
        if head in self.materials:
            m = self.materials[head]
            if attr == "E":
                return m.E_l
            if attr in ("E_l", "E_t", "G_lt", "nu_lt"):
                return getattr(m, attr)
        elif head == "damping" and attr in ("eta1", "eta2", "eta3"):
            return getattr(self.damping, attr)
        elif head == "shaft" and attr in ("length", "outer_diameter", "inner_diameter", "density"):
            return getattr(self.shaft, attr)
        elif head == "gravity" and attr == "g":
            return self.g
        elif head == "base" and attr == "origin_y":
            return self.base_origin_y
        elif head == "operation" and attr == "speed_rpm":
            return self.speed_rpm
        else:
            for c in self.bearings + self.disks:
                if c.key == head and attr in {f.name for f in fields(c)} - {"key", "station", "node"}:
                    return getattr(c, attr)
        raise RigError(f"parameter name: expected one of {list(self.parameter_names())}, got {name!r}")

    def with_params(self, values: dict) -> "Rig":
        """A new rig with the named parameters replaced (validated as on loading)."""
        rig = self
        for name, v in values.items():
            rig.get(name)  # raises on unknown names
            head, _, attr = name.rpartition(".")
            if head in rig.materials:
                m = rig.materials[head]
                new = replace(m, E_l=v, E_t=v) if attr == "E" else replace(m, **{attr: v})
                rig = replace(rig, materials={**rig.materials, head: new})
            elif head == "damping":
                rig = replace(rig, damping=replace(rig.damping, **{attr: v}))
            elif head == "shaft":
                shaft = replace(rig.shaft, **{attr: v})
                lam = rig.laminate
                if attr in ("outer_diameter", "inner_diameter"):
                    lam = _rescale_plies(lam, rig.shaft, shaft)
                rig = replace(rig, shaft=shaft, laminate=lam)
            elif head == "gravity":
                rig = replace(rig, g=check_range("gravity.g", v, 0.0, 100.0, "m/s^2"))
            elif head == "base":
                rig = replace(rig, base_origin_y=check_range("base.origin_y", v, -1e3, 1e3, "m"))
            elif head == "operation":
                rig = replace(rig, speed_rpm=check_range("operation.speed_rpm", v, 0.0, 1e6, "rpm"))
            else:
                rig = replace(rig, bearings=tuple(replace(b, **{attr: v}) if b.key == head else b
                                                  for b in rig.bearings),
                              disks=tuple(replace(d, **{attr: v}) if d.key == head else d for d in rig.disks))
        _validate_rig(rig)
        return rig


def _rescale_plies(lam: Laminate, old: Shaft, new: Shaft) -> Laminate:
    f = (new.outer_diameter - new.inner_diameter) / (old.outer_diameter - old.inner_diameter)
    return replace(lam, plies=tuple(replace(p, thickness=p.thickness * f) for p in lam.plies))


# ================================================================================================ loading ==
_TOP_KEYS = {"format", "name", "assumptions", "operation", "shaft", "materials", "laminate", "damping", "model",
             "mesh", "base", "gravity", "bearings", "disks", "sensors"}


def _table(d, key, where, required=True):
    if key not in d:
        if required:
            raise RigError(f"{where}{key}: required table is missing")
        return {}
    v = d[key]
    if not isinstance(v, dict):
        raise RigError(f"{where}{key}: expected a table, got {type(v).__name__} {v!r}")
    return v


def _check_keys(d: dict, allowed: set, where: str):
    for k in d:
        if k not in allowed:
            raise RigError(f"{where}{k}: unknown key; expected one of {sorted(allowed)}")


def _num(d, key, where, default=None):
    if key not in d:
        if default is None:
            raise RigError(f"{where}{key}: required number is missing")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise RigError(f"{where}{key}: expected a number, got {v!r}")
    if not math.isfinite(v):
        raise RigError(f"{where}{key}: expected a finite number, got {v!r}")
    return float(v)


def _str(d, key, where, default=None):
    v = d.get(key, default)
    if not isinstance(v, str):
        raise RigError(f"{where}{key}: expected a string, got {v!r}")
    return v


def _bool(d, key, where, default):
    v = d.get(key, default)
    if not isinstance(v, bool):
        raise RigError(f"{where}{key}: expected true or false, got {v!r}")
    return v


def rig_from_dict(data: dict, source: str | None = None) -> Rig:
    """Build and validate a :class:`Rig` from the parsed TOML document ``data``."""
    if not isinstance(data, dict):
        raise RigError(f"rig: expected a TOML document (table), got {type(data).__name__}")
    _check_keys(data, _TOP_KEYS, "")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise RigError(f"format: expected {FORMAT!r}, got {fmt!r}")

    s = _table(data, "shaft", "")
    _check_keys(s, {"length", "outer_diameter", "inner_diameter", "density"}, "shaft.")
    shaft = Shaft(_num(s, "length", "shaft."), _num(s, "outer_diameter", "shaft."),
                  _num(s, "inner_diameter", "shaft."), _num(s, "density", "shaft."))
    r_in, r_out = shaft.inner_diameter / 2, shaft.outer_diameter / 2

    mats = {}
    for mk, md in _table(data, "materials", "").items():
        w = f"materials.{mk}."
        if not isinstance(md, dict):
            raise RigError(f"materials.{mk}: expected a table, got {md!r}")
        _check_keys(md, {"E", "E_l", "E_t", "G_lt", "nu_lt"}, w)
        if "E" in md:
            if "E_l" in md or "E_t" in md:
                raise RigError(f"{w}E: give either E (woven, E_l = E_t) or E_l and E_t, not both")
            E_l = E_t = _num(md, "E", w)
        else:
            E_l, E_t = _num(md, "E_l", w), _num(md, "E_t", w)
        if mk in ("damping", "shaft", "gravity", "base", "operation"):
            raise RigError(f"materials.{mk}: the name {mk!r} is reserved; choose another material key")
        mats[mk] = PlyMaterial(mk, E_l, E_t, _num(md, "G_lt", w), _num(md, "nu_lt", w))
    if not mats:
        raise RigError("materials: expected at least one material table, got none")

    lt = _table(data, "laminate", "")
    _check_keys(lt, {"sequence", "plies", "ply_order", "woven_thickness_factor", "ud_material", "woven_material"},
                "laminate.")
    order = _str(lt, "ply_order", "laminate.", "inner_first")
    if order not in ("inner_first", "outer_first"):
        raise RigError(f"laminate.ply_order: expected 'inner_first' or 'outer_first', got {order!r}")
    if ("sequence" in lt) == ("plies" in lt):
        raise RigError("laminate: expected exactly one of 'sequence' (printed stacking sequence) or 'plies' "
                       "(explicit list)")
    if "sequence" in lt:
        seq = lt["sequence"]
        if not isinstance(seq, list):
            raise RigError(f"laminate.sequence: expected a list of angles or '0/90', got {seq!r}")
        wtf = _num(lt, "woven_thickness_factor", "laminate.", 2.0)
        plies = plies_from_sequence(seq, r_in, r_out, woven_thickness_factor=wtf, ply_order=order,
                                    ud_material=_str(lt, "ud_material", "laminate.", "ud"),
                                    woven_material=_str(lt, "woven_material", "laminate.", "woven"))
        lam = Laminate(plies, order, tuple(seq), wtf)
    else:
        if "woven_thickness_factor" in lt:
            raise RigError("laminate.woven_thickness_factor: only valid with 'sequence'; explicit plies carry "
                           "their own thickness")
        pl = lt["plies"]
        if not isinstance(pl, list) or not pl:
            raise RigError(f"laminate.plies: expected a non-empty list of tables, got {pl!r}")
        plies = []
        for i, p in enumerate(pl, start=1):
            w = f"laminate.plies[{i}]."
            if not isinstance(p, dict):
                raise RigError(f"laminate.plies[{i}]: expected a table, got {p!r}")
            _check_keys(p, {"angle_deg", "thickness", "material"}, w)
            plies.append(Ply(_num(p, "angle_deg", w), check_positive(w + "thickness", _num(p, "thickness", w), "m"),
                             _str(p, "material", w)))
        if order == "outer_first":
            plies.reverse()
        lam = Laminate(tuple(plies), order)

    dm = _table(data, "damping", "", required=False)
    _check_keys(dm, {"eta1", "eta2", "eta3", "model"}, "damping.")
    damping = Damping(_num(dm, "eta1", "damping.", 0.0), _num(dm, "eta2", "damping.", 0.0),
                      _num(dm, "eta3", "damping.", 0.0), _str(dm, "model", "damping.", "directional"))

    mo = _table(data, "model", "", required=False)
    _check_keys(mo, {"shear_model", "poisson_form", "full_timoshenko_mass", "kappa_material", "internal_damping"},
                "model.")
    switches = ModelSwitches(_str(mo, "shear_model", "model.", "shbt_inplane"),
                             _str(mo, "poisson_form", "model.", "seed"),
                             _bool(mo, "full_timoshenko_mass", "model.", True),
                             _str(mo, "kappa_material", "model.", "ud" if "ud" in mats else next(iter(mats))),
                             _bool(mo, "internal_damping", "model.", True))

    me = _table(data, "mesh", "")
    _check_keys(me, {"elements", "node_positions"}, "mesh.")
    if ("elements" in me) == ("node_positions" in me):
        raise RigError("mesh: expected exactly one of 'elements' (uniform mesh) or 'node_positions'")
    if "elements" in me:
        ne = me["elements"]
        if isinstance(ne, bool) or not isinstance(ne, int) or not (1 <= ne <= 2000):
            raise RigError(f"mesh.elements: expected an integer in [1, 2000], got {ne!r}")
        nodes = tuple(shaft.length * k / ne for k in range(ne + 1))
    else:
        npos = me["node_positions"]
        if not isinstance(npos, list) or len(npos) < 2:
            raise RigError(f"mesh.node_positions: expected a list of at least 2 numbers [m], got {npos!r}")
        vals = []
        for i, v in enumerate(npos, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise RigError(f"mesh.node_positions[{i}]: expected a finite number [m], got {v!r}")
            vals.append(float(v))
        for i in range(1, len(vals)):
            if not vals[i] > vals[i - 1]:
                raise RigError(f"mesh.node_positions[{i + 1}]: expected > {vals[i - 1]:g} m (strictly "
                               f"increasing), got {vals[i]:g} m")
        if abs(vals[0]) > 1e-9 or abs(vals[-1] - shaft.length) > 1e-9:
            raise RigError(f"mesh.node_positions: expected to run from 0 to shaft.length = {shaft.length:g} m, got "
                           f"{vals[0]:g} .. {vals[-1]:g} m")
        nodes = tuple(vals)

    def locate(d, where):
        if ("node" in d) == ("y" in d):
            raise RigError(f"{where}: expected exactly one of 'node' (1-based) or 'y' [m]")
        if "node" in d:
            n = d["node"]
            if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= len(nodes)):
                raise RigError(f"{where}.node: expected an integer in [1, {len(nodes)}], got {n!r}")
            return n
        y = _num(d, "y", where + ".")
        if not (-1e-12 <= y <= shaft.length + 1e-12):
            raise RigError(f"{where}.y: expected a position on the shaft [0, {shaft.length:g}] m, got {y:g} m")
        k = min(range(len(nodes)), key=lambda i: abs(nodes[i] - y))
        if abs(nodes[k] - y) > 1e-6:
            raise RigError(f"{where}.y = {y:g} m: the mesh has no node there (nearest node {k + 1} at "
                           f"y = {nodes[k]:g} m); add one with mesh.node_positions or give 'node'")
        return k + 1

    bearings = []
    for bk, bd in _table(data, "bearings", "").items():
        w = f"bearings.{bk}"
        if not isinstance(bd, dict):
            raise RigError(f"{w}: expected a table, got {bd!r}")
        _check_keys(bd, {"station", "node", "y", "kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx"}, w + ".")
        n = locate(bd, w)
        vals = {k: _num(bd, k, w + ".", 0.0 if k not in ("kxx", "kzz") else None)
                for k in ("kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx")}
        bearings.append(Bearing(bk, _str(bd, "station", w + "."), n, **vals))
    disks = []
    for dk, dd in _table(data, "disks", "", required=False).items():
        w = f"disks.{dk}"
        if not isinstance(dd, dict):
            raise RigError(f"{w}: expected a table, got {dd!r}")
        _check_keys(dd, {"station", "node", "y", "thickness", "outer_diameter", "inner_diameter", "density",
                         "unbalance", "unbalance_phase_deg"}, w + ".")
        n = locate(dd, w)
        disks.append(Disk(dk, _str(dd, "station", w + "."), n, _num(dd, "thickness", w + "."),
                          _num(dd, "outer_diameter", w + "."), _num(dd, "inner_diameter", w + "."),
                          _num(dd, "density", w + "."), _num(dd, "unbalance", w + ".", 0.0),
                          _num(dd, "unbalance_phase_deg", w + ".", 0.0)))

    sensors = []
    sd = _table(data, "sensors", "", required=False)
    for sk, sv in sd.items():
        w = f"sensors.{sk}"
        if not isinstance(sv, dict):
            raise RigError(f"{w}: expected a table {{station = ..., direction = ...}}, got {sv!r}")
        _check_keys(sv, {"station", "direction"}, w + ".")
        sensors.append(Sensor(sk, _str(sv, "station", w + "."), _str(sv, "direction", w + ".")))
    if not sd:
        sensors = [Sensor(f"{d.station}{a}", d.station, a) for d in disks for a in DIRECTIONS]

    gr = _table(data, "gravity", "", required=False)
    _check_keys(gr, {"enabled", "g"}, "gravity.")
    ba = _table(data, "base", "", required=False)
    _check_keys(ba, {"origin_y"}, "base.")
    op = _table(data, "operation", "", required=False)
    _check_keys(op, {"speed_rpm"}, "operation.")
    assumptions = data.get("assumptions", [])
    if not isinstance(assumptions, list) or not all(isinstance(a, str) for a in assumptions):
        raise RigError(f"assumptions: expected a list of strings, got {assumptions!r}")
    name = data.get("name", "unnamed rig")
    if not isinstance(name, str):
        raise RigError(f"name: expected a string, got {name!r}")
    rig = Rig(name=name, shaft=shaft, materials=mats, laminate=lam, damping=damping, model=switches,
              node_positions=nodes, disks=tuple(disks), bearings=tuple(bearings), sensors=tuple(sensors),
              gravity_enabled=_bool(gr, "enabled", "gravity.", True),
              g=check_range("gravity.g", _num(gr, "g", "gravity.", 9.81), 0.0, 100.0, "m/s^2"),
              base_origin_y=_num(ba, "origin_y", "base.", 0.0),
              speed_rpm=check_range("operation.speed_rpm", _num(op, "speed_rpm", "operation.", 0.0), 0.0, 1e6,
                                    "rpm"),
              assumptions=tuple(assumptions), source=source)
    _validate_rig(rig)
    return rig


def _validate_rig(rig: Rig):
    """Cross-field checks (also run after :meth:`Rig.with_params`)."""
    if not rig.bearings:
        raise RigError("bearings: expected at least one bearing (the rotor is free-free otherwise), got none")
    seen = {}
    for c in rig.bearings + rig.disks:
        kind = "bearing" if isinstance(c, Bearing) else "disk"
        if not (1 <= c.node <= rig.n_nodes):
            raise RigError(f"{kind}s.{c.key}.node: expected an integer in [1, {rig.n_nodes}], got {c.node}")
        if c.station in seen:
            raise RigError(f"{kind}s.{c.key}.station: {c.station!r} is already used by {seen[c.station]}")
        if c.station.startswith("N") and c.station[1:].isdigit():
            raise RigError(f"{kind}s.{c.key}.station: names N<k> are reserved for nodes, got {c.station!r}")
        seen[c.station] = f"{kind}s.{c.key}"
    for group, name in ((rig.disks, "disks"), (rig.bearings, "bearings")):
        nodes = {}
        for c in group:
            if c.node in nodes:
                raise RigError(f"{name}.{c.key}.node: node {c.node} already carries {name}.{nodes[c.node]}; two "
                               f"{name} need two nodes (refine the mesh)")
            nodes[c.node] = c.key
    st = rig.stations()
    for s in rig.sensors:
        if s.station not in st:
            raise RigError(f"sensors.{s.name}.station: expected one of {sorted(k for k in st if k[0] != 'N')} or a "
                           f"node N1..N{rig.n_nodes}, got {s.station!r}")
        if s.direction not in DIRECTIONS:
            raise RigError(f"sensors.{s.name}.direction: expected 'x' or 'z', got {s.direction!r}")
    if rig.model.kappa_material not in rig.materials:
        raise RigError(f"model.kappa_material: expected one of {sorted(rig.materials)}, got "
                       f"{rig.model.kappa_material!r}")
    for i, p in enumerate(rig.laminate.plies, start=1):
        if p.material not in rig.materials:
            raise RigError(f"laminate ply {i}: material expected one of {sorted(rig.materials)}, got {p.material!r}")
    rig.laminate_section()  # wall fill and switch checks


def load_rig(path=None) -> Rig:
    """Load a rig TOML file; ``None`` loads the packaged default rig (``rotor_model/data/default_rig.toml``)."""
    if path is None:
        text = resources.files("rotor_model").joinpath("data/default_rig.toml").read_text(encoding="utf-8")
        src = "default_rig.toml (packaged)"
    else:
        p = Path(path)
        if not p.is_file():
            raise RigError(f"rig file: expected an existing file, got {str(p)!r}")
        text = p.read_text(encoding="utf-8")
        src = str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RigError(f"rig file {src}: not valid TOML: {exc}") from None
    return rig_from_dict(data, source=src)


def default_rig() -> Rig:
    """The packaged default rig of rig.md."""
    return load_rig(None)


def rig_to_dict(rig: Rig) -> dict:
    """TOML-ready document of ``rig`` (explicit plies; round-trips through :func:`rig_from_dict`)."""
    lam = {"ply_order": "inner_first",
           "plies": [{"angle_deg": p.angle_deg, "thickness": p.thickness, "material": p.material}
                     for p in rig.laminate.plies]}
    doc = {
        "format": FORMAT, "name": rig.name, "assumptions": list(rig.assumptions),
        "operation": {"speed_rpm": rig.speed_rpm},
        "shaft": {k: getattr(rig.shaft, k) for k in ("length", "outer_diameter", "inner_diameter", "density")},
        "materials": {k: {"E_l": m.E_l, "E_t": m.E_t, "G_lt": m.G_lt, "nu_lt": m.nu_lt}
                      for k, m in rig.materials.items()},
        "laminate": lam,
        "damping": {"eta1": rig.damping.eta1, "eta2": rig.damping.eta2, "eta3": rig.damping.eta3,
                    "model": rig.damping.model},
        "model": {"shear_model": rig.model.shear_model, "poisson_form": rig.model.poisson_form,
                  "full_timoshenko_mass": rig.model.full_timoshenko_mass,
                  "kappa_material": rig.model.kappa_material, "internal_damping": rig.model.internal_damping},
        "mesh": {"node_positions": list(rig.node_positions)},
        "base": {"origin_y": rig.base_origin_y},
        "gravity": {"enabled": rig.gravity_enabled, "g": rig.g},
        "bearings": {b.key: {"station": b.station, "node": b.node,
                             **{k: getattr(b, k) for k in ("kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx")}}
                     for b in rig.bearings},
        "disks": {d.key: {"station": d.station, "node": d.node,
                          **{k: getattr(d, k) for k in ("thickness", "outer_diameter", "inner_diameter", "density",
                                                        "unbalance", "unbalance_phase_deg")}}
                  for d in rig.disks},
        "sensors": {s.name: {"station": s.station, "direction": s.direction} for s in rig.sensors},
    }
    return doc


def save_rig(rig: Rig, path) -> Path:
    """Write ``rig`` as TOML (explicit ply list, every switch spelled out)."""
    import tomli_w
    p = Path(path)
    p.write_text(tomli_w.dumps(rig_to_dict(rig)), encoding="utf-8")
    return p
