"""The fusion study's summary: its tables as Markdown, verdicts in plain words, provenance.

``results/fusion.md`` has the form of ``results/summary.md`` (giwt.report.summary): every
table of the ``fusion`` target read from the CSV that its LaTeX comes from, then one verdict
a part, each generated from those numbers, then the provenance block. A verdict counts a
difference as shown only when its 95 % interval excludes 0, and says which gain the
intervals exclude.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import DictConfig

from giwt.config.digest import reads
from giwt.registry import labels
from giwt.report.summary import (
    latex_to_markdown,
    paper_table1_of,
    provenance,
    read_table,
    summary_markdown,
)
from giwt.report.verdicts import FUSION_MODELS, exclusion_sentence, paper_gain
from giwt.utils import write_json, write_text

#: The GIWT row whose verdicts the study reports first: the variant chosen on validation.
DESIGNATED = "giwt_best"


def _pm(value: float) -> str:
    """A signed difference with three decimals."""
    return format(float(value), "+.3f")


def _share(part: float, whole: float) -> str:
    """``part`` of ``whole`` as a whole-number percentage."""
    return f"{100.0 * part / whole:.0f} %" if whole else "--"


def _tally(rows: pd.DataFrame, lo: str = "ci_lo", hi: str = "ci_hi") -> str:
    """How many rows' intervals show better, worse, or neither."""
    better = int((rows[lo] > 0).sum())
    worse = int((rows[hi] < 0).sum())
    return (
        f"better on {better}, worse on {worse}, indistinguishable on {len(rows) - better - worse}"
    )


def strata_verdict(frame: pd.DataFrame) -> str:
    """E1: how many test graphs have anyone to fuse, and the paired gain in each stratum."""
    model = DESIGNATED if (frame.model == DESIGNATED).any() else frame.model.iloc[0]
    rows = frame[frame.model == model]
    counts = rows[rows.kind == "count"]
    total = counts.groupby("dataset").test_graphs.sum()
    per_stratum = counts.groupby("stratum", sort=False).test_graphs.sum()
    shares = "; ".join(f"{s}: {_share(n, total.sum())}" for s, n in per_stratum.items())
    gains = []
    for stratum, cell in rows.groupby("stratum", sort=False):
        cell = cell.dropna(subset=["ci_lo", "ci_hi"])
        if cell.empty:
            continue
        gains.append(
            f"{stratum}: {_tally(cell)} of {len(cell)} datasets (widest upper end "
            f"{_pm(cell.ci_hi.max())})"
        )
    name = labels()[model]
    return (
        "**Is there anyone to fuse?** Of the "
        f"{int(total.sum())} test graphs, by their number of neighbours: {shares}. A graph "
        f"without neighbours gives fusion nothing to add. {name} minus CNN by stratum "
        f"(paired on seeds and test graphs): {'; '.join(gains)}."
    )


def ablation_verdict(frame: pd.DataFrame) -> str:
    """E1: what each graph model loses when its neighbours are dropped or swapped."""
    name = labels()
    parts = []
    for model in dict.fromkeys(frame.model):
        rows = frame[frame.model == model]
        text = []
        for variant, what in (("dropped", "dropped"), ("swapped", "swapped for another graph's")):
            lo, hi = f"diff_{variant}_lo", f"diff_{variant}_hi"
            text.append(
                f"with the neighbours {what}, {_tally(rows, lo, hi)} of {len(rows)} datasets "
                f"(differences {_pm(rows[f'diff_{variant}'].min())} to "
                f"{_pm(rows[f'diff_{variant}'].max())})"
            )
        parts.append(f"{name[model]}: " + "; ".join(text) + ".")
    return (
        "**Does a graph model use its neighbours' maps?** Test accuracy against the model "
        "as trained, re-scored on its own test graphs, paired: " + " ".join(parts)
    )


def baselines_verdict(frame: pd.DataFrame) -> str:
    """E2 and the fair baselines: each fusion baseline minus CNN over its datasets, and the
    largest gain that its intervals leave open."""
    name = labels()
    parts = []
    for model in dict.fromkeys(frame.model):
        rows = frame[frame.model == model]
        parts.append(
            f"{name[model]}: {_tally(rows)} of {len(rows)} datasets (differences "
            f"{_pm(rows.diff_mean.min())} to {_pm(rows.diff_mean.max())}; no interval "
            f"reaches above {_pm(rows.ci_hi.max())})"
        )
    return (
        "**Do fairer graph baselines, or the simplest fusion, beat CNN?** GraphSAGE and GAT "
        "given GIWT's neighbour position, and the CNN on the team's maps drawn into one "
        "canvas, each minus Table I's CNN, paired: " + "; ".join(parts) + "."
    )


