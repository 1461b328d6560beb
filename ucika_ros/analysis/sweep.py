"""Parameter sweeps: cruise speed, Strouhal number and the power budget over a grid of runs.

Each grid point is one ``simulate`` run from rest (``duration``; by default the run is
lengthened from scenario.duration until it is on its limit cycle, the settling rule of
``analysis.steady``, column ``run_duration``) whose metrics are taken over the cruising
window (the last ``periods`` tail-beat periods, ``ucika_ros.analysis.metrics``). Besides
those metrics every point reports the power budget of the model
(``ucika_ros.model.power.summarize_power``) over the same window:

mechanical_power, wake_power, drag_power, damper_power, mean_thrust, energy_residual
    P_m, the mean power the tail linkage delivers to the fin; P_wake, what the fin gives the
    water; P_drag, the body drag's; the damper's; T, the mean fin force along the mean
    course; the mean |residual| of the energy budget (0 for energy-consistent equations).
froude_efficiency
    eta = T U / P_m (U: the window's mean speed); ``None`` if P_m <= 0.
cost_of_transport
    COT = P_m / (m g U), dimensionless, of the mechanical power.
electrical_power_estimate
    mean max(P_m, 0) / motor.efficiency, only when the parameter set gives motor.efficiency
    (> 0); else empty. An estimate: the motor curve of eq. 22 says nothing of its losses.

Grid axes are ``NAME=START:STOP:N`` (N values, ends included, numpy.linspace) of model
parameters; the pseudo-parameter ``frequency`` (Hz) sets ``scenario.torque`` through the
inverse of the motor curve (eq. 22). Locally the points run in batches, each integrated in
one compiled call (``run_points``, ``ucika_ros.model.simulate_batch``): in this process
(``workers=1`` or a small grid) or on a pool of one process per core; or one by one on a
Dask cluster (``scheduler=ADDRESS``); both through ``analysis.parallel.Backend``, the back end
``ucika optimize`` uses too.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import AnalysisError
from .parallel import Backend, check_workers, run_progress

__all__ = [
    "SweepAxis",
    "SweepResult",
    "parse_axis",
    "grid_points",
    "run_point",
    "run_points",
    "sweep",
    "write_sweep_csv",
    "write_sweep_plots",
    "RESULT_COLUMNS",
    "PSEUDO_PARAMETERS",
]

PSEUDO_PARAMETERS = ("frequency",)
RESULT_COLUMNS = (
    "cruise_speed",
    "strouhal",
    "froude_efficiency",
    "cost_of_transport",
    "mechanical_power",
    "tail_beat_frequency",
    "tail_amplitude",
    "lateral_amplitude",
    "yaw_amplitude",
    "fin_amplitude",
    "transient_time",
    "mean_thrust",
    "wake_power",
    "drag_power",
    "damper_power",
    "energy_residual",
    "electrical_power_estimate",
    "torque",
    "cruise_drift",
    "run_duration",
    "wall_time",
    "error",
)


@dataclass(frozen=True)
class SweepAxis:
    name: str
    values: tuple[float, ...]


def parse_axis(text: str) -> SweepAxis:
    """``drag.cx=0.2:0.8:7`` -> SweepAxis("drag.cx", 7 values from 0.2 to 0.8)."""
    from ucika_ros.model.parameters import PARAMETER_SPECS

    name, sep, rng = text.partition("=")
    name = name.strip()
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise AnalysisError(f"--param '{text}': expected NAME=START:STOP:N")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise AnalysisError(f"--param '{text}': START and STOP must be numbers and N an integer") from None
    if count < 1:
        raise AnalysisError(f"--param '{text}': N must be at least 1")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise AnalysisError(f"--param '{text}': START and STOP must be finite")
    specs = {s.name: s for s in PARAMETER_SPECS}
    if name not in specs and name not in PSEUDO_PARAMETERS:
        raise AnalysisError(f"--param '{text}': unknown parameter '{name}'")
    if name in specs and specs[name].kind is not float:
        raise AnalysisError(f"--param '{text}': '{name}' is not a numeric parameter")
    values = tuple(float(v) for v in np.linspace(start, stop, count))
    if name in specs:
        for v in values:
            specs[name].validate(v)  # ParameterError names the value and the range
    return SweepAxis(name, values)


def grid_points(axes: Sequence[SweepAxis]) -> list[dict[str, float]]:
    """The Cartesian product of the axes (the last axis varies fastest)."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise AnalysisError("a parameter is swept twice")
    return [dict(zip(names, combo)) for combo in itertools.product(*(a.values for a in axes))]


