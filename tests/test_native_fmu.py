"""The native FMU (rotor_model.native): FMI 2.0 co-simulation with a C runtime, no Python at run time.

References: the library's co-simulation object ``rotor_model.cosim.CosimRotor`` stepped in this process (the
semantics the FMU reproduces), the pythonfmu FMU ``OnboardRotor.fmu`` built by build_fmu.py, and the FMU's own
runs (for bit-identical state restore, reset and instance independence). Tolerances are stated per test.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.append(str(REPO))

from rotor_model.base_motion import INPUT_NAMES
from rotor_model.cosim import CosimRotor
from rotor_model.native.export import (
    FORMAT_VERSION,
    ExportError,
    check_file,
    export_model,
    fnv1a64,
)

#: tests that build or run an FMU are slow (CI's second tier); the exporter's own checks are fast
NAME = "OnboardRotorNative"
CASES = ("fig08_unbalance", "fig09_translations", "fig10_rotations", "fig11_impact_x_rot_z", "fig12_rot_x_impacts_z")
#: agreement asked of the native FMU with the library and the pythonfmu FMU, relative to each output's range:
#: the three run the same algorithm on the same matrices; only summation order and libm differ (round-off
#: ~1e-15 per step, grown by the stable dynamics to ~1e-13 over 10 s: measured 2e-13 at most)
RTOL = 1e-9
_CACHE: dict = {}


# ------------------------------------------------------------------------------------------ fixtures
def _build(out: Path, rig=None, **kw) -> Path:
    from rotor_model.native import build_native_fmu
    return build_native_fmu(rig=rig, out=out, **kw)


@pytest.fixture(scope="session")
def native(tmp_path_factory):
    return _build(tmp_path_factory.mktemp("native") / f"{NAME}.fmu")


@pytest.fixture(scope="session")
def unzipped(native, tmp_path_factory):
    d = tmp_path_factory.mktemp("native_unzip")
    with zipfile.ZipFile(native) as z:
        z.extractall(d)
    return d


@pytest.fixture(scope="session")
def md(native):
    from fmpy import read_model_description
    return read_model_description(str(native))


def vrs(md, names):
    by = {v.name: v.valueReference for v in md.modelVariables}
    return [by[n] for n in names]


def outputs_of(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


class Slave:
    """fmpy's FMU2Slave on an unzipped FMU with a recording logger."""

    def __init__(self, unzipped, md, name="rotor", logging_on=False):
        import fmpy.fmi2 as F
        self.md, self.messages = md, []
        self.fmu = F.FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=NAME, instanceName=name)

        def _log(env, instance, status, category, message):
            self.messages.append((int(status), message.decode()))
        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(_log)
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        self._cb = cb
        self.fmu.instantiate(callbacks=cb, loggingOn=logging_on)
        self.ivr = vrs(md, INPUT_NAMES)
        self.ovr = vrs(md, outputs_of(md))

    def start(self, u0, params=None, t0=0.0):
        self.fmu.setupExperiment(startTime=t0)
        for k, v in (params or {}).items():
            if isinstance(v, bool):
                self.fmu.setBoolean(vrs(self.md, [k]), [v])
            else:
                self.fmu.setReal(vrs(self.md, [k]), [float(v)])
        self.fmu.setReal(self.ivr, [float(x) for x in u0])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def y(self):
        return np.array(self.fmu.getReal(self.ovr))

    def run(self, t, U, h=None, changes=None):
        """Steps from t[k] to t[k+1] (step h if given, else t[k+1] - t[k], as fmpy computes it) with inputs U[k],
        the parameters ``changes[k]`` ({name: value}) set before step k; outputs at every t (first row: after
        initialisation)."""
        Y = [self.y()]
        for k in range(len(t) - 1):
            for name, value in (changes or {}).get(k, {}).items():
                self.fmu.setReal(vrs(self.md, [name]), [value])
            self.fmu.setReal(self.ivr, U[k].tolist())
            self.fmu.doStep(currentCommunicationPoint=float(t[k]),
                            communicationStepSize=float(t[k + 1] - t[k]) if h is None else h)
            Y.append(self.y())
        return np.array(Y)

    def errors(self):
        return [m for s, m in self.messages if s >= 3]

    def close(self):
        from fmpy.fmi1 import FMICallException
        try:
            self.fmu.terminate()
        except FMICallException as exc:   # closing after an error path: terminate may be refused
            self.messages.append((3, f"terminate: {exc}"))
        self.fmu.freeInstance()


def library_run(t, U, rig=None, params=None, changes=None):
    """The reference: CosimRotor stepped with the same communication points and inputs."""
    rotor = CosimRotor(rig)
    for k, v in (params or {}).items():
        rotor.set_parameter(k, v)
    rotor.initialize(float(t[0]), U[0])
    Y = [rotor.outputs()]
    for k in range(len(t) - 1):
        for name, value in (changes or {}).get(k, {}).items():
            rotor.set_parameter(name, value)
        rotor.do_step(float(t[k]), float(t[k + 1] - t[k]), U[k])
        Y.append(rotor.outputs())
    return np.array(Y)


