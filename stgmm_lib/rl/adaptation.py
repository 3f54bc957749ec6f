"""Adapting the generalized reach-to-grasp trajectory to a new grasp point (thesis 4.2–4.3).

The task (the same for both algorithms; see ``environment_docs/rl_adaptation_task.md``)
--------------------------------------------------------------------------------------
*Initial policy.* The generalized joint trajectory ``q_g(t)`` of the latent skill model (GMR, reaching A1).

*Adapted trajectory.* A joint offset ``dq`` (radians, 6) is blended in with a minimum-jerk ramp,
``q(t) = q_g(t) + s(tau) dq`` with ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` and ``tau`` running from 0 at the start to 1
at the end of the trajectory: the start posture is kept and the end posture becomes ``q_g(T) + dq``.

*State.* ``s_t``: the flange position (mm, base frame) at the end of the currently adapted trajectory,
``fk(q_g(T) + dq_t)``, tile coded (8 tilings of 30 mm tiles over a 600 mm cube centred on the goal).

*Actions.* Move one *active* joint's offset by one step (``+-1 deg`` by default) — two actions per joint. An action
that would leave the RV-2F joint ranges leaves the offset unchanged.

*Reward.* ``R_{t+1} = -||s* - s_{t+1}||`` (mm), ``s*`` the learning goal.

*Trial.* One episode: starts from ``dq = 0`` (the unadapted trajectory) and ends when the goal is reached
(``||s* - s_t|| <= tolerance``, terminal) or after ``max_steps`` actions (time-out; not a terminal state, the last
update bootstraps from the next state's value).

*Convergence.* After every trial the greedy policy (ε = 0, no learning) is rolled out from ``dq = 0``. Learning has
converged after trial ``k`` when these greedy rollouts reached the goal within ``max_steps`` actions after each of
the trials ``k - n + 1 .. k`` (``n = stable_trials``, 10). The learned trajectory is the one at the end of the last greedy rollout; ``k`` is the
number of trials to convergence (greedy check rollouts are not counted as trials).

Algorithms
----------
*Static_AS* (Zhang, Zhang and Parker's action space decomposition): action space = the non-principal joints,
ε = 0.1; after ``abort_after`` (2000) trials without convergence everything learned is discarded and learning
restarts with one more joint chosen at random among those not yet included; trials are counted across restarts.

*Dynamic_AS* (the thesis's method): same initial action space; when the accumulated reward per trial has stayed
within ±C over a window of trials without the goal being reached (by a trial or by the greedy rollout after it)
(:class:`~stgmm_lib.rl.action_space.PlateauDetector`), the next joint in order of
``mu_i = 1 - MoC(J_i)`` is added and learning continues with the weights learned so far; ε follows eqs. 4.1–4.2,
updated once per trial (``t`` counts trials) with ``Q_{t+1}(s, a) - Q_t(s, a)`` the change the trial made to the
value of its first state–action pair (the unadapted trajectory and the first action taken from it). As learning
settles, that value stops changing and ε decays; a newly added joint's actions start at the optimistic value 0,
the start value changes again and ε rises towards the summed MoC of the action space.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from stgmm_lib.robot.trajectory import minimum_jerk

from .action_space import N_JOINTS, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from .sarsa import SarsaLambda
from .tile_coding import TileCoder

__all__ = [
    "AdaptationTask",
    "AdaptationResult",
    "ALGORITHMS",
    "THESIS_PARAMETERS",
    "adapted_trajectory",
    "run_static_as",
    "run_dynamic_as",
    "joint_label",
]

ALGORITHMS = ("Dynamic_AS", "Static_AS")

THESIS_PARAMETERS = {"alpha": 0.5, "lam": 0.9, "gamma": 0.9, "static_epsilon": 0.1, "abort_after": 2000,
                     "delta": 0.3, "C": 150.0}
"""Parameters of thesis section 4.3.4."""


def joint_label(joints: Iterable[int]) -> str:
    """``"J1,J4,J6"`` style label of 0-based joints."""
    return ",".join(f"J{j + 1}" for j in sorted(joints))


def adapted_trajectory(trajectory: np.ndarray, offset_rad: np.ndarray) -> np.ndarray:
    """Blend a joint offset into a trajectory: ``q_g(t) + s(tau) dq``.

    Parameters
    ----------
    trajectory : ndarray, shape (N, 6)
        Generalized joint trajectory, radians.
    offset_rad : ndarray, shape (6,)
        Offset of the end posture, radians.

    Returns
    -------
    ndarray, shape (N, 6)
        Adapted trajectory, radians; same start posture, end posture ``q_g(T) + dq``.
    """
    trajectory = np.asarray(trajectory, dtype=float)
    offset = np.asarray(offset_rad, dtype=float)
    if trajectory.ndim != 2 or trajectory.shape[1] != N_JOINTS or trajectory.shape[0] < 2:
        raise ValueError(f"trajectory must have shape (N >= 2, {N_JOINTS}), got {trajectory.shape}")
    if offset.shape != (N_JOINTS,):
        raise ValueError(f"offset_rad must have shape ({N_JOINTS},), got {offset.shape}")
    ramp = minimum_jerk(np.linspace(0.0, 1.0, trajectory.shape[0]))
    return trajectory + ramp[:, None] * offset


@dataclass(frozen=True)
class AdaptationTask:
    """One learning goal for the generalized trajectory.

    Parameters
    ----------
    trajectory : ndarray, shape (N, 6)
        Generalized joint trajectory (initial policy), radians.
    goal_mm : array_like, shape (3,)
        Learning goal ``s*``, flange position in the base frame, mm.
    fk_position : callable
        ``fk_position(q)`` with q of shape (N, 6) radians -> flange positions (N, 3) mm.
    joint_limits : ndarray, shape (6, 2)
        Joint ranges, radians.
    step_deg : float
        Joint increment of one action, degrees.
    tolerance_mm : float
        Distance to the goal at which the grasp point counts as reached.
    max_steps : int
        Actions per trial before a time-out.
    stable_trials : int
        Consecutive trials after which the greedy policy must reach the goal for learning to count as converged.
    tile_mm : float
        Tile width of the state tile coding, mm.
    n_tilings : int
        Number of tilings of the state tile coding.
    state_halfwidth_mm : float
        Half-width of the tile-coded cube around the goal, mm.
    name : str
        Label of the goal (e.g. "B1").
    """

    trajectory: np.ndarray
    goal_mm: np.ndarray
    fk_position: Callable[[np.ndarray], np.ndarray]
    joint_limits: np.ndarray
    step_deg: float = 1.0
    tolerance_mm: float = 10.0
    max_steps: int = 50
    stable_trials: int = 10
    tile_mm: float = 30.0
    n_tilings: int = 8
    state_halfwidth_mm: float = 300.0
    name: str = ""

    def __post_init__(self) -> None:
        traj = np.asarray(self.trajectory, dtype=float)
        if traj.ndim != 2 or traj.shape[1] != N_JOINTS or traj.shape[0] < 2 or not np.all(np.isfinite(traj)):
            raise ValueError(f"trajectory must be a finite array of shape (N >= 2, {N_JOINTS}), got {traj.shape}")
        goal = np.asarray(self.goal_mm, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"goal_mm must be 3 finite coordinates in mm, got {self.goal_mm}")
        limits = np.asarray(self.joint_limits, dtype=float)
        if limits.shape != (N_JOINTS, 2):
            raise ValueError(f"joint_limits must have shape ({N_JOINTS}, 2), got {limits.shape}")
        if not self.tolerance_mm > 0 or not self.step_deg > 0:
            raise ValueError(f"tolerance_mm and step_deg must be > 0, got {self.tolerance_mm} and {self.step_deg}")
        if min(int(self.max_steps), int(self.stable_trials)) < 1:
            raise ValueError("max_steps and stable_trials must be >= 1")
        object.__setattr__(self, "trajectory", traj)
        object.__setattr__(self, "goal_mm", goal)
        object.__setattr__(self, "joint_limits", limits)

    @property
    def end_posture(self) -> np.ndarray:
        """End posture of the unadapted trajectory, radians (6,)."""
        return self.trajectory[-1]

    def end_error_mm(self, offset_rad: np.ndarray) -> float:
        """Distance from the goal of the flange at the end of the adapted trajectory, mm."""
        position = self.fk_position((self.end_posture + np.asarray(offset_rad, dtype=float))[None, :])[0]
        return float(np.linalg.norm(self.goal_mm - position))

    def coder(self) -> TileCoder:
        """Tile coder of the state (flange position)."""
        half = self.state_halfwidth_mm
        return TileCoder(low=self.goal_mm - half, high=self.goal_mm + half,
                         n_tiles=int(round(2 * half / self.tile_mm)), n_tilings=self.n_tilings)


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
        positions = self.task.fk_position(self._q_end + np.array(batch, dtype=float) * self._step)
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


@dataclass
class AdaptationResult:
    """Outcome and learning curves of one learning procedure.

    Attributes
    ----------
    goal, algorithm : str
        Learning goal label and algorithm name.
    trials : int
        Trials to convergence (or trials run when not converged).
    converged : bool
        Whether the convergence criterion was met.
    final_error_mm : float
        Distance from the goal at the end of the learned trajectory (numpy kinematics), mm.
    active_joints : tuple of int
        0-based joints in the action space at the end.
    offset_rad : ndarray, shape (6,)
        Learned end-posture offset, radians.
    returns : ndarray, shape (trials,)
        Accumulated reward of every trial, mm.
    end_errors : ndarray, shape (trials,)
        Distance from the goal at the end of every trial, mm.
    epsilons : ndarray, shape (trials,)
        ε at the end of every trial.
    n_active : ndarray, shape (trials,)
        Number of joints in the action space during every trial.
    events : list of (int, str)
        Action-space changes: (trial after which it happened, description).
    """

    goal: str
    algorithm: str
    trials: int
    converged: bool
    final_error_mm: float
    active_joints: tuple[int, ...]
    offset_rad: np.ndarray
    returns: np.ndarray = field(repr=False)
    end_errors: np.ndarray = field(repr=False)
    epsilons: np.ndarray = field(repr=False)
    n_active: np.ndarray = field(repr=False)
    events: list[tuple[int, str]] = field(default_factory=list)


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

    def result(self, algorithm: str, converged: bool) -> AdaptationResult:
        """The procedure's outcome; when not converged, the greedy policy is rolled out once more first."""
        if not converged:
            self.greedy()
        return AdaptationResult(
            goal=self.task.name, algorithm=algorithm, trials=len(self.returns), converged=converged,
            final_error_mm=self.greedy_error, active_joints=tuple(self.active), offset_rad=self.greedy_offset,
            returns=np.asarray(self.returns), end_errors=np.asarray(self.end_errors),
            epsilons=np.asarray(self.epsilons), n_active=np.asarray(self.n_active, dtype=np.int64),
            events=list(self.events),
        )


