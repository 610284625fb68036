"""python -m fov animate: frames from a scenario and from a recorded MCAP log."""

import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

import fov

pytest.importorskip("matplotlib")
pytest.importorskip("mcap")
Image = pytest.importorskip("PIL.Image")


def gif_frames(path):
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    return frames


def test_animate_a_scenario_from_the_command_line(tmp_path):
    sc = fov.Scenario.builtin("paper")
    sc.t_final_s = 4.0
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    out = tmp_path / "run.gif"
    r = subprocess.run(
        [sys.executable, "-m", "fov", "animate", str(path), "--out", str(out), "--every", "25"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    # 400 steps, every 25th from t = 0 and the final state: 17 frames.
    assert r.stdout.strip() == f"{out}: 17 frames"
    frames = gif_frames(out)
    assert len(frames) == 17
    assert all(f.shape == frames[0].shape for f in frames)
    # The robots move and the clock runs: consecutive frames differ.
    assert all(not np.array_equal(a, b) for a, b in zip(frames, frames[1:]))


def test_animate_a_recorded_log_matches_the_run(tmp_path):
    from fov.animate import animate, read_mcap

    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 3.0
    log = tmp_path / "run.mcap"
    run = fov.simulate(sc, log=log, log_every=10)
    frames = read_mcap(log)
    assert len(frames) == len(run.t) == 31
    assert np.array_equal(frames.t, run.t)
    assert np.array_equal(frames.truth, run.pose[:, :, :2])
    assert np.array_equal(frames.estimate, run.pose_estimate)
    assert np.array_equal(frames.acting, run.active)
    assert frames.edges.tolist() == run.edges.tolist() and frames.leaders == [4]
    # The triangles drawn are the ones the simulator uses (same as fov.Sim's).
    sim = fov.Sim(sc)
    sim.step(20)
    assert np.allclose(frames.triangles[2], sim.triangles, atol=1e-12)
    out = tmp_path / "log.gif"
    assert animate(log, out, every=3) == 11  # rows 0, 3, ..., 30
    assert len(gif_frames(out)) == 11


def red_dashes(frame):
    """Pixels of matplotlib's tab:red (lost edges; the leader's marker is tab:red too)."""
    return int(np.count_nonzero(np.all(np.abs(frame.astype(int) - [214, 39, 40]) < 30, axis=2)))


def test_lost_edges_are_drawn(tmp_path):
    from fov.animate import animate

    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 15.0
    # A constant sideways actuator fault pushes robot 3 out of robot 2's view at about t = 10 s.
    sc.faults = [{"target": "actuator", "robots": [3], "axes": "y", "signal": "constant", "value": 1.5}]
    run = fov.simulate(sc, log_every=100)
    assert run.active[0].all() and not run.active[-1].all()
    out = tmp_path / "lost.gif"
    assert animate(sc, out, every=100) == len(run.t)
    frames = gif_frames(out)
    assert red_dashes(frames[-1]) > red_dashes(frames[0]) + 50


def test_animate_errors_name_the_argument(tmp_path):
    from fov.animate import animate

    with pytest.raises(fov.FovError, match=r"^out: expected a \.gif or \.mp4 file name"):
        animate("paper-nominal", tmp_path / "x.png")
    with pytest.raises(fov.FovError, match=r"^every: expected an integer >= 1, found 0$"):
        animate("paper-nominal", tmp_path / "x.gif", every=0)
    with pytest.raises(fov.FovError, match=r"^every: expected an integer between 1 and 2\*\*63 - 1, found 10{30}$"):
        animate("paper-nominal", tmp_path / "x.gif", every=10**30)
    with pytest.raises(fov.FovError, match=r"^dpi: expected an integer between 1 and 1200, found 100000$"):
        animate("paper-nominal", tmp_path / "x.gif", dpi=10**5)
    with pytest.raises(fov.FovError, match=r"nope\.mcap: no such file"):
        animate(tmp_path / "nope.mcap", tmp_path / "x.gif")
    # Files that are not MCAP, or not a fov log: a FovError naming the file, not the reader's own.
    for name, content in [("text.mcap", b"hello"), ("empty.mcap", b""), ("png.mcap", b"\x89PNG\r\n\x1a\n" * 4)]:
        (tmp_path / name).write_bytes(content)
        with pytest.raises(fov.FovError, match=rf"{re.escape(name)}: (cannot read the MCAP log|no rows with)"):
            animate(tmp_path / name, tmp_path / "x.gif")
    r = subprocess.run(
        [sys.executable, "-m", "fov", "animate", "nope", "--out", str(tmp_path / "x.gif")], capture_output=True, text=True
    )
    assert r.returncode == 1 and r.stderr.startswith("error: unknown scenario `nope`")


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on the PATH")
def test_animate_mp4_with_ffmpeg(tmp_path):
    from fov.animate import animate

    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 1.0
    out = tmp_path / "run.mp4"
    assert animate(sc, out, every=20) == 6
    assert out.stat().st_size > 0
