"""Batch step of chapter 3: a dataset folder -> segmented joint angles and per-trial measures.

For every recording of a dataset folder (layout in ``environment_docs/data_format.md``) :func:`process_dataset`

1. checks ``subjects.csv`` and ``trials.csv`` against the protocol and the file names
   (:mod:`stgmm_lib.stroke.dataset_tables`), checks each file name and repairs it in memory
   (:func:`stgmm_lib.stroke.recordings.plan_renames`; files are never renamed) and joins it to its ``trials.csv``
   row;
2. skips trials the experimenter excluded (``trials.csv``) and files that cannot be loaded;
3. skips damaged files, with more than 10 % dropped samples (thesis 3.3.2, samples the time stamps skip included),
   files holding values no arm and no G4 can produce (a constant or stuck sensor, a position out of the tracker's
   range, radians, a jump, sensors swapped, impossible joint angles) and recordings filed under two trial names
   (:mod:`stgmm_lib.stroke.plausibility`);
4. interpolates the remaining dropped samples, low-passes the sensor positions at 6 Hz (zero phase), and finds
   movement onset and offset from the M2 speed and the sub-movement split from the M3 speed (thesis 3.3.3);
5. computes the joint angles (:func:`stgmm_lib.stroke.kinematics.joint_angles`), low-passes them the same way and keeps
   elbow extension (EE), shoulder abduction (SA) and shoulder extension (SE, the shoulder flexion-extension angle of
   Table A4.1), the degrees of freedom of the chapter-3 analysis (thesis 3.4.3);
6. cuts each angle between onset and offset (the *segments*, in degrees at the recording's samples); how they are
   then scaled (eq. 3.3), resampled (GRNN) and put on a time axis for the models is a chapter-3 reading
   (:mod:`stgmm_lib.stroke.readings`, :func:`~stgmm_lib.stroke.readings.prepare_points`).

Every file that is not analysed is reported in :attr:`BatchResult.skipped` with the reason; a bad file never stops
the batch. The ``ground_truth/`` folder of a synthetic dataset is never read here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from ..notebook import progress_bar
from . import kinematics
from .dataset_tables import check_subjects, check_trials
from .plausibility import ImplausibleRecording, PlausibilityLimits, check_plausibility, duplicate_groups
from .readings import SEGMENT_COLUMNS
from .recordings import (
    RECORDING_EXTENSIONS,
    Recording,
    content_digest,
    faulty_fraction,
    inserted_samples,
    load_recording,
    plan_renames,
    read_text_table,
)
from .signals import (
    CUTOFF_HZ,
    ONSET_FRACTION,
    fill_dropped,
    lowpass,
    segment_reach,
    tangential_velocity,
)

__all__ = [
    "JOINT_ANGLE_COLUMNS",
    "MAX_FAULTY_FRACTION",
    "TASK_FAILURE_PATTERN",
    "SUBJECT_COLUMNS",
    "TRIAL_COLUMNS",
    "QUICK_SUBJECTS",
    "MEASURE_COLUMNS",
    "SKIP_COLUMNS",
    "SKIP_STAGES",
    "BatchResult",
    "batch_input_files",
    "tidy_segments",
    "read_dataset_tables",
    "reach_speeds",
    "process_dataset",
    "exclusion_summary",
]

JOINT_ANGLE_COLUMNS = {"EE": "elbow_extension", "SA": "shoulder_abduction", "SE": "shoulder_flexion"}
"""Joint codes of the chapter-3 analysis and the :func:`kinematics.joint_angles` column each one is taken from."""

MAX_FAULTY_FRACTION = 0.10
"""Files with a larger fraction of dropped samples are damaged and excluded (thesis 3.3.2)."""

SUBJECT_COLUMNS = ("subject_id", "group", "country", "initials")
"""Columns of ``subjects.csv`` the batch needs (the format has more, see the data-format document)."""

TRIAL_COLUMNS = ("file", "subject_id", "session", "set", "trial", "target", "experimenter_excluded", "reason")
"""Columns of ``trials.csv``."""

QUICK_SUBJECTS = ("S03", "S05", "S09", "S12", "C01", "C05", "C10", "C13")
"""Subjects of the synthetic cohort in quick mode: 4 with stroke, 4 controls, all three countries, and the subjects
with the cohort's file-name errors (S03, S09, S12, C10)."""

