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

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .compare import json_safe, split_assignments
from .errors import AnalysisError, MetricsError
from .metrics import compute_metrics
from .tank import TankSummary
from .trajectory import Trajectory, from_sim_result

__all__ = ["FitResult", "fit_parameters", "parse_bounds", "default_bounds", "write_fit_outputs",
           "write_fit_comparisons", "FIT_METRICS"]

#: Metrics a fit may match (those a summary can give and a run can compute).
FIT_METRICS = ("cruise_speed", "tail_beat_frequency", "lateral_amplitude", "yaw_amplitude",
               "fin_amplitude", "tail_amplitude", "strouhal", "transient_time")
_SERIES = ("x", "y", "yaw", "fin_angle")


@dataclass
class FitResult:
    names: list[str]
    initial: list[float]
    values: list[float]
    stderr: list[float | None]
    covariance: list[list[float]] | None
    correlation: list[list[float]] | None
    bounds: list[tuple[float, float]]
    params: Any                       # the fitted Parameters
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
    base_params: Any = None           # the starting Parameters
    duration: float = 0.0             # model run length used [s]
    torque: float = 0.0               # motor torque used [N m]

    def table(self) -> str:
        lines = [f"{'parameter':<24} {'initial':>12} {'fitted':>12} {'std. error':>12}"]
        for name, a, b, e in zip(self.names, self.initial, self.values, self.stderr):
            err = "-" if e is None else f"{e:.4g}"
            lines.append(f"{name:<24} {a:>12.6g} {b:>12.6g} {err:>12}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": {n: {"initial": a, "value": b, "stderr": e, "bounds": list(bd)}
                           for n, a, b, e, bd in zip(self.names, self.initial, self.values, self.stderr,
                                                     self.bounds)},
            "covariance": self.covariance, "correlation": self.correlation,
            "cost_before": self.cost_before, "cost_after": self.cost_after,
            "n_residuals": self.n_residuals, "residual_blocks": self.residual_blocks,
            "metrics": {"target": self.metrics_target, "before": self.metrics_before,
                        "after": self.metrics_after},
            "rmse": {"before": self.rmse_before, "after": self.rmse_after},
            "success": self.success, "message": self.message, "nfev": self.nfev, "notes": self.notes,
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


def _metric_values(traj: Trajectory, frequency: float | None, periods: float) -> dict[str, float | None]:
    m = compute_metrics(traj, periods=periods, frequency=frequency)
    q = m.quantities()
    return {k: q.get(k) for k in FIT_METRICS}


class _Problem:
    def __init__(self, target, names, base, duration, torque, use_series, use_metrics, metric_names,
                 series, sigma, rate, periods):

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
            self.target_metrics = {k: target.quantities[k].value if k in target.quantities else None
                                   for k in FIT_METRICS}
        else:
            try:
                self.target_metrics = _metric_values(target, None, periods)
            except MetricsError as err:
                if use_metrics and not use_series:
                    raise AnalysisError(f"the target's metrics cannot be computed: {err}") from None
                self.target_metrics = {k: None for k in FIT_METRICS}
                self.notes.append(f"target metrics not available: {err}")
        wanted = list(metric_names) if metric_names else [k for k in FIT_METRICS if k != "transient_time"]
        unknown = [k for k in wanted if k not in FIT_METRICS]
        if unknown:
            raise AnalysisError(f"unknown metric(s) {unknown}; known: {', '.join(FIT_METRICS)}")
        self.metric_names = [k for k in wanted if self.target_metrics.get(k) not in (None, 0.0)] if use_metrics else []
        # Target series, aligned at the start of motion, on a uniform grid.
        self.series_names: list[str] = []
        if use_series and self.target_traj is not None:
            tgt = self.target_traj
            self.grid = tgt.resample(rate, self.target_start, float(tgt.t[-1]))
            self.series_names = [k for k in series if getattr(self.grid, k) is not None]
            self.scales = {}
            for k in self.series_names:
                s = (sigma or {}).get(k)
                if s is None:
                    s = float(np.std(getattr(self.grid, k)))
                if not s > 0:
                    s = 1.0
                self.scales[k] = s
            self.duration = float(duration) if duration is not None else (
                float(tgt.t[-1]) - self.target_start + 2.0)
        else:
            if use_series and self.target_traj is None:
                self.notes.append("the target is a summary: metric residuals only")
            self.grid = None
            default = float(base["scenario.duration"])
            self.duration = float(duration) if duration is not None else (
                default if self.target_traj is None else float(self.target_traj.duration))
        if not self.series_names and not self.metric_names:
            raise AnalysisError("nothing to fit: the target offers no time series and no usable metrics")
        self.cache: dict[tuple[float, ...], tuple[np.ndarray, Any]] = {}
        self.offset = None   # target time - sim time; fitted when fit_offset is set

    def initial_offset(self, x: Sequence[float]) -> float:
        """Target clock minus sim clock, from the starts of motion at the initial values."""
        traj = from_sim_result(self.run(x), with_tail=False)
        return float(self.target_start - traj.motion_start())

    def params_for(self, x: Sequence[float]):
        return self.base.replace({n: float(v) for n, v in zip(self.names, x)})

    def run(self, x: Sequence[float]):
        from ucika_ros.model import simulate

        params = self.params_for(x)
        rate = 50.0
        return simulate(params, duration=self.duration, torque=self.torque, output_rate=rate)

    def evaluate(self, x: Sequence[float]) -> tuple[np.ndarray, dict[str, float | None], dict[str, float]]:
        key = tuple(float(v) for v in x)
        if key in self.cache:
            return self.cache[key]
        if len(x) > len(self.names):
            offset, x = float(x[-1]), x[:len(self.names)]
        elif self.offset is not None:
            offset = self.offset
        else:
            offset = self.initial_offset(x) if self.target_traj is not None else 0.0
            self.offset = offset
        result = self.run(x)
        traj = from_sim_result(result)
        parts: list[np.ndarray] = []
        rmse: dict[str, float] = {}
        if self.series_names:
            shifted = traj.shifted(offset)
            for k in self.series_names:
                sim_v = np.interp(self.grid.t, shifted.t, getattr(shifted, k))
                diff = sim_v - getattr(self.grid, k)
                rmse[k] = float(np.sqrt(np.mean(diff ** 2)))
                parts.append(diff / self.scales[k])
                self.blocks[f"series:{k}"] = diff.size
        metrics: dict[str, float | None] = {k: None for k in FIT_METRICS}
        if self.target_traj is not None:
            # Metrics over the same span of time as the target's (in the target's clock), so
            # that the cruising windows are the same part of the run.
            span = traj.shifted(offset if offset is not None else 0.0)
            lo, hi = float(self.target_traj.t[0]), float(self.target_traj.t[-1])
            if span.t[0] <= hi and span.t[-1] >= lo:
                traj = span.window(max(lo, float(span.t[0])), min(hi, float(span.t[-1])))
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
            self.blocks[f"metric:{k}"] = 1
        out = (np.concatenate(parts), metrics, rmse)
        self.cache[key] = out
        return out


def fit_parameters(target: Any, names: Sequence[str], bounds: Mapping[str, tuple[float, float]] | str | None = None,
                   base_params=None, duration: float | None = None, torque: float | None = None,
                   use: Sequence[str] = ("series", "metrics"), metrics: Sequence[str] | None = None,
                   series: Sequence[str] = _SERIES, sigma: Mapping[str, float] | None = None,
                   rate: float = 10.0, periods: float = 5, x0: Mapping[str, float] | None = None,
                   diff_step: float = 1e-3, max_nfev: int = 60, verbose: int = 0,
                   fit_offset: bool = True, reweight: bool = True) -> FitResult:
    """Fit ``names`` to ``target`` (a Trajectory, SimResult, bag/CSV path or summary YAML)."""
    from scipy.optimize import least_squares

    from ucika_ros.model.parameters import Parameters, load_parameters

    from .compare import load_record

    if not names:
        raise AnalysisError("give at least one parameter to fit")
    if len(set(names)) != len(names):
        raise AnalysisError("a parameter is named twice")
    base = base_params if base_params is not None else load_parameters()
    if not isinstance(base, Parameters):
        base = Parameters(dict(base))
    target = load_record(target, "tank")
    given = parse_bounds(bounds)
    extra = set(given) - set(names)
    if extra:
        raise AnalysisError(f"bounds given for {sorted(extra)}, which are not being fitted")
    bnds = [given.get(n) or default_bounds(base, n) for n in names]
    start = np.array([float((x0 or {}).get(n, base[n])) for n in names])
    for i, (n, (lo, hi)) in enumerate(zip(names, bnds)):
        if not lo <= start[i] <= hi:
            start[i] = min(max(start[i], lo), hi)
    problem = _Problem(target, names, base, duration, torque if torque is not None else base["scenario.torque"],
                       "series" in use, "metrics" in use, metrics, series, sigma, rate, periods)
    fitted_names = list(names)
    if problem.target_traj is not None:
        problem.offset = problem.initial_offset(start)
    if problem.series_names:
        if fit_offset:
            # The clocks' offset (target time at the sim's t = 0) is a nuisance parameter: a
            # start-of-motion alignment would move with the parameters being fitted.
            fitted_names.append("time_offset")
            start = np.append(start, problem.offset)
            bnds = bnds + [(problem.offset - 1.0, problem.offset + 1.0)]
    r0, m_before, rmse_before = problem.evaluate(start)
    n_res = r0.size
    if n_res < len(fitted_names):
        raise AnalysisError(f"{n_res} residual(s) cannot determine {len(names)} parameters; "
                            "fit fewer parameters or give a time series")
    lower = np.array([b[0] for b in bnds])
    upper = np.array([b[1] for b in bnds])
    scale = np.maximum(np.abs(start), 1e-12)
    if fitted_names[-1] == "time_offset":
        scale[-1] = 0.1
    sol = least_squares(lambda x: problem.evaluate(x)[0], start, bounds=(lower, upper), x_scale=scale,
                        diff_step=diff_step, max_nfev=max_nfev, verbose=verbose, method="trf")
    nfev = int(sol.nfev)
    if reweight and len(problem.series_names) + len(problem.metric_names) > 1:
        # Second pass: weight each block by its own residual level (unknown noise per series),
        # the maximum-likelihood weighting when each series has its own white noise.
        _, _, rmse1 = problem.evaluate(sol.x)
        changed = False
        for k in problem.series_names:
            if sigma and k in sigma:
                continue
            new = max(rmse1.get(k, 0.0), 1e-6 * problem.scales[k])
            changed = changed or not math.isclose(new, problem.scales[k])
            problem.scales[k] = new
        if changed:
            problem.cache.clear()
            r0, m_before, rmse_before = problem.evaluate(start)
            sol = least_squares(lambda x: problem.evaluate(x)[0], sol.x, bounds=(lower, upper), x_scale=scale,
                                diff_step=diff_step, max_nfev=max_nfev, verbose=verbose, method="trf")
            nfev += int(sol.nfev)
            notes_weights = {k: problem.scales[k] for k in problem.series_names}
            problem.notes.append("series weighted by their residual RMS after a first pass: "
                                 + ", ".join(f"{k} {v:.3g}" for k, v in notes_weights.items()))
    r1, m_after, rmse_after = problem.evaluate(sol.x)
    jac = np.asarray(sol.jac, float)
    dof = n_res - len(fitted_names)
    notes = list(problem.notes)
    stderr: list[float | None] = [None] * len(fitted_names)
    cov = corr = None
    if dof > 0:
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
        cov = c.tolist()
        d = np.sqrt(np.clip(np.diag(c), 0.0, None))
        stderr = [float(v) for v in d]
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = (c / np.outer(d, d)).tolist()
    else:
        notes.append("as many residuals as parameters: no degrees of freedom, no standard errors")
    at_bound = [n for n, v, lo, hi in zip(fitted_names, sol.x, lower, upper)
                if np.isclose(v, lo, rtol=1e-6) or np.isclose(v, hi, rtol=1e-6)]
    if at_bound:
        notes.append(f"at a bound: {', '.join(at_bound)} (the standard error is not meaningful there)")
    fitted = problem.params_for(sol.x[:len(names)])
    return FitResult(
        names=fitted_names, initial=start.tolist(), values=[float(v) for v in sol.x], stderr=stderr,
        covariance=cov, correlation=corr, bounds=[(float(a), float(b)) for a, b in bnds], params=fitted,
        cost_before=0.5 * float(r0 @ r0), cost_after=0.5 * float(r1 @ r1), n_residuals=n_res,
        residual_blocks=dict(problem.blocks), metrics_target=problem.target_metrics,
        metrics_before=m_before, metrics_after=m_after, rmse_before=rmse_before, rmse_after=rmse_after,
        success=bool(sol.success), message=str(sol.message), nfev=nfev, notes=notes,
        base_params=base, duration=problem.duration, torque=float(problem.torque))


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
        header.append(f"{n} = {v:.6g}" + ("" if e is None else f" +- {e:.3g} (1 sigma)"))
    header.append(f"cost {fit.cost_before:.4g} -> {fit.cost_after:.4g}; {fit.message}")
    dump_parameters(fit.params, out, header="\n".join(header))
    stem = out.with_suffix("")
    js = Path(f"{stem}.fit.json")
    js.write_text(json.dumps(json_safe(fit.to_dict()), indent=2) + "\n")
    md = Path(f"{stem}.fit.md")
    lines = ["# Parameter fit", "", f"target: {source or '-'}", "", "```", fit.table(), "```", "",
             f"cost (0.5 sum r^2): {fit.cost_before:.5g} before, {fit.cost_after:.5g} after "
             f"({fit.n_residuals} residuals, {fit.nfev} model runs); {fit.message}", "",
             "| metric | target | before | after |", "| --- | --- | --- | --- |"]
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


def write_fit_comparisons(fit: FitResult, target: Any, outdir: str | Path,
                          tolerances: str | None = None) -> dict[str, Any]:
    """``ucika compare`` reports of the model before (``outdir/before``) and after the fit."""
    from ucika_ros.model import simulate

    from .compare import compare, write_report

    outdir = Path(outdir)
    out = {}
    for label, params in (("before", fit.base_params), ("after", fit.params)):
        result = simulate(params, duration=fit.duration, torque=fit.torque, output_rate=50.0)
        comp = compare(result, target, tolerances=tolerances)
        write_report(comp, outdir / label)
        out[label] = comp
    return out

