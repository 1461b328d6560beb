"""fish_sim: topics, frames, sim-time stamps, services, parameters, waiting, blow-up, /clock."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from ucika_ros.bridge import messages  # noqa: E402
from ucika_ros.model.drivers import STEPS_NON_FINITE  # noqa: E402
from ucika_ros.model.parameters import load_parameters  # noqa: E402
from ucika_ros.nodes.fish_sim import FishSim  # noqa: E402

NS = 1_000_000_000
TOPICS = {
    "odom": Odometry,
    "pose": PoseStamped,
    "twist": TwistStamped,
    "joint_states": JointState,
    "fin_angle": JointState,
    "markers": MarkerArray,
    "/clock": Clock,
    "/diagnostics": DiagnosticArray,
}


class Collector(Node):
    def __init__(self, ns: str = "", **kwargs):
        super().__init__("collector", **kwargs)
        self.msgs = {t: [] for t in TOPICS}
        prefix = f"/{ns}/" if ns else ""
        for topic, kind in TOPICS.items():
            name = topic if topic.startswith("/") else prefix + topic
            self.create_subscription(kind, name, lambda m, t=topic: self.msgs[t].append(m), 1000)
        self.traj = self.create_publisher(JointTrajectory, prefix + "tail_actuation", 10)

    def last_stamp(self, topic="odom") -> int:
        return messages.stamp_to_ns(self.msgs[topic][-1].header.stamp) if self.msgs[topic] else -1

    def statuses(self, name="simulation"):
        return [s for a in self.msgs["/diagnostics"] for s in a.status if name in s.name]


def _sim(ctx, **params):
    overrides = [Parameter(k, value=v) for k, v in {"real_time_factor": 0.0, **params}.items()]
    return FishSim(context=ctx, parameter_overrides=overrides)


@pytest.fixture
def nodes(ros_context, ros_executor):
    made = []

    def make(*new):
        for n in new:
            ros_executor.add_node(n)
            made.append(n)
        return new

    yield make
    for n in made:
        n.destroy_node()


def _call(executor, spin_until, node, kind, name, request):
    client = node.create_client(kind, name)
    assert spin_until(executor, client.service_is_ready)
    future = client.call_async(request)
    assert spin_until(executor, future.done)
    return future.result()


def test_topics_types_frames_and_sim_time_stamps(ros_context, ros_executor, nodes, spin_until):
    (col,) = nodes(Collector(context=ros_context))
    (sim,) = nodes(_sim(ros_context, end_time=1.0))
    assert spin_until(
        ros_executor,
        lambda: (
            col.last_stamp() >= NS
            and col.msgs["/clock"]
            and messages.stamp_to_ns(col.msgs["/clock"][-1].clock) >= NS
        ),
        timeout=20,
    )
    spin_until(ros_executor, lambda: False, timeout=0.1)  # the rest of the last tick
    names = dict(col.get_topic_names_and_types())
    for topic, kind in TOPICS.items():
        full = topic if topic.startswith("/") else "/" + topic
        assert names[full] == [f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"]
    odom = col.msgs["odom"]
    assert all(m.header.frame_id == "odom" and m.child_frame_id == "base_link" for m in odom)
    assert all(m.header.frame_id == "odom" for m in col.msgs["pose"])
    assert all(m.header.frame_id == "base_link" for m in col.msgs["twist"])
    assert all(mk.header.frame_id == "odom" for a in col.msgs["markers"] for mk in a.markers)
    stamps = [messages.stamp_to_ns(m.header.stamp) for m in odom]
    assert all(s % (NS // 50) == 0 for s in stamps)  # 50 Hz of sim time
    assert stamps == sorted(stamps) and stamps[-1] == NS  # end_time reached exactly
    clock = [messages.stamp_to_ns(c.clock) for c in col.msgs["/clock"]]
    assert set(stamps) <= set(clock)
    for topic in ("pose", "twist", "joint_states", "fin_angle"):
        assert {messages.stamp_to_ns(m.header.stamp) for m in col.msgs[topic]} <= set(clock)
    js = col.msgs["joint_states"][-1]
    assert list(js.name) == ["tail_link1_joint", "tail_link3_joint", "caudal_fin_joint"]
    assert js.position[0] == 0.0 and js.velocity[0] == 0.0  # alone: tail at rest
    assert sim.engine.steps == round(NS / sim.engine.dt_ns) and sim.engine.t_ns == NS
    assert spin_until(ros_executor, lambda: any("finished" in s.message for s in col.statuses()))


def test_namespace_and_remapping(ros_context, ros_executor, nodes, spin_until):
    (col,) = nodes(Collector("fish1", context=ros_context))
    sim = FishSim(
        context=ros_context,
        namespace="fish1",
        cli_args=["--ros-args", "-r", "markers:=viz"],
        parameter_overrides=[Parameter("real_time_factor", value=0.0), Parameter("end_time", value=0.2)],
    )
    nodes(sim)
    assert spin_until(ros_executor, lambda: col.last_stamp() >= NS // 5)
    names = dict(col.get_topic_names_and_types())
    assert "/fish1/odom" in names and "/fish1/viz" in names and "/clock" in names
    assert "/fish1/markers" not in names or not col.count_publishers("/fish1/markers")
    services = dict(sim.get_service_names_and_types())
    assert "/fish1/fish_sim/reset" in services and "/fish1/fish_sim/pause" in services


def test_pause_and_reset(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= NS // 2, timeout=20)
    res = _call(ros_executor, spin_until, col, SetBool, "/fish_sim/pause", SetBool.Request(data=True))
    assert res.success and "paused" in res.message
    t = sim.engine.t_ns
    spin_until(ros_executor, lambda: False, timeout=0.3)
    assert sim.engine.t_ns == t
    res = _call(ros_executor, spin_until, col, Trigger, "/fish_sim/reset", Trigger.Request())
    assert res.success and sim.engine.t_ns == 0 and sim.engine.state == [0.0] * sim.engine.model.state_size
    assert spin_until(ros_executor, lambda: col.last_stamp() == 0)
    spin_until(ros_executor, lambda: False, timeout=0.2)
    assert sim.engine.t_ns == 0  # still paused
    _call(ros_executor, spin_until, col, SetBool, "/fish_sim/pause", SetBool.Request(data=False))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= NS // 5)


def _trajectory(t0_ns, t1_ns, omega=10.0, a=0.1, step=10_000_000):
    times = list(range(t0_ns, t1_ns + 1, step))
    samples = [
        (
            a * math.sin(omega * t * 1e-9),
            a * omega * math.cos(omega * t * 1e-9),
            -a * omega * omega * math.sin(omega * t * 1e-9),
        )
        for t in times
    ]
    return messages.joint_trajectory(t0_ns, times, samples)


def test_waits_when_actuation_runs_out(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context, wait_for_actuation=True))
    assert spin_until(
        ros_executor,
        lambda: any(
            s.message == "waiting for tail_actuation" and s.level == DiagnosticStatus.WARN
            for s in col.statuses()
        ),
    )
    assert sim.engine.t_ns == 0  # never extrapolates
    before = len(col.msgs["/clock"])
    spin_until(ros_executor, lambda: False, timeout=0.7)
    repeated = col.msgs["/clock"][before:]  # re-published while waiting
    assert len(repeated) >= 2 and all(messages.stamp_to_ns(c.clock) == 0 for c in repeated)
    assert spin_until(
        ros_executor,
        lambda: sim.count_publishers("tail_actuation") == 1 and col.traj.get_subscription_count() == 1,
    )
    col.traj.publish(_trajectory(0, 300_000_000))
    assert spin_until(ros_executor, lambda: sim.engine.waiting and sim.engine.t_ns > 0)
    assert sim.engine.t_ns < 300_000_000 and sim.engine.t_ns + sim.engine.dt_ns >= 300_000_000
    before = len(col.statuses())
    col.traj.publish(_trajectory(300_000_000, 600_000_000))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns > 300_000_000 and sim.engine.waiting)
    # what fish_sim published up to there reaches the collector too (a cycle or two later)
    assert spin_until(
        ros_executor,
        lambda: (
            col.msgs["joint_states"]
            and messages.stamp_to_ns(col.msgs["joint_states"][-1].header.stamp) > 300_000_000
        ),
    )
    js = col.msgs["joint_states"][-1]
    t = messages.stamp_to_ns(js.header.stamp) * 1e-9
    assert js.position[0] == pytest.approx(0.1 * math.sin(10.0 * t), abs=1e-9)
    assert any(s.level == DiagnosticStatus.OK for s in col.statuses()[before - 1 :])


def test_at_rest_until_a_trajectory_starting_later(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context, real_time_factor=1.0))
    assert spin_until(ros_executor, lambda: col.traj.get_subscription_count() == 1)
    start = sim.engine.t_ns + 300_000_000
    col.traj.publish(_trajectory(start, start + 2 * NS))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns > start + 100_000_000, timeout=10)
    for js in col.msgs["joint_states"]:
        t = messages.stamp_to_ns(js.header.stamp)
        want = 0.0 if t < start else 0.1 * math.sin(10.0 * t * 1e-9)
        assert js.position[0] == pytest.approx(want, abs=1e-9)


def test_actuation_rewriting_the_past_is_refused(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context, wait_for_actuation=True))
    assert spin_until(ros_executor, lambda: col.traj.get_subscription_count() == 1)
    col.traj.publish(_trajectory(0, 300_000_000))
    assert spin_until(ros_executor, lambda: sim.engine.waiting and sim.engine.t_ns > 0)
    held = list(sim.engine.buffer.samples)
    col.traj.publish(_trajectory(100_000_000, 600_000_000, omega=3.0))  # starts in the past
    spin_until(ros_executor, lambda: False, timeout=0.3)
    assert sim.engine.buffer.samples == held and sim.engine.buffer.end_ns == 300_000_000


def test_non_finite_state_stops_and_reset_recovers(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= NS // 5)
    good_steps = sim.engine.model.steps_on_trajectory
    # a blow-up: the compiled steps stop before a non-finite state, keeping the last good one
    sim.engine.model.steps_on_trajectory = lambda state, *a, **k: (list(state), 0, STEPS_NON_FINITE)
    assert spin_until(ros_executor, lambda: any(s.level == DiagnosticStatus.ERROR for s in col.statuses()))
    t, state = sim.engine.t_ns, list(sim.engine.state)
    assert all(math.isfinite(v) for v in state)
    spin_until(ros_executor, lambda: False, timeout=0.2)
    assert sim.engine.t_ns == t  # integration stopped
    for m in col.msgs["odom"]:
        assert math.isfinite(m.pose.pose.position.x) and math.isfinite(m.twist.twist.linear.x)
    sim.engine.model.steps_on_trajectory = good_steps
    res = _call(ros_executor, spin_until, col, Trigger, "/fish_sim/reset", Trigger.Request())
    assert res.success and sim.engine.failure is None
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= NS // 5)


def test_parameters_run_time_change(ros_context, ros_executor, nodes, spin_until):
    (sim,) = nodes(_sim(ros_context))
    r = sim.set_parameters([Parameter("fin.span", value=-1.0)])[0]
    assert not r.successful and "fin.span" in r.reason
    r = sim.set_parameters([Parameter("motor.amplitude", value=1.5)])[0]  # linkage cannot close
    assert not r.successful and "motor.amplitude" in r.reason
    r = sim.set_parameters([Parameter("linkage.solution", value="bent")])[0]
    assert not r.successful and "'exact'" in r.reason
    assert sim.set_parameters([Parameter("body.mass", value=5.0)])[0].successful
    spin_until(ros_executor, lambda: sim.engine.model.params["body.mass"] == 5.0)
    assert sim.engine.model.params["body.mass"] == 5.0  # rebuilt at the next step
    assert not sim.set_parameters([Parameter("publish_clock", value=False)])[0].successful  # read-only


def test_params_file(ros_context, repo_root, tmp_path):
    path = repo_root / "config" / "ucika1.yaml"
    sim = FishSim(context=ros_context, cli_args=["--ros-args", "--params-file", str(path)])
    try:
        assert sim.params == load_parameters(path)
    finally:
        sim.destroy_node()
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    drag:\n      cx: -0.5\n")
    with pytest.raises(InvalidParameterValueException, match="drag.cx"):
        FishSim(context=ros_context, cli_args=["--ros-args", "--params-file", str(bad)])


def test_use_sim_time_node_follows_clock(ros_context, ros_executor, nodes, spin_until):
    listener = Node(
        "listener", context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)]
    )
    nodes(listener)
    (sim,) = nodes(_sim(ros_context, end_time=0.6))
    assert spin_until(ros_executor, lambda: listener.get_clock().now().nanoseconds == 600_000_000, timeout=20)
    assert sim.engine.t_ns == 600_000_000


@pytest.mark.timing
def test_real_time_factor_paces_the_simulation(ros_context, ros_executor, nodes, spin_until):
    """End to end on the steady clock (the pacing itself: test_engine.py, on a fake clock)."""
    import time

    (sim,) = nodes(_sim(ros_context, real_time_factor=2.0))
    start = time.monotonic()
    spin_until(ros_executor, lambda: time.monotonic() - start > 1.0, timeout=2.0)
    assert 1.0 * NS < sim.engine.t_ns < 2.6 * NS  # about 2 s of sim time


def test_publish_rate_and_fixed_step_change_at_run_time(ros_context, ros_executor, nodes, spin_until):
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context, end_time=0.4, real_time_factor=2.0))
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= 100_000_000, timeout=20)
    sim.set_parameters(
        [Parameter("publish_rate", value=100.0), Parameter("integrator.fixed_step", value=0.001)]
    )
    t_change = sim.engine.t_ns
    assert spin_until(ros_executor, lambda: col.last_stamp() >= 400_000_000, timeout=20)
    stamps = [messages.stamp_to_ns(m.header.stamp) for m in col.msgs["odom"]]
    late = [s for s in stamps if s > t_change + 20_000_000]
    assert len(late) > 5 and all(b - a == 10_000_000 for a, b in zip(late, late[1:]))  # 100 Hz
    assert sim.engine.dt_ns == 1_000_000 and sim.engine.t_ns == 400_000_000


@pytest.mark.timing
@pytest.mark.parametrize("idle", ["paused", "waiting for tail_actuation", "finished"])
def test_an_idle_fish_sim_as_fast_as_possible_does_not_spin(
    ros_context, ros_executor, nodes, spin_until, idle
):
    """As fast as possible (real_time_factor 0) a paused, waiting or finished fish_sim uses
    almost no CPU: its update timer slows to IDLE_PERIOD (a period of 0 would take a whole
    core doing nothing), and what ends the idleness restores it at once."""
    import time

    params = {
        "paused": {"start_paused": True},
        "waiting for tail_actuation": {"wait_for_actuation": True},
        "finished": {"end_time": 0.2},
    }[idle]
    col, sim = nodes(Collector(context=ros_context), _sim(ros_context, **params))
    if idle == "finished":
        assert spin_until(ros_executor, lambda: sim.engine.finished)
    spin_until(ros_executor, lambda: False, timeout=0.3)
    cpu, wall = time.process_time(), time.monotonic()
    spin_until(ros_executor, lambda: False, timeout=1.5)
    used = (time.process_time() - cpu) / (time.monotonic() - wall)
    assert used < 0.3, f"{idle}: {used:.0%} of a core while idle"
    assert sim.timer.timer_period_ns == round(sim.engine.IDLE_PERIOD * NS)
    t_idle = sim.engine.t_ns
    if idle == "paused":
        res = _call(ros_executor, spin_until, col, SetBool, "/fish_sim/pause", SetBool.Request(data=False))
        assert res.success
    elif idle == "waiting for tail_actuation":
        col.traj.publish(_trajectory(0, NS))
    else:
        sim.set_parameters([Parameter("end_time", value=1.0)])
    assert spin_until(ros_executor, lambda: sim.engine.t_ns >= t_idle + NS // 2, timeout=5)
    assert sim.timer.timer_period_ns in (0, round(sim.engine.IDLE_PERIOD * NS))


def test_live_tf_places_every_link_with_the_frame_prefix(ros_context):
    """fish_sim's /tf and /tf_static where tf2_msgs is installed (here a stand-in publisher
    and message class when it is not): every URDF link placed from world, base_link at the
    state's pose, the fin's origin at the model's F, every frame prefixed."""
    import xml.etree.ElementTree as ET

    from ucika_ros.bridge.tf import place_links
    from ucika_ros.bridge.urdf import robot_description

    sim = FishSim(
        context=ros_context,
        parameter_overrides=[
            Parameter("frame_prefix", value="fish3/"),
            Parameter("start_paused", value=True),
        ],
    )
    try:
        sent = []

        class Publisher:
            def publish(self, msg):
                sent.append(msg)

        sim.tf._pub = sim.tf._static_pub = Publisher()
        sim.tf._message = lambda transforms: transforms
        sim.publish_description()  # /tf_static
        engine = sim.engine
        state = [0.3, -0.2, 0.4, 0.1, 0.0, 0.0, 0.0, 0.0]
        sample = (0.12, 0.5, 0.0)
        sim._publish_tf(1_000_000_000, state, sample)
        static, live = sent
        tree = {
            t.child_frame_id: (
                t.header.frame_id,
                (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z),
                (
                    t.transform.rotation.x,
                    t.transform.rotation.y,
                    t.transform.rotation.z,
                    t.transform.rotation.w,
                ),
            )
            for t in static + live
        }
        assert all(t.header.stamp.sec == 1 for t in live)
        links = [
            "fish3/" + link.get("name") for link in ET.fromstring(robot_description(sim.params)).iter("link")
        ]
        placed = place_links(links, tree.get, "world")
        assert set(placed) == set(links)
        assert placed["fish3/base_link"][0] == pytest.approx((0.3, -0.2, 0.0), abs=1e-12)
        f = engine.model.kinematics(state, sample).points["F"]
        assert placed["fish3/caudal_fin"][0][:2] == pytest.approx(tuple(f), abs=1e-9)
    finally:
        sim.destroy_node()


