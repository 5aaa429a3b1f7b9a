"""The compiled step kernel (rotor_model/_kernel.c) against the numpy path of the same algorithm, its generated
coefficient header, its struct checks and its loader.

Reference for the numerical tests: the numpy path of Stepper (same algorithm, different summation order); the
tolerance, 1e-10 of each channel's peak-to-peak over thousands of steps, leaves room for round-off growing through
the recursion (measured ~1e-13). They need the built extension (``python setup.py build_ext --inplace``).
"""
import ctypes
import platform
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from rotor_model import base_motion, kernel, signals
from rotor_model.cosim import CosimRotor
from rotor_model.solvers.stepper import Stepper

needs_kernel = pytest.mark.skipif(not kernel.available(), reason="the kernel extension is not built")


def test_generated_header_is_current():
    """The C header is the coefficient table of base_motion written out (regenerate with
    ``python -c "from rotor_model.base_motion import write_c_header; write_c_header()"``)."""
    path = Path(base_motion.__file__).with_name("_kernel_coeffs.h")
    assert path.read_text() == base_motion.c_header()


@needs_kernel
def test_compiled_step_equals_numpy_path():
    f = signals.base_motion(rz=signals.sine(0.1, 992 / 60), ry=signals.sine(0.03, 5.0),
                            x=signals.cosine_pulse(0.01, 0.2, 0.05), z=signals.sine(0.02, 3.0))
    a, b = CosimRotor(), CosimRotor()
    a.set_parameter("dt_internal", 4e-4)
    b.set_parameter("dt_internal", 4e-4)
    a.initialize(0.0, f(0.0))
    b.initialize(0.0, f(0.0))
    b.stepper.set_kernel(False)
    assert a.stepper.uses_kernel and not b.stepper.uses_kernel
    rng = np.random.default_rng(0)
    t, ya, yb = 0.0, [], []
    for _ in range(3000):
        h = float(rng.choice([1e-3, 5e-4, 1.3e-3]))    # 1, 2 or 4 substeps
        a.do_step(t, h, f(t))
        b.do_step(t, h, f(t))
        t += h
        ya.append(a.outputs()); yb.append(b.outputs())
    ya, yb = np.array(ya), np.array(yb)
    scale = np.ptp(yb, axis=0)
    assert np.all(np.abs(ya - yb) <= 1e-10 * scale + 1e-300)
    # the state measures the validity checks use
    sa, sb = a.stepper.measures(), b.stepper.measures()
    np.testing.assert_allclose(sa, sb, rtol=1e-9)
    # and the fixed base (no rotation): the linear branch of the kernel
    a2, b2 = CosimRotor(), CosimRotor()
    a2.initialize(0.0, np.zeros(18)); b2.initialize(0.0, np.zeros(18)); b2.stepper.set_kernel(False)
    for k in range(500):
        a2.do_step(k * 1e-3, 1e-3, np.zeros(18)); b2.do_step(k * 1e-3, 1e-3, np.zeros(18))
    np.testing.assert_allclose(a2.outputs(), b2.outputs(), rtol=1e-11, atol=1e-16)


@needs_kernel
def test_library_stepper_kernel_equals_numpy(model):
    """Stepper.step in the compiled 'exact inputs' mode equals the numpy step: 1e-10 of peak-to-peak over 2 s
    of the study's Fig. 11 base motion, full-order and reduced."""
    f = signals.base_motion(rz=signals.sine(0.1, 992 / 60), x=signals.cosine_pulse(0.01, 0.5, 0.05))
    for red in (None, 1000.0):
        a = Stepper(model, 103.88, reduction=red)
        b = Stepper(model, 103.88, reduction=red, use_kernel=False)
        assert a.uses_kernel and not b.uses_kernel
        a.initialize(0.0, f(0.0)); b.initialize(0.0, f(0.0))
        qa, qb = [], []
        for k in range(1, 2001):
            a.step(f(k * 1e-3)); b.step(f(k * 1e-3))
            qa.append(a.state.x[:a.r].copy()); qb.append(b.state.x[:b.r].copy())
        qa, qb = np.array(qa), np.array(qb)
        assert np.all(np.abs(qa - qb) <= 1e-10 * np.ptp(qb, axis=0) + 1e-300)
        # the whole run in one kernel call (Stepper.run, as simulate uses it)
        c = Stepper(model, 103.88, reduction=red)
        c.initialize(0.0, f(0.0))
        qc = c.run(np.array([f(k * 1e-3) for k in range(1, 2001)]))[:, :c.r]
        assert np.all(np.abs(qc - qb) <= 1e-10 * np.ptp(qb, axis=0) + 1e-300)
        assert c.time == a.time


