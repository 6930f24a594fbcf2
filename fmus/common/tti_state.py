"""FMU state serialization shared by the project's facades (shipped inside each FMU): data only.

fmi2SerializeFMUstate gives, and fmi2DeSerializeFMUstate takes, bytes that can only describe
data, never code (no pickle: another FMI host may hand the FMU any bytes):

    MAGIC (8 bytes) | version (uint32 LE) | header length H (uint32 LE) | header (H bytes, UTF-8
    JSON) | payload (the arrays' raw bytes, back to back)

The header holds `arrays`, the typed field table (per array: dtype, shape, offset and length
in the payload), and `tree`, the state's structure: JSON scalars (None, bool, int, float, str)
as themselves, and tagged nodes {"list": [...]}, {"tuple": [...]}, {"set": [...]},
{"dict": [[key, value], ...]}, {"array": i}, {"scalar": i} (a numpy scalar, a 0-d array i),
{"object": name, "state": node}. An object is one of the classes the facade names (its own
model classes, e.g. the vehicle's CarModel): it is rebuilt without calling its constructor,
from its `__getstate__` data (`__setstate__`, or the instance dict). Arrays are bit-exact
(raw bytes), floats exact (JSON holds repr, NaN and infinities); so a round trip is exact.

Decoding checks everything before building anything (magic, version, sizes, dtypes among
numeric and bool, shapes against lengths, offsets inside the payload, nesting depth, known
tags and class names) and raises StateError naming the field and the rule.
"""
from __future__ import annotations

import json
import struct

import numpy as np

MAGIC = b"TTISTAT\x00"
VERSION = 1
_HEAD = struct.Struct("<8sII")
MAX_DEPTH = 64            # nesting of the tree (a state is a few levels deep)
MAX_HEADER = 64 << 20     # bytes of header JSON
# numeric and bool dtypes only: an object dtype would need pickle
_KINDS = set("biufc")
_DTYPES = {d.str: d for d in map(np.dtype, (
    "?", "i1", "<i2", "<i4", "<i8", "u1", "<u2", "<u4", "<u8", "<f2", "<f4", "<f8", "<c8", "<c16"))}


class StateError(ValueError):
    """Bytes that are not a state of this FMU: names the field and the rule."""


class Invalid:
    """What `from_bytes` of a facade hands pythonfmu for bad bytes (pythonfmu must not see an
    exception): fmi2SetFMUstate refuses it with the reason."""

    def __init__(self, reason: str):
        self.reason = reason


class Deserialized(dict):
    """A state that came in as bytes (fmi2DeSerializeFMUstate): not made by this instance, so
    fmi2SetFMUstate checks it whole; the instance's own in-memory copies are trusted."""


