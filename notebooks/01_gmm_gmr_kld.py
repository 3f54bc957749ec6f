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
# # 01 - Gaussian mixtures, regression and divergences (thesis section 2.2)
#
# The thesis models a movement as a **spatio-temporal Gaussian mixture model** (ST-GMM): every sample of every
# repetition is a point (normalised time, scaled joint angle), and a mixture of K bivariate Gaussians describes
# the cloud. Three tools are built on it:
#
# 1. **EM + BIC** (2.2.2) fits the mixture for K = 2..30 and keeps the K with the lowest BIC;
# 2. **Gaussian mixture regression** (2.2.3) turns the mixture into a mean trajectory with a variance band;
# 3. the **Kullback–Leibler divergence** (2.2.4) compares two subjects' mixtures; chapter 3 uses its
#    variational approximation as the movement-quality score.
#
# This notebook works through each on synthetic reaches shaped like the thesis's data (20 trials × 100 samples),
# checks a few-line teaching EM against the library, and shows numerically why four printed equations
# (2.2, 2.5, 2.6, 2.7) need correcting.
#
# | step | thesis | written out here | library |
# |---|---|---|---|
# | the component density and its normaliser | eq. 2.2 (erratum) | grid quadrature | `GMM.pdf` |
# | EM from a K-means start | 2.2.2 | `em_teaching`, 12 lines | `em_full`, `fit_gmm` |
# | BIC over K | eq. 2.4 | | `fit_gmm` |
# | GMR of one component, then of the mixture | eqs. 2.5-2.7 (errata) | Exercise 1 | `regress` |
# | KL divergence of two Gaussians, symmetric | eqs. 2.8-2.10 | Exercise 2 | `symmetric_kl` |
# | variational KL of two mixtures | 2.2.4 (Hershey and Olsen 2007) | `kl_variational_teaching` | `kl` |
#
# Prerequisites: the multivariate normal density, conditional distributions of a Gaussian, maximum likelihood;
# Bishop (2006), sections 2.3 and 9.2, covers all of it.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None
n_trials = 20
n_samples = 100

# %%
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy.stats import multivariate_normal
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from data_synth.toy_trials import reach_like_trials
from stgmm_lib import (
    GMM,
    conditional_components,
    em_full,
    figure_bic_sweep,
    figure_gmr_bands,
    fit_gmm,
    gaussian_kl,
    kl,
    kl_montecarlo,
    kmeans_init,
    regress,
    symmetric_kl,
)
from stgmm_lib.interactive import explore
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.thesis import gaussian_integral_on_grid, gmr_printed_forms

