"""Pairwise comparisons against thesis Tables B6.3 and B7.1, and estimated marginal means of an
unbalanced design against statsmodels contrasts of a differently coded model."""

from decimal import ROUND_HALF_UP, Decimal
from itertools import permutations

import numpy as np
import pandas as pd
import patsy
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from stgmm_lib.thesis.reference import load_thesis_rl_trials
from stgmm_lib.stats.anova import two_way_anova
from stgmm_lib.stats.comparisons import bonferroni_posthoc, emm_pairwise_comparisons, estimated_marginal_means

LABELS = {"algorithm": "Algorithm", "learning_goal": "Learning_Goal"}
COLUMNS = ["Mean Difference (I-J)", "Std. Error", "Sig.", "Lower Bound", "Upper Bound"]

# Thesis Table B6.3 (estimated marginal means, Bonferroni).
B6_3 = {
    "Dynamic_AS | Static_AS": ["-6008.200", "28.293", ".000", "-6064.602", "-5951.798"],
    "Static_AS | Dynamic_AS": ["6008.200", "28.293", ".000", "5951.798", "6064.602"],
}
# Thesis Table B7.1 (observed means, Bonferroni, MS(Error) = 16010.208).
B7_1 = {
    "B1 | B2": ["-630.150", "40.0128", ".000", "-738.709", "-521.591"],
    "B1 | C1": ["20.700", "40.0128", "1.000", "-87.859", "129.259"],
    "B1 | C2": ["-531.050", "40.0128", ".000", "-639.609", "-422.491"],
    "B2 | B1": ["630.150", "40.0128", ".000", "521.591", "738.709"],
    "B2 | C1": ["650.850", "40.0128", ".000", "542.291", "759.409"],
    "B2 | C2": ["99.100", "40.0128", ".094", "-9.459", "207.659"],
    "C1 | B1": ["-20.700", "40.0128", "1.000", "-129.259", "87.859"],
    "C1 | B2": ["-650.850", "40.0128", ".000", "-759.409", "-542.291"],
    "C1 | C2": ["-551.750", "40.0128", ".000", "-660.309", "-443.191"],
    "C2 | B1": ["531.050", "40.0128", ".000", "422.491", "639.609"],
    "C2 | B2": ["-99.100", "40.0128", ".094", "-207.659", "9.459"],
    "C2 | C1": ["551.750", "40.0128", ".000", "443.191", "660.309"],
}


def assert_printed(computed: float, printed: str, where: str) -> None:
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    rounded = Decimal(repr(float(computed))).quantize(Decimal(1).scaleb(-decimals), rounding=ROUND_HALF_UP)
    assert rounded == Decimal(printed), f"{where}: computed {float(computed)!r}, printed {printed}"


@pytest.fixture(scope="module")
def without_a2():
    trials = load_thesis_rl_trials()
    return two_way_anova(
        trials[trials["learning_goal"] != "A2"],
        response="trials", factor_a="algorithm", factor_b="learning_goal", labels=LABELS,
    )


@pytest.mark.parametrize("which", ["B6.3", "B7.1"])
def test_comparisons_equal_printed_values(which, without_a2):
    if which == "B6.3":
        table, printed = emm_pairwise_comparisons(without_a2, "Algorithm"), B6_3
    else:
        table, printed = bonferroni_posthoc(without_a2, "Learning_Goal"), B7_1
    assert list(table.index) == list(printed)
    for row, cells in printed.items():
        for column, text in zip(COLUMNS, cells, strict=True):
            assert_printed(table.at[row, column], text, f"{which} {row} {column}")


def test_posthoc_sig_is_capped_and_ci_uses_bonferroni_quantile(without_a2):
    table = bonferroni_posthoc(without_a2, "Learning_Goal")
    assert table.at["B1 | C1", "Sig."] == 1.0  # 6 x p > 1
    t = stats.t.ppf(1 - 0.05 / (2 * 6), 72)
    row = table.loc["B2 | C2"]
    assert row["Upper Bound"] - row["Mean Difference (I-J)"] == pytest.approx(t * row["Std. Error"])
    raw_p = 2 * stats.t.sf(99.1 / row["Std. Error"], 72)
    assert row["Sig."] == pytest.approx(6 * raw_p)


# ---------------------------------------------------------------- unbalanced design

SIZES = {("p", "x"): 2, ("p", "y"): 7, ("p", "z"): 3, ("q", "x"): 6, ("q", "y"): 2, ("q", "z"): 4,
         ("r", "x"): 3, ("r", "y"): 3, ("r", "z"): 5}


