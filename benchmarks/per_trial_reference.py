"""The robot adaptation procedure and Mountain Car as the kit ran them before the compiled procedure.

A frozen copy of the kernels of ``stgmm_lib.rl`` (kernel.py, lattice.py, the trial loop of adaptation.py and the
episode loop of mountain_car.py) as they were when every learning trial and every greedy check was one compiled call
driven from Python, with a numpy array allocated in every action choice and every forward kinematics. The benchmarks
run it beside the library, in one process, and check that both give the same results. It is not used by the library.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from stgmm_lib.rl import TileCoder
from stgmm_lib.rl.action_space import N_JOINTS, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from stgmm_lib.rl.adaptation import AdaptationResult, AdaptationTask
from stgmm_lib.rl.jit import njit
from stgmm_lib.rl.kernel import (
    EPSILON_PER_STEP,
    EPSILON_PER_TRIAL,
    TRACE_KINDS,
    EpsilonRule,
    RandomStream,
    TileGrid,
    Uniforms,
    fixed_epsilon,
)
from stgmm_lib.rl.lattice import DHChain, Lattice, TrialOutcome
from stgmm_lib.rl.mountain_car import GOAL_POSITION, POSITION_RANGE, VELOCITY_RANGE, MountainCar
from stgmm_lib.rl.settings import start_return

__all__ = ["run_static_as", "run_dynamic_as", "mountain_car_curve"]

_ACTIONS = np.arange(3, dtype=np.int64)


class Learner(NamedTuple):
    """State and parameters of one SARSA(λ) learner (see :func:`new_learner`).

    Attributes
    ----------
    weights : ndarray, shape (n_actions, n_features)
        θ.
    traces : ndarray, shape (n_actions, n_features)
        Eligibility traces e.
    trace_actions, trace_features : ndarray of int64, shape (n_actions * n_features,)
        The pairs whose trace is not zero are ``(trace_actions[k], trace_features[k])`` for ``k < n_traces[0]``.
    n_traces : ndarray of int64, shape (1,)
        Number of stored traces.
    features : ndarray of int64, shape (n_active,)
        Active features of the current state ``S_t``.
    action : ndarray of int64, shape (1,)
        Current action ``A_t``.
    value : ndarray, shape (1,)
        ``Q(S_t, A_t)`` with the current weights.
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
    trace_actions: np.ndarray
    trace_features: np.ndarray
    n_traces: np.ndarray
    features: np.ndarray
    action: np.ndarray
    value: np.ndarray
    alpha: float
    gamma: float
    lam: float
    replacing: bool
    trace_threshold: float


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
        trace_actions=np.zeros(size, dtype=np.int64), trace_features=np.zeros(size, dtype=np.int64),
        n_traces=np.zeros(1, dtype=np.int64), features=np.zeros(int(n_active), dtype=np.int64),
        action=np.zeros(1, dtype=np.int64), value=np.zeros(1), alpha=float(alpha), gamma=float(gamma),
        lam=float(lam), replacing=trace == "replacing", trace_threshold=float(trace_threshold),
    )


