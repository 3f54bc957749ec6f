"""Joint centres from sensor motion by least squares (O'Brien et al. 1999; thesis Appendix A3).

Two segments joined by a joint: a parent sensor (pose ``R_p, p_p`` per frame) and a child sensor (``R_c, p_c``). A
joint centre is a point fixed in both: ``c`` in child coordinates and ``l`` in parent coordinates, so that for every
frame k (eq. A3.2-A3.3)

    R_rel,k c + d_k = l,   R_rel,k = R_p,k^T R_c,k,   d_k = R_p,k^T (p_c,k - p_p,k),

i.e. ``[R_rel,k  -I] (c; l) = -d_k``. Stacking all frames gives a (3N x 6) linear system solved in the least-squares
sense with the singular value decomposition (Press et al. 1987). If the child turns about a single axis (a hinge),
every point of that axis satisfies the equations: the matrix has a (near) zero singular value whose singular vector
is the axis direction (in child and parent coordinates). The solver then reports the axis and returns the point of
the axis with the smallest norm of ``(c; l)``, i.e. an arbitrary point of the axis, not the joint centre.

Joints of the arm model (parent, child): wrist (M2 forearm, M1 hand), elbow (M3 upper arm, M2 forearm) and shoulder
(M4 acromion, M3 upper arm), calibrated from the movements listed in :data:`CALIBRATION_FOR_JOINT`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .kinematics import rotation_zyx

__all__ = [
    "CENTRE_SENSORS",
    "CALIBRATION_FOR_JOINT",
    "JointCentreResult",
    "solve_joint_center",
    "centre_positions",
    "sensor_poses",
    "calibrate_joint_centres",
    "static_posture_errors",
    "table_a3_1",
]

CENTRE_SENSORS: dict[str, tuple[int, int]] = {"wrist": (1, 0), "elbow": (2, 1), "shoulder": (3, 2)}
"""Joint -> (parent, child) sensor index (0 = M1 ... 4 = M5)."""

CALIBRATION_FOR_JOINT: dict[str, tuple[str, ...]] = {
    "wrist": ("FEw", "ABADw"),
    "elbow": ("FEe", "SPe"),
    "shoulder": ("ABADs", "FEs", "ROTs"),
}
"""Calibration movements (thesis 3.2.3) that move each joint."""

_TABLE_COLUMNS = {"wrist": "Wrist center", "elbow": "Elbow center", "shoulder": "Shoulder center"}


@dataclass(frozen=True)
class JointCentreResult:
    """Solution of :func:`solve_joint_center`.

    Attributes
    ----------
    c : ndarray, shape (3,)
        Joint centre in child-sensor coordinates, cm.
    l : ndarray, shape (3,)
        Joint centre in parent-sensor coordinates, cm.
    residuals : ndarray, shape (N,)
        Per frame, distance between the centre computed from the child (``p_c + R_c c``) and from the parent
        (``p_p + R_p l``), eq. A3.4, cm.
    singular_values : ndarray, shape (6,)
        Singular values of the stacked system, descending.
    is_hinge : bool
        True when the smallest singular value is below ``hinge_ratio`` times the second smallest: the motion is
        (nearly) a rotation about one axis and only the axis, not a point on it, is determined.
    axis_child, axis_parent : ndarray, shape (3,) or None
        Unit direction of that axis in child and parent coordinates (None unless ``is_hinge``).
    """

    c: np.ndarray
    l: np.ndarray
    residuals: np.ndarray
    singular_values: np.ndarray
    is_hinge: bool
    axis_child: np.ndarray | None = None
    axis_parent: np.ndarray | None = None

    @property
    def condition_ratio(self) -> float:
        """Smallest over second smallest singular value (compared with ``hinge_ratio``)."""
        return float(self.singular_values[-1] / self.singular_values[-2])

    @property
    def rms_residual(self) -> float:
        """Root mean square of :attr:`residuals`, cm."""
        return float(np.sqrt(np.mean(self.residuals**2)))


def _check_poses(R: np.ndarray, p: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.ndim != 3 or R.shape[1:] != (3, 3):
        raise ValueError(f"R_{name} must have shape (N, 3, 3), got {R.shape}")
    if p.shape != (R.shape[0], 3):
        raise ValueError(f"p_{name} must have shape ({R.shape[0]}, 3) to match R_{name}, got {p.shape}")
    return R, p


def solve_joint_center(
    R_parent: np.ndarray,
    p_parent: np.ndarray,
    R_child: np.ndarray,
    p_child: np.ndarray,
    *,
    hinge_ratio: float = 0.25,
    undetermined_ratio: float = 0.01,
) -> JointCentreResult:
    """Joint centre between two tracked segments by the least-squares SVD method of O'Brien et al. (1999).

    Parameters
    ----------
    R_parent, R_child : array_like, shape (N, 3, 3)
        Sensor axes (columns) in the global frame per frame, e.g. from :func:`stgmm_lib.stroke.kinematics.rotation_zyx`.
    p_parent, p_child : array_like, shape (N, 3)
        Sensor positions, cm. Frames with non-finite values are ignored.
    hinge_ratio : float
        The motion counts as a (near) hinge when the smallest singular value is below ``hinge_ratio`` times the second
        smallest: one direction of ``(c; l)`` is then much less determined than all others. Its component is dropped
        from the solution (truncated SVD), which leaves the point of the axis nearest to the sensor origins.
    undetermined_ratio : float
        A direction of ``(c; l)`` is undetermined when its singular value is below ``undetermined_ratio`` times the
        largest. One such direction is the axis of a hinge; two or more mean that the child hardly turns relative
        to the parent (a static posture, or a movement that does not move the joint), and the data cannot locate
        the centre at all.

    Returns
    -------
    JointCentreResult

    Raises
    ------
    ValueError
        For inconsistent shapes, fewer than 3 frames with finite poses, or more than one undetermined direction
        (the message gives the singular values and names the calibration movements to record instead).
    """
    R_p, p_p = _check_poses(R_parent, p_parent, "parent")
    R_c, p_c = _check_poses(R_child, p_child, "child")
    if R_p.shape[0] != R_c.shape[0]:
        raise ValueError(f"parent and child must have the same number of frames, got {R_p.shape[0]} and {R_c.shape[0]}")
    if not 0 < hinge_ratio < 1 or not 0 < undetermined_ratio < 1:
        raise ValueError(f"hinge_ratio and undetermined_ratio must lie in (0, 1), got {hinge_ratio} and "
                         f"{undetermined_ratio}")
    ok = (np.all(np.isfinite(R_p), axis=(1, 2)) & np.all(np.isfinite(R_c), axis=(1, 2))
          & np.all(np.isfinite(p_p), axis=1) & np.all(np.isfinite(p_c), axis=1))
    if ok.sum() < 3:
        raise ValueError(f"need at least 3 frames with finite poses, got {int(ok.sum())}")
    R_p, p_p, R_c, p_c = R_p[ok], p_p[ok], R_c[ok], p_c[ok]
    n = R_p.shape[0]
    R_rel = np.einsum("nji,njk->nik", R_p, R_c)
    d = np.einsum("nji,nj->ni", R_p, p_c - p_p)
    A = np.concatenate([R_rel, np.broadcast_to(-np.eye(3), (n, 3, 3))], axis=2).reshape(3 * n, 6)
    b = -d.reshape(3 * n)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    undetermined = int(np.sum(s < undetermined_ratio * s[0]))
    if undetermined > 1:
        raise ValueError(
            f"the child sensor hardly turns relative to the parent ({undetermined} of the 6 directions of (c; l) "
            f"are undetermined: singular values / largest = {', '.join(f'{v:.2g}' for v in s / s[0])}, below "
            f"{undetermined_ratio:g}); a static posture cannot locate a joint centre: use the calibration movements "
            "that turn the joint (FEw and ABADw for the wrist, FEe and SPe for the elbow, ABADs, FEs and ROTs for "
            "the shoulder, thesis 3.2.3)")
    is_hinge = bool(s[-1] < hinge_ratio * s[-2])
    keep = np.arange(6) < (5 if is_hinge else 6)
    x = Vt[keep].T @ ((U[:, keep].T @ b) / s[keep])
    c, l = x[:3], x[3:]
    axis_child = axis_parent = None
    if is_hinge:
        v = Vt[-1]
        axis_child = v[:3] / np.linalg.norm(v[:3])
        axis_parent = v[3:] / np.linalg.norm(v[3:])
    residuals = np.linalg.norm(np.einsum("nij,j->ni", R_rel, c) + d - l, axis=1)
    return JointCentreResult(c, l, residuals, s, is_hinge, axis_child, axis_parent)


def centre_positions(
    result: JointCentreResult, R_parent: np.ndarray, p_parent: np.ndarray, R_child: np.ndarray, p_child: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Joint centre in the global frame computed from the child (``p_c + R_c c``) and from the parent
    (``p_p + R_p l``), each shape (N, 3), cm."""
    R_p, p_p = _check_poses(R_parent, p_parent, "parent")
    R_c, p_c = _check_poses(R_child, p_child, "child")
    return p_c + np.einsum("nij,j->ni", R_c, result.c), p_p + np.einsum("nij,j->ni", R_p, result.l)


