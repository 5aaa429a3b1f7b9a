"""Model extensions of rotor_model.effects: each against a reference of a different kind than its implementation.
"""
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from rotor_model.assembly import Model, assemble, build_model
from rotor_model.effect_ops import curvature_matrices, project, rotating
from rotor_model.effects import CANDIDATE_KEY, Candidate, EffectType, effect_ids, phase_deg, register, unregister
from rotor_model.effects.bearing_nonlinearity import BearingNonlinearity, CubicBearingOp
from rotor_model.effects.breathing_crack import BreathingCrack, crack_op, open_fraction, open_fraction_series
from rotor_model.effects.disk_skew import DiskSkew, DiskSkewOp
from rotor_model.effects.stiffness_asymmetry import StiffnessAsymmetry, asymmetry_op
from rotor_model.elements import R_NODE, disk_element, shaft_element
from rotor_model.errors import RigError, check_range
from rotor_model.rig import rig_from_dict, rig_to_dict
from rotor_model.sections import BeamSection
from rotor_model.solvers.stepper import Stepper
from rotor_model.solvers.time_response import simulate

sys.path.insert(0, str(Path(__file__).parent))
from op_views import NoLocalTangent  # noqa: E402

W = 2 * math.pi * 992 / 60


def with_effects(rig, **effects):
    d = rig_to_dict(rig)
    d["effects"] = effects
    return rig_from_dict(d)


def harmonics(t, y, w, orders=(1, 2, 3)):
    """Complex amplitudes X_n of y ~ c + sum_n Re(X_n e^{i n w t}), all orders fitted jointly by least squares
    (a one-frequency fit over a non-integer number of revolutions would leak the others into it)."""
    cols = [np.ones_like(t)]
    for n in orders:
        cols += [np.cos(n * w * t), np.sin(n * w * t)]
    c = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)[0]
    return {n: complex(c[1 + 2 * k], -c[2 + 2 * k]) for k, n in enumerate(orders)}


def harmonic(t, y, w, n=1, orders=(1, 2, 3)):
    """X_n with base frequency w (joint fit of ``orders``)."""
    return harmonics(t, y, w, orders)[n]


def undamped(m):
    return dataclasses.replace(m, Db=0 * m.Db, Di=0 * m.Di, Ki=0 * m.Ki)


def test_every_effect_loads_from_the_rig_file(rig):
    """Selectable in the rig file: each type parses, joins the parameter vocabulary and round-trips."""
    r = with_effects(rig,
                     am={"type": "added_mass", "station": "D1", "mass": 0.1},
                     bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 2.0, "kxx": 1e5, "kzz": 1e5},
                     bow={"type": "shaft_bow", "amplitude": 1e-4},
                     sk={"type": "disk_skew", "disk": "disk2", "angle": 0.01},
                     asy={"type": "stiffness_asymmetry", "ratio": 0.02},
                     cr={"type": "breathing_crack", "element": 10, "depth": 0.2},
                     nl={"type": "bearing_nonlinearity", "bearing": "bearing2", "k3": 1e9},
                     mis={"type": "misalignment", "station": "B1", "force": 2.0})
    assert {e.type for e in r.effects} == {"added_mass", "base_flexibility", "shaft_bow", "disk_skew",
                                          "stiffness_asymmetry", "breathing_crack", "bearing_nonlinearity",
                                          "misalignment"}
    assert "cr.depth" in r.parameter_names() and r.with_params({"cr.depth": 0.1}).get("cr.depth") == 0.1
    assert rig_from_dict(rig_to_dict(r)).effects == r.effects
    m = build_model(r)
    assert m.n_dof == 4 * 34 + 2 and len(m.extra["effects"]) == 6
    st = Stepper(m, W, reduction=1000.0)
    st.initialize(0.0, np.zeros(18))
    for k in range(1, 51):
        st.step(np.zeros(18))
    assert np.all(np.isfinite(st.state.x))


def test_added_mass_rayleigh_quotient(rig, model):
    """Rayleigh (first-order perturbation): an added mass dm at a node lowers omega^2 of an undamped mode by
    omega^2 dm |phi_n|^2 / (phi^T M phi); for dm = 1 g (1e-3 of the disk) the exact shift matches within 1 %."""
    dm = 1e-3
    base = undamped(model)
    w2, V = sla.eigh(base.Ks + base.Kb, base.M)
    m2 = undamped(build_model(with_effects(rig, am={"type": "added_mass", "station": "D2", "mass": dm})))
    w2b = sla.eigh(m2.Ks + m2.Kb, m2.M, eigvals_only=True)
    i = base.station_dof("D2", "x"), base.station_dof("D2", "z")
    for k in range(6):
        phi = V[:, k]
        pred = -w2[k] * dm * (phi[i[0]] ** 2 + phi[i[1]] ** 2) / (phi @ base.M @ phi)
        if abs(pred) > 1e-6 * w2[k]:
            assert (w2b[k] - w2[k]) == pytest.approx(pred, rel=0.01)


