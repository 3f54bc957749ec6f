"""Static_AS and Dynamic_AS as compiled loops: every trial of a learning procedure and the greedy check after it in
one call (thesis 4.2; the task in ``environment_docs/rl_adaptation_task.md``).

:func:`static_as_loop` and :func:`dynamic_as_loop` run what :func:`~stgmm_lib.rl.adaptation.run_static_as` and
:func:`~stgmm_lib.rl.adaptation.run_dynamic_as` describe: a learning trial (:func:`~stgmm_lib.rl.lattice.
learning_trial_with`), the greedy rollout after it (:func:`~stgmm_lib.rl.lattice.greedy_rollout_with`) and the
convergence test, Static_AS's abort and restart with a random joint, Dynamic_AS's plateau test
(:func:`~stgmm_lib.rl.action_space.plateau_reached`, the test of
:class:`~stgmm_lib.rl.action_space.PlateauDetector`), the next joint of its
entrance order and the adaptive ε of eqs. 4.1-4.2. Every array they use is made before the call (the learner, the
:class:`~stgmm_lib.rl.lattice.TrialBuffers`, the :class:`Curves` of every trial and the two
:class:`~stgmm_lib.rl.streams.GeneratorStream` buffers), so the steps allocate nothing. The random numbers are read
in the order the per-trial loop read them: the results are the same, bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kernel
from .action_space import N_JOINTS, plateau_reached
from .jit import njit
from .kernel import EPSILON_FIXED, EpsilonRule, Learner, TileGrid
from .lattice import Lattice, TrialBuffers, TrialOutcome, greedy_rollout_with, learning_trial_with
from .streams import GeneratorStream, reserve, uniform

__all__ = ["Curves", "new_curves", "LoopEnd", "static_as_loop", "dynamic_as_loop"]


class Curves(NamedTuple):
    """What every trial of a procedure did, and the action-space changes (preallocated for ``max_trials``).

    Attributes
    ----------
    returns, end_errors, epsilons : ndarray, shape (max_trials,)
        Accumulated reward (mm), distance from the goal at the end (mm) and ε at the end of every trial.
    steps, n_active : ndarray of int64, shape (max_trials,)
        Actions of every trial and the number of joints in the action space during it.
    event_trials, event_joints : ndarray of int64, shape (6,)
        ``(trial after which, 0-based joint added)`` of every action-space change, ``k < n_events[0]``.
    n_events : ndarray of int64, shape (1,)
    """

    returns: np.ndarray
    steps: np.ndarray
    end_errors: np.ndarray
    epsilons: np.ndarray
    n_active: np.ndarray
    event_trials: np.ndarray
    event_joints: np.ndarray
    n_events: np.ndarray


def new_curves(max_trials: int) -> Curves:
    """Empty curves for at most ``max_trials`` trials."""
    n = int(max_trials)
    return Curves(np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
                  np.zeros(N_JOINTS, dtype=np.int64), np.zeros(N_JOINTS, dtype=np.int64), np.zeros(1, dtype=np.int64))


class LoopEnd(NamedTuple):
    """How a procedure ended.

    Attributes
    ----------
    trials : int
        Trials run (to convergence, or all of them).
    converged : bool
    final_error_mm : float
        Distance from the goal at the end of the last greedy rollout (its lattice point is ``buffers.greedy_k``).
    """

    trials: int
    converged: bool
    final_error_mm: float


@njit
def _allowed(active: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The actions of the active joints (``active``: 6 booleans), sorted, in ``out`` (12,); returns the filled part."""
    n = 0
    for joint in range(N_JOINTS):
        if active[joint]:
            out[n] = 2 * joint
            out[n + 1] = 2 * joint + 1
            n += 2
    return out[:n]


@njit
def _n_active(active: np.ndarray) -> int:
    n = 0
    for joint in range(N_JOINTS):
        if active[joint]:
            n += 1
    return n


@njit
def _record(curves: Curves, trial: int, outcome: TrialOutcome, n_active: int) -> None:
    curves.returns[trial - 1] = outcome.accumulated_reward
    curves.steps[trial - 1] = outcome.steps
    curves.end_errors[trial - 1] = outcome.end_error_mm
    curves.epsilons[trial - 1] = outcome.epsilon
    curves.n_active[trial - 1] = n_active


@njit
def _add_joint(curves: Curves, active: np.ndarray, joint: int, trial: int) -> None:
    active[joint] = True
    n = curves.n_events[0]
    curves.event_trials[n] = trial
    curves.event_joints[n] = joint
    curves.n_events[0] = n + 1


@njit
def _greedy(learner: Learner, grid: TileGrid, lattice: Lattice, allowed: np.ndarray, stream: GeneratorStream,
            buffers: TrialBuffers) -> tuple[bool, float]:
    """The greedy check (two numbers per action reserved, as the per-trial loop did)."""
    return greedy_rollout_with(learner, grid, lattice, allowed, reserve(stream, 2 * lattice.max_steps), buffers)


