"""Inverse kinematics of the RV-2F-1D: analytic branches of the spherical wrist, Newton refinement, limits.

The chain of Table B2.1 has no shoulder offset and a spherical wrist (the axes of J4, J5 and J6 meet in
the wrist centre, 70 mm behind the flange along the tool axis), so for a flange pose the wrist centre
fixes J1 (two choices: arm plane towards or away from it), J2 and J3 follow from a planar two-link arm
whose second link is the elbow offset and forearm combined (two elbow choices) and J4-J6 are the
Euler angles of the remaining rotation (two wrist choices): eight branches. Each is refined by a few
damped Newton steps on the full pose error, its angles are shifted by whole turns into the RV-2F ranges
where possible, and the solutions within the limits are returned ordered by distance to a seed posture.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from stgmm_lib.robot.kinematics import (
    DH_TABLE_B2_1,
    HOME_POSTURE_DEG,
    JOINT_LIMITS_DEG,
    dh_transforms,
    forward_frames,
    geometric_jacobian,
    joint_angles_from_dh,
    limit_violation,
)

__all__ = [
    "IKError",
    "BASE_ENVELOPE_MM",
    "check_outside_base",
    "PathIK",
    "tool_down_rotation",
    "wrist_centre",
    "analytic_branches",
    "refine",
    "solve_pose",
    "solve_path",
]

_D1 = DH_TABLE_B2_1[0].d_mm
_A2 = DH_TABLE_B2_1[1].a_mm
_A3 = DH_TABLE_B2_1[2].a_mm
_D4 = DH_TABLE_B2_1[3].d_mm
_D6 = DH_TABLE_B2_1[5].d_mm
_L = float(np.hypot(_A3, _D4))
_PHI = float(np.arctan2(_D4, _A3))
_LIMITS = np.radians(JOINT_LIMITS_DEG)
_HOME = np.radians(HOME_POSTURE_DEG)


class IKError(ValueError):
    """No inverse-kinematics solution: goal out of reach or every branch outside the joint limits."""


BASE_ENVELOPE_MM = ((100.0, 100.0), (80.0, _D1))
"""The robot's own body below the shoulder, as ``(radius, top)`` cylinders about the J1 axis from the floor, mm: the
base (100 mm radius, 100 mm high) and the J1 column up to the shoulder (80 mm radius), as in the kit's model of the
arm (:mod:`stgmm_lib.robot.urdf`)."""


def check_outside_base(position_mm: np.ndarray) -> None:
    """Raise :class:`IKError` for a flange position below the floor or inside the robot's base or J1 column.

    Such a target has analytic IK solutions (the chain does not know its own volume), but every one of them puts
    the flange inside the robot. Only the flange position is checked, not the links of a posture.
    """
    x, y, z = np.asarray(position_mm, dtype=float).reshape(3)
    where = f"flange position ({x:g}, {y:g}, {z:g}) mm"
    if z < 0.0:
        raise IKError(f"{where} is below the floor (z < 0 in the base frame, whose origin is on the floor under J1)")
    radial = float(np.hypot(x, y))
    for radius, top in BASE_ENVELOPE_MM:
        if radial < radius and z < top:
            raise IKError(f"{where} lies inside the robot's base ({radial:.3g} mm from the J1 axis, below "
                          f"{top:g} mm where the base is {radius:g} mm wide in radius): no posture reaches it")


def tool_down_rotation(position_mm: np.ndarray) -> np.ndarray:
    """Flange orientation with the tool pointing straight down, turned towards the goal.

    Parameters
    ----------
    position_mm : array_like, shape (3,) or (N, 3)
        Flange positions in the base frame, mm.

    Returns
    -------
    numpy.ndarray, shape (3, 3) or (N, 3, 3)
        ``Rz(atan2(y, x)) @ diag(1, -1, -1)``: tool (z) axis along -z of the base, x axis pointing away
        from the robot. At the home posture this is the flange orientation; for any goal it is reached
        with J4 = J6 = 0.
    """
    p = np.asarray(position_mm, dtype=float)
    psi = np.arctan2(p[..., 1], p[..., 0])
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros(p.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, s
    R[..., 1, 0], R[..., 1, 1] = s, -c
    R[..., 2, 2] = -1.0
    return R


def wrist_centre(position_mm: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Wrist centre (intersection of the J4-J6 axes), mm: flange position minus ``d6`` along the tool axis."""
    return np.asarray(position_mm, dtype=float) - _D6 * np.asarray(rotation, dtype=float)[..., :, 2]


