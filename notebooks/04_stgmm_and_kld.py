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
# # 04 - Per-subject ST-GMMs and nearest-neighbour ST-KLD (thesis 3.5, Figures 5-8)
#
# For every subject, joint (elbow extension EE, shoulder abduction SA, shoulder extension SE) and target (NC, FC,
# FCL, FIL) a two-dimensional spatio-temporal GMM over (time, scaled angle) is fitted to all of the subject's valid
# trials: EM initialised by K-means, K = 2..30, the model with minimum BIC kept. Models of the same joint and target
# are compared with the symmetric KL divergence (variational approximation of Hershey and Olsen): every control
# against every other control, every subject with stroke against every control. A subject's score is the minimum,
# the divergence to its nearest control neighbour.
#
# How a segmented movement becomes the points of a model is a *reading* of the thesis (`reading`, a name in
# `stgmm_lib.stroke.READINGS`): the time axis (normalised time shared by every subject, or each subject's own adapted
# duration in seconds), the set that eq. 3.3's minimum and maximum run over (one per joint and target over the
# cohort, one per trial, none), and the resampling (the recording rate over the subject's adapted duration, or a
# fixed number of points). The default is the reading that the thesis's text and its published numbers support
# (`environment_docs/ch3_analysis.md`); section 2 puts one cell under two readings side by side.
#
# The fits run in parallel with joblib (`n_jobs`, all cores by default) and are cached in `out_dir/cache/`, keyed by
# the data and the settings: a re-run refits nothing. On a Dask cluster the same code runs under
# `joblib.parallel_config(backend="dask")` (see `stgmm_lib.stroke.subject_models`).
#
# Inputs: the segments of notebook 02 (`out_dir/data/ch3_segments.csv.gz`), computed here when missing.
# Output for notebook 05: `out_dir/data/ch3_kld_scores.csv`, with its provenance (`ch3_kld_scores.json`: the
# reading, the points, the seed), so that notebook 05 never reads scores of another reading.

# %% [markdown]
# **After this notebook you can** fit the ST-GMM of one subject, joint and target and read its BIC sweep; compute the
# Hershey-Olsen variational KL divergence between two mixtures with a dozen lines of numpy; score a subject by its
# nearest control neighbour; and tell how much of a score is movement duration, approximation error or fitting
# noise.
#
# **Prerequisites**: notebook 01 (EM, BIC, the KL divergence of two Gaussians and the approximations for mixtures)
# and notebook 02 (where the segments come from).
#
# **The path through it**: section 1 loads the segments and turns them into the reading's points; section 2 takes
# the one library call `run_kld_analysis` apart for one joint and target (the fits, the variational KL, the
# nearest-neighbour minimum, Monte Carlo and the noise floor), each step written out or called on its own and checked
# against the library; section 3 runs the call on every joint and target; sections 4-6 show the models, the scores
# (Figures 5-8) and their sources of error. Two graded exercises: the time axis (section 2) and Goldberger's matched
# bound (section 6).
#
# **Which run the stored outputs show**: the committed notebook was executed in quick mode (4 subjects per group,
# K = 2..8, 2 000 Monte Carlo samples), as the line under the setup cell says; the parameter cell below shows the
# defaults of a full run (`quick = False`: the whole synthetic cohort, K = 2..30). Numbers in the text marked
# "full run" come from `stgmm reproduce --only 04`.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort
n_jobs = -1  # joblib workers of the model fits (-1: all cores); results do not depend on it
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
trajectories = None  # a joint-angle table (CSV) of any tracker instead of data_dir: see environment_docs/data_format.md
reading = "cohort-scale"  # how segments become model points and scores: a name in stgmm_lib.stroke.READINGS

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
    get_reading,
    prepare_points,
    run_kld_analysis,
    save_scores,
    sweep_settings,
)
from stgmm_lib.thesis import load_reference
from stgmm_lib.workflow import load_ch3_tables

