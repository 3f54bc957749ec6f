"""Movement model of the synthetic ENHANCE cohort: subjects' arms, their movement styles and the reach of each trial.

Each of the 29 subjects of Table A1.1 gets an arm scaled to a stature drawn for its gender, targets on the table
placed for that arm (:func:`place_targets`) and standard-normal subject effects (:func:`subject_effects`). A trial's
final posture (:func:`final_postures`) combines, per joint, the group x target parameter of the generator, the subject
effect scaled by the group x target subject SD, the clinical effects of a subject with stroke (Biceps MAS, FMA) and a
trial-to-trial variation; the shoulder is then aimed so that the grasp point points at the target. The reach to that
posture (:func:`reach_plan`) is two overlapping minimum-jerk sub-movements with corrective sub-movements and, for a
spastic elbow flexor, the lag and catch of :func:`data_synth.reaching.elbow_extension_progress`.

The group x target parameters (:data:`PARAMETER_NAMES`) are not typed in here: they are fitted by
:mod:`data_synth.calibrate` to the published kinematics (Table 1, thesis 3.7) and stored in
``data_synth/cohort_parameters.csv``. Everything else (trial-to-trial SDs, clinical effects, the catch, the
corrections, the sub-movement timing) is a fixed assumption of the generator, documented in
``environment_docs/arm_model_and_angles.md``.

Random numbers come from streams keyed by (seed, subject, set, trial), so a trial's movement depends on the seed and
on nothing else: not on which other subjects or trials are written, and not on the parameter values (the draws are
standard normal and uniform variates that the parameters scale), which is what the calibration's common random
numbers need.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .arm_model import JOINT_COORDINATES, ArmGeometry, forward_kinematics
from .reaching import ReachPlan, aim_shoulder, caught_elbow_progress
from .replicate import subject_stream

__all__ = [
    "TARGETS",
    "GROUPS",
    "PARAMETER_NAMES",
    "PARAMETERS_FILE",
    "GeneratorParameters",
    "MAS_GRADES",
    "Subject",
    "SubjectStyle",
    "make_subject",
    "subject_effects",
    "subject_style",
    "posture_draws",
    "final_postures",
    "TrialDraws",
    "trial_draws",
    "mid_elbow",
    "elbow_at_stop",
    "shoulder_at_stop",
    "reach_plan",
]

TARGETS = ("NC", "FC", "FCL", "FIL")
"""Near centre, far centre, far contralateral, far ipsilateral."""

GROUPS = ("stroke", "control")

PARAMETER_NAMES: tuple[str, ...] = (
    "elbow_deg",
    "elbow_subject_sd_deg",
    "time_s",
    "time_subject_log_sd",
    "swivel_deg",
    "swivel_subject_sd_deg",
    "trunk_rotation_deg",
    "trunk_rotation_subject_sd_deg",
    "trunk_cm",
    "trunk_subject_sd_cm",
    "compensation_weight",
)
"""Generator parameters per group and target, fitted by :mod:`data_synth.calibrate`:

* ``elbow_deg``: planned final elbow extension (deg); a spastic catch can end a stroke reach before the elbow gets
  there (the 10 %-of-peak rule ends the movement when the shoulder and trunk stop during a long catch), so it lies
  above the angle measured at the offset;
* ``elbow_subject_sd_deg``: SD of the subject effect on it (deg);
* ``time_s``: movement time (s; the reach is scaled so that the 10 %-of-peak rule measures this time);
* ``time_subject_log_sd``: SD of the subject effect on the log movement time;
* ``swivel_deg``: elbow swivel, the angle of the elbow about the shoulder-target line, from below the line
  (0) toward lateral (90) and above (> 90) (deg);
* ``swivel_subject_sd_deg``: SD of the subject effect on it (deg);
* ``trunk_rotation_deg``: trunk axial rotation at the target, positive toward the recorded arm's side (deg);
* ``trunk_rotation_subject_sd_deg``: SD of the subject effect on it (deg);
* ``trunk_cm``: forward trunk (sternum) displacement at the target (cm);
* ``trunk_subject_sd_cm``: SD of the subject effect on it (cm; the thesis gives only group means: the spread is
  fitted with the shoulder angles, since leaning the trunk forward takes shoulder flexion off a reach);
* ``compensation_weight``: correlation (0..1) of a subject's trunk, elbow and swivel effects with its reliance on
  trunk compensation (subject effect ``compensation``, see :func:`subject_effects`): a subject who leans the trunk
  forward more also extends the elbow less and keeps the elbow lower (swivel toward below the shoulder-target line,
  the upper arm hanging), as the trunk takes over part of the reach from elbow extension and shoulder flexion after
  stroke (Cirstea and Levin 2000; Levin et al. 2002).
