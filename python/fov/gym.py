"""Gymnasium environments over the fov simulator (``pip install 'fov[gym]'``).

Importing this module registers:

* ``fov/Leader-v0`` — :class:`FovLeaderEnv`: drive the leader to a goal while every desired
  edge stays inside its field of view.
* ``fov/Attack-v0`` — :class:`FovAttackEnv`: a bounded actuator or sensor fault on one robot,
  rewarded for the damage it does to the topology.

>>> import gymnasium as gym, fov.gym
>>> env = gym.make("fov/Leader-v0")
>>> obs, info = env.reset(seed=0)
>>> envs = gym.make_vec("fov/Leader-v0", num_envs=8, vectorization_mode="vector_entry_point")

Both are seeded (``reset(seed=...)``) and deterministic: the same seed and actions give the same
observations, bit for bit. Every step runs ``substeps`` integration steps of the scenario's
``dt_s`` in Rust with the action held constant. The vector versions
(:class:`FovLeaderVectorEnv`, :class:`FovAttackVectorEnv`, also ``gym.make_vec(...,
vectorization_mode="vector_entry_point")``) advance all their simulations in Rust in parallel
on a thread pool, without the GIL, and reset finished ones on the next step (Gymnasium's
``NEXT_STEP`` autoreset). A vector step is one call into Rust (actions, integration,
observations, rewards, ends and resets of every environment, written into numpy arrays), with
the same per-environment code as the single environment: the episodes of a vector environment
are those of its single environments with the same seeds and actions, bit for bit, on any
number of threads.

Observations and actions are ``float32`` Boxes; actions are normalised to [-1, 1] and scaled by
the environment's bounds. Robots are numbered from 1 in ``info`` and arguments, as everywhere in
fov; index 0 of an array is robot 1.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from . import Scenario, Sim, _as_scenario, _fov
from ._fov import FovError, FovWarning
from ._results import FloatArray

__all__ = ["FovLeaderEnv", "FovAttackEnv", "FovLeaderVectorEnv", "FovAttackVectorEnv"]

ObsArray = np.ndarray[Any, np.dtype[np.float32]]


def _wrap(theta: FloatArray) -> FloatArray:
    out: FloatArray = np.arctan2(np.sin(theta), np.cos(theta))
    return out


def _episode_scenario(scenario: Any, steps: int, monitor: bool = False) -> Scenario:
    """A copy of ``scenario`` whose horizon covers ``steps`` integration steps, with the
    Lyapunov monitor ``monitor`` (off: the same trajectory bit for bit at about half the cost
    of a step of a small swarm; what the environments report of the monitor is evaluated when
    read)."""
    data = _as_scenario(scenario).to_dict()
    data.pop("steps", None)  # an exact step count would override the horizon set here
    data["monitor"] = monitor
    sc = Scenario(data)
    sc.t_final_s = (steps + 1) * float(sc.dt_s)
    return sc


#: Most environments one vector environment holds (each is a simulation of its own).
MAX_NUM_ENVS = 10_000


def _check_options(options: dict[str, Any] | None, known: tuple[str, ...]) -> None:
    """Refuses a reset option this environment does not read (a misspelt key was ignored)."""
    if options is None:
        return
    if not isinstance(options, dict):
        raise FovError(f"options: expected None or a dict, found {options!r}")
    for key in options:
        if key not in known:
            raise FovError(f"options: expected keys among {list(known)}, found {key!r}")


class _FovEnv(gymnasium.Env[ObsArray, ObsArray]):
    """What both environments share: the Sim, the action repeat, the time limit, rendering."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    #: Whether the run keeps the Lyapunov monitor on (see ``_episode_scenario``).
    _monitor = False

    def __init__(self, scenario: Any, substeps: int, max_episode_steps: int, render_mode: str | None):
        substeps = _fov.integer_arg("substeps", substeps, 1)
        max_episode_steps = _fov.integer_arg("max_episode_steps", max_episode_steps, 1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise FovError(f"render_mode: expected None or 'rgb_array', found {render_mode!r}")
        self.substeps = substeps
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        # The episode's horizon is the environment's, shorter than the scenario's own: that its
        # scripted turns fall after it is expected, not news (faults after it still warn).
        episode = _episode_scenario(scenario, substeps * max_episode_steps, self._monitor)
        self.sim = Sim(episode, record_every=0, keep_rows=False, _quiet=("turn-after-end",))
        self.n = self.sim.robots
        self.n_edges = len(self.sim.edges)
        self._k = 0
        self._inside = self.sim.inside
        # Set by reset: a step before it would score a goal that was never drawn.
        self._started = False

    # The vector environments call these three around one batched advance.
    def _apply(self, action: Any) -> None:
        raise NotImplementedError

    def _after_step(self) -> tuple[ObsArray, float, bool, bool, dict[str, Any]]:
        raise NotImplementedError

    def _start(self, options: dict[str, Any] | None) -> tuple[ObsArray, dict[str, Any]]:
        raise NotImplementedError

    def _edges_lost(self) -> int:
        inside = self.sim.inside
        lost = int(np.count_nonzero(self._inside & ~inside))
        self._inside = inside
        return lost

    def _action(self, action: Any) -> FloatArray:
        size = self.action_space.shape[0]  # type: ignore[index]
        a = _fov.vector_arg("action", action, size, f"{size} finite numbers in [-1, 1]")
        clipped: FloatArray = np.clip(a, -1.0, 1.0)
        return clipped

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        super().reset(seed=seed)
        self.sim.reset()
        self._k = 0
        self._inside = self.sim.inside
        out = self._start(options)
        self._started = True
        return out

    def _require_reset(self) -> None:
        if not self._started:
            raise FovError("step: expected reset() first (the episode has not started)")

    def step(self, action: ObsArray) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        self._require_reset()
        self._apply(action)
        self.sim.step(self.substeps)
        return self._after_step()

    def render(self) -> Any:
        if self.render_mode != "rgb_array":
            warnings.warn(
                "render: this environment was made with render_mode=None, so nothing is drawn; "
                "make it with render_mode='rgb_array'",
                FovWarning,
                stacklevel=2,
            )
            return None
        from .animate import render_state

        return render_state(self.sim, goal=getattr(self, "goal", None))


class FovLeaderEnv(_FovEnv):
    """Drive the leader to a goal while the followers keep every desired edge in view.

    **Action** (3,) in [-1, 1]: the leader's world-frame velocity ``[vx, vy, yaw_rate]`` as
    fractions of ``max_speed`` (m/s) and ``max_yaw_rate`` (rad/s), held for ``substeps`` steps.

    **Observation** (3n + 2 + E,) float32: every robot's true x, y (m) and heading θ (rad,
    wrapped to (−π, π]), robot 1 first; then the goal minus the leader's position (m); then 1.0
    for each desired edge inside its FOV (true positions), 0.0 otherwise.

    **Reward** per step: the progress toward the goal in metres (previous distance minus the
    new one), minus ``edge_penalty`` for every desired edge that left its FOV during the step,
    plus ``goal_bonus`` when the goal is reached.

    **Termination**: the leader is within ``goal_radius`` of the goal (success), a desired edge
    left its FOV (failure), or the simulation stopped (diverged state). **Truncation**: after
    ``max_episode_steps`` steps.

    **Reset**: the scenario's initial poses; the goal is drawn at a distance in
    ``goal_distance`` (m) ahead of the leader, within ±60° of its heading, from the seeded
    generator (``options={"goal": [x, y]}`` sets it).

    ``info``: ``t_s``, ``distance_m``, ``edges_inside``, ``edges_lost``, ``min_side_distance_m``,
    ``success``.
    """

    def __init__(
        self,
        scenario: Any = "paper-nominal",
        *,
        leader: int | None = None,
        substeps: int = 10,
        max_episode_steps: int = 300,
        max_speed: float = 0.5,
        max_yaw_rate: float = 0.5,
        goal_distance: tuple[float, float] = (2.0, 5.0),
        goal_radius: float = 0.3,
        edge_penalty: float = 1.0,
        goal_bonus: float = 10.0,
        render_mode: str | None = None,
    ):
        super().__init__(scenario, substeps, max_episode_steps, render_mode)
        self.leader = self.sim._native.leader_number(leader)
        speed, yaw_rate, radius = (
            _fov.number_arg(name, v, positive=True)
            for name, v in (("max_speed", max_speed), ("max_yaw_rate", max_yaw_rate), ("goal_radius", goal_radius))
        )
        interval = "(low, high) with 0 <= low <= high"
        lo, hi = _fov.vector_arg("goal_distance", goal_distance, 2, interval)
        if not 0 <= lo <= hi:
            raise FovError(f"goal_distance: expected {interval}, found {goal_distance!r}")
        self.scale = np.array([speed, speed, yaw_rate])
        self.goal_distance = (lo, hi)
        self.goal_radius = radius
        self.edge_penalty = _fov.number_arg("edge_penalty", edge_penalty)
        self.goal_bonus = _fov.number_arg("goal_bonus", goal_bonus)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        size = 3 * self.n + 2 + self.n_edges
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.goal = np.zeros(2)
        self._distance = 0.0
        self._task = _fov.LeaderTask(
            self.sim._native,
            self.leader,
            self.substeps,
            self.max_episode_steps,
            speed,
            yaw_rate,
            radius,
            self.edge_penalty,
            self.goal_bonus,
        )

    def _info(self, values: tuple[float, float, int, int, float, bool]) -> dict[str, Any]:
        t_s, distance_m, inside, lost, side, success = values
        return {
            "t_s": t_s,
            "distance_m": distance_m,
            "edges_inside": inside,
            "edges_lost": lost,
            "min_side_distance_m": side,
            "success": success,
        }

    def _goal(self, options: dict[str, Any] | None) -> tuple[float, float]:
        _check_options(options, ("goal",))
        if options and "goal" in options:
            x, y = _fov.vector_arg("options['goal']", options["goal"], 2, "[x, y] (2 finite numbers)")
            return (x, y)
        x, y, heading = (float(v) for v in self.sim.pose[self.leader - 1])
        return _draw_goal(self.np_random, (x, y, heading), self.goal_distance)

    def _start(self, options: dict[str, Any] | None) -> tuple[ObsArray, dict[str, Any]]:
        goal = self._goal(options)
        obs, values = self._task.start(self.sim._native, goal)
        self.goal = np.array(goal)
        self._distance = values[1]
        return obs, self._info(values)

    def step(self, action: ObsArray) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        self._require_reset()
        a = self._action(action)
        obs, reward, terminated, truncated, values = self._task.step(self.sim._native, a)
        self._distance = values[1]
        return obs, reward, terminated, truncated, self._info(values)


def _draw_goal(
    rng: np.random.Generator, leader_pose: tuple[float, float, float], goal_distance: tuple[float, float]
) -> tuple[float, float]:
    """The leader task's goal: at a distance drawn in ``goal_distance`` (m) from the leader, in a
    direction within ±60° of its heading (two draws from ``rng``, distance first)."""
    x, y, heading = leader_pose
    r = rng.uniform(*goal_distance)
    phi = heading + rng.uniform(-math.pi / 3, math.pi / 3)
    return (x + r * math.cos(phi), y + r * math.sin(phi))


class FovAttackEnv(_FovEnv):
    """A bounded fault on one robot, rewarded for the damage it does to the sensing topology.

    The scenario runs as written (its leader follows its scripted motion); the attacker adds a
    constant fault on robot ``robot`` for each step.

    **Action** (2,) in [-1, 1]: the fault ``[dx, dy]`` as fractions of ``max_offset``:
    m/s added to the robot's planar velocity (``target="actuator"``) or m added to its measured
    position (``target="sensor"``), held for ``substeps`` steps.

    **Observation** (4n + E + 1,) float32: every robot's true x, y (m) and θ (rad, wrapped),
    robot 1 first; a one-hot of the attacked robot (n); 1.0 for each desired edge inside its
    FOV (E); the smallest side distance of any desired neighbour to its FOV's sides (m).

    **Reward** per step: the decrease of that smallest side distance, in metres (positive when
    a neighbour was pushed toward a side), plus ``loss_bonus`` for every desired edge that left
    its FOV during the step.

    **Termination**: a desired edge left its FOV (the attack succeeded) or the simulation
    stopped. **Truncation**: after ``max_episode_steps`` steps.

    **Reset**: the scenario's initial poses; with ``robot=None`` the attacked robot is drawn
    from every robot by the seeded generator (``options={"robot": r}`` sets it).

    ``info``: ``t_s``, ``robot``, ``min_side_distance_m``, ``edges_inside``, ``edges_lost``.
    """

    def __init__(
        self,
        scenario: Any = "paper-nominal",
        *,
        robot: int | None = None,
        target: str = "actuator",
        max_offset: float = 1.5,
        substeps: int = 10,
        max_episode_steps: int = 200,
        loss_bonus: float = 10.0,
        render_mode: str | None = None,
    ):
        super().__init__(scenario, substeps, max_episode_steps, render_mode)
        self.fixed_robot = None if robot is None else _fov.robot_arg("robot", robot, self.n, or_none=True)
        self.robot = self.fixed_robot if self.fixed_robot is not None else 1
        self.target = _fov.choice_arg("target", target, ["actuator", "sensor"])
        if self.target == "sensor":
            self._require_read_sensors()
        self.max_offset = _fov.number_arg("max_offset", max_offset, positive=True)
        self.loss_bonus = _fov.number_arg("loss_bonus", loss_bonus)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        size = 4 * self.n + self.n_edges + 1
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self._side = 0.0
        self._task = _fov.AttackTask(
            self.sim._native, self.target, self.max_offset, self.substeps, self.max_episode_steps, self.loss_bonus
        )

    def _require_read_sensors(self) -> None:
        """Refuses ``target="sensor"`` where a sensor fault reaches nothing in the closed loop
        (relative sensing without a detector; or, for a fixed ``robot``, one on no desired edge):
        every action would then be without effect."""
        probe = Sim(self.sim.scenario, record_every=0, keep_rows=False, _quiet=("turn-after-end",))
        robots = [self.fixed_robot] if self.fixed_robot is not None else range(1, self.n + 1)
        unread = [probe._native.set_fault(r, [1.0, 0.0], "sensor") for r in robots]
        if all(u is not None for u in unread):
            raise FovError(f"target: 'sensor' attacks reach nothing here: {str(unread[0]).removeprefix('Sim.set_fault: ')}")

    def _info(self, values: tuple[float, int, float, int, int]) -> dict[str, Any]:
        t_s, robot, side, inside, lost = values
        return {
            "t_s": t_s,
            "robot": robot,
            "min_side_distance_m": side,
            "edges_inside": inside,
            "edges_lost": lost,
        }

    def _victim(self, options: dict[str, Any] | None) -> int:
        _check_options(options, ("robot",))
        if options and "robot" in options:
            return _fov.robot_arg("options['robot']", options["robot"], self.n)
        if self.fixed_robot is None:
            return int(self.np_random.integers(1, self.n + 1))
        return self.robot

    def _start(self, options: dict[str, Any] | None) -> tuple[ObsArray, dict[str, Any]]:
        self.robot = self._victim(options)
        obs, values = self._task.start(self.sim._native, self.robot)
        self._side = values[2]
        return obs, self._info(values)

    def step(self, action: ObsArray) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        self._require_reset()
        a = self._action(action)
        obs, reward, terminated, truncated, values = self._task.step(self.sim._native, a)
        self._side = values[2]
        return obs, reward, terminated, truncated, self._info(values)


def _seeds(seed: Any, num_envs: int) -> list[int | None]:
    """One seed per environment: ``seed + i``, or the list given, or None for each."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        return [int(seed) + i for i in range(num_envs)]
    if isinstance(seed, (list, tuple, np.ndarray)):
        seeds = list(seed)
        if len(seeds) != num_envs:
            raise FovError(f"seed: expected {num_envs} seeds, found {len(seeds)}")
        return seeds
    raise FovError(f"seed: expected None, an integer or {num_envs} seeds, found {seed!r}")


class _FovVectorEnv(VectorEnv[ObsArray, ObsArray, ObsArray]):
    """``num_envs`` copies of one environment, their tasks in Python around one advance of
    every simulation in Rust on a thread pool (the vector environment before the batched ones,
    kept for the comparisons of ``benches/vector_env.py`` and the tests)."""

    env_class: type[_FovEnv] = _FovEnv

    def __init__(self, num_envs: int, *, threads: int | None = None, **kwargs: Any):
        num_envs = _fov.integer_arg("num_envs", num_envs, 1, MAX_NUM_ENVS)
        threads = None if threads is None else _fov.integer_arg("threads", threads, 1, _fov.MAX_THREADS, or_none=True)
        self.envs = [self.env_class(**kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.threads = threads
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = gymnasium.vector.utils.batch_space(first.observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(first.action_space, num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
        self.render_mode = None
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        seeds = _seeds(seed, self.num_envs)
        obs: list[ObsArray] = []
        infos: dict[str, Any] = {}
        for i, (env, s) in enumerate(zip(self.envs, seeds)):
            o, info = env.reset(seed=s, options=options)
            obs.append(o)
            infos = self._add_info(infos, info, i)
        self._needs_reset[:] = False
        return np.stack(obs), infos

    def step(self, actions: ObsArray) -> tuple[ObsArray, Any, Any, Any, dict[str, Any]]:
        actions = np.asarray(actions)
        if actions.ndim == 0 or actions.shape[0] != self.num_envs:
            found = "a scalar" if actions.ndim == 0 else f"{actions.shape[0]}"
            raise FovError(f"actions: expected {self.num_envs} actions, found {found}")
        for env in self.envs:
            env._require_reset()
        stepping = [i for i in range(self.num_envs) if not self._needs_reset[i]]
        for i in stepping:
            self.envs[i]._apply(actions[i])
        # The expensive part: every stepping simulation at once, in Rust, without the GIL.
        if stepping:
            _fov.advance_batch([self.envs[i].sim._native for i in stepping], self.envs[0].substeps, self.threads)
        obs = np.zeros((self.num_envs, *self.single_observation_space.shape), dtype=np.float32)  # type: ignore[misc]
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            if self._needs_reset[i]:
                o, info = env.reset()
            else:
                o, r, term, trunc, info = env._after_step()
                rewards[i], terminated[i], truncated[i] = r, term, trunc
            obs[i] = o
            infos = self._add_info(infos, info, i)
        self._needs_reset = terminated | truncated
        return obs, rewards, terminated, truncated, infos


class _BatchedVectorEnv(VectorEnv[ObsArray, ObsArray, ObsArray]):
    """What the batched vector environments share: one environment checks the arguments and
    holds the task's parameters and spaces, a Rust batch steps the ``num_envs`` environments in
    one call per step, and each environment's generator draws what its resets need."""

    env_class: type[_FovEnv] = _FovEnv
    #: The info keys, in the order of the single environment's info.
    info_keys: tuple[str, ...] = ()
    #: The reset option that sets what each episode starts from.
    option_key = ""

    def __init__(self, num_envs: int, *, threads: int | None = None, **kwargs: Any):
        num_envs = _fov.integer_arg("num_envs", num_envs, 1, MAX_NUM_ENVS)
        threads = None if threads is None else _fov.integer_arg("threads", threads, 1, _fov.MAX_THREADS, or_none=True)
        env = self.env_class(**kwargs)
        self._env = env
        self.num_envs = num_envs
        self.threads = threads
        self._batch = self._make_batch(env, num_envs, threads)
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = gymnasium.vector.utils.batch_space(env.observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(env.action_space, num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
        self.render_mode = None
        self._rngs: list[np.random.Generator | None] = [None] * num_envs

    # What each task adds.
    def _make_batch(self, env: Any, num_envs: int, threads: int | None) -> Any:
        raise NotImplementedError

    def _draw(self, i: int) -> None:
        """Draws what environment i's next episode starts from into the batch's start array."""
        raise NotImplementedError

    def _set_all(self, value: Any) -> None:
        """Every environment's episode starts from the reset option ``value``."""
        raise NotImplementedError

    def _starts(self) -> Any:
        raise NotImplementedError

    def _info_arrays(self) -> tuple[Any, ...]:
        raise NotImplementedError

    def _info_columns(self, arrays: tuple[Any, ...]) -> tuple[Any, ...]:
        raise NotImplementedError

    def _rng(self, i: int) -> np.random.Generator:
        rng = self._rngs[i]
        if rng is None:
            rng, _ = seeding.np_random()
            self._rngs[i] = rng
        return rng

    def _outputs(self) -> tuple[Any, ...]:
        n = self.num_envs
        common = (
            np.empty((n, self._batch.obs_len), dtype=np.float32),
            np.empty(n),
            np.empty(n, dtype=bool),
            np.empty(n, dtype=bool),
        )
        return common + self._info_arrays()

    def _result(self, out: tuple[Any, ...]) -> tuple[ObsArray, Any, Any, Any, dict[str, Any]]:
        obs, reward, terminated, truncated = out[:4]
        infos: dict[str, Any] = {}
        for key, column in zip(self.info_keys, self._info_columns(out[4:])):
            infos[key] = column
            infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return obs, reward, terminated, truncated, infos

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsArray, dict[str, Any]]:
        seeds = _seeds(seed, self.num_envs)
        _check_options(options, (self.option_key,))
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i], _ = seeding.np_random(s)
        if options and self.option_key in options:
            self._set_all(options[self.option_key])
        else:
            for i in range(self.num_envs):
                self._draw(i)
        out = self._outputs()
        self._batch.reset(self._starts(), *out)
        obs, _, _, _, infos = self._result(out)
        return obs, infos

    def step(self, actions: ObsArray) -> tuple[ObsArray, Any, Any, Any, dict[str, Any]]:
        a = np.asarray(actions)
        if a.ndim == 0 or a.shape[0] != self.num_envs:
            found = "a scalar" if a.ndim == 0 else f"{a.shape[0]}"
            raise FovError(f"actions: expected {self.num_envs} actions, found {found}")
        width = self.single_action_space.shape[0]  # type: ignore[index]
        try:
            a64: FloatArray = np.ascontiguousarray(a, dtype=np.float64)
        except (TypeError, ValueError):
            expected = f"{self.num_envs} rows of {width} finite numbers in [-1, 1]"
            raise FovError(f"actions: expected {expected}, found an array of {a.dtype}") from None
        if a64.shape != (self.num_envs, width):
            raise FovError(f"actions: expected an array of shape ({self.num_envs}, {width}), found {a64.shape}")
        for i in np.flatnonzero(self._batch.needs_reset):
            self._draw(int(i))
        out = self._outputs()
        self._batch.step(a64, self._starts(), *out)
        return self._result(out)


class FovLeaderVectorEnv(_BatchedVectorEnv):
    """``num_envs`` :class:`FovLeaderEnv` stepped together in Rust (keyword arguments as
    :class:`FovLeaderEnv`, plus ``threads``: the thread pool's size, default one per core).
    ``reset(seed=s)`` seeds environment i with ``s + i``.

    A step is one call into Rust: every environment's action applied, ``substeps`` integration
    steps, its observation, reward, ends and info written into numpy arrays, in parallel and
    without the GIL; an environment whose episode ended at the last step is reset instead
    (Gymnasium's ``NEXT_STEP`` autoreset: that step reports the new episode's first
    observation, reward 0 and neither end). Only the goals of the environments being reset are
    drawn in Python, each from its environment's own generator, as :class:`FovLeaderEnv` draws
    them. Each environment runs the same Rust code as :class:`FovLeaderEnv`: the episodes are
    the same bit for bit, whatever the number of threads."""

    env_class = FovLeaderEnv
    info_keys = ("t_s", "distance_m", "edges_inside", "edges_lost", "min_side_distance_m", "success")
    option_key = "goal"

    def _make_batch(self, env: Any, num_envs: int, threads: int | None) -> Any:
        sc = env.sim.scenario
        batch = _fov.LeaderBatch(env._task, sc.to_toml(), sc._origin(), num_envs, threads)
        x, y, heading = batch.initial_leader_pose
        self._leader_pose = (x, y, heading)
        self._goals = np.zeros((num_envs, 2))
        return batch

    def _draw(self, i: int) -> None:
        self._goals[i] = _draw_goal(self._rng(i), self._leader_pose, self._env.goal_distance)  # type: ignore[attr-defined]

    def _set_all(self, value: Any) -> None:
        self._goals[:] = _fov.vector_arg("options['goal']", value, 2, "[x, y] (2 finite numbers)")

    def _starts(self) -> Any:
        return self._goals

    def _info_arrays(self) -> tuple[Any, ...]:
        n = self.num_envs
        return (np.empty((3, n)), np.empty((2, n), dtype=np.int64), np.empty(n, dtype=bool))

    def _info_columns(self, arrays: tuple[Any, ...]) -> tuple[Any, ...]:
        reals, counts, success = arrays
        return (reals[0], reals[1], counts[0], counts[1], reals[2], success)


class FovAttackVectorEnv(_BatchedVectorEnv):
    """``num_envs`` :class:`FovAttackEnv` stepped together in Rust (keyword arguments as
    :class:`FovAttackEnv`, plus ``threads``). ``reset(seed=s)`` seeds environment i with
    ``s + i``. A step is one call into Rust, as :class:`FovLeaderVectorEnv`'s; the attacked
    robots of the environments being reset are drawn in Python from their generators. The
    episodes are those of :class:`FovAttackEnv` bit for bit."""

    env_class = FovAttackEnv
    info_keys = ("t_s", "robot", "min_side_distance_m", "edges_inside", "edges_lost")
    option_key = "robot"

    def _make_batch(self, env: Any, num_envs: int, threads: int | None) -> Any:
        sc = env.sim.scenario
        batch = _fov.AttackBatch(env._task, sc.to_toml(), sc._origin(), num_envs, threads)
        self._robots = np.full(num_envs, env.robot, dtype=np.int64)
        return batch

    def _draw(self, i: int) -> None:
        env: FovAttackEnv = self._env  # type: ignore[assignment]
        if env.fixed_robot is None:
            self._robots[i] = int(self._rng(i).integers(1, env.n + 1))

    def _set_all(self, value: Any) -> None:
        self._robots[:] = _fov.robot_arg("options['robot']", value, self._env.n)

    def _starts(self) -> Any:
        return self._robots

    def _info_arrays(self) -> tuple[Any, ...]:
        n = self.num_envs
        return (np.empty((2, n)), np.empty((3, n), dtype=np.int64))

    def _info_columns(self, arrays: tuple[Any, ...]) -> tuple[Any, ...]:
        reals, counts = arrays
        return (reals[0], counts[0], reals[1], counts[1], counts[2])


class _LoopLeaderEnv(FovLeaderEnv):
    """The leader task written in Python over :class:`fov.Sim` (the implementation before the
    Rust one of :class:`FovLeaderEnv`), kept for ``benches/vector_env.py`` and as a cross-check:
    the same episodes up to the last bits of the heading's wrap and the distance (NumPy's
    arithmetic instead of Rust's). Its runs keep the monitor on, as they did."""

    _monitor = True

    def _leader_xy(self) -> FloatArray:
        out: FloatArray = self.sim.pose[self.leader - 1, :2]
        return out

    def _obs(self) -> ObsArray:
        pose = self.sim.pose
        pose[:, 2] = _wrap(pose[:, 2])
        parts = [pose.ravel(), self.goal - pose[self.leader - 1, :2], self._inside.astype(np.float64)]
        return np.concatenate(parts).astype(np.float32)

    def _loop_info(self, lost: int) -> dict[str, Any]:
        return {
            "t_s": self.sim.t,
            "distance_m": self._distance,
            "edges_inside": int(np.count_nonzero(self._inside)),
            "edges_lost": lost,
            "min_side_distance_m": float(self.sim.monitor["min_side_distance_m"]),
            "success": self._distance < self.goal_radius,
        }

    def _start(self, options: dict[str, Any] | None) -> tuple[ObsArray, dict[str, Any]]:
        self.goal = np.array(self._goal(options))
        self._distance = float(np.linalg.norm(self.goal - self._leader_xy()))
        return self._obs(), self._loop_info(0)

    def _apply(self, action: Any) -> None:
        self.sim.set_leader_input(self.leader, self._action(action) * self.scale)

    def _after_step(self) -> tuple[ObsArray, float, bool, bool, dict[str, Any]]:
        self._k += 1
        lost = self._edges_lost()
        d = float(np.linalg.norm(self.goal - self._leader_xy()))
        reward = self._distance - d - self.edge_penalty * lost
        self._distance = d
        success = d < self.goal_radius
        if success:
            reward += self.goal_bonus
        terminated = success or lost > 0 or not bool(self._inside.all()) or self.sim.stopped is not None
        truncated = not terminated and self._k >= self.max_episode_steps
        return self._obs(), float(reward), bool(terminated), bool(truncated), self._loop_info(lost)

    def step(self, action: ObsArray) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        return _FovEnv.step(self, action)


class _LoopLeaderVectorEnv(_FovVectorEnv):
    """:class:`_LoopLeaderEnv` in the Python loop of :class:`_FovVectorEnv` (the vector
    environment before :class:`FovLeaderVectorEnv`), for ``benches/vector_env.py``."""

    env_class = _LoopLeaderEnv


class _LoopAttackEnv(FovAttackEnv):
    """The attack task written in Python over :class:`fov.Sim` (the implementation before the
    Rust one of :class:`FovAttackEnv`), kept as a cross-check. Its runs keep the monitor on, as
    they did."""

    _monitor = True

    def _obs(self) -> ObsArray:
        pose = self.sim.pose
        pose[:, 2] = _wrap(pose[:, 2])
        one_hot = np.zeros(self.n)
        one_hot[self.robot - 1] = 1.0
        parts = [pose.ravel(), one_hot, self._inside.astype(np.float64), np.array([self._side])]
        return np.concatenate(parts).astype(np.float32)

    def _loop_info(self, lost: int) -> dict[str, Any]:
        return {
            "t_s": self.sim.t,
            "robot": self.robot,
            "min_side_distance_m": self._side,
            "edges_inside": int(np.count_nonzero(self._inside)),
            "edges_lost": lost,
        }

    def _start(self, options: dict[str, Any] | None) -> tuple[ObsArray, dict[str, Any]]:
        self.robot = self._victim(options)
        self._side = float(self.sim.monitor["min_side_distance_m"])
        return self._obs(), self._loop_info(0)

    def _apply(self, action: Any) -> None:
        self.sim.set_fault(self.robot, self._action(action) * self.max_offset, target=self.target)

    def _after_step(self) -> tuple[ObsArray, float, bool, bool, dict[str, Any]]:
        self._k += 1
        lost = self._edges_lost()
        side = float(self.sim.monitor["min_side_distance_m"])
        reward = (self._side - side) + self.loss_bonus * lost
        self._side = side
        terminated = lost > 0 or not bool(self._inside.all()) or self.sim.stopped is not None
        truncated = not terminated and self._k >= self.max_episode_steps
        return self._obs(), float(reward), bool(terminated), bool(truncated), self._loop_info(lost)

    def step(self, action: ObsArray) -> tuple[ObsArray, SupportsFloat, bool, bool, dict[str, Any]]:
        return _FovEnv.step(self, action)


class _LoopAttackVectorEnv(_FovVectorEnv):
    """:class:`_LoopAttackEnv` in the Python loop (the vector environment before
    :class:`FovAttackVectorEnv`)."""

    env_class = _LoopAttackEnv


def _register() -> None:
    for env_id, name in (("fov/Leader-v0", "FovLeader"), ("fov/Attack-v0", "FovAttack")):
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"fov.gym:{name}Env",
                vector_entry_point=f"fov.gym:{name}VectorEnv",
            )


_register()
