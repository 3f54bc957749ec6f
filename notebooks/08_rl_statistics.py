# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 08 - Statistics of the robot-learning experiment (thesis 4.3.5, 4.4, Appendices B5-B8)
#
# The robot learned five grasp goals (A2, B1, B2, C1, C2) with two reinforcement-learning algorithms
# (Dynamic_AS: dynamically growing action space; Static_AS: static action space), ten runs each. The response is
# the number of trials (algorithm iterations) until convergence, published in thesis Table B4.1.
#
# Procedure of section 4.3.5:
# 1. full factorial two-way ANOVA (type III sums of squares) of trials by algorithm and learning goal;
# 2. if the interaction is significant, find the goal(s) causing it, repeat the ANOVA without them, compare the
#    algorithms' estimated marginal means and the goals' observed means with the Bonferroni correction;
# 3. a one-way ANOVA of trials by algorithm for each excluded goal.
#
# The culprit goal is found by computation: greedy backward elimination, dropping at each step the goal whose
# removal gives the smallest interaction F, until the interaction is no longer significant.
#
# `trials_source`: `"thesis"` (Table B4.1, shipped with the kit), `"regenerated"` (the table notebook
# 07_rl_adaptation writes to `out_dir/data/rl_trials_regenerated.csv`) or the path of a CSV file with columns
# `learning_goal, run, algorithm, trials`.
#
# Besides the procedure, the notebook works through what it rests on:
#
# | topic | written out here | library |
# |---|---|---|
# | type III sums of squares of a two-way design | a 2×2 design by least squares, balanced and unbalanced | `two_way_anova` |
# | the ANOVA's assumptions | Exercise 1: Levene's test of equal variances | `levene_test`, `residual_plot` |
# | the post hoc exclusion of A2 | the contrast that hypothesis H2 planned before the runs | `analyse_rl_trials` |
# | the goals as 2 heights × 3 sides | Exercise 2: the goal effect split into height, side and their interaction | `two_way_anova` |
#
# Prerequisites: an introductory statistics course (t and F tests, least squares); notebook 07 for where the
# numbers come from (not needed to run this one).

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # not used: the trials table is chosen by trials_source
trials_source = "thesis"
alpha = 0.05

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.rl import LEARNING_GOAL, analyse_rl_trials, thesis_tables
from stgmm_lib.robot import ANCHOR_GOAL, GOAL_CONDITIONS
from stgmm_lib.stats import levene_test, profile_plot, residual_plot, two_way_anova
from stgmm_lib.thesis import (
    check_text_claims,
    compare_with_printed,
    findings_markdown,
    load_thesis_rl_trials,
    match_summary,
    printed_table_values,
    table_layout_observations,
)
from stgmm_lib.workflow import load_trials_source

