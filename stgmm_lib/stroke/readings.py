"""Readings of chapter 3: the choices the thesis leaves open between a segmented movement and its ST-GMM.

Thesis 3.4.2 and 3.5 fix the steps (scale the angles with eq. 3.3, resample every trial onto the subject's average
duration with a GRNN, fit a 2-D mixture over time and angle, K = 2..30 by BIC, variational KL) but not three of
their arguments:

* **the time axis** of the models: each subject's own adapted duration in seconds (``"subject"``: normalised time
  times the subject's mean movement time to the target), normalised time shared by every subject
  (``"normalised"``), or one shared duration per target (``"target"``: normalised time times the mean over subjects
  of their mean movement times to that target);
* **the set eq. 3.3's min and max run over** ("x is the trajectory vector"): each trial (``"trial"``), each subject
  x joint x target (``"subject"``), each joint x target over the whole cohort (``"cohort"``), or no scaling at all
  (``"none"``: degrees);
* **the resampling**: a fixed number of points per trial (``"points"``, ``n_points``) or the recording rate over the
  subject's adapted duration (``"rate"``: ``round(mean movement time x rate) + 1`` points, so a subject with stroke
  keeps about three times a control's points, as the thesis's "average task duration ... resampling the data in the
  new scaled time frame" does).

A :class:`Reading` fixes these and the fit and divergence settings (KL approximation, K range, covariance floor,
EM restarts, early stop). :data:`READINGS` names the readings the kit compares; its first entry,
:data:`DEFAULT_READING`, is the one the evidence and the text support (``environment_docs/ch3_analysis.md``).
``"previous"`` is the kit's reading before readings were named: it reproduces the scores of that version to rounding
(within 1e-12 relative: with the numpy EM it used, whose sums now run in another order; the other readings fit 2-D
models with the compiled EM, which agrees with the numpy EM to rounding).

Why only an axis that differs between subjects can change a score: the KL divergence (and its variational
approximation) is unchanged when both models get the same affine map of their axes, so seconds against normalised
time for everybody, or degrees against a scale shared by the cohort, leave every score as it is (up to the fit's
own non-invariant parts: the K-means start and the covariance floor). A per-subject time axis, or a per-trial or
per-subject eq. 3.3, maps each subject differently, and that changes the scores.

:func:`prepare_points` turns the segments of the batch (degrees at the recording's samples, between onset and
offset) into the points a reading models.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd

from .signals import grnn_resample, scale_to_unit

__all__ = [
    "TIME_AXES",
    "SCALINGS",
    "RESAMPLINGS",
    "SEGMENT_COLUMNS",
    "POINT_COLUMNS",
    "Reading",
    "READINGS",
    "DEFAULT_READING",
    "get_reading",
    "prepare_points",
]

TIME_AXES = ("subject", "normalised", "target")
"""Time axes of the models (see the module notes)."""

SCALINGS = ("trial", "subject", "cohort", "none")
"""Sets eq. 3.3's min and max are taken over (``"none"``: the angles stay in degrees)."""

RESAMPLINGS = ("points", "rate")
"""Resampling of each trial: a fixed number of points, or the recording rate over the adapted duration."""

SEGMENT_COLUMNS = ("subject", "group", "target", "trial", "set", "session", "joint", "time_s", "angle_deg",
                   "trunk_displacement_cm")
"""Columns of the segments table: one row per sample of a segmented movement (the trajectory-table format of
:mod:`stgmm_lib.stroke.trajectory_table`, with ``group``): time since onset (s) and the filtered angle (deg)."""

POINT_COLUMNS = ("subject", "group", "target", "trial", "set", "session", "joint", "t", "time", "value")
"""Columns of a reading's points: ``t`` normalised movement time in [0, 1], ``time`` the reading's time axis
(``t``, or ``t`` times a duration in s), ``value`` the angle on the reading's scale."""

_JOINTS = ("EE", "SA", "SE")
_TRIAL_KEYS = ["subject", "group", "target", "trial", "set", "session"]


