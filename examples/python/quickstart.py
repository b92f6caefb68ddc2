"""Quickstart of the lpvmpc Python package (docs/python.md).

The double integrator whose input gain varies between 1 and 0.5 with a measured scheduling
parameter θ: defined with numpy, compiled into an explicit LPV-MPC table, verified,
evaluated on a grid, simulated in closed loop and plotted. If PPOPT is installed, the robust
(θ-free) version of the same problem is also solved with PPOPT and compared.

    python examples/python/quickstart.py [OUTPUT_DIR]      (default /tmp/lpvmpc-quickstart)
"""

import logging
import multiprocessing
import os
import pathlib
import sys
import time

import numpy as np

import lpvmpc

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/lpvmpc-quickstart")
out.mkdir(parents=True, exist_ok=True)
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")

# z+ = A z + B(θ) u with B(θ) = θ1 [0, 1]' + θ2 [0, 0.5]': one matrix per vertex of Θ.
A = np.array([[1.0, 1.0], [0.0, 1.0]])
B1, B2 = np.array([[0.0], [1.0]]), np.array([[0.0], [0.5]])
common = dict(
    A=[A, A],
    B=[B1, B2],
    state_lower=[-5, -5],
    state_upper=[5, 5],
    input_lower=[-1],
    input_upper=[1],
    Q=np.eye(2),
    R=[[0.1]],
    P=np.eye(2),
    norm="inf",
    horizon=3,
    polya_degree=1,
)
problem = lpvmpc.Problem(name="double_integrator_lpv", input_degree=1, **common)
print(problem)
print(f"cost_bound (the rule of docs/spec.md): {problem.cost_bound}")

t0 = time.perf_counter()
table = lpvmpc.compile(problem)
t_lpv = time.perf_counter() - t0
print(f"compiled: {table.region_count} regions, {table.law_count} laws in {t_lpv:.3f} s")
table.save(out / "double_integrator_lpv.bin")
(out / "double_integrator_lpv.toml").write_text(problem.to_toml())

report = table.verify(problem, samples=500)
print(f"verify: passed = {report['passed']}")

print("u at z = (2, -1), θ = (0.3, 0.7):", table.evaluate([2.0, -1.0], [0.3, 0.7]))

# The whole state box on a grid, at one θ, in one call.
g = np.linspace(-5, 5, 41)
Z = np.array([(x, y) for x in g for y in g])
batch = table.evaluate_batch(Z, [0.3, 0.7])
print(f"grid: {np.count_nonzero(batch['status'] == 0)} of {len(Z)} states inside the table")

run = lpvmpc.simulate(table, problem, [4.0, -2.0], "simplex", steps=25, seed=1)
print(f"closed loop: {run['inside']} steps inside, total cost {run['total_cost']:.3f}, "
      f"final state {run['states'][-1]}")

try:
    import matplotlib

    matplotlib.use("Agg")
    lpvmpc.plot_partition(table).figure.savefig(out / "partition_zhat.png", dpi=120)
    lpvmpc.plot_partition(table, space="z", theta=[0.3, 0.7]).figure.savefig(
        out / "partition_z.png", dpi=120)
    lpvmpc.plot_simulation(run, title="double integrator, θ uniform").savefig(
        out / "simulation.png", dpi=120)
    print(f"plots in {out}")
except ImportError:
    print("matplotlib is not installed: no plots (pip install matplotlib)")


# --- Side by side with PPOPT on the robust (θ-free) problem --------------------------------
try:
    from ppopt.mpqp_program import MPQP_Program
    from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp
except ImportError:
    print("PPOPT is not installed: the side-by-side with PPOPT is skipped (pip install ppopt)")
    sys.exit(0)

from itertools import product

from scipy.optimize import linprog

# This toolchain: the same problem with an input that does not depend on θ.
robust = lpvmpc.Problem(name="double_integrator_robust", input_degree=0, **common)
t0 = time.perf_counter()
robust_table = lpvmpc.compile(robust)
t_rob = time.perf_counter() - t0

# PPOPT: the open-loop robust problem built by hand, parameter z0 (the usual linear-programming
# form of min-max MPC with ∞-norms: one epigraph per step over every vertex sequence s).
# Decision x = (u_0..u_{N-1}, e_1..e_N, r_0..r_{N-1}); minimise Σ e_k + Σ r_k with
# e_k >= ±(Q z_k(s))_i for every s (P at k = N), r_k >= ±(R u_k), z_k(s) in Z, u_k in U.
N, nz = 3, 2
seqs = list(product(range(2), repeat=N))
Bs = [B1, B2]
nvar = 3 * N
iu, ie, ir = 0, N, 2 * N
rows, rhs, F = [], [], []


