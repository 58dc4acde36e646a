"""Test-split statistics from the dataset manifests for Table I's extra columns.

See docs/design.md#experiments-and-outputs.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path

#: Table I's columns from the dataset manifests: CSV name -> key of ``counts.test``.
SPLIT_COLUMNS = {"test_mean_nodes": "mean_nodes", "test_left_share": "left_share"}


def manifest_test_splits(manifests: Iterable[str | os.PathLike]) -> dict[str, dict]:
    """Per dataset, the test split's graphs, mean nodes per graph and left share, read
    from the ``manifest.json`` of each dataset (with the file, for errors).

    Raises:
        ValueError: a manifest without the test counts (the message names the file).
    """
    out = {}
    for f in manifests:
        m = json.loads(Path(f).read_text())
        try:
            test = m["counts"]["test"]
            out[m["dataset"]] = {
                "file": str(f),
                "graphs": int(test["graphs"]),
                **{col: float(test[key]) for col, key in SPLIT_COLUMNS.items()},
            }
        except (KeyError, TypeError) as err:
            raise ValueError(f"{f}: not a dataset manifest with test counts ({err})") from err
    return out


def split_columns(split: dict | None, graphs: int) -> dict[str, float]:
    """A Table I row's manifest columns (NaN without a manifest), its graph count checked."""
    if split is None:
        return dict.fromkeys(SPLIT_COLUMNS, float("nan"))
    if split["graphs"] != graphs:
        raise ValueError(
            f"{split['file']}: the manifest's test split has {split['graphs']} graphs, the "
            f"predictions {graphs}: the runs were not scored on this dataset build"
        )
    return {col: split[col] for col in SPLIT_COLUMNS}
