"""Proportional-odds logistic regression with a random intercept per subject (as R's ``ordinal::clmm``).

The model is ``logit P(Y_sj <= c | u_s) = theta_c - x_sj' beta - sigma u_s`` with ``u_s ~ N(0, 1)`` independent
over subjects ``s``. The marginal likelihood of subject ``s`` is ``int exp(h_s(u)) du`` with
``h_s(u) = sum_j log P(Y_sj = y_sj | u) + log phi(u)``; it is approximated by adaptive Gauss-Hermite
quadrature around the conditional mode ``u_s^`` with scale ``s^ = (-h_s''(u_s^))^(-1/2)``:

    int exp(h) du ~ sqrt(2) s^ sum_k w_k exp(h(u^ + sqrt(2) s^ z_k) + z_k^2),

``(z_k, w_k)`` the Gauss-Hermite nodes and weights. One node is the Laplace approximation, which is ``clmm``'s
default (``nAGQ = 1``); more nodes give ``clmm(..., nAGQ = K)``. The modes are found by Newton steps (every term
of ``h_s`` is concave in ``u``), the parameters ``(theta_1, log increments of theta, beta, log sigma)`` by BFGS,
and the standard errors from the numerical Hessian of the approximate log-likelihood in
``(theta, beta, log sigma)``.

A random intercept is not always estimable: when the response is constant within every subject (a clinical grade
repeated over the subject's targets), subjects' intercepts can absorb the response, the subject SD grows without
bound and the Hessian degenerates. :attr:`OrdinalMixedFit.estimable` and :attr:`OrdinalMixedFit.message` say so.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize, special, stats

from stgmm_lib.stats.ordinal import SeparationCheck, ordered_response, separation_check

__all__ = ["OrdinalMixedFit", "ordinal_logit_mixed", "MAX_SUBJECT_SD"]

MAX_SUBJECT_SD = 20.0
"""A subject SD above this (logit units) counts as diverging: the random intercept absorbs the response."""

SD_BOUNDS = (1e-5, 1e3)
"""Search range of the subject SD (logit units); at the lower bound the fit is that of the model without it."""


@dataclass
class OrdinalMixedFit:
    """Result of :func:`ordinal_logit_mixed`.

    Attributes
    ----------
    coefficients : pandas.DataFrame
        ``term, estimate, se, z, p`` for the slopes (NaN standard errors when not estimable).
    thresholds : pandas.DataFrame
        ``threshold, estimate, se`` on the logit scale.
    sd_subject : float
        Random-intercept standard deviation (logit units).
    levels : tuple of str
    n_obs, n_groups, n_agq : int
    log_likelihood : float
        Approximate marginal log-likelihood (Laplace for ``n_agq = 1``).
    converged : bool
        The optimiser met its gradient tolerance.
    estimable : bool
        Converged, subject SD below :data:`MAX_SUBJECT_SD`, Hessian positive definite, no separation.
    message : str
        Why the fit is not estimable ('' when it is).
    separation : SeparationCheck
        Of the fixed part, as for :func:`~stgmm_lib.stats.ordinal.ordinal_logit`.
    """

    coefficients: pd.DataFrame
    thresholds: pd.DataFrame
    sd_subject: float
    levels: tuple
    n_obs: int
    n_groups: int
    n_agq: int
    log_likelihood: float
    converged: bool
    estimable: bool
    message: str
    separation: SeparationCheck


class _Problem:
    """Data of one fit and the approximate negative log-likelihood."""

    def __init__(self, x: np.ndarray, codes: np.ndarray, groups: np.ndarray, n_cat: int, n_agq: int):
        self.x, self.codes, self.groups, self.n_cat = x, codes, groups, n_cat
        self.n_groups = int(groups.max()) + 1
        self.nodes, self.weights = np.polynomial.hermite.hermgauss(n_agq)
        self.k = x.shape[1]
        self._u_start = np.zeros(self.n_groups)

    def unpack(self, par: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        j = self.n_cat - 1
        theta = np.cumsum(np.concatenate([par[:1], np.exp(par[1:j])]))
        return theta, par[j: j + self.k], float(np.exp(par[-1]))

    def _cuts(self, theta: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Upper and lower cut points ``theta_c - x'beta`` and ``theta_{c-1} - x'beta`` (+-inf at the ends)."""
        ext = np.concatenate([[-np.inf], theta, [np.inf]])
        eta = self.x @ beta
        return ext[self.codes + 1] - eta, ext[self.codes] - eta

    def _loglik_terms(self, upper, lower, sigma, u_rows):
        """log P(Y = y | u) = log(F(a) - F(b)) per row and its first and second derivatives in u."""
        a, b = upper - sigma * u_rows, lower - sigma * u_rows
        fa, fb = special.expit(a), special.expit(b)
        log_fa, log_fb = -np.logaddexp(0.0, -a), -np.logaddexp(0.0, -b)
        with np.errstate(invalid="ignore", divide="ignore"):
            logp = log_fa + np.log1p(-np.exp(log_fb - log_fa))
        logp = np.where(np.isposinf(a), -np.logaddexp(0.0, b), logp)  # top category: log(1 - F(b))
        prob = np.exp(logp)
        da, db = fa * (1 - fa), fb * (1 - fb)
        d2a, d2b = da * (1 - 2 * fa), db * (1 - 2 * fb)
        g = (da - db) / prob
        return logp, -sigma * g, sigma**2 * ((d2a - d2b) / prob - g**2)

    def _h(self, upper, lower, sigma, u):
        """h_s(u) per subject with derivatives (u: one value per subject)."""
        logp, d1, d2 = self._loglik_terms(upper, lower, sigma, u[self.groups])
        h = np.bincount(self.groups, logp, self.n_groups) - 0.5 * u**2 - 0.5 * np.log(2 * np.pi)
        return h, np.bincount(self.groups, d1, self.n_groups) - u, np.bincount(self.groups, d2, self.n_groups) - 1.0

    def modes(self, upper, lower, sigma) -> tuple[np.ndarray, np.ndarray]:
        """Conditional modes and curvatures ``-h''`` per subject (Newton, step-halving)."""
        u = self._u_start.copy()
        h, g, d2 = self._h(upper, lower, sigma, u)
        if not np.all(np.isfinite(h)):
            u = np.zeros(self.n_groups)
            h, g, d2 = self._h(upper, lower, sigma, u)
        for _ in range(100):
            step = g / -d2
            t = np.ones(self.n_groups)
            for _ in range(30):
                h_new, g_new, d2_new = self._h(upper, lower, sigma, u + t * step)
                worse = h_new < h - 1e-12
                if not worse.any():
                    break
                t = np.where(worse, t / 2, t)
            u, h, g, d2 = u + t * step, h_new, g_new, d2_new
            if np.max(np.abs(g)) < 1e-11:
                break
        if np.all(np.isfinite(u)):
            self._u_start = u  # warm start for the next, nearby parameter value
        return u, -d2

    def nll(self, par: np.ndarray) -> float:
        theta, beta, sigma = self.unpack(par)
        value = self.nll_natural(theta, beta, sigma)
        return value if np.isfinite(value) else 1e300

    def nll_natural(self, theta, beta, sigma) -> float:
        if np.any(np.diff(theta) <= 0) or not np.isfinite(sigma):
            return np.inf
        upper, lower = self._cuts(theta, beta)
        u_hat, curv = self.modes(upper, lower, sigma)
        scale = 1.0 / np.sqrt(curv)
        terms = []
        for z, w in zip(self.nodes, self.weights, strict=True):
            h, _, _ = self._h(upper, lower, sigma, u_hat + np.sqrt(2.0) * scale * z)
            terms.append(np.log(w) + h + z**2)
        total = special.logsumexp(np.array(terms), axis=0) + np.log(np.sqrt(2.0) * scale)
        return float(-np.sum(total))


