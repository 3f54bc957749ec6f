"""Profile plots of estimated marginal cell means (SPSS UNIANOVA /PLOT=PROFILE)."""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from stgmm_lib.stats.anova import TwoWayAnova

__all__ = ["profile_plot"]


def profile_plot(
    anova: TwoWayAnova,
    *,
    x_factor: str,
    ylabel: str,
    title: str | None = None,
    figsize: tuple[float, float] = (6.4, 4.4),
) -> Figure:
    """Line plot of the full factorial model's cell means, one line per level of the other factor.

    In the full factorial model the estimated marginal mean of a cell is its observed
    mean, so the plot shows the cell means; non-parallel lines indicate interaction.

    Parameters
    ----------
    anova : TwoWayAnova
        Fitted two-way model.
    x_factor : str
        Display name of the factor on the horizontal axis; the other factor gives the lines.
    ylabel : str
        Vertical axis label, with unit.
    title : str, optional
        Axes title.
    figsize : tuple of float, optional
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (not shown).
    """
    x_column = anova.internal_factor(x_factor)
    trace_column = "factor_b" if x_column == "factor_a" else "factor_a"
    trace_factor = anova.factor_names[0] if trace_column == "factor_a" else anova.factor_names[1]
    cell_means = anova.data.groupby([trace_column, x_column])["response"].mean().unstack()
    x_levels = sorted(cell_means.columns)
    fig, ax = plt.subplots(figsize=figsize)
    for trace_level in sorted(cell_means.index):
        ax.plot(x_levels, cell_means.loc[trace_level, x_levels].to_numpy(), marker="o", label=str(trace_level))
    ax.set_xlabel(x_factor.replace("_", " "))
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(title=trace_factor.replace("_", " "))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
