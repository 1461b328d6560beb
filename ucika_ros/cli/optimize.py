"""``ucika optimize``: optimise the robot's design on the model (differential evolution + polish)."""

from __future__ import annotations

import argparse
import shlex
import sys

from ucika_ros.cli.errors import UserError
from ucika_ros.cli.parallel_options import add_parallel_arguments, check_workers

#: Points of a sensitivity slice (each one a run): more would only take time.
MAX_SLICE_POINTS = 1000
#: The line ``ucika --help`` shows for this command (read without building its parser).
HELP = "optimise design variables for efficiency, speed or cost of transport (DE + polish)"
#: The options that are fields of EvalSettings and of Limits, by their dest (the field's name).
SETTING_OPTIONS = ("duration", "max_duration", "periods", "drift_tolerance", "output_rate")
LIMIT_OPTIONS = (
    "stall_angle",
    "stall_fraction",
    "max_fin_joint",
    "max_theta3",
    "max_reduced_frequency",
    "min_joint_loss_factor",
    "min_joint_stiffness",
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    from ucika_ros.analysis.optimize import CONSTRAINTS, OBJECTIVES, EvalSettings, Limits
    from ucika_ros.analysis.optimize.problem import DEFAULT_MAX_REDUCED_FREQUENCY, REDUCED_FREQUENCY_PARAMETER
    from ucika_ros.cli.model_options import add_model_arguments

    lim, ev = Limits(), EvalSettings()
    parser = subparsers.add_parser(
        "optimize",
        help=HELP,
        description="Searches the design variables (--var) for the best value of one objective, or the Pareto "
        "front of two, under constraints that keep the design buildable and the model valid. "
        "Differential evolution (scipy) with a COBYQA polish; evaluations on local cores or a Dask "
        "cluster; resumable from --checkpoint. Writes DIR/best.yaml (a params file fish_sim, "
        "`ucika run` and `ucika simulate` load), DIR/report.md with PNGs, evaluations.csv and "
        "result.json. Definitions: docs/optimize.md.",
    )
    parser.add_argument(
        "--var",
        action="append",
        required=True,
        metavar="NAME=LO:HI",
        help="a design variable and its bounds (repeat): a numeric model parameter "
        "(fin.spring_stiffness=2:20, linkage.oc=0.132:0.198) or 'frequency' (Hz, sets the "
        "torque by eq. 22); NAME=P%% for the base value +- P %%; angles may be given as "
        "5deg:15deg",
    )
    parser.add_argument(
        "--objective",
        default="efficiency",
        metavar="NAME[,NAME]",
        help=f"one of {', '.join(OBJECTIVES)} (default efficiency); two separated by a comma "
        "give a Pareto front (e.g. speed,efficiency)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    add_model_arguments(parser, what="params file of the fixed values")
    for option, default, metavar, text in (
        (
            "--budget",
            400,
            "N",
            "model evaluations for the search (default 400); the report's sensitivity and "
            "constraint costs add a few dozen",
        ),
        ("--popsize", 8, "N", "population per design variable (default 8)"),
        (
            "--front-points",
            5,
            "K",
            "points of a two-objective front (default 5; the budget is shared among them)",
        ),
        ("--seed", 1, "N", "random seed of the search (default 1)"),
    ):
        parser.add_argument(option, type=int, default=default, metavar=metavar, help=text)
    parser.add_argument(
        "--checkpoint",
        metavar="FILE",
        help="append every evaluation to FILE; run again with the same FILE to resume",
    )
    add_parallel_arguments(parser)
    # The numeric settings of one evaluation and the constraints' limits: (option, default,
    # metavar, help); each a float, its dest the option's name (EvalSettings, Limits).
    for option, default, metavar, text in (
        (
            "--duration",
            ev.duration,
            "S",
            f"first length of each run from rest (default {ev.duration:g} s); doubled until the "
            "cruise speed is steady",
        ),
        (
            "--max-duration",
            ev.max_duration,
            "S",
            f"longest run (default {ev.max_duration:g} s); a design not steady by then is infeasible",
        ),
        (
            "--drift-tolerance",
            ev.drift_tolerance,
            "F",
            "at the limit cycle when cruise speed and efficiency over the last window differ by "
            f"less than this fraction from those at half the run (default {ev.drift_tolerance:g})",
        ),
        (
            "--output-rate",
            ev.output_rate,
            "HZ",
            f"samples per second of each run (default {ev.output_rate:g}; the power means "
            "over the window need it)",
        ),
        (
            "--periods",
            ev.periods,
            "N",
            f"cruising window: the last N tail-beat periods (default {ev.periods:g})",
        ),
        (
            "--stall-angle",
            lim.stall_angle,
            "DEG",
            "stall angle of the fin (default: the parameter fin.stall_angle, else 15 deg)",
        ),
        (
            "--stall-fraction",
            lim.stall_fraction,
            "F",
            "least fraction of the cycle with |angle of attack| below the stall angle "
            f"(default {lim.stall_fraction:g})",
        ),
        (
            "--max-fin-joint",
            lim.max_fin_joint,
            "DEG",
            f"largest twist of the fin's joint (default {lim.max_fin_joint:g} deg)",
        ),
        (
            "--max-theta3",
            lim.max_theta3,
            "DEG",
            f"largest |theta3| of link 3 (default {lim.max_theta3:g} deg)",
        ),
        (
            "--max-reduced-frequency",
            lim.max_reduced_frequency,
            "K",
            "largest reduced frequency pi f c / U of the fin (default: the parameter "
            f"{REDUCED_FREQUENCY_PARAMETER} if the parameter set has it, else "
            f"{DEFAULT_MAX_REDUCED_FREQUENCY:g})",
        ),
        (
            "--min-joint-loss-factor",
            lim.min_joint_loss_factor,
            "ETA",
            "least loss factor of the rubber joint: fin.damping >= ETA k / (2 pi f) "
            f"(default {lim.min_joint_loss_factor:g})",
        ),
        (
            "--min-joint-stiffness",
            lim.min_joint_stiffness,
            "K",
            f"softest joint, fin.spring_stiffness >= K N m/rad (default {lim.min_joint_stiffness:g})",
        ),
    ):
        parser.add_argument(option, type=float, default=default, metavar=metavar, help=text)
    parser.add_argument(
        "--strouhal",
        default=f"{lim.strouhal_min:g}:{lim.strouhal_max:g}",
        metavar="LO:HI",
        help="band of the Strouhal number at the fin's trailing edge, f A_TE / U "
        f"(default {lim.strouhal_min:g}:{lim.strouhal_max:g})",
    )
    parser.add_argument(
        "--uncertain",
        action="append",
        metavar="PARAM",
        help="a parameter of the robustness table (repeat; replaces the default list: fin.profile_drag, "
        "fin.damping, fin.lift_slope_factor, fin.added_mass_factor, fin.normal_force_coefficient, "
        "drag.cx, and fin.inertia or, when it comes from geometry, fin.mass)",
    )
    parser.add_argument(
        "--no-robustness",
        action="store_true",
        help="skip the robustness table (each uncertain coefficient +-50 %% at the optimum)",
    )
    parser.add_argument(
        "--without",
        action="append",
        default=[],
        metavar="CONSTRAINT",
        choices=[c for c in CONSTRAINTS if c != "model"],
        help="leave a constraint out (repeat): "
        + ", ".join(c for c in CONSTRAINTS if c != "model")
        + " (joint_damping and joint_spring apply only when fin.damping / fin.spring_stiffness is a --var)",
    )
    parser.add_argument(
        "--slice-points",
        type=int,
        default=9,
        metavar="N",
        help="points of each sensitivity slice through the optimum (default 9; 0: none)",
    )
    parser.add_argument(
        "--no-constraint-costs",
        action="store_true",
        help="skip the local re-optimisations that price each constraint",
    )
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from ucika_ros.analysis.errors import AnalysisError
    from ucika_ros.analysis.optimize import (
        EvalSettings,
        Limits,
        model_problem,
        optimize,
        write_outputs,
    )
    from ucika_ros.cli.model_options import model_parameters

    check_workers(args)
    if not 0 <= args.slice_points <= MAX_SLICE_POINTS:
        raise UserError(f"--slice-points {args.slice_points}: give 0 to {MAX_SLICE_POINTS}")
    if args.seed < 0:
        raise UserError(f"--seed {args.seed}: give 0 or more")
    low, sep, high = args.strouhal.partition(":")
    try:
        strouhal = (float(low), float(high))
    except ValueError:
        strouhal = None
    if not sep or strouhal is None:
        raise UserError(f"--strouhal '{args.strouhal}': give LO:HI (e.g. 0.2:0.4)")
    base = model_parameters(args)
    source = f"profile '{base.profile}'" + (f", file {args.params}" if args.params else "")
    try:
        settings = EvalSettings(
            **{name: getattr(args, name) for name in SETTING_OPTIONS},
            limits=Limits(
                strouhal_min=strouhal[0],
                strouhal_max=strouhal[1],
                **{name: getattr(args, name) for name in LIMIT_OPTIONS},
            ),
        )
        problem = model_problem(
            args.var,
            args.objective,
            base=base,
            settings=settings,
            without=args.without,
            description={"profile": source},
            uncertain=args.uncertain,
        )
        result = optimize(
            problem,
            budget=args.budget,
            popsize=args.popsize,
            front_points=args.front_points,
            seed=args.seed,
            workers=args.workers,
            scheduler=args.scheduler,
            checkpoint=args.checkpoint,
            progress=args.progress,
            slice_points=args.slice_points,
            constraint_costs=not args.no_constraint_costs,
            connect_timeout=args.scheduler_timeout,
            robustness=not args.no_robustness,
        )
    except AnalysisError as err:
        raise UserError(str(err)) from None
    except OSError as err:
        what = (
            f"the Dask scheduler '{args.scheduler}'" if args.scheduler else f"checkpoint '{args.checkpoint}'"
        )
        raise UserError(f"cannot use {what}: {err}") from None
    command = (
        "ucika " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["optimize"] else ""
    )
    try:
        files = write_outputs(result, args.out, command)
    except OSError as err:
        raise UserError(f"cannot write into '{args.out}': {err}") from None
    print(
        f"{result.search_evaluations} evaluations ({result.replayed} from the checkpoint) + "
        f"{result.analysis_evaluations} for the report, on {result.backend}, in {result.wall_time:.1f} s"
    )
    for note in result.notes:
        print(f"note: {note}")
    best = result.best
    if best is None:
        print("no feasible design found; see the report for the constraints violated")
    else:
        print(
            ("optimum: " if len(result.objectives) == 1 else "knee of the front: ")
            + ", ".join(f"{k} = {v:.6g}" for k, v in best["values"].items())
        )
        for o in result.objectives:
            base_value = (result.baseline or {}).get(o.column)
            print(
                f"  {o.label}: {best[o.column]:.6g}" + (f" (baseline {base_value:.6g})" if base_value else "")
            )
    print(f"wrote {len(files)} files into {args.out} (report.md" + (", best.yaml)" if best else ")"))
    return 0 if best is not None else 1
