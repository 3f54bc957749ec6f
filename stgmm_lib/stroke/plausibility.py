"""Plausibility of G4 recordings: values no arm on a chair and no G4 tracker can produce are rejected with a reason.

A recording that loads (:func:`stgmm_lib.stroke.recordings.load_recording`) can still hold data that would give a
silently wrong result: a sensor that stopped updating gives constant joint angles, one corrupted sample moves the
peak speed and so the 10 %-of-peak onset and offset. Three rules are checked on the valid samples (dropped samples,
the all-zero rows of thesis 3.3.2, are left out; they are counted by the faulty fraction):

1. **constant sensor** -- every one of a sensor's six values (x, y, z, azimuth, elevation, roll) varies over the
   whole file by at most :attr:`PlausibilityLimits.constant_cm` / :attr:`~PlausibilityLimits.constant_deg`. A sensor
   taped to a living person is never that still (breathing alone moves the sternum by millimetres, and the G4's own
   noise is larger), so the sensor was unplugged, stuck, or its column was overwritten.
2. **out of range** -- a position farther from the transmitter than :attr:`~PlausibilityLimits.max_range_cm` or
   closer than :attr:`~PlausibilityLimits.min_range_cm` (inside the source), or an orientation angle outside the
   ranges the G4 reports (azimuth and roll in [-180, 180] deg, elevation in [-90, 90] deg).
3. **jump** -- between two consecutive valid samples a sensor moves faster than
   :attr:`~PlausibilityLimits.max_speed_cm_s` or turns faster than :attr:`~PlausibilityLimits.max_turn_deg_s`.

The thresholds and their physiological and tracker basis are tabulated in ``environment_docs/data_format.md``;
:data:`RULES` names the rules in the order they are checked. On the clean synthetic cohort (2 320 recordings) no
rule rejects a single file (:func:`stgmm_lib.stroke.validation.plausibility_rates` measures it on any folder).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import rotation_zyx
from .recordings import Recording

__all__ = ["RULES", "SENSOR_NAMES", "PlausibilityLimits", "ImplausibleRecording", "plausibility_problems",
           "check_plausibility"]

RULES = ("constant sensor", "out of range", "jump")
"""The plausibility rules, in the order they are checked (the reason of a rejection starts with the rule)."""

SENSOR_NAMES = ("M1 (index MCP)", "M2 (forearm)", "M3 (upper arm)", "M4 (acromion)", "M5 (sternum)")
"""Names of the five sensors, for messages."""


@dataclass(frozen=True)
class PlausibilityLimits:
    """Thresholds of the plausibility rules.

    Attributes
    ----------
    constant_cm, constant_deg : float
        A sensor is constant when the range (max - min over the file) of each of its coordinates is at most
        ``constant_cm`` and of each of its angles at most ``constant_deg``.
    max_speed_cm_s : float
        Largest plausible speed of a sensor between two valid samples, cm/s (10 m/s).
    max_turn_deg_s : float
        Largest plausible angular speed of a sensor between two valid samples, deg/s (10 turns per second).
    max_range_cm : float
        Largest plausible distance of a sensor from the transmitter, cm.
    min_range_cm : float
        Smallest plausible distance of a sensor from the transmitter's centre, cm (a sensor cannot be inside it).
    """

    constant_cm: float = 0.001
    constant_deg: float = 0.001
    max_speed_cm_s: float = 1000.0
    max_turn_deg_s: float = 3600.0
    max_range_cm: float = 300.0
    min_range_cm: float = 0.5


class ImplausibleRecording(ValueError):
    """A recording breaks a plausibility rule; ``rule`` is one of :data:`RULES`, the message names file and sample."""

    def __init__(self, message: str, rule: str) -> None:
        super().__init__(message)
        self.rule = rule


def _line(recording: Recording, valid_index: np.ndarray, i: int) -> int:
    """1-based line of the file (after the header) of the ``i``-th valid sample."""
    return int(valid_index[i]) + 2


def _constant(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    positions, orientations = recording.positions[valid], recording.orientations[valid]
    for k in range(positions.shape[1]):
        span_cm = float(np.ptp(positions[:, k], axis=0).max())
        span_deg = float(np.ptp(orientations[:, k], axis=0).max())
        if span_cm <= limits.constant_cm and span_deg <= limits.constant_deg:
            values = ", ".join(f"{v:g}" for v in (*positions[0, k], *orientations[0, k]))
            return (f"sensor {SENSOR_NAMES[k]} reports the same values ({values}) in all {len(positions)} valid "
                    f"samples (range <= {limits.constant_cm:g} cm and {limits.constant_deg:g} deg): a sensor on a "
                    "moving person never does; it was unplugged, stuck, or its columns were overwritten")
    return None


def _jump(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    index = np.flatnonzero(valid)
    if index.size < 2:
        return None
    dt = np.diff(recording.time[index])
    speed = np.linalg.norm(np.diff(recording.positions[index], axis=0), axis=2) / dt[:, None]  # (N-1, 5) cm/s
    if np.nanmax(speed) > limits.max_speed_cm_s:
        i, k = np.unravel_index(np.nanargmax(speed), speed.shape)
        return (f"sensor {SENSOR_NAMES[k]} moves {speed[i, k] * dt[i]:.4g} cm between lines {_line(recording, index, i)} "
                f"and {_line(recording, index, i + 1)} ({speed[i, k]:.4g} cm/s, more than {limits.max_speed_cm_s:g} "
                "cm/s): faster than an arm moves; a corrupted sample")
    o = recording.orientations[index]
    rot = rotation_zyx(o[..., 0].ravel(), o[..., 1].ravel(), o[..., 2].ravel()).reshape(*o.shape[:2], 3, 3)
    cos = (np.einsum("nkji,nkji->nk", rot[:-1], rot[1:]) - 1.0) / 2.0  # trace(R_i^T R_i+1) = 1 + 2 cos(turn)
    turn = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) / dt[:, None]
    if np.nanmax(turn) > limits.max_turn_deg_s:
        i, k = np.unravel_index(np.nanargmax(turn), turn.shape)
        return (f"sensor {SENSOR_NAMES[k]} turns {turn[i, k] * dt[i]:.4g} deg between lines "
                f"{_line(recording, index, i)} and {_line(recording, index, i + 1)} ({turn[i, k]:.4g} deg/s, more "
                f"than {limits.max_turn_deg_s:g} deg/s): faster than an arm turns; a corrupted sample")
    return None


def _out_of_range(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    index = np.flatnonzero(valid)
    distance = np.linalg.norm(recording.positions[index], axis=2)  # (N, 5) cm from the transmitter
    for bad, bound in ((distance > limits.max_range_cm, f"more than {limits.max_range_cm:g} cm: beyond the range the "
                        "G4 tracks; a corrupted sample"),
                       (distance < limits.min_range_cm, f"less than {limits.min_range_cm:g} cm: inside the "
                        "transmitter; a sensor that reported zeros?")):
        if bad.any():
            i, k = np.argwhere(bad)[0]
            return (f"sensor {SENSOR_NAMES[k]} is {distance[i, k]:.4g} cm from the transmitter at line "
                    f"{_line(recording, index, i)} ({bound})")
    names = ("azimuth", "elevation", "roll")
    o = recording.orientations[index]
    for a, (name, top) in enumerate(zip(names, (180.0, 90.0, 180.0), strict=True)):
        bad = np.abs(o[..., a]) > top + 1e-9
        if bad.any():
            i, k = np.argwhere(bad)[0]
            return (f"sensor {SENSOR_NAMES[k]} {name} {o[i, k, a]:.6g} deg at line {_line(recording, index, i)}: the "
                    f"G4 reports {name} in [-{top:g}, {top:g}] deg (is the column in degrees, as exported by the G4?)")
    return None


_CHECKS = {"constant sensor": _constant, "out of range": _out_of_range, "jump": _jump}


def plausibility_problems(recording: Recording, limits: PlausibilityLimits = PlausibilityLimits()) -> dict[str, str]:
    """Every plausibility rule a recording breaks.

    Parameters
    ----------
    recording : Recording
        As loaded (dropped samples marked; they are not checked).
    limits : PlausibilityLimits
        Thresholds.

    Returns
    -------
    dict
        ``{rule: problem}`` for the rules of :data:`RULES` that the recording breaks (empty when it is plausible).
    """
    valid = ~np.asarray(recording.dropped, dtype=bool)
    problems = {}
    for rule, check in _CHECKS.items():
        problem = check(recording, valid, limits)
        if problem is not None:
            problems[rule] = problem
    return problems


def check_plausibility(recording: Recording, limits: PlausibilityLimits = PlausibilityLimits()) -> None:
    """Raise :class:`ImplausibleRecording` for the first rule of :data:`RULES` a recording breaks.

    The message is ``"<path>: <rule>: <problem>"``, e.g. ``".../g4_ILDAkS1T4PRE.csv: jump: sensor M2 (forearm)
    moves 9.99e+04 cm between lines 202 and 203 ..."``.
    """
    for rule, problem in plausibility_problems(recording, limits).items():
        raise ImplausibleRecording(f"{recording.path}: {rule}: {problem}", rule)
