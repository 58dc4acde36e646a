"""Tables II and III and their CSVs from the rollout episodes.

See docs/design.md#planner-and-rollouts and docs/design.md#experiments-and-outputs.

Table II pairs every policy with turn-left on the same evaluation maps: the relative APL
reduction and the share of the turn-left to A* gap closed come with paired bootstrap
intervals over maps (:mod:`giwt.stats`). Beside the rollout key-point agreement it
shows the offline test accuracy of the checkpoint that rolled out. Its CSV also pairs each
graph model with the CNN trained on the same labels (the paper's claim in rollouts: does
fusing the teammates' maps shorten paths against the robot's own view?).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from giwt.config import reads
from giwt.registry import policy as registry_policy
from giwt.registry import policy_names
from giwt.report.tables import table2, table3
from giwt.sim.evaluate import add_flowtime, policy_metrics, read_episodes
from giwt.stats import Interval, apl_reduction_interval, gap_closed_interval
from giwt.utils import write_text

#: The reference policy of the paired APL statistics.
REFERENCE = "left"
#: The oracle whose APL bounds the gap that a policy can close.
ORACLE = "astar"
#: The own-view model: each graph model is paired with this model's policy on its labels.
OWN_VIEW = "cnn"
#: Columns of :func:`paired_apl_metrics`.
PAIRED_COLUMNS = (
    "task",
    "policy",
    "paired_robots",
    "apl_red",
    "apl_red_lo",
    "apl_red_hi",
    "gap_closed",
    "gap_closed_lo",
    "gap_closed_hi",
    "own_view",
    "apl_red_vs_own",
    "apl_red_vs_own_lo",
    "apl_red_vs_own_hi",
)


def own_view_policy(name: str) -> str | None:
    """The CNN policy trained on the same labels as model policy ``name``.

    That is ``cnn``, ``cnn_planner`` or ``cnn_dagger``; None for CNN itself and for the
    rules and the oracle.
    """
    p = registry_policy(name)
    if p.kind != "model" or p.model == OWN_VIEW:
        return None
    return OWN_VIEW if p.source == "snapshot" else f"{OWN_VIEW}_{p.source}"


def lengths_by_scene(g: pd.DataFrame, robots: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scene ids, robots per scene and (maps, robots) path lengths [m] of one policy.

    Rows are sorted by scene; NaN where a robot did not arrive and as padding past a
    scene's robots, so that ragged scenes fit one array.
    """
    g = g.sort_values("scene", kind="stable")
    lengths = np.full((len(g), robots), np.nan)
    sizes = np.zeros(len(g), dtype=int)
    for k, (length, reached) in enumerate(zip(g.moving_lengths, g.moving_reached, strict=True)):
        if len(length) != len(reached):
            raise ValueError(
                f"scene {g.scene.iloc[k]}: moving_lengths and moving_reached "
                f"differ in length ({len(length)} vs {len(reached)})"
            )
        sizes[k] = len(length)
        lengths[k, : sizes[k]] = np.where(np.asarray(reached, dtype=bool), length, np.nan)
    return g.scene.to_numpy(), sizes, lengths


def _check_pairing(
    task: str, policy: str, mine: tuple, ref: tuple, ref_name: str = REFERENCE
) -> None:
    """Refuse a policy whose maps (or robots per map) differ from its reference's."""
    if np.array_equal(mine[0], ref[0]) and np.array_equal(mine[1], ref[1]):
        return
    unshared = sorted(set(mine[0].tolist()) ^ set(ref[0].tolist()))
    what = (
        f"scenes {unshared} are not shared with {ref_name}"
        if unshared
        else f"a scene is repeated or has a different number of robots than with {ref_name}"
    )
    raise ValueError(
        f"paired_apl_metrics: task {task}, policy {policy}: {what}; every "
        "policy must roll out on the same maps"
    )


def _columns(name: str, ci: Interval | None) -> dict[str, float]:
    """``name``, ``name_lo``, ``name_hi`` of an interval (NaN when undefined)."""
    if ci is None:
        return dict.fromkeys((name, f"{name}_lo", f"{name}_hi"), np.nan)
    return {name: ci.estimate, f"{name}_lo": ci.lo, f"{name}_hi": ci.hi}


