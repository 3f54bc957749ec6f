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
# The batch step writes the inputs of notebooks 03-05 to `out_dir/data/`: `ch3_segments.csv.gz` (the filtered EE, SA
# and SE angles of every analysed trial from onset to offset, in degrees, at the recording's samples),
# `ch3_trial_measures.csv` and `ch3_skipped.csv`. How the segments are then scaled and resampled for the models is a
# reading of the thesis that notebooks 03 and 04 take up.
#
# **How to read it.** The two methods of section 3.3.3, the zero-phase Butterworth low-pass and the 10 % onset/offset
# rule, are first written out in a few lines of numpy and checked against the library on the same recordings; then
# the library runs them on every file. "Try it" boxes say which parameter or line to change and what you will see.
# The two graded exercises (a file-name check, the tangential speed) follow the kit's nbgrader format
# (`environment_docs/exercises.md`); `python3 dev.py student --out DIR` writes the version without solutions.

# %% tags=["parameters"]
out_dir = "../results"
quick = False
seed = 0
data_dir = None  # a dataset folder in the documented format, or None for the synthetic cohort of the kit
n_jobs = 1  # worker processes of the batch step (results do not depend on it)
dask_address = None  # a Dask scheduler (tcp://host:8786) or local:N worker processes; None: joblib here

# %%
import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import signal

from stgmm_lib.interactive import explore
from stgmm_lib.notebook import setup_notebook
from stgmm_lib.parallel import connect
from stgmm_lib.stroke import (
    CUTOFF_HZ,
    ONSET_FRACTION,
    PLAUSIBILITY_RULES,
    QUICK_SUBJECTS,
    InvalidG4Name,
    PlausibilityLimits,
    SegmentationPanel,
    apply_rename_plan,
    design_cutoff_hz,
    exclusion_summary,
    fill_dropped,
    load_recording,
    lowpass,
    name_repair_check,
    parse_g4_name,
    plot_filter_response,
    plot_segmentation_examples,
    reach_speeds,
    read_dataset_tables,
    read_name_truth,
    segment_reach,
    segmentation_accuracy,
    segmentation_errors,
    tangential_velocity,
    zero_phase_gain,
)
from stgmm_lib.thesis import load_reference
from stgmm_lib.workflow import calibrated_cells, load_or_process, synthetic_dataset

ctx = setup_notebook("02_recordings_and_segmentation", out_dir=out_dir, quick=quick, seed=seed, data_dir=data_dir)
cluster = connect(dask_address)  # joblib's parallel steps go to the cluster from here on
pd.set_option("display.width", 140)

# %% [markdown]
# > **Try it.** Run the notebook once with `quick = False` and once with `quick = True`, and compare the line
# > "subjects with at least one invalid file name" of section 2. The full cohort has 4 of 29 subjects (14 %), close
# > to the 15 % of thesis 3.3.1; quick mode prints 4 of 8 (50 %). The quick subset (`QUICK_SUBJECTS`, 4 subjects
# > with stroke and 4 controls) was chosen to hold every subject with a name error, so that the repairs run even in
# > a fast pass; in quick mode that share says nothing about the cohort. Then set `seed = 1` (quick mode): a new
# > synthetic cohort puts the name errors on other subjects (2 of the 8 now, 80 files instead of 160), and the
# > discarded trials of section 3 move by chance, from 12.8 % to 10.3 % for the controls and from 31.9 % to 27.5 % for
# > the subjects with stroke (thesis 3.7: 9 % and 28 %).

