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
# # 02 - Recordings, file names, exclusions, filtering and segmentation (thesis 3.2-3.3, 3.7)
#
# The chapter-3 data are G4 Polhemus recordings of reach-to-grasp movements to four targets (NC, FC, FCL, FIL):
# 16 subjects with stroke and 13 controls, 2 sets x 40 trials each, five 6-DoF sensors (M1 index MCP, M2 forearm,
# M3 upper arm, M4 acromion, M5 sternum) at 120 Hz. The real ENHANCE recordings are not public; with `data_dir = None`
# the kit writes a synthetic cohort **as files in the same format** (`environment_docs/data_format.md`) and everything
# below reads it through the loaders a lab would use on its own files.
#
# Steps shown here:
# 1. the dataset folder;
# 2. file-name checks and the renaming plan (thesis 3.3.1), applied as links in `out_dir`, never in place;
# 3. exclusions (thesis 3.3.2) with the counts per group of section 3.7;
# 4. the 6-Hz zero-phase Butterworth filter;
# 5. movement segmentation: onset/offset at 10 % of the peak M2 speed, the sub-movement split at the M3 speed
#    minimum (thesis 3.3.3), on example trials and against the synthetic ground truth.
#
# The batch step writes the inputs of notebooks 03-05 to `out_dir/data/`: `ch3_trajectories.csv.gz` (segmented,
# scaled, time-normalised EE/SA/SE trajectories), `ch3_trial_measures.csv` and `ch3_skipped.csv`.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort of the kit
n_points = 100  # time points per resampled trajectory
n_jobs = 1  # worker processes of the batch step (results do not depend on it)

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import signal

from stgmm_lib.notebook import setup_notebook
from stgmm_lib.stroke import (
    CUTOFF_HZ,
    PLAUSIBILITY_RULES,
    QUICK_SUBJECTS,
    PlausibilityLimits,
    apply_rename_plan,
    design_cutoff_hz,
    exclusion_summary,
    fill_dropped,
    load_recording,
    name_repair_check,
    reach_speeds,
    read_dataset_tables,
    read_name_truth,
    segment_reach,
    segmentation_accuracy,
    segmentation_errors,
    zero_phase_gain,
)
from stgmm_lib.thesis import load_reference
from stgmm_lib.workflow import load_or_process, synthetic_dataset

ctx = setup_notebook("02_recordings_and_segmentation", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
pd.set_option("display.width", 140)

# %% [markdown]
# ## 1. The dataset
#
# In quick mode the synthetic cohort holds only `QUICK_SUBJECTS` (4 subjects with stroke, 4 controls).
# The batch result is cached in `out_dir/data/` and reused by the later notebooks.

# %%
if ctx.data_dir is None:
    dataset = synthetic_dataset(
        ctx.out_dir,
        seed=ctx.seed,
        subjects=list(QUICK_SUBJECTS) if ctx.quick else None,
        progress=not ctx.quick,
    )
    data_source = "synthetic"
else:
    dataset = ctx.data_dir
    data_source = "user"
result = load_or_process(
    ctx.data_dir, ctx.out_dir, n_points=n_points, n_jobs=n_jobs, seed=ctx.seed, quick=ctx.quick, progress=not ctx.quick
)
subjects, trials = read_dataset_tables(dataset)
synthetic = (dataset / "ground_truth").is_dir()  # only synthetic datasets carry their ground truth
if synthetic:
    from data_synth.ground_truth import read_trials

    truth = read_trials(dataset).assign(file=lambda t: t["file"].str.replace(r"\.(csv|xlsx)$", "", regex=True))
    name_truth = read_name_truth(dataset)

# %%
# NBVAL_CHECK_OUTPUT
n_files = len(result.rename_plan)
print(f"subjects: {subjects['group'].value_counts().sort_index().to_dict()}")
print(f"trials in trials.csv: {len(trials)}, recording files: {n_files}")
print(f"targets: {trials['target'].value_counts().sort_index().to_dict()}")

# %% [markdown]
# ## 2. File names and the renaming plan
#
# Names must read `g4_CCNNnS<set>T<trial><SESSION>`. `plan_renames` repairs separators and case, initials within one
# typing error of a single subject of the same country, and wrong session types (from the trial log), and lists the
# names it cannot repair. The plan is applied as symbolic links into `out_dir/data/renamed_recordings/`; the
# originals are left untouched.

# %%
# NBVAL_CHECK_OUTPUT
plan = result.rename_plan
status_counts = plan["status"].value_counts().reindex(["ok", "repaired", "unrepairable"], fill_value=0)
print(status_counts.to_dict())
bad = plan[plan["status"] != "ok"].copy()
bad_stems = bad["new"].where(bad["new"] != "", bad["old"]).str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False)
owner = trials.set_index("file")["subject_id"]
subjects_with_errors = sorted(set(owner.reindex(bad_stems).dropna()))
print(
    f"subjects with at least one invalid file name: {len(subjects_with_errors)} of {len(subjects)} "
    f"({100 * len(subjects_with_errors) / len(subjects):.0f} %)"
)
written = apply_rename_plan(plan, dataset / "recordings", ctx.data_out / "renamed_recordings", mode="link")
print(f"linked under corrected names: {len(written)} files")

