"""heading_controller: odom -> tail_bias and /motor_torque, to hold a heading or reach a waypoint.

The example of driving the simulated fish from another node, the way a user's controller
would: it reads only ``odom`` (nav_msgs/Odometry, REP-105 ``odom`` frame) and commands only
what motor_driver takes, the tail bias (``tail_bias``, std_msgs/Float64, rad) and the motor
torque (``/motor_torque``, std_msgs/Float64, N m, from the tail-beat ``frequency`` by eq. 22).

Control law, every ``control_period`` of odom time (the messages' stamps: sim time):

    e    = wrap(desired heading - yaw)                                  [rad]
    I    = clamp(I + integral_gain * e * dt, +-max_bias)                  [rad]
    bias = clamp(-gain * e - I + damping * yaw_rate, +-max_bias)

The integral I takes up a steady yaw offset (a fish with an asymmetric tail, or one that
drifts at zero bias); it is frozen while the bias is saturated and the error would drive
it further (anti-windup), and it is reset with a new goal. ``max_bias`` (0.12 rad by
default) keeps the command where more bias still turns faster: on the calibrated profile
the steady turn rate peaks between 0.1 and 0.2 rad of bias and falls beyond it
(docs/steering.md), so a larger bias would only slow the turn and the fish.
``control_period`` is one tail beat at 1 Hz (1 s) and ``damping`` is 0 by default: the
beat swings the yaw and yaw rate, and a command updated faster than a beat (or fed the
rate) follows that swing, so the bias chatters; a tail bias swept back and forth at the
bias rate limit costs thrust, and with the tail strips it made the fish swim backwards.

The minus: a positive tail bias turns the fish clockwise (docs/steering.md), so a heading
to the left (e > 0) needs a negative bias. Yaw and yaw rate are low-pass filtered over
``filter_time`` first: the tail beat swings the body's yaw at the beat frequency, and the
controller should steer the mean heading, not chase the swing. ``mode`` ``waypoint`` aims
at (``goal_x``, ``goal_y``) in the odom frame (also set by a geometry_msgs/PoseStamped on
``goal_pose``, RViz's "2D Goal Pose"); within ``arrival_radius`` it stops the tail
(frequency 0: the motor's stall torque) and centres it. ``mode`` ``heading`` holds
``heading`` [rad] (REP-103: 0 along odom's x, positive anticlockwise).
"""

from __future__ import annotations

import math

import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from std_msgs.msg import Float64

from ucika_ros.bridge.ros_parameters import (
    declare_model_parameters,
    model_declarations,
    node_descriptor,
    parameters_from_node,
)
from ucika_ros.engine import NS_PER_S
from ucika_ros.model.motor import MotorCurve
from ucika_ros.nodes.runner import run_node

__all__ = ["HeadingController", "main"]

MOTOR_PARAMETERS = ("motor.curve_slope", "motor.curve_intercept")
MODES = ("waypoint", "heading")

#: (name, default, descriptor) of the controller's parameters.
NODE_PARAMETERS = (
    (
        "mode",
        "waypoint",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="'waypoint': steer to (goal_x, goal_y); 'heading': hold heading",
            additional_constraints="one of: waypoint, heading",
        ),
    ),
    ("goal_x", 5.0, node_descriptor("waypoint x in the odom frame [m]", -1.0e4, 1.0e4)),
    ("goal_y", 2.0, node_descriptor("waypoint y in the odom frame [m]", -1.0e4, 1.0e4)),
    ("heading", 0.0, node_descriptor("heading to hold in 'heading' mode [rad] (REP-103)", -math.pi, math.pi)),
    ("frequency", 1.0, node_descriptor("tail-beat frequency while swimming [Hz] (eq. 22)", 0.0, 100.0)),
    (
        "arrival_radius",
        0.1,
        node_descriptor("distance to the waypoint at which the tail stops [m]", 0.0, 100.0),
    ),
    ("gain", 1.0, node_descriptor("tail bias per heading error [rad/rad]", 0.0, 100.0)),
    (
        "integral_gain",
        0.01,
        node_descriptor("tail bias per integrated heading error [rad/(rad s)]", 0.0, 100.0),
    ),
    ("damping", 0.0, node_descriptor("tail bias per yaw rate [rad/(rad/s)]", 0.0, 100.0)),
    (
        "max_bias",
        0.12,
        node_descriptor(
            "largest tail bias commanded [rad] (motor_driver clamps to the linkage's range too)", 0.0, 1.5
        ),
    ),
    (
        "filter_time",
        1.0,
        node_descriptor("time constant of the yaw low-pass [s] (about one tail beat)", 0.0, 100.0),
    ),
    ("control_period", 1.0, node_descriptor("odom time between commands [s]", 0.001, 10.0)),
)


