"""RV-2F-1D kinematics, URDF and PyBullet execution."""

import numpy as np
import pytest

from stgmm_lib.robot import LEARNING_GOALS, RV2F, IKError
from stgmm_lib.robot import kinematics
from stgmm_lib.robot.simulate import execute_trajectory, link_frame_positions, render_image
from stgmm_lib.robot.urdf import generate_urdf, write_urdf


@pytest.fixture(scope="module")
def robot():
    return RV2F()


def _random_postures(robot, n, seed):
    lim = robot.joint_limits
    return np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], (n, 6))


def test_fk_follows_table_b2_1_at_home(robot):
    frames = robot.frames(robot.home)
    # upper arm vertical (d1 + a2), elbow offset a3 up, forearm d4 forward, flange d6 down
    np.testing.assert_allclose(frames[:, :3, 3][[1, 2, 3, 4, 6]],
                               [[0, 0, 295], [0, 0, 525], [0, 0, 575], [270, 0, 575], [270, 0, 505]], atol=1e-9)
    np.testing.assert_allclose(robot.fk(robot.home)[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)


def test_fk_vectorised_matches_single(robot):
    q = _random_postures(robot, 5, 1)
    np.testing.assert_allclose(robot.fk(q), np.stack([robot.fk(x) for x in q]))
    with pytest.raises(ValueError, match="shape"):
        robot.fk(np.zeros(5))


def test_jacobian_matches_finite_differences(robot):
    q = _random_postures(robot, 1, 2)[0]
    J = robot.jacobian(q)
    eps = 1e-6
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        dp = (robot.fk(q + dq)[:3, 3] - robot.fk(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(J[:3, j], dp, atol=1e-5)


def test_pybullet_link_frames_match_numpy_fk(robot):
    q = _random_postures(robot, 100, 3)
    bullet = link_frame_positions(q)
    numpy_frames = robot.frames(q)[:, :, :3, 3]
    assert np.abs(bullet - numpy_frames).max() < 0.01


def test_generated_urdf_is_written_outside_the_source_tree(tmp_path):
    path = write_urdf(tmp_path)
    assert path.read_text() == generate_urdf()
    assert "stgmm_lib" not in str(RV2F().urdf_path().parent)


@pytest.mark.parametrize("goal", sorted(LEARNING_GOALS))
def test_learning_goals_reachable_tool_down_within_limits(robot, goal):
    q = robot.ik(LEARNING_GOALS[goal], orientation="down")
    T = robot.fk(q)
    assert np.linalg.norm(T[:3, 3] - LEARNING_GOALS[goal]) < 0.01
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)
    assert robot.within_limits(q)
    assert abs(np.degrees(q[0])) < 10.0  # goals in front are reached with J1 near 0 in Mitsubishi angles


def _outside_base(position_mm) -> bool:
    from stgmm_lib.robot.inverse import check_outside_base

    try:
        check_outside_base(position_mm)
    except IKError:
        return False
    return True


def test_ik_round_trip_random_postures(robot):
    postures = [q for q in _random_postures(robot, 30, 4) if _outside_base(robot.fk(q)[:3, 3])]
    assert len(postures) >= 25  # within the joint limits, a few postures fold the flange into the robot's column
    for q in postures:
        T = robot.fk(q)
        solutions = robot.ik_solutions(T[:3, 3], q0=q, orientation=T[:3, :3])
        assert solutions, "the posture itself is a solution"
        np.testing.assert_allclose(robot.fk(solutions[0]), T, atol=1e-6)
        assert all(robot.within_limits(s) for s in solutions)
        # the seed posture itself is among the branches, so the nearest solution is it (up to whole turns)
        assert np.linalg.norm(solutions[0] - q) < 1e-6


def test_ik_keeps_seed_orientation_and_rejects_unreachable(robot):
    q = robot.ik([400.0, 50.0, 300.0])
    np.testing.assert_allclose(robot.fk(q)[:3, :3], robot.fk(robot.home)[:3, :3], atol=1e-9)
    with pytest.raises(IKError, match="no inverse-kinematics solution"):
        robot.ik([900.0, 0.0, 200.0], orientation="down")
    with pytest.raises(ValueError, match="orientation"):
        robot.ik([400.0, 0.0, 200.0], orientation="up")


def test_a_target_inside_the_base_or_below_the_floor_is_refused(robot):
    """solve_pose((0, 0, 0)) used to return postures with the flange inside the robot's base."""
    from stgmm_lib.robot import solve_pose

    down = np.diag([1.0, -1.0, -1.0])
    for position, problem in (((0.0, 0.0, 0.0), r"\(0, 0, 0\) mm lies inside the robot's base"),
                              ((50.0, 40.0, 250.0), r"inside the robot's base \(64 mm from the J1 axis, below 295 mm"),
                              ((400.0, 0.0, -5.0), "below the floor")):
        assert solve_pose(np.array([400.0, 0.0, 200.0]), down)  # a reachable target has solutions
        with pytest.raises(IKError, match=problem):
            solve_pose(np.array(position), down)
        with pytest.raises(IKError, match=problem):
            robot.ik(list(position), orientation="down")


def test_joint_mapping_round_trip():
    q = np.radians([10.0, -20.0, 30.0, 40.0, 50.0, 60.0])
    np.testing.assert_allclose(kinematics.joint_angles_from_dh(kinematics.dh_theta(q)), q)


def test_execute_trajectory_reaches_goal(robot):
    q_end = robot.ik(LEARNING_GOALS["A2"], orientation="down")
    s = np.linspace(0.0, 1.0, 241)[:, None]
    q_traj = robot.home + (q_end - robot.home) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    result = execute_trajectory(q_traj, 1.0 / 240.0, goal_mm=LEARNING_GOALS["A2"], settle_s=0.25)
    assert result.goal_error_mm < 0.1
    assert result.end_tracking_error_mm < 0.1
    assert result.q_executed.shape == result.q_commanded.shape == (result.time_s.size, 6)
    with pytest.raises(ValueError, match="q_traj"):
        execute_trajectory(np.zeros((3, 5)), 0.01)


def test_render_image_headless(robot):
    image = render_image(robot.home, width=64, height=48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5  # not a blank frame


def test_limit_and_speed_violations_name_joint_value_and_time():
    t = np.arange(5) * 0.1
    q = np.tile(np.radians(kinematics.HOME_POSTURE_DEG), (5, 1))
    assert kinematics.limit_violation(q, t) == "" and kinematics.speed_violation(t, q) == ""
    q[3, 2] = np.radians(-4.2)  # J3 below its 0 deg limit
    assert kinematics.limit_violation(q, t) == "J3 = -4.2 deg outside its range 0...160 deg at t = 0.300 s"
    assert kinematics.limit_violation(q) == "J3 = -4.2 deg outside its range 0...160 deg at sample 3"
    # J3 first exceeds its speed at t = 0.2 s; the message gives its peak speed on the path and when that occurs
    assert kinematics.speed_violation(t, q) == "J3 speed 942 deg/s exceeds the RV-2F's 300 deg/s at t = 0.400 s"


def test_urdf_joint_velocity_limits_are_the_rv2f_speeds():
    import xml.etree.ElementTree as ET

    joints = [j for j in ET.fromstring(generate_urdf()).iter("joint") if j.get("type") == "revolute"]
    velocity = np.array([float(j.find("limit").get("velocity")) for j in joints])
    np.testing.assert_allclose(np.degrees(velocity), kinematics.JOINT_SPEED_LIMITS_DEG_S, rtol=1e-5)
