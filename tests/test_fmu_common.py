"""Shared helpers for the FMU tests (tests/test_fmu_*.py); holds no tests itself.

The FMU is built once per test session, by running ``build_fmu.py`` in a subprocess (so the CLI and its
exit status are exercised and the builder's imports do not leak into the test process), bundling the same
``rotor_model`` package this process imports. Helpers drive the FMU step by step with
``fmpy.fmi2.FMU2Slave`` and the in-process stepper ``rotor_model.cosim.CosimRotor`` with identical
``t_k = t0 + k*h`` and inputs, so the two can be compared to round-off.
"""
from __future__ import annotations

import atexit
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.append(str(REPO))  # appended: an explicit PYTHONPATH (e.g. a mock rotor_model) wins

from rotor_model import cosim  # noqa: E402

MODEL = "OnboardRotor"
_CACHE: dict = {}


def package_root() -> Path:
    """Directory that holds the rotor_model package imported by this process."""
    return Path(cosim.__file__).resolve().parents[1]


def build_result():
    """(fmu path, build stdout, build returncode), built once per session into a temporary directory."""
    if "build" not in _CACHE:
        dest = Path(tempfile.mkdtemp(prefix="onboard_rotor_fmu_test_"))
        atexit.register(shutil.rmtree, dest, True)
        p = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--dest", str(dest),
                            "--package", str(package_root()), "--no-write-docs"], capture_output=True, text=True, timeout=1200)
        _CACHE["build"] = (dest / f"{MODEL}.fmu", p.stdout + p.stderr, p.returncode)
    return _CACHE["build"]


def fmu_path() -> Path:
    path, out, rc = build_result()
    if rc != 0 or not path.is_file():
        raise RuntimeError(f"build_fmu.py failed with exit status {rc}:\n{out}")
    return path


def unzip_dir() -> Path:
    if "unzip" not in _CACHE:
        from fmpy import extract

        d = Path(tempfile.mkdtemp(prefix="onboard_rotor_fmu_unzip_"))
        atexit.register(shutil.rmtree, d, True)
        extract(str(fmu_path()), str(d))
        _CACHE["unzip"] = d
    return _CACHE["unzip"]


def model_description():
    if "md" not in _CACHE:
        from fmpy import read_model_description

        _CACHE["md"] = read_model_description(str(fmu_path()))
    return _CACHE["md"]


def vr(name: str) -> int:
    return {v.name: v.valueReference for v in model_description().modelVariables}[name]


def input_vrs() -> list[int]:
    return [vr(n) for n in cosim.INPUT_NAMES]


def output_vrs() -> list[int]:
    return [vr(n) for n in cosim.OUTPUT_NAMES]


def input_history(n_steps: int, h: float, t0: float = 0.0, scale: float = 1.0, seed: int = 1) -> np.ndarray:
    """Smooth, consistent base motion for all 18 inputs at t_k = t0 + k*h, k = 0..n_steps-1.

    Each axis a(t) = A sin(w t + phi) with its exact first and second derivatives; amplitudes 0.1 mm
    (translations) and 1 mrad (rotations), frequencies 2-9 Hz: well inside the linear range.
    """
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(n_steps) * h
    u = np.empty((n_steps, len(cosim.INPUT_NAMES)))
    for i, axis in enumerate(("x", "y", "z", "rx", "ry", "rz")):
        amp = scale * (1e-4 if len(axis) == 1 else 1e-3)
        w = 2 * np.pi * rng.uniform(2.0, 9.0)
        phi = rng.uniform(0, 2 * np.pi)
        u[:, 3 * i] = amp * np.sin(w * t + phi)
        u[:, 3 * i + 1] = amp * w * np.cos(w * t + phi)
        u[:, 3 * i + 2] = -amp * w * w * np.sin(w * t + phi)
    return u


@dataclass
class Slave:
    """An fmpy FMU2Slave with a logger that records (status, category, message) tuples."""

    name: str = "rotor"
    logging_on: bool = True
    messages: list = field(default_factory=list)

    def __post_init__(self):
        import fmpy.fmi2 as F

        md = model_description()
        self.fmu = F.FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir()), modelIdentifier=MODEL,
                               instanceName=self.name)

        def _log(env, instance, status, category, message):
            self.messages.append((int(status), (category or b"").decode(), message.decode()))

        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(_log)
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        self._callbacks = cb  # keep the ctypes callbacks alive
        self.fmu.instantiate(callbacks=cb, loggingOn=self.logging_on)

    def start(self, t0: float = 0.0, u0=None, params: dict | None = None):
        self.fmu.setupExperiment(startTime=t0)
        for name, value in (params or {}).items():
            self.set(name, value)
        if u0 is not None:
            self.fmu.setReal(input_vrs(), list(map(float, u0)))
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def set(self, name: str, value):
        if isinstance(value, bool):
            self.fmu.setBoolean([vr(name)], [value])
        else:
            self.fmu.setReal([vr(name)], [float(value)])

    def outputs(self) -> np.ndarray:
        return np.array(self.fmu.getReal(output_vrs()))

    def run(self, u: np.ndarray, h: float, t0: float = 0.0, k0: int = 0) -> np.ndarray:
        """Step with inputs u[k] from t_k = t0 + (k0+k)*h; outputs after each step (len(u) rows)."""
        out = np.empty((len(u), len(cosim.OUTPUT_NAMES)))
        ivr = input_vrs()
        for k, uk in enumerate(u):
            self.fmu.setReal(ivr, uk.tolist())
            self.fmu.doStep(currentCommunicationPoint=t0 + (k0 + k) * h, communicationStepSize=h)
            out[k] = self.outputs()
        return out

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= 3]

    def close(self):
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()


def run_in_process(u: np.ndarray, h: float, t0: float = 0.0, params: dict | None = None) -> np.ndarray:
    """The reference path: CosimRotor stepped in this process exactly as the FMU is by Slave.run."""
    rotor = cosim.CosimRotor()
    for name, value in (params or {}).items():
        rotor.set_parameter(name, value)
    rotor.initialize(t0, u[0].tolist())
    out = np.empty((len(u), len(cosim.OUTPUT_NAMES)))
    for k, uk in enumerate(u):
        rotor.do_step(t0 + k * h, h, uk.tolist())
        out[k] = rotor.outputs()
    return out


def libpython() -> Path:
    """The shared libpython of the interpreter running the tests (what a C host must LD_PRELOAD)."""
    import sysconfig

    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")


def site_packages() -> str:
    import site

    return ":".join(site.getsitepackages())


def rss_bytes(trim: bool = True) -> int:
    """Resident set size of this process [bytes]; with trim, glibc's free heap pages are returned to the
    OS first (malloc_trim), so that the number tracks live memory rather than allocator caching."""
    if trim:
        try:
            import ctypes

            ctypes.CDLL("libc.so.6").malloc_trim(0)
        except (OSError, AttributeError):
            pass
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def scale_of(y: np.ndarray) -> np.ndarray:
    """Per-output magnitude used to turn a relative tolerance into an absolute one."""
    return np.maximum(np.max(np.abs(y), axis=0), np.finfo(float).tiny)