def study_inputs(name, step=1e-3):
    """The study's case ``name`` (scenarios/data/<name>_inputs.csv, stored every 10 ms) on the grid k * step,
    linearly interpolated (as fmpy interpolates an input table)."""
    from scenarios.common import DATA, read_inputs_csv, time_grid
    u = read_inputs_csv(DATA / f"{name}_inputs.csv")
    t = time_grid(float(u["time"][-1]), step)
    U = np.column_stack([np.interp(t, u["time"], u[n]) for n in INPUT_NAMES])
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    table["time"] = t
    for i, n in enumerate(INPUT_NAMES):
        table[n] = U[:, i]
    return t, U, table


def rel_err(a, b):
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)
    return float(np.max(np.abs(a - b) / scale))


def as_matrix(res, names):
    return np.column_stack([res[n] for n in names])


# ------------------------------------------------------------------------------------------ archive
@pytest.mark.slow
def test_validate_fmu_reports_no_problem(native):
    """Reference: fmpy.validation (the FMI 2.0 schema and fmpy's consistency rules)."""
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(native)) == []


@pytest.mark.slow
def test_archive_content_units_and_no_python(native, unzipped, md):
    """The archive: binary, sources listed in the modelDescription, resources; needsExecutionTool false; a unit
    on every Real variable, each defined in UnitDefinitions; the binary does not link libpython."""
    names = set(zipfile.ZipFile(native).namelist())
    for f in (f"binaries/linux64/{NAME}.so", "sources/fmu_runtime.c", "sources/_kernel.c", "sources/linalg.c",
              "sources/fmi2Functions.h", "resources/model.bin", "documentation/index.html", "modelDescription.xml"):
        assert f in names, f
    assert md.coSimulation.needsExecutionTool is False
    import xml.etree.ElementTree as ET
    root = ET.fromstring(zipfile.ZipFile(native).read("modelDescription.xml"))
    assert [f.get("name") for f in root.find("CoSimulation/SourceFiles")] == ["fmu_runtime.c"]
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit in units, v.name
    assert [v.name for v in md.modelVariables if v.causality == "input"] == list(INPUT_NAMES)
    assert outputs_of(md) == list(CosimRotor().output_names)
    readelf = shutil.which("readelf")
    if readelf:
        dyn = subprocess.run([readelf, "-d", str(unzipped / "binaries" / "linux64" / f"{NAME}.so")],
                             capture_output=True, text=True, check=True).stdout
        assert "python" not in dyn.lower()
    doc = (unzipped / "documentation" / "index.html").read_text()
    assert "bearing1.kxx" in doc and "Fixed at build time" in doc


def test_model_file_checks():
    """The exporter's file: header, size and checksum verified (the runtime does the same at instantiate)."""
    nm = export_model()
    info = check_file(nm.data)
    assert info["guid"] == nm.guid and info["r"] == nm.r
    bad = bytearray(nm.data)
    bad[200] ^= 1
    with pytest.raises(ExportError, match="checksum"):
        check_file(bytes(bad))
    with pytest.raises(ExportError):
        check_file(nm.data[:-9])


# ------------------------------------------------------------------------------------------ agreement
@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_study_cases_agree_with_library_and_pythonfmu(native, case):
    """Reference: CosimRotor in this process and the pythonfmu FMU, both through the same inputs (the study's
    case at its 1 ms step, 10 s). Tolerance RTOL of each output's range (see RTOL)."""
    import fmpy
    from test_fmu_common import fmu_path

    t, U, table = study_inputs(case)
    ref = library_run(t, U)
    res = fmpy.simulate_fmu(str(native), stop_time=float(t[-1]), output_interval=1e-3, input=table,
                            validate=False)
    names = [n for n in res.dtype.names if n != "time"]
    np.testing.assert_array_equal(res["time"], t)
    y = as_matrix(res, names)
    assert rel_err(y, ref) < RTOL
    py = fmpy.simulate_fmu(str(fmu_path()), stop_time=float(t[-1]), output_interval=1e-3, input=table,
                           validate=False)
    assert rel_err(y, as_matrix(py, names)) < RTOL
    _CACHE.setdefault("agreement", {})[case] = (rel_err(y, ref), rel_err(y, as_matrix(py, names)))


