"""Many CDR messages of one layout decoded at once, as numpy columns (reading's counterpart
of ``cdr.FixedCdr``).

Most topics of a bag have one layout throughout: the same strings and sequence lengths in
every message, only the numbers differ (odom, pose, joint_states). :class:`FixedLayout`
walks the definition the bag stores (``mcap_ros2``'s parsed message specifications) along
a first message decoded by ``mcap_ros2``, with the CDR rules (each primitive aligned to
its size from the end of the 4-byte encapsulation header; a string is a uint32 length,
its bytes and a NUL; a sequence a uint32 count, then its elements), and records where each
number lies and which bytes (string and length bytes) must equal the first message's for
another message to have the same layout. A block of messages of that length whose
structure bytes match is then decoded with one strided numpy view per field; any other
message goes through ``mcap_ros2``'s decoder. The layout is checked against the first
message: every number read from its bytes must equal what ``mcap_ros2`` decoded, and the
layout must end where the message ends.
"""

from __future__ import annotations

import re
from typing import Any, Iterable

import numpy as np

__all__ = ["FixedLayout", "NotFixed"]

#: ROS primitive type -> (numpy dtype, alignment) in little-endian CDR.
_PRIMITIVES = {
    "float64": ("<f8", 8),
    "float32": ("<f4", 4),
    "int64": ("<i8", 8),
    "uint64": ("<u8", 8),
    "int32": ("<i4", 4),
    "uint32": ("<u4", 4),
    "int16": ("<i2", 2),
    "uint16": ("<u2", 2),
    "int8": ("i1", 1),
    "uint8": ("u1", 1),
    "bool": ("?", 1),
}


class NotFixed(ValueError):
    """The message cannot be read by a fixed layout (a type this reader does not handle)."""


def _msgdefs(type_name: str, definition: str) -> dict:
    from mcap_ros2._dynamic import TimeDefinition, _for_each_msgdef

    found = {"builtin_interfaces/Time": TimeDefinition, "builtin_interfaces/Duration": TimeDefinition}

    def take(name, short, msgdef):
        found[name] = msgdef
        found[short] = msgdef

    _for_each_msgdef(type_name, definition, take)
    return found


