"""Joint-coordinate trajectories of seated reach-to-grasp movements for :mod:`data_synth.arm_model`.

A trial is a rest period, the movement and a hold at the target. The movement has two overlapping minimum-jerk
sub-movements (thesis 3.3.3): the arm is raised (shoulder elevation with elbow flexion), then reaches forward (elbow
extension, the rest of the shoulder motion and the trunk). Less smooth movements add corrective sub-movements that
leave the start and end postures unchanged. A spastic elbow flexor (Biceps) resists its fast stretch: the elbow
movements of a plan with an ``elbow_catch`` lag the other joints' and the extension is interrupted by a "catch", a
slowing of the elbow (see :func:`elbow_extension_progress`) that lengthens the extension. The final shoulder posture
is found from the target's direction (see :func:`aim_shoulder`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.signal import find_peaks

from stgmm_lib.robot.trajectory import minimum_jerk

from .arm_model import (
    JOINT_COORDINATES,
    REST_HUMERUS,
    ArmGeometry,
    forward_kinematics,
    swing_from_hanging,
)

__all__ = [
    "ReachPlan",
    "aim_shoulder",
    "elbow_extension_progress",
    "caught_elbow_progress",
    "elbow_when_others_stop",
    "reach_trajectory",
    "speed",
    "segment_true",
]

FS_HZ = 120.0
SHOULDER_LIMIT_DEG = 88.5
"""Largest shoulder flexion and abduction of a trajectory (the arm model's coordinates end at the horizontal)."""


@dataclass(frozen=True)
class ReachPlan:
    """Everything that defines one reach trial (angles in degrees, times in s).

    Attributes
    ----------
    rest, mid, final : dict of str -> float
        Joint coordinates at rest, after the raising sub-movement and at the target.
    duration_s : float
        Duration of the movement (first sub-movement start to last sub-movement end).
    rest_s, hold_s : float
        Rest before and hold after the movement.
    raise_fraction, reach_fraction : float
        Durations of the two sub-movements as fractions of ``duration_s``; they overlap when their sum exceeds 1.
    corrections : tuple of (centre, width, {coordinate: amplitude})
        Corrective sub-movements: a bump of the given amplitude (deg) peaking at normalised time ``centre``, rising
        and falling over ``width`` each (so it lasts from ``centre - width`` to ``centre + width``).
    elbow_catch : tuple of (delay, level, hold) or None
        Spastic catch of the elbow extension (see :func:`elbow_extension_progress`): the elbow's raising and reach
        sub-movements lag the other joints' by ``delay`` (in units of the other joints' movement time), and the reach
        one slows down for ``hold`` (fraction of its own duration) once it has covered ``level`` (0..1) of its range.
        The catch lengthens the extension by ``1 / (1 - hold)`` rather than speeding up its moving parts, so the
        elbow is never faster than in a plain extension and the elbow is the last joint to stop; ``duration_s`` spans
        all joints. None: the elbow moves with the others.
    shoulder_stop : dict of str -> float or None
        Shoulder coordinates (``shoulder_flexion``, ``shoulder_abduction``, ``shoulder_rotation``) at which the
        shoulder arrives when the other joints stop during a catch, aimed for the elbow angle of that moment (see
        :func:`elbow_when_others_stop`); the shoulder then follows the completing extension to its ``final``
        coordinates, in proportion to the elbow's progress, so that the hand approaches the target along the
        shoulder-target line. None: the shoulder moves straight to ``final``.
    """

    rest: dict[str, float]
    mid: dict[str, float]
    final: dict[str, float]
    duration_s: float
    rest_s: float
    hold_s: float
    raise_fraction: float = 0.55
    reach_fraction: float = 0.6
    corrections: tuple = ()
    elbow_catch: tuple[float, float, float] | None = None
    shoulder_stop: dict[str, float] | None = None

    @property
    def n_frames(self) -> int:
        """Samples in the recording at 120 Hz."""
        return int(np.ceil((self.rest_s + self.duration_s + self.hold_s) * FS_HZ))


CATCH_RESIDUAL_SPEED = 0.25
"""Share of a plain minimum-jerk extension that goes on during a catch (the elbow slows down, it does not stop)."""


def elbow_extension_progress(v: np.ndarray, level: float, hold: float) -> np.ndarray:
    """Progress (0..1) of an elbow extension interrupted by a spastic catch, at normalised times ``v`` (0..1).

    The extension covers ``level`` of its range by a minimum-jerk movement, nearly stops for ``hold`` (fraction of the
    extension's duration), then completes by a second minimum-jerk movement; :data:`CATCH_RESIDUAL_SPEED` of a plain
    minimum-jerk extension is blended in, so the elbow keeps creeping through the catch. ``hold = 0`` gives a plain
    two-piece extension of the same duration.

    Parameters
    ----------
    v : ndarray
        Normalised time of the extension sub-movement (values outside [0, 1] are clipped).
    level : float
        Share of the range covered before the catch, in (0, 1).
    hold : float
        Duration of the catch as a share of the extension's duration, in [0, 1).
    """
    if not 0.0 < level < 1.0 or not 0.0 <= hold < 1.0:
        raise ValueError(f"catch level must lie in (0, 1) and hold in [0, 1), got {level}, {hold}")
    moving = 1.0 - hold
    first = level * minimum_jerk(v / (level * moving))
    second = (1.0 - level) * minimum_jerk((v - level * moving - hold) / ((1.0 - level) * moving))
    return (1.0 - CATCH_RESIDUAL_SPEED) * (first + second) + CATCH_RESIDUAL_SPEED * minimum_jerk(v)


def _span(reach_fraction: float, elbow_catch: tuple[float, float, float] | None) -> float:
    """Duration of the movement in units of the other joints' movement time (1 without a catch)."""
    if elbow_catch is None:
        return 1.0
    delay, _, hold = elbow_catch
    return 1.0 + delay + reach_fraction * hold / (1.0 - hold)


def _two_stage(q0, qm, qf, s1, s2):
    """A coordinate moved from ``q0`` to ``qm`` with progress ``s1`` and on to ``qf`` with progress ``s2``."""
    return q0 + (qm - q0) * s1 + (qf - qm) * s2


def caught_elbow_progress(raise_fraction: float, reach_fraction: float, elbow_catch: tuple[float, float, float],
                          tau_others: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Progress (0..1) of the elbow's raising and reach sub-movements under a catch, at the other joints'
    normalised times ``tau_others`` (1 = the other joints stop); parameters as :class:`ReachPlan`. The elbow angle
    is ``rest + (mid - rest) * s1 + (final - mid) * s2`` for the returned ``(s1, s2)``."""
    delay, level, hold = elbow_catch
    tau_elbow = np.asarray(tau_others, dtype=float) - delay
    start = 1.0 - reach_fraction
    span = _span(reach_fraction, elbow_catch)
    return (minimum_jerk(tau_elbow / raise_fraction),
            elbow_extension_progress((tau_elbow - start) / (span - delay - start), level, hold))


def elbow_when_others_stop(plan: ReachPlan) -> float:
    """Elbow extension (deg) when the joints other than the elbow end their movement (the plan's final elbow angle
    without a catch)."""
    qf = plan.final.get("elbow_extension", 0.0)
    if plan.elbow_catch is None:
        return float(qf)
    s1, s2 = caught_elbow_progress(plan.raise_fraction, plan.reach_fraction, plan.elbow_catch, np.array([1.0]))
    return float(_two_stage(plan.rest.get("elbow_extension", 0.0), plan.mid.get("elbow_extension", 0.0), qf,
                            s1[0], s2[0]))


def reach_trajectory(plan: ReachPlan, *, duration_s: float | None = None) -> dict[str, np.ndarray]:
    """Joint-coordinate trajectories of a plan sampled at 120 Hz, shape (N,) each.

    Parameters
    ----------
    plan : ReachPlan
    duration_s : float, optional
        Override of ``plan.duration_s`` (the recording length follows it).
    """
    if duration_s is not None:
        plan = replace(plan, duration_s=duration_s)
    t = np.arange(plan.n_frames) / FS_HZ
    tau = (t - plan.rest_s) / plan.duration_s
    # the movement spans the other joints' movement (length 1 in tau_others), the elbow's lag and the catch's extra
    # extension time
    tau_others = tau * _span(plan.reach_fraction, plan.elbow_catch)
    s1 = minimum_jerk(tau_others / plan.raise_fraction)
    s2 = minimum_jerk((tau_others - (1.0 - plan.reach_fraction)) / plan.reach_fraction)
    stop = plan.shoulder_stop or {}
    q = {}
    for k in JOINT_COORDINATES:
        q0, qm, qf = plan.rest.get(k, 0.0), plan.mid.get(k, 0.0), stop.get(k, plan.final.get(k, 0.0))
        q[k] = _two_stage(q0, qm, qf, s1, s2)
    if plan.elbow_catch is not None:
        s1_elbow, s2_elbow = caught_elbow_progress(plan.raise_fraction, plan.reach_fraction, plan.elbow_catch,
                                                   tau_others)
        q0, qm, qf = (plan.rest.get("elbow_extension", 0.0), plan.mid.get("elbow_extension", 0.0),
                      plan.final.get("elbow_extension", 0.0))
        q["elbow_extension"] = _two_stage(q0, qm, qf, s1_elbow, s2_elbow)
        if stop:
            e_stop, e_final = elbow_when_others_stop(plan), plan.final.get("elbow_extension", 0.0)
            follow = np.where(tau_others >= 1.0, (q["elbow_extension"] - e_stop) / max(e_final - e_stop, 1e-9), 0.0)
            follow = np.clip(follow, 0.0, 1.0)
            for k, value in stop.items():
                q[k] = q[k] + (plan.final[k] - value) * follow
    for centre, width, amplitudes in plan.corrections:
        bump = minimum_jerk((tau - centre + width) / width) - minimum_jerk((tau - centre) / width)
        for k, amp in amplitudes.items():
            q[k] = q[k] + amp * bump
    q["elbow_extension"] = np.minimum(q["elbow_extension"], 179.5)
    for k in ("shoulder_flexion", "shoulder_abduction"):  # corrections never lift the arm over the horizontal
        q[k] = np.clip(q[k], -SHOULDER_LIMIT_DEG, SHOULDER_LIMIT_DEG)
    return q


def aim_shoulder(
    geometry: ArmGeometry,
    posture: dict[str, np.ndarray],
    target_cm: np.ndarray,
    swivel_deg: np.ndarray,
    *,
    check: bool = True,
) -> dict[str, np.ndarray]:
    """Shoulder flexion, abduction and rotation that point the grasp point at a target.

    The arm below the shoulder (elbow, forearm, wrist angles of ``posture``) fixes the shoulder-to-grasp vector in
    upper-arm axes; the shoulder rotation that aligns it with the shoulder-to-target direction is unique up to a turn
    about that direction, chosen so that the elbow lies ``swivel_deg`` lateral of the vertical plane through the
    shoulder-target line (0 = elbow below the line). The grasp point ends on the shoulder-target ray at the distance
    the arm's posture gives; it meets the target exactly when that distance matches.

    Parameters
    ----------
    geometry : ArmGeometry
        Right-arm geometry (targets given for a right arm).
    posture : dict of str -> ndarray, shape (M,)
        Joint coordinates of M postures; the shoulder ones are ignored.
    target_cm : ndarray, shape (M, 3)
        Targets in the global frame.
    swivel_deg : ndarray, shape (M,)
    check : bool
        Raise ValueError when a posture would lift the upper arm above the shoulder's horizontal plane (its downward
        direction cosine below 0.05); False returns such postures too.

    Returns
    -------
    dict with ``shoulder_flexion``, ``shoulder_abduction``, ``shoulder_rotation`` (deg, shape (M,)) and
    ``reach_gap_cm`` (target distance minus the arm's reach, cm).
    """
    if geometry.side != "R":
        raise ValueError("aim_shoulder works on the right-arm geometry; mirror targets of a left arm first")
    base = {k: v for k, v in posture.items() if not k.startswith("shoulder_")}
    pose = forward_kinematics(geometry, base)
    m = pose.positions.shape[0]
    R_trunk = pose.rotations[:, 4]
    R_hum = pose.rotations[:, 2]
    v = np.einsum("nji,nj->ni", R_hum, pose.grasp - pose.centres["shoulder"])  # grasp in upper-arm axes
    reach = np.linalg.norm(v, axis=1)
    to_target = np.asarray(target_cm, dtype=float) - pose.centres["shoulder"]
    distance = np.linalg.norm(to_target, axis=1)
    u = np.einsum("nji,nj->ni", R_trunk, to_target) / distance[:, None]  # trunk axes
    v_trunk = np.einsum("ij,nj->ni", REST_HUMERUS, v) / reach[:, None]  # with the arm hanging
    R0 = _align(v_trunk, u)
    d0 = np.einsum("nij,j->ni", R0 @ REST_HUMERUS, np.array([-1.0, 0.0, 0.0]))
    down = np.broadcast_to([0.0, 0.0, 1.0], (m, 3))
    w0 = _unit(down - np.sum(down * u, 1, keepdims=True) * u)
    lateral = np.broadcast_to([0.0, 1.0, 0.0], (m, 3))
    wl = lateral - np.sum(lateral * u, 1, keepdims=True) * u - np.sum(lateral * w0, 1, keepdims=True) * w0
    wl = _unit(wl)
    psi = np.radians(np.asarray(swivel_deg, dtype=float))
    w = np.cos(psi)[:, None] * w0 + np.sin(psi)[:, None] * wl
    d0p = d0 - np.sum(d0 * u, 1, keepdims=True) * u
    delta = np.arctan2(np.sum(np.cross(d0p, w) * u, 1), np.sum(d0p * w, 1))
    R_sh = _axis_angle(u, delta) @ R0 @ REST_HUMERUS
    d = -R_sh[:, :, 0]
    if check and np.any(d[:, 2] <= 0.05):
        raise ValueError("target direction would lift the upper arm above the shoulder's horizontal plane")
    flexion = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    abduction = np.degrees(np.arctan2(d[:, 1], d[:, 2]))
    twist = REST_HUMERUS.T @ np.transpose(swing_from_hanging(d), (0, 2, 1)) @ R_sh  # = Rx(rotation)
    rotation = np.degrees(np.arctan2(twist[:, 2, 1], twist[:, 1, 1]))
    return {
        "shoulder_flexion": flexion,
        "shoulder_abduction": abduction,
        "shoulder_rotation": rotation,
        "reach_gap_cm": distance - reach,
    }


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation matrices, axis (M, 3) unit, angle (M,) rad."""
    k = axis
    K = np.zeros((len(k), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -k[:, 2], k[:, 1]
    K[:, 1, 0], K[:, 1, 2] = k[:, 2], -k[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -k[:, 1], k[:, 0]
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotations taking unit vectors a (M, 3) to b (M, 3)."""
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=1)
    c = np.sum(a * b, axis=1)
    angle = np.arctan2(s, c)
    safe = np.where(s > 1e-12, s, 1.0)
    return _axis_angle(axis / safe[:, None], np.where(s > 1e-12, angle, 0.0))


def speed(positions: np.ndarray, fs: float = FS_HZ) -> np.ndarray:
    """Tangential speed (cm/s) of positions (N, 3) by central differences."""
    return np.linalg.norm(np.gradient(positions, 1.0 / fs, axis=0), axis=1)


def segment_true(m2_speed: np.ndarray, m3_speed: np.ndarray, fraction: float = 0.10) -> tuple[int, int, int]:
    """Onset, split and offset frames of a noise-free reach (thesis 3.3.3).

    Onset and offset bound the run of frames containing the peak where the M2 speed is at least ``fraction`` of its
    peak; the split is the interior local minimum of the M3 speed with the largest prominence between them (-1 if
    there is none).
    """
    peak = int(np.argmax(m2_speed))
    below = m2_speed < fraction * m2_speed[peak]
    before = np.flatnonzero(below[:peak])
    after = np.flatnonzero(below[peak:])
    if before.size == 0 or after.size == 0:
        raise ValueError("movement not contained in the recording")
    onset, offset = int(before[-1]) + 1, peak + int(after[0]) - 1
    minima, props = find_peaks(-m3_speed[onset : offset + 1], prominence=0.0)
    split = onset + int(minima[np.argmax(props["prominences"])]) if minima.size else -1
    return onset, split, offset
