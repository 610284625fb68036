from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "FovError",
    "FovWarning",
    "ScenarioError",
    "GraphError",
    "DesignError",
    "RunStopped",
    "MAX_GRAPH_ROBOTS",
    "MAX_GRAPH_EDGES",
    "MAX_THREADS",
    "builtin_scenarios",
    "builtin_toml",
    "scenario_to_dict",
    "scenario_from_dict",
    "simulate",
    "check_graph",
    "design_observer",
    "potentials",
    "campaign",
    "campaign_merge",
    "campaign_check",
    "cli_main",
    "builtin_campaigns",
    "builtin_campaign_toml",
    "Runner",
    "advance_batch",
    "LeaderTask",
    "LeaderBatch",
    "AttackTask",
    "AttackBatch",
    "FormationTask",
    "FormationBatch",
    "integer_arg",
    "number_arg",
    "vector_arg",
    "flag_arg",
    "robot_arg",
    "choice_arg",
    "read_source",
]

class FovError(Exception): ...
class FovWarning(UserWarning): ...
class ScenarioError(FovError, ValueError): ...
class GraphError(FovError, ValueError): ...
class DesignError(FovError, ValueError): ...

class RunStopped(FovError):
    run: Any  # the partial fov.Run (None when raised without one)

__version__: str
MAX_GRAPH_ROBOTS: int
MAX_GRAPH_EDGES: int
MAX_THREADS: int

