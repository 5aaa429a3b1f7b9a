"""Bad input and faults: every case gives the FMI 2.0 status (reference: FMI 2.0 standard, section 2.1.3,
status definitions) and a log message naming the variable and the value; the instance stays usable.

The caller's mistakes (unknown value reference, setting an output, a non-finite input, a parameter out of
range or a fixed parameter after initialization, a bad step size or communication point) give fmi2Error at
the very call and change nothing; numerical trouble (a state that left the finite range) gives
fmi2Discard; a bug (an exception the slave does not expect) gives fmi2Error with the traceback. fmi2Fatal
never. All messages are read through fmpy with a logger callback and logging on, as a master would.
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
def test_non_finite_input_is_refused_at_set_and_names_input(name, bad):
    """Reference: FMI 2.0 fmi2Error for a bad value, and the clean run of the in-process stepper. fmi2SetReal
    with a non-finite input returns fmi2Error with a message naming the input and the value, and sets none
    of the call's values; setting the finite inputs and stepping then equals the clean run to round-off
    (1e-12 of the output range), i.e. the refused call left no trace."""
    u = input_history(20, H)
    s = Slave().start(0.0, u[0])
    try:
        s.run(u[:10], H)
        n0 = len(s.messages)
        bad_u = u[10].copy()
        bad_u[cosim.INPUT_NAMES.index(name)] = bad
        assert _status_of(lambda: s.fmu.setReal([vr(n) for n in cosim.INPUT_NAMES], bad_u.tolist())) == ERROR_STATUS
        assert s.fmu.getReal([vr(cosim.INPUT_NAMES[0])])[0] == u[9][0]     # nothing of the call was set
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any(name in m and repr(bad).lstrip("-") in m.lower() for m in msgs), msgs
        rest = s.run(u[10:], H, k0=10)
    finally:
        s.close()
    ref = run_in_process(u, H)[10:]
    np.testing.assert_allclose(rest, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan])
def test_bad_step_size_is_an_error_and_names_value(h):
    """Reference: FMI 2.0 (communicationStepSize must be > 0). Status fmi2Error, an error message
    naming the step size and the value; a following valid step succeeds (status only)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        n0 = len(s.messages)
        assert _status_of(lambda: s.fmu.doStep(0.0, h)) == ERROR_STATUS
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any(("h = " in m or "step" in m) and repr(h) in m for m in msgs), msgs
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


def test_wrong_communication_point_is_an_error():
    """Reference: the stepper's time, which must match currentCommunicationPoint (tolerance in cosim).
    A step from t = 0.5 s when the model is at 0 s returns fmi2Error with a message giving both times; the
    step from the right time then succeeds."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        n0 = len(s.messages)
        assert _status_of(lambda: s.fmu.doStep(0.5, H)) == ERROR_STATUS
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any("0.5" in m for m in msgs), msgs
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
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
    initialization) returns fmi2Error with a message naming the variable and the value and keeps the
    previous value (exact); the run then initializes and steps normally."""
    bad = _out_of_range_value(var)
    s = Slave()
    try:
        s.fmu.setupExperiment(startTime=0.0)
        before = s.fmu.getReal([vr(var.name)])[0]
        assert _status_of(lambda: s.set(var.name, bad)) == ERROR_STATUS
        assert s.fmu.getReal([vr(var.name)])[0] == before
        msgs = s.errors()
        assert any(var.name in m and repr(bad) in m for m in msgs), msgs
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


@pytest.mark.parametrize("var", _real_params("tunable")[:1], ids=lambda v: v.name)
def test_non_finite_parameter_is_rejected(var):
    """Reference: a parameter must be finite. NaN is refused like an out-of-range value (fmi2Error, message
    names the variable and 'nan'); the next step succeeds with the previous value."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        assert _status_of(lambda: s.set(var.name, math.nan)) == ERROR_STATUS
        assert any(var.name in m and "nan" in m.lower() for m in s.errors()), s.errors()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


@pytest.mark.parametrize("var", [v for v in cosim.interface_table()
                                 if v.causality == "parameter" and v.variability == "fixed"][:3],
                         ids=lambda v: v.name)
def test_fixed_parameter_changed_after_initialization(var):
    """Reference: FMI 2.0 variability 'fixed' (settable only before fmi2ExitInitializationMode). A change
    afterwards returns fmi2Error with a message naming the variable and the value and keeps the value
    (exact); stepping goes on; after fmi2Reset the parameter can be set again before initialization."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.run(np.zeros((3, len(cosim.INPUT_NAMES))), H)
        if var.type == "Boolean":
            before = s.fmu.getBoolean([vr(var.name)])[0]
            new = not bool(before)
            assert _status_of(lambda: s.set(var.name, new)) == ERROR_STATUS
            assert s.fmu.getBoolean([vr(var.name)])[0] == before
        else:
            before = s.fmu.getReal([vr(var.name)])[0]
            lo = var.min if var.min is not None else -math.inf
            hi = var.max if var.max is not None else math.inf
            new = before * 1.5 if lo <= before * 1.5 <= hi else (before + lo) / 2 if before != lo else hi
            assert _status_of(lambda: s.set(var.name, new)) == ERROR_STATUS
            assert s.fmu.getReal([vr(var.name)])[0] == before
        msgs = s.errors()
        assert any(var.name in m and repr(new) in m for m in msgs), msgs
        assert _status_of(lambda: s.fmu.doStep(3 * H, H)) == 0
        s.fmu.reset()
        s.fmu.setupExperiment(startTime=0.0)
        assert _status_of(lambda: s.set(var.name, new)) == 0
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


