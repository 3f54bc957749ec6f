"""The synthetic cohort's calibration to the published kinematics (data_synth.calibrate)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from data_synth.calibrate import (
    GENERATOR_INPUT_CELLS,
    calibrate,
    calibrated_cells,
    cohort_moments,
    load_targets,
    trial_outcomes,
)
from data_synth.cohort import DISCARD_RATE, TASK_FAILURE_RATE
from data_synth.movements import PARAMETER_NAMES, GeneratorParameters
from stgmm_lib.thesis import calibration_tolerance, load_reference


def test_targets_are_the_published_cells():
    targets = load_targets()
    reference = load_reference().set_index(["table_id", "row", "column"])["value"]
    cells = targets[targets["table_id"] != ""]
    assert len(cells) == 64  # Table 1: EE, SA, SE final angle and time, mean and SD, 2 groups x 4 targets
    for row in cells.itertuples(index=False):
        assert float(reference[(row.table_id, row.row, row.column)]) == pytest.approx(row.value)
    trunk = targets[targets["measure"] == "Trunk"].set_index(["group", "target"])["value"]
    assert trunk[("stroke - control", "NC")] == 5.08 and trunk[("stroke - control", "FIL")] == 6.35
    exclusions = reference.loc["table_exclusions"]
    for row, column in GENERATOR_INPUT_CELLS["table_exclusions"]:
        rate = (DISCARD_RATE if column == "discarded_pct" else TASK_FAILURE_RATE)[row]
        assert 100 * rate == pytest.approx(float(exclusions[(row, column)]))
    assert len(calibrated_cells("table_1")) == 64 and calibrated_cells("table_a5_1") == []


def test_tolerance_rule():
    assert calibration_tolerance(100.0) == (pytest.approx(15.0), False)
    assert calibration_tolerance(10.6, 10.9) == (pytest.approx(0.25 * 10.9), True)  # mean smaller than its SD
    assert calibration_tolerance(50.0, 40.0) == (pytest.approx(7.5), False)
    targets = load_targets().set_index(["measure", "group", "target", "statistic"])["tolerance"]
    assert targets[("SE FA", "control", "NC", "mean")] == pytest.approx(2.725)
    assert targets[("SE FA", "control", "NC", "SD")] == pytest.approx(0.15 * 10.9)


def test_moments_are_computed_like_table_1():
    outcomes = pd.DataFrame({
        "subject": ["a", "a", "b", "b", "c", "c"], "group": "control", "target": "NC",
        "excluded": [False, True, False, False, False, False],
        "ee_deg": [100.0, 500.0, 110.0, 130.0, 140.0, 140.0], "sa_deg": 0.0, "se_deg": 0.0, "time_s": 1.0,
        "trunk_cm": 2.0})
    targets = pd.DataFrame({"measure": ["EE FA", "EE FA"], "group": "control", "target": "NC",
                            "statistic": ["mean", "SD"]})
    subject_means = np.array([100.0, 120.0, 140.0])  # the excluded trial is left out
    np.testing.assert_allclose(cohort_moments(outcomes, targets), [subject_means.mean(), subject_means.std(ddof=1)])


def test_smm_recovers_known_parameters():
    """Moments simulated with the shipped parameters; a fit started from perturbed values finds them again."""
    truth = GeneratorParameters.load()
    subjects = ["C01", "C02", "C03", "C04", "C05", "C06"]
    targets = load_targets()
    targets = targets[(targets["group"] == "control") & (targets["target"] == "FC")
                      & targets["measure"].isin(["Time", "EE FA"])].reset_index(drop=True)
    targets["value"] = cohort_moments(trial_outcomes(truth, trials_per_target=3, subjects=subjects, simulate=True),
                                      targets)
    start = truth.table.copy()
    moved = ["time_s", "elbow_deg", "time_subject_log_sd", "elbow_subject_sd_deg"]
    start.loc[("control", "FC"), moved] *= [1.2, 0.9, 1.5, 0.7]
    result = calibrate(GeneratorParameters(start), targets=targets, trials_per_target=3, subjects=subjects,
                       outer_iterations=2, progress=False)
    assert result.table["within"].all()
    fitted, true = result.params.table.loc[("control", "FC")], truth.table.loc[("control", "FC")]
    assert fitted["time_s"] == pytest.approx(true["time_s"], rel=0.03)
    assert fitted["elbow_deg"] == pytest.approx(true["elbow_deg"], abs=1.5)
    assert fitted["time_subject_log_sd"] == pytest.approx(true["time_subject_log_sd"], rel=0.1)
    untouched = [n for n in PARAMETER_NAMES if n not in moved]
    pd.testing.assert_series_equal(result.params.table.loc[("stroke", "NC")], truth.table.loc[("stroke", "NC")])
    assert np.allclose(fitted[untouched], true[untouched], atol=1e-6)


def test_shipped_parameters_meet_the_published_kinematics():
    """Measured on simulated reaches at the offsets of the 10 %-of-peak rule (as the recordings pipeline measures
    them): every EE final angle, movement time and trunk target within tolerance, and 58 of Table 1's 64 kinematic
    cells, the 90 % asked for. Outside: SA mean at FCL (both groups), the stroke group's SE SD at FC and its SE mean
    and SD at FIL, and the controls' SE SD at FIL (12.8 deg against 9.8 +- 1.5, widened by the controls'
    coordination styles); environment_docs/arm_model_and_angles.md says why."""
    targets = load_targets()
    simulated = cohort_moments(trial_outcomes(GeneratorParameters.load(), simulate=True, n_jobs=2), targets)
    within = np.abs(simulated - targets["value"].to_numpy()) <= targets["tolerance"].to_numpy()
    report = targets.assign(simulated=simulated)[~within].to_string()
    assert within[targets["measure"].isin(["EE FA", "Time", "Trunk"]).to_numpy()].all(), report
    assert within[(targets["table_id"] == "table_1").to_numpy()].sum() >= 58, report
