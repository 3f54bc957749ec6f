"""The compiled 2-D EM (stgmm_lib.compiled.em_2d) against the general numpy path, to rounding, on random and degenerate data.

``tests/data/ch3_cells.csv.gz`` holds three subject x joint x target cells of the kit's quick chapter-3 run
(``python -m stgmm_lib.cli reproduce --quick --only 02`` before the chapter-3 readings, file
``data/ch3_trajectories.csv.gz``): each subject's adapted duration in seconds (``t_s``, read as the points' ``time``)
and the angle scaled per trial.
"""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.cluster import kmeans_plusplus

from data_synth.toy_trials import reach_like_trials
from stgmm_lib.compiled import em_2d, jit
from stgmm_lib.mixture import (_apply_floor, _features, _params_from_stats, covariance_floor, em_full, fit_gmm,
                               kmeans_init)
from stgmm_lib.stroke.subject_models import model_points, time_resolution

pytestmark = pytest.mark.skipif(not jit.JIT_ENABLED, reason=f"the kernels are not compiled here ({jit.PLAIN_REASON})")

CELLS = Path(__file__).parent / "data" / "ch3_cells.csv.gz"


def ch3_cells(points_per_trial: int | None = None) -> dict[tuple, np.ndarray]:
    """(time, scaled angle) points of the stored cells, optionally resampled to ``points_per_trial`` per trial."""
    table = pd.read_csv(CELLS).rename(columns={"t_s": "time"})
    cells = {}
    for key, cell in table.groupby(["subject", "joint", "target"]):
        if points_per_trial is not None:
            rows = []
            for _, trial in cell.groupby(["session", "set", "trial"]):
                t = np.linspace(trial["time"].min(), trial["time"].max(), points_per_trial)
                rows.append(pd.DataFrame({"session": trial["session"].iloc[0], "set": trial["set"].iloc[0],
                                          "trial": trial["trial"].iloc[0], "time": t,
                                          "value": np.interp(t, trial["time"], trial["value"])}))
            cell = pd.concat(rows, ignore_index=True)
        cells[key] = model_points(cell)[0]
    return cells


def start(X: np.ndarray, k: int, seed: int = 0, floor: np.ndarray | None = None):
    """The sweep's K-means start: weights, means and covariances of a K-means partition."""
    labels = kmeans_init(X, k, seed, max_iter=10, backend="numpy")
    return _params_from_stats(np.eye(k)[labels].T @ _features(X), len(X), X.shape[1], 1e-6, floor)


def assert_same_fit(a, b, rtol=1e-9):
    """Same iterations; parameters and log-likelihood equal to rounding (amplified by the condition of a component
    as thin as the floor: 1e-10 relative in the log-likelihood)."""
    assert (a.n_iter, a.converged) == (b.n_iter, b.converged)
    assert b.log_likelihood == pytest.approx(a.log_likelihood, rel=1e-10)
    scale = np.abs(a.gmm.covariances).max()
    np.testing.assert_allclose(b.gmm.weights, a.gmm.weights, rtol=rtol, atol=1e-13)
    np.testing.assert_allclose(b.gmm.means, a.gmm.means, rtol=rtol, atol=1e-12)
    np.testing.assert_allclose(b.gmm.covariances, a.gmm.covariances, rtol=rtol, atol=1e-12 * scale)


def both_backends(X, w, mu, cov, **kw):
    return [em_full(X, w, mu, cov, backend=backend, **kw) for backend in ("numpy", "compiled")]


# --------------------------------------------------------------------------- pieces
@pytest.mark.parametrize("seed", [0, 1, 12345, 2**31 - 2])
@pytest.mark.parametrize("k", [1, 2, 7, 30])
def test_seeding_numbers_are_those_of_randomstate(seed, k):
    count = 1 + (k - 1) * (2 + int(np.log(k)))
    np.testing.assert_array_equal(em_2d.seeding_uniforms(seed, k), np.random.RandomState(seed).random_sample(count))


@pytest.mark.parametrize("data", ["normal", "reach", "ch3", "repeated"])
def test_kmeans_plusplus_picks_scikit_learns_centres(data):
    rng = np.random.default_rng(3)
    X = {"normal": rng.normal(size=(400, 2)), "reach": reach_like_trials(n_trials=10, n_samples=60, random_state=1),
         "ch3": next(iter(ch3_cells().values())),
         "repeated": np.repeat(rng.normal(size=(25, 2)), 8, axis=0)}[data]
    XT = np.ascontiguousarray(X.T)
    for seed in range(6):
        for k in (2, 5, 8):
            _, ours = em_2d.kmeans_plusplus(XT, k, em_2d.seeding_uniforms(seed, k))
            _, theirs = kmeans_plusplus(X, k, random_state=seed)
            np.testing.assert_array_equal(X[ours], X[theirs])


