"""Bag I/O and start-up, each against a baseline measured in the same run (issue 20's table).

    python benchmarks/bench_bag_io.py [--repeat 3] [--messages 1000000] [--only ROWS] [--json FILE]

Rows (best of --repeat each, baseline and measurement alternating):

* simulate: ``ucika simulate --duration 40 --bag B`` as a process, against the same process
  without the bag (the CLI's parameters, the run and its summary; ``--no-bag-baseline``
  code below). Target: within 1.0 s.
* write: ``bag.offline.write_sim_result`` of a run of about --messages messages, in
  messages/s, against the ``mcap`` writer alone (same chunk size and compression) writing as
  many messages cycled from the first 1000 ticks of that bag. Target: >= 100 000 msg/s.
* simulate160: the same at 160 s (56 169 messages), best of min(--repeat, 2).
* export: ``bag.export.export_csv`` of /odom of a 160 s bag (8001 rows), against rosbags'
  ``AnyReader`` reading and deserialising the same topic. Target: <= 1.5x.
* decoded: ``Bag.decoded`` (what compare and fit read) of /odom, /joint_states and
  /fin_angle of that bag, against rosbags' ``AnyReader`` reading and deserialising the same
  topics. Target: <= 1.0x.
* played: what the player reads (every topic of that bag, raw, in log-time order), against
  rosbags' ``AnyReader`` reading the same messages raw. Target: <= 1.0x.
* help: ``ucika --help`` as a process, against ``python -c pass`` (the interpreter's own
  start). Target: < 0.25 s.
* run: ``ucika run --duration 40`` as a process (recording, as a user runs it), against the
  graph's own wall time that it prints, and against the floor of any such process
  (``FLOOR``: the interpreter, rclpy and the model imported, the compiled stepping code
  loaded, one node made and destroyed; nothing simulated). Target: < 2.0 s on an idle
  machine.

``--baseline-tree DIR`` (another commit's files, e.g. from ``git archive``) measures every
row on this tree and on DIR, each in a process of its own, row by row alternating, and
prints each row's figure on both (``--tree`` measures one other tree alone).

The machine's load is printed with the table: on a shared machine compare the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The tree measured (--tree; default this one): first on the path of every process and import.
TREE = ROOT


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(TREE) + os.pathsep + env.get("PYTHONPATH", "")
    # As an installed package runs: from its bytecode, not compiling every module at each
    # start (a tree from git archive has none until a first run writes it).
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _wall(argv: list[str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: exit {out.returncode}: {out.stderr[-1500:]}")
    return wall, out.stdout


NO_BAG = """
import sys
from ucika_ros.cli.main import build_parser
from ucika_ros.cli.model_options import model_parameters
from ucika_ros.cli.simulate import run_summary
from ucika_ros.model import simulate
args = build_parser(sys.argv[1:]).parse_args(sys.argv[1:])
params = model_parameters(args)
print(run_summary(simulate(params, duration=args.duration, output_rate=args.rate)))
"""


def row_simulate(tmp: Path, repeat: int, duration: int = 40) -> dict:
    py = sys.executable
    d = str(duration)
    bag_s, nobag_s = float("inf"), float("inf")
    for k in range(repeat):
        shutil.rmtree(tmp / f"sim{d}", ignore_errors=True)
        bag_s = min(
            bag_s,
            _wall([py, "-m", "ucika_ros.cli", "simulate", "--duration", d, "--bag", f"sim{d}"], tmp)[0],
        )
        nobag_s = min(nobag_s, _wall([py, "-c", NO_BAG, "simulate", "--duration", d, "--bag", "x"], tmp)[0])
    messages = None
    try:
        from ucika_ros.bag import open_bag

        messages = open_bag(tmp / f"sim{d}").message_count
    except Exception:  # noqa: BLE001 - a tree whose simulate writes no bag there
        pass
    key = "simulate" if duration == 40 else f"simulate{d}"
    return {
        f"{key}_bag_s": bag_s,
        f"{key}_nobag_s": nobag_s,
        f"{key}_extra_s": bag_s - nobag_s,
        f"{key}_messages": messages,
    }


def row_write(tmp: Path, repeat: int, messages: int) -> dict:
    from mcap.writer import CompressionType, IndexType, Writer

    from ucika_ros.bag import open_bag
    from ucika_ros.bag.offline import write_sim_result
    from ucika_ros.bag.writer import DEFAULT_CHUNK_SIZE
    from ucika_ros.model import load_parameters, simulate

    per_tick = 8  # fish_sim's seven topics and /tf (/motor_torque and /diagnostics now and then)
    duration = messages / per_tick / 50.0
    result = simulate(load_parameters(), duration=duration, output_rate=50.0)
    best, count = float("inf"), 0
    sample = None
    plain_s = float("inf")
    for k in range(repeat):
        path = tmp / f"write{k}"
        t0 = time.perf_counter()
        writer = write_sim_result(result, path)
        best = min(best, time.perf_counter() - t0)
        count = writer.message_count
        if sample is None:
            sample = []
            for m in open_bag(path).messages():
                sample.append((m.topic, m.log_time, m.data))
                if len(sample) >= 1000 * per_tick:
                    break
        shutil.rmtree(path)
        # the mcap writer alone: as many messages, cycled from the sample (times advanced)
        span = sample[-1][1] + 20_000_000
        with open(tmp / "plain.mcap", "wb") as stream:
            t0 = time.perf_counter()
            plain = Writer(
                stream,
                chunk_size=DEFAULT_CHUNK_SIZE,
                compression=CompressionType.ZSTD,
                index_types=IndexType.ALL,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
                enable_crcs=True,
            )
            plain.start("ros2", "bench")
            ids = {}
            for topic in sorted({t for t, _, _ in sample}):
                ids[topic] = plain.register_channel(
                    topic, "cdr", plain.register_schema(topic, "ros2msg", b"")
                )
            add = plain.add_message
            n = len(sample)
            for i in range(count):
                topic, t, data = sample[i % n]
                t += (i // n) * span
                add(ids[topic], t, data, t)
            plain.finish()
            plain_s = min(plain_s, time.perf_counter() - t0)
        os.unlink(tmp / "plain.mcap")
    return {
        "write_messages": count,
        "write_s": best,
        "write_msg_per_s": count / best,
        "mcap_alone_s": plain_s,
        "mcap_alone_msg_per_s": count / plain_s,
    }


def _against_rosbags(repeat: int, ours, path: Path, topics=None, deserialise: bool = True):
    """Best of ``repeat`` of ``ours()`` (it returns its message count) and of rosbags'
    ``AnyReader`` reading the same messages of ``path`` (``topics``, None: all), each
    deserialised or not, alternating: (our seconds, rosbags' seconds, the count)."""
    from rosbags.highlevel import AnyReader

    best_ours, best_theirs, count = float("inf"), float("inf"), 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        count = ours()
        best_ours = min(best_ours, time.perf_counter() - t0)
        t0 = time.perf_counter()
        with AnyReader([path]) as reader:
            connections = [c for c in reader.connections if topics is None or c.topic in topics]
            n = 0
            for connection, _, raw in reader.messages(connections=connections):
                if deserialise:
                    reader.deserialize(raw, connection.msgtype)
                n += 1
        best_theirs = min(best_theirs, time.perf_counter() - t0)
        assert n == count, (n, count)
    return best_ours, best_theirs, count


def row_export(tmp: Path, repeat: int) -> dict:
    from ucika_ros.bag import open_bag
    from ucika_ros.bag.export import export_csv

    path = _bag160(tmp)
    ours, theirs, rows = _against_rosbags(
        repeat, lambda: export_csv(open_bag(path), "/odom", tmp / "odom.csv"), path, ("/odom",)
    )
    return {"export_rows": rows, "export_s": ours, "rosbags_s": theirs, "export_ratio": ours / theirs}


def row_played(tmp: Path, repeat: int) -> dict:
    """What the player reads (``Bag.messages`` of every topic: raw bytes in log-time order,
    nodes/player.py) of a 160 s bag, against rosbags' ``AnyReader.messages`` of the same
    topics (raw bytes, log-time order, nothing deserialised)."""
    from ucika_ros.bag import open_bag

    path = _bag160(tmp)

    def play() -> int:
        bag = open_bag(path)
        return sum(len(m.data) > 0 for m in bag.messages(list(bag.topics)))

    ours, theirs, count = _against_rosbags(repeat, play, path, deserialise=False)
    return {
        "played_messages": count,
        "played_s": ours,
        "played_rosbags_s": theirs,
        "played_ratio": ours / theirs,
    }


DECODED_TOPICS = ("/odom", "/joint_states", "/fin_angle")


def row_decoded(tmp: Path, repeat: int) -> dict:
    """Bag.decoded of the state topics of a 160 s bag (what compare and fit read) against
    rosbags' AnyReader reading and deserialising the same topics."""
    from ucika_ros.bag import open_bag

    path = _bag160(tmp)
    ours, theirs, count = _against_rosbags(
        repeat, lambda: sum(1 for _ in open_bag(path).decoded(DECODED_TOPICS)), path, DECODED_TOPICS
    )
    return {
        "decoded_messages": count,
        "decoded_s": ours,
        "decoded_rosbags_s": theirs,
        "decoded_ratio": ours / theirs,
    }


def _bag160(tmp: Path) -> Path:
    from ucika_ros.bag.offline import write_sim_result
    from ucika_ros.model import load_parameters, simulate

    path = tmp / "b160"
    if not path.exists():
        write_sim_result(simulate(load_parameters(), duration=160.0, output_rate=50.0), path)
    return path


#: What every ``ucika run`` does before its graph can take a step, and nothing else: the
#: floor of that process on this machine (row "run"). It ends as ``ucika run`` does, without
#: the interpreter's teardown (cli/main.py).
FLOOR = """
import os
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from ucika_ros.model.simulate import warm_up_stepping
warm_up_stepping()
context = Context()
rclpy.init(context=context)
Node("floor", context=context).destroy_node()
rclpy.try_shutdown(context=context)
os._exit(0)
"""


def row_help(tmp: Path, repeat: int) -> dict:
    ucika = [sys.executable, "-m", "ucika_ros.cli"]
    script = shutil.which("ucika")
    if script and TREE == ROOT:  # the installed script runs this tree's code only
        ucika = [script]
    helps, bare = float("inf"), float("inf")
    for _ in range(max(repeat, 5)):
        helps = min(helps, _wall(ucika + ["--help"], tmp)[0])
        bare = min(bare, _wall([sys.executable, "-c", "pass"], tmp)[0])
    return {"help_s": helps, "python_start_s": bare}


def row_run(tmp: Path, repeat: int) -> dict:
    best, graph, floor = float("inf"), float("inf"), float("inf")
    for k in range(repeat):
        floor = min(floor, _wall([sys.executable, "-c", FLOOR], tmp)[0])
        wall, out = _wall(
            [
                sys.executable,
                "-m",
                "ucika_ros.cli",
                "run",
                "--duration",
                "40",
                "--bag",
                f"run{k}",
                "--no-progress",
            ],
            tmp,
        )
        match = re.search(r"^wall time\s+([0-9.]+)", out, re.M)
        if wall < best:
            best, graph = wall, float(match.group(1)) if match else float("nan")
    return {"run_s": best, "run_graph_s": graph, "run_floor_s": floor}


def machine() -> str:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return f"{os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"


def table(r: dict) -> str:
    rows = []
    if "simulate_bag_s" in r:
        extra = r["simulate_extra_s"]
        rows.append(
            (
                "`ucika simulate --duration 40 --bag`",
                f"{r['simulate_bag_s']:.2f} s",
                f"{r['simulate_nobag_s']:.2f} s without the bag",
                f"+{extra:.2f} s",
                "<= +1.0 s",
                extra <= 1.0,
            )
        )
    if "simulate160_bag_s" in r:
        extra = r["simulate160_extra_s"]
        rows.append(
            (
                f"`ucika simulate --duration 160 --bag` ({r['simulate160_messages']} messages)",
                f"{r['simulate160_bag_s']:.2f} s",
                f"{r['simulate160_nobag_s']:.2f} s without the bag",
                f"+{extra:.2f} s",
                "<= +1.0 s (the 40 s target)",
                extra <= 1.0,
            )
        )
    if "write_s" in r:
        rate = r["write_msg_per_s"]
        rows.append(
            (
                f"write_sim_result, {r['write_messages']} messages",
                f"{rate:,.0f} msg/s",
                f"{r['mcap_alone_msg_per_s']:,.0f} msg/s mcap writer alone",
                f"{rate / r['mcap_alone_msg_per_s']:.2f}x",
                ">= 100 000 msg/s",
                rate >= 100_000,
            )
        )
    if "export_s" in r:
        rows.append(
            (
                f"`bag export` /odom, {r['export_rows']} rows",
                f"{r['export_s']:.2f} s",
                f"{r['rosbags_s']:.2f} s rosbags read + deserialise",
                f"{r['export_ratio']:.2f}x",
                "<= 1.5x",
                r["export_ratio"] <= 1.5,
            )
        )
    if "decoded_s" in r:
        rows.append(
            (
                f"`Bag.decoded` {', '.join(DECODED_TOPICS)}, {r['decoded_messages']} messages",
                f"{r['decoded_s']:.2f} s",
                f"{r['decoded_rosbags_s']:.2f} s rosbags read + deserialise",
                f"{r['decoded_ratio']:.2f}x",
                "<= 1.0x",
                r["decoded_ratio"] <= 1.0,
            )
        )
    if "played_s" in r:
        rows.append(
            (
                f"the player's reading, every topic, {r['played_messages']} messages",
                f"{r['played_s']:.2f} s",
                f"{r['played_rosbags_s']:.2f} s rosbags read (raw)",
                f"{r['played_ratio']:.2f}x",
                "<= 1.0x",
                r["played_ratio"] <= 1.0,
            )
        )
    if "help_s" in r:
        rows.append(
            (
                "`ucika --help`",
                f"{r['help_s']:.3f} s",
                f"{r['python_start_s']:.3f} s python -c pass",
                f"+{r['help_s'] - r['python_start_s']:.3f} s",
                "< 0.25 s",
                r["help_s"] < 0.25,
            )
        )
    if "run_s" in r:
        rows.append(
            (
                "`ucika run --duration 40`",
                f"{r['run_s']:.2f} s",
                f"{r['run_graph_s']:.2f} s the graph itself; {r['run_floor_s']:.2f} s the floor "
                "(imports, compiled code loaded, one node)",
                f"+{r['run_s'] - r['run_graph_s']:.2f} s; {r['run_s'] / r['run_floor_s']:.2f}x the floor",
                "< 2.0 s (idle machine)",
                r["run_s"] < 2.0,
            )
        )
    head = (
        "| command | measured | baseline (same run) | vs baseline | target | met |\n"
        "| --- | --- | --- | --- | --- | --- |"
    )
    body = "\n".join(
        "| " + " | ".join(str(c) for c in row[:5]) + f" | {'yes' if row[5] else 'no'} |" for row in rows
    )
    return head + "\n" + body


ROWS = ("help", "simulate", "simulate160", "export", "decoded", "played", "write", "run")
#: Per row, the figure compared with the baseline tree (--baseline-tree) and whether more is better.
HEADLINE = {
    "help": ("help_s", False),
    "simulate": ("simulate_bag_s", False),
    "simulate160": ("simulate160_bag_s", False),
    "export": ("export_s", False),
    "decoded": ("decoded_s", False),
    "played": ("played_s", False),
    "write": ("write_msg_per_s", True),
    "run": ("run_s", False),
}


def run_rows(wanted: set, args) -> dict:
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for row in ROWS:
            if row not in wanted:
                continue
            if row == "help":
                results.update(row_help(tmp, args.repeat))
            elif row == "simulate":
                results.update(row_simulate(tmp, args.repeat))
            elif row == "simulate160":
                results.update(row_simulate(tmp, min(args.repeat, 2), duration=160))
            elif row == "export":
                results.update(row_export(tmp, args.repeat))
            elif row == "decoded":
                results.update(row_decoded(tmp, args.repeat))
            elif row == "played":
                results.update(row_played(tmp, args.repeat))
            elif row == "write":
                results.update(row_write(tmp, min(args.repeat, 2), args.messages))
            elif row == "run":
                results.update(row_run(tmp, args.repeat))
    return results


def _child(tree: Path, row: str, args) -> dict:
    """One row measured on ``tree`` in a process of its own ({} and a note if it fails there)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        argv = [sys.executable, str(Path(__file__).resolve()), "--tree", str(tree), "--only", row]
        argv += ["--repeat", str(args.repeat), "--messages", str(args.messages), "--json", str(out)]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=3600, env=env)
        if proc.returncode != 0 or not out.exists():
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            print(f"  {row} on {tree}: failed ({last[:200]})", file=sys.stderr)
            return {}
        return json.loads(out.read_text())


def comparison(new: dict, old: dict, label: str) -> str:
    """Each row's headline figure on this tree and on the baseline tree (same run)."""
    lines = [
        f"| row | this tree | baseline ({label}) | change |",
        "| --- | --- | --- | --- |",
    ]
    for row in ROWS:
        key, more_is_better = HEADLINE[row]
        if key not in new and key not in old:
            continue
        unit = "msg/s" if more_is_better else "s"

        def cell(r):
            return (
                f"{r[key]:,.0f} {unit}"
                if more_is_better and key in r
                else (f"{r[key]:.3f} {unit}" if key in r else "n/a")
            )

        change = "n/a"
        if key in new and key in old and new[key] > 0 and old[key] > 0:
            ratio = new[key] / old[key] if more_is_better else old[key] / new[key]
            change = f"{ratio:.2f}x {'faster' if ratio >= 1 else 'slower'}"
        lines.append(f"| {row} | {cell(new)} | {cell(old)} | {change} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    global TREE
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--messages", type=int, default=1_000_000)
    parser.add_argument("--only", default=",".join(ROWS))
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--tree", help="measure the package in this directory (default: this checkout)")
    parser.add_argument(
        "--baseline-tree",
        metavar="DIR",
        help="also measure the package in DIR (another commit's files), row by row alternating, and compare",
    )
    parser.add_argument("--baseline-label", default="baseline tree")
    args = parser.parse_args(argv)
    wanted = set(args.only.split(","))
    before = machine()
    if args.tree:
        TREE = Path(args.tree).resolve()
        sys.path.insert(0, str(TREE))
    if args.baseline_tree:
        new: dict = {}
        old: dict = {}
        for row in ROWS:
            if row in wanted:
                new.update(_child(TREE, row, args))
                old.update(_child(Path(args.baseline_tree).resolve(), row, args))
        results = {"new": new, "baseline": old}
        print(table(new))
        print(f"\nagainst {args.baseline_label}, measured in the same run (each row alternating):")
        print(comparison(new, old, args.baseline_label))
    else:
        results = run_rows(wanted, args)
        print(table(results))
    print(f"\nmachine: before {before}; after {machine()}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
