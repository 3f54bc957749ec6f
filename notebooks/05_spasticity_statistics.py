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
# All models are linear mixed models with a random intercept per subject, fitted by REML and tested with type III F
# tests, as R's `lmerTest` reports them (`stgmm_lib.stats.mixed` agrees with `lmerTest`, `pbkrtest` and `emmeans` to
# at least six significant digits, see `tests/test_mixed.py`). Denominator df: Satterthwaite, as thesis 3.6 says;
# Kenward-Roger (emmeans' default for such models) is one of the alternatives of section 7. Multiple comparisons:
# estimated marginal means with Holm-adjusted p-values. One row per subject and target: the nearest-neighbour KLD
# of notebook 04 and the subject's mean final angles, trunk displacement and movement time.
#
# Models (thesis 3.6): KLD ~ group x target for EE, SA, SE; final angles, trunk displacement and time ~ group x
# target; in the stroke group EE KLD ~ (Biceps MAS + Triceps MAS) x target + time + EE final angle, KLD ~ FMA x
# target with time and final angle as covariates, and KLD ~ target; an ordinal logistic regression of Biceps MAS on
# EE final angle, time and EE KLD.
#
# The thesis leaves some choices open. This notebook runs its most likely reading (`THESIS_READING`):
#
# * **MAS as a factor**: 3.6 lists "Biceps and Triceps MAS ... as factors", Figure 9A has a box per grade, and R
#   reads a column holding "1+" as text, that is as a factor;
# * **stroke-only models** for every comparison of targets within the stroke group (3.6 names them for that
#   purpose), and control-only models within the control group: the KLD of the two groups differs in spread by
#   one or two orders of magnitude, which one pooled model would average away;
# * **centred covariates**: in `KLD ~ FMA x target + ...` the test of "target" holds FMA fixed, at 0 when FMA is
#   used as measured (a score no subject has) and at its mean when it is centred. Every term's table row says what
#   its test holds fixed, and the uncentred reading stands beside it;
# * the **refit without Subject 5**, the subject whose KLD 3.7 calls exceptionally high.
#
# Section 7 then repeats every finding of 3.7 under each alternative, one choice changed at a time.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort of the kit
n_jobs = -1  # joblib workers, only used when the KLD scores of notebook 04 must be computed here
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
exclude_subject = "S05"  # the subject of the thesis's exclusion refit (its Subject 5); None skips the refit
trajectories = None  # a joint-angle table (CSV) of any tracker instead of data_dir: see environment_docs/data_format.md

# %%
import matplotlib.pyplot as plt
import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.stroke import (
    TARGET_NAMES,
    TARGETS,
    THESIS_READING,
    analysis_choices,
    anova_table,
    check_cohort,
    figure_10_caption,
    findings,
    fit_ch3_models,
    ordinal_table,
    plot_mas_fma,
    plot_measures,
    run_kld_analysis,
    run_sensitivity,
    singular_notes,
    subject_target_table,
    sweep_settings,
    table_1,
    table_a5_1,
    table_a5_2,
    table_a6_1,
    table_a6_2,
)
from stgmm_lib.workflow import calibrated_cells, load_ch3_tables

ctx = setup_notebook("05_spasticity_statistics", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
data_source = "synthetic" if ctx.data_dir is None and trajectories is None else "user"
reading = THESIS_READING.replace(refit_without=exclude_subject)
pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 20)
pd.set_option("display.max_colwidth", 70)

# %% [markdown]
# ## 1. Inputs
#
# The KLD scores come from `out_dir/data/ch3_kld_scores.csv` (notebook 04); when that file is missing they are
# computed here with the same settings (and the same model cache). The group comparisons need at least two subjects
# per group; models that these data cannot support (e.g. a clinical covariate with too few subjects with stroke) are
# listed below and in the notes, not fitted.

# %%
trajectories, measures, subjects = load_ch3_tables(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick,
                                                   trajectories=trajectories)
check_cohort(trajectories, min_controls=2, min_stroke=2, purpose="the mixed models of notebook 05")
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
# ## 2. The mixed models: type III tests
#
# `tested` says what a term's test holds fixed: the factors it is averaged over (equal weights, type III) and the
# covariates it is tested at. For the covariate models the uncentred fit (covariates as measured, the plain
# lmerTest reading) stands beside the centred one. `singular` marks a fit whose subject SD is estimated as 0: its
# rows then count as independent, so a between-subject effect such as MAS or FMA is tested as if there were four
# times as many subjects.

# %%
# NBVAL_CHECK_OUTPUT
models = fit_ch3_models(table, reading, ordinal_variants=True)
print("models that could not be fitted:", models.failed or "none")
if models.failed:
    _ = ctx.note("## Models these data cannot support\n" + "\n".join(f"- {name}: {why}" for name, why in models.failed.items()))
