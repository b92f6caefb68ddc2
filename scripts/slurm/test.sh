#!/usr/bin/env bash
# `make test-slurm`: a one-node Slurm on this machine runs builds as chained job arrays
# (submit.sh), and every merged table must equal `mpc-compile build`'s byte for byte.
# Specs: besselmann_lpv, lpv6_np0, and besselmann_lpv in 4 scheduling pieces (stage
# arrays of 4 tasks, the first stage's of 4 × 16 grid cells, on 2 CPUs). Installs slurm-wlm, munge and jq when missing (root).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
export MPC_COMPILE=${BIN:-$root/target/release}/mpc-compile
[[ -x $MPC_COMPILE ]] || { echo "test-slurm: $MPC_COMPILE missing (cargo build --release -p mpc-compile)" >&2; exit 1; }
"$here/local-cluster.sh" install
command -v jq >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends jq >/dev/null

# A short path: the munge socket lives there (Unix socket paths are limited to 108 bytes).
tmp=$(mktemp -d /tmp/mpc-slurm.XXXXXX)
cluster=$tmp/cluster
cleanup() {
  "$here/local-cluster.sh" stop "$cluster" || true
  if [[ ${KEEP:-0} == 1 ]]; then echo "kept $tmp"; else rm -rf "$tmp"; fi
}
trap cleanup EXIT
eval "$("$here/local-cluster.sh" start "$cluster")"
echo "slurm node: $(sinfo -N -h -o '%N, %c CPUs, %T')"

specs=("$root/tables/specs/besselmann_lpv.toml" "$root/tables/specs/lpv6_np0.toml")
split=$tmp/besselmann_lpv_split4.toml
{ cat "$root/tables/specs/besselmann_lpv.toml"; printf '\n[scheduling]\npieces = [[0, 1]]\nsplit = 4\n'; } > "$split"
specs+=("$split")

passed=0 failed=0
for spec in "${specs[@]}"; do
  name=$(basename "$spec" .toml)
  "$MPC_COMPILE" build "$spec" -o "$tmp/$name.build.bin" 2>/dev/null
  start=$(date +%s%N)
  if ! "$here/submit.sh" --wait "$spec" "$tmp/$name.work" "$tmp/$name.slurm.bin" > "$tmp/$name.submit.log"; then
    echo "FAILED   $name: the Slurm chain failed; logs:"; cat "$tmp/$name.submit.log"
    tail -n +1 "$tmp/$name.work/logs/"*.out || true
    failed=$((failed + 1)); continue
  fi
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  jobs=$(grep -c '^stage' "$tmp/$name.submit.log")
  if cmp -s "$tmp/$name.build.bin" "$tmp/$name.slurm.bin"; then
    printf 'ok       %s: %d stage arrays + merge on Slurm, %d.%03d s, %s bytes identical to build\n' \
      "$name" "$jobs" $((ms / 1000)) $((ms % 1000)) "$(stat -c %s "$tmp/$name.slurm.bin")"
    passed=$((passed + 1))
  else
    echo "CHANGED  $name: the merged table differs from build's"
    "$MPC_COMPILE" diff-tables "$tmp/$name.build.bin" "$tmp/$name.slurm.bin" || true
    failed=$((failed + 1))
  fi
done
echo "test-slurm: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
