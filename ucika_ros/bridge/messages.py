"""Model quantities -> ROS 2 messages: pure functions, no node, no rclpy context needed.

A publish tick is built one way: its numbers (:class:`TickValues`, from
:func:`model_tick` or :func:`tick_values`) filled into the templates of
:class:`SimMessageCache`, or into their serialized bytes (:class:`SerializedSimMessages`).
fish_sim publishes that (:class:`TickMessages`), the offline tools (bag writing without a
running graph) fill a SimMessageCache, and :func:`sim_messages` is one tick of a new one:
a bag made offline holds the same messages as one recorded from the nodes.

Conventions (REP-103/REP-105): world frame ``odom`` (x forward at t = 0, y left, z up),
body frame ``base_link`` at the centre of mass M, x along the body axis towards the nose.
Stamps are integer nanoseconds of sim time. A non-finite value never goes into a message:
:class:`NonFiniteError` is raised instead.
"""

from __future__ import annotations

import math
import struct
from typing import Any, Iterable, Mapping, NamedTuple, Sequence

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Quaternion, TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ucika_ros.bridge.cdr import CdrError, CdrReader, Trajectory
from ucika_ros.bridge.cdr import joint_trajectory as joint_trajectory_from_bytes
from ucika_ros.engine import NS_PER_S as _NS
from ucika_ros.model.power import PowerSample

__all__ = [
    "NonFiniteError",
    "WORLD_FRAME",
    "BODY_FRAME",
    "TAIL_JOINT",
    "JOINT_NAMES",
    "SIM_TOPICS",
    "stamp",
    "stamp_to_ns",
    "duration",
    "duration_to_ns",
    "yaw_quaternion",
    "body_velocity",
    "odometry",
    "odom_transform",
    "pose_stamped",
    "twist_stamped",
    "joint_states",
    "fin_angle",
    "tail_points",
    "markers",
    "clock",
    "diagnostic_status",
    "diagnostics",
    "joint_trajectory",
    "trajectory_points",
    "SerializedTrajectories",
    "sim_messages",
    "model_tick",
    "make_tick_values",
    "tick_values",
    "TickValues",
    "SimMessageCache",
    "SerializedSimMessages",
    "TickMessages",
]

WORLD_FRAME = "odom"
BODY_FRAME = "base_link"
TAIL_JOINT = "tail_link1_joint"  # theta1, driven by the motor
LINK3_JOINT = "tail_link3_joint"  # theta3, from the linkage
FIN_JOINT = "caudal_fin_joint"  # theta4 (fin angle relative to the body)
JOINT_NAMES = (TAIL_JOINT, LINK3_JOINT, FIN_JOINT)

#: Topics of one publish tick, in the order :func:`sim_messages` returns them.
SIM_TOPICS = ("odom", "pose", "twist", "joint_states", "fin_angle", "markers", "/clock")


class NonFiniteError(ValueError):
    """A NaN or infinite value was about to be put into a message."""


def _check(what: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise NonFiniteError(f"{what} is not finite ({v!r}); refusing to publish it")


# --------------------------------------------------------------------------- time


def stamp(stamp_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds (>= 0)."""
    ns = int(stamp_ns)
    if ns < 0:
        raise ValueError(f"stamp {stamp_ns!r} ns is negative")
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def stamp_to_ns(t: Time) -> int:
    return int(t.sec) * _NS + int(t.nanosec)


def duration(ns: int) -> Duration:
    """builtin_interfaces/Duration from integer nanoseconds (>= 0)."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f"duration {ns!r} ns is negative")
    return Duration(sec=ns // _NS, nanosec=ns % _NS)


def duration_to_ns(d: Duration) -> int:
    return int(d.sec) * _NS + int(d.nanosec)


# --------------------------------------------------------------------------- state


def _state(state: Sequence[float]) -> tuple[float, ...]:
    """The eight published entries of a model state (model.STATE_NAMES), all of it checked
    finite; a state with the fin's two wake states (model.WAKE_STATE_NAMES, not published)
    has ten."""
    values = tuple(float(v) for v in state)
    if len(values) not in (8, 10):
        raise ValueError(f"expected the 8- or 10-element state vector, got {len(values)} elements")
    _check("state", *values)
    return values[:8]


def yaw_quaternion(yaw: float) -> Quaternion:
    """Rotation by ``yaw`` about z."""
    _check("yaw", yaw)
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def body_velocity(state: Sequence[float]) -> tuple[float, float, float]:
    """(surge, sway, yaw rate) of M in base_link [m/s, m/s, rad/s]."""
    _, _, yaw, _, xr, yr, wr, _ = _state(state)
    c, s = math.cos(yaw), math.sin(yaw)
    return c * xr + s * yr, -s * xr + c * yr, wr


def pose_stamped(stamp_ns: int, state: Sequence[float]) -> PoseStamped:
    """Pose of base_link in odom (z = 0)."""
    x, y, yaw = _state(state)[:3]
    msg = PoseStamped()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.orientation = yaw_quaternion(yaw)
    return msg


def twist_stamped(stamp_ns: int, state: Sequence[float]) -> TwistStamped:
    """Velocity of base_link expressed in base_link: surge, sway, yaw rate."""
    surge, sway, wr = body_velocity(state)
    msg = TwistStamped()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = BODY_FRAME
    msg.twist.linear.x = surge
    msg.twist.linear.y = sway
    msg.twist.angular.z = wr
    return msg


def odometry(stamp_ns: int, state: Sequence[float]) -> Odometry:
    """nav_msgs/Odometry: pose in ``odom``, twist in ``base_link`` (covariances zero: exact)."""
    pose = pose_stamped(stamp_ns, state)
    twist = twist_stamped(stamp_ns, state)
    msg = Odometry()
    msg.header = pose.header
    msg.child_frame_id = BODY_FRAME
    msg.pose.pose = pose.pose
    msg.twist.twist = twist.twist
    return msg


def transform_stamped(transform: Mapping) -> TransformStamped:
    """geometry_msgs/TransformStamped of one of bridge.tf's transforms (a dict of its fields)."""
    h, t = transform["header"], transform["transform"]
    msg = TransformStamped()
    msg.header.stamp = Time(sec=int(h["stamp"]["sec"]), nanosec=int(h["stamp"]["nanosec"]))
    msg.header.frame_id = h["frame_id"]
    msg.child_frame_id = transform["child_frame_id"]
    tr, q = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y, tr.z = (float(t["translation"][a]) for a in "xyz")
    q.x, q.y, q.z, q.w = (float(t["rotation"][a]) for a in "xyzw")
    return msg


def odom_transform(stamp_ns: int, state: Sequence[float]) -> TransformStamped:
    """The transform odom -> base_link (REP-105) of the state, for /tf."""
    x, y, yaw = _state(state)[:3]
    msg = TransformStamped()
    msg.header.stamp = stamp(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    msg.transform.translation.x, msg.transform.translation.y = x, y
    msg.transform.rotation = yaw_quaternion(yaw)
    return msg


def joint_states(
    stamp_ns: int,
    theta1: float,
    theta1_rate: float,
    theta3: float,
    theta3_rate: float,
    fin_angle: float,
    fin_rate: float,
) -> JointState:
    """The three tail joints (position rad, velocity rad/s); no effort."""
    _check("joint state", theta1, theta1_rate, theta3, theta3_rate, fin_angle, fin_rate)
    msg = JointState()
    msg.header.stamp = stamp(stamp_ns)
    msg.name = list(JOINT_NAMES)
    msg.position = [float(theta1), float(theta3), float(fin_angle)]
    msg.velocity = [float(theta1_rate), float(theta3_rate), float(fin_rate)]
    return msg


def fin_angle(stamp_ns: int, fin_angle: float, fin_rate: float) -> JointState:  # noqa: F811
    """The caudal fin joint alone (theta4 relative to the body)."""
    _check("fin angle", fin_angle, fin_rate)
    msg = JointState()
    msg.header.stamp = stamp(stamp_ns)
    msg.name = [FIN_JOINT]
    msg.position = [float(fin_angle)]
    msg.velocity = [float(fin_rate)]
    return msg


# --------------------------------------------------------------------------- markers


def _get(obj: Any, *names: str, default: Any = None) -> Any:
    """First of ``names`` found as a key or an attribute of ``obj``."""
    for name in names:
        if isinstance(obj, Mapping) and name in obj:
            return obj[name]
        if hasattr(obj, name):
            return getattr(obj, name)
    return default


def tail_points(
    state: Sequence[float],
    theta1: float,
    theta3: float,
    fin: float,
    mo: float,
    oc: float,
    cf: float,
    fg: float,
) -> list[tuple[float, float]]:
    """World (x, y) of M, O, C, F, G from the joint angles, all measured from the body axis
    pointing backwards (theta = 0: the tail straight behind M)."""
    x, y, yaw = _state(state)[:3]
    _check("tail angle", theta1, theta3, fin)
    back = yaw + math.pi
    pts = [(x, y)]
    for length, angle in ((mo, 0.0), (oc, theta1), (cf, theta3), (fg, fin)):
        px, py = pts[-1]
        pts.append((px + length * math.cos(back + angle), py + length * math.sin(back + angle)))
    return pts


def _world_points(kinematics: Any) -> list[tuple[float, float]] | None:
    """Tail points O, C, F, G in odom from a kinematics object, if it provides them."""
    pts = _get(kinematics, "points", "tail_points")
    if pts is None:
        names = ("O", "C", "F", "G")
        found = [_get(kinematics, n, "point_" + n.lower(), n.lower()) for n in names]
        if any(p is None for p in found):
            return None
        pts = found
    elif isinstance(pts, Mapping):
        pts = [pts[k] for k in ("O", "C", "F", "G") if k in pts]
    out = []
    for p in pts:
        px, py = float(p[0]), float(p[1])
        _check("tail point", px, py)
        out.append((px, py))
    return out


def _marker(stamp_ns: int, ident: int, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
    m = Marker()
    m.header.stamp = stamp(stamp_ns)
    m.header.frame_id = WORLD_FRAME
    m.ns = "ucika1"
    m.id = ident
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


def markers(
    stamp_ns: int,
    kinematics: Any,
    state: Sequence[float] | None = None,
    body_length: float = 0.426,
    body_width: float = 0.12,
    body_height: float = 0.15,
) -> MarkerArray:
    """Body ellipsoid (id 0), tail links O-C-F (id 1, line strip), fin F-G (id 2), in odom.

    ``kinematics`` provides the tail points in odom, either as ``points`` (a sequence O, C,
    F, G of (x, y)) or as attributes/keys ``O``, ``C``, ``F``, ``G``; and the body pose as
    ``state`` (or pass ``state``).
    """
    state = state if state is not None else _get(kinematics, "state")
    if state is None:
        raise ValueError("markers need the state (body pose)")
    x, y, yaw = _state(state)[:3]
    pts = _world_points(kinematics)
    if pts is None or len(pts) < 4:
        raise ValueError("kinematics does not provide the tail points O, C, F, G")
    body = _marker(stamp_ns, 0, Marker.SPHERE, (0.9, 0.5, 0.1, 0.8))
    body.pose.position.x, body.pose.position.y = x, y
    body.pose.orientation = yaw_quaternion(yaw)
    body.scale.x, body.scale.y, body.scale.z = body_length, body_width, body_height
    links = _marker(stamp_ns, 1, Marker.LINE_STRIP, (0.2, 0.2, 0.8, 1.0))
    links.scale.x = 0.01
    links.points = [Point(x=px, y=py, z=0.0) for px, py in pts[:3]]
    fin = _marker(stamp_ns, 2, Marker.LINE_STRIP, (0.1, 0.7, 0.3, 1.0))
    fin.scale.x = 0.02
    fin.points = [Point(x=px, y=py, z=0.0) for px, py in pts[2:4]]
    msg = MarkerArray()
    msg.markers = [body, links, fin]
    return msg


# --------------------------------------------------------------------------- clock, diagnostics


def clock(stamp_ns: int) -> Clock:
    return Clock(clock=stamp(stamp_ns))


_LEVELS = {
    "OK": DiagnosticStatus.OK,
    "WARN": DiagnosticStatus.WARN,
    "ERROR": DiagnosticStatus.ERROR,
    "STALE": DiagnosticStatus.STALE,
}


def _level(level: int | str | bytes) -> bytes:
    if isinstance(level, str):
        return _LEVELS[level.upper()]
    if isinstance(level, int):
        return bytes([level])
    return level


def _value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)  # a string, never a float field
    return str(v)


def diagnostic_status(
    name: str,
    level: int | str | bytes,
    message: str,
    values: Mapping[str, Any] | Iterable[tuple[str, Any]] = (),
    hardware_id: str = "ucika1",
) -> DiagnosticStatus:
    items = values.items() if isinstance(values, Mapping) else values
    return DiagnosticStatus(
        level=_level(level),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=_value(v)) for k, v in items],
    )


def diagnostics(
    stamp_ns: int,
    *statuses: DiagnosticStatus,
    name: str | None = None,
    level: int | str | bytes = "OK",
    message: str = "",
    values: Mapping[str, Any] | Iterable[tuple[str, Any]] = (),
) -> DiagnosticArray:
    """DiagnosticArray of the given statuses, or of one status built from name/level/message."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp(stamp_ns)
    status = list(statuses)
    if name is not None:
        status.append(diagnostic_status(name, level, message, values))
    msg.status = status
    return msg


# --------------------------------------------------------------------------- actuation


def joint_trajectory(
    stamp_ns: int,
    times_ns: Sequence[int],
    samples: Sequence[tuple[float, float, float]],
    joint: str = TAIL_JOINT,
) -> JointTrajectory:
    """tail_actuation: points at absolute sim times ``times_ns`` (>= stamp_ns) with
    (position, velocity, acceleration); ``time_from_start`` is relative to the header stamp."""
    if len(times_ns) != len(samples):
        raise ValueError("as many times as samples are needed")
    msg = JointTrajectory()
    msg.header.stamp = stamp(stamp_ns)
    msg.joint_names = [joint]
    points = []
    for t_ns, (p, v, a) in zip(times_ns, samples):
        _check("actuation", p, v, a)
        points.append(
            JointTrajectoryPoint(
                positions=[float(p)],
                velocities=[float(v)],
                accelerations=[float(a)],
                time_from_start=duration(int(t_ns) - int(stamp_ns)),
            )
        )
    msg.points = points
    return msg


def trajectory_points(msg: JointTrajectory) -> Trajectory:
    """(stamp [ns], joint names, points) of a JointTrajectory object, as ``cdr.joint_trajectory``
    reads them from its serialized bytes: fish_sim takes either through the same checks."""
    return Trajectory(
        stamp_to_ns(msg.header.stamp),
        list(msg.joint_names),
        [
            (
                tuple(p.positions),
                tuple(p.velocities),
                tuple(p.accelerations),
                duration_to_ns(p.time_from_start),
            )
            for p in msg.points
        ],
    )


#: The fields of a trajectory's layout (SerializedTrajectories), per point.
_POINT_FIELDS = (
    "positions[0]",
    "velocities[0]",
    "accelerations[0]",
    "time_from_start.sec",
    "time_from_start.nanosec",
)


def _trajectory_fields(n: int) -> list[str]:
    """The fields of the layout of a trajectory of n points: the stamp, then each point's."""
    return ["header.stamp.sec", "header.stamp.nanosec"] + [
        f"points[{i}].{f}" for i in range(n) for f in _POINT_FIELDS
    ]


class SerializedTrajectories:
    """:func:`joint_trajectory` as serialized bytes (``Publisher.publish`` sends them as
    they are): one ``serialized.FixedLayout`` per point count, the last ``keep`` counts kept.
    The same message, without a Python object per point and its conversion to C. Where no
    layout is found for a count (another middleware's serializer), the message object.

    The layout of n points is derived from the one of 3 points, located once by the
    middleware's serializer (``FixedLayout``, 5-15 ms for each count it were built for):
    every point after the first has the same bytes (its sequences of one, the empty
    ``effort``, its time) at a fixed stride, which the 3 points' places must show; each
    derived layout is checked by reading it back (``cdr.joint_trajectory``). Where the
    3 points' layout does not have that form, each count is located on its own."""

    #: Points of the layout the others are derived from.
    BASE_POINTS = 3

    def __init__(self, joint: str = TAIL_JOINT, keep: int = 64, max_points: int = 64):
        self.joint = joint
        self.keep = int(keep)
        self.max_points = int(max_points)
        self._layouts: dict[int, Any] = {}
        self._pattern: tuple | None | bool = False  # (see _derive), made on first use

    def layout(self, n: int):
        """The layout of n points (None: none found, or more than max_points), made on first use."""
        if not 0 < n <= self.max_points:
            return None
        layout = self._layouts.pop(n, False)
        if layout is False:
            layout = self._derived(n)
            if layout is None:
                layout = self.located(n)
            while len(self._layouts) >= self.keep:
                self._layouts.pop(next(iter(self._layouts)))  # the least recently used
        self._layouts[n] = layout  # most recently used last
        return layout

    def located(self, n: int):
        """The layout of n points located by the middleware's serializer (None: not found)."""
        from .serialized import FixedLayout, LayoutError

        template = joint_trajectory(0, list(range(n)), [(0.0, 0.0, 0.0)] * n, self.joint)
        try:
            return FixedLayout(template, _trajectory_fields(n))
        except LayoutError:
            return None

    def _derived(self, n: int):
        """The layout of n points derived from the base layout (None: no such pattern)."""
        from .serialized import FixedLayout, LayoutError

        if self._pattern is False:
            self._pattern = self._derive()
        if self._pattern is None:
            return None
        order, head, count_at, chunk, header_places, first_places, later_places = self._pattern
        stride = len(chunk)
        data = head[:count_at] + struct.pack(order + "I", n) + head[count_at + 4 :] + chunk * (n - 1)
        places = list(header_places) + [(at, fmt, 2 + j) for j, (at, fmt) in enumerate(first_places)]
        places += [
            (at + (i - 1) * stride, fmt, 2 + 5 * i + j)
            for i in range(1, n)
            for j, (at, fmt) in enumerate(later_places)
        ]
        # distinct values, each a possible one (nanosec < 1e9)
        values = [1, 2]
        for i in range(n):
            values += [-(i + 1.25), i + 1.5, i + 1.75, 2 * i + 3, 2 * i + 4]
        fields = _trajectory_fields(n)

        def check(packed: bytes) -> None:
            want = Trajectory(
                1 * _NS + 2,
                [self.joint],
                [((-(i + 1.25),), (i + 1.5,), (i + 1.75,), (2 * i + 3) * _NS + 2 * i + 4) for i in range(n)],
            )
            try:
                read = joint_trajectory_from_bytes(packed)
            except CdrError as err:
                raise LayoutError(f"the derived layout of {n} points cannot be read: {err}") from None
            if read != want:
                raise LayoutError(f"the derived layout of {n} points does not read back its values")

        try:
            return FixedLayout.from_places(JointTrajectory, fields, data, order, places, values, check)
        except LayoutError:
            return None

    def _derive(self) -> tuple | None:
        """The pattern of the base layout's bytes: (byte order, the bytes to the end of the
        first point, the offset of the point count, the bytes of every later point, the
        header's places, the first point's, the second point's); None if its points do
        not repeat at a fixed stride."""
        base = self.located(self.BASE_POINTS)
        if base is None:
            return None
        data, order = bytes(base._buffer), base._order
        at = {k: (offset, fmt) for offset, fmt, k in base._located}
        points = [[at[2 + 5 * i + j] for j in range(5)] for i in range(self.BASE_POINTS)]
        ends = [p[4][0] + struct.calcsize(p[4][1]) for p in points]  # a point ends with its nanosec
        stride = ends[1] - ends[0]
        try:
            reader = CdrReader(data)
            reader.skip(8)  # header.stamp
            reader.string()  # header.frame_id
            for _ in range(reader.length()):
                reader.string()
            count = reader.uint32()
            count_at = reader.pos - 4
        except CdrError:
            return None
        if (
            count != self.BASE_POINTS
            or ends[-1] != base.size
            or stride % 8  # every later point at the same alignment
            or any(
                later[0] - earlier[0] != stride
                for p, q in zip(points[1:], points[2:])
                for earlier, later in zip(p, q)
            )
            or any(f != g for p in points for (_, f), (_, g) in zip(p, points[0]))
        ):
            return None
        header = [(at[0][0], at[0][1], 0), (at[1][0], at[1][1], 1)]
        return (
            order,
            data[: ends[0]],
            count_at,
            data[ends[0] : ends[1]],
            header,
            [tuple(x) for x in points[0]],
            [tuple(x) for x in points[1]],
        )

    def __call__(
        self, stamp_ns: int, times_ns: Sequence[int], samples: Sequence[tuple[float, float, float]]
    ) -> bytes | JointTrajectory:
        import numpy as np

        n = len(times_ns)
        if len(samples) != n:
            raise ValueError("as many times as samples are needed")
        layout = self.layout(n)
        if layout is None:
            return joint_trajectory(stamp_ns, times_ns, samples, self.joint)
        values = np.asarray(samples, dtype=float).reshape(n, 3)
        if not np.all(np.isfinite(values)):
            raise NonFiniteError(
                f"actuation is not finite ({values[~np.isfinite(values)][0]!r}); refusing to publish it"
            )
        stamp_ns = int(stamp_ns)
        offsets = [int(t) - stamp_ns for t in times_ns]
        if stamp_ns < 0 or min(offsets) < 0:
            raise ValueError(f"stamp {stamp_ns} ns and point times must be >= 0 and >= the stamp")
        flat = np.empty(2 + 5 * n)
        flat[0], flat[1] = stamp_ns // _NS, stamp_ns % _NS
        points = flat[2:].reshape(n, 5)
        points[:, :3] = values
        points[:, 3] = [d // _NS for d in offsets]
        points[:, 4] = [d % _NS for d in offsets]
        return layout.pack_array(flat)


# --------------------------------------------------------------------------- one publish tick


def _joint_angles(kinematics: Any, actuation: tuple[float, float, float] | None) -> tuple[float, ...]:
    """(theta1, theta1 rate, theta3, theta3 rate) of a tick: theta1 from ``actuation`` (or
    the kinematics' ``theta1``), theta3 from the kinematics (or under its ``linkage``)."""
    if actuation is not None:
        theta1, theta1_rate = float(actuation[0]), float(actuation[1])
    else:
        theta1 = float(_get(kinematics, "theta1"))
        theta1_rate = float(_get(kinematics, "theta1_rate", "rate1"))
    link = (
        kinematics
        if _get(kinematics, "theta3") is not None
        else _get(  # dynamics.Kinematics
            kinematics, "linkage", default=kinematics
        )
    )
    return theta1, theta1_rate, float(_get(link, "theta3")), float(_get(link, "theta3_rate", "rate3"))


def sim_messages(
    stamp_ns: int,
    state: Sequence[float],
    kinematics: Any,
    actuation: tuple[float, float, float] | None = None,
    *,
    publish_clock: bool = True,
    diagnostic: DiagnosticArray | None = None,
    body_length: float = 0.426,
    body_width: float = 0.12,
    body_height: float = 0.15,
) -> list[tuple[str, Any]]:
    """Everything fish_sim publishes at one publish tick, as (topic, message) pairs.

    ``kinematics`` is ``FishModel.kinematics(...)`` (or anything giving ``theta3`` and
    ``theta3_rate``, directly or under ``linkage``, and the tail points, see :func:`markers`);
    ``actuation`` is (theta1, rate, accel), taken from ``kinematics``
    (``theta1``, ``theta1_rate``) when omitted. Topic names are relative except ``/clock``
    and ``/diagnostics``, as in docs/CONTRACTS.md. The messages are new objects, filled as
    every tick is (:meth:`SimMessageCache.fill_values`).
    """
    cache = SimMessageCache(
        publish_clock=publish_clock, body_length=body_length, body_width=body_width, body_height=body_height
    )
    out = list(cache.fill(stamp_ns, state, kinematics, actuation))
    if diagnostic is not None:
        out.append(("/diagnostics", diagnostic))
    return out


class SimMessageCache:
    """:func:`sim_messages` for a stream of ticks, reusing the message objects (about 3x
    faster than building them anew; the values are the same). A publisher serialises a
    message when ``publish`` is called, so refilling it afterwards is safe."""

    def __init__(
        self,
        publish_clock: bool = True,
        body_length: float = 0.426,
        body_width: float = 0.12,
        body_height: float = 0.15,
        frame_prefix: str = "",
    ):
        # The templates: frame ids, joint names, marker shapes; fill_values sets the numbers.
        zero = [0.0] * 8
        kin = {"points": [(0.0, 0.0)] * 4}
        self._dims = (body_length, body_width, body_height)
        self.out = [
            ("odom", odometry(0, zero)),
            ("pose", pose_stamped(0, zero)),
            ("twist", twist_stamped(0, zero)),
            ("joint_states", joint_states(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
            ("fin_angle", fin_angle(0, 0.0, 0.0)),
            ("markers", markers(0, kin, zero, body_length, body_width, body_height)),
        ] + ([("/clock", clock(0))] if publish_clock else [])
        self.publish_clock = publish_clock
        d = dict(self.out)
        if frame_prefix:  # a fish among others: fishN/odom, fishN/base_link (REP-105)
            d["odom"].header.frame_id = frame_prefix + WORLD_FRAME
            d["odom"].child_frame_id = frame_prefix + BODY_FRAME
            d["pose"].header.frame_id = frame_prefix + WORLD_FRAME
            d["twist"].header.frame_id = frame_prefix + BODY_FRAME
            for m in d["markers"].markers:
                m.header.frame_id = frame_prefix + WORLD_FRAME
        self._odom, self._pose, self._twist = d["odom"], d["pose"], d["twist"]
        self._joints, self._fin, self._markers = d["joint_states"], d["fin_angle"], d["markers"]
        self._clock = d.get("/clock")

    def fill(
        self,
        stamp_ns: int,
        state: Sequence[float],
        kinematics: Any,
        actuation: tuple[float, float, float] | None = None,
    ) -> list[tuple[str, Any]]:
        return self.fill_values(tick_values(stamp_ns, state, kinematics, actuation))

    def fill_values(self, v: "TickValues") -> list[tuple[str, Any]]:
        """The messages of one tick from its numbers (:func:`make_tick_values`)."""
        st = Time(sec=v.sec, nanosec=v.nanosec)
        q = Quaternion(x=0.0, y=0.0, z=v.qz, w=v.qw)

        pose = self._pose
        pose.header.stamp = st
        pose.pose.position.x = v.x
        pose.pose.position.y = v.y
        pose.pose.orientation = q
        twist = self._twist
        twist.header.stamp = st
        twist.twist.linear.x = v.surge
        twist.twist.linear.y = v.sway
        twist.twist.angular.z = v.yaw_rate
        odom = self._odom
        odom.header.stamp = st
        odom.pose.pose = pose.pose
        odom.twist.twist = twist.twist
        self._joints.header.stamp = st
        self._joints.position = [v.theta1, v.theta3, v.fin]
        self._joints.velocity = [v.theta1_rate, v.theta3_rate, v.fin_rate]
        self._fin.header.stamp = st
        self._fin.position = [v.fin]
        self._fin.velocity = [v.fin_rate]
        body, links, fin_marker = self._markers.markers
        for m in (body, links, fin_marker):
            m.header.stamp = st
        body.pose.position.x = v.x
        body.pose.position.y = v.y
        body.pose.orientation = q
        links.points = [Point(x=px, y=py, z=0.0) for px, py in v.points[:3]]
        fin_marker.points = [Point(x=px, y=py, z=0.0) for px, py in v.points[2:4]]
        if self._clock is not None:
            self._clock.clock = st
        return self.out


class TickValues(NamedTuple):
    """The numbers of one publish tick (what :class:`SimMessageCache` and
    :class:`SerializedSimMessages` put into the messages)."""

    sec: int
    nanosec: int
    x: float
    y: float
    qz: float  # the yaw quaternion (x = y = 0)
    qw: float
    surge: float
    sway: float
    yaw_rate: float
    theta1: float
    theta3: float
    fin: float
    theta1_rate: float
    theta3_rate: float
    fin_rate: float
    points: tuple  # O, C, F, G in odom: ((x, y), ...)


def tick_values(
    stamp_ns: int,
    state: Sequence[float],
    kinematics: Any,
    actuation: tuple[float, float, float] | None = None,
) -> TickValues:
    """The numbers of one publish tick from a kinematics object (see :func:`sim_messages`),
    checked finite (NonFiniteError) and the stamp >= 0."""
    theta1, theta1_rate, theta3, theta3_rate = _joint_angles(kinematics, actuation)
    pts = _world_points(kinematics)
    if pts is None or len(pts) < 4:
        raise ValueError("kinematics does not provide the tail points O, C, F, G")
    return make_tick_values(stamp_ns, state, theta1, theta1_rate, theta3, theta3_rate, tuple(pts[:4]))


def make_tick_values(
    stamp_ns: int,
    state: Sequence[float],
    theta1: float,
    theta1_rate: float,
    theta3: float,
    theta3_rate: float,
    points: tuple,
) -> TickValues:
    """The numbers of one publish tick (``points``: O, C, F, G as (x, y) pairs in odom),
    checked finite (NonFiniteError) and the stamp >= 0."""
    s = _state(state)
    x, y, yaw, fin, _, _, wr, fin_rate = s
    _check("joint state", theta1, theta1_rate, theta3, theta3_rate)
    for px, py in points:
        _check("tail point", px, py)
    ns = int(stamp_ns)
    if ns < 0:
        raise ValueError(f"stamp {stamp_ns!r} ns is negative")
    surge, sway, _ = body_velocity(s)
    return TickValues(
        ns // _NS,
        ns % _NS,
        x,
        y,
        math.sin(0.5 * yaw),
        math.cos(0.5 * yaw),
        surge,
        sway,
        wr,
        theta1,
        theta3,
        fin,
        theta1_rate,
        theta3_rate,
        fin_rate,
        points,
    )


def model_tick(model: Any, stamp_ns: int, state: Sequence[float], sample: Sequence[float]):
    """(TickValues, PowerSample or None) of a FishModel's state and actuation sample: one
    compiled call (``FishModel.tick_quantities``), or, with theta1 beyond the tail
    polynomial's range, ``FishModel.kinematics`` on the exact linkage and no power sample
    (the caller computes it: ``model.power.power_sample``)."""
    q = model.tick_quantities(state, sample)
    if q is None:
        return tick_values(stamp_ns, state, model.kinematics(state, sample), sample), None
    points = ((q[2], q[3]), (q[4], q[5]), (q[6], q[7]), (q[8], q[9]))
    values = make_tick_values(stamp_ns, state, sample[0], sample[1], q[0], q[1], points)
    return values, PowerSample(*q[10:])


_STAMP = ("header.stamp.sec", "header.stamp.nanosec")
#: The numbers of each state topic that change from tick to tick (bridge/serialized.py).
_TICK_FIELDS = {
    "odom": _STAMP
    + (
        "pose.pose.position.x",
        "pose.pose.position.y",
        "pose.pose.orientation.z",
        "pose.pose.orientation.w",
        "twist.twist.linear.x",
        "twist.twist.linear.y",
        "twist.twist.angular.z",
    ),
    "pose": _STAMP + ("pose.position.x", "pose.position.y", "pose.orientation.z", "pose.orientation.w"),
    "twist": _STAMP + ("twist.linear.x", "twist.linear.y", "twist.angular.z"),
    "joint_states": _STAMP + tuple(f"{field}[{i}]" for field in ("position", "velocity") for i in range(3)),
    "fin_angle": _STAMP + ("position[0]", "velocity[0]"),
    "markers": tuple(f"markers[{m}].{f}" for m in range(3) for f in _STAMP)
    + (
        "markers[0].pose.position.x",
        "markers[0].pose.position.y",
        "markers[0].pose.orientation.z",
        "markers[0].pose.orientation.w",
    )
    + tuple(f"markers[1].points[{i}].{a}" for i in range(3) for a in "xy")
    + tuple(f"markers[2].points[{i}].{a}" for i in range(2) for a in "xy"),
    "/clock": ("clock.sec", "clock.nanosec"),
}


class SerializedSimMessages:
    """What :class:`SimMessageCache` gives, as serialized bytes (``Publisher.publish``
    sends them as they are): the same values, 5-10x less time per tick.

    Built from a :class:`SimMessageCache` (its messages are the templates: frame ids, joint
    names, marker shapes). Raises ``serialized.LayoutError`` if a message's layout cannot be found (then publish
    the cache's messages instead).
    """

    def __init__(self, cache: SimMessageCache):
        from .serialized import FixedLayout

        self.publish_clock = cache.publish_clock
        self._layouts = [(topic, FixedLayout(msg, _TICK_FIELDS[topic])) for topic, msg in cache.out]

    def fill(
        self,
        stamp_ns: int,
        state: Sequence[float],
        kinematics: Any,
        actuation: tuple[float, float, float] | None = None,
    ) -> list[tuple[str, bytes]]:
        return self.fill_values(tick_values(stamp_ns, state, kinematics, actuation))

    def fill_values(self, v: TickValues) -> list[tuple[str, bytes]]:
        """The serialized messages of one tick from its numbers (:func:`make_tick_values`)."""
        t = (v.sec, v.nanosec)
        (o, c, f, g) = v.points
        values = {
            "odom": t + (v.x, v.y, v.qz, v.qw, v.surge, v.sway, v.yaw_rate),
            "pose": t + (v.x, v.y, v.qz, v.qw),
            "twist": t + (v.surge, v.sway, v.yaw_rate),
            "joint_states": t + (v.theta1, v.theta3, v.fin, v.theta1_rate, v.theta3_rate, v.fin_rate),
            "fin_angle": t + (v.fin, v.fin_rate),
            "markers": t + t + t + (v.x, v.y, v.qz, v.qw) + o + c + f + f + g,
            "/clock": t,
        }
        return [(topic, layout.pack(values[topic])) for topic, layout in self._layouts]


class TickMessages:
    """What fish_sim publishes at each publish tick of a FishModel, built one way: the numbers
    (:func:`model_tick`) into reused templates (:class:`SimMessageCache`), as serialized
    bytes (:class:`SerializedSimMessages`) where their layouts were found, else as message
    objects (another middleware's serializer; ``fallback`` then says why)."""

    def __init__(
        self,
        publish_clock: bool = True,
        body_length: float = 0.426,
        body_width: float = 0.12,
        body_height: float = 0.15,
        frame_prefix: str = "",
    ):
        from .serialized import LayoutError

        cache = SimMessageCache(publish_clock, body_length, body_width, body_height, frame_prefix)
        self.fallback: str | None = None
        try:
            self._fill = SerializedSimMessages(cache).fill_values
        except LayoutError as err:
            self._fill, self.fallback = cache.fill_values, str(err)

    @classmethod
    def for_params(cls, params: Any, publish_clock: bool = True, frame_prefix: str = "") -> "TickMessages":
        """The messages of a fish of parameter set ``params`` (the markers' body box: twice
        the nose length, and the body's width and height)."""
        dims = (
            2.0 * params["body.nose_length"],
            2.0 * params["body.semi_axis_horizontal"],
            2.0 * params["body.semi_axis_vertical"],
        )
        return cls(publish_clock, *dims, frame_prefix=frame_prefix)

    def __call__(self, model: Any, stamp_ns: int, state: Sequence[float], sample: Sequence[float]):
        """((topic, message or bytes) pairs, PowerSample or None) of a tick (see :func:`model_tick`)."""
        values, power = model_tick(model, stamp_ns, state, sample)
        return self._fill(values), power
