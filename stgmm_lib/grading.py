"""Grading the exercises as nbgrader does: the self-check of an unsolved exercise, the score of a run, ``stgmm check``.

nbgrader scores an autograder cell (``grade: true``) by its outputs: an error or anything written to stderr gives
0 points, an expression whose value is a number gives that many points, anything else gives the cell's points.
Papermill, in turn, fails a run as soon as one cell has an error output, and JupyterLab's Run All stops at the
first error unless the cell is tagged ``raises-exception``.

The kit's autograder cells are therefore written as

.. code-block:: python

    with exercise_check("Exercise 1"):
        assert ...

and tagged ``raises-exception``. While an exercise is unsolved its function still raises nbgrader's stub,
``NotImplementedError()``; :func:`exercise_check` turns that into a message on stderr that says what to do, so the
notebook runs on to its end (in JupyterLab and under papermill) while nbgrader still gives the cell 0 points. A
wrong answer fails an assert as before: an error in the cell, 0 points, and a failed papermill run; the tag lets
Run All go on past it.

:func:`score_notebook` applies nbgrader's rule to an executed notebook, and :func:`check_handout` runs a handout
(a copy of it, in quick mode) and scores it, which is what ``stgmm check`` prints.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

__all__ = ["exercise_check", "GradedCell", "HandoutCheck", "score_notebook", "check_handout", "unsolved_message"]

_LIBRARY = Path(__file__).resolve().parent


def unsolved_message(label: str, function: str) -> str:
    """What the autograder cell of an unsolved exercise writes to stderr."""
    return (f"{label} is not solved yet: {function}() still raises NotImplementedError. In the cell above, replace "
            "the lines '# YOUR CODE HERE' and 'raise NotImplementedError()' by your code, run that cell, then run "
            "this one again. Until then the exercise scores 0 points.")


def _stub_function(error: NotImplementedError) -> str | None:
    """The function that raised nbgrader's bare stub, or None if the error is not the stub of an exercise.

    The stub is a ``NotImplementedError()`` without a message raised in code that is not the kit's library (the
    student's cell); any other NotImplementedError is a real error and is not hidden.
    """
    if error.args:
        return None
    tb = error.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is None:
        return None
    filename = Path(tb.tb_frame.f_code.co_filename)
    if _LIBRARY in filename.resolve().parents:
        return None
    return tb.tb_frame.f_code.co_name


@contextlib.contextmanager
def exercise_check(label: str) -> Iterator[None]:
    """Run the asserts of an autograder cell; an exercise still at nbgrader's stub gives a message, not an error.

    Parameters
    ----------
    label : str
        How the exercise is named in the message, e.g. ``"Exercise 1"``.

    Notes
    -----
    A ``NotImplementedError()`` without a message raised by the student's function ends the block and is written
    to stderr as :func:`unsolved_message` (nbgrader scores stderr 0 points); every other exception, a failed
    assert included, propagates.
    """
    try:
        yield
    except NotImplementedError as error:
        function = _stub_function(error)
        if function is None:
            raise
        print(unsolved_message(label, function), file=sys.stderr, flush=True)


@dataclass(frozen=True)
class GradedCell:
    """The score of one autograder cell.

    Attributes
    ----------
    index : int
        Position of the cell in the notebook.
    grade_id : str
        nbgrader's id of the cell.
    exercise : str
        The heading of the exercise's prompt, e.g. ``"Exercise 1 (2 points): GMR for one component"``.
    points : float
        Points of the cell.
    score : float
        Points given.
    message : str
        Why points were lost (the error's last line or the stderr text), empty when the cell passed.
    """

    index: int
    grade_id: str
    exercise: str
    points: float
    score: float
    message: str


def _partial(output) -> float | None:
    try:
        return float(output.get("data", {}).get("text/plain", ""))
    except ValueError:
        return None


def _cell_score(cell, points: float) -> tuple[float, str]:
    """nbgrader's ``determine_grade`` for a code cell: error or stderr 0, a number that many points, else all."""
    for output in cell.get("outputs", []):
        if output.output_type == "error":
            return 0.0, f"{output.ename}: {output.evalue}".strip()
        if output.output_type == "stream" and output.name == "stderr":
            return 0.0, "".join(output.text).strip()
        if output.output_type == "execute_result":
            partial = _partial(output)
            if partial is not None:
                return max(0.0, min(points, partial)), "" if partial >= points else f"partial credit {partial:g}"
            return points, ""
    return points, ""


def _exercise_titles(nb) -> dict[str, str]:
    """The ``### Exercise ...`` heading of each prompt cell, by the grade_id of its autograder cell."""
    titles = {}
    for cell in nb.cells:
        meta = cell.metadata.get("nbgrader", {})
        grade_id = meta.get("grade_id", "")
        if cell.cell_type == "markdown" and grade_id.endswith("_prompt"):
            heading = next((line.lstrip("# ").strip() for line in cell.source.splitlines() if line.startswith("#")),
                           grade_id)
            titles[grade_id[: -len("_prompt")] + "_tests"] = heading
    return titles


def score_notebook(nb) -> list[GradedCell]:
    """Score the autograder cells of an executed notebook by nbgrader's rule.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        An executed notebook.

    Returns
    -------
    list of GradedCell
        One per code cell with ``grade: true`` and no ``solution``, in order.
    """
    titles = _exercise_titles(nb)
    graded = []
    for index, cell in enumerate(nb.cells):
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type != "code" or not meta.get("grade") or meta.get("solution"):
            continue
        points = float(meta.get("points", 0))
        score, message = _cell_score(cell, points)
        graded.append(GradedCell(index, meta["grade_id"], titles.get(meta["grade_id"], meta["grade_id"]), points,
                                 score, message))
    return graded


@dataclass(frozen=True)
class HandoutCheck:
    """A handout run and scored by :func:`check_handout`.

    Attributes
    ----------
    notebook : pathlib.Path
        The handout.
    cells : list of GradedCell
        The autograder cells and their scores.
    failed_cells : list of str
        Other cells that raised, e.g. ``"cell 12: NameError: name 'fit' is not defined"``.
    seconds : float
        Run time.
    quick : bool
        Whether it ran in quick mode.
    """

    notebook: Path
    cells: list[GradedCell]
    failed_cells: list[str]
    seconds: float
    quick: bool

    @property
    def score(self) -> float:
        return sum(c.score for c in self.cells)

    @property
    def points(self) -> float:
        return sum(c.points for c in self.cells)

    def report(self) -> str:
        """The result as ``nbgrader validate`` would summarise it, one line per exercise and the total."""
        mode = "quick" if self.quick else "full"
        lines = [f"{self.notebook.name}: run in {mode} mode in {self.seconds:.0f} s"]
        for cell in self.cells:
            verdict = "passed" if cell.score == cell.points else cell.message.splitlines()[0] if cell.message else ""
            lines.append(f"  {cell.exercise}: {cell.score:g} of {cell.points:g} points"
                         + (f" - {verdict}" if verdict else ""))
        lines += [f"  {line}" for line in self.failed_cells]
        lines.append(f"score: {self.score:g} of {self.points:g} points")
        return "\n".join(lines)


@contextlib.contextmanager
def _environment(values: dict[str, str | None]) -> Iterator[None]:
    """Set (or, for None, unset) environment variables for the kernels started inside the block."""
    before = {name: os.environ.get(name) for name in values}
    for name, value in values.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def check_handout(path: str | os.PathLike, *, quick: bool = True, out_dir: str | os.PathLike | None = None,
                  timeout: int = 3600) -> HandoutCheck:
    """Run a handout from top to bottom, as nbgrader's autograder would, and score its autograder cells.

    The notebook file is read, never written: the run happens in memory, with the notebook's folder as working
    directory, in quick mode unless ``quick`` is False (``STGMM_QUICK``), and with its outputs in ``out_dir`` or a
    scratch folder removed afterwards (``STGMM_OUT_DIR``).

    Parameters
    ----------
    path : path-like
        A handout notebook (``.ipynb``); a solution notebook scores full points.
    quick : bool
        Quick mode (the autograding environment of ``environment_docs/exercises.md``).
    out_dir : path-like, optional
        Where the notebook writes its outputs (kept); default a scratch folder.
    timeout : int
        Seconds one cell may take.

    Returns
    -------
    HandoutCheck

    Raises
    ------
    ValueError
        If the file is not a notebook or has no autograder cell.
    """
    import nbformat
    from nbclient import NotebookClient

    notebook = Path(path).expanduser().resolve()
    if not notebook.is_file():
        raise ValueError(f"{notebook}: no such notebook")
    try:
        nb = nbformat.read(notebook, as_version=4)
    except Exception as err:  # nbformat raises several kinds for a file that is not a notebook
        raise ValueError(f"{notebook}: not a readable notebook ({err})") from None
    if not score_notebook(nb):
        raise ValueError(f"{notebook.name} has no autograder cell (nbgrader metadata grade: true)")
    with tempfile.TemporaryDirectory(prefix="stgmm_check_") as scratch:
        env = {"STGMM_OUT_DIR": str(Path(out_dir).expanduser().resolve()) if out_dir else scratch,
               "STGMM_PLAIN_PROGRESS": "1", "MPLBACKEND": "module://matplotlib_inline.backend_inline",
               "STGMM_QUICK": "1" if quick else None}
        start = time.perf_counter()
        with _environment(env):
            NotebookClient(nb, timeout=timeout, kernel_name="python3", allow_errors=True,
                           resources={"metadata": {"path": str(notebook.parent)}}).execute()
        seconds = time.perf_counter() - start
    cells = score_notebook(nb)
    graded = {c.index for c in cells}
    failed = []
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code" or index in graded:
            continue
        errors = [o for o in cell.get("outputs", []) if o.output_type == "error"]
        if errors:
            failed.append(f"cell {index} (not graded) failed: {errors[0].ename}: {errors[0].evalue}")
    return HandoutCheck(notebook, cells, failed, seconds, quick)