def _assert_same_shaft_deflection(m1, m2, tol):
    """A unit load at D1, x then z: the shaft DOFs of model m1 (support DOFs after them) deflect as m2's."""
    for d in ("x", "z"):
        f1 = np.zeros(m1.n_dof); f1[m1.station_dof("D1", d)] = 1.0
        f2 = np.zeros(m2.n_dof); f2[m2.station_dof("D1", d)] = 1.0
        q1 = np.linalg.solve(m1.K0(0.0), f1)[:m1.n_shaft_dof]
        q2 = np.linalg.solve(m2.K0(0.0), f2)
        np.testing.assert_allclose(q1, q2, rtol=tol, atol=tol * np.max(np.abs(q2)))


def test_base_flexibility_static_series_springs(rig):
    """A flexible housing (k_s to the base) under a bearing (k) acts statically as springs in series,
    k k_s / (k + k_s): a unit load at D1 (gravity off) deflects the shaft identically (round-off, 1e-10) in the
    model with the support DOFs and in one whose bearing stiffness is the series value."""
    ks = 3e4
    r1 = with_effects(rig, bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 1.5, "kxx": ks,
                               "kzz": ks})
    k_x, k_z = rig.get("bearing2.kxx"), rig.get("bearing2.kzz")
    r2 = rig.with_params({"bearing2.kxx": k_x * ks / (k_x + ks), "bearing2.kzz": k_z * ks / (k_z + ks)})
    m1, m2 = build_model(r1), build_model(r2)
    _assert_same_shaft_deflection(m1, m2, 1e-10)
    # and it adds a support mode: one more undamped frequency below 1 kHz
    n1 = np.sum(sla.eigh(m1.Ks + m1.Kb, m1.M, eigvals_only=True) < (2 * np.pi * 1000) ** 2)
    n2 = np.sum(sla.eigh(m2.Ks + m2.Kb, m2.M, eigvals_only=True) < (2 * np.pi * 1000) ** 2)
    assert n1 == n2 + 2


def test_base_flexibility_rotated_axes_static_series_springs(rig):
    """A support with principal axes turned by 25 deg (kxx != kzz, stiffness and damping alike) in series with
    the bearing acts statically as the 2x2 series spring (K_b^-1 + K_s^-1)^-1, K_s = R diag(kxx, kzz) R^T:
    a unit load at D1 (gravity off) deflects the shaft identically (round-off, 1e-9) in the model with the support
    DOFs and in one whose bearing 2 has that full 2x2 stiffness (kxz = kzx != 0: the rotation's closed form).
    Second reference, a symmetry: axes at 90 deg with kxx and kzz swapped are the axis-aligned support."""
    from rotor_model.effects.base_flexibility import principal_axes
    kx, kz, ang = 2e4, 6e4, 25.0
    r1 = with_effects(rig, bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 1.5, "kxx": kx,
                               "kzz": kz, "dxx": 30.0, "dzz": 60.0, "angle_deg": ang})
    t = math.radians(ang)
    Ks = np.array([[kx * math.cos(t) ** 2 + kz * math.sin(t) ** 2, (kx - kz) * math.sin(t) * math.cos(t)],
                   [(kx - kz) * math.sin(t) * math.cos(t), kx * math.sin(t) ** 2 + kz * math.cos(t) ** 2]])
    np.testing.assert_allclose(principal_axes(kx, kz, ang), Ks, rtol=1e-12)
    Kb = np.diag([rig.get("bearing2.kxx"), rig.get("bearing2.kzz")])
    Ke = np.linalg.inv(np.linalg.inv(Kb) + np.linalg.inv(Ks))
    r2 = rig.with_params({"bearing2.kxx": Ke[0, 0], "bearing2.kzz": Ke[1, 1], "bearing2.kxz": Ke[0, 1],
                          "bearing2.kzx": Ke[1, 0]})
    m1, m2 = build_model(r1), build_model(r2)
    _assert_same_shaft_deflection(m1, m2, 1e-9)
    a = build_model(with_effects(rig, bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 1.5,
                                          "kxx": kz, "kzz": kx, "dxx": 60.0, "dzz": 30.0, "angle_deg": 90.0}))
    b = build_model(with_effects(rig, bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 1.5,
                                          "kxx": kx, "kzz": kz, "dxx": 30.0, "dzz": 60.0}))
    np.testing.assert_allclose(a.Kb, b.Kb, rtol=0, atol=1e-9 * np.max(np.abs(b.Kb)))
    np.testing.assert_allclose(a.Db, b.Db, rtol=0, atol=1e-9 * np.max(np.abs(b.Db)))


def test_base_flexibility_follows_a_moving_base(rig):
    """Onboard consistency of the support DOFs: with every stiffness scaled by lambda the relative deflection
    (shaft and housing) vanishes as 1/lambda under base translation and rotation (ratio 10 within 2 %)."""
    r = with_effects(rig, bf={"type": "base_flexibility", "bearing": "bearing2", "mass": 1.5, "kxx": 3e4,
                              "kzz": 3e4})
    m = build_model(dataclasses.replace(r, gravity_enabled=False))
    m = dataclasses.replace(m, unbalances=())
    w = 2 * math.pi * 3

    def base(t):
        u = np.zeros(18)
        for i, a in ((0, 0.01), (6, 0.02), (9, 0.05), (15, 0.04)):
            u[i:i + 3] = a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
        return u
    peaks = []
    for lam in (1e3, 1e4):
        ms = dataclasses.replace(m, Ks=lam * m.Ks, Kb=lam * m.Kb, Di=lam * m.Di, Ki=lam * m.Ki)
        out = simulate(ms, W, 0.4, base=base, keep_states=True)
        peaks.append(np.max(np.abs(out.states)))
    assert peaks[0] / peaks[1] == pytest.approx(10.0, rel=0.02)


