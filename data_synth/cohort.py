"""Synthetic ENHANCE cohort: G4 recordings of reach-to-grasp trials, calibration files and ground truth.

The 29 subjects of Table A1.1 (16 with stroke, 13 controls) each perform 2 sets of 40 seated reach-to-grasp trials
(10 per target NC, FC, FCL, FIL in a fixed random order; set order counter-balanced between subjects, thesis 3.2.3)
with the arm model of :mod:`data_synth.arm_model`. The written dataset follows the format real recordings use
(``environment_docs/data_format.md``)::

    <out_dir>/
        subjects.csv      subject_id, group, country, initials, age_years, gender, affected_side, fma_arm56,
                          mas_biceps, mas_triceps
        trials.csv        file (correct base name, no extension), subject_id, session, set, trial, target,
                          experimenter_excluded, reason
        recordings/       g4_CCNNnS<set>T<trial><SESSION>.csv (a few .xlsx), 120 Hz, time_s + M1..M5 x,y,z (cm),
                          azimuth, elevation, roll (deg); dropped samples all zero
        calibration/<subject_id>/  FEe, SPe, FEw, ABADw, ABADs, FEs, ROTs .csv and static_01 ... static_36 .csv
        ground_truth/     never read by the pipeline; for tests and notebooks only (see data_synth.ground_truth)

Calibration of the movement model (the generator's parameters, not outputs): group x target mean movement time and
elbow-extension final angle of Table 1, trunk use of 3.7 (stroke about 5.1 cm more than controls to NC and 6.35 cm
to the other targets), discard rates of 3.7 (controls 9 % with 0.7 % task failures, stroke 28 % with 15 %), G4
accuracy of Appendix A2 (0.08 in = 0.2 cm and 0.5 deg RMS) and the 15 % of subjects with file-name errors of 3.3.1.
The realised values are measured from the written data by the tests and by notebook 03.
"""

from __future__ import annotations

import hashlib
import os
import string
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from stgmm_lib.notebook import progress_bar

from .arm_model import SENSORS, ArmPose, forward_kinematics, mirror
from .movements import (
    MAS_GRADES,
    PARAMETERS_FILE,
    TARGETS,
    GeneratorParameters,
    Subject,
    SubjectStyle,
    final_postures,
    make_subject,
    posture_draws,
    reach_plan,
    subject_effects,
    trial_draws,
    subject_style,
)
from .reaching import FS_HZ, ReachPlan, reach_trajectory, segment_true, speed
from .replicate import replicate_subjects, subject_stream

__all__ = [
    "TARGETS",
    "CALIBRATION_MOVEMENTS",
    "N_STATIC_POSTURES",
    "RECORDING_COLUMNS",
    "ROW_FORMAT",
    "load_subject_table",
    "make_subjects",
    "generator_fingerprint",
    "write_cohort",
]

CALIBRATION_MOVEMENTS = ("FEe", "SPe", "FEw", "ABADw", "ABADs", "FEs", "ROTs")
"""Calibration movements of each session (thesis 3.2.3)."""

N_STATIC_POSTURES = 36
"""Static postures recorded for the joint-centre validation (Appendix A3)."""

RECORDING_COLUMNS: tuple[str, ...] = ("time_s",) + tuple(
    f"{m}_{c}" for m in SENSORS for c in ("x", "y", "z", "azimuth", "elevation", "roll")
)
"""Columns of a recording file."""

# Section 3.7: share of discarded trials and of task failures among all trials; the rest of the discards is split
# between experimenter notes (did not wait, target misplaced) and damaged files (assumption, see the docs).
DISCARD_RATE = {"control": 0.09, "stroke": 0.28}
TASK_FAILURE_RATE = {"control": 0.007, "stroke": 0.15}
DAMAGED_RATE = 0.04
NAME_ERROR_SHARE = 0.15  # thesis 3.3.1: about 15 % of the subjects
POSITION_NOISE_CM = 0.08 * 2.54  # Appendix A2: 0.08 in RMS
ORIENTATION_NOISE_DEG = 0.5  # Appendix A2
# Appendix A3.3: during SPe the forearm sensor moves only slightly; the calibration records a small effective range.
SPE_RANGE_DEG = 12.0
_MAX_DRAWS = 100_000  # bound of every rejection-sampling loop
_TASK_FAILURES = ("hand collided with the table", "task not completed")
_OTHER_EXCLUSIONS = ("did not wait after grasping the cone", "target misplaced")
_SUBJECT_TABLE = Path(__file__).with_name("table_A1_1_subjects.csv")
ROW_FORMAT = "%.6f" + (",%.3f,%.3f,%.3f,%.2f,%.2f,%.2f" * len(SENSORS))


def generator_fingerprint() -> str:
    """A hash of everything that shapes a written cohort besides the request (the generator's code, the subject
    table and the calibrated parameters), so that a cohort written by another version is never taken for this one's."""
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for name in ("arm_model.py", "reaching.py", "movements.py", "cohort.py", "replicate.py", _SUBJECT_TABLE.name,
                 PARAMETERS_FILE.name):
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    return digest.hexdigest()[:16]


