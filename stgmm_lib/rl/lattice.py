"""The adaptation task's environment, compiled: the lattice of joint offsets, its forward kinematics and the trials.

The learner changes the end posture of the generalized trajectory by whole steps of one joint at a time, so the
offsets live on a lattice ``dq = k * step`` (``k``: 6 integers). A lattice point is a state; its observation is the
flange position ``s = fk(q_end + dq)`` (mm), tile coded, and its reward ``-||s* - s||``. Everything a trial does
per step — the move, the forward kinematics of the Denavit-Hartenberg chain, the tile features and the SARSA(λ)
update of :mod:`~stgmm_lib.rl.kernel` — runs compiled: :func:`learning_trial` is one trial, :func:`greedy_rollout`
the greedy check after it, and :mod:`~stgmm_lib.rl.adaptation_loops` runs a whole learning procedure of them in one
call. The ``*_with`` variants work in the arrays of a :class:`TrialBuffers` and allocate nothing. See
``environment_docs/rl_adaptation_task.md`` for the task.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import kernel
from .jit import njit
from .kernel import EPSILON_PER_STEP, EPSILON_PER_TRIAL, EpsilonRule, Learner, TileGrid, Uniforms

__all__ = ["DHChain", "Lattice", "TrialBuffers", "TrialOutcome", "rv2f_chain", "flange_position", "observe", "move",
           "observe_with", "trial_buffers", "learning_trial", "learning_trial_with", "greedy_rollout", "greedy_rollout_with",
           "lattice_key", "lattice_fits_key"]


class DHChain(NamedTuple):
    """A standard Denavit-Hartenberg chain of 6 revolute joints, as the arrays the compiled loops read.

    ``T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with ``theta_i = joint_sign_i * q_i + joint_offset_i``
    (controller joint angles ``q``, radians). Calling the chain gives flange positions: ``chain(q)`` with ``q`` of
    shape (6,) or (N, 6) radians returns (3,) or (N, 3) millimetres.

    Attributes
    ----------
    cos_alpha, sin_alpha : ndarray, shape (6,)
        Cosine and sine of the link twists.
    d_mm, a_mm : ndarray, shape (6,)
        Link offsets and lengths, mm.
    joint_sign : ndarray, shape (6,)
        Sign between controller and DH joint angles.
    joint_offset_rad : ndarray, shape (6,)
        Offset between controller and DH joint angles, radians.
    """

    cos_alpha: np.ndarray
    sin_alpha: np.ndarray
    d_mm: np.ndarray
    a_mm: np.ndarray
    joint_sign: np.ndarray
    joint_offset_rad: np.ndarray

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q_arr = np.asarray(q, dtype=float)
        rows = np.atleast_2d(q_arr)
        if rows.ndim != 2 or rows.shape[1] != 6 or not np.all(np.isfinite(rows)):
            raise ValueError(f"q must be finite joint angles of shape (6,) or (N, 6), got shape {q_arr.shape}")
        out = np.empty((rows.shape[0], 3))
        for row, target in zip(rows, out, strict=True):
            flange_position(self, row, target)
        return out[0] if q_arr.ndim == 1 else out


def rv2f_chain() -> DHChain:
    """The RV-2F-1D of thesis Table B2.1 with the kit's controller joint-angle mapping
    (:mod:`stgmm_lib.robot.kinematics`)."""
    from stgmm_lib.robot.kinematics import DH_TABLE_B2_1, JOINT_OFFSETS_DEG, JOINT_SIGNS

    alpha = np.radians([row.alpha_deg for row in DH_TABLE_B2_1])
    return DHChain(cos_alpha=np.cos(alpha), sin_alpha=np.sin(alpha), d_mm=np.array([row.d_mm for row in DH_TABLE_B2_1]),
                   a_mm=np.array([row.a_mm for row in DH_TABLE_B2_1]), joint_sign=np.asarray(JOINT_SIGNS, dtype=float),
                   joint_offset_rad=np.radians(JOINT_OFFSETS_DEG))


class Lattice(NamedTuple):
    """The lattice of end-posture offsets of one learning goal.

    Attributes
    ----------
    chain : DHChain
        Forward kinematics of the flange.
    q_end : ndarray, shape (6,)
        End posture of the unadapted trajectory, radians.
    step_rad : ndarray, shape (6,)
        Joint increment of one action, radians.
    k_low, k_high : ndarray of int64, shape (6,)
        Range of every lattice coordinate (the joint limits).
    goal_mm : ndarray, shape (3,)
        Learning goal ``s*``, mm.
    tolerance_mm : float
        Distance at which the goal counts as reached.
    max_steps : int
        Actions per trial before a time-out.
    track_cycles : bool
        Whether a greedy rollout may stop at a cycle (needs the number of lattice points to fit an int64 key,
        :func:`lattice_key`; :func:`lattice_fits_key`).
    """

    chain: DHChain
    q_end: np.ndarray
    step_rad: np.ndarray
    k_low: np.ndarray
    k_high: np.ndarray
    goal_mm: np.ndarray
    tolerance_mm: float
    max_steps: int
    track_cycles: bool


def lattice_fits_key(k_low: np.ndarray, k_high: np.ndarray) -> bool:
    """Whether every lattice point of the ranges ``k_low..k_high`` has its own int64 :func:`lattice_key`."""
    points = 1
    for low, high in zip(k_low.tolist(), k_high.tolist(), strict=True):
        points *= int(high) - int(low) + 1
    return points < 2**62


class TrialOutcome(NamedTuple):
    """What one learning trial did.

    Attributes
    ----------
    accumulated_reward : float
        Sum of the trial's rewards, mm.
    reached : bool
        Whether it ended in the goal.
    steps : int
        Actions taken.
    end_error_mm : float
        Distance from the goal at the end.
    epsilon : float
        ε after the trial (changed only by the per-trial and per-step rules).
    """

    accumulated_reward: float
    reached: bool
    steps: int
    end_error_mm: float
    epsilon: float


class TrialBuffers(NamedTuple):
    """The arrays a trial and a greedy check work in (:func:`trial_buffers`), so that their steps allocate nothing.

    Attributes
    ----------
    k : ndarray of int64, shape (6,)
        Lattice point of the learning trial.
    greedy_k : ndarray of int64, shape (6,)
        Lattice point of the greedy rollout (where it ended, after the rollout).
    start_features, features : ndarray of int64, shape (n_tilings,)
        Active features of the start state and of the current state.
    q : ndarray, shape (6,)
        Joint angles of the current end posture, radians.
    position : ndarray, shape (3,)
        Its flange position, mm.
    visited : ndarray of int64, shape (max_steps + 1,)
        Keys of the lattice points a greedy rollout visited.
    """

    k: np.ndarray
    greedy_k: np.ndarray
    start_features: np.ndarray
    features: np.ndarray
    q: np.ndarray
    position: np.ndarray
    visited: np.ndarray


def trial_buffers(n_tilings: int, max_steps: int) -> TrialBuffers:
    """Buffers for trials of at most ``max_steps`` actions over ``n_tilings`` tilings."""
    return TrialBuffers(np.zeros(6, dtype=np.int64), np.zeros(6, dtype=np.int64), np.zeros(n_tilings, dtype=np.int64),
                        np.zeros(n_tilings, dtype=np.int64), np.zeros(6), np.zeros(3),
                        np.zeros(max_steps + 1, dtype=np.int64))


@njit
def _dh_row(x: float, y: float, z: float, ct: float, st: float, ca: float, sa: float, a: float, d: float
            ) -> tuple[float, float, float, float]:
    """One row ``(x, y, z)`` of ``R_{0,j-1}`` through joint j: the row's share of the translation of ``T_{j-1,j}``,
    ``R (a cos θ, a sin θ, d)``, and the row of ``R Rz(θ) Rx(α)``, whose columns are (cθ, sθ, 0),
    (-sθ cα, cθ cα, sα), (sθ sα, -cθ sα, cα)."""
    return (x * a * ct + y * a * st + z * d, x * ct + y * st, -x * st * ca + y * ct * ca + z * sa,
            x * st * sa - y * ct * sa + z * ca)


@njit
def flange_position(chain: DHChain, q: np.ndarray, out: np.ndarray) -> None:
    """Flange position (mm) of posture ``q`` (radians): the translation of ``T_01 T_12 ... T_56``, into ``out``."""
    # R_0j, the rotation of frame j in the base frame, row by row; p_0j, the origin of frame j
    x0, y0, z0, x1, y1, z1, x2, y2, z2 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    p0 = p1 = p2 = 0.0
    for j in range(6):
        theta = chain.joint_sign[j] * q[j] + chain.joint_offset_rad[j]
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa, a, d = chain.cos_alpha[j], chain.sin_alpha[j], chain.a_mm[j], chain.d_mm[j]
        dp, x0, y0, z0 = _dh_row(x0, y0, z0, ct, st, ca, sa, a, d)
        p0 += dp
        dp, x1, y1, z1 = _dh_row(x1, y1, z1, ct, st, ca, sa, a, d)
        p1 += dp
        dp, x2, y2, z2 = _dh_row(x2, y2, z2, ct, st, ca, sa, a, d)
        p2 += dp
    out[0], out[1], out[2] = p0, p1, p2


@njit
def observe(lattice: Lattice, grid: TileGrid, k: np.ndarray, features: np.ndarray) -> float:
    """Features of lattice point ``k`` (into ``features``) and its distance from the goal, mm."""
    return observe_with(lattice, grid, k, features, np.empty(6), np.empty(3))


@njit
def observe_with(lattice: Lattice, grid: TileGrid, k: np.ndarray, features: np.ndarray, q: np.ndarray,
                 position: np.ndarray) -> float:
    """:func:`observe` in the buffers ``q`` (6,) and ``position`` (3,): they hold the end posture and its flange
    position afterwards."""
    for j in range(6):
        q[j] = lattice.q_end[j] + k[j] * lattice.step_rad[j]
    flange_position(lattice.chain, q, position)
    kernel.active_tiles(grid, position, features)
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
    buffers = TrialBuffers(np.zeros(6, dtype=np.int64), np.zeros(6, dtype=np.int64),
                           np.empty(grid.n_tilings, dtype=np.int64), np.empty(grid.n_tilings, dtype=np.int64),
                           np.empty(6), np.empty(3), np.empty(1, dtype=np.int64))
    return learning_trial_with(learner, grid, lattice, allowed, epsilon, rule, uniforms, buffers)


@njit
def learning_trial_with(learner: Learner, grid: TileGrid, lattice: Lattice, allowed: np.ndarray, epsilon: float,
                        rule: EpsilonRule, uniforms: Uniforms, buffers: TrialBuffers) -> TrialOutcome:
    """:func:`learning_trial` in ``buffers`` (``k``, ``start_features``, ``features``, ``q``, ``position``)."""
    k, start_features, features = buffers.k, buffers.start_features, buffers.features
    k[:] = 0
    observe_with(lattice, grid, k, start_features, buffers.q, buffers.position)
    first_action = kernel.start(learner, start_features, allowed, epsilon, uniforms)
    first_value = learner.value[0]
    action = first_action
    accumulated, reached, steps, distance = 0.0, False, 0, math.nan
    while steps < lattice.max_steps and not reached:
        move(lattice, k, action)
        steps += 1
        distance = observe_with(lattice, grid, k, features, buffers.q, buffers.position)
        reward = -distance  # R_{t+1} = -||s* - s_{t+1}||
        accumulated += reward
        reached = distance <= lattice.tolerance_mm
        if reached:
            change = kernel.end(learner, reward)
        else:
            action, change = kernel.step(learner, reward, features, allowed, epsilon, uniforms)
        if rule.kind == EPSILON_PER_STEP:
            epsilon = kernel.next_epsilon(rule, epsilon, change)
    if rule.kind == EPSILON_PER_TRIAL:
        change = kernel.action_value(learner, first_action, start_features) - first_value  # Q_{t+1}(s_0, a_0) - Q_t
        epsilon = kernel.next_epsilon(rule, epsilon, change)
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
    buffers = TrialBuffers(np.empty(6, dtype=np.int64), k, np.empty(grid.n_tilings, dtype=np.int64),
                           np.empty(grid.n_tilings, dtype=np.int64), np.empty(6), np.empty(3),
                           np.empty(lattice.max_steps + 1, dtype=np.int64))
    return greedy_rollout_with(learner, grid, lattice, allowed, uniforms, buffers)


@njit
def greedy_rollout_with(learner: Learner, grid: TileGrid, lattice: Lattice, allowed: np.ndarray, uniforms: Uniforms,
                        buffers: TrialBuffers) -> tuple[bool, float]:
    """:func:`greedy_rollout` in ``buffers`` (``greedy_k``, ``features``, ``q``, ``position``, ``visited``)."""
    k, features, visited = buffers.greedy_k, buffers.features, buffers.visited
    k[:] = 0
    distance = observe_with(lattice, grid, k, features, buffers.q, buffers.position)
    reached = distance <= lattice.tolerance_mm
    visited[0] = lattice_key(lattice, k)
    deterministic = True
    for step in range(lattice.max_steps):
        if reached:
            break
        kernel.draw(uniforms)  # the exploration number of an ε-greedy choice (ε = 0: never explores)
        action, _, n_tied = kernel.greedy_pick(learner, features, allowed, kernel.draw(uniforms))
        deterministic = deterministic and n_tied == 1
        move(lattice, k, action)
        distance = observe_with(lattice, grid, k, features, buffers.q, buffers.position)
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
