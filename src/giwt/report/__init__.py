"""Report stage (SPEC 7): LaTeX/CSV tables, figures, t-SNE and the paper document."""

from giwt.report.tables import format_mean_std, latex_table, table1, write_table

__all__ = ["format_mean_std", "latex_table", "table1", "write_table"]
