"""Readings of chapter 3: the time axis, eq. 3.3's set and the resampling between a segment and its model.

``tests/data/ch3_kld_scores_before_readings.csv`` holds the scores notebook 04 wrote in quick mode on the example
dataset (``data_synth/example``) before the readings were named (K = 2..8, 2 000 Monte Carlo samples, seed 0, each
subject's adapted duration in seconds, eq. 3.3 per trial, 100 points per trial); the ``"previous"`` reading must
give them bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stgmm_lib import GMM, symmetric_kl
from stgmm_lib.stroke import (
    DEFAULT_READING,
    READINGS,
    Reading,
    fit_subject_models,
    get_reading,
    load_scores,
    prepare_points,
    run_kld_analysis,
    save_scores,
    score_provenance,
)
from stgmm_lib.workflow import load_or_process

ROOT = Path(__file__).resolve().parents[1]
KEYS = ["subject", "group", "target", "trial", "set", "session"]


def _segments(subjects: dict[str, tuple[str, float]], *, n_trials: int = 6, seed: int = 0) -> pd.DataFrame:
    """Reach-like segments at 120 Hz: ``subject -> (group, movement time in s)``, the same path for everyone."""
    rng = np.random.default_rng(seed)
    rows = []
    for subject, (group, duration) in subjects.items():
        for trial in range(1, n_trials + 1):
            t = np.arange(0.0, duration * rng.uniform(0.95, 1.05), 1 / 120.0)
            s = t / t[-1]
            shape = 10 * s**3 - 15 * s**4 + 6 * s**5
            for joint, (start, travel) in {"EE": (90.0, 40.0), "SA": (10.0, 30.0), "SE": (5.0, 45.0)}.items():
                angle = start + travel * shape + rng.normal(0, 0.4, t.size)
                rows.append(pd.DataFrame({"subject": subject, "group": group, "target": "FC", "trial": trial,
                                          "set": 1, "session": "PRE", "joint": joint, "time_s": t,
                                          "angle_deg": angle, "trunk_displacement_cm": 2.0}))
    return pd.concat(rows, ignore_index=True)


def test_the_named_readings_and_the_default():
    assert next(iter(READINGS)) == DEFAULT_READING.name
    assert {"previous", DEFAULT_READING.name} <= set(READINGS) and len(READINGS) >= 4
    assert get_reading(None) is DEFAULT_READING and get_reading("previous") is READINGS["previous"]
    previous = READINGS["previous"]
    assert (previous.time_axis, previous.scaling, previous.resampling, previous.n_points) == ("subject", "trial",
                                                                                               "points", 100)
    with pytest.raises(ValueError, match="unknown reading 'nope'; the readings are cohort-scale, previous"):
        get_reading("nope")
    with pytest.raises(ValueError, match="scaling must be one of trial, subject, cohort, none"):
        Reading("x", "normalised", "joint", "rate")
    assert DEFAULT_READING.for_mode(True).k_range == tuple(range(2, 9))
    assert DEFAULT_READING.for_mode(False) is DEFAULT_READING


def test_the_kl_divergence_is_invariant_under_a_common_affine_map():
    """Why seconds vs normalised time for everybody, or degrees vs a cohort-wide scale, cannot change a score."""
    rng = np.random.default_rng(4)

    def mixture(k):
        a = rng.normal(size=(k, 2, 2))
        return GMM(rng.dirichlet(np.ones(k)), rng.normal(size=(k, 2)), a @ a.transpose(0, 2, 1) + 0.1 * np.eye(2))

    p, q = mixture(3), mixture(4)
    scale, shift = np.diag([1000.0, np.pi / 180]), np.array([5.0, -2.0])

    def mapped(g):
        return GMM(g.weights, g.means @ scale + shift, scale @ g.covariances @ scale)

    for method in ("variational", "matched_bound", "product"):
        assert symmetric_kl(mapped(p), mapped(q), method=method) == pytest.approx(symmetric_kl(p, q, method=method),
                                                                                   rel=1e-9)


def test_a_stretched_copy_scores_by_its_stretch_only_on_a_subject_time_axis():
    """A control's own movements made c times slower: on each subject's own seconds the score grows with c, on a
    shared normalised axis with a cohort-wide eq. 3.3 it is the noise of refitting the same shape."""
    base = _segments({"C1": ("control", 0.68), "C2": ("control", 0.7)})
    scores = {}
    for factor in (1.0, 1.5, 2.9):
        copy = base[base["subject"] == "C1"].assign(subject="S1", group="stroke",
                                                    time_s=lambda d: d["time_s"] * factor)
        segments = pd.concat([base, copy], ignore_index=True)
        for name in ("previous", DEFAULT_READING.name):
            reading = READINGS[name].replace(k_range=range(2, 6))
            models = fit_subject_models(prepare_points(segments, reading), reading=reading, joints=["EE"],
                                        n_jobs=1, progress=False)
            scores[name, factor] = symmetric_kl(models.get("C1", "EE", "FC").gmm, models.get("S1", "EE", "FC").gmm)
    assert scores["previous", 1.0] < scores["previous", 1.5] < scores["previous", 2.9]
    assert scores["previous", 2.9] > 50 * max(scores[DEFAULT_READING.name, 2.9], 0.1)
    for factor in (1.5, 2.9):
        assert scores[DEFAULT_READING.name, factor] == pytest.approx(scores[DEFAULT_READING.name, 1.0], abs=0.5)


def test_eq_3_3_sets_and_the_recording_rate_resampling():
    segments = _segments({"C1": ("control", 0.68), "C2": ("control", 0.7), "S1": ("stroke", 1.96)})
    trial = segments[(segments["subject"] == "S1") & (segments["trial"] == 1)]
    # per trial: every trial's own extremes map to -1 and +1
    per_trial = prepare_points(segments, "normalised-trial")
    one = per_trial[(per_trial["subject"] == "S1") & (per_trial["trial"] == 1) & (per_trial["joint"] == "EE")]
    assert one["value"].min() == pytest.approx(-1, abs=0.05) and one["value"].max() == pytest.approx(1, abs=0.05)
    assert len(one) == 100 and one["time"].equals(one["t"])
    # over the cohort: one min and max per joint and target, so final angles keep their differences
    cohort = prepare_points(segments, DEFAULT_READING)
    ee = segments[segments["joint"] == "EE"]["angle_deg"]
    lo, hi = ee.min(), ee.max()
    mine = cohort[(cohort["subject"] == "S1") & (cohort["trial"] == 1) & (cohort["joint"] == "EE")]
    assert mine["value"].iloc[-1] == pytest.approx(2 * (trial[trial["joint"] == "EE"]["angle_deg"].iloc[-1] - lo)
                                                    / (hi - lo) - 1, abs=0.02)
    # recording rate over the subject's mean movement time: about three times a control's points for S1
    mean_time = segments.groupby(KEYS)["time_s"].max().groupby(level=["subject", "target"]).mean()
    assert abs(len(mine) - (mean_time["S1", "FC"] * 120 + 1)) <= 1
    sizes = cohort[cohort["joint"] == "EE"].groupby(["subject", "trial"]).size()
    assert sizes.loc["S1"].iloc[0] > 2.5 * sizes.loc["C1"].iloc[0]
    # degrees: no scaling at all; a shared duration per target: one time axis (s) for every subject
    degrees = prepare_points(segments, "degrees")
    assert degrees.loc[degrees["joint"] == "EE", "value"].max() == pytest.approx(hi, abs=1.0)  # GRNN smooths the noise
    shared = prepare_points(segments, "target-duration")
    assert shared.groupby("subject")["time"].max().nunique() == 1
    assert shared["time"].max() == pytest.approx(mean_time.mean())
    constant = segments.assign(angle_deg=lambda d: d["angle_deg"].where(d["joint"] != "SA", 3.0))
    with pytest.raises(ValueError, match="joint SA is constant"):
        prepare_points(constant, DEFAULT_READING)


@pytest.fixture(scope="module")
def example_batch(tmp_path_factory):
    return load_or_process(ROOT / "data_synth" / "example", tmp_path_factory.mktemp("example"), progress=False)


def test_the_previous_reading_gives_the_earlier_scores_to_rounding(example_batch, tmp_path):
    """The scores stored before the readings, from the same points: the ids, neighbours and K exactly, the divergences
    within 1e-12 relative (the numpy EM's sums run in another order since; 4 of 45 scores differ in the last bit)."""
    reading = READINGS["previous"].for_mode(True)
    points = prepare_points(example_batch.segments, reading)
    run = run_kld_analysis(points, reading=reading, mc_samples=2_000, random_state=0, n_jobs=1, progress=False)
    before = pd.read_csv(ROOT / "tests" / "data" / "ch3_kld_scores_before_readings.csv", dtype={"subject": str,
                                                                                               "neighbour": str})
    keys = ["subject", "joint", "target"]
    now = run.scores.sort_values(keys).reset_index(drop=True)
    pd.testing.assert_frame_equal(now, before.sort_values(keys).reset_index(drop=True), check_exact=False,
                                  rtol=1e-12, atol=0.0, check_dtype=False)


def test_scores_carry_their_provenance_and_another_reading_is_refused(example_batch, tmp_path):
    quick = {name: READINGS[name].for_mode(True).replace(k_range=range(2, 4)) for name in ("previous", "degrees")}
    points = {name: prepare_points(example_batch.segments, r) for name, r in quick.items()}
    run = run_kld_analysis(points["degrees"], reading=quick["degrees"], joints=["EE"], mc_samples=0, n_jobs=1,
                           progress=False)
    path = save_scores(run, tmp_path / "ch3_kld_scores.csv")
    assert path.with_suffix(".json").is_file()
    same = score_provenance(points["degrees"], quick["degrees"], random_state=0, mc_samples=0)
    scores, reason = load_scores(path, same)
    assert reason == "" and scores is not None and len(scores) == len(run.scores)
    other = score_provenance(points["previous"], quick["previous"], random_state=0, mc_samples=0)
    scores, reason = load_scores(path, other)
    assert scores is None and "scores of reading 'degrees', not of reading 'previous'" in reason
    scores, reason = load_scores(path, {**same, "random_state": 1})
    assert scores is None and "another seed" in reason
    path.with_suffix(".json").unlink()
    scores, reason = load_scores(path, same)
    assert scores is None and "has no provenance" in reason
