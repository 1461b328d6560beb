"""The initial pose: ``ucika simulate --initial-pose X,Y,YAW``, ``ucika run --initial-pose`` and
fish_sim's ``initial_pose.*`` parameters, all against the model's ``simulate(initial_pose=)``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ucika_ros.cli.main import main
from ucika_ros.model import load_parameters, simulate

POSE = (0.5, -0.25, 2.0)


@pytest.mark.parametrize("text", ["1,2", "1,2,3,4", "a,0,0", "nan,0,0", "0,inf,0", "", "1;2;3"])
def test_a_bad_initial_pose_is_one_line_naming_the_option(tmp_path, capsys, text):
    assert main(["simulate", "--duration", "1", "--bag", str(tmp_path / "b"), f"--initial-pose={text}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--initial-pose" in err[0] and "X,Y,YAW" in err[0], err
    assert not (tmp_path / "b").exists()
    assert main(["run", "--duration", "1", "--no-bag", f"--initial-pose={text}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ucika run: error: --initial-pose" in err[0], err


@pytest.mark.ros
def test_simulate_writes_the_run_from_the_initial_pose(tmp_path, capsys):
    pytest.importorskip("rclpy")
    from ucika_ros.bag import open_bag

    bag = tmp_path / "b"
    assert (
        main(
            [
                "simulate",
                "--duration",
                "4",
                "--rate",
                "20",
                "--bag",
                str(bag),
                "--initial-pose=" + ",".join(map(str, POSE)),
                "--profile",
                "paper",
                "--no-progress",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "mechanical power P_m" in out and "Froude efficiency" in out and "energy residual" in out
    expected = simulate(load_parameters(profile="paper"), duration=4.0, output_rate=20.0, initial_pose=POSE)
    odom = [msg for _, msg in open_bag(bag).decoded("/odom")]
    first, last = odom[0].pose.pose, odom[-1].pose.pose
    assert (first.position.x, first.position.y) == pytest.approx(POSE[:2], abs=1e-12)
    assert 2.0 * math.atan2(first.orientation.z, first.orientation.w) == pytest.approx(POSE[2], abs=1e-12)
    assert (last.position.x, last.position.y) == pytest.approx((expected.x[-1], expected.y[-1]), abs=1e-9)
    # it swims along its initial heading, not along +x
    heading = math.atan2(last.position.y - POSE[1], last.position.x - POSE[0])
    assert abs(math.remainder(heading - POSE[2], 2 * math.pi)) < 0.3


@pytest.mark.ros
def test_fish_sim_starts_and_resets_at_its_initial_pose(ros_context, ros_executor, spin_until):
    pytest.importorskip("rclpy")
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from ucika_ros.nodes.fish_sim import FishSim

    sim = FishSim(
        context=ros_context,
        parameter_overrides=[Parameter("real_time_factor", value=0.0), Parameter("end_time", value=0.2)]
        + [Parameter(f"initial_pose.{axis}", value=v) for axis, v in zip(("x", "y", "yaw"), POSE)],
    )
    ros_executor.add_node(sim)
    try:
        assert list(sim.engine.state[:3]) == list(POSE) and not any(sim.engine.state[3:])
        assert sim.initial_pose == POSE
        d = sim.describe_parameter("initial_pose.yaw")
        assert d.floating_point_range[0].to_value == pytest.approx(2 * math.pi)
        for bad in (math.nan, 7.0):
            assert not sim.set_parameters([Parameter("initial_pose.yaw", value=bad)])[0].successful
        assert sim.set_parameters([Parameter("initial_pose.x", value=-3.0)])[0].successful
        client = sim.create_client(Trigger, "~/reset")
        assert spin_until(ros_executor, client.service_is_ready)
        future = client.call_async(Trigger.Request())
        assert spin_until(ros_executor, future.done)
        assert future.result().success and "x -3 m" in future.result().message
        assert list(sim.engine.state[:3]) == [-3.0, POSE[1], POSE[2]]
    finally:
        sim.destroy_node()


@pytest.mark.ros
def test_the_graph_from_an_initial_pose_matches_the_offline_model(ros_domain_id):
    pytest.importorskip("rclpy")
    from ucika_ros.nodes.graph import run_graph

    # both with the profile's soft start (motor_driver ramps as the offline model does)
    params = load_parameters()
    result = run_graph(duration=2.0, timeout=60, domain_id=ros_domain_id, initial_pose=POSE)
    offline = simulate(params, duration=2.0, method="rkf45_fixed", output_rate=50.0, initial_pose=POSE)
    index = {round(t * 50): i for i, t in enumerate(offline.t)}
    rows = [index[round(t * 50)] for t in result.t]
    assert result.x[0] == pytest.approx(POSE[0]) and result.y[0] == pytest.approx(POSE[1])
    assert np.max(np.abs(result.x - offline.x[rows])) < 1e-6
    assert np.max(np.abs(result.y - offline.y[rows])) < 1e-6
