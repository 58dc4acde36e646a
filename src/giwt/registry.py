"""One registry per kind: models from ``conf/model/``, and the policy table.

Adding a model is one file in ``conf/model/`` plus its row here; every other place (the
workflow, the planner's policy factory, the tables and figures) reads these functions.
"""

from __future__ import annotations

from dataclasses import dataclass

from giwt.config.base import CONF_DIR

#: Kinds of turn policy: a fixed rule, a trained model (one per ``conf/model/`` file), the oracle.
KINDS = ("rule", "model", "oracle")


#: Where a model policy's training labels come from: the paper's snapshot datasets, the
#: planner's own key points (docs/design.md#planner-key-points), or the last DAgger round on
#: top of those (docs/design.md#dagger).
SOURCES = ("snapshot", "planner", "dagger")


@dataclass(frozen=True)
class Policy:
    """A turn policy: its name, display label, figure colour and kind; a model policy also
    names the model its checkpoint holds and the labels that model was trained on.
    """

    name: str
    label: str
    colour: str
    kind: str
    model: str | None = None
    source: str = "snapshot"


#: The turn policies of the paper's tables, in display order (Table II rows: the proposed
#: method after its baselines, the oracle last).
_BASE_POLICIES: tuple[Policy, ...] = (
    Policy("left", "turn left", "#949494", "rule"),  # grey
    Policy("right", "turn right", "#de8f05", "rule"),  # orange
    Policy("random", "random", "#cc78bc", "rule"),  # pink
    Policy("cnn", "CNN", "#56b4e9", "model", "cnn"),  # light blue
    Policy("cnn_fused", "CNN (early fusion)", "#0173b2", "model", "cnn_fused"),  # blue
    Policy("sage", "GraphSAGE", "#029e73", "model", "sage"),  # green
    Policy("gat", "GAT", "#ca9161", "model", "gat"),  # brown
    Policy("sage_pos", "GraphSAGE (+ position)", "#66c2a5", "model", "sage_pos"),  # teal
    Policy("gat_pos", "GAT (+ position)", "#e5c494", "model", "gat_pos"),  # tan
    Policy("giwt_skip", "GIWT (skip)", "#c2a5cf", "model", "giwt_skip"),  # variants
    Policy("giwt_root", "GIWT (root)", "#a6dba0", "model", "giwt_root"),
    Policy("giwt", "GIWT (as published)", "#7b3294", "model", "giwt"),  # the paper's method
    Policy("giwt_best", "GIWT (best on val)", "#d7191c", "model", "giwt_best"),  # val only
)
_ORACLE = Policy("astar", "A*", "#222222", "oracle")  # black: the oracle
_SOURCE_LABELS = {"planner": "planner key points", "dagger": "DAgger"}


def _shade(colour: str, towards: int, share: float) -> str:
    """``colour`` (#rrggbb) moved ``share`` of the way towards white (255) or black (0)."""
    rgb = [int(colour[i : i + 2], 16) for i in (1, 3, 5)]
    return "#" + "".join(f"{round(c + (towards - c) * share):02x}" for c in rgb)


def _trained_on(base: Policy, source: str) -> Policy:
    """The policy of ``base``'s model trained on the ``source`` labels: its
    colour a lighter (planner key points) or darker (DAgger) shade of the model's.

    See docs/design.md#planner-key-points and docs/design.md#dagger.
    """
    colour = _shade(base.colour, 255, 0.45) if source == "planner" else _shade(base.colour, 0, 0.4)
    return Policy(
        f"{base.name}_{source}",
        f"{base.label}, {_SOURCE_LABELS[source]}",
        colour,
        "model",
        base.model,
        source,
    )


#: Every turn policy in display order: the paper's, each model on planner key points and
#: after DAgger (the workflow rolls out those that ``eval.policies`` lists), the oracle.
POLICY_TABLE: tuple[Policy, ...] = (
    *_BASE_POLICIES,
    *(
        _trained_on(p, source)
        for source in ("planner", "dagger")
        for p in _BASE_POLICIES
        if p.kind == "model"
    ),
    _ORACLE,
)


def model_names() -> list[str]:
    """The models: one config file each in ``conf/model/`` (cnn, gat, giwt, sage)."""
    return sorted(p.stem for p in (CONF_DIR / "model").glob("*.yaml"))


def policy_names() -> tuple[str, ...]:
    """Every turn policy name, in display order."""
    return tuple(p.name for p in POLICY_TABLE)


def model_policies() -> tuple[str, ...]:
    """The policies backed by a trained checkpoint, in display order."""
    return tuple(p.name for p in POLICY_TABLE if p.kind == "model")


def snapshot_models() -> tuple[str, ...]:
    """The models trained on the paper's snapshot datasets, in display order (Table I)."""
    return tuple(p.name for p in POLICY_TABLE if p.kind == "model" and p.source == "snapshot")


def policy(name: str) -> Policy:
    """The table row of a policy or model name.

    Raises:
        KeyError: an unknown name (the message lists the known ones).
    """
    for p in POLICY_TABLE:
        if p.name == name:
            return p
    raise KeyError(f"unknown policy {name!r}: choose one of {', '.join(policy_names())}")


def labels() -> dict[str, str]:
    """Display label of every policy and model, in display order."""
    return {p.name: p.label for p in POLICY_TABLE}


def model_labels() -> dict[str, str]:
    """Display label of every model, in display order (Table I rows)."""
    return {p.name: p.label for p in POLICY_TABLE if p.kind == "model" and p.source == "snapshot"}
