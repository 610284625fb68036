"""The installed ``fov`` command (the console script of the wheel) and ``python -m fov``: the Rust
command's subcommands run by the extension, with the binary's output, exit statuses and signal
handling, next to the package's own ``figures`` and ``animate``."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import fov


def _console_script() -> str:
    """The ``fov`` script of this interpreter's environment (first on a PATH that starts with
    the interpreter's folder, where pip puts console scripts)."""
    here = os.path.dirname(sys.executable)
    found = shutil.which("fov", path=os.pathsep.join([here, os.environ.get("PATH", "")]))
    assert found is not None, "the fov console script is not installed next to the interpreter"
    return found


FOV = _console_script()
LAUNCHERS = {"console": [FOV], "module": [sys.executable, "-m", "fov"]}


def fov_cmd(launcher: str, *args: str, cwd: Path | None = None, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*LAUNCHERS[launcher], *args], capture_output=True, text=True, cwd=cwd, timeout=300, **kw  # type: ignore[call-overload]
    )


def rows(text: str) -> list[list[str]]:
    """The cells of a runs.csv text without its timing column."""
    lines = [line.split(",") for line in text.splitlines()]
    wall = lines[0].index("wall_s")
    return [cells[:wall] + cells[wall + 1 :] for cells in lines]


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_scenarios_and_version(launcher: str) -> None:
    r = fov_cmd(launcher, "scenarios")
    assert r.returncode == 0, r.stderr
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert names == fov.builtin_scenarios()
    r = fov_cmd(launcher, "--version")
    assert r.returncode == 0
    assert r.stdout == f"fov {fov.__version__}\n"


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_help_lists_the_rust_and_the_python_subcommands(launcher: str) -> None:
    r = fov_cmd(launcher, "--help")
    assert r.returncode == 0, r.stderr
    for sub in ("run", "campaign", "campaigns", "show-campaign", "recover", "figures", "animate"):
        assert f"\n  {sub} " in r.stdout, r.stdout
    usage = "fov" if launcher == "console" else "python -m fov"
    assert f"Usage: {usage} <COMMAND>" in r.stdout, r.stdout
    for sub in ("figures", "animate"):
        r = fov_cmd(launcher, sub, "--help")
        assert r.returncode == 0, r.stderr
        assert "--out" in r.stdout
        assert fov_cmd(launcher, "help", sub).stdout == r.stdout


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_run_prints_the_summary_of_fov_simulate(launcher: str, tmp_path: Path) -> None:
    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 5.0
    path = tmp_path / "short.toml"
    path.write_text(sc.to_toml())
    r = fov_cmd(launcher, "run", str(path), "--json", "--csv", "poses.csv", "--no-log", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["outputs"] == {"csv": "poses.csv"}
    run = fov.simulate(sc)
    want = dict(run.summary)
    for s in (summary, want):
        s.pop("wall_s")
        s.pop("outputs", None)
    assert summary == want
    poses = np.loadtxt(tmp_path / "poses.csv", delimiter=",", skiprows=1)
    assert poses.shape == (len(run.t), 1 + 3 * 6)
    np.testing.assert_array_equal(poses[:, 0], run.t)
    # A built-in by name, the default log named after it.
    r = fov_cmd(launcher, "run", "paper-nominal", "--log-every", "50", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    by_name = json.loads(r.stdout)
    assert by_name["outputs"] == {"log": "paper-nominal.mcap"}
    assert (tmp_path / "paper-nominal.mcap").stat().st_size > 0
    want = dict(fov.simulate("paper-nominal").summary)
    for s in (by_name, want):
        s.pop("wall_s")
        s.pop("outputs", None)
    assert by_name == want
    # The human summary.
    r = fov_cmd(launcher, "run", str(path), "--no-log", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("scenario paper-nominal: 6 robots, 5 desired edges\n  500 steps of 0.01 s, t = 5 s")


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_campaign_by_name_is_fov_campaign(launcher: str, tmp_path: Path) -> None:
    r = fov_cmd(launcher, "campaign", "leader-speed", "--runs", "2", "--threads", "2", "--out", "out", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["campaign"] == "leader-speed"
    assert summary["runs"] == 8
    py = fov.campaign("leader-speed", runs=2, threads=2)
    assert py.summary["spec_hash"] == summary["spec_hash"]
    assert py.summary["preserved"] == summary["preserved"]
    assert rows((tmp_path / "out" / "runs.csv").read_text()) == rows(py.csv)


def test_shipped_campaigns_from_python() -> None:
    r = fov_cmd("console", "campaigns")
    assert r.returncode == 0, r.stderr
    assert [line.split()[0] for line in r.stdout.splitlines()] == fov.builtin_campaigns()
    assert "sensor-noise" in fov.builtin_campaigns()
    # The printed spec is the one Python runs by name (the whole text: stdout is flushed).
    r = fov_cmd("console", "show-campaign", "sensor-noise")
    assert r.returncode == 0, r.stderr
    assert r.stdout == fov._fov.builtin_campaign_toml("sensor-noise")
    with pytest.raises(fov.FovError, match=r"unknown campaign `leader-sped`.*did you mean `leader-speed`\?"):
        fov.campaign("leader-sped")


def test_a_printed_campaign_saved_elsewhere_runs(tmp_path: Path) -> None:
    r = fov_cmd("console", "show-campaign", "sensor-noise")
    (tmp_path / "mine.toml").write_text(r.stdout)
    r = fov_cmd("console", "campaign", "mine.toml", "--runs", "1", "--threads", "2", "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    saved = json.loads(r.stdout)
    by_name = fov.campaign("sensor-noise", runs=1, threads=2)
    assert saved["spec_hash"] == by_name.summary["spec_hash"]
    assert saved["runs"] == by_name.summary["runs"] == 12
    assert rows((tmp_path / "campaign-out" / "runs.csv").read_text()) == rows(by_name.csv)


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_bad_arguments_exit_as_the_binary(launcher: str, tmp_path: Path) -> None:
    # Usage errors: clap's message, status 2.
    for args, says in (
        (["run", "--log-every", "0"], "error: invalid value '0' for '--log-every <N>'"),
        (["no-such-command"], "error: unrecognized subcommand 'no-such-command'"),
        ([], "Scenarios, faults, integration and the `fov` command\n\nUsage: "),
    ):
        r = fov_cmd(launcher, *args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stdout == ""
        assert r.stderr.startswith(says), r.stderr
    # A refused input: `error: ...`, status 1, no traceback.
    r = fov_cmd(launcher, "campaign", "leader-sped", cwd=tmp_path)
    assert r.returncode == 1
    assert r.stdout == ""
    assert r.stderr.startswith("error: unknown campaign `leader-sped`")
    assert "did you mean `leader-speed`?" in r.stderr
    r = fov_cmd(launcher, "run", "nope.toml", cwd=tmp_path)
    assert r.returncode == 1
    assert r.stderr.startswith("error: ") and "nope.toml" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "campaign-out").exists()


@pytest.mark.parametrize("launcher", LAUNCHERS)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_campaign_with_its_partial_result(launcher: str, sig: signal.Signals, tmp_path: Path) -> None:
    """As the binary: the first SIGINT/SIGTERM during `fov campaign` stops it after the runs in
    flight, every finished row is kept, the summary says so, and the status is 128 + the
    signal's number; Python's own handler neither raises KeyboardInterrupt nor runs twice."""
    env = dict(os.environ, FOV_PROGRESS_EVERY_S="0")
    p = subprocess.Popen(
        [*LAUNCHERS[launcher], "campaign", "paper-faults", "--threads", "1", "--out", "out"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert p.stderr is not None
    # The first progress line: the campaign runs (the handlers are in their cooperative mode).
    first = p.stderr.readline()
    assert first.startswith("fov campaign: "), first
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    err = first + err
    assert p.returncode == 128 + sig, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "\n  to continue: fov campaign paper-faults --out out --resume" in err, err
    assert "interrupted: the campaign is incomplete" in out, out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["interrupted"] is True
    rows = (tmp_path / "out" / "runs.csv").read_text().splitlines()[1:]
    assert 1 <= len(rows) == summary["runs"] < summary["total_runs"], (len(rows), summary)


def test_ctrl_c_ends_the_live_wait_and_finishes_the_run(tmp_path: Path) -> None:
    """`fov run --live --live-wait` waits for a viewer: Ctrl-C ends the wait and the run at
    t = 0, with the outputs finished and status 130 (the binary's behaviour)."""
    p = subprocess.Popen(
        [FOV, "run", "paper-nominal", "--live", "--port", "0", "--live-wait", "--no-log", "--live-grace-s", "0"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert p.stderr is not None
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        lines.append(line)
        if "waiting for a viewer" in line or not line:
            break
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    err = "".join(lines) + err
    assert p.returncode == 130, err
    assert "interrupted at t = 0 s" in err, err
    assert out.startswith("scenario paper-nominal: "), out
    assert "Traceback" not in err


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_sigterm_stops_a_run_with_its_outputs_finished(launcher: str, tmp_path: Path) -> None:
    """`fov run` of a long horizon: SIGTERM stops it at the next recorded step, the CSV ends with
    that step's row, the summary says where, and the status is 143."""
    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 1e5
    (tmp_path / "long.toml").write_text(sc.to_toml())
    env = dict(os.environ, FOV_PROGRESS_AFTER_S="0", FOV_PROGRESS_EVERY_S="0")
    p = subprocess.Popen(
        [*LAUNCHERS[launcher], "run", "long.toml", "--no-log", "--csv", "poses.csv", "--log-every", "100", "--json"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert p.stderr is not None
    first = p.stderr.readline()
    assert first.startswith("fov run: "), first
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    err = first + err
    assert p.returncode == 143, err
    assert "Traceback" not in err
    summary = json.loads(out)
    assert summary["stopped"]["reason"] == "interrupted (SIGTERM)", summary["stopped"]
    t_stop = summary["t_final_s"]
    assert 0 < t_stop < 1e5
    said = re.search(r"interrupted at t = (\S+) s: the outputs hold everything up to then", err)
    assert said is not None and float(said.group(1)) == t_stop, err
    poses = np.loadtxt(tmp_path / "poses.csv", delimiter=",", skiprows=1)
    assert poses[-1, 0] == pytest.approx(t_stop, abs=1e-9)
    assert not list(tmp_path.glob(".poses.csv.*.part"))


def _caught_signals(pid: int) -> int:
    """The mask of signals process ``pid`` catches (``SigCgt`` of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return int(line.split()[1], 16)
    return 0


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_a_signal_before_the_command_has_outputs_ends_it_at_once(launcher: str, tmp_path: Path) -> None:
    """While `fov run -` waits for its scenario on standard input nothing needs finishing: as
    the binary, SIGINT ends the process at once with status 130 and prints nothing."""
    env = dict(os.environ, FOV_INPUT_TIMEOUT_S="60")
    p = subprocess.Popen(
        [*LAUNCHERS[launcher], "run", "-", "--no-log"],
        cwd=tmp_path,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    # The command's handlers are in place once SIGTERM is caught (Python catches only SIGINT).
    deadline = time.monotonic() + 60
    while not _caught_signals(p.pid) & (1 << (signal.SIGTERM - 1)):
        assert time.monotonic() < deadline and p.poll() is None
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=10) == 130
    assert p.stdout is not None and p.stderr is not None
    assert p.stdout.read() == b""
    assert p.stderr.read() == b""
    assert p.stdin is not None
    p.stdin.close()
