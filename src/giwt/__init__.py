"""giwt: reproducible pipeline for GIWT collaborative multi-robot navigation.

The subpackages follow the pipeline (docs/design.md#package-layout): config/tracking ->
world -> sensing -> expert -> data -> models -> train -> planner -> sim -> report -> bench.
Nothing heavy happens at import time.
"""

__version__ = "0.1.0"
