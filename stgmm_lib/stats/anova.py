"""Two-way (type III) and one-way ANOVA tables laid out as in SPSS.

The two-way model is the full factorial linear model with sum-to-zero (deviation)
contrasts, so that its type III sums of squares equal SPSS's for balanced and
unbalanced designs alike (with treatment coding, type III tests of the main effects
test simple effects at the reference level instead). The sums of squares, mean
squares and F ratios are computed exactly (:mod:`stgmm_lib.stats.exact_sums`) and
kept as fractions beside the float table, so that a value exactly halfway between
two printed values prints the same on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.regression.linear_model import RegressionResultsWrapper

from .exact_sums import exact_type3, exact_value

__all__ = ["SOURCE_COLUMNS", "ONE_WAY_COLUMNS", "TwoWayAnova", "two_way_anova", "one_way_anova"]

SOURCE_COLUMNS = ("Type III Sum of Squares", "df", "Mean Square", "F", "Sig.", "Partial Eta Squared")
ONE_WAY_COLUMNS = ("Sum of Squares", "df", "Mean Square", "F", "Sig.")

_FACTOR_A, _FACTOR_B, _RESPONSE = "factor_a", "factor_b", "response"


@dataclass(frozen=True)
class TwoWayAnova:
    """Result of :func:`two_way_anova`.

    Attributes
    ----------
    table : pandas.DataFrame
        SPSS "Tests of Between-Subjects Effects": rows ``Corrected Model``,
        ``Intercept``, factor A, factor B, ``A * B``, ``Error``, ``Total`` (uncorrected)
        and ``Corrected Total``; columns :data:`SOURCE_COLUMNS` (numeric, NaN where
        SPSS leaves the cell blank). Sums of squares are in squared response units.
    r_squared, adj_r_squared : float
        Coefficient of determination of the corrected model and its adjusted value.
    ms_error : float
        Error mean square (squared response units).
    df_error : int
        Error degrees of freedom.
    model : statsmodels RegressionResultsWrapper
        The fitted OLS model (internal column names ``response``, ``factor_a``, ``factor_b``).
    data : pandas.DataFrame
        The analysed rows with columns ``response``, ``factor_a``, ``factor_b`` (levels as str).
    factor_names : tuple of str
        Display names of factors A and B, as used in ``table``.
    exact : pandas.DataFrame
        The sums of squares, df, mean squares and F ratios of ``table`` as exact fractions (object dtype, NaN where
        the cell is blank or irrational); ``table`` holds their nearest floats.
    """

    table: pd.DataFrame
    r_squared: float
    adj_r_squared: float
    ms_error: float
    df_error: int
    model: RegressionResultsWrapper
    data: pd.DataFrame
    factor_names: tuple[str, str]
    exact: pd.DataFrame

    @property
    def interaction_name(self) -> str:
        """Row label of the interaction effect, ``"A * B"``."""
        return f"{self.factor_names[0]} * {self.factor_names[1]}"

    def internal_factor(self, name: str) -> str:
        """Internal column (``factor_a`` or ``factor_b``) of the factor displayed as ``name``."""
        if name not in self.factor_names:
            raise ValueError(f"unknown factor {name!r}; the model's factors are {list(self.factor_names)}")
        return _FACTOR_A if name == self.factor_names[0] else _FACTOR_B


def _prepare(data: pd.DataFrame, response: str, factors: dict[str, str]) -> pd.DataFrame:
    missing = [c for c in [response, *factors.values()] if c not in data.columns]
    if missing:
        raise ValueError(f"data is missing column(s) {missing}")
    frame = pd.DataFrame({_RESPONSE: pd.to_numeric(data[response], errors="coerce").to_numpy(dtype=float)})
    if frame[_RESPONSE].isna().any():
        raise ValueError(f"response column {response!r} has missing or non-numeric values")
    for internal, column in factors.items():
        levels = data[column]
        if levels.isna().any():
            raise ValueError(f"factor column {column!r} has missing values")
        frame[internal] = np.asarray(levels.astype(str), dtype=object)
        if frame[internal].nunique() < 2:
            raise ValueError(f"factor column {column!r} needs at least two levels")
    return frame


def two_way_anova(
    data: pd.DataFrame,
    *,
    response: str,
    factor_a: str,
    factor_b: str,
    labels: dict[str, str] | None = None,
) -> TwoWayAnova:
    """Full factorial two-way ANOVA with type III sums of squares (SPSS UNIANOVA).

    Parameters
    ----------
    data : pandas.DataFrame
        Long table, one row per observation.
    response : str
        Column of the dependent variable.
    factor_a, factor_b : str
        Columns of the two fixed factors (levels are treated as str and sorted).
    labels : dict of str to str, optional
        Display names per column (default: the column names), e.g.
        ``{"algorithm": "Algorithm", "learning_goal": "Learning_Goal"}``.

    Returns
    -------
    TwoWayAnova
        Table, fit statistics and fitted model.

    Raises
    ------
    ValueError
        If a column is missing, a factor has fewer than two levels, a cell of the
        design is empty (type III tests of the full factorial model are then not
        defined) or no error degrees of freedom remain.
    """
    labels = labels or {}
    frame = _prepare(data, response, {_FACTOR_A: factor_a, _FACTOR_B: factor_b})
    counts = frame.groupby([_FACTOR_A, _FACTOR_B]).size().unstack(fill_value=0)
    if (counts == 0).to_numpy().any():
        empty = [(a, b) for a in counts.index for b in counts.columns if counts.at[a, b] == 0]
        raise ValueError(f"empty cell(s) ({factor_a}, {factor_b}) = {empty}; every cell needs an observation")
    model = smf.ols(f"{_RESPONSE} ~ C({_FACTOR_A}, Sum) * C({_FACTOR_B}, Sum)", data=frame).fit()
    df_error = int(round(model.df_resid))
    if df_error < 1:
        raise ValueError("no error degrees of freedom: each cell needs more than one observation somewhere")
    sums = exact_type3(frame[_RESPONSE], frame[_FACTOR_A], frame[_FACTOR_B])
    name_a, name_b = labels.get(factor_a, factor_a), labels.get(factor_b, factor_b)
    n_a, n_b = frame[_FACTOR_A].nunique(), frame[_FACTOR_B].nunique()
    effects = {
        "Corrected Model": ("Corrected Model", n_a * n_b - 1),
        "Intercept": ("Intercept", 1),
        name_a: ("A", n_a - 1),
        name_b: ("B", n_b - 1),
        f"{name_a} * {name_b}": ("A * B", (n_a - 1) * (n_b - 1)),
    }
    ss_error = sums["Error"]
    ms_error = ss_error / df_error
    n = len(frame)
    columns = ["Type III Sum of Squares", "df", "Mean Square", "F"]
    exact = pd.DataFrame(np.nan, index=[*effects, "Error", "Total", "Corrected Total"], columns=columns, dtype=object)
    for label, (key, df) in effects.items():
        ss = sums[key]
        exact.loc[label] = [ss, Fraction(df), ss / df, ss / df / ms_error]
    exact.loc["Error"] = [ss_error, Fraction(df_error), ms_error, np.nan]
    exact.loc["Total", columns[:2]] = [sums["Total"], Fraction(n)]
    exact.loc["Corrected Total", columns[:2]] = [sums["Corrected Total"], Fraction(n - 1)]
    table = exact.map(lambda v: float(v) if isinstance(v, Fraction) else np.nan).astype(float)
    table["Sig."] = np.nan
    table["Partial Eta Squared"] = np.nan
    for label, (key, df) in effects.items():
        table.at[label, "Sig."] = stats.f.sf(table.at[label, "F"], df, df_error)
        table.at[label, "Partial Eta Squared"] = float(sums[key] / (sums[key] + ss_error))
    table = table[list(SOURCE_COLUMNS)]
    return TwoWayAnova(
        table=table,
        r_squared=float(1 - ss_error / sums["Corrected Total"]),
        adj_r_squared=float(1 - ms_error / (sums["Corrected Total"] / (n - 1))),
        ms_error=float(ms_error),
        df_error=df_error,
        model=model,
        data=frame,
        factor_names=(name_a, name_b),
        exact=exact,
    )


def one_way_anova(data: pd.DataFrame, *, response: str, factor: str) -> pd.DataFrame:
    """One-way ANOVA table (SPSS ONEWAY layout).

    Parameters
    ----------
    data : pandas.DataFrame
        Long table with the response and grouping column.
    response : str
        Column of the dependent variable.
    factor : str
        Grouping column (at least two groups, more observations than groups).

    Returns
    -------
    pandas.DataFrame
        Rows ``Between Groups``, ``Within Groups``, ``Total``; columns
        :data:`ONE_WAY_COLUMNS` (F and Sig. only on ``Between Groups``).
    """
    frame = _prepare(data, response, {_FACTOR_A: factor})
    values = [exact_value(v) for v in frame[_RESPONSE]]
    groups: dict[str, list[Fraction]] = {}
    for level, value in zip(frame[_FACTOR_A], values, strict=True):
        groups.setdefault(level, []).append(value)
    mean = sum(values, Fraction(0)) / len(values)
    ss_total = sum(((v - mean) ** 2 for v in values), Fraction(0))
    ss_within = sum(((v - sum(g, Fraction(0)) / len(g)) ** 2 for g in groups.values() for v in g), Fraction(0))
    ss_between = ss_total - ss_within
    df_between = len(groups) - 1
    df_within = len(values) - df_between - 1
    if df_within < 1:
        raise ValueError(f"one-way ANOVA of {response!r} by {factor!r} has no within-group degrees of freedom")
    ms_between, ms_within = ss_between / df_between, ss_within / df_within
    f_value = float(ms_between / ms_within)
    return pd.DataFrame(
        {
            "Sum of Squares": [float(ss_between), float(ss_within), float(ss_total)],
            "df": [df_between, df_within, len(values) - 1],
            "Mean Square": [float(ms_between), float(ms_within), np.nan],
            "F": [f_value, np.nan, np.nan],
            "Sig.": [stats.f.sf(f_value, df_between, df_within), np.nan, np.nan],
        },
        index=["Between Groups", "Within Groups", "Total"],
    )
