"""bridge/serialized.py: messages rewritten in their serialized bytes decode as the messages
themselves, for rclpy and for an independent, strict CDR reader (rosbags)."""

from __future__ import annotations

import math
import random

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ucika_ros.bridge import messages  # noqa: E402
from ucika_ros.bridge.serialized import FixedLayout, LayoutError  # noqa: E402
from ucika_ros.model.dynamics import FishModel  # noqa: E402
from ucika_ros.model.parameters import Parameters  # noqa: E402

ROSBAGS = get_typestore(Stores.ROS2_JAZZY)


def _ros_name(msg) -> str:
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


def _random_ticks(n: int, seed: int = 3):
    model = FishModel(Parameters.defaults())
    rng = random.Random(seed)
    for _ in range(n):
        state = [
            rng.uniform(-50, 50),
            rng.uniform(-50, 50),
            rng.uniform(-20, 20),
            rng.uniform(-1, 1),
            rng.uniform(-2, 2),
            rng.uniform(-2, 2),
            rng.uniform(-5, 5),
            rng.uniform(-30, 30),
        ]
        sample = (rng.uniform(-0.4, 0.4), rng.uniform(-5, 5), rng.uniform(-50, 50))
        stamp_ns = rng.choice([0, 1, rng.randrange(0, 2**31 - 1) * 10**9 + rng.randrange(10**9)])
        yield stamp_ns, state, model.kinematics(state, sample), sample


def test_serialized_ticks_decode_as_the_message_objects():
    objects = messages.SimMessageCache()
    serialized = messages.SerializedSimMessages(messages.SimMessageCache())
    for stamp_ns, state, kin, sample in _random_ticks(300):
        want = objects.fill(stamp_ns, state, kin, sample)
        got = serialized.fill(stamp_ns, state, kin, sample)
        assert [topic for topic, _ in got] == [topic for topic, _ in want] == list(messages.SIM_TOPICS)
        for (topic, msg), (_, data) in zip(want, got):
            assert isinstance(data, bytes)
            # rclpy: the same message as the objects after the serializer's round trip
            assert deserialize_message(data, type(msg)) == deserialize_message(
                serialize_message(msg), type(msg)
            ), topic
            # rosbags (strict: no byte left over): the same numbers
            decoded = ROSBAGS.deserialize_cdr(data, _ros_name(msg))
            if topic == "odom":
                assert decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec == stamp_ns
                assert (decoded.pose.pose.position.x, decoded.pose.pose.position.y) == (state[0], state[1])
                assert decoded.child_frame_id == messages.BODY_FRAME
            if topic == "joint_states":
                assert list(decoded.name) == list(messages.JOINT_NAMES)
                assert list(decoded.position) == list(msg.position)


def test_a_joint_state_is_as_long_as_the_middleware_sends_it():
    # rmw_fastrtps's serialize_message gives 4 bytes after an empty `effort` that a strict
    # reader refuses; the layout keeps the message's own length.
    msg = JointState(name=["a"], position=[1.0], velocity=[2.0])
    layout = FixedLayout(msg, ["position[0]", "velocity[0]"])
    data = layout.pack((3.0, 4.0))
    decoded = ROSBAGS.deserialize_cdr(data, "sensor_msgs/msg/JointState")
    assert list(decoded.position) == [3.0] and list(decoded.velocity) == [4.0] and len(decoded.effort) == 0
    assert len(data) <= len(serialize_message(msg))


def test_the_template_is_left_as_given():
    msg = PoseStamped()
    msg.header.frame_id = "odom"
    msg.pose.position.x = 1.5
    FixedLayout(msg, ["header.stamp.sec", "pose.position.x"])
    assert msg.pose.position.x == 1.5 and msg.header.stamp.sec == 0 and msg.header.frame_id == "odom"


@pytest.mark.parametrize(
    "path", ["header.frame_id", "pose.position", "pose.nothing", "pose[0].x", "header.stamp.sec.x", ""]
)
def test_a_field_that_is_not_a_number_is_refused(path):
    with pytest.raises(LayoutError):
        FixedLayout(PoseStamped(), [path])


def test_values_that_do_not_fit_are_a_value_error():
    layout = FixedLayout(PoseStamped(), ["header.stamp.sec", "header.stamp.nanosec", "pose.position.x"])
    with pytest.raises(ValueError):
        layout.pack((0, 0))  # one missing
    with pytest.raises(ValueError):
        layout.pack((2**31, 0, 0.0))  # int32 seconds
    with pytest.raises(ValueError):
        layout.pack((0, -1, 0.0))  # uint32 nanoseconds
    # and the layout still works after a refused pack
    data = layout.pack((7, 8, 9.5))
    decoded = deserialize_message(data, PoseStamped)
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec, decoded.pose.position.x) == (7, 8, 9.5)


