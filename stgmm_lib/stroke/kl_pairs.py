"""Symmetric KL divergences between subjects' models, one joint and target at a time: vectorised, cached per model,
computed in parallel (thesis 3.5).

In a cell (joint x target) every subject's model is compared with every control's model, a control not with itself.
With the variational approximation (the thesis's choice) a block of subjects is compared with a block of controls in
one call of :func:`stgmm_lib.divergence.symmetric_kl_matrix`, which gives the pairwise function's numbers bit for bit;
the other methods go pair by pair through :func:`stgmm_lib.divergence.symmetric_kl`.

Cache
-----
One entry per subject model and method, ``klrow_<key>.json`` in the model cache folder, where the key hashes the
model's own cache key (its data and fit settings), the method and its options. It holds the divergences to the
models it has been compared with, by *their* cache keys: ``{"pairs": {other_key: nats}}``. A rerun reads the rows
and computes nothing; a model whose data changed has a new key, hence a new row, and every other row gains only
the new model's column: unchanged pairs are never recomputed. The tasks (up to :data:`ROWS_PER_TASK` rows of one
cell) read and write their rows where they run, atomically (:func:`stgmm_lib.cache.atomic_write`).
"""

from __future__ import annotations

import functools

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from stgmm_lib.cache import content_key, folder_visible, read_entry, source_digest, write_entry
from stgmm_lib.divergence import MixtureStack, symmetric_kl, symmetric_kl_matrix
from stgmm_lib.mixture import GMM
from stgmm_lib.notebook import progress_bar

__all__ = ["CellModels", "ROWS_PER_TASK", "pair_matrices"]

ROWS_PER_TASK = 32
"""Subjects per parallel task of one cell (a 10x cohort's cell of 290 subjects makes 10 tasks)."""



@functools.cache
def _code_digest() -> str:
    """The source of the code that computes a row: an input of every row's key (a changed formula is a new key)."""
    return source_digest("stgmm_lib.divergence", "stgmm_lib.stroke.kl_pairs")


@dataclass(frozen=True)
class CellModels:
    """The models of one joint and target.

    Attributes
    ----------
    joint, target : str
    subjects : tuple of str
        Rows of the divergence matrix (every subject with a model).
    controls : tuple of str
        Its columns (the reference group).
    gmms : dict
        ``subject -> GMM`` for every row and column.
    keys : dict
        ``subject -> model cache key``; subjects without a key are not cached.
    """

    joint: str
    target: str
    subjects: tuple[str, ...]
    controls: tuple[str, ...]
    gmms: dict[str, GMM]
    keys: dict[str, str]


def _row_path(cache_dir: Path | None, key: str | None, method: str, options: dict) -> Path | None:
    if cache_dir is None or key is None:
        return None
    return cache_dir / f"klrow_{content_key({'model': key, 'method': method, 'options': options, 'code': _code_digest()})}.json"


def _block_values(rows: list[GMM], cols: list[GMM], method: str, options: dict) -> np.ndarray:
    """Symmetric KL of every row model against every column model, shape (len(rows), len(cols))."""
    if method == "variational" and not options:
        return symmetric_kl_matrix(MixtureStack(rows), MixtureStack(cols))
    return np.array([[symmetric_kl(p, q, method=method, **options) for q in cols] for p in rows]).reshape(
        len(rows), len(cols))


def _pair_task(rows: list[GMM], cols: list[GMM], wanted: list[list[int]], paths: list[Path | None],
               col_keys: list[str], method: str, options: dict) -> tuple[list[dict[int, float]], list[bool]]:
    """Compute a block of pairs and merge the wanted ones into the rows' cache entries where the task runs.

    Returns, per row, ``{column index: nats}`` of the wanted pairs, and whether its entry was written here.
    """
    values = _block_values(rows, cols, method, options)
    out, written = [], []
    for i, (want, path) in enumerate(zip(wanted, paths, strict=True)):
        new = {j: float(values[i, j]) for j in want}
        out.append(new)
        ok = path is not None and folder_visible(path)
        if ok:
            _merge_row(path, {col_keys[j]: v for j, v in new.items() if col_keys[j]})
        written.append(ok)
    return out, written


def _merge_row(path: Path, pairs: dict[str, float]) -> None:
    stored = read_entry(path)
    known = dict(stored["pairs"]) if isinstance(stored, dict) and isinstance(stored.get("pairs"), dict) else {}
    known.update(pairs)
    write_entry(path, {"pairs": known})


