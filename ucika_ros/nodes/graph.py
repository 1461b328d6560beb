"""Run the node graph in one process: fish_sim + motor_driver (+ recorder) + a scenario node.

Every node is a real ROS 2 node on its own rclpy Context, talking over DDS (loopback only,
``configure_dds``: the user's DDS setup, else loopback only) and spun by one SingleThreadedExecutor. The
scenario node publishes
the torque on /motor_torque; fish_sim waits for the driver's first trajectory
(``wait_for_actuation``), so the run starts at t = 0 with the torque in force, runs as fast as
possible and stops at ``duration`` (``end_time``). A monitor node collects odom over DDS.

    from ucika_ros.nodes.graph import run_graph
    result = run_graph(duration=5.0, torque=4.5546)   # GraphResult: t, x, y, yaw, ...
"""

from __future__ import annotations

import importlib.util
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ucika_ros.bridge.cdr import CdrError, joint_state_positions, odometry_state
from ucika_ros.bridge.dds import configure_dds
from ucika_ros.bridge.messages import body_velocity
from ucika_ros.engine import NS_PER_S
from ucika_ros.engine.simulation import start_warm_up
from ucika_ros.model.parameters import PROFILE_PARAMETER, default_config_path, load_parameters
from ucika_ros.nodes.drain import take_waiting
from ucika_ros.nodes.fish_sim import FishSim
from ucika_ros.nodes.motor_driver import MotorDriver

__all__ = ["GraphResult", "run_graph", "ScenarioNode", "OdomMonitor", "RecorderLag", "recorder_available"]


@dataclass
class GraphResult:
    """What the monitor received on ``odom`` (sim-time stamps) plus run figures."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    surge: np.ndarray
    sway: np.ndarray
    yaw_rate: np.ndarray
    fin_angle: np.ndarray
    theta1: np.ndarray
    theta3: np.ndarray
    duration: float
    torque: float
    wall_time: float
    steps: int
    final_state: list = field(default_factory=list)
    actuation_waits: int = 0  # times fish_sim waited for tail_actuation after t = 0
    params: object = None
    #: fish_sim's power budget over its last power_window at the end (the /diagnostics values)
    power: dict = field(default_factory=dict)
    #: the fish's namespace ("/" for a lone fish) and the warnings its fish_sim gave (key ->
    #: wall time of the last), e.g. "joints" for a tail_actuation meant for another fish
    namespace: str = "/"
    warnings: dict = field(default_factory=dict)
    #: every fish of the world, in order (this one first), when run_graph ran several
    fleet: list = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        return self.duration / self.wall_time if self.wall_time > 0 else math.inf


def recorder_available() -> bool:
    return importlib.util.find_spec("ucika_ros.nodes.recorder") is not None


class ScenarioNode(Node):
    """Publishes a constant torque on motor_torque (relative: /motor_torque, or a fish's own
    in its namespace) once the driver listens."""

    def __init__(self, torque: float, node_name: str = "scenario", **kwargs):
        # an internal helper: no parameter services, fewer entities for the executor
        kwargs.setdefault("start_parameter_services", False)
        super().__init__(node_name, **kwargs)
        self.torque = float(torque)
        # transient_local: a late subscriber (the recorder) still gets the command
        self.pub = self.create_publisher(
            Float64, "motor_torque", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        )
        self.sent = False
        self.go = True  # run_graph holds it back until the recorder listens
        self._timer = self.create_timer(0.01, self._tick)

    def _tick(self):
        if self.go and not self.sent and self.pub.get_subscription_count() > 0:
            self.pub.publish(Float64(data=self.torque))
            self.sent = True
            self._timer.cancel()  # latched: nothing more to do (and no more executor cycles)


#: Ticks the monitor keeps (the last ones): memory stays bounded however long the run
#: (~0.3 kB a tick: 60 MB; 4000 s of sim time at 50 Hz).
MONITOR_MAX_TICKS = 200_000


class OdomMonitor(Node):
    """Collects odom (sim-time stamp, pose, body twist) and joint_states over DDS: the last
    ``max_ticks`` of each. It takes the messages serialized and reads the few numbers it
    keeps from the bytes (bridge/cdr.py): building rclpy's message objects for every tick
    was most of its time."""

    def __init__(
        self, node_name: str = "monitor", topic: str = "odom", max_ticks: int = MONITOR_MAX_TICKS, **kwargs
    ):
        from collections import deque

        kwargs.setdefault("start_parameter_services", False)
        super().__init__(node_name, **kwargs)
        self.max_ticks = int(max_ticks)
        self.rows: deque = deque(maxlen=self.max_ticks)
        self.joints: dict[int, tuple] = {}
        self._odom_sub = self.create_subscription(Odometry, topic, self._on_odom, 1000, raw=True)
        self._joints_sub = self.create_subscription(
            JointState, "joint_states", self._on_joints, 1000, raw=True
        )

    # Each callback also takes what is already queued (nodes/drain.py): fish_sim publishes
    # many ticks per executor cycle.
    def _on_joints(self, msg):
        self._joint(msg)
        for msg, _ in take_waiting(self._joints_sub, 1000):
            self._joint(msg)

    def _on_odom(self, msg):
        self._odom(msg)
        for msg, _ in take_waiting(self._odom_sub, 1000):
            self._odom(msg)

    def _joint(self, data: bytes):
        try:
            stamp, positions = joint_state_positions(data)
        except CdrError as err:
            self.get_logger().warning(f"joint_states not read: {err}", throttle_duration_sec=5.0)
            return
        joints = self.joints
        joints[stamp] = positions
        if len(joints) > self.max_ticks:
            del joints[next(iter(joints))]  # the oldest (insertion order)

    def _odom(self, data: bytes):
        try:
            stamp, x, y, qz, qw, vx, vy, wz = odometry_state(data)
        except CdrError as err:
            self.get_logger().warning(f"odom not read: {err}", throttle_duration_sec=5.0)
            return
        self.rows.append((stamp, x, y, 2.0 * math.atan2(qz, qw), vx, vy, wz))

    @property
    def last_stamp_ns(self) -> int:
        return self.rows[-1][0] if self.rows else -1


def _profile_override(profile):
    """``--profile``: a parameter override, so it wins over the params file's profile line."""
    return [] if profile is None else [Parameter(PROFILE_PARAMETER, value=str(profile))]


