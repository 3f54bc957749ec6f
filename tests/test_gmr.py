"""Tests of stgmm_lib.gmr.regress (Gaussian mixture regression)."""

import math

import numpy as np
import pytest

from stgmm_lib.gmr import regress
from stgmm_lib.mixture import GMM


def two_component_gmm() -> GMM:
    return GMM(
        [0.4, 0.6],
        [[0.2, 1.0], [0.7, 3.0]],
        [[[0.02, 0.01], [0.01, 0.05]], [[0.03, -0.02], [-0.02, 0.04]]],
    )


def test_single_gaussian_equals_analytic_conditional():
    mu = np.array([0.5, 2.0])
    cov = np.array([[0.04, 0.03], [0.03, 0.09]])
    g = GMM([1.0], [mu], [cov])
    t = np.array([0.1, 0.5, 0.9])
    for kind in ("total", "calinon"):
        mean, var = regress(g, t, covariance=kind)
        assert mean.shape == (3, 1) and var.shape == (3, 1, 1)
        np.testing.assert_allclose(mean[:, 0], 2.0 + 0.03 / 0.04 * (t - 0.5), rtol=1e-13)
        np.testing.assert_allclose(var[:, 0, 0], 0.09 - 0.03**2 / 0.04, rtol=1e-13)


def test_single_gaussian_multivariate_conditional():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 4))
    cov = a @ a.T + 0.5 * np.eye(4)
    mu = rng.normal(size=4)
    g = GMM([1.0], [mu], [cov])
    i, o = [0, 2], [1, 3]
    x = rng.normal(size=(5, 2))
    mean, c = regress(g, x, in_dims=i, out_dims=o)
    s_tt, s_st, s_ss = cov[np.ix_(i, i)], cov[np.ix_(o, i)], cov[np.ix_(o, o)]
    ref_mean = mu[o] + (x - mu[i]) @ np.linalg.solve(s_tt, s_st.T)
    ref_cov = s_ss - s_st @ np.linalg.solve(s_tt, s_st.T)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-12)
    np.testing.assert_allclose(c, np.broadcast_to(ref_cov, (5, 2, 2)), rtol=1e-12)


def test_two_components_hand_computed():
    g = two_component_gmm()
    t = 0.45
    # by hand: responsibilities w_i N(t | mu_t,i, s_tt,i), component conditionals, then mixing
    dens = [w * math.exp(-0.5 * (t - m) ** 2 / v) / math.sqrt(2 * math.pi * v) for w, m, v in ((0.4, 0.2, 0.02), (0.6, 0.7, 0.03))]
    r1, r2 = dens[0] / sum(dens), dens[1] / sum(dens)
    m1 = 1.0 + 0.01 / 0.02 * (t - 0.2)
    m2 = 3.0 - 0.02 / 0.03 * (t - 0.7)
    v1 = 0.05 - 0.01**2 / 0.02
    v2 = 0.04 - 0.02**2 / 0.03
    mean_ref = r1 * m1 + r2 * m2
    total_ref = r1 * (v1 + m1**2) + r2 * (v2 + m2**2) - mean_ref**2
    calinon_ref = r1**2 * v1 + r2**2 * v2
    mean, total = regress(g, [t], covariance="total")
    _, calinon = regress(g, [t], covariance="calinon")
    assert mean[0, 0] == pytest.approx(mean_ref, rel=1e-12)
    assert total[0, 0, 0] == pytest.approx(total_ref, rel=1e-12)
    assert calinon[0, 0, 0] == pytest.approx(calinon_ref, rel=1e-12)
    assert calinon[0, 0, 0] < total[0, 0, 0]


def test_total_covariance_is_the_conditional_variance_by_quadrature():
    g = two_component_gmm()
    s = np.linspace(-3, 7, 20001)
    for t in (0.1, 0.45, 0.8):
        dens = g.pdf(np.column_stack([np.full_like(s, t), s]))
        dens /= np.trapezoid(dens, s)
        m = np.trapezoid(s * dens, s)
        v = np.trapezoid((s - m) ** 2 * dens, s)
        mean, cov = regress(g, [t])
        assert mean[0, 0] == pytest.approx(m, rel=1e-8)
        assert cov[0, 0, 0] == pytest.approx(v, rel=1e-6)


def test_means_equal_gmr_package():
    gmr = pytest.importorskip("gmr")
    g = two_component_gmm()
    t = np.linspace(-0.5, 1.5, 101)
    ref = gmr.GMM(n_components=2, priors=g.weights, means=g.means, covariances=g.covariances).predict(np.array([0]), t[:, None])
    np.testing.assert_allclose(regress(g, t)[0], ref, atol=1e-10)


@pytest.mark.filterwarnings("ignore:GMR extrapolates")
def test_far_away_queries_are_finite():
    g = two_component_gmm()
    t = np.array([-1e3, -50.0, 40.0, 1e4])
    for kind in ("total", "calinon"):
        mean, cov = regress(g, t, covariance=kind)
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))
        assert np.all(cov > 0)
    # far to the right the component with the larger time variance dominates: its linear conditional
    mean, _ = regress(g, [40.0])
    assert mean[0, 0] == pytest.approx(3.0 - 0.02 / 0.03 * (40.0 - 0.7), rel=1e-9)


def test_extrapolating_far_from_every_component_warns():
    """GMR used to return -2.4e6 at t = 1e6 without a word."""
    import warnings

    g = two_component_gmm()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        regress(g, np.linspace(0.0, 1.0, 50))  # the span of the data: no warning
        regress(GMM([1.0], [[0.2, 1.0]], [[[0.02, 0.01], [0.01, 0.05]]]), [1e6])  # one component: a line
    with pytest.warns(RuntimeWarning, match=r"GMR extrapolates: 1 of 2 queries lie more than 8 input SDs from every "
                                            r"component \(farthest: \[1000000.0\]"):
        regress(g, [0.5, 1e6])


def test_near_singular_covariance():
    eps = 1e-10
    cov = np.array([[1.0, 1.0 - eps], [1.0 - eps, 1.0]])  # nearly perfectly correlated
    g = GMM([0.5, 0.5], [[0.0, 0.0], [1.0, 2.0]], [cov, np.diag([1e-9, 1.0])])
    mean, var = regress(g, np.linspace(-2, 3, 11))
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))
    assert np.all(var[:, 0, 0] >= 0)


def test_regress_bad_input():
    g = two_component_gmm()
    with pytest.raises(ValueError, match="NaN"):
        regress(g, [0.1, np.nan])
    with pytest.raises(ValueError, match="shape"):
        regress(g, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="overlap"):
        regress(g, [0.1], in_dims=(0,), out_dims=(0,))
    with pytest.raises(ValueError, match="out of range"):
        regress(g, [0.1], out_dims=(2,))
    with pytest.raises(ValueError, match="covariance"):
        regress(g, [0.1], covariance="sum")
    with pytest.raises(ValueError, match="GMM"):
        regress("model", [0.1])
