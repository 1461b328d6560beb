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
import warnings as warnings_module
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .assignments import split_assignments
from .errors import AnalysisError, TankDataError
from .trajectory import ODOM_FRAME, Trajectory, TrajectoryError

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
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "min": ("time", 60.0),
    "m": ("length", 1.0),
    "cm": ("length", 1e-2),
    "mm": ("length", 1e-3),
    "px": ("pixel", 1.0),
    "pixel": ("pixel", 1.0),
    "pixels": ("pixel", 1.0),
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "degree": ("angle", math.pi / 180.0),
    "degrees": ("angle", math.pi / 180.0),
    "m/s": ("speed", 1.0),
    "cm/s": ("speed", 1e-2),
    "mm/s": ("speed", 1e-3),
    "hz": ("frequency", 1.0),
    "1/s": ("frequency", 1.0),
    "rad/s": ("frequency", 1.0 / (2.0 * math.pi)),  # an angular frequency, as a frequency in Hz
    "": ("dimensionless", 1.0),
    "1": ("dimensionless", 1.0),
    "-": ("dimensionless", 1.0),
}

_POSE_COLUMNS = {"time": "time", "x": "length", "y": "length", "yaw": "angle", "fin_angle": "angle"}
_TRACK_COLUMNS = {
    "time": "time",
    "head_x": "length",
    "head_y": "length",
    "tail_x": "length",
    "tail_y": "length",
    "tip_x": "length",
    "tip_y": "length",
}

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
        raise TankDataError(
            f"{where}: unknown unit '{show(text.strip())}'; known units: "
            + ", ".join(sorted(k for k in _UNITS if k))
        )
    return _UNITS[key]


# --------------------------------------------------------------------------- CSV parsing
@dataclass
class _Table:
    path: Path
    columns: list[str]  # bare names, lower case
    units: dict[str, str]  # column -> unit text as stated ("" if none)
    data: dict[str, np.ndarray]
    lines: np.ndarray  # physical line number of each data row
    header: dict[str, str] = field(default_factory=dict)  # "# key: value" comments
    delimiter: str | None = ","
    warnings: list[str] = field(default_factory=list)


_SUFFIX = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:[\[(]\s*([^\])]*)\s*[\])])?\s*$")
_DELIMITERS = {",": "comma", ";": "semicolon", "\t": "tab"}


def _read_bytes(path: Path) -> bytes:
    """The file's bytes as UTF-8 (a byte-order mark dropped, UTF-16 converted)."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise TankDataError(f"cannot read tank file '{path}': {err.strerror}") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        return raw[3:]  # the byte-order mark spreadsheet programs write
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            return raw.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise TankDataError(f"{path}: not a text file (a broken UTF-16 export)") from None
    return raw


def _decode_line(path: Path, line: bytes) -> str:
    try:
        return line.decode("utf-8")
    except UnicodeDecodeError as err:
        if b"\x00" in line:
            raise TankDataError(
                f"{path}: not a text file (byte {err.start} of a line is not UTF-8); "
                "export the track as CSV text"
            ) from None
        return line.decode("cp1252", errors="replace")


def _split_header(
    path: Path, raw: bytes, pos: int = 0, number: int = 0
) -> tuple[dict[str, str], int, str | None, int]:
    """Leading ``# key: value`` comments, and the first other line: (header, number, line, offset after)."""
    header: dict[str, str] = {}
    size = len(raw)
    while pos < size:
        end = raw.find(b"\n", pos)
        end = size if end < 0 else end
        line = _decode_line(path, raw[pos:end]).rstrip("\r")
        number += 1
        pos = end + 1
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if ":" in body:
                key, _, value = body.partition(":")
                header[key.strip().lower()] = value.strip()
            continue
        return header, number, line, pos
    return header, number, None, size


def show(text: str, limit: int = 60) -> str:
    """File text for an error message: control and binary characters escaped, cut to ``limit``."""
    text = str(text)
    cut = text[:limit]
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in cut)
    return out + ("..." if len(text) > limit else "")


def _delimiter(line: str) -> str | None:
    """The field separator of a line: semicolon or tab when present (a decimal comma is then
    a decimal point), else comma, else whitespace."""
    for d in (";", "\t"):
        if d in line:
            cells = line.split(d)
            # "0,25;1,5" is two cells with decimal commas; "a,b,c;d" is a comma line.
            if len(cells) >= 2 and all(c.count(",") <= 1 for c in cells):
                return d
    counts = {d: line.count(d) for d in _DELIMITERS}
    best = max(counts, key=counts.get)
    return best if counts[best] else None


def _decimal_commas(raw: bytes, offset: int, delimiter: str | None) -> bytes:
    """With ';' or tab separators a comma anywhere in the data is a decimal comma."""
    if delimiter in (";", "\t") and raw.find(b",", offset) >= 0:
        return raw[:offset] + raw[offset:].replace(b",", b".")
    return raw


def _split_cells(
    line: str, delimiter: str | None, path: Path | None = None, number: int | None = None
) -> list[str]:
    if delimiter is None:
        return line.split()
    try:
        return [c.strip().strip('"').strip("'") for c in next(csv.reader([line], delimiter=delimiter))]
    except csv.Error as err:
        where = f"{path}: line {number}: " if path is not None else ""
        raise TankDataError(f"{where}cannot split the line into cells ({err}): not a tank CSV") from None


def _data_lines(body: bytes, first: int) -> np.ndarray:
    """Physical line numbers of the data rows of ``body`` (blank and comment lines skipped)."""
    return np.array(
        [
            n
            for n, line in enumerate(body.split(b"\n"), start=first)
            if line.strip() and not line.lstrip().startswith(b"#")
        ],
        dtype=np.int64,
    )


#: Most columns a tank CSV may have (a pose CSV needs 4-5, a tracker's export a few dozen).
MAX_COLUMNS = 4096


def _format_hint(cells: list[str]) -> str:
    """A hint when a header looks like another tool's export (DeepLabCut, SLEAP)."""
    lowered = [c.strip().lower() for c in cells]
    if lowered and lowered[0] == "scorer":
        return "; this is a DeepLabCut CSV: read it with --format dlc (markers named by body part)"
    if "instance.score" in lowered or "track" in lowered and any(c.endswith(".x") for c in lowered):
        return "; this is a SLEAP analysis CSV: read it with --format sleap (markers named by node)"
    return ""


#: Bytes per block when a file with empty cells is read again (numpy's reader on each block).
_BLOCK_BYTES = 1 << 22


def _parse_blocks_with_empty_cells(
    raw: bytes, start: int, delimiter: str, usecols: list[int]
) -> np.ndarray | None:
    """The numbers of ``raw[start:]`` with empty cells read as NaN, parsed in blocks of whole
    lines (``_BLOCK_BYTES``) so that only one block's rewritten copy exists at a time; None if
    some cell is still not a number."""
    import io
    import warnings

    d = re.escape(delimiter).encode()
    inner = re.compile(rb"%s[ \t]*(?=%s|$)" % (d, d), flags=re.M)
    leading = re.compile(rb"^[ \t]*(?=%s)" % d, flags=re.M)
    blocks = []
    pos, end = start, len(raw)
    while pos < end:
        stop = raw.find(b"\n", min(pos + _BLOCK_BYTES, end))
        stop = end if stop < 0 else stop + 1
        block = leading.sub(b"nan", inner.sub(delimiter.encode() + b"nan", raw[pos:stop]))
        pos = stop
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # a block of comment lines only
                part = np.loadtxt(
                    io.BytesIO(block),
                    delimiter=delimiter,
                    comments="#",
                    usecols=usecols,
                    ndmin=2,
                    dtype=float,
                    encoding="latin-1",
                )
        except ValueError:
            return None
        if part.size:
            blocks.append(part)
    if not blocks:
        return np.empty((0, len(usecols)))
    return np.concatenate(blocks) if len(blocks) > 1 else blocks[0]


