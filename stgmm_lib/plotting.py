"""Plotting of Gaussian mixtures shared by the notebooks' figures."""

from __future__ import annotations

from typing import Any, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

from stgmm_lib.mixture import GMM, check_dims

__all__ = ["draw_gmm_ellipses", "figure_bic_sweep", "figure_gmr_bands"]


def draw_gmm_ellipses(
    ax: plt.Axes,
    gmm: GMM,
    dims: Sequence[int] = (0, 1),
    *,
    n_std: float = 2.0,
    color: str = "C3",
    filled: bool = False,
    weight_linewidth: bool = False,
) -> list[Ellipse]:
    """Draw the ``n_std`` covariance ellipse of every component of a mixture in two of its dimensions.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes; its x axis shows ``dims[0]`` and its y axis ``dims[1]`` (data units).
    gmm : GMM
        The mixture.
    dims : pair of int, default (0, 1)
        The two dimensions shown (e.g. time and one angle).
    n_std : float, default 2.0
        Half-axes are ``n_std`` standard deviations along the covariance's principal directions.
    color : str, default "C3"
        Matplotlib colour of the ellipses.
    filled : bool, default False
        Translucent fill (alpha 0.25) instead of an outline only.
    weight_linewidth : bool, default False
        Outline width ``0.8 + 6 w_i`` growing with the component weight (else 0.8).

    Returns
    -------
    list of matplotlib.patches.Ellipse
        The patches added, one per component.

    Raises
    ------
    ValueError
        If ``dims`` are not two distinct dimensions of the mixture or ``n_std`` is not positive.
    """
    idx = check_dims(dims, gmm.dim, "dims")
    if idx.size != 2:
        raise ValueError(f"dims must name exactly two dimensions, got {list(idx)}")
    if not n_std > 0:
        raise ValueError(f"n_std must be positive, got {n_std}")
    patches = []
    for w, mean, cov in zip(gmm.weights, gmm.means[:, idx], gmm.covariances[:, idx][:, :, idx], strict=True):
        values, vectors = np.linalg.eigh(cov)  # ascending: the last eigenvector is the major axis
        angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
        width, height = 2.0 * n_std * np.sqrt(np.clip(values[::-1], 0.0, None))
        ellipse = Ellipse(
            tuple(mean), width, height, angle=angle, edgecolor=color, lw=0.8 + 6.0 * w if weight_linewidth else 0.8,
            facecolor=color if filled else "none", alpha=0.25 if filled else 1.0,
        )
        ax.add_patch(ellipse)
        patches.append(ellipse)
    return patches


def figure_bic_sweep(X: np.ndarray, trial: np.ndarray, gmm: GMM, scores: Any) -> plt.Figure:
    """The data with the selected mixture's 2-SD ellipses, and the criterion over K (notebook 01).

    Parameters
    ----------
    X : ndarray, shape (n, 2)
        Samples (normalised time [0-1], scaled angle [0-1]).
    trial : ndarray of int, shape (n,)
        Trial of every sample (colour).
    gmm : GMM
        The selected mixture (ellipse line width grows with the component weight).
    scores : pandas.Series
        Criterion per K (index K).
    """
    k = gmm.n_components
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    points = ax.scatter(X[:, 0], X[:, 1], s=3, c=trial + 1, cmap="viridis", alpha=0.5)
    fig.colorbar(points, ax=ax, label="trial", pad=0.01)
    draw_gmm_ellipses(ax, gmm, weight_linewidth=True)
    ax.plot([], [], color="C3", lw=0.8 + 6 * gmm.weights.min(), label=f"lightest component, w = {gmm.weights.min():.2f}")
    ax.plot([], [], color="C3", lw=0.8 + 6 * gmm.weights.max(), label=f"heaviest component, w = {gmm.weights.max():.2f}")
    ax.legend(loc="lower right", fontsize=7, title="2-SD ellipses (line width ~ weight)", title_fontsize=7)
    ax.set(xlabel="normalised time [0-1]", ylabel="scaled angle [0-1]", title=f"{int(trial.max()) + 1} trials and the selected GMM (K = {k})")
    ax = axes[1]
    ax.plot(scores.index, scores.values, "o-", ms=4)
    ax.plot([k], [scores[k]], "r*", ms=14, label=f"minimum BIC, K = {k}")
    ax.set(xlabel="number of components K", ylabel="BIC (eq. 2.4)", title="BIC over K")
    ax.legend()
    fig.tight_layout()
    return fig


def figure_gmr_bands(X: np.ndarray, t_grid: np.ndarray, mean: np.ndarray, sd_total: np.ndarray,
                     sd_calinon: np.ndarray, *, k: int, n_bins: int = 20) -> plt.Figure:
    """GMR mean with the ±2 SD bands of the two variance mixings, and the conditional SD against the data's spread.

    Parameters
    ----------
    X : ndarray, shape (n, 2)
        Samples (time, angle).
    t_grid : ndarray, shape (m,)
        Times of the regression.
    mean : ndarray, shape (m,)
        GMR mean at ``t_grid``.
    sd_total, sd_calinon : ndarray, shape (m,)
        Conditional SD from the law of total variance and from eq. 2.7 (``sum r_i^2 Sigma_i``).
    k : int
        Number of components of the mixture (title).
    n_bins : int
        Time bins in which the spread of the data around the GMR mean is measured.
    """
    bins = np.linspace(0, 1, n_bins + 1)
    centres = 0.5 * (bins[1:] + bins[:-1])
    which = np.clip(np.digitize(X[:, 0], bins) - 1, 0, n_bins - 1)
    resid = X[:, 1] - np.interp(X[:, 0], t_grid, mean)
    sd_data = np.array([resid[which == b].std() for b in range(n_bins)])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    ax.scatter(X[:, 0], X[:, 1], s=2, color="0.6", alpha=0.5, label="data")
    ax.plot(t_grid, mean, "k", lw=1.5, label="GMR mean")
    ax.fill_between(t_grid, mean - 2 * sd_total, mean + 2 * sd_total, color="C0", alpha=0.3, label="±2 SD, total variance")
    ax.fill_between(t_grid, mean - 2 * sd_calinon, mean + 2 * sd_calinon, color="C1", alpha=0.5, label="±2 SD, eq. 2.7 (Σ r²Σ)")
    ax.set(xlabel="normalised time [0-1]", ylabel="scaled angle [0-1]", title=f"GMR of the K = {k} model")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    ax.plot(t_grid, sd_total, "C0", label="total variance")
    ax.plot(t_grid, sd_calinon, "C1", label="eq. 2.7 (Σ r²Σ)")
    ax.plot(centres, sd_data, "ko", ms=4, label=f"data around the mean ({n_bins} time bins)")
    ax.set(xlabel="normalised time [0-1]", ylabel="conditional SD of the scaled angle [0-1]", title="Which band matches the data?")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
