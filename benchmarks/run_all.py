"""Every speed target of issues 13 and 20 in tables, each against a baseline measured in the same run.

    python benchmarks/run_all.py [--baseline COMMIT] [--repeat 3] [--rounds 2] [--quick] [--json FILE]

The baseline is this package as it was before the compiled core (``--baseline``, default
the commit the issue measured), taken from git (``git archive``) into a temporary
directory: both trees run the same workloads, each in a fresh subprocess with its own tree
first on sys.path, on this machine, alternating (``--rounds``), each keeping its best. Where the baseline cannot be had
(no git history), ``UCIKA_JIT=0`` on this tree stands in for it (the same equations, plain
Python) and the table says so. Rows:

* model, adaptive: the 40 s scenario at the default tolerance (rkf45), best of --repeat;
* model, fixed: 40 s at the fixed 5 ms step (rkf45_fixed), best of --repeat;
* nodes: fish_sim + motor_driver (nodes/graph.run_graph, every topic at 50 Hz, no monitor)
  over 20 s of sim time, best of --repeat;
* ucika run: the command as a user runs it (graph + recorder + monitor, 40 s) in a
  subprocess; its printed real-time factor (the graph's wall time, start-up excluded);
* fit: analysis.fit.fit_parameters of two parameters (drag.cx, fin.spring_stiffness) to a
  40 s trial of the model itself with other values (series and metrics residuals);
* sweep: analysis.sweep.sweep of 10^4 runs of 40 s (frequency x drag.cx, 100 x 100) on
  the local cores, its whole wall time; the baseline runs a 5 x 4 grid, whose runs' own
  time (the rows' wall_time over the cores, without the pool's start-up) is scaled to 10^4
  runs (a full baseline grid takes an hour).
* bagio: issue 20's bag I/O and start-up rows (``benchmarks/bench_bag_io.py``: offline bag
  writing against the ``mcap`` writer alone, export against rosbags' reader, ``ucika
  simulate --bag`` against the same process without the bag, ``ucika --help`` against the
  interpreter's start, ``ucika run`` against the graph's own wall time, ``Bag.decoded``
  against rosbags' reader), its own table; then each of those rows' figure against the
  --baseline commit's, measured row by row alternating (``--baseline-tree``).

All model rows use the paper's parameter set (Parameters.defaults(), config/profiles/paper.yaml
for the nodes). Ratios are baseline time / new time; "x real time" is simulated / wall seconds.
"ratio the target needs" is the target over the issue's figure for the baseline (measured
on this machine unloaded): on a loaded machine both sides slow down, their ratio less so.
The machine (nproc, CPU model, load average before and after) is printed with the table: on
a shared machine, compare ratios, not absolute times.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The code the issue measured ("today's code"): before the compiled core.
BASELINE_COMMIT = "1677d35"
TARGETS = {
    "adaptive": ("40 s scenario, adaptive, default tolerance", "x real time", 4000.0),
    "fixed": ("40 s at the fixed 5 ms step", "x real time", 2000.0),
    "nodes": ("fish_sim + motor_driver, every topic at 50 Hz", "x real time", 150.0),
    "run": ("`ucika run` with recording", "x real time", 50.0),
    "fit": ("`ucika fit` of a 40 s trial, 2 parameters", "s", 1.0),
    "sweep": ("sweep of 10^4 runs of 40 s on the local cores", "s", 60.0),
}
#: The issue's figures for the baseline on this machine, unloaded (660x, 105x, ~47x, 12x,
#: ~5 min): the ratio each target asks for against it.
NEEDED_RATIO = {
    "adaptive": 4000 / 660,
    "fixed": 2000 / 105,
    "nodes": 150 / 47,
    "run": 50 / 12,
    "sweep": 300 / 60,
}
SWEEP_AXES = ("frequency=0.5:2.5:100", "drag.cx=0.2:0.8:100")
SWEEP_AXES_BASELINE = ("frequency=0.5:2.5:5", "drag.cx=0.2:0.8:4")


# ---------------------------------------------------------------------------------- workers
# Run in a subprocess with the tree under test first on sys.path; print one JSON object.


def _paper_params_file(tree: Path) -> Path:
    profile = tree / "config" / "profiles" / "paper.yaml"
    return profile if profile.exists() else tree / "config" / "ucika1.yaml"


def best_time(fn, repeat):
    """(best wall seconds of ``repeat`` calls of fn, its last result)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def work_model(tree: Path, repeat: int) -> dict:
    from ucika_ros.model import simulate
    from ucika_ros.model.parameters import Parameters

    params = Parameters.defaults()
    t0 = time.perf_counter()
    simulate(params, duration=1.0)  # first call: compiles or loads the cache
    simulate(params, duration=1.0, method="rkf45_fixed")
    first = time.perf_counter() - t0
    adaptive, a = best_time(lambda: simulate(params, duration=40.0), repeat)
    fixed, f = best_time(lambda: simulate(params, duration=40.0, method="rkf45_fixed"), repeat)
    return {
        "adaptive_s": adaptive,
        "adaptive_steps": a.steps,
        "fixed_s": fixed,
        "first_call_s": first,
        "final_x": [float(a.x[-1]), float(f.x[-1])],
    }


