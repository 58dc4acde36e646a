"""The figure registry: every paper figure once, with its plot, inputs,
caption and config reads.

The workflow makes one rule per entry (its named inputs from :attr:`Figure.inputs`), the
paper takes the captions from here, and adding a figure is one entry plus its plot
function. The module imports no plotting library, so the Snakefile can read it cheaply.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

#: Config keys every figure reads: the file formats it is saved in.
COMMON_READS = ("report.formats",)


@dataclass(frozen=True)
class Figure:
    """One paper figure.

    Attributes:
        name: file stem under ``results/figures/`` and the rule name's suffix.
        plot: ``module:function`` that draws it from saved results.
        inputs: names of the rule's inputs (the workflow maps each to its files).
        arguments: (named inputs, cfg) -> keyword arguments of ``plot`` (stem and
            formats are added).
        caption: the caption in the paper (LaTeX).
        reads: config keys the plot reads besides :data:`COMMON_READS`.
    """

    name: str
    plot: str
    inputs: tuple[str, ...]
    arguments: Callable[[Mapping[str, Any], DictConfig], dict]
    caption: str
    reads: tuple[str, ...] = ()

    @property
    def config_reads(self) -> tuple[str, ...]:
        """Every config key the figure's rule depends on (its rerun digest)."""
        return COMMON_READS + self.reads


def _trajectory_arguments(inputs: Mapping[str, Any], cfg: DictConfig) -> dict:
    traj: dict[str, list[str]] = {}
    for path in inputs["trajectories"]:
        traj.setdefault(Path(path).parent.name, []).append(path)  # .../<task>/<policy>/shard0
    dirs = {Path(d).name: d for d in inputs["scenes"]}  # data/eval/<task>
    return {
        "traj_files": traj,
        "scenes_dirs": dirs,
        "policies": tuple(cfg.report.trajectory_policies),
    }


def _gallery_arguments(inputs: Mapping[str, Any], cfg: DictConfig) -> dict:
    from giwt.world import Scene
    from giwt.world.scene import scene_files

    files = {}
    for d in inputs["scenes"]:
        first = next(iter(scene_files(d).values()))
        files[Scene.load(first).map_type] = first
    return {"scene_files": dict(sorted(files.items()))}


def _only(arg: str, key: str) -> Callable[[Mapping[str, Any], DictConfig], dict]:
    def arguments(inputs: Mapping[str, Any], cfg: DictConfig) -> dict:
        value = inputs[key]
        if not isinstance(value, (str, Path)):  # a one-file list
            (value,) = list(value)
        return {arg: str(value)}

    return arguments


def _tsne_arguments(inputs: Mapping[str, Any], cfg: DictConfig) -> dict:
    return {
        "features_npz": str(inputs["features"]),
        "perplexity": float(cfg.report.tsne_perplexity),
        "seed": int(cfg.seed),
    }


#: Every figure of the paper, in the paper's order.
FIGURES: dict[str, Figure] = {
    f.name: f
    for f in (
        Figure(
            "fov_sweep",
            "giwt.report.figures:plot_fov_sweep",
            ("csv",),
            _only("csv", "csv"),
            "Test accuracy against perception radius $R_{FOV}$ (data regenerated at each "
            "radius), one line per model of the sweep (\\texttt{fov.models}, named in the "
            "legend).",
        ),
        Figure(
            "tsne",
            "giwt.report.tsne:plot_tsne",
            ("features",),
            _tsne_arguments,
            "t-SNE of a trained GIWT on a test split: raw input, encoder output, graph layer "
            "output and final layer, coloured by the expert label.",
            ("report.tsne_perplexity", "seed"),
        ),
        Figure(
            "ft_hist",
            "giwt.report.figures:plot_ft_hist",
            ("episodes",),
            _only("episodes_csv", "episodes"),
            "Flowtime increase $FT=(l-l^\\star)/l^\\star$ of GIWT against always turning "
            "right, Task I and Task II.",
        ),
        Figure(
            "trajectories",
            "giwt.report.trajectories:plot_trajectories",
            ("trajectories", "scenes"),
            _trajectory_arguments,
            "Example maps with the trajectories of two turn policies, the decision "
            "points and the neighbours in contact at each decision.",
            ("report.trajectory_policies",),
        ),
        Figure(
            "mode_trace",
            "giwt.report.figures:plot_mode_trace",
            ("trajectories",),
            _only("traj_file", "trajectories"),
            "DHbug mode trace of one episode (modes A-F, waiting W).",
        ),
        Figure(
            "scene_gallery",
            "giwt.report.figures:plot_scene_gallery",
            ("scenes",),
            _gallery_arguments,
            "One example map per type: A (boxes), B (cylinders), C (mixed).",
        ),
        Figure(
            "model_input",
            "giwt.report.model_input:plot_model_input",
            ("split",),
            _only("split", "split"),
            "One decision's input (the paper's Fig.~3b): the deciding robot's goal-frame "
            "local map with the $7\\times7$ cell grid over $[-R_{FOV}, R_{FOV}]^2$, its "
            "neighbours and their cells marked, and every node's occupied and observed-free "
            "channels.",
            ("report.model_input_data",),
        ),
    )
}


def figure(name: str) -> Figure:
    """The registry entry of a figure.

    Raises:
        KeyError: an unknown name (the message lists the known ones).
    """
    if name not in FIGURES:
        raise KeyError(f"unknown figure {name!r}: choose one of {', '.join(FIGURES)}")
    return FIGURES[name]


def plot_function(fig: Figure) -> Callable[..., dict]:
    """Import the plot function of a registry entry."""
    import importlib

    module, _, fn = fig.plot.partition(":")
    return getattr(importlib.import_module(module), fn)
