"""Model selection of the BIC sweep: the covariance floor, the selection record, the cap warning, sweep quality."""

import warnings

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from data_synth.toy_trials import reach_like_trials
from stgmm_lib.mixture import GMM, covariance_floor, em_full, find_degenerate, fit_gmm, n_parameters


def pinned_trials(n_trials: int = 18, n_samples: int = 100, seed: int = 0) -> np.ndarray:
    """Smooth reaches on one time grid, each scaled to [-1, 1] by its own range (thesis eq. 3.3).

    Every trial rests before its onset and after its end, so its first and last samples are exactly -1 and +1:
    lines of coinciding values at the pinned endpoints, as eq. 3.3 makes them.
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_samples)
    trials = []
    for _ in range(n_trials):
        tau = np.clip((t - rng.uniform(0.0, 0.15)) / rng.uniform(0.6, 0.8), 0.0, 1.0)
        angle = rng.normal(40, 5) + rng.normal(60, 8) * tau**3 * (10 - 15 * tau + 6 * tau**2)
        trials.append(np.column_stack([t, 2 * (angle - angle.min()) / np.ptp(angle) - 1]))
    return np.vstack(trials)


def test_pinned_endpoints_give_valid_fits_selected_by_the_criterion():
    X = pinned_trials()
    assert np.sum(X[:, 1] == -1.0) >= 18 and np.sum(X[:, 1] == 1.0) >= 18  # the point masses
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        raw = fit_gmm(X, range(2, 21), collapse_tol=0.0, patience=None)  # reg_covar only, as scikit-learn
    # without a floor every K puts a component on a pinned line: the old rule rejected every fit
    collapsed = [k for k, g in raw.models.items() if find_degenerate(g, X)["reason"].str.contains("collapsed").any()]
    assert collapsed == list(raw.models)
    res = fit_gmm(X, range(2, 21))
    assert res.valid.all() and len(res.degenerate) == 0
    assert res.k == res.k_lowest and res.selected_by == "criterion" and res.selection_reason == ""
    assert res.at_edge == "" and 2 < res.k < 20
    # no component of any evaluated fit is thinner than the floor along an axis
    for g in res.models.values():
        np.testing.assert_array_less(res.floor * (1 - 1e-9), np.diagonal(g.covariances, axis1=1, axis2=2).min(axis=0))
        assert np.linalg.eigvalsh(g.covariances - np.diag(res.floor)).min() > -1e-12
    # the sweep ran past the selected K for the full patience before stopping
    assert res.scores.index.max() >= min(res.k + 6, 20)


def test_resolution_sets_the_floor_in_data_units():
    X = pinned_trials(n_trials=4, n_samples=50)
    dt = 1.0 / 49
    floor = covariance_floor(X, resolution=[dt / np.sqrt(12), 0.02])
    np.testing.assert_allclose(floor, [max(dt**2 / 12, 1e-4 * X[:, 0].var()), max(0.02**2, 1e-4 * X[:, 1].var())])
    np.testing.assert_allclose(covariance_floor(X, collapse_tol=0.0), 0.0)
    with pytest.raises(ValueError, match="one per column"):
        covariance_floor(X, resolution=[0.1, 0.1, 0.1])
    res = fit_gmm(X, range(2, 6), resolution=[dt / np.sqrt(12), 0.05])
    assert res.floor[1] == pytest.approx(0.05**2)
    assert np.diagonal(res.gmm.covariances, axis1=1, axis2=2)[:, 1].min() >= 0.05**2 * (1 - 1e-9)


def test_floor_leaves_components_above_it_unchanged():
    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal([0, 0], 1.0, (200, 2)), rng.normal([5, 5], 0.5, (200, 2))])
    w, mu, cov = np.array([0.5, 0.5]), np.array([[0.0, 0.0], [5.0, 5.0]]), np.stack([np.eye(2)] * 2)
    plain = em_full(X, w, mu, cov)
    floored = em_full(X, w, mu, cov, floor=np.array([0.01, 0.01]))
    np.testing.assert_allclose(floored.gmm.covariances, plain.gmm.covariances)
    thick = em_full(X, w, mu, cov, floor=np.array([0.5, 0.5]))
    assert np.linalg.eigvalsh(thick.gmm.covariances - 0.5 * np.eye(2)).min() > -1e-12
    assert thick.log_likelihood < plain.log_likelihood  # the constraint binds on the narrow cluster


def _clusters(n_clusters: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = np.column_stack([np.arange(n_clusters) * 10.0, rng.uniform(-2, 2, n_clusters)])
    return np.vstack([rng.normal(c, 0.5, (80, 2)) for c in centres])


def test_selection_at_the_upper_cap_warns_and_is_recorded():
    X = _clusters(8)
    with pytest.warns(RuntimeWarning, match=r"selects K=5, the upper end of k_range \(2\.\.5\)"):
        res = fit_gmm(X, range(2, 6))
    assert res.k == 5 and res.at_edge == "upper" and any("upper end" in w for w in res.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a minimum inside the range: no warning
        inside = fit_gmm(X, range(2, 13))
    assert inside.k == 8 and inside.at_edge == ""
    lower = fit_gmm(_clusters(1), range(1, 4))
    assert lower.k == 1 and lower.at_edge == "lower"


def test_selection_record_names_why_the_lowest_criterion_was_not_chosen():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(size=(400, 2)), [[25.0, 25.0], [25.0, 25.001]]])  # two outliers
    free = fit_gmm(X, range(1, 5), patience=None)
    assert free.k == free.k_lowest and free.selected_by == "criterion"
    outlier = int(np.argmax(free.gmm.means[:, 0]))
    assert free.gmm.weights[outlier] == pytest.approx(2 / len(X))  # BIC spends a component on the outliers
    assert len(free.degenerate) and free.valid.all()  # reported, not rejected
    # the opt-in support rule rejects components of fewer than 3 points
    ruled = fit_gmm(X, range(1, 5), patience=None, min_weight=3 / len(X))
    assert ruled.k_lowest == free.k and not ruled.valid[ruled.k_lowest]
    assert ruled.selected_by == "validity" and ruled.k != ruled.k_lowest and ruled.valid[ruled.k]
    assert f"K={ruled.k_lowest} has the lowest bic but is invalid" in ruled.selection_reason
    assert "light component" in ruled.selection_reason and ruled.selection_reason in ruled.warnings
    with pytest.warns(RuntimeWarning, match="every evaluated K is invalid"):
        none = fit_gmm(X, range(2, 4), min_weight=0.9)
    assert none.selected_by == "fallback" and none.k == none.k_lowest


def test_invalid_fits_never_end_the_sweep():
    X = _clusters(6)
    res = fit_gmm(X, range(1, 9), patience=1, min_weight=0.3)  # K >= 4 is always invalid
    assert list(res.scores.index) == list(range(1, 9))
    assert not res.valid[range(4, 9)].any()
    assert not any("stopped early" in w for w in res.warnings)


def test_effective_sample_size_scales_the_criterion():
    X = reach_like_trials(n_trials=6, n_samples=100, random_state=1)
    n = len(X)
    res = fit_gmm(X, range(2, 16), n_effective=60.0, patience=None)
    for k in (2, 5):
        expected = -2 * res.log_likelihood[k] * 60.0 / n + n_parameters(k, 2) * np.log(60.0)
        assert res.scores[k] == pytest.approx(expected, rel=1e-12)
    plain = fit_gmm(X, range(2, 16), patience=None)
    assert res.k < plain.k and res.n_effective == 60.0 and plain.n_effective == n
    with pytest.raises(ValueError, match="n_effective"):
        fit_gmm(X, n_effective=2 * n)


@pytest.mark.parametrize("seed, ks", [(8, range(13, 18)), (9, range(9, 14))])
def test_sweep_is_no_worse_than_the_plain_scikit_learn_loop(seed, ks):
    # data sets on which the sweep with one K-means start per K ended 24 and 63 BIC units above the plain loop's
    # best (benchmarks/bench_core.py); that loop's best K lies in ks, so its best BIC is the minimum over ks
    X = reach_like_trials(n_trials=20, n_samples=100, random_state=seed)
    plain = min(GaussianMixture(k, random_state=0).fit(X).bic(X) for k in ks)
    res = fit_gmm(X)
    # two EM runs at the same optimum stop within tol = 1e-3 nats per sample of it: 2 N tol BIC units
    assert res.scores[res.k] <= plain + 2 * len(X) * 1e-3
    assert res.scores[res.k] == pytest.approx(res.gmm.bic(X), rel=1e-10)
