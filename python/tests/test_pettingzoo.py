"""fov.pettingzoo: the ParallelEnv contract, the AEC conversion, what an agent observes and earns,
and the batched engine's episodes equal to the single environment's bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

import fov  # noqa: E402
import fov.pettingzoo as fp  # noqa: E402


def test_parallel_api_and_the_aec_conversion_pass_pettingzoos_tests() -> None:
    from pettingzoo.test import api_test, parallel_api_test

    with pytest.warns(fov.FovWarning, match="reads no options"):
        parallel_api_test(fp.parallel_env("paper-nominal", max_cycles=30), num_cycles=60)
    api_test(fp.env("paper-detector", max_cycles=10), num_cycles=30)
    env = fp.parallel_env("paper-nominal")
    assert env.possible_agents == [f"robot_{i}" for i in range(1, 7)]
    assert env.observation_space("robot_3") is env.observation_space("robot_3")
    with pytest.raises(fov.FovError, match=r"^agent: expected one of robot_1 \.\.\. robot_6, found 'robot_7'"):
        env.action_space("robot_7")


def body(theta: float, r: np.ndarray) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([c * r[0] + s * r[1], -s * r[0] + c * r[1]])


def test_an_agent_observes_its_cameras_and_earns_the_formation_reward() -> None:
    env = fp.parallel_env("paper-nominal", max_cycles=50, formation_weight=0.25)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(4)
    for _ in range(5):
        actions = {a: rng.uniform(-1, 1, 3) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
    pose = env.sim.pose
    edges = [tuple(e) for e in env.sim.edges]
    ld = 5.0
    err = {e: float(np.linalg.norm(pose[e[0] - 1, :2] + ld * np.array([math.cos(pose[e[0] - 1, 2]), math.sin(pose[e[0] - 1, 2])]) - pose[e[1] - 1, :2])) for e in edges}
    team = sum(err.values()) / len(err)
    for i in range(1, 7):
        o = obs[f"robot_{i}"]
        out = [e for e in edges if e[0] == i]
        assert env.slots == 1 and o.shape == (7,)
        if out:
            j = out[0][1]
            z = body(pose[i - 1, 2], pose[j - 1, :2] - pose[i - 1, :2])
            assert o[0] == 1.0 and np.allclose(o[1:3], z, atol=1e-5) and o[3] == 1.0
        else:
            assert np.all(o[:4] == 0.0)  # the leader sees nobody
        assert np.all(o[4:] == 0.0)  # no detector: no flags
        touching = [err[e] for e in edges if i in e]
        own = sum(touching) / len(touching)
        expected = 1.0 - 0.75 * min(own / ld, 1.0) - 0.25 * min(team / ld, 1.0)
        assert rewards[f"robot_{i}"] == pytest.approx(expected, rel=1e-12)
        assert infos[f"robot_{i}"]["formation_error_m"] == pytest.approx(own, rel=1e-12)


def test_the_detector_flags_the_attacked_robot() -> None:
    env = fp.parallel_env("paper-detector", max_cycles=400)
    env.reset()
    flags = np.zeros((6, 3))
    while env.agents:
        obs, *_ = env.step({a: np.zeros(3) for a in env.agents})
        flags = np.stack([obs[f"robot_{i}"][-3:] for i in range(1, 7)])
        if flags.any():
            break
    alarmed = {(a["robot"], a["kind"]) for a in env.sim.alarms}
    kinds = ["sensor", "actuator", "camera"]
    assert alarmed
    assert {(i + 1, kinds[k]) for i, k in zip(*np.nonzero(flags))} == alarmed


def run_single(actions: np.ndarray, k: int, **options) -> list[tuple[np.ndarray, np.ndarray, bool, bool]]:  # type: ignore[no-untyped-def]
    env = fp.parallel_env("paper-nominal", **options)
    o, _ = env.reset()
    out = []
    needs_reset = False
    for a in actions[:, k]:
        if needs_reset:
            o, _ = env.reset()
            r = {x: 0.0 for x in env.possible_agents}
            term = trunc = False
        else:
            o, r, te, tr, _ = env.step({x: a[i] for i, x in enumerate(env.possible_agents)})
            term, trunc = te["robot_1"], tr["robot_1"]
        out.append((np.stack([o[x] for x in env.possible_agents]), np.array([r[x] for x in env.possible_agents]), term, trunc))
        needs_reset = term or trunc
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_the_batched_engine_gives_the_single_environments_episodes_bit_for_bit(threads: int) -> None:
    options = {"max_cycles": 7, "max_speed": 3.0}
    n_envs, steps = 3, 20
    rng = np.random.default_rng(11)
    actions = rng.uniform(-1.2, 1.2, (steps, n_envs, 6, 3))
    batch = fp.batched_env("paper-nominal", n_envs, threads=threads, **options)
    obs, _ = batch.reset()
    got = []
    for a in actions:
        o, r, te, tr, _ = batch.step(a)
        got.append((o.copy(), r.copy(), te.copy(), tr.copy()))
    assert any(g[3].any() for g in got)  # the episodes were truncated and reset
    for k in range(n_envs):
        for (o, r, te, tr), (so, sr, ste, str_) in zip(got, run_single(actions, k, **options)):
            np.testing.assert_array_equal(o[k], so)
            np.testing.assert_array_equal(r[k], sr)
            assert (te[k], tr[k]) == (ste, str_)


def test_bad_actions_and_options_are_refused_by_name() -> None:
    env = fp.parallel_env("paper-nominal")
    with pytest.raises(fov.FovError, match=r"^step: expected reset\(\) first"):
        env.step({})
    env.reset()
    zero = {a: np.zeros(3) for a in env.agents}
    with pytest.raises(fov.FovError, match=r"found none for 'robot_6'"):
        env.step({a: v for a, v in zero.items() if a != "robot_6"})
    with pytest.raises(fov.FovError, match=r"'robot_9' is not an agent"):
        env.step({**zero, "robot_9": np.zeros(3)})
    with pytest.raises(fov.FovError, match=r"^actions\['robot_2'\]"):
        env.step({**zero, "robot_2": [0.0, math.nan, 0.0]})
    for bad, match in ((dict(formation_weight=1.5), r"^formation_weight: expected a number in \[0, 1\], found 1\.5"), (dict(max_speed=0), "max_speed")):
        with pytest.raises(fov.FovError, match=match):
            fp.parallel_env("paper-nominal", **bad)
    batch = fp.batched_env("paper-nominal", 2)
    batch.reset()
    with pytest.raises(fov.FovError, match=r"^actions: expected an array of shape \(2, 6, 3\), found \(2, 6\)"):
        batch.step(np.zeros((2, 6)))
    a = np.zeros((2, 6, 3))
    a[1, 4, 2] = math.inf
    with pytest.raises(fov.FovError, match=r"^actions\[1\]\[4\]\[2\]: expected a finite number, found inf"):
        batch.step(a)
