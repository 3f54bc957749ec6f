"""Accuracy of the chapter-3 batch step against the ground truth of a synthetic dataset.

Only synthetic datasets have a ``ground_truth/`` folder (read with :mod:`data_synth.ground_truth`). These functions
serve the tests and notebooks that measure the pipeline; :mod:`stgmm_lib.stroke.pipeline` itself never reads ground truth.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from .plausibility import RULES, PlausibilityLimits, duplicate_groups, plausibility_problems
from .recordings import RECORDING_EXTENSIONS, content_digest, load_recording

__all__ = ["read_name_truth", "segmentation_errors", "segmentation_accuracy", "name_repair_check", "plausibility_rates"]

_EXTENSION = r"\.(csv|xlsx)$"


def _stem(names: pd.Series) -> pd.Series:
    return names.astype(str).str.replace(_EXTENSION, "", regex=True, case=False)


def read_name_truth(dataset_dir: str | os.PathLike) -> pd.DataFrame:
    """``ground_truth/file_names.csv``: ``disk_file, file, subject_id, error, repairable`` for every mis-named file."""
    path = Path(dataset_dir) / "ground_truth" / "file_names.csv"
    if not path.is_file():
        raise ValueError(f"{path}: missing (only synthetic datasets have a ground_truth/ folder)")
    table = pd.read_csv(path, keep_default_na=False)
    table["repairable"] = table["repairable"].astype(str).str.lower().isin({"true", "1"})
    return table


def segmentation_errors(measures: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """Per analysed trial, detected minus true onset, split and offset frames.

    Parameters
    ----------
    measures : DataFrame
        :attr:`stgmm_lib.stroke.pipeline.BatchResult.measures` (``file`` = base name).
    truth : DataFrame
        Ground-truth trials (``data_synth.ground_truth.read_trials``): ``file``, ``onset_frame``, ``split_frame``
        (−1 where the true M3 speed has no interior minimum), ``offset_frame``.

    Returns
    -------
    DataFrame
        ``file, subject, group, target, onset_error, split_error, offset_error`` in frames (1/120 s); the split error
        is missing where either split is missing.
    """
    truth = truth.assign(file=_stem(truth["file"]))[["file", "onset_frame", "split_frame", "offset_frame"]]
    merged = measures.merge(truth, on="file", suffixes=("", "_true"), how="left", validate="one_to_one")
    if merged["onset_frame_true"].isna().any():
        missing = merged.loc[merged["onset_frame_true"].isna(), "file"].iloc[0]
        raise ValueError(f"no ground truth for trial {missing!r}")
    out = merged[["file", "subject", "group", "target"]].copy()
    for event in ("onset", "split", "offset"):
        detected = merged[f"{event}_frame"].astype("Float64")
        true = merged[f"{event}_frame_true"].astype("Float64")
        if event == "split":
            true = true.mask(true < 0)
        out[f"{event}_error"] = detected - true
    return out


def segmentation_accuracy(errors: pd.DataFrame, *, tolerance_frames: int = 3) -> pd.DataFrame:
    """Share of trials with each event within ``tolerance_frames`` of the truth, per group and overall.

    Returns
    -------
    DataFrame
        Index: the groups and ``all``; columns ``trials`` and, per event, ``<event>_within_pct`` (percentage of the
        trials with that event in both detection and truth) and ``<event>_mae_frames`` (mean absolute error).
    """
    rows = {}
    for label, part in [*errors.groupby("group"), ("all", errors)]:
        row = {"trials": len(part)}
        for event in ("onset", "split", "offset"):
            err = part[f"{event}_error"].astype(float).dropna().abs()
            row[f"{event}_within_pct"] = 100.0 * float(np.mean(err <= tolerance_frames)) if len(err) else np.nan
            row[f"{event}_mae_frames"] = float(err.mean()) if len(err) else np.nan
        rows[label] = row
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "group"
    return table


def name_repair_check(plan: pd.DataFrame, name_truth: pd.DataFrame) -> pd.DataFrame:
    """Compare a renaming plan with the true names of the recordings.

    Parameters
    ----------
    plan : DataFrame
        :func:`stgmm_lib.stroke.recordings.plan_renames` of the dataset's recordings (``old, new, status, reason``).
    name_truth : DataFrame
        :func:`read_name_truth`: the mis-named files; every other file has a valid name.

    Returns
    -------
    DataFrame
        One row per recording: ``old, status, new, true_file`` (base name), ``error`` (kind of name error, empty for
        valid names), ``repairable`` and ``correct``: an ok or repaired name equals the true name, or an unrepairable
        one is a name the generator made unrepairable.
    """
    truth = name_truth.assign(true_file=_stem(name_truth["file"]))[["disk_file", "true_file", "error", "repairable"]]
    merged = plan.merge(truth.rename(columns={"disk_file": "old"}), on="old", how="left", validate="one_to_one")
    valid = merged["error"].isna()
    merged["true_file"] = merged["true_file"].where(~valid, _stem(merged["old"]))
    merged["error"] = merged["error"].fillna("")
    merged["repairable"] = merged["repairable"].where(~valid, True).astype(bool)
    named = merged["status"] != "unrepairable"
    merged["correct"] = np.where(named, _stem(merged["new"]) == merged["true_file"], ~merged["repairable"])
    return merged[["old", "status", "new", "true_file", "error", "repairable", "correct"]]


def _rules_broken(path: Path, limits: PlausibilityLimits) -> tuple[list[str], str] | None:
    try:
        recording = load_recording(path)
    except ValueError:
        return None  # not loadable: the loader's rules apply, not these
    return list(plausibility_problems(recording, limits)), content_digest(recording)


def plausibility_rates(dataset_dir: str | os.PathLike, *, limits: PlausibilityLimits = PlausibilityLimits(),
                       n_jobs: int = 1) -> pd.DataFrame:
    """How many recordings of a dataset each plausibility rule would discard, every rule applied on its own.

    Parameters
    ----------
    dataset_dir : path-like
        A dataset folder (``recordings/``).
    limits : PlausibilityLimits
        Thresholds of the rules.
    n_jobs : int
        joblib workers.

    Returns
    -------
    pandas.DataFrame
        Index = rule (:data:`stgmm_lib.stroke.plausibility.RULES`); ``recordings`` (loadable files), ``discarded``
        and ``discarded_pct`` (percent of the loadable recordings).
    """
    folder = Path(dataset_dir) / "recordings"
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in RECORDING_EXTENSIONS)
    checked = dict(zip(files, Parallel(n_jobs=n_jobs)(delayed(_rules_broken)(f, limits) for f in files), strict=True))
    loaded = {f: c for f, c in checked.items() if c is not None}
    duplicates = {f for group in duplicate_groups({f: c[1] for f, c in loaded.items()}) for f in group}
    broken = [c[0] + (["duplicate"] if f in duplicates else []) for f, c in loaded.items()]
    counts = {rule: sum(rule in b for b in broken) for rule in RULES}
    table = pd.DataFrame({"recordings": len(broken), "discarded": pd.Series(counts)})
    table["discarded_pct"] = 100.0 * table["discarded"] / max(len(broken), 1)
    table.index.name = "rule"
    return table