def _ci(row: Any, column: str, fmt: str = "+.3f") -> str:
    """``value [lo, hi]`` of a row's column and its interval columns."""
    lo, hi = getattr(row, f"{column}_lo"), getattr(row, f"{column}_hi")
    text = format(float(getattr(row, column)), fmt)
    if pd.isna(lo) or pd.isna(hi):
        return text
    return f"{text} [{format(float(lo), fmt)}, {format(float(hi), fmt)}]"


def oracle_verdict(frame: pd.DataFrame) -> str:
    """E2: how often A* on the map known from more scans picks the label's turn."""
    rows = frame[frame.kind == "task"] if (frame.kind == "task").any() else frame
    parts = []
    for row in rows.itertuples():
        parts.append(
            f"{row.group} ({int(row.graphs)} test graphs on {int(row.maps)} maps): node 0's "
            f"own scan {_ci(row, 'agree_own', '.3f')}; adding its neighbours' scans "
            f"{_ci(row, 'gain_neighbours')} (turns flipped to the label "
            f"{float(row.flip_neighbours_right):.3f}, away from it "
            f"{float(row.flip_neighbours_wrong):.3f}); the whole team's "
            f"{_ci(row, 'gain_team')}"
        )
    return (
        "**How much is there to fuse?** A* on the map known from scans agrees with the "
        "expert's turn on the full map: " + "; ".join(parts) + ". It measures how often the "
        "teammates' scans change the turn that the known map implies, at this communication "
        "radius."
    )


def split_verdict(frame: pd.DataFrame) -> str:
    """E4: each graph model minus CNN under a split by map and a split by sample."""
    name = labels()
    parts = []
    for dataset in dict.fromkeys(frame.dataset):
        rows = frame[(frame.dataset == dataset) & frame.baseline.notna()]
        seen = frame[(frame.dataset == dataset) & (frame.split_by == "sample")].seen_map_share
        cells = [
            f"{name[r.model]} by {r.split_by} {_pm(r.diff_mean)} [{_pm(r.diff_lo)}, "
            f"{_pm(r.diff_hi)}]"
            for r in rows.itertuples()
        ]
        share = f"{_share(float(seen.iloc[0]), 1.0)} of its test graphs on a training map"
        parts.append(
            f"{dataset} (by sample: {share if len(seen) else 'not run'}): " + "; ".join(cells)
        )
    return (
        "**Does the split protocol make fusion look better?** Each graph model minus CNN, "
        "paired within a protocol: " + ". ".join(parts) + "."
    )


def plumbing_verdict(frame: pd.DataFrame) -> str:
    """The plumbing check: a neighbour whose map carries the label must be read."""
    name = labels()
    means = frame[frame.seed.astype(str) == "mean"]
    parts = [
        f"{name[r.model]} {_ci(r, 'acc', '.3f')} on {r.dataset} "
        f"({'reaches' if bool(r.passes) else 'misses'} {float(r.threshold):.2f})"
        for r in means.itertuples()
    ]
    return (
        "**Does information flow from a neighbour's map to the decision?** With one "
        "synthetic neighbour whose map marks the label's side, test accuracy: "
        + "; ".join(parts)
        + ". The CNN sees node 0 only and is the contrast."
    )


def knn_verdict(frame: pd.DataFrame) -> str:
    """How well the label separates at each depth of the t-SNE features, as a number."""
    parts = []
    for r in frame.itertuples():
        text = f"{r.depth} {_ci(r, 'acc', '.3f')}"
        if not pd.isna(r.diff_input):
            text += f" ({_ci(r, 'diff_input')} against the input)"
        parts.append(text)
    k, n = int(frame.k.iloc[0]), int(frame.points.iloc[0])
    return (
        f"**Where do the features separate the turns?** Leave-one-out {k}-NN accuracy of the "
        f"label on {n} test graphs' features, by depth: " + "; ".join(parts) + "."
    )


def rcom_verdict(frame: pd.DataFrame) -> str:
    """E3: each model's and the oracle's gain over its baseline as r_com grows."""
    name = {**labels(), "oracle": "The oracle (neighbours' scans over node 0's own)"}
    parts = []
    for pool, rows in frame.groupby("pool", sort=False):
        radii = sorted(rows.r_com.unique())
        neighbours = rows.drop_duplicates("r_com").set_index("r_com").mean_neighbours
        curves = []
        for curve, cells in rows.groupby("curve", sort=False):
            cells = cells.sort_values("r_com")
            shown = "; ".join(
                f"{r.r_com:g} m {_pm(r.gain)} [{_pm(r.ci_lo)}, {_pm(r.ci_hi)}]"
                for r in cells.itertuples()
            )
            curves.append(f"{name.get(curve, curve)}: {shown}")
        mean = ", ".join(f"{neighbours[r]:.1f} at {r:g} m" for r in radii)
        parts.append(f"{pool} (mean neighbours {mean}): " + ". ".join(curves))
    return (
        "**Does a longer communication radius give fusion more to use?** Each model's paired "
        "gain over CNN, and the oracle's, against r_com at a fixed r_fov: " + ". ".join(parts) + "."
    )


