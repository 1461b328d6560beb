"""The recorder as a process (as `ros2 run ucika_ros recorder` starts it): SIGINT and SIGTERM
close the bag properly, with summary, index and metadata.yaml, and nothing published is lost."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from ucika_ros.bag import open_bag

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_recorder_closes_the_bag_on_signal(sig, repo_root, tmp_path, ros_context, ros_executor, spin_until):
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    bag_dir = tmp_path / "signalled"
    env = dict(os.environ)  # the conftest's loopback DDS profile and domain id
    env["PYTHONPATH"] = str(repo_root) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ucika_ros.nodes.recorder", "--ros-args",
         "-p", f"output:={bag_dir}", "-p", "topics:=[/motor_torque]", "-p", "parameters_from:=''"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        source = Node("torque_source", context=ros_context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        pub = source.create_publisher(Float64, "/motor_torque", qos)
        ros_executor.add_node(source)
        assert spin_until(ros_executor, lambda: pub.get_subscription_count() > 0, timeout=20), \
            "the recorder never subscribed"
        sent = [0.01 * i for i in range(300)]
        for value in sent:
            pub.publish(Float64(data=value))
            ros_executor.spin_once(timeout_sec=0.0)
        time.sleep(1.0)  # let the last messages reach the recorder
        assert proc.poll() is None, proc.communicate()[1]
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    assert (bag_dir / "metadata.yaml").is_file()
    bag = open_bag(bag_dir)
    assert bag.metadata is not None and not bag.notes, bag.notes   # complete: no recovery needed
    got = [m.data for _, m in bag.decoded("/motor_torque")]
    assert got == sent
