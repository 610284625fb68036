"""fov: distributed adaptive and resilient control of multi-robot systems with limited,
triangular fields of view.

The simulation runs in Rust (the ``fov._fov`` extension); this package turns its results into
numpy arrays.

Errors are :class:`FovError` or one of its subclasses: :class:`ScenarioError` (a scenario file
or edited field that does not validate; the message names the file and the field, e.g.
``faults[0].amplitude``), :class:`GraphError` and :class:`DesignError` (bad arguments of
:func:`check_graph` and :func:`design_observer`, or a failed design; both are also
``ValueError``), and :class:`RunStopped` (a run whose state diverged; ``.run`` holds the partial
:class:`Run`). An input accepted that has no effect in its configuration (or a limited one) is
said as :class:`FovWarning` (a ``UserWarning``). Ctrl-C during :func:`simulate` raises ``KeyboardInterrupt`` within a fraction
of a second.

>>> import fov
>>> run = fov.simulate(fov.Scenario.builtin("paper-nominal"))
>>> run.pose.shape          # (T, n, 3): true x, y, theta of every robot at every recorded step

:class:`Sim` steps the same run from Python (``sim.step()``, ``sim.set_leader_input(...)``);
``fov.gym`` holds Gymnasium environments (``pip install 'fov[gym]'``), ``python -m fov
animate`` draws a run as GIF or MP4. :func:`campaign` runs a Monte-Carlo campaign, shipped
(:func:`builtin_campaigns`) or from a spec file.

The package installs the ``fov`` command (the console script; ``python -m fov`` is the same):
every subcommand of the Rust ``fov`` command (``fov run``, ``fov campaign``, ...), run by the
extension, plus ``fov figures`` and ``fov animate``.
"""

from __future__ import annotations

import copy
import json
import os
from typing import Any, Union

import numpy as np

from . import _fov, potentials
from ._fov import DesignError, FovError, FovWarning, GraphError, RunStopped, ScenarioError
from ._warnings import emit, scenario_texts
from ._campaign import CampaignResult, builtin_campaigns, campaign
from ._results import GraphReport, ObserverDesign, Run
from ._sim import Sim, run_of

#: A scenario or campaign argument: TOML text, UTF-8 bytes or the path of a .toml file.
Source = Union[str, bytes, bytearray, "os.PathLike[str]"]

