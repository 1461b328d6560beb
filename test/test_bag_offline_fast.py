"""Offline bags from the run's arrays (bag/offline.py, bag/cdr.py): the bytes the per-message
path through rclpy gave, read back by rosbags and mcap_ros2, without rclpy."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ucika_ros.bag import open_bag
from ucika_ros.bag.offline import write_sim_result
from ucika_ros.model import FishModel, load_parameters, simulate
from ucika_ros.model.tick_arrays import tail_points_array


def reference_bag(result, bag_dir, markers=True, publish_clock=True):
    """The bag as write_sim_result wrote it before (commit f4c3988): a message object per
    topic and tick (bridge.messages.sim_messages), serialised by rclpy, decoded and encoded
    again by mcap_ros2 from the stored definition (exact length, zero padding). One change:
    the power window is given Python floats (given numpy's, it wrote /diagnostics values as
    'np.float64(0.1)', which the new writer no longer does). Since then /diagnostics carry
    the fin monitor's values and warning, fed every tick as fish_sim's engine feeds it."""
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from ucika_ros.bag.offline import message_type_name
    from ucika_ros.bag.typedefs import type_info
    from ucika_ros.bag.writer import BagWriter
    from ucika_ros.bridge import messages as rosmsg
    from ucika_ros.bridge.power_window import PowerWindow
    from ucika_ros.model.power import POWER_FIELDS, PowerSample

    codecs = {}

    def canonical(type_name, msg):
        if type_name not in codecs:
            definition = type_info(type_name).definition
            codecs[type_name] = (
                generate_dynamic(type_name, definition)[type_name],
                serialize_dynamic(type_name, definition)[type_name],
            )
        decode, encode = codecs[type_name]
        return encode(decode(serialize_message(msg)))

    params = result.params
    model = FishModel(params)
    n = len(result.t)
    writer = BagWriter(
        bag_dir,
        parameters=params,
        custom_data={"ucika_ros.source": "ucika simulate (offline, no DDS)", "ucika_ros.samples": str(n)},
    )
    types = {}
    # the robot model at the start, /tf at every tick (bridge/tf.py's dicts, encoded by
    # mcap_ros2: tf2_msgs need not be installed)
    from ucika_ros.bag.codec import encode
    from ucika_ros.bag.writer import QosProfile
    from ucika_ros.bridge.tf import (
        TF_QOS,
        TF_STATIC_QOS,
        odom_transform,
        static_transforms,
        transforms,
        urdf_joints,
    )
    from ucika_ros.bridge.urdf import ROBOT_DESCRIPTION_QOS, robot_description, robot_description_record

    tf_type = "tf2_msgs/msg/TFMessage"
    joints = urdf_joints(robot_description(params))
    topic, type_name, data = robot_description_record(params)
    writer.add_topic(topic, type_name, QosProfile(**ROBOT_DESCRIPTION_QOS))
    writer.write(topic, type_name, data, 0, 0)
    writer.add_topic("/tf_static", tf_type, QosProfile(**TF_STATIC_QOS))
    writer.write("/tf_static", tf_type, encode(tf_type, {"transforms": static_transforms(joints, 0)}), 0, 0)
    writer.add_topic("/tf", tf_type, QosProfile(**TF_QOS))

    def put(topic, msg, t_ns):
        name = topic if topic.startswith("/") else "/" + topic
        type_name = types.setdefault(name, message_type_name(msg))
        writer.write(name, type_name, canonical(type_name, msg), t_ns, t_ns)

    last_torque, next_diag = None, 0.0
    window = PowerWindow(10.0, params["body.mass"])
    from ucika_ros.engine.fin_validity import ReducedFrequencyMonitor

    fin = ReducedFrequencyMonitor.from_parameters(params)  # fed as fish_sim's engine feeds it
    power = result.power
    for i in range(n):
        t = float(result.t[i])
        t_ns = int(round(t * 1_000_000_000))
        state = result.states[i]
        sample = result.actuation(i)
        torque = float(result.torque[i])
        if last_torque is None or torque != last_torque:
            put("/motor_torque", Float64(data=torque), t_ns)
            last_torque = torque
        kin = model.kinematics(state, sample)
        window.add(
            t,
            float(state[0]),
            float(state[1]),
            float(state[2]),
            PowerSample(*(float(getattr(power, k)[i]) for k in POWER_FIELDS)),
        )
        fin.add(t, float(sample[1]), float(state[0]), float(state[1]))
        for topic, msg in rosmsg.sim_messages(t_ns, state, kin, sample, publish_clock=publish_clock):
            if topic == "markers" and not markers:
                continue
            put(topic, msg, t_ns)
            if topic == "joint_states":  # robot_state_publisher's input
                positions = dict(zip(msg.name, msg.position))
        tf = [odom_transform(t_ns, float(state[0]), float(state[1]), float(state[2]))]
        tf += transforms(joints, positions, t_ns)
        writer.write("/tf", tf_type, encode(tf_type, {"transforms": tf}), t_ns, t_ns)
        if t + 1e-12 >= next_diag:
            values = {
                "sim_time": f"{t:.3f}",
                "mode": "offline",
                "commanded_tail_beat_frequency": float(result.frequency[i]),
                "torque": torque,
                "integrator_steps": int(result.steps),
                "profile": params.profile or "none",
                **fin.values(),
                **window.values(),
            }
            warning = fin.message()
            diag = rosmsg.diagnostics(
                t_ns,
                name="fish_sim: simulation",
                level="WARN" if warning else "OK",
                message="offline run (ucika simulate)" + (f"; {warning}" if warning else ""),
                values=values,
            )
            put("/diagnostics", diag, t_ns)
            next_diag += 1.0
    writer.close()
    return writer


@pytest.fixture(scope="module")
def run():
    from ucika_ros.model import TorqueSchedule

    params = load_parameters()
    # a torque change mid-run: /motor_torque is written at the start and at the change
    schedule = TorqueSchedule([0.0, 1.5], [params["scenario.torque"], 0.8 * params["scenario.torque"]])
    return simulate(params, duration=3.0, torque=schedule, output_rate=50.0)


def test_tail_points_array_is_bitwise_kinematics(run):
    model = FishModel(run.params)
    arrays = tail_points_array(
        run.x, run.y, run.yaw, run.fin_angle, run.theta1, run.theta3, model.coefficients[:4]
    )
    for i in range(len(run.t)):
        kin = model.kinematics(run.states[i], run.actuation(i))
        expected = [v for name in "OCFG" for v in kin.points[name]]
        assert arrays[i].tolist() == expected, i


@pytest.mark.ros
@pytest.mark.parametrize("markers,clock", [(True, True), (False, False)])
def test_same_bytes_as_the_message_objects(run, tmp_path, markers, clock):
    # (names of one length: the files then differ only where they name themselves)
    reference = reference_bag(run, tmp_path / "old", markers=markers, publish_clock=clock)
    fast = write_sim_result(run, tmp_path / "new", markers=markers, publish_clock=clock)
    assert fast.message_count == reference.message_count > 8 * len(run.t) - (0 if markers else 2 * len(run.t))
    old = (tmp_path / "old" / "old_0.mcap").read_bytes()
    new = (tmp_path / "new" / "new_0.mcap").read_bytes()
    assert len(new) == len(old)
    assert new.count(b"new_0.mcap") == 2  # the rosbag2 record's copy of metadata.yaml
    assert new.replace(b"new_0.mcap", b"old_0.mcap") == old
    meta_old = (tmp_path / "old" / "metadata.yaml").read_text().replace("old_0", "new_0")
    assert (tmp_path / "new" / "metadata.yaml").read_text() == meta_old


def test_rosbags_and_mcap_ros2_decode_a_sample(run, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    write_sim_result(run, tmp_path / "b")
    rows = {}
    with AnyReader([tmp_path / "b"]) as reader:
        for connection, t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            rows.setdefault(connection.topic, []).append((t, msg))
    odom = rows["/odom"]
    assert len(odom) == len(run.t)
    i = 77
    t, msg = odom[i]
    assert t == round(run.t[i] * 1e9) == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert msg.pose.pose.position.x == run.x[i] and msg.pose.pose.position.y == run.y[i]
    assert 2 * math.atan2(msg.pose.pose.orientation.z, msg.pose.pose.orientation.w) == pytest.approx(
        run.yaw[i]
    )
    assert msg.twist.twist.linear.x == pytest.approx(run.surge[i], abs=1e-15)
    assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
    _, joints = rows["/joint_states"][i]
    assert list(joints.position) == [run.theta1[i], run.theta3[i], run.fin_angle[i]]
    assert list(joints.name) == ["tail_link1_joint", "tail_link3_joint", "caudal_fin_joint"]
    _, marks = rows["/markers"][i]
    assert [m.id for m in marks.markers] == [0, 1, 2] and len(marks.markers[1].points) == 3
    torques = [m.data for _, m in rows["/motor_torque"]]
    assert torques == [run.torque[0], run.torque[-1]]
    with open(tmp_path / "b" / "b_0.mcap", "rb") as fh:
        decoded = 0
        for _, channel, message, ros_msg in make_reader(
            fh, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages(topics=["/fin_angle", "/clock"]):
            if channel.topic == "/fin_angle":
                assert ros_msg.position[0] == run.fin_angle[decoded // 2]
            else:
                assert ros_msg.clock.sec * 10**9 + ros_msg.clock.nanosec == message.log_time
            decoded += 1
    assert decoded == 2 * len(run.t)


def test_no_rclpy_needed(tmp_path):
    """The offline writer imports neither rclpy nor any ROS message package."""
    code = textwrap.dedent(
        f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("rclpy", "std_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs"):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        from ucika_ros.model import load_parameters, simulate
        from ucika_ros.bag.offline import write_sim_result
        r = simulate(load_parameters(), duration=1.0, output_rate=20)
        w = write_sim_result(r, {str(tmp_path / "b")!r})
        print(w.message_count)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    # 8 topics per tick (with /tf), torque, 2 diagnostics, /robot_description, /tf_static
    assert int(out.stdout.split()[-1]) == 21 * 8 + 1 + 2 + 2
    assert open_bag(tmp_path / "b").message_count == int(out.stdout.split()[-1])


def test_non_finite_sample_keeps_what_came_before(run, tmp_path):
    from ucika_ros.bag.errors import BagError

    broken = type(run)(**{**run.__dict__})
    broken.x = run.x.copy()
    broken.x[10] = np.nan
    with pytest.raises(BagError, match="non-finite value .*holds the samples before it"):
        write_sim_result(broken, tmp_path / "b")
    bag = open_bag(tmp_path / "b")
    assert bag.topics["/odom"].message_count == 10
