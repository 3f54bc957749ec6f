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
#
# Each step of the skill model is first written out in a few lines of numpy and checked against the library on the
# same input; then the library builds the model from the demonstrations:
#
# | step | thesis | written out here | library |
# |---|---|---|---|
# | PCA up to 98 % of the variance | 2.4.3.1, 4.3.4, Table B9.1 | eigen-decomposition of the joint covariance | `pca` |
# | Varimax rotation | 4.3.4, Table B9.1 | Kaiser's SVD iteration | `varimax` |
# | Magnitude of Contribution, non-principal joints | eq. 2.15, Table 2 | Exercise 1 | `magnitude_of_contribution`, `non_principal_joints` |
# | latent GMM re-projected to the joints | 4.3.4, Figure 16 | Exercise 2 | `build_skill_model` |
# | GMR of the joints on time | eqs. 2.5-2.7 (corrected), Figure 17 | responsibilities, conditional means and covariances | `SkillModel.generalized_trajectory` |
#
# Prerequisites: notebook 01 (EM, BIC, GMR for one angle and the errata of eqs. 2.5-2.7).

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # folder of demonstration CSVs, or None for synthetic demonstrations
n_demonstrations = 50  # synthetic phantom demonstrations generated (thesis: 50 tested)
n_learning = 6  # demonstrations drawn as the learning set (thesis: 6)
variance_threshold = 0.98  # PCA keeps components up to this share of the variance (thesis: 0.98)
moc_threshold_percent = 25.0  # non-principal joints: lowest MoC with cumulative MoC under this (thesis: 25 %)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from data_synth.demonstrations import write_synthetic_demonstrations
from stgmm_lib import GMM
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
    align_demonstrations,
    build_skill_model,
    figure_demonstrations,
    figure_gmr,
    figure_joint_gmm,
    figure_latent_data,
    figure_latent_gmm,
    figure_tracking_error,
    figure_variance_extracted,
    magnitude_of_contribution,
    non_principal_joints,
    pca,
    skill_model_settings,
    table_2,
    table_b9_1,
    table_b9_2,
    trajectory_quality,
    trajectory_smoothness,
    varimax,
)
from stgmm_lib.thesis import gmr_printed_forms, load_reference, load_thesis_b9

