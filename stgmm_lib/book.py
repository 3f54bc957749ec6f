"""A static HTML book of the executed notebooks, readable offline without running anything.

The book shows each notebook with its outputs. It takes the executed copies of the last ``stgmm reproduce``
(``results/executed/NN_*.ipynb``) that were made from the current notebooks (full runs, or quick ones after
``reproduce --quick``); every other notebook is run in quick mode first (by :func:`stgmm_lib.cli.run_quick`).
Every page says at its top which mode its outputs come from. The site is built with Sphinx, myst-nb and
sphinx-book-theme; MathJax is served from the book itself (``sphinx-mathjax-offline``), so equations render with
no network. Solution cells of the exercises are folded ("Show solution"); progress bars and warnings (stderr) are
left out. Besides the notebooks the book has the learning path (``notebooks/README.md``), a glossary of the
thesis's acronyms and symbols and a bibliography (``stgmm_lib/book_pages/``).

The student's book (:func:`student_sources`, ``stgmm book --student``) shows the handout instead: the exercises'
solution regions replaced by nbgrader's stub and their autograder cells without outputs, every other cell with
the outputs stored in the notebook.
"""

from __future__ import annotations

import copy
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Sequence

import nbformat

from .notebook import RUN_MODE_KEY

__all__ = ["BookSource", "recorded_quick", "choose_sources", "stored_sources", "student_sources", "build_book",
           "check_book_folder", "MARKER", "PAGES"]

MARKER = ".stgmm-book"
"""File that marks a folder as a book written by the kit (only such a folder is replaced by a new build)."""

_INJECTED = "injected-parameters"
PAGES = Path(__file__).resolve().parent / "book_pages"
"""Folder of the book's own pages: ``glossary.md`` and ``bibliography.md``."""
LEARNING_PATH = "learning_path"


@dataclass(frozen=True)
class BookSource:
    """An executed notebook that becomes one page of the book.

    Attributes
    ----------
    name : str
        Notebook name without extension, e.g. ``"01_gmm_gmr_kld"``.
    path : pathlib.Path
        The executed notebook.
    quick : bool
        Whether its outputs come from a quick-mode run.
    origin : str
        Where the outputs come from, in words (shown on the page).
    """

    name: str
    path: Path
    quick: bool
    origin: str


def recorded_quick(nb: nbformat.NotebookNode) -> bool | None:
    """The mode an executed notebook ran in: True for quick, False for full, None if it is not recorded.

    The mode is read from the output of ``setup_notebook`` (metadata key ``stgmm_run``), else from the parameters
    papermill recorded.
    """
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            record = output.get("metadata", {}).get(RUN_MODE_KEY)
            if isinstance(record, dict) and "quick" in record:
                return bool(record["quick"])
    params = nb.metadata.get("papermill", {}).get("parameters", {})
    return bool(params["quick"]) if "quick" in params else None


def _sources(nb: nbformat.NotebookNode) -> list[str]:
    return [c.source for c in nb.cells if _INJECTED not in c.metadata.get("tags", [])]


def _finished(nb: nbformat.NotebookNode, path: Path) -> str:
    end = nb.metadata.get("papermill", {}).get("end_time")
    if end:
        return str(end)[:19].replace("T", " ")
    return datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d %H:%M:%S")


def choose_sources(notebooks: Sequence[Path], executed_dir: Path) -> tuple[list[BookSource], list[Path], list[str]]:
    """Pick the executed copy of each notebook that the book can show as it is.

    Parameters
    ----------
    notebooks : sequence of pathlib.Path
        The current notebooks (``notebooks/NN_*.ipynb``).
    executed_dir : pathlib.Path
        ``results/executed`` of a reproduction.

    Returns
    -------
    usable : list of BookSource
        Executed copies whose cells equal the current notebook's and whose mode is recorded (full or quick).
    to_run : list of pathlib.Path
        Notebooks with no such copy; they have to be run in quick mode.
    reasons : list of str
        Why each notebook of ``to_run`` has no usable copy.
    """
    usable, to_run, reasons = [], [], []
    for path in notebooks:
        executed = executed_dir / path.name
        if not executed.exists():
            to_run.append(path)
            reasons.append(f"{path.stem}: no executed copy in {executed_dir}")
            continue
        nb = nbformat.read(executed, as_version=4)
        quick = recorded_quick(nb)
        if _sources(nb) != _sources(nbformat.read(path, as_version=4)):
            to_run.append(path)
            reasons.append(f"{path.stem}: {executed} was made from an older version of the notebook "
                           f"(refresh it with 'python3 dev.py reproduce --only {path.name[:2]}')")
        elif quick is None:
            to_run.append(path)
            reasons.append(f"{path.stem}: {executed} does not record whether it ran in quick or full mode")
        else:
            usable.append(BookSource(path.stem, executed, quick,
                                     f"`dev.py reproduce`, finished {_finished(nb, executed)}"))
    return usable, to_run, reasons


