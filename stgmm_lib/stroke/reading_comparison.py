"""One cohort under several readings: the KLD cells of Table 1, the models' K and the findings of 3.7 per reading.

:func:`evaluate_reading` runs the whole chapter-3 chain after the batch for one :class:`~stgmm_lib.stroke.Reading`:
the reading's points (:func:`~stgmm_lib.stroke.prepare_points`), the per-subject ST-GMMs and nearest-neighbour
scores (:func:`~stgmm_lib.stroke.run_kld_analysis`, through the shared model cache, so a reading that notebook 04
already ran costs nothing), the subject x target table, the mixed models and the findings. The thesis's side of the
comparison (its printed Table 1) lives in :mod:`stgmm_lib.thesis.ch3_readings`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import pandas as pd

from .analysis import KLD_JOINTS, THESIS_ANALYSIS, AnalysisChoice, fit_ch3_models, subject_target_table
from .kld import run_kld_analysis
from .readings import Reading, get_reading, prepare_points
from .verdicts import findings

__all__ = ["ReadingOutcome", "evaluate_reading"]


@dataclass(frozen=True)
class ReadingOutcome:
    """What one reading gives on one cohort.

    Attributes
    ----------
    reading : Reading
        The reading as run (its K range included).
    scores : pandas.DataFrame
        The nearest-neighbour scores (:data:`stgmm_lib.stroke.SCORE_COLUMNS`, without Monte Carlo values).
    kld_means : pandas.Series
        Mean score over subjects per ``(group, joint, target)``: the KLD cells of Table 1 (nats).
    mean_k : pandas.Series
        Mean selected K per ``(group, joint)``.
    findings : pandas.DataFrame
        The findings of 3.7 under ``analysis`` (:func:`stgmm_lib.stroke.findings`).
    """

    reading: Reading
    scores: pd.DataFrame
    kld_means: pd.Series
    mean_k: pd.Series
    findings: pd.DataFrame

    @property
    def n_shown(self) -> int:
        """Findings the data show."""
        return int(self.findings["shown"].eq(True).sum())


def evaluate_reading(
    segments: pd.DataFrame,
    measures: pd.DataFrame,
    subjects: pd.DataFrame,
    reading: Reading | str | None = None,
    *,
    analysis: AnalysisChoice = THESIS_ANALYSIS,
    random_state: int = 0,
    n_jobs: int = -1,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> ReadingOutcome:
    """Scores, Table 1's KLD cells, mean K and findings of one reading.

    Parameters
    ----------
    segments, measures, subjects : pandas.DataFrame
        The batch's segments and per-trial measures, and ``subjects.csv`` (:func:`stgmm_lib.workflow.load_ch3_tables`).
    reading : Reading, str or None
        The reading (None: the default), as run (for quick mode, :meth:`Reading.for_mode`).
    analysis : AnalysisChoice
        How the mixed models are run (default: the thesis's analysis).
    random_state : int
        Seed of the fits.
    n_jobs, cache_dir, progress
        As for :func:`stgmm_lib.stroke.run_kld_analysis`; with the notebooks' cache folder a reading already run there
        refits nothing.

    Returns
    -------
    ReadingOutcome
    """
    reading = get_reading(reading)
    run = run_kld_analysis(prepare_points(segments, reading), reading=reading, random_state=random_state,
                           mc_samples=0, n_jobs=n_jobs, cache_dir=cache_dir, progress=progress)
    table = subject_target_table(run.scores, measures, subjects)
    models = fit_ch3_models(table, analysis)
    means = pd.concat({joint: table.groupby(["group", "target"])[f"kld_{joint}"].mean() for joint in KLD_JOINTS},
                      names=["joint"])
    means = means.reorder_levels(["group", "joint", "target"]).sort_index()
    mean_k = run.models.summary().groupby(["group", "joint"])["k"].mean()
    return ReadingOutcome(reading, run.scores, means, mean_k, findings(table, models))