# %% [markdown]
# ## 1. The dataset
#
# A dataset folder holds two tables and two folders of recordings (`environment_docs/data_format.md`):
#
# * `subjects.csv`: one row per subject (group, country, initials, affected side, FMA and MAS for the subjects with
#   stroke);
# * `trials.csv`: one row per trial as the experimenter logged it (file name, set, trial, target, and whether the
#   experimenter excluded it and why);
# * `recordings/`: one file per trial, a time column and 6 columns per sensor (x, y, z in cm; azimuth, elevation,
#   roll in degrees) at 120 Hz;
# * `calibration/<subject>/`: the calibration movements and static postures used in notebook 03.
#
# The synthetic cohort adds `ground_truth/`, what the generator put into every file (true names, true onset and
# offset, true angles), so that each step can be measured against it. In quick mode the cohort holds only
# `QUICK_SUBJECTS` (4 subjects with stroke, 4 controls). The batch step (`load_or_process`) runs every step of this
# notebook on every file, caches its result in `out_dir/data/` (keyed by the content of its inputs) and is reused by
# the later notebooks; the cells below look inside it.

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
result = load_or_process(ctx.data_dir, ctx.out_dir, n_jobs=n_jobs, seed=ctx.seed, quick=ctx.quick,
                         progress=not ctx.quick)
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
# Names must read `g4_CCNNnS<set>T<trial><SESSION>`: `g4_`, the country code (`CA` Canada, `IL` Israel, `IN` India),
# the initials (two capitals of the forename, one lower-case letter of the surname), the set and trial numbers and
# the session type (`PRE`, `POST` or `FU`). The thesis met errors in the initials and in the session type;
# `plan_renames` repairs those and two more:
#
# * a wrong separator (`g4 ILKOvS1T3PRE`) or case (`G4_ILKOvS1T3PRE`);
# * initials within one typing error of exactly one subject of the same country (`g4_ILKQvS1T3PRE`);
# * a wrong session type, taken from the trial log (`...T3POST` where `trials.csv` says `PRE`).
#
# It lists the names it cannot repair (initials or a trial number missing) with the reason, and never guesses between
# two subjects. The plan is applied as symbolic links into `out_dir/data/renamed_recordings/`; the originals are
# left untouched.

# %%
# NBVAL_CHECK_OUTPUT
plan = result.rename_plan
status_counts = plan["status"].value_counts().reindex(["ok", "repaired", "unrepairable"], fill_value=0)
print(status_counts.to_dict())
bad = plan[plan["status"] != "ok"].copy()
bad_stems = bad["new"].where(bad["new"] != "", bad["old"]).str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False)
owner = trials.set_index("file")["subject_id"]
subjects_with_errors = sorted(set(owner.reindex(bad_stems).dropna()))
print(f"subjects with at least one invalid file name: {len(subjects_with_errors)} of {len(subjects)} "
      f"({100 * len(subjects_with_errors) / len(subjects):.0f} %)")
written = apply_rename_plan(plan, dataset / "recordings", ctx.data_out / "renamed_recordings", mode="link")
print(f"linked under corrected names: {len(written)} files")

# %%
ctx.save_table(bad.set_index("old"), "table_rename_plan", data_source=data_source,
               caption="Recording names that needed a repair or could not be repaired (all other names were valid)")
bad.head(12)

# %% [markdown]
# > **Try it.** In a new cell, call `parse_g4_name` on a name you break yourself, e.g.
# > `parse_g4_name("g4_ILKOvS1T01PRE")`, `"g4_ILKOVS1T1PRE"` or `"g4_ilKOvS1T1PRE"`. Each raises `InvalidG4Name`
# > with the part that is wrong: "trial number
# > '01' must be a positive integer without leading zeros", "initials 'KOV' must be two capital letters (forename) and
# > one lower-case letter (surname)", "country code 'il' is not one of CA, IL, IN". The batch writes the same reasons
# > into the `reason` column of the plan above and of `ch3_skipped.csv`.

# %% [markdown]
# For the synthetic cohort the true name of every file is known: each repaired name must be the true one, and the
# unrepairable names must be the ones the generator made ambiguous on purpose.

# %%
# NBVAL_CHECK_OUTPUT
if synthetic:
    check = name_repair_check(plan, name_truth)
    erroneous = check[check["error"] != ""]
    print(f"files with a name error: {len(erroneous)}")
    print(f"  repaired to the true name: {int(((erroneous['status'] == 'repaired') & erroneous['correct']).sum())}"
          f" of {int(erroneous['repairable'].sum())} repairable")
    print(f"  listed as unrepairable: {int((erroneous['status'] == 'unrepairable').sum())}"
          f" of {int((~erroneous['repairable']).sum())} unrepairable")
    print(f"all names handled as intended: {bool(check['correct'].all())}")
    print(erroneous.groupby(["error", "status"]).size().to_string())

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex02_file_name_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 1 (2 points): check a file name
#
# Write `parse_name(stem)` for a base name without extension. It returns the fields of a valid name as a tuple
# `(country, initials, set, trial, session)`, with `set` and `trial` as `int`, and `None` for a name that breaks
# the convention of thesis 3.3.1:
#
# * the fixed prefix `g4_` (lower case, one underscore);
# * a country code `CA`, `IL` or `IN`;
# * the initials: two capital letters of the forename and one lower-case letter of the surname;
# * `S` and the set number, then `T` and the trial number, both positive integers without leading zeros;
# * the session type `PRE`, `POST` or `FU`, and nothing after it.
#
# One regular expression does it (`re.fullmatch`, groups for the five fields). The cell after yours checks five names
# made by hand (each invalid one breaks one rule, and the failure names it), then compares your function with the
# library's `parse_g4_name` on every file name of this dataset (valid, repairable and unrepairable ones).
#
# <details><summary>Hint</summary>
#
# Build the pattern from left to right, one group per field: `g4_`, then `(CA|IL|IN)`, then `([A-Z]{2}[a-z])`, then
# `S` and a number that does not start with 0 (`[1-9]\d*`), the same after `T`, and `(PRE|POST|FU)`.
# `re.fullmatch` returns None when anything is left over at either end; `match.groups()` gives the five strings,
# of which two become `int`.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex02_file_name", "locked": false, "schema_version": 3, "solution": true, "task": false}
def parse_name(stem):
    """(country, initials, set, trial, session) of a valid G4 base name, or None."""
    ### BEGIN SOLUTION
    match = re.fullmatch(r"g4_(CA|IL|IN)([A-Z]{2}[a-z])S([1-9]\d*)T([1-9]\d*)(PRE|POST|FU)", stem)
    if match is None:
        return None
    country, initials, set_number, trial_number, session = match.groups()
    return country, initials, int(set_number), int(trial_number), session
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex02_file_name_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check


