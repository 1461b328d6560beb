"""/tf from the robot's URDF and joint angles, as robot_state_publisher computes it, without ROS.

``transforms(urdf, positions, stamp_ns)`` gives, for every joint of the URDF (bridge/urdf.py),
the transform parent link -> child link at the joint's angle: the joint's ``origin`` (xyz,
rpy) followed by the rotation about its ``axis`` by the angle (a ``mimic`` joint: multiplier
times its leader's angle plus offset), as robot_state_publisher puts on /tf (revolute
joints) and /tf_static (fixed ones). ``odom_transform`` is odom -> base_link (REP-105).
Each transform is a dict with the fields of geometry_msgs/TransformStamped, so
``bag.codec.encode("tf2_msgs/msg/TFMessage", {"transforms": [...]})`` writes it into a bag
where tf2_msgs cannot be imported (bag/typedefs.py defines TFMessage).

``static_transforms`` is /tf_static: ``world`` -> odom (identity: every fish's odom frame is
the world frame, each fish's pose in it its own; REP-105) and the URDF's fixed joints.
``joint_columns`` gives the joint transforms of a whole run at once (numpy arrays), for
bag writers that pack many ticks together. ``frame_prefix(namespace)`` is the prefix of a
fish's frames (``fish1`` -> ``fish1/``: ``fish1/odom``, ``fish1/base_link``).

``place_links(urdf, lookup)`` is the reading side, as Foxglove's 3D panel does it: every
link's pose in the tree's root frame from the transforms alone (``lookup(child)`` ->
(parent, translation, quaternion), the latest of each child).

No rclpy, no message packages: plain floats and dicts. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Callable, Iterator, Mapping

__all__ = [
    "UrdfJoint",
    "urdf_joints",
    "transforms",
    "odom_transform",
    "static_transforms",
    "joint_columns",
    "moving_joints",
    "joint_rotations",
    "frame_prefix",
    "place_links",
    "quaternion_rotate",
    "WORLD_FRAME",
    "TF_QOS",
    "TF_STATIC_QOS",
]

#: The frame every fish's odom hangs from (/tf_static world -> <prefix>odom, identity).
WORLD_FRAME = "world"
#: /tf as tf2's TransformBroadcaster offers it (rclcpp/rclpy: keep_last 100, reliable, volatile).
TF_QOS = {"history": "keep_last", "depth": 100, "reliability": "reliable", "durability": "volatile"}
#: /tf_static as tf2's StaticTransformBroadcaster offers it: latched (transient_local, depth 1).
TF_STATIC_QOS = {
    "history": "keep_last",
    "depth": 1,
    "reliability": "reliable",
    "durability": "transient_local",
}

Vector = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # revolute | continuous | prismatic | fixed
    parent: str
    child: str
    xyz: Vector
    rotation: Quaternion  # the origin's rpy
    axis: Vector
    mimic: tuple[str, float, float] | None  # (leader, multiplier, offset)


def _floats(text: str | None, default: Vector) -> Vector:
    if not text:
        return default
    values = tuple(float(v) for v in text.split())
    if len(values) != 3:
        raise ValueError(f"URDF: expected three numbers, got {text!r}")
    return values  # type: ignore[return-value]


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> Quaternion:
    """URDF's rpy (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)) as a quaternion."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quaternion_rotate(q: Quaternion, v: Vector) -> Vector:
    """v turned by the unit quaternion q."""
    x, y, z, w = q
    p = quaternion_multiply(quaternion_multiply(q, (v[0], v[1], v[2], 0.0)), (-x, -y, -z, w))
    return p[0], p[1], p[2]


