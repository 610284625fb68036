"""Bad input and interruptions: every failure is a fov.FovError subclass that names the file, the
Python argument or the scenario field; Ctrl-C stops a long run; no Rust panic reaches Python."""

import copy
import math
import os
import pickle
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import fov
from fov import _fov


def test_exception_hierarchy():
    for cls in (fov.ScenarioError, fov.GraphError, fov.DesignError, fov.RunStopped):
        assert issubclass(cls, fov.FovError) and cls.__module__ == "fov"
        # Exceptions cross process boundaries (dask workers) by pickling.
        again = pickle.loads(pickle.dumps(cls("message")))
        assert type(again) is cls and str(again) == "message"
    for cls in (fov.ScenarioError, fov.GraphError, fov.DesignError):
        assert issubclass(cls, ValueError)
    assert not issubclass(fov.RunStopped, ValueError)
    assert issubclass(fov.FovError, Exception) and not issubclass(fov.FovError, ValueError)
    assert fov.RunStopped("x").run is None


# --- scenario files and text ---------------------------------------------------------------


def test_binary_scenario_file_is_a_scenario_error_naming_the_file(tmp_path):
    path = tmp_path / "image.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(fov.ScenarioError) as e:
        fov.Scenario.from_toml(path)
    assert str(e.value) == f"{path}: cannot read the scenario file: not UTF-8 text (byte 0x89 at offset 0)"
    # A file that is not named .toml but exists is read as a path too.
    other = tmp_path / "data.bin"
    other.write_bytes(b"name = 'x'\xff\xfe")
    with pytest.raises(fov.ScenarioError, match=r"data\.bin: cannot read the scenario file: not UTF-8 text \(byte 0xff at offset 10\)"):
        fov.simulate(str(other))


def test_scenario_bytes_are_decoded_or_refused():
    text = fov.Scenario.builtin("paper-nominal").to_toml()
    assert fov.Scenario.from_toml(text.encode()).to_dict() == fov.Scenario.from_toml(text).to_dict()
    with pytest.raises(fov.ScenarioError, match=r"^<bytes>: cannot read the scenario: not UTF-8 text \(byte 0xe9 at offset 8\)$"):
        fov.Scenario.from_toml(b'name = "\xe9t\xe9"\n')
    # A str holding undecodable bytes (surrogateescape) cannot become UTF-8 for the parser.
    with pytest.raises(fov.ScenarioError, match="<string>: not UTF-8 text"):
        fov.Scenario.from_toml(b'name = "\xe9"\n'.decode("utf-8", "surrogateescape"))


def _edited(name, path, value):
    """The built-in `name` with the field at `path` (e.g. `robots[2].position_m[0]`) set."""
    sc = fov.Scenario.builtin(name)
    node = sc._data
    tokens = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    for t in tokens[:-1]:
        node = node[int(t[1:-1])] if t.startswith("[") else node[t]
    last = tokens[-1]
    node[int(last[1:-1]) if last.startswith("[") else last] = value
    return sc


@pytest.mark.parametrize(
    "path, value, expected",
    [
        ("t_final_s", math.nan, "a finite number > 0, found NaN"),
        ("faults[0].slope_per_s", math.nan, "a finite number, found NaN"),
        ("faults[1].amplitude", math.nan, "a finite number, found NaN"),
        ("faults[1].amplitude", math.inf, "a finite number, found inf"),
        ("robots[2].position_m[0]", math.nan, "a finite number, found NaN"),
        ("robots[2].position_m[1]", -math.inf, "a finite number, found -inf"),
        ("robots[0].heading_rad", math.nan, "a finite number, found NaN"),
        ("control.k_p", math.nan, "a finite number > 0, found NaN"),
        ("fov.range_m", math.nan, None),
        ("dt_s", math.inf, None),
    ],
)
def test_non_finite_edits_name_the_scenario_field(path, value, expected):
    sc = _edited("paper", path, value)
    for action in (sc.to_toml, lambda: fov.simulate(sc)):
        with pytest.raises(fov.ScenarioError) as e:
            action()
        msg = str(e.value)
        assert msg.startswith(f"paper: field `{path}`: expected "), msg
        if expected:
            assert msg.endswith(expected), msg
        assert "line 1 column" not in msg


