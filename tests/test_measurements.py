"""Tests of rotor_model.measurements: reader and writer of "rotor-measurements/1" sets.

Reference for every rule: docs/measurement-format.md (every refusal raises MeasurementError with a message naming
the file, record, key, column and row where they apply). Exact comparisons (tolerance 0) are used wherever the claim is bit-exactness of
the CSV round trip ('%.17g' reproduces every float64). Derivative tests use the cubic-spline error
theory cited in each docstring.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rotor_model.measurements import (
    BASE_MOTION_COLUMNS,
    FORMAT,
    BaseMotion,
    FrfRecord,
    MeasurementError,
    MeasurementSet,
    TimeRecord,
    parse_channel,
    read_measurement_set,
    write_measurement_set,
)

# ROTOR_MEASUREMENTS_EXAMPLES=3000 runs a longer search (the default keeps the suite fast)
HYP = settings(max_examples=int(os.environ.get("ROTOR_MEASUREMENTS_EXAMPLES", "80")), deadline=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# --------------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------------
def _bits(a: np.ndarray) -> np.ndarray:
    """View float / complex arrays as integers, so that equality means bit-for-bit equality."""
    a = np.ascontiguousarray(a)
    return a.view(np.int64)


def assert_records_identical(a, b) -> None:
    """Field-by-field bitwise equality of two records (arrays compared through their bits)."""
    assert type(a) is type(b)
    assert a.id == b.id and a.speed_rpm == b.speed_rpm and a.noise_std == b.noise_std
    assert dict(a.meta) == dict(b.meta)
    assert list(a.channels) == list(b.channels)
    for k in a.channels:
        assert np.array_equal(_bits(a.channels[k]), _bits(b.channels[k])), k
    if isinstance(a, FrfRecord):
        assert (a.station, a.direction) == (b.station, b.direction)
        assert np.array_equal(_bits(a.frequency_hz), _bits(b.frequency_hz))
    else:
        assert (a.dc_valid, a.steady) == (b.dc_valid, b.steady)
        assert np.array_equal(_bits(a.time_s), _bits(b.time_s))
        assert (a.base_motion is None) == (b.base_motion is None)
        if a.base_motion is not None:
            ba, bb = a.base_motion, b.base_motion
            assert ba.derived == bb.derived and ba.zeroed == bb.zeroed
            assert np.array_equal(_bits(ba.time_s), _bits(bb.time_s))
            for n in BASE_MOTION_COLUMNS:
                assert np.array_equal(_bits(getattr(ba, n)), _bits(getattr(bb, n))), n


def example_set(rng: np.random.Generator | None = None, rig: Path | None = None) -> MeasurementSet:
    """The three records of the format document's example, filled with random data."""
    rng = rng or np.random.default_rng(1)
    f = np.linspace(0.0, 200.0, 41)
    frf = FrfRecord(id="frf_d2x", speed_rpm=0.0, station="D2", direction="x", frequency_hz=f,
                    channels={c: rng.normal(size=f.size) * 1e-6 + 1j * rng.normal(size=f.size) * 1e-7
                              for c in ("D2x", "D2z")},
                    noise_std=1e-9, meta={"sample_rate_hz": 2048.0, "comment": "hammer 086C03"})
    t = 8.0 + np.arange(200) / 1000.0
    chans = ("D1x", "D1z", "D2x", "D2z")
    run = TimeRecord(id="run_992", speed_rpm=992.0, time_s=t,
                     channels={c: rng.normal(size=t.size) * 1e-5 for c in chans},
                     steady=True, noise_std=2e-7, meta={"description": "unbalance run"})
    tb = np.arange(150) / 500.0
    bm = BaseMotion.from_columns(tb, {"base_rz": 1e-3 * np.sin(2 * np.pi * 3 * tb),
                                      "base_z_dot": 1e-2 * np.cos(2 * np.pi * 5 * tb),
                                      "base_y_ddot": 0.3 * np.sin(2 * np.pi * 7 * tb)})
    moving = TimeRecord(id="base_rz_992", speed_rpm=992.0, time_s=tb,
                        channels={c: rng.normal(size=tb.size) * 1e-5 for c in chans},
                        base_motion=bm, dc_valid=True)
    return MeasurementSet(description="example", rig=rig, records=(frf, run, moving))


def write_text_set(folder: Path, records: list[dict], files: dict[str, str], **top) -> Path:
    """Write measurement.json and CSV texts by hand (independent of the writer under test)."""
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"format": FORMAT, "description": "hand-written", "rig": None, "records": records}
    doc.update(top)
    (folder / "measurement.json").write_text(json.dumps(doc))
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def time_csv(n: int = 20, chans=("D1x", "D1z", "D2x", "D2z")) -> str:
    lines = [",".join(("time_s",) + tuple(chans))]
    for i in range(n):
        lines.append(",".join([repr(i * 1e-3)] + [repr(1e-6 * (i + k)) for k in range(len(chans))]))
    return "\n".join(lines) + "\n"