def test_shaft_bow_slow_roll_runout(rig, model):
    """Slow roll (Omega = 1e-3 rad/s, gravity and unbalance off): the bowed shaft sits in its quasi-static
    equilibrium (K_s + K_b) q = K_s q_b, so the probes see the runout; time response after 30 s vs that static
    solve at the same rotor angle: 1e-2 (bearing dashpots lag by ~Omega d / k ~ 1e-3)."""
    r = with_effects(dataclasses.replace(rig, gravity_enabled=False),
                     bow={"type": "shaft_bow", "amplitude": 2e-4, "phase_deg": 30.0})
    m = dataclasses.replace(build_model(r), unbalances=())
    sp = 1e-3
    out = simulate(m, sp, 30.0, keep_states=True, output_every=30000)
    op = m.extra["effects"][0]
    qs = np.linalg.solve(m.Ks + m.Kb + sp * m.Ki, m.Ks @ op.bow(30.0, sp))
    for s in ("D1", "D2"):
        for d in ("x", "z"):
            i = m.station_dof(s, d)
            assert out.states[-1, i] == pytest.approx(qs[i], abs=1e-2 * np.max(np.abs(qs[[0, 1]])) + 1e-2 * abs(qs[i]))
    assert np.max(np.abs(qs)) > 1e-5


def test_disk_skew_closed_form():
    """Skewed rigid disk on tilt springs (one-node model, fixed base): forward tilt response of amplitude
    A = (I_d - I_p) tau Omega^2 / (k_r - (I_d - I_p) Omega^2 + i Omega c_r) (moment unbalance, forward circular
    whirl of the tilt; e.g. Genta, Dynamics of Rotating Systems, 2005). Steady 1X amplitude of theta and psi from the time response vs A: 2e-3 (FOH at
    0.2 ms)."""
    m_, Id, Ip, kr = 1.0, 0.012, 0.02, 200.0
    d = disk_element(m_, Id, Ip)
    z = np.zeros((4, 4))
    model = Model(y=np.array([0.3]), y_origin=0.0, M=d.M, G=d.G, Ks=z, Kb=np.diag([1e4, 1e4, kr, kr]),
                  Db=np.diag([2.0, 2.0, 0.5, 0.5]), Di=z, Ki=z, R=R_NODE, split=d.split, unbalances=(),
                  bearings=(), stations={"N1": 1}, sensors=(("u", 0), ("w", 1), ("theta", 2), ("psi", 3)),
                  g=9.81, gravity_enabled=False)
    tau, sp = 0.01, 50.0
    model.extra["effects"] = (DiskSkewOp(model, DiskSkew("sk", "disk1", tau, 0.0), 1, Id, Ip),)
    out = simulate(model, sp, 6.0, dt=2e-4)
    sel = out.time > 4.0
    A = (Id - Ip) * tau * sp ** 2 / (kr - (Id - Ip) * sp ** 2 + 1j * sp * 0.5)
    th = harmonic(out.time[sel], out.channels["theta"][sel], sp)
    ps = harmonic(out.time[sel], out.channels["psi"][sel], sp)
    assert abs(th) == pytest.approx(abs(A), rel=2e-3) and abs(ps) == pytest.approx(abs(A), rel=2e-3)
    assert ps == pytest.approx(1j * th, abs=2e-3 * abs(A))     # psi = -A sin: forward (spin sense) whirl of the tilt


def pinned_beam(n_el=20, EI=310.0, L=0.9):
    sec = BeamSection(EI=EI, GS_shear=np.inf, rhoS=0.2, rhoI=0.0)
    m = assemble(np.linspace(0, L, n_el + 1), sec)
    keep = [i for i in range(m.n_dof) if i not in (m.dof(1, "u"), m.dof(1, "w"), m.dof(n_el + 1, "u"),
                                                    m.dof(n_el + 1, "w"))]
    return m, sec, keep


def test_curvature_matrices_reproduce_bending_stiffness():
    """Identity: with Phi = 0 (Euler-Bernoulli) EI (B_tt + B_pp) is the element stiffness K; with shear it is the
    bending part, and K - EI (B_tt + B_pp) (the shear part) is positive semi-definite."""
    L, EI = 0.0275, 309.67
    Btt, Bpp, _ = curvature_matrices(L, 0.0)
    K = shaft_element(BeamSection(EI=EI, GS_shear=np.inf, rhoS=1.0, rhoI=0.0), L).K
    np.testing.assert_allclose(EI * (Btt + Bpp), K, rtol=1e-9, atol=1e-9 * np.max(np.abs(K)))
    sec = BeamSection(EI=EI, GS_shear=6.59e5, rhoS=1.0, rhoI=0.0)
    Btt, Bpp, _ = curvature_matrices(L, sec.shear_parameter(L))
    shear = shaft_element(sec, L).K - EI * (Btt + Bpp)
    assert np.min(np.linalg.eigvalsh(0.5 * (shear + shear.T))) > -1e-9 * np.max(np.abs(shear))


