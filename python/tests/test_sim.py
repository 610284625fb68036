"""fov.Sim: the same step as fov.simulate, stepped from Python."""

import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import fov

SERIES = ["t", "pose", "pose_estimate", "measured", "e_tilde", "gains", "cost", "active", "lyapunov", "edges"]


def short(name, t_final_s):
    sc = fov.Scenario.builtin(name)
    sc.t_final_s = t_final_s
    return sc


def assert_same_run(a, b):
    for key in SERIES:
        x, y = getattr(a, key), getattr(b, key)
        assert x.dtype == y.dtype and x.shape == y.shape, key
        assert np.array_equal(x, y), key
        # Bit for bit, not only numerically equal.
        assert x.tobytes() == y.tobytes(), key
    sa = {k: v for k, v in a.summary.items() if k != "wall_s"}
    sb = {k: v for k, v in b.summary.items() if k != "wall_s"}
    assert sa == sb


@pytest.mark.parametrize("name,every", [("paper", 1), ("paper", 7), ("paper-adaptive", 3), ("matlab-n5", 5)])
def test_sim_stepped_in_chunks_is_bit_identical_to_simulate(name, every):
    sc = short(name, 3.0)
    expected = fov.simulate(sc, log_every=every)
    sim = fov.Sim(sc, record_every=every)
    taken = 0
    for n in [1, 2, 5, 13, 0, 64, 10**6]:
        taken += sim.step(n)
    assert taken == expected.summary["steps"] and sim.done
    assert sim.step(5) == 0  # at the horizon
    assert_same_run(sim.record(), expected)


def test_sim_state_is_the_recorded_row_of_the_same_step():
    sc = short("paper", 2.0)
    run = fov.simulate(sc)
    sim = fov.Sim(sc)
    for k in [0, 1, 57, 150]:
        sim.step(k - sim.steps)
        assert sim.t == run.t[k] and sim.steps == k
        assert np.array_equal(sim.pose, run.pose[k])
        assert np.array_equal(sim.pose_estimate, run.pose_estimate[k])
        assert np.array_equal(sim.measured, run.measured[k])
        assert np.array_equal(sim.e_tilde, run.e_tilde[k])
        assert np.array_equal(sim.gains, run.gains[k])
        assert np.array_equal(sim.cost, run.cost[k])
        assert np.array_equal(sim.acting, run.active[k])
        assert sim.monitor["v"] == run.lyapunov[k]
    assert sim.pose.shape == (6, 3) and sim.pose_estimate.shape == (6, 2) and sim.gains.shape == (5,)
    assert sim.acting.dtype == bool and sim.inside.dtype == bool and sim.triangles.shape == (6, 3, 2)
    assert sim.edges.tolist() == run.edges.tolist() and sim.leaders == [4]
    # The triangle's apex is the robot.
    assert np.array_equal(sim.triangles[:, 0], sim.pose[:, :2])


def test_record_mid_run_leaves_the_run_going_on():
    sc = short("paper", 2.0)
    sim = fov.Sim(sc)
    sim.step(77)
    partial = sim.record()
    assert len(partial) == 78 and partial.t[-1] == sim.t
    assert partial.summary["steps"] == 77
    sim.step(10**6)
    assert_same_run(sim.record(), fov.simulate(sc))


def test_leader_input_drives_the_leader_exactly():
    sim = fov.Sim(short("paper-nominal", 10.0))
    start = sim.pose[3].copy()
    v = np.array([0.3, -0.2, 0.05])
    sim.set_leader_input(4, v)
    assert sim.step(200) == 200
    # The leader's own motion is its exogenous input (no feed-forward in this scenario).
    assert np.allclose(sim.pose[3], start + 200 * sim.dt * v, atol=1e-12)
    sim.set_leader_input(4, (0.0, 0.0, 0.0))
    before = sim.pose[3].copy()
    sim.step(50)
    assert np.array_equal(sim.pose[3], before)
    # The recorded run shows the commanded motion too.
    run = sim.record()
    assert np.allclose(run.pose[200, 3], start + 200 * sim.dt * v, atol=1e-12)
    # reset brings back the scenario's own (unicycle) leader.
    sim.reset()
    assert sim.t == 0.0 and np.array_equal(sim.pose[3], start)
    sim.step(100)
    assert sim.pose[3, 0] == pytest.approx(start[0] + 0.1 * 1.0, abs=1e-12)


def test_leader_input_refuses_followers_and_bad_velocities():
    sim = fov.Sim(short("paper-nominal", 1.0))
    with pytest.raises(fov.FovError, match=r"^robot: expected a leader's robot number \(leaders: 4; robots 1 to 6\), found 2$"):
        sim.set_leader_input(2, [0.1, 0, 0])
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found 7$"):
        sim.set_leader_input(7, [0.1, 0, 0])
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found 0$"):
        sim.set_leader_input(0, [0.1, 0, 0])
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found 4\.0$"):
        sim.set_leader_input(4.0, [0.1, 0, 0])
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found True$"):
        sim.set_leader_input(True, [0.1, 0, 0])
    with pytest.raises(fov.FovError, match=r"^velocity: expected \[vx, vy, yaw_rate\]"):
        sim.set_leader_input(4, [0.1, 0])
    with pytest.raises(fov.FovError, match=r"^velocity\[1\]: expected a finite number, found nan$"):
        sim.set_leader_input(4, [0.1, float("nan"), 0])
    with pytest.raises(fov.FovError, match=r"^velocity\[2\]: expected a finite number, found 'x'$"):
        sim.set_leader_input(4, [0.1, 0, "x"])
    with pytest.raises(fov.FovError, match=r"^n: expected an integer >= 0, found -1$"):
        sim.step(-1)
    # Nothing changed.
    assert sim.t == 0.0


