"""Keep DDS on this machine: the environment everything sets before ``rclpy.init``.

Fast DDS reads ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the first participant is created, and
the package's profile (``config/fastdds_loopback.xml``) allows only shared memory and UDP on
127.0.0.1. So every entry point that starts rclpy (the nodes' ``main``, ``ucika run``, demos,
benchmarks, the test suite's conftest) calls::

    from ucika_ros.bridge.dds import ensure_loopback_dds
    ensure_loopback_dds()            # before rclpy.init()

This module imports neither rclpy nor any message package.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = [
    "DEFAULT_DOMAIN_ID",
    "DdsConfigError",
    "PROFILE_NAME",
    "ensure_loopback_dds",
    "find_loopback_profile",
]

PACKAGE = "ucika_ros"
PROFILE_NAME = "fastdds_loopback.xml"
# Used when neither the caller nor the environment picks a domain (ROS's own default is 0,
# shared by every ROS 2 program around): the README's commands and `.ci/run` use it too.
DEFAULT_DOMAIN_ID = 42
# The RMWs the profile applies to; any other RMW would ignore it.
FASTDDS_RMWS = ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


class DdsConfigError(RuntimeError):
    """The loopback-only DDS setup cannot be guaranteed (missing profile, other RMW)."""


def _candidates() -> list[Path]:
    here = Path(__file__).resolve()
    paths = [here.parents[2] / "config" / PROFILE_NAME]  # source tree / symlink install
    try:
        from importlib.resources import files

        paths.append(Path(str(files(PACKAGE) / "config" / PROFILE_NAME)))  # package data
    except (ModuleNotFoundError, TypeError):
        pass
    try:
        from ament_index_python.packages import get_package_share_directory

        paths.append(Path(get_package_share_directory(PACKAGE)) / "config" / PROFILE_NAME)
    except Exception:  # not importable, AMENT_PREFIX_PATH unset, package not indexed
        pass
    paths.append(Path(sys.prefix) / "share" / PACKAGE / "config" / PROFILE_NAME)
    return paths


def find_loopback_profile() -> Path:
    """The package's loopback-only Fast DDS profile: source tree, package data or share/."""
    for path in _candidates():
        if path.is_file():
            return path
    raise DdsConfigError(
        f"cannot find {PROFILE_NAME}; looked in: " + ", ".join(str(p) for p in _candidates())
    )


def ensure_loopback_dds(
    domain_id: int | None = None,
    profile: str | os.PathLike | None = None,
    environ: dict | None = None,
) -> dict[str, str]:
    """Set the DDS environment for a loopback-only ROS 2 process; return the values in force.

    * ``FASTRTPS_DEFAULT_PROFILES_FILE``: ``profile`` if given, else kept if already set
      (it must name an existing file), else the package's loopback profile.
    * ``ROS_DOMAIN_ID``: ``domain_id`` if given, else kept if set, else ``DEFAULT_DOMAIN_ID``.
    * ``RMW_IMPLEMENTATION``: ``rmw_fastrtps_cpp`` unless a Fast DDS RMW is already chosen;
      another RMW would not read the profile, so that is an error.

    Call it before ``rclpy.init``. ``environ`` defaults to ``os.environ``.
    """
    env = os.environ if environ is None else environ

    if profile is not None:
        path = Path(profile).resolve()
        if not path.is_file():
            raise DdsConfigError(f"Fast DDS profile '{path}' does not exist")
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
    elif env.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
        if not Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).is_file():
            raise DdsConfigError(
                "FASTRTPS_DEFAULT_PROFILES_FILE names a missing file: "
                f"'{env['FASTRTPS_DEFAULT_PROFILES_FILE']}' (Fast DDS would fall back to "
                "all interfaces)"
            )
    else:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(find_loopback_profile())

    if domain_id is not None:
        domain_id = int(domain_id)
        if not 0 <= domain_id <= 232:
            raise DdsConfigError(f"ROS_DOMAIN_ID must be in 0..232, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    elif not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(DEFAULT_DOMAIN_ID)

    rmw = env.get("RMW_IMPLEMENTATION")
    if not rmw:
        env["RMW_IMPLEMENTATION"] = FASTDDS_RMWS[0]
    elif rmw not in FASTDDS_RMWS:
        raise DdsConfigError(
            f"RMW_IMPLEMENTATION={rmw} would ignore the loopback-only Fast DDS profile; "
            f"use one of {', '.join(FASTDDS_RMWS)}"
        )

    keys = ("FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_DOMAIN_ID", "RMW_IMPLEMENTATION")
    return {key: env[key] for key in keys}
