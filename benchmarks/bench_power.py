"""The cost of a power simulation: one replicate of the chapter-3 mixed model, and the stage-1 pool per subject.

Run by hand:  nice .venv/bin/python benchmarks/bench_power.py [--reps 20] [--sizes 4 8 16 32 48] [--pool]

For every size (subjects per group, four targets, 10 % missing rows) a replicate of ``y ~ group * target`` is fitted
by ``fit_lmm`` and tested under Satterthwaite and Kenward-Roger, two ways, one after the other in this process:

* ``statsmodels start``: ``fit_lmm`` as notebook 05 calls it (statsmodels' MixedLM estimate starts the REML search);
* ``given start``: ``fit_lmm(..., start=theta)`` as ``LmmDesign.analyse`` calls it (the true variance ratio).

Both must give the same p-values (checked to 1e-8). Printed: CPU seconds per replicate (median over ``--reps``
replicates, process time, so the load of a shared machine matters less than for wall time) and their ratio.
``--pool`` also writes a small pool (3 arms of 4 subjects with stroke, 4 controls, 4 trials per target) through
the batch and the ST-GMMs of notebook 09 and prints the CPU seconds per subject.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import warnings

import numpy as np

from stgmm_lib.stats import LmmDesign, SingularFitWarning, analyse_lmm


def _replicate_costs(design: LmmDesign, n: int, reps: int) -> tuple[float, float]:
    rng = np.random.default_rng(n)
    costs = {"statsmodels": [], "given": []}
    for _ in range(reps):
        frame = design.simulate(n, 0.5, rng)
        results = {}
        for name, start in (("statsmodels", None), ("given", design.sigma_subject / design.sigma_residual)):
            t0 = time.process_time()
            results[name] = analyse_lmm(frame, design.formula, design.term, start=start)
            costs[name].append(time.process_time() - t0)
        for method, (p, _) in results["given"]["tests"].items():
            assert np.isclose(p, results["statsmodels"]["tests"][method][0], rtol=1e-8, atol=1e-12), method
    return statistics.median(costs["statsmodels"]), statistics.median(costs["given"])


def _pool_cost() -> float:
    from data_synth.effects import planted_effect
    from data_synth.movements import GeneratorParameters
    from stgmm_lib.stroke import DEFAULT_READING, prepare_points, run_kld_analysis
    from stgmm_lib.workflow import pipeline_pool

    params = GeneratorParameters.load()
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.process_time()
        pool = pipeline_pool(cache, arms={"a": None, "b": None, "planted": planted_effect(params, 1.0)}, n_per_arm=4,
                             n_reference=4, trials_per_target=4, chunk_size=4, n_jobs=1, progress=False)
        reading = DEFAULT_READING.replace(k_range=tuple(range(2, 7)))
        run_kld_analysis(prepare_points(pool.segments, reading), reading=reading, joints=["EE"], mc_samples=0,
                         n_jobs=1, progress=False)
        return (time.process_time() - t0) / pool.subjects["subject"].nunique()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 16, 32, 48])
    parser.add_argument("--pool", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", SingularFitWarning)  # small designs often have a subject SD of 0: expected here
    design = LmmDesign(targets=("NC", "FC", "FCL", "FIL"), baseline=(3.0, 4.0, 4.5, 3.5), profile=(1.0,) * 4,
                       sigma_subject=1.0, sigma_residual=2.0, missing=0.1)
    print(f"load average {os.getloadavg()[0]:.1f}; CPU s per replicate (fit and both df methods), median of {args.reps}")
    print(f"{'n per group':>12} {'statsmodels start':>18} {'given start':>12} {'ratio':>6}")
    for n in args.sizes:
        slow, fast = _replicate_costs(design, n, args.reps)
        print(f"{n:>12} {slow:>18.3f} {fast:>12.3f} {slow / fast:>6.1f}")
    if args.pool:
        print(f"stage-1 pool: {_pool_cost():.2f} CPU s per subject (write, batch, four EE fits with K = 2..6)")


if __name__ == "__main__":
    main()
