"""Time the synthetic chapter-3 cohort generation and the batch step on it (requirement: < 3 min on 2 cores).

Run by hand:  nice .venv/bin/python benchmarks/bench_ch3_batch.py [--n-jobs 1 2] [--subjects S01 C01 ...] [--keep DIR]

Prints the wall-clock time of each stage for each worker count, side by side, and the segmentation accuracy against
the cohort's ground truth.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from data_synth.cohort import write_cohort
from data_synth.ground_truth import read_trials
from stgmm_lib.stroke import (
    exclusion_summary,
    name_repair_check,
    process_dataset,
    read_dataset_tables,
    read_name_truth,
    segmentation_accuracy,
    segmentation_errors,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--subjects", nargs="*", default=None, help="default: all 29 subjects")
    parser.add_argument("--keep", type=Path, default=None, help="write the cohort here instead of a temporary folder")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp) / "cohort"
        start = time.perf_counter()
        write_cohort(folder, seed=0, subjects=args.subjects, progress=False)
        generation = time.perf_counter() - start
        n_files = sum(1 for _ in (folder / "recordings").iterdir())

        rows = []
        for n_jobs in args.n_jobs:
            start = time.perf_counter()
            result = process_dataset(folder, n_jobs=n_jobs, progress=False)
            batch = time.perf_counter() - start
            rows.append((n_jobs, generation, batch, generation + batch))

        print(
            f"cohort: {n_files} recording files; analysed trials: {len(result.measures)}; skipped: {len(result.skipped)}"
        )
        print(f"{'n_jobs':>6} {'generation s':>13} {'batch s':>9} {'total s':>9} {'< 180 s':>8}")
        for n_jobs, gen, bat, total in rows:
            print(f"{n_jobs:>6} {gen:>13.1f} {bat:>9.1f} {total:>9.1f} {str(total < 180):>8}")

        subjects, _ = read_dataset_tables(folder)
        print("\nexclusions per group:")
        print(exclusion_summary(result, subjects).round(1).to_string())
        truth = read_trials(folder)
        errors = segmentation_errors(result.measures, truth)
        print("\nsegmentation against the ground truth (3-frame tolerance):")
        print(segmentation_accuracy(errors).round(2).to_string())
        check = name_repair_check(result.rename_plan, read_name_truth(folder))
        erroneous = check[check["error"] != ""]
        print(
            "\nname errors:",
            erroneous.groupby(["error", "status"]).size().to_dict(),
            "all as intended:",
            check["correct"].all(),
        )
        print("\nrename plan:", result.rename_plan["status"].value_counts().to_dict())


if __name__ == "__main__":
    main()
