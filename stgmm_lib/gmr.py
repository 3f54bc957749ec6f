"""Gaussian mixture regression (thesis section 2.2.3).

Given a joint mixture over (input t, output s), GMR returns the conditional
mean and covariance of s given t.  Per component i (thesis eq. 2.5, corrected)

    s_hat_i(t)   = mu_s,i + Sigma_st,i Sigma_tt,i^-1 (t - mu_t,i)
    Sigma_hat_i  = Sigma_ss,i - Sigma_st,i Sigma_tt,i^-1 Sigma_ts,i

(the thesis prints ``(Sigma_st,i)^-1`` in the mean and a ``+`` in the
covariance).  The components are mixed with the responsibilities (eq. 2.6,
with the mixing weights that the printed equation omits)

    r_i(t) = w_i g(t | mu_t,i, Sigma_tt,i) / sum_j w_j g(t | mu_t,j, Sigma_tt,j)

and ``s_hat = sum_i r_i s_hat_i`` (eq. 2.7).  Two conditional covariances are
available:

* ``"total"`` -- the exact covariance of the conditional mixture (law of
  total variance): ``sum_i r_i (Sigma_hat_i + (s_hat_i - s_hat)(s_hat_i - s_hat)^T)``;
* ``"calinon"`` -- eq. 2.7's ``sum_i r_i^2 Sigma_hat_i`` (the covariance of a
  weighted sum of independent estimates; it ignores the spread between the
  component means and shrinks where components overlap).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import numpy as np

from .mixture import GMM, check_dims

__all__ = ["regress", "conditional_components", "EXTRAPOLATION_SD"]

EXTRAPOLATION_SD = 8.0
"""A query farther than this many input standard deviations from every component of a mixture of two or more
components is an extrapolation :func:`regress` warns about."""


def conditional_components(
    gmm: GMM, in_dims: Sequence[int] = (0,), out_dims: Sequence[int] = (1,)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-component regression matrices of the conditional ``s | t``.

    Parameters
    ----------
    gmm : GMM
    in_dims, out_dims : sequence of int
        Input (conditioning) and output dimensions; disjoint.

    Returns
    -------
    gain : ndarray, shape (K, d_out, d_in)
        ``A_i = Sigma_st,i Sigma_tt,i^-1``.
    cond_cov : ndarray, shape (K, d_out, d_out)
        ``Sigma_ss,i - A_i Sigma_ts,i`` (symmetrised).
    chol_tt : ndarray, shape (K, d_in, d_in)
        Lower Cholesky factors of ``Sigma_tt,i``.
    """
    if not isinstance(gmm, GMM):
        raise ValueError(f"gmm must be a stgmm_lib.mixture.GMM, got {type(gmm).__name__}")
    i_in = check_dims(in_dims, gmm.dim, "in_dims")
    i_out = check_dims(out_dims, gmm.dim, "out_dims")
    if np.intersect1d(i_in, i_out).size:
        raise ValueError(f"in_dims {list(i_in)} and out_dims {list(i_out)} overlap")
    cov = gmm.covariances
    s_tt = cov[:, i_in][:, :, i_in]
    s_st = cov[:, i_out][:, :, i_in]
    s_ss = cov[:, i_out][:, :, i_out]
    chol_tt = np.linalg.cholesky(s_tt)
    # A = S_st S_tt^-1  <=>  S_tt A^T = S_ts, solved with the Cholesky factor
    gain = np.swapaxes(_chol_solve(chol_tt, np.swapaxes(s_st, 1, 2)), 1, 2)
    cond = s_ss - gain @ np.swapaxes(s_st, 1, 2)
    cond = 0.5 * (cond + np.swapaxes(cond, 1, 2))
    return gain, cond, chol_tt


def _chol_solve(chol: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``(L L^T) x = b`` for batches of lower-triangular ``L``."""
    y = np.linalg.solve(chol, b)
    return np.linalg.solve(np.swapaxes(chol, 1, 2), y)


def _warn_extrapolation(x: np.ndarray, nearest_sd: np.ndarray, n_components: int) -> None:
    """RuntimeWarning for queries far from every component of a mixture (see :func:`regress`)."""
    far = nearest_sd > EXTRAPOLATION_SD
    if n_components < 2 or not far.any():
        return
    worst = int(np.argmax(nearest_sd))
    warnings.warn(f"GMR extrapolates: {int(far.sum())} of {len(x)} queries lie more than {EXTRAPOLATION_SD:g} input "
                  f"SDs from every component (farthest: {x[worst].tolist()} at {nearest_sd[worst]:.3g} SDs); there "
                  "the result is the nearest component's line continued outside the data", RuntimeWarning,
                  stacklevel=3)


def regress(
    gmm: GMM,
    x: Any,
    in_dims: Sequence[int] = (0,),
    out_dims: Sequence[int] = (1,),
    covariance: str = "total",
) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian mixture regression of ``out_dims`` on ``in_dims`` at query points.

    Parameters
    ----------
    gmm : GMM
        Joint mixture, e.g. over (normalised time, scaled angle).
    x : array_like, shape (N,) or (N, d_in)
        Query values of the input dimensions (e.g. normalised time; a 1-D
        array is N queries when ``d_in == 1``).
    in_dims, out_dims : sequence of int, default (0,) and (1,)
        Input and output dimensions of the mixture.
    covariance : {"total", "calinon"}, default "total"
        ``"total"``: law of total variance (exact covariance of the
        conditional mixture); ``"calinon"``: eq. 2.7's ``sum_i r_i^2 Sigma_hat_i``.

    Returns
    -------
    mean : ndarray, shape (N, d_out)
        Conditional mean ``E[s | t]`` (units of the output dimensions).
    cov : ndarray, shape (N, d_out, d_out)
        Conditional covariance (output units squared).

    Warns
    -----
    RuntimeWarning
        When a query lies more than :data:`EXTRAPOLATION_SD` input standard
        deviations (Mahalanobis distance) from every component of a mixture
        of two or more components: there the responsibilities are decided by
        the components' far tails, and the result is the nearest component's
        straight line continued far outside the data the mixture was fitted
        to (e.g. -2.4e6 at t = 1e6 for trajectories on [0, 1]). A single
        component is a linear regression, defined for every query.

    Notes
    -----
    Vectorised over queries and components.  The responsibilities are
    computed with log-sum-exp, so queries far from every component (where
    all densities underflow) still give the nearest component's conditional
    instead of NaN.
    """
    if covariance not in ("total", "calinon"):
        raise ValueError(f"covariance must be 'total' or 'calinon', got {covariance!r}")
    gain, cond, chol_tt = conditional_components(gmm, in_dims, out_dims)
    i_in = np.atleast_1d(np.asarray(in_dims))
    i_out = np.atleast_1d(np.asarray(out_dims))
    d_in = i_in.size
    x = np.asarray(x, dtype=float)
    if x.ndim == 0:
        x = x.reshape(1, 1)
    elif x.ndim == 1:
        x = x[:, None] if d_in == 1 else x[None, :]
    if x.ndim != 2 or x.shape[1] != d_in:
        raise ValueError(f"x must have shape (N, {d_in}) for in_dims={list(i_in)}, got shape {np.shape(x)}")
    if x.shape[0] == 0:
        raise ValueError("x is empty")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x contains {int(np.count_nonzero(~np.isfinite(x)))} NaN or infinite value(s)")

    mu_t = gmm.means[:, i_in]  # (K, d_in)
    mu_s = gmm.means[:, i_out]  # (K, d_out)
    diff = x[:, None, :] - mu_t[None]  # (N, K, d_in)

    # log responsibilities: log w_i + log g(t | mu_t,i, Sigma_tt,i), normalised by log-sum-exp
    if d_in == 1:
        sd = chol_tt[:, 0, 0]
        z = diff[..., 0] / sd[None]
        maha = z * z
        log_det = 2.0 * np.log(sd)
    else:
        z = np.linalg.solve(chol_tt[None], diff[..., None])[..., 0]
        maha = np.einsum("nkd,nkd->nk", z, z)
        log_det = 2.0 * np.log(np.diagonal(chol_tt, axis1=1, axis2=2)).sum(axis=1)
    _warn_extrapolation(x, np.sqrt(maha.min(axis=1)), gmm.n_components)
    log_r = np.log(np.maximum(gmm.weights, np.finfo(float).tiny))[None] - 0.5 * (
        maha + log_det[None] + d_in * math.log(2.0 * math.pi)
    )
    log_r -= log_r.max(axis=1, keepdims=True)
    r = np.exp(log_r)
    r /= r.sum(axis=1, keepdims=True)  # (N, K)

    # component conditional means  s_hat_i(t) = mu_s,i + A_i (t - mu_t,i)
    if d_in == 1:
        m_i = mu_s[None] + diff[..., 0:1] * gain[None, :, :, 0]  # (N, K, d_out)
    else:
        m_i = mu_s[None] + np.einsum("koi,nki->nko", gain, diff)
    mean = np.einsum("nk,nko->no", r, m_i)

    if covariance == "calinon":
        cov = np.einsum("nk,kab->nab", r * r, cond)
    else:
        dev = m_i - mean[:, None, :]
        cov = np.einsum("nk,kab->nab", r, cond) + np.einsum("nk,nka,nkb->nab", r, dev, dev)
    return mean, cov