"""

PARAMETERS_FILE = Path(__file__).with_name("cohort_parameters.csv")
"""The fitted parameters shipped with the kit (columns ``group, target`` and :data:`PARAMETER_NAMES`)."""

MAS_GRADES = {"0": 0.0, "1": 1.0, "1+": 1.5, "2": 2.0, "3": 3.0, "4": 4.0}
"""Modified Ashworth grades as numbers (1+ = 1.5)."""

LATERAL_TARGET_CM = {"stroke": (22.0, 28.0), "control": (20.0, 23.0)}
"""Range (cm) of the FCL and FIL targets' distance from the mid-sagittal plane per group, each subject's drawn
uniformly from it. Thesis 3.2.2 places them about 20-30 cm from the plane, for a subject with stroke "depending on
and within reaching distance"; the controls' lie at the near end of that range, where their published shoulder
abduction at the far contralateral target (Table 1) is reachable."""
TABLE_GRASP_Z_CM = 2.0
"""Grasp height (global z, down): 2 cm above the table top, which lies 28 cm below the shoulder of the 170 cm
reference subject (a standard 73 cm table and 45 cm chair; the thesis does not give the table height)."""
NOMINAL_CONTROL_ELBOW_DEG = {"NC": 117.3, "FC": 138.0, "FCL": 110.1, "FIL": 110.1}
"""Table 1 control elbow final angles: a control's targets are placed where its nominal posture reaches."""
NOMINAL_STROKE_ELBOW_DEG = {"NC": 96.6, "FC": 106.2, "FCL": 106.1, "FIL": 107.8}
"""Table 1 stroke elbow final angles: the targets of a subject with stroke are placed within its reach (thesis 3.2.2,
"depending on and within reaching distance"), where its nominal posture reaches."""
CONTROL_TRUNK_CM = 2.0
"""The controls' forward trunk displacement in the nominal posture (the thesis gives only the stroke excess)."""
STROKE_EXTRA_TRUNK_CM = {"NC": 5.08, "FC": 6.35, "FCL": 6.35, "FIL": 6.35}
"""Thesis 3.7: the stroke group's forward trunk displacement beyond the controls' (nominal posture of the targets)."""

ELBOW_LOSS_PER_MAS_DEG = 4.0
ELBOW_GAIN_PER_FMA_DEG = 0.3
TIME_LOG_GAIN_PER_FMA = -0.012
SWIVEL_PER_MAS_DEG = 6.0
TRUNK_CM_PER_MAS = 1.0
# Spastic catch of the elbow extension (reaching.elbow_extension_progress), per Biceps MAS grade (absolute grade, so
# a subject with MAS 0 extends without a catch): its duration as a share of the extension, the delay of the extension
# onset after the other joints' (share of the movement) and the trial-to-trial SD of that delay, (1 + grade) times.
CATCH_HOLD_PER_MAS = 0.3
CATCH_DELAY_PER_MAS = 0.25
CATCH_DELAY_SD = 0.03
CATCH_DELAY_MAX = 0.45

TRIAL_SD = {
    "stroke": {"elbow": 6.0, "trunk": 1.2, "swivel": 8.0, "time": 0.14, "rotation": 1.0},
    "control": {"elbow": 4.0, "trunk": 0.5, "swivel": 4.0, "time": 0.07, "rotation": 1.0},
}
"""Trial-to-trial SDs (deg, cm; log time): subjects with stroke are more variable (thesis 3.7)."""

POSTURE_DRAWS = ("elbow", "trunk", "rotation", "girdle_elevation", "girdle_protraction", "pronation",
                 "wrist_flexion", "wrist_abduction", "swivel", "time")
