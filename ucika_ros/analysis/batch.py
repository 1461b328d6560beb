"""Many tank trials against the model: one table and one plot against tail-beat frequency.

``compare_batch(model, files)`` compares each trial with the model run at that trial's
tail-beat frequency (``compare(None, file, model=...)``) and simulates the model over the
trials' frequency range for its curve. Quantities against frequency: cruise speed [m/s],
body lengths per second, stride length (body lengths per beat) and the Strouhal number.
A trial that cannot be read or measured is listed with its error; it does not stop the
batch.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import AnalysisError

__all__ = [
    "BatchResult",
    "tank_files",
    "compare_batch",
    "model_curve",
    "write_batch_report",
    "BATCH_QUANTITIES",
    "measured_points",
    "measure_trials",
]

#: (name, axis label) of the quantities plotted against frequency.
BATCH_QUANTITIES = (
    ("cruise_speed", "cruise speed [m/s]"),
    ("body_lengths_per_second", "speed [body lengths/s]"),
    ("stride_length", "stride length [body lengths/beat]"),
    ("strouhal", "Strouhal number St [-]"),
)
TANK_SUFFIXES = (".csv", ".txt", ".tsv", ".dat", ".yaml", ".yml", ".h5", ".hdf5")


def tank_files(paths: Sequence[str | Path]) -> list[Path]:
    """The trial files named, a directory standing for its tank files (sorted, hidden ones skipped)."""
    out: list[Path] = []
    for item in paths:
        p = Path(item)
        if p.is_dir():
            found = sorted(
                f
                for f in p.iterdir()
                if f.is_file() and f.suffix.lower() in TANK_SUFFIXES and not f.name.startswith(".")
            )
            if not found:
                raise AnalysisError(f"directory '{p}' holds no tank files ({', '.join(TANK_SUFFIXES)})")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise AnalysisError(f"tank file '{p}' does not exist")
    return out


@dataclass
class BatchResult:
    model: str
    rows: list[dict[str, Any]]  # one per trial: file, frequency, quantities (tank, model)
    curve: dict[str, list[float]]  # frequency and the model's quantities
    comparisons: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)

    def print_table(self) -> None:
        print(
            f"{'trial':<28} {'f [Hz]':>7} {'U tank':>8} {'U model':>8} {'L/s tank':>9} {'stride':>7} {'St':>6}"
        )
        for r in self.rows:
            if r.get("error"):
                print(f"{r['file']:<28} error: {r['error']}")
                continue
            fmt = lambda v, p=3: "-" if v is None else f"{v:.{p}g}"  # noqa: E731
            print(
                f"{r['file']:<28} {fmt(r['frequency']):>7} {fmt(r['tank']['cruise_speed']):>8} "
                f"{fmt(r['model']['cruise_speed']):>8} {fmt(r['tank']['body_lengths_per_second']):>9} "
                f"{fmt(r['tank']['stride_length']):>7} {fmt(r['tank']['strouhal']):>6}"
            )


def model_curve(
    params,
    frequencies: Sequence[float],
    periods: float = 5,
    duration: float | None = None,
    body_length: float | None = None,
) -> dict[str, list[float]]:
    """The model's quantities at each frequency (the limit cycle's last ``periods``)."""
    from .compare import model_run_at
    from .metrics import compute_metrics
    from .plausibility import body_length as length_of
    from .trajectory import from_sim_result

    length = body_length or length_of(params)
    curve: dict[str, list[float]] = {"frequency": []} | {k: [] for k, _ in BATCH_QUANTITIES}
    curve["errors"] = []
    for f in frequencies:
        curve["frequency"].append(float(f))
        try:
            result, _, _ = model_run_at(params, f, periods, duration)
            m = compute_metrics(from_sim_result(result), periods=periods, frequency=f, body_length=length)
        except AnalysisError as err:  # a point of the curve that cannot settle: a gap, said why
            curve["errors"].append(f"model curve at {f:.4g} Hz: {err}")
            for k, _ in BATCH_QUANTITIES:
                curve[k].append(math.nan)
            continue
        for k, _ in BATCH_QUANTITIES:
            v = getattr(m, k)
            curve[k].append(math.nan if v is None else float(v))
    return curve


def _options_for(path, tank_options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The reading options for one file of a batch: a summary YAML takes none (they are for
    the batch's tracks), unless a format is forced."""
    options = dict(tank_options or {})
    if Path(path).suffix.lower() in (".yaml", ".yml") and options.get("format") in (None, "auto"):
        return {}
    return options


def _error_text(err: BaseException) -> str:
    """One line for a trial that failed: the message of our errors, the type of others."""
    if isinstance(err, AnalysisError):
        return str(err)
    return f"cannot be read ({type(err).__name__}: {str(err)[:200]})"


