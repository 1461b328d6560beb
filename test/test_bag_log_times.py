"""Recorder log times: header stamps in sim time (an even replay), nothing before the first /clock."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from ucika_ros.bag import open_bag  # noqa: E402
from ucika_ros.bag.gaps import cdr_stamp_ns  # noqa: E402
from ucika_ros.cli.main import main  # noqa: E402

MS = 1_000_000


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("logtimes") / "run"
    assert main(["run", "--duration", "4.0", "--bag", str(path), "--no-progress"]) == 0
    return path


def test_ucika_run_odom_log_times_are_20_ms_apart(run_bag):
    odom = [m for m in open_bag(run_bag).messages("/odom")]
    times = sorted(m.log_time for m in odom)
    steps = [b - a for a, b in zip(times, times[1:])]
    assert len(odom) == 201 and len(set(times)) == 201  # 0, 0.02, ..., 4 s, each its own time
    assert min(steps) >= 19 * MS and max(steps) <= 21 * MS
    print(f"/odom log-time steps: {min(steps) / MS:.6f} .. {max(steps) / MS:.6f} ms over {len(steps)} steps")
    assert all(m.log_time == cdr_stamp_ns(m.data) for m in odom)  # the header stamps themselves
    bag = open_bag(run_bag)
    first_clock = min(m.log_time for m in bag.messages("/clock"))
    assert min(m.log_time for m in bag.messages()) >= first_clock  # nothing before the first /clock


def test_unstamped_topics_keep_receive_times_in_sim_time(run_bag):
    bag = open_bag(run_bag)
    actuation = list(bag.messages("/tail_actuation"))
    # tail_actuation's stamp is its first point's time, ahead of the clock: logged at receipt
    assert any(m.log_time < cdr_stamp_ns(m.data) for m in actuation)
    end = max(m.log_time for m in bag.messages("/odom"))
    assert all(0 <= m.log_time <= end + 100 * MS for m in bag.messages())


@pytest.mark.parametrize("mode", ["header", "receive"])
def test_receive_log_times_stay_available(mode, ros_context, ros_executor, spin_until, tmp_path):
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from ucika_ros.bridge import messages
    from ucika_ros.nodes.recorder import make_recorder

    source = Node("source", context=ros_context)
    odom = source.create_publisher(Odometry, "odom", 10)
    clock = source.create_publisher(Clock, "/clock", 10)
    rec = make_recorder(
        context=ros_context,
        output=str(tmp_path / mode),
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("parameters_from", value=""),
            Parameter("discovery_period", value=0.05),
            Parameter("log_time", value=mode),
        ],
    )
    ros_executor.add_node(source)
    ros_executor.add_node(rec)
    assert spin_until(ros_executor, lambda: {"/odom", "/clock"} <= set(rec.subs))
    clock.publish(messages.clock(2_000 * MS))
    assert spin_until(ros_executor, lambda: rec.get_clock().now().nanoseconds == 2_000 * MS)
    for k in range(3):  # stamps behind the clock, as a lagging publisher's
        msg = Odometry()
        msg.header.stamp = messages.stamp(1_000 * MS + k * 20 * MS)
        odom.publish(msg)
    assert spin_until(ros_executor, lambda: rec.writer.message_count >= 4)
    ros_executor.remove_node(rec)
    rec.destroy_node()
    source.destroy_node()
    logs = [m.log_time for m in open_bag(tmp_path / mode).messages("/odom")]
    if mode == "header":
        assert logs == [1_000 * MS, 1_020 * MS, 1_040 * MS]
    else:
        assert logs == [2_000 * MS] * 3  # receipt on the recorder's /clock, as ros2 bag record


def test_a_recorder_started_mid_run_logs_nothing_before_the_first_clock(
    ros_context, ros_executor, spin_until, tmp_path
):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, String

    from ucika_ros.bridge import messages
    from ucika_ros.nodes.recorder import make_recorder

    source = Node("source", context=ros_context)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = source.create_publisher(String, "robot_description", latched)
    torque = source.create_publisher(Float64, "/motor_torque", 10)
    clock = source.create_publisher(Clock, "/clock", 10)
    description.publish(String(data="<robot/>"))
    rec = make_recorder(
        context=ros_context,
        output=str(tmp_path / "late"),
        parameter_overrides=[
            Parameter("use_sim_time", value=True),
            Parameter("parameters_from", value=""),
            Parameter("discovery_period", value=0.05),
        ],
    )
    ros_executor.add_node(source)
    ros_executor.add_node(rec)
    assert spin_until(
        ros_executor, lambda: {"/robot_description", "/motor_torque", "/clock"} <= set(rec.subs)
    )
    torque.publish(Float64(data=4.5))
    assert spin_until(ros_executor, lambda: len(rec._early) == 2)  # held: no /clock yet
    assert rec.writer.message_count == 0
    first_clock = 13_400 * MS  # the sim has run 13.4 s before the recorder saw a clock
    for k in range(5):
        clock.publish(messages.clock(first_clock + k * 20 * MS))
        spin_until(ros_executor, lambda: False, timeout=0.05)
    assert spin_until(ros_executor, lambda: rec.writer.message_count >= 7)
    ros_executor.remove_node(rec)
    rec.destroy_node()
    source.destroy_node()
    bag = open_bag(tmp_path / "late")
    logs = {m.topic: m.log_time for m in bag.messages()}
    assert min(m.log_time for m in bag.messages()) == first_clock
    assert logs["/robot_description"] >= first_clock and logs["/motor_torque"] >= first_clock


def test_ucika_run_log_time_receive_keeps_receipt_times(tmp_path):
    path = tmp_path / "receive"
    assert (
        main(["run", "--duration", "2.0", "--bag", str(path), "--no-progress", "--log-time", "receive"]) == 0
    )
    bag = open_bag(path)
    odom = list(bag.messages("/odom"))
    assert len(odom) == 101
    # receipt on the recorder's /clock: never ahead of the stamp, and not the stamps themselves
    assert all(m.log_time >= cdr_stamp_ns(m.data) for m in odom)
    assert any(m.log_time != cdr_stamp_ns(m.data) for m in odom)
    first_clock = min(m.log_time for m in bag.messages("/clock"))
    assert min(m.log_time for m in bag.messages()) >= first_clock  # nothing before the first /clock


def test_ucika_run_refuses_an_unknown_log_time(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--duration", "1", "--log-time", "wall"])
    assert stop.value.code == 2 and "--log-time" in capsys.readouterr().err
