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
# # 07 - Robot adaptation by reinforcement learning (thesis 2.4.2, 4.2-4.4, Appendices B3-B4)
#
# The generalized reach-to-grasp trajectory of the latent skill model (notebook 06) is adapted to the five new
# grasp points of Table B3.1 by gradient-descent SARSA(λ) over tile-coded features, with the two action-space
# strategies of chapter 4: **Static_AS** (Zhang, Zhang and Parker's action space decomposition: start with the
# non-principal joints, abort and re-learn with one more random joint after 2000 trials) and **Dynamic_AS** (the
# thesis's method: grow the action space in order of `mu_i = 1 - MoC(J_i)` when the accumulated reward stalls,
# keeping what was learned, with the adaptive ε-greedy of eqs. 4.1-4.2). The learner is first checked on Mountain
# Car against Sutton and Barto's Figure 12.10. The task is defined in `environment_docs/rl_adaptation_task.md`;
# its definitions are repeated below where they are used.
#
# Each method is first written out in a few lines of numpy and checked against the library on the same input;
# then the library runs it on the robot task:
#
# | step | thesis | written out here | library |
# |---|---|---|---|
# | SARSA(λ) with accumulating traces | eqs. 2.11-2.14 | a 5-state chain, tabular | `SarsaLambda` (the compiled kernel) |
# | tile coding of the flange position | 4.3.4 (state), Sutton and Barto 9.5.4 | Exercise 1 | `TileCoder` |
# | adaptive ε-greedy with MoC | eqs. 4.1-4.2 | Exercise 2 | `AdaptiveEpsilon` |
# | Static_AS and Dynamic_AS on the RV-2F | 4.2.1, 4.3.4, Table B4.1 | (the library) | `run_procedures` |
#
# Prerequisites: notebook 06 (the skill model, MoC and the non-principal joints); the idea of a Markov decision
# process (states, actions, rewards, a policy), as in Sutton and Barto (2018), chapters 3 and 6.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # not used: the skill model comes from out_dir/data (notebook 06) or is rebuilt
n_jobs = -1  # joblib workers for the experiment and the Mountain Car sweep
sensitivity_runs = 2  # runs per goal, algorithm and variant of the sensitivity table (full mode)
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here
chain_alpha = 0.5  # step size alpha of the 5-state chain (thesis: 0.5)
chain_lam = 0.9  # trace decay lambda of the 5-state chain (thesis: 0.9)
chain_episodes = 20  # episodes on the 5-state chain
epsilon_delta = 0.3  # weight delta of eq. 4.1 in the adaptive epsilon example (thesis: 0.3)

# %% [markdown]
# **Try it.** Set `chain_lam = 0` in the parameter cell and run the section on SARSA(λ). Without traces the first
# episode gives a value to one state-action pair only (the last step before the goal), against 10 pairs with
# λ = 0.9: the trace is what carries the reward back along the path. With the thesis's α = 0.5 the chain is learned
# anyway; with `chain_alpha = 0.1` as well, the value of the first step after 20 episodes is 0.03 instead of
# 0.49 (its true value is γ⁴ = 0.66).

# %%
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import HTML, display

from stgmm_lib.interactive import explore
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.rl import (
    DEFAULT_SETTINGS,
    GOAL_ORDER,
    SETTINGS_VARIANTS,
    THESIS_NON_PRINCIPAL_GOALS,
    THESIS_PARAMETERS,
    THESIS_TABLE_2_MOC,
    AdaptiveEpsilon,
    ExperimentSetup,
    SarsaLambda,
    adapted_trajectory,
    cartesian_non_principal,
    closest_variant,
    expansion_order,
    figure_adapted_reach,
    figure_epsilon_per_trial,
    figure_learning_curves,
    figure_mountain_car,
    figure_trials_beside_thesis,
    flange_position,
    grouping_table,
    hypotheses_table,
    hypothesis_verdicts,
    joint_label,
    means_beside_thesis,
    mountain_car_curve,
    mountain_car_sweep,
    outcomes_table,
    pairing_summary,
    reachability_table,
    run_procedure,
    run_sensitivity,
    sensitivity_table,
    single_joint_reach,
    swapped_non_principal,
    table_b4_1,
    trials_long_format,
)
from stgmm_lib.robot import LEARNING_GOALS, RV2F, execute_trajectory, render_image
from stgmm_lib.robot import animate_reaches, gif_html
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
gamma = THESIS_PARAMETERS["gamma"]

