#!/usr/bin/env bash
# The whole test suite, from a fresh Debian machine: installs what it needs, then runs the format
# and lint gates, every Rust test, the benchmarks once in test mode, and the Python package tests.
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

step "benchmarks, once each in test mode"
cargo test --locked -p fov-benches --benches

step "Python package: pip install . and pytest"
rm -rf .venv-test
if ! python3 -m venv .venv-test; then
  # Debian's own python3 keeps venv in a separate package.
  $SUDO apt-get install -y -qq python3-venv
  rm -rf .venv-test && python3 -m venv .venv-test
fi
# shellcheck disable=SC1091
. .venv-test/bin/activate
python -m pip install --quiet --upgrade pip
python -m pip install --quiet ".[test]"
set +e
python -m pytest -q python/tests
status=$?
set -e
# pytest exits 5 when it collects no tests: that is a failure here too.
if [ "$status" -ne 0 ]; then
  echo "pytest failed with status $status" >&2
  exit "$status"
fi

step "all tests passed"
