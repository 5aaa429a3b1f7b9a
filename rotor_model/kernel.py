"""The compiled step kernel (``_kernel.c``, ``_kernel.h``): a checked loader and the one-struct binding.

The kernel is built at install time as the extension module ``rotor_model._kernel`` (``pip install .`` runs the
``setup.py`` build; a C compiler is a build requirement). In a source checkout, build it in place with
``python setup.py build_ext --inplace``. It is a plain C library, called through ctypes; the library is loaded only
from the extension module's own file and only if its ABI version and struct size match this binding.

Without it (not built, or ``ONBOARD_ROTOR_NO_KERNEL=1``) the solvers use their numpy path, the same algorithm
(equal to round-off, ``tests/test_kernel.py``) and about 3x slower; a missing or mismatched build warns once.

:func:`compile_kernel` builds the same library with the system compiler for a packaging step that has no
setuptools build (``build_fmu.py`` puts one into the FMU's resources); nothing compiles at run time.
"""
from __future__ import annotations

import ctypes
import importlib.util
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "_kernel.c"
ABI_VERSION = 6            #: RK_ABI_VERSION of _kernel.h
EXACT, HOLD, SEQUENCE, CORRECT = 0, 1, 2, 3   #: RK_EXACT, RK_HOLD, RK_SEQUENCE, RK_CORRECT
_LIB = {}

_INTS = ("abi", "r", "n_lin", "n_disk", "n_valid", "corrections", "gravity", "mode", "n_sub", "pending", "n_prev")
_DOUBLES = ("t0", "hs", "speed", "g")
_POINTERS = ("PhiT", "G1mG2T", "G2T", "QFT", "F", "KAT", "O", "disk_y", "V", "hold", "interp", "x", "g_rhs", "x_s", "g_s",
             "base_s", "u", "u_prev", "u_last", "y", "check", "work", "u_rows", "x_rows")


class RkStep(ctypes.Structure):
    """``struct rk_step`` of _kernel.h (field order and types must match it; checked by size at load)."""

    _fields_ = ([(n, ctypes.c_int) for n in _INTS] + [(n, ctypes.c_double) for n in _DOUBLES]
                + [(n, ctypes.c_void_p) for n in _POINTERS])


class KernelError(RuntimeError):
    """The kernel refused its struct (a binding bug: the message names the check)."""


