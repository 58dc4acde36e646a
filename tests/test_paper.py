"""The results paper: main.tex inputs every table and figure, and it compiles with latexmk."""

from __future__ import annotations

import logging

import matplotlib.pyplot as plt
import numpy as np
import pytest

from giwt.report import paper
from giwt.report.figures import save_figure
from giwt.report.paper import (
    compile_paper,
    latex_escape,
    latexmk_available,
    relative_path,
    write_paper,
)
from giwt.report.tables import table1, write_table

needs_latexmk = pytest.mark.skipif(
    not latexmk_available(),
    reason="latexmk is not installed (apt-get install latexmk texlive-latex-recommended)",
)

SIZES = {"eval maps per task": 3, "data.scenes": 10}


@pytest.fixture
def inputs(tmp_path, fake_training_run):
    """Table I from fake training runs, a multicolumn table with intervals, one figure."""
    files = [
        fake_training_run(model, ds, seed, (np.arange(50) < round(50 * acc)))
        for model, ds, seed, acc in (
            ("cnn", "ds1", 0, 0.7),
            ("giwt", "ds1", 0, 0.8),
            ("cnn", "ds1", 1, 0.72),
            ("giwt", "ds1", 1, 0.84),
            ("giwt", "ds4", 0, 0.9),
            ("cnn", "ds4", 0, 0.85),
        )
    ]
    frame, tex = table1(files, profile="tiny", n_boot=100)
    t1 = tmp_path / "results" / "tables" / "table1.tex"
    write_table(t1, frame, tex)
    t2 = tmp_path / "results" / "tables" / "table2.tex"
    t2.write_text(
        "\\begin{table}[t]\n\\centering\n\\caption{Rollouts (A* is the oracle).}\n"
        "\\label{table:ros_test}\n\\begin{tabular}{lcccc}\n\\toprule\n"
        " & \\multicolumn{2}{c}{Task I} & \\multicolumn{2}{c}{Task II} \\\\\n"
        " & Acc & APL [m] & Acc & APL [m] \\\\\n\\midrule\n"
        "GIWT & \\textbf{0.810 {\\scriptsize [0.700, 0.900]}} & 15.2 $\\pm$ 0.1 & 0.8 & 20.1 \\\\\n"
        "\\bottomrule\n\\end{tabular}\n\\end{table}\n"
    )
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([1, 2, 3], [0.7, 0.8, 0.85])
    pdf, _ = save_figure(fig, tmp_path / "results" / "figures" / "fov_sweep", ("pdf", "png"))
    return {"tables": [t1, t2], "figures": [(pdf, "Accuracy against perception radius")]}


class TestWritePaper:
    """main.tex: relative inputs, captions with profile and sizes, escaped text."""

    def test_contents(self, tmp_path, inputs):
        out = write_paper(
            tmp_path / "results" / "paper" / "main.tex",
            inputs["tables"],
            inputs["figures"],
            "GIWT reproduction_1",
            "tiny",
            SIZES,
        )
        tex = out.read_text()
        assert tex.startswith("\\documentclass")
        for pkg in ("booktabs", "graphicx"):
            assert f"\\usepackage{{{pkg}}}" in tex
        assert "\\input{../tables/table1.tex}" in tex and "\\input{../tables/table2.tex}" in tex
        assert tex.index("table1.tex") < tex.index("table2.tex")
        assert "{../figures/fov_sweep.pdf}" in tex
        assert (
            "\\caption{Accuracy against perception radius (profile tiny; eval maps per "
            "task 3, data.scenes 10).}"
        ) in tex
        assert "\\title{GIWT reproduction\\_1}" in tex
        assert tex.count("\\begin{figure}") == 1 and "\\end{document}" in tex

    def test_missing_input_refused(self, tmp_path, inputs):
        """A table that does not exist is named before anything is written."""
        out = tmp_path / "paper" / "main.tex"
        with pytest.raises(FileNotFoundError, match="table9.tex"):
            write_paper(out, [tmp_path / "table9.tex"], [], "t", "tiny", {})
        assert not out.exists()

    def test_helpers(self, tmp_path):
        """Escaping and relative paths."""
        assert latex_escape("a_b 50% #1 & {x}") == "a\\_b 50\\% \\#1 \\& \\{x\\}"
        assert relative_path(tmp_path / "a" / "b.tex", tmp_path / "c") == "../a/b.tex"


class TestCompile:
    """latexmk builds the PDF; a missing latexmk is reported clearly."""

    @needs_latexmk
    def test_compiles_to_pdf(self, tmp_path, inputs):
        """Two tables (booktabs, multicolumn, bold, intervals) and one figure compile, and a
        rebuild gives the same bytes.
        """
        tex = write_paper(
            tmp_path / "results" / "paper" / "main.tex",
            inputs["tables"],
            inputs["figures"],
            "GIWT reproduction",
            "tiny",
            SIZES,
        )
        pdf = compile_paper(tex, require=True)
        assert pdf == tex.with_suffix(".pdf") and pdf.read_bytes().startswith(b"%PDF")
        log = (tex.parent / "main.log").read_text(errors="replace")
        assert "Output written on main.pdf" in log
        assert "(../tables/table1.tex" in log and "(../tables/table2.tex" in log
        assert "<../figures/fov_sweep.pdf" in log  # the figure was embedded
        assert "LaTeX Warning: Reference" not in log and "Missing character" not in log
        assert (tex.parent / "main.latexmk.log").exists()
        first = pdf.read_bytes()
        for suffix in (".pdf", ".aux", ".fdb_latexmk"):
            tex.with_suffix(suffix).unlink(missing_ok=True)
        assert compile_paper(tex, require=True).read_bytes() == first  # no build date in it

    @needs_latexmk
    def test_latex_error_raises_with_log(self, tmp_path):
        """A broken document stops (halt-on-error) and the error shows in the message."""
        tex = tmp_path / "bad.tex"
        tex.write_text("\\documentclass{article}\\begin{document}\\nosuchmacro\\end{document}\n")
        with pytest.raises(RuntimeError, match="Undefined control sequence"):
            compile_paper(tex, require=True, timeout=120)

    def test_missing_latexmk(self, tmp_path, monkeypatch, caplog):
        """require=True raises with the install command; require=False logs and skips."""
        monkeypatch.setattr(paper.shutil, "which", lambda name: None)
        tex = tmp_path / "main.tex"
        tex.write_text("\\documentclass{article}\\begin{document}x\\end{document}\n")
        assert not latexmk_available()
        with pytest.raises(
            RuntimeError,
            match=r"latexmk is not installed: .*apt-get install "
            r"latexmk texlive-latex-recommended",
        ):
            compile_paper(tex, require=True)
        with caplog.at_level(logging.WARNING, logger="giwt.report.paper"):
            assert compile_paper(tex, require=False) is None
        assert "latexmk is not installed" in caplog.text
        assert not tex.with_suffix(".pdf").exists()
