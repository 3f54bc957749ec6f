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
# # 07 - Robot adaptation by reinforcement learning (thesis 2.4.2, 4.2-4.4, Appendices B3-B4)
#
# The generalized reach-to-grasp trajectory of the latent skill model (notebook 06) is adapted to the five new
# grasp points of Table B3.1 by gradient-descent SARSA(λ) over tile-coded features, with the two action-space
# strategies of chapter 4: **Static_AS** (Zhang, Zhang and Parker's action space decomposition: start with the
# non-principal joints, abort and re-learn with one more random joint after 2000 trials) and **Dynamic_AS** (the
# thesis's method: grow the action space in order of `mu_i = 1 - MoC(J_i)` when the accumulated reward stalls,
# keeping what was learned, with the adaptive ε-greedy of eqs. 4.1-4.2). The learner is first checked on Mountain
# Car against Sutton and Barto's Figure 12.10. The task is defined in `environment_docs/rl_adaptation_task.md`.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # not used: the skill model comes from out_dir/data (notebook 06) or is rebuilt
n_jobs = -1  # joblib workers for the experiment and the Mountain Car sweep
sensitivity_runs = 2  # runs per goal, algorithm and variant of the sensitivity table (full mode)
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here

# %%
import matplotlib.pyplot as plt
import numpy as np

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.rl import (
    DEFAULT_SETTINGS,
    GOAL_ORDER,
    SETTINGS_VARIANTS,
    THESIS_ROW,
    THESIS_TABLE_2_MOC,
    THESIS_NON_PRINCIPAL_GOALS,
    THESIS_PARAMETERS,
    ExperimentSetup,
    adapted_trajectory,
    cartesian_non_principal,
    closest_variant,
    expansion_order,
    flange_position,
    grouping_table,
    hypotheses_table,
    hypothesis_verdicts,
    joint_label,
    means_beside_thesis,
    mountain_car_sweep,
    outcomes_table,
    pairing_summary,
    reachability_table,
    run_sensitivity,
    sensitivity_table,
    single_joint_reach,
    swapped_non_principal,
    table_b4_1,
    trials_long_format,
)
from stgmm_lib.robot import LEARNING_GOALS, RV2F, execute_trajectory, render_image
from stgmm_lib.skill import magnitude_of_contribution
from stgmm_lib.thesis import CHAPTER_4_ERRATA, epsilon_lemma_numbers, load_thesis_b9, load_thesis_rl_trials
from stgmm_lib.workflow import load_or_build_skill_model, load_or_run_procedures

