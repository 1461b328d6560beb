"""Identify model parameters from tank data by bounded nonlinear least squares.

``fit_parameters(target, ["drag.cx", "fin.spring_stiffness"])`` runs the model
(``ucika_ros.model.simulate``) for candidate values and minimises, with
``scipy.optimize.least_squares`` (trust-region reflective, bounds), a residual vector made of

* time-series residuals (when the target is a time series): x, y, yaw and the fin angle of
  the run minus those of the target, sampled at ``rate`` Hz from the target's start of
  motion to its end, each divided by a scale: ``sigma[name]`` if given, else in a first
  pass the standard deviation of the target series and in a second pass (``reweight``) the
  residual RMS of that series after the first (each series' own noise level). The offset
  between the clocks (``time_offset``, target time at the model's t = 0) is fitted as a
  nuisance parameter, started from the two starts of motion; and/or
* metric residuals: (run metric - target metric) / |target metric| for the metrics the
  target has (a summary YAML has only these).

Uncertainty: with J the Jacobian of the residuals at the solution (finite differences,
relative step ``diff_step``), m residuals and n parameters, s^2 = sum(r^2) / (m - n) and
covariance = inv(J^T J) s^2; the standard errors are the square roots of its diagonal.
Time-series residuals are serially correlated, so these errors are optimistic (a lower
bound); sampling at a low ``rate`` (default 10 Hz) limits the effect.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .assignments import split_assignments
from .compare import _reading_settings, json_safe
from .errors import AnalysisError, MetricsError
from .metrics import compute_metrics
from .tank import TankSummary
from .trajectory import Trajectory, from_sim_result

__all__ = [
    "FitResult",
    "fit_parameters",
    "parse_bounds",
    "default_bounds",
    "write_fit_outputs",
    "write_fit_comparisons",
    "FIT_METRICS",
]

#: Metrics a fit may match (those a summary can give and a run can compute).
FIT_METRICS = (
    "cruise_speed",
    "tail_beat_frequency",
    "lateral_amplitude",
    "yaw_amplitude",
    "fin_amplitude",
    "tail_amplitude",
    "strouhal",
    "transient_time",
)
_SERIES = ("x", "y", "yaw", "fin_angle")


def _parameter_entries(fit) -> dict[str, dict[str, Any]]:
    """name -> initial, value, stderr, bounds, at_bound of a FitResult or BatchFitResult."""
    return {
        n: {"initial": a, "value": b, "stderr": e, "bounds": list(bd), "at_bound": fit.at_bound.get(n)}
        for n, a, b, e, bd in zip(fit.names, fit.initial, fit.values, fit.stderr, fit.bounds)
    }


def _fit_dict(fit) -> dict[str, Any]:
    """The part of ``to_dict`` a FitResult and a BatchFitResult share."""
    return {
        "parameters": _parameter_entries(fit),
        "covariance": fit.covariance,
        "correlation": fit.correlation,
        "cost_before": fit.cost_before,
        "cost_after": fit.cost_after,
        "n_residuals": fit.n_residuals,
        "success": fit.success,
        "message": fit.message,
        "nfev": fit.nfev,
        "notes": fit.notes,
        "stderr_iid": fit.stderr_iid,
        "stderr_block_bootstrap": fit.stderr_bootstrap,
    }


def _error_cell(fit, name: str, stderr: float | None) -> str:
    """The std. error column of a fit's table: "at lower bound" / "at upper bound" for a
    parameter held at a bound (it has no two-sided interval there), else the error."""
    if name in fit.at_bound:
        return f"at {fit.at_bound[name]} bound"
    return "-" if stderr is None else f"{stderr:.4g}"


@dataclass
class FitResult:
    names: list[str]
    initial: list[float]
    values: list[float]
    stderr: list[float | None]
    covariance: list[list[float]] | None
    correlation: list[list[float]] | None
    bounds: list[tuple[float, float]]
    params: Any  # the fitted Parameters
    cost_before: float
    cost_after: float
    n_residuals: int
    residual_blocks: dict[str, int]
    metrics_target: dict[str, float | None]
    metrics_before: dict[str, float | None]
    metrics_after: dict[str, float | None]
    rmse_before: dict[str, float]
    rmse_after: dict[str, float]
    success: bool
    message: str
    nfev: int
    notes: list[str] = field(default_factory=list)
    base_params: Any = None  # the starting Parameters
    duration: float = 0.0  # model run length used [s]
    torque: float = 0.0  # motor torque used [N m]
    stderr_iid: list[float | None] | None = None
    stderr_bootstrap: list[float] | None = None
    steady: bool = False  # a steady-state (limit-cycle) fit
    at_bound: dict[str, str] = field(default_factory=dict)  # name -> "lower" / "upper"
    settled: bool = False  # runs follow the settling rule (limit cycle)
    settle_periods: float | None = None
    drift_after: float | None = None  # speed drift of the fitted run over its last periods
    frequency: float | None = None  # the target's tail-beat frequency [Hz], when measured
    window: list[float] | None = None
    reading: dict[str, Any] = field(default_factory=dict)  # how the target was read (scale, smoothing, ...)
    search: dict[str, Any] | None = None  # SearchRuns of a settling fit: runs, lengthened, unsettled

    def table(self) -> str:
        from ucika_ros.model.parameters import PARAMETER_SPECS

        units = {s.name: s.unit for s in PARAMETER_SPECS} | {"tail_beat_frequency": "Hz", "time_offset": "s"}
        iid = self.stderr_iid or [None] * len(self.names)
        boot = self.stderr_bootstrap or [None] * len(self.names)
        lines = [
            f"{'parameter':<24} {'unit':<10} {'initial':>11} {'fitted':>11} {'std. error':>11} "
            f"{'(iid)':>10} {'(bootstrap)':>11}"
        ]
        fmt = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
        for name, a, b, e, i, k in zip(self.names, self.initial, self.values, self.stderr, iid, boot):
            err = _error_cell(self, name, e)
            lines.append(
                f"{name:<24} {units.get(name, '') or '-':<10} {a:>11.6g} {b:>11.6g} {err:>11} "
                f"{fmt(i):>10} {fmt(k):>11}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return _fit_dict(self) | {
            "residual_blocks": self.residual_blocks,
            "metrics": {
                "target": self.metrics_target,
                "before": self.metrics_before,
                "after": self.metrics_after,
            },
            "rmse": {"before": self.rmse_before, "after": self.rmse_after},
            "settings": {
                "steady_state": self.steady,
                "limit_cycle": self.settled,
                "settle_periods": self.settle_periods,
                "speed_drift_after": self.drift_after,
                "search_runs": self.search,
                "frequency": self.frequency,
                "torque": self.torque,
                "duration": self.duration,
                "window": self.window,
                "target_reading": self.reading,
            },
        }


def default_bounds(params, name: str) -> tuple[float, float]:
    """[value / 10, value * 10] clipped to the parameter's allowed range (for 0: the spec range)."""
    from ucika_ros.model.parameters import PARAMETER_SPECS

    spec = next((s for s in PARAMETER_SPECS if s.name == name), None)
    if spec is None:
        raise AnalysisError(f"unknown parameter '{name}'")
    if spec.kind is not float:
        raise AnalysisError(f"parameter '{name}' is not a number and cannot be fitted")
    value = float(params[name])
    lo = -math.inf if spec.minimum is None else spec.minimum
    hi = math.inf if spec.maximum is None else spec.maximum
    if value > 0:
        lo, hi = max(lo, value / 10.0), min(hi, value * 10.0)
    elif value < 0:
        lo, hi = max(lo, value * 10.0), min(hi, value / 10.0)
    if spec.exclusive_minimum and lo == spec.minimum:
        lo = math.nextafter(lo, math.inf)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise AnalysisError(f"parameter '{name}': give finite bounds (--bounds {name}=LO:HI)")
    return lo, hi


