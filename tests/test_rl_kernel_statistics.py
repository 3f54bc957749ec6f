"""The compiled kernel changed the random stream, not the learning: trials as before within sampling error.

The numpy learner the kit had before drew its random numbers in a different order, so the same seed no longer
gives the same trials. Here the small case of ``rl_small_case.py`` (3 goals x 2 algorithms x 24 runs) is run with
the kernel and compared, goal by goal and algorithm by algorithm, with the trials the numpy learner gave
(``data/rl_trials_before_kernel.csv``, written by ``data/rl_trials_before_kernel.py``). Mountain Car is compared
the same way, cell by cell, with the numpy learner's steps per episode.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rl_small_case as case
from scipy import stats

from stgmm_lib.rl import mountain_car_curve
from stgmm_lib.rl.adaptation import run_dynamic_as, run_static_as

DATA = Path(__file__).parent / "data"


def run_dynamic(task, seed):
    result = run_dynamic_as(task, initial_joints=case.NON_PRINCIPAL, moc=case.MOC, random_state=seed,
                            window=case.WINDOW, band=case.BAND_MM, **case.DYNAMIC_READING)
    return result.trials, result.converged


def run_static(task, seed):
    result = run_static_as(task, initial_joints=case.NON_PRINCIPAL, random_state=seed, abort_after=case.ABORT_AFTER,
                           **case.LEARNER_READING)
    return result.trials, result.converged


@pytest.fixture(scope="module")
def both():
    before = pd.read_csv(DATA / "rl_trials_before_kernel.csv")
    now = case.trials_table(run_dynamic, run_static)
    return before, now


def test_every_procedure_still_converges(both):
    before, now = both
    assert before["converged"].all() and now["converged"].all()


def test_trials_per_goal_and_algorithm_match_within_sampling_error(both):
    before, now = both
    for (goal, algorithm), old in before.groupby(["goal", "algorithm"]):
        new = now[(now["goal"] == goal) & (now["algorithm"] == algorithm)]["trials"].to_numpy()
        old = old["trials"].to_numpy()
        assert stats.mannwhitneyu(old, new).pvalue > 0.01, (goal, algorithm, old, new)
        sem = np.sqrt(old.var(ddof=1) / old.size + new.var(ddof=1) / new.size)
        assert abs(new.mean() - old.mean()) < 3.5 * sem + 1.0, (goal, algorithm, old.mean(), new.mean())


def test_mountain_car_level_matches_the_numpy_learner_and_figure_12_10():
    before = pd.read_csv(DATA / "rl_mountain_car_before_kernel.csv")
    for (lam, alpha), old in before.groupby(["lam", "alpha"]):
        new = mountain_car_curve(old["run"].nunique(), 50, alpha, lam, seed=1).mean(axis=1)
        assert stats.mannwhitneyu(old["mean_steps"], new).pvalue > 0.01, (lam, alpha)
        if lam == 0.9:  # Figure 12.10: about 200-250 steps per episode for λ = 0.9 at these step sizes
            assert 190 < new.mean() < 260
