"""Graded exercises: nbgrader's format in the notebooks, the student version and its refusal to overwrite."""

import json
import os
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

from stgmm_lib.cli import main
from stgmm_lib.exercises import (
    CHECKPOINTS,
    MANIFEST,
    ExerciseFormatError,
    exercise_cells,
    solution_regions,
    student_notebook,
    write_student_version,
)
from stgmm_lib.grading import score_notebook

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def _meta(grade_id, *, solution=False, grade=False, locked=None, points=None):
    meta = {"grade": grade, "grade_id": grade_id, "locked": (not solution) if locked is None else locked,
            "schema_version": 3, "solution": solution, "task": False}
    if points is not None:
        meta["points"] = points
    return meta


def _exercise_notebook(solution_body=None, test_body="assert double(2) == 4\nprint('ok')"):
    prompt = nbformat.v4.new_markdown_cell("### Exercise: write `double`")
    prompt.metadata["nbgrader"] = _meta("ex_prompt")
    sol = nbformat.v4.new_code_cell(solution_body or (
        "def double(x):\n    ### BEGIN SOLUTION\n    y = 2 * x\n    ### END SOLUTION\n    return y"))
    sol.metadata["nbgrader"] = _meta("ex_double", solution=True)
    tests = nbformat.v4.new_code_cell(test_body)
    tests.metadata["nbgrader"] = _meta("ex_double_tests", grade=True, points=1)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"), prompt, sol, tests])
    nb.cells[0].outputs = [nbformat.v4.new_output("stream", text="secret result 2\n")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def test_student_version_replaces_solution_regions_at_their_indentation():
    nb = _exercise_notebook()
    student = student_notebook(nb, name="demo")
    assert student.cells[2].source == (
        "def double(x):\n    # YOUR CODE HERE\n    raise NotImplementedError()\n    return y")
    assert "2 * x" in nb.cells[2].source, "the input notebook is not modified"
    assert all(not c.get("outputs") for c in student.cells if c.cell_type == "code"), "outputs are cleared"
    assert student.cells[3].metadata["editable"] is False and student.cells[3].metadata["deletable"] is False
    assert student.cells[1].metadata["editable"] is False
    assert "editable" not in student.cells[2].metadata and student.cells[2].metadata["deletable"] is False
    assert student.cells[2].metadata["nbgrader"]["cell_type"] == "code"


def test_hidden_tests_and_markdown_answers_are_removed():
    nb = _exercise_notebook(test_body="assert double(2) == 4\n### BEGIN HIDDEN TESTS\nassert double(3) == 6\n"
                                      "### END HIDDEN TESTS\nprint('ok')")
    answer = nbformat.v4.new_markdown_cell("The answer is 42.")
    answer.metadata["nbgrader"] = _meta("ex_text", solution=True)
    nb.cells.append(answer)
    student = student_notebook(nb)
    assert student.cells[3].source == "assert double(2) == 4\nprint('ok')"
    assert student.cells[4].source == "YOUR ANSWER HERE"


def test_two_regions_in_one_cell():
    body = ("def f(x):\n    ### BEGIN SOLUTION\n    a = x\n    ### END SOLUTION\n    b = 1\n"
            "    ### BEGIN SOLUTION\n    return a + b\n    ### END SOLUTION")
    assert solution_regions(body) == [(1, 3), (5, 7)]
    out = student_notebook(_exercise_notebook(solution_body=body)).cells[2].source
    assert out.count("raise NotImplementedError()") == 2 and "a + b" not in out and "    b = 1" in out


@pytest.mark.parametrize("change, message", [
    (lambda nb: setattr(nb.cells[2], "source", "def double(x):\n    ### BEGIN SOLUTION\n    return 2 * x"),
     "not closed"),
    (lambda nb: setattr(nb.cells[2], "source", "def double(x):\n    return 2 * x\n    ### END SOLUTION"),
     "not opened"),
    (lambda nb: setattr(nb.cells[2], "source", "def double(x):\n    return 2 * x"), "has no ### BEGIN SOLUTION"),
    (lambda nb: setattr(nb.cells[0], "source", "### BEGIN SOLUTION\nx = 1\n### END SOLUTION"),
     "without nbgrader metadata"),
    (lambda nb: nb.cells[3].metadata["nbgrader"].update(locked=False), "must be locked"),
    (lambda nb: nb.cells[3].metadata["nbgrader"].pop("points"), "needs \"points\" > 0"),
    (lambda nb: nb.cells[3].metadata["nbgrader"].update(grade_id="ex_double"), "already used by cell 2"),
    (lambda nb: nb.cells[3].metadata["nbgrader"].pop("schema_version"), "lacks schema_version"),
    (lambda nb: nb.cells[3].metadata["nbgrader"].update(grade_id="ex 1"), "must be letters"),
])
def test_format_errors_name_the_notebook_and_cell(change, message):
    nb = _exercise_notebook()
    change(nb)
    with pytest.raises(ExerciseFormatError, match="demo.ipynb, cell") as err:
        student_notebook(nb, name="demo.ipynb")
    assert message in str(err.value)


def test_write_student_version_refuses_foreign_or_edited_files(tmp_path):
    src = tmp_path / "01_demo.ipynb"
    nbformat.write(_exercise_notebook(), src)
    out = tmp_path / "student"
    (written,) = write_student_version([src], out)
    assert json.loads((out / MANIFEST).read_text())["files"].keys() == {"01_demo.ipynb"}
    write_student_version([src], out)  # a previous student output may be refreshed

    written.write_text(written.read_text().replace("YOUR CODE HERE", "my attempt"))
    with pytest.raises(ValueError, match="changed since they were written: 01_demo.ipynb"):
        write_student_version([src], out)
    assert "my attempt" in written.read_text(), "a student's work is never overwritten"

    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match="not a student folder written by the kit"):
        write_student_version([src], other)
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_handout_is_readable_by_others_and_unedited_checkpoints_do_not_block_a_rewrite(tmp_path):
    src = tmp_path / "01_demo.ipynb"
    nbformat.write(_exercise_notebook(), src)
    out = tmp_path / "student"
    (written,) = write_student_version([src], out)
    assert written.stat().st_mode & 0o777 == 0o644 and (out / MANIFEST).stat().st_mode & 0o777 == 0o644
    checkpoints = out / CHECKPOINTS
    checkpoints.mkdir()
    opened = checkpoints / "01_demo-checkpoint.ipynb"
    nbformat.write(nbformat.read(written, as_version=4), opened)  # what JupyterLab saves on opening it
    write_student_version([src], out)
    assert not checkpoints.exists(), "the checkpoint of the rewritten handout goes with it"

    checkpoints.mkdir()
    edited = nbformat.read(written, as_version=4)
    edited.cells[2].source = "def double(x):\n    return 2 * x"
    nbformat.write(edited, opened)  # a checkpoint of work in progress
    with pytest.raises(ValueError, match="did not write: .ipynb_checkpoints/01_demo-checkpoint.ipynb"):
        write_student_version([src], out)
    assert opened.exists()


