"""Compare a run with tank data: metrics side by side, overlaid time series, RMSE, report.

``compare(run, tank)`` accepts for ``run`` a SimResult, a Trajectory, a bag (directory or
.mcap) or a pose/tracking CSV, and for ``tank`` the same or a summary YAML (metrics only).

Time series are aligned at the start of motion (the first time the reference point is
5 mm from where it started; each record's clock is shifted so that this is t = 0), then
both are interpolated onto a common uniform grid over the time both cover, and the RMSE
of x, y, yaw and the fin angle is computed there. The metric differences are
``run - tank`` and ``100 (run - tank) / |tank|`` percent; a tolerance ``Q=PCT`` fails when
the percentage difference of Q exceeds PCT, or when either side has no value for Q.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import AnalysisError, MetricsError, TankDataError
from .metrics import DEFINITIONS, UNITS, Metrics, compute_metrics, period_averaged_speed
from .tank import TankSummary, load_tank
from .trajectory import Trajectory, as_trajectory

__all__ = ["Comparison", "compare", "load_record", "parse_tolerances", "write_report",
           "COMPARED_QUANTITIES", "align_series"]

#: The metrics compared (in report order); angles are shown in degrees in report.md.
COMPARED_QUANTITIES = ("cruise_speed", "transient_time", "tail_beat_frequency", "lateral_amplitude",
                       "yaw_amplitude", "fin_amplitude", "tail_amplitude", "strouhal")
_ANGLES = {"yaw_amplitude", "fin_amplitude"}


def load_record(obj: Any, role: str = "run", **tank_options) -> Trajectory | TankSummary:
    """A Trajectory (or, for tank data, possibly a TankSummary) from an object or a path."""
    if isinstance(obj, (Trajectory, TankSummary)):
        return obj
    if isinstance(obj, (str, Path)):
        from .bagdata import is_bag, trajectory_from_bag

        path = Path(obj)
        if not path.exists():
            raise AnalysisError(f"{role} '{path}' does not exist")
        if is_bag(path):
            return trajectory_from_bag(path)
        return load_tank(path, **tank_options)
    return as_trajectory(obj)


def split_assignments(text: str, what: str, form: str) -> list[tuple[str, str]]:
    """``"a=1,b=2"`` -> [("a", "1"), ("b", "2")] (the command-line lists of compare and fit)."""
    items = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise AnalysisError(f"{what} '{part}': expected {form}")
        name, _, value = part.partition("=")
        items.append((name.strip(), value.strip()))
    return items


def parse_tolerances(text: str | Mapping[str, float] | None) -> dict[str, float]:
    """``"cruise_speed=10,yaw_amplitude=15"`` -> {name: percent}; names are checked."""
    if not text:
        return {}
    if isinstance(text, Mapping):
        items = list(text.items())
    else:
        items = [(name, value.rstrip("%"))
                 for name, value in split_assignments(text, "tolerance", "QUANTITY=PERCENT")]
    out = {}
    for name, value in items:
        if name not in COMPARED_QUANTITIES:
            raise AnalysisError(f"tolerance on unknown quantity '{name}'; known: {', '.join(COMPARED_QUANTITIES)}")
        try:
            pct = float(value)
        except (TypeError, ValueError):
            raise AnalysisError(f"tolerance '{name}={value}': the percentage is not a number") from None
        if not (math.isfinite(pct) and pct >= 0):
            raise AnalysisError(f"tolerance '{name}={value}': the percentage must be >= 0")
        out[name] = pct
    return out


@dataclass
class Comparison:
    run_label: str
    tank_label: str
    run_metrics: dict[str, float | None]
    tank_metrics: dict[str, float | None]
    tank_sources: dict[str, str]
    rows: list[dict[str, Any]]
    rmse: dict[str, float]
    alignment: dict[str, float]
    tolerances: dict[str, float]
    failures: list[str]
    notes: list[str] = field(default_factory=list)
    run_traj: Trajectory | None = None
    tank_traj: Trajectory | None = None
    figures: list[Path] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures

    def to_json(self) -> dict[str, Any]:
        return {
            "run": {"label": self.run_label, "metrics": self.run_metrics},
            "tank": {"label": self.tank_label, "metrics": self.tank_metrics, "sources": self.tank_sources},
            "comparison": self.rows, "rmse": self.rmse, "alignment": self.alignment,
            "tolerances_percent": self.tolerances, "failures": self.failures, "ok": self.ok,
            "notes": self.notes, "units": {k: UNITS.get(k, "") for k in COMPARED_QUANTITIES},
            "definitions": DEFINITIONS, "figures": [p.name for p in self.figures],
        }


def align_series(a: Trajectory, b: Trajectory, rate: float | None = None,
                 threshold: float = 0.005) -> tuple[Trajectory, Trajectory, dict[str, float]]:
    """Both records shifted to start of motion = 0 and resampled onto one uniform grid."""
    sa, sb = a.motion_start(threshold), b.motion_start(threshold)
    a0, b0 = a.shifted(-sa), b.shifted(-sb)
    start = max(a0.t[0], b0.t[0])
    stop = min(a0.t[-1], b0.t[-1])
    if stop <= start:
        raise AnalysisError("the two records do not overlap in time after aligning them at the start of motion")
    rate = rate if rate is not None else min(1.0 / a.dt, 1.0 / b.dt, 100.0)
    ra, rb = a0.resample(rate, start, stop), b0.resample(rate, start, stop)
    n = min(len(ra), len(rb))
    ra, rb = ra.window(None, ra.t[n - 1]), rb.window(None, rb.t[n - 1])
    return ra, rb, {"run_motion_start": sa, "tank_motion_start": sb, "overlap_start": float(start),
                    "overlap_end": float(ra.t[-1]), "rate": float(rate)}


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def _metrics_dict(m: Metrics) -> dict[str, float | None]:
    q = m.quantities()
    return {k: q.get(k) for k in COMPARED_QUANTITIES} | {
        "cruise_window_start": m.cruise_window_start, "cruise_window_end": m.cruise_window_end,
        "lateral_amplitude_fundamental": m.lateral_amplitude_fundamental,
        "yaw_amplitude_fundamental": m.yaw_amplitude_fundamental,
        "fin_amplitude_fundamental": m.fin_amplitude_fundamental}


def compare(run: Any, tank: Any, tolerances: str | Mapping[str, float] | None = None,
            periods: float = 5, seconds: float | None = None, window: tuple[float, float] | None = None,
            tank_options: Mapping[str, Any] | None = None) -> Comparison:
    """Metrics of both sides, their differences, RMSE of the overlaid series, tolerance checks."""
    tol = parse_tolerances(tolerances)
    run_rec = load_record(run, "run")
    if isinstance(run_rec, TankSummary):
        raise AnalysisError("the run must be a time series (a bag, a SimResult or a CSV), not a summary")
    tank_rec = load_record(tank, "tank", **dict(tank_options or {}))
    notes: list[str] = []
    run_m = compute_metrics(run_rec, periods=periods, seconds=seconds, window=window)
    notes += [f"run: {v}" for v in run_m.notes.values()]
    run_metrics = _metrics_dict(run_m)
    tank_traj = None
    if isinstance(tank_rec, TankSummary):
        tank_metrics = {k: None for k in COMPARED_QUANTITIES}
        tank_sources = {}
        for name, meas in tank_rec.quantities.items():
            tank_metrics[name] = meas.value
            tank_sources[name] = meas.source + (f" ({meas.note})" if meas.note else "")
        tank_label = f"summary {tank_rec.path.name if tank_rec.path else ''}".strip()
    else:
        tank_traj = tank_rec
        try:
            tank_m = compute_metrics(tank_rec, periods=periods, seconds=seconds, window=window)
        except MetricsError as err:
            raise TankDataError(f"tank data {tank_rec.source or ''}: {err}") from None
        notes += [f"tank: {v}" for v in tank_m.notes.values()]
        tank_metrics = _metrics_dict(tank_m)
        tank_sources = {k: tank_rec.source for k in COMPARED_QUANTITIES if tank_metrics.get(k) is not None}
        tank_label = tank_rec.source or "tank"

    rows, failures = [], []
    for name in COMPARED_QUANTITIES:
        a, b = run_metrics.get(name), tank_metrics.get(name)
        row = {"quantity": name, "unit": UNITS.get(name, ""), "run": a, "tank": b,
               "difference": None, "percent": None, "tolerance_percent": tol.get(name), "pass": None}
        if a is not None and b is not None:
            row["difference"] = a - b
            if b != 0:
                row["percent"] = 100.0 * (a - b) / abs(b)
            else:
                row["percent"] = 0.0 if a == 0 else math.inf
        if name in tol:
            if row["percent"] is None:
                row["pass"] = False
                failures.append(f"{name}: no value to compare ({'run' if a is None else 'tank'} has none)")
            else:
                row["pass"] = abs(row["percent"]) <= tol[name]
                if not row["pass"]:
                    failures.append(f"{name}: differs by {row['percent']:+.2f} % (tolerance {tol[name]:g} %)")
        rows.append(row)

    rmse: dict[str, float] = {}
    alignment: dict[str, float] = {}
    ra = rb = None
    if tank_traj is not None:
        ra, rb, alignment = align_series(run_rec, tank_traj)
        for key in ("x", "y", "yaw", "fin_angle"):
            va, vb = getattr(ra, key), getattr(rb, key)
            if va is not None and vb is not None:
                rmse[key] = _rmse(va, vb)
        rmse["position"] = float(np.sqrt(np.mean((ra.x - rb.x) ** 2 + (ra.y - rb.y) ** 2)))
    else:
        notes.append("tank data is a summary: no time series to overlay")
    return Comparison(run_label=run_rec.source or "run", tank_label=tank_label, run_metrics=run_metrics,
                      tank_metrics=tank_metrics, tank_sources=tank_sources, rows=rows, rmse=rmse,
                      alignment=alignment, tolerances=tol, failures=failures, notes=notes,
                      run_traj=ra if ra is not None else run_rec, tank_traj=rb)


# --------------------------------------------------------------------------- report
def _fmt(name: str, value: float | None) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "inf"
    if name in _ANGLES:
        return f"{math.degrees(value):.4g} deg"
    unit = UNITS.get(name, "")
    return f"{value:.4g}{' ' + unit if unit else ''}"


def _figures(comp: Comparison, outdir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    run, tank = comp.run_traj, comp.tank_traj
    if tank is not None:
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(run.x, run.y, label="run")
        ax.plot(tank.x, tank.y, "--", label="tank")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title("Path (start frame)")
        ax.legend()
        ax.grid(True, alpha=0.3)
        paths.append(outdir / "path.png")
        fig.tight_layout()
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
        series = [("x", "x [m]", 1.0, "m"), ("y", "y [m]", 1.0, "m"), ("yaw", "yaw [deg]", 180 / math.pi, "deg"),
                  ("fin_angle", "fin angle [deg]", 180 / math.pi, "deg")]
        series = [s for s in series if getattr(run, s[0]) is not None and getattr(tank, s[0]) is not None]
        fig, axes = plt.subplots(len(series), 1, figsize=(8, 2.2 * len(series)), sharex=True)
        axes = np.atleast_1d(axes)
        for ax, (key, label, k, unit) in zip(axes, series):
            ax.plot(run.t, getattr(run, key) * k, label="run")
            ax.plot(tank.t, getattr(tank, key) * k, "--", label="tank")
            ax.set_ylabel(label)
            rm = comp.rmse.get(key)
            if rm is not None:
                ax.set_title(f"RMSE {rm * k:.3g} {unit}", fontsize=9, loc="right")
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper left")
        axes[-1].set_xlabel("time from start of motion [s]")
        fig.tight_layout()
        paths.append(outdir / "series.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
        # Forward speed, averaged over one tail-beat period (the transient's definition).
        fig, ax = plt.subplots(figsize=(8, 3.2))
        for traj, metrics, style, label in ((run, comp.run_metrics, "-", "run"),
                                            (tank, comp.tank_metrics, "--", "tank")):
            freq = metrics.get("tail_beat_frequency")
            if not freq:
                continue
            heading = math.atan2(traj.y[-1] - traj.y[0], traj.x[-1] - traj.x[0])
            s_along = (traj.x - traj.x[0]) * math.cos(heading) + (traj.y - traj.y[0]) * math.sin(heading)
            tc, vbar = period_averaged_speed(traj.t, s_along, freq)
            ax.plot(tc, vbar, style, label=label)
            if metrics.get("cruise_speed"):
                ax.axhline(0.95 * metrics["cruise_speed"], ls=style, lw=0.6, color="grey")
        ax.set_xlabel("time from start of motion [s]")
        ax.set_ylabel("forward speed [m/s]")
        ax.set_title("One-period average of the forward speed (grey: 95 % of cruise speed)", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        paths.append(outdir / "speed.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    # Metrics as ratios run/tank.
    names = [r["quantity"] for r in comp.rows if r["percent"] is not None and math.isfinite(r["percent"])]
    if names:
        fig, ax = plt.subplots(figsize=(7, 0.5 * len(names) + 1.2))
        pct = [next(r["percent"] for r in comp.rows if r["quantity"] == n) for n in names]
        ax.barh(names, pct, color=["tab:red" if comp.tolerances.get(n) is not None and abs(p) > comp.tolerances[n]
                                   else "tab:blue" for n, p in zip(names, pct)])
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("run - tank [% of tank]")
        ax.set_title("Metric differences")
        fig.tight_layout()
        paths.append(outdir / "metrics.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def write_report(comp: Comparison, outdir: str | Path) -> list[Path]:
    """Write report.md, metrics.json and the PNG figures into ``outdir``; returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    comp.figures = _figures(comp, outdir)
    lines = ["# Run vs tank comparison", "",
             f"- run: {comp.run_label}", f"- tank: {comp.tank_label}",
             f"- result: {'PASS' if comp.ok else 'FAIL'}"
             + ("" if comp.tolerances else " (no tolerances given)"), ""]
    lines += ["## Metrics", "", "| quantity | run | tank | run - tank | % | tolerance | check |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in comp.rows:
        name = r["quantity"]
        pct = "-" if r["percent"] is None else f"{r['percent']:+.2f}"
        check = "-" if r["pass"] is None else ("pass" if r["pass"] else "FAIL")
        tol = "-" if r["tolerance_percent"] is None else f"{r['tolerance_percent']:g} %"
        lines.append(f"| {name} | {_fmt(name, r['run'])} | {_fmt(name, r['tank'])} | "
                     f"{_fmt(name, r['difference'])} | {pct} | {tol} | {check} |")
    if comp.tank_sources:
        lines += ["", "Sources of the tank values:", ""]
        lines += [f"- {k}: {v}" for k, v in comp.tank_sources.items()]
    if comp.rmse:
        lines += ["", "## Time series", "",
                  f"Aligned at the start of motion (run: {comp.alignment['run_motion_start']:.3f} s, tank: "
                  f"{comp.alignment['tank_motion_start']:.3f} s of their own clocks); compared over "
                  f"{comp.alignment['overlap_start']:.2f}-{comp.alignment['overlap_end']:.2f} s at "
                  f"{comp.alignment['rate']:g} Hz.", "", "| series | RMSE |", "| --- | --- |"]
        for key, value in comp.rmse.items():
            shown = f"{math.degrees(value):.4g} deg" if key in ("yaw", "fin_angle") else f"{value:.4g} m"
            lines.append(f"| {key} | {shown} |")
    if comp.failures:
        lines += ["", "## Failed checks", ""] + [f"- {f}" for f in comp.failures]
    if comp.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in comp.notes]
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in comp.figures]
    lines += ["", "## Definitions", ""] + [f"- **{k}**: {v}" for k, v in DEFINITIONS.items()]
    report = outdir / "report.md"
    report.write_text("\n".join(lines) + "\n")
    data = outdir / "metrics.json"
    data.write_text(json.dumps(json_safe(comp.to_json()), indent=2, default=_json_default, allow_nan=False) + "\n")
    return [report, data, *comp.figures]


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(type(obj).__name__)


def json_safe(obj):
    """JSON-safe: non-finite floats become the strings "inf", "-inf", "nan"."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else str(value)
    return obj
