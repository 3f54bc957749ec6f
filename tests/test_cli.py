"""The batch runner: parameter checks, failures named by notebook and cell, outputs and report."""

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


def test_unknown_parameter_is_rejected(books, tmp_path):
    with pytest.raises(SystemExit, match="no selected notebook declares the parameter 'alpha'"):
        main(["reproduce", "--out", str(tmp_path), "--notebooks", str(books), "-p", "alpha=0.5"])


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
