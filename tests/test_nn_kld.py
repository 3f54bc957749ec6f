"""Nearest-neighbour KL scoring on a hand-made case with closed-form divergences."""

import numpy as np
import pandas as pd
import pytest

from stgmm_lib.mixture import GMM
from stgmm_lib.stroke.nn_kld import kl_matrix, kld_scores, nearest_neighbour_scores, noise_floor
from stgmm_lib.stroke.subject_models import SubjectModel, SubjectModelSet


def _unit_gaussian(x):
    """Single 2-D Gaussian at (x, 0) with identity covariance: KL between two is |dx|^2 / 2."""
    return GMM(np.array([1.0]), np.array([[x, 0.0]]), np.eye(2)[None])


POSITIONS = {"c0": 0.0, "c1": 1.0, "c3": 3.0, "s5": 5.0, "s5b": 5.1, "sm2": -2.0}
GROUPS = {"c0": "control", "c1": "control", "c3": "control", "s5": "stroke", "s5b": "stroke", "sm2": "stroke"}


def test_kl_matrix_closed_form():
    models = {s: _unit_gaussian(x) for s, x in POSITIONS.items()}
    mat = kl_matrix(models, reference=["c0", "c1", "c3"])
    assert mat.shape == (6, 3)
    assert np.isnan(mat.loc["c1", "c1"])
    for s, x in POSITIONS.items():
        for c in ["c0", "c1", "c3"]:
            if s != c:
                np.testing.assert_allclose(mat.loc[s, c], 0.5 * (x - POSITIONS[c]) ** 2, rtol=1e-12)


def test_nearest_neighbour_within_and_between_groups():
    models = {s: _unit_gaussian(x) for s, x in POSITIONS.items()}
    mat = kl_matrix(models)  # all pairs, incl. stroke-stroke, which must be ignored
    nn = nearest_neighbour_scores(mat, GROUPS).set_index("subject")
    expected = {  # subject: (score, neighbour)
        "c0": (0.5, "c1"),       # controls: nearest OTHER control
        "c1": (0.5, "c0"),
        "c3": (2.0, "c1"),
        "s5": (2.0, "c3"),       # stroke: nearest control, never another stroke subject (s5b is at 0.005)
        "s5b": (0.5 * 2.1**2, "c3"),
        "sm2": (2.0, "c0"),
    }
    for s, (score, neighbour) in expected.items():
        np.testing.assert_allclose(nn.loc[s, "kld"], score, rtol=1e-12)
        assert nn.loc[s, "neighbour"] == neighbour
        assert nn.loc[s, "group"] == GROUPS[s]


def _model_set(positions, joint="EE", target="NC"):
    out = SubjectModelSet()
    for s, x in positions.items():
        out.models[(s, joint, target)] = SubjectModel(s, GROUPS[s], joint, target, _unit_gaussian(x), 1,
                                                      pd.Series([0.0], index=[1]), 10, 100)
    return out


def test_kld_scores_and_noise_floor():
    scores, matrices = kld_scores(_model_set(POSITIONS), progress=False)
    assert set(matrices) == {("EE", "NC")}
    assert list(matrices[("EE", "NC")].columns) == ["c0", "c1", "c3"]
    s = scores.set_index("subject")
    np.testing.assert_allclose(s.loc[["c3", "s5", "sm2"], "kld"], [2.0, 2.0, 2.0], rtol=1e-12)
    assert (s["joint"] == "EE").all() and (s["target"] == "NC").all()
    shifted = _model_set({k: v + 0.1 for k, v in POSITIONS.items()})
    floor = noise_floor(_model_set(POSITIONS), shifted).set_index("subject")
    np.testing.assert_allclose(floor["kld_split"], 0.005, rtol=1e-9)


def test_errors():
    models = {s: _unit_gaussian(x) for s, x in POSITIONS.items()}
    with pytest.raises(ValueError, match="no model"):
        kl_matrix(models, reference=["nobody"])
    mat = kl_matrix(models)
    with pytest.raises(ValueError, match="no columns of group"):
        nearest_neighbour_scores(mat, {s: "stroke" for s in POSITIONS})
