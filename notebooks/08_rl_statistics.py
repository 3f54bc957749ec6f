# ---
# jupyter:
#   jupytext:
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

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # not used: the trials table is chosen by trials_source
trials_source = "thesis"
alpha = 0.05

# %%
import matplotlib.pyplot as plt
import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.rl import LEARNING_GOAL, analyse_rl_trials, thesis_tables
from stgmm_lib.stats import profile_plot
from stgmm_lib.thesis import (
    check_text_claims,
    compare_with_printed,
    findings_markdown,
    match_summary,
    printed_table_values,
    table_layout_observations,
)
from stgmm_lib.workflow import load_trials_source

ctx = setup_notebook("08_rl_statistics", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
pd.set_option("display.max_columns", 12)

# %% [markdown]
# ## Data

# %%
# NBVAL_CHECK_OUTPUT
trials, data_source = load_trials_source(trials_source, data_out=ctx.data_out)
print(f"{len(trials)} runs, data source: {data_source}")
print(trials.pivot_table(index="learning_goal", columns="algorithm", values="trials", aggfunc="size"))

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
