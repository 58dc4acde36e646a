"""Paper figures: one style, atomic deterministic saving, and the plots.

See docs/design.md#experiments-and-outputs.

Every plot function reads saved results (CSV, JSON, scene files), draws one figure in the
shared paper style, writes ``<stem>.pdf`` and ``<stem>.png`` and returns a small summary
dict of what it drew (for the tests and the logs). The matplotlib Agg backend is selected
before pyplot is imported, so the module works on a headless machine.

The trajectory figure lives in :mod:`giwt.report.trajectories`; the t-SNE figure in
:mod:`giwt.report.tsne`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from giwt.registry import POLICY_TABLE, labels, model_labels  # noqa: E402
from giwt.utils import atomic_path  # noqa: E402
from giwt.world import Box, Scene  # noqa: E402

#: One colour per turn policy / model (from the policy table of :mod:`giwt.registry`),
#: the oracle last. Blue, green and red are kept free for the trajectory figure's
#: teammates, neighbours and start/goal.
PALETTE = {p.name: p.colour for p in sorted(POLICY_TABLE, key=lambda p: p.kind == "oracle")}
#: Label colours of the t-SNE figure, as in the paper's Fig. 5: blue left, red right.
LABEL_COLOURS = {0: "#1f5fbf", 1: "#d62728"}
LABEL_NAMES = {0: "left", 1: "right"}
OBSTACLE_COLOUR = "0.55"
NEIGHBOUR_COLOUR = "#2ca02c"
TEAM_COLOUR = "#4a7fd6"
#: Mode trace letters in plotting order (giwt.sim.episode.TRACE_LETTERS, grouped).
MODE_ORDER = "SABCDEFWGUI"
MODE_COLOURS = {
    "S": "#bbbbbb",
    "A": "#8da0cb",
    "B": "#66c2a5",
    "C": "#1f5fbf",
    "D": "#d62728",
    "E": "#7fa6e6",
    "F": "#f08a8b",
    "W": "#e5c494",
    "G": "#2ca02c",
    "U": "#000000",
    "I": "#eeeeee",
}
MODE_NAMES = {
    "S": "standby",
    "A": "turn to goal",
    "B": "move to goal",
    "C": "turn left",
    "D": "turn right",
    "E": "follow (left)",
    "F": "follow (right)",
    "W": "waiting",
    "G": "reached",
    "U": "unreachable",
    "I": "inactive",
}
MAP_TYPE_NAMES = {"A": "boxes", "B": "cylinders", "C": "mixed"}
#: Figure widths [in]: one column and the full text width of a two-column paper.
COLUMN_WIDTH, TEXT_WIDTH = 3.5, 7.2
DPI = 200


def label_of(name: str) -> str:
    """Display name of a policy or model (``giwt`` -> ``GIWT``)."""
    return labels().get(name, name)


def colour_of(name: str) -> str:
    """Palette colour of a policy or model; unknown names get a neutral dark grey."""
    return PALETTE.get(name, "#333333")


def set_paper_style() -> None:
    """Seaborn ``paper`` theme with serif fonts and embedded TrueType glyphs.

    The font is matplotlib's bundled DejaVu Serif, so figures look (and are) the same on
    every machine.
    """
    import seaborn as sns

    sns.set_theme(
        context="paper",
        style="whitegrid",
        palette=list(PALETTE.values()),
        font="serif",
        rc={
            "font.serif": ["DejaVu Serif"],
            "mathtext.fontset": "dejavuserif",
            "font.size": 8,
            "axes.titlesize": 8,
            "axes.labelsize": 8,
            "xtick.labelsize": 7,
            "ytick.labelsize": 7,
            "legend.fontsize": 7,
            "legend.frameon": False,
            "lines.linewidth": 1.2,
            "lines.markersize": 4,
            "axes.grid": True,
            "grid.linewidth": 0.5,
            "savefig.dpi": DPI,
            "figure.dpi": 100,
            "pdf.fonttype": 42,
            "ps.fonttype": 42,
            "svg.hashsalt": "giwt",
            "path.simplify": False,
        },
    )


def figure_paths(stem: str | os.PathLike, formats: Sequence[str]) -> list[Path]:
    """``stem.pdf``, ``stem.png``, ... (a dot inside ``stem`` is kept, not replaced)."""
    return [Path(f"{os.fspath(stem)}.{fmt}") for fmt in formats]


def save_figure(fig, stem: str | os.PathLike, formats: Sequence[str] | None = None) -> list[Path]:
    """Write ``fig`` as ``stem.<fmt>`` for each format, atomically, then close it.

    Creation dates and the producing software are left out of the files' metadata, so
    the same figure gives the same bytes on every run.

    Args:
        fig: a matplotlib figure.
        stem: output path without the extension.
        formats: file formats (``report.formats``); required, None is refused.

    Returns:
        The written paths, in the order of ``formats``.
    """
    if formats is None:
        raise ValueError("save_figure: no formats given; pass report.formats of the config")
    metadata = {
        "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None},
        "png": {"Software": None},
        "svg": {"Date": None, "Creator": None},
    }
    paths = figure_paths(stem, formats)
    try:
        for fmt, path in zip(formats, paths, strict=True):
            with atomic_path(path) as tmp:
                fig.savefig(
                    tmp,
                    format=fmt,
                    metadata=metadata.get(fmt),
                    dpi=DPI,
                    bbox_inches="tight",
                    pad_inches=0.02,
                )
    finally:
        plt.close(fig)
    return paths


# --------------------------------------------------------------------------- maps
def box_corners(box: Box) -> np.ndarray:
    """(4, 2) corners [m] of a box obstacle, counter-clockwise."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    hx, hy = box.size[0] / 2, box.size[1] / 2
    local = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
    return np.asarray(box.center) + local @ np.array([[c, s], [-s, c]])