def ordinal_logit_mixed(data: pd.DataFrame, response: str, predictors: list[str], group: str, *,
                        levels: tuple | list | None = None, n_agq: int = 1) -> OrdinalMixedFit:
    """Fit a proportional-odds model with a random intercept per subject (``ordinal::clmm``).

    Parameters
    ----------
    data : pandas.DataFrame
        One row per observation.
    response : str
        Ordered response column.
    predictors : list of str
        Numeric explanatory columns.
    group : str
        Subject column of the random intercept.
    levels : sequence, optional
        Category order (as :func:`~stgmm_lib.stats.ordinal.ordinal_logit`).
    n_agq : int
        Quadrature nodes: 1 = Laplace approximation (``clmm``'s default), more = adaptive Gauss-Hermite.

    Returns
    -------
    OrdinalMixedFit

    Raises
    ------
    ValueError
        For missing columns, non-numeric predictors, fewer than two categories or two subjects.
    """
    from stgmm_lib.stats.ordinal import SeparationWarning, ordinal_logit

    if int(n_agq) < 1:
        raise ValueError(f"n_agq must be at least 1, got {n_agq}")
    frame, endog, levels = ordered_response(data, response, predictors, levels=levels, extra=(group,))
    groups = pd.factorize(frame[group])[0]
    if groups.max() + 1 < 2:
        raise ValueError(f"grouping column {group!r} must have at least two subjects")
    x = frame[predictors].to_numpy(float)
    codes = endog.cat.codes.to_numpy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SeparationWarning)  # only the start values; the fit has its own check
        start = ordinal_logit(frame, response, predictors, levels=levels)
    theta, beta, sigma, res = _maximise(x, codes, groups, len(levels), int(n_agq), start)
    problem = _Problem(x, codes, groups, len(levels), int(n_agq))
    j = len(levels) - 1
    at_zero = sigma <= 1.01 * SD_BOUNDS[0]
    natural = np.concatenate([theta, beta] if at_zero else [theta, beta, [np.log(sigma)]])
    with np.errstate(all="ignore"):
        hess = _hessian(lambda v: problem.nll_natural(v[:j], v[j: j + len(predictors)],
                                                      sigma if at_zero else float(np.exp(v[-1]))), natural)
        loglik = -problem.nll_natural(theta, beta, sigma)
    cov, pd_ok = _inverse_if_positive(hess)
    check = separation_check(x, codes, beta, list(predictors))
    reasons = []
    if not res.success and sigma <= MAX_SUBJECT_SD:
        reasons.append(f"optimiser did not converge ({res.message})")
    if sigma > MAX_SUBJECT_SD:
        reasons.append(f"subject SD diverges ({sigma:.3g} logits): the random intercepts absorb the response")
    if not pd_ok:
        reasons.append("Hessian not positive definite")
    if check.separated:
        reasons.append(check.message)
    se = np.sqrt(np.diag(cov)) if pd_ok else np.full(len(natural), np.nan)
    z = beta / se[j: j + len(predictors)]
    coefficients = pd.DataFrame({"term": list(predictors), "estimate": beta, "se": se[j: j + len(predictors)],
                                 "z": z, "p": 2.0 * stats.norm.sf(np.abs(z))})
    thresholds = pd.DataFrame({"threshold": [f"{levels[i]}|{levels[i + 1]}" for i in range(j)],
                               "estimate": theta, "se": se[:j]})
    return OrdinalMixedFit(coefficients, thresholds, sigma, tuple(levels), len(frame), problem.n_groups, int(n_agq),
                           float(loglik), bool(res.success), not reasons, "; ".join(reasons), check)


