"""Exception types of the package and its one validation helper.

All exceptions derive from ``ValueError`` so callers can catch that. Every message has one form,
``"<name>: expected <what> [<unit>], got <value>"``: the quantity, the expected range with its unit, and the value
received. :func:`check_real` writes it for real numbers; code with other checks (choices, types) writes the same
form by hand.
"""
import math


class RigError(ValueError):
    """A rig description (file or object) is invalid."""


class AnalysisError(ValueError):
    """An analysis was asked for something it cannot compute (bad station, speed, frequency...)."""


class CosimError(ValueError):
    """Bad input, parameter or step of the co-simulation slave."""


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


def describe_range(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
                   hi_open: bool = False) -> str:
    """The expected range as it appears in messages: ``[0, 1]``, ``(0, 10]``, ``> 0``, ``>= 0``, ``<= 5``."""
    if hi == math.inf and lo == -math.inf:
        return ""
    if hi == math.inf:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo == -math.inf:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def check_real(name: str, value, lo: float = -math.inf, hi: float = math.inf, unit: str = "", *,
               lo_open: bool = False, hi_open: bool = False, error: type = RigError) -> float:
    """Return ``float(value)`` or raise ``error`` (default :class:`RigError`) unless ``value`` is a finite real
    number (not a bool, not a string) with lo <= value <= hi (open ends optional; no bounds: any finite number).

    The message is ``"<name>: expected a finite number in <range> <unit>, got <value>"`` (the range is left out
    when there is none).
    """
    v = _as_float(value)
    ok = v is not None and math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:       # the message is built only here: a fit checks values thousands of times
        rng = describe_range(lo, hi, lo_open=lo_open, hi_open=hi_open)
        what = "a finite number" + (f" in {rng}" if rng and rng[0] in "[(" else f" {rng}" if rng else "")
        expected = f"{what} {unit}".rstrip()
        raise error(f"{name}: expected {expected}, got {show(value)}")
    return v


def check_range(name: str, value, lo: float, hi: float, unit: str = "", *, lo_open: bool = False,
                hi_open: bool = False) -> float:
    """:func:`check_real` with both bounds given (raises :class:`RigError`)."""
    return check_real(name, value, lo, hi, unit, lo_open=lo_open, hi_open=hi_open)


def check_positive(name: str, value, unit: str = "", *, hi: float = math.inf) -> float:
    """:func:`check_real` for a value > 0 (and <= ``hi`` if given; raises :class:`RigError`)."""
    return check_real(name, value, 0.0, hi, unit, lo_open=True)


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra that provides it."""


def require(module: str, extra: str):
    """Import ``module`` of the optional extra ``extra`` (``plots``: matplotlib; ``fmu``: fmpy, pythonfmu), or
    raise :class:`MissingExtraError` saying how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(f"{module}: expected it installed for this feature (pip install "
                                f"'onboard-rotor[{extra}]' or '.[{extra}]' in the repository), got {exc}") from None
