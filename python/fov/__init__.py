"""fov: distributed adaptive and resilient control of multi-robot systems with limited,
triangular fields of view.

The simulation runs in Rust (the ``fov._fov`` extension); this package turns its results into
numpy arrays.

>>> import fov
>>> run = fov.simulate(fov.Scenario.builtin("paper-nominal"))
>>> run.pose.shape          # (T, n, 3): true x, y, theta of every robot at every recorded step
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _fov, potentials
from ._fov import FovError
from ._campaign import CampaignResult, campaign
from ._source import read_source

__all__ = [
    "FovError",
    "Scenario",
    "Run",
    "builtin_scenarios",
    "simulate",
    "check_graph",
    "design_observer",
    "potentials",
    "campaign",
    "CampaignResult",
    "__version__",
]

__version__: str = _fov.__version__


def builtin_scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return list(_fov.builtin_scenarios())


class Scenario:
    """A scenario: everything one run needs. Top-level fields are attributes
    (``scenario.t_final_s = 60.0``); nested sections are plain dicts and lists
    (``scenario.robots[0]["position_m"] = [0.0, 1.0]``). Changes are validated when the
    scenario is simulated or converted with :meth:`to_toml`."""

    __slots__ = ("_data",)

    def __init__(self, data: dict[str, Any]):
        object.__setattr__(self, "_data", data)

    @classmethod
    def builtin(cls, name: str) -> "Scenario":
        """A built-in scenario by name (see :func:`builtin_scenarios`)."""
        return cls.from_toml(_fov.builtin_toml(name), origin=name)

    @classmethod
    def from_toml(cls, text_or_path: str | os.PathLike[str], origin: str | None = None) -> "Scenario":
        """Parses TOML text, or reads a ``.toml`` file when given a path."""
        text = os.fspath(text_or_path)
        if "\n" not in text and "=" not in text and not text.endswith(".toml") and not os.path.exists(text):
            raise FovError(
                f"unknown scenario `{text}`: expected a built-in name ({', '.join(builtin_scenarios())}), "
                "a path to a .toml file, or TOML text"
            )
        body, path = read_source(text, "scenario")
        return cls(json.loads(_fov.scenario_to_json(body, origin or path or "<string>")))

    def to_toml(self) -> str:
        """The scenario as TOML (validated)."""
        return _fov.scenario_from_json(json.dumps(self._data))

    def to_dict(self) -> dict[str, Any]:
        """A deep copy of the fields."""
        return json.loads(json.dumps(self._data))

    def __getattr__(self, name: str) -> Any:
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"Scenario has no field {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        self._data[name] = value

    def __repr__(self) -> str:
        return f"Scenario(name={self._data.get('name')!r}, robots={len(self._data.get('robots', []))})"


@dataclass
class Run:
    """The result of :func:`simulate`: time series as numpy arrays, indexed by recorded step,
    then robot (index 0 = robot 1) or edge (in ``edges`` order), plus the summary dict."""

    t: np.ndarray
    pose: np.ndarray
    pose_estimate: np.ndarray
    measured: np.ndarray
    e_tilde: np.ndarray
    gains: np.ndarray
    cost: np.ndarray
    active: np.ndarray
    lyapunov: np.ndarray
    edges: np.ndarray
    summary: dict[str, Any] = field(default_factory=dict)


def _array(blob: tuple[bytes, list[int]]) -> np.ndarray:
    data, shape = blob
    return np.frombuffer(data, dtype="<f8").reshape(shape).copy()


def simulate(scenario: Scenario | str, *, log: str | os.PathLike[str] | None = None, log_every: int = 1) -> Run:
    """Runs a scenario (a :class:`Scenario`, a built-in name, TOML text or a path).

    ``log_every`` records every N-th step (the final state is always recorded); ``log`` is the path
    of an MCAP file (Foxglove-readable) to write with the same decimation.
    """
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise FovError(f"log_every: expected an integer >= 1, found {log_every!r}")
    if isinstance(scenario, str):
        scenario = (
            Scenario.builtin(scenario) if scenario in builtin_scenarios() else Scenario.from_toml(scenario)
        )
    if not isinstance(scenario, Scenario):
        raise FovError(f"scenario: expected a fov.Scenario, a name, TOML text or a path, found {type(scenario).__name__}")
    text = scenario.to_toml()
    log_path = None if log is None else os.fspath(log)
    summary_json, arrays = _fov.simulate(text, str(scenario.name), log_every, log_path)
    a = {k: _array(v) for k, v in arrays.items()}
    edges = np.array(sorted(tuple(e) for e in scenario.edges), dtype=np.int64).reshape(-1, 2)
    return Run(
        t=a["t"],
        pose=a["pose"],
        pose_estimate=a["pose_estimate"],
        measured=a["measured"],
        e_tilde=a["e_tilde"],
        gains=a["gains"],
        cost=a["cost"],
        active=a["active"].astype(bool),
        lyapunov=a["lyapunov"],
        edges=edges,
        summary=json.loads(summary_json),
    )


def check_graph(n: int, edges: list[tuple[int, int]] | np.ndarray) -> dict[str, Any]:
    """The graph report of ``fov check-graph --json``; robots numbered from 1."""
    pairs = [(int(a), int(b)) for a, b in np.asarray(edges, dtype=np.int64).reshape(-1, 2)]
    if any(a < 1 or b < 1 for a, b in pairs):
        raise FovError(f"edges: expected robot numbers from 1 to {n}, found {pairs}")
    report = json.loads(_fov.check_graph(int(n), pairs))
    for key in ("incidence", "incidence_plus", "edge_laplacian"):
        report[key] = np.array(report[key], dtype=float)
    return report


def design_observer(a: float | np.ndarray, *, gamma: float = 2.0, r: float = 0.1) -> dict[str, Any]:
    """H-infinity synthesis of the observer gains for A = a·I (or a 2×2 array) with its
    certificate; F1 and F2 come back as 2×2 arrays."""
    arr = np.asarray(a, dtype=float)
    if arr.shape == ():
        text = repr(float(arr))
    elif arr.shape == (2, 2):
        text = ",".join(repr(float(x)) for x in arr.ravel())
    else:
        raise FovError(f"a: expected a number or a 2×2 array, found shape {arr.shape}")
    report = json.loads(_fov.design_observer(text, float(gamma), float(r)))
    report["f1"] = np.array(report["f1"])
    report["f2"] = np.array(report["f2"])
    report["closed_loop_eigs"] = np.array([complex(re, im) for re, im in report["closed_loop_eigs"]])
    return report
