"""Shared machinery of the study's scenarios (pipeline: signals -> input CSV -> **FMU via fmpy** -> results CSV,
figure, key numbers).

A :class:`Scenario` describes one base-excitation case of the reference study (Figs. 9-12): the base motion per
axis as :mod:`rotor_model.signals` (analytic value, first and second derivative), the FMU parameters it sets and
the assumptions it makes (signal shapes, impact durations, amplitudes; the study gives amplitudes only).

Two paths run a scenario with identical inputs:

* :func:`run_fmu` -- the product: ``fmpy.simulate_fmu`` on ``dist/OnboardRotor.fmu`` with
  ``output_interval = step`` and ``input =`` a structured array (``time`` first, then the 18 input names)
  sampled at the communication points ``t_k = k * step`` (fmpy interpolates linearly, so at the communication
  points it applies the samples themselves);
* :func:`run_library` -- the in-process reference: :class:`rotor_model.cosim.CosimRotor` stepped with the same
  communication points (``t_k = k * step``, ``h_k = t_{k+1} - t_k``, as fmpy computes them) and the same samples.

Both return a structured array ``time, <outputs of the FMU>`` (rows at ``t_k``, the first at the start time after
initialisation). Key numbers (:func:`key_numbers`) are taken on the disk probes D1x, D1z, D2x, D2z relative to the
static equilibrium the run starts from (gravity sag removed), so that x_s and z_s are comparable.

Units: SI everywhere (m, rad, s); figures show mm.
"""
from __future__ import annotations

import argparse
import csv
import logging
import math
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
if str(REPO) not in sys.path:
    sys.path.append(str(REPO))  # appended: an explicit PYTHONPATH wins

from rotor_model.base_motion import AXES, INPUT_NAMES  # noqa: E402
from rotor_model.signals import base_motion  # noqa: E402

log = logging.getLogger("scenarios")

DATA = HERE / "data"
DEFAULT_FMU = REPO / "dist" / "OnboardRotor.fmu"
DEFAULT_OUT = REPO / "results" / "scenarios"
#: the study's runs: 992 rpm, 10 s, output every 1 ms
SPEED_RPM = 992.0
STOP_TIME = 10.0
STEP = 1e-3
#: the spin frequency N/60 [Hz] and the study's Lambda [rad] (physics.md 6.3 remarks: Eqs. 9-10)
SPIN_HZ = SPEED_RPM / 60.0
LAMBDA = 0.1
#: disk probes (the study's D1H, D1V, D2H, D2V)
PROBES = ("D1x", "D1z", "D2x", "D2z")
#: reference files are decimated to this interval [s]
REFERENCE_INTERVAL = 0.01
#: significant digits in the stored reference files
REFERENCE_DIGITS = 10


@dataclass(frozen=True)
class Scenario:
    """One base-excitation case.

    Parameters
    ----------
    name : str
        File stem (``fig09_translations`` ...).
    figure : str
        The study's figure, e.g. ``"Fig. 9"``.
    title : str
        One-line description.
    axes : dict
        Axis name (``x, y, z`` translations of the base origin [m]; ``rx`` = theta_s about x_s, ``ry`` = phi_s
        about the shaft axis, ``rz`` = psi_s about the vertical z_s [rad]) -> signal ``t -> (v, v', v'')``.
    assumptions : tuple of str
        Every choice the study leaves open (signal shapes, impact instants and durations, amplitudes).
    parameters : dict
        FMU parameters set as start values (default: the rig's; ``rotor_speed`` [rad/s] etc.).
    stop_time, step : float
        Default end time and communication step [s].
    """

    name: str
    figure: str
    title: str
    axes: dict
    assumptions: tuple = ()
    parameters: dict = field(default_factory=dict)
    stop_time: float = STOP_TIME
    step: float = STEP

    def motion(self):
        """The 18-input callable ``t -> (n, 18)`` (columns :data:`INPUT_NAMES`)."""
        return base_motion(**self.axes)

    def with_parameters(self, **params) -> "Scenario":
        from dataclasses import replace
        return replace(self, parameters={**self.parameters, **params})


# ---- inputs ------------------------------------------------------------------------------------------------------
def time_grid(stop_time: float, step: float) -> np.ndarray:
    """Communication points ``t_k = k * step``, k = 0..n (the same floats fmpy computes)."""
    n = int(round(stop_time / step))
    if n < 1 or abs(n * step - stop_time) > 1e-9 * max(stop_time, 1.0):
        raise ValueError(f"stop time: expected a positive multiple of the step {step:g} s, got {stop_time!r}")
    return np.arange(n + 1) * step


