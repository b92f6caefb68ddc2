#!/usr/bin/env bash
# Instructions per Table::evaluate (callgrind), for the tables given (default: the stored ones
# used in docs/benchmarks.md). Needs valgrind.
set -euo pipefail
cargo build --release -q -p mpc-runtime --example count_eval
bin=${BIN:-${CARGO_TARGET_DIR:-./target}/release}/examples/count_eval
tables=("$@")
[[ ${#tables[@]} -gt 0 ]] || tables=(tables/besselmann_lpv.bin tables/lpv6_np0.bin tables/ur5_aux16n_slow.bin tables/ur5_aux16n_fast_case2.bin)
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" 2>&1 >/dev/null \
    | sed -n 's/.*Collected : *\([0-9]*\).*/\1/p'
}
for t in "${tables[@]}"; do
  base=$(count "$t" 0)
  full=$(count "$t" 10)
  echo "$t: $(( (full - base) / 10000 )) instructions per evaluation"
done