def test_stiffness_asymmetry_frozen_principal_axes():
    """At the instant phi = 0 the stiffer principal axis is vertical: pinned-pinned EB beam frequencies become
    sqrt(1 + eps) (w-plane) and sqrt(1 - eps) (u-plane) times the symmetric ones - exact for Euler-Bernoulli."""
    m, sec, keep = pinned_beam()
    eps = 0.1
    op = asymmetry_op(m, sec, StiffnessAsymmetry("a", eps, 0.0))
    K = m.Ks + op.delta_K(0.0, 0.0)
    f0 = np.sqrt(sla.eigh(m.Ks[np.ix_(keep, keep)], m.M[np.ix_(keep, keep)], eigvals_only=True)[:4:2])
    f = np.sqrt(sla.eigh(K[np.ix_(keep, keep)], m.M[np.ix_(keep, keep)], eigvals_only=True)[:4])
    np.testing.assert_allclose(f[[0, 2]], f0 * math.sqrt(1 - eps), rtol=1e-9)
    np.testing.assert_allclose(f[[1, 3]], f0 * math.sqrt(1 + eps), rtol=1e-9)


def _first_order_harmonics(m, op, speed, orders):
    """First-order perturbation: X_n = H(n Omega) F_n, F_n the n-th harmonic of -Delta K(t) q_static."""
    qs = np.linalg.solve(m.K0(speed), m.gravity_force())
    N = 64
    ts = np.arange(N) / N * 2 * np.pi / speed
    F = np.array([-op.delta_K(t, speed) @ qs for t in ts])
    out = {}
    for n in orders:
        Fn = 2.0 / N * np.sum(F * np.exp(-1j * n * speed * ts)[:, None], axis=0)
        w = n * speed
        out[n] = np.linalg.solve(m.K0(speed) - w * w * m.M + 1j * w * m.C0(speed), Fn)
    return out


@pytest.mark.parametrize("kind", ["asymmetry", "crack"])
def test_parametric_stiffness_harmonics_match_first_order_theory(rig, kind):
    """Time-varying stiffness under gravity (unbalance off): the steady 2X (and, for the breathing crack, 1X and
    3X) content of the time response equals the first-order harmonic perturbation X_n = H(n Omega) F_n within
    5 %. The neglected second-order terms are ~ eps (asymmetry, eps = 0.02) and ~ 1.1 kappa for the crack (its
    compliance is concentrated in one element: the exact harmonic-space solution of diagnosis.forward exceeds the
    first-order one by 1.1 %, 5.5 % and 11 % at kappa = 0.01, 0.05, 0.1), hence kappa = 0.01 here."""
    if kind == "asymmetry":
        r = with_effects(rig, e={"type": "stiffness_asymmetry", "ratio": 0.02, "phase_deg": 20.0})
        orders = (2,)
    else:
        r = with_effects(rig, e={"type": "breathing_crack", "element": 12, "depth": 0.01, "phase_deg": 40.0})
        orders = (1, 2, 3)
    m = dataclasses.replace(build_model(r), unbalances=())
    sp = 60.0
    out = simulate(m, sp, 14.0, dt=2.5e-4, reduction=1000.0, output_every=4)
    sel = out.time > 10.0
    pred = _first_order_harmonics(m, m.extra["effects"][0], sp, orders)
    checked = 0
    for n in orders:
        big = max(abs(pred[n][i]) for _, i in m.sensors)
        for name, i in m.sensors:
            x = harmonic(out.time[sel], out.channels[name][sel], sp, n)
            if abs(pred[n][i]) > 1e-3 * big:       # channels the harmonic reaches (not a round-off zero)
                assert x == pytest.approx(pred[n][i], abs=0.05 * abs(pred[n][i])), (n, name)
                checked += 1
    assert checked >= 2 * len(orders)


def test_crack_fully_open_reduces_the_element_stiffness():
    """Identity: a crack at the bottom of a sagging shaft (phi = 180 deg) is fully open and removes kappa EI of the
    element's w-plane bending stiffness exactly: Delta K = -kappa EI B_tt on that element."""
    m, sec, _ = pinned_beam()
    op = crack_op(m, sec, BreathingCrack("c", 5, 0.3, 180.0), +1.0)
    L = m.y[1] - m.y[0]
    Btt, _, _ = curvature_matrices(L, 0.0)
    ref = np.zeros((m.n_dof, m.n_dof))
    idx = np.arange(16, 24)
    ref[np.ix_(idx, idx)] = -0.3 * sec.EI * Btt
    np.testing.assert_allclose(op.delta_K(0.0, 1.0), ref, atol=1e-9 * np.max(np.abs(ref)))
    assert np.max(np.abs(op.delta_K(math.pi, 1.0))) < 1e-9 * np.max(np.abs(ref))   # half a turn later: closed


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_switching_open_fraction_series_against_two_quadratures(s):
    """The crack's open fraction f = (1 - b)(1 - s cos phi)/2 + b (1 - s sgn(cos phi))/2 and the closed form of
    its Fourier series (open_fraction_series), against (a) for the cosine law b = 0, a trigonometric polynomial,
    the 64-point DFT of the pointwise law (exact: round-off, 1e-15), and (b) for b = 0.4 and 1 (a jump at
    phi = +-90 deg) the midpoint rule on 2^16 points of the pointwise law, whose error for a function with a jump
    is O(1/N): within 2e-5 (measured 3e-6). Also: 0 <= f <= 1, f = 1 where the crack is in tension."""
    ph64 = 2 * np.pi * np.arange(64) / 64
    F = np.fft.fft(open_fraction(ph64, s, 0.0)) / 64
    ref = open_fraction_series(s, 0.0, 9)
    for k in range(-9, 10):
        assert abs(F[k % 64] - ref[k]) < 1e-15, k
    N = 2 ** 16
    ph = 2 * np.pi * (np.arange(N) + 0.5) / N
    for b in (0.4, 1.0):
        f = open_fraction(ph, s, b)
        assert f.min() >= 0.0 and f.max() <= 1.0
        assert open_fraction(math.pi if s > 0 else 0.0, s, b) == pytest.approx(1.0)
        ser = open_fraction_series(s, b, 9)
        for k in range(-9, 10):
            quad = np.mean(f * np.exp(-1j * k * ph))
            assert abs(quad - ser[k]) < 2e-5, (b, k)


