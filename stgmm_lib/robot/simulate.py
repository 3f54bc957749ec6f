"""Executing joint trajectories on the RV-2F-1D in PyBullet, and rendering the model headless.

PyBullet runs in DIRECT mode (no GUI, works on servers); the robot is the URDF generated from Table B2.1
(:mod:`stgmm_lib.robot.urdf`), fixed to the world at the base frame, under gravity. Each joint follows its
commanded angle under PyBullet's position control (``POSITION_CONTROL`` with the URDF effort limits); the
executed joint angles and the flange (tool) path are read back every simulation step.

PyBullet is the ``robot`` extra (``pip install 'stgmm-kit[robot]'``; wheels for Python 3.11, a source build
elsewhere). It is imported on first use, so the rest of :mod:`stgmm_lib.robot` (kinematics, inverse kinematics,
URDF, demonstrations) works without it; without it the functions here raise :class:`PyBulletMissing`.
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator, Mapping

import numpy as np

from stgmm_lib.robot.rv2f import RV2F
from stgmm_lib.robot.urdf import JOINT_EFFORT_NM

__all__ = ["ExecutionResult", "execute_trajectory", "render_image", "link_frame_positions", "pybullet_robot",
           "PyBulletMissing"]

_FLANGE_LINK = 6


class PyBulletMissing(ModuleNotFoundError):
    """PyBullet, needed to execute or render the robot, is not installed (the ``robot`` extra)."""


def _import_pybullet():
    """Import pybullet without the "pybullet build time" line its C code prints on import.

    Raises
    ------
    PyBulletMissing
        If pybullet is not installed, saying how to install it.

    The line is written by C code below Python's ``sys.stdout``/``sys.stderr``, so it is silenced at the
    file-descriptor level: descriptors 1 and 2 point to the null device while the module loads, and C's buffers are
    flushed before they are restored. Without real descriptors (some embedded interpreters) it is imported as is.
    """
    if importlib.util.find_spec("pybullet") is None:
        raise PyBulletMissing(
            "executing or rendering the RV-2F needs PyBullet: pip install 'stgmm-kit[robot]' (PyBullet has wheels "
            "for Python 3.11; on other versions pip builds it from source, which needs a C++ compiler)",
            name="pybullet")
    try:
        fds = [stream.fileno() for stream in (sys.__stdout__, sys.__stderr__)]
    except (AttributeError, OSError, ValueError):
        import pybullet

        return pybullet
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            import pybullet

            try:
                ctypes.CDLL(None).fflush(None)
            except (OSError, AttributeError, TypeError):  # no C library handle (Windows)
                pass
    finally:
        for fd, copy in zip(fds, saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
    return pybullet


class _LazyPyBullet:
    """The pybullet module, imported on the first attribute access."""

    _module = None

    def __getattr__(self, name: str):
        if _LazyPyBullet._module is None:
            _LazyPyBullet._module = _import_pybullet()
        return getattr(_LazyPyBullet._module, name)


pybullet = _LazyPyBullet()


@dataclass(frozen=True)
class ExecutionResult:
    """A joint trajectory executed in PyBullet.

    Attributes
    ----------
    time_s : numpy.ndarray, shape (M,)
        Simulation time of each recorded step, s (commanded part followed by the settling hold).
    q_commanded : numpy.ndarray, shape (M, 6)
        Commanded joint angles, radians (the last posture is held while settling).
    q_executed : numpy.ndarray, shape (M, 6)
        Joint angles PyBullet reached, radians.
    tool_path_mm : numpy.ndarray, shape (M, 3)
        Executed flange position in the base frame, mm.
    commanded_tool_path_mm : numpy.ndarray, shape (M, 3)
        Flange position of the commanded angles (numpy forward kinematics), mm.
    tracking_error_mm : numpy.ndarray, shape (M,)
        ``|tool_path_mm - commanded_tool_path_mm|``, mm.
    end_tracking_error_mm : float
        Tracking error at the end of the reach (after settling), mm.
    end_position_mm : numpy.ndarray, shape (3,)
        Executed flange position at the end, mm.
    goal_error_mm : float
        Distance of the end position from ``goal_mm`` (NaN if no goal was given), mm.
    """

    time_s: np.ndarray
    q_commanded: np.ndarray
    q_executed: np.ndarray
    tool_path_mm: np.ndarray
    commanded_tool_path_mm: np.ndarray
    tracking_error_mm: np.ndarray
    end_tracking_error_mm: float
    end_position_mm: np.ndarray
    goal_error_mm: float


@contextmanager
def pybullet_robot(*, gravity: bool = True) -> Iterator[tuple[int, int]]:
    """Connect a DIRECT-mode PyBullet client with the RV-2F loaded; yields ``(client, body)`` and disconnects."""
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(RV2F().urdf_path()), useFixedBase=True, physicsClientId=client,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        pybullet.setGravity(0.0, 0.0, -9.81 if gravity else 0.0, physicsClientId=client)
        yield client, body
    finally:
        pybullet.disconnect(client)


def _set_posture(client: int, body: int, q: np.ndarray) -> None:
    for j in range(6):
        pybullet.resetJointState(body, j, float(q[j]), physicsClientId=client)


def _flange_position(client: int, body: int) -> np.ndarray:
    state = pybullet.getLinkState(body, _FLANGE_LINK, computeForwardKinematics=1, physicsClientId=client)
    return np.array(state[4]) * 1000.0


def link_frame_positions(q: np.ndarray) -> np.ndarray:
    """Origins of the URDF link frames as PyBullet computes them.

    Parameters
    ----------
    q : array_like, shape (N, 6)
        Joint angles, radians.

    Returns
    -------
    numpy.ndarray, shape (N, 7, 3)
        Positions, mm, of links ``link1 ... link6`` (= DH frames 0 ... 5) and ``flange`` (DH frame 6).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((q.shape[0], 7, 3))
    with pybullet_robot(gravity=False) as (client, body):
        for n, posture in enumerate(q):
            _set_posture(client, body, posture)
            for link in range(7):
                state = pybullet.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=client)
                out[n, link] = np.array(state[4]) * 1000.0
    return out


