"""Entry points of the report rules: each draws one figure or builds the paper from saved
data, so restyling never reruns an experiment (SPEC 7, issue 5)."""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

from omegaconf import DictConfig

log = logging.getLogger(__name__)


def stem_of(pdf_path: str | Path) -> Path:
    """``results/figures/x.pdf`` -> ``results/figures/x`` (save_figure adds the formats)."""
    return Path(pdf_path).with_suffix("")


def draw_figure(cfg: DictConfig, name: str, out_pdf: str | Path, **inputs) -> dict:
    """Draw figure ``name`` (fov_sweep, ft_hist, trajectories, mode_trace, scene_gallery,
    tsne) from its saved inputs into ``out_pdf`` and the PNG beside it."""
    from giwt.report import figures, trajectories, tsne

    formats = list(cfg.report.formats)
    stem = stem_of(out_pdf)
    if name == "fov_sweep":
        return figures.plot_fov_sweep(inputs["csv"], stem, formats=formats)
    if name == "ft_hist":
        return figures.plot_ft_hist(inputs["episodes"], stem, formats=formats)
    if name == "trajectories":
        return trajectories.plot_trajectories(inputs["traj_files"], inputs["scenes_dirs"], stem,
                                              policies=tuple(cfg.report.trajectory_policies),
                                              formats=formats)
    if name == "mode_trace":
        return figures.plot_mode_trace(inputs["traj_file"], stem, formats=formats)
    if name == "scene_gallery":
        return figures.plot_scene_gallery(inputs["scene_files"], stem, formats=formats)
    if name == "tsne":
        return tsne.plot_tsne(inputs["features"], stem, float(cfg.report.tsne_perplexity),
                              int(cfg.seed), formats=formats)
    raise ValueError(f"unknown figure {name!r}")


def tsne_features_file(cfg: DictConfig, checkpoint: str, store_files: Sequence[str],
                       out_npz: str | Path) -> Path:
    """Save the four feature sets of a trained GIWT on a test split (t-SNE input)."""
    from giwt.report.tsne import save_features, tsne_features

    feats = tsne_features(checkpoint, store_files, int(cfg.report.tsne_samples), int(cfg.seed))
    return save_features(out_npz, feats)


FIGURE_CAPTIONS = {
    "fov_sweep": "Test accuracy against perception radius $R_{FOV}$ (data regenerated at each "
                 "radius) for CNN, GraphSAGE, GAT and GIWT.",
    "tsne": "t-SNE of a trained GIWT on a test split: raw input, encoder output, graph layer "
            "output and final layer, coloured by the expert label.",
    "ft_hist": "Flowtime increase $FT=(l-l^\\star)/l^\\star$ of GIWT against always turning "
               "right, Task I and Task II.",
    "trajectories": "Example maps with the trajectories of two turn policies, the decision "
                    "points and the neighbours in contact at each decision.",
    "mode_trace": "DHbug mode trace of one episode (modes A-F, waiting W).",
    "scene_gallery": "One example map per type: A (boxes), B (cylinders), C (mixed).",
}


def build_paper(cfg: DictConfig, tables: Sequence[str], figures: Mapping[str, str],
                manifests: Sequence[str], out_tex: str | Path) -> Path:
    """Write ``results/paper/main.tex`` with every table and figure, captions stating the
    profile and the sizes."""
    from giwt.report.paper import write_paper

    graphs = {Path(m).parent.parent.name: json.loads(Path(m).read_text())["total"]["graphs"]
              for m in manifests}
    sizes = {
        "maps per dataset": int(cfg.data.scenes),
        "snapshots per map": int(cfg.data.snapshots_per_scene),
        "graphs per dataset": ", ".join(f"{k} {v}" for k, v in sorted(graphs.items())),
        "training seeds": len(cfg.trainer.seeds),
        "max epochs": int(cfg.trainer.max_epochs),
        "evaluation maps per task": int(cfg.eval.maps_per_task),
        "FOV radii": ", ".join(f"{r:g}" for r in cfg.fov.radii),
    }
    figs = [(path, FIGURE_CAPTIONS[name]) for name, path in figures.items()]
    return write_paper(out_tex, list(tables), figs,
                       "GIWT reproduction: tables and figures", str(cfg.profile), sizes)


def figure_inputs(name: str, inputs, cfg: DictConfig) -> dict:
    """Map a figure rule's named Snakemake inputs onto the plot function's arguments."""
    from giwt.world import Scene

    if name == "fov_sweep":
        return {"csv": inputs.csv}
    if name == "ft_hist":
        return {"episodes": inputs.episodes}
    if name == "trajectories":
        traj: dict[str, list[str]] = {}
        for path in inputs.trajectories:
            traj.setdefault(Path(path).parent.name, []).append(path)  # .../<task>/<policy>/shard0
        dirs = {Path(d).name: d for d in inputs.scenes}  # data/eval/<task>
        return {"traj_files": traj, "scenes_dirs": dirs}
    if name == "mode_trace":
        return {"traj_file": inputs.trajectories}
    if name == "scene_gallery":
        files = {}
        for d in inputs.scenes:
            first = sorted(Path(d).glob("scene_*.json"))[0]
            files[Scene.load(first).map_type] = first
        return {"scene_files": dict(sorted(files.items()))}
    if name == "tsne":
        return {"features": inputs.features}
    raise ValueError(f"unknown figure {name!r}")