def parse_bounds(text: str | Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, float]]:
    """``"drag.cx=0.1:2,fin.spring_stiffness=1:50"`` -> {name: (lo, hi)}."""
    if not text:
        return {}
    if isinstance(text, Mapping):
        items = [(k, tuple(v)) for k, v in text.items()]
    else:
        items = []
        for name, rng in split_assignments(text, "bounds", "NAME=LO:HI"):
            lo, sep, hi = rng.partition(":")
            if not sep:
                raise AnalysisError(f"bounds '{name}={rng}': expected NAME=LO:HI")
            try:
                items.append((name, (float(lo), float(hi))))
            except ValueError:
                raise AnalysisError(f"bounds '{name}={rng}': LO and HI must be numbers") from None
    out = {}
    for name, (lo, hi) in items:
        if not lo < hi:
            raise AnalysisError(f"bounds of '{name}': LO {lo} must be below HI {hi}")
        out[name] = (float(lo), float(hi))
    return out


def _metric_values(
    traj: Trajectory, frequency: float | None, periods: float, window: tuple[float, float] | None = None
) -> dict[str, float | None]:
    m = compute_metrics(traj, periods=periods, frequency=frequency, window=window, min_periods=2)
    q = m.quantities()
    return {k: q.get(k) for k in FIT_METRICS}


@dataclass
class SearchRuns:
    """What the settling rule did to the runs of one fit: how many ran, how many had to be
    lengthened to reach the limit cycle, and those still drifting at 480 s (duration, drift)."""

    runs: int = 0
    lengthened: int = 0
    unsettled: list[tuple[float, float | None]] = field(default_factory=list)

    def summary(self) -> str:
        text = (
            f"{self.runs} model runs, their length doubled {self.lengthened} times to reach the limit cycle"
        )
        if self.unsettled:
            text += (
                f", {len(self.unsettled)} still not settled at "
                f"{max(d for d, _ in self.unsettled):g} s (rejected as transients: their residuals "
                "steered the search, the solution was checked on its own)"
            )
        return text


def _settled_evaluation(problem, run):
    """One run of a fit under the settling rule (:mod:`.steady`): ``run()`` simulates at
    ``problem.duration``; while the run is not on its limit cycle, every later run of the fit is
    made twice as long (up to 480 s) and this one again. A given ``--duration``
    (``problem.fixed_duration``) is kept and a run not settled at it ends the fit with a message
    naming ``--duration``. Returns (SimResult, drift)."""
    from .steady import MAX_MODEL_DURATION, NotSettledError, is_settled, run_drift, unsettled_message

    problem.search.runs += 1
    while True:
        result = run()
        drift = run_drift(result, problem.settle_frequency, problem.settle_periods)
        if is_settled(drift):
            return result, drift
        if problem.fixed_duration is not None:
            raise NotSettledError(
                unsettled_message(
                    "a model run of the fit", problem.duration, drift, problem.settle_periods, True
                )
            )
        if problem.duration >= MAX_MODEL_DURATION:
            problem.search.unsettled.append((float(problem.duration), drift))
            return result, drift
        problem.duration = min(2.0 * problem.duration, MAX_MODEL_DURATION)
        problem.search.lengthened += 1
        problem.cache.clear()  # the cached runs are shorter: a solve sees one length at a time


class _Problem:
    """Residuals of a from-rest fit: time series aligned by a fitted clock offset, and metrics."""

    steady = False

    def __init__(
        self,
        target,
        names,
        base,
        duration,
        torque,
        use_series,
        use_metrics,
        metric_names,
        series,
        sigma,
        rate,
        periods,
        window=None,
    ):

        self.names = list(names)
        self.base = base
        self.torque = torque
        self.periods = periods
        self.notes: list[str] = []
        self.target_traj = target if isinstance(target, Trajectory) else None
        self.target_start = self.target_traj.motion_start() if self.target_traj is not None else 0.0
        self.blocks: dict[str, int] = {}
        # Target metrics.
        if isinstance(target, TankSummary):
            self.target_metrics = {
                k: target.quantities[k].value if k in target.quantities else None for k in FIT_METRICS
            }
        else:
            try:
                self.target_metrics = _metric_values(target, None, periods, window)
            except MetricsError as err:
                if use_metrics and not use_series:
                    raise AnalysisError(f"the target's metrics cannot be computed: {err}") from None
                self.target_metrics = {k: None for k in FIT_METRICS}
                self.notes.append(f"target metrics not available: {err}")
        wanted = list(metric_names) if metric_names else [k for k in FIT_METRICS if k != "transient_time"]
        unknown = [k for k in wanted if k not in FIT_METRICS]
        if unknown:
            raise AnalysisError(f"unknown metric(s) {unknown}; known: {', '.join(FIT_METRICS)}")
        self.metric_names = (
            [k for k in wanted if self.target_metrics.get(k) not in (None, 0.0)] if use_metrics else []
        )
        # Target series, aligned at the start of motion, on a uniform grid.
        self.series_names: list[str] = []
        if use_series and self.target_traj is not None:
            tgt = self.target_traj
            lo, hi = (
                (self.target_start, float(tgt.t[-1]))
                if window is None
                else (max(self.target_start, window[0]), min(float(tgt.t[-1]), window[1]))
            )
            self.grid = tgt.resample(rate, lo, hi)
            f = self.target_metrics.get("tail_beat_frequency")
            # Block bootstrap: one block per tail-beat period of the target.
            self.period_of = (
                np.floor((self.grid.t - self.grid.t[0]) * f).astype(int)
                if f
                else np.zeros(len(self.grid), dtype=int)
            )
            self.series_names = [k for k in series if getattr(self.grid, k) is not None]
            self.scales = {}
            for k in self.series_names:
                s = (sigma or {}).get(k)
                if s is None:
                    s = float(np.std(getattr(self.grid, k)))
                if not s > 0:
                    s = 1.0
                self.scales[k] = s
            self.duration = (
                float(duration) if duration is not None else (float(tgt.t[-1]) - self.target_start + 2.0)
            )
        else:
            if use_series and self.target_traj is None:
                self.notes.append("the target is a summary: metric residuals only")
            self.grid = None
            default = float(base["scenario.duration"])
            self.duration = (
                float(duration)
                if duration is not None
                else (default if self.target_traj is None else float(self.target_traj.duration))
            )
        if not self.series_names and not self.metric_names:
            raise AnalysisError("nothing to fit: the target offers no time series and no usable metrics")
        # A summary's figures are cruising figures: its runs follow the settling rule.
        self.settles = self.target_traj is None
        self.settle_frequency = None  # the motor's, from each run
        self.settle_periods = periods
        self.fixed_duration = None if duration is None else float(duration)
        self.search = SearchRuns()
        self.drifts: dict[tuple[float, ...], float | None] = {}
        self.cache: dict[tuple[float, ...], tuple[np.ndarray, Any]] = {}
        self.offset = None  # target time - sim time; fitted when fit_offset is set
        self.nuisance: list[str] = []  # fitted beside the parameters: tail_beat_frequency, time_offset

    def initial_offset(self, x: Sequence[float]) -> float:
        """Target clock minus sim clock, from the starts of motion at the initial values."""
        traj = from_sim_result(self.run(x), with_tail=False)
        return float(self.target_start - traj.motion_start())

    def params_for(self, x: Sequence[float]):
        return self.base.replace({n: float(v) for n, v in zip(self.names, x)})

    def run(self, x: Sequence[float], torque: float | None = None):
        from ucika_ros.model import simulate

        params = self.params_for(x)
        rate = 50.0
        return simulate(
            params, duration=self.duration, torque=self.torque if torque is None else torque, output_rate=rate
        )

    def torque_at(self, frequency: float) -> float:
        from ucika_ros.model import MotorCurve

        return MotorCurve.from_parameters(self.base).torque_for_frequency(float(frequency))

    def evaluate(self, x: Sequence[float]) -> tuple[np.ndarray, dict[str, float | None], dict[str, float]]:
        key = tuple(float(v) for v in x)
        if key in self.cache:
            return self.cache[key]
        n = len(self.names)
        extra = dict(zip(self.nuisance, x[n:]))
        x = x[:n]
        torque = self.torque_at(extra["tail_beat_frequency"]) if "tail_beat_frequency" in extra else None
        if "time_offset" in extra:
            offset = float(extra["time_offset"])
        elif self.offset is not None:
            offset = self.offset
        else:
            offset = self.initial_offset(x) if self.target_traj is not None else 0.0
            self.offset = offset
        if self.settles:
            result, self.drifts[key] = _settled_evaluation(self, lambda: self.run(x, torque))
        else:
            result = self.run(x, torque)
        traj = from_sim_result(result)
        parts: list[np.ndarray] = []
        rmse: dict[str, float] = {}
        blocks: list[np.ndarray] = []
        if self.series_names:
            shifted = traj.shifted(offset)
            for k in self.series_names:
                sim_v = np.interp(self.grid.t, shifted.t, getattr(shifted, k))
                diff = sim_v - getattr(self.grid, k)
                rmse[k] = float(np.sqrt(np.mean(diff**2)))
                parts.append(diff / self.scales[k])
                blocks.append(self.period_of)
                self.blocks[f"series:{k}"] = diff.size
        metrics: dict[str, float | None] = {k: None for k in FIT_METRICS}
        if self.target_traj is not None:
            # Metrics over the same span of time as the target's (in the target's clock), so
            # that the cruising windows are the same part of the run.
            span = traj.shifted(offset if offset is not None else 0.0)
            lo, hi = float(self.target_traj.t[0]), float(self.target_traj.t[-1])
            if span.t[0] <= hi and span.t[-1] >= lo:
                # Half a sample of slack: the same samples as the target's, whatever the sign of
                # a sub-sample clock offset.
                half = 0.5 * span.dt
                traj = span.window(max(lo - half, float(span.t[0])), min(hi + half, float(span.t[-1])))
        # The same frequency estimate as for the target (a known frequency for a summary).
        known = None if self.target_traj is not None else float(np.median(result.frequency))
        try:
            metrics = _metric_values(traj, known, self.periods)
        except MetricsError:
            if self.metric_names:
                raise
        for k in self.metric_names:
            target = self.target_metrics[k]
            value = metrics.get(k)
            parts.append(np.array([0.0 if value is None else (value - target) / abs(target)]))
            blocks.append(np.array([-1]))  # a metric is not resampled by period
            self.blocks[f"metric:{k}"] = 1
        self.block_ids = np.concatenate(blocks)
        out = (np.concatenate(parts), metrics, rmse)
        self.cache[key] = out
        return out


