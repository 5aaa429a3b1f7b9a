"""The study's scenarios (scenarios/): shortened runs through the FMU against the in-process stepper, the stored
references, and the study's qualitative findings where the physics makes them hold.

References and tolerances:

* FMU (fmpy) vs :class:`~rotor_model.cosim.CosimRotor` in process: the same stepper code, the same communication
  points t_k = k h and the same input samples (fmpy interpolates linearly and applies the samples themselves at
  the communication points) -> equal to round-off. Observed: bitwise equal; tolerance 1e-10 of each channel's
  peak, room for fmpy's step-size jitter in the last bits.
* Stored references (scenarios/data/*_reference.csv, regenerate with ``python scenarios/run_all.py
  --regenerate-references``): written with 10 significant digits (5e-11 relative) from a run on another machine
  (different BLAS round-off in the matrix exponential and the modal reduction, ~1e-12 relative, not amplified by
  this stable, damped system); tolerance 1e-7 of each channel's peak over the compared window. The runs are causal,
  so the first T seconds of the stored 10-s run must equal a fresh T-second run. Any physics change moves them by
  far more (>= 1e-4).
* Findings: the base-induced part of the response (run minus the fixed-base run at the same speed).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.append(str(REPO))
sys.path.append(str(REPO / "tests"))

from scenarios import common  # noqa: E402
from scenarios import fig07_frf  # noqa: E402
from scenarios import fig08_unbalance  # noqa: E402
from scenarios import fig09_translations  # noqa: E402
from scenarios import fig10_rotations  # noqa: E402
from scenarios import fig11_impact_x_rot_z  # noqa: E402
from scenarios import fig12_rot_x_impacts_z  # noqa: E402
from scenarios import run_all  # noqa: E402

TIME_CASES = (fig09_translations, fig10_rotations, fig11_impact_x_rot_z, fig12_rot_x_impacts_z)
SHORT = 0.5          #: [s] stop time of the CI runs
FINDINGS_STOP = 2.0  #: [s] long enough for the Fig. 9/10 ramps (they end by 1.5 s)
RTOL_SAME_PATH = 1e-10
RTOL_REFERENCE = 1e-7


@pytest.fixture(scope="session")
def fmu():
    import test_fmu_common  # builds the FMU once per session (shared with the other FMU tests)
    return test_fmu_common.fmu_path()


def _scale(a, channels):
    return {c: max(float(np.max(np.abs(a[c]))), 1e-12) for c in channels}


def _assert_close(a, b, channels, rtol, what):
    s = _scale(b, channels)
    n = min(a.size, b.size)
    for c in channels:
        err = float(np.max(np.abs(a[c][:n] - b[c][:n])))
        assert err <= rtol * s[c], f"{what}: {c} differs by {err:.3g} m (> {rtol:g} x peak {s[c]:.3g} m)"


# ---- fast, library only --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mod", TIME_CASES + (fig08_unbalance,), ids=lambda m: m.__name__)
def test_input_table_is_consistent(mod):
    """Inputs: 'time' first, the 18 names in order, derivatives analytic (checked by central differences)."""
    scn = mod.scenario()
    u = common.input_table(scn, 1.0, 1e-5)
    assert u.dtype.names == ("time",) + common.INPUT_NAMES
    h = 1e-5  # central-difference error (w h)^2/6 ~ 2e-7 at the spin frequency
    for a in common.AXES:
        v, d, dd = u[f"base_{a}"], u[f"base_{a}_dot"], u[f"base_{a}_ddot"]
        sc = max(np.max(np.abs(d)), 1e-30)
        # smooth except at pulse/ramp edges (where the acceleration jumps): compare on the median
        fd = (v[2:] - v[:-2]) / (2 * h)
        assert np.median(np.abs(fd - d[1:-1])) <= 1e-5 * sc
        sc2 = max(np.max(np.abs(dd)), 1e-30)
        fd2 = (d[2:] - d[:-2]) / (2 * h)
        assert np.median(np.abs(fd2 - dd[1:-1])) <= 1e-4 * sc2


@pytest.mark.parametrize("mod", TIME_CASES + (fig08_unbalance,), ids=lambda m: m.__name__)
def test_input_csv_roundtrip_and_stored_inputs(mod, tmp_path):
    """The input CSV reproduces the floats exactly; the stored (decimated) inputs equal the signals."""
    scn = mod.scenario()
    u = common.input_table(scn, 0.3)
    back = common.read_inputs_csv(common.write_inputs_csv(u, tmp_path / "u.csv"))
    for n in u.dtype.names:
        assert np.array_equal(back[n], u[n]), n
    stored = common.read_inputs_csv(common.DATA / f"{scn.name}_inputs.csv")
    fresh = common.input_table(scn)[::int(round(common.REFERENCE_INTERVAL / common.STEP))]
    assert stored.size == fresh.size
    for n in u.dtype.names:
        np.testing.assert_allclose(stored[n], fresh[n], rtol=1e-14, atol=1e-300, err_msg=n)


@pytest.mark.parametrize("mod", TIME_CASES + (fig08_unbalance,), ids=lambda m: m.__name__)
def test_library_matches_stored_reference(mod):
    """In-process run (0.5 s) vs the first 0.5 s of the stored 10-s FMU reference (tolerance: module docstring)."""
    scn = mod.scenario()
    lib = common.run_library(scn, SHORT)
    ref = common.read_reference(scn.name)
    ref = ref[ref["time"] <= SHORT + 1e-9]
    every = int(round(common.REFERENCE_INTERVAL / common.STEP))
    lib = lib[::every]
    assert np.allclose(lib["time"], ref["time"], rtol=0, atol=1e-12)
    _assert_close(lib, ref, common.PROBES, RTOL_REFERENCE, f"{scn.name} library vs stored reference")


def test_fig07_frf_matches_stored_reference():
    """FRFs (direct solves per frequency, round-off ~1e-12) vs the stored 10-digit table: rtol 1e-8."""
    fresh = fig07_frf.reference_table()
    names, cols = common._read(common.DATA / "fig07_frf_reference.csv")
    for i, n in enumerate(names):
        sc = np.max(np.abs(fresh[n]))
        assert np.max(np.abs(cols[:, i] - fresh[n])) <= 1e-8 * sc, n


def test_fig07_frf_resonances_are_the_lightly_damped_modes():
    """Cross-check of two paths: each FRF's largest resonance lies within 0.5 Hz (two grid steps plus the
    damping shift of the peak) of a damped frequency of the modal solver at rest with zeta < 5 % (the undamped
    13.2 Hz pair of docs/rig_assumptions.md is overdamped by the bearing dashpots and shows no peak)."""
    from rotor_model import build_model, default_rig, modal

    r = modal(build_model(default_rig()), 0.0)
    light = [f for f, z in zip(r.damped_frequency_hz, r.damping_ratio) if z < 0.05 and f < 250]
    k = fig07_frf.key_numbers(fig07_frf.compute())
    for ch in ("D2x->D2x", "D2z->D2z"):
        top = max(k[ch]["resonances"], key=lambda q: q["abs_m_per_N"])["frequency_hz"]
        assert min(abs(top - f) for f in light) < 0.5, (ch, top, light)


# ---- through the FMU (slow: builds the FMU once per session) ------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("mod", TIME_CASES + (fig08_unbalance,), ids=lambda m: m.__name__)
def test_fmu_matches_library(fmu, mod):
    scn = mod.scenario()
    a = common.run_fmu(scn, fmu, SHORT)
    b = common.run_library(scn, SHORT)
    assert a.size == b.size == int(round(SHORT / common.STEP)) + 1
    assert np.array_equal(a["time"], b["time"])
    _assert_close(a, b, [n for n in b.dtype.names if n != "time"], RTOL_SAME_PATH, f"{scn.name} FMU vs library")


@pytest.mark.slow
@pytest.mark.parametrize("mod", TIME_CASES, ids=lambda m: m.__name__)
def test_fmu_matches_stored_reference(fmu, mod):
    scn = mod.scenario()
    res = common.run_fmu(scn, fmu, 1.0)[::int(round(common.REFERENCE_INTERVAL / common.STEP))]
    ref = common.read_reference(scn.name)
    ref = ref[ref["time"] <= 1.0 + 1e-9]
    _assert_close(res, ref, common.PROBES, RTOL_REFERENCE, f"{scn.name} FMU vs stored reference")


@pytest.mark.slow
def test_fig08_fmu_1x_equals_steady_solution(fmu, tmp_path):
    """Fixed-base FMU run: the 1X amplitude fitted on [1, 2] s equals the frequency-domain steady amplitude to 1 %
    (first-order-hold error ~9e-4 at 1 ms, physics.md 7.3, plus what is left of the start transient)."""
    d = fig08_unbalance.run(tmp_path, fmu, 2.0, figures=False)
    for c, v in d["probes"].items():
        assert abs(v["fmu_over_steady"] - 1) < 0.01, (c, v["fmu_over_steady"])
        assert abs(v["fmu_mean_m"] - v["static_sag_m"]) < 0.01 * v["steady_1x_amplitude_m"] + 1e-9, c


def _induced(fmu, scn, stop):
    res = common.run_fmu(scn, fmu, stop)
    base = common.run_fmu(common.fixed_base(scn), fmu, stop)
    return {c: float(np.max(np.abs(res[c] - base[c]))) for c in common.PROBES}


@pytest.mark.slow
@pytest.mark.parametrize("mod,stop", [(fig09_translations, FINDINGS_STOP), (fig12_rot_x_impacts_z, 1.0)],
                         ids=["fig09", "fig12"])
def test_z_response_larger_than_x(fmu, mod, stop):
    """Study, Figs. 9 and 12: z_s > x_s (here from B1's kzz = kxx/4.75 and dzz = dxx/9.4, and for Fig. 12 from the
    excitation acting in the vertical plane)."""
    p = _induced(fmu, mod.scenario(), stop)
    assert p["D1z"] > 1.5 * p["D1x"] and p["D2z"] > 1.5 * p["D2x"], p


@pytest.mark.slow
def test_overhung_disk_larger_under_base_rotation(fmu):
    """Study, Fig. 10: D2 (overhung, farthest from O_s) responds more than D1 to the base rotations."""
    p = _induced(fmu, fig10_rotations.scenario(), FINDINGS_STOP)
    assert p["D2x"] > 1.5 * p["D1x"] and p["D2z"] > 1.5 * p["D1z"], p


@pytest.mark.slow
@pytest.mark.parametrize("axis,cross,direct", [("rz", "z", "x"), ("rx", "x", "z")])
def test_cross_plane_response_is_gyroscopic(fmu, axis, cross, direct):
    """A pure base rotation about z_s (x_s) drives the other plane z_s (x_s) only through the gyroscopic moment
    I_p Omega omega: ~0 at rotor_speed = 0 (only O(omega^2) parametric terms, omega <= 0.32 rad/s), finite at 992
    rpm. The in-plane response is direct (Euler inertia of the base rotation) and does not vanish at rest -- for a
    rotation about z_s that in-plane response is x_s, so 'x_s vanishes at zero spin' holds for rotations about x_s,
    not about z_s (see the report)."""
    p0 = _induced(fmu, run_all.single_axis(axis, 0.0), FINDINGS_STOP)
    pn = _induced(fmu, run_all.single_axis(axis, common.SPEED_RPM), FINDINGS_STOP)
    for d in ("D1", "D2"):
        assert p0[d + cross] < 1e-3 * pn[d + cross], (d, p0, pn)
        assert pn[d + cross] > 1e-6  # a visible gyroscopic response at 992 rpm (> 1 um)
        assert p0[d + direct] > 0.5 * pn[d + direct]  # the direct response does not need spin


@pytest.mark.slow
def test_gravity_does_not_change_the_dynamic_response(fmu):
    """The study attributes Fig. 9's z > x to gravity; in the linear model gravity only shifts the equilibrium:
    base-induced responses with and without gravity agree to round-off (1e-9 relative)."""
    s = fig09_translations.scenario()
    on = _induced(fmu, s, 1.0)
    off = _induced(fmu, s.with_parameters(gravity_on=False), 1.0)
    for c in common.PROBES:
        assert abs(on[c] - off[c]) <= 1e-9 * on[c], (c, on[c], off[c])


@pytest.mark.slow
def test_scenario_script_runs_from_the_command_line(fmu, tmp_path):
    p = subprocess.run([sys.executable, str(REPO / "scenarios" / "fig11_impact_x_rot_z.py"), "--stop-time", "0.2",
                        "--out", str(tmp_path), "--fmu", str(fmu)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    for f in ("fig11_impact_x_rot_z_inputs.csv", "fig11_impact_x_rot_z_results.csv", "fig11_impact_x_rot_z.png"):
        assert (tmp_path / f).is_file(), f
    res = common.read_results_csv(tmp_path / "fig11_impact_x_rot_z_results.csv")
    assert res.size == 201 and res.dtype.names[:5] == ("time", "D1x", "D1z", "D2x", "D2z")


@pytest.mark.slow
def test_run_all_writes_report(fmu, tmp_path):
    s = run_all.run_all(tmp_path, fmu, stop_time=0.3, figures=True, checks=False)
    text = (tmp_path / "report.md").read_text()
    for name in ("fig07_frf_D2x.png", "fig08_unbalance.png", "fig09_translations.png", "fig10_rotations.png",
                 "fig11_impact_x_rot_z.png", "fig12_rot_x_impacts_z.png"):
        assert f"({name})" in text and (tmp_path / name).is_file(), name
    assert "tau = 50 ms" in text  # the impact durations are stated
    assert set(s["cases"]) == {"fig07_frf", "fig08_unbalance", "fig09_translations", "fig10_rotations",
                               "fig11_impact_x_rot_z", "fig12_rot_x_impacts_z"}


_FMPY_LOGGER_SCRIPT = r"""
import ctypes, gc, sys
sys.path.insert(0, sys.argv[1])
import fmpy.fmi2 as F
from fmpy.logging import addLoggerProxy
from scenarios.common import _restore_fmpy_logger

