"""bridge/cdr.py: the point count read from a serialized JointTrajectory's first bytes is the
count rclpy and rosbags (an independent CDR implementation) decode, in either byte order;
truncated or impossible bytes give None, never an exception. The whole trajectory read
(``joint_trajectory``) is what rclpy decodes, float64s bit for bit; bytes that end early or
hold an impossible number raise CdrError."""

from __future__ import annotations

import math
import random
import struct

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from ucika_ros.bridge.cdr import CdrError, CdrReader, joint_trajectory, trajectory_point_count  # noqa: E402

ROSBAGS = get_typestore(Stores.ROS2_JAZZY)
TYPE = "trajectory_msgs/msg/JointTrajectory"


def _trajectories(rng: random.Random):
    """The same random JointTrajectory as an rclpy message and as a rosbags one."""
    import numpy as np

    t = ROSBAGS.types
    frame_id = "x" * rng.randrange(0, 9)  # every alignment of what follows
    names = ["j" * rng.randrange(1, 7) for _ in range(rng.randrange(0, 4))]
    sizes = [rng.randrange(0, 3) for _ in range(rng.randrange(0, 40))]
    msg = JointTrajectory(joint_names=names)
    msg.header.frame_id = frame_id
    msg.points = [JointTrajectoryPoint(positions=[0.5] * n, velocities=[0.5] * n) for n in sizes]
    points = [
        t["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.full(n, 0.5),
            velocities=np.full(n, 0.5),
            accelerations=np.zeros(0),
            effort=np.zeros(0),
            time_from_start=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        )
        for n in sizes
    ]
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=frame_id
    )
    return msg, t[TYPE](header=header, joint_names=names, points=points), len(sizes)


def test_point_count_is_what_rclpy_and_rosbags_decode_in_both_byte_orders():
    rng = random.Random(5)
    for _ in range(200):
        msg, other, n = _trajectories(rng)
        data = serialize_message(msg)
        assert trajectory_point_count(data) == len(deserialize_message(data, JointTrajectory).points) == n
        little = bytes(ROSBAGS.serialize_cdr(other, TYPE))
        big = bytes(ROSBAGS.serialize_cdr(other, TYPE, little_endian=False))
        assert little[1] & 1 == 1 and big[1] & 1 == 0
        assert len(deserialize_message(little, JointTrajectory).points) == n
        assert len(ROSBAGS.deserialize_cdr(big, TYPE).points) == n
        assert trajectory_point_count(little) == trajectory_point_count(big) == n


def test_truncated_or_impossible_bytes_give_none():
    msg = JointTrajectory(joint_names=["tail_link1_joint"], points=[JointTrajectoryPoint()] * 3)
    msg.header.frame_id = "odom"
    data = serialize_message(msg)
    assert trajectory_point_count(data) == 3
    prefix = 4 + 8 + 4 + len("odom\0") + 3 + 4 + 4 + len("tail_link1_joint\0") + 3  # to the count
    assert trajectory_point_count(data[: prefix + 4]) == 3
    for cut in range(prefix + 4):
        assert trajectory_point_count(data[:cut]) is None, cut
    huge = bytearray(data)
    huge[12:16] = (2**31).to_bytes(4, "little")  # frame_id longer than the message
    assert trajectory_point_count(bytes(huge)) is None
    rng = random.Random(7)
    for _ in range(2000):  # garbage: an answer or None, never an exception
        garbage = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 64)))
        count = trajectory_point_count(garbage)
        assert count is None or 0 <= count < 2**32


def test_reader_aligns_after_the_encapsulation_header():
    reader = CdrReader(bytes([0, 1, 0, 0]) + b"\x07" + b"\0\0\0" + (5).to_bytes(4, "little"))
    reader.skip(1)
    assert reader.uint32() == 5 and reader.pos == 12  # padded to 4 from the header's end
    with pytest.raises(CdrError):
        reader.uint32()
    with pytest.raises(CdrError):
        CdrReader(b"\0\1")


def test_odometry_pose_and_joint_positions_read_what_rclpy_wrote():
    pytest.importorskip("rclpy")
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from ucika_ros.bridge.cdr import CdrError, joint_positions, odometry_pose

    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = 12, 340_000_000
    odom.header.frame_id, odom.child_frame_id = "fish2/odom", "fish2/base_link"
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z, q.z, q.w = 1.25, -0.5, 0.0, 0.6, 0.8
    data = serialize_message(odom)
    assert odometry_pose(data) == (12_340_000_000, "fish2/base_link", 1.25, -0.5, 0.6, 0.8)
    js = JointState(name=["a", "bb", "ccc"], position=[0.1, -0.2, 0.3])
    js.header.stamp.sec = 3
    assert joint_positions(serialize_message(js)) == (3_000_000_000, {"a": 0.1, "bb": -0.2, "ccc": 0.3})
    for cut in (3, 10, 40, 60, 100):  # (the pose ends at byte 108: the covariances are not read)
        with pytest.raises(CdrError):
            odometry_pose(data[:cut])


