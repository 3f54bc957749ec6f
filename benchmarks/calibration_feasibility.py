"""Which of Table 1's shoulder cells the synthetic cohort's arm model can reach at all (``data_synth.feasibility``).

    .venv/bin/python benchmarks/calibration_feasibility.py [--gap-cm 3] [--lateral-cm 20]

Prints, per group, target and measure, the published mean (SD), the range of the group mean over every posture the
arm model allows with the hand on the target, the largest SD of the subject means, and whether the cell can be
within its tolerance. A few seconds.
"""

from __future__ import annotations

import argparse
import time

from data_synth.feasibility import shoulder_feasibility


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gap-cm", type=float, default=3.0, help="largest distance of the hand from the target")
    parser.add_argument("--lateral-cm", type=float, default=None, help="lateral targets' distance (default 25 +- 3)")
    args = parser.parse_args()
    start = time.perf_counter()
    table = shoulder_feasibility(seed=args.seed, gap_cm=args.gap_cm, lateral_cm=args.lateral_cm)
    print("| group | target | measure | published mean (SD) | group mean reachable | largest SD | mean | SD | both |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in table.itertuples(index=False):
        print(f"| {row.group} | {row.target} | {row.measure} | {row.mean:.1f} ({row.sd:.1f}) | "
              f"{row.mean_low:.1f}–{row.mean_high:.1f} | {row.sd_max:.1f} | {'yes' if row.mean_reachable else 'no'} | "
              f"{'yes' if row.sd_reachable else 'no'} | {'yes' if row.both_reachable else 'no'} |")
    print(f"\n{int(table['both_reachable'].sum())} of {len(table)} shoulder cells reachable with mean and SD together; "
          f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
