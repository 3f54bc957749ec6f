"""Tests of G4 file names, renaming plans and the recording loader, with deliberately broken files and names."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from g4_files import reach_frame, write
from stgmm_lib.stroke.recordings import (
    G4Name,
    InvalidG4Name,
    RecordingError,
    apply_rename_plan,
    faulty_fraction,
    load_recording,
    parse_g4_name,
    plan_renames,
    read_text_table,
)

# ------------------------------------------------------------------------------------------------------------- names


def test_parse_valid_name_with_extension_and_folder():
    name = parse_g4_name("/data/recordings/g4_ILDAkS2T37POST.xlsx")
    assert name == G4Name("IL", "DAk", 2, 37, "POST")
    assert name.stem == "g4_ILDAkS2T37POST"
    assert parse_g4_name("g4_INMRsS1T1FU") == G4Name("IN", "MRs", 1, 1, "FU")


@pytest.mark.parametrize(
    ("name", "fragment"),
    [
        ("G4_ILDAkS1T7PRE", "must start with 'g4_'"),
        ("g4ILDAkS1T7PRE", "must start with 'g4_'"),
        ("g4_UKDAkS1T7PRE", "country code 'UK'"),
        ("g4_ILDAKS1T7PRE", "initials 'DAK'"),
        ("g4_ILDAS1T7PRE", "found 4 characters 'ILDA'"),
        ("g4_ILDAk_S1T7PRE", "found 6 characters"),
        ("g4_ILDAkS1T07PRE", "trial number '07'"),
        ("g4_ILDAkT7PRE", "no set number"),
        ("g4_ILDAkS1PRE", "no trial number"),
        ("g4_ILDAkS1T7PER", "session type 'PER' is not one of PRE, POST, FU"),
        ("g4_ILDAkS1T7pre", "session type 'pre'"),
        ("g4_ILDAkS1T7", "session type must follow"),
    ],
)
def test_parse_invalid_names_say_what_is_wrong(name, fragment):
    with pytest.raises(InvalidG4Name, match="file name") as info:
        parse_g4_name(name + ".csv")
    assert fragment in str(info.value)
    assert name in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.fixture()
def subjects():
    return pd.DataFrame(
        {
            "subject_id": ["S01", "S02", "S03", "S04", "S05"],
            "country": ["IL", "IL", "CA", "IN", "IN"],
            "initials": ["DAk", "RSb", "DAk", "MRs", "MRt"],
        }
    )


@pytest.fixture()
def trials(subjects):
    rows = []
    for sid, country, initials in subjects.itertuples(index=False):
        for set_no in (1, 2):
            for trial in range(1, 4):
                rows.append(
                    {
                        "file": G4Name(country, initials, set_no, trial, "PRE").stem,
                        "subject_id": sid,
                        "session": "PRE",
                        "set": set_no,
                        "trial": trial,
                    }
                )
    return pd.DataFrame(rows)


def test_plan_renames_repairs_and_lists_the_rest(subjects, trials):
    names = [
        "g4_ILDAkS1T1PRE.csv",  # ok
        "G4-ILDAK-S1T2-pre.csv",  # separators and case
        "g4_ILDAk_S1_T3_PRE.CSV",  # separators, extension case
        "g4_ILRSvS1T1PRE.csv",  # wrong initials (one substitution)
        "g4_ILRbSS1T2PRE.csv",  # wrong initials (two letters swapped)
        "g4_CADAkS2T1POST.xlsx",  # wrong (but valid) session type
        "g4_CADAkS2T2PER.csv",  # invalid session type
        "g4_INMRrS1T1PRE.csv",  # initials one typo from two subjects: ambiguous
        "g4_ILXYzS1T1PRE.csv",  # initials of nobody
        "g4_ILDAkS1PRE.csv",  # trial number missing
        "g4_ILDAkS2T9PRE.csv",  # not a trial of trials.csv
        "g4_ILDAkS2T3PRE.csv",  # ok ...
        "g4_ILDAkS2T3PER.csv",  # ... so this one's repair collides
    ]
    plan = plan_renames(names, subjects, trials=trials).set_index("old")
    assert list(plan.columns) == ["new", "status", "reason"]
    expected_new = {
        "g4_ILDAkS1T1PRE.csv": ("ok", "g4_ILDAkS1T1PRE.csv"),
        "G4-ILDAK-S1T2-pre.csv": ("repaired", "g4_ILDAkS1T2PRE.csv"),
        "g4_ILDAk_S1_T3_PRE.CSV": ("repaired", "g4_ILDAkS1T3PRE.csv"),
        "g4_ILRSvS1T1PRE.csv": ("repaired", "g4_ILRSbS1T1PRE.csv"),
        "g4_ILRbSS1T2PRE.csv": ("repaired", "g4_ILRSbS1T2PRE.csv"),
        "g4_CADAkS2T1POST.xlsx": ("repaired", "g4_CADAkS2T1PRE.xlsx"),
        "g4_CADAkS2T2PER.csv": ("repaired", "g4_CADAkS2T2PRE.csv"),
        "g4_ILDAkS2T3PRE.csv": ("ok", "g4_ILDAkS2T3PRE.csv"),
    }
    for old, (status, new) in expected_new.items():
        assert (plan.loc[old, "status"], plan.loc[old, "new"]) == (status, new), old
    assert "initials 'rsv' -> 'RSb'" in plan.loc["g4_ILRSvS1T1PRE.csv", "reason"]
    assert "session 'POST' -> 'PRE'" in plan.loc["g4_CADAkS2T1POST.xlsx", "reason"]
    unrepairable = plan[plan["status"] == "unrepairable"]
    assert set(unrepairable.index) == {
        "g4_INMRrS1T1PRE.csv",
        "g4_ILXYzS1T1PRE.csv",
        "g4_ILDAkS1PRE.csv",
        "g4_ILDAkS2T9PRE.csv",
        "g4_ILDAkS2T3PER.csv",
    }
    assert (unrepairable["new"] == "").all()
    assert "candidates: MRs, MRt" in plan.loc["g4_INMRrS1T1PRE.csv", "reason"]
    assert "no trial number" in plan.loc["g4_ILDAkS1PRE.csv", "reason"]
    assert "not a file listed in trials.csv" in plan.loc["g4_ILDAkS2T9PRE.csv", "reason"]
    assert "also claimed by g4_ILDAkS2T3PRE.csv" in plan.loc["g4_ILDAkS2T3PER.csv", "reason"]


def test_plan_renames_without_trials_uses_subjects_only(subjects):
    plan = plan_renames(["g4_ILDAkS1T1PRR.csv", "g4_ILDAkS1T1POST.csv"], subjects).set_index("old")
    assert plan.loc["g4_ILDAkS1T1PRR.csv", "new"] == "g4_ILDAkS1T1PRE.csv"
    assert plan.loc["g4_ILDAkS1T1POST.csv", "status"] == "ok"


def test_plan_renames_rejects_bad_subject_tables(subjects):
    with pytest.raises(ValueError, match="lacks the column"):
        plan_renames(["g4_ILDAkS1T1PRE.csv"], subjects.drop(columns="initials"))
    bad = subjects.assign(initials=["DAK", "RSb", "DAk", "MRs", "MRt"])
    with pytest.raises(ValueError, match="initials of S01"):
        plan_renames(["g4_ILDAkS1T1PRE.csv"], bad)


def test_read_text_table_keeps_text_and_names_the_file(tmp_path):
    path = tmp_path / "subjects.csv"
    path.write_text("subject_id,mas_biceps,initials\nS01,1+,\nS02,0,RSb\n")
    table = read_text_table(path, "subjects", ("subject_id", "mas_biceps"))
    assert table["mas_biceps"].tolist() == ["1+", "0"] and table["initials"].tolist() == ["", "RSb"]
    with pytest.raises(ValueError, match=r"subjects.csv: missing column\(s\) country"):
        read_text_table(path, "subjects", ("subject_id", "country"))
    with pytest.raises(ValueError, match=r"absent.csv: missing trials table.*; see the docs"):
        read_text_table(tmp_path / "absent.csv", "trials", ("file",), missing_hint="; see the docs")
    with pytest.raises(ValueError, match=r"subjects table lacks the column\(s\) country"):
        read_text_table(table, "subjects", ("country",))


@pytest.mark.parametrize("mode", ["copy", "link"])
def test_apply_rename_plan_never_touches_originals(tmp_path, subjects, trials, mode):
    src = tmp_path / "recordings"
    frame = reach_frame(60)
    for name in ("g4_ILDAkS1T1PRE.csv", "G4-ILDAK-S1T2-pre.csv", "g4_ILXYzS1T1PRE.csv"):
        write(frame, src / name)
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    plan = plan_renames(sorted(before), subjects, trials=trials)
    written = apply_rename_plan(plan, src, tmp_path / "renamed", mode=mode)
    assert sorted(p.name for p in written) == ["g4_ILDAkS1T1PRE.csv", "g4_ILDAkS1T2PRE.csv"]
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before
    assert (tmp_path / "renamed" / "g4_ILDAkS1T2PRE.csv").read_bytes() == before["G4-ILDAK-S1T2-pre.csv"]
    assert (tmp_path / "renamed" / "g4_ILDAkS1T2PRE.csv").is_symlink() == (mode == "link")
    with pytest.raises(ValueError, match="never renamed in place"):
        apply_rename_plan(plan, src, src)
    with pytest.raises(ValueError, match="mode"):
        apply_rename_plan(plan, src, tmp_path / "x", mode="move")


# ------------------------------------------------------------------------------------------------------------- loading


@pytest.mark.parametrize("suffix", [".csv", ".xlsx"])
def test_load_recording_shapes_units_and_dropped_samples(tmp_path, suffix):
    frame = reach_frame(240)
    sensor_cols = frame.columns[1:]
    frame.loc[[10, 11, 12], sensor_cols] = 0.0  # dropped, time kept
    frame.loc[[50], frame.columns] = 0.0  # dropped, time written as 0 as well
    path = write(frame, tmp_path / f"g4_ILDAkS1T1PRE{suffix}")
    rec = load_recording(path)
    assert rec.path == path
    assert rec.time.shape == (240,)
    assert rec.positions.shape == rec.orientations.shape == (240, 5, 3)
    assert rec.sampling_rate_hz == pytest.approx(120.0)
    np.testing.assert_allclose(rec.time, np.arange(240) / 120.0, atol=1e-9)
    np.testing.assert_allclose(rec.positions[100, 1], frame.loc[100, ["M2_x", "M2_y", "M2_z"]].to_numpy(float))
    np.testing.assert_allclose(
        rec.orientations[100, 4], frame.loc[100, ["M5_azimuth", "M5_elevation", "M5_roll"]].to_numpy(float)
    )
    assert np.flatnonzero(rec.dropped).tolist() == [10, 11, 12, 50]
    assert faulty_fraction(rec) == pytest.approx(4 / 240)
    with pytest.raises(AttributeError):
        rec.time = None  # frozen


def _broken(tmp_path, kind):
    frame = reach_frame(240)
    path = tmp_path / "recordings" / "g4_ILDAkS1T1PRE.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "truncated":
        text = frame.to_csv(index=False)
        path.write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])
    elif kind == "missing column":
        frame.drop(columns=["M3_elevation"]).to_csv(path, index=False)
    elif kind == "all zeros":
        frame.iloc[:, 1:] = 0.0
        frame.to_csv(path, index=False)
    elif kind == "units time":
        frame.rename(columns={"time_s": "time_ms"}).assign(time_ms=frame["time_s"] * 1000).to_csv(path, index=False)
    elif kind == "units position":
        frame.rename(columns={"M2_x": "M2_x_mm"}).to_csv(path, index=False)
    elif kind == "units bracket":
        frame.rename(columns={"M4_roll": "M4_roll [rad]"}).to_csv(path, index=False)
    elif kind == "non-numeric":
        frame = frame.astype(object)
        frame.loc[77, "M4_y"] = "12,5"
        frame.to_csv(path, index=False)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "header only":
        frame.iloc[:0].to_csv(path, index=False)
    elif kind == "wrong rate":
        frame.assign(time_s=np.arange(len(frame)) / 100.0).to_csv(path, index=False)
    elif kind == "time backwards":
        frame.loc[100, "time_s"] = 0.5
        frame.to_csv(path, index=False)
    elif kind == "extension":
        path = path.with_suffix(".txt")
        frame.to_csv(path, index=False)
    return path


@pytest.mark.parametrize(
    ("kind", "fragment"),
    [
        ("truncated", "missing value in column 'M"),
        ("missing column", "missing column(s) M3_elevation"),
        ("all zeros", "all 240 samples are zero"),
        ("units time", "column 'time_ms' has the wrong unit or name: expected 'time_s' in s"),
        ("units position", "column 'M2_x_mm' has the wrong unit or name: expected 'M2_x' in cm"),
        ("units bracket", "column 'M4_roll [rad]' has the wrong unit or name: expected 'M4_roll' in deg"),
        ("non-numeric", "non-numeric value '12,5' in column 'M4_y' at line 79"),
        ("empty", "file is empty"),
        ("header only", "header only, no samples"),
        ("wrong rate", "sampling rate 100 Hz"),
        ("time backwards", "time_s does not increase at line 102"),
        ("extension", "unsupported extension '.txt'"),
    ],
)
def test_broken_files_raise_recording_error_naming_file_and_problem(tmp_path, kind, fragment):
    path = _broken(tmp_path, kind)
    with pytest.raises(RecordingError) as info:
        load_recording(path)
    message = str(info.value)
    assert str(path) in message
    assert fragment in message
    assert isinstance(info.value, ValueError)


def test_truncated_file_message_suggests_truncation(tmp_path):
    with pytest.raises(RecordingError, match=r"file truncated\?"):
        load_recording(_broken(tmp_path, "truncated"))


def test_broken_xlsx_is_reported(tmp_path):
    path = tmp_path / "g4_ILDAkS1T1PRE.xlsx"
    path.write_bytes(b"this is not a workbook")
    with pytest.raises(RecordingError, match="cannot be read"):
        load_recording(path)


@pytest.mark.parametrize("name, fragment", [
    ("g4_ILDAkS3T1PRE", "set number 3 is outside 1..2"),
    ("g4_ILDAkS1T41PRE", "trial number 41 is outside 1..40"),
    ("g4_ILDAkS2T99POST", "trial number 99 is outside 1..40"),
])
def test_set_and_trial_numbers_follow_the_protocol(name, fragment):
    with pytest.raises(InvalidG4Name, match=fragment):
        parse_g4_name(name)
    assert parse_g4_name("g4_ILDAkS2T40PRE").trial == 40


def test_a_stray_file_of_a_country_without_subjects_is_listed_not_fatal(subjects, trials):
    no_canada = subjects[subjects["country"] != "CA"]
    plan = plan_renames(["g4_CAZZzS1T1PRE.csv", "g4_ILZZzS1T1PRE.csv"], no_canada,
                        trials=trials[trials["subject_id"].isin(no_canada["subject_id"])])
    assert (plan["status"] == "unrepairable").all()
    assert "no subject of subjects.csv was recorded in CA" in plan.loc[0, "reason"]


@pytest.mark.parametrize("content, fragment", [
    (b"subject_id;group\nS01;stroke\n", r"columns are separated by semicolons \(;\), not commas: a spreadsheet export "
                                        r"with a decimal comma\?"),
    (b"subject_id\tgroup\nS01\tstroke\n", r"columns are separated by tabs"),
    (b"subject_id,group\nS\xf601,stroke\n", r"not UTF-8 text: byte 0xf6 at line 2, column 2; save the file as UTF-8"),
    (b"", r"the subjects table is empty"),
])
def test_table_export_problems_are_named(tmp_path, content, fragment):
    path = tmp_path / "subjects.csv"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=rf"{path}: {fragment}"):
        read_text_table(path, "subjects", ("subject_id", "group"))


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "subjects.csv"
    path.write_bytes(b"\xef\xbb\xbfsubject_id,group\nS01,stroke\n")
    assert list(read_text_table(path, "subjects", ("subject_id",)).columns) == ["subject_id", "group"]


def test_decimal_comma_recording_says_which_separator_was_seen(tmp_path):
    path = tmp_path / "g4_ILDAkS1T1PRE.csv"
    reach_frame(240).to_csv(path, index=False, sep=";", decimal=",")
    with pytest.raises(RecordingError, match=r"columns are separated by semicolons"):
        load_recording(path)
