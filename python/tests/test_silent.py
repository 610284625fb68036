"""Nothing is accepted silently: an input without effect raises or warns, naming what is missing."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import fov


def short(name: str, t_final_s: float) -> fov.Scenario:
    sc = fov.Scenario.builtin(name)
    sc.t_final_s = t_final_s
    return sc


def quiet_sim(sc: fov.Scenario) -> fov.Sim:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fov.FovWarning)
        return fov.Sim(sc)


def test_camera_fault_without_a_reader_is_refused_and_with_one_it_acts() -> None:
    absolute = quiet_sim(short("paper-nominal", 2.0))
    with pytest.raises(fov.FovError, match=r"^Sim\.set_camera_fault: nothing reads robot 1's camera.*relative.*\[detector\]"):
        absolute.set_camera_fault((1, 2), (0.5, 0.0))
    # Relative sensing reads the camera: the same call is accepted and moves robot 1.
    relative, clean = quiet_sim(short("paper-relative", 2.0)), quiet_sim(short("paper-relative", 2.0))
    relative.set_camera_fault((1, 2), (0.5, 0.0))
    relative.step(100)
    clean.step(100)
    assert np.abs(relative.pose[0] - clean.pose[0]).max() > 1e-3
    # A detector reads the camera in absolute sensing: accepted too.
    quiet_sim(short("paper-detector", 2.0)).set_camera_fault((1, 2), (0.5, 0.0))


def test_sensor_fault_the_relative_law_cannot_read_warns_and_indeed_changes_only_the_measurement() -> None:
    attacked, clean = quiet_sim(short("paper-relative", 2.0)), quiet_sim(short("paper-relative", 2.0))
    with pytest.warns(fov.FovWarning, match=r"^Sim\.set_fault: a sensor fault on robot 3 changes only its measured position"):
        attacked.set_fault(3, [0.5, 0.0], target="sensor")
    attacked.step(100)
    clean.step(100)
    # What the warning says: the closed loop is bit for bit the same, the measurement is not.
    np.testing.assert_array_equal(attacked.pose, clean.pose)
    np.testing.assert_array_equal(attacked.gains, clean.gains)
    assert abs(attacked.measured[2, 0] - clean.measured[2, 0] - 0.5) < 1e-12


def test_sensor_fault_in_absolute_sensing_acts_without_a_warning() -> None:
    attacked, clean = quiet_sim(short("paper-nominal", 2.0)), quiet_sim(short("paper-nominal", 2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", fov.FovWarning)
        attacked.set_fault(3, [0.5, 0.0], target="sensor")
        attacked.set_fault(3, [0.0, 0.0], target="sensor")  # removal: nothing to say
        attacked.set_fault(3, [0.5, 0.0], target="sensor")
    attacked.step(100)
    clean.step(100)
    assert np.abs(attacked.pose - clean.pose).max() > 1e-3


@pytest.mark.parametrize(
    "call",
    [
        lambda s: s.set_fault(1, [0.1, 0.0]),
        lambda s: s.set_camera_fault((1, 2), (0.1, 0.0)),
        lambda s: s.set_leader_input(4, [0.1, 0.0, 0.0]),
    ],
    ids=["set_fault", "set_camera_fault", "set_leader_input"],
)
def test_setters_are_refused_when_no_step_is_left_and_work_after_reset(call) -> None:  # type: ignore[no-untyped-def]
    sim = quiet_sim(short("paper-relative", 0.05))
    sim.step(10)
    assert sim.done
    with pytest.raises(fov.FovError, match=r"at its horizon, t = 0\.05 s, so no step is left.*reset\(\)"):
        call(sim)
    sim.reset()
    call(sim)
    assert sim.step(5) == 5


def test_scenario_parts_that_cannot_act_warn_from_simulate_and_sim_with_the_cli_text() -> None:
    sc = short("paper-nominal", 1.0)
    with pytest.warns(fov.FovWarning) as caught:
        run = fov.simulate(sc)
    texts = [str(w.message) for w in caught]
    expected = [f"paper-nominal: {w['text']}" for w in run.summary["warnings"]]
    assert expected and texts == expected
    assert "leaders[0].turns[0] starts at t = 60 s, at or after the run's end at 1 s: it never acts" in texts[0]
    with pytest.warns(fov.FovWarning) as caught_sim:
        fov.Sim(sc)
    assert [str(w.message) for w in caught_sim] == expected
    # The full-length built-in has nothing to say.
    with warnings.catch_warnings():
        warnings.simplefilter("error", fov.FovWarning)
        fov.Sim("paper-nominal")


def test_record_without_kept_rows_warns() -> None:
    sim = quiet_sim(short("paper-nominal", 1.0))
    sim.step(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", fov.FovWarning)
        assert sim.record().t.shape == (4,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fov.FovWarning)
        lean = fov.Sim(short("paper-nominal", 1.0), record_every=0)
    lean.step(3)
    with pytest.warns(fov.FovWarning, match=r"^Sim\.record: this Sim keeps no rows \(record_every=0\)"):
        assert lean.record().t.shape == (0,)


CAMPAIGN = """
name = "warned"
base = "paper-nominal"
t_final_s = 0.5
runs = 1
seed = 1

[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 0.2]
"""


def test_campaign_cells_warnings_are_said_once_each() -> None:
    with pytest.warns(fov.FovWarning) as caught:
        result = fov.campaign(CAMPAIGN, threads=1)
    texts = [str(w.message) for w in caught]
    cells = result.summary["by_cell"]
    distinct = {w["text"] for c in cells for w in c["warnings"]}
    assert len(distinct) == 2 and len(texts) == 2
    assert all(t.startswith("warned") or "turns[" in t for t in texts)


gymnasium = pytest.importorskip("gymnasium")


def test_attack_env_refuses_sensor_attacks_nothing_reads_and_render_without_a_mode_warns() -> None:
    import fov.gym

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fov.FovWarning)
        with pytest.raises(fov.FovError, match=r"^target: 'sensor' attacks reach nothing here: a sensor fault"):
            fov.gym.FovAttackEnv("paper-relative", target="sensor")
    with warnings.catch_warnings():
        warnings.simplefilter("error", fov.FovWarning)
        env = fov.gym.FovAttackEnv("paper-nominal", target="sensor")
    env.reset(seed=1)
    with pytest.warns(fov.FovWarning, match=r"^render: this environment was made with render_mode=None"):
        assert env.render() is None