"""Standard-normal draws of a trial's final posture and movement time, in the order of :func:`posture_draws`."""
SUBJECT_EFFECTS = ("time", "elbow", "trunk", "swivel", "rotation", "girdle", "rest_elbow", "compensation")
"""Standard-normal subject effects (:func:`subject_effects`)."""
TARGET_TIME_EFFECTS = tuple(f"time_{target}" for target in TARGETS)
"""Standard-normal subject x target effects on the log movement time (:func:`subject_effects`)."""
STYLE_EFFECTS = ("style_timing", "style_share", "style_flex")
"""Standard-normal subject effects on the coordination of a reach (:func:`subject_effects`): when the reach
sub-movement starts, how much of the shoulder's motion the raising sub-movement does, and how far the elbow flexes
while the arm is raised."""
STYLE_SD = {"timing": 0.05, "share": 0.10, "flex_deg": 8.0}
"""SDs of the coordination effects over subjects: of the raising sub-movement's share of the movement time (the
reach's shrinks by as much), of its share of the shoulder motion, and of its elbow flexion (deg; controls only). Healthy people
differ in how they coordinate a reach, not only in where it ends; these set how far apart two subjects' normalised
paths lie, which the between-subject KLD measures (``environment_docs/arm_model_and_angles.md``)."""
SHOULDER_SHARE_RANGE = (0.15, 0.45)
"""Limits of a subject's shoulder share of the raising sub-movement (see :data:`RAISE_SHOULDER_SHARE`)."""
TIME_TARGET_LOG_SD = 0.10
"""SD of a subject's own speed at one target relative to its other targets (log movement time): people are not
equally fast to every target. With it the subject x target means of movement time vary about their subject's mean by
about 10 %, so that the 0.03-0.12 s differences between Table 1's target means are not a target effect (thesis 3.7.2:
movement time has "only significant effect of the group type"; isochrony, 3.8)."""
COMPENSATED_EFFECTS = {"trunk": 1.0, "elbow": -1.0, "swivel": -1.0}
"""Subject effects that the ``compensation`` effect moves, with the sign of its share (more trunk, less elbow
extension, lower swivel)."""
N_PROTOCOL_SETS, N_PROTOCOL_TRIALS = 2, 40
MIN_HUMERUS_DOWN = 0.1
"""The upper arm stays below the shoulder's horizontal plane: its downward direction cosine is at least this."""
RAISE_SHOULDER_SHARE = 0.35
"""Share of the shoulder motion in the raising sub-movement (the reach does the rest). With a larger share the
forearm of a reach whose upper arm ends near the horizontal slows below 10 % of its peak speed between the two
sub-movements, and the 10 %-of-peak rule would end the movement there."""