def analytic_branches(position_mm: np.ndarray, rotation: np.ndarray, *, theta4_singular: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form DH joint angles of the eight branches.

    Parameters
    ----------
    position_mm : array_like, shape (N, 3)
        Flange positions, base frame, mm.
    rotation : array_like, shape (N, 3, 3)
        Flange orientations.
    theta4_singular : float
        DH angle of J4 used where J5 is straight (wrist singularity), radians.

    Returns
    -------
    theta : numpy.ndarray, shape (8, N, 6)
        DH angles, radians; branch index ``4 * shoulder + 2 * elbow + wrist``.
    reachable : numpy.ndarray of bool, shape (8, N)
        False where the wrist centre is out of the arm's reach for that branch.
    """
    p = np.asarray(position_mm, dtype=float)
    R = np.asarray(rotation, dtype=float)
    w = wrist_centre(p, R)
    n = p.shape[0]
    theta = np.zeros((8, n, 6))
    reachable = np.zeros((8, n), dtype=bool)
    base_angle = np.arctan2(w[:, 1], w[:, 0])
    for shoulder, elbow, wrist in itertools.product((0, 1), (0, 1), (0, 1)):
        b = 4 * shoulder + 2 * elbow + wrist
        t1 = base_angle + np.pi * shoulder
        X = np.cos(t1) * w[:, 0] + np.sin(t1) * w[:, 1]
        Y = -(w[:, 2] - _D1)
        cos_beta = (X**2 + Y**2 - _A2**2 - _L**2) / (2.0 * _A2 * _L)
        reachable[b] = np.abs(cos_beta) <= 1.0
        beta = (1.0 if elbow == 0 else -1.0) * np.arccos(np.clip(cos_beta, -1.0, 1.0))
        t2 = np.arctan2(Y, X) - np.arctan2(_L * np.sin(beta), _A2 + _L * np.cos(beta))
        t3 = beta + _PHI
        first = np.stack([t1, t2, t3, np.zeros(n), np.zeros(n), np.zeros(n)], axis=1)
        links = dh_transforms(first[:, :3], DH_TABLE_B2_1[:3])
        R03 = links[:, 0, :3, :3] @ links[:, 1, :3, :3] @ links[:, 2, :3, :3]
        M = np.swapaxes(R03, 1, 2) @ R
        s5 = (1.0 if wrist == 0 else -1.0) * np.hypot(M[:, 0, 2], M[:, 1, 2])
        t5 = np.arctan2(s5, M[:, 2, 2])
        singular = np.abs(s5) < 1e-9
        safe = np.where(singular, 1.0, s5)
        t4 = np.where(singular, theta4_singular, np.arctan2(-M[:, 1, 2] / safe, -M[:, 0, 2] / safe))
        t46 = np.arctan2(M[:, 1, 0], M[:, 0, 0])
        t6 = np.where(singular, t46 - theta4_singular, np.arctan2(-M[:, 2, 1] / safe, M[:, 2, 0] / safe))
        theta[b] = np.stack([t1, t2, t3, t4, t5, t6], axis=1)
    return theta, reachable


def _pose_error(q: np.ndarray, position_mm: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    T = forward_frames(q)[:, 6]
    dp = position_mm - T[:, :3, 3]
    Rc = T[:, :3, :3]
    dw = 0.5 * sum(np.cross(Rc[:, :, k], rotation[:, :, k]) for k in range(3))
    return np.concatenate([dp, dw], axis=1)


def refine(q: np.ndarray, position_mm: np.ndarray, rotation: np.ndarray, *, iterations: int = 3, damping: float = 1e-6) -> np.ndarray:
    """Damped Newton (Levenberg-Marquardt) steps on the flange pose error.

    Parameters
    ----------
    q : numpy.ndarray, shape (N, 6)
        Initial Mitsubishi joint angles, radians.
    position_mm : numpy.ndarray, shape (N, 3)
    rotation : numpy.ndarray, shape (N, 3, 3)
    iterations : int
    damping : float
        Damping ``lambda^2`` of ``dq = J^T (J J^T + lambda^2 I)^-1 e``, with the angular rows scaled by 100 mm.

    Returns
    -------
    numpy.ndarray, shape (N, 6)
    """
    q = np.array(q, dtype=float)
    scale = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])
    for _ in range(iterations):
        e = _pose_error(q, position_mm, rotation) * scale
        J = geometric_jacobian(q) * scale[:, None]
        JJt = J @ np.swapaxes(J, 1, 2) + damping * np.eye(6)
        q += np.einsum("nji,nj->ni", J, np.linalg.solve(JJt, e[..., None])[..., 0])
    return q


def _wrap(q: np.ndarray) -> np.ndarray:
    return (q + np.pi) % (2.0 * np.pi) - np.pi


def _turn_variants(q: np.ndarray) -> list[np.ndarray]:
    """All whole-turn equivalents of one posture that lie within the limits."""
    per_joint = []
    for j in range(6):
        options = [q[j] + 2.0 * np.pi * k for k in (-1, 0, 1)]
        per_joint.append([v for v in options if _LIMITS[j, 0] - 1e-9 <= v <= _LIMITS[j, 1] + 1e-9])
    return [np.array(combo) for combo in itertools.product(*per_joint)]


def solve_pose(position_mm: np.ndarray, rotation: np.ndarray, *, seed: np.ndarray | None = None) -> list[np.ndarray]:
    """All IK solutions within the joint limits for one flange pose, nearest to the seed first.

    Parameters
    ----------
    position_mm : array_like, shape (3,)
        Flange (J6 frame) origin in the base frame, mm.
    rotation : array_like, shape (3, 3)
        Flange orientation in the base frame.
    seed : array_like, shape (6,), optional
        Mitsubishi joint angles, radians, used to order the solutions (Euclidean distance);
        default the home posture.

    Returns
    -------
    list of numpy.ndarray, shape (6,)
        Mitsubishi joint angles, radians; empty if the pose is out of reach or all branches violate limits.
        Ties are broken by branch index, so the order is deterministic.

    Raises
    ------
    IKError
        For a position below the floor or inside the robot's base (:func:`check_outside_base`).
    """
    check_outside_base(position_mm)
    p = np.asarray(position_mm, dtype=float).reshape(1, 3)
    R = np.asarray(rotation, dtype=float).reshape(1, 3, 3)
    seed = _HOME if seed is None else np.asarray(seed, dtype=float)
    theta, reachable = analytic_branches(p, R)
    q = refine(_wrap(joint_angles_from_dh(theta[:, 0])), np.repeat(p, 8, 0), np.repeat(R, 8, 0))
    residual = np.linalg.norm(_pose_error(q, np.repeat(p, 8, 0), np.repeat(R, 8, 0))[:, :3], axis=1)
    candidates = []
    for b in range(8):
        if not reachable[b, 0] or residual[b] > 1e-3:
            continue
        for variant in _turn_variants(_wrap(q[b])):
            candidates.append((float(np.linalg.norm(variant - seed)), b, variant))
    candidates.sort(key=lambda item: (round(item[0], 9), item[1]))
    unique: list[np.ndarray] = []
    for _, _, variant in candidates:
        if not any(np.allclose(variant, u, atol=1e-7) for u in unique):
            unique.append(variant)
    return unique


@dataclass(frozen=True)
class PathIK:
    """Joint-space path of a Cartesian path.

    Attributes
    ----------
    q : numpy.ndarray, shape (N, 6)
        Mitsubishi joint angles, radians, of the chosen branch (NaN where out of reach).
    ok : bool
        True if every sample is reachable and within the joint limits and the residual is below tolerance.
    reason : str
        Empty if ``ok``; otherwise why the path was rejected, naming the joint, the sample and the value.
    branch : int
        Index of the chosen analytic branch (see :func:`analytic_branches`).
    max_residual_mm : float
        Largest flange position error of the solution, mm.
    """

    q: np.ndarray
    ok: bool
    reason: str
    branch: int
    max_residual_mm: float


def solve_path(
    position_mm: np.ndarray,
    rotation: np.ndarray,
    *,
    seed: np.ndarray | None = None,
    time_s: np.ndarray | None = None,
    tolerance_mm: float = 0.01,
) -> PathIK:
    """Inverse kinematics of a whole path on one continuous branch.

    The branch is the one whose first sample is nearest to ``seed`` among the branches that reach every
    sample; J1, J4 and J6 are unwrapped along the path and shifted by whole turns to start nearest to the
    seed. The path is rejected (``ok=False``) if no branch reaches every sample, if the chosen branch leaves
    the joint limits or if the residual exceeds ``tolerance_mm``.

    Parameters
    ----------
    position_mm : array_like, shape (N, 3)
        Flange positions, base frame, mm.
    rotation : array_like, shape (N, 3, 3)
        Flange orientations.
    seed : array_like, shape (6,), optional
        Mitsubishi joint angles, radians; default the home posture.
    time_s : array_like, shape (N,), optional
        Sample times, only used to word the rejection reason.
    tolerance_mm : float
        Largest accepted flange position residual, mm.

    Returns
    -------
    PathIK
    """
    p = np.asarray(position_mm, dtype=float)
    R = np.asarray(rotation, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or R.shape != (p.shape[0], 3, 3):
        raise ValueError(f"position_mm must have shape (N, 3) and rotation (N, 3, 3), got {p.shape} and {R.shape}")
    seed = _HOME if seed is None else np.asarray(seed, dtype=float)
    n = p.shape[0]
    t = np.arange(n) if time_s is None else np.asarray(time_s, dtype=float)
    where = (lambda i: f"t = {t[i]:.3f} s") if time_s is not None else (lambda i: f"sample {i}")
    theta, reachable = analytic_branches(p, R)
    full = reachable.all(axis=1)
    if not full.any():
        first_bad = int(np.argmax(~reachable.any(axis=0)))
        return PathIK(np.full((n, 6), np.nan), False, f"out of reach at {where(first_bad)} "
                      f"(position {np.round(p[first_bad], 1).tolist()} mm)", -1, float("nan"))
    best, best_q, best_dist = -1, None, np.inf
    for b in np.flatnonzero(full):
        q = np.unwrap(joint_angles_from_dh(theta[b]), axis=0)
        q -= 2.0 * np.pi * np.round((q[0] - seed) / (2.0 * np.pi))
        dist = float(np.linalg.norm(q[0] - seed))
        if dist < best_dist - 1e-9:
            best, best_q, best_dist = int(b), q, dist
    q = refine(best_q, p, R, iterations=2)
    residual = float(np.linalg.norm(_pose_error(q, p, R)[:, :3], axis=1).max())
    out_of_range = limit_violation(q, time_s)
    if out_of_range:
        return PathIK(q, False, out_of_range, best, residual)
    if residual > tolerance_mm:
        return PathIK(q, False, f"IK residual {residual:.3g} mm exceeds {tolerance_mm} mm", best, residual)
    return PathIK(q, True, "", best, residual)
