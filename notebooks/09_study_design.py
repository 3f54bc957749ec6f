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
# # 09 - Planning the next study: power and sample size by simulation (thesis 3.6-3.7, 4.3.5)
#
# The thesis ends where a lab's next question begins: how many subjects would a follow-up study need? Section
# 3.7.1 itself warns that "only two subjects with a Biceps MAS value of 2 ... and only 1 subject with a Biceps MAS
# value of 0" carry the MAS findings. This notebook answers the questions a lab would ask, with the kit's own
# models:
#
# 1. How many subjects per group detect the **group difference in EE KLD** of the size the thesis reports
#    (`kld_EE ~ group * target`, thesis 3.6), at 80 % power and $\alpha = 0.05$?
# 2. How many subjects with stroke detect a **Biceps MAS effect on EE KLD** of the size the thesis could report?
# 3. Does the test **hold its level**: at effect 0, do Satterthwaite and Kenward-Roger reject 5 % of the time, also
#    in small designs?
# 4. For chapter 4: how many **runs per goal** detect the Static/Dynamic difference if the runs were independent
#    rather than paired (thesis 4.3.5)?
#
# Power is computed by simulation in two stages. **Stage 2** (sections 3-5) simulates at the model level: studies of
# any size drawn from a fitted mixed model (its target means and variance components, the effect scaled), each one
# analysed by `fit_lmm` exactly as notebook 05 analyses the real data. It is cheap, so it covers the whole grid of
# sample sizes. **Stage 1** (section 6) is the honest check of stage 2: synthetic subjects with a planted effect,
# written as G4 recordings by the cohort generator and taken through the real batch, ST-GMMs, nearest-neighbour KLD
# and mixed model, at a few sample sizes. Where both exist they are compared.

# %% [markdown]
# **After this notebook you can** estimate the power of any test by simulation and give it its Monte Carlo standard
# error; choose the number of replicates for a wanted precision; check that a test holds its level; turn a fitted
# pilot model into a simulated study; read a power curve and state a sample size with its uncertainty; and say
# when a model-level simulation can be trusted, by checking it against the full pipeline.
#
# **Prerequisites**: notebook 05 (the random-intercept model, type III F tests, Satterthwaite and Kenward-Roger df)
# and notebook 04 for what a KLD score is; notebook 08 for the two-way ANOVA of chapter 4. A first course in
# statistics: the t test, its noncentral distribution under the alternative, the binomial distribution.
#
# **The path through it**: section 1 works out a power simulation in a few numpy lines and checks it against the
# exact power and against the library; section 2 builds the full-pipeline pool of synthetic subjects that stage 1
# needs and the pilot models; section 3 is question 1 and the level check (Exercise 1: the Monte Carlo standard
# error); section 4 question 2 (Exercise 2: the balanced design as a t test on subject means); section 5 compares
# stage 1 with stage 2; section 6 is chapter 4's question; section 7 collects `table_power` and the report paragraph.
#
# **Which run the stored outputs show**: the committed notebook was executed in quick mode (10 to 30 replicates per
# cell, 4 sample sizes, effects 0 and the thesis's, a pool of 5 subjects per arm), as the line under the setup cell
# says; the parameter cell shows the defaults of a full run. Quick-mode power estimates have standard errors of up
# to 0.16: they show that
# the machinery works, not the answers. The answers come from `stgmm reproduce --only 09` (full mode).

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # not read here: the pilot is the KLD table of notebook 04 in out_dir, or the stage-1 pool
n_jobs = -1  # joblib workers of the replicates and of the pipeline pool (-1: all cores)
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
alpha = 0.05  # level of every test
target_power = 0.8
pilot = "auto"  # the data the stage-2 models are fitted to: auto (full mode: notebook 04's scores if present), chapter 3 or pool
n_grid = (4, 8, 12, 16, 24, 32, 48)  # subjects per group of the stage-2 studies
effect_fractions = (0.0, 0.5, 1.0)  # multiples of the thesis's standardised EE KLD group difference
n_reps_null = 200  # replicates per cell at effect 0 (the level check)
n_reps = 100  # replicates per cell at the other effects
mas_n_grid = (8, 12, 16, 24, 32, 48)  # subjects with stroke in the MAS study
runs_grid = (2, 3, 5, 10, 20)  # runs per algorithm and goal in the chapter-4 study
stage1_arm_size = 80  # subjects with stroke per arm of the full-pipeline pool
stage1_reference = 8  # control subjects, the reference every stroke KLD is taken against
stage1_n = (3, 4)  # subjects per arm of the stage-1 replicates
stage1_effect = 1.0  # planted effect: share of the stroke-control gap of the generator means closed
stage1_trials_per_target = 3  # trials written per target, one set
stage1_k_max = 6  # K of the stage-1 ST-GMMs runs from 2 to this
stage1_reading = None  # how the pool's segments become model points: a name in stgmm_lib.stroke.READINGS (None: the default)
stage1_batch_options = {}  # further options of process_dataset; empty: its defaults
comparison_reps = 100  # stage-2 replicates per cell at the stage-1 sample sizes
check_reps = 400  # replicates of the library checks of section 1 and Exercise 2

# %%
import functools
import math
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.stats import (
    LmmDesign,
    SingularFitWarning,
    TwoSampleDesign,
    analyse_lmm,
    compare_power,
    critical_slope,
    fit_lmm,
    level_check,
    lmm_design,
    mas_to_numeric,
    mc_se,
    monotone_check,
    paired_t_power,
    plot_power_curves,
    replicate_power,
    reps_for_se,
    simulate_power,
    smallest_analytic_n,
    smallest_n,
    standardized_difference,
    two_sample_power,
)

ctx = setup_notebook("09_study_design", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
warnings.simplefilter("ignore", SingularFitWarning)  # small designs often fit a subject SD of 0: counted below
if ctx.quick:  # a fast pass: fewer replicates, sizes and subjects (the power estimates are rough)
    n_grid, mas_n_grid, runs_grid, effect_fractions = (4, 8, 12, 16), (6, 8, 12, 16), (2, 5, 10, 20), (0.0, 1.0)
    n_reps_null, n_reps, comparison_reps, check_reps = 30, 10, 10, 60
    stage1_arm_size, stage1_reference, stage1_n, stage1_trials_per_target, stage1_k_max = 5, 2, (3, 5), 3, 4
cache_dir = ctx.out_dir / "cache" / "power"
grid = dict(seed=ctx.seed, alpha=alpha, n_jobs=n_jobs, cache_dir=cache_dir)
serial = {**grid, "n_jobs": 1}  # t tests and ANOVAs take microseconds: workers would cost more than they save
pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 20)

