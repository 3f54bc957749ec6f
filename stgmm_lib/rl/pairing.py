"""Paired runs: are the two algorithms' runs with the same run number independent?

In a table of trials to convergence (Table B4.1 or a regenerated one) run r of Dynamic_AS and run r of Static_AS
are separate learning procedures. If they were run independently, the difference ``Static_AS - Dynamic_AS`` of the
same run number would scatter like the difference of any two runs of the goal. :func:`paired_differences` lists
the differences; :func:`pairing_summary` describes them per goal (mean, SD, range, the correlation of the two
algorithms over the runs); :func:`pairing_test` counts the runs whose difference lies within ``±tolerance`` of a
given value and compares the count with what independent runs give: every pairing of a Static_AS run with a
Dynamic_AS run of *another* run number of the same goal (the expected count), and random re-pairings of the runs
within each goal (the permutation p-value).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["PairingTest", "paired_differences", "pairing_summary", "pairing_test"]


def paired_differences(trials: pd.DataFrame) -> pd.DataFrame:
    """Both algorithms' trials and their difference per goal and run number.

    Parameters
    ----------
    trials : pandas.DataFrame
        Columns ``learning_goal`` (or ``goal``), ``run``, ``algorithm`` (Dynamic_AS, Static_AS), ``trials``.

    Returns
    -------
    pandas.DataFrame
        Index (goal, run); columns ``Dynamic_AS``, ``Static_AS``, ``difference`` (Static_AS - Dynamic_AS).
    """
    frame = trials.rename(columns={"learning_goal": "goal"})
    missing = {"goal", "run", "algorithm", "trials"} - set(frame.columns)
    if missing:
        raise ValueError(f"trials lack the columns {sorted(missing)}")
    wide = frame.pivot_table(index=["goal", "run"], columns="algorithm", values="trials", aggfunc="first")
    if not {"Dynamic_AS", "Static_AS"} <= set(wide.columns):
        raise ValueError("trials need both algorithms, Dynamic_AS and Static_AS")
    wide = wide[["Dynamic_AS", "Static_AS"]].dropna()
    wide["difference"] = wide["Static_AS"] - wide["Dynamic_AS"]
    wide.columns.name = None
    return wide


def pairing_summary(trials: pd.DataFrame) -> pd.DataFrame:
    """Per goal: runs, SD of each algorithm, mean, SD, smallest and largest ``Static_AS - Dynamic_AS`` of the same
    run number, and the correlation of the two algorithms' trials over the runs (Pearson r).

    Parameters
    ----------
    trials : pandas.DataFrame
        As in :func:`paired_differences`.

    Returns
    -------
    pandas.DataFrame
        Index goal; columns ``runs``, ``sd Dynamic_AS``, ``sd Static_AS``, ``difference mean``, ``difference sd``,
        ``difference min``, ``difference max``, ``r``.
    """
    rows = {}
    for goal, sub in paired_differences(trials).groupby(level=0, sort=False):
        d = sub["difference"]
        both_vary = sub["Dynamic_AS"].std() > 0 and sub["Static_AS"].std() > 0
        rows[goal] = {"runs": len(sub), "sd Dynamic_AS": sub["Dynamic_AS"].std(), "sd Static_AS": sub["Static_AS"].std(),
                      "difference mean": d.mean(), "difference sd": d.std(), "difference min": d.min(),
                      "difference max": d.max(),
                      "r": float(np.corrcoef(sub["Dynamic_AS"], sub["Static_AS"])[0, 1]) if both_vary else np.nan}
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "goal"
    return table


@dataclass(frozen=True)
class PairingTest:
    """How many runs have ``Static_AS - Dynamic_AS`` within ``value ± tolerance``, observed and for independent runs.

    Attributes
    ----------
    goals : tuple of str
    value, tolerance : float
        Trials.
    runs : int
        Paired runs of those goals.
    observed : int
        Runs whose same-run-number difference is within the band.
    expected_independent : float
        Expected count if the run numbers were unrelated: the share of the band among the pairings of every
        Static_AS run with every Dynamic_AS run of another run number of the same goal, times ``runs``.
    p_value : float
        Share of random re-pairings (within each goal) giving at least ``observed``, counting the observed pairing
        (so never below ``1 / (n_permutations + 1)``).
    n_permutations : int
    """

    goals: tuple[str, ...]
    value: float
    tolerance: float
    runs: int
    observed: int
    expected_independent: float
    p_value: float
    n_permutations: int


def pairing_test(trials: pd.DataFrame, goals: Sequence[str], *, value: float, tolerance: float,
                 n_permutations: int = 10_000, seed: int = 0) -> PairingTest:
    """Count the runs of ``goals`` with ``|Static_AS - Dynamic_AS - value| <= tolerance`` and compare with
    independent runs (see :class:`PairingTest`).

    Parameters
    ----------
    trials : pandas.DataFrame
        As in :func:`paired_differences`.
    goals : sequence of str
        Goals pooled.
    value, tolerance : float
        Centre and half-width of the band, trials.
    n_permutations : int
        Random re-pairings for the p-value (>= 1).
    seed : int
        Seed of the re-pairings.

    Returns
    -------
    PairingTest
    """
    if int(n_permutations) < 1 or not tolerance >= 0:
        raise ValueError(f"n_permutations must be >= 1 and tolerance >= 0, got {n_permutations} and {tolerance}")
    wide = paired_differences(trials)
    unknown = [g for g in goals if g not in wide.index.get_level_values(0)]
    if unknown or not goals:
        raise ValueError(f"goals {unknown or list(goals)} are not in the trials")
    blocks = [wide.loc[g] for g in goals]
    observed = sum(int((np.abs(b["difference"] - value) <= tolerance).sum()) for b in blocks)
    runs = sum(len(b) for b in blocks)
    shares = []
    for b in blocks:
        s, d = b["Static_AS"].to_numpy(), b["Dynamic_AS"].to_numpy()
        inside = np.abs(s[:, None] - d[None, :] - value) <= tolerance
        off_diagonal = ~np.eye(len(s), dtype=bool)
        shares.append(inside[off_diagonal].mean() * len(s) if len(s) > 1 else 0.0)
    rng = np.random.default_rng(seed)
    at_least = 0
    for _ in range(int(n_permutations)):
        count = 0
        for b in blocks:
            s, d = b["Static_AS"].to_numpy(), b["Dynamic_AS"].to_numpy()
            count += int((np.abs(rng.permutation(s) - d - value) <= tolerance).sum())
        at_least += count >= observed
    return PairingTest(tuple(goals), float(value), float(tolerance), runs, observed, float(sum(shares)),
                       (at_least + 1) / (int(n_permutations) + 1), int(n_permutations))
