"""The wider diagnosis forms of the effects (a collar with inertia, an elliptic 2X load pair across a coupling,
an axis-wise stiff cubic bearing, a crack shorter than its element, a fitted housing mass).

References: the time-domain operators against the time-sampled harmonic balance (``periodic_response``, an
algorithm independent of the forward model's harmonic-space solve); the part-element curvature matrices against
the whole-element ones (additivity, exact quadrature); the fits against truths written by the forward model with
1 % white noise (``effect_forms_sets``; no time integration, so that these tests stay fast). The fits are
scored by the chi^2 per data point over every record (1 = the noise; the fit leaves ~0.97 because it absorbs a
few degrees of freedom) and by the recovered parameters, each tolerance stated with its reason.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rotor_model.assembly import build_model
from rotor_model.diagnosis.battery import refine_rig, with_effect
from rotor_model.diagnosis.candidates import candidates
from rotor_model.diagnosis.engine import SCREEN_ITERATIONS, Problem
from rotor_model.diagnosis.forward import LOCAL_HARMONICS, Forward, RunSpec
from rotor_model.effect_ops import curvature_matrices
from rotor_model.effects import Candidate, Param, effect_type
from rotor_model.effects.breathing_crack import equivalent_depth
from rotor_model.errors import RigError
from rotor_model.measurements.files import read_measurement_set
from rotor_model.rig import default_rig, rig_from_dict, rig_to_dict
from rotor_model.solvers.harmonic import periodic_response
from rotor_model.units import rpm_to_rad_s

sys.path.insert(0, str(Path(__file__).parent))
from effect_forms_sets import write_forward_set  # noqa: E402

W992 = rpm_to_rad_s(992)


@pytest.fixture(scope="module")
def rig():
    return default_rig()


def _problem(tmp_path, rig, table, name):
    folder = write_forward_set(tmp_path / name, with_effect(rig, table))
    return Problem(rig, read_measurement_set(folder))


def _J(P, f):
    return f.total(P.all_ids) / sum(P.n_data.values())


def _cand(rig, effect, **loc):
    return next(c for c in candidates(rig, effect) if all(c.location.get(k) == v for k, v in loc.items())
                and "form" not in c.location)


# ---- the time-domain operators of the wider forms -------------------------------------------------------------
WIDE_TABLES = {
    "collar": {"type": "added_mass", "node": 27, "mass": 0.17, "Id": 5e-4, "Ip": 8e-4},
    "elliptic_pair": {"type": "misalignment", "node": 1, "force_x": 4.0, "phase_x_deg": 160.0, "force_z": 2.0,
                      "phase_z_deg": 90.0, "node_b": 2, "ratio_b": 0.8},
    "axis_cubic": {"type": "bearing_nonlinearity", "bearing": "bearing1", "k3x": 2e15, "k3z": 2.9e16},
    "part_crack": {"type": "breathing_crack", "element": 15, "depth": 0.75, "phase_deg": 200.0,
                   "position": 0.3, "length": 0.4},
    "rigid_pair": {"type": "misalignment", "node": 1, "force_1x": 3.0, "phase_1x_deg": 40.0, "node_b": 2,
                   "ratio_b": 1.0},
    "rigid_and_2x": {"type": "misalignment", "node": 3, "force_1x": 2.0, "phase_1x_deg": 300.0, "force_x": 1.0,
                     "phase_x_deg": 20.0},
}


@pytest.mark.parametrize("form", sorted(WIDE_TABLES))
def test_wide_forms_forward_equals_time_sampled_harmonic_balance(rig, form):
    """1X..3X of the forward model (harmonic space) equal periodic_response's, which samples the operators'
    time-domain terms (prepare) over a revolution and projects them (a different algorithm), at the forward
    model's own harmonic truncation (4; 8 for the condensed cubic: LOCAL_HARMONICS), within 1e-5 of the 1X
    amplitude (the narrow forms' tolerance in test_diagnosis; the same truncation leaves round-off and the
    Newton tolerance). Each form but the collar and the rigid coupling's 1X load has a real 2X, so the comparison
    covers it; the rigid load with a 2X elliptic load beside it checks a table with loads of both orders."""
    r = with_effect(rig, WIDE_TABLES[form])
    m = build_model(r, with_split=False)
    outs = tuple(i for _, i in m.sensors)
    fw = Forward([], [RunSpec("run", W992, outs)])
    Y = fw.evaluate(r, linear_unbalance=False).runs["run"].fixed
    h = periodic_response(build_model(r), W992, harmonics=LOCAL_HARMONICS if form == "axis_cubic" else fw.Ns,
                          reduction=1500.0)
    Yh = np.array([h.at_sensors[n][1:4] for n, _ in m.sensors])
    scale = np.max(np.abs(Yh[:, 0]))
    assert np.max(np.abs(Y - Yh)) <= 1e-5 * scale
    if form not in ("collar", "rigid_pair"):
        assert np.max(np.abs(Yh[:, 1])) > 1e-4 * scale


def test_elliptic_load_with_equal_phases_is_the_line_load(rig):
    """F_x = F sin(a) e^{i b}, F_z = F cos(a) e^{i b} is the line load (force F, angle a, phase b): the same
    harmonic load and the same time-domain forcing (round-off)."""
    F, a, b = 3.0, 30.0, 50.0
    line = with_effect(rig, {"type": "misalignment", "node": 3, "force": F, "angle_deg": a, "phase_deg": b})
    ell = with_effect(rig, {"type": "misalignment", "node": 3, "force_x": F * math.sin(math.radians(a)),
                            "phase_x_deg": b, "force_z": F * math.cos(math.radians(a)), "phase_z_deg": b})
    ops = [build_model(x, with_split=False).extra["effects"][0] for x in (line, ell)]
    assert np.allclose(ops[0].harmonic_load(W992)[1], ops[1].harmonic_load(W992)[1], atol=1e-12)
    f0, f1 = (op.prepare(None, W992)[1] for op in ops)
    for t in (0.0, 0.013, 0.1):
        assert np.allclose(f0(t), f1(t), atol=1e-12)


def test_pair_load_is_minus_ratio_times_the_load_at_the_partner_node(rig):
    r = with_effect(rig, WIDE_TABLES["elliptic_pair"])
    m = build_model(r, with_split=False)
    V = m.extra["effects"][0].harmonic_load(W992)[1]
    for d in ("u", "w"):
        assert V[m.dof(2, d)] == pytest.approx(-0.8 * V[m.dof(1, d)], rel=1e-12)
    assert abs(V[m.dof(1, "u")]) == pytest.approx(4.0) and abs(V[m.dof(1, "w")]) == pytest.approx(2.0)


def test_axis_cubic_tangent_stiffness_is_the_derivative_of_its_force(rig):
    """Central differences of the restoring force (step 1e-9 m on 1e-4 m: truncation ~1e-10 relative)."""
    r = with_effect(rig, {"type": "bearing_nonlinearity", "bearing": "bearing1", "k3": 1e15, "k3x": 2e15,
                          "k3z": 3e16})
    m = build_model(r, with_split=False)
    op = m.extra["effects"][0]
    q = np.zeros(m.n_dof)
    q[op.iu], q[op.iw] = 1e-4, -2e-4
    Kt = op.tangent_stiffness(q)
    for i in (op.iu, op.iw):
        e = np.zeros(m.n_dof); e[i] = 1e-9
        fd = (op.restoring_force(q + e) - op.restoring_force(q - e)) / 2e-9
        assert np.allclose(fd, Kt[:, i], rtol=1e-6, atol=1e-6 * np.abs(Kt).max())
    u, w = 1e-4, -2e-4
    f = op.restoring_force(q)
    assert f[op.iu] == pytest.approx(1e15 * (u * u + w * w) * u + 2e15 * u ** 3, rel=1e-12)
    assert f[op.iw] == pytest.approx(1e15 * (u * u + w * w) * w + 3e16 * w ** 3, rel=1e-12)


def test_part_curvature_matrices_add_up_to_the_element(rig):
    """[0, a] + [a, b] + [b, 1] = the whole element (exact quadrature of quadratic integrands: round-off)."""
    L, phi = 0.027, 0.05
    whole = curvature_matrices(L, phi)
    parts = [curvature_matrices(L, phi, a, b) for a, b in ((0.0, 0.2), (0.2, 0.65), (0.65, 1.0))]
    for k in range(3):
        assert np.allclose(sum(p[k] for p in parts), whole[k], atol=1e-12 * np.abs(whole[k]).max())


def test_part_crack_of_full_length_is_the_element_crack(rig):
    a = with_effect(rig, {"type": "breathing_crack", "element": 12, "depth": 0.4, "phase_deg": 30.0})
    b = with_effect(rig, {"type": "breathing_crack", "element": 12, "depth": 0.4, "phase_deg": 30.0,
                          "position": 0.5, "length": 1.0})
    c = with_effect(rig, {"type": "breathing_crack", "element": 12, "depth": 0.4, "phase_deg": 30.0,
                          "position": 0.45, "length": 0.9})
    Sa, Sb, Sc = (build_model(x, with_split=False).extra["effects"][0].S for x in (a, b, c))
    assert np.array_equal(Sa, Sb)
    assert not np.allclose(Sa, Sc)


def test_refine_rig_maps_the_partner_node_and_a_part_crack(rig):
    r = with_effect(rig, WIDE_TABLES["elliptic_pair"], key="m")
    r = with_effect(r, {"type": "breathing_crack", "element": 15, "depth": 0.5, "position": 0.7, "length": 0.3},
                    key="c")
    f = {e.key: e for e in refine_rig(r, 2).effects}
    assert (f["m"].node, f["m"].node_b) == (1, 3)
    c = f["c"]
    assert c.element == 2 * 14 + 2 and c.length == pytest.approx(0.6) and c.position == pytest.approx(0.4)


def test_rig_file_partner_node_round_trip_and_errors(rig):
    r = with_effect(rig, {"type": "misalignment", "station": "B1", "force_x": 1.0, "station_b": "D1",
                          "ratio_b": 1.0})
    e = r.effects[0]
    assert e.node == 3 and e.node_b == dict(rig.stations())["D1"]
    assert rig_from_dict(rig_to_dict(r)).effects[0] == e
    assert "node_b" not in rig_to_dict(with_effect(rig, {"type": "misalignment", "node": 3,
                                                         "force": 1.0}))["effects"]["hidden"]
    with pytest.raises(RigError, match=r"node_b: expected an integer in \[1, 34\]"):
        with_effect(rig, {"type": "misalignment", "node": 3, "node_b": 99})
    with pytest.raises(ValueError, match="node_b: expected a node other than node 3"):
        with_effect(rig, {"type": "misalignment", "node": 3, "node_b": 3})
    with pytest.raises(RigError, match="length"):
        with_effect(rig, {"type": "breathing_crack", "element": 3, "depth": 0.3, "length": 1.5})


# ---- wide forms find the narrow truths, and wider truths the narrow forms cannot -------------------------------
def test_collar_form_fits_a_point_mass(tmp_path, rig):
    """Narrow truth (0.13 kg, no inertia, node 27): the collar form gives the mass within 1 % (1 % noise on
    2 x 4 x 320 FRF lines: the mass' standard error is ~0.1 %) and Id below 1e-5 kg m^2 (2 % of the collar of the
    next test; Ip is only gyroscopic and not checked)."""
    P = _problem(tmp_path, rig, {"type": "added_mass", "node": 27, "mass": 0.13}, "pm")
    c = _cand(rig, "added_mass", node=27)
    f = P.fit(c.label, "added_mass", c, c.params, {})
    rep = effect_type("added_mass").report(f)
    assert rep["mass_kg"] == pytest.approx(0.13, rel=0.01)
    assert rep["Id_kg_m2"] < 1e-5
    assert _J(P, f) < 1.1


def test_collar_form_recovers_a_collar_the_point_mass_cannot(tmp_path, rig):
    """Wider truth: a collar (0.17 kg, Id 5e-4, Ip 8e-4 kg m^2) at node 27, next to B2 where the modes tilt.
    The collar form: J at the noise (< 1.1), mass within 3 % and Id within 10 % (measured 0.5 % and < 1 %;
    margin for the noise draw). The point-mass form (mass only) stays far above the noise (J > 10)."""
    P = _problem(tmp_path, rig, WIDE_TABLES["collar"], "collar")
    c = _cand(rig, "added_mass", node=27)
    f = P.fit(c.label, "added_mass", c, c.params, {})
    rep = effect_type("added_mass").report(f)
    assert _J(P, f) < 1.1
    assert rep["mass_kg"] == pytest.approx(0.17, rel=0.03)
    assert rep["Id_kg_m2"] == pytest.approx(5e-4, rel=0.10)
    narrow = P.fit(c.label, "added_mass", c, c.params[:1], {"diag.Id": 0.0, "diag.Ip": 0.0})
    assert _J(P, narrow) > 10


def _line_candidate(n):
    """The former narrow misalignment form: a line load at one node, direction on a 15-deg grid."""
    return Candidate("misalignment", {"node": n},
                     {"diag": {"type": "misalignment", "node": n, "force": 1.0, "angle_deg": 0.0, "phase_deg": 0.0}},
                     (Param("diag.angle_deg", 0.0, -90.0, 270.0, log=False, grid=tuple(np.arange(0.0, 180.0, 15.0))),),
                     linear_effects=True, n_linear=2)


def test_elliptic_pair_form_fits_a_line_load(tmp_path, rig):
    """Narrow truth: a 2.5 N line load at node 1 (angle 60, phase 200 deg). The pair form: force within 3 % and
    phases of x and z equal mod 180 within 3 deg (a line load), partner ratio |ratio_b| < 0.05 (measured
    ~0.003), J at the noise."""
    P = _problem(tmp_path, rig, {"type": "misalignment", "node": 1, "force": 2.5, "angle_deg": 60.0,
                                 "phase_deg": 200.0}, "line")
    c = _cand(rig, "misalignment", node=1, node_b=2)
    f = P.fit(c.label, "misalignment", c, c.params, {})
    rep = effect_type("misalignment").report(f)
    assert _J(P, f) < 1.1
    assert rep["force_N"] == pytest.approx(2.5, rel=0.03)
    dph = (rep["phase_x_deg"] - rep["phase_z_deg"]) % 180.0
    assert min(dph, 180.0 - dph) < 3.0
    assert abs(rep["ratio_b"]) < 0.05
    assert rep["angle_deg"] % 180.0 == pytest.approx(60.0, abs=3.0)


def test_elliptic_pair_form_recovers_a_couple_the_line_load_cannot(tmp_path, rig):
    """Wider truth: an elliptic 2X pair across the coupling (node 1, 4 N x at 160 deg, 2 N z at 90 deg; node 2
    -0.8 times it). The pair form: ratio within 5 %, both components within 5 % (measured < 2 %), J at the
    noise. The former line-load form at node 1 (or at node 2) stays far above it (J > 5)."""
    P = _problem(tmp_path, rig, WIDE_TABLES["elliptic_pair"], "pair")
    c = _cand(rig, "misalignment", node=1, node_b=2)
    f = P.fit(c.label, "misalignment", c, c.params, {})
    rep = effect_type("misalignment").report(f)
    assert _J(P, f) < 1.1
    assert rep["ratio_b"] == pytest.approx(0.8, rel=0.05)
    assert rep["force_x_N"] == pytest.approx(4.0, rel=0.05)
    assert rep["force_z_N"] == pytest.approx(2.0, rel=0.05)
    for n in (1, 2):
        cl = _line_candidate(n)
        assert _J(P, P.fit(cl.label, "misalignment", cl, cl.params, {})) > 5


def test_part_crack_form_fits_a_whole_element_crack(tmp_path, rig):
    """Narrow truth: element 15 fully cracked, depth 0.4, phase 40 deg. The part form: equivalent whole-element
    depth within 5 % and phase within 2 deg (measured 3 % and 0.02 deg), J at the noise."""
    P = _problem(tmp_path, rig, {"type": "breathing_crack", "element": 15, "depth": 0.4, "phase_deg": 40.0},
                 "crack")
    c = _cand(rig, "breathing_crack", element=15)
    f = P.fit(c.label, "breathing_crack", c, c.params, {})
    rep = effect_type("breathing_crack").report(f)
    assert _J(P, f) < 1.1
    assert rep["depth"] == pytest.approx(0.4, rel=0.05)
    assert rep["phase_deg"] == pytest.approx(40.0, abs=2.0)
    assert rep["switching"] < 0.1                  # the narrow (cosine) law found by the wider form


def test_part_crack_form_recovers_a_short_deep_crack(tmp_path, rig):
    """Wider truth: a crack over 40 % of element 15 (centre at 0.3), local depth 0.75: equivalent whole-element
    loss 0.545 (series springs). The part form in element 15: J at the noise, equivalent depth within 10 %
    (measured 2 %), phase within 3 deg, and the breathing law found to be the cosine (switching share < 0.1,
    measured 0.0); three elements away (12, 18) it stays above the noise (J > 1.4 over thousands of numbers;
    measured 1.50 and 8.04 with the breathing law free, 1.77 and 8.59 with the cosine law alone).
    Not determined by four probes at 1 % noise: the position and length inside the element (a part crack and a
    shallower whole-element crack of the same equivalent loss give the same records to the noise; so does the
    crack in element 14, which shares the node 15 the crack sits next to). So the part form's gain is the size
    read as the series-spring equivalent of a deep short crack, not a finer location."""
    P = _problem(tmp_path, rig, WIDE_TABLES["part_crack"], "part")
    fits = {}
    for e in (12, 15, 18):
        c = _cand(rig, "breathing_crack", element=e)
        fits[e] = P.fit(c.label, "breathing_crack", c, c.params, {})
    f = fits[15]
    rep = effect_type("breathing_crack").report(f)
    assert _J(P, f) < 1.1
    assert rep["depth"] == pytest.approx(equivalent_depth(0.75, 0.4), rel=0.10)
    assert rep["phase_deg"] == pytest.approx(200.0, abs=3.0)
    assert rep["switching"] < 0.1
    assert min(_J(P, fits[12]), _J(P, fits[18])) > 1.4


@pytest.mark.slow
def test_axis_cubic_form_recovers_a_stiff_vertical_cubic_bearing(tmp_path, rig):
    """Wider truth: an axis-wise cubic bearing at B1 (k3z 2.9e16, k3x 2e15 N/m^3: above the former 1e15 bound).
    The axis-wise form: k3z within 10 % (measured 2 %), J at the noise. The radial form within the former bound
    1e15 stays far above the noise (J > 5); with the new bound 1e17 the radial form fits it too (the vertical
    cubic dominates), so only the bound is tested. ~25 s (condensed harmonic balance in every evaluation)."""
    P = _problem(tmp_path, rig, WIDE_TABLES["axis_cubic"], "cubic")
    cands = [c for c in candidates(rig, "bearing_nonlinearity") if c.location["bearing"] == "bearing1"]
    radial, axis = cands
    f = P.fit(axis.label, "bearing_nonlinearity", axis, axis.params, {})
    assert _J(P, f) < 1.1
    assert f.values["diag.k3z"] == pytest.approx(2.9e16, rel=0.10)
    old = (Param("diag.k3", radial.params[0].start, radial.params[0].lo, 1e15),)
    fr = P.fit(radial.label, "bearing_nonlinearity", radial, old, {})
    assert _J(P, fr) > 5


@pytest.mark.slow
def test_cubic_start_grid_reaches_a_very_stiff_vertical_cubic_bearing(tmp_path, rig):
    """Wider truth: rf_006's cubic bearing (realistic family: k3z 2.3e17, k3x 2.5e16 N/m^3 at B1, above the former
    1e17 bound; the tangent stiffness at the sag is ~20 x kzz). Reference: the truth that wrote the set (forward
    model, 1 % noise). With the bound 1e18 the axis-wise form ends at the noise (J < 1.1) with k3z
    within 10 % (measured: J 0.97, k3z 2 %); within the former bound 1e17 the same fit stays at twice the noise
    (J > 1.5; measured 1.98), so the test can fail. ~15 s (condensed harmonic balance in every evaluation)."""
    table = {"type": "bearing_nonlinearity", "bearing": "bearing1", "k3x": 2.5e16, "k3z": 2.3e17}
    P = _problem(tmp_path, rig, table, "stiff_cubic")
    axis = [c for c in candidates(rig, "bearing_nonlinearity") if c.location["bearing"] == "bearing1"][1]
    assert all(p.grid for p in axis.params) and max(p.hi for p in axis.params) >= 1e18
    f = P.fit(axis.label, "bearing_nonlinearity", axis, axis.params, {}, max_nfev=SCREEN_ITERATIONS)
    assert _J(P, f) < 1.1
    assert f.values["diag.k3z"] == pytest.approx(2.3e17, rel=0.10)
    old = [dataclasses.replace(p, hi=1e17) for p in axis.params]
    f0 = P.fit(axis.label, "bearing_nonlinearity", axis, old, {}, max_nfev=SCREEN_ITERATIONS)
    assert _J(P, f0) > 1.5


def test_base_flexibility_fits_the_housing_mass(tmp_path, rig):
    """The housing mass is a fitted parameter (start 1 kg): a 2.5 kg housing at B2 on 60/90 Hz supports
    (damping 3 %) is found with its mass within 10 % (the support modes fix k/m; the mass follows from the
    bearing-housing coupling) and J at the noise; the axes' angle of the wider form comes back within 1 deg of 0
    (the narrow, axis-aligned truth)."""
    m = 2.5
    kx, kz = m * (2 * math.pi * 60) ** 2, m * (2 * math.pi * 90) ** 2
    P = _problem(tmp_path, rig, {"type": "base_flexibility", "bearing": "bearing2", "mass": m, "kxx": kx,
                                 "kzz": kz, "dxx": 2 * 0.03 * math.sqrt(kx * m), "dzz": 2 * 0.03 * math.sqrt(kz * m)},
                 "support")
    c = _cand(rig, "base_flexibility", bearing="bearing2")
    f = P.fit(c.label, "base_flexibility", c, c.params, {})
    assert _J(P, f) < 1.1
    assert f.values["diag.mass"] == pytest.approx(m, rel=0.10)
    assert abs(f.values["diag.angle_deg"]) < 1.0            # the narrow (axis-aligned) truth: angle 0 found


@pytest.mark.parametrize("angle", [25.0, -20.0])
def test_base_flexibility_recovers_a_support_with_turned_axes(tmp_path, rig, angle):
    """Wider truth: a 1.8 kg housing at B1 on 60/110 Hz supports whose principal axes are turned by the angle
    (stiffness and damping alike; the realistic family's pedestals are turned by -30..30 deg). Reference: the
    truth that wrote the set (forward model, 1 % noise). The fitted form: J at the noise (< 1.1; measured
    0.96), the angle within 1 deg (measured 0.01) and the support frequencies within 2 % (measured 0.05 %);
    the axis-aligned form (angle held at 0) stays far above the noise (J > 50; measured 634 and 433)."""
    m = 1.8
    kx, kz = m * (2 * math.pi * 60) ** 2, m * (2 * math.pi * 110) ** 2
    P = _problem(tmp_path, rig, {"type": "base_flexibility", "bearing": "bearing1", "mass": m, "kxx": kx, "kzz": kz,
                                 "dxx": 2 * 0.03 * math.sqrt(kx * m), "dzz": 2 * 0.03 * math.sqrt(kz * m),
                                 "angle_deg": angle}, "turned")
    c = _cand(rig, "base_flexibility", bearing="bearing1")
    f = P.fit(c.label, "base_flexibility", c, c.params, {})
    rep = effect_type("base_flexibility").report(f)
    assert _J(P, f) < 1.1
    assert rep["axes_angle_deg"] == pytest.approx(angle, abs=1.0)
    assert rep["support_frequency_x_hz"] == pytest.approx(60.0, rel=0.02)
    assert rep["support_frequency_z_hz"] == pytest.approx(110.0, rel=0.02)
    fixed = {"diag.angle_deg": 0.0}
    g = P.fit(c.label, "base_flexibility", c, [p for p in c.params if p.name not in fixed], fixed)
    assert _J(P, g) > 50.0


def test_assembly_reuses_the_shaft_matrices_without_sharing_them(rig):
    """The shaft matrices are cached per mesh and section (assembly._shaft_matrices): a second assembly of the
    same rig gives the same matrices bit for bit (the same arithmetic), and a model's arrays are its own (a disk
    added to one model's mass matrix does not reach the next model; the cached arrays are copied)."""
    from rotor_model.assembly import build_model
    a = build_model(rig)
    ref = {k: getattr(a, k).copy() for k in ("M", "G", "Ks", "Di", "Ki", "R")}
    muu = a.split["Muu"].copy()
    a.M[0, 0] += 1.0
    a.split["Muu"][0, 0] += 1.0
    b = build_model(rig)
    for k, v in ref.items():
        assert np.array_equal(getattr(b, k), v), k
    assert np.array_equal(b.split["Muu"], muu)


def test_rigid_coupling_load_at_a_disk_node_is_an_unbalance_of_F_over_Omega_squared(rig):
    """Closed form: a force F1 turning with the rotor, F_x = F1 sin(Omega t + b), F_z = F1 cos(Omega t + b), is
    the load of an unbalance m d = F1 / Omega^2 at phase b. The rigid-coupling load at disk 1's node against the
    rig with disk 1's unbalance changed by that amount (the forward model's unbalance path, not the effect's):
    the runs' harmonics agree to round-off (1e-10 of the 1X)."""
    import dataclasses

    F1, b = 2.0, 70.0
    m0 = build_model(rig, with_split=False)
    node = m0.unbalances[0].node
    d0 = rig.disks[0]
    z = d0.unbalance * np.exp(1j * math.radians(d0.unbalance_phase_deg)) + F1 / W992 ** 2 * np.exp(1j * math.radians(b))
    d1 = dataclasses.replace(d0, unbalance=float(abs(z)), unbalance_phase_deg=float(np.degrees(np.angle(z)) % 360))
    r_unb = dataclasses.replace(rig, disks=(d1,) + tuple(rig.disks[1:]))
    r_mis = with_effect(rig, {"type": "misalignment", "node": node, "force_1x": F1, "phase_1x_deg": b})
    outs = tuple(i for _, i in m0.sensors)
    fw = Forward([], [RunSpec("run", W992, outs)])
    Y_mis = fw.evaluate(r_mis, linear_unbalance=False).runs["run"].fixed
    Y_unb = fw.evaluate(r_unb, linear_unbalance=False).runs["run"].fixed
    assert np.max(np.abs(Y_mis - Y_unb)) <= 1e-10 * np.max(np.abs(Y_unb[:, 0]))
    # and the load itself is 1X only
    op = build_model(r_mis, with_split=False).extra["effects"][0]
    assert [c[1] for c in op.harmonic_loads(W992)] == [1]


def test_rigid_coupling_form_recovers_a_turning_1x_couple_the_2x_forms_cannot(tmp_path, rig):
    """Truth: the rigid coupling's reaction as ROSS models it (Hussain & Redmond 2002), a 1X force turning with
    the rotor across element 1 (node 1, 3 N at 40 deg; node 2 minus it: ratio 1). The rigid form at node 1:
    force within 5 %, phase within 3 deg, ratio within 5 % (measured < 1 %), J at the noise. The elliptic 2X
    pair at the same nodes stays far above it (J > 5; measured 9.0 against 0.97): the 1X does not scale as Omega^2, which the disks'
    unbalances (fitted in both) cannot follow."""
    P = _problem(tmp_path, rig, {"type": "misalignment", "node": 1, "force_1x": 3.0, "phase_1x_deg": 40.0,
                                 "node_b": 2, "ratio_b": 1.0}, "rigid")
    c = next(c for c in candidates(rig, "misalignment") if c.location == {"node": 1, "node_b": 2, "form": "rigid"})
    f = P.fit(c.label, "misalignment", c, c.params, {})
    rep = effect_type("misalignment").report(f)
    assert rep["form"] == "rigid"
    assert _J(P, f) < 1.1
    assert rep["force_1x_N"] == pytest.approx(3.0, rel=0.05)
    assert (rep["phase_1x_deg"] - 40.0 + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=3.0)
    assert rep["ratio_b"] == pytest.approx(1.0, rel=0.05)
    c2 = _cand(rig, "misalignment", node=1, node_b=2)
    assert _J(P, P.fit(c2.label, "misalignment", c2, c2.params, {})) > 5


# ---- the crack's phase: the start grid and the twin basin ------------------------------------------------------
HALF_CRACK = {"type": "breathing_crack", "element": 12, "depth": 0.46, "phase_deg": 69.7, "position": 0.25,
              "length": 0.5}


def test_crack_phase_grid_stays_off_the_rest_switch(tmp_path, rig):
    """With a switching share b > 0 the crack's state at rest jumps where cos(phase) = 0 (open fraction
    b (1 - s sgn(cos phi)) / 2 + ...), so the FRFs at rest, and the finite-difference Jacobian, jump there: a start
    grid holding 90 or 270 deg left the trust-region fit where it started (J 141 for the truth below, the phase
    stuck at exactly 90 deg). Reference: the truth that wrote the set (forward model, 1 % white noise; own
    battery set_026's crack, half of element 12, local depth 0.46). The screening fit (its 15 iterations) from
    the grid: J at the noise (< 1.1 over ~7000 numbers), the phase within 1 deg (measured 0.0 deg), the
    equivalent whole-element depth within 10 % (series springs, 0.299)."""
    c = _cand(rig, "breathing_crack", element=12)
    grid = next(p.grid for p in c.params if p.name.endswith("phase_deg"))
    assert all(abs(math.cos(math.radians(g))) > 0.3 for g in grid)
    P = _problem(tmp_path, rig, HALF_CRACK, "half")
    f = P.fit(c.label, "breathing_crack", c, c.params, {}, max_nfev=SCREEN_ITERATIONS, train=P.all_ids)
    rep = effect_type("breathing_crack").report(f)
    assert _J(P, f) < 1.1
    assert rep["phase_deg"] == pytest.approx(69.7, abs=1.0)
    assert rep["depth"] == pytest.approx(equivalent_depth(0.46, 0.5), rel=0.10)


@pytest.mark.parametrize("mirror", [180.0, None])
def test_crack_fit_leaves_the_twin_basin_by_its_mirror(tmp_path, rig, mirror):
    """A crack at phase p and one at p + 180 deg give the same 2X (the open fraction's mean part turns with
    2 phi) and 1X/3X of opposite signs, so the fit has a twin minimum 180 deg away; the unbalance, fitted
    linearly, absorbs part of the 1X and keeps the twin deep. A grid start in the twin's basin (here forced: the
    phase grid (249.7,) only) ends there (J 3.27, depth 0.13: the set_026 failure, named stiffness asymmetry +
    crack before). With the phase's ``mirror`` the fit runs again from its end point + 180 deg and keeps the
    better end: the truth (reference: the set's truth, as above), J at the noise, the phase within 1 deg
    (measured 0.03). Without the mirror the same fit stays in the twin (J > 2): the test can fail."""
    c = _cand(rig, "breathing_crack", element=12)
    params = tuple(dataclasses.replace(p, grid=(249.7,), mirror=mirror) if p.name.endswith("phase_deg") else p
                   for p in c.params)
    P = _problem(tmp_path, rig, HALF_CRACK, "half")
    f = P.fit(c.label, "breathing_crack", c, params, {}, max_nfev=SCREEN_ITERATIONS, train=P.all_ids)
    rep = effect_type("breathing_crack").report(f)
    if mirror is None:
        assert _J(P, f) > 2.0
        assert rep["phase_deg"] == pytest.approx(249.7, abs=5.0)
    else:
        assert _J(P, f) < 1.1
        assert rep["phase_deg"] == pytest.approx(69.7, abs=1.0)
        assert rep["depth"] == pytest.approx(equivalent_depth(0.46, 0.5), rel=0.10)


def test_param_mirror_stays_inside_the_bounds():
    """Param.mirrored: v + mirror, or v - mirror when that leaves the bounds, clipped (closed form)."""
    p = Param("x.phase_deg", 0.0, -360.0, 360.0, log=False, mirror=180.0)
    assert p.mirrored(100.0) == 280.0
    assert p.mirrored(300.0) == 120.0
    assert Param("y", 0.0, 0.0, 100.0, log=False, mirror=180.0).mirrored(50.0) == 0.0


# ---- where a misalignment is looked for ----------------------------------------------------------------------
def test_misalignment_is_searched_at_the_couplings_and_bearings(rig):
    """A misalignment's loads act where shafts are joined or a bearing is out of line: with the default rig's
    motor coupling (node 1, [ASSUMED] in the rig file) and bearings (nodes 3, 28), the candidates are the
    elliptic pair with the next node and the one after it, and the rigid form with the next node, at those three
    nodes only; all of them enter the screening's coarse pass (they are not a run of consecutive nodes). A rig
    without a coupling is searched at every node as before (34 nodes x 3 forms), every 3rd in the coarse pass.
    Reference: the definition (docs/diagnosis.md, step 4)."""
    from rotor_model.diagnosis.engine import _coarse_pass
    got = sorted((c.location["node"], c.location["node_b"], c.location.get("form", "elliptic"))
                 for c in candidates(rig, "misalignment"))
    assert got == sorted([(n, n + s, "elliptic") for n in (1, 3, 28) for s in (1, 2)]
                         + [(n, n + 1, "rigid") for n in (1, 3, 28)])
    assert len(_coarse_pass(candidates(rig, "misalignment"))) == 9
    # where records that cannot tell the places apart name it: the coupling first (rank 0), the bearings after
    assert {(c.location["node"], c.rank) for c in candidates(rig, "misalignment")} == {(1, 0), (3, 1), (28, 1)}
    bare = dataclasses.replace(rig, couplings=())
    allc = candidates(bare, "misalignment")
    assert len(allc) == 3 * 34 and {c.location["node"] for c in allc} == set(range(1, 35))
    assert {c.location["node"] for c in _coarse_pass(allc)} == set(range(1, 35, 3))
    assert {c.rank for c in allc} == {0}