def test_switching_crack_forward_converges_to_time_integration(rig):
    """A switching crack (b = 1, Gasch's law; depth 0.15, the size the ROSS cracks are fitted at) two ways: the
    forward model's harmonic balance on the closed-form Fourier series of the law (diagnosis.forward) against the
    time stepper, which applies the switch itself at every step (14 s at 0.1 ms, harmonics 1..8 fitted jointly
    over the last 3 s). At 70 rad/s, where 3X lies beside the 30 Hz modes. The law's harmonics fall off only
    as 1/k, so the forward model's truncation converges slowly in 3X: the harmonics above the kept ones, driven
    by the sag at first order, come back to 3X at second order. Measured (max over the probes, over the largest
    amplitude of each harmonic): 1X 4e-5, 2X 1e-3, 3X 0.106 with the diagnosis' 3 harmonics; 3X 0.032 with 12,
    0.012 with 30. Asserted: 1X, 2X within 0.5 %, 3X within 15 % at 3 harmonics, and the 3X error at 12 harmonics
    below 0.4 of that at 3 (the time integration is the limit the harmonic balance converges to). The cosine law
    at the same depth is further from the switch than those tolerances in 2X and 3X (the comparison sees the
    law)."""
    from rotor_model.diagnosis.forward import Forward, RunSpec
    sp = 70.0

    def rig_b(b):
        return with_effects(rig, e={"type": "breathing_crack", "element": 12, "depth": 0.15, "phase_deg": 40.0,
                                    "switching": b})
    m = build_model(rig_b(1.0), with_split=False)
    outs = tuple(i for _, i in m.sensors)

    def fw(b, n):
        return Forward([], [RunSpec("run", sp, outs)], harmonics=n).evaluate(
            rig_b(b), linear_unbalance=False).runs["run"].fixed[:, :3]
    m_full = build_model(rig_b(1.0))
    out = simulate(m_full, sp, 14.0, dt=1e-4, reduction=1000.0, output_every=10)
    sel = out.time > 11.0
    H = np.array([[harmonics(out.time[sel], out.channels[name][sel], sp, tuple(range(1, 9)))[n] for n in (1, 2, 3)]
                  for name, _ in m.sensors])
    scale = np.max(np.abs(H), axis=0)
    err3 = np.max(np.abs(fw(1.0, 3) - H), axis=0) / scale
    err12 = np.max(np.abs(fw(1.0, 12) - H), axis=0) / scale
    assert err3[0] <= 5e-3 and err3[1] <= 5e-3 and err3[2] <= 0.15, err3
    assert err12[2] <= 0.4 * err3[2], (err3, err12)
    cosine = np.max(np.abs(fw(0.0, 3) - H), axis=0) / scale
    assert cosine[1] > 2 * 5e-3 and cosine[2] > 2 * 0.15, cosine


def test_cubic_bearing_circular_orbit_is_exact():
    """An isotropic radial cubic spring admits exact circular orbits: m w^2 A = k A + k3 A^3. A point mass on a
    linear + cubic spring started on the circle of radius A with that speed stays on it (radius within 1e-4)
    and completes its turns at that w (phase within 2e-3 rad per turn at 0.1 ms steps)."""
    mass, k, k3, A = 1.0, 1e4, 2e9, 2e-3
    d = disk_element(mass, 1e-3, 0.0)
    z = np.zeros((4, 4))
    model = Model(y=np.array([0.0]), y_origin=0.0, M=d.M, G=d.G, Ks=z, Kb=np.diag([k, k, 1.0, 1.0]), Db=z, Di=z,
                  Ki=z, R=R_NODE, split=d.split, unbalances=(), bearings=(), stations={"N1": 1},
                  sensors=(("u", 0), ("w", 1)), g=9.81, gravity_enabled=False)
    model.extra["effects"] = (CubicBearingOp(model, BearingNonlinearity("nl", "b", k3), 1),)
    w = math.sqrt((k + k3 * A * A) / mass)
    x0 = [0.0, A, 0, 0, A * w, 0.0, 0, 0]        # u = A sin wt, w = A cos wt
    turns = 5
    T = 2 * math.pi / w * turns
    dt = T / round(T / 1e-4)
    out = simulate(model, 0.0, dt * round(T / dt), dt=dt, x0=x0, unbalance=False)
    rad = np.hypot(out.channels["u"], out.channels["w"])
    assert np.max(np.abs(rad - A)) < 1e-4 * A
    ang = math.atan2(out.channels["u"][-1], out.channels["w"][-1])
    assert abs(ang) < 2e-3 * turns
    assert k3 * A * A / k > 0.5   # strongly nonlinear: the linear frequency would be off by > 20 %


