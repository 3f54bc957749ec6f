"""Exact (rational) sums of squares of the two-way factorial model.

Trial counts and other data typed as decimals are rational numbers, and so is every sum of squares, mean square and
F ratio of a linear model fitted to them. Computing those in floating point leaves their last bits to the order of
the operations: a mean square that is exactly halfway between two printed values (Table B5.2's
``190486237.3 / 4 = 47621559.325``) then prints one way or the other depending on the library versions. Here the
type III sums of squares are computed in exact rational arithmetic (:class:`fractions.Fraction`), so the printed
digits follow from the data alone.

Each value is read as the shortest decimal that reproduces its float (``Fraction(repr(x))``: ``0.1`` is 1/10, as
typed), the design is coded sum-to-zero, and

.. math::

    SS_T = \\hat\\beta_T^\\top \\left[(X^\\top X)^{-1}_{TT}\\right]^{-1} \\hat\\beta_T,
    \\qquad \\hat\\beta = (X^\\top X)^{-1} X^\\top y,

which is SPSS's type III sum of squares for balanced and unbalanced designs alike.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence

import numpy as np

__all__ = ["exact_value", "exact_type3"]

Matrix = list[list[Fraction]]


def exact_value(x: float) -> Fraction:
    """The decimal a float was typed as, as a fraction (``0.1`` -> 1/10)."""
    return Fraction(repr(float(x)))


def _inverse(a: Matrix) -> Matrix:
    """Inverse of a square non-singular rational matrix by Gauss-Jordan elimination."""
    n = len(a)
    work = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        pivot = next((r for r in range(col, n) if work[r][col] != 0), None)
        if pivot is None:
            raise ValueError("the sum-to-zero design is singular (an empty cell)")
        work[col], work[pivot] = work[pivot], work[col]
        lead = work[col][col]
        work[col] = [v / lead for v in work[col]]
        for r in range(n):
            if r != col and work[r][col] != 0:
                factor = work[r][col]
                work[r] = [v - factor * p for v, p in zip(work[r], work[col], strict=True)]
    return [row[n:] for row in work]


def _sum_coded(levels: np.ndarray, order: Sequence[str]) -> list[list[int]]:
    """Deviation (sum-to-zero) columns of a factor: +1 at a level, -1 at the last level, 0 elsewhere."""
    last = order[-1]
    return [[int(value == level) - int(value == last) for level in order[:-1]] for value in levels]


def exact_type3(y: Sequence[float], factor_a: Sequence[str], factor_b: Sequence[str]) -> dict[str, Fraction]:
    """Exact sums of squares of the full factorial two-way model.

    Parameters
    ----------
    y : sequence of float, shape (n,)
        Response (each value read as the decimal it was typed as, see :func:`exact_value`).
    factor_a, factor_b : sequence of str, shape (n,)
        Levels of the two factors; every cell of the design needs an observation.

    Returns
    -------
    dict of str to Fraction
        ``"Intercept"``, ``"A"``, ``"B"``, ``"A * B"`` (type III), ``"Error"``, ``"Corrected Model"``, ``"Total"``
        (uncorrected) and ``"Corrected Total"``, in squared response units.
    """
    values = [exact_value(v) for v in y]
    a, b = np.asarray(factor_a, dtype=object), np.asarray(factor_b, dtype=object)
    coded_a, coded_b = _sum_coded(a, sorted(set(a))), _sum_coded(b, sorted(set(b)))
    rows = [[1, *ca, *cb, *(i * j for i in ca for j in cb)] for ca, cb in zip(coded_a, coded_b, strict=True)]
    n_a, n_b = len(coded_a[0]), len(coded_b[0])
    terms = {"Intercept": [0], "A": list(range(1, 1 + n_a)), "B": list(range(1 + n_a, 1 + n_a + n_b)),
             "A * B": list(range(1 + n_a + n_b, len(rows[0])))}
    p = len(rows[0])
    xtx = [[Fraction(sum(r[i] * r[j] for r in rows)) for j in range(p)] for i in range(p)]
    xty = [sum((r[i] * v for r, v in zip(rows, values, strict=True)), Fraction(0)) for i in range(p)]
    inv = _inverse(xtx)
    beta = [sum((inv[i][j] * xty[j] for j in range(p)), Fraction(0)) for i in range(p)]
    out: dict[str, Fraction] = {}
    for name, idx in terms.items():
        block = _inverse([[inv[i][j] for j in idx] for i in idx])
        bt = [beta[i] for i in idx]
        out[name] = sum((bt[i] * block[i][j] * bt[j] for i in range(len(idx)) for j in range(len(idx))), Fraction(0))
    fitted = [sum((r[i] * beta[i] for i in range(p)), Fraction(0)) for r in rows]
    out["Error"] = sum(((v - f) ** 2 for v, f in zip(values, fitted, strict=True)), Fraction(0))
    mean = sum(values, Fraction(0)) / len(values)
    out["Corrected Total"] = sum(((v - mean) ** 2 for v in values), Fraction(0))
    out["Corrected Model"] = out["Corrected Total"] - out["Error"]
    out["Total"] = sum((v * v for v in values), Fraction(0))
    return out
