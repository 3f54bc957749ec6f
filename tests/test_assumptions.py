"""Levene's test against scipy on the thesis's Table B4.1, and the residual figure."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from scipy import stats

from stgmm_lib.rl import fit_trials_anova
from stgmm_lib.stats import LEVENE_COLUMNS, levene_test, residual_plot
from stgmm_lib.thesis import load_thesis_rl_trials


@pytest.fixture(scope="module")
def trials():
    return load_thesis_rl_trials()


def _cells(trials):
    return [group["trials"].to_numpy() for _, group in trials.groupby(["algorithm", "learning_goal"])]


@pytest.mark.parametrize("centre", ["mean", "median"])
def test_levene_equals_scipy_on_table_b4_1(trials, centre):
    table = levene_test(fit_trials_anova(trials), centre=centre)
    expected = stats.levene(*_cells(trials), center=centre)
    assert list(table.columns) == list(LEVENE_COLUMNS)
    assert table.iloc[0]["Levene Statistic"] == pytest.approx(expected.statistic, rel=1e-12)
    assert table.iloc[0]["Sig."] == pytest.approx(expected.pvalue, rel=1e-9)
    assert (table.iloc[0]["df1"], table.iloc[0]["df2"]) == (9, 90)


def test_levene_separates_goal_a2(trials):
    """A2's cells (SD 2.5 and 4.7) against SDs of 90-150 elsewhere: unequal with A2, equal without it."""
    with_a2 = levene_test(fit_trials_anova(trials)).iloc[0]
    without = levene_test(fit_trials_anova(trials[trials["learning_goal"] != "A2"])).iloc[0]
    assert with_a2["Sig."] < 0.001 < 0.5 < without["Sig."]


def test_levene_rejects_unknown_centre(trials):
    with pytest.raises(ValueError, match="centre"):
        levene_test(fit_trials_anova(trials), centre="trimmed")


def test_residual_plot_shows_every_run(trials):
    anova = fit_trials_anova(trials)
    fig = residual_plot(anova, x_factor="Learning_Goal", ylabel="residual (trials)")
    ax = fig.axes[0]
    points = np.concatenate([line.get_ydata() for line in ax.lines if line.get_marker() == "o"])
    assert np.allclose(np.sort(points), np.sort(np.asarray(anova.model.resid)))
    assert ax.get_ylabel() == "residual (trials)" and ax.get_xlabel() == "Learning Goal"
    assert len([t for t in ax.texts if t.get_text().startswith("SD ")]) == 10
    plt.close(fig)