def work_nodes(tree: Path, repeat: int) -> dict:
    from ucika_ros.nodes.graph import run_graph

    runs = [
        run_graph(duration=20.0, monitor=False, timeout=600, params_file=_paper_params_file(tree))
        for _ in range(repeat)
    ]
    best = min(r.wall_time for r in runs)
    return {"nodes_s": best, "nodes_sim_s": 20.0}


def work_fit(tree: Path, repeat: int) -> dict:
    import scipy.signal  # noqa: F401 - imported by the metrics; its ~0.5 s import is not the fit's

    from ucika_ros.analysis import metrics  # noqa: F401
    from ucika_ros.analysis.fit import fit_parameters
    from ucika_ros.model import simulate
    from ucika_ros.model.parameters import Parameters

    paper = Parameters.defaults()
    truth = {"drag.cx": 0.45, "fin.spring_stiffness": 7.5}
    trial = simulate(paper.replace(truth), duration=40.0, output_rate=50.0)
    simulate(paper, duration=1.0)  # compile / load the cache outside the timing
    t0 = time.perf_counter()
    fit = fit_parameters(trial, list(truth), base_params=paper)
    wall = time.perf_counter() - t0
    values = {n: float(v) for n, v in zip(fit.names, fit.values)} if hasattr(fit, "names") else {}
    return {"fit_s": wall, "fit_evaluations": int(getattr(fit, "nfev", 0) or 0), "fit_values": values}


def work_sweep(tree: Path, repeat: int, axes) -> dict:
    from ucika_ros.analysis.sweep import sweep
    from ucika_ros.model import simulate
    from ucika_ros.model.parameters import Parameters

    paper = Parameters.defaults()
    simulate(paper, duration=1.0)
    t0 = time.perf_counter()
    result = sweep(list(axes), base_params=paper, duration=40.0, progress=False)
    wall = time.perf_counter() - t0
    failed = sum(1 for r in result.rows if r.get("error"))
    workers = os.cpu_count() or 1
    # The runs' own time (each row's wall_time) over the cores: without starting the pool.
    compute = sum(float(r.get("wall_time") or 0.0) for r in result.rows) / workers
    return {
        "sweep_s": wall,
        "sweep_compute_s": compute,
        "sweep_runs": len(result.rows),
        "sweep_failed": failed,
        "backend": result.backend,
    }


def worker(args) -> int:
    tree = Path(args.tree).resolve()
    sys.path.insert(0, str(tree))
    from ucika_ros.bridge.dds import ensure_loopback_dds

    ensure_loopback_dds(domain_id=args.domain_id)
    if args.worker == "model":
        out = work_model(tree, args.repeat)
    elif args.worker == "nodes":
        out = work_nodes(tree, args.repeat)
    elif args.worker == "fit":
        out = work_fit(tree, args.repeat)
    elif args.worker == "sweep":
        out = work_sweep(tree, args.repeat, args.axes.split(","))
    else:
        raise SystemExit(f"unknown worker {args.worker}")
    print("RESULT " + json.dumps(out))
    return 0


# ---------------------------------------------------------------------------------- driver


def _env(tree: Path, jit: str | None, domain_id: int) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["ROS_DOMAIN_ID"] = str(domain_id)
    # As an installed package runs: from bytecode (the baseline tree from git archive has
    # none until its first run writes it), not compiling every module at each start.
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if jit is not None:
        env["UCIKA_JIT"] = jit
    return env


