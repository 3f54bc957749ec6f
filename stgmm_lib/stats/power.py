"""Power and sample size by simulation: Monte Carlo rejection rates with their standard errors.

The power of a test at a design (sample size ``n``, effect size) is the probability that it rejects. Simulate the
study ``R`` times, analyse every replicate as the real study would be analysed, and count the rejections ``X``:

* the estimate is ``p_hat = X / R``; ``X`` is binomial, so its Monte Carlo standard error is
  ``se = sqrt(p_hat (1 - p_hat) / R)`` (:func:`mc_se`), and ``R = p (1 - p) / se^2`` replicates give a chosen
  ``se`` (:func:`reps_for_se`);
* at effect 0 the rejection rate is the test's actual level: a valid test at ``alpha`` has ``p_hat`` within
  ``alpha +- 3 se`` (:func:`level_check`); power does not fall with ``n`` beyond its noise (:func:`monotone_check`).

:func:`simulate_power` runs a design (:mod:`stgmm_lib.stats.power_designs`: the random-intercept mixed models of
chapter 3 with Satterthwaite and Kenward-Roger df, and two-sample designs of chapter 4) over a grid of sample
sizes and effects. Replicates run in blocks through joblib (so on a Dask cluster inside
:func:`stgmm_lib.parallel.dask_cluster`), behind a progress bar; each block is cached as JSON under a key of the
design, the cell, the seed and the source of the code (:mod:`stgmm_lib.cache`), and every replicate has its own
random stream, so the results depend neither on ``n_jobs`` nor on the block size. :func:`replicate_power` does the
same for replicates that already exist as data: a pool of subjects processed by the real pipeline, split into
disjoint cohorts.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from scipy import stats
from tqdm.auto import tqdm

from stgmm_lib.cache import cached_task, content_key, source_digest, write_entry

__all__ = ["POWER_COLUMNS", "PowerResult", "mc_se", "reps_for_se", "two_sample_power", "paired_t_power",
           "smallest_analytic_n", "standardized_difference",
           "simulate_power", "replicate_power", "power_summary", "level_check", "monotone_check", "smallest_n",
           "compare_power"]

POWER_COLUMNS = ["effect", "n_per_group", "ddf", "power", "se", "n_reps", "n_failed", "rejections", "singular",
                 "den_df"]
"""Columns of :attr:`PowerResult.table` (``ddf``: the test, e.g. a denominator-df method)."""

_CODE = ("stgmm_lib.stats.power", "stgmm_lib.stats.power_designs", "stgmm_lib.stats.mixed",
         "stgmm_lib.stats.kenward_roger", "stgmm_lib.stats.anova")


def mc_se(power, n_reps):
    """Monte Carlo standard error of a rejection rate, ``sqrt(p (1 - p) / R)``.

    Parameters
    ----------
    power : float or array_like
        Estimated rejection rate(s) ``p`` in [0, 1].
    n_reps : int or array_like
        Replicates behind each estimate (``R`` > 0).

    Returns
    -------
    float or numpy.ndarray
        The standard error (0 at ``p`` = 0 or 1: then ``3 / R`` bounds the rate instead, the rule of three).
    """
    p = np.asarray(power, dtype=float)
    r = np.asarray(n_reps, dtype=float)
    if np.any((p < 0) | (p > 1)) or np.any(r <= 0):
        raise ValueError("power must lie in [0, 1] and n_reps be positive")
    out = np.sqrt(p * (1.0 - p) / r)
    return float(out) if out.ndim == 0 else out


def reps_for_se(se: float, power: float = 0.5) -> int:
    """Replicates for a Monte Carlo standard error ``se`` at a rejection rate ``power`` (``p (1 - p) / se^2``,
    largest at ``p = 0.5``)."""
    if not 0.0 < se < 0.5 or not 0.0 <= power <= 1.0:
        raise ValueError(f"se must lie in (0, 0.5) and power in [0, 1], got se={se!r}, power={power!r}")
    return max(1, math.ceil(power * (1.0 - power) / se**2))


def two_sample_power(difference: float, sd: float, n: int, *, alpha: float = 0.05) -> float:
    """Exact power of the two-sided two-sample t test (equal variances) with ``n`` per group.

    Under the alternative ``T`` has a noncentral t distribution with ``2 n - 2`` df and noncentrality
    ``difference / (sd sqrt(2 / n))``; the power is ``P(|T| > t_{1 - alpha/2})``.

    Parameters
    ----------
    difference : float
        Difference of the two means (response units).
    sd : float
        Common standard deviation of one observation (response units).
    n : int
        Observations per group (>= 2).
    alpha : float
        Level of the test.
    """
    if n < 2 or sd <= 0:
        raise ValueError(f"two_sample_power needs n >= 2 and sd > 0, got n={n!r}, sd={sd!r}")
    df = 2 * n - 2
    ncp = difference / (sd * math.sqrt(2.0 / n))
    crit = stats.t.ppf(1.0 - alpha / 2.0, df)
    return float(stats.nct.sf(crit, df, ncp) + stats.nct.cdf(-crit, df, ncp))


def paired_t_power(difference: float, sd_difference: float, n: int, *, alpha: float = 0.05) -> float:
    """Exact power of the two-sided paired t test with ``n`` pairs: noncentral t with ``n - 1`` df and noncentrality
    ``difference / (sd_difference / sqrt(n))``.

    Parameters
    ----------
    difference : float
        Mean of the paired differences (response units).
    sd_difference : float
        SD of one paired difference.
    n : int
        Pairs (>= 2).
    alpha : float
        Level of the test.
    """
    if n < 2 or sd_difference <= 0:
        raise ValueError(f"paired_t_power needs n >= 2 and sd_difference > 0, got n={n!r}, sd={sd_difference!r}")
    df = n - 1
    ncp = difference / (sd_difference / math.sqrt(n))
    crit = stats.t.ppf(1.0 - alpha / 2.0, df)
    return float(stats.nct.sf(crit, df, ncp) + stats.nct.cdf(-crit, df, ncp))


def smallest_analytic_n(power: Callable[[int], float], target: float = 0.8, *, n_max: int = 1_000_000) -> int | None:
    """The smallest n >= 2 with ``power(n) >= target`` for a power that grows with n (doubling, then bisection);
    None if ``n_max`` falls short."""
    lo, hi = 2, 2
    while power(hi) < target:
        if hi >= n_max:
            return None
        lo, hi = hi, min(2 * hi, n_max)
    if hi == 2:
        return 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if power(mid) >= target else (mid, hi)
    return hi


def standardized_difference(mean_a, sd_a, n_a: int, mean_b, sd_b, n_b: int) -> float:
    """Difference of two groups in units of their pooled SD, from published means and SDs per cell.

    The cells (e.g. the targets of Table 1) are averaged: the difference is ``mean(mean_b) - mean(mean_a)``, the
    pooled variance ``((n_a - 1) mean(sd_a^2) + (n_b - 1) mean(sd_b^2)) / (n_a + n_b - 2)``.

    Parameters
    ----------
    mean_a, sd_a, mean_b, sd_b : array_like
        Means and SDs of groups a and b, one per cell.
    n_a, n_b : int
        Subjects per group.

    Returns
    -------
    float
        ``(mean_b - mean_a) / pooled SD`` (Cohen's d of one observation).
    """
    mean_a, sd_a, mean_b, sd_b = (np.asarray(v, dtype=float) for v in (mean_a, sd_a, mean_b, sd_b))
    pooled = ((n_a - 1) * np.mean(sd_a**2) + (n_b - 1) * np.mean(sd_b**2)) / (n_a + n_b - 2)
    return float((np.mean(mean_b) - np.mean(mean_a)) / math.sqrt(pooled))


# --------------------------------------------------------------------------- results


@dataclass
class PowerResult:
    """Rejection rates of a design grid and the replicates behind them.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`POWER_COLUMNS`, one row per effect, sample size and test: ``power`` (rejections over successful
        replicates at ``alpha``), ``se`` (:func:`mc_se`), ``n_failed`` (replicates whose analysis failed, e.g. a
        design left rank deficient by missing cells), ``singular`` (share of fits with subject SD 0), ``den_df``
        (median denominator df).
    replicates : pandas.DataFrame
        ``effect, n_per_group, rep, ddf, p, den_df, singular``, one row per replicate and test (failed ones have
        NaN p).
    alpha : float
    """

    table: pd.DataFrame
    replicates: pd.DataFrame
    alpha: float


def power_summary(replicates: pd.DataFrame, *, alpha: float = 0.05) -> pd.DataFrame:
    """Rejection rates (:data:`POWER_COLUMNS`) of a replicate table (``effect, n_per_group, rep, ddf, p, den_df,
    singular``); a replicate rejects when ``p < alpha``."""
    rows = []
    for (effect, n, ddf), sub in replicates.groupby(["effect", "n_per_group", "ddf"], sort=True):
        ok = sub["p"].notna()
        reps = int(ok.sum())
        rejections = int((sub.loc[ok, "p"] < alpha).sum())
        power = rejections / reps if reps else np.nan
        rows.append({"effect": effect, "n_per_group": int(n), "ddf": ddf, "power": power,
                     "se": mc_se(power, reps) if reps else np.nan, "n_reps": reps, "n_failed": int((~ok).sum()),
                     "rejections": rejections,
                     "singular": float(sub.loc[ok, "singular"].mean()) if reps else np.nan,
                     "den_df": float(sub.loc[ok, "den_df"].median()) if reps else np.nan})
    return pd.DataFrame(rows, columns=POWER_COLUMNS)


def _rows(effect: float, n: int, first: int, outcomes: list) -> list[dict]:
    rows = []
    for i, outcome in enumerate(outcomes):
        for ddf, (p, den_df) in outcome["tests"].items():
            rows.append({"effect": effect, "n_per_group": n, "rep": first + i, "ddf": ddf, "p": p,
                         "den_df": den_df, "singular": bool(outcome.get("singular", False))})
    return rows


# --------------------------------------------------------------------------- the simulation grid


def _replicate(design, n: int, effect: float, entropy: list[int]) -> dict:
    """Simulate and analyse one replicate; a failed analysis gives NaN p-values with its reason."""
    rng = np.random.default_rng(entropy)
    frame = design.simulate(n, effect, rng)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return design.analyse(frame)
    except (ValueError, np.linalg.LinAlgError) as err:
        return {"tests": {m: (float("nan"), float("nan")) for m in design.methods}, "failed": str(err)}


def _block(design, n: int, effect: float, cell: int, first: int, count: int) -> list[dict]:
    return [_replicate(design, n, effect, [cell, first + i]) for i in range(count)]


def _block_task(path: Path | None, design, n: int, effect: float, cell: int, first: int, count: int):
    return cached_task(path, lambda: {"outcomes": _block(design, n, effect, cell, first, count)})


def _cell_entropy(design_key: dict, n: int, effect: float, seed: int) -> int:
    """Seed of one cell of the grid: the same cell gets the same replicates in any grid."""
    return int(content_key(design_key, int(n), float(effect), int(seed), length=15), 16)


def simulate_power(
    design,
    n_values: Sequence[int],
    effects: Sequence[float],
    *,
    n_reps: int | Mapping[float, int],
    seed: int = 0,
    alpha: float = 0.05,
    block: int = 25,
    n_jobs: int = 1,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    desc: str = "power",
) -> PowerResult:
    """Rejection rates of a design over a grid of sample sizes and effects.

    Parameters
    ----------
    design
        A design of :mod:`stgmm_lib.stats.power_designs` (anything with ``key()``, ``methods``,
        ``simulate(n, effect, rng)`` and ``analyse(frame)``).
    n_values : sequence of int
        Sample sizes (per group for two-group designs, subjects for a covariate design).
    effects : sequence of float
        Effect sizes in the design's unit (0: the null hypothesis).
    n_reps : int or mapping
        Replicates per cell, or per effect (``{0.0: 400, 0.5: 200}``; e.g. more at effect 0 for the level check).
    seed : int
        Seed; replicate ``i`` of a cell uses the stream ``[hash(design, n, effect, seed), i]``.
    alpha : float
        Level of the tests.
    block : int
        Replicates per parallel task (and per cache entry).
    n_jobs : int
        joblib workers (-1: all cores); the results do not depend on it.
    cache_dir : path-like, optional
        Folder of the cached blocks (``power_<key>.json``: the p-values of each replicate); None disables caching.
    progress : bool
        Show a progress bar (one step per block).
    desc : str
        Label of the progress bar.

    Returns
    -------
    PowerResult
    """
    reps = {float(e): int(n_reps[e] if isinstance(n_reps, Mapping) else n_reps) for e in effects}
    if any(r < 1 for r in reps.values()) or block < 1:
        raise ValueError("n_reps and block must be positive")
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    key, code = design.key(), source_digest(*_CODE)
    tasks = []
    for effect in reps:
        for n in n_values:
            cell = _cell_entropy(key, n, effect, seed)
            for first in range(0, reps[effect], block):
                count = min(block, reps[effect] - first)
                name = content_key(key, int(n), effect, cell, first, count, code)
                tasks.append((effect, int(n), cell, first, count, cache / f"power_{name}.json" if cache else None))
    jobs = (delayed(_block_task)(path, design, n, effect, cell, first, count)
            for effect, n, cell, first, count, path in tasks)
    rows = []
    results = Parallel(n_jobs=n_jobs, return_as="generator")(jobs)
    for (effect, n, _, first, _, path), (value, status) in tqdm(zip(tasks, results, strict=True), total=len(tasks),
                                                                  desc=desc, disable=not progress, unit="block"):
        if status == "computed" and path is not None:
            write_entry(path, value)
        rows += _rows(effect, n, first, value["outcomes"])
    replicates = pd.DataFrame(rows, columns=["effect", "n_per_group", "rep", "ddf", "p", "den_df", "singular"])
    return PowerResult(power_summary(replicates, alpha=alpha), replicates, alpha)


# --------------------------------------------------------------------------- replicates that exist as data


def _cohorts(subjects: dict[str, list[str]], n: int, seed: int) -> list[dict[str, list[str]]]:
    """Disjoint cohorts of ``n`` subjects per arm: each arm's subjects shuffled once and cut into blocks of n."""
    rng = np.random.default_rng([int(seed), int(n)])
    shuffled = {arm: list(rng.permutation(sorted(ids))) for arm, ids in subjects.items()}
    count = min(len(ids) // n for ids in shuffled.values())
    return [{arm: ids[r * n:(r + 1) * n] for arm, ids in shuffled.items()} for r in range(count)]


def _analyse_cohort(analyse: Callable[[pd.DataFrame], dict], frame: pd.DataFrame) -> dict:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return analyse(frame)
    except (ValueError, np.linalg.LinAlgError) as err:
        return {"tests": {}, "failed": str(err)}


def replicate_power(
    data: pd.DataFrame,
    analyse: Callable[[pd.DataFrame], dict],
    n_values: Sequence[int],
    *,
    arm: str,
    arms: Sequence[str],
    effect: float,
    subject: str = "subject",
    methods: Sequence[str] = (),
    seed: int = 0,
    alpha: float = 0.05,
    n_jobs: int = 1,
    progress: bool = True,
) -> PowerResult:
    """Rejection rates of an analysis over disjoint cohorts drawn from a pool of subjects.

    For each sample size ``n`` every arm's subjects are shuffled (seeded by ``seed`` and ``n``) and cut into blocks
    of ``n``; cohort ``r`` holds block ``r`` of every arm, so the cohorts of one ``n`` share no subject and are
    independent replicates (``floor(pool / n)`` of them). Cohorts of different ``n`` reuse the pool.

    Parameters
    ----------
    data : pandas.DataFrame
        The pool: one or more rows per subject, with the columns ``subject`` and ``arm``.
    analyse : callable
        ``analyse(cohort_rows) -> {"tests": {test: (p, den_df)}, "singular": bool}`` (as a design's ``analyse``).
    n_values : sequence of int
        Subjects per arm.
    arm : str
        Column of the arm labels.
    arms : sequence of str
        The arms compared (their rows are used; other rows are left out).
    effect : float
        Effect label of these replicates (the table's ``effect``).
    subject : str
        Column of the subject ids.
    methods : sequence of str
        The tests ``analyse`` reports (so a failed cohort counts as failed for each).
    seed, alpha, n_jobs, progress
        As in :func:`simulate_power`.

    Returns
    -------
    PowerResult
    """
    pool = data[data[arm].isin(list(arms))]
    subjects = {a: sorted(pool.loc[pool[arm] == a, subject].astype(str).unique()) for a in arms}
    tasks = [(int(n), r, [s for ids in c.values() for s in ids]) for n in n_values
             for r, c in enumerate(_cohorts(subjects, int(n), seed))]
    ids = pool[subject].astype(str)
    jobs = (delayed(_analyse_cohort)(analyse, pool[ids.isin(members)]) for _, _, members in tasks)
    rows = []
    results = Parallel(n_jobs=n_jobs, return_as="generator")(jobs)
    for (n, r, _), outcome in tqdm(zip(tasks, results, strict=True), total=len(tasks), desc="pipeline replicates",
                                   disable=not progress, unit="cohort"):
        tests = outcome["tests"] or {m: (float("nan"), float("nan")) for m in methods}
        rows += _rows(effect, n, r, [{**outcome, "tests": tests}])
    replicates = pd.DataFrame(rows, columns=["effect", "n_per_group", "rep", "ddf", "p", "den_df", "singular"])
    return PowerResult(power_summary(replicates, alpha=alpha), replicates, alpha)


# --------------------------------------------------------------------------- reading a power table


def level_check(table: pd.DataFrame, *, alpha: float = 0.05, n_se: float = 3.0) -> pd.DataFrame:
    """The rows of effect 0 with the band ``alpha +- n_se * se`` their rejection rate must lie in.

    The standard error is that of a test at exactly ``alpha``, ``se_alpha = sqrt(alpha (1 - alpha) / R)``, so a
    rate of 0 at few replicates is judged too.

    Returns
    -------
    pandas.DataFrame
        The effect-0 rows with ``lower``, ``upper``, ``holds`` (the rate lies in the band) and ``verdict``: "keeps
        alpha" within ``2 se_alpha`` of alpha, else "conservative" (below) or "liberal" (above); a cell without
        replicates has no band, does not hold and is "no replicates".
    """
    null = table[table["effect"] == 0].copy()
    n_reps = null["n_reps"].to_numpy(float)
    se_alpha = np.sqrt(alpha * (1.0 - alpha) / np.where(n_reps > 0, n_reps, np.nan))
    null["lower"], null["upper"] = alpha - n_se * se_alpha, alpha + n_se * se_alpha
    null["holds"] = (null["power"] >= null["lower"]) & (null["power"] <= null["upper"])
    offset = (null["power"].to_numpy(float) - alpha) / se_alpha
    verdict = np.where(offset > 2, "liberal", np.where(offset < -2, "conservative", "keeps alpha"))
    null["verdict"] = np.where(n_reps > 0, verdict, "no replicates")
    return null


def monotone_check(table: pd.DataFrame, *, n_se: float = 2.0, by: Sequence[str] = ("effect", "ddf")) -> pd.DataFrame:
    """Pairs of neighbouring sample sizes where the power falls by more than ``n_se`` SEs of the difference.

    Within each group of ``by`` (rows sorted by ``n_per_group``), power at the larger n must not lie below power at
    the smaller n by more than ``n_se`` standard errors of the difference of the two rates, with the rates pooled
    (``sqrt(p (1 - p) (1/R_1 + 1/R_2))``, ``p = (X_1 + X_2) / (R_1 + R_2)``: as ``sqrt(se_1^2 + se_2^2)`` under
    equal power, and not 0 when both estimates are 0 or 1 from few replicates).

    Returns
    -------
    pandas.DataFrame
        The offending pairs (``by`` columns, ``n_small, n_large, power_small, power_large, drop, allowed``);
        empty when power is non-decreasing within its noise.
    """
    rows = []
    for keys, sub in table.groupby(list(by), sort=False):
        sub = sub.sort_values("n_per_group")
        for (_, a), (_, b) in zip(sub.iloc[:-1].iterrows(), sub.iloc[1:].iterrows(), strict=True):
            pooled = (a["power"] * a["n_reps"] + b["power"] * b["n_reps"]) / (a["n_reps"] + b["n_reps"])
            allowed = n_se * math.sqrt(pooled * (1 - pooled) * (1 / a["n_reps"] + 1 / b["n_reps"]))
            if a["power"] - b["power"] > allowed:
                rows.append({**dict(zip(by, keys if isinstance(keys, tuple) else (keys,), strict=True)),
                             "n_small": a["n_per_group"], "n_large": b["n_per_group"], "power_small": a["power"],
                             "power_large": b["power"], "drop": a["power"] - b["power"], "allowed": allowed})
    return pd.DataFrame(rows, columns=[*by, "n_small", "n_large", "power_small", "power_large", "drop", "allowed"])


def smallest_n(table: pd.DataFrame, *, target: float = 0.8, by: Sequence[str] = ("effect", "ddf")) -> pd.DataFrame:
    """The smallest sample size whose estimated power reaches ``target``, per group of ``by``.

    Returns
    -------
    pandas.DataFrame
        ``by`` columns, ``n_per_group`` (NaN when no size of the grid reaches the target), its ``power`` and
        ``se``, and ``largest_n`` with its power (what the grid reached).
    """
    rows = []
    for keys, sub in table.groupby(list(by), sort=False):
        sub = sub.sort_values("n_per_group")
        hit = sub[sub["power"] >= target]
        first = hit.iloc[0] if len(hit) else None
        last = sub.iloc[-1]
        rows.append({**dict(zip(by, keys if isinstance(keys, tuple) else (keys,), strict=True)),
                     "n_per_group": first["n_per_group"] if first is not None else np.nan,
                     "power": first["power"] if first is not None else np.nan,
                     "se": first["se"] if first is not None else np.nan,
                     "largest_n": last["n_per_group"], "power_at_largest": last["power"]})
    return pd.DataFrame(rows)


def compare_power(first: pd.DataFrame, second: pd.DataFrame, *, on: Sequence[str] = ("effect", "n_per_group", "ddf"),
                  names: tuple[str, str] = ("first", "second"), n_se: float = 2.0) -> pd.DataFrame:
    """Two estimates of the same power side by side, with the two-proportion z statistic of their difference.

    The standard error of the difference pools the two rates, ``sqrt(p (1 - p) (1/R_1 + 1/R_2))`` with
    ``p = (X_1 + X_2) / (R_1 + R_2)``, so it is not 0 when both rates are 0 or 1.

    Parameters
    ----------
    first, second : pandas.DataFrame
        Power tables (:data:`POWER_COLUMNS`), e.g. stage 1 (pipeline) and stage 2 (model).
    on : sequence of str
        Columns that identify a cell in both.
    names : (str, str)
        Suffixes of the two tables' columns.
    n_se : float
        The estimates agree when ``|z| <= n_se``.

    Returns
    -------
    pandas.DataFrame
        ``on`` columns, ``power_<name>``, ``se_<name>``, ``n_reps_<name>`` for both, ``difference``, ``se_difference``,
        ``z`` and ``agree``; only the cells present in both.
    """
    keep = [*on, "power", "se", "n_reps", "rejections"]
    a, b = names
    merged = first[keep].merge(second[keep], on=list(on), suffixes=(f"_{a}", f"_{b}"))
    pooled = (merged[f"rejections_{a}"] + merged[f"rejections_{b}"]) / (merged[f"n_reps_{a}"] + merged[f"n_reps_{b}"])
    se = np.sqrt(pooled * (1 - pooled) * (1 / merged[f"n_reps_{a}"] + 1 / merged[f"n_reps_{b}"]))
    merged["difference"] = merged[f"power_{a}"] - merged[f"power_{b}"]
    merged["se_difference"] = se
    merged["z"] = np.where(se > 0, merged["difference"] / se.where(se > 0, 1.0), 0.0)
    merged["agree"] = merged["z"].abs() <= n_se
    return merged.drop(columns=[f"rejections_{a}", f"rejections_{b}"])
