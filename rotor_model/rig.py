"""Rig description: dataclasses, TOML loading and saving, and the parameter vocabulary.

A :class:`Rig` is the single source of every physical value and modelling switch (docs/rig_file.md). The same dotted names
(``bearing1.kzz``, ``ud.E_l``, ``damping.eta2``, ``disk1.unbalance``...) address parameters in the rig file, the
FMU, model updating and the scenarios (:mod:`rotor_model.registry`). Everything is SI inside; degrees and rpm appear only in
fields whose name says so (``unbalance_phase_deg``, ``speed_rpm``).

Loading rejects bad input with :class:`~rotor_model.errors.RigError` naming the field, the expected range and the
value received. Besides the physical conditions (inner < outer diameter, positive thicknesses, stiffnesses, masses
and densities, components on mesh nodes, plies filling the wall, a positive-definite ply compliance...), numbers
are held to generous plausibility limits (:mod:`rotor_model.registry`, with the units and bounds of every parameter) so that every accepted rig assembles into
finite matrices; :meth:`Rig.with_params` applies the same checks and accepts real numbers only (no str, no bool).
The value readers and the cross-field checks live in :mod:`rotor_model.rig_checks`.
"""
from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from .errors import RigError, check_real, show
from .effects import effect_to_dict, parse_effects
from .laminate import LaminateSection, Ply, homogenize, plies_from_sequence
from .materials import PlyMaterial
from . import registry
from .rig_checks import (DIRECTIONS, MIN_WALL, REL_TOL_NODE, check_keys, check_material, read_bool, read_num,
                         read_str, read_table, validate_rig)
from .sections import BeamSection, tube_section

FORMAT = "rotor-rig/1"

@functools.lru_cache(maxsize=64)
def _homogenize_memo(plies, materials, r_in, r_out, eta, eta_model, shear_model, poisson_form, kappa_material):
    """:func:`~rotor_model.laminate.homogenize` on hashable arguments; its result is frozen (floats and a tuple of
    frozen rows), so the callers share it safely."""
    return homogenize(plies, dict(materials), r_in, r_out, eta=eta, eta_model=eta_model, shear_model=shear_model,
                      poisson_form=poisson_form, kappa_material=kappa_material)


def _set_float(obj, attr: str, value: float):
    """Store the validated float back into a frozen dataclass (so an int or numpy scalar becomes a float)."""
    object.__setattr__(obj, attr, value)


@dataclass(frozen=True)
class Shaft:
    length: float            #: [m]
    outer_diameter: float    #: [m]
    inner_diameter: float    #: [m]
    density: float           #: homogeneous density of the laminate [kg/m^3]

    def __post_init__(self):
        for k in ("length", "outer_diameter", "density"):
            _set_float(self, k, registry.check("shaft", k, getattr(self, k), f"shaft.{k}"))
        od = self.outer_diameter
        idia = check_real("shaft.inner_diameter", self.inner_diameter, 0.0, od, "m", hi_open=True)
        if idia > od * (1.0 - MIN_WALL):
            raise RigError(f"shaft.inner_diameter: expected a finite number in [0, {od * (1.0 - MIN_WALL):.9g}] m "
                           f"(a wall of at least {MIN_WALL:g} of the outer diameter {od:g} m), got {show(self.inner_diameter)}")
        _set_float(self, "inner_diameter", idia)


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
            _set_float(self, k, registry.check("damping", k, getattr(self, k), f"damping.{k}"))
        if not isinstance(self.model, str) or self.model not in ("directional", "family"):
            raise RigError(f"damping.model: expected 'directional' or 'family', got {show(self.model)}")


