"""Tests of stgmm_lib.mixture: the GMM class, the EM/BIC sweep and its validation."""

import pickle

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture
from scipy.stats import multivariate_normal

from data_synth.toy_trials import reach_like_trials
from stgmm_lib.mixture import GMM, em_full, fit_gmm, find_degenerate, information_criterion, kmeans_init, n_parameters


def three_component_gmm() -> GMM:
    return GMM(
        [0.3, 0.5, 0.2],
        [[0.0, 0.0], [4.0, 1.0], [1.0, 5.0]],
        [[[1.0, 0.3], [0.3, 0.5]], [[0.6, -0.2], [-0.2, 0.8]], [[0.4, 0.0], [0.0, 0.4]]],
    )


def test_logpdf_matches_scipy():
    g = three_component_gmm()
    x = np.random.default_rng(1).normal(size=(50, 2)) * 3
    ref = sum(w * multivariate_normal(m, c).pdf(x) for w, m, c in zip(g.weights, g.means, g.covariances, strict=True))
    np.testing.assert_allclose(g.pdf(x), ref, rtol=1e-12)
    np.testing.assert_allclose(g.logpdf(x), np.log(ref), rtol=1e-12)
    np.testing.assert_allclose(g.responsibilities(x).sum(axis=1), 1.0)


def test_gmm_is_immutable_and_reports_shape():
    g = three_component_gmm()
    assert (g.n_components, g.dim) == (3, 2)
    with pytest.raises(ValueError):
        g.means[0, 0] = 1.0
    with pytest.raises(AttributeError):
        g.weights = np.ones(3) / 3
    copy = pickle.loads(pickle.dumps(g))
    assert not copy.covariances.flags.writeable
    np.testing.assert_array_equal(copy.covariances, g.covariances)


def test_a_pickled_copy_keeps_its_weights_and_densities_bit_for_bit():
    w = [0.0614190562678311, 0.4170876915803647, 0.16034817218578615, 0.22493232016599546, 0.1362127598000225]
    g = GMM(w, np.arange(10.0).reshape(5, 2), np.broadcast_to(np.eye(2), (5, 2, 2)))
    assert g.weights.sum() != 1.0  # normalising these weights again would move them in the last place
    x = g.sample(200, random_state=0)
    copy = g
    for _ in range(2):  # a copy of a copy too
        copy = pickle.loads(pickle.dumps(copy))
        assert not copy.weights.flags.writeable
        assert np.array_equal(copy.weights, g.weights)
        assert np.array_equal(copy.logpdf(x), g.logpdf(x))


def test_sample_is_deterministic_and_has_right_moments():
    g = three_component_gmm()
    a, b = g.sample(20000, random_state=3), g.sample(20000, random_state=3)
    np.testing.assert_array_equal(a, b)
    mean = g.weights @ g.means
    np.testing.assert_allclose(a.mean(axis=0), mean, atol=0.05)


def test_marginal_is_the_marginal_density():
    g = three_component_gmm()
    m = g.marginal([1])
    x = np.linspace(-3, 8, 7)
    ref = sum(w * multivariate_normal(mu[1], c[1, 1]).pdf(x) for w, mu, c in zip(g.weights, g.means, g.covariances, strict=True))
    np.testing.assert_allclose(m.pdf(x), ref, rtol=1e-12)
    with pytest.raises(ValueError, match="out of range"):
        g.marginal([2])


def test_from_sklearn_round_trip():
    X = three_component_gmm().sample(500, random_state=0)
    est = GaussianMixture(3, random_state=0).fit(X)
    g = GMM.from_sklearn(est)
    np.testing.assert_allclose(g.logpdf(X), est.score_samples(X), atol=1e-10)
    assert g.bic(X) == pytest.approx(est.bic(X), rel=1e-12)
    diag = GaussianMixture(2, covariance_type="diag", random_state=0).fit(X)
    np.testing.assert_allclose(GMM.from_sklearn(diag).logpdf(X), diag.score_samples(X), atol=1e-10)
    with pytest.raises(ValueError, match="fitted"):
        GMM.from_sklearn(GaussianMixture(2))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(weights=[0.5, 0.6], means=[[0, 0], [1, 1]], covariances=[np.eye(2)] * 2), "sum to 1"),
        (dict(weights=[1.5, -0.5], means=[[0, 0], [1, 1]], covariances=[np.eye(2)] * 2), "non-negative"),
        (dict(weights=[0.5, 0.5], means=[[0, np.nan], [1, 1]], covariances=[np.eye(2)] * 2), "NaN"),
        (dict(weights=[0.5, 0.5], means=[[0, 0, 0], [1, 1, 1]], covariances=[np.eye(2)] * 2), "shape"),
        (dict(weights=[0.5, 0.5], means=[[0, 0], [1, 1]], covariances=[np.eye(2), [[1, 2], [2, 1]]]), "positive definite"),
        (dict(weights=[0.5, 0.5], means=[[0, 0], [1, 1]], covariances=[np.eye(2), [[1, 0.5], [0, 1]]]), "symmetric"),
    ],
)
def test_gmm_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GMM(**kwargs)