# ------------------------------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class GeneratorParameters:
    """The fitted group x target parameters of the generator.

    Attributes
    ----------
    table : pandas.DataFrame
        Index (group, target) in :data:`GROUPS` x :data:`TARGETS` order, one column per name of
        :data:`PARAMETER_NAMES`.
    """

    table: pd.DataFrame

    def __post_init__(self) -> None:
        cells = pd.MultiIndex.from_product([GROUPS, TARGETS], names=["group", "target"])
        if not self.table.index.equals(cells) or list(self.table.columns) != list(PARAMETER_NAMES):
            raise ValueError("parameter table must have index (group, target) over "
                             f"{GROUPS} x {TARGETS} and the columns {PARAMETER_NAMES}")
        object.__setattr__(self, "_array", self.table.to_numpy(float))
        object.__setattr__(self, "_cell", {cell: i for i, cell in enumerate(cells)})

    @classmethod
    def load(cls, path: str | Path | None = None) -> "GeneratorParameters":
        """Read a parameter file (default: the kit's :data:`PARAMETERS_FILE`)."""
        path = Path(path) if path is not None else PARAMETERS_FILE
        table = pd.read_csv(path)
        missing = {"group", "target", *PARAMETER_NAMES} - set(table.columns)
        if missing:
            raise ValueError(f"{path}: missing columns {sorted(missing)}")
        table = table.set_index(["group", "target"]).reindex(
            pd.MultiIndex.from_product([GROUPS, TARGETS], names=["group", "target"]))
        if table[list(PARAMETER_NAMES)].isna().any().any():
            raise ValueError(f"{path}: needs one row per group ({', '.join(GROUPS)}) and target "
                             f"({', '.join(TARGETS)}) with every parameter")
        return cls(table[list(PARAMETER_NAMES)].astype(float))

    def save(self, path: str | Path) -> Path:
        """Write the parameters as CSV (atomically); returns the path."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        self.table.reset_index().to_csv(tmp, index=False, float_format="%.6g")
        tmp.replace(path)
        return path

    def values(self, group: str, targets, name: str) -> np.ndarray:
        """One parameter for a group at a sequence of targets, shape (len(targets),)."""
        rows = [self._cell[(group, t)] for t in targets]
        return self._array[rows, PARAMETER_NAMES.index(name)]

    def as_vector(self) -> np.ndarray:
        """All parameters, group-major then target then :data:`PARAMETER_NAMES` order."""
        return self._array.ravel().copy()

    def from_vector(self, vector: np.ndarray) -> "GeneratorParameters":
        """A copy with the values of :meth:`as_vector` replaced."""
        values = np.asarray(vector, dtype=float).reshape(self.table.shape)
        return GeneratorParameters(pd.DataFrame(values, index=self.table.index, columns=self.table.columns))


# ------------------------------------------------------------------------------------------------------- subjects
@dataclass(frozen=True)
class Subject:
    """One subject's arm and targets.

    Attributes
    ----------
    row : pandas.Series
        The subject's row of the subject table (``subject_id, group, affected_side, fma_arm56, mas_biceps, ...``).
    number : int
        0-based position in Table A1.1 (keys the random streams).
    seed : int
    geometry : ArmGeometry
        Right-arm geometry (a left arm is written mirrored).
    targets : dict of str -> ndarray, shape (3,)
        Right-arm target grasp points, cm, global frame.
    """

    row: pd.Series
    number: int
    seed: int
    geometry: ArmGeometry
    targets: dict[str, np.ndarray]

    @property
    def group(self) -> str:
        return str(self.row["group"])

    @property
    def stroke(self) -> bool:
        return self.group == "stroke"

    @property
    def side(self) -> str:
        return self.row["affected_side"] or "R"

    def rng(self, purpose: int, *keys: int) -> np.random.Generator:
        """A random stream for one purpose (and optionally one set and trial) of this subject."""
        return np.random.default_rng([self.seed, purpose, self.number, *keys])


def place_targets(geometry: ArmGeometry, lateral_cm: float, *, stroke: bool = False) -> dict[str, np.ndarray]:
    """Targets where the subject's nominal final posture (its group's Table 1 elbow angles and trunk displacement)
    grasps them at table height.

    NC and FC lie in the mid-sagittal plane, FCL and FIL ``lateral_cm`` to the contralateral and ipsilateral side;
    each is as far forward as the nominal arm reaches (see the documentation for the resulting distances).
    """
    out = {}
    for target, y in zip(TARGETS, (0.0, 0.0, -lateral_cm, lateral_cm)):
        trunk_cm = CONTROL_TRUNK_CM + (STROKE_EXTRA_TRUNK_CM[target] if stroke else 0.0)
        elbow = (NOMINAL_STROKE_ELBOW_DEG if stroke else NOMINAL_CONTROL_ELBOW_DEG)[target]
        posture = {"elbow_extension": elbow, "pronation": 20.0, "wrist_flexion": -10.0, "wrist_abduction": 5.0,
                   "trunk_flexion": float(np.degrees(np.arcsin(trunk_cm / 35.0))), "girdle_elevation": 2.0,
                   "girdle_protraction": 3.0}
        pose = forward_kinematics(geometry, posture)
        v = np.einsum("nji,nj->ni", pose.rotations[:, 2], pose.grasp - pose.centres["shoulder"])
        reach = float(np.linalg.norm(v))
        sh = pose.centres["shoulder"][0]
        horizontal = reach**2 - (y - sh[1]) ** 2 - (TABLE_GRASP_Z_CM - sh[2]) ** 2
        out[target] = np.array([sh[0] + np.sqrt(max(horizontal, 25.0)), y, TABLE_GRASP_Z_CM])
    return out


def make_subject(row: pd.Series, number: int, seed: int) -> Subject:
    """A subject's arm (stature drawn for the gender) and targets."""
    rng = np.random.default_rng(subject_stream(seed, 100, number))
    stature = rng.normal(174.0, 6.0) if row["gender"] == "M" else rng.normal(161.0, 6.0)
    geometry = ArmGeometry.for_stature(float(np.clip(stature, 148.0, 195.0)))
    targets = place_targets(geometry, rng.uniform(*LATERAL_TARGET_CM[row["group"]]), stroke=row["group"] == "stroke")
    return Subject(row, number, seed, geometry, targets)


def subject_effects(subjects_all: pd.DataFrame, seed: int) -> pd.DataFrame:
    """Standard-normal subject effects, standardised within each group of the full Table A1.1 cohort.

    Each effect has mean 0 and SD 1 (ddof = 1) over the group's subjects, whatever the seed, so that a parameter's
    group mean and subject SD are realised exactly in every cohort; drawing them for all 29 subjects at once keeps a
    subject's effects independent of the subset written. The effects of :data:`COMPENSATED_EFFECTS` are
    uncorrelated with ``compensation`` within each group, so that mixing them with it (:func:`final_postures`) keeps
    their SD at 1 and gives exactly the correlation asked for; the subject x target time effects
    (:data:`TARGET_TIME_EFFECTS`) are uncorrelated with ``time``, so their variance adds to the subject's.

    Returns
    -------
    pandas.DataFrame
        Index subject_id, columns :data:`SUBJECT_EFFECTS`, :data:`TARGET_TIME_EFFECTS` and :data:`STYLE_EFFECTS`.
    """
    rng = np.random.default_rng([seed, 5])
    independent = [name for name in SUBJECT_EFFECTS if name != "compensation"]
    z = pd.DataFrame(rng.normal(size=(len(subjects_all), len(independent))), columns=independent,
                     index=subjects_all["subject_id"].to_numpy())
    z["compensation"] = np.random.default_rng([seed, 6]).normal(size=len(subjects_all))
    z[list(TARGET_TIME_EFFECTS)] = np.random.default_rng([seed, 7]).normal(size=(len(subjects_all), len(TARGETS)))
    z[list(STYLE_EFFECTS)] = np.random.default_rng([seed, 8]).normal(size=(len(subjects_all), len(STYLE_EFFECTS)))
    groups = subjects_all["group"].to_numpy()
    z = z - z.groupby(groups).transform("mean")
    for group in np.unique(groups):
        rows = groups == group
        c = z.loc[rows, "compensation"].to_numpy()
        for name in COMPENSATED_EFFECTS:
            v = z.loc[rows, name].to_numpy()
            z.loc[rows, name] = v - (v @ c) / (c @ c) * c
        time = z.loc[rows, "time"].to_numpy()
        for name in TARGET_TIME_EFFECTS:  # uncorrelated with the subject's own speed: the variances add
            v = z.loc[rows, name].to_numpy()
            z.loc[rows, name] = v - (v @ time) / (time @ time) * time
    return z / z.groupby(groups).transform("std")


