"""Explicit MPC of LPV systems: define, compile, evaluate, simulate and plot from Python.

A thin layer over the Rust crates ``mpc-compile`` and ``mpc-runtime`` (docs/python.md)::

    import numpy as np, lpvmpc
    p = lpvmpc.Problem(A=[A0, A1], B=[B0, B1], state_lower=[-5, -5], state_upper=[5, 5],
                       input_lower=[-1], input_upper=[1], Q=np.eye(2), R=[[0.1]],
                       P=np.eye(2), norm="inf", horizon=3, polya_degree=1, input_degree=1)
    table = lpvmpc.compile(p)
    u = table.evaluate([1.0, -2.0], [0.3, 0.7])
    out = table.evaluate_batch(Z, Theta)          # dict of numpy arrays
    run = lpvmpc.simulate(table, p, [1.0, -2.0], "simplex", steps=30)
    lpvmpc.plot_partition(table); lpvmpc.plot_simulation(run)

The plotting functions need matplotlib (``pip install lpvmpc[plot]``).
"""

from ._native import (
    CompileError,
    OutsideError,
    Problem,
    SignatureError,
    SpecError,
    Table,
    TableError,
    __version__,
    compile,
    keygen,
    simulate,
)
from .plot import plot_partition, plot_simulation

__all__ = [
    "CompileError",
    "OutsideError",
    "Problem",
    "SignatureError",
    "SpecError",
    "Table",
    "TableError",
    "__version__",
    "compile",
    "keygen",
    "plot_partition",
    "plot_simulation",
    "simulate",
]
