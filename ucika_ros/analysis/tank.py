"""Tank-trial data: pose CSVs, two-marker video-tracking exports and summary YAMLs.

The formats are documented in ``docs/analysis.md``; in short:

Tank CSV (a pose time series)
    columns ``time`` (s), ``x``, ``y`` (m), ``yaw`` (rad), optional ``fin_angle`` (rad), in
    the standard frame (origin at the start, x forward along the initial heading, y left,
    z up). Units other than SI may be stated per column as a suffix (``x[mm]``,
    ``yaw[deg]``) or in a header comment (``# units: x=mm, y=mm, yaw=deg``). A record
    that does not start at the origin facing +x (``# frame: world``) is moved into the
    standard frame. Unknown units are an error.

Tracking export (two markers on the rigid hull, from video)
    columns ``time``, ``head_x``, ``head_y``, ``tail_x``, ``tail_y`` and optionally
    ``tip_x``, ``tip_y`` (a third marker on the caudal fin's trailing edge); units m, cm,
    mm or px (px needs ``# scale: S m/px`` or the ``scale=`` argument); ``# y_axis: down``
    for image coordinates. Position = a stated point on the tail->head segment (default the
    midpoint), heading = atan2(head - tail), unwrapped; the track is resampled to a uniform
    grid and smoothed (Savitzky-Golay or zero-phase Butterworth).

Summary YAML (measured quantities only)
    ``quantities: {name: {value, unit, source[, note]}}``; ``value: null`` records that a
    quantity was observed but not measured.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import TankDataError
from .trajectory import ODOM_FRAME, Trajectory

__all__ = [
    "TankDataError",
    "Measurement",
    "TankSummary",
    "read_tank_csv",
    "read_tracking_export",
    "read_tank_summary",
    "write_tank_csv",
    "load_tank",
    "smooth_series",
    "SUMMARY_QUANTITIES",
]

# unit -> (dimension, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6), "min": ("time", 60.0),
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "px": ("pixel", 1.0), "pixel": ("pixel", 1.0), "pixels": ("pixel", 1.0),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0), "degree": ("angle", math.pi / 180.0),
    "degrees": ("angle", math.pi / 180.0),
    "m/s": ("speed", 1.0), "cm/s": ("speed", 1e-2), "mm/s": ("speed", 1e-3),
    "hz": ("frequency", 1.0), "1/s": ("frequency", 1.0),
    "rad/s": ("frequency", 1.0 / (2.0 * math.pi)),  # an angular frequency, as a frequency in Hz
    "": ("dimensionless", 1.0), "1": ("dimensionless", 1.0), "-": ("dimensionless", 1.0),
}

_POSE_COLUMNS = {"time": "time", "x": "length", "y": "length", "yaw": "angle", "fin_angle": "angle"}
_TRACK_COLUMNS = {"time": "time", "head_x": "length", "head_y": "length", "tail_x": "length",
                  "tail_y": "length", "tip_x": "length", "tip_y": "length"}

#: Quantities a summary may hold: name -> (dimension, SI unit, meaning).
SUMMARY_QUANTITIES: dict[str, tuple[str, str, str]] = {
    "cruise_speed": ("speed", "m/s", "mean forward speed in the cruising window"),
    "transient_time": ("time", "s", "time to reach 95 % of the cruise speed"),
    "lateral_amplitude": ("length", "m", "amplitude of the sideways oscillation of the body"),
    "yaw_amplitude": ("angle", "rad", "swing of the heading about the mean course"),
    "fin_amplitude": ("angle", "rad", "amplitude of the caudal fin angle (relative to the body)"),
    "tail_beat_frequency": ("frequency", "Hz", "dominant frequency of the tail beat"),
    "tail_amplitude": ("length", "m", "peak-to-peak lateral excursion of the tail tip"),
    "strouhal": ("dimensionless", "", "St = f A_tail / U"),
}


def _unit(text: str, where: str) -> tuple[str, float]:
    key = text.strip().lower()
    if key not in _UNITS:
        raise TankDataError(f"{where}: unknown unit '{text.strip()}'; known units: "
                            + ", ".join(sorted(k for k in _UNITS if k)))
    return _UNITS[key]


# --------------------------------------------------------------------------- CSV parsing
@dataclass
class _Table:
    path: Path
    columns: list[str]                 # bare names, lower case
    units: dict[str, str]              # column -> unit text as stated ("" if none)
    data: dict[str, np.ndarray]
    lines: np.ndarray                  # physical line number of each data row
    header: dict[str, str] = field(default_factory=dict)   # "# key: value" comments


_SUFFIX = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:[\[(]\s*([^\])]*)\s*[\])])?\s*$")


def _read_table(path: str | Path, allow_missing: bool = False) -> _Table:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise TankDataError(f"cannot read tank file '{path}': {err.strerror}") from None
    header: dict[str, str] = {}
    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if ":" in body:
                key, _, value = body.partition(":")
                header[key.strip().lower()] = value.strip()
            continue
        rows.append((number, next(csv.reader([line]))))
    if not rows:
        raise TankDataError(f"{path}: no header row and no data")
    head_line, head = rows[0]
    columns, units = [], {}
    for cell in head:
        match = _SUFFIX.match(cell)
        if not match:
            raise TankDataError(f"{path}: line {head_line}: cannot read column name '{cell}'")
        name = match.group(1).lower()
        if name in columns:
            raise TankDataError(f"{path}: line {head_line}: column '{name}' appears twice")
        columns.append(name)
        units[name] = (match.group(2) or "").strip()
    # "# units: x=mm, y=mm, yaw=deg" or "# units: mm" (every length column).
    if "units" in header:
        for part in header["units"].split(","):
            part = part.strip()
            if not part:
                continue
            if "=" in part:
                col, _, unit = part.partition("=")
                col = col.strip().lower()
                if col not in columns:
                    raise TankDataError(f"{path}: '# units:' names column '{col}', which the file does not have")
                if units[col] and units[col] != unit.strip():
                    raise TankDataError(
                        f"{path}: column '{col}' is stated in '{units[col]}' and in '{unit.strip()}'")
                units[col] = unit.strip()
            else:
                header["_length_unit"] = part
    data_rows = rows[1:]
    if not data_rows:
        raise TankDataError(f"{path}: no data rows after the header (line {head_line})")
    lines = np.array([n for n, _ in data_rows])
    values = np.full((len(data_rows), len(columns)), np.nan)
    for r, (number, cells) in enumerate(data_rows):
        if len(cells) != len(columns):
            raise TankDataError(f"{path}: line {number}: {len(cells)} fields, the header has {len(columns)}")
        for c, cell in enumerate(cells):
            cell = cell.strip()
            try:
                value = float(cell) if cell else math.nan
            except ValueError:
                raise TankDataError(
                    f"{path}: line {number}, column '{columns[c]}': '{cell}' is not a number") from None
            if not math.isfinite(value) and not allow_missing:
                raise TankDataError(
                    f"{path}: line {number}, column '{columns[c]}': missing or not finite ('{cell}')")
            values[r, c] = value
    data = {name: values[:, c] for c, name in enumerate(columns)}
    return _Table(path, columns, units, data, lines, header)


def _convert(table: _Table, wanted: Mapping[str, str], required: tuple[str, ...],
             default_units: Mapping[str, str], scale: float | None = None) -> dict[str, np.ndarray]:
    """The wanted columns converted to SI; errors name the column."""
    path = table.path
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise TankDataError(f"{path}: missing column(s) {', '.join(repr(m) for m in missing)}; "
                            f"the header has {', '.join(table.columns)}")
    out = {}
    for name, dimension in wanted.items():
        if name not in table.columns:
            continue
        unit = table.units.get(name) or (table.header.get("_length_unit", "") if dimension == "length" else "")
        unit = unit or default_units.get(dimension, "")
        dim, factor = _unit(unit, f"{path}: column '{name}'")
        if dim == "pixel" and dimension == "length":
            if scale is None:
                raise TankDataError(f"{path}: column '{name}' is in px but no scale (m/px) is given "
                                    "('# scale: S m/px' or scale=)")
            factor = scale
        elif dim != dimension:
            raise TankDataError(f"{path}: column '{name}' needs a unit of {dimension}, got '{unit}' ({dim})")
        out[name] = table.data[name] * factor
    return out


def _check_time(path: Path, time: np.ndarray, lines: np.ndarray) -> None:
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        word = "repeats" if steps[i - 1] == 0 else "goes backwards"
        raise TankDataError(f"{path}: line {lines[i]}: time {word} ({time[i - 1]:g} -> {time[i]:g} s)")
    if time.size < 3:
        raise TankDataError(f"{path}: only {time.size} samples; a trial needs many more")


def _scale_from_header(table: _Table, scale: float | None) -> float | None:
    if scale is not None:
        return float(scale)
    text = table.header.get("scale")
    if text is None:
        return None
    match = re.match(r"^\s*([-+0-9.eE]+)\s*(\S*)\s*$", text)
    if not match:
        raise TankDataError(f"{table.path}: cannot read '# scale: {text}' (expected e.g. '0.001 m/px')")
    value = float(match.group(1))
    unit = (match.group(2) or "m/px").lower()
    per = {"m/px": 1.0, "cm/px": 1e-2, "mm/px": 1e-3}
    if unit not in per:
        raise TankDataError(f"{table.path}: unknown scale unit '{unit}' (use m/px, cm/px or mm/px)")
    if not value > 0:
        raise TankDataError(f"{table.path}: scale must be positive, got {value}")
    return value * per[unit]


# --------------------------------------------------------------------------- readers
def read_tank_csv(path: str | Path, smooth: str | None = None, window_s: float = 0.25,
                  cutoff_hz: float = 5.0, rate: float | None = None) -> Trajectory:
    """Read a pose CSV (``time, x, y, yaw[, fin_angle]``) into a standard-frame Trajectory.

    ``smooth`` (``savgol`` or ``butter``, see :func:`smooth_series`) first resamples the
    record onto a uniform grid (``rate``, default the median rate) and smooths every series;
    the default is to keep the samples as they are.
    """
    table = _read_table(path)
    si = _convert(table, _POSE_COLUMNS, ("time", "x", "y", "yaw"),
                  {"time": "s", "length": "m", "angle": "rad"})
    _check_time(table.path, si["time"], table.lines)
    traj = Trajectory(t=si["time"], x=si["x"], y=si["y"], yaw=np.unwrap(si["yaw"]),
                      fin_angle=si.get("fin_angle"), frame=ODOM_FRAME,
                      source=f"tank CSV {table.path.name}", meta={"header": dict(table.header)})
    frame = table.header.get("frame", "start").lower()
    if frame.startswith("world"):
        # As for tracking exports: x along the mean heading of the first 0.25 s.
        first = traj.t <= traj.t[0] + 0.25
        traj = traj.to_start_frame(heading=float(np.mean(traj.yaw[first])))
    elif not frame.startswith(("start", "odom")):
        raise TankDataError(f"{table.path}: unknown '# frame: {frame}' (use 'start' or 'world')")
    if smooth not in (None, "none", ""):
        uniform = traj.resample(rate)
        fs = 1.0 / uniform.dt
        values = {k: smooth_series(v, fs, smooth, window_s=window_s, cutoff_hz=cutoff_hz)
                  for k, v in uniform.series().items()}
        traj = Trajectory(t=uniform.t, frame=traj.frame, source=traj.source,
                          meta={**traj.meta, "smooth": smooth}, **values)
    return traj


def write_tank_csv(traj: Trajectory, path: str | Path, comment: str = "") -> Path:
    """Write a Trajectory as a tank CSV (SI units stated as column suffixes)."""
    path = Path(path)
    cols = [("time[s]", traj.t), ("x[m]", traj.x), ("y[m]", traj.y), ("yaw[rad]", traj.yaw)]
    if traj.has_fin:
        cols.append(("fin_angle[rad]", traj.fin_angle))
    with path.open("w", newline="") as handle:
        handle.write("# ucika tank trial; frame: origin at the start, x forward, y left, z up\n")
        if comment:
            for line in comment.splitlines():
                handle.write(f"# {line}\n")
        writer = csv.writer(handle)
        writer.writerow([c for c, _ in cols])
        for row in zip(*(v for _, v in cols)):
            writer.writerow([f"{v:.9g}" for v in row])
    return path


def smooth_series(values: np.ndarray, rate: float, method: str | None = "savgol",
                  window_s: float = 0.25, polyorder: int = 3, cutoff_hz: float = 5.0,
                  order: int = 4) -> np.ndarray:
    """Smooth a uniformly sampled series: Savitzky-Golay, zero-phase Butterworth, or nothing.

    ``savgol``: polynomial of ``polyorder`` over ``window_s`` seconds (odd sample count);
    ``butter``: low-pass of ``order`` at ``cutoff_hz`` run forwards and backwards (filtfilt).
    """
    from scipy.signal import butter, filtfilt, savgol_filter

    values = np.asarray(values, float)
    if method in (None, "none", ""):
        return values.copy()
    if method == "savgol":
        window = int(round(window_s * rate)) | 1
        window = max(window, polyorder + 2 | 1)
        if window > values.size:
            raise TankDataError(f"smoothing window of {window} samples is longer than the track ({values.size})")
        return savgol_filter(values, window, polyorder)
    if method == "butter":
        nyquist = 0.5 * rate
        if not 0 < cutoff_hz < nyquist:
            raise TankDataError(f"cut-off {cutoff_hz} Hz must lie below the Nyquist frequency {nyquist:g} Hz")
        b, a = butter(order, cutoff_hz / nyquist)
        padlen = 3 * max(len(a), len(b))
        if values.size <= padlen:
            raise TankDataError(f"track of {values.size} samples is too short to filter")
        return filtfilt(b, a, values)
    raise TankDataError(f"unknown smoothing method '{method}' (savgol, butter or none)")


def read_tracking_export(path: str | Path, scale: float | None = None, point: float | str | None = None,
                         y_axis: str | None = None, rate: float | None = None,
                         smooth: str | None = "savgol", window_s: float = 0.25, cutoff_hz: float = 5.0,
                         drop_missing: bool = False) -> Trajectory:
    """Read a two-marker video track and turn it into a standard-frame Trajectory.

    * ``point``: where on the tail->head segment the reference point lies, as a fraction
      (0 = tail marker, 1 = head marker; ``"midpoint"`` = 0.5, the default); header
      ``# point: 0.6``.
    * ``scale``: metres per pixel for px columns (overrides ``# scale:``).
    * ``y_axis``: ``"up"`` (default) or ``"down"`` for image coordinates (y flipped).
    * ``rate``: resampling rate [Hz]; default the median frame rate. Frames may be uneven.
    * ``smooth``, ``window_s``, ``cutoff_hz``: see :func:`smooth_series` (applied to the
      marker coordinates before the heading is formed).
    * ``drop_missing``: rows with a missing marker are dropped (and interpolated over)
      instead of raising.

    Heading = atan2(head - tail), unwrapped; the result is rotated so that x lies along the
    initial heading (mean of the first 0.25 s) and the origin is the first position.
    """
    table = _read_table(path, allow_missing=True)
    scale = _scale_from_header(table, scale)
    si = _convert(table, _TRACK_COLUMNS, ("time", "head_x", "head_y", "tail_x", "tail_y"),
                  {"time": "s", "length": "m"}, scale=scale)
    names = [c for c in _TRACK_COLUMNS if c in si]
    stack = np.vstack([si[c] for c in names])
    finite = np.all(np.isfinite(stack), axis=0)
    if not np.isfinite(si["time"]).all():
        bad = int(np.flatnonzero(~np.isfinite(si["time"]))[0])
        raise TankDataError(f"{table.path}: line {table.lines[bad]}, column 'time': missing or not finite")
    if not finite.all():
        if not drop_missing:
            bad = int(np.flatnonzero(~finite)[0])
            col = next(c for c in names if not np.isfinite(si[c][bad]))
            raise TankDataError(f"{table.path}: line {table.lines[bad]}, column '{col}': missing or not finite "
                                "(drop_missing=True interpolates over lost frames)")
        si = {c: v[finite] for c, v in si.items()}
        lines = table.lines[finite]
    else:
        lines = table.lines
    _check_time(table.path, si["time"], lines)
    if ("tip_x" in si) != ("tip_y" in si):
        raise TankDataError(f"{table.path}: columns 'tip_x' and 'tip_y' must come together")

    axis = (y_axis or table.header.get("y_axis", "up")).lower()
    if axis not in ("up", "down"):
        raise TankDataError(f"{table.path}: y_axis must be 'up' or 'down', got '{axis}'")
    if axis == "down":
        for c in ("head_y", "tail_y", "tip_y"):
            if c in si:
                si[c] = -si[c]
    where = point if point is not None else table.header.get("point", "midpoint")
    if isinstance(where, str):
        where = 0.5 if where.strip().lower() in ("midpoint", "mid", "middle") else _float(where, table.path)
    if not 0.0 <= float(where) <= 1.5:
        raise TankDataError(f"{table.path}: point {where} must be a fraction of tail->head (0..1)")
    frac = float(where)

    t = si["time"]
    fs = float(rate) if rate is not None else 1.0 / float(np.median(np.diff(t)))
    n = int(math.floor((t[-1] - t[0]) * fs + 1e-9)) + 1
    grid = t[0] + np.arange(n) / fs
    smoothed = {}
    for c in names:
        if c == "time":
            continue
        smoothed[c] = smooth_series(np.interp(grid, t, si[c]), fs, smooth, window_s=window_s, cutoff_hz=cutoff_hz)
    hx, hy, tx, ty = (smoothed[c] for c in ("head_x", "head_y", "tail_x", "tail_y"))
    length = np.hypot(hx - tx, hy - ty)
    if np.any(length <= 0):
        bad = int(np.flatnonzero(length <= 0)[0])
        raise TankDataError(f"{table.path}: head and tail markers coincide at t = {grid[bad]:g} s")
    heading = np.unwrap(np.arctan2(hy - ty, hx - tx))
    px = tx + frac * (hx - tx)
    py = ty + frac * (hy - ty)
    traj = Trajectory(
        t=grid, x=px, y=py, yaw=heading,
        tail_x=smoothed.get("tip_x"), tail_y=smoothed.get("tip_y"),
        frame="tracking", source=f"tracking export {table.path.name}",
        meta={"header": dict(table.header), "point": frac, "rate": fs, "smooth": smooth,
              "marker_distance": float(np.median(length))})
    first = grid <= grid[0] + 0.25
    return traj.to_start_frame(heading=float(np.mean(heading[first])))


def _float(text: str, path: Path) -> float:
    try:
        return float(text)
    except ValueError:
        raise TankDataError(f"{path}: '{text}' is not a number") from None


# --------------------------------------------------------------------------- summaries
@dataclass(frozen=True)
class Measurement:
    """One measured quantity: value in SI units (or None if only observed), source, note."""

    name: str
    value: float | None
    unit: str            # the SI unit of ``value``
    source: str
    stated_value: float | None = None
    stated_unit: str = ""
    note: str = ""


@dataclass
class TankSummary:
    path: Path | None
    quantities: dict[str, Measurement]
    source: str = ""
    description: str = ""

    def values(self) -> dict[str, float | None]:
        return {k: m.value for k, m in self.quantities.items()}


def read_tank_summary(path: str | Path) -> TankSummary:
    """Read a summary YAML of measured quantities (see the module docstring)."""
    import yaml

    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except OSError as err:
        raise TankDataError(f"cannot read tank summary '{path}': {err.strerror}") from None
    except yaml.YAMLError as err:
        raise TankDataError(f"{path}: not valid YAML: {err}") from None
    if not isinstance(tree, Mapping) or not isinstance(tree.get("quantities"), Mapping):
        raise TankDataError(f"{path}: expected a mapping with a 'quantities' mapping")
    default_source = str(tree.get("source", "") or "")
    out: dict[str, Measurement] = {}
    for name, entry in tree["quantities"].items():
        where = f"{path}: quantity '{name}'"
        if name not in SUMMARY_QUANTITIES:
            raise TankDataError(f"{where}: not a known measured quantity; known: {', '.join(SUMMARY_QUANTITIES)}")
        if not isinstance(entry, Mapping):
            raise TankDataError(f"{where}: expected a mapping with value, unit and source")
        for key in ("value", "unit"):
            if key not in entry:
                raise TankDataError(f"{where}: missing '{key}'")
        source = str(entry.get("source") or default_source)
        if not source:
            raise TankDataError(f"{where}: missing 'source'")
        dimension, si_unit, _ = SUMMARY_QUANTITIES[name]
        unit_text = "" if entry["unit"] is None else str(entry["unit"])
        dim, factor = _unit(unit_text, f"{where}, unit")
        if dim != dimension:
            raise TankDataError(f"{where}: unit '{unit_text}' is a {dim}, expected a {dimension} ({si_unit})")
        raw = entry["value"]
        if raw is None:
            value = None
        elif isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
            raise TankDataError(f"{where}: value {raw!r} is not a finite number (or null)")
        else:
            value = float(raw) * factor
        out[name] = Measurement(name, value, si_unit, source, None if raw is None else float(raw),
                                unit_text, str(entry.get("note", "") or ""))
    return TankSummary(path, out, default_source, str(tree.get("description", "") or ""))


# --------------------------------------------------------------------------- dispatch
def load_tank(path: str | Path, **kwargs: Any) -> Trajectory | TankSummary:
    """Read any tank file: a summary YAML, a tracking export or a pose CSV (by content)."""
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return read_tank_summary(path)
    if not path.is_file():
        raise TankDataError(f"tank file '{path}' does not exist")
    head = ""
    for line in path.read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            head = line.lower()
            break
    if "head_x" in head:
        return read_tracking_export(path, **kwargs)
    tracking_only = sorted(set(kwargs) - {"smooth", "window_s", "cutoff_hz", "rate"})
    if tracking_only:
        raise TankDataError(f"{path}: options {tracking_only} apply to tracking exports only")
    return read_tank_csv(path, **kwargs)
