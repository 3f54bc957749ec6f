"""Write ``rl_trials_before_kernel.csv`` and ``rl_mountain_car_before_kernel.csv`` with the numpy learner the kit
had before the compiled kernel (``benchmarks/numpy_reference.py``): the trials of the small case of
``tests/rl_small_case.py``, and the mean steps per episode (first 50 episodes) of 20 Mountain Car runs in three cells
of Figure 12.10. Run by hand from the repository root: ``python tests/data/rl_trials_before_kernel.py [--mountain-car]``
(several minutes)."""

import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT / "tests")]

import numpy_reference  # noqa: E402
import rl_small_case as case  # noqa: E402


def run_dynamic(task, seed):
    trials, converged, _ = numpy_reference.run_dynamic_as(task, initial_joints=case.NON_PRINCIPAL, moc=case.MOC,
                                                          random_state=seed, window=case.WINDOW, band=case.BAND_MM)
    return trials, converged


def run_static(task, seed):
    trials, converged, _ = numpy_reference.run_static_as(task, initial_joints=case.NON_PRINCIPAL, random_state=seed,
                                                         abort_after=case.ABORT_AFTER)
    return trials, converged


MOUNTAIN_CAR_CELLS = [(0.0, 1.0), (0.9, 0.4), (0.9, 0.8)]
MOUNTAIN_CAR_RUNS = 20


def mountain_car_table():
    rows = []
    for lam, alpha in MOUNTAIN_CAR_CELLS:
        steps = numpy_reference.mountain_car_curve(MOUNTAIN_CAR_RUNS, 50, alpha, lam, seed=0)
        rows += [(lam, alpha, run, mean) for run, mean in enumerate(steps.mean(axis=1), start=1)]
    return pd.DataFrame(rows, columns=["lam", "alpha", "run", "mean_steps"])


if __name__ == "__main__":
    if "--mountain-car" in sys.argv:
        table = mountain_car_table()
        table.to_csv(Path(__file__).with_name("rl_mountain_car_before_kernel.csv"), index=False)
        print(table.groupby(["lam", "alpha"])["mean_steps"].describe().round(1).to_string())
    else:
        table = case.trials_table(run_dynamic, run_static)
        table.to_csv(Path(__file__).with_suffix(".csv"), index=False)
        print(table.groupby(["goal", "algorithm"])["trials"].describe().round(1).to_string())