ctx = setup_notebook("04_stgmm_and_kld", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
data_source = "synthetic" if ctx.data_dir is None and trajectories is None else "user"
settings = sweep_settings(ctx.quick)
chosen = get_reading(reading).for_mode(ctx.quick)  # quick mode: K = 2..8

# %% [markdown]
# **Try it.** Set `reading = "previous"` in the parameter cell and run the notebook: every model is then fitted over
# each subject's own adapted duration in seconds, with eq. 3.3 applied to every trial on its own and 100 points per
# trial, as the kit did before its readings. Compare the median scores of section 5 with those of the default run:
# the stroke scores grow many times over, far above Table 1's, because on an axis that differs between the two
# subjects compared a score counts how long a reach took (`environment_docs/ch3_analysis.md` gives the measured
# factors of every reading in a full run, `table_ch3_readings` of notebook 05 their fold errors against Table 1).

# %% [markdown]
# ## 1. The trajectories
#
# The segmented reaches of notebook 02 (degrees at the recording's samples), turned into the points of the models by
# the reading: scaled (eq. 3.3), put on its time axis and resampled by a GRNN. In quick mode the synthetic cohort
# holds 4 subjects per group and K runs from 2 to 8. With `trajectories` set, the segments come from a table of
# joint angles recorded by any tracker instead of the G4 batch. The cohort is checked first: every control is
# compared with the other controls, so the models need at least two controls and one subject with stroke, each with
# at least two trials to a target.

# %%
segments, measures, subjects = load_ch3_tables(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick,
                                               trajectories=trajectories)
points = prepare_points(segments, chosen)
check_cohort(points)

# %%
# NBVAL_CHECK_OUTPUT
trials = points.drop_duplicates(["subject", "target", "session", "set", "trial"])
print("subjects per group:", trials.drop_duplicates("subject")["group"].value_counts().sort_index().to_dict())
print("analysed trials per group:", trials["group"].value_counts().sort_index().to_dict())
print("joints:", sorted(points["joint"].unique()), "| targets:", sorted(points["target"].unique()))
print(f"reading {chosen.name!r}: {chosen.label()}")
per_trial = points.groupby(["group", "subject", "target", "trial", "set", "session", "joint"]).size()
print("points per trial and joint, median per group:", per_trial.groupby("group").median().to_dict())

# %% [markdown]
# ### Seconds or normalised time?
#
# Every point carries normalised time $t \in [0, 1]$ (column `t`) and the reading's time axis (column `time`):
# $t$ itself, or the "adapted duration" of the thesis's Figures 7-8,
#
# $$t_s = t\,\bar T_{\text{subject, target}},$$
#
# with $\bar T$ the subject's mean movement time to the target.
# Table 1 of the thesis gives mean movement times of 0.65-0.70 s for the controls and 1.84-1.98 s for the subjects
# with stroke, so on $t_s$ a stroke subject's model covers about three times as much time as a control's. Two
# mixtures over (time, angle) then differ even where the angles follow the same path: a part of every stroke score
# on that axis measures duration, which the thesis also tests on its own (movement time, Table 1 and Figure 10 A).
# The default reading fits over $t$, shared by every subject. The cell below measures $\bar T$ in these data beside
# the thesis's values; section 2 fits one joint and target under two readings, and Exercise 1 asks how many nats a
# slower but otherwise identical movement is worth.

# %%
# NBVAL_CHECK_OUTPUT
durations = measures.groupby(["group", "subject", "target"])["movement_time_s"].mean().rename("mean movement time (s)")
printed_time = load_reference().query(
    "table_id == 'table_1' and row.str.endswith('| Time') and column.str.endswith(' mean')", engine="python")
thesis_time = pd.to_numeric(printed_time["value"]).groupby(printed_time["row"].str.split(" ").str[0].str.lower())
duration_table = durations.groupby("group").describe()[["min", "50%", "max"]].join(
    thesis_time.agg(["min", "max"]).add_prefix("thesis Table 1 ")).round(2)
duration_ratio = durations.xs("stroke").median() / durations.xs("control").median()
print("mean movement time per subject and target (s), the length of a subject's adapted-duration axis:")
print(duration_table.to_string())
print(f"median stroke / median control: {duration_ratio:.2f}")
print("time axis of this run's models:", chosen.time_label())

# %% [markdown]
# ## 2. One joint and target by hand
#
# `run_kld_analysis` (section 3) does four things for every joint and target; here they are for one cell, the elbow
# extension to the far-centre target (thesis Figures 7-8), each step written out or called on its own:
#
# 1. **the fits**: one ST-GMM per subject over (time, scaled angle), EM started from K-means (the kit adds two
#    restarts per K and holds every covariance above a floor at the data's resolution, section 3), K = 2..30 in the
#    thesis (2..8 in quick mode), the K of minimum BIC kept (eq. 2.4),
#    $$\mathrm{BIC} = -2L + T\ln N,\qquad T = (K-1) + 2K + 3K = 6K - 1,$$
#    with $N$ the subject's points over its trials to the target (under the default reading each trial gives as many
#    points as the recording rate gives over the subject's adapted duration);
# 2. **the divergences**: the symmetric KL divergence between every subject's model and every control's;
# 3. **the nearest-neighbour minimum**: a subject's score is its divergence to the nearest control;
# 4. **the checks**: a Monte Carlo estimate of the same divergence, and the divergence between two fits of one
#    subject's own trials (the noise floor).
#
# The fits below use the same settings and the same cache as section 3, so the library's call reuses them.

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.stroke import fit_subject_models

worked_joint = "EE"
worked_target = "FC" if "FC" in set(points["target"]) else sorted(points["target"].unique())[0]
model_cache = ctx.out_dir / "cache" / "subject_models"
cell_fits = fit_subject_models(points, reading=chosen, joints=[worked_joint], targets=[worked_target],
                               random_state=ctx.seed, n_jobs=n_jobs, cache_dir=model_cache, progress=False)
cell_models = {s: m.gmm for (s, _, _), m in sorted(cell_fits.models.items())}
cell_groups = {s: m.group for (s, _, _), m in cell_fits.models.items()}
controls = sorted(s for s, g in cell_groups.items() if g == "control")
print(f"{worked_joint}, target {worked_target}: {len(cell_models)} models, {len(controls)} of them controls")
print("selected K:", {s: m.k for (s, _, _), m in sorted(cell_fits.models.items())})

# %% [markdown]
# ### The variational approximation (eqs. 2.8-2.10)
#
# The KL divergence of eq. 2.8, $D_{KL}(P\|Q) = E_P[\log p(x) - \log q(x)]$, has no closed form when P and Q are
# mixtures. It has one between two single Gaussians $f$ and $g$ in $D$ dimensions (notebook 01, Exercise 2),
#
# $$D(f\|g) = \frac12\left[\operatorname{tr}\left(\Sigma_g^{-1}\Sigma_f\right)
#   + (\mu_g-\mu_f)^\top\Sigma_g^{-1}(\mu_g-\mu_f) - D + \ln\frac{|\Sigma_g|}{|\Sigma_f|}\right],$$
#
# and Hershey and Olsen (2007) build the mixture's divergence from these pairwise values. With the components
# $f_a$ (weights $\pi_a$) of P and $g_b$ (weights $\omega_b$) of Q,
#
# $$D_{var}(P\|Q) = \sum_a \pi_a \log\frac{\sum_{a'} \pi_{a'}\, e^{-D(f_a\|f_{a'})}}{\sum_b \omega_b\, e^{-D(f_a\|g_b)}} ,$$
#
# which is exact when both mixtures are single Gaussians. The thesis symmetrises by averaging the two directions
# (eq. 2.10), $D_{sym}(P, Q) = \tfrac12\left[D(P\|Q) + D(Q\|P)\right]$, and reports it in nats: 2.5-7.5 for the
# controls and 14.8-76.7 for the subjects with stroke (the means of Table 1).
#
# Two remarks on the thesis's text. Section 2.2.4 speaks of "a Monte Carlo simulation or a lower bound
# approximations"; the variational value is an approximation, not a bound: it lies above the Monte Carlo value for
# some pairs and below it for others (counted in section 6). And the printed normaliser of eq. 2.2 (erratum, see
# notebook 01) does not matter here: it shifts $\log p$ and $\log q$ by the same constant, and the Gaussian KL has
# no normaliser at all.
#
# The whole method in numpy, checked against the library's `kl` on two small hand-made mixtures and on two of the
# subjects' models fitted above:

# %%
from scipy.special import logsumexp

from stgmm_lib import GMM, kl


def gaussian_kl_pairs(mean_f, cov_f, mean_g, cov_g):
    """D(f_a || g_b) in nats for every pair: means (A, D) and (B, D), covariances (A, D, D) and (B, D, D) -> (A, B)."""
    inv_g = np.linalg.inv(cov_g)
    diff = mean_g[None, :, :] - mean_f[:, None, :]
    trace = np.einsum("bij,aji->ab", inv_g, cov_f)
    mahalanobis = np.einsum("abi,bij,abj->ab", diff, inv_g, diff)
    log_det = np.linalg.slogdet(cov_g)[1][None, :] - np.linalg.slogdet(cov_f)[1][:, None]
    return 0.5 * (trace + mahalanobis - mean_f.shape[1] + log_det)


def variational_kl(p, q):
    """Hershey-Olsen variational approximation of D_KL(P || Q), in nats."""
    d_pp = gaussian_kl_pairs(p.means, p.covariances, p.means, p.covariances)
    d_pq = gaussian_kl_pairs(p.means, p.covariances, q.means, q.covariances)
    # sums of exponentials in the log domain: exp(-1000) is 0 in floating point, and stroke scores reach 1000 nats
    numerator = logsumexp(-d_pp, b=p.weights, axis=1)
    denominator = logsumexp(-d_pq, b=q.weights, axis=1)
    return float(p.weights @ (numerator - denominator))


small_p = GMM([0.6, 0.4], [[0.2, -0.8], [0.7, 0.6]], [[[0.02, 0.01], [0.01, 0.05]], [[0.03, 0.02], [0.02, 0.04]]])
small_q = GMM([0.3, 0.5, 0.2], [[0.15, -0.9], [0.5, 0.0], [0.85, 0.8]],
              [np.diag([0.01, 0.02]), [[0.04, 0.03], [0.03, 0.05]], np.diag([0.01, 0.01])])
first_control, first_stroke = controls[0], sorted(s for s, g in cell_groups.items() if g == "stroke")[0]
checks = {"small P || small Q": (small_p, small_q), "small Q || small P": (small_q, small_p),
          f"{first_stroke} || {first_control}": (cell_models[first_stroke], cell_models[first_control]),
          f"{first_control} || {first_stroke}": (cell_models[first_control], cell_models[first_stroke])}
for name, (p, q) in checks.items():
    assert np.isclose(variational_kl(p, q), kl(p, q), rtol=1e-9, atol=1e-12), f"{name}: differs from the library"

# %%
# NBVAL_CHECK_OUTPUT
for name, (p, q) in checks.items():
    print(f"D_var({name}) = {variational_kl(p, q):.3f} nats (library: {kl(p, q):.3f})")
print("variational_kl equals the library's kl on all", len(checks), "pairs")

# %% [markdown]
# ### The nearest-neighbour minimum
#
# Thesis 3.5 scores every control against the other controls and every subject with stroke against all controls,
# and keeps the minimum:
#
# $$s_i = \min_{c \in C,\; c \neq i} D_{sym}(P_i, P_c),$$
#
# with $C$ the controls (13 in the thesis, so a control's minimum runs over 12 others and a stroke subject's over
# all 13). The matrix of symmetric divergences and its row minima, written out, against the library's `kl_matrix`
# and `nearest_neighbour_scores`:

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.stroke import kl_matrix, nearest_neighbour_scores

cell_subjects = list(cell_models)
divergence = np.full((len(cell_subjects), len(controls)), np.nan)
for i, s in enumerate(cell_subjects):
    for j, c in enumerate(controls):
        if s != c:  # a control is not its own neighbour
            divergence[i, j] = 0.5 * (variational_kl(cell_models[s], cell_models[c])
                                      + variational_kl(cell_models[c], cell_models[s]))
nearest = np.nanargmin(divergence, axis=1)
by_hand = pd.DataFrame({"subject": cell_subjects, "group": [cell_groups[s] for s in cell_subjects],
                        "kld": divergence[np.arange(len(cell_subjects)), nearest],
                        "neighbour": [controls[j] for j in nearest]})

library_nn = nearest_neighbour_scores(kl_matrix(cell_models, reference=controls, method="variational"), cell_groups)
assert np.allclose(by_hand["kld"], library_nn["kld"]), "scores differ from the library"
assert (by_hand["neighbour"] == library_nn["neighbour"]).all(), "neighbours differ from the library"
print(f"nearest-neighbour scores, {worked_joint} to {worked_target} (nats), equal to the library's:")
print(by_hand.round(2).to_string(index=False))

# %% [markdown]
# Read the `neighbour` column. The subjects with stroke mostly share one nearest control here (in quick mode three of
# the four have C13, the slowest of the four controls, 0.83 s to this target against 0.61-0.67 s; a full run prints
# its own table): the stroke models all lie on one side of the control group, and the control nearest to that side
# is the nearest for most of them. A stroke score is then the distance to one control model at the edge of the
# control group, not to a typical control, and it says nothing about which control the subject "resembles". Section 5
# counts how often this happens over all joints and targets.
#
# **Try it.** In a new cell, score the subjects without that shared neighbour:
# `shared_control = by_hand.loc[by_hand["group"] == "stroke", "neighbour"].mode()[0]`, then
# `nearest_neighbour_scores(kl_matrix(cell_models, reference=[c for c in controls if c != shared_control]), cell_groups)`.
# In quick mode, with four controls, the nearest control without C13 becomes C01 for all four subjects with stroke,
# and their scores rise by 0 to 54 % (S03 from 206.0 to 318.0 nats, S05 unchanged since C01 was already its
# neighbour; median 114.2 to 117.8 nats); no control's score changes, since none had C13 as its neighbour. How far a
# score moves depends on how far the next control lies.
# A nearest-neighbour score therefore depends on which controls were recruited: one control more or less at the
# edge of the group moves the score of every subject with stroke that had it as its neighbour.

# %% [markdown]
# ### Monte Carlo and the noise floor for the same cell
#
# Two checks that `run_kld_analysis` makes for every score, here called on their own. The Monte Carlo estimate of
# eq. 2.8 samples $x \sim P$ and averages $\log p(x) - \log q(x)$ (`kl_montecarlo`, with its standard error); the
# noise floor fits one model to each half of a subject's trials (alternate trials, `half=0` and `half=1`) and
# measures the divergence between the two fits of the same behaviour (`noise_floor`). A score near the floor cannot
# be told apart from a refit.

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib import kl_montecarlo
from stgmm_lib.stroke import floor_subjects, noise_floor

rows = []
for s in (first_control, first_stroke):
    p, q = cell_models[s], cell_models[by_hand.set_index("subject").loc[s, "neighbour"]]
    (forward, se_f), (backward, se_b) = (kl_montecarlo(a, b, n_samples=settings["mc_samples"], random_state=ctx.seed)
                                         for a, b in ((p, q), (q, p)))
    rows.append({"subject": s, "neighbour": by_hand.set_index("subject").loc[s, "neighbour"],
                 "variational": by_hand.set_index("subject").loc[s, "kld"],
                 "monte_carlo": 0.5 * (forward + backward), "monte_carlo_se": 0.5 * np.hypot(se_f, se_b)})
halves = [fit_subject_models(points, reading=chosen, joints=[worked_joint], targets=[worked_target],
                             subjects=floor_subjects(points, 1), half=h, random_state=ctx.seed, n_jobs=n_jobs,
                             cache_dir=model_cache, progress=False) for h in (0, 1)]
cell_floor = noise_floor(*halves).set_index("subject")["kld_split"]
checked = pd.DataFrame(rows).set_index("subject").join(cell_floor.rename("split_half_floor"))
print(f"symmetric KLD of each score pair, {worked_joint} to {worked_target} (nats):")
print(checked.round(2).to_string())

# %% [markdown]
# ### One cell under another reading
#
# The same fits and scores under a second reading: `"previous"` (each subject's own adapted duration in seconds,
# eq. 3.3 per trial, 100 points per trial) when this run uses another, and the default otherwise. The trials of the
# two subjects above with their models' components under each reading (2 SD ellipses, line width by weight):

# %%
# NBVAL_CHECK_OUTPUT
from stgmm_lib.stroke import DEFAULT_READING, READINGS, plot_readings

other = (READINGS["previous"] if chosen.name != "previous" else DEFAULT_READING).for_mode(ctx.quick)
other_points = prepare_points(segments, other)
other_fits = fit_subject_models(other_points, reading=other, joints=[worked_joint], targets=[worked_target],
                                random_state=ctx.seed, n_jobs=n_jobs, cache_dir=model_cache, progress=False)
other_models = {s: m.gmm for (s, _, _), m in sorted(other_fits.models.items())}
other_nn = nearest_neighbour_scores(kl_matrix(other_models, reference=controls, method=other.method), cell_groups)
mean_k = {name: pd.Series({s: m.k for (s, _, _), m in fits.models.items()}).groupby(cell_groups).mean()
          for name, fits in ((chosen.name, cell_fits), (other.name, other_fits))}
both_readings = pd.DataFrame({f"median score, {chosen.name}": by_hand.groupby("group")["kld"].median(),
                              f"median score, {other.name}": other_nn.groupby("group")["kld"].median(),
                              f"distinct neighbours, {chosen.name}": by_hand.groupby("group")["neighbour"].nunique(),
                              f"distinct neighbours, {other.name}": other_nn.groupby("group")["neighbour"].nunique(),
                              f"mean K, {chosen.name}": mean_k[chosen.name], f"mean K, {other.name}": mean_k[other.name]})
print(f"{worked_joint} to {worked_target}, nearest-neighbour KLD (nats) under two readings:")
print(both_readings.round(2).to_string())

# %%
fig = plot_readings({chosen: points, other: other_points}, {"control": first_control, "stroke": first_stroke},
                    joint=worked_joint, target=worked_target,
                    models={chosen.name: cell_fits, other.name: other_fits})
ctx.save_figure(fig, "figure_readings", caption=f"{worked_joint} trials of a control subject and a subject with "
                f"stroke, target {worked_target}, with their ST-GMM components, under the readings {chosen.name!r} "
                f"({chosen.label()}) and {other.name!r} ({other.label()})")
plt.show()

# %% [markdown]
# On the seconds axis of `"previous"` the stroke trials stretch over about three times the control's interval, and the
# components of the two models barely overlap: most of such a score is duration. On a shared axis the two subjects'
# reaches share their start and end, and what separates the models is the path: how far the angle travels and when.
# The table puts numbers on it, and the BIC also selects different K under the two readings (the mean K columns), so
# the reading changes the models, not only their distance.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex04_stretch_time_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): how many nats is a slower movement worth?
#
# Write `stretch_time(gmm, factor)`. It returns the mixture of the same movement made `factor` times slower: every
# point $(t, s)$ becomes $(c\,t, s)$ with $c$ = `factor`. Under the linear map $A = \operatorname{diag}(c, 1)$ a
# Gaussian component $\mathcal N(\mu, \Sigma)$ becomes $\mathcal N(A\mu, A\Sigma A^\top)$ and its weight stays the
# same. Return a `GMM(weights, means, covariances)` (arrays of shapes (K,), (K, 2), (K, 2, 2)); use plain numpy.
#
# The cell after yours checks your mixture's density against the library's by the change of variables
# $p_c(c\,t, s) = p(t, s)/c$, checks that the symmetric KL divergence does not change when both mixtures are
# stretched by the same factor (the KL divergence is invariant under an invertible map of both), and prints how
# many nats a control's model scores against its own copy made as slow as the median subject with stroke
# (`duration_ratio` of section 1).
#
# <details><summary>Hint</summary>
#
# With `A = np.diag([factor, 1.0])`, the means (shape (K, 2), one per row) become `gmm.means @ A` and the
# covariances `A @ gmm.covariances @ A` (matmul broadcasts over the K matrices; A is symmetric, so $A^\top = A$).
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex04_stretch_time", "locked": false, "schema_version": 3, "solution": true, "task": false}
def stretch_time(gmm, factor):
    """The mixture of the same movement made `factor` times slower (time axis scaled by `factor`)."""
    ### BEGIN SOLUTION
    scale = np.diag([float(factor), 1.0])
    means = gmm.means @ scale
    covariances = scale @ gmm.covariances @ scale
    return GMM(gmm.weights, means, covariances)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex04_stretch_time_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib import symmetric_kl
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    reference, other = cell_models[controls[0]], cell_models[controls[1]]
    slow = stretch_time(reference, duration_ratio)
    assert slow.n_components == reference.n_components, (
        f"{slow.n_components} components instead of {reference.n_components}: map every component, keep the weights")
    assert symmetric_kl(stretch_time(reference, 1.0), reference) < 1e-9, (
        "factor 1 must give the same mixture: look at the map A = diag(c, 1) (time is column 0)")
    samples = reference.sample(500, random_state=ctx.seed)
    assert np.allclose(slow.pdf(samples * [duration_ratio, 1.0]), reference.pdf(samples) / duration_ratio), (
        "the density does not follow the change of variables p_c(c t, s) = p(t, s) / c: the means become A μ and "
        "the covariances A Σ Aᵀ (both sides, so Σ_t grows by c²)")
    assert np.isclose(symmetric_kl(stretch_time(reference, duration_ratio), stretch_time(other, duration_ratio)),
                      symmetric_kl(reference, other), rtol=1e-6), (
        "stretching both mixtures by the same factor must not change their divergence")
    print(f"control {controls[0]}'s model against its own copy {duration_ratio:.2f} times slower: "
          f"{symmetric_kl(reference, slow):.1f} nats (the stroke group's median score here: "
          f"{by_hand.groupby('group')['kld'].median().get('stroke', float('nan')):.1f} nats)")

# %% [markdown]
# What the numbers say: the first is what a reach identical to a control's, only as slow as the median subject with
# stroke, scores against the original on an axis of seconds; the second is the median stroke score of this cell
# under the reading in use. On the subject-seconds axis of the `previous` reading, the first was as large as the
# stroke scores themselves (a control's FC model stretched 2.9 times scores hundreds of nats against itself, many
# times Table 1's stroke means): most of such a score is duration, and it says little about the shape of the
# movement. Over normalised time, the default reading's axis, the same copy scores 0 nats: $t$ removes the stretch
# by construction.

# %% [markdown]
# ## 3. The model sweep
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
    points,
    reading=chosen,
    random_state=ctx.seed,
    mc_samples=settings["mc_samples"],
    floor_subjects=floor_subjects(points, settings["floor_per_group"]),
    n_jobs=n_jobs,
    cache_dir=ctx.out_dir / "cache" / "subject_models",
)
print(f"models fitted now: {run.n_fitted}, loaded from the cache: {run.n_cached}")

