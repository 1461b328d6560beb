"""Checkpoints of an optimisation: every finished evaluation appended to a JSON-lines file,
read back when the same problem resumes.

A checkpoint is a regular file: a header line naming the problem, then one
``{"x": [...], "row": {...}}`` per design. Lines are flushed one by one, so a killed run
loses at most the line being written. Reading it back never trusts it: a line that is torn,
not JSON, nested deeper than a row can be, longer than a row can be, or a row of the wrong
shape or type (a design of another length, a margin or objective that is not a number) is
skipped with one line of explanation each; a margin that is NaN or null stays in the row and
makes it infeasible (``Problem.violation``). A FIFO, device or directory is refused before it
is opened for reading or writing.
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any, Iterable

from ..errors import AnalysisError
from .problem import jsonable

__all__ = ["CheckpointError", "Checkpoint", "CHECKPOINT_KIND", "MAX_LINE_BYTES", "MAX_DEPTH"]


class CheckpointError(AnalysisError):
    """The checkpoint file belongs to another problem, or is not a checkpoint."""


CHECKPOINT_KIND = "ucika-optimize-checkpoint"
#: A line longer than this is not one this package wrote (a row of the model is about 2 KB).
MAX_LINE_BYTES = 1 << 20
#: JSON nesting deeper than this is not a checkpoint's (a row is 3 levels deep, the header 5).
MAX_DEPTH = 16
#: Skipped lines explained one by one, then counted.
MAX_EXPLAINED = 20


def _depth(text: str) -> int:
    """Deepest bracket nesting of a JSON text, or 0 when it is at most MAX_DEPTH (brackets
    inside strings counted too: an upper bound, enough to refuse a line before the parser
    recurses into it)."""
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return 0  # every line this package writes (no loop over its characters)
    depth = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                return depth  # too deep already: the rest of a 1 MiB line is not looked at
        elif ch in "]}":
            depth -= 1
    return 0


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _row_problem(entry: Any, size: int, numeric: Iterable[str]) -> str | None:
    """Why an entry is not a usable row of this problem (None: it is)."""
    if not isinstance(entry, dict) or "x" not in entry or "row" not in entry:
        return 'not an {"x": [...], "row": {...}} entry'
    x, row = entry["x"], entry["row"]
    if not isinstance(x, list) or len(x) != size:
        return f"the design is not a list of {size} numbers"
    if not all(_is_number(v) and math.isfinite(v) for v in x):
        return "the design has a value that is not a finite number"
    if not isinstance(row, dict):
        return "the row is not an object"
    for key in numeric:
        if key in row and row[key] is not None and not _is_number(row[key]):
            return f"'{key}' is {type(row[key]).__name__}, not a number"
    nested = [k for k, v in row.items() if isinstance(v, (dict, list))]
    if nested:
        return f"'{nested[0]}' is not a single value"
    return None


def _open_regular(path: Path, flags: int):
    """``os.open`` that refuses anything but a regular file (a FIFO would block the open; a
    link to /dev/zero would never end). O_NONBLOCK makes opening a FIFO return at once."""
    fd = os.open(path, flags | os.O_NONBLOCK, 0o644)
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise CheckpointError(
                f"'{path}' is not a regular file ({_kind(mode)}); give a new --checkpoint file"
            )
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a plain file"


class Checkpoint:
    """The checkpoint of one problem (``header``: its fingerprint). ``size``: the number of
    design variables; ``numeric``: row columns that must be numbers (or null)."""

    def __init__(self, path: str | Path, header: dict[str, Any], size: int, numeric: Iterable[str] = ()):
        self.path = Path(path)
        self.rows: dict[tuple[float, ...], dict] = {}
        self.dropped = 0  # lines not read back
        self.torn = 0  # of which: the unterminated last line a kill leaves
        self.skipped: list[str] = []  # one explanation per dropped line (the first MAX_EXPLAINED)
        self._size = size
        self._numeric = tuple(numeric)
        if self.path.is_dir():
            raise CheckpointError(f"'{self.path}' is a directory; give a file for --checkpoint")
        try:
            fd = _open_regular(self.path, os.O_RDWR)
        except FileNotFoundError:
            fd = None
        if fd is not None and os.fstat(fd).st_size > 0:
            with os.fdopen(fd, "rb") as handle:
                self._read(handle, header)
            self._handle = self._open_append()
        else:
            if fd is not None:
                os.close(fd)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._handle = os.fdopen(
                _open_regular(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), "w", encoding="utf-8"
            )
            self._write({"kind": CHECKPOINT_KIND, "version": 1, "problem": header})

    def _open_append(self):
        fd = _open_regular(self.path, os.O_RDWR | os.O_APPEND)
        size = os.fstat(fd).st_size
        if size and os.pread(fd, 1, size - 1) != b"\n":
            # A whole last line without its newline (the file edited or copied): end it, so
            # that the next evaluation starts a line of its own.
            os.write(fd, b"\n")
        return os.fdopen(fd, "a", encoding="utf-8")

    @staticmethod
    def _lines(handle):
        """(number, text or None, why, terminated) per line; lines over MAX_LINE_BYTES and
        undecodable ones come with text None and the reason."""
        number = 0
        while True:
            raw = handle.readline(MAX_LINE_BYTES + 1)
            if not raw:
                return
            number += 1
            if len(raw) > MAX_LINE_BYTES and not raw.endswith(b"\n"):
                while raw and not raw.endswith(b"\n"):  # the rest of the over-long line
                    raw = handle.readline(MAX_LINE_BYTES)
                yield number, None, f"longer than {MAX_LINE_BYTES} bytes", True
                continue
            terminated = raw.endswith(b"\n")
            try:
                yield number, raw.decode("utf-8"), "", terminated
            except UnicodeDecodeError:
                yield number, None, "not UTF-8 text", terminated

    @staticmethod
    def _parse(text: str) -> tuple[Any, str]:
        if _depth(text) > MAX_DEPTH:
            return None, f"nested deeper than {MAX_DEPTH} levels"
        try:
            return json.loads(text), ""
        except (ValueError, RecursionError):
            return None, "not JSON"

    def _read(self, handle, header: dict[str, Any]) -> None:
        lines = self._lines(handle)
        first = next(lines, None)
        entry = None
        if first is not None and first[1] is not None:
            entry, _ = self._parse(first[1])
        if not isinstance(entry, dict) or entry.get("kind") != CHECKPOINT_KIND:
            raise CheckpointError(
                f"'{self.path}' is not an optimisation checkpoint; give a new --checkpoint file"
            )
        on_file = entry.get("problem")
        if on_file != jsonable(header):
            on_file = on_file if isinstance(on_file, dict) else {}
            diff = sorted(k for k in set(header) | set(on_file) if jsonable(header.get(k)) != on_file.get(k))
            raise CheckpointError(
                f"'{self.path}' was written for another problem (differs in: {', '.join(diff)}); "
                "resume with the same variables, objectives, constraints, profile and settings, "
                "or give a new --checkpoint file"
            )
        for number, text, why, terminated in lines:
            if text is not None and not text.strip():
                continue
            if text is not None:
                entry, why = self._parse(text)
                if not why:
                    why = _row_problem(entry, self._size, self._numeric) or ""
            if not why:
                self.rows[tuple(float(v) for v in entry["x"])] = entry["row"]
                continue
            self.dropped += 1
            if not terminated:
                self.torn += 1
                why = "torn (the line a killed run was writing)"
            if len(self.skipped) < MAX_EXPLAINED:
                self.skipped.append(f"checkpoint line {number}: skipped, {why}")
        if self.dropped:
            # Rewrite the good part (through a temporary file, renamed over it: a crash here
            # leaves the old file), so that new lines do not follow a torn one.
            good = [json.dumps(jsonable(self._header_line(header)))]
            good += [json.dumps(jsonable({"x": list(k), "row": r})) for k, r in self.rows.items()]
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            try:
                tmp.write_text("\n".join(good) + "\n", encoding="utf-8")
                os.replace(tmp, self.path)
            finally:
                tmp.unlink(missing_ok=True)

    @staticmethod
    def _header_line(header: dict[str, Any]) -> dict[str, Any]:
        return {"kind": CHECKPOINT_KIND, "version": 1, "problem": header}

    def notes(self) -> list[str]:
        """One line per skipped line (then a count of the rest)."""
        out = list(self.skipped)
        if self.dropped > len(self.skipped):
            out.append(f"checkpoint: {self.dropped - len(self.skipped)} more line(s) skipped")
        return out

    def _write(self, obj: dict) -> None:
        self._handle.write(json.dumps(jsonable(obj)) + "\n")
        self._handle.flush()

    def add(self, key: tuple[float, ...], row: dict) -> None:
        self._write({"x": list(key), "row": row})

    def close(self) -> None:
        self._handle.close()