def _make_nodes(
    context,
    params_file,
    duration,
    torque,
    real_time_factor,
    monitor=True,
    profile=None,
    initial_pose=None,
    hold=None,
    spec=None,
):
    """fish_sim, motor_driver, the scenario and the monitor of one fish (``spec``: its
    namespace, frames, pose and clock role, nodes/fleet.py; None: the lone fish)."""
    cli = ["--ros-args", "--params-file", str(params_file)] if params_file else None
    pose = (
        []
        if initial_pose is None
        else [
            Parameter(f"initial_pose.{axis}", value=float(v))
            for axis, v in zip(("x", "y", "yaw"), initial_pose)
        ]
    )
    ns = {"namespace": spec.namespace} if spec is not None and spec.namespace else {}
    fish = (
        [
            Parameter(k, value=v)
            for k, v in spec.fish_sim_parameters().items()
            if not k.startswith("initial_pose")
        ]
        if spec is not None
        else []
    )
    # a follower steps on the leader's /clock: its own pacing is not used
    rtf = float(real_time_factor) if spec is None or spec.clock_source else 1.0
    sim = FishSim(
        context=context,
        hold=hold,
        cli_args=cli,
        parameter_overrides=[
            Parameter("real_time_factor", value=rtf),
            Parameter("wait_for_actuation", value=True),
            Parameter("end_time", value=float(duration)),
        ]
        + _profile_override(profile)
        + pose
        + fish,
        **ns,
    )
    driver = MotorDriver(context=context, cli_args=cli, parameter_overrides=_profile_override(profile), **ns)
    scenario = ScenarioNode(torque, context=context, **ns)
    return sim, driver, scenario, OdomMonitor(context=context, **ns) if monitor else None


