"""Many fish in one world: what each fish's nodes are given, shared by ``ucika run --fish N``
and ``launch/fleet.launch.py`` (docs/nodes.md, "Many fish in one world").

Fish k (1..N) is a fish_sim and a motor_driver in the namespace ``fishk``, every topic of
theirs relative (``/fishk/odom``, ``/fishk/tail_actuation``, ``/fishk/motor_torque``, ...),
its frames prefixed ``fishk/`` (``fishk/odom`` -> ``fishk/base_link``, under the one
``world`` frame of /tf_static, REP-105). fish1's fish_sim is the world's clock: it alone
publishes /clock; every other fish_sim follows it (``follow_clock``), so all stamps are one
sim time. The fish start ``spacing`` m apart along y (fish k at y0 + (k - 1) spacing), all
heading the first fish's way. One fish (N = 1) is the classic graph: no namespace, no prefix.

No ROS import: plain data for a launch file, the in-process graph and process tests.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FishSpec", "fleet", "MAX_FISH", "DEFAULT_SPACING"]

#: The most fish one graph is built for (each is two nodes and ~25 DDS entities).
MAX_FISH = 64
#: Metres between neighbouring fish at the start (about two body lengths).
DEFAULT_SPACING = 1.0


@dataclass(frozen=True)
class FishSpec:
    """One fish of a world: its namespace, frame prefix, start pose and clock role."""

    namespace: str  # "fish1", or "" for a lone fish
    initial_pose: tuple[float, float, float]  # x, y [m], yaw [rad] in its odom (= world)
    clock_source: bool  # publishes /clock; the others follow it

    @property
    def frame_prefix(self) -> str:
        return f"{self.namespace}/" if self.namespace else ""

    def fish_sim_parameters(self) -> dict:
        """fish_sim's parameters for this fish (after the params file)."""
        x, y, yaw = self.initial_pose
        return {
            "frame_prefix": self.frame_prefix,
            "publish_clock": self.clock_source,
            "follow_clock": not self.clock_source,
            "initial_pose.x": float(x),
            "initial_pose.y": float(y),
            "initial_pose.yaw": float(yaw),
        }

    def ros_args(self, parameters: dict | None = None) -> list[str]:
        """``--ros-args`` for a node of this fish: its namespace and ``parameters``."""
        args = ["--ros-args"]
        if self.namespace:
            args += ["-r", f"__ns:=/{self.namespace}"]
        for name, value in (parameters or {}).items():
            text = ("true" if value else "false") if isinstance(value, bool) else repr(value)
            if isinstance(value, str):
                text = value if value else "''"
            args += ["-p", f"{name}:={text}"]
        return args


def fleet(
    n: int, spacing: float = DEFAULT_SPACING, first_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> list[FishSpec]:
    """The fish of a world of ``n`` (module docstring). ValueError for n outside 1..MAX_FISH
    or a non-finite spacing."""
    import math

    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_FISH:
        raise ValueError(f"--fish {n!r}: allowed: an integer from 1 to {MAX_FISH}")
    if not math.isfinite(spacing):
        raise ValueError(f"--fish-spacing {spacing!r}: allowed: a finite number of metres")
    x, y, yaw = (float(v) for v in first_pose)
    if n == 1:
        return [FishSpec("", (x, y, yaw), True)]
    return [FishSpec(f"fish{k}", (x, y + (k - 1) * spacing, yaw), k == 1) for k in range(1, n + 1)]