def compile_kernel(dest: Path, source: Path = SOURCE, flags: tuple[str, ...] = ()) -> Path:
    """Compile ``source`` (with the headers beside it, else those of this package) into the shared library
    ``dest`` with the system C compiler and the extra compiler ``flags`` (raises on failure)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise OSError("no C compiler (cc/gcc) on PATH")
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / dest.name
        subprocess.run([cc, "-std=c99", "-O3", "-funroll-loops", "-shared", "-fPIC", f"-I{Path(source).parent}",
                        f"-I{HERE}", *flags, "-o", str(out), str(source), "-lm"], check=True, capture_output=True)
        shutil.move(str(out), dest)
    return dest


def _library_path():
    try:
        spec = importlib.util.find_spec("rotor_model._kernel")
    except (ImportError, ValueError):
        return None
    return None if spec is None or not spec.origin else Path(spec.origin)


def _load():
    if os.environ.get("ONBOARD_ROTOR_NO_KERNEL"):
        return None          # deliberately off: no warning
    path = _library_path()
    why = None
    if path is None:
        why = "it is not built"
    else:
        try:
            lib = ctypes.CDLL(str(path))
            lib.rk_abi_version.restype = ctypes.c_int
            lib.rk_struct_size.restype = ctypes.c_long
            abi, size = lib.rk_abi_version(), lib.rk_struct_size()
            if abi != ABI_VERSION or size != ctypes.sizeof(RkStep):
                why = (f"{path.name} has ABI {abi} and struct size {size}, expected ABI {ABI_VERSION} and "
                       f"{ctypes.sizeof(RkStep)} (a stale build)")
            else:
                f = lib.rk_advance
                f.restype, f.argtypes = ctypes.c_int, [ctypes.c_void_p]
                lib.rk_error_text.restype, lib.rk_error_text.argtypes = ctypes.c_char_p, [ctypes.c_int]
                lib.rk_work_size.restype, lib.rk_work_size.argtypes = ctypes.c_long, [ctypes.c_int]
                return lib
        except (OSError, AttributeError) as exc:
            why = f"{path.name} could not be loaded ({exc})"
    warnings.warn(f"rotor_model: the compiled step kernel is not used: {why}; the solvers use the numpy path "
                  "(same results, about 3x slower). Build it with `pip install .` or, in a source checkout, "
                  "`python setup.py build_ext --inplace`.", RuntimeWarning, stacklevel=3)
    return None


def library():
    """The loaded kernel library (ctypes) or None (see the module docstring); loaded and checked once."""
    if "lib" not in _LIB:
        _LIB["lib"] = _load()
    return _LIB["lib"]


def available() -> bool:
    return library() is not None


def _as_data(name, a, shape):
    a = np.ascontiguousarray(a, dtype=float)
    if a.shape != shape:
        raise KernelError(f"{name}: expected shape {shape}, got {a.shape}")
    return a


def weights_address(W, n: int) -> int:
    """Check a weight table (n, 3, 6) (rotor_model.solvers.hold) and return its address for
    :meth:`KernelStep.run` (the array must stay alive: the caller keeps it)."""
    if not isinstance(W, np.ndarray) or W.shape != (n, 3, 6) or not W.flags.c_contiguous or W.dtype != np.float64:
        raise KernelError(f"weights: expected a C-contiguous float array of shape ({n}, 3, 6), got {np.shape(W)}")
    return W.ctypes.data


class KernelStep:
    """One ``rk_step`` struct with its arrays (kept alive here) for a model of ``r`` coordinates.

    The state buffers ``x`` (2r), ``g`` (r), ``x_s`` (2r), ``g_s`` (r), ``base_s`` (2r), ``u`` (18), ``u_prev`` (18),
    ``u_last`` (18), ``y`` and ``check`` (2) belong to this object; the model data are set (shape-checked) by :meth:`set_discretization`,
    :meth:`set_loads` and :meth:`set_outputs`.
    """

    def __init__(self, r: int, *, speed: float, g: float, gravity: bool, corrections: int):
        lib = library()
        if lib is None:
            raise KernelError("the compiled kernel is not available (rotor_model.kernel.available() is False)")
        self._f, self._text = lib.rk_advance, lib.rk_error_text
        self.r = r = int(r)
        s = self.s = RkStep()
        s.abi, s.r, s.corrections, s.gravity = ABI_VERSION, r, int(corrections), int(bool(gravity))
        s.speed, s.g = float(speed), float(g)
        self.x, self.g = np.zeros(2 * r), np.zeros(r)
        self.x_s, self.g_s, self.base_s = np.zeros(2 * r), np.zeros(r), np.zeros(2 * r)
        self.u, self.u_prev, self.u_last = np.zeros(18), np.zeros(18), np.zeros(18)
        self.check, self.work = np.zeros(2), np.zeros(lib.rk_work_size(r))
        self.y = np.zeros(0)
        self._keep = {}
        for n in ("x", "g", "x_s", "g_s", "base_s", "u", "u_prev", "u_last", "check", "work"):
            setattr(s, "g_rhs" if n == "g" else n, getattr(self, n).ctypes.data)
        self.h = None
        self.curvature_key = None
        self._addr = ctypes.addressof(s)

    def _bind(self, field, a):
        self._keep[field] = a
        setattr(self.s, field, None if a is None else a.ctypes.data)

    def set_discretization(self, h, Phi, G1mG2, G2, QF):
        """The discretisation for substep h, with the loads' curvature term QF (2r x 40) for the load basis; the
        kernel takes the four transposed (copies kept here)."""
        r = self.r
        for name, a, shape in (("Phi", Phi, (2 * r, 2 * r)), ("G1mG2", G1mG2, (2 * r, r)), ("G2", G2, (2 * r, r)),
                               ("QF", QF, (2 * r, 40))):
            self._bind(name + "T", np.ascontiguousarray(_as_data(name, a, shape).T))
        self.h = float(h)

    def set_loads(self, F, KA):
        r = self.r
        self._bind("F", _as_data("F", F, (10, r)))
        KA = _as_data("KA", KA, (10 * r, 2 * r))
        # the kernel takes the blocks transposed (10r x r): K_j^T (left halves of blocks 0..8), A^T (block 9's right)
        blocks = [KA[j * r:(j + 1) * r, :r] for j in range(9)] + [KA[9 * r:, r:]]
        self._bind("KAT", np.ascontiguousarray(np.vstack([b.T for b in blocks])))

    def set_outputs(self, O, n_lin: int, disk_y, V):
        """Output rows O ((n_lin + 2 n_disk) x 2r), disk positions (n_disk), validity rows V (n_valid x r)."""
        r = self.r
        disk_y = np.ascontiguousarray(disk_y, dtype=float).reshape(-1)
        nd = disk_y.size
        self._bind("O", _as_data("O", O, (int(n_lin) + 2 * nd, 2 * r)))
        self._bind("disk_y", disk_y)
        V = np.zeros((0, r)) if V is None else _as_data("V", V, (np.shape(V)[0], r))
        self._bind("V", V)
        self.s.n_lin, self.s.n_disk, self.s.n_valid = int(n_lin), nd, V.shape[0]
        self.y = np.zeros(int(n_lin) + 3 * nd)
        self.s.y = self.y.ctypes.data

    def run_sequence(self, t0: float, hs: float, U, X, *, interp_address: int) -> None:
        """Steps to the inputs ``U[j]`` (n x 18) given at t0 + (j + 1) hs, from ``self.u_prev`` at t0; the states
        after each step go to ``X`` (n x 2r); ``interp_address``: the interior nodes' weights (3 rows)."""
        n = U.shape[0] if isinstance(U, np.ndarray) and U.ndim == 2 else -1
        for name, a, shape in (("U", U, (n, 18)), ("X", X, (n, 2 * self.r))):
            if (not isinstance(a, np.ndarray) or a.shape != shape or not a.flags.c_contiguous
                    or a.dtype != np.float64 or n < 1):
                raise KernelError(f"{name}: expected a C-contiguous float array of shape {shape} with n >= 1, "
                                  f"got {np.shape(a)}")
        s = self.s
        s.u_rows, s.x_rows = U.ctypes.data, X.ctypes.data
        try:
            self.run(SEQUENCE, t0, hs, n, interp_address=interp_address)
        finally:
            s.u_rows = s.x_rows = None

    def run(self, mode: int, t0: float, hs: float, n_sub: int, hold_address: int | None = None, *,
            interp_address: int | None = None, n_prev: int = 0, pending: bool = False) -> None:
        """One call of rk_advance on the buffers (inputs in ``self.u``, and ``self.u_prev``; the weight tables'
        addresses from :func:`weights_address`). With ``pending``, HOLD first integrates the step just finished
        again (``n_prev`` substeps from ``x_s, g_s, base_s``, weights ``interp_address``); CORRECT does only that.
        EXACT and SEQUENCE take the interior nodes' weights (3 rows) from ``interp_address``."""
        s = self.s
        s.hold = hold_address
        s.interp = interp_address
        s.pending, s.n_prev = int(bool(pending)), int(n_prev)
        s.mode, s.t0, s.hs, s.n_sub = mode, t0, hs, n_sub
        rc = self._f(self._addr)
        if rc:
            raise KernelError(f"rk_advance refused its struct: {self._text(rc).decode()} (code {rc})")
