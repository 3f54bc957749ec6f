"""Reading and validating long-format tables of reinforcement-learning trial counts.

The table layout is the one of thesis Table B4.1 in long format: one row per
learning run, with columns ``learning_goal`` (str), ``run`` (int, run number
within goal and algorithm), ``algorithm`` (str) and ``trials`` (number of
algorithm iterations until convergence).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["TRIALS_COLUMNS", "validate_trials_table", "read_trials_table"]

TRIALS_COLUMNS = ("learning_goal", "run", "algorithm", "trials")


def validate_trials_table(data: pd.DataFrame, *, source: str = "table") -> pd.DataFrame:
    """Check and normalise a long table of trials to convergence.

    Parameters
    ----------
    data : pandas.DataFrame
        Table with at least the columns ``learning_goal, run, algorithm, trials``.
    source : str, optional
        Name of the table's origin (e.g. a file path), used in error messages.

    Returns
    -------
    pandas.DataFrame
        Copy with exactly the four columns, ``learning_goal`` and ``algorithm`` as
        str, ``run`` as int and ``trials`` as float (iterations).

    Raises
    ------
    ValueError
        If a column is missing, a value is missing or non-numeric, a trial count is
        negative, fewer than two goals or algorithms are present, or a
        (goal, algorithm, run) combination occurs twice.
    """
    missing = [c for c in TRIALS_COLUMNS if c not in data.columns]
    if missing:
        raise ValueError(f"{source}: missing column(s) {missing}; expected {list(TRIALS_COLUMNS)}")
    out = data.loc[:, list(TRIALS_COLUMNS)].copy()
    if out.isna().any().any():
        bad = out.columns[out.isna().any()].tolist()
        raise ValueError(f"{source}: missing values in column(s) {bad}")
    for col in ("run", "trials"):
        numeric = pd.to_numeric(out[col], errors="coerce")
        if numeric.isna().any():
            first = out.loc[numeric.isna(), col].iloc[0]
            raise ValueError(f"{source}: column {col!r} has a non-numeric value {first!r}")
        out[col] = numeric
    if (out["trials"] < 0).any():
        raise ValueError(f"{source}: column 'trials' has negative values")
    if not np.all(np.isclose(out["run"], np.round(out["run"]))):
        raise ValueError(f"{source}: column 'run' must hold whole run numbers")
    out["run"] = out["run"].round().astype(int)
    out["trials"] = out["trials"].astype(float)
    out["learning_goal"] = out["learning_goal"].astype(str)
    out["algorithm"] = out["algorithm"].astype(str)
    for col in ("learning_goal", "algorithm"):
        if out[col].nunique() < 2:
            raise ValueError(f"{source}: column {col!r} needs at least two levels, found {out[col].unique().tolist()}")
    duplicated = out.duplicated(["learning_goal", "algorithm", "run"])
    if duplicated.any():
        row = out.loc[duplicated].iloc[0]
        raise ValueError(
            f"{source}: run {row['run']} of goal {row['learning_goal']!r} with algorithm "
            f"{row['algorithm']!r} occurs more than once"
        )
    return out.reset_index(drop=True)


def read_trials_table(path: str | Path) -> pd.DataFrame:
    """Read a CSV file of trials to convergence in long format.

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file with columns ``learning_goal, run, algorithm, trials``.

    Returns
    -------
    pandas.DataFrame
        The validated table (see :func:`validate_trials_table`).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the file cannot be parsed or fails validation; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: trials table not found")
    try:
        data = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot be read as CSV ({exc})") from exc
    return validate_trials_table(data, source=str(path))