TASK_FAILURE_PATTERN = r"(?i)collid|hit the table|not completed|task fail|did not perform"
"""Experimenter-exclusion reasons counted as task failures in :func:`exclusion_summary` (thesis 3.3.2, 3.7: the
subject did not perform the task well, e.g. the hand collided with the table or the task was not completed); other
reasons (did not wait after grasping, target misplaced) are other experimenter exclusions."""


MEASURE_COLUMNS = ("subject", "group", "target", "trial", "set", "session", "file", "onset_frame", "split_frame",
                   "offset_frame", "movement_time_s", "trunk_displacement_cm", "final_EE_deg", "final_SA_deg",
                   "final_SE_deg", "faulty_fraction")
"""Columns of the per-trial measures table (:attr:`BatchResult.measures`)."""

SKIP_COLUMNS = ("file", "stage", "reason", "subject", "group", "target")
"""Columns of the table of skipped files and trials (:attr:`BatchResult.skipped`)."""

SKIP_STAGES = ("name", "missing", "excluded", "load", "damaged", "plausibility", "segmentation", "kinematics")
"""Stages at which the batch skips a file or trial, in the order they are applied."""


@dataclass(frozen=True)
class BatchResult:
    """Output of :func:`process_dataset`.

    Attributes
    ----------
    segments : DataFrame
        The segmented movements, one row per trial, joint and sample (:data:`~stgmm_lib.stroke.readings.
        SEGMENT_COLUMNS`): ``subject, group, target, trial, set, session, joint (EE|SA|SE), time_s`` (s since
        onset), ``angle_deg`` (the filtered angle, deg) and the trial's ``trunk_displacement_cm``. This is the
        trajectory-table format of :mod:`stgmm_lib.stroke.trajectory_table`.
    measures : DataFrame
        One row per analysed trial: ``subject, group, target, trial, set, session, file`` (repaired name),
        ``onset_frame, split_frame, offset_frame`` (0-based samples of the file; split may be missing),
        ``movement_time_s``, ``trunk_displacement_cm`` (forward trunk displacement from onset to offset),
        ``final_EE_deg, final_SA_deg, final_SE_deg`` (filtered angle at offset), ``faulty_fraction``.
    skipped : DataFrame
        One row per file or trial not analysed: ``file, stage, reason, subject, group, target``. ``stage`` is one
        of :data:`SKIP_STAGES`: ``name`` (name not repairable or not in trials.csv), ``missing`` (trials.csv row
        without a usable file), ``excluded`` (experimenter exclusion), ``load`` (unreadable file), ``damaged``
        (faulty fraction > 10 %), ``plausibility`` (a rule of :mod:`stgmm_lib.stroke.plausibility`; the reason
        starts with the rule), ``segmentation`` and ``kinematics``.
    rename_plan : DataFrame
        The name check of every recording (:func:`stgmm_lib.stroke.recordings.plan_renames`).
    trials : DataFrame
        ``trials.csv`` with a ``status`` column: ``analysed`` or the ``stage`` that skipped it.
    """

    segments: pd.DataFrame
    measures: pd.DataFrame
    skipped: pd.DataFrame
    rename_plan: pd.DataFrame
    trials: pd.DataFrame