def test_every_numeric_field_set_to_nan_is_refused_naming_it():
    def leaves(node, path=""):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from leaves(v, f"{path}.{k}" if path else k)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from leaves(v, f"{path}[{i}]")
        elif isinstance(node, float):
            yield path

    for name in ("paper", "paper-seed-observer", "adaptive-diamond"):
        paths = list(leaves(fov.Scenario.builtin(name)._data))
        assert len(paths) > 15
        for path in paths:
            with pytest.raises(fov.ScenarioError, match=re.escape(f"{name}: field `{path}`: expected")):
                _edited(name, path, math.nan).to_toml()


def test_nan_in_a_toml_file_names_the_field():
    text = re.sub(r"(?m)^t_final_s = .*$", "t_final_s = nan", fov.Scenario.builtin("paper").to_toml())
    assert "\nt_final_s = nan\n" in text
    with pytest.raises(fov.ScenarioError, match=r"^inline: field `t_final_s`: expected a finite number > 0, found NaN$"):
        fov.Scenario.from_toml(text, origin="inline")


def test_wrong_types_name_the_field_and_numpy_values_are_accepted():
    with pytest.raises(fov.ScenarioError, match=r"^paper: field `robots\[1\]\.position_m\[0\]`: expected a number, found \"a\"$"):
        _edited("paper", "robots[1].position_m", ["a", 1.0]).to_toml()
    with pytest.raises(fov.ScenarioError, match=r"field `robots\[1\]\.position_m`: invalid length 1"):
        _edited("paper", "robots[1].position_m", [1.0]).to_toml()
    with pytest.raises(fov.ScenarioError, match=r"field `fov\.foo`: unknown field `foo`"):
        _edited("paper", "fov.foo", 1.0).to_toml()
    with pytest.raises(fov.ScenarioError, match=r"field `edges\[0\]\[0\]`: expected an integer between"):
        _edited("paper", "edges[0][0]", 2**70).to_toml()
    with pytest.raises(fov.ScenarioError, match=r"field `dt_s`: expected a number, a string, a bool, a list or a dict"):
        _edited("paper", "dt_s", object()).to_toml()
    # A list or dict that contains itself, or absurd nesting, is refused (it had crashed the
    # interpreter with a stack overflow).
    cyclic: dict[str, object] = {}
    cyclic["a"] = cyclic
    deep: object = 1.0
    for _ in range(20_000):
        deep = [deep]
    for value in (cyclic, deep):
        with pytest.raises(fov.ScenarioError, match=r"field `fov(\.a|\[0\])+`: expected at most 32 levels of nested lists and dicts"):
            _edited("paper", "fov", value).to_toml()
    sc = _edited("paper-nominal", "robots[2].position_m", np.array([1.25, -0.5]))
    sc.t_final_s = np.float32(2.0)
    sc.edges = np.array(sc.edges)
    back = fov.Scenario.from_toml(sc.to_toml())
    assert back.robots[2]["position_m"] == [1.25, -0.5] and back.t_final_s == 2.0
    assert back.edges == [list(e) for e in sc.edges]


# --- check_graph -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "n, found",
    [(-1, "found -1"), (0, "found 0"), (3.0, "found 3.0"), (True, "found True"), ("3", "found '3'"), (None, "found None")],
)
def test_check_graph_refuses_a_bad_n(n, found):
    with pytest.raises(fov.GraphError, match=r"^n: expected an integer number of robots >= 1, " + re.escape(found) + "$"):
        fov.check_graph(n, [])


@pytest.mark.parametrize("n", [2**64 - 1, 10**12, fov.MAX_GRAPH_ROBOTS + 1])
def test_check_graph_refuses_an_n_too_large_to_hold(n):
    with pytest.raises(fov.GraphError, match=rf"^n: expected at most {fov.MAX_GRAPH_ROBOTS} robots, found {n}$"):
        fov.check_graph(n, [(1, 2)])
    assert fov.MAX_GRAPH_ROBOTS == 10_000


def test_native_check_graph_used_to_panic_and_now_raises():
    # `_fov.check_graph(2**64 - 1, [])` used to raise pyo3's PanicException ("capacity
    # overflow"), which `except Exception` does not catch; 10**12 aborted the process.
    for n in (2**64 - 1, 10**12):
        try:
            _fov.check_graph(n, [])
        except Exception as e:  # noqa: BLE001 - the point is that this clause catches it
            assert isinstance(e, fov.GraphError) and str(e).startswith("n: expected at most")
        else:
            pytest.fail("no error")
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: expected robot numbers between 1 and 3, found \(0, 2\)"):
        _fov.check_graph(3, [(0, 2)])