def run_rec(**kw) -> dict:
    rec = {"id": "run_992", "kind": "time", "file": "run_992.csv", "speed_rpm": 992,
           "base_motion": None, "channels": ["D1x", "D1z", "D2x", "D2z"]}
    rec.update(kw)
    return rec


def frf_rec(**kw) -> dict:
    rec = {"id": "frf_d2x", "kind": "frf", "file": "frf_d2x.csv", "speed_rpm": 0,
           "excitation": {"station": "D2", "direction": "x"}, "channels": ["D2x", "D2z"]}
    rec.update(kw)
    return rec


def frf_csv(n: int = 10) -> str:
    lines = ["frequency_hz,D2x_re,D2x_im,D2z_re,D2z_im"]
    for i in range(n):
        lines.append(f"{i * 0.5!r},1e-6,-2e-7,{i * 1e-8!r},3e-9")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------
# round trip and reading
# --------------------------------------------------------------------------------------------------
def test_round_trip_is_bit_exact(tmp_path):
    """Reference: the writer's contract (17 significant digits reproduce a float64 exactly, IEEE 754
    / C99 printf '%.17g'). Tolerance 0: every array is compared bit for bit, also the base-motion
    columns the reader re-derives (same inputs, same spline -> same bits), and a second write of
    the read set gives byte-identical files."""
    rig = tmp_path / "rigs" / "rig.toml"
    rig.parent.mkdir()
    rig.write_text("# rig\n")
    original = example_set(rig=rig)
    write_measurement_set(original, tmp_path / "a")
    back = read_measurement_set(tmp_path / "a")
    assert back.description == "example"
    assert back.rig == rig.resolve()
    assert back.path == (tmp_path / "a").resolve()
    assert back.ids == original.ids
    for a, b in zip(original.records, back.records):
        assert_records_identical(a, b)
    assert back.record("base_rz_992").base_motion.derived == (
        "base_y", "base_y_dot", "base_z", "base_z_ddot", "base_rz_dot", "base_rz_ddot")
    write_measurement_set(back, tmp_path / "b")
    for p in (tmp_path / "a").iterdir():
        if p.name != "measurement.json":
            assert p.read_bytes() == (tmp_path / "b" / p.name).read_bytes(), p.name
    ja = json.loads((tmp_path / "a" / "measurement.json").read_text())
    jb = json.loads((tmp_path / "b" / "measurement.json").read_text())
    assert ja["records"] == jb["records"]
    assert (tmp_path / "b" / jb["rig"]).resolve() == rig.resolve()


def test_reads_the_format_document_example(tmp_path):
    """Reference: the JSON example of measurement-format.md, with hand-written CSVs (so the reader is
    checked independently of the writer). Values are compared exactly: the CSV texts are Python
    reprs, which float() parses back to the same float64."""
    base = "time_s,base_rz\n" + "".join(f"{i * 1e-3!r},{1e-4 * i!r}\n" for i in range(20))
    write_text_set(tmp_path, [frf_rec(), run_rec(),
                              run_rec(id="base_rz_992", file="base_rz_992.csv",
                                      base_motion="base_rz_992_input.csv")],
                   {"frf_d2x.csv": frf_csv(), "run_992.csv": time_csv(),
                    "base_rz_992.csv": time_csv(), "base_rz_992_input.csv": base})
    s = read_measurement_set(tmp_path)
    assert [r.id for r in s.frf_records] == ["frf_d2x"]
    assert [r.id for r in s.time_records] == ["run_992", "base_rz_992"]
    frf = s.record("frf_d2x")
    assert (frf.station, frf.direction, frf.speed_rpm) == ("D2", "x", 0.0)
    assert frf.channels["D2x"][3] == 1e-6 - 2e-7j
    assert frf.frequency_hz[-1] == 4.5
    run = s.record("run_992")
    assert run.base_motion is None and run.dc_valid is False and run.steady is False
    assert run.channels["D2z"][5] == 1e-6 * 8
    bm = s.record("base_rz_992").base_motion
    assert bm.derived == ("base_rz_dot", "base_rz_ddot")
    assert set(bm.zeroed) == set(BASE_MOTION_COLUMNS) - {"base_rz", "base_rz_dot", "base_rz_ddot"}
    # a ramp: the spline reproduces it exactly up to rounding (1e-4 rad / 1e-3 s = 0.1 rad/s)
    np.testing.assert_allclose(bm.base_rz_dot, 0.1, rtol=1e-9)
    np.testing.assert_allclose(bm.base_rz_ddot, 0.0, atol=1e-6)
    assert not np.any(bm.base_x)
    with pytest.raises(KeyError, match="nope"):
        s.record("nope")


