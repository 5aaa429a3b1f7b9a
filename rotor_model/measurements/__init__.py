"""Measurement sets in the format "rotor-measurements/1": reader, writer and record objects.

Where this sits in the pipeline
-------------------------------
This module is the entry point of measured (or synthetic) data::

    folder (measurement.json + CSV) --read_measurement_set--> MeasurementSet --> updating / diagnosis
    MeasurementSet or records ------write_measurement_set---> folder

It depends only on the standard library, numpy and scipy, so it can be imported on its own
(``import rotor_model.measurements``). The format is specified in
``docs/measurement-format.md``; this docstring restates the parts the reader enforces.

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

The package holds the format's names and error (:mod:`~rotor_model.measurements.names`), the records
(:mod:`~rotor_model.measurements.records`) and the folder reader and writer (:mod:`~rotor_model.measurements.files`);
every public name is importable from here.
"""
from .files import read_measurement_set, write_measurement_set
from .names import BASE_MOTION_COLUMNS, DEFAULT_STATIONS, FORMAT, MeasurementError, normalise_station, parse_channel
from .records import BaseMotion, FrfRecord, MeasurementSet, TimeRecord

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
