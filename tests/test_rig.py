"""Rig-file loading (rotor_model.rig): the default rig, round trips, every named rejection, and fuzzing.

Reference for the values: docs/rig_assumptions.md (the default rig: what the study gives, what is assumed). Reference for the
rejections: loading rejects bad input with a :class:`RigError` whose message
names the field, the expected range and the value received. The message *is* the user
interface of a rejection, so every rejection test checks its text, not only the exception type.

The property-based tests (hypothesis) start from the packaged default rig's TOML document, break it at random and
require that the outcome is either a valid :class:`Rig` that assembles into finite matrices, or a ``RigError``
whose message starts with a field name -- never any other exception from deep inside the code.
"""
from __future__ import annotations

import copy
import datetime
import math
import os
import re
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from rotor_model.assembly import SPLIT_KEYS, build_model
from rotor_model.errors import RigError
from rotor_model.rig import Rig, default_rig, load_rig, rig_from_dict, rig_to_dict, save_rig

DEFAULT_TEXT = resources.files("rotor_model").joinpath("data/default_rig.toml").read_text(encoding="utf-8")
DEFAULT_DOC = tomllib.loads(DEFAULT_TEXT)
TOP_KEYS = ("format", "name", "assumptions", "operation", "shaft", "materials", "laminate", "damping", "model",
            "mesh", "base", "gravity", "bearings", "disks", "couplings", "sensors")
