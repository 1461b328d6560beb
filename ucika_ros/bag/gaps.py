"""Ticks missing from fish_sim's fixed publish grid, on a live recording or in a bag.

fish_sim stamps every state message of one tick with the tick's sim time, and ticks come at
fixed steps of sim time (``1/publish_rate``, rounded to the integrator step). So a stamped
topic's header stamps, in order, step by the grid period P; a step of k P (rounded) means
k - 1 ticks were lost (by DDS, a full queue, a recorder that fell behind). P is the smallest step seen.
A stamp equal to the previous one (fish_sim re-publishing /clock while it waits) or before
it (``~/reset``) is not a step. More than ``MAX_STEPS`` distinct steps mean the topic has
no grid (some other publisher), and nothing is reported for it.

Reading a stamp costs no deserialization: in each of ``STAMPED_TYPES`` the stamp
(int32 sec, uint32 nanosec) is the first field, right after the 4-byte CDR header (as in
rosgraph_msgs/Clock).
"""

from __future__ import annotations

import struct
from collections import Counter
from typing import Iterable

from ucika_ros.bridge.cdr import CdrError, CdrReader

__all__ = ["GAPS_PREFIX", "STAMPED_TYPES", "GridGaps", "cdr_stamp_ns", "bag_gaps", "format_gaps"]

#: The types whose CDR starts with the stamp (std_msgs/Header first). Not /clock's
#: rosgraph_msgs/Clock (its stamp is first too): fish_sim also publishes it off the grid,
#: at the step where it starts to wait for tail_actuation, for the driver.
STAMPED_TYPES = frozenset(
    {
        "nav_msgs/msg/Odometry",
        "geometry_msgs/msg/PoseStamped",
        "geometry_msgs/msg/TwistStamped",
        "sensor_msgs/msg/JointState",
    }
)
MAX_STEPS = 64
#: metadata.yaml custom_data key prefix of the recorder's gap summaries.
GAPS_PREFIX = "ucika_ros.gaps."


#: builtin_interfaces/Time (int32 sec, uint32 nanosec) in little-endian CDR.
_STAMP_LE = struct.Struct("<iI")


def cdr_stamp_ns(data: bytes) -> int | None:
    """The stamp at the start of a CDR message of a STAMPED_TYPES type [ns], or None."""
    if len(data) < 12:
        return None
    if data[1] == 1:  # plain little-endian CDR (every ROS 2 middleware): the stamp opens it
        sec, nsec = _STAMP_LE.unpack_from(data, 4)
        return sec * 1_000_000_000 + nsec if nsec < 1_000_000_000 else None
    reader = CdrReader(data)
    if not reader.plain:
        return None
    try:
        return reader.time_ns()
    except CdrError:
        return None


class GridGaps:
    """The steps between successive stamps of one topic, and the ticks they miss."""

    __slots__ = ("last", "stamps", "steps", "_grid")

    def __init__(self) -> None:
        self.last: int | None = None
        self.stamps = 0  # stamps seen (duplicates included)
        self.steps: Counter = Counter()  # step [ns] -> times seen
        self._grid = True

    def add(self, stamp_ns: int | None) -> None:
        if stamp_ns is None:
            return
        self.stamps += 1
        last, self.last = self.last, stamp_ns
        if last is None or stamp_ns <= last:
            return
        if self._grid:
            steps = self.steps
            steps[stamp_ns - last] += 1
            if len(steps) > MAX_STEPS:
                self._grid = False
                steps.clear()

    @property
    def period_ns(self) -> int | None:
        """The grid period (the smallest step), None without a grid or before two stamps."""
        return min(self.steps) if self._grid and self.steps else None

    def _missed(self) -> Iterable[int]:
        period = self.period_ns
        if period is None:
            return
        for step, times in self.steps.items():
            # Rounded: ticks fall on the integrator's steps, so a grid whose period is not a
            # whole number of steps steps by P and P + h (e.g. 30 and 35 ms).
            k = round(step / period)
            if k >= 2:
                yield from [k - 1] * times

    @property
    def missing(self) -> int | None:
        """Ticks missing from the grid (None: the topic has no grid)."""
        return None if self.period_ns is None else sum(self._missed())

    @property
    def gaps(self) -> int | None:
        """Places where one or more ticks are missing."""
        return None if self.period_ns is None else sum(1 for _ in self._missed())

    def summary(self) -> str:
        period = self.period_ns
        if period is None:
            return f"{self.stamps} stamps, no fixed grid"
        return f"{self.missing} missing in {self.gaps} gaps ({self.stamps} stamps, grid {period * 1e-9:g} s)"


def bag_gaps(bag, topics: Iterable[str] | None = None) -> dict[str, GridGaps]:
    """GridGaps of every stamped topic of ``bag`` (a ``ucika_ros.bag.reader.Bag``)."""
    names = [
        t.name
        for t in bag.topics.values()
        if t.type in STAMPED_TYPES and (topics is None or t.name in topics) and t.message_count > 0
    ]
    found = {name: GridGaps() for name in names}
    if names:
        for message in bag.messages(names):
            found[message.topic].add(cdr_stamp_ns(message.data))
    return found


def format_gaps(found: dict[str, GridGaps]) -> list[str]:
    return [f"{name}: {g.summary()}" for name, g in found.items()]