def _known_pairs(cell: CellModels, paths: dict[str, Path | None]) -> dict[tuple[str, str], float]:
    """Pairs of the cell found in the cache (a pair of two controls counts from either control's row)."""
    rows = {s: read_entry(p) if p is not None else None for s, p in paths.items()}
    known = {}
    for s in cell.subjects:
        for c in cell.controls:
            if c == s:
                continue
            for a, b in ((s, c), (c, s)):
                entry = rows.get(a)
                pairs = entry.get("pairs") if isinstance(entry, dict) else None
                if isinstance(pairs, dict) and cell.keys.get(b) in pairs:
                    known[(s, c)] = float(pairs[cell.keys[b]])
                    break
    return known


def _cell_tasks(cell: CellModels, known: dict, paths: dict, method: str, options: dict) -> list[tuple]:
    """Tasks for the missing pairs of a cell: rows missing every pair against all controls, the others against the
    controls some of them miss; up to :data:`ROWS_PER_TASK` rows each."""
    missing = {s: [c for c in cell.controls if c != s and (s, c) not in known] for s in cell.subjects}
    full = [s for s, cs in missing.items() if cs and len(cs) == len([c for c in cell.controls if c != s])]
    partial = [s for s, cs in missing.items() if cs and s not in full]
    tasks = []
    for rows, cols in ((full, list(cell.controls)),
                       (partial, [c for c in cell.controls if any(c in missing[s] for s in partial)])):
        for start in range(0, len(rows), ROWS_PER_TASK):
            chunk = rows[start:start + ROWS_PER_TASK]
            wanted = [[cols.index(c) for c in missing[s]] for s in chunk]
            tasks.append((cell, chunk, cols, wanted,
                          delayed(_pair_task)([cell.gmms[s] for s in chunk], [cell.gmms[c] for c in cols], wanted,
                                              [paths[s] for s in chunk], [cell.keys.get(c, "") for c in cols],
                                              method, options)))
    return tasks


def pair_matrices(
    cells: list[CellModels],
    *,
    method: str = "variational",
    kl_options: dict | None = None,
    cache_dir: str | os.PathLike | None = None,
    n_jobs: int = 1,
    progress: bool = True,
) -> tuple[dict[tuple[str, str], pd.DataFrame], int]:
    """Symmetric KL matrices of every cell, from the cache where possible, the missing pairs computed in parallel.

    Parameters
    ----------
    cells : list of CellModels
    method : str
        Approximation of :func:`stgmm_lib.divergence.kl` (default variational, vectorised).
    kl_options : dict, optional
        Options of :func:`stgmm_lib.divergence.symmetric_kl` (e.g. ``n_samples`` for Monte Carlo).
    cache_dir : path-like, optional
        Folder of the row entries (the model cache folder); None: no cache.
    n_jobs : int
        joblib workers (inside :func:`stgmm_lib.parallel.dask_cluster`: the cluster's).
    progress : bool

    Returns
    -------
    matrices : dict
        ``(joint, target) -> DataFrame`` (rows: subjects, columns: controls, nats; a control against itself NaN).
    n_computed : int
        Pairs computed in this call (0 when everything came from the cache).
    """
    options = dict(kl_options or {})
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    state, tasks = {}, []
    for cell in cells:
        paths = {s: _row_path(cache, cell.keys.get(s), method, options) for s in {*cell.subjects, *cell.controls}}
        known = _known_pairs(cell, paths)
        state[(cell.joint, cell.target)] = (cell, paths, known)
        tasks += _cell_tasks(cell, known, paths, method, options)
    n_computed = 0
    if tasks:
        results = Parallel(n_jobs=n_jobs, return_as="generator")(task[-1] for task in tasks)
        for (cell, chunk, cols, _, _), (values, written) in progress_bar(
                zip(tasks, results, strict=True), total=len(tasks), disable=not progress, desc="KL pairs",
                unit="task"):
            _, paths, known = state[(cell.joint, cell.target)]
            for s, new, done in zip(chunk, values, written, strict=True):
                known.update({(s, cols[j]): v for j, v in new.items()})
                n_computed += len(new)
                if not done and paths[s] is not None:
                    _merge_row(paths[s], {cell.keys[cols[j]]: v for j, v in new.items() if cols[j] in cell.keys})
    matrices = {}
    for cell_id, (cell, _, known) in state.items():
        values = np.full((len(cell.subjects), len(cell.controls)), np.nan)
        for i, s in enumerate(cell.subjects):
            for j, c in enumerate(cell.controls):
                if c != s:
                    values[i, j] = known[(s, c)]
        matrices[cell_id] = pd.DataFrame(values, index=pd.Index(list(cell.subjects), name="subject"),
                                         columns=pd.Index(list(cell.controls), name="reference"))
    return matrices, n_computed
