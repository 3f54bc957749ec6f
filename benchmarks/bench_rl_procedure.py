"""Robot adaptation procedures (thesis 4.2): one compiled call per procedure beside the per-trial loop it replaced.

Run by hand: ``python benchmarks/bench_rl_procedure.py [--runs N] [--max-steps N]``.

For goals B1, A2 and B2 of a 60-point unadapted reach (the small case of ``tests/test_rl_procedure_kernel.py``),
Dynamic_AS and Static_AS under the kit's default reading, runs 1..N, go through the per-trial loop
(``per_trial_reference.py``: a compiled call per learning trial and one per greedy check, driven from Python) and
through :func:`stgmm_lib.rl.run_dynamic_as` / :func:`stgmm_lib.rl.run_static_as` (the whole procedure in one
compiled call), alternating, in this process. Both must give the same trials and learning curves to the last bit,
which is checked before a time is printed. Printed: CPU seconds of both (``time.process_time``, one thread), µs
per trial and their ratio. Timings on a shared machine are noisy: compare the ratio, measured side by side.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import per_trial_reference  # noqa: E402

from stgmm_lib.rl import JIT_ENABLED, PLAIN_REASON, run_dynamic_as, run_static_as  # noqa: E402
from stgmm_lib.rl.adaptation import AdaptationResult, AdaptationTask  # noqa: E402
from stgmm_lib.rl.experiment import flange_position  # noqa: E402
from stgmm_lib.rl.settings import THESIS_TABLE_2_MOC, start_return  # noqa: E402
from stgmm_lib.robot import LEARNING_GOALS, RV2F  # noqa: E402

GOALS = ("B1", "A2", "B2")
NON_PRINCIPAL = (0, 3, 5)
MAX_TRIALS = 2500


def task_for(goal: str, max_steps: int) -> AdaptationTask:
    robot = RV2F()
    trajectory = np.linspace(robot.home, robot.ik(LEARNING_GOALS["A1"], orientation="down"), 60)
    return AdaptationTask(trajectory, LEARNING_GOALS[goal], flange_position, robot.joint_limits, name=goal,
                          max_steps=max_steps)


def arguments(task: AdaptationTask, algorithm: str, run: int) -> dict:
    """The default reading (as in the stored test cases), with seeds of their own per run."""
    q0 = start_return(task.start_distance_mm, 0.9)
    common = dict(initial_joints=NON_PRINCIPAL, trace="accumulating", initial_value=q0, max_trials=MAX_TRIALS,
                  random_state=np.random.SeedSequence([0, run, 1]),
                  greedy_random_state=np.random.SeedSequence([0, run, 2]))
    if algorithm == "Static_AS":
        return dict(common, abort_after=300)
    return dict(common, moc=THESIS_TABLE_2_MOC, value_unit_mm=task.start_distance_mm, epsilon_timing="per_step",
                epsilon_floor_share=0.1, order=(1, 4, 2), added_joint_value="learned", window=40)


def same(a: AdaptationResult, b: AdaptationResult) -> bool:
    return (a.trials == b.trials and a.converged == b.converged and a.events == b.events
            and all(np.array_equal(getattr(a, name), getattr(b, name))
                    for name in ("returns", "steps", "end_errors", "epsilons", "n_active", "offset_rad")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=3, help="runs per goal and algorithm")
    parser.add_argument("--max-steps", type=int, default=50, help="actions per trial at most")
    args = parser.parse_args()
    if not JIT_ENABLED:
        raise SystemExit(f"the kernels are not compiled ({PLAIN_REASON}); this benchmark compares compiled loops")
    paths = {"Dynamic_AS": (per_trial_reference.run_dynamic_as, run_dynamic_as),
             "Static_AS": (per_trial_reference.run_static_as, run_static_as)}
    warm = task_for("A2", args.max_steps)
    for algorithm, pair in paths.items():  # compile, or load the cached machine code
        for function in pair:
            function(warm, **dict(arguments(warm, algorithm, 1), max_trials=2))
    print(f"{'goal':>4} {'algorithm':>10} | {'trials':>7} | {'CPU s per-trial loop':>20} {'CPU s compiled':>14} "
          f"{'ratio':>6}   ({args.runs} runs, at most {args.max_steps} actions per trial)")
    total_old, total_new, total_trials = 0.0, 0.0, 0
    for goal in GOALS:
        task = task_for(goal, args.max_steps)
        for algorithm, (old_path, new_path) in paths.items():
            old_s, new_s, trials = 0.0, 0.0, 0
            for run in range(1, args.runs + 1):
                start = time.process_time()
                old = old_path(task, **arguments(task, algorithm, run))
                old_s += time.process_time() - start
                start = time.process_time()
                new = new_path(task, **arguments(task, algorithm, run))
                new_s += time.process_time() - start
                if not same(old, new):
                    raise SystemExit(f"{goal} {algorithm} run {run}: the compiled procedure differs")
                trials += new.trials
            total_old, total_new, total_trials = total_old + old_s, total_new + new_s, total_trials + trials
            print(f"{goal:>4} {algorithm:>10} | {trials:>7d} | {old_s:>20.2f} {new_s:>14.2f} {old_s / new_s:>6.2f}")
    print(f"all: {total_trials} trials, {total_old / total_trials * 1e6:.0f} us per trial per-trial loop, "
          f"{total_new / total_trials * 1e6:.0f} us compiled; ratio {total_old / total_new:.2f}")


if __name__ == "__main__":
    main()
