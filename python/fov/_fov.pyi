from typing import Any

class FovError(Exception): ...
class ScenarioError(FovError, ValueError): ...
class GraphError(FovError, ValueError): ...
class DesignError(FovError, ValueError): ...

class RunStopped(FovError):
    run: Any  # the partial fov.Run (None when raised without one)

__version__: str
MAX_GRAPH_ROBOTS: int
MAX_GRAPH_EDGES: int

def builtin_scenarios() -> list[str]: ...
def builtin_toml(name: str) -> str: ...
def scenario_to_dict(toml_text: str, origin: str) -> dict[str, Any]: ...
def scenario_from_dict(data: dict[str, Any], origin: str) -> str: ...
def simulate(
    toml_text: str, origin: str, log_every: int = 1, log: str | None = None
) -> tuple[str, dict[str, tuple[bytes, list[int]]]]: ...
def check_graph(n: int, edges: list[tuple[int, int]]) -> str: ...
def design_observer(a: list[float], gamma: float, r: float) -> str: ...
def potentials(
    p_i: bytes,
    theta_i: bytes,
    p_j: bytes,
    n: int,
    range_m: float,
    half_aperture_deg: float,
    lookahead_m: float,
    sigma_sq_m2: float,
    matlab_far_side_half: bool,
) -> dict[str, tuple[bytes, list[int]]]: ...
def campaign(
    text: str,
    origin: str,
    base_dir: str,
    runs: int | None = None,
    threads: int | None = None,
    seed: int | None = None,
    shard: tuple[int, int] | None = None,
) -> tuple[str, dict[str, tuple[str, object]], str]: ...
def campaign_merge(
    text: str,
    origin: str,
    base_dir: str,
    parts: list[str],
    wall_s: float,
    runs: int | None = None,
    seed: int | None = None,
) -> tuple[str, dict[str, tuple[str, object]], str]: ...
def campaign_check(text: str, origin: str, base_dir: str, runs: int | None = None, seed: int | None = None) -> int: ...