def test_check_graph_refuses_non_integer_and_out_of_range_robot_numbers():
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: expected a pair \(i, j\) of integer robot numbers, found \(1\.5, 2\)$"):
        fov.check_graph(3, [(1.5, 2)])
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: expected a pair \(i, j\) of integer robot numbers, found \(1\.0, 2\.0\)$"):
        fov.check_graph(3, np.array([[1.0, 2.0], [2.0, 3.0]]))
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: expected a pair \(i, j\) of robot numbers, found \(1, 2, 3\)$"):
        fov.check_graph(3, [(1, 2, 3)])
    with pytest.raises(fov.GraphError, match=r"^edges\[1\]: .*found \(2, 7\) \(robot 7 does not exist\)$"):
        fov.check_graph(3, [(1, 2), (2, 7)])
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: .*found \(-1, 2\) \(robot -1 does not exist\)$"):
        fov.check_graph(3, [(-1, 2)])
    with pytest.raises(fov.GraphError, match=r"^edges\[0\]: expected an edge between two different robots, found the self-loop 1-1$"):
        fov.check_graph(3, [(1, 1)])
    with pytest.raises(fov.GraphError, match=r"^edges: expected each edge at most once, found 1-2 twice$"):
        fov.check_graph(3, [(1, 2), (1, 2)])
    many = [(i, j) for i in range(1, 20) for j in range(1, 20) if i != j]
    with pytest.raises(fov.GraphError, match=rf"^edges: expected at most {fov.MAX_GRAPH_EDGES} edges .*found {len(many)}$"):
        fov.check_graph(19, many)
    # Integer numpy arrays are exact and keep working.
    r = fov.check_graph(np.int64(3), np.array([[1, 2], [2, 3]], dtype=np.int32))
    assert r["edges"] == [[1, 2], [2, 3]] and r["root"] == 3


# --- design_observer ---------------------------------------------------------------------------


def test_design_observer_errors_name_the_python_arguments():
    cases = [
        (dict(a=1.0, gamma=-1.0), r"^gamma: expected a finite number > 0, found -1$"),
        (dict(a=1.0, gamma=math.inf), r"^gamma: expected a finite number > 0, found inf$"),
        (dict(a=1.0, gamma="2"), r"^gamma: expected a finite number > 0, found '2'$"),
        (dict(a=1.0, r=0.0), r"^r: expected a finite number > 0 \(Lemma 1 needs R̄ ≻ 0\), found 0$"),
        (dict(a=math.nan), r"^a: expected one finite number a \(A = a·I\) or a 2×2 array of finite numbers, found \[NaN\]$"),
        (dict(a=[[1.0, 0.0], [0.0, math.inf]]), r"^a: expected one finite number"),
        (dict(a="abc"), r"^a: expected a number or a 2×2 array, found 'abc'$"),
        (dict(a=np.zeros(3)), r"^a: expected a number or a 2×2 array, found shape \(3,\)$"),
        (dict(a=0.0), r"^a: A is singular .*not detectable"),
        # Values numpy or float() would refuse in their own words, or convert silently.
        (dict(a=10**400), r"^a: expected a number or a 2×2 array, found 1000"),
        (dict(a=np.eye(2) * 1j), r"^a: expected a number or a 2×2 array, found array"),
        (dict(a=[[True, False], [False, True]]), r"^a: expected a number or a 2×2 array, found \[\[True"),
        (dict(a=1.0, gamma=10**400), r"^gamma: expected a finite number > 0, found an integer too large for a float$"),
        (dict(a=1.0, r=1e-20), r"^r: expected a number between 1e-10 and 1e12"),
    ]
    for kwargs, pattern in cases:
        a = kwargs.pop("a")
        with pytest.raises(fov.DesignError, match=pattern) as e:
            fov.design_observer(a, **kwargs)
        assert "--" not in str(e.value)
        assert isinstance(e.value, ValueError)


def test_hinf_scenario_design_errors_name_the_observer_fields():
    with pytest.raises(fov.ScenarioError, match=r"^paper-seed-observer: field `observer\.design_gamma`: expected a finite number > 0, found -1$"):
        _edited("paper-seed-observer", "observer.design_gamma", -1.0).to_toml()


