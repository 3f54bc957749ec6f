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
# # 05 - Mixed models, Table 1, Figures 9-10, Tables A5-A6 and the ordinal MAS model (thesis 3.6-3.7)
#
# All models are linear mixed models with a random intercept per subject, fitted by REML, tested with type III F
# tests and Satterthwaite denominator degrees of freedom, as R's `lmerTest` reports them (the kit's implementation
# in `stgmm_lib.stats.mixed` agrees with `lmerTest` to at least six significant digits, see `tests/test_mixed.py`).
# Multiple comparisons: estimated marginal means with Holm-adjusted p-values. One row per subject and target: the
# nearest-neighbour KLD of notebook 04 and the subject's mean final angles, trunk displacement and movement time.
#
# Models (thesis 3.6): KLD ~ group x target for EE, SA, SE; final angles, trunk displacement and time ~ group x
# target; in the stroke group EE KLD ~ (Biceps MAS + Triceps MAS) x target + time + EE final angle, KLD ~ FMA x
# target with time and final angle as covariates, and KLD ~ target; an ordinal logistic regression of Biceps MAS on
# EE final angle, time and EE KLD.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format; None = the kit's synthetic cohort
n_jobs = -1  # joblib workers, only used when the KLD scores of notebook 04 must be computed here

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.stroke import (
    TARGET_NAMES,
    TARGETS,
    anova_table,
    findings,
    fit_ch3_models,
    plot_mas_fma,
    plot_measures,
    run_kld_analysis,
    subject_target_table,
    sweep_settings,
    table_1,
    table_a5_1,
    table_a5_2,
    table_a6_1,
    table_a6_2,
)
from stgmm_lib.workflow import load_ch3_tables

ctx = setup_notebook("05_spasticity_statistics", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
data_source = "synthetic" if ctx.data_dir is None else "user"
pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 20)

# %% [markdown]
# ## 1. Inputs
#
# The KLD scores come from `out_dir/data/ch3_kld_scores.csv` (notebook 04); when that file is missing they are
# computed here with the same settings (and the same model cache).

# %%
trajectories, measures, subjects = load_ch3_tables(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick)
scores_file = ctx.data_out / "ch3_kld_scores.csv"
scores = pd.read_csv(scores_file) if scores_file.is_file() else None
if scores is None or set(scores["subject"].astype(str)) != set(trajectories["subject"]):
    settings = sweep_settings(ctx.quick)
    run = run_kld_analysis(trajectories, k_range=settings["k_range"], random_state=ctx.seed,
                                   mc_samples=settings["mc_samples"], n_jobs=n_jobs,
                                   cache_dir=ctx.out_dir / "cache" / "subject_models")
    scores = run.scores
    scores.to_csv(scores_file, index=False)
table = subject_target_table(scores, measures, subjects)

# %%
# NBVAL_CHECK_OUTPUT
print("subject x target rows per group:", table["group"].value_counts().sort_index().to_dict())
print("KLD scores per joint:", scores["joint"].value_counts().sort_index().to_dict())

# %% [markdown]
# ## 2. The mixed models: type III tests with Satterthwaite df

# %%
# NBVAL_CHECK_OUTPUT
models = fit_ch3_models(table)
print("models that could not be fitted:", models.failed or "none")
anova = anova_table(models)
ctx.save_table(anova, "table_ch3_anova", data_source=data_source,
               caption="Type III F tests (Satterthwaite df) of every chapter-3 mixed model")
print(anova[["num_df", "den_df", "F", "p", "sig"]].round({"den_df": 1, "F": 2, "p": 4}).to_string())

# %% [markdown]
# ## 3. Table 1: means (SD) per group and target
#
# Mean and SD over subjects of each subject's score or mean measure per target. `group sig` is the significance of
# the main effect of group in the measure's group x target model (thesis codes: `***` < .001, `**` < .01, `*` < .05,
# `°` < .1). The thesis prints only the rows of the published table; trunk displacement (cm) is added, since 3.7
# reports it in the text.

