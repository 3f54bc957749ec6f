"""Tests of the chapter-3 batch step: a dataset folder -> segments, measures and the report of skipped files."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from g4_files import small_dataset
from stgmm_lib.stroke import validation
from stgmm_lib.stroke import POINT_COLUMNS, READINGS, SEGMENT_COLUMNS, prepare_points
from stgmm_lib.stroke.pipeline import JOINT_ANGLE_COLUMNS, exclusion_summary, process_dataset, read_dataset_tables
from stgmm_lib.workflow import load_or_process


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("small") / "dataset"
    expected = small_dataset(root)
    before = {p.name: p.read_bytes() for p in (root / "recordings").iterdir()}
    result = process_dataset(root, progress=False)
    return root, expected, before, result


def test_batch_continues_past_bad_files_and_reports_each(small):
    root, expected, before, result = small
    skipped = result.skipped.set_index("file")
    for name, stage in expected.items():
        if stage == "analysed":
            assert name not in skipped.index
        else:
            assert skipped.loc[name, "stage"] == stage, name
    assert skipped.loc["g4_CARSbS1T8PRE", "stage"] == "missing"
    assert sorted(skipped.index[skipped["stage"] == "missing"]) == ["g4_CARSbS1T8PRE", "g4_ILDAkS1T4PRE"]
    assert len(skipped) == sum(stage != "analysed" for stage in expected.values()) + 2
    assert "cannot be repaired" in skipped.loc["g4_ILXYzS1T4PRE.csv", "reason"]
    assert "did not wait" in skipped.loc["g4_ILDAkS1T3PRE.csv", "reason"]
    assert "16.7% of samples dropped" in skipped.loc["g4_ILDAkS1T5PRE.csv", "reason"]
    assert "g4_ILDAkS1T6PRE.csv" in skipped.loc["g4_ILDAkS1T6PRE.csv", "reason"]
    assert "truncated" in skipped.loc["g4_ILDAkS1T6PRE.csv", "reason"]
    assert "time_ms" in skipped.loc["g4_CARSbS1T1PRE.csv", "reason"]
    assert "onset not recorded" in skipped.loc["g4_ILDAkS1T7PRE.csv", "reason"]
    assert (skipped.loc[skipped["stage"] != "name", "group"] != "").all()
    # raw data untouched
    assert {p.name: p.read_bytes() for p in (root / "recordings").iterdir()} == before


def test_batch_outputs_are_complete_and_consistent(small):
    _, _, _, result = small
    measures, segments = result.measures, result.segments
    analysed = set(measures["file"])
    assert analysed == {"g4_ILDAkS1T1PRE", "g4_ILDAkS1T2PRE", "g4_ILDAkS1T8PRE"} | {
        f"g4_CARSbS1T{k}PRE" for k in range(2, 8)
    }
    assert list(segments.columns) == list(SEGMENT_COLUMNS)
    assert set(segments["joint"]) == {"EE", "SA", "SE"}
    keys = ["subject", "group", "target", "trial", "set", "session"]
    pd.testing.assert_frame_equal(segments[keys].drop_duplicates().reset_index(drop=True), measures[keys])
    # a segment runs from onset (time 0) to offset, one sample per frame, and ends at the trial's final angles
    per_trial = segments.groupby(keys + ["joint"], sort=False)
    frames = (measures["offset_frame"] - measures["onset_frame"] + 1).to_numpy()
    np.testing.assert_array_equal(per_trial.size().to_numpy().reshape(-1, 3), np.repeat(frames[:, None], 3, axis=1))
    np.testing.assert_allclose(per_trial["time_s"].min(), 0.0)
    np.testing.assert_allclose(per_trial["time_s"].max().to_numpy().reshape(-1, 3)[:, 0], measures["movement_time_s"])
    last = per_trial["angle_deg"].last().to_numpy().reshape(-1, 3)
    np.testing.assert_allclose(last, measures[["final_EE_deg", "final_SA_deg", "final_SE_deg"]].to_numpy())
    np.testing.assert_allclose(segments.groupby(keys, sort=False)["trunk_displacement_cm"].first(),
                               measures["trunk_displacement_cm"])
    assert (measures["onset_frame"] < measures["offset_frame"]).all()
    assert np.allclose(measures["movement_time_s"], (measures["offset_frame"] - measures["onset_frame"]) / 120.0)
    assert measures.loc[measures["file"] == "g4_ILDAkS1T8PRE", "faulty_fraction"].item() == pytest.approx(10 / 360)
    status = result.trials.set_index("file")["status"]
    assert status["g4_ILDAkS1T2PRE"] == "analysed" and status["g4_ILDAkS1T5PRE"] == "damaged"
    assert status["g4_ILDAkS1T4PRE"] == "missing"  # its only file had an unrepairable name


def test_the_previous_reading_gives_the_earlier_trajectory_table(small):
    """The batch used to scale every trial (eq. 3.3) and resample it onto 50 or 100 points itself, on the subject's
    own adapted duration; the ``previous`` reading gives that table from the segments."""
    _, _, _, result = small
    measures = result.measures
    points = prepare_points(result.segments, READINGS["previous"].replace(n_points=50))
    assert list(points.columns) == list(POINT_COLUMNS)
    assert len(points) == len(measures) * len(JOINT_ANGLE_COLUMNS) * 50
    assert points["t"].between(0, 1).all() and points["value"].between(-1.0001, 1.0001).all()
    assert points.groupby(["subject", "trial", "joint"]).size().eq(50).all()
    mean_time = measures.groupby(["subject", "target"])["movement_time_s"].mean()
    last = points[points["t"] == 1.0].set_index(["subject", "target"])["time"]
    np.testing.assert_allclose(last, mean_time.reindex(last.index), rtol=1e-5)


def test_exclusion_summary_counts_per_group(small):
    root, _, _, result = small
    subjects, _ = read_dataset_tables(root)
    table = exclusion_summary(result, subjects)
    assert table.loc["stroke", "trials"] == 8 and table.loc["control", "trials"] == 8
    assert table.loc["stroke", "analysed"] == 3 and table.loc["control", "analysed"] == 6
    assert table.loc["stroke", "excluded_other"] == 1 and table.loc["stroke", "damaged"] == 1
    assert table.loc["stroke", "task_failure"] == 0
    assert table.loc["stroke", "discarded_pct"] == pytest.approx(62.5)
    assert table.loc["stroke", "task_failure_pct"] == 0.0


def test_results_do_not_depend_on_n_jobs(small):
    root, _, _, result = small
    parallel = process_dataset(root, n_jobs=2, progress=False)
    pd.testing.assert_frame_equal(parallel.measures, result.measures)
    pd.testing.assert_frame_equal(parallel.segments, result.segments)


def test_load_or_process_writes_and_reuses_files(small, tmp_path):
    root, _, _, result = small
    first = load_or_process(root, tmp_path, progress=False)
    for name in ("ch3_segments.csv.gz", "ch3_trial_measures.csv", "ch3_skipped.csv"):
        assert (tmp_path / "data" / name).is_file()
    stamp = (tmp_path / "data" / "ch3_trial_measures.csv").stat().st_mtime_ns
    again = load_or_process(root, tmp_path, progress=False)
    assert (tmp_path / "data" / "ch3_trial_measures.csv").stat().st_mtime_ns == stamp
    pd.testing.assert_frame_equal(again.measures, first.measures, check_dtype=False)
    pd.testing.assert_frame_equal(again.skipped, first.skipped, check_dtype=False)
    # the stored segments read back bit for bit, so every reading's points are the same from either
    pd.testing.assert_frame_equal(again.segments, result.segments, check_dtype=False, check_exact=True)
    pd.testing.assert_frame_equal(prepare_points(again.segments), prepare_points(result.segments), check_dtype=False,
                                  check_exact=True)


def test_dataset_table_errors_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="subjects.csv: missing"):
        process_dataset(tmp_path)
    small_dataset(tmp_path)
    trials = pd.read_csv(tmp_path / "trials.csv").drop(columns="target")
    trials.to_csv(tmp_path / "trials.csv", index=False)
    with pytest.raises(ValueError, match=r"trials.csv: missing column\(s\) target"):
        process_dataset(tmp_path)


# ------------------------------------------------------------------------------------------- synthetic cohort
# Subjects with every kind of name error of the cohort (S03 session, S12 case, C10 initials and two unrepairable
# names) in both groups, and S05 (Biceps MAS 2, the longest spastic catches, so the slowest movement ends);
# calibration files are not needed here.
COHORT_SUBJECTS = ["S03", "S05", "S12", "C10", "C13"]


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    from data_synth.cohort import write_cohort
    from data_synth.ground_truth import read_trials

    folder = tmp_path_factory.mktemp("cohort") / "synthetic_cohort"
    write_cohort(folder, seed=0, subjects=COHORT_SUBJECTS, calibration=False, progress=False)
    result = process_dataset(folder, progress=False, n_jobs=1)
    truth = read_trials(folder).assign(file=lambda t: t["file"].str.replace(r"\.(csv|xlsx)$", "", regex=True))
    return folder, result, truth


def test_segmentation_within_3_frames_on_95_percent_of_synthetic_trials(cohort):
    _, result, truth = cohort
    errors = validation.segmentation_errors(result.measures, truth)
    assert len(errors) == len(result.measures) > 200
    for event in ("onset", "offset"):
        within = np.mean(np.abs(errors[f"{event}_error"].astype(float)) <= 3)
        assert within >= 0.95, (event, within)


def test_every_repairable_synthetic_name_is_repaired_and_the_others_listed(cohort):
    folder, result, _ = cohort
    check = validation.name_repair_check(result.rename_plan, validation.read_name_truth(folder))
    erroneous = check[check["error"] != ""]
    assert set(erroneous["error"]) >= {"session", "case", "initials", "missing trial number", "missing initials"}
    repairable = erroneous[erroneous["repairable"]]
    assert (repairable["status"] == "repaired").all()
    assert (repairable["new"].str.replace(r"\.(csv|xlsx)$", "", regex=True) == repairable["true_file"]).all()
    unrepairable = erroneous[~erroneous["repairable"]]
    assert len(unrepairable) and (unrepairable["status"] == "unrepairable").all()
    named = result.skipped[result.skipped["stage"] == "name"]
    assert set(named["file"]) == set(unrepairable["old"])
    assert (check.loc[check["error"] == "", "status"] == "ok").all()
    assert check["correct"].all()


def test_damaged_synthetic_files_are_excluded_with_reasons(cohort):
    _, result, truth = cohort
    status = result.trials.set_index("file")["status"]
    damaged = truth.loc[truth["damaged"].astype(bool), "file"]
    assert len(damaged), "the test cohort should contain damaged files"
    # a damaged file is skipped as damaged unless an earlier rule (exclusion, unrepairable name) skipped it already
    assert status[damaged].isin(["damaged", "excluded", "missing"]).all()
    assert (status[damaged] == "damaged").sum() >= 1
    reasons = result.skipped.loc[result.skipped["stage"] == "damaged", "reason"]
    assert reasons.str.contains(r"% of samples dropped \(> 10%\): damaged file").all()
    assert not set(result.measures["file"]) & set(damaged)
    fractions = truth.set_index("file").loc[result.measures["file"], "faulty_fraction"].to_numpy()
    np.testing.assert_allclose(result.measures["faulty_fraction"], fractions, atol=1e-6)


def test_synthetic_exclusion_counts_per_group(cohort):
    folder, result, _ = cohort
    subjects, trials = read_dataset_tables(folder)
    table = exclusion_summary(result, subjects)
    groups = trials.merge(subjects, on="subject_id")
    assert table["trials"].to_dict() == groups["group"].value_counts().to_dict()
    excluded = groups[groups["experimenter_excluded"]]
    for column, failure in (("task_failure", True), ("excluded_other", False)):
        part = excluded[excluded["reason"].isin(["hand collided with the table", "task not completed"]) == failure]
        assert table[column].to_dict() == part["group"].value_counts().reindex(table.index, fill_value=0).to_dict()
    assert (table["analysed"] + table["discarded"] == table["trials"]).all()
    assert table["analysed"].sum() == len(result.measures)
    # stroke trials are discarded more often than control trials (thesis 3.7: 28 % vs 9 %)
    assert table.loc["stroke", "discarded_pct"] > table.loc["control", "discarded_pct"]


def test_no_plausibility_rule_discards_more_than_half_a_percent_of_the_clean_cohort(cohort):
    from stgmm_lib.stroke import PLAUSIBILITY_RULES, plausibility_rates

    folder, result, _ = cohort
    rates = plausibility_rates(folder, n_jobs=2)
    assert list(rates.index) == list(PLAUSIBILITY_RULES) and (rates["recordings"] == 5 * 80).all()
    assert (rates["discarded_pct"] <= 0.5).all(), rates
    assert not (result.skipped["stage"] == "plausibility").any()
