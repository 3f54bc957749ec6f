"""Linear mixed models with a random intercept per subject, fitted by REML.

The fixed-effects inference reproduces what R's ``lmerTest`` package reports
(``anova(model, type = 3)`` with ``ddf = "Satterthwaite"``):

* **Type III contrasts** are built exactly as ``lmerTest`` builds them
  (``get_contrasts_type3``): estimable functions of the over-parametrised
  (indicator coded) model, orthogonalised for every term against the terms that
  contain it, expressed in treatment coding and mapped to the coding used for
  the fit. The hypotheses therefore do not depend on the contrast coding of the
  factors; the fit itself uses sum-to-zero coding (``contr.sum``) so that the
  coefficients have the usual ANOVA meaning.
* **Satterthwaite denominator degrees of freedom** use the gradient of the
  fixed-effects covariance matrix with respect to the variance parameters and
  the asymptotic covariance of those parameters (twice the inverse Hessian of
  the REML deviance), both in ``lmerTest``'s parametrisation
  ``varpar = (theta, sigma)`` with ``theta = sigma_subject / sigma`` and
  ``sigma`` the residual standard deviation. For a multi-degree-of-freedom
  contrast the F statistic is split into independent t statistics along the
  eigenvectors of ``L cov(beta) L'`` and their degrees of freedom are combined
  as in ``lmerTest::contestMD``.

The model is ``y = X beta + b_subject + e`` with ``b ~ N(0, sigma_b^2)`` and
``e ~ N(0, sigma^2)``, so ``V = sigma^2 (I + theta^2 Z Z')``. It is fitted with
:class:`statsmodels.regression.mixed_linear_model.MixedLM` (REML); the variance
ratio is then polished by a one-dimensional minimisation of the profiled REML
deviance so that the optimum is accurate to near machine precision, which the
six-significant-digit agreement with ``lmerTest`` needs. All derivatives
(gradient and Hessian of the REML deviance, Jacobian of ``cov(beta)``) are
analytic.

* **Kenward-Roger** (``ddf="kenward-roger"``): the adjusted covariance of the fixed effects and the
  Kenward-Roger denominator df and scaled F of :mod:`stgmm_lib.stats.kenward_roger`, as ``lmerTest``'s
  ``anova(model, type = 3, ddf = "Kenward-Roger")`` (through ``pbkrtest``) and, for marginal means and their
  comparisons, as ``emmeans`` computes them by default for ``lmer`` models (adjusted standard errors,
  ``pbkrtest::Lb_ddf`` df for every row).

A fit whose subject variance lies at its boundary (``theta < 1e-4``, lme4's ``isSingular`` rule) is *singular*:
observations of the same subject are then treated as independent, so a between-subject effect is tested on the
df of the observations, not of the subjects. :func:`fit_lmm` warns (:class:`SingularFitWarning`), the fit says so
(:attr:`LmmFit.singular`, :attr:`LmmFit.singular_message`) and :meth:`LmmFit.anova` records it in the table's
``attrs``.

Formulas follow the usual Wilkinson notation (``"kld ~ group * target"``,
``"y ~ (a + b) * f + x"``); variables are plain column names, and a numeric
column is treated as a factor when wrapped in ``C(...)``. Non-numeric columns
are factors with levels in sorted order (or the category order of a pandas
``Categorical``), as R orders factor levels.
"""

from __future__ import annotations

import itertools
import math
import re
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import optimize, stats

from stgmm_lib.stats.kenward_roger import KenwardRoger, kenward_roger

__all__ = [
    "LmmFit",
    "fit_lmm",
    "lmm_anova",
    "holm_adjust",
    "KenwardRoger",
    "SingularFitWarning",
    "DDF_METHODS",
]

DDF_METHODS = ("satterthwaite", "kenward-roger")
"""Denominator-df methods of the F and t tests."""

SINGULAR_TOL = 1e-4
"""A fit with ``theta = sigma_subject / sigma`` below this is singular (lme4's ``isSingular`` default)."""


class SingularFitWarning(UserWarning):
    """The subject variance of a mixed model was estimated at its boundary (0)."""

_CALL = re.compile(r"^C\((\w+)\)$")
_NAME = re.compile(r"^\w+$")


# --------------------------------------------------------------------------- formula and design


@dataclass(frozen=True)
class _Variable:
    name: str
    is_factor: bool
    levels: tuple = ()


@dataclass(frozen=True)
class _Term:
    label: str
    variables: tuple[str, ...]  # in formula order


def _parse_formula(formula: str) -> tuple[str, list[_Term], dict[str, bool]]:
    """Response name, fixed-effect terms and variables forced to factors."""
    from patsy import ModelDesc, PatsyError

    if not isinstance(formula, str) or not formula.strip():
        raise ValueError(f"formula is empty: give 'response ~ terms', e.g. 'kld ~ group * target' (got {formula!r})")
    if "~" not in formula:
        raise ValueError(f"formula {formula!r} has no '~': give 'response ~ terms'")
    if not formula.split("~", 1)[1].strip():
        raise ValueError(f"formula {formula!r} has no fixed-effect terms after '~'")
    try:
        desc = ModelDesc.from_formula(formula)
    except PatsyError as err:
        raise ValueError(f"formula {formula!r} cannot be parsed: {err.message}") from None
    if len(desc.lhs_termlist) != 1 or len(desc.lhs_termlist[0].factors) != 1:
        raise ValueError(f"formula {formula!r} must have exactly one response variable")
    response = desc.lhs_termlist[0].factors[0].code
    if not _NAME.match(response):
        raise ValueError(f"response {response!r} must be a plain column name")
    forced: dict[str, bool] = {}
    terms: list[_Term] = []
    has_intercept = False
    for term in desc.rhs_termlist:
        if not term.factors:
            has_intercept = True
            continue
        names = []
        for factor in term.factors:
            code = factor.code.replace(" ", "")
            match = _CALL.match(code)
            if match:
                names.append(match.group(1))
                forced[match.group(1)] = True
            elif _NAME.match(code):
                names.append(code)
            else:
                raise ValueError(
                    f"formula term {factor.code!r} is not supported: use plain column names or C(name)")
        terms.append(_Term(":".join(names), tuple(names)))
    if not has_intercept:
        raise ValueError(f"formula {formula!r} must keep the intercept")
    if not terms:
        raise ValueError(f"formula {formula!r} has no fixed-effect terms to test")
    return response, terms, forced