def test_broken_notebook_writes_nothing(tmp_path):
    good, bad = tmp_path / "01_good.ipynb", tmp_path / "02_bad.ipynb"
    nbformat.write(_exercise_notebook(), good)
    broken = _exercise_notebook()
    broken.cells[2].source = "### BEGIN SOLUTION\nx = 2"
    nbformat.write(broken, bad)
    with pytest.raises(ExerciseFormatError, match="02_bad.ipynb, cell 2"):
        write_student_version([good, bad], tmp_path / "student")
    assert not (tmp_path / "student").exists()


def test_student_command(tmp_path, capsys):
    folder = tmp_path / "nbs"
    folder.mkdir()
    nbformat.write(_exercise_notebook(), folder / "01_demo.ipynb")
    assert main(["student", "--out", str(tmp_path / "s"), "--notebooks", str(folder)]) == 0
    assert "01_demo.ipynb: 1 exercise(s) to solve" in capsys.readouterr().out
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "x.txt").write_text("x")
    assert main(["student", "--out", str(tmp_path / "t"), "--notebooks", str(folder)]) == 2
    assert "not a student folder" in capsys.readouterr().err


# --- the kit's own notebooks -------------------------------------------------------------------------------------

@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_exercise_cells_follow_the_format_and_survive_the_build(path):
    nb = nbformat.read(path, as_version=4)
    cells = exercise_cells(nb, name=path.name)
    script = [c.metadata.get("nbgrader") for c in jupytext.read(path.with_suffix(".py")).cells]
    assert [c.metadata.get("nbgrader") for c in nb.cells] == script, "nbgrader metadata lost in the build"
    for cell in cells:
        if cell.role == "solution":
            later = [c for c in cells if c.index > cell.index]
            assert later and later[0].role == "autograder", f"{cell.grade_id}: no autograder cell follows it"
        if cell.role == "autograder":
            outputs = nb.cells[cell.index].outputs
            assert outputs and not any(o.output_type == "error" for o in outputs), (
                f"{cell.grade_id}: the solution does not pass its autograder (rebuild with dev.py notebook)")