#: Series of the phase-averaged cycles a steady-state fit matches.
STEADY_SERIES = ("forward_speed", "lateral", "yaw", "fin_angle", "tail_lateral")


class _SteadyProblem:
    """Residuals of a steady-state fit: the model's limit cycle against each of the target's cycles.

    The model runs from rest at the target's tail-beat frequency for ``duration`` (default
    the scenario's, at least 30 s, plus the window); its last N periods (N = the target's
    whole periods in its window) are phase-averaged (``cycles.phase_cycles``, phase from the
    fin angle when both have it, else the yaw) and compared with every cycle of the target:
    residual (k, s, phase) = (model mean cycle - target cycle k) / scale_s. Minimising them
    fits the mean cycle; the blocks of the bootstrap are the target's cycles.
    """

    steady = True
    settles = True
    nuisance: list[str] = []

    def __init__(self, target: Trajectory, names, base, duration, torque, series, sigma, periods, window):
        from .cycles import phase_cycles

        self.names = list(names)
        self.base = base
        self.torque = torque
        self.periods = periods
        self.notes: list[str] = []
        self.target_traj = target
        self.offset = None
        self.blocks: dict[str, int] = {}
        try:
            m = compute_metrics(target, periods=periods, window=window, min_periods=2)
        except MetricsError as err:
            raise AnalysisError(f"the target's steady state cannot be measured: {err}") from None
        q = m.quantities()
        self.target_metrics = {k: q.get(k) for k in FIT_METRICS}
        self.target_metrics["transient_time"] = None
        self.frequency = m.tail_beat_frequency
        self.window = (m.cruise_window_start, m.cruise_window_end)
        self.reference = "fin_angle" if target.has_fin else "yaw"
        self.target_cycles = phase_cycles(target, self.frequency, self.window, self.reference)
        self.count = self.target_cycles["cycles"]
        wanted = [k for k in series if k in STEADY_SERIES] + [
            k for k in ("forward_speed", "lateral", "tail_lateral") if k not in series
        ]
        self.series_names = [k for k in dict.fromkeys(wanted) if k in self.target_cycles["series"]]
        self.metric_names: list[str] = []
        self.scales = {}
        for k in self.series_names:
            cyc = self.target_cycles["series"][k]
            given = (sigma or {}).get(k)
            # Forward speed: its mean (the cruise speed) matters, not only its ripple.
            size = float(np.std(cyc["mean"])) if k != "forward_speed" else float(np.abs(cyc["mean"]).mean())
            self.scales[k] = given if given is not None else (size if size > 0 else 1.0)
        self.duration = (
            float(duration)
            if duration is not None
            else (max(float(base["scenario.duration"]), 30.0) + self.count / self.frequency)
        )
        self.settle_frequency = self.frequency
        self.settle_periods = self.count
        self.fixed_duration = None if duration is None else float(duration)
        self.search = SearchRuns()
        self.drifts: dict[tuple[float, ...], float | None] = {}
        self.cache: dict[tuple[float, ...], tuple[np.ndarray, Any, Any]] = {}
        bins = self.target_cycles["phase"].size
        self.block_ids = np.concatenate([np.repeat(np.arange(self.count), bins) for _ in self.series_names])
        self.notes.append(
            f"steady-state fit: the model's limit cycle at {self.frequency:.4g} Hz against the "
            f"target's {self.count} cycles over {self.window[0]:.3g}-{self.window[1]:.3g} s "
            f"(phase from the {self.reference})"
        )

    def params_for(self, x: Sequence[float]):
        return self.base.replace({n: float(v) for n, v in zip(self.names, x)})

    def run(self, x: Sequence[float]):
        from ucika_ros.model import simulate

        return simulate(self.params_for(x), duration=self.duration, torque=self.torque, output_rate=50.0)

    def model_cycles(self, traj: Trajectory):
        from .cycles import phase_cycles

        end = float(traj.t[-1])
        return phase_cycles(traj, self.frequency, (end - self.count / self.frequency, end), self.reference)

    def evaluate(self, x: Sequence[float]):
        key = tuple(float(v) for v in x)
        if key in self.cache:
            return self.cache[key]
        result, self.drifts[key] = _settled_evaluation(self, lambda: self.run(x))
        traj = from_sim_result(result)
        end = float(traj.t[-1])
        window = (end - self.count / self.frequency, end)
        model = self.model_cycles(traj)
        parts, rmse = [], {}
        for k in self.series_names:
            diff = model["series"][k]["mean"][None, :] - self.target_cycles["series"][k]["cycles"]
            rmse[k] = float(np.sqrt(np.mean(diff**2)))
            parts.append((diff / self.scales[k]).ravel())
            self.blocks[f"cycles:{k}"] = diff.size
        try:
            metrics = _metric_values(traj, self.frequency, self.periods, window)
        except MetricsError:
            metrics = {k: None for k in FIT_METRICS}
        metrics["transient_time"] = None
        out = (np.concatenate(parts), metrics, rmse)
        self.cache[key] = out
        return out