def execute_trajectory(
    q_traj: np.ndarray,
    dt: float,
    *,
    goal_mm: np.ndarray | None = None,
    settle_s: float = 0.5,
    sim_dt: float = 1.0 / 240.0,
    position_gain: float = 0.3,
    velocity_gain: float = 1.0,
) -> ExecutionResult:
    """Execute a joint trajectory under PyBullet position control.

    The robot starts at rest at the first posture; the trajectory is linearly interpolated to the
    simulation step, then the last posture is held for ``settle_s``.

    Parameters
    ----------
    q_traj : array_like, shape (N, 6)
        Commanded joint angles, radians, sampled every ``dt`` seconds.
    dt : float
        Sampling interval of ``q_traj``, s.
    goal_mm : array_like, shape (3,), optional
        Goal position of the flange, mm, for ``goal_error_mm``.
    settle_s : float
        Hold time after the last sample, s.
    sim_dt : float
        PyBullet time step, s (PyBullet's default 1/240 s).
    position_gain, velocity_gain : float
        Gains of PyBullet's position motors.

    Returns
    -------
    ExecutionResult

    Raises
    ------
    ValueError
        If ``q_traj`` is not a finite (N, 6) array with N >= 1, or ``dt``/``sim_dt`` are not positive.
    """
    q_traj = np.asarray(q_traj, dtype=float)
    if q_traj.ndim != 2 or q_traj.shape[1] != 6 or q_traj.shape[0] < 1 or not np.all(np.isfinite(q_traj)):
        raise ValueError(f"q_traj must be a finite array of shape (N, 6), got shape {q_traj.shape}")
    if not (dt > 0 and sim_dt > 0 and settle_s >= 0):
        raise ValueError(f"dt and sim_dt must be positive and settle_s non-negative, got {dt}, {sim_dt}, {settle_s}")
    t_traj = np.arange(q_traj.shape[0]) * dt
    n_move = int(np.floor(t_traj[-1] / sim_dt + 1e-9)) + 1
    n_hold = int(round(settle_s / sim_dt))
    t_sim = np.arange(n_move + n_hold) * sim_dt
    q_cmd = np.stack([np.interp(np.minimum(t_sim, t_traj[-1]), t_traj, q_traj[:, j]) for j in range(6)], axis=1)
    q_exec = np.empty_like(q_cmd)
    tool = np.empty((q_cmd.shape[0], 3))
    with pybullet_robot() as (client, body):
        pybullet.setTimeStep(sim_dt, physicsClientId=client)
        _set_posture(client, body, q_cmd[0])
        joints = list(range(6))
        for k, target in enumerate(q_cmd):
            pybullet.setJointMotorControlArray(
                body, joints, pybullet.POSITION_CONTROL, targetPositions=target.tolist(),
                forces=list(JOINT_EFFORT_NM), positionGains=[position_gain] * 6, velocityGains=[velocity_gain] * 6,
                physicsClientId=client,
            )
            pybullet.stepSimulation(physicsClientId=client)
            q_exec[k] = [s[0] for s in pybullet.getJointStates(body, joints, physicsClientId=client)]
            tool[k] = _flange_position(client, body)
    commanded_tool = RV2F().fk(q_cmd)[:, :3, 3]
    err = np.linalg.norm(tool - commanded_tool, axis=1)
    goal_error = float("nan") if goal_mm is None else float(np.linalg.norm(tool[-1] - np.asarray(goal_mm, dtype=float)))
    return ExecutionResult(t_sim, q_cmd, q_exec, tool, commanded_tool, err, float(err[-1]), tool[-1].copy(), goal_error)


