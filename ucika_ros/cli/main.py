"""``ucika``: one command, one subcommand per job.

Each subcommand lives in its own module of this package and exposes
``add_parser(subparsers)``; the parser it adds sets ``func(args) -> int`` as its default.
Errors the user can fix are raised as ``UserError`` and printed without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ucika_ros.cli import termination
from ucika_ros.cli.errors import UserError, one_line  # UserError: re-exported for the subcommands
from ucika_ros.cli.termination import Terminated
from ucika_ros.model.errors import ParameterError

# Subcommand modules, in the order `ucika --help` lists them.
SUBCOMMANDS = (
    "reproduce",
    "bag",
    "simulate",
    "run",
    "compare",
    "fit",
    "sweep",
    "optimize",
    "fin-bench",
)


def _selected(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is one), or None."""
    for word in argv:
        if word in SUBCOMMANDS:
            return word
        if not word.startswith("-"):
            return None  # a word that is no command: argparse reports it
    return None


def command_module(name: str):
    """The module of subcommand ``name`` (``fin-bench`` lives in ``cli/fin_bench.py``)."""
    return importlib.import_module(f"ucika_ros.cli.{name.replace('-', '_')}")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``ucika`` parser. With ``argv``, only the subcommand it names is built in full
    (its module's options, which may import numpy or the analysis); the others are listed
    by their ``HELP`` line, so that ``ucika --help`` and ``ucika X --help`` import no
    numerical library (test_cli_startup.py)."""
    parser = argparse.ArgumentParser(prog="ucika", description="UC-Ika 1 fish-robot simulator tools")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    chosen = _selected(argv) if argv is not None else None
    for name in SUBCOMMANDS:
        module = command_module(name)
        if argv is None or name == chosen:
            module.add_parser(sub)
        else:
            sub.add_parser(name, help=module.HELP, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    as_program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    code = _run(args, as_program)
    if as_program and getattr(command_module(args.command), "EXIT_WITHOUT_TEARDOWN", False):
        _exit_without_teardown(code)
    return code


def _run(args: argparse.Namespace, as_program: bool) -> int:
    previous = termination.install()
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # The reader of our output went away (`ucika bag info BAG | head`): stop quietly.
        # Python's documented recipe: point stdout at devnull so the exit flush cannot fail.
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except (UserError, ParameterError) as err:
        if termination.seen():  # an error the termination caused on its way out is the termination
            print(f"ucika {args.command}: terminated (SIGTERM); what was written is closed", file=sys.stderr)
            return 128 + 15
        print(f"ucika {args.command}: error: {one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ucika {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"ucika {args.command}: terminated (SIGTERM); what was written is closed", file=sys.stderr)
        return 128 + 15
    finally:
        termination.restore(previous)
        if as_program:
            # The process ends next: its last garbage collection would walk every object
            # numba and rclpy made (about 0.5 s after `ucika run`) to free what the OS frees.
            import gc

            gc.freeze()


def _exit_without_teardown(code: int) -> None:
    """End the process now, with ``code``, once a command that declares
    ``EXIT_WITHOUT_TEARDOWN`` has returned (it closed what it wrote and shut rclpy down,
    which also ends rcl's logging). What is left to the interpreter's exit is freeing
    memory and Fast DDS's participant factory, whose destructor sleeps 100 ms whatever there
    is to do (Fast DDS 2.14): 0.15 s of every such process."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: nothing more to write
            pass
    os._exit(code)


if __name__ == "__main__":
    # Run as a script, this module is __main__: import main from the package so that every
    # subcommand sees one UserError class.
    from ucika_ros.cli.main import main as package_main

    sys.exit(package_main())