def test_scenarios_copy_pickle_and_refuse_what_is_not_a_dict():
    sc = fov.Scenario.builtin("paper")
    shallow, deep, again = copy.copy(sc), copy.deepcopy(sc), pickle.loads(pickle.dumps(sc))
    for other in (shallow, deep, again):
        assert other.to_toml() == sc.to_toml()
    deep.robots[0]["position_m"] = [5.0, 5.0]
    assert sc.robots[0]["position_m"] != [5.0, 5.0], "deepcopy copies the fields"
    shallow.t_final_s = 1.0
    assert sc.t_final_s == 1.0, "copy.copy shares them"
    assert not hasattr(fov.Scenario.__new__(fov.Scenario), "t_final_s")
    with pytest.raises(TypeError, match=r"^data: expected a dict of scenario fields, found int$"):
        fov.Scenario(5)
    assert "robots=5" in repr(fov.Scenario({"robots": 5}))


def test_flags_take_only_bools_and_counts_too_big_name_their_argument():
    # 'no' is truthy: it had been read as True.
    with pytest.raises(fov.FovError, match=r"^raise_on_stop: expected True or False, found 'no'$"):
        fov.simulate("paper-nominal", raise_on_stop="no")
    with pytest.raises(fov.FovError, match=r"^keep_rows: expected True or False, found 'no'$"):
        fov.Sim("paper-nominal", keep_rows="no")
    with pytest.raises(fov.FovError, match=r"^realtime: expected True or False, found 'no'$"):
        fov.Sim("paper-nominal").live(0, realtime="no")
    # It had been a bare OverflowError from the native call.
    for call, name in [
        (lambda: fov.simulate("paper-nominal", log_every=2**64), "log_every"),
        (lambda: fov.campaign("base = 'paper-nominal'\nruns = 1\n", runs=2**64), "runs"),
        (lambda: fov.campaign("base = 'paper-nominal'\nruns = 1\n", seed=2**70), "seed"),
    ]:
        with pytest.raises(fov.FovError, match=rf"^{name}: expected an integer between \d+ and 2\*\*6[34] - 1, found \d+$"):
            call()
    with pytest.raises(fov.FovError, match=r"^robot: expected a robot number between 1 and 6, found 9223372036854775808$"):
        fov.Sim("paper-nominal").set_leader_input(2**63, [0.0, 0.0, 0.0])
    assert fov.Sim("paper-nominal", keep_rows=np.bool_(False)).step(3) == 3


def test_the_extensions_argument_conversions_name_what_they_refuse():
    # The conversions fov.gym, fov.figures, fov.animate and fov.dask call for their own arguments.
    for call, pattern in [
        (lambda: _fov.number_arg("x", True), r"^x: expected a finite number, found True$"),
        (lambda: _fov.number_arg("x", np.bool_(True)), r"^x: expected a finite number, found np\.True_$"),
        (lambda: _fov.number_arg("x", 1 + 0j), r"^x: expected a finite number, found \(1\+0j\)$"),
        (lambda: _fov.number_arg("x", "1"), r"^x: expected a finite number, found '1'$"),
        (lambda: _fov.number_arg("x", 10**400), r"^x: expected a finite number, found an integer too large for a float$"),
        (lambda: _fov.number_arg("x", 0.0, positive=True), r"^x: expected a finite number > 0, found 0\.0$"),
        (lambda: _fov.integer_arg("x", 2.0, 1), r"^x: expected an integer >= 1, found 2\.0$"),
        (lambda: _fov.integer_arg("x", np.bool_(True), 0), r"^x: expected an integer >= 0, found np\.True_$"),
        (lambda: _fov.integer_arg("x", 5, 1, 4), r"^x: expected an integer between 1 and 4, found 5$"),
        (lambda: _fov.integer_arg("x", -(2**70), 0), r"^x: expected an integer >= 0, found -1180591620717411303424$"),
        (lambda: _fov.vector_arg("v", "ab", 2, "[x, y]"), r"^v: expected \[x, y\], found 'ab'$"),
        (lambda: _fov.vector_arg("v", np.zeros((1, 2)), 2, "[x, y]"), r"^v: expected \[x, y\], found array"),
        (lambda: _fov.vector_arg("v", [0.0, [1.0]], 2, "[x, y]"), r"^v\[1\]: expected a finite number, found \[1\.0\]$"),
        (lambda: _fov.flag_arg("f", 1), r"^f: expected True or False, found 1$"),
        (lambda: _fov.robot_arg("r", 0, 3), r"^r: expected a robot number between 1 and 3, found 0$"),
        (lambda: _fov.choice_arg("c", 1, ["a", "b", "c"]), r'^c: expected "a", "b" or "c", found 1$'),
    ]:
        with pytest.raises(fov.FovError, match=pattern):
            call()
    assert _fov.number_arg("x", np.float32(0.5)) == 0.5 and _fov.number_arg("x", 3) == 3.0
    assert _fov.integer_arg("x", np.int64(7), 1) == 7 and _fov.integer_arg("x", 2**64 - 1, 0, 2**64 - 1) == 2**64 - 1
    assert _fov.vector_arg("v", np.array([1, 2]), 2, "") == [1.0, 2.0] and _fov.flag_arg("f", np.False_) is False
    assert _fov.robot_arg("r", np.int32(3), 3) == 3 and _fov.choice_arg("c", "b", ["a", "b"]) == "b"


