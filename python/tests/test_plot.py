import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import lpvmpc


def test_plot_partition_zhat_and_z(tmp, bess_table):
    ax = lpvmpc.plot_partition(bess_table)
    (coll,) = ax.collections
    assert len(coll.get_paths()) == bess_table.region_count
    ax.figure.savefig(tmp / "p.png")
    assert (tmp / "p.png").stat().st_size > 1000
    data = bess_table.partition_polygons(space="z", theta=[0.3, 0.7])
    assert len(data["polygons"]) == bess_table.region_count
    ax = lpvmpc.plot_partition(bess_table, space="z", theta=[0.3, 0.7])
    assert ax.get_xlabel() != ""
    # Over z at θ, a region's polygon is where A(θ) z lies in the region's H ẑ <= k.
    A = 0.3 * np.array([[0.85, 0.0], [0.25, 0.65]]) + 0.7 * np.array([[0.85, 0.0], [-0.3, 0.65]])
    regions = bess_table.regions()
    for r, law, vh in bess_table.partition_polygons()["polygons"]:
        assert np.all(regions[r]["H"] @ vh.T <= regions[r]["k"][:, None] + 1e-7), r
    for r, law, vz in data["polygons"]:
        assert regions[r]["law"] == law
        for z in (vz.mean(axis=0), *vz):
            zhat = A @ z
            assert np.all(regions[r]["H"] @ zhat <= regions[r]["k"] + 1e-7), (r, z)


def test_plot_partition_bad_arguments(bess_table):
    with pytest.raises(ValueError, match="theta"):
        lpvmpc.plot_partition(bess_table, space="z")
    with pytest.raises(ValueError, match="space"):
        lpvmpc.plot_partition(bess_table, space="x")
    with pytest.raises(ValueError, match="simplex"):
        lpvmpc.plot_partition(bess_table, space="z", theta=[0.9, 0.9])
    with pytest.raises(IndexError):
        lpvmpc.plot_partition(bess_table, piece=3)


def test_plot_simulation(tmp, bess_table, bess_problem):
    run = lpvmpc.simulate(bess_table, bess_problem, [3.0, -4.0], "simplex", steps=10)
    fig = lpvmpc.plot_simulation(run, title="run")
    assert len(fig.axes) == 4
    fig.savefig(tmp / "s.png")
    assert (tmp / "s.png").stat().st_size > 1000
