"""A motor_driver started while fish_sim waits continues the tail's motion: theta1 does not jump."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from ucika_ros.bridge import messages  # noqa: E402
from ucika_ros.nodes.fish_sim import FishSim  # noqa: E402
from ucika_ros.nodes.motor_driver import MotorDriver  # noqa: E402

NS = 1_000_000_000
NO_RAMP = [Parameter("scenario.ramp_time", value=0.0)]


def test_restarted_driver_continues_theta1_without_a_jump(ros_context, ros_executor, spin_until):
    sim = FishSim(
        context=ros_context,
        parameter_overrides=[
            Parameter("real_time_factor", value=0.0),
            Parameter("wait_for_actuation", value=True),
        ],
    )
    op = Node("operator", context=ros_context)
    torque = op.create_publisher(
        Float64, "/motor_torque", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    )
    # 1 Hz, re-sent as a commanding node would (the driver's subscription is volatile)
    op.create_timer(0.2, lambda: torque.publish(Float64(data=4.554644808743169)))
    joints: list[tuple[int, float]] = []
    op.create_subscription(
        JointState,
        "joint_states",
        lambda m: joints.append((messages.stamp_to_ns(m.header.stamp), m.position[0])),
        1000,
    )
    # full amplitude from the start (a driver restarted during the soft start reads the
    # measured angle as a full stroke: docs/nodes.md)
    driver = MotorDriver(context=ros_context, parameter_overrides=NO_RAMP)
    for node in (sim, op, driver):
        ros_executor.add_node(node)
    new = None
    try:
        assert spin_until(ros_executor, lambda: sim.engine.t_ns >= 1 * NS, timeout=15)
        driver.destroy_node()
        assert spin_until(ros_executor, lambda: sim.engine.waiting, timeout=10)
        spin_until(ros_executor, lambda: False, timeout=0.5)
        t_wait = sim.engine.t_ns
        new = MotorDriver(context=ros_context, parameter_overrides=NO_RAMP)
        ros_executor.add_node(new)
        assert spin_until(ros_executor, lambda: sim.engine.t_ns >= t_wait + NS // 2, timeout=10)
        assert sim.engine.failure is None
        # The new driver's phase equals the old one's at its first point (phase 2 pi f t).
        start, phase, omega = new.phase.segments[0]  # start in s of sim time
        assert start >= t_wait * 1e-9
        assert math.sin(phase) == pytest.approx(math.sin(omega * start), abs=1e-9)
        # theta1 seen on joint_states: no step larger than the motion allows between ticks.
        amplitude, rate_bound = math.pi / 24, math.pi / 24 * omega
        joints.sort()
        steps = [abs(b - a) for (ta, a), (tb, b) in zip(joints, joints[1:]) if tb > ta]
        period = joints[1][0] - joints[0][0]
        assert max(steps) <= 1.05 * rate_bound * period * 1e-9
        assert max(abs(v) for _, v in joints) <= amplitude + 1e-12
    finally:
        if new is not None:
            new.destroy_node()
        sim.destroy_node()
        op.destroy_node()
