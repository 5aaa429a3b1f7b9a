"""Measurement sets in the format "rotor-measurements/1": reader, writer and record objects.

Where this sits in the pipeline
-------------------------------
This module is the entry point of measured (or synthetic) data::

    folder (measurement.json + CSV) --read_measurement_set--> MeasurementSet --> updating / diagnosis
    MeasurementSet or records ------write_measurement_set---> folder

It depends only on the standard library, numpy and scipy, so it can be imported on its own
(``import rotor_model.measurements``). The format is specified in
``shared/design/measurement-format.md``; this docstring restates the parts the reader enforces.

Records
-------
- :class:`FrfRecord` -- an impact test: receptance H(f) in m/N per channel, excited at a station in
  direction x or z.
- :class:`TimeRecord` -- a run at constant speed: displacement time histories in m per channel,
  optionally on a moving base (:class:`BaseMotion`).

Channels are named ``<station><direction>``: the direction is the last character and must be ``x``
(horizontal) or ``z`` (vertical); the station is the rest. Stations are the rig's named stations
(default ``D1, D2, B1, B2``) or a node number written ``12`` or ``N12`` (stored and returned by
:func:`parse_channel` as ``"N12"``; ``read_measurement_set(folder, stations=rig.stations())``
checks against a rig). Channel names themselves are kept as written.

What the reader rejects
-----------------------
Every rejection raises :class:`MeasurementError` (a ``ValueError``) whose message names the file and,
where applicable, the record, key, column and row. Rows are counted as data rows from 1 (the first
line after the header); the message also gives the file line (header = line 1), e.g.::

    run_992.csv, column 'D2z', row 17 (line 18): value 'abc' is not a number

Rejected are: a missing or unknown ``format``; a record whose file is missing; an unknown ``kind``;
unknown or missing keys in ``measurement.json``; non-numeric cells, NaN or infinite values, a first
column that is not strictly increasing, fewer than 2 data rows, ragged rows; a header that does not
hold exactly the expected columns; channel names whose station is not a station of the rig or whose
direction is not x or z.

Base motion and derived columns
-------------------------------
A base-motion CSV holds ``time_s`` and any of the 18 names ``base_<q>``, ``base_<q>_dot``,
``base_<q>_ddot`` for q in x, y, z (m, m/s, m/s^2) and rx, ry, rz (rad, rad/s, rad/s^2). For each q:

- no column at all: the three arrays are zero (listed in :attr:`BaseMotion.zeroed`);
- missing derivatives are computed from a cubic spline (``scipy.interpolate.CubicSpline``,
  not-a-knot end conditions) through the lowest-order given column above them: ``_dot`` is S'(t) of the
  level spline; ``_ddot`` is S'(t) of the ``_dot`` spline when ``_dot`` is given, else S''(t) of the
  level spline. For smooth signals the error is O(h^3) for the first and O(h^2) for the second
  derivative (Hall & Meyer 1976, J. Approx. Theory 16:105), h the sampling step;
- a missing level (or ``_dot``) below a given derivative is obtained by integrating the spline of the
  next derivative (``CubicSpline.antiderivative``) with zero value at the first sample.

All computed columns are listed in :attr:`BaseMotion.derived`, so tools can say what was measured and
what was computed.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import check_real
from .units import rpm_to_rad_s

__all__ = [
    "FORMAT",
    "DEFAULT_STATIONS",
    "BASE_MOTION_COLUMNS",
    "MeasurementError",
    "FrfRecord",
    "BaseMotion",
    "TimeRecord",
    "MeasurementSet",
    "parse_channel",
    "normalise_station",
    "read_measurement_set",
    "write_measurement_set",
]

#: The format string this module reads and writes.
FORMAT = "rotor-measurements/1"

#: Named stations of the project's default rig (disks D1, D2; bearings B1, B2).
DEFAULT_STATIONS: tuple[str, ...] = ("D1", "D2", "B1", "B2")

_DIRECTIONS = ("x", "z")
_BASE_AXES = ("x", "y", "z", "rx", "ry", "rz")
_ORDERS = ("", "_dot", "_ddot")

#: The 18 base-motion column names (same names as the FMU inputs), in canonical order.
BASE_MOTION_COLUMNS: tuple[str, ...] = tuple(
    f"base_{q}{o}" for q in _BASE_AXES for o in _ORDERS
)

_NODE_RE = re.compile(r"^[Nn]?(\d+)$")

_SET_KEYS_REQUIRED = ("format", "records")
_SET_KEYS_OPTIONAL = ("description", "rig", "comment")
_COMMON_OPTIONAL = ("noise_std", "sample_rate_hz", "description", "comment")
_FRF_REQUIRED = ("id", "kind", "file", "speed_rpm", "excitation", "channels")
_FRF_OPTIONAL = _COMMON_OPTIONAL
_TIME_REQUIRED = ("id", "kind", "file", "speed_rpm", "channels")
_TIME_OPTIONAL = ("base_motion", "dc_valid", "steady") + _COMMON_OPTIONAL
_META_KEYS = ("sample_rate_hz", "description", "comment")

_JSON_NAME = "measurement.json"


# --------------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------------
class MeasurementError(ValueError):
    """A measurement set, file or record that does not follow "rotor-measurements/1".

    Attributes
    ----------
    file : str or None
        File name (relative to the set folder when possible).
    record : str or None
        Record id (or ``records[i]`` when the id is unknown).
    key : str or None
        Key of ``measurement.json`` at fault.
    column : str or None
        CSV column name at fault.
    row : int or None
        1-based data row (the first line after the header is row 1); the file line is ``row + 1``.
    detail : str
        What is wrong, with the expected range and the value received.
    """

    def __init__(self, detail: str, *, file: str | None = None, record: str | None = None,
                 key: str | None = None, column: str | None = None, row: int | None = None,
                 header: bool = False):
        self.file = file
        self.record = record
        self.key = key
        self.column = column
        self.row = row
        self.header = header
        self.detail = detail
        parts = []
        if file is not None:
            parts.append(str(file))
        if record is not None:
            parts.append(f"record {record!r}" if not record.startswith("records[") else record)
        if key is not None:
            parts.append(f"key {key!r}")
        if column is not None:
            parts.append(f"column {column!r}")
        if row is not None:
            parts.append(f"row {row} (line {row + 1})")
        elif header:
            parts.append("header (line 1)")
        prefix = ", ".join(parts)
        super().__init__(f"{prefix}: {detail}" if prefix else detail)


# --------------------------------------------------------------------------------------------------
# Channels and stations
# --------------------------------------------------------------------------------------------------
def _node_number(station: str) -> int | None:
    m = _NODE_RE.match(station)
    return int(m.group(1)) if m else None


def normalise_station(station: str | int) -> str:
    """Canonical spelling of a station: node numbers (``12``, ``"12"``, ``"n12"``) become ``"N12"``,
    the spelling of ``Rig.stations()``; named stations (``"D2"``) are returned unchanged."""
    if isinstance(station, int) and not isinstance(station, bool):
        return f"N{station}"
    n = _node_number(station) if isinstance(station, str) else None
    return f"N{n}" if n is not None else station


class _Stations:
    """Which station names are accepted: the given ones, or the defaults plus any node number."""

    def __init__(self, stations: Iterable[str | int] | None):
        if stations is None:
            self.names = frozenset(DEFAULT_STATIONS)
            self.nodes: frozenset[int] | None = None  # any node number
            self.text = f"{', '.join(DEFAULT_STATIONS)} or a node number (e.g. 12 or N12)"
        else:
            names, nodes = set(), set()
            for s in stations:
                if isinstance(s, bool) or not isinstance(s, (str, int)):
                    raise TypeError(f"stations: expected station names (str) or node numbers (int), "
                                    f"got {s!r}")
                s = str(s)
                n = _node_number(s)
                if n is not None:
                    nodes.add(n)
                else:
                    names.add(s)
            self.names = frozenset(names)
            self.nodes = frozenset(nodes)
            listed = sorted(names) + [str(n) for n in sorted(nodes)]
            self.text = ", ".join(listed) if listed else "(no stations given)"

    def __contains__(self, station: str) -> bool:
        if station in self.names:
            return True
        n = _node_number(station)
        if n is None:
            return False
        return self.nodes is None or n in self.nodes


def parse_channel(name: str) -> tuple[str, str]:
    """Split a channel name ``<station><direction>`` into (station, direction).

    Parameters
    ----------
    name : str
        e.g. ``"D2z"`` or ``"N12x"``.

    Returns
    -------
    (station, direction) : tuple of str
        Station in canonical spelling (node numbers as ``"N12"``, see :func:`normalise_station`);
        direction is ``"x"`` or ``"z"``.

    Raises
    ------
    ValueError
        If the name is shorter than 2 characters or the direction is not x or z.
    """
    if not isinstance(name, str) or len(name) < 2:
        raise ValueError(f"channel name {name!r}: expected '<station><direction>' "
                         f"with direction x or z, e.g. 'D2z'")
    station, direction = name[:-1], name[-1]
    if direction not in _DIRECTIONS:
        raise ValueError(f"channel name {name!r}: direction {direction!r} is not x or z")
    return normalise_station(station), direction


# --------------------------------------------------------------------------------------------------
# Record objects
# --------------------------------------------------------------------------------------------------
def _frozen_array(a: Any, name: str, dtype: type = float) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _check_axis(arr: np.ndarray, name: str, *, min_value: float | None = None) -> None:
    if arr.size < 2:
        raise ValueError(f"{name}: expected at least 2 samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got {arr[~np.isfinite(arr)][0]!r}")
    d = np.diff(arr)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise ValueError(f"{name}: expected strictly increasing values, "
                         f"sample {i} = {arr[i]!r} follows {arr[i - 1]!r}")
    if min_value is not None and arr[0] < min_value:
        raise ValueError(f"{name}: expected values >= {min_value}, got {arr[0]!r}")


def _check_real(value: Any, name: str, *, min_value: float | None = None,
                allow_none: bool = False, strict_min: bool = False, unit: str = "") -> float | None:
    """:func:`~rotor_model.errors.check_real` raising ``ValueError`` (``None`` passes if ``allow_none``)."""
    if value is None and allow_none:
        return None
    return check_real(name, value, -math.inf if min_value is None else min_value, unit=unit, lo_open=strict_min,
                      error=ValueError)


def _frozen_channels(channels: Mapping[str, Any], n: int, dtype: type, what: str
                     ) -> Mapping[str, np.ndarray]:
    if not isinstance(channels, Mapping) or len(channels) == 0:
        raise ValueError(f"{what}: expected a non-empty mapping channel name -> array, "
                         f"got {channels!r}")
    out = {}
    for name, values in channels.items():
        parse_channel(name)
        arr = _frozen_array(values, f"{what} channel {name!r}", dtype)
        if arr.size != n:
            raise ValueError(f"{what} channel {name!r}: expected {n} samples (as the first "
                             f"column), got {arr.size}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} channel {name!r}: expected finite values")
        out[name] = arr
    return types.MappingProxyType(out)


def _frozen_meta(meta: Mapping[str, Any] | None) -> Mapping[str, Any]:
    meta = dict(meta or {})
    return types.MappingProxyType(meta)


class _RecordCommon:
    """What FRF and time records share."""

    @property
    def speed_rad_s(self) -> float:
        """Rotor speed, rad/s."""
        return rpm_to_rad_s(self.speed_rpm)

    @property
    def channel_names(self) -> tuple[str, ...]:
        """Channel names in file order."""
        return tuple(self.channels)


@dataclass(frozen=True, eq=False)
class FrfRecord(_RecordCommon):
    """An impact (force) test: receptances measured at a set of channels.

    Parameters
    ----------
    id : str
        Record id, unique in its set.
    speed_rpm : float
        Rotor speed during the test, rpm (the format's unit; :attr:`speed_rad_s` gives rad/s).
    station : str
        Excitation station (``D1``, ``D2``, ``B1``, ``B2`` or a node number; node numbers given as
        ``12``, ``"12"`` or ``"N12"`` are stored as ``"N12"``, the spelling of ``Rig.stations()``).
    direction : str
        Excitation direction, ``"x"`` (horizontal) or ``"z"`` (vertical).
    frequency_hz : ndarray
        Frequencies, Hz, strictly increasing, >= 0, at least 2.
    channels : mapping str -> complex ndarray
        Receptance per channel, m/N, one value per frequency.
    noise_std : float or None
        Standard deviation of the measurement noise on real and imaginary parts, m/N, when known.
    meta : mapping
        Informative keys from the file: ``sample_rate_hz``, ``description``, ``comment``.
    """

    id: str
    speed_rpm: float
    station: str
    direction: str
    frequency_hz: np.ndarray
    channels: Mapping[str, np.ndarray]
    noise_std: float | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    kind = "frf"

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"FrfRecord id: expected a non-empty string, got {self.id!r}")
        what = f"FrfRecord {self.id!r}"
        s = object.__setattr__
        s(self, "speed_rpm", _check_real(self.speed_rpm, f"{what} speed_rpm", unit="rpm"))
        if isinstance(self.station, (int, str)):
            s(self, "station", normalise_station(self.station))
        if not isinstance(self.station, str) or not self.station:
            raise ValueError(f"{what} station: expected a station name, got {self.station!r}")
        if self.direction not in _DIRECTIONS:
            raise ValueError(f"{what} direction: expected 'x' or 'z', got {self.direction!r}")
        f = _frozen_array(self.frequency_hz, f"{what} frequency_hz")
        _check_axis(f, f"{what} frequency_hz", min_value=0.0)
        s(self, "frequency_hz", f)
        s(self, "channels", _frozen_channels(self.channels, f.size, complex, what))
        s(self, "noise_std", _check_real(self.noise_std, f"{what} noise_std", min_value=0.0,
                                         allow_none=True))
        s(self, "meta", _frozen_meta(self.meta))



@dataclass(frozen=True, eq=False)
class BaseMotion:
    """Motion of the base frame over time (translations of its origin, rotations theta, phi, psi).

    All 18 arrays are present (zero where the file had no column for an axis); units are m, m/s,
    m/s^2 for ``base_x``, ``base_y``, ``base_z`` and their derivatives, rad, rad/s, rad/s^2 for
    ``base_rx``, ``base_ry``, ``base_rz`` and theirs. Angles as in physics.md section 1: ``base_rz``
    = psi_s about Z, then ``base_rx`` = theta_s about x1, then ``base_ry`` = phi_s about y2.

    Parameters
    ----------
    time_s : ndarray
        Keyphasor time, s, strictly increasing, at least 2 samples.
    base_x ... base_rz_ddot : ndarray
        The 18 columns, one value per time sample. Omitted ones default to zero.
    derived : tuple of str
        Names of the columns the reader computed (differentiated or integrated), not measured.
    zeroed : tuple of str
        Names of the columns that were absent for a whole axis and set to zero.
    """

    time_s: np.ndarray
    base_x: np.ndarray | None = None
    base_x_dot: np.ndarray | None = None
    base_x_ddot: np.ndarray | None = None
    base_y: np.ndarray | None = None
    base_y_dot: np.ndarray | None = None
    base_y_ddot: np.ndarray | None = None
    base_z: np.ndarray | None = None
    base_z_dot: np.ndarray | None = None
    base_z_ddot: np.ndarray | None = None
    base_rx: np.ndarray | None = None
    base_rx_dot: np.ndarray | None = None
    base_rx_ddot: np.ndarray | None = None
    base_ry: np.ndarray | None = None
    base_ry_dot: np.ndarray | None = None
    base_ry_ddot: np.ndarray | None = None
    base_rz: np.ndarray | None = None
    base_rz_dot: np.ndarray | None = None
    base_rz_ddot: np.ndarray | None = None
    derived: tuple[str, ...] = ()
    zeroed: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = _frozen_array(self.time_s, "BaseMotion time_s")
        _check_axis(t, "BaseMotion time_s")
        object.__setattr__(self, "time_s", t)
        for name in BASE_MOTION_COLUMNS:
            v = getattr(self, name)
            arr = np.zeros(t.size) if v is None else np.array(v, dtype=float, copy=True)
            if arr.shape != t.shape:
                raise ValueError(f"BaseMotion {name}: expected {t.size} samples (as time_s), "
                                 f"got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"BaseMotion {name}: expected finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for attr in ("derived", "zeroed"):
            names = tuple(getattr(self, attr))
            bad = [n for n in names if n not in BASE_MOTION_COLUMNS]
            if bad:
                raise ValueError(f"BaseMotion {attr}: {bad[0]!r} is not one of the 18 base-motion "
                                 f"columns {BASE_MOTION_COLUMNS}")
            object.__setattr__(self, attr, names)
        overlap = set(self.derived) & set(self.zeroed)
        if overlap:
            raise ValueError(f"BaseMotion: columns {sorted(overlap)} are listed both as derived "
                             f"and as zeroed")

    @classmethod
    def from_columns(cls, time_s: Any, columns: Mapping[str, Any]) -> "BaseMotion":
        """Build a base motion from any subset of the 18 columns, computing the rest.

        Missing derivatives are differentiated and missing lower orders integrated as described
        in the module docstring; axes with no column are zero.

        Parameters
        ----------
        time_s : array_like
            Time, s, strictly increasing, at least 2 samples.
        columns : mapping str -> array_like
            Given columns (names from :data:`BASE_MOTION_COLUMNS`).
        """
        t = _frozen_array(time_s, "BaseMotion time_s")
        _check_axis(t, "BaseMotion time_s")
        for name in columns:
            if name not in BASE_MOTION_COLUMNS:
                raise ValueError(f"BaseMotion column {name!r}: expected one of "
                                 f"{BASE_MOTION_COLUMNS}")
        given = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        for k, v in given.items():
            if v.shape != t.shape:
                raise ValueError(f"BaseMotion {k}: expected {t.size} samples (as time_s), "
                                 f"got shape {v.shape}")
        with np.errstate(over="ignore", invalid="ignore"):
            full, derived, zeroed = _complete_base_motion(t, given)
        return cls(time_s=t, **full, derived=derived, zeroed=zeroed)

    @property
    def measured(self) -> tuple[str, ...]:
        """Names of the columns taken from the file (neither derived nor zeroed)."""
        skip = set(self.derived) | set(self.zeroed)
        return tuple(n for n in BASE_MOTION_COLUMNS if n not in skip)

    def columns(self) -> dict[str, np.ndarray]:
        """All 18 columns as a dict name -> array (read-only arrays)."""
        return {n: getattr(self, n) for n in BASE_MOTION_COLUMNS}

    @property
    def is_zero(self) -> bool:
        """True when every column is identically zero (equivalent to a fixed base)."""
        return all(not np.any(getattr(self, n)) for n in BASE_MOTION_COLUMNS)


def _spline(t: np.ndarray, y: np.ndarray):
    from scipy.interpolate import CubicSpline
    return CubicSpline(t, y, bc_type="not-a-knot")


def _integrate(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    anti = _spline(t, y).antiderivative()
    out = anti(t)
    return out - out[0]


def _complete_base_motion(t: np.ndarray, given: Mapping[str, np.ndarray]
                          ) -> tuple[dict[str, np.ndarray], tuple[str, ...], tuple[str, ...]]:
    full: dict[str, np.ndarray] = {}
    derived: list[str] = []
    zeroed: list[str] = []
    for q in _BASE_AXES:
        names = [f"base_{q}{o}" for o in _ORDERS]
        have = [given.get(n) for n in names]
        if all(h is None for h in have):
            for n in names:
                full[n] = np.zeros(t.size)
                zeroed.append(n)
            continue
        y0, y1, y2 = have
        # first derivative
        if y1 is None:
            if y0 is not None:
                y1 = _spline(t, y0)(t, 1)
            else:
                y1 = _integrate(t, y2)
            derived.append(names[1])
        # second derivative
        if y2 is None:
            if have[1] is not None:
                y2 = _spline(t, have[1])(t, 1)
            else:
                y2 = _spline(t, y0)(t, 2)
            derived.append(names[2])
        # level
        if y0 is None:
            y0 = _integrate(t, y1)
            derived.append(names[0])
        full[names[0]], full[names[1]], full[names[2]] = y0, y1, y2
    order = {n: i for i, n in enumerate(BASE_MOTION_COLUMNS)}
    return full, tuple(sorted(derived, key=order.get)), tuple(zeroed)


@dataclass(frozen=True, eq=False)
class TimeRecord(_RecordCommon):
    """A run at constant speed: displacement time histories of station centres (m).

    Parameters
    ----------
    id : str
        Record id, unique in its set.
    speed_rpm : float
        Constant rotor speed, rpm (the format's unit; :attr:`speed_rad_s` gives rad/s). The rotor
        angle is ``2 pi speed_rpm/60 * time_s``.
    time_s : ndarray
        Keyphasor time, s, strictly increasing, at least 2 samples (need not start at 0).
    channels : mapping str -> ndarray
        Displacement relative to the base frame per channel, m.
    base_motion : BaseMotion or None
        None for a fixed base.
    dc_valid : bool
        True when channel means carry information (probe gap offsets known). Default False.
    steady : bool
        True when the record holds no start-up transient. Default False.
    noise_std : float or None
        Standard deviation of the measurement noise, m, when known.
    meta : mapping
        Informative keys from the file: ``sample_rate_hz``, ``description``, ``comment``.
    """

    id: str
    speed_rpm: float
    time_s: np.ndarray
    channels: Mapping[str, np.ndarray]
    base_motion: BaseMotion | None = None
    dc_valid: bool = False
    steady: bool = False
    noise_std: float | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    kind = "time"

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ValueError(f"TimeRecord id: expected a non-empty string, got {self.id!r}")
        what = f"TimeRecord {self.id!r}"
        s = object.__setattr__
        s(self, "speed_rpm", _check_real(self.speed_rpm, f"{what} speed_rpm", unit="rpm"))
        t = _frozen_array(self.time_s, f"{what} time_s")
        _check_axis(t, f"{what} time_s")
        s(self, "time_s", t)
        s(self, "channels", _frozen_channels(self.channels, t.size, float, what))
        if self.base_motion is not None and not isinstance(self.base_motion, BaseMotion):
            raise TypeError(f"{what} base_motion: expected a BaseMotion or None, "
                            f"got {type(self.base_motion).__name__}")
        for flag in ("dc_valid", "steady"):
            if not isinstance(getattr(self, flag), (bool, np.bool_)):
                raise ValueError(f"{what} {flag}: expected true or false, "
                                 f"got {getattr(self, flag)!r}")
            s(self, flag, bool(getattr(self, flag)))
        s(self, "noise_std", _check_real(self.noise_std, f"{what} noise_std", min_value=0.0,
                                         allow_none=True))
        s(self, "meta", _frozen_meta(self.meta))


    def rotor_angle(self) -> np.ndarray:
        """Rotor angle at each sample, rad: ``2 pi speed_rpm/60 * time_s``."""
        return self.speed_rad_s * self.time_s


Record = FrfRecord | TimeRecord


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """A measurement set: records plus the rig they were measured on.

    Parameters
    ----------
    description : str
        Free text: rig, date, conditions.
    rig : Path or None
        Rig configuration file (absolute, resolved against the set folder), None for the default rig.
    records : tuple of FrfRecord and TimeRecord
        In file order; ids unique.
    path : Path or None
        Folder the set was read from (None for a set built in memory).
    """

    description: str = ""
    rig: Path | None = None
    records: tuple[Record, ...] = ()
    path: Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.description, str):
            raise ValueError(f"MeasurementSet description: expected a string, "
                             f"got {self.description!r}")
        recs = tuple(self.records)
        seen: set[str] = set()
        for r in recs:
            if not isinstance(r, (FrfRecord, TimeRecord)):
                raise TypeError(f"MeasurementSet records: expected FrfRecord or TimeRecord, "
                                f"got {type(r).__name__}")
            if r.id in seen:
                raise ValueError(f"MeasurementSet records: id {r.id!r} appears twice")
            seen.add(r.id)
        object.__setattr__(self, "records", recs)
        if self.rig is not None:
            object.__setattr__(self, "rig", Path(self.rig))
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))

    @property
    def frf_records(self) -> tuple[FrfRecord, ...]:
        """The FRF records, in file order."""
        return tuple(r for r in self.records if isinstance(r, FrfRecord))

    @property
    def time_records(self) -> tuple[TimeRecord, ...]:
        """The time records, in file order."""
        return tuple(r for r in self.records if isinstance(r, TimeRecord))

    @property
    def ids(self) -> tuple[str, ...]:
        """Record ids, in file order."""
        return tuple(r.id for r in self.records)

    def record(self, id: str) -> Record:
        """The record with this id.

        Raises
        ------
        KeyError
            Naming the id and the ids present.
        """
        for r in self.records:
            if r.id == id:
                return r
        raise KeyError(f"record {id!r} is not in the set; ids are {list(self.ids)}")

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self):
        return iter(self.records)


# --------------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------------
def _read_csv(path: Path, fname: str) -> tuple[list[str], np.ndarray]:
    """Read a CSV of numbers: returns (header, data[rows, cols]); rejects anything malformed."""
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise MeasurementError("file is missing", file=fname) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasurementError(f"cannot be read as UTF-8 text: {exc}", file=fname) from None
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise MeasurementError(f"is not valid CSV: {exc}", file=fname) from None
    # trailing empty lines are tolerated, empty lines inside are not
    while rows and all(not c.strip() for c in rows[-1]):
        rows.pop()
    if not rows:
        raise MeasurementError("is empty: expected a header row and at least 2 data rows",
                               file=fname, header=True)
    header = [c.strip() for c in rows[0]]
    for j, name in enumerate(header):
        if not name:
            raise MeasurementError(f"column {j + 1} has an empty name", file=fname, header=True)
    dup = [n for i, n in enumerate(header) if n in header[:i]]
    if dup:
        raise MeasurementError("column name appears twice in the header", file=fname,
                               column=dup[0], header=True)
    body = rows[1:]
    ncol = len(header)
    for i, r in enumerate(body, start=1):
        if len(r) != ncol:
            raise MeasurementError(f"has {len(r)} cells, the header has {ncol} columns",
                                   file=fname, row=i)
    if len(body) < 2:
        raise MeasurementError(f"{len(body)} data row(s); at least 2 are required",
                               file=fname, column=header[0])
    cells = [[c.strip() for c in r] for r in body]
    try:
        data = np.array(cells, dtype=float)
        # float() accepts '1_0'; the format does not
        if "_" in "".join("".join(r) for r in cells):
            raise ValueError("underscore in a number")
    except ValueError:
        for i, r in enumerate(cells, start=1):
            for j, c in enumerate(r):
                if "_" in c:
                    ok = False
                else:
                    try:
                        float(c)
                        ok = True
                    except ValueError:
                        ok = False
                if not ok:
                    raise MeasurementError(f"value {c!r} is not a number", file=fname,
                                           column=header[j], row=i) from None
        raise MeasurementError("holds cells that are not numbers",  # pragma: no cover
                               file=fname) from None
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise MeasurementError(f"value {cells[i][j]!r} is not finite (NaN and infinity are "
                               f"not allowed)", file=fname, column=header[j], row=int(i) + 1)
    first = data[:, 0]
    d = np.diff(first)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        raise MeasurementError(f"first column must be strictly increasing; value {first[i]!r} "
                               f"follows {first[i - 1]!r} in row {i}", file=fname,
                               column=header[0], row=i + 1)
    return header, data


def _check_header(header: list[str], expected: Sequence[str], fname: str, hint: str) -> None:
    if header[0] != expected[0]:
        raise MeasurementError(f"first column must be {expected[0]!r}, got {header[0]!r}",
                               file=fname, column=header[0], header=True)
    exp = set(expected)
    for name in header[1:]:
        if name not in exp:
            raise MeasurementError(f"unexpected column; {hint}", file=fname, column=name,
                                   header=True)
    have = set(header)
    for name in expected:
        if name not in have:
            raise MeasurementError(f"column is missing from the header; {hint}", file=fname,
                                   column=name, header=True)


class _JsonCtx:
    """Helpers that raise MeasurementError naming measurement.json, the record and the key."""

    def __init__(self, record: str | None = None):
        self.record = record

    def err(self, detail: str, key: str | None = None) -> MeasurementError:
        return MeasurementError(detail, file=_JSON_NAME, record=self.record, key=key)

    def real(self, obj: Mapping, key: str, *, min_value: float | None = None,
             strict_min: bool = False, allow_none: bool = False) -> float | None:
        try:
            return _check_real(obj.get(key), key, min_value=min_value, strict_min=strict_min,
                               allow_none=allow_none)
        except ValueError as exc:
            detail = str(exc).split(": ", 1)[1]
            raise self.err(detail, key) from None

    def string(self, obj: Mapping, key: str) -> str:
        v = obj.get(key)
        if not isinstance(v, str) or not v.strip():
            raise self.err(f"expected a non-empty string, got {v!r}", key)
        return v

    def flag(self, obj: Mapping, key: str) -> bool:
        v = obj.get(key, False)
        if not isinstance(v, bool):
            raise self.err(f"expected true or false, got {v!r}", key)
        return v

    def keys(self, obj: Mapping, required: Sequence[str], optional: Sequence[str]) -> None:
        allowed = tuple(required) + tuple(optional)
        for k in obj:
            if k not in allowed:
                raise self.err(f"unknown key; allowed keys are {', '.join(allowed)}", k)
        for k in required:
            if k not in obj:
                raise self.err("required key is missing", k)


def _check_channel(name: Any, stations: _Stations, ctx: _JsonCtx, key: str) -> tuple[str, str]:
    if not isinstance(name, str):
        raise ctx.err(f"channel name must be a string, got {name!r}", key)
    try:
        station, direction = parse_channel(name)
    except ValueError as exc:
        raise ctx.err(str(exc), key) from None
    if station not in stations:
        raise ctx.err(f"channel {name!r}: station {station!r} is not a station of the rig; "
                      f"expected {stations.text}", key)
    return station, direction


def _resolve_file(folder: Path, value: str, ctx: _JsonCtx, key: str) -> tuple[Path, str]:
    p = folder / value
    if not p.is_file():
        raise MeasurementError(f"file is missing (listed in {_JSON_NAME}, record "
                               f"{ctx.record!r}, key {key!r}, expected at {p})", file=value,
                               record=None)
    return p, value


def _read_frf(obj: Mapping, folder: Path, stations: _Stations, ctx: _JsonCtx) -> FrfRecord:
    ctx.keys(obj, _FRF_REQUIRED, _FRF_OPTIONAL)
    rid = obj["id"]
    speed = ctx.real(obj, "speed_rpm")
    exc = obj["excitation"]
    if not isinstance(exc, Mapping):
        raise ctx.err(f"expected an object {{\"station\": ..., \"direction\": ...}}, got {exc!r}",
                      "excitation")
    for k in exc:
        if k not in ("station", "direction"):
            raise ctx.err("unknown key; allowed keys are station, direction",
                          f"excitation.{k}")
    for k in ("station", "direction"):
        if k not in exc:
            raise ctx.err("required key is missing", f"excitation.{k}")
    station = exc["station"]
    if isinstance(station, int) and not isinstance(station, bool):
        station = normalise_station(station)
    if not isinstance(station, str) or station not in stations:
        raise ctx.err(f"{station!r} is not a station of the rig; expected {stations.text}",
                      "excitation.station")
    direction = exc["direction"]
    if direction not in _DIRECTIONS:
        raise ctx.err(f"expected 'x' or 'z', got {direction!r}", "excitation.direction")
    names = _channel_list(obj, stations, ctx)
    noise = ctx.real(obj, "noise_std", min_value=0.0, allow_none=True)
    meta = _meta(obj, ctx)
    path, fname = _resolve_file(folder, ctx.string(obj, "file"), ctx, "file")
    header, data = _read_csv(path, fname)
    expected = ["frequency_hz"] + [f"{c}_{p}" for c in names for p in ("re", "im")]
    _check_header(header, expected, fname,
                  "expected 'frequency_hz' then '<channel>_re', '<channel>_im' for channels "
                  + ", ".join(names))
    col = {n: j for j, n in enumerate(header)}
    f = data[:, 0]
    if f[0] < 0:
        raise MeasurementError(f"frequency must be >= 0 Hz, got {f[0]!r}", file=fname,
                               column="frequency_hz", row=1)
    channels = {}
    for c in names:
        h = np.empty(f.size, dtype=complex)
        h.real, h.imag = data[:, col[f"{c}_re"]], data[:, col[f"{c}_im"]]
        channels[c] = h
    try:
        return FrfRecord(id=rid, speed_rpm=speed, station=station, direction=direction,
                         frequency_hz=f, channels=channels, noise_std=noise, meta=meta)
    except ValueError as exc:  # pragma: no cover - every rule is checked above
        raise MeasurementError(str(exc), file=fname) from None


def _channel_list(obj: Mapping, stations: _Stations, ctx: _JsonCtx) -> list[str]:
    names = obj["channels"]
    if not isinstance(names, list) or not names:
        raise ctx.err(f"expected a non-empty list of channel names, got {names!r}", "channels")
    for i, n in enumerate(names):
        _check_channel(n, stations, ctx, f"channels[{i}]")
        if n in names[:i]:
            raise ctx.err(f"channel {n!r} appears twice", f"channels[{i}]")
    return list(names)


def _meta(obj: Mapping, ctx: _JsonCtx) -> dict[str, Any]:
    meta = {}
    if "sample_rate_hz" in obj:
        meta["sample_rate_hz"] = ctx.real(obj, "sample_rate_hz", min_value=0.0, strict_min=True,
                                          allow_none=True)
    for k in ("description", "comment"):
        if k in obj:
            v = obj[k]
            if v is not None and not isinstance(v, str):
                raise ctx.err(f"expected a string, got {v!r}", k)
            meta[k] = v
    return meta


def _read_time(obj: Mapping, folder: Path, stations: _Stations, ctx: _JsonCtx) -> TimeRecord:
    ctx.keys(obj, _TIME_REQUIRED, _TIME_OPTIONAL)
    rid = obj["id"]
    speed = ctx.real(obj, "speed_rpm")
    names = _channel_list(obj, stations, ctx)
    noise = ctx.real(obj, "noise_std", min_value=0.0, allow_none=True)
    dc_valid = ctx.flag(obj, "dc_valid")
    steady = ctx.flag(obj, "steady")
    meta = _meta(obj, ctx)
    path, fname = _resolve_file(folder, ctx.string(obj, "file"), ctx, "file")
    header, data = _read_csv(path, fname)
    _check_header(header, ["time_s"] + names, fname,
                  "expected 'time_s' then one column per channel: " + ", ".join(names))
    col = {n: j for j, n in enumerate(header)}
    channels = {c: data[:, col[c]] for c in names}
    base = None
    bm = obj.get("base_motion")
    if bm is not None:
        if not isinstance(bm, str) or not bm.strip():
            raise ctx.err(f"expected null or a CSV file name, got {bm!r}", "base_motion")
        bpath, bname = _resolve_file(folder, bm, ctx, "base_motion")
        base = _read_base_motion(bpath, bname)
    try:
        return TimeRecord(id=rid, speed_rpm=speed, time_s=data[:, 0], channels=channels,
                          base_motion=base, dc_valid=dc_valid, steady=steady, noise_std=noise,
                          meta=meta)
    except ValueError as exc:  # pragma: no cover - every rule is checked above
        raise MeasurementError(str(exc), file=fname) from None


def _read_base_motion(path: Path, fname: str) -> BaseMotion:
    header, data = _read_csv(path, fname)
    if header[0] != "time_s":
        raise MeasurementError(f"first column must be 'time_s', got {header[0]!r}", file=fname,
                               column=header[0], header=True)
    allowed = set(BASE_MOTION_COLUMNS)
    for name in header[1:]:
        if name not in allowed:
            raise MeasurementError("unexpected column; expected 'time_s' then any of "
                                   + ", ".join(BASE_MOTION_COLUMNS), file=fname, column=name,
                                   header=True)
    given = {name: data[:, j] for j, name in enumerate(header) if j > 0}
    try:
        return BaseMotion.from_columns(data[:, 0], given)
    except ValueError as exc:  # e.g. a derivative overflowing for huge values on a tiny step
        raise MeasurementError(f"base motion cannot be completed: {exc}", file=fname) from None


def read_measurement_set(folder: str | os.PathLike,
                         stations: Iterable[str | int] | None = None) -> MeasurementSet:
    """Read and validate a measurement set in the format "rotor-measurements/1".

    Parameters
    ----------
    folder : path
        Folder holding ``measurement.json`` and the CSV files.
    stations : iterable of str or int, optional
        Station names of the rig that channels and excitations may refer to; node numbers may be
        given as ``12``, ``"12"`` or ``"N12"`` (equivalent). Default: ``D1, D2, B1, B2`` and any node
        number.

    Returns
    -------
    MeasurementSet
        With ``rig`` resolved against the folder and ``path`` set to the folder.

    Raises
    ------
    MeasurementError
        For anything that does not follow the format (see the module docstring); the message names
        the file and, where applicable, record, key, column and row.
    """
    folder = Path(folder)
    st = _Stations(stations)
    jpath = folder / _JSON_NAME
    ctx = _JsonCtx()
    try:
        text = jpath.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeasurementError(f"file is missing (expected at {jpath})", file=_JSON_NAME) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasurementError(f"cannot be read as UTF-8 text: {exc}", file=_JSON_NAME) from None
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MeasurementError(f"is not valid JSON: {exc.msg} at line {exc.lineno}, "
                               f"column {exc.colno}", file=_JSON_NAME) from None
    except ValueError as exc:
        raise MeasurementError(str(exc), file=_JSON_NAME) from None
    if not isinstance(doc, dict):
        raise ctx.err(f"expected a JSON object at top level, got {type(doc).__name__}")
    if "format" not in doc:
        raise ctx.err(f"required key is missing; expected {FORMAT!r}", "format")
    if doc["format"] != FORMAT:
        raise ctx.err(f"unknown format {doc['format']!r}; this reader reads {FORMAT!r}", "format")
    ctx.keys(doc, _SET_KEYS_REQUIRED, _SET_KEYS_OPTIONAL)
    description = doc.get("description")
    description = "" if description is None else description
    if not isinstance(description, str):
        raise ctx.err(f"expected a string, got {description!r}", "description")
    rig = doc.get("rig")
    if rig is not None:
        if not isinstance(rig, str) or not rig.strip():
            raise ctx.err(f"expected null or a path to a rig file, got {rig!r}", "rig")
        rig_path = (folder / rig).resolve()
        if not rig_path.is_file():
            raise MeasurementError(f"rig file is missing (listed in {_JSON_NAME}, key 'rig', "
                                   f"expected at {rig_path})", file=rig)
        rig = rig_path
    recs = doc["records"]
    if not isinstance(recs, list):
        raise ctx.err(f"expected a list of records, got {type(recs).__name__}", "records")
    records: list[Record] = []
    seen: set[str] = set()
    for i, obj in enumerate(recs):
        rctx = _JsonCtx(f"records[{i}]")
        if not isinstance(obj, dict):
            raise rctx.err(f"expected an object, got {obj!r}")
        rid = obj.get("id")
        if not isinstance(rid, str) or not rid.strip():
            raise rctx.err(f"expected a non-empty string, got {rid!r}", "id")
        rctx = _JsonCtx(rid)
        if rid in seen:
            raise rctx.err("id appears twice in the set", "id")
        seen.add(rid)
        kind = obj.get("kind")
        if kind == "frf":
            records.append(_read_frf(obj, folder, st, rctx))
        elif kind == "time":
            records.append(_read_time(obj, folder, st, rctx))
        else:
            raise rctx.err(f"unknown kind {kind!r}; expected 'frf' or 'time'", "kind")
    return MeasurementSet(description=description, rig=rig, records=tuple(records),
                          path=folder.resolve())


def _reject_constant(name: str) -> float:
    raise ValueError(f"value {name} is not allowed (NaN and infinity are not valid here)")


# --------------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------------
_SAFE_RE = re.compile(r"[^A-Za-z0-9._-]+")


def _file_stem(rid: str, used: set[str]) -> str:
    stem = _SAFE_RE.sub("_", rid).strip("._") or "record"
    cand, k = stem, 1
    while cand.lower() in used:
        k += 1
        cand = f"{stem}_{k}"
    used.add(cand.lower())
    return cand


def _write_csv(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> None:
    data = np.column_stack([np.asarray(c, dtype=float) for c in columns])
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(header) + "\n")
        # '%.17g' writes every float64 so that float() reads back the same bits
        np.savetxt(fh, data, fmt="%.17g", delimiter=",")


def _json_number(v: float) -> int | float:
    return int(v) if float(v).is_integer() and abs(v) < 2 ** 53 else float(v)


def write_measurement_set(set_or_records: MeasurementSet | Iterable[Record],
                          folder: str | os.PathLike, description: str | None = None,
                          rig: str | os.PathLike | None = None, *,
                          overwrite: bool = False) -> Path:
    """Write a measurement set as ``measurement.json`` plus one CSV per record (and base motion).

    Floats are written with 17 significant digits, so :func:`read_measurement_set` reads back the
    same float64 values. Of a base motion only the measured columns (:attr:`BaseMotion.measured`)
    are written; the reader recomputes the derived ones identically. File names are the record ids
    with characters other than ``A-Za-z0-9._-`` replaced by ``_``. Of ``meta`` only the format's
    keys (``sample_rate_hz``, ``description``, ``comment``) are written.

    Parameters
    ----------
    set_or_records : MeasurementSet or iterable of records
    folder : path
        Created if needed.
    description : str, optional
        Default: the set's description, or ``""``.
    rig : path, optional
        Rig configuration file; written relative to ``folder`` when possible. Default: the set's rig.
    overwrite : bool
        Replace an existing ``measurement.json`` in ``folder``. Default False.

    Returns
    -------
    Path
        The path of ``measurement.json``.

    Raises
    ------
    FileExistsError
        If ``measurement.json`` exists and ``overwrite`` is False.
    """
    if isinstance(set_or_records, MeasurementSet):
        mset = set_or_records
        if description is None:
            description = mset.description
        if rig is None:
            rig = mset.rig
    else:
        mset = MeasurementSet(description=description or "", records=tuple(set_or_records))
    description = description or ""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    jpath = folder / _JSON_NAME
    if jpath.exists() and not overwrite:
        raise FileExistsError(f"{jpath} exists; pass overwrite=True to replace it")
    rig_text = None
    if rig is not None:
        rig_p = Path(rig)
        if rig_p.is_absolute():
            try:
                rig_text = Path(os.path.relpath(rig_p, folder.resolve())).as_posix()
            except ValueError:  # other drive on Windows
                rig_text = rig_p.as_posix()
        else:
            rig_text = rig_p.as_posix()
    used: set[str] = set()
    entries = []
    for r in mset.records:
        stem = _file_stem(r.id, used)
        entry: dict[str, Any] = {"id": r.id, "kind": r.kind, "file": f"{stem}.csv",
                                 "speed_rpm": _json_number(r.speed_rpm)}
        names = list(r.channels)
        if isinstance(r, FrfRecord):
            entry["excitation"] = {"station": r.station, "direction": r.direction}
            entry["channels"] = names
            header = ["frequency_hz"]
            cols = [r.frequency_hz]
            for c in names:
                header += [f"{c}_re", f"{c}_im"]
                cols += [r.channels[c].real, r.channels[c].imag]
        else:
            header = ["time_s"] + names
            cols = [r.time_s] + [r.channels[c] for c in names]
            entry["base_motion"] = None
            if r.base_motion is not None:
                bstem = _file_stem(f"{stem}_base_motion", used)
                entry["base_motion"] = f"{bstem}.csv"
                bm = r.base_motion
                measured = list(bm.measured)
                _write_csv(folder / f"{bstem}.csv", ["time_s"] + measured,
                           [bm.time_s] + [getattr(bm, n) for n in measured])
            entry["channels"] = names
            entry["dc_valid"] = r.dc_valid
            entry["steady"] = r.steady
        if r.noise_std is not None:
            entry["noise_std"] = r.noise_std
        for k in _META_KEYS:
            if k in r.meta:
                entry[k] = r.meta[k]
        _write_csv(folder / entry["file"], header, cols)
        entries.append(entry)
    doc = {"format": FORMAT, "description": description, "rig": rig_text, "records": entries}
    jpath.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return jpath
