"""Tables II and III and their CSVs from the rollout episodes (SPEC 6-7)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from omegaconf import DictConfig

from giwt.config import reads
from giwt.report.tables import table2, table3
from giwt.sim.evaluate import add_flowtime, policy_metrics, read_episodes
from giwt.utils import write_text


@reads("report.bootstrap", "report.table3_maps", "report.table3_policies", "seed", "profile")
def write_rollout_tables(cfg: DictConfig, episode_files: Iterable[str | Path], output) -> dict:
    """Write table2/table3 (``.tex`` and ``.csv``) and the flat episode CSV.

    ``output`` has attributes table2, table2_csv, table3, table3_csv, episodes (paths).
    """
    df = read_episodes(episode_files)
    metrics = policy_metrics(df, n_boot=int(cfg.report.bootstrap), seed=int(cfg.seed))
    per_task = int(df.groupby(["task", "policy"]).size().min())
    write_text(output.table2, table2(metrics, cfg.profile, per_task))
    write_text(output.table2_csv, metrics.to_csv(index=False))
    means, tex3 = table3(df, int(cfg.report.table3_maps), list(cfg.report.table3_policies),
                        cfg.profile)
    write_text(output.table3, tex3)
    write_text(output.table3_csv, means.to_csv())
    flat = add_flowtime(df).drop(columns=["decisions", "moving_reached", "moving_lengths"])
    write_text(output.episodes, flat.to_csv(index=False))
    return {"metrics": metrics, "table3": means}
