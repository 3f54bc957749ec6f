"""A small case of the robot adaptation experiment, for comparing learners statistically.

The reach is a straight joint-space line from the home posture to the tool-down posture at A1 (it stands in for
the GMR trajectory), the goals are B1 (inside the non-principal joints J1, J4, J6), A2 and B2 (they need a
principal joint), and the algorithms run with the thesis's parameters except shorter phases: Static_AS aborts
after ``ABORT_AFTER`` trials and Dynamic_AS looks for a plateau over ``WINDOW`` trials, so that a procedure takes
hundreds of trials instead of thousands. ``tests/data/rl_trials_before_kernel.py`` ran it with the numpy learner
the kit had before the compiled kernel; ``tests/test_rl_kernel_statistics.py`` runs it with the kernel.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from stgmm_lib.rl.adaptation import ALGORITHMS, AdaptationTask
from stgmm_lib.rl.experiment import flange_position
from stgmm_lib.rl.settings import THESIS_TABLE_2_MOC
from stgmm_lib.robot import LEARNING_GOALS, RV2F

GOALS = ("B1", "A2", "B2")
N_RUNS = 24
MOC = THESIS_TABLE_2_MOC  # thesis Table 2, percent
NON_PRINCIPAL = (0, 3, 5)
ABORT_AFTER = 300
WINDOW = 40
BAND_MM = 150.0
MAX_STEPS = 50
LEARNER_READING = {"trace": "replacing", "initial_value": 0.0}
"""The reading the numpy learner ran with: replacing traces, optimistic zero values (50 actions per trial)."""
DYNAMIC_READING = {**LEARNER_READING, "value_unit_mm": 1000.0, "epsilon_timing": "per_trial",
                   "epsilon_floor_share": 0.0, "added_joint_value": "initial"}
"""Dynamic_AS as the numpy learner ran it: ε once per trial on values in metres, no floor, added joints at 0."""


def tasks() -> dict[str, AdaptationTask]:
    """The adaptation task of every goal of the case."""
    robot = RV2F()
    trajectory = np.linspace(robot.home, robot.ik(LEARNING_GOALS["A1"], orientation="down"), 60)
    return {goal: AdaptationTask(trajectory, LEARNING_GOALS[goal], flange_position, robot.joint_limits, name=goal,
                                 max_steps=MAX_STEPS)
            for goal in GOALS}


def seed(goal: str, algorithm: str, run: int) -> np.random.SeedSequence:
    """Seed of one procedure (as in the experiment: goal, algorithm and run indices)."""
    return np.random.SeedSequence([0, GOALS.index(goal), ALGORITHMS.index(algorithm), run])


def trials_table(run_dynamic: Callable, run_static: Callable) -> pd.DataFrame:
    """Trials to convergence of every procedure, ``goal, algorithm, run, trials, converged``.

    ``run_dynamic(task, seed)`` and ``run_static(task, seed)`` run one procedure and return ``(trials, converged)``.
    """
    rows = []
    for goal, task in tasks().items():
        for algorithm, run_one in (("Dynamic_AS", run_dynamic), ("Static_AS", run_static)):
            for run in range(1, N_RUNS + 1):
                trials, converged = run_one(task, seed(goal, algorithm, run))
                rows.append((goal, algorithm, run, int(trials), bool(converged)))
    return pd.DataFrame(rows, columns=["goal", "algorithm", "run", "trials", "converged"])