def test_tail_actuation_from_bytes_and_from_objects_ends_in_the_same_engine_state(ros_context):
    """fish_sim reads tail_actuation's bytes itself (bridge/cdr.py) and takes a message object
    through the same checks: fed the same bytes either way (accepted, continued, refused for
    each reason), both engines hold the same points, bit for bit, and said the same."""
    import random
    import struct

    from rclpy.serialization import deserialize_message, serialize_message
    from test_faults_flood import count_logs
    from trajectory_msgs.msg import JointTrajectoryPoint

    def changed(msg, change):
        msg = deserialize_message(serialize_message(msg), JointTrajectory)
        change(msg)
        return msg

    def unusual(msg):
        rng = random.Random(3)
        msg.points = [
            JointTrajectoryPoint(
                positions=[0.01] * rng.randrange(0, 3),
                velocities=[0.0] * rng.randrange(0, 3),
                accelerations=[0.0],
                effort=[1.0] * rng.randrange(0, 3),
                time_from_start=p.time_from_start,
            )
            for p in msg.points
        ]

    def point(msg, index, **fields):
        for name, value in fields.items():
            setattr(msg.points[index], name, value)

    steps = [
        (_trajectory(0, NS // 2), 20),
        (_trajectory(NS // 4, NS, omega=7.0), 30),  # continues it, from before its end
        (changed(_trajectory(NS // 2, 2 * NS), lambda m: setattr(m, "joint_names", ["other"])), 0),
        (changed(_trajectory(NS // 2, 2 * NS), lambda m: point(m, 3, positions=[math.nan])), 0),
        (changed(_trajectory(NS // 2, 2 * NS), lambda m: point(m, 5, velocities=[math.inf])), 0),
        (changed(_trajectory(NS // 2, 2 * NS), lambda m: point(m, 2, positions=[4.0])), 0),  # range
        (changed(_trajectory(NS // 2, 2 * NS), unusual), 0),
        (
            changed(
                _trajectory(NS // 2, 2 * NS),
                lambda m: point(m, 4, time_from_start=m.points[3].time_from_start),
            ),
            0,
        ),
        (_trajectory(3 * NS, 4 * NS), 0),  # a gap
        (_trajectory(0, NS // 10), 0),  # stale
        (_trajectory(NS // 20, 2 * NS), 0),  # rewrites the past
        (changed(_trajectory(NS // 2, 2 * NS), lambda m: setattr(m, "points", [])), 0),
        (_trajectory(NS, 2 * NS, step=1_000_000), 40),
    ]
    from_bytes, from_objects = (_sim(ros_context, real_time_factor=1.0) for _ in range(2))  # not spun
    try:
        logs = [count_logs(from_bytes), count_logs(from_objects)]

        def state(sim):
            buffer = sim.engine.buffer
            samples = [struct.pack("<3d", *s) for s in buffer.samples]
            return (
                sim.engine.t_ns,
                list(buffer.times),
                samples,
                buffer.rest_before_start,
                sim.engine.driver_seen,
            )

        said = []
        for msg, advance in steps:
            before = len(logs[0].calls["warning"])
            data = serialize_message(msg)
            for sim in (from_bytes, from_objects):
                sim._warned.clear()  # every refusal said
            from_bytes.on_actuation_data(data)
            from_objects.on_actuation(deserialize_message(data, JointTrajectory))
            assert state(from_bytes) == state(from_objects)
            assert logs[0].calls == logs[1].calls
            said.append(len(logs[0].calls["warning"]) > before)
            for sim in (from_bytes, from_objects):
                assert sim.engine.advance(advance) == advance
        assert said == [False] * 2 + [True] * 9 + [False] * 2, logs[0].calls  # each refusal was said
        assert len(from_bytes.engine.buffer.times) > 100 and from_bytes.engine.t_ns > 0
    finally:
        from_bytes.destroy_node()
        from_objects.destroy_node()


def test_undecodable_tail_actuation_bytes_are_one_warning_and_other_encodings_go_to_rclpy(
    ros_context, monkeypatch
):
    """Bytes that cannot be read (cut short, an impossible nanosec or length) are refused with
    the one warning, never an exception out of the callback; a message in another encoding
    than plain CDR is left to rclpy's decoding."""
    from rclpy.serialization import deserialize_message, serialize_message
    from test_faults_flood import count_logs

    import ucika_ros.nodes.fish_sim as fish_sim
    from ucika_ros.bridge.cdr import joint_trajectory

    sim = _sim(ros_context, real_time_factor=1.0)  # not spun
    try:
        log = count_logs(sim)
        data = bytes(serialize_message(_trajectory(0, NS // 2)))
        stamp_nanosec = bytearray(data)
        stamp_nanosec[8:12] = (10**9).to_bytes(4, "little")
        positions = bytearray(data)  # the first point's, after the point count (at 48)
        positions[52:56] = (10**6).to_bytes(4, "little")
        # serialize_message returns bytes past the message, which ends with its 51st point
        end = 52 + 60 + 50 * 56
        assert len(joint_trajectory(data[:end]).points) == 51
        # (bytes cut before the point count are refused for their size, unreadable: _too_big)
        for bad in (data[:60], data[: end // 2], data[: end - 1], bytes(stamp_nanosec), bytes(positions)):
            sim._warned.clear()
            before = len(log.calls["warning"])
            sim.on_actuation_data(bad)
            said = log.calls["warning"][before:]
            assert len(said) == 1 and said[0].startswith("ignoring tail_actuation that cannot be decoded"), (
                said
            )
        assert not sim.engine.driver_seen
        decoded = []

        def rclpy_decodes(raw, kind):
            decoded.append(raw)
            return deserialize_message(raw, kind)

        monkeypatch.setattr(fish_sim, "deserialize_message", rclpy_decodes)
        sim.on_actuation_data(data)  # plain CDR: read here
        assert decoded == [] and sim.engine.driver_seen
        held = list(sim.engine.buffer.times)
        other = b"\x00\x03" + data[2:]  # a parameter list: rclpy's to decode
        sim.on_actuation_data(other)
        assert decoded == [other] and sim.engine.buffer.times == held
    finally:
        sim.destroy_node()
