"""The scenario's [network] section from Python: set as a dict, refused naming its field."""

import pytest

import fov


def short(name, t_final_s):
    sc = fov.Scenario.builtin(name)
    sc.t_final_s = t_final_s
    return sc


def test_network_dict_round_trips_through_the_file_form():
    sc = short("paper-detector", 0.5)
    sc.network = {"rate_hz": 20.0, "delay_s": 0.05, "jitter_s": 0.01, "loss": 0.2, "seed": 3}
    text = sc.to_toml()
    assert "[network]" in text
    again = fov.Scenario.from_toml(text)
    assert again.network == sc.network
    run = fov.simulate(sc)
    assert run.summary["steps"] == 50


@pytest.mark.parametrize(
    "field, value, expected",
    [
        ("loss", 1.0, "expected a probability in [0, 1)"),
        ("loss", -0.25, "found -0.25"),
        ("delay_s", -1.0, "expected a finite number >= 0"),
        ("jitter_s", float("nan"), "found NaN"),
        ("rate_hz", 200.0, "at most one message per step"),
        ("rate_hz", 0.0, "expected a finite number > 0"),
    ],
)
def test_bad_network_field_is_named(field, value, expected):
    sc = short("paper-detector", 0.5)
    sc.network = {field: value}
    for action in (sc.to_toml, lambda: fov.simulate(sc)):
        with pytest.raises(fov.ScenarioError) as e:
            action()
        msg = str(e.value)
        assert f"field `network.{field}`: " in msg, msg
        assert expected in msg, msg


def test_bad_reaction_field_is_named():
    sc = short("paper-detector", 0.5)
    sc.reaction = {"hold_s": -1.0}
    with pytest.raises(fov.ScenarioError, match=r"field `reaction\.hold_s`: expected a finite number > 0"):
        fov.simulate(sc)
    sc = short("paper-nominal", 0.5)
    sc.reaction = {}
    with pytest.raises(fov.ScenarioError, match=r"field `reaction`: expected a \[detector\] section"):
        fov.simulate(sc)
