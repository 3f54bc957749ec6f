"""Nearest-neighbour spatio-temporal KL scores between subjects' ST-GMMs (thesis 3.5).

For one joint and target, the symmetric KL divergence (eq. 2.10, the average of both directions) is
computed between subjects' models: every control subject against every other control subject
(within group) and every stroke subject against every control subject (between groups). A subject's
score is its minimum, i.e. the divergence to its nearest control neighbour.

Also here: Monte Carlo values of the score pairs (to show the error of the closed-form approximation)
and the split-half noise floor (the divergence between two fits of the same subject's data).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from stgmm_lib.cache import cached_task, content_key, source_digest, write_entry
from stgmm_lib.divergence import symmetric_kl
from stgmm_lib.notebook import progress_bar
from stgmm_lib.stroke.kl_pairs import CellModels, pair_matrices
from stgmm_lib.stroke.subject_models import SubjectModelSet

__all__ = ["kl_matrix", "nearest_neighbour_scores", "model_cells", "kld_scores", "montecarlo_scores",
           "noise_floor"]


def kl_matrix(models: dict, *, reference: list | None = None, method: str = "variational",
              **kl_options) -> pd.DataFrame:
    """Symmetric KL divergence between models.

    Parameters
    ----------
    models : dict
        ``subject -> GMM`` (same joint and target).
    reference : list, optional
        Subjects used as columns (e.g. the controls); default all subjects.
    method : str
        Approximation of :func:`stgmm_lib.divergence.kl` (``"variational"`` as in the thesis: all pairs in one
        vectorised call, :func:`stgmm_lib.divergence.symmetric_kl_matrix`).
    **kl_options
        Passed to :func:`stgmm_lib.divergence.symmetric_kl` (e.g. ``n_samples`` for Monte Carlo).

    Returns
    -------
    pandas.DataFrame, shape (n_subjects, n_reference)
        Divergences in nats; the diagonal (a subject with itself) is NaN.
    """
    rows = list(models)
    cols = rows if reference is None else list(reference)
    missing = [c for c in cols if c not in models]
    if missing:
        raise ValueError(f"reference subjects {missing} have no model")
    cell = CellModels("", "", tuple(rows), tuple(cols), dict(models), {})
    matrices, _ = pair_matrices([cell], method=method, kl_options=kl_options, progress=False)
    return matrices[("", "")]


def nearest_neighbour_scores(kl: pd.DataFrame, groups: pd.Series | dict, *, control: str = "control") -> pd.DataFrame:
    """Each subject's nearest-neighbour KL score against the control group.

    Parameters
    ----------
    kl : pandas.DataFrame
        Symmetric KL matrix (rows: subjects; columns must include the controls); diagonal ignored.
    groups : pandas.Series or dict
        ``subject -> group``.
    control : str
        Label of the control group.

    Returns
    -------
    pandas.DataFrame
        ``subject, group, kld, neighbour``: controls get the minimum over the other controls
        (within group), every other subject the minimum over all controls (between groups).
        A control without another control gets NaN.
    """
    groups = pd.Series(groups)
    unknown = [s for s in kl.index if s not in groups.index]
    if unknown:
        raise ValueError(f"subjects {unknown} have no group")
    controls = [c for c in kl.columns if groups.get(c) == control]
    if not controls:
        raise ValueError(f"the KL matrix has no columns of group {control!r}")
    rows = []
    for subject in kl.index:
        cand = kl.loc[subject, [c for c in controls if c != subject]].astype(float).dropna()
        if cand.empty:
            rows.append({"subject": subject, "group": groups[subject], "kld": np.nan, "neighbour": None})
            continue
        rows.append({"subject": subject, "group": groups[subject], "kld": float(cand.min()),
                     "neighbour": cand.idxmin()})
    return pd.DataFrame(rows, columns=["subject", "group", "kld", "neighbour"])


def model_cells(models: SubjectModelSet, *, control: str = "control") -> list[CellModels]:
    """The models of every joint and target that has controls, subjects sorted (rows: all, columns: the controls)."""
    cells = []
    for joint, target in sorted({(j, t) for (_, j, t) in models.models}):
        ms = {s: m for (s, j, t), m in sorted(models.models.items()) if j == joint and t == target}
        controls = tuple(sorted(s for s, m in ms.items() if m.group == control))
        if not controls:
            continue
        keys = {s: models.keys[(s, joint, target)] for s in ms if (s, joint, target) in models.keys}
        cells.append(CellModels(joint, target, tuple(ms), controls, {s: m.gmm for s, m in ms.items()}, keys))
    return cells


def kld_scores(models: SubjectModelSet, *, method: str = "variational", control: str = "control",
               progress: bool = True, n_jobs: int = 1, cache_dir: str | os.PathLike | None = None,
               **kl_options) -> tuple[pd.DataFrame, dict]:
    """Nearest-neighbour scores for every joint and target of a model set.

    Parameters
    ----------
    models : SubjectModelSet
    method : str
        KL approximation (default variational, as in the thesis).
    control : str
        Control-group label.
    progress : bool
    n_jobs : int
        joblib workers for the divergences (inside :func:`stgmm_lib.parallel.dask_cluster`: the cluster's); the
        scores do not depend on it.
    cache_dir : path-like, optional
        Folder of the per-model rows of divergences (:mod:`stgmm_lib.stroke.kl_pairs`); only pairs not found there
        are computed.
    **kl_options
        Passed to :func:`stgmm_lib.divergence.symmetric_kl`.

    Returns
    -------
    scores : pandas.DataFrame
        ``subject, group, joint, target, kld, neighbour, k`` (k: the subject's number of components).
    matrices : dict
        ``(joint, target) -> KL matrix`` (rows: all subjects, columns: controls).
    """
    cells = model_cells(models, control=control)
    matrices, _ = pair_matrices(cells, method=method, kl_options=kl_options, cache_dir=cache_dir, n_jobs=n_jobs,
                                progress=progress)
    frames = []
    for cell in cells:
        groups = {s: models.get(s, cell.joint, cell.target).group for s in cell.subjects}
        nn = nearest_neighbour_scores(matrices[(cell.joint, cell.target)], groups, control=control)
        nn.insert(2, "joint", cell.joint)
        nn.insert(3, "target", cell.target)
        nn["k"] = nn["subject"].map({s: models.get(s, cell.joint, cell.target).k for s in cell.subjects})
        frames.append(nn)
    scores = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["subject", "group", "joint", "target", "kld", "neighbour", "k"])
    return scores, matrices


def _has_neighbour(neighbour) -> bool:
    return neighbour is not None and not (isinstance(neighbour, float) and np.isnan(neighbour))


def _montecarlo_task(path: Path | None, p, q, n_samples: int, random_state: int) -> tuple[dict, str]:
    """One Monte Carlo pair as a parallel task; its cache entry is read or written where it runs."""
    return cached_task(path, lambda: {"kld_mc": symmetric_kl(p, q, method="montecarlo", n_samples=n_samples,
                                                              random_state=random_state)})


def montecarlo_scores(models: SubjectModelSet, scores: pd.DataFrame, *, n_samples: int = 20_000,
                      random_state: int = 0, progress: bool = True, n_jobs: int = 1,
                      cache_dir: str | os.PathLike | None = None) -> pd.DataFrame:
    """Monte Carlo symmetric KL of each subject's nearest-neighbour pair.

    Parameters
    ----------
    models : SubjectModelSet
    scores : pandas.DataFrame
        Output of :func:`kld_scores` (uses ``subject, joint, target, neighbour``).
    n_samples : int
        Samples per direction.
    random_state : int
        Seed of every pair's samples (the same for each pair, so a value depends on its two models only, not on the
        worker or on the other pairs).
    n_jobs : int
        joblib workers (inside :func:`stgmm_lib.parallel.dask_cluster`: the cluster's).
    cache_dir : path-like, optional
        Folder of one entry per pair (``montecarlo_<key>.json``, keyed by the two models' cache keys, ``n_samples``
        and ``random_state``); pairs of models without a key are not cached.

    Returns
    -------
    pandas.DataFrame
        ``scores`` with the added column ``kld_mc``.
    """
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    pairs, jobs = [], []
    code = source_digest("stgmm_lib.divergence")  # the estimator's code is an input of every pair's key
    for i, row in enumerate(scores.itertuples()):
        if not _has_neighbour(row.neighbour):
            continue
        keys = (models.keys.get((row.subject, row.joint, row.target)),
                models.keys.get((row.neighbour, row.joint, row.target)))
        path = None if cache is None or None in keys else cache / (
            f"montecarlo_{content_key({'pair': list(keys), 'n': int(n_samples), 'seed': int(random_state)}, code)}.json")
        pairs.append((i, path))
        jobs.append(delayed(_montecarlo_task)(path, models.get(row.subject, row.joint, row.target).gmm,
                                              models.get(row.neighbour, row.joint, row.target).gmm,
                                              int(n_samples), int(random_state)))
    values = np.full(len(scores), np.nan)
    results = Parallel(n_jobs=n_jobs, return_as="generator")(jobs) if jobs else []
    for (i, path), (entry, status) in progress_bar(zip(pairs, results, strict=True), total=len(pairs),
                                                   disable=not progress, desc="Monte Carlo KL", unit="pair"):
        values[i] = float(entry["kld_mc"])
        if status == "computed" and path is not None:
            write_entry(path, entry)
    return scores.assign(kld_mc=values)


def noise_floor(half_a: SubjectModelSet, half_b: SubjectModelSet, *, method: str = "variational") -> pd.DataFrame:
    """Symmetric KL between two fits of the same subject's data (split halves).

    Parameters
    ----------
    half_a, half_b : SubjectModelSet
        Models fitted to the two halves of each cell's trials (``half=0`` and ``half=1``).
    method : str

    Returns
    -------
    pandas.DataFrame
        ``subject, group, joint, target, kld_split`` for the cells present in both sets.
    """
    rows = []
    for key, ma in sorted(half_a.models.items()):
        mb = half_b.models.get(key)
        if mb is None:
            continue
        rows.append({"subject": ma.subject, "group": ma.group, "joint": ma.joint, "target": ma.target,
                     "kld_split": symmetric_kl(ma.gmm, mb.gmm, method=method)})
    return pd.DataFrame(rows, columns=["subject", "group", "joint", "target", "kld_split"])
