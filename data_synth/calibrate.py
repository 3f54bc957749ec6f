"""Calibration of the synthetic cohort to the published kinematics by the simulated method of moments.

Targets (``data_synth/calibration_targets.csv``, one row per published cell): Table 1's means and SDs over subjects
of the final angles (EE, SA, SE) and of the movement time, per group and target, and the stroke group's excess
forward trunk displacement of thesis 3.7 (5.08 cm to NC, 6.35 cm to the other targets), anchored at the controls'
2 cm (an assumption: the thesis gives only the excess). Shoulder angles are in the thesis's form
(:func:`stgmm_lib.stroke.thesis_shoulder_angle`, ``environment_docs/arm_model_and_angles.md``). Nothing else is a
target: the KLD, the mixed models, the ordinal model and the findings are left to validate the cohort.

Procedure (simulated method of moments, McFadden 1989, Pakes and Pollard 1989; exactly identified): for generator
parameters theta (:data:`data_synth.movements.PARAMETER_NAMES`, 11 per group and target) the cohort of one seed is
simulated with common random numbers (the draws do not depend on theta) and its moments m(theta) are computed as
Table 1 computes them from the recordings (mean per subject over its analysed trials, then mean and SD over the
group's subjects). theta minimises ``sum(rho(((m(theta) - m*) / tol)**2))`` with the Cauchy loss rho
(``scipy.optimize.least_squares``, trust-region reflective with bounds; the moments of a group and target depend only
on that cell's parameters, a sparsity that the finite-difference Jacobian uses), so that a target out of reach does
not pull the others out of theirs; a cell keeps its previous parameters where a fit would leave fewer of its targets
within tolerance. ``tol`` is each cell's acceptance tolerance (:func:`tolerance`). The parameters are fitted in
blocks, each to the moments it is named for (:data:`BLOCKS`: elbow -> EE final angle, time -> movement time, trunk
-> trunk displacement, then elbow swivel, trunk rotation, the spread of trunk use and the weight of trunk
compensation -> SA and SE final angles), so that no published quantity is traded for another.

The inner loop evaluates m(theta) on the trials' planned postures (fast: no trajectories; under a spastic catch the
elbow and shoulder as they are when the other joints stop, where the 10 %-of-peak rule ends the movement). The
angles and times the rule measures on the simulated reaches still differ a little from those, so an outer loop
simulates the full reaches with the fitted theta, measures the moments at the true offsets (as the ground truth
does; they match the recordings pipeline's to a few tenths of a degree) and refits with the targets shifted by the
difference (iterated bias correction, the shift updated half-way each time, since it moves with the parameters),
until the simulated moments are within tolerance or the iterations run out; the parameters of the best iteration
(most targets within tolerance) are returned. From the second outer iteration on (when the shift is known), a cell
whose shoulder targets are not all within tolerance is first restarted from the best point of
:data:`SHOULDER_GRID` (multi-start: the shoulder angles are hump-shaped in the elbow swivel, and the least squares
alone stop in local optima).

``benchmarks/calibrate_cohort.py`` reruns the fit (``environment_docs/arm_model_and_angles.md`` gives the run
time); the fitted parameters ship as ``data_synth/cohort_parameters.csv``, so writing a cohort needs no fit.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix, lil_matrix

from stgmm_lib.stroke import thesis_shoulder_angle
from stgmm_lib.thesis import calibration_tolerance

from .arm_model import forward_kinematics
from .cohort import CohortDraws, cohort_draws, exclusion_reason, simulate_reach, subject_finals
from .movements import (PARAMETER_NAMES, GeneratorParameters, elbow_at_stop, final_postures, posture_draws,
                        shoulder_at_stop, trial_draws)
from .reaching import FS_HZ

__all__ = [
    "TARGETS_FILE",
    "load_targets",
    "tolerance",
    "GENERATOR_INPUT_CELLS",
    "calibrated_cells",
    "trial_outcomes",
    "cohort_moments",
    "CalibrationResult",
    "calibrate",
]

TARGETS_FILE = Path(__file__).with_name("calibration_targets.csv")
"""The calibration targets (see :func:`load_targets`)."""

OUTCOMES = {"EE FA": "ee_deg", "SA FA": "sa_deg", "SE FA": "se_deg", "Time": "time_s", "Trunk": "trunk_cm"}
"""Target measure -> column of :func:`trial_outcomes`."""

BOUNDS = {
    "elbow_deg": (60.0, 175.0),
    "elbow_subject_sd_deg": (0.0, 40.0),
    "time_s": (0.2, 5.0),
    "time_subject_log_sd": (0.0, 1.0),
    "swivel_deg": (-90.0, 150.0),
    "swivel_subject_sd_deg": (0.0, 90.0),
    "trunk_rotation_deg": (-20.0, 20.0),
    "trunk_rotation_subject_sd_deg": (0.0, 15.0),
    "trunk_cm": (0.0, 18.0),
    "trunk_subject_sd_cm": (0.0, 8.0),
    "compensation_weight": (0.0, 0.95),
}
"""Bounds of the parameters during the fit."""
TRUNK_ROTATION_BOUNDS = {"NC": (-10.0, 10.0), "FC": (-10.0, 10.0), "FCL": (-30.0, 0.0), "FIL": (0.0, 30.0)}
"""Trunk rotation per target: toward the side of a lateral target (never away from it), little to the centre ones."""
TRUNK_SPREAD_BOUNDS = {"stroke": (0.0, 8.0), "control": (0.0, 2.0)}
"""Subject SD of the trunk displacement per group, cm: controls barely use the trunk (thesis 3.7)."""


# ------------------------------------------------------------------------------------------------------- targets
def load_targets(path: str | Path | None = None) -> pd.DataFrame:
    """The calibration targets with their tolerance (column ``tolerance``, see :func:`tolerance`).

    Columns of the file: ``measure`` (EE FA, SA FA, SE FA, Time, Trunk), ``group`` (stroke, control, or
    "stroke - control" for a difference), ``target``, ``statistic`` (mean, SD, mean difference), ``value``, and for
    a published table cell its ``table_id, row, column`` in ``stgmm_lib/thesis/data/thesis_values.csv``, ``source``.
    """
    path = Path(path) if path is not None else TARGETS_FILE
    targets = pd.read_csv(path, dtype=str, keep_default_na=False)
    missing = {"measure", "group", "target", "statistic", "value", "table_id", "row", "column", "source"} - set(
        targets.columns)
    if missing:
        raise ValueError(f"{path}: missing columns {sorted(missing)}")
    unknown = sorted(set(targets["measure"]) - set(OUTCOMES))
    if unknown:
        raise ValueError(f"{path}: unknown measure(s) {unknown}; expected {sorted(OUTCOMES)}")
    targets["value"] = targets["value"].astype(float)
    targets["tolerance"] = tolerance(targets)
    return targets


def tolerance(targets: pd.DataFrame) -> np.ndarray:
    """Acceptance tolerance of each target (:func:`stgmm_lib.thesis.calibration_tolerance`): 15 % of its value, or a
    quarter of the published SD where a mean is smaller than its SD (near 0)."""
    sd = targets.set_index(["measure", "group", "target", "statistic"])["value"]
    out = np.empty(len(targets))
    for i, row in enumerate(targets.itertuples(index=False)):
        key = (row.measure, row.group, row.target, "SD")
        published_sd = float(sd.loc[key]) if row.statistic == "mean" and key in sd.index else None
        out[i] = calibration_tolerance(float(row.value), published_sd)[0]
    return out


GENERATOR_INPUT_CELLS = {
    "table_exclusions": [("control", "discarded_pct"), ("control", "task_failure_pct"),
                         ("stroke", "discarded_pct"), ("stroke", "task_failure_pct")],
}
"""Published cells the generator is set to directly (the discard and task-failure rates of thesis 3.7)."""


def calibrated_cells(table_id: str, path: str | Path | None = None) -> list[tuple[str, str]]:
    """The ``(row, column)`` cells of a published table that the synthetic cohort was fitted or set to (for the
    report's "calibrated" verdict)."""
    targets = load_targets(path)
    fitted = targets[targets["table_id"] == table_id]
    return list(zip(fitted["row"], fitted["column"])) + list(GENERATOR_INPUT_CELLS.get(table_id, []))


# ------------------------------------------------------------------------------------------------------- outcomes
@dataclass(frozen=True)
class _FastSubject:
    """The parameter-independent part of one subject's trials (see :class:`_FastCohort`)."""

    subject: object
    style: object
    trials: list
    draws: np.ndarray  # (M, len(POSTURE_DRAWS)) posture draws
    excluded: np.ndarray  # (M,) experimenter exclusions
    caught: np.ndarray  # (M,) trials with a spastic catch
    # (M,), (M,), (M, 2): what the elbow angle at the other joints' stop depends on besides the final elbow angle
    # (movements.elbow_at_stop): rest angle, the raising sub-movement's flexion, the elbow's progress (s1, s2)
    rest_elbow: np.ndarray
    raise_flex: np.ndarray
    stop_weights: np.ndarray
    rest_sternum: np.ndarray
    rest_forward: np.ndarray

    @classmethod
    def build(cls, subject, style, trials: list) -> "_FastSubject":
        index = np.array([(s - 1, t - 1) for s, t, _ in trials])
        reasons = [exclusion_reason(subject.group, subject.rng(700, s, t)) for s, t, _ in trials]
        plans = [trial_draws(subject, style, subject.rng(500, s, t), short_hold=reason.startswith("did not wait"))
                 for (s, t, _), reason in zip(trials, reasons)]
        rest = forward_kinematics(subject.geometry, {"elbow_extension": 170.0})
        return cls(subject, style, trials, posture_draws(subject)[index[:, 0], index[:, 1]],
                   np.array([bool(r) for r in reasons]), np.array([d.elbow_catch is not None for d in plans]),
                   np.array([d.rest["elbow_extension"] for d in plans]),
                   np.array([d.raise_flex_deg for d in plans]),
                   np.array([d.stop_progress() for d in plans]).reshape(-1, 2),
                   rest.positions[0, 4], rest.rotations[0, 4, :, 0])

    def restricted(self, target: str) -> "_FastSubject":
        """The same subject with only its trials to one target."""
        rows = np.array([t == target for _, _, t in self.trials])
        return _FastSubject(self.subject, self.style, [tr for tr, keep in zip(self.trials, rows) if keep],
                            self.draws[rows], self.excluded[rows], self.caught[rows], self.rest_elbow[rows],
                            self.raise_flex[rows], self.stop_weights[rows], self.rest_sternum, self.rest_forward)

    def outcomes(self, params: GeneratorParameters) -> pd.DataFrame:
        subject, trials = self.subject, self.trials
        targets = [target for _, _, target in trials]
        final = final_postures(params, subject, self.style, targets, self.draws)
        if self.caught.any():  # the shoulder as it is when the other joints stop (ReachPlan.shoulder_stop)
            elbow = elbow_at_stop(self.rest_elbow, final["elbow_extension"], self.raise_flex, self.stop_weights.T)
            caught = {k: np.asarray(v)[self.caught] for k, v in final.items()}
            aim = shoulder_at_stop(subject, caught, np.asarray(targets)[self.caught], elbow[self.caught])
            final["elbow_extension"] = elbow
            for k, v in aim.items():
                final[k] = final[k].copy()
                final[k][self.caught] = v
        pose = forward_kinematics(subject.geometry, {"elbow_extension": 170.0,
                                                     "trunk_flexion": final["trunk_flexion"],
                                                     "trunk_rotation": final["trunk_rotation"]})
        return pd.DataFrame({
            "subject": subject.row["subject_id"], "group": subject.group, "target": targets,
            "set": [s for s, _, _ in trials], "trial": [t for _, t, _ in trials], "excluded": self.excluded,
            "ee_deg": final["elbow_extension"], "sa_anatomical_deg": final["shoulder_abduction"],
            "se_anatomical_deg": final["shoulder_flexion"], "time_s": final["time_s"],
            "trunk_cm": (pose.positions[:, 4] - self.rest_sternum) @ self.rest_forward})


class _FastCohort:
    """The parameter-independent part of a cohort (subjects, styles, trials, draws, exclusions), kept for repeated
    evaluations of the planned outcomes: the trials' final postures, with the shoulder where it is when the other
    joints stop under a spastic catch (as at the offset of the 10 %-of-peak rule)."""

    def __init__(self, items: list[_FastSubject]) -> None:
        self.items = items

    @classmethod
    def build(cls, seed: int, trials_per_target: int, subjects=None) -> "_FastCohort":
        """The cohort of one seed (all 29 subjects, or ``subjects``)."""
        draws = cohort_draws(seed)
        ids = list(draws.all_subjects["subject_id"]) if subjects is None else list(subjects)
        items = []
        for sid in ids:
            subject, style = draws.subject(sid)
            items.append(_FastSubject.build(subject, style, draws.trials(subject, trials_per_target=trials_per_target)))
        return cls(items)

    def cell(self, group: str, target: str) -> "_FastCohort":
        """The cohort of one group's trials to one target."""
        return _FastCohort([item.restricted(target) for item in self.items if item.subject.group == group])

    def outcomes(self, params: GeneratorParameters) -> pd.DataFrame:
        """Per-trial planned outcomes (columns of :func:`trial_outcomes`)."""
        return pd.concat([item.outcomes(params) for item in self.items], ignore_index=True)


def _simulated_outcomes(params: GeneratorParameters, draws: CohortDraws, subject_id: str,
                        trials_per_target: int) -> list:
    subject, style = draws.subject(subject_id)
    trials = draws.trials(subject, trials_per_target=trials_per_target)
    out = []
    for (s, t, target), final in zip(trials, subject_finals(params, subject, style, trials)):
        reason, _, q, pose, (onset, _, offset), _ = simulate_reach(subject, style, final, s, t, target)
        sternum = pose.positions[:, 4]
        out.append({"subject": subject_id, "group": subject.group, "target": target, "set": s, "trial": t,
                    "excluded": bool(reason), "ee_deg": q["elbow_extension"][offset],
                    "sa_anatomical_deg": q["shoulder_abduction"][offset],
                    "se_anatomical_deg": q["shoulder_flexion"][offset], "time_s": (offset - onset) / FS_HZ,
                    "trunk_cm": float((sternum[offset] - sternum[0]) @ pose.rotations[0, 4, :, 0])})
    return out


def trial_outcomes(params: GeneratorParameters, *, seed: int = 0, trials_per_target: int = 10,
                   simulate: bool = False, subjects=None, n_jobs: int = 1) -> pd.DataFrame:
    """Per-trial outcomes of the cohort a parameter set generates (no files are written).

    Parameters
    ----------
    params : GeneratorParameters
    seed : int
        Cohort seed (as for :func:`data_synth.cohort.write_cohort`).
    trials_per_target : int
        Trials per target and set (10 in the protocol; fewer for a quicker look).
    simulate : bool
        False: the planned final posture and requested movement time of every trial (fast). True: simulate each
        reach and measure at the offset of the 10 %-of-peak rule on the noise-free forearm speed, as the ground
        truth does.
    subjects : sequence of str, optional
        Subject ids (default all 29).
    n_jobs : int
        Parallel workers (joblib) for ``simulate=True``.

    Returns
    -------
    pandas.DataFrame
        ``subject, group, target, set, trial, excluded`` (experimenter exclusion), ``ee_deg``,
        ``sa_anatomical_deg``, ``se_anatomical_deg`` (the kit's angles), ``sa_deg``, ``se_deg`` (the thesis's form),
        ``time_s``, ``trunk_cm``.
    """
    if simulate:
        draws = cohort_draws(seed)
        ids = list(draws.all_subjects["subject_id"]) if subjects is None else list(subjects)
        parts = Parallel(n_jobs=n_jobs)(delayed(_simulated_outcomes)(params, draws, sid, trials_per_target)
                                        for sid in ids)
        table = pd.DataFrame([row for part in parts for row in part])
    else:
        table = _FastCohort.build(seed, trials_per_target, subjects).outcomes(params)
    return _with_thesis_angles(table)


def _with_thesis_angles(table: pd.DataFrame) -> pd.DataFrame:
    table["sa_deg"] = thesis_shoulder_angle(table["sa_anatomical_deg"])
    table["se_deg"] = thesis_shoulder_angle(table["se_anatomical_deg"])
    return table


def cohort_moments(outcomes: pd.DataFrame, targets: pd.DataFrame) -> np.ndarray:
    """The cohort's value of every target (in the targets' order), computed as Table 1 is: the mean per subject over
    its trials that are not excluded, then the mean and SD (ddof 1) over the group's subjects."""
    kept = outcomes[~outcomes["excluded"]]
    means = kept.groupby(["group", "target", "subject"])[list(OUTCOMES.values())].mean()
    stats = {"mean": means.groupby(["group", "target"]).mean(), "SD": means.groupby(["group", "target"]).std()}
    values = np.empty(len(targets))
    for i, row in enumerate(targets.itertuples(index=False)):
        column = OUTCOMES[row.measure]
        if row.statistic == "mean difference":
            first, second = (g.strip() for g in row.group.split(" - "))
            values[i] = stats["mean"].loc[(first, row.target), column] - stats["mean"].loc[(second, row.target), column]
        else:
            values[i] = stats[row.statistic].loc[(row.group, row.target), column]
    return values


# ------------------------------------------------------------------------------------------------------- fit
@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    params : GeneratorParameters
        The fitted parameters.
    table : pandas.DataFrame
        The targets with ``simulated`` (full simulation, last outer iteration), ``distance`` (simulated - value)
        and ``within`` (|distance| <= tolerance).
    history : list of dict
        Per outer iteration: number of targets within tolerance, inner iterations, seconds.
    """

    params: GeneratorParameters
    table: pd.DataFrame
    history: list


BLOCKS: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = (
    (("EE FA",), ("elbow_deg", "elbow_subject_sd_deg")),
    (("Time",), ("time_s", "time_subject_log_sd")),
    (("Trunk",), ("trunk_cm",)),
    (("SA FA", "SE FA"), ("swivel_deg", "swivel_subject_sd_deg", "trunk_rotation_deg", "trunk_rotation_subject_sd_deg",
                          "trunk_subject_sd_cm", "compensation_weight")),
)
"""Measures and the parameters fitted to them: every parameter moves only the moments it is named for, so the fit
never trades one published quantity for another through a side effect (e.g. a smaller elbow angle for a wider spread
of shoulder angles). The shoulder block comes last, so it is fitted given the elbow and trunk."""
SHOULDER_GRID = {
    "swivel_deg": (-30.0, 0.0, 20.0, 40.0, 60.0, 90.0, 120.0, 150.0),
    "swivel_subject_sd_deg": (20.0, 40.0, 60.0, 80.0, 90.0),
    "trunk_subject_sd_cm": (0.5, 2.0, 5.0, 8.0),
    "compensation_weight": (0.0, 0.5, 0.8, 0.95),
}
"""Coarse grid of the shoulder block (values clipped to each cell's bounds) from which a cell that the local fit
leaves outside tolerance is restarted; the trunk rotation keeps its fitted mean and subject SD."""


def _sparsity(targets: pd.DataFrame, params: GeneratorParameters, names: tuple[str, ...]) -> csr_matrix:
    """Which of the parameters ``names`` each target depends on: those of its own group(s) and target."""
    cells = list(params.table.index)
    n_par = len(PARAMETER_NAMES)
    columns = [PARAMETER_NAMES.index(n) for n in names]
    pattern = lil_matrix((len(targets), len(cells) * n_par), dtype=int)
    for i, row in enumerate(targets.itertuples(index=False)):
        for group in (g.strip() for g in row.group.split(" - ")):
            j = cells.index((group, row.target))
            for c in columns:
                pattern[i, j * n_par + c] = 1
    return pattern.tocsr()


def _bounds(params: GeneratorParameters) -> tuple[np.ndarray, np.ndarray]:
    lower = np.tile([BOUNDS[n][0] for n in PARAMETER_NAMES], (len(params.table), 1))
    upper = np.tile([BOUNDS[n][1] for n in PARAMETER_NAMES], (len(params.table), 1))
    rotation, spread = PARAMETER_NAMES.index("trunk_rotation_deg"), PARAMETER_NAMES.index("trunk_subject_sd_cm")
    for i, (group, target) in enumerate(params.table.index):
        lower[i, rotation], upper[i, rotation] = TRUNK_ROTATION_BOUNDS[target]
        lower[i, spread], upper[i, spread] = TRUNK_SPREAD_BOUNDS[group]
    return lower.ravel(), upper.ravel()


def calibrate(start: GeneratorParameters | None = None, *, seed: int = 0, targets: pd.DataFrame | None = None,
              trials_per_target: int = 10, subjects=None, outer_iterations: int = 4, inner_max_nfev: int = 200,
              n_jobs: int = 1, progress: bool = True) -> CalibrationResult:
    """Fit the generator parameters to the targets (see the module docstring).

    Parameters
    ----------
    start : GeneratorParameters, optional
        Starting values (default: the shipped parameters).
    seed : int
        The cohort seed the moments are simulated with (common random numbers).
    targets : pandas.DataFrame, optional
        Output of :func:`load_targets` (default: the kit's targets).
    trials_per_target : int
        Trials per target and set of the simulated cohort (10 as in the protocol and the shipped cohort).
    subjects : sequence of str, optional
        Subjects of the simulated cohort (default all 29, as in the shipped cohort).
    outer_iterations : int
        Bias-correction iterations (each: one fast fit and one full simulation).
    inner_max_nfev : int
        Maximum moment evaluations of one fast fit.
    n_jobs : int
        Parallel workers of the full simulations.
    progress : bool
        Print one line per outer iteration.
    """
    params = start if start is not None else GeneratorParameters.load()
    targets = load_targets() if targets is None else targets
    value, tol = targets["value"].to_numpy(float), targets["tolerance"].to_numpy(float)
    cohort = _FastCohort.build(seed, trials_per_target, subjects)
    bias = np.zeros(len(targets))
    history, best = [], None
    for iteration in range(outer_iterations):
        start_time = time.perf_counter()
        # the grid restart needs the offset-minus-plan differences of a simulation
        params, nfev = _fit_planned(params, cohort, targets, value - bias, tol, inner_max_nfev,
                                    grid=iteration > 0, n_jobs=n_jobs)
        fast = cohort_moments(_with_thesis_angles(cohort.outcomes(params)), targets)
        simulated = cohort_moments(trial_outcomes(params, seed=seed, trials_per_target=trials_per_target,
                                                  subjects=subjects, simulate=True, n_jobs=n_jobs), targets)
        # damped update: the offset-minus-plan differences move with the parameters, and a full step oscillates
        bias = simulated - fast if iteration == 0 else 0.5 * (bias + simulated - fast)
        score = _score(simulated, value, tol)
        within = score[0]
        history.append({"iteration": iteration + 1, "within": within, "n_targets": len(targets),
                        "inner_evaluations": nfev, "seconds": time.perf_counter() - start_time})
        if progress:
            print(f"outer iteration {iteration + 1}: {within} of {len(targets)} targets within tolerance "
                  f"({nfev} fast evaluations, {history[-1]['seconds']:.0f} s)", flush=True)
        if best is None or score > best[0]:
            best = (score, params, simulated)
        if within == len(targets):
            break
    _, params, simulated = best
    table = targets.assign(simulated=simulated, distance=simulated - value,
                           within=np.abs(simulated - value) <= tol)
    return CalibrationResult(params, table, history)


def _fit_planned(params: GeneratorParameters, cohort: _FastCohort, targets: pd.DataFrame, goal: np.ndarray,
                 tol: np.ndarray, max_nfev: int, *, grid: bool = False, n_jobs: int = 1
                 ) -> tuple[GeneratorParameters, int]:
    """One inner fit, block by block (:data:`BLOCKS`): the parameters whose planned moments are nearest ``goal`` (in
    tolerances), and the number of moment evaluations. ``grid``: first restart the shoulder block of every cell
    outside tolerance from the best point of :data:`SHOULDER_GRID`."""
    nfev = 0
    for measures, names in BLOCKS:
        rows = targets["measure"].isin(measures).to_numpy()
        if not rows.any():
            continue
        if grid and set(names) >= set(SHOULDER_GRID):
            params, n = _restart_from_grid(params, cohort, targets[rows], goal[rows], tol[rows], n_jobs)
            nfev += n
        params, n = _fit_block(params, cohort, targets[rows], goal[rows], tol[rows], names, max_nfev)
        nfev += n
    return params, nfev


def _cells(targets: pd.DataFrame) -> dict[tuple[str, str], np.ndarray]:
    """Per (group, target) cell of the parameters, the rows of the targets that depend on it (a difference between
    groups depends on both)."""
    out: dict[tuple[str, str], list[int]] = {}
    for i, (groups, target) in enumerate(zip(targets["group"], targets["target"])):
        for group in (g.strip() for g in groups.split(" - ")):
            out.setdefault((group, target), []).append(i)
    return {cell: np.array(rows) for cell, rows in out.items()}


def _score(moments: np.ndarray, goal: np.ndarray, tol: np.ndarray) -> tuple[int, float]:
    """Targets within tolerance, then closeness (minus the squared distances in tolerances, each capped at 9)."""
    r = (moments - goal) / tol
    return int(np.sum(np.abs(r) <= 1.0)), -float(np.sum(np.minimum(r**2, 9.0)))


def _grid_scores(cohort: _FastCohort, params: GeneratorParameters, cell: tuple[str, str], points: list,
                 targets: pd.DataFrame, goal: np.ndarray, tol: np.ndarray) -> list[tuple[int, float]]:
    table = params.table.copy()
    scores = []
    for point in points:
        table.loc[cell, list(SHOULDER_GRID)] = point
        moments = cohort_moments(_with_thesis_angles(cohort.outcomes(GeneratorParameters(table))), targets)
        scores.append(_score(moments, goal, tol))
    return scores


def _restart_from_grid(params: GeneratorParameters, cohort: _FastCohort, targets: pd.DataFrame, goal: np.ndarray,
                       tol: np.ndarray, n_jobs: int) -> tuple[GeneratorParameters, int]:
    """Per cell with a target outside tolerance, the point of :data:`SHOULDER_GRID` with the best :func:`_score`,
    where it beats the cell's current parameters."""
    lower, upper = (bound.reshape(len(params.table), -1) for bound in _bounds(params))
    columns = [PARAMETER_NAMES.index(n) for n in SHOULDER_GRID]
    moments = cohort_moments(_with_thesis_angles(cohort.outcomes(params)), targets)
    table, nfev = params.table.copy(), 1
    for cell, rows in _cells(targets).items():
        current = _score(moments[rows], goal[rows], tol[rows])
        if current[0] == len(rows):
            continue
        i = params.table.index.get_loc(cell)
        axes = [np.unique(np.clip(values, lower[i, c], upper[i, c])) for values, c in zip(SHOULDER_GRID.values(),
                                                                                         columns)]
        points = [tuple(p) for p in itertools.product(*axes)]
        chunks = [points[k::max(n_jobs, 1)] for k in range(max(n_jobs, 1))]
        sub = cohort.cell(*cell)
        parts = Parallel(n_jobs=n_jobs)(delayed(_grid_scores)(sub, params, cell, chunk, targets.iloc[rows],
                                                              goal[rows], tol[rows]) for chunk in chunks)
        scored = [(score, point) for chunk, part in zip(chunks, parts) for point, score in zip(chunk, part)]
        nfev += len(scored)
        score, point = max(scored, key=lambda item: item[0])
        if score > current:
            table.loc[cell, list(SHOULDER_GRID)] = point
    return GeneratorParameters(table), nfev


def _fit_block(params: GeneratorParameters, cohort: _FastCohort, targets: pd.DataFrame, goal: np.ndarray,
               tol: np.ndarray, names: tuple[str, ...], max_nfev: int) -> tuple[GeneratorParameters, int]:
    """Robust least squares (Cauchy loss on the distances in tolerances, so that a target out of reach does not pull
    the others out) over the parameters ``names`` of the cells the targets belong to, the others fixed; a cell keeps
    its starting parameters where the fit leaves fewer of its targets within tolerance (:func:`_score`)."""
    lower, upper = _bounds(params)
    sparsity = _sparsity(targets, params, names)
    active = np.flatnonzero(np.asarray(sparsity.sum(axis=0)).ravel() > 0)
    theta = np.clip(params.as_vector(), lower, upper)

    def moments_of(vector: np.ndarray) -> np.ndarray:
        return cohort_moments(_with_thesis_angles(cohort.outcomes(params.from_vector(vector))), targets)

    def residuals(free: np.ndarray) -> np.ndarray:
        full = theta.copy()
        full[active] = free
        return (moments_of(full) - goal) / tol

    fit = least_squares(residuals, theta[active], bounds=(lower[active], upper[active]),
                        jac_sparsity=sparsity[:, active], diff_step=1e-3, x_scale="jac", max_nfev=max_nfev,
                        loss="cauchy", f_scale=1.0)
    fitted = theta.copy()
    fitted[active] = fit.x
    fitted = np.where(np.isclose(fitted, lower, atol=1e-6), lower, fitted)  # least_squares keeps off the bounds
    before, after = moments_of(theta), moments_of(fitted)
    start, result = params.table.copy(), params.from_vector(fitted).table
    for cell, rows in _cells(targets).items():
        if _score(after[rows], goal[rows], tol[rows]) >= _score(before[rows], goal[rows], tol[rows]):
            start.loc[cell] = result.loc[cell]
    return GeneratorParameters(start), int(fit.nfev) + 2
