"""Graded exercises in nbgrader's format: checking the cells and writing the student version.

An exercise is three kinds of cells, each carrying nbgrader's cell metadata (schema version 3) under
``metadata["nbgrader"]`` (see ``environment_docs/exercises.md``):

* the **prompt**, a locked markdown cell (``locked: true``);
* the **solution**, a code cell with ``solution: true`` whose answer sits between ``### BEGIN SOLUTION`` and
  ``### END SOLUTION``;
* the **autograder**, a locked code cell of asserts with ``grade: true`` and ``points``.

:func:`student_notebook` does what nbgrader's ``generate_assignment`` does to such a notebook without needing a
course folder and a grade database: every solution region becomes ``raise NotImplementedError()``, hidden tests
(``### BEGIN HIDDEN TESTS`` / ``### END HIDDEN TESTS``) are removed, outputs are cleared, and locked cells are
made read-only in Jupyter. :func:`write_student_version` writes the student notebooks of a course into a folder,
readable by everyone (mode 0644, as a shared course folder needs), and refuses to overwrite anything it did not
write itself; the checkpoints Jupyter makes of a notebook it opened do not count as long as they hold the notebook as
it was written.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import nbformat

__all__ = [
    "BEGIN_SOLUTION",
    "END_SOLUTION",
    "BEGIN_HIDDEN_TESTS",
    "END_HIDDEN_TESTS",
    "CODE_STUB",
    "TEXT_STUB",
    "ExerciseCell",
    "ExerciseFormatError",
    "exercise_cells",
    "solution_regions",
    "student_notebook",
    "write_student_version",
    "MANIFEST",
    "CHECKPOINTS",
    "FILE_MODE",
]

BEGIN_SOLUTION, END_SOLUTION = "### BEGIN SOLUTION", "### END SOLUTION"
BEGIN_HIDDEN_TESTS, END_HIDDEN_TESTS = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
CODE_STUB = ("# YOUR CODE HERE", "raise NotImplementedError()")
"""Lines that replace a solution region in a code cell (nbgrader's stub for Python)."""
TEXT_STUB = "YOUR ANSWER HERE"
"""Text that replaces a markdown solution cell."""
MANIFEST = ".stgmm-student.json"
"""File in a student folder listing the notebooks written there and their SHA-256."""
CHECKPOINTS = ".ipynb_checkpoints"
"""Folder in which Jupyter keeps the checkpoint ``<name>-checkpoint.ipynb`` of every notebook it opened."""
FILE_MODE = 0o644
"""Mode of the files written into a student folder: others on a shared course folder can read them."""

_GRADE_ID = re.compile(r"^[A-Za-z0-9_\-]+$")
_FLAGS = ("grade", "solution", "locked", "task")


class ExerciseFormatError(ValueError):
    """An exercise cell that breaks nbgrader's format; the message names the notebook and the cell."""


@dataclass(frozen=True)
class ExerciseCell:
    """One cell with nbgrader metadata.

    Attributes
    ----------
    index : int
        Position of the cell in the notebook (0-based).
    grade_id : str
        nbgrader's unique cell id.
    role : {"read-only", "solution", "autograder", "task"}
        Locked cell (the exercise's prompt), answer cell, locked cell of asserts, or manually graded task.
    points : float
        Points of an autograder cell (0 for the others).
    """

    index: int
    grade_id: str
    role: str
    points: float


def _where(name: str, index: int) -> str:
    return f"{name}, cell {index}"


def _role(meta: dict, cell_type: str, where: str) -> str:
    if meta["task"]:
        return "task"
    if meta["solution"]:
        return "solution"
    if meta["grade"]:
        if cell_type != "code":
            raise ExerciseFormatError(f"{where}: a graded cell without a solution must be a code cell of asserts")
        if not meta["locked"]:
            raise ExerciseFormatError(f"{where}: an autograder cell must be locked (\"locked\": true)")
        return "autograder"
    if not meta["locked"]:
        raise ExerciseFormatError(f"{where}: a cell that is neither solution nor graded must be locked")
    return "read-only"


def _check_metadata(meta: object, cell_type: str, where: str) -> ExerciseCell:
    if not isinstance(meta, dict):
        raise ExerciseFormatError(f"{where}: nbgrader metadata must be a mapping, got {type(meta).__name__}")
    missing = [key for key in ("grade_id", "schema_version", *_FLAGS) if key not in meta]
    if missing:
        raise ExerciseFormatError(f"{where}: nbgrader metadata lacks {', '.join(missing)}")
    if meta["schema_version"] != 3:
        raise ExerciseFormatError(f"{where}: nbgrader schema_version must be 3, got {meta['schema_version']!r}")
    bad = [key for key in _FLAGS if not isinstance(meta[key], bool)]
    if bad:
        raise ExerciseFormatError(f"{where}: nbgrader flags {', '.join(bad)} must be true or false")
    if not isinstance(meta["grade_id"], str) or not _GRADE_ID.match(meta["grade_id"]):
        raise ExerciseFormatError(f"{where}: grade_id {meta['grade_id']!r} must be letters, digits, '_' or '-'")
    points = meta.get("points", 0)
    if meta["grade"] and not (isinstance(points, (int, float)) and points > 0):
        raise ExerciseFormatError(f"{where}: a graded cell needs \"points\" > 0, got {points!r}")
    return ExerciseCell(index=-1, grade_id=meta["grade_id"], role=_role(meta, cell_type, where),
                        points=float(points) if meta["grade"] else 0.0)


def solution_regions(source: str, *, where: str = "cell") -> list[tuple[int, int]]:
    """Line ranges ``(begin, end)`` of the solution regions of a cell, the marker lines included.

    Raises
    ------
    ExerciseFormatError
        On a nested, unterminated or unopened region.
    """
    regions, begin = [], None
    for number, line in enumerate(source.splitlines()):
        marker = line.strip()
        if marker == BEGIN_SOLUTION:
            if begin is not None:
                raise ExerciseFormatError(f"{where}: line {number + 1} opens a solution region inside another")
            begin = number
        elif marker == END_SOLUTION:
            if begin is None:
                raise ExerciseFormatError(f"{where}: line {number + 1} closes a solution region that was not opened")
            regions.append((begin, number))
            begin = None
    if begin is not None:
        raise ExerciseFormatError(f"{where}: the solution region opened on line {begin + 1} is not closed")
    return regions


def exercise_cells(nb: nbformat.NotebookNode, *, name: str = "notebook") -> list[ExerciseCell]:
    """Check the nbgrader cells of a notebook and list them in order.

    Parameters
    ----------
    nb : nbformat.NotebookNode
    name : str
        Notebook name used in error messages.

    Returns
    -------
    list of ExerciseCell

    Raises
    ------
    ExerciseFormatError
        Naming the notebook and cell: incomplete metadata, a duplicate ``grade_id``, a code solution cell without
        a solution region, solution markers in a cell that is not a solution cell, an unlocked autograder cell.
    """
    found, seen = [], {}
    for index, cell in enumerate(nb.cells):
        where = _where(name, index)
        meta = cell.get("metadata", {}).get("nbgrader")
        regions = solution_regions(cell.source, where=where) if cell.cell_type == "code" else []
        if meta is None:
            if regions:
                raise ExerciseFormatError(f"{where}: solution markers in a cell without nbgrader metadata")
            continue
        entry = _check_metadata(meta, cell.cell_type, where)
        if entry.grade_id in seen:
            raise ExerciseFormatError(
                f"{where}: grade_id {entry.grade_id!r} is already used by cell {seen[entry.grade_id]}")
        seen[entry.grade_id] = index
        if entry.role == "solution" and cell.cell_type == "code" and not regions:
            raise ExerciseFormatError(
                f"{where}: solution cell {entry.grade_id!r} has no {BEGIN_SOLUTION} ... {END_SOLUTION}")
        if entry.role != "solution" and regions:
            raise ExerciseFormatError(
                f"{where}: solution markers in cell {entry.grade_id!r}, which is not a solution cell")
        found.append(ExerciseCell(index=index, grade_id=entry.grade_id, role=entry.role, points=entry.points))
    return found


def _clear_code_solutions(source: str, where: str) -> str:
    lines = source.splitlines()
    out, last = [], 0
    for begin, end in solution_regions(source, where=where):
        out.extend(lines[last:begin])
        indent = lines[begin][: len(lines[begin]) - len(lines[begin].lstrip())]
        out.extend(indent + stub for stub in CODE_STUB)
        last = end + 1
    out.extend(lines[last:])
    return "\n".join(out)


def _remove_hidden_tests(source: str, where: str) -> str:
    out, hidden = [], False
    for number, line in enumerate(source.splitlines()):
        marker = line.strip()
        if marker == BEGIN_HIDDEN_TESTS:
            hidden = True
        elif marker == END_HIDDEN_TESTS:
            if not hidden:
                raise ExerciseFormatError(f"{where}: line {number + 1} closes hidden tests that were not opened")
            hidden = False
        elif not hidden:
            out.append(line)
    if hidden:
        raise ExerciseFormatError(f"{where}: hidden tests are not closed")
    return "\n".join(out)


def student_notebook(nb: nbformat.NotebookNode, *, name: str = "notebook") -> nbformat.NotebookNode:
    """The student version of a notebook, as nbgrader's ``generate_assignment`` would write it.

    Solution regions of code cells become ``# YOUR CODE HERE`` / ``raise NotImplementedError()`` at the
    indentation of their ``### BEGIN SOLUTION`` line; markdown solution cells become ``YOUR ANSWER HERE``;
    hidden tests are removed; every output is cleared; locked cells get ``editable: false`` and every nbgrader
    cell ``deletable: false``. The notebook's jupytext pairing is dropped, so that saving the handout in JupyterLab
    does not write a script beside it. The input is not modified.

    Raises
    ------
    ExerciseFormatError
        If the exercise cells break the format (see :func:`exercise_cells`).
    """
    exercise_cells(nb, name=name)
    student = copy.deepcopy(nb)
    student.metadata.pop("jupytext", None)
    for index, cell in enumerate(student.cells):
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
        meta = cell.metadata.get("nbgrader")
        if meta is None:
            continue
        where = _where(name, index)
        if meta["solution"]:
            cell.source = _clear_code_solutions(cell.source, where) if cell.cell_type == "code" else TEXT_STUB
        elif meta["grade"]:
            cell.source = _remove_hidden_tests(cell.source, where)
        meta["cell_type"] = cell.cell_type
        cell.metadata["deletable"] = False
        if meta["locked"]:
            cell.metadata["editable"] = False
    return student


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _checkpoint_of(relative: str) -> str | None:
    """The notebook a Jupyter checkpoint file belongs to (``.ipynb_checkpoints/x-checkpoint.ipynb`` -> ``x.ipynb``)."""
    parts = relative.split("/")
    if len(parts) == 2 and parts[0] == CHECKPOINTS and parts[1].endswith("-checkpoint.ipynb"):
        return parts[1][: -len("-checkpoint.ipynb")] + ".ipynb"
    return None


def _same_notebook(path: Path, sha256: str, written: Path) -> bool:
    """Whether ``path`` holds the notebook as written: the same bytes, or the same cells and outputs re-saved."""
    if _sha256(path) == sha256:
        return True
    try:
        mine, theirs = nbformat.read(path, as_version=4), nbformat.read(written, as_version=4)
    except Exception:  # a checkpoint that is no notebook is not the kit's
        return False
    return [(c.cell_type, c.source, c.get("outputs")) for c in mine.cells] == [
        (c.cell_type, c.source, c.get("outputs")) for c in theirs.cells]


def _check_target(out_dir: Path) -> tuple[dict[str, str], list[Path]]:
    """Files a previous student output recorded in ``out_dir`` and the checkpoints of its unedited notebooks;
    refuse a folder holding anything else."""
    if not out_dir.exists():
        return {}, []
    if not out_dir.is_dir():
        raise ValueError(f"{out_dir} exists and is not a folder")
    present = sorted(p.relative_to(out_dir).as_posix() for p in out_dir.rglob("*") if p.is_file())
    if not present:
        return {}, []
    manifest = out_dir / MANIFEST
    if not manifest.exists():
        raise ValueError(f"{out_dir} is not empty and is not a student folder written by the kit (no {MANIFEST}); "
                         "choose an empty or new folder")
    try:
        recorded = json.loads(manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(
            f"{manifest}: not a valid student manifest ({err}); refusing to write into {out_dir}") from None
    changed = [p for p in present if p in recorded and _sha256(out_dir / p) != recorded[p]]
    checkpoints = [p for p in present if _checkpoint_of(p) in recorded and _checkpoint_of(p) not in changed
                   and _same_notebook(out_dir / p, recorded[_checkpoint_of(p)], out_dir / _checkpoint_of(p))]
    foreign = [p for p in present if p != MANIFEST and p not in recorded and p not in checkpoints]
    if foreign or changed:
        parts = ([f"files the kit did not write: {', '.join(foreign)}"] if foreign else []) + (
            [f"notebooks changed since they were written: {', '.join(changed)}"] if changed else [])
        raise ValueError(f"{out_dir} holds {'; '.join(parts)}; refusing to overwrite them, choose another folder")
    return dict(recorded), [out_dir / p for p in checkpoints]


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_student_version(notebooks: Sequence[str | os.PathLike], out_dir: str | os.PathLike) -> list[Path]:
    """Write the student version of each notebook into ``out_dir``.

    Parameters
    ----------
    notebooks : sequence of path-like
        Solution notebooks (``.ipynb``).
    out_dir : path-like
        Target folder: new, empty, or a previous student output whose notebooks are unchanged since they were
        written (recorded with their SHA-256 in ``.stgmm-student.json``). Jupyter's checkpoints of such notebooks
        (``.ipynb_checkpoints/``) are allowed while they hold the notebook as written; those of the notebooks
        written again are removed with them, so that none restores an older handout.

    Returns
    -------
    list of pathlib.Path
        The student notebooks written, mode 0644.

    Raises
    ------
    ValueError
        If ``out_dir`` holds files the kit did not write or notebooks changed since (a student's work is never
        overwritten), or a notebook breaks the exercise format; nothing is written then.
    """
    out = Path(out_dir).expanduser().resolve()
    recorded, checkpoints = _check_target(out)
    converted = {}
    for path in map(Path, notebooks):
        nb = nbformat.read(path, as_version=4)
        converted[path.name] = nbformat.writes(student_notebook(nb, name=path.name)) + "\n"
    if not out.exists():
        out.mkdir(parents=True)
        out.chmod(0o755)
    written = []
    for filename, text in converted.items():
        target = out / filename
        _write_atomic(target, text)
        recorded[filename] = _sha256(target)
        written.append(target)
    for checkpoint in checkpoints:
        if _checkpoint_of(checkpoint.relative_to(out).as_posix()) in converted:
            checkpoint.unlink()
    with contextlib.suppress(OSError):  # only an empty folder goes
        (out / CHECKPOINTS).rmdir()
    _write_atomic(out / MANIFEST, json.dumps({"files": dict(sorted(recorded.items()))}, indent=2) + "\n")
    return written
