"""Bad input and faults: every case gives the right FMI status and a log message naming the variable and
the value; the instance stays usable where FMI allows it.

pythonfmu 0.7.0 cannot return fmi2Error from fmi2SetReal/fmi2SetBoolean (a Python exception there
becomes fmi2Fatal, which makes every instance unusable). A rejected parameter value is therefore logged
with status error at set time, the previous value is kept, and the next fmi2DoStep returns fmi2Discard
(see fmu_src/onboard_rotor_fmu.py). All messages are read through fmpy with a logger callback and
logging on (debug logging), as a master would.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from test_fmu_common import Slave, cosim, input_history, run_in_process, vr

pytestmark = pytest.mark.slow

H = 1e-3
DISCARD, ERROR_STATUS, WARNING_STATUS = 2, 3, 1


def _status_of(call) -> int:
    try:
        call()
    except FMICallException as exc:
        return exc.status
    return 0


def _real_params(variability):
    return [v for v in cosim.interface_table()
            if v.causality == "parameter" and v.type == "Real" and v.variability == variability]


def _new_messages(s, since):
    return s.messages[since:]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", ["base_x", "base_rz_ddot"])
def test_non_finite_input_discards_step_and_names_input(name, bad):
    """Reference: FMI 2.0 fmi2DoStep semantics (fmi2Discard: the step was not done) and the clean run of
    the in-process stepper. The step with a non-finite input returns fmi2Discard with an error message
    naming the input and the value; after a finite value is set again, redoing the step from the same
    time succeeds and the run equals the clean run to round-off (1e-12 of the output range), i.e. the
    discarded step left no trace in the state."""
    u = input_history(20, H)
    s = Slave().start(0.0, u[0])
    try:
        s.run(u[:10], H)
        n0 = len(s.messages)
        bad_u = u[10].copy()
        bad_u[cosim.INPUT_NAMES.index(name)] = bad
        s.fmu.setReal([vr(n) for n in cosim.INPUT_NAMES], bad_u.tolist())
        assert _status_of(lambda: s.fmu.doStep(10 * H, H)) == DISCARD
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any(name in m and repr(bad).lstrip("-") in m.lower() for m in msgs), msgs
        rest = s.run(u[10:], H, k0=10)
    finally:
        s.close()
    ref = run_in_process(u, H)[10:]
    np.testing.assert_allclose(rest, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_bad_step_size_discards_and_names_value(h):
    """Reference: FMI 2.0 (communicationStepSize must be > 0). Status fmi2Discard, an error message
    naming the step size and the value; a following valid step succeeds (status only)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        n0 = len(s.messages)
        assert _status_of(lambda: s.fmu.doStep(0.0, h)) == DISCARD
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any(("h = " in m or "step" in m) and repr(h) in m for m in msgs), msgs
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


def test_wrong_communication_point_discards():
    """Reference: the stepper's time, which must match currentCommunicationPoint (tolerance in cosim).
    A step from t = 0.5 s when the model is at 0 s returns fmi2Discard with a message giving both times."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        n0 = len(s.messages)
        assert _status_of(lambda: s.fmu.doStep(0.5, H)) == DISCARD
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any("0.5" in m for m in msgs), msgs
    finally:
        s.close()


def _out_of_range_value(v):
    if v.max is not None:
        return v.max * 10 + 1.0 if v.max > 0 else v.max - 1.0
    if v.min is not None:
        return v.min * 10 - 1.0 if v.min < 0 else -1.0 - abs(v.min)
    return math.nan


@pytest.mark.parametrize("var", _real_params("tunable") + _real_params("fixed"), ids=lambda v: v.name)
def test_out_of_range_parameter_is_rejected_with_message(var):
    """Reference: the parameter's [min, max] in interface_table(). Setting a value outside it (before
    initialization) logs an error naming the variable and the value, keeps the previous value (exact),
    and makes fmi2DoStep return fmi2Discard; setting a valid value again (allowed before initialization)
    clears the fault and the step succeeds."""
    bad = _out_of_range_value(var)
    s = Slave()
    try:
        s.fmu.setupExperiment(startTime=0.0)
        before = s.fmu.getReal([vr(var.name)])[0]
        s.set(var.name, bad)
        assert s.fmu.getReal([vr(var.name)])[0] == before
        msgs = s.errors()
        assert any(var.name in m and repr(bad) in m for m in msgs), msgs
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == DISCARD
        assert any(var.name in m for m in s.errors()[len(msgs):])
        if var.variability == "tunable":
            s.set(var.name, var.start)
            assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


@pytest.mark.parametrize("var", _real_params("tunable")[:1], ids=lambda v: v.name)
def test_non_finite_parameter_is_rejected(var):
    """Reference: a parameter must be finite. NaN is rejected like an out-of-range value (message names
    variable and 'nan'; next doStep discards)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.set(var.name, math.nan)
        assert any(var.name in m and "nan" in m.lower() for m in s.errors()), s.errors()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == DISCARD
    finally:
        s.close()


@pytest.mark.parametrize("var", [v for v in cosim.interface_table()
                                 if v.causality == "parameter" and v.variability == "fixed"][:3],
                         ids=lambda v: v.name)
