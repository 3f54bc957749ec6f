"""G4 recording files: names, renaming plans, loading and data-quality checks.

A chapter-3 dataset stores one file per trial in ``recordings/``, named ``g4_CCNNnS<set>T<trial><SESSION>`` with the
extension ``.csv`` or ``.xlsx`` (thesis 3.3.1):

* ``g4_`` fixed prefix;
* ``CC`` country code, ``CA`` (Canada), ``IL`` (Israel) or ``IN`` (India);
* ``NNn`` the subject's initials, two capital letters of the forename and one lower-case letter of the surname;
* ``S<set>T<trial>`` set number (1, 2) and trial number (1 ... 40), without zero padding;
* ``<SESSION>`` recording session type, ``PRE`` (pre-treatment), ``POST`` (post-treatment) or ``FU`` (follow-up).

Each file holds the columns ``time_s`` and, for the sensors k = 1 ... 5 (M1 index MCP, M2 forearm, M3 upper arm,
M4 acromion, M5 sternum), ``M{k}_x, M{k}_y, M{k}_z`` in cm and ``M{k}_azimuth, M{k}_elevation, M{k}_roll`` in
degrees, sampled at 120 Hz. A sample whose sensor values are all zero is a dropped sample: the G4 hub did not deliver
it (thesis 3.3.2). The full format is described in ``environment_docs/data_format.md``.

Raw data is never modified: :func:`apply_rename_plan` copies or links files into another folder.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np
import pandas as pd

__all__ = [
    "read_text_table",
    "TableError",
    "COUNTRIES",
    "N_SETS",
    "N_TRIALS_PER_SET",
    "SESSIONS",
    "SAMPLING_RATE_HZ",
    "N_SENSORS",
    "RECORDING_COLUMNS",
    "RECORDING_EXTENSIONS",
    "InvalidG4Name",
    "G4Name",
    "parse_g4_name",
    "plan_renames",
    "apply_rename_plan",
    "RecordingError",
    "Recording",
    "load_recording",
    "faulty_fraction",
    "inserted_samples",
    "content_digest",
]

COUNTRIES = ("CA", "IL", "IN")
"""Country codes of the recording centres (Canada, Israel, India)."""

SESSIONS = ("PRE", "POST", "FU")
"""Recording session types: pre-treatment, post-treatment, follow-up."""

N_SETS = 2
"""Sets per session (thesis 3.2.3: two sets); set numbers are 1 ... N_SETS."""

N_TRIALS_PER_SET = 40
"""Trials per set (thesis 3.2.3: 40, ten per target); trial numbers are 1 ... N_TRIALS_PER_SET."""

SAMPLING_RATE_HZ = 120.0
"""G4 Polhemus sampling rate (Appendix A2)."""

N_SENSORS = 5
"""Sensors M1 (index MCP), M2 (forearm), M3 (upper arm), M4 (acromion), M5 (sternum)."""

_POSITION_AXES = ("x", "y", "z")
_ORIENTATION_ANGLES = ("azimuth", "elevation", "roll")
RECORDING_COLUMNS: tuple[str, ...] = ("time_s",) + tuple(
    f"M{k}_{c}" for k in range(1, N_SENSORS + 1) for c in _POSITION_AXES + _ORIENTATION_ANGLES
)
"""The 31 columns of a recording file: time (s), then per sensor x, y, z (cm), azimuth, elevation, roll (deg)."""

RECORDING_EXTENSIONS = (".csv", ".xlsx")
"""File extensions a recording may have."""

_RATE_TOLERANCE = 0.02  # relative tolerance on the mean sampling rate
_STEP_TOLERANCE = 0.10  # relative tolerance on the median time step (a rounded time stamp moves it by a few %)
_GAP_RESIDUAL = 0.3  # a step of n sampling periods must lie within n +- this many periods


# ----------------------------------------------------------------------------------------------------------- names
class InvalidG4Name(ValueError):
    """A recording file name does not follow the ``g4_CCNNnS<set>T<trial><SESSION>`` convention."""


class G4Name(NamedTuple):
    """The fields of a valid G4 recording name."""

    country: str
    initials: str
    set: int
    trial: int
    session: str

    @property
    def stem(self) -> str:
        """The canonical base name, e.g. ``g4_ILDAkS1T7PRE``."""
        return f"g4_{self.country}{self.initials}S{self.set}T{self.trial}{self.session}"


_STRICT = re.compile(r"g4_(?P<country>.{2})(?P<initials>.{3})S(?P<set>\d+)T(?P<trial>\d+)(?P<session>[A-Za-z]+)")


def _strip_extension(name: str | os.PathLike) -> str:
    base = Path(name).name
    for ext in RECORDING_EXTENSIONS:
        if base.lower().endswith(ext):
            return base[: -len(ext)]
    return base


def parse_g4_name(name: str | os.PathLike) -> G4Name:
    """Parse a G4 recording name ``g4_CCNNnS<set>T<trial><SESSION>``.

    Parameters
    ----------
    name : str or path-like
        A base name, file name or path; a ``.csv`` / ``.xlsx`` extension and any folder are ignored.

    Returns
    -------
    G4Name
        ``(country, initials, set, trial, session)``; ``set`` and ``trial`` are ints.

    Raises
    ------
    InvalidG4Name
        Naming exactly which part is wrong (prefix, country, initials, set, trial, session, extra characters).
    """
    stem = _strip_extension(name)
    label = f"file name {stem!r}"
    if not stem.startswith("g4_"):
        raise InvalidG4Name(f"{label}: must start with 'g4_' (lower-case g4 and one underscore), found {stem[:3]!r}")
    match = _STRICT.fullmatch(stem)
    if match is None:
        body = stem[3:]
        if not re.search(r"S\d+", body):
            raise InvalidG4Name(f"{label}: no set number 'S<set>' found")
        if not re.search(r"S\d+T\d+", body):
            raise InvalidG4Name(f"{label}: no trial number 'T<trial>' right after the set number")
        head = re.split(r"S\d+T\d+", body, maxsplit=1)[0]
        if len(head) != 5:
            raise InvalidG4Name(
                f"{label}: expected 2 letters of country code and 3 of initials before 'S<set>', "
                f"found {len(head)} characters {head!r}"
            )
        if not re.fullmatch(r"[A-Za-z]+", stem.split("T", 1)[-1].lstrip("0123456789")):
            raise InvalidG4Name(f"{label}: session type must follow the trial number directly (one of PRE, POST, FU)")
        raise InvalidG4Name(f"{label}: does not match g4_CCNNnS<set>T<trial><SESSION>")
    country, initials = match["country"], match["initials"]
    set_text, trial_text, session = match["set"], match["trial"], match["session"]
    if country not in COUNTRIES:
        raise InvalidG4Name(f"{label}: country code {country!r} is not one of {', '.join(COUNTRIES)}")
    if not re.fullmatch(r"[A-Z]{2}[a-z]", initials):
        raise InvalidG4Name(
            f"{label}: initials {initials!r} must be two capital letters (forename) and one lower-case letter (surname)"
        )
    for field_name, text, top in (("set", set_text, N_SETS), ("trial", trial_text, N_TRIALS_PER_SET)):
        if text.startswith("0"):
            raise InvalidG4Name(
                f"{label}: {field_name} number {text!r} must be a positive integer without leading zeros"
            )
        if int(text) > top:
            raise InvalidG4Name(f"{label}: {field_name} number {text} is outside 1..{top} (thesis 3.2.3: "
                                f"{N_SETS} sets of {N_TRIALS_PER_SET} trials)")
    if session not in SESSIONS:
        raise InvalidG4Name(f"{label}: session type {session!r} is not one of {', '.join(SESSIONS)}")
    return G4Name(country, initials, int(set_text), int(trial_text), session)


# ----------------------------------------------------------------------------------------------------------- repair
_LOOSE = re.compile(r"g4(?P<country>[a-z]{2})(?P<initials>[a-z]{0,4}?)s(?P<set>\d+)t(?P<trial>\d+)(?P<session>[a-z]*)")


def _edit_distance(a: str, b: str) -> int:
    """Optimal-string-alignment distance (substitution, insertion, deletion, adjacent transposition)."""
    d = np.zeros((len(a) + 1, len(b) + 1), dtype=int)
    d[:, 0] = np.arange(len(a) + 1)
    d[0, :] = np.arange(len(b) + 1)
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            cost = int(a[i - 1] != b[j - 1])
            d[i, j] = min(d[i - 1, j] + 1, d[i, j - 1] + 1, d[i - 1, j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i, j] = min(d[i, j], d[i - 2, j - 2] + 1)
    return int(d[-1, -1])


class TableError(ValueError):
    """A dataset table (``subjects.csv``, ``trials.csv``) cannot be used; the message names the file and the fix."""


def decode_text(path: Path, data: bytes) -> str:
    """The bytes of a text file as UTF-8 (a byte-order mark is dropped), or a ValueError naming the bad byte.

    The message gives the line and column of the first byte that is not UTF-8 and says how to fix it: such a file
    was usually saved in a legacy code page (e.g. Windows-1252, where ``é`` is the byte ``0xe9``).
    """
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        column = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise TableError(
            f"{path}: not UTF-8 text: byte 0x{data[err.start]:02x} at line {line}, column {column}; save the file as "
            "UTF-8 (e.g. 'CSV UTF-8' in Excel, or iconv -f cp1252 -t utf-8)"
        ) from None


def separator_problem(header: str) -> str | None:
    """Describe a header line separated by something else than commas (a ``;``/decimal-comma export), or None."""
    if "," in header:
        return None
    for sep, name in ((";", "semicolons (;)"), ("\t", "tabs")):
        if header.count(sep) >= 1:
            return (f"columns are separated by {name}, not commas: a spreadsheet export with a decimal comma? Save it "
                    "as comma-separated values with '.' as the decimal point")
    return None


def read_text_table(
    table: pd.DataFrame | str | os.PathLike, what: str, required: Iterable[str], *, missing_hint: str = ""
) -> pd.DataFrame:
    """A dataset table (e.g. ``subjects.csv``, ``trials.csv``) with every cell kept as text, its columns checked.

    Parameters
    ----------
    table : pandas.DataFrame or path-like
        The table, or a CSV file read with ``dtype=str`` (empty cells stay empty strings).
    what : str
        What the table is, for error messages (e.g. ``"subjects"``).
    required : iterable of str
        Columns the table must have.
    missing_hint : str, optional
        Appended to the error raised when the file does not exist.

    Returns
    -------
    pandas.DataFrame
        The table (a DataFrame argument is returned as it is).

    Raises
    ------
    TableError
        A ValueError naming the file: it does not exist, is empty, is not UTF-8 (with the line and column of the
        first bad byte), is separated by semicolons or tabs, cannot be parsed as CSV, or lacks columns.
    """
    source = None
    if isinstance(table, (str, os.PathLike)):
        source = Path(table)
        if not source.is_file():
            raise TableError(f"{source}: missing {what} table (file does not exist){missing_hint}")
        text = decode_text(source, source.read_bytes())
        if not text.strip():
            raise TableError(f"{source}: the {what} table is empty (no header line)")
        problem = separator_problem(text.splitlines()[0])
        if problem is not None:
            raise TableError(f"{source}: {problem}")
        try:
            table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
        except pd.errors.ParserError as err:
            raise TableError(f"{source}: cannot be parsed as CSV ({err})") from None
    missing = [c for c in required if c not in table.columns]
    if missing:
        where = f"{source}: missing column(s)" if source is not None else f"{what} table lacks the column(s)"
        raise TableError(f"{where} {', '.join(missing)}")
    return table


def _repair_one(
    name: str,
    subjects: pd.DataFrame,
    trial_keys: dict[tuple[str, int, int], list[str]] | None,
    claimed: set[str],
) -> tuple[str | None, str]:
    """Return (new stem or None, reason) for a name that does not parse or does not match the subject tables.

    ``claimed`` holds the stems of the valid names: a repair never targets a trial that already has its file.
    """
    stem = _strip_extension(name)
    normalised = re.sub(r"[\s_\-\.]+", "", stem).lower()
    match = _LOOSE.fullmatch(normalised)
    if match is None:
        return None, "set and trial numbers or the country code cannot be read"
    country = match["country"].upper()
    if country not in COUNTRIES:
        return None, f"country code {country!r} is not one of {', '.join(COUNTRIES)}"
    set_no, trial_no = int(match["set"]), int(match["trial"])
    if not (1 <= set_no <= N_SETS and 1 <= trial_no <= N_TRIALS_PER_SET):
        return None, f"set {set_no} or trial {trial_no} outside 1..{N_SETS} and 1..{N_TRIALS_PER_SET}"
    typed = match["initials"]
    candidates = subjects[subjects["country"] == country]
    if candidates.empty:
        return None, f"no subject of subjects.csv was recorded in {country}"
    exact = candidates[candidates["initials"].str.lower() == typed]
    notes = []
    if len(exact) == 1:
        subject = exact.iloc[0]
    else:
        near = candidates[np.array([_edit_distance(i.lower(), typed) <= 1 for i in candidates["initials"]], dtype=bool)]
        if trial_keys is not None:
            open_trial = [
                any(
                    G4Name(country, ini, set_no, trial_no, session).stem not in claimed
                    for session in trial_keys.get((sid, set_no, trial_no), [])
                )
                for sid, ini in zip(near["subject_id"], near["initials"], strict=True)
            ]
            near = near[np.array(open_trial, dtype=bool)]
        if len(near) != 1:
            options = ", ".join(near["initials"]) if len(near) else "none"
            return None, (
                f"initials {typed!r} match no single subject of {country} within one typing error "
                f"(candidates: {options})"
            )
        subject = near.iloc[0]
        notes.append(f"initials {typed!r} -> {subject['initials']!r}")
    session_typed = match["session"].upper()
    sessions_known = trial_keys.get((subject["subject_id"], set_no, trial_no)) if trial_keys is not None else None
    if sessions_known is not None and session_typed not in sessions_known:
        if len(sessions_known) != 1:
            return None, (
                f"session {session_typed!r} not recorded for {subject['subject_id']} S{set_no}T{trial_no} "
                f"and several sessions exist ({', '.join(sessions_known)})"
            )
        notes.append(f"session {session_typed!r} -> {sessions_known[0]!r}")
        session = sessions_known[0]
    elif session_typed in SESSIONS:
        session = session_typed
    else:
        close = [s for s in SESSIONS if _edit_distance(s, session_typed) <= 1]
        if len(close) != 1:
            return None, f"session type {session_typed!r} is not one of {', '.join(SESSIONS)} and cannot be inferred"
        session = close[0]
        notes.append(f"session {session_typed!r} -> {session!r}")
    new = G4Name(country, subject["initials"], set_no, trial_no, session).stem
    if not notes:
        notes.append("separators or letter case")
    return new, "; ".join(notes)


def plan_renames(
    names: Iterable[str | os.PathLike],
    subjects: pd.DataFrame | str | os.PathLike,
    *,
    trials: pd.DataFrame | str | os.PathLike | None = None,
) -> pd.DataFrame:
    """Check recording names and plan the repair of invalid ones.

    A name is ``ok`` when it parses with :func:`parse_g4_name`, its country and initials belong to a subject in
    ``subjects`` and (if ``trials`` is given) it is a ``file`` of ``trials``. Otherwise a repair is attempted:

    * separators (``-``, spaces, dots, doubled or missing underscores) and letter case are normalised;
    * wrong initials are replaced by those of the only subject of the same country whose initials are within one
      typing error (substitution, insertion, deletion or swap of adjacent letters, ignoring case) and, if ``trials`` is
      given, who has a trial with that set and trial number whose file is not among the valid names;
    * a wrong or invalid session type is replaced by the session of the only ``trials`` row with that subject, set and
      trial (without ``trials``: by the only valid session type within one typing error).

    A repaired name must be a ``trials`` row (when given) not claimed by another file: a name claimed by one valid file
    and by repaired ones stays with the valid file; names claimed by several valid files (e.g. ``.csv`` and ``.xlsx``)
    or only by repaired ones are all ``unrepairable``, as are names that cannot be repaired unambiguously.

    Parameters
    ----------
    names : iterable of str or path-like
        File names (with or without extension and folders) as found in ``recordings/``.
    subjects : DataFrame or path
        ``subjects.csv``: needs the columns ``subject_id, country, initials``.
    trials : DataFrame or path, optional
        ``trials.csv``: needs ``file`` (the correct name, with or without extension), ``subject_id, session, set,
        trial``.

    Returns
    -------
    pandas.DataFrame
        One row per name: ``old`` (the name as given, file name only), ``new`` (the repaired file name with the same
        extension; equal to ``old`` when ok, empty when unrepairable), ``status`` (``ok``, ``repaired`` or
        ``unrepairable``) and ``reason``.
    """
    subjects = read_text_table(subjects, "subjects", ("subject_id", "country", "initials")).astype(
        {"subject_id": str, "country": str, "initials": str}
    )
    malformed = subjects.loc[~subjects["initials"].str.fullmatch(r"[A-Z]{2}[a-z]"), "subject_id"].tolist()
    if malformed:
        raise ValueError(
            f"subjects table: initials of {', '.join(malformed)} must be two capital letters and one lower-case letter"
        )
    trial_keys: dict[tuple[str, int, int], list[str]] | None = None
    known_files: set[str] | None = None
    if trials is not None:
        trials = read_text_table(trials, "trials", ("file", "subject_id", "session", "set", "trial"))
        trial_keys = {}
        for row in trials.itertuples(index=False):
            trial_keys.setdefault((str(row.subject_id), int(row.set), int(row.trial)), []).append(str(row.session))
        known_files = {_strip_extension(f) for f in trials["file"].astype(str)}
    by_country_initials = {(c, i) for c, i in zip(subjects["country"], subjects["initials"], strict=True)}

    def check(old: str) -> tuple[G4Name | None, str | None]:
        try:
            parsed = parse_g4_name(old)
        except InvalidG4Name as err:
            return None, str(err).split(": ", 1)[-1]
        if (parsed.country, parsed.initials) not in by_country_initials:
            return parsed, f"initials {parsed.initials!r} belong to no subject of {parsed.country}"
        if known_files is not None and parsed.stem not in known_files:
            return parsed, f"{parsed.stem!r} is not a file listed in trials.csv"
        return parsed, None

    names = [Path(raw).name for raw in names]
    checks = [check(old) for old in names]
    claimed = {parsed.stem for parsed, problem in checks if problem is None}
    rows = []
    for old, (parsed, problem) in zip(names, checks, strict=True):
        ext = old[len(_strip_extension(old)) :]
        if problem is None:
            rows.append({"old": old, "stem": parsed.stem, "ext": ext, "status": "ok", "reason": ""})
            continue
        new_stem, why = _repair_one(old, subjects, trial_keys, claimed)
        if new_stem is not None and known_files is not None and new_stem not in known_files:
            new_stem, why = None, f"repaired name {new_stem!r} is not a file listed in trials.csv"
        if new_stem is None:
            rows.append({"old": old, "stem": "", "ext": ext, "status": "unrepairable", "reason": f"{problem}; {why}"})
        else:
            rows.append(
                {
                    "old": old,
                    "stem": new_stem,
                    "ext": ext.lower(),
                    "status": "repaired",
                    "reason": f"{problem}; fixed {why}",
                }
            )

    plan = pd.DataFrame(rows, columns=["old", "stem", "ext", "status", "reason"])
    # a target name may be claimed only once; an ok name wins over a repaired one
    claimed = plan[plan["status"] != "unrepairable"]
    for stem, group in claimed.groupby("stem"):
        if len(group) < 2:
            continue
        keep = group.index[group["status"] == "ok"]
        losers = group.index.difference(keep) if len(keep) == 1 else group.index
        for idx in losers:
            others = ", ".join(plan.loc[group.index.difference([idx]), "old"])
            plan.loc[idx, "reason"] = (
                f"{plan.loc[idx, 'reason'] or 'valid name'}; but {stem!r} is also claimed by {others}"
            )
            plan.loc[idx, ["status", "stem"]] = ["unrepairable", ""]
    plan["new"] = np.where(plan["stem"] != "", plan["stem"] + plan["ext"], "")
    return plan[["old", "new", "status", "reason"]].reset_index(drop=True)


def apply_rename_plan(
    plan: pd.DataFrame, src_dir: str | os.PathLike, dst_dir: str | os.PathLike, *, mode: str = "copy"
) -> list[Path]:
    """Write the files of a renaming plan under their new names into another folder.

    Originals are never renamed, moved or deleted. Rows with status ``unrepairable`` are not written.

    Parameters
    ----------
    plan : DataFrame
        Output of :func:`plan_renames` (columns ``old, new, status``).
    src_dir, dst_dir : path-like
        Folder holding the ``old`` files and folder to write the ``new`` ones to (created); must differ.
    mode : {"copy", "link"}
        ``"copy"`` copies the file (with its metadata); ``"link"`` creates a symbolic link to the original.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    if mode not in ("copy", "link"):
        raise ValueError(f"mode must be 'copy' or 'link', got {mode!r}")
    missing = {"old", "new", "status"} - set(plan.columns)
    if missing:
        raise ValueError(f"rename plan lacks the column(s) {', '.join(sorted(missing))}")
    src, dst = Path(src_dir).resolve(), Path(dst_dir).resolve()
    if src == dst:
        raise ValueError(f"destination {dst} is the source folder: originals are never renamed in place")
    dst.mkdir(parents=True, exist_ok=True)
    written = []
    for row in plan[plan["status"] != "unrepairable"].itertuples(index=False):
        source, target = src / row.old, dst / row.new
        if not source.is_file():
            raise ValueError(f"{source}: file listed in the rename plan does not exist")
        if target.exists() or target.is_symlink():
            target.unlink()
        if mode == "copy":
            shutil.copy2(source, target)
        else:
            target.symlink_to(source)
        written.append(target)
    return written