def read_dataset_tables(data_dir: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Read and check ``subjects.csv`` and ``trials.csv`` of a dataset folder.

    Returns
    -------
    subjects, trials : DataFrame
        ``trials`` has ``set`` and ``trial`` as ints, ``experimenter_excluded`` as bool and ``file`` as the base name
        (a ``.csv``/``.xlsx`` extension in the table is dropped).

    Raises
    ------
    TableError
        A ValueError naming the file, the line and the problem: missing file or columns, not UTF-8, separated by
        semicolons, or a cell :func:`stgmm_lib.stroke.dataset_tables.check_subjects` and
        :func:`~stgmm_lib.stroke.dataset_tables.check_trials` refuse (a group, country, initials, set, trial, session,
        target or exclusion mark outside the protocol, duplicated subjects, initials or files, trials of unknown
        subjects, a file name that is not the row's subject, set, trial and session).
    """
    data_dir = Path(data_dir)
    hint = "; a dataset folder needs subjects.csv, trials.csv and recordings/"
    subjects = read_text_table(data_dir / "subjects.csv", "subjects", SUBJECT_COLUMNS, missing_hint=hint)
    trials = read_text_table(data_dir / "trials.csv", "trials", TRIAL_COLUMNS, missing_hint=hint)
    check_subjects(subjects, data_dir / "subjects.csv")
    return subjects, check_trials(trials, subjects, data_dir / "trials.csv")


def reach_speeds(recording: Recording, *, cutoff_hz: float | None = CUTOFF_HZ) -> np.ndarray:
    """Tangential speeds of M2 (forearm) and M3 (upper arm) used for the segmentation.

    Parameters
    ----------
    recording : Recording
        A recording without dropped samples (see :func:`stgmm_lib.stroke.signals.fill_dropped`).
    cutoff_hz : float or None
        Positions are low-passed at this −3 dB frequency (zero phase) before differentiation; None: unfiltered.

    Returns
    -------
    ndarray, shape (N, 2)
        Speeds of M2 and M3, cm/s.
    """
    positions = recording.positions[:, 1:3]
    if cutoff_hz is not None:
        positions = lowpass(positions, recording.sampling_rate_hz, cutoff_hz=cutoff_hz)
    return tangential_velocity(positions, recording.sampling_rate_hz)


def _fail(stage: str, reason: object) -> dict:
    return {"stage": stage, "reason": str(reason)}


def _load_checked(path: str, max_faulty_fraction: float,
                  limits: PlausibilityLimits) -> tuple[Recording | None, float, dict | None]:
    """Stages ``load``, ``damaged`` and ``plausibility``: the recording and its faulty fraction, or the skip.

    A skip after loading carries the recording's content digest (``"digest"``), for the ``duplicate`` rule.
    """
    try:
        recording = load_recording(path)
    except Exception as err:  # a bad file never stops the batch
        return None, 0.0, _fail("load", err if isinstance(err, ValueError) else f"{path}: cannot be read ({err})")
    fraction, digest = faulty_fraction(recording), content_digest(recording)
    if fraction > max_faulty_fraction:
        skipped = inserted_samples(recording)
        of_which = f", {skipped} of them skipped by the time stamps" if skipped else ""
        return None, fraction, {**_fail("damaged", f"{fraction:.1%} of samples dropped{of_which} "
                                                   f"(> {max_faulty_fraction:.0%}): damaged file"), "digest": digest}
    try:
        check_plausibility(recording, limits)
    except ImplausibleRecording as err:
        return None, fraction, {**_fail("plausibility", str(err)), "digest": digest}
    return recording, fraction, None


def _segment_of(filled: Recording, seg, *, cutoff_hz: float) -> tuple[dict, np.ndarray, np.ndarray]:
    """Stage ``kinematics``: the measures of one segmented trial, its sample times from onset (s, shape (n,)) and
    its filtered EE, SA, SE angles between onset and offset (deg, shape (n, 3))."""
    # dropped samples are interpolated by now: hand them to the angle computation as valid samples
    angles = kinematics.joint_angles(replace(filled, dropped=np.zeros_like(filled.dropped)))
    columns = list(JOINT_ANGLE_COLUMNS.values()) + ["trunk_displacement_cm"]
    smooth = lowpass(angles[columns].to_numpy(dtype=float), filled.sampling_rate_hz, cutoff_hz=cutoff_hz)
    window = slice(seg.onset, seg.offset + 1)
    t = filled.time[window] - filled.time[seg.onset]
    measures = {
        "onset_frame": seg.onset,
        "split_frame": seg.split if seg.split is not None else pd.NA,
        "offset_frame": seg.offset,
        "movement_time_s": float(t[-1]),
        "trunk_displacement_cm": float(smooth[seg.offset, -1] - smooth[seg.onset, -1]),
        **{f"final_{code}_deg": float(smooth[seg.offset, j]) for j, code in enumerate(JOINT_ANGLE_COLUMNS)},
    }
    return measures, t, smooth[window, : len(JOINT_ANGLE_COLUMNS)]


def _process_file(
    path: str, *, cutoff_hz: float, onset_fraction: float, max_faulty_fraction: float,
    limits: PlausibilityLimits = PlausibilityLimits(),
) -> dict:
    """Process one recording; returns {"ok": ...} or {"stage": ..., "reason": ...} (never raises)."""
    recording, fraction, skip = _load_checked(path, max_faulty_fraction, limits)
    if skip is not None:
        return skip
    digest = content_digest(recording)
    try:
        filled = fill_dropped(recording)
        speeds = reach_speeds(filled, cutoff_hz=cutoff_hz)
        seg = segment_reach(speeds[:, 0], speeds[:, 1], fraction=onset_fraction)
    except Exception as err:
        return {**_fail("segmentation", err), "digest": digest}
    try:
        measures, t, angles = _segment_of(filled, seg, cutoff_hz=cutoff_hz)
    except Exception as err:
        return {**_fail("kinematics", f"{path}: {type(err).__name__}: {err}"), "digest": digest}
    return {"ok": True, "measures": {**measures, "faulty_fraction": fraction}, "segment": (t, angles),
            "digest": digest}


def batch_input_files(data_dir: str | os.PathLike) -> list[str]:
    """The files :func:`process_dataset` reads, relative to the dataset folder (``/``-separated).

    ``subjects.csv``, ``trials.csv`` and every recording (``.csv``/``.xlsx``) in ``recordings/``; calibration files
    and ``ground_truth/`` are not read by the batch. A cache of the batch is keyed by the content of these files.
    """
    data_dir = Path(data_dir)
    names = [n for n in ("subjects.csv", "trials.csv") if (data_dir / n).is_file()]
    rec_dir = data_dir / "recordings"
    if rec_dir.is_dir():
        names += [f"recordings/{p.name}" for p in sorted(rec_dir.iterdir())
                  if p.is_file() and p.suffix.lower() in RECORDING_EXTENSIONS]
    return names


class _SkipLog:
    """The skipped rows and the status of every trials.csv row, filled while the batch runs."""

    def __init__(self, info: pd.DataFrame) -> None:
        self.info = info
        self.rows: list[dict] = []
        self.status = pd.Series("missing", index=info.index, dtype=object)

    def skip(self, file: str, stage: str, reason: str, stem: str | None = None) -> None:
        row = self.info.loc[stem] if stem is not None else None
        self.rows.append({"file": file, "stage": stage, "reason": reason,
                          **{out: (row[col] if row is not None else "") for out, col in
                             (("subject", "subject_id"), ("group", "group"), ("target", "target"))}})
        if stem is not None:
            self.status[stem] = stage

    def exclusion(self, stem: str) -> str:
        return f"experimenter excluded: {self.info.loc[stem, 'reason'] or 'no reason given'}"

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=SKIP_COLUMNS)


def _read_inputs(data_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame, Path, pd.DataFrame]:
    """Tables, recordings folder and rename plan of a dataset folder (errors name the file)."""
    subjects, trials = read_dataset_tables(data_dir)
    rec_dir = data_dir / "recordings"
    if not rec_dir.is_dir():
        raise ValueError(f"{rec_dir}: missing; a dataset folder needs a recordings/ folder")
    names = [Path(n).name for n in batch_input_files(data_dir) if n.startswith("recordings/")]
    return subjects, trials, rec_dir, plan_renames(names, subjects, trials=trials)


def _plan_jobs(plan: pd.DataFrame, log: _SkipLog) -> list[tuple[str, str]]:
    """Stages ``name``, ``excluded`` and ``missing``; returns the (trials.csv stem, file on disk) pairs to process."""
    jobs = []
    for row in plan.itertuples(index=False):
        if row.status == "unrepairable":
            log.skip(row.old, "name", f"{row.old}: file name cannot be repaired: {row.reason}")
            continue
        stem = Path(row.new).stem
        if log.info.loc[stem, "experimenter_excluded"]:
            log.skip(row.old, "excluded", log.exclusion(stem), stem)
            continue
        jobs.append((stem, row.old))
        log.status[stem] = "queued"
    for stem in log.status.index[log.status == "missing"]:
        if log.info.loc[stem, "experimenter_excluded"]:
            log.skip(stem, "excluded", log.exclusion(stem), stem)
        else:
            log.skip(stem, "missing", "no recording file with this name (or a repairable one) in recordings/", stem)
    return jobs


def _mark_duplicates(jobs: list[tuple[str, str]], outputs: list[dict], rec_dir: Path) -> None:
    """Rule ``duplicate``: files of several trials with the same sensor values are skipped, each naming the others."""
    digests = {old: out["digest"] for (_, old), out in zip(jobs, outputs, strict=True) if "digest" in out}
    position = {old: i for i, (_, old) in enumerate(jobs)}
    for group in duplicate_groups(digests):
        for old in group:
            out = outputs[position[old]]
            others = ", ".join(g for g in group if g != old)
            out.clear()
            out.update(_fail("plausibility", f"{rec_dir / old}: duplicate: the same sensor values as {others} "
                                             "(equal content digests): one recording filed under several trial "
                                             "names; which trial it is cannot be told, so none is analysed"))


def _collect(jobs: list[tuple[str, str]], outputs: list[dict], log: _SkipLog) -> tuple[list, list, list]:
    """Measures rows, segments and trial keys of the analysed trials; the others go to the skip log."""
    measures_rows, curves, meta = [], [], []
    for (stem, old), out in zip(jobs, outputs, strict=True):
        if "ok" not in out:
            log.skip(old, out["stage"], out["reason"], stem)
            continue
        row = log.info.loc[stem]
        key = {"subject": row["subject_id"], "group": row["group"], "target": row["target"],
               "trial": int(row["trial"]), "set": int(row["set"]), "session": row["session"]}
        measures_rows.append({**key, "file": stem, **out["measures"]})
        curves.append(out["segment"])
        meta.append(key)
        log.status[stem] = "analysed"
    return measures_rows, curves, meta


def _sorted_measures(measures_rows: list[dict], curves: list, meta: list) -> tuple[pd.DataFrame, list, list]:
    """The measures table in (subject, session, set, trial) order, with the curves and keys in the same order."""
    measures = pd.DataFrame(measures_rows, columns=MEASURE_COLUMNS)
    if len(measures):
        measures["split_frame"] = measures["split_frame"].astype("Int64")
        order = measures.sort_values(["subject", "session", "set", "trial"], kind="stable").index.to_numpy()
        measures = measures.loc[order].reset_index(drop=True)
        meta, curves = [meta[i] for i in order], [curves[i] for i in order]
    return measures, curves, meta


def process_dataset(
    data_dir: str | os.PathLike,
    *,
    n_jobs: int = 1,
    cutoff_hz: float = CUTOFF_HZ,
    onset_fraction: float = ONSET_FRACTION,
    max_faulty_fraction: float = MAX_FAULTY_FRACTION,
    limits: PlausibilityLimits = PlausibilityLimits(),
    progress: bool = True,
) -> BatchResult:
    """Turn a dataset folder into the segmented chapter-3 joint angles, per-trial measures and a report of skipped
    files.

    Parameters
    ----------
    data_dir : path-like
        Dataset folder with ``subjects.csv``, ``trials.csv`` and ``recordings/`` (see the data-format document).
    n_jobs : int
        Parallel worker processes (joblib); results do not depend on it.
    cutoff_hz : float
        −3 dB frequency of the zero-phase low-pass, Hz.
    onset_fraction : float
        Onset/offset threshold, fraction of the peak M2 speed.
    max_faulty_fraction : float
        Files with a larger fraction of dropped samples are skipped as damaged.
    limits : PlausibilityLimits
        Thresholds of the plausibility rules (:mod:`stgmm_lib.stroke.plausibility`).
    progress : bool
        Show a progress bar.

    Returns
    -------
    BatchResult
        Its ``segments`` are scaled and resampled for a model by :func:`stgmm_lib.stroke.prepare_points`, under a
        chapter-3 reading (:mod:`stgmm_lib.stroke.readings`).

    Raises
    ------
    ValueError
        Only for the dataset's tables and folder layout (naming the file); a bad recording is skipped instead.
    """
    data_dir = Path(data_dir)
    subjects, trials, rec_dir, plan = _read_inputs(data_dir)
    log = _SkipLog(trials.merge(subjects[["subject_id", "group"]], on="subject_id", how="left").set_index("file"))
    jobs = _plan_jobs(plan, log)
    options = dict(cutoff_hz=cutoff_hz, onset_fraction=onset_fraction, max_faulty_fraction=max_faulty_fraction,
                   limits=limits)
    outputs = list(progress_bar(Parallel(n_jobs=n_jobs, return_as="generator")(
        delayed(_process_file)(str(rec_dir / old), **options) for _, old in jobs
    ), total=len(jobs), desc="recordings", disable=not progress))
    _mark_duplicates(jobs, outputs, rec_dir)
    measures, curves, meta = _sorted_measures(*_collect(jobs, outputs, log))
    segments = tidy_segments(meta, curves, measures)
    trials_out = trials.assign(status=log.status.reindex(trials["file"]).to_numpy())
    return BatchResult(segments, measures, log.table(), plan, trials_out)


def tidy_segments(meta: list[dict], segments: list[tuple[np.ndarray, np.ndarray]],
                  measures: pd.DataFrame) -> pd.DataFrame:
    """The segments table (:data:`stgmm_lib.stroke.readings.SEGMENT_COLUMNS`) of the analysed trials.

    Parameters
    ----------
    meta : list of dict
        Per trial ``subject, group, target, trial, set, session``, in the row order of ``measures``.
    segments : list of (ndarray, ndarray)
        Per trial the sample times from onset (s, shape (n,)) and the EE, SA, SE angles (deg, shape (n, 3)).
    measures : pandas.DataFrame
        The trials' measures, in the same order (``trunk_displacement_cm`` is repeated on the trial's rows).

    Returns
    -------
    pandas.DataFrame
        One row per trial, joint (EE, SA, SE) and sample.
    """
    columns = list(SEGMENT_COLUMNS)
    if not segments:
        return pd.DataFrame(columns=columns)
    n_joints = len(JOINT_ANGLE_COLUMNS)
    sizes = np.array([t.size for t, _ in segments])
    keys = pd.DataFrame(meta)
    keys["trunk_displacement_cm"] = measures["trunk_displacement_cm"].to_numpy(float)
    table = keys.loc[keys.index.repeat(sizes * n_joints)].reset_index(drop=True)
    table["joint"] = np.concatenate([np.repeat(list(JOINT_ANGLE_COLUMNS), n) for n in sizes])
    table["time_s"] = np.concatenate([np.tile(t, n_joints) for t, _ in segments])
    table["angle_deg"] = np.concatenate([angles.T.reshape(-1) for _, angles in segments])
    return table[columns]


def exclusion_summary(result: BatchResult, subjects: pd.DataFrame) -> pd.DataFrame:
    """Counts of discarded trials per group (thesis 3.7), from the trial statuses of a batch.

    Parameters
    ----------
    result : BatchResult
    subjects : DataFrame
        ``subjects.csv`` (``subject_id, group``).

    Returns
    -------
    DataFrame
        Index = group; columns ``trials`` (rows of trials.csv), ``analysed``, one count per skip stage, with the
        experimenter exclusions split into ``task_failure`` (reason matching :data:`TASK_FAILURE_PATTERN`) and
        ``excluded_other``, then ``discarded``, ``discarded_pct`` and ``task_failure_pct`` (% of ``trials``).
    """
    trials = result.trials.merge(subjects[["subject_id", "group"]], on="subject_id", how="left")
    status = trials["status"].where(
        trials["status"] != "excluded",
        np.where(trials["reason"].astype(str).str.contains(TASK_FAILURE_PATTERN), "task_failure", "excluded_other"),
    )
    counts = pd.crosstab(trials["group"], status)
    stages = ["task_failure", "excluded_other", "missing", "load", "damaged", "plausibility", "segmentation", "kinematics"]
    for col in ["analysed", *stages]:
        if col not in counts:
            counts[col] = 0
    table = counts[["analysed", *stages]].copy()
    table.insert(0, "trials", table.sum(axis=1))
    table["discarded"] = table["trials"] - table["analysed"]
    table["discarded_pct"] = 100.0 * table["discarded"] / table["trials"]
    table["task_failure_pct"] = 100.0 * table["task_failure"] / table["trials"]
    table.index.name = "group"
    table.columns.name = None
    return table