def stored_sources(notebooks: Sequence[Path]) -> list[BookSource]:
    """The notebooks as committed: their stored outputs are quick-mode runs made by ``dev.py notebook``."""
    return [BookSource(p.stem, p, True, "outputs stored in `notebooks/` by `dev.py notebook`") for p in notebooks]


def student_sources(notebooks: Sequence[Path], scratch: Path) -> list[BookSource]:
    """The handout of each notebook as a page, with the stored outputs of every cell that is not an exercise's.

    Parameters
    ----------
    notebooks : sequence of pathlib.Path
        Solution notebooks with stored outputs.
    scratch : pathlib.Path
        Folder where the handout pages are written (existing).

    Returns
    -------
    list of BookSource
    """
    from .exercises import exercise_cells, student_notebook

    sources = []
    for path in notebooks:
        nb = nbformat.read(path, as_version=4)
        student = student_notebook(nb, name=path.name)
        exercise = {c.index for c in exercise_cells(nb, name=path.name)}
        for index, (mine, stored) in enumerate(zip(student.cells, nb.cells)):
            if mine.cell_type == "code" and index not in exercise:
                mine.outputs, mine.execution_count = stored.outputs, stored.execution_count
        student.metadata = nb.metadata
        target = scratch / path.name
        nbformat.write(student, target)
        sources.append(BookSource(path.stem, target, True, "the handout of `dev.py student`, with the outputs stored "
                                  "in `notebooks/` by `dev.py notebook`"))
    return sources


def _banner(source: BookSource) -> str:
    if source.quick:
        return ("```{warning}\n**Quick-mode results.** The outputs on this page come from a quick-mode run "
                f"({source.origin}): smaller sweeps, fewer subjects and runs, so its numbers differ from the full "
                "reproduction. For full results run `python3 dev.py reproduce`, then `python3 dev.py book`.\n```")
    return f"```{{note}}\n**Full results.** The outputs on this page come from a full run ({source.origin}).\n```"


def _page(source: BookSource) -> nbformat.NotebookNode:
    """The notebook as a page: mode banner under the title, injected parameters dropped, solutions folded."""
    nb = copy.deepcopy(nbformat.read(source.path, as_version=4))
    nb.cells = [c for c in nb.cells if _INJECTED not in c.metadata.get("tags", [])]
    for cell in nb.cells:
        if (cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("solution")
                and "### BEGIN SOLUTION" in cell.source):  # a handout's stub stays open
            cell.metadata["tags"] = [*cell.metadata.get("tags", []), "hide-input"]
            cell.metadata["mystnb"] = {"code_prompt_show": "Show solution", "code_prompt_hide": "Hide solution"}
    at = 1 if nb.cells and nb.cells[0].cell_type == "markdown" else 0
    nb.cells.insert(at, nbformat.v4.new_markdown_cell(_banner(source)))
    return nb


def _heading(nb: nbformat.NotebookNode, default: str) -> str:
    """The first Markdown heading of a notebook (its page title)."""
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return default


def _index(sources: Sequence[BookSource], headings: dict[str, str], title: str, left_out: Sequence[str],
           extra: Sequence[str] = ()) -> str:
    rows = "\n".join(f"| [{headings[s.name]}]({s.name}.ipynb) | {'quick mode' if s.quick else 'full run'} | "
                     f"{s.origin} |" for s in sources)
    quick = [s.name for s in sources if s.quick]
    lines = [
        f"# {title}", "",
        "The notebooks of the kit with their outputs, to read without running anything. Each page says at its top "
        "which mode its outputs come from.", "",
    ]
    if LEARNING_PATH in extra:
        lines += [f"Start with the [learning path]({LEARNING_PATH}.md): the order to work through the notebooks, what "
                  "each needs and teaches, and its exercises. To do the exercises, work in the handout: "
                  "`python3 dev.py student --out handout/`, then `python3 dev.py lab handout/`.", ""]
    if "glossary" in extra:
        lines += ["The [glossary](glossary.md) expands the thesis's acronyms and symbols, and the "
                  "[bibliography](bibliography.md) lists the works the notebooks build on.", ""]
    if quick:
        lines += ["```{warning}", f"{len(quick)} of {len(sources)} pages show **quick-mode results** (smaller sweeps, "
                  "fewer subjects and runs). `python3 dev.py reproduce` followed by `python3 dev.py book` shows full "
                  "results.", "```", ""]
    lines += ["| notebook | outputs | from |", "|---|---|---|", rows, ""]
    if left_out:
        lines += ["Left out of this book:", "", *[f"- {line}" for line in left_out], ""]
    first = [name for name in extra if name == LEARNING_PATH]
    rest = [name for name in extra if name != LEARNING_PATH]
    lines += ["```{toctree}", ":hidden:", ":maxdepth: 1", "", *first, *[s.name for s in sources], *rest, "```", ""]
    return "\n".join(lines)