ctx = setup_notebook("01_gmm_gmr_kld", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
mc_samples = 20_000 if ctx.quick else 200_000
print(f"Monte Carlo samples: {mc_samples}")

# %% [markdown]
# **Try it.** Change the amount of data in the parameter cell and rerun down to the BIC figure. With `n_trials = 5`
# (500 samples) BIC selects K = 6 instead of 8; with `n_trials = 60` (6000 samples) it selects K = 9. The penalty
# $T \ln N$ grows only with the logarithm of the sample size while the log-likelihood grows with $N$, so more data
# support more components: K describes the data set as much as the movement, which is why chapter 3 fits every
# subject with the same number of trials and samples.

# %% [markdown]
# ## Thesis-like data
#
# `reach_like_trials` draws repeated minimum-jerk reaches of one joint with trial-to-trial variability in onset,
# duration, amplitude and a small overshoot, time normalised per trial to [0, 1] and the angle min–max scaled to
# [0, 1] (the "simple scaling" of section 2.2.2). Chapter 3 scales its angles to [−1, 1] instead (eq. 3.3). A
# change of scale changes the means and covariances by the same factor and every log-likelihood by a constant
# ($N\ln 2$ for one angle doubled), so the BIC of every K shifts alike; only the K-means start, which weighs time
# against angle, can differ. This notebook always uses these synthetic data (`data_dir` is
# not read); notebook 04 fits the same models to the chapter 3 recordings.

# %%
X, trial = reach_like_trials(n_trials, n_samples, random_state=ctx.seed, return_trials=True)
print(f"{X.shape[0]} samples from {n_trials} trials; columns: normalised time [0-1], scaled angle [0-1]")

# %% [markdown]
# ## Erratum of eq. 2.2: the normaliser
#
# The thesis prints the component density as
# $g(x) = \frac{1}{(2\pi)^{N+1/2}\sqrt{|\Sigma|}}\exp\{\dots\}$ for $N+1$ dimensions. The normaliser of a
# $D$-dimensional Gaussian is $(2\pi)^{D/2}$, i.e. $(2\pi)^{(N+1)/2}$. With the printed exponent the density
# does not integrate to one (grid quadrature, `stgmm_lib.thesis.errata.gaussian_integral_on_grid`):

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for n_space in (1, 2):
    rows.append(
        {
            "dimensions D = N+1": n_space + 1,
            "integral, printed (2pi)^(N+1/2)": round(gaussian_integral_on_grid(n_space, printed=True), 4),
            "integral, correct (2pi)^((N+1)/2)": round(gaussian_integral_on_grid(n_space, printed=False), 4),
        }
    )
print(pd.DataFrame(rows).to_string(index=False))

# %% [markdown]
# For the (time, angle) models (N = 1) every log-likelihood is shifted by $-\tfrac{N}{2}\ln 2\pi$ per sample.
# The shift is the same for every K, so the BIC's choice of K does not change, but the printed formula gives BIC
# values that no standard software reproduces, and densities compared across dimensions are off by powers of
# $2\pi$. The library uses the correct normaliser (it matches `scipy.stats.multivariate_normal`).

# %%
# NBVAL_CHECK_OUTPUT
shift_per_sample = 0.5 * 1 * np.log(2 * np.pi)
print(f"log-likelihood shift per sample with the printed normaliser (N = 1): {-shift_per_sample:.4f} nats")
print(f"BIC shift for {X.shape[0]} samples: {2 * shift_per_sample * X.shape[0]:.1f} (the same for every K)")
g_check = GMM([1.0], [X.mean(axis=0)], [np.cov(X.T)])
print("library density equals scipy's:", bool(np.allclose(g_check.pdf(X), multivariate_normal(X.mean(0), np.cov(X.T)).pdf(X))))

# %% [markdown]
# ## EM written out
#
# EM alternates two steps (Bishop 2006). The **E-step** computes the responsibility of each component for each
# point, $r_{nk} = w_k g(x_n|\mu_k,\Sigma_k) / \sum_j w_j g(x_n|\mu_j,\Sigma_j)$; the **M-step** re-estimates
# the weights, means and covariances as responsibility-weighted averages. Starting values come from K-means,
# as in the thesis (Guenter et al. 2007). Here is the whole algorithm in a few lines, run for a fixed number of
# iterations and compared with the library's vectorised EM and with scikit-learn's `GaussianMixture`
# started from the same K-means solution:

# %%
def em_teaching(X, weights, means, covs, n_iter, reg=1e-6):
    """Plain EM for a full-covariance GMM: one E-step and one M-step per iteration."""
    K, d = means.shape
    for _ in range(n_iter):
        dens = np.column_stack([weights[k] * multivariate_normal(means[k], covs[k]).pdf(X) for k in range(K)])
        r = dens / dens.sum(axis=1, keepdims=True)  # E-step
        nk = r.sum(axis=0)  # M-step
        weights = nk / len(X)
        means = (r.T @ X) / nk[:, None]
        covs = np.stack([(r[:, k, None] * (X - means[k])).T @ (X - means[k]) / nk[k] + reg * np.eye(d) for k in range(K)])
    loglik = np.log(sum(weights[k] * multivariate_normal(means[k], covs[k]).pdf(X) for k in range(K))).sum()
    return weights, means, covs, loglik


K_demo, n_iter = 6, 25
labels = kmeans_init(X, K_demo, random_state=ctx.seed)
resp0 = np.eye(K_demo)[labels]
w0 = resp0.mean(axis=0)
mu0 = resp0.T @ X / resp0.sum(axis=0)[:, None]
cov0 = np.stack([np.cov(X[labels == k].T, bias=True) + 1e-6 * np.eye(2) for k in range(K_demo)])

w_t, mu_t, cov_t, ll_t = em_teaching(X, w0, mu0, cov0, n_iter)
lib = em_full(X, w0, mu0, cov0, tol=0.0, max_iter=n_iter)  # tol = 0: exactly n_iter iterations
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ConvergenceWarning)
    sk = GaussianMixture(K_demo, weights_init=w0, means_init=mu0, precisions_init=np.linalg.inv(cov0), tol=0.0, max_iter=n_iter).fit(X)

diffs = pd.DataFrame(
    {
        "library EM": [
            np.abs(lib.gmm.weights - w_t).max(),
            np.abs(lib.gmm.means - mu_t).max(),
            np.abs(lib.gmm.covariances - cov_t).max(),
            abs(lib.log_likelihood - ll_t),
        ],
        "scikit-learn": [
            np.abs(sk.weights_ - w_t).max(),
            np.abs(sk.means_ - mu_t).max(),
            np.abs(sk.covariances_ - cov_t).max(),
            abs(sk.score(X) * len(X) - ll_t),
        ],
    },
    index=["weights", "means", "covariances", "log-likelihood"],
)
print(f"max |difference| from the teaching EM after {n_iter} iterations (K = {K_demo}):")
print(diffs.map(lambda v: f"{v:.1e}").to_string())

# %%
# NBVAL_CHECK_OUTPUT
assert (diffs.to_numpy() < 1e-8).all(), "the teaching EM differs from the library's or scikit-learn's"
print("teaching EM, library EM and scikit-learn agree to 1e-8:", bool((diffs.to_numpy() < 1e-8).all()))
print(f"log-likelihood after {n_iter} iterations: {ll_t:.2f}")

# %% [markdown]
# The library's `em_full` is the same algorithm with the E-step computed for all components at once (log
# densities and `logsumexp`, so that no density underflows), and scikit-learn's `GaussianMixture` is a third,
# independent implementation: all three agree to rounding error, iteration by iteration.
#
# **Try it.** In the cell that sets `K_demo, n_iter = 6, 25`, set `n_iter = 200`. The three still agree (to 1e-12),
# and the log-likelihood printed above rises from 3009.95 to 3025.90: EM never lowers it, and 25 iterations were
# not yet at a maximum.

