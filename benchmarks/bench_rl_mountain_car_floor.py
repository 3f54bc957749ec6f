"""SARSA(λ) on Mountain Car: the kit's step beside a minimal compiled loop, in one process.

Run by hand: ``python benchmarks/bench_rl_mountain_car_floor.py [--runs N] [--repeats N]``.

The floor is one numba function per run, written for this one task and nothing else: the dynamics, the 8 x 8 x 8
tile coding, ε = 0 with ties broken at random, replacing traces kept as a list of flat indices, and the random
numbers drawn from the numpy Generator inside the loop (two per action choice, as the kit reads them). It does the
same arithmetic in the same order as the kit, so both give the same number of steps in every episode, which the
benchmark checks before it prints a time. The kit's side is :func:`stgmm_lib.rl.mountain_car_curve` as the
notebooks call it (its Python set-up per run included).

For a few (λ, α) cells, the same runs of 50 episodes go through both, alternating, ``--repeats`` times; printed are
the smallest CPU time per step of each (``time.process_time``, one thread) and their ratio. The requirement is a
ratio of at most 1.5. Timings on a shared machine are noisy: compare the ratio, measured side by side.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from stgmm_lib.rl import JIT_ENABLED, PLAIN_REASON, TileCoder, mountain_car_curve  # noqa: E402
from stgmm_lib.rl.jit import njit  # noqa: E402
from stgmm_lib.rl.mountain_car import GOAL_POSITION, POSITION_RANGE, VELOCITY_RANGE, MountainCar  # noqa: E402

CELLS = [(0.0, 1.0), (0.9, 0.4), (0.9, 0.8), (0.9, 1.2), (0.99, 0.4)]
LIMIT = 1.5
MAX_STEPS = 20_000


@njit
def floor_run(weights: np.ndarray, traces: np.ndarray, index: np.ndarray, low: np.ndarray, scale: np.ndarray,
              top: np.ndarray, offsets: np.ndarray, strides: np.ndarray, base: np.ndarray, alpha: float, lam: float,
              threshold: float, starts: np.ndarray, generator: np.random.Generator, max_steps: int,
              steps: np.ndarray) -> None:
    """Episodes of SARSA(λ) (γ = 1, ε = 0, replacing traces) from ``(starts[e], 0)``; their steps into ``steps``.

    ``weights`` and ``traces`` are flat (3 * n_features,), ``index`` (3 * n_features,) holds the flat positions of
    the non-zero traces; the tile coding is that of :class:`~stgmm_lib.rl.kernel.TileGrid` for two variables.
    """
    n_tilings, n_features = base.size, weights.size // 3
    features = np.empty(n_tilings, dtype=np.int64)
    previous = np.empty(n_tilings, dtype=np.int64)
    values = np.empty(3)
    for episode in range(starts.size):
        position, velocity = starts[episode], 0.0
        for t in range(n_tilings):  # tiles of the start state
            q0 = min(max(int(math.floor((position - low[0]) * scale[0])), 0), top[0])
            q1 = min(max(int(math.floor((velocity - low[1]) * scale[1])), 0), top[1])
            features[t] = (base[t] + ((q0 + offsets[t, 0]) // n_tilings) * strides[0]
                           + ((q1 + offsets[t, 1]) // n_tilings) * strides[1])
        n = 0
        # A_0: greedy, ties at random (the first number would decide exploration, with ε = 0 it never does)
        generator.random()
        pick = generator.random()
        for a in range(3):
            v = 0.0
            for t in range(n_tilings):
                v += weights[a * n_features + features[t]]
            values[a] = v
        top_value = max(values[0], max(values[1], values[2]))
        tied = (values[0] == top_value) + (values[1] == top_value) + (values[2] == top_value)
        chosen = min(int(pick * tied), tied - 1)
        action = 0
        for a in range(3):
            if values[a] == top_value:
                if chosen == 0:
                    action = a
                    break
                chosen -= 1
        value = values[action]
        steps[episode] = max_steps
        for n_steps in range(1, max_steps + 1):
            velocity = velocity + 0.001 * (action - 1) - 0.0025 * math.cos(3.0 * position)
            velocity = min(max(velocity, VELOCITY_RANGE[0]), VELOCITY_RANGE[1])
            position = position + velocity
            if position <= POSITION_RANGE[0]:
                position = POSITION_RANGE[0]
                velocity = max(velocity, 0.0)
            position = min(position, POSITION_RANGE[1])
            terminal = position >= GOAL_POSITION
            if terminal:
                next_value, next_action = 0.0, 0
            else:
                for t in range(n_tilings):
                    previous[t] = features[t]
                    q0 = min(max(int(math.floor((position - low[0]) * scale[0])), 0), top[0])
                    q1 = min(max(int(math.floor((velocity - low[1]) * scale[1])), 0), top[1])
                    features[t] = (base[t] + ((q0 + offsets[t, 0]) // n_tilings) * strides[0]
                                   + ((q1 + offsets[t, 1]) // n_tilings) * strides[1])
                generator.random()
                pick = generator.random()
                for a in range(3):
                    v = 0.0
                    for t in range(n_tilings):
                        v += weights[a * n_features + features[t]]
                    values[a] = v
                top_value = max(values[0], max(values[1], values[2]))
                tied = (values[0] == top_value) + (values[1] == top_value) + (values[2] == top_value)
                chosen = min(int(pick * tied), tied - 1)
                next_action = 0
                for a in range(3):
                    if values[a] == top_value:
                        if chosen == 0:
                            next_action = a
                            break
                        chosen -= 1
                next_value = values[next_action]
            delta = -1.0 + next_value - value
            # decay the stored traces, forget the small ones, set those of (S_t, A_t) to 1, update the weights
            k = 0
            while k < n:
                j = index[k]
                e = traces[j] * lam
                if e < threshold or e == 0.0:
                    traces[j] = 0.0
                    n -= 1
                    index[k] = index[n]
                else:
                    traces[j] = e
                    k += 1
            row = action * n_features
            for t in range(n_tilings):
                j = row + (features[t] if terminal else previous[t])
                if traces[j] == 0.0:
                    index[n] = j
                    n += 1
                traces[j] = 1.0
            alpha_delta = alpha * delta
            for k in range(n):
                j = index[k]
                weights[j] += alpha_delta * traces[j]
            if terminal:
                steps[episode] = n_steps
                break
            action = next_action
            value = 0.0
            for t in range(n_tilings):
                value += weights[action * n_features + features[t]]
        for k in range(n):  # traces cleared for the next episode
            traces[index[k]] = 0.0


def floor_curve(n_runs: int, n_episodes: int, alpha: float, lam: float, seed: int = 0) -> np.ndarray:
    """Steps per episode of the floor, with the seeds and start positions of :func:`mountain_car_curve`."""
    rows = []
    for run_seed in np.random.SeedSequence(seed).spawn(n_runs):
        env_seed, agent_seed = run_seed.spawn(2)
        env = MountainCar(np.random.default_rng(env_seed))
        starts = np.array([env.reset()[0] for _ in range(n_episodes)])
        coder = TileCoder(low=[POSITION_RANGE[0], VELOCITY_RANGE[0]], high=[GOAL_POSITION, VELOCITY_RANGE[1]],
                          n_tiles=8, n_tilings=8)
        grid = coder.grid()
        size = 3 * coder.n_features
        steps = np.zeros(n_episodes, dtype=np.int64)
        floor_run(np.zeros(size), np.zeros(size), np.zeros(size, dtype=np.int64), grid.low, grid.scale, grid.top,
                  grid.offsets, grid.strides, grid.tiling_base, alpha / coder.n_tilings, lam, 1e-6, starts,
                  np.random.default_rng(agent_seed), MAX_STEPS, steps)
        rows.append(steps)
    return np.stack(rows)


def cpu_seconds(function, *args) -> tuple[float, np.ndarray]:
    start = time.process_time()
    result = function(*args)
    return time.process_time() - start, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=5, help="runs of 50 episodes per cell")
    parser.add_argument("--repeats", type=int, default=5, help="alternating timings of each path per cell")
    args = parser.parse_args()
    if not JIT_ENABLED:
        raise SystemExit(f"the kernels are not compiled ({PLAIN_REASON}); this benchmark compares compiled loops")
    mountain_car_curve(1, 1, 0.5, 0.9)  # compile, or load the cached machine code
    floor_curve(1, 1, 0.5, 0.9)
    print(f"{'lambda':>6} {'alpha*8':>7} | {'steps':>7} | {'us/step kit':>11} {'us/step floor':>13} {'ratio':>6}"
          f"   (best of {args.repeats}, CPU time, {args.runs} runs x 50 episodes)")
    kit_total, floor_total = 0.0, 0.0
    for lam, alpha in CELLS:
        kit_best, floor_best = math.inf, math.inf
        for _ in range(args.repeats):
            kit_s, kit = cpu_seconds(mountain_car_curve, args.runs, 50, alpha, lam, "replacing", 0)
            floor_s, floor = cpu_seconds(floor_curve, args.runs, 50, alpha, lam, 0)
            if not np.array_equal(kit, floor):
                raise SystemExit(f"lambda={lam}, alpha={alpha}: the floor and the kit disagree on the steps")
            kit_best, floor_best = min(kit_best, kit_s), min(floor_best, floor_s)
        n = int(kit.sum())
        kit_total, floor_total = kit_total + kit_best, floor_total + floor_best
        print(f"{lam:>6g} {alpha:>7g} | {n:>7d} | {kit_best / n * 1e6:>11.3f} {floor_best / n * 1e6:>13.3f} "
              f"{kit_best / floor_best:>6.2f}")
    ratio = kit_total / floor_total
    print(f"all cells: kit / floor CPU time per step = {ratio:.2f} (required <= {LIMIT}): "
          f"{'holds' if ratio <= LIMIT else 'does not hold'}")


if __name__ == "__main__":
    main()