def test_notebook_01_has_two_graded_exercises():
    cells = exercise_cells(nbformat.read(NOTEBOOKS[0], as_version=4))
    assert NOTEBOOKS[0].stem == "01_gmm_gmr_kld"
    assert sum(c.role == "autograder" for c in cells) >= 2 and sum(c.points for c in cells) >= 4


def _solution_lines(nb):
    """Lines inside solution regions that appear nowhere else in the solution notebook."""
    inside, outside = set(), []
    for cell in nb.cells:
        lines = cell.source.splitlines()
        regions = solution_regions(cell.source) if cell.cell_type == "code" else []
        hidden = {n for begin, end in regions for n in range(begin + 1, end)}
        inside |= {lines[n].strip() for n in hidden if lines[n].strip()}
        outside += [lines[n] for n in range(len(lines)) if n not in hidden]
    rest = "\n".join(outside)
    return {line for line in inside if line not in rest}


WITH_EXERCISES = [p for p in NOTEBOOKS if any(c.role == "solution" for c in exercise_cells(nbformat.read(p, 4)))]
ALWAYS_RUN = ("01_gmm_gmr_kld",)
"""Handouts executed by every test run; the others are as costly as their notebook checks and run with --run-slow."""


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=() if p.stem in ALWAYS_RUN else pytest.mark.slow)
                                  for p in WITH_EXERCISES])
def test_blank_handout_runs_to_the_end_and_scores_zero(path, tmp_path, monkeypatch):
    """The handout as papermill runs it (no allow_errors), in quick mode: no cell fails, every exercise 0 points."""
    monkeypatch.setenv("STGMM_QUICK", "1")
    monkeypatch.setenv("STGMM_OUT_DIR", str(tmp_path / "out"))
    solution = nbformat.read(path, as_version=4)
    (student_path,) = write_student_version([path], tmp_path / "student")
    text = student_path.read_text()
    assert "BEGIN SOLUTION" not in text
    leaked = [line for line in _solution_lines(solution) if line in text]
    assert not leaked, f"solution text in the student notebook: {leaked}"

    student = nbformat.read(student_path, as_version=4)
    NotebookClient(student, timeout=1800, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    graded = score_notebook(student)
    assert [c.grade_id for c in graded] == [c.grade_id for c in exercise_cells(solution) if c.role == "autograder"]
    for cell in graded:
        assert cell.score == 0 and "is not solved yet" in cell.message, f"{cell.grade_id}: {cell.message}"
        assert "raises-exception" in student.cells[cell.index].metadata.get("tags", []), (
            f"{cell.grade_id}: tag it raises-exception, so that Run All goes on past a wrong answer")
