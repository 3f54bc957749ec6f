"""Thesis Tables B5.1-B8.2 built from an :class:`~stgmm_lib.rl.procedure.RLStatistics`
result and formatted at the precision SPSS prints them."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from stgmm_lib.rl.procedure import RLStatistics
from stgmm_lib.stats.anova import TwoWayAnova
from stgmm_lib.stats.spss_format import SPSS_MAX_DIGITS, format_table

__all__ = ["ThesisTable", "between_subjects_table", "thesis_tables"]

DESCRIPTIVE_DECIMALS = {"Mean": 3, "Std. Deviation": 4, "N": 0}
BETWEEN_SUBJECTS_DECIMALS = {
    "Type III Sum of Squares": 3, "df": 0, "Mean Square": 3, "F": 3, "Sig.": 3, "Partial Eta Squared": 3,
    "R Squared": 3, "Adjusted R Squared": 3,
}
BETWEEN_SUBJECTS_WIDTH_LIMITED = ("Type III Sum of Squares", "Mean Square", "F")
EMM_COMPARISON_DECIMALS = {"Mean Difference (I-J)": 3, "Std. Error": 3, "Sig.": 3, "Lower Bound": 3, "Upper Bound": 3}
POSTHOC_DECIMALS = {**EMM_COMPARISON_DECIMALS, "Std. Error": 4}
ONE_WAY_DESCRIPTIVE_DECIMALS = {
    "N": 0, "Mean": 3, "Std. Deviation": 4, "Std. Error": 4, "Lower Bound": 3, "Upper Bound": 3,
    "Minimum": 1, "Maximum": 1,
}
ONE_WAY_DECIMALS = {"Sum of Squares": 3, "df": 0, "Mean Square": 3, "F": 3, "Sig.": 3}


@dataclass(frozen=True)
class ThesisTable:
    """A table ready to save: ``values`` (numeric), ``formatted`` (str at printed precision) and ``caption``."""

    values: pd.DataFrame
    formatted: pd.DataFrame
    caption: str


def between_subjects_table(anova: TwoWayAnova) -> pd.DataFrame:
    """SPSS "Tests of Between-Subjects Effects" with footnote a (R squared) as two columns on ``Corrected Model``."""
    table = anova.table.copy()
    table["R Squared"] = float("nan")
    table["Adjusted R Squared"] = float("nan")
    table.loc["Corrected Model", ["R Squared", "Adjusted R Squared"]] = [anova.r_squared, anova.adj_r_squared]
    return table


def _format_between_subjects(table: pd.DataFrame) -> pd.DataFrame:
    # The footnote marker "a" on the corrected model's sum of squares takes one digit of the cell.
    return format_table(
        table,
        BETWEEN_SUBJECTS_DECIMALS,
        width_limited=BETWEEN_SUBJECTS_WIDTH_LIMITED,
        footnoted={("Corrected Model", "Type III Sum of Squares"): SPSS_MAX_DIGITS - 1},
    )


def thesis_tables(result: RLStatistics) -> dict[str, ThesisTable]:
    """Tables B5.1, B5.2, B6.1, B6.2, B6.3, B7.1, B8.1 and B8.2 of the thesis from ``result``.

    Parameters
    ----------
    result : RLStatistics
        Output of :func:`~stgmm_lib.rl.procedure.analyse_rl_trials`.

    Returns
    -------
    dict of str to ThesisTable
        Keyed by output id (``"table_b5_1"`` ...). B6 tables describe the model used
        for main effects (without the excluded goals). B8 tables exist only if a goal
        was excluded; they describe the first excluded goal, and further excluded
        goals get ids ``table_b8_1_<goal>`` / ``table_b8_2_<goal>`` (lower case).
    """
    excluded = ", ".join(result.excluded_goals) or "none"
    conf = f"{100 * (1 - result.alpha):g}%"
    full_ss = between_subjects_table(result.full)
    main_ss = between_subjects_table(result.main)
    tables = {
        "table_b5_1": ThesisTable(
            result.full_descriptives,
            format_table(result.full_descriptives, DESCRIPTIVE_DECIMALS),
            "Descriptive statistics of trials to convergence per algorithm and learning goal (all goals)",
        ),
        "table_b5_2": ThesisTable(
            full_ss,
            _format_between_subjects(full_ss),
            "Tests of Between-Subjects Effects, dependent variable trials, all learning goals "
            "(type III sums of squares; R squared of the corrected model in the last two columns)",
        ),
        "table_b6_1": ThesisTable(
            result.main_descriptives,
            format_table(result.main_descriptives, DESCRIPTIVE_DECIMALS),
            f"Descriptive statistics per algorithm and learning goal without the excluded goal(s): {excluded}",
        ),
        "table_b6_2": ThesisTable(
            main_ss,
            _format_between_subjects(main_ss),
            f"Tests of Between-Subjects Effects without the excluded goal(s): {excluded}",
        ),
        "table_b6_3": ThesisTable(
            result.algorithm_comparisons,
            format_table(result.algorithm_comparisons, EMM_COMPARISON_DECIMALS),
            f"Pairwise comparisons of the algorithms' estimated marginal means (I | J), Bonferroni-adjusted "
            f"Sig. and {conf} confidence interval for the difference",
        ),
        "table_b7_1": ThesisTable(
            result.goal_posthoc,
            format_table(result.goal_posthoc, POSTHOC_DECIMALS),
            f"Bonferroni post hoc comparisons of the learning goals' observed means (I | J); error term "
            f"MS(Error) = {result.main.ms_error:.3f}",
        ),
    }
    for k, goal in enumerate(result.excluded_goals):
        suffix = "" if k == 0 else f"_{goal.lower()}"
        desc, anova = result.excluded_descriptives[goal], result.excluded_anova[goal]
        tables[f"table_b8_1{suffix}"] = ThesisTable(
            desc,
            format_table(desc, ONE_WAY_DESCRIPTIVE_DECIMALS),
            f"Descriptives of trials per algorithm for learning goal {goal} ({conf} confidence interval for the mean)",
        )
        tables[f"table_b8_2{suffix}"] = ThesisTable(
            anova,
            format_table(anova, ONE_WAY_DECIMALS),
            f"One-way ANOVA of trials by algorithm for learning goal {goal}",
        )
    return tables
