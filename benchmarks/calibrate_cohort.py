"""Rerun the calibration of the synthetic cohort to the published kinematics and time it.

Run by hand (it is not one of the ``bench_*`` scripts ``dev.py bench`` runs, since it takes minutes):

    OMP_NUM_THREADS=1 nice .venv/bin/python benchmarks/calibrate_cohort.py [--out FILE] [--n-jobs 2]

Starts from the shipped ``data_synth/cohort_parameters.csv`` and writes the refitted parameters to ``--out``
(default: a file in the current folder, so the shipped parameters change only when copied over them). Prints the
fit target by target, the outer iterations and the wall-clock and CPU time.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from data_synth.calibrate import calibrate
from data_synth.movements import GeneratorParameters


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("cohort_parameters.csv"))
    parser.add_argument("--start", type=Path, default=None, help="starting parameters (default: the shipped ones)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--outer-iterations", type=int, default=4)
    parser.add_argument("--n-jobs", type=int, default=1, help="workers of the full simulations")
    args = parser.parse_args()
    if args.out.exists():
        raise SystemExit(f"{args.out} exists; choose another --out (the calibration never overwrites a file)")
    wall, cpu = time.perf_counter(), time.process_time()
    result = calibrate(GeneratorParameters.load(args.start), seed=args.seed, outer_iterations=args.outer_iterations,
                       n_jobs=args.n_jobs)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    result.params.save(args.out)
    table = result.table
    print(table[["measure", "group", "target", "statistic", "value", "simulated", "tolerance", "within"]]
          .to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    table_1 = table[table["table_id"] == "table_1"]
    print(f"\nTable 1 kinematic cells within tolerance: {int(table_1['within'].sum())} of {len(table_1)}; "
          f"all targets: {int(table['within'].sum())} of {len(table)}")
    for step in result.history:
        print(f"outer iteration {step['iteration']}: {step['within']} within, {step['inner_evaluations']} fast "
              f"evaluations, {step['seconds']:.0f} s")
    print(f"wall-clock {wall:.0f} s, CPU of this process {cpu:.0f} s (plus joblib workers); parameters: {args.out}")


if __name__ == "__main__":
    main()
