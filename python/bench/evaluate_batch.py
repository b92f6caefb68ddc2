"""Benchmark of Table.evaluate_batch (one core): evaluations per second on a stored table.

    python python/bench/evaluate_batch.py [TABLE] [N]

Default: tables/besselmann_lpv.bin, N = 1 000 000 states drawn uniformly in the spec's state
box [-10, 8]^2 with θ uniform on the simplex (a fresh θ per row); the best of 5 runs is
printed, with the share of states inside the table. A benchmark, not a test.
"""

import pathlib
import platform
import sys
import time

import numpy as np

import lpvmpc

root = pathlib.Path(__file__).resolve().parents[2]
path = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else root / "tables" / "besselmann_lpv.bin"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000
table = lpvmpc.Table.load(path)
rng = np.random.default_rng(0)
Z = rng.uniform(-10.0, 8.0, size=(n, table.nz))
Theta = rng.dirichlet(np.ones(table.ntheta), size=n)
best = float("inf")
for _ in range(5):
    t0 = time.perf_counter()
    out = table.evaluate_batch(Z, Theta)
    best = min(best, time.perf_counter() - t0)
inside = np.count_nonzero(out["status"] == 0) / n
print(f"{path.name}: {table.region_count} regions, {n} evaluations in {best:.3f} s "
      f"= {n / best / 1e6:.2f} million/s on one core ({inside:.1%} inside); "
      f"{platform.machine()}, {platform.python_implementation()} {platform.python_version()}")
