"""The paper's figures from a run: gains k_ij(t), costs F_i(t), residuals ẽ_i(t), the estimate
error ‖p_i − p̄_i‖(t) (which the paper cannot show) and the x–y trajectories with FOV triangles.

Needs matplotlib (``pip install 'fov[figures]'``).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from . import FovError, Run, Scenario, simulate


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


def write_figures(run: Run, scenario: Scenario, out_dir: str | os.PathLike[str], *, snapshots: int = 5) -> list[str]:
    """Writes the figures of ``run`` as PNG files in ``out_dir``; returns their paths."""
    plt = _pyplot()
    out = os.fspath(out_dir)
    os.makedirs(out, exist_ok=True)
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
    ax.set(xlabel="t [s]", ylabel="F_i", title=f"{scenario.name}: model-fit cost per robot", yscale="symlog")
    ax.legend(ncol=3, fontsize=8)
    save(fig, "costs.png")

    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for i in range(n):
        axes[0].plot(run.t, run.e_tilde[:, i, 0], label=f"r{i + 1}")
        axes[1].plot(run.t, run.e_tilde[:, i, 1], label=f"r{i + 1}")
    axes[0].set(ylabel="ẽ_x [m]", title=f"{scenario.name}: observer residuals")
    axes[1].set(xlabel="t [s]", ylabel="ẽ_y [m]")
    axes[0].legend(ncol=6, fontsize=8)
    save(fig, "residuals.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    err = np.linalg.norm(run.pose[:, :, :2] - run.pose_estimate, axis=2)
    for i in range(n):
        ax.plot(run.t, err[:, i], label=f"r{i + 1}")
    ax.set(xlabel="t [s]", ylabel="‖p − p̄‖ [m]", title=f"{scenario.name}: true position minus estimate")
    ax.legend(ncol=6, fontsize=8)
    save(fig, "estimate_error.png")

    fig, ax = plt.subplots(figsize=(7, 5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    rows = np.linspace(0, len(run.t) - 1, max(2, snapshots)).round().astype(int)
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


def main(argv: list[str] | None = None) -> int:
    """``python -m fov ...`` (kept here for callers of ``fov.figures.main``)."""
    from ._cli import main as cli_main

    return cli_main(argv)