def _solved_by_all(*arrays: np.ndarray) -> np.ndarray:
    """Mask of the robot episodes that every given policy brought home."""
    return np.logical_and.reduce([np.isfinite(a) for a in arrays])


def _paired_row(task: str, per: Mapping[str, tuple], policy: str, n_boot: int, seed: int) -> dict:
    """Paired APL reduction and gap closed of one policy in one task (NaN if undefined)."""
    out = {
        "paired_robots": 0,
        **_columns("apl_red", None),
        **_columns("gap_closed", None),
        **_own_view_columns(task, per, policy, n_boot, seed),
    }
    if REFERENCE not in per:
        return out
    mine, left = per[policy][2], per[REFERENCE][2]
    common = _solved_by_all(mine, left)
    out["paired_robots"] = int(common.sum())
    if common.any():
        out.update(
            _columns("apl_red", apl_reduction_interval(mine, left, n_boot=n_boot, seed=seed))
        )
    if ORACLE in per:
        astar = per[ORACLE][2]
        all3 = _solved_by_all(mine, left, astar)
        # no gap to close when turn-left already matches A* on the shared episodes
        if all3.any() and not np.isclose(left[all3].sum(), astar[all3].sum()):
            out.update(
                _columns(
                    "gap_closed", gap_closed_interval(mine, left, astar, n_boot=n_boot, seed=seed)
                )
            )
    return out


def _own_view_columns(
    task: str, per: Mapping[str, tuple], policy: str, n_boot: int, seed: int
) -> dict:
    """APL reduction of a graph model against the CNN on the same labels, paired by map.

    :func:`own_view_policy` names that CNN; NaN without it or a robot both brought home.
    """
    own = own_view_policy(policy) if policy in policy_names() else None
    out = {"own_view": own if own in per else "", **_columns("apl_red_vs_own", None)}
    if own in per:
        _check_pairing(task, policy, per[policy], per[own], own)
        mine, base = per[policy][2], per[own][2]
        if _solved_by_all(mine, base).any():
            out.update(
                _columns(
                    "apl_red_vs_own", apl_reduction_interval(mine, base, n_boot=n_boot, seed=seed)
                )
            )
    return out


def paired_apl_metrics(df: pd.DataFrame, n_boot: int, seed: int) -> pd.DataFrame:
    """Per task and policy, APL reduction vs turn-left and left-to-A* gap closed, by map.

    Every policy but turn-left gets a row, with paired bootstrap intervals
    that resample the maps. A graph model's row also has its APL reduction against the
    CNN on the same labels (``own_view``, ``apl_red_vs_own``; see :func:`own_view_policy`).

    Each policy's episodes become a (maps, robots) array of ``moving_lengths``, NaN for a
    robot that did not arrive, so APL is taken over the robots both policies (all three for
    the gap) brought home. ``paired_robots`` counts those shared with turn-left. A task
    without turn-left, or without A* for the gap, gives NaN, as does a gap of zero.

    Args:
        df: episodes as :func:`giwt.sim.evaluate.read_episodes` returns them.
        n_boot: bootstrap draws.
        seed: resampling seed (the same draws of maps for every policy).

    Raises:
        ValueError: a policy's scenes (or robots per scene) differ from turn-left's in
            the same task.
    """
    rows = []
    for task, sub in df.groupby("task", sort=False):
        robots = int(sub.moving_lengths.map(len).max())
        per = {p: lengths_by_scene(g, robots) for p, g in sub.groupby("policy", sort=False)}
        for policy in per if REFERENCE in per else ():
            _check_pairing(task, policy, per[policy], per[REFERENCE])
        rows += [
            {"task": task, "policy": p, **_paired_row(task, per, p, n_boot, seed)}
            for p in per
            if p != REFERENCE
        ]
    return pd.DataFrame(rows, columns=list(PAIRED_COLUMNS))