# ----------------------------------------------------------------------------------------------------------- loading
class RecordingError(ValueError):
    """A recording file cannot be read as a G4 recording; the message names the file and the problem."""


@dataclass(frozen=True)
class Recording:
    """One G4 recording.

    Attributes
    ----------
    path : pathlib.Path
        The file read.
    time : ndarray, shape (N,)
        Sample times in s.
    positions : ndarray, shape (N, 5, 3)
        Sensor positions x, y, z in cm; sensor index 0 ... 4 is M1 ... M5.
    orientations : ndarray, shape (N, 5, 3)
        Sensor orientations azimuth, elevation, roll in degrees (eq. 3.2 convention).
    dropped : ndarray of bool, shape (N,)
        True for dropped samples (all sensor values zero); their positions and orientations are zeros as recorded.
    sampling_rate_hz : float
        Mean sampling rate from the time column (first to last valid sample; 120 Hz within 2 %).
    file_rows : ndarray of int, shape (N,), optional
        0-based data row of the file of every sample (its line is ``row + 2``), -1 for a sample the time stamps skip
        (a gap, inserted as a dropped sample); None: sample k is row k.
    """

    path: Path
    time: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    dropped: np.ndarray
    sampling_rate_hz: float
    file_rows: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.time.shape[0])


_UNIT_HINT = re.compile(r"(?i)[\s_\[\(]*(mm|m|cm|in|inch|inches|deg|degrees|rad|radians|ms|s|sec)[\]\)]?$")


