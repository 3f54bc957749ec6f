"""Bad data never gives a silent wrong answer: a corpus of every kind of bad input through the batch and its cache.

Each recording case of the corpus (``g4_files.bad_input_corpus``) must be skipped at its stage with its reason in
``ch3_skipped.csv``, or, for an input the kit reads correctly, give the measures of its clean twin (the same trial
written as a well-formed file); every clean trial beside them must give the measures of a clean run. A broken
table must stop the batch with an error naming the file, the line and the fix; the raw files must be unchanged
(SHA-256 before and after); a rerun into the same output folder must reflect every edit of the dataset, also one
that keeps the size and restores the time stamp; a run killed while writing must leave nothing a later run accepts.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from g4_files import CORPUS_SUBJECTS, bad_input_corpus, clean_twin, good_reach, write
from stgmm_lib.workflow import BATCH_FILES, BATCH_MANIFEST, load_ch3_tables, load_or_process

ROOT = Path(__file__).resolve().parents[1]

with tempfile.TemporaryDirectory() as _scratch:  # the case names, for the test ids
    CASES, _ = bad_input_corpus(Path(_scratch) / "lab")
SKIPPED = {name: case for name, case in CASES.items() if case.stage != "analysed"}
HANDLED = {name: case for name, case in CASES.items() if case.stage == "analysed"}


def sha256_tree(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def skipped_table(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "data" / "ch3_skipped.csv", keep_default_na=False).set_index("file")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus") / "lab"
    cases, twins = bad_input_corpus(root)
    return root, cases, twins


@pytest.fixture(scope="module")
def corpus_run(corpus, tmp_path_factory):
    root, _, _ = corpus
    out = tmp_path_factory.mktemp("corpus_out")
    before = sha256_tree(root)
    result = load_or_process(root, out, progress=False)
    return result, out, before == sha256_tree(root)


@pytest.fixture(scope="module")
def clean_run(corpus, tmp_path_factory):
    _, _, twins = corpus
    clean = tmp_path_factory.mktemp("clean") / "lab"
    clean_twin(clean, twins)
    return load_or_process(clean, tmp_path_factory.mktemp("clean_out"), progress=False)


def test_the_corpus_holds_every_kind_of_bad_input():
    stages = {case.stage for case in CASES.values()}
    assert stages == {"name", "missing", "excluded", "load", "damaged", "plausibility", "segmentation", "analysed"}
    assert len(CASES) >= 60


@pytest.mark.parametrize("name", sorted(SKIPPED), ids=[f"{n}: {SKIPPED[n].kind}" for n in sorted(SKIPPED)])
def test_every_bad_recording_is_skipped_at_its_stage_with_its_reason(corpus_run, name):
    _, out, unchanged = corpus_run
    assert unchanged  # raw data untouched
    skipped = skipped_table(out)
    case = SKIPPED[name]
    assert name in skipped.index, f"{name} ({case.kind}) was not skipped"
    assert skipped.loc[name, "stage"] == case.stage, (name, skipped.loc[name, "reason"])
    assert case.reason in skipped.loc[name, "reason"], (name, skipped.loc[name, "reason"])
    if case.stage in ("load", "plausibility"):
        assert f"recordings/{name}: " in skipped.loc[name, "reason"]  # the file is named


def test_nothing_else_is_skipped_and_every_other_trial_is_analysed(corpus_run, corpus):
    result, out, _ = corpus_run
    _, _, twins = corpus
    assert set(skipped_table(out).index) == set(SKIPPED)
    assert set(result.measures["file"]) == set(twins) - {Path(name).stem for name in SKIPPED}
    assert set(HANDLED) <= set(result.measures["file"])
    status = pd.read_csv(out / "data" / "ch3_trial_status.csv").set_index("file")["status"]
    assert status["g4_ILDAkS1T9PRE"] == "plausibility" and status["g4_ILDAkS1T16PRE"] == "missing"


@pytest.mark.parametrize("stem", sorted(HANDLED), ids=[f"{s}: {HANDLED[s].kind}" for s in sorted(HANDLED)])
def test_an_input_the_kit_reads_gives_the_measures_of_its_clean_twin(corpus_run, clean_run, stem):
    result, _, _ = corpus_run
    got = result.measures.set_index("file").loc[stem]
    want = clean_run.measures.set_index("file").loc[stem]
    rounded_time = stem == "g4_CARSbS1T28PRE"  # time stamps rounded to 4 decimals: frames equal, times within 1e-4
    for column in ("onset_frame", "split_frame", "offset_frame", "subject", "target", "trial"):
        assert got[column] == want[column], (stem, column)
    for column in ("movement_time_s", "trunk_displacement_cm", "final_EE_deg", "final_SA_deg", "final_SE_deg",
                   "faulty_fraction"):
        assert got[column] == pytest.approx(want[column], rel=1e-6, abs=1e-4 if rounded_time else 1e-9), (stem, column)


def test_the_clean_trials_beside_the_bad_ones_give_a_clean_runs_tables(corpus_run, clean_run):
    result, _, _ = corpus_run
    clean = set(result.measures["file"]) - set(HANDLED)
    pick = lambda m: m[m["file"].isin(clean)].reset_index(drop=True)  # noqa: E731
    pd.testing.assert_frame_equal(pick(result.measures), pick(clean_run.measures))
    keys = result.measures.loc[result.measures["file"].isin(clean), ["subject", "trial"]]
    select = lambda t: t.merge(keys, on=["subject", "trial"])  # noqa: E731
    pd.testing.assert_frame_equal(select(result.segments), select(clean_run.segments))


def test_the_plausibility_rules_prevent_silently_wrong_answers(corpus, clean_run):
    """Why the rules exist: with them switched off, the corrupted files give wrong numbers without a word."""
    from stgmm_lib.stroke import PlausibilityLimits, process_dataset

    root, _, _ = corpus
    off = PlausibilityLimits(constant_cm=-1.0, constant_deg=-1.0, stuck_s=np.inf, max_speed_cm_s=np.inf,
                             max_turn_deg_s=np.inf, max_range_cm=np.inf, min_range_cm=-1.0, max_radians=-1.0,
                             segment_cm=((-np.inf, np.inf),) * 3, max_impossible_fraction=1.0)
    unchecked = process_dataset(root, progress=False, limits=off).measures.set_index("file")
    clean = clean_run.measures.set_index("file")
    wrong = lambda trial, col: abs(unchecked.loc[f"g4_ILDAkS1T{trial}PRE", col]  # noqa: E731
                                   - clean.loc[f"g4_ILDAkS1T{trial}PRE", col])
    assert clean["movement_time_s"].min() > 0.6
    assert unchecked.loc["g4_ILDAkS1T9PRE", "movement_time_s"] < 0.1  # the one-sample spike became the peak speed
    assert wrong(11, "final_EE_deg") > 25 and wrong(12, "final_SE_deg") > 25  # stuck M3 / stuck M5, whole file
    assert wrong(17, "final_SE_deg") > 10  # M3 stuck from 30 % of the file on: the shoulder stops flexing
    assert wrong(19, "final_EE_deg") > 100  # radians: a 150-deg elbow becomes a few degrees
    assert wrong(20, "final_SE_deg") > 90  # M2 and M3 swapped: the shoulder flexes behind the back


@pytest.mark.parametrize(
    "table, corrupt, message",
    [
        ("subjects.csv", lambda t: t.replace(b"DAk", b"D\xe9k"), r"subjects.csv: not UTF-8 text: byte 0xe9 at line 2, column \d+"),
        ("subjects.csv", lambda t: t.replace(b",", b";"), r"subjects.csv: columns are separated by semicolons \(;\)"),
        ("subjects.csv", lambda t: b"", r"subjects.csv: the subjects table is empty"),
        ("subjects.csv", lambda t: t.replace(b"control", b"healthy"), r"subjects.csv: group 'healthy' at line 3"),
        ("subjects.csv", lambda t: t + t.splitlines(keepends=True)[1], r"subjects.csv: subject 'S01' listed more than once"),
        ("subjects.csv", lambda t: t.replace(b",CA,", b",US,"),
         r"subjects.csv: country 'US' at line 3 is not one of the recording centres CA, IL, IN"),
        ("subjects.csv", lambda t: t.replace(b"DAk", b"dak"), r"subjects.csv: initials 'dak' at line 2 must be two capital"),
        ("subjects.csv", lambda t: t + t.splitlines(keepends=True)[1].replace(b"S01", b"S02"),
         r"subjects.csv: subjects S01 \(line 2\), S02 \(line 4\) share country IL and initials 'DAk'"),
        ("subjects.csv", lambda t: t.replace(b"\nS01,", b"\n ,", 1), r"subjects.csv: empty subject_id at line 2"),
        ("trials.csv", lambda t: t.replace(b"C01,PRE", b"C99,PRE", 1), r"trials.csv: subject\(s\) C99 not in subjects.csv"),
        ("trials.csv", lambda t: t + t.splitlines(keepends=True)[1], r"trials.csv: file 'g4_ILDAkS1T1PRE' listed more than once"),
        ("trials.csv", lambda t: t.replace(b"target", b"goal", 1), r"trials.csv: missing column\(s\) target"),
        ("trials.csv", lambda t: t.replace(b",False,\n", b",X,\n", 1),
         r"trials.csv: experimenter_excluded 'X' at line 2 is neither true \(true, 1, yes, y, t\) nor false"),
        ("trials.csv", lambda t: t.replace(b",true,", b",excluded,", 1), r"experimenter_excluded 'excluded' at line 4 is neither"),
        ("trials.csv", lambda t: t.replace(b",true,did", b",,did", 1),
         r"trials.csv: experimenter_excluded is empty at line 4 but a reason is given \('did not wait"),
        ("trials.csv", lambda t: t.replace(b",FCL,", b",fcl,", 1),
         r"trials.csv: target 'fcl' at line 4 is not one of NC, FC, FCL, FIL \(did you mean 'FCL'\?\)"),
        ("trials.csv", lambda t: t.replace(b",NC,", b",NEAR,", 1), r"trials.csv: target 'NEAR' at line 2 is not one of"),
        ("trials.csv", lambda t: t.replace(b",PRE,", b",pre,", 1), r"trials.csv: session 'pre' at line 2 is not one of PRE, "
                                                                   r"POST, FU \(did you mean 'PRE'\?\)"),
        ("trials.csv", lambda t: t.replace(b",PRE,1,1,", b",PRE,3,1,", 1), r"trials.csv: set 3 at line 2 is outside 1..2"),
        ("trials.csv", lambda t: t.replace(b",PRE,1,1,", b",PRE,1,41,", 1), r"trials.csv: trial 41 at line 2 is outside 1..40"),
        ("trials.csv", lambda t: t.replace(b",PRE,1,1,", b",PRE,1,1.5,", 1),
         r"trials.csv: column 'trial' has non-integer values, e.g. '1.5' at line 2"),
        ("trials.csv", lambda t: t.replace(b"g4_CARSbS1T5PRE,C01", b"g4_CARSbS1T5PRE,S01", 1),
         r"trials.csv: line 46: file 'g4_CARSbS1T5PRE' is listed under subject S01 \(stroke, IL DAk\), but its name is "
         r"of CA RSb, subject C01 \(control\)"),
        ("trials.csv", lambda t: t.replace(b"g4_ILDAkS1T2PRE,S01,PRE,1,2,", b"g4_ILDAkS1T2PRE,S01,PRE,1,39,", 1)
         .replace(b"g4_ILDAkS1T39PRE,S01,PRE,1,39,", b"g4_ILDAkS1T39PRE,S01,PRE,1,2,", 1),
         r"trials.csv: line 3: file 'g4_ILDAkS1T2PRE' is trial 2 by its name, but the row says trial 39"),
        ("trials.csv", lambda t: t.replace(b"g4_ILDAkS1T1PRE,", b"recording_1,", 1),
         r"trials.csv: line 2: file name 'recording_1': must start with 'g4_'"),
        ("trials.csv", lambda t: None, r"trials.csv: missing trials table \(file does not exist\)"),
    ],
    ids=["non-utf8", "semicolons", "empty", "unknown-group", "duplicate-subject", "unknown-country",
         "malformed-initials", "duplicate-initials", "empty-subject-id", "unknown-subject", "duplicate-trial",
         "missing-column", "exclusion-mark-X", "exclusion-mark-word", "exclusion-mark-empty-with-reason",
         "target-lower-case", "unknown-target", "session-lower-case", "set-3", "trial-41", "fractional-trial",
         "file-under-another-subject", "file-name-and-row-disagree", "file-not-a-g4-name", "missing-trials-table"],
)
def test_a_broken_table_stops_the_batch_with_the_file_and_the_fix(corpus, tmp_path, table, corrupt, message):
    root, _, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    changed = corrupt((lab / table).read_bytes())
    if changed is None:
        (lab / table).unlink()
    else:
        (lab / table).write_bytes(changed)
    with pytest.raises(ValueError, match=message):
        load_or_process(lab, tmp_path / "out", progress=False)
    assert not (tmp_path / "out" / "data" / BATCH_MANIFEST).exists()


def test_no_trial_analysed_is_a_clear_error_after_the_skip_report_is_written(tmp_path):
    from g4_files import _corpus_tables

    lab = tmp_path / "lab"
    _corpus_tables(lab)
    (lab / "recordings").mkdir()
    (lab / "recordings" / "g4_ILDAkS1T1PRE.csv").write_bytes(b"")
    with pytest.raises(ValueError, match=r"no trial of .*lab was analysed: 80 files or trials skipped \(missing 74, "
                                         r"excluded 5, load 1\); the reason of each is in .*ch3_skipped.csv"):
        load_or_process(lab, tmp_path / "out", progress=False)
    assert (tmp_path / "out" / "data" / "ch3_skipped.csv").is_file()


def test_a_rerun_into_the_same_output_reflects_every_edit(corpus, tmp_path):
    root, _, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    out = tmp_path / "out"
    first = load_or_process(lab, out, progress=False)
    assert "g4_ILDAkS1T1PRE" in set(first.measures["file"])
    rec = lab / "recordings"
    # the edits a lab makes
    shifted = good_reach(1)
    write(shifted.iloc[40:].reset_index(drop=True).assign(time_s=lambda f: np.arange(len(f)) / 120.0),
          rec / "g4_ILDAkS1T1PRE.csv")  # same movement, another recording: analysed, with other frames
    (rec / "g4_ILDAkS1T2PRE.csv").unlink()  # deleted
    (rec / "g4_CARSbS1T32PRE.csv").write_bytes(b"")  # emptied
    write(good_reach(14), rec / "g4_ILDAkS1T14PRE.csv")  # the empty file fixed
    trials = pd.read_csv(lab / "trials.csv", keep_default_na=False, dtype=str)
    trials.loc[trials["file"] == "g4_CARSbS1T33PRE", ["experimenter_excluded", "reason"]] = ["true", "target misplaced"]
    trials.to_csv(lab / "trials.csv", index=False)
    before = sha256_tree(lab)
    again = load_or_process(lab, out, progress=False)
    assert sha256_tree(lab) == before
    skipped = skipped_table(out)
    assert skipped.loc["g4_ILDAkS1T2PRE", "stage"] == "missing"
    assert skipped.loc["g4_CARSbS1T32PRE.csv", "stage"] == "load" and "empty" in skipped.loc["g4_CARSbS1T32PRE.csv", "reason"]
    assert skipped.loc["g4_CARSbS1T33PRE.csv", "stage"] == "excluded"
    analysed = set(again.measures["file"])
    assert "g4_ILDAkS1T14PRE" in analysed and "g4_ILDAkS1T2PRE" not in analysed
    onset = lambda r: r.measures.set_index("file").loc["g4_ILDAkS1T1PRE", "onset_frame"]  # noqa: E731
    assert onset(again) == onset(first) - 40
    clean = load_or_process(lab, tmp_path / "clean", progress=False)
    pd.testing.assert_frame_equal(again.measures, clean.measures)
    pd.testing.assert_frame_equal(again.skipped.reset_index(drop=True), clean.skipped.reset_index(drop=True))


def test_an_edit_that_keeps_the_size_and_restores_the_time_stamp_is_not_reused(corpus, tmp_path):
    """cp -p and rsync -t keep a file's modification time: the cache used to reuse the old batch for such an edit."""
    root, _, _ = corpus
    lab, out = tmp_path / "lab", tmp_path / "out"
    shutil.copytree(root, lab)
    load_or_process(lab, out, progress=False)
    measures = out / "data" / BATCH_FILES["measures"]
    stamp = measures.stat().st_mtime_ns
    path = lab / "recordings" / "g4_ILDAkS1T1PRE.csv"
    stat = path.stat()
    lines = path.read_text().split("\n")
    for i in range(150, 250):  # the tenths of M2_x in 100 samples of the reach: the same size, another movement
        fields = lines[i].split(",")
        whole, tenths, rest = fields[7].partition(".")[0], fields[7].partition(".")[2][0], fields[7].partition(".")[2][1:]
        fields[7] = f"{whole}.{(int(tenths) + 5) % 10}{rest}"
        lines[i] = ",".join(fields)
    path.write_text("\n".join(lines))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    assert (path.stat().st_size, path.stat().st_mtime_ns) == (stat.st_size, stat.st_mtime_ns)
    again = load_or_process(lab, out, progress=False)
    assert measures.stat().st_mtime_ns != stamp  # recomputed, not reused
    clean = load_or_process(lab, tmp_path / "clean", progress=False)
    pd.testing.assert_frame_equal(again.measures, clean.measures)


