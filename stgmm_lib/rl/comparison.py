"""Trials to convergence of the regenerated experiment beside the thesis's Table B4.1, and hypotheses H1 and H2.

H1: where principal joints are needed, Dynamic_AS needs fewer trials than Static_AS.
H2: goals that need principal joints cost more trials than goals inside the non-principal space.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from .adaptation import ALGORITHMS
from .experiment import GOAL_ORDER

__all__ = ["THESIS_NON_PRINCIPAL_GOALS", "mean_trials", "means_beside_thesis", "hypotheses_table",
           "hypothesis_verdicts"]

THESIS_NON_PRINCIPAL_GOALS = ("A2",)
"""Goals the thesis treats as learnable within the non-principal joints (section 4.4); the others need principal joints."""

_HYPOTHESIS_ROWS = [f"{a} | {kind} goals" for kind in ("principal", "non-principal") for a in ALGORITHMS]


def _trial_table(frame: pd.DataFrame, name: str) -> pd.DataFrame:
    """``frame`` with its goal column named ``goal``; accepts ``goal`` or ``learning_goal``."""
    if "goal" not in frame.columns and "learning_goal" in frame.columns:
        frame = frame.rename(columns={"learning_goal": "goal"})
    missing = {"goal", "algorithm", "trials"} - set(frame.columns)
    if missing:
        raise ValueError(f"{name} lacks the columns {sorted(missing)}")
    return frame


def mean_trials(frame: pd.DataFrame, goals: Iterable[str], algorithm: str) -> float:
    """Mean trials to convergence of one algorithm over the procedures of some goals (NaN when there are none).

    Parameters
    ----------
    frame : pandas.DataFrame
        Columns ``goal`` (or ``learning_goal``), ``algorithm``, ``trials``; one row per learning procedure.
    goals : iterable of str
        Learning goals pooled.
    algorithm : str
        "Dynamic_AS" or "Static_AS".

    Returns
    -------
    float
        Mean number of trials.
    """
    frame = _trial_table(frame, "frame")
    rows = frame[frame["goal"].isin(list(goals)) & (frame["algorithm"] == algorithm)]
    return float(rows["trials"].mean()) if len(rows) else float("nan")


def means_beside_thesis(results: pd.DataFrame, thesis: pd.DataFrame, needs_principal: Iterable[str]) -> pd.DataFrame:
    """Mean and SD of trials per goal and algorithm, simulation beside the thesis.

    Parameters
    ----------
    results : pandas.DataFrame
        Output of :func:`~stgmm_lib.rl.run_experiment` (columns ``goal, algorithm, trials``).
    thesis : pandas.DataFrame
        Table B4.1 in long format (:func:`stgmm_lib.thesis.reference.load_thesis_rl_trials`).
    needs_principal : iterable of str
        Goals that need principal joints in the simulation.

    Returns
    -------
    pandas.DataFrame
        Index ``"<algorithm> | <goal>"`` (goals in Table B4.1 order), columns ``trials mean/sd (simulation)``,
        ``trials mean/sd (thesis)`` and ``needs principal joints (simulation/thesis)``.
    """
    ours = _trial_table(results, "results").groupby(["goal", "algorithm"])["trials"].agg(["mean", "std"])
    theirs = _trial_table(thesis, "thesis").groupby(["goal", "algorithm"])["trials"].agg(["mean", "std"])
    needs = set(needs_principal)
    order = [(g, a) for g in GOAL_ORDER for a in ALGORITHMS if (g, a) in ours.index]
    order += [key for key in ours.index if key not in order]
    ours, theirs = ours.reindex(order), theirs.reindex(order)
    side = pd.DataFrame({
        "trials mean (simulation)": ours["mean"].to_numpy(), "trials sd (simulation)": ours["std"].to_numpy(),
        "trials mean (thesis)": theirs["mean"].to_numpy(), "trials sd (thesis)": theirs["std"].to_numpy(),
        "needs principal joints (simulation)": [g in needs for g, _ in order],
        "needs principal joints (thesis)": [g not in THESIS_NON_PRINCIPAL_GOALS for g, _ in order],
    }, index=[f"{a} | {g}" for g, a in order])
    return side


def hypotheses_table(results: pd.DataFrame, thesis: pd.DataFrame, needs_principal: Iterable[str]) -> pd.DataFrame:
    """Mean trials by algorithm and by whether the goal needs principal joints, simulation beside the thesis.

    The simulation pools its goals by ``needs_principal``; the thesis by :data:`THESIS_NON_PRINCIPAL_GOALS`.

    Parameters
    ----------
    results, thesis : pandas.DataFrame
        As in :func:`means_beside_thesis`.
    needs_principal : iterable of str
        Goals that need principal joints in the simulation.

    Returns
    -------
    pandas.DataFrame
        Index ``"<algorithm> | principal goals"`` and ``"<algorithm> | non-principal goals"``, columns
        ``simulation`` and ``thesis`` (mean trials; NaN where a group has no procedures).
    """
    results = _trial_table(results, "results")
    thesis = _trial_table(thesis, "thesis")
    needs = set(needs_principal)
    sim_groups = {"principal": [g for g in results["goal"].unique() if g in needs],
                  "non-principal": [g for g in results["goal"].unique() if g not in needs]}
    thesis_groups = {"principal": [g for g in GOAL_ORDER if g not in THESIS_NON_PRINCIPAL_GOALS],
                     "non-principal": list(THESIS_NON_PRINCIPAL_GOALS)}
    rows = {}
    for kind in ("principal", "non-principal"):
        for algorithm in ALGORITHMS:
            rows[f"{algorithm} | {kind} goals"] = {
                "simulation": mean_trials(results, sim_groups[kind], algorithm),
                "thesis": mean_trials(thesis, thesis_groups[kind], algorithm),
            }
    return pd.DataFrame.from_dict(rows, orient="index").loc[_HYPOTHESIS_ROWS]


def hypothesis_verdicts(table: pd.DataFrame, column: str = "simulation") -> dict[str, bool]:
    """Whether H1 and H2 hold in one column of :func:`hypotheses_table`.

    Returns
    -------
    dict
        ``{"H1": Dynamic_AS mean < Static_AS mean on principal goals,
        "H2": both principal-goal means > both non-principal-goal means}``; a comparison with a NaN is False.
    """
    if column not in table.columns:
        raise ValueError(f"hypotheses table has no column {column!r}; it has {list(table.columns)}")
    v = table[column]
    principal = [v[f"{a} | principal goals"] for a in ALGORITHMS]
    non_principal = [v[f"{a} | non-principal goals"] for a in ALGORITHMS]
    h1 = bool(v["Dynamic_AS | principal goals"] < v["Static_AS | principal goals"])
    h2 = bool(np.min(principal) > np.max(non_principal))
    return {"H1": h1, "H2": h2}
