"""The paper's figures from a run: gains k_ij(t), costs F_i(t), residuals ẽ_i(t), the estimate
error ‖p_i − p̄_i‖(t) (which the paper cannot show) and the x–y trajectories with FOV triangles;
and the preservation-rate figure of a campaign from its ``summary.json``
(:func:`campaign_figure`).

Needs matplotlib (``pip install 'fov[figures]'``).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import FovError, Run, Scenario, _fov


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise FovError("figures: matplotlib is required (pip install 'fov[figures]')") from e
    return plt


def triangle(pose: np.ndarray, range_m: float, half_aperture_deg: float) -> np.ndarray:
    """The FOV triangle (3, 2) of a pose (x, y, θ): apex, right corner, left corner."""
    x, y, th = pose
    a = math.radians(half_aperture_deg)
    h = np.array([math.cos(th), math.sin(th)])
    left = np.array([-h[1], h[0]])
    fwd = h * range_m * math.cos(a)
    side = left * range_m * math.sin(a)
    p = np.array([x, y])
    return np.array([p, p + fwd - side, p + fwd + side])


def _labels(run: Run) -> list[str]:
    return [f"k{i}{j}" if max(i, j) < 10 else f"k{i}-{j}" for i, j in run.edges]


#: Windows of the decimated envelope of a fast-varying series (a 1 Hz fault over 250 s at
#: 100 Hz has 25 000 samples and 250 periods: drawn sample by sample, it is a solid band).
ENVELOPE_WINDOWS = 250

#: A series whose per-window maxima span more than this factor is drawn on a log axis.
LOG_RANGE = 100.0


def envelope(t: np.ndarray, y: np.ndarray, windows: int = ENVELOPE_WINDOWS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The decimated envelope of ``y`` (T, k) over time ``t`` (T,): ``windows`` consecutive
    windows of (nearly) equal sample counts, and per window its middle time, the minimum and the
    maximum of each column, each (W,) or (W, k). Every sample lies in exactly one window, so no
    peak is lost; a series shorter than ``windows`` is returned as it is."""
    y2 = y.reshape(len(t), -1)
    if len(t) <= windows:
        return t, y2, y2
    edges = np.linspace(0, len(t), windows + 1).round().astype(int)
    starts = edges[:-1]
    lo = np.minimum.reduceat(y2, starts, axis=0)
    hi = np.maximum.reduceat(y2, starts, axis=0)
    mid = 0.5 * (t[starts] + t[edges[1:] - 1])
    return mid, lo, hi


def _clean_ticks(ax: Any) -> None:
    """A few round ticks on y, small and large values as a power-of-ten offset (×10⁻⁶), not as
    long decimals."""
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    ax.yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 5, 10]))
    fmt = ScalarFormatter(useMathText=True)
    fmt.set_powerlimits((-3, 4))
    ax.yaxis.set_major_formatter(fmt)


def _same_line(a: np.ndarray, b: np.ndarray, scale: float) -> bool:
    """Whether two series draw the same line: everywhere within 0.1 % of ``scale`` (the axis)."""
    return bool(np.all(np.abs(a - b) <= 1e-3 * scale))


def _envelope_figure(plt: Any, t: np.ndarray, y: np.ndarray, ylabel: str, title: str) -> Any:
    """One solid line per column of ``y`` (T, n), robot 1 first: its per-window maximum, with a
    thin line of the same colour for the window's minimum; columns whose envelopes are the same
    line at any resolution (within 0.1 % of the axis; the paper's one sine on five followers)
    are one line labelled with all of them. On a log
    axis when the maxima span more than :data:`LOG_RANGE` (minima clipped to the axis)."""
    mid, lo, hi = envelope(t, y)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    positive = hi[hi > 0]
    log = positive.size > 0 and positive.max() / positive.min() > LOG_RANGE
    scale = float(np.abs(hi).max()) if hi.size else 0.0
    groups: list[list[int]] = []
    for i in range(y.shape[1]):
        for g in groups:
            if _same_line(hi[:, g[0]], hi[:, i], scale) and _same_line(lo[:, g[0]], lo[:, i], scale):
                g.append(i)
                break
        else:
            groups.append([i])
    floor = positive.max() * 1e-6 if log else -np.inf
    for g in groups:
        label = ", ".join(f"r{i + 1}" for i in g)
        (line,) = ax.plot(mid, hi[:, g[0]], lw=1.4, label=label)
        ax.plot(mid, np.maximum(lo[:, g[0]], floor), lw=0.6, color=line.get_color(), alpha=0.7)
    window_s = (t[-1] - t[0]) / ENVELOPE_WINDOWS if len(t) > ENVELOPE_WINDOWS else 0.0
    note = f"\n(per {window_s:.3g} s window: maximum, thin: minimum)" if window_s > 0 else ""
    ax.set(xlabel="t [s]", ylabel=ylabel)
    ax.set_title(title + note, fontsize=10)
    if log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0.0)
        _clean_ticks(ax)
    ax.legend(ncol=min(len(groups), 4), fontsize=8, loc="best")
    return fig