# %%
ctx.save_table(
    bad.set_index("old"),
    "table_rename_plan",
    caption="Recording names that needed a repair or could not be repaired (all other names were valid)",
    data_source=data_source,
)
bad.head(12)

# %% [markdown]
# For the synthetic cohort the true name of every file is known: each repaired name must be the true one, and the
# unrepairable names must be the ones the generator made ambiguous on purpose.

# %%
# NBVAL_CHECK_OUTPUT
if synthetic:
    check = name_repair_check(plan, name_truth)
    erroneous = check[check["error"] != ""]
    print(f"files with a name error: {len(erroneous)}")
    print(
        f"  repaired to the true name: {int(((erroneous['status'] == 'repaired') & erroneous['correct']).sum())}"
        f" of {int(erroneous['repairable'].sum())} repairable"
    )
    print(
        f"  listed as unrepairable: {int((erroneous['status'] == 'unrepairable').sum())}"
        f" of {int((~erroneous['repairable']).sum())} unrepairable"
    )
    print(f"all names handled as intended: {bool(check['correct'].all())}")
    print(erroneous.groupby(["error", "status"]).size().to_string())

# %% [markdown]
# ## 3. Exclusions
#
# Trials are discarded when the experimenter marked them as erroneous: task failures (hand collided with the table,
# task not completed: "task failure" in thesis 3.7) and other exclusions (did not wait after grasping, target
# misplaced); when the file is damaged (more than 10 % dropped samples), unreadable, unnamed or not segmentable. Section 3.7 reports 9 % discarded trials for the controls (0.7 % task
# failure) and 28 % for the subjects with stroke (15 % task failure); those published values are shown beside the
# counts (from the kit's reference file).

# %%
# NBVAL_CHECK_OUTPUT
exclusions = exclusion_summary(result, subjects)
reference = load_reference()
reference = reference[reference["table_id"] == "table_exclusions"]
for column in ("discarded_pct", "task_failure_pct"):
    published = reference[reference["column"] == column].set_index("row")["value"].astype(float)
    exclusions[f"thesis_{column}"] = published.reindex(exclusions.index)
ctx.save_table(
    exclusions.round(1),
    "table_exclusions",
    caption="Discarded trials per group: counts per reason and percentages of all trials (thesis 3.7 beside)",
    data_source=data_source,
)
print(exclusions.round(1).T.to_string())

# %%
# NBVAL_CHECK_OUTPUT
skipped = result.skipped
by_group = skipped.assign(group=skipped["group"].replace("", "unknown"))
print(by_group.groupby(["stage", "group"]).size().unstack(fill_value=0).to_string())
print()
for stage, part in skipped.groupby("stage"):
    example = part["reason"].iloc[0].replace(f"{dataset / 'recordings'}/", "")
    print(f"{stage:>12}: {example[:110]}")

# %% [markdown]
# ### Plausibility
#
# A file that loads can still hold values no arm and no G4 can produce: a sensor that reports the same values for the
# whole file (unplugged or stuck), a jump between two samples faster than an arm moves (a corrupted sample), or a
# position outside the tracker's range. Analysed, they give silently wrong angles or a wrong onset (one sample of
# 99999 cm makes the movement last 0.07 s), so the batch skips them at the `plausibility` stage, with the rule and
# the sample in the reason. The thresholds and their basis are in `environment_docs/data_format.md`; on the clean
# synthetic cohort no rule discards a single recording.

# %%
# NBVAL_CHECK_OUTPUT
limits = PlausibilityLimits()
print(f"thresholds: constant <= {limits.constant_cm} cm and {limits.constant_deg} deg over the file; jump > "
      f"{limits.max_speed_cm_s:g} cm/s or {limits.max_turn_deg_s:g} deg/s; range > {limits.max_range_cm:g} cm or < "
      f"{limits.min_range_cm:g} cm from the transmitter")