@dataclass(frozen=True)
class ModelSwitches:
    shear_model: str = "shbt_inplane"      #: 'shbt_inplane' | 'G_lt' | 'none'
    poisson_form: str = "seed"             #: 'seed' (study Eq. 4) | 'textbook'
    full_timoshenko_mass: bool = True      #: False: Phi = 0 in M and G (Lalanne & Ferraris variant)
    kappa_material: str = "ud"             #: material whose nu_lt gives Cowper's kappa
    internal_damping: bool = True          #: include D_i, K_i

    def __post_init__(self):
        if not isinstance(self.shear_model, str) or self.shear_model not in ("shbt_inplane", "G_lt", "none"):
            raise RigError(f"model.shear_model: expected 'shbt_inplane', 'G_lt' or 'none', got {show(self.shear_model)}")
        if not isinstance(self.poisson_form, str) or self.poisson_form not in ("seed", "textbook"):
            raise RigError(f"model.poisson_form: expected 'seed' or 'textbook', got {show(self.poisson_form)}")
        for k in ("full_timoshenko_mass", "internal_damping"):
            if not isinstance(getattr(self, k), bool):
                raise RigError(f"model.{k}: expected true or false, got {show(getattr(self, k))}")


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
        for k in ("thickness", "outer_diameter", "density", "unbalance", "unbalance_phase_deg"):
            _set_float(self, k, registry.check("disk", k, getattr(self, k), f"{p}.{k}"))
        _set_float(self, "inner_diameter", check_real(f"{p}.inner_diameter", self.inner_diameter, 0.0,
                                                      self.outer_diameter, "m", hi_open=True))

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
        for k in registry.attrs("bearing"):
            _set_float(self, k, registry.check("bearing", k, getattr(self, k), f"{p}.{k}"))


@dataclass(frozen=True)
class Coupling:
    """A shaft coupling (the drive's, or one between shafts): a place, no parameters. The diagnosis looks for a
    misalignment at the couplings and bearings a rig declares (docs/diagnosis.md); the forward model has no
    coupling element (a coupling's stiffness is not modelled)."""
    key: str
    station: str
    node: int                    #: 1-based node number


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
    speed_rpm: float = 0.0         #: default operating speed [rpm] (a file without [operation] is at rest)
    assumptions: tuple = ()        #: human-readable notes, printed by tools
    source: str | None = None
    effects: tuple = ()            #: model extensions (rotor_model.effects), from [effects.<key>]
    couplings: tuple = ()          #: shaft couplings (places only), from [couplings.<key>]

    # ----- derived properties -------------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.node_positions)

    def laminate_section(self) -> LaminateSection:
        """SHBT homogenisation of the shaft laminate (ply table included). A pure function of the plies,
        materials, radii, retardation times and switches, all frozen values: it is remembered for the last
        few distinct inputs (a fit changes bearing or effect values thousands of times, and every rig check and
        model build asks for the section again)."""
        d = self.damping
        return _homogenize_memo(tuple(self.laminate.plies), tuple(sorted(self.materials.items())),
                                self.shaft.inner_diameter / 2, self.shaft.outer_diameter / 2,
                                (d.eta1, d.eta2, d.eta3), d.model, self.model.shear_model, self.model.poisson_form,
                                self.model.kappa_material)

    def beam_section(self) -> BeamSection:
        lam = self.laminate_section()
        beta = lam.beta_eff if self.model.internal_damping else 0.0
        return tube_section(self.shaft.inner_diameter / 2, self.shaft.outer_diameter / 2, self.shaft.density,
                            lam.EI, lam.GS_shear, beta)

    def stations(self) -> dict:
        """Station name -> 1-based node: disks, bearings, and 'N<k>' for every node."""
        st = {f"N{k}": k for k in range(1, self.n_nodes + 1)}
        for c in self.disks + self.bearings + self.couplings:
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
                       f"{self.n_nodes}, got {show(station)}")

    # ----- parameter vocabulary ---------------------------------------------------------------------------
    def parameter_names(self) -> tuple:
        """Every scalar parameter addressable by name (FMU, updating, scenarios); see :mod:`rotor_model.registry`."""
        return registry.parameter_names(self)

    def get(self, name: str) -> float:
        """Value of the parameter ``name`` (SI, or the unit its name says)."""
        if not isinstance(name, str):
            raise RigError(f"parameter name: expected a string such as 'bearing1.kzz', got {show(name)}")
        head, _, attr = name.rpartition(".")
        kind, comp = registry.locate(self, head, attr)
        if comp is not None:
            return comp.E_l if attr == "E" else getattr(comp, attr)
        return getattr({"damping": self.damping, "shaft": self.shaft}[head], attr) if head in ("damping", "shaft") \
            else {"gravity": self.g, "base": self.base_origin_y, "operation": self.speed_rpm}[head]

    def with_params(self, values: dict) -> "Rig":
        """A new rig with the named parameters replaced (validated as on loading)."""
        if not isinstance(values, dict):
            raise RigError(f"parameters: expected a dict {{name: value}}, got {type(values).__name__} {show(values)}")
        rig, comps = self, {}
        for name, v in values.items():
            v = registry.parameter(rig, name).check(v)   # raises on unknown names and out-of-range values
            head, _, attr = name.rpartition(".")
            if head in rig.materials:
                m = rig.materials[head]
                new = replace(m, E_l=v, E_t=v) if attr == "E" else replace(m, **{attr: v})
                rig = replace(rig, materials={**rig.materials, head: new})
            elif head == "damping":
                rig = replace(rig, damping=replace(rig.damping, **{attr: v}))
            elif head == "shaft":
                shaft = replace(rig.shaft, **{attr: v})
                lam, nodes = rig.laminate, rig.node_positions
                if attr in ("outer_diameter", "inner_diameter"):
                    lam = _rescale_plies(lam, rig.shaft, shaft)
                if attr == "length" and shaft.length != rig.shaft.length:
                    # the mesh follows the shaft: every node (and so every component) keeps its relative place
                    f = shaft.length / rig.shaft.length
                    nodes = tuple(y * f for y in nodes[:-1]) + (shaft.length,)
                rig = replace(rig, shaft=shaft, laminate=lam, node_positions=nodes)
            elif head == "gravity":
                rig = replace(rig, g=registry.check("gravity", "g", v, name))
            elif head == "base":
                rig = replace(rig, base_origin_y=registry.check("base", "origin_y", v, name))
            elif head == "operation":
                rig = replace(rig, speed_rpm=registry.check("operation", "speed_rpm", v, name))
            else:        # a bearing, disk or effect: its values are applied together below, one copy each
                comps.setdefault(head, {})[attr] = v
        if comps:
            def upd(c):
                return replace(c, **comps[c.key]) if c.key in comps else c
            rig = replace(rig, effects=tuple(map(upd, rig.effects)), bearings=tuple(map(upd, rig.bearings)),
                          disks=tuple(map(upd, rig.disks)))
        validate_rig(rig)
        return rig


