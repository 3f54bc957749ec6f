"""The robot adaptation experiment of thesis 4.3: every learning goal x algorithm x run, validated in PyBullet.

:func:`run_experiment` runs the learning procedures in parallel (joblib) and returns one row per procedure;
:func:`run_procedure` runs one of them and also returns its learning curves. Every procedure draws its random
numbers from ``numpy.random.SeedSequence([seed, goal, algorithm, run])`` (indices in :data:`GOAL_ORDER` and
:data:`~stgmm_lib.rl.adaptation.ALGORITHMS`), read in order through one :class:`~stgmm_lib.rl.kernel.RandomStream`,
so results do not depend on ``n_jobs``, on the worker or on which other procedures are run: inside
:func:`stgmm_lib.parallel.dask_cluster` the procedures run on a Dask cluster and give the same table, bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from stgmm_lib.notebook import progress_bar
from stgmm_lib.robot import LEARNING_GOALS, RV2F

from .action_space import expansion_order
from .adaptation import (
    ALGORITHMS,
    THESIS_PARAMETERS,
    AdaptationResult,
    AdaptationTask,
    adapted_trajectory,
    joint_label,
    run_dynamic_as,
    run_static_as,
)
from .lattice import rv2f_chain
from .settings import DEFAULT_SETTINGS, THESIS_TABLE_2_MOC, AdaptationSettings

if TYPE_CHECKING:
    from stgmm_lib.skill.latent import SkillModel

__all__ = [
    "TRAJECTORY_DT_S",
    "GOAL_ORDER",
    "ExperimentSetup",
    "ProcedureOutcome",
    "procedure_seed",
    "procedure_arguments",
    "run_procedure",
    "run_procedures",
    "outcomes_table",
    "run_experiment",
    "table_b4_1",
    "trials_long_format",
    "flange_position",
]

TRAJECTORY_DT_S = 1.0 / 60.0
"""Sampling interval of the generalized trajectory handed to the learner and to PyBullet, s."""

GOAL_ORDER = ("B1", "C1", "A2", "B2", "C2")
"""The adaptation goals in the order of Table B4.1 (A1 is the demonstrated anchor)."""

RESULT_COLUMNS = ["goal", "algorithm", "run", "trials", "converged", "final_error_mm", "active_joints",
                  "added_joints", "pybullet_error_mm", "pybullet_reached"]


flange_position = rv2f_chain()
"""Flange positions of the RV-2F (Table B2.1), mm: ``flange_position(q)`` with q of shape (N, 6) radians gives (N, 3)
(a :class:`~stgmm_lib.rl.lattice.DHChain`, the forward kinematics the compiled trials use)."""


@dataclass(frozen=True)
class ExperimentSetup:
    """What every learning procedure shares: the initial policy and the skill model's joint statistics.

    Parameters
    ----------
    trajectory : ndarray, shape (M, 6)
        Generalized joint trajectory, radians.
    dt : float
        Its sampling interval, s.
    moc : ndarray, shape (6,)
        Magnitude of contribution per joint, percent.
    non_principal : tuple of int
        0-based non-principal joints (the initial action space).
    """

    trajectory: np.ndarray
    dt: float
    moc: np.ndarray
    non_principal: tuple[int, ...]

    @classmethod
    def from_skill_model(cls, model: SkillModel, *, dt: float = TRAJECTORY_DT_S) -> ExperimentSetup:
        """Setup from a :class:`stgmm_lib.skill.latent.SkillModel`, its trajectory sampled every ``dt`` seconds."""
        return cls(model.generalized_q_rad(dt), dt, np.asarray(model.moc_percent, dtype=float),
                   tuple(int(j) for j in model.non_principal))

    def task(self, goal: str, settings: AdaptationSettings = DEFAULT_SETTINGS) -> AdaptationTask:
        """The adaptation task of one learning goal of Table B3.1 (trial end and convergence test of ``settings``)."""
        if goal not in LEARNING_GOALS:
            raise ValueError(f"unknown learning goal {goal!r}; choose from {list(LEARNING_GOALS)}")
        robot = RV2F()
        return AdaptationTask(self.trajectory, LEARNING_GOALS[goal], flange_position, robot.joint_limits, name=goal,
                              max_steps=settings.max_steps, tolerance_mm=settings.tolerance_mm,
                              stable_trials=settings.stable_trials)

    def entrance_order(self, settings: AdaptationSettings = DEFAULT_SETTINGS) -> tuple[int, ...]:
        """0-based joints in the order Dynamic_AS adds them: by the MoC of thesis Table 2 or of this model."""
        moc = THESIS_TABLE_2_MOC if settings.entrance_order == "thesis" else self.moc
        return expansion_order(moc, self.non_principal)


@dataclass(frozen=True)
class ProcedureOutcome:
    """One learning procedure: the learner's result and the PyBullet execution of the learned trajectory.

    Attributes
    ----------
    result : AdaptationResult
    run : int
        Run number (1-based, the thesis's "Measure Number").
    pybullet_error_mm : float
        Distance of the executed flange end position from the goal, mm.
    pybullet_reached : bool
        Whether it is within the task's tolerance.
    """

    result: AdaptationResult
    run: int
    pybullet_error_mm: float
    pybullet_reached: bool

    def row(self) -> dict[str, object]:
        """The procedure as one row of :func:`outcomes_table` (keys :data:`RESULT_COLUMNS`)."""
        r = self.result
        added = "; ".join(f"{text} @ {trial}" for trial, text in r.events)
        return {"goal": r.goal, "algorithm": r.algorithm, "run": self.run, "trials": r.trials,
                "converged": r.converged, "final_error_mm": r.final_error_mm,
                "active_joints": joint_label(r.active_joints), "added_joints": added,
                "pybullet_error_mm": self.pybullet_error_mm, "pybullet_reached": self.pybullet_reached}


def procedure_seed(seed: int, goal: str, algorithm: str, run: int, *, common: bool = False) -> np.random.SeedSequence:
    """Seed of one learning procedure: ``SeedSequence([seed, goal, algorithm, run])`` (goal index in Table B3.1,
    algorithm index in :data:`~stgmm_lib.rl.adaptation.ALGORITHMS`); with ``common``, ``SeedSequence([seed, goal,
    run])``, the same for both algorithms (common random numbers)."""
    goal_index = list(LEARNING_GOALS).index(goal)
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {ALGORITHMS}")
    if common:
        return np.random.SeedSequence([int(seed), goal_index, int(run)])
    return np.random.SeedSequence([int(seed), goal_index, ALGORITHMS.index(algorithm), int(run)])


def procedure_arguments(setup: ExperimentSetup, task: AdaptationTask, algorithm: str,
                        settings: AdaptationSettings = DEFAULT_SETTINGS) -> dict[str, object]:
    """Keyword arguments of :func:`~stgmm_lib.rl.adaptation.run_dynamic_as` or
    :func:`~stgmm_lib.rl.adaptation.run_static_as` for one task: the thesis parameters and the ``settings``
    (random states excepted)."""
    p = THESIS_PARAMETERS
    d0 = task.start_distance_mm
    common = dict(initial_joints=setup.non_principal, alpha=p["alpha"], lam=p["lam"], gamma=p["gamma"],
                  trace=settings.trace, initial_value=settings.initial_value_mm(d0, p["gamma"]))
    if algorithm == "Static_AS":
        return dict(common, epsilon=p["static_epsilon"], abort_after=p["abort_after"])
    if algorithm != "Dynamic_AS":
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {ALGORITHMS}")
    return dict(common, moc=setup.moc, delta=p["delta"], window=settings.plateau_window,
                band=settings.plateau_band_mm, value_unit_mm=settings.epsilon_unit_mm(d0),
                epsilon_timing=settings.epsilon_timing, epsilon_floor_share=settings.epsilon_floor_share,
                order=setup.entrance_order(settings),
                added_joint_value=settings.added_joint_value)


def run_procedure(
    setup: ExperimentSetup,
    goal: str,
    algorithm: str,
    run: int,
    *,
    seed: int = 0,
    validate: bool = True,
    settings: AdaptationSettings = DEFAULT_SETTINGS,
) -> ProcedureOutcome:
    """Run one learning procedure with the thesis parameters and execute the learned trajectory in PyBullet.

    Parameters
    ----------
    setup : ExperimentSetup
    goal : str
        Learning goal of Table B3.1 ("B1", "C1", "A2", "B2", "C2").
    algorithm : {"Dynamic_AS", "Static_AS"}
    run : int
        Run number, >= 1.
    seed : int
        Experiment seed.
    validate : bool
        Execute the learned trajectory in PyBullet (otherwise the PyBullet fields are NaN / False).
    settings : AdaptationSettings
        The open choices of the experiment.

    Returns
    -------
    ProcedureOutcome
    """
    if int(run) < 1:
        raise ValueError(f"run numbers start at 1, got {run}")
    task = setup.task(goal, settings)
    arguments = procedure_arguments(setup, task, algorithm, settings)
    learning, greedy = procedure_seed(seed, goal, algorithm, run, common=settings.common_random_numbers).spawn(2)
    run_algorithm = run_dynamic_as if algorithm == "Dynamic_AS" else run_static_as
    result = run_algorithm(task, random_state=learning, greedy_random_state=greedy, **arguments)
    error, reached = float("nan"), False
    if validate:
        from stgmm_lib.robot.simulate import execute_trajectory

        executed = execute_trajectory(adapted_trajectory(task.trajectory, result.offset_rad), setup.dt,
                                      goal_mm=task.goal_mm)
        error = executed.goal_error_mm
        reached = bool(error <= task.tolerance_mm)
    return ProcedureOutcome(result, int(run), error, reached)


def run_procedures(
    goals: Sequence[str] = GOAL_ORDER,
    algorithms: Sequence[str] = ALGORITHMS,
    n_runs: int = 10,
    seed: int = 0,
    n_jobs: int = -1,
    *,
    setup: ExperimentSetup,
    validate: bool = True,
    progress: bool = True,
    settings: AdaptationSettings = DEFAULT_SETTINGS,
) -> list[ProcedureOutcome]:
    """Run every (goal, algorithm, run) learning procedure and keep the learning curves.

    Arguments as in :func:`run_experiment`. Returns the outcomes ordered by goal (Table B4.1 order), algorithm, run.
    """
    goals, algorithms = list(goals), list(algorithms)
    unknown = [g for g in goals if g not in LEARNING_GOALS] + [a for a in algorithms if a not in ALGORITHMS]
    if unknown or not goals or not algorithms:
        raise ValueError(f"goals must be from {list(LEARNING_GOALS)} and algorithms from {ALGORITHMS}; "
                         f"got goals={goals}, algorithms={algorithms}")
    if int(n_runs) < 1:
        raise ValueError(f"n_runs must be >= 1, got {n_runs}")
    jobs = [(g, a, r) for g in goals for a in algorithms for r in range(1, int(n_runs) + 1)]
    # longest procedures first so the workers stay busy
    jobs.sort(key=lambda job: job[1] != "Static_AS")
    calls = (delayed(run_procedure)(setup, g, a, r, seed=seed, validate=validate, settings=settings)
             for g, a, r in jobs)
    outcomes = Parallel(n_jobs=n_jobs, return_as="generator")(calls)
    done = list(progress_bar(outcomes, total=len(jobs), desc="learning procedures", disable=not progress))
    goal_rank = {g: i for i, g in enumerate([g for g in GOAL_ORDER if g in goals] + [g for g in goals if g not in GOAL_ORDER])}
    return sorted(done, key=lambda o: (goal_rank[o.result.goal], ALGORITHMS.index(o.result.algorithm), o.run))


def outcomes_table(outcomes: Sequence[ProcedureOutcome]) -> pd.DataFrame:
    """One row per procedure: ``goal, algorithm, run, trials, converged, final_error_mm, active_joints, added_joints,
    pybullet_error_mm, pybullet_reached``."""
    return pd.DataFrame([o.row() for o in outcomes], columns=RESULT_COLUMNS)


def run_experiment(
    goals: Sequence[str] = GOAL_ORDER,
    algorithms: Sequence[str] = ALGORITHMS,
    n_runs: int = 10,
    seed: int = 0,
    n_jobs: int = -1,
    *,
    setup: ExperimentSetup,
    validate: bool = True,
    progress: bool = True,
    settings: AdaptationSettings = DEFAULT_SETTINGS,
) -> pd.DataFrame:
    """Run every (goal, algorithm, run) learning procedure of the experiment (thesis 4.3.4; 100 procedures).

    Parameters
    ----------
    goals : sequence of str
        Learning goals of Table B3.1.
    algorithms : sequence of str
        Any of "Dynamic_AS", "Static_AS".
    n_runs : int
        Runs per goal and algorithm (thesis: 10).
    seed : int
        Experiment seed (see the module docstring).
    n_jobs : int
        joblib workers (-1: all cores); the results do not depend on it.
    setup : ExperimentSetup
        Initial policy and joint statistics, e.g. ``ExperimentSetup.from_skill_model(model)`` with the skill model
        of notebook 06 (:func:`stgmm_lib.workflow.load_or_build_skill_model`).
    validate : bool
        Execute every learned trajectory in PyBullet.
    progress : bool
        Show a progress bar (:func:`stgmm_lib.notebook.progress_bar`).
    settings : AdaptationSettings
        The open choices of the experiment (default: the kit's reading).

    Returns
    -------
    pandas.DataFrame
        One row per procedure, columns ``goal, algorithm, run, trials, converged, final_error_mm, active_joints``
        followed by ``added_joints`` (action-space changes with the trial they happened after),
        ``pybullet_error_mm`` and ``pybullet_reached``.
    """
    return outcomes_table(run_procedures(goals, algorithms, n_runs, seed, n_jobs, setup=setup, validate=validate,
                                         progress=progress, settings=settings))


def table_b4_1(results: pd.DataFrame) -> pd.DataFrame:
    """Trials to convergence in the layout of Table B4.1.

    Parameters
    ----------
    results : pandas.DataFrame
        Output of :func:`run_experiment` (or any table with ``goal, algorithm, run, trials``).

    Returns
    -------
    pandas.DataFrame
        Index ``"<goal> | <run>"`` (goals in the thesis's order B1, C1, A2, B2, C2), columns ``Dynamic_AS`` and
        ``Static_AS`` (as present), integer trials.
    """
    missing = {"goal", "algorithm", "run", "trials"} - set(results.columns)
    if missing:
        raise ValueError(f"results lack the columns {sorted(missing)}")
    wide = results.pivot(index=["goal", "run"], columns="algorithm", values="trials")
    order = [g for g in GOAL_ORDER if g in wide.index.get_level_values(0)]
    wide = wide.reindex(order, level=0)
    wide = wide[[a for a in ALGORITHMS if a in wide.columns]].astype(int)
    wide.index = pd.Index([f"{g} | {r}" for g, r in wide.index], name="Learning Goal | Measure Number")
    wide.columns.name = None
    return wide


def trials_long_format(results: pd.DataFrame) -> pd.DataFrame:
    """Trials in the long format read by the chapter-4 statistics: ``learning_goal, run, algorithm, trials``."""
    out = results[["goal", "run", "algorithm", "trials"]].rename(columns={"goal": "learning_goal"})
    return out[["learning_goal", "run", "algorithm", "trials"]].reset_index(drop=True)