def draw_scene(ax, scene: Scene, robots: bool = False) -> None:
    """Obstacles (grey), the map border and, when ``robots``, every start and goal.

    Axes are in metres with equal aspect over the whole map.
    """
    for o in scene.obstacles:
        if isinstance(o, Box):
            ax.add_patch(
                Polygon(box_corners(o), closed=True, fc=OBSTACLE_COLOUR, ec="none", zorder=1)
            )
        else:
            ax.add_patch(Circle(o.center, o.radius, fc=OBSTACLE_COLOUR, ec="none", zorder=1))
    w, h = scene.size
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, ec="0.2", lw=1.0, zorder=2))
    if robots and scene.robots:
        starts = np.array([r.start for r in scene.robots], dtype=float)
        goals = np.array([r.goal for r in scene.robots], dtype=float)
        for (sx, sy), (gx, gy) in zip(starts, goals, strict=True):
            ax.plot([sx, gx], [sy, gy], ls=":", lw=0.5, color="0.4", zorder=2)
        ax.scatter(starts[:, 0], starts[:, 1], s=9, color=TEAM_COLOUR, zorder=3, label="start")
        ax.scatter(
            goals[:, 0], goals[:, 1], s=22, marker="*", color="#d62728", zorder=3, label="goal"
        )
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(0, w + 1e-9, 5))
    ax.set_yticks(np.arange(0, h + 1e-9, 5))
    ax.grid(False)


def plot_scene_gallery(
    scene_files: Mapping[str, str | os.PathLike],
    stem: str | os.PathLike,
    formats: Sequence[str] | None = None,
) -> dict:
    """One example map per type (A boxes, B cylinders, C mixed) with starts and goals.

    Args:
        scene_files: map type -> scene JSON, drawn left to right in sorted type order.
        stem: output path without extension.
        formats: see :func:`save_figure`.

    Returns:
        ``{"panels": [{"map_type", "obstacles", "robots"}], "paths": [...]}``.
    """
    if not scene_files:
        raise ValueError("plot_scene_gallery: no scene files given")
    set_paper_style()
    types = sorted(scene_files)
    fig, axes = plt.subplots(
        1, len(types), figsize=(TEXT_WIDTH, TEXT_WIDTH / len(types) + 0.4), squeeze=False
    )
    panels = []
    for ax, t in zip(axes[0], types, strict=True):
        scene = Scene.load(scene_files[t])
        draw_scene(ax, scene, robots=True)
        ax.set_title(
            f"{t}: {MAP_TYPE_NAMES.get(t, t)}\ntask {scene.task}, {len(scene.obstacles)} obstacles"
        )
        ax.set_xlabel("x [m]")
        panels.append(
            {"map_type": t, "obstacles": len(scene.obstacles), "robots": len(scene.robots)}
        )
    axes[0, 0].set_ylabel("y [m]")
    axes[0, 0].legend(loc="upper left", bbox_to_anchor=(0, -0.18), ncol=2)
    return {"panels": panels, "paths": save_figure(fig, stem, formats)}


