"""``ucika simulate``: an offline run of the model (no DDS) written to a rosbag2 bag."""

from __future__ import annotations

import argparse
import sys

from ucika_ros.cli.errors import UserError
from ucika_ros.cli.model_options import add_model_arguments, model_parameters


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "simulate", help="run the model offline and write a rosbag2 (MCAP) bag",
        description="Runs the UC-Ika 1 model without ROS communication and writes the "
                    "topics fish_sim publishes (odom, pose, twist, joint_states, fin_angle, "
                    "markers, /clock, /diagnostics, /motor_torque) to a bag, stamped in "
                    "sim time.")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="seconds of sim time (default: scenario.duration)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--torque", type=float, metavar="T",
                       help="constant motor torque [N m] (default: scenario.torque)")
    group.add_argument("--torque-schedule", metavar="FILE",
                       help="CSV of time [s], torque [N m] rows (piecewise constant)")
    add_model_arguments(parser)
    parser.add_argument("--bag", required=True, metavar="DIR", help="output bag directory "
                        "(must not exist)")
    parser.add_argument("--rate", type=float, default=50.0, metavar="HZ",
                        help="publish rate of the written topics (default 50)")
    parser.add_argument("--namespace", default="", metavar="NS",
                        help="namespace of fish_sim's relative topics (default: none)")
    parser.add_argument("--no-markers", action="store_true", help="leave out the markers topic")
    parser.add_argument("--no-clock", action="store_true", help="leave out /clock")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bars on stderr (default: when stderr is a terminal)")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from ucika_ros.bag.errors import BagError
    from ucika_ros.bag.offline import simulate_to_bag
    from ucika_ros.model import load_torque_schedule
    from ucika_ros.model.integrator import IntegrationError

    params = model_parameters(args)
    torque = args.torque
    if args.torque_schedule:
        try:
            torque = load_torque_schedule(args.torque_schedule)
        except (OSError, ValueError) as err:
            raise UserError(f"torque schedule '{args.torque_schedule}': "
                            f"{getattr(err, 'strerror', None) or err}") from None
    try:
        import ucika_ros.bridge.messages  # noqa: F401  (rclpy message classes)
    except ImportError as err:
        raise UserError(f"ucika simulate builds ROS messages and needs the ROS 2 Python "
                        f"packages ({err}); install ucika_ros[ros]") from None
    try:
        writer = simulate_to_bag(params, args.bag, duration=args.duration, torque=torque,
                                 rate=args.rate, show_progress=args.progress,
                                 namespace=args.namespace, markers=not args.no_markers,
                                 publish_clock=not args.no_clock)
    except BagError as err:
        raise UserError(str(err)) from None
    except IntegrationError as err:
        raise UserError(f"the integration failed: {err}") from None
    print(f"wrote bag {writer.path}: {writer.message_count} messages on "
          f"{len(writer.topics)} topics, {(writer.end_ns or 0) * 1e-9:.3f} s of sim time",
          file=sys.stdout)
    return 0
