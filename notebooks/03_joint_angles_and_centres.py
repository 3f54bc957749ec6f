# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 - Joint angles and joint centres (thesis 3.4, Appendices A3-A4)
#
# Each G4 sensor gives a position (cm) and an orientation (azimuth, elevation, roll); eq. 3.2 turns the orientation
# into a rotation matrix whose columns are the sensor axes. From the sensor axes, `stgmm_lib.stroke.kinematics.joint_angles`
# computes the angles of Table A4.1 (shoulder flexion = the chapter-3 SE, shoulder abduction = SA, elbow
# extension = EE with 180 deg = straight arm, wrist flexion and abduction, the plane angle) and the forward trunk
# displacement. `stgmm_lib.stroke.joint_centers` estimates the wrist, elbow and shoulder centres from the calibration
# movements by the least-squares method of O'Brien et al. (1999) and reproduces the layout of Table A3.1.
#
# With `data_dir = None` the notebook uses the synthetic cohort under `out_dir/data/synthetic_cohort/` (written by
# notebook 02 or here), whose `ground_truth/` folder lets us measure the errors of both steps. Frames and angle
# definitions: `environment_docs/arm_model_and_angles.md`.
#
# **How to read it.** Three methods are written out in a few lines of numpy and checked against the library on the
# same recordings before the library runs them on the cohort: the rotation of eq. 3.2, two joint angles from two
# sensor frames, and the least-squares joint centre of Appendix A3. The equations are given as the kit implements
# them, with the errata of the printed ones (eq. A3.4, Table A3.1). "Try it" boxes say which parameter or
# line to change and what you will see; the three graded exercises (shoulder abduction, eq. A3.4, the GRNN) follow
# the kit's nbgrader format (`environment_docs/exercises.md`).

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort
calibration_subject = "C01"  # subject whose calibration files give Table A3.1 (the thesis used one control)
angle_trials_per_subject = 20  # trials per subject in the joint-angle error table (quick mode: 3)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from scipy.spatial.transform import Rotation

from data_synth.cohort import write_cohort
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.stroke import (
    ANGLE_COLUMNS,
    CALIBRATION_FOR_JOINT,
    CENTRE_SENSORS,
    DEFAULT_READING,
    QUICK_SUBJECTS,
    calibrate_joint_centres,
    centre_positions,
    fill_dropped,
    grnn_resample,
    joint_angles,
    load_recording,
    lowpass,
    plot_angles_against_truth,
    plot_centre_per_posture,
    plot_scaling_steps,
    plot_sensor_frames,
    plot_trajectories,
    prepare_points,
    reach_speeds,
    read_dataset_tables,
    rotation_zyx,
    scale_to_unit,
    segment_reach,
    sensor_poses,
    solve_joint_center,
    static_posture_errors,
    table_a3_1,
)
from stgmm_lib.thesis import centre_error_printed, load_reference, totals_below_coordinates
from stgmm_lib.workflow import load_or_process, synthetic_dataset

ctx = setup_notebook("03_joint_angles_and_centres", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
pd.set_option("display.width", 140)
if ctx.quick:
    angle_trials_per_subject = min(angle_trials_per_subject, 3)

if ctx.data_dir is None:
    dataset = synthetic_dataset(
        ctx.out_dir, seed=ctx.seed, subjects=list(QUICK_SUBJECTS) if ctx.quick else None, progress=not ctx.quick
    )
    data_source = "synthetic"
else:
    dataset = ctx.data_dir
    data_source = "user"
synthetic = (dataset / "ground_truth").is_dir()  # only synthetic datasets carry their ground truth
subjects, trials = read_dataset_tables(dataset)
if synthetic:
    from data_synth.ground_truth import angle_errors, read_trials, true_angles

    truth = read_trials(dataset)
    disk_name = dict(zip(truth["file"].str.replace(r"\.(csv|xlsx)$", "", regex=True), truth["disk_file"]))


def recording_path(stem: str):
    """The recording of a trials.csv base name (for the synthetic cohort, the possibly mis-named file on disk)."""
    if synthetic:
        return dataset / "recordings" / disk_name[stem]
    candidates = [dataset / "recordings" / f"{stem}{ext}" for ext in (".csv", ".xlsx")]
    return next((p for p in candidates if p.is_file()), candidates[0])


print(f"{len(subjects)} subjects, {len(trials)} trials")

# %% [markdown]
# > **Try it.** Set `calibration_subject = "S05"` (a subject with stroke; any subject with a folder under
# > `calibration/` works) and run the notebook: Table A3.1 is then computed from S05's calibration. The wrist,
# > elbow and shoulder totals move from 0.32, 1.16 and 0.13 cm (C01) to 0.24, 1.04 and 0.10 cm, and the distances
# > from the true centres from 0.22, 3.74 and 0.39 cm to 0.29, 3.02 and 0.60 cm. The elbow is the worst joint for
# > either subject, and in the cohort table at the end of section 3 its mean error is about ten times the wrist's
# > and the shoulder's: the thesis's finding is not a property of one subject.

# %% [markdown]
# ## 1. Sensor frames (eqs. 3.1-3.2)
#
# Sensors (thesis 3.2.2): M1 index MCP, M2 dorsal forearm, M3 lateral upper arm, M4 acromion, M5 sternum. Each
# reports its position $p$ (cm) and its orientation as azimuth $a$, elevation $e$ and roll $r$ (deg). Eq. 3.2 turns
# the three angles into a rotation, the Tait-Bryan z-y-x sequence of the G4 manual:
#
# $$R_{zyx}(a, e, r) = R_z(a)\,R_y(e)\,R_x(r) = \begin{pmatrix}
#   \cos a \cos e & \cos a \sin e \sin r - \sin a \cos r & \cos a \sin e \cos r + \sin a \sin r
#   \\ \sin a \cos e & \cos a \cos r + \sin a \sin e \sin r & \sin a \sin e \cos r - \cos a \sin r
#   \\ -\sin e & \cos e \sin r & \cos e \cos r \end{pmatrix} .$$
#
# Its columns are the sensor's axes $X, Y, Z$ written in the global (G4 source) frame. With the position, eq. 3.1
# builds the homogeneous transformation of each sensor $M_i$:
#
# $$T_0^{M_i} = \begin{pmatrix} R_{zyx}(a_i, e_i, r_i) & p_i \\ 0\ 0\ 0 & 1 \end{pmatrix}, \qquad
#   \begin{pmatrix} x_0 \\ 1 \end{pmatrix} = T_0^{M_i} \begin{pmatrix} x_{M_i} \\ 1 \end{pmatrix} .$$
#
# Read as a map of coordinates, $T_0^{M_i}$ takes a point given in the sensor's frame to global coordinates, because
# the columns of $R$ are the sensor axes in global coordinates; this is the usual meaning of "the transformation from
# frame 0 to frame $M_i$" in robotics (the pose of $M_i$ in frame 0), although the thesis's sentence "to transform
# from the global task coordinate system to the sensor coordinate system" reads the other way round. The inverse,
# $\left(R^\top, -R^\top p_i\right)$, maps global coordinates into the sensor frame. Both directions are used below:
# the angles compare sensor axes in the global frame, and the joint centres need one sensor's position in another's
# frame, $R_j^\top (p_i - p_j)$.
#
# ### Eq. 3.2 written out

# %%
def rotation_eq_3_2(a, e, r):
    """R = Rz(a) Ry(e) Rx(r) for azimuth, elevation and roll in degrees (one sample)."""
    a, e, r = np.radians([a, e, r])
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[np.cos(e), 0.0, np.sin(e)], [0.0, 1.0, 0.0], [-np.sin(e), 0.0, np.cos(e)]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(r), -np.sin(r)], [0.0, np.sin(r), np.cos(r)]])
    return Rz @ Ry @ Rx


