"""The chapter-3 model sweep and KLD scoring in one call (thesis 3.5), as notebooks 04 and 05 run it.

:func:`run_kld_analysis` fits the per-subject ST-GMMs (cached, parallel: :mod:`stgmm_lib.stroke.subject_models`),
computes the nearest-neighbour KLD scores (:mod:`stgmm_lib.stroke.nn_kld`), the Monte Carlo value of every score
pair, and the split-half noise floor.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from stgmm_lib.stroke.nn_kld import kld_scores, montecarlo_scores, noise_floor
from stgmm_lib.stroke.subject_models import JOINTS, SubjectModelSet, fit_subject_models

__all__ = ["KldRun", "run_kld_analysis", "SCORE_COLUMNS", "sweep_settings", "floor_subjects", "check_cohort"]

SCORE_COLUMNS = ["subject", "group", "joint", "target", "kld", "neighbour", "k", "kld_mc"]
"""Columns of ``ch3_kld_scores.csv``."""


@dataclass
class KldRun:
    """Everything :func:`run_kld_analysis` computed.

    Attributes
    ----------
    models : SubjectModelSet
        The full-data models.
    scores : pandas.DataFrame
        :data:`SCORE_COLUMNS`: nearest-neighbour score (``kld``, method of the run), the neighbour, the
        subject's K and the Monte Carlo symmetric KL of the same pair (``kld_mc``).
    matrices : dict
        ``(joint, target) -> KL matrix`` (rows: subjects, columns: controls).
    floor : pandas.DataFrame or None
        Split-half noise floor (``subject, group, joint, target, kld_split``).
    n_fitted, n_cached : int
        Models fitted in this run and loaded from the cache (full-data and split-half together).
    """

    models: SubjectModelSet
    scores: pd.DataFrame
    matrices: dict
    floor: pd.DataFrame | None
    n_fitted: int
    n_cached: int


def run_kld_analysis(
    trajectories: pd.DataFrame,
    *,
    joints: Iterable[str] = JOINTS,
    subjects: Iterable[str] | None = None,
    k_range: Iterable[int] = range(2, 31),
    method: str = "variational",
    time_column: str = "t_s",
    random_state: int = 0,
    mc_samples: int = 10_000,
    floor_subjects: Iterable[str] | None = None,
    fit_options: dict | None = None,
    n_jobs: int = -1,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> KldRun:
    """Fit the ST-GMMs, score every subject against its nearest control, and measure the error sources.

    Parameters
    ----------
    trajectories : pandas.DataFrame
        Tidy trajectories of the recordings pipeline.
    joints, subjects
        Cells to model (default EE, SA, SE and all subjects).
    k_range : iterable of int
        Candidate K of the BIC sweep (thesis: 2..30).
    method : str
        KL approximation of the scores (default variational, as in the thesis).
    time_column : str, default "t_s"
        Time axis of the models: ``t_s`` (normalised time times the subject's mean movement time to the target, s,
        the thesis's "adapted duration") or ``t`` (normalised time in [0, 1], so a score leaves out duration).
    random_state : int
        Seed of the fits and of the Monte Carlo estimates.
    mc_samples : int
        Monte Carlo samples per direction for ``kld_mc`` (0: skip); cached in ``cache_dir`` like the models, one
        entry per pair.
    floor_subjects : iterable of str, "all" or None
        Subjects whose cells get split-half fits for the noise floor (None: none; "all": every subject).
    fit_options : dict, optional
        Further options of :func:`stgmm_lib.mixture.fit_gmm` (e.g. ``collapse_tol`` or ``resolution``: the covariance
        floor that keeps components off the point masses eq. 3.3 creates at the trials' pinned ends; the scores
        depend on it, see :mod:`stgmm_lib.stroke.subject_models`).
    n_jobs : int
        joblib workers for the fits, the divergences and the Monte Carlo pairs (-1: all cores); inside
        :func:`stgmm_lib.parallel.dask_cluster` they run on the cluster. The results do not depend on it.
    cache_dir : path-like, optional
        Cache folder (e.g. ``out_dir/cache/subject_models``): the models, one row of divergences per model
        (:mod:`stgmm_lib.stroke.kl_pairs`) and one Monte Carlo value per pair; a rerun computes only what changed.
    progress : bool

    Returns
    -------
    KldRun
    """
    common = dict(joints=joints, k_range=k_range, random_state=random_state, n_jobs=n_jobs, fit_options=fit_options,
                  time_column=time_column,
                  cache_dir=Path(cache_dir) if cache_dir is not None else None, progress=progress)
    models = fit_subject_models(trajectories, subjects=subjects, **common)
    scores, matrices = kld_scores(models, method=method, progress=progress, n_jobs=n_jobs,
                                  cache_dir=common["cache_dir"])
    if mc_samples:
        scores = montecarlo_scores(models, scores, n_samples=mc_samples, random_state=random_state,
                                   progress=progress, n_jobs=n_jobs, cache_dir=common["cache_dir"])
    else:
        scores = scores.assign(kld_mc=float("nan"))
    n_fitted, n_cached = models.n_fitted, models.n_cached
    floor = None
    if floor_subjects is not None:
        chosen = None if floor_subjects == "all" else list(floor_subjects)
        if chosen is None and subjects is not None:
            chosen = list(subjects)
        halves = [fit_subject_models(trajectories, subjects=chosen, half=h, **common) for h in (0, 1)]
        floor = noise_floor(*halves, method=method)
        n_fitted += sum(h.n_fitted for h in halves)
        n_cached += sum(h.n_cached for h in halves)
    return KldRun(models, scores[SCORE_COLUMNS], matrices, floor, n_fitted, n_cached)


def sweep_settings(quick: bool) -> dict:
    """Settings of the model sweep in full and quick mode (shared by notebooks 04 and 05 so both hit the cache).

    Full mode is the thesis's sweep, K = 2..30, with Monte Carlo values from 10 000 samples per direction (cached) and the
    split-half noise floor of four subjects per group (all their joints and targets). Quick mode: K = 2..8,
    2 000 samples, noise floor of one subject per group.
    """
    if quick:
        return {"k_range": range(2, 9), "mc_samples": 2_000, "floor_per_group": 1}
    return {"k_range": range(2, 31), "mc_samples": 10_000, "floor_per_group": 4}


def floor_subjects(trajectories: pd.DataFrame, per_group: int | None):
    """Subjects for the noise floor: ``"all"`` when ``per_group`` is None, else the first ``per_group`` per group."""
    if per_group is None:
        return "all"
    firsts = trajectories.drop_duplicates("subject").sort_values("subject").groupby("group")["subject"]
    return sorted(s for _, names in firsts for s in names.head(per_group))


def check_cohort(trajectories: pd.DataFrame, *, min_controls: int = 2, min_stroke: int = 1, min_trials: int = 2,
                 purpose: str = "the per-subject models and nearest-neighbour KLD (notebook 04)") -> None:
    """Raise a ValueError saying what is missing when a cohort is too small for the chapter-3 models.

    A subject counts when it has at least ``min_trials`` analysed trials to at least one target (a model needs
    repeated movements). Every control is compared with the *other* controls and every subject with stroke with the
    controls, so at least two controls are needed; the group comparisons of notebook 05 need two per group.

    Parameters
    ----------
    trajectories : pandas.DataFrame
        The tidy trajectories (``subject, group, target, trial``; ``set, session`` when present).
    min_controls, min_stroke : int
        Fewest usable subjects per group.
    min_trials : int
        Fewest trials to one target for a subject to count.
    purpose : str
        What the check is for, in the message.

    Raises
    ------
    ValueError
        Listing the usable subjects per group, the subjects with too few trials and what to add.
    """
    keys = [c for c in ("subject", "group", "target", "session", "set", "trial") if c in trajectories.columns]
    trials = trajectories[keys].drop_duplicates()
    per_cell = trials.groupby(["group", "subject", "target"]).size()
    best = per_cell.groupby(["group", "subject"]).max() if len(per_cell) else pd.Series(dtype=int)
    usable = {g: sorted(s for (grp, s), n in best.items() if grp == g and n >= min_trials) for g in ("control", "stroke")}
    few = sorted(f"{s} ({n} trial(s) per target at most)" for (_, s), n in best.items() if n < min_trials)
    needs = {"control": min_controls, "stroke": min_stroke}
    short = [f"{needs[g] - len(usable[g])} more {'control' if g == 'control' else 'stroke'} subject(s)"
             for g in needs if len(usable[g]) < needs[g]]
    if short:
        found = "; ".join(f"{g}: {', '.join(usable[g]) or 'none'}" for g in needs)
        raise ValueError(
            f"the cohort is too small for {purpose}: it needs at least {min_controls} control subject(s) and "
            f"{min_stroke} subject(s) with stroke, each with at least {min_trials} analysed trials to a target; "
            f"usable subjects - {found}" + (f"; too few trials: {', '.join(few)}" if few else "")
            + f". Missing: {' and '.join(short)}. Add recordings, or see ch3_skipped.csv for the trials that were "
            "skipped and why")
