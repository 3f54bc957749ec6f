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
from typing import NamedTuple

import numpy as np

from stgmm_lib.robot.trajectory import minimum_jerk

from . import kernel
from .action_space import N_JOINTS, AdaptiveEpsilon, JointActions, PlateauDetector, expansion_order
from .adaptation_loops import Curves, LoopEnd, dynamic_as_loop, new_curves, static_as_loop
from .jit import notice_if_plain
from .lattice import DHChain, Lattice, TrialBuffers, lattice_fits_key, trial_buffers
from .settings import THESIS_PARAMETERS, start_return
from .streams import GeneratorStream, new_stream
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


class _Run(NamedTuple):
    """Everything one learning procedure works in, made before its compiled loop runs."""

    learner: kernel.Learner
    grid: kernel.TileGrid
    lattice: Lattice
    buffers: TrialBuffers
    active: np.ndarray
    curves: Curves
    stream: GeneratorStream
    greedy_stream: GeneratorStream


def _prepare(task: AdaptationTask, initial_joints: Iterable[int], max_trials: int, *, alpha: float, lam: float,
             gamma: float, trace: str, initial_value: float,
             random_state: int | np.random.SeedSequence | np.random.Generator | None,
             greedy_random_state: int | np.random.SeedSequence | np.random.Generator | None) -> _Run:
    """The learner (every action value at ``initial_value``), the buffers and the streams of one procedure.

    The random numbers of the learning trials (exploration, ties, the joints Static_AS adds) come from
    ``random_state``'s stream, in order; those of the greedy checks (ties) from ``greedy_random_state``'s, or from the
    same stream when it is None.
    """
    notice_if_plain()
    active = np.zeros(N_JOINTS, dtype=np.bool_)
    active[_check_initial(initial_joints)] = True
    coder = task.coder()
    learner = kernel.new_learner(JointActions.n_actions, coder.n_features, task.n_tilings, alpha=alpha / task.n_tilings,
                                 gamma=gamma, lam=lam, trace=trace, initial_value=initial_value)
    stream = new_stream(random_state, 2 * (task.max_steps + 1))
    greedy_stream = stream if greedy_random_state is None else new_stream(greedy_random_state, 2 * task.max_steps)
    return _Run(learner, coder.grid(), task.lattice(), trial_buffers(task.n_tilings, task.max_steps), active,
                new_curves(max_trials), stream, greedy_stream)


def _result(run: _Run, end: LoopEnd, algorithm: str, goal: str, describe: str) -> AdaptationResult:
    """The procedure's outcome from its loop: ``describe`` words an added joint (``{joint}``: e.g. "J2")."""
    n, curves = int(end.trials), run.curves
    events = [(int(curves.event_trials[i]), describe.format(joint=f"J{int(curves.event_joints[i]) + 1}"))
              for i in range(int(curves.n_events[0]))]
    return AdaptationResult(
        goal=goal, algorithm=algorithm, trials=n, converged=bool(end.converged),
        final_error_mm=float(end.final_error_mm), active_joints=tuple(int(j) for j in np.flatnonzero(run.active)),
        offset_rad=run.buffers.greedy_k * run.lattice.step_rad, returns=curves.returns[:n].copy(),
        steps=curves.steps[:n].copy(), end_errors=curves.end_errors[:n].copy(), epsilons=curves.epsilons[:n].copy(),
        n_active=curves.n_active[:n].copy(), events=events,
    )


def _check_initial(initial_joints: Iterable[int]) -> list[int]:
    joints = sorted({int(j) for j in initial_joints})
    if not joints or any(j < 0 or j >= N_JOINTS for j in joints):
        raise ValueError(f"initial_joints must be a non-empty set of 0-based joints (J1 = 0), got {initial_joints}")
    return joints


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
    q0 = _initial_value(task, initial_value, gamma)
    run = _prepare(task, initial_joints, int(max_trials), alpha=alpha, lam=lam, gamma=gamma, trace=trace,
                   initial_value=q0, random_state=random_state, greedy_random_state=greedy_random_state)
    end = static_as_loop(run.learner, run.grid, run.lattice, run.buffers, run.active, float(epsilon), int(abort_after),
                         int(max_trials), int(task.stable_trials), q0 / task.n_tilings, run.stream, run.greedy_stream,
                         run.curves)
    return _result(run, end, "Static_AS", task.name, "abort and restart with {joint} added")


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
    run = _prepare(task, initial_joints, int(max_trials), alpha=alpha, lam=lam, gamma=gamma, trace=trace,
                   initial_value=_initial_value(task, initial_value, gamma), random_state=random_state,
                   greedy_random_state=greedy_random_state)
    initial = [int(j) for j in np.flatnonzero(run.active)]
    queue = _entrance_queue(moc, initial, order)
    unit = task.start_distance_mm if value_unit_mm is None else float(value_unit_mm)
    adaptive = AdaptiveEpsilon(moc, initial, epsilon0=epsilon0, delta=delta, value_unit=unit,
                               floor_share=epsilon_floor_share)
    plateau = PlateauDetector(window=window, band=band)
    end = dynamic_as_loop(run.learner, run.grid, run.lattice, run.buffers, run.active, adaptive.value,
                          _epsilon_rules(adaptive, initial, queue), EPSILON_TIMINGS[epsilon_timing],
                          np.asarray(queue, dtype=np.int64), added_joint_value == "learned", plateau.window,
                          plateau.band, int(max_trials), int(task.stable_trials), run.stream, run.greedy_stream,
                          run.curves)
    return _result(run, end, "Dynamic_AS", task.name, "{joint} added")


def _epsilon_rules(adaptive: AdaptiveEpsilon, initial: list[int], queue: list[int]) -> np.ndarray:
    """Eq. 4.1's ``delta, summed MoC, value unit, floor`` after 0, 1, ... joints of ``queue`` were added, (n + 1, 4)."""
    rows = []
    for added in range(len(queue) + 1):
        adaptive.set_active(initial + queue[:added])
        rule = adaptive.rule()
        rows.append((rule.delta, rule.summed_moc, rule.value_unit, rule.floor))
    adaptive.set_active(initial)
    return np.array(rows, dtype=float).reshape(len(queue) + 1, 4)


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
