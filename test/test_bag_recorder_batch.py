"""The recorder's bulk write path writes the bag the per-message path wrote.

* ``BagWriter.write_batch`` gives the file ``BagWriter.write`` gives for the same messages
  in the same order, byte for byte, for any split into batches and any chunk size (with
  the mcap writer's chunk builder and without it);
* odometry_pose, odometry_state, joint_positions and joint_state_positions (one unpack of
  the fields after the strings) read what the field-by-field reading reads, on random
  messages in either byte order and on random damage to them (or both refuse them);
* a real ``run_graph`` run's recorder, its inputs replayed through the per-message path
  (each message written as it comes, /tf derived field by field: the recorder before its
  write path went in bulk), gives the same MCAP file byte for byte; the live bag holds
  those messages (topic, log and publish time, bytes) in the same order;
* malformed odom and joint_states bytes give the throttled warning, no exception, no /tf.
"""

from __future__ import annotations

import random
import struct

import pytest

from ucika_ros.bag.writer import BagWriter
from ucika_ros.bridge import cdr

TOPICS = (
    ("/a", "std_msgs/msg/String"),
    ("/b", "std_msgs/msg/Float64"),
    ("/odom", "nav_msgs/msg/Odometry"),
)


def _messages(rng: random.Random, n: int) -> list:
    out = []
    for _ in range(n):
        log = rng.randrange(0, 10**12)
        publish = rng.choice([log, rng.randrange(1, 10**12)])
        out.append((rng.randrange(len(TOPICS)), rng.randbytes(rng.randrange(0, 400)), log, publish))
    return out


@pytest.mark.parametrize("chunk_size", [700, 40_000, 768 * 1024])
@pytest.mark.parametrize("feed", [True, False])
def test_write_batch_writes_the_file_write_writes(tmp_path, chunk_size, feed):
    rng = random.Random(chunk_size)
    messages = _messages(rng, 2500)
    one = BagWriter(tmp_path / "one" / "bag", chunk_size=chunk_size)
    bulk = BagWriter(tmp_path / "bulk" / "bag", chunk_size=chunk_size)
    if not feed:
        bulk._feed = None  # the mcap library without the chunk builder this reaches
    for writer in (one, bulk):
        for topic, type_name in TOPICS:
            writer.add_topic(topic, type_name)
    for k, data, log, publish in messages:
        one.write(TOPICS[k][0], TOPICS[k][1], data, log, publish)
    handles = [bulk.channel(*t) for t in TOPICS]
    i = 0
    while i < len(messages):
        part = messages[i : i + rng.choice([1, 2, 3, 17, 200])]
        i += len(part)
        bulk.write_batch(
            [handles[k] for k, *_ in part], [m[1] for m in part], [m[2] for m in part], [m[3] for m in part]
        )
    assert bulk.message_count == one.message_count == len(messages)
    one.close()
    bulk.close()
    assert one.mcap_path.read_bytes() == bulk.mcap_path.read_bytes()
    assert (one.path / "metadata.yaml").read_text() == (bulk.path / "metadata.yaml").read_text()


def test_write_batch_refuses_what_write_refuses(tmp_path):
    from ucika_ros.bag.errors import BagError

    writer = BagWriter(tmp_path / "bag")
    h = writer.channel("/a", "std_msgs/msg/String")
    with pytest.raises(BagError, match="negative log time"):
        writer.write_batch([h], [b"\0\1\0\0"], [-1], [0])
    with pytest.raises(BagError, match="integers"):
        writer.write_batch([h], [b"\0\1\0\0"], [1.5], [0])
    with pytest.raises(ValueError):
        writer.write_batch([h, h], [b""], [1], [1])
    assert writer.message_count == 0
    writer.close()
    with pytest.raises(BagError, match="closed"):
        writer.write_batch([h], [b""], [1], [1])


