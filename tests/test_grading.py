"""Self-checks of the exercises: an unsolved exercise writes a message and scores 0 without stopping the run,
a wrong answer fails its assert, and ``stgmm check`` prints nbgrader's score."""

import nbformat
import pytest
from nbclient import NotebookClient

from stgmm_lib.cli import main
from stgmm_lib.exercises import write_student_version
from stgmm_lib.grading import check_handout, exercise_check, score_notebook, unsolved_message

GRADER = ("from stgmm_lib.grading import exercise_check\n\n"
          "with exercise_check('Exercise 1'):\n"
          "    assert double(2) == 4, 'double(2) must be 4: multiply by 2'\n"
          "    print('ok')")


def _meta(grade_id, *, solution=False, grade=False, points=None):
    meta = {"grade": grade, "grade_id": grade_id, "locked": not solution, "schema_version": 3,
            "solution": solution, "task": False}
    if points is not None:
        meta["points"] = points
    return meta


def _notebook(body="    y = 2 * x"):
    prompt = nbformat.v4.new_markdown_cell("### Exercise 1 (2 points): double\n\nWrite `double`.")
    prompt.metadata["nbgrader"] = _meta("ex_double_prompt")
    sol = nbformat.v4.new_code_cell(f"def double(x):\n    ### BEGIN SOLUTION\n{body}\n    ### END SOLUTION\n"
                                    "    return y")
    sol.metadata["nbgrader"] = _meta("ex_double", solution=True)
    tests = nbformat.v4.new_code_cell(GRADER)
    tests.metadata["nbgrader"] = _meta("ex_double_tests", grade=True, points=2)
    tests.metadata["tags"] = ["raises-exception"]
    after = nbformat.v4.new_code_cell("print('the cell after the exercise ran')")
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"), prompt, sol, tests, after])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def _run(nb, tmp_path, *, allow_errors=False):
    NotebookClient(nb, timeout=120, kernel_name="python3", allow_errors=allow_errors,
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    return nb


def test_stub_is_a_message_not_an_error():
    def unsolved():
        raise NotImplementedError()

    with exercise_check("Exercise 3"):
        unsolved()
    with pytest.raises(NotImplementedError, match="a real one"), exercise_check("Exercise 3"):
        raise NotImplementedError("a real one")
    with pytest.raises(AssertionError), exercise_check("Exercise 3"):
        assert False
    assert "Exercise 3 is not solved yet: unsolved() still raises" in unsolved_message("Exercise 3", "unsolved")


def test_blank_handout_runs_to_the_end_and_scores_zero(tmp_path):
    src = tmp_path / "01_demo.ipynb"
    nbformat.write(_notebook(), src)
    (handout,) = write_student_version([src], tmp_path / "handout")
    nb = _run(nbformat.read(handout, as_version=4), tmp_path)  # no allow_errors: as papermill runs it
    assert "the cell after the exercise ran" in nb.cells[4].outputs[0].text
    (cell,) = score_notebook(nb)
    assert (cell.score, cell.points) == (0, 2) and "not solved yet: double()" in cell.message
    assert cell.exercise == "Exercise 1 (2 points): double"


def test_solution_scores_full_points_and_a_wrong_answer_fails_with_its_message(tmp_path):
    (right,) = score_notebook(_run(_notebook(), tmp_path))
    assert right.score == 2 and not right.message
    wrong = _run(_notebook("    y = x + 2.5"), tmp_path, allow_errors=True)
    (cell,) = score_notebook(wrong)
    assert cell.score == 0 and cell.message == "AssertionError: double(2) must be 4: multiply by 2"


def test_check_command_prints_the_score(tmp_path, capsys):
    src = tmp_path / "01_demo.ipynb"
    nbformat.write(_notebook(), src)
    write_student_version([src], tmp_path / "handout")
    before = (tmp_path / "handout" / "01_demo.ipynb").read_bytes()
    assert main(["check", "01", str(tmp_path / "handout")]) == 1
    out = capsys.readouterr().out
    assert "Exercise 1 (2 points): double: 0 of 2 points - Exercise 1 is not solved yet" in out
    assert "score: 0 of 2 points" in out
    assert (tmp_path / "handout" / "01_demo.ipynb").read_bytes() == before, "the handout is not changed"
    assert check_handout(src).score == 2
    assert main(["check", "01", str(tmp_path / "nowhere")]) == 2
    assert "is not a folder" in capsys.readouterr().err
