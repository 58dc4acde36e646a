r"""The results document: a small LaTeX paper that inputs every table and figure.

See docs/design.md#experiments-and-outputs.

:func:`write_paper` writes ``main.tex`` with ``\input`` of each booktabs table and an
``\includegraphics`` of each figure, all by paths relative to ``main.tex``; every
caption states the scale profile and its sizes. :func:`compile_paper` builds the PDF with
latexmk. The preamble needs only the Debian packages ``latexmk`` and
``texlive-latex-recommended`` (booktabs, graphicx, float, geometry, caption, amsmath,
etoolbox; the default OT1 Computer Modern fonts); ``multirow`` is loaded when installed.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path

from giwt.config import reads
from giwt.utils import write_text

log = logging.getLogger(__name__)

INSTALL_HINT = "apt-get install latexmk texlive-latex-recommended"
LATEX_SPECIALS = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}

PREAMBLE = r"""\documentclass[10pt]{article}
\usepackage[margin=2cm]{geometry}
\usepackage{amsmath}
\usepackage{booktabs}
\usepackage{graphicx}
\usepackage{float}
\usepackage{caption}
\IfFileExists{multirow.sty}{\usepackage{multirow}}{}
% Tables in small type; a tabular inside a table float that is still wider than the
% line (Table II carries intervals) is scaled down to the line width.
\usepackage{etoolbox}
\newsavebox{\giwtbox}
\newif\ifgiwtfit
\AtBeginEnvironment{table}{\giwtfittrue\setlength{\tabcolsep}{4pt}}
\AtBeginEnvironment{tabular}{\footnotesize}
\BeforeBeginEnvironment{tabular}{\ifgiwtfit\begin{lrbox}{\giwtbox}\fi}
\AfterEndEnvironment{tabular}{\ifgiwtfit\end{lrbox}\ifdim\wd\giwtbox>\linewidth
  \resizebox{\linewidth}{!}{\usebox{\giwtbox}}\else\usebox{\giwtbox}\fi\fi}
