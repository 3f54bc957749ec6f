"""SARSA(λ) on Mountain Car (Sutton and Barto's Figure 12.10 setup): time per step, old numpy path beside the kernel.

Run by hand: ``python benchmarks/bench_rl_mountain_car.py [--runs N]``. For a few (λ, α) cells, the same number of
runs of 50 episodes go through the numpy learner the kit had before (``numpy_reference.py``, one Python call per
step) and through the compiled kernel (one call per episode); printed are µs per step of both, their ratio (the
requirement is >= 10), and the mean steps per episode of both beside the level of the book's figure (about
200-250 steps near the best α for λ around 0.9, worse at λ = 0). The time of the kernel's first call (compilation,
or loading the cached machine code) is printed on its own. Timings on a shared machine are noisy: compare the
ratio, measured side by side.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import numpy_reference

from stgmm_lib.rl import JIT_ENABLED, PLAIN_REASON, kernel_cache_dir, mountain_car_curve

CELLS = [(0.0, 1.0), (0.9, 0.4), (0.9, 0.8), (0.9, 1.2), (0.99, 0.4)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5, help="runs of 50 episodes per cell and path")
    args = parser.parse_args()
    start = time.perf_counter()
    mountain_car_curve(1, 1, 0.5, 0.9, seed=0)
    print(f"kernel compiled: {JIT_ENABLED} ({PLAIN_REASON or 'numba'}); first call "
          f"(compilation or loading the cache {kernel_cache_dir()}): {time.perf_counter() - start:.1f} s")
    print(f"{'lambda':>6} {'alpha*8':>7} | {'us/step old':>11} {'us/step new':>11} {'ratio':>6} | "
          f"{'steps old':>9} {'steps new':>9}   (mean of first 50 episodes, {args.runs} runs)")
    ratios = []
    for lam, alpha in CELLS:
        start = time.perf_counter()
        old = numpy_reference.mountain_car_curve(args.runs, 50, alpha, lam, seed=0)
        old_us = (time.perf_counter() - start) / old.sum() * 1e6
        start = time.perf_counter()
        new = mountain_car_curve(args.runs, 50, alpha, lam, seed=0)
        new_us = (time.perf_counter() - start) / new.sum() * 1e6
        ratios.append(old_us / new_us)
        print(f"{lam:>6g} {alpha:>7g} | {old_us:>11.2f} {new_us:>11.2f} {ratios[-1]:>6.1f} | "
              f"{old.mean():>9.1f} {new.mean():>9.1f}")
    print(f"median ratio old/new per step: {np.median(ratios):.1f} (required >= 10)")


if __name__ == "__main__":
    main()
