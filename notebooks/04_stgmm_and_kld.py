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
# # 04 - Per-subject ST-GMMs and nearest-neighbour ST-KLD (thesis 3.5, Figures 5-8)
#
# For every subject, joint (elbow extension EE, shoulder abduction SA, shoulder extension SE) and target (NC, FC,
# FCL, FIL) a two-dimensional spatio-temporal GMM over (time, scaled angle) is fitted to all of the subject's valid
# trials: EM initialised by K-means, K = 2..30, the model with minimum BIC kept. Models of the same joint and target
# are compared with the symmetric KL divergence (variational approximation of Hershey and Olsen): every control
# against every other control, every subject with stroke against every control. A subject's score is the minimum,
# the divergence to its nearest control neighbour.
#
# The time axis is the thesis's "adapted duration": normalised movement time multiplied by the subject's mean
# movement time to the target (s), so a slower movement is a different model.
#
# The fits run in parallel with joblib (`n_jobs`, all cores by default) and are cached in `out_dir/cache/`, keyed by
# the data and the settings: a re-run refits nothing. On a Dask cluster the same code runs under
# `joblib.parallel_config(backend="dask")` (see `stgmm_lib.stroke.subject_models`).
#
# Inputs: the trajectories of notebook 02 (`out_dir/data/ch3_trajectories.csv.gz`), computed here when missing.
# Output for notebook 05: `out_dir/data/ch3_kld_scores.csv`.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort
n_jobs = -1  # joblib workers of the model fits (-1: all cores); results do not depend on it
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
kl_method = "variational"  # approximation of the KL divergence used for the scores
trajectories = None  # a joint-angle table (CSV) of any tracker instead of data_dir: see environment_docs/data_format.md

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.stroke import (
    TARGET_NAMES,
    check_cohort,
    floor_subjects,
    plot_approximation,
    plot_bic_curves,
    plot_gmm_example,
    plot_kl_matrix,
    plot_kld_by_target,
    plot_trajectories,
    run_kld_analysis,
    sweep_settings,
)
from stgmm_lib.thesis import load_reference
from stgmm_lib.workflow import load_ch3_tables