ctx = setup_notebook("08_rl_statistics", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
pd.set_option("display.max_columns", 12)

# %% [markdown]
# **Try it.** Set `alpha = 0.01` in the parameter cell. The procedure still excludes A2 alone (the interaction
# without it has p = 0.979), and every confidence interval is now a 99 % one: the algorithms' difference in
# Table B6.3 widens from [5951.798, 6064.602] to [5933.340, 6083.060] trials.

# %% [markdown]
# ## Data
#
# Ten runs per algorithm and goal, the number of trials until convergence of each (Table B4.1). The goals of
# Table B3.1 sit on two heights and three sides around the demonstrated grasp point A1 (low, middle), which is not a
# learning goal: five of the six height × side positions are learned.

# %%
# NBVAL_CHECK_OUTPUT
trials, data_source = load_trials_source(trials_source, data_out=ctx.data_out)
print(f"{len(trials)} runs, data source: {data_source}")
print(trials.pivot_table(index="learning_goal", columns="algorithm", values="trials", aggfunc="size"))

# %%
# NBVAL_CHECK_OUTPUT
layout = pd.DataFrame(GOAL_CONDITIONS, index=["side", "height"]).T
layout["goal"] = [f"{goal} (anchor)" if goal == ANCHOR_GOAL else goal for goal in layout.index]
print(layout.pivot(index="height", columns="side", values="goal").loc[["high", "low"], ["left", "middle", "right"]].to_string())
cells = trials.groupby(["algorithm", "learning_goal"])["trials"].agg(["mean", "std", "size"])
print(cells.unstack("algorithm").round(1).to_string())

# %% [markdown]
# Two things to notice before any test. The Static_AS runs take about seven times as many trials as the
# Dynamic_AS runs, except at A2, where both need about 716. And the spread is not the same everywhere: A2's
# standard deviations are 2.5 and 4.7 trials, the other goals' 90 to 150. The section on assumptions comes back
# to this.
#
# The text of section 4.4 quotes standard deviations of 346 (Dynamic_AS) and 2872 (Static_AS) trials; Table B5.1
# prints 331.3 and 2597.6 for the same runs. The text's values are the standard deviations of the five goal means
# (checked at the end of the notebook), not of the runs.

# %% [markdown]
# ## The two-way ANOVA and its type III sums of squares
#
# The full factorial model of section 4.3.5 gives every algorithm $i$ and goal $j$ its own cell mean,
#
# $$y_{ijk} = \mu + \alpha_i + \beta_j + (\alpha\beta)_{ij} + \varepsilon_{ijk},\qquad
#   \varepsilon_{ijk} \sim \mathcal N(0, \sigma^2)\ \text{independent},$$
#
# with sum-to-zero constraints ($\sum_i\alpha_i = \sum_j\beta_j = 0$, and the interactions summing to zero over
# each index). SPSS's **type III** sum of squares of a term is what the residual sum of squares grows by when the
# term's columns are removed from the full model, all other terms kept:
#
# $$SS_\mathrm{III}(\text{term}) = SSE(\text{full model without the term}) - SSE(\text{full model}).$$
#
# Each term is tested against the error mean square, and the effect size is the partial $\eta^2$:
#
# $$F = \frac{SS_\text{term}/df_\text{term}}{SSE/df_E},\qquad \eta_p^2 = \frac{SS_\text{term}}{SS_\text{term} + SSE}.$$
#
# For the interaction of Table B5.2: $F_{4,90} = \dfrac{144\,368\,115.7/4}{1\,152\,986.4/90}
# = \dfrac{36\,092\,028.93}{12\,810.960} = 2817.277$ and
# $\eta_p^2 = 144\,368\,115.7/(144\,368\,115.7 + 1\,152\,986.4) = .992$. (The text of 4.4 quotes
# $F_{4,90} = 3717.251$ for the interaction, which is the learning goal's F in the same table.)
#
# In a 2×2 design every term has one column of $\pm 1$ (effect coding), so the definition fits in a few lines.
# Below it is applied to the algorithm × goal design of B1 and B2 (low and high on the left side; for a table of
# your own, its first two goals), once as recorded (10 runs per cell) and once unbalanced (3 runs dropped from the
# Dynamic_AS × B1 cell, 6 from Static_AS × B2), and compared with the library's SPSS-style table. In the balanced design the type III sums of squares equal the sequential
# (type I) ones; in the unbalanced one they do not, and only type III tests each effect adjusted for all others.

# %%
def type3_ss_2x2(y, a, b):
    """Type III sums of squares of a 2x2 design (effect coding), the error SS and the sequential SS of A."""
    xa = np.where(a == np.unique(a)[0], 1.0, -1.0)
    xb = np.where(b == np.unique(b)[0], 1.0, -1.0)
    X = np.column_stack([np.ones_like(y), xa, xb, xa * xb])

    def sse(columns):
        beta, *_ = np.linalg.lstsq(X[:, columns], y, rcond=None)
        return float(np.sum((y - X[:, columns] @ beta) ** 2))

    full = sse([0, 1, 2, 3])
    ss = {term: sse([c for c in range(4) if c != j]) - full for j, term in enumerate(["Intercept", "A", "B", "A * B"])}
    return ss, full, sse([0]) - sse([0, 1])


goals_2x2 = ["B1", "B2"] if {"B1", "B2"} <= set(trials["learning_goal"]) else sorted(trials["learning_goal"].unique())[:2]
algorithms_2x2 = sorted(trials["algorithm"].unique())[:2]  # Dynamic_AS, Static_AS
balanced = trials[trials["learning_goal"].isin(goals_2x2) & trials["algorithm"].isin(algorithms_2x2)]
in_cell = lambda algorithm, goal: balanced.index[(balanced["algorithm"] == algorithm) & (balanced["learning_goal"] == goal)]
drop = in_cell(algorithms_2x2[1], goals_2x2[1])[:6].union(in_cell(algorithms_2x2[0], goals_2x2[0])[:3])
rows = {}
for design, data in {"balanced": balanced, "unbalanced": balanced.drop(drop)}.items():
    ss, sse_full, type1_a = type3_ss_2x2(data["trials"].to_numpy(), data["algorithm"].to_numpy(), data["learning_goal"].to_numpy())
    lib = two_way_anova(data, response="trials", factor_a="algorithm", factor_b="learning_goal").table
    lib_ss = lib.loc[["Intercept", "algorithm", "learning_goal", "algorithm * learning_goal", "Error"], "Type III Sum of Squares"]
    assert np.allclose([*ss.values(), sse_full], lib_ss, rtol=1e-9), f"{design}: differs from two_way_anova"
    rows[design] = {"N": len(data), **{f"SS {term}": v for term, v in ss.items()}, "SS error": sse_full,
                    "sequential SS A": type1_a}

# %%
# NBVAL_CHECK_OUTPUT
print("type III sums of squares by hand equal two_way_anova's (balanced and unbalanced): True")
print(pd.DataFrame(rows).T.round(1).astype({"N": int}).to_string())

# %% [markdown]
# In the unbalanced design the sequential sum of squares of the algorithm (entered first) is larger than its
# type III one, because it also takes up part of the goal's effect, with which it is now correlated.
#
# **Try it.** Drop more runs: change `[:6]` to `[:9]` in the `drop` line, so the Static_AS × B2 cell keeps a single
# run. The hand computation still equals the library's, and the two kinds of sums of squares move further apart:
# the algorithm's type III SS is 109 455 214.1 trials², its sequential SS 217 887 912.2, twice as large.

# %% [markdown]
# ## The procedure of section 4.3.5

# %%
# NBVAL_CHECK_OUTPUT
result = analyse_rl_trials(trials, alpha=alpha)
interaction = result.full.interaction_name
print(f"full model: interaction F = {result.full.table.at[interaction, 'F']:.3f}, "
      f"p = {result.full.table.at[interaction, 'Sig.']:.3g}, significant: {result.interaction_significant}")
print(f"goal(s) excluded: {', '.join(result.excluded_goals) or 'none'}; "
      f"interaction resolved: {result.interaction_resolved}")
print(result.elimination.round({"interaction_F": 3, "interaction_p": 4}).to_string(index=False))

# %% [markdown]
# ## Tables B5.1-B8.2 at SPSS's printed precision

# %%
tables = thesis_tables(result)
for table_id, table in tables.items():
    ctx.save_table(table.values, table_id, caption=table.caption, data_source=data_source, display=table.formatted)
print(", ".join(tables))

# %%
# NBVAL_CHECK_OUTPUT
for table_id in ("table_b5_2", "table_b6_2"):
    print(table_id, "-", tables[table_id].caption)
    print(tables[table_id].formatted.to_string(), "\n")

# %%
# NBVAL_CHECK_OUTPUT
for table_id in ("table_b6_3", "table_b7_1", "table_b8_1", "table_b8_2"):
    if table_id in tables:
        print(table_id, "-", tables[table_id].caption)
        print(tables[table_id].formatted.to_string(), "\n")

# %% [markdown]
# ## Profile plots (Figures 19 and 20)
#
# Cell means of the full factorial models (equal to the estimated marginal means of the cells);
# non-parallel lines show the interaction.

# %%
ylabel = "Estimated marginal mean of trials to convergence (trials)"
fig19 = profile_plot(result.full, x_factor=LEARNING_GOAL, ylabel=ylabel, title="All learning goals")
ctx.save_figure(fig19, "figure_19", caption="Profile plot of the mean number of trials for all learning goals")
excluded = ", ".join(result.excluded_goals)
fig20 = profile_plot(result.main, x_factor=LEARNING_GOAL, ylabel=ylabel,
                     title=f"Without goal {excluded}" if excluded else "All learning goals (no goal excluded)")
ctx.save_figure(fig20, "figure_20", caption=f"Profile plot of the mean number of trials without goal(s) {excluded or 'none'}")
plt.show()

# %% [markdown]
# ## The ANOVA's assumptions
#
# The F tests above hold exactly if the runs are independent, the errors normal, and the error variance the same
# in every cell; the error mean square pools the ten cells into one $\hat\sigma^2$. With ten runs per cell the F test
# is robust to moderate departures, but not to variances that differ by a factor of thousands.
#
# * **Independence.** Each run is a separate learning procedure with its own exploration (4.3.4).
# * **Normality** of the residuals: the Shapiro-Wilk test below.
# * **Equal variances**: Levene's test, SPSS's "Test of Equality of Error Variances". It runs a one-way ANOVA on the
#   absolute deviations from the cell means, $z_{ijk} = |y_{ijk} - \bar y_{ij\cdot}|$, over the $c$ cells:
#
# $$W = \frac{(N-c)\sum_{ij} n_{ij}\,(\bar z_{ij\cdot} - \bar z)^2}{(c-1)\sum_{ijk}(z_{ijk} - \bar z_{ij\cdot})^2}
#   \ \sim\ F_{c-1,\,N-c}\ \text{under equal variances}.$$

# %%
# NBVAL_CHECK_OUTPUT
for name, model in {"all goals (Table B5.2's model)": result.full, "without the excluded goal(s) (Table B6.2's model)": result.main}.items():
    levene = levene_test(model).iloc[0]
    shapiro = stats.shapiro(np.asarray(model.model.resid))
    print(f"{name}: Levene W({levene['df1']:.0f}, {levene['df2']:.0f}) = {levene['Levene Statistic']:.3f}, p = {levene['Sig.']:.2g}; "
          f"Shapiro-Wilk of the residuals W = {shapiro.statistic:.3f}, p = {shapiro.pvalue:.2f}")
sd = trials.groupby(["algorithm", "learning_goal"])["trials"].std()
print(f"largest / smallest cell variance: {(sd.max() / sd.min()) ** 2:.0f}")
print(f"error mean square: all goals {result.full.ms_error:.3f}, without {excluded or 'none'} {result.main.ms_error:.3f}")
for goal, table in result.excluded_anova.items():
    print(f"within-groups mean square of goal {goal} alone (Table B8.2): {table.at['Within Groups', 'Mean Square']:.3f}")

# %%
fig = residual_plot(result.full, x_factor=LEARNING_GOAL, ylabel="residual (trials)",
                    title="Residuals of the full factorial model per cell")
ctx.save_figure(fig, "figure_residuals_by_cell", caption="Residuals of the two-way ANOVA on all goals per cell, with each cell's SD")
plt.show()

# %% [markdown]
# The residuals look normal and, without A2, the eight cells have equal variances (Levene p = 0.90). With A2 they
# do not: its two cells vary a thousand times less than the others. Two consequences for the thesis's tests:
#
# * In the full model the error mean square (12 810.960) averages cells of variance 8 000 to 23 000 (16 010.208 on
#   average, the error mean square without A2) with A2's 6 and 22, so the F tests of the full model are computed with an error variance smaller than the other goals' (16 010
#   without A2), and A2's differences are judged against a variance 900 times its own (13.967 in Table B8.2).
#   The interaction is so large that the conclusion stands, but the F values are not what they would be under
#   equal variances.
# * Excluding A2 and testing it alone (Tables B6.2 and B8.2) also solves the variance problem, which is a better
#   reason for the split than the profile plot.
#
# **Try it.** A log transform is the usual remedy for unequal variances. In the first cell of this section, add
# `result_log = analyse_rl_trials(trials.assign(trials=np.log(trials["trials"])))` and loop over `result_log.full`
# and `result_log.main` instead. On the log scale it gets worse, not better: Levene's W rises from 4.868 to 8.872
# (A2's runs are still far tighter), the residuals are no longer normal (Shapiro-Wilk W = 0.808, p < 0.001), and
# `result_log.excluded_goals` is A2, B2 and C2, because on the log scale the Static_AS / Dynamic_AS ratio differs
# between the low and the high goals (about 8.5 and 5.3). The trials themselves are the better scale here.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex08_levene_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): Levene's test by hand
#
# Write `levene_by_hand(y, cell)`: `y` is an array of the responses (trials), `cell` an array of the same length
# with each observation's cell label. Return the statistic $W$ of the equation above, its two degrees of freedom
# $c - 1$ and $N - c$, and the p-value (`scipy.stats.f.sf`), as a tuple `(W, df1, df2, p)`. Use numpy (and
# pandas for grouping if you like). The cell after yours checks your function on a case you can work out by hand
# first, then against `scipy.stats.levene(..., center="mean")` and the library's `levene_test` on the models with
# and without the excluded goal(s).
#
# <details><summary>Hint</summary>
#
# `np.unique(cell, return_inverse=True)` numbers the cells; `np.bincount(index, weights=y) / np.bincount(index)`
# gives every cell's mean. With $z = |y - \bar y_{cell}|$ the statistic is the one-way ANOVA F of $z$: the
# between-cell mean square over the within-cell one.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex08_levene", "locked": false, "schema_version": 3, "solution": true, "task": false}
def levene_by_hand(y, cell):
    """Levene's W (deviations from the cell means), df1, df2 and the p-value."""
    ### BEGIN SOLUTION
    y, cell = np.asarray(y, dtype=float), np.asarray(cell)
    labels, index = np.unique(cell, return_inverse=True)
    c, n = len(labels), len(y)
    cell_mean = np.bincount(index, weights=y) / np.bincount(index)
    z = np.abs(y - cell_mean[index])
    z_cell = np.bincount(index, weights=z) / np.bincount(index)
    between = np.sum(np.bincount(index) * (z_cell - z.mean()) ** 2) / (c - 1)
    within = np.sum((z - z_cell[index]) ** 2) / (n - c)
    w = between / within
    ### END SOLUTION
    return w, c - 1, n - c, stats.f.sf(w, c - 1, n - c)


# %% nbgrader={"grade": true, "grade_id": "ex08_levene_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    # by hand: cells {0, 2, 4} and {0, 4, 8} give z = (2, 0, 2) and (4, 0, 4), cell means of z 4/3 and 8/3, overall 2:
    # between = 3 (2/3)^2 + 3 (2/3)^2 = 8/3 on 1 df, within = 8/3 + 32/3 = 40/3 on 4 df, W = (8/3) / (10/3) = 0.8
    w, df1, df2, _ = levene_by_hand(np.array([0.0, 2, 4, 0, 4, 8]), np.array(list("aaabbb")))
    assert (df1, df2) == (1, 4), f"2 cells of 3 give (c - 1, N - c) = (1, 4) df, yours ({df1}, {df2})"
    assert np.isclose(w, 0.8), (
        f"the case by hand gives W = 0.8 (comment above), yours {w:.4g}: z is the absolute deviation from the cell "
        "mean, and W is the one-way ANOVA F of z")
    for model in (result.full, result.main):
        data = model.data
        cell_label = (data["factor_a"] + " | " + data["factor_b"]).to_numpy()
        w, df1, df2, p = levene_by_hand(data["response"].to_numpy(), cell_label)
        expected = levene_test(model).iloc[0]
        assert (df1, df2) == (expected["df1"], expected["df2"]), f"degrees of freedom {df1}, {df2}"
        groups = [data.loc[cell_label == label, "response"].to_numpy() for label in np.unique(cell_label)]
        assert np.isclose(w, stats.levene(*groups, center="mean").statistic), (
            "differs from scipy.stats.levene(center='mean'): with unequal cells weight each cell's squared deviation "
            "by its size")
        assert np.isclose(w, expected["Levene Statistic"]), f"W = {w}, the library's {expected['Levene Statistic']}"
        assert np.isclose(p, expected["Sig."]), "p-value differs from the library"
    print("levene_by_hand matches the library and scipy")

# %% [markdown]
# ## The exclusion of A2 is post hoc
#
# The thesis decided to drop A2 after looking at Figure 19, and the kit's backward elimination, which drops the
# goal whose removal minimises the interaction F, is just as much a choice made after seeing the data. The p-values
# of the second ANOVA (Table B6.2) are then not the nominal ones: choosing the exclusion that makes the interaction
# smallest biases its F towards zero. Here that does not change the conclusion (without any other goal the
# interaction F stays above 3500, see the elimination table above), but it is worth knowing the clean way.
#
# Hypothesis H2 (4.3.1) named A2 **before** the experiment: it is the only goal that needs learning outside the
# principal-component space only (4.3.3). That makes "A2 against the other four goals, Dynamic_AS against
# Static_AS" a planned interaction contrast, tested in the full model with a valid p-value. With goal coefficients
# $c = (4, -1, -1, -1, -1)$ for (A2, B1, B2, C1, C2), algorithm coefficients $d = (1, -1)$ and $n = 10$ runs per cell,
#
# $$\hat\psi = \sum_{i,j} d_i\,c_j\,\bar y_{ij\cdot},\qquad SS_\psi = \frac{n\,\hat\psi^2}{\sum_{i,j} d_i^2c_j^2},
#   \qquad F_{1,90} = \frac{SS_\psi}{MS_E}.$$
#
# The contrast is one of the interaction's four degrees of freedom; the other three are the interaction among B1,
# B2, C1 and C2 alone, so its sum of squares must be Table B6.2's interaction sum of squares (3084.700).

# %%
# NBVAL_CHECK_OUTPUT
cell_means = trials.pivot_table(index="learning_goal", columns="algorithm", values="trials", aggfunc="mean")
c_goal = pd.Series({"A2": 4.0, "B1": -1.0, "B2": -1.0, "C1": -1.0, "C2": -1.0})
d_algorithm = pd.Series({"Dynamic_AS": 1.0, "Static_AS": -1.0})
if set(cell_means.index) == set(c_goal.index) and set(cell_means.columns) == set(d_algorithm.index):
    coefficients = np.outer(d_algorithm, c_goal)
    psi = float((coefficients * cell_means.loc[c_goal.index, d_algorithm.index].to_numpy().T).sum())
    n_cell = int(trials.groupby(["algorithm", "learning_goal"]).size().min())
    ss_psi = n_cell * psi**2 / float((coefficients**2).sum())
    ss_interaction = result.full.table.at[interaction, "Type III Sum of Squares"]
    f_psi = ss_psi / result.full.ms_error
    print(f"psi = {psi:.1f} trials; SS_psi = {ss_psi:.2f}, {100 * ss_psi / ss_interaction:.3f} % of the interaction's "
          f"{ss_interaction:.2f}; F(1, {result.full.df_error}) = {f_psi:.1f}, p = {stats.f.sf(f_psi, 1, result.full.df_error):.1g}")
    rest = ss_interaction - ss_psi
    f_rest = rest / 3 / result.full.ms_error
    print(f"the other 3 df: SS = {rest:.3f} (Table B6.2's interaction: 3084.700); F(3, {result.full.df_error}) = {f_rest:.3f}, "
          f"p = {stats.f.sf(f_rest, 3, result.full.df_error):.3f}")
else:
    print("the planned contrast is defined for the thesis's goals A2, B1, B2, C1, C2 and its two algorithms")

# %% [markdown]
# The planned contrast carries 99.998 % of the interaction, and what is left is no interaction at all, the same
# conclusion as the post hoc exclusion, reached in one model with the test that was planned. (With A2's tiny
# variance in the pooled error the F is still only approximate; a test with each cell's own variance,
# $\hat\psi / \sqrt{\sum d_i^2c_j^2 s_{ij}^2/n}$, gives $t = -52$, as clear.)
#
# **Try it.** Single out another goal: set `c_goal` to 4 for B2 and −1 for the others. That contrast carries only
# 6.3 % of the interaction, and the other three degrees of freedom keep an F of 3520: no single goal but A2
# explains it.

# %% [markdown]
# ## The goals are 2 heights × 3 sides
#
# The thesis treats the learning goal as one factor with five levels, but Table B3.1 builds the goals from two
# conditions, height (low, high) and side (right, middle, left), and the table at the top of the notebook shows
# the design: five of the six height × side cells, the sixth (low, middle) being the demonstrated grasp point A1.
# Two things follow.
#
# * The four goals kept in Table B6.2, B1, C1, B2 and C2, form a complete 2 × 2 of height and side. Their goal
#   effect (3 df, $SS = 7\,086\,931.05$) splits into a height effect, a side effect and a height × side
#   interaction of 1 df each, which say more than "the goals differ" and the six post hoc comparisons of
#   Table B7.1.
# * With A2 included the design is incomplete: middle exists only at the high level, so height and side cannot
#   both be crossed with algorithm in a factorial model, and A2's special role cannot be told apart from "middle"
#   (or from "the goal above the anchor"). `two_way_anova` refuses such a design (an empty cell).
#
# For balanced data the split uses contrasts of the goal means ($n = 20$ runs per goal):
# $SS = n\,\hat\psi^2/\sum_j c_j^2$ with $\hat\psi = \sum_j c_j\bar y_j$.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex08_height_side_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): height and side
#
# Write `height_side_ss(goal_means, n_per_goal)`. `goal_means` is a pandas Series of the mean trials of the goals
# B1, B2, C1 and C2 (indexed by goal, both algorithms pooled) and `n_per_goal` the number of runs per goal. Return
# a dict with the sums of squares of the three orthogonal contrasts, keys `"height"` (high against low),
# `"side"` (left against right) and `"height * side"`, in trials². Find each goal's height and side in Table B3.1
# (or `GOAL_CONDITIONS`). The cell after yours checks that the three add up to Table B6.2's Learning_Goal sum of
# squares and that each equals the library's two-way ANOVA of trials by height and side on the same runs (the
# runs of this notebook's table if it has the four goals, else the thesis's Table B4.1).
#
# <details><summary>Hint</summary>
#
# A contrast is a coefficient per goal, $+1$ or $-1$, summing to 0 (height: the two high goals against the two low
# ones). Its estimate is $\psi = \sum_g c_g \bar y_g$ and its sum of squares $n\,\psi^2 / \sum_g c_g^2$; the
# interaction's coefficients are the products of the height and side coefficients.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex08_height_side", "locked": false, "schema_version": 3, "solution": true, "task": false}
def height_side_ss(goal_means, n_per_goal):
    """Sums of squares (trials^2) of the height, side and height x side contrasts of the goals B1, B2, C1, C2."""
    ### BEGIN SOLUTION
    contrasts = {"height": {"B1": -1, "C1": -1, "B2": 1, "C2": 1},
                 "side": {"B1": 1, "B2": 1, "C1": -1, "C2": -1},
                 "height * side": {"B1": -1, "C2": -1, "B2": 1, "C1": 1}}
    out = {}
    for name, coefficients in contrasts.items():
        c = pd.Series(coefficients, dtype=float)
        psi = float((c * goal_means[c.index]).sum())
        out[name] = n_per_goal * psi**2 / float((c**2).sum())
    ### END SOLUTION
    return out


# %% nbgrader={"grade": true, "grade_id": "ex08_height_side_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    source = trials if {"B1", "B2", "C1", "C2"} <= set(trials["learning_goal"]) else load_thesis_rl_trials()
    four = source[source["learning_goal"].isin(["B1", "B2", "C1", "C2"])]
    four = four.assign(side=four["learning_goal"].map(lambda g: GOAL_CONDITIONS[g][0]),
                       height=four["learning_goal"].map(lambda g: GOAL_CONDITIONS[g][1]))
    mine = height_side_ss(four.groupby("learning_goal")["trials"].mean(), int(four.groupby("learning_goal").size().min()))
    assert set(mine) == {"height", "side", "height * side"}, f"keys {sorted(mine)}, expected height, side, height * side"
    reduced = two_way_anova(four, response="trials", factor_a="algorithm", factor_b="learning_goal").table
    assert np.isclose(sum(mine.values()), reduced.at["learning_goal", "Type III Sum of Squares"]), (
        f"the three add up to {sum(mine.values()):.2f}, the goal SS is {reduced.at['learning_goal', 'Type III Sum of Squares']:.2f}: "
        "orthogonal contrasts split it exactly; check that each has coefficients ±1 summing to 0 and SS = n ψ² / Σc²")
    by_height_side = two_way_anova(four, response="trials", factor_a="height", factor_b="side").table["Type III Sum of Squares"]
    for name in mine:
        assert np.isclose(mine[name], by_height_side[name]), (
            f"{name}: {mine[name]:.2f}, the library's {by_height_side[name]:.2f}: the sum is right, so two contrasts are "
            "swapped; look up each goal's height and side in GOAL_CONDITIONS")
    print("height_side_ss splits the goal effect of Table B6.2 as the library's height x side ANOVA does")

# %% [markdown]
# The same split with its tests, from the library alone: the sums of squares of the height × side ANOVA, each
# tested against the error mean square of the algorithm × goal model of Table B6.2 (the eight cells of which are
# the algorithm × height × side cells, so its error is the three-way model's error).

# %%
# NBVAL_CHECK_OUTPUT
if {"B1", "B2", "C1", "C2"} <= set(trials["learning_goal"]):
    four = trials[trials["learning_goal"].isin(["B1", "B2", "C1", "C2"])]
    four = four.assign(side=four["learning_goal"].map(lambda g: GOAL_CONDITIONS[g][0]),
                       height=four["learning_goal"].map(lambda g: GOAL_CONDITIONS[g][1]))
    split = two_way_anova(four, response="trials", factor_a="height", factor_b="side").table.loc[["height", "side", "height * side"]]
    reduced = two_way_anova(four, response="trials", factor_a="algorithm", factor_b="learning_goal")
    split["F"] = split["Type III Sum of Squares"] / reduced.ms_error
    split["Sig."] = stats.f.sf(split["F"], 1, reduced.df_error)
    split["% of the goal SS"] = 100 * split["Type III Sum of Squares"] / reduced.table.at["learning_goal", "Type III Sum of Squares"]
    print(f"error mean square {reduced.ms_error:.3f} on {reduced.df_error} df")
    print(split[["Type III Sum of Squares", "F", "Sig.", "% of the goal SS"]].round(4).to_string())

# %% [markdown]
# Height carries 98.6 % of the goal effect: the high goals B2 and C2 need about 600 more trials than the low ones,
# with either algorithm. Side adds a small difference (left about 60 trials more than right, p = 0.04, which the
# Bonferroni-corrected pairs B1-C1 and B2-C2 of Table B7.1 do not pick up), and height × side is not significant.
# This is hypothesis H2 seen from the design: moving the grasp point up needs more learning than moving it sideways.
#
# ## Printed values and internal consistency of the thesis
#
# On the thesis's data every table cell is compared with the printed value at its printed precision, and the
# numbers quoted in the text of section 4.4 are checked against the recomputed tables.

# %%
# NBVAL_CHECK_OUTPUT
if data_source == "thesis":
    comparison = compare_with_printed({k: t.values for k, t in tables.items()}, printed_table_values(list(tables)))
    print(match_summary(comparison))
    findings = findings_markdown(comparison, check_text_claims(result), table_layout_observations(result))
    ctx.note(findings)
    print(findings)
else:
    ctx.note(f"## Chapter 4 statistics\n\nComputed from {data_source} trials ({trials_source}); goal(s) excluded "
             f"for the interaction: {excluded or 'none'}. The thesis's printed values come from its own robot runs.")
    print("no comparison with the printed values: the data are not the thesis's Table B4.1")

# %% [markdown]
# ## Paired runs: were the two algorithms run independently?
#
# Run r of Dynamic_AS and run r of Static_AS are separate learning procedures. Run independently, the difference
# Static_AS − Dynamic_AS of the same run number would scatter like the difference of any two runs of the goal
# (the two algorithms' SDs combined: 164-198 trials on B1, B2, C1, C2). Table B4.1 behaves otherwise: on many runs
# the difference is 6000 trials almost exactly, three aborts of 2000 trials plus the paired Dynamic_AS count (15 of
# the 40 runs of B1, B2, C1, C2 within ±7, where independent runs give 1.7 on average), the SD of the differences on
# B2 and C2 is 39 and 50 trials with a correlation of 0.98 and 0.92 between the algorithms' runs, and at A2 every
# difference is within ±9 trials. The table below lists the differences per goal; the test counts the
# runs of B1, B2, C1, C2 within 6000 ± 7 and compares the count with every other pairing of the same goal's runs
# (the expected count for independent runs) and with random re-pairings (the p-value).

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.rl import paired_differences, pairing_summary, pairing_test

b4_1 = load_thesis_rl_trials()
pairs = paired_differences(b4_1)
print(pairs["difference"].unstack("goal").astype(int).to_string())
print(pairing_summary(b4_1).round(2).to_string())
band = pairing_test(b4_1, ["B1", "B2", "C1", "C2"], value=6000, tolerance=7, n_permutations=2000, seed=ctx.seed)
print(f"runs of B1, B2, C1, C2 with Static_AS - Dynamic_AS within 6000 ± 7: {band.observed} of {band.runs}; "
      f"independent runs would give {band.expected_independent:.1f} on average (permutation p = {band.p_value:.4f})")
a2 = pairs.loc["A2", "difference"]
a2_sd = b4_1[b4_1["learning_goal"] == "A2"].groupby("algorithm")["trials"].std().round(1).to_dict()
print(f"A2: every difference within ±{int(a2.abs().max())} trials (SDs of the two algorithms: {a2_sd})")

# %% [markdown]
# What it implies. A Static_AS run that is "three aborts plus the Dynamic_AS run of the same number" can only come
# from the two algorithms sharing their random numbers (common random numbers), or from the Static_AS count being
# computed from the Dynamic_AS one; either way the 20 runs of a goal are 10 pairs, not 20 independent observations,
# and a two-way ANOVA that treats them as independent (Appendix B5) misstates the error term. It also explains A2's
# tiny SDs (2.5 and 4.7 trials against 90-150 elsewhere): if both algorithms take the same path whenever no abort
# happens, A2's 20 runs hardly differ. Notebook 07 runs the kit's experiment with common random numbers as a
# variant (`common_random_numbers=True`) and reports whether that brings the A2 spread down.