# %% [markdown]
# ## 1. A power simulation, written out
#
# The **power** $\pi$ of a test at a design (sample size $n$, effect $\Delta$) is the probability that it rejects.
# Simulate the study $R$ times, analyse every replicate as the real study would be analysed, and count the
# rejections $X$. Each replicate rejects or not, independently, so $X$ is binomial and
#
# $$\hat\pi = \frac{X}{R},\qquad X \sim \mathrm{Bin}(R, \pi),\qquad
#   \mathrm{SE}(\hat\pi) = \sqrt{\frac{\pi(1-\pi)}{R}} \approx \sqrt{\frac{\hat\pi(1-\hat\pi)}{R}}.$$
#
# This Monte Carlo standard error is the simulation's own uncertainty, not the study's. It is largest at
# $\pi = 0.5$: $R = \pi(1-\pi)/\mathrm{SE}^2$ replicates give a wanted SE, so 2 500 for $\mathrm{SE} = 0.01$ and 100
# for 0.05. At $\hat\pi = 0$ or 1 the formula gives 0, which says nothing: then the rule of three bounds the rate by
# $3/R$.
#
# The simplest case has an exact answer to check against: the two-sided two-sample t test with $n$ observations per
# group, difference $\Delta$ and SD $\sigma$. Under the alternative its statistic follows a noncentral t
# distribution with $2n - 2$ df and noncentrality $\delta = \Delta / (\sigma\sqrt{2/n})$, so
#
# $$\pi = P\left(|T_{2n-2,\,\delta}| > t_{1-\alpha/2,\,2n-2}\right).$$
#
# Below, the simulation in numpy (all replicates at once), the exact power, and the library's `simulate_power` on
# the same design (one replicate at a time, analysed by the kit's one-way ANOVA, which for two groups is the t test).

# %%
def t_test_power_by_simulation(difference, sd, n, n_reps, rng, alpha=0.05):
    """Power of the two-sample t test by simulation: (estimate, Monte Carlo SE)."""
    first = rng.normal(0.0, sd, (n_reps, n))
    second = rng.normal(difference, sd, (n_reps, n))
    p_values = stats.ttest_ind(first, second, axis=1).pvalue
    power = np.mean(p_values < alpha)
    return power, np.sqrt(power * (1.0 - power) / n_reps)


teaching = TwoSampleDesign(baseline=0.0, sds=(1.0, 1.0))
library = simulate_power(teaching, [5, 10, 20], [0.8], n_reps=check_reps, progress=False, **serial).table.set_index(
    "n_per_group")
check = []
for n in (5, 10, 20):
    by_numpy, se_numpy = t_test_power_by_simulation(0.8, 1.0, n, 4000, np.random.default_rng([ctx.seed, n]), alpha)
    exact = two_sample_power(0.8, 1.0, n, alpha=alpha)
    check.append({"n": n, "exact": exact, "numpy": by_numpy, "numpy se": se_numpy,
                  "library": library.loc[n, "power"], "library se": library.loc[n, "se"]})
    assert abs(by_numpy - exact) <= 3 * se_numpy, f"n = {n}: the numpy simulation misses the exact power"
    assert abs(library.loc[n, "power"] - exact) <= 3 * library.loc[n, "se"], f"n = {n}: the library misses it"
    assert np.isclose(library.loc[n, "se"], mc_se(library.loc[n, "power"], check_reps))

# %%
# NBVAL_CHECK_OUTPUT
print(f"two-sample t test, difference 0.8 SD, alpha = {alpha}: exact power, the numpy simulation (4000 replicates) "
      f"and the library ({check_reps})")
print(pd.DataFrame(check).round(4).to_string(index=False))
print(f"replicates for SE 0.01 at power 0.5: {reps_for_se(0.01)}; at the level 0.05: {reps_for_se(0.01, 0.05)}")

# %% [markdown]
# Both simulations land within three of their SEs of the exact power; the numpy one, with more replicates (4000
# against `check_reps`), has the smaller SE, by the square root of the ratio ($\sqrt{10}$ in a full run).
#
# Two more checks every power table gets:
#
# * **Level.** At effect 0 the rejection rate is the test's actual level. A valid test at $\alpha$ has
#   $|\hat\alpha - \alpha| \le 3\sqrt{\alpha(1-\alpha)/R}$ (the SE of a rate at exactly $\alpha$, so a rate of 0
#   is judged too); at $R = 200$ the band is $0.05 \pm 0.046$.
# * **Monotonicity.** For $n_1 < n_2$, power must not fall beyond its noise:
#   $\hat\pi(n_1) - \hat\pi(n_2) \le 2\sqrt{\bar\pi(1-\bar\pi)(1/R_1 + 1/R_2)}$, with $\bar\pi$ the two
#   rates pooled (about $2\sqrt{\mathrm{SE}_1^2 + \mathrm{SE}_2^2}$, and not 0 when both are 0 or 1).
#
# The mixed models of chapter 3 have no such closed form in general (unbalanced cells, a subject variance estimated
# at 0, Satterthwaite or Kenward-Roger df), which is why they are simulated. One special case does: a balanced
# design (every subject at every target) tests a between-subject effect exactly like a t test on the subjects' means,
# whose variance is $\operatorname{Var}(\bar y_i) = \sigma_b^2 + \sigma^2 / T$ for $T$ targets (Exercise 2).