def test_the_native_layer_checks_the_arguments_itself():
    # fov.Sim hands its arguments over as given: the extension converts and names them.
    sim = fov.Sim(short("paper-nominal", 1.0))
    with pytest.raises(fov.FovError, match=r"^velocity\[0\]: expected a finite number, found inf$"):
        sim._native.set_leader_input(4, [float("inf"), 0.0, 0.0])
    with pytest.raises(fov.FovError, match=r"^velocity\[0\]: expected a finite number, found 1j$"):
        sim._native.set_leader_input(4, [1j, 0.0, 0.0])
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found 0$"):
        sim._native.set_leader_input(0, [0.0, 0.0, 0.0])
    with pytest.raises(fov.FovError, match=r"^n: expected an integer >= 0, found 2\.5$"):
        sim._native.advance(2.5)
    sim.set_leader_input(np.int64(4), np.array([0.1, 0.0, 0.0], dtype=np.float32))
    assert sim.step(np.uint8(3)) == 3


def test_an_actuator_fault_adds_to_the_velocity_and_a_sensor_fault_to_the_measurement():
    sim = fov.Sim(short("paper-nominal", 10.0))
    sim.set_leader_input(4, [0.1, 0.0, 0.0])
    start = sim.pose[3].copy()
    sim.set_fault(4, [0.05, 0.2])
    sim.step(100)
    assert np.allclose(sim.pose[3, :2], start[:2] + 1.0 * np.array([0.15, 0.2]), atol=1e-12)
    sim.set_fault(4, [0.0, 0.0])
    sim.set_fault(2, [0.5, -0.25], target="sensor")
    assert np.allclose(sim.measured[1] - sim.pose[1, :2], [0.5, -0.25], atol=1e-12)
    p = sim.pose[3].copy()
    sim.step(100)  # the actuator fault was removed
    assert np.allclose(sim.pose[3, :2], p[:2] + [0.1, 0.0], atol=1e-12)
    with pytest.raises(fov.FovError, match=r'^target: expected "actuator" or "sensor", found \'x\'$'):
        sim.set_fault(2, [0.1, 0.1], target="x")
    with pytest.raises(fov.FovError, match=r"^offset\[0\]: expected a finite number, found inf$"):
        sim.set_fault(2, [float("inf"), 0.1])
    sim.reset()
    assert np.array_equal(sim.measured, sim.pose[:, :2])


def test_the_gil_is_released_while_stepping():
    sc = short("paper", 2000.0)  # 200 000 steps: a fraction of a second in a release build
    sim = fov.Sim(sc, record_every=0)
    worker = threading.Thread(target=sim.step, args=(10**6,))
    ticks = 0
    start = time.perf_counter()
    worker.start()
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    assert sim.done and sim.steps == 200_000
    # The main thread kept running Python while the whole run was stepped (with the GIL held
    # it would not have ticked at all before the step returned).
    assert ticks > 10 and ticks > 0.2 * elapsed / 0.001


LONG_SIM = textwrap.dedent(
    """
    import time
    import fov

    sc = fov.Scenario.builtin("paper")
    sc.t_final_s = 1.0e6
    sim = fov.Sim(sc, record_every=0)
    print("started", flush=True)
    try:
        sim.step(10**9)
    except KeyboardInterrupt:
        print("interrupted", time.monotonic(), sim.steps, flush=True)
        k = sim.steps
        print("again", sim.step(10), sim.steps - k, sim.stopped, flush=True)
    """
)


def test_ctrl_c_interrupts_a_long_step_and_the_sim_goes_on():
    # As in test_robustness: the child gets SIGINT's default disposition even when this runs
    # in a background job that ignores it (Python then installs its handler).
    proc = subprocess.Popen(
        [sys.executable, "-c", LONG_SIM],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.0)
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        line = proc.stdout.readline().split()
        assert line and line[0] == "interrupted", proc.stderr.read()
        assert float(line[1]) - sent < 1.0 and int(line[2]) > 0
        # Read through the same buffered pipe (communicate() reads the raw descriptor and would
        # miss a line already buffered by readline).
        again = proc.stdout.readline().split()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert again == ["again", "10", "10", "None"], err
    assert proc.returncode == 0, err


def test_sim_takes_what_simulate_takes_and_names_bad_arguments(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(short("paper-nominal", 0.5).to_toml())
    for source in ["paper-nominal", path, str(path), fov.Scenario.builtin("paper-nominal")]:
        assert fov.Sim(source, record_every=0).robots == 6
    with pytest.raises(fov.FovError, match=r"^record_every: expected an integer >= 0, found -1$"):
        fov.Sim("paper-nominal", record_every=-1)
    sc = fov.Scenario.builtin("paper-nominal")
    sc.dt_s = -1.0
    with pytest.raises(fov.ScenarioError, match="dt_s"):
        fov.Sim(sc)


def test_without_recording_record_has_the_summary_and_no_rows():
    sim = fov.Sim(short("paper-nominal", 5.0), record_every=0)
    sim.step(10**6)
    run = sim.record()
    assert len(run) == 0 and run.summary["steps"] == 500
