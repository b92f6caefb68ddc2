#!/usr/bin/env bash
# Wall time of one build against the number of parallel workers on this machine
# (docs/benchmarks.md, "Builds as jobs"): `build` with 1 and 2 threads, then the Slurm
# chain (local one-node cluster) with 1 and 2 array tasks at once, 1 CPU each; every table
# compared with build's byte for byte.
#   scripts/slurm/bench-workers.sh [SPEC]   (default: the 5-edge UR5 spec of benches/specs)
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
spec=$(cd "$(dirname "${1:-$root/crates/mpc-compile/benches/specs/ur5_fast_case2_edges.toml}")" && pwd)/$(basename "${1:-ur5_fast_case2_edges.toml}")
export MPC_COMPILE=${BIN:-$root/target/release}/mpc-compile
"$here/local-cluster.sh" install
tmp=$(mktemp -d /tmp/mpc-bench.XXXXXX)
trap '"$here/local-cluster.sh" stop "$tmp/cluster" || true; rm -rf "$tmp"' EXIT
eval "$("$here/local-cluster.sh" start "$tmp/cluster")"
now() { date +%s%N; }
show() { local ms=$(( ($(now) - $2) / 1000000 )); printf '%-44s %d.%03d s\n' "$1" $((ms / 1000)) $((ms % 1000)); }
for threads in 1 2; do
  t=$(now)
  RAYON_NUM_THREADS=$threads "$MPC_COMPILE" build "$spec" -o "$tmp/build$threads.bin" 2>/dev/null
  show "build, $threads thread(s)" "$t"
done
cmp "$tmp/build1.bin" "$tmp/build2.bin"
for workers in 1 2; do
  t=$(now)
  MAX_PARALLEL_PARTS=$workers "$here/submit.sh" --wait "$spec" "$tmp/work$workers" "$tmp/slurm$workers.bin" >/dev/null
  show "slurm chain, $workers worker(s) of 1 CPU" "$t"
  cmp "$tmp/build1.bin" "$tmp/slurm$workers.bin"
  for f in "$tmp/work$workers"/logs/stage0-part*.out; do
    printf '  %s\n' "$(tail -1 "$f")"
  done
done
echo "all tables identical ($(stat -c %s "$tmp/build1.bin") bytes)"
