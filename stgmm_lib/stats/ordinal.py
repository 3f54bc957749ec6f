"""Ordinal (proportional-odds) logistic regression, e.g. of Biceps MAS on kinematic measures (thesis 3.6).

The model is ``logit P(Y <= j | x) = theta_j - x' beta`` (the parametrisation of R's ``MASS::polr``
and ``ordinal::clm``), fitted by maximum likelihood with statsmodels' ``OrderedModel``.
statsmodels optimises the thresholds as ``theta_1`` followed by log increments
``log(theta_j - theta_{j-1})``; this module reports the thresholds on their original scale,
with standard errors from the delta method.

When several rows come from one subject (e.g. one row per subject and target while the response, a clinical
grade, is constant within the subject), the model-based standard errors treat them as independent.
``cluster="subject"`` gives cluster-robust (sandwich) standard errors instead; a random-intercept model is in
:mod:`stgmm_lib.stats.ordinal_mixed`.

Every fit carries a :class:`SeparationCheck`. With few observations per category the maximum-likelihood estimate
may not exist (the categories are (quasi-)separated by a linear combination of the predictors: along that
direction the likelihood keeps rising and the optimiser stops somewhere arbitrary) or may be barely finite
(near-separation: implausibly steep slopes). The check solves the linear programme of Konis (2007), adapted to
ordered thresholds, for a direction along which no observation's probability decreases, and flags slopes steeper
than :data:`STEEP_LOGIT_PER_SD` logits per standard deviation of their predictor.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize, stats

__all__ = ["OrdinalFit", "SeparationCheck", "SeparationWarning", "ordinal_logit", "separation_check", "MAS_GRADES", "mas_to_numeric",
           "STEEP_LOGIT_PER_SD"]

STEEP_LOGIT_PER_SD = 5.0
"""A slope above this many logits per SD of its predictor (odds ratio > 148 per SD) counts as near-separation."""

MAS_GRADES = ("0", "1", "1+", "2", "3", "4")
"""Modified Ashworth Scale grades in clinical order."""

_MAS_NUMERIC = {"0": 0.0, "1": 1.0, "1+": 1.5, "2": 2.0, "3": 3.0, "4": 4.0}


def mas_to_numeric(grades: Iterable[str | float] | pd.Series) -> np.ndarray:
    """Map MAS grade strings (``0, 1, 1+, 2, 3, 4``) to scores (``1+`` = 1.5).

    Parameters
    ----------
    grades : array-like of str or number, shape (n,)

    Returns
    -------
    numpy.ndarray of float, shape (n,)

    Raises
    ------
    ValueError
        If a grade is not one of :data:`MAS_GRADES`.
    """
    out = []
    for g in grades:
        key = str(g).strip()
        if key.endswith(".0"):
            key = key[:-2]
        if key not in _MAS_NUMERIC:
            raise ValueError(f"{g!r} is not a Modified Ashworth grade (expected one of {MAS_GRADES})")
        out.append(_MAS_NUMERIC[key])
    return np.asarray(out, dtype=float)


class SeparationWarning(RuntimeWarning):
    """An ordinal fit whose :class:`SeparationCheck` fails: its estimates and p-values are not to be trusted."""


@dataclass(frozen=True)
class SeparationCheck:
    """Whether an ordinal fit is to be trusted.

    Attributes
    ----------
    separated : bool
        A direction of the slopes and thresholds exists along which the likelihood never decreases and rises for
        some observations: the maximum-likelihood estimate does not exist ((quasi-)complete separation).
    direction : dict
        Predictor -> component of that direction (unit max-norm; empty when not separated).
    steepest : float
        Largest ``|beta_j| SD(x_j)`` (logits per SD of the predictor).
    steep_terms : tuple of str
        Predictors whose slope exceeds :data:`STEEP_LOGIT_PER_SD` logits per SD.
    """

    separated: bool
    direction: dict
    steepest: float
    steep_terms: tuple

    @property
    def trusted(self) -> bool:
        """False when the fit is separated or near-separated."""
        return not (self.separated or self.steep_terms)

    @property
    def message(self) -> str:
        """One line: what is wrong ('' when the fit is trusted)."""
        parts = []
        if self.separated:
            combo = " ".join(f"{v:+.3g}*{k}" for k, v in self.direction.items() if abs(v) > 1e-9)
            parts.append(f"separation: the likelihood keeps rising along {combo}, so the estimates are not finite")
        if self.steep_terms:
            parts.append(f"near-separation: slope of {', '.join(self.steep_terms)} above {STEEP_LOGIT_PER_SD:g} "
                         f"logits per SD (steepest {self.steepest:.3g})")
        return "; ".join(parts)


@dataclass
class OrdinalFit:
    """Result of :func:`ordinal_logit`.

    Attributes
    ----------
    coefficients : pandas.DataFrame
        ``term, estimate, se, z, p`` for the slopes ``beta`` (log odds ratio of a higher grade per unit).
    thresholds : pandas.DataFrame
        ``threshold`` (e.g. ``"1|1+"``), ``estimate, se`` on the original logit scale.
    levels : tuple of str
        Response categories in order.
    n_obs : int
    log_likelihood : float
    result
        The statsmodels ``OrderedResults``.
    cov_type : str
        ``"model"`` (inverse Hessian) or ``"cluster"`` (sandwich over the clusters).
    n_clusters : int
        Number of clusters (= ``n_obs`` for model-based standard errors).
    separation : SeparationCheck
    """

    coefficients: pd.DataFrame
    thresholds: pd.DataFrame
    levels: tuple
    n_obs: int
    log_likelihood: float
    result: object
    cov_type: str = "model"
    n_clusters: int = 0
    separation: SeparationCheck | None = None


def ordered_response(data: pd.DataFrame, response: str, predictors: list[str], *,
                     levels: tuple | list | None = None, extra: tuple = ()) -> tuple[pd.DataFrame, pd.Series, list]:
    """Complete rows, the response as an ordered categorical and its observed levels.

    Parameters
    ----------
    data : pandas.DataFrame
    response : str
        Ordered response column (grades as strings or numbers).
    predictors : list of str
        Numeric explanatory columns.
    levels : sequence, optional
        Category order; default: the MAS grade order when all values are MAS grades, else sorted.
        Categories without observations are dropped.
    extra : tuple of str
        Further columns to keep (e.g. the cluster column).

    Returns
    -------
    frame, endog, levels
    """
    missing = [c for c in [response, *predictors, *extra] if c not in data.columns]
    if missing:
        raise ValueError(f"columns {missing} are not in the data")
    if not predictors:
        raise ValueError("at least one predictor is needed")
    frame = data[[response, *predictors, *extra]].dropna()
    for col in predictors:
        if not pd.api.types.is_numeric_dtype(frame[col]):
            raise ValueError(f"predictor {col!r} must be numeric")
    y = frame[response].astype(str).str.strip().str.replace(r"\.0$", "", regex=True)
    if levels is None:
        observed = set(y)
        levels = [g for g in MAS_GRADES if g in observed] if observed <= set(MAS_GRADES) else sorted(observed)
    levels = [str(lev) for lev in levels if str(lev) in set(y)]
    unknown = set(y) - set(levels)
    if unknown:
        raise ValueError(f"response {response!r} has values {sorted(unknown)} not among levels {levels}")
    if len(levels) < 2:
        raise ValueError(f"response {response!r} needs at least two observed categories, got {levels}")
    endog = pd.Series(pd.Categorical(y, categories=levels, ordered=True), index=frame.index)
    return frame, endog, levels


def ordinal_logit(data: pd.DataFrame, response: str, predictors: list[str], *,
                  levels: tuple | list | None = None, cluster: str | None = None) -> OrdinalFit:
    """Fit a proportional-odds logistic regression.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per observation.
    response : str
        Ordered response column (e.g. ``"mas_biceps"`` with grades as strings).
    predictors : list of str
        Numeric explanatory columns (e.g. EE final angle in deg, movement time in s, EE KLD).
    levels : sequence, optional
        Category order; default: the MAS grade order when all values are MAS grades, else sorted.
        Categories without observations are dropped.
    cluster : str, optional
        Column of the clusters (e.g. ``"subject"``) for cluster-robust standard errors: statsmodels' sandwich
        ``H^-1 (sum_g s_g s_g') H^-1`` with the small-sample factor ``G/(G-1) (N-1)/(N-K)``.

    Returns
    -------
    OrdinalFit
        With its :class:`SeparationCheck`.

    Raises
    ------
    ValueError
        For missing columns, non-numeric predictors, fewer than two observed categories, fewer than two clusters,
        or a fit without finite estimates.

    Warns
    -----
    SeparationWarning
        When the fit is separated or near-separated (:attr:`SeparationCheck.trusted` False): under perfect
        separation the likelihood has no maximum, and the estimates and p-values (e.g. p = 0.997) mean nothing.
    """
    from statsmodels.miscmodels.ordinal_model import OrderedModel

    frame, endog, levels = ordered_response(data, response, predictors, levels=levels,
                                            extra=(cluster,) if cluster else ())
    exog = frame[predictors].astype(float)
    fit_kw = {}
    n_clusters = len(frame)
    if cluster is not None:
        groups = pd.factorize(frame[cluster])[0]
        n_clusters = int(groups.max()) + 1
        if n_clusters < 2:
            raise ValueError(f"cluster column {cluster!r} has fewer than two clusters")
        fit_kw = {"cov_type": "cluster", "cov_kwds": {"groups": groups}}
    model = OrderedModel(endog, exog, distr="logit")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = model.fit(method="bfgs", disp=False, maxiter=2000, gtol=1e-8, **fit_kw)
    params = np.asarray(res.params, dtype=float)
    try:
        cov = np.asarray(res.cov_params(), dtype=float)
    except ValueError:
        cov = np.full((len(params), len(params)), np.nan)
    if not np.all(np.isfinite(cov)) or not np.all(np.isfinite(params)):
        raise ValueError(f"ordinal model of {response!r} has no finite estimate or covariance "
                         "(too few observations per category, or categories perfectly separated by the predictors)")
    k = len(predictors)
    coefficients, thr = _parameter_tables(params, cov, predictors, levels)
    check = separation_check(exog.to_numpy(), endog.cat.codes.to_numpy(), params[:k], predictors)
    if not check.trusted:
        warnings.warn(f"ordinal model of {response!r} on {', '.join(predictors)}: {check.message}; its estimates and "
                      "p-values are not to be trusted (OrdinalFit.separation)", SeparationWarning, stacklevel=2)
    return OrdinalFit(coefficients, thr, tuple(levels), int(len(frame)), float(res.llf), res,
                      cov_type="cluster" if cluster else "model", n_clusters=n_clusters, separation=check)


def _parameter_tables(params: np.ndarray, cov: np.ndarray, predictors: list[str],
                      levels: list) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Slope table and thresholds on the logit scale (delta method from statsmodels' log increments)."""
    k = len(predictors)
    beta, se_beta = params[:k], np.sqrt(np.diag(cov)[:k])
    z = beta / se_beta
    coefficients = pd.DataFrame({"term": predictors, "estimate": beta, "se": se_beta, "z": z,
                                 "p": 2.0 * stats.norm.sf(np.abs(z))})
    raw = params[k:]
    thresholds = np.cumsum(np.concatenate([[raw[0]], np.exp(raw[1:])]))
    # Jacobian d theta_j / d raw_i: 1 for i = 0, exp(raw_i) for 1 <= i <= j
    jac = np.zeros((len(raw), len(raw)))
    jac[:, 0] = 1.0
    for j in range(1, len(raw)):
        jac[j, 1: j + 1] = np.exp(raw[1: j + 1])
    cov_thr = jac @ cov[k:, k:] @ jac.T
    thr = pd.DataFrame({
        "threshold": [f"{levels[j]}|{levels[j + 1]}" for j in range(len(levels) - 1)],
        "estimate": thresholds,
        "se": np.sqrt(np.diag(cov_thr)),
    })
    return coefficients, thr


def separation_check(x: np.ndarray, codes: np.ndarray, beta: np.ndarray, names: list[str]) -> SeparationCheck:
    """Separation and near-separation of a cumulative-logit fit.

    A direction ``(d_beta, d_theta)`` separates when, for every observation of category ``c``, moving along it
    does not decrease ``theta_c - x' beta`` (upper cut) nor increase ``theta_{c-1} - x' beta`` (lower cut), so
    that no probability ``P(Y = c)`` decreases; then the likelihood rises (or stays) forever along it. The
    linear programme maximises the total slack of these inequalities with every component in ``[-1, 1]``;
    a positive optimum is such a direction.

    Parameters
    ----------
    x : numpy.ndarray, shape (n, k)
        Predictors.
    codes : numpy.ndarray of int, shape (n,)
        Category index ``0 .. J-1`` of every observation (all categories observed).
    beta : numpy.ndarray, shape (k,)
        Fitted slopes.
    names : list of str
        Predictor names.

    Returns
    -------
    SeparationCheck
    """
    n, k = x.shape
    n_cat = int(codes.max()) + 1
    rows = []
    for xi, c in zip(x, codes, strict=True):
        if c < n_cat - 1:  # slack theta_c - x'b >= 0, written as x'b - theta_c <= 0
            row = np.zeros(k + n_cat - 1)
            row[:k], row[k + c] = xi, -1.0
            rows.append(row)
        if c > 0:  # slack x'b - theta_{c-1} >= 0
            row = np.zeros(k + n_cat - 1)
            row[:k], row[k + c - 1] = -xi, 1.0
            rows.append(row)
    for j in range(1, n_cat - 1):  # ordered thresholds: theta_{j-1} - theta_j <= 0
        row = np.zeros(k + n_cat - 1)
        row[k + j - 1], row[k + j] = 1.0, -1.0
        rows.append(row)
    a_ub = np.array(rows)
    objective = a_ub[: len(a_ub) - max(n_cat - 2, 0)].sum(axis=0)  # minimise minus the total slack
    res = optimize.linprog(objective, A_ub=a_ub, b_ub=np.zeros(len(a_ub)), bounds=[(-1.0, 1.0)] * a_ub.shape[1],
                           method="highs")
    scale = max(1.0, float(np.abs(x).max()))
    separated = bool(res.status == 0 and -res.fun > 1e-7 * n * scale)
    direction = {}
    if separated:
        d_beta = res.x[:k]
        top = float(np.abs(d_beta).max())
        direction = {nm: float(v / top) for nm, v in zip(names, d_beta, strict=True)} if top > 0 else {}
    per_sd = np.abs(beta) * x.std(axis=0, ddof=1)
    steep = tuple(nm for nm, v in zip(names, per_sd, strict=True) if v > STEEP_LOGIT_PER_SD)
    return SeparationCheck(separated, direction, float(per_sd.max()) if k else 0.0, steep)