def _parse_numbers(
    path: Path,
    raw: bytes,
    first_line: int,
    delimiter: str | None,
    names: list[str],
    usecols: list[int],
    allow_missing: bool,
    width: int,
    shape: str = "the header has",
    warnings: list[str] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The numeric block of the wanted columns from line ``first_line`` of ``raw`` on.

    A last row with fewer fields than the others (a file cut off while it was written) is
    dropped, with a line in ``warnings``.

    Returns (values[rows, cols], physical line numbers). The fast path is numpy's C reader
    (``loadtxt``) on the bytes, without copying them; empty cells are read as NaN. Anything
    it cannot read is parsed again line by line, slowly, to name the line and column at fault.
    """
    import io

    if b"\r" in raw:
        raw = raw.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    skip = first_line - 1
    start = 0
    for _ in range(skip):
        newline = raw.find(b"\n", start)
        if newline < 0:  # the file ends within its header rows: no data row
            start = len(raw)
            break
        start = newline + 1
    end = len(raw)
    while end > start and raw[end - 1] in b"\n \t":
        end -= 1
    last = raw.rfind(b"\n", start, end) + 1
    if last > start:
        tail = raw[last:end].decode("latin-1")
        if tail.strip() and not tail.lstrip().startswith("#"):
            fields = tail.split() if delimiter is None else tail.split(delimiter)
            if len(fields) < width:
                number = first_line + raw.count(b"\n", start, last)
                raw, end = raw[:last], last
                if warnings is not None:
                    warnings.append(
                        f"{path}: line {number} has {len(fields)} of {width} fields (the file was cut "
                        "off while it was written?): that last row is dropped"
                    )
    simple = raw.find(b"#", start) < 0 and raw.find(b"\n\n", start, end) < 0
    text = raw
    values = None
    for attempt in range(2):
        try:
            # latin-1 never fails: the numbers are ASCII, other columns are not parsed. No
            # data row is told below in one line, not by numpy's warning as well.
            with warnings_module.catch_warnings():
                warnings_module.filterwarnings("ignore", "loadtxt: input contained no data", UserWarning)
                values = np.loadtxt(
                    io.BytesIO(text),
                    delimiter=delimiter,
                    comments="#",
                    usecols=usecols,
                    skiprows=skip,
                    ndmin=2,
                    dtype=float,
                    encoding="latin-1",
                )
            break
        except ValueError:
            if attempt or delimiter is None:
                break
            # Empty cells (a tracker's lost frames) as NaN, then try once more, block by block:
            # a rewritten copy of the whole file would double the reader's peak memory.
            values = _parse_blocks_with_empty_cells(raw, start, delimiter, usecols)
            break
    del text
    if values is None:
        _diagnose(path, raw[start:], first_line, delimiter, names, usecols, width, shape)
        raise TankDataError(f"{path}: cannot read the numbers after line {first_line - 1}")
    if values.shape[0] == 0:
        raise TankDataError(f"{path}: no data rows after the header (line {first_line - 1})")
    if (
        delimiter is not None
        and simple
        and raw.count(delimiter.encode(), start) != values.shape[0] * (width - 1)
    ):
        # Some row has more fields than the header (the C reader ignores the extra ones).
        _diagnose(path, raw[start:], first_line, delimiter, names, usecols, width, shape)
    if simple:
        lines = first_line + np.arange(values.shape[0])
    else:
        lines = _data_lines(raw[start:], first_line)
    if lines.size != values.shape[0]:
        lines = first_line + np.arange(values.shape[0])
    if not allow_missing:
        bad = ~np.isfinite(values)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise TankDataError(
                f"{path}: line {lines[r]}, column '{names[c]}': missing or not finite ({values[r, c]!r})"
            )
    return values, lines


def _diagnose(
    path: Path,
    body: bytes,
    first_line: int,
    delimiter: str | None,
    names: list[str],
    usecols: list[int],
    width: int,
    shape: str = "the header has",
) -> None:
    """Find and report the first row the fast reader refused (field count or a non-number)."""
    for number, raw_line in enumerate(body.split(b"\n"), start=first_line):
        line = raw_line.decode("latin-1").rstrip("\r")
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = _split_cells(line, delimiter, path, number)
        if len(cells) != width:
            raise TankDataError(f"{path}: line {number}: {len(cells)} fields, {shape} {width}")
        for name, col in zip(names, usecols):
            cell = cells[col].strip()
            if not cell:
                continue
            try:
                float(cell)
            except ValueError:
                hint = ""
                if "," in cell and delimiter != ",":
                    hint = " (a decimal comma? the reader accepts it with ';' or tab separators)"
                raise TankDataError(
                    f"{path}: line {number}, column '{show(name)}': '{show(cell)}' is not a number{hint}"
                ) from None


def _read_table(
    path: str | Path,
    allow_missing: bool = False,
    wanted: Mapping[str, str] | None = None,
    columns: Mapping[str, str] | None = None,
    units: str | None = None,
) -> _Table:
    """Read a CSV with a header row: the ``wanted`` columns (all if None), renamed by ``columns``.

    Separators: comma, semicolon or tab (found from the header row; a decimal comma is read
    with ';' or tab separators); a UTF-8 byte-order mark is ignored; columns not wanted are
    not parsed (text columns are fine). ``columns`` maps our names to the file's
    (``{"time": "t", "x": "x_pos"}``). ``units`` (``--units``) is read as one more
    ``# units:`` line (``"x=mm,y=mm,yaw=deg"`` or ``"mm"``), for a file one cannot edit.
    """
    path = Path(path)
    raw = _read_bytes(path)
    header, head_line, head, offset = _split_header(path, raw)
    if units:
        header["units"] = f"{header['units']},{units}" if header.get("units") else units
    if head is None:
        raise TankDataError(f"{path}: no header row and no data")
    delimiter = _delimiter(head)
    cells = _split_cells(head, delimiter, path, head_line)
    if len(cells) > MAX_COLUMNS:
        raise TankDataError(
            f"{path}: line {head_line}: {len(cells)} columns (at most {MAX_COLUMNS}): not a tank CSV"
        )
    file_names, units = [], {}
    seen: set[str] = set()
    for cell in cells:
        match = _SUFFIX.match(cell)
        if not match:
            try:
                float(cell)
            except ValueError:
                raise TankDataError(
                    f"{path}: line {head_line}: cannot read column name '{show(cell)}'" + _format_hint(cells)
                ) from None
            raise TankDataError(
                f"{path}: line {head_line} holds numbers, not column names: a file without a "
                "header row is read with --format markers (raw x,y marker pairs), or add a "
                "header row such as 'time,x,y,yaw'"
            )
        name = match.group(1).lower()
        if name in seen:
            raise TankDataError(
                f"{path}: line {head_line}: column '{show(name)}' appears twice" + _format_hint(cells)
            )
        seen.add(name)
        file_names.append(name)
        units[name] = (match.group(2) or "").strip()
    # --columns: our name -> the file's name.
    rename = {}
    for ours, theirs in (columns or {}).items():
        theirs_l = theirs.strip().lower()
        if theirs_l not in file_names:
            raise TankDataError(
                f"{path}: --columns maps '{ours}' to '{theirs}', which the file does not have; "
                f"its columns: {', '.join(file_names)}"
            )
        rename[theirs_l] = ours.strip().lower()
    names = [rename.get(n, n) for n in file_names]
    if rename:
        # A file column that has our name but was mapped away is no longer that quantity.
        taken = set(rename.values())
        names = [
            n if (n not in taken or file_names[i] in rename) else f"{n} (unmapped)"
            for i, n in enumerate(names)
        ]
    units = {rename.get(k, k): v for k, v in units.items()}
    # "# units: x=mm, y=mm, yaw=deg" or "# units: mm" (every length column).
    if "units" in header:
        for part in header["units"].split(","):
            part = part.strip()
            if not part:
                continue
            if "=" in part:
                col, _, unit = part.partition("=")
                col = col.strip().lower()
                col = rename.get(col, col)
                if col not in names:
                    raise TankDataError(
                        f"{path}: '# units:' names column '{col}', which the file does not have"
                    )
                if units.get(col) and units[col] != unit.strip():
                    raise TankDataError(
                        f"{path}: column '{col}' is stated in '{units[col]}' and in '{unit.strip()}'"
                    )
                units[col] = unit.strip()
            else:
                header["_length_unit"] = part
    keep = [i for i, n in enumerate(names) if wanted is None or n in wanted]
    raw = _decimal_commas(raw, offset, delimiter)
    if not raw[offset : offset + 65536].strip() and not raw[offset:].strip():
        raise TankDataError(f"{path}: no data rows after the header (line {head_line})")
    if not keep:
        return _Table(path, names, units, {}, np.zeros(0, dtype=np.int64), header)
    kept = [names[i] for i in keep]
    warnings: list[str] = []
    values, lines = _parse_numbers(
        path, raw, head_line + 1, delimiter, kept, keep, allow_missing, len(names), warnings=warnings
    )
    del raw
    data = {name: values[:, c] for c, name in enumerate(kept)}
    return _Table(path, names, units, data, lines, header, delimiter, warnings)


def _convert(
    table: _Table,
    wanted: Mapping[str, str],
    required: tuple[str, ...],
    default_units: Mapping[str, str],
    scale: float | None = None,
) -> dict[str, np.ndarray]:
    """The wanted columns converted to SI; errors name the column."""
    path = table.path
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise TankDataError(
            f"{path}: missing column(s) {', '.join(repr(m) for m in missing)}; "
            f"the header has {', '.join(table.columns)}; name the file's columns with "
            f"--columns {','.join(m + '=THEIRS' for m in missing)}"
        )
    out = {}
    for name, dimension in wanted.items():
        if name not in table.columns:
            continue
        unit = table.units.get(name) or (
            table.header.get("_length_unit", "") if dimension == "length" else ""
        )
        unit = unit or default_units.get(dimension, "")
        dim, factor = _unit(unit, f"{path}: column '{name}'")
        if dim == "pixel" and dimension == "length":
            if scale is None:
                raise TankDataError(
                    f"{path}: column '{name}' is in px but no scale (m/px) is given "
                    "('# scale: S m/px' or scale=)"
                )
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
    try:
        value = float(match.group(1)) if match else None
    except ValueError:  # the pattern matched something like 'e' or '--'
        value = None
    if value is None:
        raise TankDataError(f"{table.path}: cannot read '# scale: {show(text)}' (expected e.g. '0.001 m/px')")
    unit = (match.group(2) or "m/px").lower()
    per = {"m/px": 1.0, "cm/px": 1e-2, "mm/px": 1e-3}
    if unit not in per:
        raise TankDataError(f"{table.path}: unknown scale unit '{unit}' (use m/px, cm/px or mm/px)")
    if not value > 0:
        raise TankDataError(f"{table.path}: scale must be positive, got {value}")
    return value * per[unit]


# --------------------------------------------------------------------------- readers
def parse_columns(text: str | Mapping[str, str] | None) -> dict[str, str]:
    """``"time=t,x=x_pos"`` -> {"time": "t", "x": "x_pos"} (our name = the file's column)."""
    if not text:
        return {}
    if isinstance(text, Mapping):
        items = list(text.items())
    else:
        try:
            items = split_assignments(text, "--columns", "OURS=THEIRS, e.g. time=t,x=x_pos")
        except AnalysisError as err:
            raise TankDataError(str(err)) from None
    known = set(_POSE_COLUMNS) | set(_TRACK_COLUMNS)
    out = {}
    for ours, theirs in items:
        if ours.lower() not in known:
            raise TankDataError(
                f"--columns names '{ours}', which is not a column the readers use; "
                f"known: {', '.join(sorted(known))}"
            )
        out[ours.lower()] = theirs
    return out


def course_heading(t: np.ndarray, x: np.ndarray, y: np.ndarray, fallback: float = 0.0) -> float:
    """Direction of the least-squares mean velocity over the record [rad] (the mean course)."""
    tc = t - t.mean()
    denom = float(tc @ tc)
    if denom <= 0:
        return fallback
    vx, vy = float(tc @ (x - x.mean())) / denom, float(tc @ (y - y.mean())) / denom
    if math.hypot(vx, vy) * (t[-1] - t[0]) < 1e-9:
        return fallback
    return math.atan2(vy, vx)


def _to_course_frame(traj: Trajectory) -> Trajectory:
    """Origin at the first position, x along the mean course over the whole record."""
    psi = course_heading(traj.t, traj.x, traj.y, fallback=float(np.mean(traj.yaw)))
    out = traj.to_start_frame(heading=psi)
    out.meta["frame_heading"] = psi
    return out


def _frame_of(table: _Table, traj: Trajectory) -> Trajectory:
    frame = table.header.get("frame", "start").lower()
    if frame.startswith("world"):
        return _to_course_frame(traj)
    if not frame.startswith(("start", "odom")):
        raise TankDataError(f"{table.path}: unknown '# frame: {frame}' (use 'start' or 'world')")
    return traj


def read_tank_csv(
    path: str | Path,
    smooth: str | None = None,
    window_s: float = 0.25,
    cutoff_hz: float = 5.0,
    rate: float | None = None,
    columns: Mapping[str, str] | str | None = None,
    units: str | None = None,
) -> Trajectory:
    """Read a pose CSV (``time, x, y, yaw[, fin_angle]``) into a standard-frame Trajectory.

    ``smooth`` (``savgol`` or ``butter``, see :func:`smooth_series`) first resamples the
    record onto a uniform grid (``rate``, default the median rate) and smooths every series;
    the default is to keep the samples as they are. ``columns`` maps our column names to the
    file's (``"time=t,x=x_pos"``); other columns are ignored. ``units``: as a ``# units:``
    line (``"x=mm,y=mm,yaw=deg"``).
    """
    table = _read_table(path, wanted=_POSE_COLUMNS, columns=parse_columns(columns), units=units)
    si = _convert(
        table, _POSE_COLUMNS, ("time", "x", "y", "yaw"), {"time": "s", "length": "m", "angle": "rad"}
    )
    _check_time(table.path, si["time"], table.lines)
    traj = Trajectory(
        t=si["time"],
        x=si["x"],
        y=si["y"],
        yaw=np.unwrap(si["yaw"]),
        fin_angle=si.get("fin_angle"),
        frame=ODOM_FRAME,
        source=f"tank CSV {table.path.name}",
        meta={"header": dict(table.header), "warnings": list(table.warnings)},
    )
    traj = _frame_of(table, traj)
    if smooth not in (None, "none", ""):
        uniform = traj.resample(rate)
        fs = 1.0 / uniform.dt
        values = {
            k: smooth_series(v, fs, smooth, window_s=window_s, cutoff_hz=cutoff_hz)
            for k, v in uniform.series().items()
        }
        traj = Trajectory(
            t=uniform.t,
            frame=traj.frame,
            source=traj.source,
            meta={**traj.meta, "smooth": smooth, "rate": fs},
            **values,
        )
    traj.meta.update({"format": "pose", "smooth": smooth or "none", "columns": dict(parse_columns(columns))})
    if smooth not in (None, "none", ""):
        traj.meta.update({"window_s": window_s} if smooth == "savgol" else {"cutoff_hz": cutoff_hz})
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


def smooth_series(
    values: np.ndarray,
    rate: float,
    method: str | None = "savgol",
    window_s: float = 0.25,
    polyorder: int = 3,
    cutoff_hz: float = 5.0,
    order: int = 4,
) -> np.ndarray:
    """Smooth a uniformly sampled series: Savitzky-Golay, zero-phase Butterworth, or nothing.

    ``savgol``: polynomial of ``polyorder`` over ``window_s`` seconds (odd sample count);
    ``butter``: low-pass of ``order`` at ``cutoff_hz`` run forwards and backwards (filtfilt).
    """
    values = np.asarray(values, float)
    if method in (None, "none", ""):
        return values
    if not np.all(np.isfinite(values)):  # numbers that overflowed once converted
        raise TankDataError(
            "the track has values that are not finite once converted: numbers too large to smooth"
        )
    if method == "savgol":
        from scipy.signal import savgol_filter

        window = int(round(window_s * rate)) | 1
        window = max(window, polyorder + 2 | 1)
        if window > values.size:
            raise TankDataError(
                f"smoothing window of {window} samples is longer than the track ({values.size})"
            )
        return savgol_filter(values, window, polyorder)
    if method == "butter":
        from scipy.signal import butter, filtfilt

        nyquist = 0.5 * rate
        if not 0 < cutoff_hz < nyquist:
            raise TankDataError(f"cut-off {cutoff_hz} Hz must lie below the Nyquist frequency {nyquist:g} Hz")
        b, a = butter(order, cutoff_hz / nyquist)
        padlen = 3 * max(len(a), len(b))
        if values.size <= padlen:
            raise TankDataError(f"track of {values.size} samples is too short to filter")
        try:
            out = filtfilt(b, a, values)
        except (np.linalg.LinAlgError, ValueError):
            out = None  # a cut-off many decades below the rate: the filter is singular
        if out is None or not np.all(np.isfinite(out)):
            raise TankDataError(
                f"cut-off {cutoff_hz:g} Hz is too far below the sampling rate {rate:g} Hz for the "
                "Butterworth filter (is the time column in seconds?); resample with rate=, or "
                "use --smooth savgol"
            )
        return out
    raise TankDataError(f"unknown smoothing method '{method}' (savgol, butter or none)")


def _markers_to_trajectory(
    path: Path,
    t: np.ndarray,
    lines: np.ndarray,
    markers: dict[str, np.ndarray],
    y_down: bool,
    point: float,
    rate: float | None,
    smooth: str | None,
    window_s: float | None,
    cutoff_hz: float,
    drop_missing: bool,
    source: str,
    meta: dict,
) -> Trajectory:
    """head/tail[/tip] marker tracks (metres, any fixed frame) -> a course-frame Trajectory.

    Heading = atan2(head - tail), position = tail + point (head - tail). Frames with a
    missing marker raise, or with ``drop_missing`` are dropped and interpolated over; the
    track is put on a uniform grid and smoothed before the heading is formed.
    """
    names = [c for c in ("head_x", "head_y", "tail_x", "tail_y", "tip_x", "tip_y") if c in markers]
    if not np.isfinite(t).all():
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise TankDataError(f"{path}: line {lines[bad]}, column 'time': missing or not finite")
    finite = np.ones(t.size, dtype=bool)
    for c in names:
        finite &= np.isfinite(markers[c])
    dropped = int((~finite).sum())
    if dropped:
        if not drop_missing:
            bad = int(np.flatnonzero(~finite)[0])
            col = next(c for c in names if not np.isfinite(markers[c][bad]))
            raise TankDataError(
                f"{path}: line {lines[bad]}, column '{col}': missing or not finite "
                f"({dropped} frame(s) in all); --drop-missing (drop_missing=True) drops "
                "those frames and interpolates over them"
            )
        # The caller's dict is updated in place, each track replaced as it is done, so that a
        # long record is held once, not twice (the same below).
        for c in list(markers):
            markers[c] = markers[c][finite]
        t, lines = t[finite], lines[finite]
    _check_time(path, t, lines)
    if y_down:
        for c in markers:
            if c.endswith("_y"):
                markers[c] = -markers[c]
    fs = float(rate) if rate is not None else 1.0 / float(np.median(np.diff(t)))
    if not (math.isfinite(fs) and fs > 0):
        raise TankDataError(f"{path}: resampling rate must be positive, got {fs!r}")
    n = (t[-1] - t[0]) * fs + 1.0
    if not n <= max(MAX_GRID_FACTOR * t.size, MIN_GRID_POINTS):
        raise TankDataError(
            f"{path}: the frames are {1.0 / fs:.3g} s apart (median) but span {t[-1] - t[0]:.3g} s: a "
            f"uniform grid would need {n:.3g} points for {t.size} frames. Check the time column's "
            "unit (--units time=ms) or the frames' times (a few far from the others?)"
        )
    n = int(math.floor((t[-1] - t[0]) * fs + 1e-9)) + 1
    grid = t[0] + np.arange(n) / fs
    uniform = grid.size == t.size and np.allclose(grid, t, rtol=0, atol=1e-6 / fs)
    window_from = "given"
    if smooth == "savgol" and window_s is None:
        # The beat is found on the middle frames of a long record (SAVGOL_BEAT_FRAMES), so
        # only those are resampled for it.
        mid = slice(
            max(0, grid.size // 2 - SAVGOL_BEAT_FRAMES // 2), grid.size // 2 + SAVGOL_BEAT_FRAMES // 2
        )
        window_s, window_from = _default_savgol_window(
            grid[mid],
            {c: markers[c][mid] for c in names}
            if uniform
            else {c: np.interp(grid[mid], t, markers[c]) for c in names},
        )
    for c in names:
        markers[c] = smooth_series(
            markers[c] if uniform else np.interp(grid, t, markers[c]),
            fs,
            smooth,
            window_s=window_s,
            cutoff_hz=cutoff_hz,
        )
    smoothed = markers
    hx, hy, tx, ty = (smoothed[c] for c in ("head_x", "head_y", "tail_x", "tail_y"))
    length = np.hypot(hx - tx, hy - ty)
    if np.any(length <= 0):
        bad = int(np.flatnonzero(length <= 0)[0])
        raise TankDataError(f"{path}: head and tail markers coincide at t = {grid[bad]:g} s")
    options = _role_options(meta)
    heading = np.unwrap(np.arctan2(hy - ty, hx - tx))
    _check_direction(path, grid, tx + 0.5 * (hx - tx), ty + 0.5 * (hy - ty), heading, length, options)
    if "tip_x" in smoothed:
        to_tip = float(np.median(np.hypot(smoothed["tip_x"] - hx, smoothed["tip_y"] - hy)))
        to_tail = float(np.median(length))
        if not to_tip > to_tail:
            raise TankDataError(
                f"{path}: the tip marker is {to_tip:.3g} from the head, the tail marker {to_tail:.3g}: "
                "the tip (the fin's trailing edge) lies behind the rear of the hull, farther from the "
                f"nose; check {options['tip']} and {options['tail']}"
            )
    traj = Trajectory(
        t=grid,
        x=tx + point * (hx - tx),
        y=ty + point * (hy - ty),
        yaw=heading,
        tail_x=smoothed.get("tip_x"),
        tail_y=smoothed.get("tip_y"),
        frame="tracking",
        source=source,
        meta={
            **meta,
            "point": point,
            "rate": fs,
            "smooth": smooth or "none",
            "dropped_frames": dropped,
            "marker_distance": float(np.median(length)),
            "y_down": bool(y_down),
            **({"window_s": window_s, "window_s_from": window_from} if smooth == "savgol" else {}),
            **({"cutoff_hz": cutoff_hz} if smooth == "butter" else {}),
        },
    )
    return _to_course_frame(traj)


#: A uniform grid may have at most this many points per frame of the record (or
#: MIN_GRID_POINTS): frames far apart with a small median spacing would ask for gigabytes.
MAX_GRID_FACTOR = 20
MIN_GRID_POINTS = 100_000


def _role_options(meta: Mapping[str, Any]) -> dict[str, str]:
    """How the user names the head, tail and tip markers for this format (for messages)."""
    if meta.get("format") == "tracking":
        return {
            r: f"the {r}_x, {r}_y columns (--columns {r}_x=...,{r}_y=...)" for r in ("head", "tail", "tip")
        }
    return {r: f"--{r}" for r in ("head", "tail", "tip")}


def _check_direction(path, t, x, y, heading, length, options) -> None:
    """Head and tail swapped: the body points against its direction of travel.

    A swimming robot moves nose first. Over a record in which the body travels at least
    one marker distance, the mean of cos(heading - direction of travel) must be positive.
    """
    dx, dy = np.diff(x), np.diff(y)
    travel = float(np.hypot(x[-1] - x[0], y[-1] - y[0]))
    if travel < float(np.median(length)):
        return
    mid = 0.5 * (heading[1:] + heading[:-1])
    along = float(np.sum(dx * np.cos(mid) + dy * np.sin(mid)))
    if along < -0.5 * travel:
        raise TankDataError(
            f"{path}: the body moves tail first ({travel:.3g} travelled against the heading from the "
            f"tail marker to the head marker): head and tail are probably swapped; swap "
            f"{options['head']} and {options['tail']}"
        )


#: Default Savitzky-Golay window [s], and its largest fraction of a tail-beat period.
SAVGOL_WINDOW_S = 0.25
SAVGOL_PERIOD_FRACTION = 0.25
#: Frames (the middle of a long record) on which the default window's tail beat is found.
SAVGOL_BEAT_FRAMES = 8192


def _default_savgol_window(t: np.ndarray, markers: Mapping[str, np.ndarray]) -> tuple[float, str]:
    """0.25 s, or a quarter of the tail-beat period when that is shorter.

    A cubic Savitzky-Golay filter over half a period (0.25 s at 2 Hz) takes 2 % off the
    tail-tip excursion and 1.4 % off the swing; over a quarter, about 0.1 %. The beat is
    found from the raw heading (or the tip's lateral motion), before any smoothing.
    """
    from .metrics import MetricsError, dominant_frequency

    # A long record: its middle frames are enough (and keep a 1e6-frame read light).
    part = slice(max(0, t.size // 2 - SAVGOL_BEAT_FRAMES // 2), t.size // 2 + SAVGOL_BEAT_FRAMES // 2)
    t = t[part]
    m = {k: markers[k][part] for k in markers}
    signals = [np.unwrap(np.arctan2(m["head_y"] - m["tail_y"], m["head_x"] - m["tail_x"]))]
    if "tip_x" in m:
        signals.insert(0, m["tip_y"] - m["tail_y"])
    for signal in signals:
        try:
            f = dominant_frequency(t, signal, refine=False)
        except MetricsError:
            continue
        if f * SAVGOL_WINDOW_S > SAVGOL_PERIOD_FRACTION:
            return SAVGOL_PERIOD_FRACTION / f, f"a quarter of the {f:.3g} Hz tail beat (raw track)"
        return SAVGOL_WINDOW_S, "default"
    return SAVGOL_WINDOW_S, "default"


def _point(where, path: Path) -> float:
    if isinstance(where, str):
        where = 0.5 if where.strip().lower() in ("midpoint", "mid", "middle") else _float(where, path)
    if not 0.0 <= float(where) <= 1.5:
        raise TankDataError(f"{path}: point {where} must be a fraction of tail->head (0..1)")
    return float(where)


def read_tracking_export(
    path: str | Path,
    scale: float | None = None,
    point: float | str | None = None,
    y_axis: str | None = None,
    rate: float | None = None,
    smooth: str | None = "savgol",
    window_s: float | None = None,
    cutoff_hz: float = 5.0,
    drop_missing: bool = False,
    columns: Mapping[str, str] | str | None = None,
    units: str | None = None,
) -> Trajectory:
    """Read a two-marker video track (a CSV with a header) into a course-frame Trajectory.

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
    * ``columns``: our column names -> the file's (``"head_x=nose_x,..."``).
    * ``units``: as a ``# units:`` line (``"mm"``, ``"time=ms"``).

    Heading = atan2(head - tail), unwrapped; the result is rotated so that x lies along the
    mean course of the whole record (the least-squares mean velocity) and the origin is
    the first position.
    """
    table = _read_table(
        path, allow_missing=True, wanted=_TRACK_COLUMNS, columns=parse_columns(columns), units=units
    )
    scale = _scale_from_header(table, scale)
    si = _convert(
        table,
        _TRACK_COLUMNS,
        ("time", "head_x", "head_y", "tail_x", "tail_y"),
        {"time": "s", "length": "m"},
        scale=scale,
    )
    if ("tip_x" in si) != ("tip_y" in si):
        raise TankDataError(f"{table.path}: columns 'tip_x' and 'tip_y' must come together")
    axis = (y_axis or table.header.get("y_axis", "up")).lower()
    if axis not in ("up", "down"):
        raise TankDataError(f"{table.path}: y_axis must be 'up' or 'down', got '{axis}'")
    frac = _point(point if point is not None else table.header.get("point", "midpoint"), table.path)
    markers = {c: v for c, v in si.items() if c != "time"}
    return _markers_to_trajectory(
        table.path,
        si["time"],
        table.lines,
        markers,
        axis == "down",
        frac,
        rate,
        smooth,
        window_s,
        cutoff_hz,
        drop_missing,
        f"tracking export {table.path.name}",
        {
            "header": dict(table.header),
            "format": "tracking",
            "scale_m_per_px": scale,
            "columns": dict(parse_columns(columns)),
            "warnings": list(table.warnings),
        },
    )


def parse_scale_from(text: str | tuple | None) -> tuple[int | str, int | str, float] | None:
    """``"0:1=0.12"`` -> (0, 1, 0.12): markers 0 and 1 are 0.12 m apart (or named:
    ``"snout:eye=0.05"`` -> ("snout", "eye", 0.05))."""
    if text is None or isinstance(text, tuple):
        return text
    match = re.match(
        r"^\s*([A-Za-z0-9_.\-]+?)\s*:\s*([A-Za-z0-9_.\-]+?)\s*=\s*([-+0-9.eE]+)\s*(m|cm|mm)?\s*$", str(text)
    )
    if not match:
        raise TankDataError(
            f"--scale-from '{show(text)}': expected I:J=METRES, e.g. 0:1=0.12 (markers 0 and 1 are "
            "0.12 m apart; markers may be named: snout:eye=0.05)"
        )
    try:
        value = float(match.group(3)) * {"m": 1.0, "cm": 1e-2, "mm": 1e-3, None: 1.0}[match.group(4)]
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise TankDataError(f"--scale-from '{show(text)}': the distance must be a positive number of metres")
    a, b = match.group(1), match.group(2)
    return (int(a) if a.isdigit() else a.lower()), (int(b) if b.isdigit() else b.lower()), value


#: Frame rates a markers file may be read at [Hz] (``--fps``).
FPS_RANGE = (0.1, 1.0e6)
#: Scales a track may be read at [m/px] (``--scale``): below a light microscope's, above a
#: satellite's are typing mistakes.
SCALE_RANGE = (1.0e-9, 1.0e3)


def check_fps(fps, path: Path | str = "") -> float:
    where = f"{path}: " if path else ""
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise TankDataError(f"{where}--fps {show(fps)}: not a number of frames per second") from None
    lo, hi = FPS_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        raise TankDataError(
            f"{where}--fps {value:g}: give a positive frame rate, {lo:g} to {hi:g} frames per second"
        )
    return value


def check_scale(scale, path: Path | str = "") -> float:
    where = f"{path}: " if path else ""
    value = float(scale)
    lo, hi = SCALE_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        raise TankDataError(
            f"{where}--scale {value:g} m/px is out of reach ({lo:g}..{hi:g} m/px): the scale is metres "
            "per pixel, e.g. 0.0005 for 0.5 mm/px (or use --scale-from I:J=METRES)"
        )
    return value


def _all_numbers(cells: list[str]) -> bool:
    try:
        [float(c) for c in cells if c.strip()]
    except ValueError:
        return False
    return True


def _pair_names(cells: list[str]) -> list[str]:
    """Marker names from a header row of x,y pairs (``nose_x,nose_y`` or ``nose,nose``)."""
    names = []
    for k in range(0, len(cells) - 1, 2):
        a, b = cells[k].strip(), cells[k + 1].strip()
        stem = re.sub(r"[\s_.\-]*[xX]$", "", a)
        if re.sub(r"[\s_.\-]*[yY]$", "", b) != stem or not stem:
            stem = a or f"marker{k // 2}"
        names.append(stem.lower())
    return names


def marker_index(value, names: list[str] | None, count: int, role: str, path: Path) -> int:
    """A marker given by its 0-based index or by its name (a header row's, a body part's)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        index = int(value)
    elif isinstance(value, str) and re.fullmatch(r"\s*\d+\s*", value):
        index = int(value)
    else:
        key = str(value).strip().lower()
        if not names or key not in names:
            known = (
                f"the file's markers: {', '.join(names)}" if names else "the file names none (no header row)"
            )
            raise TankDataError(f"{path}: --{role} {show(value)}: no marker of that name; {known}")
        return names.index(key)
    if not 0 <= index < count:
        raise TankDataError(
            f"{path}: --{role} {index}: the file has {count} markers per frame (indices 0..{count - 1})"
        )
    return index


def read_markers(
    path: str | Path,
    fps: float | None = None,
    head: int | str | None = None,
    tail: int | str | None = None,
    tip: int | str | None = None,
    scale: float | None = None,
    scale_from: tuple[int, int, float] | str | None = None,
    y_down: bool = False,
    point: float | str | None = None,
    rate: float | None = None,
    smooth: str | None = "savgol",
    window_s: float | None = None,
    cutoff_hz: float = 5.0,
    drop_missing: bool = False,
    rigid_tolerance: float = 0.05,
) -> Trajectory:
    """Read a tracker's raw output: one frame per line, N markers as x,y pixel pairs.

    * ``fps``: the frame rate [Hz] (the file has no time column); frame k is at k / fps s.
    * ``head``, ``tail`` [, ``tip``]: the markers (0-based indices in the order of the pairs,
      or names of a header row) of the nose and of the rear of the rigid hull [and of the
      fin's trailing edge].
    * ``scale`` [m/px], or ``scale_from=(i, j, metres)``: the known distance between markers
      i and j on the rigid head; the scale is metres / their median distance in px. Their
      distance must stay within ``rigid_tolerance`` (5 %) of its median in 95 % of frames.
    * ``y_down``: image coordinates (y grows downwards).
    Other options as for :func:`read_tracking_export`. ``# key: value`` comment lines before
    the data are allowed (``# fps: 50``, ``# units: mm`` for a tracker that exports lengths,
    ``# body_length: 0.3``), and so is one header row naming the x,y pairs
    (``nose_x,nose_y,...``; the markers may then be named: ``head="nose"``).
    """
    path = Path(path)
    raw = _read_bytes(path)
    header, first_line, first, offset = _split_header(path, raw)
    if first is None:
        raise TankDataError(f"{path}: no marker data")
    delimiter = _delimiter(first)
    cells = _split_cells(first, delimiter, path, first_line)
    marker_names = None
    if delimiter in (";", "\t"):
        cells = [c.replace(",", ".") for c in cells]  # decimal commas
    if not _all_numbers(cells):
        # One header row naming the pairs, then numbers: read it as the markers' names.
        _, data_line, data, data_offset = _split_header(path, raw, offset, first_line)
        data_cells = _split_cells(data, delimiter, path, data_line) if data is not None else []
        if delimiter in (";", "\t"):
            data_cells = [c.replace(",", ".") for c in data_cells]
        if data is None or not _all_numbers(data_cells) or len(data_cells) != len(cells):
            raise TankDataError(
                f"{path}: line {first_line} is not numbers ('{show(first.strip())}'): a markers file "
                "holds x,y pairs per line (one header row naming them is allowed); a file with "
                "named columns such as time,head_x,... is read without --format markers (a pose CSV "
                "or a tracking export, see --columns)" + _format_hint(cells)
            )
        marker_names = _pair_names(cells)
        first_line, first, offset, cells = data_line, data, data_offset, data_cells
    width = len(cells)
    if width % 2:
        raise TankDataError(
            f"{path}: line {first_line}: {width} fields; a markers file holds x,y pairs "
            "(an even number of fields). Remove a frame-number or time column, or give the "
            "file a header row (time,head_x,head_y,tail_x,tail_y) and read it as a tracking export"
        )
    count = width // 2
    if marker_names is not None and len(set(marker_names)) != len(marker_names):
        marker_names = None  # names that repeat cannot name a marker; indices still can
    if fps is None and "fps" in header:
        words = header["fps"].split()
        if not words:
            raise TankDataError(
                f"{path}: the header '# fps:' has no value; give the frame rate with --fps HZ"
            )
        fps = _float(words[0], path)
    if fps is None:
        raise TankDataError(
            f"{path}: a markers file has no time column: give the frame rate with --fps HZ (fps= in the API)"
        )
    fps = check_fps(fps, path)
    if head is None or tail is None:
        listed = f" ({', '.join(f'{i} {n}' for i, n in enumerate(marker_names))})" if marker_names else ""
        raise TankDataError(
            f"{path}: {count} markers per frame{listed}: say which is which with --head I --tail J "
            f"[--tip K] (0-based marker indices, 0..{count - 1}, or the header's names; head = nose, "
            "tail = the rear of the rigid hull)"
        )
    roles = {"head": head, "tail": tail} | ({"tip": tip} if tip is not None else {})
    roles = {role: marker_index(v, marker_names, count, role, path) for role, v in roles.items()}
    if roles["head"] == roles["tail"]:
        raise TankDataError(f"{path}: --head and --tail name the same marker ({roles['head']})")
    if "tip" in roles and roles["tip"] in (roles["head"], roles["tail"]):
        other = "head" if roles["tip"] == roles["head"] else "tail"
        raise TankDataError(
            f"{path}: --tip names the {other} marker ({roles['tip']}): the tip is the fin's trailing "
            "edge, a marker of its own (leave --tip out if the track has none)"
        )
    pair = resolve_scale_from(scale_from, marker_names, count, path)
    needed = sorted(
        {2 * i for i in [*roles.values(), *(pair[:2] if pair else ())]}
        | {2 * i + 1 for i in [*roles.values(), *(pair[:2] if pair else ())]}
    )
    names = [f"marker{c // 2}_{'xy'[c % 2]}" for c in needed]
    raw = _decimal_commas(raw, 0, delimiter)  # comments and the header row are not parsed
    warnings: list[str] = []
    values, lines = _parse_numbers(
        path, raw, first_line, delimiter, names, needed, True, width, "the first line has", warnings
    )
    del raw
    col = {c: values[:, k] for k, c in enumerate(needed)}
    del values
    return pairs_to_trajectory(
        path,
        header,
        col,
        np.arange(lines.size) / fps,
        lines,
        roles,
        pair,
        scale,
        y_down=bool(y_down),
        point=point,
        rate=rate,
        smooth=smooth,
        window_s=window_s,
        cutoff_hz=cutoff_hz,
        drop_missing=drop_missing,
        rigid_tolerance=rigid_tolerance,
        source=f"markers {path.name}",
        meta={
            "format": "markers",
            "fps": fps,
            "markers_per_frame": count,
            "marker_names": marker_names,
            "warnings": warnings,
        },
    )


def resolve_scale_from(scale_from, names: list[str] | None, count: int, path: Path):
    """``--scale-from`` as (index, index, metres), its markers given by index or name."""
    pair = parse_scale_from(scale_from)
    if pair is None:
        return None
    i, j = (marker_index(v, names, count, "scale-from", path) for v in pair[:2])
    if i == j:
        raise TankDataError(f"{path}: --scale-from needs two different markers")
    return i, j, pair[2]


def pairs_to_trajectory(
    path: Path,
    header: Mapping[str, str],
    col: dict[int, np.ndarray],
    t: np.ndarray,
    lines: np.ndarray,
    roles: Mapping[str, int],
    pair: tuple[int, int, float] | None,
    scale: float | None,
    *,
    y_down: bool,
    point,
    rate,
    smooth,
    window_s,
    cutoff_hz,
    drop_missing: bool,
    rigid_tolerance: float,
    source: str,
    meta: dict,
) -> Trajectory:
    """Marker tracks as x,y columns (``col[2 i]``, ``col[2 i + 1]`` of marker i, in px or the
    header's ``# units:``) at times ``t`` -> a course-frame Trajectory (the markers reader's
    and the DeepLabCut and SLEAP readers' common path: the same track gives the same numbers)."""
    unit = header.get("units", "px").strip().lower() or "px"
    dim, factor = _unit(unit, f"{path}: '# units:'")
    if dim == "pixel":
        if pair is not None:
            i, j, metres = pair
            dist = np.hypot(col[2 * i] - col[2 * j], col[2 * i + 1] - col[2 * j + 1])
            ok = np.isfinite(dist)
            if ok.sum() < 3:
                raise TankDataError(f"{path}: markers {i} and {j} are seen together in fewer than 3 frames")
            median = float(np.median(dist[ok]))
            if not median > 0:
                raise TankDataError(
                    f"{path}: markers {i} and {j} coincide; --scale-from needs two distinct points"
                )
            off = np.abs(dist[ok] / median - 1.0)
            if np.quantile(off, 0.95) > rigid_tolerance:
                raise TankDataError(
                    f"{path}: the distance between markers {i} and {j} varies by more than "
                    f"{100 * rigid_tolerance:g} % (95th percentile {100 * np.quantile(off, 0.95):.1f} %): "
                    "--scale-from needs two markers on the rigid head (or give --scale M_PER_PX)"
                )
            from_pair = metres / median
            if scale is not None and not math.isclose(scale, from_pair, rel_tol=0.02):
                raise TankDataError(
                    f"{path}: --scale {scale:g} m/px and --scale-from ({from_pair:.5g} m/px) "
                    "disagree by more than 2 %; give one"
                )
            scale = from_pair
        if scale is None:
            raise TankDataError(
                f"{path}: the markers are in pixels: give --scale M_PER_PX or --scale-from "
                "I:J=METRES (a known distance between two markers on the rigid head, e.g. "
                "0:1=0.12)"
            )
        factor = check_scale(scale, path)
    elif dim != "length":
        raise TankDataError(f"{path}: '# units: {show(unit)}' must be a length (px, m, cm, mm)")
    markers = {
        f"{role}_{axis}": col[2 * index + k] * factor
        for role, index in roles.items()
        for k, axis in enumerate("xy")
    }
    col.clear()
    meta = {
        "header": dict(header),
        **meta,
        "marker_roles": {r: int(i) for r, i in roles.items()},
        "scale_m_per_px": scale if dim == "pixel" else None,
        "scale_from": None if pair is None else {"markers": [pair[0], pair[1]], "metres": pair[2]},
    }
    return _markers_to_trajectory(
        path,
        t,
        lines,
        markers,
        bool(y_down),
        _point(point if point is not None else header.get("point", "midpoint"), path),
        rate,
        smooth,
        window_s,
        cutoff_hz,
        drop_missing,
        source,
        meta,
    )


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
    unit: str  # the SI unit of ``value``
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


#: Largest summary YAML read [bytes]: a summary holds a few quantities.
MAX_SUMMARY_BYTES = 1 << 20


def load_yaml(text: bytes):
    """YAML through the package's bounded loader (no aliases, bounded depth and size): the one
    place the tank readers parse YAML."""
    from ucika_ros.bag.bounded_yaml import load

    return load(text)


def read_tank_summary(path: str | Path) -> TankSummary:
    """Read a summary YAML of measured quantities (see the module docstring)."""
    import yaml

    path = Path(path)
    if not path.exists():
        raise TankDataError(f"tank summary '{path}' does not exist")
    if not path.is_file():
        raise TankDataError(f"tank summary '{path}' is not a regular file (a FIFO, a device or a directory)")
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SUMMARY_BYTES + 1)
    except OSError as err:
        raise TankDataError(f"cannot read tank summary '{path}': {err.strerror}") from None
    if len(raw) > MAX_SUMMARY_BYTES:
        raise TankDataError(
            f"{path}: larger than {MAX_SUMMARY_BYTES >> 20} MiB: a summary YAML holds a few measured quantities"
        )
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            raw = raw.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise TankDataError(f"{path}: not a text file (a broken UTF-16 file)") from None
    elif raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if b"\x00" in raw:
        raise TankDataError(f"{path}: not a text file (it holds NUL bytes): a summary is YAML text")
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise TankDataError(f"{path}: not UTF-8 text (byte {err.start}): save the summary as UTF-8") from None
    try:
        tree = load_yaml(raw)
    except yaml.YAMLError as err:
        raise TankDataError(
            f"{path}: not valid YAML: {show(str(err).splitlines()[0] if str(err) else err, 200)}"
        ) from None
    except RecursionError:
        raise TankDataError(f"{path}: not valid YAML: nested too deep") from None
    if not isinstance(tree, Mapping) or not isinstance(tree.get("quantities"), Mapping):
        raise TankDataError(f"{path}: expected a mapping with a 'quantities' mapping")
    default_source = str(tree.get("source", "") or "")
    out: dict[str, Measurement] = {}
    for name, entry in tree["quantities"].items():
        where = f"{path}: quantity '{show(name)}'"
        if name not in SUMMARY_QUANTITIES:
            raise TankDataError(
                f"{where}: not a known measured quantity; known: {', '.join(SUMMARY_QUANTITIES)}"
            )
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
        value = None
        if raw is not None:
            try:
                if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                    raise ValueError
                value = float(raw) * factor
                if not math.isfinite(value):
                    raise ValueError
            except (ValueError, OverflowError):
                raise TankDataError(
                    f"{where}: value {show(repr(raw))} is not a finite number (or null)"
                ) from None
        out[name] = Measurement(
            name,
            value,
            si_unit,
            source,
            None if raw is None else float(raw),
            unit_text,
            str(entry.get("note", "") or ""),
        )
    return TankSummary(path, out, default_source, str(tree.get("description", "") or ""))


# --------------------------------------------------------------------------- dispatch
#: File formats ``load_tank`` reads (``format=``); ``auto`` decides by content.
TANK_FORMATS = ("auto", "pose", "tracking", "markers", "dlc", "sleap", "summary")
_SMOOTHING = {"smooth", "window_s", "cutoff_hz", "rate"}
_OPTIONS = {
    "pose": _SMOOTHING | {"columns", "units"},
    "tracking": _SMOOTHING | {"columns", "units", "scale", "point", "y_axis", "drop_missing"},
    "markers": _SMOOTHING
    | {"fps", "head", "tail", "tip", "scale", "scale_from", "y_down", "point", "drop_missing"},
    "dlc": _SMOOTHING
    | {"fps", "head", "tail", "tip", "scale", "scale_from", "y_down", "point", "likelihood", "individual"},
    "sleap": _SMOOTHING
    | {"fps", "head", "tail", "tip", "scale", "scale_from", "y_down", "point", "likelihood", "track"},
}
_CLI = {
    "columns": "--columns",
    "units": "--units",
    "scale": "--scale",
    "point": "point=",
    "y_axis": "--y-down",
    "drop_missing": "--drop-missing",
    "fps": "--fps",
    "head": "--head",
    "tail": "--tail",
    "tip": "--tip",
    "scale_from": "--scale-from",
    "y_down": "--y-down",
    "smooth": "--smooth",
    "rate": "rate=",
    "window_s": "window_s=",
    "cutoff_hz": "cutoff_hz=",
    "likelihood": "--likelihood",
    "individual": "--individual",
    "track": "--track",
}


def _sniff(path: Path) -> str:
    from .trackers import is_deeplabcut, is_sleap

    if is_deeplabcut(path):
        return "dlc"
    if is_sleap(path):
        return "sleap"
    if path.suffix.lower() in (".h5", ".hdf5"):
        raise TankDataError(
            f"{path}: an HDF5 file that is neither a DeepLabCut track (a pandas frame table) nor a "
            "SLEAP analysis file (tracks, node_names)"
        )
    with path.open("rb") as handle:
        start = handle.read(65536).decode("utf-8-sig", errors="replace")
    lines = [ln.strip() for ln in start.splitlines() if ln.strip() and not ln.strip().startswith("#")]
    for k, s in enumerate(lines):
        if "head_x" in s.lower():
            return "tracking"
        delimiter = _delimiter(s)
        cells = _split_cells(s, delimiter, path, None)
        if delimiter in (";", "\t"):
            cells = [c.replace(",", ".") for c in cells]  # decimal commas
        if _all_numbers(cells):
            return "markers"
        # A header row of x,y pairs over rows of numbers is a markers file with named markers.
        nxt = lines[k + 1] if k + 1 < len(lines) else ""
        low = [c.strip().lower() for c in cells]
        pairs = len(low) % 2 == 0 and all(
            a.endswith(("_x", ".x", " x")) and b.endswith(("_y", ".y", " y"))
            for a, b in zip(low[::2], low[1::2])
        )
        if (
            pairs
            and nxt
            and _all_numbers([c.replace(",", ".") for c in _split_cells(nxt, delimiter, path, None)])
        ):
            return "markers"
        return "pose"
    return "pose"


def load_tank(path: str | Path, format: str = "auto", **kwargs: Any) -> Trajectory | TankSummary:
    """Read any tank file: a summary YAML, a tracking export, a markers file or a pose CSV.

    ``format="auto"`` decides by the name and content: ``.yaml`` is a summary, a header with
    ``head_x`` (after ``columns`` renaming) a tracking export, a file whose first data line
    is all numbers a markers file, anything else a pose CSV. Options that do not apply to the
    format are an error naming the format's own options.
    """
    path = Path(path)
    if format not in TANK_FORMATS:
        raise TankDataError(f"unknown tank format '{format}'; known: {', '.join(TANK_FORMATS)}")
    if format == "summary" or (format == "auto" and path.suffix.lower() in (".yaml", ".yml")):
        if kwargs:
            raise TankDataError(
                f"{path}: a summary YAML takes no reading options (got "
                f"{', '.join(_CLI.get(k, k) for k in sorted(kwargs))})"
            )
        return read_tank_summary(path)
    if not path.exists():
        raise TankDataError(f"tank file '{path}' does not exist")
    if not path.is_file():
        raise TankDataError(f"tank file '{path}' is not a regular file (a FIFO, a device or a directory)")
    kwargs = {k: v for k, v in kwargs.items() if v is not None}
    how = "as asked"
    if format == "auto":
        how = "by its content"
        format = _sniff(path)
        if format == "pose" and "head_x" in parse_columns(kwargs.get("columns")):
            format = "tracking"
    if format in ("dlc", "sleap") and "drop_missing" in kwargs:
        kwargs.pop("drop_missing")  # their lost points are always dropped (--likelihood)
    if format == "tracking" and "y_down" in kwargs:
        if kwargs.pop("y_down"):
            kwargs["y_axis"] = "down"
    elif format == "pose" and kwargs.get("y_down") is False:
        del kwargs["y_down"]
    extra = sorted(set(kwargs) - _OPTIONS[format])
    if extra:
        allowed = ", ".join(sorted({_CLI.get(k, k) for k in _OPTIONS[format]}))
        raise TankDataError(
            f"{path}: read as a {format} file ({how}); options "
            f"{', '.join(_CLI.get(k, k) for k in extra)} do not apply to it (its options: "
            f"{allowed}; --format markers|tracking|pose chooses the format)"
        )
    if format in ("dlc", "sleap"):
        from .trackers import read_deeplabcut, read_sleap

        reader = read_deeplabcut if format == "dlc" else read_sleap
    else:
        reader = {"pose": read_tank_csv, "tracking": read_tracking_export, "markers": read_markers}[format]
    # An overflow or an invalid operation ends in a value that is not finite, which the
    # Trajectory refuses: one line, without numpy's warnings about it as more lines.
    try:
        with np.errstate(all="ignore"):
            return reader(path, **kwargs)
    except TrajectoryError as err:
        raise TankDataError(
            f"{path}: {err}: the file's numbers overflow once converted (check them, --scale and --units)"
        ) from None