def test_an_unreadable_recording_is_skipped_also_by_the_cache_fingerprint(corpus, tmp_path, monkeypatch):
    """One recording the user may not read used to stop the batch with a bare PermissionError from the fingerprint."""
    import stgmm_lib.cache as cache
    import stgmm_lib.stroke.recordings as recordings

    root, _, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    locked = lab / "recordings" / "g4_ILDAkS1T1PRE.csv"
    digest, read = cache.file_digest, Path.read_bytes

    def no_access(path):
        if Path(path) == locked:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(cache, "file_digest", lambda p: no_access(p) or digest(p))
    monkeypatch.setattr(recordings.Path, "read_bytes", lambda self: no_access(self) or read(self))
    result = load_or_process(lab, tmp_path / "out", progress=False)
    skipped = result.skipped.set_index("file")
    assert skipped.loc["g4_ILDAkS1T1PRE.csv", "stage"] == "load"
    assert f"{locked}: cannot be read (PermissionError" in skipped.loc["g4_ILDAkS1T1PRE.csv", "reason"]
    assert "g4_ILDAkS1T4PRE" in set(result.measures["file"])  # the others analysed


@pytest.mark.parametrize("problem", [(errno.EROFS, "Read-only file system"), (errno.ENOSPC, "No space left on device")],
                         ids=["read-only-out-data", "disk-full"])
