"""``ucika reproduce``: the paper's scenario, its numbers against this model's."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ucika_ros.cli.errors import UserError
from ucika_ros.cli.model_options import add_model_arguments


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce", help="run the paper's scenario and print paper vs model",
        description="Run the paper's 40 s scenario (Section 7) and print, for each quantity the "
                    "paper reports (and the power budget, where it gives none), the paper's value, "
                    "this model's and the error in percent. With --profile, one profile; without, "
                    "the paper against every profile side by side (each with the params file's "
                    "own values over it).")
    add_model_arguments(p)
    p.add_argument("--json", metavar="FILE",
                   help="also write the table as JSON ({\"profile\": NAME, quantity: {paper, model, "
                        "unit}}); without --profile, of the params file's profile")
    p.add_argument("--figures", metavar="DIR",
                   help="also write the paper's Figures 7-14 as PNG into DIR (of the same profile as --json)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.reproduce import as_json, format_side_by_side, format_table, reproduce
    from ..model import PROFILE_NAMES, load_parameters, simulate
    from ..model.integrator import IntegrationError

    own = load_parameters(args.params, profile=args.profile)
    names = [own.profile] if args.profile else list(PROFILE_NAMES)
    tables, results = {}, {}
    try:
        for name in names:
            params = own if name == own.profile else load_parameters(args.params, profile=name)
            results[name] = simulate(params)
            tables[name] = reproduce(params, results[name])
    except IntegrationError as err:
        raise UserError(f"the integration failed: {err}") from None
    if args.profile:
        print(f"profile: {own.profile}")
        print(format_table(tables[own.profile]))
    else:
        print("paper vs every profile (error against the paper in %; config/profiles/, docs/analysis.md)")
        print(format_side_by_side(tables))
    if args.json:
        try:
            Path(args.json).write_text(json.dumps(as_json(tables[own.profile], own.profile), indent=2,
                                                  allow_nan=False) + "\n")
        except OSError as err:
            raise UserError(f"cannot write '{args.json}': {err.strerror}") from None
        print(f"wrote {args.json} (profile {own.profile})", file=sys.stderr)
    if args.figures:
        from ..analysis.figures import write_paper_figures

        paths = write_paper_figures(results[own.profile], Path(args.figures))
        print(f"wrote {len(paths)} figures of profile {own.profile} to {args.figures}", file=sys.stderr)
    return 0