def _test_acc(path: str | Path, policy: str) -> float:
    """The test accuracy in a checkpoint's metrics.json, checked to be that policy's model
    (a planner-key-point or DAgger policy holds its base model, ``giwt.registry``).
    """
    m = json.loads(Path(path).read_text())
    if not isinstance(m, dict) or "test_acc" not in m:
        raise ValueError(f"{path}: metrics.json has no test_acc (is it a training run's?)")
    want = registry_policy(policy).model if policy in policy_names() else policy
    if m.get("model", want) != want:
        raise ValueError(
            f"{path}: metrics of model {m['model']!r}, given for policy {policy!r} (model {want!r})"
        )
    return float(m["test_acc"])


def offline_accuracy(offline: Mapping[tuple[str, str], str | Path]) -> pd.DataFrame:
    """(task, policy, offline_acc) from each checkpoint's metrics.json (JSON, no pickle)."""
    rows = [
        {"task": t, "policy": p, "offline_acc": _test_acc(f, p)} for (t, p), f in offline.items()
    ]
    return pd.DataFrame(rows, columns=["task", "policy", "offline_acc"])


def offline_inputs(
    keys: Sequence[str], paths: Sequence[str | Path]
) -> dict[tuple[str, str], str | Path]:
    """The ``offline`` mapping from the workflow's ``task:policy`` keys and their paths.

    Keys and paths come in the same order (``get_offline_metrics`` in
    workflow/rules/common.smk).

    Raises:
        ValueError: the lists differ in length, or a key is not ``task:policy``.
    """
    keys, paths = list(keys), list(paths)
    if len(keys) != len(paths) or any(k.count(":") != 1 for k in keys):
        raise ValueError(
            f"offline_inputs: need one 'task:policy' key per path, got keys "
            f"{keys} for {len(paths)} paths"
        )
    return {tuple(k.split(":")): p for k, p in zip(keys, paths, strict=True)}


def _with_offline(
    metrics: pd.DataFrame, offline: Mapping[tuple[str, str], str | Path]
) -> pd.DataFrame:
    """``metrics`` with column offline_acc (NaN for the policies without a checkpoint)."""
    rolled = set(zip(metrics.task, metrics.policy, strict=True))
    extra = sorted(set(offline) - rolled)
    if extra:
        raise ValueError(f"offline metrics given for {extra}, which have no rollout episodes")
    return metrics.merge(offline_accuracy(offline), on=["task", "policy"], how="left")


@reads("report.bootstrap", "report.table3_maps", "report.table3_policies", "seed", "profile")
def write_rollout_tables(
    cfg: DictConfig,
    episode_files: Iterable[str | Path],
    output,
    offline: Mapping[tuple[str, str], str | Path] | None = None,
) -> dict:
    """Write table2/table3 (``.tex`` and ``.csv``) and the flat episode CSV.

    ``output`` has attributes table2, table2_csv, table3, table3_csv, episodes (paths).
    ``offline`` maps (task, policy) to the metrics.json of the checkpoint that policy
    rolled out; Table II shows its test accuracy beside the rollout agreement.
    """
    df = read_episodes(episode_files)
    n_boot, seed = int(cfg.report.bootstrap), int(cfg.seed)
    metrics = policy_metrics(df, n_boot=n_boot, seed=seed).merge(
        paired_apl_metrics(df, n_boot=n_boot, seed=seed), on=["task", "policy"], how="left"
    )
    metrics = _with_offline(metrics, offline or {})
    per_task = int(df.groupby(["task", "policy"]).size().min())
    write_text(output.table2, table2(metrics, cfg.profile, per_task))
    write_text(output.table2_csv, metrics.to_csv(index=False))
    means, tex3 = table3(
        df, int(cfg.report.table3_maps), list(cfg.report.table3_policies), cfg.profile
    )
    write_text(output.table3, tex3)
    write_text(output.table3_csv, means.to_csv())
    flat = add_flowtime(df).drop(columns=["decisions", "moving_reached", "moving_lengths"])
    write_text(output.episodes, flat.to_csv(index=False))
    return {"metrics": metrics, "table3": means}