def test_cubic_bearing_static_equilibrium(rig):
    """With gravity the equilibrium solves K q + k3 |q_b|^2 q_b = W at the bearing (fixed point in the stepper):
    residual < 1e-9 of the load, and the sag at B2 is smaller than the linear one (hardening)."""
    r = with_effects(rig, nl={"type": "bearing_nonlinearity", "bearing": "bearing2", "k3": 5e9})
    m = build_model(r)
    st = Stepper(m, W)
    q = st.equilibrium(0.0, np.zeros(18))[:m.n_dof]
    ib = m.station_dof("B2", "z"), m.station_dof("B2", "x")
    F = m.gravity_force()
    res = m.K0(W) @ q - F
    res[ib[0]] += 5e9 * (q[ib[0]] ** 2 + q[ib[1]] ** 2) * q[ib[0]]
    res[ib[1]] += 5e9 * (q[ib[0]] ** 2 + q[ib[1]] ** 2) * q[ib[1]]
    assert np.max(np.abs(res)) < 1e-9 * np.max(np.abs(F))
    lin = np.linalg.solve(m.K0(W), F)
    assert abs(q[ib[0]]) < abs(lin[ib[0]])


def test_misalignment_2x_response(rig, model):
    """A 2X load fixed in the base frame: the steady 2X content of the time response equals the frequency-domain
    solution [K0 - (2 Omega)^2 M + 2 i Omega C0]^-1 F at every sensor, 5e-3 (FOH at 0.25 ms on a 33 Hz load)."""
    r = with_effects(rig, mis={"type": "misalignment", "station": "B1", "force": 3.0, "angle_deg": 30.0,
                               "phase_deg": 10.0})
    m = dataclasses.replace(build_model(r), unbalances=())
    out = simulate(m, W, 8.0, dt=2.5e-4, reduction=1000.0, output_every=4)
    sel = out.time > 6.0
    F = np.zeros(m.n_dof, complex)
    F[m.station_dof("B1", "x")] = 3.0 * math.sin(math.radians(30)) * np.exp(1j * math.radians(10))
    F[m.station_dof("B1", "z")] = 3.0 * math.cos(math.radians(30)) * np.exp(1j * math.radians(10))
    w = 2 * W
    X = np.linalg.solve(m.K0(W) - w * w * m.M + 1j * w * m.C0(W), F)
    for name, i in m.sensors:
        assert harmonic(out.time[sel], out.channels[name][sel], W, 2) == pytest.approx(X[i], abs=5e-3 * abs(X[i]))


@pytest.mark.parametrize("effect", [
    {"type": "breathing_crack", "element": 12, "depth": 0.3, "phase_deg": 40.0},
    {"type": "bearing_nonlinearity", "bearing": "bearing2", "k3": 3e9},
    {"type": "shaft_bow", "amplitude": 2e-4, "phase_deg": 60.0},
])
def test_harmonic_balance_equals_time_stepper_steady_state(rig, effect):
    """Two paths to the periodic steady state: harmonic balance (3 harmonics, AFT with the stepper's own
    right-hand side) vs a 14 s time integration at 0.25 ms, harmonics fitted over the last 3 s: 1X-3X agree to
    1 % of the 1X amplitude (FOH error ~1e-3 plus harmonics above 3X that the balance truncates)."""
    from rotor_model.solvers.harmonic import periodic_response
    m = build_model(with_effects(rig, e=effect))
    sp = 70.0
    hb = periodic_response(m, sp, harmonics=3)
    out = simulate(m, sp, 14.0, dt=2.5e-4, reduction=1000.0, output_every=4)
    sel = out.time > 11.0
    for name, _ in m.sensors:
        a1 = abs(hb.at_sensors[name][1])
        for n in (1, 2, 3):
            x = harmonic(out.time[sel], out.channels[name][sel], sp, n)
            assert x == pytest.approx(hb.at_sensors[name][n], abs=0.01 * a1), (name, n)


