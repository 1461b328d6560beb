"""CDR bytes of many messages of one fixed layout at once, from numpy columns, without rclpy.

A message whose strings and sequence lengths do not change from one message to the next
(fish_sim's odom, joint_states, markers, ...) has the same bytes everywhere but at its
numbers. :class:`FixedCdr` encodes a template (a dict of the message's fields) once with
``mcap_ros2``'s encoder, from the definition rosbag2 would store (``typedefs``): canonical
CDR, little-endian, exact length, zero padding. It finds each named number by a sentinel
value (the one place its bytes occur), checks by decoding that every one of them is that
field, and then writes n messages as one (n, size) byte array: the template repeated, each
field a strided numpy view into it (one assignment per field for all n messages).

``bridge/serialized.FixedLayout`` does the same for the live nodes from rclpy's serializer
and message objects; this one needs neither, so offline bags can be written where rclpy
is not installed, and its bytes are those ``mcap_ros2`` writes (what rosbags reads).
"""

from __future__ import annotations

import copy
import random
import re
import struct
from typing import Any, Sequence

import numpy as np

from ucika_ros.bag import codec

__all__ = ["FixedCdr"]

_STEP = re.compile(r"^(\w+)(?:\[(\d+)\])?$")
_KINDS = {"float64": "<f8", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8"}
#: The struct format of each (standard sizes, little endian), for pack_one.
_STRUCT = {"f8": "<d", "i4": "<i", "u4": "<I", "i8": "<q", "u8": "<Q"}


def _walk(tree: Any, path: str) -> tuple[Any, Any]:
    """(container, key) of ``path`` (``header.stamp.sec``, ``markers[1].points[2].x``) in a
    template of dicts and lists; a missing sub-message is added as an empty dict (its fields
    take their defaults), a missing sequence element is an IndexError."""
    node = tree
    steps = path.split(".")
    for i, step in enumerate(steps):
        match = _STEP.match(step)
        if match is None:
            raise ValueError(f"{path!r}: cannot read {step!r}")
        name, index = match.group(1), match.group(2)
        last = i == len(steps) - 1
        if index is None:
            if last:
                return node, name
            node = node.setdefault(name, {})
        else:
            if last:
                return node[name], int(index)
            node = node[name][int(index)]
    raise ValueError(f"{path!r}: empty path")


def _read(obj: Any, path: str) -> Any:
    """The value at ``path`` of a decoded message (attributes and lists)."""
    for step in path.split("."):
        match = _STEP.match(step)
        obj = getattr(obj, match.group(1))
        if match.group(2) is not None:
            obj = obj[int(match.group(2))]
    return obj


def _sentinel(kind: str, rng: random.Random, seen: set) -> int | float:
    while True:
        if kind == "float64":
            value = -float(rng.randrange(1 << 40, 1 << 50)) - rng.randrange(1, 1 << 20) / (1 << 20)
        else:
            value = rng.randrange(1 << 29, 1 << 31)
        if value not in seen:
            seen.add(value)
            return value


class FixedCdr:
    """Messages of type ``type_name`` equal to ``template`` but at ``fields``.

    ``fields``: (path, ROS type) pairs, the type one of float64, int32, uint32, int64,
    uint64. :meth:`pack` takes one column of values per field and gives an (n, size) uint8
    array whose row i is message i's CDR bytes (with the 4-byte encapsulation header).
    Raises ValueError when a field cannot be located at one place (then the layout is not
    fixed, or the template does not have that field).
    """

    def __init__(self, type_name: str, template: dict, fields: Sequence[tuple[str, str]]):
        self.type_name = type_name
        self.fields = tuple(fields)
        encode, decode = codec.encoder(type_name), codec.decoder(type_name)
        base = encode(template)
        self.size = len(base)
        self._template = np.frombuffer(base, dtype=np.uint8)
        self._one = None  # pack_one's template bytes and struct formats
        rng = random.Random(0x5EED)
        for attempt in range(4):  # a sentinel's bytes can occur by chance elsewhere: others
            try:
                self._slots = self._locate(template, encode, decode, rng)
                break
            except ValueError:
                if attempt == 3:
                    raise

    def _locate(self, template: dict, encode, decode, rng: random.Random) -> list:
        type_name = self.type_name
        seen: set = set()
        probe_tree = copy.deepcopy(template)
        sentinels = []
        for path, kind in self.fields:
            if kind not in _KINDS:
                raise ValueError(f"{type_name}.{path}: {kind} is not one of {', '.join(_KINDS)}")
            container, key = _walk(probe_tree, path)
            value = _sentinel(kind, rng, seen)
            container[key] = value
            sentinels.append(value)
        probe = encode(probe_tree)
        if len(probe) != self.size:
            raise ValueError(f"{type_name}: the layout depends on the values")
        slots = []
        for (path, kind), value in zip(self.fields, sentinels):
            dtype = np.dtype(_KINDS[kind])
            pattern = np.array([value], dtype=dtype).tobytes()
            at = probe.find(pattern)
            if at < 4 or probe.find(pattern, at + 1) >= 0:
                raise ValueError(f"{type_name}.{path}: not found at one place in the encoded bytes")
            slots.append((at, dtype))
        decoded = decode(probe)
        for (path, _), value in zip(self.fields, sentinels):
            if _read(decoded, path) != value:
                raise ValueError(f"{type_name}.{path}: the located bytes do not decode as that field")
        # the template with the sentinels written at those places is the encoder's own probe:
        # nothing but the fields moved
        self._slots = slots
        if self.pack([np.array([v]) for v in sentinels])[0].tobytes() != probe:
            raise ValueError(f"{type_name}: rewriting the fields does not give the encoder's bytes")
        return slots

    def pack_one(self, values: Sequence) -> bytes:
        """One message's CDR bytes with ``values[k]`` in field k: what ``pack`` gives for one
        row, without numpy (a live writer's single message). ValueError for a value that does
        not fit its field."""
        if len(values) != len(self._slots):
            raise ValueError(f"{self.type_name}: {len(self._slots)} values needed, {len(values)} given")
        if self._one is None:
            self._one = (
                self._template.tobytes(),
                [(at, _STRUCT[dtype.str[1:]]) for at, dtype in self._slots],
            )
        template, slots = self._one
        out = bytearray(template)
        try:
            for (at, fmt), value in zip(slots, values):
                struct.pack_into(fmt, out, at, value)
        except struct.error as err:
            raise ValueError(f"{self.type_name}: {err}") from None
        return bytes(out)

    def pack(self, columns: Sequence[np.ndarray]) -> np.ndarray:
        """(n, size) uint8: row i the message with ``columns[k][i]`` in field k. Integer
        fields take integer arrays (a value out of the type's range is a ValueError)."""
        if len(columns) != len(self._slots):
            raise ValueError(f"{self.type_name}: {len(self._slots)} columns needed, {len(columns)} given")
        n = len(columns[0]) if columns else 0
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self._template
        if n == 0:
            return out
        for (at, dtype), (path, _), column in zip(self._slots, self.fields, columns):
            column = np.asarray(column)
            if column.shape != (n,):
                raise ValueError(f"{self.type_name}.{path}: {n} values needed, got shape {column.shape}")
            if dtype.kind in "iu":
                info = np.iinfo(dtype)
                if column.dtype.kind not in "iu" or column.min() < info.min or column.max() > info.max:
                    raise ValueError(f"{self.type_name}.{path}: a value does not fit {dtype.name}")
            view = np.ndarray((n,), dtype=dtype, buffer=out, offset=at, strides=(self.size,))
            view[:] = column
        return out