# %% [markdown]
# The one call returns the same models, divergences and scores as section 2 for the worked cell (it reuses the fits
# from the cache), and the same for every other joint and target:

# %%
# NBVAL_CHECK_OUTPUT
lib_matrix = run.matrices[(worked_joint, worked_target)].loc[cell_subjects, controls]
lib_rows = run.scores[(run.scores["joint"] == worked_joint) & (run.scores["target"] == worked_target)].set_index("subject")
if chosen.method == "variational":
    assert np.allclose(lib_matrix.to_numpy(float), divergence, equal_nan=True), "KL matrix differs from section 2"
    assert np.allclose(lib_rows.loc[cell_subjects, "kld"], by_hand["kld"]), "scores differ from section 2"
print(f"run_kld_analysis, {worked_joint} to {worked_target}: the matrix and scores of section 2"
      f" ({chosen.method}; checked against the hand computation: {chosen.method == 'variational'})")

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
# In quick mode the range ends at 8, below the BIC minimum of most models: the table shows nearly all of them at the
# cap, and the mean K of the two groups (8.0 and 7.9) says nothing about the thesis's finding. In full mode
# (K = 2..30, `stgmm reproduce --only 04`) the same table says how many models reach their BIC minimum inside the
# range, and the line under it whether the models of subjects with stroke have more components.
# Without the floor, most fits of these data have a collapsed component at the pinned ends, and a rule that rejects
# such fits, not BIC, would decide K.

