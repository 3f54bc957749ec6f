"""Synthetic phantom demonstrations, the demonstration file format and the end-to-end skill model."""

import numpy as np
import pandas as pd
import pytest

from data_synth.demonstrations import SAMPLE_RATE_HZ, generate_phantom_demonstrations, write_synthetic_demonstrations
from stgmm_lib.skill.latent import build_skill_model
from stgmm_lib.robot import LEARNING_GOALS, RV2F
from stgmm_lib.robot.demonstrations import (
    Demonstration,
    load_demonstrations,
    load_learning_set,
    motoman_to_rv2f,
    prepare_demonstrations,
    read_demonstration,
    to_joint_space,
    write_demonstration,
)
from stgmm_lib.robot.simulate import execute_trajectory


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demos")
    selection = write_synthetic_demonstrations(folder, n=50, seed=0)
    return folder, selection


def test_eq_b2_1_scales_by_20():
    np.testing.assert_allclose(motoman_to_rv2f([22.5, 0.0, 10.0]), [450.0, 0.0, 200.0])


def test_phantom_demonstrations_sampled_at_240_hz_and_end_at_a1():
    demos = generate_phantom_demonstrations(5, seed=1)
    for d in demos:
        np.testing.assert_allclose(np.diff(d.time_s), 1.0 / SAMPLE_RATE_HZ)
        assert np.linalg.norm(motoman_to_rv2f(d.position_motoman[-1]) - LEARNING_GOALS["A1"]) < 5.0
        assert 1.2 < d.duration_s < 2.2


def test_screening_rejects_with_reasons_and_draws_six(prepared):
    folder, selection = prepared
    accepted = selection["status"] == "accepted"
    assert 6 <= accepted.sum() < 50  # some phantom demonstrations are not executable by the RV-2F
    assert (selection.loc[~accepted, "reason"].str.len() > 0).all()
    assert selection["learning_set"].sum() == 6 and selection.loc[selection["learning_set"], "status"].eq("accepted").all()
    robot = RV2F()
    for demo in load_learning_set(folder):
        q = np.radians(demo.q_deg)
        assert robot.within_limits(q).all()
        np.testing.assert_allclose(robot.fk(q)[:, :3, 3], demo.position_mm, atol=0.01)


def test_learning_set_draw_is_seeded(tmp_path):
    demos = [Demonstration(d.demo_id, d.time_s, None, motoman_to_rv2f(d.position_motoman), d.rotvec_deg)
             for d in generate_phantom_demonstrations(20, seed=3)]
    a = prepare_demonstrations(demos, tmp_path / "a", seed=5)
    b = prepare_demonstrations(demos, tmp_path / "b", seed=5)
    pd.testing.assert_frame_equal(a, b)


def test_user_joint_recordings_and_bad_files(tmp_path):
    t = np.arange(50) / 100.0
    q = np.tile([0.0, 30.0, 100.0, 0.0, 50.0, 0.0], (50, 1)) + np.linspace(0, 5, 50)[:, None]
    write_demonstration(tmp_path / "kinesthetic_01.csv", Demonstration("kinesthetic_01", t, q))
    (tmp_path / "broken.csv").write_text("time_s,J1_deg\n0,1\n0.1,2\n")
    loaded = load_demonstrations(tmp_path)
    assert [d.demo_id for d in loaded.demonstrations] == ["kinesthetic_01"]
    assert "broken.csv" in loaded.skipped and "missing" in loaded.skipped["broken.csv"]
    np.testing.assert_allclose(loaded.demonstrations[0].q_deg, q, atol=1e-6)
    assert to_joint_space(loaded.demonstrations[0])[1] == ""
    too_far = Demonstration("far", t, q + [0, 0, 80.0, 0, 0, 0])
    assert "J3" in to_joint_space(too_far)[1]
    with pytest.raises(ValueError, match="time_s"):
        (tmp_path / "notime.csv").write_text("J1_deg\n1\n")
        read_demonstration(tmp_path / "notime.csv")


def test_generalized_trajectory_reaches_a1_in_pybullet(prepared):
    folder, _ = prepared
    demos = load_learning_set(folder)
    model = build_skill_model([(d.time_s, d.q_deg) for d in demos], n_points=100, k_range=range(2, 16))
    dt = 1.0 / 240.0
    result = execute_trajectory(model.generalized_q_rad(dt), dt, goal_mm=LEARNING_GOALS["A1"])
    assert result.goal_error_mm < 5.0
    assert len(model.non_principal) >= 1 and abs(model.moc_percent.sum() - 100.0) < 1e-9
