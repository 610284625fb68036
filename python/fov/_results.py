"""Typed results: :class:`Run`, :class:`GraphReport`, :class:`ObserverDesign`.

Each is a dataclass with documented shapes and units. The two reports are also read-only
mappings with the keys of the CLI's JSON objects (``report["theorem1"]``), and ``to_dict()``
gives a plain dict.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
ComplexArray = npt.NDArray[np.complex128]

__all__ = ["Run", "GraphReport", "ObserverDesign", "FloatArray", "BoolArray", "IntArray"]


@dataclass(eq=False)
class Run:
    """A simulated run (from :func:`fov.simulate` or :meth:`fov.Sim.record`).

    Rows are the recorded steps (every ``log_every``-th step from t = 0, and the final state);
    robots are ordered by number (index 0 = robot 1) and edges as in ``edges``. Units: metres,
    seconds, radians.

    Attributes:
        t: (T,) time of each row, s.
        pose: (T, n, 3) true x, y (m) and heading θ (rad, not wrapped).
        pose_estimate: (T, n, 2) estimated positions p̄ (the measurement without observer), m.
        measured: (T, n, 2) measured positions p̂ = p + sensor fault, m.
        e_tilde: (T, n, 2) observer residuals ẽ, m (zero without observer).
        gains: (T, E) interaction gains k_ij (1 without adaptation), dimensionless.
        cost: (T, n) per-robot model-fit cost F_i (0 without adaptation).
        active: (T, E) bool, the edge acts in the control law at that row.
        lyapunov: (T,) Lyapunov function V.
        edges: (E, 2) int, robot numbers (i, j) of each desired edge, sorted.
        summary: the ``fov run --json`` object.
    """

    t: FloatArray
    pose: FloatArray
    pose_estimate: FloatArray
    measured: FloatArray
    e_tilde: FloatArray
    gains: FloatArray
    cost: FloatArray
    active: BoolArray
    lyapunov: FloatArray
    edges: IntArray
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def robots(self) -> int:
        """Number of robots n."""
        return int(self.pose.shape[1])

    @property
    def alarms(self) -> list[dict[str, Any]]:
        """The detector's alarms (``summary["alarms"]``: ``t_s``, ``robot`` from 1, ``kind``
        ``"sensor"``/``"actuator"``/``"camera"``, ``edge``, ``isolated``, ``residuals``, ...);
        empty without a ``[detector]``."""
        alarms: list[dict[str, Any]] = self.summary.get("alarms", [])
        return alarms

    @property
    def reactions(self) -> list[dict[str, Any]]:
        """The reactions to the detector's alarms (``summary["reactions"]``, in the order they
        started: ``kind`` ``"broadcast"`` (robot i of ``edge`` ``[i, j]`` reads R(θ_i)ᵀ(p̂_j − p̂_i)
        from the broadcast positions instead of its camera of j) or ``"distrust"`` (nobody uses
        robot ``robot``'s broadcasts; ``edge`` None); ``robot`` from 1, the tail for
        ``broadcast``; ``t_start_s``; ``t_end_s``, None if it stood at the end); empty without a
        ``[reaction]``."""
        reactions: list[dict[str, Any]] = self.summary.get("reactions") or []
        return reactions

    def __len__(self) -> int:
        """Number of recorded rows T."""
        return int(self.t.shape[0])

    def __repr__(self) -> str:
        return (
            f"Run(scenario={self.summary.get('scenario')!r}, rows={len(self)}, robots={self.robots}, "
            f"edges={len(self.edges)}, t_final_s={self.summary.get('t_final_s')})"
        )


class _Report(Mapping[str, Any]):
    """Mapping access to a dataclass's fields and its ``extra`` dict (keys of the JSON object)."""

    def _fields(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extra"}  # type: ignore[arg-type]
        out.update(getattr(self, "extra"))
        return out

    def __getitem__(self, key: str) -> Any:
        fields = self._fields()
        if key not in fields:
            raise KeyError(key)
        return fields[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields())

    def __len__(self) -> int:
        return len(self._fields())

    def to_dict(self) -> dict[str, Any]:
        """A plain dict with the same keys and values (arrays included)."""
        return self._fields()

    @classmethod
    def _known(cls) -> set[str]:
        return {f.name for f in dataclasses.fields(cls)} - {"extra"}  # type: ignore[arg-type]


@dataclass(eq=False, repr=False)
class GraphReport(_Report):
    """The graph report of :func:`fov.check_graph` (``fov check-graph --json``).

    Attributes:
        robots: n.
        edges: sorted desired edges ``[[i, j], ...]``, robot numbers.
        lambda_min: smallest eigenvalue of sym(L̄), the symmetric part of the edge Laplacian.
        theorem1: ``lambda_min >= -1e-9`` (sym(L̄) positive semi-definite, the paper's Theorem 1).
        spanning_tree: one robot is reached from every other along edges i→j (Assumption 1).
        root: that robot's number (the leader), or None.
        incidence: (n, E) incidence matrix B.
        incidence_plus: (n, E) B₊ (tails only).
        edge_laplacian: (E, E) directed edge Laplacian L̄ = B₊ᵀ B.
        extra: any other key of the JSON object.
    """

    robots: int
    edges: list[list[int]]
    lambda_min: float
    theorem1: bool
    spanning_tree: bool
    root: int | None
    incidence: FloatArray
    incidence_plus: FloatArray
    edge_laplacian: FloatArray
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> GraphReport:
        known = cls._known()
        kwargs = {k: v for k, v in data.items() if k in known}
        for key in ("incidence", "incidence_plus", "edge_laplacian"):
            kwargs[key] = np.array(kwargs[key], dtype=np.float64)
        return cls(**kwargs, extra={k: v for k, v in data.items() if k not in known})

    def __repr__(self) -> str:
        return (
            f"GraphReport(robots={self.robots}, edges={self.edges}, lambda_min={self.lambda_min:.6g}, "
            f"theorem1={self.theorem1}, spanning_tree={self.spanning_tree}, root={self.root})"
        )


@dataclass(eq=False, repr=False)
class ObserverDesign(_Report):
    """The H∞ observer design of :func:`fov.design_observer` (``fov design-observer --json``).

    Attributes:
        f1, f2: (2, 2) observer gains F1, F2.
        gamma: certified L2 gain of the closed loop (exact H∞ norm, R̄ term included).
        gamma_lower_bound: the infimum no gains can beat.
        closed_loop_eigs: (4,) complex eigenvalues of [A − F2, −A; F1, 0].
        residual_gain_eq, residual_riccati: Lemma 1 residuals of the certificate.
        extra: the other keys of the JSON object (``gamma_target``, ``solver_status``, ...).
    """

    f1: FloatArray
    f2: FloatArray
    gamma: float
    gamma_lower_bound: float
    closed_loop_eigs: ComplexArray
    residual_gain_eq: float
    residual_riccati: float
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ObserverDesign:
        known = cls._known()
        kwargs = {k: v for k, v in data.items() if k in known}
        kwargs["f1"] = np.array(kwargs["f1"], dtype=np.float64)
        kwargs["f2"] = np.array(kwargs["f2"], dtype=np.float64)
        kwargs["closed_loop_eigs"] = np.array([complex(re, im) for re, im in kwargs["closed_loop_eigs"]])
        return cls(**kwargs, extra={k: v for k, v in data.items() if k not in known})

    def __repr__(self) -> str:
        return f"ObserverDesign(gamma={self.gamma:.6g}, f1={self.f1.tolist()}, f2={self.f2.tolist()})"
