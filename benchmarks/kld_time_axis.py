"""Nearest-neighbour KLD at one target on the adapted-duration time axis (``t_s``, the kit's default) and on
normalised time (``t``), beside Table 1's published means.

Run by hand on the output folder of a full run (it reuses the run's model cache for ``t_s`` and fits the
normalised-time models, about 90 fits per target):

    OMP_NUM_THREADS=1 nice .venv/bin/python benchmarks/kld_time_axis.py RESULTS_DIR [--target FC] [--n-jobs 2]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd

from stgmm_lib.stroke import TARGET_NAMES, fit_subject_models, kld_scores
from stgmm_lib.thesis import load_reference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="output folder of `stgmm reproduce` (full mode)")
    parser.add_argument("--target", default="FC", choices=sorted(TARGET_NAMES))
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args()
    trajectories = pd.read_csv(args.results / "data" / "ch3_trajectories.csv.gz", dtype={"subject": str})
    reference = load_reference()
    published = reference[reference["table_id"] == "table_1"].set_index(["row", "column"])["value"]
    rows = []
    for column in ("t_s", "t"):
        start = time.perf_counter()
        models = fit_subject_models(trajectories, targets=[args.target], time_column=column, n_jobs=args.n_jobs,
                                    cache_dir=args.results / "cache" / "subject_models", progress=False)
        scores, _ = kld_scores(models, progress=False)
        for (group, joint), kld in scores.groupby(["group", "joint"])["kld"]:
            label = f"{'Stroke' if group == 'stroke' else 'Control'} | {joint} KLD"
            thesis = float(published[(label, f"{TARGET_NAMES[args.target]} mean")])
            rows.append({"time axis": column, "group": group, "joint": joint, "kit mean": kld.mean(),
                         "thesis": thesis, "kit / thesis": kld.mean() / thesis})
        print(f"time axis {column}: {time.perf_counter() - start:.0f} s", flush=True)
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.2f}"))


if __name__ == "__main__":
    main()
