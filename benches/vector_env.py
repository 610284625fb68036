"""The batched vector environments against the Python loop they replaced.

`fov.gym.FovLeaderVectorEnv` (`fov.gym.FovAttackVectorEnv`) does a whole vector step in one call
into Rust (actions, integration, observations, rewards, ends, autoresets, in parallel without
the GIL); `fov.gym._LoopLeaderVectorEnv` (`_LoopAttackVectorEnv`) is the previous vector
environment: the task in Python around one batched advance (`_fov.advance_batch`), with the
Lyapunov monitor on as it had it.

Both run `NUM_ENVS` environments with the defaults of `gymnasium.make_vec("fov/Leader-v0",
num_envs=NUM_ENVS)` (or `fov/Attack-v0`; paper-nominal, 10 integration steps of 0.01 s per
environment step) and uniform random actions in [-1, 1], so that episodes end and are reset as
in training. Each
round times both once, back to back (the order reversed every other round); the ratio is taken
within a round, and the medians over the rounds are reported with the smallest and largest
value. An env-step is one environment advanced by one step (a vector step of N environments
is N env-steps).

    python3 benches/vector_env.py [ROUNDS] [SECONDS] [NUM_ENVS] [THREADS] [leader|attack]

ROUNDS (default 7) rounds of about SECONDS (default 2) per variant; THREADS (default 0: one per
core) the vector environments' thread pool; the task `leader` (default) or `attack`. Needs the `fov` package (with gymnasium) installed.
"""

import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import fov.gym


def rate(env, actions, seconds):
    """Env-steps per second of `env` stepped with `actions` (cycled) for about `seconds`."""
    env.reset(seed=0)
    env.step(actions[0])  # warm: the pools' threads started
    steps, start = 0, time.perf_counter()
    while True:
        env.step(actions[steps % len(actions)])
        steps += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps * env.num_envs / elapsed


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    num_envs = int(sys.argv[3]) if len(sys.argv) > 3 else 1024
    threads = (int(sys.argv[4]) or None) if len(sys.argv) > 4 else None
    task = sys.argv[5] if len(sys.argv) > 5 else "leader"
    env_id, cls, loop_cls = {
        "leader": ("fov/Leader-v0", fov.gym.FovLeaderVectorEnv, fov.gym._LoopLeaderVectorEnv),
        "attack": ("fov/Attack-v0", fov.gym.FovAttackVectorEnv, fov.gym._LoopAttackVectorEnv),
    }[task]
    batched = gym.make_vec(env_id, num_envs=num_envs, threads=threads).unwrapped
    assert isinstance(batched, cls)
    loop = loop_cls(num_envs, threads=threads)
    width = batched.single_action_space.shape[0]
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, size=(num_envs, width)).astype(np.float32) for _ in range(16)]
    rates = {"batched": [], "loop": []}
    ratios = []
    for k in range(rounds):
        order = ["batched", "loop"] if k % 2 == 0 else ["loop", "batched"]
        got = {}
        for name in order:
            got[name] = rate(batched if name == "batched" else loop, actions, seconds)
            rates[name].append(got[name])
        ratios.append(got["batched"] / got["loop"])
    print(f"{env_id}, {num_envs} environments, threads={threads or 'one per core'}, {rounds} interleaved rounds")
    for name, label in (("batched", f"{cls.__name__} (one call into Rust)"), ("loop", "Python loop (before)")):
        r = rates[name]
        print(f"  {label:40s} median {statistics.median(r):10.4g} env-steps/s  [{min(r):.4g}, {max(r):.4g}]")
    print(f"  ratio within a round                    median {statistics.median(ratios):10.3g}x  "
          f"[{min(ratios):.3g}, {max(ratios):.3g}]")


if __name__ == "__main__":
    main()