def _sphinx_config(title: str) -> dict:
    return {
        "project": title,
        "html_title": title,
        "extensions": ["myst_nb", "sphinx-mathjax-offline"],
        "html_theme": "sphinx_book_theme",
        "html_theme_options": {"show_toc_level": 2, "use_download_button": True},
        "nb_execution_mode": "off",
        "nb_output_stderr": "remove",  # progress bars and library warnings are for the person running the notebook
        "myst_enable_extensions": ["dollarmath", "amsmath", "deflist"],  # deflist: the glossary
        "html_last_updated_fmt": "",
        "exclude_patterns": ["_build"],
    }


def check_book_folder(out: Path) -> None:
    """Raise ValueError if ``out`` exists and is neither empty nor a book written by the kit."""
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / MARKER).exists())):
        raise ValueError(f"{out} exists and is not a book written by the kit (no {MARKER}); "
                         "choose an empty or new folder, or delete it yourself")


def _extra_pages(src: Path, learning_path: Path | None) -> list[str]:
    """Write the learning path (if given), the glossary and the bibliography into the book's sources."""
    names = []
    if learning_path is not None and learning_path.is_file():
        (src / f"{LEARNING_PATH}.md").write_text(learning_path.read_text(encoding="utf-8"), encoding="utf-8")
        names.append(LEARNING_PATH)
    for page in ("glossary", "bibliography"):
        shutil.copy(PAGES / f"{page}.md", src / f"{page}.md")
        names.append(page)
    return names


def build_book(sources: Sequence[BookSource], out_dir: str | os.PathLike, *, title: str = "stgmm-kit",
               left_out: Sequence[str] = (), learning_path: str | os.PathLike | None = None) -> Path:
    """Build the HTML book of the given executed notebooks.

    Parameters
    ----------
    sources : sequence of BookSource
        One page per source, in order.
    out_dir : path-like
        The site's folder: new, empty, or a previous book (marked by ``.stgmm-book``), which is replaced.
    title : str
        Title of the book.
    left_out : sequence of str
        Lines listed on the front page (notebooks that could not be run).
    learning_path : path-like, optional
        The learning path (``notebooks/README.md``), shown as the first page and linked from the front page.

    Returns
    -------
    pathlib.Path
        The front page, ``out_dir/index.html``.

    Raises
    ------
    ValueError
        If ``out_dir`` holds anything but a previous book, or there is no source.
    RuntimeError
        If Sphinx reports an error.
    """
    from sphinx.application import Sphinx

    out = Path(out_dir).expanduser().resolve()
    check_book_folder(out)
    if not sources:
        raise ValueError("no notebook to put in the book")
    with tempfile.TemporaryDirectory(prefix="stgmm_book_") as scratch:
        src, html = Path(scratch) / "src", Path(scratch) / "site" / "html"
        src.mkdir()
        headings = {}
        for source in sources:
            page = _page(source)
            headings[source.name] = _heading(page, source.name)
            nbformat.write(page, src / f"{source.name}.ipynb")
        extra = _extra_pages(src, Path(learning_path) if learning_path is not None else None)
        (src / "index.md").write_text(_index(sources, headings, title, left_out, extra))
        app = Sphinx(str(src), None, str(html), str(Path(scratch) / "doctrees"), "html",
                     confoverrides=_sphinx_config(title), status=None, warning=sys.stderr, freshenv=True)
        app.build()
        if app.statuscode:
            raise RuntimeError(f"Sphinx failed to build the book (status {app.statuscode}); see the messages above")
        (html / MARKER).write_text("HTML book of the stgmm-kit notebooks; this folder is replaced by the next build\n")
        if out.exists():
            shutil.rmtree(out)
        shutil.copytree(html, out)
    return out / "index.html"
