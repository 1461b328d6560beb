"""``ucika fin-bench``: the caudal fin alone in prescribed heave and pitch (docs/fin_bench.md)."""

from __future__ import annotations

import argparse
import math
import sys

from ucika_ros.cli.errors import UserError

#: The line ``ucika --help`` shows for this command (read without building its parser).
HELP = "the fin alone in prescribed heave and pitch: thrust, power, efficiency vs k and St"


def _range(text: str) -> tuple[float, float, int]:
    try:
        start, stop, n = text.split(":")
        start, stop, n = float(start), float(stop), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': give START:STOP:N, e.g. 0.1:1.0:10") from None
    if not (math.isfinite(start) and math.isfinite(stop) and 0.0 < start <= stop and 1 <= n <= 500):
        raise argparse.ArgumentTypeError(f"'{text}': give 0 < START <= STOP and 1 <= N <= 500")
    return start, stop, n


def add_parser(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "fin-bench",
        help=HELP,
        description="Runs the fin force model the robot uses (model/foil.py) on a plate in "
        "prescribed heave h0 sin(wt) and pitch theta0 sin(wt + psi) at a fixed forward speed "
        "and prints mean thrust, input power and Froude efficiency against the reduced "
        "frequency k = pi f c / U and the Strouhal number St = 2 f h0 / U, with Garrick's "
        "linear theory beside them. --validate prints the Garrick check and the comparison "
        "with published foil experiments instead. Coefficients are per plate area.",
    )
    parser.add_argument(
        "--k",
        type=_range,
        default=(0.1, 2.0, 20),
        metavar="START:STOP:N",
        help="reduced frequencies (default 0.1:2:20)",
    )
    parser.add_argument(
        "--heave", type=float, default=0.75, metavar="H", help="heave amplitude h0 / c (default 0.75)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--pitch", type=float, metavar="DEG", help="pitch amplitude theta0 [deg]")
    group.add_argument(
        "--alpha-max",
        type=float,
        metavar="DEG",
        help="largest angle of attack [deg]: the pitch amplitude is set per k to reach it (default 15)",
    )
    parser.add_argument(
        "--phase", type=float, default=90.0, metavar="DEG", help="pitch ahead of heave [deg] (default 90)"
    )
    parser.add_argument(
        "--pivot",
        type=float,
        default=1.0 / 3.0,
        metavar="FRAC",
        help="pivot behind the leading edge, fraction of chord (default 1/3)",
    )
    parser.add_argument(
        "--cd0", type=float, default=0.0, metavar="C", help="profile drag coefficient C_D0 (default 0)"
    )
    parser.add_argument(
        "--stall",
        type=float,
        default=0.0,
        metavar="DEG",
        help="stall angle [deg]; 0: attached flow (default)",
    )
    parser.add_argument(
        "--cn90",
        type=float,
        default=1.98,
        metavar="C",
        help="separated normal-force coefficient at 90 deg (default 1.98)",
    )
    parser.add_argument(
        "--circulation",
        choices=("wagner", "gain", "quasi-steady"),
        default="wagner",
        help="wake memory: Wagner/Jones states (default), |C(k)| at the beat (the robot's), or none",
    )
    parser.add_argument("--validate", action="store_true", help="Garrick check and published experiments")
    parser.add_argument("--out", metavar="DIR", help="write fin_bench.csv and fin_bench.png/.pdf into DIR")
    parser.set_defaults(func=run)
    return parser


def _progress(done: int, total: int) -> None:
    if sys.stderr.isatty():
        print(f"\rfin bench: {done}/{total}", end="" if done < total else "\n", file=sys.stderr)


