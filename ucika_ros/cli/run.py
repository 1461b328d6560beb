"""``ucika run``: the ROS 2 node graph (fish_sim + motor_driver) in one process, as fast as possible."""

from __future__ import annotations

import argparse
import math
import sys

from ucika_ros.cli.main import UserError


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "run", help="run fish_sim and motor_driver as ROS 2 nodes in one process",
        description="Starts fish_sim, motor_driver and a scenario node publishing a constant "
                    "/motor_torque as real ROS 2 nodes in one process (DDS on loopback only), "
                    "runs as fast as possible until the sim time reaches the duration and "
                    "prints the reproduction table. See docs/nodes.md.")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="seconds of sim time (default: scenario.duration)")
    parser.add_argument("--torque", type=float, metavar="T",
                        help="constant motor torque [N m] (default: scenario.torque)")
    parser.add_argument("--params", metavar="FILE", help="ROS 2 params file "
                        "(default: config/ucika1.yaml)")
    parser.add_argument("--bag", metavar="DIR", help="record the run with the recorder node")
    parser.add_argument("--real-time-factor", type=float, default=0.0, metavar="F",
                        help="pace the simulation (default 0: as fast as possible)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar on stderr (default: when stderr is a terminal)")
    parser.set_defaults(func=run)
    return parser


def _table(result) -> str:
    """The reproduction table when ucika_ros.model.reproduce provides it, else a summary."""
    try:
        from ucika_ros.model import reproduce  # written by the model's owner
    except ImportError:
        reproduce = None
    if reproduce is not None:
        for name in ("format_table", "reproduction_table", "table"):
            fn = getattr(reproduce, name, None)
            if fn is not None:
                try:
                    table = fn(result)
                except (TypeError, AttributeError, KeyError, ValueError):
                    break  # a different signature: fall back to the summary
                return table if isinstance(table, str) else str(table)
    t, x, y = result.t, result.x, result.y
    dist = float(math.hypot(x[-1] - x[0], y[-1] - y[0]))
    lines = [
        f"{'quantity':<28}{'value':>14}  unit",
        f"{'sim time':<28}{t[-1]:>14.3f}  s",
        f"{'torque':<28}{result.torque:>14.4f}  N m",
        f"{'final x':<28}{x[-1]:>14.6f}  m",
        f"{'final y':<28}{y[-1]:>14.6f}  m",
        f"{'final yaw':<28}{result.yaw[-1]:>14.6f}  rad",
        f"{'mean speed (displacement)':<28}{dist / (t[-1] - t[0]):>14.6f}  m/s",
        f"{'mean surge':<28}{float(result.surge.mean()):>14.6f}  m/s",
        f"{'wall time':<28}{result.wall_time:>14.3f}  s",
        f"{'real-time factor':<28}{result.real_time_factor:>14.1f}  x",
    ]
    return "\n".join(lines)


def run(args) -> int:
    from ucika_ros.model import load_parameters
    from ucika_ros.nodes.graph import recorder_available, run_graph

    params = load_parameters(args.params)
    duration = params["scenario.duration"] if args.duration is None else args.duration
    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"--duration {duration!r}: allowed: a finite number > 0 s")
    if args.torque is not None and not math.isfinite(args.torque):
        raise UserError(f"--torque {args.torque!r}: allowed: a finite number [N m]")
    if args.bag is not None and not recorder_available():
        raise UserError("--bag needs the recorder node (ucika_ros.nodes.recorder), not available")
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        result = run_graph(duration=duration, torque=args.torque, params_file=args.params,
                           bag=args.bag, real_time_factor=args.real_time_factor, progress=progress)
    except RuntimeError as err:
        raise UserError(str(err)) from None
    print(_table(result))
    return 0