def test_an_output_folder_that_cannot_be_written_is_named(corpus, tmp_path, monkeypatch, problem):
    import stgmm_lib.cache as cache

    root, _, _ = corpus
    replace = cache.os.replace

    def fail(src, dst):
        if str(dst).endswith(".csv"):
            raise OSError(*problem)
        return replace(src, dst)

    monkeypatch.setattr(cache.os, "replace", fail)
    target = tmp_path / "out" / "data" / BATCH_FILES["measures"]
    with pytest.raises(OSError, match=rf"{target}: cannot write \({problem[1]}\)"):
        load_or_process(root, tmp_path / "out", progress=False)


def test_ids_are_text_through_the_batch_tables_and_the_tables_of_notebook_05(corpus, tmp_path):
    """Numeric ids ('001') lost their zeros when the batch tables were re-read; notebook 05 then failed with "nan is
    not a Modified Ashworth grade"."""
    from stgmm_lib.stroke import subject_target_table

    root, _, _ = corpus
    lab = tmp_path / "lab"
    shutil.copytree(root, lab)
    for table in ("subjects.csv", "trials.csv"):
        text = (lab / table).read_text()
        (lab / table).write_text(text.replace(",S01,", ",001,").replace(",C01,", ",002,").replace("\nS01,", "\n001,")
                                 .replace("\nC01,", "\n002,"))
    load_or_process(lab, tmp_path / "out", progress=False)  # writes the tables
    segments, measures, subjects = load_ch3_tables(lab, tmp_path / "out")  # re-reads them, as notebook 05 does
    assert set(measures["subject"]) == set(segments["subject"]) == {"001", "002"}
    scores = measures.drop_duplicates(["subject", "target"])[["subject", "group", "target"]].assign(joint="EE", kld=0.1)
    table = subject_target_table(scores, measures, subjects)
    stroke = table[table["group"] == "stroke"]
    assert set(stroke["subject"]) == {"001"} and (stroke["mas_biceps"] == CORPUS_SUBJECTS["mas_biceps"][0]).all()