def test_logpdf_rejects_bad_queries():
    g = three_component_gmm()
    with pytest.raises(ValueError, match="columns"):
        g.logpdf(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        g.logpdf([[0.0, np.nan]])


def test_parameter_count_and_bic_formula():
    assert n_parameters(1, 2) == 5
    assert n_parameters(3, 2) == 2 + 6 + 9
    assert n_parameters(4, 3) == 3 + 12 + 24
    assert information_criterion(-100.0, 3, 2, 200) == pytest.approx(200.0 + 17 * np.log(200))


def test_bic_recovers_three_components():
    X = three_component_gmm().sample(900, random_state=0)
    res = fit_gmm(X, k_range=range(1, 9), random_state=0, patience=None)
    assert res.k == 3
    assert list(res.scores.index) == list(range(1, 9))
    assert res.scores.idxmin() == 3
    np.testing.assert_allclose(np.sort(res.gmm.weights), [0.2, 0.3, 0.5], atol=0.05)


def test_fit_is_deterministic_and_early_stop_keeps_the_best():
    X = reach_like_trials(n_trials=8, n_samples=60, random_state=4)
    a = fit_gmm(X, k_range=range(2, 16), random_state=1)
    b = fit_gmm(X, k_range=range(2, 16), random_state=1)
    full = fit_gmm(X, k_range=range(2, 16), random_state=1, patience=None)
    assert a.k == b.k
    np.testing.assert_array_equal(a.scores.values, b.scores.values)
    # every evaluated K gives exactly the same fit with and without early stopping
    np.testing.assert_array_equal(a.scores.values, full.scores.loc[a.scores.index].values)
    assert a.k == a.scores.idxmin()
    # stopped because the criterion did not improve for `patience` consecutive K
    if len(a.scores) < len(full.scores):
        assert a.scores.index[-1] - a.k == 6
        assert any("stopped early" in w for w in a.warnings)


def test_own_em_agrees_with_sklearn_from_the_same_start():
    X = reach_like_trials(n_trials=10, n_samples=80, random_state=2)
    k = 6
    labels = kmeans_init(X, k, random_state=0)
    resp = np.eye(k)[labels]
    nk = resp.sum(0)
    w0 = nk / len(X)
    mu0 = resp.T @ X / nk[:, None]
    cov0 = np.stack([np.cov(X[labels == i].T, bias=True) + 1e-6 * np.eye(2) for i in range(k)])
    ours = em_full(X, w0, mu0, cov0, tol=1e-3, max_iter=100, reg_covar=1e-6)
    sk = GaussianMixture(
        k, weights_init=w0, means_init=mu0, precisions_init=np.linalg.inv(cov0), tol=1e-3, max_iter=100, reg_covar=1e-6
    ).fit(X)
    assert ours.n_iter == sk.n_iter_
    np.testing.assert_allclose(ours.gmm.weights, sk.weights_, atol=1e-9)
    np.testing.assert_allclose(ours.gmm.means, sk.means_, atol=1e-9)
    np.testing.assert_allclose(ours.gmm.covariances, sk.covariances_, atol=1e-9)
    assert ours.log_likelihood == pytest.approx(sk.score(X) * len(X), rel=1e-10)


def test_sweep_bic_comparable_to_sklearn_loop():
    X = reach_like_trials(n_trials=10, n_samples=100, random_state=3)
    ks = range(2, 13)
    ours = fit_gmm(X, k_range=ks, random_state=0, patience=None)
    plain = {k: GaussianMixture(k, random_state=0).fit(X).bic(X) for k in ks}
    # same model class and criterion; EM local optima differ between the two
    # initialisations, so the best BICs agree to within 1 % rather than exactly
    best_plain = min(plain.values())
    assert ours.scores.min() <= best_plain + 0.01 * abs(best_plain)
    assert ours.scores[2] <= plain[2] + 2 * len(X) * 1e-3  # K = 2: the same optimum or a better one
    # scores are real BICs of the returned models
    assert ours.scores[ours.k] == pytest.approx(ours.gmm.bic(X), rel=1e-10)


def test_find_degenerate_flags_collapsed_and_light_components():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 2))
    g = GMM([0.995, 0.005], [[0.0, 0.0], [6.0, 0.0]], [np.eye(2), [[1e-9, 0.0], [0.0, 1.0]]])
    deg = find_degenerate(g, X)
    assert list(deg["component"]) == [1]
    assert "collapsed" in deg["reason"].iloc[0] and "weight" in deg["reason"].iloc[0]
    assert len(find_degenerate(GMM([0.5, 0.5], [[0.0, 0.0], [1.0, 1.0]], [np.eye(2)] * 2), X)) == 0


