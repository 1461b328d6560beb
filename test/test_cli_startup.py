"""Start-up: every ``--help`` of ``ucika`` imports no numerical or ROS library (numba, scipy,
matplotlib, rclpy), checked in a fresh interpreter; commands still parse as before."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ucika_ros.cli.main import SUBCOMMANDS, build_parser, command_module

HEAVY = ("numba", "scipy", "matplotlib", "rclpy")

PROBE = """
import json, sys
from ucika_ros.cli.main import main
try:
    main(sys.argv[1:])
except SystemExit as exit:
    code = exit.code
print(json.dumps({"code": code, "loaded": sorted(m for m in %r if m in sys.modules)}))
""" % (HEAVY,)


def help_of(*words: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", PROBE, *words, "--help"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    last = out.stdout.strip().splitlines()[-1]
    return {**json.loads(last), "text": out.stdout}


@pytest.mark.parametrize(
    "words",
    [()]
    + [(name,) for name in SUBCOMMANDS]
    + [("bag", action) for action in ("info", "export", "plot", "repair")],
    ids=lambda words: " ".join(words) or "ucika",
)
def test_help_imports_no_heavy_library(words):
    result = help_of(*words)
    assert result["code"] == 0
    assert result["loaded"] == [], f"ucika {' '.join(words)} --help imported {result['loaded']}"
    assert "usage: ucika" in result["text"]


def test_top_level_help_lists_every_command_with_its_line():
    text = help_of()["text"]
    for name in SUBCOMMANDS:
        module = command_module(name)
        assert name in text and module.HELP.split()[0] in text


def test_only_the_named_command_is_built():
    parser = build_parser(["simulate", "--bag", "x"])
    args = parser.parse_args(["simulate", "--bag", "x", "--duration", "2"])
    assert args.command == "simulate" and args.duration == 2.0 and callable(args.func)
    full = build_parser()  # without argv: every command in full (docs, completion)
    assert full.parse_args(["bag", "info", "B"]).bag == "B"


@pytest.mark.parametrize("words", [(), ("bag", "info")], ids=["ucika", "bag info"])
def test_the_command_list_and_the_bag_tools_help_skip_the_parameter_specs(words):
    """`ucika --help` lists the commands without building their options, so the model's
    parameter specs (and yaml) are not imported; nor are they for the bag tools."""
    probe = PROBE.replace(repr(HEAVY), repr(("ucika_ros.model.parameters", "yaml")))
    out = subprocess.run(
        [sys.executable, "-c", probe, *words, "--help"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1])["loaded"] == []


# ------------------------------------------------------------------ the end of the process
EXIT_PROBE = """
import atexit, sys
atexit.register(lambda: print("TEARDOWN RAN", flush=True))
from ucika_ros.cli.main import main
sys.exit(main())
"""


def _program(tmp_path, ros_domain_id, *words: str) -> subprocess.CompletedProcess:
    import os
    from pathlib import Path

    env = dict(os.environ)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(
        Path(__file__).resolve().parents[1] / "config" / "fastdds_loopback.xml"
    )
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    return subprocess.run(
        [sys.executable, "-c", EXIT_PROBE, *words],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=str(tmp_path),
    )


@pytest.mark.ros
def test_ucika_run_ends_without_the_interpreters_teardown_and_loses_no_output(tmp_path, ros_domain_id):
    """`ucika run` (EXIT_WITHOUT_TEARDOWN) ends the process once it has returned: no atexit
    handler runs (the interpreter's teardown and Fast DDS's factory destructor, 0.15 s, are
    skipped), yet everything it printed arrives (stdout is a pipe here: block-buffered)
    with its exit status, and the bag it wrote is complete."""
    out = _program(tmp_path, ros_domain_id, "run", "--duration", "1", "--bag", "b", "--no-progress")
    assert out.returncode == 0, out.stderr
    assert "TEARDOWN RAN" not in out.stdout
    assert "real-time factor" in out.stdout and "bag: b" in out.stdout.splitlines()[-1]
    assert (tmp_path / "b" / "metadata.yaml").is_file()
    # a user's error still gives its status, and its message, without the teardown
    bad = _program(tmp_path, ros_domain_id, "run", "--duration", "-1", "--no-bag")
    assert bad.returncode == 2 and "--duration" in bad.stderr and "TEARDOWN RAN" not in bad.stdout


def test_other_commands_end_with_the_interpreters_teardown(tmp_path, ros_domain_id):
    """Only a command that declares EXIT_WITHOUT_TEARDOWN skips it: the others (which may
    leave temporary files or pools to the interpreter's exit) run the atexit handlers."""
    out = _program(tmp_path, ros_domain_id, "bag", "info", "no_such_bag")
    assert out.returncode == 2 and "no_such_bag" in out.stderr and "TEARDOWN RAN" in out.stdout
    assert [n for n in SUBCOMMANDS if getattr(command_module(n), "EXIT_WITHOUT_TEARDOWN", False)] == ["run"]
