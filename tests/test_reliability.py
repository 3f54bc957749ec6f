"""Bad data never gives a silent wrong answer: a corpus of every kind of bad input through the batch and its cache.

Each case of the corpus (``g4_files.bad_input_corpus``) must be skipped at its stage with its reason in
``ch3_skipped.csv``, a broken table must stop the batch with an error naming the file and the fix, the raw files must
be unchanged (SHA-256 before and after), a rerun into the same output folder must reflect every edit of the dataset,
and a run killed while writing must leave nothing a later run accepts.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from g4_files import bad_input_corpus, good_reach, write
from stgmm_lib.workflow import BATCH_FILES, BATCH_MANIFEST, load_or_process

ROOT = Path(__file__).resolve().parents[1]


def sha256_tree(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def skipped_table(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "data" / "ch3_skipped.csv", keep_default_na=False).set_index("file")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "lab"
    expected = bad_input_corpus(root)
    return root, expected


def test_every_bad_input_is_skipped_at_its_stage_with_its_reason(corpus, tmp_path):
    root, expected = corpus
    before = sha256_tree(root)
    result = load_or_process(root, tmp_path, progress=False)
    assert sha256_tree(root) == before  # raw data untouched
    skipped = skipped_table(tmp_path)
    for name, (stage, reason) in expected.items():
        assert name in skipped.index, f"{name} was not skipped"
        assert skipped.loc[name, "stage"] == stage, (name, skipped.loc[name, "reason"])
        assert reason in skipped.loc[name, "reason"], (name, skipped.loc[name, "reason"])
    assert len(skipped) == len(expected)
    analysed = set(result.measures["file"])
    assert analysed == ({f"g4_ILDAkS1T{t}PRE" for t in (1, 2, 4, 8)}
                        | {f"g4_CARSbS1T{t}PRE" for t in range(2, 17) if t != 8})
    status = pd.read_csv(tmp_path / "data" / "ch3_trial_status.csv").set_index("file")["status"]
    assert status["g4_ILDAkS1T9PRE"] == "plausibility" and status["g4_ILDAkS1T16PRE"] == "missing"


def test_a_spike_or_a_stuck_sensor_would_have_given_a_wrong_answer(corpus):
    """Why the plausibility rules exist: with them switched off, the corrupted files give wrong numbers silently."""
    from stgmm_lib.stroke import PlausibilityLimits, process_dataset

    root, _ = corpus
    off = PlausibilityLimits(constant_cm=-1.0, constant_deg=-1.0, max_speed_cm_s=np.inf, max_turn_deg_s=np.inf,
                             max_range_cm=np.inf, min_range_cm=-1.0)
    unchecked = process_dataset(root, progress=False, limits=off).measures.set_index("file")
    clean = unchecked.loc[[f"g4_ILDAkS1T{t}PRE" for t in (1, 2, 4, 8)]]
    assert clean["movement_time_s"].min() > 0.6
    assert unchecked.loc["g4_ILDAkS1T9PRE", "movement_time_s"] < 0.1  # the one-sample spike became the peak speed
    for trial, angle in ((11, "final_EE_deg"), (12, "final_SA_deg")):  # stuck M3 / stuck M5
        assert abs(unchecked.loc[f"g4_ILDAkS1T{trial}PRE", angle] - clean[angle].median()) > 25


@pytest.mark.parametrize(
    "table, corrupt, message",
    [
        ("subjects.csv", lambda t: t.replace(b"DAk", b"D\xe9k"), r"subjects.csv: not UTF-8 text: byte 0xe9 at line 2, column \d+"),
        ("subjects.csv", lambda t: t.replace(b",", b";"), r"subjects.csv: columns are separated by semicolons \(;\)"),
        ("subjects.csv", lambda t: b"", r"subjects.csv: the subjects table is empty"),
        ("subjects.csv", lambda t: t.replace(b"control", b"healthy"), r"subjects.csv: group 'healthy' at line 3"),
        ("subjects.csv", lambda t: t + t.splitlines(keepends=True)[1], r"subjects.csv: subject 'S01' listed more than once"),
        ("trials.csv", lambda t: t.replace(b"C01,PRE", b"C99,PRE", 1), r"trials.csv: subject\(s\) C99 not in subjects.csv"),
        ("trials.csv", lambda t: t + t.splitlines(keepends=True)[1], r"trials.csv: file 'g4_ILDAkS1T1PRE' listed more than once"),
        ("trials.csv", lambda t: t.replace(b"target", b"goal", 1), r"trials.csv: missing column\(s\) target"),
    ],
    ids=["non-utf8", "semicolons", "empty", "unknown-group", "duplicate-subject", "unknown-subject",
         "duplicate-trial", "missing-column"],
)
def test_a_broken_table_stops_the_batch_with_the_file_and_the_fix(corpus, tmp_path, table, corrupt, message):
    root, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    (lab / table).write_bytes(corrupt((lab / table).read_bytes()))
    with pytest.raises(ValueError, match=message):
        load_or_process(lab, tmp_path / "out", progress=False)


def test_no_trial_analysed_is_a_clear_error_after_the_skip_report_is_written(tmp_path):
    from g4_files import _corpus_tables

    lab = tmp_path / "lab"
    _corpus_tables(lab)
    (lab / "recordings").mkdir()
    (lab / "recordings" / "g4_ILDAkS1T1PRE.csv").write_bytes(b"")
    with pytest.raises(ValueError, match=r"no trial of .*lab was analysed: 32 files or trials skipped \(missing 30, "
                                         r"excluded 1, load 1\); the reason of each is in .*ch3_skipped.csv"):
        load_or_process(lab, tmp_path / "out", progress=False)
    assert (tmp_path / "out" / "data" / "ch3_skipped.csv").is_file()


def test_a_rerun_into_the_same_output_reflects_every_edit(corpus, tmp_path):
    root, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    out = tmp_path / "out"
    first = load_or_process(lab, out, progress=False)
    assert "g4_ILDAkS1T1PRE" in set(first.measures["file"])
    rec = lab / "recordings"
    # an edit keeping size and time stamps is not what editors do; these are the edits a lab makes
    shifted = good_reach(1)
    shifted["time_s"] += 0.5  # same movement, another recording: analysed, with other frames
    write(shifted.iloc[40:].reset_index(drop=True).assign(time_s=lambda f: np.arange(len(f)) / 120.0),
          rec / "g4_ILDAkS1T1PRE.csv")
    (rec / "g4_ILDAkS1T2PRE.csv").unlink()  # deleted
    (rec / "g4_CARSbS1T2PRE.csv").write_bytes(b"")  # emptied
    write(good_reach(14), rec / "g4_ILDAkS1T14PRE.csv")  # the empty file fixed
    trials = pd.read_csv(lab / "trials.csv", keep_default_na=False)
    trials.loc[trials["file"] == "g4_CARSbS1T3PRE", ["experimenter_excluded", "reason"]] = [True, "target misplaced"]
    trials.to_csv(lab / "trials.csv", index=False)
    before = sha256_tree(lab)
    again = load_or_process(lab, out, progress=False)
    assert sha256_tree(lab) == before
    skipped = skipped_table(out)
    assert skipped.loc["g4_ILDAkS1T2PRE", "stage"] == "missing"
    assert skipped.loc["g4_CARSbS1T2PRE.csv", "stage"] == "load" and "empty" in skipped.loc["g4_CARSbS1T2PRE.csv", "reason"]
    assert skipped.loc["g4_CARSbS1T3PRE.csv", "stage"] == "excluded"
    analysed = set(again.measures["file"])
    assert "g4_ILDAkS1T14PRE" in analysed and "g4_ILDAkS1T2PRE" not in analysed
    onset = lambda r: r.measures.set_index("file").loc["g4_ILDAkS1T1PRE", "onset_frame"]  # noqa: E731
    assert onset(again) == onset(first) - 40
    clean = load_or_process(lab, tmp_path / "clean", progress=False)
    pd.testing.assert_frame_equal(again.measures, clean.measures)
    pd.testing.assert_frame_equal(again.skipped.reset_index(drop=True), clean.skipped.reset_index(drop=True))


def test_unchanged_inputs_reuse_the_outputs_and_an_edited_output_is_recomputed(corpus, tmp_path):
    root, _ = corpus
    out = tmp_path / "out"
    load_or_process(root, out, progress=False)
    measures = out / "data" / BATCH_FILES["measures"]
    stamp = measures.stat().st_mtime_ns
    load_or_process(root, out, progress=False)
    assert measures.stat().st_mtime_ns == stamp
    measures.write_text(measures.read_text().replace("g4_ILDAkS1T1PRE", "g4_ILDAkS1T1PRE_edited"))
    again = load_or_process(root, out, progress=False)
    assert "g4_ILDAkS1T1PRE" in set(again.measures["file"])


KILL_SCRIPT = textwrap.dedent("""
    import os, signal, sys
    import pandas as pd
    from stgmm_lib.workflow import load_or_process

    original = pd.DataFrame.to_csv
    calls = []

    def to_csv_then_die(self, path, *args, **kwargs):
        calls.append(path)
        original(self, path, *args, **kwargs)
        if len(calls) == 3:  # the third output: cut it in half and die before the rename
            data = open(path, "rb").read()
            open(path, "wb").write(data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)

    pd.DataFrame.to_csv = to_csv_then_die
    load_or_process(sys.argv[1], sys.argv[2], progress=False)