def _rescale_plies(lam: Laminate, old: Shaft, new: Shaft) -> Laminate:
    f = (new.outer_diameter - new.inner_diameter) / (old.outer_diameter - old.inner_diameter)
    return replace(lam, plies=tuple(replace(p, thickness=p.thickness * f) for p in lam.plies))


# ================================================================================================ loading ==
_TOP_KEYS = {"format", "name", "assumptions", "operation", "shaft", "materials", "laminate", "damping", "model",
             "mesh", "base", "gravity", "bearings", "disks", "couplings", "sensors", "effects"}


def rig_from_dict(data: dict, source: str | None = None) -> Rig:
    """Build and validate a :class:`Rig` from the parsed TOML document ``data``."""
    if not isinstance(data, dict):
        raise RigError(f"rig: expected a TOML document (table), got {type(data).__name__}")
    check_keys(data, _TOP_KEYS, "")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise RigError(f"format: expected {show(FORMAT)}, got {show(fmt)}")

    s = read_table(data, "shaft", "")
    check_keys(s, {"length", "outer_diameter", "inner_diameter", "density"}, "shaft.")
    shaft = Shaft(read_num(s, "length", "shaft."), read_num(s, "outer_diameter", "shaft."),
                  read_num(s, "inner_diameter", "shaft."), read_num(s, "density", "shaft."))
    r_in, r_out = shaft.inner_diameter / 2, shaft.outer_diameter / 2

    mats = {}
    for mk, md in read_table(data, "materials", "").items():
        w = f"materials.{mk}."
        if not isinstance(md, dict):
            raise RigError(f"materials.{mk}: expected a table, got {show(md)}")
        check_keys(md, {"E", "E_l", "E_t", "G_lt", "nu_lt"}, w)
        if "E" in md:
            if "E_l" in md or "E_t" in md:
                raise RigError(f"{w}E: give either E (woven, E_l = E_t) or E_l and E_t, not both")
            E_l = E_t = registry.check("material", "E", read_num(md, "E", w), w + "E")
        else:
            E_l, E_t = read_num(md, "E_l", w), read_num(md, "E_t", w)
        if mk in registry.RESERVED:
            raise RigError(f"materials.{mk}: the name {show(mk)} is reserved; choose another material key")
        mats[mk] = PlyMaterial(mk, E_l, E_t, read_num(md, "G_lt", w), read_num(md, "nu_lt", w))
        check_material(mats[mk])
    if not mats:
        raise RigError("materials: expected at least one material table, got none")

    lt = read_table(data, "laminate", "")
    check_keys(lt, {"sequence", "plies", "ply_order", "woven_thickness_factor", "ud_material", "woven_material"},
                "laminate.")
    order = read_str(lt, "ply_order", "laminate.", "inner_first")
    if order not in ("inner_first", "outer_first"):
        raise RigError(f"laminate.ply_order: expected 'inner_first' or 'outer_first', got {show(order)}")
    if ("sequence" in lt) == ("plies" in lt):
        raise RigError("laminate: expected exactly one of 'sequence' (printed stacking sequence) or 'plies' "
                       "(explicit list)")
    if "sequence" in lt:
        seq = lt["sequence"]
        if not isinstance(seq, list) or not seq:
            raise RigError(f"laminate.sequence: expected a non-empty list of angles or '0/90', got {show(seq)}")
        for i, e in enumerate(seq, start=1):
            if isinstance(e, bool) or not isinstance(e, (int, float, str)):
                raise RigError(f"laminate.sequence[{i}]: expected an angle in [-180, 180] deg or '0/90', got {show(e)}")
            if not isinstance(e, str):
                check_real(f"laminate.sequence[{i}]", read_num({"": e}, "", f"laminate.sequence[{i}]"), -180.0,
                            180.0, "deg")
        wtf = check_real("laminate.woven_thickness_factor", read_num(lt, "woven_thickness_factor", "laminate.", 2.0),
                          0.0, 100.0, "", lo_open=True)
        ud_m = read_str(lt, "ud_material", "laminate.", "ud")
        wo_m = read_str(lt, "woven_material", "laminate.", "woven")
        for fld, mname, used in (("ud_material", ud_m, any(not isinstance(e, str) for e in seq)),
                                 ("woven_material", wo_m, any(isinstance(e, str) for e in seq))):
            if used and mname not in mats:
                raise RigError(f"laminate.{fld}: expected one of {sorted(mats)}, got {show(mname)}")
        plies = plies_from_sequence(seq, r_in, r_out, woven_thickness_factor=wtf, ply_order=order,
                                    ud_material=ud_m, woven_material=wo_m)
        lam = Laminate(plies, order, tuple(seq), wtf)
    else:
        if "woven_thickness_factor" in lt:
            raise RigError("laminate.woven_thickness_factor: only valid with 'sequence'; explicit plies carry "
                           "their own thickness")
        pl = lt["plies"]
        if not isinstance(pl, list) or not pl:
            raise RigError(f"laminate.plies: expected a non-empty list of tables, got {show(pl)}")
        plies = []
        for i, p in enumerate(pl, start=1):
            w = f"laminate.plies[{i}]."
            if not isinstance(p, dict):
                raise RigError(f"laminate.plies[{i}]: expected a table, got {show(p)}")
            check_keys(p, {"angle_deg", "thickness", "material"}, w)
            plies.append(Ply(check_real(w + "angle_deg", read_num(p, "angle_deg", w), -180.0, 180.0, "deg"),
                             check_real(w + "thickness", read_num(p, "thickness", w), 0.0, unit="m", lo_open=True),
                             read_str(p, "material", w)))
        if order == "outer_first":
            plies.reverse()
        lam = Laminate(tuple(plies), order)

    dm = read_table(data, "damping", "", required=False)
    check_keys(dm, {"eta1", "eta2", "eta3", "model"}, "damping.")
    damping = Damping(read_num(dm, "eta1", "damping.", 0.0), read_num(dm, "eta2", "damping.", 0.0),
                      read_num(dm, "eta3", "damping.", 0.0), read_str(dm, "model", "damping.", "directional"))

    mo = read_table(data, "model", "", required=False)
    check_keys(mo, {"shear_model", "poisson_form", "full_timoshenko_mass", "kappa_material", "internal_damping"},
                "model.")
    switches = ModelSwitches(read_str(mo, "shear_model", "model.", "shbt_inplane"),
                             read_str(mo, "poisson_form", "model.", "seed"),
                             read_bool(mo, "full_timoshenko_mass", "model.", True),
                             read_str(mo, "kappa_material", "model.", "ud" if "ud" in mats else next(iter(mats))),
                             read_bool(mo, "internal_damping", "model.", True))

    me = read_table(data, "mesh", "")
    check_keys(me, {"elements", "node_positions"}, "mesh.")
    if ("elements" in me) == ("node_positions" in me):
        raise RigError("mesh: expected exactly one of 'elements' (uniform mesh) or 'node_positions'")
    if "elements" in me:
        ne = me["elements"]
        if isinstance(ne, bool) or not isinstance(ne, int) or not (1 <= ne <= 2000):
            raise RigError(f"mesh.elements: expected an integer in [1, 2000], got {show(ne)}")
        nodes = tuple(shaft.length * k / ne for k in range(ne + 1))
    else:
        npos = me["node_positions"]
        if not isinstance(npos, list) or len(npos) < 2:
            raise RigError(f"mesh.node_positions: expected a list of at least 2 numbers [m], got {show(npos)}")
        vals = []
        for i, v in enumerate(npos, start=1):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise RigError(f"mesh.node_positions[{i}]: expected a finite number [m], got {show(v)}")
            vals.append(read_num({"": v}, "", f"mesh.node_positions[{i}]"))
        for i in range(1, len(vals)):
            if not vals[i] > vals[i - 1]:
                raise RigError(f"mesh.node_positions[{i + 1}]: expected > {vals[i - 1]:g} m (strictly "
                               f"increasing), got {vals[i]:g} m")
        if abs(vals[0]) > 1e-9 or abs(vals[-1] - shaft.length) > max(1e-9, REL_TOL_NODE * shaft.length):
            raise RigError(f"mesh.node_positions: expected to run from 0 to shaft.length = {shaft.length:g} m, got "
                           f"{vals[0]:g} .. {vals[-1]:g} m")
        nodes = tuple(vals)

    def locate(d, where):
        if ("node" in d) == ("y" in d):
            raise RigError(f"{where}: expected exactly one of 'node' (1-based) or 'y' [m]")
        if "node" in d:
            n = d["node"]
            if isinstance(n, bool) or not isinstance(n, int) or not (1 <= n <= len(nodes)):
                raise RigError(f"{where}.node: expected an integer in [1, {len(nodes)}], got {show(n)}")
            return n
        y = read_num(d, "y", where + ".")
        if not (-1e-12 <= y <= shaft.length + 1e-12):
            raise RigError(f"{where}.y: expected a position on the shaft [0, {shaft.length:g}] m, got {y:g} m")
        k = min(range(len(nodes)), key=lambda i: abs(nodes[i] - y))
        if abs(nodes[k] - y) > 1e-6:
            raise RigError(f"{where}.y: expected the position of a mesh node (within 1e-06 m; nearest is node "
                           f"{k + 1} at y = {nodes[k]:g} m), got {y:g} m: the mesh has no node there; add one "
                           f"with mesh.node_positions or give 'node'")
        return k + 1

    bearings = []
    for bk, bd in read_table(data, "bearings", "").items():
        w = f"bearings.{bk}"
        if not isinstance(bd, dict):
            raise RigError(f"{w}: expected a table, got {show(bd)}")
        check_keys(bd, {"station", "node", "y", "kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx"}, w + ".")
        n = locate(bd, w)
        vals = {k: read_num(bd, k, w + ".", 0.0 if k not in ("kxx", "kzz") else None)
                for k in ("kxx", "kzz", "dxx", "dzz", "kxz", "kzx", "dxz", "dzx")}
        bearings.append(Bearing(bk, read_str(bd, "station", w + "."), n, **vals))
    disks = []
    for dk, dd in read_table(data, "disks", "", required=False).items():
        w = f"disks.{dk}"
        if not isinstance(dd, dict):
            raise RigError(f"{w}: expected a table, got {show(dd)}")
        check_keys(dd, {"station", "node", "y", "thickness", "outer_diameter", "inner_diameter", "density",
                         "unbalance", "unbalance_phase_deg"}, w + ".")
        n = locate(dd, w)
        disks.append(Disk(dk, read_str(dd, "station", w + "."), n, read_num(dd, "thickness", w + "."),
                          read_num(dd, "outer_diameter", w + "."), read_num(dd, "inner_diameter", w + "."),
                          read_num(dd, "density", w + "."), read_num(dd, "unbalance", w + ".", 0.0),
                          read_num(dd, "unbalance_phase_deg", w + ".", 0.0)))

    couplings = []
    for ck, cd in read_table(data, "couplings", "", required=False).items():
        w = f"couplings.{ck}"
        if not isinstance(cd, dict):
            raise RigError(f"{w}: expected a table {{station = ..., node = ... or y = ...}}, got {show(cd)}")
        check_keys(cd, {"station", "node", "y"}, w + ".")
        couplings.append(Coupling(ck, read_str(cd, "station", w + "."), locate(cd, w)))

    sensors = []
    sd = read_table(data, "sensors", "", required=False)
    for sk, sv in sd.items():
        w = f"sensors.{sk}"
        if not isinstance(sv, dict):
            raise RigError(f"{w}: expected a table {{station = ..., direction = ...}}, got {show(sv)}")
        check_keys(sv, {"station", "direction"}, w + ".")
        sensors.append(Sensor(sk, read_str(sv, "station", w + "."), read_str(sv, "direction", w + ".")))
    if not sd:
        sensors = [Sensor(f"{d.station}{a}", d.station, a) for d in disks for a in DIRECTIONS]

    gr = read_table(data, "gravity", "", required=False)
    check_keys(gr, {"enabled", "g"}, "gravity.")
    ba = read_table(data, "base", "", required=False)
    check_keys(ba, {"origin_y"}, "base.")
    origin_y = registry.check("base", "origin_y", read_num(ba, "origin_y", "base.", 0.0), "base.origin_y")
    op = read_table(data, "operation", "", required=False)
    check_keys(op, {"speed_rpm"}, "operation.")
    assumptions = data.get("assumptions", [])
    if not isinstance(assumptions, list) or not all(isinstance(a, str) for a in assumptions):
        raise RigError(f"assumptions: expected a list of strings, got {show(assumptions)}")
    name = data.get("name", "unnamed rig")
    if not isinstance(name, str):
        raise RigError(f"name: expected a string, got {show(name)}")
    rig = Rig(name=name, shaft=shaft, materials=mats, laminate=lam, damping=damping, model=switches,
              node_positions=nodes, disks=tuple(disks), bearings=tuple(bearings), sensors=tuple(sensors),
              couplings=tuple(couplings), gravity_enabled=read_bool(gr, "enabled", "gravity.", True),
              g=registry.check("gravity", "g", read_num(gr, "g", "gravity.", 9.81), "gravity.g"),
              base_origin_y=origin_y,
              speed_rpm=registry.check("operation", "speed_rpm", read_num(op, "speed_rpm", "operation.", 0.0),
                                       "operation.speed_rpm"),
              assumptions=tuple(assumptions), source=source)
    eff = read_table(data, "effects", "", required=False)
    if eff:
        parts = {"stations": rig.stations(), "n_nodes": rig.n_nodes, "n_elements": rig.n_nodes - 1,
                 "bearings": [b.key for b in rig.bearings], "disks": [d.key for d in rig.disks]}
        rig = replace(rig, effects=parse_effects(eff, parts))
    validate_rig(rig)
    return rig


