"""Load-or-build steps of the notebooks: the one place where the library meets the synthetic data generator.

Each step returns what a notebook needs, read from ``out_dir`` when an earlier run wrote it for the same inputs,
and otherwise built, generating synthetic data with :mod:`data_synth` when the user gave no data folder:

* :func:`write_synthetic_dataset`, :func:`synthetic_dataset`, :func:`load_or_process`, :func:`load_ch3_tables`
  (chapter 3: the cohort, the batch of notebook 02 and the tables notebooks 03-05 read, also from a trajectory
  table of any tracker);
* :func:`pipeline_pool` (notebook 09: arms of synthetic subjects, each written with its own generator parameters,
  e.g. a planted effect, and run through the real batch, for full-pipeline power replicates);
* :func:`load_or_build_skill_model` (chapter 4: the latent skill model of notebook 06, the initial policy of
  notebook 07), :func:`load_or_run_procedures` (the learning procedures of notebook 07);
* :func:`load_trials_source` (the trials table of notebook 08: the thesis's, the regenerated one, or a user's).

Every reuse is keyed by the content of the step's inputs and by the source of the code that computes it
(:mod:`stgmm_lib.cache`): an edited, added or deleted recording, another seed or a changed algorithm makes the step
run again, and what a step writes is written atomically with its manifest last, so an interrupted run is never
read. The library's other modules never import :mod:`data_synth`.
"""

from __future__ import annotations

import dataclasses
import gzip
import io
import json
import math
import os
import shutil
import tempfile
import uuid
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from data_synth.calibrate import calibrated_cells as _calibrated_cells
from data_synth.cohort import generator_fingerprint, write_cohort
from data_synth.demonstrations import write_synthetic_demonstrations
from data_synth.movements import GeneratorParameters
from data_synth.replicate import N_THESIS_SUBJECTS
from stgmm_lib.cache import (
    atomic_write,
    cached,
    cached_task,
    content_key,
    file_fingerprints,
    process_alive,
    read_outputs,
    source_digest,
    write_entry,
    write_outputs,
)
from stgmm_lib.rl import (
    ALGORITHMS,
    GOAL_ORDER,
    REGENERATED_TRIALS_FILE,
    AdaptationResult,
    ExperimentSetup,
    ProcedureOutcome,
    read_trials_table,
    run_procedures,
)
from stgmm_lib.robot.demonstrations import load_learning_set
from stgmm_lib.skill import SKILL_MODEL_FILE, SkillModel, build_skill_model, skill_model_settings
from stgmm_lib.stroke import (
    QUICK_SUBJECTS,
    SKIP_STAGES,
    BatchResult,
    batch_input_files,
    process_dataset,
    read_dataset_tables,
    read_text_table,
    segments_from_table,
)
from stgmm_lib.thesis import load_thesis_rl_trials

__all__ = ["calibrated_cells", "write_synthetic_dataset", "synthetic_dataset", "SYNTH_MANIFEST", "load_or_process", "BATCH_MANIFEST",
           "BATCH_FILES", "load_ch3_tables", "PipelinePool", "pipeline_pool", "REFERENCE_ARM",
           "load_or_build_skill_model", "load_or_run_procedures", "load_trials_source"]


# --------------------------------------------------------------------------- chapter 3: synthetic datasets

SYNTH_MANIFEST = ".stgmm_synth.json"
"""Manifest of a dataset written by :func:`write_synthetic_dataset`: its request, key and every file it wrote."""

_SYNTH_CODE = ("data_synth",)
_TMP_PREFIX = ".stgmm-synth-tmp-"


def _dataset_files(folder: Path) -> list[str]:
    """Every file under ``folder`` (relative, ``/``-separated), except the kit's manifest, lock and temporary data."""
    if not folder.is_dir():
        return []
    names = []
    for path in folder.rglob("*"):
        rel = path.relative_to(folder)
        if rel.parts[0].startswith(_TMP_PREFIX) or rel.as_posix() in (SYNTH_MANIFEST, ".stgmm.lock"):
            continue
        if path.is_file() or path.is_symlink():
            names.append(rel.as_posix())
    return sorted(names)


