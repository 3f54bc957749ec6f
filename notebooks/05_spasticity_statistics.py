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
# # 05 - Mixed models, Table 1, Figures 9-10, Tables A5-A6 and the ordinal MAS model (thesis 3.6-3.7)
#
# All models are linear mixed models with a random intercept per subject, fitted by REML and tested with type III F
# tests, as R's `lmerTest` reports them (`stgmm_lib.stats.mixed` agrees with `lmerTest`, `pbkrtest` and `emmeans` to
# at least six significant digits, see `tests/test_mixed.py`). Denominator df: Satterthwaite, as thesis 3.6 says;
# Kenward-Roger (emmeans' default for such models) is one of the alternatives of section 8. Multiple comparisons:
# estimated marginal means with Holm-adjusted p-values. One row per subject and target: the nearest-neighbour KLD
# of notebook 04 and the subject's mean final angles, trunk displacement and movement time.
#
# Models (thesis 3.6): KLD ~ group x target for EE, SA, SE; final angles, trunk displacement and time ~ group x
# target; in the stroke group EE KLD ~ (Biceps MAS + Triceps MAS) x target + time + EE final angle, KLD ~ FMA x
# target with time and final angle as covariates, and KLD ~ target; an ordinal logistic regression of Biceps MAS on
# EE final angle, time and EE KLD.
#
# The thesis leaves some choices open. This notebook runs its most likely reading (`THESIS_ANALYSIS`):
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
# Section 8 then repeats every finding of 3.7 under each alternative, one choice changed at a time.

# %% [markdown]
# **After this notebook you can** write down the random-intercept model behind every chapter-3 test and read its
# type III table; say what a Satterthwaite denominator df is and compute one with a dozen lines of numpy; compute the
# classical split-plot F and the Holm adjustment by hand; and tell which of the thesis's findings rest on which
# analysis choice.
#
# **Prerequisites**: notebook 04 (what a nearest-neighbour KLD score is; its scores are this notebook's response),
# and a first course in regression (a design matrix, a t test, an F test). Section 2 introduces the mixed model
# itself. Its derivation of the Satterthwaite df uses two more tools of mathematical statistics: the delta method
# (the variance of a smooth function of estimates, from its gradient) and the covariance of maximum-likelihood
# (here REML) estimates as the inverse of the information matrix (Casella and Berger 2002, chapters 5 and 10). A
# reader without them can take that one paragraph on trust: the numbers are checked against the classical
# split-plot ANOVA right after it.
#
# **The path through it**: section 1 loads the scores and measures; section 2 works through a tiny balanced design
# where the Satterthwaite df can be checked against the classical ANOVA (the numpy version is checked against the
# library, Exercise 1 asks for the classical F); sections 3-7 fit the thesis's models and regenerate Table 1,
# Figures 9-10 and Tables A5-A6 (Exercise 2: the Holm adjustment behind the appendix tables); section 8 asks which
# findings survive other readings of the thesis.
#
# **Which run the stored outputs show**: the committed notebook was executed in quick mode (4 subjects per group,
# the scores of notebook 04's quick sweep), as the line under the setup cell says; the parameter cell shows the
# defaults of a full run (`quick = False`, the whole synthetic cohort of 13 controls and 16 subjects with stroke).
# Numbers in the text marked "full run" come from `stgmm reproduce --only 04 05`.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort of the kit
n_jobs = -1  # joblib workers, only used when the KLD scores of notebook 04 must be computed here
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
exclude_subject = "S05"  # the subject of the thesis's exclusion refit (its Subject 5); None skips the refit
trajectories = None  # a joint-angle table (CSV) of any tracker instead of data_dir: see environment_docs/data_format.md
reading = "cohort-scale"  # how segments become model points and scores: a name in stgmm_lib.stroke.READINGS
ddf = "satterthwaite"  # denominator df of the tests: satterthwaite (thesis 3.6) or kenward-roger

