"""The tank-file reading options shared by ``ucika compare``, ``ucika fit`` and ``ucika sweep``."""

from __future__ import annotations

import argparse


def add_tank_options(parser: argparse.ArgumentParser) -> None:
    """Add the options that say how to read a tank file (docs/analysis.md, "Tank data formats")."""
    group = parser.add_argument_group("reading the tank file")
    group.add_argument(
        "--format",
        dest="tank_format",
        default="auto",
        choices=("auto", "pose", "tracking", "markers", "dlc", "sleap", "summary"),
        help="tank file format (default auto: .yaml = summary, a DeepLabCut or SLEAP CSV/.h5 by "
        "its header, a head_x column = tracking export, x,y pairs (with or without a header "
        "row) = markers, else a pose CSV)",
    )
    group.add_argument(
        "--columns",
        metavar="OURS=THEIRS,...",
        help="the file's names for our columns, e.g. time=t,x=x_pos,y=y_pos,yaw=heading",
    )
    group.add_argument(
        "--units",
        metavar="COL=UNIT,...",
        help="pose CSV, tracking export: units of the file's columns as a '# units:' line "
        "would state them, e.g. x=mm,y=mm,yaw=deg or mm (every length column)",
    )
    group.add_argument(
        "--fps", type=float, metavar="HZ", help="markers: frame rate (the file has no time column)"
    )
    group.add_argument(
        "--head",
        metavar="I_OR_NAME",
        help="markers, DeepLabCut, SLEAP: the nose marker, by 0-based index or by name (a header "
        "row's, a body part's: --head snout)",
    )
    group.add_argument(
        "--tail", metavar="J_OR_NAME", help="the rear-of-hull marker (index or name, e.g. peduncle)"
    )
    group.add_argument(
        "--tip", metavar="K_OR_NAME", help="the fin's trailing-edge marker (index or name, e.g. fin_tip)"
    )
    group.add_argument(
        "--likelihood",
        type=float,
        metavar="P",
        help="DeepLabCut, SLEAP: points scored below P (0..1, default 0.6) are lost frames "
        "(dropped and interpolated over, as --drop-missing)",
    )
    group.add_argument(
        "--individual",
        metavar="NAME",
        help="multi-animal DeepLabCut: the individual read (its name in the 'individuals' header "
        "row; required when the file has several)",
    )
    group.add_argument(
        "--track",
        metavar="NAME",
        help="SLEAP: the track read (its name, e.g. track_0, or its index in a file without track "
        "names; required when the file has several)",
    )
    group.add_argument("--scale", type=float, metavar="M_PER_PX", help="metres per pixel (tracking, markers)")
    group.add_argument(
        "--scale-from",
        metavar="I:J=METRES",
        help="markers: scale from a known distance between markers I and J on the rigid head",
    )
    group.add_argument("--y-down", action="store_true", help="image coordinates: the y axis points down")
    group.add_argument(
        "--point",
        type=float,
        metavar="FRACTION",
        help="marker tracks: the reference point as a fraction of tail -> head (0 = tail "
        "marker, 1 = head marker; default 0.5); put it where the centre of mass is",
    )
    group.add_argument(
        "--drop-missing",
        action="store_true",
        help="drop frames with a missing marker and interpolate over them",
    )
    group.add_argument(
        "--smooth",
        choices=("savgol", "butter", "none"),
        default=None,
        help="smoothing of the tank data (default: savgol for marker tracks, none for a pose CSV)",
    )
    group.add_argument(
        "--accept-implausible",
        action="store_true",
        help="go on when the trial's speed, swing or frequency look like a unit mistake",
    )
    group.add_argument(
        "--body-length",
        type=float,
        metavar="M",
        help="body length for the plausibility checks and body lengths per second "
        "(default: from the model parameters, nose to fin tip)",
    )


def tank_options(args) -> dict:
    """The reading options given on the command line, as keyword arguments of ``load_tank``."""
    options: dict = {}
    for key in (
        "columns",
        "units",
        "fps",
        "scale",
        "scale_from",
        "point",
        "likelihood",
        "individual",
        "track",
    ):
        value = getattr(args, key, None)
        if value is not None:
            options[key] = value
    for key in ("head", "tail", "tip"):
        value = getattr(args, key, None)
        if value is not None:
            options[key] = int(value) if value.strip().isdigit() else value.strip()
    if args.y_down:
        options["y_down"] = True
    if args.drop_missing:
        options["drop_missing"] = True
    if args.smooth is not None:
        options["smooth"] = args.smooth
    if args.tank_format != "auto":
        options["format"] = args.tank_format
    return options