# %% [markdown]
# ## SARSA(λ) written out (eqs. 2.11-2.14)
#
# An agent in state $S_t$ takes action $A_t$, receives the reward $R_{t+1}$ and lands in $S_{t+1}$, where it chooses
# $A_{t+1}$. SARSA learns the action values $Q(s, a)$ of the policy it follows from every such quintuple
# $(S_t, A_t, R_{t+1}, S_{t+1}, A_{t+1})$. Eq. 2.11, corrected (see the erratum below):
#
# $$Q(S_t, A_t) \leftarrow Q(S_t, A_t) + \alpha\,\big[R_{t+1} + \gamma\, Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t)\big]
#   \qquad (2.11)$$
#
# with step size $\alpha$ and discount rate $\gamma$. Eligibility traces spread each correction back over the pairs
# visited before, each with a weight that decays by $\gamma\lambda$ per step; the **accumulating** trace of eq. 2.12
# adds 1 on every visit:
#
# $$e_{t}(s, a) = \begin{cases} \gamma\lambda\, e_{t-1}(s, a) + 1, & s = S_t \text{ and } a = A_t \\
#   \gamma\lambda\, e_{t-1}(s, a), & \text{otherwise.} \end{cases} \qquad (2.12)$$
#
# With function approximation $Q$ is a function of parameters $\theta$; gradient-descent SARSA(λ) updates them
# along the traces (eqs. 2.13, 2.14):
#
# $$\theta_{t+1} = \theta_t + \alpha\,\delta_t\, e_t, \qquad
#   \delta_t = R_{t+1} + \gamma\, Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t), \qquad
#   e_t = \gamma\lambda\, e_{t-1} + \nabla_{\theta} Q(S_t, A_t). \qquad (2.13,\ 2.14)$$
#
# When $S_{t+1}$ is terminal there is nothing to bootstrap from: $\delta_t = R_{t+1} - Q(S_t, A_t)$. With one
# binary feature per state-action pair ("tabular"), $\theta$ is the table $Q$ itself and $\nabla_\theta Q(S_t, A_t)$
# is 1 at $(S_t, A_t)$ and 0 elsewhere, so eqs. 2.13-2.14 become eqs. 2.11-2.12 applied to every pair at once. With
# tile coding (below) $Q(s, a) = \sum_{i \in F(s)} \theta_{a,i}$ over the active tiles $F(s)$ of the state, and the
# gradient is 1 on those tiles.
#
# **Erratum of eq. 2.11 and of the text after eq. 2.12.** The thesis prints eq. 2.11 as
#
# $$Q(S_t, A_t) \leftarrow Q(S_t, A_t) + \alpha\,\big[R_{t+1} + \lambda\, Q(S_{t+1}, A_{t+1}) - Q(S_t, A_t)\big]
#   \qquad \text{(2.11 as printed)}$$
#
# and calls λ "a discount factor"; after eq. 2.12 it says "λ is the discount factor, γ is trace decay parameter".
# Eq. 2.14, section 4.3.4 ("trace decay parameter λ = 0.9, and discount rate γ = 0.9") and Sutton and Barto, whom
# the thesis follows, have it the other way round: **γ discounts, λ decays the traces**, as written above and in the
# kit's kernel. With γ = λ = 0.9 in the experiment the numbers do not depend on the naming; on the chain below they
# do. The first step is worth $\gamma^4$ of the reward, four steps before it: with `chain_lam = 0.5` (γ = 0.9) the
# learned value after 20 episodes is 0.64, close to $\gamma^4 = 0.66$ and nowhere near the $0.5^4 = 0.06$ that λ
# as a discount would give.
#
# **The chain.** Five states 0-4 in a row; action 0 steps left (state 0 stays), action 1 steps right; stepping
# right from state 4 ends the episode with reward 1, every other step gives 0. Each episode starts in state 0 and
# lasts at most 100 steps; γ = 0.9, ε = 0.1, every value starts at 0. The choice is ε-greedy with the kernel's
# documented random rule (two uniform numbers per choice: the first below ε means explore, the second picks the
# explored action or breaks a tie among the best), so the few lines below and the library, fed the same seed, take
# the same actions.

# %%
def sarsa_lambda_chain(n_episodes, *, alpha, gamma, lam, epsilon, seed, n_states=5, max_steps=100):
    """Tabular SARSA(λ), accumulating traces (eqs. 2.11-2.14), on the chain; returns Q[a, s], traces, steps."""
    u = np.random.default_rng(seed).random
    Q, steps = np.zeros((2, n_states)), []

    def choose(s):  # ε-greedy: u1 < ε explores, u2 picks the action (or breaks a tie)
        explore, pick = u() < epsilon, u()
        best = np.arange(2) if explore else np.flatnonzero(Q[:, s] == Q[:, s].max())
        return int(best[int(pick * len(best))])

    for _ in range(n_episodes):
        e = np.zeros_like(Q)  # traces are cleared at the start of every episode
        s, a = 0, choose(0)
        for t in range(1, max_steps + 1):
            s_next = s + 1 if a == 1 else max(s - 1, 0)
            done = s_next == n_states  # stepped right from the last state: reward 1, the episode ends
            e *= gamma * lam  # eq. 2.12: decay every trace ...
            e[a, s] += 1.0  # ... and add 1 for the pair just taken (accumulating)
            a_next = None if done else choose(s_next)
            delta = (1.0 if done else 0.0 + gamma * Q[a_next, s_next]) - Q[a, s]  # eq. 2.14; no bootstrap at the end
            Q += alpha * delta * e  # eq. 2.13 (= eq. 2.11 for every traced pair)
            if done:
                break
            s, a = s_next, a_next
        steps.append(t)
    return Q, e, np.array(steps)


# %% [markdown]
# The library's `SarsaLambda` drives the compiled kernel of `stgmm_lib/rl/kernel.py`, the code that also runs
# Mountain Car and the robot task, one step at a time. Here it gets one feature per state (`[s]`), accumulating
# traces and no trace threshold, and the same seed:

# %%
def library_chain(n_episodes, *, alpha, gamma, lam, epsilon, seed, n_states=5, max_steps=100):
    agent = SarsaLambda(lambda s: np.array([s]), n_features=n_states, n_actions=2, alpha=alpha, gamma=gamma,
                        lam=lam, epsilon=epsilon, trace="accumulating", trace_threshold=0.0, random_state=seed)
    steps = []
    for _ in range(n_episodes):
        s, a = 0, agent.start(0)
        for t in range(1, max_steps + 1):
            s_next = s + 1 if a == 1 else max(s - 1, 0)
            if s_next == n_states:
                agent.end(1.0)
                break
            s, a = s_next, agent.step(0.0, s_next)
        steps.append(t)
    return agent, np.array(steps)


chain = dict(alpha=chain_alpha, gamma=gamma, lam=chain_lam, epsilon=0.1, seed=ctx.seed)
Q, e, steps = sarsa_lambda_chain(chain_episodes, **chain)
agent, agent_steps = library_chain(chain_episodes, **chain)
assert np.allclose(agent.weights, Q, rtol=0, atol=1e-12), "the values differ from the library's"
assert np.allclose(agent.traces(), e, rtol=0, atol=1e-12), "the traces differ from the library's"
assert (agent_steps == steps).all(), "the episodes differ from the library's"
Q1, e1, _ = sarsa_lambda_chain(1, **chain)

# %%
# NBVAL_CHECK_OUTPUT
print(f"the few lines and the compiled kernel agree to 1e-12 on {chain_episodes} episodes "
      f"(alpha = {chain_alpha:g}, gamma = {gamma:g}, lambda = {chain_lam:g})")
