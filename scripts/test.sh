#!/usr/bin/env bash
# The whole test suite, from a fresh Debian machine: installs what it needs, then runs the format
# and lint gates, every Rust test, the benchmarks once in test mode, builds the release wheel and
# runs the Python package tests, mypy --strict and stubtest against it in a fresh venv.
# Any failure stops the script with a non-zero status.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

step "system packages (OpenBLAS for the H-infinity SDP, pkg-config to find it)"
if ! pkg-config --exists openblas 2>/dev/null; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libopenblas-dev pkg-config
fi
pkg-config --exists openblas

export CARGO_TERM_COLOR=never
export CARGO_INCREMENTAL=0

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "cargo doc, warnings denied (formulas rendered with KaTeX)"
RUSTDOCFLAGS="-D warnings --html-in-header $(pwd)/crates/fov-core/katex-header.html" \
  cargo doc --workspace --no-deps --locked

step "cargo test (fov-core, fov-sim, cross-crate tests, doctests, fuzz and golden digests)"
cargo test --locked

step "the split by robot over Zenoh (the deploy feature, not in the default build)"
cargo clippy --locked -p fov-sim --features deploy --all-targets -- -D warnings
# In release: the real-time tests measure how late the robots answer (p99 command age <= 2 dt).
cargo test --release --locked -p fov-sim --features deploy --lib deploy::
cargo test --release --locked -p fov-sim --features deploy --test deploy --test deploy_cli --test deploy_auth

step "benchmarks, once each in test mode"
cargo test --locked -p fov-benches --benches

step "Python package: the release wheel (abi3, manylinux, OpenBLAS inside)"
# Debian's own python3 keeps venv in a separate package.
if ! python3 -c "import venv, ensurepip" 2>/dev/null; then
  $SUDO apt-get install -y -qq python3-venv
fi
rm -rf .venv-build .venv-test
python3 -m venv .venv-build
.venv-build/bin/python -m pip install --quiet --upgrade pip
.venv-build/bin/python -m pip install --quiet "maturin>=1.9.4,<2" "auditwheel>=6" patchelf
rm -rf target/wheels/raw
rm -f target/wheels/fov-*.whl
# The plain wheel holds OpenBLAS linked statically (fov-core's build script links Debian's
# libopenblas.a) and still needs the shared libgfortran and libquadmath; auditwheel copies those
# into fov.libs/ and points the extension's RPATH there, so the repaired wheel needs no system
# Fortran runtime. (auditwheel works on a copy; maturin's own repair patches the cached build in
# place.)
.venv-build/bin/maturin build --release --locked --auditwheel skip --out target/wheels/raw
PATH="$(pwd)/.venv-build/bin:$PATH" \
  .venv-build/bin/auditwheel repair --wheel-dir target/wheels target/wheels/raw/fov-*.whl
rm -rf target/wheels/raw
shopt -s nullglob
wheels=(target/wheels/fov-*-cp311-abi3-manylinux_*.whl)
shopt -u nullglob
if [ "${#wheels[@]}" -ne 1 ]; then
  echo "expected exactly one abi3 manylinux wheel in target/wheels, found: $(ls target/wheels)" >&2
  exit 1
fi
wheel="${wheels[0]}"
echo "wheel: $wheel"
unpacked="$(mktemp -d)"
.venv-build/bin/python -m zipfile -e "$wheel" "$unpacked"
# ldd's output is read once into a variable: `ldd | grep -q` under pipefail fails whenever grep
# exits at its first match before ldd has finished writing (SIGPIPE).
libs="$(ldd "$unpacked/fov/_fov.abi3.so")"
echo "$libs"
if grep -E "not found|lib(openblas|gfortran|quadmath)[^ ]* => /(usr|lib)" <<<"$libs"; then
  echo "the extension in $wheel needs a system library (OpenBLAS or its Fortran runtime)" >&2
  exit 1
fi
# OpenBLAS is either inside the extension (static) or loaded from the wheel's own fov.libs/.
if ! grep -q "libopenblas.*fov.libs" <<<"$libs" && ! grep -qa "OpenBLAS" "$unpacked/fov/_fov.abi3.so"; then
  echo "the extension in $wheel neither contains OpenBLAS nor loads a bundled one" >&2
  exit 1
fi
rm -rf "$unpacked"

step "Python package: the wheel in a fresh venv, pytest, mypy --strict and stubtest"
python3 -m venv .venv-test
# shellcheck disable=SC1091
. .venv-test/bin/activate
python -m pip install --quiet --upgrade pip
python -m pip install --quiet "${wheel}[test]"
# The tests must see the installed wheel, not the source folder.
python -c "import fov, sys; f = fov._fov.__file__; print('fov from', f); sys.exit('site-packages' not in f)"
# From a folder outside the checkout, so that nothing of the source tree is importable; the
# command-line tests run the wheel's `fov` (FOV_BIN), not a binary of the Cargo target folder.
repo="$(pwd)"
pytest_dir="$(mktemp -d)"
set +e
(cd "$pytest_dir" && FOV_BIN="$(command -v fov)" python -m pytest -q -p no:cacheprovider "$repo/python/tests")
status=$?
set -e
rm -rf "$pytest_dir"
# pytest exits 5 when it collects no tests: that is a failure here too.
if [ "$status" -ne 0 ]; then
  echo "pytest failed with status $status" >&2
  exit "$status"
fi
step "Python package: the fov command of the wheel, from a folder outside the checkout"
outside="$(mktemp -d)"
(
  cd "$outside"
  set -x
  fov --version
  grep -q "^leader-speed " <<<"$(fov campaigns)"
  fov campaign leader-speed --runs 2 --threads 2 --out leader-speed-out
  test "$(tail -n +2 leader-speed-out/runs.csv | wc -l)" -eq 8
  fov show-campaign sensor-noise > sensor-noise.toml
  fov campaign sensor-noise.toml --runs 1 --threads 2 --out sensor-noise-out --json > /dev/null
  python -m fov run paper-nominal --no-log --json > run.json
  python -c "import json; s = json.load(open('run.json')); assert s['scenario'] == 'paper-nominal', s"
  fov figures paper --out figs
  test "$(ls figs/*.png | wc -l)" -eq 5
  fov animate paper-nominal --out run.gif --every 2500
  test -s run.gif
  python - <<'PY'
import gymnasium as gym
import numpy as np
import fov.gym  # noqa: F401  (registers the environments)
import fov.pettingzoo
from pettingzoo.test import parallel_api_test

envs = gym.make_vec("fov/Leader-v0", num_envs=64)
assert type(envs).__name__ == "FovLeaderVectorEnv", type(envs)
envs.reset(seed=0)
for _ in range(20):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
assert obs.shape == (64, envs.single_observation_space.shape[0]) and np.isfinite(reward).all()
parallel_api_test(fov.pettingzoo.parallel_env("paper-nominal", max_cycles=20), num_cycles=40)
batch = fov.pettingzoo.batched_env("paper-nominal", 8)
batch.reset()
obs, rewards, *_ = batch.step(np.zeros((8, 6, 3)))
assert obs.shape == (8, 6, batch.obs_len) and ((rewards > 0) & (rewards <= 1)).all()
print("vector env, PettingZoo API test and batched swarms: ok")
PY
) || {
  echo "the installed fov command failed outside the checkout (in $outside)" >&2
  exit 1
}
rm -rf "$outside"
(cd python && python -m mypy --strict --no-incremental -p fov)
python -m mypy.stubtest fov._fov
deactivate

step "all tests passed"