# %%
fig = plot_bic_curves(run.models, joint="EE")
ctx.save_figure(fig, "figure_bic_curves", caption="BIC against K of every EE model, and the selected K of all models")
plt.show()

# %% [markdown]
# ## 4. Trajectories and example models (Figures 6-8)
#
# One control subject and one subject with stroke (the one with the highest Biceps MAS grade among the first ones):
# elbow extension by time per target, and the EE model of each for the far-centre target, with its components
# (2 SD ellipses, line width by weight) and the GMR mean.

# %%
groups = points.drop_duplicates("subject").set_index("subject")["group"]
control_id = sorted(groups[groups == "control"].index)[0]
stroke_ids = sorted(groups[groups == "stroke"].index)
mas = subjects.set_index("subject_id")["mas_biceps"].reindex(stroke_ids).astype(str)
stroke_id = max(stroke_ids, key=lambda s: ({"0": 0, "1": 1, "1+": 1.5, "2": 2}.get(mas[s], 0), s))
# the example target: far centre if both example subjects have an EE model for it, else the first that both have
both = [t for t in ("FC", "NC", "FCL", "FIL") if {(control_id, "EE", t), (stroke_id, "EE", t)} <= set(run.models.models)]
example_target = both[0] if both else sorted(t for (_, j, t) in run.models.models if j == "EE")[0]
fig = plot_trajectories(points, {"control": control_id, "stroke": stroke_id}, joint="EE", reading=chosen)
ctx.save_figure(fig, "figure_6", caption="Elbow extension by time per target, a control subject (top) and a subject with stroke (bottom)")
plt.show()

