# ---
# jupyter:
#   jupytext:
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

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort
calibration_subject = "C01"  # subject whose calibration files give Table A3.1 (the thesis used one control)
angle_trials_per_subject = 20  # trials per subject in the joint-angle error table (quick mode: 3)
n_points = 100  # time points per resampled trajectory (as notebook 02)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from data_synth.cohort import write_cohort
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.stroke import (
    ANGLE_COLUMNS,
    CENTRE_SENSORS,
    QUICK_SUBJECTS,
    calibrate_joint_centres,
    centre_positions,
    fill_dropped,
    grnn_resample,
    joint_angles,
    load_recording,
    lowpass,
    plot_sensor_frames,
    reach_speeds,
    read_dataset_tables,
    scale_to_unit,
    segment_reach,
    sensor_poses,
    static_posture_errors,
    table_a3_1,
)
from stgmm_lib.workflow import load_or_process, synthetic_dataset

ctx = setup_notebook("03_joint_angles_and_centres", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
pd.set_option("display.width", 140)
if ctx.quick:
    angle_trials_per_subject = min(angle_trials_per_subject, 3)

if ctx.data_dir is None:
    dataset = synthetic_dataset(
        ctx.out_dir, seed=ctx.seed, subjects=list(QUICK_SUBJECTS) if ctx.quick else None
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
# ## 1. Sensor frames
#
# Sensors (thesis 3.2.2): M1 index MCP, M2 dorsal forearm, M3 lateral upper arm, M4 acromion, M5 sternum. The angle
# definitions assume the sensor X axis along the segment (M3 pointing up the humerus, M2 and M1 pointing distally),
# Z out of the skin (lateral for M3, dorsal for M2 and M1) and, for M5, X forward, Y to the right, Z down. The figure
# draws X red, Y green, Z blue at rest and at the end of a reach (movement offset).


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
# ## 2. Joint angles against the ground truth
#
# The synthetic cohort is driven by joint coordinates defined so that the Table A4.1 definitions recover them from
# exact sensor data; the differences below come from the G4 tracker errors (0.2 cm, 0.5 deg RMS per axis, Appendix
# A2; modelled as a smooth field-distortion error plus a small jitter) and the file round trip. The no-noise column
# regenerates two subjects without tracker errors.

# %%
if synthetic:
    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex="row")
    for r, (row, rec) in enumerate(((control_row, control_rec), (stroke_row, stroke_rec))):
        measured = joint_angles(rec)
        true = true_angles(dataset, row["subject_id"], row["file"])
        for c, name in enumerate(("elbow_extension", "shoulder_abduction", "shoulder_flexion")):
            ax = axes[r, c]
            ax.plot(measured["time_s"], measured[name], lw=1, label="from G4 file")
            ax.plot(true["time_s"], true[name], "k--", lw=1, label="ground truth")
            ax.set_title(f"{row['subject_id']} ({row['target']}): {name}", fontsize=9)
            ax.set_xlabel("time [s]")
            ax.set_ylabel("angle [deg]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    ctx.save_figure(fig, "joint_angles_vs_truth", caption="Joint angles computed from the G4 files versus the "
                    "ground truth, a control (top) and a subject with stroke (bottom).")
    plt.show()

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
# ## 3. Joint centres (Appendix A3)
#
# For each joint the calibration movements of one subject (wrist: FEw, ABADw; elbow: FEe, SPe; shoulder: ABADs,
# FEs, ROTs) give the stacked system `[R_rel,k  -I](c; l) = -d_k`, solved by SVD. Then, for each of the 36 static
# postures, the centre is computed once from the child sensor and `c` and once from the parent sensor and `l`; Table
# A3.1 averages their coordinate and total differences (eq. A3.4) over the postures. A lab's own folder uses its own
# subject ids: when `calibration_subject` has no calibration files, the first subject that has them is used, and
# without any calibration files this section is left out.

# %%
# NBVAL_CHECK_OUTPUT
calibration_root = dataset / "calibration"
calibrated = sorted(p.name for p in calibration_root.iterdir() if p.is_dir()) if calibration_root.is_dir() else []
if calibrated and calibration_subject not in calibrated:
    print(f"no calibration files of {calibration_subject}; using those of {calibrated[0]}")
    calibration_subject = calibrated[0]
cal_dir = calibration_root / calibration_subject if calibrated else None
if cal_dir is None:
    print(f"no calibration files in {calibration_root}: the joint centres (Table A3.1) are not computed")
    ctx.note("## Joint centres\nThe dataset has no calibration files, so Table A3.1 was not computed.")
else:
    results = calibrate_joint_centres(cal_dir)
    solutions = pd.DataFrame({
        joint: {"c [cm]": np.round(r.c, 2).tolist(), "l [cm]": np.round(r.l, 2).tolist(),
                "RMS residual [cm]": round(r.rms_residual, 3),
                "s6 / s5": round(r.condition_ratio, 3), "near hinge": r.is_hinge,
                "axis (child)": None if r.axis_child is None else np.round(r.axis_child, 2).tolist()}
        for joint, r in results.items()
    }).T
    print(solutions.to_string())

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
    print(table.to_string())
    if synthetic:
        vs_truth = table_a3_1(posture_errors, prefix="truth_").round(2)
        ctx.save_table(vs_truth, "table_a3_1_vs_truth", caption="Joint centre errors against the true centres over "
                       f"the 36 static postures of {calibration_subject} (cm)", data_source="synthetic")
        print(vs_truth.to_string())

# %% [markdown]
# The shoulder and wrist centres are determined within a few millimetres (the size of the tracker errors). The elbow
# calibration is dominated by flexion-extension: the forearm sensor turns only a little during SPe, so the stacked
# system has one small singular value (`s6 / s5` below the hinge threshold) and only the flexion axis is determined,
# not the point on it. The solver then keeps the point of the axis nearest the sensors; its distance from the true
# centre lies along the flexion axis (the lateral direction, global Y for a right arm). In addition the forearm turns
# about an axis that misses the flexion centre, so no point is fixed in both segments and the centres from `c` and
# `l` disagree once the forearm is pronated in a posture, which is what Table A3.1 measures.

# %%
if cal_dir is not None:
    statics = sorted(cal_dir.glob("static_*.csv"))
    fig, ax = plt.subplots(figsize=(10, 3.5))
    for joint, marker in zip(CENTRE_SENSORS, "os^"):
        ys = {"C": [], "L": []}
        for path in statics:
            rec = load_recording(path)
            parent, child = CENTRE_SENSORS[joint]
            from_c, from_l = centre_positions(results[joint], *sensor_poses(rec, parent), *sensor_poses(rec, child))
            ys["C"].append(np.nanmean(from_c[:, 1]))
            ys["L"].append(np.nanmean(from_l[:, 1]))
        ax.plot(range(1, len(statics) + 1), ys["C"], marker, ms=4, label=f"{joint} (C)")
        ax.plot(range(1, len(statics) + 1), ys["L"], marker, ms=4, mfc="none", label=f"{joint} (L)")
    ax.set_xlabel("static posture")
    ax.set_ylabel("centre Y [cm]")
    ax.legend(ncol=3, fontsize=8)
    fig.tight_layout()
    ctx.save_figure(fig, "figure_a3_2", caption="Joint centre Y coordinate per static posture computed from c (C) and "
                    "from l (L).")
    plt.show()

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
    summary.loc["subjects with elbow near hinge"] = per_subject["elbow near hinge"].sum()
    ctx.save_table(summary, "joint_centre_errors_cohort", caption="Total joint centre error against the true "
                   f"centres over the subjects' static postures (n={len(per_subject)} subjects)",
                   data_source="synthetic")
    print(summary.to_string())

# %% [markdown]
# ## 4. Scaling and time normalisation (thesis 3.4.2, Figure 6)
#
# One trial step by step: the elbow extension between movement onset and offset is scaled to [-1, 1] (eq. 3.3) and
# resampled on a common time grid with a GRNN (Nadaraya-Watson) regression, here stretched to the subject's mean
# movement time for the target.

# %%
angles = joint_angles(stroke_rec)
ee = lowpass(angles["elbow_extension"].to_numpy()[:, None], stroke_rec.sampling_rate_hz)[:, 0]
window = slice(stroke_seg.onset, stroke_seg.offset + 1)
t = stroke_rec.time[window] - stroke_rec.time[stroke_seg.onset]
scaled = scale_to_unit(ee[window])
grid = np.linspace(0.0, 1.0, n_points)
resampled = grnn_resample(t / t[-1], scaled, grid)
fig, axes = plt.subplots(1, 3, figsize=(13, 3.3))
axes[0].plot(stroke_rec.time, ee)
for frame, name in ((stroke_seg.onset, "onset"), (stroke_seg.offset, "offset")):
    axes[0].axvline(stroke_rec.time[frame], color="k", ls=":")
axes[0].set(xlabel="time [s]", ylabel="elbow extension [deg]", title="filtered, with onset and offset")
axes[1].plot(t, scaled)
axes[1].set(xlabel="time from onset [s]", ylabel="scaled angle [-1, 1]", title="eq. 3.3")
axes[2].plot(grid, resampled, ".", ms=3)
axes[2].set(xlabel="normalised time", ylabel="scaled angle [-1, 1]", title=f"GRNN resampled ({n_points} points)")
fig.tight_layout()
ctx.save_figure(fig, "scaling_and_resampling_example", caption=f"Scaling and GRNN resampling of one trial "
                f"({stroke_row['subject_id']}, {stroke_row['target']}).")
plt.show()

# %% [markdown]
# The batch step of notebook 02 applies the same chain to every usable trial (its outputs in `out_dir/data/` are
# reused). Elbow extension per target for a control and a subject with stroke, scaled and on each subject's mean
# movement time per target (as in the thesis's Figure 6, which notebook 04 saves as `figure_6`):

# %%
batch = load_or_process(ctx.data_dir, ctx.out_dir, n_points=n_points, seed=ctx.seed, quick=ctx.quick)
traj = batch.trajectories
ee = traj[traj["joint"] == "EE"]
examples = [control_row["subject_id"], stroke_row["subject_id"]]
fig, axes = plt.subplots(2, 4, figsize=(14, 5.5), sharey=True)
for r, sid in enumerate(examples):
    for c, target in enumerate(("NC", "FC", "FCL", "FIL")):
        ax = axes[r, c]
        part = ee[(ee["subject"] == sid) & (ee["target"] == target)]
        for _, curve in part.groupby(["set", "trial"]):
            ax.plot(curve["t_s"], curve["value"], lw=0.8, color="tab:blue" if r == 0 else "tab:red", alpha=0.7)
        group = subjects.set_index("subject_id").loc[sid, "group"]
        ax.set_title(f"{sid} ({group}), {target}: {part.groupby(['set', 'trial']).ngroups} trials", fontsize=9)
        ax.set_xlabel("time [s]")
    axes[r, 0].set_ylabel("scaled elbow extension")
fig.tight_layout()
ctx.save_figure(fig, "ee_trajectories_scaled", caption="Elbow extension by time per target for a control subject (top) and a "
                "subject with stroke (bottom): scaled to [-1, 1] and GRNN-resampled on the mean movement time.")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
times = batch.measures.groupby(["group", "target"])["movement_time_s"].mean().unstack().round(1)
print("mean movement time per group and target [s]:")
print(times.to_string())

# %%
ctx.note(
    "## Joint angles and joint centres\n"
    "- Joint angles follow Table A4.1 with sensor axes as segment axes; shoulder flexion and abduction are planar "
    "projection angles in the sternum-sensor frame, not the ISB Y-X-Y sequence (see "
    "environment_docs/arm_model_and_angles.md). Shoulder rotation and pronation are not computed, as in the thesis.\n"
    "- Table A3.1 is reproduced with the thesis's error definition (centre from c versus from l, averaged over the "
    "36 static postures). Shoulder and wrist agree to well below 1 cm; the elbow is a near-hinge (one small "
    "singular value) and its centre is off along the flexion axis, as the thesis explains. The c-versus-l elbow "
    "disagreement (about 1.2 cm) is smaller than the thesis's 2.57 cm: the model has no soft-tissue motion.\n"
    "- The table is captioned 'Table A3.3' in the body of the thesis and listed as Table A3.1; the kit uses "
    "table_a3_1.\n"
    "- The printed Table A3.1 has totals smaller than single-coordinate errors (e.g. wrist Z 0.62 > total 0.32); "
    "here the total is the mean Euclidean distance, which is never smaller than a coordinate error."
)
