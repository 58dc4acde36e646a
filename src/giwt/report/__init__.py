"""Report stage: LaTeX/CSV tables, figures, t-SNE and the paper document.

See docs/design.md#experiments-and-outputs.

The table helpers are imported on first use, so that a module of this package which needs
no pandas (the ablation grid the workflow reads at parse time) does not load it.
"""

from __future__ import annotations

from typing import Any

__all__ = ["format_mean_std", "latex_table", "table1", "write_table"]


def __getattr__(name: str) -> Any:
    """``giwt.report.table1`` and the other table helpers, from :mod:`giwt.report.tables`."""
    if name in __all__:
        from giwt.report import tables

        return getattr(tables, name)
    raise AttributeError(f"module 'giwt.report' has no attribute {name!r}")
