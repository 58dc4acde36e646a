"""Former name of :mod:`giwt.report.entry_points` (the report rules' entry points)."""

from giwt.report.entry_points import build_paper, draw_figure, stem_of, tsne_features_file

__all__ = ["build_paper", "draw_figure", "stem_of", "tsne_features_file"]