@dataclass(frozen=True)
class SubjectStyle:
    """Subject-level movement effects: standard-normal effects and the clinical offsets of a subject with stroke."""

    z: pd.Series  # subject effects (SUBJECT_EFFECTS)
    elbow_clinical_deg: float  # Biceps MAS (less extension) and FMA (more extension) effects
    time_clinical_log: float  # slower with lower FMA
    swivel_clinical_deg: float  # more elbow abduction with higher MAS
    trunk_clinical_cm: float  # more trunk with higher MAS
    girdle_elevation_deg: float
    rest_elbow_deg: float
    n_corrections: float  # mean number of corrective sub-movements
    biceps_mas: float = 0.0  # grade as a number; drives the spastic catch of the elbow extension


def subject_style(subject: Subject, z: pd.Series, mas_mean: float, fma_mean: float) -> SubjectStyle:
    """The style of one subject; MAS and FMA enter as deviations from the stroke group's means."""
    if not subject.stroke:
        return SubjectStyle(z=z, elbow_clinical_deg=0.0, time_clinical_log=0.0, swivel_clinical_deg=0.0,
                            trunk_clinical_cm=0.0, girdle_elevation_deg=float(2.0 + 1.0 * z["girdle"]),
                            rest_elbow_deg=float(170.0 + 2.5 * z["rest_elbow"]), n_corrections=0.0)
    grade = MAS_GRADES[subject.row["mas_biceps"]]
    mas = grade - mas_mean
    fma = float(subject.row["fma_arm56"]) - fma_mean
    return SubjectStyle(
        z=z,
        elbow_clinical_deg=float(-ELBOW_LOSS_PER_MAS_DEG * mas + ELBOW_GAIN_PER_FMA_DEG * fma),
        time_clinical_log=float(TIME_LOG_GAIN_PER_FMA * fma),
        swivel_clinical_deg=float(SWIVEL_PER_MAS_DEG * mas),
        trunk_clinical_cm=float(TRUNK_CM_PER_MAS * mas),
        girdle_elevation_deg=float(5.0 + 2.0 * mas + 1.5 * z["girdle"]),
        rest_elbow_deg=float(160.0 + 5.0 * z["rest_elbow"]),
        n_corrections=1.2 + 1.2 * max(mas, 0.0),
        biceps_mas=grade,
    )


# ------------------------------------------------------------------------------------------------------- trials
def posture_draws(subject: Subject) -> np.ndarray:
    """Standard-normal draws of every protocol trial's final posture, shape (2 sets, 40 trials, len(POSTURE_DRAWS))."""
    return subject.rng(600).standard_normal((N_PROTOCOL_SETS, N_PROTOCOL_TRIALS, len(POSTURE_DRAWS)))


