"""The thesis's form of the shoulder angles (Table A4.1, Table 1): definition, geometry, and what it leaves unchanged."""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from data_synth.arm_model import ArmGeometry, forward_kinematics
from data_synth.movements import CONTROL_TRUNK_CM, NOMINAL_CONTROL_ELBOW_DEG, place_targets
from data_synth.reaching import aim_shoulder
from stgmm_lib.divergence import symmetric_kl
from stgmm_lib.mixture import fit_gmm
from stgmm_lib.stroke import scale_to_unit, thesis_shoulder_angle, with_thesis_form
from stgmm_lib.stroke.kinematics import joint_angles
from stgmm_lib.thesis import load_reference

PUBLISHED = load_reference()
PUBLISHED = PUBLISHED[PUBLISHED["table_id"] == "table_1"].set_index(["row", "column"])["value"].astype(str)
NAMES = {"NC": "Near center", "FC": "Far center", "FCL": "Far contralateral", "FIL": "Far ipsilateral"}


def published(row: str, target: str, statistic: str) -> float:
    return float(PUBLISHED[(row, f"{NAMES[target]} {statistic}")])


def test_thesis_form_is_the_complement_wrapped():
    np.testing.assert_allclose(thesis_shoulder_angle([0.0, 90.0, -90.0, 30.0, 135.0, 180.0]),
                               [90.0, 0.0, 180.0, 60.0, -45.0, -90.0])


def test_joint_angles_in_thesis_form():
    rng = np.random.default_rng(4)
    n = 60
    q = {"shoulder_flexion": rng.uniform(-20, 80, n), "shoulder_abduction": rng.uniform(-30, 70, n),
         "elbow_extension": rng.uniform(60, 170, n)}
    pose = forward_kinematics(ArmGeometry(), q)
    euler = Rotation.from_matrix(pose.rotations.reshape(-1, 3, 3)).as_euler("ZYX", degrees=True).reshape(n, 5, 3)
    rec = types.SimpleNamespace(time=np.arange(n) / 120.0, positions=pose.positions, orientations=euler,
                                dropped=np.zeros(n, dtype=bool), path=None)
    kit = joint_angles(rec)
    thesis = joint_angles(rec, shoulder_convention="thesis")
    for column in ("shoulder_flexion", "shoulder_abduction"):
        np.testing.assert_allclose(thesis[column], 90.0 - kit[column], atol=1e-9)
        np.testing.assert_allclose(kit[column], q[column], atol=1e-6)
    np.testing.assert_allclose(thesis["elbow_extension"], kit["elbow_extension"])
    with pytest.raises(ValueError, match="shoulder_convention"):
        joint_angles(rec, shoulder_convention="isb")


def test_measures_get_the_thesis_form_columns():
    import pandas as pd

    measures = pd.DataFrame({"final_SA_deg": [10.0, -20.0], "final_SE_deg": [60.0, 5.0]})
    out = with_thesis_form(measures)
    np.testing.assert_allclose(out["final_SA_thesis_deg"], [80.0, 110.0])
    np.testing.assert_allclose(out["final_SE_thesis_deg"], [30.0, 85.0])
    assert "final_SA_thesis_deg" not in measures


def _reachable(target: str) -> tuple[np.ndarray, np.ndarray]:
    """Kit shoulder flexion and abduction of every elbow swivel that puts a control's hand (Table 1 elbow angle) on a
    table target of the kit's geometry with the upper arm below the shoulder's horizontal plane."""
    geometry = ArmGeometry()
    targets = place_targets(geometry, 25.0)
    swivel = np.arange(-180.0, 180.0, 1.0)
    n = len(swivel)
    posture = {"elbow_extension": NOMINAL_CONTROL_ELBOW_DEG[target], "pronation": 20.0, "wrist_flexion": -10.0,
               "wrist_abduction": 5.0, "trunk_flexion": float(np.degrees(np.arcsin(CONTROL_TRUNK_CM / 35.0))),
               "girdle_elevation": 2.0, "girdle_protraction": 3.0}
    aim = aim_shoulder(geometry, {k: np.full(n, v) for k, v in posture.items()}, np.tile(targets[target], (n, 1)),
                       swivel, check=False)
    f, a = np.radians(aim["shoulder_flexion"]), np.radians(aim["shoulder_abduction"])
    below = (np.cos(f) > 0) & (1.0 / np.sqrt(1.0 + np.tan(f) ** 2 + np.tan(a) ** 2) > 0.05)
    return aim["shoulder_flexion"][below], aim["shoulder_abduction"][below]


@pytest.mark.parametrize("target", ["NC", "FC", "FIL"])
def test_published_control_se_is_out_of_reach_in_the_kits_form(target):
    """A control's published SE final angle (10.6-21.1 deg) would need an upper arm so low that the hand cannot reach
    the table target at the published elbow angle; in the thesis's form it lies inside the reachable range."""
    flexion, _ = _reachable(target)
    mean, sd = published("Control | SE FA", target, "mean"), published("Control | SE FA", target, "SD")
    assert flexion.min() > mean + (sd if target in ("NC", "FC") else 0.0)
    assert thesis_shoulder_angle(flexion).min() < mean < thesis_shoulder_angle(flexion).max()


@pytest.mark.parametrize("target", ["FC", "FCL"])
def test_published_control_sa_is_out_of_reach_in_the_kits_form(target):
    """The published SA final angles to the far centre and contralateral targets (84.5, 98.7 deg) would be a frontal
    abduction at or above the horizontal; the reachable abductions of those reaches are far below."""
    _, abduction = _reachable(target)
    mean, sd = published("Control | SA FA", target, "mean"), published("Control | SA FA", target, "SD")
    assert abduction.max() < mean - 2 * sd
    assert thesis_shoulder_angle(abduction).min() < mean + sd


def test_kld_does_not_depend_on_the_form():
    """Eq. 3.3 scaling maps 90 - x to minus the scaled x, so the ST-GMMs are mirror images and the KLD is the same."""
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 60)

    def trials(amplitude: float) -> list[np.ndarray]:
        return [20.0 + amplitude * np.sin(np.pi * t / 2) + rng.normal(0, 1.0, t.size) for _ in range(8)]

    a, b = trials(40.0), trials(55.0)
    points = {}
    for name, form in (("kit", lambda x: x), ("thesis", thesis_shoulder_angle)):
        models = []
        for group in (a, b):
            xy = np.concatenate([np.column_stack([t, scale_to_unit(form(x))]) for x in group])
            models.append(fit_gmm(xy, k_range=range(2, 5), random_state=0).gmm)
        points[name] = symmetric_kl(*models)
    assert points["thesis"] == pytest.approx(points["kit"], rel=1e-6)
