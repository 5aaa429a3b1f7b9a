"""FMU compliance: the model description, validation, fmpy simulation, and FMU == in-process stepper.

Fast tests (unmarked) check the slave class in this process without building; the others build the FMU
once per session (tests/test_fmu_common.py) and are marked slow.
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from test_fmu_common import (REPO, Slave, build_result, cosim, fmu_path, input_history, input_vrs,
                             run_in_process, scale_of)


def _slave_module():
    """Import fmu_src/onboard_rotor_fmu.py under a private name, not entered in sys.modules, so that a
    later in-process load of the built FMU imports the script packaged in the FMU, not this copy."""
    spec = importlib.util.spec_from_file_location("_onboard_rotor_fmu_under_test",
                                                  REPO / "fmu_src" / "onboard_rotor_fmu.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_slave_registers_exactly_the_interface_table():
    """Reference: rotor_model.cosim.interface_table() (the single source of the interface).

    Names, order, causality, variability and description of the registered variables must equal the
    table's rows exactly (string equality, no tolerance); the start values written to the XML are the
    table's starts to the 16 significant digits pythonfmu writes (relative 1e-15)."""
    mod = _slave_module()
    slave = mod.OnboardRotor(instance_name="t", resources=str(REPO / "fmu_src"))
    xml = slave.to_xml()
    table = cosim.interface_table()
    svs = xml.find("ModelVariables").findall("ScalarVariable")
    assert [sv.get("name") for sv in svs] == [v.name for v in table]
    for sv, v in zip(svs, table):
        assert sv.get("causality") == v.causality
        assert sv.get("variability") == v.variability
        assert sv.get("description") == v.description
        assert v.description.endswith(f"[{v.unit}]" if v.unit else "]"), v.name  # dimensionless: "[-]"
        typed = sv.find(v.type)
        assert typed is not None, v.name
        if v.causality != "output":
            if v.type == "Boolean":
                assert typed.get("start") == str(bool(v.start)).lower()
            else:
                assert float(typed.get("start")) == pytest.approx(v.start, rel=1e-15, abs=0.0)
        for bound in ("min", "max"):
            if getattr(v, bound) is not None:
                assert float(typed.get(bound)) == pytest.approx(getattr(v, bound), rel=1e-15)
    assert [v.name for v in table if v.causality == "input"] == list(cosim.INPUT_NAMES)
    assert [v.name for v in table if v.causality == "output"] == list(cosim.OUTPUT_NAMES)
    assert list(cosim.OUTPUT_NAMES[:4]) == ["D1x", "D1z", "D2x", "D2z"]


def test_slave_module_has_no_physics_names():
    """Reference: the design rule 'no physics in fmu_src' (the slave only adapts rotor_model). The slave may not name
    any rig parameter; everything comes from interface_table(). Exact string search."""
    src = (REPO / "fmu_src" / "onboard_rotor_fmu.py").read_text()
    for v in cosim.interface_table():
        if v.causality == "parameter" or v.name.startswith("base_"):
            assert f'"{v.name}"' not in src and f"'{v.name}'" not in src, v.name


def test_docs_interface_table_is_current():
    """Reference: interface_table() rendered by build_fmu.markdown_table (a golden-file check, exact
    string equality). Regenerate with `python build_fmu.py` (it rewrites the table in docs/fmu.md and
    fmu_src/documentation/index.html)."""
    import build_fmu

    assert build_fmu.docs_are_current(cosim.interface_table()), \
        "docs/fmu.md interface table is stale: run `python build_fmu.py`"


@pytest.mark.slow
def test_build_cli_succeeds_and_validation_is_empty():
    """Reference: fmpy.validation.validate_fmu, which must return an empty list; build_fmu.py must exit 0
    and print the validation result. No tolerance: a list of problems is either empty or not."""
    from fmpy.validation import validate_fmu

    path, out, rc = build_result()
    assert rc == 0, out
    assert "validate_fmu: no problems" in out
    assert validate_fmu(str(path)) == []