def _unit_problem(columns: list[str]) -> str | None:
    """Describe a header whose column names carry other units than the format's (or None)."""
    for expected in RECORDING_COLUMNS:
        if expected in columns:
            continue
        base = expected[:-2] if expected == "time_s" else expected
        for col in columns:
            stripped = _UNIT_HINT.sub("", col.strip())
            if stripped.lower() == base.lower() and col != expected:
                unit = (
                    "s" if expected == "time_s" else ("deg" if expected.split("_")[1] in _ORIENTATION_ANGLES else "cm")
                )
                return f"column {col!r} has the wrong unit or name: expected {expected!r} in {unit}"
    return None


def _trailing_separator(path: Path, text: str) -> bool:
    """Whether every data line ends with a comma the header does not have (read as an empty last field).

    Read as it is, such a file would shift every column by one (pandas takes the first column for the index);
    every data line with one value more than the header names, not all of them empty, is a RecordingError.
    """
    lines = [line.rstrip("\r") for line in text.split("\n")]
    header, data = lines[0], [line for line in lines[1:] if line.strip()]
    n_header = header.count(",") + 1
    if not data or any(line.count(",") + 1 != n_header + 1 for line in data):
        return False
    full = next((i for i, line in enumerate(lines[1:]) if line.strip() and not line.rstrip().endswith(",")), None)
    if full is not None:
        raise RecordingError(f"{path}: every data line has {n_header + 1} values but the header names {n_header} "
                             f"columns (line {full + 2} ends with {lines[full + 1].rsplit(',', 1)[-1]!r}): a column "
                             "without a name, or a decimal comma?")
    return True