# %%
axis_name = chosen.time_label()
for sid, output_id, who in ((stroke_id, "figure_7", "a subject with stroke"), (control_id, "figure_8", "a control subject")):
    if (sid, "EE", example_target) in run.models.models:
        fig = plot_gmm_example(run.models.get(sid, "EE", example_target), points, reading=chosen)
        ctx.save_figure(fig, output_id, caption=f"Elbow extension GMM example for {who} (scaled angle, {axis_name})")
        plt.show()

# %% [markdown]
# ## 5. KL matrices and nearest-neighbour scores (Figure 5)
#
# Rows: every subject; columns: the controls. A control's score is its minimum over the *other* controls, a stroke
# subject's its minimum over all controls (circles).

# %%
fig = plot_kl_matrix(run.matrices[("EE", example_target)], groups.to_dict(),
                                 title=f"EE, target {example_target}: symmetric KLD")
ctx.save_figure(fig, "figure_kl_matrix_ee", caption=f"Symmetric KLD between subjects' EE models, target {example_target}")
plt.show()

# %% [markdown]
# The circles of the stroke rows sit in few columns. The next cell counts, for every joint and target, how many
# different controls are the nearest neighbour of the subjects with stroke, and how often the most frequent one is:

# %%
# NBVAL_CHECK_OUTPUT
stroke_neighbours = run.scores[run.scores["group"] == "stroke"].groupby(["joint", "target"])["neighbour"]
shared = pd.DataFrame({"distinct neighbours": stroke_neighbours.nunique(),
                       "most frequent": stroke_neighbours.agg(lambda n: n.mode().iloc[0]),
                       "share of the most frequent": stroke_neighbours.agg(lambda n: n.value_counts(normalize=True).iloc[0])})
