"""fov.gym: Gymnasium's own checker, seeding, the tasks' rewards and the Rust-batched vector envs."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
import fov  # noqa: E402
import fov.gym  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

# Positions are unbounded: the checker's advice about infinite Box bounds is expected.
INFINITE_BOUNDS = "observation space m"


def checked(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    other = [str(w.message) for w in caught if INFINITE_BOUNDS not in str(w.message)]
    assert other == []


@pytest.mark.parametrize("env_id", ["fov/Leader-v0", "fov/Attack-v0"])
def test_registered_envs_pass_gymnasiums_checker(env_id):
    checked(gym.make(env_id).unwrapped)
    env = gym.make(env_id, render_mode="rgb_array", max_episode_steps=20)
    checked(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10  # something is drawn


def rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("cls", [fov.gym.FovLeaderEnv, fov.gym.FovAttackEnv])
def test_seeded_and_deterministic(cls):
    actions = np.random.default_rng(5).uniform(-1, 1, size=(30, cls().action_space.shape[0])).astype(np.float32)
    o1, r1 = rollout(cls(), 11, actions)
    o2, r2 = rollout(cls(), 11, actions)
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()
    o3, _ = rollout(cls(), 12, actions)
    if cls is fov.gym.FovLeaderEnv:
        # The goal (obs[18:20] is goal - leader) is drawn from the seed.
        assert not np.array_equal(o1[0], o3[0])


def go_to_goal(obs):
    d = obs[18:20]
    return np.array([*(0.4 * d / max(np.linalg.norm(d), 1e-9)), 0.0], dtype=np.float32)


def test_leader_env_rewards_reaching_the_goal_with_every_edge_kept():
    env = fov.gym.FovLeaderEnv()
    obs, info = env.reset(seed=3)
    assert obs.shape == (6 * 3 + 2 + 5,) and info["edges_inside"] == 5
    start = info["distance_m"]
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(go_to_goal(obs))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and not trunc and info["success"] and info["edges_inside"] == 5
    # Progress rewards add up to the distance covered, plus the bonus.
    assert total == pytest.approx(start - info["distance_m"] + env.goal_bonus, abs=1e-9)
    assert info["t_s"] == pytest.approx(steps * env.substeps * 0.01)


def test_leader_env_goal_option_and_truncation():
    env = fov.gym.FovLeaderEnv(max_episode_steps=5)
    obs, info = env.reset(options={"goal": [50.0, 0.0]})
    assert np.allclose(obs[18:20], [40.0, 0.0])
    for k in range(5):
        obs, r, term, trunc, info = env.step(np.zeros(3, dtype=np.float32))
        assert not term and trunc == (k == 4)
    with pytest.raises(fov.FovError, match=r"^leader: expected one of the scenario's leaders \[4\], found 2$"):
        fov.gym.FovLeaderEnv(leader=2)
    with pytest.raises(fov.FovError, match=r"^action\[0\]: expected a finite number, found nan$"):
        env.step(np.array([np.nan, 0, 0]))
    with pytest.raises(fov.FovError, match=r"^action: expected 3 finite numbers in \[-1, 1\], found 'up'$"):
        env.step("up")


def test_attack_env_rewards_breaking_an_edge():
    env = fov.gym.FovAttackEnv(robot=3)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4 * 6 + 5 + 1,) and obs[18 + 2] == 1.0 and info["robot"] == 3
    total, lost = 0.0, 0
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.array([0.0, 1.0], dtype=np.float32))  # push robot 3 sideways
        total += r
        lost += info["edges_lost"]
        if term or trunc:
            break
    assert term and lost == 1 and info["edges_inside"] == 4 and info["min_side_distance_m"] < 0
    assert total > env.loss_bonus
    # No attack, no edge lost within the same time.
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
        assert not term and info["edges_inside"] == 5


def test_attack_env_draws_its_victim_from_the_seed():
    env = fov.gym.FovAttackEnv()
    victims = {env.reset(seed=s)[1]["robot"] for s in range(20)}
    assert len(victims) > 2 and victims <= set(range(1, 7))
    assert env.reset(options={"robot": 5})[1]["robot"] == 5


@pytest.mark.parametrize("single,vector", [
    (fov.gym.FovLeaderEnv, fov.gym.FovLeaderVectorEnv),
    (fov.gym.FovAttackEnv, fov.gym.FovAttackVectorEnv),
])
def test_vector_env_steps_like_its_single_envs_with_next_step_autoreset(single, vector):
    n = 3
    kwargs = {"max_episode_steps": 4}
    venv = vector(n, threads=2, **kwargs)
    envs = [single(**kwargs) for _ in range(n)]
    assert venv.single_observation_space == envs[0].observation_space
    obs, _ = venv.reset(seed=7)
    assert np.array_equal(obs, np.stack([e.reset(seed=7 + i)[0] for i, e in enumerate(envs)]))
    rng = np.random.default_rng(1)
    pending = [False] * n
    resets = 0
    for _ in range(9):
        actions = rng.uniform(-1, 1, size=venv.action_space.shape).astype(np.float32)
        obs, rewards, term, trunc, infos = venv.step(actions)
        for i, e in enumerate(envs):
            if pending[i]:
                resets += 1
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(actions[i])
            assert np.array_equal(obs[i], o) and rewards[i] == r and term[i] == te and trunc[i] == tr
            pending[i] = te or tr
    assert resets >= n  # every episode of at most 4 steps ended and was reset within 9 steps


def test_make_vec_uses_the_rust_batch():
    envs = gym.make_vec("fov/Leader-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, fov.gym.FovLeaderVectorEnv)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (4, 25) and infos["_t_s"].all()
    obs, rewards, term, trunc, infos = envs.step(np.zeros((4, 3), dtype=np.float32))
    assert obs.shape == (4, 25) and np.allclose(infos["t_s"], 0.1)
    envs.close()


def test_the_batch_refuses_the_same_sim_twice_and_gives_every_sim_back():
    a, b = fov.Sim("paper-nominal", record_every=0), fov.Sim("paper-nominal", record_every=0)
    with pytest.raises(fov.FovError, match=r"^runners\[2\]: the same Sim twice in one batch"):
        fov._fov.advance_batch([a._native, b._native, a._native], 10)
    assert a.steps == 0 and b.steps == 0  # nothing stepped, both usable
    assert fov._fov.advance_batch([a._native, b._native], 10) == [10, 10]
    with pytest.raises(fov.FovError, match=r"^threads: expected an integer between 1 and 1024, found 0$"):
        fov._fov.advance_batch([a._native], 1, 0)
    assert fov._fov.advance_batch([a._native, b._native], 5, 2) == [5, 5]
    assert fov._fov.advance_batch([b._native, a._native], 5, 2) == [5, 5]  # the pool is kept
    assert a.step(1) == 1 and b.step(1) == 1 and np.array_equal(a.pose, b.pose) and a.steps == 21


def test_bad_arguments_name_themselves_and_a_step_needs_a_reset():
    from fov.gym import FovAttackEnv, FovAttackVectorEnv, FovLeaderEnv, FovLeaderVectorEnv

    for kwargs, pattern in [
        (dict(edge_penalty=float("nan")), r"^edge_penalty: expected a finite number, found nan$"),
        (dict(goal_bonus=float("inf")), r"^goal_bonus: expected a finite number, found inf$"),
        (dict(max_speed=True), r"^max_speed: expected a finite number > 0, found True$"),
        (dict(leader=4.0), r"^leader: expected one of the scenario's leaders \[4\], found 4\.0$"),
        (dict(goal_distance=("a", "b")), r"^goal_distance\[0\]: expected a finite number, found 'a'$"),
        (dict(goal_distance=(3, 2)), r"^goal_distance: expected \(low, high\) with 0 <= low <= high, found \(3, 2\)$"),
        (dict(goal_distance=(1, 2, 3)), r"^goal_distance: expected \(low, high\)"),
        (dict(goal_distance=None), r"^goal_distance: expected \(low, high\)"),
    ]:
        with pytest.raises(fov.FovError, match=pattern):
            FovLeaderEnv(**kwargs)
    with pytest.raises(fov.FovError, match=r"^loss_bonus: expected a finite number, found 'x'$"):
        FovAttackEnv(loss_bonus="x")
    # numpy scalars are numbers.
    FovLeaderEnv(max_speed=np.float32(0.5))
    FovAttackEnv(robot=np.int64(2))
    env = FovLeaderEnv()
    with pytest.raises(fov.FovError, match=r"^step: expected reset\(\) first"):
        env.step(np.zeros(3))
    with pytest.raises(fov.FovError, match=r"^options: expected keys among \['goal'\], found 'gaol'$"):
        env.reset(options={"gaol": [1.0, 0.0]})
    with pytest.raises(fov.FovError, match=r"^options: expected keys among \['robot'\], found 'robt'$"):
        FovAttackEnv().reset(options={"robt": 2})
    vec = FovLeaderVectorEnv(2)
    with pytest.raises(fov.FovError, match=r"^step: expected reset\(\) first"):
        vec.step(np.zeros((2, 3)))
    vec.reset(seed=np.int64(3))
    with pytest.raises(fov.FovError, match=r"^actions: expected 2 actions, found a scalar$"):
        vec.step(0.0)
    with pytest.raises(fov.FovError, match=r"^seed: expected None, an integer or 2 seeds, found 'x'$"):
        vec.reset(seed="x")
    with pytest.raises(fov.FovError, match=r"^num_envs: expected an integer between 1 and 10000, found 10000000$"):
        FovAttackVectorEnv(10**7)
    with pytest.raises(fov.FovError, match=r"^threads: expected None or an integer between 1 and 1024, found 0$"):
        FovLeaderVectorEnv(2, threads=0)
    with pytest.raises(fov.FovError, match=r"^robot: expected None or a robot number between 1 and 6, found 7$"):
        FovAttackEnv(robot=7)
    with pytest.raises(fov.FovError, match=r'^target: expected "actuator" or "sensor", found \'gps\'$'):
        FovAttackEnv(target="gps")
    with pytest.raises(fov.FovError, match=r"^substeps: expected an integer >= 1, found 0$"):
        FovLeaderEnv(substeps=0)


def single_env_rollout(envs, seed, actions):
    """What a NEXT_STEP-autoreset vector environment must give: each single env stepped in turn,
    reset (no seed) at the step after its episode ended."""
    n = len(envs)
    first = [e.reset(seed=seed + i) for i, e in enumerate(envs)]
    obs = [np.stack([o for o, _ in first])]
    infos = [[info for _, info in first]]
    rewards, terms, truncs = [], [], []
    pending = [False] * n
    for a in actions:
        row = []
        for i, e in enumerate(envs):
            if pending[i]:
                o, info = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(a[i])
            row.append((o, r, te, tr, info))
            pending[i] = te or tr
        obs.append(np.stack([x[0] for x in row]))
        rewards.append([x[1] for x in row])
        terms.append([x[2] for x in row])
        truncs.append([x[3] for x in row])
        infos.append([x[4] for x in row])
    return np.array(obs), np.array(rewards), np.array(terms), np.array(truncs), infos


def vector_rollout(venv, seed, actions):
    obs, info = venv.reset(seed=seed)
    out_obs, infos = [obs], [info]
    rewards, terms, truncs = [], [], []
    for a in actions:
        obs, r, te, tr, info = venv.step(a)
        out_obs.append(obs)
        rewards.append(r)
        terms.append(te)
        truncs.append(tr)
        infos.append(info)
    return np.array(out_obs), np.array(rewards), np.array(terms), np.array(truncs), infos


LEADER_INFO = ["t_s", "distance_m", "edges_inside", "edges_lost", "min_side_distance_m", "success"]
ATTACK_INFO = ["t_s", "robot", "min_side_distance_m", "edges_inside", "edges_lost"]


def assert_same_rollouts(vector_rollout_out, ref, keys):
    o, r, te, tr, infos = ref
    vo, vr, vte, vtr, vinfos = vector_rollout_out
    assert vo.dtype == np.float32 and vo.tobytes() == o.tobytes()
    assert vr.dtype == np.float64 and vr.tobytes() == r.astype(np.float64).tobytes()
    assert np.array_equal(vte, te) and np.array_equal(vtr, tr)
    for vinfo, row in zip(vinfos, infos):
        assert list(vinfo) == [k for key in keys for k in (key, f"_{key}")]
        for key in keys:
            expected = np.array([info[key] for info in row])
            assert vinfo[key].dtype == expected.dtype and vinfo[key].tobytes() == expected.tobytes(), key
            assert vinfo[f"_{key}"].all()


def test_batched_leader_env_gives_the_single_envs_episodes_bit_for_bit_on_any_thread_count():
    n, steps = 7, 70
    # A fast leader loses edges (terminated), near goals are reached (success), other episodes
    # are truncated after 30 steps: every kind of end and its reset is in the rollout.
    kwargs = {"max_episode_steps": 30, "max_speed": 20.0, "max_yaw_rate": 5.0, "goal_distance": (0.2, 1.5)}
    actions = np.random.default_rng(3).uniform(-1, 1, size=(steps, n, 3)).astype(np.float32)
    actions[:, ::2] *= 0.3  # gentler drivers, to keep some episodes to their end
    ref = single_env_rollout([fov.gym.FovLeaderEnv(**kwargs) for _ in range(n)], 40, actions)
    _, _, te, tr, infos = ref
    lost = np.array([[info["edges_lost"] for info in row] for row in infos[1:]])
    success = np.array([[info["success"] for info in row] for row in infos[1:]])
    assert (te & (lost > 0)).sum() >= 3 and (te & success).sum() >= 1 and tr.sum() >= 3
    for threads in (1, 2):
        venv = fov.gym.FovLeaderVectorEnv(n, threads=threads, **kwargs)
        assert_same_rollouts(vector_rollout(venv, 40, actions), ref, LEADER_INFO)


@pytest.mark.parametrize("target", ["actuator", "sensor"])
def test_batched_attack_env_gives_the_single_envs_episodes_bit_for_bit_on_any_thread_count(target):
    n, steps = 6, 60
    # Steady pushes beyond the bounds (clipped) break edges (terminated), the weak ones of the
    # odd environments are truncated after 30 steps; every reset draws its victim from the
    # environment's generator.
    kwargs = {"max_episode_steps": 30, "max_offset": 4.0, "target": target}
    rng = np.random.default_rng(4)
    base = np.sign(rng.uniform(-1, 1, size=(n, 2)))
    actions = (base + 0.3 * rng.uniform(-1, 1, size=(steps, n, 2))).astype(np.float32)
    actions[:, 1::2] *= 0.05
    ref = single_env_rollout([fov.gym.FovAttackEnv(**kwargs) for _ in range(n)], 70, actions)
    _, _, te, tr, infos = ref
    assert te.sum() >= 3 and tr.sum() >= 3
    assert len({info["robot"] for row in infos for info in row}) >= 4
    for threads in (1, 2):
        venv = fov.gym.FovAttackVectorEnv(n, threads=threads, **kwargs)
        assert_same_rollouts(vector_rollout(venv, 70, actions), ref, ATTACK_INFO)


@pytest.mark.parametrize("new,old,kwargs,width", [
    (fov.gym.FovLeaderEnv, fov.gym._LoopLeaderEnv, {"max_episode_steps": 40, "max_speed": 1.0}, 3),
    (fov.gym.FovAttackEnv, fov.gym._LoopAttackEnv, {"max_episode_steps": 40, "max_offset": 3.0}, 2),
    (fov.gym.FovAttackEnv, fov.gym._LoopAttackEnv, {"max_episode_steps": 40, "target": "sensor"}, 2),
])
def test_rust_tasks_are_the_python_ones_they_replaced(new, old, kwargs, width):
    rng = np.random.default_rng(8)
    for seed in range(3):
        e1, e2 = new(**kwargs), old(**kwargs)
        (o1, i1), (o2, i2) = e1.reset(seed=seed), e2.reset(seed=seed)
        ends = 0
        for _ in range(40):
            assert np.allclose(o1, o2, rtol=0, atol=1e-6) and i1 == pytest.approx(i2, rel=1e-12, abs=1e-12)
            a = rng.uniform(-1, 1, size=width).astype(np.float32)
            o1, r1, te1, tr1, i1 = e1.step(a)
            o2, r2, te2, tr2, i2 = e2.step(a)
            assert r1 == pytest.approx(r2, rel=1e-12, abs=1e-12) and (te1, tr1) == (te2, tr2)
            if te1 or tr1:
                ends += 1
                break
        assert ends == 1


@pytest.mark.parametrize("env_id,cls,size", [
    ("fov/Leader-v0", fov.gym.FovLeaderVectorEnv, 25),
    ("fov/Attack-v0", fov.gym.FovAttackVectorEnv, 30),
])
def test_make_vec_gives_the_batched_env_by_default(env_id, cls, size):
    envs = gym.make_vec(env_id, num_envs=3)
    assert isinstance(envs.unwrapped, cls)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=1)
    assert obs.shape == (3, size) and envs.observation_space.contains(obs)
    obs, rewards, term, trunc, infos = envs.step(envs.action_space.sample())
    assert envs.observation_space.contains(obs) and rewards.shape == (3,) and infos["edges_inside"].dtype == np.int64
    envs.close()


def test_batched_attack_env_options_and_a_fixed_victim():
    venv = fov.gym.FovAttackVectorEnv(3, robot=2, max_episode_steps=2)
    _, infos = venv.reset(seed=0)
    assert list(infos["robot"]) == [2, 2, 2]
    _, infos = venv.reset(options={"robot": 5})
    assert list(infos["robot"]) == [5, 5, 5]
    for _ in range(3):  # the episodes end after 2 steps; the resets keep the last victim
        _, _, _, _, infos = venv.step(np.zeros((3, 2)))
    assert list(infos["robot"]) == [5, 5, 5] and list(infos["t_s"]) == [0.0] * 3
    with pytest.raises(fov.FovError, match=r"^options\['robot'\]: expected a robot number between 1 and 6, found 7$"):
        venv.reset(options={"robot": 7})
    with pytest.raises(fov.FovError, match=r"^robots\[1\]: expected a robot number between 1 and 6, found 0$"):
        venv._batch.reset(np.array([1, 0, 1]), *venv._outputs())
    with pytest.raises(fov.FovError, match=r"^actions: expected an array of shape \(3, 2\), found \(3, 3\)$"):
        venv.step(np.zeros((3, 3)))


def test_batched_leader_env_refuses_bad_actions_and_goals_and_steps_nothing_then():
    venv = fov.gym.FovLeaderVectorEnv(3, max_episode_steps=5)
    with pytest.raises(fov.FovError, match=r"^step: expected reset\(\) first"):
        venv.step(np.zeros((3, 3)))
    obs, info = venv.reset(seed=0)
    bad = np.zeros((3, 3))
    bad[1, 2] = np.nan
    with pytest.raises(fov.FovError, match=r"^actions\[1\]\[2\]: expected a finite number, found nan$"):
        venv.step(bad)
    with pytest.raises(fov.FovError, match=r"^actions: expected an array of shape \(3, 3\), found \(3, 2\)$"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(fov.FovError, match=r"^actions: expected 3 rows of 3 finite numbers in \[-1, 1\], found"):
        venv.step([["a", "b", "c"]] * 3)
    with pytest.raises(fov.FovError, match=r"^options\['goal'\]\[0\]: expected a finite number, found inf$"):
        venv.reset(options={"goal": [np.inf, 0.0]})
    goals = np.zeros((3, 2))
    goals[2, 1] = np.inf
    with pytest.raises(fov.FovError, match=r"^goals\[2\]\[1\]: expected a finite number, found inf$"):
        venv._batch.reset(goals, *venv._outputs())
    # Nothing moved: the first step from the reset above is the one a fresh batch takes.
    fresh = fov.gym.FovLeaderVectorEnv(3, max_episode_steps=5)
    fresh.reset(seed=0)
    a = np.full((3, 3), 0.5, dtype=np.float32)
    venv.reset(seed=0)
    assert venv.step(a)[0].tobytes() == fresh.step(a)[0].tobytes()
    # Actions are clipped to [-1, 1], as the single environment clips them.
    assert venv.step(a * 7)[0].tobytes() == fresh.step(np.ones((3, 3)))[0].tobytes()


def test_long_steps_run_interruptibly_with_the_same_numbers():
    # 40 000 integration steps per step: the single env's and the batch's (80 000 in all) run on a
    # worker thread while Python looks for Ctrl-C.
    kwargs = {"substeps": 40_000, "max_episode_steps": 1, "max_speed": 0.01, "max_yaw_rate": 0.01}
    single = fov.gym.FovLeaderEnv(**kwargs)
    o, _ = single.reset(seed=5)
    a = np.array([0.1, 0.0, 0.0], dtype=np.float32)
    o1, r1, te1, tr1, i1 = single.step(a)
    venv = fov.gym.FovLeaderVectorEnv(2, **kwargs)
    vo, _ = venv.reset(seed=[5, 5])
    vo1, vr1, vte1, vtr1, vi1 = venv.step(np.stack([a, a]))
    assert vo.tobytes() == np.stack([o, o]).tobytes() and vo1.tobytes() == np.stack([o1, o1]).tobytes()
    assert list(vr1) == [r1, r1] and i1["t_s"] == pytest.approx(400.0) and list(vi1["t_s"]) == [i1["t_s"]] * 2


@pytest.mark.parametrize("vector", [fov.gym.FovLeaderVectorEnv, fov.gym.FovAttackVectorEnv])
def test_ctrl_c_stops_a_long_vector_step_and_the_batch_needs_a_reset(vector):
    import os
    import signal
    import threading
    import time

    venv = vector(2, substeps=10**7, max_episode_steps=1)  # 2e7 steps: 10 s or more
    venv.reset(seed=0)
    actions = np.zeros(venv.action_space.shape)
    threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        venv.step(actions)
    assert time.monotonic() - start < 5
    with pytest.raises(fov.FovError, match=r"^step: expected reset\(\) first"):
        venv.step(actions)
    obs, infos = venv.reset(seed=0)
    assert list(infos["t_s"]) == [0.0, 0.0]
