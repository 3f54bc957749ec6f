"""Sensor orientations to joint angles (thesis 3.4.1, eq. 3.1-3.2, Appendix A4 Table A4.1).

Each G4 sensor reports its position (cm) and its orientation as azimuth a, elevation e and roll r (deg). Eq. 3.2
builds the sensor's rotation ``R = Rz(a) Ry(e) Rx(r)`` (Tait-Bryan z-y-x); its columns are the sensor axes X, Y, Z in
the global (G4 source) frame.

Sensor placement (thesis 3.2.2): M1 index MCP (hand), M2 dorsal forearm, M3 lateral upper arm, M4 acromion,
M5 mid-sternum. The angle definitions below assume (as Table A4.1 does) that the sensor axes are the segment axes:

* M5 (trunk): X anterior, Y to the right, Z down;
* M3 (upper arm): X along the humerus pointing proximally (elbow -> shoulder), Z out of the lateral skin surface;
* M2 (forearm): X along the forearm pointing distally (elbow -> wrist), Z out of the dorsal surface;
* M1 (hand): X along the hand pointing distally, Z dorsal.

These frames are written out with figures in ``environment_docs/arm_model_and_angles.md``. A left arm is mirrored
into a right arm (y -> -y) before the angles are computed, so every angle has the same anatomical sign on both sides.

Angles (all in degrees) and their deviation from the ISB recommendations (Wu et al. 2005, J Biomech 38:981):

``shoulder_flexion`` (Table A4.1 "shoulder flexion-extension"; the chapter-3 SE)
    Angle of the upper-arm axis X_M3 projected on the M5 XZ (sagittal) plane, measured against X_M5 and shifted by
    90 deg so that 0 = arm hanging (X_M3 orthogonal to X_M5), 90 = arm pointing forward; computed as
    ``atan2(d_x, d_z)`` with ``d = -X_M3`` in M5 axes, so extension behind the body is negative.
    ISB: humerus relative to thorax by the Y-X-Y Euler sequence (plane of elevation, elevation, axial rotation) with
    frames from bony landmarks (IJ, PX, C7, T8; epicondyles and the gleno-humeral centre). Here: a planar projection
    angle, not part of a rotation sequence; frames from the sternum and upper-arm sensors; it loses meaning when the
    arm approaches the shoulder's horizontal plane (d_z -> 0) and mixes with abduction for oblique arm directions.
``shoulder_abduction`` (Table A4.1 "shoulder abduction-adduction"; the chapter-3 SA)
    Angle of X_M3 projected on the M5 YZ (frontal) plane, measured against -Z_M5: ``atan2(d_lateral, d_z)``;
    0 = arm hanging, 90 = arm horizontal to the side, negative = adduction across the body.
    ISB: elevation within the Y-X-Y sequence above. Here: frontal-plane projection, ill-conditioned when the arm points
    forward horizontally (both frontal components small).
``elbow_extension`` (Table A4.1 "elbow flexion-extension"; the chapter-3 EE)
    Included angle between X_M3 and X_M2, 180 = full extension.
    ISB: forearm relative to humerus by the Z-X-Y sequence, flexion about the humeral Z axis with 0 = extension.
    Here: 180 minus the ISB flexion when the carrying angle is zero; carrying angle and sensor misalignment fold into it.
``wrist_flexion`` (Table A4.1 "wrist flexion-extension")
    Angle between Z_M2 and Z_M1 with the sign of the palmar tilt of the hand axis, ``atan2(-X_M1.Z_M2, Z_M1.Z_M2)``;
    positive = flexion (palmar).
    ISB: hand relative to the radius, Z-X-Y sequence, flexion about the radial Z axis first. Here: the second of an
    abduction-then-flexion sequence (Rz then Ry in M2 axes), so the rotation order differs from the ISB.
``wrist_abduction`` (Table A4.1 "wrist abduction-adduction")
    Rotation about Z_M2 (right-hand rule) of X_M1 against X_M2, 0 when parallel: ``atan2(X_M1.Y_M2, X_M1.X_M2)``;
    positive = radial deviation.
    ISB: second rotation (about the floating X axis) of the Z-X-Y sequence. Here: the first rotation, about the
    forearm sensor's dorsal normal.
``plane_angle`` (Table A4.1 "plane angle")
    Angle between the normal of the arm plane (``n = X_M2 x X_M3``, the plane through upper arm and forearm) and the
    horizontal plane of the trunk, ``asin(n . -Z_M5)``: 90 when the normal points up along the body axis. No ISB
    equivalent. Undefined (NaN) when the elbow is nearly straight (``elbow_extension`` above 180 minus
    ``plane_min_flexion_deg``), because the arm plane is then not defined.
``trunk_displacement_cm``
    Forward trunk displacement (thesis 3.5): displacement of M5 along its anterior axis X_M5, both taken as the mean
    over the rest period at the start of the recording. ISB: thorax angles relative to the pelvis or the room; here a
    linear displacement, as in the thesis.

Shoulder rotation and elbow pronation (the other two rows of Table A4.1) need the elbow joint centre, which the
thesis could not determine reliably (Appendix A3); like the thesis this module does not compute them.

The thesis's form of the shoulder angles (``shoulder_convention="thesis"``, :func:`thesis_shoulder_angle`)
    Table A4.1 measures both shoulder angles against a trunk axis that is orthogonal to the upper arm when it hangs
    ("fix to 0 when arm pointing down alongside body, X_M3 and X_M5 orthogonal"; "... X_M3 and -Z_M5 orthogonal"),
    and the published final angles (Table 1) are those raw angles, 90 deg with the arm hanging: SE = the angle of
    the humerus's sagittal projection from the trunk's forward axis (0 = arm forward horizontal), SA = the angle of
    its frontal projection from the trunk's lateral axis (0 = arm horizontal to the side, above 90 = across the
    body). Each is 90 deg minus the kit's angle above. ``environment_docs/arm_model_and_angles.md`` gives the
    evidence (the kit's form cannot produce the published values for any arm posture that reaches the targets).
    The map is affine, so the [-1, 1]-scaled trajectories (eq. 3.3), their ST-GMMs and every KLD are the same in both
    forms; only final angles differ.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["ANGLE_COLUMNS", "SHOULDER_CONVENTIONS", "rotation_zyx", "arm_side", "thesis_shoulder_angle", "joint_angles"]

ANGLE_COLUMNS: tuple[str, ...] = (
    "shoulder_flexion",
    "shoulder_abduction",
    "elbow_extension",
    "wrist_flexion",
    "wrist_abduction",
    "plane_angle",
    "trunk_displacement_cm",
)
"""Columns of :func:`joint_angles` after ``time_s``; angles in degrees, the displacement in cm."""

SHOULDER_CONVENTIONS: tuple[str, ...] = ("anatomical", "thesis")
"""Forms of ``shoulder_flexion`` and ``shoulder_abduction``: the kit's (0 = arm hanging) and the thesis's (90 = arm
hanging, see the module docstring)."""

_M1, _M2, _M3, _M4, _M5 = range(5)
_MIRROR = np.diag([1.0, -1.0, 1.0])


def rotation_zyx(
    azimuth: np.ndarray | float,
    elevation: np.ndarray | float,
    roll: np.ndarray | float,
    degrees: bool = True,
) -> np.ndarray:
    """Rotation matrix of eq. 3.2, ``R = Rz(azimuth) Ry(elevation) Rx(roll)`` (G4 Polhemus convention).

    Parameters
    ----------
    azimuth, elevation, roll : array_like
        Euler angles, broadcast against each other, shape (...,).
    degrees : bool
        Angles in degrees (default) or radians.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Columns are the sensor axes X, Y, Z in the global frame (maps sensor to global coordinates).
    """
    a, e, r = np.broadcast_arrays(
        np.asarray(azimuth, dtype=float), np.asarray(elevation, dtype=float), np.asarray(roll, dtype=float)
    )
    angles = np.stack([a, e, r], axis=-1)
    if not np.all(np.isfinite(angles)):
        raise ValueError("azimuth, elevation and roll must be finite")
    if degrees:
        angles = np.radians(angles)
    (ca, ce, cr), (sa, se, sr) = np.moveaxis(np.cos(angles), -1, 0), np.moveaxis(np.sin(angles), -1, 0)
    R = np.empty(a.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = ca * ce, ca * se * sr - sa * cr, ca * se * cr + sa * sr
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sa * ce, sa * se * sr + ca * cr, sa * se * cr - ca * sr
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -se, ce * sr, ce * cr
    return R


def _valid_samples(recording) -> np.ndarray:
    dropped = np.asarray(recording.dropped, dtype=bool)
    positions = np.asarray(recording.positions, dtype=float)
    orientations = np.asarray(recording.orientations, dtype=float)
    n = np.asarray(recording.time).shape[0]
    where = f" ({recording.path})" if getattr(recording, "path", None) is not None else ""
    if positions.shape != (n, 5, 3) or orientations.shape != (n, 5, 3) or dropped.shape != (n,):
        raise ValueError(
            f"recording{where}: expected positions and orientations of shape ({n}, 5, 3) and dropped of shape ({n},), "
            f"got {positions.shape}, {orientations.shape} and {dropped.shape}"
        )
    valid = ~dropped & np.all(np.isfinite(positions), axis=(1, 2)) & np.all(np.isfinite(orientations), axis=(1, 2))
    if not valid.any():
        raise ValueError(f"recording{where}: no valid samples")
    return valid


def arm_side(recording) -> str:
    """The recorded arm, ``"R"`` or ``"L"``, from the position of the acromion sensor M4 in the sternum frame M5.

    The acromion lies lateral of the sternum: on the +Y side of M5 (to the right) for a right arm.
    """
    valid = _valid_samples(recording)
    p = np.asarray(recording.positions, dtype=float)[valid]
    o = np.asarray(recording.orientations, dtype=float)[valid]
    R5 = rotation_zyx(o[:, _M5, 0], o[:, _M5, 1], o[:, _M5, 2])
    lateral = np.einsum("nji,nj->ni", R5, p[:, _M4] - p[:, _M5])[:, 1]
    return "R" if np.median(lateral) > 0 else "L"


def thesis_shoulder_angle(angle_deg: np.ndarray | float) -> np.ndarray:
    """The thesis's form of a shoulder angle (Table 1 SE and SA) from the kit's ``shoulder_flexion`` or
    ``shoulder_abduction``: ``90 - angle``, wrapped into (-180, 180] deg.

    For flexion this is the angle of the humerus's sagittal projection from the trunk's forward axis (90 hanging,
    0 forward horizontal, above 90 behind the body); for abduction the angle of its frontal projection from the
    trunk's lateral axis (90 hanging, 0 horizontal to the side, above 90 across the body).

    Parameters
    ----------
    angle_deg : array_like
        Kit angles, deg.

    Returns
    -------
    ndarray
        Thesis angles, deg, same shape.
    """
    return 180.0 - np.mod(90.0 + np.asarray(angle_deg, dtype=float), 360.0)


def joint_angles(
    recording,
    *,
    side: str | None = None,
    rest_duration_s: float = 0.25,
    plane_min_flexion_deg: float = 10.0,
    shoulder_convention: str = "anatomical",
) -> pd.DataFrame:
    """Joint angles of Table A4.1 and the forward trunk displacement for every sample of a recording.

    Parameters
    ----------
    recording : Recording
        Any object with ``time`` (N,) s, ``positions`` (N, 5, 3) cm, ``orientations`` (N, 5, 3) deg (azimuth,
        elevation, roll of M1 ... M5), ``dropped`` (N,) bool and ``path`` (for messages), e.g. the result of
        :func:`stgmm_lib.stroke.recordings.load_recording`. Positions and orientations are used as given (filter them
        beforehand if wanted).
    side : {"R", "L"}, optional
        The recorded arm; default: detected with :func:`arm_side`.
    rest_duration_s : float
        Length of the rest period at the start of the recording that defines the trunk's rest position, s.
    plane_min_flexion_deg : float
        Minimum elbow flexion (180 - ``elbow_extension``) for which the arm plane, hence ``plane_angle``, is defined.
    shoulder_convention : {"anatomical", "thesis"}
        Form of ``shoulder_flexion`` and ``shoulder_abduction`` (:data:`SHOULDER_CONVENTIONS`): the kit's, 0 with the
        arm hanging, or the thesis's, 90 with the arm hanging (:func:`thesis_shoulder_angle`).

    Returns
    -------
    pandas.DataFrame
        N rows; columns ``time_s`` and :data:`ANGLE_COLUMNS` (see the module docstring for the definitions). Dropped
        samples give NaN rows (time kept).
    """
    if side is None:
        side = arm_side(recording)
    if side not in ("R", "L"):
        raise ValueError(f"side must be 'R', 'L' or None, got {side!r}")
    if not rest_duration_s > 0:
        raise ValueError(f"rest_duration_s must be positive, got {rest_duration_s}")
    if not 0 < plane_min_flexion_deg < 90:
        raise ValueError(f"plane_min_flexion_deg must lie in (0, 90), got {plane_min_flexion_deg}")
    if shoulder_convention not in SHOULDER_CONVENTIONS:
        raise ValueError(f"shoulder_convention must be one of {SHOULDER_CONVENTIONS}, got {shoulder_convention!r}")
    valid = _valid_samples(recording)
    time = np.asarray(recording.time, dtype=float)
    p = np.asarray(recording.positions, dtype=float)[valid]
    o = np.asarray(recording.orientations, dtype=float)[valid]
    R = rotation_zyx(o[..., 0], o[..., 1], o[..., 2])  # (n, 5, 3, 3)
    if side == "L":
        p = p * np.array([1.0, -1.0, 1.0])
        R = _MIRROR @ R @ _MIRROR
    R5 = R[:, _M5]
    x2, x3 = R[:, _M2, :, 0], R[:, _M3, :, 0]

    d = -np.einsum("nji,nj->ni", R5, x3)  # distal humerus direction in trunk axes
    flexion = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    abduction = np.degrees(np.arctan2(d[:, 1], d[:, 2]))
    if shoulder_convention == "thesis":
        flexion, abduction = thesis_shoulder_angle(flexion), thesis_shoulder_angle(abduction)
    elbow = np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", x3, x2), -1.0, 1.0)))

    hand_in_forearm = np.einsum("nji,njk->nik", R[:, _M2], R[:, _M1])
    x1f, z1f = hand_in_forearm[:, :, 0], hand_in_forearm[:, :, 2]
    wrist_flexion = np.degrees(np.arctan2(-x1f[:, 2], z1f[:, 2]))
    wrist_abduction = np.degrees(np.arctan2(x1f[:, 1], x1f[:, 0]))

    normal = np.cross(x2, x3)
    norm = np.linalg.norm(normal, axis=1)
    up = -R5[:, :, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        plane = np.degrees(np.arcsin(np.clip(np.einsum("ni,ni->n", normal, up) / norm, -1.0, 1.0)))
    plane[norm < np.sin(np.radians(plane_min_flexion_deg))] = np.nan

    t_valid = time[valid]
    rest = t_valid <= t_valid[0] + rest_duration_s
    rest_position = p[rest, _M5].mean(axis=0)
    rest_forward = R5[rest, :, 0].mean(axis=0)
    rest_forward /= np.linalg.norm(rest_forward)
    trunk = (p[:, _M5] - rest_position) @ rest_forward

    out = np.full((time.shape[0], len(ANGLE_COLUMNS)), np.nan)
    out[valid] = np.column_stack([flexion, abduction, elbow, wrist_flexion, wrist_abduction, plane, trunk])
    frame = pd.DataFrame(out, columns=list(ANGLE_COLUMNS))
    frame.insert(0, "time_s", time)
    return frame