def write_figures(run: Run, scenario: Scenario, out_dir: str | os.PathLike[str], *, snapshots: int = 5) -> list[str]:
    """Writes the figures of ``run`` as PNG files in ``out_dir``; returns their paths."""
    snapshots = _fov.integer_arg("snapshots", snapshots, 2, 100)
    plt = _pyplot()
    out = os.fspath(out_dir)
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as made:
        raise FovError(f"out_dir: cannot create the folder {out!r}: {made.strerror or made}") from None
    fov_cfg: dict[str, Any] = scenario.to_dict().get("fov", {})
    range_m = float(fov_cfg.get("range_m", 10.0))
    half_deg = float(fov_cfg.get("half_aperture_deg", 45.0))
    n = run.pose.shape[1]
    written = []

    def save(fig: Any, name: str) -> None:
        path = os.path.join(out, name)
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for e, label in enumerate(_labels(run)):
        ax.plot(run.t, run.gains[:, e], label=label)
    ax.set(xlabel="t [s]", ylabel="k_ij", title=f"{scenario.name}: interaction gains")
    ax.legend(ncol=3, fontsize=8)
    save(fig, "gains.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i in range(n):
        ax.plot(run.t, run.cost[:, i], label=f"F{i + 1}")
    ax.set(xlabel="t [s]", ylabel="F_i", title=f"{scenario.name}: model-fit cost per robot")
    _clean_ticks(ax)
    ax.legend(ncol=3, fontsize=8)
    save(fig, "costs.png")

    e_tilde = np.linalg.norm(run.e_tilde, axis=2)
    save(_envelope_figure(plt, run.t, e_tilde, "‖ẽ_i‖ [m]", f"{scenario.name}: observer residuals"), "residuals.png")
    err = np.linalg.norm(run.pose[:, :, :2] - run.pose_estimate, axis=2)
    title = f"{scenario.name}: estimate error, true position minus estimate"
    save(_envelope_figure(plt, run.t, err, "‖p_i − p̄_i‖ [m]", title), "estimate_error.png")

    fig, ax = plt.subplots(figsize=(7, 5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    rows = np.linspace(0, len(run.t) - 1, snapshots).round().astype(int)
    for i in range(n):
        c = colors[i % len(colors)]
        ax.plot(run.pose[:, i, 0], run.pose[:, i, 1], color=c, lw=1, label=f"robot {i + 1}")
        for r in rows:
            tri = triangle(run.pose[r, i], range_m, half_deg)
            ax.fill(tri[:, 0], tri[:, 1], color=c, alpha=0.06)
            ax.plot(*np.vstack([tri, tri[:1]]).T, color=c, lw=0.5, alpha=0.5)
        ax.plot(*run.pose[-1, i, :2], "o", color=c)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{scenario.name}: trajectories and FOV triangles", aspect="equal")
    ax.legend(fontsize=8)
    save(fig, "trajectories.png")
    return written


def load_summary(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads a campaign's ``summary.json`` (``fov campaign --json``, or the file in its folder)."""
    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8") as f:
            summary = json.load(f)
    except OSError as e:
        raise FovError(f"{p}: cannot read the campaign summary: {e.strerror or e}") from e
    except ValueError as e:
        raise FovError(f"{p}: not a JSON file: {e}") from e
    if not isinstance(summary, dict) or not isinstance(summary.get("by_cell"), list) or not isinstance(summary.get("by_factor"), dict):
        raise FovError(f"{p}: not a campaign summary (no `by_factor` and `by_cell`; it is written by `fov campaign`)")
    return summary


def level_text(level: Any) -> str:
    """A level as ``runs.csv`` shows it: a case label or string as it is, numbers in short form,
    other values as JSON."""
    if isinstance(level, str):
        return level
    if isinstance(level, bool):
        return "true" if level else "false"
    if isinstance(level, (int, float)):
        return repr(level)
    return json.dumps(level, separators=(",", ":"))


def _key(level: Any) -> str:
    return json.dumps(level, sort_keys=True)


def default_panel(levels: Mapping[str, Sequence[Any]], x: str | None = None, y: str | None = None) -> str:
    """The panel factor when none is named: the grid factor with the most levels (the first in
    the spec's order on a tie), other than the factors chosen for the axes."""
    free = [f for f in levels if f not in (x, y)]
    if not free:
        listed = ", ".join(f"`{f}`" for f in levels) or "none"
        raise FovError(f"figures: --panel: no grid factor is left for the panels (its grid factors: {listed})")
    return max(free, key=lambda f: len(levels[f]))


def _choose(factors: Sequence[str], panel: str, x: str | None, y: str | None) -> tuple[str | None, str | None]:
    """The factors along x and y (None: no axis), checked against the summary's factors."""
    listed = ", ".join(f"`{f}`" for f in factors) or "none"
    for flag, f in (("--panel", panel), ("--x", x), ("--y", y)):
        if f is not None and f not in factors:
            what = "one panel per level" if flag == "--panel" else "an axis"
            raise FovError(
                f"figures: {flag}: the campaign has no grid factor `{f}` to draw {what} (its grid factors: {listed})"
            )
    for flag, f in (("--x", x), ("--y", y)):
        if f is not None and f == panel:
            raise FovError(f"figures: {flag}: `{f}` is the panel factor; choose another factor for the axis")
    if x is not None and x == y:
        raise FovError(f"figures: --x and --y are both `{x}`")
    rest = [f for f in factors if f not in (panel, x, y)]
    if x is None and rest:
        x = rest.pop(0)
    if y is None and rest and x is not None:
        y = rest.pop(0)
    if rest:
        raise FovError(
            "figures: the heat map shows at most two factors besides the panel factor "
            f"`{panel}`, but the campaign has {len(factors) - 1} ({', '.join(f'`{f}`' for f in factors if f != panel)}): "
            "choose a campaign with fewer grid factors"
        )
    if x is None and y is not None:
        x, y = y, None
    return x, y


def campaign_figure(
    summary: Mapping[str, Any] | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    panel: str | None = None,
    x: str | None = None,
    y: str | None = None,
) -> str:
    """Draws a campaign's preservation rate per grid cell as PNG file ``out``; returns its path.

    One panel per level of the grid factor ``panel`` (by default the grid factor with the most
    levels, :func:`default_panel`). With two other grid factors, each panel is a heat map of the
    rate (x = one factor's levels, y = the other's); with one, a bar chart with the Wilson 95 %
    interval as error bars; with none, one bar per panel level. Every cell is annotated with
    its rate and, where there is room, its Wilson 95 % interval. ``x`` and ``y`` choose the axes'
    factors (default: the other factors in the spec's order). ``summary`` is the summary object
    or the path of a ``summary.json``. Every number drawn is read from the summary's
    ``by_cell`` entries; nothing is recomputed.
    """
    plt = _pyplot()
    s: Mapping[str, Any] = load_summary(summary) if isinstance(summary, (str, os.PathLike)) else summary
    by_factor: Mapping[str, Any] = s.get("by_factor") or {}
    cells_in: list[Any] = list(s.get("by_cell") or [])
    factors = list(by_factor)
    levels = {f: [entry["level"] for entry in by_factor[f]] for f in factors}
    if panel is None:
        for flag, f in (("--x", x), ("--y", y)):
            if f is not None and f not in factors:
                _choose(factors, f, None, None)  # the message naming the campaign's factors
        panel = default_panel(levels, x, y)
    xf, yf = _choose(factors, panel, x, y)
    cells: dict[tuple[str, ...], Mapping[str, Any]] = {}
    for c in cells_in:
        lv = c.get("levels", {})
        cells[tuple(_key(lv.get(f)) for f in factors)] = c

    def cell(at: Mapping[str, Any]) -> Mapping[str, Any] | None:
        return cells.get(tuple(_key(at[f]) for f in factors))

    def rate_of(c: Mapping[str, Any] | None) -> tuple[float, float, float]:
        if c is None or c.get("preserved_rate") is None:
            return math.nan, math.nan, math.nan
        lo, hi = c.get("preserved_wilson95", [math.nan, math.nan])
        return float(c["preserved_rate"]), float(lo), float(hi)

    name = str(s.get("campaign", "campaign"))
    panels = levels[panel]
    if xf is None:
        # Nothing but the panel factor: one bar per panel level.
        panels_drawn: list[Any] = [None]
    else:
        panels_drawn = list(panels)
    ncols = min(len(panels_drawn), 3)
    nrows = math.ceil(len(panels_drawn) / ncols)
    nx = len(levels[xf]) if xf is not None else len(panels)
    ny = len(levels[yf]) if yf is not None else 1
    w = max(3.2, 0.9 * nx + 1.6) if yf is not None else max(3.2, 0.6 * nx + 1.6)
    h = max(2.8, 0.6 * ny + 1.8) if yf is not None else 3.2
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(w * ncols + 1.2, h * nrows + 0.4), squeeze=False, layout="constrained"
    )
    cmap = plt.get_cmap("RdYlGn")
    image = None
    room = nx <= 8 and ny <= 8
    fs = 9 if nx <= 5 else 7
    for k, p in enumerate(panels_drawn):
        ax = axes[k // ncols][k % ncols]
        if xf is not None and yf is not None:
            grid = np.full((ny, nx), math.nan)
            for j, yl in enumerate(levels[yf]):
                for i, xl in enumerate(levels[xf]):
                    c = cell({panel: p, xf: xl, yf: yl})
                    r, lo, hi = rate_of(c)
                    grid[j, i] = r
                    if math.isnan(r):
                        text = "no runs"
                    elif room:
                        text = f"{r:.2f}\n[{lo:.2f}, {hi:.2f}]"
                    else:
                        text = f"{r:.2f}"
                    dark = not math.isnan(r) and (r < 0.2 or r > 0.8)
                    ax.text(i, j, text, ha="center", va="center", fontsize=fs, color="white" if dark else "black")
            image = ax.imshow(grid, cmap=cmap, vmin=0.0, vmax=1.0, origin="lower", aspect="auto")
            ax.set_xticks(range(nx), [level_text(v) for v in levels[xf]], rotation=30 if nx > 4 else 0, ha="right" if nx > 4 else "center")
            # The panels share the y levels: label them on the first column only.
            first = k % ncols == 0
            ax.set_yticks(range(ny), [level_text(v) for v in levels[yf]] if first else [])
            ax.set(xlabel=xf, ylabel=yf if first else "")
        else:
            axis_levels = levels[xf] if xf is not None else panels
            rates, los, his = [], [], []
            for v in axis_levels:
                at = {panel: p, xf: v} if xf is not None else {panel: v}
                r, lo, hi = rate_of(cell(at))
                rates.append(r)
                los.append(lo)
                his.append(hi)
            r_arr, lo_arr, hi_arr = np.array(rates), np.array(los), np.array(his)
            shown = np.nan_to_num(r_arr, nan=0.0)
            err = np.vstack([np.nan_to_num(r_arr - lo_arr), np.nan_to_num(hi_arr - r_arr)])
            ax.bar(range(len(axis_levels)), shown, yerr=err, capsize=3, color=cmap(shown))
            for i, (r, lo) in enumerate(zip(rates, los)):
                # Beside the error bar, just above the bar's top.
                text = "no runs" if math.isnan(r) else (f"{r:.2f}\n≥{lo:.2f}" if room else f"{r:.2f}")
                top = 0.0 if math.isnan(r) else r
                ax.text(i + 0.06, min(top + 0.02, 0.9), text, ha="left", va="bottom", fontsize=fs)
            ax.set_xticks(range(len(axis_levels)), [level_text(v) for v in axis_levels], rotation=30 if len(axis_levels) > 4 else 0)
            ax.set(
                xlabel=xf if xf is not None else panel,
                ylabel="preserved rate" if k % ncols == 0 else "",
                ylim=(0.0, 1.05),
            )
        if p is not None:
            ax.set_title(f"{panel} = {level_text(p)}", fontsize=10)
    for k in range(len(panels_drawn), nrows * ncols):
        axes[k // ncols][k % ncols].set_visible(False)
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), label="preserved rate", shrink=0.9)
    what = "rate [Wilson 95 % interval]" if xf is not None and yf is not None else "rate, ≥ Wilson 95 % lower bound; bars: the interval"
    fig.suptitle(f"{name}: every edge kept to the end ({what})", fontsize=11)
    path = os.fspath(out)
    parent = os.path.dirname(path)
    if parent:
        os.makedirs(parent, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path