def test_cubic_bearing_frozen_at_rest_equals_the_tangent_linear_bearing(rig):
    """Closed form: a cubic radial spring k3 (u^2 + w^2)(u, w) linearised about the static sag (0, w_s) has the
    tangent stiffness k3 w_s^2 horizontally and 3 k3 w_s^2 vertically. The FRF at rest of the cubic rig (frozen by
    effect_ops.frozen_stiffness) equals that of the linear rig with those stiffnesses added to the bearing, to
    1e-9 of the peak (round-off of two direct solves); the sag comes from effect_ops.rest_equilibrium and is
    checked against the stepper's own static equilibrium (Newton with a finite-difference Jacobian), to 1e-9."""
    from rotor_model.effect_ops import rest_equilibrium
    from rotor_model.solvers.frequency import frf
    from rotor_model.solvers.stepper import Stepper
    k3 = 2e9
    r = with_effects(rig, e={"type": "bearing_nonlinearity", "bearing": "bearing2", "k3": k3})
    m = build_model(r)
    q = rest_equilibrium(m)
    st = Stepper(m, 0.0, reduction=None, unbalance=False)
    z = st.equilibrium(0.0, np.zeros(18))[:m.n_dof]
    assert np.max(np.abs(q - z)) <= 1e-9 * np.max(np.abs(q))
    node = dict((b.key, b.node) for b in r.bearings)["bearing2"]
    us, ws = q[m.dof(node, "u")], q[m.dof(node, "w")]
    assert abs(us) < 1e-12 and ws < 0
    lin = r.with_params({"bearing2.kxx": r.get("bearing2.kxx") + k3 * ws ** 2,
                         "bearing2.kzz": r.get("bearing2.kzz") + 3 * k3 * ws ** 2})
    lin = with_effects(lin)                       # the same rig without the effect
    f = np.linspace(1.0, 120.0, 240)
    for d in ("x", "z"):
        a = frf(m, 0.0, f, ("D2", d)).responses
        b = frf(build_model(lin), 0.0, f, ("D2", d)).responses
        peak = max(np.max(np.abs(v)) for v in b.values())
        for k in a:
            assert np.max(np.abs(a[k] - b[k])) <= 1e-9 * peak, (d, k)
    # the frozen stiffness matters: 3 k3 w_s^2 is a sizeable part of the bearing's kzz
    assert 3 * k3 * ws ** 2 > 0.05 * r.get("bearing2.kzz")


@pytest.mark.parametrize("k3z", [1e12, 1e17])
def test_rest_equilibrium_condensed_equals_the_newton_on_every_dof(rig, k3z):
    """effect_ops.rest_equilibrium solves a local nonlinearity (a cubic bearing, axis-wise, up to the 1e17 N/m^3 the
    diagnosis fits) beside a linear one (a crack frozen at rest) by static condensation on the bearing's two DOFs.
    Two references of different kinds: the Newton on every DOF with the full tangent stiffness (the same equations,
    another algorithm: agreement to 1e-10 of the sag, round-off of two factorizations of a matrix of condition
    ~1e8), and the equilibrium equation itself, K0 q + g(q) = W, whose residual must be round-off (1e-10 of the
    weight)."""
    from rotor_model.effect_ops import rest_equilibrium
    r = with_effects(rig, e={"type": "bearing_nonlinearity", "bearing": "bearing1", "k3x": 1e15, "k3z": k3z},
                     c={"type": "breathing_crack", "element": 12, "depth": 0.3, "phase_deg": 40.0})
    m = build_model(r)
    q = rest_equilibrium(m)
    ops = m.extra["effects"]
    assert any(hasattr(op, "local_stiffness") for op in ops) and any(getattr(op, "linear_at_rest", False)
                                                                     for op in ops)
    m.extra["effects"] = [NoLocalTangent(op) if hasattr(op, "local_stiffness") else op for op in ops]
    q_full = rest_equilibrium(m)
    m.extra["effects"] = ops
    assert np.max(np.abs(q - q_full)) <= 1e-10 * np.max(np.abs(q))
    W = m.gravity_force()
    res = m.K0(0.0) @ q + sum(op.restoring_force(q) for op in ops if hasattr(op, "restoring_force")) - W
    assert np.max(np.abs(res)) <= 1e-10 * np.max(np.abs(W))
    # the cubic matters at this size: the sag at the bearing differs from the linear rig's
    node = dict((b.key, b.node) for b in r.bearings)["bearing1"]
    q_lin = rest_equilibrium(build_model(with_effects(rig, c={"type": "breathing_crack", "element": 12,
                                                                 "depth": 0.3, "phase_deg": 40.0})))
    if k3z >= 1e17:
        assert abs(q[m.dof(node, "w")]) < 0.9 * abs(q_lin[m.dof(node, "w")])


def test_frf_at_speed_with_a_time_varying_effect_is_an_error(rig):
    from rotor_model.errors import AnalysisError
    from rotor_model.solvers.frequency import frf
    m = build_model(with_effects(rig, e={"type": "stiffness_asymmetry", "ratio": 0.02, "phase_deg": 0.0}))
    with pytest.raises(AnalysisError, match="speed"):
        frf(m, 50.0, [10.0, 20.0, 30.0], ("D2", "x"))


# ---- the effect registry: an effect is one module ------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ProbeLoad:
    """A throwaway effect for the registry test: a vertical load F cos(Omega t + beta) at a node."""
    key: str
    node: int
    force: float                #: [N]
    phase_deg: float = 0.0
    type: str = "probe_load"

    def __post_init__(self):
        check_range(f"effects.{self.key}.force", self.force, 0.0, 1e3, "N")


class ProbeLoadOp:
    def __init__(self, model, effect):
        self.v = np.zeros(model.n_dof)
        self.v[model.dof(effect.node, "w")] = effect.force
        self.beta = math.radians(effect.phase_deg)

    def prepare(self, T, speed):
        v = project(T, self.v)
        return "forcing", rotating(np.zeros_like(v), v, speed, self.beta)

    def basis_loads(self, model):
        return [self.v]

    def harmonic_load(self, speed):
        return 1, self.v * np.exp(1j * self.beta)


def _probe_candidates(rig):
    return [Candidate("probe_load", {"node": n}, {CANDIDATE_KEY: {"type": "probe_load", "node": n, "force": 1.0}},
                      linear_effects=True, n_linear=2) for n in range(1, rig.n_nodes + 1)]


