"""``ucika run``: the ROS 2 node graph (fish_sim + motor_driver) in one process, as fast as possible."""

from __future__ import annotations

import argparse
import math
import sys

from ucika_ros.cli import termination
from ucika_ros.cli.errors import UserError
from ucika_ros.cli.model_options import (
    add_initial_pose_argument,
    add_model_arguments,
    initial_pose,
    model_parameters,
)
from ucika_ros.cli.parallel_options import add_progress_argument

#: The line ``ucika --help`` shows for this command (read without building its parser).
HELP = "run fish_sim and motor_driver as ROS 2 nodes in one process"
#: The program ends without the interpreter's teardown once ``run`` has returned
#: (cli/main.py): run_graph has closed the bag and shut rclpy down by then.
EXIT_WITHOUT_TEARDOWN = True


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "run",
        help=HELP,
        description="Starts fish_sim, motor_driver and a scenario node publishing a constant "
        "/motor_torque as real ROS 2 nodes in one process (DDS on loopback only), "
        "runs as fast as possible until the sim time reaches the duration, records "
        "the run with the recorder node into bags/run_<date>_<time>/ (a rosbag2 "
        "MCAP bag) and prints the reproduction table. See docs/nodes.md.",
    )
    parser.add_argument(
        "--duration", type=float, metavar="S", help="seconds of sim time (default: scenario.duration)"
    )
    parser.add_argument(
        "--torque",
        type=float,
        nargs="+",
        metavar="T",
        help="constant motor torque [N m] (default: scenario.torque); with --fish N, one for every "
        "fish or one per fish",
    )
    parser.add_argument(
        "--fish",
        type=int,
        default=1,
        metavar="N",
        help="N fish in one world (namespaces fish1..fishN, frames fishK/odom, fishK/base_link, one "
        "/clock; docs/nodes.md, 'Many fish in one world'; default 1: the lone fish)",
    )
    parser.add_argument(
        "--fish-spacing",
        type=float,
        default=None,
        metavar="M",
        help="metres between neighbouring fish along y at the start (default 1.0)",
    )
    add_model_arguments(parser, what="ROS 2 params file of the nodes")
    add_initial_pose_argument(parser)
    parser.add_argument(
        "--bag", metavar="DIR", help="where the recorder writes the bag (default: bags/run_<date>_<time>)"
    )
    parser.add_argument("--no-bag", action="store_true", help="do not record the run")
    parser.add_argument(
        "--log-time",
        choices=("header", "receive"),
        default="header",
        help="bag log times: 'header' (stamped messages at their header stamp in sim time: an even "
        "replay; default) or 'receive' (every message at its receipt on /clock, as ros2 bag record)",
    )
    parser.add_argument(
        "--real-time-factor",
        type=float,
        default=0.0,
        metavar="F",
        help="pace the simulation (default 0: as fast as possible)",
    )
    add_progress_argument(parser)
    parser.set_defaults(func=run)
    return parser


def _summary(result) -> str:
    t, x, y = result.t, result.x, result.y
    dist = float(math.hypot(x[-1] - x[0], y[-1] - y[0]))
    span = t[-1] - t[0]
    rows = [
        ("sim time", f"{t[-1]:.3f}", "s"),
        ("torque", f"{result.torque:.6g}", "N m"),
        ("final x", f"{x[-1]:.6f}", "m"),
        ("final y", f"{y[-1]:.6f}", "m"),
        ("final yaw", f"{result.yaw[-1]:.6f}", "rad"),
        ("mean speed (displacement)", f"{dist / span:.6f}" if span > 0 else "n/a", "m/s"),
        ("mean surge", f"{float(result.surge.mean()):.6f}", "m/s"),
        *_power_rows(result.power),
        ("wall time", f"{result.wall_time:.3f}", "s"),
        ("real-time factor", f"{result.real_time_factor:.1f}", "x"),
    ]
    return "\n".join(f"{name:<28}{value:>14}  {unit}" for name, value, unit in rows)