def _contrast_matrix(n_levels: int, coding: str) -> np.ndarray:
    """Coding matrix (levels x columns) for one factor."""
    if coding == "indicator":
        return np.eye(n_levels)
    if coding == "treatment":
        return np.eye(n_levels)[:, 1:]
    if coding == "sum":
        mat = np.zeros((n_levels, n_levels - 1))
        mat[: n_levels - 1] = np.eye(n_levels - 1)
        mat[-1] = -1.0
        return mat
    raise ValueError(f"unknown contrast coding {coding!r}")


def _zapsmall(x: np.ndarray, digits: int = 7) -> np.ndarray:
    """R's ``zapsmall``: round relative to the largest absolute value."""
    mx = np.max(np.abs(x)) if x.size else 0.0
    if mx > 0:
        return np.round(x, max(0, digits - int(math.ceil(math.log10(mx)))))
    return np.round(x, digits)


@dataclass
class _Design:
    variables: dict[str, _Variable]
    terms: list[_Term]

    def term_columns(self, frame: pd.DataFrame, term: _Term, coding: str,
                     all_indicator: bool = False) -> tuple[np.ndarray, list[str]]:
        """Columns of one term: factors coded, numerics multiplied in (R's column order)."""
        term_set = {frozenset(t.variables) for t in self.terms}
        cols = np.ones((len(frame), 1))
        names = [""]
        for var_name in term.variables:
            var = self.variables[var_name]
            if var.is_factor:
                rest = frozenset(term.variables) - {var_name}
                margin_present = (not rest) or rest in term_set
                this_coding = "indicator" if (all_indicator or not margin_present) else coding
                cmat = _contrast_matrix(len(var.levels), this_coding)
                codes = pd.Categorical(frame[var_name], categories=list(var.levels)).codes
                block = cmat[codes]
                if this_coding == "sum":
                    labels = [f"{var_name}[S.{lev}]" for lev in var.levels[:-1]]
                elif this_coding == "treatment":
                    labels = [f"{var_name}[{lev}]" for lev in var.levels[1:]]
                else:
                    labels = [f"{var_name}[{lev}]" for lev in var.levels]
                # R: the first factor varies fastest
                cols = np.einsum("ni,nj->nji", cols, block).reshape(len(frame), -1)
                names = [f"{n}:{lab}" if n else lab for lab in labels for n in names]
            else:
                cols = cols * frame[var_name].to_numpy(float)[:, None]
                names = [f"{n}:{var_name}" if n else var_name for n in names]
        return cols, names

    def matrix(self, frame: pd.DataFrame, coding: str, all_indicator: bool = False):
        """Design matrix with intercept, column names and term -> column indices."""
        blocks = [np.ones((len(frame), 1))]
        names = ["(Intercept)"]
        term_cols: dict[str, list[int]] = {}
        for term in self.terms:
            cols, col_names = self.term_columns(frame, term, coding, all_indicator)
            term_cols[term.label] = list(range(len(names), len(names) + len(col_names)))
            blocks.append(cols)
            names.extend(col_names)
        return np.hstack(blocks), names, term_cols


def _doolittle_unit_lower(x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Unit lower-triangular factor of the Doolittle LU decomposition (lmerTest's ``doolittle``)."""
    n = x.shape[0]
    lower = np.eye(n)
    upper = np.zeros((n, n))
    for i in range(n):
        upper[i] = x[i] - lower[i, :i] @ upper[:i]
        for j in range(i + 1, n):
            val = x[j, i] - lower[j, :i] @ upper[:i, i]
            lower[j, i] = 0.0 if abs(upper[i, i]) < eps else val / upper[i, i]
    lower[np.abs(lower) < eps] = 0.0
    return lower


def _type1_contrasts(design: _Design, x_fit: np.ndarray, term_cols: dict[str, list[int]]) -> dict[str, np.ndarray]:
    """lmerTest's type I contrasts (used by its type III table when the model has one term)."""
    lmat = _doolittle_unit_lower(x_fit.T @ x_fit).T
    return {t.label: lmat[term_cols[t.label]] for t in design.terms}


def _type3_contrasts(design: _Design, frame: pd.DataFrame, x_fit: np.ndarray) -> dict[str, np.ndarray]:
    """lmerTest's type III contrast matrices, for coefficients of ``x_fit`` (sum coding).

    As in ``lmerTest::get_contrasts_type3``, a model with a single term gets the type I
    contrasts of the fitted coding (same hypothesis; for a multi-df term the Satterthwaite
    df then depends on the coding, and the values reproduced are those for ``contr.sum``).
    """
    if len(design.terms) <= 1:
        _, _, fit_cols = design.matrix(frame, "sum")
        return _type1_contrasts(design, x_fit, fit_cols)
    x_treat, treat_names, term_cols = design.matrix(frame, "treatment")
    rd_x, rd_names, _ = design.matrix(frame, "treatment", all_indicator=True)
    lmat = _zapsmall((np.linalg.pinv(x_treat) @ rd_x).T)  # (p_rd, p)
    variables = design.variables

    def numerics(term: _Term) -> set[str]:
        return {v for v in term.variables if not variables[v].is_factor}

    contained_in = {
        t.label: [u.label for u in design.terms
                  if set(t.variables) < set(u.variables) and numerics(t) == numerics(u)]
        for t in design.terms
    }
    order = sorted(design.terms, key=lambda t: -len(t.variables))  # stable, as R's order()
    for term in order:
        containing = contained_in[term.label]
        if not containing:
            continue
        basis = lmat[:, [c for lab in containing for c in term_cols[lab]]]
        target = lmat[:, term_cols[term.label]]
        coef, *_ = np.linalg.lstsq(basis, target, rcond=None)
        lmat[:, term_cols[term.label]] = _zapsmall(target - basis @ coef)
    row_index = [rd_names.index(name) for name in treat_names]
    lmat = lmat[row_index]
    mapping = _zapsmall(np.linalg.pinv(x_treat) @ x_fit)
    out = {}
    for term in design.terms:
        lt = lmat[:, term_cols[term.label]].T
        lt = lt[np.abs(lt).sum(axis=1) > 1e-8]
        out[term.label] = lt @ mapping
    return out


# --------------------------------------------------------------------------- REML machinery


def _group_index(groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    codes, uniques = pd.factorize(groups, sort=True)
    return codes, np.bincount(codes, minlength=len(uniques))


def _profiled_reml_deviance(theta: float, y, x, codes, sizes) -> float:
    """REML deviance profiled over sigma (lme4's REML criterion), closed form per group."""
    gamma = theta * theta
    c = gamma / (1.0 + sizes * gamma)
    sx = np.zeros((len(sizes), x.shape[1]))
    np.add.at(sx, codes, x)
    sy = np.bincount(codes, weights=y, minlength=len(sizes))
    xtvx = x.T @ x - (sx * c[:, None]).T @ sx
    xtvy = x.T @ y - (sx * (c * sy)[:, None]).sum(axis=0)
    yty = y @ y - np.sum(c * sy * sy)
    chol = np.linalg.cholesky(xtvx)
    beta = np.linalg.solve(xtvx, xtvy)
    rss = yty - xtvy @ beta
    n, p = x.shape
    sigma2 = rss / (n - p)
    logdet_v0 = np.sum(np.log1p(sizes * gamma))
    logdet_x = 2.0 * np.sum(np.log(np.diag(chol)))
    return float(logdet_v0 + logdet_x + (n - p) * (1.0 + math.log(2.0 * math.pi * sigma2)))


@dataclass
class _VarparDerivatives:
    beta: np.ndarray
    vcov: np.ndarray
    jacobian: np.ndarray  # (2, p, p): d cov(beta) / d (theta, sigma)
    hessian: np.ndarray  # (2, 2) of the REML deviance
    gradient: np.ndarray  # (2,) of the REML deviance (about zero at the optimum)
    deviance: float


def _reml_derivatives(theta: float, sigma: float, y, x, codes) -> _VarparDerivatives:
    """Analytic REML quantities at ``varpar = (theta, sigma)``.

    ``V = sigma^2 (I + theta^2 J)`` with ``J = Z Z'`` (1 where two observations share a subject), and every
    first and second derivative of ``V`` with respect to ``(theta, sigma)`` is of the form ``a I + b J``, so the
    gradient and Hessian of the REML deviance need only the traces and quadratic forms of ``P`` and ``P J``
    (``P`` the REML projection): ``dD/dphi_i = tr(P V_i) - y'P V_i P y`` and
    ``d2D/dphi_i dphi_j = tr(P V_ij) - tr(P V_i P V_j) - y'P V_ij P y + 2 y'P V_i P V_j P y``.
    Memory and time are O(n^2) (dense ``P``), fine for n of a few thousand observations.
    """
    n, p = x.shape
    n_groups = int(codes.max()) + 1
    sizes = np.bincount(codes, minlength=n_groups)
    gamma = theta * theta
    onehot = np.zeros((n, n_groups))
    onehot[np.arange(n), codes] = 1.0
    c = (gamma / (1.0 + sizes * gamma))[codes]

    def group_sum(a):  # J @ a for a of shape (n,) or (n, k)
        return (onehot @ (onehot.T @ a))

    vix = (x - c[:, None] * group_sum(x)) / sigma**2  # V^-1 X
    xtvx = x.T @ vix
    vcov = np.linalg.inv(xtvx)
    vcov = 0.5 * (vcov + vcov.T)
    viy = (y - c * group_sum(y)) / sigma**2
    beta = vcov @ (x.T @ viy)
    v_inv = (np.eye(n) - c[:, None] * (onehot @ onehot.T)) / sigma**2
    proj = v_inv - vix @ vcov @ vix.T
    proj_j = group_sum(proj.T).T  # P J
    u = proj @ y
    w = group_sum(u)  # J P y
    t_p, t_pj = np.trace(proj), np.trace(proj_j)
    t_pp, t_ppj, t_pjpj = np.sum(proj * proj), np.sum(proj * proj_j.T), np.sum(proj_j * proj_j.T)
    pu, pw = proj @ u, proj @ w
    uu, uw = u @ u, u @ w
    upu, upw, wpw = u @ pu, u @ pw, w @ pw
    # (a, b) coefficients of I and J in dV/dtheta, dV/dsigma and the second derivatives
    d1 = [(0.0, 2.0 * theta * sigma**2), (2.0 * sigma, 2.0 * sigma * gamma)]
    d2 = [[(0.0, 2.0 * sigma**2), (0.0, 4.0 * theta * sigma)],
          [(0.0, 4.0 * theta * sigma), (2.0, 2.0 * gamma)]]

    def tr_p(d):
        return d[0] * t_p + d[1] * t_pj

    def quad(d):  # y'P D P y
        return d[0] * uu + d[1] * uw

    grad = np.array([tr_p(d) - quad(d) for d in d1])
    hess = np.empty((2, 2))
    for i, (ai, bi) in enumerate(d1):
        for j, (aj, bj) in enumerate(d1):
            tr_pdpd = ai * aj * t_pp + (ai * bj + bi * aj) * t_ppj + bi * bj * t_pjpj
            quad_dpd = ai * aj * upu + (ai * bj + bi * aj) * upw + bi * bj * wpw
            hess[i, j] = tr_p(d2[i][j]) - tr_pdpd - quad(d2[i][j]) + 2.0 * quad_dpd
    hess = 0.5 * (hess + hess.T)
    gsum = onehot.T @ vix  # (groups, p): X'V^-1 J V^-1 X = gsum' gsum
    xvvx = vix.T @ vix
    xvjvx = gsum.T @ gsum
    jac = np.stack([vcov @ (a * xvvx + b * xvjvx) @ vcov for a, b in d1])
    resid = y - x @ beta
    logdet_v = n * math.log(sigma**2) + float(np.sum(np.log1p(sizes * gamma)))
    _, logdet_x = np.linalg.slogdet(xtvx)
    dev = logdet_v + logdet_x + resid @ (resid - c * group_sum(resid)) / sigma**2 + (n - p) * math.log(2.0 * math.pi)
    return _VarparDerivatives(beta, vcov, jac, hess, grad, float(dev))


def _satterthwaite_nu(l_row: np.ndarray, deriv: _VarparDerivatives, varpar_vcov: np.ndarray) -> float:
    var = float(l_row @ deriv.vcov @ l_row)
    grad = np.array([l_row @ j @ l_row for j in deriv.jacobian])
    denom = float(grad @ varpar_vcov @ grad)
    return 2.0 * var**2 / denom if denom > 0 else math.inf


def _fstat_ddf(nu: np.ndarray, tol: float = 1e-8) -> float:
    """Combine the df of q independent t statistics into the F denominator df (lmerTest)."""
    if len(nu) == 1:
        return float(nu[0])
    if np.all(np.abs(np.diff(nu)) < tol):
        return float(np.mean(nu))
    if np.any(nu <= 2):
        return 2.0
    e_sum = float(np.sum(nu / (nu - 2.0)))
    return 2.0 * e_sum / (e_sum - len(nu))


# --------------------------------------------------------------------------- public API


def holm_adjust(p_values) -> np.ndarray:
    """Holm–Bonferroni adjusted p-values (as R's ``p.adjust(p, "holm")``).

    Parameters
    ----------
    p_values : array-like, shape (m,)
        Unadjusted p-values (NaN entries are kept as NaN and not counted).

    Returns
    -------
    numpy.ndarray, shape (m,)
    """
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = ~np.isnan(p)
    vals = p[ok]
    m = len(vals)
    if m == 0:
        return out
    order = np.argsort(vals, kind="stable")
    adj = np.maximum.accumulate((m - np.arange(m)) * vals[order])
    res = np.empty(m)
    res[order] = np.minimum(adj, 1.0)
    out[ok] = res
    return out


@dataclass
class LmmFit:
    """A REML random-intercept linear mixed model with lmerTest-style inference.

    Attributes
    ----------
    formula, group : str
        Model formula and the column holding the random-intercept grouping (subject).
    coef_names : list of str
        Fixed-effect coefficient names (sum-to-zero coding for factors).
    beta : numpy.ndarray, shape (p,)
        REML fixed-effect estimates.
    vcov : numpy.ndarray, shape (p, p)
        Covariance of ``beta``.
    sigma_subject, sigma_residual : float
        Random-intercept and residual standard deviations (response units).
    reml_deviance : float
        REML criterion (-2 REML log-likelihood, lme4's definition).
    varpar_vcov : numpy.ndarray, shape (2, 2)
        Asymptotic covariance of ``(theta, sigma)``: twice the inverse Hessian of the REML deviance.
    n_obs, n_groups, n_dropped : int
        Observations used, number of subjects, rows dropped for missing values.
    statsmodels_result
        The :class:`~statsmodels.regression.mixed_linear_model.MixedLMResults` the REML polish started
        from (None when statsmodels' optimisers failed and the polish started from ``theta = 1``).
    """

    formula: str
    group: str
    coef_names: list[str]
    beta: np.ndarray
    vcov: np.ndarray
    sigma_subject: float
    sigma_residual: float
    reml_deviance: float
    varpar_vcov: np.ndarray
    n_obs: int
    n_groups: int
    n_dropped: int
    statsmodels_result: object
    _design: _Design = field(repr=False)
    _frame: pd.DataFrame = field(repr=False)
    _x: np.ndarray = field(repr=False)
    _deriv: _VarparDerivatives = field(repr=False)
    _codes: np.ndarray = field(repr=False)
    _kr: KenwardRoger | None = field(default=None, repr=False)
    _type3: dict | None = field(default=None, repr=False)

    # ---- diagnostics
    @property
    def singular(self) -> bool:
        """True when the subject variance is at its boundary (``sigma_subject / sigma < 1e-4``, as lme4)."""
        return bool(self.sigma_subject < SINGULAR_TOL * self.sigma_residual)

    @property
    def singular_message(self) -> str:
        """One-line warning on the effective sample size of a singular fit ('' when the fit is not singular)."""
        if not self.singular:
            return ""
        return (f"singular fit: subject SD estimated as 0, so the {self.n_obs} rows count as independent; "
                f"effects that vary between subjects rest on {self.n_groups} subjects, not {self.n_obs} rows")

    def term_conditions(self, term: str) -> tuple[list[str], list[str]]:
        """What the type III test of ``term`` holds fixed: factors averaged over, covariates held at 0.

        A term is orthogonalised against the terms that contain it with the same covariates (its type III
        hypothesis averages over the extra factors' levels with equal weights), but not against terms that add a
        covariate: there it is tested where that covariate is 0 (its mean, if the covariate is centred).

        Parameters
        ----------
        term : str
            A term label of the model, e.g. ``"target"`` or ``"fma:target"``.

        Returns
        -------
        (averaged_over, held_at_zero) : tuple of list of str
            Factor names, covariate names (formula order, no duplicates).
        """
        labels = {t.label: t for t in self._design.terms}
        if term not in labels:
            raise ValueError(f"{term!r} is not a term of {self.formula!r}; terms: {list(labels)}")
        own = set(labels[term].variables)
        averaged, held = [], []
        for other in self._design.terms:
            extra = [v for v in other.variables if v not in own]
            if not own < set(other.variables):
                continue
            numeric_extra = [v for v in extra if not self._design.variables[v].is_factor]
            target = held if numeric_extra else averaged
            for v in (numeric_extra or extra):
                if v not in target:
                    target.append(v)
        return averaged, held

    def kenward_roger(self) -> KenwardRoger:
        """Kenward-Roger adjustment at the REML estimates (computed once)."""
        if self._kr is None:
            self._kr = kenward_roger(self._x, self._codes, self.sigma_subject**2, self.sigma_residual**2)
        return self._kr

    # ---- tests
    def contrast_test(self, lmat: np.ndarray, *, ddf: str = "satterthwaite") -> tuple[float, float, float, float]:
        """F test of ``L beta = 0``.

        Parameters
        ----------
        lmat : numpy.ndarray, shape (q, p) or (p,)
            Contrast matrix on the coefficients ``coef_names``.
        ddf : {"satterthwaite", "kenward-roger"}
            Denominator df (and, for Kenward-Roger, the adjusted covariance and scaled F).

        Returns
        -------
        (num_df, den_df, F, p) : tuple of float
        """
        method = _ddf_method(ddf)
        lmat = np.atleast_2d(np.asarray(lmat, dtype=float))
        if lmat.shape[1] != len(self.beta):
            raise ValueError(f"contrast has {lmat.shape[1]} columns, the model has {len(self.beta)} coefficients")
        vl = lmat @ self.vcov @ lmat.T
        evals, evecs = np.linalg.eigh(0.5 * (vl + vl.T))
        idx = np.argsort(evals)[::-1]
        evals, evecs = evals[idx], evecs[:, idx]
        tol = max(np.sqrt(np.finfo(float).eps) * evals[0], 0.0)
        q = int(np.sum(evals > tol))
        if q == 0:
            raise ValueError("contrast is not estimable (zero variance)")
        if method == "kenward-roger":
            return self.kenward_roger().f_test(lmat, self.beta)
        ptl = evecs[:, :q].T @ lmat
        t2 = (ptl @ self.beta) ** 2 / evals[:q]
        f_value = float(np.sum(t2) / q)
        nu = np.array([_satterthwaite_nu(row, self._deriv, self.varpar_vcov) for row in ptl])
        den_df = _fstat_ddf(nu)
        p_value = float(stats.f.sf(f_value, q, den_df))
        return float(q), float(den_df), f_value, p_value

    def anova(self, *, ddf: str = "satterthwaite") -> pd.DataFrame:
        """Type III ANOVA table (``lmerTest::anova(type = 3)``).

        Parameters
        ----------
        ddf : {"satterthwaite", "kenward-roger"}
            Denominator df method (``lmerTest``'s ``ddf = "Satterthwaite"`` / ``"Kenward-Roger"``).

        Returns
        -------
        pandas.DataFrame
            Columns ``term, num_df, den_df, F, p``, one row per fixed-effect term. ``attrs`` holds
            ``ddf`` (the method), ``singular`` (bool) and ``warning`` (:attr:`singular_message`).
        """
        method = _ddf_method(ddf)
        if self._type3 is None:  # the contrasts depend on the design only: built once per fit
            self._type3 = _type3_contrasts(self._design, self._frame, self._x)
        contrasts = self._type3
        rows = []
        for term in self._design.terms:
            num_df, den_df, f_value, p_value = self.contrast_test(contrasts[term.label], ddf=method)
            rows.append({"term": term.label, "num_df": num_df, "den_df": den_df, "F": f_value, "p": p_value})
        table = pd.DataFrame(rows, columns=["term", "num_df", "den_df", "F", "p"])
        table.attrs.update(ddf=method, singular=self.singular, warning=self.singular_message)
        return table

    # ---- estimated marginal means
    def _grid_rows(self, specs: list[str]) -> tuple[pd.DataFrame, np.ndarray]:
        """Reference grid rows (emmeans): covariates at their mean, other factors averaged equally."""
        design = self._design
        factors = [v for v in design.variables.values() if v.is_factor]
        for s in specs:
            if s not in design.variables or not design.variables[s].is_factor:
                raise ValueError(f"{s!r} is not a factor of the model {self.formula!r}")
        grid = pd.DataFrame(list(itertools.product(*[f.levels for f in factors])),
                            columns=[f.name for f in factors])
        for v in design.variables.values():
            if not v.is_factor:
                grid[v.name] = float(self._frame[v.name].mean())
        x_grid, _, _ = design.matrix(grid, "sum")
        labels = []
        rows = []
        for combo in itertools.product(*[design.variables[s].levels for s in specs]):
            mask = np.ones(len(grid), bool)
            for s, lev in zip(specs, combo, strict=True):
                mask &= (grid[s] == lev).to_numpy()
            rows.append(x_grid[mask].mean(axis=0))
            labels.append(dict(zip(specs, combo, strict=True)))
        return pd.DataFrame(labels), np.array(rows)

    def _estimates(self, lmat: np.ndarray, method: str) -> pd.DataFrame:
        est = lmat @ self.beta
        if method == "kenward-roger":
            kr = self.kenward_roger()
            se = np.sqrt(np.einsum("ij,jk,ik->i", lmat, kr.vcov_adjusted, lmat))
            df = np.array([kr.ddf(row) for row in lmat])
        else:
            se = np.sqrt(np.einsum("ij,jk,ik->i", lmat, self.vcov, lmat))
            df = np.array([_satterthwaite_nu(row, self._deriv, self.varpar_vcov) for row in lmat])
        t = est / se
        p = 2.0 * stats.t.sf(np.abs(t), df)
        return pd.DataFrame({"estimate": est, "se": se, "df": df, "t": t, "p": p})

    def emmeans(self, specs: str | list[str], *, ddf: str = "satterthwaite") -> pd.DataFrame:
        """Estimated marginal means over the reference grid (as ``emmeans``).

        Parameters
        ----------
        specs : str or list of str
            Factor(s) whose level combinations get a marginal mean.
        ddf : {"satterthwaite", "kenward-roger"}
            ``emmeans``'s ``lmer.df``; ``"kenward-roger"`` (emmeans' default) also uses the adjusted covariance
            for the standard errors.

        Returns
        -------
        pandas.DataFrame
            One row per level combination: the factor columns, ``estimate, se, df, lower, upper``
            (95 % confidence limits).
        """
        method = _ddf_method(ddf)
        specs = [specs] if isinstance(specs, str) else list(specs)
        labels, lmat = self._grid_rows(specs)
        est = self._estimates(lmat, method)
        half = stats.t.ppf(0.975, est["df"]) * est["se"]
        out = pd.concat([labels, est[["estimate", "se", "df"]]], axis=1)
        out["lower"] = est["estimate"] - half
        out["upper"] = est["estimate"] + half
        return out

    def pairwise(self, specs: str | list[str], *, by: str | None = None, adjust: str = "holm",
                 ddf: str = "satterthwaite") -> pd.DataFrame:
        """Pairwise differences of marginal means with Holm-adjusted p-values.

        Parameters
        ----------
        specs : str or list of str
            Factor(s) whose level combinations are compared.
        by : str, optional
            A further factor: comparisons are made within each of its levels, and the
            Holm adjustment is applied within each level (as ``emmeans`` does).
        adjust : {"holm", "none"}
            Multiplicity adjustment.
        ddf : {"satterthwaite", "kenward-roger"}
            As in :meth:`emmeans`.

        Returns
        -------
        pandas.DataFrame
            Columns ``[by], level_1, level_2, estimate (level_1 - level_2), se, df, t, p, p_adj``.
        """
        method = _ddf_method(ddf)
        if adjust not in ("holm", "none"):
            raise ValueError(f"adjust must be 'holm' or 'none', got {adjust!r}")
        specs = [specs] if isinstance(specs, str) else list(specs)
        all_specs = specs + ([by] if by else [])
        labels, lmat = self._grid_rows(all_specs)
        names = labels[specs].astype(str).agg(" | ".join, axis=1)
        blocks = [(None, labels.index.to_numpy())] if by is None else [
            (lev, labels.index[labels[by] == lev].to_numpy()) for lev in self._design.variables[by].levels]
        frames = []
        for lev, idx in blocks:
            pairs = list(itertools.combinations(idx, 2))
            diff = np.array([lmat[i] - lmat[j] for i, j in pairs])
            est = self._estimates(diff, method)
            est.insert(0, "level_2", [names[j] for _, j in pairs])
            est.insert(0, "level_1", [names[i] for i, _ in pairs])
            if by is not None:
                est.insert(0, by, lev)
            est["p_adj"] = holm_adjust(est["p"]) if adjust == "holm" else est["p"]
            frames.append(est)
        return pd.concat(frames, ignore_index=True)


def _ddf_method(ddf: str) -> str:
    method = str(ddf).strip().lower().replace("_", "-").replace(" ", "-")
    if method not in DDF_METHODS:
        raise ValueError(f"ddf must be one of {DDF_METHODS}, got {ddf!r}")
    return method


def fit_lmm(data: pd.DataFrame, formula: str, group: str, *, start: float | None = None) -> LmmFit:
    """Fit a random-intercept linear mixed model by REML.

    Parameters
    ----------
    data : pandas.DataFrame
        Long table, one row per observation.
    formula : str
        Fixed effects, e.g. ``"kld ~ group * target"``; factors are non-numeric columns or ``C(col)``.
    group : str
        Column with the grouping of the random intercept (the subject).
    start : float, optional
        Start of the REML search for ``theta = sigma_subject / sigma`` (>= 0). None (the default) starts from
        statsmodels' ``MixedLM`` estimate; a given start skips statsmodels (``statsmodels_result`` is then None),
        which a simulation that knows the true ratio uses to save most of the fitting time. The search covers
        ``[0, max(4 start, 10)]`` on a grid before it refines the best point, so the optimum does not depend on
        the start.

    Returns
    -------
    LmmFit

    Raises
    ------
    ValueError
        With the problem named: an empty or unparsable formula, unknown columns, a response that is missing,
        non-numeric or constant, fewer than two subjects, a single observation per subject, a between-subject
        factor with one subject per level, or a rank-deficient design (empty cells).

    Warns
    -----
    SingularFitWarning
        When the subject variance is estimated at 0 (:attr:`LmmFit.singular_message`).
    """
    response, frame, design, n_dropped = _model_frame(data, formula, group)
    x, coef_names, _ = design.matrix(frame, "sum")
    y = frame[response].to_numpy(float)
    codes, sizes = _group_index(frame[group].to_numpy())
    _check_identifiable(formula, group, design, frame, x, codes)
    sm_result, theta, sigma, deriv = _reml_optimum(y, x, codes, sizes, start=start)
    if theta == 0.0:
        # Singular fit (subject variance at its boundary): cov(beta) does not depend on theta there
        # (d cov / d theta = 0), so only sigma's variance enters the Satterthwaite df, which become
        # those of the fixed-effects-only model.
        varpar_vcov = np.array([[0.0, 0.0], [0.0, 2.0 / deriv.hessian[1, 1]]])
    else:
        varpar_vcov = 2.0 * np.linalg.inv(deriv.hessian)
    fit = LmmFit(
        formula=formula, group=group, coef_names=coef_names, beta=deriv.beta, vcov=deriv.vcov,
        sigma_subject=theta * sigma, sigma_residual=sigma, reml_deviance=deriv.deviance,
        varpar_vcov=varpar_vcov, n_obs=len(y), n_groups=len(sizes), n_dropped=n_dropped,
        statsmodels_result=sm_result, _design=design, _frame=frame, _x=x, _deriv=deriv, _codes=codes,
    )
    if fit.singular:
        warnings.warn(f"{formula}: {fit.singular_message}", SingularFitWarning, stacklevel=2)
    return fit


def _model_frame(data: pd.DataFrame, formula: str, group: str) -> tuple[str, pd.DataFrame, _Design, int]:
    """Response name, complete-case frame, design and number of dropped rows; clear errors for bad input."""
    if not isinstance(data, pd.DataFrame):
        raise ValueError("data must be a pandas DataFrame")
    response, terms, forced = _parse_formula(formula)
    var_names = sorted({v for t in terms for v in t.variables})
    missing = [c for c in [response, group, *var_names] if c not in data.columns]
    if missing:
        raise ValueError(f"columns {missing} used in formula {formula!r} / group are not in the data")
    if data[response].isna().all():
        raise ValueError(f"response {response!r} has no values (all {len(data)} rows are missing)")
    if not pd.api.types.is_numeric_dtype(data[response]) or data[response].dtype == bool:
        raise ValueError(f"response {response!r} must be numeric, got dtype {data[response].dtype}")
    frame = data[[response, group, *var_names]].copy()
    n_before = len(frame)
    frame = frame.dropna().reset_index(drop=True)
    if frame.empty:
        raise ValueError(f"no row has values in all of {[response, group, *var_names]} (formula {formula!r})")
    if not np.all(np.isfinite(frame[response].to_numpy(float))):
        raise ValueError(f"response {response!r} has infinite values")
    if np.ptp(frame[response].to_numpy(float)) == 0.0:
        raise ValueError(f"response {response!r} is constant ({frame[response].iloc[0]:g} in all "
                         f"{len(frame)} rows): there is no variation to model")
    variables = {}
    for name in var_names:
        col = frame[name]
        is_factor = forced.get(name, False) or not pd.api.types.is_numeric_dtype(col) or col.dtype == bool
        if is_factor:
            if isinstance(col.dtype, pd.CategoricalDtype):
                levels = tuple(c for c in col.cat.categories if (col == c).any())
            else:
                levels = tuple(sorted(col.unique()))
            if len(levels) < 2:
                raise ValueError(f"factor {name!r} has fewer than two levels in the data")
            variables[name] = _Variable(name, True, levels)
        else:
            variables[name] = _Variable(name, False)
    return response, frame, _Design(variables, terms), n_before - len(frame)


def _check_identifiable(formula: str, group: str, design: _Design, frame: pd.DataFrame, x: np.ndarray,
                        codes: np.ndarray) -> None:
    """Raise a ValueError naming the problem when the fixed effects or the subject variance are not estimable."""
    n, p = x.shape
    n_groups = int(codes.max()) + 1
    if n_groups < 2:
        raise ValueError(f"grouping column {group!r} must have at least two subjects, got {n_groups}")
    if n_groups == n:
        raise ValueError(f"every subject in {group!r} has a single observation: the subject variance cannot be "
                         "separated from the residual variance")
    if np.linalg.matrix_rank(x) < p:
        raise ValueError(f"the fixed-effects design of {formula!r} is rank deficient (empty cells or collinear terms)")
    if n - p < 1:
        raise ValueError(f"too few observations ({n}) for {p} fixed-effect coefficients")
    for var in design.variables.values():
        if not var.is_factor:
            continue
        per_subject = frame.groupby(group, sort=False)[var.name].nunique()
        if (per_subject == 1).all():
            counts = frame.drop_duplicates(group)[var.name].value_counts()
            if (counts == 1).all():
                raise ValueError(f"factor {var.name!r} has a single subject in every level: its effect cannot be "
                                 f"separated from the subjects' random intercepts ({group!r})")
    sums = np.zeros((n_groups, p))
    np.add.at(sums, codes, x)
    sizes = np.bincount(codes, minlength=n_groups)
    between = np.all(np.isclose(x, (sums / sizes[:, None])[codes]), axis=0)
    if np.linalg.matrix_rank(x[:, between]) >= n_groups:
        raise ValueError(f"the between-subject terms of {formula!r} take up all {n_groups} subjects of "
                         f"{group!r}: no subject df is left to estimate the subject variance")


def _reml_optimum(y, x, codes, sizes, *, start: float | None = None
                  ) -> tuple[object, float, float, _VarparDerivatives]:
    """REML estimates: statsmodels MixedLM start (or ``start``), 1-D polish of theta, Newton steps on (theta, sigma)."""
    from statsmodels.regression.mixed_linear_model import MixedLM

    n, p = x.shape
    sm_result, theta0 = None, 1.0
    if start is not None:
        if not math.isfinite(start) or start < 0.0:
            raise ValueError(f"start must be a finite ratio sigma_subject / sigma >= 0, got {start!r}")
        theta0 = float(start)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sm_result = MixedLM(y, x, groups=codes).fit(reml=True, method="lbfgs")
                theta0 = math.sqrt(max(float(np.asarray(sm_result.cov_re)[0, 0]), 0.0) / sm_result.scale)
            except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
                sm_result = None  # e.g. a boundary fit: the polish below then starts from theta = 1
    theta = _polish_theta(theta0, y, x, codes, sizes)
    gamma = theta * theta
    c = gamma / (1.0 + sizes * gamma)
    # residual variance at the profiled optimum
    sx = np.zeros((len(sizes), p))
    np.add.at(sx, codes, x)
    sy = np.bincount(codes, weights=y, minlength=len(sizes))
    xtvx = x.T @ x - (sx * c[:, None]).T @ sx
    xtvy = x.T @ y - (sx * (c * sy)[:, None]).sum(axis=0)
    beta = np.linalg.solve(xtvx, xtvy)
    sigma = math.sqrt((y @ y - np.sum(c * sy * sy) - xtvy @ beta) / (n - p))
    deriv = _reml_derivatives(theta, sigma, y, x, codes)
    for _ in range(6):  # Newton steps on the analytic gradient: optimum to machine precision
        if theta == 0.0:  # boundary (singular) fit: only sigma is free
            step = np.array([0.0, deriv.gradient[1] / deriv.hessian[1, 1]])
        else:
            step = np.linalg.solve(deriv.hessian, deriv.gradient)
        new_theta, new_sigma = max(theta - step[0], 0.0), sigma - step[1]
        if new_sigma <= 0:
            break
        trial = _reml_derivatives(new_theta, new_sigma, y, x, codes)
        if trial.deviance > deriv.deviance + 1e-9:
            break
        theta, sigma, deriv = new_theta, new_sigma, trial
        if np.all(np.abs(step) < 1e-12 * max(1.0, theta, sigma)):
            break
    return sm_result, theta, sigma, deriv


_MAX_BRACKET_WIDENINGS = 4


def _polish_theta(theta0: float, y, x, codes, sizes) -> float:
    """Minimise the profiled REML deviance over theta >= 0, starting at the statsmodels optimum."""
    def dev(t: float) -> float:
        return _profiled_reml_deviance(abs(t), y, x, codes, sizes)

    if not math.isfinite(theta0) or theta0 < 0.0:
        theta0 = 1.0  # statsmodels gave no usable start (NaN at a degenerate fit): search from theta = 1
    upper = max(4.0 * theta0, 10.0)
    for _ in range(_MAX_BRACKET_WIDENINGS):
        grid = np.concatenate([[0.0], np.geomspace(1e-3, upper, 80), [theta0]])
        vals = np.array([dev(t) for t in grid])
        if not np.isfinite(vals).any():
            raise ValueError("the profiled REML deviance is not finite at any subject-SD ratio in "
                                     f"[0, {upper:g}]: the model cannot be fitted to these data")
        best = int(np.nanargmin(np.where(np.isfinite(vals), vals, np.nan)))
        if grid[best] < 0.5 * upper or upper > 1e6:
            break
        upper *= 100.0  # the optimum lies at the top of the grid: widen it (at most to 1e7)
    sorted_grid = np.sort(grid)
    pos = int(np.searchsorted(sorted_grid, grid[best]))
    lo = sorted_grid[max(pos - 1, 0)]
    hi = sorted_grid[min(pos + 1, len(sorted_grid) - 1)]
    if hi <= lo:
        return float(grid[best])
    res = optimize.minimize_scalar(dev, bounds=(lo, hi), method="bounded",
                                   options={"xatol": 1e-12, "maxiter": 500})
    theta = abs(float(res.x))
    candidates = [(dev(theta), theta), (dev(theta0), theta0), (vals[best], float(grid[best]))]
    best_dev, best_theta = min(candidates)
    if dev(0.0) <= best_dev + 1e-10 * max(1.0, abs(best_dev)):
        return 0.0  # optimum on the boundary
    return best_theta


def lmm_anova(data: pd.DataFrame, formula: str, group: str, ddf: str = "satterthwaite") -> pd.DataFrame:
    """Type III ANOVA of a REML random-intercept model (as ``lmerTest::anova(type = 3)``).

    Parameters
    ----------
    data : pandas.DataFrame
        Long table, one row per observation.
    formula : str
        Fixed effects, e.g. ``"kld ~ group * target"``.
    group : str
        Random-intercept grouping column (subject).
    ddf : {"satterthwaite", "kenward-roger"}
        Denominator df: Satterthwaite (lmerTest's default) or Kenward-Roger (adjusted covariance and scaled F,
        as ``lmerTest`` with ``ddf = "Kenward-Roger"`` / ``pbkrtest::KRmodcomp``).

    Returns
    -------
    pandas.DataFrame
        Columns ``term, num_df, den_df, F, p``; ``attrs`` holds ``ddf``, ``singular`` and ``warning``.
    """
    return fit_lmm(data, formula, group).anova(ddf=ddf)