def _maximise(x, codes, groups, n_cat: int, n_agq: int, start) -> tuple[np.ndarray, np.ndarray, float, object]:
    """Maximum of the approximate likelihood, found on standardised predictors and mapped back.

    With ``x_s = (x - m) / s`` the linear predictor is ``x_s' beta_s = x' beta - m' beta`` for ``beta = beta_s / s``,
    so the thresholds on the original scale are ``theta = theta_s + m' beta``. The start is the model without the
    random intercept (``start``) and a subject SD of 0.5 logits.
    """
    mean, sd = x.mean(axis=0), x.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    problem = _Problem((x - mean) / sd, codes, groups, n_cat, n_agq)
    beta0 = start.coefficients["estimate"].to_numpy() * sd
    theta0 = start.thresholds["estimate"].to_numpy() - mean @ start.coefficients["estimate"].to_numpy()
    par0 = np.concatenate([theta0[:1], np.log(np.diff(theta0)), beta0, [np.log(0.5)]])
    bounds = [(None, None)] * (len(par0) - 1) + [(np.log(SD_BOUNDS[0]), np.log(SD_BOUNDS[1]))]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        res = optimize.minimize(problem.nll, par0, jac=lambda p: _gradient(problem.nll, p), method="L-BFGS-B",
                                bounds=bounds, options={"gtol": 1e-8, "ftol": 1e-15, "maxiter": 3000})
    theta_s, beta_s, sigma = problem.unpack(res.x)
    beta = beta_s / sd
    return theta_s + mean @ beta, beta, sigma, res


def _gradient(fun, par: np.ndarray, rel_step: float = 1e-6) -> np.ndarray:
    """Central-difference gradient."""
    grad = np.empty_like(par)
    for i in range(len(par)):
        h = rel_step * max(1.0, abs(par[i]))
        e = np.zeros_like(par)
        e[i] = h
        grad[i] = (fun(par + e) - fun(par - e)) / (2 * h)
    return grad


def _hessian(fun, par: np.ndarray, rel_step: float = 1e-4) -> np.ndarray:
    """Central-difference Hessian."""
    n = len(par)
    steps = rel_step * np.maximum(1.0, np.abs(par))
    hess = np.empty((n, n))
    f0 = fun(par)
    for i in range(n):
        ei = np.zeros(n)
        ei[i] = steps[i]
        hess[i, i] = (fun(par + ei) - 2 * f0 + fun(par - ei)) / steps[i] ** 2
        for k in range(i):
            ek = np.zeros(n)
            ek[k] = steps[k]
            hess[i, k] = hess[k, i] = (fun(par + ei + ek) - fun(par + ei - ek) - fun(par - ei + ek)
                                       + fun(par - ei - ek)) / (4 * steps[i] * steps[k])
    return hess


def _inverse_if_positive(hess: np.ndarray) -> tuple[np.ndarray, bool]:
    if not np.all(np.isfinite(hess)):
        return np.full(hess.shape, np.nan), False
    hess = 0.5 * (hess + hess.T)
    if np.linalg.eigvalsh(hess).min() <= 0:
        return np.full(hess.shape, np.nan), False
    return np.linalg.inv(hess), True