print("nearest controls of the subjects with stroke, per joint and target:")
print(shared.round(2).to_string())

# %% [markdown]
# In quick mode the subjects with stroke share a single nearest control in 7 of the 12 cells and have at most two
# per cell, the most frequent one taking 50 to 100 % of them (C01 in 6 of the 12 cells); with 13 controls
# in a full run a cell has more controls to choose from, and the table above, printed by that run, shows how
# concentrated its neighbours are. Each cell's stroke scores then measure the distance to one or two controls' models;
# section 2's Try-it shows how far they move without the shared one. The scores below are large for the same reason
# as in section 2, duration: the full run's mean of 123 nats for SA at the far-centre target, against the thesis's
# 36.0 (Table 1), falls to 4.5 nats over normalised time (`environment_docs/arm_model_and_angles.md`), and in quick
# mode the median of 97.6 falls to 2.7 nats.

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
# In quick mode the controls' mean scores lie between 4.4 and 93.9 nats, with four controls per cell and K capped at
# 8; in a full run of the calibrated cohort they come within a factor of 2 of the thesis's control rows of Table 1 in
# 9 of the 12 cells (`environment_docs/arm_model_and_angles.md`, "Calibration"). The means of the subjects with stroke
# lie far above the thesis's (15 to 77 nats): 44 to 783 nats here, 3.4 to 16 times the thesis's in a full run. The synthetic
# stroke reaches (the elbow held near its start angle, then a late extension) and the controls' reaches occupy
# different parts of the (time, scaled angle) plane, and the variational KL between narrow Gaussians that do not
# overlap grows with the square of their distance in units of their widths. Notebook 05 tests the group and target
# effects (`table_ch3_findings`). In a full run the EE KLD rises with the Biceps MAS only when MAS is read as a
# number (p = 0.044; p = 0.14 as a factor, the thesis's reading), and the thesis's absence of target effects is not
# shown: the stroke SA and SE scores vary strongly between targets.