@njit
def active_tiles(grid: TileGrid, state: np.ndarray, out: np.ndarray) -> None:
    """Write the active feature of every tiling (one tile per tiling) of ``state`` into ``out`` (n_tilings,)."""
    for t in range(grid.n_tilings):
        index = grid.tiling_base[t]
        for k in range(state.size):
            quantised = min(max(int(math.floor((state[k] - grid.low[k]) * grid.scale[k])), 0), grid.top[k])
            index += ((quantised + grid.offsets[t, k]) // grid.n_tilings) * grid.strides[k]
        out[t] = index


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
def draw(uniforms: Uniforms) -> float:
    """The next uniform number of the stream."""
    k = uniforms.position[0]
    if k >= uniforms.values.size:
        raise IndexError("the stream of uniform random numbers is exhausted")
    uniforms.position[0] = k + 1
    return uniforms.values[k]


@njit
def action_value(learner: Learner, action: int, features: np.ndarray) -> float:
    """``Q(s, a) = sum_{i in F(s)} θ[a, i]`` (linear function approximation over binary features)."""
    q = 0.0
    for i in features:
        q += learner.weights[action, i]
    return q


@njit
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


@njit
def greedy_pick(learner: Learner, features: np.ndarray, allowed: np.ndarray, pick: float) -> tuple[int, float, int]:
    """The allowed action of largest value, ties broken by the uniform number ``pick``; returns ``(a, Q(s, a),
    number of tied actions)``."""
    n = allowed.size
    values = np.empty(n)
    for k in range(n):
        values[k] = action_value(learner, allowed[k], features)
    top = values.max()
    n_tied = 0
    for k in range(n):
        if values[k] == top:
            n_tied += 1
    chosen = min(int(pick * n_tied), n_tied - 1)  # ties broken at random
    for k in range(n):
        if values[k] == top:
            if chosen == 0:
                return allowed[k], top, n_tied
            chosen -= 1
    return allowed[0], values[0], n_tied  # not reached unless a value is NaN


@njit
def clear_traces(learner: Learner) -> None:
    """Set every eligibility trace to 0 (start of an episode)."""
    for k in range(learner.n_traces[0]):
        learner.traces[learner.trace_actions[k], learner.trace_features[k]] = 0.0
    learner.n_traces[0] = 0


@njit
def learn(learner: Learner, action: int, features: np.ndarray, delta: float) -> float:
    """Traces and weights after the TD error ``delta`` of the pair (state with ``features``, ``action``).

    Returns ``Q_{t+1}(S_t, A_t) - Q_t(S_t, A_t)``, the change this update made to the pair's value.
    """
    traces, acts, feats = learner.traces, learner.trace_actions, learner.trace_features
    # e_t = γ λ e_{t-1} + ...   (eqs. 2.12, 2.14): decay every stored trace; forget those below the threshold
    decay = learner.gamma * learner.lam
    n = learner.n_traces[0]
    k = 0
    while k < n:
        e = traces[acts[k], feats[k]] * decay
        if e < learner.trace_threshold or e == 0.0:
            traces[acts[k], feats[k]] = 0.0
            n -= 1
            acts[k], feats[k] = acts[n], feats[n]
        else:
            traces[acts[k], feats[k]] = e
            k += 1
    # ... + ∇_θ Q(S_t, A_t): 1 on the active features of A_t; accumulating adds it (eq. 2.12), replacing sets 1
    for i in features:
        if traces[action, i] == 0.0:
            acts[n], feats[n] = action, i
            n += 1
            traces[action, i] = 1.0
        elif learner.replacing:
            traces[action, i] = 1.0
        else:
            traces[action, i] += 1.0
    learner.n_traces[0] = n
    # θ_{t+1} = θ_t + α δ_t e_t   (eq. 2.13)
    alpha_delta = learner.alpha * delta
    for k in range(n):
        learner.weights[acts[k], feats[k]] += alpha_delta * traces[acts[k], feats[k]]
    change = 0.0
    for i in features:
        change += alpha_delta * traces[action, i]
    return change


@njit
def start(learner: Learner, features: np.ndarray, allowed: np.ndarray, epsilon: float, uniforms: Uniforms) -> int:
    """Begin an episode in the state with active ``features``: clear the traces and choose ``A_0``."""
    clear_traces(learner)
    action, value = choose_action(learner, features, allowed, epsilon, uniforms)
    learner.features[:] = features
    learner.action[0] = action
    learner.value[0] = value
    return action


@njit
def step(learner: Learner, reward: float, next_features: np.ndarray, allowed: np.ndarray, epsilon: float,
         uniforms: Uniforms) -> tuple[int, float]:
    """One SARSA(λ) step into a non-terminal state; returns ``A_{t+1}`` and the value change of ``(S_t, A_t)``."""
    next_action, next_value = choose_action(learner, next_features, allowed, epsilon, uniforms)
    # δ_t = R_{t+1} + γ Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t)   (eq. 2.14)
    delta = reward + learner.gamma * next_value - learner.value[0]
    change = learn(learner, learner.action[0], learner.features, delta)
    learner.features[:] = next_features
    learner.action[0] = next_action
    learner.value[0] = action_value(learner, next_action, next_features)  # with θ_{t+1}
    return next_action, change


@njit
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


@njit
def flange_position(chain: DHChain, q: np.ndarray, out: np.ndarray) -> None:
    """Flange position (mm) of posture ``q`` (radians): the translation of ``T_01 T_12 ... T_56``, into ``out``."""
    rotation = np.eye(3)  # R_0j, the rotation of frame j in the base frame
    out[:] = 0.0  # p_0j, the origin of frame j
    for j in range(6):
        theta = chain.joint_sign[j] * q[j] + chain.joint_offset_rad[j]
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa, a, d = chain.cos_alpha[j], chain.sin_alpha[j], chain.a_mm[j], chain.d_mm[j]
        for r in range(3):
            x, y, z = rotation[r, 0], rotation[r, 1], rotation[r, 2]
            # p <- p + R (a cos θ, a sin θ, d), the translation of T_{j-1,j}
            out[r] += x * a * ct + y * a * st + z * d
            # R <- R Rz(θ) Rx(α), whose columns are (cθ, sθ, 0), (-sθ cα, cθ cα, sα), (sθ sα, -cθ sα, cα)
            rotation[r, 0] = x * ct + y * st
            rotation[r, 1] = -x * st * ca + y * ct * ca + z * sa
            rotation[r, 2] = x * st * sa - y * ct * sa + z * ca


@njit
def observe(lattice: Lattice, grid: TileGrid, k: np.ndarray, features: np.ndarray) -> float:
    """Features of lattice point ``k`` (into ``features``) and its distance from the goal, mm."""
    q = np.empty(6)
    for j in range(6):
        q[j] = lattice.q_end[j] + k[j] * lattice.step_rad[j]
    position = np.empty(3)
    flange_position(lattice.chain, q, position)
    active_tiles(grid, position, features)
    squared = 0.0
    for r in range(3):
        squared += (lattice.goal_mm[r] - position[r]) ** 2
    return math.sqrt(squared)


@njit
def move(lattice: Lattice, k: np.ndarray, action: int) -> None:
    """Action ``2 j`` adds one step to joint ``j``, ``2 j + 1`` subtracts one; a move past a joint limit is void."""
    joint = action // 2
    moved = k[joint] + (1 if action % 2 == 0 else -1)
    if lattice.k_low[joint] <= moved <= lattice.k_high[joint]:
        k[joint] = moved


@njit
def learning_trial(learner: Learner, grid: TileGrid, lattice: Lattice, allowed: np.ndarray, epsilon: float,
                   rule: EpsilonRule, uniforms: Uniforms) -> TrialOutcome:
    """One trial from the unadapted trajectory (``k = 0``) with SARSA(λ) learning.

    Ends in the goal (terminal: no bootstrap) or after ``lattice.max_steps`` actions (the last update bootstraps).
    With ``rule.kind == EPSILON_PER_STEP`` ε follows eq. 4.1 after every update, with ``EPSILON_PER_TRIAL`` once at
    the end, from the change the trial made to ``Q(s_0, a_0)``.
    """
    k = np.zeros(6, dtype=np.int64)
    start_features = np.empty(grid.n_tilings, dtype=np.int64)
    features = np.empty(grid.n_tilings, dtype=np.int64)
    observe(lattice, grid, k, start_features)
    first_action = start(learner, start_features, allowed, epsilon, uniforms)
    first_value = learner.value[0]
    action = first_action
    accumulated, reached, steps, distance = 0.0, False, 0, math.nan
    while steps < lattice.max_steps and not reached:
        move(lattice, k, action)
        steps += 1
        distance = observe(lattice, grid, k, features)
        reward = -distance  # R_{t+1} = -||s* - s_{t+1}||
        accumulated += reward
        reached = distance <= lattice.tolerance_mm
        if reached:
            change = end(learner, reward)
        else:
            action, change = step(learner, reward, features, allowed, epsilon, uniforms)
        if rule.kind == EPSILON_PER_STEP:
            epsilon = next_epsilon(rule, epsilon, change)
    if rule.kind == EPSILON_PER_TRIAL:
        change = action_value(learner, first_action, start_features) - first_value  # Q_{t+1}(s_0, a_0) - Q_t
        epsilon = next_epsilon(rule, epsilon, change)
    return TrialOutcome(accumulated, reached, steps, distance, epsilon)


@njit
def lattice_key(lattice: Lattice, k: np.ndarray) -> int:
    """One integer per lattice point: ``k - k_low`` in the mixed radix of the lattice's ranges (the RV-2F's six
    ranges in 1-degree steps multiply to about 10^15 points, well within int64)."""
    key = 0
    for j in range(6):
        key = key * (lattice.k_high[j] - lattice.k_low[j] + 1) + (k[j] - lattice.k_low[j])
    return key


@njit
def greedy_rollout(learner: Learner, grid: TileGrid, lattice: Lattice, allowed: np.ndarray, uniforms: Uniforms,
                   k: np.ndarray) -> tuple[bool, float]:
    """The greedy policy (ε = 0, ties at random, no learning) from ``k = 0``; returns (reached, distance in mm).

    ``k`` holds the lattice point where the rollout ended. While no tie has been broken the policy is a fixed
    function of the lattice point, so a point visited twice means an endless cycle: the rollout stops there (it
    would not reach the goal within ``lattice.max_steps`` actions either) and skips the random numbers of the steps
    it leaves out, so that the stream is read as if it had gone on (two numbers per action).
    """
    k[:] = 0
    features = np.empty(grid.n_tilings, dtype=np.int64)
    distance = observe(lattice, grid, k, features)
    reached = distance <= lattice.tolerance_mm
    visited = np.empty(lattice.max_steps + 1, dtype=np.int64)
    visited[0] = lattice_key(lattice, k)
    deterministic = True
    for step in range(lattice.max_steps):
        if reached:
            break
        draw(uniforms)  # the exploration number of an ε-greedy choice (ε = 0: never explores)
        action, _, n_tied = greedy_pick(learner, features, allowed, draw(uniforms))
        deterministic = deterministic and n_tied == 1
        move(lattice, k, action)
        distance = observe(lattice, grid, k, features)
        reached = distance <= lattice.tolerance_mm
        key = lattice_key(lattice, k)
        if lattice.track_cycles and deterministic and not reached and _seen(visited, step + 1, key):
            uniforms.position[0] += 2 * (lattice.max_steps - step - 1)
            break
        visited[step + 1] = key
    return reached, distance


@njit
def _seen(visited: np.ndarray, n: int, key: int) -> bool:
    """Whether ``key`` is among the first ``n`` entries of ``visited`` (most recent first: cycles are short)."""
    for i in range(n - 1, -1, -1):
        if visited[i] == key:
            return True
    return False


@njit
def _episode(learner: Learner, grid: TileGrid, position: float, max_steps: int, uniforms: Uniforms) -> int:
    """One episode from ``(position, 0)`` with ε = 0 and reward -1 per step; returns its number of steps."""
    state = np.array([position, 0.0])
    features = np.empty(grid.n_tilings, dtype=np.int64)
    active_tiles(grid, state, features)
    action = start(learner, features, _ACTIONS, 0.0, uniforms)
    for n_steps in range(1, max_steps + 1):
        state[0], state[1] = mountain_car_step(state[0], state[1], action)
        if state[0] >= GOAL_POSITION:
            end(learner, -1.0)
            return n_steps
        active_tiles(grid, state, features)
        action, _ = step(learner, -1.0, features, _ACTIONS, 0.0, uniforms)
    return max_steps


def _one_run(n_episodes: int, alpha: float, lam: float, trace: str, seed: np.random.SeedSequence, max_steps: int) -> np.ndarray:
    env_seed, agent_seed = seed.spawn(2)
    env = MountainCar(np.random.default_rng(env_seed))
    coder = TileCoder(low=[POSITION_RANGE[0], VELOCITY_RANGE[0]], high=[GOAL_POSITION, VELOCITY_RANGE[1]],
                      n_tiles=8, n_tilings=8)
    learner = new_learner(MountainCar.n_actions, coder.n_features, coder.n_tilings,
                                 alpha=alpha / coder.n_tilings, gamma=1.0, lam=lam, trace=trace)
    grid = coder.grid()
    stream = RandomStream(agent_seed)
    steps = np.zeros(n_episodes, dtype=np.int64)
    for episode in range(n_episodes):
        position, _ = env.reset()
        steps[episode] = _episode(learner, grid, position, max_steps, stream.reserve(2 * (max_steps + 1)))
    return steps


class _Learner:
    """Shared trial loop of both algorithms: one compiled call per trial and one per greedy check.

    The random numbers of the learning trials (exploration, ties, the joints Static_AS adds) come from ``stream``,
    in order; those of the greedy checks (ties) from ``greedy_stream``, which may be the same stream.
    """

    def __init__(self, task: AdaptationTask, initial_joints: Iterable[int], *, alpha: float, lam: float,
                 gamma: float, trace: str, stream: RandomStream, greedy_stream: RandomStream,
                 initial_value: float) -> None:
        self.task = task
        self.active = _check_initial(initial_joints)
        self.allowed = JointActions.allowed(self.active)
        self.events: list[tuple[int, str]] = []
        coder = task.coder()
        self.grid = coder.grid()
        self.lattice = task.lattice()
        self.initial_value = float(initial_value)
        self.state = new_learner(JointActions.n_actions, coder.n_features, task.n_tilings,
                                 alpha=alpha / task.n_tilings, gamma=gamma, lam=lam, trace=trace,
                                 initial_value=self.initial_value)
        self.stream = stream
        self.greedy_stream = greedy_stream
        self.returns: list[float] = []
        self.steps: list[int] = []
        self.end_errors: list[float] = []
        self.epsilons: list[float] = []
        self.n_active: list[int] = []
        self.streak = 0
        self.solved = False
        self._k = np.zeros(N_JOINTS, dtype=np.int64)
        self.greedy_offset = np.zeros(N_JOINTS)
        self.greedy_error = float("nan")

    def add_joint(self, joint: int, trial: int, description: str, *, inherit: bool = False) -> None:
        """Add a 0-based joint to the action space after ``trial``, recording ``description`` as an event.

        With ``inherit`` the new joint's two actions start from what was learned: each of their weights is the
        largest weight of the actions allowed so far on that feature, so that in every state their value is at
        least the state's greedy value (otherwise they keep the initial value).
        """
        if inherit:
            learned = self.state.weights[self.allowed].max(axis=0)
            self.state.weights[JointActions.allowed([joint])] = learned
        self.active = sorted(self.active + [int(joint)])
        self.allowed = JointActions.allowed(self.active)
        self.events.append((trial, description))

    def forget(self) -> None:
        """Discard everything learned: every action value back to the initial value, traces cleared."""
        self.state.weights.fill(self.initial_value / self.task.n_tilings)
        clear_traces(self.state)
        self.streak = 0

    def trial(self, epsilon: float, rule: EpsilonRule) -> TrialOutcome:
        """Run one learning trial with ε = ``epsilon`` (then updated by ``rule``) and record it."""
        uniforms = self.stream.reserve(2 * (self.task.max_steps + 1))
        outcome = learning_trial(self.state, self.grid, self.lattice, self.allowed, epsilon, rule, uniforms)
        self.returns.append(outcome.accumulated_reward)
        self.steps.append(outcome.steps)
        self.end_errors.append(outcome.end_error_mm)
        self.epsilons.append(outcome.epsilon)
        self.n_active.append(len(self.active))
        return outcome

    def greedy(self) -> bool:
        """Roll the greedy policy out from the unadapted trajectory (no learning); True if it reaches the goal."""
        uniforms = self.greedy_stream.reserve(2 * self.task.max_steps)
        reached, distance = greedy_rollout(self.state, self.grid, self.lattice, self.allowed, uniforms, self._k)
        self.greedy_offset, self.greedy_error = self._k * self.lattice.step_rad, float(distance)
        return bool(reached)

    def converged(self) -> bool:
        """Convergence test after a trial: the greedy policy has reached the goal after ``stable_trials`` trials in
        a row (``self.solved`` tells whether it reached it after this one)."""
        self.solved = self.greedy()
        self.streak = self.streak + 1 if self.solved else 0
        return self.streak >= self.task.stable_trials

    def result(self, algorithm: str, converged: bool) -> AdaptationResult:
        """The procedure's outcome; when not converged, the greedy policy is rolled out once more first."""
        if not converged:
            self.greedy()
        return AdaptationResult(
            goal=self.task.name, algorithm=algorithm, trials=len(self.returns), converged=converged,
            final_error_mm=self.greedy_error, active_joints=tuple(self.active), offset_rad=self.greedy_offset,
            returns=np.asarray(self.returns), steps=np.asarray(self.steps, dtype=np.int64),
            end_errors=np.asarray(self.end_errors), epsilons=np.asarray(self.epsilons),
            n_active=np.asarray(self.n_active, dtype=np.int64), events=list(self.events),
        )


def _check_initial(initial_joints: Iterable[int]) -> list[int]:
    joints = sorted({int(j) for j in initial_joints})
    if not joints or any(j < 0 or j >= N_JOINTS for j in joints):
        raise ValueError(f"initial_joints must be a non-empty set of 0-based joints (J1 = 0), got {initial_joints}")
    return joints


def _streams(random_state: int | np.random.SeedSequence | np.random.Generator | None,
             greedy_random_state: int | np.random.SeedSequence | np.random.Generator | None,
             ) -> tuple[RandomStream, RandomStream]:
    """The stream of the learning trials and the stream of the greedy checks (the same one when no seed of its own
    is given)."""
    stream = RandomStream(random_state)
    return stream, stream if greedy_random_state is None else RandomStream(greedy_random_state)


def _initial_value(task: AdaptationTask, initial_value: float | None, gamma: float) -> float:
    """``Q0``: as given, or (None) ``-d0 / (1 - γ)`` of the task (:func:`stgmm_lib.rl.settings.start_return`)."""
    return start_return(task.start_distance_mm, gamma) if initial_value is None else float(initial_value)


def run_static_as(
    task: AdaptationTask,
    *,
    initial_joints: Iterable[int],
    random_state: int | np.random.SeedSequence | np.random.Generator | None = None,
    alpha: float = 0.5,
    lam: float = 0.9,
    gamma: float = 0.9,
    epsilon: float = 0.1,
    abort_after: int = 2000,
    max_trials: int = 20_000,
    trace: str = "accumulating",
    initial_value: float | None = None,
    greedy_random_state: int | np.random.SeedSequence | np.random.Generator | None = None,
) -> AdaptationResult:
    """Static_AS: abort-and-re-learn action space decomposition (Zhang, Zhang and Parker 2015).

    Parameters
    ----------
    task : AdaptationTask
    initial_joints : iterable of int
        0-based non-principal joints forming the first action space.
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed of exploration and of the random choice of added joints.
    alpha : float
        Step size (divided by the number of tilings internally).
    lam, gamma : float
        Trace decay λ and discount γ.
    epsilon : float
        Fixed exploration probability.
    abort_after : int
        Trials without convergence after which learning restarts from scratch with one more random joint.
    max_trials : int
        Give up (not converged) after this many trials in total.
    trace : {"accumulating", "replacing"}
    initial_value : float, optional
        ``Q0`` of every action value, mm (also after an abort); None: ``-d0 / (1 - γ)`` of the task.
    greedy_random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed of the greedy checks' tie-breaking; None: they read ``random_state``'s stream too.

    Returns
    -------
    AdaptationResult
    """
    if int(abort_after) < 1 or int(max_trials) < 1:
        raise ValueError(f"abort_after and max_trials must be >= 1, got {abort_after} and {max_trials}")
    stream, greedy_stream = _streams(random_state, greedy_random_state)
    learner = _Learner(task, initial_joints, alpha=alpha, lam=lam, gamma=gamma, trace=trace, stream=stream,
                       greedy_stream=greedy_stream, initial_value=_initial_value(task, initial_value, gamma))
    rule = fixed_epsilon()
    in_phase = 0
    for trial in range(1, int(max_trials) + 1):
        learner.trial(epsilon, rule)
        if learner.converged():
            return learner.result("Static_AS", True)
        in_phase += 1
        remaining = [j for j in range(N_JOINTS) if j not in learner.active]
        if in_phase >= abort_after and remaining:
            added = remaining[min(int(stream.uniform() * len(remaining)), len(remaining) - 1)]
            learner.add_joint(added, trial, f"abort and restart with J{added + 1} added")
            learner.forget()
            in_phase = 0
    return learner.result("Static_AS", False)


EPSILON_TIMINGS = {"per_step": EPSILON_PER_STEP, "per_trial": EPSILON_PER_TRIAL}
"""When Dynamic_AS applies eq. 4.1 (``epsilon_timing``): after every SARSA update or once per trial."""

ADDED_JOINT_VALUES = ("learned", "initial")
"""Where the action values of a joint Dynamic_AS adds start (``added_joint_value``)."""


def run_dynamic_as(
    task: AdaptationTask,
    *,
    initial_joints: Iterable[int],
    moc: Sequence[float],
    random_state: int | np.random.SeedSequence | np.random.Generator | None = None,
    alpha: float = 0.5,
    lam: float = 0.9,
    gamma: float = 0.9,
    epsilon0: float = 0.1,
    delta: float = 0.3,
    window: int = 150,
    band: float = 150.0,
    value_unit_mm: float | None = None,
    epsilon_timing: str = "per_step",
    epsilon_floor_share: float = 0.1,
    order: Sequence[int] | None = None,
    added_joint_value: str = "learned",
    max_trials: int = 20_000,
    trace: str = "accumulating",
    initial_value: float | None = None,
    greedy_random_state: int | np.random.SeedSequence | np.random.Generator | None = None,
) -> AdaptationResult:
    """Dynamic_AS: dynamically growing action space with adaptive ε (thesis 4.2).

    Parameters
    ----------
    task : AdaptationTask
    initial_joints : iterable of int
        0-based non-principal joints forming the first action space.
    moc : sequence of 6 floats
        Magnitude of contribution per joint (fractions or percentages); scales ε and, unless ``order`` is given,
        orders the added joints (highest ``mu = 1 - MoC`` first).
    random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed of exploration.
    alpha : float
        Step size (divided by the number of tilings internally).
    lam, gamma : float
        Trace decay λ and discount γ.
    epsilon0 : float
        ε before the first update of eq. 4.1.
    delta : float
        Weight δ of eq. 4.1.
    window : int
        Trials over which the accumulated reward must be static before a joint is added.
    band : float
        The constant C: largest change (mm of accumulated reward) that counts as static.
    value_unit_mm : float, optional
        Unit of the value change in the fraction of eq. 4.2, mm; None: the task's starting distance ``d0``. With
        values in mm (1) the fraction saturates at 1 for any change above a few mm.
    epsilon_timing : {"per_step", "per_trial"}
        Eq. 4.1 after every SARSA update (from that update's change of the updated pair's value) or once per trial
        (from the change the trial made to the value of its first pair).
    epsilon_floor_share : float
        ε is kept at or above ``epsilon_floor_share * sum_{J in A} MoC(J)`` (0: only above
        :data:`~stgmm_lib.rl.action_space.EPSILON_FLOOR`). Without a positive floor ε decays geometrically once the
        values stop changing, and learning can stall short of the goal for good.
    order : sequence of int, optional
        0-based joints in the order they enter (those outside ``initial_joints``); None: from ``moc``.
    added_joint_value : {"learned", "initial"}
        Where the values of an added joint's actions start: at what was learned (each weight the largest weight
        of the actions allowed so far on that feature, so their value is at least the state's greedy value) or at
        the initial value ``Q0``.
    max_trials : int
        Give up (not converged) after this many trials.
    trace : {"accumulating", "replacing"}
    initial_value : float, optional
        ``Q0`` of every action value, mm (a joint added later starts there too); None: ``-d0 / (1 - γ)``.
    greedy_random_state : int, numpy.random.SeedSequence or numpy.random.Generator, optional
        Seed of the greedy checks' tie-breaking; None: they read ``random_state``'s stream too.

    Returns
    -------
    AdaptationResult
    """
    if int(max_trials) < 1:
        raise ValueError(f"max_trials must be >= 1, got {max_trials}")
    if epsilon_timing not in EPSILON_TIMINGS:
        raise ValueError(f"epsilon_timing must be one of {tuple(EPSILON_TIMINGS)}, got {epsilon_timing!r}")
    if added_joint_value not in ADDED_JOINT_VALUES:
        raise ValueError(f"added_joint_value must be one of {ADDED_JOINT_VALUES}, got {added_joint_value!r}")
    stream, greedy_stream = _streams(random_state, greedy_random_state)
    learner = _Learner(task, initial_joints, alpha=alpha, lam=lam, gamma=gamma, trace=trace, stream=stream,
                       greedy_stream=greedy_stream, initial_value=_initial_value(task, initial_value, gamma))
    queue = _entrance_queue(moc, learner.active, order)
    unit = task.start_distance_mm if value_unit_mm is None else float(value_unit_mm)
    adaptive = AdaptiveEpsilon(moc, learner.active, epsilon0=epsilon0, delta=delta, value_unit=unit,
                               floor_share=epsilon_floor_share)
    plateau = PlateauDetector(window=window, band=band)
    kind = EPSILON_TIMINGS[epsilon_timing]
    for trial in range(1, int(max_trials) + 1):
        outcome = learner.trial(adaptive.value, adaptive.rule(kind))
        adaptive.value = outcome.epsilon
        if learner.converged():
            return learner.result("Dynamic_AS", True)
        if plateau.update(outcome.accumulated_reward, outcome.reached or learner.solved) and queue:
            added = queue.pop(0)
            learner.add_joint(added, trial, f"J{added + 1} added", inherit=added_joint_value == "learned")
            adaptive.set_active(learner.active)
            plateau.reset()
    return learner.result("Dynamic_AS", False)


def _entrance_queue(moc: Sequence[float], active: Sequence[int], order: Sequence[int] | None) -> list[int]:
    """The joints Dynamic_AS will add, in order: ``order`` (checked) or highest ``mu = 1 - MoC`` first."""
    if order is None:
        return list(expansion_order(moc, active))
    queue = [int(j) for j in order]
    outside = sorted(set(range(N_JOINTS)) - set(active))
    if sorted(queue) != outside:
        raise ValueError(f"order must list each joint outside the initial action space once (0-based {outside}), "
                         f"got {list(order)}")
    return queue


def mountain_car_curve(n_runs: int, n_episodes: int, alpha: float, lam: float, trace: str = "replacing",
                       seed: int = 0, *, max_steps: int = 20_000) -> np.ndarray:
    """Steps per episode, as :func:`stgmm_lib.rl.mountain_car_curve` computed them (one compiled call per episode)."""
    seeds = np.random.SeedSequence(seed).spawn(int(n_runs))
    return np.stack([_one_run(int(n_episodes), float(alpha), float(lam), trace, s, int(max_steps)) for s in seeds])
