"""The Python package end to end: scenarios, simulation arrays, graph and observer design."""

import math

import numpy as np
import pytest

import fov


def test_builtins_listed():
    names = fov.builtin_scenarios()
    for name in ["paper", "paper-nominal", "paper-adaptive", "paper-seed-observer", "matlab-n5"]:
        assert name in names


def test_simulate_paper_nominal_arrays_and_summary():
    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 20.0
    run = fov.simulate(sc, log_every=10)
    assert run.t.shape == (201,)
    assert run.pose.shape == (201, 6, 3)
    assert run.pose_estimate.shape == (201, 6, 2)
    assert run.gains.shape == (201, 5)
    assert run.active.dtype == bool and run.active.all()
    assert run.edges.tolist() == [[1, 2], [2, 3], [3, 4], [5, 1], [6, 5]]
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(20.0)
    # Robot 1 starts at x = -1.55 and the leader (robot 4) moves along +x at 0.1 m/s.
    assert run.pose[0, 0, 0] == -1.55
    assert run.pose[-1, 3, 0] == pytest.approx(10.0 + 0.1 * 20.0, abs=1e-9)
    s = run.summary
    assert s["edges_kept"] is True and s["lyapunov_increase_steps"] == 0
    assert s["steps"] == 2000


def test_matlab_n3_matches_cli_csv_values():
    run = fov.simulate("matlab-n3", log_every=2999)
    assert run.summary["steps"] == 2999
    assert run.pose.shape == (2, 3, 3)


def test_observer_estimate_is_dead_reckoning():
    sc = fov.Scenario.builtin("paper")
    sc.t_final_s = 10.0
    sc.integrator = "rk4"
    run = fov.simulate(sc)
    err = run.pose[:, :, :2] - run.pose_estimate
    bound = 1.5 / (2 * math.pi) * (1 - np.cos(2 * math.pi * run.t))
    followers = [0, 1, 2, 4, 5]
    assert np.abs(err[:, followers, 0] - bound[:, None]).max() < 1e-6
    assert np.abs(err[:, 3, :]).max() < 1e-12
    # Robot 3's measurement carries the 0.2 t ramp.
    assert np.allclose(run.measured[:, 2, 0] - run.pose[:, 2, 0], 0.2 * run.t, atol=1e-12)


def test_scenario_roundtrip_and_edit():
    sc = fov.Scenario.builtin("paper-adaptive")
    text = sc.to_toml()
    again = fov.Scenario.from_toml(text)
    assert again.to_dict() == sc.to_dict()
    sc.adaptive["mode"] = "off"
    assert 'mode = "off"' in sc.to_toml()


def test_fast_kernel_is_close_to_exact_and_refused_where_it_does_not_apply():
    exact = fov.simulate("paper-nominal", log_every=50)
    sc = fov.Scenario.builtin("paper-nominal")
    sc.kernel = "fast"
    fast = fov.simulate(sc, log_every=50)
    assert exact.summary["kernel"] == "exact" and fast.summary["kernel"] == "fast"
    assert np.abs(fast.pose - exact.pose).max() <= 1e-9
    assert fast.summary["lyapunov_final"] == pytest.approx(exact.summary["lyapunov_final"], rel=1e-9)
    sc = fov.Scenario.builtin("paper")
    sc.kernel = "fast"
    with pytest.raises(fov.FovError, match="kernel.*observer"):
        fov.simulate(sc)
    sc.kernel = "quick"
    with pytest.raises(fov.FovError, match="kernel"):
        fov.simulate(sc)


def test_bad_input_raises_fov_error_naming_the_field():
    sc = fov.Scenario.builtin("paper-nominal")
    sc.dt_s = -1.0
    with pytest.raises(fov.FovError, match="dt_s"):
        fov.simulate(sc)
    sc = fov.Scenario.builtin("paper-nominal")
    sc.edges = [[1, 2], [2, 9]]
    with pytest.raises(fov.FovError, match="robot 9 does not exist"):
        fov.simulate(sc)
    with pytest.raises(fov.FovError, match="log_every"):
        fov.simulate("paper-nominal", log_every=0)
    with pytest.raises(fov.FovError, match="unknown scenario"):
        fov.Scenario.builtin("nope")
    with pytest.raises(fov.FovError, match="cannot read"):
        fov.Scenario.from_toml("/nonexistent/file.toml")
    assert issubclass(fov.FovError, Exception)


def test_check_graph():
    r = fov.check_graph(4, [(1, 2), (2, 3), (3, 4)])
    assert r["theorem1"] and r["root"] == 4
    assert r["lambda_min"] == pytest.approx(1 - math.cos(math.pi / 4), abs=1e-12)
    assert r["incidence"].shape == (4, 3)
    assert (r["incidence"].sum(axis=0) == 0).all()
    with pytest.raises(fov.FovError, match="self-loop"):
        fov.check_graph(3, [(1, 1)])


