"""The tail_actuation path (motor_driver -> fish_sim), each row against a baseline in the same run.

    source scripts/env.sh && python benchmarks/bench_actuation.py [--messages 1000] [--repeat 3]
        [--baseline-tree DIR] [--runs 3]

Rows:

* read: fish_sim's reading of a tail_actuation's bytes (``bridge.cdr.joint_trajectory``)
  against rclpy's ``deserialize_message`` and ``messages.trajectory_points`` of the object
  (what fish_sim did before), over ``--messages`` messages of 5-25 points as motor_driver
  sends them (``messages.SerializedTrajectories``), best of ``--repeat``;
* layouts: motor_driver's trajectory layouts for n = 1..64 points, derived from the 3
  points' (``SerializedTrajectories.layout``, the base layout included) against each count
  located by the serializer (``SerializedTrajectories.located``, the way before);
* run: with ``--baseline-tree DIR`` (another commit's files, e.g. from ``git archive``),
  ``ucika run --duration 40 --no-bag`` as a process on this tree and on DIR, alternating,
  ``--runs`` each (wall time, the graph's own as it prints it, and the process's CPU time,
  user + system, which load disturbs less).

Ratios are baseline time / new time. The load average is printed with the table: on a
shared machine compare the ratios, not the times.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _messages(count: int, seed: int = 1) -> list[bytes]:
    """``count`` tail_actuation messages of 5-25 points, as motor_driver serialises them."""
    from ucika_ros.bridge import messages

    trajectories = messages.SerializedTrajectories()
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        n = rng.randrange(5, 26)
        stamp = rng.randrange(0, 40) * 10**9 + rng.randrange(10**9)
        times = [stamp + 20_000_000 * k for k in range(n)]
        samples = [(rng.uniform(-0.3, 0.3), rng.uniform(-3, 3), rng.uniform(-40, 40)) for _ in range(n)]
        data = trajectories(stamp, times, samples)
        assert isinstance(data, bytes)
        out.append(data)
    return out


def _best(func, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def row_read(count: int, repeat: int) -> dict:
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    from ucika_ros.bridge import messages
    from ucika_ros.bridge.cdr import joint_trajectory

    data = _messages(count)
    for one in data:  # the same points either way
        assert joint_trajectory(one) == messages.trajectory_points(deserialize_message(one, JointTrajectory))
    new = _best(lambda: [joint_trajectory(one) for one in data], repeat)
    old = _best(
        lambda: [messages.trajectory_points(deserialize_message(one, JointTrajectory)) for one in data],
        repeat,
    )
    return {"read_s": new, "read_rclpy_s": old, "messages": count}


def row_layouts(repeat: int) -> dict:
    from ucika_ros.bridge import messages

    def derived() -> None:
        trajectories = messages.SerializedTrajectories()
        for n in range(1, 65):
            trajectories.layout(n)
        assert trajectories._pattern, "no derived layouts: the base layout has no fixed stride"

    def located() -> None:
        trajectories = messages.SerializedTrajectories()
        for n in range(1, 65):
            assert trajectories.located(n) is not None

    derived()  # imports, typesupport loaded
    return {"layouts_s": _best(derived, repeat), "layouts_located_s": _best(located, repeat)}


def _ucika_run(tree: Path) -> tuple[float, float, float]:
    """(wall [s], the graph's wall as printed [s], CPU of the process, user + system [s])."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    argv = [sys.executable, "-m", "ucika_ros.cli", "run", "--duration", "40", "--no-bag", "--no-progress"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    if out.returncode != 0:
        raise RuntimeError(f"ucika run on {tree}: exit {out.returncode}: {out.stderr[-800:]}")
    match = re.search(r"^wall time\s+([0-9.]+)", out.stdout, re.M)
    return wall, float(match.group(1)) if match else float("nan"), cpu


def row_run(baseline: Path, runs: int) -> dict:
    new, old = [], []
    for _ in range(runs):  # alternating: both see the same load
        new.append(_ucika_run(ROOT))
        old.append(_ucika_run(baseline))
    return {"run": new, "run_baseline": old}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline-tree", metavar="DIR", help="also time `ucika run` on DIR's code")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} cores")
    read = row_read(args.messages, args.repeat)
    layouts = row_layouts(args.repeat)
    rows = [
        "| row | new | baseline (same run) | ratio |",
        "| --- | --- | --- | --- |",
        f"| read {read['messages']} tail_actuation (5-25 points) | {read['read_s'] * 1e3:.1f} ms | "
        f"{read['read_rclpy_s'] * 1e3:.1f} ms rclpy deserialize_message | "
        f"{read['read_rclpy_s'] / read['read_s']:.1f}x |",
        f"| trajectory layouts n = 1..64 | {layouts['layouts_s'] * 1e3:.1f} ms derived | "
        f"{layouts['layouts_located_s'] * 1e3:.1f} ms each located | "
        f"{layouts['layouts_located_s'] / layouts['layouts_s']:.1f}x |",
    ]
    if args.baseline_tree:
        run = row_run(Path(args.baseline_tree).resolve(), args.runs)
        for k, what in enumerate(("wall", "graph wall", "process CPU")):
            new = sorted(r[k] for r in run["run"])
            old = sorted(r[k] for r in run["run_baseline"])
            rows.append(
                f"| `ucika run --duration 40 --no-bag`, {what} | "
                + ", ".join(f"{v:.2f}" for v in new)
                + " s | "
                + ", ".join(f"{v:.2f}" for v in old)
                + f" s | {old[0] / new[0]:.2f}x (best), {old[len(old) // 2] / new[len(new) // 2]:.2f}x (median) |"
            )
    print("\n".join(rows))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