def input_table(scenario: Scenario, stop_time: float | None = None, step: float | None = None) -> np.ndarray:
    """Structured array ``time, base_x, base_x_dot, ..., base_rz_ddot`` at ``t_k = k * step`` (fmpy's ``input=``)."""
    step = scenario.step if step is None else step
    t = time_grid(scenario.stop_time if stop_time is None else stop_time, step)
    U = scenario.motion()(t)
    arr = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    arr["time"] = t
    for i, n in enumerate(INPUT_NAMES):
        arr[n] = U[:, i]
    return arr


def write_inputs_csv(table: np.ndarray, path, digits: int = 17, every: int = 1) -> Path:
    """Input CSV: ``time_s`` and the 18 inputs [m, m/s, m/s2, rad, rad/s, rad/s2]; ``digits`` significant digits
    (17: the file reproduces the floats exactly); ``every``: keep every n-th row."""
    names = ["time_s"] + list(INPUT_NAMES)
    return _write(path, names, [table[n] for n in table.dtype.names], digits, every)


def read_inputs_csv(path) -> np.ndarray:
    """Read an input CSV back into fmpy's structured-array form (field ``time`` first)."""
    names, cols = _read(path)
    if names[0] != "time_s" or tuple(names[1:]) != INPUT_NAMES:
        raise ValueError(f"{path}: expected columns time_s, {', '.join(INPUT_NAMES)}; got {', '.join(names)}")
    arr = np.zeros(cols.shape[0], dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    for i, n in enumerate(arr.dtype.names):
        arr[n] = cols[:, i]
    return arr


def _write(path, names, columns, digits, every=1) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fmt = f"%.{digits}g"
    data = np.column_stack(columns)[::every]
    with open(p, "w", newline="") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, data, fmt=fmt, delimiter=",")
    return p


def _read(path):
    p = Path(path)
    with open(p) as f:
        names = next(csv.reader(f))
    data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    return names, data


# ---- runs --------------------------------------------------------------------------------------------------------
def _start_values(scenario: Scenario) -> dict:
    return dict(scenario.parameters)


def run_fmu(scenario: Scenario, fmu_path=DEFAULT_FMU, stop_time: float | None = None, step: float | None = None,
            inputs: np.ndarray | None = None, validate: bool = False, messages: list | None = None) -> np.ndarray:
    """Run ``scenario`` through the FMU with ``fmpy.simulate_fmu`` (communication step = output interval = step).

    ``inputs`` (default: :func:`input_table`) must be sampled at the communication points. Returns fmpy's
    structured result (``time`` and every output). ``validate`` is off by default: the build validates the FMU.
    ``messages``: if a list, the FMU's log messages (status >= warning) are appended to it as text (the FMU logs
    the linear-range validity warnings there; logging is switched on only then).
    """
    from rotor_model.errors import require
    fmpy = require("fmpy", "fmu")

    step = scenario.step if step is None else float(step)
    stop_time = scenario.stop_time if stop_time is None else float(stop_time)
    u = input_table(scenario, stop_time, step) if inputs is None else inputs
    fmu_path = Path(fmu_path)
    if not fmu_path.is_file():
        raise FileNotFoundError(f"FMU {fmu_path} not found: build it with `python build_fmu.py`")
    kw = {}
    if messages is not None:
        def _log(env, instance, status, category, message):
            if status >= 1:
                messages.append(message.decode(errors="replace"))
        kw = {"debug_logging": True, "logger": _log}
    try:
        return fmpy.simulate_fmu(str(fmu_path), start_time=0.0, stop_time=stop_time, output_interval=step,
                                 input=u, start_values=_start_values(scenario), validate=validate, **kw)
    finally:
        if kw:
            _restore_fmpy_logger()


_LIVE_CALLBACKS = []


