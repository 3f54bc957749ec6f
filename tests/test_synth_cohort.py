"""Tests of the synthetic ENHANCE cohort writer (data_synth.cohort): format, calibration to Table 1, realism."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from data_synth.calibrate import load_targets
from data_synth.cohort import (
    CALIBRATION_MOVEMENTS,
    RECORDING_COLUMNS,
    TARGETS,
    make_subjects,
    write_cohort,
)
from data_synth.ground_truth import read_trials
from data_synth.reaching import CATCH_RESIDUAL_SPEED, elbow_extension_progress, minimum_jerk
from stgmm_lib.stroke.kinematics import joint_angles
from stgmm_lib.stroke.recordings import RECORDING_COLUMNS as LOADER_COLUMNS
from stgmm_lib.stroke.recordings import faulty_fraction, load_recording, parse_g4_name, plan_renames


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    """All 29 subjects, one set with 3 trials per target (fast, same subjects as the full cohort)."""
    folder = tmp_path_factory.mktemp("cohort")
    write_cohort(folder, seed=0, trials_per_target=3, n_sets=1, calibration=["C01"], progress=False)
    return folder


def test_subject_table():
    subjects = make_subjects(0)
    assert list(subjects.columns) == ["subject_id", "group", "country", "initials", "age_years", "gender",
                                      "affected_side", "fma_arm56", "mas_biceps", "mas_triceps"]
    assert (subjects["group"] == "stroke").sum() == 16 and (subjects["group"] == "control").sum() == 13
    assert subjects["initials"].str.fullmatch(r"[A-Z]{2}[a-z]").all() and subjects["initials"].is_unique
    stroke = subjects[subjects["group"] == "stroke"]
    assert set(stroke["mas_biceps"]) <= {"0", "1", "1+", "2", "3", "4"}
    assert set(stroke["mas_triceps"]) <= {"0", "1", "1+", "2", "3", "4"}
    assert make_subjects(0).equals(subjects) and not make_subjects(1)["initials"].equals(subjects["initials"])
    with pytest.raises(ValueError, match="X99"):
        make_subjects(0, ["S01", "X99"])


def test_dataset_layout_and_format(cohort):
    assert RECORDING_COLUMNS == LOADER_COLUMNS
    trials = pd.read_csv(cohort / "trials.csv")
    assert list(trials.columns) == ["file", "subject_id", "session", "set", "trial", "target",
                                    "experimenter_excluded", "reason"]
    assert len(trials) == 29 * 12 and set(trials["target"]) == set(TARGETS)
    for name in trials["file"]:
        parse_g4_name(name)  # the log lists the correct names
    files = sorted(p.name for p in (cohort / "recordings").iterdir())
    assert len(files) == len(trials)
    assert sum(f.endswith(".xlsx") for f in files) == 4
    cal = cohort / "calibration" / "C01"
    assert {p.stem for p in cal.iterdir()} == set(CALIBRATION_MOVEMENTS) | {f"static_{i:02d}" for i in range(1, 37)}
    rec = load_recording(cal / "FEe.csv")
    assert rec.sampling_rate_hz == pytest.approx(120.0, rel=1e-3)


def test_ground_truth_is_separate(cohort):
    truth = read_trials(cohort)
    assert (cohort / "ground_truth").is_dir()
    data_files = [p for p in cohort.rglob("*") if p.is_file() and "ground_truth" not in p.parts]
    assert not any("truth" in p.name or p.suffix == ".npz" for p in data_files)
    header = (cohort / "recordings" / truth["disk_file"].iloc[0]).read_text().splitlines()[0]
    assert header.split(",") == list(RECORDING_COLUMNS)
    assert set(truth["file"]) == set(pd.read_csv(cohort / "trials.csv")["file"])


def test_generator_is_calibrated_to_table_1(cohort):
    """Group means of the written movement times and elbow final angles (true values at the offset) are Table 1's,
    even on this small cohort (3 trials per target)."""
    truth = read_trials(cohort)
    truth = truth[~truth["experimenter_excluded"]]
    means = truth.groupby(["group", "target"])[["movement_time_s", "elbow_extension_fa"]].mean()
    targets = load_targets().set_index(["measure", "group", "target", "statistic"])["value"]
    for group in ("stroke", "control"):
        for target in TARGETS:
            t, ee = means.loc[(group, target)]
            assert abs(t / targets[("Time", group, target, "mean")] - 1) < 0.15, (group, target, t)
            assert abs(ee / targets[("EE FA", group, target, "mean")] - 1) < 0.15, (group, target, ee)


def test_stroke_patterns(cohort):
    truth = read_trials(cohort)
    subjects = pd.read_csv(cohort / "subjects.csv", dtype={"mas_biceps": str})
    trunk = truth.groupby(["group", "target"])["trunk_displacement_fa_cm"].mean().unstack(0)
    extra = trunk["stroke"] - trunk["control"]
    assert extra.between(3.5, 8.0).all(), extra
    # less planned extension with more Biceps MAS (the subject SD of Table 1, 15-17 deg, hides most of it in the
    # measured angles, as the thesis's ordinal model finds the EE final angle unrelated to Biceps MAS)
    from data_synth.cohort import cohort_draws

    draws = cohort_draws(0)
    strokes = subjects[subjects["group"] == "stroke"]
    clinical = [draws.subject(sid)[1].elbow_clinical_deg for sid in strokes["subject_id"]]
    mas = strokes["mas_biceps"].map({"0": 0, "1": 1, "1+": 1.5, "2": 2}).astype(float)
    assert np.corrcoef(mas, clinical)[0, 1] < -0.3
    sd = truth.groupby(["group", "subject_id", "target"])["movement_time_s"].std().groupby("group").mean()
    assert sd["stroke"] > 2 * sd["control"]  # more variable
    corrections = truth.groupby("group")["n_corrections"].mean()
    assert corrections["stroke"] > 0.5 and corrections["control"] == 0  # less smooth


def test_exclusions_damage_and_name_errors(cohort):
    truth = read_trials(cohort)
    rates = truth.groupby("group")["experimenter_excluded"].mean()
    assert 0.15 < rates["stroke"] < 0.35 and 0.0 < rates["control"] < 0.12
    discarded = (truth["experimenter_excluded"] | truth["damaged"]).groupby(truth["group"]).mean()
    assert discarded["stroke"] > 2 * discarded["control"]
    assert 0.01 < truth["damaged"].mean() < 0.08
    for row in truth[truth["damaged"]].head(5).itertuples():
        assert faulty_fraction(load_recording(cohort / "recordings" / row.disk_file)) > 0.10
    undamaged = truth[~truth["damaged"]]
    assert (undamaged["faulty_fraction"] <= 0.05).all()
    names = pd.read_csv(cohort / "ground_truth" / "file_names.csv")
    share = names["subject_id"].nunique() / 29
    assert 0.10 <= share <= 0.20
    plan = plan_renames(sorted(p.name for p in (cohort / "recordings").iterdir()), cohort / "subjects.csv",
                        trials=cohort / "trials.csv").set_index("old")
    for row in names.itertuples():
        if row.repairable:
            assert plan.loc[row.disk_file, "status"] == "repaired"
            assert plan.loc[row.disk_file, "new"].rsplit(".", 1)[0] == row.file
        else:
            assert plan.loc[row.disk_file, "status"] == "unrepairable"
    assert (plan.drop(index=names["disk_file"])["status"] == "ok").all()


def test_g4_noise_levels(tmp_path):
    exact = write_cohort(tmp_path / "exact", seed=5, subjects=["C03"], noise=False, trials_per_target=1, n_sets=1,
                         calibration=False, progress=False)
    noisy = write_cohort(tmp_path / "noisy", seed=5, subjects=["C03"], noise=True, trials_per_target=1, n_sets=1,
                         calibration=False, progress=False)
    truth = read_trials(noisy)
    row = truth[truth["faulty_fraction"] == 0].iloc[0]
    a = load_recording(exact / "recordings" / (row["file"].split(".")[0] + ".csv"))
    b = load_recording(noisy / "recordings" / row["disk_file"])
    assert np.sqrt(np.mean((a.positions - b.positions) ** 2)) == pytest.approx(0.2, rel=0.15)
    ea, eb = joint_angles(a), joint_angles(b)
    err = (ea["elbow_extension"] - eb["elbow_extension"]).to_numpy()
    assert 0.3 < np.sqrt(np.mean(err**2)) < 1.5  # two sensors with 0.5 deg RMS per axis


def test_subset_reproduces_full_cohort_subject(tmp_path):
    a = write_cohort(tmp_path / "a", seed=0, subjects=["S05", "C02"], trials_per_target=1, n_sets=1,
                     calibration=False, n_xlsx=0, progress=False)
    b = write_cohort(tmp_path / "b", seed=0, subjects=["C02"], trials_per_target=1, n_sets=1,
                     calibration=False, n_xlsx=0, progress=False)
    ta, tb = read_trials(a), read_trials(b)
    merged = ta[ta["subject_id"] == "C02"].reset_index(drop=True)
    pd.testing.assert_frame_equal(merged, tb)
    with pytest.raises(ValueError, match="file_format"):
        write_cohort(tmp_path / "c", file_format="txt")


def test_elbow_catch_progress():
    v = np.linspace(0.0, 1.0, 2001)
    plain = elbow_extension_progress(v, 0.4, 0.0)
    caught = elbow_extension_progress(v, 0.4, 0.3)
    for p in (plain, caught):
        assert p[0] == 0.0 and p[-1] == pytest.approx(1.0) and np.all(np.diff(p) >= -1e-12)
    # during the catch the elbow creeps at no more than the residual share of a plain minimum-jerk extension
    inside = (v > 0.4 * 0.7 + 0.02) & (v < 0.4 * 0.7 + 0.3 - 0.02)
    rate = np.gradient(caught, v)[inside]
    assert np.all(rate <= CATCH_RESIDUAL_SPEED * np.gradient(minimum_jerk(v), v)[inside] + 1e-9)
    assert caught[inside].max() - caught[inside].min() < 0.15
    with pytest.raises(ValueError, match="catch level"):
        elbow_extension_progress(v, 1.2, 0.1)


def test_catch_grows_with_biceps_mas(cohort):
    """The elbow's movement starts later after movement onset with higher Biceps MAS (spastic catch)."""
    truth = read_trials(cohort)
    subjects = pd.read_csv(cohort / "subjects.csv", dtype={"mas_biceps": str}).set_index("subject_id")
    angles = {}
    for sid in truth.loc[truth["group"] == "stroke", "subject_id"].unique():
        with np.load(cohort / "ground_truth" / "angles" / f"{sid}.npz") as f:
            angles.update({k: f[k] for k in f.files})
    lag = []
    for row in truth[truth["group"] == "stroke"].itertuples():
        ee = angles[row.file][row.onset_frame : row.offset_frame + 1, 3]  # time column first, then angles
        moved = np.flatnonzero(np.abs(ee - ee[0]) > 0.2 * (ee.max() - ee.min()))[0]
        lag.append({"subject_id": row.subject_id, "lag": moved / len(ee)})
    lag = pd.DataFrame(lag).groupby("subject_id")["lag"].mean()
    mas = subjects.loc[lag.index, "mas_biceps"].map({"0": 0, "1": 1, "1+": 1.5, "2": 2}).astype(float)
    assert np.corrcoef(mas, lag)[0, 1] > 0.5


