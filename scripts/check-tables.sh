#!/usr/bin/env bash
# Rebuild every spec in tables/specs/ and compare with the stored table byte for byte.
set -euo pipefail
bin=${BIN:-./target/release}/mpc-compile
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
status=0
for spec in tables/specs/*.toml; do
  name=$(basename "$spec" .toml)
  stored=tables/$name.bin
  "$bin" build "$spec" -o "$tmp/$name.bin" 2>/dev/null
  if [[ ! -f "$stored" ]]; then
    echo "MISSING  $stored (run: make tables)"; status=1; continue
  fi
  if cmp -s "$stored" "$tmp/$name.bin"; then
    echo "ok       $stored"
  else
    echo "CHANGED  $stored"
    "$bin" diff-tables "$stored" "$tmp/$name.bin" || true
    status=1
  fi
done
exit $status