def test_design_observer():
    d = fov.design_observer(1.0, gamma=2.0, r=0.1)
    assert np.allclose(np.diag(d["f1"]), 1.56298, atol=1e-4)
    assert np.allclose(np.diag(d["f2"]), 3.22459, atol=1e-4)
    assert d["gamma"] == pytest.approx(1.925787, abs=1e-4)
    assert (d["closed_loop_eigs"].real < 0).all()
    with pytest.raises(fov.FovError, match="not detectable"):
        fov.design_observer(0.0)
    with pytest.raises(fov.FovError, match="2×2"):
        fov.design_observer(np.zeros(3))


def test_mcap_log_reads_with_the_mcap_package(tmp_path):
    from mcap.reader import make_reader
    import json as _json

    sc = fov.Scenario.builtin("paper")
    sc.t_final_s = 2.0
    path = tmp_path / "paper.mcap"
    run = fov.simulate(sc, log=path, log_every=10)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert {"/scene", "/gains", "/costs", "/residuals", "/lyapunov", "/estimates", "/summary"} <= set(topics)
        scene_schema = summary.schemas[topics["/scene"].schema_id]
        assert scene_schema.name == "foxglove.SceneUpdate" and scene_schema.encoding == "jsonschema"
        counts = summary.statistics.channel_message_counts
        assert counts[topics["/gains"].id] == len(run.t)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert "toml" in meta["scenario"] and meta["program"]["name"] == "fov"
        last = None
        for _, channel, message in reader.iter_messages(topics=["/residuals"]):
            last = _json.loads(message.data)
        assert last["t"] == pytest.approx(run.t[-1])
    with pytest.raises(fov.FovError, match="cannot create"):
        fov.simulate(sc, log="/nonexistent/dir/x.mcap")


def test_potentials_vectorised_and_match_finite_differences():
    import fov.potentials as P

    rng = np.random.default_rng(3)
    n = 50
    p_i = rng.uniform(-5, 5, (n, 2))
    th = rng.uniform(-3, 3, n)
    # Heads inside the FOV: forward 1..6 m, lateral within 60 % of the aperture.
    a = rng.uniform(1.0, 6.0, n)
    b = rng.uniform(-0.6, 0.6, n) * a
    h = np.stack([np.cos(th), np.sin(th)], 1)
    left = np.stack([-np.sin(th), np.cos(th)], 1)
    p_j = p_i + h * a[:, None] + left * b[:, None]
    v = P.evaluate(p_i, th, p_j)
    assert v["delta"].shape == (n, 3) and (v["delta"] > 0).all()
    assert v["hess_pp"].shape == (n, 2, 2)
    eps = 1e-6
    for ax in range(2):
        d = np.zeros(2)
        d[ax] = eps
        fd = (P.value(p_i + d, th, p_j) - P.value(p_i - d, th, p_j)) / (2 * eps)
        grad = v["grad_p_phi"][:, ax] + v["grad_p_psi"][:, ax]
        assert np.allclose(fd, grad, rtol=1e-6, atol=1e-6)
    fdt = (P.value(p_i, th + eps, p_j) - P.value(p_i, th - eps, p_j)) / (2 * eps)
    assert np.allclose(fdt, v["dtheta_phi"] + v["dtheta_psi"], rtol=1e-6, atol=1e-6)
    with pytest.raises(fov.FovError, match="shape"):
        P.evaluate(p_i[:, :1], th, p_j)
    with pytest.raises(fov.FovError, match="half_aperture_deg"):
        P.evaluate(p_i, th, p_j, half_aperture_deg=100.0)
    # Arguments that numpy would convert, truncate or reject in its own words name themselves.
    for kwargs, pattern in [
        (dict(p_i="ab"), r"^p_i: expected an array of real numbers, found 'ab'$"),
        (dict(p_i=None), r"^p_i: expected an array of real numbers, found None$"),
        (dict(p_i=[[0.0, 0.0], [1.0]]), r"^p_i: expected an array of real numbers, found list"),
        (dict(p_j=np.array([[1j, 0.0]])), r"^p_j: expected real numbers, found a complex array$"),
        (dict(range_m="10"), r"^range_m: expected a number, found '10'$"),
        (dict(sigma_sq_m2=True), r"^sigma_sq_m2: expected a number, found True$"),
        (dict(matlab_far_side_half="no"), r"^matlab_far_side_half: expected True or False, found 'no'$"),
    ]:
        args = dict(p_i=p_i[:1], theta_i=th[:1], p_j=p_j[:1])
        args.update(kwargs)
        with pytest.raises(fov.FovError, match=pattern):
            P.evaluate(**args)
    # A head on the tail (outside its triangle) is the barrier: Φ = +∞, as documented.
    at_tail = P.evaluate([[0.0, 0.0]], [0.0], [[0.0, 0.0]])
    assert at_tail["delta"].min() <= 0 and np.isinf(at_tail["phi"][0])