@njit
def static_as_loop(learner: Learner, grid: TileGrid, lattice: Lattice, buffers: TrialBuffers, active: np.ndarray,
                   epsilon: float, abort_after: int, max_trials: int, stable_trials: int, initial_weight: float,
                   stream: GeneratorStream, greedy_stream: GeneratorStream, curves: Curves) -> LoopEnd:
    """Static_AS (:func:`~stgmm_lib.rl.adaptation.run_static_as`): fixed ε; after ``abort_after`` trials of a phase
    without convergence every weight returns to ``initial_weight``, the traces are cleared and one more joint,
    drawn from ``stream`` among the inactive ones, enters ``active`` (6 booleans, changed in place)."""
    rule = EpsilonRule(EPSILON_FIXED, 0.0, 0.0, 1.0, 0.0)  # kernel.fixed_epsilon()
    allowed_buffer = np.empty(2 * N_JOINTS, dtype=np.int64)
    streak, in_phase = 0, 0
    for trial in range(1, max_trials + 1):
        allowed = _allowed(active, allowed_buffer)
        uniforms = reserve(stream, 2 * (lattice.max_steps + 1))
        outcome = learning_trial_with(learner, grid, lattice, allowed, epsilon, rule, uniforms, buffers)
        _record(curves, trial, outcome, allowed.size // 2)
        solved, distance = _greedy(learner, grid, lattice, allowed, greedy_stream, buffers)
        streak = streak + 1 if solved else 0
        if streak >= stable_trials:
            return LoopEnd(trial, True, distance)
        in_phase += 1
        remaining = N_JOINTS - allowed.size // 2
        if in_phase >= abort_after and remaining > 0:
            pick = min(int(uniform(stream) * remaining), remaining - 1)
            for joint in range(N_JOINTS):
                if not active[joint]:
                    if pick == 0:
                        _add_joint(curves, active, joint, trial)
                        break
                    pick -= 1
            learner.weights.fill(initial_weight)  # forget everything learned
            kernel.clear_traces(learner)
            streak, in_phase = 0, 0
    solved, distance = _greedy(learner, grid, lattice, _allowed(active, allowed_buffer), greedy_stream, buffers)
    return LoopEnd(max_trials, False, distance)


@njit
def dynamic_as_loop(learner: Learner, grid: TileGrid, lattice: Lattice, buffers: TrialBuffers, active: np.ndarray,
                    epsilon: float, rules: np.ndarray, kind: int, queue: np.ndarray, inherit: bool, window: int,
                    band: float, max_trials: int, stable_trials: int, stream: GeneratorStream,
                    greedy_stream: GeneratorStream, curves: Curves) -> LoopEnd:
    """Dynamic_AS (:func:`~stgmm_lib.rl.adaptation.run_dynamic_as`): ε starts at ``epsilon`` and follows eq. 4.1
    (``kind``: per step or per trial) with row ``s`` of ``rules`` once ``s`` joints were added (columns ``delta,
    summed MoC, value unit, floor``); when :func:`plateau_reached` over the last ``window`` trials, the next joint
    of ``queue`` enters ``active`` (with ``inherit`` its actions start from the largest weight of the allowed ones on
    every feature) and the plateau test starts afresh."""
    allowed_buffer = np.empty(2 * N_JOINTS, dtype=np.int64)
    history = np.empty(max_trials)  # accumulated reward of every trial since the action space last changed
    last_reached = -1  # the latest of them that reached the goal (in the trial or in the greedy check after it)
    recorded, added, streak = 0, 0, 0
    for trial in range(1, max_trials + 1):
        allowed = _allowed(active, allowed_buffer)
        rule = EpsilonRule(kind, rules[added, 0], rules[added, 1], rules[added, 2], rules[added, 3])
        uniforms = reserve(stream, 2 * (lattice.max_steps + 1))
        outcome = learning_trial_with(learner, grid, lattice, allowed, epsilon, rule, uniforms, buffers)
        epsilon = outcome.epsilon
        _record(curves, trial, outcome, allowed.size // 2)
        solved, distance = _greedy(learner, grid, lattice, allowed, greedy_stream, buffers)
        streak = streak + 1 if solved else 0
        if streak >= stable_trials:
            return LoopEnd(trial, True, distance)
        history[recorded] = outcome.accumulated_reward
        if outcome.reached or solved:
            last_reached = recorded
        recorded += 1
        if (recorded >= window and last_reached < recorded - window
                and plateau_reached(history[recorded - window:recorded], band) and added < queue.size):
            joint = queue[added]
            if inherit:
                _inherit(learner.weights, allowed, joint)
            _add_joint(curves, active, joint, trial)
            added += 1
            recorded, last_reached = 0, -1
    solved, distance = _greedy(learner, grid, lattice, _allowed(active, allowed_buffer), greedy_stream, buffers)
    return LoopEnd(max_trials, False, distance)


@njit
def _inherit(weights: np.ndarray, allowed: np.ndarray, joint: int) -> None:
    """Each weight of ``joint``'s two actions becomes the largest weight of the ``allowed`` actions on its feature."""
    for feature in range(weights.shape[1]):
        learned = weights[allowed[0], feature]
        for k in range(1, allowed.size):
            value = weights[allowed[k], feature]
            if value > learned or np.isnan(value):
                learned = value
        weights[2 * joint, feature] = learned
        weights[2 * joint + 1, feature] = learned
