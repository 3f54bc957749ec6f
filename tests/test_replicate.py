"""Cohorts larger than Table A1.1: new subjects drawn from its distributions, on separate random streams."""

from __future__ import annotations

import pandas as pd
import pytest

from data_synth.cohort import load_subject_table, make_subjects, write_cohort
from data_synth.replicate import N_THESIS_SUBJECTS, replicate_subjects, subject_stream
from stgmm_lib.cli import main
from stgmm_lib.stroke import process_dataset


def test_a_replicated_cohort_keeps_table_a1_1_and_its_group_sizes():
    thesis, three = make_subjects(0), make_subjects(0, replicate=3)
    pd.testing.assert_frame_equal(three.head(N_THESIS_SUBJECTS), thesis)
    assert three["group"].value_counts().to_dict() == {"stroke": 48, "control": 39}
    assert three["subject_id"].is_unique and three["initials"].is_unique
    assert list(three["subject_id"].iloc[29:31]) == ["S17", "S18"] and three["subject_id"].iloc[-1] == "C39"
    two = make_subjects(0, replicate=2)
    pd.testing.assert_frame_equal(two, three.head(58))  # the same first copy of new subjects


def test_new_subjects_follow_the_groups_of_table_a1_1():
    table = load_subject_table()
    big = replicate_subjects(table, 20, seed=1).iloc[N_THESIS_SUBJECTS:]
    for group, new in big.groupby("group"):
        old = table[table["group"] == group]
        assert new["age_years"].between(old["age_years"].min(), old["age_years"].max()).all()
        assert abs(new["age_years"].mean() - old["age_years"].mean()) < 2.0
        for column in ("gender", "country"):
            assert set(new[column]) <= set(old[column])
            share = new[column].value_counts(normalize=True)
            assert (share - old[column].value_counts(normalize=True)).abs().max() < 0.1
    strokes, old = big[big["group"] == "stroke"], table[table["group"] == "stroke"]
    assert set(strokes["mas_biceps"]) <= set(old["mas_biceps"]) and set(strokes["affected_side"]) <= {"L", "R"}
    assert strokes["fma_arm56"].between(old["fma_arm56"].min(), old["fma_arm56"].max()).all()
    controls = big[big["group"] == "control"]
    assert controls[["affected_side", "fma_arm56", "mas_biceps"]].isna().all().all()


def test_subject_streams_keep_the_thesis_keys_and_never_meet():
    assert subject_stream(7, 200, 5) == [7, 205]
    keys = {tuple(subject_stream(0, base, n)) for base in (100, 200, 300, 400) for n in range(400)}
    assert len(keys) == 4 * 400


@pytest.mark.parametrize("bad", [0, -1, 1.5])
def test_replicate_must_be_a_whole_positive_number(bad):
    with pytest.raises(ValueError, match="replicate must be a whole number >= 1"):
        replicate_subjects(load_subject_table(), bad, seed=0)


def test_new_subjects_are_written_and_read_back(tmp_path):
    # with the sensors' noise: a noise-free recording holds still to the last digit during the rest, which the
    # stuck-sensor rule rejects as a real recording that did so would be
    folder = write_cohort(tmp_path / "cohort", replicate=4, subjects=["S64", "C52"], trials_per_target=2, n_sets=1,
                          calibration=False, progress=False)
    batch = process_dataset(folder, progress=False)
    assert set(batch.segments["subject"]) == {"S64", "C52"}
    assert set(batch.segments["group"]) == {"stroke", "control"}


def test_synth_command_takes_the_cohort_size(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["synth", "--out", str(tmp_path / "x"), "--replicate", "0"])
    assert "expected a whole number >= 1" in capsys.readouterr().err