@pytest.mark.slow
def test_model_description_capabilities():
    """Reference: the FMU's declared co-simulation capabilities, read back from modelDescription.xml (exact)."""
    with zipfile.ZipFile(fmu_path()) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        names = z.namelist()
        page = z.read("documentation/index.html").decode()
        physics = z.read("documentation/physics.md") if "documentation/physics.md" in names else b""
    cs = root.find("CoSimulation").attrib
    assert root.get("modelName") == "OnboardRotor" and cs["modelIdentifier"] == "OnboardRotor"
    assert cs["needsExecutionTool"] == "false"
    assert cs["canHandleVariableCommunicationStepSize"] == "true"
    assert cs["canGetAndSetFMUstate"] == "true" and cs["canSerializeFMUstate"] == "true"
    assert cs.get("providesDirectionalDerivative", "false") == "false"
    assert cs.get("canInterpolateInputs") == "false"
    de = root.find("DefaultExperiment").attrib
    assert float(de["startTime"]) == 0.0 and float(de["stopTime"]) == 10.0 and float(de["stepSize"]) == 1e-3
    for sv in root.find("ModelVariables"):
        assert sv.get("variability"), sv.get("name")
        assert sv.get("description", "").endswith("]"), sv.get("name")
    assert "documentation/index.html" in names
    # the page cites physics.md: it is in the FMU (a user of the FMU need not have this repository)
    assert "documentation/physics.md" in names and "documentation/physics.md" in page
    assert physics == (REPO / "docs" / "physics.md").read_bytes()
    assert any(n.startswith("resources/rotor_model/") and n.endswith("cosim.py") for n in names)
    bundled = [n for n in names if n.startswith("resources/rotor_model/")]
    kernel = {"resources/rotor_model/_kernel.c", "resources/rotor_model/_kernel.h",   # compiled step: source,
              "resources/rotor_model/_kernel_coeffs.h", "resources/rotor_model/_kernel.so"}   # headers, prebuilt
    assert all(n.endswith(".py") or (n.endswith(".toml") and "/data/" in n) or n in kernel for n in bundled), bundled
    assert kernel <= set(names), "the FMU must carry the prebuilt compiled step (its host needs no compiler)"
    assert not any("__pycache__" in n for n in names)


@pytest.mark.slow
def test_units_on_every_real_variable():
    """Reference: the interface table's units and their SI decomposition (BIPM SI brochure: N = kg m s-2,
    Pa = kg m-1 s-2, deg = pi/180 rad). Every Real variable carries the table's unit, every unit used is
    defined in UnitDefinitions with its base-unit exponents, and fmpy's validation (which checks the unit
    references) is empty (test_build_cli_succeeds_and_validation_is_empty). Exact comparisons."""
    import math

    with zipfile.ZipFile(fmu_path()) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    defs = {u.get("name"): u.find("BaseUnit") for u in root.find("UnitDefinitions")}
    units = {v.name: v.unit for v in cosim.interface_table()}
    n_real = 0
    for sv in root.find("ModelVariables"):
        real = sv.find("Real")
        if real is not None:
            n_real += 1
            assert real.get("unit") == units[sv.get("name")] and real.get("unit") in defs, sv.get("name")
    assert n_real == sum(1 for v in cosim.interface_table() if v.type == "Real")
    expect = {"N": {"kg": "1", "m": "1", "s": "-2"}, "Pa": {"kg": "1", "m": "-1", "s": "-2"},
              "m/s2": {"m": "1", "s": "-2"}, "rad/s": {"rad": "1", "s": "-1"}, "N.s/m": {"kg": "1", "s": "-1"}}
    for unit, exps in expect.items():
        assert {k: v for k, v in defs[unit].attrib.items() if k != "factor"} == exps, unit
    assert float(defs["deg"].get("factor")) == math.pi / 180
    children = [c.tag for c in root]
    assert children.index("UnitDefinitions") == children.index("CoSimulation") + 1   # FMI 2.0 schema order


@pytest.mark.slow
def test_fmu_carries_the_projects_binary_not_pythonfmus():
    """The binary in the FMU is the one compiled from fmu_src/export/pyslave_fmi2.c (pythonfmu's crashes
    hosts; docs/fmu.md): it exports the FMI 2.0 co-simulation functions and none of pythonfmu's C++ symbols;
    no win64 binary of pythonfmu's is shipped."""
    import ctypes

    with zipfile.ZipFile(fmu_path()) as z:
        names = z.namelist()
        so = z.read("binaries/linux64/OnboardRotor.so")
    assert [n for n in names if n.startswith("binaries/")] == ["binaries/linux64/OnboardRotor.so"]
    assert b"PySlaveInstance" not in so                       # pythonfmu's C++ class
    path = fmu_path().parent / "_binary_check.so"
    path.write_bytes(so)
    lib = ctypes.CDLL(str(path))
    for fn in ("fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
               "fmi2GetRealStatus", "fmi2CancelStep", "fmi2FreeInstance", "finalizePythonInterpreter"):
        assert hasattr(lib, fn), fn
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"


@pytest.mark.slow
def test_fmpy_simulate_default_experiment_with_validation():
    """Reference: the default experiment (0-10 s, output every 1 ms) through fmpy.simulate_fmu with
    validate=True: 10,001 rows at t = k*1e-3 (fmpy's own time grid, checked to 1e-9 s, far below the
    1 ms step and above fmpy's last-bit jitter) and finite outputs."""
    import fmpy

    r = fmpy.simulate_fmu(str(fmu_path()), validate=True, output_interval=1e-3)
    assert len(r) == 10001
    np.testing.assert_allclose(r["time"], np.arange(10001) * 1e-3, rtol=0, atol=1e-9)
    for name in cosim.OUTPUT_NAMES:
        assert np.all(np.isfinite(r[name])), name


