"""FMU state get/set/serialize, fmi2Reset, several instances, and a lifecycle soak."""
from __future__ import annotations

import gc

import numpy as np
import pytest

from test_fmu_common import Slave, cosim, input_history, run_in_process, scale_of, vr

pytestmark = pytest.mark.slow

H = 1e-3


def _tunable():
    """A tunable Real parameter from the interface table and a second valid value for it."""
    for v in cosim.interface_table():
        if v.causality == "parameter" and v.variability == "tunable" and v.type == "Real":
            lo = v.min if v.min is not None else -abs(v.start) - 1.0
            hi = v.max if v.max is not None else abs(v.start) + 1.0
            new = v.start * 0.5 if v.start != 0 and lo <= v.start * 0.5 <= hi else (lo + hi) / 2
            return v.name, new
    pytest.skip("the interface table has no tunable Real parameter")


def test_state_save_restore_is_bit_identical():
    """Reference: the first pass of the same instance from t1 to t2. Restoring the state saved at t1
    and redoing the same steps must reproduce it bit for bit (exact equality): the state holds the
    whole solver state, and the stepper is deterministic."""
    u = input_history(400, H)
    s = Slave().start(0.0, u[0])
    try:
        s.run(u[:150], H)
        state = s.fmu.getFMUstate()
        first = s.run(u[150:], H, k0=150)
        s.fmu.setFMUstate(state)
        second = s.run(u[150:], H, k0=150)
        s.fmu.setFMUstate(state)  # a state can be restored more than once
        third = s.run(u[150:], H, k0=150)
        s.fmu.freeFMUstate(state)
    finally:
        s.close()
    np.testing.assert_array_equal(second, first)
    np.testing.assert_array_equal(third, first)


def test_tunable_parameter_is_part_of_the_state():
    """Reference: a run where a tunable parameter is changed after t1. Restoring the state saved at
    t1, before the change, must give back the t1 value: exact equality of the getter and of the
    continuation with the first run at the original value."""
    name, new = _tunable()
    u = input_history(200, H)
    s = Slave().start(0.0, u[0])
    try:
        s.run(u[:100], H)
        state = s.fmu.getFMUstate()
        value = s.fmu.getReal([vr(name)])[0]
        first = s.run(u[100:], H, k0=100)
        s.fmu.setFMUstate(state)
        s.set(name, new)
        changed = s.run(u[100:150], H, k0=100)
        s.fmu.setFMUstate(state)
        assert s.fmu.getReal([vr(name)])[0] == value
        assert not np.array_equal(changed, first[:50])  # the change mattered
        again = s.run(u[100:], H, k0=100)
    finally:
        s.close()
    np.testing.assert_array_equal(again, first)


def test_serialized_state_continues_identically_in_a_fresh_instance():
    """Reference: the continuation of the instance that saved the state. The serialized bytes restored
    into a fresh instance (only instantiated, setup and initialized, with different start inputs) must
    continue bit for bit (exact equality: the state format stores floats and arrays as their IEEE bits)."""
    u = input_history(300, H)
    a = Slave(name="a").start(0.0, u[0])
    try:
        a.run(u[:120], H)
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        first = a.run(u[120:], H, k0=120)
    finally:
        a.close()
    b = Slave(name="b").start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        second = b.run(u[120:], H, k0=120)
    finally:
        b.close()
    assert isinstance(blob, (bytes, bytearray)) and bytes(blob[:8]) == b"ORSTATE\0"
    np.testing.assert_array_equal(second, first)
    assert not b.errors(), b.errors()


def _bad_blobs(blob: bytes) -> dict:
    import hashlib
    import struct

    def resign(b):
        return b[:-32] + hashlib.sha256(b[:-32]).digest()

    return {"garbage": b"garbage" * 10, "pickle": __import__("pickle").dumps({"rotor": 1}),
            "truncated": blob[:-7], "extended": blob + b"\0" * 8,
            "wrong version": resign(blob[:8] + struct.pack("<H", 9) + blob[10:]),
            "wrong size": resign(blob[:24] + struct.pack("<Q", struct.unpack_from("<Q", blob, 24)[0] - 8)
                                 + blob[32:-40] + blob[-32:]),
            "flipped bit": blob[:200] + bytes([blob[200] ^ 4]) + blob[201:]}


