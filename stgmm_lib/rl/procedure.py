"""The statistical procedure of thesis section 4.3.5 for robot-learning trial counts.

1. Full factorial two-way ANOVA of ``trials`` with fixed factors algorithm and
   learning goal (type III sums of squares).
2. If the interaction is significant, the goal(s) causing it are identified and
   the two-way ANOVA is repeated without them; main effects are then assessed by
   Bonferroni-adjusted pairwise comparisons of the algorithms' estimated marginal
   means and Bonferroni post hoc tests between the remaining goals.
3. Each excluded goal gets a one-way ANOVA of trials by algorithm.

Identifying the culprit goals (the thesis chose A2 from the profile plot): greedy
backward elimination on the interaction test. At each step the full factorial
model is refitted once without each remaining goal, and the goal whose removal
gives the smallest interaction F (largest p-value) is excluded. Elimination stops
as soon as the interaction is no longer significant at ``alpha``, or when only two
goals would remain (then ``interaction_resolved`` is False).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from stgmm_lib.rl.trials_table import validate_trials_table
from stgmm_lib.stats.anova import TwoWayAnova, one_way_anova, two_way_anova
from stgmm_lib.stats.comparisons import bonferroni_posthoc, emm_pairwise_comparisons
from stgmm_lib.stats.descriptives import cell_descriptives, group_descriptives

__all__ = [
    "ALGORITHM",
    "LEARNING_GOAL",
    "REGENERATED_TRIALS_FILE",
    "FACTOR_LABELS",
    "RLStatistics",
    "fit_trials_anova",
    "find_interaction_goals",
    "analyse_rl_trials",
]

ALGORITHM, LEARNING_GOAL = "Algorithm", "Learning_Goal"
REGENERATED_TRIALS_FILE = "rl_trials_regenerated.csv"
FACTOR_LABELS = {"algorithm": ALGORITHM, "learning_goal": LEARNING_GOAL}


@dataclass(frozen=True)
class RLStatistics:
    """Result of :func:`analyse_rl_trials`.

    Attributes
    ----------
    full : TwoWayAnova
        Full factorial model on all goals (thesis Table B5.2).
    full_descriptives : pandas.DataFrame
        Cell and margin descriptives of all goals (Table B5.1).
    interaction_significant : bool
        Whether the full model's interaction is significant at ``alpha``.
    excluded_goals : tuple of str
        Goals identified as causing the interaction, in order of exclusion (empty if none).
    elimination : pandas.DataFrame
        One row per (step, candidate goal) tried: ``step``, ``removed_goal``,
        ``interaction_F``, ``interaction_df``, ``interaction_p`` and ``chosen``.
    interaction_resolved : bool
        Whether the model used for main effects has a non-significant interaction.
    main : TwoWayAnova
        Model used for main effects: the full one if the interaction is not
        significant, else the one without ``excluded_goals`` (Table B6.2).
    main_descriptives : pandas.DataFrame
        Descriptives of ``main``'s data (Table B6.1).
    algorithm_comparisons : pandas.DataFrame
        Bonferroni pairwise comparisons of the algorithms' EMMs in ``main`` (Table B6.3).
    goal_posthoc : pandas.DataFrame
        Bonferroni post hoc comparisons of the goals' observed means in ``main`` (Table B7.1).
    excluded_descriptives, excluded_anova : dict of str to pandas.DataFrame
        Per excluded goal: one-way descriptives by algorithm (Table B8.1) and the
        one-way ANOVA of trials by algorithm (Table B8.2).
    alpha : float
        Significance level used.
    """

    full: TwoWayAnova
    full_descriptives: pd.DataFrame
    interaction_significant: bool
    excluded_goals: tuple[str, ...]
    elimination: pd.DataFrame
    interaction_resolved: bool
    main: TwoWayAnova
    main_descriptives: pd.DataFrame
    algorithm_comparisons: pd.DataFrame
    goal_posthoc: pd.DataFrame
    excluded_descriptives: dict[str, pd.DataFrame] = field(default_factory=dict)
    excluded_anova: dict[str, pd.DataFrame] = field(default_factory=dict)
    alpha: float = 0.05


def fit_trials_anova(trials: pd.DataFrame) -> TwoWayAnova:
    """Full factorial type III ANOVA of ``trials`` by ``algorithm`` and ``learning_goal``."""
    return two_way_anova(
        trials, response="trials", factor_a="algorithm", factor_b="learning_goal", labels=FACTOR_LABELS
    )


def _interaction_test(anova: TwoWayAnova) -> tuple[float, int, float]:
    row = anova.table.loc[anova.interaction_name]
    return float(row["F"]), int(row["df"]), float(row["Sig."])


def find_interaction_goals(trials: pd.DataFrame, *, alpha: float = 0.05) -> tuple[tuple[str, ...], pd.DataFrame, bool]:
    """Identify the learning goals causing a significant algorithm x goal interaction.

    Greedy backward elimination (see the module docstring): repeatedly drop the goal
    whose removal minimises the interaction F until the interaction is not
    significant at ``alpha`` or two goals remain.

    Parameters
    ----------
    trials : pandas.DataFrame
        Long table ``learning_goal, run, algorithm, trials``.
    alpha : float, optional
        Significance level of the interaction test.

    Returns
    -------
    excluded : tuple of str
        Goals in order of exclusion (empty if the full model's interaction is not significant).
    elimination : pandas.DataFrame
        Every candidate tried (columns ``step, removed_goal, interaction_F,
        interaction_df, interaction_p, chosen``).
    resolved : bool
        Whether the interaction is non-significant after the exclusions.
    """
    trials = validate_trials_table(trials)
    _, _, p_value = _interaction_test(fit_trials_anova(trials))
    excluded: list[str] = []
    records = []
    remaining = trials
    step = 0
    while p_value < alpha and remaining["learning_goal"].nunique() > 2:
        step += 1
        candidates = []
        for goal in sorted(remaining["learning_goal"].unique()):
            f_value, df, p = _interaction_test(fit_trials_anova(remaining[remaining["learning_goal"] != goal]))
            candidates.append({"step": step, "removed_goal": goal, "interaction_F": f_value,
                               "interaction_df": df, "interaction_p": p, "chosen": False})
        best = min(range(len(candidates)), key=lambda i: candidates[i]["interaction_F"])
        candidates[best]["chosen"] = True
        records.extend(candidates)
        goal = candidates[best]["removed_goal"]
        excluded.append(goal)
        p_value = candidates[best]["interaction_p"]
        remaining = remaining[remaining["learning_goal"] != goal]
    elimination = pd.DataFrame.from_records(
        records, columns=["step", "removed_goal", "interaction_F", "interaction_df", "interaction_p", "chosen"]
    )
    return tuple(excluded), elimination, bool(p_value >= alpha)


def analyse_rl_trials(trials: pd.DataFrame, *, alpha: float = 0.05) -> RLStatistics:
    """Run the procedure of thesis section 4.3.5 on a long table of trials to convergence.

    Parameters
    ----------
    trials : pandas.DataFrame
        Long table ``learning_goal, run, algorithm, trials`` (any goals and
        algorithms, at least two of each; unequal run counts are allowed).
    alpha : float, optional
        Significance level of all tests and 1 - confidence of all intervals.

    Returns
    -------
    RLStatistics
        All models and tables of the procedure.
    """
    trials = validate_trials_table(trials)
    full = fit_trials_anova(trials)
    descriptives = dict(response="trials", row_factor="algorithm", col_factor="learning_goal")
    _, _, p_interaction = _interaction_test(full)
    excluded, elimination, resolved = find_interaction_goals(trials, alpha=alpha)
    kept = trials[~trials["learning_goal"].isin(excluded)]
    main = fit_trials_anova(kept) if excluded else full
    excluded_descriptives, excluded_anova = {}, {}
    for goal in excluded:
        subset = trials[trials["learning_goal"] == goal]
        excluded_descriptives[goal] = group_descriptives(
            subset, response="trials", factor="algorithm", confidence=1 - alpha
        )
        excluded_anova[goal] = one_way_anova(subset, response="trials", factor="algorithm")
    return RLStatistics(
        full=full,
        full_descriptives=cell_descriptives(trials, **descriptives),
        interaction_significant=bool(p_interaction < alpha),
        excluded_goals=excluded,
        elimination=elimination,
        interaction_resolved=resolved,
        main=main,
        main_descriptives=cell_descriptives(kept, **descriptives),
        algorithm_comparisons=emm_pairwise_comparisons(main, ALGORITHM, alpha=alpha),
        goal_posthoc=bonferroni_posthoc(main, LEARNING_GOAL, alpha=alpha),
        excluded_descriptives=excluded_descriptives,
        excluded_anova=excluded_anova,
        alpha=alpha,
    )