print("steps per episode:", steps.tolist())
tables = {"after episode 1": Q1, f"after episode {chain_episodes}": Q}
print(pd.concat({k: pd.DataFrame(v, index=["Q(s, left)", "Q(s, right)"], columns=[f"s={s}" for s in range(5)])
                 for k, v in tables.items()}).round(3).to_string())
print(f"pairs with a value after episode 1: {np.count_nonzero(Q1)} of 10; largest trace at its end: {e1.max():.2f}")
print(f"true value of stepping right: gamma^(4 - s) = {[round(gamma ** (4 - s), 3) for s in range(5)]}")

# %% [markdown]
# What to read in these numbers:
#
# * The first episode is a random walk (all values tie at 0, so every choice is a coin flip) and ends only when it
#   stumbles off the right end. With λ > 0 that single reward updates **every pair visited** on the way, in
#   proportion to its trace: the pairs close to the end get most. With λ = 0 only the last pair learns (the Try-it
#   above).
# * A pair visited several times in the episode has an **accumulating** trace above 1 (the largest trace printed).
#   A *replacing* trace (Sutton and Barto 2018, section 12.7; `trace="replacing"`) would set it back to 1 on each
#   visit instead: eqs. 2.12 and 2.14 are accumulating, and which kind the robot task uses is a setting of the kit
#   (printed with the experiment's parameters below).
# * After a few episodes the greedy policy steps right 5 times; $Q(s, \text{right})$ approaches its true value
#   $\gamma^{4-s}$ (a reward of 1 discounted once per step still to go), while the values of stepping left stay low
#   because ε-greedy tries them only now and then.
#
# **Try it.** Set `chain_alpha = 0.1` (λ back at 0.9): learning is slower but steadier. After 20 episodes the value
# of stepping right from state 0 is 0.49 instead of 0.65 (true value 0.66), and the values of stepping left are
# about a quarter of those with α = 0.5 (0.13 instead of 0.50 in state 3). Then set `chain_alpha = 1.0`: on this
# deterministic chain every update jumps all the way to its target, and after 5 episodes the values of stepping
# right are exactly $\gamma^{4-s}$; an exploratory step with a long accumulated trace can push them past it (0.663
# for state 0 after 15 episodes, back at 0.656 after 20).

# %% [markdown]
# ## The learner on Mountain Car (Sutton and Barto 2018, Figure 12.10)
#
# Before the robot, the same kernel on a task with a published answer. Mountain Car: an underpowered car in a
# valley must rock back and forth to reach the hilltop; the state is (position, velocity), three actions (full
# throttle back, none, forward), reward −1 per step until the top. SARSA(λ) with replacing traces, 8 tilings of
# 8 x 8 tiles (asymmetric offsets), γ = 1, ε = 0 (zero initial weights are optimistic: every untried action looks
# better than the −1 per step already seen), step size α/8 per tiling; the measure is the mean number of steps per
# episode over the first 50 episodes. In the book the curves are U-shaped in α, intermediate λ (about 0.84-0.96)
# learn fastest, λ = 0 is clearly slower and λ close to 1 degrades at large α; the levels are a few hundred steps
# per episode (compare with the printed figure: the book's values are not copied here).
#
# The kernel in `stgmm_lib/rl/kernel.py` is worth reading beside this notebook: plain loops that carry the equation
# numbers of section 2.4.2.2 in their comments (the ε-greedy choice among the allowed actions, the TD error of
# eq. 2.14, the traces of eqs. 2.12 and 2.14, the weight update of eq. 2.13), the same steps as the chain above.
# numba compiles them on first use and keeps the machine code, so Mountain Car here and the robot below run at
# about a microsecond per step; without numba the same code runs as plain Python.

# %%
sweep = mountain_car_sweep(mc_alphas, mc_lams, n_runs=mc_runs, n_episodes=50, seed=ctx.seed, n_jobs=n_jobs)
fig = figure_mountain_car(sweep, n_runs=mc_runs)
ctx.save_figure(fig, "figure_mountain_car_alpha_lambda",
                caption="Mountain Car: mean steps per episode over the first 50 episodes against α for several λ (cf. Sutton and Barto 2018, Fig. 12.10)")
plt.show()

# %%
# NBVAL_CHECK_OUTPUT
print(sweep.pivot(index="lam", columns="alpha", values="mean_steps").round(0).to_string())
best = sweep.loc[sweep["mean_steps"].idxmin()]
print(f"best: λ = {best['lam']:g}, α×8 = {best['alpha']:g}: {best['mean_steps']:.0f} steps per episode")

# %% [markdown]
# **Move it.** In JupyterLab the cell below gives sliders for α (times 8, as on the x axis above) and λ, and a choice
# of trace; each move runs the learner afresh (3 runs of 50 episodes, about a second) and draws its learning curve.
# ε stays 0, as in the book: the zero initial weights already make the car explore. A batch run and the book show
# the default, the best setting of the sweep above.

# %%
def draw_mountain_car(alpha_x8, lam, trace):
    curve = mountain_car_curve(3, 50, alpha_x8, lam, trace, seed=ctx.seed)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(np.arange(1, 51), curve.mean(axis=0), color="C0")
    ax.set(xlabel="episode", ylabel="steps per episode (mean of 3 runs)", yscale="log",
           title=f"Mountain Car, α×8 = {alpha_x8:g}, λ = {lam:g}, {trace} traces")
    print(f"mean over the 50 episodes: {curve.mean():.0f} steps per episode")
    plt.show()


explore(draw_mountain_car, alpha_x8=(0.1, 1.8, 0.1, float(best["alpha"])), lam=(0.0, 1.0, 0.02, float(best["lam"])),
        trace=["replacing", "accumulating"])