def test_unchanged_inputs_reuse_the_outputs_and_an_edited_output_is_recomputed(corpus, tmp_path):
    root, _, _ = corpus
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
    root, _, _ = corpus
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
    for name in BATCH_FILES.values():  # byte for byte, the gzip file too (no time stamp or file name in its header)
        assert (out / "data" / name).read_bytes() == (tmp_path / "clean" / "data" / name).read_bytes(), name
    pd.testing.assert_frame_equal(again.segments, clean.segments)
    assert "g4_ILDAkS1T2PRE" not in set(again.measures["file"])
    assert not list((out / "data").glob(".*.tmp*"))  # the dead run's temporary file is cleaned up


def test_what_the_plausibility_rules_do_not_catch(tmp_path):
    """The limits stated in reliability.md ("Not yet caught"): a swap within a checked segment pair keeps its
    distance, and a sensor stuck for less than the rule's 0.5 s passes."""
    from g4_files import _sensor, _swap
    from stgmm_lib.stroke import plausibility_problems
    from stgmm_lib.stroke.recordings import load_recording

    frame = good_reach(5)
    rules = lambda f: list(plausibility_problems(load_recording(write(f, tmp_path / "x.csv"))))  # noqa: E731
    assert rules(frame) == []
    assert rules(_swap(frame, 1, 2)) == [] and rules(_swap(frame, 3, 4)) == []  # not caught
    assert "sensor distance" in rules(_swap(frame, 4, 5))  # caught
    short = frame.copy()
    short.loc[150:197, _sensor(frame, 2)] = frame.loc[150, _sensor(frame, 2)].to_numpy()  # 48 samples: 0.4 s
    assert "stuck sensor" not in rules(short)