# %%
fig = plot_kld_by_target(scores)
ctx.save_figure(fig, "figure_5", caption="KLD for EE, SA, SE per target for control subjects and subjects with stroke")
plt.show()

# %% [markdown]
# ## 6. How much of a score is approximation and fitting noise?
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

# %% [markdown]
# ### An approximation, not a bound
#
# Thesis 2.2.4 calls the approximations "lower bound approximations". A lower bound never exceeds what it bounds,
# yet the variational value lies above the Monte Carlo estimate for most score pairs: the next cell counts, per group,
# the pairs whose variational value is more than 5 % above the Monte Carlo value, more than 5 % below it, or within
# 5 % (the relative error of the table above). In quick mode it is above for 41 of the 48 control pairs and never
# more than 5 % below (one stroke pair of 48 is); notebook 01 shows pairs of mixtures where it falls below, so it is
# no upper bound either.

# %%
# NBVAL_CHECK_OUTPUT
sides = approx.assign(side=np.select([approx["rel_error"] > 0.05, approx["rel_error"] < -0.05],
                                     ["above Monte Carlo", "below Monte Carlo"], "within 5 %"))
print(pd.crosstab(sides["group"], sides["side"]).to_string())

# %% [markdown]
# **Try it.** Set `kl_method = "matched_bound"` (or `"product"`) in the parameter cell and rerun the notebook: the
# fits come from the cache, only the divergences are recomputed. Compare the median relative errors to Monte Carlo
# in the table above and the number of distinct nearest controls in section 5 with those of the default run.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex04_matched_bound_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): Goldberger's matched bound
#
# Another closed-form approximation compared by Hershey and Olsen replaces, for each component $f_a$ of P, the sum
# over Q's components by its best single match,
#
# $$m(a) = \arg\min_b \left[D(f_a\|g_b) - \ln\omega_b\right],\qquad
#   D_{match}(P\|Q) = \sum_a \pi_a\left[D(f_a\|g_{m(a)}) + \ln\frac{\pi_a}{\omega_{m(a)}}\right].$$
#
# Write `matched_bound_kl(p, q)`, in nats. You may use the library's `gaussian_kl_matrix(p, q)` (the matrix
# $D(f_a\|g_b)$, shape $(K_p, K_q)$) or `gaussian_kl_pairs` of section 2. The cell after yours compares your function
# with `kl(p, q, method="matched_bound")` on the small mixtures of section 2 and on every score pair of section 2's
# cell, after the case of two single Gaussians, where the matched bound is the exact divergence.
#
# <details><summary>Hint</summary>
#
# Subtract `np.log(q.weights)` from every row of the (K_p, K_q) matrix and take `np.argmin(..., axis=1)`: that is
# $m(a)$ for every $a$ at once. Pick $D(f_a\|g_{m(a)})$ with `pair_kl[np.arange(K_p), match]`, add
# $\ln\pi_a - \ln\omega_{m(a)}$, and weight the sum by $\pi_a$.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex04_matched_bound", "locked": false, "schema_version": 3, "solution": true, "task": false}
from stgmm_lib import gaussian_kl_matrix