anova = anova_table(models)
ctx.save_table(anova, "table_ch3_anova", data_source=data_source,
               caption="Type III F tests (Satterthwaite df) of every chapter-3 mixed model, what each test holds "
                       "fixed, the uncentred reading of the covariate models, and singular fits")
print(anova[["num_df", "den_df", "F", "p", "sig", "singular"]].round({"den_df": 1, "F": 2, "p": 4}).to_string())
for line in singular_notes(models):
    print("warning:", line)
if singular_notes(models):
    ctx.note("## Singular fits (subject SD estimated as 0)\n\n" + "\n".join(f"- {line}" for line in singular_notes(models)))

# %% [markdown]
# ## 3. Table 1: means (SD) per group and target
#
# Mean and SD over subjects of each subject's score or mean measure per target. `group sig` is the significance of
# the main effect of group in the measure's group x target model (thesis codes: `***` < .001, `**` < .01, `*` < .05,
# `°` < .1). The thesis prints only the rows of the published table; trunk displacement (cm) is added, since 3.7
# reports it in the text. Shoulder final angles are in the thesis's form, 90 deg with the arm hanging (SE from the
# trunk's forward axis, SA from its lateral axis; see `environment_docs/arm_model_and_angles.md`).
#
# With the synthetic cohort, the final-angle and time cells are what the cohort's generator was calibrated to
# (`data_synth.calibrate`): their agreement is by construction, and the reproduction report lists them as
# "calibrated". The KLD rows, the significance codes and everything below are held out.

# %%
# NBVAL_CHECK_OUTPUT
t1 = table_1(table, models)
ctx.save_table(t1, "table_1", data_source=data_source, calibrated=calibrated_cells("table_1", ctx.data_dir),
               caption="Mean estimates per target and group: mean (SD) over subjects")
shown = pd.DataFrame({TARGET_NAMES[t]: t1[f"{TARGET_NAMES[t]} mean"].map("{:.2f}".format) + " ("
                      + t1[f"{TARGET_NAMES[t]} SD"].map("{:.2f}".format) + ")" for t in TARGETS})
shown["group effect"] = t1["group sig"]
print(shown.to_string())

# %% [markdown]
# ## 4. KLD and the clinical scores (Figure 9, section 3.7.1)
#
# MAS and FMA are properties of a subject, not of a target, so Figure 9 shows one point per subject (its EE KLD
# averaged over the targets): a box of the thesis's Figure 9A over four rows per subject would count the one
# subject at grade 0 four times.

# %%
fig = plot_mas_fma(table)
ctx.save_figure(fig, "figure_9", caption="Biceps MAS (A) and FMA score (B) versus elbow extension KLD, one point "
                "per stroke subject (EE KLD averaged over the targets)")
plt.show()

# %% [markdown]
# The covariate models, centred (the thesis's reading) beside the uncentred lmerTest reading. With MAS as a factor
# "target" is averaged over the MAS grades; in the FMA models it is tested at the mean FMA when centred, at FMA = 0
# when not.

# %%
# NBVAL_CHECK_OUTPUT
for name in ("mas_EE", "fma_EE", "fma_SA", "fma_SE"):
    if name in models.fits:
        rows = anova[anova.index.str.startswith(name + " |")]
        print(f"{name}: {models.formulas[name]}")
        print(rows[["num_df", "den_df", "F", "p", "tested", "F uncentred", "p uncentred", "tested uncentred"]]
              .round({"den_df": 2, "F": 3, "p": 4, "F uncentred": 3, "p uncentred": 4}).to_string())

# %% [markdown]
# ### Ordinal logistic regression of Biceps MAS
#
# Proportional odds, `logit P(MAS <= j) = theta_j - x'beta`. The thesis's model has one row per stroke subject and
# target, although MAS is the same for a subject's four targets, so its standard errors count each subject four
# times. Beside it: the same fit with standard errors robust to the clustering by subject, a model with one row per
# subject (measures averaged over the targets) and a random-intercept model (as R's `ordinal::clmm`). Every fit is
# checked for separation (a direction along which the likelihood keeps rising) and near-separation (slopes steeper
# than 5 logits per SD); `trusted` is False when a check fails or the random intercept is not estimable.

# %%
# NBVAL_CHECK_OUTPUT
ordinal = ordinal_table(models)
if len(ordinal):
    ctx.save_table(ordinal, "table_ordinal_mas", data_source=data_source,
                   caption="Ordinal logistic regression of Biceps MAS on EE final angle (deg), time (s) and EE KLD, "
                           "in four variants, with separation checks")
    trusted = ordinal[ordinal["trusted"]]
    print(trusted[["n_obs", "n_clusters", "estimate", "se", "p", "sig"]].round(4).to_string())
    issues = ordinal.groupby(ordinal.index.str.split(" | ", regex=False).str[0], sort=False)["issue"].first()
    for variant, issue in issues[issues != ""].items():
        print(f"{variant}: not to be trusted ({issue}); see tables/table_ordinal_mas for the reason")