class FleetLag:
    """The clock source's ``hold`` in a world of several fish in one executor: true while a
    follower is more than one publish tick behind it (or ``then`` holds, the recorder's
    lag), so as fast as possible the followers keep up and every stamp is one sim time."""

    def __init__(self, then=None):
        self.leader = None
        self.followers: list = []
        self.then = then

    def __call__(self, ticks_published: int) -> bool:
        if self.leader is not None:
            t = self.leader.engine.t_ns
            period = self.leader.engine.publish_period_ns
            for f in self.followers:
                e = f.engine
                if e.failure is None and not e.finished and e.t_ns + period < t:
                    return True
        return self.then is not None and self.then(ticks_published)


def run_graph(
    duration: float = 5.0,
    torque: float | None = None,
    params_file: str | Path | None = None,
    bag: str | Path | None = None,
    real_time_factor: float = 0.0,
    progress: bool = False,
    timeout: float | None = None,
    domain_id: int | None = None,
    on_start: Callable | None = None,
    monitor: bool = True,
    profile: str | None = None,
    initial_pose: tuple[float, float, float] | None = None,
    log_time: str = "header",
    fish: int = 1,
    torques: list[float] | None = None,
    spacing: float | None = None,
    check_stop: Callable[[], None] | None = None,
) -> GraphResult:
    """Start the graph, run to ``duration`` s of sim time, return what the monitor received.

    ``params_file`` (default ``config/ucika1.yaml``) goes to every node; ``profile``
    replaces its profile line (as ``load_parameters(params_file, profile)``); ``initial_pose``
    (x, y [m], yaw [rad]) sets fish_sim's ``initial_pose.*`` parameters; ``log_time`` is the
    recorder's (``header`` or ``receive``, nodes/recorder.py).
    ``monitor=False`` leaves the odom monitor out (the benchmark: only fish_sim and
    motor_driver work); the result then holds the final state only.

    ``fish`` > 1: that many fish in one world (nodes/fleet.py), fish k commanded with
    ``torques[k - 1]`` (default: ``torque`` for every one), ``spacing`` m apart; the result
    is fish1's, with every fish's in ``result.fleet`` (in order).

    ``check_stop`` is called between spins, outside every rclpy callback; what it raises
    ends the run with the nodes shut down and the bag closed (``ucika run``: SIGTERM).
    """
    from ucika_ros.nodes.fleet import DEFAULT_SPACING, fleet

    start_warm_up()  # fish_sim's compiled code loads while rclpy and the nodes start
    dds = configure_dds(domain_id=domain_id)

    if params_file is None:
        params_file = default_config_path()
    params = load_parameters(params_file, profile=profile)
    if torque is None:
        torque = params["scenario.torque"]
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} s: allowed: a finite number > 0")
    specs = fleet(fish, DEFAULT_SPACING if spacing is None else spacing, initial_pose or (0.0, 0.0, 0.0))
    if torques is None:
        torques = [torque] * len(specs)
    if len(torques) != len(specs):
        raise ValueError(f"{len(torques)} torques for {len(specs)} fish: give one, or one per fish")
    context = Context()
    rclpy.init(context=context)
    nodes = []
    world: list = []  # each fish's nodes, as they are made
    executor = SingleThreadedExecutor(context=context)
    bar = None
    try:
        recorder = hold = None
        if bag is not None:
            namespaces = [spec.namespace for spec in specs]
            recorder = _make_recorder(context, bag, params_file, profile, log_time, namespaces)
            nodes.append(recorder)
            hold = RecorderLag(recorder, topic=_resolve("odom", specs[0].namespace))
        lag = FleetLag(hold) if len(specs) > 1 else None
        for spec, fish_torque in zip(specs, torques):
            pose = spec.initial_pose if (initial_pose is not None or len(specs) > 1) else None
            world.append(
                _make_nodes(
                    context,
                    params_file,
                    duration,
                    fish_torque,
                    real_time_factor,
                    monitor,
                    profile,
                    pose,
                    (lag or hold) if spec.clock_source else None,
                    spec if len(specs) > 1 else None,
                )
            )
        if lag is not None:
            lag.leader = world[0][0]
            lag.followers = [w[0] for w in world[1:]]
        sim, driver, scenario, odom_monitor = world[0]
        fish_nodes = [n for w in world for n in w if n is not None]
        nodes = fish_nodes + nodes
        if round(duration * NS_PER_S) < sim.engine.dt_ns:
            raise ValueError(
                f"duration = {duration!r} s is shorter than one integration step "
                f"({sim.engine.dt_ns * 1e-9:g} s): nothing would be simulated or published"
            )
        sim.get_logger().info(dds.summary())
        engine = sim.engine
        scenarios = [w[2] for w in world]
        for sc in scenarios:
            sc.go = recorder is None
        for node in nodes:
            executor.add_node(node)
        if recorder is not None:
            _wait_for_recorder(executor, recorder)
            for sc in scenarios:
                sc.go = True
        if on_start is not None:
            on_start(nodes, executor)
        if progress:
            from tqdm import tqdm

            bar = tqdm(
                total=round(duration, 6),
                unit="sim s",
                file=sys.stderr,
                dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} sim s [{elapsed}<{remaining}, {rate_fmt}]",
            )
        end_ns = round(duration * NS_PER_S)
        wall0 = time.monotonic()
        shown = 0.0

        engines = [w[0].engine for w in world]
        monitors = [w[3] for w in world]

        def done():
            # The world ends at the clock source's last publish tick at or before end_ns (off
            # the publish grid, one before it): that fish at its end, every other one (it
            # steps on that /clock, so it goes no further) at that tick too, and each
            # fish's last tick received by its monitor.
            leader = engines[0]
            if not leader.at_end or not all(
                e.at_end or e.last_tick_ns >= leader.last_tick_ns for e in engines[1:]
            ):
                return False
            if not monitor:
                return True
            return all(
                m.last_stamp_ns >= e.last_tick_ns and e.last_tick_ns in m.joints
                for e, m in zip(engines, monitors)
            )

        while not done():
            if check_stop is not None:
                check_stop()
            for e in engines:
                if e.failure is not None:
                    raise RuntimeError(e.failure)
            if timeout is not None and time.monotonic() - wall0 > timeout:
                raise TimeoutError(
                    f"the graph did not reach {duration} s of sim time within "
                    f"{timeout} s (sim time {engine.sim_time:.3f} s)"
                )
            executor.spin_once(timeout_sec=0.1)
            if bar is not None and engine.sim_time - shown >= 0.05:
                bar.update(engine.sim_time - shown)
                shown = engine.sim_time
        wall = time.monotonic() - wall0
        if recorder is not None:
            _drain(executor, recorder, hold=hold, ticks=engine.ticks_published)
        if bar is not None:
            bar.update(max(0.0, duration - shown))
        results = [
            _result(w[0], w[3], monitor, end_ns, duration, t, wall, params) for w, t in zip(world, torques)
        ]
        results[0].fleet = results
        return results[0]
    finally:
        if bar is not None:
            bar.close()
        executor.shutdown(timeout_sec=1.0)
        # every node made, also when the run stopped before they were all listed in nodes
        unlisted = [n for w in world for n in w if n is not None and n not in nodes]
        for node in unlisted + nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _resolve(topic: str, namespace: str) -> str:
    return f"/{namespace}/{topic}" if namespace else f"/{topic}"


