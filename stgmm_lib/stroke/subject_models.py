"""Per-subject spatio-temporal GMMs (thesis 3.5): one 2-D model (time, scaled angle) per subject x joint x target.

Each model is fitted to all of the subject's valid trials for that joint and target with
:func:`stgmm_lib.mixture.fit_gmm` (EM initialised by K-means, K = 2..30 selected by minimum BIC).

Covariance floor
----------------
Resampled trajectories put every trial of a cell on the same time stamps, and under a per-trial eq. 3.3 (the
``"previous"`` reading) every trial's extreme samples are exactly -1 and +1: the trials then coincide at their pinned
ends to about 1e-3 of the range, and without a floor EM spends components on these point masses (the likelihood of
a mixture is unbounded) and rejected fits decide K. Every fit of a reading with ``floor=True`` (all of
:data:`stgmm_lib.stroke.READINGS`) is therefore floored (:func:`stgmm_lib.mixture.covariance_floor`):
in time at the sampling interval of the cell's time grid (a time stamp stands for an interval ``dt`` wide, a
standard deviation of ``dt / sqrt(12)``), and in both dimensions at 1 % of the cell's standard deviation (the
default of ``fit_gmm``; for the scaled angle about 0.006, i.e. 0.2 deg of a 60 deg reach, below the G4's 0.5 deg
static accuracy, so the floor removes no structure the tracker can measure). Every fit is then valid, and K is the
lowest BIC; :meth:`SubjectModelSet.selection_summary` reports how each K was chosen.

Parallelism and caching
-----------------------
Fits run in parallel with :mod:`joblib` (``n_jobs=-1``: all cores) behind a progress bar. Every fitted
model is written to ``cache_dir`` as ``<key>.npz``, where the key is a SHA-256 hash of the model's data
points and of every setting that changes the fit (K range, criterion, seed, EM options), so a re-run with
the same data and settings loads the models instead of refitting them, and a change of data or settings
refits only what changed. Each fit reads and writes its cache file where it runs
(:func:`stgmm_lib.cache.cached_task`), atomically, so on a cluster whose workers share the cache folder every
worker writes its own results and a rerun refits nothing; results of a worker that does not see the folder are
written by the calling process.

Because joblib is the parallel layer, the same code runs on a Dask cluster (:mod:`stgmm_lib.parallel`)::

    from stgmm_lib.parallel import dask_cluster
    with dask_cluster("local:2"):                    # or a scheduler address, "tcp://host:8786"
        models = fit_subject_models(points, cache_dir="cache/models")

(the workers need the same ``stgmm-kit`` installed; :func:`~stgmm_lib.parallel.dask_cluster` checks it). The fits
do not depend on the worker they run on or on the order they finish in: the results are those of ``n_jobs=1``,
bit for bit.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from stgmm_lib.cache import cached_task, content_key, read_entry, source_digest, write_entry
from stgmm_lib.mixture import GMM, fit_gmm
from stgmm_lib.notebook import progress_bar

from .readings import Reading, get_reading

__all__ = ["JOINTS", "TRAJECTORY_COLUMNS", "SubjectModel", "SubjectModelSet", "model_points", "fit_subject_models",
           "time_resolution"]

JOINTS = ("EE", "SA", "SE")
"""Joints modelled in the thesis: elbow extension, shoulder abduction, shoulder extension."""

TRAJECTORY_COLUMNS = ("subject", "group", "target", "trial", "joint", "value")
"""Columns a points table must have besides the time column ``time`` (``set`` and ``session`` are used when
present)."""

_CACHE_VERSION = 3


@dataclass(frozen=True)
class SubjectModel:
    """One fitted ST-GMM.

    Attributes
    ----------
    subject, group, joint, target : str
    gmm : GMM
        Selected mixture over (time, scaled angle).
    k : int
        Its number of components.
    bic : pandas.Series
        BIC per evaluated K (index ``k``).
    n_trials, n_points : int
        Trials and (time, angle) points the model was fitted to.
    k_lowest : int
        K with the lowest BIC over every evaluated fit (equal to ``k`` unless the lowest was invalid).
    selected_by : str
        ``"criterion"``, ``"validity"`` or ``"fallback"`` (see :class:`stgmm_lib.mixture.GMMFitResult`).
    at_edge : str
        ``"upper"`` / ``"lower"`` when ``k`` is at an end of the K range, else ``""``.
    n_invalid, n_light : int
        Evaluated K whose fit was invalid, and evaluated K with light components (reported only).
    """

    subject: str
    group: str
    joint: str
    target: str
    gmm: GMM
    k: int
    bic: pd.Series
    n_trials: int
    n_points: int
    k_lowest: int = 0
    selected_by: str = "criterion"
    at_edge: str = ""
    n_invalid: int = 0
    n_light: int = 0


@dataclass
class SubjectModelSet:
    """All fitted models of one sweep.

    Attributes
    ----------
    models : dict
        ``(subject, joint, target) -> SubjectModel``.
    n_fitted, n_cached : int
        Models fitted in this call and models loaded from the cache.
    skipped : pandas.DataFrame
        ``subject, joint, target, reason`` for cells that could not be modelled.
    settings : dict
        Fit settings (K range, criterion, seed, options, half).
    keys : dict
        ``(subject, joint, target) -> cache key`` (hash of the model's data and settings).
    """

    models: dict = field(default_factory=dict)
    n_fitted: int = 0
    n_cached: int = 0
    skipped: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=["subject", "joint", "target", "reason"]))
    settings: dict = field(default_factory=dict)
    keys: dict = field(default_factory=dict)

    def get(self, subject: str, joint: str, target: str) -> SubjectModel:
        """The model of one subject, joint and target (KeyError naming the cell if absent)."""
        try:
            return self.models[(subject, joint, target)]
        except KeyError:
            raise KeyError(f"no model for subject {subject!r}, joint {joint!r}, target {target!r}") from None

    def summary(self) -> pd.DataFrame:
        """One row per model: ``subject, group, joint, target, k, n_trials, n_points, bic`` and how K was chosen
        (``k_lowest, selected_by, at_edge, n_evaluated, n_invalid, n_light``)."""
        columns = ["subject", "group", "joint", "target", "k", "n_trials", "n_points", "bic", "k_lowest",
                   "selected_by", "at_edge", "n_evaluated", "n_invalid", "n_light"]
        rows = [{"subject": m.subject, "group": m.group, "joint": m.joint, "target": m.target, "k": m.k,
                 "n_trials": m.n_trials, "n_points": m.n_points, "bic": float(m.bic.loc[m.k]), "k_lowest": m.k_lowest,
                 "selected_by": m.selected_by, "at_edge": m.at_edge, "n_evaluated": len(m.bic),
                 "n_invalid": m.n_invalid, "n_light": m.n_light}
                for m in self.models.values()]
        return pd.DataFrame(rows, columns=columns)

    def selection_summary(self) -> pd.DataFrame:
        """How K was chosen, per group (rows) over all models.

        Columns: ``models``; the means of the selected K (``mean_k``), of the lowest-BIC K (``mean_k_lowest``), of
        the number of K evaluated before the early stop (``mean_k_evaluated``), of the number of evaluated K whose
        fit was invalid (``mean_k_invalid``) or had light components (``mean_k_light``); and the shares of models
        whose K was chosen by the criterion (``by_criterion``: the lowest BIC), by the validity filter
        (``by_filter``: the lowest-BIC fit was invalid), by fallback (no valid fit), and selected at the upper end
        of the K range (``at_cap``) or at its lower end (``at_lower_edge``).
        """
        s = self.summary()
        grouped = s.assign(by_criterion=s["selected_by"] == "criterion", by_filter=s["selected_by"] == "validity",
                           by_fallback=s["selected_by"] == "fallback", at_cap=s["at_edge"] == "upper",
                           at_lower_edge=s["at_edge"] == "lower").groupby("group")
        out = grouped.agg(models=("k", "size"), mean_k=("k", "mean"), mean_k_lowest=("k_lowest", "mean"),
                          mean_k_evaluated=("n_evaluated", "mean"), mean_k_invalid=("n_invalid", "mean"),
                          mean_k_light=("n_light", "mean"), by_criterion=("by_criterion", "mean"),
                          by_filter=("by_filter", "mean"), by_fallback=("by_fallback", "mean"),
                          at_cap=("at_cap", "mean"), at_lower_edge=("at_lower_edge", "mean"))
        return out

    def bic_curves(self) -> pd.DataFrame:
        """Long table ``subject, group, joint, target, k, bic`` of every evaluated K."""
        frames = [pd.DataFrame({"subject": m.subject, "group": m.group, "joint": m.joint, "target": m.target,
                                "k": m.bic.index.to_numpy(int), "bic": m.bic.to_numpy(float)})
                  for m in self.models.values()]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
            columns=["subject", "group", "joint", "target", "k", "bic"])


def _check_points(points: pd.DataFrame, time_column: str) -> pd.DataFrame:
    if not isinstance(points, pd.DataFrame):
        raise ValueError("points must be a pandas DataFrame (a reading's points, stgmm_lib.stroke.prepare_points)")
    required = [*TRAJECTORY_COLUMNS, time_column]
    missing = [c for c in required if c not in points.columns]
    if missing:
        raise ValueError(f"points table lacks columns {missing}; expected at least {required} "
                         "(stgmm_lib.stroke.prepare_points makes them from the batch's segments)")
    bad = (~np.isfinite(points[time_column].to_numpy(float)) | ~np.isfinite(points["value"].to_numpy(float)))
    if bad.any():
        raise ValueError(f"points table has {int(bad.sum())} rows with non-finite {time_column} or value")
    return points


def model_points(cell: pd.DataFrame, half: int | None = None, time_column: str = "time") -> tuple[np.ndarray, int]:
    """(time, value) points of one subject x joint x target, optionally of one half of its trials.

    Parameters
    ----------
    cell : pandas.DataFrame
        Rows of a points table for one subject, joint and target.
    half : {None, 0, 1}
        None: all trials. 0 / 1: the trials at even / odd positions in recording order
        (session, set, trial), for split-half noise-floor fits.
    time_column : str
        Column of the time axis (``time``: the reading's, see :data:`stgmm_lib.stroke.POINT_COLUMNS`).

    Returns
    -------
    points : numpy.ndarray, shape (N, 2)
        Columns time and scaled angle, ordered by trial then time.
    n_trials : int
    """
    if half not in (None, 0, 1):
        raise ValueError(f"half must be None, 0 or 1, got {half!r}")
    keys = [c for c in ("session", "set", "trial") if c in cell.columns]
    rank = cell.groupby(keys, sort=True).ngroup().to_numpy()  # trial number in recording order
    n_trials = int(rank.max()) + 1 if len(rank) else 0
    keep = np.ones(len(cell), bool) if half is None else (rank % 2 == half)
    times = cell[time_column].to_numpy(float)[keep]
    values = cell["value"].to_numpy(float)[keep]
    order = np.lexsort((times, rank[keep]))
    chosen_trials = n_trials if half is None else len(range(half, n_trials, 2))
    return np.column_stack([times[order], values[order]]), chosen_trials


def _cache_key(points: np.ndarray, settings: dict) -> str:
    return content_key(np.asarray(points, dtype=np.float64), {"version": _CACHE_VERSION, **settings},
                       source_digest("stgmm_lib.mixture", "stgmm_lib.compiled"))  # the fitting code: an input of every fit


def time_resolution(times: np.ndarray) -> float:
    """Standard deviation a time stamp stands for: ``dt / sqrt(12)`` for the smallest step ``dt`` between the
    distinct times (the resampling grid's interval), 0 for a single time stamp."""
    steps = np.diff(np.unique(np.asarray(times, dtype=float)))
    return float(steps.min() / np.sqrt(12.0)) if steps.size else 0.0


def _fit_one(points: np.ndarray, k_range: list[int], criterion: str, random_state: int, options: dict,
             floor: bool):
    options = {"resolution": (time_resolution(points[:, 0]), 0.0) if floor else None, **options}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # recorded in the result (selection, edge) instead
        res = fit_gmm(points, k_range=k_range, criterion=criterion, random_state=random_state, **options)
    return {"weights": res.gmm.weights, "means": res.gmm.means, "covariances": res.gmm.covariances,
            "k": res.k, "score_k": res.scores.index.to_numpy(int), "score": res.scores.to_numpy(float),
            "k_lowest": res.k_lowest, "selected_by": res.selected_by, "at_edge": res.at_edge,
            "n_invalid": int((~res.valid).sum()), "n_light": int(res.degenerate["k"].nunique())}


def _fit_task(path: Path | None, points: np.ndarray, k_range: list[int], criterion: str, random_state: int,
              options: dict, floor: bool) -> tuple[dict, str]:
    """One fit as a parallel task: its cache entry is read or written where the task runs."""
    return cached_task(path, lambda: _fit_one(points, k_range, criterion, random_state, options, floor))


def fit_subject_models(
    points: pd.DataFrame,
    *,
    reading: Reading | str | None = None,
    joints: Iterable[str] = JOINTS,
    subjects: Iterable[str] | None = None,
    targets: Iterable[str] | None = None,
    random_state: int = 0,
    half: int | None = None,
    min_trials: int = 2,
    n_jobs: int = -1,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> SubjectModelSet:
    """Fit one ST-GMM per subject x joint x target to all of the subject's trials.

    Parameters
    ----------
    points : pandas.DataFrame
        A reading's points (:func:`stgmm_lib.stroke.prepare_points`): columns ``subject, group, target, trial,
        joint, time, value``, optionally ``set, session``.
    reading : Reading, str or None
        The fit settings (K range, criterion, EM options, covariance floor) of this :class:`Reading` or name
        (None: :data:`stgmm_lib.stroke.DEFAULT_READING`); the points should be that reading's.
    joints, subjects, targets : iterable of str, optional
        Cells to model (default: EE, SA, SE; all subjects; all targets present).
    random_state : int
        Seed passed to every fit (fits do not depend on ``n_jobs`` or on each other).
    half : {None, 0, 1}
        Fit only one half of each cell's trials (split-half noise floor, see :func:`model_points`).
    min_trials : int
        Cells with fewer trials are skipped (listed in ``skipped``).
    n_jobs : int, default -1
        joblib workers (-1: all cores); inside :func:`stgmm_lib.parallel.dask_cluster` the fits run on the cluster.
    cache_dir : path-like, optional
        Folder of cached models; None disables caching.
    progress : bool
        Show a progress bar.

    Returns
    -------
    SubjectModelSet
    """
    reading = get_reading(reading)
    time_column, criterion = "time", reading.criterion
    traj = _check_points(points, time_column)
    ks = list(reading.k_range)
    options = reading.gmm_options()
    settings = {"k_range": ks, "criterion": criterion, "random_state": int(random_state),
                "fit_options": options, "floor": reading.floor, "half": half}
    joints = list(joints)
    unknown = sorted(set(joints) - set(traj["joint"].unique()))
    if unknown:
        raise ValueError(f"joints {unknown} are not in the points table (it has {sorted(traj['joint'].unique())})")
    traj = traj[traj["joint"].isin(joints)]
    if subjects is not None:
        traj = traj[traj["subject"].isin(list(subjects))]
    if targets is not None:
        traj = traj[traj["target"].isin(list(targets))]
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)

    cells, skipped, loaded, todo = [], [], {}, []
    for (subject, joint, target), cell in traj.groupby(["subject", "joint", "target"], sort=True):
        points, n_trials = model_points(cell, half=half, time_column=time_column)
        group = str(cell["group"].iloc[0])
        if n_trials < min_trials or len(points) < max(ks[0], 2):
            skipped.append({"subject": subject, "joint": joint, "target": target,
                            "reason": f"{n_trials} trial(s), fewer than min_trials={min_trials}"})
            continue
        key = _cache_key(points, settings)
        meta = (str(subject), group, str(joint), str(target), n_trials, len(points), key)
        cells.append(meta)
        fit = read_entry(cache / f"{key}.npz") if cache is not None else None
        if fit is not None:
            loaded[key] = fit
        else:
            todo.append((meta, points))

    fitted = {}
    if todo:
        jobs = (delayed(_fit_task)(cache / f"{meta[-1]}.npz" if cache is not None else None, points, ks, criterion,
                                   int(random_state), options, reading.floor) for meta, points in todo)
        results = Parallel(n_jobs=n_jobs, return_as="generator")(jobs)
        for (meta, _), (fit, status) in progress_bar(zip(todo, results, strict=True), total=len(todo),
                                                     disable=not progress, desc="ST-GMM fits", unit="model"):
            (loaded if status == "cached" else fitted)[meta[-1]] = fit  # "cached": another process wrote it
            if status == "computed" and cache is not None:
                write_entry(cache / f"{meta[-1]}.npz", fit)

    out = SubjectModelSet(n_fitted=len(fitted), n_cached=len(loaded), settings=settings,
                          skipped=pd.DataFrame(skipped, columns=["subject", "joint", "target", "reason"]))
    for subject, group, joint, target, n_trials, n_points, key in cells:
        fit = fitted.get(key) or loaded[key]
        gmm = GMM(fit["weights"], fit["means"], fit["covariances"])
        bic = pd.Series(np.asarray(fit["score"], float), index=pd.Index(np.asarray(fit["score_k"], int), name="k"))
        out.keys[(subject, joint, target)] = key
        out.models[(subject, joint, target)] = SubjectModel(
            subject, group, joint, target, gmm, int(fit["k"]), bic, n_trials, n_points, int(fit["k_lowest"]),
            str(fit["selected_by"]), str(fit["at_edge"]), int(fit["n_invalid"]), int(fit["n_light"]))
    return out
