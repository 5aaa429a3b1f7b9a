"""The vocabulary of the ``rotor-measurements/1`` format (see :mod:`rotor_model.measurements`): the format string,
the keys of ``measurement.json``, channel, station and base-motion column names, and the error raised when a set,
file or record does not follow the format."""
from __future__ import annotations

import re
from collections.abc import Iterable

#: The format string the package reads and writes.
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