# %% [markdown]
# ## 2. The full-pipeline pool and the pilot models
#
# **The pool (stage 1's data).** One synthetic cohort of `seed`, large enough for three arms of subjects with
# stroke and a reference group of controls:
#
# | arm | generator parameters | role |
# |---|---|---|
# | `reference` | as shipped (the controls) | every stroke score is the KLD to its nearest reference control |
# | `calibrated A`, `calibrated B` | as shipped (`data_synth/cohort_parameters.csv`) | two independent arms with no difference: the null |
# | `planted` | `planted_effect(parameters, stage1_effect)` | the stroke group's group x target means moved `stage1_effect` of the way to the controls' |
#
# Why plant the effect in the generator, not in the scores: an effect added to the KLD would be exactly the
# normal-model effect of stage 2 and test nothing. Planted in the movements, it reaches the scores only through the
# recordings, the batch, the fits and the nearest-neighbour minimum, and how large it comes out there, and how noisy,
# is what stage 1 measures.
#
# `data_synth.effects.planted_effect` moves only the generator's means (planned elbow extension, movement time,
# elbow swivel, trunk rotation and displacement); the subject SDs, the trial-to-trial variation, the clinical
# effects and the spastic catch stay the generator's. With `stage1_effect = 1` the planted arm has the controls'
# means: an intervention that normalises what a subject with stroke aims at, but not how variable or how spastic
# the movement is.
#
# Every subject is written as G4 recordings (with tracker errors, dropped samples, exclusions and file-name errors),
# read by the real batch (`process_dataset`), modelled by `run_kld_analysis` and scored. Writing and processing one
# trial costs about 0.07 s of CPU, a fit of K = 2..30 to 20 trials about 2 s; the full protocol (80 trials, 12
# models) costs about half a minute per subject. Stage 1 needs hundreds of subjects, so it is made cheap, and every
# choice is a parameter:
#
# * **one joint, EE**, the joint of questions 1 and 2; all four targets, so that the model is the thesis's
#   `kld ~ group * target`;
# * **`stage1_trials_per_target` trials per target, one set** (the protocol has 10 per target in each of two sets):
#   the writer and the batch cost grows with the trials, and fewer trials make noisier scores, which stage 1 then
#   carries honestly;
# * **K = 2..`stage1_k_max`** instead of 2..30: with a few trials BIC chooses a small K anyway;
# * **no Monte Carlo scores and no split-half floor** (`mc_samples = 0`);
# * **the same reference controls for every replicate**: a stroke subject's score depends only on its own trials,
#   the reference and the reading's scale, so the pool is scored once and replicates are disjoint subsets of it
#   (`replicate_power`). The replicates are independent given the reference, and their power is conditional on it.
#   (The default reading scales eq. 3.3 over the cohort: here one min and max per joint and target over the whole
#   pool, the same fixed scale for every replicate.)
#
# The reading (time axis, scaling, resampling, notebook 04) is the pipeline's default unless `stage1_reading` names
# another, with K = 2..`stage1_k_max`; the batch's options are its defaults unless `stage1_batch_options` says
# otherwise. So stage 1 follows the pipeline when it changes.

# %%
from data_synth.cohort import load_subject_table
from data_synth.effects import planted_effect
from data_synth.movements import GeneratorParameters
from stgmm_lib.stroke import get_reading, prepare_points, run_kld_analysis
from stgmm_lib.workflow import REFERENCE_ARM, pipeline_pool

NULL_ARMS, EFFECT_ARMS = ("calibrated A", "calibrated B"), ("calibrated A", "planted")
shipped = GeneratorParameters.load()
pool = pipeline_pool(cache_dir, arms={"calibrated A": None, "calibrated B": None,
                                      "planted": planted_effect(shipped, stage1_effect)},
                     n_per_arm=stage1_arm_size, n_reference=stage1_reference, seed=ctx.seed,
                     trials_per_target=stage1_trials_per_target, batch_options=stage1_batch_options, n_jobs=n_jobs)
pool_reading = get_reading(stage1_reading).replace(k_range=tuple(range(2, stage1_k_max + 1)))
pool_run = run_kld_analysis(prepare_points(pool.segments, pool_reading), reading=pool_reading, joints=["EE"],
                            mc_samples=0, random_state=ctx.seed, n_jobs=n_jobs,
                            cache_dir=ctx.out_dir / "cache" / "power_models")
pool_scores = (pool_run.scores[["subject", "group", "target", "kld"]]
               .merge(pool.subjects[["subject", "arm"]], on="subject"))
pool_scores["log_kld"] = np.log1p(pool_scores["kld"])

# %%
# NBVAL_CHECK_OUTPUT
cells = pool_scores.groupby("arm").agg(subjects=("subject", "nunique"), rows=("kld", "size"),
                                       median_kld=("kld", "median"), mean_kld=("kld", "mean"), sd_kld=("kld", "std"))
cells.insert(2, "missing cells", 1 - cells["rows"] / (4 * cells["subjects"]))
print(f"{pool.n_written} trials written, {pool.n_analysed} analysed by the batch; {len(pool_run.models.models)} "
      f"ST-GMMs (EE, K = 2..{stage1_k_max})")
print(cells.round(2).to_string())
stroke_cells = pool_scores[pool_scores["arm"] != REFERENCE_ARM]
missing_share = float(1 - len(stroke_cells) / (4 * stroke_cells["subject"].nunique()))

# %% [markdown]
# A subject x target cell is missing when fewer than two of its trials survived the batch (the synthetic cohort
# discards 28 % of the stroke trials, as thesis 3.7 reports), so the stage-1 models are unbalanced, as real ones are.
# The KLD of the subjects with stroke is skewed: a few scores lie far above the median, and the SD is of the order
# of the mean. The mixed model assumes normal errors; stage 1 keeps the skew, stage 2 does not.
#
# **The pilot models (stage 2's source).** With `pilot = "auto"` a full run fits the stage-2 models to the EE KLD
# scores of notebook 04 (`out_dir/data/ch3_kld_scores.csv`, the whole cohort with the thesis's settings) when that
# file exists, and to the pool (the reference controls and arm `calibrated A`) when it does not, as in a run of this
# notebook alone. A quick run always plans from the pool: notebook 04's quick scores come from a reduced sweep and
# are no pilot, and the quick run then shows the same numbers whatever ran before it. `pilot = "chapter 3"` insists
# on notebook 04's scores (an error names the missing file) and `pilot = "pool"` always plans from the pool.

# %%
scores_file = ctx.data_out / "ch3_kld_scores.csv"
if pilot not in ("auto", "chapter 3", "pool"):
    raise ValueError(f"pilot must be 'auto', 'chapter 3' or 'pool', got {pilot!r}")
if pilot == "chapter 3" and not scores_file.is_file():
    raise FileNotFoundError(f"{scores_file} not found: pilot = 'chapter 3' reads the KLD scores of notebook 04; run "
                            "notebook 04 with the same out_dir first, or use pilot = 'auto'")
use_chapter3 = pilot == "chapter 3" or (pilot == "auto" and not ctx.quick and scores_file.is_file())
if use_chapter3:
    pilot_scores = pd.read_csv(scores_file).query("joint == 'EE'")[["subject", "group", "target", "kld"]]
    pilot_label = f"the EE KLD scores of notebook 04 ({scores_file.name})"
else:
    pilot_scores = pool_scores[pool_scores["arm"].isin([REFERENCE_ARM, "calibrated A"])]
    pilot_label = "the stage-1 pool (reference controls and arm calibrated A)"
pilot_fit = fit_lmm(pilot_scores, "kld ~ group * target", "subject")
pilot_stroke = fit_lmm(pilot_scores[pilot_scores["group"] == "stroke"], "kld ~ target", "subject")
pilot_missing = float(1 - len(pilot_scores) / (4 * pilot_scores["subject"].nunique()))