# ---------------------------------------------------------------------- the fast readers
def _rosbags():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _random_odom(store, rng: random.Random):
    import numpy as np

    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](
            sec=rng.randrange(-(2**31), 2**31), nanosec=rng.randrange(10**9)
        ),
        frame_id="o" * rng.randrange(0, 13),
    )
    point = t["geometry_msgs/msg/Point"](*(rng.uniform(-1e3, 1e3) for _ in range(3)))
    quat = t["geometry_msgs/msg/Quaternion"](*(rng.uniform(-1, 1) for _ in range(4)))
    vec = t["geometry_msgs/msg/Vector3"]
    pose = t["geometry_msgs/msg/PoseWithCovariance"](
        pose=t["geometry_msgs/msg/Pose"](position=point, orientation=quat), covariance=np.zeros(36)
    )
    twist = t["geometry_msgs/msg/TwistWithCovariance"](
        twist=t["geometry_msgs/msg/Twist"](linear=vec(1.0, 2.0, 3.0), angular=vec(4.0, 5.0, 6.0)),
        covariance=np.zeros(36),
    )
    child = "".join(rng.choice("ab/é_") for _ in range(rng.randrange(0, 15)))
    return t["nav_msgs/msg/Odometry"](header=header, child_frame_id=child, pose=pose, twist=twist)


def _random_joints(store, rng: random.Random):
    import numpy as np

    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=rng.randrange(0, 2**31), nanosec=rng.randrange(10**9)),
        frame_id="f" * rng.randrange(0, 9),
    )
    names = ["j" * rng.randrange(0, 7) + str(k) for k in range(rng.randrange(0, 5))]
    positions = np.array([rng.uniform(-4, 4) for _ in range(rng.choice([len(names), rng.randrange(0, 6)]))])
    return t["sensor_msgs/msg/JointState"](
        header=header, name=names, position=positions, velocity=np.zeros(0), effort=np.zeros(0)
    )


def _same(fast, fields, data, *args) -> None:
    """fast(data) is fields(data), or both raise CdrError."""
    try:
        want = fields(data)
    except cdr.CdrError:
        with pytest.raises(cdr.CdrError):
            fast(data, *args)
        return
    assert repr(fast(data, *args)) == repr(want)  # (repr: a NaN read from damage equals itself)


