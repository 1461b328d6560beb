"""The CDR rules ucika_ros reads serialized messages by, in one place (no ROS import).

A serialized ROS 2 message is the 4-byte encapsulation header (representation identifier
and options; bit 0 of its second byte set: little endian) followed by the message in plain
CDR (XCDR1, OMG DDS-XTypes 1.3, 7.4.1): primitives aligned to their size counted from the
end of the header, a string as a uint32 length (including its NUL) and its bytes, a
sequence as a uint32 count and its elements. ``serialized.FixedLayout`` needs none of it
(it finds the numbers in what the middleware's serializer wrote); fish_sim reads the point
count of a tail_actuation here before deciding whether to read it, and then the whole
trajectory (:func:`joint_trajectory`, what rclpy's decoding gives without a Python object
per point), the recorder and
``ucika bag info`` read the header stamp of each state message here (bag/gaps.py), and the
recorder the pose of odom and the angles of joint_states it writes /tf from.
"""

from __future__ import annotations

import functools
import struct
from typing import NamedTuple

__all__ = [
    "CdrError",
    "CdrReader",
    "Trajectory",
    "joint_trajectory",
    "trajectory_point_count",
    "odometry_pose",
    "odometry_state",
    "joint_positions",
    "joint_state_positions",
]

#: ucika_ros.engine.NS_PER_S, not imported: the engine brings the model (numba, scipy), and
#: the bag tools that read stamps here start without them.
_NS_PER_S = 1_000_000_000
#: Bytes of the encapsulation header before the message.
HEADER = 4
#: (uint32, int32) of each byte order, made once (a reader is made per message).
_LITTLE = (struct.Struct("<I"), struct.Struct("<i"), struct.Struct("<d"))
_BIG = (struct.Struct(">I"), struct.Struct(">i"), struct.Struct(">d"))


class CdrError(ValueError):
    """The bytes end before the field read, or a length is impossible."""


class CdrReader:
    """Reads the fields of an encapsulated CDR message in order, never past its end."""

    def __init__(self, data: bytes):
        if len(data) < HEADER:
            raise CdrError(f"{len(data)} bytes: shorter than the encapsulation header")
        self.data = data
        self.pos = HEADER
        self._u32, self._i32, self._f64 = _LITTLE if data[1] & 1 else _BIG

    @property
    def plain(self) -> bool:
        """Plain CDR (representation 0x0000 big or 0x0001 little endian), not a parameter
        list (0x0002/0x0003), whose fields are not in order."""
        return self.data[1] in (0, 1)

    def skip(self, n: int) -> None:
        """Skip n bytes (a fixed-size field, or the bytes of a string)."""
        if n < 0 or self.pos + n > len(self.data):
            raise CdrError(f"{n} bytes at offset {self.pos} run past the end ({len(self.data)} bytes)")
        self.pos += n

    def _four(self, layout: struct.Struct, what: str) -> int:
        self.pos += -(self.pos - HEADER) % 4
        if self.pos + 4 > len(self.data):
            raise CdrError(f"a {what} at offset {self.pos} runs past the end ({len(self.data)} bytes)")
        (value,) = layout.unpack_from(self.data, self.pos)
        self.pos += 4
        return value

    def uint32(self) -> int:
        """A uint32 (aligned to 4): a sequence's count or a string's length."""
        return self._four(self._u32, "uint32")

    def int32(self) -> int:
        """An int32 (aligned to 4)."""
        return self._four(self._i32, "int32")

    def time_ns(self) -> int:
        """A builtin_interfaces/Time (int32 sec, uint32 nanosec) [ns]; a nanosec of a whole
        second or more is impossible."""
        sec, nsec = self.int32(), self.uint32()
        if nsec >= _NS_PER_S:
            raise CdrError(f"a nanosec of {nsec} at offset {self.pos - 4}")
        return sec * _NS_PER_S + nsec

    def length(self) -> int:
        """A uint32 count or length that the message can hold (at most its size in bytes)."""
        value = self.uint32()
        if value > len(self.data):
            raise CdrError(f"a length of {value} in a message of {len(self.data)} bytes")
        return value

    def string(self) -> None:
        """Skip a string."""
        self.skip(self.length())

    def text(self) -> str:
        """A string's text (UTF-8, without its NUL)."""
        n = self.length()
        start = self.pos
        self.skip(n)
        return self.data[start : start + max(n - 1, 0)].decode("utf-8", errors="replace")

    def float64(self) -> float:
        """A float64 (aligned to 8)."""
        self.pos += -(self.pos - HEADER) % 8
        if self.pos + 8 > len(self.data):
            raise CdrError(f"a float64 at offset {self.pos} runs past the end ({len(self.data)} bytes)")
        (value,) = self._f64.unpack_from(self.data, self.pos)
        self.pos += 8
        return value


