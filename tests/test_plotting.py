import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from stgmm_lib.mixture import GMM
from stgmm_lib.plotting import draw_gmm_ellipses


def test_ellipses_follow_the_covariance_axes():
    # component 0: axes 0.3 (along x) and 0.1; component 1: rotated by 30 deg, axes 0.4 and 0.2
    rot = np.array([[np.cos(np.pi / 6), -np.sin(np.pi / 6)], [np.sin(np.pi / 6), np.cos(np.pi / 6)]])
    covs = np.stack([np.diag([0.3**2, 0.1**2]), rot @ np.diag([0.4**2, 0.2**2]) @ rot.T])
    g = GMM([0.25, 0.75], [[0.0, 1.0], [2.0, 3.0]], covs)
    fig, ax = plt.subplots()
    patches = draw_gmm_ellipses(ax, g, n_std=2.0, weight_linewidth=True)
    assert len(patches) == 2 and len(ax.patches) == 2
    np.testing.assert_allclose(patches[0].center, [0.0, 1.0])
    np.testing.assert_allclose([patches[0].width, patches[0].height], [1.2, 0.4])
    assert patches[0].angle % 180 == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose([patches[1].width, patches[1].height], [1.6, 0.8])
    assert patches[1].angle % 180 == pytest.approx(30.0)
    assert patches[1].get_linewidth() > patches[0].get_linewidth()
    assert not patches[0].get_fill() or patches[0].get_facecolor()[3] == 0
    plt.close(fig)


def test_ellipses_of_a_marginal_pair_and_bad_dims():
    g = GMM([1.0], [[0.0, 1.0, 2.0]], [np.diag([1.0, 4.0, 9.0])])
    fig, ax = plt.subplots()
    (patch,) = draw_gmm_ellipses(ax, g, (0, 2), n_std=1.0, filled=True)
    np.testing.assert_allclose(patch.center, [0.0, 2.0])
    np.testing.assert_allclose(sorted([patch.width, patch.height]), [2.0, 6.0])
    with pytest.raises(ValueError, match="exactly two"):
        draw_gmm_ellipses(ax, g, (0, 1, 2))
    with pytest.raises(ValueError, match="out of range"):
        draw_gmm_ellipses(ax, g, (0, 3))
    plt.close(fig)


def test_bic_figure_names_the_colour_and_line_width_and_gmr_bands_follow_their_sds():
    import pandas as pd

    from stgmm_lib.plotting import figure_bic_sweep, figure_gmr_bands

    rng = np.random.default_rng(0)
    X = np.column_stack([np.tile(np.linspace(0, 1, 50), 4), rng.uniform(0, 1, 200)])
    trial = np.repeat(np.arange(4), 50)
    g = GMM([0.2, 0.8], [[0.2, 0.3], [0.7, 0.6]], [np.eye(2) * 0.01, np.eye(2) * 0.02])
    fig = figure_bic_sweep(X, trial, g, pd.Series([5.0, 3.0, 4.0], index=[1, 2, 3]))
    data_ax, bic_ax, colorbar_ax = fig.axes
    assert colorbar_ax.get_ylabel() == "trial"
    legend = [t.get_text() for t in data_ax.get_legend().get_texts()]
    assert legend == ["lightest component, w = 0.20", "heaviest component, w = 0.80"]
    assert "line width" in data_ax.get_legend().get_title().get_text()
    assert bic_ax.lines[1].get_xdata()[0] == 2
    plt.close(fig)

    t = np.linspace(0, 1, 11)
    fig = figure_gmr_bands(X, t, 0.5 + 0 * t, 0.1 + 0 * t, 0.05 + 0 * t, k=2, n_bins=5)
    bands, sds = fig.axes
    np.testing.assert_allclose(sds.lines[0].get_ydata(), 0.1)
    assert len(sds.lines[2].get_xdata()) == 5 and bands.get_title() == "GMR of the K = 2 model"
    plt.close(fig)
