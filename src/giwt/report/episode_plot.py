"""One rollout episode drawn over its map: trajectories, key-point decisions, goals.

See docs/design.md#planner-and-rollouts.

The sim stage computes episodes and draws nothing; this is its plot (report is a later
stage, so it may read :class:`giwt.sim.EpisodeResult`).
"""

from __future__ import annotations

import math

from giwt.sim import EpisodeResult


def plot_episode(result: EpisodeResult, scene, ax=None, show: bool = False):
    """Draw the map, every trajectory, the decision points and the goals."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    for o in scene.obstacles:
        if hasattr(o, "radius"):
            ax.add_patch(Circle(o.center, o.radius, color="0.6"))
        else:
            c, s = math.cos(o.yaw), math.sin(o.yaw)
            hx, hy = o.size[0] / 2, o.size[1] / 2
            corners = [
                (o.center[0] + c * a - s * b, o.center[1] + s * a + c * b)
                for a, b in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))
            ]
            ax.add_patch(Polygon(corners, color="0.6"))
    for r in result.robots:
        if r.moving:
            ax.plot(r.trajectory[:, 0], r.trajectory[:, 1], lw=1)
            for d in r.decisions:
                ax.plot(d["pose"][0], d["pose"][1], "k^" if d["choice"] > 0 else "kv", ms=4)
            ax.plot(*r.goal, "r*", ms=8)
        else:
            ax.plot(*r.start, "o", color="0.3", ms=3)
    ax.set_xlim(0, scene.size[0])
    ax.set_ylim(0, scene.size[1])
    ax.set_aspect("equal")
    ax.set_title(f"policy {result.policy}, {result.moving} moving, {result.collisions} collisions")
    if show:  # pragma: no cover
        plt.show()
    return ax