def state_map(s, k):
    """z_k(s) = Mz z0 + Mu u: (Mz, Mu)."""
    Mz = np.linalg.matrix_power(A, k)
    Mu = np.zeros((nz, N))
    for j in range(k):
        Mu[:, j:j + 1] = np.linalg.matrix_power(A, k - 1 - j) @ Bs[s[j]]
    return Mz, Mu


def add(coeffs, b, f):
    rows.append(coeffs)
    rhs.append(b)
    F.append(f)


for k in range(1, N + 1):
    # z_k depends on the first k vertices only: one row set per distinct prefix.
    for s in sorted({q[:k] for q in seqs}):
        Mz, Mu = state_map(s, k)
        for sign in (1.0, -1.0):
            for i in range(nz):  # Q = P = I
                c = np.zeros(nvar)
                c[iu:iu + N] = sign * Mu[i]
                c[ie + k - 1] = -1.0
                add(c, 0.0, -sign * Mz[i])
                c = np.zeros(nvar)
                c[iu:iu + N] = sign * Mu[i]
                add(c, 5.0, -sign * Mz[i])  # |z_k,i| <= 5 (Z_T = Z)
for k in range(N):
    for sign in (1.0, -1.0):
        c = np.zeros(nvar)
        c[iu + k] = sign * 0.1
        c[ir + k] = -1.0
        add(c, 0.0, np.zeros(nz))
        c = np.zeros(nvar)
        c[iu + k] = sign
        add(c, 1.0, np.zeros(nz))  # |u_k| <= 1
Aineq, b, Fm = np.array(rows), np.array(rhs).reshape(-1, 1), np.array(F)
cost = np.zeros((nvar, 1))
cost[ie:] = 1.0
A_t = np.vstack([np.eye(nz), -np.eye(nz)])
b_t = np.full((2 * nz, 1), 5.0)
# PPOPT's mpLP path stalls or fails on this degenerate LP (graph: no end within 10 min;
# geometric: an exception), so it gets the usual workaround: the mpQP with a small Hessian
# 1e-4 I. It runs in a child process with a time budget (PPOPT_SECONDS, default 300 s).
budget = float(os.environ.get("PPOPT_SECONDS", "300"))

# Coverage on the grid: states where the open-loop robust LP is feasible (solved directly),
# and which of them each explicit solution covers.
feasible = [i for i, z0 in enumerate(Z)
            if linprog(cost.ravel(), A_ub=Aineq, b_ub=(b + Fm @ z0[:, None]).ravel(),
                       bounds=[(None, None)] * nvar, method="highs").status == 0]


def ppopt_run(queue):
    t0 = time.perf_counter()
    mpqp = MPQP_Program(Aineq, b, cost, np.zeros((nvar, nz)), 1e-4 * np.eye(nvar), A_t, b_t, Fm)
    sol = solve_mpqp(mpqp, mpqp_algorithm.graph)
    seconds = time.perf_counter() - t0
    covered = sum(sol.evaluate(Z[i].reshape(-1, 1)) is not None for i in feasible)
    queue.put((seconds, len(sol.critical_regions), covered))


ctx = multiprocessing.get_context("fork")
queue = ctx.Queue()
child = ctx.Process(target=ppopt_run, args=(queue,))
child.start()
child.join(budget)
if child.is_alive():
    child.terminate()
    child.join()
    ppopt_line = f"  PPOPT (open-loop mpQP): no solution within {budget:.0f} s (stopped)"
else:
    try:
        seconds, regions, covered = queue.get(timeout=5)
        ppopt_line = (f"  PPOPT (open-loop mpQP, {regions} regions): {seconds:.3f} s, "
                      f"covers {covered} of {len(feasible)}")
    except Exception:
        ppopt_line = f"  PPOPT (open-loop mpQP): failed (exit code {child.exitcode})"

ours = robust_table.evaluate_batch(Z, [0.5, 0.5])  # θ-free: any θ gives the same law
ours_cov = sum(ours["status"][i] == 0 for i in feasible)
print()
print("robust (θ-free) problem, grid of", len(Z), "states,", len(feasible),
      "feasible for the open-loop robust LP:")
print(ppopt_line)
print(f"  lpvmpc (robust DP, {robust_table.region_count} regions): {t_rob:.3f} s, "
      f"covers {ours_cov} of {len(feasible)}, and "
      f"{np.count_nonzero(ours['status'] == 0)} of all {len(Z)} grid states")
