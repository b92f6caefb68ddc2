#!/usr/bin/env bash
# Rebuild every spec in tables/specs/ (scripts/build-table.sh: signed when listed in
# tables/keys/signed-tables.txt) with the region certificate (every first-stage
# region's law feasible at its vertices and optimal by LP duality; a failing build
# exits non-zero) and compare with the stored table byte for byte; then `mpc-compile check`
# every stored table.
set -euo pipefail
bin=${BIN:-./target/release}/mpc-compile
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
status=0
for spec in tables/specs/*.toml; do
  name=$(basename "$spec" .toml)
  stored=tables/$name.bin
  if ! log=$(bash scripts/build-table.sh "$spec" "$tmp/$name.bin" 2>&1); then
    echo "FAILED   $spec"; echo "$log"; status=1; continue
  fi
  if [[ ! -f "$stored" ]]; then
    echo "MISSING  $stored (run: make tables)"; status=1; continue
  fi
  if cmp -s "$stored" "$tmp/$name.bin"; then
    echo "ok       $stored ($(grep -o 'max primal violation [^,]*' <<<"$log"))"
  else
    echo "CHANGED  $stored"
    "$bin" diff-tables "$stored" "$tmp/$name.bin" || true
    status=1
  fi
done
# Deep validation of every stored table (tree vs sequential search, unit rows, laws bounded
# on their regions, convex values): mpc-compile check.
for stored in tables/*.bin; do
  if ! log=$("$bin" check "$stored" 2>&1); then
    echo "CHECK FAILED $stored"; echo "$log"; status=1
  else
    echo "checked  $stored ($(grep -c '^piece' <<<"$log") piece(s))"
  fi
done
exit $status
