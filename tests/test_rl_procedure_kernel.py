"""The compiled procedure gives exactly the results of the per-trial loop it replaced.

``data/rl_procedures_before_compiled.csv`` holds the outcome of every case below as the kit computed it with one
compiled call per trial and one per greedy check, driven from Python (written by running this file as a script
before the procedure was compiled as a whole). Every case is run again and must match to the last bit: trials,
convergence, the learned offset and its error, the action-space changes with the trial they happened after, and
digests of the learning curves (returns, steps, end errors, ε and the size of the action space per trial).

The cases cover both algorithms under the kit's default reading and the variants of the sensitivity table
(replacing traces, zero Q0, ε once per trial, added joints at Q0, one greedy success, the greedy checks on the
learning stream), Static_AS aborts, every Dynamic_AS expansion, and procedures that give up.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.rl.adaptation import AdaptationTask, run_dynamic_as, run_static_as
from stgmm_lib.rl.experiment import flange_position
from stgmm_lib.rl.settings import THESIS_TABLE_2_MOC, start_return
from stgmm_lib.robot import LEARNING_GOALS, RV2F

REFERENCE = Path(__file__).parent / "data" / "rl_procedures_before_compiled.csv"
NON_PRINCIPAL = (0, 3, 5)
COLUMNS = ["case", "goal", "algorithm", "run", "trials", "converged", "final_error_mm", "offset_rad", "events",
           "curves"]


def _trajectory(n_points: int) -> np.ndarray:
    robot = RV2F()
    return np.linspace(robot.home, robot.ik(LEARNING_GOALS["A1"], orientation="down"), n_points)


def _task(goal, *, max_steps: int, n_points: int = 60, **kwargs) -> AdaptationTask:
    target = LEARNING_GOALS[goal] if isinstance(goal, str) else np.asarray(goal, dtype=float)
    return AdaptationTask(_trajectory(n_points), target, flange_position, RV2F().joint_limits,
                          name=goal if isinstance(goal, str) else "far", max_steps=max_steps, **kwargs)


def _dynamic_default(task: AdaptationTask) -> dict:
    d0 = task.start_distance_mm
    return dict(moc=THESIS_TABLE_2_MOC, initial_value=start_return(d0, 0.9), value_unit_mm=d0,
                epsilon_timing="per_step", epsilon_floor_share=0.1, order=(1, 4, 2), added_joint_value="learned",
                trace="accumulating")


def _static_default(task: AdaptationTask) -> dict:
    return dict(initial_value=start_return(task.start_distance_mm, 0.9), trace="accumulating")


PREVIOUS = dict(trace="replacing", initial_value=0.0)
PREVIOUS_DYNAMIC = dict(PREVIOUS, moc=THESIS_TABLE_2_MOC, value_unit_mm=1000.0, epsilon_timing="per_trial",
                        epsilon_floor_share=0.0, added_joint_value="initial")


MAX_TRIALS = 2500
"""A procedure gives up here (the small case's default reading needs up to 20 000 trials on B2)."""


def cases():
    """``(case, goal, algorithm, run, task, keyword arguments)`` of every procedure of the reference."""
    out = []
    for goal in ("B1", "A2", "B2"):
        task = _task(goal, max_steps=50)
        for run in (1, 2, 3):
            seeds = dict(random_state=np.random.SeedSequence([0, run, 1]),
                         greedy_random_state=np.random.SeedSequence([0, run, 2]), max_trials=MAX_TRIALS)
            out.append(("default", goal, "Dynamic_AS", run, task, dict(_dynamic_default(task), window=40, **seeds)))
            out.append(("default", goal, "Static_AS", run, task, dict(_static_default(task), abort_after=300, **seeds)))
            shared = dict(random_state=np.random.SeedSequence([1, run]), max_trials=MAX_TRIALS)  # greedy checks read the same stream
            out.append(("previous", goal, "Dynamic_AS", run, task, dict(PREVIOUS_DYNAMIC, window=40, **shared)))
            out.append(("previous", goal, "Static_AS", run, task, dict(PREVIOUS, abort_after=300, **shared)))
    for goal in ("B1", "A2"):
        task = _task(goal, max_steps=50)
        one_success = _task(goal, max_steps=50, stable_trials=1)
        for run in (1, 2):
            seeds = dict(random_state=np.random.SeedSequence([2, run]), greedy_random_state=run, max_trials=MAX_TRIALS)
            variants = {
                "replacing per-trial": (task, dict(_dynamic_default(task), trace="replacing", epsilon_timing="per_trial")),
                "added at Q0": (task, dict(_dynamic_default(task), added_joint_value="initial")),
                "one greedy success": (one_success, _dynamic_default(one_success)),
            }
            for name, (variant_task, arguments) in variants.items():
                out.append((name, goal, "Dynamic_AS", run, variant_task, dict(arguments, window=40, **seeds)))
            out.append(("one greedy success", goal, "Static_AS", run, one_success,
                        dict(_static_default(one_success), abort_after=300, **seeds)))
    far = _task([2000.0, 0.0, 0.0], max_steps=5)
    for run in (1, 2):
        seeds = dict(random_state=run, greedy_random_state=10 + run)
        out.append(("gives up", "far", "Dynamic_AS", run, far,
                    dict(_dynamic_default(far), window=20, max_trials=300, **seeds)))
        out.append(("gives up", "far", "Static_AS", run, far,
                    dict(_static_default(far), abort_after=40, max_trials=300, **seeds)))
    for goal in ("C1", "A2"):
        task = _task(goal, max_steps=200)
        seeds = dict(random_state=np.random.SeedSequence([3, 1]), greedy_random_state=np.random.SeedSequence([3, 2]),
                     max_trials=MAX_TRIALS)
        out.append(("200 steps", goal, "Dynamic_AS", 1, task, dict(_dynamic_default(task), **seeds)))
        out.append(("200 steps", goal, "Static_AS", 1, task, dict(_static_default(task), abort_after=500, **seeds)))
    return out


def _digest(*arrays: np.ndarray) -> str:
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()[:20]


def run_case(goal, algorithm, task, arguments) -> dict:
    """One procedure as a row of the reference (floats as exact hexadecimal strings)."""
    runner = run_dynamic_as if algorithm == "Dynamic_AS" else run_static_as
    result = runner(task, initial_joints=NON_PRINCIPAL, **arguments)
    curves = _digest(result.returns, result.steps.astype(np.int64), result.end_errors, result.epsilons,
                     result.n_active.astype(np.int64))
    return {"trials": int(result.trials), "converged": bool(result.converged),
            "final_error_mm": float(result.final_error_mm).hex(),
            "offset_rad": " ".join(float(v).hex() for v in result.offset_rad),
            "events": "; ".join(f"{trial}: {text}" for trial, text in result.events), "curves": curves}


def reference_table() -> pd.DataFrame:
    rows = [{"case": name, "goal": goal, "algorithm": algorithm, "run": run, **run_case(goal, algorithm, task, kw)}
            for name, goal, algorithm, run, task, kw in cases()]
    return pd.DataFrame(rows, columns=COLUMNS)


@pytest.fixture(scope="module")
def reference():
    return pd.read_csv(REFERENCE, keep_default_na=False, dtype={"events": str})


def test_reference_covers_aborts_expansions_and_failures(reference):
    assert len(reference) == len(cases())
    assert reference["events"].str.contains("abort and restart").any()
    assert reference["events"].str.contains("J3 added").any()
    assert (~reference["converged"]).any() and reference["converged"].sum() > 40


@pytest.mark.parametrize("index", range(len(cases())))
def test_procedure_matches_the_per_trial_loop_bit_for_bit(reference, index):
    name, goal, algorithm, run, task, arguments = cases()[index]
    expected = reference.iloc[index]
    assert (expected["case"], expected["goal"], expected["algorithm"], expected["run"]) == (name, goal, algorithm, run)
    got = run_case(goal, algorithm, task, arguments)
    assert got == {key: expected[key] for key in got}


if __name__ == "__main__":
    if "--write-reference" not in sys.argv:
        sys.exit(f"usage: python {Path(__file__).name} --write-reference  (writes {REFERENCE.name})")
    table = reference_table()
    table.to_csv(REFERENCE, index=False)
    print(table.groupby(["case", "algorithm"])["trials"].describe().round(1).to_string())