# --------------------------------------------------------------------------- FOV sweep
def fov_summary(csv: str | os.PathLike) -> pd.DataFrame:
    """Mean, sample std and count of test accuracy per model and r_fov [m]."""
    df = pd.read_csv(csv)
    missing = {"r_fov", "model", "test_acc"} - set(df.columns)
    if missing:
        raise ValueError(f"{csv}: FOV sweep CSV lacks column(s) {sorted(missing)}")
    agg = df.groupby(["model", "r_fov"]).test_acc.agg(["mean", "std", "count"]).reset_index()
    agg["std"] = agg["std"].fillna(0.0)  # one run: no spread
    return agg


def plot_fov_sweep(
    csv: str | os.PathLike, stem: str | os.PathLike, formats: Sequence[str] | None = None
) -> dict:
    """Test accuracy against perception radius, one line per model (paper Fig. 6).

    Each point is the mean over datasets and seeds; error bars are the sample std.

    Returns:
        ``{"lines": {model: [(r_fov, mean, std), ...]}, "paths": [...]}``.
    """
    agg = fov_summary(csv)
    set_paper_style()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.5))
    order = [m for m in model_labels() if m in set(agg.model)]
    order += sorted(set(agg.model) - set(order))
    lines = {}
    for m in order:
        g = agg[agg.model == m].sort_values("r_fov")
        ax.errorbar(
            g.r_fov,
            g["mean"],
            yerr=g["std"],
            label=label_of(m),
            color=colour_of(m),
            marker="o",
            capsize=2,
            elinewidth=0.8,
        )
        lines[m] = list(zip(g.r_fov.tolist(), g["mean"].tolist(), g["std"].tolist(), strict=True))
    ax.set_xlabel(r"perception radius $R_{fov}$ [m]")
    ax.set_ylabel("test accuracy")
    ax.set_xticks(sorted(set(agg.r_fov)))
    ax.legend(loc="best")
    return {"lines": lines, "paths": save_figure(fig, stem, formats)}


# --------------------------------------------------------------------------- FT histograms
def paired_flowtime(df: pd.DataFrame, task: str, policies: Sequence[str]) -> pd.DataFrame:
    """FT of the given policies on the episodes of ``task`` that all of them solved.

    Returns one row per scene and one column per policy.
    """
    g = df[(df.task == task) & df.policy.isin(policies) & df.reached.astype(bool)]
    wide = g.pivot_table(index="scene", columns="policy", values="ft", aggfunc="first")
    return wide.reindex(columns=list(policies)).dropna()


def plot_ft_hist(
    episodes_csv: str | os.PathLike,
    stem: str | os.PathLike,
    policy: str = "giwt",
    baseline: str = "right",
    bins: int = 15,
    formats: Sequence[str] | None = None,
) -> dict:
    """Flowtime-increase histograms of ``policy`` against ``baseline``, one panel per task.

    FT = (l - l*) / l* (docs/design.md#planner-and-rollouts), taken from the rollout episode
    CSV. Both policies are compared on the same episodes: those that both solved. Dashed
    lines mark the means.

    Returns:
        ``{"tasks": {task: {"episodes", policy: mean FT, baseline: mean FT}}, "paths"}``.
    """
    df = pd.read_csv(episodes_csv)
    missing = {"task", "policy", "scene", "reached", "ft"} - set(df.columns)
    if missing:
        raise ValueError(f"{episodes_csv}: episode CSV lacks column(s) {sorted(missing)}")
    df["task"] = df.task.astype(str)
    tasks = [t for t in ("I", "II") if t in set(df.task)]
    if not tasks:
        raise ValueError(f"{episodes_csv}: no Task I or II episodes")
    set_paper_style()
    fig, axes = plt.subplots(
        1, len(tasks), figsize=(TEXT_WIDTH * len(tasks) / 2, 2.3), squeeze=False
    )
    summary = {}
    for ax, task in zip(axes[0], tasks, strict=True):
        wide = paired_flowtime(df, task, (policy, baseline))
        top = float(np.nanmax(wide.to_numpy())) if len(wide) else 0.0
        edges = np.linspace(0.0, max(top, 0.05) * 1.0001, bins + 1)
        summary[task] = {"episodes": int(len(wide))}
        shown = (baseline, policy)
        ax.hist(
            [wide[p].to_numpy(dtype=float) for p in shown],
            bins=edges,
            color=[colour_of(p) for p in shown],
            label=[label_of(p) for p in shown],
            edgecolor="white",
            linewidth=0.3,
        )
        for p in shown:
            vals = wide[p].to_numpy(dtype=float)
            summary[task][p] = float(vals.mean()) if len(vals) else float("nan")
            if len(vals):
                ax.axvline(summary[task][p], color=colour_of(p), ls="--", lw=1.0)
        ax.set_title(f"Task {task} ({len(wide)} episodes solved by both)")
        ax.set_xlabel(r"flowtime increase $(l - l^*) / l^*$")
        ax.legend(loc="upper right")
    axes[0, 0].set_ylabel("episodes")
    for ax in axes[0]:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    return {"tasks": summary, "paths": save_figure(fig, stem, formats)}