def _read_raw(path: Path) -> pd.DataFrame:
    suffix = path.suffix.lower()
    if suffix not in RECORDING_EXTENSIONS:
        raise RecordingError(f"{path}: unsupported extension {path.suffix!r} (expected .csv or .xlsx)")
    if not path.is_file():
        raise RecordingError(f"{path}: file does not exist")
    if path.stat().st_size == 0:
        raise RecordingError(f"{path}: file is empty")
    try:
        if suffix == ".csv":
            text = decode_text(path, path.read_bytes())
            problem = separator_problem(text.split("\n", 1)[0])
            if problem is not None:
                raise RecordingError(f"{path}: {problem}")
            trailing = _trailing_separator(path, text)
            return pd.read_csv(io.StringIO(text), skipinitialspace=True, index_col=False if trailing else None)
        return pd.read_excel(path, engine="openpyxl")
    except TableError as err:
        raise RecordingError(str(err)) from None
    except RecordingError:
        raise
    except pd.errors.EmptyDataError:
        raise RecordingError(f"{path}: file is empty") from None
    except pd.errors.ParserError as err:
        raise RecordingError(f"{path}: cannot be parsed as CSV ({err})") from None
    except Exception as err:  # openpyxl raises various types for broken workbooks
        raise RecordingError(f"{path}: cannot be read ({type(err).__name__}: {err})") from None


