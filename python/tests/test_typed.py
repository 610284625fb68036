"""The typed boundary: Run, GraphReport and ObserverDesign are dataclasses; the reports keep
their mapping access (``report["theorem1"]``) and give plain dicts."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

import fov


def test_graph_report_is_typed_and_still_a_mapping():
    r = fov.check_graph(4, [(3, 4), (1, 2), (2, 3)])
    assert isinstance(r, fov.GraphReport) and dataclasses.is_dataclass(r)
    assert r.theorem1 is True and r.root == 4 and r.robots == 4 and r.spanning_tree is True
    assert r.edges == [[1, 2], [2, 3], [3, 4]]
    assert r.incidence.shape == (4, 3) and r.incidence.dtype == np.float64
    assert r["theorem1"] is r.theorem1 and r["lambda_min"] == r.lambda_min
    assert "root" in r and "nope" not in r and r.get("nope") is None
    with pytest.raises(KeyError):
        r["nope"]
    d = r.to_dict()
    assert isinstance(d, dict) and set(d) == set(r) and dict(r).keys() == d.keys()
    # The keys are exactly those of `fov check-graph --json`.
    cli = json.loads(fov._fov.check_graph(4, [(1, 2), (2, 3), (3, 4)]))
    assert set(d) == set(cli)
    assert fov.check_graph(3, [(1, 2)]).root is None


def test_observer_design_is_typed_and_still_a_mapping():
    d = fov.design_observer(1.0, gamma=2.0, r=0.1)
    assert isinstance(d, fov.ObserverDesign) and dataclasses.is_dataclass(d)
    assert d.f1.shape == (2, 2) and d.f2.shape == (2, 2) and d["f1"] is d.f1
    assert d.gamma == d["gamma"] and d.gamma <= 2.0 and d.gamma >= d.gamma_lower_bound
    assert d.closed_loop_eigs.dtype == np.complex128 and (d.closed_loop_eigs.real < 0).all()
    cli = json.loads(fov._fov.design_observer(1.0, 2.0, 0.1))
    assert set(d.to_dict()) == set(cli)
    assert d["solver_status"] == cli["solver_status"] == d.extra["solver_status"]


def test_run_is_typed_with_documented_shapes():
    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 1.0
    run = fov.simulate(sc, log_every=10)
    assert isinstance(run, fov.Run) and dataclasses.is_dataclass(run)
    assert len(run) == 11 and run.robots == 6
    assert [f.name for f in dataclasses.fields(run)] == [
        "t", "pose", "pose_estimate", "measured", "e_tilde", "gains", "cost", "active", "lyapunov", "edges", "summary",
    ]
    for name in ["pose", "pose_estimate", "measured", "e_tilde", "gains", "cost", "active", "lyapunov"]:
        assert name in fov.Run.__doc__
    assert run.active.dtype == bool and run.edges.dtype == np.int64 and run.pose.dtype == np.float64
    # The arrays own Rust's buffers through numpy: writable, no copy made on the way.
    assert run.pose.flags.writeable and run.pose.base is not None


def test_user_code_type_checks_against_the_stubs(tmp_path):
    pytest.importorskip("mypy")
    script = tmp_path / "user.py"
    script.write_text(
        "import fov\n"
        "import numpy as np\n"
        "import numpy.typing as npt\n"
        "sim = fov.Sim('paper-nominal')\n"
        "n: int = sim.step(10)\n"
        "p: npt.NDArray[np.float64] = sim.pose\n"
        "run: fov.Run = sim.record()\n"
        "ok: bool = fov.check_graph(3, [(1, 2), (2, 3)]).theorem1\n"
        "g: float = fov.design_observer(1.0).gamma\n"
        "bad: str = sim.t\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(script)], capture_output=True, text=True
    )
    # Exactly the one deliberate mistake is found.
    assert r.returncode == 1, r.stdout
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    assert len(errors) == 1 and "user.py:10" in errors[0] and '"float"' in errors[0], r.stdout
