"""``ucika sweep``: cruise speed, Strouhal number and efficiency over a parameter grid."""

from __future__ import annotations

import argparse
import sys

from ucika_ros.cli.errors import UserError
from ucika_ros.cli.limits import MAX_AXIS_POINTS, MAX_RUNS, check_grid, positive_int
from ucika_ros.cli.model_options import add_model_arguments, model_parameters
from ucika_ros.cli.parallel_options import add_parallel_arguments, check_workers
from ucika_ros.cli.tank_options import add_tank_options, tank_options

#: The line ``ucika --help`` shows for this command (read without building its parser).
HELP = "sweep model parameters: cruise speed, Strouhal number, efficiency (CSV, PNG)"


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "sweep",
        help=HELP,
        description="Runs the model over the Cartesian grid of the --param axes and writes "
        "sweep.csv (one row per run: the swept values, cruise speed, Strouhal number, "
        "Froude efficiency, cost of transport, amplitudes, ...) and PNG curves into DIR. "
        "Runs use every local core (a process pool) unless --workers or --scheduler say "
        "otherwise. Definitions: docs/analysis.md.",
    )
    parser.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="NAME=START:STOP:N",
        help="a grid axis of N values from START to STOP (repeat for more axes); NAME is "
        "a model parameter (e.g. drag.cx, fin.spring_stiffness, scenario.torque) or "
        "'frequency' (Hz, sets the torque by eq. 22)",
    )
    parser.add_argument(
        "--max-runs",
        type=positive_int,
        metavar="N",
        help=f"most grid points accepted (default {MAX_RUNS}; an axis has at most {MAX_AXIS_POINTS})",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_parallel_arguments(parser)
    add_model_arguments(parser, file_options=("--params", "--base"), what="params file of the fixed values")
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="length of each run (default: from scenario.duration, doubled up to 480 s until "
        "each run is on its limit cycle; a given length at which a run is not settled is refused, "
        "see --transient)",
    )
    parser.add_argument(
        "--transient",
        action="store_true",
        help="with --duration: tabulate and draw runs that are not on their limit cycle (a study of "
        "the start-up; their cruise_drift column and the figures' titles say so)",
    )
    parser.add_argument(
        "--periods",
        type=float,
        default=5,
        metavar="N",
        help="cruising window: the last N tail-beat periods (default 5)",
    )
    parser.add_argument(
        "--tank",
        action="append",
        metavar="DIR_OR_FILE",
        help="tank trials to draw over the curves of a 'frequency' axis (a directory or "
        "files; repeat the option); read with the options below",
    )
    add_tank_options(parser)
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from ucika_ros.analysis.errors import AnalysisError
    from ucika_ros.analysis.sweep import parse_axis, sweep, write_sweep_csv, write_sweep_plots

    check_workers(args)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration {args.duration}: give a positive number of seconds")
    if args.transient and args.duration is None:
        raise UserError("--transient needs --duration S (without it every run is settled)")
    check_grid(args.param, args.max_runs)
    base = model_parameters(args)
    try:
        axes = [parse_axis(text) for text in args.param]
        result = sweep(
            axes,
            base_params=base,
            duration=args.duration,
            periods=args.periods,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=args.progress,
            connect_timeout=args.scheduler_timeout,
        )
    except AnalysisError as err:
        raise UserError(str(err)) from None
    except OSError as err:
        raise UserError(f"cannot reach the Dask scheduler '{args.scheduler}': {err}") from None
    loose = result.unsettled
    if loose and not args.transient:
        # The settling rule (analysis.steady): cruising figures of a transient are not tabulated.
        worst = max(
            (abs(r["cruise_drift"]) for r in loose if r.get("cruise_drift") is not None), default=None
        )
        drift = "" if worst is None else f", up to {100 * worst:.2g} %"
        raise UserError(
            f"{len(loose)} of {len(result.rows)} runs are not on their limit cycle after {args.duration:g} s "
            f"(speed drift over 0.2 % across the last {args.periods:g} periods{drift}): give a longer "
            f"--duration (e.g. --duration {2 * args.duration:g}), or none to run each until settled "
            "(--transient tabulates them anyway)"
        )
    measured = None
    if args.tank:
        from ucika_ros.analysis.batch import measure_trials, measured_points, tank_files

        try:
            rows = measure_trials(
                tank_files(args.tank),
                tank_options(args),
                periods=args.periods,
                body_length=args.body_length,
                accept_implausible=args.accept_implausible,
            )
        except AnalysisError as err:
            raise UserError(str(err)) from None
        for row in rows:
            if row.get("error"):
                print(f"ucika sweep: warning: {row['file']}: {row['error']}", file=sys.stderr)
        measured = measured_points(rows)
        if result.axes[0].name != "frequency":
            print(
                "ucika sweep: warning: the tank trials are drawn only against a first axis 'frequency' "
                "(--param frequency=START:STOP:N first)",
                file=sys.stderr,
            )
    try:
        csv_path = write_sweep_csv(result, f"{args.out}/sweep.csv")
        pngs = write_sweep_plots(result, args.out, measured=measured)
    except OSError as err:
        raise UserError(f"cannot write into '{args.out}': {err}") from None
    print(f"{len(result.rows)} runs on {result.backend} in {result.wall_time:.1f} s")
    for note in result.notes:
        print(f"note: {note}")
    print(f"wrote {csv_path} and {len(pngs)} figures")
    failed = sum(1 for r in result.rows if r.get("error"))
    return 1 if failed == len(result.rows) else 0
