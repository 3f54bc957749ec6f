"""Figures of the robot adaptation (thesis 4.4, Figures 18 and 21), Mountain Car and an adapted reach, for notebook 07.

Each function takes the results the notebook computed and returns the figure; none of them computes a result.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stgmm_lib.robot.simulate import ExecutionResult

from .adaptation import AdaptationResult

__all__ = [
    "figure_mountain_car",
    "figure_trials_beside_thesis",
    "figure_learning_curves",
    "figure_adapted_reach",
    "figure_epsilon_per_trial",
    "trailing_mean",
]

_COLOURS = {"Dynamic_AS": "tab:blue", "Static_AS": "tab:orange"}


def figure_mountain_car(sweep: pd.DataFrame, *, n_runs: int, cut_off: float = 450.0) -> plt.Figure:
    """Mean steps per episode against α for every λ (Sutton and Barto 2018, Figure 12.10).

    Parameters
    ----------
    sweep : DataFrame
        ``mountain_car_sweep`` output: columns ``lam``, ``alpha`` (α × number of tilings), ``mean_steps``, ``sem``.
    n_runs : int
        Runs per point (error bars are drawn when more than one).
    cut_off : float
        Upper end of the axis when some cells diverge (large α with λ near 1), steps per episode.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for lam, cell in sweep.groupby("lam"):
        ax.errorbar(cell["alpha"], cell["mean_steps"], yerr=cell["sem"] if n_runs > 1 else None, marker="o",
                    capsize=2, label=f"λ = {lam:g}")
    if sweep["mean_steps"].max() > cut_off:
        ax.set_ylim(min(150.0, sweep["mean_steps"].min() - 10), cut_off)
    ax.set_xlabel("α × number of tilings (8)")
    ax.set_ylabel("steps per episode, mean of first 50 episodes")
    ax.set_title(f"Mountain Car, SARSA(λ) with replacing traces ({n_runs} run(s) per point)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_trials_beside_thesis(side: pd.DataFrame, goals: Sequence[str], *, needs_principal: Iterable[str],
                                thesis_non_principal: Iterable[str]) -> plt.Figure:
    """Figure 18: mean ± SD trials to convergence per goal and algorithm, simulation beside Table B4.1.

    Parameters
    ----------
    side : DataFrame
        ``means_beside_thesis`` output, indexed ``"<algorithm> | <goal>"``, with the columns ``trials mean
        (simulation)``, ``trials sd (simulation)``, ``trials mean (thesis)`` and ``trials sd (thesis)``.
    goals : sequence of str
        Goals shown, in order.
    needs_principal : iterable of str
        Goals that need a principal joint in the simulation.
    thesis_non_principal : iterable of str
        Goals the thesis treats as learnable with the non-principal joints (A2).
    """
    needs_principal, thesis_non_principal = set(needs_principal), set(thesis_non_principal)
    fig, ax = plt.subplots(figsize=(8, 4.4))
    x = np.arange(len(goals))
    width = 0.2
    for k, algorithm in enumerate(("Dynamic_AS", "Static_AS")):
        rows = [side.loc[f"{algorithm} | {g}"] for g in goals]
        sd = [0.0 if np.isnan(r["trials sd (simulation)"]) else r["trials sd (simulation)"] for r in rows]
        ax.bar(x + (2 * k - 1.5) * width, [r["trials mean (simulation)"] for r in rows], width, yerr=sd,
               color=_COLOURS[algorithm], capsize=3, label=f"{algorithm} (simulation)")
        ax.bar(x + (2 * k - 0.5) * width, [r["trials mean (thesis)"] for r in rows], width,
               yerr=[r["trials sd (thesis)"] for r in rows], color=_COLOURS[algorithm], alpha=0.4, hatch="//",
               capsize=3, label=f"{algorithm} (thesis B4.1)")

    def group(goal: str, principal: bool) -> str:
        return "principal" if principal else "non-principal"

    ax.set_xticks(x, [f"{g}\nsim.: {group(g, g in needs_principal)}\nthesis: {group(g, g not in thesis_non_principal)}"
                      for g in goals], fontsize=8)
    ax.set_xlabel("learning goal (joints it needs: in the simulation / in the thesis)")
    ax.set_yscale("log")
    ax.set_ylim(top=ax.get_ylim()[1] * 10)  # room for the legend above the bars
    ax.set_ylabel("trials to convergence (mean ± SD, log scale)")
    ax.set_title("Dynamic versus static action space (abort and re-learn)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at every position, over fewer values at the start (same length)."""
    values = np.asarray(values, dtype=float)
    total = np.cumsum(np.concatenate([[0.0], values]))
    n = np.arange(1, values.size + 1)
    start = np.maximum(n - int(window), 0)
    return (total[n] - total[start]) / (n - start)


def figure_learning_curves(results: Mapping[tuple[str, str], AdaptationResult], goals: Sequence[str], *,
                           timeout_return: Mapping[str, float], window: int = 25) -> plt.Figure:
    """Figure 21: accumulated reward per trial of one run per goal and algorithm, with the action-space events.

    Parameters
    ----------
    results : mapping
        ``(goal, algorithm) -> AdaptationResult`` of one run.
    goals : sequence of str
        Goals drawn, in order.
    timeout_return : mapping
        Per goal, the accumulated reward of a trial that times out without moving (the number of steps of a trial
        times minus the starting distance, mm); drawn as a dotted level.
    window : int
        Trials in the trailing mean (fewer at the start, so trial 1 is drawn too).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, algorithm in zip(axes, ("Dynamic_AS", "Static_AS"), strict=True):
        for goal in goals:
            r = results[(goal, algorithm)]
            trials = np.arange(1, r.trials + 1)
            line, = ax.plot(trials, trailing_mean(r.returns, window), lw=1.2,
                            marker="." if r.trials < 100 else None, label=f"{goal} ({r.trials} trials)")
            ax.axhline(timeout_return[goal], color=line.get_color(), ls=(0, (1, 3)), lw=0.8)
            for trial, _ in r.events:
                ax.axvline(trial, color=line.get_color(), ls=":", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("trial")
        ax.set_title(f"{algorithm}, run 1 (vertical dotted: action space grows / restarts)", fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel(f"accumulated reward per trial (mm, trailing mean of ≤ {window})")
    fig.text(0.5, 0.005, "horizontal dotted: a trial that times out at the starting distance", ha="center",
             fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def figure_adapted_reach(image: np.ndarray, original_mm: np.ndarray, executed: ExecutionResult, *,
                         goal: str, goals_mm: Mapping[str, np.ndarray]) -> plt.Figure:
    """The robot at the end of an adapted reach (PyBullet image) and the flange path in a front view.

    Parameters
    ----------
    image : ndarray, shape (h, w, 3)
        ``render_image`` of the final posture.
    original_mm : ndarray, shape (n, 3)
        Flange path of the generalized trajectory, mm.
    executed : ExecutionResult
        The PyBullet execution of the adapted trajectory.
    goal : str
        Goal the reach was adapted to.
    goals_mm : mapping
        Goal positions of Table B3.1, mm (A1 and ``goal`` are marked).
    """
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.2, 1]})
    axes[0].imshow(image)
    axes[0].set_axis_off()
    axes[0].set_title(f"RV-2F in PyBullet at the end of the reach adapted to {goal}", fontsize=9)
    axes[1].plot(original_mm[:, 1], original_mm[:, 2], "k--", lw=1, label="generalized trajectory (to A1)")
    axes[1].plot(executed.tool_path_mm[:, 1], executed.tool_path_mm[:, 2], lw=1.5, label=f"executed, adapted to {goal}")
    for name in ("A1", goal):
        axes[1].plot(*goals_mm[name][[1, 2]], "r*", ms=10)
        axes[1].annotate(name, goals_mm[name][[1, 2]], textcoords="offset points", xytext=(5, 5))
    axes[1].set_xlabel("y (mm, base frame)")
    axes[1].set_ylabel("z (mm)")
    axes[1].set_title(f"flange path (front view); end {executed.goal_error_mm:.1f} mm from {goal}", fontsize=9)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def figure_epsilon_per_trial(results: Mapping[tuple[str, str], AdaptationResult], goals: Sequence[str]) -> plt.Figure:
    """The adaptive ε of Dynamic_AS at the end of every trial of one run per goal, expansions marked.

    Parameters
    ----------
    results : mapping
        ``(goal, algorithm) -> AdaptationResult`` of one run (the ``"Dynamic_AS"`` entries are drawn).
    goals : sequence of str
        Goals drawn, in order.
    """
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for goal in goals:
        r = results[(goal, "Dynamic_AS")]
        line, = ax.plot(np.arange(1, r.trials + 1), r.epsilons, lw=1, label=f"{goal} ({r.trials} trials)")
        for trial, text in r.events:
            ax.axvline(trial, color=line.get_color(), ls=":", lw=1)
            ax.annotate(text.split()[0], (trial, 0.5), color=line.get_color(), fontsize=7, rotation=90,
                        textcoords="offset points", xytext=(2, 0))
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("ε at the end of the trial (log scale)")
    ax.set_title("Dynamic_AS, run 1: adaptive ε per trial (dotted: a joint is added)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