# %% [markdown]
# ## The skill model and the kinematic argument
#
# The initial policy is the GMR trajectory of notebook 06 (`out_dir/data/skill_model.npz`; rebuilt from the
# synthetic demonstrations when missing). Its MoC values decide the initial action space (the non-principal joints)
# and scale the adaptive ε of Dynamic_AS; the entrance order of the other joints follows the thesis's Table 2 by
# default (a setting, printed below).
#
# Which joints can move the flange from the end of the generalized trajectory (at A1) to each goal? J1 turns the
# arm about the vertical axis: it shifts the grasp point sideways (B1, C1 are a J1 rotation of about ±8.2 deg) but
# cannot raise it. J6 rolls the flange about its own axis and does not move the flange point at all; J4 rolls the
# wrist and moves it on a circle of radius 70 mm · sin(J5). Raising the tool by 200 mm (A2, B2, C2) needs the
# shoulder J2 or the elbow J3 (J5 alone moves the flange by at most 140 mm, twice its 70 mm lever). The two tables
# below measure this: the largest rise and sideways shift each joint produces alone, and the closest approach to
# each goal when only a set of joints may move (bounded least squares from the end posture).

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

# %% [markdown]
# **This is the opposite of the thesis's grouping.** The thesis treats the *high-middle* goal A2 as learnable in
# the non-principal space (section 4.3.3: it "should involve only learning in orthogonal space") and the side goals
# B1, C1 (and B2, C2) as needing the principal space. With Table B2.1's kinematics and the non-principal joints
# J1, J4, J6 the tables above say the reverse: a 200 mm rise cannot come from these joints (J1 and J6 do not raise
# the flange at all, J4 by well under 200 mm), whereas the sideways shift to B1 or C1 is a J1 rotation. The
# simulation keeps the thesis's joint-space MoC and reports its own grouping beside the thesis's wherever the two
# matter (Figure 18, hypotheses H1 and H2).

# %%
rise_mm = float(LEARNING_GOALS["A2"][2] - LEARNING_GOALS["A1"][2])
shift_mm = float(abs(LEARNING_GOALS["B1"][1] - LEARNING_GOALS["A1"][1]))
_ = ctx.note(
    "## Which goals need the principal joints\n"
    f"Non-principal joints {joint_label(non_principal)}: within {tolerance:g} mm of {', '.join(inside)}; "
    f"{', '.join(outside)} need a principal joint. Largest rise of the flange by one joint alone: "
    + ", ".join(f"J{j + 1} {single.loc[f'J{j + 1}', 'max rise (mm)']:.0f} mm" for j in range(6))
    + f"; the high goals are {rise_mm:.0f} mm above A1, the side goals {shift_mm:.0f} mm beside it. "
    "The thesis's grouping (A2 non-principal; B1, C1, B2, C2 principal) is the reverse."
)
# %% [markdown]
# ## The robot task: state, actions, reward, trials (thesis 4.3.4 and the kit's definitions)
#
# The thesis names the learner's parameters (α = 0.5, λ = 0.9, γ = 0.9; Static_AS with ε = 0.1 and 2000 trials
# before an abort; Dynamic_AS with δ = 0.3 and C = 150) and the reward $R_t = -\lVert s^* - s_t\rVert$, but not the
# state, the actions, the end of a trial or the convergence test. The kit fixes them identically for both
# algorithms (`environment_docs/rl_adaptation_task.md`):
#
# * **Policy being adapted.** The learner changes the *end posture* of the generalized trajectory $q_g(t)$ by a joint
#   offset $\Delta q$ (6 values): the executed trajectory is $q(t) = q_g(t) + s(\tau)\,\Delta q$ with the
#   minimum-jerk blend $s(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5$, so the start posture and the shape of the reach
#   are kept and only the grasp posture moves.
# * **State** $s_t$: the flange position (mm, robot base frame) at the end of the adapted trajectory, coded by 8
#   tilings of 30 mm tiles over a 600 mm cube centred on the goal (Exercise 1 writes this coding out).
# * **Actions**: two per joint, "offset of $J_i$ + 1°" and "− 1°", only for the joints of the current *action
#   space*; an action that would leave the RV-2F's joint ranges leaves the offset unchanged.
# * **Reward** $R_{t+1} = -\lVert s^* - s_{t+1}\rVert$ in mm, $s^*$ the goal of Table B3.1.
# * **Trial** (the thesis's "algorithm iteration", an episode): starts from $\Delta q = 0$, ends when the flange is
#   within 10 mm of the goal (terminal) or after a fixed number of actions (time-out; `max_steps` of the settings,
#   printed with the experiment's parameters below). Traces are cleared, weights kept.
# * **Convergence**: after every trial the greedy policy (ε = 0, no learning) is rolled out from $\Delta q = 0$;
#   learning has converged after trial $k$ when the greedy rollout reached the goal after each of the trials
#   $k-9, \dots, k$. $k$ is the *number of trials to convergence* of Table B4.1.
#
# ## Tile coding of the flange position
#
# A tiling cuts the 600 mm cube into 20 × 20 × 20 tiles of 30 mm; 8 tilings, each displaced by a fraction of a
# tile, give 8 active tiles per state, and two positions share as many tiles as the tilings that do not separate
# them, so nearby positions share most of their value. In units of $1/T$ of a tile ($T$ tilings, $n$ tiles per
# dimension, range $[\ell_k, h_k]$), coordinate $k$ of a state $x$ is quantised to
#
# $$u_k = \min\!\Big(\max\!\big(\big\lfloor (x_k - \ell_k)\,\tfrac{nT}{h_k - \ell_k} \big\rfloor, 0\big),\ nT\Big),$$
#
# tiling $t$ is displaced by the asymmetric offsets $o_{t,k} = t\,(2k + 1) \bmod T$ (Sutton and Barto's
# "1, 3, 5, ..." rule), and its active tile has coordinates $c_{t,k} = \lfloor (u_k + o_{t,k}) / T \rfloor$ in
# $0, \dots, n$ (one extra tile holds the displaced edge). Numbered row by row, the feature index of tiling $t$ is
#
# $$i_t = t\,(n+1)^d + \sum_{k=0}^{d-1} c_{t,k}\,(n+1)^{\,d-1-k}.$$

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex07_tile_features_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): the active tiles of a flange position
#
# Write `tile_features(position_mm, low, high, n_tiles, n_tilings)`: for one state `position_mm` (array of $d$
# coordinates, mm), the range `low`, `high` (arrays of $d$, mm), `n_tiles` tiles per dimension and `n_tilings`
# tilings, return the `n_tilings` feature indices $i_0, \dots, i_{T-1}$ of the equations above (integer array of
# shape `(n_tilings,)`). Use plain numpy. The cell after yours compares your function with the tile coder of the
# robot task (`setup.task(goal).coder()`) at every 10th flange position of the generalized trajectory, for every
# goal, and at positions outside the cube (they are clipped onto its edge), after checking that each tiling's index
# lies in its own block of $(n+1)^d$ indices.
#
# <details><summary>Hint</summary>
#
# Work in fine steps first: $u = \lfloor (x - \mathrm{low})\, nT / (\mathrm{high} - \mathrm{low})\rfloor$, clipped
# to $[0, nT]$ (`np.clip`, `np.floor`). Tiling $t$ adds its offset to $u$ and divides by $T$ (integer division) to
# get the tile's coordinates in that tiling; an array of `t` values of shape (T, 1) does all tilings at once.
# Number the coordinates in base $n + 1$ and add $t\,(n+1)^d$.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex07_tile_features", "locked": false, "schema_version": 3, "solution": true, "task": false}
def tile_features(position_mm, low, high, n_tiles, n_tilings):
    """Dense tile-coding feature indices of one state, shape (n_tilings,)."""
    ### BEGIN SOLUTION
    x, low, high = (np.asarray(v, dtype=float) for v in (position_mm, low, high))
    d, side = x.size, n_tiles + 1
    u = np.clip(np.floor((x - low) * (n_tiles * n_tilings / (high - low))), 0, n_tiles * n_tilings).astype(np.int64)
    t = np.arange(n_tilings)[:, None]
    coords = (u + (t * (2 * np.arange(d) + 1)) % n_tilings) // n_tilings
    return t[:, 0] * side**d + coords @ side ** np.arange(d - 1, -1, -1)
    ### END SOLUTION