def final_postures(params: GeneratorParameters, subject: Subject, style: SubjectStyle, targets,
                   draws: np.ndarray) -> dict[str, np.ndarray]:
    """Final joint coordinates (deg) and movement times (s) of M trials of one subject.

    Parameters
    ----------
    params : GeneratorParameters
    subject : Subject
    style : SubjectStyle
    targets : sequence of str, length M
    draws : ndarray, shape (M, len(POSTURE_DRAWS))
        The trials' rows of :func:`posture_draws`.

    Returns
    -------
    dict of str -> ndarray, shape (M,)
        Joint coordinates of :data:`data_synth.arm_model.JOINT_COORDINATES` (right arm), ``time_s`` (requested
        movement time), ``swivel_deg`` (after limiting, see below) and ``reach_gap_cm``.
    """
    g, z, sd = subject.group, style.z, TRIAL_SD[subject.group]
    d = {name: draws[:, i] for i, name in enumerate(POSTURE_DRAWS)}

    def param(name: str) -> np.ndarray:
        return params.values(g, targets, name)

    stroke = 1.0 if subject.stroke else 0.0
    weight = param("compensation_weight")
    mixed = {name: sign * weight * z["compensation"] + np.sqrt(1.0 - weight**2) * z[name]
             for name, sign in COMPENSATED_EFFECTS.items()}
    elbow = (param("elbow_deg") + param("elbow_subject_sd_deg") * mixed["elbow"] + style.elbow_clinical_deg
             + sd["elbow"] * d["elbow"])
    trunk_cm = np.maximum(0.0, param("trunk_cm") + param("trunk_subject_sd_cm") * mixed["trunk"]
                          + style.trunk_clinical_cm + sd["trunk"] * d["trunk"])
    final = {
        "trunk_flexion": np.degrees(np.arcsin(np.minimum(trunk_cm, 20.0) / 35.0)),
        "trunk_rotation": (param("trunk_rotation_deg") + param("trunk_rotation_subject_sd_deg") * z["rotation"]
                           + sd["rotation"] * d["rotation"]),
        "girdle_elevation": style.girdle_elevation_deg + 0.7 * d["girdle_elevation"],
        "girdle_protraction": 3.0 + 0.3 * trunk_cm + 1.0 * d["girdle_protraction"],
        "elbow_extension": np.clip(elbow, 60.0, 172.0),
        "pronation": 20.0 + 10.0 * stroke + 8.0 * d["pronation"],
        "wrist_flexion": -10.0 + 15.0 * stroke + 6.0 * d["wrist_flexion"],
        "wrist_abduction": 5.0 + 4.0 * d["wrist_abduction"],
    }
    swivel = (param("swivel_deg") + param("swivel_subject_sd_deg") * mixed["swivel"] + style.swivel_clinical_deg
              + sd["swivel"] * d["swivel"])
    target_cm = np.stack([subject.targets[t] for t in targets])
    aim, swivel = _aim_below_horizontal(subject.geometry, final, target_cm, swivel)
    final.update({k: aim[k] for k in ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation")})
    final["swivel_deg"] = swivel
    final["reach_gap_cm"] = aim["reach_gap_cm"]
    own_speed = np.array([z[f"time_{target}"] for target in targets], dtype=float)
    final["time_s"] = param("time_s") * np.exp(param("time_subject_log_sd") * z["time"] + TIME_TARGET_LOG_SD * own_speed
                                               + style.time_clinical_log + sd["time"] * d["time"])
    return final


def _humerus_down(aim: dict[str, np.ndarray]) -> np.ndarray:
    """Downward direction cosine of the upper arm of shoulder angles from :func:`aim_shoulder` (-1 where the upper
    arm points upward)."""
    f, a = np.radians(aim["shoulder_flexion"]), np.radians(aim["shoulder_abduction"])
    return np.where(np.cos(f) > 0, 1.0 / np.sqrt(1.0 + np.tan(f) ** 2 + np.tan(a) ** 2), -1.0)


def _aim_below_horizontal(geometry: ArmGeometry, posture: dict[str, np.ndarray], target_cm: np.ndarray,
                          swivel: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`aim_shoulder`, with each swivel shrunk toward 0 (by bisection) where it would lift the upper arm
    above the shoulder's horizontal plane (a raised elbow is limited by the shoulder's range)."""
    def posture_of(index: np.ndarray) -> dict[str, np.ndarray]:
        return {k: np.asarray(v)[index] for k, v in posture.items()}

    swivel = np.asarray(swivel, dtype=float).copy()
    aim = aim_shoulder(geometry, posture, target_cm, swivel, check=False)
    bad = _humerus_down(aim) < MIN_HUMERUS_DOWN
    if bad.any():
        lo, hi = np.zeros(bad.sum()), np.ones(bad.sum())
        index = np.flatnonzero(bad)
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            sub = aim_shoulder(geometry, posture_of(index), target_cm[index], swivel[index] * mid, check=False)
            ok = _humerus_down(sub) >= MIN_HUMERUS_DOWN
            lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
        swivel[index] *= lo
        aim = aim_shoulder(geometry, posture, target_cm, swivel, check=False)
    return aim, swivel


@dataclass(frozen=True)
class TrialDraws:
    """The random part of one trial's reach, drawn from the trial's own stream (independent of the parameters).

    Attributes
    ----------
    rest : dict of str -> float
        Joint coordinates at rest (deg).
    raise_flex_deg : float
        Elbow flexion of the raising sub-movement (deg).
    rest_s, hold_s, raise_fraction, reach_fraction, corrections, elbow_catch
        As :class:`data_synth.reaching.ReachPlan`.
    shoulder_share : float
        Share of the shoulder motion in the raising sub-movement (the subject's, :data:`STYLE_SD`).
    """

    rest: dict[str, float]
    raise_flex_deg: float
    rest_s: float
    hold_s: float
    raise_fraction: float
    reach_fraction: float
    corrections: tuple
    elbow_catch: tuple[float, float, float] | None
    shoulder_share: float = RAISE_SHOULDER_SHARE

    def elbow_at_stop(self, final_elbow_deg: np.ndarray) -> np.ndarray:
        """Elbow extension (deg) when the other joints stop, for final elbow angles ``final_elbow_deg`` (any shape):
        the final angle without a catch (see :func:`data_synth.reaching.elbow_when_others_stop`)."""
        return elbow_at_stop(self.rest["elbow_extension"], np.asarray(final_elbow_deg, dtype=float),
                             self.raise_flex_deg, self.stop_progress())

    def stop_progress(self) -> tuple[float, float]:
        """Progress ``(s1, s2)`` of the elbow's raising and reach sub-movements when the other joints stop
        (:func:`data_synth.reaching.caught_elbow_progress`; (1, 1) without a catch)."""
        if self.elbow_catch is None:
            return 1.0, 1.0
        s1, s2 = caught_elbow_progress(self.raise_fraction, self.reach_fraction, self.elbow_catch, np.array([1.0]))
        return float(s1[0]), float(s2[0])


def trial_draws(subject: Subject, style: SubjectStyle, rng: np.random.Generator, *,
                short_hold: bool) -> TrialDraws:
    """The random part of one trial's reach: ``rng`` is the trial's own stream; ``short_hold``: the experimenter
    noted that the subject did not wait after grasping."""
    stroke = subject.stroke
    rest = {
        "shoulder_flexion": rng.normal(3.0, 1.5),
        "shoulder_abduction": rng.normal(8.0, 1.5),
        "shoulder_rotation": rng.normal(0.0, 3.0),
        "elbow_extension": float(np.clip(style.rest_elbow_deg + rng.normal(0.0, 1.5), 140.0, 176.0)),
        "pronation": rng.normal(8.0 if stroke else 0.0, 3.0),
        "wrist_flexion": rng.normal(5.0 if stroke else 0.0, 3.0),
        "wrist_abduction": rng.normal(0.0, 2.0),
    }
    z = style.z
    # the subjects with stroke raise the arm in their flexor synergy, whose spread the calibration already holds: the
    # style's elbow flexion is the controls' (with it, the spread of the stroke group's final elbow angles shrinks
    # from Table 1's 15-17 deg to 12-14 deg, through the elbow at the stop of a caught reach)
    flex_offset = 0.0 if stroke else STYLE_SD["flex_deg"] * float(z["style_flex"])
    timing = STYLE_SD["timing"] * float(z["style_timing"])
    share = float(np.clip(RAISE_SHOULDER_SHARE + STYLE_SD["share"] * float(z["style_share"]),
                          *SHOULDER_SHARE_RANGE))
    raise_flex = float(rng.normal(22.0, 5.0) if stroke else rng.normal(18.0, 4.0)) + flex_offset
    return TrialDraws(
        rest=rest, raise_flex_deg=max(raise_flex, 0.0),
        rest_s=float(rng.uniform(0.6, 1.0)),
        hold_s=float(rng.uniform(0.12, 0.2) if short_hold else rng.uniform(0.7, 1.1)),
        raise_fraction=float(rng.uniform(0.47, 0.53) if stroke else rng.uniform(0.48, 0.54)) + timing,
        reach_fraction=float(rng.uniform(0.64, 0.7) if stroke else rng.uniform(0.66, 0.72)) - timing,
        corrections=_corrections(style, rng) if stroke else (),
        elbow_catch=_elbow_catch(style, rng) if stroke and style.biceps_mas > 0.0 else None,
        shoulder_share=share,
    )


def mid_elbow(rest_deg: np.ndarray | float, final_deg: np.ndarray | float,
              raise_flex_deg: np.ndarray | float) -> np.ndarray:
    """Elbow extension (deg) after the raising sub-movement: flexed by ``raise_flex_deg`` from the smaller of the
    rest and final angles, and at least 55 deg (array or scalar arguments)."""
    return np.maximum(55.0, np.minimum(rest_deg, final_deg) - raise_flex_deg)


def elbow_at_stop(rest_deg: np.ndarray | float, final_deg: np.ndarray | float, raise_flex_deg: np.ndarray | float,
                  progress) -> np.ndarray:
    """Elbow extension (deg) when the other joints stop under a catch, from the rest and final angles, the raising
    sub-movement's flexion and the elbow's progress ``(s1, s2)`` at that moment
    (:meth:`TrialDraws.stop_progress`); arrays broadcast (``progress`` (2,) or (2, M))."""
    s1, s2 = progress
    mid = mid_elbow(rest_deg, final_deg, raise_flex_deg)
    return rest_deg + (mid - rest_deg) * s1 + (final_deg - mid) * s2


def shoulder_at_stop(subject: Subject, posture: dict[str, np.ndarray], targets, elbow_deg: np.ndarray
                     ) -> dict[str, np.ndarray]:
    """Shoulder flexion, abduction and rotation (deg, shape (M,)) that point the hand at the targets with the elbow at
    ``elbow_deg`` (shape (M,)) and the rest of M final postures (:func:`final_postures`, with their ``swivel_deg``)
    kept: where the shoulder is when the other joints stop during a spastic catch."""
    at_stop = {k: np.asarray(posture[k], dtype=float) for k in JOINT_COORDINATES if k in posture}
    at_stop["elbow_extension"] = np.asarray(elbow_deg, dtype=float)
    target_cm = np.stack([subject.targets[t] for t in targets])
    aim, _ = _aim_below_horizontal(subject.geometry, at_stop, target_cm, np.asarray(posture["swivel_deg"], float))
    return {k: aim[k] for k in ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation")}


def reach_plan(subject: Subject, final: dict[str, float], draws: TrialDraws, *, target: str) -> ReachPlan:
    """The reach of one trial to a final posture (one trial's values of :func:`final_postures`) aimed at ``target``.

    Under a spastic catch the shoulder first goes where it points the hand at the target with the elbow angle of the
    moment the other joints stop (:func:`shoulder_at_stop`), then follows the completing extension to the final
    posture (``ReachPlan.shoulder_stop``).
    """
    posture = {k: float(v) for k, v in final.items() if k not in ("time_s", "swivel_deg", "reach_gap_cm")}
    rest = draws.rest
    stop = {}
    if draws.elbow_catch is not None:
        elbow = draws.elbow_at_stop(np.array([posture["elbow_extension"]]))
        stop = {k: float(v[0]) for k, v in shoulder_at_stop(
            subject, {k: np.array([v]) for k, v in final.items()}, [target], elbow).items()}
    mid = {k: rest.get(k, 0.0) + 0.3 * (posture[k] - rest.get(k, 0.0)) for k in posture}
    for k in ("shoulder_flexion", "shoulder_abduction", "shoulder_rotation", "girdle_elevation"):
        mid[k] = rest.get(k, 0.0) + draws.shoulder_share * (stop.get(k, posture[k]) - rest.get(k, 0.0))
    mid["elbow_extension"] = float(mid_elbow(rest["elbow_extension"], posture["elbow_extension"],
                                             draws.raise_flex_deg))
    mid["trunk_flexion"] = 0.25 * posture["trunk_flexion"]
    return ReachPlan(
        rest=rest, mid=mid, final=posture, duration_s=float(final["time_s"]) / 0.8, rest_s=draws.rest_s,
        hold_s=draws.hold_s, raise_fraction=draws.raise_fraction, reach_fraction=draws.reach_fraction,
        corrections=draws.corrections, elbow_catch=draws.elbow_catch, shoulder_stop=stop or None,
    )


def _corrections(style: SubjectStyle, rng: np.random.Generator) -> tuple:
    """Corrective sub-movements of a less smooth reach (Poisson number, mean growing with Biceps MAS)."""
    out = []
    for _ in range(rng.poisson(max(style.n_corrections, 0.2))):
        width = rng.uniform(0.08, 0.16)
        centre = rng.uniform(0.45 + width, 1.0 - width)
        amps = {"elbow_extension": rng.normal(0.0, 4.0), "shoulder_flexion": rng.normal(0.0, 3.0),
                "shoulder_abduction": rng.normal(0.0, 3.0)}
        out.append((centre, width, amps))
    return tuple(out)


def _elbow_catch(style: SubjectStyle, rng: np.random.Generator) -> tuple[float, float, float]:
    """(delay, level, hold) of the spastic catch of one reach (see ``reaching.ReachPlan.elbow_catch``)."""
    grade = style.biceps_mas
    delay = CATCH_DELAY_PER_MAS * grade + rng.normal(0.0, CATCH_DELAY_SD * (1.0 + grade))
    hold = CATCH_HOLD_PER_MAS * grade * float(np.exp(rng.normal(0.0, 0.25)))
    return float(np.clip(delay, 0.0, CATCH_DELAY_MAX)), float(rng.uniform(0.3, 0.6)), float(np.clip(hold, 0.0, 0.7))
