"""The batch runner: parameter checks, failures named by notebook and cell, outputs and report."""

import os

import nbformat
import pytest

from stgmm_lib.cli import main


def _notebook(path, body):
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None')
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell(body)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


WRITES_TABLE = (
    "import pandas as pd\n"
    "from stgmm_lib.notebook import setup_notebook\n"
    "ctx = setup_notebook('01_ok', out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)\n"
    "ctx.save_table(pd.DataFrame({'x': [float(quick)]}, index=['a']), 'table_demo', caption='demo')\n"
)


@pytest.fixture
def books(tmp_path, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    monkeypatch.delenv("STGMM_QUICK", raising=False)
    folder = tmp_path / "nbs"
    folder.mkdir()
    _notebook(folder / "01_ok.ipynb", WRITES_TABLE)
    _notebook(folder / "02_broken.ipynb", "raise RuntimeError('boom')")
    return folder


def test_reproduce_runs_in_order_names_failures_and_writes_report(books, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["reproduce", "--quick", "--out", str(out), "--notebooks", str(books)])
    err = capsys.readouterr().err
    assert code == 1
    assert "02_broken.ipynb failed in code cell 2, line 1 (\"raise RuntimeError('boom')\")" in err
    assert "RuntimeError: boom" in err
    assert (out / "executed" / "02_broken.ipynb").exists()
    assert (out / "executed" / "01_ok.ipynb").exists()
    assert (out / "tables" / "table_demo.csv").read_text().strip().endswith("a,1.0")
    report = (out / "report.md").read_text()
    assert "**mode**: quick" in report and "FAILED" in report


def test_only_selects_notebooks(books, tmp_path):
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--only", "1", "--notebooks", str(books)]) == 0
    assert not (out / "executed" / "02_broken.ipynb").exists()
    assert (out / "tables" / "table_demo.csv").read_text().strip().endswith("a,0.0")


def test_unknown_parameter_is_rejected(books, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "-p", "alpha=0.5"]) == 2
    err = capsys.readouterr().err
    assert "none of the selected notebooks (01_ok.ipynb, 02_broken.ipynb) declares a parameter 'alpha'" in err
    assert not out.exists()  # refused before anything is written


@pytest.mark.parametrize("assignment, flag", [("quick=false", "--quick"), ("seed=3", "--seed N"),
                                              ("data_dir=/tmp", "--data DIR"), ("out_dir=/tmp/x", "--out DIR")])
def test_a_base_parameter_under_p_is_refused_naming_its_flag(books, tmp_path, capsys, assignment, flag):
    """-p quick=false used to run quick (bool("false")) while report.md said "mode: full"; -p seed=3 ran seed 3 while
    the report said 0; -p data_dir analysed lab data while the report said synthetic; -p out_dir wrote outside --out."""
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "-p", assignment]) == 2
    err = capsys.readouterr().err
    assert f"is set by the command line; use {flag}" in err and not out.exists()


def test_p_values_are_parsed_to_the_declared_type():
    from stgmm_lib.parameters import typed_parameters

    declared = {"07_x.ipynb": {n: {"default": d} for n, d in (("flag", "False"), ("n_jobs", "-1"), ("alpha", "0.05"),
                                                               ("ddf", '"satterthwaite"'), ("table", "None"))},
                "08_y.ipynb": {"alpha": {"default": "0.05"}}}
    typed = typed_parameters([("flag", "false"), ("n_jobs", "2"), ("alpha", "1e-2"), ("ddf", "kenward-roger"),
                              ("table", "None")], declared)
    assert typed == {"flag": False, "n_jobs": 2, "alpha": 0.01, "ddf": "kenward-roger", "table": None}
    assert typed_parameters([("flag", "TRUE"), ("ddf", "'0.5'")], declared) == {"flag": True, "ddf": "0.5"}
    for assignment, problem in ((("flag", "X"), "'X' is not true or false"), (("n_jobs", "2.5"), "not a whole number"),
                                (("alpha", "a lot"), "not a number"), (("alpha", "nan"), "not a number")):
        with pytest.raises(ValueError, match=rf"-p {assignment[0]}=.*{problem}; the notebooks declare 07_x.ipynb: "):
            typed_parameters([assignment], declared)