#: Parameter groups a fit refuses, and why.
UNFITTABLE = {
    "scenario.": "it sets the experiment, not the robot: the torque comes from the trial's tail-beat frequency "
    "(eq. 22 inverted) or --torque, the duration from the trial",
    "integrator.": "it sets the numerics, not the robot",
}


def _check_fittable(names: Sequence[str]) -> None:
    for name in names:
        for prefix, why in UNFITTABLE.items():
            if name.startswith(prefix):
                raise AnalysisError(f"parameter '{name}' cannot be fitted: {why}")


def block_bootstrap(
    jac: np.ndarray, residuals: np.ndarray, block_ids: np.ndarray, draws: int = 400, seed: int = 0
) -> np.ndarray | None:
    """Standard errors from a linearised residual bootstrap that resamples whole blocks.

    Residuals of one tail-beat period (block) are correlated, those of different periods far
    less: resampling periods with replacement keeps the correlation inside each. For each
    draw, the Gauss-Newton step -(J_b^T J_b)^-1 J_b^T r_b of the resampled rows is the
    parameter error it implies; the standard deviation of the steps over the draws is the
    standard error. Rows with a negative block id (metrics) are kept in every draw.
    Returns None with fewer than 3 blocks.
    """
    ids = np.unique(block_ids[block_ids >= 0])
    if ids.size < 3:
        return None
    rng = np.random.default_rng(seed)
    fixed = np.flatnonzero(block_ids < 0)
    members = [np.flatnonzero(block_ids == b) for b in ids]
    steps = []
    for _ in range(draws):
        pick = rng.integers(0, ids.size, ids.size)
        rows = np.concatenate([fixed] + [members[i] for i in pick])
        step, *_ = np.linalg.lstsq(jac[rows], -residuals[rows], rcond=None)
        steps.append(step)
    return np.std(np.array(steps), axis=0, ddof=1)


def _check_target(target, base, periods, window, body_length, accept) -> None:
    """The plausibility checks of ``ucika compare`` on the target (unit mistakes stop the fit)."""
    from .plausibility import body_length as length_of
    from .plausibility import check_plausible

    length = body_length or length_of(base)
    if isinstance(target, TankSummary):
        values = target.values()
    else:
        try:
            values = compute_metrics(target, periods=periods, window=window, min_periods=2).quantities()
        except MetricsError:
            return
    check_plausible(
        values,
        length,
        getattr(target, "source", "") or "the target",
        accept=accept,
        reading=getattr(target, "meta", None),
    )


def _torque_for(target, base, torque, periods, window) -> tuple[float, str, float | None]:
    """The torque of the model runs: given, or from the target's tail-beat frequency (eq. 22 inverted)."""
    from ucika_ros.model import MotorCurve

    curve = MotorCurve.from_parameters(base)
    freq = None
    if isinstance(target, TankSummary):
        meas = target.quantities.get("tail_beat_frequency")
        freq = None if meas is None else meas.value
    elif isinstance(target, Trajectory):
        try:
            freq = compute_metrics(target, periods=periods, window=window, min_periods=2).tail_beat_frequency
        except MetricsError:
            freq = None
    if torque is not None:
        f_run = curve.frequency(float(torque))
        note = f"torque {float(torque):.5g} N m given (eq. 22: {f_run:.4g} Hz)"
        if freq and abs(f_run - freq) > 0.05 * freq:
            note += f"; the target beats at {freq:.4g} Hz"
        return float(torque), note, freq
    if freq is None:
        t = float(base["scenario.torque"])
        return (
            t,
            (
                f"the target gives no tail-beat frequency: the model runs at scenario.torque = {t:.5g} N m "
                f"({curve.frequency(t):.4g} Hz)"
            ),
            None,
        )
    try:
        t = curve.torque_for_frequency(freq)
    except ValueError as err:
        raise AnalysisError(
            f"the target's tail-beat frequency cannot be driven by the model's motor (eq. 22): "
            f"{err}; give --torque"
        ) from None
    return (
        t,
        f"the model runs at the target's tail-beat frequency {freq:.4g} Hz: torque {t:.5g} N m (eq. 22)",
        freq,
    )


def _check_sensitive(problem, names, start, r0, bnds) -> None:
    """Refuse a parameter the residuals do not depend on (it cannot be fitted from this target)."""
    x = np.array(start, float)
    for i, name in enumerate(names):
        lo, hi = bnds[i]
        step = 0.05 * max(abs(x[i]), 1e-3)
        probe = x.copy()
        probe[i] = x[i] + step if x[i] + step <= hi else x[i] - step
        if not lo <= probe[i] <= hi:
            continue
        r1 = problem.evaluate(probe)[0]
        if r1.size == r0.size and np.array_equal(r1, r0):
            raise AnalysisError(
                f"parameter '{name}' cannot be fitted from this target: changing it by 5 % "
                "changes none of the residuals (the model's output does not depend on it here)"
            )


#: Rounds of "fit, then settle the solution and fit again" before a fit is refused.
SETTLE_ROUNDS = 3


def _pct(drift: float | None) -> str:
    return "-" if drift is None else f"{100 * drift:+.3f} %"


def _settle(problem, x, duration: float | None, what: str) -> None:
    """Make ``problem``'s runs long enough for the limit cycle at ``x`` (the settling rule of
    :mod:`.steady`): from its current length, doubled up to 480 s; a given ``duration`` is
    kept and refused when not settled (the message names --duration)."""
    from ucika_ros.model import simulate

    from .steady import MAX_MODEL_DURATION, NotSettledError, is_settled, run_drift, unsettled_message

    params = problem.params_for(x[: len(problem.names)])
    length = float(duration) if duration is not None else float(problem.duration)
    while True:
        result = simulate(params, duration=length, torque=float(problem.torque), output_rate=50.0)
        drift = run_drift(result, problem.settle_frequency, problem.settle_periods)
        if is_settled(drift):
            break
        if duration is not None or length >= MAX_MODEL_DURATION:
            raise NotSettledError(
                unsettled_message(what, length, drift, problem.settle_periods, duration is not None)
            )
        length = min(2.0 * length, MAX_MODEL_DURATION)
    if length != problem.duration:
        problem.duration = length
        problem.cache.clear()
        problem.drifts.clear()


def _reweight(problem, x, sigma) -> bool:
    """Weight each series of ``problem`` by its own residual RMS at ``x`` (the maximum-likelihood
    weighting when each series has its own white noise), except those ``sigma`` gives; True
    (and the cache cleared) when a weight changed."""
    _, _, rmse = problem.evaluate(x)
    changed = False
    for k in problem.series_names:
        if sigma and k in sigma:
            continue
        new = max(rmse.get(k, 0.0), 1e-6 * problem.scales[k])
        changed = changed or not math.isclose(new, problem.scales[k])
        problem.scales[k] = new
    if changed:
        problem.cache.clear()
    return changed