def compare_batch(
    model: Any,
    files: Sequence[str | Path],
    tank_options: Mapping[str, Any] | None = None,
    periods: float = 5,
    duration: float | None = None,
    curve_points: int = 9,
    **compare_kwargs,
) -> BatchResult:
    """Compare each trial with ``model`` at its frequency; the model's curve over their range."""
    from .compare import compare, load_model

    if model is None:
        raise AnalysisError("a batch of trials is compared with a model: give --model PROFILE_OR_PARAMS")
    params = load_model(model)
    rows, comps, warnings, failures = [], {}, [], []
    for path in files:
        name = Path(path).name
        try:
            comp = compare(
                None,
                path,
                model=params,
                tank_options=_options_for(path, tank_options),
                periods=periods,
                model_duration=duration,
                **compare_kwargs,
            )
        except Exception as err:  # noqa: BLE001  one bad file must not stop the batch
            text = _error_text(err)
            rows.append({"file": name, "error": text})
            warnings.append(f"{name}: {text}")
            continue
        comps[name] = comp
        failures += [f"{name}: {f}" for f in comp.failures]
        warnings += [f"{name}: {w}" for w in comp.warnings]
        pick = lambda m: {k: m.get(k) for k, _ in BATCH_QUANTITIES}  # noqa: E731
        rows.append(
            {
                "file": name,
                "frequency": comp.tank_metrics.get("tail_beat_frequency"),
                "tank": pick(comp.tank_metrics),
                "model": pick(comp.run_metrics),
                "mode": comp.mode,
                "torque": comp.settings.get("model", {}).get("torque"),
                "model_duration": comp.settings.get("model", {}).get("duration"),
                "tank_spread": dict(comp.tank_metrics.get("spread") or {}),
                "periods": comp.tank_metrics.get("cruise_periods"),
                # Every caveat of the trial (turning, few periods, not steady, implausible):
                # a batch report must not drop what the single comparison says.
                "notes": [n for n in comp.notes if n.startswith("tank:")] + list(comp.warnings),
            }
        )
    freqs = [r["frequency"] for r in rows if r.get("frequency")]
    if not freqs:
        raise AnalysisError("no trial of the batch could be measured: " + "; ".join(warnings))
    lo, hi = min(freqs), max(freqs)
    span = max(hi - lo, 0.1 * hi)
    from ucika_ros.model import MotorCurve

    top = MotorCurve.from_parameters(params).intercept
    grid = np.linspace(max(lo - 0.15 * span, 0.05), min(hi + 0.15 * span, 0.999 * top), curve_points)
    length = compare_kwargs.get("body_length")
    curve = model_curve(params, grid, periods=periods, duration=duration, body_length=length)
    warnings += curve.pop("errors", [])
    return BatchResult(
        model=str(model if isinstance(model, (str, Path)) else params.profile or "params"),
        rows=rows,
        curve=curve,
        comparisons=comps,
        warnings=warnings,
        failures=failures,
        settings={
            "periods": periods,
            "duration": duration,
            "tank_options": dict(tank_options or {}),
            "body_length": length,
        },
    )


def measure_trials(
    files: Sequence[str | Path],
    tank_options: Mapping[str, Any] | None = None,
    periods: float = 5,
    body_length: float | None = None,
    accept_implausible: bool = False,
) -> list[dict[str, Any]]:
    """Each trial's frequency and quantities (rows as in :class:`BatchResult`, no model side)."""
    from .compare import MIN_PERIODS, _body_length, header_body_length, load_record
    from .metrics import compute_metrics
    from .plausibility import check_plausible
    from .tank import TankSummary

    rows = []
    for path in files:
        name = Path(path).name
        try:
            rec = load_record(path, "tank", **_options_for(path, tank_options))
            length = _body_length(body_length if body_length is not None else header_body_length(rec), None)
            if isinstance(rec, TankSummary):
                values = rec.values()
                if values.get("cruise_speed") is not None:
                    values["body_lengths_per_second"] = values["cruise_speed"] / length
            else:
                values = compute_metrics(
                    rec, periods=periods, body_length=length, min_periods=MIN_PERIODS
                ).quantities()
            check_plausible(
                values, length, name, accept=accept_implausible, reading=getattr(rec, "meta", None)
            )
        except Exception as err:  # noqa: BLE001  one bad file must not stop the others
            rows.append({"file": name, "error": _error_text(err)})
            continue
        if not values.get("tail_beat_frequency"):
            rows.append({"file": name, "error": "no tail-beat frequency"})
            continue
        rows.append(
            {
                "file": name,
                "frequency": values["tail_beat_frequency"],
                "tank": {k: values.get(k) for k, _ in BATCH_QUANTITIES},
            }
        )
    return rows


