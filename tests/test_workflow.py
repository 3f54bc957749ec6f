"""Load-or-build steps: the synthetic cohort and the learning procedures are reused only for the same inputs."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest

from stgmm_lib import workflow
from stgmm_lib.rl import AdaptationResult, ExperimentSetup, ProcedureOutcome
from stgmm_lib.workflow import SYNTH_MANIFEST, load_or_run_procedures, synthetic_dataset, write_synthetic_dataset


def small_cohort(folder, seed=0):
    return write_synthetic_dataset(folder, seed=seed, subjects=["C01"], trials_per_target=1, n_sets=1, force=True,
                                   progress=False)


def test_a_dataset_is_moved_into_place_with_its_manifest_last(tmp_path):
    folder = small_cohort(tmp_path / "cohort")
    manifest = json.loads((folder / SYNTH_MANIFEST).read_text())
    assert manifest["complete"] and manifest["request"]["subjects"] == ["C01"]
    assert set(manifest["files"]) == {p.relative_to(folder).as_posix() for p in folder.rglob("*")
                                      if p.is_file() and p.name != SYNTH_MANIFEST}
    assert not list(folder.glob(".stgmm-synth-tmp-*"))


def test_an_interrupted_generation_leaves_the_folder_as_it_was(tmp_path, monkeypatch):
    folder = small_cohort(tmp_path / "cohort")
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}

    def dies_half_way(out, **kwargs):
        (out / "recordings").mkdir(parents=True)
        (out / "recordings" / "g4_ILKOvS1T1PRE.csv").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(workflow, "write_cohort", dies_half_way)
    with pytest.raises(KeyboardInterrupt):
        small_cohort(folder, seed=3)
    assert {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before


def test_an_interrupted_replacement_is_finished_by_the_next_run(tmp_path, monkeypatch):
    out = tmp_path / "out"
    folder = synthetic_dataset(out, seed=0, subjects=["C01"], progress=False)
    calls = []
    real_replace = os.replace

    def replace_then_fail(src, dst):
        calls.append(dst)
        if len(calls) == 5:
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(workflow.os, "replace", replace_then_fail)
    with pytest.raises(KeyboardInterrupt):
        synthetic_dataset(out, seed=1, subjects=["C01"], progress=False)
    monkeypatch.setattr(workflow.os, "replace", real_replace)
    assert not json.loads((folder / SYNTH_MANIFEST).read_text())["complete"]
    again = synthetic_dataset(out, seed=1, subjects=["C01"], progress=False)
    manifest = json.loads((again / SYNTH_MANIFEST).read_text())
    assert manifest["complete"] and manifest["request"]["seed"] == 1
    assert set(manifest["files"]) == {p.relative_to(again).as_posix() for p in again.rglob("*")
                                      if p.is_file() and p.name != SYNTH_MANIFEST}


def test_the_synthetic_cohort_is_regenerated_when_a_file_is_missing_and_kept_otherwise(tmp_path):
    out = tmp_path / "out"
    folder = synthetic_dataset(out, seed=0, subjects=["C01"], progress=False)
    one = sorted((folder / "recordings").iterdir())[0]
    stamp = one.stat().st_mtime_ns
    synthetic_dataset(out, seed=0, subjects=["C01"], progress=False)
    assert one.stat().st_mtime_ns == stamp  # reused
    other = sorted((folder / "recordings").iterdir())[1]
    other.unlink()
    synthetic_dataset(out, seed=0, subjects=["C01"], progress=False)
    assert other.is_file()  # regenerated
    one.write_text("edited by hand")
    with pytest.raises(ValueError, match=r"would replace 1 file\(s\) that stgmm synth did not write or that were "
                                         r"changed since, e.g. recordings/"):
        synthetic_dataset(out, seed=0, subjects=["C01"], progress=False)
    assert one.read_text() == "edited by hand"


# --------------------------------------------------------------------------- the learning procedures of notebook 07
def _outcome(goal: str, algorithm: str, run: int) -> ProcedureOutcome:
    values = {"goal": goal, "algorithm": algorithm, "trials": 3 + run, "converged": True, "final_error_mm": 1.5,
              "active_joints": (0, 4), "offset_rad": np.linspace(0, 0.1, 6), "events": [(2, "J2 added")]}
    for field in dataclasses.fields(AdaptationResult):
        values.setdefault(field.name, np.arange(3 + run, dtype=float) / 7)  # the per-trial curves
    return ProcedureOutcome(AdaptationResult(**values), run, 0.25, True)


@pytest.fixture
def counted(monkeypatch):
    calls = []

    def fake(*, goals, algorithms, n_runs, seed, n_jobs, setup, validate, progress):
        calls.append(seed)
        return [_outcome(g, a, r) for g in goals for a in algorithms for r in range(1, n_runs + 1)]

    monkeypatch.setattr(workflow, "run_procedures", fake)
    return calls


def test_the_procedures_are_cached_by_their_inputs(tmp_path, counted):
    setup = ExperimentSetup(np.zeros((10, 6)), 0.05, np.full(6, 100 / 6), (0, 3, 5))
    kwargs = dict(goals=["B1"], n_runs=2, cache_dir=tmp_path)
    first = load_or_run_procedures(setup, seed=0, n_jobs=1, **kwargs)
    again = load_or_run_procedures(setup, seed=0, n_jobs=2, progress=False, **kwargs)  # workers do not matter
    assert counted == [0]
    for a, b in zip(first, again, strict=True):
        assert a.run == b.run and a.result.active_joints == b.result.active_joints == (0, 4)
        assert a.result.events == b.result.events and isinstance(b.result.events[0], tuple)
        for field in dataclasses.fields(AdaptationResult):
            value = getattr(b.result, field.name)
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(value, getattr(a.result, field.name))
    load_or_run_procedures(setup, seed=1, n_jobs=1, **kwargs)
    moved = ExperimentSetup(setup.trajectory + 0.01, setup.dt, setup.moc, setup.non_principal)
    load_or_run_procedures(moved, seed=0, n_jobs=1, **kwargs)
    assert counted == [0, 1, 0]
    assert len(list(tmp_path.glob("procedures_*.json"))) == 3