@needs_kernel
def test_struct_sizes_are_checked():
    """Arrays of the wrong shape are refused by the binding with the field's name, and a struct with bad sizes
    by the kernel's own check (rk_check), never read out of bounds."""
    kb = kernel.KernelStep(4, speed=100.0, g=9.81, gravity=True, corrections=1)
    Z84, Q = np.zeros((8, 4)), np.zeros((8, 40))
    with pytest.raises(kernel.KernelError, match=r"Phi: expected shape \(8, 8\), got \(8, 7\)"):
        kb.set_discretization(1e-3, np.eye(8)[:, :7], Z84, Z84, Q)
    with pytest.raises(kernel.KernelError, match=r"QF: expected shape \(8, 40\), got \(8, 10\)"):
        kb.set_discretization(1e-3, np.eye(8), Z84, Z84, np.zeros((8, 10)))
    with pytest.raises(kernel.KernelError, match=r"KA: expected shape \(40, 8\)"):
        kb.set_loads(np.zeros((10, 4)), np.zeros((40, 4)))
    W = np.zeros((3, 3, 6))
    addr = kernel.weights_address(W, 3)
    with pytest.raises(kernel.KernelError, match="NULL"):
        kb.run(kernel.EXACT, 0.0, 1e-3, 1, interp_address=addr)     # no matrices set yet
    kb.set_discretization(1e-3, np.eye(8), Z84, Z84, Q)
    kb.set_loads(np.zeros((10, 4)), np.zeros((40, 8)))
    with pytest.raises(kernel.KernelError, match="mode"):
        kb.run(kernel.EXACT, 0.0, 1e-3, 2, interp_address=addr)     # the exact-input mode takes one step per call
    with pytest.raises(kernel.KernelError, match="mode"):
        kb.run(kernel.EXACT, 0.0, 1e-3, 1)             # no interior-node weights
    with pytest.raises(kernel.KernelError, match=r"weights: expected .* \(6, 3, 6\)"):
        kernel.weights_address(np.zeros((3, 3, 6)), 6)
    with pytest.raises(kernel.KernelError, match="mode"):
        kb.run(kernel.SEQUENCE, 0.0, 1e-3, 3, interp_address=addr)  # no input rows
    with pytest.raises(kernel.KernelError, match="mode"):
        kb.run(kernel.CORRECT, 0.0, 1e-3, 1, pending=True)        # no interpolation weights
    with pytest.raises(kernel.KernelError, match=r"X: expected .* \(3, 8\)"):
        kb.run_sequence(0.0, 1e-3, np.zeros((3, 18)), np.zeros((3, 7)), interp_address=addr)
    kb.s.r = 0
    with pytest.raises(kernel.KernelError, match="sizes"):
        kb.run(kernel.EXACT, 0.0, 1e-3, 1, interp_address=addr)
    kb.s.r, kb.s.abi = 4, kernel.ABI_VERSION + 1
    with pytest.raises(kernel.KernelError, match="abi"):
        kb.run(kernel.EXACT, 0.0, 1e-3, 1, interp_address=addr)
    kb.s.abi = kernel.ABI_VERSION
    kb.x[:] = 1.0
    kb.run(kernel.EXACT, 0.0, 1e-3, 1, interp_address=addr)     # Phi = I, no load: the state stays
    np.testing.assert_array_equal(kb.x, 1.0)


