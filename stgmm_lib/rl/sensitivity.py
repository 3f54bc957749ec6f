"""How the trial counts depend on the open choices of the experiment: the variants of
:data:`~stgmm_lib.rl.settings.SETTINGS_VARIANTS` run side by side and set beside thesis Table B4.1.

:func:`run_sensitivity` runs every variant (fewer runs than the experiment itself; no PyBullet check) and caches
each variant's trials per algorithm in a CSV file keyed by everything that decides them (the skill model's
trajectory and MoC, the settings, goals, runs, seed and the source of the RL and robot code). A variant that changes only
what Dynamic_AS reads (:data:`~stgmm_lib.rl.settings.DYNAMIC_ONLY_FIELDS`) gives Static_AS exactly the default's
trials, so those are taken from the default instead of being run again. :func:`sensitivity_table` turns the
trials into ``table_rl_sensitivity``: mean and SD per goal and algorithm, how close each variant comes to the
thesis's means, and whether H1 and H2 hold.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from stgmm_lib.cache import content_key, read_entry, source_digest, write_entry
from stgmm_lib.notebook import progress_bar

from .adaptation import ALGORITHMS
from .comparison import THESIS_NON_PRINCIPAL_GOALS, hypotheses_table, hypothesis_verdicts
from .experiment import GOAL_ORDER, ExperimentSetup, run_procedure
from .settings import DEFAULT_SETTINGS, DYNAMIC_ONLY_FIELDS, SETTINGS_VARIANTS, AdaptationSettings

__all__ = ["SENSITIVITY_COLUMNS", "THESIS_ROW", "run_sensitivity", "sensitivity_table", "closest_variant",
           "cell_label"]

SENSITIVITY_COLUMNS = ["variant", "goal", "algorithm", "run", "trials", "converged"]
"""Columns of the long table :func:`run_sensitivity` returns."""

THESIS_ROW = "Table B4.1 (thesis)"
"""Row label of the thesis's values in :func:`sensitivity_table`."""

_SHORT = {"Dynamic_AS": "D", "Static_AS": "S"}


def cell_label(goal: str, algorithm: str) -> str:
    """Column label of one cell of Table B4.1, e.g. ``"B1 D"`` (D: Dynamic_AS, S: Static_AS)."""
    return f"{goal} {_SHORT[algorithm]}"


def _reuses_default_static(settings: AdaptationSettings) -> bool:
    return set(settings.changes_from(DEFAULT_SETTINGS)) <= set(DYNAMIC_ONLY_FIELDS)


def _cache_path(cache_dir: Path | None, setup: ExperimentSetup, settings: AdaptationSettings, algorithm: str,
                goals: Sequence[str], n_runs: int, seed: int) -> Path | None:
    if cache_dir is None:
        return None
    key = content_key(setup.trajectory, np.asarray(setup.moc, dtype=float), list(setup.non_principal),
                      settings.as_dict(), algorithm, list(goals), int(n_runs), int(seed),
                      source_digest("stgmm_lib.rl", "stgmm_lib.robot"))
    return Path(cache_dir) / f"rl_sensitivity_{key}.csv"


def _procedure(setup: ExperimentSetup, settings: AdaptationSettings, goal: str, algorithm: str, run: int,
               seed: int) -> tuple[str, str, int, int, bool]:
    result = run_procedure(setup, goal, algorithm, run, seed=seed, validate=False, settings=settings).result
    return goal, algorithm, run, int(result.trials), bool(result.converged)


def _planned(variants: Mapping[str, AdaptationSettings]) -> dict[str, dict[str, AdaptationSettings]]:
    """Per variant and algorithm, the settings whose trials it shows (the default's for a Static_AS it shares)."""
    return {name: {a: DEFAULT_SETTINGS if a == "Static_AS" and _reuses_default_static(s) else s for a in ALGORITHMS}
            for name, s in variants.items()}


