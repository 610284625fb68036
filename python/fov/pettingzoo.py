"""PettingZoo environments over the fov simulator: one agent per robot (``pip install
'fov[pettingzoo]'``).

>>> import fov.pettingzoo
>>> env = fov.pettingzoo.parallel_env("paper-nominal")
>>> observations, infos = env.reset(seed=0)
>>> actions = {agent: env.action_space(agent).sample() for agent in env.agents}
>>> observations, rewards, terminations, truncations, infos = env.step(actions)

The task (the formation task of ``fov_sim::agents``, written once in Rust for this environment
and for :func:`batched_env`): agent ``robot_i`` is robot i. It **observes** only what robot i has
in the paper's model: for each of its desired out-neighbours j (ascending), a slot of four
numbers (1 when its camera measures j, the body-frame measurement z_ij in m, x forward and y left,
camera faults included, and its gain k_ij), zero slots up to the largest out-degree (the first
number of a slot is its mask), and three detector flags (an alarm of kind sensor, actuator,
camera raised on robot i during the episode). It **acts** with its own velocity command in
[-1, 1]³: forward and left speed as fractions of ``max_speed`` (m/s) and yaw rate as a fraction of
``max_yaw_rate`` (rad/s), in its body frame at the start of the step, held in the world frame for
``substeps`` integration steps, and added to the paper's law as the robot's exogenous input
u_ext (so the observer and the detector know it as a command, not as a fault). The scenario's
scripted leader motions are replaced: the leaders' agents drive them. Its **reward** is
``1 - (1 - w) min(e_i / L_d, 1) - w min(e / L_d, 1) - edge_penalty * lost_i``: e_i the mean
formation error ‖p_a + L_d h_a − p_b‖ (m) of the desired edges touching robot i, e that mean over
every edge, L_d the quality map's look-ahead, w = ``formation_weight`` in [0, 1], lost_i the edges
touching i that left their FOV during the step. A step that keeps every edge earns between 0 and
1, so a longer episode is always worth more and losing an edge never pays. The episode ends for every agent
when a desired edge leaves its FOV (or the run diverges), and is truncated after ``max_cycles``
steps.

Episodes are deterministic: the scenario's initial poses, the same actions giving the same
observations bit for bit; ``reset(seed=s)`` seeds the agents' action spaces (their ``sample()``).
:func:`batched_env` steps many swarms in one call into Rust, in parallel and without the GIL,
with the same per-swarm code, so its episodes are those of :func:`parallel_env`.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

try:
    from pettingzoo import ParallelEnv  # type: ignore[import-untyped]
    from pettingzoo.utils.conversions import parallel_to_aec  # type: ignore[import-untyped]
except ImportError as e:  # pragma: no cover - depends on the environment
    from ._fov import FovError

    raise FovError("fov.pettingzoo needs PettingZoo (pip install 'fov[pettingzoo]')") from e
from gymnasium import spaces

from . import Scenario, Sim, _as_scenario, _fov
from ._fov import FovError
from .gym import MAX_NUM_ENVS, _episode_scenario

__all__ = ["FovFormationEnv", "FovFormationBatchedEnv", "parallel_env", "env", "batched_env", "formation_scenario"]

ObsArray = np.ndarray[Any, np.dtype[np.float32]]


def formation_scenario(scenario: Any, steps: int) -> Scenario:
    """The scenario the environment runs: ``scenario`` with a horizon of ``steps`` integration
    steps, the Lyapunov monitor off (the same trajectory at about half the cost; nothing here
    reads it), and every robot driven by a ``velocity`` leader motion (zero until its agent
    acts), which replaces the scenario's own leader motions."""
    sc = _episode_scenario(_as_scenario(scenario), steps, False)
    # The leader motions (and so their turns after the horizon) are replaced below.
    n = Sim(sc, record_every=0, keep_rows=False, _quiet=("turn-after-end",)).robots
    data = sc.to_dict()
    data["leaders"] = [{"robot": i, "motion": "velocity", "velocity": [0.0, 0.0, 0.0]} for i in range(1, n + 1)]
    return Scenario(data)


def _params(
    substeps: int, max_cycles: int, max_speed: float, max_yaw_rate: float, edge_penalty: float, formation_weight: float
) -> tuple[int, int, float, float, float, float]:
    return (
        _fov.integer_arg("substeps", substeps, 1),
        _fov.integer_arg("max_cycles", max_cycles, 1),
        _fov.number_arg("max_speed", max_speed, positive=True),
        _fov.number_arg("max_yaw_rate", max_yaw_rate, positive=True),
        _fov.number_arg("edge_penalty", edge_penalty),
        _fov.number_arg("formation_weight", formation_weight),  # [0, 1]: checked by the task
    )


