"""Readers for the ``ground_truth/`` folder of a synthetic dataset (tests and notebooks only; never the pipeline).

Files (written by :func:`data_synth.cohort.write_cohort`)::

    ground_truth/trials.csv          per trial: file (correct base name), disk_file (file name on disk), subject_id, group,
                                     target, set, trial, n_frames, onset_frame, split_frame, offset_frame (0-based,
                                     noise-free 10 %-of-peak rule), movement_time_s, final angles at the offset,
                                     faulty_fraction, damaged, experimenter_excluded, n_corrections, endpoint_error_cm
    ground_truth/angles/<subject_id>.npz   per trial (key = canonical base name): (N, 8) float32 array
                                     time_s + stgmm_lib.stroke.kinematics.ANGLE_COLUMNS, true values
    ground_truth/file_names.csv      disk_file (on disk), file (correct base name), subject_id, error, repairable
                                     for every mis-named file
    ground_truth/joint_centres.csv   per subject and joint: parent, child, l_x.. (parent frame), c_x.. (child frame), cm
    ground_truth/static_centres.csv  per subject, static posture and joint: true centre x, y, z (global, cm)
    ground_truth/targets.csv         per subject and target: grasp position x, y, z (global, cm)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from stgmm_lib.stroke.kinematics import ANGLE_COLUMNS

__all__ = ["ANGLE_TRUTH_COLUMNS", "truth_dir", "read_trials", "true_angles", "angle_errors"]

ANGLE_TRUTH_COLUMNS = ("time_s", *ANGLE_COLUMNS)


def truth_dir(dataset_dir: str | os.PathLike) -> Path:
    """The ``ground_truth`` folder of a dataset; ValueError if there is none (e.g. a real dataset)."""
    path = Path(dataset_dir) / "ground_truth"
    if not path.is_dir():
        raise ValueError(f"{dataset_dir}: no ground_truth/ folder (only synthetic datasets have one)")
    return path


def read_trials(dataset_dir: str | os.PathLike) -> pd.DataFrame:
    """``ground_truth/trials.csv`` as a DataFrame."""
    return pd.read_csv(truth_dir(dataset_dir) / "trials.csv")


def true_angles(dataset_dir: str | os.PathLike, subject_id: str, file: str) -> pd.DataFrame:
    """True joint angles of one trial, columns :data:`ANGLE_TRUTH_COLUMNS`.

    Parameters
    ----------
    dataset_dir : path-like
    subject_id : str
    file : str
        Canonical file name of the trial (``trials.csv`` column ``file``), with or without extension.
    """
    key = Path(file).name.split(".")[0]
    path = truth_dir(dataset_dir) / "angles" / f"{subject_id}.npz"
    with np.load(path) as archive:
        if key not in archive.files:
            raise ValueError(f"{path}: no trial {key!r}")
        values = archive[key].astype(float)
    return pd.DataFrame(values, columns=list(ANGLE_TRUTH_COLUMNS))


def angle_errors(dataset_dir: str | os.PathLike, *, trials_per_subject: int | None = None) -> pd.DataFrame:
    """RMS difference between :func:`stgmm_lib.stroke.kinematics.joint_angles` of the recorded files and the true angles.

    Damaged files are skipped; dropped samples and undefined plane angles are left out of the RMS.

    Parameters
    ----------
    dataset_dir : path-like
        A synthetic dataset.
    trials_per_subject : int, optional
        Use only the first trials of each subject (default all).

    Returns
    -------
    pandas.DataFrame
        One row per trial: ``subject_id, group, file`` and the RMS error of each angle column (deg; cm for the trunk).
    """
    from stgmm_lib.stroke.kinematics import ANGLE_COLUMNS, joint_angles
    from stgmm_lib.stroke.recordings import load_recording

    folder = Path(dataset_dir)
    trials = read_trials(folder)
    trials = trials[~trials["damaged"]]
    if trials_per_subject is not None:
        trials = trials.groupby("subject_id", sort=False).head(trials_per_subject)
    rows = []
    for row in trials.itertuples():
        measured = joint_angles(load_recording(folder / "recordings" / row.disk_file))
        truth = true_angles(folder, row.subject_id, row.file)
        out = {"subject_id": row.subject_id, "group": row.group, "file": row.file}
        for column in ANGLE_COLUMNS:
            diff = (measured[column] - truth[column]).to_numpy()
            diff = diff[np.isfinite(diff)]
            out[column] = float(np.sqrt(np.mean(diff**2))) if diff.size else np.nan
        rows.append(out)
    return pd.DataFrame(rows)