# %% [markdown]
# **The thesis's effect size.** The thesis reports an estimated EE KLD difference of 21.61 between the groups
# (3.7) and, in Table 1, the mean and SD of the EE KLD per group and target on 16 subjects with stroke and 13
# controls. In units of the pooled SD of one subject x target observation,
#
# $$d = \frac{\bar\mu_\text{stroke} - \bar\mu_\text{control}}{s_\text{pooled}},\qquad
#   s^2_\text{pooled} = \frac{(n_s - 1)\,\overline{s^2_\text{stroke}} + (n_c - 1)\,\overline{s^2_\text{control}}}{n_s + n_c - 2},$$
#
# with the means and variances averaged over the four targets. The synthetic cohort's KLD lies on another scale
# than the thesis's recordings (notebook 04), so a difference in nats would not transfer; a standardised one does,
# together with the pilot's share of subject variance (its ICC, $\sigma_b^2 / (\sigma_b^2 + \sigma^2)$), which
# decides how much the four targets of a subject help. Question 1's studies are simulated from the pilot's target
# means and variance components, with a group difference of $d$ times the pilot's total SD at every target.

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.thesis import load_reference

printed = load_reference().query("table_id == 'table_1'").set_index(["row", "column"])["value"]
names = ("Near center", "Far center", "Far contralateral", "Far ipsilateral")
cell = {(g, s): [float(printed[(f"{g} | EE KLD", f"{t} {s}")]) for t in names]
        for g in ("Stroke", "Control") for s in ("mean", "SD")}
thesis_counts = load_subject_table()["group"].value_counts()
d_thesis = standardized_difference(cell[("Control", "mean")], cell[("Control", "SD")], int(thesis_counts["control"]),
                                   cell[("Stroke", "mean")], cell[("Stroke", "SD")], int(thesis_counts["stroke"]))
difference = np.mean(cell[("Stroke", "mean")]) - np.mean(cell[("Control", "mean")])
print(f"thesis Table 1, EE KLD: difference of the target-averaged means {difference:.2f} (3.7 prints the model "
      f"estimate 21.61); pooled SD {difference / d_thesis:.2f}; standardised difference d = {d_thesis:.3f}")
q1_design = lmm_design(pilot_fit, missing=pilot_missing)
q1_design = q1_design.with_effect(q1_design.sigma_total)  # effect 1 = one total SD at every target
pilot_d = np.mean(lmm_design(pilot_fit).profile) / q1_design.sigma_total
print(f"pilot: {pilot_label}; {pilot_fit.n_groups} subjects, {pilot_fit.n_obs} rows ({pilot_missing:.1%} of the "
      f"subject x target cells missing)")
print(f"  subject SD {q1_design.sigma_subject:.2f}, residual SD {q1_design.sigma_residual:.2f} nats, "
      f"ICC {q1_design.icc:.3f}; its own group difference is d = {pilot_d:.2f}")

# %% [markdown]
# The pilot's own group difference (printed above) is the synthetic cohort's, whose stroke KLD lies 3 to 16 times
# above the thesis's in a full run of notebook 04: planning with it would promise the thesis's follow-up a power it
# may not have. The thesis's own standardised size is the basis for planning; the pilot contributes the shape of the
# data (target means, ICC, missing cells).

# %% [markdown]
# ## 3. Question 1: the group difference in EE KLD, and the level of the test
#
# Stage 2 for question 1: studies of `n` subjects per group, four targets each, the pilot's target means, subject
# and residual SDs and its share of missing cells, and a group difference of $0$, $d/2$ and $d$ (the thesis's size;
# `effect_fractions`). Every replicate is analysed by `fit_lmm(rows, "y ~ group * target", "subject")` and its type
# III F test of group, once with Satterthwaite and once with Kenward-Roger df. The REML search of each fit starts at
# the true variance ratio (`fit_lmm(..., start=...)`), which finds the same optimum without statsmodels' start.

# %%
q1_effects = [round(f * d_thesis, 6) for f in effect_fractions]
q1_reps = {e: (n_reps_null if e == 0 else n_reps) for e in q1_effects}
q1 = simulate_power(q1_design, n_grid, q1_effects, n_reps=q1_reps, desc="question 1", **grid)
q1_labels = {e: ("effect 0" if e == 0 else f"d = {e:.2f} ({f:g} x the thesis's)")
             for e, f in zip(q1_effects, effect_fractions, strict=True)}

# %%
# NBVAL_CHECK_OUTPUT
shown = q1.table.pivot_table(index="n_per_group", columns=["effect", "ddf"], values="power")
print("power of the test of group (rows: subjects per group; columns: effect d, df method)")
print(shown.round(3).to_string())
print(f"Monte Carlo SE: at most {q1.table['se'].max():.3f}; fits with subject SD 0: "
      f"{q1.table['singular'].min():.0%} to {q1.table['singular'].max():.0%} of the replicates of a cell; "
      f"failed analyses: {int(q1.table['n_failed'].sum())}")

# %% [markdown]
# How to read the table. Each entry is a rejection rate over the replicates of its cell, so it carries the Monte
# Carlo SE of section 1: with 100 replicates an estimate near 0.8 has an SE of 0.04, so two neighbouring sizes
# whose estimates differ by less than about 0.1 are not told apart. A sample size read off the table is therefore the
# first size whose *estimate* reaches the target; the size at which the estimate minus two SEs reaches it is the
# cautious one. The share of singular fits says how often the REML estimate of the subject SD was 0: with a small
# ICC and few subjects that happens often, and it is where the two df methods part (below).

# %%
fig = plot_power_curves(q1.table, labels=q1_labels, target=target_power, alpha=alpha,
                        title="Group difference in EE KLD (kld ~ group * target), stage 2",
                        xlabel="subjects per group (four targets each)", ylabel="power of the test of group")
ctx.save_figure(fig, "figure_power", caption="Power of the test of group in EE KLD against subjects per group, "
                "stage 2 (simulated from the pilot mixed model), one curve per standardised effect and df method, "
                "bands of 2 Monte Carlo SEs")
plt.show()

# %% [markdown]
# **The level.** The effect-0 curve must lie on $\alpha$. The table lists each effect-0 cell with the band
# $\alpha \pm 3\sqrt{\alpha(1-\alpha)/R}$, the share of singular fits (subject SD estimated at 0) and the median
# denominator df of each method. In a balanced design the two methods give the same df, those of the classical
# split-plot ANOVA ($2n - 2$ for group); they part where cells are missing and where the fit is singular. Then
# Satterthwaite gives the df of the rows, as if every row were an independent subject, while Kenward-Roger keeps the
# subject stratum (notebook 05, section 8). Which of the two keeps $\alpha$ in the smallest designs is read off the
# rows below, and the note of the run says it in words.

# %%
# NBVAL_CHECK_OUTPUT
q1_level = level_check(q1.table, alpha=alpha)
print(q1_level[["n_per_group", "ddf", "power", "se", "lower", "upper", "holds", "verdict", "singular", "den_df"]]
      .round(4).to_string(index=False))
