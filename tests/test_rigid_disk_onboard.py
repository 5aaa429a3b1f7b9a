"""The linear onboard model (library operators and stepper) against an exact nonlinear rigid-body simulation.

Reference: ``exact_rigid_disk.py`` - Newton-Euler with quaternions in the inertial frame, written independently
of the library (it imports nothing from rotor_model), spin held by an ideal drive constraint on the L&F spin
angle (physics.md 6.2: the relative spin is imposed by the motor). Benchmark of physics.md 8.3: rigid disk
m = 1 kg, I_d = 0.012, I_p = 0.02 kg m^2 at y = 0.3 m from O_s on springs k = 1e4 N/m, tilt k_r = 200 N m/rad,
light damping, Omega = 50 rad/s, gravity. Tolerances (physics.md 8.7 item 6): translations 1e-5 relative, tilts
1 % at ~0.02 rad tilt (the residual is the rotor's own geometric nonlinearity, O(tilt^2)).
"""
import numpy as np
import pytest

import exact_rigid_disk as ex
from rotor_model.assembly import Model
from rotor_model.elements import R_NODE, disk_element
from rotor_model.solvers.time_response import simulate

P = dict(ex.BENCH_PARAMS)
DT = 1e-4   # linear model step: its own discretisation error (~1e-7 relative) stays far below the tolerances


def linear_disk_model(p=P):
    """One-node 'rotor': the rigid disk at y_d on translational and tilt springs, built from library blocks."""
    d = disk_element(p["m"], p["I_d"], p["I_p"])
    z = np.zeros((4, 4))
    Kb = np.diag([p["k"], p["k"], p["k_r"], p["k_r"]])
    Db = np.diag([p["c"], p["c"], p["c_r"], p["c_r"]])
    return Model(y=np.array([p["y_d"]]), y_origin=0.0, M=d.M, G=d.G, Ks=z, Kb=Kb, Db=Db, Di=z, Ki=z, R=R_NODE,
                 split=d.split, unbalances=(), bearings=(), stations={"N1": 1},
                 sensors=(("u", 0), ("w", 1), ("theta", 2), ("psi", 3)), g=p["g"], gravity_enabled=True)


def to_inputs(base):
    """Oracle base (r, angles = (psi_s, theta_s, phi_s) and derivatives) -> the library's 18 inputs."""
    def u(t):
        s = base(t)
        v = np.zeros(18)
        for i in range(3):
            v[3 * i:3 * i + 3] = s["r"][i], s["r_dot"][i], s["r_ddot"][i]
        for j, a in ((9, 1), (12, 2), (15, 0)):        # base_rx = theta_s, base_ry = phi_s, base_rz = psi_s
            v[j:j + 3] = s["angles"][a], s["angles_dot"][a], s["angles_ddot"][a]
        return v
    return u


def run_both(base, t_end, y0=None, p=P):
    t = np.arange(0, round(t_end / DT) + 1) * DT
    e = ex.simulate_exact(p, base, t_end, t[::10], y0=y0)
    x0 = None
    if y0 is not None:
        x0 = np.array(y0, dtype=float)
    else:   # the oracle's default start: gravity sag for the base attitude at t = 0, no tilt, no relative rates
        gs = ex.base_rotation(base(0.0)["angles"]).T @ np.array([0, 0, -p["g"]])
        x0 = np.array([p["m"] * gs[0] / p["k"], p["m"] * gs[2] / p["k"], 0, 0, 0, 0, 0, 0])
    lin = simulate(linear_disk_model(p), p["Omega"], t_end, dt=DT, base=to_inputs(base), x0=x0, output_every=10,
                   corrections=2)
    return e, lin


def deviations(e, lin):
    out = {}
    for k in ("u", "w", "theta", "psi"):
        a, b = lin.channels[k], e[k]
        scale = np.max(np.abs(b - b[0])) if k in ("u", "w") else np.max(np.abs(b))
        out[k] = (np.max(np.abs(a - b)), scale)
    return out


CASES = {
    "pitch": (ex.pitch(0.2, 15.0), 0.6),
    "yaw": (ex.yaw(0.2, 12.0), 0.6),
    "roll": (ex.roll(0.2, 10.0), 2.0),
    "mix3": (ex.combine(ex.pitch(0.2, 15.0), ex.yaw(0.2, 12.0), ex.roll(0.2, 10.0)), 1.0),
    "trans_x": (ex.translation("x", 0.02, 20.0), 2.0),
    "trans_z": (ex.translation("z", 0.01, 25.0), 2.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_linear_onboard_model_matches_exact_rigid_body(case):
    base, t_end = CASES[case]
    e, lin = run_both(base, t_end)
    for k, (dev, scale) in deviations(e, lin).items():
        if scale < 1e-9:                       # channel not excited (e.g. tilts under pure translation)
            assert dev < 1e-9, (k, dev)
        elif k in ("u", "w"):
            # the exact model's axial spring (1e8 N/m) couples in at ~1e-6 (physics.md 8.3 finding ii)
            assert dev / scale < 1e-5, (k, dev / scale)
        else:
            assert dev / scale < 1e-2, (k, dev / scale)


@pytest.mark.slow
def test_error_shrinks_as_amplitude_squared():
    """physics.md 6.3 remark (b): a wrong term linear in the tilts would make the linear-vs-exact tilt error
    shrink like the base amplitude; a correct linearisation leaves only O(amplitude^2). Scaling all base
    motions by 1/10 must cut the absolute tilt error by > 50 (ideal 100; a wrong linear term gives ~10)."""
    errs = []
    for a in (0.2, 0.02):
        base = ex.combine(ex.pitch(a, 15.0), ex.yaw(a, 12.0), ex.roll(a, 10.0))
        e, lin = run_both(base, 0.5)
        d = deviations(e, lin)
        errs.append(max(d["theta"][0], d["psi"][0]))
    assert errs[0] / errs[1] > 50, errs


def test_steady_roll_with_initial_tilt():
    """physics.md 6.3 remark (a): steady base roll (10 rad/s about the shaft axis) with a small initial rotor tilt
    (1e-3 rad) exercises the omega_y couplings (Coriolis 2 omega_y M R, spin seen as Omega + omega_y, Omega omega_y
    G R); the Cardan-form linear model matches the exact model to ~1e-6 relative. Tolerance 1e-4 of the tilt
    amplitude: O(tilt^2) = 1e-6 nonlinearity plus the linear model's own 1e-4 s discretisation."""
    y0 = [0.0, -P["m"] * P["g"] / P["k"], 1e-3, 0.0, 0, 0, 0, 0]
    e, lin = run_both(ex.roll_rate(10.0), 1.0, y0=y0)
    d = deviations(e, lin)
    for k in ("theta", "psi"):
        dev, scale = d[k]
        assert scale > 5e-4 and dev / scale < 1e-4, (k, dev / scale)
