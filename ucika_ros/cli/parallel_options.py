"""``--workers``, ``--scheduler``, ``--scheduler-timeout`` and ``--progress``: where the runs of
``ucika sweep`` and ``ucika optimize`` go (``ucika_ros.analysis.parallel``) and whether a
progress bar shows them."""

from __future__ import annotations

import argparse

from ucika_ros.cli.errors import UserError

__all__ = ["add_parallel_arguments", "add_progress_argument", "check_workers"]


def add_parallel_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--scheduler``, ``--scheduler-timeout``, ``--workers`` and ``--progress``."""
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (e.g. tcp://127.0.0.1:8786) instead of local processes",
    )
    parser.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler (default 10)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: all cores; 1 = in this process)",
    )
    add_progress_argument(parser)


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--progress/--no-progress`` (``dest="progress"``; None: when stderr is a terminal)."""
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: when stderr is a terminal)",
    )


def check_workers(args: argparse.Namespace) -> None:
    """UserError in one line for ``--workers`` below 1 (the upper bound is the back end's)."""
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: give at least 1")