def _read_json(path: Path) -> dict | None:
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def _kit_files(folder: Path) -> dict[str, dict]:
    """Files of ``folder`` the kit wrote and nobody changed since: listed in its manifest with the same SHA-256.

    Only the manifest :data:`SYNTH_MANIFEST` makes a file the kit's, and only while its content is the one recorded
    there (hashed every time, whatever the size and time stamps say); a folder without a manifest holds no file of
    the kit, whatever else it holds.
    """
    manifest = _read_json(folder / SYNTH_MANIFEST)
    if manifest is None or not isinstance(manifest.get("files"), dict):
        return {}
    present = set(_dataset_files(folder))
    recorded = {n: r for n, r in manifest["files"].items() if n in present and isinstance(r, dict)}
    now = file_fingerprints(folder, recorded)
    return {n: r for n, r in now.items() if r["sha256"] is not None and r["sha256"] == recorded[n].get("sha256")}


def _write_manifest(folder: Path, record: dict) -> None:
    with atomic_write(folder / SYNTH_MANIFEST) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True))


def _replace_dataset(folder: Path, tmp: Path, record: dict) -> None:
    """Move the files generated in ``tmp`` into ``folder``, replacing only files the kit wrote there."""
    new = file_fingerprints(tmp, _dataset_files(tmp))
    manifest = folder / SYNTH_MANIFEST
    if manifest.exists() and not isinstance((_read_json(manifest) or {}).get("files"), dict):
        raise ValueError(f"{manifest}: not a manifest stgmm synth wrote (it writes it whole, as JSON listing its "
                         "files); it is kept. Move it away, or choose another folder")
    ours = _kit_files(folder)
    conflicts = [n for n in new if (folder / n).exists() and n not in ours]
    if conflicts:
        raise ValueError(
            f"{folder}: writing the dataset would replace {len(conflicts)} file(s) that stgmm synth did not write "
            f"or that were changed since, e.g. {conflicts[0]}; they are kept. Move them away, or choose another folder")
    # the pending manifest lists every file of both sets: an interrupted replacement is cleaned up by the next one
    _write_manifest(folder, {**record, "complete": False, "files": {**ours, **new}})
    for name in ours:
        (folder / name).unlink(missing_ok=True)
    for name in new:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / name, folder / name)
    for name in sorted(ours, key=lambda n: -n.count("/")):  # folders the old set leaves empty
        parent = (folder / name).parent
        while parent != folder and parent.is_dir() and not any(parent.iterdir()):
            parent.rmdir()
            parent = parent.parent
    _write_manifest(folder, {**record, "complete": True, "files": new})  # moved, not rewritten: same content


def _generate(folder: Path, record: dict, generate: Callable[[Path], object]) -> None:
    """Run ``generate(tmp)`` in a temporary folder inside ``folder``, then move its files into place."""
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob(f"{_TMP_PREFIX}*"):  # left by an interrupted run whose process has ended
        pid = stale.name[len(_TMP_PREFIX):].split("-", 1)[0]
        if stale.is_dir() and pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)
    tmp = folder / f"{_TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        generate(tmp)
        _replace_dataset(folder, tmp, record)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _synth_record(seed: int, subjects: list[str] | None, **options) -> dict:
    request = {"seed": int(seed), "subjects": sorted(subjects) if subjects is not None else None, **options}
    return {"request": request,
            "key": content_key(request, source_digest(*_SYNTH_CODE), generator_fingerprint())}


def calibrated_cells(table_id: str, data_dir: str | os.PathLike | None) -> list[tuple[str, str]]:
    """The published cells of a table that the synthetic cohort was fitted or set to, for
    :meth:`stgmm_lib.notebook.NotebookContext.save_table`'s ``calibrated``; none for a user's own data
    (``data_dir`` given)."""
    return [] if data_dir is not None else _calibrated_cells(table_id)