def test_sources_are_read_or_refused_naming_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n')
    assert _fov.read_source(path, "scenario") == ('name = "x"\n', str(path))
    assert _fov.read_source(b"a = 1", "campaign") == ("a = 1", None)
    with pytest.raises(fov.ScenarioError, match=r"missing\.toml: cannot read the scenario file: No such file"):
        _fov.read_source(tmp_path / "missing.toml", "scenario")
    with pytest.raises(fov.FovError, match=r"^campaign: expected TOML text, a path or UTF-8 bytes, found 5$"):
        fov.campaign(5)
    with pytest.raises(fov.ScenarioError, match=r"^unknown scenario `nope`"):
        fov.Scenario.from_toml("nope")


def test_rows_that_no_longer_fit_in_memory_raise_naming_record_every():
    # Under a 2.5 GB address-space limit, 1000 robots recorded every step fill it within about
    # 25 000 steps: the step raises (it had aborted the interpreter) and the Sim stays usable.
    code = textwrap.dedent(
        """
        import resource
        import fov
        resource.setrlimit(resource.RLIMIT_AS, (2_500_000_000, 2_500_000_000))
        sc = fov.Scenario.from_toml(
            'name = "rows"\\nt_final_s = 1000.0\\n[formation]\\nkind = "chain"\\n'
            'robots = 1000\\nspacing_m = 3.85\\n'
        )
        s = fov.Sim(sc)
        try:
            s.step(100_000)
            print("NO ERROR")
        except fov.FovError as e:
            print("ERROR", e)
            s.reset()
            s.step(10)
            print("USABLE", s.steps)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "ERROR" in out.stdout and "NO ERROR" not in out.stdout, out.stdout
    assert "record_every" in out.stdout and "keep_rows" in out.stdout, out.stdout
    assert "USABLE 10" in out.stdout, out.stdout


# --- runs that stop, runs that are interrupted ---------------------------------------------------


def _diverging():
    """paper-nominal with a constant actuator bias of 1e14 m/s on robot 1: beyond the 1e15 state
    limit at t = 10 s."""
    sc = fov.Scenario.builtin("paper-nominal")
    sc.t_final_s = 20.0
    sc.faults = [{"target": "actuator", "robots": [1], "signal": "constant", "value": 1e14}]
    return sc


def test_a_diverging_run_raises_run_stopped_carrying_the_partial_run(tmp_path):
    log = tmp_path / "stopped.mcap"
    with pytest.raises(fov.RunStopped) as e:
        fov.simulate(_diverging(), log_every=10, log=log)
    msg = str(e.value)
    assert msg.startswith("paper-nominal: the run stopped at t = 9.99 s: the state diverged"), msg
    run = e.value.run
    assert isinstance(run, fov.Run)
    stopped = run.summary["stopped"]
    assert stopped["t_s"] == pytest.approx(9.99) and "diverged" in stopped["reason"]
    assert run.t[-1] == pytest.approx(9.99) and len(run.t) == 101
    assert np.isfinite(run.pose).all() and abs(run.pose[-1, 0, 0]) > 1e14
    assert run.summary["steps"] == 999
    # The log of what was computed is written, as `fov run` does.
    assert log.stat().st_size > 0
    # Code written for FovError keeps working; raise_on_stop=False returns the same Run.
    with pytest.raises(fov.FovError):
        fov.simulate(_diverging(), log_every=10)
    same = fov.simulate(_diverging(), log_every=10, raise_on_stop=False)
    assert same.summary["stopped"] == stopped
    assert np.array_equal(same.pose, run.pose)
    assert fov.simulate("paper-nominal", log_every=1000).summary["stopped"] is None


LONG_RUN = textwrap.dedent(
    """
    import sys, time
    import fov

    sc = fov.Scenario.builtin("paper")
    sc.t_final_s = 1.0e6  # 10^8 steps: hours
    log = sys.argv[1]
    print("started", flush=True)
    try:
        fov.simulate(sc, log_every=10**9, log=log)
    except KeyboardInterrupt:
        print("interrupted", time.monotonic(), flush=True)
        # The extension is still usable afterwards.
        again = fov.simulate("paper-nominal", log_every=1000)
        print("again", again.summary["stopped"], again.t[-1], flush=True)
        raise
    """
)


def _sigint_after_start(code, *args):
    """Runs `code` in a fresh interpreter, sends SIGINT one second after it prints "started",
    checks that it printed "interrupted <time>" within a second of the signal, and returns
    (stdout after that line, stderr, exit status)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell without job control starts background jobs with SIGINT ignored, and Python then
        # installs no handler for it: give the child the default disposition, as a terminal does.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.0)  # well inside the Rust loop
        assert proc.poll() is None
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        line = proc.stdout.readline().split()
        assert line and line[0] == "interrupted", proc.stderr.read()
        assert float(line[1]) - sent < 1.0
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return out, err, proc.returncode


def test_ctrl_c_interrupts_a_long_simulate_promptly(tmp_path):
    log = tmp_path / "long.mcap"
    out, err, returncode = _sigint_after_start(LONG_RUN, log)
    assert out.split()[:2] == ["again", "None"] and float(out.split()[2]) > 0
    assert returncode != 0 and err.rstrip().endswith("KeyboardInterrupt"), err
    assert "PanicException" not in err
    # The interrupted run's log is complete up to the interruption (as after Ctrl-C on `fov run`).
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        reader = make_reader(f)
        summaries = [m.data for _, ch, m in reader.iter_messages() if ch.topic == "/summary"]
    assert len(summaries) == 1 and b"interrupted (SIGINT)" in summaries[0]
    assert not list(tmp_path.glob(".*.part"))


# --- campaigns ----------------------------------------------------------------------------------


CAMPAIGN = """
name = "robust"
base = "paper-nominal"
t_final_s = 1.0
runs = 1
seed = 3
"""


def test_campaign_errors_name_python_arguments_not_flags():
    with pytest.raises(fov.FovError, match=r"^seed: expected a seed between 0 and") as e:
        fov.campaign(CAMPAIGN, seed=2**63)
    assert "--" not in str(e.value)
    with pytest.raises(fov.FovError, match=r"^threads: expected an integer between 1 and 1024, found 100000$"):
        fov.campaign(CAMPAIGN, threads=100_000)
    assert fov.campaign(CAMPAIGN, threads=1).summary["runs"] == 1


LONG_CAMPAIGN = textwrap.dedent(
    """
    import sys, time
    import fov
    spec = "\\n".join(['name = "long"', 'base = "paper-nominal"', "t_final_s = 250.0", "runs = 100000"])
    print("started", flush=True)
    try:
        fov.campaign(spec, threads=2)
    except KeyboardInterrupt:
        print("interrupted", time.monotonic(), flush=True)
        raise
    """
)


def test_ctrl_c_interrupts_a_campaign_promptly():
    _, err, returncode = _sigint_after_start(LONG_CAMPAIGN)
    assert returncode != 0 and err.rstrip().endswith("KeyboardInterrupt"), err


def test_stub_lists_exactly_the_native_module():
    import ast

    stub = os.path.join(os.path.dirname(fov.__file__), "_fov.pyi")
    tree = ast.parse(open(stub, encoding="utf-8").read())
    declared = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            declared.add(node.target.id)
    public = {name for name in dir(_fov) if not name.startswith("_")} | {"__version__"}
    assert declared == public
    for name in ("FovError", "ScenarioError", "GraphError", "DesignError", "RunStopped"):
        assert getattr(fov, name) is getattr(_fov, name) and name in fov.__all__