# %% [markdown]
# ## BIC over K (eq. 2.4)
#
# $\mathrm{BIC} = -2L + T\ln N$ with the number of free parameters of a full-covariance mixture in $D$
# dimensions $T = (K-1) + KD + KD(D+1)/2$ (weights, means, covariances; 6K − 1 for time + angle).
# `fit_gmm` fits K = 2..30 as in section 3.5 and returns the criterion per K. EM for each K is started three
# times (from K-means and from two k-means++ seedings) and the best run kept. Two things make the sweep fast
# enough for the ~350 models of chapter 3: the EM is vectorised over components, and the sweep stops once the
# BIC has not improved for six consecutive K (the evaluated K are listed; `benchmarks/bench_core.py` measures
# the speed-up and checks that the selected BIC is no worse than a plain scikit-learn loop).
#
# The likelihood of a mixture has no maximum: a component placed on a few coinciding samples gains density
# without limit. The chapter-3 data have such point masses by construction (eq. 3.3 pins every trial's extremes at
# exactly -1 and +1, and all trials share one time grid). `fit_gmm` therefore keeps every covariance above a floor
# at the data's resolution (`covariance_floor`: by default 1 % of each dimension's standard deviation, or a given
# resolution such as a sampling interval), so every fit is a proper maximum and K is the lowest BIC. The result
# records the lowest-BIC K, the K selected and why they differ (they differ only when a fit is invalid: a K the data
# cannot support, or a component lighter than an optional `min_weight`), and warns when the selected K is the top
# of the range, where BIC might still fall. On these synthetic reaches the floor never binds; on the chapter-3 data
# it does, and notebook 04 shows what that changes: every model's K is then the lowest BIC.

# %%
# NBVAL_CHECK_OUTPUT
fit = fit_gmm(X, k_range=range(2, 31), criterion="bic", random_state=ctx.seed)
print(f"selected K = {fit.k}, BIC = {fit.scores[fit.k]:.1f}")
print(f"evaluated K = {fit.scores.index.min()}..{fit.scores.index.max()} ({len(fit.scores)} fits)")
print(f"lowest-BIC K = {fit.k_lowest}, selected by: {fit.selected_by}, at an end of the range: {fit.at_edge or 'no'}")
print(f"covariance floor (variances): time {fit.floor[0]:.2e}, angle {fit.floor[1]:.2e}; every fit valid: {bool(fit.valid.all())}")
print(fit.scores.round(1).to_frame().T.to_string())

# %% [markdown]
# The figure: every sample coloured by its trial, the 2-SD ellipse of every component of the selected mixture
# (line width grows with the component's weight), and the criterion over K with its minimum.

# %%
fig = figure_bic_sweep(X, trial, fit.gmm, fit.scores)
ctx.save_figure(fig, "figure_bic_sweep", caption="Synthetic reach data with the BIC-selected GMM, and BIC over K (section 2.2.2).")
plt.show()

# %% [markdown]
# **Try it.** In the `fit_gmm` line above, set `criterion="aic"`. AIC penalises a parameter by 2 instead of
# $\ln N = 7.6$, and it selects K = 18 instead of 8. The GMR mean hardly changes (its RMSE in the table further down
# stays at 0.069), but the eq. 2.7 band narrows: it then holds 56 % of the samples instead of 78 %, since more
# components share each time. Setting `k_range=range(2, 7)` instead selects K = 6 at the top of the range, and
# `fit_gmm` warns that BIC might fall further.

# %% [markdown]
# ## Gaussian mixture regression and the errata of eqs. 2.5–2.7
#
# Conditioning each component on time gives a line in time (the printed eq. 2.5 corrected):
#
# $$\hat\xi_{s,i} = \mu_{s,i} + \Sigma_{st,i}\,\Sigma_{t,i}^{-1}(\xi_t-\mu_{t,i}),\qquad
#   \hat\Sigma_{s,i} = \Sigma_{s,i} - \Sigma_{st,i}\,\Sigma_{t,i}^{-1}\,\Sigma_{ts,i}.$$
#
# The thesis prints $(\Sigma_{st,i})^{-1}$ in the mean (so the slope is always 1 in the single-angle case) and a
# **plus** in the covariance (so the conditional variance exceeds the marginal one). The responsibilities of
# eq. 2.6 must include the mixing weights, $r_i = w_i\,p(\xi_t|i) / \sum_j w_j\,p(\xi_t|j)$; the printed
# version drops them. Eq. 2.7 mixes the component variances as $\sum_i r_i^2\hat\Sigma_{s,i}$ (the variance of a
# weighted sum of independent estimates, after Calinon et al.). The variance of the conditional distribution
# itself follows from the law of total variance,
# $\sum_i r_i(\hat\Sigma_{s,i} + (\hat\xi_{s,i}-\hat\xi_s)^2)$. `regress` offers both: `covariance="total"` and
# `covariance="calinon"`.

