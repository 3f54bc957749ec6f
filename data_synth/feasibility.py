"""Which published shoulder cells of Table 1 the arm model can reach at all.

The calibration (:mod:`data_synth.calibrate`) fits the generator's parameters; when a cell stays outside its
tolerance, this module tells whether a better fit could reach it or whether no cohort of the arm model can. For every
subject of a group and every target it searches the final postures the arm model allows with the hand on the target:

* elbow swivel over the full circle (5 deg steps), the upper arm below the shoulder's horizontal plane
  (:data:`data_synth.movements.MIN_HUMERUS_DOWN`);
* elbow extension over the group's published mean +- 2 SD at that target (Table 1, 7 steps);
* forward trunk displacement 0-20 cm (the generator's range) and trunk rotation over the calibration's bounds
  (:data:`data_synth.calibrate.TRUNK_ROTATION_BOUNDS`);
* the grasp point within ``gap_cm`` of the target.

A subject's mean final angle over its trials lies between the smallest and largest angle of its reachable postures,
``[a_i, b_i]``. So the group mean of the subject means lies in ``[mean(a_i), mean(b_i)]``, and the SD over the ``n``
subjects (ddof 1) of values with mean ``m`` inside ``[a, b] = [min a_i, max b_i]`` is at most
``sqrt((b - m)(m - a) n / (n - 1))`` (Bhatia and Davis 2000), at most ``(b - a) / 2 * sqrt(n / (n - 1))`` for any
mean. The bounds are loose (every subject may sit at an extreme, the trials of a subject need not share a posture),
so a cell they exclude is out of reach of every parameter set, not only of the fit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from stgmm_lib.stroke import thesis_shoulder_angle

from .calibrate import TRUNK_ROTATION_BOUNDS, load_targets
from .cohort import cohort_draws
from .movements import MIN_HUMERUS_DOWN, TARGETS, place_targets
from .reaching import aim_shoulder

__all__ = ["bhatia_davis_sd", "reachable_angles", "shoulder_feasibility"]

MEASURES = {"SA FA": "shoulder_abduction", "SE FA": "shoulder_flexion"}
"""Table 1 shoulder measure -> the kit's joint coordinate it is the thesis's form of."""


def bhatia_davis_sd(low: float, high: float, mean: float, n: int) -> float:
    """Largest sample SD (ddof 1) of ``n`` values in ``[low, high]`` with the given mean (Bhatia and Davis 2000).

    Parameters
    ----------
    low, high : float
        Bounds of the values.
    mean : float
        Their mean; outside ``[low, high]`` no such values exist and the result is NaN.
    n : int
        Number of values (at least 2).
    """
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n}")
    if not low <= mean <= high:
        return float("nan")
    return float(np.sqrt((high - mean) * (mean - low) * n / (n - 1)))


def _posture_grid(group: str, target: str, elbow_mean: float, elbow_sd: float, span_sd: float
                  ) -> dict[str, np.ndarray]:
    swivel = np.arange(-180.0, 180.0, 5.0)
    elbow = np.clip(np.linspace(elbow_mean - span_sd * elbow_sd, elbow_mean + span_sd * elbow_sd, 7), 60.0, 172.0)
    trunk = np.linspace(0.0, 20.0, 9)
    rotation = np.linspace(*TRUNK_ROTATION_BOUNDS[target], 3)
    s, e, t, r = (a.ravel() for a in np.meshgrid(swivel, elbow, trunk, rotation, indexing="ij"))
    stroke = group == "stroke"
    n = len(s)
    return {"swivel": s, "elbow_extension": e, "trunk_flexion": np.degrees(np.arcsin(t / 35.0)),
            "trunk_rotation": r, "girdle_elevation": np.full(n, 5.0 if stroke else 2.0),
            "girdle_protraction": 3.0 + 0.3 * t, "pronation": np.full(n, 30.0 if stroke else 20.0),
            "wrist_flexion": np.full(n, 5.0 if stroke else -10.0), "wrist_abduction": np.full(n, 5.0)}


def reachable_angles(subject, target: str, *, elbow_mean: float, elbow_sd: float, gap_cm: float = 3.0,
                     lateral_cm: float | None = None, elbow_span_sd: float = 2.0) -> pd.DataFrame:
    """Thesis-form SA and SE (deg) of every grid posture of one subject that puts the hand on a target.

    Parameters
    ----------
    subject : data_synth.movements.Subject
    target : {"NC", "FC", "FCL", "FIL"}
    elbow_mean, elbow_sd : float
        Published elbow extension final angle of the subject's group at the target and its SD, deg.
    gap_cm : float
        Largest distance of the grasp point from the target, cm.
    lateral_cm : float, optional
        Distance of the lateral targets from the mid-sagittal plane, cm; default: the subject's own.
    elbow_span_sd : float
        Elbow angles searched: ``elbow_mean`` +- this many ``elbow_sd`` (0: the published mean only).

    Returns
    -------
    pandas.DataFrame
        One row per kept posture: ``swivel, elbow_extension, trunk_flexion, trunk_rotation`` (deg) and
        ``SA FA, SE FA`` (deg, thesis form).
    """
    grid = _posture_grid(subject.group, target, elbow_mean, elbow_sd, elbow_span_sd)
    swivel = grid.pop("swivel")
    targets = (subject.targets if lateral_cm is None
               else place_targets(subject.geometry, lateral_cm, stroke=subject.stroke))
    aim = aim_shoulder(subject.geometry, grid, np.tile(targets[target], (len(swivel), 1)), swivel, check=False)
    f, a = np.radians(aim["shoulder_flexion"]), np.radians(aim["shoulder_abduction"])
    down = np.where(np.cos(f) > 0, 1.0 / np.sqrt(1.0 + np.tan(f) ** 2 + np.tan(a) ** 2), -1.0)
    kept = (down >= MIN_HUMERUS_DOWN) & (np.abs(aim["reach_gap_cm"]) <= gap_cm)
    out = pd.DataFrame({"swivel": swivel, **{k: grid[k] for k in ("elbow_extension", "trunk_flexion",
                                                                   "trunk_rotation")}})
    for measure, coordinate in MEASURES.items():
        out[measure] = thesis_shoulder_angle(aim[coordinate])
    return out[kept].reset_index(drop=True)


def shoulder_feasibility(*, seed: int = 0, groups=("stroke", "control"), targets=TARGETS, gap_cm: float = 3.0,
                         lateral_cm: float | None = None, elbow_span_sd: float = 2.0) -> pd.DataFrame:
    """Bounds of the cohort's Table 1 shoulder cells over every posture the arm model allows (module docstring).

    Parameters
    ----------
    seed : int
        Cohort seed (subjects' arms and targets).
    groups, targets : sequences of str
        Cells to examine.
    gap_cm : float
        Largest distance of the grasp point from the target, cm.
    lateral_cm : float, optional
        Distance of the lateral targets from the mid-sagittal plane for every subject, cm (thesis 3.2.2: about
        20-30); default: the generator's (25 +- 3).
    elbow_span_sd : float
        Elbow angles searched: the published mean +- this many published SDs.

    Returns
    -------
    pandas.DataFrame
        One row per group, target and measure (SA FA, SE FA): the published ``mean, sd`` and their tolerances
        ``mean_tol, sd_tol``; ``low, high`` (smallest and largest reachable angle of any subject), ``mean_low,
        mean_high`` (range of the group mean), ``sd_max`` (largest SD for any mean), ``sd_max_in_band`` (largest SD
        with the mean inside its tolerance); ``mean_reachable``, ``sd_reachable`` (the SD cell alone) and
        ``both_reachable`` (mean and SD cells together).
    """
    published = load_targets().set_index(["measure", "group", "target", "statistic"]).sort_index()
    draws = cohort_draws(seed)
    rows = []
    for group in groups:
        subjects = [draws.subject(sid)[0] for sid, g in zip(draws.all_subjects["subject_id"],
                                                           draws.all_subjects["group"]) if g == group]
        for target in targets:
            elbow = published.loc[("EE FA", group, target)]["value"]
            ranges = []
            for subject in subjects:
                angles = reachable_angles(subject, target, elbow_mean=elbow["mean"], elbow_sd=elbow["SD"],
                                          gap_cm=gap_cm, lateral_cm=lateral_cm, elbow_span_sd=elbow_span_sd)
                ranges.append(angles[list(MEASURES)].agg(["min", "max"]))
            for measure in MEASURES:
                low = np.array([r.loc["min", measure] for r in ranges])
                high = np.array([r.loc["max", measure] for r in ranges])
                cell = published.loc[(measure, group, target)]
                mean, sd = cell.loc["mean", "value"], cell.loc["SD", "value"]
                mean_tol, sd_tol = cell.loc["mean", "tolerance"], cell.loc["SD", "tolerance"]
                a, b, n = float(np.nanmin(low)), float(np.nanmax(high)), len(subjects)
                # the bound is concave in the mean, largest at (a + b) / 2: take the band's point nearest to it
                band = (max(mean - mean_tol, low.mean()), min(mean + mean_tol, high.mean()))
                in_band = (bhatia_davis_sd(a, b, float(np.clip(0.5 * (a + b), *band)), n)
                           if band[0] <= band[1] else float("nan"))
                rows.append({"group": group, "target": target, "measure": measure, "mean": mean, "sd": sd,
                             "mean_tol": mean_tol, "sd_tol": sd_tol, "low": a, "high": b,
                             "mean_low": float(low.mean()), "mean_high": float(high.mean()),
                             "sd_max": bhatia_davis_sd(a, b, 0.5 * (a + b), n), "sd_max_in_band": in_band})
    table = pd.DataFrame(rows)
    table["mean_reachable"] = (table["mean_low"] <= table["mean"] + table["mean_tol"]) & (
        table["mean_high"] >= table["mean"] - table["mean_tol"])
    table["sd_reachable"] = table["sd_max"] >= table["sd"] - table["sd_tol"]
    table["both_reachable"] = table["mean_reachable"] & (table["sd_max_in_band"] >= table["sd"] - table["sd_tol"])
    return table