def _point_params(base_flat: Mapping[str, Any], point: Mapping[str, float]):
    from ucika_ros.model.motor import MotorCurve
    from ucika_ros.model.parameters import Parameters

    values = dict(base_flat)
    values.update({k: v for k, v in point.items() if k not in PSEUDO_PARAMETERS})
    params = Parameters(values)
    if "frequency" in point:
        curve = MotorCurve.from_parameters(params)
        try:
            torque = curve.torque_for_frequency(float(point["frequency"]))
        except ValueError as err:
            raise AnalysisError(str(err)) from None
        params = params.replace({"scenario.torque": torque})
    return params


def run_points(
    points: Sequence[Mapping[str, float]],
    base_flat: Mapping[str, Any],
    duration: float | None = None,
    periods: float = 5,
    output_rate: float = 50.0,
) -> list[dict[str, Any]]:
    """Grid points as one batch: every run integrated in one compiled call
    (``simulate_batch``, parallel over the cores), then each point's metrics and powers as
    in :func:`run_point`. Rows in the order of ``points``."""
    from ucika_ros.model import simulate_batch

    started = time.perf_counter()
    params, failed = [], {}
    for i, point in enumerate(points):
        try:
            params.append(_point_params(base_flat, point))
        except Exception as err:  # reported in the row, as run_point does
            failed[i] = err
            params.append(None)
    good = [i for i, p in enumerate(params) if p is not None]
    runs = simulate_batch(
        [params[i] for i in good],
        duration=duration,
        torques=[float(params[i]["scenario.torque"]) for i in good],
        output_rate=output_rate,
        errors="return",
    )
    results = dict(zip(good, runs))
    share = (time.perf_counter() - started) / max(1, len(points))  # the batch's wall time per run
    rows = []
    for i, point in enumerate(points):
        row = run_point(
            point, base_flat, duration, periods, output_rate, result=results.get(i, failed.get(i))
        )
        row["wall_time"] += share
        rows.append(row)
    return rows


def run_point(
    point: Mapping[str, float],
    base_flat: Mapping[str, Any],
    duration: float | None = None,
    periods: float = 5,
    output_rate: float = 50.0,
    result: Any = None,
) -> dict[str, Any]:
    """One grid point: simulate, then the metrics and powers (see the module docstring).

    A top-level function of plain data in and out, so that process pools and Dask workers
    can run it. Errors of one point are reported in its ``error`` column, not raised.
    ``result``: the point's run (a SimResult) or its error, when already integrated
    (:func:`run_points`).
    """
    from ucika_ros.model import simulate

    from .metrics import compute_metrics
    from .trajectory import from_sim_result

    started = time.perf_counter()
    row: dict[str, Any] = dict(point)
    row.update({k: None for k in RESULT_COLUMNS})
    try:
        params = _point_params(base_flat, point)
        torque = float(params["scenario.torque"])
        row["torque"] = torque
        if isinstance(result, Exception):
            raise result
        if result is None:
            result = simulate(params, duration=duration, torque=torque, output_rate=output_rate)
        freq = float(np.median(result.frequency))
        if not freq > 0:
            raise AnalysisError("the tail does not beat (frequency 0: torque at or past stall)")
        m = compute_metrics(from_sim_result(result), periods=periods, frequency=freq)
        if duration is None:
            # The settling rule (analysis.steady): cruising figures of the limit cycle.
            from .steady import MAX_MODEL_DURATION, NotSettledError, is_settled, unsettled_message

            length = float(result.t[-1])
            while not is_settled(m.cruise_drift):
                if length >= MAX_MODEL_DURATION:
                    raise NotSettledError(
                        unsettled_message("the run", length, m.cruise_drift, periods, False)
                    )
                length = min(2.0 * length, MAX_MODEL_DURATION)
                result = simulate(params, duration=length, torque=torque, output_rate=output_rate)
                m = compute_metrics(from_sim_result(result), periods=periods, frequency=freq)
        row["cruise_drift"] = m.cruise_drift
        row["run_duration"] = float(result.t[-1])
        for key in (
            "cruise_speed",
            "strouhal",
            "tail_beat_frequency",
            "tail_amplitude",
            "lateral_amplitude",
            "yaw_amplitude",
            "fin_amplitude",
            "transient_time",
        ):
            row[key] = getattr(m, key)
        power = result.power_summary((m.cruise_window_start, m.cruise_window_end))
        row["mean_thrust"] = power.thrust
        row["electrical_power_estimate"] = power.electrical_power
        for key in (
            "froude_efficiency",
            "cost_of_transport",
            "mechanical_power",
            "wake_power",
            "drag_power",
            "damper_power",
            "energy_residual",
        ):
            row[key] = getattr(power, key)
    except Exception as err:  # one bad point must not end the sweep
        row["error"] = f"{type(err).__name__}: {err}"
    row["wall_time"] = time.perf_counter() - started
    return row