@pytest.fixture(scope="module")
def unbalanced():
    rng = np.random.default_rng(11)
    level_effect = {"p": 0.0, "q": 6.0, "r": 3.0}
    column_effect = {"x": 0.0, "y": 8.0, "z": -4.0}
    rows = [(a, b, 50 + level_effect[a] + column_effect[b] + (5.0 if (a, b) == ("q", "y") else 0) + rng.normal(0, 2))
            for (a, b), n in SIZES.items() for _ in range(n)]
    data = pd.DataFrame(rows, columns=["a", "b", "y"])
    return data, two_way_anova(data, response="y", factor_a="a", factor_b="b")


def statsmodels_emm_contrasts(data: pd.DataFrame):
    """EMMs and their covariance from a treatment-coded statsmodels fit: average the model's design rows of a level's cells."""
    fit = smf.ols("y ~ C(a) * C(b)", data=data).fit()
    grid = pd.DataFrame([(a, b) for a in "pqr" for b in "xyz"], columns=["a", "b"])
    rows = np.asarray(patsy.dmatrix(fit.model.data.model_spec if hasattr(fit.model.data, "model_spec")
                                    else fit.model.data.design_info, grid))
    contrasts = np.vstack([rows[(grid["a"] == lev).to_numpy()].mean(axis=0) for lev in "pqr"])
    return fit, contrasts


def test_emms_of_unbalanced_design_are_unweighted_means_of_model_predictions(unbalanced):
    data, anova = unbalanced
    fit, contrasts = statsmodels_emm_contrasts(data)
    emm = estimated_marginal_means(anova, "a")
    test = fit.t_test(contrasts)
    np.testing.assert_allclose(emm["Mean"], np.asarray(test.effect).ravel(), rtol=1e-10)
    np.testing.assert_allclose(emm["Std. Error"], np.asarray(test.sd).ravel(), rtol=1e-10)
    # Closed form by hand: mean of cell means, SE = sqrt(MSE * sum 1/n) / K.
    cell_means = data.groupby(["a", "b"])["y"].mean().unstack()
    np.testing.assert_allclose(emm["Mean"], cell_means.mean(axis=1), rtol=1e-12)
    mse = anova.ms_error
    n = pd.DataFrame(SIZES, index=[0]).T[0].unstack()
    np.testing.assert_allclose(emm["Std. Error"], np.sqrt(mse * (1 / n).sum(axis=1)) / 3, rtol=1e-12)
    # Unbalanced: the EMMs are not the observed (weighted) level means.
    observed = data.groupby("a")["y"].mean()
    assert np.max(np.abs(emm["Mean"].to_numpy() - observed.to_numpy())) > 0.5


def test_emm_pairwise_comparisons_of_unbalanced_design(unbalanced):
    data, anova = unbalanced
    fit, contrasts = statsmodels_emm_contrasts(data)
    table = emm_pairwise_comparisons(anova, "a")
    levels = ["p", "q", "r"]
    t_bonf = stats.t.ppf(1 - 0.05 / (2 * 3), anova.df_error)
    for i, j in permutations(range(3), 2):
        test = fit.t_test(contrasts[i] - contrasts[j])
        row = table.loc[f"{levels[i]} | {levels[j]}"]
        assert row["Mean Difference (I-J)"] == pytest.approx(float(np.squeeze(test.effect)), rel=1e-10)
        assert row["Std. Error"] == pytest.approx(float(np.squeeze(test.sd)), rel=1e-10)
        assert row["Sig."] == pytest.approx(min(1.0, 3 * float(np.squeeze(test.pvalue))), rel=1e-8)
        assert row["Lower Bound"] == pytest.approx(row["Mean Difference (I-J)"] - t_bonf * row["Std. Error"])


def test_posthoc_of_unbalanced_design_uses_observed_means(unbalanced):
    data, anova = unbalanced
    table = bonferroni_posthoc(anova, "a")
    means, counts = data.groupby("a")["y"].mean(), data.groupby("a")["y"].size()
    row = table.loc["q | r"]
    assert row["Mean Difference (I-J)"] == pytest.approx(means["q"] - means["r"])
    assert row["Std. Error"] == pytest.approx(np.sqrt(anova.ms_error * (1 / counts["q"] + 1 / counts["r"])))
    emm_row = emm_pairwise_comparisons(anova, "a").loc["q | r"]
    assert abs(emm_row["Mean Difference (I-J)"] - row["Mean Difference (I-J)"]) > 0.1


def test_unknown_factor_is_rejected(unbalanced):
    _, anova = unbalanced
    with pytest.raises(ValueError, match="unknown factor"):
        emm_pairwise_comparisons(anova, "c")
