"""Campaigns larger than one machine: shards on a ``dask.distributed`` cluster.

>>> from dask.distributed import Client
>>> import fov.dask
>>> result = fov.dask.campaign("paper-faults", Client(), shards=8)

Each shard runs on a worker (every worker needs the ``fov`` package); the client joins the
shards' rows into exactly the result of ``fov.campaign`` on one machine, timing columns aside.
"""

from __future__ import annotations

import os
import time
from typing import Any

from . import _fov
from ._campaign import CampaignResult, _result, _spec_source
from ._fov import FovError


def _shard(text: str, origin: str, base: str, runs: int | None, seed: int | None, i: int, n: int) -> tuple[str, float]:
    # Runs on a worker: one thread per task, the cluster provides the parallelism.
    start = time.perf_counter()
    _, _, csv = _fov.campaign(text, origin, base, runs, 1, seed, (i, n))
    return csv, time.perf_counter() - start


def campaign(
    spec: str | os.PathLike[str],
    client: Any,
    *,
    shards: int,
    runs: int | None = None,
    seed: int | None = None,
) -> CampaignResult:
    """Runs the campaign ``spec`` (a shipped name, a path or TOML text) as ``shards`` tasks on
    ``client``."""
    n = _fov.integer_arg("shards", shards, 1)
    text, origin, base = _spec_source(spec)
    # Validate on the client first, so that a bad spec fails here and not on every worker.
    _fov.campaign_check(text, origin, base, runs, seed)
    futures = client.map(
        _shard, [text] * n, [origin] * n, [base] * n, [runs] * n, [seed] * n, list(range(n)), [n] * n, pure=False
    )
    try:
        parts = client.gather(futures)
    except FovError:
        raise
    except Exception as e:  # a worker error arrives re-raised by dask
        raise FovError(f"dask campaign: a shard failed: {e}") from e
    csvs = [p[0] for p in parts]
    wall = float(sum(p[1] for p in parts))
    return _result(_fov.campaign_merge(text, origin, base, csvs, wall, runs, seed), origin)
