"""Nearest-neighbour spatio-temporal KL scores between subjects' ST-GMMs (thesis 3.5).

For one joint and target, the symmetric KL divergence (eq. 2.10, the average of both directions) is
computed between subjects' models: every control subject against every other control subject
(within group) and every stroke subject against every control subject (between groups). A subject's
score is its minimum, i.e. the divergence to its nearest control neighbour.

Also here: Monte Carlo values of the score pairs (to show the error of the closed-form approximation)
and the split-half noise floor (the divergence between two fits of the same subject's data).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from stgmm_lib.divergence import symmetric_kl
from stgmm_lib.stroke.subject_models import SubjectModelSet

__all__ = ["kl_matrix", "nearest_neighbour_scores", "kld_scores", "montecarlo_scores", "noise_floor"]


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
        Approximation of :func:`stgmm_lib.divergence.kl` (``"variational"`` as in the thesis).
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
    values = np.full((len(rows), len(cols)), np.nan)
    done: dict = {}
    for i, a in enumerate(rows):
        for j, b in enumerate(cols):
            if a == b:
                continue
            key = (b, a) if (b, a) in done else (a, b)
            if key not in done:
                done[key] = symmetric_kl(models[a], models[b], method=method, **kl_options)
            values[i, j] = done[key]
    return pd.DataFrame(values, index=pd.Index(rows, name="subject"), columns=pd.Index(cols, name="reference"))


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


def kld_scores(models: SubjectModelSet, *, method: str = "variational", control: str = "control",
               progress: bool = True, **kl_options) -> tuple[pd.DataFrame, dict]:
    """Nearest-neighbour scores for every joint and target of a model set.

    Parameters
    ----------
    models : SubjectModelSet
    method : str
        KL approximation (default variational, as in the thesis).
    control : str
        Control-group label.
    progress : bool
    **kl_options
        Passed to :func:`kl_matrix`.

    Returns
    -------
    scores : pandas.DataFrame
        ``subject, group, joint, target, kld, neighbour, k`` (k: the subject's number of components).
    matrices : dict
        ``(joint, target) -> KL matrix`` (rows: all subjects, columns: controls).
    """
    cells = sorted({(j, t) for (_, j, t) in models.models})
    frames, matrices = [], {}
    for joint, target in tqdm(cells, disable=not progress, desc="KL matrices", unit="cell"):
        ms = {s: m for (s, j, t), m in models.models.items() if j == joint and t == target}
        groups = {s: m.group for s, m in ms.items()}
        controls = sorted(s for s, g in groups.items() if g == control)
        if not controls:
            continue
        mat = kl_matrix({s: m.gmm for s, m in sorted(ms.items())}, reference=controls, method=method, **kl_options)
        matrices[(joint, target)] = mat
        nn = nearest_neighbour_scores(mat, groups, control=control)
        nn.insert(2, "joint", joint)
        nn.insert(3, "target", target)
        nn["k"] = nn["subject"].map({s: m.k for s, m in ms.items()})
        frames.append(nn)
    scores = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["subject", "group", "joint", "target", "kld", "neighbour", "k"])
    return scores, matrices


def montecarlo_scores(models: SubjectModelSet, scores: pd.DataFrame, *, n_samples: int = 20_000,
                      random_state: int = 0, progress: bool = True) -> pd.DataFrame:
    """Monte Carlo symmetric KL of each subject's nearest-neighbour pair.

    Parameters
    ----------
    models : SubjectModelSet
    scores : pandas.DataFrame
        Output of :func:`kld_scores` (uses ``subject, joint, target, neighbour``).
    n_samples : int
        Samples per direction.
    random_state : int

    Returns
    -------
    pandas.DataFrame
        ``scores`` with the added column ``kld_mc``.
    """
    out = scores.copy()
    vals = []
    for row in tqdm(out.itertuples(), total=len(out), disable=not progress, desc="Monte Carlo KL", unit="pair"):
        if row.neighbour is None or (isinstance(row.neighbour, float) and np.isnan(row.neighbour)):
            vals.append(np.nan)
            continue
        p = models.get(row.subject, row.joint, row.target).gmm
        q = models.get(row.neighbour, row.joint, row.target).gmm
        vals.append(symmetric_kl(p, q, method="montecarlo", n_samples=n_samples, random_state=random_state))
    out["kld_mc"] = vals
    return out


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