# %% [markdown]
# The check, on every sensor of the first sample of a control's reach (below), against the library's `rotation_zyx`
# and against SciPy's `Rotation.from_euler("ZYX", ...)` (capital letters: intrinsic rotations, about the axes as they
# turn, which is the same as the extrinsic product $R_z R_y R_x$ above). The last line places the forearm sensor in
# the frame of the upper-arm sensor with the inverse transformation: it lies along $-X_{M3}$, i.e. distally, as the
# axis convention below says.


# %%
def example_file(group: str) -> tuple[pd.Series, object, object]:
    """First trial of the group that is not excluded, has no dropped samples and segments: row, recording, segments."""
    ids = set(subjects.loc[subjects["group"] == group, "subject_id"])
    for row in trials[trials["subject_id"].isin(ids) & ~trials["experimenter_excluded"]].itertuples():
        try:
            rec = fill_dropped(load_recording(recording_path(row.file)))
            seg = segment_reach(*reach_speeds(rec).T)
        except ValueError:
            continue
        if rec.dropped.mean() == 0:
            return pd.Series(row._asdict()), rec, seg
    raise ValueError(f"no usable {group} trial")


control_row, control_rec, control_seg = example_file("control")
stroke_row, stroke_rec, stroke_seg = example_file("stroke")
for sensor, (a, e, r) in enumerate(control_rec.orientations[0]):
    mine = rotation_eq_3_2(a, e, r)
    assert np.allclose(mine, rotation_zyx(a, e, r)), f"M{sensor + 1}: differs from rotation_zyx"
    assert np.allclose(mine, Rotation.from_euler("ZYX", [a, e, r], degrees=True).as_matrix()), f"M{sensor + 1}: scipy"
R3 = rotation_eq_3_2(*control_rec.orientations[0, 2])
m2_in_m3 = R3.T @ (control_rec.positions[0, 1] - control_rec.positions[0, 2])

# %%
# NBVAL_CHECK_OUTPUT
print("eq. 3.2 = rotation_zyx = scipy ZYX on all 5 sensors; det R =", round(float(np.linalg.det(R3)), 6))
print(f"M2 in the frame of M3 (cm): {np.round(m2_in_m3, 1)}")

# %% [markdown]
# > **Try it.** In the check, change `"ZYX"` to `"zyx"`. In SciPy lower case means extrinsic rotations, about the
# > fixed global axes in the order z, y, x, which multiplies the same three rotations in the opposite order. The
# > assert now fails at M1: on this sample the matrices of M1, M2 and M3 differ by up to 1.91, 1.95 and 1.14 in an
# > entry, those of M4 and M5 by less than 0.001, because their three angles are all within a degree of zero, where
# > the order hardly matters. A wrong convention can therefore hide on a sensor that happens to sit near the
# > reference orientation: a check with a loose tolerance, or on such a sensor alone, would pass.

# %% [markdown]
# The angle definitions of Table A4.1 assume the sensor X axis along the segment (M3 pointing up the humerus, M2 and
# M1 pointing distally), Z out of the skin (lateral for M3, dorsal for M2 and M1) and, for M5, X forward, Y to the
# right, Z down. The figure draws X red, Y green, Z blue at rest and at the end of a reach (movement offset); the
# G4 frame has Z pointing down, so the plot shows height as -Z.

# %%
fig = plt.figure(figsize=(11, 5))
for i, (frame, title) in enumerate(((0, "rest"), (control_seg.offset, "movement offset"))):
    ax = fig.add_subplot(1, 2, i + 1, projection="3d")
    plot_sensor_frames(ax, control_rec.positions[frame], control_rec.orientations[frame])
    ax.set_title(f"{control_row['subject_id']} {control_row['target']}: {title}")
    ax.view_init(elev=15, azim=-60)
fig.tight_layout()
ctx.save_figure(fig, "figure_4", caption="Sensor locations and sensor frames (X red, Y green, Z blue) at rest and at "
                "the end of a reach; dashed line M5-M4-M3-M2-M1.")
plt.show()

# %% [markdown]
# ## 2. Joint angles (Table A4.1)
#
# The three angles chapter 3 analyses use only the X axes of M2 and M3 and the frame of M5. The elbow extension
# (EE) is the angle between the upper-arm and forearm axes, 180 deg when the arm is straight:
#
# $$\theta_\mathrm{EE} = \arccos\left(X_{M3} \cdot X_{M2}\right) .$$
#
# The shoulder angles project the humerus on two planes of the trunk. Write the humerus direction, pointing to the
# elbow, in sternum coordinates, $d = -R_{M5}^\top X_{M3}$ (components forward, right, down). Then the shoulder
# flexion (the SE of chapter 3) is its angle in the sagittal plane and the abduction (SA) its angle in the frontal
# plane, both 0 with the arm hanging:
#
# $$\theta_\mathrm{SE} = \operatorname{atan2}(d_x, d_z), \qquad \theta_\mathrm{SA} = \operatorname{atan2}(d_y, d_z) .$$
#
# These are the kit's reading of Table A4.1 ("angle between $X_{M3}$ and $X_{M5}$ in the M5 XZ plane ... fix to 0
# when the arm points down"), planar projection angles rather than the ISB's Y-X-Y sequence; the differences and
# the other angles are in `environment_docs/arm_model_and_angles.md`. A left arm is mirrored into a right one
# first ($y \to -y$), which leaves EE and SE unchanged and flips the sign of $d_y$.
#
# ### EE and SE written out