def _restore_fmpy_logger():
    """Point fmpy's native log formatter back at a callback that lives as long as the process.

    fmpy formats FMU log messages in a small C library that keeps ONE process-wide pointer to the Python logger
    of the last ``simulate_fmu(logger=...)`` call; the ctypes wrapper behind that pointer is freed when the call
    returns. Any FMU that logs later in the same process through fmpy's default callbacks then jumps into freed
    memory and kills the host (seen as SIGSEGV/SIGILL in a test run: a scenario run with a logger, then another
    FMU logging an error). Re-registering a wrapper of fmpy's own printer that is never freed restores the state
    fmpy has after import."""
    import ctypes

    import fmpy.fmi2 as F
    from fmpy.logging import addLoggerProxy
    if not _LIVE_CALLBACKS:
        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(F.printLogMessage)
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        _LIVE_CALLBACKS.append(cb)
    cb = F.fmi2CallbackFunctions()          # a scratch copy: addLoggerProxy rewrites the struct it is given
    cb.logger = _LIVE_CALLBACKS[0].logger
    _LIVE_CALLBACKS.append(cb)
    addLoggerProxy(ctypes.byref(cb))
    del _LIVE_CALLBACKS[1:]


def run_library(scenario: Scenario, stop_time: float | None = None, step: float | None = None,
                inputs: np.ndarray | None = None) -> np.ndarray:
    """The in-process reference: :class:`~rotor_model.cosim.CosimRotor` stepped as fmpy steps the FMU."""
    from rotor_model.cosim import CosimRotor

    step = scenario.step if step is None else float(step)
    stop_time = scenario.stop_time if stop_time is None else float(stop_time)
    u = input_table(scenario, stop_time, step) if inputs is None else inputs
    U = np.column_stack([u[n] for n in INPUT_NAMES])
    t = u["time"]
    rotor = CosimRotor()
    for k, v in _start_values(scenario).items():
        rotor.set_parameter(k, v)
    rotor.initialize(float(t[0]), U[0])
    names = rotor.output_names
    out = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    Y = np.empty((t.size, len(names)))
    Y[0] = rotor.outputs()
    for k in range(t.size - 1):
        rotor.do_step(float(t[k]), float(t[k + 1] - t[k]), U[k])
        Y[k + 1] = rotor.outputs()
    out["time"] = t
    for i, n in enumerate(names):
        out[n] = Y[:, i]
    return out


def write_results_csv(result: np.ndarray, path, digits: int = 12, every: int = 1, names=None) -> Path:
    """Results CSV: ``time_s`` and the outputs (SI; probe displacements relative to the base [m])."""
    names = [n for n in result.dtype.names if n != "time"] if names is None else list(names)
    return _write(path, ["time_s"] + names, [result["time"]] + [result[n] for n in names], digits, every)


def read_results_csv(path) -> np.ndarray:
    names, cols = _read(path)
    if names[0] != "time_s":
        raise ValueError(f"{path}: expected the first column time_s, got {names[0]}")
    arr = np.zeros(cols.shape[0], dtype=[("time", float)] + [(n, float) for n in names[1:]])
    for i, n in enumerate(arr.dtype.names):
        arr[n] = cols[:, i]
    return arr


# ---- key numbers -------------------------------------------------------------------------------------------------
def spectrum_peaks(t: np.ndarray, y: np.ndarray, n_peaks: int = 3, f_min: float = 0.2):
    """Largest local maxima of the Hann-windowed amplitude spectrum of ``y - mean`` above ``f_min`` [Hz].

    Returns [(frequency_hz, amplitude_m)], amplitude corrected for the window (a pure sine of amplitude a gives
    about a at its frequency; resolution 1/T Hz).
    """
    n = y.size
    if n < 8:
        return []
    dt = float(t[1] - t[0])
    w = np.hanning(n)
    Y = np.abs(np.fft.rfft((y - y.mean()) * w)) * 2 / w.sum()
    f = np.fft.rfftfreq(n, dt)
    ok = f >= f_min
    idx = [i for i in range(1, len(Y) - 1) if ok[i] and Y[i] >= Y[i - 1] and Y[i] > Y[i + 1]]
    idx.sort(key=lambda i: -Y[i])
    return [(float(f[i]), float(Y[i])) for i in idx[:n_peaks]]


