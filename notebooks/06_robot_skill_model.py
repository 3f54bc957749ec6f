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
# # 06 - The RV-2F-1D and the latent skill model (thesis 2.4.3, 4.3, 4.4, Appendices B1-B3, B9)
#
# The reach-to-grasp skill of chapter 4: demonstrations recorded with phantom devices on a Motoman robot are
# transformed to the RV-2F frame (eq. B2.1), converted to joint angles with the inverse kinematics of the DH model
# of Table B2.1, screened for what the RV-2F can execute, and six of them are encoded as a latent skill model:
# PCA up to 98 % of the variance with Varimax rotation (Tables B9.1, B9.2, Figures 13, 14), the Magnitude of
# Contribution of each joint (Table 2) and its non-principal joints, a GMM in the latent space re-projected to
# joint space (Figures 15, 16) and GMR giving the generalized trajectory (Figure 17), which the simulated robot
# executes in PyBullet.
#
# With `data_dir = None` the demonstrations are synthetic (`data_synth.demonstrations`); a folder in the format
# of `environment_docs/demonstrations_format.md` (Cartesian phantom recordings or kinesthetic joint recordings)
# can be given instead.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # folder of demonstration CSVs, or None for synthetic demonstrations
n_demonstrations = 50  # synthetic phantom demonstrations generated (thesis: 50 tested)
n_learning = 6  # demonstrations drawn as the learning set (thesis: 6)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from data_synth.demonstrations import write_synthetic_demonstrations
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.robot import (
    JOINT_OFFSETS_DEG,
    JOINT_SIGNS,
    LEARNING_GOALS,
    RV2F,
    execute_trajectory,
    goals_table,
    load_demonstrations,
    load_learning_set,
    prepare_demonstrations,
    render_image,
)
from stgmm_lib.skill import (
    SKILL_MODEL_FILE,
    build_skill_model,
    figure_gmr,
    figure_joint_gmm,
    figure_latent_data,
    figure_latent_gmm,
    figure_variance_extracted,
    magnitude_of_contribution,
    non_principal_joints,
    skill_model_settings,
    table_2,
    table_b9_1,
    table_b9_2,
    trajectory_quality,
    trajectory_smoothness,
)
from stgmm_lib.thesis import load_reference, load_thesis_b9

