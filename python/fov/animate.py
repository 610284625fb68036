"""Animations of a run: robots, FOV triangles, acting and lost edges, estimated vs true
positions and the clock, as GIF (Pillow) or MP4 (ffmpeg on the PATH).

``python -m fov animate SCENARIO|FILE.mcap --out run.gif [--every K] [--fps F]``

A scenario is simulated first (with an MCAP log in a temporary folder); a recorded MCAP log is
read with the ``mcap`` package (topics ``/scene``, ``/estimates``, ``/gains``), so both draw the
same frames. Needs matplotlib (``pip install 'fov[figures]'``) and, for logs, ``mcap``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import FovError, Scenario, _as_scenario, _fov, simulate
from ._results import BoolArray, FloatArray, IntArray

__all__ = ["Frames", "read_mcap", "frames_of_scenario", "animate", "render_state"]

#: Frames drawn when ``every`` is not given: the rows are thinned to about this many.
DEFAULT_FRAMES = 150


@dataclass(eq=False)
class Frames:
    """The rows to draw (F frames, n robots, E desired edges; metres and seconds).

    Attributes:
        t: (F,) time, s.
        truth: (F, n, 2) true positions.
        estimate: (F, n, 2) estimated positions p̄.
        triangles: (F, n, 3, 2) FOV triangles (apex, far corners).
        edges: (E, 2) robot numbers (i, j).
        acting: (F, E) the edge acts in the control law (else it is drawn as lost).
        leaders: robot numbers of the leaders.
        title: what is shown.
    """

    t: FloatArray
    truth: FloatArray
    estimate: FloatArray
    triangles: FloatArray
    edges: IntArray
    acting: BoolArray
    leaders: list[int]
    title: str

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def thinned(self, every: int) -> Frames:
        """Every ``every``-th frame, and the last one."""
        rows = list(range(0, len(self), every))
        if rows[-1] != len(self) - 1:
            rows.append(len(self) - 1)
        r = np.array(rows)
        return Frames(
            self.t[r], self.truth[r], self.estimate[r], self.triangles[r], self.edges, self.acting[r], self.leaders, self.title
        )


def _edge_key(key: str) -> tuple[int, int]:
    i, j = key.split("-")
    return int(i), int(j)


def read_mcap(path: str | os.PathLike[str]) -> Frames:
    """The frames of a log written by ``fov run --out`` or ``fov.simulate(log=...)``."""
    try:
        from mcap.reader import make_reader
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise FovError("animate: reading MCAP logs needs the mcap package (pip install mcap)") from e
    rows: dict[int, dict[str, Any]] = {}
    title = os.path.basename(os.fspath(path))
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _, channel, message in reader.iter_messages(topics=["/scene", "/estimates", "/gains"]):
                rows.setdefault(message.log_time, {})[channel.topic] = json.loads(message.data)
            for meta in reader.iter_metadata():
                if meta.name == "scenario" and meta.metadata.get("name"):
                    title = meta.metadata["name"]
    except FileNotFoundError:
        raise FovError(f"{os.fspath(path)}: no such file") from None
    except Exception as e:
        # The mcap package raises its own classes (EndOfFile, InvalidMagic, ...) and
        # struct.error on a file that is not MCAP at all.
        raise FovError(f"{os.fspath(path)}: cannot read the MCAP log ({type(e).__name__}: {e})") from None
    complete = [rows[k] for k in sorted(rows) if {"/scene", "/estimates", "/gains"} <= rows[k].keys()]
    if not complete:
        raise FovError(f"{os.fspath(path)}: no rows with /scene, /estimates and /gains messages (not a fov log?)")
    try:
        return _frames(complete, title)
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise FovError(f"{os.fspath(path)}: not a fov log (its messages lack {e})") from None


def _frames(complete: list[dict[str, Any]], title: str) -> Frames:
    """The frames of the complete rows of a fov log (read by :func:`read_mcap`)."""
    edge_keys = sorted(complete[0]["/gains"]["active"], key=_edge_key)
    edges = np.array([_edge_key(k) for k in edge_keys], dtype=np.int64).reshape(-1, 2)
    t, truth, estimate, triangles, acting = [], [], [], [], []
    leaders: list[int] = []
    for row in complete:
        est = row["/estimates"]
        t.append(float(est["t"]))
        truth.append(est["truth"])
        estimate.append(est["estimate"])
        tri = []
        for entity in row["/scene"]["entities"]:
            if not entity["id"].startswith("robot"):
                continue
            pts = entity["lines"][0]["points"][:3]
            tri.append([[p["x"], p["y"]] for p in pts])
        triangles.append(tri)
        acting.append([bool(row["/gains"]["active"][k]) for k in edge_keys])
    for entity in complete[0]["/scene"]["entities"]:
        roles = {m["key"]: m["value"] for m in entity.get("metadata", [])}
        if roles.get("role") == "leader":
            leaders.append(int(roles["robot"]))

    def as_float(v: Any) -> FloatArray:
        return np.array(v, dtype=np.float64)

    return Frames(
        t=as_float(t),
        truth=as_float(truth),
        estimate=as_float(estimate),
        triangles=as_float(triangles),
        edges=edges,
        acting=np.array(acting, dtype=bool).reshape(len(complete), len(edge_keys)),
        leaders=leaders,
        title=title,
    )


def frames_of_scenario(scenario: Scenario | str, every: int) -> Frames:
    """Simulates ``scenario`` recording every ``every``-th step, and reads its log back."""
    sc = _as_scenario(scenario)
    folder = tempfile.mkdtemp(prefix="fov-animate-")
    try:
        log = os.path.join(folder, "run.mcap")
        simulate(sc, log=log, log_every=every, raise_on_stop=False)
        frames = read_mcap(log)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    frames.title = sc._origin()
    return frames


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise FovError("animate: matplotlib is required (pip install 'fov[figures]')") from e
    return plt


class _Scene:
    """The artists of one frame, updated in place from frame to frame."""

    def __init__(self, ax: Any, frames: Frames):
        self.ax = ax
        self.frames = frames
        n = frames.truth.shape[1]
        colors = ["tab:red" if i + 1 in frames.leaders else "tab:blue" for i in range(n)]
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Polygon

        self.tris = []
        for i in range(n):
            poly = Polygon(np.zeros((3, 2)), closed=True, facecolor=colors[i], alpha=0.08, edgecolor=colors[i], lw=0.8)
            ax.add_patch(poly)
            self.tris.append(poly)
        self.acting = LineCollection([], colors="tab:green", linewidths=1.6, label="acting edge")
        self.lost = LineCollection([], colors="tab:red", linewidths=1.6, linestyles="dashed", label="lost edge")
        ax.add_collection(self.acting)
        ax.add_collection(self.lost)
        self.truth = ax.scatter(np.zeros(n), np.zeros(n), c=colors, s=40, zorder=3, label="true position")
        self.est = ax.scatter(
            np.zeros(n), np.zeros(n), facecolors="none", edgecolors=colors, s=60, lw=1.2, zorder=3, label="estimate"
        )
        # Robot numbers for every robot of a small swarm, for the leaders only beyond that.
        self.labelled = [i for i in range(n) if n <= MAX_LABELS or i + 1 in frames.leaders]
        self.labels = {i: ax.text(0, 0, str(i + 1), fontsize=8, zorder=4, ha="center", va="center") for i in self.labelled}
        self.trails = [ax.plot([], [], color=colors[i], lw=0.6, alpha=0.5, zorder=1)[0] for i in range(n)]
        self.clock = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", family="monospace")
        self.centers, self.half = view_windows(frames)
        ax.set_aspect("equal")
        ax.set(xlabel="x [m]", ylabel="y [m]", title=frames.title)
        ax.legend(loc="lower right", fontsize=7)

    def draw(self, k: int) -> list[Any]:
        f = self.frames
        truth = f.truth[k]
        c, h = self.centers[k], self.half
        self.ax.set_xlim(c[0] - h[0], c[0] + h[0])
        self.ax.set_ylim(c[1] - h[1], c[1] + h[1])
        for i, poly in enumerate(self.tris):
            poly.set_xy(f.triangles[k, i])
            self.trails[i].set_data(f.truth[: k + 1, i, 0], f.truth[: k + 1, i, 1])
        placed = label_positions(truth, self.labelled, 0.035 * 2.0 * float(min(h)))
        for i, at in placed.items():
            self.labels[i].set_position(at)
        seg = np.stack([truth[f.edges[:, 0] - 1], truth[f.edges[:, 1] - 1]], axis=1)
        self.acting.set_segments(list(seg[f.acting[k]]))
        self.lost.set_segments(list(seg[~f.acting[k]]))
        self.truth.set_offsets(truth)
        self.est.set_offsets(f.estimate[k])
        lost = int(np.count_nonzero(~f.acting[k]))
        self.clock.set_text(f"t = {f.t[k]:8.2f} s   edges acting {len(f.edges) - lost}/{len(f.edges)}")
        return [*self.tris, *self.trails, self.acting, self.lost, self.truth, self.est, self.clock, *self.labels.values()]


#: Swarms up to this size have every robot numbered; larger ones only their leaders.
MAX_LABELS = 60


def view_windows(frames: Frames) -> tuple[FloatArray, FloatArray]:
    """The view of every frame: centres (F, 2) and one half-size (2,) in metres, so that the
    scale never changes. When the whole run fits in 1.5 times the largest frame's extent the
    view is the whole run, the same in every frame; otherwise it follows the swarm: each frame
    is centred on its own extent (FOV triangles and estimates) and sized to the largest one."""
    pts = np.concatenate([frames.triangles.reshape(len(frames), -1, 2), frames.estimate], axis=1)
    lo, hi = pts.min(axis=1), pts.max(axis=1)
    size = (hi - lo).max(axis=0)
    pad = 0.05 * float(size.max()) + 0.5
    whole_lo, whole_hi = lo.min(axis=0), hi.max(axis=0)
    if np.all(whole_hi - whole_lo <= 1.5 * size):
        centre = 0.5 * (whole_lo + whole_hi)
        return np.repeat(centre[None], len(frames), axis=0), 0.5 * (whole_hi - whole_lo) + pad
    return 0.5 * (lo + hi), 0.5 * size + pad


def label_positions(points: FloatArray, labelled: list[int], r: float) -> dict[int, FloatArray]:
    """A position for each labelled robot's number, at distance ``r`` (m) from it in the one of
    eight directions farthest from every robot and from the numbers placed before it, so that
    numbers of robots close together do not overlap."""
    angles = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False) + math.pi / 4
    offsets = r * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    placed: dict[int, FloatArray] = {}
    for i in labelled:
        cands = points[i] + offsets
        others = np.concatenate([np.delete(points, i, axis=0), np.array(list(placed.values())).reshape(-1, 2)])
        if len(others) == 0:
            placed[i] = cands[0]
            continue
        clearance = np.linalg.norm(cands[:, None, :] - others[None, :, :], axis=2).min(axis=1)
        placed[i] = cands[int(np.argmax(clearance))]
    return placed


def animate(
    source: Scenario | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    every: int | None = None,
    fps: int = 20,
    dpi: int = 80,
) -> int:
    """Writes the animation of ``source`` (a scenario, a built-in name, a ``.toml`` path or a
    ``.mcap`` log) to ``out`` (``.gif``, or ``.mp4`` with ffmpeg on the PATH); returns the
    number of frames. ``every`` draws every K-th step of a scenario (every K-th row of a log);
    by default about :data:`DEFAULT_FRAMES` frames are drawn."""
    out_path = os.fspath(out)
    ext = os.path.splitext(out_path)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise FovError(f"out: expected a .gif or .mp4 file name, found {out_path!r}")
    if ext == ".mp4" and shutil.which("ffmpeg") is None:
        raise FovError("out: writing .mp4 needs ffmpeg on the PATH (not found); write a .gif instead")
    every = None if every is None else _fov.integer_arg("every", every, 1)
    # Bounds that keep the drawing in memory: a frame at dpi 10^5 would need terabytes.
    fps, dpi = _fov.integer_arg("fps", fps, 1, 1000), _fov.integer_arg("dpi", dpi, 1, 1200)
    is_log = not isinstance(source, Scenario) and os.fspath(source).lower().endswith(".mcap")
    if is_log:
        frames = read_mcap(os.fspath(source))
        k = every or max(1, math.ceil(len(frames) / DEFAULT_FRAMES))
        frames = frames.thinned(k)
    else:
        sc = _as_scenario(source)
        steps = max(1, round(float(sc.t_final_s) / float(sc.dt_s)))
        frames = frames_of_scenario(sc, every or max(1, math.ceil(steps / DEFAULT_FRAMES)))
    plt = _pyplot()
    from matplotlib import animation

    fig, ax = plt.subplots(figsize=(7, 5))
    scene = _Scene(ax, frames)
    anim = animation.FuncAnimation(fig, scene.draw, frames=len(frames), blit=False)
    writer: Any = animation.PillowWriter(fps=fps) if ext == ".gif" else animation.FFMpegWriter(fps=fps)
    try:
        anim.save(out_path, writer=writer, dpi=dpi)
    except (OSError, ValueError) as e:
        raise FovError(f"{out_path}: cannot write the animation: {e}") from None
    finally:
        plt.close(fig)
    return len(frames)


def render_state(sim: Any, *, goal: Any = None, dpi: int = 80) -> np.ndarray[Any, np.dtype[np.uint8]]:
    """One frame of a :class:`fov.Sim`'s current state as an RGB array (H, W, 3)."""
    frames = Frames(
        t=np.array([sim.t]),
        truth=sim.pose[None, :, :2],
        estimate=sim.pose_estimate[None],
        triangles=sim.triangles[None],
        edges=sim.edges,
        acting=sim.acting[None],
        leaders=sim.leaders,
        title=str(sim.scenario._origin()),
    )
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=dpi)
    try:
        scene = _Scene(ax, frames)
        scene.draw(0)
        if goal is not None:
            ax.plot(*np.asarray(goal), marker="*", color="gold", ms=14, mec="k", zorder=5)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[:, :, :3])
    finally:
        plt.close(fig)