class FixedLayout:
    """Where the numbers of messages laid out as ``first`` (its CDR bytes ``data``, decoded
    as ``decoded``) lie. Raises NotFixed when the walk cannot account for the bytes."""

    def __init__(self, type_name: str, definition: str, data: bytes, decoded: Any):
        if len(data) < 4 or data[1] != 1:  # CDR_LE (rosbag2 and every ROS 2 middleware write it)
            raise NotFixed("not little-endian CDR")
        defs = _msgdefs(type_name, definition)
        root = defs.get(type_name) or defs.get(re.sub(r"/msg/", "/", type_name))
        if root is None:
            raise NotFixed(f"no definition of {type_name}")
        self.size = len(data)
        self.columns: list[tuple[str, Any]] = []  # (flat name, (dtype, offset) or a constant)
        self._structure: list[tuple[int, int]] = []
        self._defs = defs
        end = self._walk(root, decoded, 4, "")
        if end != self.size:
            raise NotFixed(f"the layout ends at byte {end}, the message at {self.size}")
        template = np.frombuffer(data, dtype=np.uint8)
        self._index = (
            np.concatenate([np.arange(a, b) for a, b in self._structure])
            if self._structure
            else np.zeros(0, int)
        )
        self._expected = template[self._index]
        check = self.decode(np.frombuffer(data, dtype=np.uint8).reshape(1, -1))
        from ucika_ros.bag.export import flatten

        flat = flatten(decoded)
        if list(flat) != [name for name, _ in self.columns]:
            raise NotFixed("the fields do not follow the decoder's order")
        for (name, _), column in zip(self.columns, check):
            value = column[0].item() if isinstance(column, np.ndarray) else column
            if value != flat[name] and not (value != value and flat[name] != flat[name]):
                raise NotFixed(f"{name}: read {value!r}, decoded {flat[name]!r}")

    @staticmethod
    def _align(offset: int, size: int) -> int:
        return offset + (-(offset - 4)) % size

    def _walk(self, msgdef, obj, offset: int, prefix: str) -> int:
        if not msgdef.fields:  # an empty message: one uint8 (rosidl's structure_needs_at_least_one_member)
            self._structure.append((offset, offset + 1))
            return offset + 1
        for field in msgdef.fields:
            ftype = field.type
            name = f"{prefix}.{field.name}" if prefix else field.name
            value = getattr(obj, field.name)
            if ftype.is_array:
                count = len(value)
                if not (ftype.is_fixed_size_array() and ftype.array_size is not None):
                    offset = self._align(offset, 4)
                    self._structure.append((offset, offset + 4))
                    offset += 4
                elif ftype.array_size != count:
                    raise NotFixed(f"{name}: {count} elements in a [{ftype.array_size}] array")
                for i in range(count):
                    offset = self._element(ftype, value[i], offset, f"{name}[{i}]")
            else:
                offset = self._element(ftype, value, offset, name)
        return offset

    def _element(self, ftype, value, offset: int, name: str) -> int:
        if ftype.is_primitive_type():
            kind = ftype.type
            if kind == "string":
                text = value.encode("utf-8") if isinstance(value, str) else None
                if text is None:
                    raise NotFixed(f"{name}: not a string")
                offset = self._align(offset, 4)
                length = len(text) + 1
                self._structure.append((offset, offset + 4 + length))
                self.columns.append((name, value))
                return offset + 4 + length
            if kind not in _PRIMITIVES:
                raise NotFixed(f"{name}: type {kind} is read by the decoder only")
            dtype, align = _PRIMITIVES[kind]
            offset = self._align(offset, align)
            self.columns.append((name, (np.dtype(dtype), offset)))
            return offset + align
        nested = self._defs.get(f"{ftype.pkg_name}/{ftype.type}")
        if nested is None:
            raise NotFixed(f"{name}: no definition of {ftype.pkg_name}/{ftype.type}")
        return self._walk(nested, value, offset, name)

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Which rows of an (n, size) uint8 array have this layout (structure bytes equal)."""
        if not self._index.size:
            return np.ones(len(rows), dtype=bool)
        return (rows[:, self._index] == self._expected).all(axis=1)

    def decode(self, rows: np.ndarray) -> list:
        """One column per flat field of messages ``rows`` ((n, size) uint8, C-contiguous): a
        numpy array for a number, the constant for a string."""
        n = len(rows)
        out = []
        for _, spec in self.columns:
            if isinstance(spec, tuple):
                dtype, at = spec
                out.append(np.ndarray((n,), dtype=dtype, buffer=rows, offset=at, strides=(self.size,)))
            else:
                out.append(spec)
        return out


def stack(datas: Iterable[bytes], size: int) -> np.ndarray:
    """Messages of one length as an (n, size) uint8 array."""
    blob = b"".join(datas)
    return np.frombuffer(blob, dtype=np.uint8).reshape(-1, size)


def read_columns(bag, topic: str, names: Iterable[str], block: int = 4096) -> tuple[np.ndarray, dict]:
    """(log times [ns], {flat field name: array}) of the messages of ``topic``, in the
    bag's order: the fields ``names`` (``export.flatten``'s names, e.g.
    ``pose.pose.position.x``, ``position[0]``) of every message, as floats (NaN where a
    message lacks the field). Messages of the first one's layout are read a block at a time
    by a :class:`FixedLayout`, others decoded one by one; memory is that of the arrays."""
    import itertools

    from ucika_ros.bag.errors import BagError
    from ucika_ros.bag.export import flatten

    names = list(names)
    info = bag.topic(topic)
    decode = bag.decoder(info.name)
    times: list[np.ndarray] = []
    parts: dict[str, list[np.ndarray]] = {name: [] for name in names}
    layout = None
    tried = False
    stream = bag.messages(info.name)

    def decoded(raw):
        try:
            return decode(raw.data)
        except Exception as err:
            raise BagError(
                f"a message on '{raw.topic}' at log time {raw.log_time_s:.9f} s "
                f"cannot be decoded as {raw.type} ({type(err).__name__})"
            ) from None

    while True:
        chunk = list(itertools.islice(stream, block))
        if not chunk:
            break
        if not tried:
            tried = True
            try:
                layout = FixedLayout(info.type, info.definition, chunk[0].data, decoded(chunk[0]))
            except (NotFixed, AttributeError, TypeError, ValueError, KeyError, IndexError):
                layout = None
            if layout is not None:
                where = {name: k for k, (name, spec) in enumerate(layout.columns) if isinstance(spec, tuple)}
        fast = np.zeros(len(chunk), dtype=bool)
        out = {name: np.full(len(chunk), np.nan) for name in names}
        if layout is not None:
            sized = np.array([len(raw.data) == layout.size for raw in chunk])
            if sized.any():
                rows = stack((raw.data for raw, ok in zip(chunk, sized) if ok), layout.size)
                match = layout.matches(rows)
                rows = np.ascontiguousarray(rows[match])
                columns = layout.decode(rows)
                index = np.flatnonzero(sized)[match]
                fast[index] = True
                for name in names:
                    if name in where:
                        out[name][index] = columns[where[name]]
        for k in np.flatnonzero(~fast):
            flat = flatten(decoded(chunk[k]))
            for name in names:
                value = flat.get(name)
                if isinstance(value, (int, float)):
                    out[name][k] = value
        times.append(np.array([raw.log_time for raw in chunk], dtype=np.int64))
        for name in names:
            parts[name].append(out[name])
    log_times = np.concatenate(times) if times else np.zeros(0, dtype=np.int64)
    return log_times, {name: np.concatenate(v) if v else np.zeros(0) for name, v in parts.items()}


class MessageBuilder:
    """``mcap_ros2``'s message objects for many messages of one :class:`FixedLayout`: the
    numbers read a block at a time through the layout's numpy views, each object built by
    a function generated for the layout (straight-line attribute assignments, no walk of
    the definition per message). The objects are of the classes, and their sequences of
    the containers, that ``mcap_ros2`` gives for the first message ``decoded``; each
    compares equal to what ``mcap_ros2`` decodes from the same bytes."""

    def __init__(self, type_name: str, definition: str, data: bytes, decoded: Any):
        self.layout = FixedLayout(type_name, definition, data, decoded)
        numeric = [k for k, (_, spec) in enumerate(self.layout.columns) if isinstance(spec, tuple)]
        self._numeric = numeric
        row_of = {k: j for j, k in enumerate(numeric)}
        names: dict[str, Any] = {}
        lines: list[str] = []
        leaves = iter(range(len(self.layout.columns)))

        def bind(value: Any) -> str:
            name = f"_k{len(names)}"
            names[name] = value
            return name

        def expression(obj: Any) -> str:
            if hasattr(obj, "__slots__") and not isinstance(obj, (str, bytes, bytearray)):
                var = f"_m{len(lines)}"
                lines.append(f"{var} = {bind(type(obj))}()")
                for slot in obj.__slots__:
                    lines.append(f"{var}.{slot} = {expression(getattr(obj, slot))}")
                return var
            if type(obj) is list:
                return "[" + "".join(f"{expression(v)}, " for v in obj) + "]"
            if type(obj) is bytes:
                return "bytes((" + "".join(f"{expression(v)}, " for v in obj) + "))"
            if isinstance(obj, (list, tuple, bytes, bytearray, memoryview)) or hasattr(obj, "shape"):
                raise NotFixed(f"a sequence of type {type(obj).__name__}")
            k = next(leaves)
            spec = self.layout.columns[k][1]
            return f"_r[{row_of[k]}]" if k in row_of else bind(spec)

        root = expression(decoded)
        if next(leaves, None) is not None:
            raise NotFixed("the fields do not follow the layout's columns")
        body = "".join(f"    {line}\n" for line in lines)
        source = f"def _build(_r):\n{body}    return {root}\n"
        namespace = dict(names)
        exec(compile(source, f"<ucika_ros.bag.columns: {type_name}>", "exec"), namespace)
        self._build = namespace["_build"]
        if self._build(self._rows(np.frombuffer(data, dtype=np.uint8).reshape(1, -1))[0]) != decoded:
            raise NotFixed("the built message differs from the decoded one")

    def _rows(self, rows: np.ndarray) -> list:
        columns = self.layout.decode(np.ascontiguousarray(rows))
        numbers = [columns[k].tolist() for k in self._numeric]
        return list(zip(*numbers)) if numbers else [()] * len(rows)

    def build(self, datas: list[bytes]) -> list:
        """The message objects of ``datas`` (CDR bytes), None where a message does not have
        the layout (another length or other strings and sequence lengths)."""
        out: list = [None] * len(datas)
        size = self.layout.size
        index = [i for i, data in enumerate(datas) if len(data) == size]
        if not index:
            return out
        rows = stack((datas[i] for i in index), size)
        match = self.layout.matches(rows)
        build = self._build
        for i, row in zip(np.flatnonzero(match).tolist(), self._rows(rows[match])):
            out[index[i]] = build(row)
        return out
