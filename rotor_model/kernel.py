"""Loader of the compiled co-simulation step (``_kernel.c``), with the numpy path as the fallback.

Order of preference: a prebuilt ``_kernel.so`` beside this file (``build_fmu.py`` puts one into the FMU, so an
FMU host needs no compiler), else one compiled on first use with the system C compiler into the user cache
(``$XDG_CACHE_HOME/onboard-rotor``, keyed by the source hash), else None - the callers then use numpy, with
the same algorithm (equal to round-off; ``tests/test_kernel.py``). ``ONBOARD_ROTOR_NO_KERNEL=1`` disables it.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "_kernel.c"
_LIB = {}

_dp = ctypes.POINTER(ctypes.c_double)


def compile_kernel(dest: Path, source: Path = SOURCE) -> Path:
    """Compile ``source`` into the shared library ``dest`` (raises on failure)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise OSError("no C compiler (cc/gcc) on PATH")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / dest.name
        subprocess.run([cc, "-O3", "-shared", "-fPIC", "-o", str(out), str(source), "-lm"], check=True,
                       capture_output=True)
        shutil.move(str(out), dest)
    return dest


def _load():
    if os.environ.get("ONBOARD_ROTOR_NO_KERNEL"):
        return None
    candidates = [HERE / "_kernel.so"]
    try:
        digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
        cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "onboard-rotor"
        candidates.append(cache / f"kernel-{digest}.so")
    except OSError:
        digest = None
    for path in candidates:
        if path.is_file():
            try:
                return _bind(ctypes.CDLL(str(path)))
            except OSError:
                continue
    if digest is None:
        return None
    try:
        return _bind(ctypes.CDLL(str(compile_kernel(candidates[-1]))))
    except (OSError, subprocess.CalledProcessError):
        return None


def _bind(lib):
    f = lib.cosim_advance
    f.restype = ctypes.c_int
    vp = ctypes.c_void_p      # raw addresses (ints): far cheaper to marshal than POINTER(c_double) objects
    f.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                  ctypes.c_int, ctypes.c_int, vp, vp, ctypes.c_int, vp, vp, vp, vp, vp, vp, vp, vp, vp,
                  ctypes.c_int, ctypes.c_int, vp, vp, vp, vp, ctypes.c_int, vp, vp]
    return f


def advance_function():
    """The ctypes function ``cosim_advance`` or None (see the module docstring)."""
    if "f" not in _LIB:
        _LIB["f"] = _load()
    return _LIB["f"]


def ptr(a: np.ndarray):
    return a.ctypes.data_as(_dp)
