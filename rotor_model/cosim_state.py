"""Versioned, checked binary format for co-simulation states (pipeline: results -> **FMU state**).

The FMU's ``fmi2SerializeFMUstate`` / ``fmi2DeSerializeFMUstate`` write and read these bytes, and bytes may come
from anywhere (a file, another tool, a corrupted buffer): decoding never executes anything (no pickle), checks
every length and a checksum before it parses, and raises :class:`StateFormatError` naming what is wrong.

Layout (all integers little-endian)::

    offset  size       field
    0       8          magic b"ORSTATE\\0"
    8       2          format version (FORMAT_VERSION)
    10      2          flags (0)
    12      4          number of arrays
    16      8          metadata length M [bytes]
    24      8          array data length D [bytes], a multiple of 8
    32      M          metadata: UTF-8 JSON (the value tree, arrays replaced by descriptors)
    32+M    D          the arrays' float64 values, little-endian, C order, one after the other
    32+M+D  32         SHA-256 of bytes [0, 32+M+D)

The value tree may hold None, bool, int, float (NaN and infinities included), str, list, tuple, set/frozenset of
scalars, dict with str keys, float64 numpy arrays of any shape, and the dataclasses listed in
:data:`REGISTERED_TYPES` (e.g. the stepper's state). JSON holds them as: plain JSON for None, bool, int, finite
float, str and list; one-key objects tagged ``$dict``, ``$tuple``, ``$set``, ``$float`` (non-finite), ``$array``
and ``$obj`` for the rest, so that nothing is ambiguous.

:func:`encode_cosim_state` / :func:`decode_cosim_state` add the checks for the dict that
:meth:`rotor_model.cosim.CosimRotor.get_state` returns (keys ``params, t, flags, pending, stepper``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import math
import struct

import numpy as np

MAGIC = b"ORSTATE\x00"
FORMAT_VERSION = 2
_HEADER = struct.Struct("<8sHHIQQ")
_DIGEST = 32
#: Upper limits on what a decoder accepts [bytes]; a larger claim is refused before anything is read.
MAX_METADATA = 16 << 20
MAX_DATA = 1 << 30
MAX_DEPTH = 32
#: Dataclasses the format may carry: tag -> "module:qualname" (imported on decode only by this table).
REGISTERED_TYPES = {"StepperState": "rotor_model.solvers.stepper:StepperState"}
#: Keys of the dict CosimRotor.get_state returns.
COSIM_STATE_KEYS = ("params", "t", "flags", "pending", "stepper")


class StateFormatError(ValueError):
    """Bytes that are not a state of this format (or not of this kind); the message says what was expected."""


# ---------------------------------------------------------------------------------------------- encode
def _registered_tag(obj) -> str | None:
    cls = type(obj)
    for tag, where in REGISTERED_TYPES.items():
        if f"{cls.__module__}:{cls.__qualname__}" == where:
            return tag
    return None


def _to_json(obj, arrays: list, depth: int = 0):
    if depth > MAX_DEPTH:
        raise StateFormatError(f"state: nesting deeper than {MAX_DEPTH} levels")
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else {"$float": repr(x)}
    if isinstance(obj, np.ndarray):
        if obj.dtype != np.float64:
            raise StateFormatError(f"state: arrays must be float64, got an array of dtype {obj.dtype} "
                                   f"and shape {obj.shape}")
        arrays.append(np.ascontiguousarray(obj, dtype="<f8"))
        return {"$array": len(arrays) - 1, "shape": list(obj.shape)}
    if isinstance(obj, list):
        return [_to_json(v, arrays, depth + 1) for v in obj]
    if isinstance(obj, tuple):
        return {"$tuple": [_to_json(v, arrays, depth + 1) for v in obj]}
    if isinstance(obj, (set, frozenset)):
        items = [_to_json(v, arrays, depth + 1) for v in obj]
        if any(isinstance(v, (dict, list)) for v in items):
            raise StateFormatError("state: sets may hold only scalars (None, bool, int, float, str)")
        return {"$set": sorted(items, key=repr)}
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str) or k.startswith("$"):
                raise StateFormatError(f"state: dict keys must be str not starting with '$', got "
                                       f"{type(k).__name__} {k!r}")
            out[k] = _to_json(v, arrays, depth + 1)
        return {"$dict": out}
    tag = _registered_tag(obj) if dataclasses.is_dataclass(obj) and not isinstance(obj, type) else None
    if tag is not None:
        fields = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        return {"$obj": tag, "fields": _to_json(fields, arrays, depth + 1)}
    raise StateFormatError(f"state: cannot store a value of type {type(obj).__module__}.{type(obj).__qualname__}")


def encode(tree, kind: str) -> bytes:
    """Bytes of ``tree`` (see the module docstring for what it may hold), tagged with ``kind``."""
    arrays: list = []
    body = {"kind": str(kind), "tree": _to_json(tree, arrays)}
    meta = json.dumps(body, separators=(",", ":"), allow_nan=False).encode("utf-8")
    data = b"".join(a.tobytes() for a in arrays)
    head = _HEADER.pack(MAGIC, FORMAT_VERSION, 0, len(arrays), len(meta), len(data))
    blob = head + meta + data
    return blob + hashlib.sha256(blob).digest()


# ---------------------------------------------------------------------------------------------- decode
def _class_of(tag):
    where = REGISTERED_TYPES.get(tag) if isinstance(tag, str) else None
    if where is None:
        raise StateFormatError(f"state: unknown object type {tag!r}; expected one of {sorted(REGISTERED_TYPES)}")
    module, _, name = where.partition(":")
    return getattr(importlib.import_module(module), name)


def _from_json(node, arrays: list, used: set, depth: int = 0):
    if depth > MAX_DEPTH:
        raise StateFormatError(f"state: nesting deeper than {MAX_DEPTH} levels")
    if node is None or isinstance(node, (bool, str, int, float)):
        return node
    if isinstance(node, list):
        return [_from_json(v, arrays, used, depth + 1) for v in node]
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise StateFormatError(f"state: malformed metadata node {str(node)[:80]!r}")
    if "$dict" in node and len(node) == 1 and isinstance(node["$dict"], dict):
        return {k: _from_json(v, arrays, used, depth + 1) for k, v in node["$dict"].items()}
    if "$tuple" in node and len(node) == 1 and isinstance(node["$tuple"], list):
        return tuple(_from_json(v, arrays, used, depth + 1) for v in node["$tuple"])
    if "$set" in node and len(node) == 1 and isinstance(node["$set"], list):
        items = [_from_json(v, arrays, used, depth + 1) for v in node["$set"]]
        if any(isinstance(v, (list, dict, tuple, set, np.ndarray)) for v in items):
            raise StateFormatError("state: a set holds a non-scalar")
        return set(items)
    if "$float" in node and len(node) == 1 and node["$float"] in ("nan", "inf", "-inf"):
        return float(node["$float"])
    if "$array" in node and len(node) == 2 and "shape" in node:
        i = node["$array"]
        if not (type(i) is int and 0 <= i < len(arrays)) or i in used:
            raise StateFormatError(f"state: array index {i!r} is not one of the {len(arrays)} stored arrays "
                                   f"(or is used twice)")
        used.add(i)
        return arrays[i]
    if "$obj" in node and len(node) == 2 and "fields" in node:
        cls = _class_of(node["$obj"])
        fields = _from_json(node["fields"], arrays, used, depth + 1)
        if not isinstance(fields, dict):
            raise StateFormatError(f"state: fields of {node['$obj']} are not a dict")
        expected = {f.name for f in dataclasses.fields(cls)}
        if set(fields) != expected:
            raise StateFormatError(f"state: {node['$obj']} fields {sorted(fields)}, expected {sorted(expected)}")
        return cls(**fields)
    raise StateFormatError(f"state: malformed metadata node {str(node)[:80]!r}")


def _array_table(tree, out: list, depth: int = 0):
    """Array descriptors (index, shape) in the order they appear (for the size check before decoding)."""
    if depth > MAX_DEPTH + 2:
        raise StateFormatError(f"state: nesting deeper than {MAX_DEPTH} levels")
    if isinstance(tree, dict):
        if "$array" in tree:
            out.append((tree.get("$array"), tree.get("shape")))
            return
        for v in tree.values():
            _array_table(v, out, depth + 1)
    elif isinstance(tree, list):
        for v in tree:
            _array_table(v, out, depth + 1)


def decode(data, kind: str):
    """The value tree stored in ``data`` by :func:`encode` with the same ``kind``; StateFormatError otherwise."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise StateFormatError(f"state: expected bytes, got {type(data).__name__}")
    data = bytes(data)
    n = len(data)
    if n < _HEADER.size + _DIGEST:
        raise StateFormatError(f"state: {n} bytes is shorter than the smallest valid state "
                               f"({_HEADER.size + _DIGEST} bytes); truncated or not a state")
    magic, version, flags, n_arrays, meta_len, data_len = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise StateFormatError(f"state: bad magic {magic!r}, expected {MAGIC!r} (not an onboard-rotor state)")
    if version != FORMAT_VERSION:
        raise StateFormatError(f"state: format version {version}, this build reads version {FORMAT_VERSION}")
    if flags != 0:
        raise StateFormatError(f"state: flags {flags:#x}, expected 0")
    if meta_len > MAX_METADATA or data_len > MAX_DATA or data_len % 8:
        raise StateFormatError(f"state: sizes out of range (metadata {meta_len} bytes, at most {MAX_METADATA}; "
                               f"array data {data_len} bytes, a multiple of 8 up to {MAX_DATA})")
    expected = _HEADER.size + meta_len + data_len + _DIGEST
    if n != expected:
        raise StateFormatError(f"state: {n} bytes, the header announces {expected} "
                               f"({'truncated' if n < expected else 'trailing bytes'})")
    body = data[:-_DIGEST]
    if hashlib.sha256(body).digest() != data[-_DIGEST:]:
        raise StateFormatError("state: checksum mismatch (SHA-256): the bytes were changed or corrupted")
    try:
        meta = json.loads(body[_HEADER.size:_HEADER.size + meta_len].decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise StateFormatError(f"state: metadata is not UTF-8 JSON: {exc}") from None
    if not isinstance(meta, dict) or set(meta) != {"kind", "tree"}:
        raise StateFormatError("state: metadata must be an object with keys 'kind' and 'tree'")
    if meta["kind"] != kind:
        raise StateFormatError(f"state: kind {meta['kind']!r}, expected {kind!r}")
    table: list = []
    _array_table(meta["tree"], table)
    if len(table) != n_arrays:
        raise StateFormatError(f"state: {len(table)} array descriptors, the header announces {n_arrays}")
    arrays, offset = [], _HEADER.size + meta_len
    for k, (i, shape) in enumerate(table):
        if i != k or not isinstance(shape, list) or not all(type(d) is int and d >= 0 for d in shape):
            raise StateFormatError(f"state: array descriptor {k} is malformed (index {i!r}, shape {shape!r})")
        count = math.prod(shape)
        if offset + 8 * count > _HEADER.size + meta_len + data_len:
            raise StateFormatError(f"state: array {k} of shape {tuple(shape)} runs past the array data")
        arrays.append(np.frombuffer(body, dtype="<f8", count=count, offset=offset).reshape(shape)
                      .astype(np.float64, copy=True))
        offset += 8 * count
    if offset != _HEADER.size + meta_len + data_len:
        raise StateFormatError(f"state: the arrays use {offset - _HEADER.size - meta_len} of the "
                               f"{data_len} bytes of array data")
    return _from_json(meta["tree"], arrays, set())


# ---------------------------------------------------------------------------------------------- cosim state
def check_cosim_state(state) -> dict:
    """``state`` if it has the shape of :meth:`CosimRotor.get_state`'s dict; StateFormatError naming the field."""
    if not isinstance(state, dict) or set(state) != set(COSIM_STATE_KEYS):
        got = sorted(state) if isinstance(state, dict) else type(state).__name__
        raise StateFormatError(f"cosim state: expected a dict with keys {list(COSIM_STATE_KEYS)}, got {got}")
    params = state["params"]
    if not isinstance(params, dict) or not all(isinstance(v, (bool, int, float)) for v in params.values()):
        raise StateFormatError("cosim state: 'params' must map names to numbers or booleans")
    if not isinstance(state["t"], (int, float)) or isinstance(state["t"], bool) or not math.isfinite(state["t"]):
        raise StateFormatError(f"cosim state: 't' must be a finite number [s], got {state['t']!r}")
    if not isinstance(state["flags"], set) or not all(isinstance(f, str) for f in state["flags"]):
        raise StateFormatError("cosim state: 'flags' must be a set of str")
    if not isinstance(state["pending"], list) or not all(isinstance(m, str) for m in state["pending"]):
        raise StateFormatError("cosim state: 'pending' must be a list of str")
    st = state["stepper"]
    if st is not None and _registered_tag(st) is None and not isinstance(st, dict):
        raise StateFormatError(f"cosim state: 'stepper' must be None or a stepper state, got {type(st).__name__}")
    return state


def encode_cosim_state(state: dict) -> bytes:
    """Bytes of a :meth:`CosimRotor.get_state` dict."""
    return encode(check_cosim_state(state), kind="cosim-rotor")


def decode_cosim_state(data) -> dict:
    """The :meth:`CosimRotor.get_state` dict stored by :func:`encode_cosim_state`; StateFormatError otherwise."""
    return check_cosim_state(decode(data, kind="cosim-rotor"))