@dataclass(frozen=True)
class Reading:
    """One reading of chapter 3's open choices (frozen; see the module notes).

    Attributes
    ----------
    name : str
        Name in :data:`READINGS`.
    time_axis : {"subject", "normalised", "target"}
    scaling : {"trial", "subject", "cohort", "none"}
    resampling : {"points", "rate"}
    n_points : int
        Points per trial with ``resampling="points"``.
    method : str
        KL approximation of the scores (:func:`stgmm_lib.divergence.kl`).
    k_range : tuple of int
        Candidate K of the BIC sweep (thesis: 2..30).
    criterion : {"bic", "aic"}
        Model selection criterion (thesis: BIC).
    fit_options : mapping
        Options (kept as a sorted tuple of items, so that a reading is hashable) of :func:`stgmm_lib.mixture.fit_gmm` (covariance floor ``collapse_tol``, restarts ``n_init``, early
        stop ``patience``); the time resolution of the floor is the cell's time grid unless ``floor`` is False.
    floor : bool
        Hold every covariance above the data's resolution (:func:`stgmm_lib.mixture.covariance_floor`).
    round_digits : int or None
        Significant digits the points are rounded to before fitting (``"previous"``: 6, the precision its
        trajectory table was stored at); None keeps them exact.
    summary : str
        One line on what the reading is.
    """

    name: str
    time_axis: str
    scaling: str
    resampling: str
    n_points: int = 100
    method: str = "variational"
    k_range: tuple[int, ...] = tuple(range(2, 31))
    criterion: str = "bic"
    fit_options: Mapping[str, Any] | tuple = ()
    floor: bool = True
    round_digits: int | None = None
    summary: str = ""

    def __post_init__(self) -> None:
        for value, allowed, what in ((self.time_axis, TIME_AXES, "time_axis"), (self.scaling, SCALINGS, "scaling"),
                                     (self.resampling, RESAMPLINGS, "resampling")):
            if value not in allowed:
                raise ValueError(f"reading {self.name!r}: {what} must be one of {', '.join(allowed)}, got {value!r}")
        if int(self.n_points) != self.n_points or self.n_points < 2:
            raise ValueError(f"reading {self.name!r}: n_points must be an integer >= 2, got {self.n_points}")
        if self.criterion not in ("bic", "aic"):
            raise ValueError(f"reading {self.name!r}: criterion must be 'bic' or 'aic', got {self.criterion!r}")
        ks = tuple(sorted({int(k) for k in self.k_range}))
        if not ks or ks[0] < 1:
            raise ValueError(f"reading {self.name!r}: k_range must hold K >= 1, got {self.k_range}")
        object.__setattr__(self, "k_range", ks)
        object.__setattr__(self, "fit_options", tuple(sorted(dict(self.fit_options).items())))  # hashable

    def replace(self, **changes: Any) -> "Reading":
        """A copy with some fields changed (e.g. ``k_range`` for quick mode)."""
        return dataclasses.replace(self, **changes)

    def for_mode(self, quick: bool) -> "Reading":
        """The reading as a run in quick mode fits it (K = 2..8), or unchanged in full mode."""
        return self.replace(k_range=tuple(range(2, 9))) if quick else self

    def gmm_options(self) -> dict:
        """Keyword arguments of :func:`stgmm_lib.mixture.fit_gmm` besides K range, criterion and seed (the time
        resolution of the floor is added per cell)."""
        return {**({} if self.floor else {"collapse_tol": 0.0}), **dict(self.fit_options)}

    def describe(self) -> dict:
        """The reading as JSON data (the provenance of its scores and part of every cache key)."""
        return {"name": self.name, "time_axis": self.time_axis, "scaling": self.scaling,
                "resampling": self.resampling, "n_points": int(self.n_points), "method": self.method,
                "k_range": list(self.k_range), "criterion": self.criterion, "fit_options": dict(self.fit_options),
                "floor": bool(self.floor),
                "round_digits": self.round_digits}

    def time_label(self) -> str:
        """Axis label of the reading's time axis, with its unit."""
        return {"subject": "time, adapted duration (s)", "normalised": "normalised time (0-1)",
                "target": "time, shared duration per target (s)"}[self.time_axis]

    def value_label(self, joint: str) -> str:
        """Axis label of a joint's angle on the reading's scale, with its unit."""
        return f"{joint} angle (deg)" if self.scaling == "none" else f"{joint} angle, scaled to [-1, 1] (eq. 3.3)"

    def label(self) -> str:
        """Short description: time axis, eq. 3.3 set, resampling."""
        time = {"subject": "own duration (s)", "normalised": "normalised time",
                "target": "shared duration per target (s)"}[self.time_axis]
        scale = {"trial": "eq. 3.3 per trial", "subject": "eq. 3.3 per subject", "cohort": "eq. 3.3 over the cohort",
                 "none": "degrees"}[self.scaling]
        points = f"{self.n_points} points" if self.resampling == "points" else "recording rate"
        return f"{time}, {scale}, {points}"


