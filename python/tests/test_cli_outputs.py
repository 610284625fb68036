"""The `fov` command's outputs read back with the `mcap` package: a log finished after SIGINT
is complete, and the temporary file left by SIGKILL is readable up to its last complete chunk.

The binary is taken from $FOV_BIN, else from the Cargo target folder (the test script builds it
before running pytest); the tests are skipped only when neither exists."""

import os
import pathlib
import signal
import subprocess
import time

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message

ROOT = pathlib.Path(__file__).resolve().parents[2]


def fov_binary() -> pathlib.Path:
    env = os.environ.get("FOV_BIN")
    if env:
        return pathlib.Path(env)
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "fov"
        if p.exists():
            return p
    pytest.skip("the fov binary is not built (cargo build -p fov-sim)")


def long_scenario(tmp: pathlib.Path) -> pathlib.Path:
    text = subprocess.run(
        [fov_binary(), "show", "paper-nominal"], check=True, capture_output=True, text=True
    ).stdout
    path = tmp / "long.toml"
    path.write_text(text.replace("t_final_s = 250.0", "t_final_s = 100000.0"))
    return path


def wait_for_part(tmp: pathlib.Path, target: str, size: int) -> pathlib.Path:
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        for p in tmp.glob(f".{target}.*.part"):
            if p.stat().st_size >= size:
                return p
        time.sleep(0.02)
    raise AssertionError(f"no progress on {target}")


def test_a_log_interrupted_by_sigint_is_complete(tmp_path):
    sc = long_scenario(tmp_path)
    proc = subprocess.Popen(
        [fov_binary(), "run", sc, "--out", "i.mcap", "--log-every", "10"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    wait_for_part(tmp_path, "i.mcap", 64 * 1024)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 130
    with open(tmp_path / "i.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 6
        n = 0
        summaries = []
        for _, channel, message in reader.iter_messages():
            n += 1
            if channel.topic == "/summary":
                summaries.append(message.data)
    assert n == summary.statistics.message_count
    assert len(summaries) == 1 and b"interrupted" in summaries[0]


def test_after_sigkill_the_partial_log_reads_up_to_its_last_complete_chunk(tmp_path):
    sc = long_scenario(tmp_path)
    (tmp_path / "k.mcap").write_bytes(b"an earlier good log")
    proc = subprocess.Popen(
        [fov_binary(), "run", sc, "--out", "k.mcap"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    part = wait_for_part(tmp_path, "k.mcap", 3 << 20)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    # The earlier file is untouched.
    assert (tmp_path / "k.mcap").read_bytes() == b"an earlier good log"
    messages = 0
    with open(part, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Message):
                    messages += 1
        except Exception:  # the chunk cut by the kill
            pass
    assert messages > 1000