# %%
def elbow_and_shoulder_flexion(orientations):
    """EE and SE (deg) per sample from orientations (N, 5, 3) of a right arm: eqs. above, numpy only."""
    R = np.array([[rotation_eq_3_2(*sample[m]) for m in (1, 2, 4)] for sample in orientations])  # M2, M3, M5
    x2, x3, R5 = R[:, 0, :, 0], R[:, 1, :, 0], R[:, 2]
    ee = np.degrees(np.arccos(np.clip(np.sum(x3 * x2, axis=1), -1.0, 1.0)))
    d = -np.einsum("nji,nj->ni", R5, x3)  # the humerus towards the elbow, in sternum axes
    se = np.degrees(np.arctan2(d[:, 0], d[:, 2]))
    return ee, se


# %% [markdown]
# The check against the library's `joint_angles` on every sample of the control's trial and of a stroke trial:

# %%
try_orientations = control_rec.orientations.copy()
# Try it: try_orientations[:, 2, 2] += 30 (M3 roll), or try_orientations[:, 2, 1] += 10 (M3 elevation)
ee_mine, se_mine = elbow_and_shoulder_flexion(try_orientations)
ee_ref, se_ref = elbow_and_shoulder_flexion(control_rec.orientations)
for label, rec in (("control", control_rec), ("stroke", stroke_rec)):
    library = joint_angles(rec, side="R")
    ee, se = elbow_and_shoulder_flexion(rec.orientations)
    assert np.allclose(ee, library["elbow_extension"]) and np.allclose(se, library["shoulder_flexion"]), label

# %%
# NBVAL_CHECK_OUTPUT
print(f"EE and SE equal joint_angles on {len(control_rec.time) + len(stroke_rec.time)} samples of 2 trials")
print(f"changed orientations: EE moves by up to {np.abs(ee_mine - ee_ref).max():.2f} deg, "
      f"SE by up to {np.abs(se_mine - se_ref).max():.2f} deg")

