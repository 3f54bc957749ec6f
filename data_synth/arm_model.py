"""Rigid-body arm model with the five G4 sensors of the ENHANCE protocol (thesis 3.2.2, Figure 4).

Segments: trunk, shoulder girdle (clavicle-scapula), upper arm, forearm and hand, driven by eleven joint coordinates
(:data:`JOINT_COORDINATES`). Sensors (thesis 3.2.2):

* M1 on the metacarpophalangeal joint of the index finger (hand),
* M2 on the dorsal surface of the forearm, 1/3 of the forearm length proximal to the ulnar head,
* M3 on the lateral surface of the upper arm, at the middle of the upper arm,
* M4 on the mid-point of the superior-lateral border of the acromion (shoulder girdle),
* M5 on the mid-sternum (trunk).

Frames (right arm; a left arm is the mirror image in the subject's mid-sagittal plane, see :func:`mirror`):

* global (G4 source) frame: X forward (toward the targets), Y to the subject's right, Z down; positions in cm;
* trunk = M5 axes: equal to the global axes when the subject sits upright (X anterior, Y right, Z down);
* girdle = M4 axes: equal to the trunk axes with the girdle in its rest position;
* upper arm = M3 axes: X along the humerus pointing proximally (elbow -> shoulder), Z out of the lateral skin surface,
  Y = Z x X (posterior with the arm hanging);
* forearm = M2 axes: X along the forearm pointing distally (elbow -> wrist), Z out of the dorsal skin surface,
  Y = Z x X (radial side);
* hand = M1 axes: X along the hand pointing distally (wrist -> index MCP), Z dorsal, Y = Z x X (radial side).

The sensor axes are aligned with the segment axes; this is the assumption under which the joint-angle definitions of
Table A4.1 (``stgmm_lib.stroke.kinematics``) measure anatomical angles. The joint coordinates are defined so that these
definitions recover them exactly from noise-free sensor data (the ground truth of the synthetic cohort):

* ``shoulder_flexion`` f and ``shoulder_abduction`` a (deg) set the distal humerus direction d in trunk axes through
  ``tan f = d_x / d_z`` (sagittal-plane elevation) and ``tan a = d_y / d_z`` (frontal-plane elevation); both 0 with the
  arm hanging, |f|, |a| < 90;
* ``shoulder_rotation`` (deg): rotation about the humerus axis after the minimal swing from the hanging position;
* ``elbow_extension`` (deg): included angle between upper arm and forearm, 180 = full extension;
* ``pronation`` (deg): forearm rotation about an axis parallel to the forearm X axis that passes
  :attr:`ArmGeometry.ps_axis_offset_cm` away from the elbow flexion centre (the radius turns about the ulna, so no
  point of the forearm stays fixed relative to the upper arm: the elbow is not a ball joint);
* ``wrist_abduction`` w_a then ``wrist_flexion`` w_f (deg): hand axes = forearm axes * Rz(w_a) * Ry(w_f), positive
  flexion palmar, positive abduction radial;
* ``trunk_flexion`` (deg, forward) about the hip axis and ``trunk_rotation`` (deg, toward the right) about the trunk's
  long axis; ``girdle_elevation`` and ``girdle_protraction`` (deg) about the sterno-clavicular joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "JOINT_COORDINATES",
    "SENSORS",
    "JOINT_CENTRES",
    "REST_HUMERUS",
    "ArmGeometry",
    "ArmPose",
    "forward_kinematics",
    "humerus_direction",
    "swing_from_hanging",
    "mirror",
    "rot_x",
    "rot_y",
    "rot_z",
]

JOINT_COORDINATES: tuple[str, ...] = (
    "trunk_flexion",
    "trunk_rotation",
    "girdle_elevation",
    "girdle_protraction",
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_extension",
    "pronation",
    "wrist_flexion",
    "wrist_abduction",
)
"""Joint coordinates driving the model, all in degrees."""

SENSORS: tuple[str, ...] = ("M1", "M2", "M3", "M4", "M5")
"""Sensor names; index 0 ... 4 of the sensor axis of :class:`ArmPose`."""

JOINT_CENTRES: dict[str, tuple[str, str]] = {
    "wrist": ("M2", "M1"),
    "elbow": ("M3", "M2"),
    "shoulder": ("M4", "M3"),
}
"""Joint centre -> (parent sensor, child sensor) between which it lies."""

REST_HUMERUS = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
"""Humerus axes in trunk axes with the arm hanging: columns X (up), Y (back), Z (lateral)."""

_MIRROR = np.diag([1.0, -1.0, 1.0])


def _as_angle(values: np.ndarray | float) -> np.ndarray:
    return np.radians(np.asarray(values, dtype=float))


def rot_x(angle_deg: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about X, shape (..., 3, 3), for angles in degrees."""
    a = _as_angle(angle_deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(angle_deg: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about Y, shape (..., 3, 3), for angles in degrees."""
    a = _as_angle(angle_deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(angle_deg: np.ndarray | float) -> np.ndarray:
    """Rotation matrices about Z, shape (..., 3, 3), for angles in degrees."""
    a = _as_angle(angle_deg)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors: R (..., 3, 3) times v (..., 3) or (3,)."""
    return np.einsum("...ij,...j->...i", R, v)


@dataclass(frozen=True)
class ArmGeometry:
    """Segment lengths, sensor placements and the subject's seat position, in cm.

    Offsets are given in the axes of the segment they belong to (see the module docstring), for a right arm.
    Use :meth:`for_stature` for a subject-scaled geometry.
    """

    upper_arm_cm: float = 31.0
    forearm_cm: float = 25.0
    hand_cm: float = 9.0
    hip_cm: tuple[float, float, float] = (-45.0, 0.0, 18.0)
    sternum_from_hip_cm: tuple[float, float, float] = (9.0, 0.0, -36.0)
    sc_from_hip_cm: tuple[float, float, float] = (7.0, 2.0, -44.0)
    shoulder_from_sc_cm: tuple[float, float, float] = (-4.0, 16.0, 2.0)
    acromion_from_sc_cm: tuple[float, float, float] = (-3.0, 17.0, -2.0)
    m3_depth_cm: float = 4.0
    m2_depth_cm: float = 3.0
    m1_from_wrist_cm: tuple[float, float, float] = (9.0, 1.5, 1.5)
    grasp_from_wrist_cm: tuple[float, float, float] = (8.0, 3.0, -3.0)
    ps_axis_offset_cm: tuple[float, float, float] = (0.0, 1.2, 0.8)
    side: str = "R"

    def __post_init__(self) -> None:
        if self.side not in ("R", "L"):
            raise ValueError(f"side must be 'R' or 'L', got {self.side!r}")
        for name in ("upper_arm_cm", "forearm_cm", "hand_cm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")

    @classmethod
    def for_stature(cls, stature_cm: float, *, side: str = "R", reference_cm: float = 170.0) -> "ArmGeometry":
        """Geometry scaled isotropically from the 170 cm reference subject.

        Parameters
        ----------
        stature_cm : float
            Body height in cm (typical adults 145-195).
        side : {"R", "L"}
            The tested arm.
        reference_cm : float
            Stature of the default geometry.
        """
        if not 100.0 < stature_cm < 230.0:
            raise ValueError(f"stature_cm must be a human body height in cm, got {stature_cm}")
        k = stature_cm / reference_cm
        base = cls()
        scaled = {}
        for name in base.__dataclass_fields__:
            value = getattr(base, name)
            if name in ("side", "hip_cm"):  # the seat position is set by the room, not by the subject
                continue
            scaled[name] = tuple(k * v for v in value) if isinstance(value, tuple) else k * value
        return replace(base, side=side, **scaled)


@dataclass(frozen=True)
class ArmPose:
    """Result of :func:`forward_kinematics` for N frames.

    Attributes
    ----------
    positions : ndarray, shape (N, 5, 3)
        Sensor origins M1 ... M5 in cm, global frame.
    rotations : ndarray, shape (N, 5, 3, 3)
        Sensor axes (columns X, Y, Z) in the global frame; maps sensor coordinates to global coordinates.
    centres : dict of str -> ndarray, shape (N, 3)
        True joint centres ``wrist``, ``elbow`` (centre of the flexion axis) and ``shoulder`` (gleno-humeral), cm.
    grasp : ndarray, shape (N, 3)
        Grasp point between thumb and index finger, cm.
    """

    positions: np.ndarray
    rotations: np.ndarray
    centres: dict[str, np.ndarray] = field(default_factory=dict)
    grasp: np.ndarray | None = None


def _coordinates(q: Mapping[str, np.ndarray | float]) -> tuple[dict[str, np.ndarray], int]:
    unknown = set(q) - set(JOINT_COORDINATES)
    if unknown:
        raise ValueError(f"unknown joint coordinate(s): {', '.join(sorted(unknown))}")
    arrays = {k: np.atleast_1d(np.asarray(q.get(k, 0.0), dtype=float)) for k in JOINT_COORDINATES}
    n = max(a.shape[0] for a in arrays.values())
    for k, a in arrays.items():
        if a.ndim != 1 or a.shape[0] not in (1, n):
            raise ValueError(f"joint coordinate {k!r} must be a scalar or shape ({n},), got {a.shape}")
        arrays[k] = np.broadcast_to(a, (n,))
    for k in ("shoulder_flexion", "shoulder_abduction"):
        if np.any(np.abs(arrays[k]) >= 89.0):
            raise ValueError(f"{k} must stay within (-89, 89) deg (arm below the horizontal plane of the shoulder)")
    if np.any((arrays["elbow_extension"] <= 0) | (arrays["elbow_extension"] > 180)):
        raise ValueError("elbow_extension must lie in (0, 180] deg")
    return arrays, n


def humerus_direction(flexion_deg: np.ndarray, abduction_deg: np.ndarray) -> np.ndarray:
    """Distal humerus direction in trunk axes for given flexion and abduction (deg), shape (N, 3), unit vectors."""
    f, a = _as_angle(flexion_deg), _as_angle(abduction_deg)
    d = np.stack([np.sin(f) * np.cos(a), np.cos(f) * np.sin(a), np.cos(f) * np.cos(a)], -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def swing_from_hanging(direction: np.ndarray) -> np.ndarray:
    """Minimal rotation taking the downward trunk axis (0, 0, 1) to ``direction`` (N, 3); shape (N, 3, 3)."""
    d = np.asarray(direction, dtype=float)
    axis = np.stack([-d[:, 1], d[:, 0], np.zeros(len(d))], -1)
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, d[:, 2])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 1.0)
    return Rotation.from_rotvec(axis * scale[:, None]).as_matrix()


def forward_kinematics(geometry: ArmGeometry, q: Mapping[str, np.ndarray | float]) -> ArmPose:
    """Sensor poses and joint centres for joint-coordinate trajectories.

    Parameters
    ----------
    geometry : ArmGeometry
        Subject geometry; ``geometry.side == "L"`` returns the mirror image of the right arm (:func:`mirror`).
    q : mapping of str -> array_like, shape (N,) or scalar
        Joint coordinates in degrees (:data:`JOINT_COORDINATES`; missing ones are 0).

    Returns
    -------
    ArmPose
    """
    c, n = _coordinates(q)
    g = geometry
    hip = np.asarray(g.hip_cm, dtype=float)
    R_trunk = rot_y(-c["trunk_flexion"]) @ rot_z(c["trunk_rotation"])
    sternum = hip + _apply(R_trunk, np.asarray(g.sternum_from_hip_cm))
    sc = hip + _apply(R_trunk, np.asarray(g.sc_from_hip_cm))
    R_girdle = R_trunk @ rot_z(-c["girdle_protraction"]) @ rot_x(-c["girdle_elevation"])
    acromion = sc + _apply(R_girdle, np.asarray(g.acromion_from_sc_cm))
    shoulder = sc + _apply(R_girdle, np.asarray(g.shoulder_from_sc_cm))

    d = humerus_direction(c["shoulder_flexion"], c["shoulder_abduction"])
    R_humerus = R_trunk @ swing_from_hanging(d) @ REST_HUMERUS @ rot_x(c["shoulder_rotation"])
    elbow = shoulder + _apply(R_humerus, np.array([-g.upper_arm_cm, 0.0, 0.0]))
    m3 = shoulder + _apply(R_humerus, np.array([-g.upper_arm_cm / 2.0, 0.0, g.m3_depth_cm]))

    R_flex = R_humerus @ rot_z(-c["elbow_extension"])
    R_pro = rot_x(-c["pronation"])
    R_forearm = R_flex @ R_pro
    offset = np.asarray(g.ps_axis_offset_cm, dtype=float)

    def forearm_point(x: np.ndarray) -> np.ndarray:
        return elbow + _apply(R_flex, offset + _apply(R_pro, np.asarray(x, dtype=float) - offset))

    m2 = forearm_point(np.array([2.0 * g.forearm_cm / 3.0, 0.0, g.m2_depth_cm]))
    wrist = forearm_point(np.array([g.forearm_cm, 0.0, 0.0]))
    R_hand = R_forearm @ rot_z(c["wrist_abduction"]) @ rot_y(c["wrist_flexion"])
    m1 = wrist + _apply(R_hand, np.asarray(g.m1_from_wrist_cm))
    grasp = wrist + _apply(R_hand, np.asarray(g.grasp_from_wrist_cm))

    positions = np.stack([m1, m2, m3, acromion, sternum], axis=1)
    rotations = np.stack([R_hand, R_forearm, R_humerus, R_girdle, np.broadcast_to(R_trunk, (n, 3, 3))], axis=1)
    pose = ArmPose(positions, rotations, {"wrist": wrist, "elbow": elbow, "shoulder": shoulder}, grasp)
    return mirror(pose) if g.side == "L" else pose


def mirror(pose: ArmPose) -> ArmPose:
    """Mirror image of a pose in the global XZ plane (y -> -y): a left arm from a right arm, and back.

    Positions are reflected; rotations become ``M R M`` with ``M = diag(1, -1, 1)``, which keeps sensor frames
    right-handed (their X and Z axes are reflected, Y = Z x X).
    """
    def reflect(p: np.ndarray) -> np.ndarray:
        return p * np.array([1.0, -1.0, 1.0])

    return ArmPose(
        positions=reflect(pose.positions),
        rotations=_MIRROR @ pose.rotations @ _MIRROR,
        centres={k: reflect(v) for k, v in pose.centres.items()},
        grasp=None if pose.grasp is None else reflect(pose.grasp),
    )