def _result(sim, odom_monitor, monitor, end_ns, duration, torque, wall, params) -> GraphResult:
    """One fish's GraphResult: what its monitor received (or its final state)."""
    engine = sim.engine
    if monitor:
        joints = odom_monitor.joints
        rows = np.array(
            [r + joints[r[0]] for r in odom_monitor.rows if r[0] <= end_ns and r[0] in joints],
            dtype=float,
        )
    else:
        s = engine.state
        th1, _, _ = engine.current_sample()
        th3 = engine.model.tail_angles(*engine.current_sample())[0]
        rows = np.array([(engine.t_ns, s[0], s[1], s[2], *body_velocity(s), th1, th3, s[3])], dtype=float)
    return GraphResult(
        t=rows[:, 0] * 1e-9,
        x=rows[:, 1],
        y=rows[:, 2],
        yaw=rows[:, 3],
        surge=rows[:, 4],
        sway=rows[:, 5],
        yaw_rate=rows[:, 6],
        theta1=rows[:, 7],
        theta3=rows[:, 8],
        fin_angle=rows[:, 9],
        duration=duration,
        torque=float(torque),
        wall_time=wall,
        steps=engine.steps,
        final_state=list(engine.state),
        params=params,
        actuation_waits=max(0, engine.wait_count - 1),
        power=sim.power.values(),
        namespace=sim.get_namespace(),
        warnings=dict(sim._warned),
    )


