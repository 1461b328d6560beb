"""``ucika simulate``: an offline run written as the live graph records it."""

from __future__ import annotations

import importlib
import importlib.util
import math

import numpy as np
import pytest

from ucika_ros.bag import open_bag
from ucika_ros.cli.main import main

pytestmark = pytest.mark.ros  # the messages are built with the rclpy message classes

EXPECTED_TYPES = {
    "/odom": "nav_msgs/msg/Odometry",
    "/pose": "geometry_msgs/msg/PoseStamped",
    "/twist": "geometry_msgs/msg/TwistStamped",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/fin_angle": "sensor_msgs/msg/JointState",
    "/markers": "visualization_msgs/msg/MarkerArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/motor_torque": "std_msgs/msg/Float64",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
}


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "run"
    assert main(["simulate", "--duration", "3", "--rate", "20", "--bag", str(path), "--no-progress"]) == 0
    return path


def rclpy_class(type_name):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def test_topics_and_types_follow_the_contract(sim_bag):
    bag = open_bag(sim_bag)
    assert {t.name: t.type for t in bag.topics.values()} == EXPECTED_TYPES
    counts = {t.name: t.message_count for t in bag.topics.values()}
    for topic in ("/odom", "/pose", "/twist", "/joint_states", "/fin_angle", "/markers", "/clock", "/tf"):
        assert counts[topic] == 61  # 0 .. 3 s at 20 Hz
    assert counts["/tf_static"] == counts["/robot_description"] == 1
    assert counts["/diagnostics"] == 4 and counts["/motor_torque"] == 1
    assert bag.parameters["scenario.torque"] == pytest.approx(4.554644808743169)


def test_stamps_frames_and_values(sim_bag):
    from ucika_ros.model import load_parameters, simulate

    result = simulate(load_parameters(), duration=3.0, output_rate=20.0)
    bag = open_bag(sim_bag)
    odom = list(bag.decoded("/odom"))
    assert len(odom) == len(result.t)
    for i, (raw, msg) in enumerate(odom):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert stamp == raw.log_time == raw.publish_time == round(result.t[i] * 1e9)
        assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
        assert msg.pose.pose.position.x == pytest.approx(result.x[i], abs=1e-12)
        assert msg.pose.pose.position.y == pytest.approx(result.y[i], abs=1e-12)
        yaw = 2.0 * math.atan2(msg.pose.pose.orientation.z, msg.pose.pose.orientation.w)
        assert math.remainder(yaw - result.yaw[i], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert msg.twist.twist.linear.x == pytest.approx(result.surge[i], abs=1e-12)
    fins = [m.position[0] for _, m in bag.decoded("/fin_angle")]
    assert np.allclose(fins, result.fin_angle, atol=1e-12)
    names = next(bag.decoded("/joint_states"))[1].name
    assert list(names) == ["tail_link1_joint", "tail_link3_joint", "caudal_fin_joint"]
    clock = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in bag.decoded("/clock")]
    assert np.allclose(clock, result.t)


def test_bytes_are_exact_cdr_that_rclpy_reads_back(sim_bag):
    from rclpy.serialization import deserialize_message, serialize_message

    bag = open_bag(sim_bag)
    seen = set()
    for raw in bag.messages():
        if raw.topic in seen:
            continue
        seen.add(raw.topic)
        if raw.type == "tf2_msgs/msg/TFMessage" and importlib.util.find_spec("tf2_msgs") is None:
            continue  # (not on PyPI: test_bag_tf_readers.py reads it with rosbags and mcap_ros2)
        msg = deserialize_message(raw.data, rclpy_class(raw.type))
        again = deserialize_message(serialize_message(msg), rclpy_class(raw.type))
        assert msg == again
    assert seen == set(EXPECTED_TYPES)


def test_rosbags_reads_every_message(sim_bag):
    pytest.importorskip("rosbags", reason="rosbags (the test extra) is the independent reader")
    from rosbags.highlevel import AnyReader

    with AnyReader([sim_bag]) as reader:
        n = sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype))
    assert n == open_bag(sim_bag).message_count


def test_same_run_same_bytes(sim_bag, tmp_path):
    again = tmp_path / "run"
    assert main(["simulate", "--duration", "3", "--rate", "20", "--bag", str(again), "--no-progress"]) == 0
    assert (again / "run_0.mcap").read_bytes() == (sim_bag / "run_0.mcap").read_bytes()
    assert (again / "metadata.yaml").read_text() == (sim_bag / "metadata.yaml").read_text()


def test_torque_schedule_and_params(tmp_path):
    schedule = tmp_path / "torque.csv"
    schedule.write_text("time,torque\n0,4.5\n1.0,3.0\n")
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    body:\n      mass: 4.5\n")
    bag_dir = tmp_path / "sched"
    assert (
        main(
            [
                "simulate",
                "--duration",
                "2",
                "--rate",
                "10",
                "--torque-schedule",
                str(schedule),
                "--params",
                str(params),
                "--bag",
                str(bag_dir),
                "--no-markers",
                "--no-clock",
                "--no-progress",
            ]
        )
        == 0
    )
    bag = open_bag(bag_dir)
    assert "/markers" not in bag.topics and "/clock" not in bag.topics
    torques = [(raw.log_time, m.data) for raw, m in bag.decoded("/motor_torque")]
    assert torques == [(0, 4.5), (1_000_000_000, 3.0)]
    assert bag.parameters["body.mass"] == 4.5


def test_bad_inputs_are_one_line(tmp_path, capsys, sim_bag):
    cases = [
        (["simulate", "--bag", str(sim_bag), "--duration", "1"], "already exists"),
        (
            ["simulate", "--bag", str(tmp_path / "a"), "--torque-schedule", str(tmp_path / "none.csv")],
            "none.csv",
        ),
        (["simulate", "--bag", str(tmp_path / "b"), "--params", str(tmp_path / "none.yaml")], "none.yaml"),
        (["simulate", "--bag", str(tmp_path / "c"), "--duration", "-1"], "duration"),
        (["simulate", "--bag", str(tmp_path / "d"), "--rate", "0"], "rate"),
    ]
    for argv, fragment in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert err.startswith("ucika simulate: error: ") and fragment in err