def render_image(
    q: np.ndarray,
    *,
    width: int = 640,
    height: int = 480,
    markers_mm: Mapping[str, np.ndarray] | None = None,
    camera_distance_m: float = 1.5,
    yaw_deg: float = 50.0,
    pitch_deg: float = -20.0,
    target_m: tuple[float, float, float] = (0.25, 0.0, 0.3),
) -> np.ndarray:
    """Render the robot at a posture with PyBullet's CPU renderer (TinyRenderer, headless).

    Parameters
    ----------
    q : array_like, shape (6,)
        Joint angles, radians.
    width, height : int
        Image size, pixels.
    markers_mm : mapping of str to array_like (3,), optional
        Points to draw as small red spheres (e.g. the learning goals), mm.
    camera_distance_m, yaw_deg, pitch_deg, target_m
        Orbit camera around ``target_m`` (metres, base frame).

    Returns
    -------
    numpy.ndarray, shape (height, width, 3), uint8
        RGB image.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        raise ValueError(f"q must have shape (6,), got {q.shape}")
    with pybullet_robot(gravity=False) as (client, body):
        _set_posture(client, body, q)
        floor = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.6, 0.5, 0.005],
                                           rgbaColor=[0.75, 0.7, 0.6, 1], physicsClientId=client)
        pybullet.createMultiBody(0, baseVisualShapeIndex=floor, basePosition=[0.25, 0, -0.005], physicsClientId=client)
        for position in (markers_mm or {}).values():
            sphere = pybullet.createVisualShape(pybullet.GEOM_SPHERE, radius=0.012, rgbaColor=[0.85, 0.1, 0.1, 1],
                                                physicsClientId=client)
            pybullet.createMultiBody(0, baseVisualShapeIndex=sphere,
                                     basePosition=(np.asarray(position, dtype=float) / 1000.0).tolist(),
                                     physicsClientId=client)
        view = pybullet.computeViewMatrixFromYawPitchRoll(list(target_m), camera_distance_m, yaw_deg, pitch_deg, 0.0, 2,
                                                          physicsClientId=client)
        proj = pybullet.computeProjectionMatrixFOV(45.0, width / height, 0.05, 10.0, physicsClientId=client)
        _, _, rgba, _, _ = pybullet.getCameraImage(width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER,
                                                   physicsClientId=client)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
