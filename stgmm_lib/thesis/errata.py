"""The printed forms of thesis eqs. 2.2 and 2.5-2.7, kept to measure what the corrections change.

The library's :mod:`stgmm_lib.mixture` and :mod:`stgmm_lib.gmr` use the corrected equations; the functions
here switch individual printed forms back on, so notebook 01 can show numerically what each erratum does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stgmm_lib.mixture import GMM

__all__ = ["gaussian_integral_on_grid", "gmr_printed_forms"]


def gaussian_integral_on_grid(n_space: int, *, printed: bool) -> float:
    """Integral of a standard Gaussian density in ``D = n_space + 1`` dimensions, by grid quadrature.

    Parameters
    ----------
    n_space : int
        The thesis's N (spatial dimensions; one more for time), 1 or 2.
    printed : bool
        Normalise by eq. 2.2's printed ``(2 pi)^(N + 1/2)`` instead of the correct ``(2 pi)^((N + 1) / 2)``.

    Returns
    -------
    float
        Dimensionless; 1 for the correct normaliser, ``(2 pi)^(-N / 2)`` for the printed one.
    """
    if n_space not in (1, 2):
        raise ValueError(f"n_space must be 1 or 2 (a grid in 2 or 3 dimensions), got {n_space!r}")
    d = n_space + 1
    grid = np.linspace(-8.0, 8.0, 161 if d <= 2 else 41)
    step = grid[1] - grid[0]
    pts = np.stack(np.meshgrid(*[grid] * d, indexing="ij"), axis=-1).reshape(-1, d)
    exponent = n_space + 0.5 if printed else d / 2
    dens = np.exp(-0.5 * np.sum(pts**2, axis=1)) / (2.0 * np.pi) ** exponent
    return float(dens.sum() * step**d)


def gmr_printed_forms(
    gmm: GMM,
    t: Any,
    *,
    printed_mean: bool = False,
    printed_var: bool = False,
    weights: bool = True,
    mixing: str = "total",
) -> tuple[np.ndarray, np.ndarray]:
    """GMR of dimension 1 on dimension 0 of a 2-D mixture, with the printed equations as options.

    With every option at its default this equals ``stgmm_lib.gmr.regress(gmm, t)``.

    Parameters
    ----------
    gmm : GMM
        Mixture over (input, output), e.g. (normalised time, scaled angle); ``gmm.dim`` must be 2.
    t : array_like, shape (N,)
        Query values of the input.
    printed_mean : bool, default False
        Eq. 2.5's printed mean, gain ``Sigma_st (Sigma_st)^-1 = 1`` instead of ``Sigma_st Sigma_tt^-1``.
    printed_var : bool, default False
        Eq. 2.5's printed conditional variance ``Sigma_ss + Sigma_st^2 / Sigma_tt`` (a plus instead of a minus).
    weights : bool, default True
        Include the mixing weights in the responsibilities (eq. 2.6 as printed drops them).
    mixing : {"total", "calinon"}, default "total"
        Law of total variance, or eq. 2.7's ``sum_i r_i^2 Sigma_hat_i``.

    Returns
    -------
    mean : ndarray, shape (N,)
        Conditional mean (output units).
    var : ndarray, shape (N,)
        Conditional variance (output units squared).
    """
    if not isinstance(gmm, GMM) or gmm.dim != 2:
        raise ValueError("gmm must be a 2-D stgmm_lib.mixture.GMM (input, output)")
    if mixing not in ("total", "calinon"):
        raise ValueError(f"mixing must be 'total' or 'calinon', got {mixing!r}")
    t = np.asarray(t, dtype=float).ravel()
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("t must be a non-empty array of finite query values")
    mu_t, mu_s = gmm.means[:, 0], gmm.means[:, 1]
    s_tt, s_st, s_ss = gmm.covariances[:, 0, 0], gmm.covariances[:, 1, 0], gmm.covariances[:, 1, 1]
    slope = np.ones_like(s_st) if printed_mean else s_st / s_tt
    mean_i = mu_s + slope * (t[:, None] - mu_t)
    var_i = s_ss + s_st**2 / s_tt if printed_var else s_ss - s_st**2 / s_tt
    log_r = -0.5 * (t[:, None] - mu_t) ** 2 / s_tt - 0.5 * np.log(s_tt)
    if weights:
        log_r = log_r + np.log(gmm.weights)
    r = np.exp(log_r - log_r.max(axis=1, keepdims=True))
    r /= r.sum(axis=1, keepdims=True)
    mean = (r * mean_i).sum(axis=1)
    if mixing == "calinon":
        var = (r**2 * var_i).sum(axis=1)
    else:
        var = (r * (var_i + (mean_i - mean[:, None]) ** 2)).sum(axis=1)
    return mean, var