# %%
import matplotlib.pyplot as plt
import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.stroke import (
    TARGET_NAMES,
    TARGETS,
    THESIS_ANALYSIS,
    analysis_choices,
    anova_table,
    check_cohort,
    figure_10_caption,
    findings,
    fit_ch3_models,
    ordinal_table,
    plot_mas_fma,
    plot_measures,
    get_reading,
    load_scores,
    prepare_points,
    run_kld_analysis,
    run_sensitivity,
    save_scores,
    score_provenance,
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
analysis = THESIS_ANALYSIS.replace(refit_without=exclude_subject, ddf=ddf)
pd.set_option("display.width", 160)
pd.set_option("display.max_columns", 20)
pd.set_option("display.max_colwidth", 70)

# %% [markdown]
# **Try it.** Set `ddf = "kenward-roger"` in the parameter cell and run the notebook down to section 3.
# Where the design is complete and balanced, the group x target models keep their df (6 and 18 in quick mode, 27 and
# 81 in a full run: there the two methods agree); the covariate models' df move a little (in quick mode
# `fma_EE | fma`: 2.91 to 2.97); and the singular fit changes most: Satterthwaite gives it the df of the rows (5 for
# the FMA model of SE in quick mode), Kenward-Roger keeps a subject stratum of four subjects with stroke, and its df
# fall to 0.15 for `fma` and 0.27 for movement time (p 0.115 to 0.66; `fma:target` p 0.017 to 0.71). No finding of
# section 7 changes (section 8 counts the same in quick mode, Kenward-Roger changes 0 of 31 verdicts; a full run
# prints its own count there).

# %% [markdown]
# ## 1. Inputs
#
# The KLD scores come from `out_dir/data/ch3_kld_scores.csv` (notebook 04); when that file is missing they are
# computed here with the same settings (and the same model cache). The group comparisons need at least two subjects
# per group; models that these data cannot support (e.g. a clinical covariate with too few subjects with stroke) are
# listed below and in the notes, not fitted.

# %%
segments, measures, subjects = load_ch3_tables(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick,
                                               trajectories=trajectories)
chosen = get_reading(reading).for_mode(ctx.quick)
points = prepare_points(segments, chosen)
check_cohort(points, min_controls=2, min_stroke=2, purpose="the mixed models of notebook 05")
settings = sweep_settings(ctx.quick)
scores_file = ctx.data_out / "ch3_kld_scores.csv"
wanted = score_provenance(points, chosen, random_state=ctx.seed, mc_samples=settings["mc_samples"])
scores, why_not = load_scores(scores_file, wanted)
if scores is None:  # never the scores of another reading, dataset or seed: recompute through the shared cache
    print(f"computing the KLD scores of reading {chosen.name!r} here: {why_not.replace(str(ctx.out_dir), 'out_dir')}")
    run = run_kld_analysis(points, reading=chosen, random_state=ctx.seed, mc_samples=settings["mc_samples"],
                           n_jobs=n_jobs, cache_dir=ctx.out_dir / "cache" / "subject_models")
    scores = run.scores
    save_scores(run, scores_file)
table = subject_target_table(scores, measures, subjects)

# %%
# NBVAL_CHECK_OUTPUT
print("subject x target rows per group:", table["group"].value_counts().sort_index().to_dict())
print("KLD scores per joint:", scores["joint"].value_counts().sort_index().to_dict())

# %% [markdown]
# ## 2. What a Satterthwaite denominator df is
#
# ### The model
#
# Every chapter-3 model is a linear mixed model with a random intercept per subject. For subject $i$ and target $j$,
#
# $$y_{ij} = x_{ij}^\top\beta + b_i + \varepsilon_{ij},\qquad b_i \sim \mathcal N(0, \sigma_b^2),\quad
#   \varepsilon_{ij} \sim \mathcal N(0, \sigma^2),$$
#
# so that in matrix form $y = X\beta + Zb + \varepsilon$ with $\operatorname{Var}(y) = V = \sigma_b^2 ZZ^\top + \sigma^2 I$
# ($Z$ has one indicator column per subject). The thesis fits 13 + 16 = 29 subjects times 4 targets, 116 rows per
# group x target model. Given the variances, the fixed effects are the generalised least-squares estimate
# $\hat\beta = C X^\top V^{-1} y$ with $C = \operatorname{Var}(\hat\beta) = (X^\top V^{-1} X)^{-1}$; the variances
# themselves are estimated by REML.
#
# **Erratum (thesis 3.6): one word.** Section 3.6 calls these models "Generalized Linear Mixed Models (GLMM) with
# REML", while the thesis's own list of abbreviations expands GLMM as "General Linear Mixed Model". The list is
# right: a normal response with the identity link, fitted by REML and tested with Satterthwaite df, is a (general)
# *linear* mixed model (`lme4::lmer` with `lmerTest`); a *generalized* one (`glmer`) has another response
# distribution and a link function, and neither REML nor Satterthwaite's df apply to it. The kit fits them as such.
#
# ### The test and its denominator df
#
# A type III test of a term with contrast matrix $L$ ($q$ rows) uses
#
# $$F = \frac{\hat\beta^\top L^\top \left(L \hat C L^\top\right)^{-1} L\hat\beta}{q},$$
#
# and $q$ is the numerator df. For one contrast row $\ell$ it is the square of $t = \ell^\top\hat\beta /
# \sqrt{\ell^\top\hat C\ell}$. The denominator of $t$ is estimated, so $t$ is not normal: how heavy its tails are
# depends on how well $v = \ell^\top C \ell$ is known. Satterthwaite's answer: treat $\hat v$ as a scaled
# $\chi^2_\nu / \nu$ variable, whose variance is $2v^2/\nu$, and choose $\nu$ to match the variance of $\hat v$,
# obtained by the delta method from the variances $\theta = (\sigma_b^2, \sigma^2)$,
#
# $$\nu = \frac{2\,(\ell^\top \hat C \ell)^2}{g^\top A\, g},\qquad g_k = \frac{\partial\, \ell^\top C(\theta)\,\ell}{\partial\theta_k}
#   = \ell^\top C X^\top V^{-1}\frac{\partial V}{\partial\theta_k} V^{-1} X C\,\ell,$$
#
# with $A$ the asymptotic covariance of $\hat\theta$, the inverse of the observed information of the REML
# log-likelihood. In a balanced split-plot design the classical ANOVA gives the answer in closed form: a
# between-subject effect (group) is tested against the subjects-within-groups mean square, on $n - G$ df, and a
# within-subject effect (target, group x target) against the residual, on $(n - G)(T - 1)$ df. For the thesis's
# design that is $29 - 2 = 27$ and $27 \cdot 3 = 81$ df. Satterthwaite's $\nu$ reproduces them exactly in a
# balanced design and interpolates between them when rows are missing or covariates enter.
#
# A tiny balanced design to see it: 3 subjects per group, the 4 targets, one observation per subject and target, a
# subject effect of SD `subject_sd` and a residual SD of 1.

# %%
# NBVAL_CHECK_OUTPUT
import numpy as np

from stgmm_lib.stats import fit_lmm

subjects_per_group, subject_sd = 3, 2.0
tiny_rng = np.random.default_rng(ctx.seed)
tiny = pd.DataFrame([(f"{g[0].upper()}{i + 1}", g, t) for g in ("control", "stroke") for i in range(subjects_per_group)
                     for t in TARGETS], columns=["subject", "group", "target"])
intercepts = dict(zip(tiny["subject"].unique(), tiny_rng.normal(0.0, subject_sd, tiny["subject"].nunique())))
tiny["y"] = (3.0 + 4.0 * (tiny["group"] == "stroke") + tiny["target"].map({"NC": 0.0, "FC": 1.0, "FCL": 1.5, "FIL": 0.5})
             + tiny["subject"].map(intercepts) + tiny_rng.normal(0.0, 1.0, len(tiny)))
tiny_fit = fit_lmm(tiny, "y ~ group * target", "subject")
print(f"{tiny['subject'].nunique()} subjects x {tiny['target'].nunique()} targets = {len(tiny)} rows; "
      f"subject SD {tiny_fit.sigma_subject:.3f}, residual SD {tiny_fit.sigma_residual:.3f} (REML)")
print(tiny_fit.anova().round(4).to_string(index=False))

# %% [markdown]
# The Satterthwaite df written out. The design matrix uses the library's sum-to-zero coding (so that $\hat\beta$
# and the contrast rows are the library's), and the df of every coefficient is checked against the library's
# `contrast_test`:

# %%
def sum_coded(column, levels):
    """Sum-to-zero coding of a factor (R's contr.sum): a column per level but the last, which is -1 in all of them."""
    values = column.to_numpy(object)
    return np.column_stack([(values == level).astype(float) - (values == levels[-1]) for level in levels[:-1]])


def satterthwaite_df(x, z, y, var_subject, var_residual, contrast):
    """Satterthwaite denominator df of the contrast row `contrast` at the REML variances."""
    dv = [z @ z.T, np.eye(len(y))]  # dV / d sigma_b^2 and dV / d sigma^2
    v_inv = np.linalg.inv(var_subject * dv[0] + var_residual * dv[1])
    cov_beta = np.linalg.inv(x.T @ v_inv @ x)  # C = (X' V^-1 X)^-1
    proj = v_inv - v_inv @ x @ cov_beta @ x.T @ v_inv  # REML projection P
    py = proj @ y
    # observed information of the REML log-likelihood in (sigma_b^2, sigma^2)
    info = np.array([[py @ a @ proj @ b @ py - 0.5 * np.trace(proj @ a @ proj @ b) for b in dv] for a in dv])
    grad = np.array([contrast @ cov_beta @ x.T @ v_inv @ d @ v_inv @ x @ cov_beta @ contrast for d in dv])
    return 2.0 * (contrast @ cov_beta @ contrast) ** 2 / (grad @ np.linalg.inv(info) @ grad)


group_cols, target_cols = sum_coded(tiny["group"], ["control", "stroke"]), sum_coded(tiny["target"], sorted(TARGETS))
x = np.column_stack([np.ones(len(tiny)), group_cols, target_cols, group_cols * target_cols])
z = pd.get_dummies(tiny["subject"]).to_numpy(float)  # one indicator column per subject
y = tiny["y"].to_numpy(float)
var_b, var_e = tiny_fit.sigma_subject**2, tiny_fit.sigma_residual**2
beta = np.linalg.solve(x.T @ np.linalg.solve(var_b * z @ z.T + var_e * np.eye(len(y)), x),
                       x.T @ np.linalg.solve(var_b * z @ z.T + var_e * np.eye(len(y)), y))
assert np.allclose(beta, tiny_fit.beta), "the design matrix is not coded as the library's"
tiny_df = {}
for k, name in enumerate(tiny_fit.coef_names):
    contrast = np.eye(len(beta))[k]
    tiny_df[name] = satterthwaite_df(x, z, y, var_b, var_e, contrast)
    assert np.isclose(tiny_df[name], tiny_fit.contrast_test(contrast)[1], rtol=1e-8), f"{name}: differs from the library"

# %%
# NBVAL_CHECK_OUTPUT
n_subjects, n_groups, n_targets = tiny["subject"].nunique(), tiny["group"].nunique(), tiny["target"].nunique()
print(f"classical split-plot df: between subjects n - G = {n_subjects - n_groups}, "
      f"within subjects (n - G)(T - 1) = {(n_subjects - n_groups) * (n_targets - 1)}")
for name, df in tiny_df.items():
    print(f"{name:32s} Satterthwaite df {df:8.4f} (equals the library's)")

# %% [markdown]
# The intercept and the group coefficient vary between subjects and get $6 - 2 = 4$ df; the target and interaction
# coefficients vary within subjects and get $4 \cdot 3 = 12$. In a balanced design the REML variances are the ANOVA
# mean-square estimates, and $\hat v$ is a multiple of one mean square, an exact scaled $\chi^2$: Satterthwaite's
# matching then has nothing to approximate.
#
# **Try it.** (1) Unbalance the design: in the design cell, add `tiny = tiny.drop(index=[2, 9, 17])` after the line
# that computes `tiny["y"]`, and rerun the three cells. The group df become 3.96 and the within-subject df 9.10 to
# 9.62 (9.31 for the F test of target), and the hand computation still equals the library's. (The classical F of
# Exercise 1 needs the balanced design: undo the change before it.) (2) Replace the observed information by its
# expectation: in a copy of `satterthwaite_df`, write `info = 0.5 * np.array([[np.trace(proj @ a @ proj @ b) for b in dv] for a in dv])` and
# compare with `tiny_fit.kenward_roger().ddf(contrast)`. On the unbalanced design the group df become 3.92 instead of
# 3.96, equal to Kenward-Roger's for every coefficient: for a single contrast row, Kenward-Roger's df are
# Satterthwaite's with the expected information (`tests/test_mixed.py` checks it on the chapter-3 models). On the
# balanced design all three give 4 and 12.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex05_split_plot_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): the classical split-plot F test of group
#
# In a balanced design with one observation per subject and target, the classical ANOVA tests group on the subject
# means $\bar y_{i\cdot}$. With $T$ targets, $n_g$ subjects in group $g$, group means $\bar y_g$ of the subject means
# and the grand mean $\bar y$,
#
# $$SS_{group} = T\sum_g n_g(\bar y_g - \bar y)^2,\qquad SS_{subjects(group)} = T\sum_g\sum_{i \in g}(\bar y_{i\cdot} - \bar y_g)^2,$$
#
# $$F = \frac{SS_{group}/(G - 1)}{SS_{subjects(group)}/(n - G)},$$
#
# on $G - 1$ and $n - G$ df. Write `split_plot_group_test(data, response)` for a table with columns `subject`,
# `group`, `target` and the response column; it returns `(F, den_df)`. The cell after yours compares them with the
# library's type III F and Satterthwaite df of the mixed model, on the tiny design and, where these data are
# balanced, on the EE KLD of section 1 (the thesis's `kld_EE ~ group * target`). (The library's F agrees to about
# seven digits, not fifteen: like lmerTest, it rounds its contrast matrices.)
#
# <details><summary>Hint</summary>
#
# `data.groupby("subject")` gives each subject's mean and group; $T$ is the number of rows per subject. Group the
# subject means by group for $n_g$ and $\bar y_g$ (`size()`, `mean()`; `transform("mean")` puts each subject's
# group mean beside it). Return `(F, n - G)`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex05_split_plot", "locked": false, "schema_version": 3, "solution": true, "task": false}
def split_plot_group_test(data, response):
    """Classical split-plot F of group and its denominator df (n subjects - G groups)."""
    ### BEGIN SOLUTION
    subject_means = data.groupby("subject").agg(mean=(response, "mean"), group=("group", "first"))
    n_per_subject = data.groupby("subject").size().iloc[0]
    grand = subject_means["mean"].mean()
    by_group = subject_means.groupby("group")["mean"]
    ss_group = n_per_subject * (by_group.size() * (by_group.mean() - grand) ** 2).sum()
    ss_subjects = n_per_subject * ((subject_means["mean"] - by_group.transform("mean")) ** 2).sum()
    n_groups, n = by_group.ngroups, len(subject_means)
    return (ss_group / (n_groups - 1)) / (ss_subjects / (n - n_groups)), n - n_groups
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex05_split_plot_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    f_tiny, df_tiny = split_plot_group_test(tiny, "y")
    library_tiny = tiny_fit.anova().set_index("term").loc["group"]
    assert df_tiny == 4, (
        f"6 subjects in 2 groups leave 6 - 2 = 4 denominator df, yours {df_tiny}: count subjects, not rows")
    assert np.isclose(df_tiny, library_tiny["den_df"]), "den_df differs from the library's Satterthwaite df"
    assert np.isclose(f_tiny, library_tiny["F"], rtol=1e-6), (
        f"tiny design: F = {f_tiny:.4g}, the library's type III F {library_tiny['F']:.4g}; both sums of squares are "
        "over the subject means and carry the factor T (targets per subject)")
    real = table[["subject", "group", "target", "kld_EE"]].dropna()
    if real.groupby("subject")["target"].nunique().eq(real["target"].nunique()).all():
        real_fit = fit_lmm(real, "kld_EE ~ group * target", "subject")
        if not real_fit.singular:  # a subject SD of 0 leaves no subject stratum: then the classical df do not apply
            f_real, df_real = split_plot_group_test(real, "kld_EE")
            library_real = real_fit.anova().set_index("term").loc["group"]
            assert np.isclose(df_real, library_real["den_df"]) and np.isclose(f_real, library_real["F"], rtol=1e-6), (
                "the EE KLD of these data: differs from the library; the tiny design passes, so look at group sizes "
                "that differ (n_g in SS_group)")
            print(f"EE KLD of these data: F = {f_real:.2f} on 1 and {df_real} df, as the library's type III test")
    print(f"tiny design: F = {f_tiny:.3f} on 1 and {df_tiny} df, as the library's type III test")

# %% [markdown]
# ## 3. The mixed models: type III tests
#
# `tested` says what a term's test holds fixed: the factors it is averaged over (equal weights, type III) and the
# covariates it is tested at. For the covariate models the uncentred fit (covariates as measured, the plain
# lmerTest reading) stands beside the centred one. `singular` marks a fit whose subject SD is estimated as 0: its
# rows then count as independent, so a between-subject effect such as MAS or FMA is tested as if there were four
# times as many subjects.

# %%
# NBVAL_CHECK_OUTPUT
models = fit_ch3_models(table, analysis, ordinal_variants=True)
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
# The `den_df` column is section 2 on the real data. Where the design is complete (every subject has a score for
# every target) the group x target models get the classical split-plot df (in a full run 27 and 81, those of the
# thesis's design); covariates and missing rows give non-integer df; and a singular fit (subject SD 0) has no subject
# stratum left, so its tests use the df of a model without the random intercept, the number of rows minus the number
# of coefficients (in quick mode 16 - 11 = 5 for the FMA model of SE, the one singular fit here):

# %%
# NBVAL_CHECK_OUTPUT
groups_here = table.groupby("group")["subject"].nunique()
complete = bool(table.dropna(subset=["kld_EE"]).groupby("subject")["target"].nunique().eq(len(TARGETS)).all())
between_df = int(groups_here.sum() - len(groups_here))
print(f"{groups_here.sum()} subjects in {len(groups_here)} groups, design complete: {complete}; classical df: "
      f"between {between_df}, within {between_df * (len(TARGETS) - 1)}")
kld_rows = [f"kld_EE | {term}" for term in ("group", "target", "group:target")]
if anova.index.isin(kld_rows).sum() == len(kld_rows):
    print(anova.loc[kld_rows, ["num_df", "den_df"]].to_string())
else:
    print("kld_EE: the group x target model could not be fitted on these data (see above)")
if "fma_EE" in models.fits:
    fma_df = anova.loc[anova.index.str.startswith("fma_EE |"), "den_df"]
    print(f"fma_EE (covariates): den_df from {fma_df.min():.2f} to {fma_df.max():.2f}")
for name, fit in models.fits.items():
    if fit.singular:
        print(f"{name} is singular: den_df {anova.loc[anova.index.str.startswith(name + ' |'), 'den_df'].iloc[0]:.0f} "
              f"= {fit.n_obs} rows - {len(fit.beta)} coefficients")

# %% [markdown]
# ## 4. Table 1: means (SD) per group and target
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
# Two things to know when setting these rows beside the thesis's Table 1.
#
# * **The shoulder angles are in the thesis's form** (90 deg with the arm hanging), so their rows compare with
#   Table 1's directly: the thesis's SA FA means lie between 42.8 and 98.7 deg and its SE FA means between 10.6 and
#   53.6 deg. With the four subjects per group of quick mode the SA FA means here spread further (44.9 to 140.2 deg).
# * **Erratum (thesis 3.7.2).** The text says "control subjects had lower final angle than subjects with stroke to all
#   targets" for the elbow. The thesis's own Table 1 and Table A5.2 say the opposite: the controls extend the elbow
#   further at every target. The kit follows the tables (finding `ee_fa`: stroke below control). With the four
#   subjects per group of quick mode the controls' mean is above the stroke group's at only 2 of the 4 targets:

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.thesis import load_reference

printed_t1 = load_reference().query("table_id == 'table_1'").pivot(index="row", columns="column", values="value")
rows, columns = ["Control | EE FA", "Stroke | EE FA"], [f"{TARGET_NAMES[t]} mean" for t in TARGETS]
ee_fa = pd.concat({"thesis": printed_t1.loc[rows, columns].astype(float), "here": t1.loc[rows, columns].astype(float)})
ee_fa.columns = list(TARGETS)
print("EE final angle (deg), mean per group and target:")
print(ee_fa.round(1).to_string())
for who in ("thesis", "here"):
    higher = (ee_fa.loc[(who, rows[0])] > ee_fa.loc[(who, rows[1])]).sum()
    print(f"{who}: the controls' EE final angle is above the stroke group's at {higher} of {len(TARGETS)} targets")

# %% [markdown]
# ## 5. KLD and the clinical scores (Figure 9, section 3.7.1)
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
# Proportional odds,
#
# $$\operatorname{logit} P(\mathrm{MAS} \le j) = \theta_j - x^\top\beta,$$
#
# with a threshold $\theta_j$ per grade boundary and one slope per predictor. The thesis's model has one row per
# stroke subject and target, although MAS is the same for a subject's four targets, so its standard errors count each subject four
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
# ## 6. Movement per target (Figure 10, section 3.7.2) and the appendix tables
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
# The `sig` columns of Tables A5.1-A6.2 are Holm-adjusted within each table's family of comparisons (thesis 3.6:
# "adjusted using the Holm-Bonferroni correction"). With $m$ p-values sorted as $p_{(1)} \le \dots \le p_{(m)}$,
#
# $$\tilde p_{(i)} = \max_{j \le i}\, \min\left(1,\ (m - j + 1)\, p_{(j)}\right),$$
#
# which controls the family-wise error rate like Bonferroni's $m\,p$ but rejects at least as often.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex05_holm_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): the Holm adjustment
#
# Write `holm(p_values)`: it takes a sequence of $m$ p-values and returns a numpy array of the Holm-adjusted values
# in the *original* order, following the equation above. The cell after yours compares your function with the
# library's `holm_adjust` on random p-values, with the `p_adj` column of the six target comparisons of the
# stroke-only EE KLD model of these data (`models.fits["stroke_kld_EE"].pairwise("target")`), after a case worked
# out by hand.
#
# <details><summary>Hint</summary>
#
# `order = np.argsort(p)` sorts; multiply the sorted values by $m, m - 1, \dots, 1$, take
# `np.maximum.accumulate` so that no adjusted value falls below an earlier one, cap at 1, and write the results
# back with `adjusted[order] = ...`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex05_holm", "locked": false, "schema_version": 3, "solution": true, "task": false}
def holm(p_values):
    """Holm-Bonferroni adjusted p-values, in the order of the input."""
    ### BEGIN SOLUTION
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p, kind="stable")
    stepped = np.maximum.accumulate((len(p) - np.arange(len(p))) * p[order])
    adjusted = np.empty(len(p))
    adjusted[order] = np.minimum(stepped, 1.0)
    return adjusted
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex05_holm_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check
from stgmm_lib.stats import holm_adjust