# How many publish ticks fish_sim may be ahead of the recorder (its queues hold 1000).
RECORDER_LAG_TICKS = 100


class RecorderLag:
    """Back-pressure for FishSim's ``hold``: true while fish_sim has published more than
    ``lag`` ticks beyond what the recorder wrote on ``topic``, counted from when the recorder
    subscribed to it (never, if it does not record it). In one executor the recorder takes
    one message per topic per cycle, while fish_sim, as fast as possible, publishes several
    ticks per cycle: without this the recorder's queues overflow and messages are lost."""

    def __init__(self, recorder, topic: str = "/odom", lag: int = RECORDER_LAG_TICKS):
        self.recorder, self.topic, self.lag = recorder, topic, lag
        self._count = recorder.writer.topic_count
        self._baseline: int | None = None

    @property
    def baseline(self) -> int | None:
        """Ticks fish_sim had published when the recorder subscribed to ``topic`` (None: not yet)."""
        return self._baseline

    def __call__(self, ticks_published: int) -> bool:
        if self._baseline is None:
            if self.topic not in getattr(self.recorder, "subs", {}):
                return False
            self._baseline = ticks_published - self._count(self.topic)
        return ticks_published - self._count(self.topic) - self._baseline > self.lag


def _wait_for_recorder(executor, recorder, timeout: float = 10.0, match_timeout: float = 2.0) -> None:
    """Spin until the recorder subscribes to every wanted topic that has a publisher, and,
    for those a node of this executor publishes, until its subscription has matched them
    all (a volatile publisher's first messages reach it), at most ``match_timeout`` s
    beyond the subscriptions. The recorder looks for topics at every turn
    (``Recorder.discover``), not at its discovery timer's."""
    deadline = time.monotonic() + timeout
    wanted = set(getattr(recorder, "wanted", ()))
    everything = bool(getattr(recorder, "all_topics", False))
    local: dict[str, int] = {}  # topic -> publishers of this executor's nodes on it
    for node in executor.get_nodes():
        for pub in node.publishers:
            if everything or pub.topic_name in wanted:
                local[pub.topic_name] = local.get(pub.topic_name, 0) + 1
    look = getattr(recorder, "discover", None)
    subscribed_at = None
    while time.monotonic() < deadline:
        # the recorder's own answer where it has one (every wanted topic with a publisher
        # taken or refused, from the look at the graph it has just made), else ours
        looked = look() if look is not None else None
        subs = getattr(recorder, "subs", {})
        done = set(subs) | set(getattr(recorder, "failed", {}))
        if looked is not None:
            settled = looked and bool(done)
        else:
            existing = {name for name, _ in recorder.get_topic_names_and_types()}
            present = set(getattr(recorder, "wanted", existing)) & existing
            settled = bool(present) and present <= done
        if settled and set(local) <= done:
            if subscribed_at is None:
                subscribed_at = time.monotonic()
            matched = all(
                topic not in subs or subs[topic].get_publisher_count() >= n for topic, n in local.items()
            )
            if matched or time.monotonic() - subscribed_at >= match_timeout:
                return
        executor.spin_once(timeout_sec=0.01)
    raise RuntimeError(f"the recorder did not subscribe to the graph's topics within {timeout} s")


