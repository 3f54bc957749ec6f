"""Which joints can take the flange from the end of the generalized trajectory to each learning goal.

The kinematic argument behind "goal inside / outside the principal-component space": from the end posture of the
initial policy, move only a subset of joints (within the RV-2F ranges) and find the closest the flange can get to
a goal (a bounded least-squares problem, several starts). A goal is reachable with a joint set when that distance
is within the task tolerance.

Readings of "non-principal" beside the kit's (:func:`grouping_table`): the joints of a MoC table with two joints
relabelled (:func:`swapped_non_principal`), and the Cartesian directions a PCA of the demonstrations' flange
positions discards (:func:`cartesian_non_principal`), with or without eq. B2.1's planar demonstrations.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from stgmm_lib.skill.latent import non_principal_joints

from .adaptation import joint_label

__all__ = ["closest_approach", "reachability_table", "single_joint_reach", "swapped_non_principal",
           "cartesian_non_principal", "grouping_table"]


def closest_approach(
    end_posture: np.ndarray,
    goal_mm: np.ndarray,
    joints: Iterable[int],
    fk_position: Callable[[np.ndarray], np.ndarray],
    joint_limits: np.ndarray,
    *,
    n_starts: int = 6,
    seed: int = 0,
) -> tuple[float, np.ndarray]:
    """Smallest flange–goal distance reachable by moving only ``joints`` from ``end_posture``.

    Parameters
    ----------
    end_posture : ndarray, shape (6,)
        Posture the joints move from, radians.
    goal_mm : ndarray, shape (3,)
        Goal position, mm.
    joints : iterable of int
        0-based joints allowed to move.
    fk_position : callable
        q (N, 6) radians -> flange positions (N, 3) mm.
    joint_limits : ndarray, shape (6, 2)
        Joint ranges, radians.
    n_starts : int
        Least-squares starts (the unmoved posture plus random postures within the ranges).
    seed : int
        Seed of the random starts.

    Returns
    -------
    distance_mm : float
    offset_rad : ndarray, shape (6,)
        The joint offset achieving it (zero for joints not in ``joints``).
    """
    joints = sorted({int(j) for j in joints})
    if not joints:
        raise ValueError("at least one joint must be allowed to move")
    q_end = np.asarray(end_posture, dtype=float)
    goal = np.asarray(goal_mm, dtype=float)
    low = joint_limits[joints, 0] - q_end[joints]
    high = joint_limits[joints, 1] - q_end[joints]

    def residual(x: np.ndarray) -> np.ndarray:
        q = q_end.copy()
        q[joints] += x
        return fk_position(q[None, :])[0] - goal

    rng = np.random.default_rng(seed)
    starts = [np.zeros(len(joints))] + [rng.uniform(low, high) for _ in range(max(int(n_starts), 1) - 1)]
    best_d, best_x = np.inf, np.zeros(len(joints))
    for x0 in starts:
        fit = least_squares(residual, np.clip(x0, low + 1e-9, high - 1e-9), bounds=(low, high))
        d = float(np.linalg.norm(fit.fun))
        if d < best_d:
            best_d, best_x = d, fit.x
    offset = np.zeros(6)
    offset[joints] = best_x
    return best_d, offset


def reachability_table(
    end_posture: np.ndarray,
    goals: Mapping[str, np.ndarray],
    joint_sets: Sequence[Iterable[int]],
    fk_position: Callable[[np.ndarray], np.ndarray],
    joint_limits: np.ndarray,
) -> pd.DataFrame:
    """Closest approach (mm) to every goal with every joint set.

    Parameters
    ----------
    end_posture, fk_position, joint_limits
        As in :func:`closest_approach`.
    goals : mapping of str to ndarray (3,)
        Goal name -> position, mm.
    joint_sets : sequence of iterables of int
        0-based joint sets (e.g. the non-principal joints, then with one principal joint added).

    Returns
    -------
    pandas.DataFrame
        Index: joint sets (``"J1,J4,J6"``); columns: goal names (distance, mm).
    """
    rows = {}
    for joints in joint_sets:
        joints = tuple(joints)
        row = {}
        for name, goal in goals.items():
            row[name] = closest_approach(end_posture, goal, joints, fk_position, joint_limits)[0]
        rows[joint_label(joints)] = row
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "moving joints"
    return table


def single_joint_reach(
    end_posture: np.ndarray,
    fk_position: Callable[[np.ndarray], np.ndarray],
    joint_limits: np.ndarray,
    *,
    resolution_deg: float = 0.25,
) -> pd.DataFrame:
    """How far each joint alone can move the flange: largest rise and largest sideways shift.

    Each joint is swept over its whole range with the others held at ``end_posture``.

    Returns
    -------
    pandas.DataFrame
        Index J1..J6; columns ``max rise (mm)`` (largest increase of z), ``max sideways (mm)`` (largest |change
        of y|) and ``max displacement (mm)``.
    """
    q_end = np.asarray(end_posture, dtype=float)
    p_end = fk_position(q_end[None, :])[0]
    rows = {}
    for j in range(6):
        sweep = np.arange(joint_limits[j, 0], joint_limits[j, 1] + 1e-12, np.radians(resolution_deg))
        q = np.repeat(q_end[None, :], sweep.size, axis=0)
        q[:, j] = sweep
        p = fk_position(q)
        rows[f"J{j + 1}"] = {"max rise (mm)": float((p[:, 2] - p_end[2]).max()),
                             "max sideways (mm)": float(np.abs(p[:, 1] - p_end[1]).max()),
                             "max displacement (mm)": float(np.linalg.norm(p - p_end, axis=1).max())}
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "joint"
    return table


def swapped_non_principal(moc_percent: Sequence[float], first: int, second: int, *,
                          threshold_percent: float = 25.0) -> tuple[int, ...]:
    """The non-principal joints when the MoC values of two joints (0-based) trade places (a relabelling of a table
    of MoC), by the rule of :func:`stgmm_lib.skill.non_principal_joints`."""
    moc = np.array(moc_percent, dtype=float)
    if moc.shape != (6,):
        raise ValueError(f"moc_percent must hold 6 values, got {moc.tolist()}")
    moc[[first, second]] = moc[[second, first]]
    return non_principal_joints(moc, threshold_percent=threshold_percent)


def cartesian_non_principal(positions_mm: np.ndarray, *, threshold: float = 0.98, planar: bool = False) -> np.ndarray:
    """The Cartesian directions a PCA of flange positions discards: the non-principal *components* in space.

    The principal components of the positions are kept up to ``threshold`` of the variance (thesis 4.3.4: 98 %);
    the others span the directions in which the demonstrations did not move.

    Parameters
    ----------
    positions_mm : ndarray, shape (N, 3)
        Flange positions of the demonstrations (or of a trajectory), mm.
    threshold : float
        Variance share of the kept components, in (0, 1].
    planar : bool
        Hold z at its first value first: the demonstrations of eq. B2.1, which maps x and y only.

    Returns
    -------
    ndarray, shape (3, m)
        Unit vectors of the discarded components (m may be 0).
    """
    points = np.array(positions_mm, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 2 or not np.all(np.isfinite(points)):
        raise ValueError(f"positions_mm must be finite positions of shape (N >= 2, 3), got {points.shape}")
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    if planar:
        points[:, 2] = points[0, 2]
    values, vectors = np.linalg.eigh(np.cov(points, rowvar=False))
    order = np.argsort(values)[::-1]
    values, vectors = np.clip(values[order], 0.0, None), vectors[:, order]
    kept = int(np.searchsorted(np.cumsum(values) / values.sum(), threshold - 1e-12) + 1)
    return vectors[:, min(kept, 3):]


def grouping_table(
    end_posture: np.ndarray,
    goals: Mapping[str, np.ndarray],
    fk_position: Callable[[np.ndarray], np.ndarray],
    joint_limits: np.ndarray,
    *,
    joint_readings: Mapping[str, Iterable[int]],
    direction_readings: Mapping[str, np.ndarray],
    tolerance_mm: float,
) -> pd.DataFrame:
    """Which goals lie inside the non-principal space, under several readings of "non-principal".

    Parameters
    ----------
    end_posture, fk_position, joint_limits
        As in :func:`closest_approach`.
    goals : mapping of str to ndarray (3,)
        Goal name -> position, mm.
    joint_readings : mapping of str to iterable of int
        Reading -> 0-based non-principal joints: the closest approach moving only them (:func:`closest_approach`).
    direction_readings : mapping of str to ndarray (3, m)
        Reading -> non-principal Cartesian directions (:func:`cartesian_non_principal`): the distance from the goal
        of the flange moved freely along them from the end of the trajectory.
    tolerance_mm : float
        A goal is inside when its distance is at most this.

    Returns
    -------
    pandas.DataFrame
        Index: readings; columns ``non-principal`` (joints or directions), one distance column (mm) per goal,
        ``goals inside``.
    """
    q_end = np.asarray(end_posture, dtype=float)
    start = fk_position(q_end[None, :])[0]
    rows = {}
    for name, joints in joint_readings.items():
        joints = tuple(joints)
        distances = {g: closest_approach(q_end, p, joints, fk_position, joint_limits)[0] for g, p in goals.items()}
        rows[name] = {"non-principal": joint_label(joints), **distances}
    for name, directions in direction_readings.items():
        basis = np.asarray(directions, dtype=float).reshape(3, -1)
        distances = {}
        for g, p in goals.items():
            offset = np.asarray(p, dtype=float) - start
            distances[g] = float(np.linalg.norm(offset - basis @ (basis.T @ offset)))
        label = "; ".join("(" + ", ".join(f"{c:+.2f}" for c in v) + ")" for v in basis.T) or "none"
        rows[name] = {"non-principal": f"directions {label}" if basis.shape[1] else "no direction", **distances}
    table = pd.DataFrame.from_dict(rows, orient="index")
    table["goals inside"] = [", ".join(g for g in goals if table.at[r, g] <= tolerance_mm) or "none"
                             for r in table.index]
    table.index.name = "reading"
    return table