def _check_initial(initial_joints: Iterable[int]) -> list[int]:
    joints = sorted({int(j) for j in initial_joints})
    if not joints or any(j < 0 or j >= N_JOINTS for j in joints):
        raise ValueError(f"initial_joints must be a non-empty set of 0-based joints (J1 = 0), got {initial_joints}")
    return joints


def run_static_as(
    task: AdaptationTask,
    *,
    initial_joints: Iterable[int],
    random_state: int | np.random.Generator | None = None,
    alpha: float = 0.5,
    lam: float = 0.9,
    gamma: float = 0.9,
    epsilon: float = 0.1,
    abort_after: int = 2000,
    max_trials: int = 20_000,
    trace: str = "replacing",
) -> AdaptationResult:
    """Static_AS: abort-and-re-learn action space decomposition (Zhang, Zhang and Parker 2015).

    Parameters
    ----------
    task : AdaptationTask
    initial_joints : iterable of int
        0-based non-principal joints forming the first action space.
    random_state : int or numpy.random.Generator, optional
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
    trace : {"replacing", "accumulating"}

    Returns
    -------
    AdaptationResult
    """
    if int(abort_after) < 1 or int(max_trials) < 1:
        raise ValueError(f"abort_after and max_trials must be >= 1, got {abort_after} and {max_trials}")
    rng = np.random.default_rng(random_state)
    learner = _Learner(task, initial_joints, alpha=alpha, lam=lam, gamma=gamma, epsilon=epsilon, trace=trace,
                       rng=rng)
    in_phase = 0
    for trial in range(1, int(max_trials) + 1):
        learner.trial(None)
        if learner.converged():
            return learner.result("Static_AS", True)
        in_phase += 1
        remaining = [j for j in range(N_JOINTS) if j not in learner.active]
        if in_phase >= abort_after and remaining:
            added = int(remaining[rng.integers(len(remaining))])
            learner.add_joint(added, trial, f"abort and restart with J{added + 1} added")
            learner.agent.reset()
            learner.streak = 0
            in_phase = 0
    return learner.result("Static_AS", False)


