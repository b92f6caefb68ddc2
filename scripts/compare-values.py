#!/usr/bin/env python3
"""Compare the first-stage values of two tables of one problem at random (z, θ).

    scripts/compare-values.py SPEC EXACT.bin APPROX.bin [--samples 2000] [--seed 1]

z is uniform in the spec's state box ([state] lower/upper), θ uniform on the simplex. Both
tables are evaluated by `mpc-compile eval --batch`. Printed: how many points each table
holds, the points the exact table holds and the approximate one does not (its feasible set is
an inner approximation), and over the points both hold the largest and mean of
`value_approx − value_exact` (absolute, and relative to the exact value). Used by
docs/benchmarks.md ("Approximate DP past two states") to hold the measured excess against the
certified one.
"""

import argparse
import json
import random
import subprocess
import sys
import tomllib
from pathlib import Path

BIN = Path(__file__).resolve().parent.parent / "target" / "release" / "mpc-compile"


def evaluate(table, lines):
    out = subprocess.run(
        [str(BIN), "eval", str(table), "--batch", "-"],
        input="".join(lines),
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode not in (0, 1):
        sys.exit(f"eval {table}: {out.stderr.strip()}")
    return [json.loads(l) for l in out.stdout.splitlines()]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec")
    ap.add_argument("exact")
    ap.add_argument("approx")
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    spec = tomllib.loads(Path(args.spec).read_text())
    lo, hi = spec["state"]["lower"], spec["state"]["upper"]
    ntheta = len(spec["system"]["A"])
    rng = random.Random(args.seed)
    lines = []
    for _ in range(args.samples):
        z = [rng.uniform(a, b) for a, b in zip(lo, hi)]
        e = [rng.expovariate(1.0) for _ in range(ntheta)]
        theta = [v / sum(e) for v in e]
        lines.append(json.dumps({"z": z, "theta": theta}) + "\n")
    exact = evaluate(args.exact, lines)
    approx = evaluate(args.approx, lines)
    both, only_exact, only_approx = [], 0, 0
    for x, y in zip(exact, approx):
        ok_x, ok_y = x.get("status") == "ok", y.get("status") == "ok"
        if ok_x and ok_y:
            both.append((x["value"], y["value"]))
        elif ok_x:
            only_exact += 1
        elif ok_y:
            only_approx += 1
    print(f"samples {args.samples}: exact holds {len(both) + only_exact}, "
          f"approximate holds {len(both) + only_approx}")
    print(f"held by the exact table only: {only_exact}; by the approximate only: {only_approx}")
    if both:
        gaps = [b - a for a, b in both]
        rel = [(b - a) / a for a, b in both if a > 1e-9]
        print(f"value_approx - value_exact over {len(both)} points: max {max(gaps):.4e}, "
              f"mean {sum(gaps) / len(gaps):.4e}, min {min(gaps):.4e}")
        if rel:
            print(f"relative: max {max(rel):.4e}, mean {sum(rel) / len(rel):.4e}")


if __name__ == "__main__":
    main()
