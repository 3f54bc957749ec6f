"""Small hand-made G4 recordings for the tests of the recording loader, the signal functions and the batch step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from stgmm_lib.stroke.recordings import RECORDING_COLUMNS

FS = 120.0


def minimum_jerk(n: int, start: int, stop: int) -> np.ndarray:
    """Minimum-jerk progress 0 -> 1 between frames start and stop (constant outside), shape (n,)."""
    s = np.clip((np.arange(n) - start) / (stop - start), 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def reach_frame(
    n: int = 480, *, start: int = 120, stop: int = 240, seed: int = 0, noise_cm: float = 0.0
) -> pd.DataFrame:
    """A recording of one reach: all sensors at rest, then the arm sensors move forward and up between two frames.

    M2 (forearm) moves 40 cm forward along a minimum-jerk path; M3 (upper arm) makes two sub-movements (raise, then
    reach), so its speed has a local minimum at the middle of the reach.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    progress = minimum_jerk(n, start, stop)
    middle = (start + stop) // 2
    raise_ = minimum_jerk(n, start, middle)
    reach = minimum_jerk(n, middle, stop)
    data = {"time_s": t}
    base = {
        1: (50.0, 20.0, 60.0),
        2: (35.0, 20.0, 65.0),
        3: (10.0, 22.0, 85.0),
        4: (0.0, 20.0, 100.0),
        5: (0.0, 0.0, 95.0),
    }
    for k in range(1, 6):
        x0, y0, z0 = base[k]
        dx = {1: 45.0, 2: 40.0, 3: 0.0}.get(k, 0.0) * progress
        if k == 3:
            dx = 8.0 * raise_ + 8.0 * reach
        dz = {1: 10.0, 2: 10.0, 3: 6.0}.get(k, 0.0) * progress
        data[f"M{k}_x"] = x0 + dx + rng.normal(0, noise_cm, n)
        data[f"M{k}_y"] = y0 + rng.normal(0, noise_cm, n)
        data[f"M{k}_z"] = z0 + dz + rng.normal(0, noise_cm, n)
        data[f"M{k}_azimuth"] = 10.0 * k + 20.0 * progress
        data[f"M{k}_elevation"] = -5.0 * k + 0 * progress
        data[f"M{k}_roll"] = 170.0 + 15.0 * progress  # crosses the +-180 deg seam
        data[f"M{k}_roll"] = (data[f"M{k}_roll"] + 180.0) % 360.0 - 180.0
    frame = pd.DataFrame(data)
    assert list(frame.columns) == list(RECORDING_COLUMNS)
    return frame


