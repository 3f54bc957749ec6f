"""Time the chapter-3 model sweep and KLD scoring: cold vs warm cache, 1 vs 2 workers, and the mixed models.

Run by hand:  nice .venv/bin/python benchmarks/bench_ch3_kld.py --out OUT_DIR [--n-jobs 1 2] [--quick]
                                     [--reading cohort-scale]

OUT_DIR must hold the chapter-3 tables of notebook 02 (``OUT_DIR/data/ch3_segments.csv.gz``); they are computed
(synthetic cohort) if missing. The reading (``stgmm_lib.stroke.READINGS``, default the kit's) makes the points. Prints, side by side per worker count, the wall-clock time of a cold sweep (empty
cache), a warm sweep (everything loaded from the cache) and of fitting all mixed models of notebook 05.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from stgmm_lib.stroke import (
    DEFAULT_READING,
    fit_ch3_models,
    floor_subjects,
    get_reading,
    prepare_points,
    run_kld_analysis,
    subject_target_table,
    sweep_settings,
)
from stgmm_lib.workflow import load_ch3_tables


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--n-jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--reading", default=DEFAULT_READING.name)
    args = parser.parse_args()

    segments, measures, subjects = load_ch3_tables(None, args.out, quick=args.quick, progress=False)
    reading = get_reading(args.reading).for_mode(args.quick)
    points = prepare_points(segments, reading)
    settings = sweep_settings(args.quick)
    floor = floor_subjects(points, settings["floor_per_group"])
    rows = []
    for n_jobs in args.n_jobs:
        with tempfile.TemporaryDirectory() as cache:
            times = {}
            for label in ("cold", "warm"):
                start = time.perf_counter()
                run = run_kld_analysis(points, reading=reading, mc_samples=settings["mc_samples"],
                                       floor_subjects=floor, n_jobs=n_jobs, cache_dir=cache, progress=False)
                times[label] = (time.perf_counter() - start, run.n_fitted, run.n_cached)
        start = time.perf_counter()
        table = subject_target_table(run.scores, measures, subjects)
        fit_ch3_models(table)
        rows.append((n_jobs, times["cold"], times["warm"], time.perf_counter() - start))

    print(f"{'n_jobs':>6} | {'cold sweep (s)':>14} {'fitted':>7} | {'warm sweep (s)':>14} {'cached':>7} | "
          f"{'mixed models (s)':>16}")
    for n_jobs, cold, warm, lmm in rows:
        print(f"{n_jobs:>6} | {cold[0]:>14.1f} {cold[1]:>7d} | {warm[0]:>14.1f} {warm[2]:>7d} | {lmm:>16.1f}")


if __name__ == "__main__":
    main()
