"""PCA, Varimax, Magnitude of Contribution and the latent skill model."""

import numpy as np
import pytest
from factor_analyzer.rotator import Rotator

from stgmm_lib.skill.latent import (
    SkillModel,
    align_demonstrations,
    build_skill_model,
    criterion_sample_size,
    integrated_autocorrelation_time,
    magnitude_of_contribution,
    non_principal_joints,
    pca,
    table_2,
    table_b9_1,
    table_b9_2,
    trajectory_smoothness,
    varimax,
)
from stgmm_lib.thesis.reference import load_thesis_b9
from stgmm_lib.rl.action_space import expansion_order

TABLE_2_PRINTED = [5.16, 19.80, 44.81, 0.09, 30.09, 0.04]


@pytest.mark.parametrize("eigenvalues", ["initial_eigenvalues", "extraction_eigenvalues"])
def test_moc_reproduces_table_2_from_thesis_b9(eigenvalues):
    b9 = load_thesis_b9()
    moc = magnitude_of_contribution(b9["raw_loadings"], b9[eigenvalues])
    np.testing.assert_array_equal(np.round(moc, 2), TABLE_2_PRINTED)
    assert non_principal_joints(moc) == (0, 3, 5)  # J1, J4, J6
    assert round(moc[[0, 3, 5]].sum(), 1) == 5.3
    assert round(moc[[0, 1, 3, 5]].sum(), 1) == 25.1
    assert expansion_order(moc, (0, 3, 5)) == (1, 4, 2)  # J2, J5, J3: highest 1 - MoC first


def test_table_2_layout():
    table = table_2(np.arange(6.0))
    assert list(table.columns) == ["J1", "J2", "J3", "J4", "J5", "J6"] and list(table.index) == ["MoC Values"]


def _harman_like_loadings():
    rng = np.random.default_rng(7)
    return rng.normal(size=(8, 3)) * [3.0, 1.5, 0.7]


@pytest.mark.parametrize("normalize", [True, False])
def test_varimax_matches_factor_analyzer(normalize):
    # factor_analyzer iterated to its fixed point (tol < 0: all max_iter iterations)
    L = _harman_like_loadings()
    ours, R = varimax(L, normalize=normalize)
    theirs = Rotator(method="varimax", normalize=normalize, max_iter=20000, tol=-1.0).fit_transform(L)
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(L @ R, ours, atol=1e-12)


def test_varimax_on_thesis_loadings_matches_factor_analyzer():
    L = load_thesis_b9()["raw_loadings"]
    theirs = Rotator(method="varimax", normalize=True, max_iter=20000, tol=-1.0).fit_transform(L)
    np.testing.assert_allclose(varimax(L)[0], theirs, atol=1e-6)


def test_pca_keeps_components_up_to_threshold_and_tables_have_spss_layout():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 6)) * [10.0, 5.0, 2.0, 0.5, 0.2, 0.1] @ np.linalg.qr(rng.normal(size=(6, 6)))[0]
    result = pca(X, threshold=0.98)
    ratio = np.cumsum(result.explained_ratio)
    assert ratio[result.n_components - 1] >= 0.98 > ratio[result.n_components - 2]
    np.testing.assert_allclose(result.eigenvalues.sum(), X.var(axis=0, ddof=1).sum())
    # raw loadings squared sum to the eigenvalues; rescaled loadings are correlations with the components
    np.testing.assert_allclose((result.raw_loadings**2).sum(axis=0), result.eigenvalues[: result.n_components])
    scores = result.scores(X)
    corr = np.array([[np.corrcoef(X[:, i], scores[:, j])[0, 1] for j in range(result.n_components)] for i in range(6)])
    np.testing.assert_allclose(result.rescaled_loadings, corr, atol=1e-10)
    rotated, _ = varimax(result.raw_loadings)
    b91 = table_b9_1(result, rotated)
    assert list(b91.index) == ["1", "2", "3", "4", "5", "6"]
    assert b91.columns[0] == "Initial Eigenvalues | Total" and b91.columns[-1] == "Rotation Sums of Squared Loadings | Cumulative %"
    k = result.n_components
    np.testing.assert_allclose(b91["Rotation Sums of Squared Loadings | Cumulative %"].iloc[k - 1],
                               b91["Extraction Sums of Squared Loadings | Cumulative %"].iloc[k - 1])
    assert b91["Extraction Sums of Squared Loadings | Total"].iloc[k:].isna().all()
    b92 = table_b9_2(result)
    assert list(b92.columns) == [f"Raw | {j}" for j in range(1, k + 1)] + [f"Rescaled | {j}" for j in range(1, k + 1)]


def test_pca_rejects_constant_column():
    X = np.column_stack([np.arange(10.0), np.ones(10)])
    with pytest.raises(ValueError, match="constant"):
        pca(X)


