"""Smooth point-to-point profiles: the minimum-jerk progress of Flash and Hogan (1985).

Used by the adaptation task to blend a learned end-posture offset into the initial trajectory
(:func:`stgmm_lib.rl.adapted_trajectory`) and by the synthetic reaches and demonstrations of :mod:`data_synth`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["minimum_jerk"]


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile ``10 tau^3 - 15 tau^4 + 6 tau^5``.

    Parameters
    ----------
    tau : ndarray
        Movement phase, clipped to [0, 1] (dimensionless).

    Returns
    -------
    ndarray
        Normalised position in [0, 1], same shape as ``tau``.
    """
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