def write(frame: pd.DataFrame, path: Path) -> Path:
    """Write a recording frame as .csv or .xlsx depending on the suffix of ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".xlsx":
        frame.to_excel(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return path


CORPUS_SUBJECTS = pd.DataFrame(
    {
        "subject_id": ["S01", "C01"],
        "group": ["stroke", "control"],
        "country": ["IL", "CA"],
        "initials": ["DAk", "RSb"],
        "age_years": [59, 57],
        "gender": ["F", "M"],
        "affected_side": ["R", ""],
        "fma_arm56": [26, ""],
        "mas_biceps": ["1+", ""],
        "mas_triceps": ["0", ""],
    }
)


def small_dataset(root: Path) -> dict[str, str]:
    """A two-subject dataset folder with one file of every kind the batch must handle.

    Returns the expected skip stage per file name on disk (files not listed are expected to be analysed).
    """
    root.mkdir(parents=True, exist_ok=True)
    CORPUS_SUBJECTS.to_csv(root / "subjects.csv", index=False)
    targets = ["NC", "FC", "FCL", "FIL"]
    rows = []
    for sid, country, initials in (("S01", "IL", "DAk"), ("C01", "CA", "RSb")):
        for trial in range(1, 9):
            rows.append(
                {
                    "file": f"g4_{country}{initials}S1T{trial}PRE",
                    "subject_id": sid,
                    "session": "PRE",
                    "set": 1,
                    "trial": trial,
                    "target": targets[(trial - 1) % 4],
                    "experimenter_excluded": sid == "S01" and trial == 3,
                    "reason": "did not wait after grasping the cone" if sid == "S01" and trial == 3 else "",
                }
            )
    pd.DataFrame(rows).to_csv(root / "trials.csv", index=False)
    rec = root / "recordings"
    expected = {}
    for sid, country, initials in (("S01", "IL", "DAk"), ("C01", "CA", "RSb")):
        for trial in range(1, 9):
            frame = reach_frame(360, start=100 + 5 * trial, stop=200 + 10 * trial, seed=trial, noise_cm=0.05)
            name = f"g4_{country}{initials}S1T{trial}PRE.csv"
            if sid == "C01" and trial == 8:
                continue  # missing recording
            if sid == "S01":
                if trial == 2:
                    name = "G4-ILDAK-S1T2-pre.csv"  # repairable
                    expected[name] = "analysed"
                elif trial == 3:
                    expected[name] = "excluded"
                elif trial == 4:
                    name = "g4_ILXYzS1T4PRE.csv"  # unrepairable
                    expected[name] = "name"
                elif trial == 5:
                    frame.iloc[100:160, 1:] = 0.0  # 60 of 360 samples dropped: damaged
                    expected[name] = "damaged"
                elif trial == 6:
                    write(frame, rec / name)
                    text = (rec / name).read_text()
                    (rec / name).write_text(text[: len(text) // 2])  # truncated mid-line
                    expected[name] = "load"
                    continue
                elif trial == 7:
                    frame = frame.iloc[150:].reset_index(drop=True)  # starts during the movement
                    frame["time_s"] = np.arange(len(frame)) / FS
                    expected[name] = "segmentation"
                elif trial == 8:
                    frame.iloc[20:30, 1:] = 0.0  # a few dropped samples are interpolated
                    name = name.replace(".csv", ".xlsx")
            if sid == "C01" and trial == 1:
                frame = frame.rename(columns={"time_s": "time_ms"})
                expected[name] = "load"
            write(frame, rec / name)
    return expected


# ------------------------------------------------------------------------------------------- bad-input corpus

CORPUS_TRIALS = 16
"""Trials of set 1 listed in the corpus's trials.csv for each subject."""


def _corpus_tables(root: Path) -> None:
    root.mkdir(parents=True, exist_ok=True)
    CORPUS_SUBJECTS.to_csv(root / "subjects.csv", index=False)
    targets = ["NC", "FC", "FCL", "FIL"]
    rows = []
    for sid, country, initials in (("S01", "IL", "DAk"), ("C01", "CA", "RSb")):
        for trial in range(1, CORPUS_TRIALS + 1):
            excluded = sid == "S01" and trial == 3
            rows.append({"file": f"g4_{country}{initials}S1T{trial}PRE", "subject_id": sid, "session": "PRE", "set": 1,
                         "trial": trial, "target": targets[(trial - 1) % 4], "experimenter_excluded": excluded,
                         "reason": "did not wait after grasping the cone" if excluded else ""})
    pd.DataFrame(rows).to_csv(root / "trials.csv", index=False)


def good_reach(trial: int) -> pd.DataFrame:
    """A plausible recording of one trial of the corpus (a slightly different reach per trial)."""
    return reach_frame(360, start=100 + 3 * (trial % 12), stop=200 + 5 * (trial % 12), seed=trial, noise_cm=0.05)