def _power_rows(power: dict) -> list[tuple[str, str, str]]:
    """fish_sim's power budget over its last power_window (docs/nodes.md), as summary rows."""
    rows = []
    for key, label in (
        ("mechanical_power [W]", "mechanical power P_m"),
        ("wake_power [W]", "wake power P_wake"),
        ("drag_power [W]", "drag power P_drag"),
        ("thrust [N]", "thrust T"),
        ("froude_efficiency", "Froude efficiency T U/P_m"),
        ("cost_of_transport", "cost of transport"),
        ("energy_residual [W]", "energy residual, mean |r|"),
    ):
        if key not in power:
            continue
        value = power[key]
        unit = key.partition("[")[2].rstrip("]") or "-"
        rows.append((label, value if isinstance(value, str) else f"{value:.6g}", unit))
    if rows and not isinstance(power.get("power_window [s]"), str):
        end = power["power_window_end [s]"]
        rows.insert(0, ("power window", f"{end - power['power_window [s]']:.2f}-{end:.2f}", "s"))
    return rows


def _table(result) -> str:
    """The reproduction table (ucika_ros.analysis.reproduce) when the run allows it (the
    metrics need enough cycles), then a summary of the run."""
    parts = []
    try:
        from ucika_ros.analysis.reproduce import format_table, reproduce, unsettled_note

        table = reproduce(result.params, result)
        note = unsettled_note(
            table, f"profile {result.params.profile}" if result.params.profile else "this run"
        )
        parts.append(format_table(table) + (f"\n{note}" if note else ""))
    except ImportError:
        pass
    except Exception as err:  # too short a run for the metrics, ...
        parts.append(f"(no reproduction table: {err})")
    parts.append(_summary(result))
    return "\n\n".join(parts)


def run(args) -> int:
    from ucika_ros.nodes.graph import recorder_available, run_graph
    from ucika_ros.nodes.runner import check_params_file

    params = model_parameters(args)
    if args.params:
        check_params_file(args.params)  # what the nodes' rcl parser would refuse, in one line
    pose = initial_pose(args)
    duration = params["scenario.duration"] if args.duration is None else args.duration
    if not (math.isfinite(duration) and 0 < duration < 2**31):
        raise UserError(
            f"--duration {duration!r}: allowed: a finite number of seconds > 0 and below 2**31 "
            "(the seconds of a ROS time stamp are an int32)"
        )
    from ucika_ros.nodes.fleet import MAX_FISH

    if not 1 <= args.fish <= MAX_FISH:
        raise UserError(f"--fish {args.fish}: allowed: an integer from 1 to {MAX_FISH}")
    if args.fish_spacing is not None and not math.isfinite(args.fish_spacing):
        raise UserError(f"--fish-spacing {args.fish_spacing!r}: allowed: a finite number of metres")
    torques = args.torque
    for t in torques or ():
        if not math.isfinite(t):
            raise UserError(f"--torque {t!r}: allowed: a finite number [N m]")
    if torques is not None and len(torques) not in (1, args.fish):
        raise UserError(
            f"--torque: {len(torques)} values for {args.fish} fish; allowed: one, or one per fish"
        )
    if torques is not None and len(torques) == 1:
        torques = torques * args.fish
    bag = None if args.no_bag else (args.bag or default_bag_path())
    if bag is not None and not recorder_available():
        raise UserError("recording needs the recorder node (ucika_ros.nodes.recorder), not available")
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        # SIGTERM is checked between spins: raised inside an rclpy callback it would come
        # out of pybind11 as another error (cli/termination.py).
        with termination.deferred():
            result = run_graph(
                duration=duration,
                torque=torques[0] if torques else None,
                torques=torques if args.fish > 1 else None,
                fish=args.fish,
                spacing=args.fish_spacing,
                params_file=args.params,
                profile=args.profile,
                initial_pose=pose,
                bag=bag,
                log_time=args.log_time,
                real_time_factor=args.real_time_factor,
                progress=progress,
                check_stop=termination.raise_if_terminated,
            )
    except (RuntimeError, ValueError) as err:  # what run_graph refuses or meets: one line
        raise UserError(str(err)) from None
    print(_table(result))
    for other in result.fleet[1:]:
        print(f"\n{other.namespace.strip('/')}:\n{_summary(other)}")
    if len(result.t) and result.t[0] > 0:
        print(
            f"\nnote: the table covers the last {len(result.t)} ticks ({result.t[0]:.1f}-{result.t[-1]:.1f} s): "
            "the monitor keeps no more (nodes.graph.MONITOR_MAX_TICKS)"
        )
    if bag is not None:
        print(f"\nbag: {bag}  (ucika bag info {bag})")
    return 0


def default_bag_path():
    """bags/run_<date>_<time> under the current directory (a new name each second)."""
    import time
    from pathlib import Path

    base = Path("bags") / time.strftime("run_%Y%m%d_%H%M%S")
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}_{n}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
