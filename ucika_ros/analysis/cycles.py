"""Phase-averaged tail-beat cycles: the steady state of a record, aligned by tail-beat phase.

A clip that starts mid-swim has no start of motion to align on, and a model run from rest
reaches its limit cycle only after its transient. What can be compared is one tail-beat
cycle of each, averaged over the periods of a window:

* the phase is that of the fundamental of a reference signal (the fin angle when both
  records have one, else the yaw): a least-squares fit ``ref ~ A sin(w t + a)`` over the
  window (mean and trend removed) gives phase(t) = w t + a, so phase 0 is the upward zero
  crossing of the reference's fundamental;
* each whole tail-beat period of the window (counted back from its end, as the metrics
  count them) is interpolated onto ``bins`` points of that phase (modulo 2 pi, the points
  that fall inside the period); the mean over the periods and the standard deviation per
  phase point (the per-period spread) are returned for each series:

  - ``lateral`` [m]: displacement perpendicular to the mean course (line removed),
  - ``yaw`` [rad]: heading about its trend, ``fin_angle`` [rad]: about its mean,
  - ``forward_speed`` [m/s]: rate of the distance along the mean course,
  - ``tail_lateral`` [m]: the tail tip's displacement perpendicular to the course.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import MetricsError
from .trajectory import Trajectory

__all__ = ["phase_cycles", "compare_cycles", "CYCLE_UNITS"]

CYCLE_UNITS = {"lateral": "m", "yaw": "rad", "fin_angle": "rad", "forward_speed": "m/s", "tail_lateral": "m"}


def _line(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    a, b = np.polyfit(t - t.mean(), v, 1)
    return v - (a * (t - t.mean()) + b)


def phase_cycles(
    traj: Trajectory, frequency: float, window: tuple[float, float], reference: str = "yaw", bins: int = 64
) -> dict[str, Any]:
    """Mean and per-phase standard deviation of one tail-beat cycle over ``window``."""
    if not (frequency > 0 and math.isfinite(frequency)):
        raise MetricsError(f"tail-beat frequency must be positive, got {frequency!r}")
    t0, t1 = window
    sel = (traj.t >= t0 - 1e-9) & (traj.t <= t1 + 1e-9)
    if sel.sum() < 8:
        raise MetricsError(
            f"the window [{t0:g}, {t1:g}] s holds {int(sel.sum())} samples: too few for cycles"
        )
    t = traj.t[sel]
    w = 2.0 * math.pi * frequency
    tc = t - t.mean()
    design = np.column_stack([np.ones_like(tc), tc, np.sin(w * t), np.cos(w * t)])

    def fit(v):
        coef, *_ = np.linalg.lstsq(design, v, rcond=None)
        return coef

    x, y = traj.x[sel], traj.y[sel]
    vx, vy = fit(x)[1], fit(y)[1]
    speed = math.hypot(vx, vy)
    heading = math.atan2(vy, vx) if speed > 0 else float(np.mean(traj.yaw[sel]))
    ux, uy = math.cos(heading), math.sin(heading)
    along = (x - x[0]) * ux + (y - y[0]) * uy
    across = -(x - x[0]) * uy + (y - y[0]) * ux
    series = {
        "lateral": _line(t, across),
        "yaw": _line(t, np.unwrap(traj.yaw[sel])),
        "forward_speed": np.gradient(along, t),
    }
    if traj.has_fin:
        fin = traj.fin_angle[sel]
        series["fin_angle"] = fin - fin.mean()
    if traj.has_tail:
        tail = -(traj.tail_x[sel] - x[0]) * uy + (traj.tail_y[sel] - y[0]) * ux
        series["tail_lateral"] = _line(t, tail)
    if reference not in series:
        raise MetricsError(f"no '{reference}' series to take the tail-beat phase from")
    c = fit(series[reference])
    # ref ~ c2 sin(w t) + c3 cos(w t) = A sin(w t + a)
    alpha = math.atan2(c[3], c[2])
    phase = w * t + alpha
    # Every whole period of the window, counted back from its end as the metrics count them
    # (cycles from one zero crossing to the next left one period of every window out); each is
    # sampled at the phases of the grid that fall inside it.
    count = int(math.floor((t1 - t0) * frequency + 1e-6))
    if count < 1:
        raise MetricsError(
            f"the window [{t0:g}, {t1:g}] s holds no whole tail-beat cycle at {frequency:.4g} Hz"
        )
    grid = np.linspace(0.0, 2.0 * math.pi, bins, endpoint=False)
    starts = w * (t1 - (count - np.arange(count)) / frequency) + alpha  # phase at each period's start
    targets = [start + np.mod(grid - start, 2.0 * math.pi) for start in starts]
    out: dict[str, Any] = {
        "phase": grid,
        "reference": reference,
        "cycles": int(count),
        "frequency": frequency,
        "window": (float(t0), float(t1)),
        "course": heading,
        "series": {},
    }
    for name, values in series.items():
        rows = [np.interp(target, phase, values) for target in targets]
        stack = np.vstack(rows)
        out["series"][name] = {
            "mean": stack.mean(axis=0),
            "cycles": stack,
            "std": stack.std(axis=0, ddof=1) if count > 1 else np.zeros(bins),
            "unit": CYCLE_UNITS[name],
        }
    return out


def compare_cycles(run: dict[str, Any], tank: dict[str, Any]) -> dict[str, Any]:
    """RMSE between the mean cycles of each series both have, and each side's mean spread."""
    rows = {}
    for name, a in run["series"].items():
        b = tank["series"].get(name)
        if b is None:
            continue
        rows[name] = {
            "rmse": float(np.sqrt(np.mean((a["mean"] - b["mean"]) ** 2))),
            "run_spread": float(np.mean(a["std"])),
            "tank_spread": float(np.mean(b["std"])),
            "run_range": float(np.ptp(a["mean"])),
            "tank_range": float(np.ptp(b["mean"])),
            "unit": a["unit"],
        }
    return rows
