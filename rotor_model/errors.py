"""Exception types of the package.

All derive from built-ins so callers can catch ``ValueError``; messages name the quantity, the expected range and
the value received (style.md habit 6).
"""


class RigError(ValueError):
    """A rig description (file or object) is invalid."""


class AnalysisError(ValueError):
    """An analysis was asked for something it cannot compute (bad station, speed, frequency...)."""


def show(value, limit: int = 200) -> str:
    """``repr(value)`` for an error message: shortened to ``limit`` characters, and safe for ints too long for
    ``repr`` (Python refuses > 4300 digits)."""
    try:
        r = repr(value)
    except ValueError:
        r = f"<{type(value).__name__} too large to print>"
    return r if len(r) <= limit else r[:limit - 5] + " ...>"


def _as_float(value):
    """``float(value)`` for real numbers only; strings and bools are not numbers here (they would pass
    ``float()`` and then travel on, unconverted, into the arithmetic). ``None`` if not a real number."""
    if isinstance(value, (bool, str, bytes)):
        return None
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def check_positive(name: str, value: float, unit: str = "", *, hi: float | None = None) -> float:
    """Return ``float(value)`` or raise :class:`RigError` unless it is finite and > 0 (and <= ``hi`` if given)."""
    rng = f"> 0 {unit}" if hi is None else f"in (0, {hi:g}] {unit}"
    v = _as_float(value)
    if v is None:
        raise RigError(f"{name}: expected a number {rng}, got {show(value)}")
    if not (v > 0.0) or v == float("inf") or (hi is not None and not v <= hi):
        raise RigError(f"{name}: expected a finite value {rng}, got {show(value)}")
    return v


def check_range(name: str, value: float, lo: float, hi: float, unit: str = "", *,
                lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` or raise :class:`RigError` unless lo <= value <= hi (open ends optional)."""
    v = _as_float(value)
    if v is None:
        raise RigError(f"{name}: expected a number in {_fmt_range(lo, hi, lo_open, hi_open)} {unit}, "
                       f"got {show(value)}")
    ok = v == v and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        raise RigError(f"{name}: expected a value in {_fmt_range(lo, hi, lo_open, hi_open)} {unit}, got {show(value)}")
    return v


def _fmt_range(lo, hi, lo_open, hi_open):
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
