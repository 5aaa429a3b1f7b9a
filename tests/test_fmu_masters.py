"""Independent masters: libcosimpy (libcosim + FMI Library, C++) and a C host compiled with gcc.

Each runs the built FMU with a prescribed input history and is compared with the same history through
fmpy's FMU2Slave (tests/test_fmu_common.Slave). The C host runs in its own process with libpython
preloaded, as docs/fmu.md tells non-Python hosts to do, and imports the rotor_model copy inside the FMU.
"""
from __future__ import annotations

import os
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest

from test_fmu_common import (MODEL, Slave, cosim, fmu_path, input_history, input_vrs, libpython,
                             model_description, output_vrs, scale_of, site_packages, unzip_dir, REPO)

pytestmark = pytest.mark.slow


def _fmpy_run(u, h):
    s = Slave().start(0.0, u[0])
    try:
        y0 = s.outputs()
        y = s.run(u, h)
    finally:
        s.close()
    return np.vstack([y0, y])


def test_libcosimpy_master_agrees_with_fmpy():
    """Reference: the same input history through fmpy's FMU2Slave. libcosim counts time in integer
    nanoseconds and converts to seconds itself, so its t_k may differ from k*h by an ulp (1 ms is exact
    in ns); inputs are identical doubles. Agreement required: 1e-9 of each output's range, far above
    round-off of a few ulp, far below any modelling effect."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    h, n = 1e-3, 300
    u = input_history(n, h, seed=7)
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path()), instance_name="rotor"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    refs = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ivr = [refs[name] for name in cosim.INPUT_NAMES]
    ovr = [refs[name] for name in cosim.OUTPUT_NAMES]
    for r, value in zip(ivr, u[0]):
        assert ex.real_initial_value(idx, r, float(value))
    y = []
    for k in range(n):
        man.slave_real_values(idx, ivr, u[k].tolist())
        assert ex.step(), f"libcosim step {k} failed"
        y.append(obs.last_real_values(idx, ovr))
    assert ex.status().current_time == n * int(round(h * 1e9))
    y = np.array(y)
    y_ref = _fmpy_run(u, h)[1:]
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * scale_of(y_ref).max())


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not available")
    exe = tmp_path_factory.mktemp("c_host") / "host"
    subprocess.run([gcc, "-O1", "-Wall", "-o", str(exe), str(REPO / "tests" / "c_host" / "host.c"), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


def _write_plan(path, u, h, t0=0.0):
    with open(path, "w") as f:
        f.write(f"{len(cosim.INPUT_NAMES)} {len(cosim.OUTPUT_NAMES)} {len(u)} {t0!r} {h!r}\n")
        f.write(" ".join(map(str, input_vrs())) + "\n" + " ".join(map(str, output_vrs())) + "\n")
        for row in u:
            f.write(" ".join(repr(float(x)) for x in row) + "\n")


def test_c_host_agrees_with_fmpy(c_host, tmp_path):
    """Reference: the same input history through fmpy's FMU2Slave in this process. The C host computes
    t_k = t0 + k*h like the reference, reads the inputs as 17-digit decimals (which round-trip exactly)
    and runs the same Python code in its embedded interpreter, so agreement must be to round-off:
    1e-12 of each output's range. The host must exit 0 (every call fmi2OK, no error logged, clean
    shutdown after finalizePythonInterpreter)."""
    h, n = 1e-3, 300
    u = input_history(n, h, seed=11)
    plan = tmp_path / "plan.txt"
    _write_plan(plan, u, h)
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # the FMU must find rotor_model in its own resources/
    env.update(LD_PRELOAD=str(libpython()), PYTHONPATH=site_packages())
    p = subprocess.run([str(c_host), str(unzip_dir()), MODEL, model_description().guid, str(plan)],
                       capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    rows = np.array([list(map(float, line.split())) for line in p.stdout.splitlines()])
    assert rows.shape == (n + 1, 2 + len(cosim.OUTPUT_NAMES))
    assert np.all(rows[1:, 0] == 0)  # fmi2OK on every step
    np.testing.assert_array_equal(rows[:, 1], np.arange(n + 1) * h)
    y_ref = _fmpy_run(u, h)
    np.testing.assert_allclose(rows[:, 2:], y_ref, rtol=0, atol=1e-12 * scale_of(y_ref).max())


def test_c_host_uses_the_rotor_model_inside_the_fmu(c_host, tmp_path):
    """Reference: the FMU's resources/ directory. With PYTHONPATH holding only the venv's site-packages,
    rotor_model is not importable outside the FMU (the test builds a site directory of symlinks to the
    venv's site-packages without rotor_model, and checks that first), so a clean run of the C host (exit
    status 0, no error logged) shows the FMU runs on its bundled copy."""
    # a site directory holding everything of the venv's site-packages except rotor_model (symlinks), so that
    # the package is importable only from the FMU's resources/ even when it is installed (as in CI)
    iso = tmp_path / "site"
    iso.mkdir()
    for entry in Path(site_packages()).iterdir():
        if not entry.name.startswith(("rotor_model", "onboard_rotor", "__editable__", "_onboard")):
            (iso / entry.name).symlink_to(entry)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(iso), PYTHONNOUSERSITE="1")
    probe = subprocess.run([sys.executable, "-S", "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                            "import importlib.util; sys.exit(importlib.util.find_spec('rotor_model') is not None)",
                            str(iso)], env=env, cwd=tmp_path)
    assert probe.returncode == 0, "rotor_model is still importable outside the FMU"
    u = input_history(5, 1e-3)
    plan = tmp_path / "plan.txt"
    _write_plan(plan, u, 1e-3)
    p = subprocess.run([str(c_host), str(unzip_dir()), MODEL, model_description().guid, str(plan)],
                       capture_output=True, text=True, env={**env, "LD_PRELOAD": str(libpython())},
                       cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "LOG 3" not in p.stderr and "LOG 4" not in p.stderr
