# Machine-local overrides (optional, git-ignored copies may replace this file).