def _curved_demonstrations(n=6, seed=0):
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n):
        t = np.linspace(0.0, rng.uniform(1.2, 1.8), 300)
        s = t / t[-1]
        m = 10 * s**3 - 15 * s**4 + 6 * s**5
        start = np.array([-5.0, 40.0, 110.0, 0.0, 30.0, 0.0]) + rng.normal(0, [3, 4, 6, 0.05, 4, 0.05])
        end = np.array([0.0, 64.0, 64.0, 0.0, 52.0, 0.0]) + rng.normal(0, 0.05, 6)
        q = start + np.outer(m, end - start) + np.outer(np.sin(np.pi * s), rng.normal(0, [1, 3, 2, 0.02, 2, 0.02]))
        demos.append((t, q))
    return demos


def test_skill_model_round_trip_and_generalized_trajectory(tmp_path):
    demos = _curved_demonstrations()
    model = build_skill_model(demos, n_points=80, k_range=range(2, 9), n_effective=None)  # every sample counted
    assert model.n_effective == 6 * 80 and model.bic.equals(model.bic_all_samples)
    t, mean, cov = model.generalized_trajectory()
    assert mean.shape == (80, 6) and cov.shape == (80, 6, 6)
    _, aligned = align_demonstrations(demos, n_points=80)
    assert np.abs(mean[-1] - aligned[:, -1].mean(axis=0)).max() < 1.0  # ends where the demonstrations end (deg)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    path = model.save(tmp_path / "skill_model.npz")
    loaded = SkillModel.load(path)
    assert loaded == model
    np.testing.assert_array_equal(loaded.generalized_trajectory()[1], mean)
    (tmp_path / "bad.npz").write_bytes(b"not an archive")
    with pytest.raises(ValueError, match="bad.npz"):
        SkillModel.load(tmp_path / "bad.npz")


def test_integrated_autocorrelation_time_of_ar1_series():
    rng = np.random.default_rng(0)
    phi = 0.8
    x = np.zeros((40, 2000))
    for i in range(1, x.shape[1]):
        x[:, i] = phi * x[:, i - 1] + rng.normal(size=40)
    assert integrated_autocorrelation_time(x) == pytest.approx((1 + phi) / (1 - phi), rel=0.1)  # 9
    assert integrated_autocorrelation_time(rng.normal(size=(10, 500))) == pytest.approx(1.0, abs=0.2)
    with pytest.raises(ValueError, match="constant"):
        integrated_autocorrelation_time(np.ones((3, 10)))


def test_criterion_counts_independent_samples_not_resampled_ones(tmp_path):
    demos = _curved_demonstrations()
    coarse = build_skill_model(demos, n_points=80, k_range=range(2, 9))
    fine = build_skill_model(demos, n_points=160, k_range=range(2, 9))
    # the effective sample size is a property of the demonstrations, not of the resampling density
    assert fine.n_effective == pytest.approx(coarse.n_effective, rel=0.15)
    assert coarse.n_effective < 0.2 * 6 * 80
    # every sample counted, BIC selects the top of the range; on the effective sample size it does not
    assert coarse.bic_all_samples.idxmin() == 8 and fine.bic_all_samples.idxmin() == 8
    assert coarse.latent_gmm.n_components == coarse.bic.idxmin() < 8
    loaded = SkillModel.load(coarse.save(tmp_path / "m.npz"))
    assert loaded.n_effective == coarse.n_effective and loaded.bic_all_samples.equals(coarse.bic_all_samples)
    terms = np.random.default_rng(1).normal(size=(6, 80))
    n_eff, tau = criterion_sample_size(terms)
    assert n_eff == pytest.approx(6 * 80 / tau) and tau == pytest.approx(1.0, abs=0.3)


def test_trajectory_smoothness_of_minimum_jerk_and_of_a_wiggle():
    t = np.linspace(0.0, 2.0, 2001)
    s = t / 2.0
    q = np.column_stack([30 * s**3 * (10 - 15 * s + 6 * s**2), np.zeros_like(t)])
    smooth = trajectory_smoothness(t, q)
    assert list(smooth.index) == [0]  # the joint that does not move is left out
    assert smooth.loc[0, "log_dimensionless_jerk"] == pytest.approx(np.log(720.0), abs=0.01)
    assert smooth.loc[0, "velocity_peaks"] == 1
    wiggly = trajectory_smoothness(t, q + np.column_stack([1.5 * np.sin(2 * np.pi * 4 * t), 0 * t]))
    assert wiggly.loc[0, "log_dimensionless_jerk"] > smooth.loc[0, "log_dimensionless_jerk"] + 2
    assert wiggly.loc[0, "velocity_peaks"] > 1
