"""The reinforcement-learning path of the kit before the compiled kernel: numpy, one Python call per step.

This is the code of ``stgmm_lib.rl`` (sarsa.py, mountain_car.py, adaptation.py) as it was before SARSA(λ) ran in
the compiled kernel of ``stgmm_lib.rl.kernel``, kept unchanged apart from the drivers at the end, so that the
benchmarks can time the old path beside the new one in one run. It is not used by the library.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from stgmm_lib.rl import (
    EPSILON_FLOOR,
    N_JOINTS,
    POSITION_RANGE,
    VELOCITY_RANGE,
    AdaptationTask,
    JointActions,
    PlateauDetector,
    TileCoder,
    expansion_order,
)
from stgmm_lib.robot import RV2F

GOAL_POSITION = 0.5

TRACE_KINDS = ("replacing", "accumulating")
_PRUNE_EVERY = 16
"""Trace entries are checked against the threshold every this many updates."""
_RESCALE_BELOW = 1e-150


class SarsaLambda:
    """Gradient-descent SARSA(λ) agent with linear function approximation and ε-greedy action selection.

    The agent is driven RL-Glue style: ``a = start(s)``, then ``a = step(r, s')`` after every transition and
    ``end(r)`` when the episode reaches a terminal state (an episode cut by a time limit simply ends after its last
    ``step``; the next ``start`` clears the traces).

    Parameters
    ----------
    features : callable
        ``features(state) -> ndarray of int`` giving the active binary feature indices of a state, each in
        ``[0, n_features)``.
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
        Trace entries below this value are dropped.
    random_state : int or numpy.random.Generator, optional
        Source of exploration and tie-breaking randomness.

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
        if int(n_features) < 1 or int(n_actions) < 1:
            raise ValueError(f"n_features and n_actions must be >= 1, got {n_features} and {n_actions}")
        if not alpha > 0:
            raise ValueError(f"alpha must be > 0, got {alpha}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lam must be in [0, 1], got {lam}")
        if trace not in TRACE_KINDS:
            raise ValueError(f"trace must be one of {TRACE_KINDS}, got {trace!r}")
        if not trace_threshold > 0:
            raise ValueError(f"trace_threshold must be > 0, got {trace_threshold}")
        self.features = features
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.alpha = float(alpha)
        self.gamma = float(gamma)
        self.lam = float(lam)
        self.epsilon = float(epsilon)
        self.trace = trace
        self.trace_threshold = float(trace_threshold)
        self.rng = np.random.default_rng(random_state)
        self.weights = np.zeros((self.n_actions, self.n_features))
        self._flat = self.weights.reshape(-1)
        # e = _trace_scale * _trace on the indices _trace_idx (decaying all traces is one scalar multiplication)
        self._trace = np.zeros(self._flat.size)
        self._trace_scale = 1.0
        self._in_trace = np.zeros(self._flat.size, dtype=bool)
        self._trace_idx = np.zeros(0, dtype=np.int64)
        self._since_prune = 0
        self._phi: np.ndarray | None = None
        self._action = -1
        self._q_sa = 0.0
        self._allowed = np.arange(self.n_actions)
        self._allowed_col = self._allowed[:, None]
        self.last_q_change = 0.0

    @property
    def allowed(self) -> np.ndarray:
        """Actions allowed since the last ``start``/``step`` that set them (sorted indices)."""
        return self._allowed

    # ------------------------------------------------------------------ values and policy
    def _features(self, state: Any) -> np.ndarray:
        return np.asarray(self.features(state), dtype=np.int64)

    def q_values(self, state: Any) -> np.ndarray:
        """Action values of all actions in a state, shape (n_actions,)."""
        return self.weights[:, self._features(state)].sum(axis=1)

    def _check_allowed(self, allowed: Sequence[int] | np.ndarray | None) -> np.ndarray:
        if allowed is self._allowed:
            return self._allowed
        if allowed is None:
            return np.arange(self.n_actions)
        allowed_arr = np.unique(np.asarray(allowed, dtype=np.int64))
        if allowed_arr.size == 0 or allowed_arr[0] < 0 or allowed_arr[-1] >= self.n_actions:
            raise ValueError(f"allowed actions must be a non-empty subset of 0..{self.n_actions - 1}, got {allowed}")
        return allowed_arr

    def _choose(self, phi: np.ndarray, allowed: np.ndarray, epsilon: float) -> tuple[int, float]:
        """ε-greedy action among ``allowed`` and its value."""
        if epsilon > 0.0 and self.rng.random() < epsilon:
            action = int(allowed[self.rng.integers(allowed.size)])
            return action, float(self.weights[action, phi].sum())
        q = self.weights[allowed[:, None] if allowed is not self._allowed else self._allowed_col, phi].sum(axis=1).tolist()
        top = max(q)
        best = [i for i, value in enumerate(q) if value == top]
        pick = best[0] if len(best) == 1 else best[int(self.rng.integers(len(best)))]
        return int(allowed[pick]), top

    def greedy_action(self, state: Any, allowed: Sequence[int] | np.ndarray | None = None) -> int:
        """Greedy action in a state among the allowed ones (ties broken at random); does not learn."""
        return self._choose(self._features(state), self._check_allowed(allowed), 0.0)[0]

    # ------------------------------------------------------------------ learning
    def reset(self) -> None:
        """Forget everything learned: weights back to zero, traces cleared."""
        self.weights[:] = 0.0
        self._clear_traces()

    def _clear_traces(self) -> None:
        self._trace[self._trace_idx] = 0.0
        self._in_trace[self._trace_idx] = False
        self._trace_idx = np.zeros(0, dtype=np.int64)
        self._trace_scale = 1.0
        self._since_prune = 0

    def traces(self) -> np.ndarray:
        """Current eligibility traces e_t, shape (n_actions, n_features) (a copy)."""
        return (self._trace * self._trace_scale).reshape(self.n_actions, self.n_features)

    def start(self, state: Any, allowed: Sequence[int] | np.ndarray | None = None) -> int:
        """Begin an episode in ``state``: clear the traces and return the first action."""
        self._clear_traces()
        self._allowed = self._check_allowed(allowed)
        self._allowed_col = self._allowed[:, None]
        self._phi = self._features(state)
        self._action, self._q_sa = self._choose(self._phi, self._allowed, self.epsilon)
        return self._action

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
        if self._phi is None:
            raise ValueError("step() called before start()")
        if allowed is not None:
            self._allowed = self._check_allowed(allowed)
            self._allowed_col = self._allowed[:, None]
        phi_next = self._features(next_state)
        action_next, q_next = self._choose(phi_next, self._allowed, self.epsilon)
        self._learn(reward + self.gamma * q_next - self._q_sa)
        self._phi, self._action = phi_next, action_next
        self._q_sa = float(self.weights[action_next, phi_next].sum())
        return action_next

    def end(self, reward: float) -> None:
        """Learn from the transition into a terminal state (``delta = R - Q(S_t, A_t)``) and close the episode."""
        if self._phi is None:
            raise ValueError("end() called before start()")
        self._learn(reward - self._q_sa)
        self._phi = None

    def _learn(self, delta: float) -> None:
        flat_sa = self._action * self.n_features + self._phi
        trace = self._trace
        # e_t = gamma * lambda * e_{t-1} + grad Q(S_t, A_t)   (eq. 2.14), kept sparse and scaled
        decay = self.gamma * self.lam
        idx = self._trace_idx
        if decay == 0.0:
            self._clear_traces()
            idx = self._trace_idx
        elif idx.size:
            self._trace_scale *= decay
            self._since_prune += 1
            if self._since_prune >= _PRUNE_EVERY or self._trace_scale < _RESCALE_BELOW:
                self._since_prune = 0
                trace[idx] *= self._trace_scale
                self._trace_scale = 1.0
                dropped = trace[idx] < self.trace_threshold
                if dropped.any():
                    trace[idx[dropped]] = 0.0
                    self._in_trace[idx[dropped]] = False
                    idx = idx[~dropped]
                    self._trace_idx = idx
        new = flat_sa[~self._in_trace[flat_sa]]
        if new.size:
            if new.size > 1:
                new = np.unique(new)
            self._in_trace[new] = True
            idx = np.concatenate([idx, new])
            self._trace_idx = idx
        unit = 1.0 / self._trace_scale
        if self.trace == "replacing":
            trace[flat_sa] = unit
            grad_dot_trace = float(flat_sa.size)
        else:
            np.add.at(trace, flat_sa, unit)
            grad_dot_trace = float(trace[flat_sa].sum()) * self._trace_scale
        # theta_{t+1} = theta_t + alpha * delta_t * e_t   (eq. 2.13)
        step = self.alpha * delta
        self._flat[idx] += (step * self._trace_scale) * trace[idx]
        self.last_q_change = step * grad_dot_trace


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
        velocity = self.velocity + 0.001 * (action - 1) - 0.0025 * math.cos(3.0 * self.position)
        velocity = min(max(velocity, VELOCITY_RANGE[0]), VELOCITY_RANGE[1])
        position = self.position + velocity
        if position <= POSITION_RANGE[0]:
            position = POSITION_RANGE[0]
            velocity = max(velocity, 0.0)
        position = min(position, POSITION_RANGE[1])
        self.position, self.velocity = position, velocity
        return (position, velocity), -1.0, position >= GOAL_POSITION


def numpy_flange_position(q: np.ndarray) -> np.ndarray:
    """Flange positions of the RV-2F, mm, shape (N, 3), for joint angles q (N, 6) in radians (numpy kinematics)."""
    return RV2F().fk(q)[..., :3, 3]


class AdaptiveEpsilon:
    """Eqs. 4.1-4.2 in plain Python, as before (MoC as fractions of the joints in the action space)."""

    def __init__(self, moc: Sequence[float], active_joints: Iterable[int], *, epsilon0: float, delta: float,
                 value_unit: float) -> None:
        moc_arr = np.asarray(moc, dtype=float)
        self.moc = moc_arr / 100.0 if abs(moc_arr.sum() - 100.0) < 1.0 else moc_arr
        self.delta, self.value_unit, self.value = float(delta), float(value_unit), float(epsilon0)
        self.set_active(active_joints)

    def set_active(self, active_joints: Iterable[int]) -> None:
        self.active_moc = float(self.moc[sorted(set(active_joints))].sum())

    def update(self, q_change: float) -> float:
        x = abs(float(q_change)) / self.value_unit
        f = -math.expm1(-x) / (1.0 + math.exp(-x)) * self.active_moc
        eps = (1.0 - self.delta) * self.value + self.delta * f
        self.value = float(min(max(eps, EPSILON_FLOOR), 1.0 - EPSILON_FLOOR))
        return self.value


class _Environment:
    """Lattice of joint offsets (integer multiples of one step) with cached kinematics and features.

    A lattice point is a tuple of 6 ints. When a point is visited for the first time, it and its 12 neighbours are
    evaluated in one vectorised forward-kinematics call, so most later visits are cache hits.
    """

    def __init__(self, task: AdaptationTask, actions: JointActions) -> None:
        self.task = task
        self.coder = task.coder()
        self._step = actions.step_rad
        self._q_end = task.end_posture
        lo, hi = task.joint_limits[:, 0], task.joint_limits[:, 1]
        self._k_low = tuple(int(v) for v in np.ceil((lo - self._q_end) / self._step - 1e-9))
        self._k_high = tuple(int(v) for v in np.floor((hi - self._q_end) / self._step + 1e-9))
        self._tolerance = task.tolerance_mm
        self._cache: dict[tuple[int, ...], tuple[np.ndarray, float]] = {}
        self.k: tuple[int, ...] = (0,) * N_JOINTS
        self._visit(self.k)

    def _neighbours(self, k: tuple[int, ...]) -> list[tuple[int, ...]]:
        out = []
        for j in range(N_JOINTS):
            for sign in (1, -1):
                v = k[j] + sign
                if self._k_low[j] <= v <= self._k_high[j]:
                    out.append(k[:j] + (v,) + k[j + 1 :])
        return out

    def _visit(self, k: tuple[int, ...]) -> None:
        if k in self._cache:
            return
        batch = [k] + [n for n in self._neighbours(k) if n not in self._cache]
        positions = numpy_flange_position(self._q_end + np.array(batch, dtype=float) * self._step)
        features = self.coder.encode(positions)
        distances = np.linalg.norm(self.task.goal_mm - positions, axis=1)
        for point, phi, d in zip(batch, features, distances, strict=True):
            self._cache[point] = (phi, float(d))

    def features(self, key: tuple[int, ...]) -> np.ndarray:
        return self._cache[key][0]

    def distance(self, key: tuple[int, ...]) -> float:
        return self._cache[key][1]

    def reset(self) -> tuple[int, ...]:
        self.k = (0,) * N_JOINTS
        return self.k

    def step(self, action: int) -> tuple[tuple[int, ...], float, bool]:
        joint, direction = divmod(int(action), 2)
        v = self.k[joint] + (1 if direction == 0 else -1)
        if self._k_low[joint] <= v <= self._k_high[joint]:
            self.k = self.k[:joint] + (v,) + self.k[joint + 1 :]
            self._visit(self.k)
        d = self._cache[self.k][1]
        return self.k, -d, d <= self._tolerance

    def offset_rad(self) -> np.ndarray:
        return np.array(self.k, dtype=float) * self._step


class _Learner:
    """Shared trial loop of both algorithms."""

    def __init__(self, task: AdaptationTask, initial_joints: Iterable[int], *, alpha: float, lam: float,
                 gamma: float, epsilon: float, trace: str, rng: np.random.Generator) -> None:
        self.task = task
        self.active = _check_initial(initial_joints)
        self.allowed = JointActions.allowed(self.active)
        self.events: list[tuple[int, str]] = []
        self.env = _Environment(task, JointActions(task.step_deg))
        self.agent = SarsaLambda(self.env.features, self.env.coder.n_features, JointActions.n_actions,
                                 alpha=alpha / task.n_tilings, gamma=gamma, lam=lam, epsilon=epsilon, trace=trace,
                                 random_state=rng)
        self.returns: list[float] = []
        self.end_errors: list[float] = []
        self.epsilons: list[float] = []
        self.n_active: list[int] = []
        self.stable_trials = task.stable_trials
        self.streak = 0
        self.solved = False
        self.greedy_offset = np.zeros(N_JOINTS)
        self.greedy_error = float("nan")
        self.n_steps = 0

    def add_joint(self, joint: int, trial: int, description: str) -> None:
        """Add a 0-based joint to the action space after ``trial``, recording ``description`` as an event."""
        self.active = sorted(self.active + [int(joint)])
        self.allowed = JointActions.allowed(self.active)
        self.events.append((trial, description))

    def trial(self, adaptive: AdaptiveEpsilon | None) -> tuple[float, bool]:
        """Run one learning trial; with ``adaptive``, update ε once afterwards (eqs. 4.1-4.2, t = trial)."""
        env, agent = self.env, self.agent
        start = env.reset()
        action = agent.start(start, self.allowed)
        first_action, first_value = action, agent.q_values(start)[action]
        accumulated, reached = 0.0, False
        for _ in range(self.task.max_steps):
            key, reward, reached = env.step(action)
            self.n_steps += 1
            accumulated += reward
            if reached:
                agent.end(reward)
                break
            action = agent.step(reward, key)
        if adaptive is not None:
            agent.epsilon = adaptive.update(agent.q_values(start)[first_action] - first_value)
        self.returns.append(accumulated)
        self.end_errors.append(env.distance(env.k))
        self.epsilons.append(agent.epsilon)
        self.n_active.append(len(self.active))
        return accumulated, reached

    def greedy(self) -> bool:
        """Roll the greedy policy out from the unadapted trajectory (no learning); True if it reaches the goal."""
        env, agent = self.env, self.agent
        key = env.reset()
        reached = env.distance(key) <= self.task.tolerance_mm
        for _ in range(self.task.max_steps):
            if reached:
                break
            key, _, reached = env.step(agent.greedy_action(key, agent.allowed))
        self.greedy_offset, self.greedy_error = env.offset_rad(), env.distance(key)
        return reached

    def converged(self) -> bool:
        """Convergence test after a trial: the greedy policy has reached the goal after ``stable_trials`` trials in
        a row (``self.solved`` tells whether it reached it after this one)."""
        self.solved = self.greedy()
        self.streak = self.streak + 1 if self.solved else 0
        return self.streak >= self.stable_trials


def _check_initial(initial_joints: Iterable[int]) -> list[int]:
    return sorted({int(j) for j in initial_joints})


def mountain_car_curve(n_runs: int, n_episodes: int, alpha: float, lam: float, seed: int = 0, *,
                       trace: str = "replacing", max_steps: int = 20_000) -> np.ndarray:
    """Steps per episode, shape (n_runs, n_episodes): the old ``mountain_car_curve`` (same seeds per run)."""
    runs = []
    for run_seed in np.random.SeedSequence(seed).spawn(int(n_runs)):
        env_seed, agent_seed = run_seed.spawn(2)
        env = MountainCar(np.random.default_rng(env_seed))
        coder = TileCoder(low=[POSITION_RANGE[0], VELOCITY_RANGE[0]], high=[GOAL_POSITION, VELOCITY_RANGE[1]],
                          n_tiles=8, n_tilings=8)
        agent = SarsaLambda(coder, coder.n_features, MountainCar.n_actions, alpha=alpha / coder.n_tilings, gamma=1.0,
                            lam=lam, epsilon=0.0, trace=trace, random_state=np.random.default_rng(agent_seed))
        steps = np.zeros(n_episodes, dtype=np.int64)
        for episode in range(n_episodes):
            action = agent.start(np.array(env.reset()))
            n_steps = 0
            while n_steps < max_steps:
                n_steps += 1
                state, reward, terminal = env.step(action)
                if terminal:
                    agent.end(reward)
                    break
                action = agent.step(reward, np.array(state))
            steps[episode] = n_steps
        runs.append(steps)
    return np.stack(runs)


def run_static_as(task: AdaptationTask, *, initial_joints: Iterable[int], random_state: Any, epsilon: float = 0.1,
                  abort_after: int = 2000, max_trials: int = 20_000) -> tuple[int, bool, int]:
    """The old Static_AS with the thesis parameters; returns (trials, converged, SARSA steps)."""
    rng = np.random.default_rng(random_state)
    learner = _Learner(task, initial_joints, alpha=0.5, lam=0.9, gamma=0.9, epsilon=epsilon, trace="replacing",
                       rng=rng)
    in_phase = 0
    for trial in range(1, int(max_trials) + 1):
        learner.trial(None)
        if learner.converged():
            return trial, True, learner.n_steps
        in_phase += 1
        remaining = [j for j in range(N_JOINTS) if j not in learner.active]
        if in_phase >= abort_after and remaining:
            added = int(remaining[rng.integers(len(remaining))])
            learner.add_joint(added, trial, f"abort and restart with J{added + 1} added")
            learner.agent.reset()
            learner.streak = 0
            in_phase = 0
    return int(max_trials), False, learner.n_steps


def run_dynamic_as(task: AdaptationTask, *, initial_joints: Iterable[int], moc: Sequence[float], random_state: Any,
                   window: int = 150, band: float = 150.0, max_trials: int = 20_000) -> tuple[int, bool, int]:
    """The old Dynamic_AS with the thesis parameters; returns (trials, converged, SARSA steps)."""
    rng = np.random.default_rng(random_state)
    learner = _Learner(task, initial_joints, alpha=0.5, lam=0.9, gamma=0.9, epsilon=0.1, trace="replacing", rng=rng)
    queue = list(expansion_order(moc, learner.active))
    adaptive = AdaptiveEpsilon(moc, learner.active, epsilon0=0.1, delta=0.3, value_unit=1000.0)
    plateau = PlateauDetector(window=window, band=band)
    for trial in range(1, int(max_trials) + 1):
        accumulated, reached = learner.trial(adaptive)
        if learner.converged():
            return trial, True, learner.n_steps
        if plateau.update(accumulated, reached or learner.solved) and queue:
            added = queue.pop(0)
            learner.add_joint(added, trial, f"J{added + 1} added")
            adaptive.set_active(learner.active)
            plateau.reset()
    return int(max_trials), False, learner.n_steps
