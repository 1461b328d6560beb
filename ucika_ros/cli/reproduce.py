"""``ucika reproduce``: the paper's scenario, its numbers against this model's."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ucika_ros.cli.model_options import add_model_arguments, model_parameters


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("reproduce", help="run the paper's scenario and print paper vs model",
                              description="Run the paper's 40 s scenario (Section 7) and print, for each "
                                          "quantity the paper reports, the paper's value, this model's and "
                                          "the error in percent.")
    add_model_arguments(p)
    p.add_argument("--json", metavar="FILE", help="also write the table as JSON ({quantity: {paper, model, unit}})")
    p.add_argument("--figures", metavar="DIR", help="also write the paper's Figures 7-14 as PNG into DIR")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.reproduce import as_json, format_table, reproduce
    from ..model import simulate

    params = model_parameters(args)
    result = simulate(params)
    table = reproduce(params, result)
    print(format_table(table))
    if args.json:
        Path(args.json).write_text(json.dumps(as_json(table), indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    if args.figures:
        from ..analysis.figures import write_paper_figures

        paths = write_paper_figures(result, Path(args.figures))
        print(f"wrote {len(paths)} figures to {args.figures}", file=sys.stderr)
    return 0