#: The pose fields /tf needs, as they follow child_frame_id (aligned to 8): position x, y,
#: (z, orientation x, y skipped), orientation z, w.
_POSE_XY_ZW = {True: struct.Struct("<dd24xdd"), False: struct.Struct(">dd24xdd")}
#: header.stamp (int32 sec, uint32 nanosec) and frame_id's length, at the message's start.
_STAMP_LENGTH = {True: struct.Struct("<iII"), False: struct.Struct(">iII")}
_U32 = {True: _LITTLE[0], False: _BIG[0]}


def odometry_pose(data: bytes) -> tuple[int, str, float, float, float, float]:
    """(stamp [ns], child_frame_id, x, y, orientation z, w) of a serialized nav_msgs/Odometry,
    read without decoding the rest (its covariances); CdrError if the bytes cannot hold it.

    The strings' lengths are read, then the pose in one unpack: what the field-by-field
    reading (``CdrReader``) gives, which any bytes it does not accept fall back to, for
    its error."""
    try:
        little = bool(data[1] & 1)
        at = _odometry_pose_at(data, little)
        if at is not None and at[2] + 56 <= len(data):
            stamp, start, pos = at
            x, y, qz, qw = _POSE_XY_ZW[little].unpack_from(data, pos)
            (m,) = _U32[little].unpack_from(data, start - 4)
            child = data[start : start + max(m - 1, 0)].decode("utf-8", errors="replace")
            return stamp, child, x, y, qz, qw
    except (struct.error, IndexError):
        pass
    return _odometry_pose_fields(data)  # raises the CdrError that says where


def _odometry_pose_fields(data: bytes) -> tuple[int, str, float, float, float, float]:
    """odometry_pose, field by field."""
    reader = CdrReader(data)
    stamp = reader.time_ns()
    reader.string()  # header.frame_id
    child = reader.text()
    x, y, _ = reader.float64(), reader.float64(), reader.float64()
    _, _, qz, qw = reader.float64(), reader.float64(), reader.float64(), reader.float64()
    return stamp, child, x, y, qz, qw


#: What the graph's monitor keeps of the pose and twist, from the pose on: position x, y,
#: orientation z, w, (pose.covariance skipped) twist linear x, y, angular z.
_POSE_TWIST = {True: struct.Struct("<dd24xdd288xdd24xd"), False: struct.Struct(">dd24xdd288xdd24xd")}


def _odometry_pose_at(data: bytes, little: bool) -> tuple[int, int, int] | None:
    """(stamp [ns], child_frame_id's offset, the pose's offset) of a serialized Odometry,
    None where the field-by-field reading must say what is wrong (the pose's bytes are
    the caller's to check)."""
    sec, nsec, n = _STAMP_LENGTH[little].unpack_from(data, HEADER)
    size = len(data)
    if nsec >= _NS_PER_S or n > size:
        return None
    pos = HEADER + 12 + n  # child_frame_id's length, aligned to 4
    pos += -(pos - HEADER) % 4
    (m,) = _U32[little].unpack_from(data, pos)
    if m > size:
        return None
    start = pos + 4
    pos = start + m  # the pose, aligned to 8
    pos += -(pos - HEADER) % 8
    return sec * _NS_PER_S + nsec, start, pos


def odometry_state(data: bytes) -> tuple[int, float, float, float, float, float, float, float]:
    """(stamp [ns], x, y, orientation z, w, twist linear x, y, angular z) of a serialized
    nav_msgs/Odometry (what the graph's monitor keeps), its covariances skipped; CdrError
    if the bytes cannot hold it. One unpack after the strings, as odometry_pose."""
    try:
        little = bool(data[1] & 1)
        at = _odometry_pose_at(data, little)
        if at is not None and at[2] + _POSE_TWIST[little].size <= len(data):
            return (at[0], *_POSE_TWIST[little].unpack_from(data, at[2]))
    except (struct.error, IndexError):
        pass
    return _odometry_state_fields(data)  # raises the CdrError that says where


def _odometry_state_fields(data: bytes) -> tuple[int, float, float, float, float, float, float, float]:
    """odometry_state, field by field."""
    reader = CdrReader(data)
    stamp = reader.time_ns()
    reader.string()  # header.frame_id
    reader.string()  # child_frame_id
    x, y, _ = reader.float64(), reader.float64(), reader.float64()
    _, _, qz, qw = reader.float64(), reader.float64(), reader.float64(), reader.float64()
    reader.skip(36 * 8)  # pose.covariance (float64[36], aligned: it follows a float64)
    vx, vy, _ = reader.float64(), reader.float64(), reader.float64()
    _, _, wz = reader.float64(), reader.float64(), reader.float64()
    return stamp, x, y, qz, qw, vx, vy, wz


