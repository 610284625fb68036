"""A Monte-Carlo campaign analysed with pandas: which leader speeds do the followers keep up
with, and how close do neighbours come to the sides of the FOV?

    python examples/campaign_pandas.py [--runs 4] [--threads 2]
"""

from __future__ import annotations

import argparse

import fov

# The campaign spec (the same format as crates/fov-sim/campaigns/*.toml): the prior work's
# controller, 10 s, a grid over the leader's speed and a random proportional gain per run.
SPEC = """
name = "speed-vs-gain"
base = "paper-nominal"
t_final_s = 10.0
runs = 8
seed = 7

[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 10.0, 25.0, 50.0]

[[random]]
path = "control.k_p"
uniform = { low = 0.25, high = 2.0 }
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs per grid level (default 8)")
    parser.add_argument("--threads", type=int, default=None, help="worker threads (default: one per core)")
    args = parser.parse_args()

    result = fov.campaign(SPEC, runs=args.runs, threads=args.threads)
    df = result.to_pandas()  # one row per run: the runs.csv columns
    print(f"{len(df)} runs, {result.summary['runs_per_s']:.0f} runs/s\n")

    by_speed = df.groupby("leaders[0].speed_mps").agg(
        runs=("run", "size"),
        kept=("edges_kept", "mean"),
        min_side_m=("min_side_distance_m", "min"),
        first_loss_s=("first_loss_t_s", "median"),
    )
    print(by_speed.to_string(float_format=lambda v: f"{v:.3g}"))

    # Where the outcome is mixed, does a stiffer controller (larger k_p) keep the edges?
    mixed = df.groupby("leaders[0].speed_mps")["edges_kept"].transform("nunique") > 1
    if mixed.any():
        print("\nmean k_p of the runs that lost / kept their edges, at speeds with both outcomes:")
        table = df[mixed].pivot_table(index="leaders[0].speed_mps", columns="edges_kept", values="control.k_p")
        print(table.to_string(float_format=lambda v: f"{v:.2f}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
