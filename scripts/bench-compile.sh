#!/usr/bin/env bash
# Compile-time benchmark of the target-shape specs (docs/benchmarks.md, "Scaling").
# Usage: scripts/bench-compile.sh [SPEC.toml ...]   (default: crates/mpc-compile/benches/specs/*.toml)
# Writes results/bench/NAME.{bin,report.json}; prints the build summary and wall time of each.
# Not part of CI: nz = 2 takes about half a minute; nz = 3 is refused at its first stage
# after about 9 minutes (its LP would exceed --max-stage-rows), nz = 4 runs for a long time
# (see docs/benchmarks.md).
set -euo pipefail
bin=${BIN:-./target/release}/mpc-compile
out=results/bench
mkdir -p "$out"
specs=("$@")
if [[ ${#specs[@]} -eq 0 ]]; then
  specs=(crates/mpc-compile/benches/specs/*.toml)
fi
for spec in "${specs[@]}"; do
  name=$(basename "$spec" .toml)
  start=$(date +%s.%N)
  if "$bin" build "$spec" -o "$out/$name.bin" --report "$out/$name.report.json"; then
    status=ok
  else
    status=FAILED
  fi
  end=$(date +%s.%N)
  printf '%-24s %-7s wall %.1f s  (report: %s)\n' "$name" "$status" \
    "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" "$out/$name.report.json"
done