with exercise_check("Exercise 2"):
    by_hand = holm([0.01, 0.04, 0.03])
    assert np.shape(by_hand) == (3,), f"three p-values give {np.shape(by_hand)} adjusted ones"
    assert np.allclose(by_hand, [0.03, 0.06, 0.06]), (
        f"by hand: 3 x 0.01 = 0.03, then max(2 x 0.03, 0.03) = 0.06, then max(1 x 0.04, 0.06) = 0.06, in the input's "
        f"order; yours {np.round(by_hand, 4).tolist()}: multiply the k-th smallest by m - k + 1, keep the running "
        "maximum, and put the values back in the original order")
    random_p = np.random.default_rng(ctx.seed).uniform(0.0, 0.2, 12)
    assert np.all(holm(random_p) >= random_p) and np.all(holm(random_p) <= 1.0), (
        "adjusted p-values lie in [p, 1]: cap them at 1")
    assert np.allclose(holm(random_p), holm_adjust(random_p)), "differs from the library on 12 random p-values"
    if "stroke_kld_EE" in models.fits:
        pairs = models.fits["stroke_kld_EE"].pairwise("target")
        assert np.allclose(holm(pairs["p"]), pairs["p_adj"]), (
            "differs from the p_adj of the stroke EE KLD comparisons (a pandas Series: use its values)")
        print(f"holm reproduces the {len(pairs)} Holm-adjusted comparisons of the stroke EE KLD model")
    print("holm matches the library's holm_adjust and the case worked out by hand")

