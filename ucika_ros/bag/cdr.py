"""CDR bytes of many messages of one fixed layout at once, from numpy columns, without rclpy.

A message whose strings and sequence lengths do not change from one message to the next
(fish_sim's odom, joint_states, markers, ...) has the same bytes everywhere but at its
numbers. :class:`FixedCdr` encodes a template (a dict of the message's fields) once with
``mcap_ros2``'s encoder, from the definition rosbag2 would store (``typedefs``): canonical
CDR, little-endian, exact length, zero padding. It finds each named number by a sentinel
value (the one place its bytes occur) and checks by decoding that every one of them is that
field (``bridge/sentinels.locate``), and then writes n messages as one (n, size) byte
array: the template repeated, each field a strided numpy view into it (one assignment per
field for all n messages).

``bridge/serialized.FixedLayout`` locates its fields the same way for the live nodes, with
rclpy's serializer and message objects; this one needs neither, so offline bags can be
written where rclpy is not installed, and its bytes are those ``mcap_ros2`` writes (what
rosbags reads).
"""

from __future__ import annotations

import copy
import random
import struct
from typing import Any, Sequence

import numpy as np

from ucika_ros.bag import codec
from ucika_ros.bridge.sentinels import locate, steps

__all__ = ["FixedCdr"]

#: The number types a field can have.
_KINDS = ("float64", "int32", "uint32", "int64", "uint64")


def _walk(tree: Any, path: str) -> tuple[Any, Any]:
    """(container, key) of ``path`` (``header.stamp.sec``, ``markers[1].points[2].x``) in a
    template of dicts and lists; a missing sub-message is added as an empty dict (its fields
    take their defaults), a missing sequence element is an IndexError."""
    node = tree
    parts = steps(path)
    for i, (name, index) in enumerate(parts):
        last = i == len(parts) - 1
        if index is None:
            if last:
                return node, name
            node = node.setdefault(name, {})
        else:
            if last:
                return node[name], index
            node = node[name][index]
    raise ValueError(f"{path!r}: empty path")


def _runs(slots: Sequence[tuple[int, str]]) -> list[tuple[int, struct.Struct, int, int]]:
    """(offset, Struct, first, stop) of each run of fields that follow one another in the
    bytes (a stamp's sec and nanosec, a quaternion): one ``pack_into`` per run, fields
    ``first:stop``. ``slots``: (offset, byte order + struct code) per field."""
    runs: list[list] = []
    for k, (at, fmt) in enumerate(slots):
        last = runs[-1] if runs else None
        if last is not None and last[0] + struct.calcsize(last[1]) == at and last[1][0] == fmt[0]:
            last[1] += fmt[1:]
            last[3] = k + 1
        else:
            runs.append([at, fmt, k, k + 1])
    return [(at, struct.Struct(fmt), first, stop) for at, fmt, first, stop in runs]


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
        for path, kind in self.fields:
            if kind not in _KINDS:
                raise ValueError(f"{type_name}.{path}: {kind} is not one of {', '.join(_KINDS)}")
        encode = codec.encoder(type_name)
        base = encode(template)
        self.size = len(base)
        self._template = np.frombuffer(base, dtype=np.uint8)
        self._one = None  # pack_one's template bytes and struct formats

        def encoded_with(values) -> bytes:
            tree = copy.deepcopy(template)
            for (path, _), value in zip(self.fields, values):
                container, key = _walk(tree, path)
                container[key] = value
            return encode(tree)

        # mcap_ros2's encoder writes every byte (zero padding, exact length): no message
        # length to find, and the same sentinels each time give the same layout.
        decode = codec.decoder(type_name)
        located = locate(type_name, self.fields, encoded_with, decode, base, random.Random(0x5EED))
        slots: list = [None] * len(self.fields)
        for at, fmt, k in located.places:
            slots[k] = (at, located.order + fmt)
        self._formats = slots  # pack_one's struct formats
        self._slots = [(at, np.dtype(fmt)) for at, fmt in slots]
        located.verify(self.pack([np.array([v]) for v in located.sentinels])[0].tobytes())

    def pack_one(self, values: Sequence) -> bytes:
        """One message's CDR bytes with ``values[k]`` in field k: what ``pack`` gives for one
        row, without numpy (a live writer's single message). ValueError for a value that does
        not fit its field."""
        if len(values) != len(self._slots):
            raise ValueError(f"{self.type_name}: {len(self._slots)} values needed, {len(values)} given")
        template, runs = self.runs()
        out = bytearray(template)
        try:
            for at, layout, first, stop in runs:
                layout.pack_into(out, at, *values[first:stop])
        except struct.error as err:
            raise ValueError(f"{self.type_name}: {err}") from None
        return bytes(out)

    def runs(self) -> tuple[bytes, list[tuple[int, struct.Struct, int, int]]]:
        """(the template's bytes, [(offset, Struct, first, stop)]): what ``pack_one`` packs,
        a Struct per run of adjacent fields (fields ``first:stop``), for a writer that packs
        one message's runs itself."""
        if self._one is None:
            self._one = (self._template.tobytes(), _runs(self._formats))
        return self._one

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
