"""Planted effects: copies of the generator's parameter table with a known change, for power simulations.

The synthetic cohort's group x target parameters (:class:`data_synth.movements.GeneratorParameters`, fitted by
:mod:`data_synth.calibrate`) decide how each group moves. A study with a planted effect writes one arm of subjects
with the parameters as shipped and another with :func:`planted_effect`'s copy, in which the stroke group's
group x target *means* have moved a given fraction of the way toward the controls' (an intervention that closes
part of the gap). Nothing else changes: the subject SDs, the trial-to-trial variation, the clinical effects and the
spastic catch are the generator's, and a subject's random draws do not depend on the parameters (they are standard
normal and uniform variates that the parameters scale), so fraction 0 gives the shipped cohort exactly.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .movements import GROUPS, PARAMETER_NAMES, GeneratorParameters

__all__ = ["MEAN_PARAMETERS", "planted_effect"]

MEAN_PARAMETERS: tuple[str, ...] = ("elbow_deg", "time_s", "swivel_deg", "trunk_rotation_deg", "trunk_cm")
"""The group x target means of the generator (the other parameters are subject SDs and the compensation weight)."""


def planted_effect(parameters: GeneratorParameters, fraction: float, *, group: str = "stroke",
                   toward: str = "control", names: Iterable[str] = MEAN_PARAMETERS) -> GeneratorParameters:
    """A copy of the parameters with ``group``'s values moved ``fraction`` of the way toward ``toward``'s.

    Parameters
    ----------
    parameters : GeneratorParameters
        The generator's parameters (e.g. ``GeneratorParameters.load()``); not modified.
    fraction : float
        0 keeps the parameters, 1 gives ``group`` the values of ``toward`` at every target; negative values move
        away from ``toward`` (a larger gap). Must lie in [-1, 1].
    group, toward : {"stroke", "control"}
        The group whose parameters change, and the group they move toward.
    names : iterable of str
        Parameters to move (default: the means, :data:`MEAN_PARAMETERS`; the movement time linearly, in s).

    Returns
    -------
    GeneratorParameters
        The modified copy; for each target ``p_group + fraction (p_toward - p_group)``.

    Raises
    ------
    ValueError
        For an unknown group or parameter name, the same group twice, or a fraction outside [-1, 1].
    """
    names = list(names)
    if group not in GROUPS or toward not in GROUPS or group == toward:
        raise ValueError(f"group and toward must be the two groups {GROUPS}, got {group!r} and {toward!r}")
    unknown = sorted(set(names) - set(PARAMETER_NAMES))
    if unknown:
        raise ValueError(f"unknown generator parameter(s) {unknown}; the parameters are {list(PARAMETER_NAMES)}")
    if not np.isfinite(fraction) or abs(fraction) > 1.0:
        raise ValueError(f"fraction must lie in [-1, 1], got {fraction!r}")
    table = parameters.table.copy()
    moved = table.loc[group, names].to_numpy(float)
    goal = table.loc[toward, names].to_numpy(float)
    table.loc[group, names] = moved + float(fraction) * (goal - moved)
    return GeneratorParameters(table)
