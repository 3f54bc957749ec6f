"""Wall-clock time of the robot adaptation experiment (thesis 4.3), full and quick, beside the requirements.

Run by hand: ``python benchmarks/bench_rl_experiment.py [--quick-only] [--n-jobs N]``. Prints the time of the full
experiment (5 goals x 2 algorithms x 10 runs, every learned trajectory executed in PyBullet) and of the quick
configuration used by notebook 07, the mean trials per goal and algorithm beside the thesis's Table B4.1 means, and
how many procedures converged and reached their goal in PyBullet.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from stgmm_lib.rl import GOAL_ORDER, ExperimentSetup, run_experiment
from stgmm_lib.thesis import load_thesis_rl_trials
from stgmm_lib.workflow import load_or_build_skill_model

QUICK = {"goals": ("B1", "A2"), "n_runs": 2}
LIMITS_S = {"full": 600.0, "quick": 60.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick-only", action="store_true")
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        setup = ExperimentSetup.from_skill_model(load_or_build_skill_model(folder, seed=0))
    configs = {"quick": QUICK} if args.quick_only else {"quick": QUICK, "full": {"goals": GOAL_ORDER, "n_runs": 10}}
    thesis = load_thesis_rl_trials().groupby(["learning_goal", "algorithm"])["trials"].mean().unstack()
    for name, config in configs.items():
        start = time.perf_counter()
        results = run_experiment(seed=0, n_jobs=args.n_jobs, setup=setup, **config)
        elapsed = time.perf_counter() - start
        print(f"\n{name}: {len(results)} procedures in {elapsed:.1f} s with n_jobs={args.n_jobs} "
              f"(required < {LIMITS_S[name]:.0f} s); converged {int(results['converged'].sum())}/{len(results)}, "
              f"PyBullet reached goal {int(results['pybullet_reached'].sum())}/{len(results)}")
        means = results.groupby(["goal", "algorithm"])["trials"].mean().unstack()
        side = means.join(thesis.add_suffix(" (thesis)")).reindex([g for g in GOAL_ORDER if g in means.index])
        print(side.round(1).to_string())


if __name__ == "__main__":
    main()
