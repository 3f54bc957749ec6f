"""Values and raw tables published in the thesis, shipped with the kit in ``thesis/data/``."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from stgmm_lib.rl import read_trials_table

__all__ = ["load_reference", "load_thesis_rl_trials", "load_thesis_b9"]

_DATA = resources.files("stgmm_lib.thesis") / "data"


def load_reference(path: str | Path | None = None) -> pd.DataFrame:
    """Read the published thesis values.

    Parameters
    ----------
    path : path-like, optional
        A reference file; by default the kit's ``thesis/data/thesis_values.csv``.

    Returns
    -------
    pandas.DataFrame
        Columns ``table_id, row, column, value, decimals`` with ``row``, ``column`` and ``value`` as strings.
    """
    if path is None:
        path = _DATA / "thesis_values.csv"
    table = pd.read_csv(path, dtype={"table_id": str, "row": str, "column": str, "value": str}, keep_default_na=False)
    missing = {"table_id", "row", "column", "value", "decimals"} - set(table.columns)
    if missing:
        raise ValueError(f"reference file {path}: missing columns {sorted(missing)}")
    duplicated = table.duplicated(["table_id", "row", "column"], keep=False)
    if duplicated.any():
        first = table[duplicated].iloc[0]
        raise ValueError(
            f"reference file {path}: cell ({first.table_id}, {first.row}, {first.column}) is given more than once"
        )
    table["decimals"] = pd.to_numeric(table["decimals"], errors="coerce")
    return table


def load_thesis_rl_trials() -> pd.DataFrame:
    """Load thesis Table B4.1: robot reinforcement-learning trials to convergence.

    Returns
    -------
    pandas.DataFrame
        100 rows (5 learning goals x 2 algorithms x 10 runs) with columns
        ``learning_goal`` (A2, B1, B2, C1, C2), ``run`` (1-10), ``algorithm``
        (Dynamic_AS, Static_AS) and ``trials`` (iterations until convergence, float).
    """
    with resources.as_file(_DATA / "table_B4_1_rl_trials.csv") as path:
        return read_trials_table(path)


def load_thesis_b9() -> dict[str, np.ndarray]:
    """Load the inputs printed in thesis Appendix B9 (PCA of the six demonstrations, SPSS output).

    Returns
    -------
    dict
        ``initial_eigenvalues`` (6,), deg^2 (Table B9.1, "Initial Eigenvalues | Total");
        ``extraction_eigenvalues`` (3,) ("Extraction Sums of Squared Loadings | Total", printed with more digits);
        ``raw_loadings`` (6, 3), deg, and ``rescaled_loadings`` (6, 3) (Table B9.2, rows J1-J6 = SPSS's X1-X6).
    """
    with resources.as_file(_DATA / "thesis_b9.csv") as path:
        table = pd.read_csv(path, dtype={"joint": str})

    def vector(quantity: str) -> np.ndarray:
        rows = table[table["quantity"] == quantity].sort_values("component")
        return rows["value"].to_numpy(dtype=float)

    def matrix(quantity: str) -> np.ndarray:
        rows = table[table["quantity"] == quantity]
        return rows.pivot(index="joint", columns="component", values="value").sort_index().to_numpy(dtype=float)

    return {
        "initial_eigenvalues": vector("initial_eigenvalue"),
        "extraction_eigenvalues": vector("extraction_eigenvalue"),
        "raw_loadings": matrix("raw_loading"),
        "rescaled_loadings": matrix("rescaled_loading"),
    }