def test_a_tick_that_cannot_be_published_raises_before_any_bytes():
    serialized = messages.SerializedSimMessages(messages.SimMessageCache())
    model = FishModel(Parameters.defaults())
    state = [0.0] * 8
    kin = model.kinematics(state, (0.0, 0.0, 0.0))
    with pytest.raises(messages.NonFiniteError):
        serialized.fill(0, [math.nan] + state[1:], kin, (0.0, 0.0, 0.0))
    with pytest.raises(messages.NonFiniteError):
        serialized.fill(0, state, kin, (math.inf, 0.0, 0.0))
    with pytest.raises(ValueError):
        serialized.fill(-1, state, kin, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        serialized.fill(2**31 * 10**9, state, kin, (0.0, 0.0, 0.0))  # beyond builtin_interfaces/Time


def test_layouts_built_one_after_another_find_their_fields():
    """The serializer's spare bytes keep what earlier serialisations left there (sentinels of
    earlier layouts included): every layout draws its own sentinels and searches only the
    message, so building many in a row never fails nor finds a field in padding."""
    for _ in range(30):
        serialized = messages.SerializedSimMessages(messages.SimMessageCache())
        for topic, layout in serialized._layouts:
            assert layout.size > 4, topic
    stamp_ns, state, kin, sample = next(_random_ticks(1, seed=8))
    want = messages.SimMessageCache().fill(stamp_ns, state, kin, sample)
    for (topic, msg), (_, data) in zip(want, serialized.fill(stamp_ns, state, kin, sample)):
        assert deserialize_message(data, type(msg)) == deserialize_message(
            serialize_message(msg), type(msg)
        ), topic


@pytest.mark.parametrize("points", [1, 2, 11, 51, 64])
def test_serialized_trajectories_decode_as_joint_trajectory(points):
    """motor_driver's tail_actuation as bytes: the message joint_trajectory builds, for
    rclpy and for rosbags (strict), whatever the stamp and the point times."""
    from trajectory_msgs.msg import JointTrajectory

    serialized = messages.SerializedTrajectories()
    rng = random.Random(points)
    for _ in range(20):
        stamp = rng.randrange(0, 2**31 - 1) * 10**9 + rng.randrange(10**9)
        times = sorted(stamp + rng.randrange(0, 10**10) for _ in range(points))
        samples = [(rng.uniform(-0.2, 0.2), rng.uniform(-3, 3), rng.uniform(-40, 40)) for _ in range(points)]
        data = serialized(stamp, times, samples)
        assert isinstance(data, bytes)
        want = messages.joint_trajectory(stamp, times, samples)
        assert deserialize_message(data, JointTrajectory) == deserialize_message(
            serialize_message(want), JointTrajectory
        )
        decoded = ROSBAGS.deserialize_cdr(data, "trajectory_msgs/msg/JointTrajectory")
        assert [p.positions[0] for p in decoded.points] == [s[0] for s in samples]


def test_serialized_trajectories_refuse_what_joint_trajectory_refuses():
    serialized = messages.SerializedTrajectories(max_points=4)
    with pytest.raises(messages.NonFiniteError):
        serialized(0, [0, 1], [(0.0, math.nan, 0.0), (0.0, 0.0, 0.0)])
    with pytest.raises(ValueError):
        serialized(10, [5, 12], [(0.0, 0.0, 0.0)] * 2)  # a point before the stamp
    with pytest.raises(ValueError):
        serialized(0, [0, 1, 2], [(0.0, 0.0, 0.0)] * 2)
    big = serialized(0, list(range(5)), [(0.0, 0.0, 0.0)] * 5)  # beyond max_points: the object
    assert not isinstance(big, bytes) and len(big.points) == 5


def test_a_sentinel_copied_into_padding_does_not_shorten_the_message(monkeypatch):
    # The serializer leaves padding uninitialised: it can hold a field's bytes, here those
    # of the last point's time_from_start.nanosec in the 4 padding bytes before the first
    # point's positions (after the points' count). The length is still the message's.
    from ucika_ros.bridge import serialized

    n = 3
    msg = messages.joint_trajectory(0, [1_000_000 * (k + 1) for k in range(n)], [(0.1, 0.2, 0.3)] * n)
    msg.points[-1].time_from_start.nanosec = 123_456_789
    data = bytes(serialize_message(msg))
    pattern = (123_456_789).to_bytes(4, "little")
    true_end = data.rfind(pattern) + 4
    assert deserialize_message(data[:true_end], type(msg)) == msg

    def decodes_unchanged(at):  # bytes the decoder skips: padding
        planted = data[:at] + pattern + data[at + 4 :]
        try:
            return deserialize_message(planted, type(msg)) == msg
        except Exception:  # noqa: BLE001 - a length or count changed
            return False

    padding = next(at for at in range(4, true_end - 8, 4) if decodes_unchanged(at))
    planted = data[:padding] + pattern + data[padding + 4 :]
    assert planted.find(pattern) == padding < true_end - 4
    # found from the fields' ends, not by _decoded_length's search from the end (one decoding
    # per byte: 0.4 s for a trajectory of 45 points, at random start-ups before)
    monkeypatch.setattr(serialized, "_decoded_length", lambda *a: pytest.fail("searched from the end"))
    assert serialized._message_length(planted, type(msg), [pattern]) == true_end


# ============================================================ trajectories of any point count
def _hand_written_trajectory(stamp_ns: int, offsets_ns, samples, joint: str) -> tuple[bytes, list[bool]]:
    """JointTrajectory bytes written by the CDR rules (little endian, alignment from the end of
    the encapsulation header), and which of them are padding (the serializer's are not
    initialised, so only the other bytes can be compared)."""
    import struct

    out, padding = bytearray(b"\x00\x01\x00\x00"), [False] * 4

    def put(fmt: str, *values, align: int = 4) -> None:
        gap = -(len(out) - 4) % align
        out.extend(b"\x00" * gap)
        padding.extend([True] * gap)
        packed = struct.pack("<" + fmt, *values)
        out.extend(packed)
        padding.extend([False] * len(packed))

    def text(value: str) -> None:
        put("I", len(value) + 1)
        out.extend(value.encode() + b"\x00")
        padding.extend([False] * (len(value) + 1))

    put("iI", stamp_ns // 10**9, stamp_ns % 10**9)
    text("")  # frame_id
    put("I", 1)
    text(joint)
    put("I", len(samples))
    for offset, sample in zip(offsets_ns, samples):
        for value in sample:  # positions, velocities, accelerations: one each
            put("I", 1)
            put("d", value, align=8)
        put("I", 0)  # effort
        put("iI", offset // 10**9, offset % 10**9)
    return bytes(out), padding


def _random_trajectory_values(rng: random.Random, n: int):
    stamp = rng.randrange(0, 2**31 - 1) * 10**9 + rng.randrange(10**9)
    times = sorted(stamp + rng.randrange(0, 10**10) for _ in range(n))
    samples = [(rng.uniform(-0.2, 0.2), rng.uniform(-3, 3), rng.uniform(-40, 40)) for _ in range(n)]
    return stamp, times, samples


def test_derived_trajectory_layouts_are_the_serializers_bytes_for_1_to_64_points():
    """The layouts derived from the 3 points' (SerializedTrajectories) write, for n = 1..64
    points, the bytes rclpy serialises for the same message, and those of the layout located
    for n points by the serializer itself (the way before), every byte but padding; rclpy
    and rosbags (strict about the length) decode them to the same message."""
    from trajectory_msgs.msg import JointTrajectory

    derived = messages.SerializedTrajectories()
    located = messages.SerializedTrajectories()
    located._pattern = None  # every count located on its own
    rng = random.Random(21)
    for n in range(1, 65):
        stamp, times, samples = _random_trajectory_values(rng, n)
        new, old = derived(stamp, times, samples), located(stamp, times, samples)
        assert derived._pattern and isinstance(new, bytes) and isinstance(old, bytes)
        want = messages.joint_trajectory(stamp, times, samples)
        rclpy_bytes = bytes(serialize_message(want))
        hand, padding = _hand_written_trajectory(
            stamp, [t - stamp for t in times], samples, messages.TAIL_JOINT
        )
        assert len(new) == len(old) == len(hand) <= len(rclpy_bytes), n
        for k, is_padding in enumerate(padding):
            if not is_padding:
                assert new[k] == old[k] == rclpy_bytes[k] == hand[k], (n, k)
        assert deserialize_message(new, JointTrajectory) == deserialize_message(rclpy_bytes, JointTrajectory)
        decoded = ROSBAGS.deserialize_cdr(new, "trajectory_msgs/msg/JointTrajectory")
        assert [p.velocities[0] for p in decoded.points] == [s[1] for s in samples]


@pytest.mark.parametrize("n", [1, 2, 4, 9, 17, 40, 64])
def test_derived_trajectory_layouts_have_the_located_places(n):
    """Point k >= 1 lies at a fixed stride after point 1: the places derived for n points are
    those the sentinels find in the serializer's bytes of n points."""
    trajectories = messages.SerializedTrajectories()
    new, old = trajectories.layout(n), trajectories.located(n)
    assert trajectories._pattern and new is not None and old is not None
    assert new.size == old.size and new.fields == old.fields
    assert sorted(new._located) == sorted(old._located)


def test_a_wrong_derivation_is_caught_and_the_count_located_instead():
    """A pattern that does not hold (here the stride of a point too short, or the count's
    offset wrong) gives no derived layout: the check reads back other values."""
    trajectories = messages.SerializedTrajectories()
    assert trajectories.layout(5) is not None
    pattern = trajectories._pattern
    order, head, count_at, chunk, *places = pattern
    for wrong in (
        (order, head, count_at, chunk[:-8], *places),
        (order, head, count_at - 4, chunk, *places),
        (order, head, count_at, chunk, places[0], places[1], [(at + 8, fmt) for at, fmt in places[2]]),
    ):
        trajectories._pattern = wrong
        assert trajectories._derived(6) is None
        layout = trajectories.layout(6)  # located instead
        assert layout is not None and sorted(layout._located) == sorted(trajectories.located(6)._located)
        trajectories._layouts.clear()
