"""Estimated marginal means and Bonferroni-adjusted pairwise comparisons (SPSS UNIANOVA).

Two kinds of comparisons are provided, as SPSS prints them:

* :func:`emm_pairwise_comparisons` - "Pairwise Comparisons" of estimated marginal
  means (EMMEANS ... COMPARE ADJ(BONFERRONI)): each level's EMM is the unweighted
  mean of its K cell means (the full factorial model's cell predictions), whatever
  the cell sizes, with standard error ``sqrt(MS_error * sum_k 1/n_k) / K``; a
  difference of two levels' EMMs has ``sqrt(MS_error * sum_k (1/n_ik + 1/n_jk)) / K``.
* :func:`bonferroni_posthoc` - "Multiple Comparisons" post hoc tests (POSTHOC ...
  BONFERRONI): differences of observed (weighted) level means with standard error
  ``sqrt(MS_error * (1/n_i + 1/n_j))``.

In both, with ``m = L (L - 1) / 2`` comparisons of ``L`` levels, Sig. is the
two-sided t-test p-value times ``m`` capped at 1, and the confidence interval uses
the t quantile at ``1 - alpha / (2 m)`` with the error degrees of freedom.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import permutations

import numpy as np
import pandas as pd
from scipy import stats

from stgmm_lib.stats.anova import TwoWayAnova
from stgmm_lib.stats.descriptives import LABEL_SEPARATOR

__all__ = ["COMPARISON_COLUMNS", "estimated_marginal_means", "emm_pairwise_comparisons", "bonferroni_posthoc"]

COMPARISON_COLUMNS = ("Mean Difference (I-J)", "Std. Error", "Sig.", "Lower Bound", "Upper Bound")


def _check_alpha(alpha: float) -> None:
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")


def _cell_summary(anova: TwoWayAnova, factor: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Levels of ``factor`` and (L, K) arrays of cell means and cell sizes over the other factor's K levels."""
    internal = anova.internal_factor(factor)
    other = "factor_b" if internal == "factor_a" else "factor_a"
    grouped = anova.data.groupby([internal, other])["response"]
    means = grouped.mean().unstack()
    counts = grouped.size().unstack()
    levels = sorted(means.index)
    return levels, means.loc[levels].to_numpy(), counts.loc[levels].to_numpy(dtype=float)


def estimated_marginal_means(anova: TwoWayAnova, factor: str, *, confidence: float = 0.95) -> pd.DataFrame:
    """Estimated marginal means of one factor of a two-way model.

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted full factorial model.
    factor : str
        Display name of the factor (one of ``anova.factor_names``).
    confidence : float, optional
        Level of the (unadjusted) confidence interval.

    Returns
    -------
    pandas.DataFrame
        Index: levels. Columns ``Mean`` (unweighted mean of the level's cell means,
        response units), ``Std. Error``, ``Lower Bound``, ``Upper Bound``.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    levels, cell_means, cell_counts = _cell_summary(anova, factor)
    k = cell_means.shape[1]
    means = cell_means.mean(axis=1)
    se = np.sqrt(anova.ms_error * np.sum(1 / cell_counts, axis=1)) / k
    half = stats.t.ppf(0.5 + confidence / 2, anova.df_error) * se
    return pd.DataFrame(
        {"Mean": means, "Std. Error": se, "Lower Bound": means - half, "Upper Bound": means + half},
        index=pd.Index(levels, name=factor),
    )


def _comparison_table(
    levels: list[str],
    difference: Callable[[int, int], float],
    standard_error: Callable[[int, int], float],
    df_error: int,
    alpha: float,
) -> pd.DataFrame:
    m = len(levels) * (len(levels) - 1) // 2
    quantile = stats.t.ppf(1 - alpha / (2 * m), df_error)
    rows = {}
    for i, j in permutations(range(len(levels)), 2):
        diff, se = difference(i, j), standard_error(i, j)
        p = 2 * stats.t.sf(abs(diff) / se, df_error)
        rows[f"{levels[i]}{LABEL_SEPARATOR}{levels[j]}"] = (
            diff, se, min(1.0, m * p), diff - quantile * se, diff + quantile * se,
        )
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(COMPARISON_COLUMNS))


def emm_pairwise_comparisons(anova: TwoWayAnova, factor: str, *, alpha: float = 0.05) -> pd.DataFrame:
    """Bonferroni-adjusted pairwise comparisons of estimated marginal means (SPSS "Pairwise Comparisons").

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted full factorial model.
    factor : str
        Display name of the compared factor.
    alpha : float, optional
        Familywise significance level; the interval's level is ``1 - alpha``.

    Returns
    -------
    pandas.DataFrame
        One row per ordered pair, labelled ``"I | J"``, in SPSS's order (for each I,
        every other J); columns :data:`COMPARISON_COLUMNS`.
    """
    _check_alpha(alpha)
    levels, cell_means, cell_counts = _cell_summary(anova, factor)
    k = cell_means.shape[1]
    emm = cell_means.mean(axis=1)

    def difference(i: int, j: int) -> float:
        return float(emm[i] - emm[j])

    def standard_error(i: int, j: int) -> float:
        return float(np.sqrt(anova.ms_error * np.sum(1 / cell_counts[i] + 1 / cell_counts[j])) / k)

    return _comparison_table(levels, difference, standard_error, anova.df_error, alpha)


def bonferroni_posthoc(anova: TwoWayAnova, factor: str, *, alpha: float = 0.05) -> pd.DataFrame:
    """Bonferroni post hoc comparisons of observed level means (SPSS "Multiple Comparisons").

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted model; its error mean square and degrees of freedom are used.
    factor : str
        Display name of the compared factor (needs at least three levels in SPSS,
        any number of levels >= 2 here).
    alpha : float, optional
        Familywise significance level.

    Returns
    -------
    pandas.DataFrame
        One row per ordered pair ``"I | J"``; columns :data:`COMPARISON_COLUMNS`. The
        difference is between observed means over all observations of each level.
    """
    _check_alpha(alpha)
    column = anova.internal_factor(factor)
    grouped = anova.data.groupby(column)["response"]
    means, counts = grouped.mean(), grouped.size()
    levels = sorted(means.index)
    mean_values = means.loc[levels].to_numpy()
    count_values = counts.loc[levels].to_numpy()

    def difference(i: int, j: int) -> float:
        return float(mean_values[i] - mean_values[j])

    def standard_error(i: int, j: int) -> float:
        return float(np.sqrt(anova.ms_error * (1 / count_values[i] + 1 / count_values[j])))

    return _comparison_table(levels, difference, standard_error, anova.df_error, alpha)
