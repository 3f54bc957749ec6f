"""Gaussian mixture models: an immutable model class and a fast BIC sweep.

The mixture density (thesis eq. 2.1) is ``p(x) = sum_i w_i g(x | mu_i, Sigma_i)``
with the multivariate normal density

    g(x | mu, Sigma) = (2 pi)^(-D/2) |Sigma|^(-1/2) exp(-(x - mu)^T Sigma^-1 (x - mu) / 2)

where ``D`` is the total number of dimensions.  (Thesis eq. 2.2 prints the
normaliser as ``(2 pi)^(N + 1/2)``; with ``D = N + 1`` dimensions the correct
exponent is ``(N + 1) / 2``.)

:func:`fit_gmm` fits full-covariance mixtures by EM initialised with K-means
for every K of a range and selects K by BIC (thesis eq. 2.4, section 3.5),
with every covariance held above a floor at the data's resolution
(:func:`covariance_floor`).  Two implementations compute the same fits
(:data:`BACKENDS`): vectorised numpy for any dimension, and compiled loops for
the 2-D (time, angle) models (:mod:`stgmm_lib.compiled.em_2d`), used by default there.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy.special import logsumexp

__all__ = [
    "BACKENDS",
    "GMM",
    "GMMFitResult",
    "EMResult",
    "fit_gmm",
    "em_full",
    "kmeans_init",
    "n_parameters",
    "information_criterion",
    "find_degenerate",
    "covariance_floor",
]

_LOG_2PI = math.log(2.0 * math.pi)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _check_data(X: Any, *, name: str = "X", dim: int | None = None) -> np.ndarray:
    """Validate a data matrix of shape (n_samples, n_features) and return it as float array."""
    try:
        X = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(X).__name__}") from exc
    if X.ndim == 1 and dim is not None:
        X = X.reshape(-1, 1) if dim == 1 else X.reshape(1, -1)
    if X.ndim != 2:
        raise ValueError(f"{name} must have shape (n_samples, n_features), got shape {X.shape}")
    if X.shape[0] == 0:
        raise ValueError(f"{name} is empty (shape {X.shape})")
    if dim is not None and X.shape[1] != dim:
        raise ValueError(f"{name} has {X.shape[1]} columns but the mixture has dim={dim}")
    if not np.all(np.isfinite(X)):
        bad = int(np.count_nonzero(~np.isfinite(X)))
        raise ValueError(f"{name} contains {bad} NaN or infinite value(s)")
    return X


def _unpickle_gmm(cls: type, weights: np.ndarray, means: np.ndarray, covariances: np.ndarray) -> "GMM":
    """Rebuild a pickled mixture through its validation, keeping its weights bit for bit (the constructor's
    normalisation ``w / sum(w)`` can move a weight by one unit in the last place each time it is applied, and a
    copy sent to another process must compute the same densities)."""
    gmm = cls(weights, means, covariances)
    object.__setattr__(gmm, "weights", _readonly(weights))
    return gmm


@dataclass(frozen=True, eq=False)
class GMM:
    """Immutable Gaussian mixture model with full covariances.

    Parameters
    ----------
    weights : array_like, shape (K,)
        Mixing weights ``w_i``; non-negative and summing to 1 (tolerance 1e-6).
    means : array_like, shape (K, D)
        Component means ``mu_i`` (units of the data).
    covariances : array_like, shape (K, D, D)
        Symmetric positive-definite component covariances ``Sigma_i``
        (units of the data squared).

    Notes
    -----
    The arrays are copied and made read-only; the Cholesky factors of the
    covariances are computed once at construction and reused by every method.

    Raises
    ------
    ValueError
        On NaN/infinite values, inconsistent shapes, weights that are negative
        or do not sum to 1, or covariances that are not symmetric positive definite.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    _chol: np.ndarray = field(init=False, repr=False)
    _log_det: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=float)
        mu = np.asarray(self.means, dtype=float)
        cov = np.asarray(self.covariances, dtype=float)
        if w.ndim != 1 or w.size == 0:
            raise ValueError(f"weights must have shape (K,) with K >= 1, got shape {w.shape}")
        k = w.size
        if mu.ndim == 1 and k == 1:
            mu = mu[None, :]
        if mu.ndim != 2 or mu.shape[0] != k:
            raise ValueError(f"means must have shape (K={k}, D), got shape {mu.shape}")
        d = mu.shape[1]
        if d == 0:
            raise ValueError("means must have at least one dimension (D >= 1)")
        if cov.ndim == 2 and k == 1:
            cov = cov[None, :, :]
        if cov.shape != (k, d, d):
            raise ValueError(f"covariances must have shape (K={k}, D={d}, D={d}), got shape {cov.shape}")
        for name, arr in (("weights", w), ("means", mu), ("covariances", cov)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or infinite values")
        if np.any(w < 0):
            raise ValueError(f"weights must be non-negative, got minimum {w.min():.3g}")
        if abs(w.sum() - 1.0) > 1e-6:
            raise ValueError(f"weights must sum to 1, got {w.sum():.9g}")
        scale = np.maximum(np.abs(cov).max(axis=(1, 2)), np.finfo(float).tiny)
        asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max(axis=(1, 2)) / scale
        if np.any(asym > 1e-8):
            bad = int(np.argmax(asym))
            raise ValueError(f"covariance of component {bad} is not symmetric (relative asymmetry {asym[bad]:.2g})")
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            eig = np.linalg.eigvalsh(cov).min(axis=1)
            bad = int(np.argmin(eig))
            raise ValueError(
                f"covariance of component {bad} is not positive definite (smallest eigenvalue {eig[bad]:.3g})"
            ) from None
        diag = np.diagonal(chol, axis1=1, axis2=2)
        if np.any(diag <= 0) or not np.all(np.isfinite(chol)):
            raise ValueError("covariances are not positive definite")
        object.__setattr__(self, "weights", _readonly(w / w.sum()))
        object.__setattr__(self, "means", _readonly(mu))
        object.__setattr__(self, "covariances", _readonly(cov))
        object.__setattr__(self, "_chol", _readonly(chol))
        object.__setattr__(self, "_log_det", _readonly(2.0 * np.log(diag).sum(axis=1)))

    # ------------------------------------------------------------------ basics
    @property
    def n_components(self) -> int:
        """Number of mixture components K."""
        return int(self.weights.size)

    @property
    def dim(self) -> int:
        """Dimension D of the data space."""
        return int(self.means.shape[1])

    @property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factors ``L_i`` with ``Sigma_i = L_i L_i^T``, shape (K, D, D)."""
        return self._chol

    @property
    def log_det(self) -> np.ndarray:
        """``log |Sigma_i|`` per component, shape (K,)."""
        return self._log_det

    def __repr__(self) -> str:
        return f"GMM(n_components={self.n_components}, dim={self.dim})"

    def _translated(self, shift: np.ndarray) -> "GMM":
        """The same mixture with every mean moved by ``shift`` (D,): the validated weights, covariances and
        Cholesky factors are shared, not checked again."""
        out = object.__new__(type(self))
        for name in ("weights", "covariances", "_chol", "_log_det"):
            object.__setattr__(out, name, getattr(self, name))
        object.__setattr__(out, "means", _readonly(self.means + shift))
        return out

    def __reduce__(self):  # pickling rebuilds through __init__, so copies stay validated and read-only
        return (_unpickle_gmm, (type(self), self.weights, self.means, self.covariances))

    # --------------------------------------------------------------- densities
    def component_logpdf(self, X: Any) -> np.ndarray:
        """Log density of every component at every point, ``log g(x_n | mu_i, Sigma_i)``.

        Parameters
        ----------
        X : array_like, shape (N, D)
            Query points (a 1-D array is one point, or N points when D == 1).

        Returns
        -------
        ndarray, shape (N, K)
        """
        X = _check_data(X, dim=self.dim)
        return _component_logpdf(X, self.means, self._chol, self._log_det)

    def logpdf(self, X: Any) -> np.ndarray:
        """Log mixture density ``log p(x)`` (eq. 2.1), shape (N,), computed with log-sum-exp."""
        lp = self.component_logpdf(X) + np.log(np.maximum(self.weights, np.finfo(float).tiny))
        return logsumexp(lp, axis=1)

    def pdf(self, X: Any) -> np.ndarray:
        """Mixture density ``p(x)`` (eq. 2.1), shape (N,), in 1 / (data units)^D."""
        return np.exp(self.logpdf(X))

    def responsibilities(self, X: Any) -> np.ndarray:
        """Posterior component probabilities ``P(i | x_n)``, shape (N, K); rows sum to 1."""
        lp = self.component_logpdf(X) + np.log(np.maximum(self.weights, np.finfo(float).tiny))
        return np.exp(lp - logsumexp(lp, axis=1, keepdims=True))

    def score(self, X: Any) -> float:
        """Total log-likelihood ``L = sum_n log p(x_n)`` of a data set."""
        return float(self.logpdf(X).sum())

    # ------------------------------------------------------------ other tools
    def sample(self, n: int, random_state: int | np.random.Generator | None = None) -> np.ndarray:
        """Draw ``n`` independent samples, shape (n, D); deterministic for an int seed."""
        if int(n) != n or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        rng = np.random.default_rng(random_state)  # a Generator is used as it is
        labels = rng.choice(self.n_components, size=int(n), p=self.weights)
        z = rng.standard_normal((int(n), self.dim))
        return self.means[labels] + np.einsum("nij,nj->ni", self._chol[labels], z)

    def marginal(self, dims: int | Sequence[int]) -> "GMM":
        """Marginal mixture over the dimensions ``dims`` (same weights)."""
        idx = check_dims(dims, self.dim, "dims")
        return GMM(self.weights, self.means[:, idx], self.covariances[np.ix_(range(self.n_components), idx, idx)])

    def bic(self, X: Any) -> float:
        """Bayesian information criterion ``-2 L + T ln N`` (eq. 2.4) on data X."""
        X = _check_data(X, dim=self.dim)
        return information_criterion(self.score(X), self.n_components, self.dim, X.shape[0], "bic")

    @classmethod
    def from_sklearn(cls, estimator: Any) -> "GMM":
        """Build a :class:`GMM` from a fitted ``sklearn.mixture.GaussianMixture``.

        Every ``covariance_type`` ("full", "tied", "diag", "spherical") is
        converted to full covariance matrices.
        """
        for attr in ("weights_", "means_", "covariances_"):
            if not hasattr(estimator, attr):
                raise ValueError(f"estimator has no attribute {attr!r}; is it a fitted GaussianMixture?")
        w = np.asarray(estimator.weights_, dtype=float)
        mu = np.asarray(estimator.means_, dtype=float)
        k, d = mu.shape
        ctype = getattr(estimator, "covariance_type", "full")
        c = np.asarray(estimator.covariances_, dtype=float)
        if ctype == "full":
            cov = c
        elif ctype == "tied":
            cov = np.broadcast_to(c, (k, d, d))
        elif ctype == "diag":
            cov = np.einsum("ki,ij->kij", c, np.eye(d))
        elif ctype == "spherical":
            cov = c[:, None, None] * np.eye(d)[None]
        else:
            raise ValueError(f"unsupported covariance_type {ctype!r}")
        return cls(w, mu, cov)


def check_dims(dims: int | Sequence[int], dim: int, name: str) -> np.ndarray:
    idx = np.atleast_1d(np.asarray(dims))
    if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"{name} must be a non-empty sequence of integer dimension indices, got {dims!r}")
    if np.any(idx < 0) or np.any(idx >= dim):
        raise ValueError(f"{name}={list(idx)} out of range for a {dim}-dimensional mixture")
    if np.unique(idx).size != idx.size:
        raise ValueError(f"{name}={list(idx)} contains repeated dimensions")
    return idx


def _component_logpdf(X: np.ndarray, means: np.ndarray, chol: np.ndarray, log_det: np.ndarray) -> np.ndarray:
    """``log N(x_n | mu_k, L_k L_k^T)`` for all n, k; shape (N, K). Vectorised over components."""
    n, d = X.shape
    k = means.shape[0]
    # precision Cholesky P_k = L_k^-T (upper), so (x - mu)^T Sigma^-1 (x - mu) = |P_k^T (x - mu)|^2
    eye = np.broadcast_to(np.eye(d), (k, d, d))
    prec_chol = np.swapaxes(np.linalg.solve(chol, eye), 1, 2)  # (K, D, D)
    y = X @ prec_chol.transpose(1, 0, 2).reshape(d, k * d)  # (N, K*D)
    y = y.reshape(n, k, d) - np.einsum("kd,kde->ke", means, prec_chol)[None]
    maha = np.einsum("nkd,nkd->nk", y, y)
    return -0.5 * (d * _LOG_2PI + log_det[None, :] + maha)


# ---------------------------------------------------------------------- BIC
def n_parameters(n_components: int, dim: int) -> int:
    """Number of free parameters T of a full-covariance GMM.

    ``T = (K - 1) + K D + K D (D + 1) / 2`` (weights, means, covariances).
    """
    k, d = int(n_components), int(dim)
    return (k - 1) + k * d + k * d * (d + 1) // 2


def information_criterion(log_likelihood: float, n_components: int, dim: int, n_samples: int, criterion: str = "bic") -> float:
    """BIC ``-2 L + T ln N`` (thesis eq. 2.4) or AIC ``-2 L + 2 T``."""
    t = n_parameters(n_components, dim)
    if criterion == "bic":
        return -2.0 * log_likelihood + t * math.log(n_samples)
    if criterion == "aic":
        return -2.0 * log_likelihood + 2.0 * t
    raise ValueError(f"criterion must be 'bic' or 'aic', got {criterion!r}")


# ------------------------------------------------------------- backends
BACKENDS = ("auto", "numpy", "compiled")
"""Implementations of the K-means start and EM: ``"numpy"`` (any D, the reference), ``"compiled"`` (D = 2, the
numba kernels of :mod:`stgmm_lib.compiled.em_2d`) and ``"auto"`` (compiled for D = 2 when numba is available, else
numpy)."""


def _compiled_backend(backend: str, dim: int) -> bool:
    """Whether ``backend`` runs the compiled 2-D kernels on ``dim``-dimensional data (ValueError if it cannot)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "numpy" or (backend == "auto" and dim != 2):
        return False
    from .compiled.jit import JIT_ENABLED, PLAIN_REASON

    if backend == "compiled" and dim != 2:
        raise ValueError(f"backend='compiled' fits 2-D data only, got D={dim}; use backend='numpy' or 'auto'")
    if backend == "compiled" and not JIT_ENABLED:
        raise ValueError(f"backend='compiled' needs the numba kernels, but {PLAIN_REASON}; use backend='numpy'")
    return JIT_ENABLED


@lru_cache(maxsize=4096)
def _start_seed(seed: int, n_components: int, run: int) -> int:
    """Seed of the k-means++ ``RandomState`` of one EM start of the sweep (as :func:`kmeans_init` draws it from
    ``default_rng([seed, K, run])``); kept, since every sweep with the same seed asks for the same ones."""
    return int(np.random.default_rng([seed, n_components, run]).integers(0, 2**31 - 1))


# ------------------------------------------------------------------ K-means
def kmeans_init(
    X: np.ndarray,
    n_components: int,
    random_state: int | np.random.Generator | None = 0,
    *,
    max_iter: int = 100,
    backend: str = "auto",
) -> np.ndarray:
    """K-means labels: k-means++ seeding, then Lloyd iterations until the labels stop changing.

    (Running Lloyd to this strict convergence, rather than stopping on a small
    centre shift as ``sklearn.cluster.KMeans`` does, gives EM slightly better
    starting points on time + angle data.)

    Parameters
    ----------
    X : ndarray, shape (N, D)
    n_components : int
    random_state : int, Generator or None
    max_iter : int, default 100
    backend : {"auto", "numpy", "compiled"}, default "auto"
        ``"numpy"``: ``sklearn.cluster.kmeans_plusplus`` and a numpy Lloyd loop; ``"compiled"`` (D = 2): the same
        seeding and Lloyd loop compiled (:mod:`stgmm_lib.compiled.em_2d`), fed with the same random numbers, so the
        partitions agree (to rounding of the distances); ``"auto"``: compiled for 2-D data when numba is available.

    Returns
    -------
    labels : ndarray of int, shape (N,)
    """
    rng = np.random.default_rng(random_state)  # a Generator is used as it is
    if _compiled_backend(backend, X.shape[1]):
        from .compiled import em_2d

        if X.shape[0] < n_components:
            raise ValueError(f"n_samples={X.shape[0]} should be >= n_clusters={n_components}.")
        XT = np.ascontiguousarray(np.asarray(X, dtype=float).T)
        seed = int(rng.integers(0, 2**31 - 1))
        centers, _ = em_2d.kmeans_plusplus(XT, n_components, em_2d.seeding_uniforms(seed, n_components))
        return em_2d.lloyd(XT, centers, max_iter)
    from sklearn.cluster import kmeans_plusplus

    seed = int(rng.integers(0, 2**31 - 1))
    centers, _ = kmeans_plusplus(X, n_components, random_state=seed)
    labels = None
    XT = np.ascontiguousarray(X.T)
    for _ in range(max_iter):
        # ||x||^2 is the same for every centre, so it is left out of the argmin; centres in rows (K, N)
        new = np.argmin(np.einsum("kd,kd->k", centers, centers)[:, None] - 2.0 * centers @ XT, axis=0)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        counts = np.bincount(labels, minlength=n_components)
        sums = np.column_stack([np.bincount(labels, weights=col, minlength=n_components) for col in X.T])
        filled = counts > 0
        centers[filled] = sums[filled] / counts[filled, None]  # empty clusters keep their centre
    return labels


# ----------------------------------------------------------------------- EM
@dataclass(frozen=True)
class EMResult:
    """Outcome of one EM run (see :func:`em_full`)."""

    gmm: GMM
    log_likelihood: float
    n_iter: int
    converged: bool


def _features(X: np.ndarray) -> np.ndarray:
    """Per-sample sufficient statistics ``[vec(x x^T), x, 1]``, shape (N, D*D + D + 1).

    Gaussian log densities are linear in these features, and responsibility-
    weighted sums of them are the M-step statistics, so both EM steps reduce
    to one matrix product each for all components together.
    """
    n = X.shape[0]
    return np.hstack([(X[:, :, None] * X[:, None, :]).reshape(n, -1), X, np.ones((n, 1))])


def _params_from_stats(
    stats: np.ndarray, n: int, d: int, reg_covar: float, floor: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights, means and covariances from summed features ``sum_n r_nk F_n`` (K, D*D + D + 1).

    Covariances come from second moments, ``E[x x^T] - mu mu^T``; the caller
    centres X, which keeps the cancellation negligible for data of unit range.
    ``reg_covar`` is added to the diagonals, then the covariances are raised to
    the ``floor`` (shape (D,), see :func:`_apply_floor`) if one is given.
    """
    nk = stats[:, -1] + 10.0 * np.finfo(float).eps
    means = stats[:, d * d : d * d + d] / nk[:, None]
    cov = (stats[:, : d * d] / nk[:, None]).reshape(-1, d, d) - means[:, :, None] * means[:, None, :]
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    cov += reg_covar * np.eye(d)[None]
    if floor is not None:
        cov = _apply_floor(cov, floor)
    return nk / n, means, cov


def _apply_floor(cov: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Raise covariances (K, D, D) to at least ``diag(floor)`` in the Loewner order, changing them least.

    In coordinates scaled by ``1 / sqrt(floor)`` the eigenvalues below 1 are
    raised to 1; covariances already above the floor are returned unchanged.
    For one Gaussian this is the maximum-likelihood covariance under the
    constraint ``Sigma >= diag(floor)`` (write ``Sigma = F^1/2 Omega F^1/2``:
    the constrained optimum of ``log|Omega| + tr(Omega^-1 W)`` keeps the
    eigenvectors of W and clips its eigenvalues at 1), so EM with this M-step
    still increases the likelihood at every step.
    """
    scale = np.sqrt(floor)
    outer = scale[:, None] * scale[None, :]
    lam, vec = np.linalg.eigh(cov / outer)
    low = lam.min(axis=1) < 1.0
    if not low.any():
        return cov
    out = cov.copy()
    out[low] = np.einsum("kij,kj,klj->kil", vec[low], np.maximum(lam[low], 1.0), vec[low]) * outer
    return out


def _log_density_coefficients(weights: np.ndarray, means: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Coefficients W (K, D*D + D + 1) with ``W @ features.T = log w_k + log g(x_n | mu_k, Sigma_k)``.

    Expands ``(x - mu)^T P (x - mu) = x^T P x - 2 mu^T P x + mu^T P mu`` with the
    precision ``P = Sigma^-1``.  Raises ``LinAlgError`` for a singular covariance.
    """
    d = means.shape[1]
    chol = np.linalg.cholesky(cov)
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    prec = np.linalg.inv(cov)
    prec = 0.5 * (prec + np.swapaxes(prec, 1, 2))
    pm = np.einsum("kij,kj->ki", prec, means)
    const = -0.5 * (np.einsum("ki,ki->k", pm, means) + d * _LOG_2PI + log_det)
    const += np.log(np.maximum(weights, np.finfo(float).tiny))
    return np.hstack([-0.5 * prec.reshape(len(weights), -1), pm, const[:, None]])


def em_full(
    X: np.ndarray,
    weights: np.ndarray,
    means: np.ndarray,
    covariances: np.ndarray,
    *,
    tol: float = 1e-3,
    max_iter: int = 100,
    reg_covar: float = 1e-6,
    floor: np.ndarray | None = None,
    backend: str = "auto",
) -> EMResult:
    """Vectorised EM for a full-covariance Gaussian mixture from given starting parameters.

    The iteration mirrors ``sklearn.mixture.GaussianMixture``: each step is an
    E-step (log-sum-exp responsibilities and the mean log-likelihood of the
    current parameters) followed by an M-step (with ``reg_covar`` added to the
    covariance diagonals); EM stops when the mean log-likelihood per sample
    changes by less than ``tol``.  All components are processed at once: the
    log densities are linear in the features ``[vec(x x^T), x, 1]``, so the
    E-step is one matrix product, and the M-step statistics are a second one.

    Parameters
    ----------
    X : ndarray, shape (N, D)
    weights, means, covariances : ndarray, shapes (K,), (K, D), (K, D, D)
        Starting parameters.
    tol : float, default 1e-3
        Convergence threshold on the change of the mean log-likelihood per sample.
    max_iter : int, default 100
    reg_covar : float, default 1e-6
        Added to the covariance diagonals (units of the data squared).
    floor : ndarray of shape (D,), optional
        Covariance floor (units of the data squared, see :func:`covariance_floor`):
        every M-step returns the maximum-likelihood covariances subject to
        ``Sigma_k >= diag(floor)``.
    backend : {"auto", "numpy", "compiled"}, default "auto"
        ``"numpy"``: the vectorised iteration described above (any D, the reference); ``"compiled"`` (D = 2): the
        same iteration fused into one compiled pass over the points per step (:mod:`stgmm_lib.compiled.em_2d`),
        equal to the numpy one to rounding; ``"auto"``: compiled for 2-D data when numba is available.

    Returns
    -------
    EMResult
        Final model, its total log-likelihood on X, iterations run and a convergence flag.

    Raises
    ------
    ValueError
        If a covariance becomes singular (possible only with a tiny ``reg_covar``).
    """
    X = np.asarray(X, dtype=float)
    n, d = X.shape
    if _compiled_backend(backend, d):
        return _em_compiled(X, weights, means, covariances, tol=tol, max_iter=max_iter, reg_covar=reg_covar,
                            floor=floor)
    F = _features(X)
    FT = np.ascontiguousarray(F.T)  # components in rows: the reductions over K run along whole rows of N
    w, mu, cov = np.asarray(weights, float), np.asarray(means, float), np.asarray(covariances, float)
    failed = _EM_FAILED
    prev = -np.inf
    converged = False
    n_iter = 0
    for n_iter in range(1, max_iter + 1):
        try:
            lp = _log_density_coefficients(w, mu, cov) @ FT  # E-step, (K, N)
        except np.linalg.LinAlgError:
            raise ValueError(f"{failed} (iteration {n_iter})") from None
        top = lp.max(axis=0)
        lp -= top
        np.exp(lp, out=lp)  # unnormalised responsibilities
        s = lp.sum(axis=0)
        mean_ll = float(np.mean(np.log(s) + top))
        w, mu, cov = _params_from_stats(lp @ (F / s[:, None]), n, d, reg_covar, floor)  # M-step
        if abs(mean_ll - prev) < tol:
            converged = True
            break
        prev = mean_ll
    try:
        lp = _log_density_coefficients(w, mu, cov) @ FT
        top = lp.max(axis=0)
        log_likelihood = float(np.sum(np.log(np.exp(lp - top).sum(axis=0)) + top))
        gmm = GMM(w / w.sum(), mu, cov)
    except (np.linalg.LinAlgError, ValueError):
        raise ValueError(failed) from None
    return EMResult(gmm=gmm, log_likelihood=log_likelihood, n_iter=n_iter, converged=converged)


_EM_FAILED = ("EM failed: a component covariance became singular (collapsed component); "
              "use fewer components or a larger reg_covar")


def _floor_argument(floor: np.ndarray | None) -> tuple[np.ndarray, bool]:
    """The floor as the compiled kernels take it: an array of 2 and whether to apply it."""
    return (np.zeros(2), False) if floor is None else (np.ascontiguousarray(floor, dtype=float), True)


def _em_failure(status: int, n_iter: int) -> str:
    """The numpy path's message for a compiled EM run that failed with ``status``."""
    from .compiled.em_2d import SINGULAR

    return f"{_EM_FAILED} (iteration {n_iter})" if status == SINGULAR else _EM_FAILED


def _em_result(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray, status: int, n_iter: int,
               converged: bool, log_likelihood: float) -> EMResult:
    """:class:`EMResult` of a compiled EM run (ValueError with the numpy path's message if it failed)."""
    from .compiled.em_2d import OK

    if status != OK:
        raise ValueError(_em_failure(status, n_iter))
    try:
        gmm = GMM(weights / weights.sum(), means, covariances)
    except ValueError:
        raise ValueError(_EM_FAILED) from None
    return EMResult(gmm=gmm, log_likelihood=float(log_likelihood), n_iter=int(n_iter), converged=bool(converged))


def _em_compiled(X: np.ndarray, weights: Any, means: Any, covariances: Any, *, tol: float, max_iter: int,
                 reg_covar: float, floor: np.ndarray | None) -> EMResult:
    """:func:`em_full` by the compiled 2-D kernel."""
    from .compiled.em_2d import em

    w = np.array(weights, dtype=float)
    k = w.shape[0]
    mu = np.array(np.reshape(means, (k, 2)), dtype=float)
    cov = np.array(np.reshape(covariances, (k, 2, 2)), dtype=float)
    code, n_iter, converged, ll = em(np.ascontiguousarray(X.T), w, mu, cov, float(tol), int(max_iter),
                                     float(reg_covar), *_floor_argument(floor))
    return _em_result(w, mu, cov, code, n_iter, converged, ll)


# ------------------------------------------------------------ covariance floor
def covariance_floor(
    X: Any,
    *,
    resolution: float | Sequence[float] | None = None,
    collapse_tol: float = 1e-4,
) -> np.ndarray:
    """Smallest variance a fitted component may have along each data axis.

    ``floor_d = max(resolution_d ** 2, collapse_tol * var(X[:, d]))`` in units
    of dimension ``d`` squared.  The EM of :func:`fit_gmm` maximises the
    likelihood subject to ``Sigma_k >= diag(floor)`` for every component
    (:func:`em_full`, ``floor``): no component is thinner than ``floor_d``
    along axis ``d``, nor thinner than ``min(floor)`` in any direction, and
    components wider than the floor are fitted exactly as without it.

    Why a floor: the likelihood of a Gaussian mixture is unbounded -- a
    component placed on a few coinciding samples, a line of samples at one time
    stamp, or any set of points thinner than the data can resolve, gains density
    without limit.  Time + angle data are full of such near point masses that
    carry no information about the movement: eq. 3.3 scales every trial to its
    own range, which pins every trial's extreme samples to exactly -1 and +1,
    and resampling onto one time grid puts all trials on the same time stamps.
    Structure thinner than the measurement resolution is not measured
    structure, so no component may resolve it; with the floor, each component's
    density is bounded by ``(2 pi)^(-D/2) prod(floor)^(-1/2)``, every fit of the
    sweep is a proper maximum of a bounded likelihood, and BIC compares fits,
    not singularities.

    Parameters
    ----------
    X : array_like, shape (N, D)
        The data the mixture is fitted to.
    resolution : float or sequence of D floats, optional
        Standard deviation of what a sample cannot resolve, per dimension, in
        data units: for a time axis sampled every ``dt`` it is ``dt / sqrt(12)``
        (a time stamp stands for an interval ``dt`` wide); for a measured
        quantity, the instrument's error in the units of X (e.g. tracker noise
        divided by the half-range used to scale an angle to [-1, 1]).
    collapse_tol : float, default 1e-4
        Relative floor: a component's variance along an axis is at least this
        fraction of the data's variance along it (1e-4: a standard deviation of
        1 % of the data's).

    Returns
    -------
    ndarray, shape (D,)
    """
    X = _check_data(X)
    d = X.shape[1]
    if not collapse_tol >= 0:
        raise ValueError(f"collapse_tol must be >= 0, got {collapse_tol}")
    floor = collapse_tol * X.var(axis=0)
    if resolution is not None:
        res = np.broadcast_to(np.asarray(resolution, dtype=float), (d,)) if np.ndim(resolution) == 0 else np.asarray(resolution, dtype=float)
        if res.shape != (d,) or not np.all(np.isfinite(res)) or np.any(res < 0):
            raise ValueError(f"resolution must be one non-negative value or {d} of them (one per column), got {resolution!r}")
        floor = np.maximum(floor, res**2)
    return floor


# ---------------------------------------------------------- degeneracy check
def find_degenerate(gmm: GMM, X: np.ndarray, *, min_weight: float | None = None, collapse_tol: float = 1e-4) -> pd.DataFrame:
    """Components of a fitted mixture that the data cannot support.

    A component is degenerate when its weight is tiny (``w_i < min_weight``;
    default ``(D + 1) / N``, i.e. fewer effective points than a full D x D
    covariance needs) or its covariance has collapsed (smallest eigenvalue
    below ``collapse_tol`` times the smallest per-dimension variance of X, i.e.
    the component sits on a line or a single time stamp).  Fits of
    :func:`fit_gmm` cannot collapse (their covariances are floored, see
    :func:`covariance_floor`); the check applies to mixtures from elsewhere.

    Returns
    -------
    pandas.DataFrame
        One row per degenerate component with columns ``component``,
        ``weight``, ``min_eigenvalue`` and ``reason``; empty if none.
    """
    X = _check_data(X, dim=gmm.dim)
    n, d = X.shape
    wmin = (d + 1) / n if min_weight is None else float(min_weight)
    ref = float(np.min(np.var(X, axis=0)))
    eig = np.linalg.eigvalsh(gmm.covariances).min(axis=1)
    rows = []
    for i in range(gmm.n_components):
        reasons = []
        if gmm.weights[i] < wmin:
            reasons.append(f"tiny weight ({gmm.weights[i]:.2g} < {wmin:.2g})")
        if eig[i] < (1.0 - 1e-9) * collapse_tol * ref:
            reasons.append(f"collapsed covariance (eigenvalue {eig[i]:.2g} < {collapse_tol * ref:.2g})")
        if reasons:
            rows.append({"component": i, "weight": float(gmm.weights[i]), "min_eigenvalue": float(eig[i]), "reason": "; ".join(reasons)})
    return pd.DataFrame(rows, columns=["component", "weight", "min_eigenvalue", "reason"])


# ---------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class GMMFitResult:
    """Result of :func:`fit_gmm`.

    Attributes
    ----------
    gmm : GMM
        The selected model.
    k : int
        Its number of components: the lowest criterion among the valid fits.
    scores : pandas.Series
        Criterion value per evaluated K (index ``k``); K values skipped by the
        early stop or by the capacity rule are absent.
    criterion : str
        ``"bic"`` or ``"aic"``.
    log_likelihood : pandas.Series
        Total log-likelihood per evaluated K.
    models : dict[int, GMM]
        The fitted model for every evaluated K.
    degenerate : pandas.DataFrame
        Light components of the evaluated fits, with fewer effective points
        than a full covariance needs (columns ``k``, ``component``, ``weight``,
        ``min_eigenvalue``, ``reason``).  They make a fit invalid only under the
        support rule (``min_weight`` given); otherwise BIC charges their
        parameters like any other.
    warnings : list of str
        Human-readable report: light components, skipped K, non-converged EM
        runs, the early stop and the selection.
    k_lowest : int
        K with the lowest criterion over every evaluated fit, valid or not.
    selected_by : str
        ``"criterion"`` when ``k == k_lowest``; ``"validity"`` when the
        lowest-criterion fit is invalid and the best valid one is selected;
        ``"fallback"`` when no fit is valid and the lowest-criterion fit is
        returned anyway.
    selection_reason : str
        Why ``k`` differs from ``k_lowest`` (empty when they agree).
    at_edge : str
        ``"lower"`` or ``"upper"`` when ``k`` is the smallest or the largest K
        the sweep could fit (the ends of ``k_range``, or the capacity cap), where
        the criterion might fall further outside the range; otherwise ``""``.
    valid : pandas.Series
        Per evaluated K, whether the fit is valid.
    floor : numpy.ndarray, shape (D,)
        Covariance floor of the fits (data units squared, see :func:`covariance_floor`).
    n_effective : float
        Sample size of the criterion (N unless given).
    """

    gmm: GMM
    k: int
    scores: pd.Series
    criterion: str
    log_likelihood: pd.Series
    models: dict[int, GMM]
    degenerate: pd.DataFrame
    warnings: list[str]
    k_lowest: int = 0
    selected_by: str = "criterion"
    selection_reason: str = ""
    at_edge: str = ""
    valid: pd.Series = field(default_factory=lambda: pd.Series(dtype=bool))
    floor: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_effective: float = 0.0


@dataclass(frozen=True)
class _SweepSettings:
    """Validated arguments of :func:`fit_gmm`."""

    ks: list[int]
    k_range: tuple[int, int]
    criterion: str
    seed: int
    n_init: int
    tol: float
    max_iter: int
    reg_covar: float
    floor: np.ndarray | None
    patience: int | None
    light_weight: float
    support_rule: bool
    n_effective: float
    compiled: bool = False


def _count_distinct_rows(X: np.ndarray) -> int:
    """Number of distinct rows of X (``len(np.unique(X, axis=0))``, by one lexicographic sort)."""
    ordered = X[np.lexsort(X.T[::-1])]
    return 1 + int(np.count_nonzero(np.any(ordered[1:] != ordered[:-1], axis=1)))


def _check_sweep_arguments(X: Any, k_range: Iterable[int], criterion: str, random_state: int | None, *, n_init: int,
                           tol: float, max_iter: int, reg_covar: float, patience: int | None, min_weight: float | None,
                           collapse_tol: float, resolution: Any, n_effective: float | None,
                           backend: str = "auto") -> tuple[np.ndarray, _SweepSettings, list[str]]:
    """Check the arguments of :func:`fit_gmm`; return the data, the settings and notes on skipped K."""
    X = _check_data(X)
    n, d = X.shape
    if criterion not in ("bic", "aic"):
        raise ValueError(f"criterion must be 'bic' or 'aic', got {criterion!r}")
    ks = sorted({int(k) for k in k_range})
    if not ks:
        raise ValueError("k_range is empty")
    if ks[0] < 1:
        raise ValueError(f"k_range must contain only K >= 1, got {ks[0]}")
    if n < ks[0]:
        raise ValueError(f"too few points for K: {n} samples cannot be fitted with K={ks[0]} components")
    if int(n_init) < 1:
        raise ValueError(f"n_init must be >= 1, got {n_init}")
    if patience is not None and int(patience) < 1:
        raise ValueError(f"patience must be >= 1 or None, got {patience}")
    if tol <= 0 or max_iter < 1 or reg_covar < 0:
        raise ValueError("tol must be > 0, max_iter >= 1 and reg_covar >= 0")
    n_eff = float(n) if n_effective is None else float(n_effective)
    if not 1.0 < n_eff <= n:
        raise ValueError(f"n_effective must be in (1, N = {n}], got {n_effective}")
    # reg_covar already bounds every eigenvalue from below, so the floor is at least reg_covar; a zero floor
    # (a constant column and reg_covar = 0) cannot be applied, and EM reports the singular covariance instead
    floor = np.maximum(covariance_floor(X, resolution=resolution, collapse_tol=collapse_tol), reg_covar)
    # capacity: K components with D + 1 distinct points each need K (D + 1) distinct points; a K that fails
    # this fails it for every larger K, so these K are skipped rather than fitted
    n_distinct = _count_distinct_rows(X)
    k_cap = n_distinct // (d + 1)
    notes = []
    skipped = [k for k in ks if k > max(k_cap, 1)]
    if skipped:
        notes.append(f"K > {max(k_cap, 1)} skipped: {n_distinct} distinct samples support at most {max(k_cap, 1)} "
                     f"components of {d + 1} points each (K = {skipped})")
    kept = [k for k in ks if k <= max(k_cap, 1)]
    if not kept:
        raise ValueError(f"too few points for K: {n_distinct} distinct samples cannot support K={ks[0]} components")
    settings = _SweepSettings(kept, (ks[0], ks[-1]), criterion, 0 if random_state is None else int(random_state),
                              int(n_init), float(tol), int(max_iter), float(reg_covar),
                              floor if np.all(floor > 0) else None, None if patience is None else int(patience),
                              (d + 1) / n if min_weight is None else float(min_weight), min_weight is not None, n_eff,
                              _compiled_backend(backend, d))
    return X, settings, notes


def _fit_one_k(Xc: np.ndarray, Fc: np.ndarray, k: int, s: _SweepSettings) -> EMResult | str:
    """Best of ``n_init`` EM runs for one K (highest log-likelihood), or the failure message.

    The first run starts from K-means (k-means++ seeding and 10 Lloyd iterations; EM refines further), the
    others from k-means++ seedings alone: spread-out starts that reach other optima than converged K-means.
    """
    if s.compiled:
        return _fit_one_k_compiled(Xc, k, s)
    n, d = Xc.shape
    best: EMResult | None = None
    failure = ""
    for run in range(s.n_init):
        rng = np.random.default_rng([s.seed, k, run])
        labels = kmeans_init(Xc, k, rng, max_iter=10 if run == 0 else 1, backend="numpy")
        resp = np.zeros((n, k))
        resp[np.arange(n), labels] = 1.0
        w0, mu0, cov0 = _params_from_stats(resp.T @ Fc, n, d, s.reg_covar, s.floor)
        try:
            res = em_full(Xc, w0, mu0, cov0, tol=s.tol, max_iter=s.max_iter, reg_covar=s.reg_covar, floor=s.floor,
                          backend="numpy")
        except ValueError as exc:
            failure = str(exc)
            continue
        if best is None or res.log_likelihood > best.log_likelihood:
            best = res
    return best if best is not None else failure


def _fit_one_k_compiled(Xc: np.ndarray, k: int, s: _SweepSettings) -> EMResult | str:
    """:func:`_fit_one_k` by the compiled 2-D kernel: the same starts from the same random numbers, all runs in
    one call."""
    from .compiled.em_2d import OK, fit_components

    seeds = np.array([_start_seed(s.seed, k, run) for run in range(s.n_init)], dtype=np.int64)
    w, mu, cov, ll, n_iter, converged, status, iters = fit_components(
        np.ascontiguousarray(Xc.T), k, seeds, 10, s.tol, s.max_iter, s.reg_covar, *_floor_argument(s.floor))
    if np.isnan(ll):  # every run failed: the message of the last one, as the numpy path reports it
        return _em_failure(int(status[-1]), int(iters[-1]))
    try:
        return _em_result(w, mu, cov, OK, n_iter, converged, ll)
    except ValueError as exc:
        return str(exc)


_LIGHT_COLUMNS = ["component", "weight", "min_eigenvalue", "reason"]
_NO_LIGHT = pd.DataFrame(columns=_LIGHT_COLUMNS)
"""The record of a fit without light components (shared, never handed out: only non-empty records are)."""


def _light_components(gmm: GMM, threshold: float, n: int) -> pd.DataFrame:
    """Components lighter than ``threshold`` (fewer effective points than a full covariance needs)."""
    idx = np.flatnonzero(gmm.weights < threshold)
    if not len(idx):
        return _NO_LIGHT
    eig = np.linalg.eigvalsh(gmm.covariances[idx]).min(axis=1)
    reasons = [f"light component (weight {gmm.weights[i]:.2g} < {threshold:.2g}, {gmm.weights[i] * n:.1f} "
               "effective points)" for i in idx]
    return pd.DataFrame({"component": idx, "weight": gmm.weights[idx], "min_eigenvalue": eig, "reason": reasons},
                        columns=_LIGHT_COLUMNS)


def _sweep(X: np.ndarray, s: _SweepSettings, notes: list[str]) -> dict[int, dict]:
    """Fit every K of the settings in increasing order, with the early stop; returns ``K -> fit record``."""
    n, d = X.shape
    shift = X.mean(axis=0)
    Xc = X - shift  # EM on centred data; means shifted back afterwards
    Fc = _features(Xc)
    fits: dict[int, dict] = {}
    best, since_best = np.inf, 0
    for k in s.ks:
        res = _fit_one_k(Xc, Fc, k, s)
        if isinstance(res, str):
            notes.append(f"K={k}: {res}")
        else:
            if not res.converged:
                notes.append(f"K={k}: EM did not converge within max_iter={s.max_iter}")
            model = res.gmm._translated(shift)
            light = _light_components(model, s.light_weight, n)
            valid = not (s.support_rule and len(light))
            if len(light):
                notes.append(f"K={k}: {'invalid, ' if not valid else ''}" + "; ".join(light["reason"]))
            score = information_criterion(res.log_likelihood * s.n_effective / n, k, d, s.n_effective, s.criterion)
            fits[k] = {"model": model, "log_likelihood": res.log_likelihood, "score": score, "light": light,
                       "valid": valid}
            if valid:
                since_best = 0 if score < best else since_best + 1
                best = min(best, score)
        # only valid fits count towards the early stop: a run of invalid fits never ends the sweep
        if s.patience is not None and since_best >= s.patience and k != s.ks[-1]:
            notes.append(f"sweep stopped early after K={k}: {s.criterion} of the valid fits did not improve "
                         f"for {s.patience} consecutive K")
            break
    if not fits:
        raise ValueError("EM failed for every K: " + "; ".join(notes))
    return fits


def _select(fits: dict[int, dict], s: _SweepSettings, notes: list[str]) -> tuple[int, int, str, str, str]:
    """Selected K, lowest-criterion K, how and why it was selected, and the edge of the range it lies on."""
    k_lowest = min(fits, key=lambda k: fits[k]["score"])
    valid = [k for k in fits if fits[k]["valid"]]
    if valid:
        k_best = min(valid, key=lambda k: fits[k]["score"])
        how = "criterion" if k_best == k_lowest else "validity"
    else:
        k_best, how = k_lowest, "fallback"
    reason = ""
    if how == "validity":
        reason = (f"K={k_lowest} has the lowest {s.criterion} but is invalid "
                  f"({'; '.join(fits[k_lowest]['light']['reason'])}); K={k_best} is the best valid fit")
    elif how == "fallback":
        reason = "every evaluated K is invalid; the lowest-criterion fit is returned anyway"
        warnings.warn(reason, RuntimeWarning, stacklevel=3)
    if reason:
        notes.append(reason)
    edge = "upper" if k_best == s.ks[-1] else "lower" if k_best == s.ks[0] else ""
    if edge == "upper" and len(s.ks) > 1:
        end = (f"the upper end of k_range ({s.k_range[0]}..{s.k_range[1]})" if k_best == s.k_range[1]
               else "the largest K the data support")
        msg = (f"{s.criterion} selects K={k_best}, {end}: the criterion may fall further at larger K; "
               "widen k_range, or check the sample size of the criterion (autocorrelated samples, n_effective)")
        notes.append(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
    return k_best, k_lowest, how, reason, edge


def _package(fits: dict[int, dict], s: _SweepSettings, selection: tuple, notes: list[str]) -> GMMFitResult:
    """Collect the fit records of the sweep into a :class:`GMMFitResult`."""
    k_best, k_lowest, how, reason, edge = selection
    ks = list(fits)
    index = pd.Index(ks, name="k")
    deg = [fits[k]["light"].assign(k=k) for k in ks if len(fits[k]["light"])]
    columns = ["k", "component", "weight", "min_eigenvalue", "reason"]
    return GMMFitResult(
        gmm=fits[k_best]["model"],
        k=int(k_best),
        scores=pd.Series([fits[k]["score"] for k in ks], index=index, name=s.criterion, dtype=float),
        criterion=s.criterion,
        log_likelihood=pd.Series([fits[k]["log_likelihood"] for k in ks], index=index, name="log_likelihood", dtype=float),
        models={k: fits[k]["model"] for k in ks},
        degenerate=pd.concat(deg, ignore_index=True)[columns] if deg else pd.DataFrame(columns=columns),
        warnings=notes,
        k_lowest=int(k_lowest),
        selected_by=how,
        selection_reason=reason,
        at_edge=edge,
        valid=pd.Series([fits[k]["valid"] for k in ks], index=index, name="valid", dtype=bool),
        floor=_readonly(np.zeros(0) if s.floor is None else s.floor),
        n_effective=s.n_effective,
    )


def fit_gmm(
    X: Any,
    k_range: Iterable[int] = range(2, 31),
    criterion: str = "bic",
    random_state: int | None = 0,
    *,
    n_init: int = 3,
    tol: float = 1e-3,
    max_iter: int = 100,
    reg_covar: float = 1e-6,
    patience: int | None = 6,
    min_weight: float | None = None,
    collapse_tol: float = 1e-4,
    resolution: float | Sequence[float] | None = None,
    n_effective: float | None = None,
    backend: str = "auto",
) -> GMMFitResult:
    """Fit full-covariance GMMs by EM for each K and select K by BIC (thesis 2.2.2, 3.5).

    For every K (in increasing order) the data are clustered with K-means
    (k-means++ seeding), the clusters give the initial weights, means and
    covariances, and :func:`em_full` runs EM to convergence with every
    covariance floored (:func:`covariance_floor`); ``n_init - 1`` further
    runs start from k-means++ seedings alone, and the run with the highest
    likelihood is kept.  The model with the lowest
    criterion (eq. 2.4: ``BIC = -2 L + T ln N`` with
    ``T = K - 1 + K D + K D (D + 1) / 2``) among the valid fits is selected.

    What makes a fit valid.  The floor bounds every component's density, so no
    fit can collapse onto a point mass, a line or a single time stamp (see
    :func:`covariance_floor` for the argument): every fit is a maximum of a
    bounded likelihood, and BIC, which charges every component its
    parameters, compares them as they are.  One rule remains, *capacity*:
    K components need ``K (D + 1)`` distinct samples (D + 1 per full
    covariance); larger K are not fitted, since a K that fails this fails it
    for every larger K.  Light components (fewer than D + 1 effective points,
    usually a component EM emptied) are reported; with ``min_weight`` given
    they also make the fit invalid (an opt-in *support* rule), and invalid
    fits are not selected.

    The result records the K with the lowest criterion, the K selected, why
    they differ, and whether the selected K is at an edge of ``k_range``; a
    selection at the upper end warns (the criterion may fall further).

    How the sweep is made fast (see ``benchmarks/bench_core.py`` and ``benchmarks/bench_em.py``):

    * **compiled EM for 2-D data** (``backend="auto"``, the default, when numba
      is available; :mod:`stgmm_lib.compiled.em_2d`) -- the K-means start (the same
      k-means++ seeding from the same random numbers, and the Lloyd loop) and
      EM in compiled loops: E- and M-step fused into one pass over the points,
      closed-form 2x2 inverses, determinants and floor, exponentials in vector
      instructions; all ``n_init`` runs of a K in one call.  It agrees with the
      numpy path to rounding (``tests/test_em_2d.py``; on a full chapter-3 run,
      ``benchmarks/bench_em_agreement.py``);
    * **vectorised EM** (``backend="numpy"``, any D) -- all components are
      updated at once with batched matrix products instead of a Python loop
      over components, and the K-means initialisation is a short numpy Lloyd
      loop after ``sklearn.cluster.kmeans_plusplus`` seeding;
    * **early stop of the sweep** -- once the criterion of the valid fits has
      not improved on its best value for ``patience`` consecutive K, larger K
      are not fitted (BIC grows roughly linearly in K past the optimum).
      Invalid fits do not count, so they never end the sweep.
      ``patience=None`` evaluates every K.

    The same convergence rule as scikit-learn is used (``tol`` on the mean
    log-likelihood per sample, ``max_iter``).  Each K gets its own random stream
    derived from ``(random_state, K)``, so the fit for a K does not depend on
    which other K were evaluated: results are deterministic.

    Parameters
    ----------
    X : array_like, shape (N, D)
        Data, e.g. columns (normalised time, scaled angle).
    k_range : iterable of int, default range(2, 31)
        Candidate numbers of components (thesis: 2 to 30).
    criterion : {"bic", "aic"}, default "bic"
    random_state : int or None, default 0
        Seed of the K-means seeding (None is treated as 0: the sweep is always deterministic).
    n_init : int, default 3
        EM runs per K (one from K-means, the others from k-means++ seedings);
        the best log-likelihood is kept.  Three runs keep the selected BIC at or
        below the best of a plain loop of scikit-learn fits, one per K; a
        single K-means start does not (``benchmarks/bench_core.py``).
    tol, max_iter
        EM settings as in scikit-learn (defaults identical).
    reg_covar : float, default 1e-6
        Added to the covariance diagonals, as scikit-learn's (data units squared).
    collapse_tol, resolution
        The covariance floor (:func:`covariance_floor`): relative to the data's
        variance per dimension, and the data's resolution per dimension (data
        units).  ``collapse_tol=0`` and no resolution leave only ``reg_covar``.
    patience : int or None, default 6
        Early-stop patience of the sweep (consecutive valid K without
        improvement of the criterion).
    min_weight : float, optional
        Support rule: fits with a component lighter than this are invalid.
        Off by default; light components are reported below ``(D + 1) / N``.
    n_effective : float, optional
        Number of effectively independent samples behind the criterion, for
        autocorrelated data (e.g. densely sampled smooth trajectories): the
        criterion uses ``L * n_effective / N`` and ``ln n_effective``
        (default N, thesis eq. 2.4).
    backend : {"auto", "numpy", "compiled"}, default "auto"
        Implementation of the K-means starts and EM (:data:`BACKENDS`):
        ``"compiled"`` for 2-D data (ValueError for other D, or without
        numba), ``"numpy"`` for any D (the reference), ``"auto"``: compiled
        for 2-D data when numba is available, else numpy.

    Returns
    -------
    GMMFitResult

    Raises
    ------
    ValueError
        If X is not a finite 2-D array, ``k_range`` is empty or contains K < 1,
        there are fewer samples than the smallest K, an option is invalid, or EM
        fails for every K.  A K whose EM fails is skipped and reported in ``warnings``.
    """
    X, settings, notes = _check_sweep_arguments(
        X, k_range, criterion, random_state, n_init=n_init, tol=tol, max_iter=max_iter, reg_covar=reg_covar,
        patience=patience, min_weight=min_weight, collapse_tol=collapse_tol, resolution=resolution,
        n_effective=n_effective, backend=backend)
    fits = _sweep(X, settings, notes)
    return _package(fits, settings, _select(fits, settings, notes), notes)