ctx = setup_notebook("07_rl_adaptation", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
goals = ("B1", "A2") if ctx.quick else GOAL_ORDER
n_runs = 1 if ctx.quick else 10
mc_lams = (0.0, 0.9) if ctx.quick else (0.0, 0.68, 0.84, 0.92, 0.96, 0.99)
mc_alphas = (0.4, 1.2) if ctx.quick else (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6)
mc_runs = 1 if ctx.quick else 10

# %% [markdown]
# ## The learner on Mountain Car (Sutton and Barto 2018, Figure 12.10)
#
# SARSA(λ) with replacing traces, 8 tilings of 8 x 8 tiles (asymmetric offsets), γ = 1, ε = 0 (zero initial weights
# are optimistic), step size α/8 per tiling; the measure is the mean number of steps per episode over the first
# 50 episodes. In the book the curves are U-shaped in α, intermediate λ (about 0.84-0.96) learn fastest, λ = 0 is
# clearly slower and λ close to 1 degrades at large α; the levels are a few hundred steps per episode (compare with
# the printed figure: the book's values are not copied here).
#
# The learner is the kernel in `stgmm_lib/rl/kernel.py`, worth reading beside this notebook: plain loops that carry
# the equation numbers of section 2.4.2.2 in their comments (the ε-greedy choice among the allowed actions, the TD
# error of eq. 2.14, the traces of eqs. 2.12 and 2.14, the weight update of eq. 2.13). numba compiles them on first
# use and keeps the machine code, so Mountain Car here and the robot below (the same kernel) run at about a
# microsecond per step; without numba the same code runs as plain Python. Every action choice takes exactly two
# numbers from the run's random stream.

# %%
sweep = mountain_car_sweep(mc_alphas, mc_lams, n_runs=mc_runs, n_episodes=50, seed=ctx.seed, n_jobs=n_jobs)
fig, ax = plt.subplots(figsize=(6.5, 4.2))
for lam, cell in sweep.groupby("lam"):
    ax.errorbar(cell["alpha"], cell["mean_steps"], yerr=cell["sem"] if mc_runs > 1 else None, marker="o",
                capsize=2, label=f"λ = {lam:g}")
if sweep["mean_steps"].max() > 450:  # diverging cells (large α with λ near 1) are cut off, as in the book
    ax.set_ylim(min(150.0, sweep["mean_steps"].min() - 10), 450)
ax.set_xlabel("α × number of tilings (8)")
ax.set_ylabel("steps per episode, mean of first 50 episodes")
ax.set_title(f"Mountain Car, SARSA(λ) with replacing traces ({mc_runs} run(s) per point)", fontsize=9)
ax.legend(fontsize=8)
fig.tight_layout()
ctx.save_figure(fig, "figure_mountain_car_alpha_lambda",
                caption="Mountain Car: mean steps per episode over the first 50 episodes against α for several λ (cf. Sutton and Barto 2018, Fig. 12.10)")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
print(sweep.pivot(index="lam", columns="alpha", values="mean_steps").round(0).to_string())
best = sweep.loc[sweep["mean_steps"].idxmin()]
print(f"best: λ = {best['lam']:g}, α×8 = {best['alpha']:g}: {best['mean_steps']:.0f} steps per episode")

# %% [markdown]
# ## The skill model and the kinematic argument
#
# The initial policy is the GMR trajectory of notebook 06 (`out_dir/data/skill_model.npz`; rebuilt from the
# synthetic demonstrations when missing). Its MoC values decide the initial action space (the non-principal joints)
# and, for Dynamic_AS, the entrance order of the other joints.
#
# Which joints can move the flange from the end of the generalized trajectory (at A1) to each goal? J1 turns the
# arm about the vertical axis: it shifts the grasp point sideways (B1, C1 are a J1 rotation of about ±8.2 deg) but
# cannot raise it. J6 rolls the flange about its own axis and does not move the flange point at all; J4 rolls the
# wrist and moves it on a circle of radius 70 mm · sin(J5). Raising the tool by 200 mm (A2, B2, C2) needs the
# shoulder J2 or the elbow J3 (J5 alone moves the flange by at most 140 mm, twice its 70 mm lever).

# %%
model = load_or_build_skill_model(ctx.data_out, seed=ctx.seed, quick=ctx.quick)
setup = ExperimentSetup.from_skill_model(model)
robot = RV2F()
end_posture = setup.trajectory[-1]
non_principal = setup.non_principal
principal = [j for j in range(6) if j not in non_principal]
joint_sets = [non_principal] + [tuple(sorted(non_principal + (j,))) for j in principal] + [tuple(range(6))]
reach = reachability_table(end_posture, {g: LEARNING_GOALS[g] for g in GOAL_ORDER}, joint_sets, flange_position,
                           robot.joint_limits)
single = single_joint_reach(end_posture, flange_position, robot.joint_limits)
ctx.save_table(reach.round(1), "table_rl_reachability",
               caption="Closest approach (mm) of the flange to each goal when only the listed joints move from the end of the generalized trajectory",
               data_source="synthetic")
ctx.save_table(single.round(1), "table_rl_single_joint_reach",
               caption="Largest rise, sideways shift and displacement (mm) of the flange produced by each joint alone",
               data_source="synthetic")
tolerance = setup.task("B1").tolerance_mm
inside = [g for g in GOAL_ORDER if reach.loc[joint_label(non_principal), g] <= tolerance]
outside = [g for g in GOAL_ORDER if g not in inside]

# %%
# NBVAL_CHECK_OUTPUT
entrance_order = [f"J{j + 1}" for j in setup.entrance_order(DEFAULT_SETTINGS)]
model_order = [f"J{j + 1}" for j in expansion_order(setup.moc, non_principal)]
print("MoC (%):", ", ".join(f"{j} {v:.2f}" for j, v in zip(model.joint_names, model.moc_percent, strict=True)))
print("non-principal joints:", joint_label(non_principal), "| Dynamic_AS entrance order (thesis Table 2, highest mu "
      "first):", ", ".join(entrance_order), "| by the regenerated MoC:", ", ".join(model_order))
print(single.round(0).to_string())
print(reach.round(0).to_string())
print(f"within the non-principal joints (closest approach <= {tolerance:g} mm): {inside}; need principal joints: {outside}")

# %%
rise_mm = float(LEARNING_GOALS["A2"][2] - LEARNING_GOALS["A1"][2])
shift_mm = float(abs(LEARNING_GOALS["B1"][1] - LEARNING_GOALS["A1"][1]))
ctx.note(
    "## Which goals need the principal joints\n"
    f"From the end of the generalized trajectory, the non-principal joints {joint_label(non_principal)} bring the "
    f"flange within {tolerance:g} mm of {', '.join(inside)} only; {', '.join(outside)} need a principal joint. "
    "J1 rotates the arm about the vertical axis (sideways, no height); J6 does not move the flange point; J4 moves it "
    f"on a circle of radius 70 mm · sin(J5) (largest rise {single.loc['J4', 'max rise (mm)']:.0f} mm). Raising the "
    f"grasp point by {rise_mm:.0f} mm needs J2 (up to {single.loc['J2', 'max rise (mm)']:.0f} mm) or J3 "
    f"({single.loc['J3', 'max rise (mm)']:.0f} mm); J5 alone gives at most {single.loc['J5', 'max rise (mm)']:.0f} mm. "
    "**This is the opposite of the thesis's grouping**, which treats the *high-middle* goal A2 as learnable in the "
    "non-principal space and the side goals B1, C1 (and B2, C2) as needing the principal space. With Table B2.1's "
    f"kinematics and the non-principal set {joint_label(non_principal)}, a {rise_mm:.0f} mm rise cannot come from "
    f"these joints, whereas a {shift_mm:.0f} mm sideways shift is a J1 rotation."
)

# %% [markdown]
# ## The experiment (thesis 4.3.4): every goal x algorithm x run, executed in PyBullet
#
# Both algorithms use the thesis parameters (printed below; α is divided by the 8 tilings). A trial is one episode
# of at most 200 one-degree joint increments starting from the generalized trajectory; reward −‖s* − s_t‖ (mm);
# learning has converged when the greedy policy has reached the goal (≤ 10 mm) after 10 consecutive trials. What
# the thesis leaves open is the kit's default reading (`DEFAULT_SETTINGS`, printed below; every field with the
# thesis line it reads in `environment_docs/rl_adaptation_task.md`): every action value starts at the realistic
# `Q0 = −d0 / (1 − γ)` (d0 the starting distance from the goal, mm: the return of standing still), accumulating
# traces (eq. 2.12), the thesis's entrance order J2, J5, J3 (Table 2), and the adaptive ε of eqs. 4.1–4.2 applied
# after every SARSA step with the value change in units of d0.
# Every learned trajectory is then executed in PyBullet. Further below: learning curves of run 1 of every goal. The
# procedures are cached in `out_dir/cache/rl/`, keyed by the skill model, the settings and the learner's code, so a
# re-run with the same inputs reads them instead of learning again.

# %%
# NBVAL_CHECK_OUTPUT
print("thesis parameters:", ", ".join(f"{k} = {v:g}" for k, v in THESIS_PARAMETERS.items()))
print("open choices (default):", ", ".join(f"{k} = {v}" for k, v in DEFAULT_SETTINGS.as_dict().items()))
print("starting distance d0 and Q0 per goal (mm):",
      ", ".join(f"{g} {setup.task(g).start_distance_mm:.0f} / {DEFAULT_SETTINGS.initial_value_mm(setup.task(g).start_distance_mm, THESIS_PARAMETERS['gamma']):.0f}" for g in goals))

# %%
outcomes = load_or_run_procedures(setup, goals=goals, n_runs=n_runs, seed=ctx.seed, n_jobs=n_jobs,
                                  cache_dir=ctx.out_dir / "cache" / "rl")
results = outcomes_table(outcomes)
ctx.save_table(results.set_index(results["goal"] + " | " + results["algorithm"] + " | " + results["run"].astype(str))
               .drop(columns=["goal", "algorithm", "run"]).round(3),
               "table_rl_procedures", caption="Every learning procedure: trials to convergence, final error, action space, PyBullet check",
               data_source="synthetic")
b4_1 = table_b4_1(results)
ctx.save_table(b4_1, "table_b4_1", caption="Reinforcement learning results per goal: trials to convergence per run and algorithm (regenerated)",
               data_source="synthetic")
trials_long_format(results).to_csv(ctx.data_out / "rl_trials_regenerated.csv", index=False)

# %%
# NBVAL_CHECK_OUTPUT
print(f"{len(results)} procedures: converged {int(results['converged'].sum())}, "
      f"PyBullet execution within {tolerance:g} mm of the goal {int(results['pybullet_reached'].sum())}")
print(f"largest final error: numpy {results['final_error_mm'].max():.1f} mm, PyBullet {results['pybullet_error_mm'].max():.1f} mm")
print(b4_1.head(12).to_string())

# %%
thesis = load_thesis_rl_trials()
side = means_beside_thesis(results, thesis, needs_principal=outside)
ctx.save_table(side.round(1), "table_rl_means_vs_thesis", caption="Mean and SD of trials to convergence per goal and algorithm: simulation beside Table B4.1",
               data_source="synthetic")

# %%
# NBVAL_CHECK_OUTPUT
print(side.round(0).to_string())

# %%
fig, ax = plt.subplots(figsize=(8, 4.2))
labels = [g for g in GOAL_ORDER if g in goals]
x = np.arange(len(labels))
width = 0.2
colours = {"Dynamic_AS": "tab:blue", "Static_AS": "tab:orange"}
for k, algorithm in enumerate(("Dynamic_AS", "Static_AS")):
    sim = [side.loc[f"{algorithm} | {g}"] for g in labels]
    ax.bar(x + (2 * k - 1.5) * width, [s["trials mean (simulation)"] for s in sim], width,
           yerr=[0 if np.isnan(s["trials sd (simulation)"]) else s["trials sd (simulation)"] for s in sim],
           color=colours[algorithm], capsize=3, label=f"{algorithm} (simulation)")
    ax.bar(x + (2 * k - 0.5) * width, [s["trials mean (thesis)"] for s in sim], width,
           yerr=[s["trials sd (thesis)"] for s in sim], color=colours[algorithm], alpha=0.4, hatch="//", capsize=3,
           label=f"{algorithm} (thesis B4.1)")
ax.set_xticks(x, [f"{g}\n({'principal' if g in outside else 'non-principal'})" for g in labels])
ax.set_xlabel("learning goal (joints needed in the simulation)")
ax.set_yscale("log")
ax.set_ylim(top=ax.get_ylim()[1] * 10)  # room for the legend above the bars
ax.set_ylabel("trials to convergence (mean ± SD, log scale)")
ax.set_title("Dynamic versus static action space (abort and re-learn)", fontsize=9)
ax.legend(fontsize=7, ncol=2)
fig.tight_layout()
ctx.save_figure(fig, "figure_18", caption="Dynamic versus static action space: mean trials to convergence per goal, simulation beside the thesis's Table B4.1")
plt.show()

# %%
run1 = {(o.result.goal, o.result.algorithm): o.result for o in outcomes if o.run == 1}
fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
for ax, algorithm in zip(axes, ("Dynamic_AS", "Static_AS"), strict=True):
    for goal in labels:
        r = run1[(goal, algorithm)]
        trials = np.arange(1, r.trials + 1)
        window = max(1, min(25, r.trials // 5))
        smooth = np.convolve(r.returns, np.ones(window) / window, mode="valid")
        line, = ax.plot(trials[window - 1:], smooth, lw=1.2, marker="." if r.trials < 100 else None,
                        label=f"{goal} ({r.trials} trials)")
        for trial, _ in r.events:
            ax.axvline(trial, color=line.get_color(), ls=":", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("trial")
    ax.set_title(f"{algorithm}, run 1 (dotted: action space grows / restarts)", fontsize=9)
    ax.legend(fontsize=7)
axes[0].set_ylabel("accumulated reward per trial (mm, moving mean ≤ 25)")
fig.tight_layout()
ctx.save_figure(fig, "figure_21", caption="Learning curves of one run per learning goal: accumulated reward per trial")
plt.show()

# %% [markdown]
# ## The robot executing an adapted reach
#
# Run 1 of Dynamic_AS on the last goal, executed in PyBullet (position control, then a 0.5 s hold); the image shows
# the final posture with the goals of Table B3.1 as red spheres.

# %%
shown = run1[(labels[-1], "Dynamic_AS")]
adapted = adapted_trajectory(setup.trajectory, shown.offset_rad)
executed = execute_trajectory(adapted, setup.dt, goal_mm=LEARNING_GOALS[shown.goal])
original = flange_position(setup.trajectory)
image = render_image(executed.q_executed[-1], markers_mm=LEARNING_GOALS, camera_distance_m=1.25,
                     target_m=(0.22, 0.0, 0.28))
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.2, 1]})
axes[0].imshow(image)
axes[0].set_axis_off()
axes[0].set_title(f"RV-2F in PyBullet at the end of the reach adapted to {shown.goal}", fontsize=9)
axes[1].plot(original[:, 1], original[:, 2], "k--", lw=1, label="generalized trajectory (to A1)")
axes[1].plot(executed.tool_path_mm[:, 1], executed.tool_path_mm[:, 2], lw=1.5, label=f"executed, adapted to {shown.goal}")
for name in ("A1", shown.goal):
    axes[1].plot(*LEARNING_GOALS[name][[1, 2]], "r*", ms=10)
    axes[1].annotate(name, LEARNING_GOALS[name][[1, 2]], textcoords="offset points", xytext=(5, 5))
axes[1].set_xlabel("y (mm, base frame)")
axes[1].set_ylabel("z (mm)")
axes[1].set_title(f"flange path (front view); end {executed.goal_error_mm:.1f} mm from {shown.goal}", fontsize=9)
axes[1].legend(fontsize=7)
fig.tight_layout()
ctx.save_figure(fig, "figure_rl_adapted_reach", caption="The robot executing a reach adapted by Dynamic_AS, rendered by PyBullet, and its flange path")
plt.show()

# %% [markdown]
# ## Hypotheses H1 and H2, beside the thesis

# %%
h = hypotheses_table(results, thesis, needs_principal=outside)
ctx.save_table(h.round(1), "table_rl_hypotheses",
               caption="Mean trials to convergence by algorithm and by whether the goal needs principal joints (simulation: its own grouping; thesis: A2 non-principal)",
               data_source="synthetic")
verdicts = hypothesis_verdicts(h)
h1, h2 = verdicts["H1"], verdicts["H2"]

# %%
# NBVAL_CHECK_OUTPUT
print(h.round(0).to_string())
print(f"H1 (Dynamic_AS needs fewer trials where principal joints are needed): {'supported' if h1 else 'not supported'}")
print(f"H2 (goals needing principal joints cost more trials): {'supported' if h2 else 'not supported'}")

# %% [markdown]
# ## The adaptive ε at work (eqs. 4.1–4.2)
#
# Dynamic_AS updates ε after every SARSA step, `ε ← (1 − δ) ε + δ f`, with `f = tanh(x / 2) · Σ_{J∈A} MoC(J)` and
# `x` the change that step made to the updated value, in units of the starting distance d0. While the values move
# by a sizeable share of d0, f is large; as they settle, f and ε fall towards the floor `0.1 · Σ_{J∈A} MoC(J)`. When
# a joint is added, the MoC factor (and the floor) grows and the new actions change the values again, so ε rises.
# The figure shows ε at the end of every trial of run 1 per goal; dotted lines mark the expansions.

# %%
fig, ax = plt.subplots(figsize=(8, 4.2))
for goal in labels:
    r = run1[(goal, "Dynamic_AS")]
    line, = ax.plot(np.arange(1, r.trials + 1), r.epsilons, lw=1, label=f"{goal} ({r.trials} trials)")
    for trial, text in r.events:
        ax.axvline(trial, color=line.get_color(), ls=":", lw=1)
        ax.annotate(text.split()[0], (trial, 0.5), color=line.get_color(), fontsize=7, rotation=90,
                    textcoords="offset points", xytext=(2, 0))
ax.set_yscale("log")
ax.set_xlabel("trial")
ax.set_ylabel("ε at the end of the trial (log scale)")
ax.set_title("Dynamic_AS, run 1: adaptive ε per trial (dotted: a joint is added)", fontsize=9)
ax.legend(fontsize=7)
fig.tight_layout()
ctx.save_figure(fig, "figure_rl_epsilon", caption="Adaptive ε of Dynamic_AS per trial (eqs. 4.1-4.2 after every SARSA step), expansions of the action space marked")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
for goal in labels:
    r = run1[(goal, "Dynamic_AS")]
    rises = [f"{text}: median {np.median(r.epsilons[max(0, t - 50):t]):.3f} before, largest "
             f"{r.epsilons[t:t + 50].max():.3f} after" for t, text in r.events]
    print(f"{goal}: ε {r.epsilons[0]:.3f} after trial 1, {r.epsilons[-1]:.3f} at convergence;",
          "; ".join(rises) or "no expansion")

# %% [markdown]
# ## The open choices: trials under every reading (`table_rl_sensitivity`)
#
# Every variant of `SETTINGS_VARIANTS` changes one open choice of the default (`"previous"` is the kit's reading
# before: zero initial values, ε once per trial on values in metres, 50 actions per trial, the regenerated entrance
# order, replacing traces). Each runs `sensitivity_runs` runs per goal and algorithm (1 in quick mode, and fewer
# variants), learning only; the default's runs are the experiment's above, and a variant that changes only what
# Dynamic_AS reads shares the default's Static_AS runs. The trials are cached in `out_dir/cache/rl_sensitivity`
# (keyed by the skill model, the settings, the runs and the learner's source). `cells within x2`: cells whose mean
# lies within a factor of 2 of Table B4.1's; `mean |log2 ratio|`: 0 is the thesis, 1 a factor of 2 on average. H1
# and H2 are judged with the simulation's own grouping of the goals (the thesis row with the thesis's).

# %%
variant_names = ["default", "previous", "zero Q0", "common random numbers"] if ctx.quick else list(SETTINGS_VARIANTS)
variants = {name: SETTINGS_VARIANTS[name] for name in variant_names}
sensitivity_trials = run_sensitivity(setup, variants=variants, goals=goals, n_runs=1 if ctx.quick else sensitivity_runs,
                                     seed=ctx.seed, n_jobs=n_jobs, cache_dir=ctx.out_dir / "cache" / "rl_sensitivity",
                                     default_results=results)
sensitivity = sensitivity_table(sensitivity_trials, thesis, needs_principal=outside, variants=variants)
ctx.save_table(sensitivity.round(1), "table_rl_sensitivity",
               caption="Mean and SD of trials to convergence per goal and algorithm under every reading of the open choices, beside Table B4.1",
               data_source="synthetic")
closest = closest_variant(sensitivity)

# %%
# NBVAL_CHECK_OUTPUT
mean_columns = [c for c in sensitivity.columns if c.endswith(" mean")]
print(sensitivity[mean_columns].round(0).to_string())
print(sensitivity[["cells within x2", "mean |log2 ratio|", "not converged", "H1", "H2"]].round(2).to_string())
print(f"closest to the thesis's means: {closest!r}; the default has {int(sensitivity.loc['default', 'cells within x2'])} "
      f"of {len(mean_columns)} cells within a factor of 2")

# %% [markdown]
# Common random numbers: with `common_random_numbers=True`, run r of both algorithms reads the same random stream.
# Where Static_AS never aborts (the goals inside the non-principal space) the two algorithms then take nearly the same
# path; the table compares the spread and the paired differences with independent runs (notebook 08 shows the
# thesis's Table B4.1 behaving like common random numbers).

# %%
# NBVAL_CHECK_OUTPUT
for name in ("default", "common random numbers"):
    print(name)
    print(pairing_summary(sensitivity_trials[sensitivity_trials["variant"] == name]).round(1).to_string())

# %% [markdown]
# ## The goal grouping under other readings of "non-principal"
#
# The kit's grouping (above) follows from Table B2.1's kinematics. Two readings would give the thesis's grouping
# instead: Table 2 with J1 and J2 relabelled (then J2, J4, J6 are the non-principal joints), and "non-principal" as
# the *Cartesian* directions a PCA of the demonstrations' flange positions discards, the demonstrations being planar
# as eq. B2.1 maps x and y only (z held). The table gives the closest approach (mm) to every goal under each reading.

# %%
demonstration_positions = np.concatenate([flange_position(np.radians(np.asarray(d))) for d in model.demonstrations_deg])
grouping = grouping_table(
    end_posture, {g: LEARNING_GOALS[g] for g in GOAL_ORDER}, flange_position, robot.joint_limits,
    joint_readings={"kit (regenerated MoC)": non_principal,
                    "thesis Table 2 with J1 <-> J2": swapped_non_principal(THESIS_TABLE_2_MOC, 0, 1)},
    direction_readings={"Cartesian PCA of the demonstrations": cartesian_non_principal(demonstration_positions),
                        "Cartesian PCA, planar demonstrations (eq. B2.1)":
                            cartesian_non_principal(demonstration_positions, planar=True)},
    tolerance_mm=tolerance)
ctx.save_table(grouping.round(1), "table_rl_grouping_readings",
               caption="Closest approach (mm) to each goal under several readings of the non-principal space",
               data_source="synthetic")

# %%
# NBVAL_CHECK_OUTPUT
print(grouping.round(1).to_string())

# %% [markdown]
# ## Errata of chapter 4
#
# What section 2.4.2 and chapter 4 print wrongly, what holds, and what it changes here. The numbers after the table
# are computed with the kit's eqs. 4.1–4.2: f(0) = 0, so once the values stop changing ε shrinks by 1 − δ per update
# and the ε of all later updates sum to a finite number (a finite expected number of random actions, against the
# lemma's "infinitely many visits"), while a constant α gives Σ α² growing without bound.

# %%
# NBVAL_CHECK_OUTPUT
for erratum in CHAPTER_4_ERRATA:
    print(f"- {erratum.where}\n  printed: {erratum.printed}\n  correct: {erratum.correct}\n  consequence: {erratum.consequence}")
lemma = epsilon_lemma_numbers()
print({k: (round(v, 6) if isinstance(v, float) else v) for k, v in lemma.items()})

# %% [markdown]
# The closing note compares the pattern with the thesis. The quantities it quotes are computed here: the trials of
# the goals inside the non-principal space, the thesis's Static_AS − Dynamic_AS difference per goal (in units of
# the 2000-trial abort, on the goals the thesis says need principal joints), the thesis's entrance order (from the MoC of its Tables B9.1–B9.2) and the summed MoC of
# the action space once two joints have been added.

# %%
thesis_b9 = load_thesis_b9()
thesis_moc = magnitude_of_contribution(thesis_b9["raw_loadings"], thesis_b9["initial_eigenvalues"])
thesis_order = [f"J{j + 1}" for j in expansion_order(thesis_moc, non_principal)]
inside_trials = results.loc[results["goal"].isin(inside), "trials"]
thesis_means = thesis.groupby(["learning_goal", "algorithm"])["trials"].mean().unstack()
static_extra = (thesis_means["Static_AS"] - thesis_means["Dynamic_AS"]).drop(list(THESIS_NON_PRINCIPAL_GOALS))
abort_after = THESIS_PARAMETERS["abort_after"]
two_added = list(non_principal) + list(setup.entrance_order(DEFAULT_SETTINGS)[:2])
epsilon_two_added = float(setup.moc[two_added].sum()) / 100.0

# %%
# NBVAL_CHECK_OUTPUT
print(f"trials of the goals inside the non-principal space: {inside_trials.min() if len(inside_trials) else 'n/a'}"
      f" to {inside_trials.max() if len(inside_trials) else 'n/a'}")
print("thesis Static_AS - Dynamic_AS mean trials on its principal goals, in aborts of", abort_after, "trials:",
      (static_extra / abort_after).round(2).to_dict())
print("entrance order, simulation:", ", ".join(entrance_order), "| thesis:", ", ".join(thesis_order))
print(f"summed MoC with two joints added ({joint_label(two_added)}): {epsilon_two_added:.2f}")

# %%
ctx.note(
    "## Robot adaptation: results beside Table B4.1\n"
    f"{len(results)} learning procedures ({', '.join(labels)} x Dynamic_AS, Static_AS x {n_runs} run(s)); "
    f"{int(results['converged'].sum())} converged and {int(results['pybullet_reached'].sum())} of the learned "
    f"trajectories, executed in PyBullet, ended within {tolerance:g} mm of their goal "
    f"(largest PyBullet end error {results['pybullet_error_mm'].max():.1f} mm).\n\n"
    + side.round(0).to_markdown() + "\n\n"
    f"**H1** (Dynamic_AS fewer trials where principal joints are needed): {'supported' if h1 else 'not supported'} - "
    f"{h.loc['Dynamic_AS | principal goals', 'simulation']:.0f} vs {h.loc['Static_AS | principal goals', 'simulation']:.0f} "
    f"trials (thesis {h.loc['Dynamic_AS | principal goals', 'thesis']:.0f} vs {h.loc['Static_AS | principal goals', 'thesis']:.0f}). "
    f"**H2** (principal goals cost more): {'supported' if h2 else 'not supported'} - goals inside the non-principal "
    f"space took {h.loc['Dynamic_AS | non-principal goals', 'simulation']:.0f} / {h.loc['Static_AS | non-principal goals', 'simulation']:.0f} "
    f"trials (thesis A2: {h.loc['Dynamic_AS | non-principal goals', 'thesis']:.0f} / {h.loc['Static_AS | non-principal goals', 'thesis']:.0f}).\n\n"
    "**Where the simulation disagrees with the thesis, and why.** (1) The grouping of goals is reversed: here "
    f"{', '.join(inside)} are reached with the non-principal joints and {', '.join(outside)} need principal joints "
    "(kinematic argument above); the thesis has A2 as the only non-principal goal. (2) Goals inside the "
    f"non-principal space converge in {inside_trials.min()}-{inside_trials.max()} trials, not the thesis's "
    f"{h.loc['Dynamic_AS | non-principal goals', 'thesis']:.0f} (A2 in B4.1): a joint rotation of about 8 deg is "
    "found quickly even from the realistic initial value Q0 = -d0 / (1 - γ); the thesis does not define a trial or "
    "the convergence test, so absolute trial counts are comparable only under a reading of them "
    f"(`table_rl_sensitivity`: the default has {int(sensitivity.loc['default', 'cells within x2'])} of "
    f"{len(mean_columns)} cells within a factor of 2 of B4.1; closest to the thesis's means: {closest!r}). "
    f"(3) Static_AS costs {abort_after} trials per abort; which joint it adds is random, so its count varies with "
    f"the number of aborts (up to {len(principal)}, one per principal joint, until a joint that reaches the goal is "
    "drawn), whereas the thesis's Static_AS means exceed "
    f"its Dynamic_AS means by {static_extra.min() / abort_after:.2f}-{static_extra.max() / abort_after:.2f} aborts "
    f"on every goal that needs principal joints ({', '.join(static_extra.index)}), which a random choice of joint "
    "does not produce; notebook 08 shows that Static_AS - Dynamic_AS of the same run number is 6000 ± 7 trials on "
    "15 of those 40 runs, as if the two algorithms had shared their random numbers. (4) The default enters the "
    f"joints in the thesis's order {', '.join(entrance_order)} (Table 2); the regenerated MoC would give "
    f"{', '.join(model_order)} (a near tie of J2 and J5). (5) The adaptive ε acts: applied after every SARSA step "
    "with the value change in units of d0, it rises after every expansion and falls as learning settles (figure "
    "`figure_rl_epsilon`); the printed rule lets it decay geometrically once the values stop changing (erratum of "
    "the lemma), so the kit keeps it at or above 0.1 x the summed MoC of the action space "
    f"({epsilon_two_added:.2f} once {joint_label(two_added)} are in). (6) C = {THESIS_PARAMETERS['C']:g} is used "
    f"both as the reward band (±{THESIS_PARAMETERS['C']:g} mm of accumulated reward, section 4.2.1) and as the "
    f"window ({THESIS_PARAMETERS['C']:g} trials, section 4.3.4)."
)