def write_synthetic_dataset(folder: str | os.PathLike, *, seed: int = 0, subjects: list[str] | None = None,
                            trials_per_target: int = 10, n_sets: int = 2, replicate: int = 1, force: bool = False,
                            progress: bool = True) -> Path:
    """Write the synthetic chapter-3 cohort (the ``stgmm synth`` command) into ``folder``.

    The files are generated in a temporary folder and moved into place, the manifest :data:`SYNTH_MANIFEST` last,
    so an interrupted run leaves no half-written dataset that looks complete.

    Parameters
    ----------
    folder : path-like
        A new or empty folder (see ``force``).
    seed, subjects, trials_per_target, n_sets
        As for :func:`data_synth.cohort.write_cohort` (the protocol: 10 trials per target in each of 2 sets).
    replicate : int
        A cohort N times the thesis's: Table A1.1 and new subjects drawn from its distributions
        (:mod:`data_synth.replicate`).
    force : bool
        Also write into a non-empty folder: files an earlier ``stgmm synth`` wrote there (and that were not changed
        since) are replaced; files it did not write are never deleted or overwritten (a clash is refused).
    progress : bool
        Show a progress bar.

    Returns
    -------
    pathlib.Path
        The dataset folder.

    Raises
    ------
    ValueError
        ``folder`` is a file, is not empty (without ``force``), or the dataset would replace a file the kit did not
        write.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{folder} is a file, not a folder: give a new or empty folder for the dataset")
    present = _dataset_files(folder)
    if present and not force:
        raise ValueError(
            f"{folder} is not empty ({len(present)} file(s), e.g. {present[0]}): stgmm synth writes only into a new "
            "or empty folder, so that it never overwrites a dataset; choose another folder, or pass --force to "
            "replace a dataset that stgmm synth wrote there (files it did not write are kept)")
    options = {"trials_per_target": int(trials_per_target), "n_sets": int(n_sets)}
    if replicate != 1:
        options["replicate"] = int(replicate)
    _generate(folder, _synth_record(seed, subjects, **options),
              lambda tmp: write_cohort(tmp, seed=seed, subjects=subjects, progress=progress, **options))
    return folder


def _valid_synthetic(folder: Path, key: str) -> bool:
    """Whether ``folder`` holds the complete dataset of ``key``, every file as written."""
    manifest = _read_json(folder / SYNTH_MANIFEST)
    if manifest is None or not manifest.get("complete") or manifest.get("key") != key:
        return False
    files = manifest.get("files", {})
    if not all((folder / n).is_file() for n in files):
        return False
    now = file_fingerprints(folder, files)
    return all(now[n]["sha256"] is not None and now[n]["sha256"] == files[n].get("sha256") for n in files)


def synthetic_dataset(
    out_dir: str | os.PathLike, *, seed: int = 0, subjects: list[str] | None = None, progress: bool = True
) -> Path:
    """The synthetic chapter-3 cohort under ``out_dir/data/synthetic_cohort``, generated if absent or stale.

    The folder is reused when its manifest is complete, was written for the same seed, subjects and generator code,
    and every file still has its recorded content (its SHA-256, computed every time); otherwise the
    cohort is generated again (see :func:`write_synthetic_dataset`).
    """
    folder = Path(out_dir) / "data" / "synthetic_cohort"
    record = _synth_record(seed, subjects, trials_per_target=10, n_sets=2)
    if not _valid_synthetic(folder, record["key"]):
        _generate(folder, record, lambda tmp: write_cohort(tmp, seed=seed, subjects=subjects, progress=progress))
    return folder


# --------------------------------------------------------------------------- chapter 3: the batch

BATCH_MANIFEST = "ch3_batch.json"
"""Manifest of the batch outputs in ``out_dir/data``: the key of their inputs and each file's SHA-256."""

BATCH_FILES = {
    "segments": "ch3_segments.csv.gz",
    "measures": "ch3_trial_measures.csv",
    "skipped": "ch3_skipped.csv",
    "rename_plan": "ch3_rename_plan.csv",
    "trials": "ch3_trial_status.csv",
}
"""The batch outputs, by :class:`~stgmm_lib.stroke.BatchResult` attribute."""

_BATCH_CODE = ("stgmm_lib.stroke.pipeline", "stgmm_lib.stroke.recordings", "stgmm_lib.stroke.dataset_tables",
               "stgmm_lib.stroke.signals", "stgmm_lib.stroke.kinematics", "stgmm_lib.stroke.plausibility",
               "stgmm_lib.stroke.readings")


def _batch_key(dataset: Path, fingerprints: dict) -> str:
    contents = {name: record["sha256"] or record["error"] for name, record in fingerprints.items()}
    return content_key(str(dataset.resolve()), contents, source_digest(*_BATCH_CODE))


_BATCH_TEXT_COLUMNS = ("subject", "subject_id", "group", "target", "session", "joint", "file", "stage", "reason",
                       "old", "new", "status")
"""Columns of the batch tables read back as text: an id such as ``001`` keeps its zeros."""


