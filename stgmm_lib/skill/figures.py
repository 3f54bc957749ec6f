"""Figures 13-17 of the thesis (chapter 4.4): the latent skill model of the robot demonstrations, the learning
set it is built from and the generalized trajectory executed in PyBullet."""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np

from stgmm_lib.plotting import draw_gmm_ellipses
from stgmm_lib.robot.demonstrations import Demonstration
from stgmm_lib.robot.rv2f import RV2F
from stgmm_lib.robot.simulate import ExecutionResult
from stgmm_lib.skill.latent import SkillModel

__all__ = [
    "figure_demonstrations",
    "figure_variance_extracted",
    "figure_latent_data",
    "figure_latent_gmm",
    "figure_joint_gmm",
    "figure_gmr",
    "figure_tracking_error",
]


def _grid(n: int) -> tuple[plt.Figure, np.ndarray]:
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def figure_demonstrations(demonstrations: Sequence[Demonstration], robot: RV2F, goal_mm: np.ndarray, *,
                          goal_label: str = "A1", joint: int = 2) -> plt.Figure:
    """The learning set: flange paths in the RV-2F frame (side view, x-z) and one joint over time.

    Parameters
    ----------
    demonstrations : sequence of Demonstration
        Joint-space demonstrations (``q_deg`` Mitsubishi joint angles, deg; ``time_s``, s).
    robot : RV2F
        Forward kinematics of the flange.
    goal_mm : array_like, shape (3,)
        Grasp point marked in the side view, mm.
    goal_label : str
        Legend label of the grasp point.
    joint : int
        0-based index of the joint plotted over time (default J3).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for d in demonstrations:
        flange = robot.fk(np.radians(d.q_deg))[:, :3, 3]
        line, = axes[0].plot(flange[:, 0], flange[:, 2], lw=1, label=d.demo_id)
        axes[1].plot(d.time_s, d.q_deg[:, joint], lw=1, color=line.get_color())
    axes[0].plot(goal_mm[0], goal_mm[2], "r*", ms=12, label=goal_label)
    axes[0].set_xlabel("x (mm, RV-2F frame)")
    axes[0].set_ylabel("z (mm)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel(f"J{joint + 1} (deg)")
    fig.suptitle(f"learning set: flange paths (side view) and J{joint + 1}", fontsize=9)
    fig.tight_layout()
    return fig


def figure_variance_extracted(model: SkillModel) -> plt.Figure:
    """Figure 13: variance extracted per component (bars) and cumulative (line), with the threshold."""
    ratio = 100 * model.pca.explained_ratio
    x = np.arange(1, ratio.size + 1)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    colors = ["tab:blue" if i < model.n_components else "lightgrey" for i in range(ratio.size)]
    ax.bar(x, ratio, color=colors, label="component (kept in blue)")
    ax.plot(x, np.cumsum(ratio), "o-", color="black", label="cumulative")
    ax.axhline(100 * model.pca.threshold, color="tab:red", ls="--", lw=1, label=f"{100 * model.pca.threshold:g} % criterion")
    ax.set_xlabel("principal component")
    ax.set_ylabel("variance extracted (%)")
    ax.set_xticks(x)
    ax.set_ylim(0, 105)
    ax.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    return fig


def figure_latent_data(model: SkillModel) -> plt.Figure:
    """Figure 14: demonstrations in the normalised latent space (scores / sqrt(eigenvalue)) with joint loadings."""
    k = model.n_components
    n_demos, n_points, _ = model.demonstrations_deg.shape
    z = model.pca.scores(model.demonstrations_deg.reshape(-1, 6)) / np.sqrt(model.pca.eigenvalues[:k])
    z = z.reshape(n_demos, n_points, k)
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)] or [(0, 0)]
    fig, axes = _grid(len(pairs))
    load = model.pca.rescaled_loadings
    for ax, (i, j) in zip(axes, pairs, strict=True):
        for d in range(n_demos):
            ax.plot(z[d, :, i], z[d, :, j] if j != i else np.zeros(n_points), lw=1, alpha=0.8)
        scale = 0.8 * np.abs(z[..., [i, j]]).max()
        for name, row in zip(model.joint_names, load, strict=True):
            ax.annotate("", xy=(scale * row[i], scale * row[j]), xytext=(0, 0),
                        arrowprops={"arrowstyle": "->", "color": "black", "lw": 0.8})
            ax.text(1.08 * scale * row[i], 1.08 * scale * row[j], name, fontsize=8)
        lim = 1.25 * max(np.abs(z[..., [i, j]]).max(), scale)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel(f"PC{i + 1} (normalised score, SD units)")
        ax.set_ylabel(f"PC{j + 1} (normalised score, SD units)")
    fig.suptitle("demonstrations (lines) and joint loadings (arrows, rescaled)", fontsize=9)
    fig.tight_layout()
    return fig


def figure_latent_gmm(model: SkillModel) -> plt.Figure:
    """Figure 15: the GMM on the centred latent space, one panel per kept component (2-SD ellipses)."""
    data = model.latent_data()
    fig, axes = _grid(model.n_components)
    for j, ax in enumerate(axes):
        ax.plot(data[:, 0], data[:, 1 + j], ".", ms=1.5, color="grey")
        draw_gmm_ellipses(ax, model.latent_gmm, (0, 1 + j), color="tab:red", filled=True)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"PC{j + 1} score (deg)")
        ax.autoscale_view()
    fig.suptitle(f"latent GMM, K = {model.latent_gmm.n_components} (BIC on N_eff = {model.n_effective:.0f} samples)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def _joint_panels(model: SkillModel) -> tuple[plt.Figure, np.ndarray]:
    """One panel per joint with the demonstrations; each title gives the joint's range of motion, because the
    vertical scales differ by two orders of magnitude (J4 and J6 move by tenths of a degree)."""
    fig, axes = _grid(6)
    for i, ax in enumerate(axes):
        for demo in model.demonstrations_deg:
            ax.plot(model.time_s, demo[:, i], color="grey", lw=0.8, alpha=0.7)
        span = np.ptp(model.demonstrations_deg[:, :, i])
        ax.set_title(f"{model.joint_names[i]}: demonstrations span {span:.3g} deg", fontsize=8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{model.joint_names[i]} (deg)")
    return fig, axes


def figure_joint_gmm(model: SkillModel) -> plt.Figure:
    """Figure 16: the latent GMM re-projected to joint space, one panel per joint (2-SD ellipses)."""
    fig, axes = _joint_panels(model)
    for i, ax in enumerate(axes):
        draw_gmm_ellipses(ax, model.joint_gmm, (0, 1 + i), color="tab:red", filled=True)
        ax.autoscale_view()
    fig.suptitle("re-projected GMM (red) over the demonstrations (grey)", fontsize=9)
    fig.tight_layout()
    return fig


def figure_gmr(model: SkillModel) -> plt.Figure:
    """Figure 17: the GMR generalized trajectory per joint, mean and 2-SD band."""
    t, mean, cov = model.generalized_trajectory()
    fig, axes = _joint_panels(model)
    for i, ax in enumerate(axes):
        sd = np.sqrt(cov[:, i, i])
        ax.fill_between(t, mean[:, i] - 2 * sd, mean[:, i] + 2 * sd, color="tab:blue", alpha=0.25)
        ax.plot(t, mean[:, i], color="tab:blue", lw=1.8)
    fig.suptitle("GMR generalized trajectory (blue, 2-SD band) and demonstrations (grey)", fontsize=9)
    fig.tight_layout()
    return fig


def figure_tracking_error(run: ExecutionResult, *, goal_label: str = "A1") -> plt.Figure:
    """Tool tracking error of a trajectory executed in PyBullet, with the two end errors told apart.

    The tracking error is the distance between the executed and the commanded tool path; the goal error is the
    distance of the executed end position from the goal, which is the commanded trajectory's own end bias plus
    the tracking error at the end.
    """
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(run.time_s, run.tracking_error_mm, label="executed - commanded tool path")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error (mm)")
    ax.set_title(f"PyBullet position control: tracking error at the end {run.end_tracking_error_mm:.2f} mm;\n"
                 f"the commanded trajectory ends {run.goal_error_mm:.1f} mm from {goal_label}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
