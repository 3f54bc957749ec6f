"""Joint angles from any tracker: a tidy table of segmented movements -> the inputs of the chapter-3 models.

A lab whose joint angles come from another system (optical markers, IMUs, markerless video) skips the G4 batch
(notebooks 02-03) and gives notebooks 04-05 one CSV file with one row per sample of every analysed movement:

========================  ==================================================================================
column                    content
========================  ==================================================================================
``subject``               subject id, as in ``subjects.csv`` (beside the table, or given separately)
``target``                ``NC``, ``FC``, ``FCL`` or ``FIL``
``trial``                 trial number (an integer; unique per subject, set and session)
``joint``                 ``EE`` (elbow extension), ``SA`` (shoulder abduction), ``SE`` (shoulder extension)
``time_s``                time, s, strictly increasing within a trial and joint (any origin, any rate)
``angle_deg``             the joint angle, degrees (definitions of Table A4.1)
``group`` (optional)      ``stroke`` or ``control``; taken from ``subjects.csv`` when absent
``set``, ``session``      optional: set number (default 1) and session (default ``PRE``)
``trunk_displacement_cm`` optional: the trial's forward trunk displacement, cm (the same value on its rows)
========================  ==================================================================================

Each trial must hold the movement only, from onset to offset (the segmentation is the lab's), every one of the
three joints, at least :data:`MIN_SAMPLES` samples per joint; each subject needs at least :data:`MIN_TRIALS_PER_CELL`
trials for every target that occurs in the table. Refused as well, because analysed they give a silently wrong
answer: a trial or set number that is not a whole number (``1.5`` would merge two trials); a trial lasting less
than :data:`MIN_MOVEMENT_S` or more than :data:`MAX_MOVEMENT_S` (``time_s`` in minutes or milliseconds); a trial
whose angles all lie within ±2π (radians); an angle beyond ±360 deg; a joint whose angle does not change within a
trial; a ``trunk_displacement_cm`` that is not a number, or that differs between the rows of a trial (it is one
value per trial), or is missing on some of its rows only. :func:`segments_from_table` checks all of this, naming
the file, the trial and the line, and returns the table as the batch's segments (each trial's time from its first
sample), which a chapter-3 reading scales and resamples for the models like the G4 batch's
(:func:`stgmm_lib.stroke.prepare_points`). The per-trial measures (movement time, final angles, trunk displacement)
come from the same table. The batch's own ``ch3_segments.csv.gz`` is such a table.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .dataset_tables import TARGETS
from .pipeline import JOINT_ANGLE_COLUMNS, MEASURE_COLUMNS
from .readings import SEGMENT_COLUMNS
from .recordings import SESSIONS, TableError, decode_text, separator_problem

__all__ = ["TABLE_COLUMNS", "OPTIONAL_TABLE_COLUMNS", "MIN_TRIALS_PER_CELL", "MIN_SAMPLES", "TABLE_TARGETS",
           "MIN_MOVEMENT_S", "MAX_MOVEMENT_S", "read_trajectory_table", "segments_from_table"]

TABLE_COLUMNS = ("subject", "target", "trial", "joint", "time_s", "angle_deg")
"""Required columns of a trajectory table."""

OPTIONAL_TABLE_COLUMNS = ("group", "set", "session", "trunk_displacement_cm")
"""Optional columns of a trajectory table."""

TABLE_TARGETS = TARGETS
"""Targets of the reach-to-grasp task (thesis 3.2.2)."""

MIN_TRIALS_PER_CELL = 2
"""Fewest trials per subject and target: a per-subject model needs repeated movements."""

MIN_SAMPLES = 5
"""Fewest samples per trial and joint."""

MIN_MOVEMENT_S = 0.1
"""Shortest plausible reach-to-grasp movement, s (the thesis's movements last about 0.5 to 3 s)."""

MAX_MOVEMENT_S = 30.0
"""Longest plausible movement of one trial, s; longer is ``time_s`` in ms, or several movements in one trial."""

_TRIAL_KEYS = ["subject", "target", "set", "session", "trial"]
_JOINT_ORDER = {joint: i for i, joint in enumerate(JOINT_ANGLE_COLUMNS)}


def read_trajectory_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read a trajectory table (CSV, UTF-8, comma separated) with its columns checked; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise TableError(f"{path}: trajectory table not found")
    text = decode_text(path, path.read_bytes())
    if not text.strip():
        raise TableError(f"{path}: the trajectory table is empty")
    problem = separator_problem(text.splitlines()[0])
    if problem is not None:
        raise TableError(f"{path}: {problem}")
    table = pd.read_csv(io.StringIO(text), dtype={"subject": str, "target": str, "joint": str, "session": str,
                                                   "group": str}, keep_default_na=False, na_values=[""])
    _check_columns(table, str(path))
    return table


def _check_columns(table: pd.DataFrame, where: str) -> None:
    missing = [c for c in TABLE_COLUMNS if c not in table.columns]
    if missing:
        raise TableError(f"{where}: missing column(s) {', '.join(missing)}; a trajectory table needs "
                         f"{', '.join(TABLE_COLUMNS)} (see environment_docs/data_format.md)")


def _label(keys: tuple) -> str:
    subject, target, set_no, session, trial = keys
    return f"subject {subject}, target {target}, set {set_no}, session {session}, trial {trial}"


def _checked_columns(table: pd.DataFrame, where: str, subjects: pd.DataFrame | None) -> pd.DataFrame:
    """Types, allowed values and groups of a trajectory table."""
    table = table.copy()
    table["set"] = table["set"] if "set" in table else 1
    table["session"] = table["session"] if "session" in table else "PRE"
    for col in ("time_s", "angle_deg", "trial", "set"):
        values = pd.to_numeric(table[col], errors="coerce")
        bad = ~np.isfinite(values.to_numpy(float))
        if bad.any():
            line = int(np.argmax(bad)) + 2
            raise TableError(f"{where}: column {col!r} has a missing or non-numeric value "
                             f"{str(table[col].iloc[line - 2])!r} at line {line}")
        if col in ("trial", "set"):
            fractional = values.to_numpy(float) != np.round(values.to_numpy(float))
            if fractional.any():
                line = int(np.argmax(fractional)) + 2
                raise TableError(f"{where}: {col} {str(table[col].iloc[line - 2])!r} at line {line} is not a whole number "
                                 f"(each {col} is numbered 1, 2, ...)")
        table[col] = values.astype(int) if col in ("trial", "set") else values.astype(float)
    beyond = table["angle_deg"].abs() > 360.0
    if beyond.any():
        line = int(np.argmax(beyond.to_numpy())) + 2
        raise TableError(f"{where}: angle_deg {table['angle_deg'].iloc[line - 2]:g} at line {line} is beyond +-360 deg: "
                         "not a joint angle in degrees")
    if "trunk_displacement_cm" in table:
        table["trunk_displacement_cm"] = _trunk_values(table["trunk_displacement_cm"], where)
    for col, allowed in (("joint", tuple(JOINT_ANGLE_COLUMNS)), ("target", TABLE_TARGETS), ("session", SESSIONS)):
        bad = ~table[col].astype(str).isin(allowed)
        if bad.any():
            raise TableError(f"{where}: {col} {table[col][bad].iloc[0]!r} at line {int(np.argmax(bad)) + 2} is not one "
                             f"of {', '.join(allowed)}")
    return _with_groups(table, where, subjects)


def _trunk_values(column: pd.Series, where: str) -> pd.Series:
    """``trunk_displacement_cm`` as floats (empty cells NaN); a cell that is not a number is a TableError."""
    values = pd.to_numeric(column, errors="coerce")
    bad = values.isna() & column.notna() & (column.astype(str).str.strip() != "")
    if bad.any():
        line = int(np.argmax(bad.to_numpy())) + 2
        raise TableError(f"{where}: trunk_displacement_cm {column.iloc[line - 2]!r} at line {line} is not a number "
                         "(leave the column empty for every row of a trial without one)")
    return values.astype(float)


def _with_groups(table: pd.DataFrame, where: str, subjects: pd.DataFrame | None) -> pd.DataFrame:
    table["subject"] = table["subject"].astype(str)
    if subjects is not None:
        known = subjects.assign(subject_id=subjects["subject_id"].astype(str)).set_index("subject_id")["group"]
        unknown = sorted(set(table["subject"]) - set(known.index))
        if unknown:
            raise TableError(f"{where}: subject(s) {', '.join(unknown[:5])} not in the subjects table")
        if "group" in table and (table["group"].astype(str) != table["subject"].map(known)).any():
            row = int(np.argmax(table["group"].astype(str) != table["subject"].map(known).to_numpy()))
            raise TableError(f"{where}: group {table['group'].iloc[row]!r} of subject {table['subject'].iloc[row]} at "
                             f"line {row + 2} differs from the subjects table ({known[table['subject'].iloc[row]]!r})")
        table["group"] = table["subject"].map(known)
    elif "group" not in table:
        raise TableError(f"{where}: no group column and no subjects table to take the groups from")
    bad = ~table["group"].isin(["stroke", "control"])
    if bad.any():
        raise TableError(f"{where}: group {table['group'][bad].iloc[0]!r} at line {int(np.argmax(bad)) + 2} is "
                         "neither 'stroke' nor 'control'")
    return table


def _check_trial_values(trial: pd.DataFrame, where: str, label: str) -> None:
    """One trial's duration, angle units, varying angles and one trunk displacement."""
    duration = float(trial["time_s"].max() - trial["time_s"].min())
    if not MIN_MOVEMENT_S <= duration <= MAX_MOVEMENT_S:
        unit = "milliseconds" if duration > MAX_MOVEMENT_S else "minutes"
        raise TableError(f"{where}: {label} lasts {duration:.4g} s (lines {trial.index[0] + 2} to "
                         f"{trial.index[-1] + 2}); a reach lasts {MIN_MOVEMENT_S:g} to {MAX_MOVEMENT_S:g} s: is time_s "
                         f"in {unit}? It must be in seconds")
    if float(trial["angle_deg"].abs().max()) <= 2 * np.pi:
        raise TableError(f"{where}: {label}: every angle lies within +-2 pi (largest "
                         f"{trial['angle_deg'].abs().max():.3g}, lines {trial.index[0] + 2} to {trial.index[-1] + 2}): "
                         "the angles are in radians; angle_deg must be in degrees (multiply by 180/pi)")
    for joint, rows in trial.groupby("joint", sort=False):
        if float(np.ptp(rows["angle_deg"].to_numpy())) == 0.0:
            raise TableError(f"{where}: {label}, joint {joint}: the angle is {rows['angle_deg'].iloc[0]:g} deg on "
                             f"every row (lines {rows.index[0] + 2} to {rows.index[-1] + 2}): a joint that does not "
                             "move cannot be scaled (eq. 3.3); a tracker that lost the joint?")
    if "trunk_displacement_cm" in trial:
        trunk = trial["trunk_displacement_cm"]
        if trunk.isna().any() and trunk.notna().any():
            line = int(trunk.index[trunk.isna() != trunk.isna().iloc[0]][0]) + 2
            raise TableError(f"{where}: {label}: trunk_displacement_cm is missing on some rows only (line {line}); "
                             "give the trial's value on all its rows, or on none")
        if trunk.nunique() > 1:
            line = int(trunk.index[trunk != trunk.iloc[0]][0]) + 2
            raise TableError(f"{where}: {label}: trunk_displacement_cm is {trunk.iloc[0]:g} at line "
                             f"{trunk.index[0] + 2} but {trunk.loc[line - 2]:g} at line {line}; it is one value per "
                             "trial (the forward trunk displacement from onset to offset), the same on all its rows")


def _check_trials(table: pd.DataFrame, where: str, min_trials: int) -> None:
    """Every trial has every joint, enough samples, increasing time and plausible values; every cell has enough
    trials."""
    for keys, trial in table.groupby(_TRIAL_KEYS, sort=False):
        joints = set(trial["joint"])
        if joints != set(JOINT_ANGLE_COLUMNS):
            missing = ", ".join(j for j in JOINT_ANGLE_COLUMNS if j not in joints)
            raise TableError(f"{where}: {_label(keys)} has no {missing} samples; every trial needs "
                             f"{', '.join(JOINT_ANGLE_COLUMNS)}")
        for joint, rows in trial.groupby("joint", sort=False):
            if len(rows) < MIN_SAMPLES:
                raise TableError(f"{where}: {_label(keys)}, joint {joint}: only {len(rows)} samples (at least "
                                 f"{MIN_SAMPLES})")
            steps = np.diff(rows["time_s"].to_numpy())
            if not np.all(steps > 0):
                line = int(rows.index[1:][steps <= 0][0]) + 2
                raise TableError(f"{where}: time_s does not increase at line {line} ({_label(keys)}, joint {joint}); "
                                 "each trial's samples must be in time order")
        _check_trial_values(trial, where, _label(keys))
    cells = table.drop_duplicates(_TRIAL_KEYS).groupby(["subject", "target"]).size()
    few = cells[cells < min_trials]
    if len(few):
        (subject, target), n = few.index[0], int(few.iloc[0])
        raise TableError(f"{where}: subject {subject}, target {target} has {n} trial(s); at least {min_trials} per "
                         f"subject and target are needed for its model ({len(few)} such cells)")
    targets = set(table["target"])
    for subject, part in table.groupby("subject"):
        lacking = sorted(targets - set(part["target"]), key=TABLE_TARGETS.index)
        if lacking:
            raise TableError(f"{where}: subject {subject} has no trials to target(s) {', '.join(lacking)}, which other "
                             "subjects have; every subject needs every target of the table")


def _trial_measures(trial: pd.DataFrame) -> dict:
    """Measures of one trial: movement time, final angles, trunk displacement."""
    t0, t1 = float(trial["time_s"].min()), float(trial["time_s"].max())
    finals = {f"final_{joint}_deg": float(trial.loc[trial["joint"] == joint, "angle_deg"].iloc[-1])
              for joint in JOINT_ANGLE_COLUMNS}
    trunk = trial["trunk_displacement_cm"].iloc[0] if "trunk_displacement_cm" in trial else np.nan  # one per trial
    return {"movement_time_s": t1 - t0, "trunk_displacement_cm": float(trunk), **finals,
            "onset_frame": pd.NA, "split_frame": pd.NA, "offset_frame": pd.NA, "faulty_fraction": 0.0}


def segments_from_table(
    table: pd.DataFrame | str | os.PathLike,
    subjects: pd.DataFrame | None = None,
    *,
    min_trials: int = MIN_TRIALS_PER_CELL,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The chapter-3 segments and per-trial measures of a trajectory table from any tracker.

    Parameters
    ----------
    table : pandas.DataFrame or path-like
        The trajectory table (columns in the module docstring), or its CSV file.
    subjects : pandas.DataFrame, optional
        ``subjects.csv`` (``subject_id, group``, ...); required when the table has no ``group`` column.
    min_trials : int
        Fewest trials per subject and target.

    Returns
    -------
    segments, measures : pandas.DataFrame
        As :attr:`stgmm_lib.stroke.BatchResult.segments` (each trial's time from its first sample, s) and
        ``.measures`` (segmentation frames missing, ``file`` a label of the trial), so notebooks 04 and 05 treat
        them like the G4 batch's; a chapter-3 reading turns the segments into model points
        (:func:`stgmm_lib.stroke.prepare_points`).

    Raises
    ------
    TableError
        A ValueError naming the file (or "trajectory table"), the trial or line and the problem.
    """
    where = str(table) if isinstance(table, (str, os.PathLike)) else "trajectory table"
    frame = read_trajectory_table(table) if isinstance(table, (str, os.PathLike)) else table.reset_index(drop=True)
    _check_columns(frame, where)
    frame = _checked_columns(frame, where, subjects)
    _check_trials(frame, where, min_trials)
    rows, parts = [], []
    for keys, trial in frame.groupby(_TRIAL_KEYS, sort=True):
        subject, target, set_no, session, trial_no = keys
        key = {"subject": subject, "group": trial["group"].iloc[0], "target": target, "trial": int(trial_no),
               "set": int(set_no), "session": session}
        measures = _trial_measures(trial)
        rows.append({**key, "file": f"{subject}_S{set_no}T{trial_no}{session}_{target}", **measures})
        part = trial.sort_values(["joint", "time_s"], key=lambda c: c.map(_JOINT_ORDER) if c.name == "joint" else c,
                                 kind="stable")
        parts.append(part.assign(**key, time_s=part["time_s"] - float(trial["time_s"].min()),
                                 trunk_displacement_cm=measures["trunk_displacement_cm"]))
    measures = pd.DataFrame(rows, columns=list(MEASURE_COLUMNS))
    order = measures.sort_values(["subject", "session", "set", "trial"], kind="stable").index.to_numpy()
    measures = measures.loc[order].reset_index(drop=True)
    segments = pd.concat([parts[i] for i in order], ignore_index=True)[list(SEGMENT_COLUMNS)]
    return segments, measures
