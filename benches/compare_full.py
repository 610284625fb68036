"""The Rust full step against the NumPy full step of `numpy_full.py`: adaptive gains (mode
"regularized"), the resilient observer (F1 = -F2 = -2 I) and the paper's faults (an actuator
sine 1.5 sin(2 pi t) on every follower, a sensor ramp 0.2 t on every 10th robot), explicit
Euler, dt = 0.01 s, monitor off, on 10^4 robots.

First the agreement, after CHECK_STEPS steps:

* `chain`: the benchmark chain of `benches/lib.rs` (`full_swarm_with(n, false)`, one out-edge
  per robot) against `step-rate N STEPS no-monitor 1 full dump=FILE`, which writes the whole
  final state (poses, gains, p_bar, delta_hat); step-rate takes STEPS/10 warm-up steps first,
  so the peer takes as many in all;
* `lattice`: a 10-row platoon with cross links (`[formation] kind = "lattice"`, spacing 4 m;
  1.9 out-edges per robot, so the pairs of out-edges of one tail enter the law) behind a leader
  at 0.1 m/s, with the same faults, against `fov run FILE --csv` (the final poses) and its
  summary's `gains_final`;
* the same lattice of 1000 robots with a constant sensor offset of 3 m on both axes of every
  7th robot, so that the estimates p_bar(0) = p(0) + delta^p(0) put some heads outside their
  tails' FOV: edges that do not act in the law, and edges lost (the largest number of edges
  not acting in a step is printed).

The maximum difference of each part is printed; nothing is timed unless every part agrees
within 1e-12 (m, rad, or gain).

Then the timing, as ratios of interleaved measurements: each round times the Rust step and
the NumPy step once each, back to back (the order reversed every other round), and the ratio is
taken within the round; the median over the rounds is reported with the smallest and largest
ratio. The Rust rate of the chain is `step-rate 10000 STEPS no-monitor 1 full` (the steps on the
swarm's pool, as `fov run` takes them); that of the lattice is `wall_s` of
`fov run FILE --no-log --json --threads 1` (monitor off), the stepping time of a whole run.

    python3 benches/compare_full.py [ROUNDS] [SECONDS]

ROUNDS (default 9) rounds of about SECONDS (default 1.5) per variant (0: the agreement only).
Each NumPy measurement starts from the initial state after 5 steps. Needs numpy; builds
`step-rate` and `fov` (release).
"""

import json
import math
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import numpy as np  # noqa: E402

import numpy_full  # noqa: E402
import numpy_step  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
N = 10_000
CHECK_STEPS = 1000
TOL = 1e-12
LATTICE_ROWS, SPACING_M = 10, 4.0
# The `offsets` variant of the lattice: robots and the constant sensor offset (m) that puts
# their estimates p_bar(0) = p(0) + delta^p(0) off the formation, so that some edges do not act
# in the law (heads outside the FOV by the estimates) and some are lost.
OFFSET_ROBOTS, OFFSET_M = 1000, 3.0


def chain():
    return numpy_full.full_chain(N)


def offset_robots(n):
    """The robots of the `offsets` variant: every 7th from robot 3 on (not the leader)."""
    return list(range(3, n - 1, 7))


def lattice(n=None, offsets=False):
    """The lattice of `numpy_step.lattice` with the faults and the leader of the chain; with
    `offsets`, also a constant sensor offset of OFFSET_M on both axes of `offset_robots`."""
    n = n or N
    poses, edges, _ = numpy_step.lattice(n, LATTICE_ROWS, SPACING_M, numpy_step.Leader(n - 1))
    _, _, leader, actuator, sensor = numpy_full.full_chain(n)
    if offsets:
        sensor = sensor + [(np.array(offset_robots(n)), numpy_full.Constant(OFFSET_M))]
    return poses, edges, leader, actuator, sensor


