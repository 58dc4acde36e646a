"""The model-input figure (the paper's Fig. 3b): one decision as the network sees it.

See docs/design.md#experiments-and-outputs.

The left panel is the deciding robot's goal frame over [-r_com, r_com]^2 (+x toward its
goal): its own local map, the 7 x 7 grid of cells 0..48 whose indices feed GIWT's
positional embedding, and its neighbours marked at their positions with their cells
shaded. The panels on the right give every node's two map channels (occupied above,
observed free below), each map centred on its robot and oriented like node 0's.

The decision shown is the first graph with the most nodes of a saved split, so the choice
depends on the file alone.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from giwt.config.base import GRID_CELLS  # noqa: E402
from giwt.data.store import GraphStore  # noqa: E402
from giwt.report.figures import (  # noqa: E402
    NEIGHBOUR_COLOUR,
    OBSTACLE_COLOUR,
    TEXT_WIDTH,
    save_figure,
    set_paper_style,
)

#: Cell colours of a composite map: unobserved white, observed free pale blue, occupied dark.
MAP_COLOURS = ListedColormap(["#ffffff", "#cfe3f5", "#222222"])
GRID_COLOUR = "#d62728"  # red, as the paper's grid
#: The two channels of a local map, with the colour map of each channel's panels.
CHANNELS = ("occupied", "observed free")
CHANNEL_MAPS = (ListedColormap(["#ffffff", "#222222"]), ListedColormap(["#ffffff", "#5b9bd5"]))


def widest_graph(store: GraphStore) -> int:
    """Index of the first graph with the most nodes (deterministic: the file decides)."""
    if len(store) == 0:
        raise ValueError("model input figure: the split holds no graphs")
    return int(np.argmax(np.diff(np.asarray(store.node_ptr))))


def composite(maps: np.ndarray) -> np.ndarray:
    """(2, S, S) occupied/free channels -> (S, S) codes: 0 unknown, 1 free, 2 occupied."""
    return np.where(maps[0] > 0, 2, np.where(maps[1] > 0, 1, 0))


def cell_origin(cell: int, half_width: float) -> tuple[float, float]:
    """Lower-left corner [m] of grid cell ``cell`` (row * 7 + col over [-h, h]^2, h the
    grid's half width, comm.r_com).
    """
    size = 2.0 * half_width / GRID_CELLS
    row, col = divmod(int(cell), GRID_CELLS)
    return -half_width + col * size, -half_width + row * size


def _show_map(ax, image: np.ndarray, half: float, cmap, vmax: int) -> None:
    ax.imshow(
        image,
        origin="lower",
        extent=(-half, half, -half, half),
        cmap=cmap,
        vmin=0,
        vmax=vmax,
        interpolation="nearest",
    )
    ax.set_xticks([])
    ax.set_yticks([])
    ax.grid(False)


def plot_model_input(
    split: str | os.PathLike, stem: str | os.PathLike, formats: Sequence[str] | None = None
) -> dict:
    """Draw one decision's goal-frame local maps with the 7 x 7 cell grid (paper Fig. 3b).

    Args:
        split: a saved split (``GraphStore`` ``.npz``, e.g. ``data/datasets/ds4/r2.5/test.npz``).
        stem: output path without the extension.
        formats: see :func:`giwt.report.figures.save_figure`.

    Returns:
        ``{"graph", "robots": node robot ids, "positions": (n - 1, 2) neighbour positions
        in the goal frame [m], "cells": the neighbours' marked cells, "label", "paths"}``.
    """
    store = GraphStore.load(split)
    g = widest_graph(store)
    data = store[g]
    maps = data.x.numpy()
    grid = float(store.attrs["r_com"])  # [m] the cell grid's half width (comm.r_com)
    res = float(store.attrs["resolution"])
    half = (maps.shape[-1] // 2 + 0.5) * res  # [m] the image's half width, pixel edges
    robots = np.asarray(store.robot_ids[store.node_ptr[g] : store.node_ptr[g + 1]]).tolist()
    dist, bearing = data.dist.numpy().astype(float), data.bearing.numpy().astype(float)
    pos = np.stack([dist * np.cos(bearing), dist * np.sin(bearing)], axis=1)  # [m] goal frame
    cells = [int(c) for c in data.cell.numpy()[1:]]
    label = "left" if int(data.y) == 0 else "right"
    n = maps.shape[0]

    set_paper_style()
    fig = plt.figure(figsize=(TEXT_WIDTH, 3.2))
    outer = fig.add_gridspec(1, 2, width_ratios=[1.15, max(n, 2) * 0.55], wspace=0.12)
    ax = fig.add_subplot(outer[0])
    _show_map(ax, composite(maps[0]), half, MAP_COLOURS, 2)
    size = 2.0 * grid / GRID_CELLS
    for c in cells:
        ax.add_patch(
            Rectangle(
                cell_origin(c, grid),
                size,
                size,
                fc=NEIGHBOUR_COLOUR,
                alpha=0.3,
                ec="none",
                zorder=2,
            )
        )
    for k in range(GRID_CELLS + 1):
        v = -grid + k * size
        ax.plot([v, v], [-grid, grid], color=GRID_COLOUR, lw=0.6, zorder=3)
        ax.plot([-grid, grid], [v, v], color=GRID_COLOUR, lw=0.6, zorder=3)
    for c in range(GRID_CELLS * GRID_CELLS):
        x0, y0 = cell_origin(c, grid)
        ax.text(
            x0 + 0.06 * size,
            y0 + 0.06 * size,
            str(c),
            fontsize=4,
            color=GRID_COLOUR,
            ha="left",
            va="bottom",
            zorder=4,
        )
    ax.scatter(
        [0.0],
        [0.0],
        s=28,
        color="#d62728",
        edgecolor="k",
        lw=0.5,
        zorder=5,
        label=f"robot {robots[0]} (node 0, cell 24)",
    )
    if len(pos):
        ax.scatter(
            pos[:, 0],
            pos[:, 1],
            s=22,
            color=NEIGHBOUR_COLOUR,
            edgecolor="k",
            lw=0.5,
            zorder=5,
            label="neighbours (cells shaded)",
        )
        for k, (x, y) in enumerate(pos):
            ax.annotate(
                str(k + 1), (x, y), xytext=(3, 3), textcoords="offset points", fontsize=6, zorder=6
            )
    ax.annotate(
        "",
        xy=(0.9 * grid, 0.0),
        xytext=(0.25 * grid, 0.0),
        zorder=5,
        arrowprops={"arrowstyle": "->", "color": "k", "lw": 0.8},
    )
    ax.text(0.45 * grid, -0.04 * grid, "to goal", fontsize=6, ha="center", va="top", zorder=6)
    ax.set_xlim(-max(half, grid), max(half, grid))
    ax.set_ylim(-max(half, grid), max(half, grid))
    ax.set_aspect("equal")
    ax.set_title(f"goal frame of node 0\n7 x 7 cells over $\\pm${grid:g} m, expert: {label}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=1)

    inner = outer[1].subgridspec(2, n, wspace=0.05, hspace=0.08)
    for k in range(n):
        for ch, cmap in enumerate(CHANNEL_MAPS):
            sub = fig.add_subplot(inner[ch, k])
            _show_map(sub, maps[k, ch], half, cmap, 1)
            sub.add_patch(
                Rectangle(
                    (-half, -half), 2 * half, 2 * half, fill=False, ec=OBSTACLE_COLOUR, lw=0.5
                )
            )
            if ch == 0:
                cell = 24 if k == 0 else cells[k - 1]
                sub.set_title(f"node {k}\nrobot {robots[k]}, cell {cell}", fontsize=6)
            if k == 0:
                sub.set_ylabel(CHANNELS[ch], fontsize=6)
    return {
        "graph": g,
        "robots": robots,
        "positions": pos,
        "cells": cells,
        "label": label,
        "paths": save_figure(fig, stem, formats),
    }
