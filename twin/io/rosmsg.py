"""ROS messages in bulk: many messages of one fixed layout serialised and read with numpy, verified by rosbags.

rosbags serialises and deserialises one message at a time in Python (5-30 us
each). A twin run writes tens of thousands of messages whose layout never
changes (the same frame names, the same array sizes), and a robot's log holds
as many that must be read. So the byte layout is learned once from rosbags
itself: a template message is serialised with a distinct sentinel in every
numeric field, the sentinels' byte offsets are found, and then whole columns
are written into (or read out of) a (messages x bytes) array. Every layout is
checked: the first and last messages are also (de)serialised by rosbags and
must agree exactly, else the slow path is used. Works for ROS 1 and for CDR
(ROS 2), whose alignment the template carries.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

_FLOAT_SENTINEL_BASE = 1.2345678901234567e-301
_INT_SENTINEL_BASE = 0x5A3C0000


def _fields(msg, prefix=""):
    """(path, value) of every numeric leaf of a rosbags message dataclass: arrays element by element, lists of
    messages as ``name[i].field``."""
    for f in dataclasses.fields(msg):
        if f.name == "__msgtype__":
            continue
        value = getattr(msg, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            yield from _fields(value, path + ".")
        elif isinstance(value, list) and value and dataclasses.is_dataclass(value[0]):
            for i, item in enumerate(value):
                yield from _fields(item, f"{path}[{i}].")
        elif isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
            for i in range(value.size):
                yield f"{path}[{i}]", value
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            yield path, value


def _parts(path: str):
    for part in path.split("."):
        if part.endswith("]"):
            name, index = part[:-1].split("[")
            yield name, int(index)
        else:
            yield part, None


def _get(msg, path: str):
    obj = msg
    for name, index in _parts(path):
        obj = getattr(obj, name)
        if index is not None:
            obj = obj[index]
    return obj


def _set(msg, path: str, value) -> None:
    parts = list(_parts(path))
    obj = msg
    for name, index in parts[:-1]:
        obj = getattr(obj, name)
        if index is not None:
            obj = obj[index]
    name, index = parts[-1]
    if index is not None:
        getattr(obj, name)[index] = value
    else:
        setattr(obj, name, type(getattr(obj, name))(value))


@dataclass(frozen=True)
class Layout:
    """Where each numeric field of one message type (with fixed strings) sits in its serialised bytes."""

    msgtype: str
    template: bytes
    offsets: dict[str, tuple[int, str]]
    """path -> (byte offset, numpy dtype), e.g. "header.stamp.sec" -> (8, "<i4")."""


def learn_layout(typestore, msgtype: str, template, ros1: bool) -> Layout:
    """The byte layout of ``template``'s type, found by serialising sentinels in each numeric field."""
    serialize = typestore.serialize_ros1 if ros1 else typestore.serialize_cdr
    probe = copy.deepcopy(template)
    kinds = {}
    for i, (path, value) in enumerate(_fields(probe)):
        is_float = isinstance(value, float) or (isinstance(value, np.ndarray) and value.dtype.kind == "f")
        _set(probe, path, _FLOAT_SENTINEL_BASE * (i + 1) if is_float else _INT_SENTINEL_BASE + i)
        kinds[path] = is_float
    raw = bytes(serialize(probe, msgtype))
    offsets = {}
    for i, path in enumerate(kinds):
        if kinds[path]:
            needle, dtype = np.array([_FLOAT_SENTINEL_BASE * (i + 1)], "<f8").tobytes(), "<f8"
        else:
            value = _INT_SENTINEL_BASE + i
            needle, dtype = np.array([value], "<u4").tobytes(), "<u4"
        where = raw.find(needle)
        if where < 0 or raw.find(needle, where + 1) >= 0:
            raise ValueError(f"{msgtype}.{path}: no unique place in the serialised message")
        offsets[path] = (where, dtype)
    base = bytes(serialize(template, msgtype))
    if len(base) != len(raw):
        raise ValueError(f"{msgtype}: the layout depends on the values")
    return Layout(msgtype, base, offsets)


def serialize_many(layout: Layout, columns: dict[str, np.ndarray], n: int) -> list[bytes]:
    """n messages: the template with ``columns[path][k]`` in message k (other fields as in the template)."""
    buf = np.tile(np.frombuffer(layout.template, np.uint8), (n, 1))
    for path, values in columns.items():
        offset, dtype = layout.offsets[path]
        width = np.dtype(dtype).itemsize
        buf[:, offset:offset + width] = np.asarray(values).astype(dtype).view(np.uint8).reshape(n, width)
    return [row.tobytes() for row in buf]


def read_many(layout: Layout, raws: list[bytes], paths: list[str]) -> dict[str, np.ndarray] | None:
    """The fields ``paths`` of every message, or None if a message's length differs from the layout's."""
    size = len(layout.template)
    if any(len(r) != size for r in raws):
        return None
    buf = np.frombuffer(b"".join(raws), np.uint8).reshape(len(raws), size)
    out = {}
    for path in paths:
        offset, dtype = layout.offsets[path]
        width = np.dtype(dtype).itemsize
        out[path] = np.ascontiguousarray(buf[:, offset:offset + width]).view(dtype).ravel()
    return out


def check_round_trip(typestore, layout: Layout, raw: bytes, ros1: bool, paths: list[str], values: dict) -> bool:
    """rosbags reads ``raw`` to exactly ``values`` at the given paths (the fast path's proof)."""
    deserialize = typestore.deserialize_ros1 if ros1 else typestore.deserialize_cdr
    msg = deserialize(raw, layout.msgtype)
    return all(float(_get(msg, p)) == float(values[p]) for p in paths)