def _joint_state_at(data: bytes, little: bool):
    """(stamp [ns], the name sequence's offset, the position count's offset, [(offset,
    length) of each name], the positions' offset, their count) of a serialized JointState,
    None where the field-by-field reading must say what is wrong."""
    sec, nsec, n = _STAMP_LENGTH[little].unpack_from(data, HEADER)
    size = len(data)
    if nsec >= _NS_PER_S or n > size:
        return None
    u32 = _U32[little]
    pos = HEADER + 12 + n
    pos += -(pos - HEADER) % 4
    first = pos
    (count,) = u32.unpack_from(data, pos)
    if count > size:
        return None
    pos += 4
    lengths = []
    for _ in range(count):
        pos += -(pos - HEADER) % 4
        (m,) = u32.unpack_from(data, pos)
        if m > size:
            return None
        lengths.append((pos + 4, m))
        pos += 4 + m
    pos += -(pos - HEADER) % 4
    (k,) = u32.unpack_from(data, pos)
    last = pos
    pos += 4
    if k:
        pos += -(pos - HEADER) % 8
    if k > size or pos + 8 * k > size:
        return None
    return sec * _NS_PER_S + nsec, first, last, lengths, pos, k


def joint_state_positions(data: bytes) -> tuple[int, tuple[float, ...]]:
    """(stamp [ns], positions in the message's order) of a serialized sensor_msgs/JointState;
    CdrError if the bytes cannot hold it. The names' lengths are read, then the positions
    in one unpack."""
    try:
        little = bool(data[1] & 1)
        at = _joint_state_at(data, little)
        if at is not None:
            stamp, _, _, _, pos, k = at
            return stamp, _doubles("<" if little else ">", k).unpack_from(data, pos)
    except (struct.error, IndexError):
        pass
    return _joint_state_positions_fields(data)  # raises the CdrError that says where


def _joint_state_positions_fields(data: bytes) -> tuple[int, tuple[float, ...]]:
    """joint_state_positions, field by field."""
    reader = CdrReader(data)
    stamp = reader.time_ns()
    reader.string()  # header.frame_id
    for _ in range(reader.length()):  # name
        reader.string()
    return stamp, tuple(reader.float64() for _ in range(reader.length()))


def joint_positions(data: bytes, names: dict | None = None) -> tuple[int, dict[str, float]]:
    """(stamp [ns], joint name -> position) of a serialized sensor_msgs/JointState;
    CdrError if the bytes cannot hold it.

    The names' lengths are read, then the positions in one unpack. ``names``, a dict the
    caller keeps, caches the names decoded per run of name bytes (a publisher sends the
    same names every time). Any bytes this does not accept go to the field-by-field
    reading (``CdrReader``), for its error."""
    try:
        little = bool(data[1] & 1)
        at = _joint_state_at(data, little)
        if at is not None:
            stamp, first, last, lengths, pos, k = at
            key = data[first:last]
            known = names.get(key) if names is not None else None
            if known is None:
                known = tuple(
                    data[start : start + max(m - 1, 0)].decode("utf-8", errors="replace")
                    for start, m in lengths
                )
                if names is not None and len(names) < 64:
                    names[key] = known
            return stamp, dict(zip(known, _doubles("<" if little else ">", k).unpack_from(data, pos)))
    except (struct.error, IndexError):
        pass
    return _joint_positions_fields(data)  # raises the CdrError that says where


def _joint_positions_fields(data: bytes) -> tuple[int, dict[str, float]]:
    """joint_positions, field by field."""
    reader = CdrReader(data)
    stamp = reader.time_ns()
    reader.string()  # header.frame_id
    names = [reader.text() for _ in range(reader.length())]
    positions = [reader.float64() for _ in range(reader.length())]
    return stamp, dict(zip(names, positions))


def trajectory_point_count(data: bytes) -> int | None:
    """The point count of a serialized trajectory_msgs/JointTrajectory, read from its first
    bytes (header.stamp, header.frame_id, joint_names) without decoding the points; None
    if the bytes end or hold an impossible length before it."""
    try:
        reader = CdrReader(data)
        reader.skip(8)  # header.stamp: int32 sec, uint32 nanosec
        reader.string()  # header.frame_id
        for _ in range(reader.length()):  # joint_names
            reader.string()
        return reader.uint32()
    except CdrError:
        return None


class Trajectory(NamedTuple):
    """What fish_sim takes of a trajectory_msgs/JointTrajectory (the header's frame_id and
    each point's effort are not kept)."""

    #: header.stamp [ns]
    stamp_ns: int
    joint_names: list[str]
    #: (positions, velocities, accelerations, time_from_start [ns]) of each point, each
    #: sequence a tuple of floats of the message's length.
    points: list[tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], int]]


