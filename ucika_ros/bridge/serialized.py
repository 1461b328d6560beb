"""Messages kept as their serialized (CDR) bytes, with their numbers rewritten in place.

rclpy's ``Publisher.publish(msg)`` converts a Python message to its C struct field by field
before the middleware serialises it: 10-40 us for fish_sim's messages, the largest cost of
a publish tick (docs/performance.md). ``Publisher.publish(bytes)`` sends bytes that are
already serialised (1-2 us). fish_sim's messages never change their strings (frame ids,
joint names, marker namespaces) nor the lengths of their sequences from tick to tick, so
their layout is fixed: only the numbers move.

:class:`FixedLayout` serialises a template message with the middleware's own serializer
(``rclpy.serialization.serialize_message``), once with a sentinel in every named number,
finds where each sentinel lies in those bytes, and from then on writes new values at those
offsets. Nothing here knows the CDR rules: the layout is whatever the serializer produced,
checked by decoding the rewritten bytes; a field that cannot be located unambiguously is
refused (then the caller publishes the message objects instead).
``test/test_bridge_serialized.py`` checks that the bytes decode, with rclpy and with
rosbags, to the messages the objects give for the same values.
"""

from __future__ import annotations

import operator
import random
import re
import struct
from typing import Any, Sequence

__all__ = ["FixedLayout", "LayoutError"]

#: ROS IDL scalar types -> struct format characters.
_FORMATS = {
    "double": "d",
    "float": "f",
    "int32": "i",
    "uint32": "I",
    "int64": "q",
    "uint64": "Q",
    "int16": "h",
    "uint16": "H",
    "int8": "b",
    "uint8": "B",
}
_ELEMENT = re.compile(r"^(?:sequence<([\w/]+)(?:, ?<?=?\d+)?>|([\w/]+)\[\d+\])$")
_STEP = re.compile(r"^(\w+)(?:\[(\d+)\])?$")


class LayoutError(ValueError):
    """A field cannot be located in the template's serialized bytes."""


def _resolve(msg: Any, path: str) -> tuple[Any, str, int | None, str]:
    """(parent object, attribute, index or None, IDL scalar type) of a dotted ``path``
    such as ``header.stamp.sec`` or ``markers[1].points[2].x``."""
    obj = msg
    steps = path.split(".")
    for i, step in enumerate(steps):
        m = _STEP.match(step)
        if m is None:
            raise LayoutError(f"{path!r}: cannot read {step!r}")
        name, index = m.group(1), m.group(2)
        if not hasattr(obj, "get_fields_and_field_types"):
            raise LayoutError(f"{path!r}: {'.'.join(steps[:i])} is not a message")
        types = obj.get_fields_and_field_types()
        if name not in types:
            raise LayoutError(f"{path!r}: {type(obj).__name__} has no field {name!r}")
        kind = types[name]
        if index is not None:
            element = _ELEMENT.match(kind)
            if element is None:
                raise LayoutError(f"{path!r}: {name} is not a sequence or an array")
            kind = element.group(1) or element.group(2)
        last = i == len(steps) - 1
        if last:
            if kind not in _FORMATS:
                raise LayoutError(f"{path!r}: {kind} is not a number type")
            return obj, name, None if index is None else int(index), kind
        obj = getattr(obj, name)
        if index is not None:
            obj = obj[int(index)]
    raise LayoutError(f"{path!r}: empty path")


def _get(parent: Any, name: str, index: int | None) -> Any:
    value = getattr(parent, name)
    return value if index is None else value[index]


def _set(parent: Any, name: str, index: int | None, value: Any) -> None:
    if index is None:
        setattr(parent, name, value)
    else:
        getattr(parent, name)[index] = value


def _sentinels(kinds: Sequence[str], rng: random.Random) -> list[int | float]:
    """Distinct values, one per field, drawn afresh for each layout: padding bytes keep what
    earlier serialisations left in the serializer's memory, their sentinels included."""
    out: list[int | float] = []
    seen: set = set()
    for kind in kinds:
        while True:
            if kind in ("double", "float"):
                value = -float(rng.randrange(1 << 20, 1 << 23)) - rng.randrange(1, 1 << 20) / (1 << 20)
            else:
                bits = {"int8": 7, "uint8": 8, "int16": 15, "uint16": 16}.get(kind, 31)
                value = rng.randrange(1 << (bits - 1), 1 << bits)
            if value not in seen:
                seen.add(value)
                out.append(value)
                break
    return out


def _decoded_length(data: bytes, msg_type: type) -> int:
    """The length of the message in ``data``: the shortest prefix that decodes to the same
    message. ``serialize_message`` can return a few bytes more than the middleware sends for
    the same message (rmw_fastrtps: 4 after a JointState's empty ``effort``), uninitialised;
    strict readers (rosbags) refuse a message with bytes left over."""
    from rclpy.serialization import deserialize_message

    whole = deserialize_message(data, msg_type)
    n = len(data)
    while n > 4:
        try:
            if deserialize_message(data[: n - 1], msg_type) != whole:
                break
        except Exception:  # noqa: BLE001 - rclpy raises various types for a short buffer
            break
        n -= 1
    return n


