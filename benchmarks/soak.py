"""Soak: hours of simulated time through the live graph with the recorder on.

    python benchmarks/soak.py --sim-hours 1            # the soak (about 3-4 min here)
    python benchmarks/soak.py --sim-minutes 5          # a short check
    python benchmarks/soak.py --sim-minutes 10 --sample-minutes 1 --tracemalloc --json out.json

Runs ``ucika_ros.nodes.graph.run_graph`` (fish_sim + motor_driver + a constant torque +
the recorder node, all real nodes over loopback DDS in one executor, as fast as possible)
for the given sim time and, every ``--sample-minutes`` of sim time, samples the process
RSS (``/proc/self/statm``), optionally the Python heap (tracemalloc, slower), the bag's
size on disk and the messages the recorder wrote. Every publisher of the graph is wrapped
to count what it publishes (from the moment the recorder listens).

Checks (exit status 1 when one fails, after the table):
* memory flat: the last RSS sample within ``--tolerance-mb`` (default 5 MB) of the first
  sample after warm-up (the second sample), likewise the traced heap when measured;
* nothing lost: per topic, messages in the bag == messages published (``/diagnostics``,
  published on wall-clock timers by fish_sim, motor_driver and the recorder itself, may
  differ by the few sent while the recorder drains);
* the bag complete: metadata.yaml present, the MCAP summary read without notes, counts in
  metadata.yaml equal to the data.

Environment: loopback DDS (``ensure_loopback_dds``) with its own ``ROS_DOMAIN_ID``
(``--domain-id``, default 150 + pid % 50).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ucika_ros.bridge.dds import ensure_loopback_dds  # noqa: E402

_NS = 1_000_000_000
_PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE / 2**20


class Probe:
    """Installed by run_graph's on_start: counters on every publisher, samples on a timer."""

    def __init__(self, every_ns: int, use_tracemalloc: bool, bag: Path, backpressure: int = 0):
        self.every_ns = every_ns
        self.backpressure = backpressure  # pause fish_sim while the recorder is this far behind
        self.pauses = 0
        self.tracemalloc = use_tracemalloc
        self.bag = bag
        self.published: dict[str, int] = {}
        self.samples: list[dict] = []
        self.next_ns = 0
        self.sim = self.recorder = None
        self.wall0 = None

    def _count(self, topic: str, publish):
        def counted(msg):
            self.published[topic] = self.published.get(topic, 0) + 1
            return publish(msg)

        return counted

    def _wrap(self, pub):
        topic = pub.topic_name
        self.published.setdefault(topic, 0)
        pub.publish = self._count(topic, pub.publish)

    def on_start(self, nodes, executor):
        from rclpy.node import Node

        self.sim, driver, scenario = nodes[0], nodes[1], nodes[2]
        self.recorder = nodes[-1]
        publishers = list(self.sim.pubs.values()) + [
            self.sim.diag_pub,
            driver.pub,
            driver.diag_pub,
            scenario.pub,
        ]
        # The recorder publishes its own /diagnostics (every diagnostics_period of wall time)
        # and records them with the others: they count as published too.
        recorder_diag = getattr(self.recorder, "_diag_pub", None)
        if recorder_diag is not None:
            publishers.append(recorder_diag)
        for pub in publishers:
            self._wrap(pub)
        probe = Node("soak_probe", context=self.sim.context)
        probe.create_timer(0.25, self.tick)
        if self.backpressure:
            probe.create_timer(0.01, self.hold)
        nodes.append(probe)  # run_graph destroys it with the others
        executor.add_node(probe)
        if self.tracemalloc:
            import tracemalloc

            tracemalloc.start()
        self.wall0 = time.monotonic()
        self.sample()

    def sample(self):
        row = {
            "sim_min": self.sim.engine.t_ns / _NS / 60.0,
            "wall_s": time.monotonic() - self.wall0,
            "rss_mb": rss_mb(),
            "bag_mb": sum(p.stat().st_size for p in self.bag.glob("*.mcap")) / 2**20,
            "written": self.recorder.writer.message_count,
            "published": sum(self.published.values()),
            "waits": self.sim.engine.wait_count,
        }
        if self.tracemalloc:
            import tracemalloc

            current, peak = tracemalloc.get_traced_memory()
            row["traced_mb"] = current / 2**20
        self.samples.append(row)
        self.next_ns = (self.sim.engine.t_ns // self.every_ns + 1) * self.every_ns
        return row

    def backlog(self) -> int:
        """Messages of the busiest topic published but not yet written by the recorder."""
        writer = self.recorder.writer
        count = getattr(writer, "topic_count", None)
        if count is None:  # older BagWriter: its per-topic entries
            topics = getattr(writer, "_topics", {})
            count = lambda t: topics[t].count if t in topics else 0  # noqa: E731
        return max((n - count(t) for t, n in self.published.items()), default=0)

    def hold(self):
        """--backpressure: pause fish_sim (its ~/pause handler) while the recorder catches up."""
        from std_srvs.srv import SetBool

        behind = self.backlog()
        if not self.sim.engine.paused and behind > self.backpressure:
            self.pauses += 1
            self.sim.on_pause(SetBool.Request(data=True), SetBool.Response())
        elif self.sim.engine.paused and behind <= self.backpressure // 4:
            self.sim.on_pause(SetBool.Request(data=False), SetBool.Response())

    def tick(self):
        if self.sim.engine.t_ns >= self.next_ns:
            row = self.sample()
            print(_format_row(row, self.tracemalloc), file=sys.stderr, flush=True)


_HEAD = ("sim [min]", "wall [s]", "RTF", "RSS [MB]", "heap [MB]", "bag [MB]", "written", "published")


def _format_row(row, traced):
    rtf = row["sim_min"] * 60.0 / row["wall_s"] if row["wall_s"] > 0 else 0.0
    cells = [
        f"{row['sim_min']:9.2f}",
        f"{row['wall_s']:8.1f}",
        f"{rtf:5.1f}",
        f"{row['rss_mb']:8.1f}",
        f"{row['traced_mb']:9.2f}" if traced else f"{'-':>9}",
        f"{row['bag_mb']:8.1f}",
        f"{row['written']:9d}",
        f"{row['published']:9d}",
    ]
    return " | ".join(cells)


def bag_counts(bag: Path) -> tuple[dict[str, int], list[str], dict]:
    import yaml

    from ucika_ros.bag import open_bag

    opened = open_bag(bag)
    counts: dict[str, int] = {}
    for raw in opened.messages():
        counts[raw.topic] = counts.get(raw.topic, 0) + 1
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return counts, list(opened.notes), meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    span = ap.add_mutually_exclusive_group()
    span.add_argument("--sim-hours", type=float, help="simulated hours (default 1)")
    span.add_argument("--sim-minutes", type=float, help="simulated minutes")
    ap.add_argument("--sample-minutes", type=float, default=5.0, help="sim minutes between samples")
    ap.add_argument("--tolerance-mb", type=float, default=5.0, help="allowed growth after warm-up")
    ap.add_argument("--tracemalloc", action="store_true", help="also trace the Python heap (slower)")
    ap.add_argument("--bag", type=Path, help="write the bag here (default: a temporary directory, removed)")
    ap.add_argument("--json", type=Path, help="write the samples and checks as JSON")
    ap.add_argument(
        "--backpressure",
        type=int,
        default=0,
        metavar="N",
        help="pause fish_sim through its ~/pause service while the recorder is more than N "
        "messages behind on a topic (0: never; run_graph already holds fish_sim while the "
        "recorder drains, so this is not needed)",
    )
    ap.add_argument(
        "--rtf", type=float, default=0.0, help="fish_sim's real_time_factor (default 0: as fast as possible)"
    )
    ap.add_argument("--domain-id", type=int, default=150 + os.getpid() % 50)
    args = ap.parse_args(argv)
    minutes = args.sim_minutes if args.sim_minutes is not None else 60.0 * (args.sim_hours or 1.0)
    if not minutes > 0 or not args.sample_minutes > 0:
        ap.error("the durations must be > 0")

    ensure_loopback_dds(domain_id=args.domain_id, profile=ROOT / "config" / "fastdds_loopback.xml")
    from ucika_ros.nodes.graph import run_graph

    tmp = None
    if args.bag is None:
        tmp = Path(tempfile.mkdtemp(prefix="ucika_soak_"))
        bag = tmp / "soak"
    else:
        bag = args.bag
    probe = Probe(round(args.sample_minutes * 60 * _NS), args.tracemalloc, bag, args.backpressure)
    print(
        f"soak: {minutes:g} min of sim time, recorder -> {bag}, ROS_DOMAIN_ID={args.domain_id}",
        file=sys.stderr,
    )
    print(" | ".join(_HEAD), file=sys.stderr)
    t0 = time.monotonic()
    result = run_graph(
        duration=minutes * 60.0,
        bag=bag,
        monitor=False,
        on_start=probe.on_start,
        domain_id=args.domain_id,
        real_time_factor=args.rtf,
    )
    wall = time.monotonic() - t0
    final = dict(probe.samples[-1])
    counts, notes, meta = bag_counts(bag)

    checks = {}
    rows = probe.samples
    base = rows[1] if len(rows) > 2 else rows[0]
    growth = rows[-1]["rss_mb"] - base["rss_mb"]
    checks["rss flat"] = (
        growth <= args.tolerance_mb,
        f"{growth:+.2f} MB after warm-up ({base['rss_mb']:.1f} -> {rows[-1]['rss_mb']:.1f} MB)",
    )
    if args.tracemalloc:
        g = rows[-1]["traced_mb"] - base["traced_mb"]
        checks["heap flat"] = (g <= args.tolerance_mb, f"{g:+.2f} MB after warm-up")
    lost = {}
    for topic, n in sorted(probe.published.items()):
        got = counts.get(topic, 0)
        if got != n:
            lost[topic] = (n, got)
    strict = {t: v for t, v in lost.items() if t != "/diagnostics"}
    diag = lost.get("/diagnostics", (0, 0))
    checks["nothing lost"] = (
        not strict and abs(diag[0] - diag[1]) <= 3,
        "published == in the bag on every topic"
        if not lost
        else "; ".join(f"{t}: published {a}, in the bag {b}" for t, (a, b) in lost.items()),
    )
    complete = (
        (bag / "metadata.yaml").is_file()
        and not notes
        and meta["message_count"] == sum(counts.values())
        and all(
            e["message_count"] == counts.get(e["topic_metadata"]["name"], 0)
            for e in meta["topics_with_message_count"]
        )
    )
    checks["bag complete"] = (
        complete,
        f"metadata.yaml: {meta['message_count']} messages; notes: {notes or 'none'}",
    )

    print(file=sys.stderr)
    print(" | ".join(_HEAD))
    for row in rows:
        print(_format_row(row, args.tracemalloc))
    print()
    print(
        f"sim time {result.duration / 60:.1f} min in {wall:.1f} s wall (RTF {result.duration / wall:.1f}), "
        f"{result.steps} steps, {result.actuation_waits} actuation waits"
        + (f", {probe.pauses} backpressure pauses" if args.backpressure else "")
    )
    size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
    print(f"bag: {sum(counts.values())} messages, {size / 2**20:.1f} MiB")
    print(f"{'topic':<16} {'published':>10} {'in bag':>10}")
    for topic in sorted(set(probe.published) | set(counts)):
        print(f"{topic:<16} {probe.published.get(topic, 0):>10} {counts.get(topic, 0):>10}")
    print()
    for name, (ok, text) in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}  {name}: {text}")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "sim_minutes": minutes,
                    "wall_s": wall,
                    "samples": rows,
                    "published": probe.published,
                    "in_bag": counts,
                    "checks": {k: {"ok": ok, "text": t} for k, (ok, t) in checks.items()},
                    "final": final,
                },
                indent=2,
            )
        )
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0 if all(ok for ok, _ in checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
