import csv
import io

import numpy as np
import pytest

import lpvmpc
from conftest import SPECS, TABLES


def lpv_step(problem, z, u, th):
    A = sum(t * a for t, a in zip(th, problem.A))
    B = sum(t * b for t, b in zip(th, problem.B))
    return A @ z + B @ u


def test_model_run_against_numpy(bess_table, bess_problem):
    rng = np.random.default_rng(1)
    thetas = rng.dirichlet([1, 1], size=25)
    run = lpvmpc.simulate(bess_table, bess_problem, [3.0, -4.0], thetas)
    z, u = run["states"], run["inputs"]
    assert z.shape == (26, 2) and u.shape == (26, 1) and run["theta"].shape == (26, 2)
    assert list(run["status"][:-1]) == ["inside"] * 25 and run["status"][-1] == "end"
    assert np.isnan(u[-1]).all() and np.isnan(run["stage_cost"][-1])
    for k in range(25):
        assert np.array_equal(u[k], bess_table.evaluate(z[k], thetas[k]))
        np.testing.assert_allclose(z[k + 1], lpv_step(bess_problem, z[k], u[k], thetas[k]), rtol=0, atol=1e-12)
        cost = np.abs(z[k]).max() + 0.01 * abs(u[k][0])
        assert run["stage_cost"][k] == pytest.approx(cost, abs=1e-12)
    assert run["total_cost"] == pytest.approx(np.nansum(run["stage_cost"]))
    assert run["clean"] and run["inside"] == 25


def test_model_run_equals_the_cli(tmp, bess_table, bess_problem, cli):
    run = lpvmpc.simulate(bess_table, bess_problem, [3.0, -4.0], "simplex", steps=20, seed=7)
    cli("simulate", SPECS / "besselmann_lpv.toml", TABLES / "besselmann_lpv.bin", "--z0=3,-4",
        "--theta-random", "simplex", "--steps", 20, "--seed", 7, "-o", tmp / "run.csv")
    rows = list(csv.DictReader(io.StringIO((tmp / "run.csv").read_text())))
    assert len(rows) == len(run["k"])
    for i, r in enumerate(rows):
        assert [float(r["z1"]), float(r["z2"])] == list(run["states"][i])
        assert r["status"] == run["status"][i]
        if r["u1"]:
            assert float(r["u1"]) == run["inputs"][i][0]


def test_python_plant_function(bess_table, bess_problem):
    thetas = np.tile([0.25, 0.75], (15, 1))
    calls = []

    def plant(z, u, th, k):
        calls.append(k)
        return lpv_step(bess_problem, z, u, th)

    model = lpvmpc.simulate(bess_table, bess_problem, [2.0, 2.0], [0.25, 0.75], steps=15)
    own = lpvmpc.simulate(bess_table, bess_problem, [2.0, 2.0], thetas, plant=plant)
    assert calls == list(range(15))
    np.testing.assert_allclose(own["states"], model["states"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(own["stage_cost"], model["stage_cost"], rtol=0, atol=1e-12)
    assert list(own["status"]) == list(model["status"])


def test_leaving_the_table_ends_the_run(bess_table, bess_problem):
    run = lpvmpc.simulate(bess_table, bess_problem, [3.0, 3.0], [0.5, 0.5], steps=10,
                          plant=lambda z, u, th, k: z * 3.0)
    assert run["status"][-1] == "outside" and not run["clean"]
    assert run["outside"] == 1 and np.isnan(run["inputs"][-1]).all()


def test_bad_input(bess_table, bess_problem, di_problem):
    th = np.full((5, 2), 0.5)
    with pytest.raises(ValueError, match="z0"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0], th)
    with pytest.raises(ValueError, match="z0"):
        lpvmpc.simulate(bess_table, bess_problem, [np.nan, 1.0], th)
    bad = th.copy()
    bad[3] = [0.9, 0.5]
    with pytest.raises(ValueError, match="step 3"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], bad)
    with pytest.raises(ValueError, match="step 3"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], bad, plant=lambda z, u, t, k: z)
    with pytest.raises(ValueError, match="not built from this problem"):
        lpvmpc.simulate(bess_table, di_problem, [1.0, 1.0], th)
    with pytest.raises(ValueError, match="steps"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], [0.5, 0.5])
    with pytest.raises(ValueError, match="theta_sequence"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], "sometimes", steps=3)
    with pytest.raises(ValueError, match="disturbance"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], th, disturbance="random")
    with pytest.raises(ValueError, match="plant"):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], th, plant=lambda z, u, t, k: [1.0])

    class Boom(Exception):
        pass

    def plant(z, u, t, k):
        raise Boom()

    with pytest.raises(Boom):
        lpvmpc.simulate(bess_table, bess_problem, [1.0, 1.0], th, plant=plant)
