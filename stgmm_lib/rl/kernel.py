"""The SARSA(λ) kernel: gradient-descent SARSA(λ) over tile-coded binary features, as plain compiled loops.

Read this module beside notebook 07 and thesis section 2.4.2.2. The action value is linear in the weights θ,
``Q(s, a) = sum_{i in F(s)} θ[a, i]``, where ``F(s)`` are the active tiles of state ``s`` (one per tiling). One
SARSA(λ) step, from the pair ``(S_t, A_t)`` to ``(S_{t+1}, A_{t+1})`` after the reward ``R_{t+1}``:

* eq. 2.14, TD error: ``δ_t = R_{t+1} + γ Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t)``, with no bootstrap term when
  ``S_{t+1}`` is terminal (eq. 2.11 is the same update for a table of values);
* eqs. 2.12 and 2.14, eligibility traces: ``e_t = γ λ e_{t-1} + ∇_θ Q(S_t, A_t)``. The gradient is 1 on the active
  features of the taken action and 0 elsewhere, so the *accumulating* trace of eq. 2.12 adds 1 there; the
  *replacing* trace (Sutton and Barto 2018, section 12.7) sets them to 1;
* eq. 2.13, weights: ``θ_{t+1} = θ_t + α δ_t e_t``.

Erratum: eq. 2.11 as printed discounts with λ, and the text after eq. 2.12 calls λ the discount factor and γ the
trace decay. Eq. 2.14 (and Sutton and Barto, whom the thesis follows) has them the other way round, which is what
the kernel does: γ discounts, λ decays the traces (thesis 4.3.4: γ = 0.9, λ = 0.9, so the numbers are unaffected).

Traces are kept sparse: the learner stores the list of the (action, feature) pairs whose trace is not zero, as flat
indices into the ``(n_actions, n_features)`` arrays, applies eq. 2.12 to every one of them and forgets those that
fall below ``trace_threshold`` (Sutton and Barto's advice; the threshold may be 0 to keep every trace). A step costs
time in proportion to the number of stored traces, not to the size of the feature space, and allocates nothing: the
values of the allowed actions are compared in a buffer of the learner.

Actions are chosen ε-greedily among the *allowed* actions (:func:`choose_action`). Every choice takes exactly two
uniform random numbers from a :class:`Uniforms` stream, whatever it decides: ``u1 < ε`` means explore, and ``u2``
picks the explored action (``allowed[floor(u2 * n_allowed)]``) or, when several allowed actions share the largest
value, one of them (``floor(u2 * n_tied)``-th in the order of ``allowed``). Because the consumption per decision is
fixed, two learners fed the same stream draw the same numbers for the same decision (common random numbers).

The adaptive ε of eqs. 4.1-4.2 (:func:`next_epsilon`) is part of the kernel too, so that a loop can update ε after
every step (from the value change that :func:`step` returns) as well as after every trial (:class:`EpsilonRule`).

All data are numpy arrays and named tuples of them, so a learner can be pickled and sent to another process.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .jit import njit

__all__ = [
    "TRACE_KINDS",
    "EPSILON_FIXED",
    "EPSILON_PER_TRIAL",
    "EPSILON_PER_STEP",
    "TileGrid",
    "Learner",
    "Uniforms",
    "RandomStream",
    "EpsilonRule",
    "new_learner",
    "fixed_epsilon",
    "active_tiles",
    "draw",
    "action_value",
    "choose_action",
    "greedy_pick",
    "clear_traces",
    "learn",
    "start",
    "step",
    "end",
    "epsilon_information",
    "next_epsilon",
]

TRACE_KINDS = ("replacing", "accumulating")
"""Eligibility trace variants."""

EPSILON_FIXED, EPSILON_PER_TRIAL, EPSILON_PER_STEP = 0, 1, 2
"""When a loop applies eq. 4.1: never, once after every trial, or after every SARSA step."""


class TileGrid(NamedTuple):
    """Dense tile coding of a continuous state (made by :meth:`stgmm_lib.rl.TileCoder.grid`).

    Attributes
    ----------
    low : ndarray, shape (d,)
        Lower end of every state variable.
    scale : ndarray, shape (d,)
        ``n_tiles * n_tilings / (high - low)``: one unit is 1/n_tilings of a tile.
    top : ndarray of int64, shape (d,)
        Largest quantised coordinate (states beyond the range are clipped onto its edge).
    offsets : ndarray of int64, shape (n_tilings, d)
        Displacement of every tiling, in 1/n_tilings of a tile.
    strides : ndarray of int64, shape (d,)
        Index strides of the tile coordinates within one tiling.
    tiling_base : ndarray of int64, shape (n_tilings,)
        First index of every tiling.
    n_tilings : int
    """

    low: np.ndarray
    scale: np.ndarray
    top: np.ndarray
    offsets: np.ndarray
    strides: np.ndarray
    tiling_base: np.ndarray
    n_tilings: int


class Learner(NamedTuple):
    """State and parameters of one SARSA(λ) learner (see :func:`new_learner`).

    Attributes
    ----------
    weights : ndarray, shape (n_actions, n_features)
        θ.
    traces : ndarray, shape (n_actions, n_features)
        Eligibility traces e.
    trace_index : ndarray of int64, shape (n_actions * n_features,)
        The pairs whose trace is not zero: ``trace_index[k]`` for ``k < n_traces[0]`` is ``a * n_features + i``, the
        position of ``(a, i)`` in ``weights.ravel()`` and ``traces.ravel()``.
    n_traces : ndarray of int64, shape (1,)
        Number of stored traces.
    features : ndarray of int64, shape (n_active,)
        Active features of the current state ``S_t``.
    action : ndarray of int64, shape (1,)
        Current action ``A_t``.
    value : ndarray, shape (1,)
        ``Q(S_t, A_t)`` with the current weights.
    action_values : ndarray, shape (n_actions,)
        Work space of the greedy choice (the values of the allowed actions in the state at hand).
    alpha : float
        Step size of every active feature (with tile coding: α divided by the number of tilings).
    gamma, lam : float
        Discount rate γ and trace decay λ.
    replacing : bool
        Replacing (True) or accumulating (False) traces.
    trace_threshold : float
        Traces below this value are forgotten.
    """

    weights: np.ndarray
    traces: np.ndarray
    trace_index: np.ndarray
    n_traces: np.ndarray
    features: np.ndarray
    action: np.ndarray
    value: np.ndarray
    action_values: np.ndarray
    alpha: float
    gamma: float
    lam: float
    replacing: bool
    trace_threshold: float


class Uniforms(NamedTuple):
    """A run of uniform random numbers in [0, 1) read in order: ``values[position[0]]`` is the next one.

    Attributes
    ----------
    values : ndarray, shape (n,)
    position : ndarray of int64, shape (1,)
    """

    values: np.ndarray
    position: np.ndarray


class RandomStream:
    """Uniform random numbers for the kernels, in the order a numpy Generator produces them.

    Numbers are drawn from the generator in blocks and lent to the kernels as :class:`Uniforms`; the k-th number
    read (by a kernel or by :meth:`uniform`) is the k-th value ``generator.random()`` returns, whatever the block
    size. All randomness of a learning procedure goes through one stream, so a seed fixes it completely.

    Parameters
    ----------
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Source of the numbers (passed to ``numpy.random.default_rng``).
    block : int
        Numbers drawn from the generator at a time, at least.
    """

    def __init__(self, random_state: int | np.random.SeedSequence | np.random.Generator | None = None, *,
                 block: int = 4096) -> None:
        if int(block) < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self.generator = np.random.default_rng(random_state)
        self.block = int(block)
        self._uniforms = Uniforms(np.zeros(0), np.zeros(1, dtype=np.int64))

    def reserve(self, n: int) -> Uniforms:
        """The stream with at least ``n`` unread numbers; kernels read from it and advance its position."""
        values, position = self._uniforms
        unread = values.size - int(position[0])
        if unread < n:  # draw ahead generously, so that the unread numbers are copied rarely
            fresh = self.generator.random(max(4 * int(n), self.block))
            self._uniforms = Uniforms(np.concatenate([values[int(position[0]):], fresh]), np.zeros(1, dtype=np.int64))
        return self._uniforms

    def uniform(self) -> float:
        """The next number of the stream, read from Python."""
        return float(draw(self.reserve(1)))


class EpsilonRule(NamedTuple):
    """When and how a loop updates ε (eqs. 4.1-4.2).

    Attributes
    ----------
    kind : int
        :data:`EPSILON_FIXED`, :data:`EPSILON_PER_TRIAL` or :data:`EPSILON_PER_STEP`.
    delta : float
        Weight δ of the latest information in eq. 4.1, in (0, 1).
    summed_moc : float
        ``sum_{J_i in A} MoC(J_i)`` of the current action space, fraction of 1.
    value_unit : float
        Unit of the value change in the fraction of eq. 4.2 (``|ΔQ| / value_unit``).
    floor : float
        ε is kept in ``[floor, 1 - floor]``.
    """

    kind: int
    delta: float
    summed_moc: float
    value_unit: float
    floor: float


def fixed_epsilon() -> EpsilonRule:
    """The rule of a constant ε."""
    return EpsilonRule(EPSILON_FIXED, 0.0, 0.0, 1.0, 0.0)


def new_learner(
    n_actions: int,
    n_features: int,
    n_active: int,
    *,
    alpha: float,
    gamma: float,
    lam: float,
    trace: str = "replacing",
    trace_threshold: float = 1e-6,
    initial_value: float = 0.0,
) -> Learner:
    """A learner with every action value at ``initial_value`` and no traces.

    Parameters
    ----------
    n_actions, n_features : int
        Size of the discrete action set and of the feature index space.
    n_active : int
        Number of active features per state (with tile coding: the number of tilings).
    alpha : float
        Step size of every active feature (α / number of tilings), > 0.
    gamma, lam : float
        Discount rate and trace decay, in [0, 1].
    trace : {"replacing", "accumulating"}
    trace_threshold : float
        Traces below this value are forgotten, >= 0.
    initial_value : float
        ``Q_0``: every weight starts at ``initial_value / n_active`` so that every ``Q(s, a)`` starts at it. With
        rewards that are all negative, 0 is optimistic.

    Returns
    -------
    Learner
    """
    if min(int(n_actions), int(n_features), int(n_active)) < 1:
        raise ValueError(f"n_actions, n_features and n_active must be >= 1, got {n_actions}, {n_features}, {n_active}")
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, got {alpha}")
    if not (0.0 <= gamma <= 1.0 and 0.0 <= lam <= 1.0):
        raise ValueError(f"gamma and lam must be in [0, 1], got {gamma} and {lam}")
    if trace not in TRACE_KINDS:
        raise ValueError(f"trace must be one of {TRACE_KINDS}, got {trace!r}")
    if not trace_threshold >= 0:
        raise ValueError(f"trace_threshold must be >= 0, got {trace_threshold}")
    if not math.isfinite(initial_value):
        raise ValueError(f"initial_value must be finite, got {initial_value}")
    shape = (int(n_actions), int(n_features))
    size = shape[0] * shape[1]
    return Learner(
        weights=np.full(shape, float(initial_value) / int(n_active)), traces=np.zeros(shape),
        trace_index=np.zeros(size, dtype=np.int64), n_traces=np.zeros(1, dtype=np.int64),
        features=np.zeros(int(n_active), dtype=np.int64), action=np.zeros(1, dtype=np.int64), value=np.zeros(1),
        action_values=np.zeros(shape[0]), alpha=float(alpha), gamma=float(gamma), lam=float(lam),
        replacing=trace == "replacing", trace_threshold=float(trace_threshold),
    )


@njit(inline=True)
def active_tiles(grid: TileGrid, state: np.ndarray, out: np.ndarray) -> None:
    """Write the active feature of every tiling (one tile per tiling) of ``state`` into ``out`` (n_tilings,)."""
    for t in range(grid.n_tilings):
        index = grid.tiling_base[t]
        for k in range(state.size):
            quantised = min(max(int(math.floor((state[k] - grid.low[k]) * grid.scale[k])), 0), grid.top[k])
            index += ((quantised + grid.offsets[t, k]) // grid.n_tilings) * grid.strides[k]
        out[t] = index


@njit(inline=True)
def draw(uniforms: Uniforms) -> float:
    """The next uniform number of the stream."""
    k = uniforms.position[0]
    if k >= uniforms.values.size:
        raise IndexError("the stream of uniform random numbers is exhausted")
    uniforms.position[0] = k + 1
    return uniforms.values[k]


@njit(inline=True)
def action_value(learner: Learner, action: int, features: np.ndarray) -> float:
    """``Q(s, a) = sum_{i in F(s)} θ[a, i]`` (linear function approximation over binary features)."""
    q = 0.0
    for t in range(features.size):
        q += learner.weights[action, features[t]]
    return q


@njit(inline=True)
def choose_action(learner: Learner, features: np.ndarray, allowed: np.ndarray, epsilon: float,
                  uniforms: Uniforms) -> tuple[int, float]:
    """ε-greedy choice among ``allowed`` in the state with active ``features``; returns ``(a, Q(s, a))``."""
    explore = draw(uniforms) < epsilon
    pick = draw(uniforms)
    n = allowed.size
    if explore:  # a uniformly random allowed action
        action = allowed[min(int(pick * n), n - 1)]
        return action, action_value(learner, action, features)
    action, value, _ = greedy_pick(learner, features, allowed, pick)
    return action, value


@njit(inline=True)
def greedy_pick(learner: Learner, features: np.ndarray, allowed: np.ndarray, pick: float) -> tuple[int, float, int]:
    """The allowed action of largest value, ties broken by the uniform number ``pick``; returns ``(a, Q(s, a),
    number of tied actions)``.

    The values are computed once, into ``learner.action_values``, with the largest and its ties counted on the way;
    a NaN value (which only a diverged learner has) is the largest, tied with nothing, and then the first allowed
    action is returned.
    """
    n = allowed.size
    values = learner.action_values
    top, n_tied = -math.inf, 0
    for k in range(n):
        value = action_value(learner, allowed[k], features)
        values[k] = value
        if value > top:
            top, n_tied = value, 1
        elif value == top:
            n_tied += 1
        elif math.isnan(value):
            return allowed[0], values[0], 0
    chosen = min(int(pick * n_tied), n_tied - 1)  # ties broken at random
    for k in range(n):
        if values[k] == top:
            if chosen == 0:
                return allowed[k], top, n_tied
            chosen -= 1
    return allowed[0], values[0], n_tied  # not reached


@njit
def clear_traces(learner: Learner) -> None:
    """Set every eligibility trace to 0 (start of an episode)."""
    traces = learner.traces.ravel()
    for k in range(learner.n_traces[0]):
        traces[learner.trace_index[k]] = 0.0
    learner.n_traces[0] = 0


@njit(inline=True)
def learn(learner: Learner, action: int, features: np.ndarray, delta: float) -> float:
    """Traces and weights after the TD error ``delta`` of the pair (state with ``features``, ``action``).

    Returns ``Q_{t+1}(S_t, A_t) - Q_t(S_t, A_t)``, the change this update made to the pair's value.
    """
    return _learn(learner.weights.ravel(), learner.traces.ravel(), learner.trace_index, learner.n_traces,
                  learner.gamma * learner.lam, learner.trace_threshold, learner.replacing, learner.alpha,
                  action * learner.weights.shape[1], features, delta)


@njit
def _learn(weights: np.ndarray, traces: np.ndarray, index: np.ndarray, n_traces: np.ndarray, decay: float,
           threshold: float, replacing: bool, alpha: float, row: int, features: np.ndarray, delta: float) -> float:
    """:func:`learn` on the flat ``weights`` and ``traces`` (``row``: the flat position of the action's first
    feature; ``decay``: γ λ), so that its loops read plain arrays."""
    # e_t = γ λ e_{t-1} + ...   (eqs. 2.12, 2.14): decay every stored trace; forget those below the threshold
    n = n_traces[0]
    k = 0
    while k < n:
        j = index[k]
        e = traces[j] * decay
        if e < threshold or e == 0.0:
            traces[j] = 0.0
            n -= 1
            index[k] = index[n]
        else:
            traces[j] = e
            k += 1
    # ... + ∇_θ Q(S_t, A_t): 1 on the active features of A_t; accumulating adds it (eq. 2.12), replacing sets 1
    for t in range(features.size):
        j = row + features[t]
        if traces[j] == 0.0:
            index[n] = j
            n += 1
            traces[j] = 1.0
        elif replacing:
            traces[j] = 1.0
        else:
            traces[j] += 1.0
    n_traces[0] = n
    # θ_{t+1} = θ_t + α δ_t e_t   (eq. 2.13)
    alpha_delta = alpha * delta
    for k in range(n):
        j = index[k]
        weights[j] += alpha_delta * traces[j]
    change = 0.0
    for t in range(features.size):
        change += alpha_delta * traces[row + features[t]]
    return change


@njit(inline=True)
def _copy(source: np.ndarray, out: np.ndarray) -> None:
    """``out[:] = source`` for two int64 arrays of one size, as a plain loop."""
    for k in range(out.size):
        out[k] = source[k]


@njit(inline=True)
def start(learner: Learner, features: np.ndarray, allowed: np.ndarray, epsilon: float, uniforms: Uniforms) -> int:
    """Begin an episode in the state with active ``features``: clear the traces and choose ``A_0``."""
    clear_traces(learner)
    action, value = choose_action(learner, features, allowed, epsilon, uniforms)
    _copy(features, learner.features)
    learner.action[0] = action
    learner.value[0] = value
    return action


@njit(inline=True)
def step(learner: Learner, reward: float, next_features: np.ndarray, allowed: np.ndarray, epsilon: float,
         uniforms: Uniforms) -> tuple[int, float]:
    """One SARSA(λ) step into a non-terminal state; returns ``A_{t+1}`` and the value change of ``(S_t, A_t)``."""
    next_action, next_value = choose_action(learner, next_features, allowed, epsilon, uniforms)
    # δ_t = R_{t+1} + γ Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t)   (eq. 2.14)
    delta = reward + learner.gamma * next_value - learner.value[0]
    change = learn(learner, learner.action[0], learner.features, delta)
    _copy(next_features, learner.features)
    learner.action[0] = next_action
    learner.value[0] = action_value(learner, next_action, next_features)  # with θ_{t+1}
    return next_action, change


@njit(inline=True)
def end(learner: Learner, reward: float) -> float:
    """The step into a terminal state (``δ_t = R_{t+1} - Q(S_t, A_t)``); returns the value change of the pair."""
    return learn(learner, learner.action[0], learner.features, reward - learner.value[0])


@njit
def epsilon_information(rule: EpsilonRule, value_change: float) -> float:
    """``f_{t+1} = (1 - e^{-x}) / (1 + e^{-x}) * sum_{J_i in A} MoC(J_i)`` with ``x = |ΔQ| / value_unit``
    (eq. 4.2), for a value change ``ΔQ = Q_{t+1}(s, a) - Q_t(s, a)``."""
    x = abs(value_change) / rule.value_unit
    return -math.expm1(-x) / (1.0 + math.exp(-x)) * rule.summed_moc


@njit
def next_epsilon(rule: EpsilonRule, epsilon: float, value_change: float) -> float:
    """``ε_{t+1} = (1 - δ) ε_t + δ f_{t+1}`` (eq. 4.1), kept in ``[floor, 1 - floor]``."""
    updated = (1.0 - rule.delta) * epsilon + rule.delta * epsilon_information(rule, value_change)
    return min(max(updated, rule.floor), 1.0 - rule.floor)