def key_numbers(result: np.ndarray, channels=PROBES, baseline: np.ndarray | None = None) -> dict:
    """Per probe [m, s, Hz]: the static value at the start, the peak |deviation| from it, the peak-to-peak and the
    FFT peaks of the total response; with ``baseline`` (the fixed-base run at the same speed: unbalance response
    and start transient) also those of the base-induced part ``result - baseline``."""
    t = result["time"]
    out = {}
    for c in channels:
        y = result[c]
        d = y - y[0]
        i = int(np.argmax(np.abs(d)))
        peaks = spectrum_peaks(t, y)
        k = {"static_m": float(y[0]), "peak_m": float(abs(d[i])), "peak_time_s": float(t[i]),
             "peak_to_peak_m": float(np.ptp(y)), "dominant_frequency_hz": peaks[0][0] if peaks else None,
             "spectrum_peaks": [{"frequency_hz": f, "amplitude_m": a} for f, a in peaks]}
        if baseline is not None:
            e = y - baseline[c][:y.size]
            j = int(np.argmax(np.abs(e)))
            pk = spectrum_peaks(t, e)
            k.update({"induced_peak_m": float(abs(e[j])), "induced_peak_time_s": float(t[j]),
                      "induced_peak_to_peak_m": float(np.ptp(e)),
                      "induced_dominant_frequency_hz": pk[0][0] if pk else None,
                      "induced_spectrum_peaks": [{"frequency_hz": f, "amplitude_m": a} for f, a in pk]})
        out[c] = k
    return out


def base_numbers(inputs: np.ndarray, axes) -> dict:
    """Per excited axis: peak |value|, |first| and |second derivative| [m, m/s, m/s2 or rad, rad/s, rad/s2]."""
    out = {}
    for a in axes:
        n = f"base_{a}"
        out[a] = {"peak": float(np.max(np.abs(inputs[n]))), "peak_dot": float(np.max(np.abs(inputs[n + "_dot"]))),
                  "peak_ddot": float(np.max(np.abs(inputs[n + "_ddot"])))}
    return out


def compare(a: np.ndarray, b: np.ndarray, channels) -> dict:
    """Max |a - b| per channel, absolute [m] and relative to max |b| of the channel."""
    n = min(a.size, b.size)
    out = {}
    for c in channels:
        d = float(np.max(np.abs(a[c][:n] - b[c][:n])))
        s = float(np.max(np.abs(b[c][:n])))
        out[c] = {"max_abs_diff": d, "relative": d / s if s > 0 else d}
    return out


# ---- figure ------------------------------------------------------------------------------------------------------
def figure(scenario: Scenario, result: np.ndarray, inputs: np.ndarray, baseline: np.ndarray | None = None):
    """The study's layout: (a) disk 1, (b) disk 2 (x_s and z_s, relative to the starting equilibrium; with
    ``baseline`` also the base-induced part), (c) the base motion on the excited axes."""
    from rotor_model.plotting import scenario_figure

    excited = [a for a in AXES if a in scenario.axes]
    base = {a: inputs[f"base_{a}"] for a in excited}
    disks = {d: (result[d + "x"] - result[d + "x"][0], result[d + "z"] - result[d + "z"][0]) for d in ("D1", "D2")}
    induced = None if baseline is None else {
        d: (result[d + "x"] - baseline[d + "x"][:result.size], result[d + "z"] - baseline[d + "z"][:result.size])
        for d in ("D1", "D2")}
    return scenario_figure(result["time"], disks, inputs["time"], base, induced=induced,
                           title=f"{scenario.figure} (reconstructed): {scenario.title}")


# ---- one case end to end -----------------------------------------------------------------------------------------
def fixed_base(scenario: Scenario | None = None) -> Scenario:
    """The fixed-base run with the parameters of ``scenario`` (no base motion: unbalance and gravity only)."""
    params = {} if scenario is None else dict(scenario.parameters)
    return Scenario(name="fixed_base", figure="Fig. 8", title="fixed base (unbalance response from the static "
                    "equilibrium)", axes={}, parameters=params,
                    assumptions=("no base motion; the run starts from the static equilibrium under gravity, so "
                                 "the 1X unbalance response builds up through a start transient",))


