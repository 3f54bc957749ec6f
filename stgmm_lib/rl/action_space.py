"""Joint action space of the adaptation task and the machinery that grows it (thesis 2.4.3.2, 4.2).

* :class:`JointActions` — the discrete action set: every joint ``J_i`` has two actions, "increase the joint offset
  by one step" and "decrease it by one step". Which of them the learner may use is decided by the set of *active*
  joints.
* :func:`expansion_order` — the Dynamic_AS selector ``mu_i = 1 - MoC(J_i)``: joints outside the initial action
  space enter highest ``mu_i`` (lowest MoC) first.
* :class:`PlateauDetector` — Dynamic_AS's "the accumulated reward has not changed by more than ±C over a window
  of trials" test (:func:`plateau_reached`, compiled, which the compiled procedure calls too).
* :class:`AdaptiveEpsilon` — the adaptive ε-greedy of eqs. 4.1–4.2.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .jit import njit
from .kernel import EPSILON_PER_TRIAL, EpsilonRule, epsilon_information, next_epsilon

__all__ = ["JointActions", "expansion_order", "PlateauDetector", "AdaptiveEpsilon", "N_JOINTS", "EPSILON_FLOOR",
           "plateau_reached", "numpy_mean"]

N_JOINTS = 6
EPSILON_FLOOR = 1e-9
"""ε is held in ``[EPSILON_FLOOR, 1 - EPSILON_FLOOR]`` so that rounding cannot push it onto 0 or 1."""


def _check_joints(joints: Iterable[int], name: str = "joints") -> tuple[int, ...]:
    out = tuple(sorted({int(j) for j in joints}))
    if any(j < 0 or j >= N_JOINTS for j in out):
        raise ValueError(f"{name} must be 0-based joint indices in 0..{N_JOINTS - 1} (J1 = 0), got {list(joints)}")
    return out


class JointActions:
    """Discrete joint-increment actions: action ``2 i`` moves joint ``J_{i+1}`` by ``+step``, ``2 i + 1`` by ``-step``.

    Parameters
    ----------
    step_deg : float or sequence of 6 floats
        Size of one increment per joint, degrees.
    """

    n_actions = 2 * N_JOINTS

    def __init__(self, step_deg: float | Sequence[float] = 1.0) -> None:
        steps = np.broadcast_to(np.asarray(step_deg, dtype=float), (N_JOINTS,)).copy()
        if not np.all(steps > 0):
            raise ValueError(f"step_deg must be > 0 for every joint, got {steps.tolist()}")
        self.step_rad = np.radians(steps)

    @staticmethod
    def joint_of(action: int) -> int:
        """0-based joint moved by an action."""
        return int(action) // 2

    @staticmethod
    def allowed(active_joints: Iterable[int]) -> np.ndarray:
        """Action indices of the active joints (sorted)."""
        joints = _check_joints(active_joints, "active_joints")
        if not joints:
            raise ValueError("at least one joint must be active")
        return np.array([2 * j + s for j in joints for s in (0, 1)], dtype=np.int64)


def expansion_order(moc: Sequence[float], initial_joints: Iterable[int]) -> tuple[int, ...]:
    """Order in which Dynamic_AS adds joints: highest selector ``mu_i = 1 - MoC(J_i)`` first.

    Parameters
    ----------
    moc : sequence of 6 floats
        Magnitude of contribution of every joint (fractions or percentages; only the order matters).
    initial_joints : iterable of int
        0-based joints already in the action space (the non-principal ones); they are not listed.

    Returns
    -------
    tuple of int
        0-based joints outside the initial action space, in entrance order (ties: lower joint number first).
    """
    moc_arr = np.asarray(moc, dtype=float)
    if moc_arr.shape != (N_JOINTS,) or not np.all(np.isfinite(moc_arr)):
        raise ValueError(f"moc must hold {N_JOINTS} finite values, got {moc_arr.tolist()}")
    initial = set(_check_joints(initial_joints, "initial_joints"))
    mu = 1.0 - moc_arr
    outside = [j for j in range(N_JOINTS) if j not in initial]
    return tuple(sorted(outside, key=lambda j: (-mu[j], j)))


class PlateauDetector:
    """Detects a non-converging trend: the accumulated reward per trial has stopped changing short of the goal.

    After every trial the accumulated reward ``G_k`` (sum of the trial's rewards, mm) and whether the trial reached
    the goal are recorded. Once ``window`` trials have been recorded since the last reset, the mean of the second
    half of the window is compared with the mean of its first half; a difference within ``±band`` while no trial of
    the window reached the goal is a plateau. Comparing half-window means rather than single trials keeps the test
    from being fooled by an occasional exploratory trial; requiring that the goal was not reached keeps a learner
    that already reaches the goal (and whose reward is static for that reason) from being disturbed.

    Parameters
    ----------
    window : int
        Number of trials the accumulated reward must have been static over (>= 2).
    band : float
        The constant ``C``: largest change of the (half-window mean) accumulated reward that still counts as
        static, in reward units (mm).
    """

    def __init__(self, *, window: int = 150, band: float = 150.0) -> None:
        if int(window) < 2:
            raise ValueError(f"window must be >= 2 trials, got {window}")
        if not band >= 0:
            raise ValueError(f"band must be >= 0, got {band}")
        self.window = int(window)
        self.band = float(band)
        self._history: list[float] = []
        self._reached: list[bool] = []

    def reset(self) -> None:
        """Forget the recorded trials (called after the action space grew)."""
        self._history.clear()
        self._reached.clear()

    def update(self, accumulated_reward: float, reached: bool = False) -> bool:
        """Record one trial; True when the last ``window`` trials form a plateau short of the goal.

        Parameters
        ----------
        accumulated_reward : float
            Sum of the trial's rewards, mm.
        reached : bool
            Whether the trial reached the goal.
        """
        self._history.append(float(accumulated_reward))
        self._reached.append(bool(reached))
        if len(self._history) < self.window:
            return False
        if any(self._reached[-self.window :]):
            return False
        return bool(plateau_reached(np.asarray(self._history[-self.window :]), self.band))


@njit
def plateau_reached(recent: np.ndarray, band: float) -> bool:
    """Whether the mean of the second half of ``recent`` (accumulated rewards, mm) is within ``±band`` of the mean of
    its first half (the halves split at ``len // 2``; means computed as numpy computes them)."""
    half = recent.size // 2
    change = numpy_mean(recent[half:]) - numpy_mean(recent[:half])
    return abs(change) <= band


@njit
def numpy_mean(values: np.ndarray) -> float:
    """``values.mean()`` to the last bit: numpy's pairwise summation of a contiguous array, divided by its size."""
    return _pairwise_sum(values, 0, values.size) / values.size


@njit
def _pairwise_sum(values: np.ndarray, start: int, n: int) -> float:
    """numpy's ``pairwise_sum`` of ``values[start:start + n]``: blocks of at most 128 values (:func:`_block_sum`), a
    longer run split into halves at a multiple of 8 and their sums added. The halving is unrolled with a stack of
    frames (numba cannot keep recursive functions in its cache), which only a run longer than 128 values needs."""
    if n <= _BLOCK:
        return _block_sum(values, start, n)
    depth = 64  # every split at least halves the run
    starts, sizes = np.empty(depth, dtype=np.int64), np.empty(depth, dtype=np.int64)
    stages, lefts = np.zeros(depth, dtype=np.int64), np.empty(depth)
    top, starts[0], sizes[0], returned = 0, start, n, 0.0
    while top >= 0:
        size = sizes[top]
        if size <= _BLOCK:
            returned = _block_sum(values, starts[top], size)
            top -= 1
            continue
        half = size // 2
        half -= half % 8
        if stages[top] == 0:  # sum the first half
            stages[top] = 1
            top += 1
            starts[top], sizes[top], stages[top] = starts[top - 1], half, 0
        elif stages[top] == 1:  # then the second
            lefts[top], stages[top] = returned, 2
            top += 1
            starts[top], sizes[top], stages[top] = starts[top - 1] + half, size - half, 0
        else:
            returned = lefts[top] + returned
            top -= 1
    return returned


_BLOCK = 128
"""numpy's ``PW_BLOCKSIZE``."""


@njit
def _block_sum(values: np.ndarray, start: int, n: int) -> float:
    """numpy's sum of at most 128 values: in order below 8, else eight interleaved partial sums combined pairwise,
    then the values left over."""
    if n < 8:
        total = 0.0
        for i in range(start, start + n):
            total += values[i]
        return total
    r0, r1, r2, r3 = values[start], values[start + 1], values[start + 2], values[start + 3]
    r4, r5, r6, r7 = values[start + 4], values[start + 5], values[start + 6], values[start + 7]
    whole = n - n % 8
    for i in range(start + 8, start + whole, 8):
        r0 += values[i]
        r1 += values[i + 1]
        r2 += values[i + 2]
        r3 += values[i + 3]
        r4 += values[i + 4]
        r5 += values[i + 5]
        r6 += values[i + 6]
        r7 += values[i + 7]
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(start + whole, start + n):
        total += values[i]
    return total


class AdaptiveEpsilon:
    """Adaptive ε-greedy with MoC (thesis eqs. 4.1–4.2).

    ``eps_{t+1} = (1 - delta) eps_t + delta f_{t+1}`` with
    ``f_{t+1} = (1 - exp(-|dQ|)) / (1 + exp(-|dQ|)) * sum_{J_i in A} MoC(J_i)``, where ``dQ = Q_{t+1}(s, a) - Q_t(s, a)``
    is the change of a state–action value between two updates of ε (the caller decides which pair and how often;
    Dynamic_AS uses the first pair of every trial, once per trial) and the sum runs over the joints currently in the
    action space (MoC as fractions, summing to 1 over all six joints).

    Parameters
    ----------
    moc : sequence of 6 floats
        Magnitude of contribution per joint, fractions of 1 (percentages are accepted if they sum to ~100).
    active_joints : iterable of int
        0-based joints currently in the action space (change with :meth:`set_active`).
    epsilon0 : float
        Initial ε, in (0, 1).
    delta : float
        Weight of the latest information, in (0, 1).
    value_unit : float
        Unit in which ``|dQ|`` enters the fraction of eq. 4.2 (``|dQ| / value_unit``); e.g. 1000 to express
        values accumulated from rewards in mm in metres.
    floor_share : float
        ε is kept at or above ``floor_share * sum_{J_i in A} MoC(J_i)`` (and always in
        ``[EPSILON_FLOOR, 1 - floor]``); 0 leaves only :data:`EPSILON_FLOOR`.
    """

    def __init__(
        self,
        moc: Sequence[float],
        active_joints: Iterable[int],
        *,
        epsilon0: float = 0.1,
        delta: float = 0.3,
        value_unit: float = 1.0,
        floor_share: float = 0.0,
    ) -> None:
        moc_arr = np.asarray(moc, dtype=float)
        if moc_arr.shape != (N_JOINTS,) or np.any(moc_arr < 0) or not np.all(np.isfinite(moc_arr)):
            raise ValueError(f"moc must hold {N_JOINTS} non-negative values, got {moc_arr.tolist()}")
        total = moc_arr.sum()
        if abs(total - 100.0) < 1.0:
            moc_arr = moc_arr / 100.0
        elif total > 1.0 + 1e-6:
            raise ValueError(f"moc must be fractions summing to at most 1 (or percentages summing to 100), got sum {total}")
        if not 0.0 < epsilon0 < 1.0:
            raise ValueError(f"epsilon0 must be in (0, 1), got {epsilon0}")
        if not 0.0 < delta < 1.0:
            raise ValueError(f"delta must be in (0, 1), got {delta}")
        if not value_unit > 0:
            raise ValueError(f"value_unit must be > 0, got {value_unit}")
        if not 0.0 <= floor_share < 0.5:
            raise ValueError(f"floor_share must be in [0, 0.5), got {floor_share}")
        self.moc = moc_arr
        self.delta = float(delta)
        self.value_unit = float(value_unit)
        self.floor_share = float(floor_share)
        self.value = float(epsilon0)
        self.active_moc = 0.0
        self.set_active(active_joints)

    def set_active(self, active_joints: Iterable[int]) -> None:
        """Set the joints of the action space; ``active_moc`` becomes their summed MoC."""
        self.active_moc = float(self.moc[list(_check_joints(active_joints, "active_joints"))].sum())

    @property
    def floor(self) -> float:
        """Lower bound of ε with the current action space: ``max(EPSILON_FLOOR, floor_share * active_moc)``."""
        return max(EPSILON_FLOOR, self.floor_share * self.active_moc)

    def rule(self, kind: int = EPSILON_PER_TRIAL) -> EpsilonRule:
        """The rule as the compiled kernel applies it (``kind``: when; see :mod:`stgmm_lib.rl.kernel`)."""
        return EpsilonRule(int(kind), self.delta, self.active_moc, self.value_unit, self.floor)

    def information(self, q_change: float) -> float:
        """``f_{t+1}`` of eq. 4.2 for a value change ``q_change`` with the current action space."""
        return float(epsilon_information(self.rule(), float(q_change)))

    def update(self, q_change: float) -> float:
        """Apply eq. 4.1 once and return the new ε."""
        self.value = float(next_epsilon(self.rule(), self.value, float(q_change)))
        return self.value
