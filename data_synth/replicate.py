"""Larger synthetic cohorts: Table A1.1 replicated with new subjects drawn from its distributions.

A cohort of ``replicate`` N holds the 29 subjects of Table A1.1 followed by (N - 1) x 16 new subjects with stroke
(``S17``, ``S18``, ...) and (N - 1) x 13 new controls (``C14``, ...), so that the groups keep the thesis's sizes in
proportion. Each new subject's attributes are drawn within its group from Table A1.1:

* age: normal with the group's mean and SD (ddof 1), rounded to whole years and kept within the group's range;
* gender and country: the group's relative frequencies;
* stroke only: affected side and Biceps MAS grade with the group's relative frequencies, FMA (arm, of 56) normal
  with the group's mean and SD, rounded and kept within the group's range.

The draws of one seed are made in one stream (``default_rng([seed, 6])``), subject after subject, so that the first
new subjects of a cohort of N are the same in every larger cohort. The random streams of a subject's movement are
keyed by its position in the table (:func:`subject_stream`); the new subjects' keys never meet the thesis subjects'.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["N_THESIS_SUBJECTS", "replicate_subjects", "subject_stream"]

N_THESIS_SUBJECTS = 29
"""Subjects of Table A1.1 (16 with stroke, 13 controls)."""

_PREFIX = {"stroke": "S", "control": "C"}


def subject_stream(seed: int, base: int, number: int) -> list[int]:
    """Entropy of the random stream ``base`` of the subject at 0-based position ``number``.

    The thesis subjects keep the kit's keys ``[seed, base + number]`` (bases 100 apart); the positions beyond
    Table A1.1 get ``[seed, base, number]``, which no other stream uses whatever the cohort's size.
    """
    if number < N_THESIS_SUBJECTS:
        return [int(seed), int(base) + int(number)]
    return [int(seed), int(base), int(number)]


def _bounded_normal(rng: np.random.Generator, values: pd.Series) -> int:
    values = values.astype(float)
    draw = rng.normal(values.mean(), values.std(ddof=1))
    return int(np.clip(np.rint(draw), values.min(), values.max()))


def _frequency_draw(rng: np.random.Generator, values: pd.Series) -> str:
    share = values.value_counts(normalize=True).sort_index()
    return str(rng.choice(share.index.to_numpy(), p=share.to_numpy()))


def _new_subject(rng: np.random.Generator, group: pd.DataFrame, subject_id: str) -> dict:
    """One subject drawn from its group's rows of Table A1.1."""
    stroke = group["group"].iloc[0] == "stroke"
    return {
        "subject_id": subject_id,
        "group": group["group"].iloc[0],
        "age_years": _bounded_normal(rng, group["age_years"]),
        "country": _frequency_draw(rng, group["country"]),
        "gender": _frequency_draw(rng, group["gender"]),
        "affected_side": _frequency_draw(rng, group["affected_side"]) if stroke else np.nan,
        "fma_arm56": _bounded_normal(rng, group["fma_arm56"]) if stroke else np.nan,
        "mas_biceps": _frequency_draw(rng, group["mas_biceps"]) if stroke else np.nan,
    }


def replicate_subjects(table: pd.DataFrame, replicate: int, seed: int) -> pd.DataFrame:
    """Table A1.1 followed by the new subjects of a cohort ``replicate`` times its size.

    Parameters
    ----------
    table : pandas.DataFrame
        Table A1.1 (:func:`data_synth.cohort.load_subject_table`).
    replicate : int
        Cohort size as a multiple of Table A1.1 (1: the table itself).
    seed : int
        Seed of the new subjects' attributes.

    Returns
    -------
    pandas.DataFrame
        Same columns; the thesis subjects first, then for each further copy its subjects with stroke and its
        controls, numbered on from the thesis's.

    Raises
    ------
    ValueError
        For ``replicate`` < 1.
    """
    if int(replicate) != replicate or replicate < 1:
        raise ValueError(f"replicate must be a whole number >= 1 (the cohort as a multiple of Table A1.1), "
                         f"got {replicate!r}")
    if replicate == 1:
        return table.copy()
    rng = np.random.default_rng([int(seed), 6])
    groups = {name: table[table["group"] == name] for name in ("stroke", "control")}
    rows = []
    for copy in range(1, int(replicate)):
        for name, group in groups.items():
            for i in range(len(group)):
                rows.append(_new_subject(rng, group, f"{_PREFIX[name]}{copy * len(group) + i + 1:02d}"))
    return pd.concat([table, pd.DataFrame(rows, columns=table.columns)], ignore_index=True)