@dataclass
class SweepResult:
    axes: list[SweepAxis]
    rows: list[dict[str, Any]]
    duration: float | None  # None: every run to its limit cycle (run_duration column)
    periods: float
    backend: str
    wall_time: float
    notes: list[str] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        return [a.name for a in self.axes] + list(RESULT_COLUMNS)

    @property
    def unsettled(self) -> list[dict[str, Any]]:
        """Rows (runs that did not fail) not on their limit cycle (the settling rule, analysis.steady)."""
        from .steady import is_settled

        return [r for r in self.rows if not r.get("error") and not is_settled(r.get("cruise_drift"))]

    def column(self, name: str) -> np.ndarray:
        return np.array([np.nan if r.get(name) is None else float(r[name]) for r in self.rows])


def sweep(
    axes: Sequence[SweepAxis | str],
    base_params=None,
    duration: float | None = None,
    periods: float = 5,
    workers: int | None = None,
    scheduler: str | Any | None = None,
    output_rate: float = 50.0,
    progress: bool | None = None,
    on_result: Callable[[dict], None] | None = None,
    connect_timeout: float = 10.0,
) -> SweepResult:
    """Run every grid point and collect the rows in grid order.

    ``scheduler``: a Dask scheduler address (``tcp://127.0.0.1:8786``) or a
    ``dask.distributed.Client``; otherwise local, in compiled batches: on a pool of
    ``workers`` processes (default: one per core for a grid of POOL_MIN_POINTS points or
    more) or in this process (``workers=1``, or a smaller grid by default).
    """
    from ucika_ros.model.parameters import load_parameters

    axes = [parse_axis(a) if isinstance(a, str) else a for a in axes]
    if not axes:
        raise AnalysisError("give at least one --param NAME=START:STOP:N")
    base = base_params if base_params is not None else load_parameters()
    base_flat = base.to_flat() if hasattr(base, "to_flat") else dict(base)
    # No duration: each run is lengthened to its limit cycle (the settling rule, analysis.steady).
    duration = None if duration is None else float(duration)
    points = grid_points(axes)
    for p in points:  # every point must make a valid parameter set before anything runs
        _point_params(base_flat, p)
    rows: list[dict[str, Any] | None] = [None] * len(points)
    started = time.perf_counter()
    args = (base_flat, duration, periods, output_rate)
    bar = run_progress(len(points), progress, "sweep")

    def done(i: int, row: dict) -> None:
        rows[i] = row
        bar.update(1)
        if on_result is not None:
            on_result(row)

    try:
        if scheduler is not None:
            # One point per task: a cluster balances them itself.
            with Backend(scheduler=scheduler, connect_timeout=connect_timeout) as remote:
                backend = remote.name
                for i, row in remote.map(run_point, points, *args):
                    done(i, row)
        else:
            check_workers(workers)
            # Local: batches of runs, each integrated in one compiled call (run_points). The
            # metrics of each run are Python, so a large grid (or workers > 1) also spreads the
            # batches over a pool of single-threaded processes, one per core.
            n = min(workers or os.cpu_count() or 1, len(points))
            pool = n > 1 and (workers is not None or len(points) >= POOL_MIN_POINTS)
            size = _batch_size(len(points), n) if pool else _batch_size(len(points), 1)
            if pool:
                size = min(size, -(-len(points) // n))  # at least one batch per worker
            batches = [list(range(i, min(i + size, len(points)))) for i in range(0, len(points), size)]
            with Backend(workers=n if pool else 1) as local:
                backend = f"process pool ({n} workers, compiled batches of {size})" if pool else "serial"
                work = [[points[i] for i in batch] for batch in batches]
                for j, batch_rows in local.map(run_points, work, *args):
                    for i, row in zip(batches[j], batch_rows):
                        done(i, row)
    finally:
        bar.close()
    result = SweepResult(
        axes=list(axes),
        rows=[r for r in rows if r is not None],
        duration=duration,
        periods=periods,
        backend=backend,
        wall_time=time.perf_counter() - started,
    )
    if duration is not None:
        loose = result.unsettled
        if loose:
            result.notes.append(
                f"{len(loose)} of {len(result.rows)} runs are not on their limit cycle after {duration:g} s "
                "(speed drift over 0.2 % across the window, column cruise_drift): their cruising figures "
                "are of the transient; give a longer --duration, or none to settle each run"
            )
    failed = [r for r in result.rows if r.get("error")]
    if failed:
        result.notes.append(f"{len(failed)} of {len(result.rows)} runs failed; see the error column")
    return result


#: Without an explicit ``workers``, grids smaller than this run in this process (a worker
#: process takes ~1 s to start and load the compiled code).
POOL_MIN_POINTS = 64


def _batch_size(points: int, workers: int) -> int:
    """Runs per compiled batch: a few batches per worker (progress, balance), 8 to 256 runs."""
    return max(8, min(256, -(-points // (4 * max(1, workers)))))


def write_sweep_csv(result: SweepResult, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=result.columns, extrasaction="ignore")
        writer.writeheader()
        for row in result.rows:
            writer.writerow(
                {
                    k: (
                        ""
                        if row.get(k) is None
                        else (f"{row[k]:.10g}" if isinstance(row[k], float) else row[k])
                    )
                    for k in result.columns
                }
            )
    return path


_PLOTTED = (
    ("cruise_speed", "cruise speed [m/s]"),
    ("strouhal", "Strouhal number St = f A / U"),
    ("froude_efficiency", "Froude efficiency T U / P_m"),
    ("cost_of_transport", "cost of transport P_m / (m g U)"),
    ("mechanical_power", "mechanical power P_m [W]"),
)


def write_sweep_plots(
    result: SweepResult, outdir: str | Path, measured: Mapping[str, np.ndarray] | None = None
) -> list[Path]:
    """One PNG per result quantity against the first axis; one curve per value of the others.

    ``measured`` (``batch.measured_points``: frequency and quantities of tank trials) is drawn
    as points over the curves when the first axis is ``frequency``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    first, others = result.axes[0], result.axes[1:]
    xs = result.column(first.name)
    groups: dict[tuple, list[int]] = {}
    for i, row in enumerate(result.rows):
        groups.setdefault(tuple(row[a.name] for a in others), []).append(i)
    paths = []
    plotted = list(_PLOTTED)
    if np.isfinite(result.column("electrical_power_estimate")).any():
        plotted.append(("electrical_power_estimate", "electrical power, estimate from motor.efficiency [W]"))
    for key, label in plotted:
        ys = result.column(key)
        fig = Figure(figsize=(6.5, 4.2))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        for n, (combo, idx) in enumerate(groups.items()):
            if n >= 12:
                break
            idx = sorted(idx, key=lambda i: xs[i])
            name = ", ".join(f"{a.name}={v:.4g}" for a, v in zip(others, combo)) or None
            ax.plot(xs[idx], ys[idx], "o-", ms=3, label=name or "model")
        if measured is not None and first.name == "frequency" and key in measured:
            ok = np.isfinite(measured[key])
            if ok.any():
                ax.plot(
                    measured["frequency"][ok],
                    measured[key][ok],
                    "s",
                    color="k",
                    ms=5,
                    mfc="none",
                    label=f"tank trials ({int(ok.sum())})",
                )
        ax.set_xlabel("tail-beat frequency [Hz]" if first.name == "frequency" else first.name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if others or measured is not None:
            ax.legend(fontsize=7)
        runs = "runs to the limit cycle" if result.duration is None else f"{result.duration:g} s runs"
        if result.unsettled:
            runs += f", {len(result.unsettled)} not settled: transient"
        ax.set_title(f"{label} ({runs}, last {result.periods:g} periods)", fontsize=9)
        fig.tight_layout()
        path = outdir / f"{key}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