def _write_csv_gz(frame: pd.DataFrame, path: str | os.PathLike, **to_csv) -> None:
    """Write a table as gzip-compressed CSV whose bytes depend on the table only.

    ``DataFrame.to_csv(compression="gzip")`` stores the time of writing and the file's name (here a temporary one)
    in the gzip header, so two runs with equal tables wrote different files; this header has neither.
    """
    with open(path, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as packed, \
            io.TextIOWrapper(packed, encoding="utf-8", newline="") as text:
        frame.to_csv(text, index=False, lineterminator="\n", **to_csv)


def _write_batch(result: BatchResult, data_out: Path, key: str, info: dict) -> None:
    # every number at full precision (the shortest repr that reads back bit for bit), so the points of every reading
    # are the same whether the segments come from this run or from the stored tables
    def writer(attr: str):
        if attr == "segments":
            return lambda tmp: _write_csv_gz(result.segments, tmp)
        return lambda tmp: getattr(result, attr).to_csv(tmp, index=False)

    write_outputs(data_out, BATCH_MANIFEST, key, {name: writer(attr) for attr, name in BATCH_FILES.items()},
                  info=info)


# pandas 3 parses floats exactly by default; pandas 2 needs the round-trip parser for that
_EXACT_FLOATS = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


def _read_batch(data_out: Path) -> BatchResult:
    """The batch tables as stored, so a fresh run and a re-run return the same (stored-precision) tables."""
    tables = {key: pd.read_csv(data_out / name, keep_default_na=False, na_values=[""],
                               dtype=dict.fromkeys(_BATCH_TEXT_COLUMNS, str), **_EXACT_FLOATS)
              for key, name in BATCH_FILES.items()}
    for key in ("skipped", "rename_plan", "trials"):
        text = tables[key].select_dtypes(exclude="number").columns
        tables[key][text] = tables[key][text].fillna("")
    if len(tables["measures"]):
        tables["measures"]["split_frame"] = tables["measures"]["split_frame"].astype("Int64")
    return BatchResult(**tables)


def _require_analysed(result: BatchResult, dataset: Path, data_out: Path) -> None:
    if len(result.measures):
        return
    counts = result.skipped["stage"].value_counts()
    stages = ", ".join(f"{stage} {counts[stage]}" for stage in SKIP_STAGES if stage in counts) or "none"
    raise ValueError(f"no trial of {dataset} was analysed: {len(result.skipped)} files or trials skipped "
                     f"({stages}); the reason of each is in {data_out / BATCH_FILES['skipped']}")


def load_or_process(
    data_dir: str | os.PathLike | None,
    out_dir: str | os.PathLike,
    *,
    n_jobs: int = 1,
    seed: int = 0,
    subjects: list[str] | None = None,
    quick: bool = False,
    force: bool = False,
    progress: bool = True,
) -> BatchResult:
    """The chapter-3 batch outputs, read from ``out_dir/data/`` if they answer the same inputs, else computed.

    The outputs (:data:`BATCH_FILES`) are keyed by the content of every file the batch reads (``subjects.csv``,
    ``trials.csv``, the recordings: the SHA-256 of each, computed on every call; an unreadable file by its error,
    and the batch skips it), the dataset's location and the source of the batch code; they are written atomically
    with :data:`BATCH_MANIFEST` last, and
    reused only when the key matches and every output still has its recorded hash.

    Parameters
    ----------
    data_dir : path-like or None
        A dataset folder; None uses the synthetic cohort under ``out_dir/data/synthetic_cohort`` (generated if absent,
        see :func:`synthetic_dataset`, with ``seed`` and ``subjects``).
    out_dir : path-like
        Output root; files go to ``out_dir/data/``.
    n_jobs, progress
        As for :func:`stgmm_lib.stroke.process_dataset`.
    quick : bool
        With the synthetic cohort and ``subjects`` None: use only :data:`stgmm_lib.stroke.QUICK_SUBJECTS`.
    force : bool
        Recompute even if the outputs are valid.

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        For a broken dataset table or folder (naming the file), and when no trial was analysed (naming
        ``ch3_skipped.csv``, which is written first).
    """
    data_out = Path(out_dir) / "data"
    if data_dir is None:
        if quick and subjects is None:
            subjects = list(QUICK_SUBJECTS)
        dataset = synthetic_dataset(out_dir, seed=seed, subjects=subjects, progress=progress)
    else:
        dataset = Path(data_dir)
        if not dataset.is_dir():
            raise ValueError(f"data_dir {str(dataset)!r} is not a folder")
    fingerprints = file_fingerprints(dataset, batch_input_files(dataset))
    key = _batch_key(dataset, fingerprints)
    if force or read_outputs(data_out, BATCH_MANIFEST, key) is None:
        result = process_dataset(dataset, n_jobs=n_jobs, progress=progress)
        after = file_fingerprints(dataset, batch_input_files(dataset))
        if after != fingerprints:
            warnings.warn(f"{dataset} changed while the batch read it; its outputs will be recomputed on the next "
                          "run", RuntimeWarning, stacklevel=2)
            key = "changed-while-read"
        _write_batch(result, data_out, key, {"dataset": str(dataset.resolve()), "inputs": fingerprints})
    result = _read_batch(data_out)
    _require_analysed(result, dataset, data_out)
    return result


def _subjects_beside(path: Path) -> pd.DataFrame | None:
    beside = path.parent / "subjects.csv"
    return read_text_table(beside, "subjects", ("subject_id", "group")) if beside.is_file() else None


def load_ch3_tables(data_dir, out_dir, *, seed: int = 0, quick: bool = False, n_jobs: int = 1,
                    progress: bool = True, trajectories: str | os.PathLike | None = None):
    """Segments, per-trial measures and subjects of chapter 3.

    With ``trajectories`` None, delegates to :func:`load_or_process` with the request notebook 02 makes, so the
    tables notebook 02 wrote to ``out_dir/data/`` are reused, and are computed (generating the synthetic
    cohort into ``out_dir`` when ``data_dir`` is None) when missing or stale. A reading turns the segments into the
    points of the models (:func:`stgmm_lib.stroke.prepare_points`).

    Parameters
    ----------
    data_dir : path-like or None
        Dataset folder in the documented format, or None for the synthetic cohort.
    out_dir : path-like
        Output root of the run.
    seed, quick : int, bool
        Synthetic cohort seed and quick mode (fewer subjects), as in notebook 02.
    n_jobs, progress
        Passed to the pipeline.
    trajectories : path-like, optional
        A trajectory table of any tracker (:mod:`stgmm_lib.stroke.trajectory_table`) used instead of the G4 batch;
        its subjects come from the ``subjects.csv`` beside it (or ``data_dir/subjects.csv``), else from its
        ``group`` column.

    Returns
    -------
    segments, measures, subjects : pandas.DataFrame
        ``segments`` as :attr:`stgmm_lib.stroke.BatchResult.segments`; ``subjects`` is the dataset's
        ``subjects.csv`` (strings).
    """
    if trajectories is not None:
        path = Path(trajectories).expanduser()
        subjects = (read_dataset_tables(data_dir)[0] if data_dir is not None and (Path(data_dir) / "subjects.csv")
                    .is_file() else _subjects_beside(path))
        segments, measures = segments_from_table(path, subjects)
        if subjects is None:
            subjects = (measures.drop_duplicates("subject").rename(columns={"subject": "subject_id"})
                        [["subject_id", "group"]].assign(mas_biceps="", mas_triceps="", fma_arm56=""))
        return segments, measures, subjects
    result = load_or_process(data_dir, out_dir, n_jobs=n_jobs, seed=seed, quick=quick, progress=progress)
    dataset = Path(data_dir) if data_dir is not None else Path(out_dir) / "data" / "synthetic_cohort"
    subjects, _ = read_dataset_tables(dataset)
    segments, measures = result.segments.copy(), result.measures.copy()
    for table in (segments, measures):
        table["subject"] = table["subject"].astype(str)
    return segments, measures, subjects


# --------------------------------------------------------------------------- chapter 3: pools for power replicates

REFERENCE_ARM = "reference"
"""Arm label of the control subjects of a :func:`pipeline_pool` (the reference every KLD score is taken against)."""

_STROKE_PER_COPY, _CONTROLS_PER_COPY = 16, N_THESIS_SUBJECTS - 16  # Table A1.1: 16 with stroke, 13 controls
_POOL_SEGMENT_COLUMNS = ("subject", "group", "target", "trial", "set", "session", "joint", "time_s", "angle_deg")
_POOL_MEASURE_COLUMNS = ("subject", "group", "target", "trial", "movement_time_s")


@dataclasses.dataclass
class PipelinePool:
    """Subjects written by the synthetic generator in arms and run through the chapter-3 batch.

    Attributes
    ----------
    segments : pandas.DataFrame
        The batch's segmented movements (:attr:`stgmm_lib.stroke.BatchResult.segments` without the trunk
        displacement; all three joints, as :func:`stgmm_lib.stroke.prepare_points` needs them) and ``arm``.
    measures : pandas.DataFrame
        ``subject, group, target, trial, movement_time_s, arm``: one row per analysed trial.
    subjects : pandas.DataFrame
        ``subject, group, arm, mas_biceps, fma_arm56``: every subject written.
    n_written, n_analysed : int
        Trials written and trials the batch analysed (the rest it skipped, with the reasons of
        :data:`stgmm_lib.stroke.SKIP_STAGES`).
    """

    segments: pd.DataFrame
    measures: pd.DataFrame
    subjects: pd.DataFrame
    n_written: int
    n_analysed: int


def _pool_ids(n_per_arm: int, n_arms: int, n_reference: int) -> tuple[int, list[str], list[str]]:
    """Cohort size (as a multiple of Table A1.1), the stroke ids in table order and the reference control ids."""
    replicate = max(1, math.ceil(n_per_arm * n_arms / _STROKE_PER_COPY), math.ceil(n_reference / _CONTROLS_PER_COPY))
    stroke = [f"S{i:02d}" for i in range(1, replicate * _STROKE_PER_COPY + 1)]
    return replicate, stroke, [f"C{i:02d}" for i in range(1, n_reference + 1)]


def _frame_arrays(prefix: str, frame: pd.DataFrame) -> dict[str, np.ndarray]:
    return {f"{prefix}{c}": (frame[c].astype(str).to_numpy(str) if frame[c].dtype.kind not in "biuf"
                             else frame[c].to_numpy()) for c in frame.columns}


def _arrays_frame(prefix: str, arrays: dict) -> pd.DataFrame:
    return pd.DataFrame({k[len(prefix):]: np.asarray(v) for k, v in arrays.items() if k.startswith(prefix)})


def _write_and_process(seed: int, ids: list[str], replicate: int, parameters: GeneratorParameters | None,
                       trials_per_target: int, n_sets: int, batch_options: dict) -> dict:
    """Write one chunk of subjects into a temporary dataset, run the batch, keep its segments and measures."""
    with tempfile.TemporaryDirectory(prefix="stgmm_pool_") as tmp:
        folder = write_cohort(Path(tmp) / "cohort", seed=seed, subjects=ids, replicate=replicate,
                              parameters=parameters, trials_per_target=trials_per_target, n_sets=n_sets,
                              calibration=False, n_xlsx=0, progress=False)
        result = process_dataset(folder, n_jobs=1, progress=False, **batch_options)
        subjects, trials = read_dataset_tables(folder)
    subj = subjects.rename(columns={"subject_id": "subject"})[["subject", "group", "mas_biceps", "fma_arm56"]]
    return {**_frame_arrays("seg__", result.segments[list(_POOL_SEGMENT_COLUMNS)]),
            **_frame_arrays("meas__", result.measures[list(_POOL_MEASURE_COLUMNS)]),
            **_frame_arrays("subj__", subj.fillna("").astype(str)), "n_written": np.array(len(trials))}


def _pool_chunk(path: Path | None, *args) -> tuple[dict, str]:
    return cached_task(path, lambda: _write_and_process(*args))


def pipeline_pool(
    cache_dir: str | os.PathLike | None,
    *,
    arms: Mapping[str, GeneratorParameters | None],
    n_per_arm: int,
    n_reference: int,
    seed: int = 0,
    trials_per_target: int = 4,
    n_sets: int = 1,
    batch_options: dict | None = None,
    chunk_size: int = 6,
    n_jobs: int = 1,
    progress: bool = True,
) -> PipelinePool:
    """Arms of synthetic subjects with stroke and a reference group of controls, through the chapter-3 batch.

    One cohort of ``seed`` is drawn large enough (``replicate`` copies of Table A1.1, :mod:`data_synth.replicate`)
    for ``n_per_arm`` subjects with stroke per arm and ``n_reference`` controls. The stroke ids are shuffled (seeded
    by ``seed``: Table A1.1's own subjects are not in table order by chance) and arm ``k`` gets the ``k``-th block
    of ``n_per_arm`` of them, so no two arms share a subject, and is written with its own
    generator parameters (e.g. :func:`data_synth.effects.planted_effect`); a subject's random draws depend only on
    the seed and the subject, so the arms differ only by their parameters and their subjects. The controls are
    written with the shipped parameters. Subjects are written in chunks (G4 recordings, no calibration files and no
    ``.xlsx`` files: the batch reads neither into the segments) into temporary folders and processed by
    :func:`stgmm_lib.stroke.process_dataset`, in parallel; each chunk's segments and measures are cached in ``cache_dir``
    (``pool_<key>.npz``, keyed by the seed, the subjects, the parameters, the protocol, the batch options and the
    source of the generator and of the batch).

    Parameters
    ----------
    cache_dir : path-like or None
        Folder of the cached chunks (None: no cache).
    arms : mapping of str to GeneratorParameters or None
        Arm label -> the parameters its subjects are written with (None: the shipped parameters).
    n_per_arm : int
        Subjects with stroke per arm.
    n_reference : int
        Controls (arm :data:`REFERENCE_ARM`).
    seed : int
        Seed of the cohort.
    trials_per_target, n_sets : int
        Protocol of every subject (thesis: 10 and 2).
    batch_options : dict, optional
        Keyword arguments of :func:`stgmm_lib.stroke.process_dataset` (its defaults otherwise).
    chunk_size : int
        Subjects per parallel task.
    n_jobs : int
        joblib workers (-1: all cores; on a Dask cluster inside :func:`stgmm_lib.parallel.dask_cluster`).
    progress : bool
        Show a progress bar.

    Returns
    -------
    PipelinePool
    """
    if REFERENCE_ARM in arms:
        raise ValueError(f"{REFERENCE_ARM!r} is the controls' arm; give the arms of subjects with stroke other names")
    if n_per_arm < 1 or n_reference < 2 or not arms:
        raise ValueError("a pool needs at least one arm, one subject per arm and two reference controls")
    options = dict(batch_options or {})
    replicate, stroke_ids, control_ids = _pool_ids(n_per_arm, len(arms), n_reference)
    stroke_ids = [str(s) for s in np.random.default_rng([int(seed), 9]).permutation(stroke_ids)]
    blocks = [(REFERENCE_ARM, None, control_ids)]
    blocks += [(arm, params, stroke_ids[k * n_per_arm:(k + 1) * n_per_arm]) for k, (arm, params) in
               enumerate(arms.items())]
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    code = source_digest("data_synth", *_BATCH_CODE)
    tasks = []
    for arm, params, ids in blocks:
        table = (params or GeneratorParameters.load()).table
        for first in range(0, len(ids), chunk_size):
            chunk = ids[first:first + chunk_size]
            key = content_key(int(seed), chunk, int(replicate), table, int(trials_per_target), int(n_sets),
                              options, generator_fingerprint(), code, _POOL_SEGMENT_COLUMNS)
            args = (int(seed), chunk, replicate, params, int(trials_per_target), int(n_sets), options)
            tasks.append((arm, cache / f"pool_{key}.npz" if cache is not None else None, args))
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    results = Parallel(n_jobs=n_jobs, return_as="generator")(delayed(_pool_chunk)(path, *args)
                                                                 for _, path, args in tasks)
    segs, meas, subj, n_written = [], [], [], 0
    for (arm, path, _), (arrays, status) in tqdm(zip(tasks, results, strict=True), total=len(tasks),
                                                 desc="pipeline pool", disable=not progress, unit="chunk"):
        if status == "computed" and path is not None:
            write_entry(path, arrays)
        segs.append(_arrays_frame("seg__", arrays).assign(arm=arm))
        meas.append(_arrays_frame("meas__", arrays).assign(arm=arm))
        subj.append(_arrays_frame("subj__", arrays).assign(arm=arm))
        n_written += int(arrays["n_written"])
    measures = pd.concat(meas, ignore_index=True)
    return PipelinePool(pd.concat(segs, ignore_index=True), measures, pd.concat(subj, ignore_index=True),
                        n_written, len(measures))


# --------------------------------------------------------------------------- chapter 4


def load_or_build_skill_model(data_out: str | Path, *, seed: int = 0, quick: bool = False) -> SkillModel:
    """Load ``data_out/skill_model.npz`` (written by notebook 06), or build and save it if it is missing.

    The build is notebook 06's recipe on synthetic data: phantom demonstrations
    (:func:`data_synth.demonstrations.write_synthetic_demonstrations`), screening on the RV-2F, the six-demonstration
    learning set, then :func:`stgmm_lib.skill.build_skill_model` with :func:`stgmm_lib.skill.skill_model_settings`.

    Parameters
    ----------
    data_out : path-like
        The notebooks' data folder (``out_dir/data``).
    seed : int
        Seed of the synthetic demonstrations, the learning-set draw and the GMM initialisation (as in notebook 06).
    quick : bool
        Quick mode of notebook 06.

    Returns
    -------
    stgmm_lib.skill.SkillModel

    Raises
    ------
    ValueError
        If the file exists but is not a skill model archive (the message names the file).
    """
    data_out = Path(data_out)
    path = data_out / SKILL_MODEL_FILE
    if path.exists():
        return SkillModel.load(path)
    settings = skill_model_settings(quick)
    demo_dir = data_out / "demonstrations"
    write_synthetic_demonstrations(demo_dir, n=settings.n_demonstrations, n_learning=settings.n_learning, seed=seed)
    demos = load_learning_set(demo_dir)
    model = build_skill_model([(d.time_s, d.q_deg) for d in demos], n_points=settings.n_points,
                              k_range=settings.k_range, random_state=seed)
    model.save(path)
    return model


_RL_CODE = ("stgmm_lib.rl", "stgmm_lib.robot")


def _encode(value):
    """JSON data of a procedure outcome: arrays and tuples tagged so that :func:`_decode` restores their types."""
    if dataclasses.is_dataclass(value):
        return {f.name: _encode(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist(), "dtype": value.dtype.str}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    if isinstance(value, list):
        return [_encode(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _decode(value):
    if isinstance(value, dict) and "__array__" in value:
        return np.asarray(value["__array__"], dtype=np.dtype(value["dtype"]))
    if isinstance(value, dict) and "__tuple__" in value:
        return tuple(_decode(v) for v in value["__tuple__"])
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def _decode_outcomes(stored: dict) -> list[ProcedureOutcome]:
    try:
        return [ProcedureOutcome(**{**{k: _decode(v) for k, v in o.items() if k != "result"},
                                    "result": AdaptationResult(**{k: _decode(v) for k, v in o["result"].items()})})
                for o in stored["outcomes"]]
    except TypeError as err:  # an entry of another version of the result classes: recompute
        raise ValueError(str(err)) from None


def load_or_run_procedures(
    setup: ExperimentSetup,
    *,
    goals: Sequence[str] = GOAL_ORDER,
    algorithms: Sequence[str] = ALGORITHMS,
    n_runs: int = 10,
    seed: int = 0,
    n_jobs: int = -1,
    validate: bool = True,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> list[ProcedureOutcome]:
    """The learning procedures of notebook 07 (:func:`stgmm_lib.rl.run_procedures`), cached by their inputs.

    The entry ``cache_dir/procedures_<key>.json`` is keyed by the initial policy and joint statistics of ``setup``
    (arrays), the goals, algorithms, number of runs, seed and ``validate``, and by the source of the RL and robot
    code, so a changed skill model, setting or learner never returns old trials. ``n_jobs`` and ``progress`` do not
    change the result and are not part of the key.

    Parameters
    ----------
    setup : stgmm_lib.rl.ExperimentSetup
    goals, algorithms, n_runs, seed, n_jobs, validate, progress
        As for :func:`stgmm_lib.rl.run_procedures`.
    cache_dir : path-like, optional
        Folder of the entry (e.g. ``out_dir/cache/rl``); None runs without a cache.

    Returns
    -------
    list of stgmm_lib.rl.ProcedureOutcome
        As :func:`stgmm_lib.rl.run_procedures` returns them (learning curves included).
    """
    request = {"goals": list(goals), "algorithms": list(algorithms), "n_runs": int(n_runs), "seed": int(seed),
               "validate": bool(validate), "dt": float(setup.dt), "non_principal": list(setup.non_principal)}
    key = content_key(np.asarray(setup.trajectory, dtype=float), np.asarray(setup.moc, dtype=float), request,
                      source_digest(*_RL_CODE))
    path = None if cache_dir is None else Path(cache_dir) / f"procedures_{key}.json"

    def compute() -> list[ProcedureOutcome]:
        return run_procedures(goals=goals, algorithms=algorithms, n_runs=n_runs, seed=seed, n_jobs=n_jobs,
                              setup=setup, validate=validate, progress=progress)

    return cached(path, compute, encode=lambda outcomes: {"outcomes": [_encode(o) for o in outcomes]},
                  decode=_decode_outcomes)


def load_trials_source(trials_source: str, *, data_out: str | Path) -> tuple[pd.DataFrame, str]:
    """Load the trials table named by a notebook's ``trials_source`` parameter.

    Parameters
    ----------
    trials_source : str
        ``"thesis"`` (the published Table B4.1 shipped with the kit), ``"regenerated"``
        (``data_out / "rl_trials_regenerated.csv"``, written by notebook 07_rl_adaptation)
        or the path of a CSV file in the same long format.
    data_out : path-like
        Folder of files handed between notebooks (``ctx.data_out``).

    Returns
    -------
    trials : pandas.DataFrame
        Validated long table ``learning_goal, run, algorithm, trials``.
    data_source : str
        ``"thesis"``, ``"synthetic"`` (regenerated by the kit's simulation) or ``"user"`` (a given path).

    Raises
    ------
    FileNotFoundError
        If the regenerated table or the given file does not exist.
    """
    if trials_source == "thesis":
        return load_thesis_rl_trials(), "thesis"
    if trials_source == "regenerated":
        path = Path(data_out) / REGENERATED_TRIALS_FILE
        if not path.is_file():
            raise FileNotFoundError(
                f"{path} not found: trials_source='regenerated' reads the table written by notebook "
                "07_rl_adaptation; run that notebook first (with the same out_dir), or use trials_source='thesis'"
            )
        return read_trials_table(path), "synthetic"
    return read_trials_table(trials_source), "user"