# ------------------------------------------------------------------------------------------------------- subjects
def load_subject_table(path: str | os.PathLike | None = None) -> pd.DataFrame:
    """Table A1.1 as shipped with the kit (``subject_id, group, age_years, country, gender, affected_side,
    fma_arm56, mas_biceps``); MAS grades are kept as strings."""
    table = pd.read_csv(path or _SUBJECT_TABLE, dtype={"mas_biceps": str})
    return table


def _initials(rng: np.random.Generator, taken: set[str]) -> str:
    """Two capital letters of the forename and one lower-case letter of the surname, unique and at least two typing
    errors away from every initials already taken (so one typo can be repaired unambiguously)."""
    letters = string.ascii_uppercase
    for _ in range(_MAX_DRAWS):
        cand = rng.choice(list(letters)) + rng.choice(list(letters)) + rng.choice(list(letters)).lower()
        if all(sum(a.lower() != b.lower() for a, b in zip(cand, t, strict=True)) >= 2 for t in taken):
            return cand
    raise ValueError(f"no initials left that are two typing errors away from the {len(taken)} already taken "
                     f"(at most {26 ** 2} such initials exist): make a smaller cohort or fewer replicates")


def make_subjects(seed: int = 0, subject_ids: Sequence[str] | None = None, *, replicate: int = 1) -> pd.DataFrame:
    """The subject table of the synthetic cohort: Table A1.1 plus invented initials and Triceps MAS.

    Parameters
    ----------
    seed : int
        Seed of the invented columns.
    subject_ids : sequence of str, optional
        Subset of ``S01 ... S16, C01 ... C13`` (default: all 29; with ``replicate`` the new subjects' ids too).
    replicate : int
        Cohort size as a multiple of Table A1.1: the thesis subjects and new ones drawn from its distributions
        (:func:`data_synth.replicate.replicate_subjects`).

    Returns
    -------
    pandas.DataFrame
        Columns ``subject_id, group, country, initials, age_years, gender, affected_side, fma_arm56, mas_biceps,
        mas_triceps`` (MAS as grade strings; empty for controls; controls' ``affected_side`` empty too).
    """
    table = replicate_subjects(load_subject_table(), replicate, seed)
    rng = np.random.default_rng([seed, 1])
    taken: set[str] = set()
    initials, triceps = [], []
    for row in table.itertuples(index=False):
        initials.append(_initials(rng, taken))
        taken.add(initials[-1])
        if row.group == "stroke":
            grade = MAS_GRADES[row.mas_biceps]
            options = [g for g, v in MAS_GRADES.items() if v <= max(grade, 1.0) and v <= 2.0]
            triceps.append(str(rng.choice(options)))
        else:
            triceps.append("")
    table["initials"] = initials
    table["mas_triceps"] = triceps
    table["mas_biceps"] = table["mas_biceps"].fillna("")
    table["affected_side"] = table["affected_side"].fillna("")
    table["fma_arm56"] = table["fma_arm56"].astype("Int64")
    columns = ["subject_id", "group", "country", "initials", "age_years", "gender", "affected_side", "fma_arm56",
               "mas_biceps", "mas_triceps"]
    table = table[columns]
    if subject_ids is not None:
        wanted = list(subject_ids)
        unknown = sorted(set(wanted) - set(table["subject_id"]))
        if unknown:
            raise ValueError(f"unknown subject id(s) {', '.join(unknown)}; use S01-S16 or C01-C13 (Table A1.1)"
                             + (f" or the new subjects of replicate={replicate}" if replicate > 1 else ""))
        table = table[table["subject_id"].isin(wanted)]
    return table.reset_index(drop=True)


