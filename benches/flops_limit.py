"""The nominal step's arithmetic rate against this processor's peak, as ratios of interleaved
measurements.

The step's rate in floating-point operations per second is its rate in robot-steps per second
(`step-rate 10000 STEPS no-monitor THREADS [turning]`) times the operations one robot-step needs,
counted from the formulas (docs/performance.md, "Floating-point operations per robot-step": 87
multiplications, additions and divisions for a robot with one out-edge, plus one `exp`, and a
`sin` and a `cos` when the heading changes, which are not counted). The peak is what
`flops-peak SECONDS THREADS` measures: independent unfused multiply-add recurrences on 4-wide
vectors, the most this processor's arithmetic ports give a vectorised kernel that never fuses a
multiplication and an addition, as the step does not.

Each round runs the peak and the step back to back (the order reversed every other round) and
takes their ratio; the medians over the rounds are printed with the smallest and largest ratio.
The machines here are shared and their speed moves from minute to minute, so only the ratios
within a round mean anything; the rates are printed as history.

    python3 benches/flops_limit.py [ROUNDS] [SECONDS]

ROUNDS (default 9) rounds of about SECONDS (default 1.5) per variant. Builds `step-rate` and
`flops-peak` (release). Needs Python 3 only.
"""

import os
import pathlib
import re
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
ROBOTS = 10_000
OPS_PER_ROBOT_STEP = 87


def binary(name):
    target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
    return pathlib.Path(target) / "release" / name


def build():
    subprocess.run(
        ["cargo", "build", "--release", "--locked", "-p", "fov-benches",
         "--bin", "step-rate", "--bin", "flops-peak"],
        cwd=ROOT, check=True,
    )


def field(out, key):
    m = re.search(rf"{key}=([0-9.e+-]+)", out)
    if not m:
        raise SystemExit(f"no {key}= in the output: {out!r}")
    return float(m.group(1))


def run(args):
    out = subprocess.run(args, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return out


def step_flops(steps, threads, turning):
    args = [str(binary("step-rate")), str(ROBOTS), str(steps), "no-monitor", str(threads)]
    if turning:
        args.append("turning")
    rate = field(run(args), "robot_steps_per_s")
    return rate * OPS_PER_ROBOT_STEP, rate


def peak_flops(seconds, threads):
    return field(run([str(binary("flops-peak")), str(seconds), str(threads)]), "flops_per_s")


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 9
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 1.5
    if rounds < 1 or not seconds > 0:
        raise SystemExit("ROUNDS: expected a positive integer; SECONDS: a positive number")
    build()
    variants = [(1, False), (1, True), (2, False), (2, True)]
    # Steps per measurement from a first run, so that each takes about SECONDS.
    steps = {}
    for threads, turning in variants:
        _, rate = step_flops(200, threads, turning)
        steps[(threads, turning)] = max(50, int(seconds * rate / ROBOTS))
    ratios = {v: [] for v in variants}
    rates = {v: [] for v in variants}
    peaks = {1: [], 2: []}
    for r in range(rounds):
        order = variants if r % 2 == 0 else list(reversed(variants))
        for threads, turning in order:
            pair = []
            for first in ([True, False] if r % 2 == 0 else [False, True]):
                if first:
                    p = peak_flops(seconds, threads)
                    pair.append(("peak", p))
                else:
                    s, rs = step_flops(steps[(threads, turning)], threads, turning)
                    pair.append(("step", s))
                    rates[(threads, turning)].append(rs)
            got = dict(pair)
            peaks[threads].append(got["peak"])
            ratios[(threads, turning)].append(got["step"] / got["peak"])
        print(f"round {r + 1}/{rounds} done", file=sys.stderr)
    print(f"{OPS_PER_ROBOT_STEP} operations per robot-step; medians of {rounds} interleaved rounds")
    print("| swarm, threads | step / peak | step GFLOP/s (median) | peak GFLOP/s (median) |")
    print("|---|---|---|---|")
    for threads, turning in variants:
        q = ratios[(threads, turning)]
        name = "turning chain" if turning else "chain"
        gf = statistics.median(rates[(threads, turning)]) * OPS_PER_ROBOT_STEP / 1e9
        pk = statistics.median(peaks[threads]) / 1e9
        print(
            f"| {name}, {threads} | {statistics.median(q):.3f} [{min(q):.3f}, {max(q):.3f}] "
            f"| {gf:.2f} | {pk:.2f} |"
        )


if __name__ == "__main__":
    main()