# %%
t_grid = np.linspace(0, 1, 201)
mean_total, cov_total = regress(fit.gmm, t_grid, covariance="total")
_, cov_calinon = regress(fit.gmm, t_grid, covariance="calinon")
sd_total, sd_calinon = np.sqrt(cov_total[:, 0, 0]), np.sqrt(cov_calinon[:, 0, 0])

fig = figure_gmr_bands(X, t_grid, mean_total[:, 0], sd_total, sd_calinon, k=fit.k)
ctx.save_figure(fig, "figure_gmr_bands", caption="GMR mean with ±2 SD bands from the law of total variance and from eq. 2.7, and the conditional SD against the data's spread.")
plt.show()

# %% [markdown]
# **Move it.** In JupyterLab the cell below shows two sliders (a batch run, the book and a kernel without ipywidgets
# draw the defaults): K refits the mixture with that many components, and the query time $\xi_t$ marks where the
# regression is read off. Few components give a coarse mean and a wide band; near the BIC choice the mean follows
# the reach; many components start to follow single trials and the band narrows.

# %%
def draw_gmr(K, t_query):
    model = fit_gmm(X, k_range=[K], random_state=ctx.seed).gmm
    mean_k, cov_k = regress(model, t_grid, covariance="total")
    _, cal_k = regress(model, t_grid, covariance="calinon")
    fig = figure_gmr_bands(X, t_grid, mean_k[:, 0], np.sqrt(cov_k[:, 0, 0]), np.sqrt(cal_k[:, 0, 0]), k=K)
    at, var = regress(model, np.array([t_query]), covariance="total")
    fig.axes[0].axvline(t_query, color="k", lw=0.8, ls=":")
    print(f"K = {K}: at t = {t_query:.2f} the GMR mean is {at[0, 0]:.3f} ± {2 * np.sqrt(var[0, 0, 0]):.3f} (2 SD)")
    plt.show()


explore(draw_gmr, K=(2, 20, 1, int(fit.k)), t_query=(0.0, 1.0, 0.05, 0.5))

# %% [markdown]
# The numbers behind the figure, one erratum at a time. `stgmm_lib.thesis.errata.gmr_printed_forms` is GMR for one
# input and one output written out with switches for the printed forms; with every switch on "correct" it
# equals the library's `regress`. For each variant: how well the mean follows the samples, how far it is from the correct mean, the
# average band width, and the share of samples inside the ±2 SD band (a calibrated Gaussian band holds about
# 95 %).

# %%
t_obs, s_obs = X[:, 0], X[:, 1]
m_ref, c_ref = regress(fit.gmm, t_obs, covariance="total")
m_cal, c_cal = regress(fit.gmm, t_obs, covariance="calinon")
m_v, v_v = gmr_printed_forms(fit.gmm, t_obs)
m_vc, v_vc = gmr_printed_forms(fit.gmm, t_obs, mixing="calinon")
print("gmr_printed_forms with the corrected equations equals regress (total / calinon):",
      bool(np.allclose(m_v, m_ref[:, 0]) and np.allclose(v_v, c_ref[:, 0, 0]) and np.allclose(v_vc, c_cal[:, 0, 0])))

variants = {
    "corrected 2.5-2.6, total variance (kit default)": {},
    "eq. 2.5 mean as printed ((Sigma_st)^-1)": {"printed_mean": True},
    "eq. 2.5 covariance as printed (+)": {"printed_var": True},
    "eq. 2.6 as printed (no weights)": {"weights": False},
    "eq. 2.7 mixing (sum r^2 Sigma)": {"mixing": "calinon"},
    "all as printed (2.5, 2.6, 2.7)": {"printed_mean": True, "printed_var": True, "weights": False, "mixing": "calinon"},
}
rows = {}
for name, switches in variants.items():
    m, v = gmr_printed_forms(fit.gmm, t_obs, **switches)
    sd = np.sqrt(v)
    rows[name] = {
        "RMSE of the mean": np.sqrt(np.mean((s_obs - m) ** 2)),
        "max |mean - corrected mean|": np.abs(m - m_ref[:, 0]).max(),
        "mean SD": sd.mean(),
        "share inside ±2 SD": np.mean(np.abs(s_obs - m) <= 2 * sd),
    }
summary = pd.DataFrame(rows).T
cond_var = fit.gmm.covariances[:, 1, 1] - fit.gmm.covariances[:, 1, 0] ** 2 / fit.gmm.covariances[:, 0, 0]
printed_var = fit.gmm.covariances[:, 1, 1] + fit.gmm.covariances[:, 1, 0] ** 2 / fit.gmm.covariances[:, 0, 0]

# %%
# NBVAL_CHECK_OUTPUT
print("all values in units of the scaled angle [0-1]")
print(summary.round(3).to_string())
ratio = printed_var / cond_var
print(f"per-component variance, printed (+) / correct (-): median {np.median(ratio):.1f}, largest {ratio.max():.1f}")