def run(args) -> int:
    from pathlib import Path

    from ucika_ros.analysis import fin_bench as fb
    from ucika_ros.analysis.errors import AnalysisError

    for name, value, low, high in (
        ("--heave", args.heave, 0.0, 5.0),
        ("--phase", args.phase, -360.0, 360.0),
        ("--pivot", args.pivot, 0.0, 1.0),
        ("--cd0", args.cd0, 0.0, 2.0),
        ("--stall", args.stall, 0.0, 80.0),
        ("--cn90", args.cn90, 0.0, 4.0),
    ):
        if not (math.isfinite(value) and low <= value <= high):
            raise UserError(f"{name} {value!r}: allowed: {low:g} to {high:g}")
    out = Path(args.out) if args.out else None
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise UserError(f"cannot create '{out}': {err.strerror}") from None
    try:
        if args.validate:
            return _validate(fb, out)
        setup = fb.FinSetup(
            pivot_fraction=args.pivot,
            profile_drag=args.cd0,
            stall_angle=math.radians(args.stall),
            normal_coefficient=args.cn90,
            unsteady={"wagner": True, "gain": "gain", "quasi-steady": False}[args.circulation],
        )
        start, stop, n = args.k
        ks = [start + (stop - start) * i / max(n - 1, 1) for i in range(n)]
        pitch = None if args.pitch is None else math.radians(args.pitch)
        alpha = math.radians(15.0 if args.alpha_max is None else args.alpha_max) if pitch is None else None
        if pitch is not None and not abs(args.pitch) <= 89.0:
            raise UserError(f"--pitch {args.pitch!r}: allowed: -89 to 89 deg")
        points = fb.sweep(
            setup, ks, args.heave, math.radians(args.phase), pitch=pitch, alpha_max=alpha, progress=_progress
        )
    except AnalysisError as err:
        raise UserError(str(err)) from None
    if not points:
        raise UserError(
            "no reduced frequency of --k reaches --alpha-max: give a larger --alpha-max or lower --k"
        )
    rows = [p.row() for p in points]
    columns = [
        "reduced_frequency",
        "strouhal",
        "strouhal_trailing_edge",
        "pitch_deg",
        "max_angle_of_attack_deg",
        "thrust_coefficient",
        "power_coefficient",
        "efficiency",
        "garrick_thrust_coefficient",
        "garrick_efficiency",
        "max_separated",
    ]
    print(fb.markdown_table(rows, columns))
    if out is not None:
        try:
            csv_path = fb.write_csv(rows, out / "fin_bench.csv")
            figures = fb.plot_bench(
                points,
                out / "fin_bench",
                title=f"h0/c {args.heave:g}, phase {args.phase:g} deg, pivot {args.pivot:.3g} c, C_D0 {args.cd0:g}",
            )
        except OSError as err:
            raise UserError(f"cannot write into '{out}': {err.strerror}") from None
        print(f"wrote {csv_path}, " + ", ".join(str(f) for f in figures))
    return 0


def _validate(fb, out) -> int:
    rows = fb.garrick_validation()
    print("Garrick's linear theory, small amplitude (2-D inviscid plate), wake memory (Jones's states):")
    print(fb.markdown_table(rows))
    gain = fb.garrick_validation(unsteady="gain")
    print("\nThe same with the harmonic gain |C(k)| (the robot's fin, no extra state):")
    print(fb.markdown_table(gain))
    experiments, sweeps = fb.experiment_comparison()
    print("\nPublished foil experiments (largest value over the Strouhal range):")
    print(fb.markdown_table(experiments))
    scaling = fb.scaling_study()
    print(
        "\nScaling with St = f A_TE / U and f* = f c / U (Floryan et al. 2017's variables), small amplitude:"
    )
    print(fb.markdown_table(scaling))
    lines = [
        fb.linear_in_reduced_frequency(scaling, case, column)
        for case, *_ in fb.SCALING_CASES
        for column in ("C_T/St^2 bench", "C_P/St^2 bench")
    ]
    print("\nThe line a + b f* through each (nearly linear in f*?):")
    print(fb.markdown_table(lines))
    if out is not None:
        try:
            fb.write_csv(rows, out / "garrick_validation.csv")
            fb.write_csv(gain, out / "garrick_validation_gain.csv")
            fb.write_csv(experiments, out / "experiments.csv")
            fb.write_csv(scaling, out / "scaling.csv")
            figures = fb.plot_experiments(sweeps, out / "fin_bench_experiments")
            figures += fb.plot_scaling(scaling, out / "fin_bench_scaling")
        except OSError as err:
            raise UserError(f"cannot write into '{out}': {err.strerror}") from None
        print("wrote " + ", ".join(str(f) for f in figures))
    worst = max(abs(r["C_T gap"]) for r in rows if r["k"] <= 1.0)
    return 0 if worst <= 0.1 else 1