def test_line_of_samples_is_fitted_at_the_floor_not_rejected():
    rng = np.random.default_rng(0)
    blob = rng.normal(size=(300, 2))
    line = np.column_stack([np.full(30, 6.0), np.linspace(-1, 1, 30)])  # zero variance in x
    X = np.vstack([blob, line])
    res = fit_gmm(X, k_range=range(1, 5), patience=None)
    assert res.valid.all() and res.selected_by == "criterion" and res.k == res.k_lowest == 2
    line_component = int(np.argmin(np.abs(res.gmm.means[:, 0] - 6.0)))
    # the line's component is as thin as the floor allows in x, and no thinner
    assert res.gmm.covariances[line_component, 0, 0] == pytest.approx(res.floor[0], rel=1e-6)
    assert len(find_degenerate(res.gmm, X)) == 0


def test_fit_gmm_bad_input():
    X = reach_like_trials(n_trials=2, n_samples=10)
    with pytest.raises(ValueError, match="NaN"):
        fit_gmm(np.where(np.arange(X.size).reshape(X.shape) == 3, np.nan, X))
    with pytest.raises(ValueError, match="too few points"):
        fit_gmm(X[:3], k_range=range(5, 8))
    with pytest.raises(ValueError, match="shape"):
        fit_gmm(X.ravel())
    with pytest.raises(ValueError, match="shape"):
        fit_gmm(X[None])
    with pytest.raises(ValueError, match="empty"):
        fit_gmm(X, k_range=[])
    with pytest.raises(ValueError, match="criterion"):
        fit_gmm(X, criterion="icl")


def test_reach_like_trials_shape_and_range():
    X, trial = reach_like_trials(n_trials=5, n_samples=40, random_state=0, return_trials=True)
    assert X.shape == (200, 2) and trial.shape == (200,)
    assert X.min() >= 0.0 and X.max() <= 1.0
    np.testing.assert_array_equal(X, reach_like_trials(n_trials=5, n_samples=40, random_state=0))
    # the angle rises with time on average (a reach)
    assert np.corrcoef(X[:, 0], X[:, 1])[0, 1] > 0.8


def test_capacity_rule_and_failed_em_are_reported_and_skipped():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(20, 2))
    X = np.repeat(points, 30, axis=0)  # 20 distinct points support at most 20 // 3 = 6 full-covariance components
    with pytest.warns(RuntimeWarning, match="largest K the data support"):
        res = fit_gmm(X, k_range=[2, 6, 25], patience=None)
    assert list(res.scores.index) == [2, 6]
    assert any("K = [25]" in w and "20 distinct samples" in w for w in res.warnings)
    with pytest.raises(ValueError, match="too few points"):
        fit_gmm(X, k_range=[25])
    # without any floor a component on one repeated point is singular: that K is skipped with the reason
    res = fit_gmm(X, k_range=[2, 6], reg_covar=0.0, collapse_tol=0.0, patience=None)
    assert list(res.scores.index) == [2] and any(w.startswith("K=6") and "singular" in w for w in res.warnings)
    with pytest.raises(ValueError, match="every K"):
        fit_gmm(X, k_range=[6], reg_covar=0.0, collapse_tol=0.0)
