"""Checks of a rig: typed readers of rig-file values, ply-material plausibility, and the cross-field checks.

The readers (:func:`read_num`, :func:`read_str`, :func:`read_bool`, :func:`read_table`, :func:`check_keys`) turn a
parsed TOML table into Python values, raising :class:`~rotor_model.errors.RigError` with the dotted field name, the
expected type or range and the value received. :func:`validate_rig` holds the checks that span several fields of a
built :class:`~rotor_model.rig.Rig`; :func:`~rotor_model.rig.rig_from_dict` and :meth:`~rotor_model.rig.Rig.with_params`
both end with it.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from . import registry
from .errors import RigError, show
from .materials import PlyMaterial

if TYPE_CHECKING:
    from .rig import Rig

DIRECTIONS = ("x", "z")    #: sensor directions
# Plausibility limits (SI) of the parameters live in the registry (rotor_model.registry); those of the mesh here.
MIN_WALL = 1e-6             #: (outer - inner) / outer of the shaft [-]
MIN_ELEMENT = 1e-6          #: shortest element, relative to the shaft length [-]
REL_TOL_NODE = 1e-9         #: relative tolerance of node_positions[-1] = shaft.length



def check_material(m: PlyMaterial, poisson_form: str | None = None):
    """Plausibility of a ply material beyond :class:`PlyMaterial`'s own checks.

    Moduli are bounded (finite matrices), and the ply compliance used by Eq. (4) must be positive definite:
    ``1/E_y = c^4/E_l + s^4/E_t + c^2 s^2 (1/G_lt - 2 nu_lt/E_x) > 0`` for every angle (E_x = E_t for
    ``poisson_form='seed'``, E_l for 'textbook'), i.e. ``1/G_lt - 2 nu_lt/E_x > -2/sqrt(E_l E_t)``; otherwise
    E_y is negative or infinite for some fibre angle.
    """
    p = f"materials.{m.name}"
    for k in ("E_l", "E_t", "G_lt"):
        registry.check("material", k, getattr(m, k), f"{p}.{k}")
    if poisson_form is None:
        return  # the switch is not parsed yet; validate_rig checks again with it
    E_x = m.E_t if poisson_form == "seed" else m.E_l
    # sqrt(E_l) sqrt(E_t), not sqrt(E_l E_t): the product of two tiny moduli underflows to 0
    nu_max = 0.5 * E_x * (1.0 / m.G_lt + 2.0 / (math.sqrt(m.E_l) * math.sqrt(m.E_t)))
    if not m.nu_lt < nu_max * (1.0 - 1e-9):
        raise RigError(f"{p}.nu_lt: expected a finite number in [0, {min(nu_max, 1.0):.6g}) (positive-definite ply "
                       f"compliance for E_l = {m.E_l:g} Pa, E_t = {m.E_t:g} Pa, G_lt = {m.G_lt:g} Pa and "
                       f"model.poisson_form = {show(poisson_form)}), got {show(m.nu_lt)}")


def read_table(d, key, where, required=True):
    if key not in d:
        if required:
            raise RigError(f"{where}{key}: required table is missing")
        return {}
    v = d[key]
    if not isinstance(v, dict):
        raise RigError(f"{where}{key}: expected a table, got {type(v).__name__} {show(v)}")
    return v


def check_keys(d: dict, allowed: set, where: str):
    for k in d:
        if k not in allowed:
            raise RigError(f"{where}{k}: unknown key {show(k)}; expected one of {sorted(allowed)}")


def read_num(d, key, where, default=None):
    if key not in d:
        if default is None:
            raise RigError(f"{where}{key}: required number is missing")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise RigError(f"{where}{key}: expected a number, got {show(v)}")
    try:
        f = float(v)
    except OverflowError:   # an int beyond the float range (possible from a dict, not from TOML)
        f = math.inf
    if not math.isfinite(f):
        raise RigError(f"{where}{key}: expected a finite number, got {show(v)}")
    return f


def read_str(d, key, where, default=None):
    v = d.get(key, default)
    if not isinstance(v, str):
        raise RigError(f"{where}{key}: expected a string, got {show(v)}")
    return v


def read_bool(d, key, where, default):
    v = d.get(key, default)
    if not isinstance(v, bool):
        raise RigError(f"{where}{key}: expected true or false, got {show(v)}")
    return v



def validate_rig(rig: Rig):
    """Cross-field checks (also run after :meth:`Rig.with_params`)."""
    if not rig.bearings:
        raise RigError("bearings: expected at least one bearing (the rotor is free-free otherwise), got none")
    L = rig.shaft.length
    y = rig.node_positions
    if len(y) < 2 or abs(y[0]) > 1e-9 or abs(y[-1] - L) > max(1e-9, REL_TOL_NODE * L):
        raise RigError(f"mesh.node_positions: expected to run from 0 to shaft.length = {L:g} m, got "
                       f"{y[0] if y else None} .. {y[-1] if y else None} m")
    for i in range(1, len(y)):
        if not y[i] - y[i - 1] >= MIN_ELEMENT * L:
            raise RigError(f"mesh.node_positions[{i + 1}]: expected >= {y[i - 1] + MIN_ELEMENT * L:.9g} m (elements "
                           f"of at least {MIN_ELEMENT:g} shaft.length), got {y[i]:.9g} m")
    # one parameter vocabulary: '<key>.<attr>' must name exactly one thing
    heads = {}
    for kind, keys in (("materials", list(rig.materials)), ("bearings", [b.key for b in rig.bearings]),
                       ("disks", [d.key for d in rig.disks]), ("effects", [e.key for e in rig.effects])):
        for k in keys:
            if not isinstance(k, str) or not k or k in registry.RESERVED:
                raise RigError(f"{kind}.{k}: expected a key other than {list(registry.RESERVED)} (they name parameter "
                               f"groups), got {show(k)}")
            if k in heads:
                raise RigError(f"{kind}.{k}: expected a key not already used by {heads[k]}.{k} (parameter names "
                               f"'{k}.<attr>' must be unambiguous), got {show(k)}")
            heads[k] = kind
    seen = {}
    for kind, c in ([("bearing", b) for b in rig.bearings] + [("disk", d) for d in rig.disks]
                    + [("coupling", c) for c in rig.couplings]):
        if not (1 <= c.node <= rig.n_nodes):
            raise RigError(f"{kind}s.{c.key}.node: expected an integer in [1, {rig.n_nodes}], got {c.node}")
        if not isinstance(c.station, str) or not c.station.strip():
            raise RigError(f"{kind}s.{c.key}.station: expected a non-empty name such as 'D1', got {show(c.station)}")
        if c.station in seen:
            raise RigError(f"{kind}s.{c.key}.station: {show(c.station)} is already used by {seen[c.station]}")
        if c.station.startswith("N") and c.station[1:].isdigit():
            raise RigError(f"{kind}s.{c.key}.station: names N<k> are reserved for nodes, got {show(c.station)}")
        seen[c.station] = f"{kind}s.{c.key}"
    for group, name in ((rig.disks, "disks"), (rig.bearings, "bearings"), (rig.couplings, "couplings")):
        nodes = {}
        for c in group:
            if c.node in nodes:
                raise RigError(f"{name}.{c.key}.node: expected a node not already carrying one of the {name} "
                               f"(node {c.node} carries {name}.{nodes[c.node]}), got {c.node}; two {name} need "
                               f"two nodes (refine the mesh)")
            nodes[c.node] = c.key
    st = rig.stations()
    for s in rig.sensors:
        if s.station not in st:
            raise RigError(f"sensors.{s.name}.station: expected one of {sorted(k for k in st if not k.startswith('N'))} or a "
                           f"node N1..N{rig.n_nodes}, got {show(s.station)}")
        if s.direction not in DIRECTIONS:
            raise RigError(f"sensors.{s.name}.direction: expected 'x' or 'z', got {show(s.direction)}")
    if rig.model.kappa_material not in rig.materials:
        raise RigError(f"model.kappa_material: expected one of {sorted(rig.materials)}, got "
                       f"{show(rig.model.kappa_material)}")
    for m in rig.materials.values():
        check_material(m, rig.model.poisson_form)
    for i, p in enumerate(rig.laminate.plies, start=1):
        if p.material not in rig.materials:
            raise RigError(f"laminate.plies[{i}].material: expected one of {sorted(rig.materials)}, got "
                           f"{show(p.material)}")
    lam = rig.laminate_section()  # wall fill and switch checks
    if not (lam.EI > 0 and math.isfinite(lam.EI)):
        raise RigError(f"materials: the homogenised bending stiffness EI must be finite and > 0 N m^2, got {show(lam.EI)}")
    if not lam.etaEI >= 0:
        raise RigError(f"damping.eta1..eta3: expected retardation times giving (eta EI) >= 0 (effective beta >= 0 s) "
                       f"with these plies and materials.*.nu_lt, got beta = {lam.beta_eff:.6g} s from eta = "
                       f"({rig.damping.eta1:g}, {rig.damping.eta2:g}, {rig.damping.eta3:g}) s")