def measured_points(rows: Sequence[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """frequency and the tank's quantities of the rows that were measured (NaN where absent)."""
    ok = [r for r in rows if not r.get("error") and r.get("frequency")]
    out = {"frequency": np.array([r["frequency"] for r in ok], float)}
    for k, _ in BATCH_QUANTITIES:
        out[k] = np.array([math.nan if r["tank"].get(k) is None else r["tank"][k] for r in ok], float)
    return out


def _row_cells(row: dict, fmt: str, missing: str) -> list[str]:
    """One trial's table cells: file, frequency, then each quantity for tank and model."""
    cells = [row["file"], format(row["frequency"], fmt)]
    for k, _ in BATCH_QUANTITIES:
        for side in ("tank", "model"):
            v = row[side].get(k)
            cells.append(missing if v is None else format(v, fmt))
    return cells


def write_batch_report(
    batch: BatchResult, outdir: str | Path, fmt: str = "png", dpi: float = 150
) -> list[Path]:
    """batch.md, batch.json, batch.csv and batch.<fmt> (four panels against frequency)."""
    from .compare import json_safe
    from .plotting import check_figure_options, figure_legend, new_figure, save_figure

    check_figure_options(fmt, dpi)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    pts = measured_points(batch.rows)
    fig, axes = new_figure(2, 2, (9.0, 7.0), sharex=True)
    for ax, (key, label) in zip(axes.flat, BATCH_QUANTITIES):
        ax.plot(
            batch.curve["frequency"],
            batch.curve[key],
            "-",
            color="C0",
            label=f"model ({batch.model}), limit cycle",
        )
        ok = [r for r in batch.rows if not r.get("error") and r.get("frequency")]
        # Error bars: 1 s.d. over each trial's periods of the per-period values (speed, body
        # lengths per second and stride from the per-period speeds, St = f A_k / U_k).
        err = []
        for r in ok:
            spread = (r.get("tank_spread") or {}).get(key)
            err.append(math.nan if spread is None else float(spread))
        ax.errorbar(
            pts["frequency"],
            pts[key],
            yerr=np.array(err, float) if ok else None,
            fmt="o",
            color="C1",
            ms=5,
            capsize=3,
            label="tank trials (±1 s.d. over their periods)",
        )
        model_at = [math.nan if r["model"].get(key) is None else r["model"][key] for r in ok]
        ax.plot(pts["frequency"], model_at, "x", color="C0", ms=5, label="model at each trial's frequency")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("tail-beat frequency [Hz]")
    figure_legend(fig, axes[0, 0], ncol=3)
    paths = [save_figure(fig, outdir / "batch", fmt, dpi)]
    csv_path = outdir / "batch.csv"
    with csv_path.open("w", newline="") as handle:
        w = csv.writer(handle)
        head = ["file", "frequency_hz"] + [
            f"{side}_{k}" for k, _ in BATCH_QUANTITIES for side in ("tank", "model")
        ]
        w.writerow(head + ["error"])
        for r in batch.rows:
            if r.get("error"):
                w.writerow([r["file"]] + [""] * (len(head) - 1) + [r["error"]])
                continue
            w.writerow(_row_cells(r, ".6g", "") + [""])
    js = outdir / "batch.json"
    js.write_text(
        json.dumps(
            json_safe(
                {
                    "model": batch.model,
                    "rows": batch.rows,
                    "model_curve": batch.curve,
                    "warnings": batch.warnings,
                    "failures": batch.failures,
                    "settings": batch.settings,
                    "figures": [p.name for p in paths],
                }
            ),
            indent=2,
            default=str,
        )
        + "\n"
    )
    lines = [
        "# Tank trials against the model",
        "",
        f"model: {batch.model}",
        "",
        "| trial | f [Hz] | U tank [m/s] | U model [m/s] | L/s tank | L/s model | stride tank [L/beat] "
        "| stride model | St tank | St model |",
        "|" + " --- |" * 10,
    ]
    for r in batch.rows:
        if r.get("error"):
            lines.append(f"| {r['file']} | error: {r['error']} |" + " |" * 8)
            continue
        lines.append("| " + " | ".join(_row_cells(r, ".4g", "-")) + " |")
    caveats = [(r["file"], n) for r in batch.rows if not r.get("error") for n in r.get("notes", [])]
    if caveats:
        lines += ["", "## Notes per trial", ""] + [f"- {f}: {n}" for f, n in caveats]
    if batch.warnings:
        lines += ["", "## Warnings", ""] + [f"- {w}" for w in batch.warnings]
    lines += ["", f"![batch]({paths[0].name})", ""]
    md = outdir / "batch.md"
    md.write_text("\n".join(lines) + "\n")
    return [md, js, csv_path, *paths]