def library_fields(stem):
    try:
        return tuple(parse_g4_name(stem))
    except InvalidG4Name:
        return None


with exercise_check("Exercise 1"):
    valid = parse_name("g4_ILKOvS2T40POST")
    assert valid == ("IL", "KOv", 2, 40, "POST"), (
        f"g4_ILKOvS2T40POST is valid and gives ('IL', 'KOv', 2, 40, 'POST'), yours {valid!r}: check the order of the "
        "groups and that set and trial are converted with int()")
    by_hand = {"g4_ILKOvS1T01PRE": "a trial number with a leading zero", "g4_XXKOvS1T1PRE": "XX, not a country code",
               "g4_ILKOVS1T1PRE": "a capital letter for the surname", "g4_ILKOvS1T1FUx": "text after the session type"}
    for stem, what in by_hand.items():
        assert parse_name(stem) is None, f"{stem} has {what} and must give None, yours gives {parse_name(stem)!r}"
    stems = list(plan["old"].str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False))
    for stem in stems:
        expected = library_fields(stem)
        assert parse_name(stem) == expected, (
            f"{stem} (a file name of the dataset): the library gives {expected}, yours {parse_name(stem)!r}; compare it "
            "with the five rules of the prompt one by one")
    n_valid = sum(library_fields(stem) is not None for stem in stems)
    print(f"parse_name agrees with parse_g4_name on all {len(stems)} file names ({n_valid} valid) and 5 made by hand")

# %% [markdown]
# ## 3. Exclusions
#
# Trials are discarded when the experimenter marked them as erroneous: task failures (hand collided with the table,
# task not completed: "task failure" in thesis 3.7) and other exclusions (did not wait after grasping, target
# misplaced); when the file is damaged (more than 10 % dropped samples), unreadable, unnamed or not segmentable. Section 3.7 reports 9 % discarded trials for the controls (0.7 % task
# failure) and 28 % for the subjects with stroke (15 % task failure); those published values are shown beside the
# counts (from the kit's reference file). The synthetic cohort is generated at these rates, so for it they are inputs,
# not results: the reproduction report lists them as "calibrated".
#
# A dropped sample is a row in which all 30 sensor values (5 sensors, 3 positions and 3 angles each) are zero: the
# hub did not deliver it (thesis 3.3.2). With $N$ samples in a file, the file is damaged when
#
# $$f_\mathrm{dropped} = \frac{1}{N}\sum_{k=1}^{N} \mathbb{1}\left[\,p_{k,m} = 0 \text{ and } o_{k,m} = 0
#   \text{ for all sensors } m = 1 \dots 5\,\right] > 0.10 .$$
#
# The shorter gaps of the files that pass are filled by linear interpolation (`fill_dropped`) before any filtering,
# since a zero in the middle of a trajectory would be a step of tens of centimetres for the filter.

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
    calibrated=calibrated_cells("table_exclusions", ctx.data_dir),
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
# What to look for: the subjects with stroke lose two to three times as many trials as the controls, and most of the
# difference is task failures, as in thesis 3.7. The synthetic cohort draws the exclusions at the thesis's rates per
# group (9 % and 28 % discarded, 0.7 % and 15 % task failures; the rest split between the other experimenter notes
# and damaged files, an assumption of the generator), so the percentages scatter around the published ones by
# chance; with the 8 subjects of quick mode they scatter more. Every skipped file or trial is listed with its stage
# and reason in `out_dir/data/ch3_skipped.csv`: a batch never stops at one bad file.

