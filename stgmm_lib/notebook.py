"""Notebook run context: parameters, output folders and the writers for tables, figures and notes.

Every notebook of the kit calls :func:`setup_notebook` right after its ``parameters`` cell. The returned
:class:`NotebookContext` owns the output layout that the batch runner and the reproduction report rely on::

    out_dir/
        tables/<id>.csv      the table, first column = row label
        tables/<id>.md       a Markdown copy for reading
        tables/<id>.json     metadata: caption, data source, notebook
        figures/<id>.png     150 dpi
        notes/<notebook>.md  free text for the report (findings, errata, inconsistencies)
        data/                files one notebook writes for a later one

Inside a kernel, :func:`setup_notebook` shows under its cell which mode the run uses (quick or full, and whether
``STGMM_QUICK`` set it), so a reader of stored outputs knows where the numbers come from; the output's metadata
records the mode for the book (``RUN_MODE_KEY``).

Two environment variables override the parameters, so a test suite can run the committed notebooks in quick
mode into a scratch folder without editing them: ``STGMM_QUICK=1`` forces quick mode and ``STGMM_OUT_DIR``
replaces ``out_dir``.

The library's progress bars (:func:`progress_bar`) are widgets in a notebook that a person runs in Jupyter, and
plain text in a terminal and in kernels that nobody watches: ``stgmm reproduce``, ``dev.py notebook`` and the
notebook checks set ``STGMM_PLAIN_PROGRESS=1`` for their kernels, so stored outputs carry no widget and no notice
about a missing one.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

from .cache import naming_failed_writes

__all__ = ["NotebookContext", "setup_notebook", "run_mode_text", "progress_bar", "DATA_SOURCES", "OUTPUT_ID",
           "RUN_MODE_KEY", "PLAIN_PROGRESS"]

DATA_SOURCES = ("thesis", "synthetic", "user")
"""Where a table's input came from: the thesis's published data, the kit's synthetic generators, or the user's files."""

RUN_MODE_KEY = "stgmm_run"
"""Key of the output metadata in which :func:`setup_notebook` records the mode of the run (``{"quick": bool}``)."""

PLAIN_PROGRESS = "STGMM_PLAIN_PROGRESS"
"""Environment variable that makes :func:`progress_bar` draw text even inside a kernel (batch runs set it to 1)."""

OUTPUT_ID = re.compile(r"^[a-z][a-z0-9_]*$")
"""Pattern every table and figure id must match (the thesis label in lower case, e.g. ``table_b5_2``)."""


def _check_id(output_id: str) -> str:
    if not isinstance(output_id, str) or not OUTPUT_ID.match(output_id):
        raise ValueError(
            f"output id {output_id!r} is not valid: use the thesis label in lower case with underscores, e.g. 'table_b5_2'"
        )
    return output_id


def _env_flag(name: str) -> bool | None:
    value = os.environ.get(name)
    if value is None or value == "":
        return None
    return value.strip().lower() in ("1", "true", "yes", "on")


@dataclass
class NotebookContext:
    """Paths, mode and writers of one notebook run.

    Attributes
    ----------
    name : str
        Notebook name without extension, e.g. ``"08_rl_statistics"``.
    out_dir : pathlib.Path
        Root of all outputs (created).
    quick : bool
        Quick mode: smaller sweeps and fewer runs, for tests and a first look.
    seed : int
        Seed of every random choice the notebook makes.
    data_dir : pathlib.Path or None
        A dataset folder in the documented format, or None for synthetic data.
    rng : numpy.random.Generator
        Generator seeded with ``seed``.
    """

    name: str
    out_dir: Path
    quick: bool
    seed: int
    data_dir: Path | None
    rng: np.random.Generator = field(repr=False)

    @property
    def tables_dir(self) -> Path:
        """Folder of the regenerated tables."""
        return self._sub("tables")

    @property
    def figures_dir(self) -> Path:
        """Folder of the regenerated figures."""
        return self._sub("figures")

    @property
    def notes_dir(self) -> Path:
        """Folder of the notebooks' notes for the report."""
        return self._sub("notes")

    @property
    def data_out(self) -> Path:
        """Folder of intermediate files handed from one notebook to a later one."""
        return self._sub("data")

    def _sub(self, name: str) -> Path:
        path = self.out_dir / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def save_table(
        self,
        table: pd.DataFrame,
        output_id: str,
        *,
        caption: str = "",
        data_source: str = "synthetic",
        tolerance: float | None = None,
        display: pd.DataFrame | None = None,
        calibrated: Iterable[tuple[str, str]] | None = None,
    ) -> Path:
        """Write a table as CSV, Markdown and JSON metadata.

        Parameters
        ----------
        table : pandas.DataFrame
            The table; its index is the row label (one level of strings) and its columns are single-level.
            A MultiIndex on either axis is joined with ``" | "``.
        output_id : str
            Thesis label in lower case (``"table_b5_2"``) or a descriptive id.
        caption : str
            One line saying what the table shows.
        data_source : {"thesis", "synthetic", "user"}
            Where the input data came from; the report uses it to explain differences.
        tolerance : float, optional
            Relative tolerance under which a value counts as "within tolerance" of the thesis's value.
        display : pandas.DataFrame, optional
            The same table formatted for reading (e.g. at the thesis's printed precision), used for the Markdown
            copy. The CSV keeps ``table`` at full precision, so the report compares unrounded values.
        calibrated : iterable of (row, column), optional
            Cells whose published values the data were fitted to (the synthetic cohort's calibration targets); the
            report lists them as "calibrated", apart from the held-out cells.

        Returns
        -------
        pathlib.Path
            Path of the CSV file.
        """
        _check_id(output_id)
        if not isinstance(table, pd.DataFrame):
            raise ValueError(f"save_table({output_id!r}): expected a pandas DataFrame, got {type(table).__name__}")
        if data_source not in DATA_SOURCES:
            raise ValueError(f"save_table({output_id!r}): data_source must be one of {DATA_SOURCES}, got {data_source!r}")
        flat = table.copy()
        flat.index = _flat_labels(flat.index)
        flat.columns = _flat_labels(flat.columns)
        flat.index.name = flat.index.name or "row"
        path = self.tables_dir / f"{output_id}.csv"
        with naming_failed_writes(path):
            flat.to_csv(path)
        shown = flat
        if display is not None:
            shown = display.copy()
            shown.index = _flat_labels(shown.index)
            shown.columns = _flat_labels(shown.columns)
        with naming_failed_writes(self.tables_dir / f"{output_id}.md"):
            (self.tables_dir / f"{output_id}.md").write_text(
                (f"**{output_id}**: {caption}\n\n" if caption else "") + shown.to_markdown() + "\n"
            )
        meta = {
            "id": output_id,
            "caption": caption,
            "data_source": data_source,
            "notebook": self.name,
            "quick": self.quick,
            "seed": self.seed,
            "tolerance": tolerance,
            "calibrated_cells": [[str(r), str(c)] for r, c in (calibrated or ())],
        }
        with naming_failed_writes(self.tables_dir / f"{output_id}.json"):
            (self.tables_dir / f"{output_id}.json").write_text(json.dumps(meta, indent=2) + "\n")
        return path

    def save_figure(self, fig: "matplotlib.figure.Figure", output_id: str, *, caption: str = "", dpi: int = 150) -> Path:
        """Write a figure as ``figures/<id>.png`` and record its caption in ``figures/<id>.json``."""
        _check_id(output_id)
        path = self.figures_dir / f"{output_id}.png"
        with naming_failed_writes(path):
            fig.savefig(path, dpi=dpi, bbox_inches="tight")
        meta = {"id": output_id, "caption": caption, "notebook": self.name}
        with naming_failed_writes(self.figures_dir / f"{output_id}.json"):
            (self.figures_dir / f"{output_id}.json").write_text(json.dumps(meta, indent=2) + "\n")
        return path

    def note(self, markdown: str) -> Path:
        """Append a Markdown paragraph to ``notes/<notebook>.md``; the reproduction report includes it."""
        path = self.notes_dir / f"{self.name}.md"
        with naming_failed_writes(path), path.open("a") as handle:
            handle.write(markdown.rstrip() + "\n\n")
        return path


