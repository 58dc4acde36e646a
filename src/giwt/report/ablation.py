"""The GIWT ablation: its cells, its table, and the variant chosen
on the validation split only, which ``model=giwt_best`` trains everywhere.

See docs/design.md#information-gain-beta and docs/design.md#giwt-self-term.

The grid is ``+experiment=giwt_ablation``'s sweep (self_term x beta x pos_embedding), or
``report.ablation.grid`` where a profile cuts it. The choice is the cell with the highest
validation accuracy, averaged over the ablation seeds; ties go to the earlier cell in grid
order (the literal equations first). Test accuracy is reported beside it and never read by
the choice.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from giwt.config.base import CONF_DIR, ConfigError
from giwt.config.digest import reads
from giwt.model_options import VARIANT_KEYS, validate_model_cfg
from giwt.utils import write_text

if TYPE_CHECKING:  # pandas is imported where a table is built, not when the workflow parses
    import pandas as pd

#: The ablation experiment whose sweep is the full grid.
EXPERIMENT_FILE = CONF_DIR / "experiment" / "giwt_ablation.yaml"


def _parse_choice(text: str) -> Any:
    """One value of a Hydra sweep list (``true`` -> True, else the string)."""
    return {"true": True, "false": False}.get(text.strip().lower(), text.strip())


def experiment_grid() -> dict[str, list]:
    """The full grid of ``+experiment=giwt_ablation``, read from its sweeper params."""
    params = OmegaConf.load(EXPERIMENT_FILE).hydra.sweeper.params
    grid = {
        key.removeprefix("model."): [_parse_choice(v) for v in str(value).split(",")]
        for key, value in params.items()
    }
    if set(grid) != set(VARIANT_KEYS):
        raise ConfigError(
            f"{EXPERIMENT_FILE}: sweeps {sorted(grid)}, expected the model "
            f"keys {list(VARIANT_KEYS)}"
        )
    return grid


def ablation_grid(cfg: DictConfig) -> dict[str, list]:
    """The grid the workflow runs: ``report.ablation.grid`` (a profile's cut) or the full one.

    Raises:
        ConfigError: a grid with other keys, an empty axis, or an invalid value.
    """
    grid = cfg.report.ablation.grid
    if grid is None:
        return experiment_grid()
    grid = OmegaConf.to_container(grid, resolve=True)
    if not isinstance(grid, dict) or set(grid) != set(VARIANT_KEYS):
        raise ConfigError(
            f"config field report.ablation.grid={grid!r}: must map exactly "
            f"{', '.join(VARIANT_KEYS)} to lists of values"
        )
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(
                f"config field report.ablation.grid.{key}={values!r}: must be a non-empty list"
            )
        for value in values:
            try:
                validate_model_cfg({key: value})
            except ConfigError as err:
                raise ConfigError(f"config field report.ablation.grid.{key}: {err}") from err
    return grid


def cell_name(variant: Mapping[str, Any]) -> str:
    """A path-safe name of one cell: ``root-learned-pos``."""
    pos = "pos" if variant["pos_embedding"] else "nopos"
    return f"{variant['self_term']}-{variant['beta']}-{pos}"


def ablation_cells(cfg: DictConfig) -> dict[str, dict[str, Any]]:
    """Every cell of the grid, by name, in grid order (the first axis slowest)."""
    grid = ablation_grid(cfg)
    cells = {}
    for values in itertools.product(*(grid[k] for k in VARIANT_KEYS)):
        variant = dict(zip(VARIANT_KEYS, values, strict=True))
        cells[cell_name(variant)] = variant
    return cells


def cell_overrides(cfg: DictConfig, cell: str) -> list[str]:
    """The model overrides of one cell (``model=giwt`` plus its three options).

    Raises:
        ConfigError: a cell that is not in the grid.
    """
    cells = ablation_cells(cfg)
    if cell not in cells:
        raise ConfigError(f"unknown ablation cell {cell!r}; the grid has {list(cells)}")
    variant = cells[cell]
    return [
        "model=giwt",
        *(f"model.{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in variant.items()),
    ]


def _runs(metrics_files: Iterable[str | os.PathLike]) -> list[dict]:
    """Each ablation run's cell, seed, validation and test accuracy and test predictions."""
    from giwt.train.predictions import FILE_NAME, read_predictions

    runs = []
    for f in metrics_files:
        m = json.loads(Path(f).read_text())
        variant = m.get("variant")
        if not isinstance(variant, dict) or set(variant) != set(VARIANT_KEYS):
            raise ValueError(f"{f}: metrics without the GIWT variant ({list(VARIANT_KEYS)})")
        runs.append(
            {
                "cell": cell_name(variant),
                "variant": variant,
                "seed": int(m["seed"]),
                "dataset": m["dataset"],
                "val_acc": float(m["val_acc"]),
                "test_acc": float(m["test_acc"]),
                "predictions": read_predictions(Path(f).parent / FILE_NAME),
            }
        )
    if not runs:
        raise ValueError("giwt ablation: no metrics files given")
    return runs


def choose_variant(frame: pd.DataFrame) -> pd.Series:
    """The row with the highest mean validation accuracy; the first such row on a tie."""
    return frame.iloc[int(np.argmax(frame.val_acc.to_numpy()))]


def runs_by_cell(cfg: DictConfig, metrics_files: Iterable[str | os.PathLike]) -> dict[str, list]:
    """The ablation runs grouped by grid cell, in grid order, each group sorted by seed.

    Raises:
        ValueError: runs of a cell that is not in the grid, or a grid cell without runs.
    """
    cells = ablation_cells(cfg)
    by_cell: dict[str, list[dict]] = {}
    for r in _runs(metrics_files):
        if r["cell"] not in cells:
            raise ValueError(
                f"giwt ablation: a run of cell {r['cell']!r}, which is not in the "
                f"grid {list(cells)}"
            )
        by_cell.setdefault(r["cell"], []).append(r)
    missing = [c for c in cells if c not in by_cell]
    if missing:
        raise ValueError(f"giwt ablation: no runs of cells {missing}")
    return {c: sorted(by_cell[c], key=lambda r: r["seed"]) for c in cells}


def ablation_choice(cfg: DictConfig, by_cell: Mapping[str, list]) -> dict[str, Any]:
    """The variant ``giwt_best`` trains: the cell of the highest mean validation accuracy
    over seeds (:func:`choose_variant`); nothing of the test split is read.
    """
    import pandas as pd

    frame = pd.DataFrame(
        {
            "cell": list(by_cell),
            "val_acc": [float(np.mean([r["val_acc"] for r in g])) for g in by_cell.values()],
        }
    )
    best = choose_variant(frame)
    group = by_cell[best.cell]
    return {
        "variant": {k: _plain(v) for k, v in ablation_cells(cfg)[best.cell].items()},
        "cell": best.cell,
        "val_acc": float(best.val_acc),
        "dataset": group[0]["dataset"],
        "seeds": [r["seed"] for r in group],
        "criterion": "highest mean validation accuracy over seeds; test split not read",
    }


@reads("report.ablation")
def write_ablation_choice(
    cfg: DictConfig, metrics_files: Iterable[str | os.PathLike], path: str | os.PathLike
) -> dict[str, Any]:
    """Write the choice file of ``giwt_best`` from the cells' validation accuracy only.

    Its own rule, which reads neither the bootstrap nor the seed of the intervals, so that
    editing how the table reports leaves the choice, and the trainings that read it, alone.
    """
    choice = ablation_choice(cfg, runs_by_cell(cfg, metrics_files))
    write_choice(path, choice)
    return choice


@reads("report.ablation", "report.bootstrap", "seed", "profile")
def write_ablation(cfg: DictConfig, metrics_files: Iterable[str | os.PathLike], output) -> dict:
    """Write the ablation table (``.tex``, ``.csv``), the chosen cell marked.

    ``output`` has attributes tex and csv (paths). Rows follow the grid order; each has the
    mean validation accuracy over seeds (the criterion) and the test accuracy with a 95 %
    crossed seed x test-graph bootstrap interval (reported, never chosen on).

    Raises:
        ValueError: runs of a cell that is not in the grid, or a grid cell without runs.
    """
    import pandas as pd

    from giwt.report.tables import dataset_column, format_interval, latex_table
    from giwt.stats import accuracy_interval, correct_matrix

    cells = ablation_cells(cfg)
    by_cell = runs_by_cell(cfg, metrics_files)
    choice = ablation_choice(cfg, by_cell)
    rows = []
    for name, variant in cells.items():
        group = by_cell[name]
        ci = accuracy_interval(
            correct_matrix([r["predictions"] for r in group]),
            n_boot=int(cfg.report.bootstrap),
            seed=int(cfg.seed),
        )
        rows.append(
            {
                "cell": name,
                **variant,
                "dataset": group[0]["dataset"],
                "seeds": len(group),
                "val_acc": float(np.mean([r["val_acc"] for r in group])),
                "test_acc": ci.estimate,
                "test_lo": ci.lo,
                "test_hi": ci.hi,
            }
        )
    frame = pd.DataFrame(rows)
    best = frame.set_index("cell", drop=False).loc[choice["cell"]]
    frame["chosen"] = frame.cell == best.cell
    shown = pd.DataFrame(
        index=frame.cell.to_list(),
        data={
            "self term": frame.self_term.to_list(),
            "beta": frame.beta.to_list(),
            "pos. emb.": np.where(frame.pos_embedding, "yes", "no"),
            "val Acc": [f"{v:.3f}" for v in frame.val_acc],
            "test Acc": [
                format_interval(r.test_acc, r.test_lo, r.test_hi, ".3f") for r in frame.itertuples()
            ],
            "chosen": np.where(frame.chosen, "yes", ""),
        },
    )
    bold = pd.DataFrame(False, index=shown.index, columns=shown.columns)
    bold.loc[best.cell, "val Acc"] = True
    seeds = int(frame.seeds.max())
    caption = (
        f"GIWT ablation on dataset {dataset_column(best.dataset)} (profile {cfg.profile}, {seeds} "
        f"seed{'s' if seeds > 1 else ''}, {len(frame)} cells): the self term and "
        "information-gain weight and the positional embedding. The variant "
        "trained as ``GIWT (best on val)'' is the cell with the highest mean validation "
        "accuracy (bold); test accuracy, with a 95\\% seed x test-graph bootstrap "
        "interval, is shown but not used to choose."
    )
    write_text(output.tex, latex_table(shown, bold, caption, "table:giwt_ablation"))
    write_text(output.csv, frame.to_csv(index=False))
    return {"frame": frame, "choice": choice}


def write_choice(path: str | os.PathLike, choice: Mapping[str, Any]) -> bool:
    """Write the choice file as :func:`giwt.utils.write_json` does (atomically), unless it
    already holds those bytes: an unchanged choice keeps its file and mtime, so the trainings
    of ``giwt_best`` that read it do not rerun. Returns whether it was written.
    """
    text = json.dumps(choice, indent=1, sort_keys=True) + "\n"
    try:
        if Path(path).read_bytes() == text.encode():
            return False
    except FileNotFoundError:
        pass
    write_text(path, text)
    return True


def _plain(value: Any) -> Any:
    """A numpy scalar as the plain Python value JSON needs."""
    return value.item() if hasattr(value, "item") else value