def scenario(steps, n=None, offsets=False):
    """The `fov run` scenario of `lattice(n, offsets)`, `steps` steps, monitor off (robots
    numbered from 1)."""
    n = n or N
    followers = ", ".join(str(i + 1) for i in range(n - 1))
    tenth = ", ".join(str(i + 1) for i in range(0, n - 1, 10))
    text = (f'name = "full-lattice"\nsteps = {steps}\nt_final_s = {steps * numpy_full.DT}\n'
            f'monitor = false\n[formation]\nkind = "lattice"\nrobots = {n}\n'
            f"spacing_m = {SPACING_M}\nrows = {LATTICE_ROWS}\ncross_links = true\n"
            f'[[leaders]]\nrobot = {n}\nmotion = "velocity"\nvelocity = [0.1, 0.0, 0.0]\n'
            f'[[faults]]\ntarget = "actuator"\nrobots = [{followers}]\nsignal = "sine"\n'
            f"amplitude = 1.5\nfrequency_hz = 1.0\n"
            f'[[faults]]\ntarget = "sensor"\nrobots = [{tenth}]\nsignal = "ramp"\n'
            f"slope_per_s = 0.2\n")
    if offsets:
        robots = ", ".join(str(i + 1) for i in offset_robots(n))
        text += (f'[[faults]]\ntarget = "sensor"\nrobots = [{robots}]\nsignal = "constant"\n'
                 f"value = {OFFSET_M}\n")
    return text + '[adaptive]\nmode = "regularized"\n[observer]\n'


def step_rate(steps, dump=None):
    """`step-rate N steps no-monitor 1 full`: robot-steps/s (and the final state with `dump`)."""
    cmd = [str(ROOT / "target/release/step-rate"), str(N), str(steps), "no-monitor", "1", "full"]
    if dump:
        cmd.append(f"dump={dump}")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return float(re.search(r"robot_steps_per_s=(\S+)", out).group(1))


def report(name, got, ref):
    """Prints the max |difference| of one part; True if it is within TOL."""
    diff = float(np.abs(got - ref).max()) if len(got) else 0.0
    same = np.array_equal(got, ref)
    good = same or diff <= TOL
    print(f"  {name:28} max |difference| = {diff:.3g} ({'bit for bit' if same else 'differs'})"
          f"{'' if good else '  DISAGREES'}")
    return good


def check():
    """The NumPy full step against Rust on the chain and the lattice; False if any part
    disagrees (with the C library's exp where NumPy's differs: `numpy_step.EXP`)."""
    return numpy_step.with_libm_exp_where_needed(check_with_exp)


def check_with_exp():
    """`check` with the exponential `numpy_step.EXP`."""
    ok = True
    n, m = N, N - 1
    with tempfile.TemporaryDirectory() as d:
        dump = pathlib.Path(d) / "state.bin"
        step_rate(CHECK_STEPS, dump)
        ref = np.fromfile(dump, dtype="<f8")
        total = CHECK_STEPS + math.ceil(CHECK_STEPS / 10)
        sw = numpy_full.FullSwarm(*chain()).run(total)
        got = sw.state()
        assert len(got) == len(ref) == 7 * n + m
        print(f"chain, {n} robots, after {total} steps (step-rate dump):")
        for name, s in (("poses (x, y, theta)", slice(0, 3 * n)),
                        ("gains k", slice(3 * n, 3 * n + m)),
                        ("estimates p_bar", slice(3 * n + m, 5 * n + m)),
                        ("fault estimates delta_hat", slice(5 * n + m, 7 * n + m))):
            ok &= report(name, got[s], ref[s])
        print(f"  edges lost (true positions): {sw.lost}")

        for n, offsets in ((N, False), (OFFSET_ROBOTS, True)):
            ok &= check_lattice(d, n, offsets)
    return ok