# --------------------------------------------------------------------------- mode trace
def load_trajectories(path: str | os.PathLike) -> list[dict]:
    """The entries of a ``shard*_trajectories.json`` file (giwt.sim.evaluate.write_shard)."""
    entries = json.loads(Path(path).read_text())
    if not isinstance(entries, list):
        raise ValueError(f"{path}: a trajectory file holds a JSON list of episodes")
    for k, e in enumerate(entries):
        for key in ("scene", "observed", "policy", "result"):
            if key not in e:
                raise ValueError(f"{path}: episode {k} lacks field {key!r}")
    return entries


def mode_runs(modes: str, dt: float) -> list[tuple[str, float, float]]:
    """Runs of equal letters as (letter, start time [s], duration [s]); tick k covers
    [k dt, (k + 1) dt).
    """
    runs, k = [], 0
    while k < len(modes):
        j = k
        while j < len(modes) and modes[j] == modes[k]:
            j += 1
        runs.append((modes[k], k * dt, (j - k) * dt))
        k = j
    return runs


def plot_mode_trace(
    traj_file: str | os.PathLike,
    stem: str | os.PathLike,
    entry: int | None = None,
    formats: Sequence[str] | None = None,
) -> dict:
    """The DHbug mode trace of one episode's observed robot (paper Fig. 2).

    A coloured band shows the mode over time and a step plot below gives the mode letter
    against time [s]; dotted lines mark the key-point decisions (L/R the turn taken).

    Args:
        traj_file: a trajectory JSON file.
        stem: output path without extension.
        entry: which episode of the file; None picks the first whose observed robot made a
            decision (the first episode when none did).
        formats: see :func:`save_figure`.

    Returns:
        ``{"scene", "policy", "runs": [(letter, t0, duration)], "decisions": [t, ...],
        "paths"}``.
    """
    entries = load_trajectories(traj_file)
    if not entries:
        raise ValueError(f"{traj_file}: no episodes")
    if entry is None:
        entry = next(
            (k for k, e in enumerate(entries) if e["result"]["robots"][e["observed"]]["decisions"]),
            0,
        )
    e = entries[entry]
    robot = e["result"]["robots"][e["observed"]]
    dt = float(e["result"]["dt"])
    modes = robot["modes"]
    runs = mode_runs(modes, dt)
    used = [m for m in MODE_ORDER if m in set(modes)]
    level = {m: k for k, m in enumerate(used)}
    set_paper_style()
    fig, (band, ax) = plt.subplots(
        2,
        1,
        figsize=(TEXT_WIDTH, 2.6),
        sharex=True,
        gridspec_kw={"height_ratios": [1, 4], "hspace": 0.08},
    )
    for letter, t0, length in runs:
        band.broken_barh([(t0, length)], (0, 1), color=MODE_COLOURS.get(letter, "#999999"))
    band.set_yticks([])
    band.grid(False)
    band.set_title(
        f"policy {label_of(e['policy'])}, scene {e['scene']}, robot {e['observed']}"
        f" ({'reached' if robot['reached'] else 'not reached'})"
    )
    t = np.arange(len(modes) + 1) * dt
    y = [level[m] for m in modes]
    if y:
        ax.step(t, y + [y[-1]], where="post", color="0.2", lw=1.0)
    decisions = [float(d["time"]) for d in robot["decisions"]]
    for d in robot["decisions"]:
        for a in (band, ax):
            a.axvline(float(d["time"]), color="k", ls=":", lw=0.8)
        ax.annotate(
            "L" if d["choice"] > 0 else "R",
            (float(d["time"]), len(used) - 0.5),
            fontsize=7,
            ha="center",
            va="bottom",
        )
    ax.set_yticks(range(len(used)))
    ax.set_yticklabels([f"{m} {MODE_NAMES.get(m, '')}" for m in used])
    ax.set_ylim(-0.5, len(used) + 0.2)
    ax.set_xlim(0, max(t[-1], dt))
    ax.set_xlabel("time [s]")
    return {
        "scene": e["scene"],
        "policy": e["policy"],
        "runs": runs,
        "decisions": decisions,
        "paths": save_figure(fig, stem, formats),
    }
