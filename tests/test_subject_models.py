"""Per-subject ST-GMM sweep: selection, split halves, determinism and the on-disk cache."""

import numpy as np
import pandas as pd
import pytest

import stgmm_lib.stroke.subject_models as sm
from stgmm_lib.stroke import READINGS
from stgmm_lib.stroke.subject_models import fit_subject_models, model_points


def _reading(k_max):
    return READINGS["previous"].replace(k_range=range(2, k_max + 1))


def _trajectories(n_subjects=3, n_trials=6, n_t=40, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    t = np.linspace(-1, 1, n_t)
    for s in range(n_subjects):
        group = "control" if s < 2 else "stroke"
        for target in ("NC", "FC"):
            for trial in range(1, n_trials + 1):
                for joint in ("EE", "SA"):
                    shift = rng.normal(0, 0.05)
                    value = np.tanh(4 * (t - shift)) + rng.normal(0, 0.05, n_t)
                    rows.append(pd.DataFrame({"subject": f"P{s}", "group": group, "target": target,
                                              "trial": trial, "set": 1, "session": "PRE", "joint": joint,
                                              "t": (t + 1) / 2, "time": (t + 1) / 2 * (1.8 if group == "stroke" else 0.7),
                                              "value": value}))
    return pd.concat(rows, ignore_index=True)


def test_one_model_per_cell_selected_by_bic():
    traj = _trajectories()
    res = fit_subject_models(traj, reading=_reading(6), joints=("EE", "SA"), n_jobs=1, progress=False)
    assert len(res.models) == 3 * 2 * 2 and res.n_fitted == 12 and res.n_cached == 0
    m = res.get("P2", "EE", "FC")
    assert m.group == "stroke" and m.n_trials == 6 and m.n_points == 6 * 40
    assert m.k == int(m.bic.idxmin()) and 2 <= m.k <= 6
    assert m.gmm.dim == 2
    summary = res.summary()
    assert set(summary.columns) >= {"subject", "joint", "target", "k", "bic", "k_lowest", "selected_by", "at_edge"}
    assert (summary["k"] == summary["k_lowest"]).all() and (summary["selected_by"] == "criterion").all()
    table = res.selection_summary()
    assert list(table.index) == ["control", "stroke"] and table.loc["control", "models"] == 8
    assert table["by_criterion"].eq(1.0).all() and table["mean_k_invalid"].eq(0.0).all()
    np.testing.assert_allclose(table.loc["stroke", "mean_k"], summary[summary["group"] == "stroke"]["k"].mean())
    np.testing.assert_allclose(table.loc["stroke", "at_cap"], (summary[summary["group"] == "stroke"]["k"] == 6).mean())


def test_time_resolution_is_the_grid_step():
    t = np.tile(np.linspace(0.0, 0.99, 100), 3)
    assert sm.time_resolution(t) == pytest.approx(0.01 / np.sqrt(12))
    assert sm.time_resolution(np.zeros(5)) == 0.0


def test_cache_hit_refits_nothing(tmp_path, monkeypatch):
    traj = _trajectories()
    kw = dict(joints=("EE",), reading=_reading(5), n_jobs=1, progress=False, cache_dir=tmp_path)
    first = fit_subject_models(traj, **kw)
    assert first.n_fitted == 6 and first.n_cached == 0
    assert len(list(tmp_path.glob("*.npz"))) == 6

    def no_fit(*args, **kwargs):
        raise AssertionError("fit_gmm called although every model is cached")

    monkeypatch.setattr(sm, "fit_gmm", no_fit)
    second = fit_subject_models(traj, **kw)
    assert second.n_fitted == 0 and second.n_cached == 6
    for key, m in first.models.items():
        np.testing.assert_array_equal(second.models[key].gmm.means, m.gmm.means)
        assert second.models[key].k == m.k
    monkeypatch.undo()
    # a changed setting or changed data refits only what changed
    changed = traj.copy()
    mask = (changed["subject"] == "P0") & (changed["target"] == "NC") & (changed["joint"] == "EE")
    changed.loc[mask, "value"] += 0.01
    third = fit_subject_models(changed, **kw)
    assert third.n_fitted == 1 and third.n_cached == 5
    fourth = fit_subject_models(traj, **{**kw, "reading": _reading(4)})
    assert fourth.n_fitted == 6


def test_split_halves_and_determinism_across_jobs():
    traj = _trajectories(n_subjects=2)
    cell = traj[(traj.subject == "P0") & (traj.joint == "EE") & (traj.target == "NC")]
    pts_all, n_all = model_points(cell)
    pts_a, n_a = model_points(cell, half=0)
    pts_b, n_b = model_points(cell, half=1)
    assert (n_all, n_a, n_b) == (6, 3, 3) and len(pts_a) + len(pts_b) == len(pts_all)
    kw = dict(joints=("EE",), targets=("NC",), reading=_reading(4), progress=False)
    one = fit_subject_models(traj, n_jobs=1, **kw)
    two = fit_subject_models(traj, n_jobs=2, **kw)
    for key in one.models:
        np.testing.assert_allclose(one.models[key].gmm.means, two.models[key].gmm.means)


def test_bad_tables():
    with pytest.raises(ValueError, match="lacks columns"):
        fit_subject_models(pd.DataFrame({"subject": []}), progress=False)
    with pytest.raises(ValueError, match="joints"):
        fit_subject_models(_trajectories(n_subjects=1), joints=("WR",), progress=False)


def test_kld_analysis_on_either_time_axis(tmp_path):
    """The points' time axis reaches every fit: over normalised time the models span [0, 1] for both groups."""
    from stgmm_lib.stroke.kld import run_kld_analysis

    seconds_points = _trajectories()
    normalised_points = seconds_points.assign(time=seconds_points["t"])
    kw = dict(joints=("EE",), reading=_reading(3), mc_samples=0, n_jobs=1, progress=False, cache_dir=tmp_path,
              floor_subjects="all")
    seconds, normalised = run_kld_analysis(seconds_points, **kw), run_kld_analysis(normalised_points, **kw)
    assert normalised.n_cached == 0, "a change of time axis refits every model"
    assert seconds.provenance["points"] != normalised.provenance["points"]
    stroke_seconds = seconds.models.get("P2", "EE", "FC").gmm.means[:, 0]
    stroke_normalised = normalised.models.get("P2", "EE", "FC").gmm.means[:, 0]
    assert stroke_seconds.max() > 1.0 and 0.0 <= stroke_normalised.min() and stroke_normalised.max() <= 1.0
    # the stroke subject's trials are the controls' shape 1.8/0.7 times slower: most of its score is duration
    score = {name: run.scores.set_index(["subject", "target"]).loc[("P2", "FC"), "kld"]
             for name, run in (("seconds", seconds), ("normalised", normalised))}
    assert score["normalised"] < score["seconds"] / 10
    assert set(normalised.floor["subject"]) == {"P0", "P1", "P2"}