# %% nbgrader={"grade": true, "grade_id": "ex07_tile_features_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 1"):
    path_mm = flange_position(setup.trajectory)
    for goal in GOAL_ORDER:
        coder = setup.task(goal).coder()
        n, T = int(coder.n_tiles[0]), coder.n_tilings
        outside_cube = [coder.low - 50.0, coder.high + 50.0, np.array([coder.low[0], coder.high[1], 0.5 * (coder.low[2] + coder.high[2])])]
        for x in [*path_mm[::10], path_mm[-1], *outside_cube]:
            mine = np.asarray(tile_features(x, coder.low, coder.high, n, T))
            assert mine.shape == (T,), f"{goal}: expected {T} indices, one per tiling, got shape {mine.shape}"
            assert ((mine // (n + 1) ** 3) == np.arange(T)).all(), (
                f"{goal}: {mine.tolist()}; tiling t must use the block t of (n+1)^d indices: add t (n+1)^d to the index "
                "of the tile within its tiling")
            assert (mine == coder(x)).all(), (
                f"{goal}, position {np.round(x, 1)} mm: {mine.tolist()}, the tile coder's {coder(x).tolist()}; the "
                "blocks are right, so look at the offsets (tiling t shifts dimension i by t (2i + 1) mod T fine steps) and "
                "at the clipping onto the cube")
    print(f"tile_features matches the robot task's tile coder on {len(path_mm[::10]) + 4} positions for each of {len(GOAL_ORDER)} goals")

# %% [markdown]
# ## Adaptive ε-greedy with MoC (eqs. 4.1-4.2)
#
# Static_AS explores with a fixed ε = 0.1. Dynamic_AS adapts it (thesis 4.2.2): with a weight $\delta$ on the
# latest information ($0 < \delta < 1$),
#
# $$\varepsilon_{t+1} = (1 - \delta)\,\varepsilon_t + \delta\, f_{t+1}(s, a) \qquad (4.1)$$
#
# $$f_{t+1}(s, a) = \frac{1 - e^{-|Q_{t+1}(s,a) - Q_t(s,a)|}}{1 + e^{-|Q_{t+1}(s,a) - Q_t(s,a)|}}
#   \cdot \sum_{J_i \in A} \mathrm{MoC}(J_i) \qquad (4.2)$$
#
# The fraction is $\tanh(|\Delta Q|/2)$: 0 when the values have stopped changing, close to 1 while they change a
# lot. The sum of the MoC of the joints in the action space $A$ scales it, so ε rises when a joint with a large
# MoC enters and falls as learning settles; eq. 4.1 is an exponential moving average that follows $f$ with a memory
# of about $1/\delta$ updates. Two choices the thesis leaves open: **which** pair's value change enters (and how
# often ε is updated), and **in which unit** $|\Delta Q|$ is measured (the rewards are in mm; in mm the fraction is 1
# for any change above a few mm). `AdaptiveEpsilon` takes the unit as `value_unit`; Dynamic_AS's choices are
# printed with the experiment's parameters below.
#
# **Errata of the lemma of 4.2.2.** (1) $f(x) = \tanh(|x|/2)$ is 0 at $x = 0$, so "$0 < f(x) < 1$" fails: once
# the values stop changing, eq. 4.1 multiplies ε by $1 - \delta$ per update and exploration dies out (the kit's
# default therefore keeps a floor, `epsilon_floor_share`; the errata table further down lists what each erratum
# changes). (2) A
# constant α gives $\sum_t \alpha_t^2 = \infty$, so the second Robbins-Monro condition the lemma invokes does not
# hold. (3) The cited convergence result (Melo and Ribeiro 2007) covers Q-learning, not SARSA with tile coding and
# an ε that changes with the values. None of this changes the runs, but the lemma proves nothing about them; the
# kit measures convergence instead.
#
# The example below follows eq. 4.1 through three phases with the regenerated MoC: 10 updates in the
# non-principal space with no value change, then the first joint of the entrance order enters and the values change
# by 2 m per update for 15 updates, then they settle (no change) for 15 more.

# %%
first_added = expansion_order(setup.moc, non_principal)[0]
phases = [("non-principal, settled", non_principal, 0.0, 10),
          (f"J{first_added + 1} added, learning", tuple(sorted(non_principal + (first_added,))), 2000.0, 15),
          (f"J{first_added + 1} added, settled", tuple(sorted(non_principal + (first_added,))), 0.0, 15)]
adaptive = AdaptiveEpsilon(setup.moc, non_principal, epsilon0=0.1, delta=epsilon_delta, value_unit=1000.0)
history, rows = [adaptive.value], []
for name, joints, q_change_mm, n_updates in phases:
    adaptive.set_active(joints)
    level = adaptive.information(q_change_mm)  # the value eq. 4.1 moves towards
    history += [adaptive.update(q_change_mm) for _ in range(n_updates)]
    start_eps = history[-n_updates - 1]
    to_90 = next(k + 1 for k, v in enumerate(history[-n_updates:]) if abs(v - level) <= 0.1 * abs(start_eps - level))
    rows.append({"phase": name, "summed MoC": adaptive.active_moc, "f (eq. 4.2)": level,
                 "epsilon at the end": history[-1], "updates to 90 % of the way": to_90})

# %%
# NBVAL_CHECK_OUTPUT
print(f"delta = {epsilon_delta:g}; epsilon every 5th update:", np.round(history[::5], 4).tolist())
print(pd.DataFrame(rows).set_index("phase").round(4).to_string())

# %% [markdown]
# With δ = 0.3 ε covers 90 % of the way to its new level in 7 updates ($0.7^7 < 0.1 < 0.7^6$), whether it rises after the
# joint enters or decays once the values settle. In the settled phases $f = 0$ and ε shrinks geometrically, the
# first erratum above: nothing in eqs. 4.1-4.2 keeps a floor under it.
#
# **Try it.** Set `epsilon_delta = 0.6` in the parameter cell: ε now covers 90 % of the way within 3 updates
# ($0.4^3 < 0.1$) and ends the first settled phase at 0.00001 instead of 0.0028 (0.1 · 0.4¹⁰ against 0.1 · 0.7¹⁰);
# the level it rises to is the same $f$ = 0.2092 (reached to four decimals, against 0.2082 with δ = 0.3), because δ
# weighs the information but does not scale it.

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex07_epsilon_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): one update of the adaptive ε
#
# Write `epsilon_update(epsilon, q_change, summed_moc, delta, value_unit)`: the ε of eq. 4.1 after one update, for
# the current `epsilon`, a value change `q_change` $= Q_{t+1}(s,a) - Q_t(s,a)$ (in the units of the values, here
# mm), the summed MoC of the action space `summed_moc` (a fraction of 1), the weight `delta`, and the unit
# `value_unit` in which $|\Delta Q|$ enters the fraction of eq. 4.2 (the fraction is evaluated at
# $|\Delta Q| / $ `value_unit`). Return a float; use plain numpy. The cell after yours compares your function with
# the library's `AdaptiveEpsilon` on the regenerated model's MoC, for three action spaces, value changes from 0 to
# 40 m of either sign and two starting ε, after checking the decay by $1 - \delta$ when the values do not change.
#
# <details><summary>Hint</summary>
#
# Three lines: $x = |\Delta Q|$ / `value_unit`; $f = \frac{1 - e^{-x}}{1 + e^{-x}}$ times `summed_moc` (eq. 4.2);
# and eq. 4.1, $(1 - \delta)\,\varepsilon + \delta f$, returned as a `float`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex07_epsilon", "locked": false, "schema_version": 3, "solution": true, "task": false}
def epsilon_update(epsilon, q_change, summed_moc, delta, value_unit):
    """ε after one update of eqs. 4.1-4.2."""
    ### BEGIN SOLUTION
    x = abs(q_change) / value_unit
    information = (1.0 - np.exp(-x)) / (1.0 + np.exp(-x)) * summed_moc
    return float((1.0 - delta) * epsilon + delta * information)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex07_epsilon_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    spaces = [non_principal, tuple(sorted(non_principal + (first_added,))), tuple(range(6))]
    for joints in spaces:
        summed = float(setup.moc[list(joints)].sum()) / 100.0
        assert np.isclose(epsilon_update(0.2, 0.0, summed, 0.3, 1000.0), 0.7 * 0.2), (
            "no value change: f = 0, so epsilon must shrink by 1 - delta (0.2 to 0.14); look at eq. 4.1")
        assert np.isclose(epsilon_update(0.2, 500.0, summed, 0.3, 1000.0), epsilon_update(0.2, -500.0, summed, 0.3, 1000.0)), (
            "f depends on |dQ| only: a value change of -500 must give the same epsilon as +500")
        for eps in (0.1, 0.5):
            for q_change in (0.0, 3.5, -250.0, 1000.0, -40_000.0):
                library = AdaptiveEpsilon(setup.moc, joints, epsilon0=eps, delta=0.3, value_unit=1000.0).update(q_change)
                mine = epsilon_update(eps, q_change, summed, 0.3, 1000.0)
                assert np.isclose(mine, library, rtol=1e-12, atol=1e-15), (
                    f"joints {joint_label(joints)}, epsilon {eps}, dQ {q_change}: {mine} instead of {library}; check "
                    "that x = |dQ| / value_unit enters (1 - e^-x) / (1 + e^-x) and that f is scaled by the summed MoC")
    print(f"epsilon_update matches AdaptiveEpsilon on {len(spaces)} action spaces x 2 starting values x 5 value changes")

