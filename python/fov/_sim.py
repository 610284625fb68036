"""``fov.Sim``: a run stepped from Python, over the same Rust step as :func:`fov.simulate`."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from . import _fov
from ._results import BoolArray, FloatArray, IntArray, Run
from ._warnings import emit, scenario_texts

__all__ = ["Sim"]


def run_of(summary_json: str, arrays: dict[str, Any], edges: IntArray) -> Run:
    """The :class:`Run` of the native result (arrays already numpy, owned, no copy)."""
    return Run(
        t=arrays["t"],
        pose=arrays["pose"],
        pose_estimate=arrays["pose_estimate"],
        measured=arrays["measured"],
        e_tilde=arrays["e_tilde"],
        gains=arrays["gains"],
        cost=arrays["cost"],
        active=arrays["active"],
        lyapunov=arrays["lyapunov"],
        edges=edges,
        summary=json.loads(summary_json),
    )


class Sim:
    """A run stepped from Python: the same Rust step as :func:`fov.simulate`, bit for bit.

    >>> import fov
    >>> sim = fov.Sim("paper-nominal")
    >>> sim.set_leader_input(4, [0.2, 0.0, 0.0])   # robot 4, world-frame vx, vy (m/s), yaw rate (rad/s)
    >>> sim.step(100)                              # 100 steps of dt, without the GIL
    100
    >>> sim.t, sim.pose.shape                      # (1.0, (6, 3))

    ``scenario`` is a :class:`fov.Scenario`, a built-in name, TOML text or a path. The scenario's
    ``t_final_s`` is the horizon: :meth:`step` takes no step past it (``done`` is then True).
    ``record_every`` records every N-th step for :meth:`record` (0 records nothing, which a long
    interactive session may want: memory then stays constant); ``keep_rows=False`` sends the
    recorded rows to the live view only, keeping none for :meth:`record`.

    State arrays are read from the current state (one copy per read; index 0 = robot 1, edges
    in ``edges`` order): ``pose`` (n, 3) true x, y (m), θ (rad); ``pose_estimate`` (n, 2) p̄;
    ``measured`` (n, 2) p̂; ``e_tilde`` (n, 2) ẽ; ``gains`` (E,); ``cost`` (n,) F_i;
    ``acting`` (E,) bool, edges acting in the law; ``inside`` (E,) bool, edges inside their FOV
    by true positions; ``triangles`` (n, 3, 2) FOV corners; ``monitor`` a dict of the
    Lyapunov monitor (``v``, ``v_dot``, ``min_side_distance_m``, ...). All of them describe the
    same state, the one at time ``t``.

    :meth:`live` serves the run to the Foxglove app while it is stepped, as ``fov run --live``
    does.

    Nothing is accepted silently: the scenario's parts that cannot act in this run (a fault
    that starts after the horizon, a camera fault nothing reads, ...) are said as
    :class:`fov.FovWarning` when the Sim is made, as ``fov run`` says them; a setter whose
    input could have no effect raises :class:`fov.FovError` naming what is missing (a camera
    fault without relative sensing or a detector, any setter when no step is left) or warns
    where the effect is limited (a sensor fault that only :attr:`measured` shows).
    """

    def __init__(
        self,
        scenario: Any,
        *,
        record_every: int = 1,
        keep_rows: bool = True,
        _quiet: tuple[str, ...] = (),
    ):
        from . import _as_scenario

        sc = _as_scenario(scenario)
        self._scenario = sc
        self._native = _fov.Runner(sc.to_toml(), sc._origin(), record_every, keep_rows)
        self._record_every = int(record_every)
        self._keep_rows = bool(keep_rows)
        items = [{"code": code, "text": text} for code, text in self._native.warnings]
        emit(scenario_texts(sc._origin(), items, _quiet), stacklevel=2)
        self._edges: IntArray = np.array(self._native.edges, dtype=np.int64).reshape(-1, 2)
        self._leaders: list[int] = list(self._native.leaders)
        self._robots = int(self._native.pose.shape[0])

    @property
    def scenario(self) -> Any:
        """The :class:`fov.Scenario` being run."""
        return self._scenario

    def step(self, n: int = 1) -> int:
        """Takes ``n`` steps of ``dt`` (fewer at the horizon or after a stop); returns how many.

        The GIL is released while stepping; Ctrl-C stops within a fraction of a second and raises
        ``KeyboardInterrupt``, the simulation staying usable where it stopped."""
        return self._native.advance(n)

    def reset(self) -> None:
        """Back to t = 0, with the scenario's own leader inputs and faults. A live view goes on
        and tells its viewers to drop the old run (a new session)."""
        self._native.reset()

    def live(
        self,
        port: int = 8765,
        *,
        realtime: bool = False,
        rate_hz: float = 30.0,
        wait_s: float = 0.0,
    ) -> str:
        """Serves the run to the Foxglove app while it is stepped; returns the URL to open
        (Open connection → Foxglove WebSocket → ``ws://127.0.0.1:PORT``).

        The live view is the one of ``fov run --live``: the Foxglove WebSocket protocol (the
        SDK's ``foxglove.sdk.v1`` subprotocol) on 127.0.0.1 at ``port`` (0 picks a free one,
        read it from the URL), with the topics, schemas and JSON messages of the MCAP log
        (``/scene``, ``/estimates``, ``/gains``, ``/costs``, ``/residuals``, ``/lyapunov``),
        at log time 1 s + t. Every recorded row (``record_every``) that :meth:`step` produces is
        sent to the subscribed viewers, at most ``rate_hz`` rows per wall-clock second (0: all);
        ``realtime=True`` paces the steps to the wall clock (one simulated second per second).
        ``wait_s`` > 0 waits up to that long for a viewer to subscribe before returning, so that
        it sees the run from the current state on (Ctrl-C ends the wait).

        Calling it again replaces the server; :meth:`stop_live` stops it, and so does the end
        of the Sim. Steps taken by ``fov.gym``'s vector environments are sent too.
        ``record_every=0`` records nothing and is refused here.
        """
        return self._native.start_live(port, realtime, rate_hz, wait_s)

    def stop_live(self, *, grace_s: float = 0.0) -> None:
        """Stops the live view (nothing if there is none), after up to ``grace_s`` seconds while a
        viewer is still connected (so that it receives what is queued)."""
        self._native.stop_live(grace_s)

    @property
    def live_subscribed(self) -> bool:
        """True while a viewer is subscribed to a live topic (rows are sent only then)."""
        return self._native.live_subscribed

    @property
    def live_url(self) -> str | None:
        """The live view's ``ws://127.0.0.1:PORT``, or None when there is none."""
        return self._native.live_url

    def set_leader_input(self, robot: int, velocity: Any) -> None:
        """Drives leader ``robot`` (numbered from 1) with the constant world-frame ``velocity``
        ``[vx, vy, yaw_rate]`` (m/s, m/s, rad/s) from the next step on, replacing its scripted
        motion until :meth:`reset`. A robot that is not a leader is refused, and so is any call
        when no step is left (:attr:`done`)."""
        self._native.set_leader_input(robot, velocity)

    def set_fault(self, robot: int, offset: Any, *, target: str = "actuator") -> None:
        """A constant additive fault on ``robot`` (numbered from 1) from now on, replacing the
        one set before by this method: ``target="actuator"`` adds ``offset`` (m/s) to its planar
        velocity, ``"sensor"`` adds ``offset`` (m) to its measured position. ``[0, 0]`` removes
        it. The scenario's own faults stay.

        Refused when no step is left (:attr:`done`); a sensor fault that nothing in the closed
        loop reads (relative sensing without a detector, or a robot on no desired edge) warns
        (:class:`fov.FovWarning`): only :attr:`measured` shows it."""
        unread = self._native.set_fault(robot, offset, target)
        if unread is not None:
            emit([unread], stacklevel=2)

    def set_camera_fault(self, edge: Any, offset: Any = (0.0, 0.0), *, dropout: bool = False) -> None:
        """A fault on robot i's FOV measurement of robot j, ``edge = (i, j)`` (a desired edge,
        robots numbered from 1), from now on, replacing the one set before by this method: a
        constant ``offset`` ``[dx, dy]`` (m) in robot i's body frame (x forward, y to the left)
        or, with ``dropout=True``, no measurement. ``[0, 0]`` without dropout removes it. It acts
        on the law with ``sensing.model = "relative"`` and on the detector's residuals in both
        models; in absolute sensing without a ``[detector]`` nothing reads the camera, and the
        call is refused (:class:`fov.FovError`), as it is when no step is left."""
        self._native.set_camera_fault(edge, offset, dropout)

    @property
    def alarms(self) -> list[dict[str, Any]]:
        """The detector's alarms so far (``summary["alarms"]``: ``t_s``, ``robot``, ``kind``,
        ``edge``, ``isolated``, ``residuals``, ...); empty without a ``[detector]``."""
        alarms: list[dict[str, Any]] = self.summary.get("alarms", [])
        return alarms

    @property
    def reactions(self) -> list[dict[str, Any]]:
        """The reactions to the detector's alarms so far (``summary["reactions"]``: ``robot``,
        ``edge`` (None for ``distrust``), ``kind`` ``"broadcast"``/``"distrust"``, ``t_start_s``,
        ``t_end_s``, None while it stands), as :attr:`fov.Run.reactions`; empty without a
        ``[reaction]``."""
        reactions: list[dict[str, Any]] = self.summary.get("reactions") or []
        return reactions

    def record(self) -> Run:
        """The run so far as a :class:`fov.Run`, exactly what :func:`fov.simulate` returns for
        the same inputs (the current state is its last row). Stepping can go on afterwards.

        With ``record_every=0`` or ``keep_rows=False`` no rows were kept: the Run's arrays are
        empty and only its summary covers the run, said as :class:`fov.FovWarning` once steps
        were taken."""
        if self.steps > 0 and (self._record_every == 0 or not self._keep_rows):
            why = "record_every=0" if self._record_every == 0 else "keep_rows=False"
            emit(
                [f"Sim.record: this Sim keeps no rows ({why}), so the Run's arrays are empty; its summary covers the run to t = {self.t} s"],
                stacklevel=2,
            )
        summary_json, arrays = self._native.record()
        return run_of(summary_json, arrays, self._edges.copy())

    @property
    def summary(self) -> dict[str, Any]:
        """The ``fov run --json`` object of the run so far."""
        result: dict[str, Any] = json.loads(self._native.summary())
        return result

    @property
    def t(self) -> float:
        """Current time, s."""
        return self._native.t

    @property
    def dt(self) -> float:
        """Integration step, s."""
        return self._native.dt

    @property
    def steps(self) -> int:
        """Steps taken since t = 0."""
        return self._native.steps_taken

    @property
    def steps_left(self) -> int:
        """Steps left to the horizon (0 after a stop)."""
        return self._native.steps_left

    @property
    def done(self) -> bool:
        """True at the horizon or after a stop."""
        return self.steps_left == 0

    @property
    def stopped(self) -> tuple[float, str] | None:
        """``(t_s, reason)`` when the run stopped early (diverged state), else None."""
        return self._native.stopped

    @property
    def robots(self) -> int:
        """Number of robots n."""
        return self._robots

    @property
    def edges(self) -> IntArray:
        """(E, 2) robot numbers (i, j) of the desired edges, the order of every per-edge array."""
        return self._edges.copy()

    @property
    def leaders(self) -> list[int]:
        """Robot numbers of the leaders."""
        return list(self._leaders)

    @property
    def fov(self) -> tuple[float, float]:
        """FOV range (m) and half-aperture (rad)."""
        return self._native.fov

    @property
    def pose(self) -> FloatArray:
        """(n, 3) true x, y (m) and θ (rad)."""
        return self._native.pose

    @property
    def pose_estimate(self) -> FloatArray:
        """(n, 2) estimated positions p̄, m."""
        return self._native.pose_estimate

    @property
    def measured(self) -> FloatArray:
        """(n, 2) measured positions p̂, m."""
        return self._native.measured

    @property
    def e_tilde(self) -> FloatArray:
        """(n, 2) observer residuals ẽ, m."""
        return self._native.e_tilde

    @property
    def gains(self) -> FloatArray:
        """(E,) gains k_ij."""
        return self._native.gains

    @property
    def cost(self) -> FloatArray:
        """(n,) per-robot model-fit costs F_i."""
        return self._native.cost

    @property
    def acting(self) -> BoolArray:
        """(E,) edges acting in the control law at the current state."""
        return self._native.acting

    @property
    def inside(self) -> BoolArray:
        """(E,) desired edges inside their FOV by true positions."""
        return self._native.inside

    @property
    def triangles(self) -> FloatArray:
        """(n, 3, 2) FOV triangles at the true poses (apex, far corners), m."""
        return self._native.triangles

    @property
    def monitor(self) -> dict[str, float]:
        """The Lyapunov monitor at the current state: ``v``, ``v_dot``, ``p_ext``,
        ``dissipation``, ``cost_f``, ``min_side_distance_m``, ``max_e_tilde_m``, ..."""
        return dict(self._native.monitor)

    def __repr__(self) -> str:
        return f"Sim(scenario={self._scenario._origin()!r}, t={self.t}, steps_left={self.steps_left})"