def _solve(problem, x0, lower, upper, scale, diff_step, max_nfev, verbose, reweight, sigma):
    """least_squares from ``x0``, then a second pass reweighted by each series' residual RMS."""
    from scipy.optimize import least_squares

    sol = least_squares(
        lambda x: problem.evaluate(x)[0],
        x0,
        bounds=(lower, upper),
        x_scale=scale,
        diff_step=diff_step,
        max_nfev=max_nfev,
        verbose=verbose,
        method="trf",
    )
    nfev = int(sol.nfev)
    if reweight and len(problem.series_names) + len(problem.metric_names) > 1:
        # Second pass: weight each block by its own residual level (unknown noise per series),
        # the maximum-likelihood weighting when each series has its own white noise.
        if _reweight(problem, sol.x, sigma):
            sol = least_squares(
                lambda x: problem.evaluate(x)[0],
                sol.x,
                bounds=(lower, upper),
                x_scale=scale,
                diff_step=diff_step,
                max_nfev=max_nfev,
                verbose=verbose,
                method="trf",
            )
            nfev += int(sol.nfev)
            weights = {k: problem.scales[k] for k in problem.series_names}
            note = "series weighted by their residual RMS after a first pass: " + ", ".join(
                f"{k} {v:.3g}" for k, v in weights.items()
            )
            problem.notes = [n for n in problem.notes if not n.startswith("series weighted")] + [note]
    return sol, nfev