READINGS: dict[str, Reading] = {r.name: r for r in (
    Reading("cohort-scale", "normalised", "cohort", "rate",
            summary="normalised time shared by all subjects; eq. 3.3 with one min and max per joint and target over "
                    "the cohort; each trial resampled at the recording rate over the subject's adapted duration"),
    Reading("previous", "subject", "trial", "points", round_digits=6, fit_options={"backend": "numpy"},
            summary="the kit's earlier reading: each subject's own adapted duration (s), eq. 3.3 per trial, "
                    "100 points per trial, the numpy EM"),
    Reading("normalised-trial", "normalised", "trial", "points",
            summary="normalised time; eq. 3.3 per trial; 100 points per trial"),
    Reading("degrees", "normalised", "none", "rate",
            summary="normalised time; angles in degrees; recording rate over the adapted duration"),
    Reading("subject-scale", "normalised", "subject", "rate",
            summary="normalised time; eq. 3.3 per subject, joint and target; recording rate"),
    Reading("target-duration", "target", "cohort", "rate",
            summary="one shared duration per target (the subjects' mean movement time, s); eq. 3.3 over the "
                    "cohort; recording rate"),
)}
"""The named readings; the first is the default."""

DEFAULT_READING: Reading = next(iter(READINGS.values()))
"""The reading notebooks 04 and 05 use unless told otherwise."""


def get_reading(reading: "Reading | str | None") -> Reading:
    """The :class:`Reading` of a name in :data:`READINGS` (None: the default), or ``reading`` itself."""
    if reading is None:
        return DEFAULT_READING
    if isinstance(reading, Reading):
        return reading
    try:
        return READINGS[str(reading)]
    except KeyError:
        raise ValueError(f"unknown reading {reading!r}; the readings are {', '.join(READINGS)}") from None


# ------------------------------------------------------------------------------------------------- the points
def _trials(segments: pd.DataFrame) -> tuple[pd.DataFrame, list[tuple[tuple, np.ndarray, np.ndarray]]]:
    """The trial keys (one row per trial, in order of first appearance) and per trial its keys, sample times (s,
    from 0) and angles (n, 3) in EE, SA, SE order; a joint sampled at other instants than EE (another tracker) is
    interpolated onto EE's."""
    ids = segments.groupby(_TRIAL_KEYS, sort=False).ngroup().to_numpy()
    joint = segments["joint"].map({j: i for i, j in enumerate(_JOINTS)}).to_numpy()
    if np.isnan(joint.astype(float)).any():
        bad = segments["joint"][np.isnan(joint.astype(float))].iloc[0]
        raise ValueError(f"segments hold joint {bad!r}; the joints are {', '.join(_JOINTS)}")
    joint = joint.astype(int)
    order = np.lexsort((np.arange(len(ids)), joint, ids))
    ids, joint = ids[order], joint[order]
    times = segments["time_s"].to_numpy(float)[order]
    angles = segments["angle_deg"].to_numpy(float)[order]
    cell = ids * len(_JOINTS) + joint
    starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    ends = np.r_[starts[1:], len(cell)]
    keys = segments[_TRIAL_KEYS].iloc[order[starts[np.r_[True, ids[starts[1:]] != ids[starts[:-1]]]]]]
    runs: dict[int, dict[int, slice]] = {}
    for a, b in zip(starts, ends, strict=True):
        runs.setdefault(int(ids[a]), {})[int(joint[a])] = slice(a, b)
    out = []
    for trial_id, key in zip(sorted(runs), keys.itertuples(index=False, name=None), strict=True):
        by_joint = runs[trial_id]
        missing = [_JOINTS[j] for j in range(len(_JOINTS)) if j not in by_joint]
        if missing:
            raise ValueError(f"segments of subject {key[0]}, target {key[2]}, trial {key[3]} lack joint(s) "
                             f"{', '.join(missing)}")
        t = times[by_joint[0]]
        stacked = np.empty((t.size, len(_JOINTS)))
        for j, rows in sorted(by_joint.items()):
            tj = times[rows]
            stacked[:, j] = angles[rows] if tj.size == t.size and np.all(tj == t) else np.interp(t, tj, angles[rows])
        out.append((key, t - t[0], stacked))
    return keys.reset_index(drop=True), out


def _scale_bounds(trials: list, scaling: str) -> dict:
    """``(key) -> (min, max)`` arrays of shape (3,) of eq. 3.3 for the per-subject and per-cohort sets."""
    if scaling not in ("subject", "cohort"):
        return {}
    bounds: dict = {}
    for keys, _, angles in trials:  # keys: subject, group, target, trial, set, session
        key = (keys[0], keys[2]) if scaling == "subject" else keys[2]
        lo, hi = angles.min(axis=0), angles.max(axis=0)
        if key in bounds:
            lo, hi = np.minimum(bounds[key][0], lo), np.maximum(bounds[key][1], hi)
        bounds[key] = (lo, hi)
    return bounds