class Codec:
    """to_bytes/from_bytes for states made of data and of instances of `classes`."""

    def __init__(self, *classes):
        self.classes = {c.__name__: c for c in classes}
        self.structure_only = False

    @classmethod
    def checker(cls) -> "Codec":
        """A codec that checks bytes without any FMU's classes (the master, before a resume):
        its from_bytes gives an object as {"object": name, "state": its attributes}."""
        codec = cls()
        codec.structure_only = True
        return codec

    # ------------------------------------------------------------------ encoding
    def to_bytes(self, state) -> bytes:
        arrays: list[np.ndarray] = []
        tree = self._encode(state, arrays, 0)
        table, offset = [], 0
        for a in arrays:
            table.append({"dtype": a.dtype.str, "shape": list(a.shape), "offset": offset,
                          "nbytes": a.nbytes})
            offset += a.nbytes
        header = json.dumps({"arrays": table, "tree": tree}, allow_nan=True,
                            separators=(",", ":")).encode("utf-8")
        return b"".join([_HEAD.pack(MAGIC, VERSION, len(header)), header]
                        + [a.tobytes() for a in arrays])

    def _encode(self, v, arrays, depth):
        if depth > MAX_DEPTH:
            raise StateError(f"state nested deeper than {MAX_DEPTH} levels")
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, (int, float)) and type(v) in (int, float):
            return v
        if isinstance(v, (np.ndarray, np.generic)):
            a = np.asarray(v)
            a = np.array(a, dtype=a.dtype.newbyteorder("<"), order="C") \
                if a.dtype.kind in _KINDS else a
            if a.dtype.str not in _DTYPES:
                raise StateError(f"an array of dtype {a.dtype} cannot be serialized (numeric "
                                 "and bool only)")
            arrays.append(a)
            return {"scalar" if isinstance(v, np.generic) else "array": len(arrays) - 1}
        sub = lambda x: self._encode(x, arrays, depth + 1)  # noqa: E731
        if type(v) is list:
            return {"list": [sub(x) for x in v]}
        if type(v) is tuple:
            return {"tuple": [sub(x) for x in v]}
        if type(v) in (set, frozenset):
            return {"set": [sub(x) for x in sorted(v, key=repr)]}
        if type(v) is dict:
            return {"dict": [[sub(k), sub(x)] for k, x in v.items()]}
        name = type(v).__name__
        if self.classes.get(name) is type(v):
            state = v.__getstate__()
            if not isinstance(state, dict):
                raise StateError(f"{name}: its state is not a dict of attributes")
            return {"object": name, "state": sub(dict(state))}
        raise StateError(f"a {type(v).__module__}.{name} cannot be serialized (data and "
                         f"{', '.join(self.classes) or 'no classes'} only)")

    # ------------------------------------------------------------------ decoding
    def from_bytes(self, data) -> object:
        data = bytes(data)
        if len(data) < _HEAD.size:
            raise StateError(f"{len(data)} bytes: shorter than the {_HEAD.size}-byte header")
        magic, version, n = _HEAD.unpack_from(data)
        if magic != MAGIC:
            raise StateError(f"magic = {magic!r}: not a serialized state of this FMU "
                             f"(expected {MAGIC!r})")
        if version != VERSION:
            raise StateError(f"version = {version}: this FMU reads version {VERSION}")
        if n > min(MAX_HEADER, len(data) - _HEAD.size):
            raise StateError(f"header length = {n}: beyond the {len(data)} bytes given")
        try:
            header = json.loads(data[_HEAD.size:_HEAD.size + n].decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as err:
            raise StateError(f"header: not UTF-8 JSON ({err})") from None
        if not isinstance(header, dict) or set(header) != {"arrays", "tree"} \
                or not isinstance(header["arrays"], list):
            raise StateError("header: must be an object with exactly 'arrays' and 'tree'")
        payload = memoryview(data)[_HEAD.size + n:]
        arrays, end = [], 0
        for i, entry in enumerate(header["arrays"]):  # back to back: each starts where one ends
            arrays.append(_array(i, entry, payload, end))
            end += arrays[-1].nbytes
        if end != len(payload):
            raise StateError(f"payload = {len(payload)} bytes: the field table describes {end}")
        used: set[int] = set()
        value = self._decode(header["tree"], arrays, used, 0, "tree")
        if len(used) != len(arrays):
            raise StateError(f"arrays: {len(arrays) - len(used)} listed but not in the tree")
        return value

    def _decode(self, node, arrays, used, depth, where):
        if depth > MAX_DEPTH:
            raise StateError(f"{where}: nested deeper than {MAX_DEPTH} levels")
        if node is None or isinstance(node, (bool, int, float, str)):
            return node
        if not isinstance(node, dict) or len(node) not in (1, 2):
            raise StateError(f"{where}: {type(node).__name__} is not a state node")
        sub = lambda x, w: self._decode(x, arrays, used, depth + 1, w)  # noqa: E731
        tag = next(iter(node))
        body = node[tag]
        if tag in ("list", "tuple", "set", "dict") and len(node) == 1:
            if not isinstance(body, list):
                raise StateError(f"{where}.{tag}: must be a list")
            if tag == "dict":
                if not all(isinstance(p, list) and len(p) == 2 for p in body):
                    raise StateError(f"{where}.dict: every item must be a [key, value] pair")
                out = {}
                for i, (k, x) in enumerate(body):
                    key = sub(k, f"{where}.dict[{i}].key")
                    if isinstance(key, (dict, list, set, np.ndarray)):
                        raise StateError(f"{where}.dict[{i}].key: must be hashable")
                    out[key] = sub(x, f"{where}[{key!r}]")
                return out
            items = [sub(x, f"{where}[{i}]") for i, x in enumerate(body)]
            if tag == "set":
                if any(isinstance(x, (dict, list, set, np.ndarray)) for x in items):
                    raise StateError(f"{where}.set: items must be hashable")
                return set(items)
            return tuple(items) if tag == "tuple" else items
        if tag in ("array", "scalar") and len(node) == 1:
            if type(body) is not int or not 0 <= body < len(arrays) or body in used:
                raise StateError(f"{where}.{tag} = {body!r}: must name an unused entry of the "
                                 f"field table (0..{len(arrays) - 1})")
            used.add(body)
            a = arrays[body]
            if tag == "scalar":
                if a.ndim:
                    raise StateError(f"{where}.scalar: field {body} has shape {a.shape}, not ()")
                return a[()]
            return a
        if tag == "object" and set(node) == {"object", "state"}:
            cls = self.classes.get(body) if isinstance(body, str) else None
            if self.structure_only and isinstance(body, str):
                return {"object": body, "state": sub(node["state"], f"{where}.{body}")}
            if cls is None:
                raise StateError(f"{where}.object = {body!r}: not a class of this FMU's state "
                                 f"({', '.join(self.classes) or 'none'})")
            state = sub(node["state"], f"{where}.{body}")
            if not isinstance(state, dict) or not all(isinstance(k, str) for k in state):
                raise StateError(f"{where}.{body}: its state must be a dict of attribute names")
            obj = cls.__new__(cls)
            if getattr(cls, "__setstate__", None) is not getattr(object, "__setstate__", None):
                obj.__setstate__(state)
            else:
                obj.__dict__.update(state)
            return obj
        raise StateError(f"{where}: unknown node {sorted(node)!r}")


def _array(i: int, entry, payload, start: int) -> np.ndarray:
    where = f"arrays[{i}]"
    if not isinstance(entry, dict) or set(entry) != {"dtype", "shape", "offset", "nbytes"}:
        raise StateError(f"{where}: must have exactly dtype, shape, offset, nbytes")
    # looked up in a fixed table: numpy's own parser of dtype strings is not for untrusted text
    dtype = _DTYPES.get(entry["dtype"]) if isinstance(entry["dtype"], str) else None
    if dtype is None:
        raise StateError(f"{where}.dtype = {entry['dtype']!r}: must be a little-endian numeric "
                         "or bool dtype")
    shape = entry["shape"]
    if not isinstance(shape, list) or len(shape) > 32 \
            or not all(type(d) is int and d >= 0 for d in shape):
        raise StateError(f"{where}.shape = {shape!r}: must be a list of at most 32 sizes >= 0")
    offset, nbytes = entry["offset"], entry["nbytes"]
    size = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if type(nbytes) is not int or nbytes != size:
        raise StateError(f"{where}.nbytes = {nbytes!r}: shape {shape} of {dtype} is {size} bytes")
    if type(offset) is not int or offset != start:
        raise StateError(f"{where}.offset = {offset!r}: must be {start} (the fields lie back to "
                         "back in the payload)")
    if offset + nbytes > len(payload):
        raise StateError(f"{where}: bytes {offset}..{offset + nbytes} lie beyond the "
                         f"{len(payload)}-byte payload (truncated?)")
    # a copy: the state owns its arrays (writable, independent of the bytes handed in)
    return np.frombuffer(payload[offset:offset + nbytes], dtype=dtype).reshape(shape).copy()


# ---------------------------------------------------------------------- the facades' hooks
def hooks(*classes):
    """(_fmu_state_to_bytes, _fmu_state_from_bytes) for a facade class body: staticmethods
    (pythonfmu calls them on the class) that never raise, since pythonfmu 0.7 turns an exception
    in a callback into fmi2Fatal and then double-frees the instance (tti_vehicle_facade). A state
    that cannot be written gives b"" (the master refuses an empty state); bad bytes give an
    Invalid, which the facade's fmi2SetFMUstate refuses with the reason as a logged error."""
    codec = Codec(*classes)

    def to_bytes(state) -> bytes:
        try:
            return codec.to_bytes(state)
        except StateError:
            return b""

    def from_bytes(data):
        try:
            state = codec.from_bytes(data)
            return Deserialized(state) if isinstance(state, dict) else state
        except StateError as err:
            return Invalid(f"fmi2DeSerializeFMUstate: {err}")

    return staticmethod(to_bytes), staticmethod(from_bytes)


def check_keys(state, expected) -> None:
    """A restored state must be a dict with exactly the keys `expected` (StateError if not)."""
    if isinstance(state, Invalid):
        raise StateError(f"not a state of this FMU ({state.reason})")
    if not isinstance(state, dict):
        raise StateError(f"the state is a {type(state).__name__}, not a dict")
    missing = [k for k in expected if k not in state]
    unknown = [k for k in state if k not in expected]
    if missing or unknown:
        raise StateError("the state's fields differ from this FMU's: "
                         + "; ".join(filter(None, [missing and f"missing {missing}",
                                                   unknown and f"unknown {unknown!r}"])))


def check_arrays(state: dict, mine: dict) -> None:
    """The fields of a state named in `mine` must be float64 arrays of the shapes of `mine`'s
    (the instance's own arrays, sized by the build), or dicts of them with the same keys."""
    for k, own in mine.items():
        v = state[k]
        if isinstance(own, dict):
            if not isinstance(v, dict) or set(v) != set(own):
                raise StateError(f"state.{k}: must be a dict with the keys {sorted(own)}")
            pairs = [(f"state.{k}[{q!r}]", v[q], own[q]) for q in own]
        else:
            pairs = [(f"state.{k}", v, own)]
        for where, a, ref in pairs:
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != ref.shape:
                raise StateError(f"{where}: must be a float64 array of shape {ref.shape}")


def check_like(state: dict, template: dict, where: str = "state", shapes: bool = False,
               nullable=()) -> None:
    """Each field whose value in `template` (the instance's own state) is a number, string,
    array, dict or model object (a class of a `tti_` module) must have the same kind in `state`:
    arrays the same dtype and number of axes (and shape with `shapes`, for a model whose sizes
    the build fixes), objects the same class, checked attribute by attribute; StateError naming
    the field. Top-level fields in `nullable` (an error message) may also be None."""
    for k, mine in template.items():
        if k not in state or mine is None or (k in nullable and state[k] is None):
            continue
        v, name = state[k], f"{where}.{k}"
        if isinstance(mine, dict):
            if not isinstance(v, dict):
                raise StateError(f"{name}: must be a dict")
            check_like(v, mine, name, shapes)
        elif type(mine).__module__.startswith("tti_") and hasattr(mine, "__dict__"):
            if type(v) is not type(mine):
                raise StateError(f"{name}: must be a {type(mine).__name__}")
            check_like(vars(v), vars(mine), name, shapes)
        elif isinstance(mine, np.ndarray):
            if not isinstance(v, np.ndarray) or v.dtype != mine.dtype or v.ndim != mine.ndim \
                    or (shapes and v.shape != mine.shape):
                raise StateError(f"{name}: must be an array of {mine.dtype} with "
                                 + (f"shape {mine.shape}" if shapes else f"{mine.ndim} axes"))
        elif isinstance(mine, (bool, np.bool_)):
            if not isinstance(v, (bool, np.bool_)):
                raise StateError(f"{name} = {v!r}: must be a bool")
        elif isinstance(mine, (int, float, np.number)):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.number)):
                raise StateError(f"{name} = {v!r}: must be a number")
        elif isinstance(mine, str) and not isinstance(v, str):
            raise StateError(f"{name} = {v!r}: must be a string")
        elif isinstance(mine, (list, tuple)) and shapes and mine and (
                type(v) is not type(mine) or len(v) != len(mine)):
            raise StateError(f"{name}: must be a {type(mine).__name__} of {len(mine)} items")
