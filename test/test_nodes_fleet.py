"""Many fish in one world (nodes/fleet.py): each fish its namespace, relative topics, driver
and frames, one /clock; two fish with different commands swim as each would alone, and a
world of node processes shuts down within seconds."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from ucika_ros.model import load_parameters, simulate  # noqa: E402
from ucika_ros.nodes.fleet import fleet  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TORQUES = (4.5546, 2.5)  # fish1 near the profile's, fish2 faster (eq. 22: less torque, higher f)


def test_fleet_specs():
    one, two = fleet(2, spacing=1.5, first_pose=(0.5, -1.0, 0.2))
    assert (one.namespace, one.frame_prefix, one.clock_source) == ("fish1", "fish1/", True)
    assert (two.namespace, two.frame_prefix, two.clock_source) == ("fish2", "fish2/", False)
    assert two.initial_pose == (0.5, 0.5, 0.2)
    assert two.fish_sim_parameters()["follow_clock"] and not two.fish_sim_parameters()["publish_clock"]
    assert fleet(1)[0].namespace == "" and fleet(1)[0].frame_prefix == ""
    assert two.ros_args({"publish_clock": False})[:3] == ["--ros-args", "-r", "__ns:=/fish2"]
    for bad in (0, 65, 2.0, True):
        with pytest.raises(ValueError, match="--fish"):
            fleet(bad)


def test_two_fish_with_different_commands_swim_independently(ros_domain_id, tmp_path):
    from ucika_ros.bag import open_bag
    from ucika_ros.nodes.graph import run_graph

    clock_publishers = []

    def on_start(nodes, executor):
        clock_publishers.append(nodes[0].count_publishers("/clock"))

    result = run_graph(
        duration=3.0,
        fish=2,
        torques=list(TORQUES),
        timeout=120,
        domain_id=ros_domain_id,
        on_start=on_start,
        bag=tmp_path / "world",
    )
    assert clock_publishers == [1]
    params = load_parameters()
    for fish, torque, y0 in zip(result.fleet, TORQUES, (0.0, 1.0)):
        assert fish.warnings == {}  # no "ignoring tail_actuation": no cross-talk
        offline = simulate(
            params,
            duration=3.0,
            torque=torque,
            method="rkf45_fixed",
            output_rate=50.0,
            initial_pose=(0, y0, 0),
        )
        index = {round(t * 50): i for i, t in enumerate(offline.t)}
        rows = [index[round(t * 50)] for t in fish.t]
        assert len(rows) >= 140 and fish.t[-1] == pytest.approx(3.0, abs=1e-12)
        # each fish swims as it would alone, with its own command and start
        assert np.max(np.abs(fish.x - offline.x[rows])) < 1e-6
        assert np.max(np.abs(fish.y - offline.y[rows])) < 1e-6
        assert np.max(np.abs(np.angle(np.exp(1j * (fish.yaw - offline.yaw[rows]))))) < 1e-6
    one, two = result.fleet
    assert (one.namespace, two.namespace) == ("/fish1", "/fish2")
    assert abs(two.x[-1] - one.x[-1]) > 0.005  # the commands differ, so do the fish

    bag = open_bag(tmp_path / "world")
    odom1, odom2 = (list(bag.decoded(f"/fish{k}/odom")) for k in (1, 2))
    assert len(odom1) == len(odom2) == 151
    assert (odom2[0][1].header.frame_id, odom2[0][1].child_frame_id) == ("fish2/odom", "fish2/base_link")
    assert [m.log_time for m, _ in odom1] == [m.log_time for m, _ in odom2]  # one sim time
    static = {
        (t.header.frame_id, t.child_frame_id) for _, m in bag.decoded("/tf_static") for t in m.transforms
    }
    assert {("world", "fish1/odom"), ("world", "fish2/odom")} <= static
    children = {t.child_frame_id for _, m in bag.decoded("/tf") for t in m.transforms}
    assert {"fish1/base_link", "fish2/caudal_fin", "fish2/tail_link1"} <= children


def _env(ros_domain_id):
    env = dict(os.environ)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(REPO / "config" / "fastdds_loopback.xml")
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_a_world_of_processes_swims_and_shuts_down_within_seconds(
    ros_context, ros_executor, spin_until, ros_domain_id
):
    """Two fish as a launch file starts them (one process per node, fleet's arguments),
    driven from outside on their own motor_torque; SIGINT ends every process, status 0."""
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Float64

    procs = []
    for spec in fleet(2):
        for module, parameters in (
            ("fish_sim", spec.fish_sim_parameters()),
            ("motor_driver", {}),
        ):
            argv = [sys.executable, "-m", f"ucika_ros.nodes.{module}", *spec.ros_args(parameters)]
            procs.append(
                subprocess.Popen(
                    argv,
                    env=_env(ros_domain_id),
                    cwd=str(REPO),
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                )
            )
    probe = Node("probe", context=ros_context)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    torque_pubs = [probe.create_publisher(Float64, f"/fish{k}/motor_torque", latched) for k in (1, 2)]
    last: dict[int, Odometry] = {}
    for k in (1, 2):
        probe.create_subscription(Odometry, f"/fish{k}/odom", lambda m, k=k: last.__setitem__(k, m), 10)
    ros_executor.add_node(probe)
    try:
        assert spin_until(ros_executor, lambda: len(last) == 2, timeout=60), "the fish never published odom"
        for pub, torque in zip(torque_pubs, TORQUES):
            pub.publish(Float64(data=torque))

        def sim_time(k):
            return last[k].header.stamp.sec + last[k].header.stamp.nanosec * 1e-9

        start = min(sim_time(1), sim_time(2))
        assert spin_until(ros_executor, lambda: min(sim_time(1), sim_time(2)) > start + 2.0, timeout=30)
        assert probe.count_publishers("/clock") == 1
        # one world time: the follower steps to fish1's clock (a tick or so behind, more for
        # a moment while it catches up after starting late)
        assert spin_until(ros_executor, lambda: abs(sim_time(1) - sim_time(2)) < 0.1, timeout=10), (
            sim_time(1),
            sim_time(2),
        )
        assert last[2].child_frame_id == "fish2/base_link" and last[1].child_frame_id == "fish1/base_link"
        assert last[2].pose.pose.position.y == pytest.approx(1.0, abs=0.05)  # its own start, 1 m over
        assert math.hypot(last[1].pose.pose.position.x, last[1].pose.pose.position.y) < 0.5
    finally:
        ros_executor.remove_node(probe)
        probe.destroy_node()
        t0 = time.monotonic()
        for p in procs:
            p.send_signal(signal.SIGINT)
        codes, outputs = [], []
        for p in procs:
            try:
                out, _ = p.communicate(timeout=max(0.1, 15.0 - (time.monotonic() - t0)))
                codes.append(p.returncode)
                outputs.append(out.decode(errors="replace"))
            except subprocess.TimeoutExpired:
                p.kill()
                codes.append(None)
                outputs.append(p.communicate()[0].decode(errors="replace"))
        elapsed = time.monotonic() - t0
    print(f"\nshutdown of {len(procs)} processes: {elapsed:.2f} s")
    assert codes == [0] * len(procs), outputs
    assert elapsed < 15.0
    for out in outputs:
        assert "ignoring tail_actuation" not in out and "Traceback" not in out, out


def test_a_follower_steps_to_the_clock_and_restarts_when_it_goes_back(ros_context, ros_executor, spin_until):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from ucika_ros.bridge import messages
    from ucika_ros.nodes.fish_sim import FishSim

    (_, spec) = fleet(2)
    follower = FishSim(
        context=ros_context,
        namespace=spec.namespace,
        parameter_overrides=[Parameter(k, value=v) for k, v in spec.fish_sim_parameters().items()],
    )
    source = Node("clock_source", context=ros_context)
    clock = source.create_publisher(Clock, "/clock", 10)
    for n in (follower, source):
        ros_executor.add_node(n)
    try:
        assert spin_until(ros_executor, lambda: clock.get_subscription_count() > 0)
        assert source.count_publishers("/clock") == 1  # the follower publishes none
        engine = follower.engine
        for k in range(1, 26):  # the world's clock to 0.5 s
            clock.publish(messages.clock(k * 20_000_000))
            spin_until(ros_executor, lambda: False, timeout=0.01)
        assert spin_until(ros_executor, lambda: engine.t_ns == 500_000_000)
        spin_until(ros_executor, lambda: False, timeout=0.3)
        assert engine.t_ns == 500_000_000  # no further: it has no pace of its own
        assert engine.state[1] == pytest.approx(1.0)  # its own start, 1 m over
        clock.publish(messages.clock(40_000_000))  # fish1 was reset
        assert spin_until(ros_executor, lambda: engine.t_ns == 40_000_000)
    finally:
        for n in (follower, source):
            n.destroy_node()


def test_each_fish_node_uses_its_own_topics(ros_context):
    """A namespaced fish's driver and controller: every topic under the fish but the
    world's (/clock, /diagnostics, /tf)."""
    from ucika_ros.nodes.heading_controller import HeadingController
    from ucika_ros.nodes.motor_driver import MotorDriver

    nodes = [
        MotorDriver(context=ros_context, namespace="fish2"),
        HeadingController(context=ros_context, namespace="fish2"),
    ]
    try:
        for node in nodes:
            topics = [
                name for name, _ in node.get_publisher_names_and_types_by_node(node.get_name(), "/fish2")
            ]
            topics += [
                name for name, _ in node.get_subscriber_names_and_types_by_node(node.get_name(), "/fish2")
            ]
            own = [t for t in topics if t not in ("/clock", "/diagnostics", "/rosout", "/parameter_events")]
            assert own and all(t.startswith("/fish2/") for t in own), topics
        assert "/fish2/motor_torque" in [
            n for n, _ in nodes[0].get_subscriber_names_and_types_by_node("motor_driver", "/fish2")
        ]
    finally:
        for node in nodes:
            node.destroy_node()
