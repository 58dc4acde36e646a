"""The Snakemake workflow (STYLE 17): lint, dry runs, bad config, and one tiny end-to-end run."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def snakemake(args, tmp_path, env, timeout=600):
    """Run snakemake on the repository's Snakefile with tmp_path as working directory."""
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(tmp_path),
           *args]
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=timeout)


class TestWorkflowStatic:
    """Parse-time checks: lint, dry runs, config validation."""

    def test_lint_only_conda(self, tmp_path, repo_env):
        """--lint reports nothing but the waived conda/container lint."""
        out = snakemake(["--lint"], tmp_path, repo_env)
        lints = [l for l in out.stdout.splitlines() + out.stderr.splitlines()
                 if l.startswith("    * ")]
        assert lints, out.stdout + out.stderr  # the conda lint is expected on every rule
        assert all("conda environment or container" in l for l in lints), lints

    @pytest.mark.parametrize("profile", ["tiny", "quick", "paper"])
    def test_dry_run(self, tmp_path, repo_env, profile):
        """Every profile resolves its DAG."""
        out = snakemake(["-n", "-q", "--config", f"profile={profile}"], tmp_path, repo_env)
        assert out.returncode == 0, out.stderr[-3000:]

    def test_unknown_profile(self, tmp_path, repo_env):
        """An unknown profile is refused by the schema before any job runs."""
        out = snakemake(["-n", "--config", "profile=huge"], tmp_path, repo_env)
        assert out.returncode != 0 and "huge" in out.stdout + out.stderr
        assert not (tmp_path / "data").exists()

    def test_bad_override(self, tmp_path, repo_env):
        """A Hydra override that breaks the config schema is refused at parse time."""
        out = snakemake(["-n", "--config", "overrides=[sensor.beams=4]"], tmp_path, repo_env)
        assert out.returncode != 0 and "sensor.beams" in out.stdout + out.stderr

    def test_unknown_config_key(self, tmp_path, repo_env):
        """A Snakemake config key outside the JSON schema is refused."""
        out = snakemake(["-n", "--config", "epochs=3"], tmp_path, repo_env)
        assert out.returncode != 0 and "epochs" in out.stdout + out.stderr

    def test_report_annotations(self):
        """Every figure and table CSV is annotated for `snakemake --report` with a caption."""
        rules = "".join(p.read_text() for p in (ROOT / "workflow" / "rules").glob("*.smk"))
        for name in ("fov_sweep", "tsne", "ft_hist", "trajectories", "mode_trace",
                     "scene_gallery", "table1", "table2", "table3"):
            assert f'caption="../report/{name}.rst"' in rules, name
            assert (ROOT / "workflow" / "report" / f"{name}.rst").read_text().strip()

    def test_pdf_without_latexmk(self, tmp_path, repo_env):
        """Asking for the paper PDF without latexmk fails before any job, naming latexmk;
        `all` then still resolves (it builds main.tex and says it skips the PDF)."""
        env = dict(repo_env, GIWT_LATEXMK="latexmk-that-is-not-installed")
        out = snakemake(["-n", "results/paper/main.pdf", "--config", "profile=tiny"], tmp_path, env)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and "latexmk" in text, text[-3000:]
        assert not (tmp_path / "results").exists()
        out = snakemake(["-n", "--config", "profile=tiny"], tmp_path, env)
        assert out.returncode == 0, (out.stdout + out.stderr)[-3000:]
        assert "skips compiling" in out.stdout + out.stderr
