#!/usr/bin/env bash
# make c-example (part of make test): the C embedding of docs/runtime.md ("Embedding in C").
#
# For two stored tables (tables/besselmann_lpv.bin, no pieces; tables/ur5_aux16_fast_case2.bin,
# five scheduling pieces): `mpc-compile export-c`, then examples/c/main.c compiled against the
# exported source with the compile line of docs/runtime.md (warnings are errors), run on a set
# of points (inside, outside, θ off the simplex or off the scheduling set), and every answer
# compared with `mpc-compile eval --batch` at the same points: the same status, the same
# region and the same u as a double (read back exactly). A C compiler (cc, or $CC) is
# installed with apt-get when missing and possible; otherwise this fails saying so.
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${BIN:-target/release}
MPC=$BIN/mpc-compile
CC=${CC:-cc}
OUT=${C_EXAMPLE_DIR:-${CARGO_TARGET_DIR:-target}/tmp/c-example}

have_cc() { command -v "$CC" >/dev/null 2>&1; }
if ! have_cc; then
  echo "c-example: C compiler '$CC' not found, installing the package gcc" >&2
  install="apt-get install -y --no-install-recommends gcc libc6-dev"
  if command -v apt-get >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then as_root=""; else as_root="sudo -n"; fi
    $as_root $install >/dev/null 2>&1 ||
      { $as_root apt-get update >/dev/null 2>&1 && $as_root $install >/dev/null 2>&1; } || true
  fi
  command -v "$CC" >/dev/null 2>&1 || { command -v gcc >/dev/null 2>&1 && CC=gcc; }
fi
if ! have_cc; then
  echo "c-example: no C compiler: install a C99 compiler (Debian/Ubuntu package gcc) or set CC, and run again" >&2
  exit 1
fi
if [ ! -x "$MPC" ]; then
  echo "c-example: $MPC not found: build it first (cargo build --release -p mpc-compile)" >&2
  exit 1
fi

rm -rf "$OUT"
mkdir -p "$OUT"

# points NZ NTHETA LO HI MODE COUNT: one point per line, "z_1 … z_nz theta_1 … theta_ntheta".
# z uniform in [LO, HI]^nz (a tenth of the points in a box three times as wide, mostly
# outside); theta uniform on the simplex (MODE simplex) or on the edges [j, j+1] (MODE edges).
# Every 25th point has theta off the simplex, every 40th (edges) theta inside the simplex but
# off the edges.
points() {
  awk -v nz="$1" -v nt="$2" -v lo="$3" -v hi="$4" -v mode="$5" -v n="$6" 'BEGIN {
    srand(29)
    for (k = 1; k <= n; k++) {
      w = (k % 10 == 0) ? 3 : 1
      line = ""
      for (i = 0; i < nz; i++) {
        mid = (lo + hi) / 2; half = w * (hi - lo) / 2
        line = line sprintf("%.17g ", mid + half * (2 * rand() - 1))
      }
      for (i = 0; i < nt; i++) th[i] = 0
      if (mode == "edges" && k % 40 != 0) {
        j = int(rand() * (nt - 1)); t = rand(); th[j] = 1 - t; th[j + 1] = t
      } else {
        s = 0
        for (i = 0; i < nt; i++) { th[i] = -log(1 - rand()); s += th[i] }
        for (i = 0; i < nt; i++) th[i] /= s
      }
      if (k % 25 == 0) th[0] += 0.01
      for (i = 0; i < nt; i++) line = line sprintf("%.17g%s", th[i], i + 1 < nt ? " " : "")
      print line
    }
  }'
}

check() {
  local name=$1 lo=$2 hi=$3 mode=$4 count=$5
  local table=tables/$name.bin dir=$OUT/$name
  "$MPC" export-c "$table" -o "$dir" 2>/dev/null
  # The compile line of docs/runtime.md, with warnings as errors.
  "$CC" -std=c99 -O2 -ffp-contract=off -Wall -Wextra -pedantic -Werror \
    -I"$dir" examples/c/main.c "$dir/mpc_table.c" -o "$dir/main"
  local nz nt
  nz=$(awk '$2 == "MPC_TABLE_NZ" { print $3 }' "$dir/mpc_table.h")
  nt=$(awk '$2 == "MPC_TABLE_NTHETA" { print $3 }' "$dir/mpc_table.h")
  points "$nz" "$nt" "$lo" "$hi" "$mode" "$count" >"$dir/points.txt"
  "$dir/main" <"$dir/points.txt" >"$dir/c.txt"
  awk -v nz="$nz" '{
    printf "{\"z\":["; for (i = 1; i <= nz; i++) printf "%s%s", $i, (i < nz ? "," : "")
    printf "],\"theta\":["; for (i = nz + 1; i <= NF; i++) printf "%s%s", $i, (i < NF ? "," : "")
    print "]}"
  }' "$dir/points.txt" >"$dir/points.jsonl"
  # Exit 1 when a line is an error (theta off the simplex): those lines are compared too.
  "$MPC" eval "$table" --batch "$dir/points.jsonl" >"$dir/eval.jsonl" 2>/dev/null || true
  # Both answers as "ok REGION U…", "outside" or "error".
  sed -E -e 's/^\{"status":"ok",("piece":[0-9]+,)?"region":([0-9]+),"law":[0-9]+,("zhat":\[[^]]*\],)?"u":\[([^]]*)\].*$/ok \2 \4/' \
    -e 's/^\{"status":"outside".*$/outside/' -e 's/^\{"status":"error".*$/error/' \
    -e 's/,/ /g' "$dir/eval.jsonl" >"$dir/eval.txt"
  awk '{ if ($1 == 0) { $1 = "ok"; print } else if ($1 == 1) print "outside";
         else if ($1 == 2 || $1 == 6) print "error"; else print "status " $1 }' \
    "$dir/c.txt" >"$dir/c_norm.txt"
  paste -d'|' "$dir/eval.txt" "$dir/c_norm.txt" | awk -F'|' -v name="$name" -v n="$count" '
    {
      na = split($1, a, " "); nb = split($2, b, " "); same = (na == nb && a[1] == b[1])
      for (i = 2; same && i <= na; i++) same = (a[i] + 0 == b[i] + 0)
      if (!same) { bad++; if (bad <= 5) printf "c-example: %s point %d: eval \"%s\", C \"%s\"\n", name, NR, $1, $2 > "/dev/stderr" }
      kind[a[1]]++
    }
    END {
      if (NR != n) { printf "c-example: %s: %d answers for %d points\n", name, NR, n > "/dev/stderr"; exit 1 }
      if (bad) { printf "c-example: %s: %d of %d points differ\n", name, bad, n > "/dev/stderr"; exit 1 }
      # A comparison of nothing proves nothing: most points inside, some of every other kind.
      if (kind["ok"] < n / 2 || !kind["outside"] || !kind["error"]) {
        printf "c-example: %s: too few points of a kind (ok %d, outside %d, error %d)\n", name, kind["ok"], kind["outside"], kind["error"] > "/dev/stderr"; exit 1
      }
      printf "c-example: %s: %d points, C = mpc-compile eval at every one (%d inside, %d outside, %d theta refused)\n", name, n, kind["ok"], kind["outside"], kind["error"]
    }'
}

check besselmann_lpv -10 8 simplex 2000
check ur5_aux16_fast_case2 -2 2 edges 2000