def test_kmeans_partitions_agree():
    X = np.vstack([reach_like_trials(n_trials=12, n_samples=80, random_state=5), next(iter(ch3_cells().values()))])
    for seed in range(5):
        for k, max_iter in ((3, 10), (9, 10), (20, 1), (20, 100)):
            np.testing.assert_array_equal(kmeans_init(X, k, seed, max_iter=max_iter, backend="compiled"),
                                          kmeans_init(X, k, seed, max_iter=max_iter, backend="numpy"))


def test_vectorised_exponential_is_exp_to_one_unit_in_the_last_place():
    e = np.concatenate([np.linspace(em_2d.UNDERFLOW, 0.0, 200_003), -np.logspace(-18, 0, 5_000), [0.0, -0.0],
                        [em_2d.UNDERFLOW - 1e-9, -100.0, -800.0]])
    block = np.zeros((4, e.size))
    block[0] = e
    block[1] = em_2d.UNDERFLOW - 5.0  # a component without a live term in the block
    live = np.zeros(2, bool)
    em_2d._exponentials(block, 2, e.size, live)  # row 2 (the maximum) is 0: exp(e - 0)
    assert live.tolist() == [True, False]
    positive = e > em_2d.UNDERFLOW
    ref = np.exp(e[positive])
    assert np.max(np.abs(block[0, positive] - ref) / np.spacing(ref)) <= 1.0
    assert np.all(block[0, ~positive] == 0.0) and np.array_equal(block[3], block[0])  # row 3: the sums


def test_closed_form_floor_is_the_eigenvalue_clipping():
    rng = np.random.default_rng(0)
    floor = np.array([2e-4, 5e-3])
    a = rng.normal(size=(2000, 2, 2)) * rng.choice([1e-3, 3e-2, 1.0], size=(2000, 1, 1))
    covs = a @ np.swapaxes(a, 1, 2) + np.eye(2) * rng.uniform(0, 1e-3, (2000, 1, 1)) * rng.integers(0, 2, (2000, 1, 1))
    refs = _apply_floor(covs, floor)
    above = np.linalg.eigvalsh(covs / np.sqrt(np.outer(floor, floor))).min(axis=1) >= 1.0
    assert 100 < above.sum() < 1900  # above, across and below the floor
    for cov, ref, untouched in zip(covs, refs, above, strict=True):
        ours = np.array(em_2d._floor_2x2(cov[0, 0], cov[0, 1], cov[1, 1], floor))
        np.testing.assert_allclose(ours, ref[[0, 0, 1], [0, 1, 1]], rtol=1e-10, atol=1e-14 * np.abs(ref).max())
        if untouched:
            assert np.array_equal(ours, cov[[0, 0, 1], [0, 1, 1]])


# ------------------------------------------------------------------------- EM runs
@pytest.mark.parametrize("k", [1, 3, 8, 20])
def test_em_agrees_on_random_data(k):
    X = reach_like_trials(n_trials=15, n_samples=70, random_state=k)
    floor = covariance_floor(X)
    w, mu, cov = start(X, k, floor=floor)
    assert_same_fit(*both_backends(X, w, mu, cov, floor=floor))
    assert_same_fit(*both_backends(X, w, mu, cov, tol=1e-10, max_iter=25))  # no floor, stopped at max_iter


def test_em_agrees_on_point_masses():
    rng = np.random.default_rng(1)
    masses = np.repeat(rng.normal(size=(4, 2)), 60, axis=0)  # four points, 60 samples each
    X = np.vstack([rng.normal(size=(300, 2)), masses])
    floor = covariance_floor(X)
    a, b = both_backends(X, *start(X, 6, floor=floor), floor=floor)
    assert_same_fit(a, b)
    # components sit on the masses at the floor: clipped eigenvalues, in both
    at_floor = np.isclose(np.diagonal(a.gmm.covariances, axis1=1, axis2=2), floor, rtol=1e-6).all(axis=1)
    assert at_floor.sum() >= 2


def test_em_agrees_on_collinear_points():
    t = np.linspace(0.0, 1.0, 400)
    for X in (np.column_stack([t, 2.0 * t - 1.0]), np.column_stack([np.full_like(t, 0.3), t])):  # slanted, vertical
        floor = covariance_floor(X, resolution=[1e-3, 1e-3])
        a, b = both_backends(X, *start(X, 4, floor=floor), floor=floor)
        assert_same_fit(a, b)
        eig = np.linalg.eigvalsh(a.gmm.covariances)
        assert np.allclose(eig[:, 0], eig[:, 0].min(), rtol=1e-3)  # every component thin as the floor allows