def _occurrences(data: bytes, pattern: bytes) -> list[int]:
    places, at = [], data.find(pattern)
    while at >= 0:
        places.append(at)
        at = data.find(pattern, at + 1)
    return places


def _message_length(data: bytes, msg_type: type, patterns: Sequence[bytes]) -> int:
    """The length of the message in ``data`` (a serialisation with the sentinel bytes
    ``patterns`` in its fields). When the message ends with one of the fields (a
    JointTrajectory ends with its last point's time), the end of the last field is its
    length: one decoding checks it. Otherwise (a JointState ends with the count of its empty
    ``effort``), _decoded_length's search from the end."""
    from rclpy.serialization import deserialize_message

    # Every pattern lies in the message, so the largest end of their first occurrences is at
    # most the message's end. A sentinel's bytes can also lie in uninitialised padding before
    # its field (then that end falls short) or after the message: the ends of all
    # occurrences from there on are tried in increasing order, and the first prefix that
    # decodes to the whole message is the message (a shorter one cuts its last field).
    firsts = [at + len(p) for p in patterns for at in (data.find(p),) if at >= 0]
    if firsts:
        start = max(firsts)
        ends = sorted({at + len(p) for p in patterns for at in _occurrences(data, p) if at + len(p) >= start})
        whole = deserialize_message(data, msg_type)
        for end in ends[:8]:
            try:
                if deserialize_message(data[:end], msg_type) == whole:
                    return end
            except Exception:  # noqa: BLE001 - the message goes on after this end
                continue
    return _decoded_length(data, msg_type)


