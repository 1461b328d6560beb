"""Benchmark: messages per second through ucika_ros.bag.BagWriter vs the plain mcap writer.

    python benchmarks/bench_bag_write.py [--messages 60000] [--repeat 5] [--json FILE]

Both write the same pre-serialized CDR messages (a fish_sim publish tick: odom, pose,
twist, joint_states, fin_angle, clock, in turn) with the same chunk size (768 KiB, as
rosbag2) and the same compression (zstd), to files in the same temporary directory.
"Ours" is the whole path of a bag: directory, schemas from the ament index, channels with
QoS and type hashes, parameters (metadata record, attachment), per-topic counts, the
summary and metadata.yaml. "Recorder" is the recorder node's own write path: its raw
subscription callback (``Recorder._on_message``: the node's clock, the message info's
source timestamp, BagWriter) called with each message and an info dict as rclpy hands them
over, without DDS in the timing (a real Recorder node on a loopback-only context);
"recorder, ticks" the same with a callback per publish tick (its six messages taken in one
callback and written in one piece, as the recorder takes what is queued: nodes/drain.py).
"Plain" is mcap.writer.Writer with a schema and channel per topic and nothing else. Times are the best of --repeat runs.
Target (issue "Bags"): ours costs no more than 1.5x the plain writer.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mcap.writer import CompressionType, Writer  # noqa: E402

from ucika_ros.bag import BagWriter, type_info  # noqa: E402
from ucika_ros.bag.codec import encode  # noqa: E402
from ucika_ros.bag.writer import DEFAULT_CHUNK_SIZE, qos_string  # noqa: E402
from ucika_ros.model.parameters import Parameters  # noqa: E402

TOPICS = (
    ("/odom", "nav_msgs/msg/Odometry"),
    ("/pose", "geometry_msgs/msg/PoseStamped"),
    ("/twist", "geometry_msgs/msg/TwistStamped"),
    ("/joint_states", "sensor_msgs/msg/JointState"),
    ("/fin_angle", "sensor_msgs/msg/JointState"),
    ("/clock", "rosgraph_msgs/msg/Clock"),
)


def make_messages(n: int) -> list[tuple[str, str, bytes, int]]:
    out = []
    ticks = (n + len(TOPICS) - 1) // len(TOPICS)
    for i in range(ticks):
        t_ns = i * 20_000_000
        stamp = {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}
        x, y, a = 0.001 * i, 1e-4 * i, 0.13 * ((i % 50) / 25.0 - 1.0)
        values = {
            "/odom": {
                "header": {"stamp": stamp, "frame_id": "odom"},
                "child_frame_id": "base_link",
                "pose": {"pose": {"position": {"x": x, "y": y}, "orientation": {"z": 0.01 * a, "w": 1.0}}},
                "twist": {"twist": {"linear": {"x": 0.1 + 0.01 * a}, "angular": {"z": a}}},
            },
            "/pose": {
                "header": {"stamp": stamp, "frame_id": "odom"},
                "pose": {"position": {"x": x, "y": y}, "orientation": {"w": 1.0}},
            },
            "/twist": {
                "header": {"stamp": stamp, "frame_id": "base_link"},
                "twist": {"linear": {"x": 0.1}, "angular": {"z": a}},
            },
            "/joint_states": {
                "header": {"stamp": stamp},
                "name": ["tail_link1_joint", "tail_link3_joint", "caudal_fin_joint"],
                "position": [a, 0.5 * a, 0.2 * a],
                "velocity": [1.0, 0.5, 0.2],
                "effort": [],
            },
            "/fin_angle": {
                "header": {"stamp": stamp},
                "name": ["caudal_fin_joint"],
                "position": [0.2 * a],
                "velocity": [0.2],
                "effort": [],
            },
            "/clock": {"clock": stamp},
        }
        for topic, type_name in TOPICS:
            out.append((topic, type_name, encode(type_name, values[topic]), t_ns))
    return out[:n]


def write_ours(path: Path, messages, params) -> None:
    with BagWriter(path, parameters=params, chunk_size=DEFAULT_CHUNK_SIZE, compression="zstd") as bag:
        write = bag.write
        for topic, type_name, data, t_ns in messages:
            write(topic, type_name, data, t_ns, t_ns)


def write_plain(path: Path, messages) -> None:
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bench")
        schemas, channels = {}, {}
        for topic, type_name in TOPICS:
            info = type_info(type_name)
            if type_name not in schemas:
                schemas[type_name] = writer.register_schema(type_name, "ros2msg", info.definition.encode())
            channels[topic] = writer.register_channel(
                topic,
                "cdr",
                schemas[type_name],
                {"offered_qos_profiles": qos_string(None), "topic_type_hash": info.type_hash},
            )
        add = writer.add_message
        for topic, _type, data, t_ns in messages:
            add(channels[topic], t_ns, data, t_ns)
        writer.finish()


def write_recorder(path: Path, messages, context, per_tick: bool = False) -> None:
    from rclpy.parameter import Parameter

    from ucika_ros.nodes.recorder import make_recorder

    # No topic discovered (topics: a name nobody publishes): only the callback path is timed.
    node = make_recorder(
        context=context,
        output=str(path),
        parameter_overrides=[Parameter("topics", value=["/nobody"]), Parameter("parameters_from", value="")],
    )
    try:
        for topic, type_name in TOPICS:
            node.writer.add_topic(topic, type_name, None)
        on_message = node._on_message
        # As the recorder's subscriptions do: the stamped topics count their grid gaps.
        from ucika_ros.bag.gaps import STAMPED_TYPES, GridGaps

        gaps = {topic: GridGaps() for topic, type_name in TOPICS if type_name in STAMPED_TYPES}
        infos = [
            # what rclpy hands a raw subscription callback with two free arguments
            {
                "source_timestamp": t_ns + 1,
                "received_timestamp": t_ns + 2,
                "publication_sequence_number": 0,
                "reception_sequence_number": 0,
            }
            for _, _, _, t_ns in messages
        ]
        if not per_tick:
            for (topic, type_name, data, _), info in zip(messages, infos):
                on_message(topic, type_name, gaps.get(topic), data, info)
        else:  # a callback's work for a tick's messages: each written, then the burst in one piece
            write, commit = node._write, node._commit
            for k in range(0, len(messages), len(TOPICS)):
                for (topic, type_name, data, _), info in zip(
                    messages[k : k + len(TOPICS)], infos[k : k + len(TOPICS)]
                ):
                    write(topic, type_name, gaps.get(topic), data, info)
                commit()
    finally:
        node.destroy_node()  # closes the bag (summary, metadata.yaml)


def best_time(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=60_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)

    messages = make_messages(args.messages)
    params = Parameters.defaults()
    type_info.cache_clear()  # the first bag pays for reading definitions, as in real use
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    counter = {"n": 0}
    last = {}

    def ours():
        counter["n"] += 1
        type_info.cache_clear()
        last["ours"] = tmp / f"ours{counter['n']}"
        write_ours(last["ours"], messages, params)

    def plain():
        counter["n"] += 1
        last["plain"] = tmp / f"plain{counter['n']}.mcap"
        write_plain(last["plain"], messages)

    from ucika_ros.bridge.dds import ensure_loopback_dds

    ensure_loopback_dds()
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)

    def recorder():
        counter["n"] += 1
        type_info.cache_clear()
        last["recorder"] = tmp / f"rec{counter['n']}"
        write_recorder(last["recorder"], messages, context)

    def recorder_ticks():
        counter["n"] += 1
        type_info.cache_clear()
        write_recorder(tmp / f"rec{counter['n']}", messages, context, per_tick=True)

    try:
        plain()  # warm up imports and zstd
        ours()
        recorder()
        t_plain = best_time(plain, args.repeat)
        t_ours = best_time(ours, args.repeat)
        t_rec = best_time(recorder, args.repeat)
        t_ticks = best_time(recorder_ticks, args.repeat)
        size_ours = (last["ours"] / f"{last['ours'].name}_0.mcap").stat().st_size
        size_plain = last["plain"].stat().st_size
    finally:
        rclpy.try_shutdown(context=context)
        shutil.rmtree(tmp, ignore_errors=True)
    n = len(messages)
    ratio = t_ours / t_plain
    ratio_rec = t_rec / t_plain
    payload = sum(len(m[2]) for m in messages)
    print(
        f"messages: {n} ({payload / n:.0f} B mean CDR payload, {payload / 1e6:.1f} MB), "
        f"chunk {DEFAULT_CHUNK_SIZE // 1024} KiB, zstd; best of {args.repeat}"
    )
    print(
        f"plain mcap writer : {t_plain * 1e3:8.1f} ms  {n / t_plain:10.0f} msg/s  "
        f"file {size_plain / 1024:.0f} KiB"
    )
    print(
        f"ucika BagWriter   : {t_ours * 1e3:8.1f} ms  {n / t_ours:10.0f} msg/s  "
        f"file {size_ours / 1024:.0f} KiB (+ metadata.yaml)"
    )
    print(f"recorder callback : {t_rec * 1e3:8.1f} ms  {n / t_rec:10.0f} msg/s")
    print(f"recorder, ticks   : {t_ticks * 1e3:8.1f} ms  {n / t_ticks:10.0f} msg/s  (a callback per tick)")
    print(f"ratio ours/plain  : {ratio:.3f}x")
    print(
        f"ratio recorder/plain: {ratio_rec:.3f}x  (target <= 1.5x: {'met' if ratio_rec <= 1.5 else 'NOT met'})"
    )
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "messages": n,
                    "plain_s": t_plain,
                    "ours_s": t_ours,
                    "plain_msgs_per_s": n / t_plain,
                    "ours_msgs_per_s": n / t_ours,
                    "ratio": ratio,
                    "recorder_s": t_rec,
                    "recorder_msgs_per_s": n / t_rec,
                    "recorder_ratio": ratio_rec,
                    "recorder_ticks_s": t_ticks,
                    "recorder_ticks_msgs_per_s": n / t_ticks,
                    "target_ratio": 1.5,
                },
                indent=2,
            )
        )
    return 0 if max(ratio, ratio_rec) <= 1.5 else 1


if __name__ == "__main__":
    sys.exit(main())