def test_unknown_notebook_number(books, tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--notebooks", str(books), "--only", "07"]) == 2
    assert "no such notebook" in capsys.readouterr().err


def test_synth_writes_a_dataset_in_the_documented_layout(tmp_path, capsys):
    out = tmp_path / "cohort"
    assert main(["synth", "--out", str(out), "--subjects", "C01", "--seed", "3"]) == 0
    assert "dataset written" in capsys.readouterr().out
    for part in ("subjects.csv", "trials.csv", "recordings", "calibration", "ground_truth"):
        assert (out / part).exists(), part
    assert len(list((out / "recordings").glob("g4_*"))) == 80  # 2 sets x 40 trials


# ------------------------------------------------------------------------------------------- lab data and a quiet run
def _write_notebook(path, params_source, body):
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell(params_source)
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell(body)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def test_a_normal_run_prints_only_its_progress_bar_and_one_line_per_notebook(tmp_path):
    import re
    import subprocess
    import sys

    books = tmp_path / "nbs"
    books.mkdir()
    noisy = (
        "import warnings\n"
        "from stgmm_lib.robot.simulate import pybullet\n"
        "try:\n"
        "    pybullet.DIRECT  # the first use imports pybullet, whose C code prints a build-time banner\n"
        "except ImportError:\n"
        "    pass  # without the robot extra\n"
        "from stgmm_lib.notebook import setup_notebook\n"
        "ctx = setup_notebook('01_noisy', out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)\n"
        "warnings.warn('a warning that matters')\n"
    )
    _write_notebook(books / "01_noisy.ipynb", 'out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None\n'
                    'n = 1  # a comment with = in it breaks papermill\'s parser', noisy)
    _write_notebook(books / "02_quiet.ipynb", 'out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None',
                    "print('hello')")
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k not in ("STGMM_OUT_DIR", "STGMM_QUICK")}
    run = subprocess.run([sys.executable, "-m", "stgmm_lib.cli", "reproduce", "--quick", "--out", str(out),
                          "--notebooks", str(books)], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    pieces = [p.strip() for p in re.split(r"[\r\n]+", run.stdout + run.stderr) if p.strip()]
    unexpected = [p for p in pieces if not (p.startswith("notebooks:") or re.match(r"^0[12]_\w+: [\d.]+ s ok$", p)
                                             or p.startswith("report: "))]
    assert not unexpected, unexpected
    assert sum(bool(re.match(r"^0[12]_\w+: [\d.]+ s ok$", p)) for p in pieces) == 2
    report = (out / "report.md").read_text()
    assert "## Warnings" in report and "UserWarning: a warning that matters" in report
    assert "papermill: Unable to parse line 5" in report  # papermill's warning kept for the report, not printed
    log = (out / "executed" / "01_noisy.log").read_text()
    assert "without encryption" not in log and "pybullet build time" not in log


def test_a_second_run_into_a_held_output_folder_refuses_with_the_holder(books, tmp_path, capsys):
    from stgmm_lib.cache import folder_lock

    out = tmp_path / "out"
    with folder_lock(out, what="stgmm reproduce"):
        code = main(["reproduce", "--out", str(out), "--notebooks", str(books), "--only", "01"])
    assert code == 2
    err = capsys.readouterr().err
    assert f"{out} is in use by stgmm reproduce (pid {os.getpid()}" in err and "--wait" in err
    assert not (out / "report.md").exists()
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "--only", "01"]) == 0


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_text("x"), "is a file, not a folder"),
    (lambda p: None, "cannot write there"),
], ids=["file", "unwritable"])
def test_an_output_folder_that_cannot_be_used_is_named(books, tmp_path, capsys, make, message):
    target = tmp_path / "taken"
    make(target)
    out = target if message.startswith("is a file") else tmp_path / "a_file" / "results"
    if not message.startswith("is a file"):
        (tmp_path / "a_file").write_text("not a folder")
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}" in err and message in err and "Traceback" not in err


def test_the_failing_cell_is_named_by_the_line_that_raised(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    books = tmp_path / "nbs"
    books.mkdir()
    _write_notebook(books / "01_fails.ipynb", 'out_dir = "../results"\nquick = False\nseed = 0\ndata_dir = None',
                    "import math\nx = math.sqrt(4)\nraise ValueError('first line\\nthe last line says what went wrong')\n"
                    "y = 1")
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--notebooks", str(books)]) == 1
    err = capsys.readouterr().err
    assert "failed in code cell 2, line 3 (\"raise ValueError('first line\\\\nthe last line" in err
    assert "ValueError: the last line says what went wrong" in err


def test_report_says_the_data_came_from_the_user(books, tmp_path):
    lab = tmp_path / "lab"
    lab.mkdir()
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "--only", "01", "--data", str(lab)]) == 0
    report = (out / "report.md").read_text()
    assert f"the user's own recordings in {lab}" in report
    assert main(["reproduce", "--out", str(out), "--notebooks", str(books), "--only", "01",
                 "--data", str(tmp_path / "nope")]) == 2


