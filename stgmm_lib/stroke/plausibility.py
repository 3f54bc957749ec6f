"""Plausibility of G4 recordings: values no arm on a chair and no G4 tracker can produce are rejected with a reason.

A recording that loads (:func:`stgmm_lib.stroke.recordings.load_recording`) can still hold data that would give a
silently wrong result: a sensor that stopped updating gives constant joint angles, one corrupted sample moves the
peak speed and so the 10 %-of-peak onset and offset, angles in radians or two sensors plugged into each other's
ports give joint angles no arm can take. The rules below are checked on the valid samples (dropped samples, the
all-zero rows of thesis 3.3.2 and the samples the time stamps skip, are left out; they are counted by the faulty
fraction), in this order:

1. **constant sensor** -- every one of a sensor's six values (x, y, z, azimuth, elevation, roll) varies over the
   whole file by at most :attr:`PlausibilityLimits.constant_cm` / :attr:`~PlausibilityLimits.constant_deg`. A sensor
   taped to a living person is never that still (breathing alone moves the sternum by millimetres, and the G4's own
   noise is larger), so the sensor was unplugged, stuck, or its column was overwritten.
2. **stuck sensor** -- the same, over any run of :attr:`~PlausibilityLimits.stuck_s` seconds of consecutive valid
   samples: a sensor that stopped updating part-way through the file (e.g. from 30 % of it to the end).
3. **out of range** -- a position farther from the transmitter than :attr:`~PlausibilityLimits.max_range_cm` or
   closer than :attr:`~PlausibilityLimits.min_range_cm` (inside the source), or an orientation angle outside the
   ranges the G4 reports (azimuth and roll in [-180, 180] deg, elevation in [-90, 90] deg).
4. **orientation units** -- every orientation angle of all five sensors lies within
   ±:attr:`~PlausibilityLimits.max_radians` (π): the angles were exported in radians, which lie inside the G4's
   degree ranges and would pass rule 3.
5. **jump** -- between two consecutive valid samples a sensor moves faster than
   :attr:`~PlausibilityLimits.max_speed_cm_s` or turns faster than :attr:`~PlausibilityLimits.max_turn_deg_s`.
6. **sensor distance** -- the median distance between two sensors on one body segment (M1 index MCP - M2 forearm
   across the wrist, M3 upper arm - M4 acromion, M4 acromion - M5 sternum) outside the bounds of an adult arm
   (:attr:`~PlausibilityLimits.segment_cm`): sensors swapped (e.g. M2 and M3) or plugged into the wrong ports.
7. **joint angles** -- more than :attr:`~PlausibilityLimits.max_impossible_fraction` of the valid samples give a
   joint angle no arm reaches: elbow extension below :attr:`~PlausibilityLimits.min_elbow_deg` (the elbow flexes at
   most about 150 deg), or shoulder flexion in :attr:`~PlausibilityLimits.impossible_flexion_deg` (the humerus
   more than 90 deg behind the trunk; the shoulder extends at most about 60 deg), counted where the sagittal
   projection of the humerus is well defined (at least half its length).

An eighth rule concerns a folder, not a file: **duplicate** -- two files whose sensor values are identical
(:func:`stgmm_lib.stroke.recordings.content_digest`) are one recording filed under two trial names
(:func:`duplicate_groups`); the batch analyses neither.

The thresholds, their physiological and tracker basis and what each costs on the clean synthetic cohort are
tabulated in ``environment_docs/data_format.md``; :data:`RULES` names the rules in the order they are checked.
:func:`stgmm_lib.stroke.validation.plausibility_rates` measures the cost of every rule on any folder.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from .kinematics import arm_side, rotation_zyx
from .recordings import Recording

__all__ = ["RULES", "RECORDING_RULES", "SENSOR_NAMES", "PlausibilityLimits", "ImplausibleRecording",
           "plausibility_problems", "check_plausibility", "duplicate_groups"]

RECORDING_RULES = ("constant sensor", "stuck sensor", "out of range", "orientation units", "jump", "sensor distance",
                   "joint angles")
"""The rules checked on one recording, in the order they are checked (the reason of a rejection starts with one)."""

RULES = (*RECORDING_RULES, "duplicate")
"""Every plausibility rule: those of one recording, then ``duplicate`` (the same recording under two names)."""

SENSOR_NAMES = ("M1 (index MCP)", "M2 (forearm)", "M3 (upper arm)", "M4 (acromion)", "M5 (sternum)")
"""Names of the five sensors, for messages."""

_SEGMENTS = ((0, 1, "across the wrist"), (2, 3, "on the upper arm"), (3, 4, "on the trunk"))


@dataclass(frozen=True)
class PlausibilityLimits:
    """Thresholds of the plausibility rules (each rule is switched off by a bound no data can cross).

    Attributes
    ----------
    constant_cm, constant_deg : float
        A sensor is constant when the range (max - min) of each of its coordinates is at most ``constant_cm`` and of
        each of its angles at most ``constant_deg``, over the file (rule ``constant sensor``) or over any run of
        ``stuck_s`` seconds (rule ``stuck sensor``).
    stuck_s : float
        Shortest run of consecutive valid samples over which a constant sensor is stuck, s (0.5 s: 60 samples).
    max_speed_cm_s : float
        Largest plausible speed of a sensor between two valid samples, cm/s (10 m/s).
    max_turn_deg_s : float
        Largest plausible angular speed of a sensor between two valid samples, deg/s (10 turns per second).
    max_range_cm : float
        Largest plausible distance of a sensor from the transmitter, cm.
    min_range_cm : float
        Smallest plausible distance of a sensor from the transmitter's centre, cm (a sensor cannot be inside it).
    max_radians : float
        A file whose orientation angles all lie within ± this value holds radians, not degrees (π).
    segment_cm : tuple of (float, float)
        Bounds of the median distance, cm, between M1 and M2 (across the wrist), M3 and M4 (upper arm), M4 and M5
        (trunk).
    min_elbow_deg : float
        Smallest elbow extension (included angle of upper arm and forearm), deg.
    impossible_flexion_deg : (float, float)
        Shoulder flexion (the kit's angle, 0 = arm hanging) in this interval, deg, is the humerus behind the trunk
        by more than the shoulder extends (the upper end) and short of full flexion wrapping past 180 deg (the lower).
    max_impossible_fraction : float
        Largest fraction of the valid samples with an impossible joint angle.
    """

    constant_cm: float = 0.001
    constant_deg: float = 0.001
    stuck_s: float = 0.5
    max_speed_cm_s: float = 1000.0
    max_turn_deg_s: float = 3600.0
    max_range_cm: float = 300.0
    min_range_cm: float = 0.5
    max_radians: float = math.pi
    segment_cm: tuple = ((5.0, 28.0), (5.0, 28.0), (10.0, 40.0))
    min_elbow_deg: float = 20.0
    impossible_flexion_deg: tuple = (-170.0, -90.0)
    max_impossible_fraction: float = 0.1


class ImplausibleRecording(ValueError):
    """A recording breaks a plausibility rule; ``rule`` is one of :data:`RULES`, the message names file and sample."""

    def __init__(self, message: str, rule: str) -> None:
        super().__init__(message)
        self.rule = rule


def _line(recording: Recording, valid_index: np.ndarray, i: int) -> int:
    """1-based line of the file (after the header) of the ``i``-th valid sample."""
    sample = int(valid_index[i])
    row = sample if recording.file_rows is None else int(recording.file_rows[sample])
    return row + 2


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


def _still_windows(values: np.ndarray, width: int, tolerance: np.ndarray) -> np.ndarray:
    """Start indices of the windows of ``width`` consecutive rows in which every column varies by <= its tolerance."""
    n = values.shape[0]
    centre = width // 2  # scipy's windows are centred: window [i - centre, i - centre + width) sits at i
    spread = maximum_filter1d(values, width, axis=0) - minimum_filter1d(values, width, axis=0)
    still = np.all(spread <= tolerance, axis=1)[centre:n - width + 1 + centre]
    return np.flatnonzero(still)


def _stuck(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    index = np.flatnonzero(valid)
    if not np.isfinite(limits.stuck_s) or not 2 <= round(limits.stuck_s * recording.sampling_rate_hz) <= index.size:
        return None
    width = int(round(limits.stuck_s * recording.sampling_rate_hz))
    tolerance = np.array([limits.constant_cm] * 3 + [limits.constant_deg] * 3)
    for k in range(recording.positions.shape[1]):
        values = np.concatenate([recording.positions[index, k], recording.orientations[index, k]], axis=1)
        starts = _still_windows(values, width, tolerance)
        if starts.size:
            first = int(starts[0])
            breaks = np.flatnonzero(np.diff(starts) > 1)
            last = int(starts[breaks[0]] if breaks.size else starts[-1]) + width - 1
            seconds = recording.time[index[last]] - recording.time[index[first]]
            shown = ", ".join(f"{v:g}" for v in values[first])
            return (f"sensor {SENSOR_NAMES[k]} reports the same values ({shown}) for {seconds:.3g} s, from line "
                    f"{_line(recording, index, first)} to line {_line(recording, index, last)} (the last line is "
                    f"{_line(recording, index, index.size - 1)}; range <= {limits.constant_cm:g} cm and "
                    f"{limits.constant_deg:g} deg for at least {limits.stuck_s:g} s): it stopped updating")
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
                        "G4 tracks; a corrupted sample, or positions in mm?"),
                       (distance < limits.min_range_cm, f"less than {limits.min_range_cm:g} cm: inside the "
                        "transmitter; a sensor that reported zeros, or positions in m?")):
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


def _radians(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    largest = float(np.abs(recording.orientations[valid]).max())
    if largest > limits.max_radians + 1e-9:
        return None
    return (f"every azimuth, elevation and roll of the five sensors lies within +-{limits.max_radians:.4g} (the "
            f"largest is {largest:.4g}): the angles are in radians; the G4 exports degrees (multiply them by 180/pi)")


def _segments(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    p = recording.positions[valid]
    for (i, j, where), (low, high) in zip(_SEGMENTS, limits.segment_cm, strict=True):
        median = float(np.median(np.linalg.norm(p[:, i] - p[:, j], axis=1)))
        if not low <= median <= high:
            return (f"sensors {SENSOR_NAMES[i]} and {SENSOR_NAMES[j]} are {median:.3g} cm apart (median over the "
                    f"file); {where} of an adult they are {low:g} to {high:g} cm apart: sensors swapped (e.g. M2 "
                    "and M3) or plugged into the wrong ports?")
    return None


def _joint_angles(recording: Recording, valid: np.ndarray, limits: PlausibilityLimits) -> str | None:
    o = recording.orientations[valid][:, [1, 2, 4]]  # M2, M3, M5: the sensors of the elbow and shoulder angles
    rot = rotation_zyx(o[..., 0], o[..., 1], o[..., 2])  # (n, 3, 3, 3)
    if arm_side(recording) == "L":
        mirror = np.diag([1.0, -1.0, 1.0])
        rot = mirror @ rot @ mirror
    x2, x3 = rot[:, 0, :, 0], rot[:, 1, :, 0]
    elbow = np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", x3, x2), -1.0, 1.0)))
    d = -np.einsum("nji,nj->ni", rot[:, 2], x3)  # distal humerus direction in trunk axes
    defined = np.hypot(d[:, 0], d[:, 2]) >= 0.5
    flexion = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    low, high = limits.impossible_flexion_deg
    for bad, what in ((elbow < limits.min_elbow_deg,
                       f"elbow extension below {limits.min_elbow_deg:g} deg (the elbow flexes at most about 150 deg)"),
                      (defined & (flexion >= low) & (flexion <= high),
                       f"shoulder flexion between {low:g} and {high:g} deg, the upper arm behind the trunk by more "
                       "than the shoulder extends (about 60 deg)")):
        fraction = float(np.mean(bad))
        if fraction > limits.max_impossible_fraction:
            first = int(np.argmax(bad))
            return (f"{fraction:.0%} of the valid samples give {what}, from line "
                    f"{_line(recording, np.flatnonzero(valid), first)}: sensors swapped (e.g. M2 and M3), mounted "
                    "in another orientation, or angles of another convention?")
    return None


_CHECKS = {"constant sensor": _constant, "stuck sensor": _stuck, "out of range": _out_of_range,
           "orientation units": _radians, "jump": _jump, "sensor distance": _segments, "joint angles": _joint_angles}


def plausibility_problems(recording: Recording, limits: PlausibilityLimits = PlausibilityLimits()) -> dict[str, str]:
    """Every rule of :data:`RECORDING_RULES` a recording breaks.

    Parameters
    ----------
    recording : Recording
        As loaded (dropped samples marked; they are not checked).
    limits : PlausibilityLimits
        Thresholds.

    Returns
    -------
    dict
        ``{rule: problem}`` for the rules the recording breaks, in the order of :data:`RECORDING_RULES` (empty when
        it is plausible).
    """
    valid = ~np.asarray(recording.dropped, dtype=bool)
    problems = {}
    for rule, check in _CHECKS.items():
        problem = check(recording, valid, limits)
        if problem is not None:
            problems[rule] = problem
    return problems


def check_plausibility(recording: Recording, limits: PlausibilityLimits = PlausibilityLimits()) -> None:
    """Raise :class:`ImplausibleRecording` for the first rule of :data:`RECORDING_RULES` a recording breaks.

    The message is ``"<path>: <rule>: <problem>"``, e.g. ``".../g4_ILDAkS1T4PRE.csv: jump: sensor M2 (forearm)
    moves 9.99e+04 cm between lines 202 and 203 ..."``.
    """
    for rule, problem in plausibility_problems(recording, limits).items():
        raise ImplausibleRecording(f"{recording.path}: {rule}: {problem}", rule)


def duplicate_groups(digests: Mapping[str, str]) -> list[list[str]]:
    """Files with the same content digest: one recording under several names (rule ``duplicate``).

    Parameters
    ----------
    digests : mapping
        ``{file: content digest}`` (:func:`stgmm_lib.stroke.recordings.content_digest`).

    Returns
    -------
    list of list of str
        Each group of two or more files with one digest, sorted; groups in the order of their first file.
    """
    groups: dict[str, list[str]] = {}
    for name, digest in digests.items():
        groups.setdefault(digest, []).append(name)
    return sorted((sorted(names) for names in groups.values() if len(names) > 1), key=lambda g: g[0])