def run_case(scenario: Scenario, out=DEFAULT_OUT, fmu_path=DEFAULT_FMU, stop_time: float | None = None,
             step: float | None = None, figures: bool = True,
             baseline: np.ndarray | None = None) -> dict:
    """Write ``<out>/<name>_inputs.csv``, run the FMU, write ``<out>/<name>_results.csv`` and ``<name>.png``;
    return the key numbers (JSON-ready) with the files written and the wall time of the FMU run.

    ``baseline``: the FMU's fixed-base run with the same parameters (computed here when not given; pass it to
    share one run between cases); the base-induced part of the response is ``result - baseline``."""
    out = Path(out)
    stop_time = scenario.stop_time if stop_time is None else float(stop_time)
    step = scenario.step if step is None else float(step)
    u = input_table(scenario, stop_time, step)
    files = [write_inputs_csv(u, out / f"{scenario.name}_inputs.csv")]
    t0 = _time.perf_counter()
    messages = []
    res = run_fmu(scenario, fmu_path, stop_time, step, inputs=read_inputs_csv(files[0]), messages=messages)
    wall = _time.perf_counter() - t0
    if baseline is None or baseline.size < res.size:
        baseline = run_fmu(fixed_base(scenario), fmu_path, stop_time, step)
    files.append(write_results_csv(res, out / f"{scenario.name}_results.csv"))
    if figures:
        from rotor_model.plotting import save
        files.append(save(figure(scenario, res, u, baseline), out / f"{scenario.name}.png"))
    doc = {"name": scenario.name, "figure": scenario.figure, "title": scenario.title, "path": "FMU (fmpy)",
           "stop_time_s": stop_time, "step_s": step, "parameters": dict(scenario.parameters),
           "assumptions": list(scenario.assumptions), "base": base_numbers(u, [a for a in AXES if a in
                                                                               scenario.axes]),
           "probes": key_numbers(res, baseline=baseline), "fmu_warnings": messages, "wall_time_s": wall, "files": [str(p) for p in files]}
    doc["ratios"] = ratios(doc["probes"])
    log.info(f"    {scenario.name}: {stop_time:g} s through the FMU in {wall:.1f} s")
    return doc


def ratios(probes: dict) -> dict:
    """z/x per disk and D2/D1 per direction of the peak deviations (the study's qualitative findings), of the
    base-induced part when the key numbers have it."""
    key = "induced_peak_m" if all("induced_peak_m" in v for v in probes.values()) else "peak_m"
    p = {k: v[key] for k, v in probes.items()}

    def r(a, b):
        return p[a] / p[b] if p[b] > 0 else math.inf
    return {"D1_z_over_x": r("D1z", "D1x"), "D2_z_over_x": r("D2z", "D2x"),
            "x_D2_over_D1": r("D2x", "D1x"), "z_D2_over_D1": r("D2z", "D1z")}


def regenerate_reference(scenario: Scenario, fmu_path=DEFAULT_FMU, data=DATA) -> list[Path]:
    """Rewrite ``data/<name>_inputs.csv`` and ``data/<name>_reference.csv`` from a full FMU run, both decimated to
    :data:`REFERENCE_INTERVAL` (inputs with 17 digits, reference probes with :data:`REFERENCE_DIGITS`)."""
    u = input_table(scenario)
    res = run_fmu(scenario, fmu_path, inputs=u)
    every = int(round(REFERENCE_INTERVAL / scenario.step))
    return [write_inputs_csv(u, Path(data) / f"{scenario.name}_inputs.csv", every=every),
            write_results_csv(res, Path(data) / f"{scenario.name}_reference.csv", digits=REFERENCE_DIGITS,
                              every=every, names=PROBES)]


def read_reference(name: str, data=DATA) -> np.ndarray:
    return read_results_csv(Path(data) / f"{name}_reference.csv")


# ---- command line ------------------------------------------------------------------------------------------------
def log_to_stderr():
    """Print the ``scenarios`` logger's messages on stderr (the scripts' progress lines)."""
    if not log.handlers:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(h)
    log.setLevel(logging.INFO)


def cli(make_scenario, doc: str, argv=None, runner=None) -> dict:
    """``python scenarios/<name>.py [--stop-time T] [--out DIR] [--fmu PATH] [--no-figures]``; prints the key
    numbers as JSON on stdout, progress on stderr."""
    import json

    ap = argparse.ArgumentParser(description=doc.strip().split("\n")[0])
    ap.add_argument("--stop-time", type=float, default=None, help=f"end time [s] (default {STOP_TIME:g})")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})")
    ap.add_argument("--fmu", type=Path, default=DEFAULT_FMU, help=f"FMU (default {DEFAULT_FMU})")
    ap.add_argument("--no-figures", action="store_true", help="write the CSV files only")
    a = ap.parse_args(argv)

    log_to_stderr()
    scn = make_scenario()
    if runner is None:
        res = run_case(scn, a.out, a.fmu, a.stop_time, figures=not a.no_figures)
    else:
        res = runner(scn, a.out, fmu_path=a.fmu, stop_time=a.stop_time, figures=not a.no_figures)
    print(json.dumps(res, indent=1, default=str))
    return res