# ------------------------------------------------------------------------------------------------------- writing
def _euler(rotations: np.ndarray) -> np.ndarray:
    """G4 azimuth, elevation, roll (deg) of rotation matrices (..., 3, 3) (inverse of eq. 3.2)."""
    shape = rotations.shape[:-2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock of sensors whose X axis is vertical is harmless
        angles = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_euler("ZYX", degrees=True)
    return angles.reshape(shape + (3,))


def _sensor_table(time: np.ndarray, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(N, 31) array in :data:`RECORDING_COLUMNS` order."""
    block = np.concatenate([positions, _euler(rotations)], axis=2).reshape(len(time), -1)
    return np.column_stack([time, block])


@dataclass(frozen=True)
class _G4Errors:
    """Tracker errors of one session: a smooth field-distortion error plus a small white jitter.

    Electromagnetic trackers err mostly through distortions of the magnetic field by metal nearby: the error depends
    on where the sensor is, varies smoothly in space and is nearly constant while a sensor rests. It is modelled as
    a sum of random plane waves in space (wavelengths 40-120 cm) scaled to the static accuracy of Appendix A2
    (0.2 cm RMS per coordinate, 0.5 deg RMS per axis), plus a white jitter of 0.01 cm and 0.02 deg.
    """

    wavevectors: np.ndarray  # (K, 3), rad/cm
    phases: np.ndarray  # (K, 6)
    amplitudes: np.ndarray  # (K, 6): position x, y, z (cm), rotation vector x, y, z (deg)
    rng: np.random.Generator

    @classmethod
    def draw(cls, rng: np.random.Generator, n_waves: int = 8) -> "_G4Errors":
        directions = rng.normal(size=(n_waves, 3))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        wavelengths = rng.uniform(40.0, 120.0, n_waves)
        scale = np.sqrt(2.0 / n_waves) * np.array([POSITION_NOISE_CM] * 3 + [ORIENTATION_NOISE_DEG] * 3)
        return cls(directions * (2.0 * np.pi / wavelengths)[:, None], rng.uniform(0, 2 * np.pi, (n_waves, 6)),
                   np.broadcast_to(scale, (n_waves, 6)).copy(), rng)

    def apply(self, positions: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured positions (..., 3) and rotations (..., 3, 3) of true sensor poses."""
        arg = positions @ self.wavevectors.T  # (..., K)
        field = np.sum(self.amplitudes * np.sin(arg[..., :, None] + self.phases), axis=-2)  # (..., 6)
        p = positions + field[..., :3] + self.rng.normal(0.0, 0.01, positions.shape)
        rotvec = np.radians(field[..., 3:] + self.rng.normal(0.0, 0.02, positions.shape))
        delta = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_matrix().reshape(rotations.shape)
        return p, rotations @ delta


def _write_table(path: Path, data: np.ndarray, file_format: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if file_format == "xlsx":
        from openpyxl import Workbook

        book = Workbook(write_only=True)
        sheet = book.create_sheet("Sheet1")
        sheet.append(list(RECORDING_COLUMNS))
        for row in np.round(data, 4).tolist():
            sheet.append(row)
        book.save(path)
        return
    np.savetxt(path, data, fmt=ROW_FORMAT, header=",".join(RECORDING_COLUMNS), comments="")


def _drop_samples(rng: np.random.Generator, n: int, fraction: float) -> np.ndarray:
    """Mask of dropped samples: bursts of consecutive samples covering about ``fraction`` of n (never the first)."""
    mask = np.zeros(n, dtype=bool)
    target = min(int(round(fraction * n)), n - 1)  # the first sample is never dropped
    for _ in range(_MAX_DRAWS):
        if mask.sum() >= target:
            return mask
        length = int(rng.integers(2, max(3, min(40, target - mask.sum() + 2))))
        start = int(rng.integers(1, max(2, n - length)))
        mask[start : start + length] = True
    raise ValueError(f"could not drop {target} of {n} samples in bursts")


def _true_angles(pose_right: ArmPose, q: dict[str, np.ndarray]) -> np.ndarray:
    """Ground-truth angle table (N, 7) in ``stgmm_lib.stroke.kinematics.ANGLE_COLUMNS`` order, from the joint coordinates
    and (plane angle, trunk displacement) the true right-arm segment frames."""
    R = pose_right.rotations
    normal = np.cross(R[:, 1, :, 0], R[:, 2, :, 0])
    norm = np.linalg.norm(normal, axis=1)
    plane = np.degrees(np.arcsin(np.clip(np.sum(normal * -R[:, 4, :, 2], 1) / norm, -1, 1)))
    plane[180.0 - q["elbow_extension"] < 10.0] = np.nan
    sternum = pose_right.positions[:, 4]
    trunk = (sternum - sternum[0]) @ R[0, 4, :, 0]
    return np.column_stack([q["shoulder_flexion"], q["shoulder_abduction"], q["elbow_extension"],
                            q["wrist_flexion"], q["wrist_abduction"], plane, trunk])


def _simulate_trial(subject: Subject, plan: ReachPlan, time_s: float):
    """Right-arm pose, joint coordinates, true (onset, split, offset) frames and the movement duration (s).

    The duration is set so that the movement time measured by the 10 %-of-peak rule equals ``time_s``: the plan is
    simulated once, and its duration scaled by the ratio of the requested to the measured movement time (the rule's
    frames scale with the duration).
    """
    q = reach_trajectory(plan)
    pose = forward_kinematics(subject.geometry, q)
    m2 = speed(pose.positions[:, 1])
    onset, _, offset = segment_true(m2, speed(pose.positions[:, 2]))
    fraction = (offset - onset) / FS_HZ / plan.duration_s
    duration = time_s / fraction
    q = reach_trajectory(plan, duration_s=duration)
    pose = forward_kinematics(subject.geometry, q)
    frames = segment_true(speed(pose.positions[:, 1]), speed(pose.positions[:, 2]))
    return q, pose, frames, duration


# ------------------------------------------------------------------------------------------------------- names
def _canonical_stem(row: pd.Series, set_no: int, trial: int, session: str = "PRE") -> str:
    return f"g4_{row['country']}{row['initials']}S{set_no}T{trial}{session}"


def _name_error_plan(subjects_all: pd.DataFrame, seed: int) -> dict[str, tuple[str, int]]:
    """subject_id -> (error kind, affected set) for about 15 % of the full cohort (independent of subsets)."""
    rng = np.random.default_rng([seed, 2])
    n = max(1, int(round(NAME_ERROR_SHARE * len(subjects_all))))
    chosen = rng.choice(subjects_all["subject_id"].to_numpy(), size=n, replace=False)
    kinds = ("initials", "session", "separator", "case")
    return {sid: (kinds[i % len(kinds)], int(rng.integers(1, 3))) for i, sid in enumerate(sorted(chosen))}


def _typo(initials: str, rng: np.random.Generator, taken: set[str]) -> str:
    for _ in range(_MAX_DRAWS):
        pos = int(rng.integers(0, 2))
        letter = rng.choice(list(string.ascii_uppercase))
        wrong = initials[:pos] + letter + initials[pos + 1 :]
        if wrong != initials and wrong not in taken:
            return wrong
    raise ValueError(f"every one-letter typo of the initials {initials!r} is already taken")


def _erroneous_stem(row: pd.Series, set_no: int, trial: int, kind: str, rng: np.random.Generator,
                    wrong_initials: str) -> str:
    cc, ini = row["country"], row["initials"]
    if kind == "initials":
        return f"g4_{cc}{wrong_initials}S{set_no}T{trial}PRE"
    if kind == "session":
        return f"g4_{cc}{ini}S{set_no}T{trial}{rng.choice(['PER', 'PREE', 'POST', 'PR'])}"
    if kind == "separator":
        return rng.choice([f"g4-{cc}{ini}S{set_no}T{trial}PRE", f"g4__{cc}{ini}S{set_no}T{trial}PRE",
                           f"g4_{cc}_{ini}_S{set_no}T{trial}_PRE", f"g4 {cc}{ini}S{set_no}T{trial}PRE"])
    return rng.choice([f"G4_{cc}{ini}S{set_no}T{trial}PRE".upper(), f"g4_{cc}{ini}S{set_no}T{trial}PRE".lower()])


# ------------------------------------------------------------------------------------------------------- calibration
def _calibration_coordinates(movement: str, n: int) -> dict[str, np.ndarray]:
    t = np.arange(n) / FS_HZ
    phase = 0.5 - 0.5 * np.cos(2.0 * np.pi * t / (n / FS_HZ / 2.0))  # two cycles 0 -> 1 -> 0
    wave = np.sin(2.0 * np.pi * t / (n / FS_HZ / 2.0))
    q = {"shoulder_flexion": np.full(n, 5.0), "shoulder_abduction": np.full(n, 10.0),
         "elbow_extension": np.full(n, 170.0)}
    if movement == "FEe":
        q["elbow_extension"] = 170.0 - 110.0 * phase
    elif movement == "SPe":
        q["elbow_extension"] = np.full(n, 95.0)
        q["pronation"] = SPE_RANGE_DEG * wave
    elif movement in ("FEw", "ABADw"):
        q["elbow_extension"] = np.full(n, 100.0)
        q["wrist_flexion" if movement == "FEw" else "wrist_abduction"] = (45.0 if movement == "FEw" else 20.0) * wave
    elif movement == "ABADs":
        q["shoulder_abduction"] = 10.0 + 70.0 * phase
        q["girdle_elevation"] = 0.25 * (q["shoulder_abduction"] - 10.0)
    elif movement == "FEs":
        q["shoulder_flexion"] = 5.0 + 75.0 * phase
        q["girdle_protraction"] = 0.15 * (q["shoulder_flexion"] - 5.0)
    elif movement == "ROTs":
        q["elbow_extension"] = np.full(n, 90.0)
        q["shoulder_rotation"] = 40.0 * wave
        q["shoulder_abduction"] = np.full(n, 20.0)
    else:
        raise ValueError(f"unknown calibration movement {movement!r}; expected one of {', '.join(CALIBRATION_MOVEMENTS)}")
    return q


def _static_postures(rng: np.random.Generator) -> list[dict[str, float]]:
    out = []
    for flexion in (10.0, 40.0, 70.0):
        for abduction in (10.0, 40.0):
            for elbow in (90.0, 150.0):
                for pronation in (-30.0, 0.0, 30.0):
                    out.append({"shoulder_flexion": flexion, "shoulder_abduction": abduction,
                                "shoulder_rotation": rng.uniform(-20, 20), "elbow_extension": elbow,
                                "pronation": pronation, "wrist_flexion": rng.uniform(-20, 20),
                                "wrist_abduction": rng.uniform(-10, 10)})
    return out


def _record(session: "_Session", pose_right: ArmPose, time: np.ndarray, noise: bool) -> tuple[np.ndarray, ArmPose]:
    pose = mirror(pose_right) if session.subject.side == "L" else pose_right
    p, r = pose.positions, pose.rotations
    if noise:
        p, r = session.g4_errors.apply(p, r)
    return _sensor_table(time, p, r), pose


def _write_calibration(session: "_Session", folder: Path, noise: bool, movement_s: float, static_s: float,
                       seed: int) -> list[dict]:
    subject = session.subject
    truth = []
    sid = subject.row["subject_id"]
    for movement in CALIBRATION_MOVEMENTS:
        q = _calibration_coordinates(movement, int(movement_s * FS_HZ))
        pose = forward_kinematics(subject.geometry, q)
        data, _ = _record(session, pose, np.arange(len(q["elbow_extension"])) / FS_HZ, noise)
        _write_table(folder / f"{movement}.csv", data, "csv")
    n = int(static_s * FS_HZ)
    for i, posture in enumerate(_static_postures(np.random.default_rng(subject_stream(seed, 300, subject.number))), start=1):
        q = {k: np.full(n, v) for k, v in posture.items()}
        data, pose = _record(session, forward_kinematics(subject.geometry, q), np.arange(n) / FS_HZ, noise)
        _write_table(folder / f"static_{i:02d}.csv", data, "csv")
        for joint, centre in pose.centres.items():
            truth.append({"subject_id": sid, "posture": f"static_{i:02d}", "joint": joint,
                          "x": centre[0, 0], "y": centre[0, 1], "z": centre[0, 2]})
    return truth


def _joint_centre_truth(subject: Subject) -> list[dict]:
    """True joint centres in the parent (l) and child (c) sensor frames, pronation 0 (constant for wrist and
    shoulder; the elbow's c moves with pronation since the forearm turns about an axis off the flexion centre)."""
    pose = forward_kinematics(replace(subject.geometry, side=subject.side), {"elbow_extension": 120.0})
    rows = []
    index = {m: i for i, m in enumerate(SENSORS)}
    for joint, (parent, child) in {"wrist": ("M2", "M1"), "elbow": ("M3", "M2"), "shoulder": ("M4", "M3")}.items():
        centre = pose.centres[joint][0]
        row = {"subject_id": subject.row["subject_id"], "joint": joint, "parent": parent, "child": child}
        for name, sensor in (("l", parent), ("c", child)):
            k = index[sensor]
            local = pose.rotations[0, k].T @ (centre - pose.positions[0, k])
            row.update({f"{name}_x": local[0], f"{name}_y": local[1], f"{name}_z": local[2]})
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------------------- cohort
@dataclass(frozen=True)
class _Session:
    """One subject's recording session: the movement model's subject and style, and the tracker and file errors."""

    subject: Subject
    style: SubjectStyle
    noise_rng: np.random.Generator  # dropped samples, damaged files, file names
    g4_errors: _G4Errors  # tracker errors of the session


@dataclass(frozen=True)
class CohortDraws:
    """Cohort-wide draws of one seed, made for the full Table A1.1 cohort whatever the subset written."""

    seed: int
    all_subjects: pd.DataFrame  # make_subjects(seed)
    mas_mean: float  # the stroke group's mean Biceps MAS grade
    fma_mean: float  # the stroke group's mean FMA
    effects: pd.DataFrame  # subject effects (data_synth.movements.subject_effects)
    sequences: list[np.ndarray]  # the two fixed random target orders of a set (thesis 3.2.3)

    def subject(self, subject_id: str) -> tuple[Subject, SubjectStyle]:
        """The movement model of one subject: arm and targets, and style."""
        row = self.all_subjects.set_index("subject_id", drop=False).loc[subject_id]
        number = int(np.flatnonzero(self.all_subjects["subject_id"].to_numpy() == subject_id)[0])
        subject = make_subject(row, number, self.seed)
        return subject, subject_style(subject, self.effects.loc[subject_id], self.mas_mean, self.fma_mean)

    def trials(self, subject: Subject, *, n_sets: int = 2, trials_per_target: int = 10) -> list[tuple[int, int, str]]:
        """(set, trial, target) of a subject's trials in recording order (:func:`protocol_trials`)."""
        return protocol_trials(subject.number, self.sequences, n_sets=n_sets, trials_per_target=trials_per_target)


def cohort_draws(seed: int, replicate: int = 1) -> CohortDraws:
    """The cohort-wide draws of a seed: subject table (``replicate`` times Table A1.1), subject effects and target
    orders."""
    all_subjects = make_subjects(seed, replicate=replicate)
    strokes = all_subjects[all_subjects["group"] == "stroke"]
    order_rng = np.random.default_rng([seed, 3])
    return CohortDraws(
        seed=seed, all_subjects=all_subjects,
        mas_mean=float(np.mean([MAS_GRADES[m] for m in strokes["mas_biceps"]])),
        fma_mean=float(strokes["fma_arm56"].astype(float).mean()),
        effects=subject_effects(all_subjects, seed),
        sequences=[order_rng.permutation(np.repeat(np.arange(4), 10)) for _ in range(2)])


@dataclass
class _CohortPlan:
    """What a cohort write shares between its subjects: the request, cohort-wide draws and the growing tables."""

    out: Path
    params: GeneratorParameters
    draws: CohortDraws
    noise: bool
    file_format: str
    trials_per_target: int
    n_sets: int
    name_errors: dict[str, tuple[str, int]]
    xlsx_slots: set[int]  # running trial numbers written as .xlsx
    taken_initials: set[str]
    counter: int = 0  # running trial number
    tables: dict[str, list[dict]] = field(default_factory=lambda: {
        name: [] for name in ("trials", "truth", "file_names", "static_centres", "joint_centres", "targets")})

    @property
    def seed(self) -> int:
        return self.draws.seed


def _plan_cohort(out: Path, table: pd.DataFrame, params: GeneratorParameters, *, seed: int, noise: bool,
                 file_format: str, trials_per_target: int, n_sets: int, n_xlsx: int,
                 replicate: int = 1) -> _CohortPlan:
    """Cohort-wide draws: subject effects, file-name errors, target orders and the ``.xlsx`` trial slots."""
    draws = cohort_draws(seed, replicate)
    xlsx_rng = np.random.default_rng([seed, 4])
    n_trials_total = len(table) * n_sets * 4 * trials_per_target
    xlsx_slots = set(xlsx_rng.choice(n_trials_total, size=min(n_xlsx, n_trials_total), replace=False)) \
        if (noise and file_format == "csv") else set()
    return _CohortPlan(
        out=out, params=params, draws=draws, noise=noise, file_format=file_format,
        trials_per_target=trials_per_target, n_sets=n_sets,
        name_errors=_name_error_plan(draws.all_subjects, seed) if noise else {},
        xlsx_slots=xlsx_slots, taken_initials=set(draws.all_subjects["initials"]))


def exclusion_reason(group: str, rng: np.random.Generator) -> str:
    """The experimenter's note on a trial (empty: kept), drawn at the discard rates of thesis 3.7."""
    u = rng.random()
    failure = TASK_FAILURE_RATE[group]
    other = DISCARD_RATE[group] - failure - DAMAGED_RATE
    if u < failure:
        return str(rng.choice(_TASK_FAILURES))
    if u < failure + other:
        return str(rng.choice(_OTHER_EXCLUSIONS))
    return ""


def protocol_trials(number: int, sequences: list[np.ndarray], *, n_sets: int = 2,
                    trials_per_target: int = 10) -> list[tuple[int, int, str]]:
    """(set, trial, target) of a subject's trials in recording order: the two fixed target orders of thesis 3.2.3,
    their order counter-balanced between subjects (by Table A1.1 position ``number``), the first
    ``trials_per_target`` trials to each target of each set."""
    order = (sequences[0], sequences[1]) if number % 2 == 0 else (sequences[1], sequences[0])
    out = []
    for set_no in range(1, n_sets + 1):
        seq = order[set_no - 1]
        kept = np.concatenate([np.flatnonzero(seq == k)[:trials_per_target] for k in range(4)])
        out += [(set_no, int(i) + 1, TARGETS[seq[i]]) for i in np.sort(kept)]
    return out


def _dropped_mask(session: _Session, n: int, reason: str, noise: bool) -> tuple[np.ndarray, bool]:
    """Dropped samples of one recording and whether the file is damaged (more than 10 % dropped)."""
    if not noise:
        return np.zeros(n, dtype=bool), False
    group = session.subject.group
    failure = TASK_FAILURE_RATE[group]
    other = DISCARD_RATE[group] - failure - DAMAGED_RATE
    rng = session.noise_rng
    damaged = not reason and rng.random() < DAMAGED_RATE / (1 - failure - other)
    if damaged:
        return _drop_samples(rng, n, rng.uniform(0.12, 0.35)), True
    if rng.random() < 0.3:
        return _drop_samples(rng, n, rng.uniform(0.003, 0.03)), False
    return np.zeros(n, dtype=bool), False


def _disk_stem(plan: _CohortPlan, row: pd.Series, set_no: int, trial: int, wrong_initials: str,
               rng: np.random.Generator) -> tuple[str, str]:
    """The file's base name on disk and the kind of name error ("" when the name is correct)."""
    stem = _canonical_stem(row, set_no, trial)
    error_kind, error_set = plan.name_errors.get(row["subject_id"], (None, 0))
    if not error_kind or set_no != error_set:
        return stem, ""
    if error_kind == "initials" and trial == 3:
        return f"g4_{row['country']}{row['initials']}S{set_no}TPRE", "missing trial number"
    if error_kind == "initials" and trial == 17:
        return f"g4_{row['country']}S{set_no}T{trial}PRE", "missing initials"
    return _erroneous_stem(row, set_no, trial, error_kind, rng, wrong_initials), error_kind


def simulate_reach(subject: Subject, style: SubjectStyle, final: dict[str, float], set_no: int, trial: int,
                   target: str):
    """The experimenter's note and the simulated reach of one trial to its final posture.

    Returns
    -------
    reason : str
    plan : ReachPlan
    q, pose_right, frames, duration
        As :func:`_simulate_trial`: joint coordinates, right-arm pose, true (onset, split, offset), duration (s).
    """
    reason = exclusion_reason(subject.group, subject.rng(700, set_no, trial))
    draws = trial_draws(subject, style, subject.rng(500, set_no, trial), short_hold=reason.startswith("did not wait"))
    plan = reach_plan(subject, final, draws, target=target)
    return (reason, plan, *_simulate_trial(subject, plan, final["time_s"]))


def _write_trial(plan: _CohortPlan, session: _Session, set_no: int, trial: int, target: str,
                 final: dict[str, float], wrong_initials: str) -> np.ndarray:
    """Simulate, record and write one trial; append its rows to the tables. Returns its true angles (N, 8)."""
    subject = session.subject
    row = subject.row
    reason, reach, q, pose_right, (onset, split, offset), duration = simulate_reach(
        subject, session.style, final, set_no, trial, target)
    n = pose_right.positions.shape[0]
    time = np.arange(n) / FS_HZ
    data, _ = _record(session, pose_right, time, plan.noise)
    dropped, damaged = _dropped_mask(session, n, reason, plan.noise)
    data[dropped, 1:] = 0.0
    ext = ".xlsx" if (plan.file_format == "xlsx" or plan.counter in plan.xlsx_slots) else ".csv"
    stem = _canonical_stem(row, set_no, trial)
    disk_stem, kind = _disk_stem(plan, row, set_no, trial, wrong_initials, session.noise_rng)
    _write_table(plan.out / "recordings" / f"{disk_stem}{ext}", data, "xlsx" if ext == ".xlsx" else "csv")
    plan.counter += 1
    angles = np.column_stack([time, _true_angles(pose_right, q)]).astype(np.float32)
    plan.tables["trials"].append({"file": stem, "subject_id": row["subject_id"], "session": "PRE", "set": set_no,
                                  "trial": trial, "target": target, "experimenter_excluded": bool(reason),
                                  "reason": reason})
    plan.tables["truth"].append({
        "file": stem, "disk_file": disk_stem + ext, "subject_id": row["subject_id"], "group": row["group"],
        "target": target, "set": set_no, "trial": trial, "n_frames": n,
        "onset_frame": onset, "split_frame": split, "offset_frame": offset,
        "movement_time_s": (offset - onset) / FS_HZ, "planned_duration_s": duration,
        "elbow_extension_fa": q["elbow_extension"][offset],
        "shoulder_abduction_fa": q["shoulder_abduction"][offset],
        "shoulder_flexion_fa": q["shoulder_flexion"][offset],
        "trunk_displacement_fa_cm": angles[offset, 7],
        "faulty_fraction": float(dropped.mean()), "damaged": bool(damaged),
        "experimenter_excluded": bool(reason), "n_corrections": len(reach.corrections),
        "endpoint_error_cm": float(np.linalg.norm(pose_right.grasp[-1] - subject.targets[target])),
    })
    if disk_stem != stem:
        plan.tables["file_names"].append({
            "disk_file": disk_stem + ext, "file": stem, "subject_id": row["subject_id"], "error": kind,
            "repairable": kind in ("initials", "session", "separator", "case")})
    return angles


def subject_finals(params: GeneratorParameters, subject: Subject, style: SubjectStyle,
                   trials: list[tuple[int, int, str]]) -> list[dict[str, float]]:
    """Final postures and movement times of a subject's trials (see :func:`data_synth.movements.final_postures`)."""
    draws = posture_draws(subject)
    index = np.array([(s - 1, t - 1) for s, t, _ in trials])
    finals = final_postures(params, subject, style, [target for _, _, target in trials],
                            draws[index[:, 0], index[:, 1]])
    return [{k: float(v[i]) for k, v in finals.items()} for i in range(len(trials))]


def _write_subject(plan: _CohortPlan, row: pd.Series, calibrate: bool, calibration_movement_s: float,
                   static_s: float, bar) -> None:
    """All trials of one subject (target order of thesis 3.2.3), its true angles and its calibration files."""
    subject, style = plan.draws.subject(row["subject_id"])
    number = subject.number
    session = _Session(subject, style, np.random.default_rng(subject_stream(plan.seed, 200, number)),
                       _G4Errors.draw(np.random.default_rng(subject_stream(plan.seed, 400, number))))
    wrong_initials = _typo(row["initials"], session.noise_rng, plan.taken_initials)
    trials = plan.draws.trials(subject, n_sets=plan.n_sets, trials_per_target=plan.trials_per_target)
    true_angles = {}
    for (set_no, trial, target), final in zip(trials, subject_finals(plan.params, subject, style, trials)):
        true_angles[_canonical_stem(row, set_no, trial)] = _write_trial(
            plan, session, set_no, trial, target, final, wrong_initials)
        bar.update()
    np.savez(plan.out / "ground_truth" / "angles" / f"{row['subject_id']}.npz", **true_angles)
    if calibrate:
        plan.tables["static_centres"] += _write_calibration(
            session, plan.out / "calibration" / row["subject_id"], plan.noise, calibration_movement_s, static_s,
            plan.seed)
        plan.tables["joint_centres"] += _joint_centre_truth(subject)
    sign = 1.0 if subject.side == "R" else -1.0
    plan.tables["targets"] += [{"subject_id": row["subject_id"], "target": t, "x": v[0], "y": sign * v[1], "z": v[2]}
                               for t, v in subject.targets.items()]


def _write_tables(plan: _CohortPlan, table: pd.DataFrame) -> None:
    """``subjects.csv``, ``trials.csv`` and the ground-truth tables."""
    out, gt_dir, rows = plan.out, plan.out / "ground_truth", plan.tables
    table.to_csv(out / "subjects.csv", index=False)
    pd.DataFrame(rows["trials"]).to_csv(out / "trials.csv", index=False)
    pd.DataFrame(rows["truth"]).to_csv(gt_dir / "trials.csv", index=False, float_format="%.5g")
    pd.DataFrame(rows["file_names"], columns=["disk_file", "file", "subject_id", "error", "repairable"]).to_csv(
        gt_dir / "file_names.csv", index=False)
    pd.DataFrame(rows["static_centres"], columns=["subject_id", "posture", "joint", "x", "y", "z"]).to_csv(
        gt_dir / "static_centres.csv", index=False, float_format="%.4f")
    pd.DataFrame(rows["joint_centres"]).to_csv(gt_dir / "joint_centres.csv", index=False, float_format="%.4f")
    pd.DataFrame(rows["targets"]).to_csv(gt_dir / "targets.csv", index=False, float_format="%.3f")


def write_cohort(
    out_dir: str | os.PathLike,
    *,
    seed: int = 0,
    subjects: Iterable[str] | None = None,
    noise: bool = True,
    file_format: str = "csv",
    trials_per_target: int = 10,
    n_sets: int = 2,
    calibration: bool | Iterable[str] = True,
    n_xlsx: int = 4,
    calibration_movement_s: float = 6.0,
    static_s: float = 1.0,
    parameters: GeneratorParameters | str | os.PathLike | None = None,
    replicate: int = 1,
    progress: bool = True,
) -> Path:
    """Write a synthetic ENHANCE dataset (recordings, calibration, subject and trial tables, ground truth).

    Parameters
    ----------
    out_dir : path-like
        Dataset folder (created; existing files of the same names are overwritten).
    seed : int
        Seed; a subject's data depend only on the seed and the subject, not on which other subjects are written.
    subjects : iterable of str, optional
        Subject ids of Table A1.1 (default all 29).
    noise : bool
        Add G4 tracker errors (0.2 cm, 0.5 deg RMS; a smooth field-distortion error plus jitter), dropped samples,
        damaged files, file-name errors and ``.xlsx`` files; ``False`` writes the same movements exactly, as ``.csv``
        with valid names (for tests of the angle computations). Experimenter exclusions are part of the protocol and
        written either way.
    file_format : {"csv", "xlsx"}
        Format of the recordings; with ``"csv"`` still ``n_xlsx`` trial files are written as ``.xlsx``, as in a real
        dataset that mixes both.
    trials_per_target : int
        Trials per target and set (10 in the protocol).
    n_sets : int
        Sets per subject (2 in the protocol).
    calibration : bool or iterable of str
        Write the calibration files for all subjects (True), none (False) or the listed subject ids.
    n_xlsx : int
        Number of trial files written as ``.xlsx`` when ``file_format == "csv"``.
    calibration_movement_s, static_s : float
        Duration of each calibration movement (two cycles) and of each static posture, s.
    parameters : GeneratorParameters or path-like, optional
        The generator's group x target parameters (default: the calibrated ones shipped with the kit,
        ``data_synth/cohort_parameters.csv``; see :mod:`data_synth.calibrate`).
    replicate : int
        Cohort size as a multiple of Table A1.1 (see :mod:`data_synth.replicate`); 1 writes the thesis cohort.
    progress : bool
        Show a progress bar.

    Returns
    -------
    pathlib.Path
        ``out_dir``.
    """
    if file_format not in ("csv", "xlsx"):
        raise ValueError(f"file_format must be 'csv' or 'xlsx', got {file_format!r}")
    if not 1 <= trials_per_target <= 10 or not 1 <= n_sets <= 2:
        raise ValueError("trials_per_target must lie in 1..10 and n_sets in 1..2 (protocol: 10 and 2)")
    out = Path(out_dir)
    for d in (out / "recordings", out / "ground_truth" / "angles", out / "calibration"):
        d.mkdir(parents=True, exist_ok=True)
    table = make_subjects(seed, None if subjects is None else list(subjects), replicate=replicate)
    params = parameters if isinstance(parameters, GeneratorParameters) else GeneratorParameters.load(parameters)
    plan = _plan_cohort(out, table, params, seed=seed, noise=noise, file_format=file_format,
                        trials_per_target=trials_per_target, n_sets=n_sets, n_xlsx=n_xlsx, replicate=replicate)
    cal_ids = set(table["subject_id"]) if calibration is True else set() if calibration is False else set(calibration)
    n_trials_total = len(table) * n_sets * 4 * trials_per_target
    with progress_bar(total=n_trials_total, desc="synthetic cohort", disable=not progress, leave=False,
                      mininterval=10.0) as bar:
        for _, row in table.iterrows():
            _write_subject(plan, row, row["subject_id"] in cal_ids, calibration_movement_s, static_s, bar)
    _write_tables(plan, table)
    return out
