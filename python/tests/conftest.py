"""Shared fixtures of the lpvmpc tests: paths into the repository, the mpc-compile binary
(the CLI the Python results are compared with) and small problems."""

import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import lpvmpc

ROOT = pathlib.Path(__file__).resolve().parents[2]
TABLES = ROOT / "tables"
SPECS = TABLES / "specs"


def cli_path() -> pathlib.Path:
    """The mpc-compile binary: $MPC_COMPILE, else target/release/mpc-compile (make
    python-test builds it); a missing binary is a failure, not a skip."""
    env = os.environ.get("MPC_COMPILE")
    p = pathlib.Path(env) if env else ROOT / "target" / "release" / "mpc-compile"
    if not p.is_file():
        pytest.fail(f"mpc-compile binary not found at {p}: run `cargo build --release -p mpc-compile` or set MPC_COMPILE")
    return p


@pytest.fixture
def cli():
    path = cli_path()

    def run(*args, check=True):
        r = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"mpc-compile {' '.join(map(str, args))} failed ({r.returncode}): {r.stderr}")
        return r

    return run


def double_integrator(**overrides):
    """The double integrator with a varying input gain (θ between gains 1 and 0.5)."""
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    kw = dict(
        A=[A, A],
        B=[np.array([[0.0], [1.0]]), np.array([[0.0], [0.5]])],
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
        input_degree=1,
    )
    kw.update(overrides)
    return lpvmpc.Problem(**kw)


@pytest.fixture
def di_problem():
    return double_integrator()


@pytest.fixture(scope="session")
def di_table():
    return lpvmpc.compile(double_integrator())


@pytest.fixture(scope="session")
def bess_problem():
    return lpvmpc.Problem.from_toml(SPECS / "besselmann_lpv.toml")


@pytest.fixture(scope="session")
def bess_table():
    return lpvmpc.Table.load(TABLES / "besselmann_lpv.bin")


@pytest.fixture
def tmp(tmp_path):
    yield tmp_path
    shutil.rmtree(tmp_path, ignore_errors=True)
