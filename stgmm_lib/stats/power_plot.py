"""Power curves: estimated power against sample size, one curve per effect, with Monte Carlo SE bands."""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from stgmm_lib.stats.mixed import DDF_METHODS

__all__ = ["plot_power_curves"]

_STYLES = ("-", "--", ":", "-.")
_MARKERS = ("s", "D", "^", "v")


def plot_power_curves(table: pd.DataFrame, *, ax=None, target: float | None = 0.8, alpha: float | None = 0.05,
                      n_se: float = 2.0, labels: Mapping[float, str] | None = None, title: str = "",
                      xlabel: str = "subjects per group", ylabel: str = "power (rejection rate)",
                      points: bool = False):
    """Power against sample size: a curve per effect (colour) and test (line style, Satterthwaite first), shaded
    ``+- n_se`` SE.

    Parameters
    ----------
    table : pandas.DataFrame
        Rows of :data:`stgmm_lib.stats.power.POWER_COLUMNS` (``effect, n_per_group, ddf, power, se``).
    ax : matplotlib Axes, optional
        Where to draw (a new figure otherwise).
    target : float or None
        Power to mark with a horizontal line (e.g. 0.8).
    alpha : float or None
        Level to mark (the effect-0 curves should lie on it).
    n_se : float
        Half-width of the bands in Monte Carlo SEs.
    labels : mapping, optional
        Effect -> legend label (default ``effect <value>``).
    title, xlabel, ylabel : str
    points : bool
        Draw each estimate as a black marker with ``+- n_se`` SE error bars (one marker per effect) instead of
        curves and bands: estimates from few replicates, shown over another table's curves.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.2))
    effects = sorted(table["effect"].unique())
    order = {method: i for i, method in enumerate(DDF_METHODS)}  # Satterthwaite (the thesis's) solid
    tests = sorted(dict.fromkeys(table["ddf"]), key=lambda t: (order.get(t, len(order)), str(t)))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(effects), 2)))
    for colour, effect in zip(colours, effects, strict=False):
        for style, test in zip(itertools.cycle(_STYLES), tests):
            rows = table[(table["effect"] == effect) & (table["ddf"] == test)].sort_values("n_per_group")
            if rows.empty:
                continue
            n, power, se = (rows[c].to_numpy(float) for c in ("n_per_group", "power", "se"))
            name = (labels or {}).get(effect, f"effect {effect:g}")
            label = name if len(tests) == 1 else f"{name}, {test}"
            if points:
                ax.errorbar(n, power, yerr=n_se * se, fmt=_MARKERS[effects.index(effect) % len(_MARKERS)],
                            color="black", capsize=3, label=label)
                continue
            ax.plot(n, power, style, marker="o", ms=3.5, color=colour, label=label)
            ax.fill_between(n, np.clip(power - n_se * se, 0, 1), np.clip(power + n_se * se, 0, 1), color=colour,
                            alpha=0.15, linewidth=0)
    if target is not None:
        ax.axhline(target, color="0.4", lw=0.8, ls="--")
    if alpha is not None:
        ax.axhline(alpha, color="0.4", lw=0.8, ls=":")
    ax.set_ylim(-0.02, 1.02)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="best")
    return ax.figure
