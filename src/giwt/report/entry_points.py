"""Entry points of the report rules: each draws one figure, saves the t-SNE features or
builds the paper from saved data, so restyling never reruns an experiment
(docs/design.md#experiments-and-outputs).

Each declares the config keys it reads (:func:`giwt.config.reads`); a figure's reads are
in its :mod:`giwt.report.figure_registry` entry.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from giwt.config import TASKS, eval_maps, reads
from giwt.report.figure_registry import figure, plot_function

log = logging.getLogger(__name__)


def stem_of(pdf_path: str | Path) -> Path:
    """``results/figures/x.pdf`` -> ``results/figures/x`` (save_figure adds the formats)."""
    return Path(pdf_path).with_suffix("")


def draw_figure(cfg: DictConfig, name: str, out_pdf: str | Path, inputs: Mapping[str, Any]) -> dict:
    """Draw registry figure ``name`` from its named saved inputs into ``out_pdf`` and the
    other ``report.formats`` beside it.
    """
    fig = figure(name)
    missing = [k for k in fig.inputs if k not in inputs]
    if missing:
        raise KeyError(f"figure {name!r} needs the input(s) {missing}; got {sorted(inputs)}")
    kwargs = fig.arguments(inputs, cfg)
    return plot_function(fig)(stem=stem_of(out_pdf), formats=list(cfg.report.formats), **kwargs)


@reads("report.tsne_samples", "seed")
def tsne_features_file(
    cfg: DictConfig, checkpoint: str, store_files: Sequence[str], out_npz: str | Path
) -> Path:
    """Save the four feature sets of a trained GIWT on a test split (t-SNE input)."""
    from giwt.report.tsne import save_features, tsne_features

    feats = tsne_features(checkpoint, store_files, int(cfg.report.tsne_samples), int(cfg.seed))
    return save_features(out_npz, feats)


@reads(
    "data.scenes",
    "data.snapshots_per_scene",
    "trainer.seeds",
    "trainer.max_epochs",
    "eval.maps_per_task",
    "fov.radii",
    "profile",
    "report.paper_table1",
)
def build_paper(
    cfg: DictConfig,
    tables: Sequence[str],
    figures: Mapping[str, str],
    manifests: Sequence[str],
    out_tex: str | Path,
    verdict_csvs: tuple[str, str] | None = None,
) -> Path:
    """Write ``results/paper/main.tex`` with every table and figure (captions from the
    figure registry), stating the profile and the sizes, and, given the paired Table I and
    the Table II CSVs, the verdicts written from their numbers.
    """
    from giwt.report.paper import write_paper
    from giwt.report.summary import paper_table1_of
    from giwt.report.verdicts import verdict_paragraphs

    graphs = {
        Path(m).parent.parent.name: json.loads(Path(m).read_text())["total"]["graphs"]
        for m in manifests
    }
    sizes = {
        "maps per dataset": int(cfg.data.scenes),
        "snapshots per map": int(cfg.data.snapshots_per_scene),
        "graphs per dataset": ", ".join(f"{k} {v}" for k, v in sorted(graphs.items())),
        "training seeds": len(cfg.trainer.seeds),
        "max epochs": int(cfg.trainer.max_epochs),
        "evaluation maps per task": ", ".join(f"{task} {eval_maps(cfg, task)}" for task in TASKS),
        "FOV radii": ", ".join(f"{r:g}" for r in cfg.fov.radii),
    }
    figs = [(path, figure(name).caption) for name, path in figures.items()]
    verdicts = verdict_paragraphs(*verdict_csvs, paper_table1_of(cfg)) if verdict_csvs else []
    return write_paper(
        out_tex,
        list(tables),
        figs,
        "GIWT reproduction: tables and figures",
        str(cfg.profile),
        sizes,
        verdicts,
    )