def _flat_labels(labels: pd.Index) -> pd.Index:
    if isinstance(labels, pd.MultiIndex):
        return pd.Index([" | ".join(str(part) for part in label) for label in labels], name=None)
    return pd.Index([str(label) for label in labels], name=labels.name)


def setup_notebook(
    name: str,
    *,
    out_dir: str | os.PathLike = "../results",
    quick: bool = False,
    seed: int = 0,
    data_dir: str | os.PathLike | None = None,
) -> NotebookContext:
    """Create the run context of a notebook.

    Parameters
    ----------
    name : str
        Notebook name without extension.
    out_dir : path-like
        Output root; ``STGMM_OUT_DIR`` overrides it. Relative paths are taken from the working directory.
    quick : bool
        Quick mode; ``STGMM_QUICK=1`` forces it on (``STGMM_QUICK=0`` forces it off).
    seed : int
        Seed of the run.
    data_dir : path-like or None
        Dataset folder, or None for synthetic data.

    Returns
    -------
    NotebookContext
    """
    env_out = os.environ.get("STGMM_OUT_DIR")
    out = Path(env_out if env_out else out_dir).expanduser().resolve()
    env_quick = _env_flag("STGMM_QUICK")
    quick_param = quick
    quick = bool(quick) if env_quick is None else env_quick
    if data_dir is not None:
        data_dir = Path(data_dir).expanduser().resolve()
        if not data_dir.is_dir():
            raise ValueError(f"data_dir {str(data_dir)!r} is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    _announce_mode(quick=quick, requested=bool(quick_param), forced=env_quick is not None)
    notes = out / "notes" / f"{name}.md"
    if notes.exists():
        notes.unlink()  # the notes of a run describe that run only
    np.random.seed(int(seed))
    matplotlib.rcParams.update({"figure.dpi": 100, "axes.grid": True, "grid.alpha": 0.3, "font.size": 10})
    pd.set_option("display.width", 120)
    return NotebookContext(
        name=name, out_dir=out, quick=quick, seed=int(seed), data_dir=data_dir, rng=np.random.default_rng(int(seed))
    )


def run_mode_text(*, quick: bool, requested: bool, forced: bool) -> str:
    """One Markdown sentence saying which mode a notebook's outputs come from.

    Parameters
    ----------
    quick : bool
        The mode the run uses.
    requested : bool
        The value of ``quick`` in the notebook's parameter cell (or given by papermill).
    forced : bool
        Whether ``STGMM_QUICK`` set the mode.
    """
    if quick:
        why = ("`STGMM_QUICK=1` overrides the parameter cell's `quick = False`" if forced and not requested
               else "`quick = True`")
        return (f"**The outputs below come from a quick-mode run** ({why}): smaller sweeps, fewer subjects and runs, "
                "so numbers differ from the full reproduction. For full results run with `quick = False` "
                "(`python3 dev.py reproduce`).")
    why = "`STGMM_QUICK=0` overrides the parameter cell" if forced and requested else "`quick = False`"
    return f"**The outputs below come from a full run** ({why}): full sweeps, every subject and run."


def _announce_mode(*, quick: bool, requested: bool, forced: bool) -> None:
    """Show the run mode under the setup cell and record it in the output's metadata (for the book)."""
    from IPython import get_ipython
    from IPython.display import display

    if get_ipython() is None:
        return
    text = run_mode_text(quick=quick, requested=requested, forced=forced)
    plain = text.replace("**", "").replace("`", "")
    display({"text/markdown": text, "text/plain": plain}, raw=True,
            metadata={RUN_MODE_KEY: {"quick": bool(quick)}})


def _in_kernel() -> bool:
    """Whether this process is a Jupyter kernel (IPython's kernel app, not a terminal IPython)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def _widgets_available() -> bool:
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def progress_bar(iterable: Iterable | None = None, **options):
    """A tqdm progress bar: a widget in a Jupyter kernel with ipywidgets, plain text everywhere else.

    Unlike ``tqdm.auto`` it never warns about a missing widget library (it draws text instead), and it draws text
    in kernels of batch runs, which set ``STGMM_PLAIN_PROGRESS=1`` (:data:`PLAIN_PROGRESS`).

    Parameters
    ----------
    iterable : iterable, optional
        What to iterate over, as for ``tqdm.tqdm``.
    **options
        tqdm's options (``total``, ``desc``, ``disable``, ``leave``, ...).

    Returns
    -------
    tqdm.tqdm or tqdm.notebook.tqdm
    """
    if _env_flag(PLAIN_PROGRESS) is not True and _in_kernel() and _widgets_available():
        from tqdm.notebook import tqdm as widget_bar

        return widget_bar(iterable, **options)
    from tqdm.std import tqdm as text_bar

    return text_bar(iterable, **options)