def sensor_poses(recording, sensor: int) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrices (N, 3, 3) and positions (N, 3) of one sensor (0 = M1 ... 4 = M5) of a recording;
    dropped samples are NaN."""
    if not 0 <= sensor < 5:
        raise ValueError(f"sensor index must lie in 0..4 (M1..M5), got {sensor}")
    o = np.asarray(recording.orientations, dtype=float)[:, sensor]
    p = np.asarray(recording.positions, dtype=float)[:, sensor].copy()
    dropped = np.asarray(recording.dropped, dtype=bool)
    R = np.full((len(p), 3, 3), np.nan)
    R[~dropped] = rotation_zyx(o[~dropped, 0], o[~dropped, 1], o[~dropped, 2])
    p[dropped] = np.nan
    return R, p


def _load(path: Path):
    from .recordings import load_recording

    return load_recording(path)


def calibrate_joint_centres(
    calibration_dir: str | os.PathLike, *, hinge_ratio: float = 0.25
) -> dict[str, JointCentreResult]:
    """Solve the wrist, elbow and shoulder centres of one subject from its calibration movements.

    Parameters
    ----------
    calibration_dir : path-like
        ``calibration/<subject_id>/`` holding ``<movement>.csv`` (or ``.xlsx``) for the movements of
        :data:`CALIBRATION_FOR_JOINT`.
    hinge_ratio : float
        See :func:`solve_joint_center`.

    Returns
    -------
    dict of str -> JointCentreResult
    """
    folder = Path(calibration_dir)
    results = {}
    for joint, movements in CALIBRATION_FOR_JOINT.items():
        parent, child = CENTRE_SENSORS[joint]
        poses = []
        for movement in movements:
            files = [folder / f"{movement}{ext}" for ext in (".csv", ".xlsx") if (folder / f"{movement}{ext}").is_file()]
            if not files:
                raise ValueError(f"{folder}: calibration movement {movement!r} missing (needed for the {joint} centre)")
            rec = _load(files[0])
            poses.append((*sensor_poses(rec, parent), *sensor_poses(rec, child)))
        stacked = [np.concatenate([p[i] for p in poses]) for i in range(4)]
        try:
            results[joint] = solve_joint_center(*stacked, hinge_ratio=hinge_ratio)
        except ValueError as err:
            raise ValueError(f"{folder}: {joint} centre from {', '.join(movements)}: {err}") from None
    return results


def static_posture_errors(
    results: dict[str, JointCentreResult],
    calibration_dir: str | os.PathLike,
    *,
    truth: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Per static posture and joint, the disagreement of the centre computed from ``c`` and from ``l`` (eq. A3.4),
    each averaged over the posture's frames first (the thesis averaged each 5 s posture recording).

    Parameters
    ----------
    results : dict of str -> JointCentreResult
        From :func:`calibrate_joint_centres`.
    calibration_dir : path-like
        Folder with ``static_NN.csv`` (or ``.xlsx``) recordings.
    truth : DataFrame, optional
        True centres with columns ``posture, joint, x, y, z`` (global, cm); adds the error of the mean of both
        estimates against them (``truth_dx ... truth_total``).

    Returns
    -------
    pandas.DataFrame
        Columns ``posture, joint, dx, dy, dz, total`` (absolute coordinate differences and distance of the
        posture-mean centres, cm) and the ``truth_*`` columns if requested.
    """
    folder = Path(calibration_dir)
    files = sorted(p for p in folder.iterdir() if p.stem.startswith("static_") and p.suffix in (".csv", ".xlsx"))
    if not files:
        raise ValueError(f"{folder}: no static posture recordings static_NN.csv")
    rows = []
    for path in files:
        rec = _load(path)
        for joint, result in results.items():
            parent, child = CENTRE_SENSORS[joint]
            from_c, from_l = centre_positions(result, *sensor_poses(rec, parent), *sensor_poses(rec, child))
            from_c, from_l = np.nanmean(from_c, axis=0), np.nanmean(from_l, axis=0)
            diff = from_c - from_l
            row = {"posture": path.stem, "joint": joint}
            row.update(dict(zip(("dx", "dy", "dz"), np.abs(diff), strict=True)))
            row["total"] = float(np.linalg.norm(diff))
            if truth is not None:
                true = truth[(truth["posture"] == path.stem) & (truth["joint"] == joint)]
                if len(true) != 1:
                    raise ValueError(f"truth table has no single row for posture {path.stem!r}, joint {joint!r}")
                err = 0.5 * (from_c + from_l) - true[["x", "y", "z"]].to_numpy(dtype=float)[0]
                row.update(dict(zip(("truth_dx", "truth_dy", "truth_dz"), np.abs(err), strict=True)))
                row["truth_total"] = float(np.linalg.norm(err))
            rows.append(row)
    return pd.DataFrame(rows)