def builtin_scenarios() -> list[str]: ...
def builtin_toml(name: str) -> str: ...
def scenario_to_dict(toml_text: str, origin: str) -> dict[str, Any]: ...
def scenario_from_dict(data: dict[str, Any], origin: str) -> str: ...
def simulate(
    toml_text: str, origin: str, log_every: int, log: str | None = None
) -> tuple[str, dict[str, npt.NDArray[Any]]]: ...
def check_graph(n: int, edges: object) -> str: ...
def design_observer(a: object, gamma: float, r: float) -> str: ...
def potentials(
    p_i: object,
    theta_i: object,
    p_j: object,
    range_m: float,
    half_aperture_deg: float,
    lookahead_m: float,
    sigma_sq_m2: float,
    matlab_far_side_half: bool,
) -> dict[str, npt.NDArray[np.float64]]: ...
def campaign(
    text: str,
    origin: str,
    base_dir: str,
    runs: int | None = None,
    threads: int | None = None,
    seed: int | None = None,
    shard: tuple[int, int] | None = None,
) -> tuple[str, dict[str, npt.NDArray[Any]], str]: ...
def campaign_merge(
    text: str,
    origin: str,
    base_dir: str,
    parts: list[str],
    wall_s: float,
    runs: int | None = None,
    seed: int | None = None,
) -> tuple[str, dict[str, npt.NDArray[Any]], str]: ...
def campaign_check(text: str, origin: str, base_dir: str, runs: int | None = None, seed: int | None = None) -> int: ...
def cli_main(argv: list[str], after_help: str | None = None) -> int: ...
def builtin_campaigns() -> list[tuple[str, str]]: ...
def builtin_campaign_toml(name: str) -> str: ...
@final
class Runner:
    def __new__(cls, toml_text: str, origin: str, record_every: int, keep_rows: bool) -> Runner: ...
    def advance(self, n: int) -> int: ...
    def reset(self) -> None: ...
    @property
    def t(self) -> float: ...
    @property
    def steps_taken(self) -> int: ...
    @property
    def steps_left(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def stopped(self) -> tuple[float, str] | None: ...
    @property
    def edges(self) -> list[tuple[int, int]]: ...
    @property
    def leaders(self) -> list[int]: ...
    @property
    def warnings(self) -> list[tuple[str, str]]: ...
    def leader_number(self, value: int | None = None) -> int: ...
    @property
    def fov(self) -> tuple[float, float]: ...
    @property
    def triangles(self) -> npt.NDArray[np.float64]: ...
    @property
    def pose(self) -> npt.NDArray[np.float64]: ...
    @property
    def pose_estimate(self) -> npt.NDArray[np.float64]: ...
    @property
    def measured(self) -> npt.NDArray[np.float64]: ...
    @property
    def e_tilde(self) -> npt.NDArray[np.float64]: ...
    @property
    def gains(self) -> npt.NDArray[np.float64]: ...
    @property
    def inside(self) -> npt.NDArray[np.bool_]: ...
    @property
    def acting(self) -> npt.NDArray[np.bool_]: ...
    @property
    def cost(self) -> npt.NDArray[np.float64]: ...
    @property
    def monitor(self) -> dict[str, float]: ...
    def set_leader_input(self, robot: int, velocity: object) -> None: ...
    def set_fault(self, robot: int, offset: object, target: str) -> str | None: ...
    def set_camera_fault(self, edge: object, offset: object, dropout: bool) -> None: ...
    def start_live(self, port: int, realtime: bool, rate_hz: float, wait_s: float) -> str: ...
    def stop_live(self, grace_s: float) -> None: ...
    @property
    def live_url(self) -> str | None: ...
    @property
    def live_subscribed(self) -> bool: ...
    @property
    def live_clients(self) -> int: ...
    def record(self) -> tuple[str, dict[str, npt.NDArray[Any]]]: ...
    def summary(self) -> str: ...

def advance_batch(runners: list[Runner], n: int, threads: int | None = None) -> list[int]: ...
@final
class LeaderTask:
    def __new__(
        cls,
        sim: Runner,
        leader: int,
        substeps: int,
        max_episode_steps: int,
        max_speed: float,
        max_yaw_rate: float,
        goal_radius: float,
        edge_penalty: float,
        goal_bonus: float,
    ) -> LeaderTask: ...
    def start(
        self, sim: Runner, goal: tuple[float, float]
    ) -> tuple[npt.NDArray[np.float32], tuple[float, float, int, int, float, bool]]: ...
    def step(
        self, sim: Runner, action: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, tuple[float, float, int, int, float, bool]]: ...
    @property
    def obs_len(self) -> int: ...

@final
class LeaderBatch:
    def __new__(
        cls, task: LeaderTask, toml_text: str, origin: str, num_envs: int, threads: int | None = None
    ) -> LeaderBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def initial_leader_pose(self) -> list[float]: ...
    @property
    def needs_reset(self) -> npt.NDArray[np.bool_]: ...
    def reset(
        self,
        goals: npt.NDArray[np.float64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
        success: npt.NDArray[np.bool_],
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float64],
        goals: npt.NDArray[np.float64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
        success: npt.NDArray[np.bool_],
    ) -> None: ...

@final
class AttackTask:
    def __new__(
        cls,
        sim: Runner,
        target: str,
        max_offset: float,
        substeps: int,
        max_episode_steps: int,
        loss_bonus: float,
    ) -> AttackTask: ...
    def start(
        self, sim: Runner, robot: int
    ) -> tuple[npt.NDArray[np.float32], tuple[float, int, float, int, int]]: ...
    def step(
        self, sim: Runner, action: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, tuple[float, int, float, int, int]]: ...
    @property
    def obs_len(self) -> int: ...

@final
class AttackBatch:
    def __new__(
        cls, task: AttackTask, toml_text: str, origin: str, num_envs: int, threads: int | None = None
    ) -> AttackBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def needs_reset(self) -> npt.NDArray[np.bool_]: ...
    def reset(
        self,
        robots: npt.NDArray[np.int64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float64],
        robots: npt.NDArray[np.int64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
    ) -> None: ...

@final
class FormationTask:
    def __new__(
        cls,
        sim: Runner,
        substeps: int,
        max_cycles: int,
        max_speed: float,
        max_yaw_rate: float,
        edge_penalty: float,
        formation_weight: float,
    ) -> FormationTask: ...
    def start(
        self, sim: Runner
    ) -> tuple[
        tuple[npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64]],
        tuple[float, int, int, float],
    ]: ...
    def step(
        self, sim: Runner, actions: npt.NDArray[np.float64]
    ) -> tuple[
        tuple[npt.NDArray[np.float32], npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.int64]],
        bool,
        bool,
        tuple[float, int, int, float],
    ]: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def slots(self) -> int: ...

@final
class FormationBatch:
    def __new__(
        cls, task: FormationTask, toml_text: str, origin: str, num_envs: int, threads: int | None = None
    ) -> FormationBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_len(self) -> int: ...
    @property
    def needs_reset(self) -> npt.NDArray[np.bool_]: ...
    def reset(
        self,
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        error: npt.NDArray[np.float64],
        lost: npt.NDArray[np.int64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float64],
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        error: npt.NDArray[np.float64],
        lost: npt.NDArray[np.int64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        reals: npt.NDArray[np.float64],
        counts: npt.NDArray[np.int64],
    ) -> None: ...

def integer_arg(
    name: str, value: object, minimum: int, maximum: int | None = None, or_none: bool = False
) -> int: ...
def number_arg(name: str, value: object, positive: bool = False) -> float: ...
def vector_arg(name: str, value: object, size: int, expected: str) -> list[float]: ...
def flag_arg(name: str, value: object) -> bool: ...
def robot_arg(name: str, value: object, robots: int, or_none: bool = False) -> int: ...
def choice_arg(name: str, value: object, choices: list[str]) -> str: ...
def read_source(source: object, what: str) -> tuple[str, str | None]: ...
