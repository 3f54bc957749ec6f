"""What an installed kit relies on: its notebooks found and copied, clean committed outputs, PyBullet optional,
progress bars without notices. The wheel itself is built and tried in a fresh environment by ``.ci/run``."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

from stgmm_lib import cli
from stgmm_lib.cli import copy_notebooks, default_notebook_dir, find_notebooks, main

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))

MACHINE_PATH = re.compile(
    r"(?<![\w.])(?:/(?:home|root|tmp|work|Users|var|opt|usr|private|mnt|srv)/[\w.\-]+"
    r"|[A-Za-z]:\\\\[\w.\-]+|site-packages|dist-packages|\.venv[/\\])"
)
"""Absolute paths of the machine a notebook ran on (home, scratch and checkout folders, environments)."""


def _output_texts(path: Path) -> list[tuple[int, str]]:
    nb = json.loads(path.read_text(encoding="utf-8"))
    found = []
    for index, cell in enumerate(nb["cells"]):
        for output in cell.get("outputs", []):
            parts = [output.get("text", ""), *output.get("data", {}).values(), output.get("traceback", [])]
            text = "".join("".join(p) if isinstance(p, list) else str(p) for p in parts)
            found.append((index, text))
    return found


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_committed_notebooks_hold_no_machine_path_and_no_progress_notice(path):
    problems = []
    for index, text in _output_texts(path):
        problems += [f"cell {index}: {m.group(0)!r}" for m in MACHINE_PATH.finditer(text)]
        if "IProgress not found" in text or "TqdmWarning" in text:
            problems.append(f"cell {index}: tqdm's IProgress notice")
    assert not problems, f"{path.name}: " + "; ".join(problems)


def test_the_machine_path_pattern_finds_what_it_should():
    assert MACHINE_PATH.search("/work/main/.venv/lib/python3.11/site-packages/tqdm/auto.py:21: TqdmWarning")
    assert MACHINE_PATH.search("PosixPath('/tmp/stgmm_nb_5edbbdis/notes/01_gmm_gmr_kld.md')")
    assert MACHINE_PATH.search(r"C:\\Users\\lab\\stgmm")
    assert not MACHINE_PATH.search("tables/table_1.csv, 0.5 mm/s, out_dir/figures, km/h")


def _books(folder: Path, *numbers: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for number in numbers:
        (folder / f"{number}_topic.ipynb").write_text(json.dumps({"cells": [], "nbformat": 4}) + "\n")
        (folder / f"{number}_topic.py").write_text(f"# notebook {number}\n")
    (folder / "README.md").write_text("# the learning path\n")
    return folder


def test_notebooks_are_copied_with_their_sources_and_the_readme(tmp_path):
    source = _books(tmp_path / "kit", "01", "02", "08")
    written, unchanged = copy_notebooks(tmp_path / "work", only=["1", "08"], notebook_dir=source)
    assert sorted(p.name for p in written) == ["01_topic.ipynb", "01_topic.py", "08_topic.ipynb", "08_topic.py",
                                               "README.md"]
    assert unchanged == []
    assert (tmp_path / "work" / "08_topic.py").read_text() == "# notebook 08\n"
    again, unchanged = copy_notebooks(tmp_path / "work", notebook_dir=source)  # identical files are kept
    assert [p.name for p in again] == ["02_topic.ipynb", "02_topic.py"] and len(unchanged) == 5
    assert not list((tmp_path / "work").glob(".*.tmp"))


def test_copying_refuses_to_replace_a_changed_file_and_writes_nothing(tmp_path):
    source = _books(tmp_path / "kit", "01", "02")
    work = tmp_path / "work"
    copy_notebooks(work, only=["01"], notebook_dir=source)
    (work / "01_topic.py").write_text("# my edits\n")
    before = sorted(p.name for p in work.iterdir())
    with pytest.raises(ValueError, match=r"01_topic\.py, different from the kit's; refusing to overwrite"):
        copy_notebooks(work, notebook_dir=source)
    assert (work / "01_topic.py").read_text() == "# my edits\n"
    assert sorted(p.name for p in work.iterdir()) == before  # 02 was not copied either


def test_copying_into_a_file_is_refused(tmp_path):
    source = _books(tmp_path / "kit", "01")
    target = tmp_path / "notes.txt"
    target.write_text("mine")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        copy_notebooks(target, notebook_dir=source)
    assert target.read_text() == "mine"


def test_stgmm_notebooks_copies_the_kits_notebooks_and_refuses_changed_ones(tmp_path, capsys):
    work = tmp_path / "work"
    assert main(["notebooks", "--out", str(work), "--only", "01", "08"]) == 0
    assert {p.name for p in work.iterdir()} == {"01_gmm_gmr_kld.ipynb", "01_gmm_gmr_kld.py", "08_rl_statistics.ipynb",
                                                "08_rl_statistics.py", "README.md"}
    assert "5 file(s) copied" in capsys.readouterr().out
    (work / "08_rl_statistics.ipynb").write_text("{}")
    assert main(["notebooks", "--out", str(work)]) == 2
    assert "08_rl_statistics.ipynb, different from the kit's" in capsys.readouterr().err
    assert (work / "08_rl_statistics.ipynb").read_text() == "{}"


def test_the_packaged_notebooks_are_preferred_to_a_checkouts(tmp_path, monkeypatch):
    assert default_notebook_dir() == ROOT / "notebooks"  # a checkout: no stgmm_lib/notebooks/
    packaged = _books(tmp_path / "stgmm_lib" / "notebooks", "01")
    monkeypatch.setattr(cli, "packaged_notebook_dir", lambda: packaged)
    assert default_notebook_dir() == packaged
    assert [p.name for p in find_notebooks(default_notebook_dir())] == ["01_topic.ipynb"]


def test_the_robot_package_works_without_pybullet_until_a_trajectory_is_executed(monkeypatch):
    import numpy as np

    from stgmm_lib.robot import RV2F, PyBulletMissing, link_frame_positions, simulate

    monkeypatch.setitem(sys.modules, "pybullet", None)  # as if the robot extra were not installed
    monkeypatch.setattr(simulate._LazyPyBullet, "_module", None)
    robot = RV2F()
    assert robot.fk(robot.home).shape[-1] >= 3  # kinematics need no PyBullet
    with pytest.raises(PyBulletMissing, match=r"pip install 'stgmm-kit\[robot\]'"):
        link_frame_positions(np.zeros((1, 6)))
    assert issubclass(PyBulletMissing, ImportError)


def test_progress_bars_are_text_outside_a_kernel_and_in_batch_kernels(monkeypatch):
    from tqdm.std import tqdm as text_bar

    from stgmm_lib import notebook

    assert type(notebook.progress_bar(range(3), disable=True)) is text_bar  # a terminal
    monkeypatch.setattr(notebook, "_in_kernel", lambda: True)
    monkeypatch.setattr(notebook, "_widgets_available", lambda: True)
    monkeypatch.setenv(notebook.PLAIN_PROGRESS, "1")
    assert type(notebook.progress_bar(range(3), disable=True)) is text_bar  # stgmm reproduce, nbval
    monkeypatch.setattr(notebook, "_widgets_available", lambda: False)
    monkeypatch.delenv(notebook.PLAIN_PROGRESS)
    assert type(notebook.progress_bar(range(3), disable=True)) is text_bar  # a kernel without ipywidgets


def test_progress_bars_are_widgets_in_a_kernel_that_a_person_runs(monkeypatch):
    pytest.importorskip("ipywidgets")
    from tqdm.notebook import tqdm as widget_bar

    from stgmm_lib import notebook

    monkeypatch.setattr(notebook, "_in_kernel", lambda: True)
    monkeypatch.delenv(notebook.PLAIN_PROGRESS, raising=False)
    bar = notebook.progress_bar(range(3), disable=True)
    assert isinstance(bar, widget_bar)
