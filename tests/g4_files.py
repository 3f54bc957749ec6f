"""Small hand-made G4 recordings for the tests of the recording loader, the signal functions and the batch step."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stgmm_lib.stroke.recordings import RECORDING_COLUMNS

FS = 120.0


def minimum_jerk(n: int, start: int, stop: int) -> np.ndarray:
    """Minimum-jerk progress 0 -> 1 between frames start and stop (constant outside), shape (n,)."""
    s = np.clip((np.arange(n) - start) / (stop - start), 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _axis_angles(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation (deg) of a sensor whose X axis points along ``axis`` (N, 3): X = Rz(a) Ry(e) e_x."""
    unit = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    return np.degrees(np.arctan2(unit[:, 1], unit[:, 0])), np.degrees(-np.arcsin(unit[:, 2]))


def reach_frame(
    n: int = 480, *, start: int = 120, stop: int = 240, seed: int = 0, noise_cm: float = 0.0
) -> pd.DataFrame:
    """A recording of one reach of a left arm: all sensors at rest, then the arm sensors move forward and up.

    M2 (forearm) moves 40 cm forward along a minimum-jerk path; M3 (upper arm) makes two sub-movements (raise, then
    reach), so its speed has a local minimum at the middle of the reach; M4 (acromion) moves 6 cm forward (the
    shoulder protracts). The sensor axes are those of Table A4.1: M3's X axis points from M3 to M4 (along the
    humerus, proximally), M2's from M2 to M1 (along the forearm, distally), M5's X axis forward and Z down (turning
    by 2 deg), so the elbow extends from about 140 to 170 deg and the shoulder flexes from about 35 to 70 deg. The
    rolls and the other sensors' angles cross the +-180 deg seam.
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
    true = {}
    for k in range(1, 6):
        x0, y0, z0 = base[k]
        dx = {1: 45.0, 2: 40.0, 3: 0.0, 4: 6.0}.get(k, 0.0) * progress
        if k == 3:
            dx = 8.0 * raise_ + 8.0 * reach
        dz = {1: 10.0, 2: 10.0, 3: 6.0}.get(k, 0.0) * progress
        true[k] = np.column_stack([x0 + dx, np.full(n, y0), z0 + dz])
        data[f"M{k}_x"] = true[k][:, 0] + rng.normal(0, noise_cm, n)
        data[f"M{k}_y"] = true[k][:, 1] + rng.normal(0, noise_cm, n)
        data[f"M{k}_z"] = true[k][:, 2] + rng.normal(0, noise_cm, n)
        data[f"M{k}_azimuth"] = 10.0 * k + 20.0 * progress
        data[f"M{k}_elevation"] = -5.0 * k + 0 * progress
        data[f"M{k}_roll"] = 170.0 + 15.0 * progress  # crosses the +-180 deg seam
        data[f"M{k}_roll"] = (data[f"M{k}_roll"] + 180.0) % 360.0 - 180.0
    data["M3_azimuth"], data["M3_elevation"] = _axis_angles(true[4] - true[3])
    data["M2_azimuth"], data["M2_elevation"] = _axis_angles(true[1] - true[2])
    data["M5_azimuth"], data["M5_elevation"] = 2.0 * progress, np.zeros(n)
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
            seed = trial if sid == "S01" else 50 + trial  # two trials never share a recording (rule duplicate)
            frame = reach_frame(360, start=100 + 5 * trial, stop=200 + 10 * trial, seed=seed, noise_cm=0.05)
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

CORPUS_TRIALS = 40
"""Trials of set 1 listed in the corpus's trials.csv for each subject (the protocol's 40)."""

CORPUS_SUBJECT_FILES = {"S01": ("IL", "DAk"), "C01": ("CA", "RSb")}

# experimenter_excluded as a lab writes it: every spelling of the vocabulary, with the expected reading
EXCLUSION_MARKS = {("S01", 2): ("no", False), ("S01", 3): ("true", True), ("C01", 15): ("yes", True),
                   ("C01", 16): ("Y", True), ("C01", 17): ("1", True), ("C01", 18): ("TRUE", True),
                   ("C01", 19): ("0", False), ("C01", 20): ("FALSE", False), ("C01", 21): ("", False),
                   ("C01", 22): ("n", False)}


@dataclass(frozen=True)
class Case:
    """One case of the bad-input corpus: what is wrong and what the batch must do with it.

    ``stage`` is the skip stage (``reason`` a text the skip reason contains), or ``analysed`` for an input the kit
    reads correctly (``reason`` says how); an analysed case's measures must equal those of its clean twin.
    """

    kind: str
    stage: str
    reason: str = ""


def _stem(sid: str, trial: int) -> str:
    country, initials = CORPUS_SUBJECT_FILES[sid]
    return f"g4_{country}{initials}S1T{trial}PRE"


def _corpus_tables(root: Path) -> None:
    root.mkdir(parents=True, exist_ok=True)
    CORPUS_SUBJECTS.to_csv(root / "subjects.csv", index=False)
    targets = ["NC", "FC", "FCL", "FIL"]
    rows = []
    for sid in CORPUS_SUBJECT_FILES:
        for trial in range(1, CORPUS_TRIALS + 1):
            mark, excluded = EXCLUSION_MARKS.get((sid, trial), ("False", False))
            reason = ("did not wait after grasping the cone" if (sid, trial) == ("S01", 3)
                      else "hand hit the table" if excluded else "")
            rows.append({"file": _stem(sid, trial), "subject_id": sid, "session": "PRE", "set": 1, "trial": trial,
                         "target": targets[(trial - 1) % 4], "experimenter_excluded": mark, "reason": reason})
    pd.DataFrame(rows).to_csv(root / "trials.csv", index=False)


def good_reach(trial: int) -> pd.DataFrame:
    """A plausible recording of one trial of the corpus (a slightly different reach per trial)."""
    return reach_frame(360, start=100 + 3 * (trial % 12), stop=200 + 5 * (trial % 12), seed=trial, noise_cm=0.05)


def _sensor(frame: pd.DataFrame, k: int) -> list[str]:
    return [c for c in frame.columns if c.startswith(f"M{k}_")]


def _positions(frame: pd.DataFrame) -> list[str]:
    return [c for c in frame.columns if c[-2:] in ("_x", "_y", "_z")]


def _orientations(frame: pd.DataFrame) -> list[str]:
    return [c for c in frame.columns if c.endswith(("_azimuth", "_elevation", "_roll"))]


def _swap(frame: pd.DataFrame, a: int, b: int) -> pd.DataFrame:
    out = frame.copy()
    out[_sensor(frame, a)], out[_sensor(frame, b)] = frame[_sensor(frame, b)].to_numpy(), frame[_sensor(frame, a)].to_numpy()
    return out


def _dropped(frame: pd.DataFrame, rows: slice) -> pd.DataFrame:
    out = frame.copy()
    out.iloc[rows, 1:] = 0.0
    return out


def _text_lines(frame: pd.DataFrame) -> list[str]:
    return frame.to_csv(index=False).splitlines()


def _s01_case(trial: int, frame: pd.DataFrame, rec: Path) -> tuple[str, Case | None, pd.DataFrame]:
    """Subject S01's trial, written to ``rec``: (file name, case or None for a clean trial, clean twin)."""
    name = f"{_stem('S01', trial)}.csv"
    twin = frame
    t = frame["time_s"]
    if trial == 3:
        case = Case("experimenter exclusion marked 'true'", "excluded", "did not wait")
    elif trial == 2:
        case = Case("experimenter_excluded 'no'", "analysed", "not excluded")
    elif trial == 4:
        name, case = "G4-ILDAK-S1T4-pre.csv", Case("separators and case typed wrong", "analysed", "repaired name")
    elif trial == 5:
        frame = _dropped(frame, slice(100, 160))
        case = Case("60 of 360 samples dropped", "damaged", "16.7% of samples dropped")
    elif trial == 6:
        text = frame.to_csv(index=False)
        (rec / name).write_text(text[: len(text) // 2])
        return name, Case("file cut mid-line", "load", "truncated"), twin
    elif trial == 7:
        frame = frame.iloc[150:].reset_index(drop=True).assign(time_s=lambda f: np.arange(len(f)) / FS)
        case = Case("recording starts during the movement", "segmentation", "onset not recorded")
    elif trial == 8:
        frame = twin = _dropped(frame, slice(20, 30))
        name = name.replace(".csv", ".xlsx")
        case = Case("10 dropped samples, an .xlsx file", "analysed", "interpolated")
    elif trial == 9:
        frame = frame.assign(M2_x=frame["M2_x"].where(frame.index != 200, 99999.0))
        case = Case("one sample of 99999 cm", "plausibility",
                    "out of range: sensor M2 (forearm) is 1e+05 cm from the transmitter at line 202")
    elif trial == 10:
        frame = frame.assign(M2_x=frame["M2_x"] + np.where(frame.index == 180, 40.0, 0.0))
        case = Case("a 40-cm jump in one sample", "plausibility", "jump: sensor M2 (forearm) moves")
    elif trial == 11:
        frame = frame.assign(**{c: 0.0 for c in _sensor(frame, 3)})
        case = Case("sensor stuck at zero for the whole file", "plausibility",
                    "constant sensor: sensor M3 (upper arm) reports the same values")
    elif trial == 12:
        frame = frame.assign(**{c: 12.5 for c in _sensor(frame, 5)})
        case = Case("sensor stuck at one value", "plausibility", "constant sensor: sensor M5 (sternum)")
    elif trial == 13:
        frame.to_csv(rec / name, index=False, sep=";", decimal=",")
        return name, Case("semicolon / decimal-comma export", "load", "separated by semicolons"), twin
    elif trial == 14:
        (rec / name).write_bytes(b"")
        return name, Case("empty file", "load", "file is empty"), twin
    elif trial == 15:
        (rec / name).write_bytes(frame.to_csv(index=False).encode().replace(b"time_s", b"time_s\xe9", 1))
        return name, Case("a byte that is not UTF-8", "load", "not UTF-8 text: byte 0xe9 at line 1"), twin
    elif trial == 16:
        return _stem("S01", 16), Case("trials.csv row without a recording", "missing", "no recording file"), twin
    elif trial == 17:
        frozen = frame.copy()
        frozen.loc[108:, _sensor(frame, 3)] = frame.loc[108, _sensor(frame, 3)].to_numpy()
        frame, case = frozen, Case("sensor stuck from 30 % of the file to the end", "plausibility",
                                   "stuck sensor: sensor M3 (upper arm) reports the same values")
    elif trial == 18:
        frozen = frame.copy()
        frozen.loc[150:269, _sensor(frame, 4)] = frame.loc[150, _sensor(frame, 4)].to_numpy()
        frame, case = frozen, Case("sensor stuck for 1 s in the middle", "plausibility",
                                   "stuck sensor: sensor M4 (acromion) reports the same values")
    elif trial == 19:
        frame = frame.assign(**{c: np.radians(frame[c]) for c in _orientations(frame)})
        case = Case("orientations in radians", "plausibility", "orientation units: every azimuth, elevation and "
                    "roll of the five sensors lies within +-3.142")
    elif trial == 20:
        frame = _swap(frame, 2, 3)
        case = Case("sensors M2 and M3 swapped", "plausibility", "sensor distance: sensors M1 (index MCP) and M2 "
                    "(forearm) are")
    elif trial == 21:
        frame = frame.assign(**{c: 10.0 * frame[c] for c in _positions(frame)})
        case = Case("positions in mm", "plausibility", "from the transmitter at line 2 (more than 300 cm: beyond "
                    "the range the G4 tracks; a corrupted sample, or positions in mm?)")
    elif trial == 22:
        frame = frame.assign(**{c: frame[c] / 100.0 for c in _positions(frame)})
        case = Case("positions in m", "plausibility", "sensor distance: sensors M1 (index MCP) and M2 (forearm) "
                    "are 0.1")
    elif trial == 23:
        frame = frame.assign(M2_elevation=frame["M2_elevation"].where(frame.index != 220, 95.0))
        case = Case("an elevation beyond 90 deg", "plausibility", "out of range: sensor M2 (forearm) elevation 95 "
                    "deg at line 222")
    elif trial == 24:
        frame = frame.assign(**{c: frame[c].where(frame.index != 240, 0.0) for c in _sensor(frame, 5)[:3]})
        case = Case("one sensor's position zero in one sample", "plausibility", "sensor M5 (sternum) is 0 cm from "
                    "the transmitter at line 242 (less than 0.5 cm: inside the transmitter")
    elif trial == 25:
        frame = frame.assign(M2_azimuth=frame["M2_azimuth"] + np.where(frame.index == 150, 60.0, 0.0))
        case = Case("a 60-deg turn in one sample", "plausibility", "jump: sensor M2 (forearm) turns 60.08 deg between "
                    "lines 152 and 153")
    elif trial == 26:
        frame = frame.drop(index=range(180, 185)).reset_index(drop=True)
        twin = _dropped(twin, slice(180, 185))
        case = Case("5 samples missing from the time stamps (inside the 2 % rate tolerance)", "analysed",
                    "inserted as dropped samples and interpolated")
    elif trial == 27:
        frame = frame.drop(index=range(150, 220)).reset_index(drop=True)
        case = Case("70 samples missing from the time stamps", "damaged",
                    "19.4% of samples dropped, 70 of them skipped by the time stamps")
    elif trial == 28:
        frame = frame.assign(time_s=t + np.where(frame.index >= 200, 0.013, 0.0))
        case = Case("a step of 2.6 sampling periods", "load", "irregular time stamps: 21.33 ms between lines 201 "
                    "and 202")
    elif trial == 29:
        frame = frame.assign(time_s=t.where(frame.index != 200, t[199]))
        case = Case("a repeated time stamp", "load", "time_s does not increase at line 202")
    elif trial == 30:
        frame = frame.assign(time_s=t.where(frame.index != 200, t[150]))
        case = Case("time going back", "load", "time_s does not increase at line 202")
    elif trial == 31:
        frame = frame.assign(time_s=np.arange(len(frame)) / 100.0)
        case = Case("sampled at 100 Hz", "load", "sampling rate 100 Hz (median step 10 ms between samples), "
                    "expected 120 Hz")
    elif trial == 32:
        frame = frame.assign(time_s=t / 60.0)
        case = Case("time in minutes", "load", "sampling rate 7200 Hz")
    elif trial == 33:
        frame = good_reach(34)
        case = Case("the recording of trial 34 filed again as trial 33", "plausibility",
                    "duplicate: the same sensor values as g4_ILDAkS1T34PRE.csv")
    elif trial == 34:
        case = Case("trial 34, also filed as trial 33", "plausibility",
                    "duplicate: the same sensor values as g4_ILDAkS1T33PRE.csv")
    elif trial == 35:
        name = name.replace(".csv", ".xlsx")
        frame = good_reach(36)
        case = Case("the recording of trial 36 saved as .xlsx under trial 35", "plausibility",
                    "duplicate: the same sensor values as g4_ILDAkS1T36PRE.csv")
    elif trial == 36:
        case = Case("trial 36, also saved as trial 35", "plausibility",
                    "duplicate: the same sensor values as g4_ILDAkS1T35PRE.xlsx")
    elif trial == 37:
        (rec / name).write_text("\n".join(line + ("," if i else "") for i, line in enumerate(_text_lines(frame))) + "\n")
        return name, Case("a trailing comma on every data line", "analysed", "read correctly"), twin
    elif trial == 38:
        (rec / name).write_bytes(b"\xef\xbb\xbf" + "\r\n".join(_text_lines(frame)).encode() + b"\r\n")
        return name, Case("Windows line ends and a byte-order mark", "analysed", "read correctly"), twin
    elif trial == 39:
        frame = frame.assign(frame_no=np.arange(len(frame)))[["frame_no", *reversed(frame.columns)]]
        case = Case("an extra column and the columns in another order", "analysed", "read by name")
    elif trial == 40:
        frame = frame.assign(time_s=t + 64.0)
        case = Case("the time stamps start at 64 s", "analysed", "any time origin")
    else:
        return name, None, twin
    write(frame, rec / name)
    return name, case, twin


def _c01_case(trial: int, frame: pd.DataFrame, rec: Path) -> tuple[str, Case | None, pd.DataFrame]:
    """Subject C01's trial, as :func:`_s01_case`."""
    name = f"{_stem('C01', trial)}.csv"
    twin, lines = frame, _text_lines(frame)
    mark = EXCLUSION_MARKS.get(("C01", trial))
    if mark is not None:
        write(frame, rec / name)
        if mark[1]:
            return name, Case(f"experimenter_excluded {mark[0]!r}", "excluded", "hand hit the table"), twin
        return name, Case(f"experimenter_excluded {mark[0]!r}", "analysed", "not excluded"), twin
    if trial == 1:
        frame = frame.rename(columns={"time_s": "time_ms"})
        case = Case("time column in other units", "load", "column 'time_ms' has the wrong unit or name")
    elif trial == 2:
        (rec / name).write_text(lines[0] + "\n")
        return name, Case("header only", "load", "header only, no samples"), twin
    elif trial == 3:
        (rec / name).write_text("\n".join(lines[:2]) + "\n")
        return name, Case("one sample", "load", "only 1 sample"), twin
    elif trial == 4:
        frame = frame.drop(columns="M5_roll")
        case = Case("a column missing", "load", "missing column(s) M5_roll")
    elif trial == 5:
        frame = frame.astype({"M2_x": object}).assign(M2_x=lambda f: f["M2_x"].where(f.index != 99, "n/a"))
        case = Case("a cell 'n/a'", "load", "missing value in column 'M2_x' at line 101")
    elif trial == 6:
        frame = frame.assign(M3_z=frame["M3_z"].where(frame.index != 49, np.inf))
        case = Case("an infinite value", "load", "non-numeric value 'inf' in column 'M3_z' at line 51")
    elif trial == 7:
        frame = frame.assign(**{c: 0.0 for c in frame.columns[1:]})
        case = Case("every sample zero", "load", "all 360 samples are zero")
    elif trial == 8:
        write(frame, rec / name.replace(".csv", ".xlsx"))
        write(frame, rec / name)
        return name, Case("the same trial as .csv and as .xlsx", "name", "also claimed by"), twin
    elif trial == 9:
        name = name.replace(".csv", ".xlsx")
        (rec / name).write_bytes(b"PK\x03\x04 not really a workbook")
        return name, Case("a broken .xlsx", "load", "cannot be read"), twin
    elif trial == 10:
        (rec / name).write_text("\n".join(line + (",0" if i else "") for i, line in enumerate(lines)) + "\n")
        return name, Case("every data line has one value more than the header", "load",
                          "every data line has 32 values but the header names 31 columns"), twin
    elif trial == 11:
        frame = frame.rename(columns={"M1_x": "M1_x_mm"})
        case = Case("a position column in mm", "load", "column 'M1_x_mm' has the wrong unit or name: expected "
                    "'M1_x' in cm")
    elif trial == 12:
        frame = frame.iloc[:190]
        case = Case("the recording stops during the movement", "segmentation", "movement end not recorded")
    elif trial == 13:
        still = frame.copy()
        rng = np.random.default_rng(13)
        still[frame.columns[1:]] = frame.iloc[0, 1:].to_numpy(float) + rng.normal(0, 0.05, (len(frame), 30))
        frame, case = still, Case("the subject does not move (tracker noise only)", "segmentation",
                                  "movement onset not recorded")
    elif trial == 31:
        frame = frame.astype({"M4_y": object}).assign(M4_y=lambda f: f["M4_y"].where(f.index != 9, "-"))
        case = Case("a cell '-'", "load", "non-numeric value '-' in column 'M4_y' at line 11")
    elif trial == 14:
        frame = frame.assign(M1_x=frame["M1_x"] + np.where(frame.index == 170, 15.0, 0.0))
        case = Case("a 15-cm jump in one sample", "plausibility", "jump: sensor M1 (index MCP) moves")
    elif trial == 23:
        name = f"{_stem('C01', trial)}.CSV"
        case = Case("upper-case extension", "analysed", "read")
    elif trial == 24:
        name = "g4_CARSvS1T24PRE.csv"
        case = Case("initials typed with one wrong letter", "analysed", "repaired name")
    elif trial == 25:
        name = "g4_CARSbS1T25PRF.csv"
        case = Case("session typed with one wrong letter", "analysed", "repaired name")
    elif trial == 26:
        name = "g4_CARSbS1T26PRE .csv"
        case = Case("a space in the file name", "analysed", "repaired name")
    elif trial == 27:
        twin = _dropped(frame, slice(0, 10))
        frame = twin.assign(time_s=twin["time_s"].where(twin.index >= 10, 0.0))
        case = Case("the first 10 samples dropped and written with time 0", "analysed", "time restored")
    elif trial == 28:
        frame = frame.assign(time_s=frame["time_s"].round(4))
        case = Case("time stamps rounded to 4 decimals", "analysed", "within the rate tolerance")
    elif trial == 29:
        (rec / name.replace(".csv", ".txt")).write_text(frame.to_csv(index=False))
        return _stem("C01", trial), Case("the recording saved as .txt", "missing", "no recording file"), twin
    elif trial == 30:
        frame = _dropped(frame, slice(100, 145))
        case = Case("45 of 360 samples dropped", "damaged", "12.5% of samples dropped")
    else:
        return name, None, twin
    write(frame, rec / name)
    return name, case, twin


STRAY_FILES = {
    "g4_INZZzS1T1PRE.csv": ("a country without subjects", "no subject of subjects.csv was recorded in IN"),
    "g4_ILZZzS1T1PRE.csv": ("initials of no subject", "match no single subject of IL"),
    "g4_CARSbS2T1PRE.csv": ("a trial missing from trials.csv", "not a file listed in trials.csv"),
    "g4_CARSbS3T1PRE.csv": ("set 3", "set number 3 is outside 1..2"),
    "g4_CARSbS1T41PRE.csv": ("trial 41", "trial number 41 is outside 1..40"),
    "g4_CARSbS1T0PRE.csv": ("trial 0", "set 1 or trial 0 outside"),
    "g4_CARSbS1T01PRE.csv": ("a zero-padded trial number whose trial has its file", "also claimed by"),
}


def bad_input_corpus(root: Path) -> tuple[dict[str, Case], dict[str, pd.DataFrame]]:
    """A dataset folder with one recording of every kind of bad input, beside good ones.

    Subjects S01 (stroke, IL) and C01 (control, CA) have 40 trials each in trials.csv; most of their recordings
    hold one problem each (the loader's rules, the exclusions and their spellings, the plausibility rules, time
    stamps, duplicates, names, exports the kit reads correctly), and stray files carry names the batch cannot use.

    Returns
    -------
    cases : dict
        ``{file name as skipped, or trial stem: Case}``; every other trial of trials.csv is clean and analysed.
    twins : dict
        ``{trial stem: frame}``: for every trial of trials.csv the clean recording it stands for; a trial that is
        analysed (clean, or an ``analysed`` case) must have its twin's measures (:func:`clean_twin` writes them).
    """
    _corpus_tables(root)
    rec = root / "recordings"
    rec.mkdir(parents=True, exist_ok=True)
    cases: dict[str, Case] = {}
    twins: dict[str, pd.DataFrame] = {}
    for sid, make, offset in (("S01", _s01_case, 0), ("C01", _c01_case, 100)):  # no two trials share a recording
        for trial in range(1, CORPUS_TRIALS + 1):
            frame = good_reach(trial + offset)
            name, case, twin = make(trial, frame, rec)
            if case is None:
                write(frame, rec / name)
            else:
                cases[name if case.stage != "analysed" else _stem(sid, trial)] = case
            twins[_stem(sid, trial)] = twin
    cases[f"{_stem('C01', 8)}.xlsx"] = Case("the same trial as .csv and as .xlsx", "name", "also claimed by")
    cases[_stem("C01", 8)] = Case("a trial whose two files both claim it", "missing", "no recording file")
    for name, (kind, reason) in STRAY_FILES.items():
        write(good_reach(1), rec / name)
        cases[name] = Case(f"stray file: {kind}", "name", reason)
    return cases, twins


def clean_twin(root: Path, twins: dict[str, pd.DataFrame]) -> None:
    """The corpus's tables with the clean twin of every trial, each a well-formed .csv under its name."""
    _corpus_tables(root)
    for stem, frame in twins.items():
        write(frame, root / "recordings" / f"{stem}.csv")
