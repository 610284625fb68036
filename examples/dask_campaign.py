"""A campaign spread over a Dask cluster: here a LocalCluster of worker processes on this
machine; on an HPC cluster, the dask-jobqueue lines below (Slurm) instead.

    python examples/dask_campaign.py [--workers 2] [--shards 4]

Each shard is one task that runs its share of the runs in Rust on a worker; the client joins
the rows into exactly the result of ``fov.campaign`` on one machine (timing columns aside).
Every worker needs the ``fov`` package (``pip install 'fov[dask]'`` in the workers' Python).
"""

from __future__ import annotations

import argparse

import numpy as np
from dask.distributed import Client, LocalCluster

import fov
import fov.dask

SPEC = """
name = "dask-example"
base = "paper-nominal"
t_final_s = 5.0
runs = 3
seed = 42

[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 100.0]

[[random]]
path = "control.k_p"
uniform = { low = 0.8, high = 1.2 }
"""


def make_cluster(workers: int) -> LocalCluster:
    # One thread per worker process: fov parallelises inside each shard only when asked.
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    # --- On a Slurm cluster (pip install dask-jobqueue), replace the line above with: ---
    # from dask_jobqueue import SLURMCluster
    # cluster = SLURMCluster(
    #     queue="normal",            # your partition
    #     account="my-project",      # your allocation
    #     cores=1, processes=1,      # one fov shard per job slot
    #     memory="2GB",
    #     walltime="01:00:00",
    #     job_script_prologue=["source ~/venvs/fov/bin/activate"],  # a Python with fov installed
    # )
    # cluster.scale(jobs=workers)  # or cluster.adapt(maximum_jobs=100)
    # return cluster


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--shards", type=int, default=4)
    args = parser.parse_args()

    with make_cluster(args.workers) as cluster, Client(cluster) as client:
        spread = fov.dask.campaign(SPEC, client, shards=args.shards)
    local = fov.campaign(SPEC, threads=1)
    same = all(
        np.array_equal(local.table[k], spread.table[k], equal_nan=local.table[k].dtype.kind == "f")
        for k in local.table
        if k != "wall_s"
    )
    print(f"{spread.summary['runs']} runs on {args.workers} worker processes in {args.shards} shards; "
          f"preserved rate {spread.summary['preserved_rate']:.2f}, Wilson 95% {spread.summary['preserved_wilson95']}")
    print(f"identical to the local campaign: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