def _uncertainty(names, sol, lower, upper, r1, ids, bootstrap: int, blocks: str) -> dict[str, Any]:
    """Standard errors of a least-squares solution ``sol`` with residuals ``r1``.

    A parameter that ends at a bound has no two-sided interval there (the optimum may lie
    beyond it): it is reported as at the bound, with no error, and the others' errors are
    those with it held. The others: the iid inv(J^T J) s^2 and, with block ``ids`` (one per
    residual, -1 for rows kept in every draw), a block bootstrap over ``blocks``; ``stderr`` is
    the larger. Returns at_bound, stderr, iid, bootstrap, covariance, correlation, notes."""
    n = len(names)
    jac_all = np.asarray(sol.jac, float)
    at_bound: dict[str, str] = {}
    for name, v, lo, hi in zip(names, sol.x, lower, upper):
        if np.isclose(v, lo, rtol=1e-6, atol=1e-12):
            at_bound[name] = "lower"
        elif np.isclose(v, hi, rtol=1e-6, atol=1e-12):
            at_bound[name] = "upper"
    free = np.array([i for i, name in enumerate(names) if name not in at_bound], dtype=int)
    jac = jac_all[:, free]
    dof = r1.size - free.size
    notes: list[str] = []
    stderr: list[float | None] = [None] * n
    cov = corr = None
    if free.size and dof > 0:
        s2 = float(r1 @ r1) / dof
        jtj = jac.T @ jac
        try:
            cond = np.linalg.cond(jtj)
            inv = np.linalg.inv(jtj) if cond < 1e14 else np.linalg.pinv(jtj)
            if cond >= 1e14:
                notes.append("J^T J is (nearly) singular: a parameter is not identifiable from this data")
        except np.linalg.LinAlgError:
            inv = np.linalg.pinv(jtj)
            notes.append("J^T J is singular: a parameter is not identifiable from this data")
        c = inv * s2
        d = np.sqrt(np.clip(np.diag(c), 0.0, None))
        full = np.full((n, n), np.nan)
        full[np.ix_(free, free)] = c
        cfull = np.full_like(full, np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            cfull[np.ix_(free, free)] = c / np.outer(d, d)
        cov, corr = full.tolist(), cfull.tolist()
        for k, i in enumerate(free):
            stderr[i] = float(d[k])
    elif free.size:
        notes.append("as many residuals as parameters: no degrees of freedom, no standard errors")
    iid = list(stderr)
    boot_out: list[float | None] | None = None
    if bootstrap and ids is not None and free.size and dof > 0:
        boot = block_bootstrap(jac, r1, ids, draws=bootstrap)
        if boot is not None:
            boot_out = [None] * n
            for k, i in enumerate(free):
                boot_out[i] = float(boot[k])
                stderr[i] = max(stderr[i] or 0.0, float(boot[k]))
            notes.append(
                f"standard errors: the larger of the iid estimate and a block bootstrap over "
                f"{int(np.unique(ids[ids >= 0]).size)} {blocks} ({bootstrap} draws), which keeps the "
                "correlation of the residuals inside each block"
            )
    for name, side in at_bound.items():
        i = names.index(name)
        bound = lower[i] if side == "lower" else upper[i]
        notes.append(
            f"{name} stops at its {side} bound {bound:.6g}: no interval (the data may want a value "
            f"{'below' if side == 'lower' else 'above'} it; widen --bounds {name}=LO:HI if the model allows)"
        )
    return {
        "at_bound": at_bound,
        "stderr": stderr,
        "iid": iid,
        "bootstrap": boot_out,
        "covariance": cov,
        "correlation": corr,
        "notes": notes,
    }


def fit_parameters(
    target: Any,
    names: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | str | None = None,
    base_params=None,
    duration: float | None = None,
    torque: float | None = None,
    use: Sequence[str] = ("series", "metrics"),
    metrics: Sequence[str] | None = None,
    series: Sequence[str] = _SERIES,
    sigma: Mapping[str, float] | None = None,
    rate: float = 10.0,
    periods: float = 5,
    x0: Mapping[str, float] | None = None,
    diff_step: float = 1e-3,
    max_nfev: int = 60,
    verbose: int = 0,
    fit_offset: bool = True,
    reweight: bool = True,
    window: tuple[float, float] | None = None,
    steady: bool | None = None,
    tank_options: Mapping[str, Any] | None = None,
    bootstrap: int = 400,
    accept_implausible: bool = False,
    body_length: float | None = None,
) -> FitResult:
    """Fit ``names`` to ``target`` (a Trajectory, SimResult, bag/CSV path or summary YAML).

    The model runs at the target's tail-beat frequency (the torque from eq. 22 inverted)
    unless ``torque`` is given. ``window`` (target clock) limits the part of the target
    matched. ``steady`` (default: when the target starts mid-swim) fits the model's limit
    cycle to the target's cycles (:class:`_SteadyProblem`) instead of a from-rest run to the
    time series. Standard errors: ``stderr`` is the larger of the iid one (inv(J^T J) s^2)
    and a block bootstrap over tail-beat periods (``bootstrap`` draws; both in the result).
    """
    from ucika_ros.model.parameters import Parameters, load_parameters

    from .compare import load_record

    if not names:
        raise AnalysisError("give at least one parameter to fit")
    if len(set(names)) != len(names):
        raise AnalysisError("a parameter is named twice")
    base = base_params if base_params is not None else load_parameters()
    if not isinstance(base, Parameters):
        base = Parameters(dict(base))
    _check_fittable(names)
    target = load_record(target, "tank", **dict(tank_options or {}))
    given = parse_bounds(bounds)
    extra = set(given) - set(names)
    if extra:
        raise AnalysisError(f"bounds given for {sorted(extra)}, which are not being fitted")
    bnds = [given.get(n) or default_bounds(base, n) for n in names]
    start = np.array([float((x0 or {}).get(n, base[n])) for n in names])
    for i, (n, (lo, hi)) in enumerate(zip(names, bnds)):
        if not lo <= start[i] <= hi:
            start[i] = min(max(start[i], lo), hi)
    _check_target(target, base, periods, window, body_length, accept_implausible)
    torque_given = torque
    torque, freq_note, target_frequency = _torque_for(target, base, torque, periods, window)
    is_steady = steady
    if isinstance(target, Trajectory) and is_steady is None:
        try:
            is_steady = compute_metrics(target, periods=periods, window=window, min_periods=2).starts_mid_swim
        except MetricsError:
            is_steady = False
    if is_steady and isinstance(target, Trajectory):
        if "series" not in use:
            raise AnalysisError("a steady-state fit matches the target's cycles: --use series (or both)")
        problem = _SteadyProblem(target, names, base, duration, torque, series, sigma, periods, window)
    else:
        if is_steady:
            raise AnalysisError("a steady-state fit needs a time series as target, not a summary")
        problem = _Problem(
            target,
            names,
            base,
            duration,
            torque,
            "series" in use,
            "metrics" in use,
            metrics,
            series,
            sigma,
            rate,
            periods,
            window,
        )
    problem.notes.insert(0, freq_note)
    if (
        torque_given is None
        and target_frequency
        and not problem.series_names
        and "tail_beat_frequency" in problem.metric_names
        and not any(n.startswith("motor.") for n in names)
    ):
        # The runs beat at the target's frequency by construction (eq. 22 inverted): a residual
        # of it is zero whatever the parameters, and would only shrink s^2 (a +-6e-8 error on
        # drag.cx from one cruise speed).
        problem.metric_names.remove("tail_beat_frequency")
        problem.notes.append(
            "tail_beat_frequency is not a residual: the model runs at it (the torque from eq. 22 "
            "inverted), so it says nothing of the parameters"
        )
    fitted_names = list(names)
    if problem.target_traj is not None and not problem.steady:
        problem.offset = problem.initial_offset(start)
    if problem.series_names and not problem.steady:
        if target_frequency and torque_given is None:
            # The frequency measured on a from-rest record is off by a fraction of a percent
            # (the transient is not a sinusoid), which a time-series fit would pay for in the
            # parameters: it is fitted too, as a nuisance parameter started from the estimate.
            problem.nuisance.append("tail_beat_frequency")
            fitted_names.append("tail_beat_frequency")
            start = np.append(start, target_frequency)
            top = 0.999 * float(base["motor.curve_intercept"])
            bnds = bnds + [(0.95 * target_frequency, min(1.05 * target_frequency, top))]
        if fit_offset:
            # The clocks' offset (target time at the sim's t = 0) is a nuisance parameter: a
            # start-of-motion alignment would move with the parameters being fitted.
            problem.nuisance.append("time_offset")
            fitted_names.append("time_offset")
            start = np.append(start, problem.offset)
            bnds = bnds + [(problem.offset - 1.0, problem.offset + 1.0)]
    if not problem.series_names and len(problem.metric_names) < len(fitted_names):
        n_res = len(problem.metric_names)  # known before any run: one residual per metric
    else:
        r0, m_before, rmse_before = problem.evaluate(start)
        n_res = r0.size
    if n_res < len(fitted_names):
        raise AnalysisError(
            f"{n_res} residual(s) cannot determine {len(names)} parameters; "
            "fit fewer parameters or give a time series"
        )
    _check_sensitive(problem, names, start, r0, bnds)
    if problem.settles:
        _settle(problem, start, duration, "the model at the starting values")
    lower = np.array([b[0] for b in bnds])
    upper = np.array([b[1] for b in bnds])
    scale = np.maximum(np.abs(start), 1e-12)
    for i, name in enumerate(fitted_names):
        if name == "time_offset":
            scale[i] = 0.1
        elif name == "tail_beat_frequency" and i >= len(names):
            scale[i] = 0.01 * start[i]
    x_from = start
    nfev = 0
    from .steady import NotSettledError, is_settled, unsettled_message

    for _round in range(SETTLE_ROUNDS):
        length = problem.duration
        sol, used = _solve(
            problem, x_from, lower, upper, scale, diff_step, max_nfev, verbose, reweight, sigma
        )
        nfev += used
        problem.evaluate(sol.x)
        if not problem.settles:
            break
        if not is_settled(problem.drifts.get(tuple(float(v) for v in sol.x))):
            # The solution runs longer to its limit cycle than the start: settle it, fit again
            # from there with the longer runs (the start's "before" column too).
            _settle(problem, sol.x, duration, "the model at the fitted values")
        elif problem.duration == length:
            break  # every run of this solve settled at one length
        # Runs were lengthened during the solve: solve again from there, all at the new length.
        x_from = sol.x
    else:
        problem.evaluate(sol.x)
        if not is_settled(problem.drifts.get(tuple(float(v) for v in sol.x))):
            raise NotSettledError(
                unsettled_message(
                    "the model at the fitted values",
                    problem.duration,
                    problem.drifts.get(tuple(float(v) for v in sol.x)),
                    problem.settle_periods,
                    duration is not None,
                )
            )
    r0, m_before, rmse_before = problem.evaluate(start)
    if problem.settles:
        problem.notes.append(
            f"settling rule: the runs last {problem.duration:g} s, on the limit cycle at the start "
            f"and at the solution (speed drift {_pct(problem.drifts.get(tuple(float(v) for v in start)))} "
            f"and {_pct(problem.drifts.get(tuple(float(v) for v in sol.x)))} over the last "
            f"{problem.settle_periods:g} periods, limit 0.2 %); search: {problem.search.summary()}"
        )
    r1, m_after, rmse_after = problem.evaluate(sol.x)
    ids = getattr(problem, "block_ids", None)
    unc = _uncertainty(
        fitted_names,
        sol,
        lower,
        upper,
        r1,
        ids if ids is not None and ids.size == r1.size else None,
        bootstrap,
        "tail-beat periods",
    )
    at_bound, stderr, stderr_iid, stderr_boot = unc["at_bound"], unc["stderr"], unc["iid"], unc["bootstrap"]
    cov, corr = unc["covariance"], unc["correlation"]
    notes = list(problem.notes) + unc["notes"]
    if "tail_beat_frequency" in problem.nuisance:
        target_frequency = float(sol.x[len(names) + problem.nuisance.index("tail_beat_frequency")])
        problem.torque = problem.torque_at(target_frequency)
    # The written set runs as the fit did: `ucika simulate --params fitted.yaml` reproduces it.
    fitted = problem.params_for(sol.x[: len(names)]).replace(
        {"scenario.torque": float(problem.torque), "scenario.duration": float(problem.duration)}
    )
    return FitResult(
        names=fitted_names,
        initial=start.tolist(),
        values=[float(v) for v in sol.x],
        stderr=stderr,
        covariance=cov,
        correlation=corr,
        bounds=[(float(a), float(b)) for a, b in bnds],
        params=fitted,
        cost_before=0.5 * float(r0 @ r0),
        cost_after=0.5 * float(r1 @ r1),
        n_residuals=n_res,
        residual_blocks=dict(problem.blocks),
        metrics_target=problem.target_metrics,
        metrics_before=m_before,
        metrics_after=m_after,
        rmse_before=rmse_before,
        rmse_after=rmse_after,
        success=bool(sol.success),
        message=str(sol.message),
        nfev=nfev,
        notes=notes,
        base_params=base,
        duration=problem.duration,
        torque=float(problem.torque),
        stderr_iid=stderr_iid,
        stderr_bootstrap=stderr_boot,
        steady=bool(problem.steady),
        at_bound=at_bound,
        settled=bool(problem.settles),
        settle_periods=float(problem.settle_periods) if problem.settles else None,
        drift_after=problem.drifts.get(tuple(float(v) for v in sol.x)) if problem.settles else None,
        frequency=target_frequency,
        window=list(getattr(problem, "window", window) or []) or None,
        reading=_reading_settings(target) if isinstance(target, Trajectory) else {"format": "summary"},
        search=dataclasses.asdict(problem.search) if problem.settles else None,
    )


def write_fit_outputs(fit: FitResult, out: str | Path, source: str = "") -> list[Path]:
    """The fitted params YAML (loadable by fish_sim) and, beside it, ``<stem>.fit.json``/``.fit.md``."""
    import json

    from ucika_ros.model.parameters import dump_parameters

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ["UC-Ika 1 parameters fitted by `ucika fit` (least squares, ucika_ros.analysis.fit)"]
    if source:
        header.append(f"target: {source}")
    for n, v, e in zip(fit.names, fit.values, fit.stderr):
        if n in fit.at_bound:
            header.append(f"{n} = {v:.6g} (at its {fit.at_bound[n]} bound: no interval)")
        else:
            header.append(f"{n} = {v:.6g}" + ("" if e is None else f" +- {e:.3g} (1 sigma)"))
    header.append(f"cost {fit.cost_before:.4g} -> {fit.cost_after:.4g}; {fit.message}")
    freq = f"the target's tail-beat frequency {fit.frequency:.4g} Hz" if fit.frequency else "the torque used"
    header.append(
        f"scenario.torque = {fit.torque:.6g} N m ({freq}), scenario.duration = {fit.duration:.6g} s: "
        "the run of the fit"
    )
    if fit.settled:
        header.append(
            f"fitted at the limit cycle: the last {fit.settle_periods:g} periods of a {fit.duration:g} s run "
            f"(speed drift {_pct(fit.drift_after)} there; settled: within 0.2 %)"
        )
        if fit.search:
            search = SearchRuns(**{k: fit.search[k] for k in ("runs", "lengthened")})
            search.unsettled = [tuple(u) for u in fit.search.get("unsettled", ())]
            header.append(f"search: {search.summary()}")
    else:
        header.append("fitted to a run from rest over the target's span (a transient, not a limit cycle)")
    dump_parameters(fit.params, out, header="\n".join(header))
    stem = out.with_suffix("")
    js = Path(f"{stem}.fit.json")
    js.write_text(json.dumps(json_safe(fit.to_dict()), indent=2) + "\n")
    md = Path(f"{stem}.fit.md")
    lines = [
        "# Parameter fit",
        "",
        f"target: {source or '-'}",
        "",
        "```",
        fit.table(),
        "```",
        "",
        f"cost (0.5 sum r^2): {fit.cost_before:.5g} before, {fit.cost_after:.5g} after "
        f"({fit.n_residuals} residuals, {fit.nfev} model runs); {fit.message}",
        "",
        "| metric | target | before | after |",
        "| --- | --- | --- | --- |",
    ]
    for k in FIT_METRICS:
        vals = [fit.metrics_target.get(k), fit.metrics_before.get(k), fit.metrics_after.get(k)]
        if all(v is None for v in vals):
            continue
        lines.append(f"| {k} | " + " | ".join("-" if v is None else f"{v:.5g}" for v in vals) + " |")
    if fit.rmse_before:
        lines += ["", "| series RMSE | before | after |", "| --- | --- | --- |"]
        for k in fit.rmse_before:
            lines.append(f"| {k} | {fit.rmse_before[k]:.5g} | {fit.rmse_after[k]:.5g} |")
    if fit.notes:
        lines += ["", "Notes:", ""] + [f"- {n}" for n in fit.notes]
    md.write_text("\n".join(lines) + "\n")
    return [out, js, md]


def write_fit_comparisons(
    fit: FitResult,
    target: Any,
    outdir: str | Path,
    tolerances: str | None = None,
    tank_options: Mapping[str, Any] | None = None,
    accept_implausible: bool = False,
) -> dict[str, Any]:
    """``ucika compare`` reports of the model before (``outdir/before``) and after the fit."""
    from ucika_ros.model import simulate

    from .compare import compare, write_report

    outdir = Path(outdir)
    out = {}
    for label, params in (("before", fit.base_params), ("after", fit.params)):
        result = simulate(params, duration=fit.duration, torque=fit.torque, output_rate=50.0)
        comp = compare(
            result,
            target,
            tolerances=tolerances,
            tank_options=tank_options,
            accept_implausible=accept_implausible,
        )
        write_report(comp, outdir / label)
        out[label] = comp
    return out


# --------------------------------------------------------------------------- joint fit of a batch
@dataclass
class BatchFitResult:
    """One parameter set fitted to many trials, each run at its own tail-beat frequency."""

    names: list[str]
    initial: list[float]
    values: list[float]
    stderr: list[float | None]
    stderr_iid: list[float | None]
    stderr_bootstrap: list[float | None] | None
    covariance: list[list[float]] | None
    correlation: list[list[float]] | None
    bounds: list[tuple[float, float]]
    at_bound: dict[str, str]
    params: Any
    trials: list[dict[str, Any]]  # per trial: file, frequency, torque, duration, drift, cost, rmse, metrics
    cost_before: float
    cost_after: float
    n_residuals: int
    success: bool
    message: str
    nfev: int
    notes: list[str] = field(default_factory=list)

    def table(self) -> str:
        fmt = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
        lines = [f"{'parameter':<24} {'initial':>11} {'fitted':>11} {'std. error':>11}"]
        for n, a, b, e in zip(self.names, self.initial, self.values, self.stderr):
            err = _error_cell(self, n, e)
            lines.append(f"{n:<24} {a:>11.6g} {b:>11.6g} {err:>11}")
        lines += ["", f"{'trial':<28} {'f [Hz]':>7} {'U trial':>9} {'U model':>9} {'cost':>9} {'run [s]':>8}"]
        for t in self.trials:
            lines.append(
                f"{t['file']:<28} {t['frequency']:>7.4g} {fmt(t['target'].get('cruise_speed')):>9} "
                f"{fmt(t['after'].get('cruise_speed')):>9} {t['cost']:>9.4g} {t['duration']:>8.4g}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return _fit_dict(self) | {"trials": self.trials}


class _JointProblem:
    """The steady-state problems of several trials side by side: one parameter vector."""

    def __init__(self, problems: list[_SteadyProblem], labels: list[str]):
        self.problems = problems
        self.labels = labels
        self.names = problems[0].names

    def evaluate(self, x):
        parts, ids, offset = [], [], 0
        for p in self.problems:
            r, _, _ = p.evaluate(x)
            parts.append(r)
            ids.append(np.where(p.block_ids >= 0, p.block_ids + offset, -1))
            offset += int(p.count)
        self.block_ids = np.concatenate(ids)
        return np.concatenate(parts)


def fit_batch(
    targets: Sequence[Any],
    names: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | str | None = None,
    base_params=None,
    duration: float | None = None,
    periods: float = 5,
    series: Sequence[str] = _SERIES,
    sigma: Mapping[str, float] | None = None,
    x0: Mapping[str, float] | None = None,
    diff_step: float = 1e-3,
    max_nfev: int = 60,
    reweight: bool = True,
    tank_options: Mapping[str, Any] | None = None,
    bootstrap: int = 400,
    accept_implausible: bool = False,
    body_length: float | None = None,
    labels: Sequence[str] | None = None,
) -> BatchFitResult:
    """Fit ``names`` to several mid-swim trials at once, each trial's model run at its own
    tail-beat frequency (eq. 22 inverted) to its limit cycle (the settling rule).

    The residuals are each trial's steady-state residuals (:class:`_SteadyProblem`: the
    model's mean cycle against every cycle of the trial) side by side; one parameter vector
    minimises them all. Covariance: inv(J^T J) s^2 over all residuals, and a block bootstrap
    whose blocks are the (trial, tail-beat cycle) pairs; ``stderr`` is the larger. Each
    trial's cost, series RMSE and metrics (before, after) are reported.
    """
    from scipy.optimize import least_squares

    from ucika_ros.model.parameters import Parameters, load_parameters

    from .compare import load_record
    from .steady import NotSettledError, is_settled

    if len(targets) < 2:
        raise AnalysisError("a joint fit needs at least two trials (one trial: ucika fit FILE)")
    if not names or len(set(names)) != len(names):
        raise AnalysisError("give each parameter to fit once")
    base = base_params if base_params is not None else load_parameters()
    if not isinstance(base, Parameters):
        base = Parameters(dict(base))
    _check_fittable(names)
    given = parse_bounds(bounds)
    bnds = [given.get(n) or default_bounds(base, n) for n in names]
    start = np.array([float((x0 or {}).get(n, base[n])) for n in names])
    start = np.clip(start, [b[0] for b in bnds], [b[1] for b in bnds])
    problems, labels_out = [], []
    for k, target in enumerate(targets):
        label = (labels[k] if labels else None) or (
            Path(target).name if isinstance(target, (str, Path)) else f"trial {k + 1}"
        )
        record = load_record(target, "tank", **dict(tank_options or {}))
        if not isinstance(record, Trajectory):
            raise AnalysisError(f"{label}: a joint fit matches time series (mid-swim clips), not a summary")
        _check_target(record, base, periods, None, body_length, accept_implausible)
        torque, _, _ = _torque_for(record, base, None, periods, None)
        problem = _SteadyProblem(record, names, base, duration, torque, series, sigma, periods, None)
        problems.append(problem)
        labels_out.append(label)
    joint = _JointProblem(problems, labels_out)
    for p, label in zip(problems, labels_out):
        _settle(p, start, duration, f"the model at {p.frequency:.4g} Hz ({label})")
    r0 = joint.evaluate(start)
    if r0.size <= len(names):
        raise AnalysisError("too few residuals for the parameters")
    lower = np.array([b[0] for b in bnds])
    upper = np.array([b[1] for b in bnds])
    scale = np.maximum(np.abs(start), 1e-12)

    def solve(x0):
        return least_squares(
            joint.evaluate,
            x0,
            bounds=(lower, upper),
            x_scale=scale,
            diff_step=diff_step,
            max_nfev=max_nfev,
            method="trf",
        )

    x_from, nfev = start, 0
    for _round in range(SETTLE_ROUNDS):
        lengths = [p.duration for p in problems]
        sol = solve(x_from)
        nfev += int(sol.nfev)
        if reweight:
            # Second pass: each trial's series weighted by its own residual RMS.
            changed = [_reweight(p, sol.x, sigma) for p in problems]
            if any(changed):
                sol = solve(sol.x)
                nfev += int(sol.nfev)
        key = tuple(float(v) for v in sol.x)
        joint.evaluate(sol.x)
        loose = [(p, lab) for p, lab in zip(problems, labels_out) if not is_settled(p.drifts.get(key))]
        if not loose and lengths == [p.duration for p in problems]:
            break  # every run of this solve settled at one length per trial
        for p, lab in loose:
            _settle(p, sol.x, duration, f"the fitted model at {p.frequency:.4g} Hz ({lab})")
        x_from = sol.x  # runs were lengthened: solve again from here, at the new lengths
    else:
        joint.evaluate(sol.x)
        key = tuple(float(v) for v in sol.x)
        loose = [lab for p, lab in zip(problems, labels_out) if not is_settled(p.drifts.get(key))]
        if loose:
            raise NotSettledError(
                f"the fitted model's runs of {', '.join(loose)} are not on their limit cycles after "
                f"{SETTLE_ROUNDS} rounds of settling; give --duration S above "
                f"{max(p.duration for p in problems):g} s"
            )
    r0 = joint.evaluate(start)
    trials_before = [p.evaluate(start) for p in problems]
    r1 = joint.evaluate(sol.x)
    unc = _uncertainty(names, sol, lower, upper, r1, joint.block_ids, bootstrap, "(trial, cycle) blocks")
    at_bound, stderr, iid, boot_out = unc["at_bound"], unc["stderr"], unc["iid"], unc["bootstrap"]
    cov, corr, notes = unc["covariance"], unc["correlation"], unc["notes"]
    trials = []
    key = tuple(float(v) for v in sol.x)
    for p, label, before in zip(problems, labels_out, trials_before):
        r, m_after, rmse = p.evaluate(sol.x)
        trials.append(
            {
                "file": label,
                "frequency": float(p.frequency),
                "torque": float(p.torque),
                "duration": float(p.duration),
                "speed_drift": p.drifts.get(key),
                "search": dataclasses.asdict(p.search),
                "cycles": int(p.count),
                "cost": 0.5 * float(r @ r),
                "cost_before": 0.5 * float(before[0] @ before[0]),
                "rmse": rmse,
                "target": {k: v for k, v in p.target_metrics.items() if v is not None},
                "before": {k: v for k, v in before[1].items() if v is not None},
                "after": {k: v for k, v in m_after.items() if v is not None},
            }
        )
    notes.append(
        f"joint steady-state fit of {len(problems)} trials at "
        + ", ".join(f"{p.frequency:.3g}" for p in problems)
        + " Hz, each model run to its limit cycle ("
        + "; ".join(f"{lab}: {p.search.summary()}" for p, lab in zip(problems, labels_out))
        + ")"
    )
    fitted = base.replace({n: float(v) for n, v in zip(names, sol.x)})
    return BatchFitResult(
        names=list(names),
        initial=start.tolist(),
        values=[float(v) for v in sol.x],
        stderr=stderr,
        stderr_iid=iid,
        stderr_bootstrap=boot_out,
        covariance=cov,
        correlation=corr,
        bounds=[(float(a), float(b)) for a, b in bnds],
        at_bound=at_bound,
        params=fitted,
        trials=trials,
        cost_before=0.5 * float(r0 @ r0),
        cost_after=0.5 * float(r1 @ r1),
        n_residuals=int(r1.size),
        success=bool(sol.success),
        message=str(sol.message),
        nfev=nfev,
        notes=notes,
    )


def write_batch_fit_outputs(fit: BatchFitResult, out: str | Path) -> list[Path]:
    """The fitted params YAML and, beside it, ``<stem>.fit.json`` and ``<stem>.fit.md``."""
    import json

    from ucika_ros.model.parameters import dump_parameters

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ["UC-Ika 1 parameters fitted jointly to several tank trials by `ucika fit` (least squares)"]
    for n, v, e in zip(fit.names, fit.values, fit.stderr):
        if n in fit.at_bound:
            header.append(f"{n} = {v:.6g} (at its {fit.at_bound[n]} bound: no interval)")
        else:
            header.append(f"{n} = {v:.6g}" + ("" if e is None else f" +- {e:.3g} (1 sigma)"))
    header.append(
        "fitted at the limit cycle of each trial's frequency: "
        + ", ".join(f"{t['file']} {t['frequency']:.4g} Hz ({t['duration']:g} s run)" for t in fit.trials)
    )
    dump_parameters(fit.params, out, header="\n".join(header))
    stem = out.with_suffix("")
    js = Path(f"{stem}.fit.json")
    js.write_text(json.dumps(json_safe(fit.to_dict()), indent=2) + "\n")
    md = Path(f"{stem}.fit.md")
    md.write_text(
        "\n".join(
            ["# Joint parameter fit", "", "```", fit.table(), "```", ""]
            + (["Notes:", ""] + [f"- {n}" for n in fit.notes] if fit.notes else [])
        )
        + "\n"
    )
    return [out, js, md]