implausible = skipped.loc[skipped["stage"] == "plausibility", "reason"].str.extract(r": (" + "|".join(PLAUSIBILITY_RULES) + r"): ")[0]
print("recordings skipped per rule:", {rule: int((implausible == rule).sum()) for rule in PLAUSIBILITY_RULES})

# %% [markdown]
# ## 4. Filtering
#
# A 2nd-order Butterworth applied forward and backward (`scipy.signal.sosfiltfilt`) has the squared magnitude of the
# single pass, so designed at 6 Hz it would be -3 dB at only 4.8 Hz. The kit designs it at a corrected cutoff so
# that the zero-phase response is -3 dB at exactly 6 Hz (derivation in `stgmm_lib.stroke.signals`).

# %%
# NBVAL_CHECK_OUTPUT
fs = 120.0
freqs = np.linspace(0.05, 30, 2000)
gain = zero_phase_gain(freqs, fs)
naive_sos = signal.butter(2, CUTOFF_HZ, fs=fs, output="sos")
naive_gain = np.abs(signal.sosfreqz(naive_sos, worN=freqs, fs=fs)[1]) ** 2
minus3 = freqs[np.argmin(np.abs(gain - 1 / np.sqrt(2)))]
naive_minus3 = freqs[np.argmin(np.abs(naive_gain - 1 / np.sqrt(2)))]
print(f"design cutoff of the 2nd-order Butterworth: {design_cutoff_hz(CUTOFF_HZ, fs):.2f} Hz")
print(f"-3 dB point of the zero-phase filter: {minus3:.2f} Hz (uncorrected design: {naive_minus3:.2f} Hz)")