# %% [markdown]
# ## The experiment (thesis 4.3.4): every goal x algorithm x run, executed in PyBullet
#
# Both algorithms use the thesis parameters (printed below; α is divided by the 8 tilings) on the task defined
# above. **Static_AS** starts with the non-principal joints and ε = 0.1; after 2000 trials of a phase without
# convergence it aborts, discards the weights, adds one joint drawn at random and starts again (trials are counted
# across restarts). **Dynamic_AS** starts with the same joints; after every trial it records the accumulated reward
# $G_k$ (the sum of the trial's rewards, mm), and when the last $C$ trials since the action space last changed show
# no progress (the mean of their second half within $\pm C$ mm of the mean of their first half, and no trial or
# greedy check of them reached the goal), it adds the next joint in the entrance order, **keeping** the weights; ε
# follows eqs. 4.1-4.2. Every learned trajectory is then executed in PyBullet.
#
# What the thesis leaves open is the kit's default reading (`DEFAULT_SETTINGS`, printed below; every field with the
# thesis line it reads in `environment_docs/rl_adaptation_task.md`): every action value starts at the realistic
# $Q_0 = -d_0 / (1 - \gamma)$ ($d_0$ the starting distance from the goal, mm: the return of standing still),
# accumulating traces (eq. 2.12, as on the chain above), the thesis's entrance order J2, J5, J3 (Table 2), and the
# adaptive ε of eqs. 4.1-4.2 applied after every SARSA step with the value change in units of $d_0$, kept at or
# above 0.1 × the summed MoC of the action space. The procedures are cached in `out_dir/cache/rl/`, keyed by the
# skill model, the settings and the learner's code, so a re-run with the same inputs reads them instead of learning
# again.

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