# %% [markdown]
# What the numbers show on this reach:
#
# * **eq. 2.5, mean.** With $(\Sigma_{st})^{-1}$ every component predicts a line of slope one in time whatever
#   its orientation. The components are narrow in time, so the damage is limited to where the true slope is far
#   from one (the steep middle of the reach and the flat start and end), but the mean is no longer the
#   conditional expectation.
# * **eq. 2.5, covariance.** The plus sign adds the explained part $\Sigma_{st}^2/\Sigma_t$ instead of removing
#   it: the per-component variance is inflated by the factor printed above, most for the elongated components
#   on the steep part of the reach, and the band is too wide.
# * **eq. 2.6.** Without the weights a light component that shares a time with a heavy one pulls the mean
#   towards itself (a small shift on this reach, larger when weights are very unequal).
# * **eq. 2.7.** $\sum_i r_i^2\hat\Sigma_i$ leaves out the spread between the component means and shrinks where
#   components share a time ($\sum_i r_i^2 < 1$), so its band holds far fewer than 95 % of the samples. The
#   total-variance band is the covariance of the conditional distribution that the mixture itself defines.
#
# **Try it.** Refit with three components only: in the `fit_gmm` line of the BIC section set `k_range=[3]` and run
# down to here. With fewer, wider components less of each time is shared, $\sum_i r_i^2$ is nearer 1, and the
# eq. 2.7 band holds 94 % of the samples instead of 78 % (the total-variance band 97 %), at the price of a mean that
# follows the samples slightly less well (RMSE 0.071 instead of 0.069).

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex01_gmr_component_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): GMR for one component
#
# Write `component_conditional(mean, cov, t)`. For one bivariate component with mean $\mu = (\mu_t, \mu_s)$ and
# covariance
# $\Sigma = \begin{pmatrix}\Sigma_t & \Sigma_{ts}\\ \Sigma_{st} & \Sigma_s\end{pmatrix}$
# (time first, angle second) it returns the conditional mean $\hat\xi_s(t)$ at the times `t` (an array, same
# shape as `t`) and the conditional variance $\hat\Sigma_s$ (a number), both from eq. 2.5 as corrected above.
# Use plain numpy. The cell after yours checks your function against the library's `conditional_components` and
# `regress` on every component of the model fitted above, after checking, in this order, the shape of the mean,
# that conditioning never increases the variance (the printed plus sign would), the slope of the mean in time and
# its value at $t = \mu_t$; each failed check says what to look at.
#
# <details><summary>Hint</summary>
#
# Time is entry 0 and the angle entry 1, so $\Sigma_t$ is `cov[0, 0]`, $\Sigma_{st}$ is `cov[1, 0]` and $\Sigma_s$
# is `cov[1, 1]`. In one dimension the matrix products are products of numbers: the gain
# $\Sigma_{st}\Sigma_t^{-1}$ is one division, the mean is a straight line in `t` (numpy applies
# `mean[1] + gain * (t - mean[0])` to the whole array), and the variance is $\Sigma_s$ minus the gain times
# $\Sigma_{ts}$. Return the variance as a `float`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex01_gmr_component", "locked": false, "schema_version": 3, "solution": true, "task": false}
def component_conditional(mean, cov, t):
    """Conditional mean (shape of t) and variance (float) of the angle given time for one component."""
    ### BEGIN SOLUTION
    gain = cov[1, 0] / cov[0, 0]
    cond_mean = mean[1] + gain * (np.asarray(t, dtype=float) - mean[0])
    cond_var = float(cov[1, 1] - gain * cov[0, 1])
    ### END SOLUTION
    return cond_mean, cond_var


# %% nbgrader={"grade": true, "grade_id": "ex01_gmr_component_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    _, lib_cond_cov, _ = conditional_components(fit.gmm)
    for i in range(fit.gmm.n_components):
        mean_i, cov_i = fit.gmm.means[i], fit.gmm.covariances[i]
        my_mean, my_var = component_conditional(mean_i, cov_i, t_grid)
        assert np.shape(my_mean) == t_grid.shape, (
            f"component {i}: the mean has shape {np.shape(my_mean)}, t has {t_grid.shape}: compute it from the array t")
        assert 0 < my_var <= cov_i[1, 1], (
            f"component {i}: variance {my_var:.3g}, but the angle's own variance is {cov_i[1, 1]:.3g}, and conditioning "
            "must not increase it: look at the sign in Σ_s − Σ_st Σ_t⁻¹ Σ_ts (the thesis prints +)")
        slope, gain = np.polyfit(t_grid, my_mean, 1)[0], cov_i[1, 0] / cov_i[0, 0]
        assert np.isclose(slope, gain), (
            f"component {i}: your mean changes by {slope:.3g} per unit of time, eq. 2.5 by Σ_st / Σ_t = {gain:.3g}: look "
            "at what multiplies (t − μ_t) (the thesis prints (Σ_st)⁻¹)")
        at_centre = component_conditional(mean_i, cov_i, np.array([mean_i[0]]))[0][0]
        assert np.isclose(at_centre, mean_i[1]), (
            f"component {i}: at t = μ_t the conditional mean must be μ_s = {mean_i[1]:.3g}, yours is {at_centre:.3g}: "
            "look at the offset, μ_s, and at which entry of the mean is time")
        lib_mean, _ = regress(GMM([1.0], [mean_i], [cov_i]), t_grid)
        assert np.allclose(my_mean, lib_mean[:, 0]), f"component {i}: the conditional mean differs from the library's regress"
        assert np.isclose(my_var, lib_cond_cov[i, 0, 0]), f"component {i}: the variance differs from conditional_components"
    print(f"component_conditional matches the library on all {fit.gmm.n_components} components")