def bad_input_corpus(root: Path) -> dict[str, tuple[str, str]]:
    """A dataset folder with one recording of every kind of bad input, beside good ones.

    Returns ``{file name (as skipped): (stage, text the reason contains)}``; every other trial of trials.csv is
    analysed. The cases: the loader's rules (unit in the column name, truncated, empty, not UTF-8, decimal-comma
    export), the exclusions (experimenter, damaged, not segmentable), the plausibility rules (a spike beyond the
    tracker's range, a jump, a sensor stuck at zero, a sensor stuck at one value), names (stray files whose country
    or initials match no subject, a trial missing from trials.csv, set 3 and trial 41, a duplicate), and a
    trials.csv row without a recording.
    """
    _corpus_tables(root)
    rec = root / "recordings"
    expected: dict[str, tuple[str, str]] = {}
    for trial in range(1, CORPUS_TRIALS + 1):
        frame, name = good_reach(trial), f"g4_ILDAkS1T{trial}PRE.csv"
        if trial == 3:
            expected[name] = ("excluded", "did not wait")
        elif trial == 4:
            name = "G4-ILDAK-S1T4-pre.csv"  # repairable: analysed
        elif trial == 5:
            frame.iloc[100:160, 1:] = 0.0  # 60 of 360 samples dropped
            expected[name] = ("damaged", "16.7% of samples dropped")
        elif trial == 6:
            write(frame, rec / name)
            text = (rec / name).read_text()
            (rec / name).write_text(text[: len(text) // 2])  # cut mid-line
            expected[name] = ("load", "truncated")
            continue
        elif trial == 7:
            frame = frame.iloc[150:].reset_index(drop=True)
            frame["time_s"] = np.arange(len(frame)) / FS
            expected[name] = ("segmentation", "onset not recorded")
        elif trial == 8:
            frame.iloc[20:30, 1:] = 0.0  # a few dropped samples: interpolated, analysed
            name = name.replace(".csv", ".xlsx")
        elif trial == 9:
            frame.loc[200, "M2_x"] = 99999.0  # one corrupted sample
            expected[name] = ("plausibility", "out of range: sensor M2 (forearm) is 1e+05 cm from the transmitter at line 202")
        elif trial == 10:
            frame.loc[180, "M2_x"] += 40.0  # a 40-cm jump within the tracker's range
            expected[name] = ("plausibility", "jump: sensor M2 (forearm) moves")
        elif trial == 11:
            frame[[c for c in frame.columns if c.startswith("M3_")]] = 0.0  # sensor stuck at zero for the whole file
            expected[name] = ("plausibility", "constant sensor: sensor M3 (upper arm) reports the same values")
        elif trial == 12:
            frame[[c for c in frame.columns if c.startswith("M5_")]] = 12.5  # stuck at one value
            expected[name] = ("plausibility", "constant sensor: sensor M5 (sternum)")
        elif trial == 13:
            (rec).mkdir(parents=True, exist_ok=True)
            frame.to_csv(rec / name, index=False, sep=";", decimal=",")
            expected[name] = ("load", "separated by semicolons")
            continue
        elif trial == 14:
            rec.mkdir(parents=True, exist_ok=True)
            (rec / name).write_bytes(b"")
            expected[name] = ("load", "file is empty")
            continue
        elif trial == 15:
            write(frame, rec / name)
            data = (rec / name).read_bytes()
            (rec / name).write_bytes(data.replace(b"time_s", b"time_s\xe9", 1))
            expected[name] = ("load", "not UTF-8 text: byte 0xe9 at line 1")
            continue
        elif trial == 16:
            expected["g4_ILDAkS1T16PRE"] = ("missing", "no recording file")
            continue
        write(frame, rec / name)
    for trial in range(1, CORPUS_TRIALS + 1):
        frame, name = good_reach(trial + 20), f"g4_CARSbS1T{trial}PRE.csv"
        if trial == 1:
            frame = frame.rename(columns={"time_s": "time_ms"})
            expected[name] = ("load", "time_ms")
        elif trial == 8:  # the same trial twice, as .csv and .xlsx
            write(frame, rec / name.replace(".csv", ".xlsx"))
            expected[name] = ("name", "also claimed by")
            expected[name.replace(".csv", ".xlsx")] = ("name", "also claimed by")
            expected["g4_CARSbS1T8PRE"] = ("missing", "no recording file")
        write(frame, rec / name)
    strays = {
        "g4_INZZzS1T1PRE.csv": "no subject of subjects.csv was recorded in IN",
        "g4_ILZZzS1T1PRE.csv": "match no single subject of IL",
        "g4_CARSbS2T1PRE.csv": "not a file listed in trials.csv",
        "g4_CARSbS3T1PRE.csv": "set number 3 is outside 1..2",
        "g4_CARSbS1T41PRE.csv": "trial number 41 is outside 1..40",
    }
    for name, reason in strays.items():
        write(good_reach(1), rec / name)
        expected[name] = ("name", reason)
    return expected