def _numeric_values(path: Path, table: pd.DataFrame) -> np.ndarray:
    """The table as floats, or a RecordingError naming the first missing or non-numeric cell."""
    original = table
    text_columns = [c for c in table.columns if not pd.api.types.is_numeric_dtype(table[c])]
    if text_columns:  # only a column holding some text needs converting cell by cell
        table = table.copy()
        table[text_columns] = table[text_columns].apply(pd.to_numeric, errors="coerce")
    values = table.to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if not bad.any():
        return values
    row, col = np.argwhere(bad)[0]
    cell = original.iat[row, col]
    line = row + 2  # 1-based line number in the file, after the header line
    n_bad_rows = int(bad.any(axis=1).sum())
    if pd.isna(cell) or str(cell).strip() == "":
        problem = f"missing value in column {RECORDING_COLUMNS[col]!r} at line {line}"
        if row == len(table) - 1:
            problem += " (file truncated?)"
    else:
        problem = f"non-numeric value {str(cell)!r} in column {RECORDING_COLUMNS[col]!r} at line {line}"
    if n_bad_rows > 1:
        problem += f"; {n_bad_rows} rows affected"
    raise RecordingError(f"{path}: {problem}")


def load_recording(path: str | os.PathLike) -> Recording:
    """Read a G4 recording file (.csv or .xlsx) and check it.

    Parameters
    ----------
    path : path-like
        The file; its header must hold the columns :data:`RECORDING_COLUMNS` (extra columns are ignored).

    Returns
    -------
    Recording

    Raises
    ------
    RecordingError
        Naming the file and the problem: unsupported extension, empty file, header without data, missing columns,
        a column in other units (e.g. ``time_ms``, ``M1_x_mm``), a non-numeric or missing value (with its line and
        column, e.g. a truncated last line), every data line with one value more than the header names (a trailing
        comma on every line is read correctly), all samples zero, non-increasing or irregular time stamps, or a
        sampling rate other than 120 Hz.

    Notes
    -----
    Samples the time stamps skip (a step of n whole sampling periods, n >= 2) are inserted as dropped samples, so
    the recording is on the uniform 120-Hz time base the filters and the segmentation assume, and they count
    towards the faulty fraction like the all-zero rows; :attr:`Recording.file_rows` maps every sample to its row
    of the file.
    """
    path = Path(path)
    raw = _read_raw(path)
    columns = [str(c).strip() for c in raw.columns]
    raw.columns = columns
    unit = _unit_problem(columns)
    if unit is not None:
        raise RecordingError(f"{path}: {unit}")
    missing = [c for c in RECORDING_COLUMNS if c not in columns]
    if missing:
        shown = ", ".join(missing[:6]) + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
        raise RecordingError(f"{path}: missing column(s) {shown}")
    if len(raw) == 0:
        raise RecordingError(f"{path}: header only, no samples")
    values = _numeric_values(path, raw[list(RECORDING_COLUMNS)])
    if len(values) < 2:
        raise RecordingError(f"{path}: only {len(values)} sample, cannot determine the sampling rate")
    sensors = values[:, 1:].reshape(-1, N_SENSORS, 6)
    dropped = np.all(sensors == 0.0, axis=(1, 2))
    if dropped.all():
        raise RecordingError(f"{path}: all {len(values)} samples are zero (no sensor data)")
    time, file_rows, rate = _uniform_time_base(path, values[:, 0].copy(), dropped)
    if file_rows is not None:  # samples the time stamps skip: inserted as dropped (all-zero) samples
        full = np.zeros((len(file_rows), N_SENSORS, 6))
        full[file_rows >= 0] = sensors
        sensors, dropped = full, np.all(full == 0.0, axis=(1, 2))
    return Recording(
        path=path,
        time=time,
        positions=np.ascontiguousarray(sensors[:, :, :3]),
        orientations=np.ascontiguousarray(sensors[:, :, 3:]),
        dropped=dropped,
        sampling_rate_hz=rate,
        file_rows=file_rows,
    )