# %%
_ = ctx.note(
    "**Errata of section 2.2**\n\n"
    "- Eq. 2.2: the normaliser is printed as (2π)^(N+1/2); for N+1 dimensions it is (2π)^((N+1)/2). "
    "With the printed form a 2-D density integrates to "
    f"{gaussian_integral_on_grid(1, printed=True):.3f} instead of 1 (a constant BIC shift, so the selected K is unaffected).\n"
    "- Eq. 2.5: the printed mean uses (Σ_st)^-1 instead of (Σ_t)^-1 and the conditional covariance has + instead of −; "
    "the kit uses Σ_s − Σ_st Σ_t^-1 Σ_ts.\n"
    "- Eq. 2.6: the responsibilities must include the mixing weights w_i.\n"
    f"- Eq. 2.7: Σ r_i² Σ_i is not the conditional variance; on the synthetic reach its ±2 SD band holds "
    f"{summary.loc['eq. 2.7 mixing (sum r^2 Sigma)', 'share inside ±2 SD']:.1%} of the samples against "
    f"{summary.iloc[0]['share inside ±2 SD']:.1%} for the law of total variance "
    "(the kit's default, `covariance=\"total\"`; eq. 2.7 is `covariance=\"calinon\"`).\n"
    "- Eq. 2.10 (symmetric KL) is the average of both directions; `symmetric_kl` implements it so."
)

# %% [markdown]
# ## KL divergence between mixtures (eqs. 2.8–2.10)
#
# Chapter 3 scores a subject by the KL divergence between their ST-GMM and the nearest control's, computed with
# the **variational approximation** of Hershey and Olsen (2007). Without a closed form for mixtures, the
# reference is a **Monte Carlo** estimate: sample from P and average $\log p(x) - \log q(x)$ (unbiased, with a
# standard error). The other approximations compared by Hershey and Olsen are Goldberger's **matched bound**
# (match each component of P with one of Q) and the **product** approximation (Gaussian overlap integrals).
#
# The synthetic subjects below: three controls and one more variable, noisier, stroke-like subject, each with
# its own BIC-selected model.

# %%
subjects = {
    "control 1": reach_like_trials(n_trials, n_samples, random_state=ctx.seed + 11),
    "control 2": reach_like_trials(n_trials, n_samples, random_state=ctx.seed + 12),
    "control 3": reach_like_trials(n_trials, n_samples, random_state=ctx.seed + 13),
    "stroke-like": reach_like_trials(n_trials, n_samples, random_state=ctx.seed + 14, noise=0.02, variability=2.5),
}
models = {name: fit_gmm(data, random_state=ctx.seed).gmm for name, data in subjects.items()}
pairs = [("control 1", "control 2"), ("control 2", "control 1"), ("control 1", "control 3"), ("control 2", "control 3"),
         ("control 1", "stroke-like"), ("stroke-like", "control 1")]
rows = {}
for a, b in pairs:
    p, q = models[a], models[b]
    mc, se = kl_montecarlo(p, q, n_samples=mc_samples, random_state=ctx.seed)
    row = {"K_p": p.n_components, "K_q": q.n_components, "monte_carlo": mc, "monte_carlo_se": se}
    for method in ("variational", "matched_bound", "product"):
        row[method] = kl(p, q, method=method)
    row["variational / monte_carlo"] = row["variational"] / mc
    rows[f"{a} -> {b}"] = row
kl_table = pd.DataFrame(rows).T
kl_table[["K_p", "K_q"]] = kl_table[["K_p", "K_q"]].astype(int)
_ = ctx.save_table(kl_table.round(4), "table_kl_approximations",
                   caption="D_KL(P||Q) [nats] between synthetic subjects' ST-GMMs: Monte Carlo (with standard error) and three closed-form approximations.",
                   data_source="synthetic")

# %%
# NBVAL_CHECK_OUTPUT
print(kl_table.round(2).to_string())

# %%
# NBVAL_CHECK_OUTPUT
ratios = kl_table["variational / monte_carlo"]
print(f"variational / Monte Carlo: from {ratios.min():.2f} to {ratios.max():.2f}; "
      f"above 2x for {int((ratios > 2).sum())} of {len(ratios)} pairs")
print("matched bound above the variational value for every pair:", bool((kl_table["matched_bound"] >= kl_table["variational"]).all()))
ctx.note(
    "**KL approximations on time + angle mixtures** (table_kl_approximations): the variational value is "
    f"{ratios.min():.2f}x to {ratios.max():.2f}x the Monte Carlo estimate over {len(ratios)} synthetic subject pairs; "
    "it is a score, not an estimate of the divergence."
)
for method in ("variational", "monte_carlo"):
    healthy, stroke = kl_table.loc["control 1 -> control 2", method], kl_table.loc["control 1 -> stroke-like", method]
    print(f"{method}: control 1 is closer to {'control 2' if healthy < stroke else 'the stroke-like subject'}"
          f" ({healthy:.2f} vs {stroke:.2f})")