class FixedLayout:
    """The serialized bytes of ``template`` with the numbers named by ``fields`` rewritable.

    ``pack(values)`` gives the bytes of the template with ``values`` (one per field, in the
    order of ``fields``) in place of those fields, everything else as in the template. The
    template message itself is left as it was given.
    """

    def __init__(self, template: Any, fields: Sequence[str]):
        from rclpy.serialization import serialize_message

        self.msg_type = type(template)
        self.fields = tuple(fields)
        base = serialize_message(template)
        if len(base) < 4:
            raise LayoutError("the serialized template has no encapsulation header")
        # CDR's encapsulation header: the low bit of the second byte says little-endian.
        order = "<" if base[1] & 1 else ">"
        resolved = [_resolve(template, path) for path in self.fields]
        rng = random.Random()
        for attempt in range(4):  # a sentinel can occur by chance in padding: try others
            sentinels = _sentinels([kind for *_, kind in resolved], rng)
            try:
                located, reference = self._locate(template, resolved, sentinels, base, order)
                break
            except LayoutError:
                if attempt == 3:
                    raise
        self._finish(sentinels, base, order, located, reference)

    def _locate(self, template, resolved, sentinels, base, order) -> tuple[list, Any]:
        """(offset, format char, field number) of each field, by its sentinel, and the
        template with the sentinels in its fields as the serializer's round trip gives it."""
        from rclpy.serialization import deserialize_message, serialize_message

        located = []
        # Every field at once gets a sentinel of its own; one serialisation then shows where
        # each lies: the one place its bytes occur. (Padding bytes are not initialised by
        # the serializer, so the fields are found by their values, not by a difference to
        # the template; _verify decodes the result.)
        originals = [_get(parent, name, index) for parent, name, index, _ in resolved]

        def serialized_with(values) -> bytes:
            try:
                for (parent, name, index, _), value in zip(resolved, values):
                    _set(parent, name, index, value)
                return serialize_message(template)
            finally:
                for (parent, name, index, _), value in zip(resolved, originals):
                    _set(parent, name, index, value)

        probe = serialized_with(sentinels)
        second: list = []  # (other sentinels, their serialisation), made when first needed
        if len(probe) != len(base):
            raise LayoutError(f"{self.msg_type.__name__}: the layout depends on the values")
        # Search the message only: the bytes after it are uninitialised memory, which can hold
        # the sentinels themselves (freed copies of the message's C struct).
        patterns = [
            struct.pack(order + _FORMATS[kind], value) for (*_, kind), value in zip(resolved, sentinels)
        ]
        self.size = _message_length(probe, self.msg_type, patterns)
        probe = probe[: self.size]
        for k, (path, packed, (*_, kind)) in enumerate(zip(self.fields, patterns, resolved)):
            places = _occurrences(probe, packed)
            if len(places) > 1:
                # Also in padding (uninitialised bytes, which can hold copies of the fields):
                # the field's place holds its other sentinel in a second serialisation, where
                # padding holds what it held before; decoding tells what that leaves open.
                fmt = order + _FORMATS[kind]
                if not second:
                    others = _sentinels([kind for *_, kind in resolved], random.Random())
                    second[:] = [others, serialized_with(others)]
                others, probe2 = second
                other = struct.pack(fmt, others[k])
                if len(probe2) == len(base):  # the same layout (else the decoding alone tells)
                    places = [at for at in places if probe2[at : at + len(other)] == other] or places
                if len(places) > 1:
                    places = [at for at in places if self._holds(probe, at, path, fmt, sentinels[k])]
            if len(places) != 1:
                raise LayoutError(
                    f"{self.msg_type.__name__}.{path}: not found at one place in the serialized bytes"
                )
            located.append((places[0], _FORMATS[kind], k))
        located.sort()
        for (a, fa, _), (b, _, _) in zip(located, located[1:]):
            if b < a + struct.calcsize(order + fa):
                raise LayoutError(f"{self.msg_type.__name__}: two fields overlap at byte {b}")
        return located, deserialize_message(probe, self.msg_type)

    def _holds(self, probe: bytes, at: int, path: str, fmt: str, sentinel) -> bool:
        """Whether the bytes at ``at`` are field ``path``: another value written there
        decodes into that field."""
        from rclpy.serialization import deserialize_message

        other = sentinel + 1
        changed = probe[:at] + struct.pack(fmt, other) + probe[at + struct.calcsize(fmt) :]
        try:
            decoded = deserialize_message(changed, self.msg_type)
        except Exception:  # noqa: BLE001 - the bytes were structure (a length): not the field
            return False
        parent, name, index, _ = _resolve(decoded, path)
        return _get(parent, name, index) == other

    def _finish(self, sentinels, base, order, located, reference) -> None:
        # Runs of adjacent fields: one struct.pack_into each.
        runs: list[list] = []
        for at, fmt, k in located:
            if runs and runs[-1][0] + struct.calcsize(order + runs[-1][1]) == at:
                runs[-1][1] += fmt
                runs[-1][2].append(k)
            else:
                runs.append([at, fmt, [k]])
        self._runs = []
        position = 0
        for at, fmt, ks in runs:
            self._runs.append((struct.Struct(order + fmt).pack_into, at, position, position + len(ks)))
            position += len(ks)
        order_of_values = [k for _, _, ks in runs for k in ks]
        getter = operator.itemgetter(*order_of_values)
        self._ordered = getter if len(order_of_values) > 1 else (lambda values: (getter(values),))
        self._buffer = bytearray(base[: self.size])  # the template's layout is the probe's
        self._order, self._located, self._views = order, located, None
        self._verify(sentinels, reference)

    def _verify(self, sentinels: list, reference: Any) -> None:
        """Decode the bytes packed with every sentinel: they must decode as ``reference``,
        the template with the sentinels in its fields after the serializer's own round trip
        (float32 fields are rounded), nothing else changed."""
        from rclpy.serialization import deserialize_message

        try:
            packed = self.pack(sentinels)
        except ValueError as err:  # a field past the message's end
            raise LayoutError(f"{self.msg_type.__name__}: {err}") from None
        if deserialize_message(packed, self.msg_type) != reference:
            raise LayoutError(
                f"{self.msg_type.__name__}: the rewritten bytes do not decode to "
                "the template with its new values"
            )

    def pack(self, values: Sequence[Any]) -> bytes:
        """The serialized message with ``values`` in its fields (ValueError if one does not fit its type)."""
        if len(values) != len(self.fields):
            raise ValueError(f"{len(self.fields)} values needed, {len(values)} given")
        ordered = self._ordered(values)
        buf = self._buffer
        try:
            for pack_into, at, lo, hi in self._runs:
                pack_into(buf, at, *ordered[lo:hi])
        except struct.error as err:
            raise ValueError(f"{self.msg_type.__name__}: {err}") from None
        return bytes(buf)

    def pack_array(self, values) -> bytes:
        """pack() for many fields at once: ``values`` a float array in the order of
        ``fields`` (integer fields as exact floats), written through one numpy view of the
        bytes per number type (CDR aligns each type, so its fields are elements of one view)."""
        import numpy as np

        values = np.asarray(values, dtype=float)
        if values.shape != (len(self.fields),):
            raise ValueError(f"{len(self.fields)} values needed, got shape {values.shape}")
        if self._views is None:
            self._views = self._make_views()
        if not self._views:  # the types are not each aligned alike: one struct per run
            return self.pack(values.tolist())
        for view, elements, picks in self._views:
            chosen = values[picks]
            if view.dtype.kind in "iu":
                info = np.iinfo(view.dtype)
                if not (
                    np.all(chosen == np.floor(chosen))
                    and chosen.min() >= info.min
                    and chosen.max() <= info.max
                ):
                    raise ValueError(f"{self.msg_type.__name__}: a value does not fit {view.dtype}")
            view[elements] = chosen
        return bytes(self._buffer)

    def _make_views(self) -> list:
        import numpy as np

        by_format: dict[str, list] = {}
        for at, fmt, k in self._located:
            by_format.setdefault(fmt, []).append((at, k))
        views = []
        for fmt, entries in by_format.items():
            dtype = np.dtype(self._order + fmt)
            first = entries[0][0] % dtype.itemsize
            if any(at % dtype.itemsize != first for at, _ in entries):
                return []
            view = np.frombuffer(
                self._buffer, dtype=dtype, offset=first, count=(self.size - first) // dtype.itemsize
            )
            views.append(
                (
                    view,
                    np.array([(at - first) // dtype.itemsize for at, _ in entries]),
                    np.array([k for _, k in entries]),
                )
            )
        return views