def test_fixed_parameter_changed_after_initialization(var):
    """Reference: FMI 2.0 variability 'fixed' (settable only before fmi2ExitInitializationMode). A change
    afterwards logs an error naming the variable and the value, keeps the value (exact), and every
    following fmi2DoStep returns fmi2Discard until fmi2Reset; after reset a fresh run steps (status)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.run(np.zeros((3, len(cosim.INPUT_NAMES))), H)
        if var.type == "Boolean":
            before = s.fmu.getBoolean([vr(var.name)])[0]
            new = not bool(before)
            s.set(var.name, new)
            assert s.fmu.getBoolean([vr(var.name)])[0] == before
        else:
            before = s.fmu.getReal([vr(var.name)])[0]
            lo = var.min if var.min is not None else -math.inf
            hi = var.max if var.max is not None else math.inf
            new = before * 1.5 if lo <= before * 1.5 <= hi else (before + lo) / 2 if before != lo else hi
            s.set(var.name, new)
            assert s.fmu.getReal([vr(var.name)])[0] == before
        msgs = s.errors()
        assert any(var.name in m and repr(new) in m for m in msgs), msgs
        assert _status_of(lambda: s.fmu.doStep(3 * H, H)) == DISCARD
        assert _status_of(lambda: s.fmu.doStep(3 * H, H)) == DISCARD
        s.fmu.reset()
        s.start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


def test_non_finite_input_at_initialization():
    """Reference: CosimRotor.initialize rejects NaN inputs. The FMU logs the error (naming the input
    and the value) at fmi2ExitInitializationMode and refuses every doStep with fmi2Discard."""
    u0 = np.zeros(len(cosim.INPUT_NAMES))
    u0[cosim.INPUT_NAMES.index("base_z")] = math.nan
    s = Slave().start(0.0, u0)
    try:
        assert any("base_z" in m and "nan" in m.lower() for m in s.errors()), s.errors()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == DISCARD
    finally:
        s.close()


@pytest.fixture
def same_cosim_module():
    """The in-process FMU imports rotor_model.cosim from sys.modules, so patches in this process reach
    its slave. Checked, not assumed."""
    import sys

    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    s.close()
    if sys.modules.get("rotor_model.cosim") is not cosim:
        pytest.skip("the FMU's slave did not share this process's rotor_model.cosim")
    return cosim


def test_exception_in_stepper_is_logged_with_traceback(same_cosim_module, monkeypatch):
    """Reference: a RuntimeError raised inside CosimRotor.do_step (a stand-in for a bug). The slave
    catches it: fmi2Discard (not fmi2Fatal), the message holds the exception text and its traceback."""
    def boom(self, t, h, inputs):
        raise RuntimeError("injected failure 1234")

    monkeypatch.setattr(same_cosim_module.CosimRotor, "do_step", boom)
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == DISCARD
        msgs = s.errors()
        assert any("injected failure 1234" in m and "Traceback" in m for m in msgs), msgs
    finally:
        s.close()


def test_validity_warnings_are_logged_and_rate_limited(same_cosim_module, monkeypatch):
    """Reference: the warnings CosimRotor.do_step returns. Each is logged with status warning, the
    first MAX_LOGGED_WARNINGS in full, later ones counted and reported at fmi2Terminate; the steps
    themselves succeed (status fmi2OK). Counts are exact."""
    orig = same_cosim_module.CosimRotor.do_step

    def warn(self, t, h, inputs):
        orig(self, t, h, inputs)
        return [f"displacement beyond linear range at t = {t + h!r} s (test)"]

    monkeypatch.setattr(same_cosim_module.CosimRotor, "do_step", warn)
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.run(np.zeros((30, len(cosim.INPUT_NAMES))), H)
        s.fmu.terminate()
        warns = [m for st, _, m in s.messages if st == WARNING_STATUS]
    finally:
        s.fmu.freeInstance()
    assert sum("beyond linear range" in m for m in warns) == 20
    assert any("30 validity warnings in total" in m for m in warns), warns


def test_non_finite_outputs_discard_the_step(same_cosim_module, monkeypatch):
    """Reference: outputs() returning NaN (a state that left the model's validity). The slave answers
    fmi2Discard with a message naming the output and the value, and does not expose the NaN (the
    output keeps its last finite value, exact)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.run(np.zeros((2, len(cosim.INPUT_NAMES))), H)
        last = s.outputs()
        monkeypatch.setattr(same_cosim_module.CosimRotor, "outputs",
                            lambda self: np.full(len(cosim.OUTPUT_NAMES), np.nan))
        assert _status_of(lambda: s.fmu.doStep(2 * H, H)) == DISCARD
        assert any(cosim.OUTPUT_NAMES[0] in m and "nan" in m for m in s.errors()), s.errors()
        np.testing.assert_array_equal(s.outputs(), last)
    finally:
        s.close()


def test_statuses_without_logging():
    """Reference: FMI statuses do not depend on logging. With loggingOn=false a NaN input still gives
    fmi2Discard, and no message reaches the master (pythonfmu filters them)."""
    s = Slave(logging_on=False).start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.set("base_x", math.nan)
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == DISCARD
        assert s.messages == []
    finally:
        s.close()