% A figure keeps its natural size (the figures are drawn at paper widths) unless it is
% wider than the line or taller than 45 % of the page.
\newcommand{\giwtgraphic}[1]{\sbox{\giwtbox}{\includegraphics{#1}}%
  \ifdim\wd\giwtbox>\linewidth
    \includegraphics[width=\linewidth,height=0.45\textheight,keepaspectratio]{#1}%
  \else\ifdim\ht\giwtbox>0.45\textheight
    \includegraphics[height=0.45\textheight]{#1}%
  \else\usebox{\giwtbox}\fi\fi}
\setcounter{topnumber}{4}
\setcounter{totalnumber}{8}
\renewcommand{\topfraction}{0.9}
\renewcommand{\textfraction}{0.05}
\renewcommand{\floatpagefraction}{0.8}
"""


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text (file names, keys, values)."""
    return "".join(LATEX_SPECIALS.get(c, c) for c in str(text))


def markdown_to_latex(text: str) -> str:
    """A verdict's Markdown (plain text with ``**bold**`` spans) as LaTeX: escaped, bold kept."""
    parts = str(text).split("**")
    if len(parts) % 2 == 0:
        raise ValueError(f"unbalanced ** in {text[:80]!r}")
    return "".join(
        f"\\textbf{{{latex_escape(p)}}}" if k % 2 else latex_escape(p) for k, p in enumerate(parts)
    )


def sizes_text(profile: str, sizes: Mapping[str, object]) -> str:
    """``profile quick; eval maps per task 30, ...`` (escaped), the note every caption ends
    with.
    """
    parts = [f"{latex_escape(k)} {latex_escape(v)}" for k, v in sizes.items()]
    return f"profile {latex_escape(profile)}" + (f"; {', '.join(parts)}" if parts else "")


def relative_path(target: str | os.PathLike, start: str | os.PathLike) -> str:
    """``target`` relative to directory ``start``, with forward slashes (LaTeX paths)."""
    return Path(os.path.relpath(Path(target).resolve(), Path(start).resolve())).as_posix()


def figure_block(path: str, caption: str, label: str, note: str) -> str:
    """A figure float of ``path`` (natural size, shrunk to fit) with ``caption`` and the
    size note.
    """
    cap = caption.rstrip().rstrip(".")
    return (
        "\\begin{figure}[!htbp]\n\\centering\n"
        f"\\giwtgraphic{{{path}}}\n"
        f"\\caption{{{cap} ({note}).}}\n\\label{{{label}}}\n\\end{{figure}}\n"
    )


def write_paper(
    out_tex: str | os.PathLike,
    tables: Sequence[str | os.PathLike],
    figures: Sequence[tuple[str | os.PathLike, str]],
    title: str,
    profile: str,
    sizes: Mapping[str, object],
    verdicts: Sequence[str] = (),
) -> Path:
    """Write the results document that inputs every table and includes every figure.

    Args:
        out_tex: the ``.tex`` file to write (``results/paper/main.tex``).
        tables: booktabs table files (each a whole ``table`` environment, as
            :func:`giwt.report.tables.latex_table` writes), input in order.
        figures: (figure file, caption) pairs; the caption is LaTeX and gets the profile
            and sizes appended.
        title: the document title (plain text, escaped).
        profile: the scale profile the results come from (tiny, quick, paper).
        sizes: what the profile's sizes were, e.g. ``{"eval maps per task": 30}``
            (plain text, escaped), listed in the text and in every figure caption.
        verdicts: LaTeX paragraphs answering the paper's questions from the numbers
            (:mod:`giwt.report.verdicts`), set before the tables.

    Returns:
        The path of the written ``.tex``.

    Raises:
        FileNotFoundError: a table or figure file does not exist.
    """
    out_tex = Path(out_tex)
    base = out_tex.parent
    base.mkdir(parents=True, exist_ok=True)
    for f in [*tables, *(f for f, _ in figures)]:
        if not Path(f).exists():
            raise FileNotFoundError(f"write_paper: {f} does not exist")
    note = sizes_text(profile, sizes)
    lines = [
        PREAMBLE,
        f"\\title{{{latex_escape(title)}}}",
        f"\\author{{giwt reproduction pipeline, profile {latex_escape(profile)}}}",
        "\\date{}",
        "\\begin{document}",
        "\\maketitle",
        "",
        "\\section*{Setup}",
        f"All results below come from one run of the pipeline at {note}.",
    ]
    if sizes:
        lines += ["\\begin{itemize}"]
        lines += [f"\\item {latex_escape(k)}: {latex_escape(v)}" for k, v in sizes.items()]
        lines += ["\\end{itemize}"]
    if verdicts:
        lines += ["", "\\section*{Verdicts}"]
        lines += [f"{v}\n" for v in verdicts]
    if tables:
        lines += ["", "\\section*{Tables}"]
        lines += [f"\\input{{{relative_path(t, base)}}}" for t in tables]
        lines += ["\\clearpage"]
    if figures:
        lines += ["", "\\section*{Figures}"]
        for f, caption in figures:
            label = "fig:" + Path(f).stem.replace("_", "-")
            lines.append(figure_block(relative_path(f, base), caption, label, note))
    lines += ["\\end{document}", ""]
    write_text(out_tex, "\n".join(lines))
    return out_tex


def latexmk_path() -> str | None:
    """The latexmk executable: ``$GIWT_LATEXMK`` (a name or path) or ``latexmk`` on the
    PATH; None when it cannot be found.
    """
    return shutil.which(os.environ.get("GIWT_LATEXMK", "latexmk"))


def latexmk_available() -> bool:
    """Whether latexmk can be run (see :func:`latexmk_path`)."""
    return latexmk_path() is not None


@reads()
def compile_paper(
    tex: str | os.PathLike,
    require: bool = False,
    timeout: float = 300.0,
    log_file: str | os.PathLike | None = None,
) -> Path | None:
    """Build the PDF of ``tex`` with ``latexmk -pdf`` in the file's directory.

    The output of latexmk goes to ``log_file`` (``<stem>.latexmk.log`` beside the tex
    when None). ``SOURCE_DATE_EPOCH`` is set to 0 unless the caller set it, so the PDF
    carries no build date.

    Args:
        tex: the ``.tex`` file.
        require: raise when latexmk is missing instead of skipping.
        timeout: seconds before the build is stopped.
        log_file: where latexmk's output goes.

    Returns:
        The PDF path, or None when latexmk is missing and not ``require``.

    Raises:
        RuntimeError: latexmk missing with ``require``; the build failed or timed out (the
            message holds the tail of the log).
    """
    tex = Path(tex).resolve()
    exe = latexmk_path()
    if exe is None:
        msg = (
            f"latexmk is not installed: cannot build {tex.name} into a PDF; "
            f"install it with `{INSTALL_HINT}` (Debian/Ubuntu)"
        )
        if require:
            raise RuntimeError(msg)
        log.warning("%s; skipping the PDF build", msg)
        return None
    log_path = Path(log_file) if log_file is not None else tex.with_suffix(".latexmk.log")
    env = dict(os.environ)
    env.setdefault("SOURCE_DATE_EPOCH", "0")
    cmd = [exe, "-pdf", "-interaction=nonstopmode", "-halt-on-error", tex.name]
    with open(log_path, "w") as fh:
        try:
            proc = subprocess.run(
                cmd,
                cwd=tex.parent,
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                timeout=timeout,
                check=False,
            )
        except subprocess.TimeoutExpired as err:
            raise RuntimeError(
                f"latexmk on {tex} did not finish in {timeout} s (log: {log_path})"
            ) from err
    pdf = tex.with_suffix(".pdf")
    if proc.returncode != 0 or not pdf.exists():
        tail = "\n".join(log_path.read_text(errors="replace").splitlines()[-25:])
        raise RuntimeError(
            f"latexmk failed on {tex} (exit {proc.returncode}; log: {log_path}):\n{tail}"
        )
    log.info("built %s (log %s)", pdf, log_path)
    return pdf