smallest_null = q1_level[q1_level["n_per_group"] == q1_level["n_per_group"].min()].set_index("ddf")
level_words = "; ".join(f"{ddf} {row['power']:.3f} ± {row['se']:.3f}, {row['verdict']} (median den_df "
                        f"{row['den_df']:.1f})" for ddf, row in smallest_null.iterrows())
print(f"smallest design, {int(smallest_null['n_per_group'].iloc[0])} per group, at effect 0: {level_words}")
print("power non-decreasing in n within 2 SE:", monotone_check(q1.table).empty)

# %% [markdown]
# Why a singular fit moves the df. When $\hat\sigma_b = 0$ the fitted covariance is $\hat\sigma^2 I$: the rows look
# independent, and lmerTest's Satterthwaite df (which the kit reproduces) become those of the rows, $N - p$, while
# the information about the group effect still comes from the $2n$ subjects. A test on too many df is too liberal
# when the true subject variance is not 0. Kenward-Roger works with the expected information of the variance
# components and keeps a subject stratum, so its df stay near $2n - 2$ and it errs, if at all, on the conservative
# side. With many subjects singular fits become rare and the two methods agree.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex09_mc_se_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): the Monte Carlo estimate and its standard error
#
# Write `mc_power(p_values, alpha)`: it takes the p-values of $R$ replicates (a sequence, some may be NaN: failed
# analyses, which do not count as replicates) and returns `(power, se)`: the share of p-values below `alpha` and
# $\sqrt{\hat\pi(1-\hat\pi)/R}$ over the $R$ replicates that have a p-value. The cell after yours compares it with
# the library on every cell of question 1 (`q1.replicates`, the p-values behind `q1.table`) and on a case by hand.

# %% nbgrader={"grade": false, "grade_id": "ex09_mc_se", "locked": false, "schema_version": 3, "solution": true, "task": false}
def mc_power(p_values, alpha):
    """Rejection rate and its Monte Carlo standard error over the replicates that have a p-value."""
    ### BEGIN SOLUTION
    p = np.asarray(p_values, dtype=float)
    p = p[~np.isnan(p)]
    power = float(np.mean(p < alpha))
    return power, math.sqrt(power * (1.0 - power) / len(p))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex09_mc_se_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    by_cell = q1.table.set_index(["effect", "n_per_group", "ddf"])
    for (effect, n, ddf), rows in q1.replicates.groupby(["effect", "n_per_group", "ddf"]):
        power, se = mc_power(rows["p"], alpha)
        assert np.isclose(power, by_cell.loc[(effect, n, ddf), "power"]), f"{effect}, {n}, {ddf}: power differs"
        assert np.isclose(se, by_cell.loc[(effect, n, ddf), "se"]), f"{effect}, {n}, {ddf}: SE differs from the library"
    assert mc_power([0.01, 0.2, np.nan, 0.04, 0.5], 0.05) == (0.5, 0.25), "by hand: 2 of 4 reject, sqrt(0.25 / 4)"
    print(f"mc_power matches the library on all {len(by_cell)} cells of question 1 and the case by hand")

# %% [markdown]
# **Try it.** Set `n_reps = 600` in the parameter cell and run the notebook down to here. The SEs of the power
# estimates at the non-zero effects fall by $\sqrt{6}$, and this section computes only the 500 new replicates of
# each cell: the blocks of the first 100 come from the cache (every replicate has its own seed).

# %% [markdown]
# ## 4. Question 2: a Biceps MAS effect on EE KLD
#
# Thesis 3.7.1 reports a significant Biceps MAS effect on the EE KLD ($P < 0.05$, 16 subjects with stroke) but no
# estimate of its size. The smallest effect it can have seen is the one whose t statistic sits at the critical value
# in its own design: a study of that size detects it about half of the time. Taking that as the "size the thesis
# reports" (MAS as a score, 1+ = 1.5, a slope per grade; the thesis's model had MAS as a factor, with Triceps MAS,
# target interactions and covariates), with the subject means' variance of section 1,
#
# $$\beta^* = t_{1-\alpha/2,\,n-2}\ \sqrt{\frac{\mathrm{ICC} + (1-\mathrm{ICC})/T}{\sum_i (x_i - \bar x)^2}}$$
#
# in SDs of one observation per MAS grade, with $x_i$ the Biceps MAS of the thesis's 16 subjects (Table A1.1) and
# the ICC of the pilot's stroke-only model `kld ~ target`. The simulated studies draw each subject's MAS from those
# 16 grades and are analysed by `y ~ x + target` (test of x, the MAS slope).

# %%
thesis_mas = mas_to_numeric(load_subject_table().query("group == 'stroke'")["mas_biceps"].astype(str).to_numpy())
stroke_means = pilot_stroke.emmeans("target").set_index("target")["estimate"]
mas_design = LmmDesign(targets=tuple(stroke_means.index), baseline=tuple(stroke_means.to_numpy()), profile=(1.0,) * 4,
                       sigma_subject=pilot_stroke.sigma_subject, sigma_residual=pilot_stroke.sigma_residual,
                       groups=None, covariate=tuple(thesis_mas),
                       missing=float(1 - pilot_stroke.n_obs / (4 * pilot_stroke.n_groups)))
mas_design = mas_design.with_effect(mas_design.sigma_total)  # effect 1 = one total SD per MAS grade
beta_star = critical_slope(thesis_mas, icc=mas_design.icc, n_targets=4, alpha=alpha)
mas = simulate_power(mas_design, mas_n_grid, [0.0, round(beta_star, 6)],
                     n_reps={0.0: n_reps_null, round(beta_star, 6): n_reps}, desc="question 2", **grid)

# %%
# NBVAL_CHECK_OUTPUT
print(f"Biceps MAS of the thesis's subjects with stroke: {', '.join(f'{v:g}' for v in sorted(thesis_mas))}")
print(f"pilot stroke-only model: subject SD {mas_design.sigma_subject:.2f}, residual SD "
      f"{mas_design.sigma_residual:.2f}, ICC {mas_design.icc:.3f}; critical slope beta* = {beta_star:.3f} SD per grade")
print(mas.table.pivot_table(index="n_per_group", columns=["effect", "ddf"], values="power").round(3).to_string())

# %%
fig = plot_power_curves(mas.table, labels={0.0: "effect 0", round(beta_star, 6): f"slope {beta_star:.2f} SD per grade"},
                        target=target_power, alpha=alpha, title="Biceps MAS slope of EE KLD (y ~ MAS + target), stage 2",
                        xlabel="subjects with stroke (four targets each)", ylabel="power of the test of the MAS slope")
ctx.save_figure(fig, "figure_power_mas", caption="Power of the test of a Biceps MAS slope of EE KLD against the "
                "number of subjects with stroke, stage 2, at the slope that reaches P = 0.05 in the thesis's design")
plt.show()