ctx = setup_notebook("04_stgmm_and_kld", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
data_source = "synthetic" if ctx.data_dir is None and trajectories is None else "user"
settings = sweep_settings(ctx.quick)

# %% [markdown]
# ## 1. The trajectories
#
# Segmented reaches, each joint angle scaled to [-1, 1] (eq. 3.3) and resampled onto 100 instants of normalised
# time (GRNN). In quick mode the synthetic cohort holds 4 subjects per group and K runs from 2 to 8. With
# `trajectories` set, they come from a table of joint angles recorded by any tracker instead of the G4 batch. The
# cohort is checked first: every control is compared with the other controls, so the models need at least two
# controls and one subject with stroke, each with at least two trials to a target.

# %%
trajectories, measures, subjects = load_ch3_tables(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick,
                                                   trajectories=trajectories)
check_cohort(trajectories)

# %%
# NBVAL_CHECK_OUTPUT
trials = trajectories.drop_duplicates(["subject", "target", "session", "set", "trial"])
print("subjects per group:", trials.drop_duplicates("subject")["group"].value_counts().sort_index().to_dict())
print("analysed trials per group:", trials["group"].value_counts().sort_index().to_dict())
print("joints:", sorted(trajectories["joint"].unique()), "| targets:", sorted(trajectories["target"].unique()))

# %% [markdown]
# ## 2. The model sweep
#
# One model per subject x joint x target. The thesis reports that the models of subjects with stroke had more
# components on average (3.7). Two properties of these data matter for that comparison: eq. 3.3 scales every
# trial to its own range, so every trial's extremes are exactly -1 and +1, and the resampling puts all trials on one
# time grid. The trials of a cell therefore coincide at their pinned ends, and without a bound EM places components
# on these point masses (the likelihood of a mixture has no maximum there). The kit holds every covariance above a
# floor at the data's resolution (`stgmm_lib.covariance_floor`: the time grid's interval and 1 % of the data's
# standard deviation, below the tracker's accuracy), so every fit is valid and K is the lowest BIC. The selection
# table records, per group, how K was chosen: by the criterion, by a validity filter (only when the lowest-BIC fit is
# invalid), or at the top of the K range.

# %%
run = run_kld_analysis(
    trajectories,
    k_range=settings["k_range"],
    method=kl_method,
    random_state=ctx.seed,
    mc_samples=settings["mc_samples"],
    floor_subjects=floor_subjects(trajectories, settings["floor_per_group"]),
    n_jobs=n_jobs,
    cache_dir=ctx.out_dir / "cache" / "subject_models",
)
print(f"models fitted now: {run.n_fitted}, loaded from the cache: {run.n_cached}")

# %%
# NBVAL_CHECK_OUTPUT
summary = run.models.summary()
print(f"models: {len(summary)}; skipped cells: {len(run.models.skipped)}")
print("mean selected K per group and joint:")
print(summary.pivot_table(index="group", columns="joint", values="k", aggfunc="mean").round(1))
selection = run.models.selection_summary()
ctx.save_table(selection.round(3), "table_model_selection", data_source=data_source,
               caption="How K was chosen, per group: mean selected and lowest-BIC K, K evaluated before the early "
                       "stop, K with invalid fits or light components, and the shares chosen by the criterion, by the "
                       "validity filter, by fallback and at the ends of the K range")
print(selection.round(2).T.to_string())
mean_k = summary.groupby("group")["k"].mean()
if {"control", "stroke"} <= set(mean_k.index):
    print(f"mean K: stroke {mean_k['stroke']:.1f}, control {mean_k['control']:.1f}; "
          f"stroke above control (thesis 3.7): {bool(mean_k['stroke'] > mean_k['control'])}")

# %% [markdown]
# On the kit's synthetic cohort in full mode (K = 2..30, `stgmm reproduce`), every model's K is the lowest BIC (one
# stroke model selects the top of the range and warns); the mean K is 12.5 for the controls and 14.4 for the
# subjects with stroke, so the thesis's finding holds by the criterion itself. Without the floor, most fits of these
# data have a collapsed component at the pinned ends, and a rule that rejects such fits, not BIC, would decide K.
# In quick mode the range ends at 8, below the BIC minimum of most models, and the table shows them at the cap.

# %%
fig = plot_bic_curves(run.models, joint="EE")
ctx.save_figure(fig, "figure_bic_curves", caption="BIC against K of every EE model, and the selected K of all models")
plt.show()

# %% [markdown]
# ## 3. Trajectories and example models (Figures 6-8)
#
# One control subject and one subject with stroke (the one with the highest Biceps MAS grade among the first ones):
# elbow extension by time per target, and the EE model of each for the far-centre target, with its components
# (2 SD ellipses, line width by weight) and the GMR mean.

# %%
groups = trajectories.drop_duplicates("subject").set_index("subject")["group"]
control_id = sorted(groups[groups == "control"].index)[0]
stroke_ids = sorted(groups[groups == "stroke"].index)
mas = subjects.set_index("subject_id")["mas_biceps"].reindex(stroke_ids).astype(str)
stroke_id = max(stroke_ids, key=lambda s: ({"0": 0, "1": 1, "1+": 1.5, "2": 2}.get(mas[s], 0), s))
# the example target: far centre if both example subjects have an EE model for it, else the first that both have
both = [t for t in ("FC", "NC", "FCL", "FIL") if {(control_id, "EE", t), (stroke_id, "EE", t)} <= set(run.models.models)]
example_target = both[0] if both else sorted(t for (_, j, t) in run.models.models if j == "EE")[0]
fig = plot_trajectories(trajectories, {"control": control_id, "stroke": stroke_id}, joint="EE")
ctx.save_figure(fig, "figure_6", caption="Elbow extension by time per target, a control subject (top) and a subject with stroke (bottom)")
plt.show()

# %%
for sid, output_id, who in ((stroke_id, "figure_7", "a subject with stroke"), (control_id, "figure_8", "a control subject")):
    if (sid, "EE", example_target) in run.models.models:
        fig = plot_gmm_example(run.models.get(sid, "EE", example_target), trajectories)
        ctx.save_figure(fig, output_id, caption=f"Elbow extension GMM example for {who} (scaled angle, adapted duration)")
        plt.show()

# %% [markdown]
# ## 4. KL matrices and nearest-neighbour scores (Figure 5)
#
# Rows: every subject; columns: the controls. A control's score is its minimum over the *other* controls, a stroke
# subject's its minimum over all controls (circles).

# %%
fig = plot_kl_matrix(run.matrices[("EE", example_target)], groups.to_dict(),
                                 title=f"EE, target {example_target}: symmetric KLD")
ctx.save_figure(fig, "figure_kl_matrix_ee", caption=f"Symmetric KLD between subjects' EE models, target {example_target}")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
scores = run.scores
targets = [t for t in ("NC", "FC", "FCL", "FIL") if t in set(scores["target"])]
print("median nearest-neighbour KLD (nats):")
print(scores.pivot_table(index=["joint", "group"], columns="target", values="kld", aggfunc="median")[targets].round(1))
# the KLD rows of Table 1: mean over subjects per group and target, beside the thesis's printed means
printed = load_reference().query("table_id == 'table_1' and row.str.contains('KLD')", engine="python")
printed = printed[printed["column"].str.endswith(" mean")].assign(
    joint=lambda d: d["row"].str.split(" ").str[2], group=lambda d: d["row"].str.split(" ").str[0].str.lower(),
    target=lambda d: d["column"].str.removesuffix(" mean").map({v: k for k, v in TARGET_NAMES.items()}))
kld_means = scores.pivot_table(index=["joint", "group"], columns="target", values="kld", aggfunc="mean")[targets]
thesis_means = printed.pivot_table(index=["joint", "group"], columns="target", values="value",
                                   aggfunc=lambda v: float(v.iloc[0]))[targets]
print("mean nearest-neighbour KLD over subjects (nats), the KLD rows of Table 1: regenerated (thesis)")
print(kld_means.round(1).astype(str) + " (" + thesis_means.reindex(kld_means.index).astype(str) + ")")

# %% [markdown]
# In full mode the controls' mean scores lie between 1 and 8 nats, the range of the thesis's control rows of Table 1;
# the scores of the subjects with stroke (70 to 1200 nats) lie far above the thesis's (15 to 77). The synthetic
# stroke reaches (the elbow held near its start angle, then a late extension) and the controls' reaches occupy
# different parts of the (time, scaled angle) plane, and the variational KL between narrow Gaussians that do not
# overlap grows with the square of their distance in units of their widths. Notebook 05 tests the group and target
# effects (`table_ch3_findings`): stroke above control for all three joints and the EE KLD rising with the Biceps MAS
# are shown; the thesis's absence of target effects is not.

# %%
fig = plot_kld_by_target(scores)
ctx.save_figure(fig, "figure_5", caption="KLD for EE, SA, SE per target for control subjects and subjects with stroke")
plt.show()

# %% [markdown]
# ## 5. How much of a score is approximation and fitting noise?
#
# * **Approximation**: the variational value of each score pair against a Monte Carlo estimate of the same
#   symmetric divergence.
# * **Fitting noise**: each cell's trials split into two halves (alternate trials), a model fitted to each half, and
#   the symmetric KLD between the two fits of the *same* subject. Scores near this floor cannot be told apart from
#   a refit of the same behaviour.

# %%
# NBVAL_CHECK_OUTPUT
approx = scores.dropna(subset=["kld_mc"]).assign(rel_error=lambda d: (d["kld"] - d["kld_mc"]) / d["kld_mc"])
error_table = approx.groupby(["joint", "group"]).agg(
    median_variational=("kld", "median"), median_montecarlo=("kld_mc", "median"),
    median_relative_error=("rel_error", "median"), max_abs_relative_error=("rel_error", lambda e: e.abs().max()))
if run.floor is not None and len(run.floor):
    floor = run.floor.groupby(["joint", "group"])["kld_split"].median().rename("median_split_half_floor")
    error_table = error_table.join(floor)
error_table.index = [f"{j} | {g}" for j, g in error_table.index]
ctx.save_table(error_table, "table_kld_error_sources", data_source=data_source,
               caption="Score pairs: variational vs Monte Carlo symmetric KLD, and the split-half noise floor (nats)")
print(error_table.round(2))

# %%
fig = plot_approximation(scores, run.floor)
ctx.save_figure(fig, "figure_kld_error_sources", caption="Variational vs Monte Carlo score values; scores beside the split-half noise floor")
plt.show()

# %%
scores_file = ctx.data_out / "ch3_kld_scores.csv"
scores.to_csv(scores_file, index=False)
if run.floor is not None:
    run.floor.to_csv(ctx.data_out / "ch3_kld_noise_floor.csv", index=False)
ctx.note(
    "## ST-GMM sweep and KLD scores\n"
    f"{len(summary)} models (K = {min(settings['k_range'])}..{max(settings['k_range'])} by BIC, "
    f"method {kl_method}); this run fitted {run.n_fitted} and loaded {run.n_cached} from the cache "
    "(`out_dir/cache/subject_models`). Mean K: "
    + ", ".join(f"{g} {k:.1f}" for g, k in summary.groupby("group")["k"].mean().items())
    + f"; K is the lowest BIC in {(summary['selected_by'] == 'criterion').mean():.0%} of the models, at the top of "
    + f"the K range in {(summary['at_edge'] == 'upper').mean():.0%} (`table_model_selection`)"
    + ". Median relative difference variational vs Monte Carlo over the score pairs: "
    + f"{approx['rel_error'].median():+.1%}."
    + (f" {len(run.models.skipped)} subject x joint x target cells had too few trials for a model and have no score."
       if len(run.models.skipped) else "")
)
print("scores written for notebook 05:", scores_file.name)