#: The smallest point: four sequence counts and time_from_start (int32 sec, uint32 nanosec).
_SMALLEST_POINT = 4 * 4 + 8
#: The usual point (one position, velocity and acceleration, no effort), starting at a
#: payload offset of 4 (mod 8) and 0 (mod 8): uint32 counts, float64s aligned to 8, the
#: Duration's two 4-byte numbers. Both end at 4 (mod 8), so every point after the first
#: one starts there: a run of usual points is ``_POINT_AT_4`` repeated.
_POINT_AT_4 = "I d I 4x d I 4x d I i I"
_POINT_AT_0 = "I 4x d I 4x d I 4x d I i I"
#: Values per usual point (the counts, the three float64s, sec and nanosec).
_POINT_VALUES = 9
#: Most usual points one unpack reads (its struct is cached by count).
_RUN = 64


@functools.lru_cache(maxsize=4 * _RUN)
def _points_struct(order: str, at_0: bool, count: int) -> struct.Struct:
    """``count`` usual points in byte order ``order``, the first at 0 (mod 8) if ``at_0``
    else at 4: one unpack for all of them."""
    return struct.Struct(order + (_POINT_AT_0 + _POINT_AT_4 * (count - 1) if at_0 else _POINT_AT_4 * count))


@functools.lru_cache(maxsize=64)
def _doubles(order: str, count: int) -> struct.Struct:
    """float64[count] in byte order ``order`` ("<" or ">"): a sequence in one unpack (the
    last 64 formats kept, however many counts the messages bring)."""
    return struct.Struct(f"{order}{count}d")


def _usual_points(values: tuple, count: int) -> list | None:
    """The points of ``values`` (``count`` usual points' numbers, _POINT_VALUES each), or
    None if one of them is not usual (other sequence lengths, an impossible nanosec)."""
    k = _POINT_VALUES
    if (
        values[0::k].count(1) != count
        or values[2::k].count(1) != count
        or values[4::k].count(1) != count
        or values[6::k].count(0) != count
        or max(values[8::k]) >= _NS_PER_S
    ):
        return None
    return [
        ((p,), (v,), (a,), sec * _NS_PER_S + nanosec)
        for p, v, a, sec, nanosec in zip(values[1::k], values[3::k], values[5::k], values[7::k], values[8::k])
    ]


def _name(raw: bytes) -> str:
    """A string's text as rclpy gives it: to its first NUL, UTF-8 with replacement."""
    return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def joint_trajectory(data: bytes) -> Trajectory | None:
    """The stamp, joint names and points of a serialized trajectory_msgs/JointTrajectory,
    the numbers rclpy's ``deserialize_message`` gives (float64s bit for bit); None if the
    bytes are not plain CDR (let rclpy decode them). CdrError if they end before the
    message does, or hold an impossible length or nanosec. Bytes past the message (a
    serializer's padding to 4) are ignored, as rclpy ignores them.

    Usual points (one position, velocity and acceleration, no effort: what motor_driver
    sends) are read in runs of up to 64, one ``struct`` unpack per run; from the first
    other point on, one unpack per sequence."""
    reader = CdrReader(data)
    if data[0] != 0 or not reader.plain:
        return None
    stamp = reader.time_ns()
    reader.string()  # header.frame_id
    names = []
    for _ in range(reader.length()):
        n = reader.length()
        start = reader.pos
        reader.skip(n)
        names.append(_name(data[start : start + n]))
    count = reader.length()
    if count * _SMALLEST_POINT > len(data) - reader.pos:
        raise CdrError(f"{count} points cannot lie in the {len(data) - reader.pos} bytes left")
    order = "<" if data[1] & 1 else ">"
    points: list = []
    usual: list | None = []
    while len(points) < count:
        if usual is not None:  # a run of usual points from here, until one is not
            at = reader.pos + (-(reader.pos - HEADER) % 4)
            run = min(count - len(points), _RUN)
            layout = _points_struct(order, (at - HEADER) % 8 == 0, run)
            usual = None
            if at + layout.size <= len(data):
                usual = _usual_points(layout.unpack_from(data, at), run)
            if usual is not None:
                points += usual
                reader.pos = at + layout.size
                continue
        points.append(_point(reader, order))
    return Trajectory(stamp, names, points)


def _point(reader: CdrReader, order: str) -> tuple:
    """One JointTrajectoryPoint, any sequence lengths: one unpack per sequence."""
    sequences = []
    for _ in range(4):  # positions, velocities, accelerations, effort
        n = reader.uint32()
        if n:
            reader.pos += -(reader.pos - HEADER) % 8
            if reader.pos + 8 * n > len(reader.data):
                raise CdrError(
                    f"{n} float64s at offset {reader.pos} run past the end ({len(reader.data)} bytes)"
                )
            sequences.append(_doubles(order, n).unpack_from(reader.data, reader.pos))
            reader.pos += 8 * n
        else:
            sequences.append(())
    return sequences[0], sequences[1], sequences[2], reader.time_ns()
