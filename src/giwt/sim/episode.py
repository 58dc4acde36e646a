"""Rollout episodes of the DHbug team: ``run_episode`` and its result.

See docs/design.md#planner-and-rollouts.

Task I (``moving="observed"``) moves one robot while the other 14 stand still as sensing
teammates; Task II (``moving="all"``) moves all 15. An episode ends when every moving
robot has reached its goal or reported it unreachable, or at ``max_time`` (300 s, the
paper's five minutes). Each key-point decision is recorded with the pose, the policy's
turn and the expert (astar) label at that pose, the Acc metric of the evaluation.

Each planner tick: one ``scan_many`` for the robots that moved, the teammate detection
graph (within r_fov and in line of sight), the goal observations, one vectorised planner
kernel call for the whole team, and one batched policy call for the robots at a key point.
"""

from __future__ import annotations

import logging
import math
import time as _time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from giwt.planner.dhbug import (
    MODE_LETTERS,
    REACHED,
    UNREACHABLE,
    DHBugPlanner,
    TeamArrays,
)
from giwt.planner.policies import (
    DecisionContext,
    ExpertOracle,
    TurnPolicy,
    WorldSnapshot,
    make_policy,
)
from giwt.sensing import comm_neighbours, observe_goals
from giwt.sim.simulator import MultiRobotSim

log = logging.getLogger(__name__)

#: Letters of the mode trace: the planner modes, then W (waiting) and I (standing still).
TRACE_LETTERS = MODE_LETTERS + "WI"
MOVING_CHOICES = ("observed", "all")


@dataclass
class RobotResult:
    """One robot's episode.

    Attributes:
        index: robot index. moving: whether it planned and moved.
        reached: goal reached. unreachable: the planner reported the goal unreachable.
        path_length: distance driven [m]. time: when it finished, else the episode end [s].
        decisions: key-point decisions, dicts with time [s], pose [x, y, yaw], choice
            (+1 left / -1 right), expert (+1 / -1, 0 = no label) and neighbours.
        trajectory: (T, 3) poses [x, y, yaw] at every tick, start included.
        modes: the mode letter at each pose of the trajectory (see
            :data:`TRACE_LETTERS`), length T.
        start: (2,) [m]. goal: (2,) [m].
    """

    index: int
    moving: bool
    reached: bool
    unreachable: bool
    path_length: float
    time: float
    decisions: list[dict]
    trajectory: np.ndarray
    modes: str
    start: np.ndarray
    goal: np.ndarray

    def to_dict(self, traces: bool = True) -> dict[str, Any]:
        """JSON-safe dict (trajectory and modes only when ``traces``)."""
        d = {
            "index": self.index,
            "moving": self.moving,
            "reached": self.reached,
            "unreachable": self.unreachable,
            "path_length": self.path_length,
            "time": self.time,
            "decisions": self.decisions,
            "start": [float(v) for v in self.start],
            "goal": [float(v) for v in self.goal],
        }
        if traces:
            d["trajectory"] = np.round(self.trajectory, 4).tolist()
            d["modes"] = self.modes
        return d


@dataclass
class EpisodeResult:
    """The outcome of one episode.

    Attributes:
        robots: one :class:`RobotResult` per robot.
        collisions: collision events (robot overlaps and obstacle contacts).
        collision_events: (time [s], "robot" | "obstacle", i, j) of each event.
        sim_time: simulated time [s]. wall_time: [s]. dt: tick [s].
        policy, moving, observed, seed: the episode's arguments.
    """

    robots: list[RobotResult]
    collisions: int
    sim_time: float
    policy: str
    moving: str
    observed: int
    seed: int
    dt: float
    wall_time: float = 0.0
    collision_events: list = field(default_factory=list)

    def to_dict(self, traces: bool = True) -> dict[str, Any]:
        """JSON-safe dict of the whole episode."""
        return {
            "policy": self.policy,
            "moving": self.moving,
            "observed": self.observed,
            "seed": self.seed,
            "dt": self.dt,
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "collisions": self.collisions,
            "collision_events": [list(e) for e in self.collision_events],
            "robots": [r.to_dict(traces) for r in self.robots],
        }


