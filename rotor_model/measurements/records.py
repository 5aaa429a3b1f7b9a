"""Measurement records and sets (the objects of the ``rotor-measurements/1`` format, see
:mod:`rotor_model.measurements`): frozen FRF and time records, base motion, and the set. The names they use
(channels, stations, base-motion columns, format keys) and the error are in :mod:`~rotor_model.measurements.names`."""
from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import check_real
from ..units import rpm_to_rad_s
from .names import _BASE_AXES, _DIRECTIONS, _ORDERS, BASE_MOTION_COLUMNS, normalise_station, parse_channel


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
        s(self, "speed_rpm", _check_real(self.speed_rpm, f"{what} speed_rpm", min_value=0.0, unit="rpm"))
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
        s(self, "speed_rpm", _check_real(self.speed_rpm, f"{what} speed_rpm", min_value=0.0, unit="rpm"))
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
