"""Monte-Carlo campaigns from Python (the same engine as ``fov campaign``)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _fov
from ._fov import FovError
from ._warnings import campaign_texts, emit

if TYPE_CHECKING:
    import pandas


@dataclass
class CampaignResult:
    """``table``: the runs.csv columns as numpy arrays (``first_loss_t_s`` is NaN where no edge was
    lost; ``invalid`` is True for a run whose scenario failed validation, ``error`` holds its
    message, and its metrics are NaN, or False/0, and mean nothing: every rate of ``summary``
    counts only the valid runs); ``summary``: the ``fov campaign --json`` object (``invalid``
    counts those runs, and each ``by_cell`` entry lists its ``warnings``); ``csv``: the runs.csv
    text."""

    table: dict[str, np.ndarray]
    summary: dict[str, Any]
    csv: str = field(repr=False, default="")

    def to_pandas(self) -> pandas.DataFrame:
        """The per-run table as a pandas DataFrame, one row per run, the runs.csv columns in
        their order (needs pandas: ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise FovError("CampaignResult.to_pandas: pandas is required (pip install pandas)") from e
        return pd.DataFrame({name: column for name, column in self.table.items()})


def builtin_campaigns() -> list[str]:
    """Names of the campaigns shipped with fov (``fov campaigns`` lists them with their
    descriptions; ``fov show-campaign NAME`` prints one)."""
    return [name for name, _ in _fov.builtin_campaigns()]


def _looks_like_name(spec: str) -> bool:
    """A bare word: no line break, folder, ``=`` or extension (what ``fov campaign`` reads as
    the name of a shipped campaign)."""
    return (
        bool(spec)
        and not any(c in spec for c in "\n=/" + os.sep)
        and not os.path.splitext(spec)[1]
        and not os.path.exists(spec)
    )


def _spec_source(spec: str | os.PathLike[str]) -> tuple[str, str, str]:
    """(TOML text, origin, folder that relative base paths are resolved against)."""
    if isinstance(spec, str) and (spec in builtin_campaigns() or _looks_like_name(spec)):
        # A shipped campaign (an unknown name raises FovError with the close ones): its text
        # runs from any folder, as `fov campaign NAME` runs it.
        return _fov.builtin_campaign_toml(spec), spec, os.getcwd()
    text, path = _fov.read_source(spec, "campaign")
    if path is None:
        return text, "<campaign>", os.getcwd()
    return text, path, os.path.dirname(os.path.abspath(path))


def _result(out: tuple[str, dict[str, np.ndarray], str], origin: str) -> CampaignResult:
    """The result of the native call, its cells' warnings and invalid runs said as
    :class:`fov.FovWarning` at the caller's caller (as ``fov campaign`` says them)."""
    summary_json, table, csv = out
    result = CampaignResult(table=table, summary=json.loads(summary_json), csv=csv)
    emit(campaign_texts(origin, result.summary, result.table), stacklevel=3)
    return result


def campaign(
    spec: str | os.PathLike[str],
    *,
    runs: int | None = None,
    threads: int | None = None,
    seed: int | None = None,
) -> CampaignResult:
    """Runs a campaign given as the name of a shipped campaign (:func:`builtin_campaigns`;
    a name wins over a file of that name in the working folder, as in ``fov campaign``), a spec
    file path or TOML text, on this machine's cores.

    ``runs`` (per grid cell), ``threads`` and ``seed`` override the spec. The result does not
    depend on ``threads``. The cells' warnings (parts of a run that cannot act) and the invalid
    runs are said as :class:`fov.FovWarning`.
    """
    text, origin, base = _spec_source(spec)
    return _result(_fov.campaign(text, origin, base, runs, threads, seed), origin)
