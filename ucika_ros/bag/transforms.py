"""/tf's messages as fixed CDR layouts, for writers that pack them without rclpy or tf2_msgs.

``tf_layout(moving, prefix, odom)`` is a tf2_msgs/TFMessage whose frames are fixed (a fish's
odom -> base_link and its URDF's moving joints, bridge/tf.py) as a ``bag.cdr.FixedCdr``:
the offline writer packs a run's ticks with ``pack``, the recorder one message with
``pack_one``, or, for the joints, the function ``joints_packer`` makes of it.
"""

from __future__ import annotations

__all__ = ["TF_TYPE", "tf_layout", "joints_packer"]

TF_TYPE = "tf2_msgs/msg/TFMessage"
#: odom -> base_link's frames (bridge/messages.py's WORLD_FRAME, BODY_FRAME)
_WORLD, _BODY = "odom", "base_link"
_STAMP_FIELDS = (("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"))


def _tf_transform(parent: str, child: str, xyz) -> dict:
    return {
        "header": {"frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": dict(zip("xyz", (float(v) for v in xyz))), "rotation": {"w": 1.0}},
    }


def tf_layout(moving, prefix: str = "", odom: bool = True):
    """A tf2_msgs/TFMessage of fixed frames as a FixedCdr (bag/cdr.py): with ``odom``, first
    odom -> base_link (fields: stamp, translation x, y, rotation z, w), then each
    (parent, child, xyz, ...) of ``moving`` (bridge.tf.moving_joints; fields: stamp,
    rotation x, y, z, w; its translation fixed), every frame prefixed by ``prefix``."""
    from ucika_ros.bag.cdr import FixedCdr

    template = [_tf_transform(prefix + _WORLD, prefix + _BODY, (0.0, 0.0, 0.0))] if odom else []
    template += [_tf_transform(prefix + parent, prefix + child, xyz) for parent, child, xyz, *_ in moving]
    fields = []
    for k in range(len(template)):
        fields += [(f"transforms[{k}].{p}", kind) for p, kind in _STAMP_FIELDS]
        if odom and k == 0:
            parts = ("translation.x", "translation.y", "rotation.z", "rotation.w")
        else:
            parts = tuple(f"rotation.{a}" for a in "xyzw")
        fields += [(f"transforms[{k}].transform.{p}", "float64") for p in parts]
    return FixedCdr(TF_TYPE, {"transforms": template}, fields)


def joints_packer(layout):
    """``pack(sec, nsec, rotations) -> bytes`` for a ``tf_layout`` of moving joints (without
    odom): ``layout.pack_one`` of sec, nsec and each rotation's x, y, z, w in turn, packed a
    transform's stamp and rotation at a time, without the values' list. ValueError for a
    value that does not fit its field, as pack_one."""
    import struct

    template, runs = layout.runs()
    pairs = list(zip(runs[0::2], runs[1::2]))
    if len(runs) % 2 or any(
        (s[2], s[3], r[2], r[3]) != (6 * k, 6 * k + 2, 6 * k + 2, 6 * k + 6) for k, (s, r) in enumerate(pairs)
    ):  # not the layout tf_layout makes: field by field
        return lambda sec, nsec, rotations: layout.pack_one([v for q in rotations for v in (sec, nsec, *q)])
    places = [(s[0], s[1].pack_into, r[0], r[1].pack_into) for s, r in pairs]

    def pack(sec: int, nsec: int, rotations) -> bytes:
        if len(rotations) != len(places):
            raise ValueError(f"{TF_TYPE}: {6 * len(places)} values needed, {6 * len(rotations)} given")
        out = bytearray(template)
        try:
            for (at_stamp, stamp_into, at_rotation, rotation_into), q in zip(places, rotations):
                stamp_into(out, at_stamp, sec, nsec)
                rotation_into(out, at_rotation, *q)
        except struct.error as err:
            raise ValueError(f"{TF_TYPE}: {err}") from None
        return bytes(out)

    return pack