def check_lattice(d, n, offsets):
    """The lattice of `lattice(n, offsets)` against `fov run`: final poses and gains."""
    f = pathlib.Path(d) / "lattice.toml"
    f.write_text(scenario(CHECK_STEPS, n, offsets))
    csv = pathlib.Path(d) / "lattice.csv"
    out = subprocess.run([str(ROOT / "target/release/fov"), "run", str(f), "--no-log", "--json",
                          "--threads", "1", "--csv", str(csv), "--log-every", str(CHECK_STEPS)],
                         check=True, capture_output=True, text=True).stdout
    summary = json.loads(out)
    rows = csv.read_text().splitlines()
    init = np.array([float(v) for v in rows[1].split(",")[1:]])
    poses = np.array([float(v) for v in rows[-1].split(",")[1:]])
    assert float(rows[-1].split(",")[0]) == CHECK_STEPS * numpy_full.DT
    sw = numpy_full.FullSwarm(*lattice(n, offsets))
    ok = True
    if not np.array_equal(sw.state()[:3 * n], init):
        print("lattice: the peer's initial poses differ from fov's")
        ok = False
    idle = 0
    for _ in range(CHECK_STEPS):
        sw.step()
        idle = max(idle, int(np.count_nonzero(sw.inact)))
    got = sw.state()
    gains = {(t - 1, h - 1): k for t, h, k in summary["gains_final"]}
    ref_k = np.array([gains[(int(t), int(h))] for t, h in zip(sw.tail, sw.head)])
    what = f", offset estimates on {len(offset_robots(n))} robots" if offsets else ""
    print(f"lattice, {n} robots, {sw.m} edges{what}, after {CHECK_STEPS} steps (fov run --csv):")
    ok &= report("poses (x, y, theta)", got[:3 * n], poses)
    ok &= report("gains k", got[3 * n:3 * n + sw.m], ref_k)
    rust_lost = summary["first_edge_loss"] is not None
    print(f"  edges not acting in the law: at most {idle} in a step; edges lost (true"
          f" positions): {sw.lost}, fov: {'some' if rust_lost else 'none'}")
    return ok and (sw.lost > 0) == rust_lost


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    rounds = int(args[0]) if args else 9
    seconds = float(args[1]) if len(args) > 1 else 1.5
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "fov-benches", "--bin", "step-rate",
                    "-p", "fov-sim", "--bin", "fov"], check=True, cwd=ROOT)
    print(f"numpy {np.__version__}, {N} robots, monitor off")
    print("agreement with the Rust full step:")
    if "--no-check" in sys.argv:
        print("  (not checked: --no-check; timings of a dry run only)")
    elif not check():
        sys.exit("the NumPy full step disagrees with the Rust one: no timings")
    if rounds == 0:
        return
    # Steps per measurement for about `seconds` each, from rough rates (robot-steps/s).
    rough = {"chain": {"rust": 8e6, "numpy": 4e6}, "lattice": {"rust": 4e6, "numpy": 1.5e6}}
    with tempfile.TemporaryDirectory() as d:
        for kind, make in (("chain", chain), ("lattice", lattice)):
            steps = {k: max(20, int(seconds * r / N)) for k, r in rough[kind].items()}
            f = pathlib.Path(d) / "lattice.toml"
            f.write_text(scenario(steps["rust"]))

            def rust(kind=kind, steps=steps, f=f):
                if kind == "chain":
                    return step_rate(steps["rust"])
                out = subprocess.run([str(ROOT / "target/release/fov"), "run", str(f), "--no-log",
                                      "--json", "--threads", "1"], check=True,
                                     capture_output=True, text=True).stdout
                return N * steps["rust"] / json.loads(out)["wall_s"]

            def numpy_rate(make=make, steps=steps):
                sw = numpy_full.FullSwarm(*make()).run(5)
                t0 = time.perf_counter()
                sw.run(steps["numpy"])
                return N * steps["numpy"] / (time.perf_counter() - t0)

            variants = {"rust": rust, "numpy": numpy_rate}
            rates = {k: [] for k in variants}
            for r in range(rounds):
                for k in (list(variants) if r % 2 == 0 else list(reversed(variants))):
                    rates[k].append(variants[k]())
            print(f"\n{kind}, full step: robot-steps/s, median of {rounds} rounds"
                  " [smallest, largest]")
            for k, v in rates.items():
                print(f"  {k:6} {statistics.median(v):.3e} [{min(v):.2e}, {max(v):.2e}]")
            q = [a / b for a, b in zip(rates["rust"], rates["numpy"])]
            print(f"{kind}: ratio within each round, Rust 1 thread / NumPy:"
                  f" {statistics.median(q):.2f} [{min(q):.2f}, {max(q):.2f}]")

if __name__ == "__main__":
    main()