# --------------------------------------------------------------------------- inputs
def check_episode_inputs(scene, moving: str, observed: int, max_time: float, cfg) -> None:
    """Refuse bad episode inputs with a message naming the problem.

    Raises:
        ValueError: no robots, unknown ``moving``, ``observed`` out of range, a
            non-positive ``max_time``, a start inside an obstacle (clearance < robot
            radius) or overlapping another start, or a goal outside the map. An
            unreachable goal is not an error: the episode reports it.
    """
    n = len(scene.robots)
    if n == 0:
        raise ValueError("scene has no robots")
    if moving not in MOVING_CHOICES:
        raise ValueError(f"moving={moving!r}: must be one of {MOVING_CHOICES}")
    if not (isinstance(observed, (int, np.integer)) and 0 <= observed < n):
        raise ValueError(f"observed={observed!r}: must be a robot index in [0, {n})")
    if not (math.isfinite(max_time) and max_time > 0):
        raise ValueError(f"max_time={max_time!r}: must be a positive time [s]")
    radius = float(cfg.robot.radius)
    w, h = scene.size
    starts = np.array([rb.start for rb in scene.robots], dtype=float)
    clear = scene.clearance(starts[:, 0], starts[:, 1])
    for i, rb in enumerate(scene.robots):
        if clear[i] < radius:
            raise ValueError(
                f"robot {i}: start {tuple(map(float, rb.start))} lies inside an "
                f"obstacle (clearance {clear[i]:.3f} m < robot.radius {radius} m)"
            )
        gx, gy = float(rb.goal[0]), float(rb.goal[1])
        if not (0.0 <= gx <= w and 0.0 <= gy <= h):
            raise ValueError(f"robot {i}: goal {(gx, gy)} lies outside the {w} x {h} m map")
    d = np.hypot(*(starts[:, None, :] - starts[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    if d[i, j] < 2 * radius:
        raise ValueError(
            f"robots {min(i, j)} and {max(i, j)} start overlapping "
            f"(centre distance {d[i, j]:.3f} m < 2 robot.radius)"
        )


def ticks_per_plan(cfg) -> int:
    """Simulator steps per planner tick: (1 / planner.rate) / sim.dt, rounded.

    :func:`giwt.config.validate_cfg` refuses a ``sim.dt`` that does not divide the
    planner period, so the ratio is a whole number here.
    """
    return int(round(1.0 / (float(cfg.planner.rate) * float(cfg.sim.dt))))


# --------------------------------------------------------------------------- team view
@njit(cache=True)
def team_kernel(poses, speeds, detect, states, x, y, vx, vy, prio, static):  # pragma: no cover
    """Fill the (N, N) teammate arrays of :func:`team_view` (row i = receiver i)."""
    n = poses.shape[0]
    for i in range(n):
        ci, si = math.cos(poses[i, 2]), math.sin(poses[i, 2])
        for j in range(n):
            rx, ry = poses[j, 0] - poses[i, 0], poses[j, 1] - poses[i, 1]
            wx, wy = speeds[j] * math.cos(poses[j, 2]), speeds[j] * math.sin(poses[j, 2])
            x[i, j] = ci * rx + si * ry
            y[i, j] = -si * rx + ci * ry
            vx[i, j] = ci * wx + si * wy
            vy[i, j] = -si * wx + ci * wy
            prio[i, j] = j
            static[i, j] = states[j] != 0


def team_view(
    poses: np.ndarray, speeds: np.ndarray, detect: np.ndarray, states: np.ndarray
) -> TeamArrays:
    """Every robot's detected teammates in its own body frame (dense N x N).

    Args:
        poses: (N, 3) [x, y, yaw].
        speeds: (N,) [m/s].
        detect: (N, N) bool, j detected by i (within r_fov, in line of sight).
        states: (N,) broadcast states (0 moving, 1 waiting, 2 static).
    """
    n = poses.shape[0]
    x, y, vx, vy = (np.empty((n, n)) for _ in range(4))
    prio = np.empty((n, n), dtype=np.int64)
    static = np.empty((n, n), dtype=np.bool_)
    team_kernel(
        np.ascontiguousarray(poses, dtype=np.float64),
        np.ascontiguousarray(speeds, dtype=np.float64),
        detect,
        np.ascontiguousarray(states, dtype=np.int64),
        x,
        y,
        vx,
        vy,
        prio,
        static,
    )
    return TeamArrays(np.ascontiguousarray(detect, dtype=np.bool_), x, y, vx, vy, prio, static)


# --------------------------------------------------------------------------- episode
def run_episode(
    scene,
    policy: str | TurnPolicy = "right",
    moving: str = "observed",
    observed: int = 0,
    max_time: float | None = None,
    seed: int = 0,
    checkpoint=None,
    *,
    cfg,
) -> EpisodeResult:
    """Roll out the DHbug team on a scene.

    Args:
        scene: a :class:`giwt.world.Scene` with its robots.
        policy: turn policy, one of :data:`giwt.planner.POLICIES`, or a
            :class:`~giwt.planner.TurnPolicy` instance (e.g. a recording wrapper,
            docs/design.md#planner-key-points).
        moving: "observed" (Task I: only robot ``observed`` moves) or "all" (Task II).
        observed: the moving robot of Task I.
        max_time: simulated time limit [s]; ``sim.max_time`` when None.
        seed: seed of the ``random`` policy.
        checkpoint: model checkpoint (cnn, sage, gat, giwt).
        cfg: composed config (validated by :func:`giwt.config.validate_cfg`).

    Returns:
        The :class:`EpisodeResult`.

    Raises:
        ValueError: bad inputs (see :func:`check_episode_inputs`);
            :class:`giwt.planner.PolicyError` for an unknown policy or a missing or
            mismatched checkpoint.
    """
    max_time = float(cfg.sim.max_time if max_time is None else max_time)
    check_episode_inputs(scene, moving, observed, max_time, cfg)
    per_tick = ticks_per_plan(cfg)
    oracle = ExpertOracle(scene, cfg)
    if isinstance(policy, TurnPolicy):
        turn, policy = policy, policy.name
    else:
        turn = make_policy(policy, scene, checkpoint, seed, cfg=cfg, oracle=oracle)
    t_wall = _time.perf_counter()

    sim = MultiRobotSim(scene, cfg)
    n = sim.n
    active = np.ones(n, dtype=bool) if moving == "all" else np.arange(n) == observed
    planner = DHBugPlanner(n, cfg)
    r_fov = float(cfg.sensor.r_fov)
    r_com, need_los = float(cfg.comm.r_com), bool(cfg.comm.require_los)
    lidar = sim.lidar
    tick_dt = per_tick * sim.dt
    expert_labels = bool(cfg.sim.expert_labels)
    n_ticks = int(math.ceil(max_time / tick_dt - 1e-9))

    decisions: list[list[dict]] = [[] for _ in range(n)]
    traj = [sim.poses.copy()]
    trace = []
    finish_time = np.full(n, np.nan)
    tick = 0
    while tick < n_ticks:
        poses, t_now = sim.poses, sim.time
        scans = sim.scan()  # teammates are not in the scans (docs/design.md#robots-in-the-scan)
        # teammates are detected within r_fov and in line of sight (docs/design.md#sensing)
        detect = comm_neighbours(poses[:, :2], sim.geometry, r_fov, require_los=True)
        states = planner.broadcast_states(active, sim.speeds)
        team = team_view(poses, sim.speeds, detect, states)
        bearing, dist = observe_goals(poses, sim.goals, sim.geometry, r_fov)

        def decide(
            idx, poses=poses, scans=scans, detect=detect, t_now=t_now, bearing=bearing, dist=dist
        ):
            if r_com == r_fov and need_los:
                adjacency = detect
            else:
                adjacency = comm_neighbours(poses[:, :2], sim.geometry, r_com, need_los)
            world = WorldSnapshot(
                poses[:, :2].copy(), poses[:, 2].copy(), scans.copy(), adjacency, sim.goals
            )
            contexts = [
                DecisionContext(
                    index=int(i),
                    time=t_now,
                    pose=poses[i].copy(),
                    ranges=scans[i].copy(),
                    goal_bearing=float(bearing[i]),
                    goal_distance=None if np.isnan(dist[i]) else float(dist[i]),
                    neighbours=tuple(int(j) for j in np.flatnonzero(adjacency[i])),
                    goal_xy=sim.goals[i],
                    world=world,
                )
                for i in idx
            ]
            choices = turn.decide_many(contexts)
            for ctx, choice in zip(contexts, choices, strict=False):
                expert = oracle.label(ctx.pose[:2], ctx.goal_xy) if expert_labels else 0
                decisions[ctx.index].append(
                    {
                        "time": round(float(t_now), 6),
                        "pose": [float(v) for v in ctx.pose],
                        "choice": int(choice),
                        "expert": int(expert),
                        "neighbours": list(ctx.neighbours),
                    }
                )
            return choices

        v, w = planner.step(
            scans,
            lidar.angle_min,
            lidar.angle_increment,
            bearing,
            dist,
            poses,
            sim.speeds,
            team,
            active,
            decide,
        )
        done = planner.finished
        trace.append(_trace_codes(planner, active, done))
        finish_time[done & np.isnan(finish_time)] = t_now
        if done[active].all():
            break
        v, w = np.where(active, v, 0.0), np.where(active, w, 0.0)
        for _ in range(per_tick):
            sim.step(v, w)
        traj.append(sim.poses.copy())
        tick += 1

    if len(trace) < len(traj):  # the time limit: the final pose's mode, not planned from
        trace.append(_trace_codes(planner, active, planner.finished))
    wall = _time.perf_counter() - t_wall
    traj_arr = np.stack(traj, axis=1)  # (N, T, 3)
    codes = np.stack(trace, axis=1) if trace else np.zeros((n, 0), dtype=np.int64)
    robots = []
    for i in range(n):
        mode = planner.state.mode[i]
        robots.append(
            RobotResult(
                index=i,
                moving=bool(active[i]),
                reached=bool(mode == REACHED),
                unreachable=bool(mode == UNREACHABLE),
                path_length=float(sim.odometer[i]),
                time=float(finish_time[i]) if not np.isnan(finish_time[i]) else float(sim.time),
                decisions=decisions[i],
                trajectory=traj_arr[i],
                modes="".join(TRACE_LETTERS[c] for c in codes[i]),
                start=np.asarray(scene.robots[i].start, dtype=float),
                goal=np.asarray(scene.robots[i].goal, dtype=float),
            )
        )
    return EpisodeResult(
        robots=robots,
        collisions=int(sim.collisions),
        sim_time=float(sim.time),
        policy=policy,
        moving=moving,
        observed=int(observed),
        seed=int(seed),
        dt=tick_dt,
        wall_time=wall,
        collision_events=list(sim.events),
    )


def _trace_codes(planner: DHBugPlanner, active: np.ndarray, done: np.ndarray) -> np.ndarray:
    """(N,) trace codes: the mode, 9 (W) while waiting, 10 (I) for a robot standing still
    (``done``: ``planner.finished``).
    """
    st = planner.state
    code = st.mode.copy()
    code[st.waiting & ~done] = 9
    code[~active] = 10
    return code


def main() -> EpisodeResult:
    """Demo: one robot goes round a wall to its goal (left policy); ``giwt.report`` plots it."""
    from giwt.config import compose_cfg
    from giwt.world import Box, Robot, Scene

    scene = Scene(
        size=(8.0, 8.0),
        obstacles=[Box((4.0, 4.0), (0.4, 4.0), 0.0)],
        robots=[Robot(np.array([1.5, 4.0]), 0.0, np.array([6.5, 4.2]))],
    )
    cfg = compose_cfg([])  # the repository's config: a demo runs outside any pipeline
    result = run_episode(scene, "left", max_time=60.0, cfg=cfg)
    r = result.robots[0]
    log.info(
        "reached=%s length=%.2f m time=%.1f s decisions=%d",
        r.reached,
        r.path_length,
        r.time,
        len(r.decisions),
    )
    return result