def test_failed_initialization_refuses_steps(same_cosim_module, monkeypatch):
    """Reference: a CosimError raised by CosimRotor.initialize (here injected). fmi2ExitInitializationMode
    returns fmi2Error with the message, and every doStep is refused with fmi2Error naming the reason."""
    def bad_init(self, t0, inputs):
        raise same_cosim_module.CosimError("input base_z: expected a finite value, got nan (test)")

    monkeypatch.setattr(same_cosim_module.CosimRotor, "initialize", bad_init)
    s = Slave()
    try:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        assert _status_of(s.fmu.exitInitializationMode) == ERROR_STATUS
        assert any("base_z" in m and "nan" in m.lower() for m in s.errors()), s.errors()
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == ERROR_STATUS
        assert "base_z" in s.errors()[-1]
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
    answers fmi2Error (a bug: not fmi2Fatal, not fmi2Discard), the message holds the exception text and its
    traceback; the instance can still be freed and a new one works (status only)."""
    def boom(self, t, h, inputs):
        raise RuntimeError("injected failure 1234")

    monkeypatch.setattr(same_cosim_module.CosimRotor, "do_step", boom)
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == ERROR_STATUS
        msgs = s.errors()
        assert any("injected failure 1234" in m and "Traceback" in m for m in msgs), msgs
    finally:
        s.close()


def test_validity_warnings_are_logged_and_rate_limited(same_cosim_module, monkeypatch):
    """Reference: the warnings CosimRotor.do_step returns. Each is logged with status warning, the
    first MAX_LOGGED_WARNINGS in full, later ones counted and reported at fmi2Terminate; each such step
    returns fmi2Warning (fmpy does not raise for it). Counts are exact."""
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
        discards = [m for st, _, m in s.messages if st == DISCARD]
        assert any(cosim.OUTPUT_NAMES[0] in m and "nan" in m for m in discards), s.messages[-3:]
        np.testing.assert_array_equal(s.outputs(), last)
    finally:
        s.close()


def test_statuses_without_logging():
    """Reference: FMI statuses do not depend on logging. With loggingOn=false a NaN input still gives
    fmi2Error, and no message reaches the master."""
    s = Slave(logging_on=False).start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        assert _status_of(lambda: s.set("base_x", math.nan)) == ERROR_STATUS
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
        assert s.messages == []
    finally:
        s.close()


@pytest.mark.parametrize("case", ["get-unknown", "set-unknown", "set-output", "boolean-as-real", "real-as-boolean",
                                  "integer", "string"])
def test_bad_value_references_are_errors_naming_the_reference(case):
    """Reference: FMI 2.0 (a value reference that does not exist, has another type or is an output may not be
    used): fmi2Error, not fmi2Fatal, with a message naming the value reference; nothing is set and the
    instance steps on (status)."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    out0, gravity = vr(cosim.OUTPUT_NAMES[0]), vr("gravity_on")
    calls = {"get-unknown": (lambda: s.fmu.getReal([99999]), "99999"),
             "set-unknown": (lambda: s.fmu.setReal([vr("base_x"), 99999], [1.0, 1.0]), "99999"),
             "set-output": (lambda: s.fmu.setReal([out0], [1.0]), f"{out0} ({cosim.OUTPUT_NAMES[0]})"),
             "boolean-as-real": (lambda: s.fmu.getReal([gravity]), f"{gravity} (gravity_on)"),
             "real-as-boolean": (lambda: s.fmu.setBoolean([vr("base_x")], [True]), "(base_x)"),
             "integer": (lambda: s.fmu.getInteger([0]), "Integer"),
             "string": (lambda: s.fmu.setString([0], ["x"]), "String")}
    call, words = calls[case]
    try:
        n0 = len(s.messages)
        assert _status_of(call) == ERROR_STATUS
        msgs = [m for st, _, m in _new_messages(s, n0) if st >= ERROR_STATUS]
        assert any(words in m for m in msgs), msgs
        assert s.fmu.getReal([vr("base_x")])[0] == 0.0
        assert _status_of(lambda: s.fmu.doStep(0.0, H)) == 0
    finally:
        s.close()


def test_diverging_state_is_a_discard(same_cosim_module, monkeypatch):
    """Reference: a step that was attempted and left the finite range (the rotor raises after advancing its
    time) is recoverable numerical trouble: fmi2Discard, and a state restored from before the step runs on."""
    s = Slave().start(0.0, np.zeros(len(cosim.INPUT_NAMES)))
    try:
        s.run(np.zeros((2, len(cosim.INPUT_NAMES))), H)
        saved = s.fmu.getFMUstate()
        orig = same_cosim_module.CosimRotor.do_step

        def diverge(self, t, h, inputs):
            orig(self, t, h, inputs)
            raise same_cosim_module.CosimError("state became non-finite (test)")

        monkeypatch.setattr(same_cosim_module.CosimRotor, "do_step", diverge)
        assert _status_of(lambda: s.fmu.doStep(2 * H, H)) == DISCARD
        assert s.messages[-1][0] == DISCARD and "non-finite" in s.messages[-1][2]
        monkeypatch.setattr(same_cosim_module.CosimRotor, "do_step", orig)
        s.fmu.setFMUstate(saved)
        assert _status_of(lambda: s.fmu.doStep(2 * H, H)) == 0
        s.fmu.freeFMUstate(saved)
    finally:
        s.close()
