"""``ucika simulate``: an offline run of the model (no DDS) written to a rosbag2 bag."""

from __future__ import annotations

import argparse
import sys

from ucika_ros.cli.errors import UserError
from ucika_ros.cli.limits import MAX_SAMPLES, check_samples, positive_int
from ucika_ros.cli.model_options import (
    add_initial_pose_argument,
    add_model_arguments,
    initial_pose,
    model_parameters,
)

#: The line ``ucika --help`` shows for this command (read without building its parser).
HELP = "run the model offline and write a rosbag2 (MCAP) bag"


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "simulate",
        help=HELP,
        description="Runs the UC-Ika 1 model without ROS communication and writes the "
        "topics fish_sim publishes (odom, pose, twist, joint_states, fin_angle, "
        "markers, /clock, /diagnostics, /motor_torque) to a bag, stamped in "
        "sim time.",
    )
    parser.add_argument(
        "--duration", type=float, metavar="S", help="seconds of sim time (default: scenario.duration)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--torque", type=float, metavar="T", help="constant motor torque [N m] (default: scenario.torque)"
    )
    group.add_argument(
        "--torque-schedule", metavar="FILE", help="CSV of time [s], torque [N m] rows (piecewise constant)"
    )
    parser.add_argument(
        "--bias",
        metavar="RAD|FILE",
        help="tail bias theta_b [rad] (steering: theta1 = theta_b + A sin; positive turns the fish "
        "clockwise), a constant or a CSV of time [s], bias [rad] rows; reached from 0 at 1 rad/s "
        "(default: none)",
    )
    add_model_arguments(parser)
    add_initial_pose_argument(parser)
    parser.add_argument("--bag", required=True, metavar="DIR", help="output bag directory (must not exist)")
    parser.add_argument(
        "--rate",
        type=float,
        default=50.0,
        metavar="HZ",
        help="publish rate of the written topics (default 50)",
    )
    parser.add_argument(
        "--namespace",
        default="",
        metavar="NS",
        help="namespace of fish_sim's relative topics (default: none)",
    )
    parser.add_argument(
        "--max-samples",
        type=positive_int,
        metavar="N",
        help=f"most samples of the run (duration x rate + 1) accepted (default {MAX_SAMPLES})",
    )
    parser.add_argument("--no-markers", action="store_true", help="leave out the markers topic")
    parser.add_argument("--no-clock", action="store_true", help="leave out /clock")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bars on stderr (default: when stderr is a terminal)",
    )
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from ucika_ros.bag.errors import BagError
    from ucika_ros.bag.offline import run_to_bag
    from ucika_ros.model import load_torque_schedule
    from ucika_ros.model.integrator import IntegrationError

    params = model_parameters(args)
    pose = initial_pose(args)
    duration = params["scenario.duration"] if args.duration is None else args.duration
    check_samples(duration, args.rate, args.max_samples)
    torque = args.torque
    if args.torque_schedule:
        try:
            torque = load_torque_schedule(args.torque_schedule)
        except (OSError, ValueError) as err:
            raise UserError(
                f"torque schedule '{args.torque_schedule}': {getattr(err, 'strerror', None) or err}"
            ) from None
    bias = _bias_option(args.bias)
    try:
        result, writer = run_to_bag(
            params,
            args.bag,
            duration=args.duration,
            torque=torque,
            rate=args.rate,
            show_progress=args.progress,
            namespace=args.namespace,
            markers=not args.no_markers,
            publish_clock=not args.no_clock,
            initial_pose=pose,
            bias=bias,
        )
    except BagError as err:
        raise UserError(str(err)) from None
    except IntegrationError as err:
        raise UserError(f"the integration failed: {err}") from None
    print(
        f"wrote bag {writer.path}: {writer.message_count} messages on "
        f"{len(writer.topics)} topics, {(writer.end_ns or 0) * 1e-9:.3f} s of sim time",
        file=sys.stdout,
    )
    print(run_summary(result))
    warning = _fin_validity(result)
    if warning:
        print(f"ucika simulate: warning: {warning}", file=sys.stderr)
    return 0


def _fin_validity(result) -> str | None:
    """The fin-validity warning of the run (None when within, or too short for a window)."""
    from ucika_ros.model.parameters import ParameterError
    from ucika_ros.model.simulate import fin_validity_warning

    try:
        return fin_validity_warning(result)
    except (ParameterError, ValueError):
        return None


def _bias_option(text: str | None):
    """--bias: None, a number [rad] or a bias schedule CSV (model.motor.load_bias_schedule)."""
    import math

    from ucika_ros.model.motor import load_bias_schedule
    from ucika_ros.model.parameters import ParameterError

    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        try:
            return load_bias_schedule(text)
        except ParameterError as err:
            raise UserError(f"--bias: {err}") from None
    if not math.isfinite(value):
        raise UserError(f"--bias {text}: allowed: a finite angle [rad] or a CSV file of time,bias rows")
    return value


def run_summary(result) -> str:
    """Final pose and the power budget over the last 10 s (docs/analysis.md, "Power")."""
    from ucika_ros.model.parameters import ParameterError
    from ucika_ros.model.power import summarize_power

    rows = [("final pose", f"x {result.x[-1]:.4f} m, y {result.y[-1]:.4f} m, yaw {result.yaw[-1]:.4f} rad")]
    try:
        p = summarize_power(result)
    except ParameterError as err:  # a run too short for a window
        return "\n".join([f"{k:<34}{v}" for k, v in rows] + [f"(no power budget: {err})"])
    efficiency = result.params["motor.efficiency"]

    def value(v, unit, fmt=".4g"):
        return "-" if v is None else f"{v:{fmt}} {unit}".rstrip()

    rows += [
        ("power window", f"{p.window[0]:.2f}-{p.window[1]:.2f} s"),
        ("mean speed U", value(p.mean_speed, "m/s")),
        ("thrust T (along the course)", value(p.thrust, "N")),
        ("mechanical power P_m", value(p.mechanical_power, "W")),
        ("wake power P_wake", value(p.wake_power, "W")),
        ("drag power P_drag", value(p.drag_power, "W")),
        ("damper power", value(p.damper_power, "W")),
        ("Froude efficiency T U / P_m", value(p.froude_efficiency, "")),
        ("cost of transport P_m / (m g U)", value(p.cost_of_transport, "")),
        (
            "energy residual, mean |r|",
            value(p.energy_residual, "W", ".3g") + f" (max {p.energy_residual_max:.3g} W)",
        ),
    ]
    from ucika_ros.model.simulate import fin_reduced_frequency

    k, k_max = fin_reduced_frequency(result)
    rows.append(("fin reduced frequency pi f c / U", f"{k:.3g} (model valid to {k_max:g})"))
    if p.electrical_power is not None:
        rows.append(
            (f"electrical power (estimate, motor.efficiency {efficiency:g})", value(p.electrical_power, "W"))
        )
    width = max(len(k) for k, _ in rows) + 2
    return "\n".join(f"{k:<{width}}{v}" for k, v in rows)
