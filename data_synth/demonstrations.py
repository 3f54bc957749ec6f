"""Synthetic phantom demonstrations of the reach-to-grasp task of thesis chapter 4 (Appendix B2).

In the thesis the demonstrations came from an experiment on a Motoman robot, where a subject moved the
gripper with two phantom devices while the Cartesian gripper position was recorded at 240 Hz; 50
demonstrations of one subject were transformed to the RV-2F frame (eq. B2.1), converted to joint angles by
inverse kinematics, 20 turned out executable on the RV-2F, and 6 were chosen at random as the learning set.

This generator stands in for those recordings. Each demonstration is a reach from a start point in front
of the robot to the grasp point A1 (Table B3.1), recorded in the Motoman frame (Motoman units; 1 unit =
20 mm of the RV-2F frame by eq. B2.1) with human-like variability:

* start point scattered over the operator's work area (x ~ N(200, 70) mm, y ~ N(-30, 60) mm,
  z ~ N(170, 35) mm in the RV-2F frame), so that some starts lie too close to the RV-2F base for its
  J3 range (0...160 deg) -- the "different physical constraints" of the two robots;
* duration ~ U(1.3, 2.1) s and a minimum-jerk speed profile (Flash and Hogan 1985);
* a curved path: vertical lift ~ N(45, 30) mm and sideways bow ~ N(0, 25) mm at mid-reach;
* an overshoot of the grasp point along the reach (|N(0, 40)| mm at 80 % of the reach) corrected before the
  grasp, which for long overshoots leaves the RV-2F's reach;
* physiological tremor (low-pass filtered noise, 0.4 mm) and gripper-orientation wobble (0.05 deg),
  both fading out at the start and at the grasp;
* grasp precision: the end point scatters about A1 with 0.8 mm per axis.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from stgmm_lib.robot.demonstrations import (
    MOTOMAN_TO_RV2F_MM,
    Demonstration,
    motoman_to_rv2f,
    prepare_demonstrations,
)
from stgmm_lib.robot.goals import LEARNING_GOALS
from stgmm_lib.robot.trajectory import minimum_jerk

__all__ = ["SAMPLE_RATE_HZ", "generate_phantom_demonstrations", "write_synthetic_demonstrations"]

SAMPLE_RATE_HZ = 240.0
"""Phantom recording rate (Appendix B2)."""


def _smooth_noise(rng: np.random.Generator, n: int, sd: float, cutoff_hz: float, dims: int) -> np.ndarray:
    """Low-pass filtered white noise, shape (n, dims), scaled to standard deviation ``sd`` per column."""
    sos = butter(2, cutoff_hz, fs=SAMPLE_RATE_HZ, output="sos")
    noise = sosfiltfilt(sos, rng.standard_normal((n + 200, dims)), axis=0)[100:-100]
    return noise / noise.std(axis=0) * sd


def _one_demonstration(rng: np.random.Generator, demo_id: str, goal_mm: np.ndarray) -> Demonstration:
    start = np.array([rng.normal(200.0, 70.0), rng.normal(-30.0, 60.0), rng.normal(170.0, 35.0)])
    end = goal_mm + rng.normal(0.0, 0.8, 3)
    duration = rng.uniform(1.3, 2.1)
    n = int(round(duration * SAMPLE_RATE_HZ)) + 1
    tau = np.linspace(0.0, 1.0, n)
    m = minimum_jerk(tau)
    reach = end - start
    direction = reach / np.linalg.norm(reach)
    sideways = np.cross([0.0, 0.0, 1.0], direction)
    sideways /= np.linalg.norm(sideways)
    bow = 4.0 * m * (1.0 - m)
    overshoot = np.exp(-0.5 * ((tau - 0.8) / 0.08) ** 2) * (1.0 - tau) ** 0.5 * tau**3
    overshoot /= overshoot.max()
    fade = np.sin(np.pi * tau)[:, None] ** 2
    position = (
        start
        + np.outer(m, reach)
        + np.outer(bow * rng.normal(45.0, 30.0), [0.0, 0.0, 1.0])
        + np.outer(bow * rng.normal(0.0, 25.0), sideways)
        + np.outer(overshoot * abs(rng.normal(0.0, 40.0)), direction)
        + _smooth_noise(rng, n, 0.4, 8.0, 3) * fade
    )
    rotvec_deg = _smooth_noise(rng, n, 0.05, 3.0, 3) * fade
    t = np.arange(n) / SAMPLE_RATE_HZ
    motoman = position / MOTOMAN_TO_RV2F_MM
    return Demonstration(demo_id, t, None, None, rotvec_deg, motoman)


def generate_phantom_demonstrations(n: int = 50, *, seed: int = 0, goal: str = "A1") -> list[Demonstration]:
    """Synthetic phantom demonstrations in the Motoman frame.

    Parameters
    ----------
    n : int
        Number of demonstrations (thesis: 50 tested).
    seed : int
        Seed of ``numpy.random.default_rng``.
    goal : str
        Grasp point, a key of :data:`stgmm_lib.robot.goals.LEARNING_GOALS`.

    Returns
    -------
    list of Demonstration
        ``demo_000 ...`` with ``time_s`` (240 Hz), ``position_motoman`` (Motoman units) and ``rotvec_deg``
        (gripper orientation relative to tool-down, degrees); no joint angles yet.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    if goal not in LEARNING_GOALS:
        raise ValueError(f"unknown goal {goal!r}; choose one of {sorted(LEARNING_GOALS)}")
    rng = np.random.default_rng(seed)
    return [_one_demonstration(rng, f"demo_{i:03d}", LEARNING_GOALS[goal]) for i in range(n)]


def write_synthetic_demonstrations(
    directory: str | Path, *, n: int = 50, n_learning: int = 6, seed: int = 0
) -> pd.DataFrame:
    """Generate, convert (eq. B2.1, IK), screen and write synthetic demonstrations.

    Parameters
    ----------
    directory : path-like
        Output folder (created): one CSV per demonstration plus ``selection.csv``
        (format: ``environment_docs/demonstrations_format.md``).
    n : int
        Number of phantom demonstrations generated.
    n_learning : int
        Size of the learning set drawn from the accepted demonstrations.
    seed : int
        Seed of the generator and of the learning-set draw.

    Returns
    -------
    pandas.DataFrame
        The selection table (see :func:`stgmm_lib.robot.demonstrations.prepare_demonstrations`).
    """
    demos = [replace(d, position_mm=motoman_to_rv2f(d.position_motoman)) for d in generate_phantom_demonstrations(n, seed=seed)]
    return prepare_demonstrations(demos, directory, n_learning=n_learning, seed=seed)