def run_worker(name: str, tree: Path, jit: str | None, args, extra=()) -> dict:
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        name,
        "--tree",
        str(tree),
        "--repeat",
        str(args.repeat),
        "--domain-id",
        str(args.domain_id),
        *extra,
    ]
    proc = subprocess.run(
        cmd,
        env=_env(tree, jit, args.domain_id),
        capture_output=True,
        text=True,
        timeout=3600,
        cwd=tempfile.gettempdir(),
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT ") :])
    raise RuntimeError(f"worker {name} on {tree} failed:\n{proc.stderr[-3000:]}")


def run_cli(tree: Path, jit: str | None, args) -> dict:
    """`ucika run` (graph + recorder + monitor) as a user runs it; its printed figures."""
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        cmd = [
            sys.executable,
            "-m",
            "ucika_ros.cli.main",
            "run",
            "--duration",
            "40",
            "--params",
            str(_paper_params_file(tree)),
            "--bag",
            str(bag),
            "--no-progress",
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(
            cmd, env=_env(tree, jit, args.domain_id), capture_output=True, text=True, timeout=3600, cwd=tmp
        )
        total = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"ucika run on {tree} failed:\n{proc.stderr[-3000:]}")
    wall = float(re.search(r"^wall time\s+([0-9.]+)", proc.stdout, re.M).group(1))
    return {"run_s": wall, "run_total_s": total}


def _keep_best(into: dict, figures: dict) -> None:
    """Merge a worker's figures, keeping the smallest of each time (``*_s``)."""
    for key, value in figures.items():
        if key.endswith("_s") and key in into:
            into[key] = min(into[key], value)
        elif key not in into:
            into[key] = value


def machine() -> dict:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": model, "load": list(os.getloadavg())}


def baseline_tree(commit: str, into: Path) -> Path | None:
    """The package at ``commit``, from git, or None."""
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit], capture_output=True, check=True, timeout=120
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=BASELINE_COMMIT, help="git commit of the baseline")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement, best kept")
    parser.add_argument(
        "--rounds", type=int, default=2, help="baseline and new code alternate this many times (sweep: once)"
    )
    parser.add_argument("--only", help="comma-separated rows: model,nodes,run,fit,sweep,bagio")
    parser.add_argument("--quick", action="store_true", help="sweep of 10^3 runs instead of 10^4")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--domain-id", type=int, default=180 + os.getpid() % 50)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--tree", help=argparse.SUPPRESS)
    parser.add_argument("--axes", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return worker(args)

    rows = set((args.only or "model,nodes,run,fit,sweep,bagio").split(","))
    before = machine()
    with tempfile.TemporaryDirectory() as tmp:
        base = baseline_tree(args.baseline, Path(tmp))
        if base is None:
            base_label, base, base_jit = "this tree with UCIKA_JIT=0 (no git history)", ROOT, "0"
        else:
            what = " (before the compiled core)" if args.baseline == BASELINE_COMMIT else ""
            base_label, base_jit = f"commit {args.baseline}{what}", None
        new, old = {}, {}
        axes = SWEEP_AXES if not args.quick else ("frequency=0.5:2.5:40", "drag.cx=0.2:0.8:25")
        # Baseline and new code alternate, --rounds times, and each keeps its best: on a
        # machine whose load changes, both sides see the same spells of it.
        for _ in range(args.rounds):
            for row in ("model", "nodes", "fit"):
                if row in rows:
                    _keep_best(old, run_worker(row, base, base_jit, args))
                    _keep_best(new, run_worker(row, ROOT, None, args))
            if "run" in rows:
                _keep_best(old, run_cli(base, base_jit, args))
                _keep_best(new, run_cli(ROOT, None, args))
        if "sweep" in rows:
            old.update(run_worker("sweep", base, base_jit, args, ("--axes", ",".join(SWEEP_AXES_BASELINE))))
            new.update(run_worker("sweep", ROOT, None, args, ("--axes", ",".join(axes))))
    after = machine()

    table = []

    def add(key, old_s, new_s, simulated=None, runs=None):
        what, unit, target = TARGETS[key]
        if runs is not None:  # scale the baseline to the new run count
            old_s = old_s * runs[1] / runs[0]
        ratio = old_s / new_s
        if unit == "x real time":
            value, base_value = simulated / new_s, simulated / old_s
            met = value >= target
            text = f"{value:9.0f}x", f"{base_value:9.1f}x", f">= {target:g}x"
        else:
            value, base_value = new_s, old_s
            met = value < target
            text = f"{value:9.3f} s", f"{base_value:9.2f} s", f"< {target:g} s"
        needed = NEEDED_RATIO.get(key)
        table.append(
            (
                what,
                *text,
                f"{ratio:8.1f}x",
                f">= {needed:.1f}x" if needed else "-",
                "met" if met else "NOT met",
            )
        )

    if "model" in rows:
        add("adaptive", old["adaptive_s"], new["adaptive_s"], 40.0)
        add("fixed", old["fixed_s"], new["fixed_s"], 40.0)
    if "nodes" in rows:
        add("nodes", old["nodes_s"], new["nodes_s"], 20.0)
    if "run" in rows:
        add("run", old["run_s"], new["run_s"], 40.0)
    if "fit" in rows:
        add("fit", old["fit_s"], new["fit_s"])
    if "sweep" in rows:
        # The baseline's 20 runs scaled by their own time (a pool's start-up would weigh on so
        # few runs as it does not on 10^4); the new sweep's whole wall time.
        add("sweep", old["sweep_compute_s"], new["sweep_s"], runs=(old["sweep_runs"], new["sweep_runs"]))

    print(
        f"machine: {before['nproc']} cores ({before['cpu']}); load average "
        f"{before['load'][0]:.2f} before, {after['load'][0]:.2f} after"
    )
    print(f"baseline: {base_label}")
    header = ("what", "now", "baseline", "target", "ratio", "ratio the target needs", "target")
    widths = [max(len(str(r[i]).strip()) for r in table + [header]) for i in range(7)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("| " + " | ".join("-" * w for w in widths) + " |")
    for r in table:
        print("| " + " | ".join(str(c).strip().ljust(w) for c, w in zip(r, widths)) + " |")
    if "model" in rows:
        print(
            f"first call in a new process (compile or load the disk cache, two runs of 1 s): "
            f"{new['first_call_s']:.2f} s (baseline {old['first_call_s']:.2f} s)"
        )
        print(f"final x of the 40 s runs, new vs baseline: {new['final_x']} vs {old['final_x']}")
    if "sweep" in rows:
        print(
            f"sweep: {new['sweep_runs']} runs ({new['sweep_failed']} failed) by {new['backend']} in "
            f"{new['sweep_s']:.1f} s; baseline {old['sweep_runs']} runs by {old['backend']} in "
            f"{old['sweep_s']:.1f} s ({old['sweep_compute_s']:.2f} s of runs over the cores), scaled"
        )
    if "fit" in rows:
        print(
            f"fit: {new['fit_values']} ({new['fit_evaluations']} evaluations); baseline "
            f"{old['fit_values']} ({old['fit_evaluations']})"
        )
    bagio = None
    if "bagio" in rows:
        # issue 20's rows (bag I/O and start-up), each against its own same-run baseline
        # (the mcap writer alone, rosbags' reader, the process without the bag), and each
        # row's figure against the --baseline commit's, alternating: their script
        print("\nbag I/O and start-up (benchmarks/bench_bag_io.py):", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "bagio.json"
            argv = [
                sys.executable,
                str(ROOT / "benchmarks" / "bench_bag_io.py"),
                "--repeat",
                str(args.repeat),
                "--json",
                str(out),
            ]
            (Path(tmp) / "baseline").mkdir()
            base = baseline_tree(args.baseline, Path(tmp) / "baseline")
            if base is not None:
                argv += ["--baseline-tree", str(base), "--baseline-label", f"commit {args.baseline}"]
            subprocess.run(argv, check=True, env={**os.environ, "ROS_DOMAIN_ID": str(args.domain_id)})
            bagio = json.loads(out.read_text())
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "machine": [before, after],
                    "baseline": base_label,
                    "new": new,
                    "old": old,
                    "table": table,
                    "bagio": bagio,
                },
                indent=2,
            )
            + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
