"""Tests of stgmm_lib.stroke.kinematics: eq. 3.2 and the Table A4.1 joint angles on the synthetic cohort."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_synth.arm_model import ArmGeometry, forward_kinematics
from data_synth.cohort import write_cohort
from data_synth.ground_truth import read_trials, true_angles
from stgmm_lib.stroke.kinematics import ANGLE_COLUMNS, arm_side, joint_angles, rotation_zyx
from stgmm_lib.stroke.recordings import load_recording

ANGLES = [c for c in ANGLE_COLUMNS if c != "trunk_displacement_cm"]


def explicit_zyx(a, e, r):
    """Eq. 3.2 written out."""
    ca, sa, ce, se, cr, sr = np.cos(a), np.sin(a), np.cos(e), np.sin(e), np.cos(r), np.sin(r)
    return np.array([
        [ca * ce, ca * se * sr - sa * cr, ca * se * cr + sa * sr],
        [sa * ce, ca * cr + sa * se * sr, sa * se * cr - ca * sr],
        [-se, ce * sr, ce * cr],
    ])


def test_rotation_zyx_matches_eq_3_2():
    rng = np.random.default_rng(1)
    a, e, r = rng.uniform(-180, 180, 50), rng.uniform(-90, 90, 50), rng.uniform(-180, 180, 50)
    R = rotation_zyx(a, e, r)
    assert R.shape == (50, 3, 3)
    for i in range(50):
        np.testing.assert_allclose(R[i], explicit_zyx(*np.radians([a[i], e[i], r[i]])), atol=1e-12)
    np.testing.assert_allclose(rotation_zyx(*np.radians([10.0, 20.0, 30.0]), degrees=False),
                               explicit_zyx(*np.radians([10.0, 20.0, 30.0])), atol=1e-12)


def test_rotation_zyx_broadcasts_and_validates():
    assert rotation_zyx(np.zeros((4, 2)), 0.0, 0.0).shape == (4, 2, 3, 3)
    np.testing.assert_allclose(rotation_zyx(0, 0, 0), np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        rotation_zyx(np.nan, 0, 0)


def _recording_from_pose(pose, n):
    euler = Rotation.from_matrix(pose.rotations.reshape(-1, 3, 3)).as_euler("ZYX", degrees=True).reshape(n, 5, 3)
    return types.SimpleNamespace(time=np.arange(n) / 120.0, positions=pose.positions, orientations=euler,
                                 dropped=np.zeros(n, dtype=bool), path=None)


@pytest.mark.parametrize("side", ["R", "L"])
def test_joint_angles_recover_model_coordinates_on_both_sides(side):
    rng = np.random.default_rng(2)
    n = 200
    q = {"shoulder_flexion": rng.uniform(-20, 80, n), "shoulder_abduction": rng.uniform(-30, 70, n),
         "shoulder_rotation": rng.uniform(-40, 40, n), "elbow_extension": rng.uniform(40, 178, n),
         "pronation": rng.uniform(-60, 60, n), "wrist_flexion": rng.uniform(-40, 40, n),
         "wrist_abduction": rng.uniform(-20, 20, n), "trunk_flexion": np.r_[np.zeros(40), rng.uniform(0, 15, n - 40)]}
    pose = forward_kinematics(ArmGeometry(side=side), q)
    rec = _recording_from_pose(pose, n)
    assert arm_side(rec) == side
    angles = joint_angles(rec)
    for name in ("shoulder_flexion", "shoulder_abduction", "elbow_extension", "wrist_flexion", "wrist_abduction"):
        np.testing.assert_allclose(angles[name], q[name], atol=1e-6)
    # trunk: the sternum (a, 0, -h) from the hip pivot, flexed by phi, moves forward by a (cos phi - 1) + h sin phi
    a, _, h = ArmGeometry().sternum_from_hip_cm
    phi = np.radians(q["trunk_flexion"])
    np.testing.assert_allclose(angles["trunk_displacement_cm"], a * (np.cos(phi) - 1) - h * np.sin(phi), atol=1e-9)


def test_joint_angles_marks_dropped_samples_and_straight_arm_plane():
    n = 50
    q = {"elbow_extension": np.r_[np.full(25, 179.0), np.full(25, 100.0)], "shoulder_flexion": 30.0}
    rec = _recording_from_pose(forward_kinematics(ArmGeometry(), q), n)
    rec.dropped = np.zeros(n, dtype=bool)
    rec.dropped[5:8] = True
    rec.positions[5:8] = 0.0
    rec.orientations[5:8] = 0.0
    angles = joint_angles(rec)
    assert list(angles.columns) == ["time_s", *ANGLE_COLUMNS]
    assert angles.iloc[5:8, 1:].isna().all().all() and angles["time_s"].notna().all()
    assert angles["plane_angle"].iloc[10:25].isna().all()
    assert angles["plane_angle"].iloc[25:].notna().all()


def test_joint_angles_rejects_bad_input():
    rec = types.SimpleNamespace(time=np.arange(4) / 120, positions=np.zeros((4, 4, 3)),
                                orientations=np.zeros((4, 5, 3)), dropped=np.zeros(4, bool), path="x.csv")
    with pytest.raises(ValueError, match=r"x.csv.*shape"):
        joint_angles(rec)
    rec.positions = np.zeros((4, 5, 3))
    with pytest.raises(ValueError, match="side"):
        joint_angles(rec, side="right")


@pytest.fixture(scope="module", params=[False, True], ids=["exact", "g4-noise"])
def cohort(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp("noise" if request.param else "exact")
    write_cohort(folder, seed=3, subjects=["S04", "S12", "C02"], noise=request.param, trials_per_target=2,
                 calibration=False, progress=False)
    return request.param, folder


def _angle_errors(folder):
    truth = read_trials(folder)
    truth = truth[~truth["damaged"]]
    errors = {c: [] for c in ANGLE_COLUMNS}
    for row in truth.itertuples():
        rec = load_recording(folder / "recordings" / row.disk_file)
        measured = joint_angles(rec)
        true = true_angles(folder, row.subject_id, row.file)
        for c in ANGLE_COLUMNS:
            diff = (measured[c] - true[c]).to_numpy()
            errors[c].append(diff[np.isfinite(diff)])
    return {c: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for c, v in errors.items()}


def test_joint_angles_match_ground_truth_on_cohort_files(cohort):
    noisy, folder = cohort
    rms = _angle_errors(folder)
    limit = 3.0 if noisy else 1.0
    for c in ANGLES:
        assert rms[c] < limit, (c, rms[c])
    assert rms["trunk_displacement_cm"] < (0.5 if noisy else 0.01)
    if noisy:  # noise is visible but small
        assert rms["elbow_extension"] > 0.1
