"""The checked binary state format (rotor_model.cosim_state): exact round trips of CosimRotor states, and a clean
StateFormatError for every kind of bad bytes (garbage, truncated, extended, wrong version, wrong kind, changed
bytes, sizes that contradict the header). Reference for "exact": bit equality of every float and array, and a
continued run equal to the uninterrupted one bit for bit (both run the same floating-point operations)."""
from __future__ import annotations

import hashlib
import math
import struct

import numpy as np
import pytest

from rotor_model import cosim
from rotor_model import cosim_state as cs


@pytest.fixture(scope="module")
def rotor_state():
    r = cosim.CosimRotor()
    r.initialize(0.0, [0.0] * 18)
    u = [1e-4] * 18
    for k in range(5):
        r.do_step(k * 1e-3, 1e-3, u)
    return r, r.get_state()


def _resign(blob: bytes) -> bytes:
    """Recompute the checksum after a deliberate change (to reach the checks behind it)."""
    body = blob[:-32]
    return body + hashlib.sha256(body).digest()


def test_cosim_state_round_trip_is_exact_and_continues_identically(rotor_state):
    r, state = rotor_state
    blob = cs.encode_cosim_state(state)
    back = cs.decode_cosim_state(blob)
    assert set(back) == set(cs.COSIM_STATE_KEYS)
    assert back["params"] == state["params"] and back["t"] == state["t"]
    assert back["flags"] == state["flags"] and back["pending"] == state["pending"]
    s0, s1 = state["stepper"], back["stepper"]
    assert type(s0) is type(s1)
    for name, value in vars(s0).items():
        other = getattr(s1, name)
        if isinstance(value, np.ndarray):
            assert other.dtype == np.float64 and np.array_equal(value, other)
        else:
            assert other == value and type(other) is type(value)
    r2 = cosim.CosimRotor()
    r2.set_state(back)
    r.set_state(state)
    u = [2e-4] * 18
    for k in range(5, 8):
        r.do_step(k * 1e-3, 1e-3, u)
        r2.do_step(k * 1e-3, 1e-3, u)
    assert np.array_equal(r.outputs(), r2.outputs())


def test_generic_tree_round_trip():
    tree = {"a": None, "b": True, "c": 3, "d": -0.0, "e": math.inf, "f": -math.inf, "s": "x",
            "l": [1, 2.5, "y"], "t": (1, (2, 3)), "set": {"p", "q"}, "arr": np.arange(6.0).reshape(2, 3),
            "empty": np.zeros((0, 4)), "n": math.nan}
    back = cs.decode(cs.encode(tree, "k"), "k")
    assert back["t"] == (1, (2, 3)) and back["set"] == {"p", "q"} and back["l"] == [1, 2.5, "y"]
    assert math.copysign(1.0, back["d"]) == -1.0 and back["e"] == math.inf and back["f"] == -math.inf
    assert math.isnan(back["n"])
    assert np.array_equal(back["arr"], tree["arr"]) and back["empty"].shape == (0, 4)


@pytest.mark.parametrize("value", [np.arange(3), object(), {1: 2}, {"$dict": 1}, [{1, (2,)}]],
                         ids=["int-array", "object", "int-key", "dollar-key", "set-of-tuple"])
def test_encode_refuses_what_it_cannot_store(value):
    with pytest.raises(cs.StateFormatError):
        cs.encode({"v": value}, "k")


def _blob(rotor_state):
    return cs.encode_cosim_state(rotor_state[1])


@pytest.mark.parametrize("make, words", [
    (lambda b: b"garbage" * 10, "magic"),
    (lambda b: b"", "shorter"),
    (lambda b: b[:-1], "truncated"),
    (lambda b: b[:40], "truncated"),
    (lambda b: b + b"\0", "trailing"),
    (lambda b: b[:8] + struct.pack("<H", 3) + b[10:], "version 3"),
    (lambda b: _resign(b[:8] + struct.pack("<H", 1) + b[10:]), "version 1"),   # the format before the prediction
    (lambda b: _resign(b[:8] + struct.pack("<H", 0) + b[10:]), "version 0"),
    (lambda b: b[:100] + bytes([b[100] ^ 1]) + b[101:], "checksum"),
    (lambda b: b[:-40] + bytes([b[-40] ^ 0x80]) + b[-39:], "checksum"),
    (lambda b: _resign(b[:12] + struct.pack("<I", 99) + b[16:]), "array descriptors"),
    (lambda b: _resign(b[:10] + struct.pack("<H", 1) + b[12:]), "flags"),
    (lambda b: b[:16] + struct.pack("<Q", 1 << 40) + b[24:], "out of range"),
], ids=["garbage", "empty", "minus-1-byte", "header-only", "plus-1-byte", "future-version", "old-version", "version-0",
        "flipped-meta-bit", "flipped-data-bit", "array-count", "flags", "huge-size"])
def test_bad_bytes_give_a_clean_error(rotor_state, make, words):
    bad = make(_blob(rotor_state))
    with pytest.raises(cs.StateFormatError) as exc:
        cs.decode_cosim_state(bad)
    assert words in str(exc.value)


def test_wrong_sized_array_data_is_refused(rotor_state):
    """An array descriptor that claims more values than the data section holds (checksum recomputed)."""
    blob = _blob(rotor_state)
    magic, version, flags, n_arrays, meta_len, data_len = struct.unpack_from("<8sHHIQQ", blob)
    meta = blob[32:32 + meta_len].decode()
    i = meta.index('"shape":[') + len('"shape":[')
    j = meta.index("]", i)
    bigger = meta[:i] + str(int(meta[i:j].split(",")[0]) + 1) + meta[i:j][len(meta[i:j].split(",")[0]):] + meta[j:]
    new = bigger.encode()
    head = struct.pack("<8sHHIQQ", magic, version, flags, n_arrays, len(new), data_len)
    with pytest.raises(cs.StateFormatError) as exc:
        cs.decode_cosim_state(_resign(head + new + blob[32 + meta_len:]))
    assert "array" in str(exc.value)


def test_wrong_kind_and_wrong_shape_are_refused(rotor_state):
    with pytest.raises(cs.StateFormatError, match="kind"):
        cs.decode_cosim_state(cs.encode({"params": {}}, "other"))
    with pytest.raises(cs.StateFormatError, match="keys"):
        cs.decode_cosim_state(cs.encode({"params": {}}, "cosim-rotor"))
    state = dict(rotor_state[1], t=math.nan)
    with pytest.raises(cs.StateFormatError, match="'t'"):
        cs.encode_cosim_state(state)


def test_unregistered_object_type_is_refused():
    blob = cs.encode({"x": 1}, "k").replace(b'{"$dict":{"x":1}}', b'{"$obj":"os","fields":{"$dict":{}}}')
    head = struct.unpack_from("<8sHHIQQ", blob)
    meta_len = len(b'{"kind":"k","tree":{"$obj":"os","fields":{"$dict":{}}}}')
    blob = struct.pack("<8sHHIQQ", head[0], head[1], head[2], head[3], meta_len, head[5]) + blob[32:]
    with pytest.raises(cs.StateFormatError, match="unknown object type"):
        cs.decode(_resign(blob), "k")