def leave_verdict(frame: pd.DataFrame) -> str:
    """Item 7: what our leave rule's distance condition costs the fixed-turn policies."""
    name = labels()
    parts = []
    for row in frame.itertuples():
        parts.append(
            f"Task {row.task} {name.get(row.policy, row.policy)}: SR "
            f"{_ci(row, 'sr_distbug', '.3f')} with ours, {_ci(row, 'sr_paper', '.3f')} with "
            f"the paper's; on the {int(row.paired_robots)} robots both bring home, APL "
            f"{float(row.apl_common_distbug):.2f} m against {float(row.apl_common_paper):.2f} m, "
            f"a reduction of {_ci(row, 'apl_reduction')} by the paper's rule"
        )
    return (
        "**Does our leave rule lengthen the fixed-turn paths?** Each fixed turn rolled out on "
        "the same maps with the paper's leave condition alone (which can circle in a trap "
        "until the time runs out) and with ours (that condition and being closer to the goal "
        "than where the obstacle was met): " + "; ".join(parts) + "."
    )


def cylinder_verdict(frame: pd.DataFrame) -> str:
    """Item 7: the graph models' paired gain over CNN under both readings of the size."""
    name = labels()
    parts = []
    rows = frame[frame.model != "cnn"]
    for (dataset, model), g in rows.groupby(["dataset", "model"], sort=False):
        by = {r.cylinder_size: r for r in g.itertuples()}
        text = "; ".join(
            f"{_ci(r, 'diff')} by {size} ({float(r.test_mean_nodes):.2f} nodes a graph)"
            for size, r in by.items()
        )
        parts.append(f"{dataset}, {name[model]} minus CNN: {text}")
    return (
        "**Do denser cylinder maps leave more to fuse?** The cylinders drawn by base radius "
        "(the paper's words) against by diameter (ours), paired on seeds and test graphs: "
        + ". ".join(parts)
        + "."
    )


#: The verdict of each fusion table, by its CSV's file stem.
VERDICTS: dict[str, Callable[[pd.DataFrame], str]] = {
    "table1_by_neighbours": strata_verdict,
    "neighbour_ablation": ablation_verdict,
    "table1_fusion_paired": baselines_verdict,
    "fusion_oracle": oracle_verdict,
    "split_protocol": split_verdict,
    "fusion_plumbing": plumbing_verdict,
    "tsne_knn": knn_verdict,
    "fusion_vs_rcom": rcom_verdict,
    "leave_rule": leave_verdict,
    "cylinder_size": cylinder_verdict,
}


def exclusion_verdict(paired: pd.DataFrame, gains: Mapping[str, float]) -> str:
    """The paper's claim against Table I: the gains over CNN that the intervals exclude."""
    rows = paired[paired.model.isin(FUSION_MODELS)]
    sentence = exclusion_sentence(rows, gains)
    return latex_to_markdown(f"**What Table I excludes.** {sentence}") if sentence else ""


def fusion_verdicts(
    frames: Mapping[str, pd.DataFrame], paired: pd.DataFrame | None, gains: Mapping[str, float]
) -> list[str]:
    """One verdict per table that has one, after the Table I exclusion, in table order."""
    out = [exclusion_verdict(paired, gains)] if paired is not None else []
    for path, frame in frames.items():
        verdict = VERDICTS.get(Path(path).stem)
        if verdict is not None and not frame.empty:
            out.append(verdict(frame))
    return [v for v in out if v]


@reads("profile", "report.paper_table1")
def write_fusion_summary(
    cfg: DictConfig,
    tables: Sequence[str | os.PathLike],
    *,
    paired_csv: str | os.PathLike | None,
    out_md: str | os.PathLike,
    out_json: str | os.PathLike,
    source_dir: str | os.PathLike,
    bench_dir: str | os.PathLike,
    patterns: Mapping[str, str],
    skip: Sequence[str] = (),
) -> dict[str, Any]:
    """Write ``fusion.md`` (tables, verdicts, provenance) and its provenance JSON.

    Run from a clean directory, the benchmark files under ``bench_dir`` are the fusion
    target's jobs only, so the job seconds are the study's own.
    """
    frames = {str(path): read_table(path) for path in tables}
    paired = read_table(paired_csv) if paired_csv is not None else None
    verdicts = fusion_verdicts(frames, paired, paper_gain(paper_table1_of(cfg)))
    prov = provenance(cfg, source_dir, bench_dir, patterns, skip)
    write_text(out_md, summary_markdown(frames, verdicts, prov, title="Fusion study"))
    write_json(out_json, prov)
    return prov
