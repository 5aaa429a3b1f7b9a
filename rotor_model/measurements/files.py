"""Reading and writing a measurement-set folder (``measurement.json`` and its CSV files; the format is described in
:mod:`rotor_model.measurements`)."""
from __future__ import annotations

import csv
import io
import json
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .names import (_DIRECTIONS, _FRF_OPTIONAL, _FRF_REQUIRED, _JSON_NAME, _META_KEYS, _SET_KEYS_OPTIONAL,
                    _SET_KEYS_REQUIRED, _TIME_OPTIONAL, _TIME_REQUIRED, BASE_MOTION_COLUMNS, FORMAT, MeasurementError,
                    _Stations, normalise_station, parse_channel)
from .records import BaseMotion, FrfRecord, MeasurementSet, Record, TimeRecord, _check_real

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
        raise MeasurementError(f"first column must be strictly increasing; value {float(first[i])!r} "
                               f"follows {float(first[i - 1])!r} in row {i}", file=fname,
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
    speed = ctx.real(obj, "speed_rpm", min_value=0.0)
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
        raise MeasurementError(f"frequency must be >= 0 Hz, got {float(f[0])!r}", file=fname,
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
    speed = ctx.real(obj, "speed_rpm", min_value=0.0)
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