def test_fixed_cdr_pack_one_is_a_row_of_pack():
    import numpy as np

    from ucika_ros.bag.cdr import FixedCdr

    layout = FixedCdr(
        "geometry_msgs/msg/PoseStamped",
        {"header": {"frame_id": "odom"}, "pose": {"orientation": {"w": 1.0}}},
        (("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"), ("pose.position.x", "float64")),
    )
    row = layout.pack([np.array([7]), np.array([5]), np.array([0.125])])[0].tobytes()
    assert layout.pack_one((7, 5, 0.125)) == row
    with pytest.raises(ValueError):
        layout.pack_one((2**31, 0, 0.0))


def test_header_stamp_is_what_rosbags_decodes_in_both_byte_orders():
    # bag/gaps.cdr_stamp_ns (the recorder reads it from every state message) reads a
    # little-endian message's stamp directly, any other through CdrReader: both are the
    # header stamp rosbags decodes; an impossible nanosec or too few bytes give None.
    from ucika_ros.bag.gaps import cdr_stamp_ns

    t = ROSBAGS.types
    rng = random.Random(5)
    for _ in range(200):
        sec, nanosec = rng.randrange(-(2**31), 2**31), rng.randrange(0, 1_000_000_000)
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="odom"
        )
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        msg = t["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
        for little in (True, False):
            data = bytes(ROSBAGS.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped", little_endian=little))
            assert cdr_stamp_ns(data) == sec * 1_000_000_000 + nanosec
            impossible = bytearray(data)
            impossible[8:12] = (1_000_000_000).to_bytes(4, "little" if little else "big")
            assert cdr_stamp_ns(bytes(impossible)) is None
            assert cdr_stamp_ns(data[:11]) is None


# ============================================================ the whole trajectory
_SPECIAL = (math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -1.7976931348623157e308)


def _random_value(rng: random.Random) -> float:
    return rng.choice(_SPECIAL) if rng.random() < 0.2 else rng.uniform(-1e3, 1e3)


def _random_trajectory(rng: random.Random, usual: bool) -> JointTrajectory:
    """Random joint names and frame id (every alignment), 0-64 points, each sequence of 0-3
    values (``usual``: 1, 1, 1 and no effort, what motor_driver sends), random times."""
    msg = JointTrajectory(joint_names=["j" * rng.randrange(0, 9) for _ in range(rng.randrange(0, 4))])
    msg.header.frame_id = "f" * rng.randrange(0, 9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randrange(-(2**31), 2**31), rng.randrange(10**9)
    points = []
    for _ in range(rng.randrange(0, 65)):
        sizes = (1, 1, 1, 0) if usual else [rng.randrange(0, 4) for _ in range(4)]
        values = [[_random_value(rng) for _ in range(n)] for n in sizes]
        point = JointTrajectoryPoint(
            positions=values[0], velocities=values[1], accelerations=values[2], effort=values[3]
        )
        point.time_from_start.sec = rng.randrange(-(2**31), 2**31)
        point.time_from_start.nanosec = rng.randrange(10**9)
        points.append(point)
    msg.points = points
    return msg


def _bits(values) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def _as_bits(trajectory):
    """A read trajectory, its floats as their bytes (NaN payloads compared too)."""
    stamp_ns, names, points = trajectory
    return stamp_ns, list(names), [(_bits(p), _bits(v), _bits(a), t) for p, v, a, t in points]


def _rclpy_reads(data: bytes):
    msg = deserialize_message(data, JointTrajectory)
    ns = 1_000_000_000
    points = [
        (
            p.positions,
            p.velocities,
            p.accelerations,
            p.time_from_start.sec * ns + p.time_from_start.nanosec,
        )
        for p in msg.points
    ]
    return _as_bits((msg.header.stamp.sec * ns + msg.header.stamp.nanosec, msg.joint_names, points))


def test_joint_trajectory_is_what_rclpy_decodes_bit_for_bit():
    rng = random.Random(11)
    for k in range(400):
        msg = _random_trajectory(rng, usual=k % 2 == 0)
        data = serialize_message(msg)
        read = joint_trajectory(data)
        assert read is not None
        assert _as_bits(read) == _rclpy_reads(data), k
        # every sequence keeps its length, the values are Python floats
        for point, (positions, velocities, accelerations, _) in zip(msg.points, read.points):
            assert (len(positions), len(velocities), len(accelerations)) == (
                len(point.positions),
                len(point.velocities),
                len(point.accelerations),
            )
            assert all(type(v) is float for v in positions + velocities + accelerations)


def _message_length(data: bytes) -> int:
    """rclpy's serialization can end in bytes past the message: the shortest prefix rclpy
    decodes to the whole message."""
    whole = _rclpy_reads(data)
    n = len(data)
    while n > 4:
        try:
            if _rclpy_reads(data[: n - 1]) != whole:
                break
        except Exception:  # noqa: BLE001 - too short for rclpy
            break
        n -= 1
    return n


def test_every_truncation_of_a_trajectory_raises_cdr_error():
    rng = random.Random(12)
    for k in range(12):
        msg = _random_trajectory(rng, usual=k % 2 == 0)
        msg.points = msg.points[:8]  # every cut of a few messages of both kinds
        data = bytes(serialize_message(msg))
        length = _message_length(data)
        assert _as_bits(joint_trajectory(data[:length])) == _rclpy_reads(data)
        for cut in range(length):
            with pytest.raises(CdrError):
                joint_trajectory(data[:cut])


def _big_endian_trajectory() -> tuple[bytes, tuple]:
    """A small JointTrajectory written by hand in big-endian CDR (alignment from the end of
    the encapsulation header), and what it holds."""
    out = bytearray()

    def put(fmt: str, *values, align: int = 4) -> None:
        out.extend(b"\x00" * (-len(out) % align))
        out.extend(struct.pack(">" + fmt, *values))

    def text(value: bytes) -> None:
        put("I", len(value) + 1)
        out.extend(value + b"\x00")

    put("iI", -3, 250_000_000)  # header.stamp
    text(b"odom")
    put("I", 2)
    text(b"tail_link1_joint")
    text(b"x")
    points = [
        ([1.5], [], [-0.0, math.inf], [7.0], (2, 5)),
        ([math.nan], [0.25], [3.0], [], (-1, 999_999_999)),
    ]
    put("I", len(points))
    for *sequences, (sec, nanosec) in points:
        for values in sequences:
            put("I", len(values))
            for value in values:
                put("d", value, align=8)
        put("iI", sec, nanosec)
    ns = 1_000_000_000
    want = (
        -3 * ns + 250_000_000,
        ["tail_link1_joint", "x"],
        [(_bits(p), _bits(v), _bits(a), sec * ns + nanosec) for p, v, a, _, (sec, nanosec) in points],
    )
    return b"\x00\x00\x00\x00" + bytes(out), want


def test_big_endian_bytes_read_the_same():
    data, want = _big_endian_trajectory()
    assert _as_bits(joint_trajectory(data)) == want
    for cut in range(len(data)):
        with pytest.raises(CdrError):
            joint_trajectory(data[:cut])
    # and random ones, big and little endian as rosbags writes them (an independent writer)
    rng = random.Random(13)
    for _ in range(50):
        msg, other, _ = _trajectories(rng)
        little = bytes(ROSBAGS.serialize_cdr(other, TYPE))
        big = bytes(ROSBAGS.serialize_cdr(other, TYPE, little_endian=False))
        assert _as_bits(joint_trajectory(big)) == _as_bits(joint_trajectory(little)) == _rclpy_reads(little)


def test_impossible_trajectories_raise_cdr_error_and_other_encodings_are_left_to_rclpy():
    msg = _random_trajectory(random.Random(14), usual=True)
    msg.joint_names, msg.header.frame_id = ["tail_link1_joint"], ""
    msg.points = msg.points[:3] or [
        JointTrajectoryPoint(positions=[0.0], velocities=[0.0], accelerations=[0.0])
    ]
    data = bytes(serialize_message(msg))
    assert joint_trajectory(data) is not None

    def changed(at: int, value: int) -> bytes:
        out = bytearray(data)
        out[at : at + 4] = value.to_bytes(4, "little")
        return bytes(out)

    with pytest.raises(CdrError):
        joint_trajectory(changed(8, 1_000_000_000))  # header.stamp.nanosec
    names_at = 4 + 8 + 4 + 4  # after the stamp and frame_id "" (its length and NUL, padded)
    with pytest.raises(CdrError):
        joint_trajectory(changed(names_at, 2**31))  # more names than bytes
    count_at = names_at + 4 + 4 + len("tail_link1_joint\0") + 3
    for count in (len(msg.points) + 1, 2**32 - 1):
        with pytest.raises(CdrError):
            joint_trajectory(changed(count_at, count))
    # the last point's time_from_start.nanosec ends the message
    end = _message_length(data)
    with pytest.raises(CdrError):
        joint_trajectory(changed(end - 4, 1_000_000_000))
    positions_count_at = count_at + 4
    with pytest.raises(CdrError):
        joint_trajectory(changed(positions_count_at, 1000))  # more positions than bytes
    for representation in (b"\x00\x02", b"\x00\x03", b"\x00\x07", b"\x01\x01"):  # PL_CDR, XCDR2, ...
        assert joint_trajectory(representation + data[2:]) is None
    rng = random.Random(15)
    for _ in range(2000):  # garbage: an answer or CdrError, nothing else
        garbage = b"\x00\x01\x00\x00" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 96)))
        try:
            joint_trajectory(garbage)
        except CdrError:
            pass
