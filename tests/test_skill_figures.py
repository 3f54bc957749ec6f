"""The skill part's figures: the learning set, the joint panels' ranges and the two end errors of an execution."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from stgmm_lib.robot import LEARNING_GOALS, RV2F, Demonstration, ExecutionResult
from stgmm_lib.skill import build_skill_model, figure_demonstrations, figure_joint_gmm, figure_tracking_error


def _demonstrations(n=4, seed=1):
    rng = np.random.default_rng(seed)
    start, end = np.array([-5.0, 40.0, 110.0, 0.0, 30.0, 0.0]), np.array([0.0, 63.8, 64.2, 0.0, 52.0, 0.0])
    demos = []
    for i in range(n):
        t = np.linspace(0.0, rng.uniform(1.2, 1.8), 200)
        s = t / t[-1]
        m = 10 * s**3 - 15 * s**4 + 6 * s**5
        first = start + rng.normal(0, [3, 4, 6, 0.05, 4, 0.05])
        demos.append(Demonstration(f"demo_{i:03d}", t, first + np.outer(m, end - first)))
    return demos


def test_demonstrations_figure_has_one_labelled_path_per_demonstration():
    demos = _demonstrations()
    fig = figure_demonstrations(demos, RV2F(), LEARNING_GOALS["A1"], goal_label="A1")
    side, joint = fig.axes
    labels = [line.get_label() for line in side.lines]
    assert labels == [d.demo_id for d in demos] + ["A1"]
    assert side.get_xlabel().startswith("x (mm") and joint.get_ylabel() == "J3 (deg)"
    np.testing.assert_allclose(joint.lines[1].get_ydata(), demos[1].q_deg[:, 2])
    plt.close(fig)


def test_joint_panels_state_each_joints_range():
    model = build_skill_model([(d.time_s, d.q_deg) for d in _demonstrations(n=5)], n_points=60, k_range=range(2, 5))
    fig = figure_joint_gmm(model)
    spans = np.ptp(model.demonstrations_deg, axis=(0, 1))
    for ax, name, span in zip(fig.axes, model.joint_names, spans, strict=True):
        assert ax.get_title() == f"{name}: demonstrations span {span:.3g} deg"
    plt.close(fig)


def test_tracking_error_figure_tells_the_end_errors_apart():
    t = np.linspace(0.0, 2.0, 50)
    error = np.where(t < 1.5, 2.0, 0.0)
    run = ExecutionResult(t, np.zeros((50, 6)), np.zeros((50, 6)), np.zeros((50, 3)), np.zeros((50, 3)), error,
                          0.0, np.zeros(3), 1.25)
    fig = figure_tracking_error(run, goal_label="A1")
    ax = fig.axes[0]
    assert "tracking error at the end 0.00 mm" in ax.get_title()
    assert "ends 1.2 mm from A1" in ax.get_title()
    assert ax.get_ylabel() == "tracking error (mm)"
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), error)
    plt.close(fig)