@pytest.mark.parametrize("case", ["garbage", "pickle", "truncated", "extended", "wrong version", "wrong size",
                                  "flipped bit"])
def test_bad_state_bytes_are_an_error_and_change_nothing(case):
    """Reference: FMI 2.0 (fmi2Error for bad input) and the run of the same instance without the bad call.
    fmi2DeSerializeFMUstate of bad bytes (rotor_model.cosim_state's checks: magic, version, sizes, checksum)
    returns fmi2Error with a message saying what is wrong, never executes the bytes (a pickle is refused like
    any garbage), and the instance continues exactly as if the call had not been made."""
    from fmpy.fmi1 import FMICallException

    u = input_history(40, H)
    a = Slave(name="a").start(0.0, u[0])
    ref = Slave(name="ref").start(0.0, u[0])
    try:
        a.run(u[:20], H)
        ref.run(u[:20], H)
        blob = bytes(a.fmu.serializeFMUstate(a.fmu.getFMUstate()))
        n0 = len(a.messages)
        with pytest.raises(FMICallException) as exc:
            a.fmu.deSerializeFMUstate(_bad_blobs(blob)[case])
        assert exc.value.status == 3
        msgs = [m for st, _, m in a.messages[n0:] if st == 3]
        assert msgs and all("fmi2DeSerializeFMUstate" in m and "Traceback" not in m for m in msgs), msgs
        np.testing.assert_array_equal(a.run(u[20:], H, k0=20), ref.run(u[20:], H, k0=20))
    finally:
        a.close()
        ref.close()


def test_reset_gives_a_fresh_run():
    """Reference: the first run of the instance. After fmi2Reset (pythonfmu re-creates the slave) and
    the same setup, a rerun must be bit-identical (exact), even though the first run changed a tunable
    parameter part way."""
    u = input_history(200, H)
    s = Slave().start(0.0, u[0])
    try:
        first = s.run(u, H)
        s.set(*_tunable())
        s.run(u[:10], H, k0=200)
        s.fmu.terminate()
        s.fmu.reset()
        s.start(0.0, u[0])
        second = s.run(u, H)
    finally:
        s.close()
    np.testing.assert_array_equal(second, first)


def test_two_instances_with_different_parameters_are_independent():
    """Reference: each parameter set run alone in process by the stepper (to round-off, 1e-12 of the
    output range) while the two FMU instances are stepped interleaved in one process."""
    u = input_history(300, H)
    pa = {"rotor_speed": 80.0}   # fixed or tunable: set before initialization
    pb = {"rotor_speed": 120.0}
    a = Slave(name="a").start(0.0, u[0], pa)
    b = Slave(name="b").start(0.0, u[0], pb)
    ya, yb = [], []
    try:
        for k in range(len(u)):
            ya.append(a.run(u[k:k + 1], H, k0=k)[0])
            yb.append(b.run(u[k:k + 1], H, k0=k)[0])
    finally:
        a.close()
        b.close()
    ra, rb = run_in_process(u, H, params=pa), run_in_process(u, H, params=pb)
    np.testing.assert_allclose(np.array(ya), ra, rtol=0, atol=1e-12 * scale_of(ra).max())
    np.testing.assert_allclose(np.array(yb), rb, rtol=0, atol=1e-12 * scale_of(rb).max())
    assert np.max(np.abs(ra - rb)) > 1e3 * 1e-12 * scale_of(ra).max()  # the parameter matters