def load_rig(path=None) -> Rig:
    """Load a rig TOML file; ``None`` loads the packaged default rig (``rotor_model/data/default_rig.toml``)."""
    if path is None:
        text = resources.files("rotor_model").joinpath("data/default_rig.toml").read_text(encoding="utf-8")
        src = "default_rig.toml (packaged)"
    else:
        if not isinstance(path, (str, Path)):
            raise RigError(f"rig file: expected a path (str or pathlib.Path), got {type(path).__name__} {show(path)}")
        p = Path(path)
        if not p.is_file():
            raise RigError(f"rig file: expected an existing file, got {show(str(p))}")
        src = str(p)
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise RigError(f"rig file {src}: expected UTF-8 text (TOML), got undecodable bytes at offset "
                           f"{exc.start}: {exc.reason}") from None
        except OSError as exc:
            raise RigError(f"rig file {src}: expected a readable file, got {type(exc).__name__}: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RigError(f"rig file {src}: not valid TOML: {exc}") from None
    return rig_from_dict(data, source=src)


def default_rig() -> Rig:
    """The packaged default rig (docs/rig_assumptions.md)."""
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
    if rig.couplings:
        doc["couplings"] = {c.key: {"station": c.station, "node": c.node} for c in rig.couplings}
    if rig.effects:
        doc["effects"] = {e.key: effect_to_dict(e) for e in rig.effects}
    return doc


def save_rig(rig: Rig, path) -> Path:
    """Write ``rig`` as TOML (explicit ply list, every switch spelled out)."""
    import tomli_w
    p = Path(path)
    p.write_text(tomli_w.dumps(rig_to_dict(rig)), encoding="utf-8")
    return p