def _reload(monkeypatch, path):
    monkeypatch.setattr(kernel, "_library_path", lambda: path)
    monkeypatch.setattr(kernel, "_LIB", {})
    monkeypatch.delenv("ONBOARD_ROTOR_NO_KERNEL", raising=False)


def test_missing_kernel_warns_once(monkeypatch):
    _reload(monkeypatch, None)
    with pytest.warns(RuntimeWarning, match="not built.*build_ext --inplace"):
        assert kernel.library() is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kernel.library() is None and not kernel.available()


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_stale_library_is_refused(monkeypatch, tmp_path):
    """A library with another ABI version (e.g. a stray build of an older source) is not used."""
    src = tmp_path / "stale.c"
    src.write_text("int rk_abi_version(void) { return 1; }\nlong rk_struct_size(void) { return 8; }\n")
    lib = kernel.compile_kernel(tmp_path / "stale.so", src)
    _reload(monkeypatch, lib)
    with pytest.warns(RuntimeWarning, match=r"ABI 1 and struct size 8, expected ABI"):
        assert kernel.library() is None


def _moving_run(n_steps: int):
    """Outputs of a CosimRotor run with the base rotating on three axes and communication steps of 1, 2 and 4
    substeps (the kernel's HOLD and CORRECT modes, its rotating branch, the odd r of the default rig)."""
    f = signals.base_motion(rz=signals.sine(0.1, 992 / 60), ry=signals.sine(0.03, 5.0), rx=signals.sine(0.02, 7.0),
                            z=signals.sine(0.02, 3.0))
    rotor = CosimRotor()
    rotor.set_parameter("dt_internal", 4e-4)
    rotor.initialize(0.0, f(0.0))
    assert rotor.stepper.uses_kernel
    t, y = 0.0, []
    for h in np.resize([1e-3, 5e-4, 1.3e-3], n_steps):
        rotor.do_step(t, float(h), f(t))
        t += float(h)
        y.append(rotor.outputs())
    return np.array(y)


@pytest.mark.skipif(shutil.which("cc") is None or platform.machine() not in ("x86_64", "AMD64"),
                    reason="no C compiler, or not x86-64 (an FMA baseline may fuse a * b + c)")
def test_kernel_builds_agree_bitwise(monkeypatch, tmp_path):
    """The kernel's matrix products have one fixed order of operations (_kernel.c: four lanes, no fused
    multiply-add), so the vector build (with its AVX2 clone on an x86-64 host that has AVX2), the baseline-only
    build (-DRK_CLONES=) and the plain C build (-DRK_VEC=0) give bit-identical outputs: the results do not depend
    on the host's instruction set. Reference: the plain C build; tolerance: none (equal bits), since no
    operation differs between the builds (on x86-64, where neither build fuses a * b + c; with clang too when it
    is installed)."""
    builds = [("vector", ()), ("baseline", ("-DRK_CLONES=",)), ("plain", ("-DRK_VEC=0",))]
    if shutil.which("clang"):
        builds.append(("clang", ()))
    runs = {}
    for name, flags in builds:
        if name == "clang":
            monkeypatch.setenv("CC", shutil.which("clang"))
        lib = kernel.compile_kernel(tmp_path / name / "_kernel.so", flags=flags)
        _reload(monkeypatch, lib)
        runs[name] = _moving_run(300)
    assert np.ptp(runs["plain"], axis=0).min() > 0.0      # every output moves
    for name, _ in builds:
        np.testing.assert_array_equal(runs[name], runs["plain"], err_msg=name)


@needs_kernel
def test_binding_struct_matches_the_c_struct():
    lib = kernel.library()
    assert lib.rk_struct_size() == ctypes.sizeof(kernel.RkStep)
    assert lib.rk_abi_version() == kernel.ABI_VERSION
