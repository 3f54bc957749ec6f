"""Mountain Car (Sutton and Barto 2018, Example 10.1; gymnasium ``MountainCar-v0``) as a check of the learner.

Dynamics, with action ``A in {0, 1, 2}`` (full reverse, zero, full forward throttle)::

    velocity' = clip(velocity + 0.001 * (A - 1) - 0.0025 * cos(3 * position), -0.07, 0.07)
    position' = clip(position + velocity', -1.2, 0.6);  velocity' = 0 if position' hits -1.2 while moving left

Reward -1 per step; the episode ends when ``position' >= 0.5``. Episodes start at a position uniform in
[-0.6, -0.4] with zero velocity. The learner is SARSA(λ) with 8 tilings of 8 x 8 tiles over (position in [-1.2, 0.5], velocity),
γ = 1, ε = 0 (the zero initial weights are optimistic and drive exploration), as in Sutton and Barto's Figure 12.10.
All episodes of a run go through one call of a compiled loop around the kernel (:mod:`stgmm_lib.rl.kernel`), the
dynamics included; a step allocates nothing.

Random numbers: run ``i`` of a seed splits the ``i``-th child of ``SeedSequence(seed)`` into one generator for the
start positions and one stream for the learner, read in the order of a :class:`~stgmm_lib.rl.kernel.RandomStream`
(:mod:`~stgmm_lib.rl.streams`; two numbers per action choice; with ε = 0 only the tie-breaking among equal values
uses them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from . import kernel
from .jit import njit, notice_if_plain
from .kernel import TRACE_KINDS, Learner, TileGrid, Uniforms
from .streams import GeneratorStream, new_stream, reserve
from .tile_coding import TileCoder

__all__ = ["MountainCar", "mountain_car_curve", "mountain_car_sweep", "POSITION_RANGE", "VELOCITY_RANGE", "GOAL_POSITION"]

POSITION_RANGE = (-1.2, 0.6)
"""Position bounds (unitless track coordinate)."""
VELOCITY_RANGE = (-0.07, 0.07)
"""Velocity bounds (track units per step)."""
GOAL_POSITION = 0.5
_ACTIONS = np.arange(3, dtype=np.int64)


@njit
def mountain_car_step(position: float, velocity: float, action: int) -> tuple[float, float]:
    """The dynamics: ``(position', velocity')`` after throttle ``action`` in {0, 1, 2}."""
    velocity = velocity + 0.001 * (action - 1) - 0.0025 * math.cos(3.0 * position)
    velocity = min(max(velocity, VELOCITY_RANGE[0]), VELOCITY_RANGE[1])
    position = position + velocity
    if position <= POSITION_RANGE[0]:
        position = POSITION_RANGE[0]
        velocity = max(velocity, 0.0)
    return min(position, POSITION_RANGE[1]), velocity


@njit
def _episodes(learner: Learner, grid: TileGrid, starts: np.ndarray, max_steps: int, stream: GeneratorStream,
              steps: np.ndarray) -> None:
    """Episodes from ``(starts[e], 0)`` with ε = 0 and reward -1 per step; their numbers of steps into ``steps``."""
    state = np.zeros(2)
    features = np.empty(grid.n_tilings, dtype=np.int64)
    for episode in range(starts.size):
        steps[episode] = _episode(learner, grid, starts[episode], max_steps, stream, state, features)


@njit
def _episode(learner: Learner, grid: TileGrid, position: float, max_steps: int, stream: GeneratorStream,
             state: np.ndarray, features: np.ndarray) -> int:
    """One episode from ``(position, 0)`` (in the buffers ``state`` (2,) and ``features``); returns its steps.

    The two random numbers of every action choice are reserved just before it, so that the stream draws from its
    generator only what the episode reads (and at most one block more).
    """
    state[0], state[1] = position, 0.0
    kernel.active_tiles(grid, state, features)
    action = kernel.start(learner, features, _ACTIONS, 0.0, reserve(stream, 2))
    for n_steps in range(1, max_steps + 1):
        state[0], state[1] = mountain_car_step(state[0], state[1], action)
        if state[0] >= GOAL_POSITION:
            kernel.end(learner, -1.0)
            return n_steps
        kernel.active_tiles(grid, state, features)
        action, _ = kernel.step(learner, -1.0, features, _ACTIONS, 0.0, reserve(stream, 2))
    return max_steps


class MountainCar:
    """Mountain Car environment with Sutton and Barto's (and gymnasium's ``MountainCar-v0``) equations, no time limit.

    Parameters
    ----------
    random_state : int or numpy.random.Generator, optional
        Source of the start positions.
    """

    n_actions = 3

    def __init__(self, random_state: int | np.random.Generator | None = None) -> None:
        self.rng = np.random.default_rng(random_state)
        self.position = 0.0
        self.velocity = 0.0

    def reset(self) -> tuple[float, float]:
        """Start an episode; returns the state ``(position, velocity)``."""
        self.position = float(self.rng.uniform(-0.6, -0.4))
        self.velocity = 0.0
        return self.position, self.velocity

    def step(self, action: int) -> tuple[tuple[float, float], float, bool]:
        """Apply an action; returns ``(next_state, reward, terminal)``."""
        self.position, self.velocity = mountain_car_step(self.position, self.velocity, int(action))
        return (self.position, self.velocity), -1.0, self.position >= GOAL_POSITION


def _one_run(n_episodes: int, alpha: float, lam: float, trace: str, seed: np.random.SeedSequence, max_steps: int) -> np.ndarray:
    env_seed, agent_seed = seed.spawn(2)
    env = MountainCar(np.random.default_rng(env_seed))
    coder = TileCoder(low=[POSITION_RANGE[0], VELOCITY_RANGE[0]], high=[GOAL_POSITION, VELOCITY_RANGE[1]],
                      n_tiles=8, n_tilings=8)
    learner = kernel.new_learner(MountainCar.n_actions, coder.n_features, coder.n_tilings,
                                 alpha=alpha / coder.n_tilings, gamma=1.0, lam=lam, trace=trace)
    starts = np.array([env.reset()[0] for _ in range(n_episodes)])
    steps = np.zeros(n_episodes, dtype=np.int64)
    _episodes(learner, coder.grid(), starts, max_steps, new_stream(agent_seed, 2), steps)
    return steps


def mountain_car_curve(
    n_runs: int,
    n_episodes: int,
    alpha: float,
    lam: float,
    trace: str = "replacing",
    seed: int = 0,
    *,
    max_steps: int = 20_000,
) -> np.ndarray:
    """Steps per episode of SARSA(λ) on Mountain Car, for independent runs (Sutton and Barto's Figure 12.10 setup).

    Parameters
    ----------
    n_runs : int
        Independent runs (fresh weights and start positions each).
    n_episodes : int
        Episodes per run.
    alpha : float
        Step size *times the number of tilings* (the x axis of Figure 12.10); each of the 8 tilings learns with
        ``alpha / 8``.
    lam : float
        Trace decay λ in [0, 1].
    trace : {"replacing", "accumulating"}
        Eligibility trace variant.
    seed : int
        Seed; run ``i`` uses the ``i``-th child of ``numpy.random.SeedSequence(seed)``, so results do not depend on
        how runs are grouped.
    max_steps : int
        Safety cap on the length of one episode (an episode cut there is recorded as ``max_steps``).

    Returns
    -------
    ndarray of int64, shape (n_runs, n_episodes)
        Steps to reach the goal in every episode of every run.
    """
    if int(n_runs) < 1 or int(n_episodes) < 1:
        raise ValueError(f"n_runs and n_episodes must be >= 1, got {n_runs} and {n_episodes}")
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha}")
    if trace not in TRACE_KINDS:
        raise ValueError(f"trace must be one of {TRACE_KINDS}, got {trace!r}")
    notice_if_plain()
    seeds = np.random.SeedSequence(seed).spawn(int(n_runs))
    return np.stack([_one_run(int(n_episodes), float(alpha), float(lam), trace, s, int(max_steps)) for s in seeds])


def mountain_car_sweep(
    alphas: Sequence[float],
    lams: Sequence[float],
    *,
    n_runs: int = 10,
    n_episodes: int = 50,
    trace: str = "replacing",
    seed: int = 0,
    n_jobs: int = 1,
) -> pd.DataFrame:
    """Mean steps per episode over the first ``n_episodes`` for a grid of step sizes and λ (Figure 12.10).

    Parameters
    ----------
    alphas : sequence of float
        Step sizes times the number of tilings.
    lams : sequence of float
        Trace decay parameters.
    n_runs, n_episodes, trace, seed
        As in :func:`mountain_car_curve` (every cell uses the same seed, i.e. the same start positions).
    n_jobs : int
        joblib workers over the grid cells; results do not depend on it.

    Returns
    -------
    pandas.DataFrame
        Columns ``lam, alpha, mean_steps, sem`` (standard error over runs), one row per cell.
    """
    cells = [(float(lam), float(alpha)) for lam in lams for alpha in alphas]
    curves = Parallel(n_jobs=n_jobs)(
        delayed(mountain_car_curve)(n_runs, n_episodes, alpha, lam, trace, seed) for lam, alpha in cells)
    rows = []
    for (lam, alpha), steps in zip(cells, curves, strict=True):
        per_run = steps.mean(axis=1)
        sem = per_run.std(ddof=1) / np.sqrt(per_run.size) if per_run.size > 1 else float("nan")
        rows.append({"lam": lam, "alpha": alpha, "mean_steps": float(per_run.mean()), "sem": float(sem)})
    return pd.DataFrame(rows)