# %% [markdown]
# At the thesis's 16 subjects the power should come out near one half, by the construction of $\beta^*$ (not exactly:
# the simulated subjects draw their grades, and a draw with little spread in MAS carries less information). The
# sample size for 80 % is then about twice the thesis's, the usual fate of an effect that was just significant:
# $n_{80} / n_{50} \approx \left((z_{0.975} + z_{0.8}) / z_{0.975}\right)^2 = 2.04$ for a normal test.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex09_subject_means_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): a balanced random-intercept design is a t test on subject means
#
# Write `balanced_group_power(difference, sigma_subject, sigma_residual, n_targets, n, alpha)`: the exact power of
# the group test in a balanced design of `n` subjects per group, each measured at `n_targets` targets, a random
# intercept of SD `sigma_subject` and a residual SD `sigma_residual`. Use section 1: the group test is the two-sample
# t test of the subject means, which have variance $\sigma_b^2 + \sigma^2/T$, on $2n - 2$ df (write out the
# noncentral t; `two_sample_power` is what the check compares with). The cell after yours checks it against
# `two_sample_power`, against `fit_lmm`'s simulated power of a balanced version of question 1's design, and against
# the level at difference 0.

# %% nbgrader={"grade": false, "grade_id": "ex09_subject_means", "locked": false, "schema_version": 3, "solution": true, "task": false}
def balanced_group_power(difference, sigma_subject, sigma_residual, n_targets, n, alpha):
    """Exact power of the group test of a balanced random-intercept design (t test on the subject means)."""
    ### BEGIN SOLUTION
    sd_mean = math.sqrt(sigma_subject**2 + sigma_residual**2 / n_targets)
    df = 2 * n - 2
    ncp = difference / (sd_mean * math.sqrt(2.0 / n))
    crit = stats.t.ppf(1.0 - alpha / 2.0, df)
    return float(stats.nct.sf(crit, df, ncp) + stats.nct.cdf(-crit, df, ncp))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex09_subject_means_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    balanced = LmmDesign(targets=q1_design.targets, baseline=q1_design.baseline, profile=q1_design.profile,
                         sigma_subject=max(q1_design.sigma_subject, 0.5 * q1_design.sigma_residual),
                         sigma_residual=q1_design.sigma_residual)
    balanced = balanced.with_effect(balanced.sigma_total)  # effect 1 = one total SD of this design
    check_n, check_d = 8, 1.0
    exact = balanced_group_power(check_d * balanced.sigma_total, balanced.sigma_subject, balanced.sigma_residual, 4,
                                 check_n, alpha)
    sd_mean = math.sqrt(balanced.sigma_subject**2 + balanced.sigma_residual**2 / 4)
    assert np.isclose(exact, two_sample_power(check_d * balanced.sigma_total, sd_mean, check_n, alpha=alpha)), \
        "differs from two_sample_power on the subject means"
    assert np.isclose(balanced_group_power(0.0, 1.0, 1.0, 4, 10, alpha), alpha), "at difference 0 the power is alpha"
    simulated = simulate_power(balanced, [check_n], [check_d], n_reps=check_reps, progress=False, **grid).table
    se_exact = math.sqrt(exact * (1.0 - exact) / check_reps)  # SE of a rate at the exact power (not 0 if all reject)
    for _, row in simulated.iterrows():
        assert abs(row["power"] - exact) <= 3 * se_exact, f"{row['ddf']}: fit_lmm's simulated power differs"
    print(f"balanced_group_power {exact:.3f} matches two_sample_power and fit_lmm's simulated power "
          f"({', '.join(f'{r.ddf} {r.power:.3f} ± {r.se:.3f}' for r in simulated.itertuples())})")

# %% [markdown]
# ## 5. Stage 1 against stage 2
#
# Stage 1: the pool's arms split into disjoint cohorts of `stage1_n` subjects per arm, each cohort analysed by
# `fit_lmm(rows, "kld ~ arm * target", "subject")` and its F test of arm; `calibrated A` against `planted` is the
# planted effect, `calibrated A` against `calibrated B` the null. Stage 2 for the same comparison: a model fitted to
# the two arms of the pool (their target means per arm, subject and residual SDs, share of missing cells), simulated at
# the same sample sizes, at effect 1 (the pool's estimate of the planted effect) and 0. The thesis models raw KLD;
# the same comparison on $\log(1 + \mathrm{KLD})$ shows what a transformation that tames the skew does.

# %%
responses = {"raw KLD": "kld", "log(1 + KLD)": "log_kld"}
stage_rows, comparisons = [], []
for label, column in responses.items():
    analyse = functools.partial(analyse_lmm, formula=f"{column} ~ arm * target", term="arm")
    stage1 = pd.concat([replicate_power(pool_scores, analyse, stage1_n, arm="arm", arms=arms, effect=effect,
                                        methods=("satterthwaite", "kenward-roger"), seed=ctx.seed, alpha=alpha,
                                        n_jobs=n_jobs, progress=False).table
                        for arms, effect in ((NULL_ARMS, 0.0), (EFFECT_ARMS, 1.0))], ignore_index=True)
    both = pool_scores[pool_scores["arm"].isin(EFFECT_ARMS)]
    design = lmm_design(fit_lmm(both, f"{column} ~ arm * target", "subject"), factor="arm", levels=EFFECT_ARMS,
                        missing=missing_share)
    stage2 = simulate_power(design, stage1_n, [0.0, 1.0], n_reps=comparison_reps, desc=f"stage 2, {label}",
                            **grid).table
    for stage, table in (("pipeline", stage1), ("model", stage2)):
        stage_rows.append(table.assign(response=label, stage=stage))
    comparisons.append(compare_power(stage1, stage2, names=("pipeline", "model")).assign(response=label))
comparison = pd.concat(comparisons, ignore_index=True)
stages = pd.concat(stage_rows, ignore_index=True)

# %%
# NBVAL_CHECK_OUTPUT
print(comparison[["response", "effect", "n_per_group", "ddf", "power_pipeline", "se_pipeline", "n_reps_pipeline",
                  "power_model", "se_model", "z", "agree"]].round(3).to_string(index=False))
print(f"cells where the stages agree within 2 SEs of their difference: {int(comparison['agree'].sum())} of "
      f"{len(comparison)}")

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
for ax, label in zip(axes, responses, strict=True):
    shown = stages[(stages["response"] == label) & (stages["ddf"] == "satterthwaite")]
    for stage, points in (("model", False), ("pipeline", True)):
        plot_power_curves(shown[shown["stage"] == stage], ax=ax, points=points, target=None, alpha=alpha,
                          labels={0.0: f"{stage}, effect 0", 1.0: f"{stage}, planted effect"},
                          title=f"{label}: stage 1 (points) against stage 2 (lines)",
                          xlabel="subjects with stroke per arm", ylabel="power of the test of arm (Satterthwaite)")