def _scaled(keys: tuple, angles: np.ndarray, reading: Reading, bounds: dict) -> np.ndarray:
    """The angles (n, 3) on the reading's scale (eq. 3.3: ``2 (x - min) / (max - min) - 1``)."""
    if reading.scaling == "none":
        return angles
    if reading.scaling == "trial":
        try:
            return np.stack([scale_to_unit(angles[:, j]) for j in range(angles.shape[1])], axis=1)
        except ValueError as err:
            raise ValueError(f"subject {keys[0]}, target {keys[2]}, trial {keys[3]}: {err}") from None
    lo, hi = bounds[(keys[0], keys[2]) if reading.scaling == "subject" else keys[2]]
    span = hi - lo
    if np.any(span == 0):
        raise ValueError(f"joint {_JOINTS[int(np.argmax(span == 0))]} is constant over the "
                         f"{reading.scaling} set of subject {keys[0]}, target {keys[2]}: eq. 3.3 is undefined")
    return 2.0 * (angles - lo) / span - 1.0


def _durations(trials: list) -> tuple[dict, dict, dict]:
    """Mean movement time (s) per (subject, target), its mean over subjects per target, and the median sampling
    rate (Hz) per (subject, target). The means are pandas' group means, as the batch took them."""
    table = pd.DataFrame([(keys[0], keys[2], float(t[-1]), 1.0 / float(np.median(np.diff(t))))
                          for keys, t, _ in trials], columns=["subject", "target", "duration", "rate"])
    by_cell = table.groupby(["subject", "target"], sort=False)
    mean_time = by_cell["duration"].mean()
    per_target = mean_time.groupby(level="target").mean()
    return mean_time.to_dict(), per_target.to_dict(), by_cell["rate"].median().to_dict()


def _rounded(values: np.ndarray, digits: int | None) -> np.ndarray:
    """``values`` rounded to ``digits`` significant digits as a decimal text of them reads back (None: as is)."""
    if digits is None:
        return values
    return np.array(list(map(float, map(f"{{:.{digits}g}}".format, values.tolist()))), dtype=float)


def prepare_points(segments: pd.DataFrame, reading: "Reading | str | None" = None) -> pd.DataFrame:
    """The points a reading models: every trial's angles scaled (eq. 3.3) and resampled (GRNN) on its time axis.

    Parameters
    ----------
    segments : pandas.DataFrame
        The segments table (:data:`SEGMENT_COLUMNS`; ``trunk_displacement_cm`` not needed): one row per sample of
        each analysed movement, from onset (``time_s`` 0) to offset, the three joints of a trial in rows of their own.
    reading : Reading, str or None
        A :class:`Reading` or a name in :data:`READINGS` (None: :data:`DEFAULT_READING`).

    Returns
    -------
    pandas.DataFrame
        :data:`POINT_COLUMNS`, trials in the order of ``segments``, joints EE, SA, SE, time increasing. ``time`` is
        ``t`` for a normalised axis and seconds otherwise; ``value`` is in [-1, 1] for eq. 3.3 and in degrees for
        ``scaling="none"``.

    Raises
    ------
    ValueError
        A trial lacks a joint, or an angle is constant over eq. 3.3's set (naming the subject, target and trial).
    """
    reading = get_reading(reading)
    missing = [c for c in SEGMENT_COLUMNS[:-1] if c not in segments.columns]
    if missing:
        raise ValueError(f"segments table lacks column(s) {', '.join(missing)}")
    if not len(segments):
        return pd.DataFrame(columns=list(POINT_COLUMNS))
    keys, trials = _trials(segments)
    bounds = _scale_bounds(trials, reading.scaling)
    mean_time, target_time, rates = _durations(trials)
    sizes, t_parts, time_parts, value_parts = [], [], [], []
    for key, t, angles in trials:
        cell = (key[0], key[2])
        n = reading.n_points if reading.resampling == "points" else max(2, int(round(mean_time[cell] * rates[cell])) + 1)
        grid = np.linspace(0.0, 1.0, n)
        values = grnn_resample(t / t[-1], _scaled(key, angles, reading, bounds), grid)  # (n, 3)
        duration = {"subject": mean_time[cell], "target": target_time[key[2]]}.get(reading.time_axis)
        sizes.append(n)
        t_parts.append(np.tile(grid, len(_JOINTS)))
        time_parts.append(np.tile(grid * duration if duration is not None else grid, len(_JOINTS)))
        value_parts.append(values.T.reshape(-1))
    repeat = np.asarray(sizes) * len(_JOINTS)
    points = keys.loc[keys.index.repeat(repeat)].reset_index(drop=True)
    points["joint"] = np.concatenate([np.repeat(_JOINTS, n) for n in sizes])
    for column, parts in (("t", t_parts), ("time", time_parts), ("value", value_parts)):
        points[column] = _rounded(np.concatenate(parts), reading.round_digits)
    return points[list(POINT_COLUMNS)]
