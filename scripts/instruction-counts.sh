#!/usr/bin/env bash
# Instruction counts (callgrind) of the figures in docs/performance.md: whole runs of four
# built-ins, and the step alone per robot-step for the nominal and the full step. Instruction
# counts are the firm measure on shared machines whose speed moves from minute to minute.
# Needs valgrind (Debian: apt-get install valgrind). Builds the release binaries first.
# `--campaign` also counts a sample of the `resilience` campaign (7 of its 84 cells, one run
# each: `--runs 1 --shard 0/12`) and prints the instructions per run (about two minutes more).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 1; }
cargo build --release --locked -p fov-sim -p fov-benches --bins >&2
bin="${CARGO_TARGET_DIR:-target}/release"
ir() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 >/dev/null |
    awk '/Collected/ {print $4}'
}
# The targets the figures are measured against (docs/performance.md).
target_of() {
  case "$1" in
    paper) echo 150e6 ;;
    paper-nominal) echo 90e6 ;;
    paper-relative) echo 170e6 ;;
    paper-detector) echo 200e6 ;;
  esac
}
for n in paper paper-nominal paper-relative paper-detector; do
  count=$(ir "$bin/fov" run "$n" --no-log --json)
  printf 'fov run %s --no-log --json\t%s instructions\t%s\n' "$n" "$count" \
    "$(python3 -c "print(f'{$count / 1e6:.1f} M, target <= {$(target_of "$n") / 1e6:.0f} M')")"
done
# step-rate ROBOTS STEPS ... adds STEPS/10 warm-up steps: 20 and 10 steps differ by 11 steps.
per() {
  local robots=$1; shift
  local a b
  a=$(ir "$bin/step-rate" "$robots" 10 "$@")
  b=$(ir "$bin/step-rate" "$robots" 20 "$@")
  python3 -c "print(f'{($b - $a) / (11 * $robots):.1f}')"
}
printf 'step-rate 10000, nominal, monitor off\t%s per robot-step\n' "$(per 10000 no-monitor 1)"
printf 'step-rate 10000, nominal, monitor on\t%s per robot-step\n' "$(per 10000 monitor 1)"
printf 'step-rate 10000, full step, monitor on\t%s per robot-step\ttarget <= 800\n' "$(per 10000 monitor 1 full)"
printf 'step-rate 6, nominal, monitor off\t%s per robot-step\n' "$(per 6 no-monitor 1)"
if [ "${1:-}" = "--campaign" ]; then
  out=$(mktemp -d)
  total=$(ir "$bin/fov" campaign crates/fov-sim/campaigns/resilience.toml --runs 1 --shard 0/12 \
    --threads 1 --out "$out/sample" --force)
  runs=$(($(wc -l <"$out/sample/runs.csv") - 1))
  rm -rf "$out"
  python3 -c "print(f'resilience campaign, sample of {$runs} runs\t{$total / $runs / 1e6:.1f} M per run')"
fi