@pytest.mark.slow
def test_variable_steps_use_the_c_discretisation(unzipped, md):
    """Communication steps that are not multiples of dt_internal need the matrix exponential in C
    (linalg.c, Higham 2005 Pade 13); reference: CosimRotor, whose substeps use scipy.linalg.expm. Steps 0.4,
    1.7 and 2.5 ms (substeps 0.4, 0.85, 0.8333 ms); tolerance RTOL."""
    _, U1, _ = study_inputs("fig12_rot_x_impacts_z")
    hs = np.tile([4e-4, 1.7e-3, 2.5e-3], 150)
    t = np.concatenate([[0.0], np.cumsum(hs)])
    U = np.array([U1[min(round(tk / 1e-3), len(U1) - 1)] for tk in t])
    ref = library_run(t, U)
    s = Slave(unzipped, md).start(U[0])
    y = s.run(t, U)
    s.close()
    assert rel_err(y, ref) < RTOL


@pytest.mark.slow
def test_tunable_unbalance_and_gravity_agree_with_library(unzipped, md):
    """Unbalance and phase set before initialisation, changed during the run, and gravity off: the runtime
    rebuilds the load rows exactly as CosimRotor does. Reference CosimRotor; tolerance RTOL."""
    t, U, _ = study_inputs("fig10_rotations")
    t, U = t[:2001], U[:2001]
    params = {"disk1.unbalance": 0.002, "disk2.unbalance_phase_deg": 45.0, "gravity_on": False}
    changes = {1000: {"disk1.unbalance": 0.005, "disk1.unbalance_phase_deg": 10.0}}
    ref = library_run(t, U, params=params, changes=changes)
    s = Slave(unzipped, md).start(U[0], params)
    Y = s.run(t, U, changes=changes)
    s.close()
    assert rel_err(Y, ref) < RTOL


@pytest.mark.slow
def test_base_at_rest_and_back_agrees_with_library(unzipped, md):
    """At rest (inputs zero at a point and the two before) the runtime keeps the prediction of the step just
    finished instead of integrating it again (docs/native_fmu.md, Performance); CosimRotor integrates it again
    at every step. Rest, motion (the study's Fig. 11 inputs), rest again, an unbalance changed at rest (the
    prediction made with the old loads is then integrated again): the outputs agree with CosimRotor to RTOL of
    each output's range (the rest steps differ only by the rounding of the node times)."""
    t, U, _ = study_inputs("fig11_impact_x_rot_z")
    t = t[:1201]
    U = np.where(((np.arange(t.size) >= 300) & (np.arange(t.size) < 600))[:, None], U[:1201], 0.0)
    changes = {900: {"disk1.unbalance": 0.005, "disk1.unbalance_phase_deg": 10.0}}
    ref = library_run(t, U, changes=changes)
    s = Slave(unzipped, md).start(U[0])
    Y = s.run(t, U, changes=changes)
    s.close()
    assert np.ptp(Y[900:], axis=0).max() > 0.0
    assert rel_err(Y, ref) < RTOL


@pytest.mark.slow
def test_second_rig_file_builds_and_agrees(tmp_path):
    """--rig: a rig file other than the packaged one (stiffer bearing 2, other unbalance, another speed) becomes
    a native FMU that agrees with CosimRotor on that rig file (tolerance RTOL)."""
    import fmpy

    from rotor_model.rig import default_rig, save_rig
    rig = default_rig().with_params({"bearing2.kxx": 5e4, "bearing2.kzz": 4e4, "disk2.unbalance": 5e-4})
    path = save_rig(rig, tmp_path / "rig2.toml")
    fmu = _build(tmp_path / "rig2.fmu", rig=path, speed=80.0)
    t, U, table = study_inputs("fig09_translations")
    t, U, table = t[:3001], U[:3001], table[:3001]
    ref = library_run(t, U, rig=path, params={"rotor_speed": 80.0})
    res = fmpy.simulate_fmu(str(fmu), stop_time=float(t[-1]), output_interval=1e-3, input=table, validate=True)
    names = [n for n in res.dtype.names if n != "time"]
    assert rel_err(as_matrix(res, names), ref) < RTOL


def test_rig_with_effects_is_refused():
    """Time-domain effects run in Python only: the exporter refuses such a rig, naming the effect."""
    from dataclasses import replace

    from rotor_model.effects.shaft_bow import ShaftBow
    from rotor_model.rig import default_rig
    with pytest.raises(ExportError, match="bow"):
        export_model(replace(default_rig(), effects=(ShaftBow(key="bow", amplitude=1e-5),)))


# ------------------------------------------------------------------------------------------ other masters
def _plan(path, md, U, h):
    ivr, ovr = vrs(md, INPUT_NAMES), vrs(md, outputs_of(md))
    with open(path, "w") as f:
        f.write(f"{len(ivr)} {len(ovr)} {len(U)} 0.0 {h!r}\n")
        f.write(" ".join(map(str, ivr)) + "\n" + " ".join(map(str, ovr)) + "\n")
        f.writelines(" ".join(repr(float(x)) for x in row) + "\n" for row in U)


