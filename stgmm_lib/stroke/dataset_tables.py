"""The checks of a dataset's ``subjects.csv`` and ``trials.csv``: against the protocol, and against the file names.

``trials.csv`` is the lab's trial log; every row says which subject a recording belongs to, to which target, and
whether the experimenter excluded it. A wrong cell there gives a silently wrong answer (a trial analysed that the
experimenter excluded, a fifth target ``fcl``, a control's recording analysed as a stroke subject's), so
:func:`check_trials` refuses every row it cannot trust, with the file, the line and the fix; it stops the batch,
because no result computed from such a table can be trusted. The rules:

* ``subjects.csv`` (:func:`check_subjects`): ``subject_id`` present and unique; ``group`` ``stroke`` or ``control``;
  ``country`` one of the recording centres (:data:`~stgmm_lib.stroke.recordings.COUNTRIES`); ``initials`` two capital
  letters and one lower-case letter; no two subjects of one country with the same initials (their recordings would
  have the same names);
* ``trials.csv``: ``set`` and ``trial`` whole numbers within the protocol (1-2, 1-40); ``session`` one of ``PRE``,
  ``POST``, ``FU``; ``target`` one of :data:`TARGETS` (exactly: ``fcl`` is refused, naming ``FCL``);
  ``experimenter_excluded`` one of :data:`EXCLUDED_TRUE` or :data:`EXCLUDED_FALSE` (any letter case), or empty when
  ``reason`` is empty too (an empty mark beside a reason is refused: was the trial excluded?); ``subject_id`` a
  subject of ``subjects.csv``; ``file`` a valid G4 name (:func:`~stgmm_lib.stroke.recordings.parse_g4_name`),
  listed once, whose country and initials are those of the row's subject and whose set, trial and session are the
  row's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .recordings import COUNTRIES, N_SETS, N_TRIALS_PER_SET, SESSIONS, InvalidG4Name, TableError, parse_g4_name

__all__ = ["TARGETS", "EXCLUDED_TRUE", "EXCLUDED_FALSE", "check_subjects", "check_trials"]

TARGETS = ("NC", "FC", "FCL", "FIL")
"""Targets of the reach-to-grasp task (thesis 3.2.2): near centre, far centre, far contralateral, far ipsilateral."""

EXCLUDED_TRUE = ("true", "1", "yes", "y", "t")
"""Values of ``experimenter_excluded`` that mark an excluded trial (compared in lower case)."""

EXCLUDED_FALSE = ("false", "0", "no", "n", "f")
"""Values of ``experimenter_excluded`` that mark a kept trial (compared in lower case; an empty cell too, when the
row has no ``reason``)."""


def _first(bad: pd.Series) -> tuple[int, int]:
    """The 1-based file line of the first True row (after the header) and the number of True rows."""
    return int(np.argmax(bad.to_numpy())) + 2, int(bad.sum())


def _more(count: int) -> str:
    return f" ({count - 1} more such row(s))" if count > 1 else ""


def check_subjects(subjects: pd.DataFrame, path: Path) -> None:
    """Check ``subjects.csv`` (text cells) against the protocol; a :class:`TableError` names the file and line."""
    ids = subjects["subject_id"].str.strip()
    if (ids == "").any():
        line, n = _first(ids == "")
        raise TableError(f"{path}: empty subject_id at line {line}{_more(n)}")
    doubled = subjects["subject_id"][subjects["subject_id"].duplicated()]
    if len(doubled):
        raise TableError(f"{path}: subject {doubled.iloc[0]!r} listed more than once")
    for column, allowed, what in (("group", ("stroke", "control"), "neither 'stroke' nor 'control'"),
                                  ("country", COUNTRIES, f"not one of the recording centres {', '.join(COUNTRIES)} "
                                                         "(the country code of the file names)")):
        bad = ~subjects[column].isin(allowed)
        if bad.any():
            line, n = _first(bad)
            raise TableError(f"{path}: {column} {subjects[column][bad].iloc[0]!r} at line {line} is {what}{_more(n)}")
    bad = ~subjects["initials"].str.fullmatch(r"[A-Z]{2}[a-z]")
    if bad.any():
        line, n = _first(bad)
        raise TableError(f"{path}: initials {subjects['initials'][bad].iloc[0]!r} at line {line} must be two capital "
                         f"letters (forename) and one lower-case letter (surname), as in the file names{_more(n)}")
    same = subjects.duplicated(["country", "initials"], keep=False)
    if same.any():
        first = subjects[same].iloc[0]
        twins = subjects[same & (subjects["country"] == first["country"]) & (subjects["initials"] == first["initials"])]
        lines = ", ".join(f"{sid} (line {i + 2})" for i, sid in zip(twins.index, twins["subject_id"], strict=True))
        raise TableError(f"{path}: subjects {lines} share country {first['country']} and initials "
                         f"{first['initials']!r}: their recordings would have the same file names; give one of them "
                         "other initials (e.g. a second letter of the surname) and rename its files")


def _excluded(trials: pd.DataFrame, path: Path) -> pd.Series:
    """The ``experimenter_excluded`` column as bool; a mark outside the vocabulary is a TableError with its line."""
    mark = trials["experimenter_excluded"].str.strip().str.lower()
    reason = trials["reason"].str.strip()
    unknown = ~mark.isin(EXCLUDED_TRUE + EXCLUDED_FALSE) & (mark != "")
    if unknown.any():
        line, n = _first(unknown)
        raise TableError(
            f"{path}: experimenter_excluded {trials['experimenter_excluded'][unknown].iloc[0]!r} at line {line} is "
            f"neither true ({', '.join(EXCLUDED_TRUE)}) nor false ({', '.join(EXCLUDED_FALSE)}){_more(n)}; write "
            "true for a trial the experimenter excluded")
    unclear = (mark == "") & (reason != "")
    if unclear.any():
        line, n = _first(unclear)
        raise TableError(f"{path}: experimenter_excluded is empty at line {line} but a reason is given "
                         f"({trials['reason'][unclear].iloc[0]!r}){_more(n)}: write true if the trial was excluded, "
                         "false if the reason is only a note")
    return mark.isin(EXCLUDED_TRUE)


def _protocol(trials: pd.DataFrame, path: Path) -> None:
    """Set, trial, session and target of every row within the protocol (set and trial converted to int)."""
    for col, top in (("set", N_SETS), ("trial", N_TRIALS_PER_SET)):
        bad = ~trials[col].str.fullmatch(r"\d+")
        if bad.any():
            line, n = _first(bad)
            raise TableError(f"{path}: column {col!r} has non-integer values, e.g. {trials[col][bad].iloc[0]!r} at "
                             f"line {line}{_more(n)}")
        trials[col] = trials[col].astype(int)
        bad = ~trials[col].between(1, top)
        if bad.any():
            line, n = _first(bad)
            raise TableError(f"{path}: {col} {trials[col][bad].iloc[0]} at line {line} is outside 1..{top} (thesis "
                             f"3.2.3: {N_SETS} sets of {N_TRIALS_PER_SET} trials){_more(n)}")
    for col, allowed in (("session", SESSIONS), ("target", TARGETS)):
        bad = ~trials[col].isin(allowed)
        if bad.any():
            line, n = _first(bad)
            value = trials[col][bad].iloc[0]
            hint = f" (did you mean {value.strip().upper()!r}?)" if value.strip().upper() in allowed else ""
            raise TableError(f"{path}: {col} {value!r} at line {line} is not one of {', '.join(allowed)}{hint}{_more(n)}")


def _names_match(trials: pd.DataFrame, subjects: pd.DataFrame, path: Path) -> None:
    """Every ``file`` is a G4 name of the row's subject, set, trial and session."""
    by_id = subjects.set_index("subject_id")
    by_name = {(c, i): sid for sid, c, i in zip(subjects["subject_id"], subjects["country"], subjects["initials"],
                                                strict=True)}
    for i, row in enumerate(trials.itertuples(index=False)):
        line = i + 2
        try:
            name = parse_g4_name(row.file)
        except InvalidG4Name as err:
            raise TableError(f"{path}: line {line}: {err}; the file column holds the correct name of the trial's "
                             "recording") from None
        subject = by_id.loc[row.subject_id]
        if (name.country, name.initials) != (subject["country"], subject["initials"]):
            owner = by_name.get((name.country, name.initials))
            whose = (f"subject {owner} ({by_id.loc[owner, 'group']})" if owner is not None
                     else "no subject of subjects.csv")
            raise TableError(
                f"{path}: line {line}: file {row.file!r} is listed under subject {row.subject_id} ({subject['group']}, "
                f"{subject['country']} {subject['initials']}), but its name is of {name.country} {name.initials}, "
                f"{whose}: correct the subject_id or the file name")
        for field, listed in (("set", row.set), ("trial", row.trial), ("session", row.session)):
            if getattr(name, field) != listed:
                raise TableError(f"{path}: line {line}: file {row.file!r} is {field} {getattr(name, field)} by its "
                                 f"name, but the row says {field} {listed}")


def check_trials(trials: pd.DataFrame, subjects: pd.DataFrame, path: Path) -> pd.DataFrame:
    """Check ``trials.csv`` (text cells) against the protocol, ``subjects.csv`` and the file names.

    Returns
    -------
    pandas.DataFrame
        The table with ``set`` and ``trial`` as int, ``experimenter_excluded`` as bool and ``file`` without a
        ``.csv``/``.xlsx`` extension.

    Raises
    ------
    TableError
        Naming ``path``, the line and the problem (see the module docstring).
    """
    trials = trials.copy()
    trials["file"] = trials["file"].str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False)
    _protocol(trials, path)
    trials["experimenter_excluded"] = _excluded(trials, path)
    unknown = sorted(set(trials["subject_id"]) - set(subjects["subject_id"]))
    if unknown:
        raise TableError(f"{path}: subject(s) {', '.join(unknown[:5])} not in subjects.csv")
    duplicated = trials["file"][trials["file"].duplicated()]
    if len(duplicated):
        raise TableError(f"{path}: file {duplicated.iloc[0]!r} listed more than once")
    _names_match(trials, subjects, path)
    return trials
