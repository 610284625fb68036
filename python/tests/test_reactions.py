"""Reactions to the detector's alarms from Python: a spoofed leaf edge of ``paper-detector`` is
kept with a ``[reaction]`` and lost without, through :func:`fov.simulate` and a stepped
:class:`fov.Sim`, and ``Run.reactions`` / ``Sim.reactions`` list what reacted."""

import pytest

import fov


def spoofed_leaf(react):
    """``paper-detector`` for 120 s with relative sensing and 1 cm noise on every measurement;
    instead of the paper's faults, robot 6's camera of robot 5 spoofed at 0.02 m/s from 10 s."""
    sc = fov.Scenario.builtin("paper-detector")
    sc.t_final_s = 120.0
    sc.sensing = {"model": "relative"}
    sc.faults = [
        {"target": "camera", "edges": [[6, 5]], "signal": "spoof", "rate_mps": 0.02, "start_s": 10.0},
        {"target": "sensor", "robots": [1, 2, 3, 4, 5, 6], "signal": "noise", "std_dev": 0.01, "seed": 11},
        {
            "target": "camera",
            "edges": [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]],
            "signal": "noise",
            "std_dev": 0.01,
            "seed": 12,
        },
    ]
    if react:
        sc.reaction = {}
    return sc


def check_one_broadcast_on_the_leaf(reactions):
    assert len(reactions) == 1, reactions
    (r,) = reactions
    assert r["kind"] == "broadcast" and r["edge"] == [6, 5] and r["robot"] == 6, r
    assert 10.0 <= r["t_start_s"] <= 14.0, r
    # The spoof never ends, so neither does the reaction.
    assert r["t_end_s"] is None, r


@pytest.fixture(scope="module")
def with_reaction():
    return fov.simulate(spoofed_leaf(True), log_every=1000)


def test_simulate_with_reaction_keeps_every_edge_and_lists_the_broadcast(with_reaction):
    run = with_reaction
    assert run.summary["edges_kept"] is True
    assert run.summary["min_side_distance_m"] > 1.0
    check_one_broadcast_on_the_leaf(run.reactions)
    assert run.reactions == run.summary["reactions"]
    assert any(a["kind"] == "camera" and a["edge"] == [6, 5] for a in run.alarms), run.alarms


def test_simulate_without_reaction_loses_an_edge_and_lists_none():
    run = fov.simulate(spoofed_leaf(False), log_every=1000)
    assert run.summary["edges_kept"] is False
    assert "reactions" not in run.summary
    assert run.reactions == []
    # The detector still raised its alarm: the reactions are what is missing.
    assert any(a["kind"] == "camera" and a["edge"] == [6, 5] for a in run.alarms), run.alarms


def test_sim_lists_the_reaction_once_it_starts_and_matches_simulate(with_reaction):
    sim = fov.Sim(spoofed_leaf(True), record_every=1000)
    sim.step(900)  # 9 s: before the spoof
    assert sim.reactions == []
    assert sim.summary["reactions"] == []
    while not sim.done:
        sim.step(1500)
    check_one_broadcast_on_the_leaf(sim.reactions)
    assert sim.summary["edges_kept"] is True
    run = sim.record()
    assert run.reactions == sim.reactions == with_reaction.reactions


def test_sim_without_reaction_has_none():
    sim = fov.Sim(spoofed_leaf(False), record_every=0)
    sim.step(2000)
    assert sim.reactions == [] and "reactions" not in sim.summary
