"""Checks of a two-way ANOVA's assumptions: equal error variances across the cells (Levene's test, as SPSS's
UNIANOVA prints it) and the residuals per cell as a figure.

Levene's test is the one-way ANOVA of the absolute deviations from each cell's centre, over the cells:

    z_ijk = |y_ijk - centre_ij|,   F = [sum_ij n_ij (zbar_ij - zbar)^2 / (c - 1)] / [sum_ijk (z_ijk - zbar_ij)^2 / (N - c)]

with c cells and N observations; ``centre`` is the cell mean (SPSS's "Based on Mean", Levene 1960) or the cell
median (Brown and Forsythe 1974, less sensitive to skewed cells).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from stgmm_lib.stats.anova import TwoWayAnova, one_way_anova

__all__ = ["LEVENE_COLUMNS", "levene_test", "residual_plot"]

LEVENE_COLUMNS = ("Levene Statistic", "df1", "df2", "Sig.")
_CENTRES = {"mean": "Based on Mean", "median": "Based on Median"}


def _cells(anova: TwoWayAnova) -> pd.Series:
    data = anova.data
    return data["factor_a"].astype(str) + " | " + data["factor_b"].astype(str)


def levene_test(anova: TwoWayAnova, *, centre: str = "mean") -> pd.DataFrame:
    """Levene's test of equality of error variances across the cells of a two-way design.

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted two-way model (its ``data`` gives the cells).
    centre : {"mean", "median"}
        Deviations from the cell mean (SPSS UNIANOVA's test) or from the cell median (Brown-Forsythe).

    Returns
    -------
    pandas.DataFrame
        One row, ``"Based on Mean"`` or ``"Based on Median"``; columns :data:`LEVENE_COLUMNS` (the statistic
        is an F with ``df1 = cells - 1`` and ``df2 = N - cells``).

    Raises
    ------
    ValueError
        If ``centre`` is not ``"mean"`` or ``"median"``.
    """
    if centre not in _CENTRES:
        raise ValueError(f"centre must be one of {sorted(_CENTRES)}, got {centre!r}")
    cell = _cells(anova)
    y = anova.data["response"]
    deviations = (y - y.groupby(cell).transform(centre)).abs()
    table = one_way_anova(pd.DataFrame({"z": deviations, "cell": cell}), response="z", factor="cell")
    row = table.loc["Between Groups"]
    values = [row["F"], int(row["df"]), int(table.at["Within Groups", "df"]), row["Sig."]]
    return pd.DataFrame([values], index=[_CENTRES[centre]], columns=list(LEVENE_COLUMNS))


def residual_plot(anova: TwoWayAnova, *, x_factor: str, ylabel: str, title: str | None = None,
                  figsize: tuple[float, float] = (7.0, 4.2)) -> Figure:
    """Residuals of the full factorial model per cell, the cell's standard deviation written above each.

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted two-way model.
    x_factor : str
        Display name of the factor on the horizontal axis; the other factor's levels sit side by side.
    ylabel : str
        Vertical axis label, with unit.
    title : str, optional
        Axes title.
    figsize : tuple of float
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not shown).
    """
    x_column = anova.internal_factor(x_factor)
    trace_column = "factor_b" if x_column == "factor_a" else "factor_a"
    trace_name = anova.factor_names[1] if trace_column == "factor_b" else anova.factor_names[0]
    data = anova.data.assign(residual=np.asarray(anova.model.resid))
    x_levels, traces = sorted(data[x_column].unique()), sorted(data[trace_column].unique())
    width = 0.8 / len(traces)
    fig, ax = plt.subplots(figsize=figsize)
    for t, trace in enumerate(traces):
        for x, level in enumerate(x_levels):
            cell = data.loc[(data[x_column] == level) & (data[trace_column] == trace), "residual"].to_numpy()
            position = x - 0.4 + width * (t + 0.5)
            jitter = np.linspace(-0.25, 0.25, cell.size) * width if cell.size > 1 else np.zeros(1)
            ax.plot(position + jitter, cell, "o", ms=3.5, alpha=0.7, color=f"C{t}",
                    label=str(trace) if x == 0 else None)
            if cell.size > 1:
                ax.annotate(f"SD {cell.std(ddof=1):.1f}", (position, cell.max()), textcoords="offset points",
                            xytext=(0, 4), ha="center", fontsize=7)
    ax.axhline(0.0, color="0.4", lw=0.8)
    ax.set_xticks(range(len(x_levels)), x_levels)
    ax.set_xlabel(x_factor.replace("_", " "))
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(title=trace_name.replace("_", " "), fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig
