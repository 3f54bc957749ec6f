"""Study designs for :func:`stgmm_lib.stats.power.simulate_power`: simulate a study, analyse it as the kit would.

* :class:`LmmDesign` - subjects measured at several targets with a random intercept per subject (the chapter-3
  models of thesis 3.6): two groups (``y ~ group * target``, test of group) or a subject-level covariate such as
  the Biceps MAS score (``y ~ x + target``, test of x). Analysed by :func:`stgmm_lib.stats.fit_lmm` with the type III
  F test of the effect under each denominator-df method (Satterthwaite, Kenward-Roger). :func:`lmm_design` builds
  one from a fitted pilot model: its target means, its group difference per target and its variance components.
* :class:`TwoSampleDesign` - two algorithms' runs (chapter 4): independent runs tested by the one-way ANOVA of
  thesis 4.3.5 (:func:`stgmm_lib.stats.one_way_anova`), or paired runs (common random numbers) by the paired t test.

A design is frozen data: ``key()`` gives the JSON data that identify it (the simulation's seed and cache key),
``simulate(n, effect, rng)`` one replicate's rows and ``analyse(rows)`` the p-value and denominator df of every test.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from stgmm_lib.stats.anova import one_way_anova
from stgmm_lib.stats.mixed import DDF_METHODS, LmmFit, fit_lmm

__all__ = ["LmmDesign", "lmm_design", "analyse_lmm", "TwoSampleDesign", "critical_slope"]


@dataclass(frozen=True)
class LmmDesign:
    """Subjects x targets with a random intercept and a between-subject effect.

    Row ``j`` (target) of subject ``i``: ``y_ij = baseline_j + effect * profile_j * x_i + b_i + e_ij`` with
    ``b_i ~ N(0, sigma_subject^2)`` and ``e_ij ~ N(0, sigma_residual^2)``. In a two-group design ``x_i`` is 0 in
    ``groups[0]`` and 1 in ``groups[1]`` (``n`` subjects each); in a covariate design (``groups`` None) ``x_i`` is
    drawn with replacement from ``covariate`` and centred at its mean (``n`` subjects).

    Attributes
    ----------
    targets : tuple of str
        Levels of the within-subject factor ``target``.
    baseline : tuple of float
        Mean response per target: of ``groups[0]``, or at the mean covariate (response units).
    profile : tuple of float
        Effect per target at ``effect = 1`` (per unit of the covariate in a covariate design), response units.
    sigma_subject, sigma_residual : float
        Random-intercept and residual SD (response units).
    groups : tuple of (str, str) or None
        The two groups, or None for a covariate design.
    covariate : tuple of float
        Values of the subject covariate to draw from (covariate design only).
    missing : float
        Probability that a subject x target row is missing (as trials that leave a cell with too few analysed
        trials), in [0, 0.5).
    methods : tuple of str
        Denominator-df methods of the F test (:data:`stgmm_lib.stats.DDF_METHODS`).
    """

    targets: tuple[str, ...]
    baseline: tuple[float, ...]
    profile: tuple[float, ...]
    sigma_subject: float
    sigma_residual: float
    groups: tuple[str, str] | None = ("control", "stroke")
    covariate: tuple[float, ...] = ()
    missing: float = 0.0
    methods: tuple[str, ...] = DDF_METHODS

    def __post_init__(self) -> None:
        if not (len(self.targets) == len(self.baseline) == len(self.profile)) or len(self.targets) < 2:
            raise ValueError("targets, baseline and profile need the same length, at least 2 targets")
        if self.sigma_subject < 0 or self.sigma_residual <= 0:
            raise ValueError("sigma_subject must be >= 0 and sigma_residual > 0")
        if self.groups is None and np.ptp(np.asarray(self.covariate, dtype=float)) == 0:
            raise ValueError("a covariate design needs covariate values that vary")
        if not 0.0 <= self.missing < 0.5:
            raise ValueError(f"missing must lie in [0, 0.5), got {self.missing!r}")
        unknown = set(self.methods) - set(DDF_METHODS)
        if unknown:
            raise ValueError(f"unknown df method(s) {sorted(unknown)}; use {DDF_METHODS}")

    @property
    def sigma_total(self) -> float:
        """SD of one subject x target observation, ``sqrt(sigma_subject^2 + sigma_residual^2)``."""
        return math.hypot(self.sigma_subject, self.sigma_residual)

    @property
    def icc(self) -> float:
        """Share of the subject variance, ``sigma_subject^2 / sigma_total^2``."""
        return self.sigma_subject**2 / self.sigma_total**2

    @property
    def formula(self) -> str:
        return "y ~ group * target" if self.groups is not None else "y ~ x + target"

    @property
    def term(self) -> str:
        """The tested term."""
        return "group" if self.groups is not None else "x"

    def key(self) -> dict:
        return {"design": "lmm", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}

    def with_effect(self, profile) -> LmmDesign:
        """The same design with another effect profile (a number: the same at every target)."""
        values = np.broadcast_to(np.asarray(profile, dtype=float), (len(self.targets),))
        return dataclasses.replace(self, profile=tuple(float(v) for v in values))

    def simulate(self, n: int, effect: float, rng: np.random.Generator) -> pd.DataFrame:
        """One replicate: ``subject, group`` (or ``x``), ``target, y``; ``n`` subjects per group (or in all)."""
        t = len(self.targets)
        if self.groups is not None:
            labels = np.repeat(np.array(self.groups), n)
            x = np.repeat([0.0, 1.0], n)
            ids = [f"{g}{i + 1}" for g in self.groups for i in range(n)]
        else:
            values = np.asarray(self.covariate, dtype=float)
            x = rng.choice(values, size=n) - values.mean()
            ids = [f"s{i + 1}" for i in range(n)]
        m = len(ids)
        b = rng.normal(0.0, self.sigma_subject, m)
        e = rng.normal(0.0, self.sigma_residual, (m, t))
        y = np.asarray(self.baseline) + effect * np.outer(x, self.profile) + b[:, None] + e
        frame = pd.DataFrame({"subject": np.repeat(ids, t), "target": np.tile(self.targets, m), "y": y.ravel()})
        if self.groups is not None:
            frame.insert(1, "group", np.repeat(labels, t))
        else:
            frame.insert(1, "x", np.repeat(x, t))
        if self.missing:
            frame = frame[rng.random(len(frame)) >= self.missing].reset_index(drop=True)
        return frame

    def analyse(self, frame: pd.DataFrame) -> dict:
        """Fit ``formula`` by REML (started at the true variance ratio) and test ``term`` under each df method."""
        start = self.sigma_subject / self.sigma_residual
        return analyse_lmm(frame, self.formula, self.term, methods=self.methods, start=start)


def analyse_lmm(frame: pd.DataFrame, formula: str, term: str, *, group: str = "subject",
                methods=DDF_METHODS, start: float | None = None) -> dict:
    """p-value and denominator df of the type III F test of ``term`` under each df method, and the singular flag.

    Returns
    -------
    dict
        ``{"tests": {method: (p, den_df)}, "singular": bool}`` (what :mod:`stgmm_lib.stats.power` collects).
    """
    fit = fit_lmm(frame, formula, group, start=start)
    tests = {}
    for method in methods:
        row = fit.anova(ddf=method).set_index("term").loc[term]
        tests[method] = (float(row["p"]), float(row["den_df"]))
    return {"tests": tests, "singular": fit.singular}


def lmm_design(fit: LmmFit, *, factor: str = "group", target: str = "target", levels: tuple[str, str] | None = None,
               missing: float = 0.0, methods=DDF_METHODS) -> LmmDesign:
    """A two-group design with the target means, group difference and variance components of a fitted model.

    Parameters
    ----------
    fit : LmmFit
        A pilot fit of ``response ~ factor * target`` (or ``factor + target``).
    factor, target : str
        The between-subject factor with two levels and the within-subject factor.
    levels : (str, str), optional
        Reference level and compared level of ``factor`` (default: its levels in the fit's order).
    missing : float
        Probability of a missing subject x target row in the simulated studies.
    methods : tuple of str
        Denominator-df methods.

    Returns
    -------
    LmmDesign
        ``baseline``: the reference level's marginal mean per target; ``profile``: the compared level minus the
        reference per target (effect 1 is the pilot's estimate); the pilot's subject and residual SDs.
    """
    cells = fit.emmeans([factor, target]).set_index([factor, target])["estimate"]
    found = tuple(dict.fromkeys(cells.index.get_level_values(0)))
    if len(found) != 2:
        raise ValueError(f"factor {factor!r} must have two levels in the fit, it has {list(found)}")
    ref, other = levels if levels is not None else found
    targets = tuple(dict.fromkeys(cells.index.get_level_values(1)))
    baseline = tuple(float(cells[(ref, t)]) for t in targets)
    profile = tuple(float(cells[(other, t)] - cells[(ref, t)]) for t in targets)
    return LmmDesign(targets=tuple(str(t) for t in targets), baseline=baseline, profile=profile,
                     sigma_subject=float(fit.sigma_subject), sigma_residual=float(fit.sigma_residual),
                     groups=(str(ref), str(other)), missing=missing, methods=tuple(methods))


def critical_slope(covariate, *, icc: float, n_targets: int, alpha: float = 0.05) -> float:
    """The slope (per unit of the covariate, in SDs of one observation) whose t statistic equals the critical value
    in a balanced design with these subjects.

    With ``T`` rows per subject and a random intercept, the slope of a subject-level covariate is estimated from
    the subject means: ``Var(slope) = (icc + (1 - icc) / T) / sum((x - mean x)^2)`` in units of the total variance,
    on ``n - 2`` df. The slope at which the expected t equals ``t_{1 - alpha/2, n-2}`` is the smallest one such a study
    reports as significant "on average"; a study of that size has about 50 % power for it.

    Parameters
    ----------
    covariate : array_like
        The covariate of each subject (e.g. the Biceps MAS scores of the thesis's subjects with stroke).
    icc : float
        Subject share of the variance, in [0, 1).
    n_targets : int
        Rows per subject.
    alpha : float
        Level of the test.
    """
    x = np.asarray(covariate, dtype=float)
    sxx = float(np.sum((x - x.mean()) ** 2))
    if len(x) < 3 or sxx == 0 or not 0 <= icc < 1 or n_targets < 1:
        raise ValueError("critical_slope needs at least 3 subjects with varying covariate, 0 <= icc < 1, T >= 1")
    se = math.sqrt((icc + (1.0 - icc) / n_targets) / sxx)
    return float(stats.t.ppf(1.0 - alpha / 2.0, len(x) - 2) * se)


@dataclass(frozen=True)
class TwoSampleDesign:
    """Two groups of ``n`` runs each with normal responses (chapter 4: trials until convergence).

    ``effect`` is the difference of the means (``groups[1]`` minus ``groups[0]``, response units). With
    ``correlation`` None the runs are independent and tested by the one-way ANOVA of thesis 4.3.5 (as Table B8.2);
    with a correlation the runs come in pairs (run ``r`` of both groups shares its random numbers) and are tested by
    the paired t test.

    Attributes
    ----------
    baseline : float
        Mean of ``groups[0]``.
    sds : (float, float)
        SD of one run in each group.
    correlation : float or None
        Correlation of paired runs, or None for independent runs.
    groups : (str, str)
    """

    baseline: float
    sds: tuple[float, float]
    correlation: float | None = None
    groups: tuple[str, str] = ("Dynamic_AS", "Static_AS")

    def __post_init__(self) -> None:
        if min(self.sds) <= 0:
            raise ValueError("sds must be positive")
        if self.correlation is not None and not -1 < self.correlation < 1:
            raise ValueError("correlation must lie in (-1, 1)")

    @property
    def methods(self) -> tuple[str, ...]:
        return ("one-way ANOVA",) if self.correlation is None else ("paired t",)

    @property
    def difference_sd(self) -> float:
        """SD of the difference of one run of each group."""
        rho = 0.0 if self.correlation is None else self.correlation
        a, b = self.sds
        return math.sqrt(a * a + b * b - 2 * rho * a * b)

    def key(self) -> dict:
        return {"design": "two-sample", **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}

    def simulate(self, n: int, effect: float, rng: np.random.Generator) -> pd.DataFrame:
        """One replicate: ``run, algorithm, trials``, ``n`` runs per group."""
        z = rng.standard_normal((2, n))
        if self.correlation is not None:
            z[1] = self.correlation * z[0] + math.sqrt(1 - self.correlation**2) * z[1]
        y = np.array([self.baseline, self.baseline + effect])[:, None] + np.asarray(self.sds)[:, None] * z
        return pd.DataFrame({"run": np.tile(np.arange(1, n + 1), 2), "algorithm": np.repeat(self.groups, n),
                             "trials": y.ravel()})

    def analyse(self, frame: pd.DataFrame) -> dict:
        if self.correlation is None:
            table = one_way_anova(frame, response="trials", factor="algorithm")
            within = table.loc["Within Groups", "df"]
            return {"tests": {"one-way ANOVA": (float(table.loc["Between Groups", "Sig."]), float(within))}}
        wide = frame.pivot(index="run", columns="algorithm", values="trials")
        result = stats.ttest_rel(wide[self.groups[1]], wide[self.groups[0]])
        return {"tests": {"paired t": (float(result.pvalue), float(len(wide) - 1))}}
