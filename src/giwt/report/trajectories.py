"""Example trajectories with decision points and neighbours in contact (paper Fig. 6 a, c).

Reads the trajectory files the rollouts keep (``giwt.sim.evaluate.write_shard``) and the
evaluation scenes they ran on (``scene_<index:05d>.json``), and draws the same scene for
two policies side by side on one map per task.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from giwt.report.figures import (  # noqa: E402
    COLUMN_WIDTH,
    NEIGHBOUR_COLOUR,
    TEAM_COLOUR,
    colour_of,
    draw_scene,
    label_of,
    load_trajectories,
    save_figure,
    set_paper_style,
)
from giwt.world import Scene  # noqa: E402
from giwt.world.scene import scene_path  # noqa: E402

#: Task of an episode from its ``moving`` field (docs/design.md#planner-and-rollouts).
TASK_OF_MOVING = {"observed": "I", "all": "II"}
#: Decision markers: left turns point up, right turns down.
DECISION_MARKERS = {1: "^", -1: "v"}


def pose_at(robot: dict, time: float, dt: float) -> np.ndarray:
    """A robot's [x, y, yaw] at ``time`` [s]: trajectory row round(time / dt), clipped."""
    traj = robot["trajectory"]
    k = min(max(int(round(time / dt)), 0), len(traj) - 1)
    return np.asarray(traj[k], dtype=float)


def index_episodes(
    traj_files: Mapping[str, Sequence[str | os.PathLike]],
) -> dict[tuple[str, int, int], dict[str, dict]]:
    """Episodes keyed by (task, scene, observed robot), then by policy."""
    out: dict[tuple[str, int, int], dict[str, dict]] = {}
    for policy, files in traj_files.items():
        for f in files:
            for e in load_trajectories(f):
                task = TASK_OF_MOVING.get(e["result"].get("moving"))
                if task is None:
                    raise ValueError(
                        f"{f}: episode of scene {e['scene']} has no valid "
                        f"'moving' field ({e['result'].get('moving')!r})"
                    )
                out.setdefault((task, int(e["scene"]), int(e["observed"])), {})[policy] = e
    return out


def pick_examples(
    index: dict, task: str, policies: Sequence[str], count: int
) -> list[tuple[str, int, int]]:
    """The ``count`` episodes of ``task`` that every policy ran, most telling first.

    Preferred: every policy's observed robot made a decision, then the policies turned
    differently at least once; ties go to the lower scene index.
    """

    def rank(key):
        runs = [index[key][p]["result"]["robots"][key[2]] for p in policies]
        all_decide = all(r["decisions"] for r in runs)
        choices = {tuple(d["choice"] for d in r["decisions"]) for r in runs}
        return (not all_decide, len(choices) < 2, key[1])

    keys = [k for k in index if k[0] == task and all(p in index[k] for p in policies)]
    return sorted(keys, key=rank)[:count]


def draw_episode(ax, entry: dict, policy: str, team: bool) -> dict:
    """One policy's run on an already drawn map: the observed robot's path, its decisions
    and at each decision the neighbours in contact; teammates' paths when ``team``.
    """
    result, obs = entry["result"], int(entry["observed"])
    dt = float(result["dt"])
    robots = result["robots"]
    if team:
        for r in robots:
            if r["index"] != obs and r["moving"]:
                xy = np.asarray(r["trajectory"], dtype=float)
                ax.plot(xy[:, 0], xy[:, 1], color=TEAM_COLOUR, lw=0.4, alpha=0.6, zorder=2)
    me = robots[obs]
    xy = np.asarray(me["trajectory"], dtype=float)
    ax.plot(xy[:, 0], xy[:, 1], color=colour_of(policy), lw=1.3, zorder=4, label=label_of(policy))
    drawn = {"decisions": 0, "neighbour_links": 0, "decision_xy": [], "neighbour_xy": []}
    for d in me["decisions"]:
        x, y = float(d["pose"][0]), float(d["pose"][1])
        for j in d["neighbours"]:
            nx, ny = pose_at(robots[int(j)], float(d["time"]), dt)[:2]
            ax.plot([x, nx], [y, ny], ls="--", lw=0.7, color=NEIGHBOUR_COLOUR, zorder=3)
            ax.scatter([nx], [ny], s=12, color=NEIGHBOUR_COLOUR, zorder=5, gid="neighbour")
            drawn["neighbour_links"] += 1
            drawn["neighbour_xy"].append([float(nx), float(ny)])
        ax.scatter(
            [x],
            [y],
            s=26,
            marker=DECISION_MARKERS[1 if d["choice"] > 0 else -1],
            color=colour_of(policy),
            edgecolor="k",
            linewidth=0.5,
            zorder=6,
            gid=f"decision-{policy}",
        )
        drawn["decisions"] += 1
        drawn["decision_xy"].append([x, y])
    return drawn


def check_scene(scene: Scene, entry: dict, path: Path) -> None:
    """Refuse a trajectory whose observed robot did not start where the scene says."""
    obs = int(entry["observed"])
    if obs >= len(scene.robots) or not np.allclose(
        scene.robots[obs].start, entry["result"]["robots"][obs]["start"], atol=1e-6
    ):
        raise ValueError(
            f"{path}: robot {obs} of this scene does not start where the "
            f"{entry['policy']} trajectory of scene {entry['scene']} starts"
        )