class FovFormationEnv(ParallelEnv[str, ObsArray, ObsArray]):  # type: ignore[misc]
    """The formation task as a PettingZoo ``ParallelEnv`` (module docs); :func:`parallel_env`
    makes it."""

    metadata = {"name": "fov_formation_v0", "render_modes": ["rgb_array"], "render_fps": 10, "is_parallelizable": True}

    def __init__(
        self,
        scenario: Any = "paper-nominal",
        *,
        substeps: int = 10,
        max_cycles: int = 300,
        max_speed: float = 0.5,
        max_yaw_rate: float = 0.5,
        edge_penalty: float = 1.0,
        formation_weight: float = 0.5,
        render_mode: str | None = None,
    ):
        params = _params(substeps, max_cycles, max_speed, max_yaw_rate, edge_penalty, formation_weight)
        if render_mode is not None and render_mode != "rgb_array":
            raise FovError(f"render_mode: expected None or 'rgb_array', found {render_mode!r}")
        self.render_mode = render_mode
        self.substeps, self.max_cycles = params[0], params[1]
        self.scenario = formation_scenario(scenario, self.substeps * self.max_cycles)
        self.sim = Sim(self.scenario, record_every=0, keep_rows=False)
        self._task = _fov.FormationTask(self.sim._native, *params)
        self.n = self.sim.robots
        self.obs_len = int(self._task.obs_len)
        self.slots = int(self._task.slots)
        self.possible_agents = [f"robot_{i}" for i in range(1, self.n + 1)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-np.inf, np.inf, shape=(self.obs_len,), dtype=np.float32)
        self._action_spaces = {a: spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32) for a in self.possible_agents}

    @functools.lru_cache(maxsize=None)  # noqa: B019 - one space object per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Box:
        self._index(agent)
        return self._obs_space

    @functools.lru_cache(maxsize=None)  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._index(agent)
        return self._action_spaces[agent]

    def _index(self, agent: Any) -> int:
        if agent not in self.possible_agents:
            raise FovError(f"agent: expected one of robot_1 ... robot_{self.n}, found {agent!r}")
        return self.possible_agents.index(agent)

    def _dicts(self, arrays: Any, info: tuple[float, int, int, float]) -> tuple[dict[str, ObsArray], dict[str, Any], dict[str, dict[str, Any]]]:
        obs, reward, error, lost = arrays
        t_s, inside, lost_all, swarm_error = info
        observations = {a: obs[i] for i, a in enumerate(self.possible_agents)}
        rewards = {a: float(reward[i]) for i, a in enumerate(self.possible_agents)}
        infos = {
            a: {
                "t_s": t_s,
                "formation_error_m": float(error[i]),
                "edges_lost": int(lost[i]),
                "swarm_formation_error_m": swarm_error,
                "edges_inside": inside,
                "swarm_edges_lost": lost_all,
            }
            for i, a in enumerate(self.possible_agents)
        }
        return observations, rewards, infos

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, ObsArray], dict[str, dict[str, Any]]]:
        if options:
            import warnings

            from ._fov import FovWarning

            # Accepted (the PettingZoo API passes options through), but said: none is read.
            warnings.warn(f"reset: this environment reads no options, found {sorted(options)!r}", FovWarning, stacklevel=2)
        if seed is not None:
            seed = _fov.integer_arg("seed", seed, 0)
            for k, a in enumerate(self.possible_agents):
                self._action_spaces[a].seed(seed + k)
        self.sim.reset()
        arrays, info = self._task.start(self.sim._native)
        self.agents = list(self.possible_agents)
        observations, _, infos = self._dicts(arrays, info)
        return observations, infos

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, ObsArray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        if not self.agents:
            raise FovError("step: expected reset() first (no episode is running)")
        if not isinstance(actions, dict):
            raise FovError(f"actions: expected a dict from agent names to actions, found {type(actions).__name__}")
        for a in actions:
            if a not in self.agents:
                raise FovError(f"actions: {a!r} is not an agent of this episode (agents: robot_1 ... robot_{self.n})")
        rows = np.zeros((self.n, 3))
        for i, a in enumerate(self.possible_agents):
            if a not in actions:
                raise FovError(f"actions: expected an action for every agent, found none for {a!r}")
            rows[i] = _fov.vector_arg(f"actions[{a!r}]", actions[a], 3, "3 finite numbers in [-1, 1]")
        arrays, terminated, truncated, info = self._task.step(self.sim._native, rows)
        observations, rewards, infos = self._dicts(arrays, info)
        terminations = {a: bool(terminated) for a in self.possible_agents}
        truncations = {a: bool(truncated) for a in self.possible_agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def state(self) -> ObsArray:
        """The global state (not an agent's observation): every robot's true x, y (m) and θ
        (rad), robot 1 first."""
        out: ObsArray = self.sim.pose.astype(np.float32).ravel()
        return out

    @property
    def state_space(self) -> spaces.Box:
        return spaces.Box(-np.inf, np.inf, shape=(3 * self.n,), dtype=np.float32)

    def render(self) -> Any:
        if self.render_mode != "rgb_array":
            import warnings

            from ._fov import FovWarning

            warnings.warn(
                "render: this environment was made with render_mode=None, so nothing is drawn; make it with render_mode='rgb_array'",
                FovWarning,
                stacklevel=2,
            )
            return None
        from .animate import render_state

        return render_state(self.sim)

    def close(self) -> None:
        return None


def parallel_env(scenario: Any = "paper-nominal", **options: Any) -> FovFormationEnv:
    """The formation task of ``scenario`` (a :class:`fov.Scenario`, a built-in name, TOML text
    or a path) as a PettingZoo ``ParallelEnv``; ``options`` as :class:`FovFormationEnv` takes
    them (``substeps``, ``max_cycles``, ``max_speed``, ``max_yaw_rate``, ``edge_penalty``,
    ``formation_weight``, ``render_mode``)."""
    return FovFormationEnv(scenario, **options)


def env(scenario: Any = "paper-nominal", **options: Any) -> Any:
    """:func:`parallel_env` as a PettingZoo AEC environment (``parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(scenario, **options))


class FovFormationBatchedEnv:
    """``num_envs`` swarms of the formation task stepped together in one call into Rust, in
    parallel and without the GIL, with next-step autoreset (a swarm whose episode ended at one
    step is reset at the next, which reports its first observations, rewards 0 and neither end).

    Arrays, robot 1 first: :meth:`step` takes ``actions`` (N, n, 3) and returns ``obs``
    (N, n, D) float32, ``rewards`` (N, n), ``terminated`` and ``truncated`` (N,) (every agent of a
    swarm ends at once) and ``infos``, a dict of arrays (``t_s``, ``swarm_formation_error_m``,
    ``edges_inside``, ``swarm_edges_lost`` (N,), ``formation_error_m``, ``edges_lost`` (N, n)).
    The arrays are the environment's own, overwritten by the next call. Swarm k's episodes are
    those of :func:`parallel_env` with the same actions, bit for bit."""

    def __init__(self, scenario: Any = "paper-nominal", num_envs: int = 64, *, threads: int | None = None, **options: Any):
        num_envs = _fov.integer_arg("num_envs", num_envs, 1, MAX_NUM_ENVS)
        threads = None if threads is None else _fov.integer_arg("threads", threads, 1, _fov.MAX_THREADS, or_none=True)
        single = FovFormationEnv(scenario, **options)
        self.single = single
        self.num_envs = num_envs
        self.n = single.n
        self.possible_agents = list(single.possible_agents)
        self.obs_len = single.obs_len
        self.single_observation_space = single._obs_space
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        sc = single.scenario
        self._batch = _fov.FormationBatch(single._task, sc.to_toml(), sc._origin(), num_envs, threads)
        self.obs = np.zeros((num_envs, self.n, self.obs_len), dtype=np.float32)
        self.rewards = np.zeros((num_envs, self.n))
        self._error = np.zeros((num_envs, self.n))
        self._lost = np.zeros((num_envs, self.n), dtype=np.int64)
        self.terminated = np.zeros(num_envs, dtype=bool)
        self.truncated = np.zeros(num_envs, dtype=bool)
        self._reals = np.zeros((2, num_envs))
        self._counts = np.zeros((2, num_envs), dtype=np.int64)

    def _outputs(self) -> tuple[Any, ...]:
        return (self.obs, self.rewards, self._error, self._lost, self.terminated, self.truncated, self._reals, self._counts)

    def _infos(self) -> dict[str, Any]:
        return {
            "t_s": self._reals[0],
            "swarm_formation_error_m": self._reals[1],
            "edges_inside": self._counts[0],
            "swarm_edges_lost": self._counts[1],
            "formation_error_m": self._error,
            "edges_lost": self._lost,
        }

    def reset(self, seed: int | None = None) -> tuple[ObsArray, dict[str, Any]]:
        """Every swarm at t = 0; ``seed`` seeds :attr:`single_action_space` (its ``sample()``)."""
        if seed is not None:
            self.single_action_space.seed(_fov.integer_arg("seed", seed, 0))
        self._batch.reset(*self._outputs())
        return self.obs, self._infos()

    def step(self, actions: Any) -> tuple[ObsArray, Any, Any, Any, dict[str, Any]]:
        a = np.ascontiguousarray(actions, dtype=np.float64) if isinstance(actions, np.ndarray) else np.asarray(actions)
        if a.shape != (self.num_envs, self.n, 3):
            raise FovError(f"actions: expected an array of shape ({self.num_envs}, {self.n}, 3), found {a.shape}")
        self._batch.step(np.ascontiguousarray(a, dtype=np.float64), *self._outputs())
        return self.obs, self.rewards, self.terminated, self.truncated, self._infos()


def batched_env(scenario: Any = "paper-nominal", num_envs: int = 64, *, threads: int | None = None, **options: Any) -> FovFormationBatchedEnv:
    """``num_envs`` swarms of :func:`parallel_env`'s task stepped together in Rust
    (:class:`FovFormationBatchedEnv`); ``threads`` the pool's size (default one per core)."""
    return FovFormationBatchedEnv(scenario, num_envs, threads=threads, **options)