def test_em_agrees_when_a_component_collapses_onto_the_floor():
    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(size=(500, 2)), [4.0, 4.0] + 1e-5 * rng.normal(size=(4, 2))])  # a tight clump
    floor = covariance_floor(X, resolution=[0.01, 0.01])
    w, mu, cov = (np.array([0.5, 0.49, 0.01]), np.array([[-0.5, 0.0], [0.5, 0.0], [4.0, 4.0]]),
                  np.array([np.eye(2), np.eye(2), 0.5 * np.eye(2)]))
    a, b = both_backends(X, w, mu, cov, floor=floor)
    assert_same_fit(a, b)
    np.testing.assert_allclose(a.gmm.covariances[2], np.diag(floor), rtol=1e-9)  # entirely below: diag(floor)


def test_em_agrees_with_more_components_than_distinct_points():
    rng = np.random.default_rng(4)
    X = np.repeat(rng.normal(size=(5, 2)), 20, axis=0)
    floor = covariance_floor(X)
    w, mu, cov = start(X, 8, seed=1, floor=floor)  # empty and duplicated clusters among the starts
    assert_same_fit(*both_backends(X, w, mu, cov, floor=floor))


def test_a_singular_component_fails_the_same_way():
    X = np.repeat(np.random.default_rng(0).normal(size=(6, 2)), 10, axis=0)
    w, mu, cov = start(X, 6, floor=None)
    messages = []
    for backend in ("numpy", "compiled"):
        with pytest.raises(ValueError, match="singular") as err:
            em_full(X, w, mu, cov, reg_covar=0.0, backend=backend)
        messages.append(str(err.value))
    assert messages[0] == messages[1]


# ------------------------------------------------------------------------ sweeps
def assert_same_sweep(X, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ref, res = (fit_gmm(X, backend=backend, **options) for backend in ("numpy", "compiled"))
    assert res.k == ref.k and res.k_lowest == ref.k_lowest and res.selected_by == ref.selected_by
    assert list(res.scores.index) == list(ref.scores.index)
    np.testing.assert_allclose(res.log_likelihood, ref.log_likelihood, rtol=1e-9)
    np.testing.assert_allclose(res.scores, ref.scores, rtol=1e-9)
    assert res.warnings == ref.warnings
    np.testing.assert_allclose(res.gmm.means, ref.gmm.means, rtol=1e-7, atol=1e-9)
    return ref, res


@pytest.mark.parametrize("points_per_trial", [None, 235])
def test_chapter_3_cells_select_the_same_model(points_per_trial):
    cells = ch3_cells(points_per_trial)
    for key in list(cells) if points_per_trial is None else [("S03", "SA", "FIL")]:
        X = cells[key]
        ref, _ = assert_same_sweep(X, resolution=(time_resolution(X[:, 0]), 0.0))
        assert 2 < ref.k < 30, key


def test_sweeps_agree_on_degenerate_data():
    rng = np.random.default_rng(5)
    points = rng.normal(size=(20, 2))
    assert_same_sweep(np.repeat(points, 30, axis=0), k_range=[2, 6, 25], patience=None)  # capacity rule
    assert_same_sweep(np.repeat(points, 30, axis=0), k_range=[2, 6], reg_covar=0.0, collapse_tol=0.0)  # K=6 fails
    line = np.column_stack([np.full(30, 6.0), np.linspace(-1, 1, 30)])
    assert_same_sweep(np.vstack([rng.normal(size=(300, 2)), line]), k_range=range(1, 6), patience=None)
    assert_same_sweep(np.vstack([rng.normal(size=(400, 2)), [[25.0, 25.0], [25.0, 25.001]]]), k_range=range(1, 5),
                      min_weight=3 / 402)


# ----------------------------------------------------------------------- backends
def test_backend_choice_and_its_errors():
    X3 = np.random.default_rng(0).normal(size=(200, 3))
    assert fit_gmm(X3, k_range=[2, 3]).gmm.dim == 3  # auto: the numpy path for D != 2
    with pytest.raises(ValueError, match="2-D data only"):
        fit_gmm(X3, k_range=[2], backend="compiled")
    with pytest.raises(ValueError, match="backend must be one of"):
        fit_gmm(X3[:, :2], backend="fortran")


def test_without_numba_the_sweep_runs_the_numpy_path():
    script = ("import warnings, numpy as np\n"
              "from stgmm_lib.mixture import fit_gmm\n"
              "X = np.random.default_rng(0).normal(size=(150, 2))\n"
              "res = fit_gmm(X, k_range=[1, 2], patience=None)\n"
              "try:\n    fit_gmm(X, k_range=[2], backend='compiled')\nexcept ValueError as exc:\n    print(exc)\n"
              "print(repr(float(res.log_likelihood[2])))\n")
    plain = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300,
                           env={**os.environ, "STGMM_JIT": "0"}).stdout.splitlines()
    assert "STGMM_JIT=0 is set" in plain[0]
    X = np.random.default_rng(0).normal(size=(150, 2))
    numpy_path = fit_gmm(X, k_range=[1, 2], patience=None, backend="numpy").log_likelihood[2]
    assert float(plain[1]) == pytest.approx(numpy_path, rel=1e-13)  # BLAS sums may differ in the last bit