def legend_handles(policies: Sequence[str], team: bool) -> list[Line2D]:
    """Legend entries shared by every panel."""
    h = [Line2D([], [], color=colour_of(p), lw=1.3, label=label_of(p)) for p in policies]
    h += [
        Line2D([], [], ls="", marker="o", color="#d62728", label="start"),
        Line2D([], [], ls="", marker="*", ms=8, color="#d62728", label="goal"),
        Line2D([], [], ls="", marker="^", mfc="w", mec="k", label="decision (left)"),
        Line2D([], [], ls="", marker="v", mfc="w", mec="k", label="decision (right)"),
        Line2D([], [], ls="--", marker="o", color=NEIGHBOUR_COLOUR, label="neighbour in contact"),
    ]
    if team:
        h.append(Line2D([], [], color=TEAM_COLOUR, lw=0.6, label="teammates"))
    return h


def plot_trajectories(
    traj_files: Mapping[str, Sequence[str | os.PathLike]],
    scenes_dirs: Mapping[str, str | os.PathLike],
    stem: str | os.PathLike,
    policies: Sequence[str] = ("right", "giwt"),
    per_task: int = 1,
    formats: Sequence[str] | None = None,
) -> dict:
    """Example maps, one column per task, with the trajectories of two policies.

    Each panel shows the obstacles, the observed robot's start (red dot) and goal (red
    star), each policy's trajectory of that robot, its decision points (triangles: up =
    left turn, down = right turn) and, at each decision, the neighbours in contact: green
    dots at their positions at that time joined to the deciding robot by dashed green
    lines. In Task II the other robots' paths (of the last policy) are drawn thin and blue.

    Args:
        traj_files: policy -> trajectory JSON files (any tasks; the task of an episode is
            read from its ``moving`` field).
        scenes_dirs: task ("I", "II") -> directory of the evaluation scenes.
        stem: output path without extension.
        policies: the policies to compare on the same scenes.
        per_task: example maps per task (rows).
        formats: see :func:`save_figure`.

    Returns:
        ``{"panels": [{"task", "scene", "observed", "policies": {policy: {"decisions",
        "neighbour_links", "decision_xy", "neighbour_xy"}}}], "markers": {gid: count of
        drawn points}, "paths": [...]}``.

    Raises:
        ValueError: no episode that every policy ran in any task of ``scenes_dirs``, or a
            trajectory that does not fit its scene file.
    """
    missing = [p for p in policies if p not in traj_files]
    if missing:
        raise ValueError(f"plot_trajectories: no trajectory files for {missing}")
    index = index_episodes({p: traj_files[p] for p in policies})
    tasks = [t for t in ("I", "II") if t in scenes_dirs]
    chosen = {t: pick_examples(index, t, policies, per_task) for t in tasks}
    tasks = [t for t in tasks if chosen[t]]
    if not tasks:
        raise ValueError(
            f"plot_trajectories: no scene that all of {list(policies)} ran "
            f"in tasks {sorted(scenes_dirs)}"
        )
    set_paper_style()
    rows = max(len(chosen[t]) for t in tasks)
    fig, axes = plt.subplots(
        rows,
        len(tasks),
        squeeze=False,
        figsize=(COLUMN_WIDTH * len(tasks), COLUMN_WIDTH * rows + 0.5),
    )
    panels = []
    for col, task in enumerate(tasks):
        for row in range(rows):
            ax = axes[row, col]
            if row >= len(chosen[task]):
                ax.set_axis_off()
                continue
            key = chosen[task][row]
            path = scene_path(scenes_dirs[task], key[1])
            scene = Scene.load(path)
            draw_scene(ax, scene)
            episodes = index[key]
            panel = {"task": task, "scene": key[1], "observed": key[2], "policies": {}}
            for k, p in enumerate(policies):
                check_scene(scene, episodes[p], path)
                team = task == "II" and k == len(policies) - 1
                panel["policies"][p] = draw_episode(ax, episodes[p], p, team)
            me = episodes[policies[0]]["result"]["robots"][key[2]]
            ax.scatter(*me["start"], s=30, color="#d62728", zorder=7)
            ax.scatter(*me["goal"], s=80, marker="*", color="#d62728", zorder=7)
            ax.set_title(f"Task {task}, map {key[1]} ({scene.map_type}), robot {key[2]}")
            ax.set_xlabel("x [m]")
            if col == 0:
                ax.set_ylabel("y [m]")
            panels.append(panel)
    markers: dict[str, int] = {}
    for ax in axes.flat:
        for coll in ax.collections:
            gid = coll.get_gid()
            if gid:
                markers[gid] = markers.get(gid, 0) + len(coll.get_offsets())
    fig.legend(
        handles=legend_handles(policies, "II" in tasks),
        loc="lower center",
        ncol=4,
        bbox_to_anchor=(0.5, -0.02),
    )
    fig.subplots_adjust(bottom=0.16)
    return {"panels": panels, "markers": markers, "paths": save_figure(fig, stem, formats)}
