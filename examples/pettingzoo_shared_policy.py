"""One policy shared by every robot, trained on the formation task of fov.pettingzoo.

Each robot is an agent that sees only its own camera's measurements of its neighbours (and its
gains and detector flags) and adds its own velocity command to the paper's law. The policy is
linear, a = tanh(W o + b), the same W and b for every agent; the cross-entropy method trains it
with rollouts of a whole population at once on the batched engine (one swarm per candidate,
stepped together in Rust). The script prints the mean return per agent of the policy before
training (W = 0: the law alone) and after, both measured on the single PettingZoo environment.

    python examples/pettingzoo_shared_policy.py [--generations G] [--population P]
"""

from __future__ import annotations

import argparse

import numpy as np

import fov.pettingzoo as fp


def act(obs: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Actions (..., n, 3) of the shared linear policy for observations (..., n, D)."""
    return np.tanh(np.einsum("...nd,...ad->...na", obs, w) + b[..., None, :])


def population_returns(batch: fp.FovFormationBatchedEnv, w: np.ndarray, b: np.ndarray, steps: int) -> np.ndarray:
    """The mean return per agent of each candidate (w[k], b[k]) over one episode of its swarm."""
    obs, _ = batch.reset()
    total = np.zeros(batch.num_envs)
    alive = np.ones(batch.num_envs, dtype=bool)
    for _ in range(steps):
        obs, rewards, terminated, truncated, _ = batch.step(act(obs, w, b))
        total += np.where(alive, rewards.mean(axis=1), 0.0)
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    return total


def episode_return(env: fp.FovFormationEnv, w: np.ndarray, b: np.ndarray) -> float:
    """The mean return per agent of one episode of the single PettingZoo environment."""
    obs, _ = env.reset(seed=0)
    total = 0.0
    while env.agents:
        o = np.stack([obs[a] for a in env.possible_agents])
        actions = act(o, w, b)
        obs, rewards, _, _, _ = env.step({a: actions[i] for i, a in enumerate(env.possible_agents)})
        total += float(np.mean(list(rewards.values())))
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=12)
    parser.add_argument("--population", type=int, default=48)
    parser.add_argument("--steps", type=int, default=100, help="environment steps per episode")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    options = {"max_cycles": args.steps, "max_speed": 1.0}
    env = fp.parallel_env("paper-nominal", **options)
    batch = fp.batched_env("paper-nominal", args.population, **options)
    d = env.obs_len
    rng = np.random.default_rng(args.seed)
    mean_w, mean_b = np.zeros((3, d)), np.zeros(3)
    std_w, std_b = np.full((3, d), 0.5), np.full(3, 0.5)
    elite = max(2, args.population // 6)
    before = episode_return(env, mean_w, mean_b)
    for g in range(args.generations):
        w = mean_w + std_w * rng.standard_normal((args.population, 3, d))
        b = mean_b + std_b * rng.standard_normal((args.population, 3))
        returns = population_returns(batch, w, b, args.steps)
        best = np.argsort(returns)[-elite:]
        mean_w, mean_b = w[best].mean(axis=0), b[best].mean(axis=0)
        std_w, std_b = w[best].std(axis=0) + 0.02, b[best].std(axis=0) + 0.02
        print(f"generation {g + 1}: best {returns.max():.2f}, elite mean {returns[best].mean():.2f}")
    after = episode_return(env, mean_w, mean_b)
    print(f"return per agent over {args.steps} steps: before {before:.2f}, after {after:.2f}")


if __name__ == "__main__":
    main()
