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

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from stgmm_lib.robot.trajectory import minimum_jerk

from . import kernel
from .action_space import N_JOINTS, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from .jit import notice_if_plain
from .lattice import DHChain, Lattice, TrialOutcome, greedy_rollout, lattice_fits_key, learning_trial
from .settings import THESIS_PARAMETERS, start_return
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
    fk_position : DHChain
        Forward kinematics of the flange (``fk_position(q)``: q of shape (N, 6) radians -> positions (N, 3) mm),
        e.g. :func:`stgmm_lib.rl.lattice.rv2f_chain`; the trials run it compiled.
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
    fk_position: DHChain
    joint_limits: np.ndarray
    step_deg: float = 1.0
    tolerance_mm: float = 10.0
    max_steps: int = 200
    stable_trials: int = 10
    tile_mm: float = 30.0
    n_tilings: int = 8
    state_halfwidth_mm: float = 300.0
    name: str = ""

    def __post_init__(self) -> None:
        traj = np.asarray(self.trajectory, dtype=float)
        if traj.ndim != 2 or traj.shape[1] != N_JOINTS or traj.shape[0] < 2 or not np.all(np.isfinite(traj)):
            raise ValueError(f"trajectory must be a finite array of shape (N >= 2, {N_JOINTS}), got {traj.shape}")
        if not isinstance(self.fk_position, DHChain):
            raise ValueError("fk_position must be a DHChain (e.g. stgmm_lib.rl.lattice.rv2f_chain()), got "
                             f"{type(self.fk_position).__name__}")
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

    @property
    def start_distance_mm(self) -> float:
        """``d0``: distance from the goal of the unadapted grasp point (the start of every trial), mm."""
        return self.end_error_mm(np.zeros(N_JOINTS))

    def end_error_mm(self, offset_rad: np.ndarray) -> float:
        """Distance from the goal of the flange at the end of the adapted trajectory, mm."""
        position = self.fk_position((self.end_posture + np.asarray(offset_rad, dtype=float))[None, :])[0]
        return float(np.linalg.norm(self.goal_mm - position))

    def coder(self) -> TileCoder:
        """Tile coder of the state (flange position)."""
        half = self.state_halfwidth_mm
        return TileCoder(low=self.goal_mm - half, high=self.goal_mm + half,
                         n_tiles=int(round(2 * half / self.tile_mm)), n_tilings=self.n_tilings)

    def lattice(self) -> Lattice:
        """The lattice of end-posture offsets (one step of one joint per action) within the joint ranges."""
        step = JointActions(self.step_deg).step_rad
        q_end = self.end_posture
        low, high = self.joint_limits[:, 0], self.joint_limits[:, 1]
        k_low = np.ceil((low - q_end) / step - 1e-9).astype(np.int64)
        k_high = np.floor((high - q_end) / step + 1e-9).astype(np.int64)
        return Lattice(chain=self.fk_position, q_end=q_end.copy(), step_rad=step, k_low=k_low, k_high=k_high,
                       goal_mm=self.goal_mm.copy(), tolerance_mm=float(self.tolerance_mm), max_steps=int(self.max_steps),
                       track_cycles=lattice_fits_key(k_low, k_high))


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
    steps : ndarray of int, shape (trials,)
        Actions (SARSA steps) of every trial.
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
    steps: np.ndarray = field(repr=False)
    end_errors: np.ndarray = field(repr=False)
    epsilons: np.ndarray = field(repr=False)
    n_active: np.ndarray = field(repr=False)
    events: list[tuple[int, str]] = field(default_factory=list)


class _Learner:
    """Shared trial loop of both algorithms: one compiled call per trial and one per greedy check.

    The random numbers of the learning trials (exploration, ties, the joints Static_AS adds) come from ``stream``,
    in order; those of the greedy checks (ties) from ``greedy_stream``, which may be the same stream.
    """

    def __init__(self, task: AdaptationTask, initial_joints: Iterable[int], *, alpha: float, lam: float,
                 gamma: float, trace: str, stream: kernel.RandomStream, greedy_stream: kernel.RandomStream,
                 initial_value: float) -> None:
        notice_if_plain()
        self.task = task
        self.active = _check_initial(initial_joints)
        self.allowed = JointActions.allowed(self.active)
        self.events: list[tuple[int, str]] = []
        coder = task.coder()
        self.grid = coder.grid()
        self.lattice = task.lattice()
        self.initial_value = float(initial_value)
        self.state = kernel.new_learner(JointActions.n_actions, coder.n_features, task.n_tilings,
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
        kernel.clear_traces(self.state)
        self.streak = 0

    def trial(self, epsilon: float, rule: kernel.EpsilonRule) -> TrialOutcome:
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
             ) -> tuple[kernel.RandomStream, kernel.RandomStream]:
    """The stream of the learning trials and the stream of the greedy checks (the same one when no seed of its own
    is given)."""
    stream = kernel.RandomStream(random_state)
    return stream, stream if greedy_random_state is None else kernel.RandomStream(greedy_random_state)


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
    rule = kernel.fixed_epsilon()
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


EPSILON_TIMINGS = {"per_step": kernel.EPSILON_PER_STEP, "per_trial": kernel.EPSILON_PER_TRIAL}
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
