"""``fov.FovWarning``: an input fov accepted that has no effect in this configuration (or a
limited one), said at the line of the user's call, as ``fov run`` says it on stderr."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from typing import Any

from ._fov import FovWarning

__all__ = ["FovWarning", "emit", "scenario_texts", "campaign_texts"]

#: The most distinct warnings of a campaign's cells said (the others are in its summary).
LINES = 20


def emit(texts: Iterable[str], *, stacklevel: int) -> None:
    """Warns each text once as :class:`FovWarning`; ``stacklevel`` counts from the caller of
    ``emit`` (1: that caller's line)."""
    for text in dict.fromkeys(texts):
        warnings.warn(text, FovWarning, stacklevel=stacklevel + 1)


def scenario_texts(origin: str, items: Iterable[Mapping[str, Any]], quiet: Iterable[str] = ()) -> list[str]:
    """The run summary's ``warnings`` (``code``, ``text``) as ``fov run`` prints them (after
    ``warning: ``), without those whose code is in ``quiet``."""
    skip = set(quiet)
    return [f"{origin}: {w['text']}" for w in items if w["code"] not in skip]


def campaign_texts(origin: str, summary: Mapping[str, Any], table: Mapping[str, Any]) -> list[str]:
    """Each distinct warning of a campaign summary's cells once, with the cells it concerns
    when not all of them, and a line for the invalid runs with the first one's message (as
    ``fov campaign`` prints them); ``table`` holds the runs.csv columns."""
    cells: list[Mapping[str, Any]] = summary.get("by_cell") or []
    seen: dict[tuple[str, str], list[int]] = {}
    for c in cells:
        for w in c.get("warnings") or []:
            seen.setdefault((w["code"], w["text"]), []).append(int(c["cell"]))
    out = []
    for (_, text), with_ in list(seen.items())[:LINES]:
        which = ""
        if len(with_) != len(cells):
            listed = ", ".join(str(k) for k in with_[:8]) + (", ..." if len(with_) > 8 else "")
            which = f" ({'cell' if len(with_) == 1 else 'cells'} {listed} of {len(cells)})"
        out.append(f"{origin}: {text}{which}")
    if len(seen) > LINES:
        out.append(f"{origin}: and {len(seen) - LINES} more distinct warnings: see `warnings` in each cell of the summary")
    invalid = int(summary.get("invalid") or 0)
    if invalid and "invalid" in table:
        first = next(k for k, bad in enumerate(table["invalid"]) if bad)
        runs = int(summary.get("runs") or 0)
        out.append(
            f"{origin}: {invalid} of {runs} {'run' if runs == 1 else 'runs'} invalid, not simulated and "
            f"counted in no rate (rows with invalid = 1); the first, run {int(table['run'][first])}: "
            f"{table['error'][first]}"
        )
    return out
