"""Tests of stgmm_lib.stroke.joint_centers (O'Brien et al. least squares) on exact motions and on synthetic calibration."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from data_synth.cohort import write_cohort
from stgmm_lib.stroke.joint_centers import (
    calibrate_joint_centres,
    centre_positions,
    solve_joint_center,
    static_posture_errors,
    table_a3_1,
)


def _two_bodies(rotvecs_deg, c, l, seed=0, noise_cm=0.0):
    """Parent with random motion, child rotating by rotvecs about a joint at l (parent) = c (child)."""
    rng = np.random.default_rng(seed)
    n = len(rotvecs_deg)
    R_p = Rotation.from_rotvec(np.radians(rng.normal(0, 20, (n, 3)))).as_matrix()
    p_p = rng.normal(0, 10, (n, 3))
    R_rel = Rotation.from_rotvec(np.radians(rotvecs_deg)).as_matrix()
    R_c = R_p @ R_rel
    centre = p_p + np.einsum("nij,j->ni", R_p, l)
    p_c = centre - np.einsum("nij,j->ni", R_c, c)
    return R_p, p_p + rng.normal(0, noise_cm, p_p.shape), R_c, p_c + rng.normal(0, noise_cm, p_c.shape)


C_TRUE, L_TRUE = np.array([-12.0, 1.0, 3.0]), np.array([8.0, -2.0, 1.0])


def test_ball_joint_is_recovered_exactly():
    rng = np.random.default_rng(1)
    R_p, p_p, R_c, p_c = _two_bodies(rng.normal(0, 30, (300, 3)), C_TRUE, L_TRUE)
    res = solve_joint_center(R_p, p_p, R_c, p_c)
    np.testing.assert_allclose(res.c, C_TRUE, atol=1e-8)
    np.testing.assert_allclose(res.l, L_TRUE, atol=1e-8)
    assert not res.is_hinge and res.axis_child is None
    assert res.residuals.shape == (300,) and res.rms_residual < 1e-8
    assert res.singular_values.shape == (6,) and np.all(np.diff(res.singular_values) <= 0)
    from_c, from_l = centre_positions(res, R_p, p_p, R_c, p_c)
    np.testing.assert_allclose(from_c, from_l, atol=1e-8)


def test_noisy_ball_joint_within_millimetres():
    rng = np.random.default_rng(2)
    R_p, p_p, R_c, p_c = _two_bodies(rng.normal(0, 30, (600, 3)), C_TRUE, L_TRUE, noise_cm=0.2)
    res = solve_joint_center(R_p, p_p, R_c, p_c)
    assert np.linalg.norm(res.c - C_TRUE) < 0.2 and np.linalg.norm(res.l - L_TRUE) < 0.2
    assert 0.2 < res.rms_residual < 0.5  # about sqrt(2 * 3) * 0.2 cm of sensor noise


def test_hinge_is_detected_and_axis_reported():
    axis = np.array([0.0, 0.6, 0.8])
    angles = np.linspace(-60, 60, 200)
    R_p, p_p, R_c, p_c = _two_bodies(angles[:, None] * axis, C_TRUE, L_TRUE)
    res = solve_joint_center(R_p, p_p, R_c, p_c)
    assert res.is_hinge and res.condition_ratio < 0.25
    assert abs(abs(res.axis_child @ axis) - 1) < 1e-6 and abs(abs(res.axis_parent @ axis) - 1) < 1e-6
    # the solution lies on the hinge axis: c - c_true is parallel to the axis, residuals vanish
    offset = res.c - C_TRUE
    assert np.linalg.norm(offset - (offset @ axis) * axis) < 1e-6
    assert res.rms_residual < 1e-6


def test_input_validation():
    R = np.tile(np.eye(3), (5, 1, 1))
    with pytest.raises(ValueError, match="p_parent"):
        solve_joint_center(R, np.zeros((4, 3)), R, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="same number of frames"):
        solve_joint_center(R, np.zeros((5, 3)), R[:4], np.zeros((4, 3)))
    with pytest.raises(ValueError, match="at least 3 frames"):
        solve_joint_center(R[:2], np.zeros((2, 3)), R[:2], np.zeros((2, 3)))


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cal")
    write_cohort(folder, seed=0, subjects=["C01"], trials_per_target=1, n_sets=1, progress=False)
    return folder


def test_table_a3_1_on_synthetic_calibration(calibration):
    results = calibrate_joint_centres(calibration / "calibration" / "C01")
    truth = pd.read_csv(calibration / "ground_truth" / "static_centres.csv")
    errors = static_posture_errors(results, calibration / "calibration" / "C01", truth=truth)
    assert len(errors) == 36 * 3
    table = table_a3_1(errors)
    assert list(table.columns) == ["Wrist center", "Elbow center", "Shoulder center"]
    assert list(table.index) == ["X error [cm]", "Y error [cm]", "Z error [cm]", "Total error [cm]"]
    vs_truth = table_a3_1(errors, prefix="truth_")
    # shoulder and wrist within 1 cm of the true centres; the elbow is a near-hinge and much worse
    assert vs_truth.loc["Total error [cm]", "Wrist center"] < 1.0
    assert vs_truth.loc["Total error [cm]", "Shoulder center"] < 1.0
    assert vs_truth.loc["Total error [cm]", "Elbow center"] > 1.5
    assert results["elbow"].is_hinge and not results["wrist"].is_hinge and not results["shoulder"].is_hinge
    # the elbow error lies along the flexion axis reported by the solver (lateral = global Y for a right arm)
    joint = errors[errors["joint"] == "elbow"]
    assert joint["truth_dy"].mean() > joint["truth_dx"].mean() and joint["truth_dy"].mean() > joint["truth_dz"].mean()
    assert table.loc["Total error [cm]", "Elbow center"] > 2 * table.loc["Total error [cm]", "Wrist center"]


def test_a_static_calibration_is_refused_with_the_reason():
    """The mistake a lab makes: a static posture instead of a calibration movement leaves 3 directions undetermined."""
    rng = np.random.default_rng(3)
    R_p, p_p, R_c, p_c = _two_bodies(np.zeros((200, 3)), C_TRUE, L_TRUE, noise_cm=0.0)
    R_p, R_c = np.repeat(R_p[:1], 200, axis=0), np.repeat(R_c[:1], 200, axis=0)  # nothing moves
    p_p, p_c = np.repeat(p_p[:1], 200, axis=0) + rng.normal(0, 1e-3, (200, 3)), np.repeat(p_c[:1], 200, axis=0)
    with pytest.raises(ValueError, match=r"hardly turns relative to the parent \(3 of the 6 directions of \(c; l\) "
                                         r"are undetermined.*a static posture cannot locate a joint centre.*FEe and SPe"):
        solve_joint_center(R_p, p_p, R_c, p_c)
    # a hinge (one undetermined direction) is still solved, as before
    axis = np.array([0.0, 0.6, 0.8])
    assert solve_joint_center(*_two_bodies(np.linspace(-60, 60, 200)[:, None] * axis, C_TRUE, L_TRUE)).is_hinge


def test_calibrating_from_static_files_names_the_folder_and_joint(tmp_path):
    from g4_files import reach_frame, write

    static = reach_frame(240)
    static.iloc[:, 1:] = static.iloc[0, 1:].to_numpy()  # every sensor still
    static.iloc[:, 1:] += np.random.default_rng(0).normal(0, 1e-3, static.iloc[:, 1:].shape)
    for movement in ("FEw", "ABADw", "FEe", "SPe", "ABADs", "FEs", "ROTs"):
        write(static, tmp_path / f"{movement}.csv")
    with pytest.raises(ValueError, match=rf"{tmp_path}: wrist centre from FEw, ABADw: the child sensor hardly turns"):
        calibrate_joint_centres(tmp_path)