# what fmpy.simulate_fmu(logger=...) does: its callback becomes fmpy's one process-wide log target, and the
# ctypes wrapper behind it is freed when the call returns
def _scratch():
    seen = []
    cb = F.fmi2CallbackFunctions()
    cb.logger = F.fmi2CallbackLoggerTYPE(lambda e, i, s, c, m: seen.append(m))
    addLoggerProxy(ctypes.byref(cb))
_scratch()
gc.collect()
_restore_fmpy_logger()
# an FMU logging through fmpy's default callbacks after that (here: the callback called as an FMU calls it)
F.defaultCallbacks.logger(None, b"inst", 3, b"logStatusError", b"reached %s", b"the live printer")
"""


def test_fmpy_log_target_is_restored_after_a_run_with_a_logger(tmp_path):
    """Regression: after ``run_fmu(messages=...)`` (fmpy ``simulate_fmu(logger=...)``), fmpy's native log formatter
    pointed at a freed ctypes wrapper, and the next FMU message through fmpy's default callbacks crashed the
    process (SIGSEGV inside fmpy's logging library, seen in the slow tier). Reference: fmpy's own printer, which
    writes ``[ERROR] <message>``; run in a subprocess so that a crash fails this test instead of the session."""
    p = subprocess.run([sys.executable, "-c", _FMPY_LOGGER_SCRIPT, str(REPO)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    assert "[ERROR] reached the live printer" in p.stdout