def _probe_report(fit):
    z = fit.coefficients.get(CANDIDATE_KEY, 0j)
    return {"force_N": float(abs(z)), "phase_deg": phase_deg(z)}


PROBE = EffectType(id="probe_load", rank=1000, summary="a test load", spec=ProbeLoad,
                   operator=lambda model, e, rig, section: ProbeLoadOp(model, e),
                   candidates=_probe_candidates, report=_probe_report,
                   fitted_table=lambda p: {"force": p["force_N"], "phase_deg": p["phase_deg"]},
                   signature="a 1X vertical load", evidence=("departure_1x",),
                   ranges={"force": (1.0, 2.0)},
                   draw=lambda ctx: ({}, {"type": "probe_load", "node": 5, "force": ctx.uniform("force")}))


@pytest.fixture
def probe_registered():
    register(PROBE)
    yield PROBE
    unregister(PROBE.id)


def test_a_registered_effect_reaches_every_stage(rig, probe_registered):
    """One registration (what one effect module does) is all the rig loader, the assembly, the stepper, the
    diagnosis (forward model, candidates, report, extended rig) and the battery need. Physics reference: the steady
    1X of the time response to the load equals the frequency-domain solution [K0 - Omega^2 M + i Omega C0]^-1 F
    (5e-3: FOH at 0.25 ms, as for the misalignment), and the diagnosis' forward model equals it to 1e-6 (Ritz
    basis with the load's static correction)."""
    from rotor_model.diagnosis import engine, job
    from rotor_model.diagnosis.battery import draw_case, truth_rig
    from rotor_model.diagnosis.candidates import candidates
    from rotor_model.diagnosis.extended import effect_parameters, extended_rig
    from rotor_model.diagnosis.forward import Forward, RunSpec
    r = with_effects(rig, pl={"type": "probe_load", "station": "D1", "force": 2.0, "phase_deg": 30.0})
    assert r.effects == (ProbeLoad("pl", r.station_node("D1"), 2.0, 30.0),)
    assert "pl.force" in r.parameter_names() and r.with_params({"pl.force": 1.5}).get("pl.force") == 1.5
    assert rig_from_dict(rig_to_dict(r)).effects == r.effects
    with pytest.raises(RigError, match="pl.force"):
        with_effects(rig, pl={"type": "probe_load", "station": "D1", "force": -1.0})
    m = dataclasses.replace(build_model(r), unbalances=())
    (op,) = m.extra["effects"]
    assert isinstance(op, ProbeLoadOp) and op.key == "pl"
    F = op.v * np.exp(1j * op.beta)
    X = np.linalg.solve(m.K0(W) - W * W * m.M + 1j * W * m.C0(W), F)
    out = simulate(m, W, 8.0, dt=2.5e-4, reduction=1000.0, output_every=4)
    sel = out.time > 6.0
    for name, i in m.sensors:
        assert harmonic(out.time[sel], out.channels[name][sel], W, 1) == pytest.approx(X[i], abs=5e-3 * abs(X[i]))
    outs = tuple(i for _, i in m.sensors)
    fw = Forward([], [RunSpec("run", W, outs)])
    Y0 = fw.evaluate(rig, linear_unbalance=False).runs["run"].fixed[:, 0]
    Y = fw.evaluate(r, linear_unbalance=False).runs["run"].fixed[:, 0]
    np.testing.assert_allclose(Y - Y0, X[list(outs)], atol=1e-6 * np.max(np.abs(X[list(outs)])))
    # diagnosis: searched, its candidates, its report fields and its extended rig
    assert "probe_load" in engine.EFFECTS and "probe_load" in job.effect_ids()
    cands = candidates(rig, "probe_load")
    assert len(cands) == rig.n_nodes and cands[4].label == "probe_load (node 5)"
    fit = engine.Fit("probe", "probe_load", cands[4], {}, {CANDIDATE_KEY: 3.0j}, {}, 2)
    p = effect_parameters(fit, rig)
    assert p["location"]["node"] == 5 and p["force_N"] == pytest.approx(3.0) and p["phase_deg"] == 90.0
    ext = {e.key: e for e in extended_rig(fit, rig).effects}[CANDIDATE_KEY]
    assert ext == ProbeLoad(CANDIDATE_KEY, 5, 3.0, 90.0)
    # battery
    case = draw_case("probe_load", np.random.default_rng(1), rig)
    assert 1.0 <= case["effect_table"]["force"] <= 2.0
    assert truth_rig(rig, case, factor=1).effects[0].type == "probe_load"


def test_the_registry_checks_what_it_is_given(rig):
    """Unregistered ids are refused by name; a second effect of the same id, a spec whose type is not its id and
    a searched effect without candidate forms are refused at registration."""
    with pytest.raises(RigError, match="probe_load"):
        with_effects(rig, pl={"type": "probe_load", "node": 3, "force": 1.0})
    assert "probe_load" not in effect_ids()
    with pytest.raises(ValueError, match="already registered"):
        register(dataclasses.replace(PROBE, id="misalignment", spec=None))
    with pytest.raises(ValueError, match="type"):
        dataclasses.replace(PROBE, id="other_load")
    with pytest.raises(ValueError, match="candidates"):
        dataclasses.replace(PROBE, candidates=None)
    assert effect_ids()[:2] == ("none", "parameter_drift") and len(effect_ids()) == 11
