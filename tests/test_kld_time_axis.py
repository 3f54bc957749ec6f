"""The time axis of the ST-GMMs: with the adapted duration (normalised time x the subject's mean movement time, the
kit's default) the KLD between two subjects whose scaled trajectories have the same shape grows with the ratio of
their movement times; with normalised time it stays at the noise level. This is why the stroke-vs-control KLD of the
synthetic cohort exceeds the thesis's while the control-vs-control KLD does not (environment_docs/arm_model_and_angles.md)."""

import numpy as np
import pandas as pd

from stgmm_lib.divergence import symmetric_kl
from stgmm_lib.stroke import fit_subject_models


def _tidy(subject: str, group: str, movement_time_s: float, rng: np.random.Generator) -> pd.DataFrame:
    t = np.linspace(0.0, 1.0, 50)
    rows = []
    for trial in range(8):
        shape = 10 * t**3 - 15 * t**4 + 6 * t**5  # minimum jerk
        value = np.clip(2 * shape - 1 + rng.normal(0, 0.03, t.size), -1, 1)
        rows.append(pd.DataFrame({"subject": subject, "group": group, "target": "NC", "trial": trial, "set": 1,
                                  "session": "PRE", "joint": "EE", "t": t, "t_s": t * movement_time_s,
                                  "value": value}))
    return pd.concat(rows, ignore_index=True)


def _kld(trajectories: pd.DataFrame, time_column: str) -> float:
    models = fit_subject_models(trajectories, joints=["EE"], k_range=range(2, 7), time_column=time_column,
                                n_jobs=1, progress=False)
    return symmetric_kl(models.get("C1", "EE", "NC").gmm, models.get("S1", "EE", "NC").gmm)


def test_adapted_duration_makes_the_kld_grow_with_the_movement_time_ratio():
    rng = np.random.default_rng(0)
    control = _tidy("C1", "control", 0.65, rng)  # Table 1: control and stroke movement times to NC
    same_time = pd.concat([control, _tidy("S1", "stroke", 0.65, rng)], ignore_index=True)
    slower = pd.concat([control, _tidy("S1", "stroke", 1.96, rng)], ignore_index=True)
    normalised = _kld(slower, "t")
    assert abs(normalised - _kld(same_time, "t")) < 2.0  # normalised time: the duration is invisible
    assert _kld(same_time, "t_s") < 5.0
    assert _kld(slower, "t_s") > 10 * max(normalised, 1.0)
