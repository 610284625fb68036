"""Many Gymnasium environments stepped together in Rust: a random policy and a simple
go-to-goal policy on ``fov/Leader-v0``, 16 environments at once.

    python examples/gym_vector.py [--envs 16] [--steps 200]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import fov.gym  # noqa: F401  (registers fov/Leader-v0 and fov/Attack-v0)


def go_to_goal(obs: np.ndarray) -> np.ndarray:
    """Toward the goal (obs[:, 18:20] is goal - leader) at 40 % of the speed cap."""
    d = obs[:, 18:20]
    v = 0.4 * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    return np.concatenate([v, np.zeros((len(obs), 1))], axis=1).astype(np.float32)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()

    envs = gym.make_vec("fov/Leader-v0", num_envs=args.envs, vectorization_mode="vector_entry_point")
    for name in ("random", "go-to-goal"):
        obs, _ = envs.reset(seed=0)
        successes = episodes = 0
        start = time.perf_counter()
        for _ in range(args.steps):
            actions = envs.action_space.sample() if name == "random" else go_to_goal(obs)
            obs, rewards, term, trunc, infos = envs.step(actions)
            done = term | trunc
            episodes += int(done.sum())
            successes += int((done & infos["success"]).sum())
        wall = time.perf_counter() - start
        print(f"{name:>10}: {episodes} episodes ended, {successes} reached the goal; "
              f"{args.envs * args.steps / wall:.0f} env steps/s")
    envs.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
