"""Side by side: the Rust nominal step (`step-rate`, release) and the NumPy step of
`numpy_step.py` on the same chain, printing robot-steps/s and the ratio.

    python3 benches/compare_numpy.py [ROBOTS ...]

Needs numpy; builds `step-rate` with `cargo build --release -p fov-benches --bin step-rate`.
"""

import pathlib
import re
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import numpy_step  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent


def rust_rate(n, steps, monitor, threads, *extra):
    out = subprocess.run(
        [str(ROOT / "target/release/step-rate"), str(n), str(steps),
         "monitor" if monitor else "no-monitor", str(threads), *extra],
        check=True, capture_output=True, text=True,
    ).stdout
    return float(re.search(r"robot_steps_per_s=(\S+)", out).group(1))


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [6, 100, 1_000, 10_000, 100_000]
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "fov-benches", "--bin", "step-rate"],
                   check=True, cwd=ROOT)
    print(f"{'robots':>8} {'numpy':>10} {'rust mon':>10} {'rust off':>10} {'off 2t':>10}"
          f" {'fast off':>10} {'off/numpy':>10} {'fast/numpy':>10} {'2t/1t':>7}")
    for n in sizes:
        steps = max(20, min(20_000, 2_000_000 // n))
        numpy_rate, _ = numpy_step.rate(n, steps)
        on = rust_rate(n, steps, True, 1)
        off = rust_rate(n, steps, False, 1)
        two = rust_rate(n, steps, False, 2)
        fast = rust_rate(n, steps, False, 1, "straight", "fast")
        print(f"{n:>8} {numpy_rate:>10.3e} {on:>10.3e} {off:>10.3e} {two:>10.3e} {fast:>10.3e}"
              f" {off / numpy_rate:>10.1f} {fast / numpy_rate:>10.1f} {two / off:>7.2f}")


if __name__ == "__main__":
    main()
