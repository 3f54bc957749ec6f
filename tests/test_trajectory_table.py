"""Joint angles of any tracker: a tidy table -> the chapter-3 segments and measures, checked with clear errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.stroke import (
    MEASURE_COLUMNS,
    READINGS,
    SEGMENT_COLUMNS,
    check_cohort,
    prepare_points,
    segments_from_table,
)
from tracker_tables import SUBJECTS, trajectory_table


@pytest.fixture(scope="module")
def table():
    return trajectory_table()


def test_a_table_becomes_the_segments_and_measures_the_models_read(table):
    segments, measures = segments_from_table(table, SUBJECTS)
    assert list(segments.columns) == list(SEGMENT_COLUMNS) and list(measures.columns) == list(MEASURE_COLUMNS)
    assert len(measures) == 6 * 4 * 3 and len(segments) == len(table)
    assert set(segments["group"]) == {"stroke", "control"} and (measures["set"] == 1).all()
    assert (measures["session"] == "PRE").all()
    first = table[(table["subject"] == "H01") & (table["trial"] == 1)]
    row = measures[(measures["subject"] == "H01") & (measures["trial"] == 1)].iloc[0]
    assert row["movement_time_s"] == pytest.approx(first["time_s"].max() - first["time_s"].min())
    assert row["final_EE_deg"] == pytest.approx(first.loc[first["joint"] == "EE", "angle_deg"].iloc[-1])
    assert np.isnan(row["trunk_displacement_cm"])  # optional column absent
    mine = segments[(segments["subject"] == "H01") & (segments["trial"] == 1) & (segments["joint"] == "EE")]
    np.testing.assert_allclose(mine["time_s"], first.loc[first["joint"] == "EE", "time_s"] - first["time_s"].min())
    # the points of a reading: a trial over normalised time and eq. 3.3 on the recording rate of the table (100 Hz)
    points = prepare_points(segments, READINGS["previous"].replace(n_points=50))
    assert len(points) == len(measures) * 3 * 50 and points["value"].between(-1 - 1e-9, 1 + 1e-9).all()
    mean_time = measures.groupby(["subject", "target"])["movement_time_s"].mean()
    last = points[points["t"] == 1.0].set_index(["subject", "target"])["time"]
    np.testing.assert_allclose(last, mean_time.reindex(last.index), rtol=1e-5)
    rate = prepare_points(segments)
    n = rate[(rate["subject"] == "H01") & (rate["trial"] == 1) & (rate["joint"] == "EE")].shape[0]
    assert n == round(mean_time[("H01", "NC")] * 100.0) + 1
    check_cohort(points, min_stroke=2)


def test_the_table_file_and_its_group_column(table, tmp_path):
    path = tmp_path / "angles.csv"
    table.merge(SUBJECTS.rename(columns={"subject_id": "subject"})[["subject", "group"]]).to_csv(path, index=False)
    segments, _ = segments_from_table(path)  # groups from the table itself
    assert set(segments["subject"]) == set(SUBJECTS["subject_id"])
    wrong = pd.read_csv(path).assign(group=lambda t: t["group"].where(t["subject"] != "P01", "control"))
    wrong.to_csv(path, index=False)
    with pytest.raises(ValueError, match=r"group 'control' of subject P01 at line \d+ differs from the subjects table"):
        segments_from_table(path, SUBJECTS)


def _drop(table, **where):
    mask = np.ones(len(table), bool)
    for col, value in where.items():
        mask &= table[col] == value
    return table[~mask]


@pytest.mark.parametrize("change, message", [
    (lambda t: t.drop(columns="angle_deg"), r"missing column\(s\) angle_deg"),
    (lambda t: _drop(t, subject="P02", trial=4, joint="SE"),
     r"subject P02, target FC, set 1, session PRE, trial 4 has no SE samples; every trial needs EE, SA, SE"),
    (lambda t: _drop(t, subject="H02", target="FIL"),
     r"subject H02 has no trials to target\(s\) FIL, which other subjects have"),
    (lambda t: _drop(t, subject="H03", trial=1).pipe(lambda u: _drop(u, subject="H03", trial=2)),
     r"subject H03, target NC has 1 trial\(s\); at least 2 per subject and target"),
    (lambda t: t.assign(time_s=np.where((t["subject"] == "P01") & (t["trial"] == 2) & (t["joint"] == "SA")
                                        & (t.groupby(["subject", "trial", "joint"]).cumcount() == 5), 0.0, t["time_s"])),
     r"time_s does not increase at line \d+ \(subject P01, target NC, set 1, session PRE, trial 2, joint SA\)"),
    (lambda t: t.assign(joint=t["joint"].replace("SE", "SF")), r"joint 'SF' at line \d+ is not one of EE, SA, SE"),
    (lambda t: t.assign(target=t["target"].replace("FIL", "left")), r"target 'left' at line \d+ is not one of NC, FC"),
    (lambda t: t.assign(angle_deg=t["angle_deg"].where(t.index != 7, np.nan)),
     r"column 'angle_deg' has a missing or non-numeric value 'nan' at line 9"),
    (lambda t: t.assign(subject=t["subject"].replace("H03", "X9")), r"subject\(s\) X9 not in the subjects table"),
    # each of these used to be analysed silently, or to end in a bare ValueError without file, trial or line
    (lambda t: t.assign(trial=t["trial"].astype(float).where(t["trial"] != 2, 1.5)),
     r"trajectory table: trial '1.5' at line \d+ is not a whole number"),
    (lambda t: t.assign(angle_deg=np.radians(t["angle_deg"])),
     r"subject P01, target NC, set 1, session PRE, trial 1: every angle lies within \+-2 pi .* the angles are in "
     r"radians"),
    (lambda t: t.assign(time_s=1000 * t["time_s"]),
     r"subject P01, target NC, set 1, session PRE, trial 1 lasts \d+ s \(lines 2 to \d+\); .* is time_s in "
     r"milliseconds\?"),
    (lambda t: t.assign(time_s=t["time_s"] / 60), r"trial 1 lasts 0.0\d+ s .* is time_s in minutes\?"),
    (lambda t: t.assign(angle_deg=t["angle_deg"].where(t.index != 3, 4000.0)),
     r"angle_deg 4000 at line 5 is beyond \+-360 deg"),
    (lambda t: t.assign(angle_deg=t["angle_deg"].where(~((t["subject"] == "P02") & (t["trial"] == 3)
                                                          & (t["joint"] == "SA")), 12.0)),
     r"subject P02, target NC, set 1, session PRE, trial 3, joint SA: the angle is 12 deg on every row \(lines \d+ "
     r"to \d+\)"),
    (lambda t: t.assign(trunk_displacement_cm=np.where(t.index % 2 == 0, 1.0, 2.0)),
     r"trial 1: trunk_displacement_cm is 1 at line 2 but 2 at line 3; it is one value per trial"),
    (lambda t: t.assign(trunk_displacement_cm=pd.Series(1.5, index=t.index).where(t.index != 6)),
     r"trial 1: trunk_displacement_cm is missing on some rows only \(line 8\)"),
    (lambda t: t.assign(trunk_displacement_cm=pd.Series("1.5", index=t.index).where(t.index != 0, "n/a")),
     r"trunk_displacement_cm 'n/a' at line 2 is not a number"),
    (lambda t: t.assign(trunk_displacement_cm=pd.Series("1.5", index=t.index).where(t.index != 9, "n/a")),
     r"trunk_displacement_cm 'n/a' at line 11 is not a number"),
], ids=["missing-column", "missing-joint", "missing-target", "too-few-trials", "time-backwards", "unknown-joint",
        "unknown-target", "missing-value", "unknown-subject", "fractional-trial", "radians", "time-in-ms",
        "time-in-minutes", "angle-beyond-360", "constant-angle", "trunk-varies", "trunk-missing-later",
        "trunk-na-first-row", "trunk-na-later-row"])
def test_a_table_with_a_problem_is_refused_with_its_place(table, change, message):
    with pytest.raises(ValueError, match=message):
        segments_from_table(change(table.copy()), SUBJECTS)


def test_a_trunk_displacement_per_trial_is_read_and_a_table_written_with_n_a_is_refused_with_its_file(table, tmp_path):
    with_trunk = table.assign(trunk_displacement_cm=table["trial"] * 0.5)
    _, measures = segments_from_table(with_trunk, SUBJECTS)
    assert (measures["trunk_displacement_cm"] == measures["trial"] * 0.5).all()
    path = tmp_path / "angles.csv"
    with_trunk.assign(trunk_displacement_cm=with_trunk["trunk_displacement_cm"].astype(object).where(
        with_trunk.index != 9, "n/a")).to_csv(path, index=False)
    with pytest.raises(ValueError, match=rf"{path}: trunk_displacement_cm 'n/a' at line 11 is not a number"):
        segments_from_table(path, SUBJECTS)


def test_a_table_file_in_a_spreadsheet_export_is_named(table, tmp_path):
    path = tmp_path / "angles.csv"
    table.to_csv(path, index=False, sep=";", decimal=",")
    with pytest.raises(ValueError, match=rf"{path}: columns are separated by semicolons"):
        segments_from_table(path, SUBJECTS)


def test_a_cohort_too_small_for_the_models_says_what_is_missing(table):
    traj, _ = segments_from_table(_drop(_drop(table, subject="H02"), subject="H03"), SUBJECTS.iloc[:4])
    with pytest.raises(ValueError, match=r"the cohort is too small for the per-subject models and nearest-neighbour KLD "
                                         r"\(notebook 04\): it needs at least 2 control subject\(s\) and 1 subject\(s\) "
                                         r"with stroke.*usable subjects - control: H01; stroke: P01, P02, P03\. "
                                         r"Missing: 1 more control subject\(s\)"):
        check_cohort(traj)
    few = traj[~((traj["subject"] == "P03") & (traj["trial"] > 1))]
    with pytest.raises(ValueError, match=r"too few trials: P03 \(1 trial\(s\) per target at most\)"):
        check_cohort(few, min_controls=1, min_stroke=3, purpose="the mixed models of notebook 05")