def test_errors_in_one_instance_leave_another_untouched():
    """Reference: the stepper run alone in process (1e-12 of each output's range). Instance b is stepped
    interleaved with instance a, which meanwhile takes every kind of refusal (unknown value reference, output
    write, non-finite input, fixed parameter after initialization, bad step, garbage state bytes, a diverging
    step) and is reset; b's results are those of a clean run."""
    import math

    from fmpy.fmi1 import FMICallException

    from test_fmu_common import output_vrs

    u = input_history(40, H)
    a = Slave(name="a").start(0.0, u[0])
    b = Slave(name="b").start(0.0, u[0])
    bad = [lambda: a.fmu.getReal([99999]), lambda: a.fmu.setReal([output_vrs()[0]], [1.0]),
           lambda: a.fmu.setReal([vr("base_x")], [math.nan]), lambda: a.fmu.setReal([vr("rotor_speed")], [90.0]),
           lambda: a.fmu.doStep(0.0, -H), lambda: a.fmu.deSerializeFMUstate(b"\0" * 64),
           lambda: (a.fmu.setReal([vr(n) for n in cosim.INPUT_NAMES], [1e300] * 18), a.fmu.doStep(0.0, H)),
           lambda: (a.fmu.reset(), a.start(0.0, u[0]))]
    yb = []
    try:
        for k in range(len(u)):
            try:
                bad[k % len(bad)]()
            except FMICallException as exc:
                assert exc.status in (2, 3)
            yb.append(b.run(u[k:k + 1], H, k0=k)[0])
    finally:
        a.close()
        b.close()
    ref = run_in_process(u, H)
    err = np.max(np.abs(np.array(yb) - ref), axis=0) / scale_of(ref)
    assert err.max() <= 1e-12, err


def test_pythonfmu_workarounds_hold():
    """Reference: the process state before 50 instantiate/free cycles. pythonfmu 0.7.0's binary inserted the
    resources path into sys.path, re-executed the slave script and dropped one reference to the slave
    module's __dict__ at every fmi2Instantiate; the FMU's own binary (fmu_src/export/pyslave_fmi2.c) must do
    none of that. Exact checks: sys.path does not grow, the module dict's reference count is unchanged (a
    net loss crashes the host, a net gain would be a leak), and only one OnboardRotor class exists."""
    import sys

    cycle = lambda i: Slave(name=f"w{i}", logging_on=False).fmu.freeInstance()  # noqa: E731
    cycle(0)
    mod = sys.modules.get("onboard_rotor_fmu")
    assert mod is not None, "the in-process FMU did not import its slave module as onboard_rotor_fmu"
    gc.collect()
    n_path, n_ref = len(sys.path), sys.getrefcount(mod.__dict__)
    for i in range(50):
        cycle(i)
    gc.collect()
    n_ref_after = sys.getrefcount(mod.__dict__)  # outside the assert: pytest's rewriting holds a reference
    assert len(sys.path) == n_path
    assert n_ref_after == n_ref
    assert sum(1 for o in gc.get_objects() if isinstance(o, type) and o.__name__ == "OnboardRotor") == 1


def test_state_with_wrong_array_sizes_is_refused():
    """Reference: the solver state's array sizes of this model. A state whose checksum is right but whose solver
    arrays have other sizes (crafted with rotor_model.cosim_state, as anyone can) is refused with fmi2Error and
    the run continues exactly as without the call."""
    import numpy as np_

    from fmpy.fmi1 import FMICallException

    import sys

    from rotor_model import cosim_state

    u = input_history(30, H)
    a = Slave(name="a").start(0.0, u[0])
    slave_mod = sys.modules["onboard_rotor_fmu"]    # the FMU's own slave module, imported by the in-process FMU
    ref = Slave(name="ref").start(0.0, u[0])
    try:
        a.run(u[:10], H)
        ref.run(u[:10], H)
        blob = bytes(a.fmu.serializeFMUstate(a.fmu.getFMUstate()))
        tree = cosim_state.decode(blob, slave_mod.STATE_KIND)
        st = tree["rotor"]["stepper"]
        st.x = np_.zeros(st.x.size + 2)
        crafted = cosim_state.encode(tree, slave_mod.STATE_KIND)
        state = a.fmu.deSerializeFMUstate(crafted)
        with pytest.raises(FMICallException) as exc:
            a.fmu.setFMUstate(state)
        assert exc.value.status == 3 and "array sizes" in a.errors()[-1]
        np.testing.assert_array_equal(a.run(u[10:], H, k0=10), ref.run(u[10:], H, k0=10))
    finally:
        a.close()
        ref.close()
