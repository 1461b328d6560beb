"""The NAME=VALUE lists of the command line (--tolerance, --bounds, --columns)."""

from __future__ import annotations

from .errors import AnalysisError

__all__ = ["split_assignments"]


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