# %% [markdown]
# **The variational approximation written out.** KL divergence is defined as an expectation (eq. 2.8) or an
# integral (eq. 2.9),
#
# $$D_{KL}(P\,\|\,Q) = E_P[\log p(x) - \log q(x)] = \int p(x)\,\log\frac{p(x)}{q(x)}\,dx,$$
#
# which has no closed form when $p = \sum_a \pi_a f_a$ and $q = \sum_b \omega_b g_b$ are mixtures. Hershey and Olsen
# (2007) bound $\log p$ and $\log q$ with variational weights and obtain an approximation built only from the
# closed-form divergences between single components (Exercise 2 writes those out):
#
# $$D_{var}(P\,\|\,Q) = \sum_a \pi_a \log
#   \frac{\sum_{a'} \pi_{a'}\, e^{-D_{KL}(f_a\|f_{a'})}}{\sum_b \omega_b\, e^{-D_{KL}(f_a\|g_b)}}.$$
#
# It is exact for single Gaussians and zero for $P = Q$, but it is not a bound. In a few lines, against the
# library's `kl` on every pair of the table:

# %%
def kl_variational_teaching(p, q):
    """Hershey-Olsen variational approximation of D_KL(P || Q) between two GMMs, in nats."""
    d_pp = np.array([[gaussian_kl(p.means[a], p.covariances[a], p.means[b], p.covariances[b])
                      for b in range(p.n_components)] for a in range(p.n_components)])
    d_pq = np.array([[gaussian_kl(p.means[a], p.covariances[a], q.means[b], q.covariances[b])
                      for b in range(q.n_components)] for a in range(p.n_components)])
    numerator = np.exp(-d_pp) @ p.weights  # sum over a' of pi_a' exp(-D(f_a || f_a')), one per a
    denominator = np.exp(-d_pq) @ q.weights  # sum over b of omega_b exp(-D(f_a || g_b))
    return float(p.weights @ np.log(numerator / denominator))


teaching_kl = {f"{a} -> {b}": kl_variational_teaching(models[a], models[b]) for a, b in pairs}
assert np.allclose(list(teaching_kl.values()), kl_table["variational"].to_numpy(), rtol=1e-10), "differs from kl"
assert abs(kl_variational_teaching(models["control 1"], models["control 1"])) < 1e-12, "D(P || P) must be 0"
print(f"the few lines equal the library's variational KL on all {len(pairs)} pairs")

# %% [markdown]
# The library computes the same sums in log space (`logsumexp`): with well separated components
# $e^{-D}$ underflows to zero and the few lines above would take the logarithm of 0.
#
# On these time + angle mixtures the variational value can be **several times the Monte Carlo value** between
# two healthy subjects, and it can also fall below it. The reason is geometric: BIC tiles the thin reach curve
# with elongated, overlapping components. Two subjects' mixtures describe nearly the same curve with
# components placed differently along it, so many pairs of components have a large Gaussian KL even though the
# two densities are close, and the variational formula, built from these pairwise divergences, inherits the
# inflation. It is largest when Q tiles the curve with more, narrower components than P (compare the K
# columns). The matched bound is larger still in these examples, and the product approximation does not track
# Monte Carlo either (it can be far below). Here the approximation error is even large enough to change the
# order of the directed divergences: by the variational $D(P\|Q)$ control 1 is further from control 2 than from
# the stroke-like subject, by Monte Carlo it is the other way round. The variational KL is the score chapter 3
# reports; when the size of a divergence matters, `method="montecarlo"` (with its standard error) is the reference.
#
# Eq. 2.10 symmetrises by averaging the two directions:

# %%
# NBVAL_CHECK_OUTPUT
for a, b in [("control 1", "control 2"), ("control 1", "stroke-like")]:
    p, q = models[a], models[b]
    sym = symmetric_kl(p, q, method="variational")
    both = (kl(p, q), kl(q, p))
    print(f"{a} vs {b}: D(P||Q) = {both[0]:.3f}, D(Q||P) = {both[1]:.3f}, symmetric (eq. 2.10, average) = {sym:.3f}")

