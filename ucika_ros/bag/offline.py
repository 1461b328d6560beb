"""Offline runs into bags: the model without DDS, written as the live graph records it.

The messages are those ``ucika_ros.bridge.messages.sim_messages`` gives, the function
fish_sim publishes with: topics, types, frames, stamps and order match a ``ros2 bag
record`` of the nodes. Stamps and log times are sim time (ns from the start of the run),
as when recording with ``--use-sim-time``. They are written from the run's arrays: every
state topic is a fixed layout (``bag/cdr.py``) packed for a block of ticks at once, so no
message object is built and rclpy is not needed (docs/performance.md, "Offline bags").

Besides fish_sim's topics, every bag holds the robot model as a ROS user's tools read it:
/robot_description (the URDF of the run's parameters, latched) and /tf_static (world ->
odom, bridge/tf.py) at the start, and /tf at every tick (odom -> base_link and every
joint of the URDF at the joint_states angles, as robot_state_publisher computes them),
with tf2_msgs' definitions whether or not tf2_msgs is installed (bag/typedefs.py).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ucika_ros.bag.errors import BagError
from ucika_ros.bag.transforms import TF_TYPE, tf_layout
from ucika_ros.bag.writer import BagWriter
from ucika_ros.engine import NS_PER_S

__all__ = ["message_type_name", "write_sim_result", "simulate_to_bag", "run_to_bag"]


def message_type_name(msg: Any) -> str:
    """``nav_msgs/msg/Odometry`` for an rclpy message object."""
    cls = type(msg)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _resolve(topic: str, namespace: str) -> str:
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


# ------------------------------------------------------------------ the messages' layouts
# The messages of bridge.messages.sim_messages as dicts (what mcap_ros2 encodes), with the
# numbers that change from tick to tick as fields of a FixedCdr. Strings and constants are
# those of bridge/messages.py (WORLD_FRAME, BODY_FRAME, JOINT_NAMES, the markers' ns, ids,
# shapes, colours and sizes); test_bag_offline_fast.py checks the bytes against rclpy's
# messages re-encoded as the bag stored them before.
_WORLD, _BODY = "odom", "base_link"
_JOINTS = ("tail_link1_joint", "tail_link3_joint", "caudal_fin_joint")
_STAMP = (("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"))
_SPHERE, _LINE_STRIP = 2, 4
#: body length, width, height [m] of the ellipsoid marker (bridge.messages.markers' defaults)
_BODY_SIZE = (0.426, 0.12, 0.15)


def _f64(*paths: str) -> tuple[tuple[str, str], ...]:
    return tuple((p, "float64") for p in paths)


def _marker(ident: int, kind: int, rgba, scale, points: int) -> dict:
    return {
        "header": {"frame_id": _WORLD},
        "ns": "ucika1",
        "id": ident,
        "type": kind,
        "action": 0,
        "pose": {"orientation": {"w": 1.0}},
        "scale": dict(zip("xyz", scale)),
        "color": dict(zip("rgba", rgba)),
        "points": [{"x": 0.0, "y": 0.0, "z": 0.0} for _ in range(points)],
    }


def _layouts() -> dict[str, tuple[str, Any]]:
    """topic -> (type name, FixedCdr) of every state topic (built once per process)."""
    global _LAYOUTS
    if _LAYOUTS is None:
        from ucika_ros.bag.cdr import FixedCdr

        pose = _f64("position.x", "position.y", "orientation.z", "orientation.w")
        twist = _f64("linear.x", "linear.y", "angular.z")
        specs = {
            "odom": (
                "nav_msgs/msg/Odometry",
                {
                    "header": {"frame_id": _WORLD},
                    "child_frame_id": _BODY,
                    "pose": {"pose": {"orientation": {"w": 1.0}}},
                },
                _STAMP
                + tuple(("pose." + p, k) for p, k in (("pose." + q, k) for q, k in pose))
                + tuple(("twist.twist." + p, k) for p, k in twist),
            ),
            "pose": (
                "geometry_msgs/msg/PoseStamped",
                {"header": {"frame_id": _WORLD}, "pose": {"orientation": {"w": 1.0}}},
                _STAMP + tuple(("pose." + p, k) for p, k in pose),
            ),
            "twist": (
                "geometry_msgs/msg/TwistStamped",
                {"header": {"frame_id": _BODY}},
                _STAMP + tuple(("twist." + p, k) for p, k in twist),
            ),
            "joint_states": (
                "sensor_msgs/msg/JointState",
                {"name": list(_JOINTS), "position": [0.0] * 3, "velocity": [0.0] * 3},
                _STAMP + _f64(*(f"{f}[{i}]" for f in ("position", "velocity") for i in range(3))),
            ),
            "fin_angle": (
                "sensor_msgs/msg/JointState",
                {"name": [_JOINTS[2]], "position": [0.0], "velocity": [0.0]},
                _STAMP + _f64("position[0]", "velocity[0]"),
            ),
            "markers": (
                "visualization_msgs/msg/MarkerArray",
                {
                    "markers": [
                        _marker(0, _SPHERE, (0.9, 0.5, 0.1, 0.8), _BODY_SIZE, 0),
                        _marker(1, _LINE_STRIP, (0.2, 0.2, 0.8, 1.0), (0.01, 0.0, 0.0), 3),
                        _marker(2, _LINE_STRIP, (0.1, 0.7, 0.3, 1.0), (0.02, 0.0, 0.0), 2),
                    ]
                },
                tuple((f"markers[{m}].{p}", k) for m in range(3) for p, k in _STAMP)
                + _f64(*(f"markers[0].pose.{p}" for p, _ in pose))
                + _f64(*(f"markers[1].points[{i}].{a}" for i in range(3) for a in "xy"))
                + _f64(*(f"markers[2].points[{i}].{a}" for i in range(2) for a in "xy")),
            ),
            "/clock": ("rosgraph_msgs/msg/Clock", {}, (("clock.sec", "int32"), ("clock.nanosec", "uint32"))),
            "/motor_torque": ("std_msgs/msg/Float64", {}, _f64("data")),
        }
        _LAYOUTS = {
            topic: (name, FixedCdr(name, template, fields))
            for topic, (name, template, fields) in specs.items()
        }
    return _LAYOUTS


_LAYOUTS: dict | None = None


def _diagnostic_value(v: Any) -> str:
    """A /diagnostics value as text (bridge.messages._value: repr of a finite float)."""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def _diagnostics_message(t_ns: int, status: tuple[dict, str | None]) -> dict:
    """bridge.messages.diagnostics(...) of fish_sim's offline status (its values, and the fin
    monitor's warning or None: WARN with it, as fish_sim says it live), as a dict to encode."""
    values, warning = status
    return {
        "header": {"stamp": {"sec": t_ns // NS_PER_S, "nanosec": t_ns % NS_PER_S}},
        "status": [
            {
                "level": 1 if warning else 0,  # diagnostic_msgs: OK 0, WARN 1
                "name": "fish_sim: simulation",
                "message": "offline run (ucika simulate)" + (f"; {warning}" if warning else ""),
                "hardware_id": "ucika1",
                "values": [{"key": str(k), "value": _diagnostic_value(v)} for k, v in values.items()],
            }
        ],
    }


class _Columns:
    """The numbers of every publish tick of a run, as arrays (what sim_messages puts in the
    messages, computed over the run at once)."""

    def __init__(self, result):
        from ucika_ros.model import FishModel
        from ucika_ros.model.tick_arrays import tail_points_array

        self.n = n = len(result.t)
        t = np.asarray(result.t, dtype=float)
        if n and not (np.all(np.isfinite(t)) and t.min() >= 0 and t.max() < 2**31):
            raise BagError("the run's sample times must be finite, >= 0 and under 2**31 s")
        self.t = t
        self.t_ns = np.rint(t * NS_PER_S).astype(np.int64)  # round(t * 1e9), half to even
        self.sec, self.nanosec = np.divmod(self.t_ns, NS_PER_S)
        x, y, yaw = (np.asarray(v, dtype=float) for v in (result.x, result.y, result.yaw))
        xr, yr = np.asarray(result.x_rate, dtype=float), np.asarray(result.y_rate, dtype=float)
        self.x, self.y, self.yaw = x, y, yaw
        half = 0.5 * yaw
        self.qz = np.fromiter(map(math.sin, half.tolist()), float, n)
        self.qw = np.fromiter(map(math.cos, half.tolist()), float, n)
        c = np.fromiter(map(math.cos, yaw.tolist()), float, n)
        s = np.fromiter(map(math.sin, yaw.tolist()), float, n)
        self.surge = c * xr + s * yr  # bridge.messages.body_velocity
        self.sway = -s * xr + c * yr
        self.yaw_rate = np.asarray(result.yaw_rate, dtype=float)
        self.fin = np.asarray(result.fin_angle, dtype=float)
        self.fin_rate = np.asarray(result.fin_rate, dtype=float)
        self.theta1 = np.asarray(result.theta1, dtype=float)
        self.theta1_rate = np.asarray(result.theta1_rate, dtype=float)
        self.theta3 = np.asarray(result.theta3, dtype=float)
        self.theta3_rate = np.asarray(result.theta3_rate, dtype=float)
        model = FishModel(result.params, getattr(result, "readings", None))
        self.points = tail_points_array(x, y, yaw, self.fin, self.theta1, self.theta3, model.coefficients[:4])
        self.torque = np.asarray(result.torque, dtype=float)

    def first_non_finite(self) -> tuple[int, str] | None:
        """(tick, what) of the first tick with a value sim_messages would refuse, or None."""
        groups = {
            "state": (
                self.x,
                self.y,
                self.yaw,
                self.fin,
                self.surge,
                self.sway,
                self.yaw_rate,
                self.fin_rate,
            ),
            "joint state": (self.theta1, self.theta1_rate, self.theta3, self.theta3_rate),
            "tail point": tuple(self.points.T),
        }
        first = None
        for what, arrays in groups.items():
            bad = ~np.isfinite(np.vstack(arrays)).all(axis=0)
            if bad.any():
                i = int(np.argmax(bad))
                if first is None or i < first[0]:
                    first = (i, what)
        return first

    def block(self, topic: str, lo: int, hi: int) -> list[np.ndarray]:
        """The field columns of ``topic`` for ticks lo..hi-1, in its layout's field order."""
        sl = slice(lo, hi)
        t = [self.sec[sl], self.nanosec[sl]]
        x, y, qz, qw = self.x[sl], self.y[sl], self.qz[sl], self.qw[sl]
        if topic == "odom":
            return t + [x, y, qz, qw, self.surge[sl], self.sway[sl], self.yaw_rate[sl]]
        if topic == "pose":
            return t + [x, y, qz, qw]
        if topic == "twist":
            return t + [self.surge[sl], self.sway[sl], self.yaw_rate[sl]]
        if topic == "joint_states":
            return t + [
                self.theta1[sl],
                self.theta3[sl],
                self.fin[sl],
                self.theta1_rate[sl],
                self.theta3_rate[sl],
                self.fin_rate[sl],
            ]
        if topic == "fin_angle":
            return t + [self.fin[sl], self.fin_rate[sl]]
        if topic == "markers":
            p = self.points[sl]
            o, c, f, g = p[:, 0:2], p[:, 2:4], p[:, 4:6], p[:, 6:8]
            return (
                t * 3
                + [x, y, qz, qw]
                + [o[:, 0], o[:, 1], c[:, 0], c[:, 1], f[:, 0], f[:, 1]]
                + [f[:, 0], f[:, 1], g[:, 0], g[:, 1]]
            )
        if topic == "/clock":
            return t
        raise KeyError(topic)


class _TfColumns:
    """/tf of every tick as one fixed layout: odom -> base_link, then each moving joint of
    the URDF (bridge/tf.py), as tf2_msgs/TFMessage CDR bytes."""

    TYPE = TF_TYPE

    def __init__(self, params, columns: _Columns):
        from ucika_ros.bridge.tf import joint_columns, urdf_joints
        from ucika_ros.bridge.urdf import robot_description

        self.joints = urdf_joints(robot_description(params))
        positions = {_JOINTS[0]: columns.theta1, _JOINTS[1]: columns.theta3, _JOINTS[2]: columns.fin}
        self.moving = joint_columns(self.joints, positions)
        self.layout = tf_layout(self.moving)
        self.columns = columns

    def block(self, lo: int, hi: int) -> list[np.ndarray]:
        c, sl = self.columns, slice(lo, hi)
        t = [c.sec[sl], c.nanosec[sl]]
        out = t + [c.x[sl], c.y[sl], c.qz[sl], c.qw[sl]]
        for _, _, _, q in self.moving:
            out += t + [np.ascontiguousarray(v[sl]) for v in q]
        return out


#: Ticks packed at once: bounds the bytes held while writing (~3 MB per 1000 ticks).
_BLOCK_TICKS = 2048


def write_sim_result(
    result,
    bag_dir: str | Path,
    *,
    namespace: str = "",
    markers: bool = True,
    publish_clock: bool = True,
    diagnostics_rate: float = 1.0,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> BagWriter:
    """Write every sample of a ``SimResult`` as one publish tick of fish_sim.

    The messages are those of ``bridge.messages.sim_messages`` (topics, order, frames,
    stamps), their CDR bytes written from the run's arrays (:mod:`ucika_ros.bag.cdr`), in
    blocks of ticks: no message object, no rclpy. ``progress(ticks)`` is called with the
    number of ticks written, every block.
    """
    from ucika_ros.bridge.power_window import PowerWindow
    from ucika_ros.model.power import POWER_FIELDS, PowerSample

    params = result.params
    columns = _Columns(result)
    n = columns.n
    layouts = _layouts()
    kwargs = {} if chunk_size is None else {"chunk_size": chunk_size}
    writer = BagWriter(
        bag_dir,
        parameters=params,
        custom_data={"ucika_ros.source": "ucika simulate (offline, no DDS)", "ucika_ros.samples": str(n)},
        **kwargs,
    )
    try:
        state_topics = [
            t for t in _STATE_TOPICS if (markers or t != "markers") and (publish_clock or t != "/clock")
        ]
        handles = {}
        tf = _TfColumns(params, columns)
        _write_robot_model(writer, params, tf.joints, namespace, int(columns.t_ns[0]) if n else 0)

        def handle(topic: str, type_name: str) -> int:
            key = _resolve(topic, namespace)
            if key not in handles:
                handles[key] = writer.channel(key, type_name)
            return handles[key]

        bad = columns.first_non_finite()
        stop = n if bad is None else bad[0]
        # /motor_torque when the command changes (the first tick, then each change)
        torque = columns.torque
        changed = np.ones(n, dtype=bool)
        changed[1:] = torque[1:] != torque[:-1]
        diagnostics = {}
        if diagnostics_rate > 0:
            diagnostics = _diagnostics_ticks(
                result, columns, stop, diagnostics_rate, PowerWindow, PowerSample, POWER_FIELDS
            )
        torque_type, torque_layout = layouts["/motor_torque"]
        diag_type = "diagnostic_msgs/msg/DiagnosticArray"
        from ucika_ros.bag import codec

        encode_diag = codec.encoder(diag_type)
        t_all = columns.t_ns
        for lo in range(0, max(stop, 0), _BLOCK_TICKS):
            hi = min(stop, lo + _BLOCK_TICKS)
            blobs = []  # (topic, type, (ticks, size) CDR rows) of every message of each tick
            for topic in state_topics:
                type_name, layout = layouts[topic]
                blobs.append((topic, type_name, layout.pack(columns.block(topic, lo, hi))))
            blobs.append(("/tf", tf.TYPE, tf.layout.pack(tf.block(lo, hi))))
            torque_rows = np.flatnonzero(changed[lo:hi]) + lo
            torque_cdr = torque_layout.pack([torque[torque_rows]])
            first = lo
            if lo == 0:
                # the first tick one message at a time, each topic declared just before its
                # first message: schema and channel records lie where a message-by-message
                # writer puts them (the same file as the recorder's and the earlier writer's)
                t = int(t_all[0])
                first_tick = [("/motor_torque", torque_type, torque_cdr[0])] if changed[0] else []
                first_tick += [(topic, type_name, rows[0]) for topic, type_name, rows in blobs]
                if 0 in diagnostics:
                    first_tick.append(
                        ("/diagnostics", diag_type, encode_diag(_diagnostics_message(t, diagnostics[0])))
                    )
                for topic, type_name, data in first_tick:
                    writer.write_sequence([handle(topic, type_name)], [bytes(data)], [t])
                first = 1
            if first < hi:
                _write_ticks(
                    writer,
                    first,
                    hi,
                    t_all,
                    [(handle(topic, type_name), rows[first - lo :]) for topic, type_name, rows in blobs],
                    (handle("/motor_torque", torque_type), torque_rows, torque_cdr),
                    {i: v for i, v in diagnostics.items() if first <= i < hi},
                    lambda i, values: (
                        handle("/diagnostics", diag_type),
                        encode_diag(_diagnostics_message(int(t_all[i]), values)),
                    ),
                )
            if progress is not None:
                progress(hi)
        if bad is not None:
            i, what = bad
            if stop < n and changed[stop]:  # as before: the command goes out before the tick fails
                t = int(columns.t_ns[stop])
                writer.write_sequence(
                    [handle("/motor_torque", torque_type)],
                    [torque_layout.pack([torque[stop : stop + 1]]).tobytes()],
                    [t],
                )
            raise BagError(
                f"the run produced a non-finite value ({what} at t = {columns.t[i]:.6g} s); "
                f"bag '{writer.path}' holds the samples before it"
            )
    except BaseException:
        writer.close()
        raise
    writer.close()
    return writer


def _write_ticks(writer: BagWriter, lo: int, hi: int, t_ns, every, torque, diagnostics, diagnostic) -> None:
    """Ticks lo..hi-1 as message records in one call to ``writer.write_records``: at each
    tick the torque command if it changed, then one message of each ``every`` (handle,
    (hi - lo, size) CDR rows), then the /diagnostics status if one is due; ``torque``:
    (handle, ticks where it changed, their CDR rows); ``diagnostics``: tick -> its status
    (values, warning), ``diagnostic(tick, status)`` -> (handle, CDR bytes)."""
    times = t_ns[lo:hi]
    regular = [writer.message_records(h, times, rows) for h, rows in every]
    ticks = np.concatenate(regular, axis=1)  # (ticks, bytes of a tick's messages)
    tick_handles = np.array([h for h, _ in every], dtype=np.int64)
    tick_sizes = np.array([r.shape[1] for r in regular], dtype=np.int64)
    per_tick = len(every)
    torque_handle, torque_ticks, torque_rows = torque
    torque_at = {int(i): k for k, i in enumerate(torque_ticks.tolist()) if lo <= i < hi}
    pieces: list = []  # the records, in file order
    handles: list = []
    log_times: list = []
    sizes: list = []

    def rows(a: int, b: int) -> None:  # ticks a..b-1 of the regular messages
        if b > a:
            pieces.append(ticks[a - lo : b - lo])
            handles.append(np.tile(tick_handles, b - a))
            log_times.append(np.repeat(times[a - lo : b - lo], per_tick))
            sizes.append(np.tile(tick_sizes, b - a))

    def one(h: int, i: int, data) -> None:
        record = writer.message_records(h, t_ns[i : i + 1], np.frombuffer(bytes(data), np.uint8)[None, :])
        pieces.append(record)
        handles.append(np.array([h]))
        log_times.append(t_ns[i : i + 1])
        sizes.append(np.array([record.shape[1]]))

    done = lo
    for i in sorted(set(torque_at) | set(diagnostics)):
        rows(done, i)
        if i in torque_at:
            one(torque_handle, i, torque_rows[torque_at[i]])
        rows(i, i + 1)
        if i in diagnostics:
            h, data = diagnostic(i, diagnostics[i])
            one(h, i, data)
        done = i + 1
    rows(done, hi)
    writer.write_records(
        b"".join(pieces), np.concatenate(handles), np.concatenate(log_times), np.concatenate(sizes)
    )


def _write_robot_model(writer: BagWriter, params, joints, namespace: str, stamp_ns: int) -> None:
    """/robot_description and /tf_static, latched, at the run's start (as fish_sim and a
    static transform broadcaster offer them)."""
    from ucika_ros.bag import codec
    from ucika_ros.bag.writer import QosProfile
    from ucika_ros.bridge.tf import TF_QOS, TF_STATIC_QOS, static_transforms
    from ucika_ros.bridge.urdf import ROBOT_DESCRIPTION_QOS, robot_description_record

    topic, type_name, data = robot_description_record(params, namespace)
    writer.add_topic(topic, type_name, QosProfile(**ROBOT_DESCRIPTION_QOS))
    writer.write(topic, type_name, data, stamp_ns)
    static = {"transforms": static_transforms(joints, stamp_ns)}
    writer.add_topic("/tf_static", _TfColumns.TYPE, QosProfile(**TF_STATIC_QOS))
    writer.write("/tf_static", _TfColumns.TYPE, codec.encode(_TfColumns.TYPE, static), stamp_ns)
    writer.add_topic("/tf", _TfColumns.TYPE, QosProfile(**TF_QOS))


#: fish_sim's state topics at one publish tick, in sim_messages' order.
_STATE_TOPICS = ("odom", "pose", "twist", "joint_states", "fin_angle", "markers", "/clock")


def _diagnostics_ticks(
    result, columns, stop, rate, PowerWindow, PowerSample, fields
) -> dict[int, tuple[dict, str | None]]:
    """tick -> (the values of its /diagnostics status, the fin monitor's warning or None),
    one status every 1/rate s of sim time: the run's figures, the fin's reduced frequency
    over the last tail beats (engine.fin_validity, fed every tick as fish_sim feeds it) and
    the power budget over the last 10 s (the window fish_sim keeps by default): the keys
    fish_sim's live status carries for them."""
    params = result.params
    power = result.power
    t_list = columns.t.tolist()
    ticks = []
    next_diag = 0.0
    for i in range(stop):
        if t_list[i] + 1e-12 >= next_diag:
            ticks.append(i)
            next_diag += 1.0 / rate
    window = PowerWindow(10.0, params["body.mass"])
    # the window's values at those ticks, for the whole run at once where that gives the
    # numbers add() gives sample by sample (PowerWindow.series_values), else sample by sample
    head = slice(0, stop)
    at = window.series_values(
        columns.t[head],
        columns.x[head],
        columns.y[head],
        columns.yaw[head],
        _Slice(power, fields, head),
        ticks,
    )
    if at is None:
        at = {}
        series = [np.asarray(getattr(power, name), dtype=float).tolist() for name in fields]
        x, y, yaw = columns.x.tolist(), columns.y.tolist(), columns.yaw.tolist()
        wanted = set(ticks)
        for i in range(stop):
            window.add(t_list[i], x[i], y[i], yaw[i], PowerSample(*(column[i] for column in series)))
            if i in wanted:
                at[i] = window.values()
    from ucika_ros.engine.fin_validity import ReducedFrequencyMonitor

    fin = ReducedFrequencyMonitor.from_parameters(params)
    fin_at = {}
    rate1, x, y = columns.theta1_rate.tolist(), columns.x.tolist(), columns.y.tolist()
    wanted = set(ticks)
    for i in range(stop):
        fin.add(t_list[i], rate1[i], x[i], y[i])
        if i in wanted:
            fin_at[i] = (fin.values(), fin.message())
    frequency = np.asarray(result.frequency, dtype=float).tolist()
    torque = columns.torque.tolist()
    steps = int(result.steps)
    profile = params.profile or "none"
    return {
        i: (
            {
                "sim_time": f"{t_list[i]:.3f}",
                "mode": "offline",
                # the frequency eq. 22 gives the command; tail_beat_frequency (the fin
                # monitor's) is the one measured over the last beats, as live
                "commanded_tail_beat_frequency": frequency[i],
                "torque": torque[i],
                "integrator_steps": steps,
                "profile": profile,
                **fin_at[i][0],
                **at[i],
            },
            fin_at[i][1],
        )
        for i in ticks
    }


class _Slice:
    """The first ticks of a run's power series (its fields as arrays, up to ``head``)."""

    def __init__(self, power, fields, head: slice):
        for name in fields:
            setattr(self, name, np.asarray(getattr(power, name), dtype=float)[head])


def simulate_to_bag(
    params,
    bag_dir: str | Path,
    duration: float | None = None,
    torque=None,
    rate: float = 50.0,
    show_progress: bool | None = None,
    **kwargs,
) -> BagWriter:
    """Run ``ucika_ros.model.simulate`` and write the bag; tqdm progress on stderr."""
    return run_to_bag(params, bag_dir, duration, torque, rate, show_progress, **kwargs)[1]


def run_to_bag(
    params,
    bag_dir: str | Path,
    duration: float | None = None,
    torque=None,
    rate: float = 50.0,
    show_progress: bool | None = None,
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    bias=None,
    **kwargs,
) -> tuple[Any, BagWriter]:
    """:func:`simulate_to_bag` from ``initial_pose`` (x, y [m], yaw [rad]); returns the run's
    SimResult with the writer."""
    from ucika_ros.model import simulate

    bag_dir = Path(bag_dir)
    if bag_dir.exists():
        raise BagError(f"bag '{bag_dir}' already exists; choose another output directory or remove it first")
    if not (math.isfinite(rate) and rate > 0):
        raise BagError(f"--rate {rate!r}: allowed: a finite number of Hz > 0")
    duration = params["scenario.duration"] if duration is None else float(duration)
    disable = (not sys.stderr.isatty()) if show_progress is None else (not show_progress)
    from tqdm import tqdm

    with tqdm(
        total=duration,
        unit="sim s",
        desc="simulate",
        file=sys.stderr,
        disable=disable,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
    ) as bar:

        def on_progress(t: float) -> None:
            bar.update(max(0.0, float(t) - bar.n))

        result = simulate(
            params,
            duration=duration,
            torque=torque,
            output_rate=rate,
            on_progress=on_progress,
            initial_pose=initial_pose,
            bias=bias,
        )
        bar.update(max(0.0, duration - bar.n))
    with tqdm(total=len(result.t), unit="tick", desc="write bag", file=sys.stderr, disable=disable) as bar:
        writer = write_sim_result(result, bag_dir, progress=lambda done: bar.update(done - bar.n), **kwargs)
    return result, writer