@pytest.mark.slow
def test_c_host_without_python(unzipped, md, tmp_path):
    """tests/c_host/host.c, no LD_PRELOAD and no PYTHONPATH: a clean run (every call fmi2OK). Reference: the
    same binary through fmpy in this process with the same inputs, so the outputs must be identical."""
    gcc = shutil.which("gcc") or shutil.which("cc")
    exe = tmp_path / "host"
    subprocess.run([gcc, "-O1", "-Wall", "-o", str(exe), str(REPO / "tests" / "c_host" / "host.c"), "-ldl"],
                   check=True, capture_output=True)
    t, U, _ = study_inputs("fig11_impact_x_rot_z")
    n = 500
    _plan(tmp_path / "plan.txt", md, U[:n], 1e-3)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD", "PYTHONHOME")}
    p = subprocess.run([str(exe), str(unzipped), NAME, md.guid, str(tmp_path / "plan.txt")], check=False,
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    rows = np.array([list(map(float, line.split())) for line in p.stdout.splitlines()])
    assert np.all(rows[1:, 0] == 0)
    s = Slave(unzipped, md).start(U[0])
    ref = s.run(t[:n + 1], U[:n + 1], h=1e-3)      # the host's steps: t_k = k h, step h
    s.close()
    np.testing.assert_array_equal(rows[:, 2:], ref)


@pytest.mark.slow
def test_libcosimpy_master(native, md):
    """libcosim (C++, FMI Library) runs the FMU; reference: fmpy's FMU2Slave with the same inputs. libcosim's
    time is integer nanoseconds (1 ms exact), so agreement must be to round-off: 1e-12 of each output's range."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    t, U, _ = study_inputs("fig12_rot_x_impacts_z")
    n = 300
    ex = CosimExecution.from_step_size(step_size=1_000_000)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(native), instance_name="rotor"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ivr = [refs[x] for x in INPUT_NAMES]
    ovr = [refs[x] for x in outputs_of(md)]
    for r, value in zip(ivr, U[0]):
        assert ex.real_initial_value(idx, r, float(value))
    y = []
    for k in range(n):
        man.slave_real_values(idx, ivr, U[k].tolist())
        assert ex.step()
        y.append(obs.last_real_values(idx, ovr))
    with tempfile.TemporaryDirectory() as d:
        with zipfile.ZipFile(native) as z:
            z.extractall(d)
        s = Slave(d, md).start(U[0])
        ref = s.run(t[:n + 1], U[:n + 1])[1:]
        s.close()
    np.testing.assert_allclose(np.array(y), ref, rtol=0, atol=1e-12 * np.abs(ref).max(axis=0).max())


@pytest.mark.slow
def test_sources_compile_and_behave_the_same(unzipped, md, tmp_path):
    """A host compiling sources/ itself (only the listed file, the headers beside it, strict C99 and other flags
    than the build's): the result must give the same outputs as the shipped binary (gcc does not reorder floating-point
    sums without -ffast-math, so identical up to 1e-13 of the range, allowing for libm/inlining differences)."""
    d = tmp_path / "fmu"
    shutil.copytree(unzipped, d)
    so = d / "binaries" / "linux64" / f"{NAME}.so"
    so.unlink()
    cc = shutil.which("cc") or shutil.which("gcc")
    p = subprocess.run([cc, "-O2", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-shared", "-fPIC", "-I",
                        str(d / "sources"), "-o", str(so), str(d / "sources" / "fmu_runtime.c"), "-lm"],
                       check=True, capture_output=True, text=True)
    assert "fmu_runtime.c" not in p.stderr and "linalg.c" not in p.stderr, p.stderr   # strict C99, no warning
    t, U, _ = study_inputs("fig11_impact_x_rot_z")
    n = 1000
    a = Slave(d, md, "own").start(U[0])
    ya = a.run(t[:n + 1], U[:n + 1])
    a.close()
    b = Slave(unzipped, md, "shipped").start(U[0])
    yb = b.run(t[:n + 1], U[:n + 1])
    b.close()
    assert rel_err(ya, yb) < 1e-13


# ------------------------------------------------------------------------------------------ state, errors
def _fmi_status(call, *args):
    from fmpy.fmi1 import FMICallException
    try:
        call(*args)
    except FMICallException as exc:
        return exc.status
    return 0


@pytest.mark.slow
def test_state_get_set_serialize_bit_identical(unzipped, md):
    """Reference: the FMU's own continued run. Restoring a state (in the same instance, and deserialized in a
    fresh one) and repeating the steps gives bit-identical outputs."""
    t, U, _ = study_inputs("fig11_impact_x_rot_z")
    s = Slave(unzipped, md).start(U[0])
    s.run(t[:301], U[:301])
    st = s.fmu.getFMUstate()
    ser = s.fmu.serializeFMUstate(st)
    y1 = s.run(t[300:601], U[300:601])
    s.fmu.setFMUstate(st)
    y2 = s.run(t[300:601], U[300:601])
    np.testing.assert_array_equal(y1, y2)
    s.fmu.freeFMUstate(st)
    s.close()
    f = Slave(unzipped, md, "fresh")
    f.fmu.setupExperiment(startTime=0.0)
    f.fmu.enterInitializationMode()
    f.fmu.exitInitializationMode()
    st2 = f.fmu.deSerializeFMUstate(ser)
    f.fmu.setFMUstate(st2)
    assert bytes(f.fmu.serializeFMUstate(st2)) == bytes(ser)
    y3 = f.run(t[300:601], U[300:601])
    np.testing.assert_array_equal(y1, y3)
    f.close()


@pytest.mark.slow
def test_bad_serialized_states_give_error(unzipped, md):
    """Garbage, truncated, wrong-version, damaged and foreign bytes: fmi2Error (3) with a message, and the
    instance keeps working."""
    s = Slave(unzipped, md).start(np.zeros(18))
    st = s.fmu.getFMUstate()
    good = bytes(s.fmu.serializeFMUstate(st))
    wrong_version = bytearray(good)
    wrong_version[8:12] = struct.pack("<I", 99)
    wrong_version[-8:] = struct.pack("<Q", fnv1a64(bytes(wrong_version[:-8])))
    damaged = bytearray(good)
    damaged[100] ^= 0x40
    nan_state = bytearray(good)
    nan_state[112:120] = struct.pack("<d", float("nan"))
    nan_state[-8:] = struct.pack("<Q", fnv1a64(bytes(nan_state[:-8])))
    old_version = bytearray(good)       # the format before the predicted step was part of the state
    old_version[8:12] = struct.pack("<I", 1)
    old_version[-8:] = struct.pack("<Q", fnv1a64(bytes(old_version[:-8])))
    bad_rest = bytearray(good)          # the at-rest flag (integer 5 of the state) is 0 or 1
    bad_rest[100:104] = struct.pack("<i", 2)
    bad_rest[-8:] = struct.pack("<Q", fnv1a64(bytes(bad_rest[:-8])))
    rng = np.random.default_rng(3)
    for bad in (b"", b"x" * 7, rng.bytes(len(good)), good[:-1], good[: len(good) // 2], good + b"\0",
                bytes(wrong_version), bytes(damaged), bytes(nan_state), b"ORNSTATE" + good[8:40], bytes(bad_rest),
                bytes(old_version)):
        n0 = len(s.errors())
        assert _fmi_status(s.fmu.deSerializeFMUstate, bad) == 3
        assert len(s.errors()) == n0 + 1
    assert "earlier version of this FMU" in s.errors()[-1]
    st2 = s.fmu.deSerializeFMUstate(good)
    s.fmu.setFMUstate(st2)
    s.fmu.doStep(0.0, 1e-3)
    s.close()


@pytest.mark.slow
def test_bad_value_references_and_values_give_error(unzipped, md):
    """fmi2Error and a message naming the variable and the value; a rejected call changes nothing; nothing
    stops the host or the instance."""
    s = Slave(unzipped, md).start(np.zeros(18))
    y0 = s.y()
    out_vr = vrs(md, ["D1x"])[0]
    md_vr, speed_vr, g_vr = vrs(md, ["disk1.unbalance", "rotor_speed", "gravity_on"])
    cases = [
        (s.fmu.getReal, [9999]), (s.fmu.setReal, [9999], [1.0]), (s.fmu.setReal, [out_vr], [1.0]),
        (s.fmu.setReal, [md_vr], [1.0]), (s.fmu.setReal, [md_vr], [float("nan")]),
        (s.fmu.setReal, [s.ivr[3]], [float("inf")]), (s.fmu.setReal, [speed_vr], [50.0]),
        (s.fmu.setBoolean, [g_vr], [False]), (s.fmu.getBoolean, [0]), (s.fmu.getInteger, [0]),
        (s.fmu.setReal, [s.ivr[0], md_vr], [0.5, -1.0]),
    ]
    for call, *args in cases:
        n0 = len(s.errors())
        assert _fmi_status(call, *args) == 3, (call, args)
        assert len(s.errors()) == n0 + 1
    msgs = "\n".join(s.errors())
    assert "disk1.unbalance: expected a value in [1e-06, 0.01] kg.m, got 1\n" in msgs + "\n"
    assert "got 50" in msgs and "rotor_speed" in msgs and "gravity_on" in msgs and "D1x" in msgs
    assert s.fmu.getReal([s.ivr[0]]) == [0.0]           # the rejected call set nothing
    assert _fmi_status(s.fmu.doStep, 0.0, -1e-3) == 3     # bad step size
    assert _fmi_status(s.fmu.doStep, 5.0, 1e-3) == 3      # wrong communication point
    assert _fmi_status(s.fmu.fmi2CancelStep, s.fmu.component) == 3
    s.fmu.doStep(0.0, 1e-3)
    assert np.all(np.isfinite(s.y())) and s.y().shape == y0.shape
    s.close()


@pytest.mark.slow
def test_instantiate_refuses_wrong_guid_and_resources(unzipped, md, tmp_path):
    """fmi2Instantiate returns NULL (fmpy raises) with a message for a wrong GUID or a damaged model file."""
    import fmpy.fmi2 as F

    def attempt(directory, guid):
        messages = []
        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(lambda e, i, s, c, m: messages.append(m.decode()))
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        fmu = F.FMU2Slave(guid=guid, unzipDirectory=str(directory), modelIdentifier=NAME, instanceName="x")
        with pytest.raises(Exception, match="(?i)instantiate"):
            fmu.instantiate(callbacks=cb)
        return "\n".join(messages)
    assert "does not match the model file's GUID" in attempt(unzipped, "{00000000-0000-0000-0000-000000000000}")
    d = tmp_path / "fmu"
    shutil.copytree(unzipped, d)
    data = bytearray((d / "resources" / "model.bin").read_bytes())
    data[5000] ^= 1
    (d / "resources" / "model.bin").write_bytes(bytes(data))
    assert "checksum mismatch" in attempt(d, md.guid)
    (d / "resources" / "model.bin").write_bytes(bytes(data[:1000]))
    assert "model file" in attempt(d, md.guid)


@pytest.mark.slow
def test_many_instances_threads_and_reset(unzipped, md):
    """Reference: one instance alone. 12 instances stepped interleaved, 4 instances in 4 threads at once
    (ctypes releases the GIL), and a reset instance repeating the run all give identical outputs; 300
    instantiate/step/state/free cycles with error paths leave the process alive and its memory flat."""
    t, U, _ = study_inputs("fig10_rotations")
    t, U = t[:201], U[:201]
    alone = Slave(unzipped, md, "alone").start(U[0])
    ref = alone.run(t, U)
    alone.fmu.reset()
    alone.start(U[0])
    np.testing.assert_array_equal(alone.run(t, U), ref)
    alone.close()
    many = [Slave(unzipped, md, f"i{k}").start(U[0]) for k in range(12)]
    Ys = [[m.y()] for m in many]
    for k in range(len(t) - 1):
        for m, Y in zip(many, Ys):
            m.fmu.setReal(m.ivr, U[k].tolist())
            m.fmu.doStep(float(t[k]), float(t[k + 1] - t[k]))
            Y.append(m.y())
    for m, Y in zip(many, Ys):
        np.testing.assert_array_equal(np.array(Y), ref)
        m.close()
    results = {}

    def work(k):
        s = Slave(unzipped, md, f"thread{k}").start(U[0])
        results[k] = s.run(t, U)
        s.close()
    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for k in range(4):
        np.testing.assert_array_equal(results[k], ref)
    from test_fmu_common import rss_bytes
    rss = {}
    for k in range(300):
        s = Slave(unzipped, md, f"c{k}")
        if k % 3 == 0:
            s.start(U[0])
            s.fmu.doStep(0.0, 1e-3)
            st = s.fmu.getFMUstate()
            s.fmu.deSerializeFMUstate(s.fmu.serializeFMUstate(st), st)
            s.fmu.freeFMUstate(st)
        if k % 5 == 0:
            _fmi_status(s.fmu.getReal, [12345])
        s.close()
        if k in (49, 299):
            rss[k] = rss_bytes()
    # every instance allocates ~0.3 MB (its model copy); a leak of it would grow RSS by ~75 MB over 250 cycles
    assert rss[299] - rss[49] < 8e6, rss


@pytest.mark.slow
def test_status_functions(unzipped, md):
    s = Slave(unzipped, md).start(np.zeros(18))
    s.fmu.doStep(0.0, 2e-3)
    val = ctypes.c_double()
    assert s.fmu.fmi2GetRealStatus(s.fmu.component, 2, ctypes.byref(val)) == 0   # fmi2LastSuccessfulTime
    assert val.value == 2e-3
    s.close()


def test_model_file_format_version_is_checked():
    """The header carries FORMAT_VERSION; a file with another version is refused by check_file (and by the
    runtime, test_instantiate_refuses_wrong_guid_and_resources for damage)."""
    nm = export_model()
    data = bytearray(nm.data)
    data[8:12] = struct.pack("<I", FORMAT_VERSION + 1)
    data[-8:] = struct.pack("<Q", fnv1a64(bytes(data[:-8])))
    with pytest.raises(ExportError, match="version"):
        check_file(bytes(data))


@pytest.mark.slow
def test_linear_range_warnings_match_the_library(unzipped, md):
    """Reference: the warnings CosimRotor.do_step returns. Fig. 11's case stepped every 10 ms with its stored
    samples (the hold then overshoots far beyond the linear range): the FMU logs the same warnings (status
    warning, once per run each, same text) and still returns fmi2OK."""
    from scenarios.common import DATA, read_inputs_csv
    u = read_inputs_csv(DATA / "fig11_impact_x_rot_z_inputs.csv")
    t = u["time"][:50]
    U = np.column_stack([u[n] for n in INPUT_NAMES])[:50]
    rotor = CosimRotor()
    rotor.initialize(0.0, U[0])
    lib = []
    for k in range(len(t) - 1):
        lib += rotor.do_step(float(t[k]), float(t[k + 1] - t[k]), U[k])
    s = Slave(unzipped, md).start(U[0])
    s.run(t, U)
    warnings = [m.removeprefix("model validity: ") for st, m in s.messages if st == 1]
    s.close()
    assert len(lib) == 2
    assert warnings == lib


@pytest.mark.slow
def test_build_fmu_cli_native(tmp_path):
    """``python build_fmu.py --native --rig FILE --out PATH``: exit status 0 (built, validated, smoke-simulated)
    and the FMU at PATH."""
    from rotor_model.rig import default_rig, save_rig
    rig = save_rig(default_rig(), tmp_path / "rig.toml")
    out = tmp_path / "x" / "N.fmu"
    p = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--native", "--rig", str(rig), "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path, check=False,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stdout + p.stderr
    assert out.is_file() and "validate_fmu: no problems" in p.stdout


@pytest.mark.slow
def test_unstable_speed_is_reported_and_agrees(tmp_path):
    """Built above the internal-damping stability threshold (2000 rad/s): the FMU logs CosimRotor's stability
    warning at initialisation (same text) and still follows the library (RTOL) over 0.5 s of growth."""
    fmu = _build(tmp_path / "fast.fmu", speed=2000.0)
    d = tmp_path / "u"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    from fmpy import read_model_description
    md2 = read_model_description(str(fmu))
    t, U, _ = study_inputs("fig09_translations")
    t, U = t[:501], U[:501]
    rotor = CosimRotor()
    rotor.set_parameter("rotor_speed", 2000.0)
    expected = rotor.initialize(0.0, U[0])
    assert len(expected) == 1 and "unstable regime" in expected[0]
    ref = library_run(t, U, params={"rotor_speed": 2000.0})
    s = Slave(d, md2).start(U[0])
    y = s.run(t, U)
    s.close()
    assert next(m for st, m in s.messages if st == 1) == f"model validity: {expected[0]}"
    assert rel_err(y, ref) < RTOL


def _hermite_hold(hs, n_sub, dt_prev):
    """A cubic Hermite extrapolation hold (values and rates at the previous and the current communication
    point), the kind of hold the accuracy work considers: weights in the layout of hold_weights."""
    W = np.zeros((n_sub, 3, 6))
    for j in range(n_sub):
        tau = (j + 1) * hs
        if dt_prev is None:
            W[j, 0, :3], W[j, 1, 1:3], W[j, 2, 2] = (1, tau, tau * tau / 2), (1, tau), 1
            continue
        s = tau / dt_prev + 1
        W[j, 0, [3, 4, 0, 1]] = (2 * s**3 - 3 * s**2 + 1, (s**3 - 2 * s**2 + s) * dt_prev, -2 * s**3 + 3 * s**2,
                                 (s**3 - s**2) * dt_prev)
        W[j, 1, [3, 4, 0, 1]] = ((6 * s**2 - 6 * s) / dt_prev, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / dt_prev,
                                 3 * s**2 - 2 * s)
        W[j, 2, 2], W[j, 2, 5] = 1 + tau / dt_prev, -tau / dt_prev
    return W


def test_hold_table_represents_other_holds(monkeypatch):
    """Reference: the hold function itself at points not used by the fit. The exporter's table reproduces a
    cubic Hermite hold to 1e-10 of its weights (its own acceptance test), and refuses a hold that depends on the
    substep count beyond tau."""
    from rotor_model.native import export
    from rotor_model.solvers import hold
    monkeypatch.setattr(hold, "hold_weights", _hermite_hold, raising=False)
    p, q, C = export.hold_table(1e-3)
    rng = np.random.default_rng(5)
    for _ in range(20):
        a, b = rng.uniform(0.1, 6.0), rng.uniform(0.4, 6.0)
        W = _hermite_hold(a * 1e-3, 1, b * 1e-3)[0]
        fit = np.tensordot(C[1], a ** p * b ** -q, axes=1)
        assert np.max(np.abs(fit - W)) < 1e-9 * max(1.0, np.abs(W).max())
    monkeypatch.setattr(hold, "hold_weights", lambda hs, n, dtp: _hermite_hold(hs * n, n, dtp), raising=False)
    with pytest.raises(ExportError, match="hold"):
        export.hold_table(1e-3)


def test_interpolation_table_reproduces_the_library_interpolation(monkeypatch):
    """Reference: rotor_model.solvers.hold.interpolation_weights itself at the load nodes of n = 1, 2, 7 substeps
    (not fitting points) and at random points 0 < tau <= d: the exported table gives its weights to 1e-10 of the
    dimensionless weights (W[c, k] h^(c - order_k), the exporter's acceptance test), the nodes' layout being the
    runtime's (a = (i + 1) (hs / 3) / dt). An interpolation that depends on the substep count beyond tau and d is
    refused."""
    from rotor_model.native import export
    from rotor_model.solvers import hold
    h = 1e-3
    p, q, C = export.interpolation_table(h)
    scale = h ** (np.arange(3)[:, None] - np.array([0, 1, 2, 0, 1, 2])[None, :])
    rng = np.random.default_rng(7)
    for n, hs in ((1, 1e-3), (2, 0.85e-3), (7, 1e-3), (1, 0.4e-3)):
        W = hold.interpolation_weights(hs / 3, 3 * n, n * hs)
        for i in range(3 * n):
            a, b = (i + 1) * (hs / 3) / h, n * hs / h
            fit = np.tensordot(C[0], a ** p * b ** -q, axes=1)
            assert np.max(np.abs((fit - W[i]) * scale)) < 1e-10 * max(1.0, np.abs(W[i] * scale).max())
    for _ in range(20):
        b = rng.uniform(0.2, 10.0)
        a = rng.uniform(0.01, 1.0) * b
        W = hold.interpolation_weights(a * h, 1, b * h)[0]
        fit = np.tensordot(C[0], a ** p * b ** -q, axes=1)
        assert np.max(np.abs((fit - W) * scale)) < 1e-10 * max(1.0, np.abs(W * scale).max())
    monkeypatch.setattr(hold, "interpolation_weights",
                        lambda hs, n, d: np.asarray(hold.hold_weights(hs * n, n, d)), raising=False)
    with pytest.raises(ExportError, match="interpolation"):
        export.interpolation_table(h)


def test_model_file_carries_the_library_curvature_term():
    """Reference: rotor_model.solvers.state_space.load_curvature for the stepper's own A and load basis F (what
    CosimRotor's stepper uses, Stepper._curvature): the exported Q for the input matrix [0; M^-1], times F^T,
    gives it to round-off (the curvature is linear in the input matrix; 1e-12 of its largest entry allows for the
    two exponentials' rounding)."""
    nm = export_model()
    info = check_file(nm.data)
    r = info["r"]
    rotor = CosimRotor()
    rotor.initialize(0.0, np.zeros(18))
    st = rotor.stepper
    ref = st._curvature(float(rotor.params["dt_internal"]))          # 2r x 40
    # Q sits after the hold table: find it by its size from the end of the arrays (names and message follow)
    n2 = 2 * r
    nh, ni = info["hold_terms"], info["interp_terms"]
    tail = len(nm.data) - 8 - info["names"] - info["message"]
    q_end = tail - 8 * (2 * ni + 18 * ni)
    Q = np.frombuffer(nm.data[q_end - 8 * 4 * n2 * r:q_end], dtype="<f8").reshape(4, n2, r)
    assert nh > 0
    QF = np.hstack([Q[i] @ st.fast.F.T for i in range(4)])
    assert np.max(np.abs(QF - ref)) < 1e-12 * np.abs(ref).max()


@pytest.mark.slow
def test_variant_rig_file_of_the_test_data(tmp_path):
    """The second rig file of tests/data (other sensors among other changes) through ``build_fmu.py --native
    --rig``: its outputs are the rig's sensors, and the FMU agrees with CosimRotor on that rig file (RTOL) on
    2 s of the study's rotation case."""
    import fmpy
    rig = REPO / "tests" / "data" / "variant_rig.toml"
    if not rig.is_file():
        pytest.skip("tests/data/variant_rig.toml is not in this checkout")
    out = tmp_path / "variant.fmu"
    p = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--native", "--rig", str(rig), "--out", str(out),
                        "--no-simulate"], capture_output=True, text=True, timeout=600, cwd=tmp_path, check=False,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert p.returncode == 0, p.stdout + p.stderr
    t, U, table = study_inputs("fig10_rotations")
    t, U, table = t[:2001], U[:2001], table[:2001]
    ref = library_run(t, U, rig=str(rig))
    res = fmpy.simulate_fmu(str(out), stop_time=float(t[-1]), output_interval=1e-3, input=table, validate=True)
    names = [n for n in res.dtype.names if n != "time"]
    assert names == list(CosimRotor(str(rig)).output_names)
    assert rel_err(as_matrix(res, names), ref) < RTOL