def urdf_joints(urdf: str) -> list[UrdfJoint]:
    """The joints of a URDF (XML text), in document order."""
    root = ET.fromstring(urdf)
    joints = []
    for j in root.iter("joint"):
        origin = j.find("origin")
        rpy = _floats(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
        axis = j.find("axis")
        mimic = j.find("mimic")
        joints.append(
            UrdfJoint(
                name=j.get("name"),
                kind=j.get("type"),
                parent=j.find("parent").get("link"),
                child=j.find("child").get("link"),
                xyz=_floats(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0)),
                rotation=quaternion_from_rpy(*rpy),
                axis=_floats(axis.get("xyz") if axis is not None else None, (1.0, 0.0, 0.0)),
                mimic=(
                    (mimic.get("joint"), float(mimic.get("multiplier", "1")), float(mimic.get("offset", "0")))
                    if mimic is not None
                    else None
                ),
            )
        )
    return joints


def _stamped(stamp_ns: int, parent: str, child: str, xyz: Vector, q: Quaternion) -> dict:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return {
        "header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": parent},
        "child_frame_id": child,
        "transform": {
            "translation": {"x": xyz[0], "y": xyz[1], "z": xyz[2]},
            "rotation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
        },
    }


def _moving_joint_angles(joints: list[UrdfJoint], positions: Mapping, convert: Callable) -> Iterator:
    """(joint, angle) of every moving joint, the angle ``convert(positions[name])`` (mimic
    joints: their leader's, times the multiplier, plus the offset); a joint type other than
    fixed, revolute or continuous is a ValueError."""
    for j in joints:
        if j.kind == "fixed":
            continue
        if j.kind not in ("revolute", "continuous"):
            raise ValueError(f"joint '{j.name}': type {j.kind!r} is not supported")
        if j.mimic is not None:
            leader, multiplier, offset = j.mimic
            yield j, multiplier * convert(positions[leader]) + offset
        else:
            yield j, convert(positions[j.name])


def moving_joints(
    joints: list[UrdfJoint], positions: Mapping[str, float]
) -> list[tuple[str, str, Vector, Quaternion]]:
    """(parent, child, xyz, rotation) of every moving joint at ``positions`` (joint name ->
    angle [rad]; mimic joints follow their leader): the joint's origin followed by the
    rotation about its axis. A moving joint without a position is a KeyError."""
    out = []
    for j, angle in _moving_joint_angles(joints, positions, lambda value: value):
        n = math.sqrt(sum(a * a for a in j.axis))
        s = math.sin(angle / 2) / n
        q = quaternion_multiply(
            j.rotation, (j.axis[0] * s, j.axis[1] * s, j.axis[2] * s, math.cos(angle / 2))
        )
        out.append((j.parent, j.child, j.xyz, q))
    return out


def joint_rotations(joints: list[UrdfJoint]) -> Callable[[Mapping[str, float]], list]:
    """``moving_joints`` of ``joints`` as a function of the positions, what does not change
    from call to call (which joints move, their axes' norms) worked out once: the same
    numbers, computed the same way, and the same errors (a live writer's per-message /tf)."""
    if any(j.kind not in ("fixed", "revolute", "continuous") for j in joints):
        return lambda positions: moving_joints(joints, positions)  # (its ValueError)
    plan = [
        (
            j.name,
            j.mimic,
            *j.axis,
            math.sqrt(sum(a * a for a in j.axis)),
            j.rotation,
            j.parent,
            j.child,
            j.xyz,
        )
        for j in joints
        if j.kind != "fixed"
    ]
    sin, cos = math.sin, math.cos

    def rotations(positions: Mapping[str, float]) -> list:
        out = []
        for name, mimic, ax, ay, az, n, rotation, parent, child, xyz in plan:
            if mimic is not None:
                leader, multiplier, offset = mimic
                angle = multiplier * positions[leader] + offset
            else:
                angle = positions[name]
            s = sin(angle / 2) / n
            out.append(
                (parent, child, xyz, quaternion_multiply(rotation, (ax * s, ay * s, az * s, cos(angle / 2))))
            )
        return out

    return rotations