# %% [markdown]
# ### Plausibility
#
# A file that loads can still hold values no arm and no G4 can produce: a sensor that reports the same values for the
# whole file or for half a second of it (unplugged or stuck), a position outside the tracker's range, orientations in
# radians, a jump between two samples faster than an arm moves (a corrupted sample), two sensors of one segment
# farther apart than on an adult arm or joint angles no arm reaches (sensors swapped or plugged into the wrong
# ports), and one recording filed under two trial names. Analysed, they give silently wrong angles or a wrong onset
# (one sample of 99999 cm makes the movement last 0.07 s), so the batch skips them at the `plausibility` stage, with
# the rule and the sample in the reason. The thresholds and their basis are in `environment_docs/data_format.md`. On
# the clean synthetic cohort the rules skip no recording in quick mode, and two of the 2320 recordings of the full
# cohort break a rule (out of range), below the 0.5 % the rules may cost.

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
# Thesis 3.3.3 says only that the trajectories were filtered "using a Butterworth filter with 6 Hz cutoff frequency".
# The order, the zero-phase application and the cut-off compensation below are **the kit's choices**:
#
# * a 2nd-order Butterworth low-pass ($n = 2$), designed by the bilinear transform for $f_s = 120$ Hz;
# * applied forward and then backward over the recording (`scipy.signal.sosfiltfilt`). The phase lags of the two
#   passes cancel, so the filter does not delay the movement, and the onset and offset below are not shifted;
# * designed at a cut-off $f_d$ such that the *two* passes together are -3 dB at $f_c = 6$ Hz.
#
# The digital Butterworth designed at $f_d$ has the squared magnitude
#
# $$|H(f)|^2 = \frac{1}{1 + \left(\tan(\pi f / f_s) \,/\, \tan(\pi f_d / f_s)\right)^{2n}} ,$$
#
# and the forward-backward pass multiplies it by itself: $|H_\mathrm{fb}(f)| = |H(f)|^2$. A design at
# $f_d = 6$ Hz is therefore -3 dB at 6 Hz for one pass but -6 dB for two, and -3 dB only near 4.8 Hz. Asking
# $|H_\mathrm{fb}(f_c)| = 1/\sqrt{2}$ gives the design cut-off
#
# $$\tan\frac{\pi f_d}{f_s} = \frac{\tan(\pi f_c / f_s)}{(\sqrt{2} - 1)^{1/(2n)}}, \qquad f_c = 6\ \mathrm{Hz},\;
#   f_s = 120\ \mathrm{Hz},\ n = 2 ,$$
#
# computed in the next cell (derivation in `stgmm_lib.stroke.signals`).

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

# %% [markdown]
# ### The filter written out
#
# With $K = \tan(\pi f_d / f_s)$ the bilinear transform of the analogue 2nd-order Butterworth gives the difference
# equation
#
# $$y_k = b_0 x_k + b_1 x_{k-1} + b_2 x_{k-2} - a_1 y_{k-1} - a_2 y_{k-2}$$
#
# with the coefficients
#
# $$(b_0, b_1, b_2) = \frac{K^2\,(1, 2, 1)}{1 + \sqrt{2}K + K^2}, \qquad a_1 = \frac{2(K^2 - 1)}{1 + \sqrt{2}K + K^2},
#   \qquad a_2 = \frac{1 - \sqrt{2}K + K^2}{1 + \sqrt{2}K + K^2} .$$
#
# The zero-phase filter runs it over the signal, then over the reversed result. Two details make it equal to
# `scipy.signal.sosfiltfilt` sample for sample: the signal is first extended at both ends by 9 samples mirrored
# through the end values (an odd extension), and each pass starts at rest at its first value (no start-up step).

# %%
def butterworth_2nd_order(cutoff_hz, fs):
    """b, a of the 2nd-order low-pass whose forward-backward pass is -3 dB at cutoff_hz."""
    K = np.tan(np.pi * cutoff_hz / fs) / (np.sqrt(2) - 1) ** (1 / 4)  # tan(pi f_d / fs), n = 2
    norm = 1 + np.sqrt(2) * K + K**2
    b = np.array([K**2, 2 * K**2, K**2]) / norm
    a = np.array([1.0, 2 * (K**2 - 1) / norm, (1 - np.sqrt(2) * K + K**2) / norm])
    return b, a


