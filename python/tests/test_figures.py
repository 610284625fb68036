"""What the figures draw: decimated envelopes that lose no peak, round ticks, a view that follows
the swarm at one scale, and robot numbers kept apart."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import fov  # noqa: E402
from fov.animate import Frames, label_positions, view_windows  # noqa: E402
from fov.figures import ENVELOPE_WINDOWS, envelope, write_figures  # noqa: E402


def test_the_envelope_keeps_every_peak_and_every_sample_in_one_window() -> None:
    t = np.arange(25_001) * 0.01
    y = np.stack([np.abs(np.sin(2 * math.pi * t)), 1e-3 * t], axis=1)
    y[12_345, 0] = 7.0  # one spike
    mid, lo, hi = envelope(t, y)
    assert mid.shape == (ENVELOPE_WINDOWS,) and lo.shape == hi.shape == (ENVELOPE_WINDOWS, 2)
    np.testing.assert_array_equal(hi.max(axis=0), y.max(axis=0))
    np.testing.assert_array_equal(lo.min(axis=0), y.min(axis=0))
    assert hi[:, 0].max() == 7.0 and np.count_nonzero(hi[:, 0] == 7.0) == 1
    assert np.all(np.diff(mid) > 0) and t[0] <= mid[0] and mid[-1] <= t[-1]
    # The ramp's window maxima are its values at each window's last sample.
    edges = np.linspace(0, len(t), ENVELOPE_WINDOWS + 1).round().astype(int)
    np.testing.assert_array_equal(hi[:, 1], y[edges[1:] - 1, 1])
    # A short series is drawn as it is.
    short_mid, short_lo, short_hi = envelope(t[:50], y[:50])
    np.testing.assert_array_equal(short_mid, t[:50])
    np.testing.assert_array_equal(short_hi, y[:50])


def test_paper_figures_are_norm_envelopes_with_round_ticks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import matplotlib.pyplot as plt

    run = fov.simulate("paper", log_every=10)
    sc = fov.Scenario.builtin("paper")
    drawn: dict[str, object] = {}
    real_savefig = plt.Figure.savefig

    def capture(fig, path, *a, **k):  # type: ignore[no-untyped-def]
        drawn[str(path).rsplit("/", 1)[-1]] = fig
        return real_savefig(fig, path, *a, **k)

    plt.Figure.savefig = capture  # type: ignore[method-assign]
    try:
        write_figures(run, sc, tmp_path)
    finally:
        plt.Figure.savefig = real_savefig  # type: ignore[method-assign]
    res = drawn["residuals.png"].axes[0]  # type: ignore[attr-defined]
    # One panel of norms, lines per window (not 2 501 samples), the five sine-driven followers
    # that draw the same line merged into one label.
    lines = [ln for ln in res.get_lines() if ln.get_label() and not ln.get_label().startswith("_")]
    assert all(len(ln.get_xdata()) == ENVELOPE_WINDOWS for ln in lines)
    labels = [ln.get_label() for ln in lines]
    assert sorted(r for lab in labels for r in lab.split(", ")) == [f"r{i}" for i in range(1, 7)]
    e = np.linalg.norm(run.e_tilde, axis=2)
    assert max(float(np.max(ln.get_ydata())) for ln in lines) == pytest.approx(float(e.max()))
    costs = drawn["costs.png"].axes[0]  # type: ignore[attr-defined]
    assert costs.get_yscale() == "linear"
    ticks = costs.get_yticks()
    step = np.diff(ticks)
    assert np.allclose(step, step[0])
    mantissa = step[0] / 10 ** math.floor(math.log10(step[0]))
    assert any(math.isclose(mantissa, m) for m in (1.0, 2.0, 5.0)), ticks


def frames_of(points: np.ndarray) -> Frames:
    f, n = points.shape[:2]
    tri = np.repeat(points[:, :, None, :], 3, axis=2) + np.array([[0.0, 0.0], [1.0, -0.5], [1.0, 0.5]])
    return Frames(
        t=np.arange(f, dtype=float),
        truth=points,
        estimate=points.copy(),
        triangles=tri,
        edges=np.array([[1, 2]]),
        acting=np.ones((f, 1), dtype=bool),
        leaders=[2],
        title="t",
    )


def test_the_view_follows_a_travelling_swarm_at_one_scale_and_holds_a_still_one() -> None:
    f = 20
    base = np.array([[0.0, 0.0], [2.0, 0.0]])
    travel = base[None] + np.arange(f)[:, None, None] * np.array([5.0, 0.0])
    centres, half = view_windows(frames_of(travel))
    assert half.shape == (2,)
    np.testing.assert_allclose(np.diff(centres[:, 0]), 5.0)
    for k in range(f):
        lo, hi = travel[k].min(axis=0), travel[k].max(axis=0) + [1.0, 0.5]
        assert np.all(centres[k] - half <= lo) and np.all(hi <= centres[k] + half)
    still = base[None] + np.zeros((f, 1, 1))
    centres, _ = view_windows(frames_of(still))
    assert np.all(centres == centres[0])


def test_robot_numbers_of_robots_close_together_are_kept_apart() -> None:
    points = np.array([[0.0, 0.0], [0.05, 0.0], [0.0, 0.05], [5.0, 5.0]])
    r = 0.3
    placed = label_positions(points, [0, 1, 2, 3], r)
    at = np.array([placed[i] for i in range(4)])
    np.testing.assert_allclose(np.linalg.norm(at - points, axis=1), r)
    gaps = [np.linalg.norm(at[i] - at[j]) for i in range(3) for j in range(i + 1, 3)]
    assert min(gaps) > r  # a fixed offset would put them 0.05 m apart


def test_large_swarms_number_only_their_leaders(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import matplotlib.pyplot as plt

    from fov.animate import MAX_LABELS, _Scene

    n = MAX_LABELS + 5
    pts = np.stack([np.arange(n, dtype=float), np.zeros(n)], axis=1)[None]
    fig, ax = plt.subplots()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = _Scene(ax, frames_of(pts))
        scene.draw(0)
    assert list(scene.labels) == [1]
    plt.close(fig)