ctx = setup_notebook("06_robot_skill_model", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
settings = skill_model_settings(ctx.quick)  # the recipe notebook 07 rebuilds when this notebook has not run
n_points, k_range = settings.n_points, settings.k_range  # samples per demonstration; K (thesis: 2 to 30)
robot = RV2F()

# %% [markdown]
# ## The robot
#
# One DH table (Table B2.1) drives the numpy forward kinematics, the Jacobian, the analytic inverse kinematics and
# the URDF that PyBullet loads. **Elbow offset:** taken literally, Table B2.1 puts the 50 mm elbow offset on the
# side of the forearm that faces backwards when J1's DH angle is 0, so natural elbow-up postures with the forearm
# above the elbow (as on the RV-2F) reach goals in front only at a DH angle of +-180 deg for J1. The kit keeps the
# table as printed and defines the Mitsubishi joint angles by `theta_DH = sign * q + offset` (below): J1 carries the
# half turn, J2 = 0 is the upper arm vertical, J3 = 90 deg the forearm at right angles to it, J5 = 90 deg the tool
# pointing down at the home posture. The RV-2F joint ranges (J1 +-240, J2 +-120, J3 0...160, J4 +-200,
# J5 +-120, J6 +-360 deg) apply to these angles; all six goals of Table B3.1 are reachable with the tool down.

# %%
# NBVAL_CHECK_OUTPUT
mapping = pd.DataFrame({"sign": JOINT_SIGNS, "offset (deg)": JOINT_OFFSETS_DEG}, index=robot.joint_names)
print(mapping.T.to_string())
rows = {}
for name, goal in LEARNING_GOALS.items():
    q = robot.ik(goal, orientation="down")
    residual = np.linalg.norm(robot.fk(q)[:3, 3] - goal)
    rows[name] = {**{j: round(float(v), 2) for j, v in zip(robot.joint_names, np.degrees(q), strict=True)},
                  "residual < 0.01 mm": bool(residual < 0.01), "within limits": bool(robot.within_limits(q))}
goal_postures = pd.DataFrame.from_dict(rows, orient="index")
print(goals_table().to_string())
print(goal_postures.to_string())

# %%
image = render_image(robot.ik(LEARNING_GOALS["A1"], orientation="down"), markers_mm=LEARNING_GOALS,
                     width=640, height=480, camera_distance_m=1.25, target_m=(0.22, 0.0, 0.28))
fig, ax = plt.subplots(figsize=(6.4, 4.8))
ax.imshow(image)
ax.set_axis_off()
ax.set_title("RV-2F-1D model in PyBullet at A1 (red: goals of Table B3.1)", fontsize=9)
ctx.save_figure(fig, "figure_rv2f_model", caption="URDF generated from Table B2.1, rendered by PyBullet's TinyRenderer")
plt.show()

# %% [markdown]
# ## Demonstrations
#
# Eq. B2.1 scales the Motoman phantom coordinates by 20 (one Motoman unit = 20 mm of the RV-2F frame; the kit
# applies the factor to z as well). Each demonstration is converted by inverse kinematics (tool down, the gripper
# orientation recorded relative to it) on one continuous branch and rejected, with the reason, if it leaves the
# reach, a joint range or a joint's maximum speed (which also catches paths through the wrist singularity).

# %%
demo_dir = ctx.data_out / "demonstrations"
if ctx.data_dir is None:
    selection = write_synthetic_demonstrations(demo_dir, n=n_demonstrations, n_learning=n_learning, seed=ctx.seed)
    data_source = "synthetic"
else:
    user = load_demonstrations(ctx.data_dir / "demonstrations" if (ctx.data_dir / "demonstrations").is_dir() else ctx.data_dir)
    for name, reason in user.skipped.items():
        print(f"skipped {name}: {reason}")
    selection = prepare_demonstrations(user.demonstrations, demo_dir, n_learning=n_learning, seed=ctx.seed)
    data_source = "user"
demos = load_learning_set(demo_dir)
ctx.save_table(selection, "demonstration_screening", caption="Demonstrations tested on the RV-2F: accepted or rejected (reason), learning set", data_source=data_source)

# %%
# NBVAL_CHECK_OUTPUT
print(f"{(selection['status'] == 'accepted').sum()} of {len(selection)} demonstrations executable by the RV-2F (thesis: 20 of 50)")
print(selection.loc[selection["status"] == "rejected", "reason"].str.replace(r"[-\d.]+", "#", regex=True).value_counts().to_string())
print("learning set:", ", ".join(d.demo_id for d in demos))

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for d in demos:
    flange = robot.fk(np.radians(d.q_deg))[:, :3, 3]
    axes[0].plot(flange[:, 0], flange[:, 2], lw=1)
    axes[1].plot(d.time_s, d.q_deg[:, 2], lw=1)
axes[0].plot(*LEARNING_GOALS["A1"][[0, 2]], "r*", ms=12, label="A1")
axes[0].set_xlabel("x (mm, RV-2F frame)")
axes[0].set_ylabel("z (mm)")
axes[0].legend()
axes[1].set_xlabel("time (s)")
axes[1].set_ylabel("J3 (deg)")
fig.suptitle("learning set: flange paths (side view) and J3", fontsize=9)
fig.tight_layout()
ctx.save_figure(fig, "figure_demonstrations", caption="The six learning-set demonstrations in the RV-2F frame and in joint space")
plt.show()

# %% [markdown]
# ## PCA, Varimax and the Magnitude of Contribution

# %%
model = build_skill_model([(d.time_s, d.q_deg) for d in demos], n_points=n_points, k_range=k_range,
                                 random_state=ctx.seed)
model.save(ctx.data_out / SKILL_MODEL_FILE)
b9_1 = table_b9_1(model.pca, model.rotated_loadings)
b9_2 = table_b9_2(model.pca, model.joint_names)
ctx.save_table(b9_1, "table_b9_1", caption="PCA extraction results (Total Variance Explained)", data_source=data_source)
ctx.save_table(b9_2, "table_b9_2", caption="PCA component matrix (unrotated), raw and rescaled", data_source=data_source)
moc_regenerated = table_2(model.moc_percent, model.joint_names)
ctx.save_table(moc_regenerated, "table_2_regenerated", caption="Joints magnitude of contribution (%), regenerated demonstrations", data_source=data_source)

thesis_b9 = load_thesis_b9()
moc_thesis = magnitude_of_contribution(thesis_b9["raw_loadings"], thesis_b9["initial_eigenvalues"])
ctx.save_table(table_2(moc_thesis), "table_2", caption="Joints magnitude of contribution (%) from the thesis's Tables B9.1-B9.2", data_source="thesis")

# %%
# NBVAL_CHECK_OUTPUT
print(b9_1.T.round(3).to_string())
print(b9_2.round(3).to_string())
print("Table 2 from the thesis's B9 values:", table_2(moc_thesis).round(2).to_string(), sep="\n")
print("Table 2, regenerated:", moc_regenerated.round(2).to_string(), sep="\n")
names = lambda idx: ", ".join(model.joint_names[i] for i in idx)
npc_thesis = non_principal_joints(moc_thesis)
print(f"non-principal joints (thesis B9): {names(npc_thesis)}, total MoC {moc_thesis[list(npc_thesis)].sum():.1f} %")
print(f"non-principal joints (regenerated): {names(model.non_principal)}, total MoC {model.moc_percent[list(model.non_principal)].sum():.1f} %")

# %%
fig = figure_variance_extracted(model)
ctx.save_figure(fig, "figure_13", caption="Variance extracted by PCA")
plt.show()

# %%
fig = figure_latent_data(model)
ctx.save_figure(fig, "figure_14", caption="Data distribution in normalized latent space")
plt.show()

# %% [markdown]
# ## Latent GMM, re-projection and GMR
#
# BIC (eq. 2.4) charges $T \ln N$ for $N$ independent samples. The aligned demonstrations are not independent
# samples: a demonstration's deviation from the mean demonstration persists over a good part of the reach, so
# neighbouring samples repeat each other, and counting all of them makes every extra Gaussian pay: BIC then selects
# the top of the range, whatever the range, and a denser resampling raises K further. The kit computes BIC on the
# effective sample size $N_\mathrm{eff} = N / \tau$, with $\tau$ the integrated autocorrelation time of the terms
# BIC sums (the per-sample log-likelihoods, as deviations from their mean over the demonstrations at the same
# instant; `stgmm_lib.skill.criterion_sample_size`). $N_\mathrm{eff}$ does not change with the resampling density.
# The table compares the selected model with the one selected when every sample counts and with the thesis's six
# Gaussians: how closely the GMR trajectory follows the mean demonstration, where it ends, and how smooth it is
# (log dimensionless jerk, 6.58 for one minimum-jerk movement; speed peaks per joint, 1 for one smooth movement).

# %%
# NBVAL_CHECK_OUTPUT
k_all = int(model.bic_all_samples.idxmin())
print(f"K = {model.latent_gmm.n_components} Gaussians by BIC on N_eff = {model.n_effective:.0f} of "
      f"{model.demonstrations_deg.shape[0] * model.demonstrations_deg.shape[1]} samples (thesis: 6), "
      f"latent dimension 1 + {model.n_components}; every sample counted: K = {k_all} of {min(k_range)}..{max(k_range)}")
learning = [(d.time_s, d.q_deg) for d in demos]
choices = {"BIC on N_eff (kit)": model,
           "BIC, every sample counted": build_skill_model(learning, n_points=n_points, k_range=[k_all],
                                                          random_state=ctx.seed, n_effective=None),
           "thesis: 6 Gaussians": build_skill_model(learning, n_points=n_points, k_range=[6], random_state=ctx.seed,
                                                    n_effective=None)}
rows = {}
for name, candidate in choices.items():
    end_posture = np.radians(candidate.generalized_trajectory()[1][-1])
    rows[name] = {"K": candidate.latent_gmm.n_components, **trajectory_quality(candidate),
                  "end from A1 (mm)": float(np.linalg.norm(robot.fk(end_posture)[:3, 3] - LEARNING_GOALS["A1"]))}
demo_smoothness = pd.concat([trajectory_smoothness(model.time_s, q) for q in model.demonstrations_deg])
rows["the demonstrations (median)"] = {"log_dimensionless_jerk": demo_smoothness["log_dimensionless_jerk"].median(),
                                       "velocity_peaks": demo_smoothness["velocity_peaks"].median()}
k_choice = pd.DataFrame.from_dict(rows, orient="index")
ctx.save_table(k_choice.round(3), "table_skill_model_k", data_source=data_source,
               caption="Latent GMM: K by BIC on the effective sample size, with every sample counted, and the "
                       "thesis's 6; GMR trajectory against the mean demonstration (deg), its end from A1 (mm), smoothness")
print(k_choice.round(2).to_string())

# %%
fig = figure_latent_gmm(model)
ctx.save_figure(fig, "figure_15", caption="GMM model on the centered latent space per feature")
plt.show()

# %%
fig = figure_joint_gmm(model)
ctx.save_figure(fig, "figure_16", caption="GMM re-projected to the original space per joint")
plt.show()

# %%
fig = figure_gmr(model)
ctx.save_figure(fig, "figure_17", caption="GMR generalized trajectory per joint")
plt.show()

# %% [markdown]
# ## The generalized trajectory on the simulated robot

# %%
# NBVAL_CHECK_OUTPUT
dt = 1.0 / 240.0
run = execute_trajectory(model.generalized_q_rad(dt), dt, goal_mm=LEARNING_GOALS["A1"])
print(f"end of reach: {run.goal_error_mm:.1f} mm from A1 (tracking error {run.end_tracking_error_mm:.2f} mm)")

# %%
fig, ax = plt.subplots(figsize=(6, 3.6))
ax.plot(run.time_s, run.tracking_error_mm)
ax.set_xlabel("time (s)")
ax.set_ylabel("tracking error (mm)")
ax.set_title(f"PyBullet position control; end {run.goal_error_mm:.1f} mm from A1", fontsize=9)
fig.tight_layout()
ctx.save_figure(fig, "figure_gmr_execution", caption="Tool tracking error of the generalized trajectory in PyBullet")
plt.show()

# %%
reference = load_reference()
printed_table_2 = reference[reference["table_id"] == "table_2"].set_index("column").loc[list(model.joint_names), "value"]
ctx.note(
    "## 06 robot skill model\n"
    "- Table B2.1 is kept as printed; Mitsubishi joint angles are `theta_DH = sign*q + offset` with signs "
    f"{JOINT_SIGNS.astype(int).tolist()} and offsets {JOINT_OFFSETS_DEG.tolist()} deg (J1 carries the half turn the "
    "elbow offset needs for goals in front); the RV-2F limits apply to q.\n"
    "- Eq. B2.1 (x 20) is applied to z as well; demonstrations are also rejected for exceeding the RV-2F joint speeds.\n"
    f"- {(selection['status'] == 'accepted').sum()} of {len(selection)} demonstrations executable (thesis 20 of 50).\n"
    f"- Table 2 from the thesis's B9 values: {np.round(moc_thesis, 2).tolist()} (printed {', '.join(printed_table_2)}).\n"
    f"- Regenerated: {model.n_components} components ({100 * np.cumsum(model.pca.explained_ratio)[model.n_components - 1]:.2f} % "
    f"of the variance; thesis 3, 99.57 %), K = {model.latent_gmm.n_components} by BIC on N_eff = {model.n_effective:.0f} "
    f"autocorrelated samples (thesis 6; {k_all} with every sample counted), non-principal "
    f"{names(model.non_principal)} (thesis J1, J4, J6); the GMR trajectory ends {run.goal_error_mm:.1f} mm from A1 in PyBullet.\n"
    "- Table B9.1 as printed is not internally consistent: the rotation sums of squares (177.411 + 401.328 + 9.127 = 587.87) "
    "exceed the extracted ones (585.3; an orthogonal rotation keeps the sum) and their percentages are printed as "
    "fractions of the rotated total (cumulative 1.000 vs 99.57 %). In Table B9.2 the rescaled loadings of components 2-3 "
    "are not the raw ones divided by one standard deviation per joint (e.g. J1: .013/.375 vs -2.032/-.915). The kit's "
    "tables follow SPSS (percent of the total variance; rescaled = raw / SD)."
)
