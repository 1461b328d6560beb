"""The nodes' main(): start as processes (as ros2 run does), shut down cleanly on Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy")


@pytest.mark.parametrize("module", ["ucika_ros.nodes.fish_sim", "ucika_ros.nodes.motor_driver"])
def test_main_runs_and_stops_on_sigint(module, repo_root):
    env = dict(os.environ)  # the conftest's loopback DDS and domain id
    env["PYTHONPATH"] = str(repo_root) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", module, "--ros-args", "--params-file",
         str(repo_root / "config" / "ucika1.yaml"), "-p", "diagnostics_period:=0.2"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)
        assert proc.poll() is None, proc.communicate()[1]
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err, err


def test_main_refuses_a_bad_params_file(repo_root, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    motor:\n      amplitude: 1.5\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo_root) + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-m", "ucika_ros.nodes.fish_sim", "--ros-args",
                           "--params-file", str(bad)], env=env, capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode == 2
    assert "fish_sim: error:" in proc.stderr and "motor.amplitude" in proc.stderr
    assert "Traceback" not in proc.stderr
