"""Relative sensing, camera faults and the detector from Python."""

import numpy as np
import pytest

import fov


def short(name, t_final_s, **fields):
    sc = fov.Scenario.builtin(name)
    sc.t_final_s = t_final_s
    for k, v in fields.items():
        setattr(sc, k, v)
    return sc


def test_paper_detector_alarms_from_simulate():
    run = fov.simulate(short("paper-detector", 10.0), log_every=100)
    sensor = [a for a in run.alarms if a["kind"] == "sensor"]
    assert [(a["robot"], a["isolated"]) for a in sensor] == [(3, True)]
    assert sensor[0]["t_s"] <= 5.0
    assert set(sensor[0]["residuals"]) >= {"z[2-3]", "z[3-4]"}
    assert run.summary["detector"]["false_alarms"] == 0
    assert run.summary["sensing"] == "absolute"
    # Without a detector: no alarms, and the summary says the detector is off.
    plain = fov.simulate(short("paper", 2.0), log_every=100)
    assert plain.alarms == [] and plain.summary["detector"] is None


def test_relative_sensing_edited_from_python_ignores_the_sensor_attack():
    attacked = short("paper", 20.0, sensing={"model": "relative"})
    honest = short("paper", 20.0, sensing={"model": "relative"})
    honest.faults = [f for f in honest.faults if f["target"] != "sensor"]
    a = fov.simulate(attacked, log_every=50)
    b = fov.simulate(honest, log_every=50)
    assert np.array_equal(a.pose, b.pose)
    assert a.summary["sensing"] == "relative"


def test_sim_camera_fault_is_detected_and_isolated():
    sc = short("paper-detector", 12.0)
    sc.faults = [f for f in sc.faults if f["target"] != "sensor"]  # the camera attack alone
    sim = fov.Sim(sc, record_every=50)
    sim.step(300)
    before = [a for a in sim.alarms if a["kind"] == "camera"]
    assert before == []
    sim.set_camera_fault((2, 3), [0.0, 0.4])
    sim.step(300)
    camera = [a for a in sim.alarms if a["kind"] == "camera"]
    assert len(camera) == 1, sim.alarms
    assert camera[0]["edge"] == [2, 3] and camera[0]["robot"] == 2 and camera[0]["isolated"]
    assert 3.0 < camera[0]["t_s"] <= 5.0
    assert abs(camera[0]["residual_m"][1] - 0.4) < 0.1
    # Removing it clears the standing alarm, and the record shows the events.
    sim.set_camera_fault((2, 3), [0.0, 0.0])
    sim.step(200)
    run = sim.record()
    assert [a for a in run.alarms if a["kind"] == "camera"] == camera


def test_sim_camera_fault_refuses_bad_arguments():
    sim = fov.Sim(short("paper-detector", 1.0))
    with pytest.raises(fov.FovError, match=r"edge: expected a desired edge .* found \(1, 3\)"):
        sim.set_camera_fault((1, 3), [0.1, 0.0])
    with pytest.raises(fov.FovError, match=r"edge: expected \(i, j\)"):
        sim.set_camera_fault(7, [0.1, 0.0])
    with pytest.raises(fov.FovError, match=r"offset"):
        sim.set_camera_fault((1, 2), [float("nan"), 0.0])
    with pytest.raises(fov.FovError, match=r"dropout"):
        sim.set_camera_fault((1, 2), dropout="yes")


def test_bad_detector_field_is_named():
    sc = short("paper-detector", 1.0)
    sc.detector = {"threshold": -1.0}
    with pytest.raises(fov.ScenarioError, match=r"detector\.threshold"):
        fov.simulate(sc)
