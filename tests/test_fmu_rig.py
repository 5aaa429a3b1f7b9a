"""`build_fmu.py --rig FILE --out PATH`: an FMU for another rig file (tests/data/variant_rig.toml: other bearing
stiffnesses, disk positions and sensors), its interface, documentation and results through fmpy.

References: the rig file itself (parameter start values, sensor names) and the in-process stepper
``CosimRotor(rig file)`` driven with the same inputs. fmpy interpolates the structured input linearly and its
communication times jitter by a few ulp, so inputs can differ from the samples by ~1e-16 relative; the (stable,
linear) model's response to that is of the same relative order, so 1e-9 of each output's range is ample."""
from __future__ import annotations

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_fmu_common import REPO, cosim, fmu_path, input_history, package_root, scale_of

pytestmark = pytest.mark.slow

VARIANT = REPO / "tests" / "data" / "variant_rig.toml"
H = 1e-3
_BUILT: dict = {}


def variant_fmu() -> Path:
    if "fmu" not in _BUILT:
        out = Path(tempfile.mkdtemp(prefix="onboard_rotor_variant_")) / "sub" / "Variant.fmu"
        p = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--rig", str(VARIANT), "--out", str(out),
                            "--package", str(package_root()), "--no-write-docs"], capture_output=True, text=True,
                           timeout=1200)
        _BUILT["fmu"] = (out, p.returncode, p.stdout + p.stderr)
    out, rc, log = _BUILT["fmu"]
    assert rc == 0 and out.is_file(), f"build_fmu.py --rig failed ({rc}):\n{log}"
    return out


def _rig():
    from rotor_model.rig import load_rig

    return load_rig(VARIANT)


def test_variant_rig_differs_from_the_default():
    """The test rig must really be another rig: other sensors, disk nodes and bearing stiffnesses."""
    from rotor_model.rig import load_rig

    a, b = load_rig(None), _rig()
    assert [s.name for s in a.sensors] != [s.name for s in b.sensors]
    assert [d.node for d in a.disks] != [d.node for d in b.disks]
    assert a.get("bearing1.kxx") != b.get("bearing1.kxx")


def test_variant_fmu_interface_is_the_rigs():
    """Reference: interface_table(variant rig): the same variables in the same order, outputs led by the rig's
    sensors, parameter start values equal to the rig file's values; fmpy's validation is empty."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    fmu = variant_fmu()
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    table = cosim.interface_table(_rig())
    assert [v.name for v in md.modelVariables] == [v.name for v in table]
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outs[:3] == ["D1x", "D2z", "MIDx"]
    starts = {v.name: v.start for v in md.modelVariables}
    assert float(starts["bearing1.kxx"]) == _rig().get("bearing1.kxx") == 1733.54e3


def test_variant_fmu_carries_its_rig_and_assumptions():
    """The rig file goes into resources/ (what the slave loads) and documentation/ (byte-identical), and the
    documentation page lists the rig's assumptions."""
    with zipfile.ZipFile(variant_fmu()) as z:
        text = VARIANT.read_bytes()
        assert z.read("resources/rig.toml") == text
        assert z.read("documentation/rig.toml") == text
        page = z.read("documentation/index.html").decode()
    assert "TEST VARIANT" in page and "variant_rig.toml" in page


def _simulate(fmu: Path, u: np.ndarray):
    import fmpy
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    t = np.arange(len(u)) * H
    sig = np.zeros(len(u), dtype=[("time", float)] + [(n, float) for n in cosim.INPUT_NAMES])
    sig["time"] = t
    for j, n in enumerate(cosim.INPUT_NAMES):
        sig[n] = u[:, j]
    r = fmpy.simulate_fmu(str(fmu), stop_time=t[-1], output_interval=H, input=sig, output=outs, validate=False)
    return outs, np.column_stack([r[n] for n in outs])


def _reference(rig_file, u: np.ndarray) -> np.ndarray:
    """CosimRotor stepped as fmpy steps the FMU (inputs u[k] at t_k); outputs after each step."""
    rotor = cosim.CosimRotor(rig_file)
    rotor.initialize(0.0, u[0].tolist())
    out = []
    for k in range(len(u) - 1):
        rotor.do_step(k * H, H, u[k].tolist())
        out.append(rotor.outputs())
    return np.array(out)


def test_variant_fmu_through_fmpy_equals_the_stepper_and_runs_beside_the_default():
    """Both FMUs in one process (same slave module and package names): each equals its own in-process
    stepper to round-off, and the two differ (so the variant's rig really is the one running)."""
    u = input_history(60, H)
    outs_v, y_v = _simulate(variant_fmu(), u)
    outs_d, y_d = _simulate(fmu_path(), u)
    _, y_v2 = _simulate(variant_fmu(), u)       # again after the default one: no state carried over
    ref_v, ref_d = _reference(str(VARIANT), u), _reference(None, u)
    assert outs_v == [v.name for v in cosim.interface_table(_rig()) if v.causality == "output"]
    for y, ref in ((y_v[1:], ref_v), (y_d[1:], ref_d)):      # per output: displacements and forces differ
        err = np.max(np.abs(y - ref), axis=0) / scale_of(ref)
        assert err.max() <= 1e-9, err
    np.testing.assert_array_equal(y_v2, y_v)
    d1x = outs_d.index("D1x"), outs_v.index("D1x")
    assert np.max(np.abs(y_d[:, d1x[0]] - y_v[:, d1x[1]])) > 1e-3 * np.max(np.abs(y_d[:, d1x[0]]))


def test_bad_rig_file_fails_the_build_with_its_message(tmp_path):
    """A rig file the loader rejects: build_fmu.py exits non-zero and prints the loader's message."""
    bad = tmp_path / "bad.toml"
    bad.write_text(VARIANT.read_text().replace("kxx = 1733.54e3", "kxx = -5.0"))
    p = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--rig", str(bad), "--out",
                        str(tmp_path / "x.fmu"), "--no-write-docs", "--no-simulate"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode != 0 and "bad.toml" in p.stderr and "kxx" in p.stderr, p.stderr
    assert not (tmp_path / "x.fmu").exists()