# %% [markdown]
# **The constant C, one Dynamic_AS procedure at a time.** The cell below runs run 1 of Dynamic_AS on the first goal
# that needs a principal joint again, with C as a window of trials (section 4.3.4: "number of trials before adding
# more DoF") and as a band of accumulated reward (section 4.2.1: "does not change by more than ±C") given
# separately; with both at the thesis's 150 it repeats the experiment's run exactly (the assert checks it).

# %%
c_goal = outside[0] if outside else goals[-1]
c_window, c_band_mm = DEFAULT_SETTINGS.plateau_window, DEFAULT_SETTINGS.plateau_band_mm
c_settings = replace(DEFAULT_SETTINGS, plateau_window=c_window, plateau_band_mm=c_band_mm)
one = run_procedure(setup, c_goal, "Dynamic_AS", 1, seed=ctx.seed, validate=False, settings=c_settings).result
run1_trials = {(o.result.goal, o.result.algorithm): o.result.trials for o in outcomes if o.run == 1}
if c_goal in goals and c_settings == DEFAULT_SETTINGS:
    assert one.trials == run1_trials[(c_goal, "Dynamic_AS")], "run 1 of the experiment is not reproduced"

# %%
# NBVAL_CHECK_OUTPUT
print(f"Dynamic_AS on {c_goal}, C = {c_window} trials / ±{c_band_mm:g} mm: {one.trials} trials, converged {one.converged}")
print("action space grew at trials:", [(trial, text) for trial, text in one.events])

# %% [markdown]
# **Try it.** Halve the window: `c_window = 75`. The joints enter sooner (J2 after 79 trials instead of 150, J3
# after 555 instead of 831), yet this run converges after 1242 trials instead of 1150: a joint added before the
# last one has been learned enlarges the space to explore. Double it, `c_window = 300`: only J2 is added (after 301
# trials), which is enough for A2, and the run takes 1939 trials. Then set `c_window = 150` and `c_band_mm = 0`: no
# half-window mean stays exactly level, because ε's floor keeps the trials varied, so the action space never grows
# and the run gives up after 20 000 trials without converging (about a minute). (Numbers of a full run; a single
# run varies a lot, and with the quick mode's model the same changes give 644, 1306 and again 20 000 trials against
# 1766: the entrance times move with the window, the totals only on average.)

# %% [markdown]
# The regenerated trials beside Table B4.1, per goal and algorithm:

# %%
thesis = load_thesis_rl_trials()
side = means_beside_thesis(results, thesis, needs_principal=outside)
_ = ctx.save_table(side.round(1), "table_rl_means_vs_thesis", caption="Mean and SD of trials to convergence per goal and algorithm: simulation beside Table B4.1",
                   data_source="synthetic")

# %%
# NBVAL_CHECK_OUTPUT
print(side.round(0).to_string())

# %% [markdown]
# Figure 18 shows the same as bars on a log scale. Each goal's label names both groupings, the simulation's (from the
# reachability table above) and the thesis's (A2 alone non-principal), so the thesis's bars are read with the
# thesis's grouping.

# %%
labels = [g for g in GOAL_ORDER if g in goals]
fig = figure_trials_beside_thesis(side, labels, needs_principal=outside, thesis_non_principal=THESIS_NON_PRINCIPAL_GOALS)
ctx.save_figure(fig, "figure_18", caption="Dynamic versus static action space: mean trials to convergence per goal, simulation beside the thesis's Table B4.1")
plt.show()

# %% [markdown]
# Figure 21 follows run 1 of every goal trial by trial: the accumulated reward $G_k$ of each trial, as a trailing
# mean of at most 25 trials (over fewer at the start, so the first trials are drawn too). A trial that times out
# collects one reward of about minus the distance to the goal per action, so a learner that has not yet found the
# way sits near $-$(actions per trial) $\times d_0$, the starting distance printed above: with 200 actions about
# −40 000 mm for the high goals, 200 mm away, and −13 000 mm for B1 and C1, 67 mm away (horizontal dotted lines,
# one per goal). $G_k$ rises towards 0 as the
# trials get shorter and end nearer the goal.
# The vertical dotted lines mark when Dynamic_AS added a joint or Static_AS aborted and restarted with one more.

# %%
run1 = {(o.result.goal, o.result.algorithm): o.result for o in outcomes if o.run == 1}
timeout_return = {g: -setup.task(g).max_steps * setup.task(g).end_error_mm(np.zeros(6)) for g in labels}
fig = figure_learning_curves(run1, labels, timeout_return=timeout_return)
ctx.save_figure(fig, "figure_21", caption="Learning curves of one run per learning goal: accumulated reward per trial")
plt.show()

# %% [markdown]
# ## The robot executing an adapted reach
#
# Run 1 of Dynamic_AS on the last goal, executed in PyBullet (position control, then a 0.5 s hold); the image shows
# the final posture with the goals of Table B3.1 as red spheres.

