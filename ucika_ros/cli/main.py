"""``ucika``: one command, one subcommand per job.

Each subcommand lives in its own module of this package and exposes
``add_parser(subparsers)``; the parser it adds sets ``func(args) -> int`` as its default.
Errors the user can fix are raised as ``UserError`` and printed without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Subcommand modules, in the order `ucika --help` lists them.
SUBCOMMANDS = (
    "reproduce",
    "bag",
    "simulate",
    "run",
    "compare",
    "fit",
    "sweep",
)


class UserError(Exception):
    """Bad input or an unreadable file: printed as ``ucika: error: ...``, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ucika", description="UC-Ika 1 fish-robot simulator tools")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"ucika_ros.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ucika_ros.model.parameters import ParameterError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UserError, ParameterError) as err:
        print(f"ucika {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ucika {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