def test_optional_keys_and_node_stations(tmp_path):
    """Reference: measurement-format.md -- optional noise_std, sample_rate_hz, dc_valid, steady; a
    station may be a node number (written 12 or N12). Exact comparisons of parsed JSON values."""
    write_text_set(tmp_path, [
        run_rec(channels=["N12x", "7z"], noise_std=1e-7, sample_rate_hz=1000, dc_valid=True,
                steady=True, comment="c", description="d"),
        frf_rec(excitation={"station": 12, "direction": "z"})],
        {"run_992.csv": time_csv(chans=("N12x", "7z")), "frf_d2x.csv": frf_csv()})
    s = read_measurement_set(tmp_path)
    run = s.record("run_992")
    assert run.noise_std == 1e-7 and run.dc_valid and run.steady
    assert dict(run.meta) == {"sample_rate_hz": 1000.0, "comment": "c", "description": "d"}
    assert s.record("frf_d2x").station == "N12"
    assert parse_channel("7z") == ("N7", "z") and parse_channel("N12x") == ("N12", "x")
    # an explicit station list restricts; node numbers match in either spelling
    read_measurement_set(tmp_path, stations=["D2", 12, "N7"])
    with pytest.raises(MeasurementError, match=r"station 'N12' is not a station of the rig"):
        read_measurement_set(tmp_path, stations=["D1", "D2", "7"])