# %%
# NBVAL_CHECK_OUTPUT
t1 = table_1(table, models)
ctx.save_table(t1, "table_1", data_source=data_source, caption="Mean estimates per target and group: mean (SD) over subjects")
shown = pd.DataFrame({TARGET_NAMES[t]: t1[f"{TARGET_NAMES[t]} mean"].map("{:.2f}".format) + " ("
                      + t1[f"{TARGET_NAMES[t]} SD"].map("{:.2f}".format) + ")" for t in TARGETS})
shown["group effect"] = t1["group sig"]
print(shown.to_string())

# %% [markdown]
# ## 4. KLD and the clinical scores (Figure 9, section 3.7.1)

# %%
fig = plot_mas_fma(table)
ctx.save_figure(fig, "figure_9", caption="Biceps MAS (A) and FMA score (B) versus elbow extension KLD")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
for name in ("mas_EE", "fma_EE", "fma_SA", "fma_SE"):
    if name in models.fits:
        print(f"{name}: {models.formulas[name]}")
        print(models.anova(name).round({"den_df": 2, "F": 3, "p": 4}).to_string(index=False))

# %% [markdown]
# ### Ordinal logistic regression of Biceps MAS
#
# Proportional odds, `logit P(MAS <= j) = theta_j - x'beta`, one row per stroke subject and target. The thresholds
# are reported on the logit scale itself (statsmodels estimates the first threshold and log increments).

# %%
# NBVAL_CHECK_OUTPUT
if models.ordinal is not None:
    coef = models.ordinal.coefficients.set_index("term")
    thr = models.ordinal.thresholds.set_index("threshold")
    ordinal_table = pd.concat([coef[["estimate", "se", "z", "p"]],
                               thr[["estimate", "se"]].rename(index=lambda s: f"threshold {s}")])
    ctx.save_table(ordinal_table, "table_ordinal_mas", data_source=data_source,
                   caption="Ordinal logistic regression of Biceps MAS on EE final angle (deg), time (s) and EE KLD")
    print(ordinal_table.round(4).to_string())
else:
    print("ordinal model not fitted:", models.failed.get("ordinal_mas"))

# %% [markdown]
# ## 5. Movement per target (Figure 10, section 3.7.2) and the appendix tables

# %%
fig = plot_measures(models)
ctx.save_figure(fig, "figure_10", caption="Mean estimates (95 % CI) for the final angle and time per target for each group")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
a51, a52 = table_a5_1(models), table_a5_2(models)
ctx.save_table(a51, "table_a5_1", data_source=data_source,
               caption="KLD and final angle estimates of the stroke group at the centre targets, NC vs FC (Holm)")
ctx.save_table(a52, "table_a5_2", data_source=data_source,
               caption="Elbow extension FA and time, controls minus subjects with stroke at the centre targets (Holm)")
print(a51.round(3).to_string())
print(a52.round(2).to_string())

# %%
# NBVAL_CHECK_OUTPUT
a61, a62 = table_a6_1(models), table_a6_2(models)
ctx.save_table(a61, "table_a6_1", data_source=data_source,
               caption="Stroke-group KLD estimates at the far targets: FCL and FIL vs FC, FCL - FIL (Holm)")
ctx.save_table(a62, "table_a6_2", data_source=data_source,
               caption="Final angle and time estimates at the far targets per group: FCL and FIL vs FC (Holm)")
print(a61.round(2).to_string())
print(a62.round(2).to_string())

# %% [markdown]
# ## 6. The thesis's findings, checked on these data
#
# Each finding of section 3.7 beside the value computed here. On the synthetic cohort only the directions and the
# significance can be compared: the thesis's numbers come from its real recordings.

# %%
# NBVAL_CHECK_OUTPUT
found = findings(table, models)
ctx.save_table(found, "table_ch3_findings", data_source=data_source,
               caption="Findings of thesis 3.7 and whether the regenerated data show them")
ctx.note("## Findings of thesis 3.7 on these data\n" + found.to_markdown())
print(found[["regenerated", "shown"]].to_string())
