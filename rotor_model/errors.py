"""Exception types of the package.

All derive from built-ins so callers can catch ``ValueError``; messages name the quantity, the expected range and
the value received (style.md habit 6).
"""


class RigError(ValueError):
    """A rig description (file or object) is invalid."""


class AnalysisError(ValueError):
    """An analysis was asked for something it cannot compute (bad station, speed, frequency...)."""


def check_positive(name: str, value: float, unit: str = "") -> float:
    """Return ``float(value)`` or raise :class:`RigError` unless it is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RigError(f"{name}: expected a number > 0 {unit}, got {value!r}") from None
    if not (v > 0.0) or v == float("inf"):
        raise RigError(f"{name}: expected a finite value > 0 {unit}, got {value!r}")
    return v


def check_range(name: str, value: float, lo: float, hi: float, unit: str = "", *,
                lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``float(value)`` or raise :class:`RigError` unless lo <= value <= hi (open ends optional)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RigError(f"{name}: expected a number in {_fmt_range(lo, hi, lo_open, hi_open)} {unit}, "
                       f"got {value!r}") from None
    ok = v == v and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        raise RigError(f"{name}: expected a value in {_fmt_range(lo, hi, lo_open, hi_open)} {unit}, got {value!r}")
    return v


def _fmt_range(lo, hi, lo_open, hi_open):
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
