"""Every script in examples/ runs and says what it should."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(name, *args, timeout=300):
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_every_example_is_tested():
    tested = {"drive_leader.py", "campaign_pandas.py", "dask_campaign.py", "gym_vector.py", "pettingzoo_shared_policy.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_drive_leader(tmp_path):
    pytest.importorskip("matplotlib")
    out = run("drive_leader.py", "--out", str(tmp_path / "drive.png"))
    lines = out.splitlines()
    assert sum(line.startswith("t = ") and "edges inside 5/5" in line for line in lines) == 3
    assert "edges kept: True" in out and (tmp_path / "drive.png").stat().st_size > 0


def test_campaign_with_pandas():
    pytest.importorskip("pandas")
    out = run("campaign_pandas.py", "--runs", "4", "--threads", "2")
    assert out.startswith("16 runs")
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line[:1].isdigit()}
    # Slow leaders are followed, a leader at 50 m/s never is.
    assert rows["0.1"][1:3] == ["4", "1"] and rows["50.0"][1:3] == ["4", "0"]


def test_dask_campaign_on_worker_processes():
    pytest.importorskip("distributed")
    out = run("dask_campaign.py", "--workers", "2", "--shards", "3")
    assert "6 runs on 2 worker processes in 3 shards" in out
    assert "identical to the local campaign: True" in out
    # The cluster user's variant is there, commented.
    assert "SLURMCluster(" in (EXAMPLES / "dask_campaign.py").read_text()


def test_gym_vector():
    pytest.importorskip("gymnasium")
    out = run("gym_vector.py", "--envs", "4", "--steps", "300")
    random_line, goal_line = out.splitlines()
    reached = int(goal_line.split(",")[1].split()[0])
    assert random_line.strip().startswith("random:") and reached >= 4


def test_pettingzoo_shared_policy_learns():
    pytest.importorskip("pettingzoo")
    out = run("pettingzoo_shared_policy.py", "--generations", "6", "--population", "24")
    last = out.splitlines()[-1]
    assert last.startswith("return per agent over 100 steps: before ")
    before, after = (float(x) for x in last.replace(",", "").split()[-3::2])
    # The law alone keeps the edges; the trained policy brings the neighbours nearer the
    # centres of the quality maps (the return per step is 1 there).
    assert after > before + 2.0, last