def test_records_are_immutable():
    """Reference: frozen specifications (the records are immutable). No tolerance: a behavioural check."""
    rec = example_set().records[1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.speed_rpm = 1.0
    with pytest.raises(ValueError):
        rec.time_s[0] = 1.0
    with pytest.raises(TypeError):
        rec.channels["D1x"] = np.zeros(3)
    assert rec.speed_rad_s == pytest.approx(992 * 2 * np.pi / 60, rel=1e-15)
    assert rec.rotor_angle()[0] == pytest.approx(rec.speed_rad_s * 8.0, rel=1e-15)


def test_constructors_validate():
    """Reference: the package's error form -- messages name the quantity, the range and the value."""
    with pytest.raises(ValueError, match=r"direction 'y' is not x or z"):
        parse_channel("D1y")
    with pytest.raises(ValueError, match=r"frequency_hz: expected strictly increasing"):
        FrfRecord("a", 0.0, "D1", "x", [1.0, 1.0], {"D1x": [0j, 0j]})
    with pytest.raises(ValueError, match=r"noise_std: expected a finite number >= 0, got -1"):
        TimeRecord("a", 0.0, [0.0, 1.0], {"D1x": [0.0, 0.0]}, noise_std=-1)
    with pytest.raises(ValueError, match=r"expected 2 samples"):
        TimeRecord("a", 0.0, [0.0, 1.0], {"D1x": [0.0, 0.0, 1.0]})
    with pytest.raises(ValueError, match=r"id 'a' appears twice"):
        r = TimeRecord("a", 0.0, [0.0, 1.0], {"D1x": [0.0, 0.0]})
        MeasurementSet(records=(r, r))


def test_writer_refuses_to_overwrite(tmp_path):
    """Reference: writer contract (overwrite=False by default). Behavioural check, no tolerance."""
    write_measurement_set(example_set(), tmp_path)
    with pytest.raises(FileExistsError):
        write_measurement_set(example_set(), tmp_path)
    write_measurement_set(list(example_set().records), tmp_path, description="again",
                          overwrite=True)
    assert read_measurement_set(tmp_path).description == "again"


# --------------------------------------------------------------------------------------------------
# derivatives of base motion
# --------------------------------------------------------------------------------------------------
W = 2 * np.pi * 16.5  # rad/s, the 1X frequency at 992 rpm
PHASE = 0.3


def _sine_errors(fs: float, given: str):
    """Relative max errors of computed derivatives for A sin(W t + PHASE) sampled at fs over 0.5 s."""
    h = 1.0 / fs
    t = np.arange(0.0, 0.5, h)
    a = 1e-4
    y = {0: a * np.sin(W * t + PHASE), 1: a * W * np.cos(W * t + PHASE),
         2: -a * W ** 2 * np.sin(W * t + PHASE)}
    order = {"": 0, "_dot": 1, "_ddot": 2}[given]
    bm = BaseMotion.from_columns(t, {f"base_z{given}": y[order]})
    e = {k: np.abs(getattr(bm, f"base_z{s}") - y[k]) / (a * W ** k)
         for k, s in ((0, ""), (1, "_dot"), (2, "_ddot"))}
    return W * h, e, bm


def test_derivatives_of_sinusoid_interior_bounds():
    """Reference: cubic spline interpolation error (Hall & Meyer 1976, J. Approx. Theory 16:105):
    |f' - s'| <= h^3/24 |f''''|, and on a uniform grid the knot second derivatives satisfy
    (M[i-1] + 4 M[i] + M[i+1]) / 6 = (f[i-1] - 2 f[i] + f[i+1]) / h^2, whose solution is
    M[i] = f''[i] - h^2/12 f''''[i] + O(h^4). For A sin(W t) this gives the relative bounds
    (W h)^3/24 for the first and (W h)^2/12 for the second derivative. Checked away from the ends
    (20 samples), where the not-a-knot end condition's influence has decayed by 0.27^20; 5 % margin
    on the second-derivative bound covers the O(h^4) remainder ((W h)^2/12 * (W h)^2 ~ 1 %)."""
    for fs in (1000.0, 2000.0):
        wh, e, bm = _sine_errors(fs, "")
        inner = slice(20, -20)
        assert e[0].max() == 0.0  # the given level is kept unchanged
        assert e[1][inner].max() <= wh ** 3 / 24
        assert e[2][inner].max() <= 1.05 * wh ** 2 / 12
        assert bm.derived == ("base_z_dot", "base_z_ddot")


def test_derivative_convergence_rates_whole_record():
    """Reference: spline error orders (Hall & Meyer 1976; de Boor, A Practical Guide to Splines, ch. V):
    O(h^3) for s' and O(h^2) for s'' including the not-a-knot ends. The least-squares slope of
    log(max error) over fs = 500..4000 Hz must be within 0.2 of 3 and 2 (the asymptotic regime:
    W h <= 0.21). Same rates for ddot from a given dot (O(h^3) derivative of the dot spline, held to
    slope >= 2.8) and for the level integrated from dot (O(h^4) spline quadrature, held >= 3.5)."""
    fss = np.array([500.0, 1000.0, 2000.0, 4000.0])
    logh = -np.log(fss)
    e1 = [_sine_errors(fs, "")[1][1].max() for fs in fss]
    e2 = [_sine_errors(fs, "")[1][2].max() for fs in fss]
    assert abs(np.polyfit(logh, np.log(e1), 1)[0] - 3.0) < 0.2
    assert abs(np.polyfit(logh, np.log(e2), 1)[0] - 2.0) < 0.2
    d2 = [_sine_errors(fs, "_dot")[1][2].max() for fs in fss]
    d0 = [_sine_errors(fs, "_dot")[1][0] for fs in fss]
    # the integrated level is zero at the first sample: compare up to that constant
    d0 = [np.abs(e - e[0]).max() for e in d0]
    assert np.polyfit(logh, np.log(d2), 1)[0] > 2.8
    assert np.polyfit(logh, np.log(d0), 1)[0] > 3.5
    _, _, bm = _sine_errors(1000.0, "_dot")
    assert bm.derived == ("base_z", "base_z_ddot")
    _, _, bm = _sine_errors(1000.0, "_ddot")
    assert bm.derived == ("base_z", "base_z_dot")


def test_zero_base_motion_columns():
    """Reference: measurement-format.md 'Missing columns are zero'. Exact: zero arrays, not derived."""
    bm = BaseMotion.from_columns([0.0, 0.1, 0.2], {})
    assert bm.is_zero and bm.derived == () and bm.zeroed == BASE_MOTION_COLUMNS
    assert bm.measured == ()


# --------------------------------------------------------------------------------------------------
# each rejection rule, with the message content
# --------------------------------------------------------------------------------------------------
def _good(tmp_path) -> Path:
    return write_text_set(tmp_path, [frf_rec(), run_rec()],
                          {"frf_d2x.csv": frf_csv(), "run_992.csv": time_csv()})


def _reject(folder, **kw) -> MeasurementError:
    with pytest.raises(MeasurementError) as info:
        read_measurement_set(folder, **kw)
    return info.value


def _edit_json(folder: Path, fn) -> None:
    p = folder / "measurement.json"
    doc = json.loads(p.read_text())
    fn(doc)
    p.write_text(json.dumps(doc))


def _edit_csv(folder: Path, name: str, row: int, col: int, value: str) -> None:
    """Set cell (data row `row`, 1-based; column index `col`) of a CSV to `value`."""
    p = folder / name
    lines = p.read_text().splitlines()
    cells = lines[row].split(",")
    cells[col] = value
    lines[row] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")


def test_reject_non_numeric_cell_message(tmp_path):
    """Reference: the task's example message. Exact string comparison."""
    f = _good(tmp_path)
    _edit_csv(f, "run_992.csv", 17, 4, "abc")
    e = _reject(f)
    assert str(e) == "run_992.csv, column 'D2z', row 17 (line 18): value 'abc' is not a number"
    assert (e.file, e.column, e.row) == ("run_992.csv", "D2z", 17)


@pytest.mark.parametrize("value, words", [("nan", "not finite"), ("inf", "not finite"),
                                          ("-Infinity", "not finite"), ("", "not a number"),
                                          ("1_0", "not a number"), ("1.2.3", "not a number")])
def test_reject_bad_cells(tmp_path, value, words):
    """Reference: format doc -- non-numeric cells, NaN or infinite values. Names file, column, row."""
    f = _good(tmp_path)
    _edit_csv(f, "frf_d2x.csv", 3, 2, value)
    e = _reject(f)
    assert (e.file, e.column, e.row) == ("frf_d2x.csv", "D2x_im", 3)
    assert words in str(e) and str(e).startswith("frf_d2x.csv, column 'D2x_im', row 3 (line 4)")


@pytest.mark.parametrize("value", ["0.004", "0.005"])  # goes back / repeats the previous time
def test_reject_non_monotonic_first_column(tmp_path, value):
    """Reference: format doc -- first column monotonic (strictly increasing: a repeated time or
    frequency has no meaning). Row 7 holds time 0.006; setting it to 0.004/0.005 breaks it there."""
    f = _good(tmp_path)
    _edit_csv(f, "run_992.csv", 7, 0, value)
    e = _reject(f)
    assert (e.file, e.column, e.row) == ("run_992.csv", "time_s", 7)
    assert "strictly increasing" in str(e)
    assert "np.float64" not in str(e)            # plain numbers in the message, not numpy reprs


def test_reject_negative_speed(tmp_path):
    """Reference: format doc -- speed_rpm is the spin speed, >= 0 (a negative one was read and refused only later,
    by the analyses). The message names the record's key, the range and the value."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][0].update(speed_rpm=-992))
    e = _reject(f)
    assert e.file == "measurement.json" and "speed_rpm" in str(e) and ">= 0" in str(e) and "-992" in str(e)


@pytest.mark.parametrize("n", [0, 1])
def test_reject_fewer_than_two_rows(tmp_path, n):
    """Reference: format doc -- fewer than 2 rows. Names the file and the first column."""
    f = _good(tmp_path)
    (f / "run_992.csv").write_text(time_csv(n))
    e = _reject(f)
    assert (e.file, e.column) == ("run_992.csv", "time_s")
    assert f"{n} data row(s); at least 2 are required" in str(e)


def test_reject_empty_file(tmp_path):
    """Reference: format doc -- one header row. An empty file names the file and the header."""
    f = _good(tmp_path)
    (f / "frf_d2x.csv").write_text("")
    e = _reject(f)
    assert e.file == "frf_d2x.csv" and "header (line 1)" in str(e)


def test_reject_ragged_row(tmp_path):
    """Reference: format doc -- comma-separated table; a row with a missing cell names that row."""
    f = _good(tmp_path)
    p = f / "run_992.csv"
    lines = p.read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0]
    p.write_text("\n".join(lines) + "\n")
    e = _reject(f)
    assert (e.file, e.row) == ("run_992.csv", 5) and "4 cells, the header has 5" in str(e)


@pytest.mark.parametrize("fmt", [None, "rotor-measurements/2", 1])
def test_reject_missing_or_unknown_format(tmp_path, fmt):
    """Reference: format doc -- a missing or unknown `format`. Names measurement.json and the key."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d.pop("format") if fmt is None else d.update(format=fmt))
    e = _reject(f)
    assert (e.file, e.key) == ("measurement.json", "format")
    assert str(e).startswith("measurement.json, key 'format': ")


def test_reject_missing_record_file(tmp_path):
    """Reference: format doc -- a record whose file is missing. Names the file and the record."""
    f = _good(tmp_path)
    (f / "run_992.csv").unlink()
    e = _reject(f)
    assert e.file == "run_992.csv"
    assert str(e).startswith("run_992.csv: file is missing") and "'run_992'" in str(e)


def test_reject_missing_json(tmp_path):
    """Reference: format doc -- a set is a folder holding measurement.json."""
    e = _reject(tmp_path)
    assert e.file == "measurement.json" and "missing" in str(e)


def test_reject_invalid_json(tmp_path):
    """Reference: format doc -- measurement.json is JSON; NaN is not JSON (RFC 8259)."""
    f = _good(tmp_path)
    (f / "measurement.json").write_text('{"format": "rotor-measurements/1", "records": [')
    assert "not valid JSON" in str(_reject(f))
    (f / "measurement.json").write_text('{"format": "rotor-measurements/1", "records": [], '
                                        '"description": NaN}')
    assert _reject(f).file == "measurement.json"


def test_reject_unknown_kind(tmp_path):
    """Reference: format doc -- unknown `kind`. Names file, record and key."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][1].update(kind="orbit"))
    e = _reject(f)
    assert str(e) == ("measurement.json, record 'run_992', key 'kind': unknown kind 'orbit'; "
                      "expected 'frf' or 'time'")


@pytest.mark.parametrize("where", ["record", "top", "excitation"])
def test_reject_unknown_key(tmp_path, where):
    """Reference: the brief -- unknown keys are errors naming the key (a misspelt 'noise_sd' must not
    be silently ignored)."""
    f = _good(tmp_path)
    if where == "record":
        _edit_json(f, lambda d: d["records"][1].update(noise_sd=1e-7))
        key = "noise_sd"
    elif where == "top":
        _edit_json(f, lambda d: d.update(rigg=None))
        key = "rigg"
    else:
        _edit_json(f, lambda d: d["records"][0]["excitation"].update(force=1))
        key = "excitation.force"
    e = _reject(f)
    assert (e.file, e.key) == ("measurement.json", key) and "unknown key" in str(e)


def test_reject_missing_required_key(tmp_path):
    """Reference: format doc's record layout; a record without `channels` names the key."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][0].pop("channels"))
    e = _reject(f)
    assert (e.file, e.record, e.key) == ("measurement.json", "frf_d2x", "channels")


@pytest.mark.parametrize("name, words", [("D3x", "station 'D3' is not a station of the rig"),
                                         ("D2y", "direction 'y' is not x or z"),
                                         ("z", "expected '<station><direction>'")])
def test_reject_bad_channel_names(tmp_path, name, words):
    """Reference: format doc -- channel names that are not stations of the rig, a direction other
    than x or z. Both the JSON list and the CSV header carry the name: the JSON is checked first."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][1]["channels"].__setitem__(2, name))
    (f / "run_992.csv").write_text(time_csv(chans=("D1x", "D1z", name, "D2z")))
    e = _reject(f)
    assert (e.file, e.record, e.key) == ("measurement.json", "run_992", "channels[2]")
    assert words in str(e)


@pytest.mark.parametrize("exc, key", [({"station": "D5", "direction": "x"}, "excitation.station"),
                                      ({"station": "D2", "direction": "y"},
                                       "excitation.direction")])
def test_reject_bad_excitation(tmp_path, exc, key):
    """Reference: format doc -- excitation station is a station of the rig, direction x or z."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][0].update(excitation=exc))
    e = _reject(f)
    assert (e.file, e.key) == ("measurement.json", key)


@pytest.mark.parametrize("header, column, words", [
    ("frequency_hz,D2x_re,D2x_im,D2z_re", "D2z_im", "missing"),
    ("frequency_hz,D2x_re,D2x_im,D2z_re,D2z_im,D1x_re", "D1x_re", "unexpected column"),
    ("freq,D2x_re,D2x_im,D2z_re,D2z_im", "freq", "first column must be 'frequency_hz'"),
    ("frequency_hz,D2x_re,D2x_re,D2z_re,D2z_im", "D2x_re", "appears twice"),
])
def test_reject_bad_frf_header(tmp_path, header, column, words):
    """Reference: format doc -- FRF columns frequency_hz then <channel>_re, <channel>_im per channel."""
    f = _good(tmp_path)
    n = header.count(",") + 1
    rows = "".join(",".join([repr(i * 1.0)] + ["0"] * (n - 1)) + "\n" for i in range(5))
    (f / "frf_d2x.csv").write_text(header + "\n" + rows)
    e = _reject(f)
    assert (e.file, e.column, e.row) == ("frf_d2x.csv", column, None)
    assert words in str(e) and "header (line 1)" in str(e)


def test_reject_base_motion_problems(tmp_path):
    """Reference: format doc -- base_motion CSV has time_s and any of the 18 names; its file must
    exist; its cells follow the same rules."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][1].update(base_motion="bm.csv"))
    e = _reject(f)
    assert e.file == "bm.csv" and "missing" in str(e)
    (f / "bm.csv").write_text("time_s,base_q\n0,0\n1,0\n")
    e = _reject(f)
    assert (e.file, e.column) == ("bm.csv", "base_q") and "unexpected column" in str(e)
    (f / "bm.csv").write_text("time_s,base_x\n0,0\n1,x\n2,0\n")
    e = _reject(f)
    assert (e.file, e.column, e.row) == ("bm.csv", "base_x", 2)


def test_reject_missing_rig_file(tmp_path):
    """Reference: format doc -- rig is a path, relative to the set, to a rig configuration file."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d.update(rig="rig.toml"))
    e = _reject(f)
    assert e.file == "rig.toml" and "key 'rig'" in str(e)


@pytest.mark.parametrize("key, value", [("speed_rpm", "992"), ("speed_rpm", True),
                                        ("noise_std", -1.0), ("dc_valid", "yes"),
                                        ("sample_rate_hz", 0), ("id", "")])
def test_reject_bad_json_values(tmp_path, key, value):
    """Reference: format doc's types (numbers, booleans, non-empty ids); the package's error form."""
    f = _good(tmp_path)
    _edit_json(f, lambda d: d["records"][1].update({key: value}))
    e = _reject(f)
    assert (e.file, e.key) == ("measurement.json", key)


# --------------------------------------------------------------------------------------------------
# property-based: valid generated sets round-trip; randomly broken sets end in a named error
# --------------------------------------------------------------------------------------------------
STATION_POOL = ("D1", "D2", "B1", "B2", "N3", "12")


@st.composite
def records_strategy(draw):
    """A valid list of 1-4 records with random shapes, channels, flags and base motions."""
    n_rec = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    recs = []
    for i in range(n_rec):
        n = draw(st.integers(2, 12))
        chans = draw(st.lists(st.sampled_from([s + d for s in STATION_POOL for d in "xz"]),
                              min_size=1, max_size=4, unique=True))
        scale = 10.0 ** draw(st.integers(-300, 300))
        start = draw(st.floats(-1e3, 1e3))
        axis = start + np.cumsum(rng.uniform(1e-3, 1.0, n))
        noise = draw(st.one_of(st.none(), st.floats(0, 1e-3)))
        if draw(st.booleans()):
            recs.append(FrfRecord(
                id=f"frf{i}", speed_rpm=draw(st.floats(0.0, 1e4)),
                station=draw(st.sampled_from(STATION_POOL)), direction=draw(st.sampled_from("xz")),
                frequency_hz=axis - axis[0], noise_std=noise,
                channels={c: scale * (rng.normal(size=n) + 1j * rng.normal(size=n)) for c in chans}))
        else:
            bm = None
            if draw(st.booleans()):
                cols = draw(st.lists(st.sampled_from(BASE_MOTION_COLUMNS), max_size=5, unique=True))
                m = draw(st.integers(2, 12))
                tb = np.cumsum(rng.uniform(1e-3, 1.0, m))
                bm = BaseMotion.from_columns(tb, {c: rng.normal(size=m) for c in cols})
            recs.append(TimeRecord(
                id=f"run {i}/x", speed_rpm=draw(st.floats(0.0, 1e4)), time_s=axis,
                channels={c: scale * rng.normal(size=n) for c in chans}, base_motion=bm,
                dc_valid=draw(st.booleans()), steady=draw(st.booleans()), noise_std=noise,
                meta={"comment": draw(st.text(max_size=5))}))
    return recs


@HYP
@given(records_strategy())
def test_property_round_trip(recs):
    """Reference: writer contract. Random sizes, magnitudes from 1e-300 to 1e300, ids with unsafe
    filename characters, base motions with random column subsets. Tolerance 0 (bitwise)."""
    with tempfile.TemporaryDirectory() as d:
        write_measurement_set(recs, d, description="generated")
        back = read_measurement_set(d, stations=STATION_POOL)
        assert len(back.records) == len(recs)
        for a, b in zip(recs, back.records):
            assert_records_identical(a, b)


def _csv_files(folder: Path) -> dict[str, dict]:
    """{csv name: {'kind': 'frf'|'time'|'base', 'channels': [...]}} from measurement.json."""
    doc = json.loads((folder / "measurement.json").read_text())
    out = {}
    for r in doc["records"]:
        out[r["file"]] = {"kind": r["kind"]}
        if r.get("base_motion"):
            out[r["base_motion"]] = {"kind": "base"}
    return out


def _read_table(p: Path) -> list[list[str]]:
    return [line.split(",") for line in p.read_text().splitlines()]


def _write_table(p: Path, rows: list[list[str]]) -> None:
    p.write_text("".join(",".join(r) + "\n" for r in rows))


BREAKS = ("cell", "swap", "drop_column", "rename_json", "rename_header", "truncate",
          "delete_file", "delete_json", "format", "kind", "unknown_key", "ragged", "missing_key")


@HYP
@given(records_strategy(), st.sampled_from(BREAKS), st.data())
def test_property_broken_sets_raise_named_errors(recs, how, data):
    """Reference: format doc's rejection list and the brief's breakages. Each broken set must raise
    MeasurementError (never another exception) whose message starts with the file name, and whose
    column and row are those of the corrupted cell where the rule concerns a cell."""
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        write_measurement_set(recs, folder)
        files = _csv_files(folder)
        name = data.draw(st.sampled_from(sorted(files)))
        path = folder / name
        rows = _read_table(path)
        exp = {"file": name}  # expected attributes of the error
        if how == "cell":
            r = data.draw(st.integers(1, len(rows) - 1))
            c = data.draw(st.integers(0, len(rows[0]) - 1))
            rows[r][c] = data.draw(st.sampled_from(["abc", "nan", "inf", "-inf", "", "1_0", "--1",
                                                    "NaN", "1e999", "0x10", "1,2"[0:1] + "j"]))
            _write_table(path, rows)
            exp.update(column=rows[0][c], row=r)
        elif how == "swap":
            assume(len(rows) >= 3)
            i = data.draw(st.integers(1, len(rows) - 2))
            j = data.draw(st.integers(i + 1, len(rows) - 1))
            rows[i], rows[j] = rows[j], rows[i]
            _write_table(path, rows)
            exp.update(column=rows[0][0], row=i + 1)
        elif how == "drop_column":
            assume(files[name]["kind"] != "base" or len(rows[0]) > 1)
            c = data.draw(st.integers(0, len(rows[0]) - 1))
            if files[name]["kind"] == "base":
                c = 0  # any subset of base-motion columns is valid, except without time_s
            dropped = rows[0][c]
            rows = [r[:c] + r[c + 1:] for r in rows]
            _write_table(path, rows)
            exp.update(column=dropped if c > 0 else (rows[0][0] if rows[0] else None))
            if not rows[0]:
                exp.pop("column")
        elif how in ("rename_json", "rename_header"):
            assume(files[name]["kind"] != "base")
            bad = data.draw(st.sampled_from(["D3x", "D1y", "B2", "Q7z", "x", "N-1x"]))
            doc = json.loads((folder / "measurement.json").read_text())
            rec = next(r for r in doc["records"] if r["file"] == name)
            k = data.draw(st.integers(0, len(rec["channels"]) - 1))
            old = rec["channels"][k]
            if how == "rename_json":
                rec["channels"][k] = bad
                (folder / "measurement.json").write_text(json.dumps(doc))
                exp = {"file": "measurement.json", "key": f"channels[{k}]"}
            else:
                hit = [j for j, h in enumerate(rows[0])
                       if h.startswith(old) and h[len(old):] in ("", "_re", "_im")]
                for j in hit:
                    rows[0][j] = bad + rows[0][j][len(old):]
                _write_table(path, rows)
                exp.update(column=rows[0][hit[0]])
        elif how == "truncate":
            keep = data.draw(st.integers(0, 2))
            _write_table(path, rows[:keep])
            if keep == 2:
                exp.update(column=rows[0][0])
        elif how == "delete_file":
            path.unlink()
        elif how == "delete_json":
            (folder / "measurement.json").unlink()
            exp = {"file": "measurement.json"}
        else:
            doc = json.loads((folder / "measurement.json").read_text())
            k = data.draw(st.integers(0, len(doc["records"]) - 1))
            if how == "format":
                bad = data.draw(st.sampled_from([None, "", "rotor-measurements/0", 1]))
                if bad is None:
                    del doc["format"]
                else:
                    doc["format"] = bad
                exp = {"file": "measurement.json", "key": "format"}
            elif how == "kind":
                doc["records"][k]["kind"] = data.draw(st.sampled_from(["FRF", "orbit", None, 3]))
                exp = {"file": "measurement.json", "key": "kind"}
            elif how == "unknown_key":
                key = data.draw(st.sampled_from(["noise", "speed", "units", "channel"]))
                doc["records"][k][key] = 1
                exp = {"file": "measurement.json", "key": key}
            elif how == "missing_key":
                key = data.draw(st.sampled_from(["file", "speed_rpm", "channels"]))
                del doc["records"][k][key]
                exp = {"file": "measurement.json", "key": key}
            else:  # ragged
                doc_rows = rows
                r = data.draw(st.integers(1, len(doc_rows) - 1))
                doc_rows[r] = doc_rows[r] + ["0"]
                _write_table(path, doc_rows)
                exp.update(row=r)
            (folder / "measurement.json").write_text(json.dumps(doc))
        with pytest.raises(MeasurementError) as info:
            read_measurement_set(folder, stations=STATION_POOL)
        e = info.value
        assert str(e).startswith(exp["file"]), str(e)
        for attr, value in exp.items():
            assert getattr(e, attr) == value, (attr, str(e))
