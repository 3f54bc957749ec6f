"""A lab's own data through the kit end to end, with the batch runner as a lab would call it.

``stgmm reproduce --data DIR --only 02 03 04 05`` in quick mode on the example dataset that ships with the kit and
on a folder written by ``stgmm synth`` with another seed and without its ``ground_truth/`` (what a lab's folder
looks like), and notebooks 04-05 from a trajectory table written by hand (joint angles of any tracker). Full mode
runs the same commands without ``--quick``; set ``STGMM_FULL_RUNS=1`` to include it (several minutes).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from stgmm_lib.cli import main
from tracker_tables import SUBJECTS, trajectory_table

ROOT = Path(__file__).resolve().parents[1]
CHAPTER3 = ["02", "03", "04", "05"]
MODES = [["--quick"]] + ([[]] if os.environ.get("STGMM_FULL_RUNS") == "1" else [])


@pytest.fixture(autouse=True)
def no_test_overrides(monkeypatch):
    """The runner's own parameters decide quick mode and the output folder here, not the test suite's."""
    monkeypatch.delenv("STGMM_OUT_DIR", raising=False)
    monkeypatch.delenv("STGMM_QUICK", raising=False)


def tables_from(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "tables").glob("*.json")}


def assert_user_run(out: Path, data_text: str, notebooks: list[str]) -> None:
    report = (out / "report.md").read_text()
    assert data_text in report and "**The data came from the user**" in report
    for number in notebooks:
        assert any(line.startswith(f"| {number}_") and "| ok |" in line for line in report.splitlines()), number
    meta = tables_from(out)
    assert meta["table_1"]["data_source"] == "user"
    table_1 = pd.read_csv(out / "tables" / "table_1.csv", index_col=0)
    assert table_1.filter(like="mean").notna().to_numpy().any()


@pytest.mark.parametrize("mode", MODES, ids=lambda m: "quick" if m else "full")
def test_the_example_dataset_runs_through_chapter_3(tmp_path, mode):
    data = ROOT / "data_synth" / "example"
    before = {p: p.stat().st_mtime_ns for p in data.rglob("*") if p.is_file()}
    out = tmp_path / "out"
    assert main(["reproduce", *mode, "--only", *CHAPTER3, "--data", str(data), "--out", str(out)]) == 0
    assert_user_run(out, f"the user's own recordings in {data}", CHAPTER3)
    assert {p: p.stat().st_mtime_ns for p in data.rglob("*") if p.is_file()} == before
    assert not (out / "data" / "synthetic_cohort").exists()  # the user's data only
    skipped = pd.read_csv(out / "data" / "ch3_skipped.csv")
    assert set(skipped["stage"]) <= {"excluded", "damaged", "name", "missing"}


@pytest.mark.parametrize("mode", MODES, ids=lambda m: "quick" if m else "full")
def test_a_lab_folder_without_ground_truth_runs_through_chapter_3(tmp_path, mode):
    lab = tmp_path / "lab"
    assert main(["synth", "--out", str(lab), "--seed", "7", "--subjects", "S03", "S12", "C02", "C05",
                 "--trials-per-target", "3", "--sets", "1"]) == 0
    shutil.rmtree(lab / "ground_truth")
    out = tmp_path / "out"
    assert main(["reproduce", *mode, "--only", *CHAPTER3, "--data", str(lab), "--out", str(out)]) == 0
    assert_user_run(out, f"the user's own recordings in {lab}", CHAPTER3)
    meta = tables_from(out)
    assert "table_segmentation_accuracy" not in meta and "table_a3_1_vs_truth" not in meta  # no ground truth here
    assert meta["table_a3_1"]["data_source"] == "user"


def test_notebooks_04_and_05_take_a_trajectory_table_written_by_hand(tmp_path):
    folder = tmp_path / "optical"
    folder.mkdir()
    chosen = ["P01", "P02", "H01", "H02"]  # the smallest cohort notebook 05 accepts: two subjects per group
    trajectory_table(trials_per_target=2, subjects=chosen).to_csv(folder / "angles.csv", index=False)
    SUBJECTS[SUBJECTS["subject_id"].isin(chosen)].to_csv(folder / "subjects.csv", index=False)
    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--only", "04", "05", "-p", f"trajectories={folder / 'angles.csv'}",
                 "--out", str(out)]) == 0
    assert_user_run(out, f"the user's own trajectory table {folder / 'angles.csv'}", ["04", "05"])
    scores = pd.read_csv(out / "data" / "ch3_kld_scores.csv")
    assert set(scores["subject"]) == set(chosen) and set(scores["joint"]) == {"EE", "SA", "SE"}
    assert not (out / "data" / "synthetic_cohort").exists()
