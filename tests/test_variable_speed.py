"""Variable spin speed (docs/variable_speed.md): the spin Omega(t) and its acceleration as inputs of the stepper.

References: (a) the fixed-speed stepper itself (constant Omega); (b) an independent integration (scipy's LSODA,
rtol 1e-9) of the full-order equations written here from the assembled matrices (physics.md 4-6) for a run-up
through the first critical speed; (c) the quasi-static closed form q = K^-1 f of a stiff Jeffcott-like rotor at
constant acceleration from rest, where the unbalance force is m e (Omega^2 cos + Omega_dot sin) (physics.md 5.3).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rotor_model.assembly import Unbalance, assemble
from rotor_model.errors import AnalysisError
from rotor_model.sections import BeamSection
from rotor_model.solvers.stepper import Stepper

W = 2 * math.pi * 992 / 60


def jeffcott(*, EI=310.0, beta=2.4e-4, disk=(3, 2.0, 0.02, 0.012), kb=(2e5, 1.5e5), db=(150.0, 120.0),
             c_disk=0.0, md=2e-4, phase=0.3):
    """Jeffcott-like rotor: 0.6 m composite-like shaft (6 Timoshenko elements), one disk (node, m, Ip, Id), two
    anisotropic bearings at the ends, optional external damper c_disk at the disk, unbalance md at the disk."""
    sec = BeamSection(EI=EI, GS_shear=6.6e5, rhoS=0.21, rhoI=6.4e-6, beta=beta)
    node = disk[0]
    brg = [(s, n, np.diag(kb), np.diag(db)) for s, n in (("B1", 1), ("B2", 7))]
    if c_disk:
        brg.append(("CE", node, np.zeros((2, 2)), np.eye(2) * c_disk))
    return assemble(np.linspace(0, 0.6, 7), sec, disks=[disk], bearings=brg,
                    unbalances=[Unbalance(node, md, phase)], stations={"D1": node})


def unbalance_force(m, phi, sp, sd):
    """physics.md 5.3: force of each unbalance on (u, w) of its node, at rotor angle phi, speed sp, acceleration
    sd (written here, not taken from the package)."""
    f = np.zeros(m.n_dof)
    for ub in m.unbalances:
        a = phi + ub.phase
        f[m.dof(ub.node, "u")] += ub.md * (sp * sp * math.sin(a) - sd * math.cos(a))
        f[m.dof(ub.node, "w")] += ub.md * (sp * sp * math.cos(a) + sd * math.sin(a))
    return f


def weight(m):
    e_w = np.zeros(m.n_dof)
    e_w[1::4] = 1.0
    return -m.g * (m.M @ e_w)


def full_order_stiffness(m, sp, sd):
    """K_s + K_b + Omega K_i + Omega_dot P_psi_theta (physics.md 4.2 and 6.3, the L&F Omega_dot K_st term)."""
    return m.Ks + m.Kb + sp * m.Ki + sd * m.split["Ppt"]


def full_order_damping(m, sp):
    return m.Db + m.Di + sp * m.G


def inputs(sp, sd, base=None):
    return np.concatenate([np.zeros(18) if base is None else base, [sp, sd]])


def yaw(t, amp=0.05, f=30.0):
    u = np.zeros(18)
    u[15:18] = amp * math.sin(f * t), amp * f * math.cos(f * t), -amp * f * f * math.sin(f * t)
    u[9:12] = 0.02 * math.sin(20 * t), 0.02 * 20 * math.cos(20 * t), -0.02 * 400 * math.sin(20 * t)
    return u


# ---------------------------------------------------------------------------------------- (a) constant speed
@pytest.mark.parametrize("reduction", [None, 1000.0])
def test_constant_speed_equals_fixed_speed_stepper(model, reduction):
    """Reference: the fixed-speed stepper (numpy path). With Omega = speed_ref and Omega_dot = 0 the
    variable-speed terms vanish exactly, so library steps and communication steps agree to round-off (1e-12 of
    the largest state) under a rotating base, whose onboard terms use the same predictor-corrector."""
    for advance in (False, True):
        fixed = Stepper(model, W, reduction=reduction, use_kernel=False)
        var = Stepper(model, W, reduction=reduction, variable_speed=True)
        assert not var.uses_kernel
        fixed.initialize(0.0, yaw(0.0))
        var.initialize(0.0, inputs(W, 0.0, yaw(0.0)))
        for k in range(1, 120):
            if advance:
                fixed.advance(yaw(2e-3 * (k - 1)), 2e-3, 2)
                var.advance(inputs(W, 0.0, yaw(2e-3 * (k - 1))), 2e-3, 2)
            else:
                fixed.step(yaw(1e-3 * k))
                var.step(inputs(W, 0.0, yaw(1e-3 * k)))
        scale = np.abs(fixed.state.x).max()
        assert np.abs(var.state.x - fixed.state.x).max() <= 1e-12 * scale
        assert var.state.dphi == 0.0


def test_inputs_are_checked(model):
    st = Stepper(model, W, reduction=1000.0, variable_speed=True)
    with pytest.raises(AnalysisError, match="expected 20 values"):
        st.initialize(0.0, np.zeros(18))
    st.initialize(0.0, inputs(W, 0.0))
    with pytest.raises(AnalysisError, match="finite spin speed"):
        st.step(inputs(math.nan, 0.0))
    with pytest.raises(AnalysisError, match="angle0"):
        Stepper(model, W, reduction=1000.0).initialize(0.0, np.zeros(18), angle0=1.0)


# --------------------------------------------------------------------------- (b) run-up through the critical
RUN_T, RUN_W1, RUN_REF = 3.0, 2 * math.pi * 3000 / 60, 2 * math.pi * 1500 / 60


def _run_up_reference(m, ts):
    """Full-order equations integrated by LSODA (rtol 1e-9, atol 1e-14 m):
    M q'' + (D_b + D_i + Omega G) q' + (K_s + K_b + Omega K_i + Omega_dot P_psi_theta) q = W + F_u(phi, Omega,
    Omega_dot), Omega = a t, phi = a t^2 / 2."""
    a = RUN_W1 / RUN_T
    n = m.n_dof
    Minv = np.linalg.inv(m.M)
    Wt = weight(m)

    def jac(t, x):
        sp = a * t
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -Minv @ full_order_stiffness(m, sp, a)
        J[n:, n:] = -Minv @ full_order_damping(m, sp)
        return J

    def rhs(t, x):
        sp = a * t
        f = Wt + unbalance_force(m, 0.5 * a * t * t, sp, a)
        return np.concatenate([x[n:], Minv @ (f - full_order_damping(m, sp) @ x[n:]
                                              - full_order_stiffness(m, sp, a) @ x[:n])])
    x0 = np.concatenate([np.linalg.solve(full_order_stiffness(m, 0.0, a), Wt), np.zeros(n)])
    sol = solve_ivp(rhs, (0.0, ts[-1]), x0, method="LSODA", jac=jac, t_eval=ts, rtol=1e-9, atol=1e-14)
    assert sol.success
    return x0, sol.y.T


def _run_up_stepper(m, h, x0, every):
    a = RUN_W1 / RUN_T
    st = Stepper(m, RUN_REF, dt=h, variable_speed=True)
    st.initialize(0.0, inputs(0.0, a), x0=x0)
    out = [st.state.x.copy()]
    n = round(RUN_T / h)
    for k in range(1, n + 1):
        st.step(inputs(a * k * h, a))
        if k % every == 0:
            out.append(st.state.x.copy())
    return np.array(out), st


def test_run_up_through_critical_speed_matches_independent_integration():
    """Run-up 0 -> 3000 rpm in 3 s (linear, Omega_dot = 104.7 rad/s^2) of a Jeffcott-like rotor whose first
    critical speeds are 175/181 rad/s (1680-1730 rpm); the stepper's reference speed is 1500 rpm, so the speed
    difference on the right-hand side reaches +-157 rad/s. Reference: LSODA at rtol 1e-9 of the full-order
    equations (above). Error = max over time of |disk (u, w) difference| / peak-to-peak of the reference.
    Measured: 1.55e-3 at h = 1 ms, 3.88e-4 at 0.5 ms, 9.73e-5 at 0.25 ms (second order, ratio 4.0): the error is
    the step's own, C h^2. The test asks for second order (each halving of h divides the error by 3 to 5) and
    2e-3 at 1 ms (the measured C h^2 with 30 % margin; the same bound as the fixed-speed moving-base target)
    and 2e-4 at 0.25 ms. Leaving a term out of the reference changes it by (measured): dOmega/dt P_psi_theta
    3.9e-4, the tangential unbalance force 1.5e-3, Omega K_i 0.22, the angle as Omega t 0.51: all above the
    0.25 ms bound, so the test sees each of them."""
    m = jeffcott()
    ts = np.arange(0, round(RUN_T / 1e-3) + 1, 4) * 1e-3
    x0, ref = _run_up_reference(m, ts)
    dofs = [m.dof(3, "u"), m.dof(3, "w")]
    ptp = np.ptp(ref[:, dofs], axis=0)
    # the response passes through resonance: peak amplitude well above the start (a real critical speed)
    amp = np.abs(ref[:, dofs[0]] - ref[0, dofs[0]])
    assert 0.35 * RUN_T < ts[np.argmax(amp)] < 0.75 * RUN_T
    errs = []
    for h in (1e-3, 5e-4, 2.5e-4):
        X, st = _run_up_stepper(m, h, x0, round(4e-3 / h))
        errs.append(float(np.max(np.abs(X[:, dofs] - ref[:, dofs]) / ptp)))
        # the rotor angle is the integral of Omega: a t^2 / 2 at the end (the Hermite rule is exact for it)
        assert st.state.dphi + RUN_REF * RUN_T == pytest.approx(0.5 * RUN_W1 * RUN_T, rel=1e-12)
    assert errs[0] < 2e-3 and errs[2] < 2e-4, errs
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0, errs


def test_run_up_in_communication_steps_matches_library_steps():
    """advance() holds Omega like a base axis (Taylor hold from Omega and Omega_dot, and the quintic
    interpolation when the step is integrated again) and integrates the angle from it; for a linear run-up both
    are exact, so communication steps of 2 ms in 2 substeps agree with library steps of 1 ms: the state at each
    communication point (integrated again) and the prediction to the next. Both runs iterate the fixed point
    on the speed-difference terms from different starts (the prediction, the step's start); with 6 corrections
    the iterates agree to 2.6e-10 of the largest state (with 1 correction 5e-5: the fixed point's own error):
    tolerance 1e-9."""
    m = jeffcott()
    a = RUN_W1 / RUN_T
    lib = Stepper(m, RUN_REF, variable_speed=True, corrections=6)
    com = Stepper(m, RUN_REF, variable_speed=True, corrections=6)
    lib.initialize(0.0, inputs(0.0, a))
    com.initialize(0.0, inputs(0.0, a))
    at = {}
    for k in range(1, 501):
        lib.step(inputs(a * k * 1e-3, a))
        at[k] = lib.state.x.copy()
        if k % 2 == 0:
            com.advance(inputs(a * (k - 2) * 1e-3, a), 2e-3, 2)
    assert np.abs(com.state.x_s - at[498]).max() <= 1e-9 * np.abs(at[498]).max()
    assert np.abs(com.state.x - lib.state.x).max() <= 1e-9 * np.abs(lib.state.x).max()
    assert com.state.dphi == pytest.approx(lib.state.dphi, rel=1e-12)
    # save/restore carries the angle
    s = com.get_state()
    com.advance(inputs(a * 0.5, a), 2e-3, 2)
    x1 = com.state.x.copy()
    com.set_state(s)
    com.advance(inputs(a * 0.5, a), 2e-3, 2)
    assert np.array_equal(com.state.x, x1)


# ------------------------------------------------------------------- (c) closed form of the Omega_dot term
def test_constant_acceleration_from_rest_follows_quasi_static_unbalance_force():
    """Stiff Jeffcott-like rotor (first mode ~1150 rad/s, external damping zeta ~0.3, no internal damping, small
    disk inertia) accelerated from rest at Omega_dot = 50 rad/s^2 for 0.1 s (Omega <= 5 rad/s). Far below the
    critical speed the response follows the force quasi-statically (M q'' + C q' + K q = F expanded in the
    force's slowness): q = K^-1 F - K^-1 C K^-1 dF/dt + O(K^-1 M K^-1 d2F/dt2), with F = W + F_u,
    F_u = m e (Omega^2 sin - Omega_dot cos, Omega^2 cos + Omega_dot sin)(phi + alpha), phi = Omega_dot t^2 / 2
    (physics.md 5.3), K including Omega_dot P_psi_theta, dF/dt written out. Starting there at rest there is no
    transient (dF/dt = 0 at Omega = 0). The damping term is 6.6e-3 of the response to m e Omega_dot (kept); the
    neglected inertia term is ~ (m/k) |d2F/dt2| / (m e Omega_dot) = 3 Omega_dot / omega_n^2 = 1.1e-4 near rest
    (measured 1.1e-4 at h = 1 ms and at 0.5 ms, so not the step's error): tolerance 5e-4. The tangential term
    m e Omega_dot is the larger part of the force here (Omega^2 <= 25 < Omega_dot = 50): dropping it gives an
    error of 1.2, a closed form with the angle Omega t instead of Omega_dot t^2 / 2 one of 0.26."""
    m = jeffcott(EI=3100.0, beta=0.0, disk=(4, 0.5, 1e-6, 5e-7), kb=(1e7, 1e7), db=(0.0, 0.0), c_disk=345.0,
                 md=1e-4, phase=0.4)
    acc, T, h = 50.0, 0.1, 1e-3
    K = full_order_stiffness(m, 0.0, acc)
    C = full_order_damping(m, 0.0)
    Wt = weight(m)
    iu, iw = m.dof(4, "u"), m.dof(4, "w")
    k_u = 1.0 / np.linalg.inv(K)[iu, iu]
    wn = math.sqrt(k_u / (0.5 + 0.21 * 0.3))
    assert 1000 < wn < 1300

    def force_rate(t):
        """d/dt F_u for Omega = acc t, phi = acc t^2 / 2 (Omega_ddot = 0)."""
        sp, ph = acc * t, 0.5 * acc * t * t + 0.4
        md = 1e-4
        f = np.zeros(m.n_dof)
        f[iu] = md * (2 * sp * acc * math.sin(ph) + sp ** 3 * math.cos(ph) + acc * sp * math.sin(ph))
        f[iw] = md * (2 * sp * acc * math.cos(ph) - sp ** 3 * math.sin(ph) + acc * sp * math.cos(ph))
        return f
    st = Stepper(m, 0.0, dt=h, variable_speed=True)
    q0 = np.linalg.solve(K, Wt + unbalance_force(m, 0.0, 0.0, acc))
    st.initialize(0.0, inputs(0.0, acc), x0=np.concatenate([q0, np.zeros(m.n_dof)]), angle0=0.0)
    err, damping_term, scale = 0.0, 0.0, 1e-4 * acc / k_u        # scale: the response to m e Omega_dot
    for k in range(1, round(T / h) + 1):
        t = k * h
        st.step(inputs(acc * t, acc))
        q_qs = np.linalg.solve(K, Wt + unbalance_force(m, 0.5 * acc * t * t, acc * t, acc))
        corr = np.linalg.solve(K, C @ np.linalg.solve(K, force_rate(t)))
        err = max(err, np.abs(st.state.x[[iu, iw]] - (q_qs - corr)[[iu, iw]]).max() / scale)
        damping_term = max(damping_term, np.abs(corr[[iu, iw]]).max() / scale)
    assert 1e-3 < damping_term < 1e-2          # the first correction matters at this tolerance
    assert err < 5e-4, err


# ------------------------------------------------------------------------------------------------- the FMU side
def test_default_interface_keeps_the_fixed_speed_and_the_option_adds_two_inputs():
    """Reference: the interface table. The default FMU's inputs are the 18 base inputs; the variable-speed table
    appends rotor_speed_in [rad/s] and rotor_accel_in [rad/s2] and keeps every other row."""
    from rotor_model.base_motion import INPUT_NAMES
    from rotor_model.interface import interface_table

    fixed, var = interface_table(), interface_table(variable_speed=True)
    assert tuple(v.name for v in fixed if v.causality == "input") == INPUT_NAMES
    ins = [(v.name, v.unit) for v in var if v.causality == "input"]
    assert ins[18:] == [("rotor_speed_in", "rad/s"), ("rotor_accel_in", "rad/s2")]
    assert [v.name for v in var if v.causality != "input"] == [v.name for v in fixed if v.causality != "input"]


def test_cosim_variable_speed_at_constant_speed_equals_the_fixed_slave():
    """Reference: the fixed-speed CosimRotor (compiled kernel where built). At rotor_speed_in = rotor_speed and
    rotor_accel_in = 0 the variable-speed slave (numpy path) gives the same outputs to round-off (1e-12 of the
    largest output); its state round trip through the binary format carries the angle and the speed's hold."""
    from rotor_model import cosim_state
    from rotor_model.cosim import CosimRotor

    a, b = CosimRotor(), CosimRotor(variable_speed=True)
    sp = a.params["rotor_speed"]
    a.initialize(0.0, yaw(0.0))
    b.initialize(0.0, inputs(sp, 0.0, yaw(0.0)))
    for k in range(60):
        a.do_step(k * 1e-3, 1e-3, yaw(k * 1e-3))
        b.do_step(k * 1e-3, 1e-3, inputs(sp, 0.0, yaw(k * 1e-3)))
    assert np.abs(a.outputs() - b.outputs()).max() <= 1e-12 * np.abs(a.outputs()).max()
    blob = cosim_state.encode_cosim_state(b.get_state())
    b.do_step(0.06, 1e-3, inputs(sp + 1.0, 40.0, yaw(0.06)))
    b.do_step(0.061, 1e-3, inputs(sp + 1.04, 40.0, yaw(0.061)))
    y = b.outputs()
    b.set_state(cosim_state.decode_cosim_state(blob))
    b.do_step(0.06, 1e-3, inputs(sp + 1.0, 40.0, yaw(0.06)))
    b.do_step(0.061, 1e-3, inputs(sp + 1.04, 40.0, yaw(0.061)))
    assert np.array_equal(b.outputs(), y)
    with pytest.raises(Exception, match="expected 20 values"):
        b.do_step(0.062, 1e-3, np.zeros(18))


@pytest.mark.slow
def test_variable_speed_fmu_run_up_through_fmpy_equals_the_library(tmp_path):
    """``build_fmu.py --variable-speed``: the FMU has the two speed inputs with units, passes fmpy's validation,
    and a run-up of the default rig (600 -> 1400 rpm in 0.4 s, the inputs given as fmpy signals, which fmpy
    interpolates linearly: exact for a linear speed) equals CosimRotor(variable_speed=True) stepped the same way
    to 1e-9 of each output's range (the FMU runs the same package; fmpy's time jitter is ~1e-16)."""
    import subprocess
    import sys
    from pathlib import Path

    import fmpy
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from rotor_model.cosim import CosimRotor
    repo = Path(__file__).resolve().parents[1]
    out = tmp_path / "VarSpeed.fmu"
    p = subprocess.run([sys.executable, str(repo / "build_fmu.py"), "--variable-speed", "--out", str(out),
                        "--package", str(repo), "--no-write-docs", "--no-simulate"], capture_output=True, text=True,
                       timeout=1200)
    assert p.returncode == 0 and out.is_file(), p.stdout + p.stderr
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["rotor_speed_in"] == "rad/s" and units["rotor_accel_in"] == "rad/s2"
    H, n = 1e-3, 401
    t = np.arange(n) * H
    w0, w1 = 2 * math.pi * 600 / 60, 2 * math.pi * 1400 / 60
    acc = (w1 - w0) / t[-1]
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    sig = np.zeros(n, dtype=[("time", float)] + [(nm, float) for nm in names])
    sig["time"] = t
    sig["rotor_speed_in"] = w0 + acc * t
    sig["rotor_accel_in"] = acc
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    r = fmpy.simulate_fmu(str(out), stop_time=t[-1], output_interval=H, input=sig, output=outs, validate=False,
                          start_values={"rotor_speed": 2 * math.pi * 1000 / 60})
    y = np.column_stack([r[o] for o in outs])[1:]
    rotor = CosimRotor(variable_speed=True)
    rotor.set_parameter("rotor_speed", 2 * math.pi * 1000 / 60)
    rotor.initialize(0.0, inputs(w0, acc))
    ref = []
    for k in range(n - 1):
        rotor.do_step(k * H, H, inputs(w0 + acc * k * H, acc))
        ref.append(rotor.outputs())
    ref = np.array(ref)
    assert np.ptp(ref[:, 0]) > 0
    err = np.max(np.abs(y - ref), axis=0) / np.maximum(np.ptp(ref, axis=0), 1e-9 * np.abs(ref).max(axis=0) + 1e-30)
    assert err.max() <= 1e-9, err