# %% [markdown]
# The symmetric score, the one chapter 3 uses, keeps the order in this example: control 1 is closer to control 2
# than to the stroke-like subject both by the symmetric variational value and by the average of the two Monte Carlo
# directions in the table. Averaging does not repair the approximation in general, though.
#
# **Try it.** Make the stroke-like subject differ only by noise: in the cell that builds `subjects`, set
# `variability=1.0` for it (as the controls) and keep `noise=0.02`. Its symmetric variational score against control 1
# falls from 2.21 to 0.98, below the 1.09 between the two controls, so by the score it is now the closer one, while
# Monte Carlo still puts it further away (directed values of 0.38 and about 0.8 against 0.34 and 0.28).

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex01_symmetric_kl_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): the symmetric KL divergence of two Gaussians
#
# Between two single Gaussians $f = \mathcal N(\mu_f, \Sigma_f)$ and $g = \mathcal N(\mu_g, \Sigma_g)$ in $D$
# dimensions the KL divergence has a closed form, the building block of every approximation above:
#
# $$D_{KL}(f\,\|\,g) = \frac12\left[\operatorname{tr}\left(\Sigma_g^{-1}\Sigma_f\right)
#   + (\mu_g-\mu_f)^\top\Sigma_g^{-1}(\mu_g-\mu_f) - D + \ln\frac{|\Sigma_g|}{|\Sigma_f|}\right].$$
#
# Write `symmetric_gaussian_kl(mean_f, cov_f, mean_g, cov_g)`, the symmetric divergence of eq. 2.10 (the average of
# the two directions), in nats. For single Gaussians the variational approximation is exact, so the cell after
# yours checks first that $D(f, f) = 0$, then a one-dimensional case you can work out by hand, then compares your
# function with the library's `symmetric_kl` of two one-component mixtures (pairs of components of the control 1
# model).
#
# <details><summary>Hint</summary>
#
# Write the one-way divergence $D_{KL}(f\,\|\,g)$ first, as a small function inside yours, with
# `np.linalg.inv`, `np.trace` and `np.linalg.slogdet` (its second value is $\ln|\Sigma|$); $D$ is the length of
# the mean. Then return the average of `one_way(f, g)` and `one_way(g, f)`. For $f = \mathcal N(0, 1)$ and
# $g = \mathcal N(1, 4)$ the two directions are $(\tfrac14 + \tfrac14 - 1 + \ln 4)/2 \approx 0.443$ and
# $(4 + 1 - 1 - \ln 4)/2 \approx 1.307$.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex01_symmetric_kl", "locked": false, "schema_version": 3, "solution": true, "task": false}
def symmetric_gaussian_kl(mean_f, cov_f, mean_g, cov_g):
    """Symmetric KL divergence (eq. 2.10) of two Gaussians, in nats."""
    ### BEGIN SOLUTION
    def one_way(m0, s0, m1, s1):
        s1_inv = np.linalg.inv(s1)
        diff = np.asarray(m1) - np.asarray(m0)
        log_det_ratio = np.linalg.slogdet(s1)[1] - np.linalg.slogdet(s0)[1]
        return 0.5 * (np.trace(s1_inv @ s0) + diff @ s1_inv @ diff - len(diff) + log_det_ratio)

    return 0.5 * (one_way(mean_f, cov_f, mean_g, cov_g) + one_way(mean_g, cov_g, mean_f, cov_f))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex01_symmetric_kl_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    g1 = models["control 1"]
    same = symmetric_gaussian_kl(g1.means[0], g1.covariances[0], g1.means[0], g1.covariances[0])
    assert abs(same) < 1e-9, (
        f"D(f, f) = {same:.3g}, it must be 0: with f = g the trace term is D, the mean term 0 and the log ratio 0; "
        "check each of the three")
    # 1-D: N(0, 1) and N(1, 4): D(f||g) = (1/4 + 1/4 - 1 + ln 4) / 2, D(g||f) = (4 + 1 - 1 - ln 4) / 2
    one_way = (0.25 + 0.25 - 1 + np.log(4)) / 2, (4 + 1 - 1 - np.log(4)) / 2
    mine_1d = symmetric_gaussian_kl(np.zeros(1), np.eye(1), np.ones(1), 4 * np.eye(1))
    assert not np.isclose(mine_1d, one_way[0]) and not np.isclose(mine_1d, one_way[1]), (
        f"N(0, 1) against N(1, 4): {mine_1d:.4f} is one direction only; eq. 2.10 averages D(f||g) and D(g||f)")
    assert np.isclose(mine_1d, np.mean(one_way)), (
        f"N(0, 1) against N(1, 4): {mine_1d:.4f} instead of {np.mean(one_way):.4f} (by hand in the comment above): "
        "check that the trace uses the inverse of the second covariance and the log ratio |Σ_g| / |Σ_f|")
    for i, j in [(0, 1), (0, g1.n_components - 1), (1, g1.n_components // 2)]:
        f_i = GMM([1.0], [g1.means[i]], [g1.covariances[i]])
        g_j = GMM([1.0], [g1.means[j]], [g1.covariances[j]])
        mine = symmetric_gaussian_kl(g1.means[i], g1.covariances[i], g1.means[j], g1.covariances[j])
        swapped = symmetric_gaussian_kl(g1.means[j], g1.covariances[j], g1.means[i], g1.covariances[i])
        assert np.isclose(mine, swapped), f"components {i} and {j}: {mine:.4g} one way, {swapped:.4g} the other"
        assert np.isclose(mine, symmetric_kl(f_i, g_j)), (
            f"components {i} and {j} of control 1: {mine:.4g}, the library's symmetric_kl {symmetric_kl(f_i, g_j):.4g}; "
            "in two dimensions check the mean term (μ_g − μ_f)ᵀ Σ_g⁻¹ (μ_g − μ_f)")
    print("symmetric_gaussian_kl matches the library and the case worked out by hand")