# %% [markdown]
# > **Try it.** In the cell before last, add 30 deg to the roll of M3 (`try_orientations[:, 2, 2] += 30`) and run
# > both cells: EE and SE do not move at all (0.00 deg). Roll is the first rotation of eq. 3.2, about the sensor's own
# > X axis, so it leaves $X_{M3}$, the only axis of M3 these angles use, where it was: a sensor strapped to the arm
# > may sit at any roll. Then add 10 deg to the elevation instead (`try_orientations[:, 2, 1] += 10`): that tilts
# > $X_{M3}$ itself, and EE moves by up to 8.23 deg and SE by up to 9.98 deg over the trial.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex03_shoulder_abduction_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): shoulder abduction
#
# Write `shoulder_abduction(R_sternum, R_upper_arm)`. It takes the rotations of M5 and M3, two arrays of shape
# (N, 3, 3) whose columns are the sensor axes in global coordinates (eq. 3.2), and returns the shoulder abduction
# $\theta_\mathrm{SA} = \operatorname{atan2}(d_y, d_z)$ of a right arm in degrees, shape (N,), with
# $d = -R_{M5}^\top X_{M3}$ as above. Use numpy only (`np.einsum` or a loop over the samples). The cell after yours
# checks two postures you can work out by hand first, the arm hanging (0 deg) and the arm raised sideways to the
# horizontal (90 deg), then compares your function with the library's `joint_angles` on the control's and the
# stroke trial.
#
# <details><summary>Hint</summary>
#
# $X_{M3}$ is the first column of each upper-arm rotation, `R_upper_arm[:, :, 0]`, shape (N, 3). Multiplying by
# $R_{M5}^\top$ sample by sample is `np.einsum("nji,nj->ni", R_sternum, x)` (the index order `ji` is the
# transpose). Then $d_y$ and $d_z$ are columns 1 and 2 of $d$; `np.degrees(np.arctan2(d_y, d_z))`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex03_shoulder_abduction", "locked": false, "schema_version": 3, "solution": true, "task": false}
def shoulder_abduction(R_sternum, R_upper_arm):
    """Shoulder abduction (deg), shape (N,), of a right arm from the M5 and M3 rotations (N, 3, 3)."""
    ### BEGIN SOLUTION
    humerus = -np.einsum("nji,nj->ni", R_sternum, R_upper_arm[:, :, 0])
    return np.degrees(np.arctan2(humerus[:, 1], humerus[:, 2]))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex03_shoulder_abduction_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    trunk = np.diag([1.0, 1.0, 1.0])[None]  # M5 axes = global axes: X forward, Y right, Z down
    hanging = np.array([[[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]])  # X_M3 points up (-Z): the arm hangs
    sideways = np.array([[[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]])  # X_M3 points to the left (-Y): arm raised to the right
    angle = shoulder_abduction(trunk, hanging)
    assert np.shape(angle) == (1,), f"one posture gives {np.shape(angle)} values: return one angle per sample, shape (N,)"
    assert np.allclose(angle, 0.0), (
        f"the hanging arm must give 0 deg, yours {angle[0]:.1f}: d = -R_M5ᵀ X_M3 is the first column of R_M3 (the "
        "sensor's X axis), turned into sternum coordinates and negated")
    angle = shoulder_abduction(trunk, sideways)
    assert np.allclose(angle, 90.0), (
        f"the arm raised sideways must give 90 deg, yours {angle[0]:.1f}: check atan2(d_y, d_z) (y first) and degrees")
    for label, rec in (("control", control_rec), ("stroke", stroke_rec)):
        R_all = rotation_zyx(rec.orientations[..., 0], rec.orientations[..., 1], rec.orientations[..., 2])
        mine = shoulder_abduction(R_all[:, 4], R_all[:, 2])
        assert np.shape(mine) == (len(rec.time),), f"{label}: {len(rec.time)} samples give {np.shape(mine)} angles"
        assert np.allclose(mine, joint_angles(rec, side="R")["shoulder_abduction"]), (
            f"{label} trial: differs from joint_angles; the two postures pass, so look at the transpose: with N "
            "samples R_M5ᵀ must be taken per sample (einsum 'nji,nj->ni')")
    print("shoulder_abduction matches joint_angles on 2 trials and the two postures worked out by hand")

# %% [markdown]
# ### The library on the cohort, against the ground truth
#
# The synthetic cohort is driven by joint coordinates defined so that the Table A4.1 definitions recover them from
# exact sensor data; the differences below come from the G4 tracker errors (0.2 cm, 0.5 deg RMS per axis, Appendix
# A2; modelled as a smooth field-distortion error plus a small jitter) and the file round trip. The no-noise column
# regenerates two subjects without tracker errors, and the angles then agree to rounding: the definitions and their
# implementation are exact, and what remains is the tracker.

# %%
if synthetic:
    examples = {f"{row['subject_id']} ({row['target']})": (joint_angles(rec),
                                                         true_angles(dataset, row["subject_id"], row["file"]))
                for row, rec in ((control_row, control_rec), (stroke_row, stroke_rec))}
    fig = plot_angles_against_truth(examples, ("elbow_extension", "shoulder_abduction", "shoulder_flexion"))
    ctx.save_figure(fig, "joint_angles_vs_truth", caption="Joint angles computed from the G4 files versus the "
                    "ground truth, a control (top) and a subject with stroke (bottom).")
    plt.show()

# %% [markdown]
# What to look for: the elbow extension lies on the truth in both trials, and the stroke subject's shoulder angles
# stay within one to two degrees of it. The control's shoulder flexion is shifted by about a degree over the whole
# trial, and its shoulder abduction by about 2 deg at rest and about 4 deg after the reach, where it is also visibly
# noisy: the arm then points forward (flexion above 80 deg), and the abduction's frontal-plane projection magnifies
# the tracker error (see the table below). The shift is the smooth part of the simulated tracker error (a field
# distortion that changes slowly with position), which a low-pass filter cannot remove; the jitter is small except
# where the projection magnifies it.

# %%
# NBVAL_CHECK_OUTPUT
if synthetic:
    exact_dir = write_cohort(ctx.data_out / "synthetic_exact", seed=ctx.seed, subjects=["S05", "C01"], noise=False,
                             trials_per_target=2, n_sets=1, calibration=False, progress=False)
    errors = {"No noise": angle_errors(exact_dir),
              "G4 noise": angle_errors(dataset, trials_per_subject=angle_trials_per_subject)}
    rms = pd.DataFrame({k: np.sqrt((e[list(ANGLE_COLUMNS)] ** 2).mean()) for k, e in errors.items()})
    rms.index = [c + (" [cm]" if c.endswith("_cm") else " [deg]") for c in rms.index]
    rms.columns = [f"{k} RMS error (n={len(errors[k])} trials)" for k in errors]
    ctx.save_table(rms.round(3), "joint_angle_rms", caption="RMS difference between joint angles computed from "
                   "the G4 files and the ground truth", data_source="synthetic")
    print(rms.round(2).to_string())

# %% [markdown]
# How to read the table: with exact sensor data the angles are recovered to rounding (first column), so what remains
# in the second column is the tracker. An orientation error of 0.5 deg per axis gives angle errors of the same size;
# the shoulder abduction is worse (about twice the flexion's error) because its frontal-plane projection is
# ill-conditioned when the arm points forward (both of its components are then small); the plane angle, which needs
# three axes, is about as far off as the shoulder flexion. The trunk displacement, from positions, is off by less
# than a millimetre.

# %% [markdown]
# ## 3. Joint centres (Appendix A3)
#
# A joint centre is a point fixed in two segments: $c$ in the coordinates of the child sensor (below the joint) and
# $l$ in those of the parent sensor (above it). At every frame $k$ the child's pose relative to the parent is
# $R_{\mathrm{rel},k} = R_{p,k}^\top R_{c,k}$ and $d_k = R_{p,k}^\top (p_{c,k} - p_{p,k})$, and the centre seen
# from both sides must coincide (eqs. A3.2-A3.3):
#
# $$R_{\mathrm{rel},k}\, c + d_k = l \quad\Longleftrightarrow\quad
#   \begin{pmatrix} R_{\mathrm{rel},k} & -I \end{pmatrix} \begin{pmatrix} c \\ l \end{pmatrix} = -d_k .$$
#
# (The thesis writes the same system as $Q_k (c; l) = d_k$ with $Q_k = (-R_{\mathrm{rel},k}\ \ I)$.) Stacking the
# $N$ frames of the calibration movements gives $3N$ equations in 6 unknowns, solved by least squares with the
# singular value decomposition (O'Brien et al. 1999). When the child turns about a single axis, every point of that
# axis solves the system: the smallest singular value is (nearly) zero and only the axis is determined. The library
# calls the motion a near hinge when $s_6 < 0.25\, s_5$ and then drops that direction (a truncated SVD), which
# keeps the point of the axis nearest the sensors.
#
# A lab's own folder uses its own subject ids: when `calibration_subject` has no calibration files, the first subject
# that has them is used, and without any calibration files the code of this section is skipped.
#
# ### The least-squares centre written out
#
# With the SVD $A = U S V^\top$ of the stacked matrix, the least-squares solution is
# $(c; l) = \sum_k v_k\, (u_k^\top b) / s_k$ over the singular triplets; the hinge rule leaves out the last one.

# %%
def joint_centre_svd(R_parent, p_parent, R_child, p_child, hinge_ratio=0.25):
    """c, l (cm) and the singular values of the stacked system [R_rel  -I](c; l) = -d (eqs. A3.2-A3.3)."""
    R_rel = np.einsum("nji,njk->nik", R_parent, R_child)  # R_p^T R_c per frame
    d = np.einsum("nji,nj->ni", R_parent, p_child - p_parent)  # R_p^T (p_c - p_p) per frame
    A = np.concatenate([R_rel, -np.broadcast_to(np.eye(3), R_rel.shape)], axis=2).reshape(-1, 6)
    b = -d.reshape(-1)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = 5 if s[5] < hinge_ratio * s[4] else 6  # a near hinge: drop the direction of its axis
    x = Vt[:keep].T @ (U[:, :keep].T @ b / s[:keep])
    return x[:3], x[3:], s


# %% [markdown]
# The check, for each joint from its calibration movements of `calibration_subject` (wrist: FEw and ABADw, parent M2,
# child M1; elbow: FEe and SPe, parent M3, child M2; shoulder: ABADs, FEs and ROTs, parent M4, child M3), against
# the library's `solve_joint_center` on the same frames:

# %%
calibration_root = dataset / "calibration"
calibrated = sorted(p.name for p in calibration_root.iterdir() if p.is_dir()) if calibration_root.is_dir() else []
if calibrated and calibration_subject not in calibrated:
    print(f"no calibration files of {calibration_subject}; using those of {calibrated[0]}")
    calibration_subject = calibrated[0]
cal_dir = calibration_root / calibration_subject if calibrated else None
if cal_dir is None:
    print(f"no calibration files in {calibration_root}: the joint centres (Table A3.1) are not computed")


def calibration_file(name):
    """calibration/<subject>/<name>.csv, or .xlsx."""
    return next(p for p in (cal_dir / f"{name}.csv", cal_dir / f"{name}.xlsx") if p.is_file())


written_out = {}
for joint, movements in (CALIBRATION_FOR_JOINT.items() if cal_dir is not None else ()):
    parent, child = CENTRE_SENSORS[joint]
    recs = [load_recording(calibration_file(movement)) for movement in movements]
    poses = [np.concatenate(part) for part in zip(*[(*sensor_poses(r, parent), *sensor_poses(r, child)) for r in recs])]
    valid = np.all(np.isfinite(poses[1]), axis=1) & np.all(np.isfinite(poses[3]), axis=1)  # no dropped samples
    c_mine, l_mine, s_mine = joint_centre_svd(*[pose[valid] for pose in poses])
    library = solve_joint_center(*[pose[valid] for pose in poses])
    assert np.allclose(c_mine, library.c) and np.allclose(l_mine, library.l), f"{joint}: differs from the library"
    written_out[joint] = {"frames": int(valid.sum()), "c [cm]": np.round(c_mine, 2), "l [cm]": np.round(l_mine, 2),
                          "s6 / s5": round(s_mine[5] / s_mine[4], 3)}

# %%
# NBVAL_CHECK_OUTPUT
if cal_dir is not None:
    print(f"joint_centre_svd = solve_joint_center for the three joints of {calibration_subject}:")
    print(pd.DataFrame(written_out).T.to_string())

# %% [markdown]
# ### The library on every joint
#
# `calibrate_joint_centres` does the same from the calibration folder and reports the hinge's axis and the residuals:

# %%
# NBVAL_CHECK_OUTPUT
try_hinge_ratio = 0.25  # Try it: 0.1
if cal_dir is not None:
    results = calibrate_joint_centres(cal_dir, hinge_ratio=try_hinge_ratio)
    solutions = pd.DataFrame({joint: {
        "c [cm]": np.round(r.c, 2).tolist(), "l [cm]": np.round(r.l, 2).tolist(),
        "RMS residual [cm]": round(r.rms_residual, 3), "s6 / s5": round(r.condition_ratio, 3), "near hinge": r.is_hinge,
        "axis (child)": None if r.axis_child is None else np.round(r.axis_child, 2).tolist(),
    } for joint, r in results.items()}).T
    print(solutions.to_string())

# %% [markdown]
# How to read $c$ and $l$: they are vectors in the sensors' own frames. For the shoulder, $c$ goes from the upper-arm
# sensor M3 about 16 cm along its X axis, up the humerus, to the centre (the sensor sits at mid-upper-arm), and $l$
# from the acromion sensor M4 about 4.5 cm along its Z axis, down into the shoulder. The RMS residual is how far the
# centre seen from the two sensors stays apart over the calibration frames.
#
# The wrist and the shoulder are well determined ($s_6/s_5$ 0.45 and 0.72). The elbow calibration is dominated by
# flexion-extension: the forearm sensor turns only a little during SPe, the smallest singular value is 0.21 of the
# next one, and the library treats the elbow as a hinge, as the thesis did (A3.3): it reports the flexion axis
# (`axis (child)`, close to the sensor's Z axis, the lateral direction) and a point on it.
#
# ### Table A3.1: agreement, and accuracy
#
# For each of the 36 static postures the thesis computed each centre twice, once from the child sensor and $c$ and
# once from the parent sensor and $l$, and averaged over the postures the coordinate differences and the distance
# between the two (eq. A3.4). As printed, eq. A3.4 adds the vectors $c_i$ and $l_i$ to the sensor origins directly,
# $\left\lVert (O_{c_i} + c_i) - (O_{c_j} + l_i) \right\rVert$. But $c$ and $l$ are written in the sensors' own
# frames, so they must be rotated into the global frame first (the printed form holds only if both sensors keep the
# orientation of the global frame):
#
# $$e_i = \left\lVert \left(p_c + R_c\, c_i\right) - \left(p_p + R_p\, l_i\right) \right\rVert .$$
#
# The kit uses the corrected form; the cell after the next one measures the printed one.
#
# Table A3.1 measures *agreement*: how well the centre from $c$ and the one from $l$ coincide. The synthetic cohort
# also knows where the centres truly are, so a second table measures *accuracy*: the distance of their mean from the
# true centre. Same layout, different question.

# %%
# NBVAL_CHECK_OUTPUT
if cal_dir is not None:
    static_truth = None
    if synthetic:
        static_truth = pd.read_csv(dataset / "ground_truth" / "static_centres.csv")
        static_truth = static_truth[static_truth["subject_id"] == calibration_subject]
    posture_errors = static_posture_errors(results, cal_dir, truth=static_truth)
    table = table_a3_1(posture_errors).round(2)
    ctx.save_table(table, "table_a3_1", caption="Joint centers average errors: centre from c versus from l over the "
                   f"36 static postures of {calibration_subject} (cm)", data_source=data_source)
    print("Table A3.1, agreement: centre from c against centre from l (cm)")
    print(table.to_string())
    if synthetic:
        vs_truth = table_a3_1(posture_errors, prefix="truth_").round(2)
        ctx.save_table(vs_truth, "table_a3_1_vs_truth", caption="Joint centre errors against the true centres over "
                       f"the 36 static postures of {calibration_subject} (cm)", data_source="synthetic")
        print("\nAccuracy: mean of the two centres against the true centre (cm)")
        print(vs_truth.to_string())

# %% [markdown]
# Agreement is not accuracy. For the wrist and the shoulder both are a few millimetres, the size of the tracker
# errors. For the elbow the two estimates agree to about a centimetre, yet both lie several centimetres from the true
# centre: a point on the flexion axis satisfies both sensors equally well, so their agreement says nothing about
# where on the axis the true centre is. The error against the truth lies mostly along that axis (the Y column, the
# lateral direction for a right arm). In addition the synthetic forearm turns about an axis that misses the flexion
# centre, so no point is fixed in both segments, and the two estimates part once a posture pronates the forearm;
# that is what the elbow's agreement measures. A real arm adds skin motion, which is one reason the thesis's elbow
# disagreement (2.57 cm) is larger than the kit's.
#
# > **Try it.** Set `try_hinge_ratio = 0.1` in the cell that calls `calibrate_joint_centres` and run it and the
# > cells after it. The elbow's $s_6/s_5 = 0.21$ is now above the threshold, so the library solves the full system
# > instead of keeping a point of the axis: for C01 the elbow's distance from the true centre falls from 3.74 to
# > 1.04 cm, and its c-versus-l disagreement from 1.16 to 0.53 cm. On these synthetic recordings the small pronation
# > of SPe is enough to locate the centre on the axis; the thesis could not rely on it with real recordings, and the
# > kit's default follows the thesis.

# %% [markdown]
# The printed Table A3.1 has a second problem: each of its totals is smaller than one of its own coordinate errors.
# A distance is never smaller than the absolute difference of one coordinate, so neither is its average over the
# postures; the printed totals cannot be averages of eq. A3.4. `stgmm_lib.thesis.totals_below_coordinates` checks a
# table of this layout (the kit's totals are such averages):

# %%
# NBVAL_CHECK_OUTPUT
printed = load_reference().query("table_id == 'table_a3_1'").pivot(index="row", columns="column", values="value")
printed = printed.astype(float)[["Wrist center", "Elbow center", "Shoulder center"]]
printed_check = totals_below_coordinates(printed)
if cal_dir is None:
    print(printed_check.to_string())
else:
    kit_check = totals_below_coordinates(table)["total below a coordinate"]
    print("printed Table A3.1 (cm), and whether a total is below a coordinate error in the printed and in the kit's "
          "table:")
    print(printed_check.assign(**{"kit's table": kit_check}).to_string())

# %% [markdown]
# Figure A3.2 shows the Y coordinate of each centre per posture, from $c$ (C) and from $l$ (L). The same loop
# computes the printed eq. A3.4, without the rotations (`stgmm_lib.thesis.centre_error_printed`), to show what it
# would report.

# %%
centres, posture_poses, printed_a3_4 = [], {}, []
statics = [] if cal_dir is None else sorted(
    p for p in cal_dir.iterdir() if p.stem.startswith("static_") and p.suffix in (".csv", ".xlsx"))
for i, path in enumerate(statics, start=1):
    static = load_recording(path)
    for joint, (parent, child) in CENTRE_SENSORS.items():
        pose = (*sensor_poses(static, parent), *sensor_poses(static, child))
        posture_poses[(path.stem, joint)] = pose
        from_c, from_l = (np.nanmean(x, axis=0) for x in centre_positions(results[joint], *pose))
        centres.append({"posture": i, "joint": joint, **{f"from_c_{a}": v for a, v in zip("xyz", from_c)},
                        **{f"from_l_{a}": v for a, v in zip("xyz", from_l)}})
        p_parent, p_child = np.nanmean(pose[1], axis=0), np.nanmean(pose[3], axis=0)
        printed_a3_4.append({"joint": joint, "error": centre_error_printed(results[joint].c, results[joint].l,
                                                                          p_parent, p_child)})
if cal_dir is not None:
    centres = pd.DataFrame(centres)
    fig = plot_centre_per_posture(centres, coordinate="y")
    ctx.save_figure(fig, "figure_a3_2", caption="Joint centre Y coordinate per static posture computed from c (C) and "
                    "from l (L).")
    plt.show()

# %%
# NBVAL_CHECK_OUTPUT
if cal_dir is not None:
    printed_mean = pd.DataFrame(printed_a3_4).groupby("joint", sort=False)["error"].mean()
    print("mean eq. A3.4 over the postures (cm), corrected and as printed (no rotation of c and l):")
    print(pd.DataFrame({"corrected": table.loc["Total error [cm]"].to_numpy(), "as printed": printed_mean.to_numpy()},
                       index=printed_mean.index).round(2).to_string())

# %% [markdown]
# Without the rotations the "error" is tens of centimetres, the size of the sensor-to-centre vectors themselves,
# because $c$ and $l$ then point in directions that depend on how the sensors happen to be turned. The thesis's
# published values (below 3 cm) show that its computation rotated the vectors; only the printed formula lacks it.
# In the figure, the centres from C and L of the wrist and the shoulder lie on top of each other in every posture,
# while the elbow's visibly part in some postures (by up to about a centimetre in Y).

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex03_centre_agreement_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): eq. A3.4 for one posture
#
# Write `centre_disagreement(c, l, R_parent, p_parent, R_child, p_child)`. It takes a joint's solution `c` and `l`
# (shape (3,), cm, in child and parent coordinates) and the poses of the two sensors over the frames of one static
# posture (rotations (N, 3, 3), positions (N, 3) cm; dropped samples are NaN). It returns the total error of
# eq. A3.4 as corrected above for that posture, in cm: compute the centre from the child, $p_c + R_c c$, and from the
# parent, $p_p + R_p l$, at every frame, average each over the frames (ignoring NaN, `np.nanmean`), then return the
# distance between the two averages. The cell after yours checks a case you can work out by hand first, then compares
# your function with the library's `static_posture_errors` for every joint and posture of `calibration_subject`.
#
# <details><summary>Hint</summary>
#
# `np.einsum("nij,j->ni", R_child, c)` rotates `c` by every frame's rotation (shape (N, 3)); add `p_child` and take
# `np.nanmean(..., axis=0)` for the posture's centre from the child. The same with the parent and `l`, then
# `np.linalg.norm` of the difference. Return a `float`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex03_centre_agreement", "locked": false, "schema_version": 3, "solution": true, "task": false}
def centre_disagreement(c, l, R_parent, p_parent, R_child, p_child):
    """Distance (cm) between the posture means of the centre from c and from l (eq. A3.4, corrected)."""
    ### BEGIN SOLUTION
    from_child = np.nanmean(p_child + np.einsum("nij,j->ni", R_child, c), axis=0)
    from_parent = np.nanmean(p_parent + np.einsum("nij,j->ni", R_parent, l), axis=0)
    return float(np.linalg.norm(from_child - from_parent))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex03_centre_agreement_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    turned = np.array([[[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]])  # 90 deg about Z
    # child at (10, 0, 0) turned by 90 deg, c = (1, 0, 0) -> centre (10, 1, 0); parent at 0 unturned, l = (10, 1, 3)
    by_hand = centre_disagreement(np.array([1.0, 0, 0]), np.array([10.0, 1, 3]), np.eye(3)[None], np.zeros((1, 3)),
                                  turned, np.array([[10.0, 0, 0]]))
    assert np.ndim(by_hand) == 0, f"the error of one posture is one number (cm), yours has shape {np.shape(by_hand)}"
    assert np.isclose(by_hand, 3.0), (
        f"the case by hand gives 3 cm, yours {float(by_hand):.4g}: rotate c by the child's rotation (R_c c) and l by "
        "the parent's before adding the sensor positions (the thesis's printed eq. A3.4 does not rotate them)")
    library_totals = posture_errors.set_index(["posture", "joint"])["total"] if cal_dir is not None else {}
    for (posture, joint), pose in posture_poses.items():
        mine = centre_disagreement(results[joint].c, results[joint].l, *pose)
        expected = library_totals[(posture, joint)]
        assert np.isclose(mine, expected), (
            f"{posture}, {joint}: {mine:.4f} cm, the library gives {expected:.4f} cm; with several frames and "
            "dropped samples average each centre over the frames with np.nanmean first, then take the distance")
    print(f"centre_disagreement matches static_posture_errors on {len(posture_poses)} postures and joints, "
          "and the case by hand")

# %% [markdown]
# Across all subjects with calibration files (errors against the true centres, cm):

# %%
# NBVAL_CHECK_OUTPUT
if synthetic and calibrated:
    all_truth = pd.read_csv(dataset / "ground_truth" / "static_centres.csv")
    per_subject = []
    for sid in sorted(p.name for p in (dataset / "calibration").iterdir()):
        res = calibrate_joint_centres(dataset / "calibration" / sid)
        err = static_posture_errors(res, dataset / "calibration" / sid, truth=all_truth[all_truth["subject_id"] == sid])
        row = table_a3_1(err, prefix="truth_").loc["Total error [cm]"].to_dict()
        per_subject.append({"subject": sid, **row, "elbow near hinge": res["elbow"].is_hinge})
    per_subject = pd.DataFrame(per_subject).set_index("subject")
    summary = per_subject.drop(columns="elbow near hinge").agg(["mean", "max"]).round(2)
    summary.loc["subjects with elbow near hinge", "Elbow center"] = per_subject["elbow near hinge"].sum()
    ctx.save_table(summary, "joint_centre_errors_cohort", caption="Total joint centre error against the true "
                   f"centres over the subjects' static postures (n={len(per_subject)} subjects)",
                   data_source="synthetic")
    print(summary.to_string())

# %% [markdown]
# Every subject's elbow calibration is a near hinge, and the elbow's error against the truth is about ten times the
# wrist's and the shoulder's on average, and its largest error over the subjects still six to nine times theirs:
# the result of Table A3.1 does not depend on which subject the thesis happened to calibrate
# (`calibration_subject`).
#
# **The joint centres are not used further**, in the thesis or in the kit. The thesis computed the wrist and
# shoulder centres for the ENHANCE protocol, but its elbow centre was too uncertain for the two angles that need it
# (shoulder rotation and forearm pronation, Table A4.1), and the five angles it did compute, like the kit's, come
# from the sensor axes alone (A3.3). This section reproduces Table A3.1 and shows why the elbow failed; notebooks
# 04 and 05 use only the joint angles of section 2.

# %% [markdown]
# ## 4. Scaling and time normalisation (thesis 3.4.2, Figure 6)
#
# Before the models of chapter 3 are fitted, the angles are scaled to the range of the time axis (eq. 3.3), so that
# neither dimension dominates the mixture's distances:
#
# $$x_{i,\mathrm{new}} = 2\,\frac{x_i - \min(x)}{\max(x) - \min(x)} - 1 \ \in [-1, 1] ,$$
#
# where, in the thesis's words, "x is the trajectory vector". Which set of samples the minimum and maximum run over
# (one trial, one subject's trials, the whole cohort's trials to a target) is one of the choices a *reading* of the
# thesis fixes (`stgmm_lib.stroke.READINGS`, notebook 04); here one trial is scaled over its own samples to show the
# formula.
#
# Then all trials of a subject and target are brought to the same length: a General Regression Neural Network
# (Specht 1990), which is the Nadaraya-Watson kernel estimator, evaluates the trial on a common grid of
# `n_grid` normalised times $t'$ from its samples $(t_i, x_i)$:
#
# $$\hat x(t') = \frac{\sum_i x_i\, w_i(t')}{\sum_i w_i(t')}, \qquad
#   w_i(t') = \exp\left(-\frac{(t' - t_i)^2}{2\sigma^2}\right),$$
#
# with the kernel width $\sigma$ equal to the median spacing of the $t_i$ by default. The thesis takes the grid from
# the subject's "average task duration": the default reading keeps the recording rate over that duration, so a
# subject's grid has $\operatorname{round}(\bar T \cdot 120\,\mathrm{Hz}) + 1$ points, with $\bar T$ the
# subject's mean movement time to the target. One trial step by step:

# %%
try_sigma_factor = 1.0  # Try it: 5.0 (kernel width in sample spacings)
angles = joint_angles(stroke_rec)
ee = lowpass(angles["elbow_extension"].to_numpy()[:, None], stroke_rec.sampling_rate_hz)[:, 0]
window = slice(stroke_seg.onset, stroke_seg.offset + 1)
t = stroke_rec.time[window] - stroke_rec.time[stroke_seg.onset]
scaled = scale_to_unit(ee[window])
batch = load_or_process(ctx.data_dir, ctx.out_dir, seed=ctx.seed, quick=ctx.quick, progress=not ctx.quick)
mean_time = batch.measures.groupby(["subject", "target"])["movement_time_s"].mean()
n_grid = int(round(mean_time[(stroke_row["subject_id"], stroke_row["target"])] * stroke_rec.sampling_rate_hz)) + 1
grid = np.linspace(0.0, 1.0, n_grid)
resampled = grnn_resample(t / t[-1], scaled, grid, sigma=try_sigma_factor * np.median(np.diff(t / t[-1])))
fig = plot_scaling_steps(stroke_rec.time, ee, stroke_seg, scaled, grid, resampled)
ctx.save_figure(fig, "scaling_and_resampling_example", caption=f"Scaling and GRNN resampling of one trial "
                f"({stroke_row['subject_id']}, {stroke_row['target']}).")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
print(f"{stroke_row['subject_id']} {stroke_row['target']}: {len(t)} samples from onset to offset -> {n_grid} points")
print(f"resampled first and last value: {resampled[0]:.3f}, {resampled[-1]:.3f} "
      f"(scaled trial: {scaled[0]:.3f}, {scaled[-1]:.3f}); range {resampled.min():.3f} to {resampled.max():.3f}")

# %% [markdown]
# > **Try it.** Set `try_sigma_factor = 5.0` and run the two cells: the kernel now spans about 15 samples on each
# > side, and the estimate becomes a smoothed version of the trial. For the example of quick mode (S03, FIL) it no
# > longer reaches the ends of the scale (range -0.992 to 0.999 instead of -0.999 to 1.000), and its last value
# > moves from -0.489 to -0.483, away from the trial's last sample (-0.490): at the end of the grid the kernel
# > averages over samples on one side only, the boundary bias of the estimator. The default width (one sample
# > spacing) follows the samples closely.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex03_grnn_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 3 (2 points): the GRNN estimate
#
# Write `grnn(t, x, t_new, sigma)`: the estimate $\hat x(t')$ above at every time of `t_new` (shape (M,)) from the
# samples `t`, `x` (shape (N,), the same unit of time as `t_new` and `sigma`). Build the (M, N) matrix of weights
# with numpy broadcasting, normalise each row to sum to one, and return the weighted means (shape (M,)). The cell
# after yours checks that a constant signal stays constant first, then compares your function with the library's
# `grnn_resample` on the scaled trial above, with the default and with a wider kernel.
#
# <details><summary>Hint</summary>
#
# `t_new[:, None] - t[None, :]` is the (M, N) matrix of time differences; the weights are the kernel of it, a row
# divided by its sum (`keepdims=True`) makes the row sum to one, and a matrix product with `x` gives the M
# weighted means.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex03_grnn", "locked": false, "schema_version": 3, "solution": true, "task": false}
def grnn(t, x, t_new, sigma):
    """Nadaraya-Watson estimate of x(t) at t_new with a Gaussian kernel of width sigma."""
    ### BEGIN SOLUTION
    weights = np.exp(-0.5 * ((np.asarray(t_new)[:, None] - np.asarray(t)[None, :]) / sigma) ** 2)
    return (weights / weights.sum(axis=1, keepdims=True)) @ np.asarray(x)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex03_grnn_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 3"):
    t_unit = t / t[-1]
    spacing = np.median(np.diff(t_unit))
    constant = grnn(t_unit, np.full(len(t_unit), 0.3), grid, spacing)
    assert np.shape(constant) == grid.shape, (
        f"{len(grid)} times in t_new give {np.shape(constant)} estimates: one weighted mean per row of the (M, N) weights")
    assert np.allclose(constant, 0.3), (
        f"a constant 0.3 must stay 0.3, yours from {np.min(constant):.3g} to {np.max(constant):.3g}: normalise every "
        "row of the weights to sum to one")
    for factor in (1.0, 5.0):
        mine = grnn(t_unit, scaled, grid, factor * spacing)
        assert np.allclose(mine, grnn_resample(t_unit, scaled, grid, sigma=factor * spacing)), (
            f"sigma = {factor:g} sample spacings: differs from grnn_resample; check the kernel "
            "exp(-(t' - t_i)² / (2 sigma²)), with t_new along the rows and t along the columns")
    print("grnn matches grnn_resample on the example trial for two kernel widths")

# %% [markdown]
# ### Every trial
#
# The batch step of notebook 02 cuts every usable trial between onset and offset (its segments, in
# `out_dir/data/`, reused here), and `prepare_points` applies a reading's scaling and resampling to all of them.
# Elbow extension per target for a control and a subject with stroke under the default reading, in the layout of the
# thesis's Figure 6 (notebook 04 saves the figure itself for its example subjects). The stroke subject's reaches are
# more variable and less smooth, as thesis 3.7 says.

# %%
points = prepare_points(batch.segments, DEFAULT_READING)
fig = plot_trajectories(points, {"control": control_row["subject_id"], "stroke": stroke_row["subject_id"]}, joint="EE",
                        reading=DEFAULT_READING)
ctx.save_figure(fig, "ee_trajectories_scaled", caption="Elbow extension by time per target for a control "
                f"subject (top) and a subject with stroke (bottom) under the default reading ({DEFAULT_READING.label()}; "
                "the layout of thesis Figure 6).")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
times = batch.measures.groupby(["group", "target"])["movement_time_s"].mean().unstack().round(1)
print("mean movement time per group and target [s]:")
print(times.to_string())

# %% [markdown]
# These movement times (from onset to offset, notebook 02) set how many points a subject's trials get under the
# default reading (the recording rate over the adapted duration: about three times as many for a subject with
# stroke), and, under a reading with each subject's own adapted duration as its time axis, the length of that axis:
# a stroke subject's models would then span about three times the time of a control's, and part of every
# divergence between the groups would be duration (notebook 04 compares the readings).

# %%
angles_note = (
    "- Joint angles follow Table A4.1 with sensor axes as segment axes; shoulder flexion and abduction are planar "
    "projection angles in the sternum-sensor frame, not the ISB Y-X-Y sequence (see "
    "environment_docs/arm_model_and_angles.md). Shoulder rotation and pronation are not computed, as in the thesis.\n"
)
centres_note = "- The dataset has no calibration files, so Table A3.1 was not computed.\n"
if cal_dir is not None:
    elbow = table.loc["Total error [cm]", "Elbow center"]
    centres_note = (
        "- Table A3.1 is reproduced with the thesis's error definition (centre from c versus from l, averaged over the "
        f"{len(statics)} static postures), with eq. A3.4 corrected: c and l are rotated into the global frame before "
        "they are added to the sensor positions (without the rotation the mean elbow error would be "
        f"{printed_mean['elbow']:.1f} cm instead of {elbow:.2f} cm). Shoulder and wrist agree to well below 1 cm; the "
        "elbow is a near-hinge (one small singular value) and its centre is off along the flexion axis, as the thesis "
        "explains"
        + (f" ({vs_truth.loc['Total error [cm]', 'Elbow center']:.2f} cm from the true centre)" if synthetic else "")
        + f". The c-versus-l elbow disagreement ({elbow:.2f} cm) is smaller than the thesis's "
        f"{printed.loc['Total error [cm]', 'Elbow center']:.2f} cm: the model has no soft-tissue motion. The joint "
        "centres are not used further, in the thesis or in the kit.\n"
    )
_ = ctx.note(
    "## Joint angles and joint centres\n"
    + angles_note
    + centres_note
    + "- The table is captioned 'Table A3.3' in the body of the thesis and listed as Table A3.1; the kit uses "
    "table_a3_1.\n"
    "- The printed Table A3.1 has every total smaller than one of its coordinate errors ("
    + ", ".join(f"{j.split()[0].lower()} {r['total']:.2f} < {r['coordinate'][0]} {r['largest coordinate error']:.2f}"
                for j, r in printed_check.iterrows())
    + "); here the total is the mean Euclidean distance, which is never smaller than a coordinate error."
)

# %% [markdown]
# ## What you can do now
#
# - Build a sensor's rotation from azimuth, elevation and roll (eq. 3.2) and move a point between the sensor's frame
#   and the transmitter's.
# - Compute the elbow extension and the two shoulder angles from two sensor frames, and say which sensor errors move
#   them (elevation) and which do not (roll about the segment's own axis).
# - Solve a joint centre by least squares, recognise a near-hinge from its singular values, and keep apart the
#   agreement that Table A3.1 measures (c against l) from accuracy (the distance to the true centre).
# - Scale and resample a trajectory (eq. 3.3 and the GRNN) as the models of notebook 04 need it.
