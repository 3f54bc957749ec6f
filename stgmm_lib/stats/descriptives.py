"""Descriptive statistics laid out like SPSS's "Descriptive Statistics" and "Descriptives" tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["LABEL_SEPARATOR", "TOTAL_LABEL", "cell_descriptives", "group_descriptives"]

LABEL_SEPARATOR = " | "
TOTAL_LABEL = "Total"


def _check_columns(data: pd.DataFrame, columns: list[str]) -> None:
    missing = [c for c in columns if c not in data.columns]
    if missing:
        raise ValueError(f"data is missing column(s) {missing}")
    if data.empty:
        raise ValueError("data has no rows")


def _summary(values: pd.Series) -> dict[str, float]:
    return {"Mean": values.mean(), "Std. Deviation": values.std(ddof=1), "N": int(values.size)}


def cell_descriptives(data: pd.DataFrame, *, response: str, row_factor: str, col_factor: str) -> pd.DataFrame:
    """Mean, SD and N per cell of a two-factor design, with margins (SPSS UNIANOVA layout).

    Rows follow SPSS: for each level of ``row_factor`` (sorted), one row per level of
    ``col_factor`` then a ``Total`` row; finally ``Total`` rows over all levels of
    ``row_factor``. Labels are ``"<row level> | <col level>"``.

    Parameters
    ----------
    data : pandas.DataFrame
        Long table with the response and both factor columns.
    response : str
        Column of the dependent variable (its unit is kept).
    row_factor, col_factor : str
        Factor columns (e.g. ``"algorithm"``, ``"learning_goal"``).

    Returns
    -------
    pandas.DataFrame
        Columns ``Mean``, ``Std. Deviation`` (sample SD, ddof = 1) and ``N``.
    """
    _check_columns(data, [response, row_factor, col_factor])
    rows: dict[str, dict[str, float]] = {}
    row_levels = sorted(data[row_factor].unique())
    col_levels = sorted(data[col_factor].unique())
    for r in [*row_levels, TOTAL_LABEL]:
        subset = data if r == TOTAL_LABEL else data[data[row_factor] == r]
        for c in [*col_levels, TOTAL_LABEL]:
            cell = subset if c == TOTAL_LABEL else subset[subset[col_factor] == c]
            if cell.empty:
                continue
            rows[f"{r}{LABEL_SEPARATOR}{c}"] = _summary(cell[response])
    out = pd.DataFrame.from_dict(rows, orient="index")
    out["N"] = out["N"].astype(int)
    return out


def group_descriptives(
    data: pd.DataFrame, *, response: str, factor: str, confidence: float = 0.95
) -> pd.DataFrame:
    """One-way descriptives per group and in total (SPSS ONEWAY "Descriptives" layout).

    Parameters
    ----------
    data : pandas.DataFrame
        Long table with the response and the factor column.
    response : str
        Column of the dependent variable.
    factor : str
        Grouping column; groups are sorted.
    confidence : float, optional
        Level of the t-based confidence interval for the mean.

    Returns
    -------
    pandas.DataFrame
        Index: group levels and ``Total``. Columns ``N``, ``Mean``, ``Std. Deviation``,
        ``Std. Error`` (SD / sqrt(N)), ``Lower Bound``, ``Upper Bound`` (mean +- t
        quantile with N - 1 df times SE), ``Minimum``, ``Maximum``.
    """
    _check_columns(data, [response, factor])
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    groups = [(str(level), data.loc[data[factor] == level, response]) for level in sorted(data[factor].unique())]
    groups.append((TOTAL_LABEL, data[response]))
    rows = {}
    for label, values in groups:
        n = values.size
        sd = values.std(ddof=1)
        se = sd / np.sqrt(n)
        half = stats.t.ppf(0.5 + confidence / 2, n - 1) * se if n > 1 else np.nan
        rows[label] = {
            "N": int(n),
            "Mean": values.mean(),
            "Std. Deviation": sd,
            "Std. Error": se,
            "Lower Bound": values.mean() - half,
            "Upper Bound": values.mean() + half,
            "Minimum": values.min(),
            "Maximum": values.max(),
        }
    out = pd.DataFrame.from_dict(rows, orient="index")
    out["N"] = out["N"].astype(int)
    return out
