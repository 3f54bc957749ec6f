"""Plotting of Gaussian mixtures shared by the notebooks' figures."""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

from stgmm_lib.mixture import GMM, check_dims

__all__ = ["draw_gmm_ellipses"]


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
