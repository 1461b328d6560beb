"""``ucika compare``: a run (bag) against tank data, as a report with figures and metrics.json."""

from __future__ import annotations

import argparse
import sys

from ucika_ros.cli.errors import UserError


def _window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': expected T0:T1 in seconds") from None
    return a, b


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "compare", help="compare a run with tank data (metrics, overlays, RMSE, report)",
        description="Computes the swimming metrics (cruise speed, transient, tail-beat frequency, "
                    "lateral/yaw/fin amplitudes, Strouhal number; docs/analysis.md) of RUN and of "
                    "the tank data, overlays the time series where both have them (aligned at the "
                    "start of motion) and writes report.md, metrics.json and PNG figures.")
    parser.add_argument("run", metavar="RUN", help="the run: a bag directory or .mcap file (or a pose CSV)")
    parser.add_argument("--tank", required=True, metavar="FILE",
                        help="tank data: a pose CSV, a two-marker tracking export or a summary YAML "
                             "(e.g. config/tank/ucika1_paper.yaml)")
    parser.add_argument("--report", required=True, metavar="DIR", help="output directory (created)")
    parser.add_argument("--tolerance", metavar="Q=PCT,...",
                        help="fail (exit 1) when a quantity differs by more than PCT %% of the tank "
                             "value, e.g. cruise_speed=10,yaw_amplitude=15")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--periods", type=float, default=5, metavar="N",
                       help="cruising window: the last N tail-beat periods (default 5)")
    group.add_argument("--window-seconds", type=float, metavar="S", help="cruising window: the last S seconds")
    group.add_argument("--window", type=_window, metavar="T0:T1", help="cruising window in each record's time")
    parser.add_argument("--scale", type=float, metavar="M_PER_PX", help="tracking export: metres per pixel")
    parser.add_argument("--y-down", action="store_true", help="tracking export: image y axis points down")
    parser.add_argument("--smooth", choices=("savgol", "butter", "none"), default=None,
                        help="smoothing of the tank data (default: savgol for a tracking export, none "
                             "for a pose CSV)")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from ucika_ros.analysis.compare import compare, write_report
    from ucika_ros.analysis.errors import AnalysisError
    from ucika_ros.analysis.trajectory import TrajectoryError

    options = {}
    if args.scale is not None:
        options["scale"] = args.scale
    if args.y_down:
        options["y_axis"] = "down"
    if args.smooth is not None:
        options["smooth"] = None if args.smooth == "none" else args.smooth
    try:
        comp = compare(args.run, args.tank, tolerances=args.tolerance, periods=args.periods,
                       seconds=args.window_seconds, window=args.window, tank_options=options)
        paths = write_report(comp, args.report)
    except (AnalysisError, TrajectoryError) as err:
        raise UserError(str(err)) from None
    except OSError as err:
        raise UserError(f"cannot write the report: {err}") from None
    for row in comp.rows:
        if row["run"] is None and row["tank"] is None:
            continue
        pct = "" if row["percent"] is None else f"  {row['percent']:+.1f} %"
        check = "" if row["pass"] is None else ("  ok" if row["pass"] else "  FAIL")
        print(f"{row['quantity']:>20}: run {_v(row['run'])}  tank {_v(row['tank'])}{pct}{check}")
    print(f"report: {paths[0]}")
    if comp.failures:
        for failure in comp.failures:
            print(f"ucika compare: {failure}", file=sys.stderr)
        return 1
    return 0


def _v(value) -> str:
    return "-" if value is None else f"{value:.4g}"