def test_generator_parameters_file(tmp_path):
    from data_synth.movements import PARAMETER_NAMES, GeneratorParameters

    params = GeneratorParameters.load()
    assert list(params.table.columns) == list(PARAMETER_NAMES) and len(params.table) == 8
    path = params.save(tmp_path / "p.csv")
    pd.testing.assert_frame_equal(GeneratorParameters.load(path).table, params.table, atol=1e-5)
    np.testing.assert_allclose(params.from_vector(params.as_vector()).table, params.table)
    pd.read_csv(path).drop(columns="swivel_deg").to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError, match=r"bad.csv: missing columns \['swivel_deg'\]"):
        GeneratorParameters.load(tmp_path / "bad.csv")


def test_raised_elbows_keep_the_upper_arm_below_the_shoulder():
    """A swivel that would lift the upper arm over the shoulder's horizontal plane is shrunk until it does not."""
    from data_synth.cohort import cohort_draws
    from data_synth.movements import MIN_HUMERUS_DOWN, GeneratorParameters, final_postures, posture_draws

    params = GeneratorParameters.load()
    table = params.table.copy()
    table["swivel_deg"] = 150.0
    draws = cohort_draws(0)
    subject, style = draws.subject("C02")
    targets = list(TARGETS) * 5
    final = final_postures(GeneratorParameters(table), subject, style, targets, posture_draws(subject)[0, :20])
    f, a = np.radians(final["shoulder_flexion"]), np.radians(final["shoulder_abduction"])
    down = 1.0 / np.sqrt(1.0 + np.tan(f) ** 2 + np.tan(a) ** 2)
    assert np.all(np.cos(f) > 0) and np.all(down >= MIN_HUMERUS_DOWN - 1e-6)
    assert np.all(final["swivel_deg"] <= 150.0) and np.any(final["swivel_deg"] < 150.0)
