"""Checks of the thesis's printed chapter 4 statistics against values computed from Table B4.1.

Two sources of printed values are used, both shipped in ``stgmm_lib/thesis/data``:
``thesis_values.csv`` (the appendix tables, keyed by output id, row and column) and
``thesis_text_values_ch4.csv`` (numbers quoted in the text of section 4.4).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from importlib import resources

import numpy as np
import pandas as pd

from stgmm_lib.rl.procedure import ALGORITHM, LEARNING_GOAL, RLStatistics
from stgmm_lib.stats.spss_format import round_half_up
from stgmm_lib.thesis.reference import load_reference

__all__ = [
    "printed_table_values",
    "compare_with_printed",
    "check_text_claims",
    "table_layout_observations",
    "match_summary",
    "findings_markdown",
]


def _read_reference_csv(name: str) -> pd.DataFrame:
    with resources.as_file(resources.files("stgmm_lib.thesis") / "data" / name) as path:
        return pd.read_csv(path, dtype={"value": str})


def printed_table_values(table_ids: list[str] | None = None) -> pd.DataFrame:
    """Printed thesis values (``thesis_values.csv``, read by :func:`stgmm_lib.thesis.load_reference`),
    optionally restricted to ``table_ids``."""
    values = load_reference()
    return values if table_ids is None else values[values["table_id"].isin(table_ids)].reset_index(drop=True)


def compare_with_printed(tables: dict[str, pd.DataFrame], printed: pd.DataFrame) -> pd.DataFrame:
    """Compare computed numeric tables with printed values at the printed precision.

    Parameters
    ----------
    tables : dict of str to pandas.DataFrame
        Numeric tables keyed by output id; row labels and column names as in ``printed``.
    printed : pandas.DataFrame
        Rows ``table_id, row, column, value, decimals`` (see :func:`printed_table_values`).

    Returns
    -------
    pandas.DataFrame
        ``printed`` plus ``computed`` (full precision), ``rounded`` and ``status``:
        ``"exact"`` (computed value rounded half away from zero equals the printed one),
        ``"rounding tie"`` (computed value lies, up to 1e-9 relative error, exactly halfway
        between the printed value and its neighbour, so the printed digit depends on
        floating-point error), ``"differs"`` or ``"missing"`` (no such cell).
    """
    records = []
    for item in printed.itertuples(index=False):
        table = tables.get(item.table_id)
        decimals = int(item.decimals)
        printed_value = float(item.value)
        if table is None or item.row not in table.index or item.column not in table.columns:
            records.append((math.nan, math.nan, "missing"))
            continue
        computed = float(table.at[item.row, item.column])
        rounded = round_half_up(computed, decimals)
        half_unit = 0.5 * 10.0**-decimals
        if math.isclose(rounded, printed_value, rel_tol=0, abs_tol=half_unit / 100):
            status = "exact"
        elif math.isclose(abs(computed - printed_value), half_unit, rel_tol=1e-9, abs_tol=1e-9 * abs(computed)):
            status = "rounding tie"
        else:
            status = "differs"
        records.append((computed, rounded, status))
    out = printed.copy()
    out[["computed", "rounded", "status"]] = pd.DataFrame(records, index=out.index)
    return out


def _sd_of_goal_means(result: RLStatistics, algorithm: str) -> float:
    data = result.full.data
    cell_means = data[data["factor_a"] == algorithm].groupby("factor_b")["response"].mean()
    return float(cell_means.std(ddof=1))


def _nonsignificant_pairs(result: RLStatistics) -> str:
    posthoc = result.goal_posthoc
    pairs = sorted({"-".join(sorted(label.split(" | "))) for label in posthoc.index[posthoc["Sig."] >= result.alpha]})
    return "; ".join(pairs)


def _claim_values(result: RLStatistics) -> dict[str, Callable[[], float | str]]:
    full, main = result.full.table, result.main.table
    desc = result.full_descriptives
    interaction = result.full.interaction_name
    goal = result.excluded_goals[0] if result.excluded_goals else None
    return {
        "dynamic_mean": lambda: desc.at["Dynamic_AS | Total", "Mean"],
        "dynamic_sd": lambda: desc.at["Dynamic_AS | Total", "Std. Deviation"],
        "static_mean": lambda: desc.at["Static_AS | Total", "Mean"],
        "static_sd": lambda: desc.at["Static_AS | Total", "Std. Deviation"],
        "static_cv": lambda: desc.at["Static_AS | Total", "Std. Deviation"] / desc.at["Static_AS | Total", "Mean"],
        "full_interaction_F": lambda: full.at[interaction, "F"],
        "full_interaction_p": lambda: full.at[interaction, "Sig."],
        "reduced_interaction_F": lambda: main.at[interaction, "F"],
        "reduced_interaction_p": lambda: main.at[interaction, "Sig."],
        "reduced_algorithm_F": lambda: main.at[ALGORITHM, "F"],
        "algorithm_difference_ci_lower": lambda: result.algorithm_comparisons.at["Static_AS | Dynamic_AS", "Lower Bound"],
        "algorithm_difference_ci_upper": lambda: result.algorithm_comparisons.at["Static_AS | Dynamic_AS", "Upper Bound"],
        "reduced_goal_F": lambda: main.at[LEARNING_GOAL, "F"],
        "b1_c1_ci_lower": lambda: result.goal_posthoc.at["B1 | C1", "Lower Bound"],
        "b1_c1_ci_upper": lambda: result.goal_posthoc.at["B1 | C1", "Upper Bound"],
        "b2_c2_ci_lower": lambda: result.goal_posthoc.at["B2 | C2", "Lower Bound"],
        "b2_c2_ci_upper": lambda: result.goal_posthoc.at["B2 | C2", "Upper Bound"],
        "nonsignificant_goal_pairs": lambda: _nonsignificant_pairs(result),
        "oneway_F": lambda: result.excluded_anova[goal].at["Between Groups", "F"],
        "oneway_p": lambda: result.excluded_anova[goal].at["Between Groups", "Sig."],
    }


def _explain(claim: str, printed: float, computed: float, decimals: int, result: RLStatistics) -> str:
    if claim in ("dynamic_sd", "static_sd"):
        algorithm = "Dynamic_AS" if claim == "dynamic_sd" else "Static_AS"
        sd_means = _sd_of_goal_means(result, algorithm)
        return (
            f"Table B5.1 gives SD {computed:.4f} over the {algorithm} runs; the SD of the {algorithm} "
            f"goal means is {sd_means:.3f}, which the text reports"
            + ("" if round_half_up(sd_means, decimals) == printed else " truncated instead of rounded")
        )
    if claim == "static_cv":
        desc = result.full_descriptives.loc["Static_AS | Total"]
        return (
            f"SD / mean from Table B5.1 is {computed:.3f}; with the SD of the goal means it is "
            f"{_sd_of_goal_means(result, 'Static_AS') / desc['Mean']:.3f} (the text's value)"
        )
    if claim == "full_interaction_F":
        full = result.full.table
        same = [row for row in full.index if not np.isnan(full.at[row, "F"]) and round_half_up(full.at[row, "F"], decimals) == printed]
        return (
            f"the interaction's F in Table B5.2 is {computed:.3f}; {printed:.3f} is the F of "
            f"{', '.join(same) or 'no row'}"
        )
    truncated = math.trunc(computed * 10**decimals) / 10**decimals
    if math.isclose(truncated, printed, abs_tol=10.0**-decimals / 100):
        return f"the computed value {computed:.{decimals + 3}f} is truncated to {decimals} decimals instead of rounded"
    return f"computed {computed:.{decimals + 3}f}"


def check_text_claims(result: RLStatistics) -> pd.DataFrame:
    """Check the numbers quoted in section 4.4 against the computed statistics.

    Parameters
    ----------
    result : RLStatistics
        Procedure result on the thesis's Table B4.1 (the claims name its goals and algorithms).

    Returns
    -------
    pandas.DataFrame
        One row per claim: ``claim``, ``statement``, ``printed``, ``computed``,
        ``consistent`` (bool) and ``explanation`` (empty when consistent).
    """
    claims = _read_reference_csv("thesis_text_values_ch4.csv")
    values = _claim_values(result)
    records = []
    for item in claims.itertuples(index=False):
        computed = values[item.claim]()
        explanation = ""
        if item.kind == "text":
            consistent = computed == item.value
        elif item.kind == "less_than":
            consistent = float(computed) < float(item.value)
        else:
            decimals = int(item.decimals)
            consistent = round_half_up(float(computed), decimals) == float(item.value)
            if not consistent:
                explanation = _explain(item.claim, float(item.value), float(computed), decimals, result)
        records.append((item.claim, item.statement, item.value, computed, bool(consistent), explanation))
    return pd.DataFrame.from_records(
        records, columns=["claim", "statement", "printed", "computed", "consistent", "explanation"]
    )


def table_layout_observations(result: RLStatistics) -> list[str]:
    """Observations on the printed tables' layout, each backed by a computed value.

    Returns
    -------
    list of str
        Markdown sentences: the Total rows of Table B5.1 printed without N, and the
        rows of Table B8.1 labelled by algorithm codes 1 and 2.
    """
    desc = result.full_descriptives
    notes = [
        "Table B5.1 prints the Total rows of each algorithm and the grand Total shifted by one column and "
        f"without N (computed N: Dynamic_AS {desc.at['Dynamic_AS | Total', 'N']}, Static_AS "
        f"{desc.at['Static_AS | Total', 'N']}, total {desc.at['Total | Total', 'N']}); Table B6.1 prints them "
        "correctly. The kit's table_b5_1 has N in every row; the reference values for these rows hold mean and SD only."
    ]
    if result.excluded_goals:
        goal = result.excluded_goals[0]
        b8 = result.excluded_descriptives[goal]
        notes.append(
            "Table B8.1 labels its rows with the algorithm codes 1 and 2 (Appendix B8: 1-Dynamic_AS, 2-Static_AS); "
            f"the kit labels them by name (goal {goal}, N per row: "
            + ", ".join(f"{level} {n}" for level, n in b8["N"].items())
            + ")."
        )
    return notes


def match_summary(comparison: pd.DataFrame) -> pd.DataFrame:
    """Count of printed values per table and status (output of :func:`compare_with_printed`)."""
    counts = comparison.groupby(["table_id", "status"]).size().unstack(fill_value=0)
    counts["printed values"] = counts.sum(axis=1)
    return counts


def findings_markdown(comparison: pd.DataFrame, claims: pd.DataFrame, observations: list[str]) -> str:
    """Markdown report of the printed-value comparison and the thesis's internal inconsistencies.

    Parameters
    ----------
    comparison : pandas.DataFrame
        Output of :func:`compare_with_printed`.
    claims : pandas.DataFrame
        Output of :func:`check_text_claims`.
    observations : list of str
        Output of :func:`table_layout_observations`.

    Returns
    -------
    str
        Markdown with a heading, the match counts, the rounding ties and one bullet per
        inconsistency.
    """
    exact = int((comparison["status"] == "exact").sum())
    lines = [
        "## Chapter 4 statistics recomputed from Table B4.1",
        "",
        f"{exact} of {len(comparison)} printed values of Tables B5.1-B8.2 are reproduced exactly at their "
        "printed precision (rounding half away from zero).",
    ]
    for item in comparison[comparison["status"] == "rounding tie"].itertuples(index=False):
        decimals = int(item.decimals)
        lines.append(
            f"- {item.table_id}, {item.row}, {item.column}: the value, computed in exact arithmetic, is "
            f"{item.computed:.{decimals + 1}f}, exactly halfway between the printed {item.value} and "
            f"{item.rounded:.{decimals}f} (a rounding tie): SPSS's binary sums fell just below the tie and printed "
            f"the lower neighbour, the kit rounds the exact value half away from zero and prints "
            f"{item.rounded:.{decimals}f}; the report counts a tie as reproduced. Not an error of the thesis."
        )
    for item in comparison[comparison["status"].isin(["differs", "missing"])].itertuples(index=False):
        lines.append(f"- {item.table_id}, {item.row}, {item.column}: printed {item.value}, computed {item.computed} ({item.status}).")
    lines += ["", "### Internal inconsistencies of the thesis", ""]
    for item in claims[~claims["consistent"]].itertuples(index=False):
        lines.append(f'- Section 4.4: "{item.statement}": printed {item.printed}; {item.explanation}.')
    consistent = int(claims["consistent"].sum())
    lines.append(f"- The other {consistent} numbers quoted in section 4.4 agree with the recomputed tables.")
    lines += [f"- {text}" for text in observations]
    return "\n".join(lines)
