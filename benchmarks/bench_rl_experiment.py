"""The robot adaptation experiment (thesis 4.3): time per SARSA step, old numpy path beside the kernel, and wall time.

Run by hand: ``python benchmarks/bench_rl_experiment.py [--runs N] [--experiment {none,quick,full}] [--n-jobs N]``.

1. Per step: the learning procedures of goal A2 (Dynamic_AS and Static_AS, runs 1..N, no PyBullet) go through the
   numpy learner the kit had before (``numpy_reference.py``: a Python call per step, kinematics cached per lattice
   point) and through the compiled kernel (one call per trial and one per greedy check), one after the other in
   this process. Printed: wall time / SARSA steps (greedy check rollouts included in the time, not in the count) of
   both and their ratio (the requirement is >= 10), and the trials of both.
2. With ``--experiment``: the wall time of the quick configuration of notebook 07 (goals B1, A2 x 2 runs) or of the
   full experiment (5 goals x 2 algorithms x 10 runs, every learned trajectory executed in PyBullet) with the
   kernel, the mean trials per goal and algorithm beside the thesis's Table B4.1 means, and how many procedures
   converged and reached their goal in PyBullet.

Timings on a shared machine are noisy: compare the ratio, measured side by side.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import numpy_reference

from stgmm_lib.rl import (
    GOAL_ORDER,
    THESIS_PARAMETERS,
    JIT_ENABLED,
    PLAIN_REASON,
    ExperimentSetup,
    kernel_cache_dir,
    procedure_seed,
    run_dynamic_as,
    run_experiment,
    run_static_as,
)
from stgmm_lib.thesis import load_thesis_rl_trials
from stgmm_lib.workflow import load_or_build_skill_model

CONFIGS = {"quick": {"goals": ("B1", "A2"), "n_runs": 2}, "full": {"goals": GOAL_ORDER, "n_runs": 10}}
LIMITS_S = {"full": 600.0, "quick": 60.0}


def per_step(setup: ExperimentSetup, goal: str, n_runs: int) -> None:
    task = setup.task(goal)
    p = THESIS_PARAMETERS
    start = time.perf_counter()
    run_dynamic_as(task, initial_joints=setup.non_principal, moc=setup.moc, random_state=0, max_trials=1)
    print(f"kernel compiled: {JIT_ENABLED} ({PLAIN_REASON or 'numba'}); first call "
          f"(compilation or loading the cache {kernel_cache_dir()}): {time.perf_counter() - start:.1f} s")
    old_trials, new_trials, old_steps, new_steps, old_s, new_s = [], [], 0, 0, 0.0, 0.0
    for algorithm in ("Dynamic_AS", "Static_AS"):
        for run in range(1, n_runs + 1):
            seed = np.random.default_rng(procedure_seed(0, goal, algorithm, run))
            start = time.perf_counter()
            if algorithm == "Dynamic_AS":
                trials, _, steps = numpy_reference.run_dynamic_as(task, initial_joints=setup.non_principal,
                                                                  moc=setup.moc, random_state=seed)
            else:
                trials, _, steps = numpy_reference.run_static_as(task, initial_joints=setup.non_principal,
                                                                 random_state=seed)
            old_s += time.perf_counter() - start
            old_trials.append(f"{algorithm[0]}{run}: {trials}")
            old_steps += steps
            seed = np.random.default_rng(procedure_seed(0, goal, algorithm, run))
            start = time.perf_counter()
            if algorithm == "Dynamic_AS":
                result = run_dynamic_as(task, initial_joints=setup.non_principal, moc=setup.moc, random_state=seed,
                                        delta=p["delta"], window=int(p["C"]), band=p["C"])
            else:
                result = run_static_as(task, initial_joints=setup.non_principal, random_state=seed,
                                       epsilon=p["static_epsilon"], abort_after=p["abort_after"])
            new_s += time.perf_counter() - start
            new_trials.append(f"{algorithm[0]}{run}: {result.trials}")
            new_steps += int(result.steps.sum())
    old_us, new_us = old_s / old_steps * 1e6, new_s / new_steps * 1e6
    print(f"goal {goal}, Dynamic_AS and Static_AS x {n_runs} run(s), no PyBullet:")
    print(f"  old numpy path: {old_steps:>8d} SARSA steps in {old_s:7.1f} s = {old_us:6.2f} us/step; trials "
          + ", ".join(old_trials))
    print(f"  compiled kernel: {new_steps:>7d} SARSA steps in {new_s:7.1f} s = {new_us:6.2f} us/step; trials "
          + ", ".join(new_trials))
    print(f"  ratio old/new per step: {old_us / new_us:.1f} (required >= 10)")


def experiment(setup: ExperimentSetup, name: str, n_jobs: int) -> None:
    thesis = load_thesis_rl_trials().groupby(["learning_goal", "algorithm"])["trials"].mean().unstack()
    start = time.perf_counter()
    results = run_experiment(seed=0, n_jobs=n_jobs, setup=setup, **CONFIGS[name])
    elapsed = time.perf_counter() - start
    print(f"\n{name}: {len(results)} procedures in {elapsed:.1f} s with n_jobs={n_jobs} "
          f"(required < {LIMITS_S[name]:.0f} s); converged {int(results['converged'].sum())}/{len(results)}, "
          f"PyBullet reached goal {int(results['pybullet_reached'].sum())}/{len(results)}")
    means = results.groupby(["goal", "algorithm"])["trials"].mean().unstack()
    side = means.join(thesis.add_suffix(" (thesis)")).reindex([g for g in GOAL_ORDER if g in means.index])
    print(side.round(1).to_string())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=1, help="runs per algorithm of the per-step comparison")
    parser.add_argument("--experiment", choices=("none", "quick", "full"), default="none")
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        setup = ExperimentSetup.from_skill_model(load_or_build_skill_model(folder, seed=0))
    per_step(setup, "A2", args.runs)
    if args.experiment != "none":
        experiment(setup, args.experiment, args.n_jobs)


if __name__ == "__main__":
    main()
