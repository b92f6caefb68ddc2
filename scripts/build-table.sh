#!/usr/bin/env bash
# Build one stored table from its spec, as `make tables` and `make check-tables` do:
#   scripts/build-table.sh SPEC OUT
# `mpc-compile build --certify`, then, for the stems listed in tables/keys/signed-tables.txt,
# `mpc-compile sign` with the repository's test key tables/keys/deployment-test.key (a public
# demonstration key, never a product key: tables/keys/README.md). Prints the build's log.
set -euo pipefail
bin=${BIN:-./target/release}/mpc-compile
spec=$1
out=$2
name=$(basename "$spec" .toml)
if grep -qx "$name" tables/keys/signed-tables.txt; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  "$bin" build "$spec" -o "$tmp/$name.bin" --certify
  # A clone does not keep the key's mode 0600 (git stores 0644); the key is public anyway.
  install -m 600 tables/keys/deployment-test.key "$tmp/key"
  "$bin" sign --key "$tmp/key" -o "$out" "$tmp/$name.bin"
else
  "$bin" build "$spec" -o "$out" --certify
fi