ctx.save_figure(fig, "figure_power_stages", caption="Stage 1 (full-pipeline replicates, points with 2 SE bars) "
                "against stage 2 (simulated from the model fitted to the pool, lines with 2 SE bands), raw and log KLD")
plt.show()

# %% [markdown]
# How to read the comparison. `z` is the difference of the two estimates over the SE of that difference (the two
# rates pooled); $|z| \le 2$ counts as agreement. Agreement at a size is no proof that the model is right, only that
# these replicates cannot tell the two apart; with 20 to 40 pipeline replicates a difference in power of less than
# about 0.2 goes unseen.
#
# Where the two stages disagree beyond their SEs, the model-level simulation is missing something the pipeline
# has: the skewed, heavy-tailed KLD (a normal model with the same variance puts its mass elsewhere), scores that
# vary more in one arm than in the other (the model pools them), and cells that go missing more often in one arm.
# Small pools give stage 1 only a few replicates per size, so a disagreement has to be large to show. The stage-1
# rows enter `table_power` beside the stage-2 ones.
#
# **Try it.** The pipeline's reading is a parameter: set `stage1_reading = "previous"` (each subject's own adapted
# duration in seconds as the time axis, where the default reading normalises time) and run sections 2 and 5 again.
# The pool's recordings and batch come from the cache; only the ST-GMMs are refitted. The planted effect is largely
# a change in movement time (1.7-1.8 s to 0.6-0.7 s): compare the arms' median KLD and the power of stage 1 on the
# axis that keeps duration in.

# %% [markdown]
# ## 6. Chapter 4: runs per goal, independent rather than paired
#
# Thesis 4.3.5 ran every goal 10 times per algorithm and analysed the runs as independent (two-way ANOVA). Notebook
# 08 shows that Table B4.1's runs are paired: run $r$ of Static_AS is often three aborts plus run $r$ of Dynamic_AS.
# A new study with independent runs has to plan with the spread of the runs themselves, $\sigma_D^2 + \sigma_S^2$
# for the difference of two runs, where paired runs have the smaller spread of their differences,
# $\sigma_D^2 + \sigma_S^2 - 2\rho\,\sigma_D\sigma_S$. Both are simulated below with each goal's means, SDs and
# correlation from Table B4.1: independent runs tested by the one-way ANOVA of Appendix B8, paired runs by the
# paired t test.

# %%
from stgmm_lib.rl import pairing_summary
from stgmm_lib.thesis import load_thesis_rl_trials

b4_1 = load_thesis_rl_trials()
goals = pairing_summary(b4_1)[["sd Dynamic_AS", "sd Static_AS", "difference mean", "difference sd", "r"]]
goals["Dynamic mean"] = b4_1[b4_1["algorithm"] == "Dynamic_AS"].groupby("learning_goal")["trials"].mean()
goals["independent sd"] = np.hypot(goals["sd Dynamic_AS"], goals["sd Static_AS"])
runs = []
for goal, row in goals.iterrows():
    effect = round(float(row["difference mean"]), 6)
    for kind, correlation in (("independent", None), ("paired", float(row["r"]))):
        design = TwoSampleDesign(baseline=float(row["Dynamic mean"]), sds=(row["sd Dynamic_AS"], row["sd Static_AS"]),
                                 correlation=correlation)
        effects = [0.0, effect] if goal == "A2" else [effect]  # the level does not depend on a goal's means
        result = simulate_power(design, runs_grid, effects, n_reps={0.0: n_reps_null, effect: n_reps},
                                progress=False, **serial)
        runs.append(result.table.assign(goal=goal, runs=kind))
runs = pd.concat(runs, ignore_index=True)

# %%
# NBVAL_CHECK_OUTPUT
print(goals.round(2).to_string())
a2 = goals.loc["A2"]
n80 = {"independent": smallest_analytic_n(lambda n: two_sample_power(
           a2["difference mean"], a2["independent sd"] / math.sqrt(2), n, alpha=alpha), target_power),
       "paired": smallest_analytic_n(lambda n: paired_t_power(a2["difference mean"], a2["difference sd"], n,
                                                              alpha=alpha), target_power)}
shown = runs[runs["effect"] != 0].pivot_table(index="n_per_group", columns=["goal", "runs"], values="power")
print("power at the observed difference (rows: runs per algorithm):")
print(shown.round(3).to_string())
print(f"A2: a difference of {a2['difference mean']:.1f} trials needs {n80['independent']} independent runs per algorithm "
      f"for {target_power:.0%} power (t test with the pooled SD), {n80['paired']} pairs (paired t test)")
fewest = runs[(runs["effect"] != 0) & (runs["goal"] != "A2") & (runs["power"] >= target_power)]
fewest_runs = int(fewest.groupby(["goal", "runs"])["n_per_group"].min().max())

# %%
curves = runs[runs["effect"] != 0].assign(ddf=lambda t: t["runs"] + " runs")
fig = plot_power_curves(curves, labels={e: f"{g}: difference {e:.1f} trials" for g, e in
                                        curves.groupby("goal")["effect"].first().items()},
                        target=target_power, alpha=alpha,
                        title="Static_AS against Dynamic_AS at each goal's difference (Table B4.1)",
                        xlabel="runs per algorithm and goal", ylabel="power of the algorithm test")
ctx.save_figure(fig, "figure_power_runs", caption="Power of the Static_AS / Dynamic_AS comparison per goal against "
                "runs per algorithm: independent runs (one-way ANOVA, solid) and paired runs (paired t, dashed), "
                "Table B4.1's means, SDs and correlations")
plt.show()

# %% [markdown]
# At B1, B2, C1 and C2 the algorithms differ by about 6 000 trials with SDs of 90-150 trials, a standardised
# difference of 30 or more: two runs per algorithm (the fewest that give a variance) already detect it, paired or
# not, and pairing only shrinks an SE that is already tiny. At A2 they do not differ (0.6 trials, SDs of 2.5 and 4.7): no affordable number
# of runs detects a difference of that size, and pairing gains little there, because A2's runs are barely
# correlated. Chapter 4's runs per goal are decided by what else a study wants to estimate (the interaction, a
# goal's own variance), not by the algorithm effect.

# %% [markdown]
# ## 7. `table_power` and the answers
#
# All rows: question, stage (`model`: stage 2; `pipeline`: stage 1), response, effect (in the question's unit:
# standardised difference, MAS slope in SDs per grade, planted effect 0/1, difference in trials), subjects (or runs)
# per group, test (`ddf`), power and its Monte Carlo SE, replicates, failed analyses, share of singular fits and the
# median denominator df.