def wrap(angle: float) -> float:
    """angle in [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def yaw_of(q) -> float:
    """Yaw [rad] of a quaternion (z-up, REP-103), from its full rotation."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class HeadingController(Node):
    """Heading or waypoint following on odom, commanding tail_bias and /motor_torque."""

    def __init__(self, node_name: str = "heading_controller", **kwargs):
        super().__init__(node_name, **kwargs)
        declare_model_parameters(self, MOTOR_PARAMETERS, read_only=MOTOR_PARAMETERS)
        self.curve = MotorCurve.from_parameters(parameters_from_node(self, MOTOR_PARAMETERS))
        self.declare_parameters("", NODE_PARAMETERS)
        self.add_on_set_parameters_callback(self._check_parameters)
        self._check_parameters([self.get_parameter(name) for name, _, _ in NODE_PARAMETERS], startup=True)

        self.bias_pub = self.create_publisher(Float64, "tail_bias", 10)
        self.torque_pub = self.create_publisher(Float64, "motor_torque", 10)
        self.create_subscription(Odometry, "odom", self.on_odom, 10)
        self.create_subscription(PoseStamped, "goal_pose", self.on_goal, 10)

        self.last_command_ns: int | None = None
        self.torque: float | None = None  # the last torque sent [N m]
        self.bias = 0.0  # the last bias sent [rad]
        self.integral = 0.0  # the integral term I [rad]
        self.arrived = False
        self.odom_frame: str | None = None
        # low-pass filtered heading (as a unit vector, so it never wraps) and yaw rate
        self._filtered: tuple[int, float, float, float] | None = None  # (stamp ns, cos, sin, rate)
        self.closest = math.inf  # closest approach to the current waypoint [m]
        # fish_sim may wait for the tail's first trajectory before it publishes odom: until
        # odom comes, offer the torque every half second of wall time (a torque the driver
        # already has changes nothing; one published before it subscribed is lost).
        self._start_timer = self.create_timer(0.5, self._start_swimming, clock=rclpy.clock.Clock())
        self._start_swimming()

    # ---------------------------------------------------------------- parameters
    def _check_parameters(self, params, startup: bool = False) -> SetParametersResult:
        for p in params:
            if p.name == "mode" and p.value not in MODES:
                reason = f"mode {p.value!r}: allowed: {', '.join(MODES)}"
                if startup:
                    from ucika_ros.model.parameters import ParameterError

                    raise ParameterError(reason)
                return SetParametersResult(successful=False, reason=reason)
            if isinstance(p.value, float) and not math.isfinite(p.value):
                return SetParametersResult(successful=False, reason=f"{p.name} = {p.value!r}: not finite")
            if p.name in ("goal_x", "goal_y", "mode", "heading"):
                self.arrived = False  # a new goal: swim again
                self.closest = math.inf
                self.integral = 0.0
        return SetParametersResult(successful=True)

    def value(self, name: str):
        return self.get_parameter(name).value

    def startup_info(self) -> str:
        if self.value("mode") == "waypoint":
            goal = f"waypoint ({self.value('goal_x'):g}, {self.value('goal_y'):g}) m"
        else:
            goal = f"heading {self.value('heading'):g} rad"
        return f"{goal} at {self.value('frequency'):g} Hz, tail bias up to {self.value('max_bias'):g} rad"

    # ---------------------------------------------------------------- callbacks
    def on_goal(self, msg: PoseStamped) -> None:
        """A waypoint from RViz or another node (its position; the odom frame)."""
        x, y = float(msg.pose.position.x), float(msg.pose.position.y)
        frame = msg.header.frame_id
        if not (math.isfinite(x) and math.isfinite(y)):
            self.get_logger().warning(f"ignoring goal_pose ({x!r}, {y!r}): not finite")
            return
        if frame and self.odom_frame is not None and frame != self.odom_frame:
            self.get_logger().warning(
                f"ignoring goal_pose in frame '{frame}': goals are in '{self.odom_frame}'"
            )
            return
        from rclpy.parameter import Parameter

        self.set_parameters(
            [
                Parameter("mode", value="waypoint"),
                Parameter("goal_x", value=min(max(x, -1.0e4), 1.0e4)),
                Parameter("goal_y", value=min(max(y, -1.0e4), 1.0e4)),
            ]
        )

    def on_odom(self, msg: Odometry) -> None:
        stamp = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec
        x, y = msg.pose.pose.position.x, msg.pose.pose.position.y
        yaw, rate = yaw_of(msg.pose.pose.orientation), msg.twist.twist.angular.z
        if not all(math.isfinite(v) for v in (x, y, yaw, rate)):
            return  # fish_sim never publishes one; a stray publisher might
        self.odom_frame = msg.header.frame_id or self.odom_frame
        self._filter(stamp, yaw, rate)
        if self.value("mode") == "waypoint":
            dx, dy = self.value("goal_x") - x, self.value("goal_y") - y
            distance = math.hypot(dx, dy)
            self.closest = min(self.closest, distance)
            if not self.arrived and distance <= self.value("arrival_radius"):
                self.arrived = True
                self.get_logger().info(f"waypoint reached: {distance:.3f} m from it; stopping the tail")
                self._command(stamp, 0.0, 0.0, force=True)
                return
            if self.arrived:
                return
            desired = math.atan2(dy, dx)
        else:
            desired = self.value("heading")
        if (
            self.last_command_ns is not None
            and stamp - self.last_command_ns < self.value("control_period") * 1e9
        ):
            return
        _, c, s, rate_f = self._filtered
        error = wrap(desired - math.atan2(s, c))
        dt = 0.0 if self.last_command_ns is None else (stamp - self.last_command_ns) * 1e-9
        self._command(stamp, self._bias(error, rate_f, dt), self.value("frequency"))

    # ---------------------------------------------------------------- helpers
    def _bias(self, error: float, rate: float, dt: float) -> float:
        """The PI-D law of the module docstring [rad], updating the integral over dt [s]."""
        limit = self.value("max_bias")
        unclamped = -self.value("gain") * error - self.integral + self.value("damping") * rate
        bias = min(max(unclamped, -limit), limit)
        # anti-windup: integrate unless saturated with the error pushing further the same way
        # (a positive error asks for a more negative bias)
        saturated = (bias <= -limit and error > 0.0) or (bias >= limit and error < 0.0)
        if not saturated:
            step = self.value("integral_gain") * error * dt
            self.integral = min(max(self.integral + step, -limit), limit)
        return bias

    def _start_swimming(self) -> None:
        if self._filtered is not None:  # odom is in: on_odom commands from now on
            self.destroy_timer(self._start_timer)
            return
        if self.torque_pub.get_subscription_count() > 0:
            frequency = 0.0 if self.arrived else self.value("frequency")
            self.torque_pub.publish(
                Float64(data=self.curve.torque_for_frequency(min(frequency, self.curve.intercept)))
            )

    def _filter(self, stamp: int, yaw: float, rate: float) -> None:
        """First-order low-pass of the heading (unit vector) and yaw rate over filter_time."""
        if self._filtered is None or stamp <= self._filtered[0]:
            self._filtered = (stamp, math.cos(yaw), math.sin(yaw), rate)
            return
        t0, c, s, r = self._filtered
        tau = self.value("filter_time")
        a = 1.0 if tau <= 0.0 else 1.0 - math.exp(-(stamp - t0) * 1e-9 / tau)
        c, s, r = c + a * (math.cos(yaw) - c), s + a * (math.sin(yaw) - s), r + a * (rate - r)
        self._filtered = (stamp, c, s, r)

    def _command(self, stamp: int, bias: float, frequency: float, force: bool = False) -> None:
        self.last_command_ns = stamp
        torque = self.curve.torque_for_frequency(min(frequency, self.curve.intercept))
        if force or torque != self.torque:  # the driver ignores a repeated torque anyway
            self.torque = torque
            self.torque_pub.publish(Float64(data=torque))
        if force or bias != self.bias:
            self.bias = bias
            self.bias_pub.publish(Float64(data=bias))


def parameter_declarations() -> list:
    """Every parameter heading_controller declares, as ``--help`` lists them."""
    return model_declarations(MOTOR_PARAMETERS, read_only=MOTOR_PARAMETERS) + list(NODE_PARAMETERS)


def main(args=None) -> int:
    return run_node(
        "heading_controller",
        HeadingController,
        args,
        declarations=parameter_declarations,
        summary=__doc__.split("\n\n")[0],
    )


if __name__ == "__main__":
    raise SystemExit(main())