# %% [markdown]
# ## 7. The thesis's findings, checked on these data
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
# ## 8. Which findings depend on which analysis choice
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

# %% [markdown]
# **Try it.** Combine two choices into one of your own and run it beside the thesis's reading, in a new cell:
# `run_sensitivity(table, [THESIS_ANALYSIS, THESIS_ANALYSIS.replace(label="MAS numeric, Kenward-Roger", mas="numeric", ddf="kenward-roger")]).summary_lines()`.
# In quick mode it changes 3 of 31 verdicts, `mas_biceps`, `mas_triceps` and `mas_target` (from n/a: with MAS as a
# factor the MAS model cannot be fitted on four subjects with stroke), exactly those that "MAS numeric" changes on
# its own: on these data Kenward-Roger adds nothing to the verdicts. In a full run the Biceps MAS relation of the EE
# KLD is shown with MAS numeric only (p = 0.044, against 0.14 as a factor; `environment_docs/arm_model_and_angles.md`),
# and the same line of that run says whether Kenward-Roger adds anything there.


# %% [markdown]
# ## 9. The same cohort under other readings of chapter 3
#
# Everything above used one reading of the pipeline between the segments and the scores (`reading`: its time axis,
# eq. 3.3's set and the resampling, see notebook 04). The thesis leaves those choices open, and its published KLD
# magnitudes are the evidence that chooses between them. The table runs the cohort through every named reading
# (`stgmm_lib.stroke.READINGS`; in quick mode only this run's reading and `"previous"`) and sets the KLD cells of
# Table 1 beside the thesis's: kit / thesis per cell, the median fold error, the cells within a factor of 2 (the
# control cells and the stroke cells apart: a synthetic cohort may be calibrated to the former, never to the
# latter), the mean K per group and joint, and the findings of section 7 shown. The model cache of notebook 04 is
# shared, so the reading it ran costs nothing here.

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.stroke import READINGS, evaluate_reading
from stgmm_lib.thesis import readings_table

