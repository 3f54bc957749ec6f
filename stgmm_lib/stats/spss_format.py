"""Number formatting as printed in SPSS output tables.

SPSS prints a statistic in a cell of fixed width: the number of decimals is the
column's usual number (at most ``max_decimals``) reduced so that integer digits
plus decimals do not exceed ``max_digits`` (10 in SPSS 22 pivot tables, one less in
a cell carrying a footnote marker such as ``912458669 ^a``). Large sums of squares
therefore appear with 2, 1 or 0 decimals while small ones keep 3.
"""

from __future__ import annotations

import math
from decimal import ROUND_HALF_UP, Decimal

import pandas as pd

__all__ = ["SPSS_MAX_DIGITS", "spss_decimals", "round_half_up", "format_number", "format_table"]

SPSS_MAX_DIGITS = 10


def spss_decimals(value: float, *, max_decimals: int = 3, max_digits: int = SPSS_MAX_DIGITS) -> int:
    """Number of decimals SPSS prints for ``value`` in a width-limited cell.

    Parameters
    ----------
    value : float
        The number to print.
    max_decimals : int, optional
        Decimals of the column when the number is small (3 for sums of squares,
        mean squares and F in "Tests of Between-Subjects Effects").
    max_digits : int, optional
        Maximum count of integer plus decimal digits in the cell.

    Returns
    -------
    int
        Decimals in ``[0, max_decimals]``.
    """
    if not math.isfinite(value):
        return max_decimals
    integer_digits = len(str(int(abs(round(value))))) if abs(value) >= 1 else 0
    return max(0, min(max_decimals, max_digits - integer_digits))


def round_half_up(value: float, decimals: int) -> float:
    """Round ``value`` to ``decimals`` places, halves away from zero (as SPSS prints)."""
    if not math.isfinite(value):
        return value
    quantum = Decimal(1).scaleb(-decimals)
    return float(Decimal(repr(float(value))).quantize(quantum, rounding=ROUND_HALF_UP))


def format_number(value: float, decimals: int) -> str:
    """Format ``value`` with ``decimals`` places, halves rounded away from zero; NaN gives ""."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    rounded = round_half_up(float(value), decimals)
    text = f"{rounded:.{decimals}f}"
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0 else text


def format_table(
    table: pd.DataFrame,
    decimals: dict[str, int],
    *,
    width_limited: tuple[str, ...] = (),
    footnoted: dict[tuple[str, str], int] | None = None,
) -> pd.DataFrame:
    """Format a numeric table as strings at SPSS's printed precision.

    Parameters
    ----------
    table : pandas.DataFrame
        Numeric table; NaN cells become empty strings.
    decimals : dict of str to int
        Decimals per column (columns not listed are copied unchanged, as str).
    width_limited : tuple of str, optional
        Columns whose decimals shrink with the number of integer digits
        (see :func:`spss_decimals`), e.g. sums of squares and mean squares.
    footnoted : dict of (row, column) to int, optional
        Cells that carry a footnote marker, mapped to their reduced digit budget.

    Returns
    -------
    pandas.DataFrame
        Same index and columns, str values.
    """
    footnoted = footnoted or {}
    out = pd.DataFrame(index=table.index, columns=table.columns, dtype=object)
    for col in table.columns:
        for row in table.index:
            value = table.at[row, col]
            if col not in decimals:
                out.at[row, col] = "" if pd.isna(value) else str(value)
                continue
            if pd.isna(value):
                out.at[row, col] = ""
                continue
            d = decimals[col]
            if col in width_limited:
                budget = footnoted.get((row, col), SPSS_MAX_DIGITS)
                d = spss_decimals(float(value), max_decimals=d, max_digits=budget)
            out.at[row, col] = format_number(float(value), d)
    return out