def _uniform_time_base(path: Path, time: np.ndarray,
                       dropped: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The time of every sample on the 120-Hz base, the file row of every sample if the time stamps skip some, and
    the mean sampling rate.

    Dropped rows may carry the time 0 (restored from their neighbours). The median step between time stamps must be
    within 10 % of 1/120 s, and the mean rate (samples the time stamps skip counted) within 2 % of 120 Hz. A step of
    up to half a period more than its rows is sampling jitter (time stamps rounded to a few decimals); a longer one,
    within 0.3 periods of n whole periods, leaves samples out, which are inserted as dropped samples; a step shorter
    than half a period or between whole numbers of periods is a RecordingError naming its lines.
    """
    idx = np.flatnonzero(~dropped | (time != 0.0))
    if idx.size < 2:
        raise RecordingError(f"{path}: only {idx.size} sample with a time stamp, cannot determine the sampling rate")
    steps = np.diff(time[idx])
    if not np.all(steps > 0):
        line = idx[1:][steps <= 0][0] + 2
        raise RecordingError(f"{path}: time_s does not increase at line {line}")
    period, rows = 1.0 / SAMPLING_RATE_HZ, np.diff(idx)
    median = float(np.median(steps / rows))
    if abs(median - period) > _STEP_TOLERANCE * period:
        raise RecordingError(
            f"{path}: sampling rate {1.0 / median:.4g} Hz (median step {1000 * median:.4g} ms between samples), "
            f"expected {SAMPLING_RATE_HZ:g} Hz; is time_s in seconds?")
    x = steps / period
    periods = np.where(x <= rows + 0.5, rows, np.rint(x).astype(int))
    odd = (x < 0.5 * rows) | ((periods > rows) & (np.abs(x - periods) > _GAP_RESIDUAL))
    if odd.any():
        i = int(np.flatnonzero(odd)[0])
        raise RecordingError(
            f"{path}: irregular time stamps: {1000 * steps[i]:.4g} ms between lines {idx[i] + 2} and {idx[i + 1] + 2}"
            f" ({x[i]:.3g} sampling periods of {1000 * period:.4g} ms for {rows[i]} sample(s)): neither the "
            "sampling period nor a gap of whole samples")
    span = time[idx[-1]] - time[idx[0]]
    rate = float(periods.sum() / span)  # insensitive to time stamps rounded to a few decimals
    if abs(rate - SAMPLING_RATE_HZ) > _RATE_TOLERANCE * SAMPLING_RATE_HZ:
        raise RecordingError(
            f"{path}: sampling rate {rate:.4g} Hz ({periods.sum() + 1} samples in {span:.4g} s), expected "
            f"{SAMPLING_RATE_HZ:g} Hz; is time_s in seconds?")
    if not (periods > rows).any():
        if len(idx) < len(time):  # dropped rows written with time 0: restore their time stamps
            time = _restored_time(np.arange(len(time)), idx, time[idx], period)
        return time, None, rate
    inserted = np.zeros(len(time), dtype=int)  # samples the time stamps skip before each file row
    inserted[idx[1:]] = periods - rows
    position = np.arange(len(time)) + np.cumsum(inserted)  # each file row's sample on the full time base
    file_rows = np.full(int(position[-1]) + 1, -1)
    file_rows[position] = np.arange(len(time))
    return _restored_time(np.arange(len(file_rows)), position[idx], time[idx], period), file_rows, rate


def _restored_time(samples: np.ndarray, known: np.ndarray, stamps: np.ndarray, period: float) -> np.ndarray:
    """Time of every sample from the known stamps: interpolated between them, one period a sample before and after."""
    time = np.interp(samples, known, stamps)
    time[samples < known[0]] = stamps[0] - (known[0] - samples[samples < known[0]]) * period
    time[samples > known[-1]] = stamps[-1] + (samples[samples > known[-1]] - known[-1]) * period
    return time


def faulty_fraction(recording: Recording) -> float:
    """Fraction of dropped samples of a recording (all-zero rows, and samples the time stamps skip), in [0, 1].

    Files with more than 10 % faulty samples are considered damaged (thesis 3.3.2).
    """
    return float(np.mean(recording.dropped))


def inserted_samples(recording: Recording) -> int:
    """Number of samples the file's time stamps skip (inserted by :func:`load_recording` as dropped samples)."""
    return 0 if recording.file_rows is None else int(np.count_nonzero(recording.file_rows < 0))


_DIGEST_DECIMALS = 4
"""Decimals (cm, deg) of the values :func:`content_digest` hashes: finer than the G4 reports, coarser than the
digits a spreadsheet drops."""


def content_digest(recording: Recording) -> str:
    """SHA-256 (hex) of a recording's sensor values, the positions and orientations of every sample.

    The values are rounded to :data:`_DIGEST_DECIMALS` decimals first (1e-4 cm and deg), and the time column, the
    file's format and its name are left out, so the same samples saved twice, under two names, as ``.csv`` and as
    ``.xlsx`` (which keeps 15 to 16 significant digits) or with shifted time stamps, have the same digest; two
    recordings of different movements never do (the tracker's noise alone makes them differ by far more).
    """
    values = np.concatenate([recording.positions, recording.orientations], axis=2)
    rounded = np.ascontiguousarray(np.round(values, _DIGEST_DECIMALS) + 0.0, dtype="<f8")  # + 0.0: no -0.0
    return hashlib.sha256(rounded.tobytes()).hexdigest()