# %%
analysed = result.measures.sort_values(["group", "subject", "set", "trial"])
examples = pd.concat([part.iloc[[0, len(part) // 2]] for _, part in analysed.groupby("group")]).reset_index(drop=True)
on_disk = plan.assign(stem=plan["new"].str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False)).set_index("stem")


def example_recording(file_stem):
    return fill_dropped(load_recording(dataset / "recordings" / on_disk.loc[file_stem, "old"]))


first = examples.iloc[-1]
rec = example_recording(first["file"])
raw_speed = reach_speeds(rec, cutoff_hz=None)[:, 0]
smooth_speed = reach_speeds(rec)[:, 0]

fig, axes = plt.subplots(1, 2, figsize=(12, 4))
ax = axes[0]
ax.plot(freqs, 20 * np.log10(gain), label="zero-phase, corrected design (kit)")
ax.plot(freqs, 20 * np.log10(naive_gain), "--", label="zero-phase, designed at 6 Hz")
ax.axhline(-3, color="grey", lw=0.8)
ax.axvline(minus3, color="C0", lw=0.8, ls=":")
ax.annotate(f"-3 dB at {minus3:.2f} Hz", (minus3, -3), xytext=(minus3 + 2, 0), arrowprops={"arrowstyle": "->"})
ax.set(xlim=(0, 30), ylim=(-60, 3), xlabel="frequency (Hz)", ylabel="gain (dB)", title="Butterworth low-pass, 120 Hz")
ax.legend(loc="lower left")
ax = axes[1]
t = rec.time - rec.time[0]
ax.plot(t, raw_speed, color="0.6", lw=0.7, label="from raw positions")
ax.plot(t, smooth_speed, color="C3", label="after the 6-Hz low-pass")
ax.set(
    xlabel="time (s)",
    ylabel="M2 tangential speed (cm/s)",
    title=f"{first['file']} ({first['group']}, {first['target']})",
)
ax.legend()
fig.tight_layout()
ctx.save_figure(
    fig,
    "figure_filter_response",
    caption="Frequency response of the 6-Hz zero-phase filter and an example M2 speed before and after it",
)
plt.show()

# %% [markdown]
# ## 5. Segmentation
#
# Onset and offset: first and last sample of the run, around the peak, where the M2 (forearm) speed is at least 10 %
# of its peak. Split: the most prominent local minimum of the M3 (upper-arm) speed between them, where the raise of
# the arm turns into the reach forward. Dotted lines mark the ground truth of the synthetic cohort.

# %%
truth_by_file = truth.set_index("file") if synthetic else None
fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharey=False)
for ax, (_, row) in zip(axes.ravel(), examples.iterrows()):
    rec = example_recording(row["file"])
    speeds = reach_speeds(rec)
    seg = segment_reach(speeds[:, 0], speeds[:, 1])
    t = rec.time - rec.time[0]
    ax.plot(t, speeds[:, 0], color="C0", label="M2 (forearm)")
    ax.plot(t, speeds[:, 1], color="C2", label="M3 (upper arm)")
    ax.axhline(seg.threshold, color="C0", lw=0.7, ls="--", label="10 % of M2 peak")
    for frame, name, colour in ((seg.onset, "onset", "k"), (seg.split, "split", "C1"), (seg.offset, "offset", "C3")):
        if frame is not None:
            ax.axvline(t[frame], color=colour, lw=1.2, label=name)
        if truth_by_file is not None and truth_by_file.loc[row["file"], f"{name}_frame"] >= 0:
            ax.axvline(t[int(truth_by_file.loc[row["file"], f"{name}_frame"])], color=colour, lw=1.0, ls=":")
    margin = int(0.5 * fs)
    ax.set_xlim(t[max(seg.onset - margin, 0)], t[min(seg.offset + margin, len(t) - 1)])
    ax.set(
        xlabel="time (s)", ylabel="tangential speed (cm/s)", title=f"{row['file']} ({row['group']}, {row['target']})"
    )
axes[0, 0].legend(fontsize=8)
fig.tight_layout()
ctx.save_figure(
    fig,
    "figure_segmentation_examples",
    caption="Speed profiles of example trials with the detected onset, split and offset (dotted: ground truth)",
)
plt.show()

# %% [markdown]
# Accuracy over all analysed trials of the synthetic cohort (errors in frames of 1/120 s; target: onset and offset
# within 3 frames on at least 95 % of the trials).

# %%
# NBVAL_CHECK_OUTPUT
if synthetic:
    errors = segmentation_errors(result.measures, truth)
    accuracy = segmentation_accuracy(errors, tolerance_frames=3)
    ctx.save_table(
        accuracy.round(2),
        "table_segmentation_accuracy",
        caption="Share of trials with onset, split and offset within 3 frames of the ground truth, and mean absolute errors",
        data_source="synthetic",
    )
    print(accuracy.round(1).to_string())

# %% [markdown]
# ## 6. Movement measures
#
# Per group and target: movement time (onset to offset) and final elbow-extension angle (at offset), as computed
# by the batch step; notebook 05 analyses them statistically against Table 1.

# %%
# NBVAL_CHECK_OUTPUT
overview = result.measures.groupby(["group", "target"])[
    ["movement_time_s", "final_EE_deg", "trunk_displacement_cm"]
].mean()
print(overview.round(1).to_string())

# %%
accuracy_text = ""
if synthetic:
    accuracy_text = (
        f" Against the synthetic ground truth, onset was within 3 frames on {accuracy.loc['all', 'onset_within_pct']:.1f} % "
        f"and offset on {accuracy.loc['all', 'offset_within_pct']:.1f} % of the {int(accuracy.loc['all', 'trials'])} analysed trials."
    )
_ = ctx.note(
    "## Recordings and segmentation\n"
    f"File names: {status_counts['ok']} valid, {status_counts['repaired']} repaired, {status_counts['unrepairable']} "
    f"unrepairable; {len(subjects_with_errors)} of {len(subjects)} subjects had at least one invalid name "
    "(thesis 3.3.1: about 15 %). "
    f"Discarded trials: control {exclusions.loc['control', 'discarded_pct']:.1f} % "
    f"(task failure {exclusions.loc['control', 'task_failure_pct']:.1f} %), stroke "
    f"{exclusions.loc['stroke', 'discarded_pct']:.1f} % (task failure {exclusions.loc['stroke', 'task_failure_pct']:.1f} %); "
    f"thesis 3.7: {exclusions.loc['control', 'thesis_discarded_pct']:g} % ({exclusions.loc['control', 'thesis_task_failure_pct']:g} %) "
    f"and {exclusions.loc['stroke', 'thesis_discarded_pct']:g} % ({exclusions.loc['stroke', 'thesis_task_failure_pct']:g} %). "
    "Skipped files and trials by stage: "
    + (", ".join(f"{stage} {n}" for stage, n in skipped["stage"].value_counts().items()) or "none")
    + " (reasons in data/ch3_skipped.csv). "
    "The zero-phase filter is -3 dB at "
    f"{minus3:.2f} Hz by design (an uncompensated 6-Hz design would be -3 dB at {naive_minus3:.2f} Hz)." + accuracy_text
)