@pytest.mark.slow
def test_fmpy_cli_simulate_validate(tmp_path):
    """Reference: the `fmpy simulate --validate` command line, which must exit 0 for the default
    experiment and write every result row (to the experiment's stop time, finite values), and the process must exit
    normally. (It used to be retried once after a signal at exit: pythonfmu's binary double-released the slave
    after exceptions; the project's own FMI layer does not, so a crash at exit now fails.)"""
    out = tmp_path / "cli.csv"

    def run():
        if out.exists():
            out.unlink()
        return subprocess.run([sys.executable, "-m", "fmpy", "simulate", "--validate", "--output-file", str(out),
                               str(fmu_path())], capture_output=True, text=True, timeout=900)

    def complete():
        if not out.exists():
            return False
        data = np.genfromtxt(out, delimiter=",", names=True)
        return data.size > 100 and abs(data["time"][-1] - 10.0) < 1e-9 and all(
            np.all(np.isfinite(data[n])) for n in data.dtype.names)

    p = run()
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert complete()


@pytest.mark.slow
def test_fmu_through_fmpy_equals_in_process_stepper():
    """Reference: rotor_model.cosim.CosimRotor stepped in this process with the same t_k = k*h, h and
    inputs. Both paths run the same Python code on the same doubles, so they must agree to round-off:
    rtol 1e-12 on each output, relative to that output's largest magnitude over the run."""
    h, n = 1e-3, 500
    u = input_history(n, h)
    s = Slave().start(0.0, u[0])
    try:
        y_fmu = s.run(u, h)
    finally:
        s.close()
    y_ref = run_in_process(u, h)
    np.testing.assert_allclose(y_fmu, y_ref, rtol=0, atol=1e-12 * scale_of(y_ref).max())
    assert not s.errors(), s.errors()


@pytest.mark.slow
def test_variable_communication_step_size():
    """Reference: the in-process stepper with the same non-uniform sequence of steps (0.1 ms to 3.7 ms,
    plus fmpy-like jitter of a few ulp). FMU and reference run the same code: agreement to 1e-12 relative
    (round-off); every step must return fmi2OK (canHandleVariableCommunicationStepSize)."""
    rng = np.random.default_rng(3)
    hs = rng.choice([1e-4, 2.5e-4, 1e-3, 1e-3 * (1 + 4e-16), 3.7e-3], size=300)
    ts = np.concatenate([[0.0], np.cumsum(hs)[:-1]])
    u = input_history(len(hs), 1e-3)
    s = Slave().start(0.0, u[0])
    rotor = cosim.CosimRotor()
    rotor.initialize(0.0, u[0].tolist())
    y_fmu, y_ref = [], []
    try:
        for t, h, uk in zip(ts, hs, u):
            s.fmu.setReal(input_vrs(), uk.tolist())
            s.fmu.doStep(currentCommunicationPoint=float(t), communicationStepSize=float(h))
            y_fmu.append(s.outputs())
            rotor.do_step(float(t), float(h), uk.tolist())
            y_ref.append(rotor.outputs())
    finally:
        s.close()
    y_fmu, y_ref = np.array(y_fmu), np.array(y_ref)
    np.testing.assert_allclose(y_fmu, y_ref, rtol=0, atol=1e-12 * scale_of(y_ref).max())


@pytest.mark.slow
def test_simulate_fmu_with_structured_input_matches_stepper():
    """Reference: the in-process stepper fed with the values fmpy.simulate_fmu sets. fmpy interpolates
    the structured input linearly and its communication times jitter by a few ulp, so inputs can differ
    from the samples by ~1e-16 relative; the response of the (stable, linear) model to such a
    perturbation is of the same relative order, so rtol 1e-9 of each output's range is ample."""
    import fmpy

    h, n = 1e-3, 300
    u = input_history(n + 1, h)
    sig = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in cosim.INPUT_NAMES])
    sig["time"] = np.arange(n + 1) * h
    for i, name in enumerate(cosim.INPUT_NAMES):
        sig[name] = u[:, i]
    r = fmpy.simulate_fmu(str(fmu_path()), stop_time=n * h, output_interval=h, input=sig,
                          output=list(cosim.OUTPUT_NAMES))
    y_ref = run_in_process(u[:n], h)
    y_fmu = np.column_stack([r[name] for name in cosim.OUTPUT_NAMES])[1:]
    np.testing.assert_allclose(y_fmu, y_ref, rtol=0, atol=1e-9 * scale_of(y_ref).max())


REPEAT_SCRIPT = r"""
import sys, numpy as np, fmpy
runs = [fmpy.simulate_fmu(sys.argv[1], stop_time=0.05, output_interval=1e-3) for _ in range(3)]
names = [n for n in runs[0].dtype.names]
same = all(np.array_equal(r[n], runs[0][n]) for r in runs[1:] for n in names)
print("SAME" if same else "DIFFERENT")
"""


@pytest.mark.slow
def test_repeated_simulate_fmu_in_one_process(tmp_path):
    """Reference: the first of three fmpy.simulate_fmu calls in one fresh process (no rotor_model on
    its path). Each call extracts the FMU into a new directory and deletes it afterwards while Python
    keeps the imported modules; the later calls must still instantiate and give bit-identical results
    (exact equality: same code, same inputs)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run([sys.executable, "-c", REPEAT_SCRIPT, str(fmu_path())], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.strip().splitlines()[-1] == "SAME"
