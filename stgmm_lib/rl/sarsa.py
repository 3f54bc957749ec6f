"""Gradient-descent SARSA(λ) for environments written in Python, driven one step at a time (thesis eqs. 2.11–2.14).

:class:`SarsaLambda` wraps the compiled kernel of :mod:`stgmm_lib.rl.kernel` (the same code Mountain Car and the
robot adaptation run) behind the RL-Glue style calls ``start``, ``step`` and ``end``, with the features of a state
given by any Python callable. The kit's own tasks call the kernel from compiled loops instead
(:mod:`~stgmm_lib.rl.mountain_car`, :mod:`~stgmm_lib.rl.lattice`), which saves the Python call per step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from . import kernel
from .jit import notice_if_plain
from .kernel import TRACE_KINDS

__all__ = ["SarsaLambda", "TRACE_KINDS"]


def _check_epsilon(epsilon: float) -> None:
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be a probability in [0, 1], got {epsilon}")


def _check_reward(reward: float) -> None:
    if not np.isfinite(reward):
        raise ValueError(f"reward must be a finite number, got {reward}: a NaN reward would spread to every weight")


class SarsaLambda:
    """Gradient-descent SARSA(λ) agent with linear function approximation and ε-greedy action selection.

    The agent is driven RL-Glue style: ``a = start(s)``, then ``a = step(r, s')`` after every transition and
    ``end(r)`` when the episode reaches a terminal state (an episode cut by a time limit simply ends after its last
    ``step``; the next ``start`` clears the traces).

    Parameters
    ----------
    features : callable
        ``features(state) -> ndarray of int`` giving the active binary feature indices of a state, each in
        ``[0, n_features)``; every state must have the same number of them.
    n_features : int
        Size of the feature index space.
    n_actions : int
        Size of the discrete action set; actions are the integers ``0 .. n_actions - 1``.
    alpha : float
        Step size applied to each active feature (with tile coding, pass the per-tiling value, e.g. ``0.5 / 8``).
    gamma : float
        Discount rate, in [0, 1].
    lam : float
        Trace decay parameter λ, in [0, 1].
    epsilon : float
        Probability of a uniformly random allowed action; may be changed between steps (attribute ``epsilon``).
    trace : {"replacing", "accumulating"}
        Eligibility trace variant.
    trace_threshold : float
        Traces below this value are forgotten.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Source of exploration and tie-breaking randomness (read through a :class:`~stgmm_lib.rl.kernel.RandomStream`).

    Attributes
    ----------
    weights : ndarray, shape (n_actions, n_features)
        The parameter vector θ.
    last_q_change : float
        ``Q_{t+1}(S_t, A_t) - Q_t(S_t, A_t)`` of the most recent update (used by adaptive ε schemes).
    """

    def __init__(
        self,
        features: Callable[[Any], np.ndarray],
        n_features: int,
        n_actions: int,
        *,
        alpha: float,
        gamma: float,
        lam: float,
        epsilon: float = 0.0,
        trace: str = "replacing",
        trace_threshold: float = 1e-6,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        if not callable(features):
            raise ValueError("features must be a callable state -> active feature indices")
        notice_if_plain()
        _check_epsilon(epsilon)
        if int(getattr(features, "n_features", 0)) > int(n_features):
            raise ValueError(f"n_features = {n_features} is smaller than the {features.n_features} features the "
                             "feature function (e.g. a TileCoder) produces; pass n_features=coder.n_features")
        self.features = features
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.epsilon = float(epsilon)
        self._settings = dict(alpha=alpha, gamma=gamma, lam=lam, trace=trace, trace_threshold=trace_threshold)
        # validates the settings; the learner is rebuilt once the number of active features is known
        self._learner = kernel.new_learner(self.n_actions, self.n_features, 1, **self._settings)
        self.weights = self._learner.weights
        self.stream = kernel.RandomStream(random_state)
        self._started = False
        self._allowed = np.arange(self.n_actions, dtype=np.int64)
        self.last_q_change = 0.0

    @property
    def allowed(self) -> np.ndarray:
        """Actions allowed since the last ``start``/``step`` that set them (sorted indices)."""
        return self._allowed

    def _features(self, state: Any) -> np.ndarray:
        phi = np.ascontiguousarray(self.features(state), dtype=np.int64).ravel()
        if phi.size == 0 or phi.min() < 0 or phi.max() >= self.n_features:
            raise ValueError(f"features(state) must be a non-empty array of indices in [0, {self.n_features}), "
                             f"got {phi}")
        if phi.size != self._learner.features.size:
            if self._started:
                raise ValueError(f"every state must have {self._learner.features.size} active features, got {phi.size}")
            self._learner = self._learner._replace(features=np.zeros(phi.size, dtype=np.int64))
        return phi

    def _check_allowed(self, allowed: Sequence[int] | np.ndarray | None) -> np.ndarray:
        if allowed is None:
            return self._allowed
        allowed_arr = np.unique(np.asarray(allowed, dtype=np.int64))
        if allowed_arr.size == 0 or allowed_arr[0] < 0 or allowed_arr[-1] >= self.n_actions:
            raise ValueError(f"allowed actions must be a non-empty subset of 0..{self.n_actions - 1}, got {allowed}")
        return allowed_arr

    def q_values(self, state: Any) -> np.ndarray:
        """Action values of all actions in a state, shape (n_actions,)."""
        return self.weights[:, self._features(state)].sum(axis=1)

    def greedy_action(self, state: Any, allowed: Sequence[int] | np.ndarray | None = None) -> int:
        """Greedy action in a state among the allowed ones (ties broken at random); does not learn."""
        phi, choices = self._features(state), self._check_allowed(allowed)
        return int(kernel.choose_action(self._learner, phi, choices, 0.0, self.stream.reserve(2))[0])

    def reset(self) -> None:
        """Forget everything learned: weights back to zero, traces cleared."""
        self.weights[:] = 0.0
        kernel.clear_traces(self._learner)

    def traces(self) -> np.ndarray:
        """Current eligibility traces e_t, shape (n_actions, n_features) (a copy)."""
        return self._learner.traces.copy()

    def start(self, state: Any, allowed: Sequence[int] | np.ndarray | None = None) -> int:
        """Begin an episode in ``state``: clear the traces and return the first action."""
        _check_epsilon(self.epsilon)
        self._started = False
        phi = self._features(state)
        self._allowed = self._check_allowed(allowed)
        self._started = True
        return int(kernel.start(self._learner, phi, self._allowed, self.epsilon, self.stream.reserve(2)))

    def step(self, reward: float, next_state: Any, allowed: Sequence[int] | np.ndarray | None = None) -> int:
        """Learn from a non-terminal transition and return the next action ``A_{t+1}``.

        Parameters
        ----------
        reward : float
            ``R_{t+1}``.
        next_state : object
            ``S_{t+1}`` (passed to ``features``).
        allowed : array-like of int, optional
            Actions allowed from ``S_{t+1}`` on; by default those of the previous call.
        """
        if not self._started:
            raise ValueError("step() called before start()")
        _check_reward(reward)
        _check_epsilon(self.epsilon)
        self._allowed = self._check_allowed(allowed)
        phi = self._features(next_state)
        action, self.last_q_change = kernel.step(self._learner, float(reward), phi, self._allowed, self.epsilon,
                                                 self.stream.reserve(2))
        return int(action)

    def end(self, reward: float) -> None:
        """Learn from the transition into a terminal state (``delta = R - Q(S_t, A_t)``) and close the episode."""
        if not self._started:
            raise ValueError("end() called before start()")
        _check_reward(reward)
        self.last_q_change = float(kernel.end(self._learner, float(reward)))
        self._started = False