def test_synth_refuses_a_folder_that_is_not_empty(tmp_path, capsys):
    lab = tmp_path / "lab"
    (lab / "recordings").mkdir(parents=True)
    (lab / "subjects.csv").write_text("subject_id\nS99\n")
    (lab / "recordings" / "mine.csv").write_text("x")
    assert main(["synth", "--out", str(lab), "--subjects", "C01", "--trials-per-target", "1", "--sets", "1"]) == 2
    err = capsys.readouterr().err
    assert "is not empty" in err and "--force" in err
    assert (lab / "subjects.csv").read_text() == "subject_id\nS99\n"
    # --force never replaces a file the kit did not write
    assert main(["synth", "--out", str(lab), "--subjects", "C01", "--trials-per-target", "1", "--sets", "1",
                 "--force"]) == 2
    assert "did not write" in capsys.readouterr().err and (lab / "subjects.csv").read_text() == "subject_id\nS99\n"
    assert sorted(p.name for p in lab.rglob("*")) == ["mine.csv", "recordings", "subjects.csv"]


def test_synth_force_never_removes_a_file_it_did_not_write_whatever_marker_the_folder_holds(tmp_path, capsys):
    """A lab folder holding cohort_request.json (the marker of earlier versions of the kit) used to be taken for the
    kit's own: stgmm synth --force deleted every file under it, recordings and notes, and exited 0."""
    import hashlib

    lab = tmp_path / "lab"
    (lab / "recordings").mkdir(parents=True)
    (lab / "cohort_request.json").write_text('{"seed": 0, "subjects": ["C01"]}')
    (lab / "subjects.csv").write_text("subject_id,group,country,initials\nS99,stroke,IL,ABc\n")
    (lab / "recordings" / "g4_ILABcS1T1PRE.csv").write_text("time_s\n0\n")
    (lab / "notes.txt").write_text("calibration done at 9:00")
    (lab / ".stgmm_synth.json").write_text("not a manifest the kit wrote")  # a file under the manifest's name

    def tree():
        return {p.relative_to(lab).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in lab.rglob("*") if p.is_file()}

    before = tree()
    args = ["synth", "--out", str(lab), "--subjects", "C01", "--trials-per-target", "1", "--sets", "1", "--force"]
    assert main(args) == 2  # a file under the manifest's name that the kit did not write: refused, nothing removed
    assert ".stgmm_synth.json: not a manifest stgmm synth wrote" in capsys.readouterr().err and tree() == before
    (lab / ".stgmm_synth.json").rename(lab / "manifest_of_the_lab.json")
    before = tree()
    assert main(args) == 2  # its subjects.csv would replace the lab's: refused, nothing removed
    assert "did not write" in capsys.readouterr().err and tree() == before
    (lab / "subjects.csv").rename(lab / "subjects_of_the_lab.csv")
    before = tree()
    assert main(args) == 0  # no clash: the cohort is written beside the lab's files
    after = tree()
    assert {name: sha for name, sha in after.items() if name in before} == before  # every file kept, unchanged
    assert "subjects.csv" in after and len([n for n in after if n.startswith("recordings/g4_")]) == 1 + 4


def test_synth_force_replaces_only_its_own_files(tmp_path):
    data = tmp_path / "data"
    args = ["synth", "--out", str(data), "--subjects", "C01", "--trials-per-target", "1", "--sets", "1"]
    assert main(args) == 0
    mine = data / "recordings" / "notes_of_the_lab.txt"
    mine.write_text("kept")
    first = sorted(p.relative_to(data).as_posix() for p in (data / "recordings").iterdir())
    assert main([*args, "--seed", "5"]) == 2  # not empty: refused
    assert main([*args, "--seed", "5", "--force", "--subjects", "C02"]) == 0
    now = sorted(p.relative_to(data).as_posix() for p in (data / "recordings").iterdir())
    assert mine.read_text() == "kept" and "recordings/notes_of_the_lab.txt" in now
    assert not set(first) - {"recordings/notes_of_the_lab.txt"} & set(now)  # C01's files gone, C02's written
    assert len(now) == len(first) and not (data / "calibration" / "C01").exists() and (data / "calibration" / "C02").is_dir()


def test_reproduce_runs_the_study_design_notebook_last():
    """``stgmm reproduce`` (and ``dev.py reproduce``, the book and nbval, which all list ``notebooks/NN_*.ipynb``)
    runs notebook 09 after the thesis's notebooks, so it plans from notebook 04's KLD scores in the same folder."""
    from stgmm_lib.cli import default_notebook_dir, find_notebooks

    names = [p.stem for p in find_notebooks(default_notebook_dir())]
    assert names[-1] == "09_study_design" and names.index("04_stgmm_and_kld") < names.index("09_study_design")
    assert [p.stem for p in find_notebooks(default_notebook_dir(), ["09"])] == ["09_study_design"]
