"""The node graph over DDS: same trajectory as the offline model; torque -> eq. 22 frequency."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from ucika_ros.bridge import messages  # noqa: E402
from ucika_ros.model import MotorCurve, TorqueSchedule, load_parameters, simulate  # noqa: E402
from ucika_ros.nodes.fish_sim import FishSim  # noqa: E402
from ucika_ros.nodes.graph import run_graph  # noqa: E402
from ucika_ros.nodes.motor_driver import MotorDriver  # noqa: E402

NS = 1_000_000_000


def test_graph_matches_offline_fixed_step_model(ros_domain_id):
    # both with the profile's soft start (scenario.ramp_time: 2 s of amplitude ramp)
    params = load_parameters()
    assert params["scenario.ramp_time"] > 0
    torque = params["scenario.torque"]
    result = run_graph(duration=3.0, torque=torque, timeout=60, domain_id=ros_domain_id)
    offline = simulate(params, duration=3.0, torque=torque, method="rkf45_fixed", output_rate=50.0)
    assert result.t[-1] == pytest.approx(3.0, abs=1e-12)
    index = {round(t * 50): i for i, t in enumerate(offline.t)}
    rows = [index[round(t * 50)] for t in result.t]
    assert len(rows) >= 140
    assert np.max(np.abs(result.x - offline.x[rows])) < 1e-6
    assert np.max(np.abs(result.y - offline.y[rows])) < 1e-6
    yaw_err = np.angle(np.exp(1j * (result.yaw - offline.yaw[rows])))
    assert np.max(np.abs(yaw_err)) < 1e-6
    assert abs(result.x[-1] - offline.x[-1]) < 1e-6 and abs(result.y[-1] - offline.y[-1]) < 1e-6
    assert result.x[-1] > 0.008  # it swims forward (0.0123 m in 3 s, calibrated, with its 2 s soft start)


class TorqueHarness(Node):
    def __init__(self, **kwargs):
        super().__init__("harness", **kwargs)
        self.pub = self.create_publisher(Float64, "/motor_torque", 10)
        self.joints: list[JointState] = []
        self.create_subscription(JointState, "joint_states", self.joints.append, 1000)


def test_motor_torque_sets_the_tail_frequency(ros_context, ros_executor, spin_until):
    # motor_driver starts the tail at full amplitude: scenario.ramp_time is the offline scenario's
    params = load_parameters().replace({"scenario.ramp_time": 0.0})
    curve = MotorCurve.from_parameters(params)
    amplitude = params["motor.amplitude"]
    sim = FishSim(
        context=ros_context,
        parameter_overrides=[
            Parameter("real_time_factor", value=0.0),
            Parameter("wait_for_actuation", value=True),
        ],
    )
    driver = MotorDriver(
        context=ros_context, parameter_overrides=[Parameter("scenario.ramp_time", value=0.0)]
    )
    harness = TorqueHarness(context=ros_context)
    nodes = (sim, driver, harness)
    try:
        for n in nodes:
            ros_executor.add_node(n)
        assert spin_until(ros_executor, lambda: harness.pub.get_subscription_count() == 1)
        harness.pub.publish(Float64(data=1.0))
        assert spin_until(ros_executor, lambda: sim.engine.t_ns >= NS, timeout=20)
        harness.pub.publish(Float64(data=6.0))
        assert spin_until(ros_executor, lambda: driver.command == 6.0 and driver.pending_omega is None)
        effect = driver.last_effect_ns
        # the latency rule: the end of what was already sent, horizon - refill .. horizon ahead
        t_cmd = driver.last_command_clock_ns  # the last /clock the driver had seen
        assert driver.low_water_ns <= effect - t_cmd <= driver.horizon_ns + driver.grid_ns
        end = effect + NS
        sim.set_parameters([Parameter("end_time", value=end * 1e-9)])
        # A subscriber gets one message per executor cycle: wait until it has caught up.
        assert spin_until(
            ros_executor,
            lambda: harness.joints and messages.stamp_to_ns(harness.joints[-1].header.stamp) >= end,
            timeout=20,
        )
        w1, w2 = (2 * math.pi * curve.frequency(q) for q in (1.0, 6.0))
        assert w1 / (2 * math.pi) == pytest.approx(2.667 - 0.366, rel=1e-12)  # eq. 22
        e = effect * 1e-9
        for js in harness.joints:
            t = messages.stamp_to_ns(js.header.stamp) * 1e-9
            phase = w1 * t if t < e else w1 * e + w2 * (t - e)
            omega = w1 if t < e else w2
            assert js.position[0] == pytest.approx(amplitude * math.sin(phase), abs=1e-9)
            assert js.velocity[0] == pytest.approx(amplitude * omega * math.cos(phase), abs=1e-7)
        # The same run offline: the schedule changes at the effect time. (The nodes put a
        # stage time that rounds to the change point after the change; 1 ps earlier makes
        # the offline float comparison do the same.)
        assert spin_until(ros_executor, lambda: sim.engine.t_ns == end)
        schedule = TorqueSchedule([0.0, e - 1e-12], [1.0, 6.0])
        off = simulate(params, duration=end * 1e-9, torque=schedule, method="rkf45_fixed", output_rate=50.0)
        final = [
            off.x[-1],
            off.y[-1],
            off.yaw[-1],
            off.fin_angle[-1],
            off.x_rate[-1],
            off.y_rate[-1],
            off.yaw_rate[-1],
            off.fin_rate[-1],
        ]
        assert max(abs(a - b) for a, b in zip(sim.engine.state, final)) < 1e-6
        stamps = [messages.stamp_to_ns(js.header.stamp) for js in harness.joints]
        assert stamps == sorted(stamps) and stamps[-1] == end and len(stamps) >= round(50 * end * 1e-9)
    finally:
        for n in nodes:
            n.destroy_node()


def test_ucika_run_prints_the_table(capsys):
    from ucika_ros.cli.main import main

    assert main(["run", "--duration", "1.0", "--no-progress", "--no-bag"]) == 0
    out = capsys.readouterr().out
    assert out.strip()  # the reproduction table or the summary


def test_ucika_run_records_a_bag(tmp_path, capsys):
    pytest.importorskip("ucika_ros.nodes.recorder")
    from ucika_ros.bag import open_bag
    from ucika_ros.cli.main import main

    bag = tmp_path / "run"
    assert main(["run", "--duration", "1.0", "--bag", str(bag), "--no-progress"]) == 0
    counts: dict[str, int] = {}
    for msg in open_bag(bag).messages():
        counts[msg.topic] = counts.get(msg.topic, 0) + 1
    assert counts["/odom"] == 51  # 0, 0.02, ..., 1.0 s: nothing missed
    assert counts["/motor_torque"] == 1 and counts["/tail_actuation"] >= 1
    assert counts["/clock"] >= 51


def test_ucika_run_records_into_bags_by_default(tmp_path, capsys, monkeypatch):
    from pathlib import Path

    from ucika_ros.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["run", "--duration", "1.0", "--no-progress"]) == 0
    runs = sorted((tmp_path / "bags").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith("run_")
    assert (runs[0] / "metadata.yaml").is_file()
    assert f"bag: {Path('bags') / runs[0].name}" in capsys.readouterr().out


@pytest.mark.parametrize("duration", [0.51, 0.5123])
def test_a_run_off_the_publish_grid_ends_at_its_last_tick(tmp_path, ros_domain_id, duration):
    """A duration off the 20 ms publish grid (0.51 s), or off the 5 ms step (0.5123 s), hung
    run_graph: it waited for a tick stamped at the duration itself, which never comes. It
    ends at the last tick before it, with that tick recorded (the drain's count of it)."""
    bag = tmp_path / "bag"
    result = run_graph(duration=duration, timeout=60, domain_id=ros_domain_id, bag=bag)
    assert result.t[-1] == pytest.approx(0.50, abs=1e-12) and len(result.t) == 26
    from ucika_ros.bag import open_bag

    odom = [m.log_time for m in open_bag(bag).messages("/odom")]
    assert len(odom) == 26 and odom[-1] == 500_000_000
    # without the monitor: the final state, at the last step at or before the duration
    alone = run_graph(duration=duration, timeout=60, domain_id=ros_domain_id, monitor=False)
    assert alone.t[-1] == pytest.approx(0.51, abs=1e-12)


def test_a_run_shorter_than_one_step_is_refused(ros_domain_id, ros_context, ros_executor, capsys):
    """Shorter than one integration step, no tick would be published: a clear error, not a
    run that waits for one, and no node of the refused run left behind (a fish_sim left
    publishing /clock in the domain disturbed the tests after it)."""
    import time

    with pytest.raises(ValueError, match="shorter than one integration step"):
        run_graph(duration=0.001, timeout=60, domain_id=ros_domain_id)
    probe = Node("probe", context=ros_context)
    ros_executor.add_node(probe)
    end = time.monotonic() + 0.5  # what discovery would find of a node left behind
    while time.monotonic() < end:
        ros_executor.spin_once(timeout_sec=0.05)
    assert probe.count_publishers("/clock") == 0 and "fish_sim" not in probe.get_node_names()
    from ucika_ros.cli.main import main

    assert main(["run", "--duration", "0.001", "--no-bag", "--no-progress"]) == 2
    assert "shorter than one integration step" in capsys.readouterr().err


def test_a_world_of_fish_off_the_publish_grid_ends_at_the_leaders_last_tick(tmp_path, ros_domain_id):
    """Several fish, 0.51 s: the others step on the first fish's /clock, whose last tick is
    at 0.50 s, so they never reach the end of their own run. The world ends there, every
    fish's last tick in the bag."""
    bag = tmp_path / "bag"
    result = run_graph(duration=0.51, fish=2, timeout=60, domain_id=ros_domain_id, bag=bag)
    assert [r.t[-1] for r in result.fleet] == [pytest.approx(0.50, abs=1e-12)] * 2
    from ucika_ros.bag import open_bag

    opened = open_bag(bag)
    for ns in ("/fish1", "/fish2"):
        assert [m.log_time for m in opened.messages(f"{ns}/odom")][-1] == 500_000_000
