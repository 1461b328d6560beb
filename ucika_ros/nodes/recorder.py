"""recorder: records topics of the live graph into a rosbag2 (MCAP) bag, like ``ros2 bag record``.

* ``output`` (string): the bag directory; it must not exist. Empty: ``ucika_<UTC time>``.
* ``topics`` (string array): what to record; relative names resolve in the node's namespace.
  Default: fish_sim's and motor_driver's topics (docs/CONTRACTS.md). ``all_topics`` records
  every topic seen.
* Topics are subscribed as they appear (checked as soon as the node spins, then every
  ``discovery_period`` s; one log line per look names the topics it subscribed), raw (the CDR
  bytes as DDS delivers them) and with a QoS compatible with every publisher
  (reliable/transient_local only when all offer it, as rosbag2 adapts); the publishers'
  offered profiles are stored in the bag. Depth 1000 per topic: a recorder that
  keeps up loses nothing.
* Types: a topic of the graph's contract (``CONTRACT_TYPES``: odom is nav_msgs/Odometry, ...)
  is recorded with its contract type only; publishers of another type on it are warned
  about and not recorded (a stray std_msgs/Float32 on /motor_torque cannot replace the
  commands). Any other topic with several types is recorded with the first, with a warning
  naming the others.
* Gaps: on the stamped topics (``ucika_ros.bag.gaps``), ticks missing from the fixed publish
  grid are counted and published on /diagnostics (``recorder: recording``, every
  ``diagnostics_period`` s, WARN while any are missing) and stored in the bag's
  ``custom_data`` (``ucika_ros.gaps.<topic>``), which ``ucika bag info`` shows.
* Log time (``log_time``): with ``use_sim_time`` (``ucika run`` records so) and ``header``
  (the default), a message whose header stamp leads its CDR (``HEADER_LOG_TYPES``: odom,
  pose, twist, joint_states, fin_angle, and /clock's own time) is logged at that stamp, so
  a replay paced by log time (``ros2 bag play``, Foxglove) is as even as the sim's publish
  grid: /odom every 20 ms exactly, not in bursts of the /clock values the recorder happened
  to have processed. Every other message (and every message under ``receive``, or without
  ``use_sim_time``: wall time) is logged at its receive time on the node's clock, as
  ``ros2 bag record`` (``--use-sim-time``) logs; tail_actuation keeps its receive time,
  since its stamp is its first point's time, ahead of the clock (a replay must deliver it
  early). Under sim time, a message received before the first /clock (a recorder started
  mid-run) is held and logged at the first /clock's time, never at 0. Publish time is the
  source timestamp DDS reports, as rosbag2 does.
* TF (``tf_from_state``): where tf2_msgs cannot be imported (the PyPI route: no node can
  publish /tf), the recorder writes /tf itself from what it records, as
  robot_state_publisher would publish it: at each odom message odom -> base_link, at each
  joint_states message every joint of the URDF (the namespace's recorded
  robot_description, else the recorder's own parameters), each at its source's log time and
  stamp, frames prefixed as that fish's odom names them (``fish1/odom``); and /tf_static
  (world -> odom, bridge/tf.py) once per fish, latched. ``on``/``off`` force it either way.
* The model parameter set goes into the bag: fetched from ``parameters_from`` (default
  ``fish_sim``) over its parameter services, else the recorder's own model parameters (from
  the same ``--params-file``), labelled with the ``profile`` it was built on (that node's
  ``profile`` parameter, else the recorder's): the params file's ``profile`` line and
  ``custom_data`` ``ucika_ros.parameters_profile``; ``ucika_ros.parameters_source`` says
  where the set came from.
* Each callback's messages (the burst it takes from its queue, the /tf derived from them)
  go to the bag in one ``BagWriter.write_batch``: the same records, in the same order, as
  writing each as it comes.
* Chunks are flushed every ``flush_period`` wall seconds (0: only when full), so a killed
  recorder loses at most that much; ``ucika bag repair`` completes such a bag.
"""

from __future__ import annotations

