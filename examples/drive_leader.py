"""Drive the leader from Python, step by step, through waypoints, and watch the followers keep
every edge in view.

    python examples/drive_leader.py [--speed 0.2] [--out drive.png]

The followers run the paper's controller in Rust; Python only decides the leader's velocity
every 0.1 s (a proportional law toward the next waypoint, capped at --speed).
"""

from __future__ import annotations

import argparse

import numpy as np

import fov


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=0.2, help="leader speed cap, m/s (default 0.2)")
    parser.add_argument("--out", help="also draw the trajectories to this PNG (needs matplotlib)")
    args = parser.parse_args()

    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 120.0  # the horizon: enough for the tour below
    sim = fov.Sim(sc, record_every=10)
    leader = sim.leaders[0]  # robot 4
    start = sim.pose[leader - 1, :2].copy()
    waypoints = start + np.array([[4.0, 0.0], [7.0, 3.0], [10.0, 3.0]])

    for goal in waypoints:
        while not sim.done:
            error = goal - sim.pose[leader - 1, :2]
            if np.linalg.norm(error) < 0.1:
                break
            v = 0.5 * error
            v *= min(1.0, args.speed / np.linalg.norm(v))
            sim.set_leader_input(leader, [v[0], v[1], 0.0])
            sim.step(10)  # 0.1 s in Rust, the GIL released
        print(f"t = {sim.t:6.1f} s  leader at {np.round(sim.pose[leader - 1, :2], 2)}  "
              f"edges inside {int(sim.inside.sum())}/{len(sim.edges)}  "
              f"min side distance {sim.monitor['min_side_distance_m']:.2f} m")
    sim.set_leader_input(leader, [0.0, 0.0, 0.0])
    sim.step(500)  # let the followers settle for 5 s

    run = sim.record()  # the same fov.Run that fov.simulate returns
    s = run.summary
    print(f"reached the last waypoint at t = {sim.t:.1f} s; edges kept: {s['edges_kept']}; "
          f"min side distance over the run {s['min_side_distance_m']:.2f} m")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for i in range(run.robots):
            ax.plot(run.pose[:, i, 0], run.pose[:, i, 1], label=f"robot {i + 1}")
        ax.plot(*waypoints.T, "k*", ms=12, label="waypoints")
        ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="leader driven from Python")
        ax.legend(fontsize=7)
        fig.savefig(args.out, dpi=100, bbox_inches="tight")
        print(f"wrote {args.out}")
    return 0 if s["edges_kept"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
