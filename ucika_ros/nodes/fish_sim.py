"""fish_sim: integrates the UC-Ika 1 model and publishes its state on sim time.

A ROS 2 node around ``ucika_ros.engine.SimEngine`` (the simulation: fixed step on an
integer-ns sim time, paced by ``real_time_factor`` against the steady clock, stepping only on
the actuation it holds). Every model parameter is a ROS parameter, its default from the
read-only ``profile`` (config/profiles/<name>.yaml), validated by its spec; a valid change of
a physical parameter rebuilds the model before the next step, an invalid one is refused with
the spec's reason. The node publishes odom, pose, twist, joint_states, fin_angle, markers and
/clock at ``publish_rate`` Hz of sim time, /diagnostics (status, the power budget over
``power_window`` s, ``bridge.power_window``, and the fin's reduced frequency over the last
tail beats, WARN past fin.max_reduced_frequency, ``engine.fin_validity``) every
``diagnostics_period`` wall seconds and at once when its level changes; it takes
``tail_actuation`` (see motor_driver) and serves ``~/reset`` (to ``initial_pose.*``) and
``~/pause``. Every stamp is sim time. docs/nodes.md has the contract.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ucika_ros.bridge import messages
from ucika_ros.bridge.cdr import Trajectory, joint_trajectory, trajectory_point_count
from ucika_ros.bridge.power_window import PowerWindow
from ucika_ros.bridge.ros_parameters import declare_model_parameters, make_validator, parameters_from_node
from ucika_ros.bridge.urdf import robot_description
from ucika_ros.engine import NS_PER_S, ActuationRejected, SimEngine
from ucika_ros.model.dynamics import FishModel
from ucika_ros.model.parameters import PARAMETER_SPECS, ParameterError
from ucika_ros.model.power import power_sample
from ucika_ros.nodes.fish_sim_parameters import INITIAL_POSE, NODE_PARAMETERS, parameter_declarations
from ucika_ros.nodes.runner import publisher_events, run_node
from ucika_ros.nodes.tf_broadcaster import TfBroadcaster

__all__ = ["FishSim", "main"]

# joint_states is latched (transient_local): a motor_driver started while fish_sim waits
# (no new ticks) still gets the tail's last state and continues it without a jump.
# Volatile subscribers (robot_state_publisher, rviz) are compatible with it. So is
# robot_description, as robot_state_publisher offers it.
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
# Reliable, keep_last 1000 ticks (20 s at 50 Hz): a subscriber (the recorder) that falls
# behind for a while under load still gets every tick; with rclpy's usual 10 a flood on
# /motor_torque cost it 4-5 % of them.
STATE_QOS_DEPTH = 1000
_TYPES = {
    "odom": Odometry,
    "pose": PoseStamped,
    "twist": TwistStamped,
    "joint_states": JointState,
    "fin_angle": JointState,
    "markers": MarkerArray,
    "/clock": ClockMsg,
}

_MODEL_NAMES = frozenset(s.name for s in PARAMETER_SPECS)


class FishSim(Node):
    """The simulated UC-Ika 1 as a node: a SimEngine, its topics, parameters and services.

    ``hold(ticks_published) -> bool``: back-pressure for in-process runs (nodes/graph.py):
    while it is true, as fast as possible takes no step (SimEngine).
    """

    #: Most points and bytes one tail_actuation message may hold: a bigger one is refused
    #: from its serialized bytes, before rclpy builds its Python objects.
    MAX_ACTUATION_POINTS = SimEngine.MAX_ACTUATION_POINTS
    MAX_ACTUATION_BYTES = 64 * MAX_ACTUATION_POINTS + 4096

    def __init__(self, node_name: str = "fish_sim", hold=None, **kwargs):
        super().__init__(node_name, **kwargs)
        self._warned: dict[str, float] = {}
        self._declaring = True  # the whole set is checked once, by building the model below
        self.add_on_set_parameters_callback(self._validate_parameters)
        declare_model_parameters(self)
        self.declare_parameters("", NODE_PARAMETERS)
        self.params = parameters_from_node(self)
        model = FishModel(self.params)
        self._declaring = False
        self.power = PowerWindow(float(self._value("power_window")), self.params["body.mass"])
        self.follow_clock = bool(self._value("follow_clock"))
        self.publish_clock = self._value("publish_clock") and not self.follow_clock
        self._clock_target = 0  # the followed /clock [ns]
        self.frame_prefix = str(self._value("frame_prefix"))
        self._cache = self._message_cache()
        self.engine = SimEngine(
            model,
            self._fixed_step_ns(),
            self._publish_period_ns(),
            real_time_factor=float(self._value("real_time_factor")),
            end_ns=round(self._value("end_time") * NS_PER_S),
            wait_for_actuation=bool(self._value("wait_for_actuation")),
            paused=bool(self._value("start_paused")),
            initial_pose=self.initial_pose,
            hold=hold,
            on_tick=self.publish_tick,
            on_clock=self._publish_clock,
            on_status=self.publish_diagnostics,
            on_failure=lambda text: self.get_logger().error(text),
            on_fin_validity=self._log_fin_validity,
        )

        qos, events = QoSProfile(depth=STATE_QOS_DEPTH), publisher_events()  # no QoS event handlers
        self.pubs = {
            topic: self.create_publisher(
                kind, topic, LATCHED_QOS if topic == "joint_states" else qos, event_callbacks=events
            )
            for topic, kind in _TYPES.items()
            if topic != "/clock" or self.publish_clock
        }
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10, event_callbacks=events)
        # The URDF, latched as robot_state_publisher latches it (rviz2, Foxglove read it).
        self.description_pub = self.create_publisher(
            String, "robot_description", LATCHED_QOS, event_callbacks=events
        )
        self.tf = TfBroadcaster(self, self.frame_prefix, LATCHED_QOS, events)
        self.publish_description()
        # raw: the size and the point count are checked on the CDR bytes before decoding
        self.create_subscription(
            JointTrajectory, "tail_actuation", self.on_actuation_data, QoSProfile(depth=1000), raw=True
        )
        if self.follow_clock:
            self.create_subscription(ClockMsg, "/clock", self.on_clock, QoSProfile(depth=10))
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.create_service(SetBool, "~/pause", self.on_pause)
        self.add_post_set_parameters_callback(self._apply_parameters)

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(self.engine.update_period(), self.update, clock=steady)
        self.create_timer(float(self._value("diagnostics_period")), self.publish_diagnostics, clock=steady)

    def _value(self, name: str):
        return self.get_parameter(name).value

    def startup_info(self) -> str:
        """The node's part of the startup line."""
        rtf, tf = self.engine.real_time_factor, self.tf.available
        return (
            f"publish_rate {self._value('publish_rate'):g} Hz, fixed step {self.engine.dt_ns * 1e-9:g} s, "
            f"real_time_factor {f'{rtf:g}' if rtf else '0 (as fast as possible)'}, "
            f"use_sim_time {str(self._value('use_sim_time')).lower()}, "
            + (
                "/tf and /tf_static (odom -> base_link, the URDF's joints)"
                if tf
                else "no /tf: tf2_msgs is not installed (the recorder writes /tf into bags)"
            )
            + (f", frame prefix '{self.frame_prefix}'" if self.frame_prefix else "")
            + (", following /clock" if self.follow_clock else "")
        )

    def _warn(self, key: str, text: str, period: float = 2.0) -> None:
        now = time.monotonic()
        if now - self._warned.get(key, -math.inf) >= period:
            self._warned[key] = now
            self.get_logger().warning(text)

    def _log_fin_validity(self, text: str | None) -> None:
        """The engine's fin-validity changes (engine.fin_validity): once as the fin passes
        fin.max_reduced_frequency, once as it is back within (each at most every 30 s)."""
        if text is not None:
            self._warn("fin_validity", text, period=30.0)
        elif "fin_validity" in self._warned:
            self.get_logger().info(
                "the fin's reduced frequency is back within fin.max_reduced_frequency "
                f"(or undefined) at t = {self.engine.sim_time:.3f} s",
                throttle_duration_sec=30.0,
            )

    @property
    def initial_pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) of the start and of every reset."""
        return tuple(float(self._value(f"initial_pose.{axis}")) for axis, *_ in INITIAL_POSE)

    def _fixed_step_ns(self) -> int:
        return round(self.params["integrator.fixed_step"] * NS_PER_S)

    def _publish_period_ns(self) -> int:
        return round(NS_PER_S / self._value("publish_rate"))

    def _retime(self) -> None:
        """Set the update timer's period to what the engine asks (SimEngine.update_period)."""
        # (a follower steps on each /clock; its timer only catches up after a wait)
        ns = round((SimEngine.IDLE_PERIOD if self.follow_clock else self.engine.update_period()) * NS_PER_S)
        if ns != self.timer.timer_period_ns:
            self.timer.timer_period_ns = ns
            self.timer.reset()  # the next call is due one new period from now, not the old one

    def update(self) -> None:
        try:
            if self.follow_clock:
                self.engine.follow(self._clock_target)
            else:
                self.engine.update()
        finally:
            self._retime()

    def on_clock(self, msg: ClockMsg) -> None:
        """The world's /clock (``follow_clock``): step to it; a clock that jumps back (the
        source was reset) resets this fish too."""
        t = messages.stamp_to_ns(msg.clock)
        if t < 0:
            return
        if t < self._clock_target:
            self.power.clear()
            self.engine.reset(self.initial_pose)
            self.get_logger().info(f"/clock went back to {t * 1e-9:.6f} s: reset to the initial pose")
        self._clock_target = t
        self.update()

    def _message_cache(self) -> messages.TickMessages:
        cache = messages.TickMessages.for_params(self.params, self.publish_clock, self.frame_prefix)
        if cache.fallback:  # no serialized layout (bridge/serialized.py): the objects
            self.get_logger().info(f"publishing message objects ({cache.fallback})", once=True)
        return cache

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, params):
        """Refuse what the specs refuse, and a model set that cannot be built. No side effects:
        a change takes effect in _apply_parameters, once rclpy has committed it."""

        def whole_set(changes):
            if self._declaring:
                return None
            try:
                FishModel(parameters_from_node(self, overrides=changes))
            except (ParameterError, ValueError, ArithmeticError) as err:
                return str(err)
            return None

        return make_validator(PARAMETER_SPECS, extra=whole_set)(params)

    def _apply_parameters(self, params) -> None:
        names = {p.name for p in params}
        engine = self.engine
        if names & _MODEL_NAMES:
            self.params = parameters_from_node(self)
            engine.set_model(FishModel(self.params), self._fixed_step_ns())
            self._cache = self._message_cache()
            self.power = PowerWindow(self.power.window, self.params["body.mass"])  # new physics, new window
            self.get_logger().info("model parameters changed: model rebuilt at t = %.6f s" % engine.sim_time)
            self.publish_description()
        if "real_time_factor" in names:
            engine.real_time_factor = float(self._value("real_time_factor"))
        if "end_time" in names:
            engine.end_ns = round(self._value("end_time") * NS_PER_S)
        if "publish_rate" in names:
            engine.publish_period_ns = self._publish_period_ns()
        self._retime()

    def publish_description(self) -> None:
        """robot_description: the URDF of the current lengths (bridge/urdf.py), and /tf_static
        for it (world -> odom and the URDF's fixed joints)."""
        urdf = robot_description(self.params)
        self.description_pub.publish(String(data=urdf))
        self.tf.set_description(urdf, self.engine.t_ns)

    def _publish_tf(self, t_ns: int, state, sample) -> None:
        """/tf of a tick at joint_states' angles."""
        theta3 = float(self.engine.model.tail_angles(*sample)[0])
        angles = (float(sample[0]), theta3, float(state[3]))
        self.tf.publish_state(
            t_ns, float(state[0]), float(state[1]), float(state[2]), dict(zip(messages.JOINT_NAMES, angles))
        )

    # ------------------------------------------------------------------ actuation
    def _too_big(self, points: int | None, size: int | None = None) -> bool:
        """Whether a tail_actuation of ``points`` points (None: unreadable) and ``size`` bytes
        is refused for its size (said once every 2 s)."""
        most, most_bytes = self.MAX_ACTUATION_POINTS, self.MAX_ACTUATION_BYTES
        if points is not None and points <= most and (size is None or size <= most_bytes):
            return False
        what = [f"{size} bytes"] if size is not None else []
        what += [f"{points} points"] if points is not None else []
        limit = f"{most} points" + (f" ({most_bytes} bytes)" if size is not None else "")
        self._warn("size", f"ignoring tail_actuation of {' and '.join(what)}: at most {limit} are accepted")
        return True

    def on_actuation_data(self, data: bytes) -> None:
        """tail_actuation as serialized bytes: refused when too big, else read (bridge/cdr.py)."""
        if self._too_big(trajectory_point_count(data), len(data)):
            return
        try:
            trajectory = joint_trajectory(data)
            if trajectory is None:  # not plain CDR: rclpy decodes it
                trajectory = messages.trajectory_points(deserialize_message(data, JointTrajectory))
        except Exception as err:  # noqa: BLE001 - CdrError, or rclpy's (its types vary): malformed CDR
            self._warn("cdr", f"ignoring tail_actuation that cannot be decoded ({type(err).__name__})")
            return
        self._take_actuation(trajectory)

    def on_actuation(self, msg: JointTrajectory) -> None:
        self._take_actuation(messages.trajectory_points(msg))

    def _take_actuation(self, trajectory: Trajectory) -> None:
        """A tail_actuation, from its bytes or its object: checked, then given to the engine."""
        stamp_ns, joint_names, points = trajectory
        if self._too_big(len(points)):
            return
        if joint_names != [messages.TAIL_JOINT]:
            self._warn("joints", f"ignoring tail_actuation for joints {joint_names}")
            return
        engine = self.engine
        try:
            warning = engine.add_actuation(stamp_ns, points)
        except ActuationRejected as err:
            self._warn(err.reason, str(err))
            return
        if warning:
            self.get_logger().warning(warning)
        self._retime()  # a wait may be over
        if (self.follow_clock or engine.real_time_factor == 0.0) and engine.waiting and engine.can_step():
            # As fast as possible, go on in this callback (bounded by AFAP_BUDGET, as the
            # timer's): one executor cycle per horizon of the driver less.
            self.update()

    # ------------------------------------------------------------------ publishing
    def publish_tick(self) -> None:
        """Publish every state topic at the engine's sim time (SimEngine's on_tick)."""
        engine = self.engine
        state, sample, t_ns = engine.state, engine.tick_sample, engine.t_ns  # (the tick's actuation)
        try:
            out, power = self._cache(engine.model, t_ns, state, sample)
        except (ArithmeticError, ValueError) as err:
            self.get_logger().error(f"not publishing at t = {engine.sim_time:.6f} s: {err}")
            out = [("/clock", messages.clock(t_ns))] if self.publish_clock else []
        else:
            try:  # the budget is a diagnostic: its failure never stops the state topics
                if power is None:  # theta1 beyond the tail polynomial: the exact linkage
                    power = power_sample(engine.model, state, sample)
                self.power.add(engine.sim_time, state[0], state[1], state[2], power)
            except (ArithmeticError, ValueError) as err:
                self._warn("power", f"no power budget at t = {engine.sim_time:.6f} s: {err}")
        for topic, msg in out:
            self.pubs[topic].publish(msg)
        if self.tf.available and len(out) > 1:  # the state, not the clock alone
            try:
                self._publish_tf(t_ns, state, sample)
            except (ArithmeticError, ValueError) as err:
                self._warn("tf", f"no /tf at t = {engine.sim_time:.6f} s: {err}")

    def _publish_clock(self) -> None:
        if self.publish_clock:
            self.pubs["/clock"].publish(messages.clock(self.engine.t_ns))

    def publish_diagnostics(self) -> None:
        engine, name = self.engine, f"{self.get_name()}: simulation"
        level, text = engine.status()
        values = {**engine.status_values(), "profile": self.params.profile or "none", **self.power.values()}
        self.diag_pub.publish(
            messages.diagnostics(engine.t_ns, name=name, level=level, message=text, values=values)
        )

    # ------------------------------------------------------------------ services
    def on_reset(self, request, response):
        self.power.clear()
        self.engine.reset(self.initial_pose)
        self.publish_diagnostics()
        self._retime()
        response.success = True
        x, y, yaw = self.engine.initial_pose
        response.message = f"reset to the initial state at t = 0 s (x {x:g} m, y {y:g} m, yaw {yaw:g} rad)"
        return response

    def on_pause(self, request, response):
        self.engine.pause(bool(request.data))
        self.publish_diagnostics()
        self._retime()
        response.success = True
        what = "paused" if self.engine.paused else "running"
        response.message = f"{what} at t = {self.engine.sim_time:.6f} s"
        return response


def main(args=None) -> int:
    return run_node(
        "fish_sim", FishSim, args, declarations=parameter_declarations, summary=__doc__.split("\n\n")[0]
    )


if __name__ == "__main__":
    raise SystemExit(main())
