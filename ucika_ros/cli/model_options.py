"""``--params FILE`` and ``--profile NAME``: the model parameter set of every ``ucika`` command.

The set is the profile's values, then the file's own values over them
(``ucika_ros.model.parameters.load_parameters``):

* ``--params FILE``: a ROS 2 params file (default ``config/ucika1.yaml``, the file a user
  edits); its ``profile`` line names the profile it builds on (default ``calibrated``).
* ``--profile NAME``: one of ``paper``, ``physical``, ``calibrated``; it replaces the file's
  ``profile`` line (the file's own values still apply over it).

``ucika fit`` keeps ``--params NAME,...`` for the parameters it fits, so its file option is
``--base FILE``; ``ucika sweep`` takes ``--params FILE`` and, as before, ``--base FILE``.
"""

from __future__ import annotations

import argparse

from ucika_ros.model.parameters import DEFAULT_PROFILE, PROFILE_NAMES

__all__ = ["add_model_arguments", "model_parameters"]


def add_model_arguments(parser: argparse.ArgumentParser, file_options: tuple[str, ...] = ("--params",),
                        what: str = "ROS 2 params file") -> None:
    """Add the file option(s) (``dest="params"``) and ``--profile`` (``dest="profile"``)."""
    parser.add_argument(*file_options, dest="params", metavar="FILE",
                        help=f"{what} (default: config/ucika1.yaml); its values override the "
                             f"profile's")
    parser.add_argument("--profile", choices=PROFILE_NAMES, metavar="NAME",
                        help="parameter profile to start from: " + ", ".join(PROFILE_NAMES)
                             + f" (default: the file's 'profile' line, else {DEFAULT_PROFILE}); "
                               "replaces the file's profile line")


def model_parameters(args: argparse.Namespace):
    """The Parameters that ``--params``/``--profile`` of ``args`` select."""
    from ucika_ros.model.parameters import load_parameters

    return load_parameters(getattr(args, "params", None), profile=getattr(args, "profile", None))
