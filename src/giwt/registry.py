"""One registry per kind (issue 8): models from ``conf/model/``, and the policy table.

Adding a model is one file in ``conf/model/`` plus its row here; every other place (the
workflow, the planner's policy factory, the tables and figures) reads these functions.
"""

from __future__ import annotations

from dataclasses import dataclass

from giwt.config import CONF_DIR

#: Kinds of turn policy: a fixed rule, a trained model (one per ``conf/model/`` file), the oracle.
KINDS = ("rule", "model", "oracle")


@dataclass(frozen=True)
class Policy:
    """A turn policy: its name, display label, figure colour and kind."""

    name: str
    label: str
    colour: str
    kind: str


#: Every turn policy in display order (Table II rows: the proposed method last).
POLICY_TABLE: tuple[Policy, ...] = (
    Policy("left", "turn left", "#949494", "rule"),      # grey
    Policy("right", "turn right", "#de8f05", "rule"),    # orange
    Policy("random", "random", "#cc78bc", "rule"),       # pink
    Policy("cnn", "CNN", "#56b4e9", "model"),            # light blue
    Policy("sage", "GraphSAGE", "#029e73", "model"),     # green
    Policy("gat", "GAT", "#ca9161", "model"),            # brown
    Policy("astar", "A*", "#222222", "oracle"),          # black: the oracle
    Policy("giwt_skip", "GIWT (skip, D11)", "#c2a5cf", "model"),  # light purple: variants
    Policy("giwt_root", "GIWT (root, D11)", "#a6dba0", "model"),  # light green
    Policy("giwt", "GIWT (as published)", "#7b3294", "model"),    # purple: the paper's method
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
    return {p.name: p.label for p in POLICY_TABLE if p.kind == "model"}
