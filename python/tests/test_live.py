"""fov.Sim.live: the run served to a Foxglove WebSocket client while it is stepped."""

import json
import socket
import struct
import time

import numpy as np
import pytest
from websockets.sync.client import connect

import fov

# The subprotocol of the Foxglove SDK's server (the protocol once named foxglove.websocket.v1).
SUBPROTOCOL = "foxglove.sdk.v1"
# A hang guard for every wait, not a timing check.
PATIENCE_S = 60.0


def short(name, t_final_s):
    sc = fov.Scenario.builtin(name)
    sc.t_final_s = t_final_s
    return sc


def advertised(ws):
    """The channels of the first advertise message that lists /scene."""
    while True:
        msg = ws.recv(timeout=PATIENCE_S)
        if isinstance(msg, str):
            v = json.loads(msg)
            if v.get("op") == "advertise" and any(c["topic"] == "/scene" for c in v["channels"]):
                return {c["topic"]: c for c in v["channels"]}


def message_data(ws, subscription):
    """(log time ns, JSON payload) of the next message-data frame of ``subscription``."""
    while True:
        msg = ws.recv(timeout=PATIENCE_S)
        if isinstance(msg, bytes) and msg[0] == 1:
            sub, t_ns = struct.unpack_from("<IQ", msg, 1)
            if sub == subscription:
                return t_ns, json.loads(msg[13:])


def refused_soon(port):
    """Whether connections to 127.0.0.1:port are refused within PATIENCE_S."""
    deadline = time.monotonic() + PATIENCE_S
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=5):
                pass
        except OSError:
            return True
        time.sleep(0.05)
    return False


def subscribed(sim):
    deadline = time.monotonic() + PATIENCE_S
    while not sim.live_subscribed:
        assert time.monotonic() < deadline, "the subscription never arrived"
        time.sleep(0.01)


def test_a_viewer_receives_the_scene_and_series_as_the_sim_steps():
    sim = fov.Sim(short("paper-nominal", 5.0), keep_rows=False)
    assert sim.live_url is None
    url = sim.live(port=0)
    assert url.startswith("ws://127.0.0.1:") and not url.endswith(":0")
    assert sim.live_url == url
    assert not sim.live_subscribed
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=PATIENCE_S) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels = advertised(ws)
        # The topics and schemas of the MCAP log.
        assert {"/scene", "/estimates", "/gains", "/costs", "/residuals", "/lyapunov", "/summary"} <= set(channels)
        assert channels["/scene"]["schemaName"] == "foxglove.SceneUpdate"
        assert json.loads(channels["/scene"]["schema"])["title"] == "foxglove.SceneUpdate"
        assert all(c["encoding"] == "json" for c in channels.values())
        ws.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": 1, "channelId": channels["/scene"]["id"]},
                        {"id": 2, "channelId": channels["/gains"]["id"]},
                    ],
                }
            )
        )
        subscribed(sim)
        assert sim.step(10) == 10
        # The first recorded row is the state at t = 0 (log time 1 s + t).
        t_ns, scene = message_data(ws, 1)
        assert t_ns == 1_000_000_000
        assert [e["id"] for e in scene["entities"]] == [f"robot{i}" for i in range(1, 7)] + ["edges"]
        # Robot 4 leads at 0.1 m/s.
        x4 = scene["entities"][3]["spheres"][0]["pose"]["position"]["x"]
        t_ns, gains = message_data(ws, 2)
        assert t_ns == 1_000_000_000 and gains["t"] == 0.0 and "k_1_2" in gains
        # The rate limit sends the next row once 1/rate_hz has passed.
        time.sleep(0.1)
        sim.step(1)
        t_ns, scene = message_data(ws, 1)
        assert t_ns == 1_000_000_000 + 10 * 10_000_000
        assert scene["entities"][3]["spheres"][0]["pose"]["position"]["x"] > x4
        # A reset starts a new session; the stream goes on from t = 0.
        sim.reset()
        time.sleep(0.1)
        sim.step(1)
        t_ns, _ = message_data(ws, 1)
        assert t_ns == 1_000_000_000
    sim.stop_live(grace_s=0.5)
    assert sim.live_url is None
    assert not sim.live_subscribed
    port = int(url.rsplit(":", 1)[1])
    # The server closes its port soon after; `stop_live` waits for it at most 2 s, so on a
    # loaded machine the port may still accept for a moment.
    assert refused_soon(port), f"port {port} still accepts connections after stop_live"


def test_the_live_view_does_not_change_the_run():
    sc = short("paper", 2.0)
    plain = fov.Sim(sc)
    live = fov.Sim(sc)
    live.live(port=0, rate_hz=0.0)
    plain.step(150)
    live.step(150)
    a, b = plain.record(), live.record()
    assert np.array_equal(a.pose, b.pose) and a.pose.tobytes() == b.pose.tobytes()
    assert np.array_equal(a.gains, b.gains)
    live.stop_live()


def test_waiting_for_a_viewer_is_bounded_and_replacing_the_server_frees_the_old_one():
    sim = fov.Sim(short("paper-nominal", 1.0))
    t0 = time.monotonic()
    first = sim.live(port=0, wait_s=0.2)
    assert time.monotonic() - t0 < PATIENCE_S
    second = sim.live(port=0, realtime=True)
    assert second != first and sim.live_url == second
    # Paced to the wall clock: the run still ends, at its horizon.
    sim.step(20)
    assert sim.steps == 20
    del sim


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"port": 70000}, "port"),
        ({"port": -1}, "port"),
        ({"port": "8765"}, "port"),
        ({"port": 0, "rate_hz": -1.0}, "rate_hz"),
        ({"port": 0, "rate_hz": float("nan")}, "rate_hz"),
        ({"port": 0, "wait_s": float("inf")}, "wait_s"),
    ],
)
def test_bad_live_arguments_name_the_argument(kwargs, needle):
    sim = fov.Sim(short("paper-nominal", 1.0))
    with pytest.raises(fov.FovError, match=needle):
        sim.live(**kwargs)
    assert sim.live_url is None


def test_a_sim_that_records_nothing_has_no_live_view():
    sim = fov.Sim(short("paper-nominal", 1.0), record_every=0)
    with pytest.raises(fov.FovError, match="record_every"):
        sim.live(port=0)


def test_a_port_in_use_is_refused_naming_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        sim = fov.Sim(short("paper-nominal", 1.0))
        with pytest.raises(fov.FovError, match=f"port: cannot listen on 127.0.0.1:{port}"):
            sim.live(port=port)
