"""Messages kept as their serialized (CDR) bytes, with their numbers rewritten in place.

rclpy's ``Publisher.publish(msg)`` converts a Python message to its C struct field by field
before the middleware serialises it: 10-40 us for fish_sim's messages, the largest cost of
a publish tick (docs/performance.md). ``Publisher.publish(bytes)`` sends bytes that are
already serialised (1-2 us). fish_sim's messages never change their strings (frame ids,
joint names, marker namespaces) nor the lengths of their sequences from tick to tick, so
their layout is fixed: only the numbers move.

:class:`FixedLayout` serialises a template message with the middleware's own serializer
(``rclpy.serialization.serialize_message``), once with a sentinel in every named number,
finds where each sentinel lies in those bytes (:func:`.sentinels.locate`, which
``bag.cdr.FixedCdr`` uses with ``mcap_ros2``'s encoder), and from then on writes new values
at those offsets. Nothing here knows the CDR rules: the layout is whatever the serializer produced,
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
from typing import Any, Callable, Sequence

from .sentinels import FORMATS, LayoutError, locate, occurrences, steps

__all__ = ["FixedLayout", "LayoutError"]

_ELEMENT = re.compile(r"^(?:sequence<([\w/]+)(?:, ?<?=?\d+)?>|([\w/]+)\[\d+\])$")


def _resolve(msg: Any, path: str) -> tuple[Any, str, int | None, str]:
    """(parent object, attribute, index or None, IDL scalar type) of a dotted ``path``
    such as ``header.stamp.sec`` or ``markers[1].points[2].x``."""
    obj = msg
    parts = steps(path)
    for i, (name, index) in enumerate(parts):
        if not hasattr(obj, "get_fields_and_field_types"):
            raise LayoutError(f"{path!r}: {'.'.join(path.split('.')[:i])} is not a message")
        types = obj.get_fields_and_field_types()
        if name not in types:
            raise LayoutError(f"{path!r}: {type(obj).__name__} has no field {name!r}")
        kind = types[name]
        if index is not None:
            element = _ELEMENT.match(kind)
            if element is None:
                raise LayoutError(f"{path!r}: {name} is not a sequence or an array")
            kind = element.group(1) or element.group(2)
        if i == len(parts) - 1:
            if kind not in FORMATS:
                raise LayoutError(f"{path!r}: {kind} is not a number type")
            return obj, name, index, kind
        obj = getattr(obj, name)
        if index is not None:
            obj = obj[index]
    raise LayoutError(f"{path!r}: empty path")


def _get(parent: Any, name: str, index: int | None) -> Any:
    value = getattr(parent, name)
    return value if index is None else value[index]


def _set(parent: Any, name: str, index: int | None, value: Any) -> None:
    if index is None:
        setattr(parent, name, value)
    else:
        getattr(parent, name)[index] = value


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
        ends = sorted({at + len(p) for p in patterns for at in occurrences(data, p) if at + len(p) >= start})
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
        from rclpy.serialization import deserialize_message, serialize_message

        self.msg_type = type(template)
        self.fields = tuple(fields)
        base = serialize_message(template)
        resolved = [_resolve(template, path) for path in self.fields]
        originals = [_get(parent, name, index) for parent, name, index, _ in resolved]

        def serialized_with(values) -> bytes:
            try:
                for (parent, name, index, _), value in zip(resolved, values):
                    _set(parent, name, index, value)
                return serialize_message(template)
            finally:
                for (parent, name, index, _), value in zip(resolved, originals):
                    _set(parent, name, index, value)

        # Padding and the bytes past the message are not initialised by the serializer: they
        # keep what earlier serialisations left in its memory, their sentinels included, so
        # each layout draws its sentinels afresh.
        located = locate(
            self.msg_type.__name__,
            [(path, kind) for path, (*_, kind) in zip(self.fields, resolved)],
            serialized_with,
            lambda data: deserialize_message(data, self.msg_type),
            base,
            random.Random(),
            lambda data, patterns: _message_length(data, self.msg_type, patterns),
        )
        self.size = located.size
        self._finish(base, located.order, located.places, located.sentinels, located.verify)

    @classmethod
    def from_places(
        cls,
        msg_type: type,
        fields: Sequence[str],
        data: bytes,
        order: str,
        places: Sequence[tuple[int, str, int]],
        values: Sequence[Any],
        check: Callable[[bytes], None],
    ) -> FixedLayout:
        """The layout of a message whose bytes ``data`` and fields' places ((offset, struct
        format character, field number), by offset) are known otherwise (derived from a
        located layout): ``check(packed)`` must accept ``data`` with ``values`` (distinct
        values, one per field) packed at those places, or raise LayoutError."""
        layout = cls.__new__(cls)
        layout.msg_type, layout.fields, layout.size = msg_type, tuple(fields), len(data)
        places = sorted(places)
        for (a, fa, _), (b, _, _) in zip(places, places[1:]):
            if b < a + struct.calcsize(order + fa):
                raise LayoutError(f"{msg_type.__name__}: two fields overlap at byte {b}")
        layout._finish(data, order, places, values, check)
        return layout

    def _finish(self, base: bytes, order: str, places, values, verify: Callable[[bytes], None]) -> None:
        """Make the runs that pack() writes, then ``verify`` the bytes with ``values`` packed."""
        # Runs of adjacent fields: one struct.pack_into each.
        runs: list[list] = []
        for at, fmt, k in places:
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
        self._order, self._located, self._views = order, places, None
        try:
            packed = self.pack(values)
        except ValueError as err:  # a field past the message's end
            raise LayoutError(f"{self.msg_type.__name__}: {err}") from None
        verify(packed)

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