def run_sensitivity(
    setup: ExperimentSetup,
    *,
    variants: Mapping[str, AdaptationSettings] = SETTINGS_VARIANTS,
    goals: Sequence[str] = GOAL_ORDER,
    n_runs: int = 3,
    seed: int = 0,
    n_jobs: int = -1,
    cache_dir: str | Path | None = None,
    default_results: pd.DataFrame | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Trials to convergence of every variant, goal, algorithm and run (learning only, no PyBullet check).

    Parameters
    ----------
    setup : ExperimentSetup
    variants : mapping of str to AdaptationSettings
        Name -> settings (default: :data:`~stgmm_lib.rl.settings.SETTINGS_VARIANTS`).
    goals : sequence of str
        Learning goals of Table B3.1.
    n_runs : int
        Runs per goal, algorithm and variant (>= 1).
    seed : int
        Experiment seed (as in :func:`~stgmm_lib.rl.experiment.run_experiment`).
    n_jobs : int
        joblib workers (-1: all cores); the results do not depend on it.
    cache_dir : path-like, optional
        Folder of the cached trials (one CSV per settings and algorithm); None: no cache.
    default_results : pandas.DataFrame, optional
        Trials already run with the default settings and the same seed (e.g. the experiment's, columns ``goal,
        algorithm, run, trials, converged``); its runs ``1..n_runs`` are used instead of running them again.
    progress : bool
        Show a progress bar (:func:`stgmm_lib.notebook.progress_bar`).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SENSITIVITY_COLUMNS`, variants in the given order.
    """
    goals = list(goals)
    if int(n_runs) < 1 or not goals or not variants:
        raise ValueError(f"n_runs must be >= 1 and goals and variants non-empty, got {n_runs}, {goals}, "
                         f"{list(variants)}")
    plan = _planned(variants)
    distinct = {(s, a) for by_algorithm in plan.values() for a, s in by_algorithm.items()}
    done: dict[tuple[AdaptationSettings, str], pd.DataFrame] = {}
    reusable = _default_rows(default_results, goals, int(n_runs))
    for settings, algorithm in distinct:
        if settings == DEFAULT_SETTINGS and reusable is not None:
            done[(settings, algorithm)] = reusable[reusable["algorithm"] == algorithm]
            continue
        path = _cache_path(cache_dir, setup, settings, algorithm, goals, n_runs, seed)
        stored = None if path is None else read_entry(path)
        if stored is not None and list(stored.columns) == SENSITIVITY_COLUMNS[1:]:
            done[(settings, algorithm)] = stored
    missing = [(s, a) for s, a in distinct if (s, a) not in done]
    jobs = [(s, g, a, r) for s, a in missing for g in goals for r in range(1, int(n_runs) + 1)]
    jobs.sort(key=lambda job: job[2] != "Static_AS")  # longest first, so that the workers stay busy
    calls = (delayed(_procedure)(setup, s, g, a, r, seed) for s, g, a, r in jobs)
    rows = list(progress_bar(Parallel(n_jobs=n_jobs, return_as="generator")(calls), total=len(jobs),
                             desc="sensitivity variants", disable=not progress))
    for (settings, algorithm), frame in _by_settings(jobs, rows).items():
        path = _cache_path(cache_dir, setup, settings, algorithm, goals, n_runs, seed)
        if path is not None:
            write_entry(path, frame)
        done[(settings, algorithm)] = frame
    parts = [done[(s, a)].assign(variant=name) for name, by_algorithm in plan.items() for a, s in by_algorithm.items()]
    table = pd.concat(parts, ignore_index=True)[SENSITIVITY_COLUMNS]
    table["trials"] = table["trials"].astype(int)
    table["converged"] = table["converged"].astype(bool)
    return table


def _default_rows(results: pd.DataFrame | None, goals: Sequence[str], n_runs: int) -> pd.DataFrame | None:
    """The default's rows of ``goals`` and runs ``1..n_runs``, if ``results`` holds every one of them."""
    if results is None:
        return None
    rows = results[results["goal"].isin(goals) & (results["run"] <= n_runs)]
    if len(rows) != len(goals) * len(ALGORITHMS) * n_runs:
        return None
    return rows[SENSITIVITY_COLUMNS[1:]].reset_index(drop=True)


def _by_settings(jobs: list, rows: list) -> dict[tuple[AdaptationSettings, str], pd.DataFrame]:
    grouped: dict[tuple[AdaptationSettings, str], list] = {}
    for (settings, _, algorithm, _), row in zip(jobs, rows, strict=True):
        grouped.setdefault((settings, algorithm), []).append(row)
    return {key: pd.DataFrame(sorted(value, key=lambda r: (GOAL_ORDER.index(r[0]) if r[0] in GOAL_ORDER else 99,
                                                           r[2])), columns=SENSITIVITY_COLUMNS[1:])
            for key, value in grouped.items()}


def _cell_statistics(frame: pd.DataFrame, cells: list[tuple[str, str]]) -> dict[str, float]:
    stats = frame.groupby(["goal", "algorithm"])["trials"].agg(["mean", "std"])
    out = {}
    for goal, algorithm in cells:
        mean, sd = stats.loc[(goal, algorithm)] if (goal, algorithm) in stats.index else (np.nan, np.nan)
        out[f"{cell_label(goal, algorithm)} mean"] = float(mean)
        out[f"{cell_label(goal, algorithm)} sd"] = float(sd)
    return out


def sensitivity_table(trials: pd.DataFrame, thesis: pd.DataFrame, *, needs_principal: Iterable[str],
                      variants: Mapping[str, AdaptationSettings] = SETTINGS_VARIANTS) -> pd.DataFrame:
    """``table_rl_sensitivity``: trials per goal and algorithm under every variant, beside Table B4.1.

    Parameters
    ----------
    trials : pandas.DataFrame
        Output of :func:`run_sensitivity`.
    thesis : pandas.DataFrame
        Table B4.1 in long format (:func:`stgmm_lib.thesis.load_thesis_rl_trials`).
    needs_principal : iterable of str
        Goals that need principal joints in the simulation (the kit's grouping for H1 and H2; the thesis row
        uses the thesis's: every goal but A2).
    variants : mapping of str to AdaptationSettings
        The settings of the variants (for the ``changes`` column).

    Returns
    -------
    pandas.DataFrame
        Index: :data:`THESIS_ROW`, then the variants. Columns: ``changes`` (the fields that differ from the
        default), ``<goal> <D|S> mean`` and ``sd`` for the goals in Table B4.1 order, ``not converged``, ``cells
        within x2`` (cells whose mean is within a factor of 2 of the thesis's), ``mean |log2 ratio|`` (the mean
        over the cells of ``|log2(mean / thesis mean)|``: 0 is the thesis, 1 a factor of 2 on average), ``H1``,
        ``H2``.
    """
    thesis = thesis.rename(columns={"learning_goal": "goal"})
    goals = [g for g in GOAL_ORDER if g in set(trials["goal"])]
    cells = [(g, a) for g in goals for a in ALGORITHMS]
    reference = _cell_statistics(thesis, cells)
    reference_means = np.array([reference[f"{cell_label(g, a)} mean"] for g, a in cells])
    h_thesis = hypothesis_verdicts(hypotheses_table(thesis, thesis, needs_principal=()), "thesis")
    rows = {THESIS_ROW: {"changes": f"thesis grouping: {', '.join(THESIS_NON_PRINCIPAL_GOALS)} non-principal",
                         **reference, "not converged": 0, "cells within x2": len(cells), "mean |log2 ratio|": 0.0,
                         **h_thesis}}
    for name in dict.fromkeys(trials["variant"]):
        frame = trials[trials["variant"] == name]
        stats = _cell_statistics(frame, cells)
        means = np.array([stats[f"{cell_label(g, a)} mean"] for g, a in cells])
        log_ratio = np.abs(np.log2(means / reference_means))
        settings = variants.get(name)
        changes = "" if settings is None else ", ".join(
            f"{k} = {v}" for k, v in settings.changes_from(DEFAULT_SETTINGS).items())
        h = hypothesis_verdicts(hypotheses_table(frame, thesis, needs_principal=needs_principal))
        rows[name] = {"changes": changes or "(the default)", **stats,
                      "not converged": int((~frame["converged"]).sum()),
                      "cells within x2": int((log_ratio <= 1.0).sum()), "mean |log2 ratio|": float(log_ratio.mean()),
                      **h}
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "variant"
    return table


def closest_variant(table: pd.DataFrame) -> str:
    """The variant of :func:`sensitivity_table` whose means are closest to the thesis's (smallest mean
    ``|log2 ratio|``; ties: more cells within a factor of 2)."""
    variants = table.drop(index=THESIS_ROW, errors="ignore")
    if variants.empty:
        raise ValueError("the sensitivity table has no variant rows")
    ranked = variants.sort_values(["mean |log2 ratio|", "cells within x2"], ascending=[True, False])
    return str(ranked.index[0])