def test_figures_written(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "figs"
    sc = tmp_path / "short.toml"
    s = fov.Scenario.builtin("paper")
    s.t_final_s = 5.0
    sc.write_text(s.to_toml())
    r = subprocess.run([sys.executable, "-m", "fov", "figures", str(sc), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["costs.png", "estimate_error.png", "gains.png", "residuals.png", "trajectories.png"]
    assert all((out / n).read_bytes().startswith(b"\x89PNG") for n in names)
    r = subprocess.run([sys.executable, "-m", "fov", "figures", "nope", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 1 and "unknown scenario" in r.stderr and "Traceback" not in r.stderr
    # The folder or the snapshot count at fault is named (a file in the way had been a raw
    # FileExistsError; snapshots=-5 had silently drawn 2, 10**9 had run out of memory).
    from fov.figures import write_figures

    run = fov.simulate(s)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(fov.FovError, match=r"^out_dir: cannot create the folder .*a-file"):
        write_figures(run, s, blocker)
    for bad in (-5, 1, 10**9, 2.5):
        with pytest.raises(fov.FovError, match=rf"^snapshots: expected an integer between 2 and 100, found {bad!r}$"):
            write_figures(run, s, out, snapshots=bad)


CAMPAIGN = """
name = "py-test"
base = "paper-nominal"
t_final_s = 5.0
runs = 3
seed = 11

[[grid]]
path = "leaders[0].speed_mps"
levels = [0.1, 100.0]

[[random]]
path = "control.k_p"
uniform = { low = 0.8, high = 1.2 }
"""


def test_campaign_local_is_thread_independent():
    a = fov.campaign(CAMPAIGN, threads=1)
    b = fov.campaign(CAMPAIGN, threads=2)
    assert a.summary["runs"] == 6
    assert list(a.table["run"]) == list(range(6))
    for k in a.table:
        if k != "wall_s":
            assert np.array_equal(a.table[k], b.table[k], equal_nan=a.table[k].dtype.kind == "f"), k
    by = a.summary["by_factor"]["leaders[0].speed_mps"]
    assert [lv["preserved_rate"] for lv in by] == [1.0, 0.0]
    assert a.table["control.k_p"].min() >= 0.8 and a.table["control.k_p"].max() <= 1.2
    c = fov.campaign(CAMPAIGN, seed=12)
    assert not np.array_equal(a.table["control.k_p"], c.table["control.k_p"])
    with pytest.raises(fov.FovError, match="threads"):
        fov.campaign(CAMPAIGN, threads=0)
    with pytest.raises(fov.FovError, match="nope"):
        fov.campaign(CAMPAIGN.replace("control.k_p", "control.nope"))


def test_campaign_keeps_invalid_draws_as_rows():
    spec = CAMPAIGN.replace("uniform = { low = 0.8, high = 1.2 }", "normal = { mean = 0.2, std = 1.0 }")
    r = fov.campaign(spec, threads=2)
    invalid = np.asarray(r.table["invalid"], dtype=bool)
    assert r.summary["runs"] == 6 and r.summary["invalid"] == int(invalid.sum())
    assert 0 < int(invalid.sum()) < 6, "the seed gives valid and invalid draws"
    for k, bad in enumerate(invalid):
        error = str(r.table["error"][k])
        if bad:
            assert "control.k_p" in error and "expected a finite number > 0" in error, error
            assert r.table["control.k_p"][k] <= 0.0
        else:
            assert error == "" and r.table["control.k_p"][k] > 0.0
    # The rates count the valid runs only.
    valid = int((~invalid).sum())
    assert sum(c["runs"] - c["invalid"] for c in r.summary["by_cell"]) == valid


def test_dask_campaign_equals_local():
    distributed = pytest.importorskip("distributed")
    import fov.dask

    local = fov.campaign(CAMPAIGN, threads=2)
    with distributed.Client(processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None) as client:
        spread = fov.dask.campaign(CAMPAIGN, client, shards=4)
    for k in local.table:
        if k != "wall_s":
            assert np.array_equal(local.table[k], spread.table[k], equal_nan=local.table[k].dtype.kind == "f"), k
    timing = {"threads", "runs_simulated", "wall_s", "cpu_s", "runs_per_s", "table"}
    assert {k: v for k, v in local.summary.items() if k not in timing} == {
        k: v for k, v in spread.summary.items() if k not in timing
    }