#: a RigError message from a rig document starts with the field it is about: a top-level key, then ., [ or :
FIELD_RE = re.compile(r"^(%s)(\.|\[|:| )" % "|".join(TOP_KEYS))
N_EXAMPLES = int(os.environ.get("ROTOR_RIG_EXAMPLES", "150"))
HYP = settings(max_examples=N_EXAMPLES, deadline=None, derandomize=False,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def names_field(msg: str) -> bool:
    """True if a RigError message starts with a field of the document (or an unknown key's name)."""
    return bool(FIELD_RE.match(msg) or re.match(r"^[^\n]*: unknown key ", msg))


def doc():
    """A fresh deep copy of the default rig's parsed TOML document."""
    return copy.deepcopy(DEFAULT_DOC)


def rejected(d, *fragments) -> str:
    """Load ``d``, require a RigError and that its message contains every fragment; return the message."""
    with pytest.raises(RigError) as exc:
        rig_from_dict(d)
    msg = str(exc.value)
    for f in fragments:
        assert f in msg, f"{f!r} not in message {msg!r}"
    return msg


def params(rig: Rig) -> dict:
    return {n: rig.get(n) for n in rig.parameter_names()}


def assert_finite_model(rig: Rig):
    """build_model succeeds and every matrix is finite; M is symmetric positive definite."""
    m = build_model(rig)
    for name in ("M", "G", "Ks", "Kb", "Db", "Di", "Ki"):
        a = getattr(m, name)
        assert np.all(np.isfinite(a)), name
    for k in SPLIT_KEYS:
        assert np.all(np.isfinite(m.split[k])), k
    assert np.all(np.isfinite(m.gravity_force()))
    np.linalg.cholesky(0.5 * (m.M + m.M.T))   # raises LinAlgError if M is not positive definite
    return m


# ============================================================================================ default rig ==
def test_default_rig_matches_rig_md(rig):
    """The packaged default rig carries the values of docs/rig_assumptions.md (study tables + assumed layout).

    Reference: docs/rig_assumptions.md. Positions: 34 equally spaced nodes on 0.907 m, so node k sits at
    0.907 (k-1)/33; the page rounds the component positions to 1 mm, hence the 1e-3 m tolerance. Material, bearing
    and disk values are copied from the study's tables into the file, so they are compared exactly.
    """
    assert rig.n_nodes == 34
    assert rig.node_positions[0] == 0.0 and rig.node_positions[-1] == pytest.approx(0.907, abs=1e-12)
    assert np.allclose(np.diff(rig.node_positions), 0.907 / 33, rtol=0, atol=1e-12)
    st_ = rig.stations()
    for station, node, y in (("B1", 3, 0.055), ("D1", 16, 0.412), ("B2", 28, 0.742), ("D2", 33, 0.879)):
        assert st_[station] == node
        assert abs(rig.node_positions[node - 1] - y) < 1e-3, station
    assert (rig.shaft.length, rig.shaft.outer_diameter, rig.shaft.inner_diameter, rig.shaft.density) == \
        (0.907, 0.018, 0.0128, 1667.0)
    ud, wo = rig.materials["ud"], rig.materials["woven"]
    assert (ud.E_l, ud.E_t, ud.G_lt, ud.nu_lt) == (103.67e9, 127.05e9, 0.898e9, 0.3050)
    assert (wo.E_l, wo.E_t, wo.G_lt, wo.nu_lt) == (47.49e9, 47.49e9, 3.04e9, 0.2802)
    # "twenty layers" of 0.13 mm: 18 UD entries + one woven ply of two thicknesses, inner first
    assert len(rig.laminate.plies) == 19
    assert [p.angle_deg for p in rig.laminate.plies] == [0, 0, 0, 0, 90, 90, 45, -45, 0, 0, 0, 45, -45, 90, 90,
                                                         0, 0, 0, 0]
    assert rig.laminate.plies[-1].material == "woven" and all(p.material == "ud" for p in rig.laminate.plies[:-1])
    assert all(p.thickness == pytest.approx(0.13e-3, rel=1e-12) for p in rig.laminate.plies[:-1])
    assert rig.laminate.plies[-1].thickness == pytest.approx(0.26e-3, rel=1e-12)
    assert (rig.damping.eta1, rig.damping.eta2, rig.damping.eta3) == (2.67e-7, 7.11e-6, 6.58e-6)
    b1, b2 = rig.bearings
    assert (b1.kxx, b1.kzz, b1.dxx, b1.dzz) == (866.77e3, 182.37e3, 64.58e3, 6.86e3)
    assert (b2.kxx, b2.kzz, b2.dxx, b2.dzz) == (10.005e3, 10.004e3, 9.06e3, 1.02e3)
    d1, d2 = rig.disks
    for d in (d1, d2):
        assert (d.thickness, d.outer_diameter, d.inner_diameter, d.density) == (0.016, 0.150, 0.018, 2700.0)
    assert (d1.unbalance, d1.unbalance_phase_deg, d2.unbalance, d2.unbalance_phase_deg) == \
        (3.44e-3, 340.51, 8.08e-5, 300.95)
    assert [(s.name, s.station, s.direction) for s in rig.sensors] == \
        [("D1x", "D1", "x"), ("D1z", "D1", "z"), ("D2x", "D2", "x"), ("D2z", "D2", "z")]
    assert rig.speed_rpm == 992.0 and rig.base_origin_y == 0.0 and rig.gravity_enabled and rig.g == 9.81
    # the motor coupling [ASSUMED] at the drive end (a place only)
    assert [(c.key, c.station, c.node) for c in rig.couplings] == [("motor", "C1", 1)] and st_["C1"] == 1
    assert (rig.model.shear_model, rig.model.poisson_form, rig.model.full_timoshenko_mass,
            rig.damping.model, rig.laminate.ply_order) == ("shbt_inplane", "seed", True, "directional", "inner_first")
    # docs/rig_assumptions.md and physics.md 3.1: EI = 309.67 N m^2 (independent implementation, 5 significant digits)
    assert rig.laminate_section().EI == pytest.approx(309.67, rel=5e-5)
    assert_finite_model(rig)


def test_round_trip_dict_preserves_every_parameter(rig):
    """rig_to_dict -> rig_from_dict gives back every named parameter exactly (the parameter vocabulary is what the
    FMU, updating and scenarios address), the same mesh, stations, plies and switches."""
    back = rig_from_dict(rig_to_dict(rig))
    assert back.parameter_names() == rig.parameter_names()
    assert params(back) == params(rig)
    assert back.node_positions == rig.node_positions
    assert back.stations() == rig.stations()
    assert back.laminate.plies == rig.laminate.plies
    assert back.model == rig.model and back.damping == rig.damping and back.sensors == rig.sensors
    assert back.couplings == rig.couplings


def test_round_trip_file_preserves_every_parameter(rig, tmp_path):
    """save_rig -> load_rig (real TOML text through tomli_w and tomllib) preserves every parameter exactly:
    floats are written with repr precision, so no digit may be lost."""
    p = save_rig(rig, tmp_path / "rig.toml")
    back = load_rig(p)
    assert params(back) == params(rig)
    assert back.node_positions == rig.node_positions and back.laminate.plies == rig.laminate.plies
    assert back.source == str(p)
    # a modified rig survives the trip too
    mod = rig.with_params({"bearing2.kzz": 12345.678, "disk1.unbalance_phase_deg": -12.5, "ud.nu_lt": 0.31})
    assert params(load_rig(save_rig(mod, tmp_path / "mod.toml"))) == params(mod)


# ============================================================================================ rejections ==
def _set(d, path, value):
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return d


def _mut(path, value):
    return lambda d: _set(d, path, value)


def _delete(path):
    def f(d):
        cur = d
        for k in path[:-1]:
            cur = cur[k]
        del cur[path[-1]]
        return d
    return f


def _explicit_plies(thick_scale=1.0, **overrides):
    """Default laminate as explicit plies (0.13 mm UD, 0.26 mm woven), optionally scaled."""
    def f(d):
        seq = d["laminate"].pop("sequence")
        d["laminate"].pop("woven_thickness_factor")
        d["laminate"]["plies"] = [
            {"angle_deg": 0.0 if isinstance(a, str) else float(a), "thickness": (0.26e-3 if isinstance(a, str)
             else 0.13e-3) * thick_scale, "material": "woven" if isinstance(a, str) else "ud"} for a in seq]
        for k, v in overrides.items():
            d["laminate"]["plies"][0][k] = v
        return d
    return f


def _node_positions(positions):
    def f(d):
        del d["mesh"]["elements"]
        d["mesh"]["node_positions"] = positions
        return d
    return f


def _two_disks_same_node(d):
    d["disks"]["disk2"]["node"] = 16
    return d


def _y_off_node(d):
    del d["disks"]["disk1"]["node"]
    d["disks"]["disk1"]["y"] = 0.4
    return d


def _y_beyond(d):
    del d["bearings"]["bearing2"]["node"]
    d["bearings"]["bearing2"]["y"] = 1.1
    return d


# (id, mutation, fragments the message must contain: field name, expected range, received value)
REJECTIONS = [
    # inner diameter >= outer
    ("shaft_inner_ge_outer", _mut(("shaft", "inner_diameter"), 0.018), ["shaft.inner_diameter", "[0, 0.018)", "0.018"]),
    ("shaft_inner_gt_outer", _mut(("shaft", "inner_diameter"), 0.02), ["shaft.inner_diameter", "[0, 0.018)", "0.02"]),
    ("disk_inner_ge_outer", _mut(("disks", "disk1", "inner_diameter"), 0.2),
     ["disks.disk1.inner_diameter", "[0, 0.15)", "0.2"]),
    # negative or zero thickness
    ("ply_thickness_zero", _explicit_plies(thickness=0.0), ["laminate.plies[1].thickness", "> 0", "0.0"]),
    ("ply_thickness_negative", _explicit_plies(thickness=-0.13e-3), ["laminate.plies[1].thickness", "> 0", "-0.00013"]),
    ("disk_thickness_zero", _mut(("disks", "disk2", "thickness"), 0.0), ["disks.disk2.thickness", "(0, 10]", "0.0"]),
    ("disk_thickness_negative", _mut(("disks", "disk2", "thickness"), -0.016),
     ["disks.disk2.thickness", "(0, 10]", "-0.016"]),
    # stiffness
    ("bearing_kxx_zero", _mut(("bearings", "bearing1", "kxx"), 0.0), ["bearings.bearing1.kxx", "(0, 1e+15]", "0.0"]),
    ("bearing_kzz_negative", _mut(("bearings", "bearing2", "kzz"), -10.0),
     ["bearings.bearing2.kzz", "(0, 1e+15]", "-10.0"]),
    ("bearing_dxx_negative", _mut(("bearings", "bearing2", "dxx"), -1.0), ["bearings.bearing2.dxx", "[0, 1e+15]", "-1.0"]),
    ("material_E_l_zero", _mut(("materials", "ud", "E_l"), 0.0), ["materials.ud.E_l", "> 0", "0.0"]),
    ("material_E_negative", _mut(("materials", "woven", "E"), -47.49e9), ["materials.woven.E", "(0, 1e+13]", "-47490000000.0"]),
    ("material_G_zero", _mut(("materials", "ud", "G_lt"), 0), ["materials.ud.G_lt", "> 0", "0"]),
    # mass-like quantities and density
    ("shaft_density_zero", _mut(("shaft", "density"), 0.0), ["shaft.density", "[0.001, 100000]", "0.0"]),
    ("shaft_density_negative", _mut(("shaft", "density"), -1667.0), ["shaft.density", "[0.001, 100000]", "-1667.0"]),
    ("disk_density_zero", _mut(("disks", "disk1", "density"), 0.0), ["disks.disk1.density", "[0.001, 100000]", "0.0"]),
    ("unbalance_negative", _mut(("disks", "disk1", "unbalance"), -3.44e-3), ["disks.disk1.unbalance", "[0, 1]", "-0.00344"]),
    ("shaft_length_zero", _mut(("shaft", "length"), 0.0), ["shaft.length", "[0.001, 1000]", "0.0"]),
    # components outside the shaft
    ("bearing_y_beyond_length", _y_beyond, ["bearings.bearing2.y", "[0, 0.907]", "1.1"]),
    ("disk_node_beyond_count", _mut(("disks", "disk2", "node"), 35), ["disks.disk2.node", "[1, 34]", "35"]),
    ("bearing_node_zero", _mut(("bearings", "bearing1", "node"), 0), ["bearings.bearing1.node", "[1, 34]", "0"]),
    # components that need a node where the mesh has none
    ("disk_y_not_at_node", _y_off_node, ["disks.disk1.y", "node 16 at y = 0.412", "0.4 m"]),
    ("two_disks_one_node", _two_disks_same_node, ["disks.disk2.node", "not already carrying", "node 16", "got 16"]),
    # unknown keys at every level
    ("unknown_top", _mut(("shaftt",), {}), ["shaftt", "unknown key", "'shaft'"]),
    ("unknown_in_table", _mut(("shaft", "lenght"), 0.9), ["shaft.lenght", "unknown key", "'length'"]),
    ("unknown_in_component", _mut(("bearings", "bearing1", "kyy"), 1.0), ["bearings.bearing1.kyy", "unknown key",
                                                                          "'kzz'"]),
    ("unknown_in_sensor", _mut(("sensors", "D1x", "gain"), 2.0), ["sensors.D1x.gain", "unknown key", "'direction'"]),
    ("unknown_in_material", _mut(("materials", "ud", "rho"), 1.0), ["materials.ud.rho", "unknown key", "'E_l'"]),
    ("unknown_in_ply", _explicit_plies(color="red"), ["laminate.plies[1].color", "unknown key", "'angle_deg'"]),
    # a stacking sequence whose thicknesses do not fill the wall
    ("plies_too_thin", _explicit_plies(0.9), ["laminate.plies", "sum to 0.00234", "wall (R_o - R_i) is 0.0026"]),
    ("plies_too_thick", _explicit_plies(1.1), ["laminate.plies", "sum to 0.00286", "0.0026"]),
    # bad switch values
    ("shear_model", _mut(("model", "shear_model"), "euler"), ["model.shear_model", "'shbt_inplane', 'G_lt' or 'none'",
                                                               "'euler'"]),
    ("poisson_form", _mut(("model", "poisson_form"), "Seed"), ["model.poisson_form", "'seed' or 'textbook'", "'Seed'"]),
    ("damping_model", _mut(("damping", "model"), "rayleigh"), ["damping.model", "'directional' or 'family'",
                                                                 "'rayleigh'"]),
    ("ply_order", _mut(("laminate", "ply_order"), "inside_out"), ["laminate.ply_order", "'inner_first' or "
                                                                   "'outer_first'", "'inside_out'"]),
    ("timoshenko_mass_not_bool", _mut(("model", "full_timoshenko_mass"), 1), ["model.full_timoshenko_mass",
                                                                           "true or false", "got 1"]),
    # wrong types
    ("string_for_number", _mut(("bearings", "bearing1", "kxx"), "866.77e3"), ["bearings.bearing1.kxx",
                                                                               "expected a number", "'866.77e3'"]),
    ("bool_for_number", _mut(("shaft", "density"), True), ["shaft.density", "expected a number", "True"]),
    ("bool_for_node", _mut(("disks", "disk1", "node"), True), ["disks.disk1.node", "integer in [1, 34]", "True"]),
    ("float_for_node", _mut(("disks", "disk1", "node"), 16.0), ["disks.disk1.node", "integer in [1, 34]", "16.0"]),
    ("table_for_list", _mut(("laminate", "sequence"), {"a": 0}), ["laminate.sequence", "list", "{'a': 0}"]),
    ("table_for_node_list", _node_positions({"0": 0.0}), ["mesh.node_positions", "list of at least 2", "{'0': 0.0}"]),
    ("list_for_table", _mut(("shaft",), [0.907]), ["shaft", "expected a table", "[0.907]"]),
    ("string_for_table", _mut(("bearings", "bearing1"), "B1"), ["bearings.bearing1", "expected a table", "'B1'"]),
    # non-finite and out-of-range numbers
    ("nan_shaft_length", _mut(("shaft", "length"), math.nan), ["shaft.length", "finite", "nan"]),
    ("inf_kzz", _mut(("bearings", "bearing1", "kzz"), math.inf), ["bearings.bearing1.kzz", "finite", "inf"]),
    ("nan_in_sequence", _mut(("laminate", "sequence", 0), math.nan), ["laminate.sequence[1]: ", "finite", "nan"]),
    ("angle_out_of_range", _mut(("laminate", "sequence", 2), 400), ["laminate.sequence[3]", "[-180, 180]", "400"]),
    ("ply_angle_out_of_range", _explicit_plies(angle_deg=-200.0), ["laminate.plies[1].angle_deg", "[-180, 180]",
                                                                  "-200.0"]),
    ("nu_not_positive_definite", lambda d: d["materials"].update(ud={"E_l": 1e11, "E_t": 1e9, "G_lt": 1e12,
                                                                      "nu_lt": 0.305}) or d, None),
    ("eta_out_of_range", _mut(("damping", "eta2"), 0.5), ["damping.eta2", "[0, 0.01]", "0.5"]),
    ("huge_length", _mut(("shaft", "length"), 1e300), ["shaft.length", "[0.001, 1000]", "1e+300"]),
    ("huge_int_modulus", _mut(("materials", "ud", "E_t"), 10 ** 400), ["materials.ud.E_t", "finite", "1000"]),
    ("giant_int", _mut(("bearings", "bearing1", "kxx"), 10 ** 5000), ["bearings.bearing1.kxx: ", "finite",
                                                                       "too large to print"]),
    ("huge_int_node_position", _node_positions([0, 10 ** 400, 0.907]), ["mesh.node_positions[2]: ", "finite", "1000"]),
    ("huge_origin", _mut(("base", "origin_y"), 1e300), ["base.origin_y", "[-1000, 1000]", "1e+300"]),
    ("gravity_nan", _mut(("gravity", "g"), math.nan), ["gravity.g", "finite", "nan"]),
    ("speed_negative", _mut(("operation", "speed_rpm"), -1.0), ["operation.speed_rpm", "[0, 1e+06]", "-1.0"]),
    # mesh
    ("nodes_not_increasing", _node_positions([0.0, 0.5, 0.4, 0.907]), ["mesh.node_positions[3]", "> 0.5", "0.4"]),
    ("nodes_not_spanning", _node_positions([0.0, 0.5, 0.9]), ["mesh.node_positions", "0 to shaft.length = 0.907",
                                                              "0 .. 0.9"]),
    ("degenerate_element", _node_positions([0.0, 1e-12] + [0.907 * k / 33 for k in range(1, 34)]),
     ["mesh.node_positions[2]", "elements of at least 1e-06 shaft.length", "1e-12"]),
    ("elements_zero", _mut(("mesh", "elements"), 0), ["mesh.elements", "[1, 2000]", "got 0"]),
    # cross references and structure
    ("sensor_unknown_station", _mut(("sensors", "D1x", "station"), "D9"), ["sensors.D1x.station", "'D1'", "'D9'"]),
    ("sensor_bad_direction", _mut(("sensors", "D1x", "direction"), "y"), ["sensors.D1x.direction", "'x' or 'z'",
                                                                          "'y'"]),
    ("duplicate_station", _mut(("disks", "disk2", "station"), "B1"), ["disks.disk2.station", "'B1'", "already used"]),
    ("coupling_station_taken", _mut(("couplings", "motor", "station"), "D1"),
     ["couplings.motor.station", "'D1'", "already used"]),
    ("coupling_off_mesh", _mut(("couplings", "motor", "node"), 35), ["couplings.motor.node", "[1, 34]", "35"]),
    ("coupling_unknown_key", _mut(("couplings", "motor", "kxx"), 1e6), ["couplings.motor", "kxx"]),
    ("coupling_not_table", _mut(("couplings", "motor"), 1), ["couplings.motor", "expected a table", "1"]),
    ("two_couplings_one_node", _mut(("couplings", "drive2"), {"station": "C2", "node": 1}),
     ["couplings.drive2.node", "node 1 carries couplings.motor", "got 1"]),
    ("kappa_material", _mut(("model", "kappa_material"), "steel"), ["model.kappa_material", "'ud'", "'steel'"]),
    ("woven_material_missing", _delete(("materials", "woven")), ["laminate.woven_material", "['ud']", "'woven'"]),
    ("no_bearings", _mut(("bearings",), {}), ["bearings", "at least one bearing", "got none"]),
    ("key_clash", _mut(("materials", "disk1"), {"E": 1e9, "G_lt": 1e9, "nu_lt": 0.3}),
     ["disks.disk1", "not already used by materials.disk1", "'disk1'"]),
    ("format_wrong", _mut(("format",), "rotor-rig/2"), ["format", "'rotor-rig/1'", "'rotor-rig/2'"]),
    ("missing_required_table", _delete(("shaft",)), ["shaft", "required"]),
    ("missing_required_number", _delete(("bearings", "bearing1", "kzz")), ["bearings.bearing1.kzz", "required"]),
]


@pytest.mark.parametrize("mutate, fragments", [r[1:] for r in REJECTIONS], ids=[r[0] for r in REJECTIONS])
def test_named_rejection(mutate, fragments):
    """Each rejection the rig file format names ("inner diameter >= outer, negative or zero thickness, stiffness, mass or
    density, a component outside the shaft, two components that need a node where the mesh has none, unknown keys,
    a stacking sequence whose thicknesses do not fill the wall") plus bad switches, wrong types and non-finite
    values: the message must name the field, the expected range and the value received; the
    fragments listed beside each case are exactly those three."""
    d = mutate(doc())
    if fragments is None:   # range computed from the other constants: check its shape
        msg = rejected(d, "materials.ud.nu_lt", "positive-definite", "got 0.305", "'seed'")
        assert "expected a finite number in [0, 0.1005)" in msg, msg
        return
    msg = rejected(d, *fragments)
    assert names_field(msg), msg


def test_default_document_is_valid():
    """Sanity for the rejection table: the unmutated document loads (so each rejection is due to its mutation)."""
    assert params(rig_from_dict(doc())) == params(default_rig())


def test_load_rig_file_errors(tmp_path):
    """File-level failures are RigErrors too: missing file, a directory, invalid TOML, bytes that are not UTF-8,
    a non-path argument. The message names the file (the 'field' of a file) and what was expected."""
    with pytest.raises(RigError, match="expected an existing file"):
        load_rig(tmp_path / "nope.toml")
    with pytest.raises(RigError, match="expected an existing file"):
        load_rig(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[shaft\nlength = 1\n")
    with pytest.raises(RigError, match=r"rig file .*bad\.toml: not valid TOML"):
        load_rig(bad)
    bad.write_bytes(DEFAULT_TEXT.encode()[:200] + b"\xff\xfe" + DEFAULT_TEXT.encode()[200:])
    with pytest.raises(RigError, match="expected UTF-8 text"):
        load_rig(bad)
    with pytest.raises(RigError, match="expected a path"):
        load_rig(12)
    with pytest.raises(RigError, match="expected a TOML document"):
        rig_from_dict([1, 2])


# ============================================================================================ with_params ==
@pytest.mark.parametrize("values, fragments", [
    ({"bearing3.kxx": 1.0}, ["parameter name", "bearing1.kxx", "'bearing3.kxx'"]),
    ({"shaft.colour": 1.0}, ["parameter name", "shaft.length", "'shaft.colour'"]),
    ({"bearing1.station": "B9"}, ["parameter name", "'bearing1.station'"]),
    ({3: 1.0}, ["parameter name", "expected a string", "3"]),
    ({"bearing1.kxx": -5.0}, ["bearing1.kxx: ", "(0, 1e+15] N/m", "-5.0"]),
    ({"bearing1.kxx": math.nan}, ["bearing1.kxx", "finite", "nan"]),
    ({"bearing1.kxz": math.inf}, ["bearing1.kxz", "finite", "inf"]),
    ({"disk1.unbalance": "0.1"}, ["disk1.unbalance", "finite number", "'0.1'"]),
    ({"shaft.outer_diameter": "0.02"}, ["shaft.outer_diameter", "finite number", "'0.02'"]),
    ({"woven.E": "5e10"}, ["woven.E", "finite number", "'5e10'"]),
    ({"bearing2.kzz": True}, ["bearing2.kzz", "finite number", "True"]),
    ({"damping.eta1": [1e-7]}, ["damping.eta1", "finite number", "[1e-07]"]),
    ({"shaft.inner_diameter": 0.018}, ["shaft.inner_diameter", "[0, 0.018)", "0.018"]),
    ({"shaft.length": 0.0}, ["shaft.length", "[0.001, 1000]", "0.0"]),
    ({"disk2.unbalance_phase_deg": 720.0}, ["disk2.unbalance_phase_deg: ", "[-360, 360] deg", "720.0"]),
    ({"ud.nu_lt": 1.0}, ["ud.nu_lt: ", "[0, 1)", "1.0"]),
    ({"ud.E_l": 1e300}, ["ud.E_l: ", "(0, 1e+13] Pa", "1e+300"]),
    ({"gravity.g": -9.81}, ["gravity.g", "[0, 100]", "-9.81"]),
    ({"base.origin_y": 5e3}, ["base.origin_y", "[-1000, 1000]", "5000.0"]),
    ({"operation.speed_rpm": -1}, ["operation.speed_rpm", "[0, 1e+06]", "-1"]),
    ({"damping.eta3": 1.0}, ["damping.eta3", "[0, 0.01]", "1.0"]),
])
def test_with_params_rejects(rig, values, fragments):
    """Rig.with_params validates as loading does: an unknown name lists the known ones, an out-of-range or
    non-numeric value is named with its range (a str like '0.1' used to pass float() and crash later with a
    TypeError inside build_model; NaN must not slip through)."""
    with pytest.raises(RigError) as exc:
        rig.with_params(values)
    for f in fragments:
        assert f in str(exc.value), (f, str(exc.value))


def test_with_params_rejects_non_dict(rig):
    """with_params takes a dict; anything else is a RigError, not an AttributeError."""
    with pytest.raises(RigError, match="expected a dict"):
        rig.with_params([("bearing1.kxx", 1.0)])


def test_with_params_valid_changes(rig):
    """Valid changes take effect, others stay put, numbers are stored as floats, and a new shaft length moves
    the mesh with it (otherwise shaft.length would silently disagree with the node positions the model uses)."""
    new = rig.with_params({"bearing1.kzz": 2e5, "woven.E": 5e10, "disk2.unbalance": np.float32(1e-4),
                           "shaft.length": 1.0})
    assert new.get("bearing1.kzz") == 2e5 and type(new.bearings[0].kzz) is float
    assert new.materials["woven"].E_l == new.materials["woven"].E_t == 5e10
    assert type(new.disks[1].unbalance) is float
    assert new.node_positions[-1] == 1.0 and new.n_nodes == 34
    assert new.node_positions[15] == pytest.approx(rig.node_positions[15] / 0.907)
    assert new.get("bearing2.kxx") == rig.get("bearing2.kxx")
    assert rig.get("bearing1.kzz") == 182.37e3          # the original is untouched (frozen)
    same = rig.with_params({n: rig.get(n) for n in rig.parameter_names()})
    assert params(same) == params(rig) and same.node_positions == rig.node_positions
    assert_finite_model(new)



def test_with_params_batched_equals_one_at_a_time(rig):
    """with_params applies a component's values together (one copy per bearing, disk or effect): the rig equals
    the one reached by setting the same values one call at a time (reference: the sequential definition)."""
    vals = {"bearing1.kxx": 1.3e6, "bearing2.kxz": 250.0, "bearing1.dzz": 77.0, "disk1.unbalance": 2e-5,
            "disk1.unbalance_phase_deg": 40.0, "ud.E_l": 1.2e11}
    one = rig
    for k, v in vals.items():
        one = one.with_params({k: v})
    assert rig.with_params(vals) == one


def test_laminate_section_remembered_follows_inputs(rig):
    """Rig.laminate_section remembers its result per distinct input: it equals a direct
    laminate.homogenize call (the reference) on the default rig and after a change of a ply modulus, a
    retardation time and the wall, and the changed rigs do get different sections (no stale entry)."""
    from rotor_model.laminate import homogenize

    def direct(r):
        d = r.damping
        return homogenize(r.laminate.plies, r.materials, r.shaft.inner_diameter / 2, r.shaft.outer_diameter / 2,
                          eta=(d.eta1, d.eta2, d.eta3), eta_model=d.model, shear_model=r.model.shear_model,
                          poisson_form=r.model.poisson_form, kappa_material=r.model.kappa_material)

    changed = [rig.with_params({"ud.E_l": 1.25 * rig.get("ud.E_l")}),
               rig.with_params({"damping.eta1": 2 * rig.get("damping.eta1")}),
               rig.with_params({"shaft.outer_diameter": 1.01 * rig.get("shaft.outer_diameter")})]
    base = rig.laminate_section()
    assert base == direct(rig)
    for r in changed:
        assert r.laminate_section() == direct(r) and r.laminate_section() != base
    assert rig.laminate_section() == base

# ============================================================================================== fuzzing ==
_SPECIAL = [0, -1, 0.0, -0.0, 1.0, -1e-9, 1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308, math.nan,
            math.inf, -math.inf, 2 ** 63 - 1, -(2 ** 63), 10 ** 400, 34, 35, 1e12, 1e15, 1e16, 360.0]
scalars = st.one_of(
    st.sampled_from(_SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2 ** 70), max_value=2 ** 70),
    st.text(max_size=6),
    st.sampled_from(["", "0/90", "ud", "woven", "D1", "B1", "x", "z", "G_lt", "none", "family", "textbook",
                     "outer_first", "nan", "1e3", "N3"]),
    st.booleans(),
    st.none(),
    st.just(datetime.date(2026, 1, 1)),
)
values = st.one_of(scalars, st.lists(scalars, max_size=4), st.dictionaries(st.text(max_size=4), scalars, max_size=3))


def _paths(node, prefix=()):
    """Every (container path, key) in the document, tables and lists alike."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((prefix, k))
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((prefix, i))
            out += _paths(v, prefix + (i,))
    return out


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _check_outcome(d, what):
    """The contract: a valid rig with a finite model, or a RigError naming a field. Anything else fails."""
    try:
        rig = rig_from_dict(d)
    except RigError as exc:
        msg = str(exc)
        assert names_field(msg), f"{what}: RigError message does not start with a field: {msg!r}"
        assert "section." not in msg.split(":")[0], f"{what}: internal name in {msg!r}"
        event("RigError")
        return None
    event("valid rig")
    assert isinstance(rig, Rig)
    assert_finite_model(rig)
    back = rig_from_dict(rig_to_dict(rig))     # a rig that loads also round-trips
    assert params(back) == params(rig)
    return rig


@st.composite
def mutated_docs(draw):
    d = doc()
    if draw(st.booleans()):     # half of the cases start from an explicit mesh and explicit plies
        _node_positions([0.907 * k / 33 for k in range(34)])(d)
        if draw(st.booleans()):
            _explicit_plies()(d)
    log = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(d)
        kind = draw(st.sampled_from(["delete", "insert", "replace", "replace", "sign", "scale", "shuffle",
                                     "rename", "list_op"]))
        if kind == "delete":
            parent, key = draw(st.sampled_from(paths))
            del _get(d, parent)[key]
        elif kind == "insert":
            tables = [()] + [p + (k,) for p, k in paths if isinstance(_get(d, p)[k], dict)]
            t = draw(st.sampled_from(tables))
            key = draw(st.sampled_from(["zz_unknown", "Node", "y", "node", "E", "E_l", "sequence", "plies",
                                        "node_positions", "elements", "station", "kxz", "bearing3", "disk3"]))
            _get(d, t)[key] = draw(values)
        elif kind == "replace":
            parent, key = draw(st.sampled_from(paths))
            _get(d, parent)[key] = draw(values)
        elif kind in ("sign", "scale"):
            nums = [(p, k) for p, k in paths if isinstance(_get(d, p)[k], (int, float))
                    and not isinstance(_get(d, p)[k], bool)]
            if not nums:
                continue
            parent, key = draw(st.sampled_from(nums))
            c = _get(d, parent)
            if kind == "sign":
                c[key] = -c[key]
            else:
                c[key] = c[key] * draw(st.sampled_from([0, 1e-300, 1e-12, 1e-6, 0.5, 0.999999, 1.000001, 2, 1e6,
                                                        1e12, 1e300]))
        elif kind == "shuffle":
            npos = d.get("mesh", {}).get("node_positions") if isinstance(d.get("mesh"), dict) else None
            if isinstance(npos, list) and len(npos) > 2 and all(
                    isinstance(y, float) and math.isfinite(y) for y in npos):
                inner = npos[1:-1]
                how = draw(st.sampled_from(["permute", "jitter", "squeeze", "drop"]))
                if how == "permute":
                    inner = draw(st.permutations(inner))
                elif how == "jitter":
                    inner = [y + draw(st.floats(-1e-2, 1e-2)) for y in inner]
                elif how == "squeeze":
                    i = draw(st.integers(0, len(inner) - 1))
                    inner[i] = npos[i] + draw(st.sampled_from([0.0, 1e-15, 1e-9, 1e-7, 1e-3]))
                else:
                    del inner[draw(st.integers(0, len(inner) - 1))]
                d["mesh"]["node_positions"] = [npos[0]] + list(inner) + [npos[-1]]
        elif kind == "rename":
            parent, key = draw(st.sampled_from(paths))
            c = _get(d, parent)
            if isinstance(c, dict):
                new = draw(st.sampled_from(["disk1", "bearing1", "ud", "woven", "damping", "shaft", "x.y", "",
                                            key + "_", "E"]))
                c[new] = c.pop(key)
        else:  # list_op: grow, shrink or empty a list
            lists = [(p, k) for p, k in paths if isinstance(_get(d, p)[k], list)]
            if not lists:
                continue
            parent, key = draw(st.sampled_from(lists))
            lst = _get(d, parent)[key]
            op = draw(st.sampled_from(["empty", "append", "pop", "dup"]))
            if op == "empty":
                lst.clear()
            elif op == "append":
                lst.append(draw(values))
            elif op == "pop" and lst:
                lst.pop()
            elif lst:
                lst.append(copy.deepcopy(lst[-1]))
        log.append(kind)
    return d, log


@HYP
@given(mutated_docs())
def test_fuzz_mutated_document(case):
    """Randomly broken rig documents (keys deleted, unknown keys inserted, leaves replaced by values of any type:
    negative, zero, NaN, inf, huge, tiny, strings, bools, lists, tables, None, dates; signs flipped; numbers
    scaled by 1e-300..1e300; node positions permuted, jittered, squeezed or dropped; keys renamed; lists emptied
    or grown) either load into a rig whose model is finite (and round-trips), or end in a RigError naming a field
    -- never in a TypeError, KeyError, IndexError, ZeroDivisionError, OverflowError, LinAlgError... from deep inside
    the code ("every one ends in such a named error, never in a traceback")."""
    d, log = case
    _check_outcome(d, log)


@HYP
@given(st.sampled_from([p for p in _paths(DEFAULT_DOC)]), values)
@example(path=(("materials", "woven"), "E"), value=1e-300)   # found by this test: sqrt(E_l E_t) underflowed to 0
def test_fuzz_single_leaf(path, value):
    """One leaf (or table, or list element) of the default document replaced by a random value of a random type:
    a targeted complement of the mutation test that reaches every field with every kind of value."""
    d = doc()
    parent, key = path
    _get(d, parent)[key] = value
    _check_outcome(d, path)


def _corrupt(text: str, data) -> bytes:
    lines = text.encode("utf-8").split(b"\n")
    for _ in range(data.draw(st.integers(1, 4))):
        how = data.draw(st.sampled_from(["del_line", "dup_line", "swap", "byte", "insert", "truncate", "replace_eq"]))
        i = data.draw(st.integers(0, len(lines) - 1))
        if how == "del_line" and len(lines) > 1:
            del lines[i]
        elif how == "dup_line":
            lines.insert(i, lines[i])
        elif how == "swap":
            j = data.draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif how == "byte" and lines[i]:
            k = data.draw(st.integers(0, len(lines[i]) - 1))
            b = data.draw(st.integers(0, 255))
            lines[i] = lines[i][:k] + bytes([b]) + lines[i][k + 1:]
        elif how == "insert":
            k = data.draw(st.integers(0, len(lines[i])))
            s = data.draw(st.sampled_from([b"-", b"0", b"e9", b"nan", b"inf", b"\"", b"[", b"]", b"=", b"#", b".",
                                           b"x", b"\xc3", b"true", b"1e400", b"{}", b"[]", b" "]))
            lines[i] = lines[i][:k] + s + lines[i][k:]
        elif how == "truncate":
            lines = lines[:i + 1]
        elif how == "replace_eq" and b"=" in lines[i]:
            key = lines[i].split(b"=")[0]
            lines[i] = key + b"= " + data.draw(st.sampled_from([b"-1", b"0", b"nan", b"inf", b"-inf", b"\"s\"",
                                                               b"true", b"[]", b"{}", b"1e308", b"[1, \"a\"]",
                                                               b"1979-05-27", b"0x10"]))
    return b"\n".join(lines)


_FUZZ_DIR = tempfile.mkdtemp(prefix="rig_fuzz_")


@HYP
@given(st.data())
def test_fuzz_raw_toml_text(data):
    """The default rig file with random line and byte corruption (deleted, duplicated or swapped lines, flipped
    bytes -- possibly invalid UTF-8 --, inserted tokens, truncation, values replaced by other TOML literals),
    loaded from a file with load_rig: a valid rig with a finite model, or a RigError only. A RigError from
    reading/parsing names the file ('rig file ...'), any other names a field."""
    raw = _corrupt(DEFAULT_TEXT, data)
    p = Path(_FUZZ_DIR) / "rig.toml"
    p.write_bytes(raw)
    try:
        rig = load_rig(p)
    except RigError as exc:
        msg = str(exc)
        assert msg.startswith("rig file ") or names_field(msg), msg
        event("RigError (file)" if msg.startswith("rig file ") else "RigError (field)")
        return
    event("valid rig")
    assert_finite_model(rig)
