"""The Rust nominal step against its peers: the NumPy step of `numpy_step.py` and the Numba
step of `numba_step.py` on one and two threads, on three swarms of 10^4 robots:

* `chain`: the benchmark chain of `benches/lib.rs` (`chain_swarm`; no heading changes);
* `turning`: the same chain with robot k turned by 0.05 sin k rad (`turning_chain_swarm`;
  every heading changes in every step);
* `lattice`: a 10-row platoon with cross links (`[formation] kind = "lattice"`,
  `cross_links = true`, spacing 4 m; 1.9 out-edges per robot) behind a unicycle leader at
  0.1 m/s turning at 0.05 rad/s over the first 10 s: nine robots in ten change heading in every
  step from the start.

First the agreement: each peer's trajectory against the Rust one, bit for bit or within
1e-12 m (rad) after 1000 steps (`fov run FILE --csv` on a `[formation]` scenario for the chain
and the lattice, with the max difference printed; the final poses of `step-rate` for the
chain and the turning chain, which only `step-rate` builds, by digest and max difference), with
the C library's exp in the NumPy step where NumPy's own differs (processors with AVX-512; the
timings keep NumPy's). Nothing is timed if a peer disagrees.

Then the timing, as ratios of interleaved measurements: each round times every variant once,
back to back (the order reversed every other round), and each ratio is taken within a round;
the medians over the rounds are reported with their smallest and largest value. The Rust rate
of the chains is `step-rate ROBOTS STEPS no-monitor THREADS [turning]` (the steps on the
swarm's pool, as `fov run` takes them); that of the lattice is `wall_s` of
`fov run FILE --no-log --json` (monitor off), which is the stepping time of a whole run.

    python3 benches/compare_peers.py [ROUNDS] [SECONDS]

The Numba threads run with `OMP_WAIT_POLICY=passive` unless the environment sets it.
ROUNDS (default 9) rounds of about SECONDS (default 1.5) per variant (0: the agreement only).
Each measurement starts from the swarm's initial poses (the peers after 5 steps, which compile
nothing: Numba compiles at the first check). Needs numpy and numba;
builds `step-rate` and `fov` (release).
"""

import json
import math
import os
import pathlib
import re
import statistics
import struct
import subprocess
import sys
import tempfile
import time

# Numba's OpenMP threads sleep between steps instead of spinning: on a machine whose cores are
# shared, the spinning policy made the two-thread step 5-15x slower than one thread (measured).
os.environ.setdefault("OMP_WAIT_POLICY", "passive")
sys.path.insert(0, str(pathlib.Path(__file__).parent))
import numba  # noqa: E402
import numpy as np  # noqa: E402

import numba_step  # noqa: E402
import numpy_step  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
N = 10_000
CHECK_STEPS = 1000
TOL = 1e-12
LATTICE_ROWS, SPACING_M = 10, 4.0
TURN = (0.0, 10.0, 0.05)


def scenario(kind, steps):
    """The `fov run` scenario of the chain or the lattice, `steps` steps, monitor off."""
    text = f'name = "peers-{kind}"\nsteps = {steps}\nt_final_s = {steps * numpy_step.DT}\n'
    text += f'monitor = false\n[formation]\nkind = "{kind}"\nrobots = {N}\nspacing_m = {SPACING_M}\n'
    if kind == "lattice":
        a, b, w = TURN
        text += f"rows = {LATTICE_ROWS}\ncross_links = true\n"
        text += f'[[leaders]]\nrobot = {N}\nmotion = "unicycle"\nspeed_mps = 0.1\n'
        text += f"turns = [{{ start_s = {a}, end_s = {b}, yaw_rate_rps = {w} }}]\n"
    return text


def swarm(kind):
    """Poses, edges and leaders of a swarm for the peers."""
    if kind == "chain":
        return numpy_step.chain(N)
    if kind == "turning":
        return numpy_step.turning_chain(N)
    leader = numpy_step.Leader(N - 1, speed=0.1, turns=[TURN])
    return numpy_step.lattice(N, LATTICE_ROWS, SPACING_M, leader)


