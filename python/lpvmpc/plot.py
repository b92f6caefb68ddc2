"""Plots of a table's partition and of a simulated run (matplotlib, an optional dependency)."""

from __future__ import annotations

from typing import Any, Optional, Sequence


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "lpvmpc plots need matplotlib: pip install matplotlib (or lpvmpc[plot])"
        ) from e
    return plt


def plot_partition(
    table,
    piece: int = 0,
    space: str = "zhat",
    theta: Optional[Sequence[float]] = None,
    ax=None,
    cmap: str = "tab20",
    edgecolor: str = "k",
    linewidth: float = 0.3,
):
    """Draw the partition of a table, one colour per law (as ``mpc-compile plot``).

    ``space="zhat"`` draws the regions of scheduling piece ``piece`` as stored (over ẑ);
    ``space="z"`` draws them over the state z at the scheduling parameter ``theta``
    (z lies in a region when A(θ) z + f(θ) does; the piece is the one θ selects).
    For nz > 2 the plane is ẑ1 × ẑ2 with the other coordinates 0. Returns the axes.
    """
    plt = _pyplot()
    from matplotlib.collections import PolyCollection

    data = table.partition_polygons(piece=piece, space=space, theta=theta)
    if ax is None:
        _, ax = plt.subplots()
    polys = [v for (_, _, v) in data["polygons"]]
    laws = [law for (_, law, _) in data["polygons"]]
    colours = plt.get_cmap(cmap)
    n = max(getattr(colours, "N", 20), 1)
    coll = PolyCollection(
        polys,
        facecolors=[colours(law % n) for law in laws],
        edgecolors=edgecolor,
        linewidths=linewidth,
    )
    ax.add_collection(coll)
    x0, x1, y0, y1 = data["view"]
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel(data["x_label"])
    if data["y_label"] is not None:
        ax.set_ylabel(data["y_label"])
    ax.set_title(data["title"])
    return ax


def plot_simulation(result: dict, axes: Optional[Any] = None, title: Optional[str] = None):
    """Draw a run of :func:`lpvmpc.simulate`: states, inputs, θ and stage cost over k.

    Returns the figure (a new one with four panels unless ``axes`` gives four axes).
    """
    plt = _pyplot()
    import numpy as np

    k = np.asarray(result["k"])
    if axes is None:
        fig, axes = plt.subplots(4, 1, sharex=True, figsize=(7, 8))
    else:
        fig = axes[0].figure
    panels = [
        ("states", "z"),
        ("inputs", "u"),
        ("theta", "θ"),
    ]
    for ax, (key, sym) in zip(axes[:3], panels):
        data = np.asarray(result[key])
        for j in range(data.shape[1]):
            ax.step(k, data[:, j], where="post", label=f"{sym}{j + 1}")
        ax.set_ylabel(sym)
        if data.shape[1]:
            ax.legend(loc="upper right", fontsize="small")
    axes[3].step(k, result["stage_cost"], where="post", color="k")
    axes[3].set_ylabel("stage cost")
    axes[3].set_xlabel("k")
    bad = [i for i, s in enumerate(result["status"]) if s in ("outside", "infeasible", "fallback")]
    for ax in axes:
        for i in bad:
            ax.axvline(k[i], color="r", alpha=0.3)
    if title:
        axes[0].set_title(title)
    return fig
