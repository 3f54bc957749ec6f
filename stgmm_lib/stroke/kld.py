"""The chapter-3 model sweep and KLD scoring in one call (thesis 3.5), as notebooks 04 and 05 run it.

:func:`run_kld_analysis` fits the per-subject ST-GMMs (cached, parallel: :mod:`stgmm_lib.stroke.subject_models`),
computes the nearest-neighbour KLD scores (:mod:`stgmm_lib.stroke.nn_kld`), the Monte Carlo value of every score
pair, and the split-half noise floor.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from stgmm_lib.cache import atomic_write, content_key

from .nn_kld import kld_scores, montecarlo_scores, noise_floor
from .readings import Reading, get_reading
from .subject_models import JOINTS, SubjectModelSet, fit_subject_models

__all__ = ["KldRun", "run_kld_analysis", "SCORE_COLUMNS", "sweep_settings", "floor_subjects", "check_cohort",
           "score_provenance", "save_scores", "load_scores"]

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
        :data:`SCORE_COLUMNS`: nearest-neighbour score (``kld``, the reading's KL approximation), the
        neighbour, the subject's K and the Monte Carlo symmetric KL of the same pair (``kld_mc``).
    matrices : dict
        ``(joint, target) -> KL matrix`` (rows: subjects, columns: controls).
    floor : pandas.DataFrame or None
        Split-half noise floor (``subject, group, joint, target, kld_split``).
    n_fitted, n_cached : int
        Models fitted in this run and loaded from the cache (full-data and split-half together).
    provenance : dict
        What the scores were computed from (:func:`score_provenance`): the reading, the points' content key, the
        seed and the Monte Carlo sample count.
    """

    models: SubjectModelSet
    scores: pd.DataFrame
    matrices: dict
    floor: pd.DataFrame | None
    n_fitted: int
    n_cached: int
    provenance: dict


def score_provenance(points: pd.DataFrame, reading: Reading, *, random_state: int, mc_samples: int) -> dict:
    """The provenance of a run's scores: the reading (all its settings), the content key of the points it
    modelled, the seed and the Monte Carlo sample count (JSON data)."""
    data = content_key(points[["subject", "joint", "target", "trial"]].astype(str),
                       points[["time", "value"]].to_numpy(float))
    return {"reading": reading.describe(), "points": data, "random_state": int(random_state),
            "mc_samples": int(mc_samples)}