def table_a3_1(errors: pd.DataFrame, *, prefix: str = "") -> pd.DataFrame:
    """Table A3.1 layout: mean X, Y, Z and total error (cm) per joint centre over the static postures.

    Parameters
    ----------
    errors : DataFrame
        Output of :func:`static_posture_errors` (possibly for several subjects).
    prefix : str
        ``""`` for the c-versus-l disagreement of the thesis, ``"truth_"`` for the error against the true centres.

    Returns
    -------
    pandas.DataFrame
        Index ``X error [cm], Y error [cm], Z error [cm], Total error [cm]``; columns ``Wrist center, Elbow center,
        Shoulder center``.
    """
    cols = {f"{prefix}dx": "X error [cm]", f"{prefix}dy": "Y error [cm]", f"{prefix}dz": "Z error [cm]",
            f"{prefix}total": "Total error [cm]"}
    missing = set(cols) - set(errors.columns)
    if missing:
        raise ValueError(f"errors table lacks the column(s) {', '.join(sorted(missing))}")
    means = errors.groupby("joint")[list(cols)].mean().rename(columns=cols).T
    table = means[[j for j in _TABLE_COLUMNS if j in means.columns]].rename(columns=_TABLE_COLUMNS)
    table.index.name = "Measure averages"
    table.columns.name = None
    return table