def _ticks_recorded(executor, recorder, hold=None, ticks: int | None = None):
    """A test of whether the recorder holds every message of the last tick of each fish_sim
    of ``executor`` on the topics it records (None: some cannot be told, so only quiet
    time can): each stamped topic (and /clock) up to the tick's stamp (a publisher's
    messages come in order), each other tick topic (markers) as many as its fish's odom,
    and ``hold``'s topic (a RecorderLag) all ``ticks`` fish_sim published since the
    recorder subscribed."""
    stamps = getattr(recorder, "latest_stamps", None)
    subs = getattr(recorder, "subs", None)
    if stamps is None or subs is None:
        return None
    count = recorder.writer.topic_count
    stamped: list[tuple[str, int]] = []  # (topic, the last tick's stamp)
    counted: list[tuple[str, str]] = []  # (topic, the topic it has as many messages as)
    tracked = stamps()
    for sim in (n for n in executor.get_nodes() if isinstance(n, FishSim)):
        engine = sim.engine
        publishers = getattr(sim, "pubs", None)  # its tick topics' publishers
        if not isinstance(publishers, dict) or engine.failure is not None:
            return None
        odom = publishers.get("odom")
        for pub in publishers.values():
            topic = pub.topic_name
            if topic not in subs:
                continue  # not recorded: nothing to wait for
            if topic in tracked:
                stamped.append((topic, engine.last_tick_ns))
            elif odom is not None and odom.topic_name in tracked:
                counted.append((topic, odom.topic_name))
            else:
                return None
    if not stamped:
        return None
    expected = None
    if hold is not None and ticks is not None and hold.baseline is not None:
        expected = ticks - hold.baseline

    def recorded() -> bool:
        latest = stamps()
        return (
            all(latest.get(topic) is not None and latest[topic] >= t_ns for topic, t_ns in stamped)
            and all(count(topic) >= count(like) for topic, like in counted)
            and (expected is None or count(hold.topic) >= expected)
        )

    return recorded


def _drain(
    executor, recorder, quiet: float = 0.3, timeout: float = 30.0, hold=None, ticks: int | None = None
) -> None:
    """Spin until the recorder has written everything in its queues: once it holds every
    message of fish_sim's last tick on the topics it records (``_ticks_recorded``), when
    no new message came for ``DRAINED_QUIET`` s (what the driver and diagnostics send
    with it); else when none came for ``quiet`` s."""
    deadline = time.monotonic() + timeout
    last, since = -1, time.monotonic()
    recorded = _ticks_recorded(executor, recorder, hold, ticks)
    while time.monotonic() < deadline:
        count = recorder.writer.message_count
        now = time.monotonic()
        if count != last:
            last, since = count, now
        else:
            wait = quiet
            if recorded is not None and recorded():
                wait = min(quiet, DRAINED_QUIET)
            if now - since >= wait:
                return
        executor.spin_once(timeout_sec=0.005)


#: _drain's quiet time once the recorder holds fish_sim's last tick [s]: DDS delivers
#: within a process in well under a millisecond.
DRAINED_QUIET = 0.02


def _make_recorder(context, bag, params_file, profile=None, log_time="header", namespaces=("",)):
    """Hook for the bag engineer's recorder node (ucika_ros/nodes/recorder.py)."""
    if not recorder_available():
        raise RuntimeError("recording needs ucika_ros.nodes.recorder, which is not installed yet")
    module = importlib.import_module("ucika_ros.nodes.recorder")
    factory = getattr(module, "make_recorder", None)
    cli = ["--ros-args", "--params-file", str(params_file)] if params_file else None
    # Log times from fish_sim's /clock (as `ros2 bag record --use-sim-time`): the bag lasts
    # the run's sim time and plays back at real speed.
    sim_time = [Parameter("use_sim_time", value=True), Parameter("log_time", value=str(log_time))]
    if any(namespaces):  # several fish: each one's topics, and the world's
        topics = [
            t if t.startswith("/") else f"/{ns}/{t}"
            for ns in namespaces
            for t in module.DEFAULT_TOPICS
            if not t.startswith("/") or ns == namespaces[0]
        ]
        sim_time.append(Parameter("topics", value=topics))
        sim_time.append(Parameter("parameters_from", value=f"/{namespaces[0]}/fish_sim"))
    if factory is not None:
        return factory(
            context=context,
            output=str(bag),
            cli_args=cli,
            parameter_overrides=_profile_override(profile) + sim_time,
        )
    cls = getattr(module, "Recorder")
    return cls(
        context=context,
        parameter_overrides=[Parameter("output", value=str(bag))] + _profile_override(profile),
    )