def fov_run(kind, steps, threads, csv=None):
    """`fov run` of the scenario: (wall_s, summary); with `csv`, the poses every 1000 steps."""
    with tempfile.TemporaryDirectory() as d:
        f = pathlib.Path(d) / f"{kind}.toml"
        f.write_text(scenario(kind, steps))
        cmd = [str(ROOT / "target/release/fov"), "run", str(f), "--no-log", "--json",
               "--threads", str(threads)]
        if csv:
            cmd += ["--csv", str(csv), "--log-every", str(CHECK_STEPS)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    summary = json.loads(out)
    return summary["wall_s"], summary


def step_rate(steps, threads, turning, dump=None):
    """`step-rate`: (robot-steps/s, digest of the final poses); with `dump`, the final state
    written to that file (little-endian doubles, x, y, theta per robot)."""
    cmd = [str(ROOT / "target/release/step-rate"), str(N), str(steps), "no-monitor", str(threads)]
    cmd += (["turning"] if turning else []) + ([f"dump={dump}"] if dump else [])
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return (float(re.search(r"robot_steps_per_s=(\S+)", out).group(1)),
            re.search(r"digest=(\S+)", out).group(1))


def digest(poses):
    """`step-rate`'s digest: d = (31 d) ^ bits(v) over x, y, theta of every robot."""
    d = 0
    for v in np.asarray(poses, dtype=float).ravel():
        d = ((d * 31) & 0xFFFF_FFFF_FFFF_FFFF) ^ struct.unpack("<Q", struct.pack("<d", v))[0]
    return f"{d:x}"


PEERS = {
    "numpy": lambda kind: numpy_step.Swarm(*swarm(kind), scatter=scatter(kind)),
    "numba 1t": lambda kind: numba_step.Swarm(*swarm(kind), threads=1),
    "numba 2t": lambda kind: numba_step.Swarm(*swarm(kind), threads=2),
}


def scatter(kind):
    """NumPy's fastest sum into the tails (measured): assignment when every robot has at most
    one out-edge, else np.add.at (faster than np.bincount here)."""
    return "assign" if kind != "lattice" else "add.at"


def check():
    """Every peer against Rust after CHECK_STEPS steps; False if any disagrees (NumPy's with
    the C library's exp where NumPy's differs: `numpy_step.EXP`)."""
    return numpy_step.with_libm_exp_where_needed(check_with_exp)


def check_with_exp():
    """`check` with the exponential `numpy_step.EXP`."""
    ok = True
    with tempfile.TemporaryDirectory() as d:
        for kind in ("chain", "lattice"):
            csv = pathlib.Path(d) / f"{kind}.csv"
            _, summary = fov_run(kind, CHECK_STEPS, 1, csv)
            rows = csv.read_text().splitlines()
            init = np.array([float(v) for v in rows[1].split(",")[1:]]).reshape(-1, 3)
            ref = np.array([float(v) for v in rows[-1].split(",")[1:]]).reshape(-1, 3)
            assert float(rows[-1].split(",")[0]) == CHECK_STEPS * numpy_step.DT
            p, _, _ = swarm(kind)
            if not np.array_equal(np.stack(p, axis=1), init):
                print(f"{kind}: the peers' initial poses differ from fov's")
                ok = False
            lost_rust = 0 if summary["first_edge_loss"] is None else "some"
            for name, make in PEERS.items():
                sw = make(kind).run(CHECK_STEPS)
                lost = sw.finish()
                diff = float(np.abs(sw.poses() - ref).max())
                same = np.array_equal(sw.poses(), ref)
                good = same or diff <= TOL
                ok &= good and lost == 0 and lost_rust == 0
                print(f"  {kind:8} {name:9} after {CHECK_STEPS} steps: max |difference| = {diff:.3g}"
                      f" ({'bit for bit' if same else 'differs'}), edges lost {lost}"
                      f"{'' if good else '  DISAGREES'}")
    # step-rate takes STEPS/10 warm-up steps first.
    steps = 1000
    total = steps + math.ceil(steps / 10)
    for kind in ("chain", "turning"):
        with tempfile.TemporaryDirectory() as d:
            dump = pathlib.Path(d) / "state.bin"
            _, rust = step_rate(steps, 1, kind == "turning", dump)
            ref = np.fromfile(dump, dtype="<f8").reshape(-1, 3)
        for name, make in PEERS.items():
            poses = make(kind).run(total).poses()
            got = digest(poses)
            # Bit for bit where the peer's library functions are the C library's; within TOL
            # where they are not (NumPy's own exp on processors with AVX-512).
            diff = float(np.abs(np.asarray(poses, dtype=float) - ref).max())
            good = got == rust or diff <= TOL
            ok &= good
            print(f"  {kind:8} {name:9} after {total} steps: digest {got}, step-rate {rust}"
                  f" ({'the same' if got == rust else f'different, max |difference| = {diff:.3g}'})"
                  f"{'' if good else '  DISAGREES'}")
    return ok


def peer_rate(sw, steps):
    """Robot-steps/s of `steps` more steps of the peer's swarm `sw`."""
    t0 = time.perf_counter()
    sw.run(steps)
    return N * steps / (time.perf_counter() - t0)


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    rounds = int(args[0]) if args else 9
    seconds = float(args[1]) if len(args) > 1 else 1.5
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "fov-benches", "--bin", "step-rate",
                    "-p", "fov-sim", "--bin", "fov"], check=True, cwd=ROOT)
    print(f"numpy {np.__version__}, numba {numba.__version__}, {N} robots")
    print("agreement with the Rust step:")
    if "--no-check" in sys.argv:
        print("  (not checked: --no-check; timings of a dry run only)")
    elif not check():
        sys.exit("a peer disagrees with the Rust step: no timings")
    if rounds == 0:
        return
    # Steps per measurement for about `seconds` each, from rough rates (robot-steps/s).
    rough = {"rust 1t": 4e7, "rust 2t": 6e7, "numpy": 1.2e7, "numba 1t": 3e7, "numba 2t": 4e7}
    steps = {k: max(50, int(seconds * r / N)) for k, r in rough.items()}
    ratios = [("rust 1t", "numpy"), ("rust 1t", "numba 1t"), ("rust 2t", "numba 2t"),
              ("rust 1t", "numba 2t"), ("numba 1t", "numpy"), ("rust 2t", "rust 1t")]
    results = {}
    for kind in ("chain", "turning", "lattice"):
        def rust(threads, kind=kind):
            s = steps[f"rust {threads}t"]
            if kind == "lattice":
                return N * s / fov_run(kind, s, threads)[0]
            return step_rate(s, threads, kind == "turning")[0]

        variants = {"rust 1t": lambda: rust(1), "rust 2t": lambda: rust(2)}
        for name, make in PEERS.items():
            variants[name] = lambda make=make, name=name: peer_rate(make(kind).run(5), steps[name])
        rates = {k: [] for k in variants}
        for r in range(rounds):
            order = list(variants) if r % 2 == 0 else list(reversed(variants))
            for k in order:
                rates[k].append(variants[k]())
        results[kind] = rates
        if kind == "chain":
            print(f"\nnumba's threading layer: {numba.threading_layer()},"
                  f" OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}")
        print(f"\n{kind}: robot-steps/s, median of {rounds} rounds [smallest, largest]")
        for k, v in rates.items():
            print(f"  {k:9} {statistics.median(v):.3e} [{min(v):.2e}, {max(v):.2e}]")
        print(f"{kind}: ratios within each round, median [smallest, largest]")
        for a, b in ratios:
            q = [x / y for x, y in zip(rates[a], rates[b])]
            print(f"  {a} / {b}: {statistics.median(q):.2f} [{min(q):.2f}, {max(q):.2f}]")


if __name__ == "__main__":
    main()