ctx = setup_notebook("06_robot_skill_model", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
settings = skill_model_settings(ctx.quick)  # the recipe notebook 07 rebuilds when this notebook has not run
n_points, k_range = settings.n_points, settings.k_range  # samples per demonstration; K (thesis: 2 to 30)
robot = RV2F()

# %% [markdown]
# **Try it.** Set `moc_threshold_percent = 30` in the parameter cell and run the notebook down to the MoC
# tables. J5 (MoC 23.4 %) then joins J1, J4 and J6 in the non-principal set (cumulative 27.5 % < 30 %), so
# notebook 07 would start learning with a joint that moves by 28 to 50 degrees in every reach. Then set
# `variance_threshold = 0.99` (and the MoC threshold back to 25): three components are kept instead of two (100.00 %
# of the variance instead of 98.34 %), as in the thesis, and the latent GMM becomes 4-D (time and three scores),
# yet MoC hardly moves (J3: 47.94 % to 47.93 %), because the third eigenvalue (24.2 deg²) is small beside the
# first (1298.8 deg²). (Numbers of a full run with the synthetic demonstrations.)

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
_ = ctx.save_table(selection, "demonstration_screening", caption="Demonstrations tested on the RV-2F: accepted or rejected (reason), learning set", data_source=data_source)

# %%
# NBVAL_CHECK_OUTPUT
print(f"{(selection['status'] == 'accepted').sum()} of {len(selection)} demonstrations executable by the RV-2F (thesis: 20 of 50)")
print(selection.loc[selection["status"] == "rejected", "reason"].str.replace(r"[-\d.]+", "#", regex=True).value_counts().to_string())
print("learning set:", ", ".join(d.demo_id for d in demos))

# %%
fig = figure_demonstrations(demos, robot, LEARNING_GOALS["A1"], goal_label="A1")
ctx.save_figure(fig, "figure_demonstrations", caption="The six learning-set demonstrations in the RV-2F frame and in joint space")
plt.show()

# %% [markdown]
# ## PCA, Varimax and the Magnitude of Contribution
#
# **Aligning.** Each demonstration is resampled to `n_points` samples over its own duration (the same phase
# $s \in [0, 1]$ in every demonstration); the common time axis runs to the mean duration. The samples of all
# demonstrations are stacked into $Q$, one row per sample, one column per joint (deg).
#
# **PCA** (section 2.4.3.1) diagonalises the covariance matrix of the joints,
#
# $$C = \frac{1}{N-1}\sum_{n=1}^{N}(q_n-\bar q)(q_n-\bar q)^\top = V\Lambda V^\top,
#   \qquad \lambda_1 \ge \lambda_2 \ge \dots \ge \lambda_6,$$
#
# and keeps the smallest number $k$ of components whose share of the variance reaches the threshold of 4.3.4:
#
# $$k = \min\Big\{m : \textstyle\sum_{j\le m}\lambda_j \big/ \sum_{j=1}^{6}\lambda_j \ge 0.98\Big\}.$$
#
# Table B9.1's eigenvalues are $546.69, 27.18, 11.45, 2.53, \dots$ deg²: $93.00 + 4.62 = 97.62\,\% < 98\,\%$, and
# with the third component $99.57\,\%$, so $k = 3$. SPSS's **component matrix** (Table B9.2, "Raw") holds the
# loadings $w_{ij} = v_{ij}\sqrt{\lambda_j}$ (deg), the covariances of the joints with the standardised
# components; "Rescaled" divides each row by the joint's standard deviation.
#
# **Varimax** (Kaiser 1958) rotates the $k$ columns of loadings, $B = WR$ with $R^\top R = I$, to maximise the
# variance of the squared loadings in each column, so each component loads on few joints. With Kaiser's
# normalisation the rows of $W$ are first scaled to unit length ($h_i$ = row norm):
#
# $$\max_{R}\ \sum_{j=1}^{k}\left[\frac1p\sum_{i=1}^{p}\tilde b_{ij}^{\,4}
#   - \Big(\frac1p\sum_{i=1}^{p}\tilde b_{ij}^{\,2}\Big)^2\right],\qquad \tilde B = H^{-1}WR,\quad p = 6.$$
#
# The iteration below is the usual one: each step solves for the orthogonal $R$ closest to the criterion's
# gradient (an SVD). An orthogonal rotation keeps the total of the squared loadings, so the "Rotation Sums of
# Squared Loadings" of Table B9.1 must add up to the extracted ones.

# %%
learning = [(d.time_s, d.q_deg) for d in demos]
time_s, aligned = align_demonstrations(learning, n_points=n_points)
Q = aligned.reshape(-1, 6)  # every sample of every demonstration, J1..J6 (deg)

eigenvalues, V = np.linalg.eigh(np.cov(Q, rowvar=False))
eigenvalues, V = eigenvalues[::-1], V[:, ::-1]  # descending
V = V * np.sign(V[np.abs(V).argmax(axis=0), np.arange(6)])  # SPSS's sign: the largest entry of each column positive
k = int(np.searchsorted(np.cumsum(eigenvalues) / eigenvalues.sum(), variance_threshold) + 1)
W = V[:, :k] * np.sqrt(eigenvalues[:k])  # raw component matrix (deg), Table B9.2


def varimax_teaching(W, n_iter=500):
    """Varimax with Kaiser normalisation: rotated loadings (p, k) and the rotation R (k, k)."""
    h = np.sqrt((W**2).sum(axis=1, keepdims=True))  # row norms
    A, R = W / h, np.eye(W.shape[1])
    for _ in range(n_iter):
        B = A @ R
        U, _, Vt = np.linalg.svd(A.T @ (B**3 - B * (B**2).sum(axis=0) / len(A)))
        R = U @ Vt
    return (A @ R) * h, R


W_rot, R = varimax_teaching(W)
lib_pca = pca(Q, threshold=variance_threshold)
assert lib_pca.n_components == k and np.allclose(lib_pca.eigenvalues, eigenvalues)
assert np.allclose(lib_pca.raw_loadings, W), "raw loadings differ from the library's pca"
assert np.allclose(varimax(lib_pca.raw_loadings)[0], W_rot, atol=1e-8), "rotation differs from the library's varimax"

# %%
# NBVAL_CHECK_OUTPUT
print(f"k = {k} components keep {100 * eigenvalues[:k].sum() / eigenvalues.sum():.2f} % of the variance")
print("teaching PCA and Varimax equal the library's pca and varimax: True")
print(f"sum of squared loadings: extracted {(W**2).sum():.3f}, rotated {(W_rot**2).sum():.3f} deg^2 (a rotation keeps it)")
print("per component, extracted:", np.round((W**2).sum(axis=0), 3), " rotated:", np.round((W_rot**2).sum(axis=0), 3))

# %% [markdown]
# The library builds the whole model from the same demonstrations: alignment, PCA and Varimax as above, the
# Magnitude of Contribution (below), the latent GMM by EM with K by BIC, its re-projection and GMR.

# %%
model = build_skill_model(learning, n_points=n_points, k_range=k_range, random_state=ctx.seed,
                          variance_threshold=variance_threshold, moc_threshold_percent=moc_threshold_percent)
model.save(ctx.data_out / SKILL_MODEL_FILE)
b9_1 = table_b9_1(model.pca, model.rotated_loadings)
b9_2 = table_b9_2(model.pca, model.joint_names)
ctx.save_table(b9_1, "table_b9_1", caption="PCA extraction results (Total Variance Explained)", data_source=data_source)
ctx.save_table(b9_2, "table_b9_2", caption="PCA component matrix (unrotated), raw and rescaled", data_source=data_source)
moc_regenerated = table_2(model.moc_percent, model.joint_names)
ctx.save_table(moc_regenerated, "table_2_regenerated", caption="Joints magnitude of contribution (%), regenerated demonstrations", data_source=data_source)

thesis_b9 = load_thesis_b9()
moc_thesis = magnitude_of_contribution(thesis_b9["raw_loadings"], thesis_b9["initial_eigenvalues"])
reference = load_reference()
printed_table_2 = reference[reference["table_id"] == "table_2"].set_index("column").loc[list(model.joint_names), "value"]
_ = ctx.save_table(table_2(moc_thesis), "table_2", caption="Joints magnitude of contribution (%) from the thesis's Tables B9.1-B9.2", data_source="thesis")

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

# %% [markdown]
# ### The Magnitude of Contribution (eq. 2.15) and two errata
#
# Each joint's contribution to the latent space weighs its loadings by the eigenvalues,
#
# $$\mathrm{MoC}(J_i) = \sqrt{\sum_{j=1}^{k}\left(w_{ji}\,\lambda_j\right)^2},$$
#
# normalised so that the six values add up to 100 %. With Table B9.2's raw loadings and Table B9.1's eigenvalues,
# J3's is $\sqrt{(17.638 \cdot 546.69)^2 + (-0.104 \cdot 27.18)^2 + (0.001 \cdot 11.45)^2} = 9642.5$ of a total of
# $21\,518.9$ over the six joints, i.e. $44.81\,\%$, Table 2's value. The non-principal joints are the lowest MoC
# whose cumulative MoC stays under 25 %: J6 (0.04 %), J4 (0.09 %) and J1 (5.16 %) add up to 5.3 %; adding J2
# (19.80 %) would give 25.1 %.
#
# **Eq. 2.15 names eigenvectors**, but $w$ must be the raw loadings $v_{ij}\sqrt{\lambda_j}$ for Table 2 to
# follow: the cell below computes both from the printed tables (the unit eigenvectors are the raw loadings divided
# by $\sqrt{\lambda_j}$) and compares them with the printed Table 2 at its two decimals. The first component
# dominates so strongly that the two differ only in the second decimal; with the eigenvectors J2 would be 19.81 %.
# The kit follows Table 2 (raw loadings).
#
# **Table B9.2's raw loadings are not those of Table B9.1's eigenvalues.** For unit eigenvectors the column sums of
# squares of the raw loadings are the eigenvalues, $\sum_i w_{ij}^2 = \lambda_j$; the printed columns give
# 516.3, 1.18 and 0.00 against 546.69, 27.18 and 11.45. The rescaled loadings are not the raw ones divided by one
# standard deviation per joint either: the implied SD of J1 is 2.22 deg from component 1 and 0.035 deg from
# component 2. (MoC is dominated by the first column, which is nearly consistent, so Table 2 is not affected.)

# %%
# NBVAL_CHECK_OUTPUT
lam_b9, W_b9 = thesis_b9["initial_eigenvalues"], thesis_b9["raw_loadings"]
eigvec_b9 = W_b9 / np.sqrt(lam_b9[: W_b9.shape[1]])  # unit eigenvectors implied by the printed loadings
moc_forms = pd.DataFrame({"printed Table 2": printed_table_2.astype(float).to_numpy(),
                          "from raw loadings (kit)": magnitude_of_contribution(W_b9, lam_b9),
                          "from eigenvectors (eq. 2.15 as printed)": magnitude_of_contribution(eigvec_b9, lam_b9)},
                         index=list(model.joint_names)).round(2)
print(moc_forms.T.to_string())
print("reproduces Table 2 at 2 decimals:", {c: bool(np.allclose(moc_forms[c], moc_forms["printed Table 2"])) for c in moc_forms.columns[1:]})
print("Table B9.2 column sums of squares:", np.round((W_b9**2).sum(axis=0), 2), "against eigenvalues", lam_b9[:3])
implied_sd = pd.DataFrame(W_b9[:, :2] / thesis_b9["rescaled_loadings"][:, :2], index=list(model.joint_names),
                          columns=["component 1", "component 2"])
print("SD of each joint implied by Table B9.2 (raw / rescaled), deg:", implied_sd.T.round(3).to_string(), sep="\n")

# %% [markdown]
# **Varimax is used only for Table B9.1.** Section 4.3.4 names Varimax as the rotation, but MoC is computed from
# the unrotated loadings (which reproduce Table 2, above), and the latent GMM is fitted to the unrotated scores;
# the kit does the same.
#
# **Try it.** In a new cell, compute MoC from the rotated loadings,
# `m = magnitude_of_contribution(model.rotated_loadings, model.pca.eigenvalues)`, and `non_principal_joints(m)`.
# In a full run the MoC become 1.41, 32.24, 49.21, 0.00, 17.12 and 0.01 % (J1-J6; unrotated 4.01, 24.61, 47.94,
# 0.02, 23.41, 0.02 %), and J5 joins the non-principal set (J1, J4, J5, J6, cumulative 18.5 %): the choice of
# loadings in eq. 2.15 changes notebook 07's initial action space.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex06_moc_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): the Magnitude of Contribution and the non-principal joints
#
# Write `moc_and_non_principal(loadings, eigenvalues, threshold_percent)`. It takes a component matrix `loadings`
# of shape (6, k) in degrees (one row per joint), the eigenvalues (at least k of them, deg²) and a threshold in
# percent. It returns
#
# 1. the MoC of every joint in percent, shape (6,), by eq. 2.15 normalised to a sum of 100:
#    $\mathrm{MoC}(J_i) = 100\,m_i/\sum_l m_l$ with $m_i = \sqrt{\sum_{j=1}^{k}(w_{ij}\lambda_j)^2}$;
# 2. the non-principal joints as a sorted tuple of 0-based indices: take the joints in increasing order of MoC
#    while their cumulative MoC stays below `threshold_percent`.
#
# Use plain numpy. The cell after yours checks your function on the thesis's Tables B9.1-B9.2 first (where it must
# give the printed Table 2 and J1, J4, J6), then against the library's `magnitude_of_contribution` and
# `non_principal_joints` on the regenerated model and with thresholds of 10 and 30 %.
#
# <details><summary>Hint</summary>
#
# `loadings * eigenvalues[:k]` weights column $j$ by $\lambda_j$ (broadcasting over the rows); square, sum over the
# columns, take the root: $m_i$. For the rule, `order = np.argsort(moc)` lists the joints from the smallest MoC,
# `np.cumsum(moc[order]) < threshold_percent` says which of them to keep.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex06_moc", "locked": false, "schema_version": 3, "solution": true, "task": false}
def moc_and_non_principal(loadings, eigenvalues, threshold_percent=25.0):
    """MoC per joint in percent, shape (6,), and the non-principal joints (sorted tuple of 0-based indices)."""
    ### BEGIN SOLUTION
    k = loadings.shape[1]
    m = np.sqrt(((loadings * eigenvalues[:k]) ** 2).sum(axis=1))
    moc = 100 * m / m.sum()
    order = np.argsort(moc, kind="stable")
    non_principal = order[np.cumsum(moc[order]) < threshold_percent]
    ### END SOLUTION
    return moc, tuple(sorted(int(i) for i in non_principal))


# %% nbgrader={"grade": true, "grade_id": "ex06_moc_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    my_moc, my_npc = moc_and_non_principal(model.pca.raw_loadings, model.pca.eigenvalues, moc_threshold_percent)
    assert np.shape(my_moc) == (6,), f"MoC must have one value per joint, yours has shape {np.shape(my_moc)}"
    assert np.isclose(np.sum(my_moc), 100.0), f"MoC must add up to 100 %, yours to {np.sum(my_moc):.4g}: normalise m_i"
    thesis_moc, thesis_npc = moc_and_non_principal(thesis_b9["raw_loadings"], thesis_b9["initial_eigenvalues"])
    assert np.allclose(np.round(thesis_moc, 2), printed_table_2.astype(float).to_numpy()), (
        f"from Tables B9.1-B9.2 your MoC is {np.round(thesis_moc, 2).tolist()}, the printed Table 2 "
        f"{printed_table_2.tolist()}: weight each loading w_ij by its eigenvalue λ_j, use the first k eigenvalues only, "
        "and normalise to a sum of 100")
    assert thesis_npc == (0, 3, 5), (
        f"the thesis's non-principal joints are J1, J4 and J6, (0, 3, 5), yours {thesis_npc}: add up the smallest "
        "MoC first and keep the joints while the sum stays below the threshold")
    assert np.allclose(my_moc, magnitude_of_contribution(model.pca.raw_loadings, model.pca.eigenvalues)), (
        "the regenerated model: MoC differs from the library's magnitude_of_contribution")
    assert my_npc == model.non_principal, f"non-principal joints {my_npc}, the library's {model.non_principal}"
    for threshold in (10.0, 30.0):
        _, npc = moc_and_non_principal(model.pca.raw_loadings, model.pca.eigenvalues, threshold)
        assert npc == non_principal_joints(model.moc_percent, threshold_percent=threshold), (
            f"threshold {threshold:g} %: {npc}, the library's {non_principal_joints(model.moc_percent, threshold_percent=threshold)}")
    print("moc_and_non_principal matches the library and reproduces Table 2 from Tables B9.1-B9.2")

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
choices = {"BIC on N_eff (kit)": model,
           "BIC, every sample counted": build_skill_model(learning, n_points=n_points, k_range=[k_all],
                                                          random_state=ctx.seed, n_effective=None,
                                                          variance_threshold=variance_threshold),
           "thesis: 6 Gaussians": build_skill_model(learning, n_points=n_points, k_range=[6], random_state=ctx.seed,
                                                    n_effective=None, variance_threshold=variance_threshold)}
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

# %% [markdown]
# ### Back to the joints: re-projecting the latent GMM
#
# The GMM lives in $(t, z)$ with $z = V_k^\top(q - \bar q)$ the $k$ centred scores. A sample maps back by
# $q = \bar q + V_k z$, an affine map of a Gaussian, so each component maps to a Gaussian over $(t, q)$:
#
# $$\mu^{(q)}_i = \begin{pmatrix}0\\ \bar q\end{pmatrix} + A\,\mu^{(z)}_i,\qquad
#   \Sigma^{(q)}_i = A\,\Sigma^{(z)}_i A^\top + \begin{pmatrix}0 & 0\\ 0 & V_d\Lambda_d V_d^\top\end{pmatrix},\qquad
#   A = \begin{pmatrix}1 & 0\\ 0 & V_k\end{pmatrix}.$$
#
# $A\Sigma^{(z)}_iA^\top$ alone has rank $1 + k$ in 7 dimensions: a 7-D Gaussian with that covariance has no
# density, and GMR (below) could not condition on it. The kit adds the covariance of the discarded components,
# $V_d\Lambda_d V_d^\top$ (the $6 - k$ eigenvectors and eigenvalues not kept, each eigenvalue at least
# $10^{-6}$ deg²; `model.residual_covariance`), which is what the PCA left out of every sample. The thesis does not
# say how it re-projected.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex06_reproject_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): re-project one latent Gaussian to joint space
#
# Write `reproject(mean_z, cov_z, q_mean, V_k, residual_cov)`: `mean_z` (1 + k,) and `cov_z` (1 + k, 1 + k) are one
# component of the latent GMM over (time s, scores deg); `q_mean` (6,) is the joints' mean (deg), `V_k` (6, k) the
# kept eigenvectors and `residual_cov` (6, 6) the covariance of the discarded components (deg²). Return the
# component's mean (7,) and covariance (7, 7) over (time, J1..J6) by the equations above. The cell after yours
# checks, for every component, that without the residual term the covariance would be singular, that with it the
# covariance is positive definite, and then your mean and covariance against the library's `model.joint_gmm`.
#
# <details><summary>Hint</summary>
#
# Build the (7, 1 + k) matrix $A$ with a 1 in the corner (time maps to time) and `V_k` in the lower right block;
# the mean is `np.concatenate([[0.0], q_mean]) + A @ mean_z` and the covariance `A @ cov_z @ A.T`, to whose
# joints' block (`[1:, 1:]`) the residual covariance is added.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex06_reproject", "locked": false, "schema_version": 3, "solution": true, "task": false}
def reproject(mean_z, cov_z, q_mean, V_k, residual_cov):
    """Mean (7,) and covariance (7, 7) over (time s, J1..J6 deg) of one latent component."""
    ### BEGIN SOLUTION
    k = V_k.shape[1]
    A = np.zeros((7, 1 + k))
    A[0, 0] = 1.0
    A[1:, 1:] = V_k
    mean = np.concatenate([[0.0], q_mean]) + A @ mean_z
    cov = A @ cov_z @ A.T
    cov[1:, 1:] += residual_cov
    ### END SOLUTION
    return mean, cov


# %% nbgrader={"grade": true, "grade_id": "ex06_reproject_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    V_kept = model.pca.eigenvectors[:, : model.n_components]
    for i in range(model.latent_gmm.n_components):
        args = (model.latent_gmm.means[i], model.latent_gmm.covariances[i], model.pca.mean, V_kept)
        my_mean, my_cov = reproject(*args, model.residual_covariance)
        assert np.shape(my_mean) == (7,) and np.shape(my_cov) == (7, 7), (
            f"component {i}: shapes {np.shape(my_mean)} and {np.shape(my_cov)}, expected (7,) and (7, 7): time and J1..J6")
        _, bare = reproject(*args, np.zeros((6, 6)))
        rank = np.linalg.matrix_rank(bare, tol=1e-9 * np.abs(bare).max())
        assert rank == 1 + model.n_components, (
            f"component {i}: without the residual term the covariance must have rank 1 + k = {1 + model.n_components} "
            f"(time and k scores), yours {rank}: it is A Σ_z Aᵀ with A = [[1, 0], [0, V_k]]")
        assert np.linalg.eigvalsh(my_cov).min() > 0, (
            f"component {i}: covariance not positive definite: add the residual covariance to the joints' block")
        assert np.allclose(my_mean, model.joint_gmm.means[i]), (
            f"component {i}: the mean differs from the library's; the joints' mean is q_mean + V_k μ_scores, time stays")
        assert np.allclose(my_cov, model.joint_gmm.covariances[i]), f"component {i}: the covariance differs from the library's"
    print(f"reproject matches the library on all {model.latent_gmm.n_components} components")

# %% [markdown]
# Figure 16 draws every joint on its own vertical scale, so J4 and J6, which move by less than half a degree in the
# demonstrations, look as busy as J3, which moves by more than a hundred; each panel's title gives the joint's
# range. The ellipses of J1, J4 and J6 are almost entirely the discarded components' variance added in the
# re-projection (95 to 99 % of their variance in a full run): the two kept components carry little of these joints.

# %%
fig = figure_joint_gmm(model)
ctx.save_figure(fig, "figure_16", caption="GMM re-projected to the original space per joint")
plt.show()

# %%
fig = figure_gmr(model)
ctx.save_figure(fig, "figure_17", caption="GMR generalized trajectory per joint")
plt.show()

# %% [markdown]
# ### GMR written out (eqs. 2.5-2.7 as corrected)
#
# The generalized trajectory conditions the 7-D joint-space mixture on time. For component $i$, with the input
# block $\Sigma_{t,i}$ (time) and the output block $\Sigma_{s,i}$ (the six joints), eq. 2.5 as corrected
# (notebook 01) gives a conditional mean and covariance,
#
# $$\hat\xi_{s,i}(t) = \mu_{s,i} + \Sigma_{st,i}\,\Sigma_{t,i}^{-1}(t-\mu_{t,i}),\qquad
#   \hat\Sigma_{s,i} = \Sigma_{s,i} - \Sigma_{st,i}\,\Sigma_{t,i}^{-1}\,\Sigma_{ts,i},$$
#
# the responsibilities include the weights (eq. 2.6 as corrected),
# $r_i(t) = w_i\,\mathcal N(t\,|\,\mu_{t,i},\Sigma_{t,i}) / \sum_j w_j\,\mathcal N(t\,|\,\mu_{t,j},\Sigma_{t,j})$,
# and the mixture gives the mean and, by the law of total variance, the covariance of the trajectory:
#
# $$\hat\xi_s(t) = \sum_i r_i\,\hat\xi_{s,i},\qquad
#   \hat\Sigma_s(t) = \sum_i r_i\left(\hat\Sigma_{s,i} + (\hat\xi_{s,i}-\hat\xi_s)(\hat\xi_{s,i}-\hat\xi_s)^\top\right).$$
#
# In a dozen lines of numpy, checked against the library's `generalized_trajectory` on the model above:

# %%
def gmr_teaching(gmm, t):
    """GMR of dimensions 1.. on dimension 0: mean (T, D-1) and covariance (T, D-1, D-1)."""
    w, mu, S = gmm.weights, gmm.means, gmm.covariances
    var_t = S[:, 0, 0]  # Sigma_t,i, shape (K,)
    log_p = np.log(w) - 0.5 * np.log(2 * np.pi * var_t) - 0.5 * (t[:, None] - mu[:, 0]) ** 2 / var_t
    r = np.exp(log_p - log_p.max(axis=1, keepdims=True))
    r /= r.sum(axis=1, keepdims=True)  # eq. 2.6 with the weights, shape (T, K)
    gain = S[:, 1:, 0] / var_t[:, None]  # Sigma_st,i Sigma_t,i^-1, shape (K, D-1)
    means_i = mu[:, 1:] + gain * (t[:, None, None] - mu[:, 0, None])  # eq. 2.5 mean, shape (T, K, D-1)
    covs_i = S[:, 1:, 1:] - gain[:, :, None] * S[:, None, 0, 1:]  # eq. 2.5 covariance, with the minus
    mean = np.einsum("tk,tkd->td", r, means_i)  # eq. 2.7 mean
    spread = means_i - mean[:, None, :]
    cov = np.einsum("tk,kde->tde", r, covs_i) + np.einsum("tk,tkd,tke->tde", r, spread, spread)
    return mean, cov


t_gmr, mean_lib, cov_lib = model.generalized_trajectory()
mean_mine, cov_mine = gmr_teaching(model.joint_gmm, t_gmr)
assert np.allclose(mean_mine, mean_lib) and np.allclose(cov_mine, cov_lib), "teaching GMR differs from the library"
print(f"max |difference|: mean {np.abs(mean_mine - mean_lib).max():.0e} deg, covariance {np.abs(cov_mine - cov_lib).max():.0e} deg^2")

# %%
# NBVAL_CHECK_OUTPUT
print(f"teaching GMR equals generalized_trajectory at {t_gmr.size} times (to 1e-8 deg):",
      bool(np.abs(mean_mine - mean_lib).max() < 1e-8))

# %% [markdown]
# **What the printed equations would do here.** `gmr_printed_forms` (notebook 01) switches the printed forms back
# on, one at a time, for one output; conditioning the 7-D mixture on time and keeping one joint is the same as
# conditioning its (time, joint) marginal, so it applies joint by joint. The printed mean of eq. 2.5 has the gain
# $\Sigma_{st}\Sigma_{st}^{-1} = 1$: here that is 1 deg per second for every component, whatever the slope, which is
# not even in the units of the data. The plus sign of the printed covariance widens the band, and the responsibilities
# without the weights (eq. 2.6 as printed) shift the mean.

# %%
# NBVAL_CHECK_OUTPUT
rows, corrected_is_library = {}, []
for j, joint in enumerate(model.joint_names, start=1):
    marginal = GMM(model.joint_gmm.weights, model.joint_gmm.means[:, [0, j]], model.joint_gmm.covariances[:, [0, j]][:, :, [0, j]])
    m_ok, v_ok = gmr_printed_forms(marginal, t_gmr)
    corrected_is_library.append(np.allclose(m_ok, mean_lib[:, j - 1]) and np.allclose(v_ok, cov_lib[:, j - 1, j - 1]))
    rows[joint] = {"shift 2.5 mean": np.abs(gmr_printed_forms(marginal, t_gmr, printed_mean=True)[0] - m_ok).max(),
                   "shift 2.6": np.abs(gmr_printed_forms(marginal, t_gmr, weights=False)[0] - m_ok).max(),
                   "SD corrected": np.sqrt(v_ok).mean(),
                   "SD 2.5 cov. (+)": np.sqrt(gmr_printed_forms(marginal, t_gmr, printed_var=True)[1]).mean(),
                   "SD 2.7 mixing": np.sqrt(gmr_printed_forms(marginal, t_gmr, mixing="calinon")[1]).mean()}
print("with every switch on 'correct', gmr_printed_forms equals the library for every joint:", all(corrected_is_library))
print("largest shift of the mean by a printed form, and mean SD of the trajectory with each form (deg):")
print(pd.DataFrame(rows).T.round(2).to_string())

# %% [markdown]
# The last column is eq. 2.7's $\sum_i r_i^2\hat\Sigma_{s,i}$, which notebook 01 shows to be too narrow.
#
# **Try it.** In the cell that checks the teaching GMR, call `model.generalized_trajectory(covariance="calinon")`
# and compare the mean of `np.sqrt(np.diagonal(cov_lib, axis1=1, axis2=2))` over time with the spread of the
# demonstrations around their mean, `model.demonstrations_deg.std(axis=0).mean(axis=0)`. In a full run (K = 5) the
# SD of J2 falls from 7.91 deg (total variance) to 5.17 deg, against a spread of the demonstrations of 7.44 deg
# (J3: 6.93, 4.79 and 6.04 deg). With the 29 Gaussians that BIC picks when every sample counts (the table above),
# eq. 2.7 gives 0.70 deg for J2 against 7.78 deg: the more components share an instant, the more
# $\sum_i r_i^2 < 1$ shrinks the band below the variability it is meant to describe.

# %% [markdown]
# ## The generalized trajectory on the simulated robot
#
# PyBullet executes the GMR trajectory, sampled at 240 Hz as the phantoms were recorded (Appendix B2), under
# position control. Two different errors are reported at the end of the reach: the **tracking error**, between
# the executed and the commanded tool position (how well the simulated controller follows), and the **goal
# error**, between the executed end position and A1. The goal error is almost entirely the commanded
# trajectory's own end bias: GMR averages six demonstrations that end a little apart, so its end posture is a
# few millimetres from the grasp point before the robot moves at all (the cell below computes both).

# %%
# NBVAL_CHECK_OUTPUT
dt = 1.0 / 240.0
run = execute_trajectory(model.generalized_q_rad(dt), dt, goal_mm=LEARNING_GOALS["A1"])
gmr_end_bias_mm = np.linalg.norm(robot.fk(model.generalized_q_rad(dt)[-1])[:3, 3] - LEARNING_GOALS["A1"])
print(f"end of reach: {run.goal_error_mm:.1f} mm from A1 (tracking error {run.end_tracking_error_mm:.2f} mm)")
print(f"the commanded GMR end posture itself is {gmr_end_bias_mm:.1f} mm from A1 (forward kinematics, no simulation)")

# %%
fig = figure_tracking_error(run, goal_label="A1")
ctx.save_figure(fig, "figure_gmr_execution", caption="Tool tracking error of the generalized trajectory in PyBullet")
plt.show()

# %% [markdown]
# **Try it.** Pass `goal_mm=LEARNING_GOALS["B1"]` to `execute_trajectory` in the cell above. The end of the reach is
# then 66.6 mm from B1 (the 65 mm side step of Table B3.1), with the same tracking error of 0.00 mm: the
# demonstrated skill reaches A1 only. Notebook 07 adapts it to the other goals by reinforcement learning, changing
# the end posture of the non-principal joints first.

# %% [markdown]
# ## What to take away
#
# * PCA of the six joints is an eigen-decomposition of their covariance; the component matrix SPSS prints holds the
#   loadings $v_{ij}\sqrt{\lambda_j}$, and an orthogonal rotation such as Varimax redistributes their squares
#   among the components without changing the total.
# * Eq. 2.15 weighs those loadings by the eigenvalues. Table 2 follows from the raw loadings, not from the
#   eigenvectors the equation names, and the non-principal joints are the least contributing ones up to 25 %.
# * The latent GMM maps back to the joints by an affine map of each Gaussian, plus the variance PCA discarded;
#   GMR then conditions on time with eqs. 2.5-2.7 as corrected, and the printed forms would shift the mean by
#   several degrees and widen or shrink the band.
# * The generalized trajectory reaches the demonstrated goal A1 (a few millimetres of GMR bias, no tracking
#   error); reaching the other goals is notebook 07's task.
#
# The note below goes to the reproduction report; it renders the numbers of this run.

# %%
_ = ctx.note(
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