import datetime as _dt
import functools
import importlib
import importlib.util
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ucika_ros.bag.errors import BagError
from ucika_ros.bag.gaps import GAPS_PREFIX, STAMPED_TYPES, GridGaps, cdr_stamp_ns
from ucika_ros.bag.transforms import joints_packer
from ucika_ros.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter, QosProfile
from ucika_ros.bridge.cdr import joint_positions, odometry_pose
from ucika_ros.bridge.ros_parameters import (
    declare_model_parameters,
    make_validator,
    model_declarations,
    node_descriptor,
    parameters_from_node,
)
from ucika_ros.bridge.tf import joint_rotations
from ucika_ros.model.parameters import PARAMETER_SPECS, PROFILE_NAMES, PROFILE_PARAMETER, ParameterError
from ucika_ros.nodes.drain import take_waiting
from ucika_ros.nodes.errors import one_line
from ucika_ros.nodes.runner import run_node

__all__ = ["Recorder", "make_recorder", "DEFAULT_TOPICS", "HEADER_LOG_TYPES", "LOG_TIMES", "main"]

#: The types logged at their header stamp (``log_time`` header, under sim time): their CDR
#: starts with the stamp (bag.gaps.cdr_stamp_ns), and it is the sim time they describe.
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
HEADER_LOG_TYPES = STAMPED_TYPES | {CLOCK_TYPE}
LOG_TIMES = ("header", "receive")
#: Messages held for the first /clock (a recorder started mid-run) at most.
EARLY_LIMIT = 10_000