def run_kld_analysis(
    points: pd.DataFrame,
    *,
    reading: Reading | str | None = None,
    joints: Iterable[str] = JOINTS,
    subjects: Iterable[str] | None = None,
    random_state: int = 0,
    mc_samples: int = 10_000,
    floor_subjects: Iterable[str] | None = None,
    n_jobs: int = -1,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> KldRun:
    """Fit the ST-GMMs, score every subject against its nearest control, and measure the error sources.

    Parameters
    ----------
    points : pandas.DataFrame
        The reading's points (:func:`stgmm_lib.stroke.prepare_points` of the batch's segments).
    reading : Reading, str or None
        The chapter-3 reading (:data:`stgmm_lib.stroke.READINGS`; None: the default) whose K range, fit settings
        and KL approximation the run uses.
    joints, subjects
        Cells to model (default EE, SA, SE and all subjects).
    random_state : int
        Seed of the fits and of the Monte Carlo estimates.
    mc_samples : int
        Monte Carlo samples per direction for ``kld_mc`` (0: skip); cached in ``cache_dir`` like the models, one
        entry per pair.
    floor_subjects : iterable of str, "all" or None
        Subjects whose cells get split-half fits for the noise floor (None: none; "all": every subject).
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
    reading = get_reading(reading)
    cache = Path(cache_dir) if cache_dir is not None else None
    common = dict(reading=reading, joints=joints, random_state=random_state, n_jobs=n_jobs, cache_dir=cache,
                  progress=progress)
    models = fit_subject_models(points, subjects=subjects, **common)
    scores, matrices = kld_scores(models, method=reading.method, progress=progress, n_jobs=n_jobs, cache_dir=cache)
    if mc_samples:
        scores = montecarlo_scores(models, scores, n_samples=mc_samples, random_state=random_state,
                                   progress=progress, n_jobs=n_jobs, cache_dir=cache)
    else:
        scores = scores.assign(kld_mc=float("nan"))
    n_fitted, n_cached = models.n_fitted, models.n_cached
    floor = None
    if floor_subjects is not None:
        chosen = None if floor_subjects == "all" else list(floor_subjects)
        if chosen is None and subjects is not None:
            chosen = list(subjects)
        halves = [fit_subject_models(points, subjects=chosen, half=h, **common) for h in (0, 1)]
        floor = noise_floor(*halves, method=reading.method)
        n_fitted += sum(h.n_fitted for h in halves)
        n_cached += sum(h.n_cached for h in halves)
    provenance = score_provenance(points, reading, random_state=random_state, mc_samples=mc_samples)
    return KldRun(models, scores[SCORE_COLUMNS], matrices, floor, n_fitted, n_cached, provenance)


def save_scores(run: KldRun, path: str | os.PathLike) -> Path:
    """Write a run's scores (``ch3_kld_scores.csv``) and beside it their provenance (``.json``), atomically.

    Returns the CSV's path.
    """
    path = Path(path)
    with atomic_write(path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(run.provenance, indent=1, sort_keys=True))
    with atomic_write(path) as tmp:
        run.scores.to_csv(tmp, index=False)
    return path


def load_scores(path: str | os.PathLike, provenance: dict) -> tuple[pd.DataFrame | None, str]:
    """The scores stored at ``path`` if they were computed as ``provenance`` says, else None and why not.

    Parameters
    ----------
    path : path-like
        ``ch3_kld_scores.csv`` written by :func:`save_scores`.
    provenance : dict
        :func:`score_provenance` of the scores wanted.

    Returns
    -------
    scores : pandas.DataFrame or None
    reason : str
        Empty when the scores are returned; else what differs (a missing file, no provenance, another reading -
        naming both -, other points, seed or sample count).
    """
    path = Path(path)
    stored = None
    try:
        stored = json.loads(path.with_suffix(".json").read_text())
    except (OSError, ValueError):
        pass
    if not path.is_file():
        return None, f"{path} does not exist"
    if not isinstance(stored, dict):
        return None, f"{path} has no provenance ({path.with_suffix('.json').name}), so its reading is unknown"
    want, have = provenance.get("reading", {}), stored.get("reading", {})
    if have != want:
        names = (have.get("name", "?"), want.get("name", "?"))
        detail = "" if names[0] != names[1] else ", with other settings: " + ", ".join(
            f"{k} {have.get(k)!r} instead of {want.get(k)!r}" for k in want if have.get(k) != want.get(k))
        return None, f"{path} holds the scores of reading {names[0]!r}, not of reading {names[1]!r}{detail}"
    for key, what in (("points", "other points (another dataset or batch)"), ("random_state", "another seed"),
                      ("mc_samples", "another Monte Carlo sample count")):
        if stored.get(key) != provenance.get(key):
            return None, f"{path} was computed from {what}"
    scores = pd.read_csv(path, dtype={"subject": str, "neighbour": str})
    return scores, ""


def sweep_settings(quick: bool) -> dict:
    """Settings of the model sweep besides the reading, in full and quick mode (shared by notebooks 04 and 05 so both
    hit the cache).

    Full mode: Monte Carlo values from 10 000 samples per direction (cached) and the split-half noise floor of four
    subjects per group (all their joints and targets); the reading's K range (thesis: 2..30). Quick mode: 2 000
    samples, noise floor of one subject per group, K = 2..8 (:meth:`Reading.for_mode`).
    """
    if quick:
        return {"mc_samples": 2_000, "floor_per_group": 1}
    return {"mc_samples": 10_000, "floor_per_group": 4}


def floor_subjects(points: pd.DataFrame, per_group: int | None):
    """Subjects for the noise floor: ``"all"`` when ``per_group`` is None, else the first ``per_group`` per group."""
    if per_group is None:
        return "all"
    firsts = points.drop_duplicates("subject").sort_values("subject").groupby("group")["subject"]
    return sorted(s for _, names in firsts for s in names.head(per_group))


def check_cohort(points: pd.DataFrame, *, min_controls: int = 2, min_stroke: int = 1, min_trials: int = 2,
                 purpose: str = "the per-subject models and nearest-neighbour KLD (notebook 04)") -> None:
    """Raise a ValueError saying what is missing when a cohort is too small for the chapter-3 models.

    A subject counts when it has at least ``min_trials`` analysed trials to at least one target (a model needs
    repeated movements). Every control is compared with the *other* controls and every subject with stroke with the
    controls, so at least two controls are needed; the group comparisons of notebook 05 need two per group.

    Parameters
    ----------
    points : pandas.DataFrame
        A reading's points, or the segments (``subject, group, target, trial``; ``set, session`` when present).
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
    keys = [c for c in ("subject", "group", "target", "session", "set", "trial") if c in points.columns]
    trials = points[keys].drop_duplicates()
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