compared = list(READINGS) if not ctx.quick else list(dict.fromkeys([chosen.name, "previous"]))
outcomes = [evaluate_reading(segments, measures, subjects, READINGS[name].for_mode(ctx.quick), analysis=analysis,
                             random_state=ctx.seed, n_jobs=n_jobs, cache_dir=ctx.out_dir / "cache" / "subject_models",
                             progress=not ctx.quick) for name in compared]
by_reading = readings_table(outcomes, default=chosen.name)
ctx.save_table(by_reading, "table_ch3_readings", data_source=data_source,
               caption="Chapter 3 under each reading: Table 1's KLD cells as kit / thesis, the median fold error, "
                       "the cells within a factor of 2 (stroke cells held out), mean K per group and joint, and the "
                       "findings of 3.7 shown")
summary_columns = ["default", "median fold error", "cells within x2 (of 24)", "stroke cells within x2 (of 12, held out)",
                   "control cells within x2 (of 12)", "findings shown (of 31)", "mean K stroke EE", "mean K control EE"]
ctx.note("## Chapter 3 under each reading (`table_ch3_readings`)\n\n"
         + by_reading[summary_columns].round(2).to_markdown())
print(by_reading[summary_columns].round(2).to_string())

# %% [markdown]
# The findings of section 7 that these data do not show, each with what this run measured about its cause: another
# reading that shows it (a question of the pipeline), an analysis choice of section 8 that shows it (a question of
# the statistics), or neither (the cohort: its kinematics, which no reading changes, or its KLD).

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.thesis import findings_not_shown

missing = findings_not_shown(found, outcomes, survival)
ctx.save_table(missing, "table_ch3_findings_not_shown", data_source=data_source,
               caption="Findings of thesis 3.7 these data do not show, and their measured cause")
ctx.note("## Findings of 3.7 not shown, and their measured cause\n\n"
         + missing[["thesis", "measure", "cause"]].to_markdown())
print(f"{len(found) - len(missing)} of {len(found)} findings shown; not shown:")
print(missing[["measure", "cause"]].to_string(max_colwidth=90))