for key, reason in models.failed.items():
    if key.startswith("ordinal_mas"):
        print(f"{key} not fitted: {reason}")

# %% [markdown]
# ## 5. Movement per target (Figure 10, section 3.7.2) and the appendix tables
#
# The intervals of Figure 10 and the comparisons of targets within a group (Tables A5.1, A6.1, A6.2) come from each
# group's own model; Table A5.2 compares the groups, so it needs the group x target model.

# %%
fig = plot_measures(models)
ctx.save_figure(fig, "figure_10", caption=figure_10_caption(models))
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
a51, a52 = table_a5_1(models), table_a5_2(models)
ctx.save_table(a51, "table_a5_1", data_source=data_source,
               caption="KLD and final angle estimates of the stroke group at the centre targets, NC vs FC (Holm), "
                       "stroke-only models")
ctx.save_table(a52, "table_a5_2", data_source=data_source,
               caption="Elbow extension FA and time, controls minus subjects with stroke at the centre targets (Holm)")
print(a51.round(3).to_string())
print(a52.round(2).to_string())

# %%
# NBVAL_CHECK_OUTPUT
a61, a62 = table_a6_1(models), table_a6_2(models)
ctx.save_table(a61, "table_a6_1", data_source=data_source,
               caption="Stroke-group KLD estimates at the far targets: FCL and FIL vs FC, FCL - FIL (Holm), "
                       "stroke-only models")
ctx.save_table(a62, "table_a6_2", data_source=data_source,
               caption="Final angle and time estimates at the far targets per group: FCL and FIL vs FC (Holm), "
                       "each group's own model")
print(a61.round(2).to_string())
print(a62.round(2).to_string())

# %% [markdown]
# ## 6. The thesis's findings, checked on these data
#
# Each finding of section 3.7 (and appendices A5-A6) beside the numbers computed here under the thesis's reading.
# On the synthetic cohort only the directions and the significance can be compared: the thesis's numbers come from
# its real recordings. `flags` says what a verdict rests on (`singular`: a fit with subject SD 0; `separation`: an
# ordinal fit that is (near-)separated; `not estimable`).

# %%
# NBVAL_CHECK_OUTPUT
found = findings(table, models)
ctx.save_table(found, "table_ch3_findings", data_source=data_source,
               caption="Findings of thesis 3.7 and whether the regenerated data show them (thesis reading)")
ctx.note("## Findings of thesis 3.7 on these data (thesis reading)\n" + found.to_markdown())
print(found[["shown", "flags", "regenerated"]].to_string())

# %% [markdown]
# ## 7. Which findings depend on which analysis choice
#
# Every finding again, under each alternative to the thesis's reading, one choice changed at a time: MAS scored
# as a number (1+ = 1.5) instead of a factor; covariates as measured instead of centred (and both together, the
# plain lmerTest reading of MAS scores); the pooled group x target models for comparisons within a group;
# Kenward-Roger instead of Satterthwaite df; every model without the excluded subject; and three variants of the
# ordinal model. In the table `yes` / `no` says whether the data show the finding, `=` that the choice leaves its
# verdict and numbers as under the thesis's reading (the choice does not enter its models), `n/a` that it cannot be
# evaluated; `†` marks a verdict resting on a singular fit, `‡` an ordinal fit that is (near-)separated or not
# estimable. `changes under` lists the choices that turn a verdict, with the verdict they give.
#
# A finding that shows under the thesis's reading and changes under no choice is robust on these data; one that
# changes under a choice is only as good as the argument for the thesis's side of that choice, and the verdict on a
# `†` or `‡` row rests on fewer independent subjects, or on a less stable fit, than its p-value suggests. The lines
# below the table count, per choice, how many verdicts it turns. The full table, with the numbers behind every
# cell, is `tables/table_ch3_sensitivity`.

# %%
sensitivity = run_sensitivity(table, analysis_choices(exclude_subject))

# %%
# NBVAL_CHECK_OUTPUT
full = sensitivity.table()
ctx.save_table(full, "table_ch3_sensitivity", data_source=data_source,
               caption="Each finding of thesis 3.7 under each analysis choice (yes / no / = unchanged / n/a; "
                       "† singular fit, ‡ separated or not estimable ordinal fit)")
compact = sensitivity.table(compact=True).drop(columns=["thesis"])
survival = sensitivity.survival()
ctx.note("## Which findings of 3.7 depend on which analysis choice\n\n" + survival.to_markdown() + "\n\n"
         + compact.to_markdown() + "\n\n" + "\n".join(f"- {line}" for line in sensitivity.summary_lines()))
print(survival[["thesis reading", "changes under"]].to_string())
print()
for line in sensitivity.summary_lines():
    print(line)