__all__ = [
    "FovError",
    "FovWarning",
    "ScenarioError",
    "GraphError",
    "DesignError",
    "RunStopped",
    "Scenario",
    "Run",
    "Sim",
    "GraphReport",
    "ObserverDesign",
    "builtin_scenarios",
    "simulate",
    "check_graph",
    "MAX_GRAPH_ROBOTS",
    "MAX_GRAPH_EDGES",
    "design_observer",
    "potentials",
    "campaign",
    "builtin_campaigns",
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
    _data: dict[str, Any]

    def __init__(self, data: dict[str, Any]):
        if not isinstance(data, dict):
            raise TypeError(f"data: expected a dict of scenario fields, found {type(data).__name__}")
        object.__setattr__(self, "_data", data)

    def __reduce__(self) -> tuple[Any, ...]:
        # copy.copy shares the fields, copy.deepcopy and pickle copy them.
        return (Scenario, (self._data,))

    @classmethod
    def builtin(cls, name: str) -> "Scenario":
        """A built-in scenario by name (see :func:`builtin_scenarios`)."""
        return cls.from_toml(_fov.builtin_toml(name), origin=name)

    @classmethod
    def from_toml(cls, text_or_path: Source, origin: str | None = None) -> "Scenario":
        """Parses TOML text, or reads a ``.toml`` file when given a path (bytes are decoded as
        UTF-8). Raises :class:`ScenarioError` naming the file and the field."""
        body, path = _fov.read_source(text_or_path, "scenario")
        if path is None and "\n" not in body and "=" not in body:
            raise ScenarioError(
                f"unknown scenario `{body}`: expected a built-in name ({', '.join(builtin_scenarios())}), "
                "a path to a .toml file, or TOML text"
            )
        return cls(_fov.scenario_to_dict(body, origin or path or "<string>"))

    def _origin(self) -> str:
        name = self._data.get("name")
        return name if isinstance(name, str) and name else "<scenario>"

    def to_toml(self) -> str:
        """The scenario as TOML, validated: a bad field raises :class:`ScenarioError` naming it
        (``t_final_s``, ``faults[0].amplitude``, ``robots[2].position_m[0]``). Fields may hold
        NaN and infinities (refused or accepted exactly as in a TOML file) and numpy values."""
        return _fov.scenario_from_dict(self._data, self._origin())

    def to_dict(self) -> dict[str, Any]:
        """A deep copy of the fields."""
        return copy.deepcopy(self._data)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            # `_data` itself before __init__ (copy and pickle probe attributes of a bare object).
            raise AttributeError(name)
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"Scenario has no field {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        self._data[name] = value

    def __repr__(self) -> str:
        robots = self._data.get("robots", [])
        count = len(robots) if isinstance(robots, list) else robots
        return f"Scenario(name={self._data.get('name')!r}, robots={count!r})"


def _as_scenario(scenario: Scenario | Source) -> Scenario:
    """A :class:`Scenario` from a Scenario, a built-in name, TOML text or a path."""
    if isinstance(scenario, str) and scenario in builtin_scenarios():
        return Scenario.builtin(scenario)
    if isinstance(scenario, (str, bytes, bytearray, memoryview, os.PathLike)):
        return Scenario.from_toml(scenario)
    if not isinstance(scenario, Scenario):
        raise FovError(f"scenario: expected a fov.Scenario, a name, TOML text or a path, found {type(scenario).__name__}")
    return scenario


def simulate(
    scenario: Scenario | Source,
    *,
    log: str | os.PathLike[str] | None = None,
    log_every: int = 1,
    raise_on_stop: bool = True,
) -> Run:
    """Runs a scenario (a :class:`Scenario`, a built-in name, TOML text or a path).

    ``log_every`` records every N-th step (the final state is always recorded); ``log`` is the path
    of an MCAP file (Foxglove-readable) to write with the same decimation.

    A run whose state diverges (NaN, infinity or beyond 1e15) stops at the last good state. Then
    ``raise_on_stop=True`` (the default) raises :class:`RunStopped`, whose ``.run`` is the partial
    :class:`Run` (its ``summary["stopped"]`` says when and why; the log, if any, is written);
    ``raise_on_stop=False`` returns that Run instead, as earlier versions did. Ctrl-C stops the
    run and raises ``KeyboardInterrupt`` (no log is written then).

    The scenario's parts that cannot act in this run (``summary["warnings"]``: a fault after the
    horizon, a camera fault nothing reads, ...) are said as :class:`FovWarning`, as ``fov run``
    says them on stderr.
    """
    stop_raises = _fov.flag_arg("raise_on_stop", raise_on_stop)
    scenario = _as_scenario(scenario)
    text = scenario.to_toml()
    log_path = None if log is None else os.fspath(log)
    summary_json, arrays = _fov.simulate(text, scenario._origin(), log_every, log_path)
    edges = np.array(sorted(tuple(e) for e in scenario.edges), dtype=np.int64).reshape(-1, 2)
    run = run_of(summary_json, arrays, edges)
    emit(scenario_texts(scenario._origin(), run.summary.get("warnings") or []), stacklevel=2)
    stopped = run.summary.get("stopped")
    if stopped and stop_raises:
        # The text of `fov run`, which writes what was computed; here it is the exception's `.run`.
        err = RunStopped(
            f"{scenario._origin()}: the run stopped at t = {stopped['t_s']} s: {stopped['reason']} "
            "(results up to then are in the exception's .run)"
        )
        err.run = run
        raise err
    return run


def check_graph(n: int, edges: list[tuple[int, int]] | np.ndarray) -> GraphReport:
    """The graph report of ``fov check-graph --json`` as a :class:`GraphReport` (also a mapping
    with the JSON keys, ``report["theorem1"]``); robots numbered from 1.

    ``n`` and the robot numbers in ``edges`` must be integers (1.5 is refused, not truncated).
    Raises :class:`GraphError` naming ``n`` or ``edges[k]``. At most ``fov.MAX_GRAPH_ROBOTS``
    (10 000) robots and ``fov.MAX_GRAPH_EDGES`` (300) edges: the report is dense (n × |E|
    incidence matrices, Theorem 1 decided on a 3|E| × 3|E| eigenproblem).
    """
    return GraphReport.from_json(json.loads(_fov.check_graph(n, edges)))


MAX_GRAPH_ROBOTS: int = _fov.MAX_GRAPH_ROBOTS
MAX_GRAPH_EDGES: int = _fov.MAX_GRAPH_EDGES


def design_observer(a: float | np.ndarray, *, gamma: float = 2.0, r: float = 0.1) -> ObserverDesign:
    """H-infinity synthesis of the observer gains for A = a·I (or a 2×2 array) with its
    certificate, as an :class:`ObserverDesign` (also a mapping with the JSON keys,
    ``design["f1"]``); F1 and F2 are 2×2 arrays. Raises :class:`DesignError` naming ``a``,
    ``gamma`` or ``r``, or saying why the synthesis failed."""
    report = json.loads(_fov.design_observer(a, gamma, r))
    return ObserverDesign.from_json(report)
