#!/usr/bin/env bash
# `make demo`: build every table from tables/specs/ into results/tables, run the UR5
# comparison on them, draw partitions, print the summary and where the pictures are.
set -euo pipefail
out=results
bin=${BIN:-./target/release}
mkdir -p "$out/tables" "$out/partitions"
echo "== compiling every spec in tables/specs/ (results/tables/, reports next to them)"
for spec in tables/specs/*.toml; do
  name=$(basename "$spec" .toml)
  "$bin/mpc-compile" build "$spec" -o "$out/tables/$name.bin" --report "$out/tables/$name.report.json" 2>/dev/null
  "$bin/mpc-compile" inspect "$out/tables/$name.bin" | sed -n '3,4p' | sed "s/^/  $name: /"
done
echo "== stored tables reproduced byte for byte?"
for t in "$out"/tables/*.bin; do
  name=$(basename "$t")
  if cmp -s "$t" "tables/$name"; then echo "  same     $name"; else echo "  DIFFERS  $name (see make check-tables)"; fi
done
echo "== partition plots (over ẑ; a table with scheduling pieces gets one panel per piece)"
plot() { "$bin/mpc-compile" plot "$@" 2>&1 | sed 's/^/  /'; }
for name in besselmann_lpv besselmann_robust ur5_aux16_slow ur5_aux16_fast_case2; do
  plot "$out/tables/$name.bin" -o "$out/partitions/$name.png"
done
plot "$out/tables/besselmann_lpv.bin" --value -o "$out/partitions/besselmann_lpv_value.png"
# the same partition over the state z at one θ (ẑ = A(θ) z + f(θ)), as MPT draws it
plot "$out/tables/besselmann_lpv.bin" --space z --theta 0.5,0.5 -o "$out/partitions/besselmann_lpv_z.png"
echo "== UR5 closed loop: aux02 / aux16 / aux16N, CASE 1 and 2 (docs/ur5.md §13)"
"$bin/ur5-sim" compare --out "$out/ur5" --tables "$out/tables"
echo "== done: summary $out/ur5/summary.json; figures $out/ur5/fig5.png, $out/ur5/fig5_error.png, $out/ur5/fig6.png, $out/ur5/dcsv.png; partitions in $out/partitions/"
