"""Load-or-build steps of the notebooks: the one place where the library meets the synthetic data generator.

Each step returns what a notebook needs, read from ``out_dir`` when an earlier notebook of the same run wrote it
for the same request, and otherwise built, generating synthetic data with :mod:`data_synth` when the user gave
no data folder:

* :func:`write_synthetic_dataset`, :func:`synthetic_dataset`, :func:`load_or_process`, :func:`load_ch3_tables`
  (chapter 3: the cohort, the batch of notebook 02 and the tables notebooks 03-05 read);
* :func:`load_or_build_skill_model` (chapter 4: the latent skill model of notebook 06, the initial policy of
  notebook 07);
* :func:`load_trials_source` (the trials table of notebook 08: the thesis's, the regenerated one, or a user's).

The library's other modules never import :mod:`data_synth`; cached intermediate results use
:mod:`stgmm_lib.cache`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from data_synth.cohort import write_cohort
from data_synth.demonstrations import write_synthetic_demonstrations
from stgmm_lib.rl import REGENERATED_TRIALS_FILE, read_trials_table
from stgmm_lib.robot.demonstrations import load_learning_set
from stgmm_lib.skill import SKILL_MODEL_FILE, SkillModel, build_skill_model, skill_model_settings
from stgmm_lib.stroke import QUICK_SUBJECTS, BatchResult, process_dataset, read_dataset_tables
from stgmm_lib.thesis import load_thesis_rl_trials

__all__ = ["write_synthetic_dataset", "synthetic_dataset", "load_or_process", "load_ch3_tables", "load_or_build_skill_model",
           "load_trials_source"]


# --------------------------------------------------------------------------- chapter 3


def write_synthetic_dataset(folder: str | os.PathLike, *, seed: int = 0, subjects: list[str] | None = None,
                            progress: bool = True) -> Path:
    """Write the synthetic chapter-3 cohort (the ``stgmm synth`` command) into ``folder``.

    See :func:`data_synth.cohort.write_cohort`; returns the dataset folder.
    """
    return write_cohort(Path(folder), seed=seed, subjects=subjects, progress=progress)


def synthetic_dataset(
    out_dir: str | os.PathLike, *, seed: int = 0, subjects: list[str] | None = None, progress: bool = True
) -> Path:
    """The synthetic chapter-3 cohort under ``out_dir/data/synthetic_cohort``, generated if absent.

    An existing folder is reused when its ``trials.csv`` exists and it holds the requested subjects (all 29 when
    ``subjects`` is None); otherwise the cohort is (re)generated with :func:`data_synth.cohort.write_cohort`.
    """
    folder = Path(out_dir) / "data" / "synthetic_cohort"
    meta_file = folder / "cohort_request.json"
    request = {"seed": seed, "subjects": sorted(subjects) if subjects is not None else None}
    if (folder / "trials.csv").is_file() and meta_file.is_file() and json.loads(meta_file.read_text()) == request:
        return folder
    write_cohort(folder, seed=seed, subjects=subjects, progress=progress)
    meta_file.write_text(json.dumps(request))
    return folder


_OUTPUT_FILES = {
    "trajectories": "ch3_trajectories.csv.gz",
    "measures": "ch3_trial_measures.csv",
    "skipped": "ch3_skipped.csv",
    "rename_plan": "ch3_rename_plan.csv",
    "trials": "ch3_trial_status.csv",
}


def load_or_process(
    data_dir: str | os.PathLike | None,
    out_dir: str | os.PathLike,
    *,
    n_points: int = 100,
    n_jobs: int = 1,
    seed: int = 0,
    subjects: list[str] | None = None,
    quick: bool = False,
    force: bool = False,
    progress: bool = True,
) -> BatchResult:
    """The chapter-3 batch outputs, read from ``out_dir/data/`` if written before, else computed and written.

    Parameters
    ----------
    data_dir : path-like or None
        A dataset folder; None uses the synthetic cohort under ``out_dir/data/synthetic_cohort`` (generated if absent,
        see :func:`synthetic_dataset`, with ``seed`` and ``subjects``).
    out_dir : path-like
        Output root; files go to ``out_dir/data/``: ``ch3_trajectories.csv.gz``, ``ch3_trial_measures.csv``,
        ``ch3_skipped.csv``, ``ch3_rename_plan.csv``, ``ch3_trial_status.csv`` and ``ch3_batch.json`` (the request the
        files answer; they are reused only for the same request).
    n_points, n_jobs, progress
        As for :func:`stgmm_lib.stroke.process_dataset`.
    quick : bool
        With the synthetic cohort and ``subjects`` None: use only :data:`stgmm_lib.stroke.QUICK_SUBJECTS`.
    force : bool
        Recompute even if the files exist.

    Returns
    -------
    BatchResult
    """
    data_out = Path(out_dir) / "data"
    data_out.mkdir(parents=True, exist_ok=True)
    if data_dir is None:
        if quick and subjects is None:
            subjects = list(QUICK_SUBJECTS)
        dataset = synthetic_dataset(out_dir, seed=seed, subjects=subjects, progress=progress)
        request = {"data_dir": "synthetic", "seed": seed, "subjects": sorted(subjects) if subjects else None}
    else:
        dataset = Path(data_dir)
        request = {"data_dir": str(dataset.resolve())}
    request["n_points"] = n_points
    meta_file = data_out / "ch3_batch.json"
    paths = {key: data_out / name for key, name in _OUTPUT_FILES.items()}
    if force or not (meta_file.is_file() and all(p.is_file() for p in paths.values())
                     and json.loads(meta_file.read_text()) == request):
        result = process_dataset(dataset, n_points=n_points, n_jobs=n_jobs, progress=progress)
        for key, path in paths.items():
            getattr(result, key).to_csv(path, index=False, float_format="%.6g" if key == "trajectories" else None)
        meta_file.write_text(json.dumps(request))
    # read back what was written, so a fresh run and a re-run return the same (stored-precision) tables
    tables = {key: pd.read_csv(path, keep_default_na=False, na_values=[""]) for key, path in paths.items()}
    for key in ("skipped", "rename_plan", "trials"):
        text = tables[key].select_dtypes(exclude="number").columns
        tables[key][text] = tables[key][text].fillna("")
    if len(tables["measures"]):
        tables["measures"]["split_frame"] = tables["measures"]["split_frame"].astype("Int64")
    return BatchResult(**tables)


def load_ch3_tables(data_dir, out_dir, *, seed: int = 0, quick: bool = False, n_jobs: int = 1,
                    progress: bool = True):
    """Trajectories, per-trial measures and subjects of chapter 3.

    Delegates to :func:`load_or_process` with the request notebook 02 makes, so the
    tables notebook 02 wrote to ``out_dir/data/`` are reused, and are computed (generating the synthetic
    cohort into ``out_dir`` when ``data_dir`` is None) when missing.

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

    Returns
    -------
    trajectories, measures, subjects : pandas.DataFrame
        ``subjects`` is the dataset's ``subjects.csv`` (strings).
    """
    result = load_or_process(data_dir, out_dir, n_jobs=n_jobs, seed=seed, quick=quick, progress=progress)
    dataset = Path(data_dir) if data_dir is not None else Path(out_dir) / "data" / "synthetic_cohort"
    subjects, _ = read_dataset_tables(dataset)
    trajectories, measures = result.trajectories.copy(), result.measures.copy()
    for table in (trajectories, measures):
        table["subject"] = table["subject"].astype(str)
    return trajectories, measures, subjects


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