def one_pass(b, a, x):
    """The difference equation over x, started at rest at x[0]."""
    y = np.empty_like(x)
    x1 = x2 = y1 = y2 = x[0]
    for k, xk in enumerate(x):
        y[k] = b[0] * xk + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2
        x2, x1, y2, y1 = x1, xk, y1, y[k]
    return y


def zero_phase_lowpass(x, cutoff_hz, fs, pad=9):
    b, a = butterworth_2nd_order(cutoff_hz, fs)
    extended = np.concatenate([2 * x[0] - x[pad:0:-1], x, 2 * x[-1] - x[-2 : -pad - 2 : -1]])
    forward = one_pass(b, a, extended)
    backward = one_pass(b, a, forward[::-1])[::-1]  # the phase lags of the two passes cancel
    return backward[pad:-pad]


# %% [markdown]
# The check: the forearm (M2) positions of an example trial (the first trial of the first control), filtered by the
# cell above and by the library's `lowpass`. Then the speed from the raw and from the filtered positions: its peak,
# its mean at rest (the samples more than 0.1 s before the onset, where the arm does not move and the speed is
# tracker noise), and the onset and offset the 10 % rule finds on it.

# %%
analysed = result.measures.sort_values(["group", "subject", "set", "trial"])
examples = pd.concat([part.iloc[[0, len(part) // 2]] for _, part in analysed.groupby("group")]).reset_index(drop=True)
on_disk = plan.assign(stem=plan["new"].str.replace(r"\.(csv|xlsx)$", "", regex=True, case=False)).set_index("stem")


def example_recording(file_stem):
    return fill_dropped(load_recording(dataset / "recordings" / on_disk.loc[file_stem, "old"]))


first = examples.iloc[0]
rec = example_recording(first["file"])
try_cutoff_hz = CUTOFF_HZ  # Try it: 3.0 or 12.0
m2_mine = np.column_stack([zero_phase_lowpass(rec.positions[:, 1, i], try_cutoff_hz, fs) for i in range(3)])
m2_m3_library = lowpass(rec.positions[:, 1:3], fs, cutoff_hz=try_cutoff_hz)
assert np.allclose(m2_mine, m2_m3_library[:, 0], atol=1e-9), "the written-out filter differs from the library"
raw_speed = tangential_velocity(rec.positions[:, 1], fs)
speeds_try = tangential_velocity(m2_m3_library, fs)  # M2 and M3
smooth_speed, smooth_seg = speeds_try[:, 0], segment_reach(*speeds_try.T)
at_rest = slice(0, smooth_seg.onset - int(0.1 * fs))

# %%
# NBVAL_CHECK_OUTPUT
print(f"{first['file']}: the written-out filter equals lowpass to 1e-9 cm on all {len(rec.time)} samples")
print(f"cut-off {try_cutoff_hz:g} Hz: peak M2 speed {smooth_speed.max():.1f} cm/s (raw: {raw_speed.max():.1f}), "
      f"at rest {smooth_speed[at_rest].mean():.2f} cm/s (raw: {raw_speed[at_rest].mean():.2f})")
print(f"onset frame {smooth_seg.onset}, offset frame {smooth_seg.offset}")

# %% [markdown]
# > **Try it.** Set `try_cutoff_hz = 3.0` in the cell before last and run both cells, then `12.0`. The assert still
# > holds: the written-out filter follows the cut-off like the library. At 3 Hz the fast control reach is flattened:
# > its peak speed falls from 156.1 to 145.9 cm/s and the onset moves 2 frames earlier (frame 121 instead of 123).
# > At 12 Hz more tracker noise passes: the speed at rest rises from 0.17 to 0.41 cm/s (1.27 cm/s unfiltered). The
# > 6-Hz choice of the thesis sits between the two. A reach of a subject with stroke is slower and hardly changes
# > (for `g4_ILXBbS1T1PRE`, the first stroke trial of the figure in section 5, the peak is 33.9, 34.0 and 34.5 cm/s
# > at 3, 6 and 12 Hz; quick-mode values).

# %%
designs = {"zero-phase, corrected design (kit)": gain, "zero-phase, designed at 6 Hz": naive_gain}
fig = plot_filter_response(freqs, designs, minus3, rec.time - rec.time[0],
                           {"from raw positions": raw_speed, f"after the {try_cutoff_hz:g}-Hz low-pass": smooth_speed},
                           title=f"{first['file']} ({first['group']}, {first['target']})")
ctx.save_figure(fig, "figure_filter_response",
                caption="Frequency response of the 6-Hz zero-phase filter and an example M2 speed before and after it")
plt.show()

# %% [markdown]
# What to look for. Left: the kit's design (solid) crosses -3 dB at 6.00 Hz, the design at 6 Hz (dashed) at 4.83 Hz.
# Right: differentiating positions amplifies the tracker's noise (0.2 cm RMS, Appendix A2) by the sampling rate, so
# the raw speed at rest is about 1.3 cm/s of noise; after the filter it is about 0.2 cm/s, far below the 10 %
# threshold of a reach (about 16 cm/s for this trial), and the threshold crossings become clean.

# %% [markdown]
# **Move it.** In JupyterLab the cell below gives sliders for the low-pass cut-off and the onset/offset threshold
# (a fraction of the peak M2 speed) on the same trial; a batch run and the book draw the thesis's 6 Hz and 10 %.
# Watch the speed at rest grow with the cut-off, and the onset move earlier as the threshold falls.

# %%
def draw_segmentation(cutoff_hz, onset_fraction):
    speeds = tangential_velocity(lowpass(rec.positions[:, 1:3], fs, cutoff_hz=cutoff_hz), fs)
    try:
        seg = segment_reach(*speeds.T, fraction=onset_fraction)
    except ValueError as err:  # SegmentationError: e.g. the noise at rest above a very low threshold
        print(f"{cutoff_hz:g} Hz, {onset_fraction:.0%}: no segmentation, {err}")
        return
    time_s = rec.time - rec.time[0]
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(time_s, raw_speed, color="0.75", lw=0.8, label="from raw positions")
    ax.plot(time_s, speeds[:, 0], color="C0", label=f"after the {cutoff_hz:g}-Hz low-pass")
    ax.axhline(onset_fraction * speeds[:, 0].max(), color="C3", ls="--", lw=0.8, label=f"{onset_fraction:.0%} of the peak")
    for frame in (seg.onset, seg.offset):
        ax.axvline(time_s[frame], color="k", ls=":", lw=0.8)
    ax.set(xlabel="time (s)", ylabel="M2 speed (cm/s)", title=f"{first['file']}: onset and offset (dotted)")
    ax.legend(fontsize=8)
    print(f"{cutoff_hz:g} Hz, {onset_fraction:.0%}: onset frame {seg.onset}, offset frame {seg.offset}, "
          f"movement time {(seg.offset - seg.onset) / fs:.3f} s")
    plt.show()


explore(draw_segmentation, cutoff_hz=(2.0, 20.0, 0.5, float(CUTOFF_HZ)), onset_fraction=(0.02, 0.3, 0.01, float(ONSET_FRACTION)))

# %% [markdown]
# ## 5. Segmentation
#
# The speed of a sensor is the length of its velocity vector, from central differences of the filtered positions
# $p_k$ (cm) at $\Delta t = 1/120$ s:
#
# $$v_k = \left\lVert \frac{p_{k+1} - p_{k-1}}{2\,\Delta t} \right\rVert \ \mathrm{cm/s}
#   \qquad (\text{one-sided differences at the first and last sample}).$$
#
# The thesis writes that the tangential velocity was computed "by differentiating position samples and averaging
# linear velocity components"; an average of the components is not a speed (it can be negative, and it depends on
# the direction of the movement), so the kit takes the Euclidean norm, the usual definition.
#
# With $k^\ast$ the frame of the peak M2 (forearm) speed, onset and offset are the ends of the run around the peak
# in which that speed stays at or above 10 % of its peak:
#
# $$k_\mathrm{on} = \min\{k \le k^\ast : v_j \ge 0.1\, v_{k^\ast} \text{ for } k \le j \le k^\ast\}, \qquad
#   k_\mathrm{off} = \max\{k \ge k^\ast : v_j \ge 0.1\, v_{k^\ast} \text{ for } k^\ast \le j \le k\} .$$
#
# The split, where the raise of the arm turns into the reach forward, is the local minimum of the M3 (upper-arm)
# speed between onset and offset with the largest prominence (`scipy.signal.find_peaks`).
#
# ### The 10 % rule written out

# %%
def onset_offset(speed, fraction=0.10):
    """First and last frame of the run around the peak in which speed >= fraction * peak."""
    peak = int(np.argmax(speed))
    threshold = fraction * speed[peak]
    below = speed < threshold
    before = np.flatnonzero(below[:peak])  # samples below the threshold before the peak
    after = np.flatnonzero(below[peak:])  # ... and from the peak on
    if before.size == 0 or after.size == 0:
        raise ValueError("the movement is not fully inside the recording")
    onset = int(before[-1]) + 1  # the first sample of the run around the peak
    offset = peak + int(after[0]) - 1  # its last sample
    return onset, offset


# %% [markdown]
# Why "the run around the peak" and not simply the first and last samples above the threshold: a small movement
# before the reach (a shift of the hand at rest) or after it (a correction after the grasp) would otherwise stretch
# the segment. When the speed is above the threshold at the first or last sample, the movement is not complete in
# the recording; the library raises `SegmentationError` and the batch lists the trial at the `segmentation` stage.
#
# The check runs it on the first five analysed trials of every subject, against the library's `segment_reach` on
# the same speeds and against the frames the batch step stored in `ch3_trial_measures.csv`.

# %%
try_fraction = ONSET_FRACTION  # Try it: 0.05 or 0.20
checked = analysed.groupby("subject").head(5)
durations = []
for row in checked.itertuples():
    speeds = reach_speeds(example_recording(row.file))
    onset, offset = onset_offset(speeds[:, 0], try_fraction)
    seg = segment_reach(speeds[:, 0], speeds[:, 1], fraction=try_fraction)
    assert (onset, offset) == (seg.onset, seg.offset), f"{row.file}: differs from segment_reach"
    if try_fraction == ONSET_FRACTION:
        assert (onset, offset) == (row.onset_frame, row.offset_frame), f"{row.file}: differs from the batch"
    durations.append({"group": row.group, "movement_time_s": (offset - onset) / fs})
durations = pd.DataFrame(durations)

# %%
# NBVAL_CHECK_OUTPUT
print(f"onset_offset = segment_reach on {len(checked)} trials (threshold {try_fraction:.0%} of the peak)")
print("mean movement time (s):", durations.groupby("group")["movement_time_s"].mean().round(3).to_dict())

# %% [markdown]
# > **Try it.** Set `try_fraction = 0.05` in the cell before last and run both cells, then `0.20`. The movement time,
# > one of the measures of Table 1, depends on the threshold: the mean over the checked trials is 0.713 s for the
# > controls and 1.880 s for the subjects with stroke at 10 %, 0.774 s and 2.066 s at 5 %, 0.485 s and 1.650 s at
# > 20 % (quick mode, 40 trials). Most trials change by a few frames at each end; a few change by a whole
# > sub-movement. At 20 % the offset can fall into the dip between the two sub-movements (the control trial
# > `g4_CAFSuS1T5PRE`: 0.43 s instead of 0.93 s), and for a slow stroke reach the onset can too (`g4_ILXBbS1T3PRE`:
# > onset frame 900 instead of 751, 0.83 s instead of 2.18 s); at 5 % the offset can run on into a later corrective
# > movement (`g4_ILMLwS1T3PRE`: 2.33 s instead of 1.29 s).

# %% [markdown] nbgrader={"grade": false, "grade_id": "ex02_speed_prompt", "locked": true, "schema_version": 3, "solution": false, "task": false}
# ### Exercise 2 (2 points): the tangential speed
#
# Write `tangential_speed(positions, fs)`. It takes the positions of one sensor, an array of shape (N, 3) in cm
# sampled at `fs` Hz, and returns its speed $v_k$ (shape (N,), cm/s) as defined above: central differences inside
# the recording, one-sided differences at the first and the last sample (`np.gradient` does both), and the
# Euclidean norm of the velocity. The cell after yours checks a straight line travelled at 50 cm/s first, then
# compares your speed with the library's `reach_speeds` (M2 and M3 after the 6-Hz low-pass) on the four example
# trials of the figure below.
#
# <details><summary>Hint</summary>
#
# `np.gradient(positions, 1 / fs, axis=0)` differentiates every coordinate over the samples (central differences
# inside, one-sided at the ends) and gives the velocity, shape (N, 3), in cm/s; `np.linalg.norm(..., axis=1)` turns
# it into one speed per sample.
#
# </details>

# %% nbgrader={"grade": false, "grade_id": "ex02_speed", "locked": false, "schema_version": 3, "solution": true, "task": false}
def tangential_speed(positions, fs):
    """Speed (N,) in cm/s of positions (N, 3) in cm sampled at fs Hz."""
    ### BEGIN SOLUTION
    velocity = np.gradient(np.asarray(positions, dtype=float), 1.0 / fs, axis=0)
    return np.linalg.norm(velocity, axis=1)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "ex02_speed_tests", "locked": true, "points": 2, "schema_version": 3, "solution": false, "task": false} tags=["raises-exception"]
from stgmm_lib.grading import exercise_check

with exercise_check("Exercise 2"):
    line = np.outer(np.arange(240) / fs, [30.0, 40.0, 0.0])  # 2 s at (30, 40, 0) cm/s
    line_speed = tangential_speed(line, fs)
    assert np.shape(line_speed) == (240,), (
        f"240 positions give {np.shape(line_speed)} values: take the norm over the three coordinates (axis=1)")
    assert np.allclose(line_speed, 50.0), (
        f"a straight line at (30, 40, 0) cm/s must give 50 cm/s everywhere, yours from {line_speed.min():.3g} to "
        f"{line_speed.max():.3g}: check the time step (1/fs s), the axis of the differences (0, over the samples) and "
        "that the speed is the Euclidean norm, not an average of the components")
    for _, row in examples.iterrows():
        example = example_recording(row["file"])
        filtered = lowpass(example.positions[:, 1:3], fs)
        library_speeds = reach_speeds(example)
        for j, sensor in enumerate(("M2", "M3")):
            mine = tangential_speed(filtered[:, j], fs)
            worst = int(np.argmax(np.abs(mine - library_speeds[:, j])))
            assert np.allclose(mine, library_speeds[:, j]), (
                f"{row['file']} {sensor}: differs from reach_speeds most at sample {worst} of {len(mine)} "
                f"({mine[worst]:.2f} against {library_speeds[worst, j]:.2f} cm/s); at the first and the last sample "
                "the differences are one-sided")
    print(f"tangential_speed matches reach_speeds on {len(examples)} trials and the straight line")

# %% [markdown]
# ### The library on the example trials
#
# Four trials, the first and a middle one of each group: the speeds with the detected onset, split and offset
# (wide pale lines) and, for the synthetic cohort, the true frames (thin dashed lines on top; where they coincide
# with the detected ones only the dashes show the difference).

# %%
truth_by_file = truth.set_index("file") if synthetic else None
panels = []
for _, row in examples.iterrows():
    example = example_recording(row["file"])
    speeds = reach_speeds(example)
    true_frames = None
    if truth_by_file is not None:
        true_frames = {name: int(truth_by_file.loc[row["file"], f"{name}_frame"])
                       for name in ("onset", "split", "offset")}
    panels.append(SegmentationPanel(f"{row['file']} ({row['group']}, {row['target']})", example.time - example.time[0],
                                    speeds[:, 0], speeds[:, 1], segment_reach(speeds[:, 0], speeds[:, 1]), true_frames))
fig = plot_segmentation_examples(panels)
ctx.save_figure(fig, "figure_segmentation_examples",
                caption="Speed profiles of example trials with the detected onset, split and offset "
                "(dashed: ground truth)")
plt.show()

# %% [markdown]
# Accuracy over all analysed trials of the synthetic cohort (errors in frames of 1/120 s; target: onset and offset
# within 3 frames on at least 95 % of the trials).

# %%
# NBVAL_CHECK_OUTPUT
if synthetic:
    errors = segmentation_errors(result.measures, truth)
    accuracy = segmentation_accuracy(errors, tolerance_frames=3)
    ctx.save_table(accuracy.round(2), "table_segmentation_accuracy", data_source="synthetic", caption="Share of "
                   "trials with onset, split and offset within 3 frames of the ground truth, and mean absolute errors")
    print(accuracy.round(1).to_string())

# %% [markdown]
# Onset and offset meet the target in both groups. The split is less sure for the subjects with stroke, whose M3
# speed has several shallow minima between onset and offset (the lower panels of the figure); it is found within 3
# frames on 86.8 % of their trials in quick mode and 83.3 % in full mode. Nothing downstream uses the split: the
# thesis reports it as part of the segmentation, and both the thesis's models (3.5) and the kit's (notebook 04)
# cover the whole reach from onset to offset. It is kept in `ch3_trial_measures.csv` for analyses of the two sub-movements.

# %% [markdown]
# ## 6. Movement measures
#
# Per group and target: movement time (onset to offset) and final elbow-extension angle (at offset), as computed
# by the batch step; notebook 05 analyses them statistically against Table 1.

# %%
# NBVAL_CHECK_OUTPUT
measures = ["movement_time_s", "final_EE_deg", "trunk_displacement_cm"]
overview = result.measures.groupby(["group", "target"])[measures].mean()
print(overview.round(1).to_string())

# %% [markdown]
# The stroke reaches take about three times as long as the controls' and move the trunk forward by several
# centimetres more, the direction of the group differences that thesis 3.7 reports (5.1 to 6.4 cm more trunk
# displacement for the subjects with stroke). Notebook 03 shows how the angles are computed from the sensor frames;
# notebook 05 tests these differences with mixed models against Table 1.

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