def transforms(
    joints: list[UrdfJoint],
    positions: Mapping[str, float],
    stamp_ns: int,
    prefix: str = "",
    fixed: bool = False,
) -> list[dict]:
    """parent -> child of every moving joint (``fixed``: of every fixed joint, for
    /tf_static) at ``positions`` (joint name -> angle [rad]; mimic joints follow their
    leader), frame names prefixed by ``prefix``. A moving joint without a position is an error."""
    if not fixed:
        return [
            _stamped(stamp_ns, prefix + parent, prefix + child, xyz, q)
            for parent, child, xyz, q in moving_joints(joints, positions)
        ]
    return [
        _stamped(stamp_ns, prefix + j.parent, prefix + j.child, j.xyz, j.rotation)
        for j in joints
        if j.kind == "fixed"
    ]


def odom_transform(stamp_ns: int, x: float, y: float, yaw: float, prefix: str = "") -> dict:
    """odom -> base_link (REP-105) for M at (x, y) [m] heading yaw [rad]."""
    return _stamped(
        stamp_ns,
        prefix + "odom",
        prefix + "base_link",
        (x, y, 0.0),
        (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
    )


def static_transforms(
    joints: list[UrdfJoint], stamp_ns: int, prefix: str = "", world: str = WORLD_FRAME
) -> list[dict]:
    """/tf_static: ``world`` -> ``prefix`` odom (identity: the initial poses are in odom, so
    fish of one world share its coordinates) and every fixed joint of the URDF."""
    ident = _stamped(stamp_ns, world, prefix + "odom", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    return [ident] + transforms(joints, {}, stamp_ns, prefix, fixed=True)


def frame_prefix(namespace: str) -> str:
    """The frame prefix of a fish in ``namespace``: ``/fish1`` -> ``fish1/``, root -> ``""``."""
    ns = namespace.strip("/")
    return f"{ns}/" if ns else ""


def joint_columns(joints: list[UrdfJoint], positions: Mapping[str, "object"]) -> list[tuple]:
    """Every moving joint over a run at once: (parent, child, xyz, (qx, qy, qz, qw)) with the
    quaternion's components numpy arrays over the ticks of ``positions`` (joint name ->
    array of angles [rad]); what ``transforms`` gives tick by tick."""
    import numpy as np

    out = []
    as_array = lambda value: np.asarray(value, dtype=float).ravel()  # noqa: E731
    for j, angle in _moving_joint_angles(joints, positions, as_array):
        n = math.sqrt(sum(a * a for a in j.axis))
        half = (0.5 * angle).tolist()  # math's sin and cos: the bits ``transforms`` gives
        s = np.fromiter(map(math.sin, half), float, len(half)) / n
        c = np.fromiter(map(math.cos, half), float, len(half))
        q = quaternion_multiply(j.rotation, (j.axis[0] * s, j.axis[1] * s, j.axis[2] * s, c))
        out.append((j.parent, j.child, j.xyz, tuple(np.broadcast_to(v, angle.shape) for v in q)))
    return out


def place_links(
    links: list[str], lookup: Callable[[str], tuple[str, Vector, Quaternion] | None], root: str
) -> dict[str, tuple[Vector, Quaternion]]:
    """Each link's (position, orientation) in ``root``, chaining ``lookup(frame)`` ->
    (parent, translation, rotation) up to ``root``; a link whose chain breaks is left out."""
    placed: dict[str, tuple[Vector, Quaternion]] = {root: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))}

    def place(frame: str, depth: int = 0):
        if frame in placed:
            return placed[frame]
        found = lookup(frame)
        if found is None or depth > 100:
            return None
        parent, t, q = found
        up = place(parent, depth + 1)
        if up is None:
            return None
        p, r = up
        turned = quaternion_rotate(r, t)
        placed[frame] = ((p[0] + turned[0], p[1] + turned[1], p[2] + turned[2]), quaternion_multiply(r, q))
        return placed[frame]

    return {link: placed[link] for link in links if place(link) is not None}