def matched_bound_kl(p, q):
    """Goldberger's matched bound of D_KL(P || Q), in nats."""
    ### BEGIN SOLUTION
    pair_kl = gaussian_kl_matrix(p, q)
    match = np.argmin(pair_kl - np.log(q.weights)[None, :], axis=1)
    rows = np.arange(p.n_components)
    return float(np.sum(p.weights * (pair_kl[rows, match] + np.log(p.weights) - np.log(q.weights[match]))))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex04_matched_bound_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib import gaussian_kl
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    single_f = GMM([1.0], small_p.means[:1], small_p.covariances[:1])
    single_g = GMM([1.0], small_q.means[1:2], small_q.covariances[1:2])
    exact = gaussian_kl(single_f.means[0], single_f.covariances[0], single_g.means[0], single_g.covariances[0])
    assert np.isclose(matched_bound_kl(single_f, single_g), exact), (
        f"for single Gaussians the matched bound is the exact divergence {exact:.4g}, yours "
        f"{matched_bound_kl(single_f, single_g):.4g}: with one component each the weights' log ratio is 0")
    for name, (p, q) in checks.items():
        assert np.isclose(matched_bound_kl(p, q), kl(p, q, method="matched_bound"), rtol=1e-9, atol=1e-12), (
            f"{name}: {matched_bound_kl(p, q):.6g}, the library's {kl(p, q, method='matched_bound'):.6g}; the match "
            "m(a) minimises D(f_a||g_b) - ln ω_b, not the divergence alone")
    for row in by_hand.itertuples():
        p, q = cell_models[row.subject], cell_models[row.neighbour]
        assert np.isclose(matched_bound_kl(p, q), kl(p, q, method="matched_bound"), rtol=1e-9, atol=1e-12), (
            f"{row.subject} against {row.neighbour}: differs from kl(p, q, method='matched_bound')")
    print(f"matched_bound_kl matches the library on {len(checks) + len(by_hand)} pairs and the single-Gaussian case")

# %%
scores_file = save_scores(run, ctx.data_out / "ch3_kld_scores.csv")
if run.floor is not None:
    run.floor.to_csv(ctx.data_out / "ch3_kld_noise_floor.csv", index=False)
ctx.note(
    "## ST-GMM sweep and KLD scores\n"
    f"{len(summary)} models (K = {min(chosen.k_range)}..{max(chosen.k_range)} by BIC, "
    f"reading {chosen.name!r}: {chosen.label()}, method {chosen.method}); this run fitted {run.n_fitted} and loaded {run.n_cached} from the cache "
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
