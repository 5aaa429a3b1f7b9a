"""The compiled co-simulation step (rotor_model/_kernel.c) equals the numpy path of CosimRotor to round-off.

Same algorithm, different summation order: 1e-10 of each channel's peak-to-peak over 3000 steps of a moving
base with varying communication steps (round-off grows slowly through the recursion; measured ~1e-13).
"""
import numpy as np
import pytest

from rotor_model import signals
from rotor_model.cosim import CosimRotor
from rotor_model.kernel import advance_function


@pytest.mark.skipif(advance_function() is None, reason="no C compiler and no prebuilt kernel")
def test_compiled_step_equals_numpy_path():
    f = signals.base_motion(rz=signals.sine(0.1, 992 / 60), ry=signals.sine(0.03, 5.0),
                            x=signals.cosine_pulse(0.01, 0.2, 0.05), z=signals.sine(0.02, 3.0))
    a, b = CosimRotor(), CosimRotor()
    a.set_parameter("dt_internal", 4e-4)
    b.set_parameter("dt_internal", 4e-4)
    a.initialize(0.0, f(0.0))
    b.initialize(0.0, f(0.0))
    assert a._kernel is not None
    b._kernel = None
    b.stepper._use_kernel = False
    rng = np.random.default_rng(0)
    t, ya, yb = 0.0, [], []
    for k in range(3000):
        h = float(rng.choice([1e-3, 5e-4, 1.3e-3]))    # 1, 2 or 4 substeps
        a.do_step(t, h, f(t))
        b.do_step(t, h, f(t))
        t += h
        ya.append(a.outputs()); yb.append(b.outputs())
    ya, yb = np.array(ya), np.array(yb)
    scale = np.ptp(yb, axis=0)
    assert np.all(np.abs(ya - yb) <= 1e-10 * scale + 1e-300)
    # and the fixed base (no rotation): the linear branch of the kernel
    a2, b2 = CosimRotor(), CosimRotor()
    a2.initialize(0.0, np.zeros(18)); b2.initialize(0.0, np.zeros(18)); b2._kernel = None
    b2.stepper._use_kernel = False
    for k in range(500):
        a2.do_step(k * 1e-3, 1e-3, np.zeros(18)); b2.do_step(k * 1e-3, 1e-3, np.zeros(18))
    np.testing.assert_allclose(a2.outputs(), b2.outputs(), rtol=1e-11, atol=1e-16)


@pytest.mark.skipif(advance_function() is None, reason="no C compiler and no prebuilt kernel")
def test_library_stepper_kernel_equals_numpy(model):
    """Stepper.step in the compiled 'exact inputs' mode equals the numpy step (same algorithm, summation order
    differs): 1e-10 of peak-to-peak over 2 s of the study's Fig. 11 base motion, full-order and reduced."""
    from rotor_model.solvers.stepper import Stepper
    f = signals.base_motion(rz=signals.sine(0.1, 992 / 60), x=signals.cosine_pulse(0.01, 0.5, 0.05))
    for red in (None, 1000.0):
        a = Stepper(model, 103.88, reduction=red)
        b = Stepper(model, 103.88, reduction=red, use_kernel=False)
        assert a._use_kernel and not b._use_kernel
        a.initialize(0.0, f(0.0)); b.initialize(0.0, f(0.0))
        qa, qb = [], []
        for k in range(1, 2001):
            a.step(f(k * 1e-3)); b.step(f(k * 1e-3))
            qa.append(a.state.x[:a.r].copy()); qb.append(b.state.x[:b.r].copy())
        qa, qb = np.array(qa), np.array(qb)
        assert np.all(np.abs(qa - qb) <= 1e-10 * np.ptp(qb, axis=0) + 1e-300)