# %%
shown = run1[(labels[-1], "Dynamic_AS")]
executed = execute_trajectory(adapted_trajectory(setup.trajectory, shown.offset_rad), setup.dt,
                              goal_mm=LEARNING_GOALS[shown.goal])
image = render_image(executed.q_executed[-1], markers_mm=LEARNING_GOALS, camera_distance_m=1.25,
                     target_m=(0.22, 0.0, 0.28))
fig = figure_adapted_reach(image, flange_position(setup.trajectory), executed, goal=shown.goal, goals_mm=LEARNING_GOALS)
ctx.save_figure(fig, "figure_rl_adapted_reach", caption="The robot executing a reach adapted by Dynamic_AS, rendered by PyBullet, and its flange path")
plt.show()

# %% [markdown]
# The same two reaches moving: the DH chain of Table B2.1 along the demonstrated (generalized) trajectory and along
# the one Dynamic_AS adapted, in step, with the flange's path dotted behind it. The animation is saved as
# `figures/figure_rl_reach_animation.gif` in the output folder.

# %%
gif = animate_reaches({"demonstrated (GMR)": setup.trajectory, f"adapted to {shown.goal} (Dynamic_AS)": adapted_trajectory(setup.trajectory, shown.offset_rad)},
                      ctx.figures_dir / "figure_rl_reach_animation.gif", goals_mm=LEARNING_GOALS,
                      title="RV-2F-1D, demonstrated and adapted reach")
display(HTML(gif_html(gif, alt="the robot's demonstrated and adapted reach, animated")))

# %% [markdown]
# ## Hypotheses H1 and H2, beside the thesis
#
# H1 (section 4.3.1): Dynamic_AS learns differently from Static_AS; the direction the thesis reports is fewer trials
# where the goal needs principal joints. H2: goals that need principal joints cost more trials than those that do
# not. Each side is grouped by its own reading: the simulation by the reachability table, the thesis with A2 as
# its only non-principal goal.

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
fig = figure_epsilon_per_trial(run1, labels)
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
_ = ctx.save_table(grouping.round(1), "table_rl_grouping_readings",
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
# The comparison with the thesis needs a few more quantities, computed below: the trials of the goals inside the
# non-principal space, the thesis's Static_AS − Dynamic_AS difference per goal (in units of the 2000-trial abort, on
# the goals the thesis says need principal joints), the thesis's entrance order (from the MoC of its Tables
# B9.1-B9.2) and the summed MoC of the action space once two joints have been added.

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

# %% [markdown]
# **Where the simulation disagrees with the thesis, and why.**
#
# 1. *The grouping of the goals is reversed* (the kinematic argument above): in the simulation the side goals B1, C1
#    are reached with the non-principal joints and the high goals need a principal joint; the thesis has A2 as the
#    only non-principal goal. H2 is therefore tested on different goals on the two sides.
# 2. *Absolute trial counts are comparable only under a reading of what the thesis leaves open.* It does not define
#    a trial, the state, the actions, the initial values or the convergence test. A joint rotation of about 8 deg
#    (B1, C1) is found quickly even from the realistic initial value; `table_rl_sensitivity` above gives the trials
#    under every reading, how many of the ten cells come within a factor of 2 of Table B4.1, and which reading comes
#    closest.
# 3. *Static_AS's cost comes in aborts of 2000 trials.* Which joint it adds is random, so its count varies with the
#    number of aborts (up to one per principal joint, until a joint that reaches the goal is drawn). The thesis's
#    Static_AS means exceed its Dynamic_AS means by almost the same number of aborts on every goal that needs
#    principal joints (printed above), which a random choice of joint does not produce; notebook 08 shows that
#    Static_AS − Dynamic_AS of the same run number is 6000 ± 7 trials on 15 of those 40 runs, as if the two
#    algorithms had shared their random numbers.
# 4. *The entrance order*: the default enters the joints in the thesis's order (Table 2); the regenerated MoC would
#    give another (both printed above; J2 and J5 nearly tie). Where the first added joint cannot raise the tool by
#    200 mm, Dynamic_AS grows once more.
# 5. *The adaptive ε acts only on a suitable scale.* With the value change in mm the fraction of eq. 4.2 is 1 for
#    any change above a few mm and ε would stay at the summed MoC of the action space (printed above for two added
#    joints); with the printed rule it decays geometrically once the values stop changing (the lemma's erratum).
#    The default applies it after every SARSA step with the value change in units of $d_0$, and keeps a floor:
#    ε rises after every expansion and falls as learning settles (`figure_rl_epsilon`).
# 6. *C is used for two quantities*, the reward band of section 4.2.1 and the window of section 4.3.4; the kit uses
#    150 for both (the Try-it above separates them).

# %%
_ = ctx.note(
    "## Robot adaptation: results beside Table B4.1\n"
    f"{len(results)} learning procedures ({', '.join(labels)} x Dynamic_AS, Static_AS x {n_runs} run(s)); "
    f"{int(results['converged'].sum())} converged, {int(results['pybullet_reached'].sum())} ended within "
    f"{tolerance:g} mm of their goal in PyBullet (largest end error {results['pybullet_error_mm'].max():.1f} mm).\n\n"
    + side.round(0).to_markdown() + "\n\n"
    f"H1: {'supported' if h1 else 'not supported'}; H2: {'supported' if h2 else 'not supported'} (simulation grouping: "
    f"non-principal {', '.join(inside)}; thesis: A2). Goals inside the non-principal space: {inside_trials.min()}-"
    f"{inside_trials.max()} trials. Thesis Static_AS - Dynamic_AS on its principal goals: "
    f"{static_extra.min() / abort_after:.2f}-{static_extra.max() / abort_after:.2f} aborts of {abort_after} trials. "
    f"Entrance order: {', '.join(entrance_order)} (the regenerated MoC would give {', '.join(model_order)}). "
    f"`table_rl_sensitivity`: the default has {int(sensitivity.loc['default', 'cells within x2'])} of "
    f"{len(mean_columns)} cells within a factor of 2 of B4.1; closest to the thesis's means: {closest!r}. "
    "The reasons for the differences are listed at the end of notebook 07."
)