def run_dynamic_as(
    task: AdaptationTask,
    *,
    initial_joints: Iterable[int],
    moc: Sequence[float],
    random_state: int | np.random.Generator | None = None,
    alpha: float = 0.5,
    lam: float = 0.9,
    gamma: float = 0.9,
    epsilon0: float = 0.1,
    delta: float = 0.3,
    window: int = 150,
    band: float = 150.0,
    value_unit_mm: float = 1000.0,
    max_trials: int = 20_000,
    trace: str = "replacing",
) -> AdaptationResult:
    """Dynamic_AS: dynamically growing action space with adaptive ε (thesis 4.2).

    Parameters
    ----------
    task : AdaptationTask
    initial_joints : iterable of int
        0-based non-principal joints forming the first action space.
    moc : sequence of 6 floats
        Magnitude of contribution per joint (fractions or percentages); orders the added joints and scales ε.
    random_state : int or numpy.random.Generator, optional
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
    value_unit_mm : float
        Unit of the value change in the fraction of eq. 4.2, mm (1000: metres). With values in mm the fraction
        saturates at 1 for any change above a few mm, so ε would stay at the summed MoC of the action space.
    max_trials : int
        Give up (not converged) after this many trials.
    trace : {"replacing", "accumulating"}

    Returns
    -------
    AdaptationResult
    """
    if int(max_trials) < 1:
        raise ValueError(f"max_trials must be >= 1, got {max_trials}")
    rng = np.random.default_rng(random_state)
    learner = _Learner(task, initial_joints, alpha=alpha, lam=lam, gamma=gamma, epsilon=epsilon0, trace=trace,
                       rng=rng)
    queue = list(expansion_order(moc, learner.active))
    adaptive = AdaptiveEpsilon(moc, learner.active, epsilon0=epsilon0, delta=delta, value_unit=value_unit_mm)
    plateau = PlateauDetector(window=window, band=band)
    for trial in range(1, int(max_trials) + 1):
        accumulated, reached = learner.trial(adaptive)
        if learner.converged():
            return learner.result("Dynamic_AS", True)
        if plateau.update(accumulated, reached or learner.solved) and queue:
            added = queue.pop(0)
            learner.add_joint(added, trial, f"J{added + 1} added")
            adaptive.set_active(learner.active)
            plateau.reset()
    return learner.result("Dynamic_AS", False)