""")


def test_a_run_killed_while_writing_leaves_nothing_a_later_run_accepts(corpus, tmp_path):
    root, _ = corpus
    lab, out = tmp_path / "lab", tmp_path / "out"
    shutil.copytree(root, lab)
    load_or_process(lab, out, progress=False)  # a complete earlier run
    (lab / "recordings" / "g4_ILDAkS1T2PRE.csv").unlink()  # the data change, then a run is killed mid-write
    killed = subprocess.run([sys.executable, "-c", KILL_SCRIPT, str(lab), str(out)], cwd=ROOT, capture_output=True)
    assert killed.returncode == -9
    assert not (out / "data" / BATCH_MANIFEST).exists()  # the old set was invalidated before the first write
    assert list((out / "data").glob(".*.tmp*")), "the killed run should have left its half-written temporary file"
    again = load_or_process(lab, out, progress=False)
    clean = load_or_process(lab, tmp_path / "clean", progress=False)
    for name in BATCH_FILES.values():
        assert (out / "data" / name).read_bytes() == (tmp_path / "clean" / "data" / name).read_bytes() or \
            name.endswith(".gz"), name
    pd.testing.assert_frame_equal(again.segments, clean.segments)
    assert "g4_ILDAkS1T2PRE" not in set(again.measures["file"])
    assert not list((out / "data").glob(".*.tmp*"))  # the dead run's temporary file is cleaned up
