"""Synthetic, thesis-like movement data for examples, tests and benchmarks.

The ST-GMM of chapter 3 models one joint angle of a reach against normalised
time: about 20 trials of one subject, each resampled to about 100 samples,
time scaled to [0, 1] and the angle scaled to [0, 1].  The generator below
produces data of that shape from a smooth minimum-jerk reach profile with
trial-to-trial variability (amplitude, onset, duration and a slight
overshoot), measurement noise, and an unsynchronised sampling phase per trial
(so the normalised time stamps of different trials do not coincide exactly,
as they do not in recorded motion-capture data).
"""

from __future__ import annotations

import numpy as np

from stgmm_lib.robot.trajectory import minimum_jerk

__all__ = ["reach_like_trials"]


def reach_like_trials(
    n_trials: int = 20,
    n_samples: int = 100,
    random_state: int | np.random.Generator | None = 0,
    *,
    noise: float = 0.01,
    variability: float = 1.0,
    return_trials: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Stacked (time, angle) samples of repeated reaches of one joint.

    Each trial follows a minimum-jerk rise from a start angle to a final
    angle with a small overshoot and return, with per-trial variability of
    amplitude (about 8 %), onset (0-10 % of the trial), movement duration and
    overshoot, plus white measurement noise.  Time is normalised per trial to
    [0, 1]; the angle is min-max scaled over all trials to [0, 1] (the
    "simple scaling" of thesis section 2.2.2).

    Parameters
    ----------
    n_trials : int, default 20
        Number of trials (repetitions of the reach).
    n_samples : int, default 100
        Samples per trial.
    random_state : int, Generator or None, default 0
        Seed or generator; the output is a deterministic function of an int seed.
    noise : float, default 0.01
        Standard deviation of the measurement noise in units of the reach
        amplitude (before scaling).
    variability : float, default 1.0
        Multiplier of the trial-to-trial spread of onset, duration, amplitude
        and overshoot (e.g. 2-3 for a more variable, stroke-like subject).
    return_trials : bool, default False
        Also return the trial index of every row.

    Returns
    -------
    X : ndarray, shape (n_trials * n_samples, 2)
        Column 0 is normalised time in [0, 1], column 1 the scaled angle in [0, 1].
    trial : ndarray of int, shape (n_trials * n_samples,)
        Trial index of each row (only when ``return_trials`` is True).
    """
    if int(n_trials) < 1 or int(n_samples) < 2:
        raise ValueError(
            f"reach_like_trials needs n_trials >= 1 and n_samples >= 2, got {n_trials} and {n_samples}"
        )
    if noise < 0 or variability < 0:
        raise ValueError(f"noise and variability must be non-negative, got {noise} and {variability}")
    rng = np.random.default_rng(random_state)
    n_trials, n_samples = int(n_trials), int(n_samples)
    phase = rng.uniform(0.0, 1.0, size=(n_trials, 1))
    t = (np.arange(n_samples)[None, :] + phase) / n_samples  # unsynchronised sampling
    v = float(variability)
    onset = 0.05 + v * rng.uniform(-0.05, 0.05, size=(n_trials, 1))
    duration = np.clip(0.70 + v * rng.uniform(-0.10, 0.10, size=(n_trials, 1)), 0.2, None)
    amplitude = 1.0 + v * 0.08 * rng.standard_normal((n_trials, 1))
    overshoot = 0.05 + v * rng.uniform(-0.03, 0.03, size=(n_trials, 1))
    tau = (t - onset) / duration
    # rise, then a small overshoot that decays back to the final angle
    bump = overshoot * np.exp(-0.5 * ((t - onset - duration) / 0.08) ** 2)
    angle = amplitude * minimum_jerk(tau) + bump + noise * rng.standard_normal(t.shape)
    angle = (angle - angle.min()) / (angle.max() - angle.min())
    X = np.column_stack([t.ravel(), angle.ravel()])
    if return_trials:
        return X, np.repeat(np.arange(n_trials), n_samples)
    return X
