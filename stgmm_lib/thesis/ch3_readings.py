"""Chapter 3's readings against the thesis: ``table_ch3_readings``.

One row per reading (:mod:`stgmm_lib.stroke.readings`), from :func:`stgmm_lib.stroke.evaluate_reading` on one
cohort: the 24 KLD cells of Table 1 (2 groups x 3 joints x 4 targets) as kit / thesis, the median fold error
``2 ** median |log2(kit / thesis)|`` and the cells within a factor of 2 (over all 24, and apart for the control
cells, which a synthetic cohort may be calibrated to, and the stroke cells, which it is not), the mean K per group
and joint, and the findings of 3.7 shown.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np
import pandas as pd

from stgmm_lib.stroke.analysis import KLD_JOINTS, TARGET_NAMES, TARGETS
from stgmm_lib.stroke.reading_comparison import ReadingOutcome

from .reference import load_reference

__all__ = ["thesis_kld_cells", "kld_fold_errors", "readings_table", "findings_not_shown"]

GROUPS = ("stroke", "control")


def thesis_kld_cells() -> pd.Series:
    """The 24 KLD means of Table 1 (nats), indexed ``(group, joint, target)``."""
    printed = load_reference()
    printed = printed[(printed["table_id"] == "table_1") & printed["row"].str.contains(" KLD")
                      & printed["column"].str.endswith(" mean")]
    names = {v: k for k, v in TARGET_NAMES.items()}
    index = pd.MultiIndex.from_arrays([printed["row"].str.split(" ").str[0].str.lower(),
                                       printed["row"].str.split(" ").str[2],
                                       printed["column"].str.removesuffix(" mean").map(names)],
                                      names=["group", "joint", "target"])
    return pd.Series(pd.to_numeric(printed["value"]).to_numpy(float), index=index, name="thesis").sort_index()


def kld_fold_errors(kld_means: pd.Series) -> pd.DataFrame:
    """Kit against thesis per KLD cell: ``kit``, ``thesis``, ``ratio`` (kit / thesis) and ``fold`` (|log2 ratio|)."""
    thesis = thesis_kld_cells()
    kit = kld_means.reindex(thesis.index)
    ratio = kit / thesis
    return pd.DataFrame({"kit": kit, "thesis": thesis, "ratio": ratio, "fold": np.abs(np.log2(ratio))})


def _summary(outcome: ReadingOutcome, default: str) -> dict:
    cells = kld_fold_errors(outcome.kld_means)
    row = {"reading": outcome.reading.name, "default": outcome.reading.name == default,
           "label": outcome.reading.label(),
           "median fold error": float(2.0 ** cells["fold"].median()),
           "cells within x2 (of 24)": int((cells["fold"] <= 1.0).sum()),
           "stroke cells within x2 (of 12, held out)": int((cells.xs("stroke")["fold"] <= 1.0).sum()),
           "control cells within x2 (of 12)": int((cells.xs("control")["fold"] <= 1.0).sum()),
           "findings shown (of 31)": outcome.n_shown}
    for group in GROUPS:
        for joint in KLD_JOINTS:
            row[f"mean K {group} {joint}"] = float(outcome.mean_k.get((group, joint), np.nan))
    for (group, joint, target), ratio in cells["ratio"].items():
        row[f"{group} {joint} {target} kit/thesis"] = float(ratio)
    return row


def readings_table(outcomes: Iterable[ReadingOutcome], *, default: str) -> pd.DataFrame:
    """``table_ch3_readings``: one row per reading (index: its name), in the order given.

    Parameters
    ----------
    outcomes : iterable of ReadingOutcome
        One per reading, all on the same cohort.
    default : str
        Name of the default reading (column ``default``).
    """
    rows = [_summary(outcome, default) for outcome in outcomes]
    table = pd.DataFrame(rows).set_index("reading")
    ordered = [f"{g} {j} {t} kit/thesis" for g in GROUPS for j in KLD_JOINTS for t in TARGETS]
    return table[[c for c in table.columns if c not in ordered] + [c for c in ordered if c in table.columns]]


def _uses_kld(key: str, claim: str) -> bool:
    return "KLD" in claim or key.startswith(("kld_", "mas_", "fma_", "ordinal"))


def findings_not_shown(found: pd.DataFrame, outcomes: Iterable[ReadingOutcome],
                       survival: pd.DataFrame | None = None) -> pd.DataFrame:
    """Each finding of 3.7 the data do not show, with what the run measured about its cause.

    Parameters
    ----------
    found : pandas.DataFrame
        The findings of the run (:func:`stgmm_lib.stroke.findings`: ``thesis, regenerated, shown``).
    outcomes : iterable of ReadingOutcome
        The same cohort under other readings (:func:`stgmm_lib.stroke.evaluate_reading`).
    survival : pandas.DataFrame, optional
        :meth:`stgmm_lib.stroke.Sensitivity.survival` of the run (``changes under``: the analysis choices that turn a
        verdict).

    Returns
    -------
    pandas.DataFrame
        Index: finding key; ``thesis``, ``regenerated`` (the run's numbers), ``measure`` (``kinematics``: final
        angles, time or trunk, which no reading changes; ``KLD``), ``shown under readings``, ``shown under analysis
        choices`` and ``cause``: the reading where another reading shows it, the analysis choice where one does, else
        the cohort (its kinematics or its KLD), with the run's numbers.
    """
    outcomes = list(outcomes)
    rows = {}
    for key, row in found.iterrows():
        if row["shown"] is True or row["shown"] == True:  # noqa: E712 (numpy bools)
            continue
        readings = [o.reading.name for o in outcomes if key in o.findings.index and o.findings.at[key, "shown"] == True]  # noqa: E712
        choices = ""
        if survival is not None and key in survival.index:
            choices = str(survival.at[key, "changes under"])
        measure = "KLD" if _uses_kld(key, str(row["thesis"])) else "kinematics"
        if readings:
            cause = f"the reading: shown under {', '.join(readings)}"
        elif choices and "yes" in choices:
            cause = f"the analysis choice: {choices}"
        elif row["shown"] is None:
            cause = f"not estimable on these data: {row['regenerated']}"
        else:
            cause = f"the cohort's {'KLD' if measure == 'KLD' else 'kinematics'}: {row['regenerated']}"
        rows[key] = {"thesis": row["thesis"], "regenerated": row["regenerated"], "measure": measure,
                     "shown under readings": ", ".join(readings), "shown under analysis choices": choices,
                     "cause": cause}
    return pd.DataFrame.from_dict(rows, orient="index",
                                  columns=["thesis", "regenerated", "measure", "shown under readings",
                                           "shown under analysis choices", "cause"])
