"""Trajectory tables as a lab with another tracker would write them by hand: joint angles of segmented reaches."""

from __future__ import annotations

import numpy as np
import pandas as pd

SUBJECTS = pd.DataFrame({
    "subject_id": ["P01", "P02", "P03", "H01", "H02", "H03"],
    "group": ["stroke", "stroke", "stroke", "control", "control", "control"],
    "mas_biceps": ["1", "1+", "2", "", "", ""],
    "mas_triceps": ["0", "1", "1", "", "", ""],
    "fma_arm56": ["44", "35", "28", "", "", ""],
})


def reach_angles(duration_s: float, fs: float, rng: np.random.Generator, *, spastic: float) -> dict[str, np.ndarray]:
    """EE, SA, SE (deg) of one reach: a smooth rise, with a lagging, lengthened elbow extension when spastic."""
    t = np.arange(0.0, duration_s, 1.0 / fs)
    s = t / t[-1]
    smooth = 10 * s**3 - 15 * s**4 + 6 * s**5
    catch = smooth - spastic * 0.25 * np.sin(np.pi * s) ** 2
    return {"time_s": t,
            "EE": 90.0 + 60.0 * catch + rng.normal(0, 0.3, t.size),
            "SA": 10.0 + 25.0 * smooth + rng.normal(0, 0.3, t.size),
            "SE": -5.0 + 50.0 * smooth + rng.normal(0, 0.3, t.size)}


def trajectory_table(*, trials_per_target: int = 3, seed: int = 0, fs: float = 100.0,
                     subjects: list[str] | None = None) -> pd.DataFrame:
    """One row per sample, subject, trial and joint (the documented columns), time starting at the lab's clock."""
    rng = np.random.default_rng(seed)
    rows = []
    chosen = SUBJECTS if subjects is None else SUBJECTS[SUBJECTS["subject_id"].isin(subjects)]
    for subject, group in zip(chosen["subject_id"], chosen["group"], strict=True):
        spastic = {"P01": 0.3, "P02": 0.6, "P03": 1.0}.get(subject, 0.0)
        trial = 0
        for target in ("NC", "FC", "FCL", "FIL"):
            for _ in range(trials_per_target):
                trial += 1
                duration = (1.2 if group == "control" else 1.8) * rng.uniform(0.9, 1.1)
                angles = reach_angles(duration, fs, rng, spastic=spastic)
                start = rng.uniform(0, 100)  # any clock origin
                for joint in ("EE", "SA", "SE"):
                    rows.append(pd.DataFrame({"subject": subject, "target": target, "trial": trial, "joint": joint,
                                              "time_s": start + angles["time_s"], "angle_deg": angles[joint]}))
    return pd.concat(rows, ignore_index=True)