def _damaged(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    how = rng.randrange(4)
    if how == 0:
        return bytes(b[: rng.randrange(len(b) + 1)])
    if how == 1 and len(b) > 4:  # a length or a stamp rewritten
        at = rng.randrange(4, len(b) - 3) & ~3
        struct.pack_into(
            "<I", b, at, rng.choice([0, 1, 7, len(b), len(b) + 1, 2**32 - 1, rng.randrange(2**32)])
        )
    elif how == 2 and len(b) > 4:
        b[rng.randrange(len(b))] = rng.randrange(256)
    else:
        b += rng.randbytes(rng.randrange(1, 20))
    return bytes(b)


@pytest.mark.parametrize("little", [True, False])
def test_the_one_unpack_readers_read_what_the_field_by_field_reading_reads(little):
    store = _rosbags()
    rng = random.Random(7 + little)
    names: dict = {}
    for _ in range(400):
        odom = bytes(
            store.serialize_cdr(_random_odom(store, rng), "nav_msgs/msg/Odometry", little_endian=little)
        )
        joints = bytes(
            store.serialize_cdr(
                _random_joints(store, rng), "sensor_msgs/msg/JointState", little_endian=little
            )
        )
        assert odom[1] & 1 == little
        assert cdr.odometry_pose(odom) == cdr._odometry_pose_fields(odom)
        assert cdr.odometry_state(odom) == cdr._odometry_state_fields(odom)
        assert cdr.joint_positions(joints) == cdr._joint_positions_fields(joints)
        assert cdr.joint_positions(joints, names) == cdr._joint_positions_fields(joints)
        assert cdr.joint_state_positions(joints) == cdr._joint_state_positions_fields(joints)
        for _ in range(5):
            bad_odom, bad_joints = _damaged(rng, odom), _damaged(rng, joints)
            _same(cdr.odometry_pose, cdr._odometry_pose_fields, bad_odom)
            _same(cdr.odometry_state, cdr._odometry_state_fields, bad_odom)
            _same(cdr.joint_positions, cdr._joint_positions_fields, bad_joints)
            _same(cdr.joint_positions, cdr._joint_positions_fields, bad_joints, names)
            _same(cdr.joint_state_positions, cdr._joint_state_positions_fields, bad_joints)
    assert names  # the names were cached (and the cached ones read right, above)
    for short in (b"", b"\0", b"\0\1\0"):
        for read in (cdr.odometry_pose, cdr.odometry_state, cdr.joint_positions, cdr.joint_state_positions):
            with pytest.raises(cdr.CdrError):
                read(short)


def test_fixed_cdr_pack_one_packs_what_each_field_packed_alone():
    from ucika_ros.bag.transforms import tf_layout
    from ucika_ros.bridge.tf import moving_joints, urdf_joints
    from ucika_ros.bridge.urdf import robot_description
    from ucika_ros.model.parameters import Parameters

    joints = urdf_joints(robot_description(Parameters.defaults()))
    rng = random.Random(3)
    for odom in (True, False):
        moving = moving_joints(joints, {j.name: 0.1 for j in joints if j.kind != "fixed"})
        layout = tf_layout(moving, "fish1/", odom=odom)
        for _ in range(50):
            values = []
            for _at, fmt in layout._formats:
                values.append(rng.randrange(2**31) if fmt[1] in "iI" else rng.uniform(-9, 9))
            by_field = bytearray(layout._template.tobytes())
            for (at, fmt), value in zip(layout._formats, values):
                struct.pack_into(fmt, by_field, at, value)
            assert layout.pack_one(values) == bytes(by_field)
        with pytest.raises(ValueError):
            layout.pack_one([2**40] + values[1:])


def test_joint_rotations_and_joints_packer_give_what_moving_joints_and_pack_one_give():
    from ucika_ros.bag.transforms import joints_packer, tf_layout
    from ucika_ros.bridge.tf import joint_rotations, moving_joints, urdf_joints
    from ucika_ros.bridge.urdf import robot_description
    from ucika_ros.model.parameters import Parameters

    joints = urdf_joints(robot_description(Parameters.defaults()))
    assert any(j.mimic for j in joints)  # (mimic joints follow their leader: checked too)
    rotations = joint_rotations(joints)
    rng = random.Random(5)
    pack = None
    for _ in range(500):
        positions = {j.name: rng.uniform(-7.0, 7.0) for j in joints}
        moving = moving_joints(joints, positions)
        assert rotations(positions) == moving
        layout = tf_layout(moving, "fish2/", odom=False)
        pack = pack or joints_packer(layout)
        sec, nsec = rng.randrange(2**31), rng.randrange(10**9)
        assert pack(sec, nsec, [q for *_, q in moving]) == layout.pack_one(
            [v for *_, q in moving for v in (sec, nsec, *q)]
        )
    with pytest.raises(KeyError):
        rotations({})
    with pytest.raises(ValueError):
        pack(2**31, 0, [q for *_, q in moving])
    with pytest.raises(ValueError):
        pack(0, 0, [q for *_, q in moving][1:])


# ---------------------------------------------------------------------- a live run, replayed
pytest.importorskip("rclpy")


def _reference_recorder_class():
    """The recorder as it wrote before its bulk path: each message by ``BagWriter.write``
    as it comes, /tf read field by field, packed one field at a time."""
    from ucika_ros.bag.codec import encode
    from ucika_ros.bridge.tf import TF_QOS, TF_STATIC_QOS, moving_joints, static_transforms, urdf_joints
    from ucika_ros.nodes.recorder import TF_TYPE, QosProfile, Recorder

    def pack_one(layout, values) -> bytes:
        out = bytearray(layout._template.tobytes())
        for (at, fmt), value in zip(layout._formats, values):
            struct.pack_into(fmt, out, at, value)
        return bytes(out)

    class PerMessage(Recorder):
        def _emit(self, topic, type_name, data, log_ns, publish_ns):
            self.writer.write(topic, type_name, data, log_ns, publish_ns)
            kind = self._tf_sources.get(topic)
            if kind is not None:
                self._tf_reference(topic, kind, data, log_ns)

        def _tf_reference(self, topic, kind, data, log_ns):
            fish = self._fish(topic)
            if kind == "description":
                from rclpy.serialization import deserialize_message
                from std_msgs.msg import String

                fish["joints"] = urdf_joints(deserialize_message(data, String).data)
                fish["layouts"].pop("joints", None)
                return
            if kind == "odom":
                stamp, child, x, y, qz, qw = cdr._odometry_pose_fields(data)
                sec, nsec = divmod(stamp, 1_000_000_000)
                if fish["prefix"] is None:
                    fish["prefix"] = child[: -len("base_link")] if child.endswith("base_link") else ""
                    static = static_transforms(self._urdf_joints(fish), stamp, fish["prefix"])
                    self._tf_write("/tf_static", encode(TF_TYPE, {"transforms": static}), log_ns)
                self._tf_write("/tf", pack_one(self._layout(fish, "odom"), (sec, nsec, x, y, qz, qw)), log_ns)
                pending, fish["pending"] = fish["pending"], []
                for args in pending:
                    self._tf_reference(*args)
                return
            if fish["prefix"] is None:
                fish["pending"].append((topic, kind, data, log_ns))
                return
            stamp, positions = cdr._joint_positions_fields(data)
            sec, nsec = divmod(stamp, 1_000_000_000)
            moving = moving_joints(self._urdf_joints(fish), positions)
            values = []
            for *_, q in moving:
                values += [sec, nsec, *q]
            self._tf_write("/tf", pack_one(self._layout(fish, "joints", moving), values), log_ns)

        def _tf_write(self, topic, data, log_ns):
            if topic not in self._tf_topics:
                self._tf_topics.add(topic)
                qos = TF_STATIC_QOS if topic == "/tf_static" else TF_QOS
                self.writer.add_topic(topic, TF_TYPE, QosProfile(**qos))
            self.writer.write(topic, TF_TYPE, data, log_ns)

    return PerMessage


@pytest.fixture(scope="module")
def live_run(tmp_path_factory, ros_domain_id):
    """A run_graph bag and what its recorder was given: each callback's messages (topic,
    type, bytes, log and publish time), in order."""
    from ucika_ros.nodes import recorder as recorder_module
    from ucika_ros.nodes.graph import run_graph

    calls: list[list] = [[]]
    cls = recorder_module.Recorder
    emit, commit = cls._emit, cls._commit

    def spy_emit(self, *args):
        calls[-1].append(args)
        return emit(self, *args)

    def spy_commit(self):
        if calls[-1]:
            calls.append([])
        return commit(self)

    from ucika_ros.nodes import graph

    tests = []

    def spy_ticks(*args, **kwargs):
        tests.append(ticks_recorded(*args, **kwargs))
        return tests[-1]

    path = tmp_path_factory.mktemp("batch") / "live"
    mp = pytest.MonkeyPatch()
    mp.setattr(cls, "_emit", spy_emit)
    mp.setattr(cls, "_commit", spy_commit)
    ticks_recorded = graph._ticks_recorded
    mp.setattr(graph, "_ticks_recorded", spy_ticks)
    try:
        run_graph(duration=2.0, bag=path, timeout=120, domain_id=ros_domain_id)
    finally:
        mp.undo()
    return path, [c for c in calls if c], tests


def _replay(context, cls, path, calls, batched: bool):
    from rclpy.parameter import Parameter

    node = cls(
        context=context,
        parameter_overrides=[
            Parameter("output", value=str(path)),
            Parameter("topics", value=["/nobody", "/tf"]),
            Parameter("parameters_from", value=""),
            Parameter("tf_from_state", value="on"),
            Parameter("diagnostics_period", value=0.0),
        ],
    )
    try:
        kinds = {"odom": "odom", "joint_states": "joints", "robot_description": "description"}
        for group in calls:
            for topic, type_name, *_ in group:
                kind = kinds.get(topic.rsplit("/", 1)[-1])
                if kind is not None:
                    node._tf_sources[topic] = kind
                node.writer.add_topic(topic, type_name)  # (once: then a no-op)
            for args in group:
                node._emit(*args)
            if batched:
                node._commit()
        return node.writer.mcap_path
    finally:
        node.destroy_node()


def _records(mcap_path) -> list:
    from mcap.reader import make_reader

    with open(mcap_path, "rb") as fh:
        return [
            (channel.topic, m.log_time, m.publish_time, m.data)
            for _, channel, m in make_reader(fh).iter_messages(log_time_order=False)
        ]


def test_a_live_run_replayed_per_message_gives_the_same_bag(live_run, ros_context, tmp_path):
    from ucika_ros.nodes.recorder import Recorder

    path, calls, tests = live_run
    assert sum(len(c) for c in calls) > 6 * 100  # every tick topic of 2 s at 50 Hz, in bursts
    assert max(len(c) for c in calls) > 1
    # The same file name in both: it is in the metadata.
    bulk = _replay(ros_context, Recorder, tmp_path / "bulk" / "replay", calls, batched=True)
    one = _replay(ros_context, _reference_recorder_class(), tmp_path / "one" / "replay", calls, batched=False)
    assert bulk.read_bytes() == one.read_bytes()
    replayed = _records(one)
    live = _records(next(path.glob("*.mcap")))
    assert live == replayed
    counts: dict[str, int] = {}
    for topic, *_ in live:
        counts[topic] = counts.get(topic, 0) + 1
    ticks = counts["/odom"]
    assert ticks == 101  # 0 to 2 s at 50 Hz: none lost, none twice
    for topic in ("/pose", "/twist", "/joint_states", "/fin_angle", "/markers"):
        assert counts[topic] == ticks, topic
    assert counts["/tf"] == 2 * ticks and counts["/tf_static"] == 1


class _Logger:
    """The node's logger, keeping what it is given."""

    def __init__(self):
        self.warnings: list[tuple[str, dict]] = []

    def warning(self, text, **kwargs):
        self.warnings.append((text, kwargs))

    def info(self, text, **kwargs):
        pass

    warn = error = warning


def test_malformed_state_bytes_give_the_throttled_warning_and_no_tf(ros_context, tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from ucika_ros.nodes.recorder import Recorder

    node = Recorder(
        context=ros_context,
        parameter_overrides=[
            Parameter("output", value=str(tmp_path / "bad")),
            Parameter("topics", value=["/nobody", "/tf"]),
            Parameter("parameters_from", value=""),
            Parameter("tf_from_state", value="on"),
        ],
    )
    logger = _Logger()
    node.get_logger = lambda: logger
    types = {"/odom": "nav_msgs/msg/Odometry", "/joint_states": "sensor_msgs/msg/JointState"}
    try:
        for topic, type_name in types.items():
            node.writer.add_topic(topic, type_name)
            node._tf_sources[topic] = "odom" if topic == "/odom" else "joints"
        good = Odometry(child_frame_id="base_link")
        node._on_message("/odom", types["/odom"], None, serialize_message(good), {})  # the fish's frames
        assert node.writer.topic_count("/tf") == 1 and not logger.warnings
        rng = random.Random(11)
        for k in range(60):
            topic = "/odom" if k % 2 else "/joint_states"
            data = b"\0\1\0\0" + rng.randbytes(rng.randrange(0, 30))
            node._on_message(topic, types[topic], None, data, {})
        assert node.writer.topic_count("/odom") == 31 and node.writer.topic_count("/joint_states") == 30
        assert node.writer.topic_count("/tf") == 1  # none from the bad bytes
        for topic in types:
            said = [text for text, _ in logger.warnings if f"'{topic}'" in text]
            assert said and all(text.startswith(f"no /tf from '{topic}'") for text in said), topic
        assert all(kw.get("throttle_duration_sec") == 5.0 for _, kw in logger.warnings)
        assert node.error is None
    finally:
        node.destroy_node()


def test_the_run_ends_on_the_last_tick_recorded(live_run):
    """The drain could tell that the recorder held fish_sim's last tick on every topic
    (stamps, counts): it did not need to wait for quiet time alone."""
    _, _, tests = live_run
    assert len(tests) == 1 and tests[0] is not None
    assert tests[0]()  # (the nodes are gone: what the recorder held at its end)


def test_the_first_look_is_when_the_recorder_spins(ros_context, ros_executor, spin_until, tmp_path):
    """With a discovery period of a minute, the topics are subscribed at the first spin,
    all of them named in one log line."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64, String

    source = Node("source", context=ros_context)
    source.create_publisher(Float64, "/motor_torque", 10)
    source.create_publisher(String, "/robot_description", 10)
    ros_executor.add_node(source)
    # the recorder's graph sees the source's topics first (discovery between participants)
    assert spin_until(
        ros_executor,
        lambda: {"/motor_torque", "/robot_description"} <= {n for n, _ in source.get_topic_names_and_types()},
        timeout=10,
    )
    from ucika_ros.nodes.recorder import Recorder

    logger = _Logger()
    lines = []
    logger.info = lambda text, **kw: lines.append(text)

    class Logged(Recorder):
        def get_logger(self):
            return logger

    rec = Logged(
        context=ros_context,
        parameter_overrides=[
            Parameter("output", value=str(tmp_path / "first")),
            Parameter("topics", value=["/motor_torque", "/robot_description"]),
            Parameter("parameters_from", value=""),
            Parameter("discovery_period", value=60.0),
        ],
    )
    try:
        ros_executor.add_node(rec)
        assert spin_until(ros_executor, lambda: len(rec.subs) == 2, timeout=10)
        looks = [line for line in lines if line.startswith("recording ")]
        assert len(looks) == 1 and "'/motor_torque'" in looks[0] and "'/robot_description'" in looks[0]
    finally:
        ros_executor.remove_node(rec)
        rec.destroy_node()


def test_tf_of_random_state_messages_is_the_field_by_field_derivation(ros_context, tmp_path):
    """Random odom and joint_states (any frames, stamps, positions; joints in any order,
    extra ones) through the recorder and through the per-message path give the same bag."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from ucika_ros.bridge.tf import urdf_joints
    from ucika_ros.bridge.urdf import robot_description
    from ucika_ros.model.parameters import Parameters
    from ucika_ros.nodes.recorder import Recorder

    names = [j.name for j in urdf_joints(robot_description(Parameters.defaults())) if j.kind != "fixed"]
    rng = random.Random(21)
    groups = []
    for fish in ("", "fish1/", "fish2/"):
        ns = "/" + fish.rstrip("/") if fish else ""
        group = []
        for k in range(150):
            stamp = rng.randrange(0, 2**31 * 10**9, 1000)
            if k % 2:
                js = JointState(name=rng.sample(names, len(names)) + ["extra"] * rng.randrange(2))
                js.position = [rng.uniform(-3.5, 3.5) for _ in js.name]
                js.header.stamp.sec, js.header.stamp.nanosec = divmod(stamp, 10**9)
                js.header.frame_id = "x" * rng.randrange(5)
                topic, type_name, data = (
                    f"{ns}/joint_states",
                    "sensor_msgs/msg/JointState",
                    serialize_message(js),
                )
            else:
                odom = Odometry(child_frame_id=fish + "base_link")
                odom.header.frame_id = fish + "odom"
                odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(stamp, 10**9)
                p, q = odom.pose.pose.position, odom.pose.pose.orientation
                p.x, p.y, q.z, q.w = (rng.uniform(-50, 50) for _ in range(4))
                topic, type_name, data = f"{ns}/odom", "nav_msgs/msg/Odometry", serialize_message(odom)
            group.append((topic, type_name, data, stamp, stamp + rng.randrange(1, 10**6)))
            if rng.random() < 0.3:
                groups.append(group)
                group = []
        groups.append(group)
    calls = [g for g in groups if g]
    bulk = _replay(ros_context, Recorder, tmp_path / "bulk" / "random", calls, batched=True)
    one = _replay(ros_context, _reference_recorder_class(), tmp_path / "one" / "random", calls, batched=False)
    records = _records(bulk)
    assert sum(1 for topic, *_ in records if topic == "/tf") == sum(len(g) for g in calls)
    assert bulk.read_bytes() == one.read_bytes()
