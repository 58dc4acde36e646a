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


#: What a results document reads: the profile's sizes (:func:`profile_sizes`) and the
#: paper's Table I for the verdicts.
DOCUMENT_READS = (
    "data.scenes",
    "data.snapshots_per_scene",
    "trainer.seeds",
    "trainer.max_epochs",
    "eval.maps_per_task",
    "fov.radii",
    "profile",
    "report.paper_table1",
)


def profile_sizes(cfg: DictConfig, manifests: Sequence[str] = ()) -> dict[str, object]:
    """The profile's sizes that a results document states (with the datasets' graph counts
    when their manifests are given).
    """
    sizes: dict[str, object] = {
        "maps per dataset": int(cfg.data.scenes),
        "snapshots per map": int(cfg.data.snapshots_per_scene),
    }
    if manifests:
        graphs = {
            Path(m).parent.parent.name: json.loads(Path(m).read_text())["total"]["graphs"]
            for m in manifests
        }
        sizes["graphs per dataset"] = ", ".join(f"{k} {v}" for k, v in sorted(graphs.items()))
    sizes |= {
        "training seeds": len(cfg.trainer.seeds),
        "max epochs": int(cfg.trainer.max_epochs),
        "evaluation maps per task": ", ".join(f"{task} {eval_maps(cfg, task)}" for task in TASKS),
        "FOV radii": ", ".join(f"{r:g}" for r in cfg.fov.radii),
    }
    return sizes


@reads(*DOCUMENT_READS)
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

    sizes = profile_sizes(cfg, manifests)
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


@reads(*DOCUMENT_READS)
def build_fusion_paper(
    cfg: DictConfig,
    tables: Sequence[str],
    figures: Sequence[tuple[str, str]],
    csvs: Sequence[str],
    paired_csv: str,
    out_tex: str | Path,
) -> Path:
    """Write ``results/paper/fusion.tex``: the fusion study's tables, its figures (PDF and
    caption-file pairs) and the verdicts of ``results/fusion.md``, written from the same CSVs.
    """
    from giwt.report.fusion_summary import fusion_verdicts
    from giwt.report.paper import latex_escape, markdown_to_latex, write_paper
    from giwt.report.summary import paper_table1_of, read_table
    from giwt.report.verdicts import paper_gain

    frames = {str(path): read_table(path) for path in csvs}
    verdicts = fusion_verdicts(frames, read_table(paired_csv), paper_gain(paper_table1_of(cfg)))
    figs = [(pdf, latex_escape(Path(caption).read_text().strip())) for pdf, caption in figures]
    return write_paper(
        out_tex,
        list(tables),
        figs,
        "GIWT reproduction: when does fusion help?",
        str(cfg.profile),
        profile_sizes(cfg),
        [markdown_to_latex(v) for v in verdicts],
    )