# %%
def rows_of(table, question, stage, response, unit):
    return table.assign(question=question, stage=stage, response=response, effect_unit=unit)


power_table = pd.concat([
    rows_of(q1.table, "group difference", "model", "raw KLD", "SD (standardised difference)"),
    rows_of(mas.table, "Biceps MAS slope", "model", "raw KLD", "SD per MAS grade"),
    *[rows_of(stages[(stages["response"] == r) & (stages["stage"] == s)].drop(columns=["response", "stage"]),
              "planted effect", s, r, "planted effect (0 or 1)") for r in responses for s in ("model", "pipeline")],
    *[rows_of(runs[(runs["goal"] == g) & (runs["runs"] == k)].drop(columns=["goal", "runs"]),
              f"chapter 4 {g} ({k} runs)", "model", "trials", "trials") for g in goals.index
      for k in ("independent", "paired")],
], ignore_index=True)
columns = ["question", "stage", "response", "effect", "effect_unit", "n_per_group", "ddf", "power", "se", "n_reps",
           "n_failed", "rejections", "singular", "den_df"]
power_table = power_table[columns]
power_table.index = [f"{r.question} | {r.stage} | {r.response} | effect {r.effect:g} | n {r.n_per_group} | {r.ddf}"
                     for r in power_table.itertuples()]
_ = ctx.save_table(power_table, "table_power", data_source="synthetic",
               caption="Power by simulation: rejection rate with its Monte Carlo SE per question, stage, effect, "
                       "sample size per group and test (stage 2 model-level, stage 1 full pipeline)")

# %%
# NBVAL_CHECK_OUTPUT
by = ["question", "stage", "response", "effect", "ddf"]
levels = level_check(power_table, alpha=alpha)
drops = monotone_check(power_table[power_table["effect"] != 0], by=by)
print(f"table_power: {len(power_table)} rows; effect-0 rows within alpha ± 3 SE: {int(levels['holds'].sum())} of "
      f"{len(levels)}; drops in power beyond 2 SE: {len(drops)}")
for row in levels[~levels["holds"]].itertuples():
    print(f"  outside the band: {row.question} | {row.stage} | {row.response} | n {row.n_per_group} | {row.ddf}: "
          f"{row.power:.3f} (band {row.lower:.3f}-{row.upper:.3f})")
found = smallest_n(power_table[power_table["effect"] != 0], target=target_power, by=by)
print(found[["question", "stage", "response", "effect", "ddf", "n_per_group", "power", "se", "largest_n",
             "power_at_largest"]].round(3).to_string(index=False))

# %%
def sample_size_line(question, effect, what, unit="per group", ddf="satterthwaite"):
    hit = found[(found["question"] == question) & (found["stage"] == "model") & (found["effect"] == effect)
                & (found["ddf"] == ddf)].iloc[0]
    if np.isnan(hit["n_per_group"]):
        return (f"- {what}: not reached within the grid (power {hit['power_at_largest']:.2f} at n = "
                f"{int(hit['largest_n'])} {unit})")
    return (f"- {what}: n = {int(hit['n_per_group'])} {unit} (power {hit['power']:.2f} ± {hit['se']:.2f}, "
            f"{ddf})")


disagree = "; ".join(f"{r.response}, effect {r.effect:g}, n {r.n_per_group}, {r.ddf}: pipeline {r.power_pipeline:.2f}, "
                     f"model {r.power_model:.2f}" for r in comparison[~comparison["agree"]].itertuples()) or "none"
note = "\n".join([
    f"## Study design (power by simulation, {'quick' if ctx.quick else 'full'} mode)",
    "",
    f"Stage 2 is simulated from {pilot_label}, ICC {q1_design.icc:.2f}, with {min(q1.table['n_reps'])}-"
    f"{max(q1.table['n_reps'])} replicates per cell. To detect at {target_power:.0%} power, alpha = {alpha}:",
    "",
    *[sample_size_line("group difference", e, f"the EE KLD group difference of d = {e:.2f} ({f:g} x the thesis's "
                       "Table 1 size)") for e, f in zip(q1_effects, effect_fractions, strict=True) if e != 0],
    sample_size_line("Biceps MAS slope", round(beta_star, 6), f"a Biceps MAS slope of {beta_star:.2f} SD per grade "
                     "(the smallest the thesis's 16 subjects report at P = 0.05)", unit="subjects with stroke"),
    f"- chapter 4: the Static_AS / Dynamic_AS difference of about 6 000 trials at B1, B2, C1, C2 needs "
    f"{fewest_runs} runs per algorithm and goal, independent or paired; A2's difference of "
    f"{a2['difference mean']:.1f} trials would need {n80['independent']} independent runs ({n80['paired']} pairs).",
    "",
    f"Level at effect 0, smallest design ({int(smallest_null['n_per_group'].iloc[0])} per group): {level_words}; "
    f"effect-0 rows of table_power within alpha ± 3 SE: {int(levels['holds'].sum())} of {len(levels)}. "
    f"Stage 1 (full pipeline, {stage1_arm_size} subjects per arm, {stage1_trials_per_target} trials per target, "
    f"K = 2..{stage1_k_max}) against stage 2 at n = {', '.join(map(str, stage1_n))} per arm: "
    f"{int(comparison['agree'].sum())} of {len(comparison)} cells agree within 2 SE; apart: {disagree}.",
    "",
    "Reproduce: `stgmm reproduce --only 09` (full) or `--quick`; tables/table_power.csv, figures/figure_power*.png.",
])
_ = ctx.note(note)
print(note)

# %% [markdown]
# **Planning a study of your own.** The steps of this notebook carry over to any response and model of the kit:
#
# 1. fit the model to a pilot (`fit_lmm`), and take its target means, variance components and missing cells
#    (`lmm_design`);
# 2. decide the effect to detect from outside the pilot (a published size, standardised as in section 2, or the
#    smallest difference that matters clinically); a pilot's own estimate is noisy and, if it was chosen because it
#    was significant, too large;
# 3. simulate the grid (`simulate_power`) with enough replicates for the precision wanted (section 1), with
#    `n_jobs` or a Dask cluster for large grids, and check the level and the monotonicity;
# 4. check the model-level simulation against the full pipeline where that is affordable (section 5), because the
#    pipeline's scores need not be normal;
# 5. report the sample size with the SE of its power, the replicates, the model and the effect it assumes.

# %% [markdown]
# **Try it.** Set `pilot = "pool"` after a full `stgmm reproduce` (which leaves notebook 04's scores in `out_dir`):
# question 1 is then planned from the pool's reduced pipeline instead of the whole cohort, and the ICC, and with it
# the sample sizes, follow the pilot. A lab with its own recordings runs notebooks 02-04 with `--data` and then this
# notebook with the same `--out`: its own KLD scores become the pilot.