#: The graph's topics (docs/CONTRACTS.md) and their one type each; relative names resolve
#: in the recorder's namespace.
CONTRACT_TYPES = {
    "odom": "nav_msgs/msg/Odometry",
    "pose": "geometry_msgs/msg/PoseStamped",
    "twist": "geometry_msgs/msg/TwistStamped",
    "joint_states": "sensor_msgs/msg/JointState",
    "fin_angle": "sensor_msgs/msg/JointState",
    "markers": "visualization_msgs/msg/MarkerArray",
    "tail_actuation": "trajectory_msgs/msg/JointTrajectory",
    "motor_torque": "std_msgs/msg/Float64",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "robot_description": "std_msgs/msg/String",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_FROM_STATE = ("auto", "on", "off")
#: joint_states held per namespace until its odom names the fish's frames.
TF_PENDING_LIMIT = 100
DEFAULT_TOPICS = tuple(CONTRACT_TYPES)


#: The recorder's own parameters (the model's follow): (name, default, descriptor).
NODE_PARAMETERS = (
    (
        "output",
        "",
        node_descriptor(
            "the bag directory, which must not exist; empty: ucika_<UTC date-time>", read_only=True
        ),
    ),
    (
        "topics",
        list(DEFAULT_TOPICS),
        node_descriptor("topics to record; relative names resolve in the node's namespace", read_only=True),
    ),
    ("all_topics", False, node_descriptor("record every topic seen", read_only=True)),
    (
        "discovery_period",
        0.2,
        node_descriptor("wall time between looks for new topics [s]", 0.01, 60.0, read_only=True),
    ),
    (
        "flush_period",
        2.0,
        node_descriptor(
            "wall time between chunk flushes, the most a killed recorder loses [s]; 0: only when "
            "a chunk is full",
            0.0,
            3600.0,
            read_only=True,
        ),
    ),
    (
        "chunk_size",
        DEFAULT_CHUNK_SIZE,
        node_descriptor("MCAP chunk size [bytes]", read_only=True, constraints="an integer > 0"),
    ),
    (
        "compression",
        "zstd",
        node_descriptor("MCAP chunk compression", read_only=True, constraints="zstd, lz4 or none"),
    ),
    (
        "parameters_from",
        "fish_sim",
        node_descriptor(
            "node whose model parameters are stored in the bag; empty: the recorder's own", read_only=True
        ),
    ),
    (
        "log_time",
        "header",
        node_descriptor(
            "bag log times under use_sim_time: 'header' (stamped messages at their header stamp, "
            "the others at receipt) or 'receive' (every message at its receipt, as ros2 bag record)",
            read_only=True,
            constraints="header or receive",
        ),
    ),
    (
        "tf_from_state",
        "auto",
        node_descriptor(
            "write /tf and /tf_static from the recorded odom and joint_states: 'auto' (when "
            "tf2_msgs cannot be imported, so no node publishes /tf), 'on' or 'off'",
            read_only=True,
            constraints="auto, on or off",
        ),
    ),
    (
        "diagnostics_period",
        1.0,
        node_descriptor(
            "wall time between /diagnostics messages (messages, gaps) [s]; 0: none",
            0.0,
            3600.0,
            read_only=True,
        ),
    ),
)
#: Subscription depth: the queue between DDS and the recorder's callback.
QUEUE_DEPTH = 1000


def _read_definitions(type_names) -> None:
    """``type_info`` of each type (cached), in a thread of its own: its file reads release
    the GIL. A type that cannot be read is left to ``add_topic``, which says so."""
    from ucika_ros.bag.typedefs import type_info

    for name in type_names:
        try:
            type_info(name)
        except Exception:  # noqa: BLE001, S112 - reported where it is used
            continue


def message_class(type_name: str):
    """``nav_msgs/msg/Odometry`` -> the rclpy message class (ImportError if not installed)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class Recorder(Node):
    def __init__(self, node_name: str = "recorder", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameters("", NODE_PARAMETERS)
        declare_model_parameters(self)
        # The model parameters it stores when fish_sim's cannot be fetched: validated as
        # fish_sim validates them (a bad value stops the recorder with one line).
        parameters_from_node(self)
        self.add_on_set_parameters_callback(make_validator())

        self.all_topics = bool(self.get_parameter("all_topics").value)
        # Topic names first: a bad one is refused before the bag directory exists.
        self.wanted = {self._resolve(t) for t in self.get_parameter("topics").value}
        output = self.get_parameter("output").value or (
            "ucika_" + _dt.datetime.now(_dt.timezone.utc).strftime("%Y_%m_%d-%H_%M_%S")
        )
        self.writer = BagWriter(
            output,
            chunk_size=int(self.get_parameter("chunk_size").value),
            compression=str(self.get_parameter("compression").value),
            custom_data={"ucika_ros.source": "recorder node"},
        )
        # The contract types' definitions (tens of files of the ament index, about 0.1 s) are
        # read while the rest of the graph starts: the first look then finds them cached.
        threading.Thread(
            target=_read_definitions, args=(sorted(set(CONTRACT_TYPES.values())),), daemon=True
        ).start()
        self.subs: dict[str, Any] = {}
        self._recorded_types: dict[str, str] = {}  # topic -> the type it is recorded with
        self._clock_handle = self.get_clock().handle
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.log_time = str(self.get_parameter("log_time").value)
        if self.log_time not in LOG_TIMES:
            raise ParameterError(f"parameter 'log_time' = {self.log_time!r}: allowed: {', '.join(LOG_TIMES)}")
        tf_mode = str(self.get_parameter("tf_from_state").value)
        if tf_mode not in TF_FROM_STATE:
            raise ParameterError(
                f"parameter 'tf_from_state' = {tf_mode!r}: allowed: {', '.join(TF_FROM_STATE)}"
            )
        self.tf_from_state = (
            tf_mode == "on" or (tf_mode == "auto" and importlib.util.find_spec("tf2_msgs") is None)
        ) and (self.all_topics or "/tf" in self.wanted)
        self._tf_sources: dict[str, str] = {}  # topic -> "odom" | "joints" | "description"
        self._tf_fish: dict[str, dict] = {}  # namespace -> prefix, joints, pending joint_states
        self._tf_topics: set[str] = set()  # /tf, /tf_static once declared
        self._tf_fish_of: dict[str, dict] = {}  # topic -> its fish (of _tf_fish)
        # What a callback writes, written in one piece at its end (_commit): the writer's
        # handle, CDR bytes, log and publish time of each message, in order.
        self._pending: tuple[list, list, list, list] = ([], [], [], [])
        self._handles: dict[tuple[str, str], int] = {}  # (topic, type) -> the writer's handle
        self._early: list[tuple] = []  # (topic, type, data, publish ns) before the first /clock
        self._early_dropped = 0
        self._clock_seen = False
        self._clock_stamps: dict[str, int | None] = {}  # /clock topic -> the newest time recorded
        self.add_on_set_parameters_callback(self._follow_use_sim_time)
        self.failed: dict[str, str] = {}
        self.error: str | None = None
        self._params_done = False
        self._param_client = None
        self._param_clients: list = []  # the service clients _param_client made
        self._param_future = None
        self._fetched: dict | None = None  # the values fetched, while their profile is asked for
        self._param_source = str(self.get_parameter("parameters_from").value)
        self._last_flush = time.monotonic()
        self._flush_period = float(self.get_parameter("flush_period").value)
        period = float(self.get_parameter("discovery_period").value)
        # The first look as soon as the node is spun (a guard condition triggered now: after
        # the startup line, not in the constructor), then the timer's. Wall time: under
        # use_sim_time the ROS clock stands still until /clock comes.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(max(period, 0.01), self.discover, clock=steady)
        self._first_look = self.create_guard_condition(self._look_first)
        self._first_look.trigger()
        self.contract = {self._resolve(t): kind for t, kind in CONTRACT_TYPES.items()}
        self.gaps: dict[str, GridGaps] = {}
        self._type_notes: dict[str, tuple] = {}
        self._diag_pub = None
        diag_period = float(self.get_parameter("diagnostics_period").value)
        if diag_period > 0:
            self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self.create_timer(diag_period, self.publish_diagnostics, clock=steady)

    def startup_info(self) -> str:
        """The node's part of the startup line."""
        return (
            f"recording to '{self.writer.path}', "
            + ("all topics" if self.all_topics else f"{len(self.wanted)} topics")
            + ", log times "
            + (
                (
                    "header stamps, else receipt on /clock"
                    if self.log_time == "header"
                    else "receipt on /clock"
                )
                + " (use_sim_time)"
                if self._sim_time
                else "wall clock"
            )
        )

    def _resolve(self, topic: str) -> str:
        from rclpy.exceptions import InvalidTopicNameException

        try:
            return self.resolve_topic_name(topic)
        except (InvalidTopicNameException, RuntimeError) as err:  # RCLError is a RuntimeError
            raise BagError(
                f"parameter 'topics': {topic!r} is not a valid topic name ({str(err).splitlines()[0]})"
            ) from None

    # ------------------------------------------------------------------ parameters
    def _fetch_parameters(self) -> None:
        if self._params_done or not self._param_source:
            if self._param_clients:
                # Stored: its six service clients would be in every executor wait for the
                # rest of the run (about 0.3 s of CPU in a 40 s `ucika run`).
                for client in self._param_clients:
                    self.destroy_client(client)
                self._param_clients = []
            return
        if self._param_client is None:
            from rclpy.parameter_client import AsyncParameterClient

            before = set(self.clients)
            self._param_client = AsyncParameterClient(self, self._param_source)
            self._param_clients = [c for c in self.clients if c not in before]
        if self._param_future is None:
            if not self._param_client.services_are_ready():
                return
            self._param_future = self._param_client.get_parameters([s.name for s in PARAMETER_SPECS])
            self._param_future.add_done_callback(self._on_parameters)

    def _on_parameters(self, future) -> None:
        from rclpy.parameter import parameter_value_to_python

        try:
            values = future.result().values
            if len(values) != len(PARAMETER_SPECS):
                # rclpy answers nothing at all when one name is not declared
                raise ValueError("it does not declare every model parameter")
            flat = {spec.name: parameter_value_to_python(v) for spec, v in zip(PARAMETER_SPECS, values)}
            flat = {
                k: (
                    float(v)
                    if isinstance(v, int)
                    and not isinstance(v, bool)
                    and isinstance(next(s.default for s in PARAMETER_SPECS if s.name == k), float)
                    else v
                )
                for k, v in flat.items()
                if v is not None
            }
        except Exception as err:  # a node without these parameters: use ours
            self.get_logger().warn(
                f"parameters of '{self._param_source}' unusable ({err}); storing the recorder's own"
            )
            self._store_own_parameters()
            return
        # Its profile is asked for on its own: a node without one still gives its values.
        self._fetched = flat
        try:
            self._param_client.get_parameters([PROFILE_PARAMETER]).add_done_callback(self._on_profile)
        except Exception:  # the service went away: the values without a label
            self._store_parameters(flat, f"from {self._param_source}", None)

    def _on_profile(self, future) -> None:
        from rclpy.parameter import parameter_value_to_python

        try:
            values = future.result().values
            profile = parameter_value_to_python(values[0]) if values else None
        except Exception:  # no profile to be had: the values without a label
            profile = None
        if profile is not None and profile not in PROFILE_NAMES:
            # a label we cannot vouch for: the values are stored, the label is not
            self.get_logger().warn(
                f"'{self._param_source}' names profile {str(profile)[:80]!r}, not one "
                f"of {', '.join(PROFILE_NAMES)}: its parameter set is stored "
                "without a profile"
            )
            profile = None
        self._store_parameters(self._fetched, f"from {self._param_source}", profile)

    def _store_own_parameters(self) -> None:
        try:
            own = parameters_from_node(self)
            self._store_parameters(own.to_flat(), "own", own.profile)
        except ParameterError as err:
            self.get_logger().error(f"cannot store the parameter set: {err}")
            self._params_done = True

    def _store_parameters(self, flat: dict, source: str, profile: str | None) -> None:
        if self._params_done or self.writer.closed:
            return
        self._params_done = True
        try:
            self.writer.set_parameters(flat, profile=profile)
            self.writer.set_custom_data("ucika_ros.parameters_source", source)
        except (BagError, ParameterError) as err:
            self.get_logger().error(f"cannot store the parameter set: {err}")

    # ------------------------------------------------------------------ topics
    def _look_first(self) -> None:
        if self._first_look is not None:
            self.destroy_guard_condition(self._first_look)  # once: the timer looks after it
            self._first_look = None
            self.discover()

    def discover(self) -> bool:
        """Look for new topics now (what the ``discovery_period`` timer does) and subscribe
        to the wanted ones that have a publisher, one log line naming them. True when no
        wanted topic that has a publisher is left unsubscribed (recorded or refused)."""
        if self.writer.closed:
            return False
        self._fetch_parameters()
        graph = self.get_topic_names_and_types()
        added, waiting = [], False
        for name, types in graph:
            if name in self.subs or name in self.failed:
                if name in self.subs and len(types) > 1:
                    self._choose_type(name, list(types))  # warn about a late stray publisher
                continue
            if not self.all_topics and name not in self.wanted:
                continue
            chosen = self._choose_type(name, list(types))
            if chosen is None:
                waiting = True
            elif self._subscribe(name, chosen):
                added.append(f"'{name}' ({chosen})")
        if added:
            self.get_logger().info(f"recording {len(added)} topics: " + ", ".join(added))
        if self._flush_period > 0 and time.monotonic() - self._last_flush >= self._flush_period:
            self._last_flush = time.monotonic()
            self._guard(self.writer.flush)
        return not waiting

    def _choose_type(self, topic: str, types: list[str]) -> str | None:
        """The type to record ``topic`` with: its contract type, else the only (or first) one;
        None when the contract type has no publisher yet. A conflict is warned about once
        per set of types."""
        if not types:
            return None
        expected = self.contract.get(topic)
        if expected is not None:
            chosen = expected if expected in types else None
        else:
            chosen = types[0]
        others = [t for t in types if t != chosen]
        if others and self._type_notes.get(topic) != tuple(types):
            self._type_notes[topic] = tuple(types)
            if chosen is None:
                self.get_logger().warn(
                    f"not recording '{topic}' yet: it has publishers of {', '.join(others)}, "
                    f"not of its contract type {expected}"
                )
            else:
                self.get_logger().warn(
                    f"'{topic}' has publishers of several types ({', '.join(types)}): recording "
                    f"{chosen}"
                    + (" (its contract type)" if expected else " (the first)")
                    + f"; not recorded: {', '.join(others)}"
                )
        return chosen

    def _offered_qos(self, topic: str) -> list[QosProfile]:
        return [
            (QosProfile.from_rclpy(info.qos_profile), info.topic_type)
            for info in self.get_publishers_info_by_topic(topic)
        ]

    def _subscribe(self, topic: str, type_name: str) -> bool:
        """Subscribe to ``topic`` (True), or say why not (a warning; False)."""
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as err:
            self.failed[topic] = f"type {type_name} not importable: {err}"
            self.get_logger().warn(f"not recording '{topic}': {self.failed[topic]}")
            return False
        publishers = self._offered_qos(topic)
        offered = [p for p, kind in publishers if kind == type_name] or [p for p, _ in publishers]
        try:
            self.writer.add_topic(topic, type_name, offered or None)
        except BagError as err:
            self.failed[topic] = str(err)
            self.get_logger().warn(f"not recording '{topic}': {err}")
            return False
        qos = QoSProfile(depth=QUEUE_DEPTH)
        if offered and all(p.reliability == "reliable" for p in offered):
            qos.reliability = ReliabilityPolicy.RELIABLE
        else:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT if offered else ReliabilityPolicy.RELIABLE
        if offered and all(p.durability == "transient_local" for p in offered):
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL

        # Two free arguments: rclpy then passes the message info (source timestamp).
        if type_name in STAMPED_TYPES:
            self.gaps[topic] = GridGaps()
        if self.tf_from_state:
            base = topic.rsplit("/", 1)[-1]
            kind = {
                ("odom", "nav_msgs/msg/Odometry"): "odom",
                ("joint_states", "sensor_msgs/msg/JointState"): "joints",
                ("robot_description", "std_msgs/msg/String"): "description",
            }.get((base, type_name))
            if kind is not None:
                self._tf_sources[topic] = kind
        callback = functools.partial(self._on_message, topic, type_name, self.gaps.get(topic))
        self._recorded_types[topic] = type_name
        self.subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        return True

    #: Messages already queued on a topic that one callback writes (bounded callback time).
    DRAIN_LIMIT = 200

    def _on_message(self, topic: str, type_name: str, gaps: GridGaps | None, data: bytes, info: Any) -> None:
        try:
            self._write(topic, type_name, gaps, data, info)
            # And whatever else is already queued on the topic: one executor wait per burst
            # of a fast publisher, not one per message (nodes/drain.py).
            sub = self.subs.get(topic)
            if sub is not None:
                for data, info in take_waiting(sub, self.DRAIN_LIMIT):
                    self._write(topic, type_name, gaps, data, info)
        finally:
            self._commit()  # the burst (and its /tf) in one write

    def _write(self, topic: str, type_name: str, gaps: GridGaps | None, data: bytes, info: Any) -> None:
        # The hot path of a recording: kept to the bare steps (benchmarks/bench_bag_write.py).
        writer = self.writer
        if writer.closed:
            return
        # The stamp, read once: for the grid's gaps, the newest stamp and the log time.
        header = type_name in HEADER_LOG_TYPES
        stamp = cdr_stamp_ns(data) if header else None
        if gaps is not None:
            gaps.add(stamp if header else cdr_stamp_ns(data))
        if type_name == CLOCK_TYPE:
            self._clock_stamps[topic] = stamp
        # Not Clock.now(): it builds a validated Time object, ~2.4 us of a ~4 us callback.
        # Under use_sim_time the clock's handle (it follows /clock as Clock.now() does),
        # asked only when the message is not logged at its stamp; otherwise the ROS clock is
        # the system clock, time.time_ns().
        if self._sim_time:
            if type_name == CLOCK_TYPE:
                self._clock_seen = True  # (sim time 0 is a time: the run's start)
            if header and stamp is not None and stamp >= 0 and self.log_time == "header":
                log_ns = stamp  # (0: a stamp, sim time's start)
            else:
                log_ns = self._clock_handle.get_now().nanoseconds
                if log_ns <= 0 and not self._clock_seen:
                    self._hold(topic, type_name, data, info)  # before the first /clock
                    return
            if self._early:
                self._flush_early(log_ns)
        else:
            log_ns = time.time_ns()
        self._write_at(topic, type_name, data, info, log_ns)

    def _emit(self, topic: str, type_name: str, data: bytes, log_ns: int, publish_ns: int | None) -> None:
        try:
            self._queue(topic, type_name, data, log_ns, log_ns if publish_ns is None else publish_ns)
            if self._tf_sources and topic in self._tf_sources:
                self._derive_tf(topic, self._tf_sources[topic], data, log_ns)
        except BagError as err:
            self._note_error(err)

    def _queue(self, topic: str, type_name: str, data: bytes, log_ns: int, publish_ns: int) -> None:
        """Add a message to what the callback writes at its end (``_commit``): the bag's
        records come out as ``BagWriter.write`` of each in turn writes them."""
        handle = self._handles.get((topic, type_name))
        if handle is None:
            # A topic declared now writes its channel record into the chunk in progress:
            # the messages before it go first, as they came.
            self._commit()
            handle = self._handles[topic, type_name] = self.writer.channel(topic, type_name)
        handles, data_list, log_times, publish_times = self._pending
        handles.append(handle)
        data_list.append(data)
        log_times.append(log_ns)
        publish_times.append(publish_ns)

    def _commit(self) -> None:
        """Write what the callback queued, in one ``BagWriter.write_batch``."""
        pending = self._pending
        if not pending[0]:
            return
        self._pending = ([], [], [], [])
        if self.writer.closed:
            return
        try:
            self.writer.write_batch(*pending)
        except BagError as err:
            self._note_error(err)

    # ------------------------------------------------------------------ /tf from the state
    def _fish(self, topic: str) -> dict:
        namespace = topic.rsplit("/", 1)[0]
        fish = self._tf_fish.get(namespace)
        if fish is None:
            fish = self._tf_fish[namespace] = {
                "namespace": namespace,
                "prefix": None,
                "joints": None,
                "pending": [],
                "layouts": {},
                "names": {},  # joint_positions' names, per run of name bytes
                "rotations": None,  # bridge.tf.joint_rotations of the joints
                "pack_joints": None,  # bag.transforms.joints_packer of the joints' layout
            }
        return fish

    def _urdf_joints(self, fish: dict):
        if fish["joints"] is None:
            from ucika_ros.bridge.tf import urdf_joints
            from ucika_ros.bridge.urdf import robot_description

            fish["joints"] = urdf_joints(robot_description(parameters_from_node(self)))
        return fish["joints"]

    def _layout(self, fish: dict, kind: str, moving=()):
        """The fish's TFMessage layout of ``kind`` (odom, or joints: one per set of frames)."""
        from ucika_ros.bag.transforms import tf_layout

        # one layout per kind: the frames of a fish's joints change only with a new URDF
        # (robot_description clears them)
        layout = fish["layouts"].get(kind)
        if layout is None:
            layout = fish["layouts"][kind] = tf_layout(moving, fish["prefix"], odom=kind == "odom")
        return layout

    def _derive_tf(self, topic: str, kind: str, data: bytes, log_ns: int) -> None:
        """/tf (and, once per fish, /tf_static) from a recorded message (module docstring):
        the fields read from the CDR bytes in one unpack (bridge/cdr.py), the TFMessage
        packed into a fixed layout (bag/cdr.py)."""
        fish = self._tf_fish_of.get(topic)
        if fish is None:
            fish = self._tf_fish_of[topic] = self._fish(topic)
        try:
            if kind == "odom":
                stamp, child, x, y, qz, qw = odometry_pose(data)
                sec, nsec = divmod(stamp, 1_000_000_000)
                if fish["prefix"] is None:
                    from ucika_ros.bag.codec import encode
                    from ucika_ros.bridge.tf import static_transforms

                    fish["prefix"] = child[: -len("base_link")] if child.endswith("base_link") else ""
                    static = static_transforms(self._urdf_joints(fish), stamp, fish["prefix"])
                    self._write_tf("/tf_static", encode(TF_TYPE, {"transforms": static}), log_ns)
                layout = fish["layouts"].get("odom") or self._layout(fish, "odom")
                self._write_tf("/tf", layout.pack_one((sec, nsec, x, y, qz, qw)), log_ns)
                if fish["pending"]:
                    pending, fish["pending"] = fish["pending"], []
                    for args in pending:
                        self._derive_tf(*args)
                return
            if kind == "description":
                from rclpy.serialization import deserialize_message

                from ucika_ros.bridge.tf import urdf_joints

                text = deserialize_message(data, message_class(CONTRACT_TYPES["robot_description"])).data
                fish["joints"] = urdf_joints(text)
                fish["layouts"].pop("joints", None)
                fish["rotations"] = fish["pack_joints"] = None
                return
            if fish["prefix"] is None:  # the fish's frames are not known yet: after its odom
                if len(fish["pending"]) < TF_PENDING_LIMIT:
                    fish["pending"].append((topic, kind, data, log_ns))
                return
            stamp, positions = joint_positions(data, fish["names"])
            sec, nsec = divmod(stamp, 1_000_000_000)
            rotations = fish["rotations"]
            if rotations is None:
                rotations = fish["rotations"] = joint_rotations(self._urdf_joints(fish))
            moving = rotations(positions)
            pack = fish["pack_joints"]
            if pack is None:
                pack = fish["pack_joints"] = joints_packer(self._layout(fish, "joints", moving))
            packed = pack(sec, nsec, [q for *_, q in moving])
        except Exception as err:  # noqa: BLE001 - malformed CDR, a bad URDF, an unknown joint
            self.get_logger().warning(f"no /tf from '{topic}': {one_line(err)}", throttle_duration_sec=5.0)
            return
        self._write_tf("/tf", packed, log_ns)

    def _write_tf(self, topic: str, data: bytes, log_ns: int) -> None:
        if topic not in self._tf_topics:
            self._tf_topics.add(topic)
            from ucika_ros.bridge.tf import TF_QOS, TF_STATIC_QOS

            qos = TF_STATIC_QOS if topic == "/tf_static" else TF_QOS
            self._commit()  # (its channel record follows the messages before it)
            self.writer.add_topic(topic, TF_TYPE, QosProfile(**qos))
        self._queue(topic, TF_TYPE, data, log_ns, log_ns)

    def _hold(self, topic: str, type_name: str, data: bytes, info: Any) -> None:
        """A message received before the first /clock: kept for that clock's time."""
        if len(self._early) >= EARLY_LIMIT:
            self._early_dropped += 1
            self.get_logger().warning(
                f"no /clock yet: more than {EARLY_LIMIT} messages held; logging the oldest at 0 s",
                throttle_duration_sec=5.0,
            )
            topic0, type0, data0, info0 = self._early.pop(0)
            self._write_at(topic0, type0, data0, info0, 0)
        self._early.append((topic, type_name, data, info))

    def _flush_early(self, log_ns: int) -> None:
        early, self._early = self._early, []
        for topic, type_name, data, info in early:
            self._write_at(topic, type_name, data, info, log_ns)

    def _write_at(self, topic: str, type_name: str, data: bytes, info: Any, log_ns: int) -> None:
        """Write at ``log_ns`` (0 if negative), with the publisher's source timestamp where
        the message info has one."""
        publish_ns = None
        source = (
            info.get("source_timestamp")
            if isinstance(info, dict)
            else getattr(info, "source_timestamp", None)
        )
        if isinstance(source, int) and source > 0:
            publish_ns = source
        self._emit(topic, type_name, data, max(log_ns, 0), publish_ns)

    def _follow_use_sim_time(self, params):
        from rcl_interfaces.msg import SetParametersResult

        for param in params:
            if param.name == "use_sim_time":
                self._sim_time = bool(param.value)
        return SetParametersResult(successful=True)

    def latest_stamps(self) -> dict[str, int | None]:
        """The newest stamp recorded on each recorded topic whose messages open with one
        (the stamped types' header, /clock's time) [ns]; None before its first. A
        publisher's messages on a topic come in order: its stamp says which are in."""
        out = {topic: g.last for topic, g in self.gaps.items()}
        for topic, type_name in self._recorded_types.items():
            if type_name == CLOCK_TYPE:
                out[topic] = self._clock_stamps.get(topic)
        return out

    def missing_ticks(self) -> dict[str, int]:
        """Ticks missing from the publish grid so far, per stamped topic that has a grid."""
        return {topic: g.missing for topic, g in self.gaps.items() if g.missing is not None}

    def publish_diagnostics(self) -> None:
        from ucika_ros.bridge.messages import diagnostics

        missing = self.missing_ticks()
        lost = sum(missing.values())
        values = {
            "messages": self.writer.message_count,
            "topics": len(self.subs),
            "bag": str(self.writer.path),
        }
        values.update({f"missing_ticks {topic}": n for topic, n in missing.items()})
        level, text = ("OK", "recording")
        if self.error is not None:
            level, text = "ERROR", self.error
        elif lost:
            level, text = "WARN", f"{lost} ticks missing from the publish grid"
        stamp = self.get_clock().now().nanoseconds
        self._diag_pub.publish(
            diagnostics(
                max(stamp, 0), name=f"{self.get_name()}: recording", level=level, message=text, values=values
            )
        )

    def _note_error(self, err: BagError) -> None:
        if self.error is None:
            self.error = str(err)
            self.get_logger().error(self.error)

    def _guard(self, func, *args) -> None:
        try:
            func(*args)
        except BagError as err:
            self._note_error(err)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Store the parameters (if not yet), write the summary and metadata.yaml."""
        if self.writer.closed:
            return
        if not self._params_done and self._fetched is not None:  # the profile did not come in time
            self._store_parameters(self._fetched, f"from {self._param_source}", None)
        if not self._params_done:
            self._store_own_parameters()
        self._flush_early(0)  # no /clock came at all: they have no other time
        self._commit()
        for topic, g in self.gaps.items():
            self.writer.set_custom_data(GAPS_PREFIX + topic, g.summary())
        try:
            self.writer.close()
        except BagError as err:
            self.get_logger().error(str(err))
        self.get_logger().info(f"bag '{self.writer.path}': {self.writer.message_count} messages")

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def make_recorder(context=None, output: str = "", **kwargs) -> Recorder:
    """The recorder for ``ucika_ros.nodes.graph.run_graph(bag=...)``."""
    from rclpy.parameter import Parameter

    overrides = list(kwargs.pop("parameter_overrides", []))
    overrides.append(Parameter("output", value=str(output)))
    return Recorder(context=context, parameter_overrides=overrides, **kwargs)


def parameter_declarations() -> list:
    """Every parameter the recorder declares, as ``--help`` lists them."""
    return list(NODE_PARAMETERS) + model_declarations()


def main(args=None) -> int:
    return run_node(
        "recorder", Recorder, args, declarations=parameter_declarations, summary=__doc__.split("\n\n")[0]
    )


if __name__ == "__main__":
    raise SystemExit(main())
